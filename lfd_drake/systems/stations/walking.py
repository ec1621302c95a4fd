"""The walking-guidance station: the NAO-like biped on flat ground, its sensors, a person.

:func:`MakeWalkingStation` builds one Diagram::

    input ``behaviour_parameters`` ──► WalkingController (footsteps, ZmpPlanner, leg IK)
      ──► plant joint PD desired state (SAP, 1 ms, point contact at 8 corner spheres)
    plant ──► JointEncoders, NoisyAccelerometer, FootPressureSensors
      ──► StabilityEstimator (C_P, C_M, C_G) ──► output ``stability_parameters``
    GuidanceForce (the person) ──► plant applied spatial forces at the hands

All sensors sample at ``sensor_period`` (100 Hz) with their own generators, derived from the
station seed by name (``lfd_drake.seeds.rng(seed, "encoders")``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import HalfSpace
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from lfd_drake.models.gen_nao_like import JOINT_NAMES, LOWER_ARM
from lfd_drake.partners.guidance import GuidanceEpisode
from lfd_drake.seeds import rng as make_rng
from lfd_drake.systems.controllers.walking import WalkingController
from lfd_drake.systems.controllers.walking_gait import GaitParams, SensorNoise, standing_posture
from lfd_drake.systems.models import add_model
from lfd_drake.systems.partners.guidance import GuidanceForce
from lfd_drake.systems.sensors.accelerometer import NoisyAccelerometer
from lfd_drake.systems.sensors.encoders import JointEncoders
from lfd_drake.systems.sensors.foot_pressure import FootPressureSensors
from lfd_drake.systems.sensors.stability import StabilityEstimator

__all__ = ["FSR_FRAMES", "SensorNoise", "WalkingStation", "MakeWalkingStation",
           "set_initial_state", "torso_height"]

#: Pressure-sensor frames in the order of the ``pressures`` output (collision order).
FSR_FRAMES = tuple(f"{s}fsr_{c}" for s in ("l_", "r_") for c in ("fl", "fr", "rl", "rr"))


@dataclass
class WalkingStation:
    """Named parts of the station."""

    plant: object
    scene_graph: object
    robot: object
    controller: WalkingController
    encoders: JointEncoders
    accelerometer: NoisyAccelerometer
    pressure: FootPressureSensors
    stability: StabilityEstimator
    partner: GuidanceForce
    params: GaitParams
    mass: float


def _com_offset(plant, robot, params: GaitParams, stand_up: float) -> np.ndarray:
    ctx = plant.CreateDefaultContext()
    torso = plant.GetBodyByName("torso", robot)
    X = RigidTransform([0.0, 0.0, params.hip_height(stand_up)])
    plant.SetFreeBodyPose(ctx, torso, X)
    for n, v in zip(JOINT_NAMES, standing_posture(params, stand_up), strict=True):
        plant.GetJointByName(n, robot).set_angle(ctx, float(v))
    return plant.CalcCenterOfMassPositionInWorld(ctx, [robot]) - X.translation()


def MakeWalkingStation(seed: int, *, mode: str = "walk", params: GaitParams | None = None,
                       episode: GuidanceEpisode | None = None, time_step: float = 1e-3,
                       sensor_period: float = 0.01, noise: SensorNoise | None = None,
                       initial_stand_up: float = 1.0, start_delay: float = 0.6,
                       recording=None):
    """The walking-guidance scene as one Diagram.

    .. pydrake_system::

        name: walking_station
        input_ports:
        - behaviour_parameters
        output_ports:
        - joint_angles
        - pressures
        - specific_force
        - stability_parameters
        - stability_fault
        - sensor_dropout
        - guidance_truth
        - behaviour_applied
        - gait_phase
        - com_reference
        - plant_state

    Args:
        seed: Seed of the station's sensor generators (named keys).
        mode: Walking-controller mode, ``"walk"`` or ``"stand"``.
        params: Gait parameters (default :class:`GaitParams`).
        episode: The person's guidance, or None.
        time_step: Plant step (s), SAP.
        sensor_period: Sensor sample period (s).
        noise: Sensor noise model.
        initial_stand_up: Initial hip height fraction (0 crouch .. 1 standing).
        start_delay: Standing time before the first step (walk mode).
        recording: Optional :class:`lfd_drake.systems.recording.Recording`.

    Returns:
        ``(diagram, WalkingStation)``; call :func:`set_initial_state` on a new Context.
    """
    p = params or GaitParams()
    nz = noise or SensorNoise()
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=time_step, discrete_contact_approximation="sap"), builder)
    robot = add_model(plant, "nao_like")
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(),
                                    "ground", CoulombFriction(1.0, 0.9))
    plant.Finalize()
    off = _com_offset(plant, robot, p, initial_stand_up)
    ctrl = builder.AddNamedSystem("walking_controller", WalkingController(
        p, mode, com_offset=off, start_delay=start_delay, initial_stand_up=initial_stand_up))
    builder.Connect(ctrl.get_output_port(0), plant.get_desired_state_input_port(robot))
    builder.ExportInput(ctrl.get_input_port(0), "behaviour_parameters")
    zero = builder.AddNamedSystem("zero_actuation", ConstantVectorSource(np.zeros(18)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(robot))

    h = sensor_period
    drop = dict(dropout_prob=nz.dropout_prob, dropout_len=nz.dropout_len)
    state = plant.get_state_output_port()
    enc = builder.AddNamedSystem("joint_encoders", JointEncoders(
        plant, JOINT_NAMES, h, make_rng(seed, "encoders"), nz.encoder_std, **drop))
    builder.Connect(state, enc.get_input_port(0))
    bias = nz.accel_bias if nz.accel_bias is not None else (0.02, -0.015, 0.03)
    acc = builder.AddNamedSystem("accelerometer", NoisyAccelerometer(
        plant.GetBodyByName("torso", robot),
        plant.GetFrameByName("imu", robot).GetFixedPoseInBodyFrame(), h,
        make_rng(seed, "accelerometer"), plant.gravity_field().gravity_vector(),
        nz.accel_std, bias, **drop))
    builder.Connect(plant.get_body_poses_output_port(), acc.get_input_port(0))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), acc.get_input_port(1))
    fsr = builder.AddNamedSystem("foot_pressure", FootPressureSensors(
        plant, ["l_foot", "r_foot"], h, make_rng(seed, "foot_pressure"), nz.pressure_std,
        **drop))
    builder.Connect(plant.get_contact_results_output_port(), fsr.get_input_port(0))
    stab = builder.AddNamedSystem("stability_parameters", StabilityEstimator(
        plant, robot, JOINT_NAMES, FSR_FRAMES, period=h))
    builder.Connect(enc.get_output_port(0), stab.get_input_port(0))
    builder.Connect(fsr.get_output_port(0), stab.get_input_port(1))
    builder.Connect(acc.get_output_port(0), stab.get_input_port(2))
    builder.Connect(state, stab.get_input_port(3))

    hands = [("l_lower_arm", (0.0, 0.0, -LOWER_ARM)), ("r_lower_arm", (0.0, 0.0, -LOWER_ARM))]
    partner = builder.AddNamedSystem("guidance_partner", GuidanceForce(plant, episode, hands))
    builder.Connect(plant.get_body_poses_output_port(), partner.get_input_port(0))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), partner.get_input_port(1))
    builder.Connect(partner.get_output_port(0), plant.get_applied_spatial_force_input_port())

    builder.ExportOutput(enc.get_output_port(0), "joint_angles")
    builder.ExportOutput(fsr.get_output_port(0), "pressures")
    builder.ExportOutput(acc.get_output_port(0), "specific_force")
    builder.ExportOutput(stab.get_output_port(0), "stability_parameters")
    builder.ExportOutput(stab.get_output_port(1), "stability_fault")
    builder.ExportOutput(fsr.get_output_port(1), "sensor_dropout")
    builder.ExportOutput(partner.get_output_port(1), "guidance_truth")
    builder.ExportOutput(ctrl.GetOutputPort("behaviour_applied"), "behaviour_applied")
    builder.ExportOutput(ctrl.GetOutputPort("gait_phase"), "gait_phase")
    builder.ExportOutput(ctrl.GetOutputPort("com_reference"), "com_reference")
    builder.ExportOutput(state, "plant_state")
    if recording is not None:
        recording.add_to_builder(builder, scene_graph, plant=plant, contact=True)
    diagram = builder.Build()
    diagram.set_name("walking_station")
    return diagram, WalkingStation(plant, scene_graph, robot, ctrl, enc, acc, fsr, stab,
                                   partner, p, stab.mass)


def set_initial_state(station: WalkingStation, diagram, context) -> None:
    """Puts the robot on the ground in the controller's initial posture."""
    plant = station.plant
    pc = plant.GetMyMutableContextFromRoot(context)
    g = station.controller
    h = g.initial_height
    del diagram
    torso = plant.GetBodyByName("torso", station.robot)
    plant.SetFreeBodyPose(pc, torso, RigidTransform([0.0, 0.0, h + 5e-4]))
    for n, v in zip(JOINT_NAMES, g.initial_positions, strict=True):
        plant.GetJointByName(n, station.robot).set_angle(pc, float(v))


