"""Report of the collaborative lifting scenario: ``report.md`` (tables beside the paper's
Sec. IV numbers) and the figures (Fig. 2/3 style, trial traces, abrupt stop, HMM vs GMM)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfd_drake.eval.figures import covariance_ellipse, new_figure, save_figure
from lfd_drake.learning.lifting import LEADER, LiftModels
from lfd_drake.scenarios.collaborative_lifting.analysis import SWITCHING

#: The paper's numbers (Sec. IV.B-C).
PAPER = {"n_trials": 71, "n_success": 38, "n_follower": 23, "switches": 14, "n_subjects": 13}


def fig_demos(models: LiftModels, path: Path) -> str:
    """Fig. 2 style: the demonstrations in force-velocity space, per role."""
    fig, axes = new_figure(1, 2, figsize=(10, 4), sharey=True)
    for ax, role, col in ((axes[0], "leader", "tab:red"), (axes[1], "follower", "tab:blue")):
        for d in models.demos[role]:
            ax.plot(d[:, 2], d[:, 1], color=col, lw=0.8, alpha=0.7)
        ax.set_title(f"robot {role} demonstrations")
        ax.set_xlabel("wrist force F (N)")
        ax.axvline(0, color="k", lw=0.5)
    axes[0].set_ylabel("velocity xd (m/s)")
    fig.suptitle("Fig. 2 style: demonstrations in force-velocity space")
    return save_figure(fig, path)


def fig_gmm(models: LiftModels, path: Path) -> str:
    """Fig. 3 style: the merged GMM's 2-sigma ellipses over the demonstrations."""
    g = models.gmr
    fig, axes = new_figure(1, 2, figsize=(10, 4))
    for (ax, (i, j), lab) in ((axes[0], (0, 1), "height x (m)"), (axes[1], (2, 1), "F (N)")):
        for role in ("leader", "follower"):
            for d in models.demos[role]:
                ax.plot(d[:, i], d[:, j], ".", ms=0.5, color="tab:red" if role == "leader"
                        else "tab:blue", alpha=0.3)
        for k in range(g.n_components_):
            idx = [i, j]
            covariance_ellipse(ax, g.means_[k, idx], g.covariances_[k][np.ix_(idx, idx)],
                               facecolor="0.6" if g.component_source_[k] == LEADER else "white",
                               edgecolor="k", alpha=0.6)
        ax.set_xlabel(lab)
        ax.set_ylabel("xd (m/s)")
        ax.autoscale_view()
    axes[0].set_title("GMM (x, xd): gray = robot leader, white = robot follower")
    axes[1].set_title("GMM (F, xd)")
    return save_figure(fig, path)


def fig_traces(cases: list[tuple[str, dict]], path: Path, title: str) -> str:
    """x, xd, F and the robot-leader share over time, one line per case."""
    fig, axes = new_figure(4, 1, figsize=(9, 9), sharex=True)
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
    return save_figure(fig, path)


