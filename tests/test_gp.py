import numpy as np
import pytest

from rasec_opt.gp import GridGP
from rasec_opt.kernels import OU, SE, SEOU, TP
from rasec_opt.problem import Workspace

GRID = Workspace((20.0, 20.0), 1.0).grid


def dense_posterior(kernel, X, y, G, noise_var, m0):
    K = kernel(X) + noise_var * np.eye(len(X))
    Ks = kernel(X, G)
    mu = m0 + Ks.T @ np.linalg.solve(K, y - m0)
    var = kernel.diag(G) - np.einsum("ij,ij->j", Ks, np.linalg.solve(K, Ks))
    return mu, np.maximum(var, 0)


@pytest.mark.parametrize("kernel", [SE(l_mm=3), OU(l_mm=4), SEOU(), TP()], ids=repr)
@pytest.mark.parametrize("m0", [0.0, 0.5])
def test_incremental_equals_dense(kernel, m0):
    rng = np.random.default_rng(0)
    X = rng.uniform(-10, 10, size=(25, 2))
    y = rng.normal(size=25)
    gp = GridGP(kernel, GRID, noise_std=0.05, prior_mean=m0, capacity=4)
    for x, v in zip(X, y):
        gp.add(x, v)
    mu, var = dense_posterior(kernel, X, y, GRID, 0.05**2, m0)
    np.testing.assert_allclose(gp.mean, mu, atol=1e-8)
    np.testing.assert_allclose(gp.var, var, atol=1e-8)
    pm, ps = gp.predict(GRID[::7])
    np.testing.assert_allclose(pm, mu[::7], atol=1e-8)
    np.testing.assert_allclose(ps**2, var[::7], atol=1e-8)


def test_prior_mean_can_change_after_updates():
    gp = GridGP(SEOU(), GRID, noise_std=0.01)
    rng = np.random.default_rng(1)
    for _ in range(10):
        gp.add(rng.uniform(-10, 10, 2), rng.normal())
    gp.set_prior_mean(0.7)
    mu, _ = dense_posterior(gp.kernel, gp.X, gp.y, GRID, gp.noise_var, 0.7)
    np.testing.assert_allclose(gp.mean, mu, atol=1e-8)


def test_incremental_equals_refit():
    gp = GridGP(SEOU(), GRID, noise_std=1e-3)
    rng = np.random.default_rng(2)
    for _ in range(30):
        gp.add(rng.uniform(-10, 10, 2), rng.normal())
    mu, var = gp.mean.copy(), gp.var.copy()
    gp.refit()
    np.testing.assert_allclose(gp.mean, mu, atol=1e-8)
    np.testing.assert_allclose(gp.var, var, atol=1e-8)


def test_duplicates_without_noise_use_jitter_and_stay_sound():
    gp = GridGP(SE(l_mm=4), GRID, noise_std=0.0)
    for _ in range(5):
        gp.add([1.0, 2.0], 1.0)
    assert gp.jitter[1:].max() > 0
    assert np.all(gp.var >= 0)
    assert np.all(np.isfinite(gp.mean))


def test_variance_after_is_exact_fantasy():
    gp = GridGP(SEOU(), GRID, noise_std=1e-2)
    gp.add([0.0, 0.0], 1.0)
    P = np.array([[3.0, 1.0], [-4.0, 2.0]])
    fantasy = gp.variance_after(P)
    g2 = gp.copy()
    for p in P:
        g2.add(p, 123.0)  # value does not matter
    np.testing.assert_allclose(fantasy, g2.var, atol=1e-10)
    assert gp.n == 1  # unchanged


def test_tp_training_R_refits():
    gp = GridGP(TP(R_mm=None), GRID, noise_std=1e-2)
    gp.add([0, 0], 1.0)
    gp.add([5, 0], 0.0)
    gp.add([-8, 6], 0.5)
    R = np.sqrt(((gp.X[:, None] - gp.X[None]) ** 2).sum(-1)).max()
    assert gp.kernel.R_mm == pytest.approx(R)
    mu, _ = dense_posterior(gp.kernel, gp.X, gp.y, GRID, gp.noise_var, 0.0)
    np.testing.assert_allclose(gp.mean, mu, atol=1e-8)


def test_float32_storage_is_close_to_float64():
    rng = np.random.default_rng(5)
    X = rng.uniform(-10, 10, size=(40, 2))
    y = rng.normal(size=40)
    a = GridGP(SEOU(), GRID, noise_std=1e-2)
    b = GridGP(SEOU(), GRID, noise_std=1e-2, storage="float32")
    for x, v in zip(X, y):
        a.add(x, v)
        b.add(x, v)
    assert b.grid_rows().dtype == np.float32
    np.testing.assert_allclose(b.var, a.var, atol=1e-5)
    np.testing.assert_allclose(b.mean, a.mean, atol=1e-4)
    with pytest.raises(ValueError, match="storage"):
        GridGP(SEOU(), GRID, storage="half")


@pytest.mark.parametrize("kernel", [SEOU(), TP()], ids=repr)
def test_per_probe_extra_noise_equals_dense_and_survives_refit(kernel):
    rng = np.random.default_rng(5)
    X = rng.uniform(-10, 10, size=(12, 2))
    y = rng.normal(size=12)
    e = np.where(rng.random(12) < 0.4, rng.uniform(0.1, 2.0, 12), 0.0)
    gp = GridGP(kernel, GRID, noise_std=0.05, prior_mean=0.3, capacity=4)
    for x, v, ei in zip(X, y, e):
        gp.add(x, v, ei)
    K = gp.kernel(X) + np.diag(0.05**2 + e)
    Ks = gp.kernel(X, GRID)
    mu = 0.3 + Ks.T @ np.linalg.solve(K, y - 0.3)
    np.testing.assert_allclose(gp.mean, mu, atol=1e-8)
    np.testing.assert_array_equal(gp.extra_noise_var, e)
    mean = gp.mean.copy()
    gp.refit()
    np.testing.assert_allclose(gp.mean, mean, atol=1e-10)
    with pytest.raises(ValueError, match="extra_noise_var"):
        gp.add((0.0, 0.0), 1.0, -1.0)


def test_zero_extra_noise_is_bit_identical():
    rng = np.random.default_rng(6)
    a, b = (GridGP(SEOU(), GRID, noise_std=1e-3, prior_mean=0.5) for _ in range(2))
    for x, v in zip(rng.uniform(-10, 10, size=(15, 2)), rng.normal(size=15)):
        a.add(x, v)
        b.add(x, v, 0.0)
    assert a.mean.tobytes() == b.mean.tobytes() and a.var.tobytes() == b.var.tobytes()


def test_a_fantasised_duplicate_probe_gets_the_jitter_a_real_one_gets():
    # no model noise: a second probe at the same point needs jitter; the fantasy and the real
    # update follow one numerical policy, so their variances agree
    gp = GridGP(SEOU(), GRID, noise_std=0.0)
    gp.add([1.0, 2.0], 1.0)
    fantasy = gp.variance_after(np.array([[1.0, 2.0], [1.0, 2.0]]))
    g2 = gp.copy()
    g2.add([1.0, 2.0], 1.0)
    g2.add([1.0, 2.0], 1.0)
    assert g2.jitter[1:].min() > 0
    np.testing.assert_allclose(fantasy, g2.var, atol=1e-12)
