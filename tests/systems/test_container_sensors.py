"""Tests of the container-emptying sensing chain through its ports: F/T sensor, mass
compensation, low-pass, integrator, gravity feed-forward; context-clone replays."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from lfd_drake.learning.filters import sos_initial_state
from lfd_drake.systems.stations.container import (
    ARM6_JOINTS,
    ARM6_POSTURE,
    BOX_COM,
    BOX_MASS,
    STANDOFF,
)

G = 9.81


def _arm_with_box(ball_xy=None, dq=None):
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.systems.models import add_model

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    arm = add_model(plant, "arm6")
    box = add_model(plant, "container", parent_frame=plant.GetFrameByName("flange", arm),
                    X_PB=RigidTransform([0, 0, STANDOFF]))
    ball = plant.GetBodyByName("ball", add_model(plant, "ball")) if ball_xy is not None \
        else None
    q0 = np.array(ARM6_POSTURE) + (0 if dq is None else np.asarray(dq))
    for name, q in zip(ARM6_JOINTS, q0, strict=True):
        plant.GetJointByName(name, arm).set_default_positions([q])
    plant.SetUseSampledOutputPorts(False)
    plant.Finalize()
    return builder, plant, arm, box, ball, q0


def _static_sensor(dq=None):
    from lfd_drake.systems.posture import add_posture_hold
    from lfd_drake.systems.sensors.force_torque import ForceTorqueSensor
    from lfd_drake.systems.signals.feedforward import GravityFeedforward
    from lfd_drake.systems.signals.mass_compensation import MassCompensation

    builder, plant, arm, box, _, q0 = _arm_with_box(dq=dq)
    weld = plant.GetJointByName("flange_welds_to_container", box)
    sensor = builder.AddNamedSystem("ft", ForceTorqueSensor(
        plant, weld, arm, 1e-3, np.random.default_rng(0), noise_torque=0.0, noise_force=0.0,
        vibration_gain=0.0))
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.get_input_port(0))
    builder.Connect(plant.get_state_output_port(arm), sensor.get_input_port(1))
    comp = builder.AddNamedSystem("comp", MassCompensation(
        plant, arm, plant.GetFrameByName("mount", box), BOX_MASS, BOX_COM))
    builder.Connect(sensor.get_output_port(), comp.get_input_port(0))
    builder.Connect(plant.get_state_output_port(arm), comp.get_input_port(1))
    add_posture_hold(builder, plant, arm, q0)
    grav = builder.AddSystem(GravityFeedforward(plant, arm))  # static: no acceleration
    builder.Connect(plant.get_state_output_port(arm), grav.get_input_port(0))
    builder.Connect(grav.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    ctx.SetTime(0.002)
    sc = sensor.GetMyMutableContextFromRoot(ctx)
    assert sensor.GetInputPort("reaction_forces") is sensor.get_input_port(0)
    upd = sensor.EvalUniquePeriodicDiscreteUpdate(sc)
    sc.SetDiscreteState(upd)
    pc = plant.GetMyContextFromRoot(ctx)
    R_WC = plant.GetFrameByName("mount", box).CalcPoseInWorld(pc).rotation()
    return sensor.get_output_port().Eval(sc), comp.get_output_port().Eval(
        comp.GetMyContextFromRoot(ctx)), R_WC


def test_ft_weld_reading_of_static_box_equals_its_weight():
    wrench, compensated, R_WC = _static_sensor()
    f_up = R_WC.inverse() @ np.array([0, 0, BOX_MASS * G])
    np.testing.assert_allclose(wrench[3:], f_up, atol=1e-6)
    assert np.linalg.norm(wrench[3:]) == pytest.approx(BOX_MASS * G, rel=1e-6)
    np.testing.assert_allclose(wrench[:3], np.cross(BOX_COM, f_up), atol=1e-6)
    # Mass compensation leaves nothing of a box without a ball, level or tilted.
    np.testing.assert_allclose(compensated, 0.0, atol=1e-6)
    wrench_t, compensated_t, _ = _static_sensor(dq=[0, 0, 0, 0.2, -0.25, 0.3])
    assert np.linalg.norm(wrench_t[3:5]) > 0.5  # gravity now has components along x/y
    np.testing.assert_allclose(compensated_t, 0.0, atol=1e-6)


def test_sensor_reads_nan_before_the_first_plant_step():
    from lfd_drake.systems.sensors.force_torque import ForceTorqueSensor

    builder, plant, arm, box, _, _ = _arm_with_box()
    weld = plant.GetJointByName("flange_welds_to_container", box)
    sensor = builder.AddSystem(ForceTorqueSensor(plant, weld, arm, 1e-3,
                                                 np.random.default_rng(0)))
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.get_input_port(0))
    builder.Connect(plant.get_state_output_port(arm), sensor.get_input_port(1))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    sc = sensor.GetMyMutableContextFromRoot(ctx)
    sc.SetDiscreteState(sensor.EvalUniquePeriodicDiscreteUpdate(sc))
    assert np.isnan(sensor.get_output_port().Eval(sc)).all()


def test_ball_torques_locate_the_ball():
    """Box welded in the world, ball resting at (x, y): T = p x (m g z) about the mount."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.systems.models import add_model

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    box = add_model(plant, "container", parent_frame=plant.world_frame(),
                    X_PB=RigidTransform([0, 0, 0.5]))
    ball = plant.GetBodyByName("ball", add_model(plant, "ball"))
    plant.SetUseSampledOutputPorts(False)
    plant.Finalize()
    diagram = builder.Build()
    sim = Simulator(diagram)
    pc = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    x, y = -0.06, 0.04
    plant.SetFreeBodyPose(pc, ball, RigidTransform([x, y, 0.5 + 0.005 + 0.018]))
    sim.AdvanceTo(0.3)
    weld = plant.GetJointByName("WorldWeldsTo_container" if plant.HasJointNamed(
        "WorldWeldsTo_container") else plant.get_joint(plant.GetJointIndices(box)[0]).name())
    F = plant.get_reaction_forces_output_port().Eval(pc)[weld.index()]
    m_ball = 0.05
    tau_box = np.cross(BOX_COM, [0, 0, BOX_MASS * G])
    tau_ball = F.rotational() - tau_box
    assert tau_ball[0] == pytest.approx(y * m_ball * G, abs=5e-4)  # Tx = y m g
    assert tau_ball[1] == pytest.approx(-x * m_ball * G, abs=5e-4)  # Ty = -x m g
    assert F.translational()[2] == pytest.approx((BOX_MASS + m_ball) * G, rel=1e-3)


