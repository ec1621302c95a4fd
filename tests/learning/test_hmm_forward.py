"""Tests of lfd_drake.learning.hmm.forward and .chain: the one forward step, dropouts,
stochastic matrices."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from helpers import random_hmm, reference_forward
from hmmlearn.hmm import CategoricalHMM, GaussianHMM
from scipy.stats import multivariate_normal

from lfd_drake.learning.hmm import (
    ImpossibleObservationError,
    OnlineForward,
    gaussian_log_emissions,
    left_right_transmat,
    stationary_distribution,
)

# Umbrella world: state 0 = rain, 1 = no rain; symbol 0 = umbrella, 1 = no umbrella.
UMB_START = np.array([0.5, 0.5])
UMB_TRANS = np.array([[0.7, 0.3], [0.3, 0.7]])
UMB_EMIT = np.array([[0.9, 0.1], [0.2, 0.8]])
UMB_OBS = [0, 0, 1, 0, 0]
# Brute force over the 32 state paths: P(O) = 0.0343037005, log P(O) = -3.3725020443.
UMB_LOGP = -3.372502044332175
# Filtered P(rain | o_1..5) = 0.8673 (the textbook value).
UMB_ALPHA5 = np.array([0.86733889, 0.13266111])


# ------------------------------------------------------------- forward
def test_umbrella_brute_force_value():
    total = 0.0
    for path in itertools.product([0, 1], repeat=5):
        p = UMB_START[path[0]] * UMB_EMIT[path[0], UMB_OBS[0]]
        for t in range(1, 5):
            p *= UMB_TRANS[path[t - 1], path[t]] * UMB_EMIT[path[t], UMB_OBS[t]]
        total += p
    assert total == pytest.approx(0.0343037005, abs=1e-10)
    assert np.log(total) == pytest.approx(UMB_LOGP, abs=1e-12)


def test_online_forward_umbrella():
    f = OnlineForward(UMB_START, UMB_TRANS)
    for o in UMB_OBS:
        alpha = f.step(np.log(UMB_EMIT[:, o]))
    assert f.log_likelihood == pytest.approx(UMB_LOGP, abs=1e-12)
    assert round(f.log_likelihood, 4) == -3.3725
    np.testing.assert_allclose(alpha, UMB_ALPHA5, atol=1e-8)
    assert f.n_steps == 5
    # hmmlearn agrees.
    cat = CategoricalHMM(n_components=2)
    cat.startprob_, cat.transmat_, cat.emissionprob_ = UMB_START, UMB_TRANS, UMB_EMIT
    assert cat.score(np.array(UMB_OBS)[:, None]) == pytest.approx(f.log_likelihood, abs=1e-10)
    f.reset()
    assert f.log_likelihood == 0.0 and f.n_steps == 0
    np.testing.assert_array_equal(f.alpha, UMB_START)


def test_online_forward_matches_gaussian_hmm_score():
    start, trans, means, covs = random_hmm(0)
    model = GaussianHMM(n_components=3, covariance_type="full")
    model.startprob_, model.transmat_, model.means_, model.covars_ = start, trans, means, covs
    x = np.random.default_rng(1).normal(0.0, 2.5, size=(80, 2))
    log_b = gaussian_log_emissions(x, means, covs)
    ref_b = np.stack([multivariate_normal(means[k], covs[k]).logpdf(x) for k in range(3)], 1)
    np.testing.assert_allclose(log_b, ref_b, rtol=1e-12, atol=1e-12)
    f = OnlineForward(start, trans)
    alphas = f.filter(log_b)
    assert f.log_likelihood == pytest.approx(model.score(x), abs=1e-8)
    # alpha_T is also the smoothed posterior at T (beta_T = 1).
    np.testing.assert_allclose(alphas[-1], model.predict_proba(x)[-1], atol=1e-8)
    ref_alpha, ref_logp = reference_forward(start, trans, log_b)
    np.testing.assert_allclose(alphas, ref_alpha, atol=1e-10)
    assert f.log_likelihood == pytest.approx(ref_logp, abs=1e-8)


def test_forward_is_stable_for_tiny_likelihoods():
    f = OnlineForward(UMB_START, UMB_TRANS)
    # Emissions ~ exp(-2000): a naive product underflows to 0, the shifted one does not.
    for o in UMB_OBS:
        f.step(np.log(UMB_EMIT[:, o]) - 2000.0)
    assert f.log_likelihood == pytest.approx(UMB_LOGP - 5 * 2000.0, abs=1e-8)
    np.testing.assert_allclose(f.alpha, UMB_ALPHA5, atol=1e-8)


def test_dropout_predict_only_and_errors():
    f = OnlineForward(UMB_START, UMB_TRANS)
    f.step(np.log(UMB_EMIT[:, 0]))
    a1, ll1 = f.alpha, f.log_likelihood
    a2 = f.predict_only()
    np.testing.assert_allclose(a2, a1 @ UMB_TRANS, atol=1e-15)
    assert f.log_likelihood == ll1  # missing observation is marginalised out
    assert (f.n_steps, f.n_observed) == (2, 1)
    # Long dropout converges to the stationary distribution [0.5, 0.5].
    for _ in range(200):
        a = f.predict_only()
    np.testing.assert_allclose(a, [0.5, 0.5], atol=1e-12)
    # Dropout then observation == marginalising the missing symbol (sum of both symbols).
    g = OnlineForward(UMB_START, UMB_TRANS)
    g.step(np.log(UMB_EMIT[:, 0]))
    g.predict_only()
    g.step(np.log(UMB_EMIT[:, 0]))
    cat = CategoricalHMM(n_components=2)
    cat.startprob_, cat.transmat_, cat.emissionprob_ = UMB_START, UMB_TRANS, UMB_EMIT
    p = sum(np.exp(cat.score(np.array([[0], [m], [0]]))) for m in (0, 1))
    assert g.log_likelihood == pytest.approx(np.log(p), abs=1e-12)
    # NaN raises, state unchanged.
    before = (g.alpha, g.log_likelihood, g.n_steps)
    with pytest.raises(ValueError, match="NaN"):
        g.step([np.nan, 0.0])
    with pytest.raises(ImpossibleObservationError):
        g.step([-np.inf, -np.inf])
    after = (g.alpha, g.log_likelihood, g.n_steps)
    np.testing.assert_array_equal(before[0], after[0])
    assert before[1:] == after[1:]
    # -inf where the prediction has mass only is impossible too (left-right at t=1).
    lr = OnlineForward([1.0, 0.0], [[0.5, 0.5], [0.0, 1.0]])
    with pytest.raises(ImpossibleObservationError):
        lr.step([-np.inf, 0.0])
    np.testing.assert_allclose(lr.step([0.0, -np.inf]), [1.0, 0.0])
    # An observation far likelier under an unreachable state is unlikely, not impossible.
    lr.reset()
    np.testing.assert_allclose(lr.step([-1000.0, 0.0]), [1.0, 0.0])
    assert lr.log_likelihood == pytest.approx(-1000.0, abs=1e-12)


def test_forward_state_size_is_constant():
    start, trans, means, covs = random_hmm(3)
    f = OnlineForward(start, trans)
    x = np.random.default_rng(0).normal(size=(1000, 2))
    log_b = gaussian_log_emissions(x, means, covs)

    def footprint():
        return sorted((k, v.shape) for k, v in vars(f).items() if isinstance(v, np.ndarray))

    for row in log_b[:10]:
        f.step(row)
    first = footprint()
    for row in log_b[10:]:
        f.step(row)
        f.predict_only()
    assert footprint() == first
    assert f.alpha.shape == (3,) and f.n_steps == 10 + 2 * 990


def test_stochastic_validation():
    with pytest.raises(ValueError, match="rows must sum to 1"):
        OnlineForward([0.5, 0.5], [[0.5, 0.4], [0.5, 0.5]])
    with pytest.raises(ValueError, match="negative"):
        OnlineForward([1.5, -0.5], UMB_TRANS)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        OnlineForward([0.5, 0.5], np.eye(3))
    with pytest.raises(ValueError, match="NaN"):
        OnlineForward([0.5, 0.5], [[np.nan, 1.0], [0.5, 0.5]])
    f = OnlineForward(UMB_START, UMB_TRANS)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        f.step([0.0, 0.0, 0.0])


def test_stationary_distribution():
    # [[0.9, 0.1], [0.5, 0.5]]: p0 * 0.1 = p1 * 0.5 -> p = [5/6, 1/6].
    np.testing.assert_allclose(stationary_distribution([[0.9, 0.1], [0.5, 0.5]]),
                               [5 / 6, 1 / 6], atol=1e-12)
    np.testing.assert_allclose(stationary_distribution(left_right_transmat(3, 0.8)),
                               [0.0, 0.0, 1.0], atol=1e-12)
