"""Task metrics of tutoring_reproduction."""

from __future__ import annotations

import numpy as np

__all__ = ["rate", "stack_verdict", "summarise"]


def stack_verdict(t, carried, target, t_release, config):
    """Did the carried block rest on the target for ``config.rest_s``?

    The last ``rest_s`` of the log (which ends ``final_hold_s`` after the robot is home,
    at least ``rest_s`` after the release) must all have the carried centre within
    ``config.tol_xy_m`` of the target's in the horizontal plane, ``0.05 +- 0.01`` m above
    it, and the yaw difference modulo a quarter turn (cubes) within ``config.tol_yaw_deg``.

    Returns:
        ``(stacked, final xy error (m), final yaw error (deg))``; errors None without log.
    """
    t = np.asarray(t)
    if t_release is None or len(t) == 0:
        return False, None, None
    window = t >= max(t[-1] - config.rest_s, t_release + 0.2)
    if t[-1] - t_release < config.rest_s or not np.any(window):
        return False, None, None
    d = carried[window] - target[window]
    exy = np.linalg.norm(d[:, :2], axis=1)
    dz = d[:, 2]
    q = np.pi / 2
    eyaw = np.degrees(np.abs((d[:, 3] + q / 2) % q - q / 2))
    ok = (exy < config.tol_xy_m) & (np.abs(dz - 0.05) < 0.01) & (eyaw < config.tol_yaw_deg)
    return bool(np.all(ok)), float(exy[-1]), float(eyaw[-1])


def rate(rows, key="success") -> float | None:
    vals = [bool(r[key]) for r in rows]
    return float(np.mean(vals)) if vals else None


def summarise(rows) -> dict:
    """Success rate, counts and error summary of a list of trial rows."""
    if not rows:
        return {"n": 0, "success_rate": None}
    err = [r["error_xy_m"] for r in rows if r.get("error_xy_m") is not None]
    return {"n": len(rows), "success_rate": rate(rows),
            "stacked_rate": rate(rows, "stacked"),
            "collision_rate": rate(rows, "collision"), "dropped_rate": rate(rows, "dropped"),
            "predicted_infeasible_rate": rate(rows, "predicted_infeasible"),
            "median_error_xy_m": float(np.median(err)) if err else None,
            "n_success": int(sum(bool(r["success"]) for r in rows))}


def run_row(run) -> dict:
    """The JSON row of one episode (the carried block's path subsampled for figures)."""
    car = run.carried_log
    return {"success": run.success, "stacked": run.stacked, "dropped": run.dropped,
            "collision": run.collision, "collision_bodies": run.collision_bodies,
            "predicted_infeasible": run.predicted_infeasible, "reasons": run.reasons,
            "asked": run.asked, "tried_anyway": run.tried_anyway, "refrained": run.refrained,
            "aborted": run.aborted, "final_state": run.final_state,
            "transitions": run.transitions, "optimiser_ms": run.optimiser_ms,
            "error_xy_m": run.error_xy_m, "error_yaw_deg": run.error_yaw_deg,
            "sim_time_s": run.sim_time_s, "real_time_factor": run.real_time_factor,
            "mode": run.mode, "carried": getattr(run.plan, "carried", None),
            "first_collision": run.extra.get("first_collision"),
            "plan_penetration_m": run.extra.get("penetration_m"),
            "carried_xyz": np.round(car[::4, :3], 4).tolist() if car is not None else [],
            "target_xyz": np.round(run.target_log[0, :3], 4).tolist()
            if run.target_log is not None else []}


def primitive_metrics(models) -> dict:
    """DTW cost and GMM components of the learned primitives (mean and per tutor)."""
    per = [{"dtw_cost": float(p.dtw_cost_), "n_components": int(p.n_components_),
            "duration_s": float(p.duration_)} for p in models.primitives]
    high = [{"dtw_cost": float(p.dtw_cost_), "n_components": int(p.n_components_)}
            for p in models.primitives_high]
    return {"primitive": {
        "dtw_cost": float(np.mean([r["dtw_cost"] for r in per])),
        "n_components": float(np.mean([r["n_components"] for r in per])),
        "learn_ms": float(np.mean(models.learn_s) * 1e3) if models.learn_s else None,
        "per_tutor": per, "high_variance_per_tutor": high},
        "teaching": teaching_metrics(models)}


