"""collaborative_lifting: a GMM/GMR admittance controller that lifts a beam with a person.

Reproduces "Teaching Physical Collaborative Tasks: Object-Lifting Case Study with a
Humanoid" (the robot is the ``lift_rig``: a gripper that only moves vertically). Read top to
bottom:

* **plant** (:func:`lfd_drake.systems.lifting.build_lift_plant`): MultibodyPlant (SAP, 5 ms)
  with the lift rig, the 2.5 kg beam welded to the gripper by one end, the partner's hand
  mass welded at the other end; the inner velocity loop is the plant's PD on ``lift_z``
  (finite gains) tracking ``[x_ref, xd*]``. Sensors at 200 Hz: height, velocity and the
  vertical wrist force (weld reaction, tared by half the beam weight, beam inertia removed
  with its known mass, plus noise).
* **partners** (:class:`lfd_drake.systems.lifting.LiftPartner`): simulated people with
  per-person random stiffness/damping/hand mass/preferred speed/target/reaction delay,
  behaving as leader (impedance to a minimum-jerk plan), follower (variable damping),
  switching (follower->leader, leader->follower, double) or abrupt stop.
* **teaching** (:func:`teach`): bilateral teleoperation on a simulated haptic device (device
  velocity -> robot velocity reference, 0.3 x wrist force -> device), two sets (teacher
  follows / partner leads; teacher leads / partner follows), two partners, several lifts;
  ``(x, xd, F)`` sampled at 200 Hz.
* **learner**: one GMM per role (scikit-learn EM, k-means init, K by BIC), merged with equal
  role priors; GMR eqs. (2)-(3): ``xd_hat`` regressed on ``(x, F)`` (weights on those
  inputs) and ``x_hat`` on ``(xd, F)`` (weights of eq. (3) on the full current sample),
  ``gmr_mode="mixed"``.
* **controller** (:class:`lfd_drake.systems.lifting.GMRAdmittanceController`): eq. (4),
  with an optional out-of-distribution guard and an HMM-weighted variant.
* **metric** (:func:`evaluate`): the paper's Sec. IV with 13 new subjects and 71 trials --
  success rate, robot role among successes, role switches, abrupt-stop forces (with and
  without the guard), HMM vs GMM switching, controller cost.

Success of a trial (all of):

1. *reached*: at the time limit the beam is within ``goal_band_m`` of the taught goal
   height (start + mean demonstrated lift) and has settled (mean ``|xd|`` over the last
   0.5 s below ``settle_speed``);
2. *force*: peak ``|F|`` at the wrist below ``max_force_N``;
3. *jerk*: peak ``|d^3 x / dt^3|`` (from the 200 Hz velocity, 25 ms smoothing) below
   ``jerk_factor`` x the largest demonstrated value;
4. *dynamics*: peak lifting speed within ``speed_ratio_range`` of the mean demonstrated peak
   speed, and no downward excursion of more than ``max_dip_m`` (a lift, not a bounce).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfd_drake.learning.lifting import (
    BEHAVIOURS,
    FOLLOWER,
    LEADER,
    AdmittanceParams,
    GuardCalibration,
    LiftingGMR,
    PartnerParams,
    cusum_engage_level,
    fit_role_hmm,
    fit_role_mixture,
    guard_threshold,
    heldout_loglik,
    load_lifting_model,
    sample_partner,
    save_lifting_model,
)
from lfd_drake.learning.random import make_rng

NAME = "collaborative_lifting"
SUMMARY = ("GMM/GMR admittance controller lifting a beam with simulated partners; "
           "leader/follower role switching (HRP-2 lifting study)")
DEFAULT_TRIALS = 71
QUICK_TRIALS = 6
#: File name of the taught model written by :func:`run_episode` (``.npz`` + JSON header).
MODEL_FILE = "lifting_model.npz"

#: The paper's numbers (Sec. IV.B-C).
PAPER = {"n_trials": 71, "n_success": 38, "n_follower": 23, "switches": 14, "n_subjects": 13}
SWITCHING = ("follower_to_leader", "leader_to_follower", "double_switch")


@dataclass
class Config:
    """Settings of the lifting experiment.

    Attributes:
        time_step_s: Plant step (SAP).
        control_dt_s: Control/sensor period (200 Hz).
        x0_m: Start height of the gripper.
        trial_duration_s: Time limit of a trial (success is judged at its end).
        demo_duration_s: Length of one demonstration.
        demo_lifts: Lifts per teaching partner and per role set.
        bic_candidates: ``K`` candidates per role (BIC).
        kp, kv: Gains of eq. (4).
        max_accel, max_speed: Limits of eq. (4).
        gmr_mode: ``"mixed"`` (default): the velocity target ``xd_hat = E[xd | x, F]``
            with the textbook GMR weights on its inputs ``(x, F)``, the position target
            ``x_hat`` with the weights of eq. (3) on the full sample ``(x, xd, F)``.
            ``"joint"``: eq. (3) on the full sample for both; ``"input"``: input weights
            for both. Why: with the joint weights the velocity target depends on the
            current velocity through the weights, which select the components that
            predict that same velocity -- a positive velocity feedback that keeps a
            leading robot at mid-lift speed past the goal (it ran to the rig's limit
            against every follower-like subject). With the input weights the position
            target ``x_hat = E[x | xd=0, F=0]`` at rest mixes the start and the goal
            components, so eq. (4) drags a resting robot to mid-height by itself; the
            joint weights keep ``x_hat`` at the start or the goal (there ``x`` in the
            weights is the intended anchoring of eq. (4)'s position term).
        force_noise_N: Wrist F/T noise.
        compensate_inertia: The wrist force has the beam's inertia removed (its mass is
            known, as in the paper), in demonstrations and reproductions alike.
        n_subjects: Test subjects (not the teaching partners).
        population_seed: Seed of the subject population and the trial plan.
        behaviour_mix: Probabilities of the behaviours for uninstructed trials.
        n_abrupt_stop: Trials (of the total) where the subject is asked to stop abruptly.
        plan: If given, trial ``i`` uses behaviour ``plan[i % len(plan)]`` instead of the
            drawn mix (the quick variant uses it so a few trials cover every behaviour).
        guard_quantile, guard_margin: OOD threshold: this quantile of the *held-out*
            log-likelihood of the demonstrations (every teaching partner's lifts scored by
            a mixture fitted without that partner, :func:`heldout_loglik` -- what a new
            person's ordinary lift looks like to the model), minus ``guard_margin`` nats.
        guard_cusum: Engage the guard on accumulated evidence (default): a CUSUM of the
            log-likelihood deficit below the threshold, engaging at the largest deficit any
            held-out demonstration replay accumulates (:func:`cusum_engage_level` on the same
            held-out log-likelihoods as the threshold). An abrupt stop puts ``log p``
            ~100 nats below the threshold on its first sample, so the guard engages within
            one or two ticks; the fixed 0.1 s dwell (``guard_cusum=False``) lets the learned
            law accelerate up against the brake for those 0.1 s, which sets the peak jerk
            and force.
        guard_engage_s, guard_release_nats, guard_release_s, guard_tau: The guard's
            latch and blend (see :class:`~lfd_drake.learning.lifting.AdmittanceParams`):
            with ``guard_cusum=False`` engage after 0.1 s continuously below the threshold;
            release after 0.5 s continuously 5 nats above it, blend with a 0.1 s time
            constant.
        guard_release_backoff, guard_quiet_predicted: Two optional release rules against
            the mid-height release/re-engage cycling (see
            :class:`~lfd_drake.learning.lifting.AdmittanceParams`), both off by default.
            ``guard_release_backoff = 2``: each release of a trial doubles the sustained
            recovery the next one needs (the ``k``-th release needs
            ``guard_release_s * 2**k``; a re-engagement shows the previous hand-back was
            premature); binary exponential back-off leaves the first release unchanged and
            bounds the releases of a lift of length ``T`` to
            ``floor(log2(T / guard_release_s + 1))`` (3 in 6 s).
            ``guard_quiet_predicted = True``: the quiet rule releases only while the sample
            the learned law would command, ``(x, xd_hat, F)``, lies ``guard_release_nats``
            above the threshold. Both cut the cycling and the time spent pushing up after
            an abrupt stop, but both also stop the stepwise progress that some follower
            subjects make through repeated hand-backs (each one lifts the beam a few cm
            before the subject resists again), which reach the goal band only through
            those retries; so neither is the default.
        guard_jerk_factor: While the guard blends, the commanded acceleration may be
            jerk-limited to this factor times the largest demonstrated jerk. Default
            ``inf`` (no limit): against a braking partner the limit holds the learned
            upward acceleration for longer (the acceleration may fall only at the teacher's
            jerk), so the force against the brake rises instead of falling; the hand-over
            is smoothed by the blend factor's filter (``guard_tau``) instead.
        guard_quiet_force_N: The guard also releases once ``|F|`` stays below this force and
            the beam rests (``|xd|`` below ``settle_speed``) for ``guard_release_s``: the
            force conflict it protects against is over (2 N: a few times the wrist noise
            plus a person's tremor).
        guard_goal_hold: While the guard is engaged and the beam is within ``goal_band_m``
            of the taught goal height (the mean end height of the demonstrations), it does
            not release: the lift is finished and the passive follower holds it. Without
            the hold the learned law, handed back at the goal, drifts up against the
            resting partner, a resisting force maps to an upward velocity target through
            the robot-leader components, and the guard re-engages about once per second
            until the time limit (see
            :class:`~lfd_drake.learning.lifting.AdmittanceParams`).
        goal_band_m, settle_speed, max_force_N, jerk_factor, speed_ratio_range, max_dip_m:
            Success definition (see the module docstring).
        dropout: ``(t0, t1)`` force-sensor dropout used by ``run`` (shows hold/flag/recover).
        partner_height_m: Body height of the human partner drawn in recordings (m). The
            simulated partners have no body height (only their force behaviour and hand mass
            enter the physics), so recordings draw one person of this height; it has no
            effect on the simulation.
    """

    time_step_s: float = 5e-3
    control_dt_s: float = 0.005
    x0_m: float = 0.8
    trial_duration_s: float = 6.0
    demo_duration_s: float = 4.0
    demo_lifts: int = 4
    bic_candidates: tuple = (2, 3, 4, 5, 6)
    kp: float = 4.0
    kv: float = 12.0
    max_accel: float = 3.0
    max_speed: float = 0.6
    gmr_mode: str = "mixed"
    force_noise_N: float = 0.3
    compensate_inertia: bool = True
    n_subjects: int = 13
    population_seed: int = 2024
    behaviour_mix: dict = field(default_factory=lambda: {
        "leader": 0.40, "follower": 0.28, "follower_to_leader": 0.16,
        "leader_to_follower": 0.10, "double_switch": 0.06})
    n_abrupt_stop: int = 6
    plan: tuple = ()
    guard_quantile: float = 0.005
    guard_margin: float = 0.0
    guard_cusum: bool = True
    guard_engage_s: float = AdmittanceParams.guard_engage_s
    guard_release_nats: float = AdmittanceParams.guard_release_nats
    guard_release_s: float = AdmittanceParams.guard_release_s
    guard_release_backoff: float = AdmittanceParams.guard_release_backoff
    guard_quiet_predicted: bool = AdmittanceParams.guard_quiet_predicted
    guard_tau: float = AdmittanceParams.guard_tau
    guard_jerk_factor: float = float("inf")
    guard_quiet_force_N: float = 2.0
    guard_goal_hold: bool = True
    goal_band_m: float = 0.06
    settle_speed: float = 0.03
    max_force_N: float = 30.0
    jerk_factor: float = 3.0
    speed_ratio_range: tuple = (0.5, 1.6)
    max_dip_m: float = 0.03
    dropout: tuple = (2.0, 2.15)
    partner_height_m: float = 1.75

    @classmethod
    def quick(cls) -> Config:
        return cls(demo_lifts=2, bic_candidates=(3, 4), trial_duration_s=5.0,
                   plan=("leader", "follower", "follower_to_leader", "abrupt_stop",
                         "leader_to_follower", "double_switch"))

    def __post_init__(self):
        if not 0 < self.time_step_s <= self.control_dt_s:
            raise ValueError(f"time_step_s must be in (0, control_dt_s], got {self.time_step_s}")
        if self.demo_lifts < 1:
            raise ValueError(f"demo_lifts must be >= 1, got {self.demo_lifts}")
        if self.n_subjects < 1:
            raise ValueError(f"n_subjects must be >= 1, got {self.n_subjects}")
        unknown = (set(self.behaviour_mix) | set(self.plan)) - set(BEHAVIOURS)
        if unknown:
            raise ValueError(f"unknown behaviours in behaviour_mix: {sorted(unknown)}")
        from lfd_drake.systems.models import HUMAN_HEIGHT_RANGE

        lo, hi = HUMAN_HEIGHT_RANGE
        if not lo <= self.partner_height_m <= hi:
            raise ValueError(f"partner_height_m must be in [{lo:.2f}, {hi:.2f}], got "
                             f"{self.partner_height_m}")
        if self.gmr_mode not in ("input", "joint", "mixed"):
            raise ValueError(f"gmr_mode must be 'input', 'joint' or 'mixed', got "
                             f"{self.gmr_mode!r}")


@dataclass
class LiftModels:
    """What :func:`teach` returns (numpy only, picklable).

    Attributes:
        gmr: Merged :class:`~lfd_drake.learning.gmr.GMR` over ``(x, xd, F)``.
        hmm: ``(startprob, transmat)`` of the HMM-weighted variant.
        guard_threshold: OOD log-likelihood threshold (nats).
        guard_engage_nats: CUSUM engage level of the guard (nats; 0: fixed dwell).
        guard_goal_x: Taught goal height, the mean end height of the demonstrations (m;
            the guard's goal hold; ``nan``: unknown, no hold).
        demos: ``{"leader": [...], "follower": [...]}`` ``(T, 3)`` arrays (robot's role).
        demo_stats: Reference values for the success definition.
    """

    gmr: object
    hmm: tuple
    guard_threshold: float
    demos: dict
    demo_stats: dict
    guard_engage_nats: float = 0.0
    guard_goal_x: float = float("nan")

    def lifting_gmr(self, mode: str = "mixed") -> LiftingGMR:
        """The controller's GMR; the default ``mode`` is :class:`Config`'s default."""
        return LiftingGMR(self.gmr, mode=mode)

    @property
    def guard(self) -> GuardCalibration:
        """The guard's learned parameters (threshold, CUSUM level, goal height)."""
        return GuardCalibration(self.guard_threshold, self.guard_engage_nats, self.guard_goal_x)

    def save(self, path: str | Path) -> Path:
        """Write the model as ``.npz`` + JSON header (:func:`save_lifting_model`).

        Besides the mixture, the HMM and the guard calibration the file holds the
        demonstration statistics (JSON) and the demonstrations themselves (per role one
        ``(N, 3)`` array and the lift lengths), so :meth:`load` gives back everything the
        controller and the success definition use.
        """
        arrays = {}
        for role in ("leader", "follower"):
            d = self.demos[role]
            arrays[f"demos_{role}"] = (np.concatenate(d) if d else np.zeros((0, 3)))
            arrays[f"demo_lengths_{role}"] = np.array([len(a) for a in d], dtype=np.int64)
        return save_lifting_model(path, self.gmr, self.hmm, self.guard,
                                  extra_params={"demo_stats": self.demo_stats},
                                  extra_arrays=arrays)

    @classmethod
    def load(cls, path: str | Path) -> LiftModels:
        """Read a file written by :meth:`save`."""
        f = load_lifting_model(path)
        arrays = f.extra["arrays"]
        demos = {}
        for role in ("leader", "follower"):
            data = arrays.get(f"demos_{role}", np.zeros((0, 3)))
            cuts = np.cumsum(arrays.get(f"demo_lengths_{role}", np.zeros(0, dtype=int)))[:-1]
            demos[role] = [a for a in np.split(data, cuts) if len(a)]
        return cls(gmr=f.gmr, hmm=f.hmm, guard_threshold=f.guard.threshold, demos=demos,
                   demo_stats=dict(f.extra["params"].get("demo_stats", {})),
                   guard_engage_nats=f.guard.engage_nats, guard_goal_x=f.guard.goal_x)


# ------------------------------------------------------------------------------ simulation
def _smooth(v: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return v
    k = np.ones(n) / n
    return np.convolve(np.pad(v, (n // 2, n - 1 - n // 2), mode="edge"), k, mode="valid")


def jerk_of(xd: np.ndarray, dt: float) -> np.ndarray:
    """Jerk from a sampled velocity: a 25 ms centred moving average of the velocity, a
    central difference, the same moving average of that acceleration, and a second central
    difference. On a measured velocity the result is dominated by the sensor noise (white
    2e-3 m/s at 200 Hz alone peaks at ~16 m/s^3 over 4 s), so the metrics apply it to the
    rig's true velocity."""
    v = _smooth(np.asarray(xd, dtype=float), max(1, int(round(0.025 / dt))))
    a = _smooth(np.gradient(v, dt), max(1, int(round(0.025 / dt))))
    return np.gradient(a, dt)


def simulate(config: Config, *, partner: PartnerParams, seed: int, controller=None,
             teacher_lead: bool | None = None, teacher_params: dict | None = None,
             dropouts=(), recording=None) -> dict:
    """One lift; either the learned controller (``controller`` given) or teleoperation.

    Args:
        config: Experiment settings.
        partner: The person at the human end.
        seed: Seeds the sensor noise, the tremor and the teacher.
        controller: ``dict(model=LiftingGMR, params=AdmittanceParams, hmm=None|tuple)``.
        teacher_lead: Teleoperation: teacher leads (True) or follows (False).
        teacher_params: Keyword arguments of :class:`TeleopTeacher`.
        dropouts: Force-sensor dropout windows.
        recording: Optional :class:`lfd_drake.systems.recording.Recording`.

    Returns:
        dict of 200 Hz arrays: ``t``, ``x``, ``xd``, ``F`` (measured), ``x_true``,
        ``xd_true`` (the rig's true state), ``F_partner`` (interaction force), ``xd_star``,
        ``p_leader``, ``loglik``, ``fault``, ``alpha``, plus ``real_time_factor``.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Demultiplexer, LogVectorOutput

    from lfd_drake.systems.lifting import (
        GRAVITY,
        GMRAdmittanceController,
        LiftPartner,
        TeleopTeacher,
        WristSensor,
        build_lift_plant,
    )

    if (controller is None) == (teacher_lead is None):
        raise ValueError("give exactly one of controller= or teacher_lead=")
    rng = make_rng(seed, 7)
    dt = config.control_dt_s
    builder = DiagramBuilder()
    h = build_lift_plant(builder, config.time_step_s, hand_mass=partner.hand_mass,
                         x0=config.x0_m, teleop=teacher_lead is not None)
    plant = h["plant"]
    rig_state = plant.get_state_output_port(h["rig"])
    sensor = builder.AddNamedSystem("wrist_sensor", WristSensor(
        h["weld"], h["beam_mass"], rng, period=dt, force_noise=config.force_noise_N,
        compensate_inertia=config.compensate_inertia, dropouts=dropouts))
    builder.Connect(rig_state, sensor.GetInputPort("rig_state"))
    builder.Connect(plant.get_reaction_forces_output_port(),
                    sensor.GetInputPort("reaction_forces"))
    builder.Connect(plant.get_generalized_acceleration_output_port(h["rig"]),
                    sensor.GetInputPort("rig_acceleration"))
    support = (0.5 * h["beam_mass"] + partner.hand_mass) * GRAVITY
    person = builder.AddNamedSystem("partner", LiftPartner(
        partner, h["hand"].index(), support, config.x0_m, rng, period=dt))
    builder.Connect(rig_state, person.GetInputPort("rig_state"))
    builder.Connect(person.GetOutputPort("spatial_forces"),
                    plant.get_applied_spatial_force_input_port())
    logs = {"meas": LogVectorOutput(sensor.GetOutputPort("measurement"), builder, dt),
            "partner": LogVectorOutput(person.GetOutputPort("interaction_force"), builder, dt),
            # The rig's true lift_z state: the experimenter's view, for motion metrics.
            "true": LogVectorOutput(rig_state, builder, dt)}
    ctrl = None
    if controller is not None:
        params = controller["params"]
        ctrl = builder.AddNamedSystem("gmr_admittance", GMRAdmittanceController(
            controller["model"], params, x0=config.x0_m, hmm=controller.get("hmm")))
        # The sensor's sample [x, xd, F] is split by a (C++) demultiplexer into the
        # controller's three inputs -- the same signals as the sensor's own position /
        # velocity / wrist_force ports, without three Python output callbacks per tick.
        demux = builder.AddNamedSystem("measurement_demux", Demultiplexer(3))
        builder.Connect(sensor.GetOutputPort("measurement"), demux.get_input_port())
        for i, name in enumerate(("position", "velocity", "wrist_force")):
            builder.Connect(demux.get_output_port(i), ctrl.GetInputPort(name))
        builder.Connect(ctrl.GetOutputPort("desired_state"),
                        plant.get_desired_state_input_port(h["rig"]))
        logs["law"] = LogVectorOutput(ctrl.GetOutputPort("law_state"), builder, dt)
    else:
        dev = h["device"]
        iv = plant.get_joint(plant.GetJointByName("device_x", dev).index()).velocity_start()
        teacher = builder.AddNamedSystem("teacher", TeleopTeacher(
            teacher_lead, config.x0_m, plant.num_velocities(), iv, rng, period=dt,
            **(teacher_params or {})))
        builder.Connect(plant.get_state_output_port(dev), teacher.GetInputPort("device_state"))
        builder.Connect(sensor.GetOutputPort("wrist_force"), teacher.GetInputPort("wrist_force"))
        builder.Connect(teacher.GetOutputPort("generalized_force"),
                        plant.get_applied_generalized_force_input_port())
        builder.Connect(teacher.GetOutputPort("desired_state"),
                        plant.get_desired_state_input_port(h["rig"]))
        logs["reference_velocity"] = LogVectorOutput(teacher.GetOutputPort("desired_state"),
                                                     builder, dt)
    if recording is not None:
        # Visual only: a human of the partner's height whose arm follows the beam end
        # (own never-simulated plant, no proximity geometry; see add_partner_figure).
        from lfd_drake.systems.lifting import add_partner_figure

        add_partner_figure(builder, h, config.partner_height_m, x0=config.x0_m)
        recording.add_to_builder(builder, h["scene_graph"])
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    sensor_ctx = sensor.GetMyMutableContextFromRoot(context)
    sensor.set_initial_measurement(sensor_ctx, config.x0_m)
    simulator.Initialize()
    if recording is not None:
        recording.start()
    duration = config.trial_duration_s if controller is not None else config.demo_duration_s
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    out = {}
    meas = logs["meas"].FindLog(context).data()
    out["t"] = logs["meas"].FindLog(context).sample_times()
    out["x"], out["xd"], out["F"] = meas[0], meas[1], meas[2]
    out["F_partner"] = logs["partner"].FindLog(context).data()[0]
    true = logs["true"].FindLog(context).data()
    out["x_true"], out["xd_true"] = true[0], true[1]
    n = len(out["t"])
    if ctrl is not None:
        law = logs["law"].FindLog(context).data()
        names = ctrl.law.STATE
        for key, name in (("xd_star", "xd_star"), ("p_leader", "p_leader"),
                          ("loglik", "log_likelihood"), ("fault", "fault"),
                          ("alpha", "guard_alpha"), ("xd_hat", "xd_hat"), ("x_hat", "x_hat"),
                          ("guard_on", "guard_on")):
            out[key] = law[names.index(name)][:n]
    else:
        out["xd_star"] = logs["reference_velocity"].FindLog(context).data()[-1][:n]
    out["real_time_factor"] = duration / wall
    return out


# ------------------------------------------------------------------------------ teaching
#: The simulated teacher on the haptic device (one person, as in the paper).
TEACHER = {"stiffness": 60.0, "damping": 12.0, "follower_damping": 9.0, "duration": 2.0,
           "lift": 0.3, "delay": 0.3, "tremor": 0.05}


def _motion_span(tr: dict, threshold: float = 0.01, pad_s: float = 0.25) -> slice:
    """Rows from shortly before motion onset to shortly after it settles."""
    moving = np.flatnonzero(np.abs(tr["xd"]) > threshold)
    dt = tr["t"][1] - tr["t"][0]
    if moving.size == 0:
        lo, hi = 0, len(tr["t"])
    else:
        pad = int(round(pad_s / dt))
        lo, hi = max(0, moving[0] - pad), min(len(tr["t"]), moving[-1] + pad)
    return slice(lo, hi)


def _trim(tr: dict) -> np.ndarray:
    """``(x, xd, F)`` over :func:`_motion_span`."""
    k = _motion_span(tr)
    return np.column_stack([tr["x"][k], tr["xd"][k], tr["F"][k]])


def demonstrate(config: Config, seed: int, progress: bool = True) -> dict:
    """Both demonstration sets by simulated bilateral teleoperation.

    Set "follower" (robot follows): the teacher closes the eyes (damping hand) and each of
    the two teaching partners leads. Set "leader" (robot leads): the teacher leads along a
    minimum-jerk plan and the partners follow. ``demo_lifts`` lifts per partner and set.

    Returns:
        ``{"leader": [(T,3)...], "follower": [...], "partners": [PartnerParams, ...],
        "groups": {"leader": [j...], "follower": [j...]}, "true_xd": {"leader": [(T,)...],
        "follower": [...]}}`` (``j``: teaching partner of each lift; ``true_xd``: the rig's
        true velocity on the same rows, for the demonstrated jerk).
    """
    from tqdm import tqdm

    rng = make_rng(seed, 1)
    partners = [sample_partner(make_rng(seed, 2, i)) for i in range(2)]
    demos = {"leader": [], "follower": [], "partners": partners,
             "groups": {"leader": [], "follower": []},
             "true_xd": {"leader": [], "follower": []}}
    jobs = [(role, j, k) for role in ("follower", "leader") for j in range(2)
            for k in range(config.demo_lifts)]
    for role, j, _ in tqdm(jobs, desc="teleoperated demonstrations", disable=not progress):
        demos["groups"][role].append(j)
        person = sample_partner(rng, "leader" if role == "follower" else "follower",
                                base=partners[j])
        teacher = dict(TEACHER)
        teacher["duration"] *= float(np.exp(rng.normal(0.0, 0.08)))
        teacher["lift"] += float(rng.normal(0.0, 0.01))
        teacher["delay"] *= float(np.exp(rng.normal(0.0, 0.15)))
        if role == "follower":  # the partner leads to the common target of the task
            person.lift = teacher["lift"]
        tr = simulate(config, partner=person, seed=int(rng.integers(2**31)),
                      teacher_lead=(role == "leader"), teacher_params=teacher)
        demos[role].append(_trim(tr))
        demos["true_xd"][role].append(tr["xd_true"][_motion_span(tr)])
    return demos


def teach(config: Config, seed: int, progress: bool = True) -> LiftModels:
    """Demonstrations -> per-role GMMs -> merged GMM, guard threshold and HMM."""
    demos = demonstrate(config, seed, progress)
    gmr = fit_role_mixture(demos["leader"], demos["follower"], n_components="bic",
                           bic_candidates=config.bic_candidates,
                           random_state=make_rng(seed, 3))
    every = demos["leader"] + demos["follower"]
    groups = demos["groups"]  # teaching partner of every lift: the held-out unit
    k_roles = (int(np.sum(gmr.component_source_ == LEADER)),
               int(np.sum(gmr.component_source_ == FOLLOWER)))
    held = heldout_loglik(demos["leader"], demos["follower"], groups, k_roles,
                          random_state=make_rng(seed, 5), per_lift=True)
    thr = guard_threshold(np.concatenate(held), config.guard_quantile, config.guard_margin)
    engage = cusum_engage_level(held, thr) if config.guard_cusum else 0.0
    hmm = fit_role_hmm(gmr, every, random_state=make_rng(seed, 4))
    dt = config.control_dt_s
    true_xd = demos["true_xd"]["leader"] + demos["true_xd"]["follower"]
    stats = {
        "peak_speed": float(np.mean([d[:, 1].max() for d in every])),
        # Jerk of the demonstrated motion (the rig's true velocity), like the trials' jerk:
        # from the measured velocity it is mostly the sensor noise differentiated twice
        # (2e-3 m/s noise alone gives ~16 m/s^3 peaks, see jerk_of).
        "max_jerk": float(np.max([np.abs(jerk_of(v, dt)).max() for v in true_xd])),
        "max_jerk_measured_velocity": float(np.max([np.abs(jerk_of(d[:, 1], dt)).max()
                                                    for d in every])),
        "lift": float(np.mean([d[-1, 0] - d[0, 0] for d in every])),
        "peak_force": float(np.max([np.abs(d[:, 2]).max() for d in every])),
        "n_components": {"leader": int(np.sum(gmr.component_source_ == LEADER)),
                         "follower": int(np.sum(gmr.component_source_ == FOLLOWER))},
        "n_samples": {"leader": int(sum(len(d) for d in demos["leader"])),
                      "follower": int(sum(len(d) for d in demos["follower"]))},
        "teaching_partners": [p.to_dict() for p in demos["partners"]],
    }
    return LiftModels(gmr=gmr, hmm=hmm, guard_threshold=thr,
                      demos={"leader": demos["leader"], "follower": demos["follower"]},
                      demo_stats=stats, guard_engage_nats=engage,
                      guard_goal_x=float(np.mean([d[-1, 0] for d in every])))


# ------------------------------------------------------------------------------ trials
def controller_params(config: Config, models: LiftModels, guard: bool) -> AdmittanceParams:
    return AdmittanceParams(kp=config.kp, kv=config.kv, dt=config.control_dt_s,
                            max_accel=config.max_accel, max_speed=config.max_speed,
                            guard=guard, guard_threshold=models.guard_threshold,
                            guard_engage_nats=(models.guard_engage_nats if config.guard_cusum
                                               else 0.0),
                            guard_engage_s=config.guard_engage_s,
                            guard_release_nats=config.guard_release_nats,
                            guard_release_s=config.guard_release_s,
                            guard_release_backoff=config.guard_release_backoff,
                            guard_quiet_predicted=config.guard_quiet_predicted,
                            guard_tau=config.guard_tau,
                            guard_max_jerk=config.guard_jerk_factor
                            * models.demo_stats["max_jerk"],
                            guard_quiet_force=config.guard_quiet_force_N,
                            guard_quiet_speed=config.settle_speed,
                            guard_goal_x=(models.guard_goal_x if config.guard_goal_hold
                                          else float("nan")),
                            guard_goal_band=config.goal_band_m)


def trial_plan(config: Config, trial_id: int) -> tuple[int, str]:
    """``(subject, behaviour)`` of trial ``trial_id`` (independent of the trial count).

    Subjects take turns (``trial_id % n_subjects``); the ``n_abrupt_stop`` abrupt-stop
    trials are spread evenly over the first :data:`DEFAULT_TRIALS` ids; every other trial's
    behaviour is drawn from ``behaviour_mix`` with the population seed (the subjects were
    not instructed).
    """
    subject = trial_id % config.n_subjects
    if config.plan:
        return subject, config.plan[trial_id % len(config.plan)]
    abrupt = set(np.round(np.linspace(5, DEFAULT_TRIALS - 2, config.n_abrupt_stop)).astype(int)
                 ) if config.n_abrupt_stop else set()
    if trial_id in abrupt:
        return subject, "abrupt_stop"
    names = sorted(config.behaviour_mix)
    p = np.array([config.behaviour_mix[n] for n in names], dtype=float)
    rng = make_rng(config.population_seed, 1000, trial_id)
    return subject, names[int(rng.choice(len(names), p=p / p.sum()))]


def subject_params(config: Config, subject: int) -> PartnerParams:
    """Person-level parameters of test subject ``subject`` (same in all their trials)."""
    return sample_partner(make_rng(config.population_seed, 500, subject))


def count_switches(t, p_leader, xd, window_s: float = 0.2, hold_s: float = 0.25,
                   hi: float = 0.7, lo: float = 0.3, moving_speed: float = 0.05) -> int:
    """Role changes of the robot while the beam moves.

    Only samples with ``|xd| > moving_speed`` (the beam at rest says nothing about roles:
    both demonstrated behaviours start and end at rest) are kept; on them ``p_leader``
    (share of robot-leader components) is smoothed over ``window_s``; the role is *leader*
    above ``hi``, *follower* below ``lo`` (hysteresis), and a change counts when the new
    role lasts ``hold_s`` of motion.
    """
    dt = t[1] - t[0]
    moving = np.abs(_smooth(np.asarray(xd, dtype=float), max(1, int(round(0.05 / dt))))
                    ) > moving_speed
    if not moving.any():
        return 0
    p = _smooth(np.nan_to_num(np.asarray(p_leader)[moving], nan=0.5),
                max(1, int(round(window_s / dt))))
    role, run_role, run_len, switches = None, None, 0, 0
    need = max(1, int(round(hold_s / dt)))
    for v in p:
        r = "L" if v > hi else ("F" if v < lo else None)
        if r is None:
            continue
        if r == run_role:
            run_len += 1
        else:
            run_role, run_len = r, 1
        if run_len == need:
            if role is not None and r != role:
                switches += 1
            role = r
    return switches


def assess(config: Config, models: LiftModels, tr: dict, partner: PartnerParams) -> dict:
    """Success (see the module docstring), its cause, role share, switches, peaks."""
    dt = config.control_dt_s
    st = models.demo_stats
    t, x, xd, f = tr["t"], tr["x"], tr["xd"], tr["F"]
    goal = config.x0_m + st["lift"]
    last = t >= t[-1] - 0.5
    reached = bool(abs(x[-1] - goal) <= config.goal_band_m
                   and np.mean(np.abs(xd[last])) < config.settle_speed)
    peak_force = float(np.nanmax(np.abs(f)))
    # Jerk of the beam's true motion (the experimenter's view; the measured velocity's noise
    # differentiated twice would dominate it): the same signal as the demonstrated maximum.
    jerk_t = np.abs(jerk_of(tr["xd_true"], dt))
    jerk = float(jerk_t.max())
    peak_speed = float(xd.max())
    ratio = peak_speed / st["peak_speed"]
    dip = float(np.max(np.maximum.accumulate(x) - x))
    checks = [("not_reached", reached), ("force", peak_force <= config.max_force_N),
              ("jerk", jerk <= config.jerk_factor * st["max_jerk"]),
              ("dynamics", config.speed_ratio_range[0] <= ratio <= config.speed_ratio_range[1]
               and dip <= config.max_dip_m)]
    cause = next((name for name, ok in checks if not ok), None)
    moving = np.abs(xd) > 0.05
    pl = tr["p_leader"]
    share_f = float(np.mean(1.0 - pl[moving])) if moving.any() else float("nan")
    out = {"success": cause is None, "failure_cause": cause, "final_x": float(x[-1]),
           "peak_force_N": peak_force, "peak_jerk": jerk, "peak_speed": peak_speed,
           "speed_ratio": float(ratio), "dip_m": dip, "follower_share": share_f,
           "robot_role": "follower" if share_f > 0.5 else "leader",
           "switches": count_switches(t, pl, xd), "fault_ticks": int(np.sum(tr["fault"] > 0)),
           "min_guard_alpha": float(np.min(tr["alpha"])),
           "guard_engaged": bool(np.min(tr["alpha"]) < 1.0),
           "guard_engage_events": int(np.sum(np.diff(np.r_[0.0, tr["guard_on"]]) > 0.5)),
           "real_time_factor": float(tr["real_time_factor"])}
    if partner.behaviour == "abrupt_stop":
        after = t >= partner.switch_times[0] + partner.delay
        out["after_brake_peak_force_N"] = float(np.nanmax(np.abs(f[after])))
        out["after_brake_peak_jerk"] = float(jerk_t[after].max())
        # The brake's own impact (the partner stops the beam within ~30 ms) sets a jerk peak
        # no likelihood detector can pre-empt; from 0.15 s after the brake on (a fixed
        # window: the 0.1 s dwell of the fixed-time rule plus 50 ms of hand-over), the jerk
        # is the robot's response.
        late = t >= partner.switch_times[0] + partner.delay + 0.15
        out["after_detection_peak_jerk"] = float(jerk_t[late].max())
        pushes = after & (tr["xd_star"] > 0.02) & (f < -3.0)
        out["pushes_up_s"] = float(np.sum(pushes) * dt)
    return out


def trial_partner(config: Config, trial_id: int, seed: int) -> PartnerParams:
    subject, behaviour = trial_plan(config, trial_id)
    return sample_partner(make_rng(seed, 11), behaviour, base=subject_params(config, subject))


def trial_traces(config: Config, models: LiftModels, trial_id: int, seed: int,
                 variant: str = "gmr", recording=None, dropouts=()) -> tuple[dict, PartnerParams]:
    """Simulates one trial with the ``gmr``, ``guarded`` or ``hmm`` controller."""
    partner = trial_partner(config, trial_id, seed)
    ctrl = {"model": models.lifting_gmr(config.gmr_mode),
            "params": controller_params(config, models, guard=(variant == "guarded")),
            "hmm": models.hmm if variant == "hmm" else None}
    tr = simulate(config, partner=partner, seed=seed, controller=ctrl, recording=recording,
                  dropouts=dropouts)
    return tr, partner


def run_trial(config: Config, models: LiftModels, trial_id: int, seed: int) -> dict:
    """One uninstructed lift with subject ``trial_id % n_subjects``.

    Runs the paper's controller (``gmr``), the guarded controller (``guarded``) and, on
    switching trials, the HMM-weighted variant (``hmm``) with the same person and noise.
    """
    subject, behaviour = trial_plan(config, trial_id)
    out = {"subject": subject, "behaviour": behaviour}
    variants = ["gmr", "guarded"] + (["hmm"] if behaviour in SWITCHING else [])
    for v in variants:
        tr, partner = trial_traces(config, models, trial_id, seed, v)
        out[v] = assess(config, models, tr, partner)
    out["partner"] = partner.to_dict()
    return out


# ------------------------------------------------------------------------------ figures
def _fig_demos(models: LiftModels, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, role, col in ((axes[0], "leader", "tab:red"), (axes[1], "follower", "tab:blue")):
        for d in models.demos[role]:
            ax.plot(d[:, 2], d[:, 1], color=col, lw=0.8, alpha=0.7)
        ax.set_title(f"robot {role} demonstrations")
        ax.set_xlabel("wrist force F (N)")
        ax.axvline(0, color="k", lw=0.5)
    axes[0].set_ylabel("velocity xd (m/s)")
    fig.suptitle("Fig. 2 style: demonstrations in force-velocity space")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _ellipse(ax, mu, cov, **kw):
    from matplotlib.patches import Ellipse

    vals, vecs = np.linalg.eigh(cov)
    ang = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
    w, h = 2 * 2 * np.sqrt(np.maximum(vals[::-1], 0))
    ax.add_patch(Ellipse(mu, w, h, angle=ang, **kw))


def _fig_gmm(models: LiftModels, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = models.gmr
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for (ax, (i, j), lab) in ((axes[0], (0, 1), "height x (m)"), (axes[1], (2, 1), "F (N)")):
        for role in ("leader", "follower"):
            for d in models.demos[role]:
                ax.plot(d[:, i], d[:, j], ".", ms=0.5, color="tab:red" if role == "leader"
                        else "tab:blue", alpha=0.3)
        for k in range(g.n_components_):
            idx = [i, j]
            _ellipse(ax, g.means_[k, idx], g.covariances_[k][np.ix_(idx, idx)],
                     facecolor="0.6" if g.component_source_[k] == LEADER else "white",
                     edgecolor="k", alpha=0.6)
        ax.set_xlabel(lab)
        ax.set_ylabel("xd (m/s)")
        ax.autoscale_view()
    axes[0].set_title("GMM (x, xd): gray = robot leader, white = robot follower")
    axes[1].set_title("GMM (F, xd)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig_traces(cases: list[tuple[str, dict]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for label, tr in cases:
        axes[0].plot(tr["t"], tr["x"], label=label)
        axes[1].plot(tr["t"], tr["xd"], label=label)
        axes[2].plot(tr["t"], tr["F"], label=label)
        axes[3].plot(tr["t"], tr["p_leader"], label=label)
    for ax, lab in zip(axes, ("x (m)", "xd (m/s)", "F (N)", "P(robot leader)"), strict=True):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ run / eval
def controller_step_us(models: LiftModels, config: Config, n: int = 2000) -> float:
    """Mean wall time of one controller tick (:meth:`AdmittanceLaw.step`) on demo samples."""
    from lfd_drake.learning.lifting import AdmittanceLaw

    law = AdmittanceLaw(models.lifting_gmr(config.gmr_mode),
                        controller_params(config, models, guard=True))
    data = np.concatenate(models.demos["leader"] + models.demos["follower"])
    data = data[np.linspace(0, len(data) - 1, n).astype(int)]
    s = law.initial_state()
    for row in data[:100]:
        s = law.step(s, *row)
    start = time.perf_counter()
    for row in data:
        s = law.step(s, *row)
    return (time.perf_counter() - start) / len(data) * 1e6


def run_episode(config: Config, models: LiftModels, seed: int, out_dir: Path,
                record: bool) -> dict:
    """A follower-then-leader subject lifts with the robot; a force dropout mid-lift."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    partner = sample_partner(make_rng(seed, 20), "follower_to_leader",
                             base=subject_params(config, 0))
    ctrl = {"model": models.lifting_gmr(config.gmr_mode),
            "params": controller_params(config, models, guard=True), "hmm": None}
    kw = dict(partner=partner, seed=seed, controller=ctrl, dropouts=[config.dropout])
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(0.9, -2.6, 1.6), target_xyz=(0.9, 0.0, 0.95)) as rec:
            tr = simulate(config, recording=rec, **kw)
            rec.save(out_dir / "recording.html")
    else:
        tr = simulate(config, **kw)
    metrics = assess(config, models, tr, partner)
    t0, t1 = config.dropout
    during = (tr["t"] >= t0 + config.control_dt_s * 2) & (tr["t"] < t1)
    metrics["dropout"] = {"window_s": list(config.dropout),
                          "flagged_during": bool(np.all(tr["fault"][during] > 0)),
                          "recovered_after": bool(np.all(tr["fault"][tr["t"] > t1 + 0.05] == 0))}
    metrics["behaviour"] = partner.behaviour
    metrics["demo_stats"] = {k: v for k, v in models.demo_stats.items()
                             if k != "teaching_partners"}
    _fig_demos(models, out_dir / "fig2_demonstrations.png")
    _fig_gmm(models, out_dir / "fig3_gmm.png")
    _fig_traces([("follower->leader partner", tr)], out_dir / "episode_traces.png",
                "episode: follower->leader subject, force dropout "
                f"{t0:.2f}-{t1:.2f} s")
    metrics["figures"] = ["fig2_demonstrations.png", "fig3_gmm.png", "episode_traces.png"]
    models.save(out_dir / MODEL_FILE)
    metrics["model_files"] = [MODEL_FILE]
    return metrics


def _rate(vals) -> float:
    return float(np.mean(vals)) if len(vals) else float("nan")


def evaluate(config: Config, models: LiftModels, ctx):
    """Sec. IV: ``ctx.n_trials`` uninstructed lifts by 13 subjects, plus guard and HMM."""
    from lfd_drake.eval.report import Report

    outcomes = ctx.run(run_trial, config, ctx.n_trials, models=models, desc=NAME)
    ok = [o for o in outcomes if o.ok]
    m = [o.metrics for o in ok]
    succ = [r for r in m if r["gmr"]["success"]]
    n = len(m)
    causes: dict[str, int] = {}
    for r in m:
        c = r["gmr"]["failure_cause"]
        if c:
            causes[c] = causes.get(c, 0) + 1
    by_beh = {}
    for b in BEHAVIOURS:
        rs = [r for r in m if r["behaviour"] == b]
        if rs:
            by_beh[b] = {"n": len(rs), "n_success": sum(r["gmr"]["success"] for r in rs),
                         "n_success_guarded": sum(r["guarded"]["success"] for r in rs),
                         "n_switch_detected": sum(r["gmr"]["switches"] > 0 for r in rs)}
    n_follow = sum(r["gmr"]["robot_role"] == "follower" for r in succ)
    switch_trials = [r for r in m if r["behaviour"] in SWITCHING]
    abrupt = [r for r in m if r["behaviour"] == "abrupt_stop"]
    others = [r for r in m if r["behaviour"] != "abrupt_stop"]
    step_us = controller_step_us(models, config)

    def mean_of(rs, variant, key):
        v = [r[variant][key] for r in rs if key in r[variant]]
        return float(np.mean(v)) if v else float("nan")

    metrics = {
        "n_trials": n, "n_subjects": config.n_subjects,
        "n_success": len(succ), "success_rate": len(succ) / n if n else float("nan"),
        "failures_by_cause": causes,
        "n_robot_follower_successes": n_follow,
        "follower_share_of_successes": n_follow / len(succ) if succ else float("nan"),
        "switches_detected": sum(r["gmr"]["switches"] > 0 for r in succ),
        "switch_events_in_successes": int(sum(r["gmr"]["switches"] for r in succ)),
        "by_behaviour": by_beh,
        "abrupt_stop": {
            "n_trials": len(abrupt),
            "peak_force_N": mean_of(abrupt, "gmr", "after_brake_peak_force_N"),
            "peak_force_N_guarded": mean_of(abrupt, "guarded", "after_brake_peak_force_N"),
            "peak_jerk": mean_of(abrupt, "gmr", "after_brake_peak_jerk"),
            "peak_jerk_guarded": mean_of(abrupt, "guarded", "after_brake_peak_jerk"),
            "peak_jerk_after_detection": mean_of(abrupt, "gmr", "after_detection_peak_jerk"),
            "peak_jerk_after_detection_guarded": mean_of(abrupt, "guarded",
                                                         "after_detection_peak_jerk"),
            "pushes_up_s": mean_of(abrupt, "gmr", "pushes_up_s"),
            "pushes_up_s_guarded": mean_of(abrupt, "guarded", "pushes_up_s"),
        },
        "guard": {
            "threshold_nats": models.guard_threshold,
            "engage_level_nats": models.guard_engage_nats,
            "success_rate_other_trials": _rate([r["gmr"]["success"] for r in others]),
            "success_rate_other_trials_guarded": _rate([r["guarded"]["success"]
                                                        for r in others]),
            "n_other_trials": len(others),
            "n_other_trials_engaged": sum(r["guarded"]["guard_engaged"] for r in others),
            "n_other_trials_outcome_changed": sum(r["gmr"]["success"] != r["guarded"]["success"]
                                                  for r in others),
            "n_abrupt_trials_engaged": sum(r["guarded"]["guard_engaged"] for r in abrupt),
            # release/re-engage cycling: trials in which the guard engaged more than once
            "n_other_trials_cycling": sum(r["guarded"]["guard_engage_events"] > 1
                                          for r in others),
            "n_abrupt_trials_cycling": sum(r["guarded"]["guard_engage_events"] > 1
                                           for r in abrupt),
            "engage_events_other_trials": int(sum(r["guarded"]["guard_engage_events"]
                                                  for r in others)),
            "engage_events_abrupt_trials": int(sum(r["guarded"]["guard_engage_events"]
                                                   for r in abrupt)),
            "max_engage_events": int(max((r["guarded"]["guard_engage_events"] for r in m),
                                         default=0)),
        },
        "hmm_vs_gmm": {
            "n_switching_trials": len(switch_trials),
            "switches_detected_gmm": sum(r["gmr"]["switches"] > 0 for r in switch_trials),
            "switches_detected_hmm": sum(r["hmm"]["switches"] > 0 for r in switch_trials),
            "success_gmm": sum(r["gmr"]["success"] for r in switch_trials),
            "success_hmm": sum(r["hmm"]["success"] for r in switch_trials),
        },
        "controller_step_us": step_us,
        "real_time_factor_mean": _rate([r["gmr"]["real_time_factor"] for r in m]),
        "model": {k: v for k, v in models.demo_stats.items() if k != "teaching_partners"},
        "per_trial": [{"trial_id": o.trial_id, "seed": o.seed, "subject": o.metrics["subject"],
                       "behaviour": o.metrics["behaviour"],
                       "success": o.metrics["gmr"]["success"],
                       "cause": o.metrics["gmr"]["failure_cause"],
                       "robot_role": o.metrics["gmr"]["robot_role"],
                       "switches": o.metrics["gmr"]["switches"],
                       "final_x": o.metrics["gmr"]["final_x"],
                       "peak_force_N": o.metrics["gmr"]["peak_force_N"],
                       "success_guarded": o.metrics["guarded"]["success"],
                       "cause_guarded": o.metrics["guarded"]["failure_cause"],
                       "guard_engaged": o.metrics["guarded"]["guard_engaged"],
                       "guard_engage_events": o.metrics["guarded"]["guard_engage_events"],
                       "final_x_guarded": o.metrics["guarded"]["final_x"]} for o in ok],
    }
    figures = _eval_figures(config, models, ok, Path(ctx.out_dir))
    md = _markdown(config, metrics)
    return Report(metrics=metrics, markdown=md, figures=figures, outcomes=outcomes)


def _eval_figures(config: Config, models: LiftModels, ok, out_dir: Path) -> list[str]:
    out_dir.mkdir(parents=True, exist_ok=True)
    _fig_demos(models, out_dir / "fig2_demonstrations.png")
    _fig_gmm(models, out_dir / "fig3_gmm.png")
    figs = ["fig2_demonstrations.png", "fig3_gmm.png"]
    cases = []
    for beh in ("leader", "follower", "follower_to_leader", "double_switch"):
        pick = [o for o in ok if o.metrics["behaviour"] == beh]
        pick = [o for o in pick if o.metrics["gmr"]["success"]] or pick
        if pick:
            tr, _ = trial_traces(config, models, pick[0].trial_id, pick[0].seed)
            cases.append((f"{beh} subject (trial {pick[0].trial_id})", tr))
    if cases:
        _fig_traces(cases, out_dir / "trial_traces.png",
                    "x, xd, F and robot-leader share for leader / follower / switching subjects")
        figs.append("trial_traces.png")
    ab = [o for o in ok if o.metrics["behaviour"] == "abrupt_stop"]
    if ab:
        o = ab[0]
        tr_u, _ = trial_traces(config, models, o.trial_id, o.seed, "gmr")
        tr_g, _ = trial_traces(config, models, o.trial_id, o.seed, "guarded")
        _fig_traces([("unguarded (paper)", tr_u), ("OOD guard", tr_g)],
                    out_dir / "abrupt_stop.png", f"abrupt stop (trial {o.trial_id})")
        figs.append("abrupt_stop.png")
    sw = [o for o in ok if o.metrics["behaviour"] in SWITCHING]
    if sw:
        o = sw[0]
        tr_u, _ = trial_traces(config, models, o.trial_id, o.seed, "gmr")
        tr_h, _ = trial_traces(config, models, o.trial_id, o.seed, "hmm")
        _fig_traces([("GMM responsibilities", tr_u), ("HMM forward variable", tr_h)],
                    out_dir / "hmm_vs_gmm.png",
                    f"{o.metrics['behaviour']} subject (trial {o.trial_id}): GMM vs HMM weights")
        figs.append("hmm_vs_gmm.png")
    return figs


def _markdown(config: Config, m: dict) -> str:
    P = PAPER
    pct = lambda a, b: f"{a}/{b} ({a / b:.0%})" if b else "n/a"  # noqa: E731
    rows = [
        "| quantity | paper (HRP-2, 13 subjects) | this simulation |", "|---|---|---|",
        f"| successful lifts | {pct(P['n_success'], P['n_trials'])} | "
        f"{pct(m['n_success'], m['n_trials'])} |",
        f"| robot follower among successes | {pct(P['n_follower'], P['n_success'])} | "
        f"{pct(m['n_robot_follower_successes'], m['n_success'])} |",
        f"| successful trials with a role switch | {P['switches']} | {m['switches_detected']} |",
        "| abrupt stop: robot pushes up against the brake | yes (jerky, unstable) | "
        f"{m['abrupt_stop']['pushes_up_s']:.2f} s per trial |",
    ]
    a = m["abrupt_stop"]
    g = m["guard"]
    h = m["hmm_vs_gmm"]
    causes = ", ".join(f"{k}: {v}" for k, v in sorted(m["failures_by_cause"].items())) or "none"
    beh = ["| behaviour | trials | success (paper ctrl) | success (guard) | switch seen |",
           "|---|---|---|---|---|"]
    beh += [f"| {b} | {v['n']} | {v['n_success']} | {v['n_success_guarded']} | "
            f"{v['n_switch_detected']} |" for b, v in m["by_behaviour"].items()]
    return "\n".join([
        "## Sec. IV reproduction", "", *rows, "", f"Failures by cause: {causes}.", "",
        *beh, "",
        "## Out-of-distribution guard (abrupt stop)", "",
        "| | unguarded (paper) | guarded |", "|---|---|---|",
        f"| peak wrist force after the brake (N) | {a['peak_force_N']:.1f} | "
        f"{a['peak_force_N_guarded']:.1f} |",
        f"| peak jerk after the brake (m/s^3) | {a['peak_jerk']:.1f} | "
        f"{a['peak_jerk_guarded']:.1f} |",
        f"| peak jerk from 0.15 s after the brake (m/s^3) | "
        f"{a['peak_jerk_after_detection']:.1f} | {a['peak_jerk_after_detection_guarded']:.1f} |",
        f"| time pushing up against the brake (s) | {a['pushes_up_s']:.2f} | "
        f"{a['pushes_up_s_guarded']:.2f} |",
        f"| success rate, all other trials | {g['success_rate_other_trials']:.2f} | "
        f"{g['success_rate_other_trials_guarded']:.2f} |", "",
        f"Guard threshold {g['threshold_nats']:.1f} nats (held-out quantile), CUSUM engage "
        f"level {g['engage_level_nats']:.1f} nats (0: fixed dwell); it engaged in "
        f"{g['n_abrupt_trials_engaged']}/{a['n_trials']} abrupt-stop trials and in "
        f"{g['n_other_trials_engaged']}/{g['n_other_trials']} other trials; the outcome "
        f"(success or not) of {g['n_other_trials_outcome_changed']} other trials differs "
        "between the two controllers (a trial where the guard never engages is identical). "
        f"It engaged more than once (release and re-engage) in {g['n_other_trials_cycling']} "
        f"other trials and in {g['n_abrupt_trials_cycling']} abrupt-stop trials.",
        "",
        "## GMM responsibilities vs HMM forward variable (switching subjects)", "",
        "| | GMM (paper) | HMM |", "|---|---|---|",
        f"| trials with a detected switch (of {h['n_switching_trials']}) | "
        f"{h['switches_detected_gmm']} | {h['switches_detected_hmm']} |",
        f"| successful lifts | {h['success_gmm']} | {h['success_hmm']} |", "",
        f"Controller tick: {m['controller_step_us']:.1f} µs (period "
        f"{config.control_dt_s * 1e6:.0f} µs); closed-loop real-time factor "
        f"{m['real_time_factor_mean']:.1f}.", ""])


if __name__ == "__main__":
    import sys

    from lfd_drake.cli import scenario_main

    sys.exit(scenario_main(sys.modules[__name__]))
