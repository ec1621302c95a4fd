"""Task metrics of the interactive-tutoring evaluation (numpy only).

* **Segmentation** (Fig. 4 made quantitative): a detected segment is a maximal run of
  ``active = 1`` on one (hand, object) channel of a segmenter. It matches a ground-truth
  object-movement segment (:attr:`~lfd_drake.partners.tutor.TutorScript.carries`: from the
  start of the motion that moves the held object to its release) of the same hand and
  object when their intersection over union is >= ``iou_threshold``; matching is one to
  one, greedily by IoU. Precision = matched / detected, recall = matched / ground truth,
  F1, and the boundary error = mean over matched pairs of (|start error| + |end error|) / 2.
* **Posture commands**: a detected command is a maximal run of one non-zero ``posture``
  label; it matches a scripted posture of the same label that it overlaps (one to one).
* **Attention**: a highlight (point or shake) is hit when the most salient object
  (``ranking[0]``) is the highlighted one at some sample within ``highlight_window_s`` of
  its start (``hit_rate_not_already_top``: over the highlights of an object that was not
  ranked first just before); the in-view fraction is the fraction of samples at which every object
  highlighted within the last ``recent_highlight_s`` is inside the head camera's field of
  view (true positions), over the samples with at least one such object.
* **Tutor filter**: hand position error against the truth over the samples where the
  tracker flags the hand occluded (grasping or behind an object) and over all samples: raw
  (the tracker's reading, a missed sample holding the last reading) and filtered
  (``tutor_filtered``), from the second sample after the first tracked head on (before it
  the filter outputs its default head).
"""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.tutoring.objects import OBJECTS

__all__ = ["HANDS", "attention_scores", "hold_last", "match_segments", "posture_scores",
           "prf", "runs", "segment_scores", "summarize", "tutor_filter_errors"]

HANDS = ("right", "left")
_POSTURES = ("none", "right_up", "left_up", "both_up")


def runs(mask, t) -> list[tuple[float, float]]:
    """Maximal runs of ``mask`` as ``(t_start, t_end)``: from the first sample of a run to
    the first sample after it (the last sample's time if it runs to the end)."""
    m = np.asarray(mask, bool)
    t = np.asarray(t, float)
    out, start = [], None
    for i, on in enumerate(m):
        if on and start is None:
            start = i
        elif not on and start is not None:
            out.append((float(t[start]), float(t[i])))
            start = None
    if start is not None:
        out.append((float(t[start]), float(t[-1])))
    return out


def _iou(a, b) -> float:
    inter = max(0.0, min(a[1], b[1]) - max(a[0], b[0]))
    union = max(a[1], b[1]) - min(a[0], b[0])
    return inter / union if union > 0 else 0.0


def match_segments(detected, truth, iou_threshold: float = 0.5):
    """One-to-one greedy matching by IoU. Returns ``[(i_detected, j_truth, iou), ...]``."""
    pairs = sorted(((_iou(d, g), i, j) for i, d in enumerate(detected)
                    for j, g in enumerate(truth)), reverse=True)
    used_d, used_g, out = set(), set(), []
    for iou, i, j in pairs:
        if iou < iou_threshold or i in used_d or j in used_g:
            continue
        used_d.add(i)
        used_g.add(j)
        out.append((i, j, iou))
    return out


def prf(n_match: int, n_detected: int, n_truth: int) -> dict:
    """Precision, recall and F1 (1.0 for an empty denominator with nothing to find)."""
    p = n_match / n_detected if n_detected else (1.0 if n_truth == 0 else 0.0)
    r = n_match / n_truth if n_truth else 1.0
    return {"precision": p, "recall": r, "f1": 2 * p * r / (p + r) if p + r > 0 else 0.0}


