"""report.md and figures of baggage_recognition: Table III side by side with the paper,
the calibrated recogniser, the other scorings, the sweeps, the episode figure.

Nothing here imports pydrake.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfd_drake.eval.figures import new_figure, save_figure

from .analysis import (
    COOPERATIVE,
    LABELS,
    MODELS,
    OCCLUSION_LABELS,
    OCCLUSION_MODELS,
    OTHER_SCORINGS,
    ROWS,
    TABLE_MODELS,
    WINDOW_SCORINGS,
)

__all__ = ["PAPER_CONFUSION", "episode_figure", "evaluate_figures", "markdown"]

#: Table III of the paper, rows take/give/wave/none, columns actual take/give/wave (%).
PAPER_CONFUSION = {
    "pahmm": [[83, 0, 0], [0, 100, 0], [17, 0, 100], [0, 0, 0]],
    "hohmm": [[19, 16, 0], [65, 84, 6], [16, 0, 94], [0, 0, 0]],
    "hrihmm": [[14, 22, 3], [85, 78, 26], [1, 0, 71], [0, 0, 0]],
}


def markdown(config, metrics: dict) -> str:
    """The body of report.md from a report's metrics."""
    lines = ["## Table III: confusion matrices of cooperative behaviour predictions", "",
             f"Per-tick predictions over every individual take/give/wave of "
             f"{metrics['n_ok']} participant-location trials, on the ticks where the user "
             f"has left the rest pose (row = predicted, column = actual, % of the column); "
             f"gamma = {config.gamma}, F = {config.window}.", "",
             "| model | predicted | take (ours) | give (ours) | wave (ours) | take (paper) | "
             "give (paper) | wave (paper) |", "|---|---|---|---|---|---|---|---|"]
    for m in MODELS:
        ours = 100.0 * np.asarray(metrics["confusion"][m])
        for i, row in enumerate(ROWS):
            paper = [f"{v}%" for v in PAPER_CONFUSION[m][i]] if m in PAPER_CONFUSION \
                else ["—"] * 3
            lines.append(f"| {LABELS[m] if i == 0 else ''} | {row} | "
                         + " | ".join(f"{v:.0f}%" for v in ours[i]) + " | "
                         + " | ".join(paper) + " |")
    lines += ["", "HOHMM: joint features and the one-hot object state (the PaHMM's own inputs) "
              "in one Gaussian HMM; HOHMM (distances): joint features and the continuous "
              "object-to-torso distances (more information than the PaHMM gets)."]
    if "pahmm_calibrated" in metrics["confusion"]:
        cal = metrics["calibration"]
        ours = 100.0 * np.asarray(metrics["confusion"]["pahmm_calibrated"])
        lines += ["", f"PaHMM with gamma = {cal['gamma']:g} and window F = {cal['window']} "
                  f"chosen on {cal['n_trials']} trials of other simulated participants (the "
                  "paper's procedure for choosing gamma, applied to F as well):", "",
                  "| predicted | take | give | wave |", "|---|---|---|---|"]
        for i, row in enumerate(ROWS):
            lines.append(f"| {row} | " + " | ".join(f"{v:.0f}%" for v in ours[i]) + " |")
    lines += ["", "| model | take / give / wave (ours) | mean accuracy (ours) | "
              "mean accuracy (paper) |", "|---|---|---|---|"]
    for m in MODELS:
        paper = f"{np.mean(np.diag(np.asarray(PAPER_CONFUSION[m])[:3])):.1f}%" \
            if m in PAPER_CONFUSION else "—"
        pb = metrics["per_behaviour_accuracy"][m]
        lines.append(f"| {LABELS[m]} | " + "/".join(f"{100 * pb[b]:.1f}" for b in COOPERATIVE)
                     + f" | {100 * metrics['accuracy'][m]:.1f}% | {paper} |")
    if "pahmm_calibrated" in metrics["accuracy"]:
        cal = metrics["calibration"]
        for m in MODELS:
            pb = metrics["per_behaviour_accuracy"][f"{m}_calibrated"]
            how = f"gamma = {cal['gamma']:g}, F = {cal['window']}" if m == "pahmm" else \
                f"F = {cal['baselines'][m]['window']}"
            lines.append(f"| {LABELS[m]} (calibrated: {how}) | "
                         + "/".join(f"{100 * pb[b]:.1f}" for b in COOPERATIVE)
                         + f" | {100 * metrics['accuracy'][f'{m}_calibrated']:.1f}% | — |")
    lines += ["", "Other scorings (mean accuracy; take / give / wave): every tick of the "
              "scripted intervals (rest ticks included); one majority vote per behaviour "
              "instance; the bare argmax over the behaviours on the scored ticks (no rest "
              "model, no confidence threshold, as the paper's Table III has no *none* "
              "predictions); the decision without rest model, *none* below confidence "
              f"{config.none_threshold}:", "",
              "| model | all interval ticks | per instance | argmax | no rest model, "
              "threshold |", "|---|---|---|---|---|"]
    for m in MODELS:
        cells = []
        for k in OTHER_SCORINGS:
            pb = metrics[f"per_behaviour_accuracy_{k}"][m]
            cells.append(f"{100 * metrics[f'accuracy_{k}'][m]:.1f}% ("
                         + "/".join(f"{100 * pb[b]:.0f}" for b in COOPERATIVE) + ")")
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
    share = metrics["shared_window_share"]
    lines += ["", "Accuracy (take / give / wave, %) split by what the object window (the last "
              f"F = {config.window} frames) holds: *shared* -- only *between* or missed "
              "detections, the middle of a hand-over that take and give both contain, so the "
              "object layer scores them alike -- or *informative*. Shared windows are "
              + " / ".join(f"{100 * share[b]:.0f}" for b in COOPERATIVE)
              + " % of the scored take / give / wave ticks.", "",
              "| model | shared window | informative window |", "|---|---|---|"]
    for m in MODELS:
        cells = ["/".join("—" if (v := metrics[f"per_behaviour_accuracy_{k}"][m][b]) is None
                          else f"{100 * v:.1f}" for b in COOPERATIVE)
                 for k in WINDOW_SCORINGS]
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
    on = metrics["online"]
    lines += ["", "The PaHMM as it ran in the diagram (`PaHMMRecognizer`, scorers restarted at "
              "its own motion onsets instead of the scripted clip starts), same scored ticks: "
              + "/".join(f"{100 * on['per_behaviour_accuracy'][b]:.1f}" for b in COOPERATIVE)
              + f" – {100 * on['accuracy']:.1f}%; it named a behaviour on "
              f"{100 * on['named_at_rest']:.1f}% of the {on['n_rest_ticks']} ticks where the "
              "user stood at rest outside the cooperative behaviours (right answer: none)."]
    lines += ["", f"Recogniser cost: {metrics['recognizer_step_us']:.0f} µs per tick "
              f"(M = 4, N = {config.n_states}, F = {config.window}).", "",
              "Sweeps (mean accuracy): gamma " + ", ".join(
                  f"{g}: {100 * v:.1f}%" for g, v in metrics["gamma_sweep"].items()) + ".", ""]
    occ = metrics.get("occlusion_sweep") or {}
    if occ:
        cols = [m for m in OCCLUSION_MODELS if m in next(iter(occ.values()))[
            str(config.occlusion_windows[0])]]
        lines += ["Occlusion sweep (offline re-tracking with a larger occluding sphere around "
                  "the bag; mean accuracy %, " + " / ".join(OCCLUSION_LABELS[m] for m in cols)
                  + "; the calibrated gamma in brackets):", "",
                  "| radius (m) | occluded arm-joint frames | "
                  + " | ".join(f"F = {w}" for w in config.occlusion_windows) + " |",
                  "|---|---|" + "---|" * len(config.occlusion_windows)]
        for r, row in occ.items():
            cells = [" / ".join(f"{100 * row[str(w)][m]:.1f}" for m in cols)
                     + (f" ({row[str(w)]['gamma_calibrated']})"
                        if "gamma_calibrated" in row[str(w)] else "")
                     for w in config.occlusion_windows]
            lines.append(f"| {r} | {100 * row['occluded_arm_joint_share']:.1f} % | "
                         + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def evaluate_figures(config, metrics: dict, out_dir: Path) -> list[str]:
    """The report's figures (PNG) in ``out_dir``; their file names."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    fig, axes = new_figure(2, 3, figsize=(11, 7))
    for j, m in enumerate(TABLE_MODELS):
        for i, (mat, who) in enumerate(((100 * np.asarray(metrics["confusion"][m]), "ours"),
                                        (np.asarray(PAPER_CONFUSION[m], float), "paper"))):
            ax = axes[i, j]
            ax.imshow(mat, vmin=0, vmax=100, cmap="Blues")
            for r in range(4):
                for c in range(3):
                    ax.text(c, r, f"{mat[r, c]:.0f}", ha="center", va="center",
                            color="w" if mat[r, c] > 50 else "k")
            ax.set_xticks(range(3), COOPERATIVE)
            ax.set_yticks(range(4), ROWS)
            ax.set_title(f"{m.upper()} ({who})")
            ax.set_xlabel("actual")
            ax.set_ylabel("predicted")
    files.append(save_figure(fig, out_dir / "confusion.png", dpi=90))
    # gamma sweep
    fig, ax = new_figure(figsize=(6, 4))
    g = [float(k) for k in metrics["gamma_sweep"]]
    ax.plot(g, [100 * v for v in metrics["gamma_sweep"].values()], "o-", label="PaHMM")
    for m, colour in (("hohmm", "tab:orange"), ("hrihmm", "tab:red"),
                      ("hohmm_distances", "tab:purple")):
        ax.axhline(100 * metrics["accuracy"][m], ls="--", label=LABELS[m], color=colour)
    ax.axvline(config.gamma, color="gray", lw=0.8)
    ax.set_xlabel("gamma (object-model weight)")
    ax.set_ylabel("mean accuracy (%)")
    ax.legend()
    files.append(save_figure(fig, out_dir / "sweep_gamma.png", dpi=90))
    for key, fname, xlabel in (("window_sweep", "sweep_window.png", "window F (frames)"),
                               ("noise_sweep", "sweep_noise.png", "tracker noise scale")):
        fig, ax = new_figure(figsize=(6, 4))
        xs = [float(k) for k in metrics[key]]
        for m in MODELS:
            ax.plot(xs, [100 * metrics[key][k][m] for k in metrics[key]], "o-",
                    label=LABELS[m])
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean accuracy (%)")
        ax.legend()
        files.append(save_figure(fig, out_dir / fname, dpi=90))
    occ = metrics.get("occlusion_sweep") or {}
    if occ:  # accuracy against the share of occluded arm-joint frames, one panel per F
        wins = config.occlusion_windows
        fig, axes = new_figure(1, len(wins), figsize=(5 * len(wins), 4), squeeze=False)
        xs = [100 * row["occluded_arm_joint_share"] for row in occ.values()]
        for ax, w in zip(axes[0], wins, strict=True):
            for m in OCCLUSION_MODELS:
                if m in next(iter(occ.values()))[str(w)]:
                    ax.plot(xs, [100 * row[str(w)][m] for row in occ.values()], "o-",
                            label=OCCLUSION_LABELS[m])
            ax.set_xlabel("occluded arm-joint frames (%)")
            ax.set_ylabel("mean accuracy (%)")
            ax.set_title(f"F = {w}")
        axes[0][0].legend()
        files.append(save_figure(fig, out_dir / "sweep_occlusion.png", dpi=90))
    if "calibration" in metrics:  # the PaHMM's (F, gamma) grid on the calibration trials
        cal = metrics["calibration"]
        ws = list(cal["accuracy"])
        gs = list(cal["accuracy"][ws[0]])
        grid = 100 * np.array([[cal["accuracy"][w][g] for g in gs] for w in ws])
        fig, ax = new_figure(figsize=(7, 4))
        im = ax.imshow(grid, cmap="viridis", aspect="auto")
        for r in range(len(ws)):
            for c in range(len(gs)):
                ax.text(c, r, f"{grid[r, c]:.1f}", ha="center", va="center", fontsize=8,
                        color="w" if grid[r, c] < grid.max() - 5 else "k")
        ax.plot(gs.index(cal["gamma_key"]), ws.index(str(cal["window"])), "rs", ms=18,
                mfc="none", mew=2)
        ax.set_xticks(range(len(gs)), gs)
        ax.set_yticks(range(len(ws)), ws)
        ax.set_xlabel("gamma")
        ax.set_ylabel("window F (frames)")
        ax.set_title(f"PaHMM mean accuracy (%) on {cal['n_trials']} calibration trials")
        fig.colorbar(im, ax=ax)
        files.append(save_figure(fig, out_dir / "calibration.png", dpi=90))
    return files



def episode_figure(logs, script, pa, path: Path) -> None:
    """Recognised behaviour, confidences, object state and Viterbi state of one episode."""
    t = logs["t"]
    fig, ax = new_figure(3, 1, figsize=(10, 7), sharex=True)
    colours = {"take": "tab:blue", "scan": "tab:gray", "give": "tab:orange",
               "wave": "tab:green"}
    for name, t0, t1 in script.behaviours:
        for a in ax:
            a.axvspan(t0, t1, color=colours[name], alpha=0.12)
        ax[0].text((t0 + t1) / 2, 3.6, name, ha="center")
    beh = logs["behaviour"][:, 0]
    ax[0].step(t, beh, where="post", color="k")
    ax[0].set_yticks(range(-1, len(pa.names)), ["none", *pa.names])
    ax[0].set_ylabel("recognised")
    ax[0].set_ylim(-1.5, 4.2)
    conf = logs["confidence"]
    for m, name in enumerate(pa.names):
        ax[1].plot(t, conf[:, m], color=colours.get(name, None), label=name)
    ax[1].set_ylabel("confidence eq. (5)")
    ax[1].legend(loc="upper right", ncol=4)
    ax[2].step(t, logs["object_state"][:, 0], where="post", label="object state")
    ax[2].step(t, logs["state"][:, 0] / 5.0, where="post", label="Viterbi state / 5")
    ax[2].set_ylabel("object / state")
    ax[2].set_xlabel("time (s)")
    ax[2].legend(loc="upper right")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
