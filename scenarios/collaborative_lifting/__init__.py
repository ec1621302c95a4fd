"""collaborative_lifting: a GMM/GMR admittance controller that lifts a beam with a person.

Reproduces "Teaching Physical Collaborative Tasks: Object-Lifting Case Study with a
Humanoid" (the robot is the ``lift_rig``, a gripper that only moves vertically). Read top to
bottom: the **station** (:func:`lfd_drake.systems.stations.lift.add_lift_station`: plant,
inner velocity loop, 200 Hz wrist sensor), the **partner**
(:class:`lfd_drake.systems.partners.lift.LiftPartner` around
:mod:`lfd_drake.partners.lift_partner`), **teaching** by simulated bilateral teleoperation
(:func:`teach`), the **learner** (:mod:`lfd_drake.learning.lifting`: role-merged GMM, GMR
eqs. (2)-(3), guard calibration, role HMM), the **controller**
(:class:`lfd_drake.systems.learners.admittance.GMRAdmittanceController`, eq. (4)) and the
**metric** (:func:`evaluate`; the success definition is :func:`.analysis.assess`).
docs/scenarios/collaborative_lifting.md maps the paper to the code.
"""

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfd_drake.config import load_quick
from lfd_drake.eval.report import Report
from lfd_drake.learning import lifting
from lfd_drake.learning.lifting import MODEL_FILE, AdmittanceParams, LiftModels
from lfd_drake.partners.lift_partner import BEHAVIOURS, PartnerParams, sample_partner
from lfd_drake.scenarios.collaborative_lifting import analysis, report
from lfd_drake.scenarios.collaborative_lifting.analysis import (
    DEFAULT_TRIALS,
    SWITCHING,
    assess,
    subject_params,
    trial_plan,
)
from lfd_drake.scenarios.collaborative_lifting.report import markdown
from lfd_drake.seeds import rng

__all__ = ["NAME", "SUMMARY", "DEFAULT_TRIALS", "QUICK_TRIALS", "MODEL_FILE", "Config", "Models",
           "teach", "build_diagram", "run_episode", "BATCHES", "evaluate", "markdown"]

NAME = "collaborative_lifting"
SUMMARY = ("GMM/GMR admittance controller lifting a beam with simulated partners; "
           "leader/follower role switching (HRP-2 lifting study)")
QUICK_TRIALS = 6
Models = LiftModels
TEACHER = {"stiffness": 60.0, "damping": 12.0, "follower_damping": 9.0, "duration": 2.0,
           "lift": 0.3, "delay": 0.3, "tremor": 0.05}  # the teacher on the haptic device


