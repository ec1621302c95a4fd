"""Eq. (6)-(7) by hand, the learned nearest-wrist distance, the retarget and the sequencer."""

import numpy as np
import pytest

from lfd_drake.learning.handover import (
    Sequencer,
    SequencerInput,
    baxter_key_pose_retarget,
    blend,
    blend_weight,
    nearest_wrist_distances,
)
from lfd_drake.partners import performers as pf


def test_blend_weight_eq7_by_hand():
    assert blend_weight(0.3, 0.3) == pytest.approx(np.exp(-1.0))  # 0.3679
    assert blend_weight(1.0, 0.3) == pytest.approx(0.035674, abs=1e-6)
    assert blend_weight(0.0, 0.3) == 1.0
    assert blend_weight(1e-6, 0.3) > 0.9999  # w -> 1 as d -> 0
    assert blend_weight(5.0, 0.3) < 1e-7  # w -> 0 for large d
    np.testing.assert_allclose(blend_weight([0.1, 0.6], 0.3), np.exp([-1 / 3, -2]))
    with pytest.raises(ValueError, match="D must be"):
        blend_weight(0.1, 0.0)
    with pytest.raises(ValueError, match="d must be"):
        blend_weight(-0.1)


def test_blend_eq6_by_hand():
    phi, theta = np.array([1.0, 2.0, -1.0]), np.array([0.0, 0.0, 1.0])
    w = blend_weight(0.3, 0.3)
    np.testing.assert_allclose(blend(phi, theta, w),
                               [w, 2 * w, -w + (1 - w)])
    np.testing.assert_allclose(blend(phi, theta, 1.0), phi)
    np.testing.assert_allclose(blend(phi, theta, 0.0), theta)
    with pytest.raises(ValueError, match="same shape"):
        blend(phi, theta[:2], 0.5)


def test_nearest_wrist_distances_by_hand():
    T = 4
    us = np.zeros((T, 7, 3))
    ps = np.zeros((T, 7, 3))
    ps[:, 3] = [1.0, 0, 0]  # partner left wrist 1 m from both user wrists
    ps[:, 6] = [[0.5, 0, 0], [0.5, 0, 0], [0.2, 0, 0], [0.2, 0, 0]]
    ps[3, :] = np.nan  # a lost frame is left out
    d = nearest_wrist_distances(us, ps, [(0, 4)], [np.array([0, 0, 1, 1])], 3)
    np.testing.assert_allclose(d, [[0.5, 0.2, 0.35]])  # state 2 unvisited: the mean


def test_retarget_maps_key_poses_and_stays_in_limits():
    rt = baxter_key_pose_retarget()
    rest = rt.baxter(np.concatenate([pf.ARM_REST[:4], pf.ARM_REST[:4]]))
    np.testing.assert_allclose(rest[:7], pf.BAXTER_REST, atol=0.05)
    np.testing.assert_allclose(rest[7:], pf.BAXTER_REST * pf.BAXTER_MIRROR, atol=0.05)
    q = rt.arm(pf.ARM_WAVE_A[:4])
    np.testing.assert_allclose(q, pf.BAXTER_WAVE_A, atol=0.15)
    lo = np.minimum.reduce(rt.robot_poses)
    hi = np.maximum.reduce(rt.robot_poses)
    for th in np.random.default_rng(0).uniform(-1, 2.5, (50, 4)):  # convex: no extrapolation
        assert np.all(rt.arm(th) >= lo - 1e-9) and np.all(rt.arm(th) <= hi + 1e-9)
    assert np.all(np.isnan(rt.arm([np.nan, 0, 0, 0])))


def _run(seq, seq_in):
    return [seq.step(o) for o in seq_in]


def test_sequencer_refuses_give_before_take_and_counts_once():
    seq = Sequencer(confirm_ticks=2)
    obs = [SequencerInput(t=0.1 * i, behaviour="give") for i in range(6)]
    obs += [SequencerInput(t=0.6 + 0.1 * i) for i in range(2)]
    obs += [SequencerInput(t=0.8 + 0.1 * i, behaviour="give") for i in range(3)]
    outs = _run(seq, obs)
    assert all(o.phase == "wait_take" for o in outs)
    assert outs[-1].refusals == 2  # two runs of give, one refusal each
    out = _run(seq, [SequencerInput(t=2.0 + 0.1 * i, behaviour="take") for i in range(2)])
    assert out[-1].phase == "take_reach" and out[-1].response == "take"
    assert seq.state["start"]["take"] == pytest.approx(2.1)


def test_a_failed_grasp_backs_off_to_the_pregrasp_point():
    seq = Sequencer(confirm_ticks=1, grasp_timeout_s=0.3)
    t = iter(np.arange(0, 100, 0.1))
    step = lambda **kw: seq.step(SequencerInput(t=next(t), **kw))  # noqa: E731
    step(behaviour="take")
    step(w=0.5)
    step(at_target=True)
    assert step(at_target=True).phase == "take_grasp"
    phases = [step(at_target=True).phase for _ in range(4)]  # closed on air: no hold
    assert "take_pregrasp" in phases


def test_sequencer_full_task_order():
    seq = Sequencer(confirm_ticks=1, scan_duration_s=1.0, wave_min_s=0.5, wave_end_s=0.2)
    t = iter(np.arange(0, 100, 0.1))
    step = lambda **kw: seq.step(SequencerInput(t=next(t), **kw))  # noqa: E731
    assert step(behaviour="take").phase == "take_reach"
    assert step(behaviour="take", w=0.5).phase == "take_pregrasp"
    out = step(behaviour="take", w=0.5)
    assert out.arm_mode == "pregrasp" and not out.gripper_closed
    assert step(at_target=True).phase == "take_approach"
    assert step(at_target=True).phase == "take_grasp"
    assert step(robot_holds=True).phase == "take_wait_release"
    out = step(robot_holds=True, user_holds=False)
    assert out.phase == "retract_take" and out.gripper_closed
    for _ in range(5):
        out = step(robot_holds=True, user_holds=False, settled=True)
    assert out.phase == "scan" and out.arm_mode == "scan"  # held, user waits: scan
    assert seq.state["start"]["scan"] == pytest.approx(1.1)
    for _ in range(11):
        out = step(robot_holds=True, user_holds=False)
    assert out.phase == "retract_scan"
    for _ in range(5):
        out = step(robot_holds=True, user_holds=False, settled=True)
    assert out.phase == "wait_give"
    assert step(behaviour="wave", robot_holds=True).refusals == 1  # wave before give
    assert step(behaviour="give", robot_holds=True).phase == "give_reach"
    assert step(w=0.9, robot_holds=True).phase == "give_approach"
    assert step(at_target=True, robot_holds=True).phase == "give_wait_user"
    out = step(robot_holds=True, user_holds=True)
    assert out.phase == "give_release" and not out.gripper_closed
    for _ in range(5):
        out = step(robot_holds=False, user_holds=True)
    assert out.phase == "give_retreat"
    for _ in range(5):
        out = step(at_target=True)
    assert out.phase == "retract_give"
    for _ in range(5):
        out = step(settled=True)
    assert out.phase == "wait_wave"
    assert step(behaviour="wave").phase == "wave"
    for _ in range(10):
        out = step()
    assert out.phase == "done" and set(seq.state["end"]) == {"take", "scan", "give", "wave"}
