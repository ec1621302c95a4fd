"""The tutoring station: the tutor really moves the objects (grasp constraints, contact), the
scene builder, the arm IK, and the Context rule on the whole scene."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import InitializeParams, Simulator

from lfd_drake.partners.tutor import (
    TUTOR_BASE_XY,
    Placement,
    TutorParams,
    plan_demonstration,
)
from lfd_drake.seeds import rng
from lfd_drake.systems.partners.tutor import TutorPartner, solve_arm_ik
from lfd_drake.systems.sensors.scene_tracker import TrackerParams
from lfd_drake.systems.stations.tutoring import (
    HEAD_DEFAULT,
    MakeTutoringStation,
    add_tutoring_scene,
    run_demonstration,
)

EXACT = TrackerParams(sigma_object_m=0.0, sigma_yaw_rad=0.0, sigma_hand_m=0.0, sigma_head_m=0.0,
                      p_drop_frame=0.0, p_miss_object=0.0, p_miss_hand=0.0, latency_frames=0,
                      p_occluded_miss=0.0, occluded_bias_m=0.0, hand_bias_min_m=0.0,
                      hand_bias_max_m=0.0)


@pytest.fixture(scope="module")
def stack_run():
    params = TutorParams(height_m=1.70, speed_m_s=0.45, pause_s=0.2, tremor_m=0.001)
    script = plan_demonstration(params, Placement(), [("stack", "red_block:green_block")],
                                rng(0, "tutor"), start_s=0.2, end_rest_s=0.5)
    diagram, station = MakeTutoringStation(script, rng(0, "tracker"), tracker_params=EXACT)
    log = run_demonstration(diagram, station)
    return script, diagram, station, log


def test_the_tutor_stacks_the_red_block_on_the_green_one(stack_run):
    script, _, _, log = stack_run
    truth = log.streams["objects_true"]
    red, green = truth[-1, 0:4], truth[-1, 4:8]
    assert red[2] == pytest.approx(green[2] + 0.05, abs=0.004)  # resting on it
    assert np.linalg.norm(red[:2] - green[:2]) < 0.012
    assert green[2] == pytest.approx(0.925, abs=0.002)  # the green block never moved
    assert np.linalg.norm(truth[-1, 4:6] - truth[0, 4:6]) < 0.005
    # The grasp closes only after the palm reached the block and opens at the release.
    (g0, g1, hand, obj, _), = script.grasps
    held = log.grasp[:, 0] == 0  # right hand holds the red block (object index 0)
    t_held = log.t[held]
    assert t_held[0] >= g0 and t_held[-1] <= g1 + 0.02
    assert t_held[-1] - t_held[0] > 0.8 * (g1 - g0)
    assert np.all(log.grasp[:, 3] == -1)  # the left hand never holds anything
    # While held, the block follows the palm (grasp point 6 cm above its centre).
    palm = log.streams["tutor_true"][held, 3:6]
    assert np.max(np.abs(palm - truth[held, 0:3] - [0, 0, 0.06])) < 0.01


def test_exact_tracker_reports_the_truth_and_occlusion_while_grasping(stack_run):
    _, _, _, log = stack_run
    s = log.streams
    seen = np.isfinite(s["objects"][:, 0])
    assert seen.mean() > 0.9  # blocks in view of the default head pose
    # Zero noise and latency: positions equal the truth of the same frame (the truth is
    # sampled with the frame, so equal up to the sample's zero-order hold).
    ok = seen & np.isfinite(s["objects_true"][:, 0])
    assert np.allclose(s["objects"][ok][:, :3], s["objects_true"][ok][:, :3], atol=0.02)
    assert np.allclose(s["tutor"][:, 3:6], s["tutor_true"][:, 3:6], atol=0.02, equal_nan=True)
    # The grasping hand is flagged occluded during the grasp, never at rest.
    held = log.grasp[:, 0] == 0
    assert s["occlusion"][held, 3].mean() > 0.9
    assert s["occlusion"][:10, 3].max() == 0.0
    assert np.all(s["in_view"][:, :2] == 1.0)


def test_station_ports_and_scene_builder(stack_run):
    _, diagram, station, _ = stack_run
    names = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    assert {"objects", "tutor", "objects_true", "tutor_true", "occlusion", "in_view",
            "grasp_state", "head_pose", "body_poses", "plant_state"} <= names
    assert diagram.get_input_port(0).get_name() == "head_targets"
    assert diagram.GetOutputPort("objects").size() == 12
    assert diagram.GetOutputPort("tutor").size() == 9
    # The scene builder alone, into any plant.
    plant = MultibodyPlant(0.004)
    inst = add_tutoring_scene(plant, Placement(obstacle=[0.75, -0.3]))
    assert set(inst) == {"table", "red_block", "green_block", "stick", "obstacle"}
    plant.Finalize()
    assert plant.num_velocities() == 18  # three free bodies
    assert len(station.tutor.constraint_ids) == 8  # 2 hands x (1 + 1 + 2) grasp points


def test_arm_ik_reaches_reachable_palm_targets():
    from lfd_drake.systems.models import add_human

    plant = MultibodyPlant(0.0)
    human = add_human(plant, 1.8, X_WB=RigidTransform(RollPitchYaw(0, 0, np.pi),
                                                      [*TUTOR_BASE_XY, 0.0]))
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    targets = np.array([[1.10, 0.15, 0.99], [1.05, -0.05, 1.05], [1.30, 0.28, 1.95]])
    q, err = solve_arm_ik(plant, ctx, human, "right", targets)
    assert np.max(err) < 1e-3 and q.shape == (3, 4)
    far = solve_arm_ik(plant, ctx, human, "right", np.array([[0.2, 0.2, 1.0]]))[1]
    assert far[0] > 0.3  # out of reach: reported, not hidden


def test_tutor_partner_rejects_a_bad_script():
    with pytest.raises(TypeError, match="TutorScript"):
        TutorPartner(None, None, {}, "not a script", {})


def test_station_context_clone_replays_exactly():
    from pydrake.systems.framework import Diagram, LeafSystem, PortDataType

    script = plan_demonstration(TutorParams(height_m=1.8), Placement(),
                                [("shake", "green_block")], rng(4, "tutor"), start_s=0.1)
    diagram, _ = MakeTutoringStation(script, rng(4, "tracker"))

    def outputs(root):
        out = {}
        stack = [diagram]
        while stack:
            s = stack.pop()
            if isinstance(s, Diagram):
                stack += s.GetSystems()
            elif isinstance(s, LeafSystem):
                ctx = s.GetMyContextFromRoot(root)
                for i in range(s.num_output_ports()):
                    p = s.get_output_port(i)
                    if p.get_data_type() == PortDataType.kVectorValued:
                        out[f"{s.get_name()}:{p.get_name()}"] = np.array(p.Eval(ctx))
        return out

    sim = Simulator(diagram)
    diagram.GetInputPort("head_targets").FixValue(sim.get_mutable_context(),
                                                  np.array(HEAD_DEFAULT))
    sim.AdvanceTo(0.5)
    clone = sim.get_context().Clone()
    sim.AdvanceTo(0.8)
    replay = Simulator(diagram, clone)
    replay.Initialize(InitializeParams(suppress_initialization_events=True))
    replay.AdvanceTo(0.8)
    a, b = outputs(sim.get_context()), outputs(replay.get_context())
    assert len(a) > 10 and a.keys() == b.keys()
    assert [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)] == []


def test_the_stick_turns_about_the_grasped_end():
    from lfd_drake.partners.tutor import GRASP_POINTS, sample_placement

    g = rng(2, "tutor")
    params = TutorParams(height_m=1.75, speed_m_s=0.4, pause_s=0.2)
    script = plan_demonstration(params, sample_placement(g, stick_active=True),
                                [("stick", "stick")], g, start_s=0.2, end_rest_s=0.3)
    diagram, station = MakeTutoringStation(script, rng(2, "tracker"), tracker_params=EXACT)
    log = run_demonstration(diagram, station)
    (t0, t1, _, hand, _), = script.carries
    (_, _, _, _, k), = script.grasps
    (_, _, _, y0, y1), = script.turns
    truth = log.streams["objects_true"][:, 8:12]
    i0, i1 = np.searchsorted(log.t, t0), np.searchsorted(log.t, t1 + 0.3)
    dyaw = np.angle(np.exp(1j * (truth[i1, 3] - truth[i0, 3])))
    assert dyaw == pytest.approx(y1 - y0, abs=0.1)
    end = [np.array(truth[i, :3]) + RollPitchYaw(0, 0, truth[i, 3]).ToRotationMatrix().matrix()
           @ np.array(GRASP_POINTS["stick"][k]) for i in (i0, i1)]
    moved_end = np.linalg.norm(end[1][:2] - end[0][:2])
    moved_centre = np.linalg.norm(truth[i1, :2] - truth[i0, :2])
    assert moved_centre > 1.5 * moved_end
    assert truth[-1, 2] == pytest.approx(0.9125, abs=0.003)  # back on the table


def test_add_tutoring_scene_objects_and_model_overrides():
    from pydrake.multibody.plant import MultibodyPlant

    from lfd_drake.partners.tutor import Placement
    from lfd_drake.systems.stations.tutoring import add_tutoring_scene

    plant = MultibodyPlant(0.01)
    pl = Placement(poses={"red_block": [0.6, 0.2, 0.0], "green_block": [0.6, -0.1, 0.0],
                          "stick": [0.8, 0.0, 0.0]}, obstacle=[0.6, 0.05])
    inst = add_tutoring_scene(plant, pl, objects=("red_block", "green_block"),
                              models={"green_block": "block_green"})
    assert set(inst) == {"table", "red_block", "green_block", "obstacle"}
    assert plant.HasBodyNamed("tutoring_block_red", inst["red_block"])
    assert plant.HasBodyNamed("block_green", inst["green_block"])
    with pytest.raises(ValueError, match="unknown objects"):
        add_tutoring_scene(MultibodyPlant(0.01), pl, objects=("blue_block",))
