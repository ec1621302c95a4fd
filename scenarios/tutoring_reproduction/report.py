"""Markdown tables and figures of tutoring_reproduction."""

from __future__ import annotations

import numpy as np

from lfd_drake.eval.figures import colour, new_figure, save_figure

__all__ = ["figure_demonstrations", "figure_episode", "figure_obstacle", "figure_rates",
           "markdown"]

_DIMS = ("x (m)", "y (m)", "z (m)", "yaw (rad)")


def figure_demonstrations(models, path) -> list[str]:
    """The first tutor's demonstrations (DTW-aligned) with the GMR mean +- 2 sigma tube,
    both demonstration sets (as the paper's figures)."""
    fig, axes = new_figure(2, 4, figsize=(14, 6), sharex=True)
    for row, (prims, title) in enumerate(((models.primitives, "ordinary demonstrations"),
                                          (models.primitives_high, "some carried high"))):
        p = prims[0]
        s = p.times_
        sd = p.std_()
        for d in range(4):
            ax = axes[row, d]
            for k, a in enumerate(p.aligned_):
                ax.plot(np.linspace(0, 1, len(a)), a[:, d], color=colour(k), lw=0.8,
                        alpha=0.7)
            ax.plot(s, p.mean_[:, d], "k", lw=2, label="GMR mean")
            ax.fill_between(s, p.mean_[:, d] - 2 * sd[:, d], p.mean_[:, d] + 2 * sd[:, d],
                            color="k", alpha=0.15, label="+-2 sigma")
            ax.set_title(f"{title}: {_DIMS[d]}", fontsize=9)
            ax.set_xlabel("normalised time")
        axes[row, 0].legend(fontsize=7)
    return [save_figure(fig, path)]


def figure_episode(run, path) -> list[str]:
    """The recorded episode: the carried and target blocks over time."""
    fig, ax = new_figure(1, 1, figsize=(7, 3.5))
    t = run.extra["t"]
    for d, lab in enumerate(("x", "y", "z")):
        ax.plot(t, run.carried_log[:, d], color=colour(d), label=f"carried {lab}")
        ax.plot(t, run.target_log[:, d], color=colour(d), ls="--", label=f"target {lab}")
    for tt, s in run.transitions:
        ax.axvline(tt, color="0.7", lw=0.6)
        ax.text(tt, ax.get_ylim()[1], s, rotation=90, fontsize=6, va="top")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m")
    ax.legend(fontsize=6, ncol=3)
    return [save_figure(fig, path)]


def figure_obstacle(config, models, path, metrics=None) -> list[str]:
    """Reproductions of the first obstacle placement: height over the path, with the
    obstacle's top, for both demonstration sets and weightings."""
    rows = (metrics or {}).get("trials_obstacle", [])
    fig, ax = new_figure(1, 1, figsize=(7, 4))
    first = [r for r in rows if r.get("tutor") == rows[0]["tutor"]][:4] if rows else []
    for k, r in enumerate(first):
        P = np.asarray(r["carried_xyz"])
        if len(P) == 0:
            continue
        tgt = np.asarray(r["target_xyz"])
        ax.plot(P[:, 1] - tgt[1], P[:, 2], color=colour(k),
                label=f"{r['demos']}, {r['weighting']}: "
                      f"{'ok' if r['success'] else 'fail'}")
    ax.axhline(config.table_top_z + 0.20, color="goldenrod", ls="--", label="obstacle top")
    ax.set_xlabel("y relative to the target (m)")
    ax.set_ylabel("carried block z (m)")
    ax.legend(fontsize=7)
    return [save_figure(fig, path)]


def figure_rates(metrics, path) -> list[str]:
    """Success rates of every condition."""
    labels, vals = [], []
    rep, obs = metrics["reproduction"], metrics["obstacle"]
    for k in ("one_handed", "bimanual"):
        labels.append(k)
        vals.append(rep[k]["success_rate"] or 0.0)
    for k in ("variance_weighted", "uniform"):
        labels.append(f"obstacle {k}")
        vals.append(obs[k]["success_rate"] or 0.0)
    for k in ("variance_weighted", "uniform"):
        labels.append(f"obst. ordinary {k}")
        vals.append(obs["ordinary_demos"][k]["success_rate"] or 0.0)
    fig, ax = new_figure(1, 1, figsize=(8, 3.5))
    ax.bar(range(len(vals)), vals, color=[colour(i) for i in range(len(vals))])
    ax.set_xticks(range(len(vals)), labels, rotation=20, fontsize=7, ha="right")
    ax.axhline(0.9, color="k", ls=":", lw=0.8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    return [save_figure(fig, path)]


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.0f} %"


