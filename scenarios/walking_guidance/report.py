"""Tables, figures (the paper's Figs. 3, 4, 5, 7, 9 analogues) and the drawn guidance force
of walking_guidance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfd_drake.eval.figures import COLORS, new_figure, save_figure

#: The paper's Table I (RMSE of the C_P model, one number per kernel).
PAPER_TABLE_I = {"se": 0.0196, "periodic": 0.0005}
#: Palm midpoint in the torso's heading frame at the arm posture (for the drawn force).
HANDS_IN_TORSO = np.array([0.196, 0.0, 0.123])
#: Stability parameters shown per guidance axis (index into STABILITY_PARAMETERS).
AXIS_PARAMETER = {0: 0, 1: 2, 2: 3}
FIG_FOR_KIND = {"forward": "fig7_cop_x_forward_pull.png", "backward": "fig7b_cop_x_push.png",
                "left": "fig9_com_y_lateral_push.png", "right": "fig9b_com_y_push_right.png",
                "lift": "fig5_com_z_lift.png"}


def gp_timing(model, X, Y) -> dict:
    """µs per query of the sparse observer prediction (all outputs, mean + std) and of an
    exact GP (sklearn, same inputs, default periodic hyperparameters) times the outputs."""
    from threadpoolctl import threadpool_limits

    from lfd_drake.eval.timing import per_call_us
    from lfd_drake.learning.gp import exact_gp, make_kernel

    x = X[len(X) // 2]
    with threadpool_limits(1):
        sparse = per_call_us(lambda: model.predict(x), n=300)
        Xs = (X - X.mean(axis=0)) / np.where(X.std(axis=0) > 0, X.std(axis=0), 1.0)
        gpr = exact_gp(make_kernel("periodic", X.shape[1]), Xs, Y[:, 0] - Y[:, 0].mean())
        one = per_call_us(lambda: gpr.predict(Xs[:1], return_std=True), n=20, warmup=2)
    return {"predict_us": float(sparse), "exact_predict_us": float(one * Y.shape[1]),
            "exact_predict_n": int(len(X)), "speedup": float(one * Y.shape[1] / sparse)}


def learning_metrics(models) -> dict:
    """``rmse``, ``rmse_vs_samples``, ``gp``, ``fig3``, the calibrated envelopes."""
    m = models.learning
    return {"rmse": m["rmse"], "rmse_behaviour": m["rmse_behaviour"],
            "rmse_samples": m["rmse_samples"], "rmse_vs_samples": m["rmse_vs_samples"],
            "gp": m["gp"], "fig3": {k: m["fig3"][k] for k in ("correlation", "slope",
                                                               "intercept")},
            "envelope_k": m["k"], "raw_cop_baseline": m["raw_cop"],
            "observer_kernel": m.get("observer_kernel"),
            "teach_wall_s": models.teach_wall_s}


def compact_trace(log: dict, episode, k=None) -> dict:
    """What a figure of one episode needs (lists, JSON-able), from 1 s on (start-up)."""
    keep = ("t", "stability", "mean", "std", "detected", "behaviour", "truth")
    w = np.asarray(log["t"]) >= 1.0
    tr = {key: np.asarray(log[key])[w].tolist() for key in keep if key in log}
    tr.update(onset=episode.onset, end=episode.end, magnitude=episode.magnitude,
              k=None if k is None else [float(v) for v in k])
    return tr


def learning_figures(models, out_dir) -> list[str]:
    """Fig. 3 (first PC against the walking speed) and Fig. 4 (validation walk: measured
    C_Px, C_Py and the GP's prediction with its envelope)."""
    out_dir = Path(out_dir)
    figs = []
    b0 = models.learning.get("rmse_behaviour", "walk")
    if b0 in models.training:
        tr = models.training[b0]
        emb = models.stability[b0].embedding
        pc = emb.transform(tr["q"])[:, 0]
        t = np.arange(len(pc)) * 0.01
        fig, ax = new_figure(2, 1, figsize=(8, 5), sharex=True)
        ax[0].plot(t, pc, color=COLORS[0], lw=0.6)
        ax[0].set_ylabel("first PC")
        ax[1].plot(t, tr["behaviour"][:, 0], color=COLORS[1])
        ax[1].set_ylabel("walking velocity (m/s)")
        ax[1].set_xlabel("t (s)")
        r = models.learning["fig3"]["correlation"]
        ax[0].set_title(f"Fig. 3: PC1 amplitude vs |velocity|, r = {r:.2f}")
        figs.append(save_figure(fig, out_dir / "fig3_pc_amplitude.png"))
    if b0 in models.validation:
        v = models.validation[b0]
        k = models.k[b0]
        t = np.arange(len(v["stability"])) * 0.01
        fig, ax = new_figure(2, 1, figsize=(8, 5), sharex=True)
        for a, j, name in ((ax[0], 0, "C_Px"), (ax[1], 1, "C_Py")):
            a.fill_between(t, v["mean"][:, j] - k[j] * v["std"][:, j],
                           v["mean"][:, j] + k[j] * v["std"][:, j], color=COLORS[0],
                           alpha=0.25, lw=0, label=f"envelope ±{k[j]:.1f}σ")
            a.plot(t, v["mean"][:, j], color=COLORS[0], lw=0.8, label="predicted")
            a.plot(t, v["stability"][:, j], color=COLORS[1], lw=0.6, label="measured")
            a.set_ylabel(f"{name} (m)")
        ax[0].legend(loc="upper right", fontsize=7)
        ax[1].set_xlabel("t (s), guidance-free validation walk")
        ax[0].set_title("Fig. 4: predicted and measured centre of pressure")
        figs.append(save_figure(fig, out_dir / "fig4_cop_prediction.png"))
    return figs


def trace_figures(traces: list[dict], out_dir) -> list[str]:
    """Figs. 5, 7, 9: the guided axis' parameter, prediction and envelope, the guidance
    period highlighted, and the behaviour parameter it adapted."""
    from .analysis import KIND_AXIS

    figs = []
    for tr in traces:
        kind = tr["kind"]
        if kind not in FIG_FOR_KIND or "mean" not in tr or not tr["t"]:
            continue
        axis, _ = KIND_AXIS[kind]
        j = AXIS_PARAMETER[axis]
        t = np.asarray(tr["t"])
        y = np.asarray(tr["stability"])[:, j]
        mu, sd = np.asarray(tr["mean"])[:, j], np.asarray(tr["std"])[:, j]
        b = np.asarray(tr["behaviour"])
        fig, ax = new_figure(2, 1, figsize=(8, 5), sharex=True)
        ax[0].axvspan(tr["onset"], tr["end"], color=COLORS[2], alpha=0.15, label="guidance")
        kk = tr["k"][j] if tr.get("k") else 3.0
        ax[0].fill_between(t, mu - kk * sd, mu + kk * sd, color=COLORS[0], alpha=0.25, lw=0,
                           label=f"envelope ±{kk:.1f}σ")
        ax[0].plot(t, mu, color=COLORS[0], lw=0.8, label="predicted")
        ax[0].plot(t, y, color=COLORS[1], lw=0.6, label="measured")
        det = np.asarray(tr["detected"])[:, axis] > 0.5
        ax[0].plot(t[det], y[det], ".", color=COLORS[3], ms=2, label="detected")
        ax[0].set_ylabel(["C_Px (m)", "", "C_My (m)", "C_Mz (m)"][j])
        ax[0].legend(loc="upper right", fontsize=7)
        col = {0: 0, 1: 1, 2: 3}[axis]
        ax[1].plot(t, b[:, col], color=COLORS[4])
        ax[1].set_ylabel(["forward velocity (m/s)", "side-step velocity (m/s)", "",
                          "stand-up"][col])
        ax[1].set_xlabel("t (s)")
        ax[0].set_title(f"{kind} guidance, {tr['magnitude']:.1f} N")
        figs.append(save_figure(fig, Path(out_dir) / FIG_FOR_KIND[kind]))
    return figs


def draw_force(rec, log: dict, metres_per_newton: float = 0.02) -> None:
    """Adds the person's force (magenta arrow at the hands) to the recording's animation."""
    from pydrake.geometry import Cylinder, Rgba
    from pydrake.math import RigidTransform, RotationMatrix

    path = "/guidance/force"
    rec.meshcat.SetObject(path, Cylinder(0.006, 1.0), Rgba(0.9, 0.1, 0.9, 1.0))
    anim = rec.animation
    for t, p, yaw, truth in zip(log["t"], log["torso"], log["yaw"], log["truth"], strict=True):
        c, s = np.cos(yaw), np.sin(yaw)
        hands = p + np.array([c * HANDS_IN_TORSO[0], s * HANDS_IN_TORSO[0], HANDS_IN_TORSO[2]])
        F = np.asarray(truth[1:], float)
        L = float(np.linalg.norm(F)) * metres_per_newton
        frame = anim.frame(float(t))
        if L < 1e-4:
            anim.SetProperty(frame, path, "visible", False)
            continue
        R = RotationMatrix.MakeFromOneVector(F / np.linalg.norm(F), 2)
        anim.SetProperty(frame, path, "visible", True)
        anim.SetTransform(frame, path, RigidTransform(R, hands + 0.5 * L * F / np.linalg.norm(F)))
        anim.SetProperty(frame, path, "scale", [1.0, 1.0, L])


def _fmt(v, nd: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}g}" if abs(v) < 1e-2 and v != 0 else f"{v:.{nd}f}"
    return str(v)


