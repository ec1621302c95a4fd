"""Task metrics of container_emptying: exits, starts, leave-one-out, the target verdict.

Everything here reads rows, demonstrations or fitted models; nothing builds a diagram.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.eval import stats
from lfd_drake.eval.timing import per_row_us
from lfd_drake.learning.features.mutual_information import cross_demo_unexplained_variance
from lfd_drake.learning.gaussian import bhattacharyya_coefficient
from lfd_drake.partners.haptic_teacher import HOLE_SIDE, HOLE_XY, INNER_HALF
from lfd_drake.seeds import rng

#: Ball mass (kg), as in the ``ball`` model.
BALL_MASS = 0.05
#: Gravity (m/s^2), as the mass compensation uses it.
G = 9.81
#: Noise standard deviations within which a ball near the centre reads like no ball
#: (see :func:`centre_radius`).
CENTRE_K_SIGMA = 3.0
#: The ball has left the box when its centre is this far below the floor (m, box frame).
EXIT_DEPTH_M = -0.02
#: The key that names a start in each condition's trial rows (pairs runs by start).
PAIR_KEYS = {"trained": "position_id", "random": "random_index", "centre": "centre_index",
             "aliased": "aliased_index"}
#: Significance level of the paired comparisons in :func:`target_verdict`.
TARGET_ALPHA = 0.05
#: Success rate the target asks of GMRa from random positions.
TARGET_SUCCESS = 0.9
#: The pairs :func:`pool` compares: (first driver, second driver).
POOL_PAIRS = (("gmra", "gmr"), ("gmra", "teacher"), ("gmr", "teacher"))


# ------------------------------------------------------------------------- the ball
def ball_in_box(plant, plant_ctx, mount, ball) -> np.ndarray:
    """Ball centre in the container (mount) frame."""
    X_WC = mount.CalcPoseInWorld(plant_ctx)
    return X_WC.inverse() @ plant.EvalBodyPoseInWorld(plant_ctx, ball).translation()


def crossing_time(t_prev: float, z_prev, t: float, z: float, level: float) -> float:
    """When a falling ball crossed ``level``: linear interpolation between two samples.

    The simulation is checked every 20 ms; the first sample below ``level`` at ``t``
    (height ``z``) and the one before at ``t_prev`` (``z_prev``, ``None`` if there is none)
    bracket the crossing, so the time to empty is not quantised to the check period.
    Without a bracketing sample above ``level`` the sample time ``t`` is returned.
    """
    if z_prev is None or not z_prev > level or not z < level:
        return float(t)
    return float(t_prev + (t - t_prev) * (z_prev - level) / (z_prev - z))


def exited_through_hole(p_exit, max_z: float) -> bool:
    """Whether a ball first seen 2 cm below the floor at ``p_exit`` left through the hole.

    It must be under the hole (3 cm of slack on its open sides and 1.5 cm beyond the wall,
    for the box moving while it falls) and must never have risen to the wall top (a ball
    thrown over a wall is a spill).
    """
    x, y = float(p_exit[0]), float(p_exit[1])
    half = HOLE_SIDE / 2
    return (abs(x - HOLE_XY[0]) < half + 0.03 and HOLE_XY[1] - half - 0.03 < y
            < INNER_HALF + 0.015 and max_z < 0.06)


# ------------------------------------------------------------------------- starts
def random_position(config, index: int) -> np.ndarray:
    """Random initial position ``index`` (uniform on the floor, away from the hole).

    Rejected: starts within 2 cm of the hole's span, i.e. ``|x - x_hole| < 0.045`` and
    ``y > 0.03`` for the hole against the +y wall. Drawn from
    ``rng(random_seed, "random_start", index)`` (:func:`lfd_drake.seeds.rng`).
    """
    gen = rng(config.random_seed, "random_start", index)
    half = HOLE_SIDE / 2
    while True:
        xy = gen.uniform(-0.075, 0.075, 2)
        if not (abs(xy[0] - HOLE_XY[0]) < half + 0.02 and xy[1] > HOLE_XY[1] - half - 0.02):
            return xy


def centre_radius(config) -> float:
    """Radius (m) of the floor-centre disc where a resting ball reads like no ball.

    A ball of mass ``m`` resting at ``r`` from the floor centre (on the sensor axis) loads
    the level box with a torque of magnitude ``m g r`` (``Tx = m g y``, ``Ty = -m g x``);
    with the ball gone the compensated torques read zero plus noise. The policy decides
    whether to move on its first readings, and the low-pass filter is initialised on the
    first raw sample (:class:`~lfd_drake.systems.signals.lowpass.ButterworthLowPass`), so
    these carry the sensor's own per-sample noise ``noise_torque`` (the filtered
    steady-state noise, about 0.1 of it, is reached only after ~0.1 s). The disc is where
    the ball's torque is within :data:`CENTRE_K_SIGMA` of those standard deviations of the
    "ball gone" reading: ``r = k noise_torque / (m g)`` -- 12.2 mm for 2e-3 N m, 50 g and
    k = 3.
    """
    return CENTRE_K_SIGMA * config.noise_torque / (BALL_MASS * G)


def centre_position(config, index: int) -> np.ndarray:
    """Centre start ``index``: uniform in the disc of :func:`centre_radius` at the centre.

    Drawn from ``rng(random_seed, "centre_start", index)``, a stream separate from
    :func:`random_position`'s ``"random_start"``.
    """
    gen = rng(config.random_seed, "centre_start", index)
    r = centre_radius(config) * np.sqrt(gen.uniform())
    phi = gen.uniform(0.0, 2 * np.pi)
    return np.array([r * np.cos(phi), r * np.sin(phi)])


# ------------------------------------------------------------------- offline metrics
def leave_one_out(config, models) -> dict:
    """Synthesise every held-out demonstration's velocities from its wrench sequence."""
    from lfd_drake.eval.motion import rms_acceleration, velocity_mse

    g = models.gmra_loo
    dt = config.control_period_s
    rows = []
    for i in models.loo_test:
        d = models.demos[i]
        x = d.wrench[:, models.selected]
        y_a = g.predict_sequence(x)
        y_r = g.predict_gmr(x)
        rows.append({"position_id": d.position_id,
                     "mse_gmra": velocity_mse(y_a, d.omega), "mse_gmr": velocity_mse(y_r, d.omega),
                     "smooth_teacher": rms_acceleration(d.omega, dt),
                     "smooth_gmra": rms_acceleration(y_a, dt),
                     "smooth_gmr": rms_acceleration(y_r, dt)})
    mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k != "position_id"}
    return {"per_position": rows, **mean}


