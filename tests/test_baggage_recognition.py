"""Tests of the PaHMM recogniser, its systems and the baggage_recognition scenario."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from hmmlearn.hmm import CategoricalHMM, GaussianHMM
from threadpoolctl import threadpool_limits

from lfd_drake.learning.pahmm import (
    MotionOnset,
    PaHMM,
    SingleLayerHMM,
    UserFeatureExtractor,
    WindowScorer,
    arm_angles,
    away_from_rest,
    cooperative_flags,
    decide,
    diag_gaussian_log_emissions,
    fit_left_right_categorical,
    object_state,
    segment_by_rest,
)
from lfd_drake.learning.serialization import ModelFileError

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")


@pytest.fixture(scope="module")
def models():
    with threadpool_limits(1):
        return sc.teach(sc.Config.quick(), seed=0, progress=False)


def _left_right(a: np.ndarray) -> bool:
    n = a.shape[-1]
    return bool(np.all(a[..., np.tril_indices(n, -1)[0], np.tril_indices(n, -1)[1]] == 0)
                and np.all(a[..., np.triu_indices(n, 2)[0], np.triu_indices(n, 2)[1]] == 0))


# ------------------------------------------------------------------ learning
def test_left_right_structure_survives_training(models):
    pa = models["pahmm"]
    assert pa.transmats.shape == (4, 20, 20)
    assert _left_right(pa.transmats) and _left_right(pa.obj_transmats)
    assert _left_right(models["hohmm"].transmats)
    np.testing.assert_allclose(pa.startprobs[:, 0], 1.0)
    # Every state keeps some self-transition and the chain still moves forward.
    assert np.all(np.diagonal(pa.transmats, axis1=1, axis2=2)[:, :-1] < 1.0)
    # Table I: take, give and wave are cooperative, scanning is not.
    assert pa.cooperative.tolist() == [True, False, True, True]
    assert pa.theta.shape == (4, 20, 8) and pa.k.shape == (4, 20, 3)


def test_segmentation_known_boundaries_and_short_segments():
    rng = np.random.default_rng(3)
    T = 300
    u = np.zeros((T, 8)) + rng.normal(0, 0.02, (T, 8))
    p = np.zeros((T, 8)) + rng.normal(0, 0.02, (T, 8))
    u[40:100, 0] += 1.0  # user behaviour 40..100 (2 s)
    p[90:130, 4] += 1.0  # partner answers, overlapping: one segment 40..130
    p[180:250, 1] += 0.8  # partner alone: 180..250
    u[270:280, 3] += 1.0  # 1/3 s twitch: rejected
    segs, rejected = segment_by_rest(u, p, 30.0)
    # Boundaries within the smoothing half-window (3 frames = 0.1 s) of the truth.
    np.testing.assert_allclose(segs, [(40, 130), (180, 250)], atol=3)
    assert len(rejected) == 1 and abs(rejected[0][0] - 270) <= 3
    short = np.zeros((T, 8))
    short[100:120, 0] = 1.0
    with pytest.raises(ValueError, match="1.0 s"):
        segment_by_rest(short, np.zeros((T, 8)), 30.0)


def test_behaviour_type_ignores_tracker_noise():
    """A user standing still under tracker noise and dropouts is not "cooperative".

    Eq. (4)'s per-frame flag fires on noise (the seed-1 demonstration had c_t = 1 on 26 % of
    the scan segment with the user still, which made scan a recognition candidate); the
    behaviour type uses the user's departure from the rest pose instead.
    """
    rng = np.random.default_rng(5)
    T = 200
    still = np.tile([0.1, 0.08, 0.0, 0.3, 0.1, 0.08, 0.0, 0.3], (T, 1))
    still = still + rng.normal(0, 0.1, (T, 8))  # ~ the simulated tracker at rest
    still[120:127] = np.nan  # a dropout
    still[170:178] = np.nan
    assert away_from_rest(still, 30.0).mean() < 0.05
    assert cooperative_flags(still).mean() > 0.05  # what made c_t unusable for the type
    moving = still.copy()
    moving[60:140, 0] += np.concatenate([np.linspace(0, 1.1, 40), np.linspace(1.1, 0, 40)])
    assert away_from_rest(moving, 30.0)[60:140].mean() > 0.5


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


def test_calibration_picks_the_best_pair_nearest_the_defaults():
    def counts(acc):  # 4 x 3 counts with the given diagonal share in each column
        c = np.zeros((4, 3))
        for j in range(3):
            c[j, j], c[3, j] = 100 * acc, 100 * (1 - acc)
        return c.tolist()

    cfg = sc.Config()
    grid = {"30": {"0.4": 0.90, "1.0": 0.93}, "60": {"0.4": 0.93, "1.0": 0.92}}
    base = {"hohmm": {"30": 0.8, "60": 0.85}, "hrihmm": {"30": 0.7, "60": 0.7},
            "hohmm_distances": {"30": 0.9, "60": 0.8}}
    rows = [{"gamma_window_sweep": {w: {g: counts(a) for g, a in gs.items()}
                                    for w, gs in grid.items()},
             "window_sweep": {w: {m: counts(base[m][w]) for m in base} for w in grid}}] * 2
    cal = sc.calibrate(rows, cfg)
    # 0.93 twice: the tie goes to gamma nearest 0.4 (F = 60), not to F nearest 30.
    assert (cal["window"], cal["gamma"], cal["gamma_key"]) == (60, 0.4, "0.4")
    assert cal["accuracy"]["30"]["1.0"] == pytest.approx(0.93)
    assert cal["n_trials"] == 2
    # Each baseline gets its own best F; a tie goes to the default F = 30.
    assert {m: b["window"] for m, b in cal["baselines"].items()} == \
        {"hohmm": 60, "hrihmm": 30, "hohmm_distances": 30}
    assert cal["baselines"]["hohmm"]["accuracy"]["60"] == pytest.approx(0.85)


def test_occlusion_summary_calibrates_gamma_per_radius_on_the_calibration_rows():
    def counts(acc):
        c = np.zeros((4, 3))
        for j in range(3):
            c[j, j], c[3, j] = 100 * acc, 100 * (1 - acc)
        return c.tolist()

    cfg = sc.Config(occlusion_windows=(30,))

    def row(accs, occluded):  # accs: {radius: {model: accuracy}}
        return {"n_ticks": 100, "occlusion_sweep": {
            r: {"occluded_joint_frames": occluded, "30": {m: counts(a) for m, a in am.items()}}
            for r, am in accs.items()}}

    ev = {"0.28": {"pahmm@0.4": 0.95, "pahmm@1.5": 0.90, "hohmm": 0.93},
          "0.8": {"pahmm@0.4": 0.85, "pahmm@1.5": 0.80, "hohmm": 0.90}}
    # On the calibration rows 1.5 wins at 0.8 m and ties at 0.28 m (tie -> 0.4).
    ca = {"0.28": {"pahmm@0.4": 0.9, "pahmm@1.5": 0.9, "hohmm": 0.5},
          "0.8": {"pahmm@0.4": 0.7, "pahmm@1.5": 0.8, "hohmm": 0.5}}
    out = sc.occlusion_summary([row(ev, 40)] * 2, [row(ca, 0)], cfg)
    assert out["0.28"]["occluded_arm_joint_share"] == pytest.approx(0.1)  # 80 / (4 * 200)
    a, b = out["0.28"]["30"], out["0.8"]["30"]
    assert a["pahmm"] == pytest.approx(0.95) and a["gamma_calibrated"] == 0.4
    assert b["gamma_calibrated"] == 1.5 and b["pahmm_calibrated"] == pytest.approx(0.80)
    assert b["hohmm"] == pytest.approx(0.90)  # chosen on calibration, scored on evaluation
    assert "pahmm_calibrated" not in sc.occlusion_summary([row(ev, 0)], [], cfg)["0.8"]["30"]


def test_cooperative_flag_eq4():
    u = np.zeros((120, 8))
    u[60:, 0] = np.linspace(0, 1.5, 60)  # 0.75 rad/s from frame 60
    c = cooperative_flags(u)
    assert c[:55].sum() == 0 and c[80:].all()


def test_arm_angles_invert_the_human_model():
    from pydrake.multibody.plant import MultibodyPlant

    from lfd_drake.systems.baggage import skeleton_points
    from lfd_drake.systems.models import add_human

    plant = MultibodyPlant(0.0)
    h = add_human(plant, 1.7, instance_name="u")
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    q = {"left": (0.4, 0.3, 0.5, 1.1), "right": (1.0, 0.2, -0.4, 0.8)}
    for side, vals in q.items():
        for j, v in zip(("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow"), vals,
                        strict=True):
            plant.GetJointByName(f"{side}_{j}", h).set_angle(ctx, v)
    plant.GetJointByName("base_yaw", h).set_angle(ctx, 0.7)
    ang = arm_angles(skeleton_points(plant, ctx, h))
    np.testing.assert_allclose(ang, [*q["left"], *q["right"]], atol=1e-9)


def test_features_and_object_state():
    ex = UserFeatureExtractor(30.0, velocity_lag=3)
    outs = [ex.step(np.full(8, 0.1 * t)) for t in range(6)]
    np.testing.assert_allclose(outs[-1][8:], 3.0)  # 0.1 rad per frame at 30 Hz
    assert np.isnan(ex.step(np.full(8, np.nan))).all()
    np.testing.assert_allclose(ex.step(np.full(8, 0.7))[8:], 3.0)  # across the gap
    user, partner = np.array([0.0, 0, 1.2]), np.array([1.0, 0, 1.2])
    assert object_state([0.1, 0, 0.7], user, partner) == 1
    assert object_state([0.9, 0, 0.7], user, partner) == 2
    assert object_state([0.5, 0.1, 0.9], user, partner) == 3
    assert object_state([np.nan] * 3, user, partner) == 0


# ------------------------------------------------------------------ scoring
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


def test_object_scorer_equals_categorical_hmm(models):
    pa = models["pahmm"].with_settings(observe_none=True)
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
    pa = models["pahmm"]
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
    pa = models["pahmm"].with_settings(gamma=0.0)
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
    pa = models["pahmm"]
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
    pa, ho = models["pahmm"], models["hohmm"]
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


def test_motion_onset():
    on = MotionOnset()
    flags = [on.step(np.zeros(8)) for _ in range(40)]
    ramp = [on.step(np.full(8, 0.03 * k)) for k in range(30)]
    assert not any(flags) and sum(ramp) == 1
    # With the rest pose: a pause with the arm held out is not a rest, so moving on from it
    # is no onset; the same motion from the rest pose is one.
    rest = np.zeros(8)
    for start, expected in ((np.full(8, 0.5), 0), (rest, 1)):
        on = MotionOnset(rest_angles=rest, rest_tol=0.25)
        flags = [on.step(start) for _ in range(40)]
        ramp = [on.step(start + 0.03 * k) for k in range(30)]
        assert not any(flags) and sum(ramp) == expected
    with pytest.raises(ValueError):
        MotionOnset(rest_angles=np.zeros(3))


# ------------------------------------------------------------------ systems
def test_recognizer_system_through_ports(models):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from lfd_drake.systems.baggage import PaHMMRecognizer

    pa = models["pahmm"]
    b = DiagramBuilder()
    rec = b.AddNamedSystem("recognizer", PaHMMRecognizer(pa))
    feat = b.AddSystem(ConstantVectorSource(np.full(16, np.nan)))  # occluded user
    # The bag carried from the partner through "between" to the user (give's signature),
    # one third of a second each, as a zero-order hold.
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    path = PiecewisePolynomial.ZeroOrderHold([0.0, 1 / 3, 2 / 3, 2.0],
                                             np.array([[2.0, 3.0, 1.0, 1.0]]))
    obj = b.AddSystem(TrajectorySource(path))
    b.Connect(feat.get_output_port(), rec.GetInputPort("user_features"))
    b.Connect(obj.get_output_port(), rec.GetInputPort("object_state"))
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(1.0)
    ctx = rec.GetMyContextFromRoot(sim.get_context())
    assert rec.GetOutputPort("behaviour").Eval(ctx)[0] == pa.names.index("give")
    assert rec.GetOutputPort("confidence").Eval(ctx).shape == (4,)
    assert 0 <= rec.GetOutputPort("state").Eval(ctx)[0] < 20
    assert np.isfinite(rec.GetOutputPort("response_k").Eval(ctx)).all()
    with pytest.raises(TypeError):
        PaHMMRecognizer("not a model")


def test_tracker_noise_dropouts_and_occlusion():
    from lfd_drake.systems.baggage import SkeletonNoise, TrackerErrors

    pts = np.array([[1.0, 0, 1.2], [1, 0.2, 1.4], [0.8, 0.2, 1.2], [0.6, 0.2, 1.1],
                    [1, -0.2, 1.4], [1, -0.2, 1.1], [1, -0.2, 0.85]])
    noise = SkeletonNoise(np.random.default_rng(0), (0, 0, 1.85),
                          TrackerErrors(p_dropout=0.0, p_jump=0.0))
    bag = np.array([0.45, 0.17, 1.2])  # right in front of the left wrist/elbow
    occ = noise.occluded(pts, bag)
    assert occ[3] and not occ[6]
    first, ok = noise.apply(pts, None)
    frozen, _ = noise.apply(pts + 0.1, bag)
    np.testing.assert_array_equal(frozen[3], first[3])  # frozen joint
    # With its own occlusion generator the noise and dropouts do not depend on how often
    # joints are occluded (the offline occlusion sweep's common random numbers).
    runs = []
    for radius in (0.0, 0.5):
        sk = SkeletonNoise(np.random.default_rng(4), (0, 0, 1.85),
                           TrackerErrors(p_dropout=0.2, occlusion_radius_m=radius),
                           occlusion_rng=np.random.default_rng(5))
        runs.append([sk.apply(pts, bag) for _ in range(50)])
    assert [ok for _, ok in runs[0]] == [ok for _, ok in runs[1]]
    assert sum(not ok for _, ok in runs[0]) > 0
    np.testing.assert_array_equal(runs[0][-1][0][0], runs[1][-1][0][0])  # torso: never hidden
    drop = SkeletonNoise(np.random.default_rng(0), (0, 0, 1.85), TrackerErrors(p_dropout=1.0))
    out, ok = drop.apply(pts)
    assert not ok and np.isnan(out).all()


# ------------------------------------------------------------------ scenario
def test_quick_evaluation_one_participant(models, tmp_path):
    """One participant at the three locations: PaHMM recognises each behaviour."""
    from lfd_drake.eval.report import EvalContext

    cfg = sc.Config.quick()
    ctx = EvalContext(seed=0, n_trials=sc.QUICK_TRIALS, out_dir=tmp_path, progress=False)
    with threadpool_limits(1):
        rep = sc.evaluate(cfg, models, ctx)
    m = rep.metrics
    assert m["n_ok"] == sc.QUICK_TRIALS
    for key in ("pahmm", "hohmm", "hrihmm", "hohmm_distances"):
        c = np.asarray(m["confusion"][key])
        assert c.shape == (4, 3)
        np.testing.assert_allclose(c.sum(axis=0), 1.0)
        assert m["accuracy"][key] == pytest.approx(np.mean(np.diag(c[:3])))
        for k in ("interval", "instances", "argmax"):
            ck = np.asarray(m[f"confusion_{k}"][key])
            assert ck.shape == (4, 3)
            np.testing.assert_allclose(ck.sum(axis=0), 1.0)
            assert m[f"accuracy_{k}"][key] == pytest.approx(np.mean(np.diag(ck[:3])))
    # The split by object-window content partitions the main counts.
    for w, per in m["window_sweep_per_behaviour"].items():
        assert np.mean(list(per["pahmm"].values())) == pytest.approx(
            m["window_sweep"][w]["pahmm"])
    sets = [r["set"] for r in m["per_trial"]]
    assert sets == ["evaluation"] * sc.QUICK_TRIALS + ["calibration"] * cfg.calibration_trials
    on = m["online"]
    np.testing.assert_allclose(np.asarray(on["confusion"]).sum(axis=0), 1.0)
    assert 0.0 <= on["named_at_rest"] <= 1.0 and on["n_rest_ticks"] > 0
    share = m["shared_window_share"]
    assert set(share) == {"take", "give", "wave"}
    assert 0.0 < share["take"] < 1.0 and share["wave"] == 0.0
    assert m["per_behaviour_accuracy_shared_window"]["pahmm"]["wave"] is None
    for b in ("take", "give"):
        main = m["per_behaviour_accuracy"]["pahmm"][b]
        sh = m["per_behaviour_accuracy_shared_window"]["pahmm"][b]
        inf = m["per_behaviour_accuracy_informative_window"]["pahmm"][b]
        if sh is not None:  # the main accuracy is the share-weighted mix of the two
            assert main == pytest.approx(share[b] * sh + (1 - share[b]) * inf, abs=1e-9)
    # With gamma and F chosen on other participants, each behaviour is recognised on most
    # ticks; every model has its calibrated variant, on a window that was swept.
    assert {f"{k}_calibrated" for k in sc.MODELS} <= set(m["confusion"])
    assert m["calibration"]["window"] in sc.Config.quick().window_sweep
    cal = np.asarray(m["confusion"]["pahmm_calibrated"])
    assert np.all(np.diag(cal[:3]) > 0.5), np.diag(cal[:3])
    # The object model is what separates give from take: PaHMM beats the joints-only model.
    assert m["accuracy"]["pahmm_calibrated"] > m["accuracy"]["hrihmm"]
    assert m["accuracy"]["pahmm"] >= m["accuracy"]["hrihmm"] - 1e-9
    assert m["recognizer_step_us"] > 0
    # The tracker's error counts come from the trackers' own state, per trial and in total.
    te = m["tracker_errors"]
    assert te["frames"] > 0 and te["dropout_frames"] > 0  # this seed drops some frames
    assert 0.0 <= te["occluded_arm_joint_share"] <= 1.0
    assert 0 <= te["occluded_joint_frames"] <= 4 * te["frames"]
    assert te["demonstration"]["frames"] > 0 and set(te["demonstration"]) >= {"user", "partner"}
    # The recogniser ran online with the calibrated settings, and is saved with them.
    assert (m["online"]["gamma"], m["online"]["window"]) == \
        (m["calibration"]["gamma"], m["calibration"]["window"])
    saved = PaHMM.load(tmp_path / "pahmm_calibrated.npz")
    assert (saved.gamma, saved.window) == (m["calibration"]["gamma"], m["calibration"]["window"])
    assert "calibration.png" in rep.figures
    for fig in rep.figures:
        assert (tmp_path / fig).stat().st_size > 1000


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


# --------------------------------------------------------- tied variances
def test_variances_are_tied_over_states_and_behaviours(models):
    for key in ("pahmm", "hohmm", "hohmm_distances"):
        v = models[key].variances
        np.testing.assert_allclose(v, np.broadcast_to(v[0, 0], v.shape))
        assert v.min() >= sc.Config().min_covar - 1e-12
    # HRIHMM is the PaHMM's HRI bank.
    np.testing.assert_array_equal(models["hrihmm"].variances, models["pahmm"].variances)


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


# ------------------------------------------------------------ scored ticks
def _arm_skeleton(flex):
    """``(T, 7, 3)`` straight arms hanging at ``flex`` (rad) forward, torso at the origin."""
    T = len(flex)
    sk = np.zeros((T, 7, 3))
    sk[:, 0] = [0.0, 0.0, 1.2]
    for i, y in ((1, 0.2), (4, -0.2)):
        d = np.stack([np.sin(flex), np.zeros(T), -np.cos(flex)], axis=1)
        sk[:, i] = [0.0, y, 1.45]
        sk[:, i + 1] = sk[:, i] + 0.3 * d
        sk[:, i + 2] = sk[:, i + 1] + 0.25 * d
    return sk


def test_user_moving_marks_ticks_away_from_rest():
    from lfd_drake.systems.baggage import min_jerk

    T = 200
    flex = np.full(T, 0.1)
    s = np.arange(40) / 39.0
    flex[50:90] = 0.1 + 1.0 * min_jerk(s)  # 1.33 s minimum-jerk reach from frame 50
    flex[90:110] = 1.1
    flex[110:150] = 1.1 - 1.0 * min_jerk(s)  # and back, at rest from frame 150
    moving = sc.user_moving(_arm_skeleton(flex), rest_tol=0.25, latency=2)
    # Both arms flex together: the 6-angle norm is sqrt(2) * |flex - 0.1| (tolerance 0.25
    # rad), reached where min_jerk(s) = 0.177, i.e. ~11 frames into each move, + latency 2.
    first, last = np.flatnonzero(moving)[[0, -1]]
    assert 58 <= first <= 66, first
    assert 132 <= last <= 142, last
    assert moving[first:last + 1].all()
    assert not moving[:50].any() and not moving[150:].any()


def test_count_uses_the_mask():
    names = ("take", "scan", "give", "wave")
    pred = np.array([0, 0, 2, 2, -1, 3])
    counts = np.zeros((4, 3))
    sc._count(pred, "give", names, counts, skip=1,
              mask=np.array([1, 1, 1, 0, 1, 1], dtype=bool))
    # Ticks 1, 2, 4, 5 counted: take, give, none, wave in the "give" column.
    np.testing.assert_array_equal(counts[:, 1], [1, 1, 1, 1])
    assert counts[:, [0, 2]].sum() == 0


def test_shared_object_window_known_sequence():
    # user, between x3, miss, between, partner; window 3: shared while the last 3 frames
    # hold only between (3) or misses (0).
    o = np.array([1, 3, 3, 3, 0, 3, 2])
    np.testing.assert_array_equal(sc.shared_object_window(o, 3),
                                  [False, False, False, True, True, True, False])
    # Window 1: the frame itself; a window longer than the clip covers it from the start.
    np.testing.assert_array_equal(sc.shared_object_window(o, 1), (o == 3) | (o == 0))
    assert not sc.shared_object_window(o, 100).any()
    assert sc.shared_object_window(np.array([0, 0, 3]), 100).all()


def test_online_scores_known_sequence():
    names = ("take", "scan", "give", "wave")
    online = np.array([0, 0, 0, -1, 0, 0, 2, 2, -1, -1, 3, -1])
    moving = np.array([0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0], dtype=bool)
    counts, n_rest, n_named = sc.online_scores(online, [("take", 4, 8)], moving, names,
                                               skip_s=1 / 30)
    # Scored take ticks 4..7: take, take, give, give.
    np.testing.assert_array_equal(counts[:, 0], [2, 2, 0, 0])
    # Rest ticks: 1, 2, 3 (tick 0 skipped) and 8..11; named at 1, 2 and 10.
    assert (n_rest, n_named) == (7, 3)


def test_instance_vote_ignores_none_ticks():
    names = ("take", "scan", "give", "wave")
    assert sc._vote(np.array([-1, -1, -1, 2, 2, 0]), names, skip=0) == 1  # give row
    assert sc._vote(np.array([-1, -1, -1]), names, skip=0) == 3  # none
    assert sc._vote(np.array([0, 0, 0, 3, 3]), names, skip=0,
                    mask=np.array([0, 0, 1, 1, 1], dtype=bool)) == 2  # wave row


# ------------------------------------------------------- HOHMM inputs
def test_hohmm_object_encoding_known_sequence():
    from lfd_drake.learning.pahmm import hohmm_object_features

    states = np.array([1, 2, 3, 0, -1, 2])
    X = hohmm_object_features(states)  # default: "no object" is a missed detection
    nan = [np.nan] * 3
    np.testing.assert_array_equal(X, [[1, 0, 0], [0, 1, 0], [0, 0, 1], nan, nan, [0, 1, 0]])
    X4 = hohmm_object_features(states, observe_none=True)  # all four states observable
    np.testing.assert_array_equal(X4, [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                                       [1, 0, 0, 0], [np.nan] * 4, [0, 0, 1, 0]])
    with pytest.raises(ValueError):
        hohmm_object_features([4])


def test_hohmm_sees_the_pahmm_object_observation(models):
    from lfd_drake.learning.pahmm import hohmm_object_features

    pa, ho, hd = models["pahmm"], models["hohmm"], models["hohmm_distances"]
    assert ho.object_input == "state" and ho.n_features == 16 + 3
    assert hd.object_input == "distances" and hd.n_features == 16 + 2
    assert models["hrihmm"].object_input == "none"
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
    ho = models["hohmm"]
    X = ho.observations(np.full((20, 16), np.nan), np.full(20, 2))
    ll = ho.window_scores(X)["ll"][-1]
    cand = np.flatnonzero(ho.cooperative)
    assert ho.names[cand[np.argmax(ll[cand])]] == "give", ll
    # Everything unobserved (joints lost, detector miss): no observation at all.
    assert ho.gaussian_log_b(ho.observations(np.full((1, 16), np.nan), [0])[0]) is None


def test_single_layer_save_load_keeps_object_input(models, tmp_path):
    ho = models["hohmm"]
    h2 = SingleLayerHMM.load(ho.save(tmp_path / "ho"))
    assert h2.object_input == "state" and h2.observe_none == ho.observe_none
    with pytest.raises(ValueError):
        ho.with_settings(object_input="bogus")


# ------------------------------------------------------- rest hypothesis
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
    pa = models["pahmm"]
    assert pa.has_rest and pa.rest_mean.shape == (16,)
    np.testing.assert_array_equal(pa.rest_variance, pa.variances[0, 0])  # tied metric
    # The user rests with hanging arms: velocities ~0 (standardised: about -mean/sd).
    vel0 = -pa.feature_mean[8:] / pa.feature_std[8:]
    assert np.all(np.abs(pa.rest_mean[8:] - vel0) < 0.5)
    for key in ("hohmm", "hohmm_distances", "hrihmm"):
        assert models[key].has_rest
    np.testing.assert_array_equal(models["hrihmm"].rest_mean, pa.rest_mean)


def test_decide_with_rest_hypothesis():
    from lfd_drake.learning.pahmm import decide_with_rest

    cand = np.ones(3, dtype=bool)
    ll = np.array([-1.0, -1.1, -1.5])  # two similar behaviours share the evidence
    # Without a rest model the 0.5 confidence bar rejects the winner (S = 0.38) ...
    m, conf = decide(ll, 1, None, 0, 0.0, candidates=cand, min_observed=1, dim_hri=1)
    assert m == -1 and conf.max() < 0.5
    # ... with rest modelled the behaviour that beats rest is recognised,
    m, conf, rest = decide_with_rest(ll, 1, None, 0, 0.0, -3.0, None, candidates=cand,
                                     min_observed=1, dim_hri=1)
    assert m == 0 and conf[0] < 0.5 and rest < conf[0]
    np.testing.assert_allclose(conf.sum() + rest, 1.0)
    # and rest winning is "none".
    m, _, rest = decide_with_rest(ll, 1, None, 0, 0.0, -0.5, None, candidates=cand,
                                  min_observed=1, dim_hri=1)
    assert m == -1 and rest > 0.3
    # Eq. (5) runs over behaviours and rest with the same gamma: the object layer can
    # overrule a rest-looking joint window.
    m, _, _ = decide_with_rest(ll, 1, np.array([0.0, -9, -9]), 1, 5.0, -0.5, -9.0,
                               candidates=cand, min_observed=1, dim_hri=1)
    assert m == 0
    # Both layers abstain: none.
    m, _, _ = decide_with_rest(ll, 0, None, 0, 0.4, -0.5, None, candidates=cand)
    assert m == -1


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
    ho = models["hohmm"]
    assert ho.rest_mean.ndim == 2 and len(ho.rest_weights) == len(ho.rest_mean)
    pa = models["pahmm"]
    x_rest = pa.rest_mean * pa.feature_std + pa.feature_mean
    rng = np.random.default_rng(8)
    for where in (1, 2):  # with the user / with the partner
        ho.reset()
        for _ in range(30):
            x = ho.observations((x_rest + rng.normal(0, 0.05, 16) * pa.feature_std)[None],
                                [where])[0]
            rec = ho.step(x)
        assert rec.behaviour == -1 and rec.rest > rec.confidence.max(), (where, rec)


def test_rest_return_fires_once_per_return():
    from lfd_drake.learning.pahmm import RestReturn

    rest = np.zeros(8)
    det = RestReturn(rest, rest_tol=0.25, min_rest=15, smooth_frames=7)
    fired = []
    pose = np.zeros((120, 8))
    pose[30:70, 0] = 1.0  # away from rest (flexion, a motion angle) for 40 frames
    pose[50:52] = np.nan  # a dropout repeats the last good angles
    for t in range(120):
        if det.step(pose[t]):
            fired.append(t)
    # First return: 7 frames to fill the average, 15 at rest -> frame 20. Back from the
    # excursion at 70: the average is within 0.25 once <= 1 of its 7 frames is away
    # (1/7 = 0.14 rad), from frame 75, and 15 frames later -> frame 89. Once per return.
    assert fired == [20, 89], fired
    with pytest.raises(ValueError):
        RestReturn(np.zeros(3))


def test_behaviour_is_not_carried_into_the_rest_after_it(models):
    """A participant stands at rest after each behaviour: with the return-to-rest restart
    the recogniser says none there far more often; the behaviours themselves are still
    recognised."""
    cfg = sc.Config()
    with threadpool_limits(1):
        script, logs, _ = sc._episode(cfg, models, 0, 11)
    feats = logs["user_features"]
    obj = np.round(logs["object_state"][:, 0]).astype(int)
    clips = sc._clips(script, len(feats))
    moving = sc.user_moving(logs["user_true"], cfg.rest_tol)  # the logged true skeleton
    res = {}
    for reset in (True, False):
        m = models["pahmm"].with_settings(reset_at_rest=reset)
        st = m.new_state()
        assert (st.settle is not None) == reset
        out = np.array([m.step(feats[t], int(obj[t]), st).behaviour for t in range(len(feats))])
        res[reset] = sc.online_scores(out, clips, moving, m.names)
    (c_on, n_rest, named_on), (_, _, named_off) = res[True], res[False]
    assert named_on < 0.5 * named_off, (named_on, named_off, n_rest)
    assert np.all(np.diag(c_on[:3]) > 0.5 * c_on[:, :3].sum(axis=0)), c_on


def test_hohmm_measures_the_joints_in_the_pahmm_units(models):
    pa, ho = models["pahmm"], models["hohmm"]
    np.testing.assert_array_equal(ho.feature_mean[:16], pa.feature_mean)
    np.testing.assert_array_equal(ho.feature_std[:16], pa.feature_std)
    assert ho.feature_mean.shape == (19,)


def test_offline_retracking_lines_up_with_the_live_pipeline(models):
    """The noise sweep re-tracks the logged true skeleton: its object states agree with the
    live ones best without a shift (they were one tick early before the alignment)."""
    cfg = sc.Config()
    with threadpool_limits(1):
        _, logs, _ = sc._episode(cfg, models, 1, 12)
    live = np.round(logs["object_state"][:, 0]).astype(int)
    _, off, _ = sc._offline_features(logs["user_true"], logs["object_position"], 1.0, 12)
    ok = (live > 0) & (off > 0)

    def agree(shift):
        a, b = live[ok.nonzero()[0]], off[np.clip(ok.nonzero()[0] + shift, 0, len(off) - 1)]
        return np.mean(a == b)

    assert agree(0) > max(agree(-1), agree(1)), (agree(-1), agree(0), agree(1))


def test_user_at_rest_is_none_online(models):
    pa = models["pahmm"]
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
    m, conf = decide(*off.last_ll, off.gamma, candidates=off.cooperative,
                     dim_hri=16, none_threshold=off.none_threshold)
    assert rec.behaviour == m and np.isnan(rec.rest)
    np.testing.assert_allclose(rec.confidence, conf)


def test_rest_model_save_load_and_port(models, tmp_path):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from lfd_drake.systems.baggage import PaHMMRecognizer

    pa = models["pahmm"]
    q = PaHMM.load(pa.save(tmp_path / "pa_rest"))
    np.testing.assert_array_equal(q.rest_mean, pa.rest_mean)
    np.testing.assert_array_equal(q.rest_obj_emission, pa.rest_obj_emission)
    h = SingleLayerHMM.load(models["hohmm"].save(tmp_path / "ho_rest"))
    np.testing.assert_array_equal(h.rest_mean, models["hohmm"].rest_mean)
    np.testing.assert_array_equal(h.rest_weights, models["hohmm"].rest_weights)
    assert h.with_settings(window=10).rest_weights is not None
    b = DiagramBuilder()
    rec = b.AddNamedSystem("recognizer", PaHMMRecognizer(pa))
    x_rest = pa.rest_mean * pa.feature_std + pa.feature_mean
    feat = b.AddSystem(ConstantVectorSource(x_rest))
    obj = b.AddSystem(ConstantVectorSource([1.0]))
    b.Connect(feat.get_output_port(), rec.GetInputPort("user_features"))
    b.Connect(obj.get_output_port(), rec.GetInputPort("object_state"))
    sim = Simulator(b.Build())
    sim.AdvanceTo(1.0)
    ctx = rec.GetMyContextFromRoot(sim.get_context())
    assert rec.GetOutputPort("behaviour").Eval(ctx)[0] == -1
    rest = rec.GetOutputPort("rest_confidence").Eval(ctx)[0]
    assert rest > rec.GetOutputPort("confidence").Eval(ctx).max()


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
    pa = models["pahmm"]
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


def test_decide_two_stage_known_cases():
    from lfd_drake.learning.pahmm import decide_two_stage, decide_with_rest

    cand = np.ones(3, dtype=bool)
    kw = {"candidates": cand, "min_observed": 1, "dim_hri": 1}
    # The whole window still favours rest (the frames before the onset) ...
    full = (np.array([-1.0, -1.2, -3.0]), 10, None, 0, -0.8, None)
    assert decide_with_rest(*full[:4], 0.0, *full[4:], **kw)[0] == -1
    # ... but the last frames are a behaviour: the window names which one.
    tail = (np.array([-1.5, -1.0, -3.0]), 3, None, 0, -4.0, None)
    m, conf, rest = decide_two_stage(full, tail, 0.0, **kw)
    assert m == 0 and conf.sum() == pytest.approx(1.0) and rest < 0.2
    # The last frames are rest: none, whatever the window says.
    tail_rest = (np.array([-3.0, -3.0, -3.0]), 3, None, 0, -0.5, None)
    full_b = (np.array([-0.5, -2.0, -3.0]), 10, None, 0, -4.0, None)
    m, conf, rest = decide_two_stage(full_b, tail_rest, 0.0, **kw)
    assert m == -1 and rest > conf.max()
    # The HRI layer abstains on the tail (dropouts): the one-stage decision on the
    # window, even when the object layer could vote on the tail (it cannot tell a still
    # bag at rest from one at a behaviour's start).
    tail_none = (np.zeros(3), 0, None, 0, 0.0, None)
    assert decide_two_stage(full_b, tail_none, 0.0, **kw)[0] == \
        decide_with_rest(*full_b[:4], 0.0, *full_b[4:], **kw)[0] == 0
    kw5 = {**kw, "min_observed": 5}
    full_o = (np.array([-0.5, -2.0, -3.0]), 10, np.array([-0.1, -0.1, -3.0]), 10, -4.0, -0.1)
    tail_o = (np.array([-1.0, -1.0, -1.0]), 4, np.array([-0.1, -0.1, -3.0]), 5, -0.5, -0.05)
    assert decide_two_stage(full_o, tail_o, 0.4, **kw5)[0] == \
        decide_with_rest(*full_o[:4], 0.4, *full_o[4:], **kw5)[0] == 0


def test_new_settings_round_trip_and_legacy_files(models, tmp_path):
    from lfd_drake.learning.serialization import load_arrays, save_arrays

    pa = models["pahmm"]
    q = PaHMM.load(pa.save(tmp_path / "pa.npz"))
    assert (q.rest_object, q.rest_window) == ("sticky", 5)
    assert q.with_settings(anchored=False).rest_window == 0  # still the default
    assert models["hrihmm"].with_settings(anchored=False).rest_window == 0
    h = SingleLayerHMM.load(models["hohmm"].save(tmp_path / "ho.npz"))
    assert h.rest_window == 5 and h.with_settings(anchored=False).rest_window == 0
    # A file written before these settings existed decides as it did then.
    arrays, params = load_arrays(tmp_path / "pa.npz", "PaHMM")
    del params["rest_object"], params["rest_window"]
    old = PaHMM.load(save_arrays(tmp_path / "old.npz", "PaHMM", arrays, params))
    assert (old.rest_object, old.rest_window) == ("histogram", 0)


def test_rest_window_setting(models):
    pa = models["pahmm"]
    assert pa.rest_window == pa.min_observed == 5  # the default: the fewest voting frames
    assert models["hrihmm"].rest_window == 5 and models["hohmm"].rest_window == 5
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
