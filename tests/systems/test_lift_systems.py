"""Lifting systems through their ports: the controller, the wrist sensor on the station's
weld, the partner, the drawn partner figure, and the Context rule."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.lifting import AdmittanceLaw, AdmittanceParams, LiftingGMR
from lfd_drake.partners.lift_partner import PartnerParams


def _toy_model():
    return LiftingGMR(GMR.from_params(
        [0.5, 0.5], [[0.9, 0.2, -4.0], [0.9, 0.2, 5.0]],
        [np.diag([0.01, 0.01, 1.0])] * 2, component_source=[0, 1]), mode="joint")

def test_controller_system_ports_fixed_inputs():
    from lfd_drake.systems.learners.admittance import GMRAdmittanceController

    model = _toy_model()
    params = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005)
    sys_ = GMRAdmittanceController(model, params, x0=0.85)
    names = [sys_.get_output_port(i).get_name() for i in range(sys_.num_output_ports())]
    assert {"reference_velocity", "desired_state", "role_split", "log_likelihood",
            "fault"} <= set(names)
    ctx = sys_.CreateDefaultContext()
    sys_.GetInputPort("position").FixValue(ctx, [0.85])
    sys_.GetInputPort("velocity").FixValue(ctx, [0.1])
    sys_.GetInputPort("wrist_force").FixValue(ctx, [5.0])

    def tick():
        new = sys_.EvalUniquePeriodicDiscreteUpdate(ctx)
        for i in range(new.num_groups()):
            ctx.SetDiscreteState(i, new.get_vector(i).CopyToVector())

    tick()
    law = AdmittanceLaw(model, params)
    want = law.step(law.initial_state(), 0.85, 0.1, 5.0)
    assert sys_.GetOutputPort("reference_velocity").Eval(ctx)[0] == pytest.approx(want[0])
    np.testing.assert_allclose(sys_.GetOutputPort("law_state").Eval(ctx), want, rtol=1e-12)
    split = sys_.GetOutputPort("role_split").Eval(ctx)
    assert split[0] == pytest.approx(want[2]) and split.sum() == pytest.approx(1.0)
    assert split[1] > 0.99  # F > 0 while moving up: robot follows
    assert sys_.GetOutputPort("fault").Eval(ctx)[0] == 0.0
    # desired state for the inner loop: [x_ref = x0 + dt xd*, xd*]
    np.testing.assert_allclose(sys_.GetOutputPort("desired_state").Eval(ctx),
                               [0.85 + 0.005 * want[0], want[0]], rtol=1e-12)
    held = want[0]
    sys_.GetInputPort("wrist_force").FixValue(ctx, [np.inf])
    tick()
    assert sys_.GetOutputPort("fault").Eval(ctx)[0] == 1.0
    assert sys_.GetOutputPort("reference_velocity").Eval(ctx)[0] == pytest.approx(held)
    with pytest.raises(TypeError):
        GMRAdmittanceController(model.gmr, params)

def test_wrist_sensor_reads_weld_force():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from lfd_drake.systems.partners.lift import LiftPartner
    from lfd_drake.systems.sensors.wrist_force import WristSensor
    from lfd_drake.systems.stations.lift import GRAVITY, build_lift_plant

    b = DiagramBuilder()
    h = build_lift_plant(b, 5e-3, hand_mass=1.0, sampled_outputs=False)
    plant = h.plant
    src = b.AddSystem(ConstantVectorSource([0.8, 0.0]))
    b.Connect(src.get_output_port(), plant.get_desired_state_input_port(h.rig))
    sensor = b.AddSystem(WristSensor(h.weld, h.beam_mass, np.random.default_rng(0), force_noise=0.0,
                                     position_noise=0.0, velocity_noise=0.0))
    b.Connect(plant.get_state_output_port(h.rig), sensor.GetInputPort("rig_state"))
    b.Connect(plant.get_reaction_forces_output_port(), sensor.GetInputPort("reaction_forces"))
    b.Connect(plant.get_generalized_acceleration_output_port(h.rig),
              sensor.GetInputPort("rig_acceleration"))
    extra = 6.0  # the partner pulls 6 N more than their share
    person = b.AddSystem(LiftPartner(PartnerParams(behaviour="follower", cue_force=extra,
                                                   cue_time=100.0, delay=0.0, tremor=0.0,
                                                   follower_damping=1e-6,
                                                   follower_damping_min=1e-6),
                                     h.hand.index(), (0.5 * h.beam_mass + 1.0) * GRAVITY,
                                     0.8, np.random.default_rng(1)))
    b.Connect(plant.get_state_output_port(h.rig), person.GetInputPort("rig_state"))
    b.Connect(person.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port())
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(1.0)
    f = sensor.GetOutputPort("wrist_force").Eval(sensor.GetMyContextFromRoot(sim.get_context()))
    assert f[0] == pytest.approx(extra, abs=0.3)

def _figure_rig(height_m=1.75, recording=None):
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.systems.partners.lift import add_partner_figure
    from lfd_drake.systems.stations.lift import build_lift_plant

    builder = DiagramBuilder()
    h = build_lift_plant(builder)
    f = add_partner_figure(builder, h, height_m)
    if recording is not None:
        recording.add_to_builder(builder, h.scene_graph)
    diagram = builder.Build()
    return diagram, h, f

def _hand_and_shoulder(f, q):
    vis = f["plant"]
    ctx = vis.CreateDefaultContext()
    vis.SetPositions(ctx, q)
    flex = vis.GetJointByName("right_shoulder_flex", f["instance"])
    p_S = flex.frame_on_parent().CalcPoseInWorld(ctx).translation()
    return f["hand_frame"].CalcPoseInWorld(ctx).translation(), p_S

@pytest.mark.parametrize("height_m", [1.55, 1.75, 1.95])
def test_partner_figure_arm_ik_reaches_the_beam_end(height_m):
    """The drawn partner's hand frame (forward kinematics of the posed human model) lands
    within 1 mm of reachable targets in the arm's plane; unreachable ones get the straight
    arm pointing at them. The figure adds no proximity geometry and no degree of freedom to
    the simulated plant."""
    from pydrake.geometry import Role

    from lfd_drake.systems.partners.lift import partner_arm_ik

    diagram, h, f = _figure_rig(height_m)
    fig = f["figure"]
    end0 = h.plant.GetFrameByName("end_human", h.beam).CalcPoseInWorld(
        h.plant.CreateDefaultContext()).translation()
    # the start pose and the lifted beam (start + up to 0.35 m) are within reach of an
    # upright person of 1.55-1.75 m (a taller one cannot reach 0.8 m without bending down)
    for dz in np.linspace(0.0, 0.35, 8) if height_m <= 1.75 else ():
        target = end0 + [0.0, 0.0, dz]
        p_H, _ = _hand_and_shoulder(f, fig.positions_for(target))
        assert np.linalg.norm(p_H - target) < 1e-3
    # through the ports: the figure follows the simulated plant's beam
    context = diagram.CreateDefaultContext()
    plant = h.plant
    plant_ctx = plant.GetMyMutableContextFromRoot(context)
    for z in (0.8, 0.95, 1.1):
        plant.SetPositions(plant_ctx, h.rig, [z])
        q = fig.get_output_port(0).Eval(fig.GetMyContextFromRoot(context))
        p_H, _ = _hand_and_shoulder(f, q)
        p_E = plant.GetFrameByName("end_human", h.beam).CalcPoseInWorld(
            plant_ctx).translation()
        assert p_E[2] == pytest.approx(z)
        if height_m <= 1.75:
            assert np.linalg.norm(p_H - p_E) < 1e-3
    rng = np.random.default_rng([3, 1])
    _, p_S = _hand_and_shoulder(f, fig.positions_for(end0))
    reach = f["figure"]._f["l_upper"] + f["figure"]._f["l_lower"]
    for _ in range(20):  # random reachable targets in the arm's plane
        ang, d = rng.uniform(-0.3, 2.5), rng.uniform(0.45, 0.99) * reach
        target = p_S + d * np.array([-np.sin(ang), 0.0, -np.cos(ang)])
        p_H, _ = _hand_and_shoulder(f, fig.positions_for(target))
        assert np.linalg.norm(p_H - target) < 1e-3
    for d in (1.1, 1.5, 3.0):  # unreachable: straight arm towards the target
        for ang in (0.3, 1.2, 2.0):
            u = np.array([-np.sin(ang), 0.0, -np.cos(ang)])
            q = fig.positions_for(p_S + d * reach * u)
            assert q[f["figure"]._f["i_elbow"]] == pytest.approx(0.0, abs=1e-9)
            p_H, _ = _hand_and_shoulder(f, q)
            np.testing.assert_allclose(p_H - p_S, reach * u, atol=1e-6)
    # the planar IK itself: too far -> straight, reachable flag
    q1, q2, ok = partner_arm_ik(2.0, 0.0, 0.3, 0.3)
    assert not ok and q2 == 0.0 and q1 == pytest.approx(np.pi / 2)
    q1, q2, ok = partner_arm_ik(0.3, -0.3, 0.3, 0.3)
    assert ok and q2 > 0.0
    inspector = h.scene_graph.model_inspector()
    vis = f["plant"]
    n_proximity = sum(
        inspector.NumGeometriesForFrameWithRole(vis.GetBodyFrameIdOrThrow(b), Role.kProximity)
        for b in vis.GetBodyIndices(f["instance"]))
    assert n_proximity == 0
    assert h.plant.num_positions() == 1 and h.plant.num_velocities() == 1

def test_partner_figure_is_drawn_in_recordings():
    from lfd_drake.systems.recording import Recording

    with Recording() as rec:
        diagram, h, f = _figure_rig(1.75, recording=rec)
        context = diagram.CreateDefaultContext()
        diagram.ForcedPublish(context)
        assert rec.meshcat.HasPath("/drake/visualizer/partner_figure")
        assert "partner_figure" not in rec.shown_instances(h.plant)  # not a simulated body


def _advance_cloned(system_factory, fix_inputs, n_before=7, n_after=9):
    """Runs ``n_before`` periodic updates, clones the context, then runs ``n_after`` more on
    both; returns the two sequences of discrete states after each update."""
    sys_ = system_factory()
    ctx = sys_.CreateDefaultContext()
    fix_inputs(sys_, ctx)

    def tick(c):
        new = sys_.EvalUniquePeriodicDiscreteUpdate(c)
        for i in range(new.num_groups()):
            c.SetDiscreteState(i, new.get_vector(i).CopyToVector())
        c.SetTime(c.get_time() + 0.005)
        return np.concatenate([new.get_vector(i).CopyToVector()
                               for i in range(new.num_groups())])

    for _ in range(n_before):
        tick(ctx)
    clone = ctx.Clone()
    a = [tick(ctx) for _ in range(n_after)]
    b = [tick(clone) for _ in range(n_after)]
    return np.array(a), np.array(b)


def test_context_clone_mid_run_replays_identically():
    """The Context rule: every mutable state of the controller, the wrist sensor, the
    partner and the teacher (filter state, latches, forward variable, the generators) lives
    in the Context, so a context cloned mid-run and advanced again gives the same outputs
    bit for bit."""
    from pydrake.multibody.math import SpatialForce

    from lfd_drake.systems.learners.admittance import GMRAdmittanceController
    from lfd_drake.systems.partners.lift import LiftPartner, TeleopTeacher
    from lfd_drake.systems.sensors.wrist_force import WristSensor

    model = _toy_model()
    hmm = (np.array([0.5, 0.5]), np.array([[0.9, 0.1], [0.2, 0.8]]))
    params = AdmittanceParams(guard=True, guard_threshold=-10.0, guard_engage_nats=5.0)

    def fix_ctrl(s, c):
        for name, v in (("position", 0.85), ("velocity", 0.1), ("wrist_force", -30.0)):
            s.GetInputPort(name).FixValue(c, [v])

    for kw in ({}, {"hmm": hmm}):
        a, b = _advance_cloned(lambda kw=kw: GMRAdmittanceController(model, params, x0=0.85,
                                                                     **kw), fix_ctrl)
        np.testing.assert_array_equal(a, b)
        assert np.ptp(a[:, 0]) > 0.0  # the state moves

    def fix_sensor(s, c):
        s.GetInputPort("rig_state").FixValue(c, [0.8, 0.0])
        s.GetInputPort("reaction_forces").FixValue(
            c, [SpatialForce(np.zeros(3), np.array([0.0, 0.0, -12.0]))])
        s.GetInputPort("rig_acceleration").FixValue(c, [0.0])

    a, b = _advance_cloned(
        lambda: WristSensor(0, 2.5, np.random.default_rng(3), force_cutoff_hz=20.0), fix_sensor)
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, 2]) > 0.0  # noisy force samples
    person = PartnerParams(behaviour="leader", delay=0.0, tremor=0.5)

    def fix_partner(s, c):
        s.GetInputPort("rig_state").FixValue(c, [0.8, 0.0])

    from pydrake.multibody.tree import BodyIndex

    a, b = _advance_cloned(
        lambda: LiftPartner(person, BodyIndex(1), 20.0, 0.8, np.random.default_rng(4)), fix_partner)
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, 0]) > 0.0
    # The teacher's tremor generator is in its Context too.
    def fix_teacher(s, c):
        s.GetInputPort("device_state").FixValue(c, [0.01, 0.02])
        s.GetInputPort("wrist_force").FixValue(c, [3.0])

    a, b = _advance_cloned(lambda: TeleopTeacher(True, 0.8, 3, 1, np.random.default_rng(6),
                                                 tremor=0.5), fix_teacher)
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, -2]) > 0.0  # the device force carries the tremor
    # The generator in the Context draws exactly what the given generator itself would, and
    # leaves the caller's untouched.
    own_rng, ref = np.random.default_rng(3), np.random.default_rng(3)
    before = own_rng.bit_generator.state
    sensor = WristSensor(0, 2.5, own_rng)
    ctx = sensor.CreateDefaultContext()
    fix_sensor(sensor, ctx)
    out = []
    for _ in range(5):
        new = sensor.EvalUniquePeriodicDiscreteUpdate(ctx)
        for i in range(new.num_groups()):
            ctx.SetDiscreteState(i, new.get_vector(i).CopyToVector())
        out.append(sensor.GetOutputPort("measurement").Eval(ctx).copy())
    draws = np.array([ref.standard_normal(3) for _ in range(5)])
    out = np.array(out)
    np.testing.assert_array_equal(out[:, 0], 0.8 + 2e-4 * draws[:, 0])
    np.testing.assert_array_equal(out[:, 1], 0.0 + 2e-3 * draws[:, 1])
    assert own_rng.bit_generator.state == before


def test_lift_station_wires_the_wrist_sensor():
    """``add_lift_station`` adds the plant and the ``wrist_sensor`` wired to its weld; at
    rest with the partner holding exactly their share the tared force is ~0."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from lfd_drake.systems.partners.lift import LiftPartner
    from lfd_drake.systems.stations.lift import GRAVITY, LiftStation, add_lift_station

    b = DiagramBuilder()
    h = add_lift_station(b, rng=np.random.default_rng(0), force_noise=0.0, sampled_outputs=False)
    assert isinstance(h, LiftStation) and h.sensor.get_name() == "wrist_sensor"
    src = b.AddSystem(ConstantVectorSource([0.8, 0.0]))
    b.Connect(src.get_output_port(), h.plant.get_desired_state_input_port(h.rig))
    person = b.AddSystem(LiftPartner(PartnerParams(behaviour="follower", cue_force=0.0,
                                                   delay=0.0, tremor=0.0),
                                     h.hand.index(), (0.5 * h.beam_mass + 1.0) * GRAVITY,
                                     0.8, np.random.default_rng(1)))
    b.Connect(h.rig_state, person.GetInputPort("rig_state"))
    b.Connect(person.GetOutputPort("spatial_forces"),
              h.plant.get_applied_spatial_force_input_port())
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.5)
    ctx = h.sensor.GetMyContextFromRoot(sim.get_context())
    x, xd, f = h.sensor.GetOutputPort("measurement").Eval(ctx)
    assert x == pytest.approx(0.8, abs=2e-3) and abs(f) < 0.5