def teaching_metrics(models) -> dict:
    """How part 1's perception saw the demonstrations and what it did to the primitive:
    perceived fraction, roles from the saliency ranking, boundary error of the perceived
    carry segments, and the perceived vs ground-truth primitive (RMSE of the GMR means)."""
    info = getattr(models, "perception", None) or []
    if not info:
        return {"source": "ground_truth"}
    demos = [d for t in info for d in t["demonstrations"]]
    be = [d["boundary_s"] for d in demos if d.get("boundary_s") is not None]
    cmp_ = [t["versus_ground_truth"] for t in info]

    def mean(key):
        return float(np.mean([c[key] for c in cmp_]))

    return {"source": "perception", "n_demonstrations": len(demos),
            "perceived_rate": float(np.mean([d["ok"] for d in demos])),
            "roles_correct_rate": float(np.mean([d["roles_correct"] for d in demos])),
            "boundary_error_s": float(np.mean(be)) if be else None,
            "versus_ground_truth": {k: mean(k) for k in cmp_[0]},
            "versus_ground_truth_per_tutor": cmp_}


def _paired(rows_a, rows_b) -> dict:
    from lfd_drake.eval.stats import mcnemar_exact

    only_a = sum(a["success"] and not b["success"] for a, b in zip(rows_a, rows_b, strict=True))
    only_b = sum(b["success"] and not a["success"] for a, b in zip(rows_a, rows_b, strict=True))
    return {"only_variance_weighted": int(only_a), "only_uniform": int(only_b),
            "mcnemar_p": float(mcnemar_exact(only_a, only_b))}


def evaluation_metrics(config, models, rows: dict) -> dict:
    """All report.json metrics from the trial rows of the four batches."""
    one, bi, obs, inf = (rows.get(k, []) for k in ("one_handed", "bimanual", "obstacle",
                                                     "infeasible"))
    linked = rows.get("linked", [])
    m = primitive_metrics(models)

    def pick(demos, weighting):
        return [r for r in obs if r["demos"] == demos and r["weighting"] == weighting]

    hv, hu = pick("high_variance", "variance"), pick("high_variance", "uniform")
    ov, ou = pick("ordinary", "variance"), pick("ordinary", "uniform")
    feasible_rows = one + bi
    all_rows = feasible_rows + linked + obs + inf
    opt = [r["optimiser_ms"] for r in all_rows]
    m.update({
        "reproduction": {"one_handed": summarise(one), "bimanual": summarise(bi)},
        "obstacle": {"variance_weighted": summarise(hv), "uniform": summarise(hu),
                     "paired": _paired(hv, hu),
                     "ordinary_demos": {"variance_weighted": summarise(ov),
                                        "uniform": summarise(ou), "paired": _paired(ov, ou)}},
        "infeasible": {"n": len(inf), "predicted_rate": rate(inf, "predicted_infeasible"),
                       "asked_rate": rate(inf, "asked"),
                       "tried_anyway_success_rate": rate(inf),
                       "false_alarm_rate": rate(feasible_rows, "predicted_infeasible")},
        "linked": {**summarise(linked), "moved_intended_rate": rate(linked, "moved_intended")
                   if linked else None},
        "saliency_roles_correct_rate": rate([r for r in feasible_rows + linked + inf
                                             if "roles_correct" in r], "roles_correct")
        if any("roles_correct" in r for r in feasible_rows + linked + inf) else None,
        "optimiser_ms": float(np.mean(opt)) if opt else None,
        "optimiser_ms_max": float(np.max(opt)) if opt else None,
        "closed_loop_real_time_factor": float(np.mean([r["real_time_factor"]
                                                       for r in all_rows])) if all_rows else None,
    })
    rep = m["reproduction"]
    sr = [rep[k]["success_rate"] for k in ("one_handed", "bimanual")]
    vw, un = m["obstacle"]["variance_weighted"]["success_rate"], \
        m["obstacle"]["uniform"]["success_rate"]
    m["goals"] = {
        "reproduction_ge_90": bool(all(s is not None and s >= 0.9 for s in sr)),
        "obstacle_variance_ge_90": bool(vw is not None and vw >= 0.9),
        "obstacle_better_than_uniform": bool(vw is not None and un is not None and vw > un),
        "optimiser_le_1s": bool(m["optimiser_ms_max"] is not None
                                and m["optimiser_ms_max"] <= 1000.0)}
    m.update({"trials_one_handed": one, "trials_bimanual": bi, "trials_linked": linked,
              "trials_obstacle": obs,
              "trials_infeasible": inf})
    return m