def policy_step_us(models, n: int = 2000) -> dict:
    """Per-tick cost (µs) of ``GMRa.step`` (online forward step + eq. (8)) and of the GMR
    step (eq. (7), same dropout policy), over the first ``n`` demonstration rows."""
    g = models.gmra
    x = np.concatenate([d.wrench[:, models.selected] for d in models.demos])[:n]
    g.reset()
    gmra = per_row_us(g.step, x)
    g.reset()
    state = g.initial_state()
    gmr = per_row_us(lambda row: g.advance(state, row, gmr=True), x)
    return {"gmra": gmra, "gmr": gmr}


def multivalued_analysis(models) -> dict:
    """The state pair most overlapping in input space, with its output separation.

    Also how multi-valued the demonstrations are: the fraction of the joint-velocity
    variance left unexplained by the selected torques alone (nearest neighbours from other
    demonstrations), and by the torques plus the teacher's phase (the context an HMM state
    can carry).
    """
    X = np.concatenate([d.wrench[:, models.selected] for d in models.demos])
    Y = np.concatenate([d.omega for d in models.demos])
    P = np.concatenate([d.phase for d in models.demos])
    groups = np.concatenate([np.full(len(d.t), i) for i, d in enumerate(models.demos)])
    unexplained = {
        "torques": cross_demo_unexplained_variance(X, Y, groups),
        # phase as a column far larger than any torque distance: neighbours share a phase
        "torques_and_phase": cross_demo_unexplained_variance(
            np.column_stack([X / X.std(axis=0), 100.0 * P]), Y, groups),
    }
    g = models.gmra
    d_in = len(models.selected)
    best = None
    for i in range(g.n_states):
        for j in range(i + 1, g.n_states):
            bc = bhattacharyya_coefficient(g.means[i, :d_in], g.covars[i, :d_in, :d_in],
                                           g.means[j, :d_in], g.covars[j, :d_in, :d_in])
            sep = float(np.linalg.norm(g.means[i, d_in:] - g.means[j, d_in:]))
            score = bc * sep
            if best is None or score > best["score"]:
                best = {"states": [i, j], "input_overlap_bc": bc,
                        "output_mean_distance_rad_s": sep, "score": score}
    best["unexplained_output_variance"] = unexplained
    return best


