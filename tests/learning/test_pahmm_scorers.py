"""Window scorers of the PaHMM (lfd_drake.learning.pahmm.scorers)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from lfd_drake.learning.pahmm import (
    WindowScorer,
    diag_gaussian_log_emissions,
)

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
an = importlib.import_module("lfd_drake.scenarios.baggage_recognition.analysis")


def _random_lr(rng, M=3, N=6, D=4):
    from lfd_drake.learning.hmm import left_right_transmat

    tm = np.stack([left_right_transmat(N, p) for p in rng.uniform(0.6, 0.9, M)])
    means = rng.normal(0, 1, (M, N, D))
    var = rng.uniform(0.3, 1.5, (M, N, D))
    return tm, means, var


def _hmmlearn(start, tm, means, var):
    g = GaussianHMM(len(start), covariance_type="diag")
    g.startprob_, g.transmat_, g.means_, g.covars_ = start, tm, means, var
    return g


def test_window_scorer_sliding_equals_hmmlearn_score_and_decode():
    rng = np.random.default_rng(0)
    tm, means, var = _random_lr(rng)
    M, N, _ = means.shape
    F = 7
    uni = np.full((M, N), 1.0 / N)
    ws = WindowScorer(uni, tm, F, viterbi=True, anchored=False)
    X = rng.normal(0, 1.2, (25, 4))
    for t in range(len(X)):
        ll, n, state = ws.step(diag_gaussian_log_emissions(X[t], means, var))
        win = X[max(0, t - F + 1):t + 1]
        assert n == len(win)
        for m in range(M):
            g = _hmmlearn(uni[m], tm[m], means[m], var[m])
            assert ll[m] == pytest.approx(g.score(win), rel=1e-9, abs=1e-8)
            assert state[m] == g.decode(win)[1][-1]


def test_window_scorer_anchored_equals_hmmlearn_difference_and_dropout():
    rng = np.random.default_rng(1)
    tm, means, var = _random_lr(rng)
    M, N, _ = means.shape
    start = np.zeros((M, N))
    start[:, 0] = 1.0
    F = 6
    ws = WindowScorer(start, tm, F, viterbi=True)
    X = np.cumsum(rng.normal(0, 0.3, (20, 4)), axis=0)
    X[9] = np.nan  # a dropout: marginalised out
    for t in range(len(X)):
        lb = None if np.isnan(X[t]).all() else diag_gaussian_log_emissions(X[t], means, var)
        ll, n, state = ws.step(lb)
    for m in range(M):
        g = _hmmlearn(start[m], tm[m], means[m], var[m])
        keep = ~np.isnan(X).any(axis=1)
        # Without the gap the reference is hmmlearn's own score.
        assert _score_with_gap(g, X[:9], keep[:9]) == pytest.approx(g.score(X[:9]), rel=1e-9)
        # Marginalising frame 9 out = scoring the sequence without it, with A^2 across it.
        full = _score_with_gap(g, X, keep)
        head = _score_with_gap(g, X[:len(X) - F], keep[:len(X) - F])
        assert ll[m] == pytest.approx(full - head, rel=1e-9)
    assert n == F


def _score_with_gap(g, X, keep):
    """Reference forward pass with missing frames (emission 1) in probability space."""
    alpha = g.startprob_.copy()
    logp = 0.0
    for t in range(len(X)):
        if t > 0:
            alpha = alpha @ g.transmat_
        if keep[t]:
            b = np.exp(diag_gaussian_log_emissions(X[t], g.means_, g._covars_))
            alpha = alpha * b
            c = alpha.sum()
            logp += np.log(c)
            alpha /= c
    return logp


def test_window_and_rest_scorer_tails_known_values():
    from lfd_drake.learning.pahmm import RestScorer, WindowScorer

    rng = np.random.default_rng(3)
    sp = np.array([[1.0, 0.0, 0.0]])
    tm = np.array([[[0.8, 0.2, 0.0], [0.0, 0.7, 0.3], [0.0, 0.0, 1.0]]])
    lbs = [None if t == 6 else np.log(rng.uniform(0.05, 1.0, (1, 3))) for t in range(12)]
    full = WindowScorer(sp, tm, window=100)  # cumulative: every frame since the onset
    win = WindowScorer(sp, tm, window=8)
    rest, rest_sum = RestScorer(window=8), []
    cum = []
    for t, lb in enumerate(lbs):
        ll, n, _ = full.step(lb)
        win.step(lb)
        cum.append((float(ll[0]), n))
        r = None if lb is None else float(lb[0, 0])
        rest.step(r)
        rest_sum.append(0.0 if r is None else r)
        for k in (1, 3, 8):
            tl, tn = win.tail(k)
            lo, no = cum[t - k] if t >= k else (0.0, 0)
            assert tl[0] == pytest.approx(cum[t][0] - lo, abs=1e-9)
            assert tn == cum[t][1] - no
            rl, rn = rest.tail(k)
            assert rl == pytest.approx(sum(rest_sum[max(0, t - k + 1):t + 1]), abs=1e-12)
            assert rn == sum(lbs[j] is not None for j in range(max(0, t - k + 1), t + 1))
    with pytest.raises(ValueError):
        win.tail(9)
    with pytest.raises(ValueError):
        WindowScorer(sp, tm, window=8, anchored=False).tail(3)


def test_anchored_viterbi_state_is_the_end_of_the_viterbi_path_not_the_filtered_argmax():
    """Issue 21: the reported state (which selects the robot's response) is the last state
    of hmmlearn's Viterbi path of everything since the onset; on this data the filtered
    argmax differs from it on some frames."""
    rng = np.random.default_rng(1)
    tm, means, var = _random_lr(rng)
    M, N, _ = means.shape
    start = np.zeros((M, N))
    start[:, 0] = 1.0
    ws = WindowScorer(start, tm, 6, viterbi=True)
    X = np.cumsum(rng.normal(0, 0.3, (60, 4)), axis=0)
    differs = 0
    for t in range(len(X)):
        _, _, state = ws.step(diag_gaussian_log_emissions(X[t], means, var))
        for m in range(M):
            g = _hmmlearn(start[m], tm[m], means[m], var[m])
            assert state[m] == g.decode(X[:t + 1])[1][-1], (t, m)
            differs += int(np.argmax(g.predict_proba(X[:t + 1])[-1]) != state[m])
    assert differs > 0  # the test can tell the two apart


def test_unreachable_state_cannot_win_and_bad_log_b():
    """log(0) is -inf: an observation far likelier under a state the chain cannot reach yet
    leaves the score equal to hmmlearn's (a finite stand-in for log 0 let such a state win
    with a penalty of ~745 nats)."""
    tm = np.array([[[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]]])
    start = np.array([[1.0, 0.0, 0.0]])
    means = np.array([[[0.0], [1.0], [100.0]]])
    var = np.full((1, 3, 1), 0.01)
    ws = WindowScorer(start, tm, 5, viterbi=True)
    X = np.array([[0.0], [60.0]])  # frame 2 is ~5e5 nats likelier under state 2
    for x in X:
        ll, n, state = ws.step(diag_gaussian_log_emissions(x, means, var))
    g = _hmmlearn(start[0], tm[0], means[0], var[0])
    assert ll[0] == pytest.approx(g.score(X), rel=1e-12)
    assert state[0] == g.decode(X)[1][-1] == 1
    # -inf is a valid log-emission; NaN and +inf are not; an impossible observation raises
    # and leaves the scorer as it was.
    from lfd_drake.learning.hmm.forward import ImpossibleObservationError

    ll2, _, _ = ws.step(np.array([[-np.inf, -1.0, 0.0]]))
    assert np.isfinite(ll2).all()
    before = ws.tail(3)
    with pytest.raises(ImpossibleObservationError):
        ws.step(np.array([[-np.inf, -np.inf, -np.inf]]))
    assert ws.tail(3)[1] == before[1] and ws.tail(3)[0] == pytest.approx(before[0])
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError):
            ws.step(np.array([[bad, 0.0, 0.0]]))
