"""Tests of the container-emptying scenario: numerics, systems through their ports, closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from lfd_drake.learning.container import (
    bhattacharyya_coefficient,
    cross_demo_unexplained_variance,
    demo_split,
    design_lowpass,
    fit_gmra_policy,
    forward_tick,
    mutual_information_scores,
    rms_acceleration,
    select_features,
    sos_initial_state,
    sos_step,
    velocity_mse,
)
from lfd_drake.learning.hmm import GMRa, OnlineForward
from lfd_drake.scenarios import container_emptying as ce

G = 9.81


# ------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def small_config():
    return ce.Config(positions=(1, 3, 5, 8), demos_per_position=2, demo_time_limit_s=6.0,
                     time_limit_s=8.0, trained_closed_loop=(3,))


@pytest.fixture(scope="module")
def small_models(small_config):
    return ce.teach(small_config, seed=3, progress=False)


def _random_gmra(rng, n=3, d_in=2, d_out=6):
    d = d_in + d_out
    means = rng.standard_normal((n, d))
    covs = []
    for _ in range(n):
        a = rng.standard_normal((d, d))
        covs.append(a @ a.T + d * np.eye(d))
    trans = rng.dirichlet(np.ones(n), size=n)
    return GMRa(rng.dirichlet(np.ones(n)), trans, means, np.array(covs),
                in_idx=list(range(d_in)), out_idx=list(range(d_in, d)))


# ------------------------------------------------------------------------ numerics
def test_sos_step_matches_scipy_sosfilt():
    rng = np.random.default_rng(0)
    sos = design_lowpass(5.0, 1000.0, order=4)
    x = rng.standard_normal((500, 3)) + 2.0
    zi = sos_initial_state(sos, x[0])
    ref, _ = signal.sosfilt(sos, x, axis=0, zi=zi)
    out = np.empty_like(x)
    for t in range(len(x)):
        out[t], zi = sos_step(sos, zi, x[t])
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    # Steady-state start: a constant input passes unchanged from the first sample.
    z = sos_initial_state(sos, [1.5, -2.0, 0.0])
    y, _ = sos_step(sos, z, [1.5, -2.0, 0.0])
    np.testing.assert_allclose(y, [1.5, -2.0, 0.0], atol=1e-12)


def test_design_lowpass_rejects_bad_cutoff():
    with pytest.raises(ValueError, match="cutoff_hz"):
        design_lowpass(600.0, 1000.0)


def test_forward_tick_matches_online_forward_and_umbrella_value():
    # hmmlearn's umbrella example: 2 states, 5 observations, log P(O) = -3.3725.
    start = np.array([0.5, 0.5])
    trans = np.array([[0.7, 0.3], [0.3, 0.7]])
    emit = np.array([[0.9, 0.1], [0.2, 0.8]])
    obs = [0, 0, 1, 0, 0]
    filt = OnlineForward(start, trans)
    alpha, loglik = start, 0.0
    for t, o in enumerate(obs):
        log_b = np.log(emit[:, o])
        pred = start if t == 0 else alpha @ trans
        loglik += np.log(pred @ np.exp(log_b))
        alpha = forward_tick(alpha, t, start, trans, log_b)
        np.testing.assert_allclose(alpha, filt.step(log_b), atol=1e-14)
    assert loglik == pytest.approx(-3.3725, abs=1e-4)
    with pytest.raises(ValueError, match="NaN"):
        forward_tick(alpha, 1, start, trans, [np.nan, 0.0])


def test_mutual_information_selects_informative_channels():
    rng = np.random.default_rng(1)
    n = 1500
    w = rng.standard_normal((n, 6))
    y = np.column_stack([np.tanh(3 * w[:, 1]), w[:, 4] ** 2, rng.standard_normal(n)])
    scores = mutual_information_scores(w, y, random_state=0)
    assert set(select_features(scores, 2)) == {1, 4}
    assert scores[1] > 0.5 and scores[0] < 0.1
    with pytest.raises(ValueError, match="same number of rows"):
        mutual_information_scores(w, y[:10])


def test_metrics_against_known_values():
    t = np.arange(0, 10 * np.pi, 1e-3)  # ten whole periods of sin(2 t)
    amp, w = 0.3, 2.0
    assert rms_acceleration(amp * np.sin(w * t), 1e-3) == pytest.approx(
        amp * w / np.sqrt(2), rel=1e-3)
    assert velocity_mse(np.ones((4, 2)), np.zeros((4, 2))) == 1.0
    cov = np.array([[2.0, 0.3], [0.3, 1.0]])
    assert bhattacharyya_coefficient([0, 0], cov, [0, 0], cov) == pytest.approx(1.0)
    # Equal unit covariances, means 2 apart: D_B = 4/8.
    assert bhattacharyya_coefficient([0, 0], np.eye(2), [2, 0], np.eye(2)) == pytest.approx(
        np.exp(-0.5))
    train, test = demo_split([1, 2, 1, 2, 1, 2])
    assert test == [4, 5] and train == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="leave-one-out"):
        demo_split([1, 2, 2])


def test_unexplained_variance_separates_single_and_multi_valued_relations():
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, (400, 1))
    groups = np.repeat(np.arange(4), 100)
    # Single-valued: y = sin(3x) in every group -> almost all variance explained.
    assert cross_demo_unexplained_variance(x, np.sin(3 * x), groups) < 0.01
    # Multi-valued: groups 0, 1 do +sin, groups 2, 3 do -sin for the same inputs.
    sign = np.where(groups < 2, 1.0, -1.0)[:, None]
    y = sign * np.sin(3 * x)
    assert cross_demo_unexplained_variance(x, y, groups) > 0.9
    # ... and the context (which branch) explains it.
    assert cross_demo_unexplained_variance(np.column_stack([x, 100 * sign]), y, groups) < 0.01
    # Independent noise: unexplained ~ 1 + 1/k.
    assert cross_demo_unexplained_variance(x, rng.standard_normal((400, 2)), groups, k=10) \
        == pytest.approx(1.1, abs=0.15)
    with pytest.raises(ValueError, match="two groups"):
        cross_demo_unexplained_variance(x, y, np.zeros(400))


def test_fit_gmra_policy_maps_back_to_physical_units():
    rng = np.random.default_rng(2)
    segs_x, segs_y = [], []
    for _ in range(6):
        a = rng.normal([0.04, 0.0], 0.003, (80, 2))
        b = rng.normal([0.0, -0.04], 0.003, (80, 2))
        segs_x.append(np.vstack([a, b]))
        segs_y.append(np.vstack([np.tile([0.3, 0.0], (80, 1)), np.tile([0.0, -0.3], (80, 1))])
                      + rng.normal(0, 0.01, (160, 2)))
    g = fit_gmra_policy(np.vstack(segs_x), np.vstack(segs_y), [160] * 6, n_states=2,
                        random_state=0)
    order = np.argsort(g.means[:, 0])
    np.testing.assert_allclose(g.means[order[1], :2], [0.04, 0.0], atol=2e-3)
    np.testing.assert_allclose(np.sqrt(g.covars[order[1], 0, 0]), 0.003, rtol=0.2)
    y = g.predict_sequence(segs_x[0])
    assert velocity_mse(y, segs_y[0]) < 2e-3


# ----------------------------------------------------------------- Drake systems
def _arm_with_box(ball_xy=None, dq=None):
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.systems.models import add_model

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    arm = add_model(plant, "arm6")
    box = add_model(plant, "container", parent_frame=plant.GetFrameByName("flange", arm),
                    X_PB=RigidTransform([0, 0, ce.STANDOFF]))
    ball = plant.GetBodyByName("ball", add_model(plant, "ball")) if ball_xy is not None \
        else None
    q0 = np.array(ce.ARM6_POSTURE) + (0 if dq is None else np.asarray(dq))
    for name, q in zip(("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2",
                        "wrist_3"), q0, strict=True):
        plant.GetJointByName(name, arm).set_default_positions([q])
    plant.SetUseSampledOutputPorts(False)
    plant.Finalize()
    return builder, plant, arm, box, ball, q0


def _static_sensor(dq=None):
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.container import (
        ForceTorqueSensor,
        GravityFeedforward,
        MassCompensation,
    )
    from lfd_drake.systems.posture import add_posture_hold

    builder, plant, arm, box, _, q0 = _arm_with_box(dq=dq)
    weld = plant.GetJointByName("flange_welds_to_container", box)
    sensor = builder.AddNamedSystem("ft", ForceTorqueSensor(
        plant, weld, arm, 1e-3, make_rng(0), noise_torque=0.0, noise_force=0.0,
        vibration_gain=0.0))
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.get_input_port(0))
    builder.Connect(plant.get_state_output_port(arm), sensor.get_input_port(1))
    comp = builder.AddNamedSystem("comp", MassCompensation(
        plant, arm, plant.GetFrameByName("mount", box), ce.BOX_MASS, ce.BOX_COM))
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
    f_up = R_WC.inverse() @ np.array([0, 0, ce.BOX_MASS * G])
    np.testing.assert_allclose(wrench[3:], f_up, atol=1e-6)
    assert np.linalg.norm(wrench[3:]) == pytest.approx(ce.BOX_MASS * G, rel=1e-6)
    np.testing.assert_allclose(wrench[:3], np.cross(ce.BOX_COM, f_up), atol=1e-6)
    # Mass compensation leaves nothing of a box without a ball, level or tilted.
    np.testing.assert_allclose(compensated, 0.0, atol=1e-6)
    wrench_t, compensated_t, _ = _static_sensor(dq=[0, 0, 0, 0.2, -0.25, 0.3])
    assert np.linalg.norm(wrench_t[3:5]) > 0.5  # gravity now has components along x/y
    np.testing.assert_allclose(compensated_t, 0.0, atol=1e-6)


def test_sensor_reads_nan_before_the_first_plant_step():
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.container import ForceTorqueSensor

    builder, plant, arm, box, _, _ = _arm_with_box()
    weld = plant.GetJointByName("flange_welds_to_container", box)
    sensor = builder.AddSystem(ForceTorqueSensor(plant, weld, arm, 1e-3, make_rng(0)))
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
    tau_box = np.cross(ce.BOX_COM, [0, 0, ce.BOX_MASS * G])
    tau_ball = F.rotational() - tau_box
    assert tau_ball[0] == pytest.approx(y * m_ball * G, abs=5e-4)  # Tx = y m g
    assert tau_ball[1] == pytest.approx(-x * m_ball * G, abs=5e-4)  # Ty = -x m g
    assert F.translational()[2] == pytest.approx((ce.BOX_MASS + m_ball) * G, rel=1e-3)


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
    from lfd_drake.systems.container import ButterworthLowPass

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


def _policy_run(policy, wrenches):
    ctx = policy.CreateDefaultContext()
    ys, alphas, flags = [], [], []
    for w in wrenches:
        policy.get_input_port(0).FixValue(ctx, w)
        ctx.SetDiscreteState(policy.EvalUniquePeriodicDiscreteUpdate(ctx))
        ys.append(policy.GetOutputPort("joint_velocity_command").Eval(ctx).copy())
        alphas.append(policy.GetOutputPort("alpha").Eval(ctx).copy())
        flags.append(policy.GetOutputPort("dropout").Eval(ctx)[0])
    return np.array(ys), np.array(alphas), np.array(flags)


def test_gmra_policy_ports_match_eq8_and_survive_dropouts():
    from lfd_drake.systems.container import GMRaPolicy

    rng = np.random.default_rng(4)
    g = _random_gmra(rng)
    policy = GMRaPolicy(g, channels=[0, 1], period=0.01)
    W = np.zeros((40, 6))
    W[:, :2] = rng.standard_normal((40, 2))
    W[:, 2:] = 7.0  # unselected channels are ignored
    y, alpha, flags = _policy_run(policy, W)
    y_ref, a_ref = g.predict_sequence(W[:, :2], return_alpha=True)
    np.testing.assert_allclose(y, y_ref, atol=1e-12)
    np.testing.assert_allclose(alpha, a_ref, atol=1e-12)
    assert not flags.any()
    # NaN samples: alpha held, command held, flag raised; then the recursion resumes.
    Wd = W.copy()
    Wd[20:23, 1] = np.nan
    yd, ad, fd = _policy_run(policy, Wd)
    np.testing.assert_allclose(ad[20:23], np.repeat(ad[19:20], 3, axis=0))
    np.testing.assert_allclose(yd[20:23], np.repeat(yd[19:20], 3, axis=0))
    assert fd[20:23].all() and not fd[23:].any()
    g.reset()
    for t in range(20):
        g.step(W[t, :2])
    alpha_resume = g.alpha
    for t in range(23, 40):
        alpha_resume = forward_tick(alpha_resume, 1, g.startprob, g.transmat,
                                    g.regressor.single_terms(W[t, :2])[0])
    np.testing.assert_allclose(ad[-1], alpha_resume, atol=1e-12)
    # A long dropout stops the arm after max_hold_ticks.
    Wl = W.copy()
    Wl[5:20] = np.nan
    yl, _, _ = _policy_run(GMRaPolicy(g, [0, 1], max_hold_ticks=3), Wl)
    np.testing.assert_allclose(yl[5:8], np.repeat(yl[4:5], 3, axis=0))
    np.testing.assert_allclose(yl[8:20], 0.0)


def test_policy_dimension_mismatch_is_a_clear_error_at_construction():
    from lfd_drake.systems.container import GMRaPolicy, GMRPolicy

    g = _random_gmra(np.random.default_rng(5))
    with pytest.raises(ValueError, match="expects 2 input"):
        GMRaPolicy(g, channels=[0, 1, 2])
    with pytest.raises(ValueError, match="predicts 6 output"):
        GMRPolicy(g, channels=[0, 1], n_joints=5)
    with pytest.raises(ValueError, match="distinct indices"):
        GMRaPolicy(g, channels=[0, 6])
    with pytest.raises(TypeError, match="GMRa"):
        GMRaPolicy(object(), channels=[0, 1])


def test_gmra_equals_gmr_when_transitions_forget_the_past():
    """With A = 1 p^T and pi = p, alpha_t equals the GMM responsibilities (eq. 8 = eq. 7)."""
    from lfd_drake.systems.container import GMRaPolicy, GMRPolicy

    rng = np.random.default_rng(6)
    g0 = _random_gmra(rng, n=4)
    p = rng.dirichlet(np.ones(4))
    g = GMRa(p, np.tile(p, (4, 1)), g0.means, g0.covars, [0, 1], list(range(2, 8)),
             priors=p)
    W = np.zeros((30, 6))
    W[:, :2] = rng.standard_normal((30, 2))
    ya, aa, _ = _policy_run(GMRaPolicy(g, [0, 1]), W)
    yr, ar, _ = _policy_run(GMRPolicy(g, [0, 1]), W)
    np.testing.assert_allclose(ya, yr, atol=1e-12)
    np.testing.assert_allclose(aa, ar, atol=1e-12)
    np.testing.assert_allclose(yr, g.predict_gmr(W[:, :2]), atol=1e-12)


def test_velocity_integrator_ports():
    from lfd_drake.systems.container import JointVelocityIntegrator

    integ = JointVelocityIntegrator(np.zeros(3), 0.01, q_lower=[-1, -1, -0.015],
                                    q_upper=[1, 1, 1])
    ctx = integ.CreateDefaultContext()
    integ.get_input_port(0).FixValue(ctx, [0.5, np.nan, -1.0])
    for _ in range(2):
        ctx.SetDiscreteState(integ.EvalUniquePeriodicDiscreteUpdate(ctx))
    np.testing.assert_allclose(integ.get_output_port().Eval(ctx),
                               [0.01, 0.0, -0.015, 0.5, 0.0, -1.0])


# ----------------------------------------------------------------- scenario level
def test_config_validation():
    with pytest.raises(ValueError, match="demos_per_position"):
        ce.Config(demos_per_position=1)
    with pytest.raises(ValueError, match="position ids"):
        ce.Config(positions=(0, 3))
    with pytest.raises(ValueError, match="driver"):
        ce.build_diagram(ce.Config.quick(), driver="robot", rng=np.random.default_rng(0))


def test_teacher_demonstrations_empty_the_box_with_wrist_joints(small_models):
    demos = small_models.demos
    assert len(demos) == 8 and all(d.success for d in demos)
    omega = np.abs(np.concatenate([d.omega for d in demos]))
    assert omega[:, 3:].mean() > 2 * omega[:, :3].mean()
    assert all(d.time_to_empty_s < 4.0 for d in demos)


def test_demonstrations_start_from_the_resting_ball(small_models):
    """The first sample is the settled ball's torque (not a default state or a start jerk)."""
    m_g = 0.05 * G
    for d in small_models.demos:
        x, y = d.extra["start_xy"]
        np.testing.assert_allclose(d.wrench[0, :2], [y * m_g, -x * m_g], atol=6e-3)
        assert abs(d.t[0]) < 0.011  # times count from the task start
    # The HMM starts in a moving state (the approach to the wall), not in the ball-gone
    # state (T ~ 0, omega ~ 0) that ends every demonstration.
    g = small_models.gmra
    d_in = len(small_models.selected)
    first = int(np.argmax(g.startprob))
    assert g.startprob[first] > 0.9
    assert np.linalg.norm(g.means[first, d_in:]) > 0.1
    done = int(np.argmin(np.linalg.norm(g.means[:, :], axis=1)))
    assert done != first and np.linalg.norm(g.means[done, d_in:]) < 0.01
    assert g.transmat[done, done] > 0.99  # nothing follows the ball leaving


