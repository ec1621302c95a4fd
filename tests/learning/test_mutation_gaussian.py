"""Tests that kill the mutants mutmut left alive in lfd_drake.learning.gaussian
(docs/mutation-testing.md): argument names in errors, the validation boundaries, exact
symmetry of returned covariances, stored constructor arguments, zero-weight components,
the per-tick weight path and shared weights over a batch. Oracle: scipy.stats."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from lfd_drake.learning.gaussian import (
    ConditionalMixture,
    MixtureDensity,
    QuadraticTerms,
    bhattacharyya_coefficient,
    gaussian_log_pdf,
    validate_mixture,
)


def _mix(seed=0, k=2, d=3):
    rng = np.random.default_rng(seed)
    mu = rng.normal(size=(k, d))
    cov = np.empty((k, d, d))
    for j in range(k):
        a = rng.normal(size=(d, d))
        cov[j] = a @ a.T + 0.5 * np.eye(d)
    w = rng.dirichlet(np.ones(k))
    return w, mu, cov


# ---------------------------------------------------------------- validate_mixture
def test_validate_mixture_names_each_argument():
    w, mu, cov = _mix()
    with pytest.raises(ValueError, match=r"^weights must have 1 dimension\(s\), got shape"):
        validate_mixture(w[None], mu, cov)
    with pytest.raises(ValueError, match=r"^means must have 2 dimension\(s\)"):
        validate_mixture(w, mu[0], cov)
    with pytest.raises(ValueError, match=r"^covariances must have 3 dimension\(s\)"):
        validate_mixture(w, mu, cov[0])
    with pytest.raises(ValueError, match=r"^weights contains NaN or inf$"):
        validate_mixture([np.nan, 1.0], mu, cov)
    with pytest.raises(ValueError, match=r"^weights must have shape \(2,\) to match means"):
        validate_mixture([1.0], mu, cov)
    with pytest.raises(ValueError, match=r"^covariances must have shape \(2, 3, 3\)"):
        validate_mixture(w, mu, cov[:, :2, :2])
    with pytest.raises(ValueError, match=r"^weights must be >= 0"):
        validate_mixture([1.5, -0.5], mu, cov)
    with pytest.raises(ValueError, match=r"^weights must sum to 1, got sum"):
        validate_mixture([0.5, 0.6], mu, cov)
    with pytest.raises(ValueError, match=r"^covariances must be symmetric"):
        bad = cov.copy()
        bad[0, 0, 1] += 1e-3
        validate_mixture(w, mu, bad)


def test_validate_mixture_dimension_error_lists_allowed_ndims():
    with pytest.raises(ValueError, match=r"^X must have 1 or 2 dimension\(s\), got shape"):
        gaussian_log_pdf(np.zeros((1, 1, 1)), np.zeros((1, 1)), np.ones((1, 1, 1)))


def test_validate_mixture_empty_and_one_dimensional():
    with pytest.raises(ValueError, match="^need at least one component and one dimension"):
        validate_mixture(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2, 2)))
    with pytest.raises(ValueError, match="^need at least one component and one dimension"):
        validate_mixture([1.0], np.zeros((1, 0)), np.zeros((1, 0, 0)))
    w, mu, cov = validate_mixture([1.0], [[0.5]], [[[2.0]]])  # D = 1 is valid
    assert mu.shape == (1, 1)


def test_validate_mixture_tolerances_and_renormalisation():
    _, mu, cov = _mix()
    w, _, _ = validate_mixture([0.0, 1.0], mu, cov)  # a zero weight is valid
    np.testing.assert_array_equal(w, [0.0, 1.0])
    w, _, _ = validate_mixture([0.25, 0.75 + 5e-7], mu, cov)  # within 1e-6: renormalised
    assert w.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(w, np.array([0.25, 0.75 + 5e-7]) / (1.0 + 5e-7), rtol=1e-15)
    with pytest.raises(ValueError, match="sum to 1"):
        validate_mixture([0.25, 0.75 + 2e-6], mu, cov)


def test_validate_mixture_symmetrises_exactly_within_tolerance():
    w, mu, cov = _mix()
    scale = np.abs(cov).max()
    bad = cov.copy()
    bad[1, 0, 2] += 5e-9 * scale  # below the 1e-8 relative tolerance: accepted
    _, _, out = validate_mixture(w, mu, bad)
    np.testing.assert_array_equal(out, np.swapaxes(out, 1, 2))
    np.testing.assert_allclose(out[1, 0, 2], cov[1, 0, 2] + 2.5e-9 * scale, rtol=1e-12)
    bad[1, 0, 2] += 2e-8 * scale  # beyond: rejected
    with pytest.raises(ValueError, match="symmetric"):
        validate_mixture(w, mu, bad)
    # relative tolerance: a small-scale covariance with a small-scale asymmetry is rejected
    tiny = 1e-6 * cov
    tiny[0, 0, 1] += 1e-6 * 1e-6 * scale
    with pytest.raises(ValueError, match="symmetric"):
        validate_mixture(w, mu, tiny)


# ---------------------------------------------------------------- gaussian_log_pdf
def test_gaussian_log_pdf_messages():
    _, mu, cov = _mix()
    with pytest.raises(ValueError, match=r"^means must have 2"):
        gaussian_log_pdf(np.zeros(3), mu[0], cov)
    with pytest.raises(ValueError, match=r"^covariances must have 3"):
        gaussian_log_pdf(np.zeros(3), mu, cov[0])
    with pytest.raises(ValueError, match=r"^X contains NaN"):
        gaussian_log_pdf([np.nan, 0.0, 0.0], mu, cov)
    with pytest.raises(ValueError, match=r"^covariances must have shape \(2, 3, 3\), got"):
        gaussian_log_pdf(np.zeros(3), mu, cov[:, :2, :2])
    with pytest.raises(ValueError, match=r"^X must have 3 columns \(features\)"):
        gaussian_log_pdf(np.zeros(2), mu, cov)
    with pytest.raises(ValueError, match=r"^covariance of component 0 is not positive definite"):
        gaussian_log_pdf(np.zeros(3), mu, -cov)


# ---------------------------------------------------------------- MixtureDensity
def test_mixture_density_messages_and_zero_weights():
    w, mu, cov = _mix()
    with pytest.raises(ValueError, match=r"^weights must have 1"):
        MixtureDensity(w[None], mu, cov)
    with pytest.raises(ValueError, match=r"^means must have 2"):
        MixtureDensity(w, mu[0], cov)
    with pytest.raises(ValueError, match=r"^covariances must have 3"):
        MixtureDensity(w, mu, cov[0])
    with pytest.raises(ValueError):
        MixtureDensity(w, mu, cov[:1])
    with pytest.raises(ValueError):
        MixtureDensity(w[:1], mu, cov)
    with pytest.raises(ValueError, match=r"^covariance of component 1 is not positive"):
        MixtureDensity(w, mu, np.stack([cov[0], -cov[1]]))
    z = np.array([0.1, -0.2, 0.3])
    ref = np.log(w[1] * multivariate_normal(mu[1], cov[1]).pdf(z))
    md = MixtureDensity([0.0, 1.0], mu, cov)
    assert md.log_pdf(z) == pytest.approx(ref / w[1] * 0 + np.log(
        multivariate_normal(mu[1], cov[1]).pdf(z)), rel=1e-10)


def test_mixture_density_many_rows_shift_per_row():
    w, mu, cov = _mix()
    md = MixtureDensity(w, mu, cov)
    Z = np.array([[0.0, 0.0, 0.0], [40.0, -40.0, 40.0]])  # second row far in the tail
    ref = [np.log(sum(w[j] * np.exp(multivariate_normal(mu[j], cov[j]).logpdf(z)
                                     - multivariate_normal(mu[0], cov[0]).logpdf(z))
                      for j in range(2))) + multivariate_normal(mu[0], cov[0]).logpdf(z)
           for z in Z]
    np.testing.assert_allclose(md.log_pdf_many(Z), ref, rtol=1e-9)
    np.testing.assert_allclose(md.log_pdf_many(Z.astype(int)), md.log_pdf_many(Z))


# ---------------------------------------------------------------- QuadraticTerms
def test_quadratic_terms_checks():
    with pytest.raises(ValueError, match=r"^n_features must be >= 1, got 0$"):
        QuadraticTerms(0)
    q1 = QuadraticTerms(1)
    assert q1.W.shape == (0, q1.n_phi)
    sl = q1.add_linear([[2.0]], [1.0], [0])
    np.testing.assert_allclose(q1(3.0)[sl], [7.0])
    q = QuadraticTerms(3)
    for bad in ([], [-1], [3], [0, 0]):
        with pytest.raises(ValueError, match=r"^idx must be distinct dimensions in \[0, 3\)"):
            q.add_linear(np.ones((1, max(len(bad), 1))), [0.0], bad)
    q.add_linear([[1.0]], [0.0], [[1]])  # nested idx is flattened
    with pytest.raises(ValueError, match=r"^A must be \(K, 2\) and b \(K,\)"):
        q.add_linear(np.ones((1, 3)), [0.0], [0, 1])
    with pytest.raises(ValueError, match=r"^A must be"):
        q.add_linear(np.ones(2), [0.0], [0, 1])
    with pytest.raises(ValueError, match=r"^A must be"):
        q.add_linear(np.ones((1, 2)), [0.0, 1.0], [0, 1])


# ---------------------------------------------------------------- ConditionalMixture
def test_conditional_mixture_stores_arguments_and_zero_weights():
    w, mu, cov = _mix()
    cm = ConditionalMixture([1.0, 0.0], mu, cov, [0, 1], [2], reg=0.25)
    assert cm.reg == 0.25
    np.testing.assert_array_equal(cm.weights, [1.0, 0.0])
    assert cm.log_weights[1] == -np.inf and cm.log_weights[0] == 0.0
    np.testing.assert_allclose(cm.means, mu)
    np.testing.assert_allclose(cm.covariances, cov + 0.25 * np.eye(3))
    np.testing.assert_array_equal(cm.in_idx, [0, 1])
    np.testing.assert_array_equal(cm.out_idx, [2])
    assert (cm.n_components, cm.d_in, cm.d_out) == (2, 2, 1)
    np.testing.assert_allclose(cm.responsibilities(np.array([0.3, -0.1])), [1.0, 0.0])
    with pytest.raises(ValueError, match=r"^reg must be a finite number >= 0, got -1"):
        ConditionalMixture(w, mu, cov, [0, 1], [2], reg=-1.0)
    with pytest.raises(ValueError, match=r"^reg must be"):
        ConditionalMixture(w, mu, cov, [0, 1], [2], reg=np.inf)
    with pytest.raises(ValueError, match=r"^input marginal covariance Sigma_ii of component 0"):
        ConditionalMixture(w, mu, np.stack([np.diag([1.0, 0.0, 1.0])] * 2), [0, 1], [2])


def test_conditional_mixture_index_checks():
    w, mu, cov = _mix()
    with pytest.raises(ValueError, match=r"^in_idx and out_idx must be non-empty, got \[\]"):
        ConditionalMixture(w, mu, cov, [], [2])
    with pytest.raises(ValueError, match=r"^in_idx and out_idx must be non-empty"):
        ConditionalMixture(w, mu, cov, [0], [])
    for ii, oo in (([-1], [2]), ([0], [3]), ([3], [0])):
        with pytest.raises(ValueError, match=r"^indices must lie in \[0, 3\)"):
            ConditionalMixture(w, mu, cov, ii, oo)
    cm = ConditionalMixture(w, mu, cov, [[0], [1]], 2)  # nested / scalar indices flattened
    assert (cm.d_in, cm.d_out) == (2, 1)


def test_conditional_covariances_are_exactly_symmetric():
    w, mu, cov = _mix(3, k=3, d=5)
    cm = ConditionalMixture(w, mu, cov, [0, 1], [2, 3, 4])
    np.testing.assert_array_equal(cm.cond_cov, np.swapaxes(cm.cond_cov, 1, 2))
    X = np.random.default_rng(1).normal(size=(6, 2))
    _, c = cm.predict(X)
    np.testing.assert_array_equal(c, np.swapaxes(c, 1, 2))


def test_input_checks_messages():
    w, mu, cov = _mix()
    cm = ConditionalMixture(w, mu, cov, [0, 1], [2])
    with pytest.raises(ValueError, match=r"^x_in contains NaN or inf$"):
        cm.predict([np.nan, 0.0])
    with pytest.raises(ValueError, match=r"^x_in contains NaN or inf$"):
        cm.single_terms([np.nan, 0.0])
    with pytest.raises(ValueError, match=r"^x_in must be \(d_in,\)=\(2,\) or \(N, 2\)"):
        cm.predict(np.zeros((1, 1, 2)))
    m1, _ = cm.predict([0, 1])  # integers accepted
    m2, _ = cm.predict([0.0, 1.0])
    np.testing.assert_allclose(m1, m2)


def test_weights_from_log_marginal_matches_responsibilities():
    w, mu, cov = _mix(2, k=3)
    cm = ConditionalMixture(w, mu, cov, [0, 1], [2])
    x = np.array([0.4, -0.7])
    h = cm.weights_from_log_marginal(cm.log_marginal(x))
    np.testing.assert_allclose(h, cm.responsibilities(x), rtol=1e-12)
    ref = np.array([w[j] * multivariate_normal(mu[j, :2], cov[j, :2, :2]).pdf(x)
                    for j in range(3)])
    np.testing.assert_allclose(h, ref / ref.sum(), rtol=1e-10)
    far = cm.weights_from_log_marginal(np.array([-2000.0, -2001.0, -2005.0]))
    assert np.all(np.isfinite(far)) and far.sum() == pytest.approx(1.0)


def test_shared_weights_broadcast_over_a_batch_and_mean_uses_them():
    w, mu, cov = _mix(4, k=2)
    cm = ConditionalMixture(w, mu, cov, [0], [1, 2])
    X = np.array([[0.1], [-0.3], [0.8]])
    h = np.array([0.3, 0.7])
    mean, c = cm.predict(X, weights=h)
    for n in range(3):
        m1, c1 = cm.predict(X[n], weights=h)
        np.testing.assert_allclose(mean[n], m1, rtol=1e-12)
        np.testing.assert_allclose(c[n], c1, rtol=1e-12)
    np.testing.assert_allclose(cm.mean(X, weights=h), mean, rtol=1e-12)


def test_bhattacharyya_coefficient_known_values():
    assert bhattacharyya_coefficient([0.0], 1.0, [0.0], 1.0) == pytest.approx(1.0)
    # 1-D: D_B = (m1-m2)^2 / (4 (s1+s2)) + 0.5 ln((s1+s2) / (2 sqrt(s1 s2)))
    s1, s2, dm = 1.0, 4.0, 2.0
    d_b = dm**2 / (4 * (s1 + s2)) + 0.5 * np.log((s1 + s2) / (2 * np.sqrt(s1 * s2)))
    assert bhattacharyya_coefficient([dm], s1, [0.0], s2) == pytest.approx(np.exp(-d_b))
    c1, c2 = np.diag([1.0, 2.0]), np.array([[2.0, 0.5], [0.5, 1.0]])
    m1, m2 = np.array([1, 0]), np.array([0, 2])
    c = 0.5 * (c1 + c2)
    d = m1 - m2
    ref = 0.125 * d @ np.linalg.solve(c, d) + 0.5 * np.log(
        np.linalg.det(c) / np.sqrt(np.linalg.det(c1) * np.linalg.det(c2)))
    assert bhattacharyya_coefficient(m1, c1, m2, c2) == pytest.approx(np.exp(-ref), rel=1e-12)


def test_weight_checks_messages_and_single_sample_shapes():
    w, mu, cov = _mix(5, k=2)
    cm = ConditionalMixture(w, mu, cov, [0, 1], [2])
    x = np.array([0.2, -0.1])
    with pytest.raises(ValueError, match=r"^weights must have shape \(2,\), got \(2, 2\)$"):
        cm.predict(x, weights=np.full((2, 2), 0.5))
    with pytest.raises(ValueError, match=r"^weights must have shape \(2,\) or \(3, 2\), got"):
        cm.predict(np.zeros((3, 2)), weights=np.full((2, 2), 0.5))
    with pytest.raises(ValueError, match=r"^weights contain NaN or inf$"):
        cm.predict(x, weights=[np.nan, 1.0])
    with pytest.raises(ValueError, match=r"^weights must be non-negative and sum to 1 \(per"):
        cm.predict(x, weights=[0.7, 0.7])
    mean, c = cm.predict(x)
    assert mean.shape == (1,) and c.shape == (1, 1)
    assert cm.mean(x).shape == (1,)


def test_shared_weights_over_a_batch_with_two_inputs():
    w, mu, cov = _mix(6, k=2)
    cm = ConditionalMixture(w, mu, cov, [0, 1], [2])
    X = np.array([[0.1, 0.2], [-0.3, 0.4], [0.8, -0.5]])
    h = np.array([0.3, 0.7])
    mean, c = cm.predict(X, weights=h)
    for n in range(3):
        m1, c1 = cm.predict(X[n], weights=h)
        np.testing.assert_allclose(mean[n], m1, rtol=1e-12)
        np.testing.assert_allclose(c[n], c1, rtol=1e-12)


def test_mixture_density_rejects_negative_weights():
    _, mu, cov = _mix()
    with pytest.raises(ValueError, match=r"^weights must be"):
        MixtureDensity([1.5, -0.5], mu, cov)
    with pytest.raises(ValueError,
                       match=r"^weights \(1,\), means \(2, 3\) and covariances \(2, 3, 3\)"):
        MixtureDensity([1.0], mu, cov)


def test_integer_parameters_and_negative_weights_in_predict():
    w, mu, cov = validate_mixture([1], [[0]], [[[2]]])
    assert w.dtype == mu.dtype == cov.dtype == np.float64
    np.testing.assert_array_equal(cov, [[[2.0]]])
    wm, mum, covm = _mix(7, k=2)
    cm = ConditionalMixture(wm, mum, covm, [0, 1], [2])
    with pytest.raises(ValueError, match=r"^weights must be non-negative"):
        cm.predict([0.0, 0.0], weights=[1.5, -0.5])
