"""Lifting GMR (eqs. (2)-(3)): conditional means and variances, the per-tick fast path, role
merge and degenerate data."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_lifting_mixture

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.lifting import LEADER, LiftingGMR, fit_role_mixture


def test_single_gaussian_conditional_mean_and_variance():
    mu = np.array([1.0, 0.2, -3.0])
    cov = np.array([[0.04, 0.01, -0.2], [0.01, 0.09, 0.3], [-0.2, 0.3, 4.0]])
    model = LiftingGMR(GMR.from_params([1.0], mu[None], cov[None]), mode="input")
    x, xd, f = 1.1, 0.05, -2.0
    q = model.query(x, xd, f)
    ii = [0, 2]
    s_ii = cov[np.ix_(ii, ii)]
    a = cov[1, ii] @ np.linalg.inv(s_ii)
    assert q["xd_hat"] == pytest.approx(mu[1] + a @ (np.array([x, f]) - mu[ii]), abs=1e-12)
    assert q["xd_var"] == pytest.approx(cov[1, 1] - a @ cov[ii, 1], abs=1e-12)
    jj = [1, 2]
    b = cov[0, jj] @ np.linalg.inv(cov[np.ix_(jj, jj)])
    assert q["x_hat"] == pytest.approx(mu[0] + b @ (np.array([xd, f]) - mu[jj]), abs=1e-12)
    # one component: the joint weighting gives the same conditional means
    qj = LiftingGMR(model.gmr, mode="joint").query(x, xd, f)
    assert qj["xd_hat"] == pytest.approx(q["xd_hat"], abs=1e-12)
    from scipy.stats import multivariate_normal

    assert q["log_likelihood"] == pytest.approx(
        multivariate_normal(mu, cov).logpdf([x, xd, f]), abs=1e-10)

def test_gmr_matches_gmr_package_onrandom_lifting_mixture():
    from gmr import GMM

    rng = np.random.default_rng(5)
    g = random_lifting_mixture(rng)
    ref = GMM(n_components=4, priors=g.weights_, means=g.means_, covariances=g.covariances_)
    model = LiftingGMR(g, mode="input")
    pts = g.means_[rng.integers(0, 4, 20)] + rng.normal(0, 1, (20, 3)) * [0.05, 0.05, 1.0]
    want_v = ref.predict(np.array([0, 2]), pts[:, [0, 2]])[:, 0]
    want_x = ref.predict(np.array([1, 2]), pts[:, [1, 2]])[:, 0]
    got = [model.query(*p) for p in pts]
    np.testing.assert_allclose([q["xd_hat"] for q in got], want_v, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose([q["x_hat"] for q in got], want_x, rtol=1e-9, atol=1e-12)
    # conditional variance against gmr's condition() (moment-matched mixture) per sample
    for p, q in zip(pts[:5], got[:5], strict=True):
        mvn = ref.condition(np.array([0, 2]), p[[0, 2]]).to_mvn()
        assert q["xd_hat"] == pytest.approx(mvn.mean[0], rel=1e-9)
        assert q["xd_var"] == pytest.approx(mvn.covariance[0, 0], rel=1e-7)

def test_tick_fast_path_equals_query():
    """The per-tick (5K x 10) mat-vec path gives the same numbers as the reference query."""
    rng = np.random.default_rng(6)
    g = random_lifting_mixture(rng)
    pts = g.means_[rng.integers(0, 4, 50)] + rng.normal(0, 1, (50, 3)) * [0.1, 0.1, 3.0]
    w = rng.dirichlet(np.ones(4))
    for mode in ("input", "joint", "mixed"):
        model = LiftingGMR(g, mode=mode)
        for p in pts:
            q = model.query(*p)
            t = model.tick(*p)
            np.testing.assert_allclose(t, [q["xd_hat"], q["x_hat"], q["p_leader"],
                                           q["log_likelihood"]], rtol=1e-9, atol=1e-9)
            qw = model.query(*p, weights=w)
            tw = model.tick(*p, weights=w)
            assert tw[0] == pytest.approx(qw["xd_hat"], abs=1e-10)
            assert tw[1] == pytest.approx(qw["x_hat"], abs=1e-10)
        np.testing.assert_allclose(model.log_likelihood_many(pts),
                                   [model.log_likelihood(p) for p in pts], rtol=1e-12)

def test_role_split_and_merge_priors():
    rng = np.random.default_rng(1)
    lead = [np.column_stack([np.linspace(0.8, 1.1, 200), rng.normal(0.2, 0.02, 200),
                             rng.normal(-4, 0.5, 200)])]
    foll = [np.column_stack([np.linspace(0.8, 1.1, 200), rng.normal(0.2, 0.02, 200),
                             rng.normal(5, 0.5, 200)])]
    g = fit_role_mixture(lead, foll, n_components=2, random_state=0)
    assert g.weights_[g.component_source_ == LEADER].sum() == pytest.approx(0.5)
    m = LiftingGMR(g, mode="joint")
    assert m.query(0.95, 0.2, -4.0)["p_leader"] > 0.99
    assert m.query(0.95, 0.2, 5.0)["p_leader"] < 0.01

def test_too_few_samples_and_degenerate_data():
    few = [np.zeros((2, 3)) + [0.8, 0.0, 0.0]]
    with pytest.raises(ValueError, match="fewer samples"):
        fit_role_mixture(few, few, n_components=3)
    with pytest.raises(ValueError, match="empty"):
        fit_role_mixture([], few, n_components=1)
    # constant columns (degenerate covariance) are regularised and stay usable
    flat = [np.column_stack([np.full(50, 0.8), np.zeros(50), np.linspace(-1, 1, 50)])]
    g = fit_role_mixture(flat, flat, n_components=1, covariance_reg=1e-5)
    q = LiftingGMR(g).query(0.8, 0.0, 0.3)
    assert np.isfinite(q["xd_hat"]) and np.isfinite(q["log_likelihood"])