def test_teacher_rolls_along_the_hole_wall_from_either_side(small_models):
    """Positions 1, 5 (x < 0) roll towards +x along the +y wall, 3, 8 (x > 0) towards -x."""
    from lfd_drake.systems.container import PHASE_ALONG_WALL

    m_g = 0.05 * G
    for d in small_models.demos:
        along = d.phase == PHASE_ALONG_WALL
        assert along.sum() > 10
        x_side = -1.0 if d.position_id in (1, 5) else 1.0
        # On the +y wall: Tx = y m g with y = 0.1 - r; Ty = -x m g reads the side.
        assert np.median(d.wrench[along, 0]) == pytest.approx(0.082 * m_g, abs=0.01)
        assert np.sign(np.median(d.wrench[along, 1])) == -x_side
        # The ball leaves through the hole still rolling the way it was rolled.
        assert np.sign(d.extra["final_ball_xyz"][0]) == -x_side


def test_hole_wall_and_target_tilts():
    from lfd_drake.systems.container import (
        HOLE_XY,
        PHASE_ALONG_WALL,
        PHASE_TO_WALL,
        HapticTeacher,
        TeacherParams,
        hole_wall,
    )

    assert hole_wall(HOLE_XY) == (1, 1.0)
    assert hole_wall((-0.075, 0.01)) == (0, -1.0)
    teacher = type("T", (), {})()  # target_tilt only needs the wall and the parameters
    teacher._axis, teacher._sign = hole_wall(HOLE_XY)
    teacher._p = TeacherParams(tilt_wall=0.15, tilt_along=0.12)
    tilt = HapticTeacher.target_tilt
    assert tilt(teacher, PHASE_TO_WALL, 1.0) == pytest.approx((-0.15, 0.0))  # +y side down
    assert tilt(teacher, PHASE_ALONG_WALL, 1.0) == pytest.approx((-0.15, 0.12))  # and +x
    assert tilt(teacher, PHASE_ALONG_WALL, -1.0) == pytest.approx((-0.15, -0.12))