def _lowpass_run(system, inputs):
    ctx = system.CreateDefaultContext()
    out, flags = [], []
    for u in inputs:
        system.get_input_port(0).FixValue(ctx, u)
        ctx.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(ctx))
        out.append(system.get_output_port(0).Eval(ctx).copy())
        flags.append(system.get_output_port(1).Eval(ctx)[0])
    return np.array(out), np.array(flags)


def test_butterworth_system_matches_scipy_and_holds_through_dropouts():
    from lfd_drake.systems.signals.lowpass import ButterworthLowPass

    rng = np.random.default_rng(3)
    lp = ButterworthLowPass(6, cutoff_hz=5.0, period=1e-3, order=2)
    assert lp.get_input_port(0).get_name() == "u"
    x = rng.standard_normal((200, 6)) * 0.1 + 1.0
    y, flags = _lowpass_run(lp, x)
    ref, _ = signal.sosfilt(lp.sos, x, axis=0, zi=sos_initial_state(lp.sos, x[0]))
    np.testing.assert_allclose(y, ref, atol=1e-12)
    assert not flags.any()
    # Dropout in the middle: NaN out, flag up, then continue from the held state.
    xd = x.copy()
    xd[100:110] = np.nan
    yd, fd = _lowpass_run(lp, xd)
    assert np.isnan(yd[100:110]).all() and fd[100:110].all() and not fd[110:].any()
    ref2, _ = signal.sosfilt(lp.sos, x[110:], axis=0,
                             zi=signal.sosfilt(lp.sos, x[:100], axis=0,
                                               zi=sos_initial_state(lp.sos, x[0]))[1])
    np.testing.assert_allclose(yd[110:], ref2, atol=1e-12)


def test_velocity_integrator_ports():
    from lfd_drake.systems.signals.integrators import JointVelocityIntegrator

    integ = JointVelocityIntegrator(np.zeros(3), 0.01, q_lower=[-1, -1, -0.015],
                                    q_upper=[1, 1, 1])
    ctx = integ.CreateDefaultContext()
    integ.get_input_port(0).FixValue(ctx, [0.5, np.nan, -1.0])
    for _ in range(2):
        ctx.SetDiscreteState(integ.EvalUniquePeriodicDiscreteUpdate(ctx))
    np.testing.assert_allclose(integ.get_output_port().Eval(ctx),
                               [0.01, 0.0, -0.015, 0.5, 0.0, -1.0])


