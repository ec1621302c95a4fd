"""The periodic ARD kernel of seed 002 against GPy's StdPeriodic (test oracle only), its
analytic gradient against finite differences, and its use inside scikit-learn's GP."""

from __future__ import annotations

import GPy
import numpy as np
import pytest
from sklearn.base import clone
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ExpSineSquared, WhiteKernel

from lfd_drake.learning.gp.kernels import PeriodicARD, make_kernel, periodic_ard, se_ard


def _points(n=7, d=3, seed=0):
    return np.random.default_rng(seed).normal(scale=1.5, size=(n, d))


def test_values_equal_gpy_std_periodic_with_the_documented_mapping():
    # theta1 = variance, lambda_d = period, l_d = lengthscale (ARD1 = ARD2 = True).
    X, Y = _points(), _points(5, seed=1)
    amp, ls, per = 1.7, [0.5, 1.2, 2.0], [1.0, 3.0, 0.7]
    ours = PeriodicARD(amp, ls, per)
    gpy = GPy.kern.StdPeriodic(3, variance=amp, period=per, lengthscale=ls, ARD1=True,
                               ARD2=True)
    np.testing.assert_allclose(ours(X), gpy.K(X), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ours(X, Y), gpy.K(X, Y), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ours.diag(X), gpy.Kdiag(X), rtol=1e-12)


def test_value_by_hand():
    # One pair in 2-D: exp(-1/2 [(sin(pi*0.5/2)/1)^2 + (sin(pi*1/4)/0.5)^2]) * 2.
    k = PeriodicARD(2.0, [1.0, 0.5], [2.0, 4.0])
    val = k(np.array([[0.5, 1.0]]), np.array([[0.0, 0.0]]))[0, 0]
    expect = 2.0 * np.exp(-0.5 * (np.sin(np.pi / 4) ** 2 + (np.sin(np.pi / 4) / 0.5) ** 2))
    assert val == pytest.approx(expect, rel=1e-14)


def test_isotropic_form_is_expsinesquared_with_twice_the_length_scale():
    # sklearn: exp(-2 sin^2(pi d / p) / l^2); the paper: exp(-1/2 sin^2 / l^2).
    X = _points(6, 1)
    np.testing.assert_allclose(PeriodicARD(1.0, 0.7, 1.3)(X),
                               ExpSineSquared(length_scale=1.4, periodicity=1.3)(X), rtol=1e-12)


@pytest.mark.parametrize("kernel", [
    PeriodicARD(1.7, [0.5, 1.2, 2.0], [1.0, 3.0, 0.7]),
    PeriodicARD(0.8, 0.9, 2.5),                                    # shared l and lambda
    PeriodicARD(1.3, [0.5, 1.2, 2.0], 1.5, periodicity_bounds="fixed"),
    make_kernel("periodic", 3),
])
def test_gradient_equals_finite_differences(kernel):
    X = _points()
    K, G = kernel(X, eval_gradient=True)
    theta = kernel.theta
    assert G.shape == (7, 7, theta.size)
    eps = 1e-6
    for i in range(theta.size):
        e = np.zeros_like(theta)
        e[i] = eps
        fd = (kernel.clone_with_theta(theta + e)(X) - kernel.clone_with_theta(theta - e)(X)) \
            / (2 * eps)
        np.testing.assert_allclose(G[..., i], fd, atol=1e-8, err_msg=f"hyperparameter {i}")


def test_hyperparameters_bounds_and_clone():
    k = periodic_ard(4)
    names = [h.name for h in k.hyperparameters]
    assert names == ["amplitude", "length_scale", "periodicity"]
    assert k.theta.size == 1 + 4 + 4 and k.bounds.shape == (9, 2)
    assert k.is_stationary()
    c = clone(k)
    np.testing.assert_array_equal(c.theta, k.theta)
    fixed = PeriodicARD(1.0, [1.0, 1.0], [2.0, 2.0], amplitude_bounds="fixed")
    assert fixed.theta.size == 4


def test_learns_the_period_inside_gaussian_process_regressor():
    x = np.linspace(0, 6, 80)[:, None]
    y = np.sin(2 * np.pi * x[:, 0] / 1.5) + 0.01 * np.random.default_rng(0).normal(size=80)
    # The marginal likelihood is multimodal in the period (from 1.3 or 1.6 L-BFGS-B runs
    # off to a flat kernel); started within a few per cent it finds the true one.
    gpr = GaussianProcessRegressor(PeriodicARD(1.0, 1.0, 1.45) + WhiteKernel(1e-2),
                                   random_state=0).fit(x, y)
    assert gpr.kernel_.k1.periodicity == pytest.approx(1.5, rel=0.02)
    # Periodic extrapolation a period beyond the data.
    xt = np.linspace(7, 8, 20)[:, None]
    assert np.abs(gpr.predict(xt) - np.sin(2 * np.pi * xt[:, 0] / 1.5)).max() < 0.1


def test_errors_name_the_argument():
    with pytest.raises(ValueError, match="length_scale has 2 entries"):
        PeriodicARD(1.0, [1.0, 1.0], 1.0)(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="periodicity must be a positive"):
        PeriodicARD(1.0, 1.0, -1.0)(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="kernel must be one of"):
        make_kernel("matern", 2)
    assert "RBF" in repr(se_ard(2))
