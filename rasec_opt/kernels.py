"""Covariance kernels of the RASEC paper (Eq. 2-5) and their algebra.

Every kernel here is isotropic: it is a function of the squared distance
``r² = ‖x − x'‖²`` between two points given in millimetres. That is what lets
one definition serve both numpy (the grid posterior) and CasADi (the continuous
solver): a kernel implements :meth:`Kernel.of_sqdist` once with an array
namespace ``xp`` that is either :mod:`numpy` or :mod:`casadi`.

Kernels compose: ``SE(l_mm=4) * OU(l_mm=3.5)`` is a :class:`Product`, and
``2.0 * SE()`` a :class:`Scaled` kernel. The paper's SE-OU fusion kernel is
exactly ``sigma_f² · SE(l1/√α) · OU(l2/β)``; :func:`SEOU` builds it that way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .inert import shown
from .numerics import sqdist

__all__ = ["K0_RANGE", "OU", "SE", "SEOU", "TP", "Kernel", "Product", "Scaled", "check_kernel_scale",
           "kernel_from_spec"]

#: Smoothing of the kink of |r| at r = 0 in CasADi expressions, in mm:
#: r ≈ sqrt(r² + ε²). The smoothed kernel differs from the exact one by at most
#: ε/l relative, right on top of a probe (2.5e-5 for l = 4 mm; < 1e-8 at 0.05 mm
#: and beyond), while sqrt stays differentiable for IPOPT.
CASADI_EPS_MM = 1e-4


def _sqrt(r2: Any, xp: Any, eps: float) -> Any:
    if xp is np:
        return np.sqrt(r2)
    return xp.sqrt(r2 + eps * eps)


class Kernel:
    """An isotropic covariance function of points in the plane (mm).

    Subclasses implement :meth:`of_sqdist`. ``k(A, B)`` returns the ``n x m``
    matrix, ``k.diag(A)`` only its diagonal (never an ``n x n`` matrix).
    """

    #: the name used in JSON output ("SE", "OU", "TP", "SE-OU", or a formula)
    name: str = "kernel"

    def of_sqdist(self, r2: Any, xp: Any = np, eps: float = CASADI_EPS_MM) -> Any:
        """k as a function of squared distances (mm²): the one formula numpy and CasADi share."""
        raise NotImplementedError

    def __call__(self, A: np.ndarray, B: np.ndarray | None = None) -> np.ndarray:
        B = A if B is None else B
        return self.of_sqdist(sqdist(A, B))

    def diag(self, A: np.ndarray) -> np.ndarray:
        """k(x, x) for each row of ``A`` (n,): for isotropic kernels a constant."""
        n = np.asarray(A).shape[0]
        return np.full(n, float(self.of_sqdist(np.zeros(1))[0]))

    @property
    def variance(self) -> float:
        """k(x, x), the prior variance."""
        return float(self.of_sqdist(np.zeros(1))[0])

    def params(self) -> dict[str, float]:
        """Parameters by their JSON names (lengths in mm)."""
        return {}

    def __mul__(self, other: Kernel | float) -> Kernel:
        if isinstance(other, Kernel):
            return Product(self, other)
        return Scaled(self, float(other))

    def __rmul__(self, other: float) -> Kernel:
        return Scaled(self, float(other))

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v:g}" for k, v in self.params().items())
        return f"{type(self).__name__}({args})"


@dataclass(repr=False)
class SE(Kernel):
    r"""Squared exponential, paper Eq. 2: :math:`σ_f² \exp(−r²/(2l²))`."""

    l_mm: float = 4.0
    sigma_f: float = 1.0
    name = "SE"

    def of_sqdist(self, r2: Any, xp: Any = np, eps: float = CASADI_EPS_MM) -> Any:
        return self.sigma_f**2 * xp.exp(-r2 / (2.0 * self.l_mm**2))

    def params(self) -> dict[str, float]:
        return {"sigma_f": self.sigma_f, "l_mm": self.l_mm}


@dataclass(repr=False)
class OU(Kernel):
    r"""Ornstein-Uhlenbeck, paper Eq. 4: :math:`σ_f² \exp(−r/l)` (Matérn ν = 1/2).

    The paper writes it without σ_f; σ_f = 1 is the paper's kernel.
    """

    l_mm: float = 4.0
    sigma_f: float = 1.0
    name = "OU"

    def of_sqdist(self, r2: Any, xp: Any = np, eps: float = CASADI_EPS_MM) -> Any:
        return self.sigma_f**2 * xp.exp(-_sqrt(r2, xp, eps) / self.l_mm)

    def params(self) -> dict[str, float]:
        return {"sigma_f": self.sigma_f, "l_mm": self.l_mm}


@dataclass(repr=False)
class TP(Kernel):
    r"""Thin-plate kernel, paper Eq. 3: :math:`2r²\log r − (1 + 2\log R) r² + R²`.

    The formula falls to 0 at r = R and is not a covariance beyond it, so
    distances are clipped at R (k = 0 for r ≥ R). With the default fixed R
    (``R_mm`` = the workspace diagonal) no two points of the workspace are
    farther apart than R and the kernel never changes as data arrive. The
    paper's variant (R = the largest distance in the training set) is
    ``TP(R_mm=None)``: the GP then recomputes R and refits when it grows.
    ``scale`` divides the formula by R² when ``normalized`` (k(x, x) = 1), so
    its noise level is comparable with the other kernels'.
    """

    R_mm: float | None = 50.0 * math.sqrt(2.0)
    normalized: bool = True
    name = "TP"

    def with_R(self, R_mm: float) -> TP:
        """A copy with the support radius R (mm) changed."""
        return TP(R_mm=R_mm, normalized=self.normalized)

    def of_sqdist(self, r2: Any, xp: Any = np, eps: float = CASADI_EPS_MM) -> Any:
        if self.R_mm is None:
            raise ValueError("TP(R_mm=None): R comes from the training set; call with_R(R) first")
        R = float(self.R_mm)
        if xp is np:
            r2 = np.minimum(np.asarray(r2, dtype=float), R * R)
            with np.errstate(divide="ignore", invalid="ignore"):
                rlogr = np.where(r2 > 0.0, r2 * np.log(np.where(r2 > 0, r2, 1.0)), 0.0)
        else:
            r2 = xp.fmin(r2, R * R)
            rlogr = (r2 + eps * eps) * xp.log(r2 + eps * eps)
        # 2 r² log r = r² log r²
        k = rlogr - (1.0 + 2.0 * math.log(R)) * r2 + R * R
        return k / (R * R) if self.normalized else k

    def params(self) -> dict[str, float]:
        return {"R_mm": float("nan") if self.R_mm is None else float(self.R_mm)}


@dataclass(repr=False)
class Product(Kernel):
    """k₁ · k₂ (elementwise): the product of two covariances is a covariance."""

    k1: Kernel
    k2: Kernel

    @property
    def name(self) -> str:  # type: ignore[override]
        return f"{self.k1.name}*{self.k2.name}"

    def of_sqdist(self, r2: Any, xp: Any = np, eps: float = CASADI_EPS_MM) -> Any:
        return self.k1.of_sqdist(r2, xp, eps) * self.k2.of_sqdist(r2, xp, eps)

    def params(self) -> dict[str, float]:
        out = {f"k1.{k}": v for k, v in self.k1.params().items()}
        out.update({f"k2.{k}": v for k, v in self.k2.params().items()})
        return out


@dataclass(repr=False)
class Scaled(Kernel):
    """c · k for a constant c > 0."""

    k: Kernel
    c: float

    def __post_init__(self):
        if not self.c > 0:
            raise ValueError(f"kernel scale must be > 0, got {self.c}")

    @property
    def name(self) -> str:  # type: ignore[override]
        return f"{self.c:g}*{self.k.name}"

    def of_sqdist(self, r2: Any, xp: Any = np, eps: float = CASADI_EPS_MM) -> Any:
        return self.c * self.k.of_sqdist(r2, xp, eps)

    def params(self) -> dict[str, float]:
        return {"c": self.c, **self.k.params()}


@dataclass(repr=False)
class SEOU(Kernel):
    r"""SE-OU fusion kernel, paper Eq. 5.

    :math:`σ_f² \exp(−α r²/(2 l₁²) − β r / l₂)`, the product
    ``σ_f² · SE(l₁/√α) · OU(l₂/β)``. Only the ratios l₁/√α and l₂/β are
    identifiable from data; the paper fixes l₁ = 4 mm and l₂ = 3.5 mm and
    leaves α, β open. Our defaults (α = 0.25, β = 0.5: an SE length of 8 mm
    and an OU length of 7 mm) maximise the mean F1 of RASEC and RAS over 30
    random ring layouts in ``benchmarks/alpha_beta_sweep.py`` (results in
    ``benchmarks/results/alpha_beta_sweep.md``); the optimum is flat (±0.01
    F1 around it), and α = β = 1 with a zero prior mean is the worst corner
    (F1 0.59 vs 0.83 for RASEC).
    """

    sigma_f: float = 1.0
    l1_mm: float = 4.0
    l2_mm: float = 3.5
    alpha: float = 0.25
    beta: float = 0.5
    name = "SE-OU"

    def __post_init__(self):
        for key in ("sigma_f", "l1_mm", "l2_mm"):
            if not getattr(self, key) > 0:
                raise ValueError(f"SE-OU: {key} must be > 0, got {getattr(self, key)}")
        for key in ("alpha", "beta"):
            if not getattr(self, key) >= 0:
                raise ValueError(f"SE-OU: {key} must be >= 0, got {getattr(self, key)}")

    def as_product(self) -> Kernel:
        """The same kernel written as ``σ_f² · SE · OU`` (for tests and docs)."""
        se = SE(l_mm=self.l1_mm / math.sqrt(self.alpha)) if self.alpha > 0 else None
        ou = OU(l_mm=self.l2_mm / self.beta) if self.beta > 0 else None
        parts = [p for p in (se, ou) if p is not None]
        k: Kernel = parts[0] if parts else SE(l_mm=1e12)
        for p in parts[1:]:
            k = k * p
        return self.sigma_f**2 * k

    def of_sqdist(self, r2: Any, xp: Any = np, eps: float = CASADI_EPS_MM) -> Any:
        r = _sqrt(r2, xp, eps)
        return self.sigma_f**2 * xp.exp(
            -self.alpha * r2 / (2.0 * self.l1_mm**2) - self.beta * r / self.l2_mm
        )

    def params(self) -> dict[str, float]:
        return {
            "sigma_f": self.sigma_f,
            "l1_mm": self.l1_mm,
            "l2_mm": self.l2_mm,
            "alpha": self.alpha,
            "beta": self.beta,
        }


_KERNELS: dict[str, type] = {"SE": SE, "OU": OU, "TP": TP, "SE-OU": SEOU}


#: Sane range of the prior variance k(0): its square (in covariance products and
#: variance reductions) must stay a normal float, neither 0 nor inf.
K0_RANGE = (1e-150, 1e150)
#: Sane length scales, relative to the grid: at least this fraction of the spacing ...
MIN_LENGTH_PER_SPACING = 1e-3
#: ... and at most this multiple of the patch (its largest side).
MAX_LENGTH_PER_PATCH = 1e4


def check_kernel_scale(kernel: Kernel, spacing_mm: float, patch_mm: float, where: str = "kernel") -> None:
    """Refuse a kernel the GP cannot use on this grid (``ValueError`` naming the parameter).

    k(0) must lie in :data:`K0_RANGE` (``sigma_f = 1e-200`` underflows to a zero
    prior variance, ``1e200`` overflows); every length (``l_mm``, ``l1_mm``,
    ``l2_mm``, ``R_mm``, and SE-OU's effective lengths l1/√α and l2/β) must
    lie between :data:`MIN_LENGTH_PER_SPACING` × ``spacing_mm`` and
    :data:`MAX_LENGTH_PER_PATCH` × ``patch_mm``: shorter, the map is noise
    between grid points; longer, it is one constant.
    """
    params = kernel.params()
    lo_k, hi_k = K0_RANGE
    sf = params.get("sigma_f")
    if sf is not None:
        k0 = float(sf) ** 2 if abs(float(sf)) < 1e154 else math.inf
        if not lo_k * (1 - 1e-12) <= k0 <= hi_k * (1 + 1e-12):  # 1e-75 ** 2 rounds below 1e-150
            raise ValueError(f"{where}.sigma_f: {sf!r} gives k(0) = sigma_f² = {k0:.3g}, which "
                             f"{'underflows' if k0 < lo_k else 'overflows'}; expected {math.sqrt(lo_k):g} "
                             f"<= sigma_f <= {math.sqrt(hi_k):g}")
    else:
        try:
            k0 = kernel.variance
        except (OverflowError, ValueError):  # e.g. TP with R from the data: checked when fitted
            k0 = None
        if k0 is not None and not lo_k <= k0 <= hi_k:
            raise ValueError(f"{where}: k(0) = {k0:.3g} is outside {lo_k:g}..{hi_k:g}")
    lo, hi = MIN_LENGTH_PER_SPACING * spacing_mm, MAX_LENGTH_PER_PATCH * patch_mm
    lengths = {k: float(v) for k, v in params.items() if k.endswith("_mm") and v is not None and math.isfinite(v)}
    if isinstance(kernel, SEOU):
        eff = {"l1_mm / sqrt(alpha)": kernel.l1_mm / math.sqrt(kernel.alpha) if kernel.alpha > 0 else math.inf,
               "l2_mm / beta": kernel.l2_mm / kernel.beta if kernel.beta > 0 else math.inf}
        if all(math.isinf(v) for v in eff.values()):
            raise ValueError(f"{where}.alpha, beta: both 0 make a constant kernel; expected alpha > 0 or beta > 0")
        lengths.update({k: v for k, v in eff.items() if math.isfinite(v)})
    for key, v in lengths.items():
        if not lo <= v <= hi:
            raise ValueError(f"{where}.{key}: {v:g} mm is {'below' if v < lo else 'above'} the sane range "
                             f"{lo:g}..{hi:g} mm ({MIN_LENGTH_PER_SPACING:g} x the grid spacing .. "
                             f"{MAX_LENGTH_PER_PATCH:g} x the patch)")


def kernel_from_spec(name: str, params: dict[str, Any] | None = None, where: str = "kernel") -> Kernel:
    """Build a kernel from its JSON/TOML name and parameters.

    ``where`` prefixes error messages (e.g. ``"problems/x.toml: model"``).
    """
    params = dict(params or {})
    if not isinstance(name, str) or name not in _KERNELS:
        raise ValueError(f"{where}: kernel: expected one of {sorted(_KERNELS)}, got {shown(name)}")
    cls = _KERNELS[name]
    allowed = {f for f in cls.__dataclass_fields__}
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(
            f"{where}: unknown kernel parameter(s) {sorted(unknown)} for {name}; "
            f"expected some of {sorted(allowed)}"
        )
    if name == "TP" and "R_mm" in params and params["R_mm"] in ("training", "data"):
        params["R_mm"] = None
    for key, value in params.items():
        if key == "normalized":
            if not isinstance(value, bool):
                raise ValueError(f"{where}: normalized: expected true or false, got {shown(value)}")
            continue
        if value is not None and (isinstance(value, bool) or not (isinstance(value, (int, float))
                                                                 and math.isfinite(value))):
            raise ValueError(f"{where}: {key}: expected a finite number, got {shown(value)}")
        if key != "alpha" and key != "beta" and value is not None and value <= 0:
            raise ValueError(f"{where}: {key}: expected a positive number, got {shown(value)}")
    try:
        return cls(**params)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
