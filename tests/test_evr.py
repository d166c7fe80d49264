"""`evr` is exact: its scores and argmax equal the brute-force posterior covariance's."""

import numpy as np
import pytest

from rasec_opt.acquisition import StepState, evr_score
from rasec_opt.gp import GridGP
from rasec_opt.kernels import OU, SE, SEOU, TP
from rasec_opt.solvers import make_solver
from rasec_opt.variance_reduction import covariance_row_norms, regular_grid_shape

KERNELS = [SE(l_mm=4.0), OU(l_mm=7.0), SEOU(alpha=0.25, beta=0.5), TP(), TP(R_mm=None), SE(l_mm=11.0, sigma_f=0.5)]


def _posterior(seed: int, regular: bool = True):
    rng = np.random.default_rng(seed)
    nx, ny = int(rng.integers(6, 22)), int(rng.integers(6, 22))
    h = float(rng.choice([0.5, 1.0, 2.0]))
    X, Y = np.meshgrid(-5 + h * np.arange(nx), 3 + h * np.arange(ny))
    grid = np.column_stack([X.ravel(), Y.ravel()])
    if not regular:
        grid = grid[rng.permutation(len(grid))] + rng.normal(0, 0.1, grid.shape)
    gp = GridGP(KERNELS[seed % len(KERNELS)], grid, noise_std=float(rng.choice([1e-3, 0.05, 0.3])))
    idx = rng.choice(len(grid), size=int(rng.integers(0, min(25, len(grid)))), replace=False)
    for i in idx:  # probes on grid points and off them
        x = grid[i] + (rng.normal(0, 0.4, 2) if rng.random() < 0.3 else 0.0)
        gp.add(x, float(rng.random()))
    probed = np.zeros(len(grid), bool)
    probed[idx] = True
    return gp, probed


def _brute(gp):
    """Σᵢ Cov(xᵢ, x)² from the dense posterior covariance, and the EVR score."""
    V = gp.grid_rows()
    C = gp.kernel(gp.grid) - V.T @ V
    S = np.sum(C * C, axis=0)
    var = gp.var
    return S, np.minimum(S, var * var.sum()) / (var + gp.noise_var + 1e-12)


def _state(gp, probed):
    return StepState(grid=gp.grid, mu=gp.mean, sigma=gp.std, level=0.5, prev_mm=gp.grid[0], prev_base_deg=0.0,
                     grid_base_deg=np.zeros(len(gp.grid)), probed=probed, gp=gp, t=gp.n)


@pytest.mark.parametrize("regular", [True, False])
def test_evr_equals_brute_force_on_random_posteriors(regular):
    agree = 0
    for seed in range(60):
        gp, probed = _posterior(seed, regular)
        assert (regular_grid_shape(gp.grid) is not None) == regular
        s = _state(gp, probed)
        S, brute = _brute(gp)
        # rounding only: ill-conditioned posteriors (long SE, noise 1e-3) reach ~1e-7 of the largest value
        np.testing.assert_allclose(covariance_row_norms(gp.kernel, gp.grid, gp.grid_rows()), S,
                                   rtol=0, atol=1e-6 * S.max())
        np.testing.assert_allclose(evr_score(s), brute, rtol=1e-6, atol=1e-4 * brute.max())
        i = make_solver("evr").propose(s).index
        allowed = np.flatnonzero(~probed)
        best = allowed[np.argmax(brute[allowed])]
        # the same point, or an exact tie with it
        assert i == best or brute[i] >= brute[best] * (1 - 1e-12)
        agree += 1
    assert agree == 60


def test_covariance_row_norms_regular_equals_dense_path():
    gp, _ = _posterior(3)
    V = gp.grid_rows()
    perm = np.random.default_rng(0).permutation(len(gp.grid))
    fast = covariance_row_norms(gp.kernel, gp.grid, V)
    dense = covariance_row_norms(gp.kernel, gp.grid[perm], V[:, perm])  # not a lattice: dense blocks
    np.testing.assert_allclose(fast[perm], dense, rtol=1e-10, atol=1e-12)