def torso_height(station: WalkingStation, context) -> float:
    """Height of the torso origin above the ground (m); below ~0.12 m the robot has fallen."""
    plant = station.plant
    pc = plant.GetMyContextFromRoot(context)
    return float(plant.EvalBodyPoseInWorld(
        pc, plant.GetBodyByName("torso", station.robot)).translation()[2])


#: Torso height below which the robot counts as fallen (m).
FALL_HEIGHT = 0.14


def run_walk(seed: int, behaviour, duration: float, *, mode: str = "walk",
             episode: GuidanceEpisode | None = None, params: GaitParams | None = None,
             noise: SensorNoise | None = None, initial_stand_up: float = 1.0,
             sample_period: float = 0.01) -> dict:
    """Simulates the station open loop with a behaviour schedule and logs it at 100 Hz.

    Args:
        seed: Station seed (sensor generators).
        behaviour: ``behaviour(t) -> [forward, lateral, turn, stand_up]``.
        duration: Simulated time (s); the run stops early if the robot falls.
        mode, episode, params, noise, initial_stand_up: see :func:`MakeWalkingStation`.
        sample_period: Logging period (s).

    Returns:
        A dict of arrays ``t``, ``joint_angles`` (n, 18), ``stability`` (n, 7),
        ``behaviour`` (n, 4; the parameters in effect), ``truth`` (n, 4), ``torso`` (n, 3)
        and ``fell`` (bool), ``fall_time`` (s or NaN).
    """
    from pydrake.systems.analysis import Simulator

    diagram, st = MakeWalkingStation(seed, mode=mode, params=params, episode=episode,
                                     noise=noise, initial_stand_up=initial_stand_up)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    set_initial_state(st, diagram, ctx)
    port = diagram.get_input_port(0)
    port.FixValue(ctx, np.asarray(behaviour(0.0), float))
    sim.Initialize()
    out = {k: [] for k in ("t", "joint_angles", "stability", "behaviour", "truth", "torso")}
    ports = {k: diagram.GetOutputPort(n) for k, n in (
        ("joint_angles", "joint_angles"), ("stability", "stability_parameters"),
        ("behaviour", "behaviour_applied"), ("truth", "guidance_truth"))}
    plant = st.plant
    torso = plant.GetBodyByName("torso", st.robot)
    pc = plant.GetMyContextFromRoot(ctx)
    fell, fall_time = False, float("nan")
    n = int(round(duration / sample_period))
    for k in range(1, n + 1):
        t = k * sample_period
        port.FixValue(ctx, np.asarray(behaviour(t), float))
        sim.AdvanceTo(t)
        out["t"].append(t)
        for key, p in ports.items():
            out[key].append(np.array(p.Eval(ctx)))
        p_t = plant.EvalBodyPoseInWorld(pc, torso).translation()
        out["torso"].append(p_t.copy())
        if p_t[2] < FALL_HEIGHT:
            fell, fall_time = True, t
            break
    res = {k: np.array(v) for k, v in out.items()}
    res["fell"], res["fall_time"] = fell, fall_time
    return res
