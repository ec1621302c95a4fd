"""report.md and the task figures of container_emptying (matplotlib via
:mod:`lfd_drake.eval.figures`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfd_drake.eval.figures import colour, covariance_ellipse, new_figure, save_figure
from lfd_drake.eval.stats import censored_time

from .analysis import PAIR_KEYS, POOL_PAIRS, TARGET_ALPHA, TARGET_SUCCESS

# Paper's numbers for report.md (qualitative where the paper gives no number).
PAPER = {
    "selected_features": "Tx, Ty",
    "n_states": "4 (all positions), 3 (positions 1-4)",
    "trained": "all 10 positions emptied",
    "random": "all emptied (some after a miss and more motion)",
}


# ------------------------------------------------------------------------ figures
def _top_joints(models, k=2) -> list[int]:
    y = np.concatenate([d.omega for d in models.demos])
    return list(np.argsort(-y.std(axis=0))[:k])


JOINT_NAMES = ("ω1 pan", "ω2 lift", "ω3 elbow", "ω4 wrist1", "ω5 wrist2", "ω6 wrist3")


def figure_hmm(models, gmra, demos, path: Path, title: str):
    """Fig. 3/5 style: states' 2-sigma ellipses in input space and output space."""
    from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS

    sel = models.selected
    jt = _top_joints(models)
    d_in = len(sel)
    fig, axes = new_figure(1, 2, figsize=(11, 4.5))
    for d in demos:
        axes[0].plot(d.wrench[:, sel[0]], d.wrench[:, sel[1]], color="0.7", lw=0.5)
        axes[1].plot(d.omega[:, jt[0]], d.omega[:, jt[1]], color="0.7", lw=0.5)
    for i in range(gmra.n_states):
        mu, cov = gmra.means[i], gmra.covars[i]
        covariance_ellipse(axes[0], mu[:2], cov[:2, :2], facecolor=colour(i), alpha=0.35,
                           edgecolor=colour(i), label=f"state {i}")
        o = [d_in + jt[0], d_in + jt[1]]
        covariance_ellipse(axes[1], mu[o], cov[np.ix_(o, o)], facecolor=colour(i), alpha=0.35,
                           edgecolor=colour(i), label=f"state {i}")
    axes[0].set_xlabel(f"{WRENCH_CHANNELS[sel[0]]} (N m)")
    axes[0].set_ylabel(f"{WRENCH_CHANNELS[sel[1]]} (N m)")
    axes[0].set_title("input space")
    axes[1].set_xlabel(f"{JOINT_NAMES[jt[0]]} (rad/s)")
    axes[1].set_ylabel(f"{JOINT_NAMES[jt[1]]} (rad/s)")
    axes[1].set_title("output space")
    for ax in axes:
        ax.autoscale_view()
        ax.legend(fontsize=7)
    start = ", ".join(f"{p:.2f}" for p in gmra.startprob)
    fig.suptitle(f"{title}  (π = [{start}])")
    save_figure(fig, path)


