"""The hand-over station: a *dynamic* scene of Baxter, the user and a free bag.

A MultibodyPlant (SAP, ``time_step`` 2 ms by default) with Baxter (both arms and grippers
PD-controlled through the plant's actuators; gravity compensation of every actuated joint
fed through the actuation input), the human user at a location in front of Baxter (its
joints PD-actuated, the same gravity compensation), the ``handover_bag`` as a free body
and a floor. Collisions between the user's right hand and Baxter's fingers are filtered
(the model's flat hand slab stands in for a hand curled round the post). Two ball
constraints hold the bag: robot (right pad frame <-> the bag's ``robot_grip`` point) and
user (right palm <-> ``user_grip``), switched per context by :func:`apply_grasps` from
the decision of :class:`~lfd_drake.systems.controllers.handover_grasp.GraspSupervisor`;
a held bag's rotation relative to its holder is damped (the friction of a hand or pads
closed on the post, :class:`~lfd_drake.systems.controllers.handover_grasp.GraspDamper`).
The user's hand and body do not collide with the bag (the hand closes around the post;
fingers are not modelled); everything else collides.

Sensors as in the baggage station: the skeleton tracker of the user (30 Hz, noise,
dropouts, occlusion by the bag) and the bag detector, both on the camera on Baxter's head.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, HalfSpace
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from lfd_drake.models.gen_handover import HANDOVER_BAG_POST
from lfd_drake.partners.performers import BAXTER_MIRROR, BAXTER_REST
from lfd_drake.seeds import rng
from lfd_drake.systems.controllers.handover_grasp import (
    GraspDamper,
    GraspSupervisor,
    GravityCompensation,
)
from lfd_drake.systems.models import add_human, add_model, make_parser
from lfd_drake.systems.sensors.object_detector import ObjectDetector
from lfd_drake.systems.sensors.skeleton_tracker import SkeletonTracker, TrackerErrors
from lfd_drake.systems.stations.baggage import CAMERA_P_W

__all__ = ["BAXTER_LEFT_IDLE", "HANDOVER_BAG_URL", "HandoverStationHandles", "MakeHandoverStation",
           "apply_grasps", "grasp_frame_name"]

HANDOVER_BAG_URL = "package://lfd_drake_models/handover_bag/handover_bag.sdf"
#: The idle left arm's pose (s0..w2): the mirrored rest pose turned 0.57 rad outwards about
#: s0 (vertical, so the gravity load is unchanged). At the mirrored rest pose itself its
#: forearm stands at (0.45, 0.47, 1.05-1.32) m, where a user on Baxter's left side holds the
#: bag out: measured, the bag leaned on it (10.6 N) at 29 deg, its post 3.2 cm off the palm
#: estimate, and the take timed out.
BAXTER_LEFT_IDLE = BAXTER_REST * BAXTER_MIRROR + np.array([0.572, 0, 0, 0, 0, 0, 0])
BAXTER_ARM = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
HUMAN_ARM = ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist_flex",
             "wrist_dev")


def grasp_frame_name(plant, instance, side: str = "right") -> str:
    """The gripper's grasp-centre frame: ``{side}_pad_frame`` if the model has one, else
    ``{side}_gripper_frame``."""
    name = f"{side}_pad_frame"
    return name if plant.HasFrameNamed(name, instance) else f"{side}_gripper_frame"


@dataclass
class HandoverStationHandles:
    """The named parts of :func:`MakeHandoverStation`.

    Attributes:
        plant, scene_graph: The plant and its scene graph.
        instances: ``{"baxter", "user", "bag"}``.
        constraints: ``{"robot", "user"}`` ball-constraint ids.
        supervisor: The :class:`GraspSupervisor`.
        tracker, detector: The user's skeleton tracker and the bag detector.
        baxter_q_index: Plant position index of each Baxter actuator's joint, in actuator
            order (17: head, right arm + gripper, left arm + gripper as the model declares).
        user_q_index: The same for the user (3 base joints and 12 arm joints).
        baxter_arm_actuators: ``{"right", "left"}`` -> positions (in actuator order) of the
            7 arm joints s0..w2; ``gripper``: ``{"right", "left"}`` actuator positions.
        user_arm_actuators: Positions in the user's actuator order of the 12 arm joints
            (left arm then right arm, ``HUMAN_ARM`` order).
        limits: ``{"lower", "upper", "velocity", "effort"}`` of Baxter's actuated joints.
    """

    plant: object
    scene_graph: object
    instances: dict
    constraints: dict
    supervisor: object
    tracker: object
    detector: object
    baxter_q_index: np.ndarray
    user_q_index: np.ndarray
    baxter_arm_actuators: dict
    gripper_actuators: dict
    user_arm_actuators: np.ndarray
    limits: dict = field(default_factory=dict)

    def initial_positions(self, user_arm_q) -> np.ndarray:
        """Plant positions at the start: Baxter's arms at rest, the user's arms at
        ``user_arm_q`` (12), the bag hanging from the user's palm (``user_grip`` at it)."""
        plant = self.plant
        ctx = plant.CreateDefaultContext()
        q = plant.GetPositions(ctx).copy()
        qb = np.array(q[self.baxter_q_index])
        qb[self.baxter_arm_actuators["right"]] = BAXTER_REST
        qb[self.baxter_arm_actuators["left"]] = BAXTER_LEFT_IDLE
        q[self.baxter_q_index] = qb
        qu = np.array(q[self.user_q_index])
        qu[self.user_arm_actuators] = user_arm_q
        q[self.user_q_index] = qu
        plant.SetPositions(ctx, q)
        palm = plant.GetFrameByName("right_hand_frame", self.instances["user"])
        grip = plant.GetFrameByName("user_grip", self.instances["bag"])
        p = palm.CalcPoseInWorld(ctx).translation()
        X_BG = grip.GetFixedPoseInBodyFrame()
        plant.SetFreeBodyPose(ctx, plant.GetBodyByName("bag", self.instances["bag"]),
                              RigidTransform(p - X_BG.translation()))
        return plant.GetPositions(ctx).copy()


