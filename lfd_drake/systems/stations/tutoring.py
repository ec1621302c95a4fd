"""The interactive-tutoring station (seed 003): a table with the red and green block, the
stick and the optional yellow obstacle; Baxter with a pan-tilt head half a metre from the
table; a human tutor on the far side who really moves the objects; the robot's vision.

Layout (world frame, m): the robot's base at the origin facing +x; the
``tutoring_table`` (top 0.90 m, 0.80 m deep) centred at :data:`TABLE_CENTRE_XY`, so its
near edge is 0.5 m in front of the robot; the tutor stands at
:data:`~lfd_drake.partners.tutor.TUTOR_BASE_XY` (its y in front of the blocks; the
script's ``base_xy``) facing -x.

:func:`add_tutoring_scene` adds the table and the objects to any plant (the reproduction
scenario uses it with its own robot). :func:`MakeTutoringStation` builds the whole
demonstration scene as one Diagram::

    TutorPartner ──desired_state──► plant (human PD joints)
        └──spatial_forces (grip moment of a held object)──► plant
    plant.body_poses ──► SceneTracker ──► objects, tutor (+ truth, occlusion flags)
    input head_targets ──► RobotCommand ──► plant (Baxter PD: head; arms at rest)
    GravityCompensation ──► plant actuation (Baxter and the tutor's arms; the one of
        lfd_drake.systems.controllers.handover_grasp, nothing parked)

:func:`run_demonstration` simulates one demonstration (switching the grasp constraints
after every tutor period) and returns the logged streams and the ground truth.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from lfd_drake.models.generate import BAXTER_PEDESTAL_HEIGHT
from lfd_drake.partners.tutor import OBJECTS, Placement, TutorScript
from lfd_drake.systems.controllers.handover_grasp import GravityCompensation
from lfd_drake.systems.models import add_human, add_model, exclude_collisions
from lfd_drake.systems.partners.tutor import (
    TutorPartner,
    add_grasp_constraints,
    sync_grasp_constraints,
)
from lfd_drake.systems.sensors.scene_tracker import RATE_HZ, SceneTracker, TrackerParams

__all__ = ["BAXTER_REST", "HEAD_DEFAULT", "MODEL_OF", "TABLE_CENTRE_XY",
           "DemonstrationLog", "GazeMarker", "RobotCommand",
           "TutoringStation", "MakeTutoringStation", "add_gaze_marker", "add_tutoring_scene",
           "object_bodies", "run_demonstration"]

#: Model name of each tracked object (the blocks: ``block_red`` / ``block_green`` with
#: corner-sphere contact, see ``models/gen_tutoring.py``).
MODEL_OF = {"red_block": "tutoring_block_red", "green_block": "tutoring_block_green",
            "stick": "stick"}
#: Centre of the tutoring table's footprint (its near edge is at x = 0.5).
TABLE_CENTRE_XY = (0.90, 0.0)
#: Baxter's idle arm posture per side (s0, s1, e0, e1, w0, w1, w2; gripper half-opening):
#: arms lowered beside the torso, clear of the table.
BAXTER_REST = {"right": (0.6, 0.9, 0.0, 0.6, 0.0, 0.4, 0.0, 0.02),
               "left": (-0.6, 0.9, 0.0, 0.6, 0.0, 0.4, 0.0, 0.02)}
#: Head (pan, tilt) before the gaze servo moves it: looking down at the tutor's half.
HEAD_DEFAULT = (0.0, 0.55)


def add_tutoring_scene(plant: MultibodyPlant, placement: Placement | None = None, *,
                       obstacle: bool | None = None, objects=OBJECTS,
                       models: dict | None = None) -> dict:
    """Adds the table, the blocks, the stick (free bodies) and the obstacle to ``plant``.

    The one scene of both tutoring scenarios: the tutor demonstrates in it
    (:func:`MakeTutoringStation`) and the robot reproduces in it
    (:func:`~lfd_drake.systems.stations.tutoring_reproduction.MakeReproductionStation`,
    which leaves the stick out and may place the obstacle).

    Args:
        plant: Not finalized.
        placement: Initial object poses (default :class:`Placement`); the objects' default
            free-body poses are set from it (resting on the table).
        obstacle: Add the yellow obstacle (welded on the table at ``placement.obstacle``);
            default: when ``placement.obstacle`` is given.
        objects: The free objects to add (default all of
            :data:`~lfd_drake.partners.tutor.OBJECTS`).
        models: Object name -> model name overrides of :data:`MODEL_OF`.

    Returns:
        ``{"table", <objects>...[, "obstacle"]}`` model instances.
    """
    placement = placement if placement is not None else Placement()
    model_of = {**MODEL_OF, **(models or {})}
    unknown = [n for n in objects if n not in OBJECTS]
    if unknown:
        raise ValueError(f"unknown objects {unknown}; expected a subset of {OBJECTS}")
    out = {"table": add_model(plant, "tutoring_table",
                              X_PB=RigidTransform([*TABLE_CENTRE_XY, 0.0]))}
    for name in objects:
        x, y, z, yaw = placement.pose_xyzyaw(name)
        out[name] = add_model(plant, model_of[name], instance_name=name,
                              X_PB=RigidTransform(RollPitchYaw(0, 0, yaw), [x, y, z + 1e-4]))
    use_obstacle = placement.obstacle is not None if obstacle is None else obstacle
    if use_obstacle:
        xy = placement.obstacle if placement.obstacle is not None else [0.75, -0.3]
        out["obstacle"] = add_model(plant, "obstacle", X_PB=RigidTransform(
            [float(xy[0]), float(xy[1]), 0.90]))
    return out


def object_bodies(plant, instances: dict) -> dict:
    """Object name -> body of the scene's free objects."""
    return {n: plant.GetBodyByName(MODEL_OF[n], instances[n]) for n in OBJECTS}


