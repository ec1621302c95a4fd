"""Markdown tables and figures of the interactive-tutoring evaluation."""

from __future__ import annotations

import numpy as np

from lfd_drake.eval.figures import COLORS, new_figure, save_figure
from lfd_drake.learning.tutoring.objects import OBJECTS

__all__ = ["GOALS", "figure_f", "figure_saliency", "figure_segmentation", "markdown",
           "targets"]

#: The issue's goals.
GOALS = {"segmentation_f1": 0.95, "boundary_error_s": 0.1, "posture": 0.98,
         "highlight_hit_rate": 0.95}


def _get(d: dict, *keys):
    for k in keys:
        if not isinstance(d, dict) or d.get(k) is None:
            return None
        d = d[k]
    return d


def targets(metrics: dict) -> dict:
    """Each goal with the measured value and whether it is met."""
    seg = _get(metrics, "segmentation", "nearest") or {}
    centre = _get(metrics, "segmentation", "centre") or {}
    post = metrics.get("posture") or {}
    att = metrics.get("attention") or {}

    def check(value, goal, below=False):
        if value is None:
            return {"value": None, "goal": goal, "met": False}
        return {"value": value, "goal": goal,
                "met": bool(value <= goal if below else value >= goal)}

    f1_stick = _get(seg, "stick_demos", "f1")
    c_stick = _get(centre, "stick_demos", "f1")
    return {
        "segmentation_f1": check(seg.get("f1"), GOALS["segmentation_f1"]),
        "boundary_error_s": check(seg.get("boundary_error_s"), GOALS["boundary_error_s"],
                                  below=True),
        "posture_precision": check(post.get("precision"), GOALS["posture"]),
        "posture_recall": check(post.get("recall"), GOALS["posture"]),
        "highlight_hit_rate": check(att.get("highlight_hit_rate"),
                                    GOALS["highlight_hit_rate"]),
        "centre_worse_on_stick": {"value": [f1_stick, c_stick],
                                  "met": bool(f1_stick is not None and c_stick is not None
                                              and c_stick < f1_stick)},
    }


def _fmt(x, digits=3):
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def markdown(config, metrics: dict) -> str:
    """Tables beside the paper's (qualitative) results and the issue's goals."""
    lines = ["## Hand-object segmentation (Fig. 4, quantitative)", "",
             f"{metrics.get('n_demonstrations', 1)} demonstrations by "
             f"{metrics.get('n_tutors', 1)} tutors ({metrics.get('n_stick_demonstrations', 0)}"
             f" with the stick); a segment matches at IoU >= {config.iou_threshold}.", "",
             "| f computed at | precision | recall | F1 | boundary error (s) | start / end "
             "error (s) | F1 on stick demos | stick recall |",
             "|---|---|---|---|---|---|---|---|"]
    for mode, label in (("nearest", "nearest points (paper)"),
                        ("centre", "centre points (baseline)"),
                        ("distance", "distance only (baseline)")):
        s = _get(metrics, "segmentation", mode) or {}
        lines.append(f"| {label} | {_fmt(s.get('precision'))} | {_fmt(s.get('recall'))} | "
                     f"{_fmt(s.get('f1'))} | {_fmt(s.get('boundary_error_s'))} | "
                     f"{_fmt(s.get('start_error_s'))} / {_fmt(s.get('end_error_s'))} | "
                     f"{_fmt(_get(s, 'stick_demos', 'f1'))} | "
                     f"{_fmt(_get(s, 'by_kind', 'stick', 'recall'))} |")
    p = metrics.get("posture") or {}
    a = metrics.get("attention") or {}
    tf = metrics.get("tutor_filter") or {}
    lines += ["", "## Posture commands, attention, tutor model", "",
              "| metric | measured | goal (issue 15) |", "|---|---|---|",
              f"| posture precision | {_fmt(p.get('precision'))} | >= 0.98 |",
              f"| posture recall | {_fmt(p.get('recall'))} | >= 0.98 |",
              f"| highlight hit rate (top saliency within {config.highlight_window_s} s) | "
              f"{_fmt(a.get('highlight_hit_rate'))} | >= 0.95 |",
              f"| hit rate, highlights of an object not ranked first before "
              f"({a.get('n_already_top', '–')} of {a.get('n_highlights', '–')} were) | "
              f"{_fmt(a.get('hit_rate_not_already_top'))} | – |",
              f"| mean delay to top saliency (s) | {_fmt(a.get('highlight_delay_s'))} | – |",
              f"| in-view fraction of recently highlighted objects | "
              f"{_fmt(a.get('in_view_fraction'))} | – |",
              f"| hand error under occlusion, raw (m) | {_fmt(tf.get('hand_error_m_raw'))} | – |",
              f"| hand error under occlusion, tutor model (m) | "
              f"{_fmt(tf.get('hand_error_m_filtered'))} | lower than raw |",
              f"| hand error, all samples, raw / model (m) | "
              f"{_fmt(tf.get('all_hand_error_m_raw'))} / "
              f"{_fmt(tf.get('all_hand_error_m_filtered'))} | – |",
              f"| real-time factor of a demonstration | {_fmt(metrics.get('real_time_factor'), 2)}"
              " | – |"]
    tg = metrics.get("targets")
    if tg:
        lines += ["", "Goals met: " + ", ".join(f"{k} {'yes' if v['met'] else 'no'}"
                                                 for k, v in tg.items())]
    lines += ["", "The paper reports Fig. 4 qualitatively (one demonstration, two thresholds); "
              "the numbers above are this simulation's."]
    return "\n".join(lines) + "\n"


