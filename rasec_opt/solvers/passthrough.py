"""Allow-lists of the option tables that reach a native solver (IPOPT, Clarabel).

A preset, a ``-o`` flag or a state file may carry a table that a solver hands
on to a compiled library (``casadi_joint``'s ``ipopt_options``). Such files are
shared between labs, so they are data: a key passes only if it is listed here
with its type and range, and nothing listed names a file, a library or a
callback. IPOPT reads ``hsllib`` (a library it loads), ``output_file`` and
``option_file_name`` (files it writes or reads), and ``linear_solver`` values
that load a library at run time (``ma27``, ``pardiso``, …); none of them is
listed, and ``linear_solver`` takes only the solvers built into the shipped
CasADi wheel. Anything else is an :class:`~rasec_opt.solvers.kit.OptionError`
naming the key and what is allowed.

The kit applies the list on every path options come in by (presets, the
CLI's ``-o``, ``Planner(**options)``, a state file's ``solver_options``): a
``dict`` option declared with ``option(..., allowed=IPOPT)`` is checked when
the options are built. :data:`NATIVE_CALLS` names every call in the library
that hands options to a native solver; ``tests/test_untrusted_options.py``
finds those calls in the source and fails on one that is not listed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..inert import shown

__all__ = ["CLARABEL", "IPOPT", "NATIVE_CALLS", "AllowList", "Key"]


@dataclass(frozen=True)
class Key:
    """One allowed key: its type (``int``, ``float`` or ``str``), range or choices."""

    kind: type
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()

    def text(self) -> str:
        """What the key accepts, in words."""
        if self.kind is str:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        noun = "an integer" if self.kind is int else "a number"
        lo = None if self.lo is None else f"{'(' if self.lo_open else '['}{self.lo:g}"
        hi = None if self.hi is None else f"{self.hi:g}]"
        if lo and hi:
            return f"{noun} in {lo}, {hi}"
        if lo:
            return f"{noun} {'>' if self.lo_open else '>='} {self.lo:g}"
        return noun if not hi else f"{noun} <= {self.hi:g}"

    def accepts(self, v: Any) -> bool:
        """Whether ``v`` is of this key's type and in its range."""
        if self.kind is str:
            return isinstance(v, str) and v in self.choices
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return False
        if not math.isfinite(v) or (self.kind is int and v != int(v)):
            return False
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        return not (self.hi is not None and v > self.hi)


@dataclass(frozen=True)
class AllowList:
    """The keys a native solver may be given from a file, each with its :class:`Key`."""

    solver: str
    keys: Mapping[str, Key]

    def check(self, option: str, values: Any) -> dict[str, Any]:
        """``values`` checked key by key (a new dict), or :class:`OptionError` naming the key."""
        from .kit import OptionError

        if not isinstance(values, dict):
            raise OptionError(option, f"expected a table of {self.solver} options, got {type(values).__name__}")
        out: dict[str, Any] = {}
        for k, v in values.items():
            spec = self.keys.get(k) if isinstance(k, str) else None
            if spec is None:
                raise OptionError(option, f"{self.solver} option {shown(k)} is not allowed (options from files may not "
                                          f"name a file, a library or a callback); allowed: {', '.join(self.keys)}")
            if not spec.accepts(v):
                raise OptionError(f"{option}.{k}", f"expected {spec.text()}, got {shown(v)}")
            out[k] = v if spec.kind is str else spec.kind(v)
        return out

    def markdown(self) -> str:
        """The list as a Markdown table (docs/guarantees.md)."""
        rows = [f"| `{k}` | {s.text()} |" for k, s in self.keys.items()]
        return "\n".join(["| key | allowed values |", "|---|---|", *rows]) + "\n"


_YES_NO = Key(str, choices=("yes", "no"))
_POS = Key(float, lo=0.0, lo_open=True)
_NONNEG = Key(float, lo=0.0)
_NUM = Key(float)