@dataclass
class Config:
    """Settings of the lifting experiment (``default.yaml`` holds every value with a short
    comment; the reasons behind the defaults are in docs/scenarios/collaborative_lifting.md).

    ``admittance`` holds eq. (4)'s gains and limits and the guard's untaught settings
    (:class:`~lfd_drake.learning.lifting.admittance.AdmittanceParams`); its ``dt``,
    ``guard``, ``guard_threshold``, ``guard_engage_nats``, ``guard_goal_x``,
    ``guard_goal_band``, ``guard_quiet_speed`` and ``guard_max_jerk`` are set by
    :func:`controller_params` from ``control_dt_s``, the variant, the taught calibration,
    ``goal_band_m``, ``settle_speed`` and ``guard_jerk_factor``. ``guard_cusum`` selects the
    CUSUM engage level (else the fixed dwell), ``guard_goal_hold`` the goal hold; ``plan``
    (not empty) fixes the behaviour of trial ``i`` to ``plan[i % len(plan)]``; ``dropout``
    is the ``[t0, t1]`` force dropout of ``run``; ``partner_height_m`` only draws the
    partner in recordings; ``adaptive_partners`` adds the condition in which the subjects
    adapt to the robot (``paper`` and ``ours``). ``goal_band_m``, ``settle_speed``,
    ``max_force_N``, ``jerk_factor``, ``speed_ratio_range``, ``max_dip_m``: success.
    """

    time_step_s: float = 5e-3
    control_dt_s: float = 0.005
    x0_m: float = 0.8
    trial_duration_s: float = 6.0
    demo_duration_s: float = 4.0
    demo_lifts: int = 4
    bic_candidates: list[int] = field(default_factory=lambda: [2, 3, 4, 5, 6])
    admittance: AdmittanceParams = field(
        default_factory=lambda: AdmittanceParams(guard_quiet_force=2.0))
    gmr_mode: str = "mixed"
    force_noise_N: float = 0.3
    compensate_inertia: bool = True
    n_subjects: int = 13
    population_seed: int = 2024
    behaviour_mix: dict[str, float] = field(default_factory=lambda: {
        "leader": 0.40, "follower": 0.28, "follower_to_leader": 0.16,
        "leader_to_follower": 0.10, "double_switch": 0.06})
    n_abrupt_stop: int = 6
    plan: list[str] = field(default_factory=list)
    guard_quantile: float = 0.005
    guard_margin: float = 0.0
    guard_cusum: bool = True
    guard_jerk_factor: float = float("inf")
    guard_goal_hold: bool = True
    goal_band_m: float = 0.06
    settle_speed: float = 0.03
    max_force_N: float = 30.0
    jerk_factor: float = 3.0
    speed_ratio_range: list[float] = field(default_factory=lambda: [0.5, 1.6])
    max_dip_m: float = 0.03
    dropout: list[float] = field(default_factory=lambda: [2.0, 2.15])
    partner_height_m: float = 1.75
    adaptive_partners: bool = True

    @classmethod
    def quick(cls) -> "Config":
        """The quick variant (``quick.yaml``)."""
        return load_quick(cls)

    def __post_init__(self):
        if not 0 < self.time_step_s <= self.control_dt_s:
            raise ValueError(f"time_step_s must be in (0, control_dt_s], got {self.time_step_s}")
        for name in ("demo_lifts", "n_subjects"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        unknown = (set(self.behaviour_mix) | set(self.plan)) - set(BEHAVIOURS)
        if unknown:
            raise ValueError(f"unknown behaviours in behaviour_mix: {sorted(unknown)}")
        from lfd_drake.systems.models import HUMAN_HEIGHT_RANGE  # (pydrake: import lazily)

        lo, hi = HUMAN_HEIGHT_RANGE
        if not lo <= self.partner_height_m <= hi:
            raise ValueError(f"partner_height_m must be in [{lo:.2f}, {hi:.2f}], got "
                             f"{self.partner_height_m}")
        if self.gmr_mode not in ("input", "joint", "mixed"):
            raise ValueError(f"gmr_mode must be 'input', 'joint' or 'mixed', got "
                             f"{self.gmr_mode!r}")
        if len(self.dropout) != 2 or len(self.speed_ratio_range) != 2:
            raise ValueError("dropout and speed_ratio_range must be [lo, hi] pairs")


def controller_params(config: Config, models: LiftModels, guard: bool) -> AdmittanceParams:
    """``config.admittance`` on the control period and the task's goal band / settle speed,
    with the taught guard calibration (:func:`~lfd_drake.learning.lifting.admittance_params`)."""
    base = dataclasses.replace(config.admittance, dt=config.control_dt_s,
                               guard_quiet_speed=config.settle_speed,
                               guard_goal_band=config.goal_band_m)
    return lifting.admittance_params(models, base, guard=guard, cusum=config.guard_cusum,
                                     goal_hold=config.guard_goal_hold,
                                     jerk_factor=config.guard_jerk_factor)


@dataclass
class LiftHandles:
    """Named parts of :func:`build_diagram`'s Diagram: the ``station``
    (:class:`~lfd_drake.systems.stations.lift.LiftStation`), the ``partner``, the
    ``controller`` (``None`` while teaching) or the ``teacher``, and the ``logs`` (``meas``,
    ``partner``, ``true``, and ``law`` or ``reference_velocity``)."""

    station: Any
    partner: Any
    controller: Any
    teacher: Any
    logs: dict


def build_diagram(config: Config, models: LiftModels | None, *, partner: PartnerParams,
                  seed: int, variant: str | None = None, teacher_lead: bool | None = None,
                  teacher_params: dict | None = None, dropouts=(), recording=None):
    """One lift: station, partner, and the learned controller (``variant`` ``gmr``,
    ``guarded``, ``hmm`` or ``ours``) or the teacher (``teacher_lead``); ``(diagram, LiftHandles)``.
    Each system draws from its own ``rng(seed, name)``: wrist_sensor, partner, teacher."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Demultiplexer, LogVectorOutput

    from lfd_drake.systems.learners.admittance import GMRAdmittanceController
    from lfd_drake.systems.partners.lift import LiftPartner, TeleopTeacher, add_partner_figure
    from lfd_drake.systems.stations.lift import GRAVITY, add_lift_station

    if (variant is None) == (teacher_lead is None):
        raise ValueError("give exactly one of variant= or teacher_lead=")
    dt = config.control_dt_s
    builder = DiagramBuilder()
    h = add_lift_station(builder, rng=rng(seed, "wrist_sensor"), time_step=config.time_step_s,
                         period=dt, hand_mass=partner.hand_mass, x0=config.x0_m,
                         teleop=teacher_lead is not None, force_noise=config.force_noise_N,
                         compensate_inertia=config.compensate_inertia, dropouts=dropouts)
    plant, sensor, rig_state = h.plant, h.sensor, h.rig_state
    support = (0.5 * h.beam_mass + partner.hand_mass) * GRAVITY
    person = builder.AddNamedSystem("partner", LiftPartner(
        partner, h.hand.index(), support, config.x0_m, rng(seed, "partner"), period=dt))
    builder.Connect(rig_state, person.GetInputPort("rig_state"))
    builder.Connect(person.GetOutputPort("spatial_forces"),
                    plant.get_applied_spatial_force_input_port())
    logs = {"meas": LogVectorOutput(sensor.GetOutputPort("measurement"), builder, dt),
            "partner": LogVectorOutput(person.GetOutputPort("interaction_force"), builder, dt),
            # The rig's true lift_z state: the experimenter's view, for motion metrics.
            "true": LogVectorOutput(rig_state, builder, dt)}
    ctrl = teacher = None
    if variant is not None:
        params = controller_params(config, models, guard=(variant == "guarded"))
        ctrl = builder.AddNamedSystem("gmr_admittance", GMRAdmittanceController(
            models.lifting_gmr(config.gmr_mode), params, x0=config.x0_m,
            hmm=models.hmm if variant == "hmm" else None,
            law=analysis.ours_law(config, models, params) if variant == "ours" else None))
        # The sensor's sample [x, xd, F] split by a (C++) demultiplexer into the
        # controller's three inputs, without three Python output callbacks per tick.
        demux = builder.AddNamedSystem("measurement_demux", Demultiplexer(3))
        builder.Connect(sensor.GetOutputPort("measurement"), demux.get_input_port())
        for i, name in enumerate(("position", "velocity", "wrist_force")):
            builder.Connect(demux.get_output_port(i), ctrl.GetInputPort(name))
        builder.Connect(ctrl.GetOutputPort("desired_state"),
                        plant.get_desired_state_input_port(h.rig))
        logs["law"] = LogVectorOutput(ctrl.GetOutputPort("law_state"), builder, dt)
    else:
        iv = plant.get_joint(plant.GetJointByName("device_x", h.device).index()).velocity_start()
        teacher = builder.AddNamedSystem("teacher", TeleopTeacher(
            teacher_lead, config.x0_m, plant.num_velocities(), iv, rng(seed, "teacher"),
            period=dt, **(teacher_params or {})))
        builder.Connect(plant.get_state_output_port(h.device),
                        teacher.GetInputPort("device_state"))
        builder.Connect(sensor.GetOutputPort("wrist_force"), teacher.GetInputPort("wrist_force"))
        builder.Connect(teacher.GetOutputPort("generalized_force"),
                        plant.get_applied_generalized_force_input_port())
        builder.Connect(teacher.GetOutputPort("desired_state"),
                        plant.get_desired_state_input_port(h.rig))
        logs["reference_velocity"] = LogVectorOutput(teacher.GetOutputPort("desired_state"),
                                                     builder, dt)
    if recording is not None:  # visual only: the drawn partner holds the beam end
        add_partner_figure(builder, h, config.partner_height_m, x0=config.x0_m)
        recording.add_to_builder(builder, h.scene_graph)
    return builder.Build(), LiftHandles(h, person, ctrl, teacher, logs)


def simulate(config: Config, models: LiftModels | None = None, **kwargs) -> dict:
    """Builds (:func:`build_diagram`, same keywords) and runs one lift; returns the 200 Hz
    arrays ``t``, ``x``, ``xd``, ``F`` (measured), ``x_true``, ``xd_true``, ``F_partner``,
    ``xd_star`` and, with a controller, ``p_leader``, ``loglik``, ``fault``, ``alpha``,
    ``xd_hat``, ``x_hat``, ``guard_on``; plus ``real_time_factor``."""
    from pydrake.systems.analysis import Simulator

    recording = kwargs.get("recording")
    diagram, hd = build_diagram(config, models, **kwargs)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    sensor = hd.station.sensor
    sensor.set_initial_measurement(sensor.GetMyMutableContextFromRoot(context), config.x0_m)
    simulator.Initialize()
    if recording is not None:
        recording.start()
    duration = config.trial_duration_s if hd.controller is not None else config.demo_duration_s
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    log = {k: v.FindLog(context) for k, v in hd.logs.items()}
    out = {"t": log["meas"].sample_times()}
    out["x"], out["xd"], out["F"] = log["meas"].data()
    out["F_partner"] = log["partner"].data()[0]
    out["x_true"], out["xd_true"] = log["true"].data()
    n = len(out["t"])
    if hd.controller is not None:
        law, names = log["law"].data(), hd.controller.law.STATE
        for key, name in (("xd_star", "xd_star"), ("p_leader", "p_leader"),
                          ("loglik", "log_likelihood"), ("fault", "fault"),
                          ("alpha", "guard_alpha"), ("xd_hat", "xd_hat"), ("x_hat", "x_hat"),
                          ("guard_on", "guard_on")):
            out[key] = law[names.index(name)][:n]
    else:
        out["xd_star"] = log["reference_velocity"].data()[-1][:n]
    out["real_time_factor"] = duration / wall
    return out


# ------------------------------------------------------------------------------ teaching
def demonstrate(config: Config, seed: int, progress: bool = True) -> dict:
    """Both demonstration sets by simulated bilateral teleoperation: "follower" (the
    teacher's hand a damper, each teaching partner leads) and "leader" (the teacher leads a
    minimum-jerk plan, the partners follow), ``demo_lifts`` lifts per partner and set.
    Returns ``{"leader": [(T, 3)...], "follower": [...], "partners": [...], "groups":
    {role: [teaching partner of each lift]}, "true_xd": {role: [rig's true velocity]}}``."""
    from tqdm import tqdm

    gen = rng(seed, "demonstration")
    partners = [sample_partner(rng(seed, "teaching_partner", i)) for i in range(2)]
    demos = {"leader": [], "follower": [], "partners": partners,
             "groups": {"leader": [], "follower": []},
             "true_xd": {"leader": [], "follower": []}}
    jobs = [(role, j, k) for role in ("follower", "leader") for j in range(2)
            for k in range(config.demo_lifts)]
    for role, j, _ in tqdm(jobs, desc="teleoperated demonstrations", disable=not progress):
        demos["groups"][role].append(j)
        person = sample_partner(gen, "leader" if role == "follower" else "follower",
                                base=partners[j])
        teacher = dict(TEACHER)
        teacher["duration"] *= float(np.exp(gen.normal(0.0, 0.08)))
        teacher["lift"] += float(gen.normal(0.0, 0.01))
        teacher["delay"] *= float(np.exp(gen.normal(0.0, 0.15)))
        if role == "follower":  # the partner leads to the common target of the task
            person.lift = teacher["lift"]
        tr = simulate(config, partner=person, seed=int(gen.integers(2**63)), variant=None,
                      teacher_lead=(role == "leader"), teacher_params=teacher)
        demos[role].append(analysis.trim(tr))
        demos["true_xd"][role].append(tr["xd_true"][analysis.motion_span(tr)])
    return demos


def teach(config: Config, seed: int, progress: bool = True) -> LiftModels:
    """Demonstrations -> per-role GMMs -> merged GMM, guard calibration and HMM."""
    demos = demonstrate(config, seed, progress)
    gmr = lifting.fit_role_mixture(demos["leader"], demos["follower"], n_components="bic",
                                   bic_candidates=config.bic_candidates,
                                   random_state=rng(seed, "role_mixture"))
    every = demos["leader"] + demos["follower"]
    k_roles = (int(np.sum(gmr.component_source_ == lifting.LEADER)),
               int(np.sum(gmr.component_source_ == lifting.FOLLOWER)))
    # The teaching partner of every lift is the held-out unit of the guard's calibration.
    held = lifting.heldout_loglik(demos["leader"], demos["follower"], demos["groups"], k_roles,
                                  random_state=rng(seed, "guard_folds"),
                                  per_lift=True)
    thr = lifting.guard_threshold(np.concatenate(held), config.guard_quantile, config.guard_margin)
    engage = lifting.cusum_engage_level(held, thr) if config.guard_cusum else 0.0
    hmm = lifting.fit_role_hmm(gmr, every, random_state=rng(seed, "role_hmm"))
    return LiftModels(gmr=gmr, hmm=hmm, guard_threshold=thr, guard_engage_nats=engage,
                      demos={"leader": demos["leader"], "follower": demos["follower"]},
                      demo_stats=analysis.demo_statistics(config, demos, gmr),
                      guard_goal_x=float(np.mean([d[-1, 0] for d in every])))


# ------------------------------------------------------------------------------ trials
def trial_traces(config: Config, models: LiftModels, trial_id: int, seed: int,
                 variant: str = "gmr", recording=None, dropouts=(),
                 adaptive: bool = False) -> tuple[dict, PartnerParams]:
    """Simulates one trial with the ``gmr``, ``guarded``, ``hmm`` or ``ours`` controller
    (``adaptive``: the subject adapts to the robot, :func:`.analysis.trial_partner`)."""
    partner = analysis.trial_partner(config, trial_id, seed, adaptive)
    tr = simulate(config, models, partner=partner, seed=seed, variant=variant,
                  recording=recording, dropouts=dropouts)
    return tr, partner


def run_trial(config: Config, models: LiftModels, trial_id: int, seed: int) -> dict:
    """One uninstructed lift by subject ``trial_id % n_subjects`` with the ``gmr``, the
    ``guarded``, ``ours`` and, on switching trials, the ``hmm`` controller, and (with
    ``adaptive_partners``) ``gmr`` and ``ours`` with the same subject adapting to the robot
    (same person, trial draws and noise: common random numbers)."""
    subject, behaviour = trial_plan(config, trial_id)
    out = {"subject": subject, "behaviour": behaviour}
    for v in ["gmr", "guarded", "ours"] + (["hmm"] if behaviour in SWITCHING else []):
        tr, partner = trial_traces(config, models, trial_id, seed, v)
        out[v] = assess(config, models, tr, partner)
    out["partner"] = partner.to_dict()
    if config.adaptive_partners:
        out["adaptive"] = {v: assess(config, models, *trial_traces(
            config, models, trial_id, seed, v, adaptive=True)) for v in ("gmr", "ours")}
    return out


BATCHES = {"trials": run_trial}
pool, pool_markdown = report.pool, report.pool_markdown  # lfd-drake pool / report hooks


# ------------------------------------------------------------------------------ run / eval
def run_episode(config: Config, models: LiftModels, seed: int, out_dir: Path,
                record: bool) -> dict:
    """A follower-then-leader subject lifts with the robot; a force dropout mid-lift."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    partner = sample_partner(rng(seed, "partner_params"), "follower_to_leader",
                             base=subject_params(config, 0))
    kw = dict(partner=partner, seed=seed, variant="guarded", dropouts=[config.dropout])
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(0.9, -2.6, 1.6), target_xyz=(0.9, 0.0, 0.95)) as rec:
            tr = simulate(config, models, recording=rec, **kw)
            rec.save(out_dir / "recording.html")
    else:
        tr = simulate(config, models, **kw)
    metrics = assess(config, models, tr, partner)
    t0, t1 = config.dropout
    during = (tr["t"] >= t0 + config.control_dt_s * 2) & (tr["t"] < t1)
    metrics["dropout"] = {"window_s": list(config.dropout),
                          "flagged_during": bool(np.all(tr["fault"][during] > 0)),
                          "recovered_after": bool(np.all(tr["fault"][tr["t"] > t1 + 0.05] == 0))}
    metrics["behaviour"] = partner.behaviour
    metrics["demo_stats"] = {k: v for k, v in models.demo_stats.items()
                             if k != "teaching_partners"}
    metrics["figures"] = [
        report.fig_demos(models, out_dir / "fig2_demonstrations.png"),
        report.fig_gmm(models, out_dir / "fig3_gmm.png"),
        report.fig_traces([("follower->leader partner", tr)], out_dir / "episode_traces.png",
                          f"episode: follower->leader subject, force dropout {t0:.2f}-{t1:.2f} s")]
    metrics["model_files"] = models.save(out_dir)
    return metrics


def evaluate(config: Config, models: LiftModels, ctx):
    """Sec. IV: ``ctx.n_trials`` uninstructed lifts by 13 subjects, plus guard and HMM."""
    outcomes = ctx.run(BATCHES["trials"], config, ctx.n_trials, batch="trials", models=models,
                       desc=NAME)
    params = controller_params(config, models, True)
    ours = analysis.ours_law(config, models, controller_params(config, models, False))
    metrics = analysis.summarize(config, models, outcomes,
                                 analysis.controller_step_us(models, config, params),
                                 analysis.controller_step_us(models, config, params, law=ours))
    figures = report.eval_figures(config, models, [o for o in outcomes if o.ok],
                                  Path(ctx.out_dir), trial_traces)
    return Report(metrics=metrics, markdown=markdown(config, metrics), figures=figures,
                  outcomes=outcomes)
