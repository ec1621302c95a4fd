"""Markdown tables (beside the paper's Table II) and the figures of baggage_handover."""

from __future__ import annotations

import numpy as np

from lfd_drake.eval.figures import COLORS, new_figure, save_figure

from .analysis import BEHAVIOURS, COOPERATIVE, PAPER, PAPER_RESPONSE


def _pct(v) -> str:
    return "-" if v is None else f"{v:.0f} %"


def _s(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def markdown(config, metrics: dict) -> str:
    """Table II beside the paper's, the failure causes, the ablations."""
    lines = ["## Table II: completion rate per behaviour (simulated vs paper)", "",
             "| recogniser | " + " | ".join(BEHAVIOURS) + " | mean response (s) |",
             "|---|" + "---|" * (len(BEHAVIOURS) + 1)]
    for rec, comp in metrics["completion"].items():
        rt = metrics["response_time_s"][rec]
        lines.append(f"| {rec} (n={metrics['n_trials'][rec]}) | " + " | ".join(
            f"{_pct(comp[b])} (paper {PAPER[rec][b]} %)" for b in BEHAVIOURS) +
            f" | {_s(rt['mean'])} +- {_s(rt['std'])} (paper 1.33 +- 1.03) |")
    lines += ["", "Response time per cooperative behaviour (s): ", "",
              "| recogniser | " + " | ".join(COOPERATIVE) + " |",
              "|---|" + "---|" * len(COOPERATIVE)]
    for rec, rt in metrics["response_time_s"].items():
        lines.append(f"| {rec} | " + " | ".join(
            f"{_s(rt.get(b))} (paper {PAPER_RESPONSE[rec][b]})" for b in COOPERATIVE) + " |")
    lines += ["", "Failure causes (behaviour:cause -> trials): " + "; ".join(
        f"{rec}: {metrics['failures'][rec] or 'none'}" for rec in metrics["failures"]), "",
        "Refusals (recognised behaviours the task order forbade): " + ", ".join(
            f"{k} {v}" for k, v in metrics["refusals"].items())]
    for key in ("ablation", "robustness"):
        if key in metrics:
            lines += ["", f"## {key.capitalize()} (PaHMM)", "",
                      "| variant | " + " | ".join(BEHAVIOURS) + " | mean response (s) |",
                      "|---|" + "---|" * (len(BEHAVIOURS) + 1)]
            for k, tab in metrics[key].items():
                lines.append(f"| {k} (n={tab['n']}) | " + " | ".join(
                    _pct(tab["completion"][b]) for b in BEHAVIOURS) +
                    f" | {_s(tab['response_time_s']['mean'])} |")
    if metrics.get("ik_solve_ms"):
        ik = metrics["ik_solve_ms"]
        lines += ["", f"IK solve {ik['median']:.2f} ms median (p90 {ik['p90']:.2f}), blender "
                  f"tick {metrics['blender_step_us']:.0f} us, against the 33 ms tracker period;"
                  f" closed-loop real-time factor {_s(metrics.get('real_time_factor'))}."]
    return "\n".join(lines) + "\n"


def episode_figure(out: dict, models, path) -> None:
    """d and w of eq. (7) over an episode, with the sequencer's phase."""
    fig, axes = new_figure(2, 1, figsize=(9, 5), sharex=True)
    t = out["t"]
    d = np.where(out["d"] >= 0, out["d"], np.nan)
    axes[0].plot(t, d, color=COLORS[0], label="d (learned nearest-wrist distance)")
    axes[0].set_ylabel("d (m)")
    axes[0].legend(loc="upper right")
    axes[1].plot(t, out["w"], color=COLORS[1], label="w = exp(-d/D)")
    axes[1].plot(t, out["robot_holds"], color=COLORS[2], lw=0.8, label="robot holds")
    axes[1].plot(t, out["user_holds"], color=COLORS[3], lw=0.8, ls="--", label="user holds")
    axes[1].set_ylabel("w")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(loc="upper right")
    save_figure(fig, path)
