"""PaHMM and SingleLayerHMM: fitting, rest hypothesis, online step, files."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM, GaussianHMM
from threadpoolctl import threadpool_limits

from lfd_drake.learning.pahmm import (
    PaHMM,
    SingleLayerHMM,
    WindowScorer,
    decide,
    diag_gaussian_log_emissions,
    fit_left_right_categorical,
)
from lfd_drake.learning.serialization import ModelFileError

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
an = importlib.import_module("lfd_drake.scenarios.baggage_recognition.analysis")


@pytest.fixture(scope="module")
def models(baggage_models):
    return baggage_models


def _left_right(a: np.ndarray) -> bool:
    n = a.shape[-1]
    return bool(np.all(a[..., np.tril_indices(n, -1)[0], np.tril_indices(n, -1)[1]] == 0)
                and np.all(a[..., np.triu_indices(n, 2)[0], np.triu_indices(n, 2)[1]] == 0))


def test_left_right_structure_survives_training(models):
    pa = models.pahmm
    assert pa.transmats.shape == (4, 20, 20)
    assert _left_right(pa.transmats) and _left_right(pa.obj_transmats)
    assert _left_right(models.hohmm.transmats)
    np.testing.assert_allclose(pa.startprobs[:, 0], 1.0)
    # Every state keeps some self-transition and the chain still moves forward.
    assert np.all(np.diagonal(pa.transmats, axis1=1, axis2=2)[:, :-1] < 1.0)
    # Table I: take, give and wave are cooperative, scanning is not.
    assert pa.cooperative.tolist() == [True, False, True, True]
    assert pa.theta.shape == (4, 20, 8) and pa.k.shape == (4, 20, 3)


def test_behaviour_types_of_other_demonstrations():
    # Seed 1 is the demonstration whose noisy scan segment used to come out cooperative.
    from lfd_drake.learning.pahmm import PaHMM

    demo, _, _ = sc._demonstration(sc.Config.quick(), 1)
    with threadpool_limits(1):
        pa = PaHMM.fit(demo, 20, 4, seed=1)
    assert pa.cooperative.tolist() == [True, False, True, True]


def test_categorical_emissions_have_a_floor():
    # One segment that never shows "none" or "partner": the fitted emissions still give
    # every symbol at least floor / n_symbols, so one detector glitch cannot veto a model.
    x = np.array([1] * 12 + [3] * 30 + [1] * 10)
    _, trans, b = fit_left_right_categorical(x, 4, 4, emission_floor=0.05)
    assert b.min() >= 0.05 / 4 - 1e-12
    np.testing.assert_allclose(b.sum(1), 1.0)
    _, _, b0 = fit_left_right_categorical(x, 4, 4, emission_floor=0.0)
    assert b0.min() < 1e-3  # without the floor the unseen symbols are (nearly) impossible


def test_duration_prior_known_values():
    # One frame of "user", seven of "between", four of "partner"; three states, mean dwell
    # 12 / 3 = 4. Maximum likelihood: the one-frame state never stays (a00 = 0), the second
    # stays 6 of 7 times. kappa = 1 adds 3 stays and 1 step per row:
    # a00 = (0 + 3) / (1 + 4) = 0.6, a11 = (6 + 3) / (7 + 4) = 9 / 11 on the hard
    # alignment. EM's fixed point is a little soft (state 0 takes ~4 % of frame 2):
    # 0.603 and 0.8176.
    x = np.array([1] + [3] * 7 + [2] * 4)
    _, t0, _ = fit_left_right_categorical(x, 3, 4, duration_prior=0.0)
    _, t1, b1 = fit_left_right_categorical(x, 3, 4, duration_prior=1.0)
    assert t0[0, 0] == pytest.approx(0.0, abs=1e-4)
    assert t0[1, 1] == pytest.approx(6 / 7, abs=1e-4)
    assert t1[0, 0] == pytest.approx(0.6, abs=0.01)
    assert t1[1, 1] == pytest.approx(9 / 11, abs=0.01)
    assert _left_right(t1) and t1[2, 2] == 1.0
    assert list(b1.argmax(1)) == [1, 3, 2]
    # A state of mean dwell keeps its maximum-likelihood value.
    y = np.array([1] * 4 + [3] * 4 + [2] * 4)
    _, u0, _ = fit_left_right_categorical(y, 3, 4)
    _, u1, _ = fit_left_right_categorical(y, 3, 4, duration_prior=1.0)
    np.testing.assert_allclose(u1, u0, atol=1e-4)
    with pytest.raises(ValueError, match="duration_prior"):
        fit_left_right_categorical(x, 3, 4, duration_prior=-1.0)


def test_object_scorer_equals_categorical_hmm(models):
    pa = models.pahmm.with_settings(observe_none=True)
    rng = np.random.default_rng(2)
    obs = rng.integers(0, 4, 12)
    ws = WindowScorer(pa.obj_startprobs, pa.obj_transmats, 50)
    for o in obs:
        ll, _, _ = ws.step(pa.object_log_b(int(o)))
    for m in range(pa.n_behaviours):
        c = CategoricalHMM(pa.obj_startprobs.shape[1], n_features=4)
        c.startprob_, c.transmat_ = pa.obj_startprobs[m], pa.obj_transmats[m]
        c.emissionprob_ = pa.obj_emissions[m]
        assert ll[m] == pytest.approx(c.score(obs[:, None]), rel=1e-9)


def test_missed_detection_is_not_an_object_observation(models):
    # Default: "no object" (a missed detection) is marginalised, like a dropout.
    pa = models.pahmm
    assert pa.object_log_b(0) is None and pa.object_log_b(-1) is None
    ws = WindowScorer(pa.obj_startprobs, pa.obj_transmats, 50)
    ws_skip = WindowScorer(pa.obj_startprobs, pa.obj_transmats, 50)
    for o in (1, 1, 0, 0, 3, 0, 3, 2):
        ll, n, _ = ws.step(pa.object_log_b(o))
        ll_skip, n_skip, _ = ws_skip.step(None if o == 0 else pa.object_log_b(o))
    np.testing.assert_allclose(ll, ll_skip)
    assert n == n_skip == 5
    # The models were fitted without the misses: no state is a "none" state.
    assert pa.obj_emissions[:, :, 0].max() < 0.05
    pa_lit = pa.with_settings(observe_none=True)
    assert pa_lit.object_log_b(0) is not None


def test_gamma_zero_equals_hrihmm(models):
    pa = models.pahmm.with_settings(gamma=0.0)
    hri = SingleLayerHMM.from_pahmm(pa)
    rng = np.random.default_rng(4)
    X = rng.normal(0, 1, (60, 16)) * pa.feature_std + pa.feature_mean
    obj = rng.integers(0, 4, 60)
    pa.reset()
    hri.reset()
    for x, o in zip(X, obj, strict=True):
        a, b = pa.step(x, int(o)), hri.step(x)
        assert a.behaviour == b.behaviour
        np.testing.assert_allclose(a.confidence, b.confidence)
    # And the decision layer itself: gamma = 0 ignores the object model entirely.
    ll = np.array([-30.0, -1.0, -20.0])
    assert decide(ll, 10, np.array([0.0, -50, -50]), 10, 0.0, dim_hri=1)[0] == 1
    assert decide(ll, 10, np.array([0.0, -50, -50]), 10, 5.0, dim_hri=1)[0] == 0


def test_nan_features_degrade_to_object_model_then_none(models):
    pa = models.pahmm
    pa.reset()
    nan = np.full(16, np.nan)
    # Joints all missing (occlusion): the object layer alone decides. A bag carried from
    # the user through "between" to the partner is take's signature, the reverse give's.
    for name, path in (("take", (1, 3, 2)), ("give", (2, 3, 1))):
        pa.reset()
        for symbol in np.repeat(path, 10):
            rec = pa.step(nan, int(symbol))
        assert rec.behaviour == pa.names.index(name), name
    # A bag lying still with the partner is what rest looks like as much as the start of
    # give (sticky rest object model): without the body there is no behaviour to name.
    pa.reset()
    for _ in range(30):
        rec = pa.step(nan, 2)
    assert rec.behaviour == -1
    pa.reset()
    for _ in range(10):
        rec = pa.step(nan, -1)
    assert rec.behaviour == -1 and np.isnan(rec.theta).all()


def test_save_load_roundtrip(models, tmp_path):
    pa, ho = models.pahmm, models.hohmm
    p = pa.save(tmp_path / "pahmm.npz")
    q = PaHMM.load(p)
    rng = np.random.default_rng(5)
    x = rng.normal(0, 1, 16) * pa.feature_std + pa.feature_mean
    pa.reset()
    q.reset()
    assert pa.step(x, 1).confidence.tolist() == q.step(x, 1).confidence.tolist()
    h2 = SingleLayerHMM.load(ho.save(tmp_path / "hohmm"))
    np.testing.assert_array_equal(h2.means, ho.means)
    with pytest.raises(ModelFileError):
        PaHMM.load(tmp_path / "hohmm.npz")


def test_demonstration_without_long_behaviours_is_a_clear_error():
    from lfd_drake.learning.pahmm import Demonstration

    pts = np.array([[0.0, 0, 1.2], [0, 0.2, 1.4], [0, 0.2, 1.1], [0, 0.2, 0.85],
                    [0, -0.2, 1.4], [0, -0.2, 1.1], [0, -0.2, 0.85]])
    user = np.repeat(pts[None], 200, axis=0)
    user[100:115, 3, 0] += 0.3  # half a second of wrist movement
    partner = user + [1.2, 0.0, 0.0]
    demo = Demonstration(user, partner, np.zeros((200, 3)))
    with pytest.raises(ValueError, match="no behaviour of at least 1.0 s"):
        PaHMM.fit(demo)
    with pytest.raises(ValueError, match="must be"):
        PaHMM.fit(Demonstration(user[:, :5], partner, np.zeros((200, 3))))


def test_variances_are_tied_over_states_and_behaviours(models):
    for key in ("pahmm", "hohmm", "hohmm_distances"):
        v = getattr(models, key).variances
        np.testing.assert_allclose(v, np.broadcast_to(v[0, 0], v.shape))
        assert v.min() >= sc.Config().min_covar - 1e-12
    # HRIHMM is the PaHMM's HRI bank.
    np.testing.assert_array_equal(models.hrihmm.variances, models.pahmm.variances)


def test_tied_variance_is_the_ml_variance_of_the_alignment():
    from lfd_drake.learning.pahmm import _fit_gaussian_lr

    rng = np.random.default_rng(11)
    t = np.linspace(0, 1, 60)[:, None]
    segs = [2.0 * t + rng.normal(0, 0.02, (60, 1)), 2.6 * t + rng.normal(0, 0.3, (60, 1))]
    with threadpool_limits(1):
        _, _, means, var, paths = _fit_gaussian_lr(segs, 6, 1e-3, 0, tied_variance=True)
    resid = np.concatenate([s - m[p] for s, m, p in zip(segs, means, paths, strict=True)])
    np.testing.assert_allclose(var, np.mean(resid ** 2), rtol=1e-12)


def test_tied_variance_prefers_the_closer_demonstration():
    """A precise demonstration next to a noisy one: a new performance close to the precise
    one but outside its narrow per-state variances is still attributed to it once the
    variances are shared (with per-state variances the broader model wins)."""
    from lfd_drake.learning.pahmm import _fit_gaussian_lr

    rng = np.random.default_rng(12)
    levels = np.repeat([0.0, 1.0, 2.0], 20)[:, None]  # three held poses, 20 frames each
    segs = [levels + rng.normal(0, 0.01, (60, 1)), 1.3 * levels + rng.normal(0, 0.3, (60, 1))]
    new = 1.1 * levels + rng.normal(0, 0.01, (60, 1))  # half as far from the first

    def scores(tied):
        with threadpool_limits(1):
            sp, tm, mu, var, _ = _fit_gaussian_lr(segs, 3, 1e-3, 0, tied_variance=tied)
        out = []
        for m in range(2):
            h = GaussianHMM(3, covariance_type="diag", init_params="", params="")
            h.startprob_, h.transmat_, h.means_, h.covars_ = sp[m], tm[m], mu[m], var[m]
            with threadpool_limits(1):
                out.append(h.score(new))
        return out

    per_state, tied = scores(False), scores(True)
    assert per_state[1] > per_state[0]  # the noisy demonstration wins without tying
    assert tied[0] > tied[1]  # the closer one wins with a shared metric


def test_hohmm_sees_the_pahmm_object_observation(models):
    from lfd_drake.learning.pahmm import hohmm_object_features

    pa, ho, hd = models.pahmm, models.hohmm, models.hohmm_distances
    assert ho.object_input == "state" and ho.n_features == 16 + 3
    assert hd.object_input == "distances" and hd.n_features == 16 + 2
    assert models.hrihmm.object_input == "none"
    rng = np.random.default_rng(8)
    F = rng.normal(0, 1, (6, 16)) * pa.feature_std + pa.feature_mean
    obj = np.array([1, 1, 0, -1, 3, 2])
    X = ho.observations(F, obj)
    np.testing.assert_array_equal(X[:, :16], F)
    np.testing.assert_array_equal(X[:, 16:], hohmm_object_features(obj))
    # Standardised like the joints: one-hot columns have the demonstration's mean and sd.
    assert np.all(ho.feature_std[16:] > 0) and np.all(ho.feature_std[16:] < 0.51)
    # A missed detection is marginalised: the emission is the joint-only density, exactly
    # as the PaHMM's object filter skips the frame.
    lb = ho.gaussian_log_b(X[2])
    z = (F[2] - ho.feature_mean[:16]) / ho.feature_std[:16]
    np.testing.assert_allclose(lb, diag_gaussian_log_emissions(
        z, ho.means[..., :16], ho.variances[..., :16]))
    assert pa.object_log_b(int(obj[2])) is None and pa.object_log_b(int(obj[3])) is None
    # An observed state adds its one-hot dimensions.
    assert not np.allclose(ho.gaussian_log_b(X[0]), diag_gaussian_log_emissions(
        (F[0] - ho.feature_mean[:16]) / ho.feature_std[:16], ho.means[..., :16],
        ho.variances[..., :16]))


def test_hohmm_object_state_separates_take_from_give(models):
    """Joints lost and the bag with the partner (the start of a give, see the PaHMM test
    above): the object columns alone make the single-layer model vote give."""
    ho = models.hohmm
    X = ho.observations(np.full((20, 16), np.nan), np.full(20, 2))
    ll = ho.window_scores(X)["ll"][-1]
    cand = np.flatnonzero(ho.cooperative)
    assert ho.names[cand[np.argmax(ll[cand])]] == "give", ll
    # Everything unobserved (joints lost, detector miss): no observation at all.
    assert ho.gaussian_log_b(ho.observations(np.full((1, 16), np.nan), [0])[0]) is None


def test_single_layer_save_load_keeps_object_input(models, tmp_path):
    ho = models.hohmm
    h2 = SingleLayerHMM.load(ho.save(tmp_path / "ho"))
    assert h2.object_input == "state" and h2.observe_none == ho.observe_none
    with pytest.raises(ValueError):
        ho.with_settings(object_input="bogus")


def test_rest_model_from_known_rest_frames():
    from lfd_drake.learning.pahmm import fit_rest_model

    rng = np.random.default_rng(21)
    z = rng.normal(0, 0.3, (200, 4)) + [1.0, -2.0, 0.0, 0.5]
    z[10:15] = np.nan  # a dropout is ignored
    sym = np.array([1] * 120 + [2] * 60 + [0] * 20)  # 20 missed detections
    mean, var, emis = fit_rest_model(z, sym, tied_variance=None, min_covar=0.05)
    np.testing.assert_allclose(mean, np.nanmean(z, axis=0))
    np.testing.assert_allclose(var, np.maximum(np.nanvar(z, axis=0), 0.05))
    # Histogram of the observed symbols (+1 pseudo-count each), floor-mixed; misses left out.
    counts = np.array([1.0, 121.0, 61.0, 1.0])
    np.testing.assert_allclose(emis, 0.95 * counts / counts.sum() + 0.05 / 4)
    _, var_t, _ = fit_rest_model(z, sym, tied_variance=np.full(4, 0.2))
    np.testing.assert_allclose(var_t, 0.2)  # the behaviours' metric when tied
    with pytest.raises(ValueError):
        fit_rest_model(np.full((5, 4), np.nan))


def test_models_carry_a_rest_model(models):
    pa = models.pahmm
    assert pa.has_rest and pa.rest_mean.shape == (16,)
    np.testing.assert_array_equal(pa.rest_variance, pa.variances[0, 0])  # tied metric
    # The user rests with hanging arms: velocities ~0 (standardised: about -mean/sd).
    vel0 = -pa.feature_mean[8:] / pa.feature_std[8:]
    assert np.all(np.abs(pa.rest_mean[8:] - vel0) < 0.5)
    for key in ("hohmm", "hohmm_distances", "hrihmm"):
        assert getattr(models, key).has_rest
    np.testing.assert_array_equal(models.hrihmm.rest_mean, pa.rest_mean)


def test_grouped_rest_model_known_values_and_density():
    from scipy.stats import multivariate_normal

    from lfd_drake.learning.pahmm import fit_rest_model

    # Two joints and a one-hot object column; the bag with the user (1) in 3 rest frames,
    # with the partner (2) in 1, and missed (0) in 1 (left out of the grouping).
    z = np.array([[0.0, 1.0, 1.0], [0.2, 1.2, 1.0], [0.1, 0.8, 1.0], [1.0, 0.0, -1.0],
                  [5.0, 5.0, np.nan]])
    g = np.array([1, 1, 1, 2, 0])
    mean, var, emis, w = fit_rest_model(z, None, tied_variance=np.full(3, 0.04),
                                        groups=g)
    np.testing.assert_allclose(mean, [[0.1, 1.0, 1.0], [1.0, 0.0, -1.0]])
    np.testing.assert_allclose(w, [0.75, 0.25])
    np.testing.assert_allclose(var, 0.05)  # floored at min_covar
    assert emis is None
    with pytest.raises(ValueError, match="one entry per rest frame"):
        fit_rest_model(z, groups=g[:3])
    # The single-layer model's rest emission is the mixture density (scipy as oracle).
    D = 3
    sl = SingleLayerHMM(("a",), np.ones((1, 1)), np.ones((1, 1, 1)), np.zeros((1, 1, D)),
                        np.ones((1, 1, D)), np.zeros(D), np.ones(D), [True],
                        rest_mean=mean, rest_variance=var, rest_weights=w)
    x = np.array([0.5, 0.4, 0.1])
    ref = np.log(sum(wk * multivariate_normal(mk, np.diag(var)).pdf(x)
                     for wk, mk in zip(w, mean, strict=True)))
    assert sl.rest_log_b(x)[0, 0] == pytest.approx(ref, rel=1e-12)
    # A missing column is marginalised in every component.
    x2 = np.array([0.5, np.nan, 0.1])
    ref2 = np.log(sum(wk * multivariate_normal(mk[[0, 2]], np.diag(var[[0, 2]])).pdf(x2[[0, 2]])
                      for wk, mk in zip(w, mean, strict=True)))
    assert sl.rest_log_b(x2)[0, 0] == pytest.approx(ref2, rel=1e-12)
    # Shapes are checked.
    args = (("a",), np.ones((1, 1)), np.ones((1, 1, 1)), np.zeros((1, 1, D)),
            np.ones((1, 1, D)), np.zeros(D), np.ones(D), [True])
    with pytest.raises(ValueError, match="rest_weights"):
        SingleLayerHMM(*args, rest_mean=mean, rest_variance=var)
    with pytest.raises(ValueError, match="rest_weights"):
        SingleLayerHMM(*args, rest_mean=mean, rest_variance=var, rest_weights=[0.5, 0.6])


def test_hohmm_user_at_rest_is_none_wherever_the_bag_is(models):
    """HOHMM's rest hypothesis explains a resting user with the bag at either person (its
    one-state predecessor lost every such window to a behaviour)."""
    ho = models.hohmm
    assert ho.rest_mean.ndim == 2 and len(ho.rest_weights) == len(ho.rest_mean)
    pa = models.pahmm
    x_rest = pa.rest_mean * pa.feature_std + pa.feature_mean
    rng = np.random.default_rng(8)
    for where in (1, 2):  # with the user / with the partner
        ho.reset()
        for _ in range(30):
            x = ho.observations((x_rest + rng.normal(0, 0.05, 16) * pa.feature_std)[None],
                                [where])[0]
            rec = ho.step(x)
        assert rec.behaviour == -1 and rec.rest > rec.confidence.max(), (where, rec)


def test_hohmm_measures_the_joints_in_the_pahmm_units(models):
    pa, ho = models.pahmm, models.hohmm
    np.testing.assert_array_equal(ho.feature_mean[:16], pa.feature_mean)
    np.testing.assert_array_equal(ho.feature_std[:16], pa.feature_std)
    assert ho.feature_mean.shape == (19,)


def test_user_at_rest_is_none_online(models):
    pa = models.pahmm
    x_rest = pa.rest_mean * pa.feature_std + pa.feature_mean
    rng = np.random.default_rng(6)
    pa.reset()
    for _ in range(30):
        rec = pa.step(x_rest + rng.normal(0, 0.05, 16) * pa.feature_std, 1)
    assert rec.behaviour == -1 and rec.rest > rec.confidence.max()
    # The rest score is a one-state forward: the sum of the window's log-emissions, exactly
    # what WindowScorer gives for a one-state chain (with a dropout in between).
    from lfd_drake.learning.pahmm import RestScorer

    rs, ws1 = RestScorer(10), WindowScorer(np.ones((1, 1)), np.ones((1, 1, 1)), 10)
    for t in range(25):
        x = None if t == 7 else x_rest + rng.normal(0, 1, 16) * pa.feature_std
        lb = None if x is None else pa.rest_log_b(x)
        (a, na), (b, nb, _) = rs.step(lb), ws1.step(lb)
        assert a == pytest.approx(b[0], rel=1e-12) and na == nb
    # Without the rest model the decision is the confidence bar again (use_rest=False).
    off = pa.with_settings(use_rest=False)
    assert not off.has_rest and off.new_state().rest_hri is None
    off.reset()
    x = rng.normal(0, 1, 16) * pa.feature_std + pa.feature_mean
    rec = off.step(x, 2)
    m, conf = decide(*rec.scores, off.gamma, candidates=off.cooperative,
                     dim_hri=16, none_threshold=off.none_threshold)
    assert rec.behaviour == m and np.isnan(rec.rest)
    np.testing.assert_allclose(rec.confidence, conf)


def test_sticky_rest_object_model_known_values():
    from lfd_drake.learning.pahmm import WindowScorer, sticky_rest_object_model

    places = np.array([0.1, 0.3, 0.5, 0.1])
    sp, tm, log_b = sticky_rest_object_model(places, emission_floor=0.05)
    np.testing.assert_array_equal(tm[0], np.eye(4))
    hit, miss = 0.95 + 0.0125, 0.0125

    def window_ll(symbols):
        sc = WindowScorer(sp, tm, window=10)
        for s in symbols:
            ll, n, _ = sc.step(log_b[s])
        return float(ll[0]), n

    # Three detections of symbol 2: a mixture over resting places of i.i.d. frames.
    ll, n = window_ll([2, 2, 2])
    expected = np.log(0.5 * hit ** 3 + (0.1 + 0.3 + 0.1) * miss ** 3)
    assert n == 3 and ll == pytest.approx(expected, rel=1e-12)
    # A bag that moves is not at rest: each frame after the move is a detector error.
    moved, _ = window_ll([1, 1, 2])
    expected = np.log(0.3 * hit ** 2 * miss + 0.5 * miss ** 2 * hit + 0.2 * miss ** 3)
    assert moved == pytest.approx(expected, rel=1e-12) and moved < ll
    with pytest.raises(ValueError):
        sticky_rest_object_model([0.5, 0.6])


def test_sticky_rest_matches_a_behaviour_start_where_the_histogram_loses(models):
    # At rest with the bag at the partner, give's object model (its first state holds the
    # bag at the partner) explains the window; the sticky rest model does at least as well
    # per frame (a detection hit, log 0.9625, once the place is known), while the
    # one-state histogram scores every frame with that place's share of the resting frames.
    pa = models.pahmm
    g = pa.names.index("give")
    per_frame = {}
    for kind in ("sticky", "histogram"):
        ws = pa.with_settings(rest_object=kind).window_scores(np.full((40, 16), np.nan),
                                                              np.full(40, 2))
        per_frame[kind] = ws["ll_rest_obj"][-1] / ws["n_obj"][-1]
        give = ws["ll_obj"][-1, g] / ws["n_obj"][-1]
    assert per_frame["histogram"] == pytest.approx(np.log(pa.rest_obj_emission[2]))
    assert per_frame["sticky"] == pytest.approx(np.log(0.9625), abs=1e-3)
    assert per_frame["sticky"] >= give > per_frame["histogram"]


def test_new_settings_round_trip_and_legacy_files(models, tmp_path):
    from lfd_drake.learning.serialization import load_arrays, save_arrays

    pa = models.pahmm
    q = PaHMM.load(pa.save(tmp_path / "pa.npz"))
    assert (q.rest_object, q.rest_window) == ("sticky", 5)
    assert q.with_settings(anchored=False).rest_window == 0  # still the default
    assert models.hrihmm.with_settings(anchored=False).rest_window == 0
    h = SingleLayerHMM.load(models.hohmm.save(tmp_path / "ho.npz"))
    assert h.rest_window == 5 and h.with_settings(anchored=False).rest_window == 0
    # A file written before these settings existed decides as it did then.
    arrays, params = load_arrays(tmp_path / "pa.npz", "PaHMM")
    del params["rest_object"], params["rest_window"]
    old = PaHMM.load(save_arrays(tmp_path / "old.npz", "PaHMM", arrays, params))
    assert (old.rest_object, old.rest_window) == ("histogram", 0)


def test_rest_window_setting(models):
    pa = models.pahmm
    assert pa.rest_window == pa.min_observed == 5  # the default: the fewest voting frames
    assert models.hrihmm.rest_window == 5 and models.hohmm.rest_window == 5
    with pytest.raises(ValueError, match="rest_window"):
        pa.with_settings(rest_window=31)
    with pytest.raises(ValueError, match="rest_window"):
        pa.with_settings(anchored=False, rest_window=5)
    assert pa.with_settings(anchored=False).rest_window == 0  # the default follows
    assert pa.with_settings(anchored=False).with_settings(anchored=True).rest_window == 5
    assert pa.with_settings(rest_window=10).with_settings(window=60).rest_window == 10
    with pytest.raises(ValueError, match="rest_object"):
        pa.with_settings(rest_object="uniform")
    # One stage (0) and two stages differ only in the decision, not in the scores.
    one = pa.with_settings(rest_window=0)
    rng = np.random.default_rng(8)
    X = rng.normal(0, 1, (20, 16)) * pa.feature_std + pa.feature_mean
    a, b = one.window_scores(X, np.full(20, 1)), pa.window_scores(X, np.full(20, 1))
    np.testing.assert_array_equal(a["ll_hri"], b["ll_hri"])
    assert "tail" not in a and len(b["tail"]) == 20
