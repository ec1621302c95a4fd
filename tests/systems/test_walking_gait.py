"""Gait geometry of the biped: analytic leg IK against Drake's kinematics, footsteps, ZMP."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from lfd_drake.models.gen_nao_like import JOINT_NAMES
from lfd_drake.systems.controllers import walking_gait as g
from lfd_drake.systems.controllers.walking import plan_com
from lfd_drake.systems.models import add_model


@pytest.fixture(scope="module")
def plant():
    p = MultibodyPlant(0.001)
    add_model(p, "nao_like")
    p.Finalize()
    return p


def test_leg_ik_reaches_random_foot_poses(plant):
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    torso = plant.GetBodyByName("torso")
    for _ in range(20):
        pt = np.array([*rng.uniform(-0.03, 0.03, 2), rng.uniform(0.17, 0.23)])
        yaw = rng.uniform(-0.3, 0.3)
        feet = np.array([[*rng.uniform(-0.04, 0.04, 2) + [0, 0.05], rng.uniform(0, 0.02),
                          yaw + rng.uniform(-0.2, 0.2)],
                         [*rng.uniform(-0.04, 0.04, 2) + [0, -0.05], rng.uniform(0, 0.02),
                          yaw + rng.uniform(-0.2, 0.2)]])
        q = g.posture(pt, yaw, feet, [-0.9, 0.15, -0.7])
        plant.SetFreeBodyPose(ctx, torso, RigidTransform(RotationMatrix.MakeZRotation(yaw), pt))
        for n, v in zip(JOINT_NAMES, q, strict=True):
            plant.GetJointByName(n).set_angle(ctx, v)
        for i, side in enumerate(("l_", "r_")):
            X = plant.GetFrameByName(side + "sole").CalcPoseInWorld(ctx)
            np.testing.assert_allclose(X.translation(), feet[i, :3], atol=1e-9)
            np.testing.assert_allclose(RollPitchYaw(X.rotation()).vector(),
                                       [0, 0, feet[i, 3]], atol=1e-9)


def test_straight_leg_and_crouch_signs():
    q = g.leg_ik([0, 0, g.THIGH + g.TIBIA], np.eye(3), [0, 0, 0], np.eye(3))
    np.testing.assert_allclose(q, 0.0, atol=1e-7)
    q = g.leg_ik([0, 0, 0.16], np.eye(3), [0, 0, 0], np.eye(3))
    assert q[2] < 0 < q[3] and q[4] < 0  # crouch: hip pitch < 0, knee > 0, ankle pitch < 0
    np.testing.assert_allclose(q[2] + q[3] + q[4], 0.0, atol=1e-12)  # foot stays level


def test_footsteps_advance_and_never_cross():
    p = g.GaitParams()
    steps = g.plan_footsteps([0, 0, 0], 0, [0.1, 0, 0, 1], p, 4)
    assert [s[0] for s in steps] == [0, 1, 0, 1]
    np.testing.assert_allclose([s[2][0] for s in steps], [0.05, 0.1, 0.15, 0.2])
    # walking to the right: the right foot leads, the left foot steps in place after it
    steps = g.plan_footsteps([0, 0, 0], 0, [0, -0.04, 0, 1], p, 4)
    ys = {0: 0.05, 1: -0.05}
    for foot, pose, _ in steps:
        ys[foot] = pose[1]
        assert ys[0] - ys[1] >= p.foot_separation - 1e-12


def test_zmp_knots_and_com_plan_follow_the_feet():
    p = g.GaitParams()
    feet = np.array([g.foot_from_frame([0, 0, 0], i, p.foot_separation) for i in (0, 1)])
    steps = g.plan_footsteps([0, 0, 0], 0, [0.1, 0, 0, 1], p, 4)
    mid = 0.5 * (g.support_centre(feet[0]) + g.support_centre(feet[1]))
    times, pts = g.zmp_knots(feet, 0, steps, p, mid)
    assert np.all(np.diff(times) > 0)
    np.testing.assert_allclose(pts[1], g.support_centre(feet[1]))  # first stance: right
    com, comd = plan_com(times, pts, [*mid, 0, 0], 0.26, 1e-4, 0.5, 0.005)
    assert com.shape[0] >= 101 and com.shape[1] == 2
    # during the first step the CoM moves towards the right (stance) foot and forward
    assert com[-1, 1] < mid[1] and comd[-1, 0] > 0


def test_swing_pose_ends_and_apex():
    s = g.swing_pose(0.0, 0.0, 1.0, [0, 0, 0], [0.1, 0.02, 0.2], 0.02)
    np.testing.assert_allclose(s, [0, 0, 0, 0])
    np.testing.assert_allclose(g.swing_pose(0.5, 0.0, 1.0, [0, 0, 0], [0.1, 0.02, 0.2], 0.02),
                               [0.05, 0.01, 0.02, 0.1])
    np.testing.assert_allclose(g.swing_pose(1.0, 0.0, 1.0, [0, 0, 0], [0.1, 0.02, 0.2], 0.02),
                               [0.1, 0.02, 0, 0.2], atol=1e-15)
