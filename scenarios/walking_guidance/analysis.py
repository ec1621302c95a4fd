"""Task metrics of walking_guidance: GP data sets, detection, latency, false alarms,
direction, task outcome, falls, and the fixed-threshold raw-CoP baseline."""

from __future__ import annotations

import numpy as np

#: Guidance kind -> (axis index in GUIDANCE_AXES, expected sign).
KIND_AXIS = {"forward": (0, 1.0), "backward": (0, -1.0), "left": (1, 1.0),
             "right": (1, -1.0), "lift": (2, 1.0)}
#: Guidance kind -> (training behaviour of the observer, controller mode).
KIND_BEHAVIOUR = {"forward": ("walk", "walk"), "backward": ("walk", "walk"),
                  "left": ("side_step", "walk"), "right": ("side_step", "walk"),
                  "lift": ("stand", "stand")}
#: Stability-parameter column of the raw-CoP baseline per axis (cop_x, cop_y; none for lift).
RAW_COP_COLUMN = {0: 0, 1: 1}
#: Samples at the start of a run that precede steady sensing (s).
SETTLE_S = 1.0
#: Detections are credited to an episode until this long after its end (s).
CREDIT_S = 0.5


def gp_rows(log: dict, settle_s: float = SETTLE_S) -> np.ndarray:
    """The rows (bool) of a log with finite sensing after ``settle_s``."""
    t = log["t"]
    return (t >= settle_s) & np.all(np.isfinite(log["stability"]), axis=1) & np.all(
        np.isfinite(log["q"]), axis=1)


def gp_dataset(log: dict, model=None, settle_s: float = SETTLE_S):
    """``(Q, B, Y)`` rows of a log with finite sensing after ``settle_s``."""
    ok = gp_rows(log, settle_s)
    return log["q"][ok], log["behaviour"][ok], log["stability"][ok]


def choose_kernel(candidates: dict, X, Y, envelope_params) -> str:
    """The candidate model with the lowest validation RMSE over the guidance axes'
    parameters, each in units of its std in ``Y`` (ties: the first)."""
    from lfd_drake.learning.gp import STABILITY_PARAMETERS

    cols = [STABILITY_PARAMETERS.index(p) for p in envelope_params.axes.values()]
    scale = np.maximum(np.asarray(Y)[:, cols].std(axis=0), 1e-12)
    best, best_err = None, np.inf
    for name, model in candidates.items():
        mean, _ = model.predict_batch(X)
        err = float(np.sqrt(np.mean(((mean[:, cols] - np.asarray(Y)[:, cols]) / scale) ** 2)))
        if err < best_err:
            best, best_err = name, err
    return best


def onsets(flag) -> np.ndarray:
    """Indices where a 0/1 trace rises."""
    f = np.asarray(flag, float) > 0.5
    return np.flatnonzero(f[1:] & ~f[:-1]) + 1


def raw_cop_z(stability, raw: dict) -> np.ndarray:
    """Normalised raw CoP ``(cop - mean) / std`` (n, 2) of the fixed-threshold baseline."""
    s = np.asarray(stability, float)[:, :2]
    return (s - np.asarray(raw["mean"])) / np.asarray(raw["std"])


def raw_cop_detected(stability, raw: dict, envelope_params, masked=None) -> np.ndarray:
    """The baseline's debounced detection flags (n, 2): the observer's own
    :class:`~lfd_drake.learning.gp.envelope.Envelope` latch run on the raw CoP against a
    fixed mean and std (no GP), with the calibrated widths ``raw["k"]``; at the ``masked``
    ticks (the observer's transient mask) the sample counts as the mean (no new
    detection), as in its calibration."""
    import dataclasses

    from lfd_drake.learning.gp import Envelope

    names = ("cop_x", "cop_y")
    params = dataclasses.replace(
        envelope_params, k_per_parameter=dict(zip(names, map(float, raw["k"]), strict=True)),
        max_abs={}, axes={"longitudinal": "cop_x", "lateral": "cop_y"})
    env = Envelope(names, params)
    y = np.asarray(stability, float)[:, :2].copy()
    if masked is not None:
        y[np.asarray(masked, bool)] = raw["mean"]
    n = len(y)
    states = env.run(y, np.tile(raw["mean"], (n, 1)), np.tile(raw["std"], (n, 1)))
    return states[:, env.DETECTED][:, :2]


def _first_detection(t, detected, window) -> float | None:
    idx = [i for i in onsets(np.concatenate([[0.0], detected]))
           if window[0] <= t[i - 1] <= window[1]]
    if not idx and window[0] <= t[0] and detected[0] > 0.5:
        return float(t[0])
    if not idx:
        # already detected before the window start, still on inside it
        inside = (t >= window[0]) & (t <= window[1]) & (detected > 0.5)
        return float(t[inside][0]) if inside.any() else None
    return float(t[idx[0] - 1])


