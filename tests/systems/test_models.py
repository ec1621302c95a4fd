"""Tests of the model package and the loading API in lfd_drake.systems.models.

The generator alone (no pydrake) is tested in tests/test_generate.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from lfd_drake.models import generate as gen
from lfd_drake.paths import models_dir
from lfd_drake.systems import models as M

G = 9.81


def _plant_with_scene_graph(time_step: float = 0.001):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    return builder, plant, scene_graph


@pytest.mark.parametrize("name", sorted(M.MODEL_URLS))
def test_every_model_loads(name):
    builder, plant, _ = _plant_with_scene_graph()
    instance = M.add_model(plant, name)
    plant.Finalize()
    assert plant.num_velocities(instance) == M.EXPECTED_DOFS[name]
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    assert bodies
    n_collision = 0
    for body in bodies:
        assert body.default_mass() > 0.0, body.name()
        n_collision += len(plant.GetCollisionGeometriesForBody(body))
        assert plant.GetVisualGeometriesForBody(body), body.name()
    assert n_collision >= 1
    # Every actuator carries PD gains.
    for index in plant.GetJointActuatorIndices(instance):
        actuator = plant.get_joint_actuator(index)
        assert actuator.has_controller(), actuator.name()
        assert actuator.effort_limit() > 0 and math.isfinite(actuator.effort_limit())
    # The default state respects the joint limits.
    context = plant.CreateDefaultContext()
    q = plant.GetPositions(context, instance)
    for j in plant.GetJointIndices(instance):
        joint = plant.get_joint(j)
        if joint.num_positions() == 1:
            qj = joint.GetOnePosition(context)
            assert joint.position_lower_limits()[0] - 1e-12 <= qj, joint.name()
            assert qj <= joint.position_upper_limits()[0] + 1e-12, joint.name()
    assert np.all(np.isfinite(q))


def test_unknown_model_raises_with_names():
    plant = MultibodyPlant(0.001)
    with pytest.raises(KeyError, match="baxter"):
        M.add_model(plant, "no_such_model")


def test_urls_and_fixed_base_sets():
    assert set(M.EXPECTED_DOFS) == set(M.MODEL_URLS)
    assert frozenset({"baxter", "baxter_head_tilt", "arm6", "lift_rig", "table",
                      "obstacle"}) <= M.FIXED_BASE
    for name, url in M.MODEL_URLS.items():
        assert url.startswith("package://lfd_drake_models/"), name
        rel = url.removeprefix("package://lfd_drake_models/")
        assert (models_dir() / rel).is_file(), url


def test_no_drake_models_references():
    files = [p for p in models_dir().rglob("*") if p.is_file()]
    assert any(p.suffix == ".urdf" for p in files)
    for path in files:
        if path.suffix in (".sdf", ".urdf", ".xml"):
            assert "drake_models" not in path.read_text().replace("lfd_drake_models", ""), path
            assert "package://drake_models" not in path.read_text(), path


# ----------------------------------------------------------------------------------------------
# Baxter
# ----------------------------------------------------------------------------------------------

_BAXTER_LIMITS = {
    # joint: (lower, upper, velocity, effort); the published 1.5 rad/s of s0..e1 (baxter_common
    # 1.2.0; the model had 2.0 before). tests/systems/test_baxter_reference.py holds the whole
    # model to the published description.
    "s0": (-1.70167993878, 1.70167993878, 1.5, 50.0),
    "s1": (-2.147, 1.047, 1.5, 50.0),
    "e0": (-3.05417993878, 3.05417993878, 1.5, 50.0),
    "e1": (-0.05, 2.618, 1.5, 50.0),
    "w0": (-3.059, 3.059, 4.0, 15.0),
    "w1": (-1.57079632679, 2.094, 4.0, 15.0),
    "w2": (-3.059, 3.059, 4.0, 15.0),
}
_BAXTER_MASSES = {"upper_shoulder": 5.70044, "lower_shoulder": 3.22698, "upper_elbow": 4.31272,
                  "lower_elbow": 2.07206, "upper_forearm": 2.24665, "lower_forearm": 1.60979,
                  "wrist": 0.35093}


def _baxter():
    plant = MultibodyPlant(0.001)
    instance = M.add_model(plant, "baxter")
    plant.Finalize()
    return plant, instance


def test_baxter_joints_and_limits():
    plant, instance = _baxter()
    for side in ("right", "left"):
        for jn, (lo, up, vel, eff) in _BAXTER_LIMITS.items():
            joint = plant.GetJointByName(f"{side}_{jn}", instance)
            assert joint.type_name() == "revolute"
            np.testing.assert_allclose(joint.position_lower_limits(), [lo], atol=1e-9)
            np.testing.assert_allclose(joint.position_upper_limits(), [up], atol=1e-9)
            np.testing.assert_allclose(joint.velocity_upper_limits(), [vel], atol=1e-9)
            np.testing.assert_allclose(joint.revolute_axis(), [0, 0, 1], atol=1e-12)
            actuator = plant.GetJointActuatorByName(f"{side}_{jn}_motor", instance)
            assert actuator.joint().name() == joint.name()
            assert actuator.effort_limit() == pytest.approx(eff)
        for link, mass in _BAXTER_MASSES.items():
            assert plant.GetBodyByName(f"{side}_{link}", instance).default_mass() == \
                pytest.approx(mass)
        gripper = plant.GetJointByName(f"{side}_gripper", instance)
        assert gripper.type_name() == "prismatic"
        # Finger stroke from closed (16 mm between the pads) to open (57.7 mm).
        assert gripper.position_lower_limits()[0] == pytest.approx(0.0)
        assert gripper.position_upper_limits()[0] == pytest.approx(0.020833)
        assert plant.HasFrameNamed(f"{side}_gripper_frame", instance)
        assert plant.HasFrameNamed(f"{side}_pad_frame", instance)
    head = plant.GetJointByName("head_pan", instance)
    np.testing.assert_allclose(head.position_upper_limits(), [1.3963])
    np.testing.assert_allclose(head.position_lower_limits(), [-1.3963])
    # The two mimic fingers are coupler constraints.
    assert plant.num_constraints() == 2


def test_baxter_right_gripper_frame_at_zero():
    # Worked by hand from the joint origins (right arm, all angles zero):
    # in the arm-mount frame the chain ends at x = 0.055695 + 0.069 + 0.102 + 0.26242
    # + 0.10359 + 0.2707 + 0.115975 + (0.11355 + 0.1577) = 1.25063, y = 0,
    # z = 0.011038 + 0.27035 - 0.069 - 0.01 = 0.202388 (the arm is stretched along the mount's
    # x axis). The mount is at (0.024645, -0.219645, 0.118588), yawed by -0.7854 rad:
    # x = 0.024645 + 1.25063 cos(0.7854) = 0.908972,
    # y = -0.219645 - 1.25063 sin(0.7854) = -1.103975, z = 0.118588 + 0.202388 = 0.320976.
    # (The grasp frame was hand + 0.075 m before; it is the published endpoint now.)
    plant, instance = _baxter()
    context = plant.CreateDefaultContext()
    X = plant.GetFrameByName("right_gripper_frame", instance).CalcPoseInWorld(context)
    np.testing.assert_allclose(X.translation(), [0.908972, -1.103975, 0.320976], atol=2e-6)
    # The gripper approach axis (hand z) is horizontal along the arm.
    np.testing.assert_allclose(X.rotation().matrix()[:, 2],
                               [math.cos(0.7854), -math.sin(0.7854), 0.0], atol=1e-6)


def test_baxter_head_tilt_variant():
    """baxter_head_tilt = baxter + a head_tilt joint under head_pan; positive tilt looks down."""
    plant = MultibodyPlant(0.001)
    plain = M.add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))
    tilt = M.add_model(plant, "baxter_head_tilt", X_PB=RigidTransform([0.0, 3.0, 0.93]))
    plant.Finalize()
    assert plant.GetModelInstanceName(tilt) == "baxter_head_tilt"
    joint = plant.GetJointByName("head_tilt", tilt)
    assert joint.type_name() == "revolute"
    np.testing.assert_allclose(joint.position_lower_limits(), [-0.35])
    np.testing.assert_allclose(joint.position_upper_limits(), [0.85])
    np.testing.assert_allclose(joint.velocity_upper_limits(), [2.0])
    assert joint.parent_body().name() == "head_pan_link"
    assert joint.child_body().name() == "head"
    assert plant.GetJointByName("head_pan", tilt).child_body().name() == "head_pan_link"
    assert plant.GetJointActuatorByName("head_tilt_motor", tilt).effort_limit() == \
        pytest.approx(10.0)
    pan_motor = plant.GetJointActuatorByName("head_pan_motor", tilt)
    tilt_motor = plant.GetJointActuatorByName("head_tilt_motor", tilt)
    assert tilt_motor.has_controller() and pan_motor.has_controller()
    assert len(plant.GetJointActuatorIndices(tilt)) == 18
    context = plant.CreateDefaultContext()
    head_t = plant.GetBodyByName("head", tilt)
    head_p = plant.GetBodyByName("head", plain)
    # At zero tilt the head is where the plain robot's head is (3 m apart in y).
    X_t = head_t.EvalPoseInWorld(context)
    X_p = head_p.EvalPoseInWorld(context)
    np.testing.assert_allclose(X_t.translation() - X_p.translation(), [0, 3.0, 0], atol=1e-12)
    np.testing.assert_allclose(X_t.rotation().matrix(), X_p.rotation().matrix(), atol=1e-12)
    # Positive tilt pitches the head's forward axis (x) down: x_W = (cos a, 0, -sin a).
    joint.set_angle(context, 0.5)
    x_axis = head_t.EvalPoseInWorld(context).rotation().matrix()[:, 0]
    np.testing.assert_allclose(x_axis, [math.cos(0.5), 0.0, -math.sin(0.5)], atol=1e-12)
    # Everything else (arms, grasp frames) is the plain robot's.
    for name in ("right_gripper_frame", "left_gripper_frame"):
        a = plant.GetFrameByName(name, tilt).CalcPoseInWorld(context).translation()
        b = plant.GetFrameByName(name, plain).CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(a - b, [0, 3.0, 0], atol=1e-12)


# ----------------------------------------------------------------------------------------------
# Human
# ----------------------------------------------------------------------------------------------


def _human_points(height):
    plant = MultibodyPlant(0.001)
    inst = M.add_human(plant, height)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    out = {}
    for side in ("left", "right"):
        out[f"{side}_hand"] = plant.GetFrameByName(f"{side}_hand_frame", inst) \
            .CalcPoseInWorld(context).translation()
        out[f"{side}_shoulder"] = plant.GetJointByName(f"{side}_shoulder_flex", inst) \
            .frame_on_child().CalcPoseInWorld(context).translation()
    out["mass"] = plant.CalcTotalMass(context, [inst])
    out["num_v"] = plant.num_velocities(inst)
    return out


@pytest.mark.parametrize("height", [1.62, 1.88])
def test_human_scales_with_height(height):
    p = _human_points(height)
    assert p["num_v"] == M.EXPECTED_DOFS["human"]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        assert p[f"{side}_shoulder"][2] == pytest.approx(0.818 * height, abs=1e-9)
        assert p[f"{side}_shoulder"][1] == pytest.approx(sign * 0.259 * height / 2, abs=1e-9)
        # Arms hang: hand centre below the shoulder by upper arm + forearm + half a hand.
        expected = (0.818 - 0.186 - 0.146 - 0.108 / 2) * height
        assert p[f"{side}_hand"][2] == pytest.approx(expected, abs=1e-9)
        assert p[f"{side}_hand"][2] == pytest.approx(0.432 * height, abs=1e-9)
        np.testing.assert_allclose(p[f"{side}_hand"][:2], p[f"{side}_shoulder"][:2], atol=1e-9)
    # Winter body mass M = 23 H^2 plus eight 0.05 kg joint links.
    assert p["mass"] == pytest.approx(23.0 * height**2 + 8 * 0.05, rel=1e-6)


def test_human_height_ratio_between_bodies():
    small, tall = _human_points(1.62), _human_points(1.88)
    ratio = 1.88 / 1.62
    assert tall["right_hand"][2] / small["right_hand"][2] == pytest.approx(ratio, rel=1e-9)
    assert tall["left_shoulder"][2] / small["left_shoulder"][2] == pytest.approx(ratio, rel=1e-9)


@pytest.mark.parametrize("height", [1.0, 1.39, 2.2, float("nan")])
def test_human_bad_height(height):
    with pytest.raises(ValueError):
        M.human_sdf(height)
    with pytest.raises(ValueError):
        M.add_human(MultibodyPlant(0.001), height)


def test_human_default_pose_from_X_WB():
    plant = MultibodyPlant(0.001)
    X_WB = RigidTransform(RollPitchYaw(0, 0, 0.7), [1.5, -0.4, 0.0])
    inst = M.add_human(plant, 1.7, instance_name="worker", X_WB=X_WB)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    assert plant.GetModelInstanceName(inst) == "worker"
    q = {n: plant.GetJointByName(n, inst).GetOnePosition(context)
         for n in ("base_x", "base_y", "base_yaw")}
    assert q == pytest.approx({"base_x": 1.5, "base_y": -0.4, "base_yaw": 0.7})
    X_WP = plant.GetBodyByName("pelvis", inst).EvalPoseInWorld(context)
    np.testing.assert_allclose(X_WP.translation(), [1.5, -0.4, 0.53 * 1.7], atol=1e-9)


def test_human_holds_posture_with_pd():
    builder, plant, _ = _plant_with_scene_graph()
    inst = M.add_human(plant, 1.75, X_WB=RigidTransform([0.3, 0.2, 0.0]))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    plant.get_actuation_input_port().FixValue(pc, np.zeros(plant.num_actuators()))
    q0 = plant.GetPositions(pc, inst)
    plant.get_desired_state_input_port(inst).FixValue(pc, np.concatenate([q0, 0 * q0]))
    hand = plant.GetFrameByName("right_hand_frame", inst)
    p0 = hand.CalcPoseInWorld(pc).translation()
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(0.5)
    p1 = hand.CalcPoseInWorld(pc).translation()
    assert np.linalg.norm(p1 - p0) < 0.01


# ----------------------------------------------------------------------------------------------
# Container and ball
# ----------------------------------------------------------------------------------------------


def _container_geometry():
    plant = MultibodyPlant(0.001)
    c = M.add_model(plant, "container")
    b = M.add_model(plant, "ball")
    plant.Finalize()
    return plant, c, b


def test_container_hole_size():
    ball_r = 0.018
    assert 2 * ball_r < gen.CONTAINER_HOLE < gen.CONTAINER_INNER
    plant, c, b = _container_geometry()
    context = plant.CreateDefaultContext()
    hole = plant.GetFrameByName("hole", c).CalcPoseInBodyFrame(context).translation()
    # Hole against the +y wall (its far edge is the wall), away from both corners: a ball
    # rolling along the wall fits between the hole and either corner.
    s, h = gen.CONTAINER_INNER / 2, gen.CONTAINER_HOLE
    np.testing.assert_allclose(hole[:2], [gen.CONTAINER_HOLE_X, s - h / 2], atol=1e-12)
    assert abs(hole[0]) + h / 2 < s - 2 * ball_r
    # The three floor plates (the first collision boxes) cover the floor except the hole.
    floor_area = 0.0
    for shape in gen.container_sdf().split("<collision ")[1:4]:
        size = shape.split("<size>")[1].split("</size>")[0].split()
        assert float(size[2]) == pytest.approx(gen.CONTAINER_T)
        floor_area += float(size[0]) * float(size[1])
    assert floor_area == pytest.approx((2 * s) ** 2 - h * h, rel=1e-9)
    assert plant.GetBodyByName("ball", b).default_mass() == pytest.approx(0.05)
    assert plant.GetBodyByName("container", c).default_mass() == pytest.approx(0.5)


def _drop_ball(xy, duration=0.6):
    builder, plant, _ = _plant_with_scene_graph()
    z_mount = 0.5
    container = M.add_model(plant, "container", parent_frame=plant.world_frame(),
                            X_PB=RigidTransform([0.0, 0.0, z_mount]))
    ball = M.add_model(plant, "ball", X_PB=RigidTransform([xy[0], xy[1], z_mount + 0.08]))
    plant.Finalize()
    assert plant.num_velocities(container) == 0
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    pc = plant.GetMyContextFromRoot(simulator.get_context())
    return plant.GetBodyByName("ball", ball).EvalPoseInWorld(pc).translation(), z_mount


def test_ball_falls_through_hole():
    y = gen.CONTAINER_INNER / 2 - gen.CONTAINER_HOLE / 2
    p, z_mount = _drop_ball((gen.CONTAINER_HOLE_X, y))
    assert p[2] < z_mount - 0.05


def test_ball_stays_on_the_hole_wall_beside_the_hole():
    x = gen.CONTAINER_HOLE_X + gen.CONTAINER_HOLE / 2 + 0.025  # 7 mm clear of the hole edge
    p, z_mount = _drop_ball((x, gen.CONTAINER_INNER / 2 - 0.02))
    assert p[2] == pytest.approx(z_mount + 0.005 + 0.018, abs=2e-3)


def test_ball_stays_on_floor_away_from_hole():
    p, z_mount = _drop_ball((-0.05, -0.04))
    assert z_mount < p[2] < z_mount + 0.06
    assert abs(p[0]) < 0.1 and abs(p[1]) < 0.1
    # Resting on the floor plate: centre one radius above the plate top.
    assert p[2] == pytest.approx(z_mount + 0.005 + 0.018, abs=2e-3)


# ----------------------------------------------------------------------------------------------
# Weld reaction on arm6's flange
# ----------------------------------------------------------------------------------------------


def test_arm6_flange_weld_reaction_equals_container_weight():
    builder, plant, _ = _plant_with_scene_graph()
    arm = M.add_model(plant, "arm6")
    flange = plant.GetFrameByName("flange", arm)
    container = M.add_model(plant, "container", parent_frame=flange)
    plant.SetUseSampledOutputPorts(False)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    # Flange pointing up, container above the wrist.
    q0 = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, 0.0])
    plant.SetPositions(pc, arm, q0)
    plant.get_actuation_input_port().FixValue(pc, np.zeros(plant.num_actuators()))
    plant.get_desired_state_input_port(arm).FixValue(pc, np.concatenate([q0, np.zeros(6)]))
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(1.0)
    assert np.linalg.norm(plant.GetVelocities(pc, arm)) < 1e-3
    assert np.linalg.norm(plant.GetPositions(pc, arm) - q0) < 0.05
    z_flange = flange.CalcPoseInWorld(pc).rotation().matrix()[:, 2]
    assert z_flange[2] > 0.99
    body = plant.GetBodyByName("container", container)
    weld = next(plant.get_joint(j) for j in plant.GetJointIndices(container)
                if plant.get_joint(j).child_body().index() == body.index())
    forces = plant.get_reaction_forces_output_port().Eval(pc)
    f = forces[int(weld.index())].translational()
    mass = body.default_mass()
    assert np.linalg.norm(f) == pytest.approx(mass * G, rel=0.02)


# ----------------------------------------------------------------------------------------------
# Instances, renaming, fixed bases
# ----------------------------------------------------------------------------------------------


def test_two_instances_coexist():
    builder, plant, _ = _plant_with_scene_graph()
    h1 = M.add_human(plant, 1.62, instance_name="human_a")
    h2 = M.add_human(plant, 1.88, instance_name="human_b",
                     X_WB=RigidTransform([2.0, 0.0, 0.0]))
    b1 = M.add_model(plant, "block_red")
    b2 = M.add_model(plant, "block_red")
    b3 = M.add_model(plant, "block_red", instance_name="spare_block",
                     X_PB=RigidTransform([0.3, 0.0, 0.1]))
    t1 = M.add_model(plant, "table", instance_name="table_a")
    t2 = M.add_model(plant, "table", instance_name="table_b", X_PB=RigidTransform([3, 0, 0]))
    plant.Finalize()
    names = {plant.GetModelInstanceName(i) for i in (h1, h2, b1, b2, b3, t1, t2)}
    assert len(names) == 7
    assert {"human_a", "human_b", "spare_block", "table_a", "table_b"} <= names
    context = plant.CreateDefaultContext()
    za = plant.GetFrameByName("right_hand_frame", h1).CalcPoseInWorld(context).translation()
    zb = plant.GetFrameByName("right_hand_frame", h2).CalcPoseInWorld(context).translation()
    assert zb[2] / za[2] == pytest.approx(1.88 / 1.62)
    assert zb[0] == pytest.approx(2.0)
    X = plant.GetBodyByName("block_red", b3).EvalPoseInWorld(context)
    np.testing.assert_allclose(X.translation(), [0.3, 0.0, 0.1])
    top_b = plant.GetFrameByName("top", t2).CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(top_b, [3.0, 0.0, 0.75])
    assert plant.num_velocities() == 2 * 15 + 3 * 6


def test_fixed_base_and_welding():
    plant = MultibodyPlant(0.001)
    X = RigidTransform([0.0, 0.0, 0.93])
    bax = M.add_model(plant, "baxter", X_PB=X)
    table = M.add_model(plant, "table", X_PB=RigidTransform([1.0, 0.0, 0.0]))
    obstacle = M.add_model(plant, "obstacle", parent_frame=plant.GetFrameByName("top", table))
    rig = M.add_model(plant, "lift_rig", X_PB=RigidTransform([0.0, 2.0, 0.0]))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    assert plant.num_velocities(obstacle) == 0
    np.testing.assert_allclose(
        plant.GetBodyByName("obstacle", obstacle).EvalPoseInWorld(context).translation(),
        [1.0, 0.0, 0.75])
    # The pedestal reaches the floor when the torso base is 0.93 m up.
    assert plant.GetBodyByName("base", bax).EvalPoseInWorld(context).translation()[2] == \
        pytest.approx(0.93)
    lift = plant.GetJointByName("lift_z", rig)
    assert lift.GetOnePosition(context) == pytest.approx(0.9)
    assert lift.position_lower_limits()[0] == pytest.approx(0.4)
    assert lift.position_upper_limits()[0] == pytest.approx(1.4)
    grip = plant.GetFrameByName("grip_frame", rig).CalcPoseInWorld(context).translation()
    assert grip[2] == pytest.approx(0.9)


def test_baxter_holds_bent_posture_with_pd():
    builder, plant, _ = _plant_with_scene_graph()
    inst = M.add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    # With the published inertias and the 0.55 kg gripper, gravity needs 35 N m of s1's 50 at
    # this posture (47 N m with e1 = 1.2, which PD alone no longer holds).
    for side in ("right", "left"):
        plant.GetJointByName(f"{side}_s1", inst).set_angle(pc, -0.55)
        plant.GetJointByName(f"{side}_e1", inst).set_angle(pc, 2.0)
        plant.GetJointByName(f"{side}_w1", inst).set_angle(pc, 0.9)
        plant.GetJointByName(f"{side}_gripper", inst).set_translation(pc, 0.01)
    # The desired state is [q_d, v_d] over the actuated joints, in actuator order
    # (17 actuators: the mimic fingers are not actuated).
    actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices(inst)]
    assert len(actuators) == 17
    q_d = np.array([a.joint().GetOnePosition(pc) for a in actuators])
    port = plant.get_desired_state_input_port(inst)
    assert port.size() == 2 * len(actuators)
    port.FixValue(pc, np.concatenate([q_d, np.zeros_like(q_d)]))
    plant.get_actuation_input_port().FixValue(pc, np.zeros(plant.num_actuators()))
    q0 = plant.GetPositions(pc, inst)
    Simulator(diagram, context).AdvanceTo(0.5)
    assert np.max(np.abs(plant.GetPositions(pc, inst) - q0)) < 0.03
    # The mimic finger follows the driven one.
    assert plant.GetJointByName("right_gripper_mimic", inst).get_translation(pc) == \
        pytest.approx(plant.GetJointByName("right_gripper", inst).get_translation(pc), abs=1e-4)


def test_exclude_collisions_frees_a_held_beam():
    """A beam welded to the rig's gripper touches the rig's stand unless filtered."""
    from lfd_drake.systems.posture import add_posture_hold, add_zero_actuation

    def contacts(filtered: bool) -> int:
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
        rig = M.add_model(plant, "lift_rig")
        beam = M.add_model(plant, "beam", parent_frame=plant.GetFrameByName("grip_frame", rig))
        if filtered:
            M.exclude_collisions(scene_graph, plant, beam, rig)
        plant.Finalize()
        add_posture_hold(builder, plant, rig)
        add_zero_actuation(builder, plant)
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(0.05)
        ctx = plant.GetMyContextFromRoot(simulator.get_context())
        return plant.get_contact_results_output_port().Eval(ctx).num_point_pair_contacts()

    assert contacts(filtered=False) > 0
    assert contacts(filtered=True) == 0


def test_loader_reexports_the_generators_human():
    """systems.models only loads: the human and its tables come from the generator."""
    assert M.human_sdf is gen.human_sdf
    assert M.human_body_mass is gen.human_body_mass
    assert M.HUMAN_LENGTH_RATIOS is gen.HUMAN_LENGTH_RATIOS
    assert M.HUMAN_MASS_RATIOS is gen.HUMAN_MASS_RATIOS
    assert M.HUMAN_HEIGHT_RANGE is gen.HUMAN_HEIGHT_RANGE
