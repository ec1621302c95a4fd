"""Tests for lfd_drake.learning.gaussian and lfd_drake.learning.gmr."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from lfd_drake.learning.gaussian import ConditionalMixture, gaussian_log_pdf
from lfd_drake.learning.gmr import GMR, select_n_components
from lfd_drake.learning.serialization import ModelFileError, save_arrays


def random_mixture(seed: int, k: int = 3, d: int = 3):
    rng = np.random.default_rng(seed)
    weights = rng.dirichlet(np.ones(k) * 2.0)
    means = rng.normal(0.0, 2.0, size=(k, d))
    covs = []
    for _ in range(k):
        a = rng.normal(size=(d, d))
        covs.append(a @ a.T + 0.5 * np.eye(d))
    return weights, means, np.stack(covs)


# ------------------------------------------------------------ closed form
def test_single_gaussian_conditioning_hand_worked():
    # mu = [1, 2], Sigma = [[2, 1], [1, 3]].
    # Given x0 = 3: A = 1/2, b = 2 - 1/2 * 1 = 1.5, mean = 1.5 + 1.5 = 3.0,
    #   var = 3 - 1 * 1/2 = 2.5, log N(3; 1, 2) = -0.5 log(4 pi) - 4/4 = -2.2655121235.
    # Given x1 = 5: A = 1/3, mean = 1 + (5 - 2)/3 = 2.0, var = 2 - 1/3 = 5/3.
    w, mu, cov = [1.0], [[1.0, 2.0]], [[[2.0, 1.0], [1.0, 3.0]]]
    cm = ConditionalMixture(w, mu, cov, in_idx=[0], out_idx=[1])
    np.testing.assert_allclose(cm.A[0], [[0.5]], atol=1e-15)
    np.testing.assert_allclose(cm.b[0], [1.5], atol=1e-15)
    mean, var = cm.predict([3.0])
    np.testing.assert_allclose(mean, [3.0], atol=1e-14)
    np.testing.assert_allclose(var, [[2.5]], atol=1e-14)
    np.testing.assert_allclose(cm.log_marginal([3.0]), [-2.2655121234846454], atol=1e-12)

    cm2 = ConditionalMixture(w, mu, cov, in_idx=[1], out_idx=[0])
    mean, var = cm2.predict(np.array([5.0]))
    np.testing.assert_allclose(mean, [2.0], atol=1e-14)
    np.testing.assert_allclose(var, [[5.0 / 3.0]], atol=1e-14)


def test_reg_is_added_to_the_diagonal():
    w, mu, cov = [1.0], [[1.0, 2.0]], [[[2.0, 1.0], [1.0, 3.0]]]
    cm = ConditionalMixture(w, mu, cov, [0], [1], reg=1.0)
    # Sigma + I = [[3, 1], [1, 4]]: A = 1/3, var = 4 - 1/3.
    mean, var = cm.predict([4.0])
    np.testing.assert_allclose(mean, [2.0 + 3.0 / 3.0], atol=1e-14)
    np.testing.assert_allclose(var, [[4.0 - 1.0 / 3.0]], atol=1e-14)


def test_gaussian_log_pdf_matches_scipy():
    w, mu, cov = random_mixture(1)
    x = np.random.default_rng(2).normal(size=(20, 3))
    ours = gaussian_log_pdf(x, mu, cov)
    ref = np.stack([multivariate_normal(mu[k], cov[k]).logpdf(x) for k in range(3)], axis=1)
    np.testing.assert_allclose(ours, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(gaussian_log_pdf(x[0], mu, cov), ref[0], rtol=1e-12)


# ------------------------------------------------------------ gmr oracle
@pytest.mark.parametrize("in_idx", [[0], [0, 2], [2, 1]])
def test_gmr_matches_gmr_package(in_idx):
    gmr_pkg = pytest.importorskip("gmr")
    w, mu, cov = random_mixture(7)
    out_idx = [i for i in range(3) if i not in in_idx]  # gmr's output order: increasing
    x = np.random.default_rng(3).normal(0.0, 2.0, size=(50, len(in_idx)))
    ref = gmr_pkg.GMM(n_components=3, priors=w, means=mu, covariances=cov).predict(
        np.array(in_idx), x)
    model = GMR.from_params(w, mu, cov)
    ours = model.predict(x, in_idx, out_idx)
    np.testing.assert_allclose(ours, ref, rtol=1e-8, atol=1e-10)
    # Single-sample path agrees with the batch path.
    np.testing.assert_allclose(model.predict(x[4], in_idx), ours[4], rtol=1e-12)


def test_conditional_covariance_matches_gmr_package():
    gmr_pkg = pytest.importorskip("gmr")
    w, mu, cov = random_mixture(11)
    ref_gmm = gmr_pkg.GMM(n_components=3, priors=w, means=mu, covariances=cov)
    cm = ConditionalMixture(w, mu, cov, [0], [1, 2])
    xs = np.array([[-2.0], [0.3], [1.7]])
    means, covs = cm.predict(xs)
    for n, x in enumerate(xs):
        cond = ref_gmm.condition([0], x)
        np.testing.assert_allclose(cm.responsibilities(x), cond.priors, rtol=1e-8)
        np.testing.assert_allclose(cm.component_means(x), cond.means, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(cm.cond_cov, cond.covariances, rtol=1e-8, atol=1e-12)
        mvn = cond.to_mvn()
        np.testing.assert_allclose(means[n], mvn.mean, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(covs[n], mvn.covariance, rtol=1e-8, atol=1e-12)
        single_mean, single_cov = cm.predict(x)
        np.testing.assert_allclose(single_cov, covs[n], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(single_mean, means[n], rtol=1e-12, atol=1e-14)


def test_conditional_covariance_monte_carlo():
    # Independent of the gmr package: sample the joint, keep samples with x0 near x*.
    w, mu, cov = random_mixture(5, k=2, d=2)
    rng = np.random.default_rng(0)
    n = 2_000_000
    comp = rng.choice(2, size=n, p=w)
    z = np.empty((n, 2))
    for k in range(2):
        idx = comp == k
        z[idx] = rng.multivariate_normal(mu[k], cov[k], size=idx.sum())
    cm = ConditionalMixture(w, mu, cov, [0], [1])
    x_star = float(np.median(z[:, 0]))
    sel = np.abs(z[:, 0] - x_star) < 0.02
    assert sel.sum() > 5000
    mean, var = cm.predict([x_star])
    y = z[sel, 1]
    se = y.std() / np.sqrt(sel.sum())
    assert abs(y.mean() - mean[0]) < 5 * se + 0.01
    assert abs(y.var() - var[0, 0]) / var[0, 0] < 0.06


def test_weights_argument_and_shapes():
    w, mu, cov = random_mixture(2)
    cm = ConditionalMixture(w, mu, cov, [0, 1], [2])
    x = np.random.default_rng(0).normal(size=(5, 2))
    assert cm.log_marginal(x).shape == (5, 3)
    assert cm.component_means(x).shape == (5, 3, 1)
    h = cm.responsibilities(x)
    np.testing.assert_allclose(h.sum(axis=1), 1.0)
    m1, c1 = cm.predict(x, weights=h)
    m2, c2 = cm.predict(x)
    np.testing.assert_allclose(m1, m2)
    np.testing.assert_allclose(c1, c2)
    onehot = np.array([0.0, 1.0, 0.0])
    m3, c3 = cm.predict(x[0], weights=onehot)
    np.testing.assert_allclose(m3, cm.component_means(x[0])[1])
    np.testing.assert_allclose(c3, cm.cond_cov[1], atol=1e-12)
    with pytest.raises(ValueError, match="sum to 1"):
        cm.predict(x[0], weights=[0.5, 0.2, 0.2])
    # The per-tick fast path equals the general methods.
    log_m, m_k = cm.single_terms(x[1])
    np.testing.assert_allclose(log_m, cm.log_marginal(x[1]), rtol=1e-13)
    np.testing.assert_allclose(m_k, cm.component_means(x[1]), rtol=1e-13)
    np.testing.assert_allclose(log_m, cm.log_marginal(x)[1], rtol=1e-13)
    with pytest.raises(ValueError, match="NaN"):
        cm.single_terms([np.nan, 1.0])
    with pytest.raises(ValueError, match=r"shape \(2,\), got \(1, 2\)"):
        cm.single_terms(x[:1])


def test_shape_and_nan_errors():
    w, mu, cov = random_mixture(2)
    cm = ConditionalMixture(w, mu, cov, [0, 1], [2])
    with pytest.raises(ValueError, match=r"length d_in=2.*got shape \(3,\)"):
        cm.predict(np.zeros(3))
    with pytest.raises(ValueError, match=r"shape \(N, 2\), got \(4, 3\)"):
        cm.log_marginal(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="NaN"):
        cm.predict([np.nan, 0.0])
    with pytest.raises(ValueError, match="NaN"):
        cm.responsibilities([[0.0, np.inf]])
    with pytest.raises(ValueError, match="disjoint"):
        ConditionalMixture(w, mu, cov, [0, 1], [1])
    with pytest.raises(ValueError, match=r"covariances must have shape \(3, 3, 3\)"):
        ConditionalMixture(w, mu, cov[:, :2, :2], [0], [1])
    with pytest.raises(ValueError, match="NaN"):
        ConditionalMixture(w, np.where(mu > 0, np.nan, mu), cov, [0], [1])
    # A singular input block Sigma_ii is refused (reg=0 by default) ...
    with pytest.raises(ValueError, match="positive definite"):
        ConditionalMixture([1.0], [[0.0, 0.0, 0.0]],
                           [[[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]], [0, 1], [2])
    # ... and accepted once regularised.
    ConditionalMixture([1.0], [[0.0, 0.0, 0.0]],
                       [[[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]], [0, 1], [2],
                       reg=1e-6)


# --------------------------------------------------------------- GMR fit
def two_cluster_data(n_per: int = 200, seed: int = 0):
    rng = np.random.default_rng(seed)
    a = rng.multivariate_normal([0.0, 0.0], [[1.0, 0.8], [0.8, 1.0]], size=n_per)
    b = rng.multivariate_normal([8.0, -4.0], [[1.0, -0.5], [-0.5, 1.0]], size=n_per)
    return np.concatenate([a, b])


def test_fit_recovers_two_clusters_and_regresses():
    x = two_cluster_data()
    model = GMR(n_components=2, random_state=0).fit(x)
    assert model.n_components == 2 and model.random_state == 0  # args kept unchanged
    order = np.argsort(model.means_[:, 0])
    np.testing.assert_allclose(model.weights_[order], [0.5, 0.5], atol=1e-6)
    np.testing.assert_allclose(model.means_[order], [[0.0, 0.0], [8.0, -4.0]], atol=0.2)
    # Near cluster a the regression slope is ~0.8, near b ~ -0.5.
    y = model.predict(np.array([[0.0], [1.0], [8.0], [9.0]]), [0], [1])[:, 0]
    assert abs((y[1] - y[0]) - 0.8) < 0.15
    assert abs((y[3] - y[2]) + 0.5) < 0.15
    assert model.n_samples_ == 400
    assert model.regressor([0], [1]) is model.regressor([0])  # cached, default out_idx


def test_score_samples_matches_scipy():
    w, mu, cov = random_mixture(4)
    model = GMR.from_params(w, mu, cov)
    x = np.random.default_rng(1).normal(size=(10, 3))
    ref = logsumexp(np.stack([np.log(w[k]) + multivariate_normal(mu[k], cov[k]).logpdf(x)
                              for k in range(3)], axis=1), axis=1)
    np.testing.assert_allclose(model.score_samples(x), ref, rtol=1e-12)
    assert model.score(x) == pytest.approx(ref.mean(), rel=1e-12)


def test_bic_selects_two_components():
    x = two_cluster_data(seed=3)
    best, bics = select_n_components(x, [1, 2, 3, 4], random_state=0)
    assert best == 2
    assert bics[2] < bics[1]
    model = GMR(n_components="bic", bic_candidates=[1, 2, 3, 4], random_state=0).fit(x)
    assert model.n_components == "bic" and model.n_components_ == 2
    assert set(model.bic_) == {1, 2, 3, 4}


def test_fit_input_errors():
    with pytest.raises(ValueError, match=r"fewer samples \(2\) than components \(3\)"):
        GMR(n_components=3).fit(np.zeros((2, 2)))
    x = two_cluster_data(20)
    x[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        GMR(n_components=2).fit(x)
    with pytest.raises(ValueError, match="2-D"):
        GMR(n_components=1).fit(np.zeros(5))
    with pytest.raises(ValueError, match="n_components"):
        GMR(n_components="aic").fit(two_cluster_data(20))
    with pytest.raises(ValueError, match="lengths"):
        GMR(n_components=1).fit(two_cluster_data(20), lengths=[10, 10])


# ----------------------------------------------------------------- merge
def test_merge_scales_by_priors_and_keeps_labels():
    w1, mu1, cov1 = random_mixture(1, k=2, d=2)
    w2, mu2, cov2 = random_mixture(2, k=3, d=2)
    g1 = GMR.from_params(w1, mu1, cov1, n_samples=300)
    g2 = GMR.from_params(w2, mu2, cov2, n_samples=100)
    merged = GMR.merge([g1, g2], priors=[3.0, 1.0])
    np.testing.assert_allclose(merged.weights_.sum(), 1.0, atol=1e-15)
    np.testing.assert_allclose(merged.weights_, np.concatenate([0.75 * w1, 0.25 * w2]))
    np.testing.assert_array_equal(merged.component_source_, [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(merged.means_, np.concatenate([mu1, mu2]))
    # Default priors: sample counts (300:100) give the same mixture.
    np.testing.assert_allclose(GMR.merge([g1, g2]).weights_, merged.weights_)
    assert GMR.merge([g1, g2]).n_samples_ == 400
    # Per-source responsibilities add up the components of each source.
    x = np.array([[0.1], [1.5]])
    h = merged.responsibilities(x, [0])
    hs = merged.source_responsibilities(x, [0])
    np.testing.assert_allclose(hs, np.c_[h[:, :2].sum(1), h[:, 2:].sum(1)])
    np.testing.assert_allclose(hs.sum(axis=1), 1.0)
    with pytest.raises(ValueError, match="priors"):
        GMR.merge([g1, g2], priors=[1.0, -1.0])
    with pytest.raises(ValueError, match="same dimension"):
        GMR.merge([g1, GMR.from_params(*random_mixture(3, k=1, d=3))])


# ------------------------------------------------------------ save/load
def test_save_load_round_trip(tmp_path):
    x = two_cluster_data(50)
    model = GMR(n_components=2, random_state=4).fit(x)
    path = model.save(tmp_path / "gmr")
    assert path.suffix == ".npz"
    loaded = GMR.load(path)
    for attr in ("weights_", "means_", "covariances_", "component_source_"):
        np.testing.assert_array_equal(getattr(loaded, attr), getattr(model, attr))
    assert loaded.n_components == 2 and loaded.random_state == 4
    assert loaded.n_samples_ == 100
    q = np.linspace(-2, 10, 7)[:, None]
    np.testing.assert_array_equal(loaded.predict(q, [0]), model.predict(q, [0]))


def test_load_rejects_corrupt_and_foreign_files(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"this is not a zip file")
    with pytest.raises(ModelFileError):
        GMR.load(bad)
    with pytest.raises(FileNotFoundError):
        GMR.load(tmp_path / "missing.npz")
    # Wrong schema version.
    model = GMR.from_params(*random_mixture(0, k=2, d=2))
    path = model.save(tmp_path / "future.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(arrays["__header__"].tobytes().decode())
    header["schema_version"] = 999
    arrays["__header__"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    with pytest.raises(ModelFileError, match="schema_version"):
        GMR.load(path)
    # Other class, and a GMR file with missing arrays.
    other = save_arrays(tmp_path / "other.npz", "GMRa", {"x": np.zeros(2)})
    with pytest.raises(ModelFileError, match="expected a 'GMR'"):
        GMR.load(other)
    partial = save_arrays(tmp_path / "partial.npz", "GMR", {"weights": np.ones(1)})
    with pytest.raises(ModelFileError, match="invalid GMR"):
        GMR.load(partial)


def test_mixture_density_and_per_tick_helpers():
    """``MixtureDensity`` equals scipy's log-density; ``log_sum_exp`` / ``shifted_exp``
    equal scipy's logsumexp; ``QuadraticTerms`` reproduces Gaussian log-terms and linear
    maps of a sample with one mat-vec."""
    from lfd_drake.learning.gaussian import (
        MixtureDensity,
        QuadraticTerms,
        log_sum_exp,
        shifted_exp,
    )

    w, mu, cov = random_mixture(3, k=4, d=3)
    dens = MixtureDensity(w, mu, cov)
    rng = np.random.default_rng(0)
    pts = mu[rng.integers(0, 4, 20)] + rng.normal(0.0, 0.5, (20, 3))
    want = np.column_stack([np.log(w[k]) + multivariate_normal(mu[k], cov[k]).logpdf(pts)
                            for k in range(4)])
    np.testing.assert_allclose(dens.log_terms_many(pts), want, rtol=1e-10)
    np.testing.assert_allclose([dens.log_terms(p) for p in pts], want, rtol=1e-10)
    np.testing.assert_allclose(dens.log_pdf_many(pts), logsumexp(want, axis=1), rtol=1e-10)
    assert dens.log_pdf(pts[0]) == pytest.approx(logsumexp(want[0]), rel=1e-12)
    assert log_sum_exp(np.array([-np.inf, -np.inf])) == -np.inf
    e, total, log_total = shifted_exp(want[0])
    assert log_total == pytest.approx(logsumexp(want[0]), rel=1e-12)
    np.testing.assert_allclose(e / total, np.exp(want[0] - logsumexp(want[0])), rtol=1e-12)
    terms = QuadraticTerms(3)
    joint = terms.add_log_gaussians(np.log(w), mu, cov, [0, 1, 2])
    marg = terms.add_log_gaussians(np.log(w), mu, cov, [2, 0])
    lin = terms.add_linear(np.arange(8.0).reshape(4, 2), np.ones(4), [0, 2])
    assert terms.W.shape == (12, 10)
    for p in pts[:5]:
        out = terms(*p)
        np.testing.assert_allclose(out[joint], dens.log_terms(p), rtol=1e-9)
        want_m = [np.log(w[k]) + multivariate_normal(mu[k][[0, 2]], cov[k][np.ix_([0, 2],
                  [0, 2])]).logpdf(p[[0, 2]]) for k in range(4)]
        np.testing.assert_allclose(out[marg], want_m, rtol=1e-9)
        np.testing.assert_allclose(out[lin], np.arange(8.0).reshape(4, 2) @ p[[0, 2]] + 1.0)
    with pytest.raises(ValueError, match="idx"):
        terms.add_linear(np.ones((4, 1)), np.ones(4), [3])
    with pytest.raises(ValueError, match="positive definite"):
        MixtureDensity([1.0], [[0.0, 0.0]], [[[1.0, 2.0], [2.0, 1.0]]])
