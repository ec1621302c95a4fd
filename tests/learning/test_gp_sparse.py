"""The sparse (VFE/DTC) predictor against scikit-learn's exact GP: identical when the
inducing points are the training points, within 1.5x the exact held-out RMSE with m < n,
and the single-query bank equal to the batch prediction."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gp.kernels import make_kernel
from lfd_drake.learning.gp.sparse import SparseGP, SparseGPBank, exact_gp, select_inducing


def _data(n=120, seed=0):
    r = np.random.default_rng(seed)
    X = r.uniform(-2, 2, size=(n, 3))
    y = np.sin(2 * X[:, 0]) + 0.3 * X[:, 1] * X[:, 2] + 0.05 * r.normal(size=n)
    return X, y


@pytest.mark.parametrize("kind", ["se", "periodic"])
def test_inducing_points_at_the_training_points_give_the_exact_gp(kind):
    X, y = _data(80)
    gp = SparseGP(kind, inducing="all", n_subset=80, max_iter=50).fit(X, y)
    exact = exact_gp(gp.kernel_, X, y)
    Xt = np.random.default_rng(5).uniform(-2, 2, size=(25, 3))
    mean, std = gp.predict(Xt, return_std=True)
    mean_e, std_e = exact.predict(Xt, return_std=True)
    # Equal up to the jitter K_mm needs to factorise (its condition number is ~1e15 here).
    np.testing.assert_allclose(mean, mean_e, atol=1e-5)
    np.testing.assert_allclose(std, std_e, atol=1e-5)
    m1, s1 = gp.predict_one(Xt[3])
    assert m1 == pytest.approx(mean_e[3], abs=1e-5) and s1 == pytest.approx(std_e[3], abs=1e-5)


def test_latent_std_excludes_the_noise():
    X, y = _data(60)
    gp = SparseGP("se", inducing="all", n_subset=60, max_iter=30).fit(X, y)
    _, s_y = gp.predict(X[:5], return_std=True)
    _, s_f = gp.predict(X[:5], return_std=True, include_noise=False)
    np.testing.assert_allclose(s_y ** 2, s_f ** 2 + gp.noise_, rtol=1e-9)


@pytest.mark.parametrize("kind", ["se", "periodic"])
def test_sparse_rmse_within_1p5_of_the_exact_gp(kind):
    X, y = _data(700, seed=1)
    Xt, yt = _data(200, seed=2)
    gp = SparseGP(kind, n_inducing=60, n_subset=150, max_iter=40).fit(X, y)
    exact = exact_gp(gp.kernel_, X, y)
    rmse = np.sqrt(np.mean((gp.predict(Xt) - yt) ** 2))
    rmse_exact = np.sqrt(np.mean((exact.predict(Xt) - yt) ** 2))
    assert rmse <= 1.5 * rmse_exact, (rmse, rmse_exact)


@pytest.mark.parametrize("kind", ["se", "periodic"])
def test_bank_single_query_equals_batch_prediction(kind):
    X, y = _data(150)
    Z = select_inducing(X, 30, "random", 0)
    gps = [SparseGP(kind, inducing=Z, n_subset=60, max_iter=20, random_state=s).fit(X, y * s)
           for s in (1, 2, 3)]
    bank = SparseGPBank(gps)
    Xt = np.random.default_rng(7).uniform(-2, 2, size=(10, 3))
    for p, gp in enumerate(gps):
        mean, std = gp.predict(Xt, return_std=True)
        got = np.array([bank.predict_one(x)[0][p] for x in Xt])
        got_s = np.array([bank.predict_one(x)[1][p] for x in Xt])
        np.testing.assert_allclose(got, mean, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(got_s, std, rtol=1e-9, atol=1e-10)


def test_fit_is_deterministic_for_a_seed():
    X, y = _data(200)
    a = SparseGP("se", n_inducing=20, n_subset=50, max_iter=20, random_state=3).fit(X, y)
    b = SparseGP("se", n_inducing=20, n_subset=50, max_iter=20, random_state=3).fit(X, y)
    np.testing.assert_array_equal(a.alpha_, b.alpha_)
    np.testing.assert_array_equal(a.inducing_points_, b.inducing_points_)


def test_kmeans_inducing_points():
    X, _ = _data(200)
    Z = select_inducing(X, 15, "kmeans", 0)
    assert Z.shape == (15, 3) and np.all(np.isfinite(Z))


def test_clear_errors():
    X, y = _data(50)
    with pytest.raises(ValueError, match="at least 5 training samples"):
        SparseGP("se").fit(X[:3], y[:3])
    bad = y.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="finite"):
        SparseGP("se").fit(X, bad)
    with pytest.raises(ValueError, match="kernel must be one of"):
        SparseGP("rq").fit(X, y)
    with pytest.raises(ValueError, match="PeriodicARD"):
        SparseGP(make_kernel("se", 3).k1.k2, optimize=False).fit(X, y)
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseGP().predict(X)
    a = SparseGP("se", n_inducing=10, n_subset=20, max_iter=5, random_state=0).fit(X, y)
    b = SparseGP("se", n_inducing=10, n_subset=20, max_iter=5, random_state=1).fit(X, y)
    with pytest.raises(ValueError, match="share the inducing points"):
        SparseGPBank([a, b])