def markdown(config, metrics: dict) -> str:
    """report.md body: Table I, the learning curve, guidance results beside the goals."""
    lines = ["## Table I: held-out RMSE, 5-fold CV "
             f"({metrics.get('rmse_behaviour', 'walk')} model, "
             f"{metrics.get('rmse_samples', '?')} samples)", "",
             "| parameter | SE (ARD) | periodic (ARD) |", "|---|---|---|"]
    rm = metrics.get("rmse", {})
    for p in rm.get("se", {}):
        lines.append(f"| {p} | {_fmt(rm['se'][p], 4)} | {_fmt(rm['periodic'][p], 4)} |")
    lines += ["", f"Paper (NAO, C_P model): SE {PAPER_TABLE_I['se']}, periodic "
              f"{PAPER_TABLE_I['periodic']}.", ""]
    curve = metrics.get("rmse_vs_samples", {})
    if curve.get("sizes"):
        lines += ["## RMSE of cop_x against the number of training samples", "",
                  "| samples | " + " | ".join(str(n) for n in curve["sizes"]) + " |",
                  "|---|" + "---|" * len(curve["sizes"])]
        for k in ("se", "periodic"):
            if k in curve:
                lines.append(f"| {k} | " + " | ".join(_fmt(v, 4) for v in curve[k]["cop_x"])
                             + " |")
        lines.append("")
    gp = metrics.get("gp", {})
    lines += ["## GP cost", "",
              f"- sparse observer prediction (7 outputs, mean + std): "
              f"{_fmt(gp.get('predict_us'), 1)} µs; exact GP on {gp.get('exact_predict_n')} "
              f"points: {_fmt(gp.get('exact_predict_us'), 1)} µs; fit "
              f"{_fmt(gp.get('fit_s'), 1)} s (slowest behaviour)", ""]
    g = metrics.get("guidance")
    if g:
        lines += [f"## Guidance ({g['episodes']} episodes by {g['partners']} partners, "
                  f"{g['free_walking_min']:.1f} min guidance-free walking)", "",
                  "| metric | GP observer + adaptation | goal / baseline |", "|---|---|---|",
                  f"| detection rate | {_fmt(g['detection_rate'])} | raw-CoP threshold: "
                  f"{_fmt(g['raw_cop']['detection_rate'])} |",
                  f"| latency from force onset (median, s) | {_fmt(g['latency_s'])} | goal ≤ 0.3;"
                  f" raw CoP {_fmt(g['raw_cop']['latency_s'])} |",
                  f"| false alarms / min (unguided) | {_fmt(g['false_alarms_per_min'])} | goal "
                  f"≤ 1; raw CoP {_fmt(g['raw_cop']['false_alarms_per_min'])} |",
                  f"| direction correct | {_fmt(g['direction_accuracy'])} | |",
                  f"| robot followed the guidance | {_fmt(g['followed_rate'])} | without "
                  f"adaptation {_fmt(g['followed_rate_without_adaptation'])} |",
                  f"| falls | {g['falls']} | without adaptation "
                  f"{g['falls_without_adaptation']} |", "",
                  "| kind | episodes | detected | followed | followed w/o adaptation | falls | "
                  "falls w/o adaptation |", "|---|---|---|---|---|---|---|"]
        for kind, r in g["by_kind"].items():
            lines.append(f"| {kind} | {r['episodes']} | {_fmt(r['detection_rate'])} | "
                         f"{_fmt(r['followed_rate'])} | "
                         f"{_fmt(r['followed_rate_without_adaptation'])} | {r['falls']} | "
                         f"{r['falls_without_adaptation']} |")
        lines.append("")
    if metrics.get("closed_loop_real_time_factor") is not None:
        lines.append(f"Closed-loop real-time factor: "
                     f"{metrics['closed_loop_real_time_factor']:.2f} (headless, 1 ms).")
    return "\n".join(lines) + "\n"
