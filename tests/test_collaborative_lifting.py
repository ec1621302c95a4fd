"""Collaborative lifting: GMR numbers, the controller system through its ports, the guard,
fault handling, partners and a short evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.lifting import (
    LEADER,
    AdmittanceLaw,
    AdmittanceParams,
    LiftingGMR,
    PartnerParams,
    fit_role_mixture,
    load_lifting_model,
    min_jerk,
    partner_force,
    sample_partner,
    save_lifting_model,
)
from lfd_drake.learning.random import make_rng


def _random_mixture(rng, k=4):
    means = rng.normal(0.0, 1.0, (k, 3)) * [0.1, 0.1, 3.0] + [0.95, 0.1, 0.0]
    covs = []
    for _ in range(k):
        a = rng.normal(0.0, 1.0, (3, 3)) * [0.05, 0.05, 1.5]
        covs.append(a @ a.T + np.diag([1e-3, 1e-3, 0.1]))
    w = rng.uniform(0.5, 1.5, k)
    return GMR.from_params(w / w.sum(), means, np.array(covs),
                           component_source=np.arange(k) % 2)


def test_single_gaussian_conditional_mean_and_variance():
    mu = np.array([1.0, 0.2, -3.0])
    cov = np.array([[0.04, 0.01, -0.2], [0.01, 0.09, 0.3], [-0.2, 0.3, 4.0]])
    model = LiftingGMR(GMR.from_params([1.0], mu[None], cov[None]), mode="input")
    x, xd, f = 1.1, 0.05, -2.0
    q = model.query(x, xd, f)
    ii = [0, 2]
    s_ii = cov[np.ix_(ii, ii)]
    a = cov[1, ii] @ np.linalg.inv(s_ii)
    assert q["xd_hat"] == pytest.approx(mu[1] + a @ (np.array([x, f]) - mu[ii]), abs=1e-12)
    assert q["xd_var"] == pytest.approx(cov[1, 1] - a @ cov[ii, 1], abs=1e-12)
    jj = [1, 2]
    b = cov[0, jj] @ np.linalg.inv(cov[np.ix_(jj, jj)])
    assert q["x_hat"] == pytest.approx(mu[0] + b @ (np.array([xd, f]) - mu[jj]), abs=1e-12)
    # one component: the joint weighting gives the same conditional means
    qj = LiftingGMR(model.gmr, mode="joint").query(x, xd, f)
    assert qj["xd_hat"] == pytest.approx(q["xd_hat"], abs=1e-12)
    from scipy.stats import multivariate_normal

    assert q["log_likelihood"] == pytest.approx(
        multivariate_normal(mu, cov).logpdf([x, xd, f]), abs=1e-10)


def test_gmr_matches_gmr_package_on_random_mixture():
    from gmr import GMM

    rng = make_rng(5)
    g = _random_mixture(rng)
    ref = GMM(n_components=4, priors=g.weights_, means=g.means_, covariances=g.covariances_)
    model = LiftingGMR(g, mode="input")
    pts = g.means_[rng.integers(0, 4, 20)] + rng.normal(0, 1, (20, 3)) * [0.05, 0.05, 1.0]
    want_v = ref.predict(np.array([0, 2]), pts[:, [0, 2]])[:, 0]
    want_x = ref.predict(np.array([1, 2]), pts[:, [1, 2]])[:, 0]
    got = [model.query(*p) for p in pts]
    np.testing.assert_allclose([q["xd_hat"] for q in got], want_v, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose([q["x_hat"] for q in got], want_x, rtol=1e-9, atol=1e-12)
    # conditional variance against gmr's condition() (moment-matched mixture) per sample
    for p, q in zip(pts[:5], got[:5], strict=True):
        mvn = ref.condition(np.array([0, 2]), p[[0, 2]]).to_mvn()
        assert q["xd_hat"] == pytest.approx(mvn.mean[0], rel=1e-9)
        assert q["xd_var"] == pytest.approx(mvn.covariance[0, 0], rel=1e-7)


def test_tick_fast_path_equals_query():
    """The per-tick (5K x 10) mat-vec path gives the same numbers as the reference query."""
    rng = make_rng(6)
    g = _random_mixture(rng)
    pts = g.means_[rng.integers(0, 4, 50)] + rng.normal(0, 1, (50, 3)) * [0.1, 0.1, 3.0]
    w = rng.dirichlet(np.ones(4))
    for mode in ("input", "joint", "mixed"):
        model = LiftingGMR(g, mode=mode)
        for p in pts:
            q = model.query(*p)
            t = model.tick(*p)
            np.testing.assert_allclose(t, [q["xd_hat"], q["x_hat"], q["p_leader"],
                                           q["log_likelihood"]], rtol=1e-9, atol=1e-9)
            qw = model.query(*p, weights=w)
            tw = model.tick(*p, weights=w)
            assert tw[0] == pytest.approx(qw["xd_hat"], abs=1e-10)
            assert tw[1] == pytest.approx(qw["x_hat"], abs=1e-10)
        np.testing.assert_allclose(model.log_likelihood_many(pts),
                                   [model.log_likelihood(p) for p in pts], rtol=1e-12)


def test_role_split_and_merge_priors():
    rng = make_rng(1)
    lead = [np.column_stack([np.linspace(0.8, 1.1, 200), rng.normal(0.2, 0.02, 200),
                             rng.normal(-4, 0.5, 200)])]
    foll = [np.column_stack([np.linspace(0.8, 1.1, 200), rng.normal(0.2, 0.02, 200),
                             rng.normal(5, 0.5, 200)])]
    g = fit_role_mixture(lead, foll, n_components=2, random_state=0)
    assert g.weights_[g.component_source_ == LEADER].sum() == pytest.approx(0.5)
    m = LiftingGMR(g, mode="joint")
    assert m.query(0.95, 0.2, -4.0)["p_leader"] > 0.99
    assert m.query(0.95, 0.2, 5.0)["p_leader"] < 0.01


def test_too_few_samples_and_degenerate_data():
    few = [np.zeros((2, 3)) + [0.8, 0.0, 0.0]]
    with pytest.raises(ValueError, match="fewer samples"):
        fit_role_mixture(few, few, n_components=3)
    with pytest.raises(ValueError, match="empty"):
        fit_role_mixture([], few, n_components=1)
    # constant columns (degenerate covariance) are regularised and stay usable
    flat = [np.column_stack([np.full(50, 0.8), np.zeros(50), np.linspace(-1, 1, 50)])]
    g = fit_role_mixture(flat, flat, n_components=1, covariance_reg=1e-5)
    q = LiftingGMR(g).query(0.8, 0.0, 0.3)
    assert np.isfinite(q["xd_hat"]) and np.isfinite(q["log_likelihood"])


def _toy_model():
    return LiftingGMR(GMR.from_params(
        [0.5, 0.5], [[0.9, 0.2, -4.0], [0.9, 0.2, 5.0]],
        [np.diag([0.01, 0.01, 1.0])] * 2, component_source=[0, 1]), mode="joint")


def test_admittance_law_eq4_and_fault_policy():
    model = _toy_model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=100.0)
    law = AdmittanceLaw(model, p)
    s0 = law.initial_state()
    s1 = law.step(s0, 0.85, 0.1, 5.0)
    q = model.query(0.85, 0.1, 5.0)
    acc = 4.0 * (q["x_hat"] - 0.85) + 12.0 * (q["xd_hat"] - 0.1)
    assert s1[0] == pytest.approx(0.005 * acc)
    assert s1[1] == 0.0
    s2 = law.step(s1, 0.85, 0.1, np.nan)  # hold and flag
    assert s2[1] == 1.0 and s2[0] == s1[0]
    s3 = law.step(s2, 0.85, 0.1, 5.0)  # recover
    assert s3[1] == 0.0 and s3[0] != s2[0]
    with pytest.raises(ValueError):
        AdmittanceParams(kp=-1.0)


def test_guard_latch_blend_and_hysteresis():
    """The guard engages only on a sustained drop, blends smoothly, releases with hysteresis,
    and leaves the controller bit-identical while it never engages."""
    model = _toy_model()
    thr = -10.0
    p = AdmittanceParams(guard=True, guard_threshold=thr, guard_engage_s=0.05,
                         guard_release_nats=5.0, guard_release_s=0.1, guard_tau=0.05,
                         max_accel=1e3)
    assert (p.engage_ticks, p.release_ticks) == (10, 20)
    law = AdmittanceLaw(model, p)
    plain = AdmittanceLaw(model, AdmittanceParams(max_accel=1e3))
    # log p at F = 5 (a component mean) is high; at F = 9 it is inside the release band
    # (thr < log p < thr + 5); at F = -40 it is far below the threshold.
    assert model.log_likelihood([0.9, 0.2, 5.0]) > thr + 5.0
    assert thr < model.log_likelihood([0.9, 0.2, 9.0]) < thr + 5.0
    ood = (0.95, 0.25, -40.0)
    # 9 out-of-distribution ticks (one short of the window), then back: never engages, and
    # the trajectory equals the unguarded law's exactly
    s, u = law.initial_state(), plain.initial_state()
    for k in range(30):
        row = ood if k < 9 else (0.9, 0.2, 5.0)
        s, u = law.step(s, *row), plain.step(u, *row)
        assert s[4] == 1.0 and s[8] == 0.0
        assert s[0] == u[0]
    # a sustained drop engages on the 10th tick; alpha then decays as (1 - dt/tau)^n
    s = law.initial_state()
    for _ in range(10):
        s = law.step(s, *ood)
    assert s[8] == 1.0 and s[4] == pytest.approx(0.9)
    for _ in range(60):
        s = law.step(s, *ood)
    assert s[4] == pytest.approx(0.9 ** 61, rel=1e-9) and s[4] < 0.01
    assert s[0] < 0.0  # yields downwards like a damper (F / B_c < 0), no push up
    u = plain.initial_state()
    for _ in range(70):
        u = plain.step(u, *ood)
    # the unguarded law only follows its own (learned) target, the guard yields much faster
    assert u[4] == 1.0 and u[0] == pytest.approx(70 * 0.005 * (4.0 * (0.9 - 0.95)
                                                              + 12.0 * (0.2 - 0.25)))
    assert s[0] < u[0] - 0.2
    # inside the release band (above the threshold, below threshold + 5 nats): stays on
    for _ in range(100):
        s = law.step(s, 0.9, 0.2, 9.0)
    assert s[8] == 1.0 and s[4] < 0.01
    # well inside the data for 20 ticks: released, alpha climbs back to exactly 1
    for k in range(20):
        s = law.step(s, 0.9, 0.2, 5.0)
        assert s[8] == (0.0 if k == 19 else 1.0)
    for _ in range(200):
        s = law.step(s, 0.9, 0.2, 5.0)
    assert s[4] == 1.0
    # quiet release: at rest with no force, far from the data (log p < threshold), the
    # guard lets go after guard_release_s only if the quiet condition is enabled
    rest = (1.3, 0.0, 0.5)
    assert model.log_likelihood(rest) < thr
    quiet = AdmittanceLaw(model, AdmittanceParams(**{**p.__dict__, "guard_quiet_force": 2.0,
                                                     "guard_quiet_speed": 0.03}))
    for lw in (law, quiet):
        s = lw.initial_state()
        for _ in range(10):
            s = lw.step(s, *ood)
        assert s[8] == 1.0
        for _ in range(20):
            s = lw.step(s, *rest)
        assert s[8] == (0.0 if lw is quiet else 1.0)


def test_cusum_engage_level_and_evidence_rule():
    """The CUSUM level is the largest accumulated deficit of any held-out sequence; the
    guard engages on one sample hundreds of nats out, not on a few slightly-low ones."""
    from lfd_drake.learning.lifting import cusum_engage_level

    thr = -10.0
    seqs = [np.array([0.0, -12.0, -13.0, 0.0, -11.0]), np.array([-9.0, -10.5, 5.0])]
    # first: 2, 2 + 3 = 5, back to 0, then 1; second: 0, 0.5 -> max 5
    assert cusum_engage_level(seqs, thr) == pytest.approx(5.0, rel=1e-8)
    assert cusum_engage_level([np.zeros(5)], thr) == 1.0  # never below: one nat
    with pytest.raises(ValueError):
        cusum_engage_level([np.array([np.nan])], thr)
    model = _toy_model()
    p = AdmittanceParams(guard=True, guard_threshold=thr, guard_engage_nats=50.0,
                         guard_tau=0.05, max_accel=1e3)
    law = AdmittanceLaw(model, p)
    plain = AdmittanceLaw(model, AdmittanceParams(max_accel=1e3))
    mild = (0.9, 0.2, 11.0)  # a few nats below the threshold
    deficit = thr - model.log_likelihood(mild)
    assert 0.0 < deficit < 10.0
    n_mild = int(50.0 // deficit)  # accumulates to just under the level
    s, u = law.initial_state(), plain.initial_state()
    for k in range(n_mild + 40):
        row = mild if k < n_mild else (0.9, 0.2, 5.0)
        s, u = law.step(s, *row), plain.step(u, *row)
        assert s[8] == 0.0 and s[4] == 1.0 and s[0] == u[0]
    assert s[9] == 0.0  # the statistic drains back to zero inside the data
    # one sample of an abrupt departure (hundreds of nats) engages at once
    ood = (0.95, 0.25, -40.0)
    assert thr - model.log_likelihood(ood) > 50.0
    s = law.step(law.initial_state(), *ood)
    assert s[8] == 1.0 and s[4] == pytest.approx(0.9)


def test_guard_blend_is_rate_limited():
    """alpha moves by at most dt / guard_tau per tick, engaging and releasing."""
    model = _toy_model()
    p = AdmittanceParams(guard=True, guard_threshold=-10.0, guard_engage_nats=1.0,
                         guard_release_s=0.05, guard_tau=0.08, max_accel=1e3)
    law = AdmittanceLaw(model, p)
    s = law.initial_state()
    alphas = [s[4]]
    for k in range(500):  # out, in, out, then in for 200 ticks
        row = (0.95, 0.25, -40.0) if k < 100 or 200 <= k < 300 else (0.9, 0.2, 5.0)
        s = law.step(s, *row)
        alphas.append(s[4])
    steps = np.abs(np.diff(alphas))
    assert steps.max() <= p.dt / p.guard_tau + 1e-12
    assert min(alphas) < 0.01 and alphas[-1] == 1.0  # it did engage and release fully


def test_guard_silent_on_held_out_demonstration_replay(quick_models):
    """New teleoperated lifts (not used for fitting) replayed through the guarded law: the
    guard never engages; the same law engages on the quick evaluation's abrupt stop (see
    test_quick_evaluation_metrics)."""
    from lfd_drake.learning.lifting import AdmittanceLaw as Law
    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg, models = quick_models
    assert models.guard_engage_nats > 0.0
    teach = [PartnerParams(**d) for d in models.demo_stats["teaching_partners"]]
    law = Law(models.lifting_gmr(cfg.gmr_mode), cl.controller_params(cfg, models, guard=True))
    rng = make_rng(77)
    for j, lead in ((0, True), (1, False)):
        person = sample_partner(rng, "follower" if lead else "leader", base=teach[j])
        tr = cl.simulate(cfg, partner=person, seed=1234 + j, teacher_lead=lead,
                         teacher_params=cl.TEACHER)
        s = law.initial_state()
        for row in cl._trim(tr):
            s = law.step(s, *row)
            assert s[8] == 0.0 and s[4] == 1.0


def test_guard_threshold_from_held_out_partners():
    from lfd_drake.learning.lifting import guard_threshold, heldout_loglik

    rng = make_rng(4)

    def lift(shift):
        n = 150
        return np.column_stack([np.linspace(0.8, 1.1, n), rng.normal(0.2, 0.02, n),
                                rng.normal(shift, 0.5, n)])

    lead = [lift(-4.0), lift(-4.0), lift(-3.0), lift(-3.0)]  # partner 0 twice, partner 1 twice
    foll = [lift(4.0), lift(4.0), lift(5.0), lift(5.0)]
    groups = {"leader": [0, 0, 1, 1], "follower": [0, 0, 1, 1]}
    held = heldout_loglik(lead, foll, groups, (1, 1), random_state=0)
    assert held.shape == (8 * 150,)
    full = LiftingGMR(fit_role_mixture(lead, foll, n_components=1, random_state=0),
                      mode="joint")
    insample = full.log_likelihood_many(np.concatenate(lead + foll))
    np.testing.assert_allclose(insample[:5], [full.log_likelihood(r) for r in lead[0][:5]])
    # a partner the model never saw looks less likely than the training lifts
    assert guard_threshold(held, 0.01) < guard_threshold(insample, 0.01) - 1.0
    assert guard_threshold(held, 0.01, margin=2.0) == pytest.approx(
        np.quantile(held, 0.01) - 2.0)
    with pytest.raises(ValueError, match="two groups"):
        heldout_loglik(lead, foll, {"leader": [0] * 4, "follower": [0] * 4}, (1, 1))


def test_controller_system_ports_fixed_inputs():
    from lfd_drake.systems.lifting import GMRAdmittanceController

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

    from lfd_drake.systems.lifting import GRAVITY, LiftPartner, WristSensor, build_lift_plant

    b = DiagramBuilder()
    h = build_lift_plant(b, 5e-3, hand_mass=1.0, sampled_outputs=False)
    plant = h["plant"]
    src = b.AddSystem(ConstantVectorSource([0.8, 0.0]))
    b.Connect(src.get_output_port(), plant.get_desired_state_input_port(h["rig"]))
    sensor = b.AddSystem(WristSensor(h["weld"], h["beam_mass"], make_rng(0), force_noise=0.0,
                                     position_noise=0.0, velocity_noise=0.0))
    b.Connect(plant.get_state_output_port(h["rig"]), sensor.GetInputPort("rig_state"))
    b.Connect(plant.get_reaction_forces_output_port(), sensor.GetInputPort("reaction_forces"))
    b.Connect(plant.get_generalized_acceleration_output_port(h["rig"]),
              sensor.GetInputPort("rig_acceleration"))
    extra = 6.0  # the partner pulls 6 N more than their share
    person = b.AddSystem(LiftPartner(PartnerParams(behaviour="follower", cue_force=extra,
                                                   cue_time=100.0, delay=0.0, tremor=0.0,
                                                   follower_damping=1e-6,
                                                   follower_damping_min=1e-6),
                                     h["hand"].index(), (0.5 * h["beam_mass"] + 1.0) * GRAVITY,
                                     0.8, make_rng(1)))
    b.Connect(plant.get_state_output_port(h["rig"]), person.GetInputPort("rig_state"))
    b.Connect(person.GetOutputPort("spatial_forces"), plant.get_applied_spatial_force_input_port())
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(1.0)
    f = sensor.GetOutputPort("wrist_force").Eval(sensor.GetMyContextFromRoot(sim.get_context()))
    assert f[0] == pytest.approx(extra, abs=0.3)


def test_partner_models():
    assert min_jerk(0.0, 0.0, 2.0, 0.8, 1.1)[0] == pytest.approx(0.8)
    assert min_jerk(1.0, 0.0, 2.0, 0.8, 1.1)[1] == pytest.approx(0.3 / 2.0 * 1.875)
    p = PartnerParams(behaviour="follower", cue_force=0.0, follower_damping=80.0,
                      follower_damping_min=20.0, damping_speed=0.1, delay=0.0)
    f, _ = partner_force(p, np.array([-1, np.nan, np.nan]), 1.0, 0.9, 0.2, 0.8)
    assert f == pytest.approx(-(20.0 + 60.0 * np.exp(-2.0)) * 0.2)
    a = sample_partner(make_rng(3), "double_switch")
    b = sample_partner(make_rng(3), "double_switch")
    assert a == b and len(a.switch_times) == 2 and a.switch_times[0] < a.switch_times[1]
    with pytest.raises(ValueError):
        PartnerParams(behaviour="dancing")


def test_model_file_roundtrip(tmp_path):
    """The file keeps the mixture, the HMM and the whole guard calibration (threshold, CUSUM
    engage level, goal height); format-1 files (threshold only) still load."""
    from lfd_drake.learning.lifting import LIFTING_FORMAT, GuardCalibration
    from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

    g = _random_mixture(make_rng(2))
    hmm = (np.full(4, 0.25), np.full((4, 4), 0.25))
    guard = GuardCalibration(-3.5, 41.25, 1.1)
    path = save_lifting_model(tmp_path / "lift", g, hmm, guard,
                              extra_params={"note": [1, 2]},
                              extra_arrays={"demo": np.arange(6.0).reshape(2, 3)})
    f = load_lifting_model(path)
    g2, hmm2, guard2, extra = f  # a named 4-tuple
    assert f.gmr is g2 and f.guard is guard2
    np.testing.assert_allclose(g2.means_, g.means_)
    np.testing.assert_array_equal(g2.component_source_, g.component_source_)
    assert guard2 == guard and hmm2[1].shape == (4, 4)
    assert extra["params"] == {"note": [1, 2]}
    np.testing.assert_array_equal(extra["arrays"]["demo"], np.arange(6.0).reshape(2, 3))
    arrays, params = load_arrays(path, "LiftingModel")
    assert params["lifting_format"] == LIFTING_FORMAT and params["guard_engage_nats"] == 41.25
    # no goal height: stored as JSON null, read back as nan
    f = load_lifting_model(save_lifting_model(tmp_path / "nogoal", g, hmm,
                                              GuardCalibration(-3.5, 2.0)))
    assert np.isnan(f.guard.goal_x) and f.guard.engage_nats == 2.0
    # a format-1 file (only the threshold): fixed-dwell rule, no goal hold
    old = {k: arrays[k] for k in ("weights", "means", "covariances", "component_source",
                                  "startprob", "transmat")}
    p1 = save_arrays(tmp_path / "v1", "LiftingModel", old,
                     {"guard_threshold": -3.5, "n_samples": int(params["n_samples"])})
    assert load_lifting_model(p1).guard == GuardCalibration(-3.5, 0.0)
    p9 = save_arrays(tmp_path / "v9", "LiftingModel", old,
                     {**params, "lifting_format": LIFTING_FORMAT + 1})
    with pytest.raises(ModelFileError, match="lifting_format"):
        load_lifting_model(p9)
    # a file missing a calibration entry or an array: a clear ModelFileError, not KeyError
    no_engage = {k: v for k, v in params.items() if k != "guard_engage_nats"}
    with pytest.raises(ModelFileError, match="guard_engage_nats"):
        load_lifting_model(save_arrays(tmp_path / "noeng", "LiftingModel", arrays, no_engage))
    no_trans = {k: v for k, v in arrays.items() if k != "transmat"}
    with pytest.raises(ModelFileError, match="transmat"):
        load_lifting_model(save_arrays(tmp_path / "notrans", "LiftingModel", no_trans, params))
    with pytest.raises(ValueError):
        GuardCalibration(-3.5, -1.0)


def test_guard_goal_hold():
    """Engaged inside the goal band, neither release rule hands back to the learned law
    (without the hold the in-distribution rest sample releases it); out of the band the
    release rules apply again."""
    model = _toy_model()
    thr = -10.0
    base = dict(guard=True, guard_threshold=thr, guard_engage_nats=50.0, guard_tau=0.05,
                guard_release_s=0.1, guard_quiet_force=2.0, guard_quiet_speed=0.03,
                max_accel=1e3)
    hold = AdmittanceLaw(model, AdmittanceParams(**base, guard_goal_x=0.9,
                                                 guard_goal_band=0.05))
    free = AdmittanceLaw(model, AdmittanceParams(**base))
    ood = (0.95, 0.25, -40.0)
    inside = (0.9, 0.2, 5.0)  # well inside the data (release level) at the goal height
    quiet = (0.92, 0.0, 0.5)  # at rest, no force, in the band
    assert model.log_likelihood(inside) > thr + 5.0
    for law in (hold, free):
        s = law.step(law.initial_state(), *ood)
        assert s[8] == 1.0
        for k in range(400):
            s = law.step(s, *(inside if k % 2 else quiet))
        if law is hold:
            assert s[8] == 1.0 and s[4] < 1e-6  # still the passive follower
        else:
            assert s[8] == 0.0 and s[4] == 1.0
    # the person takes the beam out of the band: the usual release applies
    out = (0.8, 0.2, 5.0)
    assert abs(out[0] - 0.9) > 0.05 and model.log_likelihood(out) > thr + 5.0
    s = hold.step(hold.initial_state(), *ood)
    for _ in range(hold.params.release_ticks):
        assert s[8] == 1.0
        s = hold.step(s, *out)
    assert s[8] == 0.0
    with pytest.raises(ValueError):
        AdmittanceParams(guard_goal_x=np.inf)
    with pytest.raises(ValueError):
        AdmittanceParams(guard_goal_band=-0.1)


@pytest.fixture(scope="module")
def quick_models():
    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg = cl.Config.quick()
    return cfg, cl.teach(cfg, 0, progress=False)


def test_quick_evaluation_metrics(quick_models, tmp_path):
    from lfd_drake.eval.report import EvalContext
    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg, models = quick_models
    ctx = EvalContext(seed=0, n_trials=cl.QUICK_TRIALS, out_dir=tmp_path, jobs=1,
                      progress=False)
    rep = cl.evaluate(cfg, models, ctx)
    m = rep.metrics
    for key in ("success_rate", "n_trials", "n_success", "follower_share_of_successes",
                "switches_detected", "controller_step_us"):
        assert key in m
    assert {"peak_force_N", "peak_force_N_guarded"} <= set(m["abrupt_stop"])
    per = {t["behaviour"]: t for t in m["per_trial"]}
    assert {"leader", "follower"} <= set(per)
    assert m["guard"]["n_abrupt_trials_engaged"] == m["abrupt_stop"]["n_trials"] == 1
    a = m["abrupt_stop"]
    # the guard cuts the time spent pushing up against the braking partner and the jerk
    # after its detection; the peaks at the brake itself (the partner stops the beam within
    # a few ticks) cannot grow
    assert a["pushes_up_s_guarded"] < 0.5 * a["pushes_up_s"]
    assert a["peak_jerk_after_detection_guarded"] < 0.9 * a["peak_jerk_after_detection"]
    assert a["peak_force_N_guarded"] <= a["peak_force_N"] + 1e-9
    assert a["peak_jerk_guarded"] <= a["peak_jerk"] + 1e-9
    assert m["controller_step_us"] < 5000.0
    for fig in rep.figures:
        assert (tmp_path / fig).is_file()


@pytest.mark.parametrize("behaviour, robot_role", [("leader", "follower"),
                                                   ("follower", "leader")])
def test_leader_and_follower_partner_complete_the_lift(quick_models, behaviour, robot_role):
    """The strict success definition (:func:`assess`: goal band and settled, force, jerk,
    dynamics) with the paper's controller, for a leader and a follower partner.

    The partner is a person not used in teaching but inside the teaching range: every
    person-level parameter is the geometric mean of the two teaching partners' values
    (between them, so the demonstrations cover this person). The uninstructed test
    population of the evaluation is drawn from the full, wider population instead; how
    often the strict definition holds there is what the evaluation measures.
    """
    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg, models = quick_models
    teach = [PartnerParams(**d) for d in models.demo_stats["teaching_partners"]]
    mid = {}
    for k, v in teach[0].to_dict().items():
        if isinstance(v, float):
            lo, hi = sorted((v, getattr(teach[1], k)))
            mid[k] = float(np.sqrt(lo * hi)) if lo > 0 else 0.5 * (lo + hi)
            assert lo <= mid[k] <= hi
    partner = PartnerParams(**mid, behaviour=behaviour)
    ctrl = {"model": models.lifting_gmr(cfg.gmr_mode),
            "params": cl.controller_params(cfg, models, guard=False), "hmm": None}
    tr = cl.simulate(cfg, partner=partner, seed=0, controller=ctrl)
    res = cl.assess(cfg, models, tr, partner)
    assert res["success"], res
    assert res["failure_cause"] is None
    assert abs(res["final_x"] - (cfg.x0_m + models.demo_stats["lift"])) <= cfg.goal_band_m
    assert res["peak_force_N"] <= cfg.max_force_N
    assert res["robot_role"] == robot_role  # the robot takes the complementary role
    # the guard never engages on this in-distribution person: identical to the paper's law
    ctrl_g = dict(ctrl, params=cl.controller_params(cfg, models, guard=True))
    tr_g = cl.simulate(cfg, partner=partner, seed=0, controller=ctrl_g)
    assert np.all(tr_g["alpha"] == 1.0)
    np.testing.assert_array_equal(tr_g["x"], tr["x"])


def test_guard_goal_hold_stops_cycling_in_closed_loop(quick_models):
    """A follower->leader subject for whom the guard engages near the goal: without the goal
    hold the guard releases at rest at the goal, the learned law lurches up and the guard
    engages again (cycling, unsettled at the time limit); with it the guard engages once
    and the lift ends settled in the goal band."""
    import dataclasses

    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg, models = quick_models
    partner = sample_partner(make_rng(106, 11), "follower_to_leader",
                             base=cl.subject_params(cfg, 6))
    res = {}
    for hold in (False, True):
        c = dataclasses.replace(cfg, guard_goal_hold=hold)
        ctrl = {"model": models.lifting_gmr(cfg.gmr_mode),
                "params": cl.controller_params(c, models, guard=True), "hmm": None}
        tr = cl.simulate(cfg, partner=partner, seed=106, controller=ctrl)
        res[hold] = cl.assess(cfg, models, tr, partner), tr
    free, held = res[False][0], res[True][0]
    assert free["guard_engage_events"] >= 3 and free["failure_cause"] == "not_reached"
    # Settled in the goal band (the first check passes; success also needs force, jerk and
    # dynamics, which this test is not about).
    assert held["guard_engage_events"] == 1 and held["failure_cause"] != "not_reached", held
    tr = res[True][1]
    goal = models.guard_goal_x
    # once engaged inside the band the latch stays on (the passive follower holds the lift)
    in_band = np.abs(tr["x"] - goal) <= cfg.goal_band_m
    first = np.flatnonzero((tr["guard_on"] > 0.5) & in_band)
    assert first.size and np.all(tr["guard_on"][first[0]:] == 1.0)


def test_run_writes_model_file_that_reproduces_the_controller(quick_models, tmp_path):
    """``run_episode`` writes ``lifting_model.npz``; the model loaded from it gives the same
    controller output as the one in memory (bit for bit), including the guard calibration
    (threshold, CUSUM engage level, goal height)."""
    from lfd_drake.learning.lifting import AdmittanceLaw as Law
    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg, models = quick_models
    metrics = cl.run_episode(cfg, models, 0, tmp_path, record=False)
    assert metrics["model_files"] == [cl.MODEL_FILE]
    loaded = cl.LiftModels.load(tmp_path / cl.MODEL_FILE)
    assert loaded.guard == models.guard
    assert loaded.guard_engage_nats == models.guard_engage_nats > 0.0
    assert np.isfinite(loaded.guard_goal_x) and loaded.guard_goal_x == models.guard_goal_x
    assert loaded.demo_stats == models.demo_stats
    for role in ("leader", "follower"):
        assert len(loaded.demos[role]) == len(models.demos[role])
        for a, b in zip(loaded.demos[role], models.demos[role], strict=True):
            np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(loaded.hmm[1], models.hmm[1])
    rows = np.concatenate(models.demos["leader"] + models.demos["follower"])[::7]
    rows = np.vstack([rows, [[0.95, 0.3, -40.0]] * 5, rows[:200]])  # engage the guard too
    for guard in (False, True):
        laws = [Law(m.lifting_gmr(cfg.gmr_mode), cl.controller_params(cfg, m, guard=guard))
                for m in (models, loaded)]
        s = [law.initial_state() for law in laws]
        engaged = False
        for row in rows:
            s = [law.step(si, *row) for law, si in zip(laws, s, strict=True)]
            np.testing.assert_array_equal(s[0], s[1])
            engaged |= bool(s[0][8] == 1.0)
        assert engaged == guard


def test_guard_release_escalates_after_each_release():
    """With ``guard_release_backoff = 2`` the k-th release of a trial needs exactly
    ``guard_release_s * 2**k`` of sustained recovery (20, 40, 80, 160 ticks at 0.1 s and
    5 ms); with the default factor 1 every release needs ``guard_release_s``."""
    model = _toy_model()
    base = dict(guard=True, guard_threshold=-10.0, guard_engage_nats=50.0, guard_tau=0.05,
                guard_release_s=0.1, max_accel=1e3)
    ood, inside = (0.95, 0.25, -40.0), (0.9, 0.2, 5.0)
    assert model.log_likelihood(inside) > -10.0 + 5.0
    for backoff, want in ((2.0, [20, 40, 80, 160]), (1.0, [20, 20, 20, 20])):
        p = AdmittanceParams(**base, guard_release_backoff=backoff)
        assert [p.release_ticks_after(k) for k in range(4)] == want
        law = AdmittanceLaw(model, p)
        s = law.initial_state()
        for k, ticks in enumerate(want):
            s = law.step(s, *ood)  # one far sample engages (CUSUM level 50 nats)
            assert s[8] == 1.0 and s[11] == k
            n = 0
            while s[8] == 1.0:
                s = law.step(s, *inside)
                n += 1
                assert n <= ticks
            assert n == ticks and s[11] == k + 1
    with pytest.raises(ValueError):
        AdmittanceParams(guard_release_backoff=0.5)
    with pytest.raises(ValueError):
        AdmittanceParams(guard_release_backoff=np.inf)
    with pytest.raises(ValueError):
        AdmittanceParams().release_ticks_after(-1)


def test_guard_predicted_quiet_release():
    """``guard_quiet_predicted``: at rest with no force the quiet rule hands back only where
    the sample the learned law would command, ``(x, xd_hat, F)``, is ``guard_release_nats``
    above the threshold; without the option the quiet rule alone releases."""
    model = _toy_model()
    thr, lvl = -10.0, 4.0
    base = dict(guard=True, guard_threshold=thr, guard_engage_nats=50.0, guard_tau=0.05,
                guard_release_nats=lvl, guard_release_s=0.1, guard_quiet_force=2.0,
                guard_quiet_speed=0.03, max_accel=1e3)
    ood = (0.95, 0.25, -40.0)
    near = (0.9, 0.0, 1.5)  # at rest next to the data: the law would move as demonstrated
    far = (1.3, 0.0, 0.5)  # at rest 4 standard deviations above the data
    for xi, predicted_back in ((near, True), (far, False)):
        xd_hat = model.query(*xi)["xd_hat"]
        assert model.log_likelihood(xi) < thr + lvl  # the level rule does not release
        assert (model.log_likelihood((xi[0], xd_hat, xi[2])) > thr + lvl) == predicted_back
        for predicted in (False, True):
            law = AdmittanceLaw(model, AdmittanceParams(**base,
                                                        guard_quiet_predicted=predicted))
            s = law.step(law.initial_state(), *ood)
            for _ in range(law.params.release_ticks):
                assert s[8] == 1.0
                s = law.step(s, *xi)
            assert s[8] == (0.0 if (predicted_back or not predicted) else 1.0)


def test_guard_release_backoff_bounds_abrupt_stop_cycling(quick_models):
    """Closed loop, quick model, an abrupt stop: with the doubling release time the k-th
    release comes at least ``guard_release_s * 2**k`` after the k-th engagement, so at
    most ``n = floor(log2((T - t_brake) / guard_release_s + 1))`` releases fit between
    the brake and the time limit ``T`` and the guard engages at most ``n + 1`` times. Each
    release hands back to a law that pushes up against the brake, so the time spent
    pushing up does not grow over the fixed release time."""
    import dataclasses

    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg, models = quick_models
    partner = sample_partner(make_rng(3, 11), "abrupt_stop", base=cl.subject_params(cfg, 3))
    t_brake = partner.switch_times[0] + partner.delay
    r = cfg.guard_release_s
    n_max = int(np.floor(np.log2((cfg.trial_duration_s - t_brake) / r + 1.0)))
    res = {}
    for backoff in (1.0, 2.0):
        c = dataclasses.replace(cfg, guard_release_backoff=backoff)
        ctrl = {"model": models.lifting_gmr(cfg.gmr_mode),
                "params": cl.controller_params(c, models, guard=True), "hmm": None}
        tr = cl.simulate(cfg, partner=partner, seed=3, controller=ctrl)
        res[backoff] = cl.assess(cfg, models, tr, partner), tr
    out, tr = res[2.0]
    assert 1 <= out["guard_engage_events"] <= n_max + 1
    on = np.r_[0.0, tr["guard_on"], 0.0]
    starts = np.flatnonzero(np.diff(on) > 0.5)
    ends = np.flatnonzero(np.diff(on) < -0.5)
    t = np.r_[tr["t"], tr["t"][-1] + cfg.time_step_s]
    assert t[starts[0]] >= t_brake - 1e-9
    for k, (i, j) in enumerate(zip(starts, ends, strict=True)):
        if j < len(tr["t"]):  # released before the time limit
            assert t[j] - t[i] >= r * 2**k - 2 * cfg.control_dt_s
    assert out["pushes_up_s"] <= res[1.0][0]["pushes_up_s"] + 1e-9


def _figure_rig(height_m=1.75, recording=None):
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.systems.lifting import add_partner_figure, build_lift_plant

    builder = DiagramBuilder()
    h = build_lift_plant(builder)
    f = add_partner_figure(builder, h, height_m)
    if recording is not None:
        recording.add_to_builder(builder, h["scene_graph"])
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

    from lfd_drake.systems.lifting import partner_arm_ik

    diagram, h, f = _figure_rig(height_m)
    fig = f["figure"]
    end0 = h["plant"].GetFrameByName("end_human", h["beam"]).CalcPoseInWorld(
        h["plant"].CreateDefaultContext()).translation()
    # the start pose and the lifted beam (start + up to 0.35 m) are within reach of an
    # upright person of 1.55-1.75 m (a taller one cannot reach 0.8 m without bending down)
    for dz in np.linspace(0.0, 0.35, 8) if height_m <= 1.75 else ():
        target = end0 + [0.0, 0.0, dz]
        p_H, _ = _hand_and_shoulder(f, fig.positions_for(target))
        assert np.linalg.norm(p_H - target) < 1e-3
    # through the ports: the figure follows the simulated plant's beam
    context = diagram.CreateDefaultContext()
    plant = h["plant"]
    plant_ctx = plant.GetMyMutableContextFromRoot(context)
    for z in (0.8, 0.95, 1.1):
        plant.SetPositions(plant_ctx, h["rig"], [z])
        q = fig.get_output_port(0).Eval(fig.GetMyContextFromRoot(context))
        p_H, _ = _hand_and_shoulder(f, q)
        p_E = plant.GetFrameByName("end_human", h["beam"]).CalcPoseInWorld(
            plant_ctx).translation()
        assert p_E[2] == pytest.approx(z)
        if height_m <= 1.75:
            assert np.linalg.norm(p_H - p_E) < 1e-3
    rng = make_rng(3, 1)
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
    inspector = h["scene_graph"].model_inspector()
    vis = f["plant"]
    n_proximity = sum(
        inspector.NumGeometriesForFrameWithRole(vis.GetBodyFrameIdOrThrow(b), Role.kProximity)
        for b in vis.GetBodyIndices(f["instance"]))
    assert n_proximity == 0
    assert h["plant"].num_positions() == 1 and h["plant"].num_velocities() == 1


def test_partner_figure_is_drawn_in_recordings():
    from lfd_drake.systems.recording import Recording

    with Recording() as rec:
        diagram, h, f = _figure_rig(1.75, recording=rec)
        context = diagram.CreateDefaultContext()
        diagram.ForcedPublish(context)
        assert rec.meshcat.HasPath("/drake/visualizer/partner_figure")
        assert "partner_figure" not in rec.shown_instances(h["plant"])  # not a simulated body


def test_recording_leaves_episode_metrics_unchanged(quick_models, tmp_path):
    """``run_episode`` with the recording (and the drawn partner) gives the same numbers as
    without it."""
    from lfd_drake.scenarios import collaborative_lifting as cl

    cfg, models = quick_models
    plain = cl.run_episode(cfg, models, 1, tmp_path / "plain", record=False)
    rec = cl.run_episode(cfg, models, 1, tmp_path / "rec", record=True)
    assert (tmp_path / "rec" / "recording.html").stat().st_size > 10_000

    def numbers(m, prefix=""):
        out = {}
        for k, v in m.items():
            if isinstance(v, dict):
                out.update(numbers(v, f"{prefix}{k}."))
            elif isinstance(v, bool | int | float) and "real_time" not in k \
                    and "wall" not in k and not k.endswith("_us"):
                out[prefix + k] = v
            elif isinstance(v, list | tuple) and all(isinstance(x, int | float) for x in v):
                out[prefix + k] = list(v)
        return out

    a, b = numbers(plain), numbers(rec)
    assert set(a) == set(b) and len(a) > 5
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
