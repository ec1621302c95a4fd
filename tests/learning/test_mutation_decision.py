"""Tests of the PaHMM decision layer (lfd_drake.learning.pahmm.decision) with hand-worked
numbers, pinning what mutation testing found unchecked: the per-scalar normalisation of
eq. (5), the abstention and confidence boundaries, the rest hypothesis, the two-stage
decision's paths and what ``decide_tick`` / ``decide_series`` pass on."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.features.skeleton import N_ANGLES, N_FEATURES
from lfd_drake.learning.pahmm.decision import (
    OnlineState,
    Recognition,
    _one_model,
    decide,
    decide_series,
    decide_tick,
    decide_two_stage,
    decide_with_rest,
)
from lfd_drake.learning.pahmm.scorers import RestScorer, WindowScorer

ALL = np.ones(3, dtype=bool)


def softmax(v):
    e = np.exp(np.asarray(v, dtype=float) - np.max(v))
    return e / e.sum()


# ------------------------------------------------------------- eq. (5)
def test_hri_posterior_is_a_softmax_of_the_per_scalar_log_likelihood():
    # Default dim_hri = 16 features: ll / (n * 16) with n = 5 frames.
    ll = np.array([-160.0, -240.0, -320.0])  # per scalar: -2, -3, -4
    m, conf = decide(ll, 5, None, 0, 0.0, candidates=ALL)
    assert N_FEATURES == 16 and m == 0
    np.testing.assert_allclose(conf, softmax([-2.0, -3.0, -4.0]), rtol=1e-13)
    # dim_hri given: ll / (n * dim).
    _, conf = decide(ll, 5, None, 0, 0.0, candidates=ALL, dim_hri=8)
    np.testing.assert_allclose(conf, softmax([-4.0, -6.0, -8.0]), rtol=1e-13)
    # Fewer scalars than one: divided by 1, not by the fraction.
    _, conf = decide([-1.0, -2.0, -3.0], 1, None, 0, 0.0, candidates=ALL, min_observed=1,
                     dim_hri=0.5)
    np.testing.assert_allclose(conf, softmax([-1.0, -2.0, -3.0]), rtol=1e-13)


def test_weighted_sum_with_the_object_layer_by_hand():
    ll_h = np.array([-16.0, -32.0, -48.0]) * 5  # per scalar -1, -2, -3 (n 5, D 16)
    ll_o = np.array([-15.0, -5.0, -10.0])       # per scalar -3, -1, -2 (n 5, D 1)
    m, conf = decide(ll_h, 5, ll_o, 5, 0.5, candidates=ALL)
    want = (softmax([-1, -2, -3]) + 0.5 * softmax([-3, -1, -2])) / 1.5
    np.testing.assert_allclose(conf, want, rtol=1e-13)
    assert conf.max() < 0.5 and m == -1  # below the default bar of 0.5: none
    # dim_obj divides the object likelihood.
    _, conf = decide(ll_h, 5, ll_o, 5, 0.5, candidates=ALL, dim_obj=5)
    want = (softmax([-1, -2, -3]) + 0.5 * softmax([-0.6, -0.2, -0.4])) / 1.5
    np.testing.assert_allclose(conf, want, rtol=1e-13)
    # gamma 0 ignores the object layer, even an impossible one.
    m, conf = decide(ll_h, 5, np.full(3, -np.inf), 5, 0.0, candidates=ALL)
    np.testing.assert_allclose(conf, softmax([-1, -2, -3]), rtol=1e-13)
    with pytest.raises(ValueError, match=r"^gamma must be >= 0, got -0.1$"):
        decide(ll_h, 5, ll_o, 5, -0.1, candidates=ALL)


def test_abstention_at_min_observed():
    ll_h = np.array([-16.0, -32.0, -48.0])
    ll_o = np.array([-3.0, -1.0, -2.0])
    # Default min_observed = 5: 5 frames vote, 4 do not.
    _, both = decide(ll_h * 5, 5, ll_o * 5, 5, 1.0, candidates=ALL)
    np.testing.assert_allclose(both, (softmax([-1, -2, -3]) + softmax([-3, -1, -2])) / 2,
                               rtol=1e-13)
    m, obj_only = decide(ll_h * 4, 4, ll_o * 5, 5, 1.0, candidates=ALL)
    np.testing.assert_allclose(obj_only, softmax([-3, -1, -2]), rtol=1e-13)
    assert m == 1
    _, hri_only = decide(ll_h * 5, 5, ll_o * 4, 4, 1.0, candidates=ALL)
    np.testing.assert_allclose(hri_only, softmax([-1, -2, -3]), rtol=1e-13)
    m, none = decide(ll_h, 4, ll_o, 4, 1.0, candidates=ALL)
    assert m == -1
    np.testing.assert_array_equal(none, np.zeros(3))


def test_confidence_bar_is_inclusive_and_candidates_mask():
    # Two equal candidates: S = 0.5 exactly, which meets the default bar of 0.5.
    m, conf = decide([-1.0, -1.0, -9.0], 1, None, 0, 0.0, candidates=[True, True, False],
                     min_observed=1, dim_hri=1)
    np.testing.assert_array_equal(conf, [0.5, 0.5, 0.0])
    assert m == 0
    m, _ = decide([-1.0, -1.0, -9.0], 1, None, 0, 0.0, candidates=[True, True, False],
                  min_observed=1, dim_hri=1, none_threshold=0.51)
    assert m == -1
    # A masked behaviour never wins, however likely.
    m, conf = decide([0.0, -5.0, -6.0], 1, None, 0, 0.0, candidates=[False, True, True],
                     min_observed=1, dim_hri=1)
    assert m == 1 and conf[0] == 0.0
    np.testing.assert_allclose(conf[1:], softmax([-5.0, -6.0]), rtol=1e-13)


def test_rest_hypothesis_by_hand():
    ll = np.array([-1.0, -2.0, -4.0])
    m, conf, rest = decide_with_rest(ll, 1, None, 0, 0.0, -3.0, None, candidates=ALL,
                                     min_observed=1, dim_hri=1)
    p = softmax([-1.0, -2.0, -4.0, -3.0])
    np.testing.assert_allclose(conf, p[:3], rtol=1e-13)
    assert rest == pytest.approx(p[3], rel=1e-13) and isinstance(rest, float) and m == 0
    # Rest is a candidate even when every behaviour is masked: then it wins.
    m, conf, rest = decide_with_rest(ll, 1, None, 0, 0.0, -3.0, None,
                                     candidates=[False, False, False], min_observed=1,
                                     dim_hri=1)
    assert m == -1 and rest == 1.0
    # The object layer's rest term takes part with the same gamma.
    m, conf, rest = decide_with_rest(ll, 1, np.array([-2.0, -2.0, -2.0]), 1, 1.0, -3.0, -5.0,
                                     candidates=ALL, min_observed=1, dim_hri=1)
    po = softmax([-2.0, -2.0, -2.0, -5.0])
    np.testing.assert_allclose(conf, (p[:3] + po[:3]) / 2, rtol=1e-13)
    assert rest == pytest.approx((p[3] + po[3]) / 2, rel=1e-13)
    # With rest modelled there is no confidence bar: S_0 < 0.5 still wins.
    assert m == 0 and conf[0] < 0.5


# ------------------------------------------------------------ two stages
def test_two_stage_paths_and_their_confidences():
    kw = {"candidates": ALL, "dim_hri": 1}
    full = (np.array([-10.0, -11.0, -30.0]), 10, None, 0, -8.0, None)
    tail = (np.array([-5.0, -3.0, -15.0]), 5, None, 0, -20.0, None)  # 5 = min_observed
    m, conf, rest = decide_two_stage(full, tail, 0.0, **kw)
    # Stage 1 on the tail: rest loses; stage 2 on the whole window, no confidence bar.
    _, _, rest_tail = decide_with_rest(*tail[:4], 0.0, *tail[4:], **kw)
    want = softmax([-1.0, -1.1, -3.0])
    assert m == 0 and rest == rest_tail
    np.testing.assert_allclose(conf, want, rtol=1e-13)
    assert conf[0] < 0.5  # below the default bar, decided anyway
    # Four tail frames (< min_observed = 5): the one-stage decision on the window.
    tail4 = (tail[0], 4, None, 0, tail[4], None)
    one = decide_with_rest(*full[:4], 0.0, *full[4:], **kw)
    got = decide_two_stage(full, tail4, 0.0, **kw)
    assert got[0] == one[0] == -1 and got[2] == one[2]  # rest wins on the whole window
    np.testing.assert_allclose(got[1], one[1], rtol=1e-13)
    # min_observed given: 4 tail frames then suffice for the two-stage decision.
    got = decide_two_stage(full, tail4, 0.0, min_observed=4, **kw)
    rest_tail4 = decide_with_rest(*tail4[:4], 0.0, *tail4[4:], min_observed=4, **kw)[2]
    assert got[0] == 0 and got[2] == rest_tail4
    # Rest wins on the tail: none, with the tail's confidences.
    tail_rest = (np.array([-30.0, -30.0, -30.0]), 5, None, 0, -1.0, None)
    m, conf, rest = decide_two_stage(full, tail_rest, 0.0, **kw)
    _, conf_t, rest_t = decide_with_rest(*tail_rest[:4], 0.0, *tail_rest[4:], **kw)
    assert m == -1 and rest == rest_t
    np.testing.assert_array_equal(conf, conf_t)


# ---------------------------------------------------- decide_tick / series
SETTINGS = {"candidates": ALL, "min_observed": 2, "none_threshold": 0.9, "dim_hri": 2,
            "dim_obj": 3}


def test_decide_tick_passes_every_setting_to_the_path_it_takes():
    ll_h, ll_o = np.array([-4.0, -5.0, -9.0]), np.array([-6.0, -18.0, -18.0])
    # No rest model: decide (bar 0.9 applies) and NaN rest.
    m, conf, rest = decide_tick((ll_h, 2, ll_o, 2, None, None), 0.7, **SETTINGS)
    m2, conf2 = decide(ll_h, 2, ll_o, 2, 0.7, **SETTINGS)
    assert m == m2 == -1 and np.isnan(rest) and 0.5 < conf.max() < 0.9  # the bar is 0.9
    np.testing.assert_array_equal(conf, conf2)
    want = (softmax(ll_h / 4) + 0.7 * softmax(ll_o / 6)) / 1.7
    np.testing.assert_allclose(conf, want, rtol=1e-13)
    # Rest, no tail: decide_with_rest.
    got = decide_tick((ll_h, 2, ll_o, 2, -7.0, -8.0), 0.7, **SETTINGS)
    ref = decide_with_rest(ll_h, 2, ll_o, 2, 0.7, -7.0, -8.0, **SETTINGS)
    assert got[0] == ref[0] and got[2] == ref[2]
    np.testing.assert_array_equal(got[1], ref[1])
    # Rest and a tail: decide_two_stage.
    full = (ll_h, 2, ll_o, 2, -7.0, -8.0)
    tail = (ll_h / 2, 2, ll_o / 2, 2, -9.0, -9.0)
    got = decide_tick(full, 0.7, tail, **SETTINGS)
    ref = decide_two_stage(full, tail, 0.7, **SETTINGS)
    assert got[0] == ref[0] >= 0 and got[2] == ref[2]
    np.testing.assert_array_equal(got[1], ref[1])
    # Defaults of decide_tick equal decide's.
    a = decide_tick((ll_h * 40, 5, ll_o * 5, 5, None, None), 0.7, candidates=ALL)
    b = decide(ll_h * 40, 5, ll_o * 5, 5, 0.7, candidates=ALL)
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[1], b[1])


def _series_inputs():
    rng = np.random.default_rng(4)
    T = 6
    ll_h = rng.normal(-6.0, 2.0, (T, 3))
    ll_o = rng.normal(-4.0, 2.0, (T, 3))
    n_h = np.array([1, 2, 3, 3, 1, 2])
    n_o = np.array([3, 3, 1, 2, 2, 3])
    r_h = rng.normal(-6.0, 2.0, T)
    r_o = rng.normal(-4.0, 2.0, T)
    tail = [(ll_h[t] / 2, int(n_h[t]), ll_o[t] / 2, int(n_o[t]), r_h[t] / 2, r_o[t] / 2)
            for t in range(T)]
    return ll_h, n_h, ll_o, n_o, r_h, r_o, tail


@pytest.mark.parametrize("layers", ["all", "no_object", "no_rest_object", "no_tail",
                                    "no_rest"])
def test_decide_series_is_decide_tick_per_tick(layers):
    ll_h, n_h, ll_o, n_o, r_h, r_o, tail = _series_inputs()
    kw = {**SETTINGS, "none_threshold": 0.4}
    if layers == "no_object":
        ll_o = n_o = None
    if layers == "no_rest_object":
        r_o = None
    if layers == "no_rest":
        r_h = None
    tl = None if layers == "no_tail" else tail
    got = decide_series(ll_h, n_h, ll_o, n_o, 0.8, rest_hri=r_h, rest_obj=r_o, tail=tl, **kw)
    want = []
    for t in range(len(ll_h)):
        lo = None if ll_o is None else ll_o[t]
        no = 0 if n_o is None else int(n_o[t])
        rh = None if r_h is None else r_h[t]
        ro = None if r_h is None or r_o is None else r_o[t]
        tt = None
        if r_h is not None and tl is not None:
            th, tn, to, tno, trh, tro = tl[t]
            tt = (th, tn, None, 0, trh, None) if ll_o is None else (th, tn, to, tno, trh, tro)
        want.append(decide_tick((ll_h[t], int(n_h[t]), lo, no, rh, ro), 0.8, tt, **kw)[0])
    np.testing.assert_array_equal(got, want)
    assert got.shape == (6,)
    # The inputs reach more than one decision (else the comparison proves little).
    assert len(set(want)) > 1


def test_decide_series_drops_the_tail_object_scores_without_an_object_layer():
    ll_h = np.array([[-2.0, -2.5, -9.0]])
    # The tail's object scores would make rest win; without an object layer they are unused.
    tail = [(np.array([-1.0, -1.2, -9.0]), 2, np.full(3, -30.0), 2, -5.0, 0.0)]
    got = decide_series(ll_h, [2], None, None, 5.0, rest_hri=np.array([-6.0]),
                        rest_obj=None, tail=tail, **SETTINGS)
    no_obj = decide_tick((ll_h[0], 2, None, 0, -6.0, None), 5.0,
                         (tail[0][0], 2, None, 0, -5.0, None), **SETTINGS)[0]
    with_obj = decide_tick((ll_h[0], 2, None, 0, -6.0, None), 5.0, tail[0], **SETTINGS)[0]
    assert got.tolist() == [no_obj] == [0] and with_obj == -1
    # With an object layer the tail keeps them.
    got = decide_series(ll_h, [2], np.full((1, 3), -1.0), [2], 5.0, rest_hri=np.array([-6.0]),
                        rest_obj=np.array([-1.0]), tail=tail, **SETTINGS)
    assert got.tolist() == [-1]


def test_default_candidates_and_integer_masks():
    ll_h, ll_o = np.array([-1.0, -2.0, -3.0]), np.array([-3.0, -1.0, -2.0])
    a = decide(ll_h, 1, ll_o, 1, 0.5, min_observed=1, dim_hri=1)
    b = decide(ll_h, 1, ll_o, 1, 0.5, candidates=ALL, min_observed=1, dim_hri=1)
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[1], b[1])
    c = decide(ll_h, 1, ll_o, 1, 0.5, candidates=[0, 1, 1], min_observed=1, dim_hri=1)
    e = decide(ll_h, 1, ll_o, 1, 0.5, candidates=[False, True, True], min_observed=1,
               dim_hri=1)
    np.testing.assert_array_equal(c[1], e[1])  # 0/1 entries are a mask, not indices
    assert c[1][0] == 0.0
    d = decide(ll_h, 1, ll_o, 1, 0.5, candidates=[True, True, False], min_observed=1,
               dim_hri=1)
    # The mask applies to the object layer too.
    want = (softmax([-1.0, -2.0]) + 0.5 * softmax([-3.0, -1.0])) / 1.5
    np.testing.assert_allclose(d[1], np.append(want, 0.0), rtol=1e-13)


def test_posteriors_stay_finite_far_from_zero():
    """Per-scalar log-likelihoods of either sign and any size (a peaked density gives large
    positive ones) are shifted by their maximum before the exponential."""
    for ll in ([4000.0, 3990.0, 0.0], [-9000.0, -9010.0, -9e4]):
        m, conf = decide(ll, 10, None, 0, 0.0, candidates=ALL, dim_hri=1)
        np.testing.assert_allclose(conf, softmax(np.array(ll) / 10), rtol=1e-12)
        assert m == 0


def test_rest_without_an_object_layer_ignores_gamma():
    ll = np.array([-1.0, -2.0, -4.0])
    a = decide_with_rest(ll, 5, None, 5, 0.5, -3.0, None, candidates=ALL, dim_hri=1)
    b = decide_with_rest(ll, 5, None, 0, 0.0, -3.0, None, candidates=ALL, dim_hri=1)
    assert a[0] == b[0] and a[2] == b[2]
    np.testing.assert_array_equal(a[1], b[1])


def test_two_stage_identification_keeps_the_candidates_mask():
    cand = np.array([False, True, True])
    full = (np.array([-1.0, -3.0, -4.0]), 5, None, 0, -9.0, None)
    tail = (np.array([-1.0, -3.0, -4.0]), 5, None, 0, -20.0, None)
    m, conf, _ = decide_two_stage(full, tail, 0.0, candidates=cand, dim_hri=1)
    assert m == 1 and conf[0] == 0.0


# ------------------------------------------------------------ containers
def test_one_model_and_defaults_of_the_containers():
    assert _one_model(2.5) == 2.5 and _one_model(np.array([-3.0])) == -3.0
    assert type(_one_model(np.float64(1.0))) is float
    r = Recognition(behaviour=1, confidence=np.ones(3) / 3)
    assert r.state == -1 and r.scores is None
    assert r.theta.shape == (N_ANGLES,) and np.isnan(r.theta).all()
    assert r.k.shape == (3,) and np.isnan(r.k).all() and np.isnan(r.c) and np.isnan(r.rest)
    sp, tm = np.array([[1.0, 0.0]]), np.array([[[0.5, 0.5], [0.0, 1.0]]])
    st = OnlineState(WindowScorer(sp, tm, 3), WindowScorer(sp, tm, 3),
                     rest_hri=RestScorer(3))
    assert st.onset is None and st.recent == [] and st.rest_obj is None and st.settle is None
    for sc in (st.hri, st.obj):
        sc.step(np.zeros((1, 2)))
    st.rest_hri.step(-1.0)
    st.restart()
    assert st.hri.n_steps == 0 and st.obj.n_steps == 0
    assert st.rest_hri.tail(3) == (0.0, 0)
    assert OnlineState(st.hri, st.obj).recent is not st.recent  # one list per state