def segment_scores(t, active, carries, iou_threshold: float = 0.5) -> dict:
    """Counts and boundary errors of one demonstration's segmenter.

    Args:
        t: ``(T,)`` sample times.
        active: ``(T, 2 n)`` the segmenter's ``active`` (right hand x objects, then left).
        carries: Ground truth ``(t0, t1, object, hand, kind)``.
    """
    n = len(OBJECTS)
    out = {"n_detected": 0, "n_truth": len(carries), "n_match": 0, "boundary_s": [],
           "start_s": [], "end_s": [], "kinds_truth": [c[4] for c in carries],
           "kinds_matched": [], "segments": []}
    for h, hand in enumerate(HANDS):
        for k, obj in enumerate(OBJECTS):
            det = runs(np.asarray(active)[:, h * n + k] > 0.5, t)
            gt = [c for c in carries if c[2] == obj and c[3] == hand]
            out["n_detected"] += len(det)
            out["segments"] += [[hand, obj, a, b] for a, b in det]
            for i, j, _ in match_segments(det, [(c[0], c[1]) for c in gt], iou_threshold):
                ds, de = det[i][0] - gt[j][0], det[i][1] - gt[j][1]
                out["n_match"] += 1
                out["start_s"].append(float(ds))
                out["end_s"].append(float(de))
                out["boundary_s"].append(0.5 * (abs(ds) + abs(de)))
                out["kinds_matched"].append(gt[j][4])
    return out


def posture_scores(t, posture, postures) -> dict:
    """Detected command postures against the scripted ones (label and overlap)."""
    p = np.asarray(posture, float).reshape(-1)
    det = []
    for label in (1, 2, 3):
        det += [(a, b, _POSTURES[label]) for a, b in runs(np.round(p) == label, t)]
    used, n_match = set(), 0
    for g in postures:
        for i, d in enumerate(det):
            if i not in used and d[2] == g[2] and min(d[1], g[1]) > max(d[0], g[0]):
                used.add(i)
                n_match += 1
                break
    return {"n_detected": len(det), "n_truth": len(postures), "n_match": n_match,
            "detected": [list(d) for d in det]}


def attention_scores(t, ranking, in_view, highlights, window_s: float = 1.0,
                     recent_s: float = 10.0) -> dict:
    """Highlight hits and the in-view samples of one demonstration."""
    t = np.asarray(t, float)
    top = np.asarray(ranking, float)[:, 0]
    view = np.asarray(in_view, float) > 0.5
    hits, delays, already = [], [], []
    for t0, _, obj, _ in highlights:
        k = OBJECTS.index(obj)
        sel = (t >= t0) & (t <= t0 + window_s) & (np.round(top) == k)
        hits.append(bool(sel.any()))
        delays.append(float(t[sel][0] - t0) if sel.any() else None)
        before = np.where(t < t0)[0]
        already.append(bool(len(before) and round(top[before[-1]]) == k))
    n_recent, n_in = 0, 0
    for i, ti in enumerate(t):
        recent = {OBJECTS.index(h[2]) for h in highlights if h[0] <= ti <= h[0] + recent_s}
        if recent:
            n_recent += 1
            n_in += int(all(view[i, k] for k in recent))
    return {"hits": hits, "delays_s": delays, "already_top": already,
            "n_recent_samples": n_recent,
            "n_in_view_samples": n_in}


def hold_last(x) -> np.ndarray:
    """``x`` (T, d) with NaN rows held at the last finite row (leading NaNs stay NaN)."""
    x = np.array(x, float)
    for i in range(1, len(x)):
        bad = ~np.isfinite(x[i])
        x[i, bad] = x[i - 1, bad]
    return x


def tutor_filter_errors(tutor, filtered, truth, occlusion) -> dict:
    """Sums of hand errors (raw with hold, filtered) over occluded and all samples."""
    n = len(OBJECTS)
    raw = hold_last(tutor)
    # Before the filter's first update with a tracked head it outputs its default head:
    # samples from the second one after the first tracked head frame on.
    seen = np.where(np.all(np.isfinite(np.asarray(tutor, float)[:, 0:3]), axis=1))[0]
    first = int(seen[0]) + 2 if len(seen) else len(raw)
    out = {"occluded_raw": 0.0, "occluded_filtered": 0.0, "n_occluded": 0,
           "all_raw": 0.0, "all_filtered": 0.0, "n_all": 0}
    late = np.arange(len(raw)) >= first
    for j in range(2):
        sl = slice(3 + 3 * j, 6 + 3 * j)
        e_raw = np.linalg.norm(raw[:, sl] - truth[:, sl], axis=1)
        e_f = np.linalg.norm(np.asarray(filtered)[:, sl] - truth[:, sl], axis=1)
        ok = np.isfinite(e_raw) & np.isfinite(e_f) & late
        occ = ok & (np.asarray(occlusion)[:, n + j] > 0.5)
        out["occluded_raw"] += float(e_raw[occ].sum())
        out["occluded_filtered"] += float(e_f[occ].sum())
        out["n_occluded"] += int(occ.sum())
        out["all_raw"] += float(e_raw[ok].sum())
        out["all_filtered"] += float(e_f[ok].sum())
        out["n_all"] += int(ok.sum())
    return out