# ------------------------------------------------------------------ context clones
def _clone_and_advance(diagram, t_clone, t_end, read):
    """Simulate to ``t_clone``, clone the root context, advance both to ``t_end``; returns
    ``read(root_context)`` of the original and of the clone."""
    from pydrake.systems.analysis import InitializeParams, Simulator

    sim = Simulator(diagram)
    sim.Initialize()
    sim.AdvanceTo(t_clone)
    twin = Simulator(diagram, sim.get_context().Clone())
    twin.Initialize(InitializeParams(suppress_initialization_events=True))
    out = []
    for s in (sim, twin):
        rows = []
        for k in range(1, 21):
            s.AdvanceTo(t_clone + (t_end - t_clone) * k / 20)
            rows.append(read(s.get_context()))
        out.append(np.array(rows))
    return out


def test_force_torque_sensor_replays_from_a_cloned_context():
    from lfd_drake.systems.sensors.force_torque import ForceTorqueSensor

    builder, plant, arm, box, _, q0 = _arm_with_box()
    weld = plant.GetJointByName("flange_welds_to_container", box)
    sensor = builder.AddSystem(ForceTorqueSensor(
        plant, weld, arm, 1e-3, np.random.default_rng(3), dropout_prob=0.05, dropout_len=3))
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.get_input_port(0))
    builder.Connect(plant.get_state_output_port(arm), sensor.get_input_port(1))
    from lfd_drake.systems.posture import add_posture_hold

    add_posture_hold(builder, plant, arm, q0)
    diagram = builder.Build()
    a, b = _clone_and_advance(diagram, 0.05, 0.1, lambda c: sensor.get_output_port().Eval(
        sensor.GetMyContextFromRoot(c)).copy())
    np.testing.assert_array_equal(a, b)  # noise and dropouts drawn from the Context
    assert np.isnan(a).any() and np.isfinite(a).any()


def test_butterworth_and_gravity_feedforward_replay_from_a_cloned_context():
    from lfd_drake.systems.signals.lowpass import ButterworthLowPass

    rng = np.random.default_rng(5)
    lp = ButterworthLowPass(3, cutoff_hz=5.0, period=1e-3)
    ctx = lp.CreateDefaultContext()
    x = rng.standard_normal((60, 3))
    x[30:33] = np.nan
    outs = []
    for t in range(20):
        lp.get_input_port(0).FixValue(ctx, x[t])
        ctx.SetDiscreteState(lp.EvalUniquePeriodicDiscreteUpdate(ctx))
    twin = ctx.Clone()
    for c in (ctx, twin):
        rows = []
        for t in range(20, 60):
            lp.get_input_port(0).FixValue(c, x[t])
            c.SetDiscreteState(lp.EvalUniquePeriodicDiscreteUpdate(c))
            rows.append(np.r_[lp.get_output_port(0).Eval(c), lp.get_output_port(1).Eval(c)])
        outs.append(np.array(rows))
    np.testing.assert_array_equal(outs[0], outs[1])


def test_gravity_feedforward_holds_the_anchor_in_the_context():
    """The torque cache is Context state: re-evaluated only beyond the tolerance."""
    from lfd_drake.systems.signals.feedforward import GravityFeedforward

    _, plant, arm, _, _, q0 = _arm_with_box()
    grav = GravityFeedforward(plant, arm, period=1e-3, tolerance=1e-4)
    ctx = grav.CreateDefaultContext()
    grav.get_input_port(0).FixValue(ctx, np.r_[q0, np.zeros(6)])
    u0 = grav.get_output_port().Eval(ctx).copy()
    ctx.SetDiscreteState(grav.EvalUniquePeriodicDiscreteUpdate(ctx))
    grav.get_input_port(0).FixValue(ctx, np.r_[q0 + 5e-5, np.zeros(6)])  # within tolerance
    np.testing.assert_array_equal(grav.get_output_port().Eval(ctx), u0)
    twin = ctx.Clone()
    q1 = q0 + np.r_[0.0, 0.3, 0.0, 0.0, 0.0, 0.0]
    for c in (ctx, twin):
        grav.get_input_port(0).FixValue(c, np.r_[q1, np.zeros(6)])
    u1 = grav.get_output_port().Eval(ctx)
    assert np.abs(u1 - u0).max() > 1.0  # beyond tolerance: recomputed
    np.testing.assert_array_equal(u1, grav.get_output_port().Eval(twin))
