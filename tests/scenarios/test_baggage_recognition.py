"""The baggage_recognition scenario package."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from lfd_drake.learning.pahmm import (
    PaHMM,
)

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
an = importlib.import_module("lfd_drake.scenarios.baggage_recognition.analysis")


@pytest.fixture(scope="module")
def models(baggage_models):
    return baggage_models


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
    from lfd_drake.partners.trajectories import min_jerk_scaling

    T = 200
    flex = np.full(T, 0.1)
    s = np.arange(40) / 39.0
    flex[50:90] = 0.1 + 1.0 * min_jerk_scaling(s)[0]  # 1.33 s minimum-jerk reach from frame 50
    flex[90:110] = 1.1
    flex[110:150] = 1.1 - 1.0 * min_jerk_scaling(s)[0]  # and back, at rest from frame 150
    moving = sc.user_moving(_arm_skeleton(flex), rest_tol=0.25, latency=2)
    # Both arms flex together: the 6-angle norm is sqrt(2) * |flex - 0.1| (tolerance 0.25
    # rad), reached where g(s) = 0.177, i.e. ~11 frames into each move, + latency 2.
    first, last = np.flatnonzero(moving)[[0, -1]]
    assert 58 <= first <= 66, first
    assert 132 <= last <= 142, last
    assert moving[first:last + 1].all()
    assert not moving[:50].any() and not moving[150:].any()


def test_count_uses_the_mask():
    names = ("take", "scan", "give", "wave")
    pred = np.array([0, 0, 2, 2, -1, 3])
    counts = np.zeros((4, 3))
    an._count(pred, "give", names, counts, skip=1,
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
    assert an._vote(np.array([-1, -1, -1, 2, 2, 0]), names, skip=0) == 1  # give row
    assert an._vote(np.array([-1, -1, -1]), names, skip=0) == 3  # none
    assert an._vote(np.array([0, 0, 0, 3, 3]), names, skip=0,
                    mask=np.array([0, 0, 1, 1, 1], dtype=bool)) == 2  # wave row


def test_behaviour_is_not_carried_into_the_rest_after_it(models):
    """A participant stands at rest after each behaviour: with the return-to-rest restart
    the recogniser says none there far more often; the behaviours themselves are still
    recognised."""
    cfg = sc.Config()
    with threadpool_limits(1):
        script, logs, _ = sc._episode(cfg, models, 0, 11)
    feats = logs["user_features"]
    obj = np.round(logs["object_state"][:, 0]).astype(int)
    clips = sc.clips(script, len(feats))
    moving = sc.user_moving(logs["user_true"], cfg.rest_tol)  # the logged true skeleton
    res = {}
    for reset in (True, False):
        m = models.pahmm.with_settings(reset_at_rest=reset)
        st = m.new_state()
        assert (st.settle is not None) == reset
        out = np.array([m.step(feats[t], int(obj[t]), st).behaviour for t in range(len(feats))])
        res[reset] = sc.online_scores(out, clips, moving, m.names)
    (c_on, n_rest, named_on), (_, _, named_off) = res[True], res[False]
    assert named_on < 0.5 * named_off, (named_on, named_off, n_rest)
    assert np.all(np.diag(c_on[:3]) > 0.5 * c_on[:, :3].sum(axis=0)), c_on


def test_offline_retracking_lines_up_with_the_live_pipeline(models):
    """The noise sweep re-tracks the logged true skeleton: its object states agree with the
    live ones best without a shift (they were one tick early before the alignment)."""
    cfg = sc.Config()
    with threadpool_limits(1):
        _, logs, _ = sc._episode(cfg, models, 1, 12)
    live = np.round(logs["object_state"][:, 0]).astype(int)
    _, off, _ = sc.offline_features(logs["user_true"], logs["object_position"], 1.0, 12)
    ok = (live > 0) & (off > 0)

    def agree(shift):
        a, b = live[ok.nonzero()[0]], off[np.clip(ok.nonzero()[0] + shift, 0, len(off) - 1)]
        return np.mean(a == b)

    assert agree(0) > max(agree(-1), agree(1)), (agree(-1), agree(0), agree(1))


# --------------------------------------------------------------- contract
def test_default_yaml_is_config_and_quick_yaml_overrides():
    from pathlib import Path

    from pydrake.common.yaml import yaml_load_typed

    folder = Path(sc.__file__).parent
    assert yaml_load_typed(schema=sc.Config, filename=str(folder / "default.yaml")) == \
        sc.Config()
    q = sc.Config.quick()
    assert (q.window_sweep, q.calibration_trials, q.occlusion_windows) == ([15, 30, 60], 2, [30])
    assert q.gamma_sweep == sc.Config().gamma_sweep


def test_contract_and_models_save_load(models, tmp_path):
    from lfd_drake.scenario import check_scenario

    assert check_scenario(sc) == []
    files = models.save(tmp_path)
    assert "pahmm.npz" in files and "models.json" in files
    back = sc.Models.load(tmp_path)
    np.testing.assert_array_equal(back.pahmm.means, models.pahmm.means)
    np.testing.assert_array_equal(back.hohmm.rest_weights, models.hohmm.rest_weights)
    assert back.segments_s == [list(s) for s in models.segments_s]
    assert back.online_pahmm() is back.pahmm
    cal = sc.Models(**{**vars(back), "online_gamma": 1.0, "online_window": 60})
    assert (cal.online_pahmm().gamma, cal.online_pahmm().window) == (1.0, 60)


def test_calibration_participants_are_a_named_population_of_their_own():
    """Calibration participants come from the ``"calibration_participant"`` stream of
    ``participant_seed``, not from an offset seed (``participant_seed + 101`` was the
    evaluation population of another ``participant_seed``)."""
    import dataclasses

    cfg = sc.Config.quick()
    assert sc.BATCHES["calibration"] is sc.calibration_trial
    styles = {}
    for seed in range(cfg.participant_seed, cfg.participant_seed + 102):
        c = dataclasses.replace(cfg, participant_seed=seed)
        for group in ("participant", "calibration_participant"):
            perf = sc._participant(c, 0, group)[0]
            styles[seed, group] = (perf.speed, perf.amplitude)
    assert len(set(styles.values())) == len(styles)