def figure_multivalued(models, config, path: Path, pair) -> dict:
    """alpha vs GMR weights along one demonstration; the overlapping pair highlighted."""
    g = models.gmra
    d = max(models.demos, key=lambda d: len(d.t))
    x = d.wrench[:, models.selected]
    _, alpha = g.predict_sequence(x, return_alpha=True)
    resp = g.regressor.responsibilities(x)
    fig, axes = new_figure(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(d.t, x)
    axes[0].set_ylabel("selected torques (N m)")
    for i in range(g.n_states):
        lw = 2.0 if i in pair["states"] else 0.8
        axes[1].plot(d.t, alpha[:, i], color=colour(i), lw=lw, label=f"state {i}")
        axes[2].plot(d.t, resp[:, i], color=colour(i), lw=lw)
    axes[1].set_ylabel("HMM α_t (GMRa)")
    axes[2].set_ylabel("GMM weights (GMR)")
    axes[2].set_xlabel("t (s)")
    axes[1].legend(fontsize=7, ncol=4)
    fig.suptitle(f"position {d.position_id}: states {pair['states']} overlap in input space "
                 f"(BC={pair['input_overlap_bc']:.2f}); α picks one, GMR mixes them")
    save_figure(fig, path)
    entropy = lambda w: float(np.mean(-np.sum(w * np.log(np.maximum(w, 1e-300)), axis=1)))  # noqa: E731
    return {"mean_entropy_alpha": entropy(alpha), "mean_entropy_gmr": entropy(resp)}


def figure_traces(models, config, path: Path, robot=None,
                  position_id: int = 3):
    """Fig. 4 style: torques; joint trajectories and velocities, teacher vs GMRa."""
    g = models.gmra_loo
    tests = [models.demos[i] for i in models.loo_test]
    d = next((t for t in tests if t.position_id == position_id), tests[0])
    x = d.wrench[:, models.selected]
    y_a = g.predict_sequence(x)
    jt = _top_joints(models)
    dt = config.control_period_s
    q_a = np.cumsum(y_a, axis=0) * dt  # joint displacement from the start, GMRa
    fig, axes = new_figure(3, 1, figsize=(9, 8), sharex=False)
    axes[0].plot(d.t, d.wrench[:, 0], label="Tx")
    axes[0].plot(d.t, d.wrench[:, 1], label="Ty")
    axes[0].set_ylabel("torque (N m)")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"held-out demonstration from position {d.position_id}")
    for k, j in enumerate(jt):
        axes[1].plot(d.t, d.q[:, j] - d.q[0, j], color=colour(k), label=f"q{j + 1} teacher")
        axes[1].plot(d.t, q_a[:, j], color=colour(k), ls="--", label=f"q{j + 1} GMRa (LOO)")
        axes[2].plot(d.t, d.omega[:, j], color=colour(k), label=f"ω{j + 1} teacher")
        axes[2].plot(d.t, y_a[:, j], color=colour(k), ls="--", label=f"ω{j + 1} GMRa")
    if robot is not None and len(robot.t):
        for k, j in enumerate(jt):
            axes[1].plot(robot.t, robot.q[:, j] - robot.q[0, j], color=colour(k), ls=":",
                         label=f"q{j + 1} robot closed loop")
    axes[1].set_ylabel("q - q(0) (rad)")
    axes[2].set_ylabel("joint velocity (rad/s)")
    axes[2].set_xlabel("t (s)")
    for ax in axes[1:]:
        ax.legend(fontsize=7, ncol=3)
    save_figure(fig, path)


def figure_mi(models, path: Path):
    from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS

    fig, ax = new_figure(figsize=(6, 3.2))
    colors = ["tab:red" if i in models.selected else "tab:gray" for i in range(6)]
    ax.bar(WRENCH_CHANNELS, models.mi_scores, color=colors)
    ax.set_ylabel("Σ_j I(channel; ω_j) (nats)")
    ax.set_title("what to imitate: mutual information (selected in red)")
    save_figure(fig, path)


def figure_success(metrics: dict, path: Path):
    sr = metrics["success_rate"]
    labels = [k for k in ("trained", "random", "centre") if sr.get(k, {}).get("gmra")
              is not None or sr.get(k, {}).get("gmr") is not None]
    fig, ax = new_figure(figsize=(5.5, 3.2))
    xs = np.arange(len(labels))
    val = lambda v: np.nan if v is None else v  # noqa: E731
    bars = [("gmra", "HMM/GMRa"), ("gmr", "GMM/GMR")]
    if any(sr[k].get("teacher") is not None for k in labels):
        bars.append(("teacher", "teacher (sees the ball)"))
    w = 0.8 / len(bars)
    for i, (d, name) in enumerate(bars):
        ax.bar(xs + (i - (len(bars) - 1) / 2) * w, [val(sr[k].get(d)) for k in labels],
               w, label=name)
    ax.set_xticks(xs, labels)
    ax.set_ylim(0, 1.25)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("success rate")
    ax.legend(loc="upper center", ncol=len(bars), fontsize=8)
    save_figure(fig, path)