def model_metrics(models) -> dict:
    """Feature selection and the fitted HMMs."""
    from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS

    return {
        "n_demonstrations": len(models.demos),
        "n_demonstrations_recorded": models.n_demos_recorded or len(models.demos),
        "selected_features": [WRENCH_CHANNELS[i] for i in models.selected],
        "mi_scores": {c: float(s) for c, s in zip(WRENCH_CHANNELS, models.mi_scores,
                                                    strict=True)},
        "hmm": {"n_states": models.gmra.n_states, "startprob": models.gmra.startprob,
                "transmat": models.gmra.transmat},
        "hmm_subset": {"n_states": models.gmra_subset.n_states,
                       "transmat": models.gmra_subset.transmat},
    }


# -------------------------------------------------------------------- closed loop
def closed_loop_metrics(config, conds: dict, drivers) -> dict:
    """Success, times, paired comparisons and spills per condition.

    Args:
        config: The scenario's ``Config``.
        conds: ``{condition: rows}`` for ``trained``, ``random``, ``centre``.
        drivers: The drivers run (GMRa, GMR and, with the reference, the teacher).
    """
    lim = config.time_limit_s
    tr, rr = conds["trained"], conds["random"]
    pc = stats.paired_comparison
    return {
        "success_rate": {c: {d: stats.success_rate(rows, d) for d in drivers}
                         for c, rows in conds.items()},
        "mean_time_to_empty_s": {"gmra": stats.mean_success_time(tr + rr, "gmra"),
                                 "gmr": stats.mean_success_time(tr + rr, "gmr")},
        "mean_time_to_empty_s_by_condition": {
            c: {d: stats.mean_success_time(rows, d) for d in drivers}
            for c, rows in conds.items()},
        "time_to_empty_s_quantiles": {
            c: {d: stats.time_quantiles(rows, d, lim) for d in drivers}
            for c, rows in conds.items()},
        "paired_time_to_empty": {c: pc(rows, PAIR_KEYS[c], lim, "gmra", "gmr")
                                 for c, rows in conds.items()},
        "paired_vs_teacher": {c: {p: pc(rows, PAIR_KEYS[c], lim, p, "teacher")
                                  for p in ("gmra", "gmr")}
                              for c, rows in conds.items()}
        if config.teacher_reference else None,
        "centre_disc": {"radius_m": centre_radius(config), "k_sigma": CENTRE_K_SIGMA,
                        "noise_torque_n_m": config.noise_torque, "ball_mass_kg": BALL_MASS,
                        "n_starts": config.n_centre},
        "spill_rate": {d: float(np.mean([r["spilled"] for r in tr + rr if r["driver"] == d]))
                       if tr + rr else None for d in ("gmra", "gmr")},
    }


def target_verdict(success_random: dict, paired_random: dict | None) -> dict:
    """The issue's target, checked: GMRa empties the box from >= 90 % of the random
    positions and beats GMR there.

    "Beats" is decided on the paired runs from the same starts, each test two-sided at
    :data:`TARGET_ALPHA`: first on success (exact McNemar test on the starts only one
    policy emptied; the one with more wins), else on the time to empty (Wilcoxon
    signed-rank test, failures counted at the time limit; the sign of the Hodges-Lehmann
    estimate says who is faster); otherwise the two tie. A lead that the tests cannot tell
    from noise -- one start more emptied, or a few milliseconds -- is a tie.
    """
    g, b = success_random.get("gmra"), success_random.get("gmr")
    if g is None or b is None or paired_random is None:
        return {"met": False, "comparison": "not run", "gmra_success_ok": False}
    p = paired_random
    if p["mcnemar_p"] < TARGET_ALPHA:
        comp = "gmra" if p["gmra_only_success"] > p["gmr_only_success"] else "gmr"
        basis = "success (paired)"
    elif p["wilcoxon_p"] < TARGET_ALPHA:
        comp = "gmra" if p["hodges_lehmann_s"] < 0 else "gmr"
        basis = "paired time to empty"
    else:
        comp, basis = "tie", "paired success and time to empty"
    ok = bool(g >= TARGET_SUCCESS)
    return {"met": bool(ok and comp == "gmra"), "gmra_success_ok": ok, "comparison": comp,
            "decided_on": basis, "alpha": TARGET_ALPHA}


