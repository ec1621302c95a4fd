"""Task metrics of the collaborative lifting scenario: the trial plan (subjects and their
behaviours), the success definition (:func:`assess`), role switches, the demonstration
statistics, the controller's cost and the evaluation summary."""

from __future__ import annotations

import numpy as np

from lfd_drake.eval.motion import jerk_of, moving_average
from lfd_drake.eval.stats import mcnemar_exact
from lfd_drake.eval.timing import per_row_us
from lfd_drake.learning.lifting import FOLLOWER, LEADER, AdmittanceLaw, AdmittanceParams, LiftModels
from lfd_drake.learning.lifting.blend import UncertaintyAwareLaw, calibrate_trust
from lfd_drake.partners.lift_partner import (
    BEHAVIOURS,
    PartnerParams,
    adaptive_partner,
    sample_adaptation,
    sample_partner,
)
from lfd_drake.seeds import rng

#: Trials of the full protocol (the abrupt-stop trials are spread over their ids).
DEFAULT_TRIALS = 71
#: Behaviours with a role switch.
SWITCHING = ("follower_to_leader", "leader_to_follower", "double_switch")


def _rate(vals) -> float:
    return float(np.mean(vals)) if len(vals) else float("nan")


def trial_plan(config, trial_id: int) -> tuple[int, str]:
    """``(subject, behaviour)`` of trial ``trial_id`` (independent of the trial count).

    Subjects take turns (``trial_id % n_subjects``); the ``n_abrupt_stop`` abrupt-stop
    trials are spread evenly over the first :data:`DEFAULT_TRIALS` ids; every other trial's
    behaviour is drawn from ``behaviour_mix`` by ``rng(population_seed, "behaviour",
    trial_id)`` (the subjects were not instructed).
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
    gen = rng(config.population_seed, "behaviour", trial_id)
    return subject, names[int(gen.choice(len(names), p=p / p.sum()))]


def subject_params(config, subject: int) -> PartnerParams:
    """Person-level parameters of test subject ``subject`` (same in all their trials), drawn
    by ``rng(population_seed, "subject", subject)``."""
    return sample_partner(rng(config.population_seed, "subject", subject))


def trial_partner(config, trial_id: int, seed: int, adaptive: bool = False) -> PartnerParams:
    """The subject of trial ``trial_id`` with this trial's draws (switch times...), drawn by
    ``rng(seed, "partner_params")``; ``adaptive``: the same person and draws with the
    subject's adaptation (:func:`~lfd_drake.partners.lift_partner.sample_adaptation` by
    ``rng(population_seed, "adaptation", subject)``, a person-level trait like the rest)."""
    subject, behaviour = trial_plan(config, trial_id)
    p = sample_partner(rng(seed, "partner_params"), behaviour,
                       base=subject_params(config, subject))
    if adaptive:
        p = adaptive_partner(p, sample_adaptation(rng(config.population_seed, "adaptation",
                                                      subject)))
    return p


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
    moving = np.abs(moving_average(np.asarray(xd, dtype=float), max(1, int(round(0.05 / dt))))
                    ) > moving_speed
    if not moving.any():
        return 0
    p = moving_average(np.nan_to_num(np.asarray(p_leader)[moving], nan=0.5),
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


def assess(config, models: LiftModels, tr: dict, partner: PartnerParams) -> dict:
    """Success (see :mod:`lfd_drake.scenarios.collaborative_lifting`), its cause, role share,
    switches, peaks."""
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
    at_peak = int(np.argmax(jerk_t))
    peak_speed = float(xd.max())
    ratio = peak_speed / st["peak_speed"]
    dip = float(np.max(np.maximum.accumulate(x) - x))
    checks = [("not_reached", reached), ("force", peak_force <= config.max_force_N),
              ("jerk", jerk <= config.jerk_factor * st["max_jerk"]),
              ("dynamics", config.speed_ratio_range[0] <= ratio
               <= config.speed_ratio_range[1]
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
           "peak_jerk_t_s": float(t[at_peak]),
           # the peak within 50 ms of a role change (or brake) of the partner taking effect
           "peak_jerk_at_partner_switch": bool(any(
               abs(t[at_peak] - (ts + partner.delay)) <= 0.05 for ts in partner.switch_times)),
           # the blend weight / guard factor when the jerk peaked (1: the learned law alone)
           "alpha_at_peak_jerk": float(np.min(tr["alpha"][max(0, at_peak - 4):at_peak + 1])),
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


def motion_span(tr: dict, threshold: float = 0.01, pad_s: float = 0.25) -> slice:
    """Rows from shortly before motion onset to shortly after it settles."""
    moving = np.flatnonzero(np.abs(tr["xd"]) > threshold)
    dt = tr["t"][1] - tr["t"][0]
    if moving.size == 0:
        lo, hi = 0, len(tr["t"])
    else:
        pad = int(round(pad_s / dt))
        lo, hi = max(0, moving[0] - pad), min(len(tr["t"]), moving[-1] + pad)
    return slice(lo, hi)


def trim(tr: dict) -> np.ndarray:
    """``(x, xd, F)`` over :func:`motion_span`."""
    k = motion_span(tr)
    return np.column_stack([tr["x"][k], tr["xd"][k], tr["F"][k]])


def demo_statistics(config, demos: dict, gmr) -> dict:
    """Reference values of the success definition from the demonstrations: mean peak speed,
    largest demonstrated jerk (true motion and measured velocity), mean lift, peak force,
    components and samples per role, and the teaching partners."""
    every = demos["leader"] + demos["follower"]
    dt = config.control_dt_s
    true_xd = demos["true_xd"]["leader"] + demos["true_xd"]["follower"]
    return {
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


def trust_calibration(config, models: LiftModels):
    """The ``ours`` controller's :class:`~lfd_drake.learning.lifting.blend.TrustCalibration`
    from the taught model: held-out threshold and CUSUM level, demonstrations, demonstrated
    jerk, the guard's time constant (nothing from the evaluation partners)."""
    return calibrate_trust(models.lifting_gmr(config.gmr_mode), models.demos,
                           models.guard_threshold, models.guard_engage_nats,
                           models.demo_stats["max_jerk"],
                           recover_tau=config.admittance.guard_release_s,
                           fall_tau=config.admittance.guard_tau,
                           damping=config.admittance.guard_damping,
                           force_limit=config.max_force_N)