def figure_times(metrics: dict, path: Path, time_limit_s: float):
    """Time to empty per start condition and driver: one dot per run (a failure drawn at
    the time limit), the median as a bar; thin grey lines join the two policies' runs from
    the same start."""
    conds = [c for c in ("trained", "random", "centre") if metrics.get(f"trials_{c}")]
    if not conds:
        return
    drivers = [("gmra", "HMM/GMRa"), ("gmr", "GMM/GMR"), ("teacher", "teacher (sees the ball)")]
    present = {r["driver"] for c in conds for r in metrics[f"trials_{c}"]}
    drivers = [d for d in drivers if d[0] in present]
    fig, axes = new_figure(1, len(conds), figsize=(3.2 * len(conds), 3.4), squeeze=False)
    for ax, c in zip(axes[0], conds, strict=True):
        rows = metrics[f"trials_{c}"]
        by = {}
        for r in rows:
            by.setdefault(r[PAIR_KEYS[c]], {})[r["driver"]] = censored_time(r, time_limit_s)
        # one horizontal offset per start, shared by its dots and its pairing line
        offs = dict(zip(by, np.linspace(-0.15, 0.15, len(by)) if len(by) > 1 else [0.0],
                        strict=True))
        for i, (d, name) in enumerate(drivers):
            ks = [k for k, v in by.items() if d in v]
            t = np.array([by[k][d] for k in ks])
            ax.scatter([i + offs[k] for k in ks], t, s=9, alpha=0.7, label=name)
            if t.size:
                ax.hlines(np.median(t), i - 0.3, i + 0.3, color="k", lw=1.5)
        for k, v in by.items():
            if "gmra" in v and "gmr" in v:
                ax.plot([offs[k], 1 + offs[k]], [v["gmra"], v["gmr"]], color="0.7", lw=0.5,
                        zorder=0)
        ax.set_xticks(range(len(drivers)), [n.split(" ")[0] for _, n in drivers])
        ax.set_title(f"{c} ({len(by)} start{'' if len(by) == 1 else 's'})", fontsize=9)
        ax.set_ylim(bottom=0)
    axes[0][0].set_ylabel("time to empty (s)")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    save_figure(fig, path)



#: Names of the sill teacher's phases (:mod:`lfd_drake.partners.sill_teacher`).
SILL_PHASE_NAMES = {0: "back", 1: "along wall", 2: "done", 3: "run"}


def figure_aliased(models, runs: dict, state_phases, path: Path):
    """The sill box, GMRa vs GMR from one start: the ball's y (the sill and the back wall
    marked), GMRa's alpha and GMR's weights per HMM state (named by the teacher phase it
    holds), and where the two runs part."""
    from lfd_drake.partners.sill_teacher import SILL_BACK_Y, SILL_FRONT_Y

    from .episode import divergence

    div = divergence(runs["gmra"], runs["gmr"])
    fig, axes = new_figure(3, 1, figsize=(9, 7.5), sharex=True)
    for k, (d, name) in enumerate((("gmra", "HMM/GMRa"), ("gmr", "GMM/GMR"))):
        tr = runs[d].extra["ball_trace"]
        axes[0].plot(tr[:, 0], tr[:, 2], color=colour(k), label=name)
    axes[0].axhspan(SILL_FRONT_Y, SILL_BACK_Y, color="0.8", label="sill")
    axes[0].axhline(-0.082, color="0.5", ls=":", lw=0.8, label="back wall")
    axes[0].set_ylabel("ball y in the box (m)")
    axes[0].legend(fontsize=7, ncol=4)
    for ax, d, what in ((axes[1], "gmra", "HMM α_t (GMRa)"), (axes[2], "gmr",
                                                           "GMM weights (GMR)")):
        r = runs[d]
        a = r.extra["alpha"]
        for i in range(a.shape[1]):
            ph = SILL_PHASE_NAMES.get(state_phases[i], "?") if state_phases else "?"
            ax.plot(r.t, a[:, i], color=colour(i), lw=1.0, label=f"state {i} ({ph})")
        ax.set_ylabel(what)
    axes[1].legend(fontsize=7, ncol=3)
    axes[2].set_xlabel("t (s)")
    if div.get("t_s") is not None:
        for ax in axes:
            ax.axvline(div["t_s"], color="k", lw=0.8, ls="--")
    ok = {d: "emptied" if runs[d].success else "not emptied" for d in runs}
    fig.suptitle(f"sill box: GMRa {ok['gmra']}, GMR {ok['gmr']}; the runs part at "
                 f"t = {_fmt(div.get('t_s'), '.2f')} s (dashed)")
    save_figure(fig, path)


# ---------------------------------------------------------------------- markdown
def _fmt(v, spec=".3f"):
    return "—" if v is None else format(v, spec)