def eval_figures(config, models: LiftModels, ok, out_dir: Path, trial_traces) -> list[str]:
    """The evaluation's figures; ``trial_traces(config, models, trial_id, seed, variant)``
    re-simulates a trial (the scenario's function)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    fig_demos(models, out_dir / "fig2_demonstrations.png")
    fig_gmm(models, out_dir / "fig3_gmm.png")
    figs = ["fig2_demonstrations.png", "fig3_gmm.png"]
    cases = []
    for beh in ("leader", "follower", "follower_to_leader", "double_switch"):
        pick = [o for o in ok if o.metrics["behaviour"] == beh]
        pick = [o for o in pick if o.metrics["gmr"]["success"]] or pick
        if pick:
            tr, _ = trial_traces(config, models, pick[0].trial_id, pick[0].seed)
            cases.append((f"{beh} subject (trial {pick[0].trial_id})", tr))
    if cases:
        fig_traces(cases, out_dir / "trial_traces.png",
                    "x, xd, F and robot-leader share for leader / follower / switching subjects")
        figs.append("trial_traces.png")
    ab = [o for o in ok if o.metrics["behaviour"] == "abrupt_stop"]
    if ab:
        o = ab[0]
        tr_u, _ = trial_traces(config, models, o.trial_id, o.seed, "gmr")
        tr_g, _ = trial_traces(config, models, o.trial_id, o.seed, "guarded")
        fig_traces([("unguarded (paper)", tr_u), ("OOD guard", tr_g)],
                    out_dir / "abrupt_stop.png", f"abrupt stop (trial {o.trial_id})")
        figs.append("abrupt_stop.png")
    sw = [o for o in ok if o.metrics["behaviour"] in SWITCHING]
    if sw:
        o = sw[0]
        tr_u, _ = trial_traces(config, models, o.trial_id, o.seed, "gmr")
        tr_h, _ = trial_traces(config, models, o.trial_id, o.seed, "hmm")
        fig_traces([("GMM responsibilities", tr_u), ("HMM forward variable", tr_h)],
                    out_dir / "hmm_vs_gmm.png",
                    f"{o.metrics['behaviour']} subject (trial {o.trial_id}): GMM vs HMM weights")
        figs.append("hmm_vs_gmm.png")
    return figs


def markdown(config, metrics: dict) -> str:
    """``report.md``'s body from ``report.json``'s metrics, side by side with the paper."""
    m = metrics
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
        *_controllers_md(m),
        f"Controller tick: {m['controller_step_us']:.1f} µs (ours "
        f"{m.get('controller_step_us_ours', float('nan')):.1f} µs; period "
        f"{config.control_dt_s * 1e6:.0f} µs); closed-loop real-time factor "
        f"{m['real_time_factor_mean']:.1f}.", ""])


_WINNER = {"ours": "our controller", "gmr": "the paper's controller",
           "tie": "neither controller (tie)"}


def _pct(v: float) -> str:
    """A nan-safe percentage."""
    return "n/a" if v != v else f"{v:.0%}"


def _causes(row: dict) -> str:
    return ", ".join(f"{k}: {v}" for k, v in sorted(row["failures_by_cause"].items())) or "none"


def _controllers_md(m: dict) -> list[str]:
    """The paper's eq. (4) beside the uncertainty-aware variant, same trials (paired)."""
    c = m.get("controllers")
    if not c:
        return []
    p, o, t = c["paper"], c["ours"], c["paired"]
    f, causes = _pct, _causes
    ab = m["abrupt_stop"]
    winner = _WINNER[t["winner"]]
    return [
        "## The paper's controller beside ours (uncertainty-aware blend)", "",
        "| | paper eq. (4) | ours |", "|---|---|---|",
        f"| successful lifts | {p['n_success']}/{p['n_trials']} ({f(p['success_rate'])}) | "
        f"{o['n_success']}/{o['n_trials']} ({f(o['success_rate'])}) |",
        f"| robot follower among successes | {f(p['follower_share_of_successes'])} | "
        f"{f(o['follower_share_of_successes'])} |",
        f"| successes among switching trials (of {p['n_switching_trials']}) | "
        f"{p['n_success_switching']} | {o['n_success_switching']} |",
        f"| successes with a detected switch | {p['switches_detected_in_successes']} | "
        f"{o['switches_detected_in_successes']} |",
        f"| abrupt stop: peak force after the brake (N) | {ab['peak_force_N']:.1f} | "
        f"{o['abrupt_stop']['peak_force_N']:.1f} |",
        f"| abrupt stop: time pushing up against the brake (s) | {ab['pushes_up_s']:.2f} | "
        f"{o['abrupt_stop']['pushes_up_s']:.2f} |",
        f"| failures by cause | {causes(p)} | {causes(o)} |", "",
        f"Paired over the same {t['n_pairs']} trials (same partner draw and noise): "
        f"{winner} wins by {t['success_difference']} lifts; only ours succeeded "
        f"in {t['ours_only_success']}, only the paper's in {t['gmr_only_success']} "
        f"(exact McNemar p = {t['mcnemar_p']:.3g}). The blend weight fell below 1 in "
        f"{o['n_trials_blended']} trials. Jerk failures with the peak at the partner's "
        f"role change / while blending / with the learned law alone: paper "
        f"{_jerk_split(p)}, ours {_jerk_split(o)}.",
        "", *_adaptive_md(m)]


def _jerk_split(row: dict) -> str:
    keys = ("jerk_failures_at_partner_switch", "jerk_failures_while_blending",
            "jerk_failures_learned_law")
    return " / ".join(str(row.get(k, 0)) for k in keys)


def _adaptive_md(m: dict) -> list[str]:
    """The condition in which the subjects adapt to the robot (both controllers, paired)."""
    a = m.get("adaptive_partners")
    if not a:
        return []
    p, o, t = a["paper"], a["ours"], a["paired"]
    f, causes = _pct, _causes
    winner = _WINNER[t["winner"]]
    return [
        "## Adaptive partners (the same subjects adapting to the robot)", "",
        "| | paper eq. (4) | ours |", "|---|---|---|",
        f"| successful lifts | {p['n_success']}/{p['n_trials']} ({f(p['success_rate'])}) | "
        f"{o['n_success']}/{o['n_trials']} ({f(o['success_rate'])}) |",
        f"| same trials, subjects not adapting | {f(a['paper_non_adaptive_success_rate'])} | "
        f"{f(a['ours_non_adaptive_success_rate'])} |",
        f"| robot follower among successes | {f(p['follower_share_of_successes'])} | "
        f"{f(o['follower_share_of_successes'])} |",
        f"| successes among switching trials (of {p['n_switching_trials']}) | "
        f"{p['n_success_switching']} | {o['n_success_switching']} |",
        f"| failures by cause | {causes(p)} | {causes(o)} |",
        f"| jerk failures: partner's switch / blending / learned law | {_jerk_split(p)} | "
        f"{_jerk_split(o)} |", "",
        f"Paired over the same {t['n_pairs']} trials: {winner} wins by "
        f"{t['success_difference']} lifts; only ours succeeded in {t['ours_only_success']}, "
        f"only the paper's in {t['gmr_only_success']} (exact McNemar p = "
        f"{t['mcnemar_p']:.3g}).", ""]