def ours_law(config, models: LiftModels, params: AdmittanceParams) -> UncertaintyAwareLaw:
    """The uncertainty-aware law (``variant="ours"``) on the paper's gains ``params``."""
    return UncertaintyAwareLaw(models.lifting_gmr(config.gmr_mode), params,
                               trust_calibration(config, models))


def controller_row(rs: list, variant: str) -> dict:
    """Success, follower share and switching figures of one controller over trials ``rs``."""
    succ = [r for r in rs if r[variant]["success"]]
    n_follow = sum(r[variant]["robot_role"] == "follower" for r in succ)
    causes: dict[str, int] = {}
    for r in rs:
        c = r[variant]["failure_cause"]
        if c:
            causes[c] = causes.get(c, 0) + 1
    switching = [r for r in rs if r["behaviour"] in SWITCHING]
    jerky = [r[variant] for r in rs if r[variant]["failure_cause"] == "jerk"]
    return {"n_trials": len(rs), "n_success": len(succ),
            "success_rate": len(succ) / len(rs) if rs else float("nan"),
            "n_robot_follower_successes": n_follow,
            "follower_share_of_successes": n_follow / len(succ) if succ else float("nan"),
            "failures_by_cause": causes,
            # jerk failures by where the peak came: within 50 ms of the partner's role
            # change taking effect; else while the law blended (alpha < 1 within 20 ms
            # before it); else with the learned law alone
            "jerk_failures_at_partner_switch": sum(j["peak_jerk_at_partner_switch"]
                                                   for j in jerky),
            "jerk_failures_while_blending": sum(not j["peak_jerk_at_partner_switch"] and
                                                j["alpha_at_peak_jerk"] < 1.0 for j in jerky),
            "jerk_failures_learned_law": sum(not j["peak_jerk_at_partner_switch"] and
                                             j["alpha_at_peak_jerk"] >= 1.0 for j in jerky),
            "n_switching_trials": len(switching),
            "n_success_switching": sum(r[variant]["success"] for r in switching),
            "switches_detected_in_successes": sum(r[variant]["switches"] > 0 for r in succ),
            "by_behaviour": {b: sum(r[variant]["success"] for r in rs if r["behaviour"] == b)
                             for b in BEHAVIOURS if any(r["behaviour"] == b for r in rs)}}