def markdown(config, m: dict) -> str:
    """The body of ``report.md`` from a report's metrics."""
    sr = m["success_rate"]
    mi = ", ".join(f"{k} {v:.3f}" for k, v in m["mi_scores"].items())
    per = "\n".join(f"| {r['position_id']} | {r['mse_gmra']:.4f} | {r['mse_gmr']:.4f} |"
                    for r in m["loo_per_position"])
    mv = m["multivalued"]
    sm = m["loo_smoothness_rad_s2"]
    tte = m["mean_time_to_empty_s"]
    spill = m["spill_rate"]
    pct = lambda v: _fmt(v, ".0%")  # noqa: E731
    rows = [
        f"| trained positions {list(config.trained_closed_loop)} | "
        f"{pct(sr['trained']['gmra'])} | {pct(sr['trained']['gmr'])} | {PAPER['trained']} |",
        f"| random positions | {pct(sr['random']['gmra'])} | {pct(sr['random']['gmr'])} | "
        f"{PAPER['random']} |",
        f"| mean time to empty (s) | {_fmt(tte['gmra'], '.2f')} | {_fmt(tte['gmr'], '.2f')} | "
        "not given |",
        f"| spilled over a wall | {pct(spill['gmra'])} | {pct(spill['gmr'])} | — |",
    ]
    cd = m["centre_disc"]
    if sr.get("centre", {}).get("gmra") is not None:
        rows.insert(2, f"| centre disc (r ≤ {1e3 * cd['radius_m']:.1f} mm, "
                       f"{cd['n_starts']} starts) | {pct(sr['centre']['gmra'])} | "
                       f"{pct(sr['centre']['gmr'])} | T ≈ 0 is ambiguous (footnote 3) |")
    closed = "\n".join(rows)
    by = m["mean_time_to_empty_s_by_condition"]
    qs = m["time_to_empty_s_quantiles"]
    pr = m["paired_time_to_empty"]
    q = lambda v, k: _fmt(None if v is None else v[k], ".2f")  # noqa: E731
    trows = []
    for c in ("trained", "random", "centre"):
        p_ = pr.get(c)
        if qs[c]["gmra"] is None and qs[c]["gmr"] is None:
            continue
        pair_s = ("— | — | —" if p_ is None else
                  f"{p_['gmra_faster']} / {p_['gmr_faster']} / {p_['ties']} | "
                  f"{p_['median_diff_s']:+.3f} | {p_['wilcoxon_p']:.3g}")
        trows.append(
            f"| {c} | {_fmt(by[c]['gmra'], '.2f')} / {_fmt(by[c]['gmr'], '.2f')} | "
            f"{q(qs[c]['gmra'], 'median')} / {q(qs[c]['gmr'], 'median')} | "
            f"{q(qs[c]['gmra'], 'p90')} / {q(qs[c]['gmr'], 'p90')} | {pair_s} |")
    times = "\n".join(trows)
    rtf = _fmt(m["closed_loop_real_time_factor"], ".2f")
    pt = m.get("paired_vs_teacher") or {}
    tt_rows = []
    for c in ("trained", "random", "centre"):
        cmp_ = pt.get(c) or {}
        if not cmp_ or cmp_.get("gmra") is None:
            continue
        cells = " | ".join(f"{cmp_[p]['median_diff_s']:+.3f} (p {cmp_[p]['wilcoxon_p']:.2g})"
                           for p in ("gmra", "gmr"))
        tt_rows.append(f"| {c} | {pct(sr[c].get('teacher'))} | "
                       f"{_fmt(by[c].get('teacher'), '.2f')} | {cells} |")
    teacher = ("" if not tt_rows else
               "The teacher (nominal parameters; it sees the ball) from the same starts, the "
               "ceiling for a policy that feels only the wrench; median paired difference of "
               "each policy's time minus the teacher's, Wilcoxon p:\n\n"
               "| start | teacher success | teacher mean (s) | GMRa − teacher (s) | "
               "GMR − teacher (s) |\n|---|---|---|---|---|\n" + "\n".join(tt_rows) + "\n")
    tv = m.get("target", {})
    target = (("met" if tv.get("met") else "not met")
              + f" (comparison: {tv.get('comparison', '—')}"
              + (f", decided on {tv['decided_on']}" if "decided_on" in tv else "") + ")")
    return f"""## What to imitate

MI scores (nats, Σ over the six joint velocities): {mi}.
Selected: **{', '.join(m['selected_features'])}** (paper: {PAPER['selected_features']}).

## HMM

{m['hmm']['n_states']}-state ergodic HMM on all {m['n_demonstrations']} demonstrations
(paper: {PAPER['n_states']}); {m['hmm_subset']['n_states']} states on positions
{list(config.subset_positions)}. Most overlapping state pair in input space: states
{mv['states']} (Bhattacharyya coefficient {mv['input_overlap_bc']:.2f}, output means
{mv['output_mean_distance_rad_s']:.3f} rad/s apart); mean weight entropy along a
demonstration: α {mv.get('mean_entropy_alpha', float('nan')):.3f} vs GMR
{mv.get('mean_entropy_gmr', float('nan')):.3f} nats. Joint-velocity variance left
unexplained by the torques alone (nearest neighbours from other demonstrations):
{mv['unexplained_output_variance']['torques']:.3f}; by the torques and the teacher's phase:
{mv['unexplained_output_variance']['torques_and_phase']:.3f} (near 0: single-valued, GMR
suffices; the difference is what temporal context can add).

## Leave-one-out (one demonstration per position held out)

| metric | HMM/GMRa | GMM/GMR | teacher | paper |
|---|---|---|---|---|
| velocity MSE (rad²/s²) | {m['loo_mse']['gmra']:.4f} | {m['loo_mse']['gmr']:.4f} | — | not given |
| RMS acceleration (rad/s², lower = smoother) | {sm['gmra']:.3f} | {sm['gmr']:.3f} | \
{sm['teacher']:.3f} | GMRa smoother than teacher |

| position | MSE GMRa | MSE GMR |
|---|---|---|
{per}

## Closed loop (time limit {config.time_limit_s:.0f} s, {m['n_random_positions']} random positions)

| start | HMM/GMRa | GMM/GMR | paper (HMM/GMRa) |
|---|---|---|---|
{closed}

Time to empty per start condition, GMRa / GMR (mean over successes; median and 90th
percentile over all runs, a failure counting as the {config.time_limit_s:.0f} s limit).
Paired: the same start run by both policies; starts where GMRa / GMR was faster / ties, and
the median of t_GMRa − t_GMR (negative: GMRa faster). The centre disc is where the ball's
torque m g r is within {cd['k_sigma']:.0f} noise standard deviations
({cd['noise_torque_n_m']:.0e} N m) of the "ball gone" reading.

| start | mean (s) | median (s) | p90 (s) | GMRa / GMR faster / ties | median Δt (s) | Wilcoxon p |
|---|---|---|---|---|---|---|
{times}

{teacher}
Target (GMRa ≥ {100 * TARGET_SUCCESS:.0f} % from random positions and beats GMR there; on
the paired runs at p < {TARGET_ALPHA}: success by McNemar, else time by Wilcoxon):
**{target}**.

Policy tick (online forward + eq. (8)): {m['policy_step_us']:.1f} µs; GMR tick
{m['gmr_step_us']:.1f} µs. Closed-loop real-time factor {rtf}.
""" + aliased_markdown(m)