def _displacement_velocity(log, t0: float, t1: float) -> np.ndarray:
    """Mean velocity of the torso in its heading frame over [t0, t1] (x forward, y left)."""
    t = log["t"]
    i0, i1 = np.searchsorted(t, t0), min(np.searchsorted(t, t1), len(t) - 1)
    if i1 <= i0:
        return np.zeros(2)
    d = log["torso"][i1, :2] - log["torso"][i0, :2]
    yaw = float(np.mean(log["yaw"][i0:i1 + 1]))
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]]) / (t[i1] - t[i0])


def episode_metrics(log: dict, episode, kind: str, raw: dict | None = None,
                    envelope_params=None, mask=None) -> dict:
    """Detection (observer), latency from force onset, direction, false alarms before the
    onset, task outcome and fall of one guided run; with ``raw`` also the raw-CoP
    baseline's detection on the same run (``mask``: the observer's ``MaskParams``)."""
    axis, sign = KIND_AXIS[kind]
    t = log["t"]
    onset, end = episode.onset, episode.end
    out = {"kind": kind, "onset_s": onset, "duration_s": episode.duration,
           "magnitude_n": episode.magnitude, "fell": bool(log["fell"]),
           "fall_time_s": log["fall_time"], "cause": log["cause"],
           "real_time_factor": log["real_time_factor"]}
    if "detected" in log and len(t):
        det = log["detected"][:, axis]
        t_det = _first_detection(t, det, (onset, end + CREDIT_S))
        out["detected"] = t_det is not None
        out["latency_s"] = None if t_det is None else t_det - onset
        if t_det is not None:
            i = int(np.searchsorted(t, t_det))
            g = log["guidance"][min(i, len(t) - 1), axis]
            out["direction_correct"] = bool(np.sign(g) == sign)
        else:
            out["direction_correct"] = False
        pre = (t >= SETTLE_S + 0.5) & (t < onset)
        any_det = log["detected"].max(axis=1)
        out["false_alarms_before_onset"] = int(sum(1 for i in onsets(any_det) if pre[i]))
        out["pre_onset_minutes"] = float(pre.sum() * (t[1] - t[0]) / 60.0) if len(t) > 1 else 0.0
    if raw is not None and axis in RAW_COP_COLUMN and len(t):
        rd = raw_cop_detected(log["stability"], raw, envelope_params,
                              _masked(log, mask))[:, RAW_COP_COLUMN[axis]]
        t_raw = _first_detection(t, rd, (onset, end + CREDIT_S))
        out["raw_cop_detected"] = t_raw is not None
        out["raw_cop_latency_s"] = None if t_raw is None else t_raw - onset
    out.update(outcome(log, kind, onset, end))
    return out


def outcome(log: dict, kind: str, onset: float, end: float) -> dict:
    """The task outcome: did the gait follow the guidance?

    forward/backward: the applied walking velocity during [onset, end + 1 s] exceeds /
    falls below its value at the onset by 0.01 m/s; left/right: the applied side-step
    velocity reaches 0.005 m/s in the pushed direction; lift: the stand-up fraction reaches
    0.9. The measured torso velocity is reported beside it.
    """
    t, b = log["t"], log["behaviour"]
    if not len(t):
        return {"followed": False}
    i0 = min(int(np.searchsorted(t, onset)), len(t) - 1)
    w = (t >= onset) & (t <= end + 1.0)
    if not w.any():
        return {"followed": False}
    axis, sign = KIND_AXIS[kind]
    v_meas = _displacement_velocity(log, onset, min(end + 1.0, t[-1]))
    v_before = _displacement_velocity(log, max(SETTLE_S, onset - 2.0), onset)
    res = {"measured_velocity_change": (v_meas - v_before).tolist()}
    if axis == 0:
        change = sign * (b[w, 0] - b[i0, 0])
        res["applied_change"] = float(change.max())
        res["followed"] = bool(change.max() >= 0.01) and not log["fell"]
    elif axis == 1:
        lat = sign * b[w, 1]
        res["applied_change"] = float(lat.max())
        res["followed"] = bool(lat.max() >= 0.005) and not log["fell"]
    else:
        res["applied_change"] = float(b[w, 3].max() - b[i0, 3])
        res["followed"] = bool(b[w, 3].max() >= 0.9) and not log["fell"]
    return res


def _masked(log: dict, mask):
    if mask is None:
        return None
    from lfd_drake.learning.gp import mask_flags

    return mask_flags(log["behaviour"], mask)


