"""Tests of the PaHMM window scorers (lfd_drake.learning.pahmm.scorers) against a plain
reference forward pass and max-product written here, pinning what mutation testing found
unchecked: both scoring modes with dropouts, the dense (non-banded) max-product, reset,
the copies returned, and the argument checks with their messages."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.pahmm.scorers import (
    RestScorer,
    WindowScorer,
    diag_gaussian_log_emissions,
)


# ------------------------------------------------------------ reference
def ref_forward(start, trans, log_bs):
    """Per-frame log normaliser (0 for a dropout ``None``) of one forward pass."""
    alpha, out = None, []
    for t, lb in enumerate(log_bs):
        pred = start.copy() if t == 0 else alpha @ trans
        if lb is None:
            alpha, c = pred, 1.0
        else:
            a = pred * np.exp(lb)
            c = a.sum()
            alpha = a / c
        out.append(np.log(c))
    return np.array(out)


def ref_viterbi_end(start, trans, log_bs):
    """Last state of the max-product path (dropouts: no emission term)."""
    with np.errstate(divide="ignore"):
        ls, lt = np.log(start), np.log(trans)
    d = None
    for t, lb in enumerate(log_bs):
        d = ls.copy() if t == 0 else np.max(d[:, None] + lt, axis=0)
        if lb is not None:
            d = d + lb
    return int(np.argmax(d))


def chains(rng, M=2, N=4):
    """(banded left-right, dense ergodic) transition stacks."""
    lr = np.zeros((M, N, N))
    for m in range(M):
        p = rng.uniform(0.5, 0.9, N)
        for i in range(N):
            if i + 1 < N:
                lr[m, i, i], lr[m, i, i + 1] = p[i], 1 - p[i]
            else:
                lr[m, i, i] = 1.0
    dense = rng.dirichlet(np.ones(N), size=(M, N))
    return lr, dense


def log_b_stream(rng, T, M, N, gaps=(3, 7, 8)):
    return [None if t in gaps else rng.normal(-2.0, 1.5, (M, N)) for t in range(T)]


@pytest.mark.parametrize("kind", ["banded", "dense"])
@pytest.mark.parametrize("anchored", [True, False])
def test_window_scores_and_viterbi_states_equal_the_reference(kind, anchored):
    rng = np.random.default_rng(11 if anchored else 12)
    M, N, F, T = 2, 4, 4, 14
    lr, dense = chains(rng, M, N)
    tm = lr if kind == "banded" else dense
    if anchored:
        sp = np.zeros((M, N))
        sp[:, 0] = 1.0
    else:
        sp = rng.dirichlet(np.ones(N), size=M)
    ws = WindowScorer(sp, tm, F, viterbi=True, anchored=anchored)
    assert ws._banded is (kind == "banded")
    lbs = log_b_stream(rng, T, M, N)
    states_seen = set()
    for t in range(T):
        ll, n, state = ws.step(lbs[t])
        lo = max(0, t - F + 1)
        assert n == sum(lb is not None for lb in lbs[lo:t + 1])
        assert ws.n_steps == t + 1
        for m in range(M):
            per = [None if lb is None else lb[m] for lb in lbs]
            if anchored:
                want = ref_forward(sp[m], tm[m], per[:t + 1])[lo:].sum()
                want_state = ref_viterbi_end(sp[m], tm[m], per[:t + 1])
            else:
                want = ref_forward(sp[m], tm[m], per[lo:t + 1]).sum()
                want_state = ref_viterbi_end(sp[m], tm[m], per[lo:t + 1])
            assert ll[m] == pytest.approx(want, rel=1e-10, abs=1e-10), (t, m)
            assert state[m] == want_state, (t, m)
            states_seen.add(int(state[m]))
    assert len(states_seen) > 1


def test_a_skip_transition_is_not_banded():
    tm = np.array([[[0.5, 0.3, 0.2], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]]])
    ws = WindowScorer(np.array([[1.0, 0.0, 0.0]]), tm, 3, viterbi=True)
    assert ws._banded is False
    lbs = [np.array([[-5.0, -5.0, 0.0]]), np.array([[-5.0, -5.0, 0.0]])]
    for lb in lbs:
        _, _, state = ws.step(lb)
    assert state[0] == 2 == ref_viterbi_end(np.array([1.0, 0, 0]), tm[0], [b[0] for b in lbs])


@pytest.mark.parametrize("anchored", [True, False])
def test_reset_forgets_everything_and_outputs_are_copies(anchored):
    rng = np.random.default_rng(5)
    lr, _ = chains(rng, 2, 3)
    sp = np.full((2, 3), 1.0 / 3)
    lbs = log_b_stream(rng, 9, 2, 3, gaps=(2,))
    a = WindowScorer(sp, lr, 4, viterbi=True, anchored=anchored)
    for lb in lbs[:6]:
        out = a.step(lb)
        out[0][:] = 123.0  # the caller may modify what it gets
    a.reset()
    assert a.n_steps == 0
    b = WindowScorer(sp, lr, 4, viterbi=True, anchored=anchored)
    for lb in lbs:
        la, na, sa = a.step(lb)
        lb_, nb, sb = b.step(lb)
        np.testing.assert_array_equal(la, lb_)
        assert na == nb
        np.testing.assert_array_equal(sa, sb)
    c = WindowScorer(sp, lr, 4, viterbi=False, anchored=anchored)
    ll, n, state = c.step(lbs[0])
    assert state is None and n == 1


def test_window_of_one_frame():
    rng = np.random.default_rng(2)
    lr, _ = chains(rng, 1, 3)
    sp = np.full((1, 3), 1.0 / 3)
    ws = WindowScorer(sp, lr, 1, anchored=False)
    lbs = log_b_stream(rng, 5, 1, 3, gaps=(2,))
    for lb in lbs:
        ll, n, _ = ws.step(lb)
        want = 0.0 if lb is None else ref_forward(sp[0], lr[0], [lb[0]])[0]
        assert ll[0] == pytest.approx(want, rel=1e-12, abs=1e-12) and n == int(lb is not None)


def test_constructor_and_tail_messages():
    sp = np.array([[1.0, 0.0]])
    tm = np.array([[[0.5, 0.5], [0.0, 1.0]]])
    WindowScorer(sp, tm, 1)
    with pytest.raises(ValueError, match=r"^startprobs \(M, N\) and transmats \(M, N, N\) "
                                         r"expected, got \(2,\) and \(1, 2, 2\)$"):
        WindowScorer(sp[0], tm, 3)
    with pytest.raises(ValueError, match=r"^startprobs \(M, N\) and transmats"):
        WindowScorer(sp, tm[0], 3)
    with pytest.raises(ValueError, match=r"^window must be >= 1, got 0$"):
        WindowScorer(sp, tm, 0)
    for bad_sp, bad_tm in ((np.array([[0.9, 0.0]]), tm),
                           (sp, np.array([[[0.5, 0.4], [0.0, 1.0]]])),
                           (np.array([[1.2, -0.2]]), tm),
                           (sp, np.array([[[1.5, -0.5], [0.0, 1.0]]]))):
        with pytest.raises(ValueError, match="^startprobs and transmats must be stochastic$"):
            WindowScorer(bad_sp, bad_tm, 3)
    ws = WindowScorer(sp, tm, 4)
    ws.tail(1)
    ws.tail(4)
    for k in (0, 5):
        with pytest.raises(ValueError, match=rf"^tail length must be in \[1, 4\], got {k}$"):
            ws.tail(k)
    with pytest.raises(ValueError, match="^tail scores need anchored scoring$"):
        WindowScorer(sp, tm, 4, anchored=False).tail(1)


# ------------------------------------------------------------------ rest
def test_rest_scorer_ring_tail_and_messages():
    r = RestScorer(3)
    outs = [r.step(v) for v in (-1.0, None, np.array([-2.0]), -4.0)]
    assert outs == [(-1.0, 1), (-1.0, 1), (-3.0, 2), (-6.0, 2)]
    assert all(type(o[0]) is float and type(o[1]) is int for o in outs)
    assert r.tail(1) == (-4.0, 1) and r.tail(2) == (-6.0, 2) and r.tail(3) == (-6.0, 2)
    r.reset()
    assert r.step(None) == (0.0, 0) and r.tail(3) == (0.0, 0)
    assert RestScorer(1).step(-2.5) == (-2.5, 1)
    with pytest.raises(ValueError, match=r"^window must be >= 1, got 0$"):
        RestScorer(0)
    for k in (0, 4):
        with pytest.raises(ValueError, match=rf"^tail length must be in \[1, 3\], got {k}$"):
            r.tail(k)


# ------------------------------------------------------------- emissions
def test_diagonal_emissions_by_hand_with_missing_dimensions():
    means = np.array([[0.0, 5.0], [1.0, 1.0]])
    var = np.array([[2.0, 1.0], [0.5, 4.0]])
    x = np.array([1.0, 3.0])
    want = [-0.5 * (1 / 2 + 4 / 1 + np.log(2 * np.pi * 2) + np.log(2 * np.pi * 1)),
            -0.5 * (0 / 0.5 + 4 / 4 + np.log(2 * np.pi * 0.5) + np.log(2 * np.pi * 4))]
    np.testing.assert_allclose(diag_gaussian_log_emissions(x, means, var), want, rtol=1e-14)
    part = [-0.5 * (1 / 2 + np.log(2 * np.pi * 2)), -0.5 * (0.0 + np.log(2 * np.pi * 0.5))]
    np.testing.assert_allclose(diag_gaussian_log_emissions([1.0, np.nan], means, var), part,
                               rtol=1e-14)
    np.testing.assert_allclose(diag_gaussian_log_emissions([1, None], means, var), part,
                               rtol=1e-14)
    np.testing.assert_array_equal(diag_gaussian_log_emissions([np.nan, np.inf], means, var),
                                  [0.0, 0.0])
    x2 = [3.0, np.nan]  # |x - mu| = 3 and 2: the square, not another power
    part2 = [-0.5 * (9 / 2 + np.log(2 * np.pi * 2)), -0.5 * (4 / 0.5 + np.log(2 * np.pi * 0.5))]
    np.testing.assert_allclose(diag_gaussian_log_emissions(x2, means, var), part2, rtol=1e-14)
    # A stack (M, N, D) of models: the sums run over the dimensions, with and without NaN.
    mm = np.stack([means, means + 1.0, 2.0 * means])
    vv = np.stack([var, 2.0 * var, var + 0.5])
    for xx in (x, np.array(x2)):
        stacked = diag_gaussian_log_emissions(xx, mm, vv)
        assert stacked.shape == (3, 2)
        for i in range(3):
            np.testing.assert_allclose(stacked[i], diag_gaussian_log_emissions(xx, mm[i], vv[i]),
                                       rtol=1e-14)


def test_defaults_and_zero_probabilities_without_warnings():
    import warnings

    sp = np.array([[1.0, 0.0, 0.0]])
    tm = np.array([[[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # log(0) = -inf is intended, not a warning
        ws = WindowScorer(sp, tm, 3)
        assert ws.anchored is True and ws.viterbi is False
        assert ws.step(np.zeros((1, 3)))[2] is None