def test_exit_and_random_starts_respect_the_hole():
    assert ce.exited_through_hole([0.0, 0.075, -0.03], max_z=0.03)
    assert ce.exited_through_hole([0.04, 0.09, -0.03], max_z=0.03)   # slack: box moving
    assert not ce.exited_through_hole([0.09, -0.05, -0.03], max_z=0.03)  # over the +x wall
    assert not ce.exited_through_hole([0.0, 0.075, -0.03], max_z=0.07)   # thrown out
    cfg = ce.Config()
    xy = np.array([ce.random_position(cfg, i) for i in range(200)])
    assert np.all(np.abs(xy) <= 0.075)
    assert not np.any((np.abs(xy[:, 0]) < 0.045) & (xy[:, 1] > 0.03))
    assert (xy[:, 0] < 0).sum() > 60 and (xy[:, 0] > 0).sum() > 60  # both sides of the hole
    for x, _ in ce.INITIAL_POSITIONS:
        assert abs(x) >= 0.045  # no trained start is in line with the hole


def test_exit_time_is_interpolated_between_checks():
    # Checked at 0.40 s (2 mm above the exit level) and 0.42 s (8 mm below): crossed at
    # 0.40 + 0.02 * 2 / 10 = 0.404 s.
    lvl = ce.EXIT_DEPTH_M
    assert ce.crossing_time(0.40, lvl + 0.002, 0.42, lvl - 0.008, lvl) == pytest.approx(0.404)
    # No bracketing sample above the level: the sample time itself.
    assert ce.crossing_time(0.0, None, 0.02, lvl - 0.01, lvl) == pytest.approx(0.02)
    assert ce.crossing_time(0.4, lvl - 0.001, 0.42, lvl - 0.01, lvl) == pytest.approx(0.42)