def _pair_cells(p) -> str:
    if p is None:
        return "— | — | — | —"
    return (f"{p['gmra_only_success']} / {p['gmr_only_success']} | {p['mcnemar_p']:.2g} | "
            f"{p['median_diff_s']:+.2f} | {p['wilcoxon_p']:.2g}")


ALIASED_HEADER = (
    "| condition | aliasing: spread / opposed | GMRa | GMR | teacher | GMRa mean t (s) | "
    "GMR mean t (s) | "
    "only GMRa / only GMR emptied | McNemar p | median Δt (s) | Wilcoxon p |\n"
    + "|---" * 11 + "|")


def aliased_markdown(m: dict) -> str:
    """The section on the GMRa claim where inputs alias (empty for reports without it)."""
    al, ali, cr = m.get("aliased"), m.get("aliasing"), m.get("crossing")
    if not ali or not cr:
        return ""
    pct = lambda v: _fmt(v, ".0%")  # noqa: E731
    op = ali.get("opposed") or {}
    sr, tte = m["success_rate"]["random"], m["mean_time_to_empty_s_by_condition"]["random"]
    rows = [f"| paper box, {m['n_random_positions']} random starts | "
            f"{_fmt(ali['paper_box'])} / {_fmt(op.get('paper_box'))} | {pct(sr['gmra'])} | "
            f"{pct(sr['gmr'])} | "
            f"{pct(sr.get('teacher'))} | {_fmt(tte['gmra'], '.2f')} | {_fmt(tte['gmr'], '.2f')} | "
            f"{_pair_cells(m['paired_time_to_empty'].get('random'))} |"]
    funnel = div = ""
    if al is not None:
        s2, t2 = al["success_rate"], al["mean_time_to_empty_s"]
        rows.append(f"| sill box, {al['n_trials']} random starts | {_fmt(ali['aliased'])} / "
                    f"{_fmt(op.get('aliased'))} | "
                    f"{pct(s2.get('gmra'))} | {pct(s2.get('gmr'))} | {pct(s2.get('teacher'))} | "
                    f"{_fmt(t2.get('gmra'), '.2f')} | {_fmt(t2.get('gmr'), '.2f')} | "
                    f"{_pair_cells(al['paired_time_to_empty'])} |")
        names = {"gmra": "HMM/GMRa", "gmr": "GMM/GMR", "teacher": "teacher"}
        funnel = "\n".join(
            f"| {names[d]} | {pct(al['reached_back_wall'][d])} | {pct(al['hopped_sill'][d])} | "
            f"{pct(al['success_rate'][d])} |" for d in al["success_rate"])
        dv = al["divergence"]
        stages = lambda k: ", ".join(f"{s} {n}" for s, n in dv[k].items())  # noqa: E731
        div = (f"The paired GMRa and GMR runs part (balls > 1 cm apart) in {dv['n_parted']} of "
               f"{dv['n_pairs']} starts, median {_fmt(dv['median_t_s'], '.2f')} s after the "
               f"start; the GMRa run was then in stage {stages('stage_gmra')}; the GMR run in "
               f"{stages('stage_gmr')} (back: before the ball first reached the back wall; "
               "run: until it hopped the sill; pocket: behind it). Figure "
               "`aliased_alpha.png`: one start, the ball's y and both policies' weights.\n\n"
               f"Sill-box HMM: {al['n_states']} states on {al['n_demonstrations']} "
               f"demonstrations, selected channels {', '.join(al['selected_features'])}; "
               f"each state's teacher phase (0 back, 1 along wall, 2 done, 3 run): "
               f"{al['state_phases']}.\n")
        funnel = ("Where the sill-box runs go (share of runs):\n\n| driver | reached the back "
                  "wall | hopped the sill | emptied |\n|---|---|---|---|\n" + funnel + "\n")
    ce, cc = cr["reproduction_error"], cr["crossing_error"]
    return f"""
## The GMRa claim where inputs alias

The paper's claim is conditional: GMRa (eq. (8)) should beat GMR (eq. (7)) when the same
sensory input requires different actions. The aliasing measure is the conditional spread of
the teacher's joint velocities given the selected channels (variance among the
{ali['k']} nearest neighbours from other parts of the demonstrations, over the total; 0:
single-valued, 1: two equally likely values); *opposed* is the share of moving neighbours
whose command points the other way (0: never, 0.5: two opposite values equally often). The
sill box adds a 6 mm sill in front of the
hole: the teacher backs the ball up and lets it roll back through its start to hop the sill.

{ALIASED_HEADER}
{chr(10).join(rows)}

{funnel}
{div}
Self-crossing trajectory (figure-eight, {cr['n_states']}-state HMM, aliasing
{cr['aliasing']:.3f}): velocity reproduction error (RMS) GMRa {ce['gmra']:.3f} vs GMR
{ce['gmr']:.3f}; within 0.15 of the crossing {cc['gmra']:.3f} vs {cc['gmr']:.3f}.
"""