def paired_test(rs: list, a: str, b: str) -> dict:
    """Exact McNemar test of controllers ``a`` and ``b`` on the same trials (common random
    numbers: the same partner draw and sensor noise for both)."""
    only_a = sum(1 for r in rs if r[a]["success"] and not r[b]["success"])
    only_b = sum(1 for r in rs if r[b]["success"] and not r[a]["success"])
    diff = sum(r[a]["success"] for r in rs) - sum(r[b]["success"] for r in rs)
    winner = a if diff > 0 else (b if diff < 0 else "tie")
    return {"n_pairs": len(rs), f"{a}_only_success": only_a, f"{b}_only_success": only_b,
            "mcnemar_p": mcnemar_exact(only_a, only_b), "winner": winner,
            "success_difference": abs(diff)}


def adaptive_summary(m: list) -> dict:
    """``metrics.adaptive_partners``: the ``paper`` (eq. (4)) and ``ours`` rows of
    :func:`controller_row` and their paired test on the trials run with adapting subjects,
    beside the same trials' non-adapting rows (``*_non_adaptive_success_rate``)."""
    rs = [{"behaviour": r["behaviour"], **r["adaptive"]} for r in m if "adaptive" in r]
    same = [r for r in m if "adaptive" in r]
    return {"paper": controller_row(rs, "gmr"), "ours": controller_row(rs, "ours"),
            "paired": paired_test(rs, "ours", "gmr"),
            "paper_non_adaptive_success_rate": _rate([r["gmr"]["success"] for r in same]),
            "ours_non_adaptive_success_rate": _rate([r["ours"]["success"] for r in same])}


def controller_step_us(models: LiftModels, config, params: AdmittanceParams,
                       n: int = 2000, law: AdmittanceLaw | None = None) -> float:
    """Mean wall time (µs) of one controller tick (:meth:`AdmittanceLaw.step`, or ``law``'s)
    on ``n`` demonstration samples, after 100 untimed ones."""
    law = AdmittanceLaw(models.lifting_gmr(config.gmr_mode), params) if law is None else law
    data = np.concatenate(models.demos["leader"] + models.demos["follower"])
    data = data[np.linspace(0, len(data) - 1, n).astype(int)]
    state = [law.initial_state()]

    def tick(row):
        state[0] = law.step(state[0], *row)

    for row in data[:100]:
        tick(row)
    return per_row_us(tick, data)


def summarize(config, models: LiftModels, outcomes, step_us: float,
              step_us_ours: float = float("nan")) -> dict:
    """``report.json``'s metrics from the trial outcomes of :func:`run_trial
    <lfd_drake.scenarios.collaborative_lifting.run_trial>` (see
    docs/scenarios/collaborative_lifting.md for every key)."""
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

    def mean_of(rs, variant, key):
        v = [r[variant][key] for r in rs if key in r[variant]]
        return float(np.mean(v)) if v else float("nan")

    return {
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
        "controllers": {
            "paper": controller_row(m, "gmr"),
            "ours": {**controller_row(m, "ours"), "abrupt_stop": {
                "n_trials": len(abrupt),
                "peak_force_N": mean_of(abrupt, "ours", "after_brake_peak_force_N"),
                "peak_jerk": mean_of(abrupt, "ours", "after_brake_peak_jerk"),
                "peak_jerk_after_detection": mean_of(abrupt, "ours",
                                                     "after_detection_peak_jerk"),
                "pushes_up_s": mean_of(abrupt, "ours", "pushes_up_s")},
                "trust": trust_calibration(config, models).to_dict(),
                "n_trials_blended": sum(r["ours"]["guard_engaged"] for r in m)},
            "paired": paired_test(m, "ours", "gmr"),
        },
        **({"adaptive_partners": adaptive_summary(m)} if any("adaptive" in r for r in m)
           else {}),
        "controller_step_us": step_us,
        "controller_step_us_ours": step_us_ours,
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
                       "final_x_guarded": o.metrics["guarded"]["final_x"],
                       "success_ours": o.metrics["ours"]["success"],
                       "cause_ours": o.metrics["ours"]["failure_cause"]} for o in ok],
    }
