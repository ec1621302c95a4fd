"""The lifting station: the ``lift_rig`` + ``beam`` plant with its inner velocity loop,
and the wrist sensor wired to it (:func:`add_lift_station`), as the scenario, the tests and
a user build the same scene.

* :func:`build_lift_plant` -- MultibodyPlant (SAP) with the ``lift_rig`` (vertical gripper
  on the prismatic joint ``lift_z``), the ``beam`` welded to the gripper by its
  ``end_robot`` frame, the partner's hand/forearm as a 4.5 cm solid sphere welded at
  ``end_human`` and, for teleoperation, a 1-DOF haptic device (a 2 kg slider -- handle plus
  the operator's hand -- on a horizontal prismatic joint, so gravity-free like a real
  gravity-compensated device).
* Inner velocity loop: the plant's own joint PD on ``lift_z`` with *finite* gains
  (``Kp = 1500 N/m``, ``Kd = 300 N s/m``) acting on the desired state ``[x_ref, xd*]``, where
  ``x_ref`` is the integral of ``xd*`` kept within ``±x_ref_window`` of the measured height;
  plus a feed-forward of the robot's nominal load (gripper + half the beam). The closed loop
  is a PI velocity controller of ~67 rad/s bandwidth: the robot yields ~3 mm/s per newton of
  unexpected force at high frequency instead of being infinitely stiff.
* :func:`add_lift_station` -- the plant plus a
  :class:`~lfd_drake.systems.sensors.wrist_force.WristSensor` (``wrist_sensor``) connected
  to its rig state, reaction forces and rig acceleration; returns :class:`LiftStation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.geometry import Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import PdControllerGains, PrismaticJoint, SpatialInertia
from pydrake.systems.primitives import ConstantVectorSource

from lfd_drake.systems.models import add_model
from lfd_drake.systems.sensors.wrist_force import GRAVITY, WristSensor

__all__ = ["GRAVITY", "INNER_KP", "INNER_KD", "DEVICE_MASS", "LiftPlant", "LiftStation",
           "build_lift_plant", "add_lift_station"]

#: Inner velocity loop gains on ``lift_z`` (N/m, N s/m).
INNER_KP, INNER_KD = 1500.0, 300.0
#: Haptic handle plus the operator's hand and forearm on it (kg); with the 0.3 force scale the
#: sampled coupling gain 0.3 x (object + partner hand mass) / DEVICE_MASS stays below 1.
DEVICE_MASS = 2.0


@dataclass
class LiftPlant:
    """Named parts of the lifting plant (:func:`build_lift_plant`).

    Attributes:
        plant, scene_graph: The finalized MultibodyPlant and its SceneGraph.
        rig: ``lift_rig`` model instance (joint ``lift_z``).
        beam: ``beam`` model instance.
        hand: The partner's hand body (``partner_hand``).
        weld: Joint index of the beam weld (its reaction force is the wrist force).
        device: ``haptic_device`` instance (teleoperation) or ``None``.
        load_ff: Load feed-forward force (N).
        beam_mass: Beam mass (kg).
        partner_instance: Model instance of the partner's hand.
        load_feedforward: The ``load_feedforward`` source system.
    """

    plant: Any
    scene_graph: Any
    rig: Any
    beam: Any
    hand: Any
    weld: Any
    device: Any
    load_ff: float
    beam_mass: float
    partner_instance: Any
    load_feedforward: Any

    @property
    def rig_state(self):
        """The plant's ``lift_z`` state output port ``[x, xd]``."""
        return self.plant.get_state_output_port(self.rig)


@dataclass
class LiftStation(LiftPlant):
    """:class:`LiftPlant` plus the wired wrist sensor (:func:`add_lift_station`).

    Attributes:
        sensor: The :class:`~lfd_drake.systems.sensors.wrist_force.WristSensor`
            (``wrist_sensor``; output ports ``measurement``, ``position``, ``velocity``,
            ``wrist_force``).
    """

    sensor: Any = None


