"""The Baxter model held to Rethink Robotics' published description.

Reference: baxter_common release 1.2.0, ``baxter_description/urdf/baxter_base/
baxter_base.urdf.xacro`` (torso, head, arms) and the default electric gripper of
``urdf/electric_gripper/`` (extended narrow fingers in slot 2, paddle tips). The numbers below
are restated from that description on purpose (not imported from the generator), so that a
change of the generator that departs from the published robot fails here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.geometry import Box
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from lfd_drake.systems import models as M

HALF_PI = 1.57079632679
PEDESTAL_Z = 0.93  # the stations weld the torso base frame 0.93 m above the floor
#: The model files are written with 9 decimals (models/generate.py).
FILE_ATOL = 1e-9

#: Published arm joints: parent link, child link, origin xyz, origin rpy, lower, upper,
#: velocity (rad/s), effort (N m). All axes are z.
ARM = {
    "s0": ("arm_mount", "upper_shoulder", (0.055695, 0, 0.011038), (0, 0, 0),
           -1.70167993878, 1.70167993878, 1.5, 50.0),
    "s1": ("upper_shoulder", "lower_shoulder", (0.069, 0, 0.27035), (-HALF_PI, 0, 0),
           -2.147, 1.047, 1.5, 50.0),
    "e0": ("lower_shoulder", "upper_elbow", (0.102, 0, 0), (HALF_PI, 0, HALF_PI),
           -3.05417993878, 3.05417993878, 1.5, 50.0),
    "e1": ("upper_elbow", "lower_elbow", (0.069, 0, 0.26242), (-HALF_PI, -HALF_PI, 0),
           -0.05, 2.618, 1.5, 50.0),
    "w0": ("lower_elbow", "upper_forearm", (0.10359, 0, 0), (HALF_PI, 0, HALF_PI),
           -3.059, 3.059, 4.0, 15.0),
    "w1": ("upper_forearm", "lower_forearm", (0.01, 0, 0.2707), (-HALF_PI, -HALF_PI, 0),
           -HALF_PI, 2.094, 4.0, 15.0),
    "w2": ("lower_forearm", "wrist", (0.115975, 0, 0), (HALF_PI, 0, HALF_PI),
           -3.059, 3.059, 4.0, 15.0),
}
#: Arm mounts on the torso: (xyz, yaw), right then left.
MOUNT = {"right": ((0.024645, -0.219645, 0.118588), -0.7854),
         "left": ((0.024645, 0.219645, 0.118588), 0.7854)}
HAND_Z = 0.11355  # wrist -> hand
ENDPOINT_Z = 0.1577  # hand -> {side}_gripper endpoint: 0.025 + 0.02 + 0.1127 finger length
PAD_Z = 0.1427  # hand -> centre of the paddle tips (0.015 below the endpoint)
HEAD_PAN = ((0.06, 0, 0.686), -1.3963, 1.3963)
#: Published mass, centre of mass and inertia (ixx, ixy, ixz, iyy, iyz, izz) per link.
INERTIA = {
    "upper_shoulder": (5.70044, (0.01783, 0.00086, 0.19127),
                       (0.04709102262, 0.00012787556, 0.00614870039, 0.03766976455,
                        0.00078086899, 0.03595988478)),
    "lower_shoulder": (3.22698, (0.06845, 0.00269, -0.00529),
                       (0.01175209419, -0.00030096398, 0.00207675762, 0.0278859752,
                        -0.00018821993, 0.02078749298)),
    "upper_elbow": (4.31272, (-0.00276, 0.00132, 0.18086),
                    (0.02661733557, 0.00029270634, 0.00392189887, 0.02844355207,
                     0.0010838933, 0.01248008322)),
    "lower_elbow": (2.07206, (0.02611, 0.00159, -0.01117),
                    (0.00711582686, 0.00036036173, 0.0007459496, 0.01318227876,
                     -0.00019663418, 0.00926852064)),
    "upper_forearm": (2.24665, (-0.00168, 0.0046, 0.13952),
                      (0.01667742825, 0.00018403705, 0.00018657629, 0.01675457264,
                       -0.00064732352, 0.0037463115)),
    "lower_forearm": (1.60979, (0.06041, 0.00697, 0.006),
                      (0.00387607152, -0.00044384784, -0.00021115038, 0.00700537914,
                       0.00015348067, 0.0055275524)),
    "wrist": (0.35093, (0.00198, 0.00125, 0.01855),
              (0.00025289155, 0.00000575311, -0.00000159345, 0.0002688601, -0.00000519818,
               0.0003074118)),
    "hand": (0.19125, (0.01093, 0.00042, -0.01532),
             (0.00017588, 0.00000147073, 0.0000243633, 0.00021166377, 0.00000172689,
              0.00023745397)),
}
#: Beyond the wrist: hand 0.19125 + gripper base 0.3 + 2 x (finger 0.02 + paddle tip 0.01).
MASS_BEYOND_WRIST = 0.55125
#: Opening between the pads with the default fingers: 2 x (0.008 + stroke), stroke in
#: [0, 0.020833] (the published finger joint limits).
STROKE = 0.020833
OPENING = (0.016, 0.016 + 2 * STROKE)
GRIPPER_EFFORT = 20.0


def _rot(rpy) -> np.ndarray:
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _tf(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rot(rpy)
    T[:3, 3] = xyz
    return T


def published_fk(side: str, q) -> dict[str, np.ndarray]:
    """World positions of the hand, the endpoint and the pad centre from the published
    chain (URDF convention: origin, then rotation about the joint's z axis)."""
    xyz, yaw = MOUNT[side]
    T = _tf((0, 0, PEDESTAL_Z), (0, 0, 0)) @ _tf(xyz, (0, 0, yaw))
    for (_, _, o, rpy, *_), qj in zip(ARM.values(), q, strict=True):
        T = T @ _tf(o, rpy) @ _tf((0, 0, 0), (0, 0, qj))
    T = T @ _tf((0, 0, HAND_Z), (0, 0, 0))
    at = {name: (T @ _tf((0, 0, z), (0, 0, 0)))[:3, 3]
          for name, z in (("hand", 0.0), ("gripper", ENDPOINT_Z), ("pad", PAD_Z))}
    return at


@pytest.fixture(scope="module", params=["baxter", "baxter_head_tilt"])
def robot(request):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    instance = M.add_model(plant, request.param, X_PB=RigidTransform([0, 0, PEDESTAL_Z]))
    plant.Finalize()
    diagram = builder.Build()
    return plant, scene_graph, instance, diagram


def _pose_in_parent(joint) -> RigidTransform:
    return joint.frame_on_parent().GetFixedPoseInBodyFrame()


def test_joint_origins_axes_and_limits(robot):
    plant, _, inst, _ = robot
    for side in ("right", "left"):
        for jn, (parent, child, xyz, rpy, lo, up, vel, eff) in ARM.items():
            joint = plant.GetJointByName(f"{side}_{jn}", inst)
            assert joint.parent_body().name() == f"{side}_{parent}"
            assert joint.child_body().name() == f"{side}_{child}"
            X = _pose_in_parent(joint)
            np.testing.assert_allclose(X.translation(), xyz, atol=1e-12, err_msg=jn)
            np.testing.assert_allclose(X.rotation().matrix(), _rot(rpy), atol=FILE_ATOL,
                                       err_msg=jn)
            np.testing.assert_allclose(
                joint.frame_on_child().GetFixedPoseInBodyFrame().GetAsMatrix4(), np.eye(4),
                atol=1e-12)
            np.testing.assert_allclose(joint.revolute_axis(), [0, 0, 1])
            assert joint.position_lower_limits()[0] == pytest.approx(lo, abs=FILE_ATOL)
            assert joint.position_upper_limits()[0] == pytest.approx(up, abs=FILE_ATOL)
            assert joint.velocity_upper_limits()[0] == pytest.approx(vel)
            assert joint.velocity_lower_limits()[0] == pytest.approx(-vel)
            motor = plant.GetJointActuatorByName(f"{side}_{jn}_motor", inst)
            assert motor.effort_limit() == pytest.approx(eff)
        # Arm mount on the torso.
        xyz, yaw = MOUNT[side]
        mount = plant.GetBodyByName(f"{side}_arm_mount", inst)
        base = plant.GetBodyByName("base", inst)
        ctx = plant.CreateDefaultContext()
        X_BM = plant.CalcRelativeTransform(ctx, base.body_frame(), mount.body_frame())
        np.testing.assert_allclose(X_BM.translation(), xyz, atol=1e-12)
        np.testing.assert_allclose(X_BM.rotation().matrix(), _rot((0, 0, yaw)), atol=1e-12)
    pan = plant.GetJointByName("head_pan", inst)
    assert pan.parent_body().name() == "base"
    np.testing.assert_allclose(_pose_in_parent(pan).translation(), HEAD_PAN[0], atol=1e-12)
    assert pan.position_lower_limits()[0] == pytest.approx(HEAD_PAN[1])
    assert pan.position_upper_limits()[0] == pytest.approx(HEAD_PAN[2])


def test_masses_centres_of_mass_and_inertias(robot):
    plant, _, inst, _ = robot
    for side in ("right", "left"):
        for link, (mass, com, (ixx, ixy, ixz, iyy, iyz, izz)) in INERTIA.items():
            body = plant.GetBodyByName(f"{side}_{link}", inst)
            M_BBo_B = body.default_spatial_inertia()
            assert M_BBo_B.get_mass() == pytest.approx(mass, rel=1e-12), link
            np.testing.assert_allclose(M_BBo_B.get_com(), com, atol=1e-12, err_msg=link)
            I_cm = M_BBo_B.Shift(M_BBo_B.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
            ref = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            np.testing.assert_allclose(I_cm, ref, rtol=0, atol=FILE_ATOL, err_msg=link)
        # Gripper: 0.55 kg beyond the wrist; the fingers' inertias follow their 30 g (the
        # published 0.01 kg m^2 of the 20 g finger and 10 g tip are a known error).
        wrist = plant.GetBodyByName(f"{side}_wrist", inst)
        beyond = [b for b in (plant.get_body(i) for i in plant.GetBodyIndices(inst))
                  if b.name().startswith(f"{side}_") and b.index() != wrist.index()
                  and b.name().split("_", 1)[1] in ("hand", "gripper_base", "finger_a",
                                                    "finger_b")]
        assert len(beyond) == 4
        assert sum(b.default_mass() for b in beyond) == pytest.approx(MASS_BEYOND_WRIST)
        for finger in ("finger_a", "finger_b"):
            body = plant.GetBodyByName(f"{side}_{finger}", inst)
            assert body.default_mass() == pytest.approx(0.03)
            M_B = body.default_spatial_inertia()
            I_cm = M_B.Shift(M_B.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
            assert np.max(np.linalg.eigvalsh(I_cm)) < 1e-4


def test_grasp_and_pad_frames(robot):
    plant, _, inst, _ = robot
    for side in ("right", "left"):
        for frame, z in ((f"{side}_gripper_frame", ENDPOINT_Z), (f"{side}_pad_frame", PAD_Z)):
            fr = plant.GetFrameByName(frame, inst)
            assert fr.body().name() == f"{side}_hand"
            X = fr.GetFixedPoseInBodyFrame()
            np.testing.assert_allclose(X.translation(), [0, 0, z], atol=1e-12)
            np.testing.assert_allclose(X.rotation().matrix(), np.eye(3), atol=1e-12)
        hand_joint = plant.GetBodyByName(f"{side}_hand", inst)
        ctx = plant.CreateDefaultContext()
        X_WH = plant.CalcRelativeTransform(ctx, plant.GetBodyByName(f"{side}_wrist", inst)
                                           .body_frame(), hand_joint.body_frame())
        np.testing.assert_allclose(X_WH.translation(), [0, 0, HAND_Z], atol=1e-12)


def _pad_inner_faces(plant, scene_graph, inst, side, context) -> float:
    """Distance between the inner faces of the two paddle tips (the pad boxes)."""
    inspector = scene_graph.model_inspector()
    hand = plant.GetBodyByName(f"{side}_hand", inst)
    faces = []
    for finger in ("finger_a", "finger_b"):
        body = plant.GetBodyByName(f"{side}_{finger}", inst)
        pads = [g for g in plant.GetCollisionGeometriesForBody(body)
                if isinstance(inspector.GetShape(g), Box)
                and np.allclose([inspector.GetShape(g).width(), inspector.GetShape(g).depth(),
                                 inspector.GetShape(g).height()], [0.042, 0.0065, 0.037])]
        assert len(pads) == 1, finger
        X_BG = inspector.GetPoseInFrame(pads[0])
        X_HB = plant.CalcRelativeTransform(context, hand.body_frame(), body.body_frame())
        p = (X_HB @ X_BG).translation()
        assert p[2] == pytest.approx(PAD_Z, abs=1e-12)  # the pads' centre is the pad frame
        faces.append(abs(p[1]) - 0.0065 / 2)
    return sum(faces)


def test_gripper_opening_stroke_and_force(robot):
    plant, scene_graph, inst, _ = robot
    context = plant.CreateDefaultContext()
    for side in ("right", "left"):
        joint = plant.GetJointByName(f"{side}_gripper", inst)
        mimic = plant.GetJointByName(f"{side}_gripper_mimic", inst)
        assert joint.type_name() == mimic.type_name() == "prismatic"
        for j in (joint, mimic):
            assert j.position_lower_limits()[0] == pytest.approx(0.0)
            assert j.position_upper_limits()[0] == pytest.approx(STROKE)
        motor = plant.GetJointActuatorByName(f"{side}_gripper_motor", inst)
        assert motor.effort_limit() == pytest.approx(GRIPPER_EFFORT)
        assert mimic.num_velocities() == 1
        for q, opening in ((0.0, OPENING[0]), (STROKE, OPENING[1])):
            joint.set_translation(context, q)
            mimic.set_translation(context, q)
            assert _pad_inner_faces(plant, scene_graph, inst, side, context) == \
                pytest.approx(opening, abs=1e-12)
    assert OPENING[1] == pytest.approx(0.0577, abs=1e-4)


def test_forward_kinematics_at_zero(robot):
    """The issue's reference numbers: right hand and endpoint at q = 0."""
    plant, _, inst, _ = robot
    context = plant.CreateDefaultContext()
    hand = plant.GetBodyByName("right_hand", inst).EvalPoseInWorld(context).translation()
    grip = plant.GetFrameByName("right_gripper_frame", inst).CalcPoseInWorld(context)
    np.testing.assert_allclose(hand, [0.7975, -0.9925, 1.2510], atol=5e-5)
    np.testing.assert_allclose(grip.translation(), [0.9090, -1.1040, 1.2510], atol=5e-5)
    ref = published_fk("right", np.zeros(7))
    np.testing.assert_allclose(hand, ref["hand"], atol=1e-9)
    np.testing.assert_allclose(grip.translation(), ref["gripper"], atol=1e-9)
    # The left arm mirrors the right one through the torso's xz plane.
    left = plant.GetFrameByName("left_gripper_frame", inst).CalcPoseInWorld(context)
    np.testing.assert_allclose(left.translation(), grip.translation() * [1, -1, 1], atol=1e-9)


#: A few poses (right arm s0..w2; the left arm takes the same angles).
POSES = [
    (0.0, -0.55, 0.0, 1.3, 0.0, 0.8, 0.0),
    (0.6, -0.9, 1.2, 2.1, -1.5, 1.6, 2.5),
    (-1.2, 0.7, -2.5, 0.4, 2.8, -1.3, -2.9),
]


@pytest.mark.parametrize("q", POSES + ["random"])
def test_forward_kinematics_matches_published_chain(robot, q):
    plant, _, inst, _ = robot
    context = plant.CreateDefaultContext()
    if q == "random":
        lo = np.array([v[4] for v in ARM.values()])
        up = np.array([v[5] for v in ARM.values()])
        qs = np.random.default_rng(20).uniform(lo, up, size=(5, 7))
    else:
        qs = [np.array(q)]
    for qi in qs:
        for side in ("right", "left"):
            for jn, qj in zip(ARM, qi, strict=True):
                plant.GetJointByName(f"{side}_{jn}", inst).set_angle(context, float(qj))
            ref = published_fk(side, qi)
            got = {
                "hand": plant.GetBodyByName(f"{side}_hand", inst).EvalPoseInWorld(context),
                "gripper": plant.GetFrameByName(f"{side}_gripper_frame", inst)
                .CalcPoseInWorld(context),
                "pad": plant.GetFrameByName(f"{side}_pad_frame", inst).CalcPoseInWorld(context),
            }
            for name, X in got.items():
                np.testing.assert_allclose(X.translation(), ref[name], atol=1e-7,
                                           err_msg=f"{side} {name} at {qi}")
