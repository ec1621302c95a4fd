"""Reproduction systems through their ports: sequence layer, executor, planner, station."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from lfd_drake.learning.primitives.attractor import AttractorOptimizer
from lfd_drake.learning.primitives.primitive import MovementPrimitive
from lfd_drake.learning.primitives.sequence import EVENTS, STATES
from lfd_drake.systems.controllers.attractor_planner import (
    AttractorPlanner,
    IKFeasibility,
    quarter_turn,
)
from lfd_drake.systems.controllers.sequence_layer import SequenceLayerSystem
from lfd_drake.systems.controllers.task_space_executor import TaskSpaceExecutor
from lfd_drake.systems.stations.tutoring_reproduction import (
    BlockPoses,
    MakeReproductionStation,
    TutorCommands,
    deactivate_welds,
    home_positions,
)

PLACEMENT = {"red_block": [0.62, 0.25, 0.1], "green_block": [0.66, 0.0, -0.2]}


def _events(*names):
    v = np.zeros(len(EVENTS))
    for n in names:
        v[EVENTS.index(n)] = 1.0
    return v


def test_sequence_layer_system_fires_posture_edges_and_internal_events():
    builder = DiagramBuilder()
    seq = builder.AddSystem(SequenceLayerSystem(0.01))
    posture = builder.AddSystem(ConstantVectorSource([3.0]))  # both hands up, held
    events = builder.AddSystem(ConstantVectorSource(np.zeros(len(EVENTS))))
    builder.Connect(posture.get_output_port(), seq.GetInputPort("posture"))
    builder.Connect(events.get_output_port(), seq.GetInputPort("events"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.05)
    ctx = seq.GetMyContextFromRoot(sim.get_context())
    assert STATES[int(seq.GetOutputPort("state").Eval(ctx)[0])] == "grasping"
    assert seq.GetOutputPort("mode").Eval(ctx)[0] == 2  # bimanual
    assert seq.GetOutputPort("frozen").Eval(ctx)[0] == 1
    # internal events: grasped, then infeasible -> asking (the robot looks at the tutor)
    ev_ctx = events.GetMyMutableContextFromRoot(sim.get_mutable_context())
    events.get_mutable_source_value(ev_ctx).set_value(_events("grasped"))
    sim.AdvanceTo(0.065)
    events.get_mutable_source_value(ev_ctx).set_value(_events("infeasible"))
    sim.AdvanceTo(0.085)
    assert STATES[int(seq.GetOutputPort("state").Eval(ctx)[0])] == "asking"
    assert seq.GetOutputPort("gaze_at_tutor").Eval(ctx)[0] == 1
    # a held posture fires once: still asking although both hands stay up
    events.get_mutable_source_value(ev_ctx).set_value(np.zeros(len(EVENTS)))
    sim.AdvanceTo(0.2)
    assert STATES[int(seq.GetOutputPort("state").Eval(ctx)[0])] == "asking"
    # clone mid-run and replay: identical state
    clone = sim.get_context().Clone()
    sim.AdvanceTo(0.3)
    replay = Simulator(diagram, clone)
    replay.Initialize(InitializeParams(suppress_initialization_events=True))
    replay.AdvanceTo(0.3)
    np.testing.assert_array_equal(
        seq.GetMyContextFromRoot(sim.get_context()).get_discrete_state_vector().get_value(),
        seq.GetMyContextFromRoot(replay.get_context()).get_discrete_state_vector().get_value())


def _executor_diagram(targets):
    d, st = MakeReproductionStation(PLACEMENT)
    builder = DiagramBuilder()
    station = builder.AddSystem(d)
    plant = st.plant
    ex = builder.AddSystem(TaskSpaceExecutor(plant, st.robot, st.grasp_frames, st.X_PB,
                                             home_positions(plant, st.robot)))
    src = builder.AddSystem(ConstantVectorSource(np.asarray(targets, float)))
    grip = builder.AddSystem(ConstantVectorSource([0.02, 0.02]))
    att = builder.AddSystem(ConstantVectorSource([0.0, 0.0]))
    head = builder.AddSystem(ConstantVectorSource([0.0, 0.5]))
    builder.Connect(station.GetOutputPort("baxter_state"), ex.GetInputPort("baxter_state"))
    builder.Connect(src.get_output_port(), ex.GetInputPort("task_targets"))
    builder.Connect(grip.get_output_port(), ex.GetInputPort("grip_commands"))
    builder.Connect(att.get_output_port(), ex.GetInputPort("attached"))
    builder.Connect(head.get_output_port(), ex.GetInputPort("head_targets"))
    builder.Connect(ex.GetOutputPort("baxter_desired_state"),
                    station.GetInputPort("baxter_desired_state"))
    return builder.Build(), st, ex, src


def test_executor_reaches_task_targets_and_holds_on_nan():
    targets = [0.62, -0.2, 1.05, 3.0, 0.65, 0.25, 1.00, -2.8]
    diagram, st, ex, src = _executor_diagram(targets)
    sim = Simulator(diagram)
    deactivate_welds(st, st.plant.GetMyMutableContextFromRoot(sim.get_mutable_context()))
    sim.AdvanceTo(2.0)
    ctx = ex.GetMyContextFromRoot(sim.get_context())
    for i, side in enumerate(("right", "left")):
        X = ex.grasp_pose(ctx, side)
        np.testing.assert_allclose(X.translation(), targets[4 * i:4 * i + 3], atol=2e-3)
        # the grasp frame points down, turned to the target yaw
        np.testing.assert_allclose(X.rotation().matrix()[:, 2], [0, 0, -1], atol=1e-2)
        # the measured hand follows (joint PD with gravity compensation)
        Xm = st.grasp_frames[side].CalcPoseInWorld(
            st.plant.GetMyContextFromRoot(sim.get_context()))
        np.testing.assert_allclose(Xm.translation(), targets[4 * i:4 * i + 3], atol=5e-3)
    assert ex.GetOutputPort("fault").Eval(ctx)[0] == 0
    q_before = ex.GetOutputPort("baxter_desired_state").Eval(ctx).copy()
    bad = np.array(targets)
    bad[0] = np.nan
    src.get_mutable_source_value(src.GetMyMutableContextFromRoot(
        sim.get_mutable_context())).set_value(bad)
    sim.AdvanceTo(2.1)
    ctx = ex.GetMyContextFromRoot(sim.get_context())
    assert ex.GetOutputPort("fault").Eval(ctx)[0] == 1
    q_after = ex.GetOutputPort("baxter_desired_state").Eval(ctx)
    assert np.all(np.isfinite(q_after))
    np.testing.assert_allclose(q_after[:9], q_before[:9], atol=1e-3)  # head + right arm held


def test_body_schema_in_the_executor_moves_the_task_frame_to_the_block():
    d, st = MakeReproductionStation(PLACEMENT)
    ex = TaskSpaceExecutor(st.plant, st.robot, st.grasp_frames, st.X_PB,
                           home_positions(st.plant, st.robot))
    block = np.array([0.6, 0.1, 0.95, 0.3])
    bare = ex.desired_grasp_pose(block, 0)
    for k in range(4):
        X = ex.desired_grasp_pose(block, k + 1)
        X_WB = X @ st.X_PB[k].GetAsMatrix4()
        np.testing.assert_allclose(X_WB[:3, 3], block[:3], atol=1e-12)
        assert np.arctan2(X_WB[1, 0], X_WB[0, 0]) == pytest.approx(0.3)
        # the hand turns by the quarter turn k about the vertical
        yaw_hand = np.arctan2(X[1, 0], X[0, 0])
        assert np.cos(yaw_hand - 0.3 - k * np.pi / 2) == pytest.approx(1.0)
    np.testing.assert_allclose(bare[:3, 3], block[:3])


@pytest.fixture(scope="module")
def primitive():
    s = np.linspace(0, 1, 50)
    demos = [np.column_stack([0.0 * s, 0.25 * (1 - s) + o, 0.02 + 0.1 * np.sin(np.pi * s)
                              + 0.03 * s, 0 * s]) for o in (-0.02, 0.0, 0.02, 0.01)]
    return MovementPrimitive(n_components=4, random_state=0).fit(
        demos, durations=[1.5] * 4)


def test_planner_predicts_out_of_reach_and_plans_reachable_stacks(primitive):
    d, st = MakeReproductionStation(PLACEMENT)
    feas = IKFeasibility("baxter_head_tilt", st.X_PB)
    planner = AttractorPlanner(st.plant, st.bodies, st.grasp_frames, primitive,
                               AttractorOptimizer(extra_spheres=[[0, 0, 0.075, 0.06]]), feas)
    poses = {"red_block": np.array([0.62, 0.25, 0.925, 0.1]),
             "green_block": np.array([0.66, 0.0, 0.925, -0.2])}
    rp = planner.plan(poses, "one_handed")
    assert not rp.predicted_infeasible, rp.reasons
    assert rp.carry_side == "left" and rp.carried == "red_block"
    np.testing.assert_allclose(rp.trajectory[-1, :3], [0.66, 0.0, 0.975], atol=0.01)
    assert rp.optimiser_s < 5.0
    # linked objects: the ranking swaps the roles without a new primitive
    swapped = planner.plan(poses, "one_handed", ranking=(1, 0))
    assert swapped.carried == "green_block" and swapped.target == "red_block"
    far = dict(poses, green_block=np.array([1.10, 0.0, 0.925, 0.0]))
    rp_far = planner.plan(far, "one_handed")
    assert rp_far.predicted_infeasible and rp_far.reasons
    bi = planner.plan({"red_block": np.array([0.65, 0.2, 0.925, 0.0]),
                       "green_block": np.array([0.65, -0.2, 0.925, 0.0])}, "bimanual")
    assert bi.hold_side == "right" and bi.carry_side == "left"
    assert bi.meeting[1] == pytest.approx(0.0) and not bi.predicted_infeasible, bi.reasons
    assert quarter_turn(0.0, np.pi / 2) == 1 and quarter_turn([0.1, 0.1], [0.0, 0.2]) == 0


def test_tutor_commands_answer_when_asked():
    builder = DiagramBuilder()
    cmd = builder.AddSystem(TutorCommands(1, decision=2, command_s=0.1, hold_s=0.2,
                                          delay_s=0.3))
    gaze = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(gaze.get_output_port(), cmd.GetInputPort("gaze_at_tutor"))
    sim = Simulator(builder.Build())
    ctx = cmd.GetMyContextFromRoot(sim.get_context())
    sim.AdvanceTo(0.15)
    assert cmd.GetOutputPort("posture").Eval(cmd.GetMyContextFromRoot(sim.get_context()))[0] == 1
    sim.AdvanceTo(0.5)
    gaze.get_mutable_source_value(gaze.GetMyMutableContextFromRoot(
        sim.get_mutable_context())).set_value([1.0])
    sim.AdvanceTo(0.7)
    ctx = cmd.GetMyContextFromRoot(sim.get_context())
    assert cmd.GetOutputPort("posture").Eval(ctx)[0] == 0  # not yet: the tutor thinks
    sim.AdvanceTo(0.9)
    ctx = cmd.GetMyContextFromRoot(sim.get_context())
    assert cmd.GetOutputPort("posture").Eval(ctx)[0] == 2  # left hand up: try anyway
    with pytest.raises(ValueError, match="command"):
        TutorCommands(2)


@pytest.mark.parametrize("hydroelastic", [False, True])
def test_stacked_blocks_rest_on_each_other_and_poses_are_read(hydroelastic):
    d, st = MakeReproductionStation({"red_block": [0.66, 0.0, 0.0],
                                     "green_block": [0.66, 0.0, 0.0]},
                                    hydroelastic=hydroelastic)
    # the one tutoring scene of part 1 (its table, its corner-sphere blocks, no stick)
    names = {st.plant.GetModelInstanceName(i) for i in st.instances.values()}
    assert "stick" not in names and {"red_block", "green_block", "tutoring_table"} <= names
    assert st.bodies["red_block"].name() == ("block_red" if hydroelastic
                                             else "tutoring_block_red")
    builder = DiagramBuilder()
    station = builder.AddSystem(d)
    poses = builder.AddSystem(BlockPoses(st.plant, st.bodies))
    builder.Connect(station.GetOutputPort("plant_state"), poses.get_input_port(0))
    plant = st.plant
    q = np.array([home_positions(plant, st.robot).get(plant.get_joint_actuator(i).joint().name(),
                                                      0.0)
                  for i in plant.GetJointActuatorIndices(st.robot)])
    src = builder.AddSystem(ConstantVectorSource(np.concatenate([q, 0 * q])))
    builder.Connect(src.get_output_port(), station.GetInputPort("baxter_desired_state"))
    sim = Simulator(builder.Build())
    pc = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    deactivate_welds(st, pc)
    from pydrake.math import RigidTransform
    plant.SetFreeBodyPose(pc, st.bodies["red_block"], RigidTransform([0.66, 0.0, 0.976]))
    sim.AdvanceTo(0.5)
    p = poses.get_output_port(0).Eval(poses.GetMyContextFromRoot(sim.get_context()))
    # corner-sphere blocks (point contact) or compliant hydroelastic cubes: the red one
    # rests 5 cm above the green one (plain cubes with point contact sink through)
    assert p[2] == pytest.approx(0.975, abs=1e-3) and p[6] == pytest.approx(0.925, abs=1e-3)
    np.testing.assert_allclose(p[:2], p[4:6], atol=2e-3)