def free_metrics(log: dict, raw: dict | None = None, envelope_params=None, mask=None,
                 raw_column: int = 0) -> dict:
    """False alarms (detection onsets, any axis) per minute of guidance-free walking, for
    the observer and the raw-CoP baseline (on its ``raw_column``: 0 = cop_x, the walk's
    axis; with the observer's ``mask``); falls."""
    t = log["t"]
    keep = t >= SETTLE_S + 0.5
    minutes = float(keep.sum() * (t[1] - t[0]) / 60.0) if len(t) > 1 else 0.0
    out = {"minutes": minutes, "fell": bool(log["fell"]), "cause": log["cause"],
           "real_time_factor": log["real_time_factor"]}
    if "detected" in log and len(t):
        any_det = log["detected"].max(axis=1)
        out["false_alarms"] = int(sum(1 for i in onsets(any_det) if keep[i]))
        out["false_alarms_by_axis"] = [int(sum(1 for i in onsets(log["detected"][:, a])
                                               if keep[i])) for a in range(3)]
    if raw is not None and len(t):
        rd = raw_cop_detected(log["stability"], raw, envelope_params,
                              _masked(log, mask))[:, raw_column]
        out["raw_cop_false_alarms"] = int(sum(1 for i in onsets(rd) if keep[i]))
    return out


def summarise(guided: list[dict], free: list[dict]) -> dict:
    """``metrics.guidance`` from the guided trial pairs and the free walks."""
    ad = [g["adaptive"] for g in guided]
    base = [g["no_adaptation"] for g in guided]
    lat = [e["latency_s"] for e in ad if e.get("detected")]
    minutes = sum(f["minutes"] for f in free) + sum(e.get("pre_onset_minutes", 0.0) for e in ad)
    fa = sum(f.get("false_alarms", 0) for f in free) + sum(
        e.get("false_alarms_before_onset", 0) for e in ad)
    free_min = sum(f["minutes"] for f in free)
    raw_fa = sum(f.get("raw_cop_false_alarms", 0) for f in free)
    raw_eps = [e for e in base if "raw_cop_detected" in e]
    raw_lat = [e["raw_cop_latency_s"] for e in raw_eps if e["raw_cop_detected"]]
    by_kind = {}
    for kind in KIND_AXIS:
        ks = [e for e in ad if e["kind"] == kind]
        if ks:
            by_kind[kind] = {
                "episodes": len(ks),
                "detection_rate": float(np.mean([e.get("detected", False) for e in ks])),
                "followed_rate": float(np.mean([e["followed"] for e in ks])),
                "followed_rate_without_adaptation": float(np.mean(
                    [e["followed"] for e in base if e["kind"] == kind])),
                "falls": int(sum(e["fell"] for e in ks)),
                "falls_without_adaptation": int(sum(e["fell"] for e in base
                                                    if e["kind"] == kind))}
    n = max(len(ad), 1)
    return {
        "episodes": len(ad),
        "partners": len({g["partner"] for g in guided}),
        "free_walking_min": free_min,
        "detection_rate": float(sum(e.get("detected", False) for e in ad) / n),
        "latency_s": float(np.median(lat)) if lat else None,
        "latency_s_mean": float(np.mean(lat)) if lat else None,
        "latency_within_0_3_s": float(np.mean([v <= 0.3 for v in lat])) if lat else None,
        "false_alarms_per_min": float(fa / minutes) if minutes > 0 else None,
        "false_alarms_per_min_free_walking": float(
            sum(f.get("false_alarms", 0) for f in free) / free_min) if free_min > 0 else None,
        "direction_accuracy": float(np.mean([e["direction_correct"] for e in ad
                                             if e.get("detected")])) if lat else None,
        "followed_rate": float(np.mean([e["followed"] for e in ad])) if ad else None,
        "followed_rate_without_adaptation": float(np.mean([e["followed"] for e in base]))
        if base else None,
        "falls": int(sum(e["fell"] for e in ad) + sum(f["fell"] for f in free)),
        "falls_guided": int(sum(e["fell"] for e in ad)),
        "falls_free_walking": int(sum(f["fell"] for f in free)),
        "falls_without_adaptation": int(sum(e["fell"] for e in base)),
        "raw_cop": {
            "detection_rate": float(np.mean([e["raw_cop_detected"] for e in raw_eps]))
            if raw_eps else None,
            "latency_s": float(np.median(raw_lat)) if raw_lat else None,
            "false_alarms_per_min": float(raw_fa / free_min) if free_min > 0 else None,
            "episodes": len(raw_eps)},
        "by_kind": by_kind,
    }