class RobotCommand(LeafSystem):
    """Baxter's PD desired state: head (pan, tilt) from ``head_targets``, arms at
    :data:`BAXTER_REST`, zero velocities.

    .. pydrake_system::

        name: RobotCommand
        input_ports:
        - head_targets
        output_ports:
        - desired_state
    """

    def __init__(self, plant, robot):
        super().__init__()
        names = [plant.get_joint_actuator(i).joint().name()
                 for i in plant.GetJointActuatorIndices(robot)]
        q = np.zeros(len(names))
        arm = ("s0", "s1", "e0", "e1", "w0", "w1", "w2", "gripper")
        for c, n in enumerate(names):
            side, _, j = n.partition("_")
            if side in BAXTER_REST and j in arm:
                q[c] = BAXTER_REST[side][arm.index(j)]
        self._q = q
        self._pan = names.index("head_pan")
        self._tilt = names.index("head_tilt") if "head_tilt" in names else None
        self.DeclareVectorInputPort("head_targets", 2)
        self.DeclareVectorOutputPort("desired_state", 2 * len(names), self._calc)

    def _calc(self, context, output):
        h = self.get_input_port(0).Eval(context)
        q = self._q.copy()
        q[self._pan] = h[0] if np.isfinite(h[0]) else HEAD_DEFAULT[0]
        if self._tilt is not None:
            q[self._tilt] = h[1] if np.isfinite(h[1]) else HEAD_DEFAULT[1]
        output.SetFromVector(np.concatenate([q, np.zeros_like(q)]))


@dataclass
class TutoringStation:
    """Named parts of a station built by :func:`MakeTutoringStation`.

    Attributes:
        plant, scene_graph: The plant and its SceneGraph.
        robot, human: Model instances.
        scene: :func:`add_tutoring_scene`'s instances.
        bodies: Object name -> body.
        tutor: The :class:`~lfd_drake.systems.partners.tutor.TutorPartner`.
        tracker: The :class:`~lfd_drake.systems.sensors.scene_tracker.SceneTracker`.
        script: The demonstration the tutor performs.
        head_joints: Baxter's (head_pan, head_tilt) joints.
    """

    plant: object
    scene_graph: object
    robot: object
    human: object
    scene: dict
    bodies: dict
    tutor: TutorPartner
    tracker: SceneTracker
    script: TutorScript
    head_joints: list = field(default_factory=list)