def test_mutual_information_ranks_the_locating_torques_over_the_forces(small_models):
    """Ty (which side of the hole the ball is on) ranks first; Tx beats every force.

    On this small set (4 positions) Tz -- the wall's reaction on the ball times its lever
    along the wall, which also reads the ball's x -- ties with Tx (both ~6.2 nats); the
    full 10-position set selects Tx, Ty (see README).
    """
    mi = small_models.mi_scores
    assert small_models.selected[0] == 1 and int(np.argmax(mi)) == 1
    assert mi[0] > mi[3:].max() and mi[1] > mi[3:].max()


def test_learned_hmm_is_ergodic_and_leave_one_out_is_sane(small_config, small_models):
    g = small_models.gmra
    assert g.n_states == 4 and np.all(np.isfinite(g.transmat))
    assert small_models.gmra_subset.n_states == 3
    loo = ce.leave_one_out(small_config, small_models)
    assert loo["mse_gmra"] < 0.02 and loo["mse_gmr"] < 0.02
    assert loo["smooth_gmra"] < loo["smooth_teacher"]


def test_quick_closed_loop_from_a_trained_position_empties_the_box(small_config,
                                                                    small_models):
    run = ce.simulate(small_config, driver="gmra", start_xy=ce.INITIAL_POSITIONS[2], seed=11,
                      models=small_models, time_limit_s=8.0)
    assert run.success and not run.extra["spilled"]
    assert run.time_to_empty_s < 8.0
    assert np.allclose(run.extra["alpha"].sum(axis=1), 1.0)
    # Row k pairs the wrench logged at tick k with the command decided from it: the logged
    # commands are exactly the offline GMRa of the logged wrench sequence.
    ok = ~np.isnan(run.wrench).any(axis=1)
    x = run.wrench[ok][:, small_models.selected]
    omega, alpha = small_models.gmra.predict_sequence(x, return_alpha=True)
    np.testing.assert_allclose(run.omega[ok], omega, atol=1e-12)
    np.testing.assert_allclose(run.extra["alpha"][ok], alpha, atol=1e-12)
    # A demonstration's first row already carries the teacher's first decision.
    assert all(np.abs(d.omega[0]).max() > 0.05 for d in small_models.demos)