def figure_f(traces: dict, config, path) -> str:
    """Fig. 4 analogue: f of the moved object's channel over time, both thresholds, the
    ground-truth movement intervals shaded; nearest vs centre vs distance."""
    t = np.asarray(traces["t"])
    carries = traces["carries"]
    n = len(OBJECTS)
    obj, hand = (carries[0][2], carries[0][3]) if carries else (OBJECTS[0], "right")
    ch = (0 if hand == "right" else n) + OBJECTS.index(obj)
    fig, ax = new_figure(figsize=(8, 3.4))
    for i, mode in enumerate(("nearest", "centre", "distance")):
        ax.plot(t, np.asarray(traces[f"f_{mode}"])[:, ch], color=COLORS[i], lw=1.4 - 0.3 * i,
                label=f"f ({mode})")
    for c in carries:
        if c[2] == obj:
            ax.axvspan(c[0], c[1], color="0.85", zorder=0)
    seg = config.segmentation
    ax.axhline(seg.start_threshold, color="k", ls="--", lw=0.8, label="start threshold")
    ax.axhline(seg.end_threshold, color="k", ls=":", lw=0.8, label="end threshold")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"f ({hand} hand, {obj})")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title("hand-object correlation f; grey: true object movement")
    return save_figure(fig, path)


def figure_saliency(traces: dict, path) -> str:
    """Saliency of each object over time; highlights shaded in the object's colour."""
    t = np.asarray(traces["t"])
    sal = np.asarray(traces["saliency"])
    cols = {"red_block": "tab:red", "green_block": "tab:green", "stick": "tab:brown"}
    fig, ax = new_figure(figsize=(8, 3.0))
    for k, obj in enumerate(OBJECTS):
        ax.plot(t, sal[:, k], color=cols[obj], label=obj)
    for h in traces["highlights"]:
        ax.axvspan(h[0], h[1], color=cols[h[2]], alpha=0.15, zorder=0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("saliency")
    ax.legend(fontsize=7)
    ax.set_title("saliency (shaded: highlights)")
    return save_figure(fig, path)


def figure_segmentation(metrics: dict, path) -> str:
    """Precision, recall, F1 per segmentation mode (all and stick demonstrations)."""
    fig, ax = new_figure(figsize=(6, 3.2))
    modes = ("nearest", "centre", "distance")
    w = 0.2
    for i, key in enumerate(("precision", "recall", "f1")):
        vals = [(_get(metrics, "segmentation", m, key) or 0.0) for m in modes]
        ax.bar(np.arange(3) + (i - 1.5) * w, vals, w, color=COLORS[i], label=key)
    vals = [(_get(metrics, "segmentation", m, "stick_demos", "f1") or 0.0) for m in modes]
    ax.bar(np.arange(3) + 1.5 * w, vals, w, color=COLORS[3], label="F1 (stick demos)")
    ax.set_xticks(np.arange(3), modes)
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("segmentation against the true object movements")
    return save_figure(fig, path)