#: IPOPT options a file may set (IPOPT 3.14 names). ``linear_solver``: the two
#: built into the CasADi wheel (``mumps``, ``spral``); ``nlp_scaling_method``
#: leaves out ``equilibration-based`` (it loads HSL's MC19). Iteration, time
#: and memory settings are capped so a file cannot make one step unbounded.
IPOPT = AllowList("IPOPT", {
    "tol": _POS,
    "max_iter": Key(int, lo=0, hi=10_000),
    "max_wall_time": Key(float, lo=0.0, hi=3600.0, lo_open=True),
    "max_cpu_time": Key(float, lo=0.0, hi=3600.0, lo_open=True),
    "dual_inf_tol": _POS,
    "constr_viol_tol": _POS,
    "compl_inf_tol": _POS,
    "acceptable_tol": _POS,
    "acceptable_iter": Key(int, lo=0, hi=10_000),
    "acceptable_dual_inf_tol": _POS,
    "acceptable_constr_viol_tol": _POS,
    "acceptable_compl_inf_tol": _POS,
    "acceptable_obj_change_tol": _NONNEG,
    "diverging_iterates_tol": _POS,
    "mu_strategy": Key(str, choices=("monotone", "adaptive")),
    "mu_oracle": Key(str, choices=("probing", "loqo", "quality-function")),
    "mu_init": _POS,
    "mu_target": _NONNEG,
    "hessian_approximation": Key(str, choices=("exact", "limited-memory")),
    "limited_memory_max_history": Key(int, lo=0, hi=100),
    "limited_memory_update_type": Key(str, choices=("bfgs", "sr1")),
    "limited_memory_initialization": Key(str, choices=("scalar1", "scalar2", "scalar3", "scalar4", "constant")),
    "print_level": Key(int, lo=0, hi=5),
    "sb": _YES_NO,
    "bound_relax_factor": _NONNEG,
    "honor_original_bounds": _YES_NO,
    "bound_push": _POS,
    "bound_frac": Key(float, lo=0.0, hi=0.5, lo_open=True),
    "nlp_scaling_method": Key(str, choices=("none", "gradient-based")),
    "nlp_scaling_max_gradient": _POS,
    "obj_scaling_factor": _NUM,
    "fixed_variable_treatment": Key(str, choices=("make_parameter", "make_parameter_nodual", "make_constraint",
                                                  "relax_bounds")),
    "warm_start_init_point": _YES_NO,
    "warm_start_bound_push": _POS,
    "warm_start_bound_frac": Key(float, lo=0.0, hi=0.5, lo_open=True),
    "warm_start_mult_bound_push": _POS,
    "linear_solver": Key(str, choices=("mumps", "spral")),
    "mumps_mem_percent": Key(int, lo=0, hi=1000),
    "mumps_pivtol": Key(float, lo=0.0, hi=1.0),
    "mumps_pivtolmax": Key(float, lo=0.0, hi=1.0),
    "mumps_permuting_scaling": Key(int, lo=0, hi=7),
    "mumps_pivot_order": Key(int, lo=0, hi=7),
    "max_soc": Key(int, lo=0, hi=100),
    "watchdog_shortened_iter_trigger": Key(int, lo=0, hi=1000),
    "accept_every_trial_step": _YES_NO,
    "recalc_y": _YES_NO,
    "mehrotra_algorithm": _YES_NO,
    "expect_infeasible_problem": _YES_NO,
    "start_with_resto": _YES_NO,
    "jac_c_constant": _YES_NO,
    "jac_d_constant": _YES_NO,
    "hessian_constant": _YES_NO,
    "check_derivatives_for_naninf": _YES_NO,
    "alpha_for_y": Key(str, choices=("primal", "bound-mult", "min", "max", "full", "min-dual-infeas",
                                     "safer-min-dual-infeas", "primal-and-full", "dual-and-full")),
    "kappa_d": _NONNEG,
})

#: Clarabel (through cvxpy, ``multistep``'s convex subproblems) is given no
#: option from a file: its call passes only constants written in the code.
CLARABEL = AllowList("Clarabel", {})

#: Every call in ``rasec_opt`` that hands options to a native solver:
#: (module, enclosing function, called name) -> the allow-list of what a file
#: may add to those options (:data:`CLARABEL`'s is empty: constants only).
NATIVE_CALLS: dict[tuple[str, str, str], AllowList] = {
    ("rasec_opt.solvers.casadi_joint", "_build", "nlpsol"): IPOPT,
    ("rasec_opt.solvers.multistep.scp", "solve", "solve"): CLARABEL,
}