def _actuated_q_index(plant, instance) -> np.ndarray:
    return np.array([plant.get_joint_actuator(a).joint().position_start()
                     for a in plant.GetJointActuatorIndices(instance)])


def _positions_of(plant, instance, names) -> np.ndarray:
    idx = list(_actuated_q_index(plant, instance))
    return np.array([idx.index(plant.GetJointByName(n, instance).position_start())
                     for n in names])


def _stall_range(plant, baxter) -> tuple[float, float]:
    """Finger positions of a gripper closed on the bag's post: between 1.5 mm above fully
    closed and 4 mm beyond the post's diameter (``CLOSED_OPENING_M`` at the lower limit)."""
    lo = plant.GetJointByName("right_gripper", baxter).position_lower_limits()[0]
    stall = lo + (2 * HANDOVER_BAG_POST[0] - CLOSED_OPENING_M) / 2
    return lo + 0.0015, stall + 0.004


#: Opening between Baxter's pads with the gripper closed (the electric gripper's 16 mm).
CLOSED_OPENING_M = 0.016


def MakeHandoverStation(*, height_m: float, location, seed: int, time_step: float = 2e-3,
                        noise_scale: float = 1.0, grasp_damping: float = 0.85,
                        recording=None):
    """Builds the hand-over station.

    .. pydrake_system::

        name: handover_station
        input_ports:
        - baxter_desired_state
        - user_desired_state
        - robot_grip_command
        - user_grip_command
        output_ports:
        - plant_state
        - plant_positions
        - user_skeleton
        - user_tracked
        - user_true_skeleton
        - object_position
        - grasp_status

    Args:
        height_m: The user's body height.
        location: The user's (x, y) in front of Baxter, facing it.
        seed: Seed of the sensors' generators (``rng(seed, "user_tracker")``,
            ``rng(seed, "object_detector")``).
        time_step: Plant step (SAP).
        noise_scale: Tracker noise multiplier.
        grasp_damping: Rotational damping of a held bag (N m s / rad,
            :class:`~lfd_drake.systems.controllers.handover_grasp.GraspDamper`).
        recording: Optional :class:`~lfd_drake.systems.recording.Recording`.

    Returns:
        ``(diagram, HandoverStationHandles)``.
    """
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    plant.set_discrete_contact_approximation(
        __import__("pydrake.multibody.plant", fromlist=["_"])
        .DiscreteContactApproximation.kLagged)
    baxter = add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))
    x, y = location
    user = add_human(plant, height_m, instance_name="user", X_WB=RigidTransform(
        RollPitchYaw(0, 0, float(np.arctan2(-y, -x))), [x, y, 0.0]))
    bag = make_parser(plant).AddModels(url=HANDOVER_BAG_URL)[0]
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(),
                                    "floor", CoulombFriction(0.8, 0.6))
    bag_body = plant.GetBodyByName("bag", bag)
    pad = plant.GetFrameByName(grasp_frame_name(plant, baxter), baxter)
    palm = plant.GetFrameByName("right_hand_frame", user)
    robot_grip = plant.GetFrameByName("robot_grip", bag)
    user_grip = plant.GetFrameByName("user_grip", bag)
    cons = {
        "robot": plant.AddBallConstraint(pad.body(), pad.GetFixedPoseInBodyFrame().translation(),
                                         bag_body, robot_grip.GetFixedPoseInBodyFrame()
                                         .translation()),
        "user": plant.AddBallConstraint(palm.body(), palm.GetFixedPoseInBodyFrame()
                                        .translation(), bag_body,
                                        user_grip.GetFixedPoseInBodyFrame().translation()),
    }
    plant.Finalize()
    bag_geoms = plant.GetCollisionGeometriesForBody(bag_body)
    user_geoms = [g for b in plant.GetBodyIndices(user)
                  for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(GeometrySet(bag_geoms),
                                                    GeometrySet(user_geoms)))
    # The gripping hand: the model's hand is a flat 0.108 H slab with straight fingers (a
    # hand curled round the post is a compact fist); its contact with the gripper's
    # fingers is filtered, every other Baxter-user contact counts.
    fingers = [g for side in ("right", "left") for f in ("a", "b")
               for g in plant.GetCollisionGeometriesForBody(
                   plant.GetBodyByName(f"{side}_finger_{f}", baxter))]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(
            GeometrySet(fingers), GeometrySet(plant.GetCollisionGeometriesForBody(
                palm.body()))))

    nq, nv = plant.num_positions(), plant.num_velocities()
    demux = builder.AddNamedSystem("state_split", Demultiplexer([nq, nv]))
    builder.Connect(plant.get_state_output_port(), demux.get_input_port())
    grav = builder.AddNamedSystem("gravity_compensation", GravityCompensation(plant, bag_body))
    builder.Connect(plant.get_state_output_port(), grav.get_input_port())
    builder.Connect(grav.get_output_port(), plant.get_actuation_input_port())
    sup = builder.AddNamedSystem("grasp_supervisor", GraspSupervisor(
        plant, pad, plant.GetJointByName("right_gripper", baxter), robot_grip, user_grip, palm,
        stall_range_m=_stall_range(plant, baxter)))
    builder.Connect(plant.get_state_output_port(), sup.GetInputPort("plant_state"))
    damper = builder.AddNamedSystem("grasp_damper", GraspDamper(
        plant, bag_body, (pad.body(), palm.body()), damping=grasp_damping))
    builder.Connect(plant.get_state_output_port(), damper.GetInputPort("plant_state"))
    builder.Connect(sup.get_output_port(), damper.GetInputPort("grasp_status"))
    builder.Connect(damper.get_output_port(), plant.get_applied_spatial_force_input_port())
    errors = TrackerErrors(noise_scale=noise_scale)
    tracker = builder.AddNamedSystem("user_tracker", SkeletonTracker(
        plant, user, bag, CAMERA_P_W, errors, rng=rng(seed, "user_tracker")))
    detector = builder.AddNamedSystem("object_detector", ObjectDetector(
        plant, bag, rng=rng(seed, "object_detector")))
    builder.Connect(demux.get_output_port(0), tracker.get_input_port())
    builder.Connect(demux.get_output_port(0), detector.get_input_port())
    builder.ExportInput(plant.get_desired_state_input_port(baxter), "baxter_desired_state")
    builder.ExportInput(plant.get_desired_state_input_port(user), "user_desired_state")
    builder.ExportInput(sup.GetInputPort("robot_grip_command"), "robot_grip_command")
    builder.ExportInput(sup.GetInputPort("user_grip_command"), "user_grip_command")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(demux.get_output_port(0), "plant_positions")
    for port in ("skeleton", "tracked", "true_skeleton"):
        builder.ExportOutput(tracker.GetOutputPort(port), f"user_{port}")
    builder.ExportOutput(detector.get_output_port(), "object_position")
    builder.ExportOutput(sup.get_output_port(), "grasp_status")
    if recording is not None:
        recording.add_to_builder(builder, scene_graph, plant)
    diagram = builder.Build()
    diagram.set_name("handover_station")
    acts = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices(baxter)]
    limits = {"lower": np.array([a.joint().position_lower_limits()[0] for a in acts]),
              "upper": np.array([a.joint().position_upper_limits()[0] for a in acts]),
              "velocity": np.array([a.joint().velocity_upper_limits()[0] for a in acts]),
              "effort": np.array([a.effort_limit() for a in acts])}
    h = HandoverStationHandles(
        plant, scene_graph, {"baxter": baxter, "user": user, "bag": bag}, cons, sup, tracker,
        detector, _actuated_q_index(plant, baxter), _actuated_q_index(plant, user),
        {s: _positions_of(plant, baxter, [f"{s}_{j}" for j in BAXTER_ARM])
         for s in ("right", "left")},
        {s: int(_positions_of(plant, baxter, [f"{s}_gripper"])[0]) for s in ("right", "left")},
        _positions_of(plant, user, [f"{s}_{j}" for s in ("left", "right") for j in HUMAN_ARM]),
        limits)
    return diagram, h


def apply_grasps(diagram, handles: HandoverStationHandles, station_context, root_context
                 ) -> tuple[bool, bool]:
    """Sets the plant's two ball constraints from the supervisor's ``grasp_status``; call
    between simulation steps. Returns ``(robot_holds, user_holds)``."""
    sup_ctx = handles.supervisor.GetMyContextFromRoot(root_context)
    robot, user = (bool(v > 0.5) for v in
                   sup_ctx.get_discrete_state(0).get_value())
    plant_ctx = handles.plant.GetMyMutableContextFromRoot(root_context)
    for key, on in (("robot", robot), ("user", user)):
        cid = handles.constraints[key]
        if handles.plant.GetConstraintActiveStatus(plant_ctx, cid) != on:
            handles.plant.SetConstraintActiveStatus(plant_ctx, cid, on)
    return robot, user