def build_lift_plant(builder, time_step: float = 5e-3, hand_mass: float = 1.0,
                     x0: float = 0.8, teleop: bool = False, sampled_outputs: bool = True):
    """Adds the lifting plant to ``builder`` and finalizes it.

    Args:
        builder: DiagramBuilder.
        time_step: Plant step (SAP; the joint PD is implicit in the SAP solve, so the
            inner loop is stable at the 5 ms control period).
        hand_mass: Partner hand/forearm point mass at ``end_human`` (kg).
        x0: Initial gripper height (m).
        teleop: Add the haptic device (instance ``haptic_device``, joint ``device_x``).
        sampled_outputs: ``False`` makes reaction forces direct (for unit tests).

    Returns:
        :class:`LiftPlant` (named handles of the plant's parts).
    """
    if not hand_mass > 0:
        raise ValueError(f"hand_mass must be > 0, got {hand_mass}")
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    if not sampled_outputs:
        plant.SetUseSampledOutputPorts(False)
    rig = add_model(plant, "lift_rig")
    plant.GetJointByName("lift_z", rig).set_default_positions([x0])
    grip = plant.GetFrameByName("grip_frame", rig)
    beam = add_model(plant, "beam", parent_frame=grip, X_PB=RigidTransform([0.6, 0.0, 0.0]))
    partner = plant.AddModelInstance("partner")
    hand = plant.AddRigidBody("partner_hand", partner,
                              SpatialInertia.SolidSphereWithMass(hand_mass, 0.045))
    plant.WeldFrames(plant.GetFrameByName("end_human", beam), hand.body_frame(),
                     RigidTransform())
    plant.RegisterVisualGeometry(hand, RigidTransform(), Sphere(0.045), "hand_visual",
                                 np.array([0.87, 0.72, 0.6, 1.0]))
    device = None
    if teleop:
        device = plant.AddModelInstance("haptic_device")
        slider = plant.AddRigidBody("device_handle", device, SpatialInertia.SolidSphereWithMass(
            DEVICE_MASS, 0.03))
        plant.AddJoint(PrismaticJoint("device_x", plant.world_frame(), slider.body_frame(),
                                      [1.0, 0.0, 0.0]))
        plant.RegisterVisualGeometry(slider, RigidTransform(), Sphere(0.03), "device_visual",
                                     np.array([0.2, 0.2, 0.8, 1.0]))
    from pydrake.multibody.tree import JointActuatorIndex

    for i in range(plant.num_actuators()):  # (GetJointActuatorIndices is empty pre-Finalize)
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() == rig:
            actuator.set_controller_gains(PdControllerGains(p=INNER_KP, d=INNER_KD))
    plant.Finalize()
    # No contact is part of the task: filter the beam/hand against the rig.
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

    ids = lambda inst: [g for b in plant.GetBodyIndices(inst)  # noqa: E731
                        for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeBetween(
        GeometrySet(ids(rig)), GeometrySet(ids(beam) + ids(partner))))
    weld = None
    beam_body = plant.GetBodyByName("beam", beam)
    for j in plant.GetJointIndices(beam):
        joint = plant.get_joint(j)
        if joint.child_body().index() == beam_body.index():
            weld = j
    if weld is None:
        raise RuntimeError("the beam weld joint was not found")
    beam_mass = beam_body.default_mass()
    grip_mass = plant.GetBodyByName("gripper", rig).default_mass()
    load_ff = (grip_mass + 0.5 * beam_mass) * GRAVITY
    ff = builder.AddNamedSystem("load_feedforward", ConstantVectorSource([load_ff]))
    builder.Connect(ff.get_output_port(), plant.get_actuation_input_port(rig))
    return LiftPlant(plant=plant, scene_graph=scene_graph, rig=rig, beam=beam, hand=hand,
                     weld=weld, device=device, load_ff=load_ff, beam_mass=beam_mass,
                     partner_instance=partner, load_feedforward=ff)


def add_lift_station(builder, *, rng: np.random.Generator, time_step: float = 5e-3,
                     period: float = 0.005, hand_mass: float = 1.0, x0: float = 0.8,
                     teleop: bool = False, sampled_outputs: bool = True,
                     force_noise: float = 0.3, compensate_inertia: bool = False,
                     dropouts=()) -> LiftStation:
    """Adds the lifting plant and the wired wrist sensor (named ``wrist_sensor``).

    Args:
        builder: DiagramBuilder.
        rng: The wrist sensor's own generator (e.g. ``lfd_drake.seeds.rng(seed,
            "wrist_sensor")``); give every other system of the diagram its own.
        time_step, hand_mass, x0, teleop, sampled_outputs: As in :func:`build_lift_plant`.
        period: Sensor sampling period (s).
        force_noise, compensate_inertia, dropouts: As in
            :class:`~lfd_drake.systems.sensors.wrist_force.WristSensor`.

    Returns:
        :class:`LiftStation`; call ``station.sensor.set_initial_measurement`` on the
        sensor's context before simulating.
    """
    h = build_lift_plant(builder, time_step, hand_mass=hand_mass, x0=x0, teleop=teleop,
                         sampled_outputs=sampled_outputs)
    plant = h.plant
    sensor = builder.AddNamedSystem("wrist_sensor", WristSensor(
        h.weld, h.beam_mass, rng, period=period, force_noise=force_noise,
        compensate_inertia=compensate_inertia, dropouts=dropouts))
    builder.Connect(h.rig_state, sensor.GetInputPort("rig_state"))
    builder.Connect(plant.get_reaction_forces_output_port(),
                    sensor.GetInputPort("reaction_forces"))
    builder.Connect(plant.get_generalized_acceleration_output_port(h.rig),
                    sensor.GetInputPort("rig_acceleration"))
    return LiftStation(**vars(h), sensor=sensor)
