"""The container-emptying station: arm6 holding the container with a ball, F/T chain.

:func:`MakeContainerStation` builds, in the style of Drake's ``manipulation``
HardwareStation, one Diagram with the plant and its sensing/actuation chain::

    plant.reaction_forces ──► ForceTorqueSensor (noise, box vibration, dropouts)
      ──► MassCompensation (removes the box's own gravity wrench)
      ──► ButterworthLowPass ──► output ``wrench``
    input ``joint_velocity_command`` ──► JointVelocityIntegrator (q_ref += omega dt)
      ──► plant PD desired state, with GravityFeedforward on the actuation port.

A teacher or a learned policy closes the loop from ``wrench`` (and, for a teacher who
sees the ball, ``plant_state``) to ``joint_velocity_command``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from lfd_drake.paths import MODELS_PACKAGE
from lfd_drake.systems.models import add_model, make_parser
from lfd_drake.systems.sensors.force_torque import ForceTorqueSensor
from lfd_drake.systems.signals.feedforward import GravityFeedforward
from lfd_drake.systems.signals.integrators import JointVelocityIntegrator
from lfd_drake.systems.signals.lowpass import ButterworthLowPass
from lfd_drake.systems.signals.mass_compensation import MassCompensation

__all__ = ["ARM6_JOINTS", "ARM6_POSTURE", "BOXES", "BOX_COM", "BOX_MASS", "STANDOFF",
           "ContainerStation", "MakeContainerStation"]

#: Arm posture with the flange pointing up, holding the box level on top of it (rad).
ARM6_POSTURE = (0.0, -1.5708, 1.5708, -1.5708, 1.5708, 0.0)
#: Joint names of ``arm6`` in order.
ARM6_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
#: Box mass and centre of mass in the sensor (mount) frame, as the controller knows them.
BOX_MASS = 0.5
BOX_COM = (0.0, -0.002064978, 0.020110132)
#: Height of the F/T standoff between the flange and the container (m).
STANDOFF = 0.04
#: The boxes the station can hold: ``container`` (the paper's) and ``container_sill`` (the
#: same box with a sill in front of the hole, ``models/gen_container_aliased.py``; same mass
#: properties, so :data:`BOX_MASS` and :data:`BOX_COM` hold for both).
BOXES = ("container", "container_sill")


@dataclass
class ContainerStation:
    """Named parts of the station (handles into the Diagram)."""

    plant: object
    scene_graph: object
    arm: object
    box: object
    ball_instance: object
    ball: object
    mount: object
    weld: object
    joints: list
    sensor: ForceTorqueSensor
    mass_compensation: MassCompensation
    lowpass: ButterworthLowPass
    integrator: JointVelocityIntegrator
    gravity_feedforward: GravityFeedforward


def MakeContainerStation(rng: np.random.Generator, *, time_step: float = 1e-3,
                         sensor_period: float = 1e-3, noise_torque: float = 2e-3,
                         noise_force: float = 0.05, vibration_gain: float = 0.02,
                         dropout_prob: float = 0.0, start_s: float = 0.0,
                         cutoff_hz: float = 5.0, filter_order: int = 2, recording=None,
                         box: str = "container"):
    """The container scene with its F/T chain as one Diagram.

    .. pydrake_system::

        name: container_station
        input_ports:
        - joint_velocity_command
        output_ports:
        - wrench
        - wrench_dropout
        - raw_wrench
        - plant_state
        - arm_state

    ``wrench`` is the filtered, mass-compensated reading (all-NaN while missing);
    ``raw_wrench`` the sensor's own reading. The arm starts at :data:`ARM6_POSTURE`, the
    ball at the plant's default pose (set it in the Context before simulating).

    Args:
        rng: The F/T sensor's own generator (vibration direction, noise and dropouts; e.g.
            ``lfd_drake.seeds.rng(seed, "ft_sensor")``). Systems added outside the station
            get generators of their own.
        time_step: Plant step (SAP, point contact).
        sensor_period: F/T sample, filter and integration period (s).
        noise_torque, noise_force, vibration_gain, dropout_prob: Sensor model
            (:class:`~lfd_drake.systems.sensors.force_torque.ForceTorqueSensor`).
        start_s: The F/T stream starts at this time (s).
        cutoff_hz, filter_order: Butterworth low-pass.
        recording: Optional :class:`lfd_drake.systems.recording.Recording`.
        box: One of :data:`BOXES`.

    Returns:
        ``(diagram, ContainerStation)``.

    Raises:
        ValueError: ``box`` is not one of :data:`BOXES`.
    """
    if box not in BOXES:
        raise ValueError(f"box must be one of {BOXES}, got {box!r}")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    arm = add_model(plant, "arm6")
    flange = plant.GetFrameByName("flange", arm)
    if box == "container":
        box = add_model(plant, "container", parent_frame=flange,
                        X_PB=RigidTransform([0, 0, STANDOFF]))
    else:
        (box,) = make_parser(plant).AddModels(url=f"package://{MODELS_PACKAGE}/{box}/{box}.sdf")
        plant.WeldFrames(flange, plant.GetBodyByName("container", box).body_frame(),
                         RigidTransform([0, 0, STANDOFF]))
    ball_inst = add_model(plant, "ball")
    joints = [plant.GetJointByName(n, arm) for n in ARM6_JOINTS]
    for j, q in zip(joints, ARM6_POSTURE, strict=True):
        j.set_default_positions([q])
    plant.Finalize()
    weld = plant.GetJointByName("flange_welds_to_container", box)
    mount = plant.GetFrameByName("mount", box)
    ball = plant.GetBodyByName("ball", ball_inst)
    arm_state = plant.get_state_output_port(arm)

    h = sensor_period
    sensor = builder.AddNamedSystem("ft_sensor", ForceTorqueSensor(
        plant, weld, arm, h, rng, noise_torque=noise_torque, noise_force=noise_force,
        vibration_gain=vibration_gain, dropout_prob=dropout_prob, start_s=start_s))
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.get_input_port(0))
    builder.Connect(arm_state, sensor.get_input_port(1))
    comp = builder.AddNamedSystem("mass_compensation", MassCompensation(
        plant, arm, mount, BOX_MASS, BOX_COM))
    builder.Connect(sensor.get_output_port(), comp.get_input_port(0))
    builder.Connect(arm_state, comp.get_input_port(1))
    lowpass = builder.AddNamedSystem("lowpass", ButterworthLowPass(
        6, cutoff_hz, h, filter_order))
    builder.Connect(comp.get_output_port(), lowpass.get_input_port(0))
    lo = np.array([j.position_lower_limits()[0] for j in joints])
    hi = np.array([j.position_upper_limits()[0] for j in joints])
    integ = builder.AddNamedSystem("velocity_integrator", JointVelocityIntegrator(
        ARM6_POSTURE, h, lo, hi))
    builder.Connect(integ.get_output_port(), plant.get_desired_state_input_port(arm))
    grav = builder.AddNamedSystem("gravity_feedforward", GravityFeedforward(
        plant, arm, ball, period=time_step))
    builder.Connect(arm_state, grav.get_input_port(0))
    builder.Connect(grav.get_output_port(), plant.get_actuation_input_port())

    builder.ExportInput(integ.get_input_port(0), "joint_velocity_command")
    builder.ExportOutput(lowpass.get_output_port(0), "wrench")
    builder.ExportOutput(lowpass.get_output_port(1), "wrench_dropout")
    builder.ExportOutput(sensor.get_output_port(), "raw_wrench")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(arm_state, "arm_state")
    if recording is not None:
        recording.add_to_builder(builder, scene_graph, plant=plant, contact=True)
    diagram = builder.Build()
    diagram.set_name("container_station")
    return diagram, ContainerStation(
        plant=plant, scene_graph=scene_graph, arm=arm, box=box, ball_instance=ball_inst,
        ball=ball, mount=mount, weld=weld, joints=joints, sensor=sensor,
        mass_compensation=comp, lowpass=lowpass, integrator=integ,
        gravity_feedforward=grav)
