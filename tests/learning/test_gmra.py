"""Tests of lfd_drake.learning.hmm.gmra: GMRa (eq. (8)), its one dropout policy
``step(x | None)``, persistence, and fit_gmra_policy."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_hmm, reference_forward
from scipy.stats import multivariate_normal

from lfd_drake.eval.motion import velocity_mse
from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.hmm import GMRa, GMRaState, fit_gaussian_hmm, fit_gmra_policy
from lfd_drake.learning.serialization import ModelFileError


def demo(t, noise=0.01, seed=0):
    rng = np.random.default_rng(seed)
    return np.c_[t, np.sin(3 * t)] + rng.normal(0.0, noise, size=(len(t), 2))


# ---------------------------------------------------------------- GMRa
def test_gmra_equals_gmr_with_memoryless_transitions():
    start, _, means, covs = random_hmm(5, n=3, d=3)
    trans = np.tile(start, (3, 1))  # every row = the priors: alpha_t = responsibilities
    gmra = GMRa(start, trans, means, covs, in_idx=[0, 1], out_idx=[2])
    np.testing.assert_allclose(gmra.priors, start, atol=1e-12)  # stationary = rows
    gmr = GMR.from_params(start, means, covs)
    x = np.random.default_rng(0).normal(0.0, 2.0, size=(40, 2))
    y, alphas = gmra.predict_sequence(x, return_alpha=True)
    np.testing.assert_allclose(alphas, gmr.responsibilities(x, [0, 1]), atol=1e-12)
    np.testing.assert_allclose(y, gmr.predict(x, [0, 1], [2]), atol=1e-10)
    np.testing.assert_allclose(gmra.predict_gmr(x), gmr.predict(x, [0, 1], [2]), atol=1e-10)


def test_gmra_matches_equation_8_by_hand():
    start, trans, means, covs = random_hmm(8, n=4, d=3)
    in_idx, out_idx = [0], [1, 2]
    gmra = GMRa(start, trans, means, covs, in_idx, out_idx)
    x = np.random.default_rng(2).normal(0.0, 2.0, size=(25, 1))
    log_b = np.stack([multivariate_normal(means[k, 0], covs[k, 0, 0]).logpdf(x[:, 0])
                      for k in range(4)], axis=1)
    ref_alpha, ref_logp = reference_forward(start, trans, log_b)
    ref_y = np.zeros((25, 2))
    for t in range(25):
        for i in range(4):
            gain = covs[i, 1:, :1] / covs[i, 0, 0]
            ref_y[t] += ref_alpha[t, i] * (means[i, 1:] + gain[:, 0] * (x[t, 0] - means[i, 0]))
    y, alphas = gmra.predict_sequence(x, return_alpha=True)
    np.testing.assert_allclose(alphas, ref_alpha, atol=1e-10)
    np.testing.assert_allclose(y, ref_y, atol=1e-10)
    assert gmra.log_likelihood == pytest.approx(ref_logp, abs=1e-9)
    # Online steps equal the offline sequence.
    gmra.reset()
    for t in range(25):
        yt, at = gmra.step(x[t])
        np.testing.assert_allclose(yt, y[t], atol=1e-14)
        np.testing.assert_allclose(at, alphas[t], atol=1e-14)


def test_gmra_dropout_policy_holds_alpha_and_the_command():
    """One dropout policy (the closed-loop policy's): step(None) holds alpha, holds the
    command for max_hold_ticks ticks and then outputs zero; before any input it is zero."""
    start, trans, means, covs = random_hmm(9, n=3, d=2)
    gmra = GMRa(start, trans, means, covs, [0], [1], max_hold_ticks=2)
    # Before any input: alpha = startprob and no command yet.
    y0, a0 = gmra.step(None)
    np.testing.assert_allclose(a0, start)
    np.testing.assert_array_equal(y0, [0.0])
    assert gmra.state.n_steps == 0 and gmra.state.n_dropouts == 0  # stream not started
    gmra.reset()
    y1, a1 = gmra.step([0.7])
    y2, a2 = gmra.step(None)
    np.testing.assert_array_equal(a2, a1)  # held, not propagated through transmat
    np.testing.assert_array_equal(y2, y1)
    assert gmra.state.dropout and gmra.state.n_dropouts == 1
    y3, _ = gmra.step(None)
    y4, a4 = gmra.step(None)  # third dropout tick > max_hold_ticks = 2: stop
    np.testing.assert_array_equal(y3, y1)
    np.testing.assert_array_equal(y4, [0.0])
    np.testing.assert_array_equal(a4, a1)
    # The next input continues the recursion from the held alpha.
    y5, a5 = gmra.step([0.2])
    log_b = gmra.regressor.log_marginal(np.array([0.2]))
    ref = a1 @ trans * np.exp(log_b)
    np.testing.assert_allclose(a5, ref / ref.sum(), atol=1e-14)
    np.testing.assert_allclose(y5, a5 @ gmra.regressor.component_means([0.2]), atol=1e-14)
    assert not gmra.state.dropout and gmra.state.hold == 0
    with pytest.raises(ValueError, match="NaN"):
        gmra.step([np.nan])
    with pytest.raises(ValueError, match=r"shape \(1,\)"):
        gmra.step([0.1, 0.2])
    # Offline: NaN rows as dropouts only when asked.
    x = np.array([[0.7], [np.nan], [0.2]])
    with pytest.raises(ValueError, match="allow_missing"):
        gmra.predict_sequence(x)
    ys, al = gmra.predict_sequence(x, return_alpha=True, allow_missing=True)
    np.testing.assert_allclose(ys[:2], [y1, y2], atol=1e-14)
    np.testing.assert_allclose(al[1], a2, atol=1e-14)
    np.testing.assert_allclose(al[2], a5, atol=1e-14)


def test_gmra_state_vector_round_trip_and_pure_advance():
    start, trans, means, covs = random_hmm(4, n=3, d=3)
    g = GMRa(start, trans, means, covs, [0, 1], [2])
    s0 = g.initial_state()
    s1 = g.advance(s0, np.array([0.3, -0.2]))
    np.testing.assert_array_equal(s0.alpha, start)  # advance does not modify its input
    back = GMRaState.from_vector(s1.to_vector(), 3, 1)
    np.testing.assert_array_equal(back.to_vector(), s1.to_vector())
    assert back.n_steps == 1 and back.log_likelihood == s1.log_likelihood
    with pytest.raises(ValueError, match="shape"):
        GMRaState.from_vector(np.zeros(4), 3, 1)
    # GMR weights (eq. (7)) through the same step equal the responsibilities.
    s2 = g.advance(s0, np.array([0.3, -0.2]), gmr=True)
    np.testing.assert_allclose(s2.alpha, g.regressor.responsibilities(np.array([0.3, -0.2])),
                               atol=1e-14)


def test_gmra_impossible_input_restarts_from_startprob(monkeypatch):
    start, trans, means, covs = random_hmm(6, n=3, d=2)
    g = GMRa(start, trans, means, covs, [0], [1])
    g.step([0.1])
    m_k = g.regressor.component_means([0.1])
    # Gaussian log-densities are finite; an impossible input needs -inf everywhere.
    monkeypatch.setattr(g.regressor, "single_terms", lambda x: (np.full(3, -np.inf), m_k))
    y, alpha = g.step([0.1])
    np.testing.assert_array_equal(alpha, start)
    np.testing.assert_allclose(y, start @ m_k)
    assert g.state.n_steps == 2 and g.log_likelihood == -np.inf


def test_gmra_from_fitted_left_right_and_save_load(tmp_path):
    t = np.linspace(0.0, 1.0, 60)
    demos = [demo(t, seed=s) for s in range(3)]
    x = np.concatenate(demos)
    model = fit_gaussian_hmm(x, [60, 60, 60], n_states=6, topology="left-right",
                             random_state=1)
    gmra = GMRa.from_hmmlearn(model, [0], [1], X=x, lengths=[60, 60, 60])
    np.testing.assert_allclose(gmra.priors.sum(), 1.0)
    assert np.all(gmra.priors > 0.05)  # occupancy, not the absorbing stationary state
    y = gmra.predict_sequence(t[:, None])
    assert np.max(np.abs(y[:, 0] - np.sin(3 * t))) < 0.15
    path = gmra.save(tmp_path / "gmra")
    loaded = GMRa.load(path)
    np.testing.assert_array_equal(loaded.predict_sequence(t[:, None]), y)
    np.testing.assert_array_equal(loaded.priors, gmra.priors)
    with pytest.raises(ModelFileError):
        GMR.load(path)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ModelFileError):
        GMRa.load(bad)
    assert loaded.max_hold_ticks == gmra.max_hold_ticks


def test_fit_gmra_policy_maps_back_to_physical_units():
    rng = np.random.default_rng(2)
    segs_x, segs_y = [], []
    for _ in range(6):
        a = rng.normal([0.04, 0.0], 0.003, (80, 2))
        b = rng.normal([0.0, -0.04], 0.003, (80, 2))
        segs_x.append(np.vstack([a, b]))
        segs_y.append(np.vstack([np.tile([0.3, 0.0], (80, 1)), np.tile([0.0, -0.3], (80, 1))])
                      + rng.normal(0, 0.01, (160, 2)))
    g = fit_gmra_policy(np.vstack(segs_x), np.vstack(segs_y), [160] * 6, n_states=2,
                        random_state=0)
    order = np.argsort(g.means[:, 0])
    np.testing.assert_allclose(g.means[order[1], :2], [0.04, 0.0], atol=2e-3)
    np.testing.assert_allclose(np.sqrt(g.covars[order[1], 0, 0]), 0.003, rtol=0.2)
    y = g.predict_sequence(segs_x[0])
    assert velocity_mse(y, segs_y[0]) < 2e-3


@pytest.mark.parametrize("name", ["gmra.npz", "gmra_subset.npz"])
def test_models_saved_before_the_move_still_load(name):
    """Files written by the pre-restructuring code (no max_hold_ticks in the header)."""
    from pathlib import Path

    path = Path("/work/baseline/container_emptying-run") / name
    if not path.is_file():
        pytest.skip("baseline model files not on this machine")
    g = GMRa.load(path)
    assert g.max_hold_ticks == 5 and g.n_states in (3, 4)
    y = g.predict_sequence(g.means[:5, g.in_idx])
    assert np.all(np.isfinite(y))