def test_closed_loop_survives_sensor_dropouts(small_config, small_models):
    run = ce.simulate(small_config, driver="gmra", start_xy=ce.INITIAL_POSITIONS[0], seed=12,
                      models=small_models, time_limit_s=8.0, dropout_prob=0.002)
    assert run.extra["n_dropout_ticks"] > 1
    assert run.success


def test_saved_policy_files_load_back_without_pickle(small_models, tmp_path):
    import json

    files = ce.save_models(small_models, tmp_path)
    assert files == ["gmra.npz", "gmra_subset.npz", "features.json"]
    g = GMRa.load(tmp_path / "gmra.npz")
    x = small_models.demos[0].wrench[:, small_models.selected]
    np.testing.assert_allclose(g.predict_sequence(x), small_models.gmra.predict_sequence(x),
                               atol=1e-12)
    with np.load(tmp_path / "gmra.npz", allow_pickle=False) as data:
        assert "__header__" in data.files
    feats = json.loads((tmp_path / "features.json").read_text())
    assert feats["selected"] == small_models.selected.tolist()


def test_centre_starts_lie_in_the_derived_disc_and_are_seeded():
    from pydrake.multibody.plant import MultibodyPlant

    from lfd_drake.systems.models import add_model

    plant = MultibodyPlant(0.0)
    inst = add_model(plant, "ball")
    plant.Finalize()
    assert plant.GetBodyByName("ball", inst).default_mass() == pytest.approx(ce.BALL_MASS)
    cfg = ce.Config()
    r = ce.centre_radius(cfg)
    # the ball's torque m g r equals k noise standard deviations at the rim
    assert ce.BALL_MASS * G * r == pytest.approx(ce.CENTRE_K_SIGMA * cfg.noise_torque)
    assert r == pytest.approx(0.01223, abs=1e-5)
    xy = np.array([ce.centre_position(cfg, i) for i in range(400)])
    rad = np.linalg.norm(xy, axis=1)
    assert np.all(rad <= r + 1e-12)
    # uniform in the disc: P(r < R/2) = 1/4, every quadrant visited
    assert 0.18 < np.mean(rad < r / 2) < 0.32
    for sx in (-1, 1):
        for sy in (-1, 1):
            assert np.sum((np.sign(xy[:, 0]) == sx) & (np.sign(xy[:, 1]) == sy)) > 60
    np.testing.assert_array_equal(ce.centre_position(cfg, 7), ce.centre_position(cfg, 7))
    assert not np.allclose(ce.centre_position(cfg, 7), ce.centre_position(cfg, 8))
    other = ce.Config(random_seed=cfg.random_seed + 1)
    assert not np.allclose(ce.centre_position(cfg, 7), ce.centre_position(other, 7))
    # No centre start reuses a random start's draws: rebuild each centre start from the
    # first two uniforms of every random-start stream (the polar map centre_position uses).
    from lfd_drake.learning.random import make_rng

    for j in range(40):
        u = make_rng(cfg.random_seed, j).uniform(size=2)
        rebuilt = r * np.sqrt(u[0]) * np.array([np.cos(2 * np.pi * u[1]),
                                                np.sin(2 * np.pi * u[1])])
        assert not np.any(np.all(np.isclose(xy[:40], rebuilt), axis=1)), j
    with pytest.raises(ValueError, match="n_centre"):
        ce.Config(n_centre=-1)
    with pytest.raises(ValueError, match="repeat"):
        ce.Config(trained_closed_loop=(3, 3))