def summarize(results: list[dict], modes=("nearest", "centre", "distance")) -> dict:
    """The report's metrics from the trials' results (see the module docstring)."""
    seg = {}
    for mode in modes:
        rs = [r["segmentation"][mode] for r in results]
        n_m, n_d, n_t = (sum(r[k] for r in rs) for k in ("n_match", "n_detected", "n_truth"))
        b = [x for r in rs for x in r["boundary_s"]]
        entry = {**prf(n_m, n_d, n_t), "boundary_error_s": float(np.mean(b)) if b else None,
                 "start_error_s": _mean_abs([x for r in rs for x in r["start_s"]]),
                 "end_error_s": _mean_abs([x for r in rs for x in r["end_s"]]),
                 "n_detected": n_d, "n_truth": n_t, "n_match": n_m}
        by_kind = {}
        for kind in ("stack", "stick", "shake"):
            kt = sum(r["kinds_truth"].count(kind) for r in rs)
            km = sum(r["kinds_matched"].count(kind) for r in rs)
            by_kind[kind] = {"recall": km / kt if kt else None, "n_truth": kt}
        stick = [r for r, res in zip(rs, results, strict=True) if res["kind"] == "stick"]
        sm, sd, st = (sum(r[k] for r in stick) for k in ("n_match", "n_detected", "n_truth"))
        entry["by_kind"] = by_kind
        entry["stick_demos"] = prf(sm, sd, st)
        seg[mode] = entry
    ps = [r["posture"] for r in results]
    posture = prf(*(sum(p[k] for p in ps) for k in ("n_match", "n_detected", "n_truth")))
    posture.update(n_truth=sum(p["n_truth"] for p in ps),
                   n_detected=sum(p["n_detected"] for p in ps))
    at = [r["attention"] for r in results]
    hits = [h for a in at for h in a["hits"]]
    delays = [d for a in at for d in a["delays_s"] if d is not None]
    n_rec = sum(a["n_recent_samples"] for a in at)
    fresh = [h for a in at for h, pre in zip(a["hits"], a.get("already_top", []), strict=False)
             if not pre]
    attention = {"highlight_hit_rate": float(np.mean(hits)) if hits else None,
                 "n_highlights": len(hits),
                 "n_already_top": sum(sum(a.get("already_top", [])) for a in at),
                 "hit_rate_not_already_top": float(np.mean(fresh)) if fresh else None,
                 "highlight_delay_s": float(np.mean(delays)) if delays else None,
                 "in_view_fraction": sum(a["n_in_view_samples"] for a in at) / n_rec
                 if n_rec else None}
    tf = [r["tutor_filter"] for r in results]
    n_occ = sum(x["n_occluded"] for x in tf)
    n_all = sum(x["n_all"] for x in tf)
    tutor = {"hand_error_m_raw": sum(x["occluded_raw"] for x in tf) / n_occ if n_occ else None,
             "hand_error_m_filtered": sum(x["occluded_filtered"] for x in tf) / n_occ
             if n_occ else None,
             "all_hand_error_m_raw": sum(x["all_raw"] for x in tf) / n_all if n_all else None,
             "all_hand_error_m_filtered": sum(x["all_filtered"] for x in tf) / n_all
             if n_all else None,
             "occluded_samples": n_occ}
    return {"segmentation": seg, "posture": posture, "attention": attention,
            "tutor_filter": tutor}


def _mean_abs(x) -> float | None:
    return float(np.mean(np.abs(x))) if len(x) else None