# -------------------------------------------------------------------------- pooling
def pool(docs: list[dict], name: str = "container_emptying") -> dict:
    """The scenario's pooling hook (:func:`lfd_drake.eval.pool.pool_reports` calls it).

    Every comparison is recomputed from the reports' trial rows, so reports written before
    a field was added pool too. For each condition and each pair of :data:`POOL_PAIRS`:

    * ``per_report``: the paired comparison within each report;
    * ``pooled``: all reports' pairs together, paired by (report, start) -- a start is
      never paired across reports. The tests then treat every pair as independent;
    * ``per_start``: the evaluations share their start positions (the seed changes the
      demonstrations, the models and the noise, not the starts), so the pairs from one
      start are not independent draws. Here each start's difference is averaged over the
      reports first and the difference tests run on those means (one per start).

    Each report's ``target`` is :func:`target_verdict` recomputed from its rows (not the
    stored one, which older reports lack or decided under an earlier rule).

    Args:
        docs: The report documents (each with its file under ``"path"``).
        name: The scenario name the reports must carry.

    Returns:
        ``{"reports": [{path, seed, target, n_teacher_runs}], "per_report": {pair:
        {condition: [comparison per report]}}, "pooled": {pair: {condition: comparison}},
        "per_start": {pair: {condition: tests}}, "success_rate": {condition: {driver:
        pooled rate}}}`` with pair keys like ``"gmra-gmr"``; a comparison is ``None`` where
        no report has both drivers (e.g. no teacher runs), and ``n_reports`` in it says how
        many did.

    Raises:
        ValueError: a report is not a ``container_emptying`` evaluation, or has another
            time limit than the first.
    """
    reports, lim = [], None
    for doc in docs:
        f = doc.get("path", "?")
        m = doc.get("metrics", {})
        if doc.get("scenario") != name or "trials_random" not in m:
            raise ValueError(f"{f} is not a {name} evaluation report")
        lim = float(m["time_limit_s"]) if lim is None else lim
        if float(m["time_limit_s"]) != lim:
            raise ValueError(f"{f}: time limit {m['time_limit_s']} s differs from {lim} s")
        reports.append((f, doc, m))
    out = {"reports": [], "per_report": {}, "pooled": {}, "per_start": {},
           "success_rate": {}}
    pc = stats.paired_comparison
    for f, doc, m in reports:
        rr = m["trials_random"]
        out["reports"].append({
            "path": str(f), "seed": doc.get("seed"),
            "target": target_verdict({d: stats.success_rate(rr, d) for d in ("gmra", "gmr")},
                                     pc(rr, PAIR_KEYS["random"], lim, "gmra", "gmr")),
            "n_teacher_runs": sum(r["driver"] == "teacher" for c in PAIR_KEYS
                                  for r in m.get(f"trials_{c}", []))})
    for a, b in POOL_PAIRS:
        pair = f"{a}-{b}"
        per, pooled, per_start = {}, {}, {}
        for c, key in PAIR_KEYS.items():
            runs = [m.get(f"trials_{c}", []) for _, _, m in reports]
            per[c] = [pc(r, key, lim, a, b) for r in runs]
            tagged = [{**r, "_pair": (n, r[key])} for n, rs in enumerate(runs) for r in rs]
            pooled[c] = pc(tagged, "_pair", lim, a, b)
            by_start = {}
            for rs in runs:
                for k, (d, _, _) in stats.paired_differences(rs, key, lim, a, b).items():
                    by_start.setdefault(k, []).append(d)
            per_start[c] = (None if not by_start else
                            {**stats.difference_tests([np.mean(v) for v in by_start.values()],
                                                      a, b),
                             "n_starts": len(by_start)})
            n_rep = sum(p is not None for p in per[c])
            for res in (pooled[c], per_start[c]):
                if res is not None:
                    res["n_reports"] = n_rep
        out["per_report"][pair], out["pooled"][pair] = per, pooled
        out["per_start"][pair] = per_start
    for c in PAIR_KEYS:
        rows = [r for _, _, m in reports for r in m.get(f"trials_{c}", [])]
        out["success_rate"][c] = {d: stats.success_rate(rows, d)
                                  for d in ("gmra", "gmr", "teacher")}
    return out
