"""The robot side of the tutoring scene: Baxter reproducing a learned stacking movement.

:func:`MakeReproductionStation` builds, in the style of Drake's ``manipulation``
HardwareStation, one Diagram with the MultibodyPlant (SAP, point contact) holding

* ``baxter_head_tilt`` (Baxter with a pan-tilt head) at the origin facing +x, its base
  0.93 m above the floor; joint-level PD on every actuator (desired state exported as
  ``baxter_desired_state``) with gravity feed-forward on the actuation input;
* the scene of :func:`add_reproduction_scene`: the ``tutoring_table`` (top 0.90 m) between
  robot and tutor, the free ``red_block`` and ``green_block`` at a placement, and the
  optional static yellow ``obstacle``;
* grasp constraints: for each hand and block, four weld constraints (one per quarter turn
  of the cube about its vertical axis) between the hand's grasp frame and the block's
  centre, all inactive at the start. A controller never switches them: the episode loop
  switches one on only while the closed gripper's fingers touch that block
  (:func:`grasp_contact`), and off when the gripper opens (the measured ``X_PB`` of the
  grasp is snapped to the nearest of the four quarter-turn welds).

Grasp frame: the hand's ``{side}_pad_frame`` (centre between the finger pads) when the
model has it, else ``{side}_gripper_frame``; a block held at the grasp has its centre
there, its z axis opposite the frame's z (the gripper points down).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from lfd_drake.systems.models import add_model

__all__ = ["ARM_JOINTS", "BLOCKS", "BLOCK_HALF", "BlockPoses", "HOME_POSTURE",
           "MakeReproductionStation", "ReproductionStation", "TABLE_TOP_Z", "TABLE_X",
           "TutorCommands", "add_reproduction_scene", "deactivate_welds", "grasp_contact",
           "grasp_frame_name", "home_positions", "nearest_weld", "HYDROELASTIC_MODELS",
           "BLOCK_MODELS", "use_hydroelastic_blocks"]

#: The two blocks of the scene (the stick of part 1 is not part of this scene).
BLOCKS = ("red_block", "green_block")
#: Arm joints in order (prefix ``right_`` / ``left_``).
ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
#: Home posture of the right arm (the left mirrors s0, e0, w0, w2): the grasp frame
#: pointing down 0.20 m above the table at (0.6, -+0.3), its x axis pointing back to the
#: robot (yaw pi), which leaves the wrist roll w2 mid-range (found by inverse kinematics;
#: with yaw 0 w2 sits at 2.91 of its 3.06 rad limit and a grasp turned by +0.3 rad is
#: out of reach of differential IK).
HOME_POSTURE = (0.4055, -1.2933, 0.3803, 1.8293, -0.1036, 1.0729, 0.0377)
#: Table centre x (m; the table is 0.80 deep, 1.20 wide; part 1's TABLE_CENTRE_XY) and
#: the top's height.
TABLE_X = 0.90
TABLE_TOP_Z = 0.90
TABLE_DEPTH, TABLE_WIDTH = 0.80, 1.20
#: Half side of a block (m).
BLOCK_HALF = 0.025
#: The obstacle: footprint half side and height (m).
OBSTACLE_HALF, OBSTACLE_HEIGHT = 0.075, 0.20
_MIRROR = {"s0", "e0", "w0", "w2"}
#: Block name -> model name (part 1's corner-sphere blocks; :data:`HYDROELASTIC_MODELS`
#: the plain cubes for the hydroelastic variant).
BLOCK_MODELS = {"red_block": "tutoring_block_red", "green_block": "tutoring_block_green"}
HYDROELASTIC_MODELS = {"red_block": "block_red", "green_block": "block_green"}


def grasp_frame_name(plant, robot, side: str) -> str:
    """``{side}_pad_frame`` when the model has it, else ``{side}_gripper_frame``."""
    name = f"{side}_pad_frame"
    return name if plant.HasFrameNamed(name, robot) else f"{side}_gripper_frame"


def add_reproduction_scene(plant, placement: dict, obstacle_xy=None,
                           hydroelastic: bool = False) -> dict:
    """The tutoring scene of part 1 (:func:`~lfd_drake.systems.stations.tutoring.
    add_tutoring_scene`: the same table at the same place, the same corner-sphere blocks)
    without the stick, with the blocks resting at ``placement`` and the optional obstacle.

    Args:
        plant: Not finalized.
        placement: Block name -> ``[x, y, yaw]`` on the table top.
        obstacle_xy: ``[x, y]`` of the obstacle's footprint centre, or None.
        hydroelastic: Use the plain ``block_red`` / ``block_green`` cubes instead (made
            compliant hydroelastic by :func:`use_hydroelastic_blocks` after Finalize).

    Returns:
        Name -> model instance (``table``, the blocks, ``obstacle`` if placed).
    """
    from lfd_drake.partners.tutor import Placement
    from lfd_drake.systems.stations.tutoring import add_tutoring_scene

    pl = Placement(poses={n: [float(v) for v in placement[n]] for n in BLOCKS},
                   obstacle=None if obstacle_xy is None else [float(v) for v in obstacle_xy])
    return add_tutoring_scene(plant, pl, objects=BLOCKS,
                              models=HYDROELASTIC_MODELS if hydroelastic else None)


@dataclass
class ReproductionStation:
    """Named parts of the station (handles into the Diagram).

    Attributes:
        welds: ``(side, block, k)`` -> constraint id of the weld at quarter turn ``k``.
        X_PB: ``k`` -> pose of the block in the grasp frame of that weld.
    """

    plant: object
    scene_graph: object
    robot: object
    instances: dict
    bodies: dict
    grasp_frames: dict
    welds: dict
    X_PB: dict
    finger_bodies: dict
    gravity_feedforward: object
    extras: dict = field(default_factory=dict)


def use_hydroelastic_blocks(plant, scene_graph, instances: dict,
                            modulus: float = 1e7) -> None:
    """Compliant hydroelastic blocks on a rigid hydroelastic table and obstacle.

    Measured here (Drake 1.51, SAP): with point contact a 5 cm cube released on another
    sinks through it (the box-box point pair of two aligned faces gives no usable
    contact), so a stacked block would end on the table; with these hydroelastic
    properties it rests 0.05 m above the lower one within 0.01 mm. Friction coefficients of
    the model files are kept. The robot's fingers stay point contact (a held block is
    welded).
    """
    from pydrake.geometry import (
        AddCompliantHydroelasticProperties,
        AddRigidHydroelasticProperties,
        ProximityProperties,
        RoleAssign,
    )

    inspector = scene_graph.model_inspector()
    for key, inst in instances.items():
        compliant = key in BLOCKS
        if not (compliant or key in ("table", "obstacle")):
            continue
        for body in plant.GetBodyIndices(inst):
            for gid in plant.GetCollisionGeometriesForBody(plant.get_body(body)):
                props = ProximityProperties(inspector.GetProximityProperties(gid))
                if compliant:
                    AddCompliantHydroelasticProperties(0.05, modulus, props)
                else:
                    AddRigidHydroelasticProperties(0.05, props)
                scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


def home_positions(plant, robot) -> dict[str, float]:
    """Joint name -> home angle of both arms (:data:`HOME_POSTURE`, left mirrored)."""
    out = {}
    for side in ("right", "left"):
        for j, q in zip(ARM_JOINTS, HOME_POSTURE, strict=True):
            out[f"{side}_{j}"] = -q if (side == "left" and j in _MIRROR) else q
    return out


def MakeReproductionStation(placement: dict, *, obstacle_xy=None, time_step: float = 2e-3,
                            robot_model: str = "baxter_head_tilt", gravity_period: float = 0.01,
                            hydroelastic: bool = False, recording=None):
    """The reproduction scene as one Diagram (``hydroelastic``: see
    :func:`add_reproduction_scene`).

    .. pydrake_system::

        name: tutoring_reproduction_station
        input_ports:
        - baxter_desired_state
        output_ports:
        - plant_state
        - baxter_state
        - contact_results

    Returns:
        ``(diagram, ReproductionStation)``.
    """
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    robot = add_model(plant, robot_model, X_PB=RigidTransform([0.0, 0.0, 0.93]))
    inst = add_reproduction_scene(plant, placement, obstacle_xy, hydroelastic)
    inst["robot"] = robot
    for name, q in home_positions(plant, robot).items():
        plant.GetJointByName(name, robot).set_default_positions([q])
    models = HYDROELASTIC_MODELS if hydroelastic else BLOCK_MODELS
    bodies = {b: plant.GetBodyByName(models[b], inst[b]) for b in BLOCKS}
    frames, welds, X_PB, fingers = {}, {}, {}, {}
    for k in range(4):
        X_PB[k] = RigidTransform(RotationMatrix.MakeXRotation(np.pi)
                                 @ RotationMatrix.MakeZRotation(-k * np.pi / 2))
    for side in ("right", "left"):
        frame = plant.GetFrameByName(grasp_frame_name(plant, robot, side), robot)
        frames[side] = frame
        fingers[side] = [plant.GetBodyByName(f"{side}_finger_{f}", robot) for f in "ab"]
        for b in BLOCKS:
            for k in range(4):
                welds[(side, b, k)] = plant.AddWeldConstraint(
                    frame.body(), frame.GetFixedPoseInBodyFrame() @ X_PB[k], bodies[b],
                    RigidTransform())
    plant.Finalize()
    if hydroelastic:
        use_hydroelastic_blocks(plant, scene_graph, inst)
    grav = builder.AddNamedSystem("gravity_compensation", GravityCompensation(
        plant, robot, period=gravity_period))
    builder.Connect(plant.get_state_output_port(robot), grav.get_input_port(0))
    builder.Connect(grav.get_output_port(), plant.get_actuation_input_port())
    builder.ExportInput(plant.get_desired_state_input_port(robot), "baxter_desired_state")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(plant.get_state_output_port(robot), "baxter_state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    if recording is not None:
        recording.add_to_builder(builder, scene_graph, plant=plant, contact=False)
    diagram = builder.Build()
    diagram.set_name("tutoring_reproduction_station")
    return diagram, ReproductionStation(
        plant=plant, scene_graph=scene_graph, robot=robot, instances=inst, bodies=bodies,
        grasp_frames=frames, welds=welds, X_PB=X_PB, finger_bodies=fingers,
        gravity_feedforward=grav)


def deactivate_welds(station: ReproductionStation, plant_context) -> None:
    """All grasp welds off (call once on a fresh Context: constraints start active)."""
    for cid in station.welds.values():
        station.plant.SetConstraintActiveStatus(plant_context, cid, False)


def grasp_contact(station: ReproductionStation, contact_results, side: str, block: str) -> int:
    """Number of fingers of ``side`` (0..2) in contact with ``block``."""
    plant = station.plant
    b = station.bodies[block].index()
    fingers = {f.index() for f in station.finger_bodies[side]}
    touching = set()
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        pair = {info.bodyA_index(), info.bodyB_index()}
        if b in pair:
            other = (pair - {b}).pop() if len(pair) == 2 else None
            if other in fingers:
                touching.add(other)
    del plant
    return len(touching)


def nearest_weld(station: ReproductionStation, plant_context, side: str, block: str) -> int:
    """Quarter turn ``k`` whose weld pose is nearest the measured block-in-grasp-frame pose."""
    plant = station.plant
    X_WP = station.grasp_frames[side].CalcPoseInWorld(plant_context)
    X_WB = plant.EvalBodyPoseInWorld(plant_context, station.bodies[block])
    R = (X_WP.inverse() @ X_WB).rotation()
    errs = [np.linalg.norm((station.X_PB[k].rotation().inverse() @ R).matrix() - np.eye(3))
            for k in range(4)]
    return int(np.argmin(errs))


class GravityCompensation(LeafSystem):
    """Feed-forward ``u = -tau_g(q)`` on the robot's actuated joints, refreshed every
    ``period`` (held in the Context between refreshes). Unlike
    :class:`~lfd_drake.systems.signals.feedforward.GravityFeedforward` it accepts models
    with unactuated (mimic) joints: ``q`` is the instance's full position vector.

    .. pydrake_system::

        name: GravityCompensation
        input_ports:
        - robot_state
        output_ports:
        - actuation
    """

    def __init__(self, plant, robot, period: float = 0.01):
        LeafSystem.__init__(self)
        self._plant, self._robot = plant, robot
        self._ctx = plant.CreateDefaultContext()
        self._v_idx = np.array([plant.get_joint_actuator(i).joint().velocity_start()
                                for i in plant.GetJointActuatorIndices(robot)])
        self._nq = plant.num_positions(robot)
        self._x = self.DeclareVectorInputPort("robot_state",
                                              self._nq + plant.num_velocities(robot))
        self._u = self.DeclareDiscreteState(np.zeros(plant.num_actuators()))
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("actuation", plant.num_actuators(), self._calc,
                                     {self.xd_ticket()})

    def _update(self, context, discrete_state):
        self._plant.SetPositions(self._ctx, self._robot,
                                 np.asarray(self._x.Eval(context))[:self._nq])
        tau = self._plant.CalcGravityGeneralizedForces(self._ctx)
        u = np.zeros(self._plant.num_actuators())
        u[:len(self._v_idx)] = -tau[self._v_idx]
        discrete_state.get_mutable_vector(self._u).SetFromVector(u)

    def _calc(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._u).get_value())


class BlockPoses(LeafSystem):
    """Ground-truth ``(x, y, z, yaw)`` of the blocks from the plant state (the frozen
    object memory of the reproduction: the robot cannot see the blocks while it
    manipulates them, so it works on the poses it had memorised; here they are exact).

    .. pydrake_system::

        name: BlockPoses
        input_ports:
        - plant_state
        output_ports:
        - object_poses
    """

    def __init__(self, plant, bodies: dict, names=BLOCKS):
        LeafSystem.__init__(self)
        self._plant, self._bodies, self._names = plant, bodies, tuple(names)
        self._ctx = plant.CreateDefaultContext()
        self._x = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self.DeclareVectorOutputPort("object_poses", 4 * len(self._names), self._calc)

    def poses(self, x) -> np.ndarray:
        self._plant.SetPositionsAndVelocities(self._ctx, x)
        out = []
        for n in self._names:
            X = self._plant.EvalBodyPoseInWorld(self._ctx, self._bodies[n])
            R = X.rotation().matrix()
            out += [*X.translation(), float(np.arctan2(R[1, 0], R[0, 0]))]
        return np.array(out)

    def _calc(self, context, output):
        output.SetFromVector(self.poses(self._x.Eval(context)))


class TutorCommands(LeafSystem):
    """The tutor's command postures during a reproduction (posture codes of part 1's
    recogniser: 0 none, 1 right_up, 2 left_up, 3 both_up).

    The tutor raises ``command`` (1 one hand, 3 both hands) at ``command_s`` for
    ``hold_s``. When the robot then looks at the tutor (``gaze_at_tutor`` input: it asks
    whether to try a movement it predicts too difficult), the tutor answers after
    ``delay_s`` with ``decision`` (2 left_up = try anyway, 1 right_up = refrain) held for
    ``hold_s``. State (ask time, answered flag) in the Context.

    .. pydrake_system::

        name: TutorCommands
        input_ports:
        - gaze_at_tutor
        output_ports:
        - posture
    """

    def __init__(self, command: int, decision: int = 2, command_s: float = 0.3,
                 hold_s: float = 0.8, delay_s: float = 0.8, period: float = 0.01):
        LeafSystem.__init__(self)
        if command not in (1, 3) or decision not in (1, 2):
            raise ValueError(f"command must be 1 or 3 and decision 1 or 2, got {command}, "
                             f"{decision}")
        self._cmd, self._dec = int(command), int(decision)
        self._t_cmd, self._hold, self._delay = float(command_s), float(hold_s), float(delay_s)
        self._gaze = self.DeclareVectorInputPort("gaze_at_tutor", 1)
        self._xd = self.DeclareDiscreteState(np.array([-1.0]))  # time the robot asked
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("posture", 1, self._calc,
                                     {self.xd_ticket(), self.time_ticket()})

    def _update(self, context, discrete_state):
        t_ask = context.get_discrete_state(self._xd).GetAtIndex(0)
        if t_ask < 0 and self._gaze.Eval(context)[0] > 0.5:
            discrete_state.get_mutable_vector(self._xd).SetAtIndex(0, context.get_time())

    def _calc(self, context, output):
        t = context.get_time()
        t_ask = context.get_discrete_state(self._xd).GetAtIndex(0)
        code = 0.0
        if self._t_cmd <= t < self._t_cmd + self._hold:
            code = float(self._cmd)
        elif t_ask >= 0 and t_ask + self._delay <= t < t_ask + self._delay + self._hold:
            code = float(self._dec)
        output.SetAtIndex(0, code)