def test_time_quantiles_and_paired_comparison_count_failures_at_the_limit():
    rows = []
    for i, (ta, tb) in enumerate([(1.0, 2.0), (1.5, 1.0), (3.0, 3.0), (None, 2.5)]):
        rows.append({"driver": "gmra", "k": i, "success": ta is not None,
                     "time_to_empty_s": ta})
        rows.append({"driver": "gmr", "k": i, "success": True, "time_to_empty_s": tb})
    q = ce.time_quantiles(rows, "gmra", 10.0)
    assert q["n"] == 4
    assert q["median"] == pytest.approx(2.25)      # of 1.0, 1.5, 3.0, 10.0
    assert q["p90"] == pytest.approx(3.0 + 0.7 * 7.0)
    p = ce.paired_comparison(rows, "k", 10.0)     # diffs -1.0, +0.5, 0, +7.5
    assert (p["n_pairs"], p["gmra_faster"], p["gmr_faster"], p["ties"]) == (4, 1, 2, 1)
    assert p["median_diff_s"] == pytest.approx(0.25)
    # Hand-worked over the untied diffs -1.0, +0.5, +7.5: signed ranks -2, +1, +3, so
    # W = min(4, 2) = 2; of the 2^3 sign patterns 3 have W+ <= 2 -> p = 2 * 3/8. Sign
    # test: 1 of 3 faster, P(X <= 1) = 4/8, two-sided 1.
    assert p["wilcoxon_p"] == pytest.approx(0.75)
    assert p["sign_test_p"] == pytest.approx(1.0)
    assert ce.time_quantiles(rows, "teacher", 10.0) is None
    assert ce.paired_comparison(rows[::2], "k", 10.0) is None  # GMRa rows only
    # Any two drivers: the keys follow the names, the difference is first minus second.
    r = ce.paired_comparison(rows, "k", 10.0, "gmr", "gmra")
    assert (r["gmr_faster"], r["gmra_faster"], r["ties"]) == (2, 1, 1)
    assert r["median_diff_s"] == pytest.approx(-0.25)
    assert ce.paired_comparison(rows, "k", 10.0, "gmra", "teacher") is None


def _pairs(diffs, fail_a=(), fail_b=()):
    """GMRa / GMR rows per start: GMR empties in 2 s, GMRa in 2 s + diff; a start in
    ``fail_a`` / ``fail_b`` is a failure of that policy."""
    rows = []
    for i, d in enumerate(diffs):
        rows.append({"driver": "gmra", "k": i, "success": i not in fail_a,
                     "time_to_empty_s": None if i in fail_a else 2.0 + d})
        rows.append({"driver": "gmr", "k": i, "success": i not in fail_b,
                     "time_to_empty_s": None if i in fail_b else 2.0})
    return rows