def pool_markdown(res: dict) -> str:
    """The pooled paired tables of :func:`~.analysis.pool`'s result (``lfd-drake pool``)."""
    out = []
    out.append("| pair | condition | over | first / second faster / ties | median Δt (s) | "
          "Hodges-Lehmann (s) | Wilcoxon p | sign p | verdict |")
    out.append("|---|---|---|---|---|---|---|---|---|")
    for a, b in POOL_PAIRS:
        name = f"{a}-{b}"
        for c in PAIR_KEYS:
            lines = [(f"seed {r['seed']}", p, r["target"]["comparison"]
                      if (a, b, c) == ("gmra", "gmr", "random") else "")
                     for r, p in zip(res["reports"], res["per_report"][name][c], strict=True)]
            pooled, per_start = res["pooled"][name][c], res["per_start"][name][c]
            lines.append(("all pairs", pooled, ""))
            lines.append((f"per start ({(per_start or {}).get('n_starts', 0)})", per_start, ""))
            for over, p, verdict in lines:
                if p is None:
                    continue
                out.append(f"| {a} − {b} | {c} | {over} | {p[f'{a}_faster']} / {p[f'{b}_faster']} "
                      f"/ {p['ties']} | {p['median_diff_s']:+.3f} | "
                      f"{p['hodges_lehmann_s']:+.3f} | {p['wilcoxon_p']:.2g} | "
                      f"{p['sign_test_p']:.2g} | {verdict} |")
    return "\n".join(out)
