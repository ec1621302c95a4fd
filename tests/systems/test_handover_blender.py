"""IKBlender: IK reaches a reachable hand within 1 cm; NaN wrist -> w = 0, flagged, finite
targets within the joint limits."""

import numpy as np
import pytest

from lfd_drake.learning.handover import baxter_key_pose_retarget
from lfd_drake.learning.handover.sequencer import ARM_MODES
from lfd_drake.partners.performers import BAXTER_REACH
from lfd_drake.systems.controllers.ik_blender import BLEND_INFO, IKBlender, solve_arm_ik_fresh
from lfd_drake.systems.stations.handover import MakeHandoverStation


@pytest.fixture(scope="module")
def blender():
    _, st = MakeHandoverStation(height_m=1.75, location=(1.2, 0.0), seed=0)
    d = np.full((4, 20), 0.3)
    scan = (np.zeros((1, 8)), np.zeros(1))
    return st, IKBlender(st, baxter_key_pose_retarget(), d, scan, D=0.3)


def test_ik_reaches_a_reachable_hand_within_1cm(blender):
    _, bl = blender
    target = bl.pad_position(BAXTER_REACH) + [0.06, 0.04, -0.03]
    q, ok = bl.solve_ik(target, BAXTER_REACH)
    assert ok
    assert np.linalg.norm(bl.pad_position(q) - target) < 0.01


def test_cached_ik_program_equals_a_fresh_solve(blender):
    """The program built once (bounds, cost and approach constraint updated per solve)
    gives the solution of a program built afresh for the same target and seed."""
    _, bl = blender
    r = np.random.default_rng(3)
    base = bl.pad_position(BAXTER_REACH)
    for _ in range(6):
        target = base + r.uniform(-0.08, 0.08, 3)
        seed = BAXTER_REACH + r.uniform(-0.15, 0.15, 7)
        q, ok = bl.solve_ik(target, seed)
        q_ref, ok_ref = solve_arm_ik_fresh(bl._ik_plant, bl._pad, bl._ik_right, target, seed)
        assert ok == ok_ref
        np.testing.assert_allclose(q, q_ref, atol=1e-6)
        if ok:
            assert np.linalg.norm(bl.pad_position(q) - target) < 0.01


def _ctx(st, bl, skeleton, mode="blend"):
    ctx = bl.CreateDefaultContext()
    x = st.plant.GetPositions(st.plant.CreateDefaultContext())
    bl.GetInputPort("plant_state").FixValue(ctx, np.r_[x, np.zeros(st.plant.num_velocities())])
    bl.GetInputPort("sequencer_command").FixValue(ctx, [ARM_MODES.index(mode), 0.0, 0.0])
    bl.GetInputPort("behaviour").FixValue(ctx, [0.0])
    bl.GetInputPort("state").FixValue(ctx, [3.0])
    bl.GetInputPort("response_theta").FixValue(ctx, [1.05, 0.12, 0.1, 0.45, 0.1, 0.08, 0, 0.3])
    bl.GetInputPort("user_skeleton").FixValue(ctx, skeleton)
    return ctx


def _tick(bl, ctx):
    bl._update(ctx, ctx.get_mutable_state())  # one tick, in place
    info = dict(zip(BLEND_INFO, bl.GetOutputPort("blend_info").Eval(ctx), strict=True))
    return info, bl.GetOutputPort("baxter_desired_state").Eval(ctx)


def test_nan_wrist_falls_back_to_theta_and_flags(blender):
    st, bl = blender
    ctx = _ctx(st, bl, np.full(21, np.nan))
    info, x = _tick(bl, ctx)
    assert info["fault"] == 1.0 and info["d"] == pytest.approx(0.3)
    assert info["w"] == pytest.approx(np.exp(-1.0))  # eq. (7) still reported
    assert np.all(np.isfinite(x))
    n = len(st.baxter_q_index)
    q, v = x[:n], x[n:]
    assert np.all(q >= st.limits["lower"] - 1e-12) and np.all(q <= st.limits["upper"] + 1e-12)
    assert np.all(np.abs(v) <= st.limits["velocity"] + 1e-9)  # velocity limits respected


def test_a_jumping_wrist_is_gated_until_the_jump_persists(blender):
    st, bl = blender
    skel = np.tile([1.0, -0.1, 1.2], 7)
    skel[15:18], skel[18:21] = [0.75, -0.15, 1.05], [0.6, -0.12, 1.05]
    ctx = _ctx(st, bl, skel, mode="rest")
    for _ in range(5):
        info, _ = _tick(bl, ctx)
    before = np.array([info["target_x"], info["target_y"], info["target_z"]])
    assert info["fault"] == 0.0
    jumped = skel.copy()
    jumped[18:21] += [0.0, 0.0, 0.2]  # the wrist snaps 20 cm (occlusion by the bag)
    bl.GetInputPort("user_skeleton").FixValue(ctx, jumped)
    info, _ = _tick(bl, ctx)
    after = np.array([info["target_x"], info["target_y"], info["target_z"]])
    assert info["fault"] == 1.0 and np.allclose(after, before)
    for _ in range(46):  # it persists: the user really moved
        info, _ = _tick(bl, ctx)
    assert info["fault"] == 0.0 and info["target_z"] > before[2] + 0.15