def test_paired_tests_and_the_target_verdict():
    # Ten starts, GMRa faster at all: exact two-sided p = 2 / 2^10 for both tests.
    p = ce.paired_comparison(_pairs(-0.01 * np.arange(1, 11)), "k", 30.0)
    assert p["wilcoxon_p"] == pytest.approx(2 / 1024)
    assert p["sign_test_p"] == pytest.approx(2 / 1024)
    # Hodges-Lehmann: median of the 55 Walsh averages of -0.01..-0.10 = -0.055.
    assert p["hodges_lehmann_s"] == pytest.approx(-0.055)
    assert (p["gmra_only_success"], p["gmr_only_success"], p["mcnemar_p"]) == (0, 0, 1.0)
    v = ce.target_verdict({"gmra": 1.0, "gmr": 1.0}, p)
    assert v["met"] and v["comparison"] == "gmra" and v["decided_on"] == "paired time to empty"
    # The mirror image: GMR faster everywhere.
    q = ce.paired_comparison(_pairs(0.01 * np.arange(1, 11)), "k", 30.0)
    v = ce.target_verdict({"gmra": 1.0, "gmr": 1.0}, q)
    assert not v["met"] and v["comparison"] == "gmr"
    # The direction comes from the tested (untied) pairs: ten GMRa wins of 10-100 ms and
    # eleven ties of +0.5 ms put the all-pairs median inside the tie band (+0.0005 s).
    mixed = ce.paired_comparison(_pairs([*(-0.01 * np.arange(1, 11)), *[5e-4] * 11]), "k",
                                 30.0)
    assert mixed["median_diff_s"] > 0 and mixed["ties"] == 11
    assert ce.target_verdict({"gmra": 1.0, "gmr": 1.0}, mixed)["comparison"] == "gmra"
    # All ties: no test can reject; a tie is not a win.
    t = ce.paired_comparison(_pairs(np.zeros(5)), "k", 30.0)
    assert (t["ties"], t["wilcoxon_p"], t["sign_test_p"], t["hodges_lehmann_s"]) == \
        (5, 1.0, 1.0, 0.0)
    assert ce.target_verdict({"gmra": 1.0, "gmr": 1.0}, t)["comparison"] == "tie"
    # A GMRa lead of 3 of 4 starts is not significant: a tie.
    few = ce.paired_comparison(_pairs([-0.1, -0.2, -0.3, 0.05]), "k", 30.0)
    assert few["wilcoxon_p"] > 0.05
    assert ce.target_verdict({"gmra": 1.0, "gmr": 1.0}, few)["comparison"] == "tie"
    # Success on the same starts: GMR fails at 8 of 10 where GMRa is slower but succeeds.
    # Exact McNemar on 8 discordant pairs, all one way: p = 2 / 2^8; success decides.
    s8 = ce.paired_comparison(_pairs(0.01 * np.arange(1, 11), fail_b=range(8)), "k", 30.0)
    assert (s8["gmra_only_success"], s8["gmr_only_success"]) == (8, 0)
    assert s8["mcnemar_p"] == pytest.approx(2 / 256)
    v = ce.target_verdict({"gmra": 1.0, "gmr": 0.2}, s8)
    assert v["met"] and v["decided_on"] == "success (paired)"
    # One start more emptied is not a win by itself (McNemar p = 1); here the censored
    # times (GMR's failure counts 30 s) do not reject either: a tie.
    s1 = ce.paired_comparison(_pairs([0.05, -0.05, 0.02], fail_b=[0]), "k", 30.0)
    assert s1["mcnemar_p"] == 1.0
    assert ce.target_verdict({"gmra": 1.0, "gmr": 2 / 3}, s1)["comparison"] == "tie"
    # >= 90 % is needed as well as the win.
    low = ce.target_verdict({"gmra": 0.85, "gmr": 0.5}, p)
    assert low["comparison"] == "gmra" and not low["met"] and not low["gmra_success_ok"]
    assert not ce.target_verdict({"gmra": None, "gmr": None}, None)["met"]
    assert ce.target_verdict({"gmra": 1.0, "gmr": 1.0}, None)["comparison"] == "not run"


def _fake_report(path, seed, diffs, scenario=ce.NAME, limit=30.0, teacher=False):
    import json

    rows = [{**r, "random_index": r["k"]} for r in _pairs(diffs)]
    if teacher:
        rows += [{"driver": "teacher", "k": i, "random_index": i, "success": True,
                  "time_to_empty_s": 1.0} for i in range(len(diffs))]
    m = {"time_limit_s": limit, "trials_random": rows, "trials_trained": [],
         "trials_centre": [], "target": {"comparison": "stale"}}
    path.mkdir()
    (path / "report.json").write_text(json.dumps({"scenario": scenario, "seed": seed,
                                                  "metrics": m}))
    return path


