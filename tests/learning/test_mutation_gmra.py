"""Tests of lfd_drake.learning.hmm.gmra that pin what mutation testing found unchecked: the
fitted policy against its recipe (standardise, Baum-Welch with the given settings, map
back), the counters an online run carries through dropouts, the argument checks and their
messages, and the model file's fields and errors."""

from __future__ import annotations

import inspect
import logging

import numpy as np
import pytest
from helpers import random_hmm

import lfd_drake.learning.hmm.gmra as gmra_mod
from lfd_drake.learning.hmm import GMRa, GMRaState, fit_gaussian_hmm, fit_gmra_policy
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays


def policy_data(seed: int = 0):
    """Three unequal clusters of (x, y) in 3 demonstrations, one output column constant."""
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    for _ in range(3):
        a = rng.normal([0.05, 0.0], [0.004, 0.002], (30, 2))
        b = rng.normal([0.0, -0.03], [0.002, 0.003], (20, 2))
        c = rng.normal([0.02, 0.02], [0.003, 0.001], (10, 2))
        xs.append(np.vstack([a, b, c]))
        y = np.vstack([np.tile([0.3], (30, 1)), np.tile([-0.1], (20, 1)),
                       np.tile([0.05], (10, 1))]) + rng.normal(0, 0.01, (60, 1))
        ys.append(np.hstack([y, np.full((60, 1), 0.7)]))  # a constant output column
    return np.vstack(xs), np.vstack(ys), [60, 60, 60]


def recipe(x, y, lengths, n_states, random_state, n_iter, tol, min_covar, reg):
    """fit_gmra_policy written out (the docstring's recipe)."""
    d = np.hstack([x, y])
    m, s = d.mean(axis=0), d.std(axis=0)
    s = np.where(s > 1e-12, s, 1.0)
    z = (d - m) / s
    model = fit_gaussian_hmm(z, lengths, n_states=n_states, topology="ergodic",
                             random_state=random_state, n_iter=n_iter, tol=tol,
                             min_covar=min_covar)
    pri = model.predict_proba(z, lengths).mean(axis=0)
    return (model.startprob_, model.transmat_, m + s * model.means_,
            model.covars_ * np.outer(s, s)[None], pri / pri.sum(), reg)


