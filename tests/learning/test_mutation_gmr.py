"""Tests of lfd_drake.learning.gmr that pin what mutation testing found unchecked: the
seeding of EM from a Generator, every EM setting reaching scikit-learn, the validation
boundaries of ``check_samples`` / ``fit`` / ``from_params`` / ``merge``, the default
constructor values, and the model file's optional fields."""

from __future__ import annotations

import inspect
import json
import warnings

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from lfd_drake.learning.gmr import GMR, _sk_seed, check_samples, select_n_components
from lfd_drake.learning.serialization import ModelFileError, save_arrays


def overlapping(n: int = 120, seed: int = 0) -> np.ndarray:
    """Three overlapping 2-D clusters: EM needs many iterations and its result depends on
    the k-means seed, the iteration cap, the tolerance and the restarts."""
    rng = np.random.default_rng(seed)
    centres = np.array([[0.0, 0.0], [1.2, 0.4], [0.5, 1.3]])
    return np.concatenate([rng.normal(c, 0.7, size=(n // 3, 2)) for c in centres])


def sk(x, k, **kw):
    """scikit-learn's GaussianMixture with GMR's documented settings (the oracle)."""
    args = dict(n_components=k, covariance_type="full", init_params="kmeans", reg_covar=1e-6,
                max_iter=200, n_init=1, tol=1e-3)
    args.update(kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return GaussianMixture(**args).fit(x)


# ------------------------------------------------------------------ seeds
def test_seed_from_a_generator_or_random_state_is_one_draw_below_2_31():
    for seed in range(20):
        want_g = int(np.random.default_rng(seed).integers(0, 2**31 - 1))
        assert _sk_seed(np.random.default_rng(seed)) == want_g
        want_rs = int(np.random.RandomState(seed).randint(0, 2**31 - 1))
        assert _sk_seed(np.random.RandomState(seed)) == want_rs
        assert _sk_seed(seed) == seed
    assert _sk_seed(None) is None


def test_fit_with_a_generator_equals_fit_with_the_drawn_seed():
    x = overlapping()
    drawn = _sk_seed(np.random.default_rng(3))
    a = GMR(n_components=3, random_state=np.random.default_rng(3)).fit(x)
    b = GMR(n_components=3, random_state=drawn).fit(x)
    np.testing.assert_array_equal(a.means_, b.means_)


# ------------------------------------------------------- EM settings used
def test_fit_equals_scikit_learn_with_every_setting_passed_on():
    x = overlapping()
    for kw in ({"random_state": 5}, {"random_state": 5, "max_iter": 2},
               {"random_state": 5, "tol": 0.5}, {"random_state": 5, "n_init": 4},
               {"random_state": 5, "covariance_reg": 0.05}):
        reg = kw.get("covariance_reg", 1e-6)
        ref = sk(x, 3, reg_covar=reg, **{k: v for k, v in kw.items() if k != "covariance_reg"})
        model = GMR(n_components=3, **kw).fit(x)
        np.testing.assert_array_equal(model.means_, ref.means_, err_msg=str(kw))
        np.testing.assert_allclose(model.covariances_, ref.covariances_, rtol=1e-12,
                                   atol=1e-15, err_msg=str(kw))  # symmetrised
        assert model.converged_ is bool(ref.converged_)
    # The settings do change the result on these data (else the loop above proves nothing).
    base = sk(x, 3, random_state=5).means_
    for kw in ({"max_iter": 2}, {"tol": 0.5}, {"n_init": 4}, {"random_state": 6}):
        assert not np.array_equal(sk(x, 3, **{"random_state": 5, **kw}).means_, base), kw


def test_one_component_fit_is_the_sample_covariance_plus_the_regularisation():
    x = overlapping()
    model = GMR(n_components=1, covariance_reg=0.25).fit(x)
    np.testing.assert_allclose(model.covariances_[0], np.cov(x.T, bias=True) + 0.25 * np.eye(2),
                               rtol=1e-10)
    np.testing.assert_allclose(model.means_[0], x.mean(axis=0), rtol=1e-12)


def test_em_that_stops_early_reports_not_converged_without_a_warning():
    x = overlapping()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the ConvergenceWarning is silenced inside fit
        model = GMR(n_components=3, max_iter=1, random_state=0).fit(x)
    assert model.converged_ is False
    assert GMR(n_components=3, random_state=0).fit(x).converged_ is True


def test_bic_selection_equals_scikit_learn_with_every_setting_passed_on():
    x = overlapping()
    for kw in (dict(covariance_reg=0.05, max_iter=3, n_init=2, tol=1e-9),
               dict(covariance_reg=0.05, max_iter=200, n_init=2, tol=0.2)):
        model = GMR(n_components="bic", bic_candidates=[1, 2, 3], random_state=4, **kw).fit(x)
        sk_kw = dict(kw, reg_covar=kw["covariance_reg"])
        del sk_kw["covariance_reg"]
        want = {k: float(sk(x, k, random_state=4, **sk_kw).bic(x)) for k in (1, 2, 3)}
        assert model.bic_ == want, kw
        best, bics = select_n_components(x, [1, 2, 3], random_state=4, **kw)
        assert bics == want and best == min(want, key=want.get)
        assert want != {k: float(sk(x, k, random_state=4).bic(x)) for k in (1, 2, 3)}
    # Defaults of select_n_components: GMR's.
    _, bics = select_n_components(x, [3], random_state=4)
    assert bics[3] == float(sk(x, 3, random_state=4).bic(x))
    # A Generator gives one seed for every candidate.
    _, bics = select_n_components(x, [2, 3], random_state=np.random.default_rng(9))
    seed = _sk_seed(np.random.default_rng(9))
    assert bics == {k: float(sk(x, k, random_state=seed).bic(x)) for k in (2, 3)}


def test_bic_candidates_up_to_n_samples_and_the_message_without_any():
    x = overlapping(9)
    best, bics = select_n_components(x, [9, 10], random_state=0)
    assert best == 9 and set(bics) == {9}
    with pytest.raises(ValueError, match=r"^no candidate in \[10, 0\] is between 1 and "
                                         r"n_samples=9$"):
        select_n_components(x, [10, 0])


def test_documented_defaults():
    g = GMR()
    assert (g.n_components, g.covariance_reg, g.random_state, g.max_iter, g.n_init, g.tol,
            g.bic_candidates) == (3, 1e-6, None, 200, 1, 1e-3, None)
    sig = inspect.signature(select_n_components).parameters
    assert {k: sig[k].default for k in ("covariance_reg", "max_iter", "n_init", "tol")} == \
        {"covariance_reg": 1e-6, "max_iter": 200, "n_init": 1, "tol": 1e-3}


# ------------------------------------------------------------ check_samples
def test_check_samples_boundaries_and_messages():
    out = check_samples([[1, 2], [3, 4]])
    assert out.dtype == np.float64
    check_samples(np.zeros((1, 1)))  # one sample and one feature are enough
    check_samples(np.zeros((3, 2)), min_samples=3)
    with pytest.raises(ValueError, match=r"^X needs at least 3 samples \(rows\), got 2$"):
        check_samples(np.zeros((2, 5)), min_samples=3)
    with pytest.raises(ValueError, match=r"^X must be 2-D \(n_samples, n_features\)"):
        check_samples(np.zeros(3))
    with pytest.raises(ValueError, match=r"^Y must have at least one feature, got shape"):
        check_samples(np.zeros((3, 0)), name="Y")
    with pytest.raises(ValueError, match=r"^X must be a numeric \(n_samples, n_features\) "):
        check_samples([["a", "b"]])
    check_samples(np.zeros((20, 3)), lengths=[1, 19])
    check_samples(np.zeros((20, 3)), lengths=np.array([[10], [10]]))
    with pytest.raises(ValueError, match=r"got \[10, 11\]$"):  # flattened in the message
        check_samples(np.zeros((20, 3)), lengths=np.array([[10], [11]]))
    for bad in ([0, 20], [-1, 21], [10.5, 9.5], [10, 11]):
        with pytest.raises(ValueError, match=r"^lengths must be positive and sum to "
                                             r"n_samples=20, got"):
            check_samples(np.zeros((20, 3)), lengths=bad)


# ---------------------------------------------------------------- fit errors
def test_fit_component_count_boundaries():
    x = overlapping(6)
    GMR(n_components=1).fit(x)
    assert GMR(n_components=3).fit(np.ones((3, 2)) * [[0.0], [1.0], [2.0]]).n_components_ == 3
    GMR(n_components=3).fit(overlapping(6)[:5])  # 5 samples, 2 features, 3 components
    with pytest.raises(ValueError, match=r"^fewer samples \(2\) than components \(3\); "):
        GMR(n_components=3).fit(np.zeros((2, 4)))
    for bad in (0, -1, 2.5):
        with pytest.raises(ValueError, match=r"^n_components must be an int >= 1 or 'bic', "
                                             r"got "):
            GMR(n_components=bad).fit(x)


# -------------------------------------------------------------- from_params
def test_from_params_attributes_and_component_source_rules():
    w, mu = [0.5, 0.5], [[0.0, 0.0], [1.0, 1.0]]
    cov = [np.eye(2), np.eye(2)]
    g = GMR.from_params(w, mu, cov)
    assert g.n_components == 2 and g.n_samples_ == 0 and g.converged_ is True
    np.testing.assert_array_equal(GMR.from_params(w, mu, cov, [0.0, 1.0]).component_source_,
                                  [0, 1])  # whole floats are labels (e.g. from a file)
    np.testing.assert_array_equal(GMR.from_params(w, mu, cov, [[0], [1]]).component_source_,
                                  [0, 1])
    for bad in ([0.5, 0.0], [np.nan, 0.0], ["a", "b"], [0j, 1j]):
        with pytest.raises(ValueError, match="^component_source must hold integer labels"):
            GMR.from_params(w, mu, cov, np.array(bad))
    with pytest.raises(ValueError, match=r"^component_source must have shape \(2,\), got "
                                         r"\(1,\)$"):
        GMR.from_params(w, mu, cov, [0])
    for bad in ([-1, 0], [0, 2], [0, 5]):
        with pytest.raises(ValueError, match=r"^component_source labels must lie in \[0, 2\), "
                                             r"got"):
            GMR.from_params(w, mu, cov, bad)
    with pytest.raises(ValueError, match=r"^component_source labels must lie in \[0, 1\)"):
        GMR.from_params([1.0], [[0.0, 0.0]], [np.eye(2)], [1])
    with pytest.raises(ValueError, match="^covariances of component 1 is not positive "
                                         "definite$"):
        GMR.from_params(w, mu, [np.eye(2), np.diag([1.0, 0.0])])


# --------------------------------------------------------------------- merge
def two_sources(n1: int, n2: int):
    a = GMR.from_params([1.0], [[0.0]], [[[1.0]]], n_samples=n1)
    b = GMR.from_params([1.0], [[3.0]], [[[1.0]]], n_samples=n2)
    return a, b


def test_merge_priors_rules():
    a, b = two_sources(1, 3)
    np.testing.assert_allclose(GMR.merge([a, b]).weights_, [0.25, 0.75])  # sample counts
    a0, b0 = two_sources(0, 3)
    np.testing.assert_allclose(GMR.merge([a0, b0]).weights_, [0.5, 0.5])  # one unknown
    np.testing.assert_allclose(GMR.merge([a, b], priors=[1.0, 0.0]).weights_, [1.0, 0.0])
    np.testing.assert_allclose(GMR.merge([a, b], priors=[0.5, 0.25]).weights_, [2 / 3, 1 / 3])
    np.testing.assert_allclose(GMR.merge([a], priors=2.0).weights_, [1.0])
    np.testing.assert_allclose(GMR.merge([a, b], priors=[1e200, 3e200]).weights_, [0.25, 0.75])
    for bad in ([1.0, -0.5], [0.0, 0.0], [np.inf, 1.0]):
        with pytest.raises(ValueError, match=r"^priors must be finite, >= 0 and not all 0"):
            GMR.merge([a, b], priors=bad)
    with pytest.raises(ValueError, match=r"^priors must have one entry per mixture \(2\), got "
                                         r"shape \(3,\)$"):
        GMR.merge([a, b], priors=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="^merge needs at least one GMR$"):
        GMR.merge([])
    with pytest.raises(RuntimeError, match=r"^this GMR is not fitted; call fit\(\) or "
                                           r"from_params\(\) first$"):
        GMR.merge([a, GMR()])


def test_a_role_with_prior_zero_scores_without_a_warning():
    a, b = two_sources(1, 1)
    merged = GMR.merge([a, b], priors=[1.0, 0.0])
    x = np.array([[0.3], [2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(merged.score_samples(x), a.score_samples(x), rtol=1e-13)
    one = merged.score_samples(np.array([0.3]))
    assert type(one) is float and one == pytest.approx(a.score_samples(x)[0], rel=1e-13)


# ------------------------------------------------------------------- queries
def test_explicit_output_dimensions_and_scalar_index():
    w = [0.4, 0.6]
    mu = [[0.0, 1.0, 2.0], [1.0, -1.0, 0.5]]
    a = np.array([[1.0, 0.3, 0.2], [0.3, 1.0, 0.1], [0.2, 0.1, 1.0]])
    g = GMR.from_params(w, mu, [a, 2 * a])
    np.testing.assert_array_equal(g.regressor([0], [2]).out_idx, [2])
    x = np.array([[0.1], [0.9]])
    both = g.predict(x, [0])
    np.testing.assert_allclose(g.predict(x, [0], [2]), both[:, 1:], rtol=1e-13)
    np.testing.assert_allclose(g.predict(x, 0), both, rtol=1e-13)
    np.testing.assert_allclose(g.predict(x, [0], 2), both[:, 1:], rtol=1e-13)
    mean, cov = g.predict(x, [0], [2], return_cov=True)
    np.testing.assert_allclose(mean, both[:, 1:], rtol=1e-13)
    assert cov.shape == (2, 1, 1) and np.all(cov > 0)


# ------------------------------------------------------------------ files
def test_save_load_keeps_candidates_and_convergence(tmp_path):
    x = overlapping()
    model = GMR(n_components="bic", bic_candidates=[1, 2], max_iter=1, random_state=0).fit(x)
    assert model.converged_ is False
    loaded = GMR.load(model.save(tmp_path / "m"))
    assert loaded.bic_candidates == [1, 2] and loaded.converged_ is False
    assert loaded.n_samples_ == x.shape[0]
    ok = GMR(n_components=2, random_state=0).fit(x)
    assert GMR.load(ok.save(tmp_path / "ok")).converged_ is True


def _write(path, params):
    arrays = {"weights": np.ones(1), "means": np.zeros((1, 2)),
              "covariances": np.eye(2)[None], "component_source": np.zeros(1, dtype=int)}
    return save_arrays(path, "GMR", arrays, params)


def test_load_optional_fields_and_errors_name_the_file(tmp_path):
    old = GMR.load(_write(tmp_path / "old", {"n_components": 1}))
    assert old.n_samples_ == 0 and old.converged_ is True
    for name, value in (("n_samples", "ten"), ("converged", "yes")):
        path = _write(tmp_path / f"bad_{name}", {"n_components": 1, name: value})
        with pytest.raises(ModelFileError, match=f"invalid GMR contents: parameter '{name}' "
                                                 f"must be") as err:
            GMR.load(path)
        assert err.value.path == path and str(err.value).startswith(str(path))
    bad = tmp_path / "bad_cov.npz"
    arrays = {"weights": np.ones(1), "means": np.zeros((1, 2)),
              "covariances": np.diag([1.0, 0.0])[None], "component_source": np.zeros(1)}
    save_arrays(bad, "GMR", arrays, {"n_components": 1})
    with pytest.raises(ModelFileError, match="invalid GMR contents: covariances of component "
                                             "0 is not positive definite") as err:
        GMR.load(bad)
    assert err.value.path == bad and str(err.value).startswith(str(bad))
    header = json.loads(np.load(bad)["__header__"].tobytes().decode())
    assert header["class"] == "GMR"