def test_controller_system_runs_the_uncertainty_aware_law_through_its_ports():
    """``law=`` puts the uncertainty-aware law in the same system: far outside the data its
    ``guard_alpha`` (the trust weight) falls, its law_state equals the law's own step."""
    from lfd_drake.learning.lifting.blend import TrustCalibration, UncertaintyAwareLaw
    from lfd_drake.systems.learners.admittance import GMRAdmittanceController

    model = _toy_model()
    params = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005)
    cal = TrustCalibration(loglik_in=-8.0, loglik_width=20.0, var_in=0.02, var_out=0.08,
                           damping=60.0, max_jerk=10.0, recover_tau=0.5, fall_tau=0.1)
    law = UncertaintyAwareLaw(model, params, cal)
    sys_ = GMRAdmittanceController(model, params, x0=0.85, law=law)
    assert sys_.law is law
    ctx = sys_.CreateDefaultContext()
    for name, v in (("position", 1.6), ("velocity", -0.3), ("wrist_force", 30.0)):
        sys_.GetInputPort(name).FixValue(ctx, [v])
    new = sys_.EvalUniquePeriodicDiscreteUpdate(ctx)
    for i in range(new.num_groups()):
        ctx.SetDiscreteState(i, new.get_vector(i).CopyToVector())
    want = law.step(law.initial_state(), 1.6, -0.3, 30.0)
    np.testing.assert_array_equal(sys_.GetOutputPort("law_state").Eval(ctx), want)
    # the weight falls by the hand-over's jerk bound J dt / |P| (P = kv (F / B_c - xd))
    passive = 12.0 * (30.0 / 60.0 + 0.3)
    assert sys_.GetOutputPort("guard_alpha").Eval(ctx)[0] == pytest.approx(
        1.0 - 10.0 * 0.005 / passive)
    with pytest.raises(TypeError):
        GMRAdmittanceController(model, AdmittanceParams(dt=0.01), law=law)