class _HeadPose(LeafSystem):
    """(pan, tilt) of the robot's head joints from the plant state."""

    def __init__(self, plant, joints):
        super().__init__()
        self._idx = [j.position_start() for j in joints]
        self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self.DeclareVectorOutputPort("head_pose", 2, self._calc)

    def _calc(self, context, output):
        x = self.get_input_port(0).Eval(context)
        output.SetFromVector(x[self._idx])


def MakeTutoringStation(script: TutorScript, tracker_rng: np.random.Generator, *,
                        time_step: float = 4e-3, tracker_params: TrackerParams | None = None,
                        robot_model: str = "baxter_head_tilt", builder=None,
                        recording=None):
    """The demonstration scene with the tutor, the robot and the tracker as one Diagram.

    .. pydrake_system::

        name: tutoring_station
        input_ports:
        - head_targets
        output_ports:
        - objects
        - tutor
        - objects_true
        - tutor_true
        - occlusion
        - in_view
        - grasp_state
        - head_pose
        - body_poses
        - plant_state

    ``head_targets`` (pan, tilt) drive the head's PD joints (NaN or unconnected-and-fixed
    to NaN: :data:`HEAD_DEFAULT`). Collisions between the tutor and the scene are filtered
    (the hand moves objects only through the grasp constraints; the upright model stands
    against the table edge).

    Args:
        script: The tutor's planned demonstration (its placement sets the objects).
        tracker_rng: The tracker's own generator (``lfd_drake.seeds.rng(seed, "tracker")``).
        time_step: Plant step (SAP, point contact).
        tracker_params: :class:`~lfd_drake.systems.sensors.scene_tracker.TrackerParams`.
        robot_model: ``baxter_head_tilt`` (or ``baxter``, pan only).
        builder: Build into this DiagramBuilder instead (then no Diagram is built; the
            ports are not exported and ``(None, station)`` is returned).
        recording: Optional :class:`~lfd_drake.systems.recording.Recording`.

    Returns:
        ``(diagram, TutoringStation)``.
    """
    own = builder is None
    builder = DiagramBuilder() if own else builder
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    plant.set_name("plant")
    robot = add_model(plant, robot_model, instance_name="robot",
                      X_PB=RigidTransform([0.0, 0.0, BAXTER_PEDESTAL_HEIGHT]))
    height = script.params.height_m
    bx, by = script.base_xy
    human = add_human(plant, height, instance_name="tutor",
                      X_WB=RigidTransform(RollPitchYaw(0, 0, np.pi), [bx, by, 0.0]))
    scene = add_tutoring_scene(plant, script.placement)
    bodies = object_bodies(plant, scene)
    cids = add_grasp_constraints(plant, human, bodies)
    plant.Finalize()
    for inst in scene.values():
        exclude_collisions(scene_graph, plant, human, inst)
    exclude_collisions(scene_graph, plant, human, robot)
    head_joints = [plant.GetJointByName("head_pan", robot)]
    if plant.HasJointNamed("head_tilt", robot):
        head_joints.append(plant.GetJointByName("head_tilt", robot))
        head_joints[1].set_default_positions([HEAD_DEFAULT[1]])
    arm = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
    for side, q in BAXTER_REST.items():
        for jn, qv in zip(arm, q[:7], strict=True):
            plant.GetJointByName(f"{side}_{jn}", robot).set_default_positions([qv])

    tutor = builder.AddNamedSystem("tutor", TutorPartner(plant, human, bodies, script, cids))
    builder.Connect(plant.get_state_output_port(), tutor.GetInputPort("plant_state"))
    builder.Connect(tutor.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(human))
    builder.Connect(tutor.GetOutputPort("spatial_forces"),
                    plant.get_applied_spatial_force_input_port())
    command = builder.AddNamedSystem("robot_command", RobotCommand(plant, robot))
    builder.Connect(command.get_output_port(), plant.get_desired_state_input_port(robot))
    grav = builder.AddNamedSystem("gravity_compensation", GravityCompensation(plant))
    builder.Connect(plant.get_state_output_port(), grav.get_input_port())
    builder.Connect(grav.get_output_port(), plant.get_actuation_input_port())
    camera = plant.GetFrameByName("head", robot)
    tracker = builder.AddNamedSystem("scene_tracker", SceneTracker(
        plant, bodies, human, height, camera, tracker_rng, tracker_params, RATE_HZ))
    builder.Connect(plant.get_state_output_port(), tracker.GetInputPort("plant_state"))
    head = builder.AddNamedSystem("head_pose", _HeadPose(plant, head_joints))
    builder.Connect(plant.get_state_output_port(), head.get_input_port())
    if recording is not None:
        recording.add_to_builder(builder, scene_graph, plant=plant)
    station = TutoringStation(plant=plant, scene_graph=scene_graph, robot=robot, human=human,
                              scene=scene, bodies=bodies, tutor=tutor, tracker=tracker,
                              script=script, head_joints=head_joints)
    station.robot_command = command
    station.head_pose = head
    if not own:
        return None, station
    builder.ExportInput(command.get_input_port(), "head_targets")
    for port in ("objects", "tutor", "objects_true", "tutor_true", "occlusion", "in_view"):
        builder.ExportOutput(tracker.GetOutputPort(port), port)
    builder.ExportOutput(tutor.GetOutputPort("grasp_state"), "grasp_state")
    builder.ExportOutput(head.get_output_port(), "head_pose")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    diagram = builder.Build()
    diagram.set_name("tutoring_station")
    return diagram, station