def assert_policy(g, want):
    start, trans, means, covars, pri, reg = want
    np.testing.assert_allclose(g.startprob, start, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(g.transmat, trans, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(g.means, means, rtol=1e-12, atol=1e-15)
    d = means.shape[1]
    np.testing.assert_allclose(g.covars, covars + reg * np.eye(d), rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(g.priors, pri, rtol=1e-10, atol=1e-15)
    assert g.reg == reg
    np.testing.assert_array_equal(g.in_idx, [0, 1])
    np.testing.assert_array_equal(g.out_idx, [2, 3])


# ------------------------------------------------------------------ fit
def test_fit_gmra_policy_is_its_recipe_with_every_setting_passed_on():
    x, y, lengths = policy_data()
    for kw in (dict(random_state=3, n_iter=1, tol=1e-12, min_covar=0.05, reg=0.01),
               dict(random_state=3, n_iter=200, tol=0.5, min_covar=0.05, reg=0.01)):
        assert_policy(fit_gmra_policy(x, y, lengths, n_states=3, **kw),
                      recipe(x, y, lengths, 3, **kw))
    # Defaults (random_state 0, 200 iterations, tol and min_covar 1e-3, reg 1e-9).
    dflt = dict(random_state=0, n_iter=200, tol=1e-3, min_covar=1e-3, reg=1e-9)
    sig = inspect.signature(fit_gmra_policy).parameters
    assert {k: sig[k].default for k in dflt} == dflt
    assert_policy(fit_gmra_policy(x, y, lengths, n_states=3),
                  recipe(x, y, lengths, 3, **dflt))


def test_fit_gmra_policy_checks_name_the_argument():
    x, y, lengths = policy_data()
    bad = x.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="^X_in contains NaN or inf$"):
        fit_gmra_policy(bad, y, lengths, n_states=2)
    with pytest.raises(ValueError, match="^Y_out contains NaN or inf$"):
        fit_gmra_policy(x, np.where(bad[:, :1] > 0, y, np.inf), lengths, n_states=2)
    with pytest.raises(ValueError, match="^lengths must be positive and sum to "
                                         "n_samples=179, got"):
        fit_gmra_policy(x[:179], y, lengths, n_states=2)
    with pytest.raises(ValueError, match="^lengths must be positive and sum to "
                                         "n_samples=179, got"):
        fit_gmra_policy(x, y[:179], lengths, n_states=2)
    with pytest.raises(ValueError, match=r"^X_in and Y_out must have the same rows, got 180 "
                                         r"and 179$"):
        fit_gmra_policy(x, y[:179], None, n_states=2)


def test_fit_gmra_policy_silences_hmmlearn_warnings_and_restores_the_level(monkeypatch,
                                                                           caplog):
    real = gmra_mod.fit_gaussian_hmm

    def noisy(*args, **kw):
        logging.getLogger("hmmlearn.base").warning("Model is not converging")
        logging.getLogger("lfd_drake.elsewhere").warning("still heard")
        return real(*args, **kw)

    monkeypatch.setattr(gmra_mod, "fit_gaussian_hmm", noisy)
    x, y, lengths = policy_data()
    hmm_log = logging.getLogger("hmmlearn.base")
    before = hmm_log.level
    with caplog.at_level(logging.WARNING):
        fit_gmra_policy(x, y, lengths, n_states=2, n_iter=3)
    assert not [r for r in caplog.records if r.name == "hmmlearn.base"]
    assert [r.name for r in caplog.records] == ["lfd_drake.elsewhere"]  # only hmmlearn's
    assert hmm_log.level == before


# -------------------------------------------------------------- from_hmmlearn
def test_from_hmmlearn_priors_lengths_and_reg():
    x, y, lengths = policy_data()
    d = np.hstack([x, y])
    d = (d - d.mean(0)) / np.where(d.std(0) > 0, d.std(0), 1.0)
    model = fit_gaussian_hmm(d, lengths, n_states=3, random_state=0, n_iter=5)
    p = np.array([0.2, 0.3, 0.5])
    g = GMRa.from_hmmlearn(model, [0, 1], [2, 3], X=d, lengths=lengths, priors=p, reg=0.25)
    np.testing.assert_allclose(g.priors, p)  # explicit priors win over the data
    assert g.reg == 0.25
    np.testing.assert_allclose(g.covars, model.covars_ + 0.25 * np.eye(4), rtol=1e-12)
    occ = GMRa.from_hmmlearn(model, [0, 1], [2, 3], X=d, lengths=lengths)
    want = model.predict_proba(d, lengths).mean(axis=0)
    np.testing.assert_allclose(occ.priors, want / want.sum(), rtol=1e-12)
    with pytest.raises(ValueError, match="^lengths must be positive"):
        GMRa.from_hmmlearn(model, [0, 1], [2, 3], X=d, lengths=[60, 60, 59])


# ---------------------------------------------------------------- arguments
def test_constructor_checks_name_the_argument():
    start, trans, means, covs = random_hmm(2, n=3, d=2)
    args = (start, trans, means, covs, [0], [1])
    with pytest.raises(ValueError, match=r"^startprob must have shape \(N,\), got \(1, 3\)$"):
        GMRa(start[None], *args[1:])
    with pytest.raises(ValueError, match=r"^startprob must have shape \(N,\), got \(\)$"):
        GMRa(1.0, *args[1:])
    with pytest.raises(ValueError, match="^startprob rows must sum to 1"):
        GMRa(start * 2, *args[1:])
    with pytest.raises(ValueError, match="^transmat rows must sum to 1"):
        GMRa(start, trans * 2, *args[2:])
    with pytest.raises(ValueError, match="^priors rows must sum to 1"):
        GMRa(*args, priors=start * 2)
    with pytest.raises(ValueError, match="^max_hold_ticks must be >= 0, got -1$"):
        GMRa(*args, max_hold_ticks=-1)
    with pytest.raises(ValueError, match=r"^weights must have shape \(2,\) to match means"):
        GMRa(start, trans, means[:2], covs[:2], [0], [1])  # the mixture's own check first
    assert GMRa(*args, max_hold_ticks=0).max_hold_ticks == 0
    one = GMRa([1.0], [[1.0]], means[:1], covs[:1], [0], [1])
    y, alpha = one.step([0.3])
    np.testing.assert_allclose(alpha, [1.0])
    np.testing.assert_allclose(y, one.predict_gmr([0.3]), rtol=1e-14)
    g = GMRa(*args, reg=0.5)
    np.testing.assert_allclose(g.covars, covs + 0.5 * np.eye(2), rtol=1e-14)


def test_predict_sequence_shape_and_missing_messages():
    g = GMRa(*random_hmm(2, n=3, d=2), [0], [1])
    for bad in (np.zeros(5), np.zeros((5, 3))):
        with pytest.raises(ValueError, match=rf"^X_in must have shape \(T, 1\), got "
                                             rf"\({bad.shape[0]},"):
            g.predict_sequence(bad)
    with pytest.raises(ValueError, match=r"^X_in contains NaN or inf \(pass allow_missing="
                                         r"True for dropouts\)$"):
        g.predict_sequence(np.array([[0.1], [np.nan]]))
    # A logged sequence with None for a missing sample: a dropout, like NaN.
    np.testing.assert_array_equal(g.predict_sequence([[0.1], [None]], allow_missing=True),
                                  g.predict_sequence([[0.1], [np.nan]], allow_missing=True))


# ----------------------------------------------------------- online counters
def test_counters_and_likelihood_carry_through_dropouts():
    g = GMRa(*random_hmm(3, n=3, d=2), [0], [1])
    g.step([0.4])
    g.step([0.1])
    ll = g.log_likelihood
    assert ll < 0
    g.step(None)
    assert g.log_likelihood == ll  # a dropout adds nothing and keeps the sum
    assert g.state.n_dropouts == 1 and g.state.hold == 1
    g.step([0.2])
    s = g.state
    assert s.n_dropouts == 1 and s.hold == 0 and not s.dropout and s.n_steps == 3


def test_state_vector_fields_by_position():
    s = GMRaState(alpha=np.array([0.2, 0.8]), y=np.array([1.5]), n_steps=7, hold=3,
                  dropout=True, n_dropouts=4, log_likelihood=-2.5)
    v = s.to_vector()
    np.testing.assert_array_equal(v, [0.2, 0.8, 1.5, 7, 3, 1, 4, -2.5])
    back = GMRaState.from_vector(v, 2, 1)
    assert (back.n_steps, back.hold, back.dropout, back.n_dropouts, back.log_likelihood) == \
        (7, 3, True, 4, -2.5)
    other = GMRaState.from_vector([0.5, 0.5, 0.0, 2, 0, 0, 2, 0.0], 2, 1)
    assert other.dropout is False and other.n_dropouts == 2 and other.hold == 0
    ints = GMRaState.from_vector([1, 0, 2, 0, 0, 0, 0, 0], 2, 1)
    assert ints.alpha.dtype == np.float64 and ints.y.dtype == np.float64
    with pytest.raises(ValueError, match=r"^state vector must have shape \(9,\), got \(4,\)$"):
        GMRaState.from_vector(np.zeros(4), 3, 1)


# -------------------------------------------------------------------- files
def _model_file(tmp_path, name, **changes):
    g = GMRa(*random_hmm(5, n=2, d=3), [0], [1, 2], reg=0.5, max_hold_ticks=2)
    arrays, params = load_arrays(g.save(tmp_path / "src"), "GMRa")
    params.update(changes.pop("params", {}))
    arrays.update(changes)
    for k in [k for k, v in arrays.items() if v is None]:
        del arrays[k]
    return g, save_arrays(tmp_path / name, "GMRa", arrays, params)


def test_save_load_keeps_reg_and_hold(tmp_path):
    g, path = _model_file(tmp_path, "same")
    back = GMRa.load(path)
    assert back.reg == 0.5 and back.max_hold_ticks == 2
    np.testing.assert_allclose(back.covars, g.covars, rtol=1e-14)
    _, old = _model_file(tmp_path, "old", params={"max_hold_ticks": 5})
    assert GMRa.load(old).max_hold_ticks == 5


@pytest.mark.parametrize("case, match, field", [
    ({"params": {"reg": "small"}}, "invalid GMRa contents: parameter 'reg' must be float",
     "reg"),
    ({"params": {"reg": -1.0}}, r"invalid GMRa contents: reg must be finite and >= 0, got "
                                r"-1.0$", "reg"),
    ({"params": {"reg": float("inf")}}, "invalid GMRa contents: reg must be finite", "reg"),
    ({"params": {"max_hold_ticks": "two"}}, "invalid GMRa contents: parameter "
                                            "'max_hold_ticks' must be int", "max_hold_ticks"),
    ({"in_idx": np.array([0.0])}, "invalid GMRa contents: in_idx must hold integers, got "
                                  "float64$", "in_idx"),
    ({"out_idx": np.array([1.0, 2.0])}, "invalid GMRa contents: out_idx must hold integers",
     "out_idx"),
    ({"in_idx": None}, "invalid GMRa contents: missing field 'in_idx'", "in_idx"),
    ({"startprob": np.array([0.9, 0.9])}, "invalid GMRa contents: startprob rows must sum",
     "startprob"),
    ({"out_idx": np.array([1])}, r"invalid GMRa contents: in_idx and out_idx must cover the "
                                 r"3 dimensions once, got \[0, 1\]$", "in_idx"),
])
def test_load_errors_name_the_file_the_class_and_the_field(tmp_path, case, match, field):
    _, path = _model_file(tmp_path, "bad", **case)
    with pytest.raises(ModelFileError, match=match) as err:
        GMRa.load(path)
    assert err.value.path == path and str(err.value).startswith(f"{path}: invalid GMRa")
    assert err.value.field == field