def _seed_row(doc: dict, key: str) -> dict | None:
    """One report's paper/ours comparison under ``metrics[key]`` (``controllers`` or
    ``adaptive_partners``), or ``None`` when the report has none."""
    c = doc.get("metrics", {}).get(key)
    if not c or "paired" not in c:
        return None
    p, o, t = c["paper"], c["ours"], c["paired"]
    return {"seed": doc.get("seed"), "n_trials": p["n_trials"], "paper_n_success": p["n_success"],
            "ours_n_success": o["n_success"], "paper_success_rate": p["success_rate"],
            "ours_success_rate": o["success_rate"],
            "ours_follower_share_of_successes": o["follower_share_of_successes"],
            "ours_only_success": t["ours_only_success"],
            "paper_only_success": t["gmr_only_success"], "mcnemar_p": t["mcnemar_p"],
            "winner": {"gmr": "paper"}.get(t["winner"], t["winner"]),
            "success_difference": t["success_difference"],
            "ours_abrupt_peak_force_N": o.get("abrupt_stop", {}).get("peak_force_N"),
            "paper_abrupt_peak_force_N": doc["metrics"].get("abrupt_stop", {}).get(
                "peak_force_N") if key == "controllers" else None}


def pool(docs: list[dict]) -> dict:
    """``lfd-drake pool`` hook: per seed, which controller won, by how much, and the exact
    McNemar p, for the main population (``controllers``) and the adaptive partners; pooled
    over the seeds: the summed successes and discordant pairs and their exact McNemar p
    (the seeds' trials are independent pairs)."""
    from lfd_drake.eval.stats import mcnemar_exact

    out = {"seeds": [d.get("seed") for d in docs]}
    for key in ("controllers", "adaptive_partners"):
        rows = [r for r in (_seed_row(d, key) for d in docs) if r is not None]
        if not rows:
            continue
        n = sum(r["n_trials"] for r in rows)
        a, b = sum(r["ours_only_success"] for r in rows), sum(r["paper_only_success"]
                                                               for r in rows)
        out[key] = {"per_seed": rows, "pooled": {
            "n_seeds": len(rows), "n_trials": n,
            "paper_n_success": sum(r["paper_n_success"] for r in rows),
            "ours_n_success": sum(r["ours_n_success"] for r in rows),
            "paper_success_rate": sum(r["paper_n_success"] for r in rows) / n,
            "ours_success_rate": sum(r["ours_n_success"] for r in rows) / n,
            "ours_only_success": a, "paper_only_success": b,
            "mcnemar_p": mcnemar_exact(a, b),
            "seeds_won_by_ours": sum(r["winner"] == "ours" for r in rows),
            "seeds_won_by_paper": sum(r["winner"] == "paper" for r in rows)}}
    return out


def pool_markdown(res: dict) -> str:
    """The pooled comparison (``pool``'s result) as markdown tables."""
    f = lambda v: "n/a" if v is None or v != v else f"{v:.0%}"  # noqa: E731
    g = lambda v: "n/a" if v is None or v != v else f"{v:.1f}"  # noqa: E731
    lines = []
    for key, title in (("controllers", "Subjects not adapting"),
                       ("adaptive_partners", "Adaptive partners")):
        c = res.get(key)
        if not c:
            continue
        ab = key == "controllers"  # the abrupt-stop force is measured for the main population
        lines += [f"### {title}: the paper's eq. (4) beside ours, per seed", "",
                  "| seed | trials | paper | ours | ours − paper | only ours / only paper | "
                  "McNemar p | winner |" + (" abrupt stop peak force paper / ours (N) |"
                                           if ab else ""),
                  "|---|---|---|---|---|---|---|---|" + ("---|" if ab else "")]
        for r in c["per_seed"]:
            lines.append(
                f"| {r['seed']} | {r['n_trials']} | {r['paper_n_success']} "
                f"({f(r['paper_success_rate'])}) | {r['ours_n_success']} "
                f"({f(r['ours_success_rate'])}) | {r['ours_n_success'] - r['paper_n_success']:+d}"
                f" | {r['ours_only_success']} / {r['paper_only_success']} | "
                f"{r['mcnemar_p']:.3g} | {r['winner']} |" + (
                    f" {g(r['paper_abrupt_peak_force_N'])} / "
                    f"{g(r['ours_abrupt_peak_force_N'])} |" if ab else ""))
        p = c["pooled"]
        lines += [f"| all {p['n_seeds']} | {p['n_trials']} | {p['paper_n_success']} "
                  f"({f(p['paper_success_rate'])}) | {p['ours_n_success']} "
                  f"({f(p['ours_success_rate'])}) | "
                  f"{p['ours_n_success'] - p['paper_n_success']:+d} | "
                  f"{p['ours_only_success']} / {p['paper_only_success']} | "
                  f"{p['mcnemar_p']:.3g} | ours {p['seeds_won_by_ours']}, paper "
                  f"{p['seeds_won_by_paper']} |" + (" |" if ab else ""), ""]
    return "\n".join(lines) or "No paired comparison in these reports."