class GazeMarker(LeafSystem):
    """Poses a small magenta sphere (a SceneGraph source of its own) at ``gaze_point``, so
    recordings show where the robot looks. Visual only.

    .. pydrake_system::

        name: GazeMarker
        input_ports:
        - gaze_point
        output_ports:
        - geometry_pose
    """

    def __init__(self, scene_graph, radius: float = 0.02):
        from pydrake.geometry import (
            FramePoseVector,
            GeometryFrame,
            GeometryInstance,
            MakePhongIllustrationProperties,
            Sphere,
        )

        super().__init__()
        self.source_id = scene_graph.RegisterSource("gaze_marker")
        self._frame = scene_graph.RegisterFrame(self.source_id, GeometryFrame("gaze_point"))
        geom = GeometryInstance(RigidTransform(), Sphere(radius), "gaze_point")
        geom.set_illustration_properties(MakePhongIllustrationProperties([1.0, 0.0, 1.0, 0.8]))
        scene_graph.RegisterGeometry(self.source_id, self._frame, geom)
        self.DeclareVectorInputPort("gaze_point", 3)
        self.DeclareAbstractOutputPort("geometry_pose",
                                       lambda: AbstractValue.Make(FramePoseVector()), self._calc)

    def _calc(self, context, output):
        p = self.get_input_port(0).Eval(context)
        p = p if np.all(np.isfinite(p)) else np.array([0.0, 0.0, -1.0])
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self._frame, RigidTransform(p))


def add_gaze_marker(builder, scene_graph, gaze_port) -> GazeMarker:
    """Adds a :class:`GazeMarker` driven by ``gaze_port`` (before the diagram is built)."""
    marker = builder.AddNamedSystem("gaze_marker", GazeMarker(scene_graph))
    builder.Connect(gaze_port, marker.get_input_port())
    builder.Connect(marker.get_output_port(), scene_graph.get_source_pose_port(marker.source_id))
    return marker