def test_pool_reports_pairs_within_each_report(tmp_path):
    # Both reports number their starts 0..n-1; pooling must not pair report 0's start k
    # with report 1's start k (that would make 5 + 5 pairs of mixed runs, not 10). The
    # reports carry no stored comparisons (as written before those fields): all are
    # recomputed from the rows.
    a = _fake_report(tmp_path / "a", 0, -0.01 * np.arange(1, 6))
    b = _fake_report(tmp_path / "b", 1, -0.01 * np.arange(6, 11), teacher=True)
    res = ce.pool_reports([a, b / "report.json"])
    p = res["pooled"]["gmra-gmr"]["random"]
    assert (p["n_pairs"], p["gmra_faster"], p["gmr_faster"], p["n_reports"]) == (10, 10, 0, 2)
    assert p["wilcoxon_p"] == pytest.approx(2 / 1024)
    # Per start: the same five starts in both reports, diffs averaged first:
    # (-0.01 - 0.06) / 2 = -0.035, ..., (-0.05 - 0.10) / 2 = -0.075; median -0.055; five
    # negatives -> p = 2 / 2^5.
    ps = res["per_start"]["gmra-gmr"]["random"]
    assert (ps["n_starts"], ps["n_pairs"], ps["gmra_faster"]) == (5, 5, 5)
    assert ps["median_diff_s"] == pytest.approx(-0.055)
    assert ps["wilcoxon_p"] == pytest.approx(2 / 32)
    assert res["pooled"]["gmra-gmr"]["centre"] is None
    assert [q["n_pairs"] for q in res["per_report"]["gmra-gmr"]["random"]] == [5, 5]
    assert res["success_rate"]["random"] == {"gmra": 1.0, "gmr": 1.0, "teacher": 1.0}
    assert [(r["seed"], r["n_teacher_runs"]) for r in res["reports"]] == [(0, 0), (1, 5)]
    # The verdict is recomputed from the rows, not read back: five GMRa wins of five give
    # Wilcoxon p = 2 / 32 > 0.05, a tie.
    assert [r["target"]["comparison"] for r in res["reports"]] == ["tie", "tie"]
    # Only report b has teacher runs: the teacher comparisons say so.
    pt = res["pooled"]["gmr-teacher"]["random"]
    assert (pt["n_pairs"], pt["teacher_faster"], pt["n_reports"]) == (5, 5, 1)
    assert res["per_report"]["gmr-teacher"]["random"][0] is None
    with pytest.raises(FileNotFoundError, match="no evaluation report"):
        ce.pool_reports([tmp_path / "missing"])
    with pytest.raises(ValueError, match="twice"):
        ce.pool_reports([a, a / "report.json"])
    other = _fake_report(tmp_path / "c", 2, [0.1], scenario="collaborative_lifting")
    with pytest.raises(ValueError, match="not a container_emptying"):
        ce.pool_reports([other])
    slow = _fake_report(tmp_path / "d", 3, [0.1], limit=60.0)
    with pytest.raises(ValueError, match="time limit"):
        ce.pool_reports([a, slow])


def test_pool_command_prints_the_tables_and_rejects_bad_input(tmp_path, capsys):
    a = _fake_report(tmp_path / "a", 0, -0.01 * np.arange(1, 6), teacher=True)
    assert ce._pool_main([str(a)]) == 0
    out = capsys.readouterr().out
    assert "| gmra − gmr | random | all pairs | 5 / 0 / 0 |" in out
    assert "| gmra − teacher | random | seed 0 | 0 / 5 / 0 |" in out
    assert ce._pool_main([]) == 2
    assert ce._pool_main([str(tmp_path / "missing")]) == 2
    assert "no evaluation report" in capsys.readouterr().err


def test_quick_evaluation_reports_the_centre_condition(small_config, small_models, tmp_path):
    from dataclasses import replace

    from lfd_drake.eval.report import EvalContext

    cfg = replace(small_config, n_centre=1)
    ctx = EvalContext(seed=0, n_trials=1, out_dir=tmp_path, progress=False)
    rep = ce.evaluate(cfg, small_models, ctx)
    m = rep.metrics
    for cond in ("trained", "random", "centre"):
        for d in ("gmra", "gmr", "teacher"):
            assert 0.0 <= m["success_rate"][cond][d] <= 1.0
            t = m["mean_time_to_empty_s_by_condition"][cond][d]
            assert t is None or 0.0 < t <= cfg.time_limit_s
            qd = m["time_to_empty_s_quantiles"][cond][d]
            assert 0.0 < qd["median"] <= qd["p90"] <= cfg.time_limit_s
        pc = m["paired_time_to_empty"][cond]
        assert pc["gmra_faster"] + pc["gmr_faster"] + pc["ties"] == pc["n_pairs"]
        for pol in ("gmra", "gmr"):  # each policy against the teacher, same start
            pt = m["paired_vs_teacher"][cond][pol]
            assert pt[f"{pol}_faster"] + pt["teacher_faster"] + pt["ties"] == pt["n_pairs"]
    assert m["paired_time_to_empty"]["centre"]["n_pairs"] == 1
    assert [r["driver"] for r in m["trials_centre"]] == ["gmra", "gmr", "teacher"]
    assert m["success_rate"]["centre"]["teacher"] == 1.0  # the teacher sees the ball
    assert "teacher success" in rep.markdown
    for row in m["trials_centre"]:
        assert np.hypot(*row["start_xy"]) <= m["centre_disc"]["radius_m"]
    assert set(m["mean_time_to_empty_s"]) == {"gmra", "gmr"}  # unchanged key
    assert "centre disc" in rep.markdown and "90th" in rep.markdown
    assert set(m["target"]) >= {"met", "comparison", "gmra_success_ok"}
    assert "Target" in rep.markdown and "Wilcoxon" in rep.markdown
    assert (tmp_path / "success_rates.png").stat().st_size > 1000
    assert (tmp_path / "time_to_empty.png").stat().st_size > 1000
    assert "time_to_empty.png" in rep.figures
