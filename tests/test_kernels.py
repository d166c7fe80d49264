import math

import numpy as np
import pytest

from rasec_opt.kernels import OU, SE, SEOU, TP, kernel_from_spec

KERNELS = [
    SE(l_mm=4.0),
    SE(l_mm=2.0, sigma_f=1.5),
    OU(l_mm=4.0),
    TP(),
    TP(normalized=False),
    TP(R_mm=30.0),
    SEOU(),
    SEOU(alpha=1.0, beta=1.0),
    SE(l_mm=3.0) * OU(l_mm=5.0),
    2.0 * SEOU(),
]


def _points(n=40, seed=0, half=25.0):
    return np.random.default_rng(seed).uniform(-half, half, size=(n, 2))


@pytest.mark.parametrize("kernel", KERNELS, ids=repr)
def test_symmetric(kernel):
    X = _points()
    K = kernel(X)
    np.testing.assert_allclose(K, K.T, atol=1e-12)


@pytest.mark.parametrize("kernel", KERNELS, ids=repr)
def test_positive_semidefinite(kernel):
    X = _points(60, seed=1)
    K = kernel(X)
    ev = np.linalg.eigvalsh(K)
    assert ev.min() >= -1e-8 * ev.max()


@pytest.mark.parametrize("kernel", KERNELS, ids=repr)
def test_diag_matches_matrix(kernel):
    X = _points(15, seed=2)
    np.testing.assert_allclose(kernel.diag(X), np.diag(kernel(X)), rtol=1e-12)


def test_values_against_formulas():
    a, b = np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])  # r = 5
    r = 5.0
    assert SE(l_mm=4, sigma_f=2)(a, b)[0, 0] == pytest.approx(4 * math.exp(-r**2 / 32))
    assert OU(l_mm=4)(a, b)[0, 0] == pytest.approx(math.exp(-r / 4))
    R = 50 * math.sqrt(2)
    tp = 2 * r**2 * math.log(r) - (1 + 2 * math.log(R)) * r**2 + R**2
    assert TP(normalized=False)(a, b)[0, 0] == pytest.approx(tp)
    assert TP()(a, b)[0, 0] == pytest.approx(tp / R**2)
    k = SEOU(sigma_f=1.2, l1_mm=4, l2_mm=3.5, alpha=0.3, beta=0.7)
    want = 1.44 * math.exp(-0.3 * r**2 / 32 - 0.7 * r / 3.5)
    assert k(a, b)[0, 0] == pytest.approx(want)


def test_seou_is_product_of_se_and_ou():
    X = _points(20, seed=3)
    k = SEOU(sigma_f=1.3, alpha=0.4, beta=0.2)
    np.testing.assert_allclose(k(X), k.as_product()(X), rtol=1e-12)


def test_tp_is_zero_beyond_R():
    a, b = np.array([[0.0, 0.0]]), np.array([[40.0, 0.0]])
    assert TP(R_mm=30.0)(a, b)[0, 0] == 0.0


def test_kernel_spec_errors_name_the_key():
    with pytest.raises(ValueError, match="l_mm"):
        kernel_from_spec("SE", {"l_mm": -1})
    with pytest.raises(ValueError, match="unknown kernel parameter"):
        kernel_from_spec("SE", {"length": 1})
    with pytest.raises(ValueError, match="expected one of"):
        kernel_from_spec("Matern", {})