@dataclass
class DemonstrationLog:
    """What :func:`run_demonstration` returns: streams at the tracker rate, ground truth.

    Attributes:
        t: ``(T,)`` sample times (s).
        streams: Port name -> ``(T, k)`` samples (every logged output).
        events, carries, postures, highlights: The script's ground truth
            (:class:`~lfd_drake.partners.tutor.TutorScript`).
        grasp: ``(T, 6)`` grasp state of the tutor (which object each hand holds).
        wall_s: Wall time of the simulation.
        real_time_factor: Simulated over wall time.
        ik_error_m: Largest palm error of the tutor's IK table per hand.
    """

    t: np.ndarray
    streams: dict
    events: list
    carries: list
    postures: list
    highlights: list
    grasp: np.ndarray
    wall_s: float
    real_time_factor: float
    ik_error_m: dict


def run_demonstration(diagram, station: TutoringStation, *, ports: dict | None = None,
                      duration_s: float | None = None, sample_hz: float = RATE_HZ,
                      recording=None, head_targets=None) -> DemonstrationLog:
    """Simulates one demonstration and logs ``ports`` at ``sample_hz``.

    The loop advances the simulator by one tutor period (10 ms) at a time and copies the
    tutor's grasp decision into the plant's constraint statuses
    (:func:`~lfd_drake.systems.partners.tutor.sync_grasp_constraints`) in between.

    Args:
        diagram: The diagram holding the station (the station's own, or a larger one).
        station: Its :class:`TutoringStation`.
        ports: Log name -> output port (of ``diagram``'s subsystems or the diagram);
            default: the station diagram's exported tracker outputs.
        duration_s: Simulated time (default: the script's duration).
        sample_hz: Logging rate.
        recording: A :class:`~lfd_drake.systems.recording.Recording` already added to the
            builder (started and stopped here; saved by the caller).
        head_targets: If the diagram's ``head_targets`` input is exported and unconnected,
            it is fixed to this (default :data:`HEAD_DEFAULT`).
    """
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    if diagram.HasInputPort("head_targets"):
        diagram.GetInputPort("head_targets").FixValue(
            root, np.asarray(head_targets if head_targets is not None else HEAD_DEFAULT,
                             float))
    plant_ctx = station.plant.GetMyMutableContextFromRoot(root)
    tutor_ctx = station.tutor.GetMyContextFromRoot(root)
    station.tutor.set_initial_arm_positions(station.plant, plant_ctx)
    for cid in station.tutor.constraint_ids.values():
        station.plant.SetConstraintActiveStatus(plant_ctx, cid, False)
    if ports is None:
        ports = {n: diagram.GetOutputPort(n) for n in
                 ("objects", "tutor", "objects_true", "tutor_true", "occlusion", "in_view",
                  "head_pose")}
    T = float(duration_s if duration_s is not None else station.script.duration_s)
    dt = 0.01
    n_per_sample = max(1, int(round(1.0 / (sample_hz * dt))))
    simulator.Initialize()
    if recording is not None:
        recording.start()
    ts, logs, grasp = [], {k: [] for k in ports}, []
    k = 0
    wall0 = time.perf_counter()
    t = 0.0
    while t < T - 1e-9:
        t = min(T, (k + 1) * dt)
        simulator.AdvanceTo(t)
        sync_grasp_constraints(station.tutor, station.plant, plant_ctx, tutor_ctx)
        k += 1
        if k % n_per_sample == 0:
            ts.append(root.get_time())
            for name, port in ports.items():
                ctx = port.get_system().GetMyContextFromRoot(root) \
                    if port.get_system() is not diagram else root
                logs[name].append(np.array(port.Eval(ctx), dtype=float))
            grasp.append(station.tutor.GetOutputPort("grasp_state").Eval(tutor_ctx).copy())
    wall = time.perf_counter() - wall0
    s = station.script
    return DemonstrationLog(
        t=np.array(ts), streams={k2: np.array(v) for k2, v in logs.items()},
        events=s.events, carries=s.carries, postures=s.postures, highlights=s.highlights,
        grasp=np.array(grasp), wall_s=wall, real_time_factor=T / wall if wall > 0 else 0.0,
        ik_error_m={h: float(np.max(e)) for h, e in station.tutor.ik_error_m.items()})