def _teaching(t: dict) -> str:
    if t.get("source") != "perception":
        return "Demonstrations: the tutor scripts' ground-truth carry segments."
    v = t["versus_ground_truth"]
    be = t.get("boundary_error_s")
    return (f"{t['n_demonstrations']} demonstrations simulated in the tutoring scene and "
            f"perceived (tracker, object memory, nearest-point segmentation, saliency): "
            f"segment found in {_pct(t['perceived_rate'])}, roles (most salient = carried, "
            f"second = target) correct in {_pct(t['roles_correct_rate'])}, segment "
            f"boundary error {'-' if be is None else f'{be:.2f} s'}. Primitive from the "
            f"perceived segments vs the one from the ground-truth carries of the same runs: "
            f"mean-trajectory RMSE {100 * v['mean_rmse_m']:.1f} cm and "
            f"{v['mean_rmse_yaw_deg']:.1f} deg, end point {100 * v['end_error_m']:.1f} cm "
            f"apart, mean GMR std {100 * v['std_m_perceived']:.1f} vs "
            f"{100 * v['std_m_truth']:.1f} cm.")


def markdown(config, metrics: dict) -> str:
    """Tables beside the paper's (qualitative) results and the issue's goals."""
    if "reproduction" not in metrics:  # a run_episode's metrics
        ep = metrics.get("episode", {})
        return (f"One interaction cycle (bimanual): success {ep.get('success')}, "
                f"transitions {ep.get('transitions')}.\n")
    rep, obs, inf, pr = (metrics[k] for k in ("reproduction", "obstacle", "infeasible",
                                             "primitive"))
    lines = [
        "## Reproduction at new placements",
        "",
        "| condition | n | success | stacked | dropped | collision | median xy error |",
        "|---|---|---|---|---|---|---|"]
    for k in ("one_handed", "bimanual"):
        s = rep[k]
        med = s.get("median_error_xy_m")
        lines.append(f"| {k} | {s['n']} | {_pct(s['success_rate'])} | "
                     f"{_pct(s.get('stacked_rate'))} | {_pct(s.get('dropped_rate'))} | "
                     f"{_pct(s.get('collision_rate'))} | "
                     f"{'-' if med is None else f'{1000 * med:.1f} mm'} |")
    lk = metrics.get("linked") or {}
    if lk.get("n"):
        lines.append(f"| linked (green highlighted, carried onto red) | {lk['n']} | "
                     f"{_pct(lk['success_rate'])} | {_pct(lk.get('stacked_rate'))} | "
                     f"{_pct(lk.get('dropped_rate'))} | {_pct(lk.get('collision_rate'))} | "
                     f"moved the highlighted block: {_pct(lk.get('moved_intended_rate'))} |")
    lines += ["", "Paper (§IV-B): the robot stacks bimanually after one-handed "
              "demonstrations (one qualitative trial). Goal: >= 90 % each. Roles from the "
              "robot's saliency after the tutor's highlights correct in "
              f"{_pct(metrics.get('saliency_roles_correct_rate'))} of the trials.", "",
              "## Obstacle on the straight path (collision-free success)", "",
              "| demonstrations | variance-weighted | uniform | only v-w / only uniform "
              "| McNemar p |", "|---|---|---|---|---|"]
    for name, d in (("some carried high", obs), ("ordinary", obs["ordinary_demos"])):
        pa = d["paired"]
        lines.append(f"| {name} | {_pct(d['variance_weighted']['success_rate'])} "
                     f"(n={d['variance_weighted']['n']}) | {_pct(d['uniform']['success_rate'])} "
                     f"| {pa['only_variance_weighted']} / {pa['only_uniform']} | "
                     f"{pa['mcnemar_p']:.3g} |")
    lines += ["", "Paper (§IV-C, Fig. 6): the variance lets the robot pass the yellow box. "
              "Goal: >= 90 % with variance weighting and better than uniform.", "",
              "## Out-of-reach placements", "",
              f"Predicted infeasible before moving: {_pct(inf['predicted_rate'])} of "
              f"{inf['n']}; asked the tutor: {_pct(inf['asked_rate'])}; told to try anyway, "
              f"succeeded: {_pct(inf['tried_anyway_success_rate'])}. False alarms on the "
              f"feasible placements: {_pct(inf['false_alarm_rate'])}.", "",
              "## Teaching through part 1's perception", "",
              _teaching(metrics.get("teaching") or {}),
              "", "## Primitive and timing", "",
              f"DTW cost to the medoid (mean over tutors): {pr['dtw_cost']:.3f}; GMM "
              f"components (BIC): {pr['n_components']:.1f}; learning (DTW + GMM + GMR, "
              f"{config.demos_per_tutor} demonstrations): {pr['learn_ms'] or 0:.0f} ms. "
              f"Optimiser per plan: "
              f"{metrics['optimiser_ms']:.0f} ms mean, {metrics['optimiser_ms_max']:.0f} ms "
              f"max (goal <= 1 s). Closed-loop real-time factor: "
              f"{metrics['closed_loop_real_time_factor']:.2f}.", "",
              f"Goals: {metrics['goals']}"]
    return "\n".join(lines) + "\n"
