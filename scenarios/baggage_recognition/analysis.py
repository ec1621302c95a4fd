"""Task metrics of baggage_recognition: which ticks are scored, the offline replay of every
recogniser on the recorded clips (confusion counts per scoring, per window, per gamma),
the offline re-tracking of the noise and occlusion sweeps, the calibration of (gamma, F)
and the aggregation of the trial rows into the report's metrics.

Nothing here imports pydrake at import time.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lfd_drake.eval.confusion import accuracy as _accuracy
from lfd_drake.eval.confusion import count, diagonal_or_none, percent, vote
from lfd_drake.learning.features.objects import object_distances, object_state
from lfd_drake.learning.features.skeleton import UserFeatureExtractor, arm_angles
from lfd_drake.learning.pahmm import decide_series
from lfd_drake.learning.segmentation import away_from_rest
from lfd_drake.seeds import rng

COOPERATIVE = ("take", "give", "wave")
ROWS = ("take", "give", "wave", "none")
#: Models of Table III (PaHMM, HOHMM on the PaHMM's inputs, HRIHMM).
TABLE_MODELS = ("pahmm", "hohmm", "hrihmm")
#: Everything scored: Table III's models and HOHMM fed the continuous object-to-torso
#: distances instead of the object state (more information than the PaHMM gets).
MODELS = (*TABLE_MODELS, "hohmm_distances")
LABELS = {"pahmm": "PAHMM", "hohmm": "HOHMM", "hrihmm": "HRIHMM",
          "hohmm_distances": "HOHMM (distances)"}
#: Rows of the occlusion sweep's table and figure (see :func:`occlusion_summary`).
OCCLUSION_MODELS = ("pahmm", "pahmm_calibrated", "hohmm", "hrihmm", "hohmm_distances")
OCCLUSION_LABELS = {**LABELS, "pahmm": "PAHMM (default gamma)",
                    "pahmm_calibrated": "PAHMM (gamma calibrated)"}
#: The single-layer Gaussian HMMs with object inputs.
SINGLE_LAYER = ("hohmm", "hohmm_distances")
#: Scorings besides the main one (see :func:`score_clips`).
OTHER_SCORINGS = ("interval", "instances", "argmax", "threshold")
#: The main scoring split by what the object window holds (see :func:`shared_object_window`).
WINDOW_SCORINGS = ("shared_window", "informative_window")
#: Table III of the paper, rows take/give/wave/none, columns actual take/give/wave (%).
#: Ticks by which the logged features trail the true pose (tracker + feature system); a
#: logger samples its port before the tick's updates, so the logged true skeleton already
#: trails it by ``TRUE_LOG_LAG`` and needs only the difference.
FEATURE_LATENCY = 2
TRUE_LOG_LAG = 1
#: Tracker and detector rate.
RATE_HZ = 30.0


def clips(script, n_ticks: int, latency: int = FEATURE_LATENCY):
    """Tick ranges of the cooperative behaviours (the user's motion), shifted by latency."""
    out = []
    for name, t0, t1 in script.behaviours:
        if name in COOPERATIVE:
            a = min(n_ticks, int(round(t0 * 30.0)) + latency)
            b = min(n_ticks, int(round(t1 * 30.0)) + latency)
            out.append((name, a, b))
    return out


def user_moving(true_skeleton, rest_tol: float = 0.25,
                latency: int = FEATURE_LATENCY - TRUE_LOG_LAG) -> np.ndarray:
    """``(T,)`` bool: the user's true arm pose is away from its rest pose, shifted by the
    pipeline latency. The default shift is for the *logged* true skeleton, which already
    trails the pose by ``TRUE_LOG_LAG`` ticks: ``FEATURE_LATENCY - TRUE_LOG_LAG`` more puts
    it on the features' ticks.

    The same test as the segmentation of the demonstration (:func:`away_from_rest` on the
    arm angles, rest pose from the first 0.5 s, ``rest_tol`` rad), applied to the recorded
    true skeleton. A scripted behaviour interval starts and ends with minimum-jerk moves
    whose first and last ~0.3 s leave the arm within ``rest_tol`` of rest: there the user
    is still standing at rest and no recogniser can (or should) name a behaviour yet, so
    those ticks belong to no behaviour and are not scored in the main confusion matrices.
    """
    sk = np.asarray(true_skeleton, dtype=float).reshape(-1, 7, 3)
    away = away_from_rest(arm_angles(sk), 30.0, rest_tol)
    return np.concatenate([np.zeros(latency, dtype=bool), away])[:len(away)]


def shared_object_window(object_states, window: int) -> np.ndarray:
    """``(T,)`` bool: the object window of each tick holds nothing that tells the two
    hand-overs apart.

    The window is the last ``window`` frames of the clip up to and including the tick (the
    frames the object layer's score covers, :class:`~lfd_drake.learning.pahmm.WindowScorer`);
    it is *shared* when every observed object state in it is *between* (3) -- the middle of a
    hand-over, which take (user -> between -> partner) and give (partner -> between -> user)
    both contain -- or no state was observed (misses, 0). Such a window scores take and give
    alike in the object layer, whatever came before it.
    """
    o = np.asarray(object_states, dtype=int)
    telling = (o != 3) & (o > 0)
    c = np.concatenate([[0], np.cumsum(telling)])
    t = np.arange(len(o))
    lo = np.maximum(0, t - int(window) + 1)
    return (c[t + 1] - c[lo]) == 0


def _count(pred, actual: str, names, counts: np.ndarray, skip: int, mask=None) -> None:
    """:func:`lfd_drake.eval.confusion.count` over the cooperative behaviours."""
    count(pred, actual, names, counts, COOPERATIVE, skip, mask)


def _vote(pred, names, skip: int, mask=None) -> int:
    """One prediction per behaviour instance (:func:`lfd_drake.eval.confusion.vote`): the
    row (take/give/wave/none) most often predicted on the scored ticks, ignoring *none*
    ticks; *none* only if every tick is."""
    return vote(pred, names, COOPERATIVE, skip, mask)


def score_clips(models: dict, clips, feats, obj, dist, gammas, window, moving=None,
                argmax: bool = False):
    """Confusion counts (4 x 3) of the three models on the clips for one window length.

    Only ticks where ``moving`` (:func:`user_moving`) is set are counted; ``"interval"``
    holds the same counts over every tick of the scripted intervals (no mask) and
    ``"instances"`` one count per behaviour instance (:func:`_vote` over the scored ticks).
    The main decision uses the models' rest hypothesis when they have one (*none* = rest
    wins, see :func:`~lfd_drake.learning.pahmm.decide`). With ``argmax``, ``"argmax"``
    holds the scored-tick counts of the bare argmax over the behaviours (no rest model, no
    confidence threshold, *none* only when every model abstains) and ``"threshold"`` those
    of the decision without rest model, *none* below the confidence ``none_threshold``.
    """
    pa = models["pahmm"].with_settings(window=window)
    single = {k: models[k].with_settings(window=window) for k in SINGLE_LAYER}
    names = pa.names
    cand = pa.cooperative
    skip = pa.min_observed - 1

    def empty():
        return {"pahmm": {g: np.zeros((4, 3)) for g in gammas},
                **{m: np.zeros((4, 3)) for m in MODELS if m != "pahmm"}}

    out, full, inst, amax, thr_only = empty(), empty(), empty(), empty(), empty()
    shared_c, informative_c = empty(), empty()
    for name, a, b in clips:
        mask = None if moving is None else moving[a:b]
        shared = shared_object_window(obj[a:b], window)
        scored = np.ones(b - a, dtype=bool) if mask is None else np.asarray(mask, bool)
        ws = pa.window_scores(feats[a:b], obj[a:b])
        preds = {}
        hs = {k: sl.window_scores(sl.observations(feats[a:b], obj[a:b], dist[a:b]))
              for k, sl in single.items()}

        def series(m, g, thr, rest=True, ws=ws, hs=hs):
            if m in single:
                h = hs[m]
                return decide_series(h["ll"], h["n"], None, None, 0.0,
                                     rest_hri=h.get("ll_rest") if rest else None,
                                     tail=h.get("tail") if rest else None, candidates=cand,
                                     min_observed=single[m].min_observed, none_threshold=thr,
                                     dim_hri=single[m].n_features)
            obj_ll = (None, None) if m == "hrihmm" else (ws["ll_obj"], ws["n_obj"])
            rest_ll = (ws.get("ll_rest_hri"), None if m == "hrihmm" else
                       ws.get("ll_rest_obj")) if rest else (None, None)
            return decide_series(ws["ll_hri"], ws["n_hri"], *obj_ll, g or 0.0,
                                 rest_hri=rest_ll[0], rest_obj=rest_ll[1],
                                 tail=ws.get("tail") if rest else None, candidates=cand,
                                 min_observed=pa.min_observed, none_threshold=thr,
                                 dim_hri=pa.means.shape[2])

        keys = [("pahmm", g) for g in gammas] + [(m, None) for m in MODELS if m != "pahmm"]
        for m, g in keys:
            thr = single[m].none_threshold if m in single else pa.none_threshold
            preds[(m, g)] = series(m, g, thr)
            if argmax:
                for dst, pred in ((amax, series(m, g, 0.0, rest=False)),
                                  (thr_only, series(m, g, thr, rest=False))):
                    _count(pred, name, names, dst[m][g] if g is not None else dst[m], skip,
                           mask)
        for (m, g), pred in preds.items():
            for dst, msk in ((out, mask), (full, None), (shared_c, scored & shared),
                             (informative_c, scored & ~shared)):
                _count(pred, name, names, dst[m][g] if g is not None else dst[m], skip, msk)
            (inst[m][g] if g is not None else inst[m])[
                _vote(pred, names, skip, mask), COOPERATIVE.index(name)] += 1
    out["interval"], out["instances"] = full, inst
    out["shared_window"], out["informative_window"] = shared_c, informative_c
    if argmax:
        out["argmax"], out["threshold"] = amax, thr_only
    return out


def online_scores(online, clips, moving, names, skip_s: float = 1.0):
    """What the recogniser running in the diagram did (``PaHMMRecognizer``'s ``behaviour``
    output, anchored by its own motion-onset restarts rather than at the scripted clip
    starts of :func:`score_clips`).

    Returns ``(confusion counts (4, 3) over the scored ticks of the cooperative clips,
    n_rest, n_named_at_rest)``: rest ticks are those where the user's true pose is at rest
    (``~moving``) outside every cooperative clip -- waiting between behaviours, during the
    partner's scan -- after the first ``skip_s``; the right output there is *none*.
    """
    online = np.asarray(online, dtype=int)
    counts = np.zeros((4, 3))
    inside = np.zeros(len(online), dtype=bool)
    for name, a, b in clips:
        _count(online[a:b], name, names, counts, 0, moving[a:b])
        inside[a:b] = True
    rest = ~np.asarray(moving, dtype=bool) & ~inside
    rest[:int(round(skip_s * RATE_HZ))] = False
    return counts, int(rest.sum()), int(np.count_nonzero(online[rest] >= 0))


def _at_gamma(counts: dict, gamma: float) -> dict:
    """The per-model counts of :func:`score_clips` with the PaHMM at ``gamma``."""
    return {m: counts[m][gamma] if m == "pahmm" else counts[m] for m in MODELS}


def offline_features(true_skel, bag_p, errors_scale, seed, occlusion_radius_m=None,
                      stats=None):
    """Re-track recorded true points with another noise level (numpy, same error model).

    The recorded points trail the true pose by ``TRUE_LOG_LAG`` ticks, the live features by
    ``FEATURE_LATENCY``: the re-tracked rows are delayed by the difference (leading rows
    unobserved), so that row ``k`` lines up with the live features and the clips.
    ``occlusion_radius_m`` replaces the tracker's occlusion radius (the sphere around the
    bag that hides an elbow or wrist behind it); ``stats`` (a dict), if given, receives
    the re-tracking's ``occluded_joint_frames`` and ``frames``. The noise and dropout
    draws come from one stream and the occlusion episodes' draws from another, so calls
    with the same ``seed`` and noise level get the same noise and dropouts at every
    occlusion radius.
    """
    from lfd_drake.systems.sensors.skeleton_tracker import SkeletonNoise, TrackerErrors
    from lfd_drake.systems.stations.baggage import BAXTER_TORSO_P_W, CAMERA_P_W

    errors = TrackerErrors(noise_scale=errors_scale)
    if occlusion_radius_m is not None:
        errors = replace(errors, occlusion_radius_m=float(occlusion_radius_m))
    noise = SkeletonNoise(rng(seed, "offline_tracker"), CAMERA_P_W, errors,
                          occlusion_rng=rng(seed, "occlusion"))
    ex = UserFeatureExtractor()
    feats, obj, dist = [], [], []
    for t in range(len(true_skel)):
        pts, _ = noise.apply(true_skel[t].reshape(7, 3), bag_p[t])
        feats.append(ex.step(arm_angles(pts)))
        if np.all(np.isfinite(pts[0])):
            obj.append(object_state(bag_p[t], pts[0], BAXTER_TORSO_P_W))
            dist.append(object_distances(bag_p[t], pts[0], BAXTER_TORSO_P_W)
                        if np.all(np.isfinite(bag_p[t])) else (np.nan, np.nan))
        else:
            obj.append(-1)
            dist.append((np.nan, np.nan))
    if stats is not None:
        stats.update(occluded_joint_frames=int(noise.n_occluded), frames=len(true_skel))
    d = FEATURE_LATENCY - TRUE_LOG_LAG
    feats, obj, dist = np.array(feats), np.array(obj, dtype=int), np.array(dist, dtype=float)
    if d > 0:
        feats = np.concatenate([np.full((d, feats.shape[1]), np.nan), feats[:-d]])
        obj = np.concatenate([np.full(d, -1, dtype=int), obj[:-d]])
        dist = np.concatenate([np.full((d, 2), np.nan), dist[:-d]])
    return feats, obj, dist


def score_trial(config, recognisers: dict, script, logs: dict, seed: int) -> dict:
    """One recorded participant trial scored: every model and sweep offline, the online
    recogniser's output, the recogniser's per-tick cost (a trial row of the report).

    Args:
        config: The scenario's ``Config``.
        recognisers: ``{"pahmm", "hohmm", "hohmm_distances", "hrihmm"}`` fitted models.
        script: The performed :class:`~lfd_drake.partners.performers.TaskScript`.
        logs: The simulated logs (the scenario's ``simulate``).
        seed: The trial seed (the offline re-tracking's generators).
    """
    from lfd_drake.eval.timing import per_row_us

    models = recognisers
    feats = logs["user_features"]
    obj = np.round(logs["object_state"][:, 0]).astype(int)
    dist = logs["object_distances"]
    clip_ticks = clips(script, len(feats))
    moving = user_moving(logs["user_true"], config.rest_tol,
                         latency=FEATURE_LATENCY - TRUE_LOG_LAG)
    gammas = sorted(set(config.gamma_sweep) | {config.gamma})
    windows = sorted(set(config.window_sweep) | {config.window})
    by_window = {w: score_clips(models, clip_ticks, feats, obj, dist, gammas, w, moving,
                                argmax=w == config.window) for w in windows}
    main = by_window[config.window]
    # Noise sweep: re-track the recorded true skeleton offline at each level.
    true_skel = logs["user_true"]
    bag_p = logs["object_position"]
    noise = {}
    for lvl in config.noise_sweep:
        f2, o2, d2 = offline_features(true_skel, bag_p, lvl, seed)
        res = score_clips(models, clip_ticks, f2, o2, d2, [config.gamma], config.window,
                          moving)
        noise[lvl] = _at_gamma(res, config.gamma)
    # Occlusion sweep: the same, at the main noise level, with a larger occluding sphere
    # around the bag (more elbow and wrist frames hidden behind it), at each window of
    # occlusion_windows; the PaHMM at every gamma of the sweep (keyed "pahmm@gamma").
    occlusion = {}
    for r in config.occlusion_sweep:
        stats: dict = {}
        f2, o2, d2 = offline_features(true_skel, bag_p, config.noise_scale, seed, r, stats)
        row: dict = {"occluded_joint_frames": stats["occluded_joint_frames"]}
        for w in config.occlusion_windows:
            res = score_clips(models, clip_ticks, f2, o2, d2, gammas, w, moving)
            row[str(w)] = {**{m: res[m] for m in MODELS if m != "pahmm"},
                           **{f"pahmm@{g}": res["pahmm"][g] for g in gammas}}
        occlusion[str(r)] = row
    # Per-tick cost of the recogniser (pure step, M behaviours, N states, window F).
    pa = models["pahmm"]
    pa.reset()
    step_us = per_row_us(lambda t: pa.step(feats[t], int(obj[t])), range(min(len(feats), 150)))
    online = logs["behaviour"][:, 0].astype(int)
    on_counts, n_rest, n_named = online_scores(online, clip_ticks, moving, pa.names)
    return {
        "confusion": _at_gamma(main, config.gamma),
        **{f"confusion_{k}": _at_gamma(main[k], config.gamma)
           for k in (*OTHER_SCORINGS, *WINDOW_SCORINGS)},
        "gamma_window_sweep": {str(w): {str(g): by_window[w]["pahmm"][g] for g in gammas}
                               for w in windows},
        "window_sweep": {str(w): _at_gamma(by_window[w], config.gamma) for w in windows},
        "noise_sweep": {str(k): v for k, v in noise.items()},
        "occlusion_sweep": occlusion,
        "recognizer_step_us": step_us,
        "online_recognised": sorted({pa.names[b] for b in online if b >= 0}),
        "online_confusion": on_counts, "online_rest_ticks": n_rest,
        "online_named_at_rest": n_named,
        "sim_wall_s": logs["wall_s"],
        "tracker_errors": logs["tracker_errors"]["user"],
        "n_ticks": len(feats),
    }


def episode_accuracy(beh, script, pa) -> dict:
    """Per cooperative behaviour of one episode: the share of its ticks (after the first
    ``min_observed``) on which the online recogniser named it."""
    per = {}
    for name, a, b in clips(script, len(beh)):
        seg = beh[a + pa.min_observed:b]
        per[name] = float(np.mean([b_ >= 0 and pa.names[b_] == name for b_ in seg])) \
            if len(seg) else 0.0
    return per


def calibrate(rows: list[dict], config) -> dict:
    """Choose each model's free decision settings on calibration trials (other participants).

    The paper chose gamma "empirically by creating a test dataset of repeated behaviors and
    selecting a value that maximizes accurate behavior predictions"; it does not give F, so
    the same search covers both: for the PaHMM the pair of ``config.gamma_sweep`` x
    ``config.window_sweep`` with the highest mean accuracy (diagonal mean over take, give,
    wave) summed over ``rows``, ties going to the pair nearest the defaults (gamma first,
    then F). The baselines have no gamma; each gets its own best F by the same rule, so
    the comparison of calibrated models is as fair as that of the defaults.

    Returns ``{"gamma", "gamma_key", "window", "accuracy": {F: {gamma: acc}}, "n_trials",
    "baselines": {model: {"window", "accuracy": {F: acc}}}}``.
    """
    windows = list(rows[0]["gamma_window_sweep"])
    acc = {w: {g: _accuracy(np.sum([np.asarray(r["gamma_window_sweep"][w][g])
                                    for r in rows], axis=0))
               for g in rows[0]["gamma_window_sweep"][w]} for w in windows}
    pairs = [(w, g) for w in windows for g in acc[w]]
    w_star, g_star = max(pairs, key=lambda p: (acc[p[0]][p[1]],
                                               -abs(float(p[1]) - config.gamma),
                                               -abs(int(p[0]) - config.window)))
    baselines = {}
    for m in MODELS:
        if m == "pahmm":
            continue
        acc_m = {w: _accuracy(np.sum([np.asarray(r["window_sweep"][w][m]) for r in rows],
                                     axis=0)) for w in rows[0]["window_sweep"]}
        w_m = max(acc_m, key=lambda w: (acc_m[w], -abs(int(w) - config.window)))
        baselines[m] = {"window": int(w_m), "accuracy": acc_m}
    return {"gamma": float(g_star), "gamma_key": g_star, "window": int(w_star),
            "accuracy": acc, "n_trials": len(rows), "baselines": baselines}


def occlusion_summary(rows: list[dict], calib_rows: list[dict], config) -> dict:
    """``{radius: {"occluded_arm_joint_share", F: {model: accuracy}}}`` of the occlusion
    sweep over the evaluation ``rows``.

    Models: the baselines, ``pahmm`` at ``config.gamma``, ``pahmm@gamma`` at every gamma of
    the sweep, and -- with calibration rows -- ``pahmm_calibrated``: the PaHMM at the
    gamma that is best on the calibration trials re-tracked with the same radius and scored
    with the same F (ties to the gamma nearest ``config.gamma``), the paper's "obtain gamma
    empirically" applied to each tracking condition; the chosen gamma is
    ``gamma_calibrated``.
    """
    out: dict = {}
    if not rows or not rows[0].get("occlusion_sweep"):
        return out
    n_arm = 4 * sum(r["n_ticks"] for r in rows)
    for k in rows[0]["occlusion_sweep"]:
        entry: dict = {"occluded_arm_joint_share": sum(
            r["occlusion_sweep"][k]["occluded_joint_frames"] for r in rows) / max(n_arm, 1)}
        for w in map(str, config.occlusion_windows):
            keys = list(rows[0]["occlusion_sweep"][k][w])
            acc = {m: _accuracy(np.sum([np.asarray(r["occlusion_sweep"][k][w][m])
                                        for r in rows], axis=0)) for m in keys}
            acc["pahmm"] = acc[f"pahmm@{config.gamma}"]
            cal_rows = [r for r in calib_rows if k in r.get("occlusion_sweep", {})]
            if cal_rows:
                gk = [m for m in keys if m.startswith("pahmm@")]
                cacc = {m: _accuracy(np.sum([np.asarray(r["occlusion_sweep"][k][w][m])
                                             for r in cal_rows], axis=0)) for m in gk}
                best = max(gk, key=lambda m: (cacc[m], -abs(float(m[6:]) - config.gamma)))
                acc["pahmm_calibrated"] = acc[best]
                acc["gamma_calibrated"] = float(best[6:])
            entry[w] = acc
        out[k] = entry
    return out




def calibration_config(config):
    """The calibration trials' configuration: no noise sweep (their other participants
    come from the ``"calibration_participant"`` stream of ``participant_seed``)."""
    return replace(config, noise_sweep=[])


def summarise(config, models, ok: list[dict], outcomes: list, n_eval: int,
              calib_ok: list[dict], cal: dict | None) -> dict:
    """The report's metrics from the evaluation rows ``ok`` (and the calibration rows
    ``calib_ok`` with their result ``cal`` of :func:`calibrate`); ``outcomes`` lists the
    evaluation trials' outcomes, then the calibration ones."""
    online_pa = models.online_pahmm()
    metrics: dict = {"n_trials": n_eval, "n_ok": len(ok)}
    conf = {m: np.sum([np.asarray(r["confusion"][m]) for r in ok], axis=0) for m in MODELS}
    if cal is not None:
        metrics["calibration"] = cal
        w_star, g_star = str(cal["window"]), cal["gamma_key"]
        conf["pahmm_calibrated"] = np.sum(
            [np.asarray(r["gamma_window_sweep"][w_star][g_star]) for r in ok], axis=0)
        for m, b in cal["baselines"].items():
            conf[f"{m}_calibrated"] = np.sum(
                [np.asarray(r["window_sweep"][str(b["window"])][m]) for r in ok], axis=0)
    metrics["confusion"] = {m: (percent(c) / 100.0).tolist() for m, c in conf.items()}
    # The same over every tick of the scripted intervals (rest ticks included), with one
    # vote per behaviour instance, ..., and split by the object window's content (mean
    # accuracy over the behaviours that have counted ticks).
    for k in (*OTHER_SCORINGS, *WINDOW_SCORINGS):
        ck = {m: np.sum([np.asarray(r[f"confusion_{k}"][m]) for r in ok], axis=0)
              for m in MODELS}
        metrics[f"confusion_{k}"] = {m: (percent(c) / 100.0).tolist() for m, c in ck.items()}
        metrics[f"accuracy_{k}"] = {
            m: float(np.mean([v for v in diagonal_or_none(c) if v is not None] or [0.0]))
            for m, c in ck.items()}
        metrics[f"per_behaviour_accuracy_{k}"] = {
            m: dict(zip(COOPERATIVE, diagonal_or_none(c), strict=True))
            for m, c in ck.items()}
    # Share of the scored ticks whose object window is shared by the two hand-overs.
    n_shared = np.sum([np.asarray(r["confusion_shared_window"]["pahmm"]) for r in ok],
                      axis=0).sum(axis=0)
    metrics["shared_window_share"] = dict(zip(
        COOPERATIVE, (n_shared / np.maximum(conf["pahmm"].sum(axis=0), 1.0)).tolist(),
        strict=True))
    oc = np.sum([np.asarray(r["online_confusion"]) for r in ok], axis=0)
    n_rest = sum(r["online_rest_ticks"] for r in ok)
    metrics["online"] = {
        "gamma": float(online_pa.gamma), "window": int(online_pa.window),
        "confusion": (percent(oc) / 100.0).tolist(), "accuracy": _accuracy(oc),
        "per_behaviour_accuracy": dict(zip(COOPERATIVE, diagonal_or_none(oc), strict=True)),
        "named_at_rest": sum(r["online_named_at_rest"] for r in ok) / max(n_rest, 1),
        "n_rest_ticks": n_rest}
    metrics["confusion_counts"] = {m: c.astype(int).tolist() for m, c in conf.items()}
    metrics["accuracy"] = {m: _accuracy(c) for m, c in conf.items()}
    metrics["per_behaviour_accuracy"] = {
        m: dict(zip(COOPERATIVE, (np.diag(percent(c)[:3]) / 100.0).tolist(),
                    strict=True)) for m, c in conf.items()}
    metrics["recognizer_step_us"] = float(np.mean([r["recognizer_step_us"] for r in ok]))
    # Accuracy per repetition (the "across seeds" spread).
    reps = sorted({r["repetition"] for r in ok})
    metrics["accuracy_by_repetition"] = {
        m: [_accuracy(np.sum([np.asarray(r["confusion"][m]) for r in ok
                              if r["repetition"] == k], axis=0)) for k in reps]
        for m in MODELS}
    metrics["per_participant_accuracy"] = {
        m: [_accuracy(np.sum([np.asarray(r["confusion"][m]) for r in ok
                              if r["participant"] == k], axis=0))
            for k in sorted({r["participant"] for r in ok})] for m in MODELS}
    by_gamma = [r["gamma_window_sweep"][str(config.window)] for r in ok]
    gkeys = list(by_gamma[0])
    metrics["gamma_sweep"] = {g: _accuracy(np.sum([np.asarray(r[g]) for r in by_gamma],
                                                  axis=0)) for g in gkeys}
    wkeys = list(ok[0]["window_sweep"])
    metrics["window_sweep"] = {w: {m: _accuracy(np.sum([np.asarray(r["window_sweep"][w][m])
                                                        for r in ok], axis=0))
                                   for m in MODELS} for w in wkeys}
    metrics["window_sweep_per_behaviour"] = {
        w: {m: dict(zip(COOPERATIVE, diagonal_or_none(np.sum(
            [np.asarray(r["window_sweep"][w][m]) for r in ok], axis=0)), strict=True))
            for m in MODELS} for w in wkeys}
    nkeys = list(ok[0]["noise_sweep"])
    metrics["noise_sweep"] = {k: {m: _accuracy(np.sum([np.asarray(r["noise_sweep"][k][m])
                                                       for r in ok], axis=0))
                                  for m in MODELS} for k in nkeys}
    metrics["occlusion_sweep"] = occlusion_summary(ok, calib_ok, config)
    # Calibration trials (other participants, for gamma) are listed after the evaluation
    # trials; their trial ids restart at 0, so each row names its set.
    metrics["per_trial"] = [{"trial_id": o.trial_id, "seed": o.seed, "ok": o.ok,
                             "set": "evaluation" if i < n_eval else "calibration",
                             **({k: o.metrics[k] for k in ("participant", "location",
                                                           "height_m", "speed", "amplitude")}
                                if o.ok else {}),
                             "accuracy": {m: _accuracy(o.metrics["confusion"][m])
                                          for m in MODELS} if o.ok else None}
                            for i, o in enumerate(outcomes)]
    # How often the tracker's error modes fired (occlusion: an elbow or wrist hidden by the
    # bag, counted per joint and frame; dropout: the whole skeleton lost).
    n_frames = sum(r["n_ticks"] for r in ok)
    n_occ = sum(r["tracker_errors"]["occluded_joint_frames"] for r in ok)
    metrics["tracker_errors"] = {
        "frames": n_frames, "occluded_joint_frames": n_occ,
        "dropout_frames": sum(r["tracker_errors"]["dropout_frames"] for r in ok),
        "occluded_arm_joint_share": n_occ / max(4 * n_frames, 1),
        "demonstration": models.demo_tracker_errors}
    metrics["demo_segments_s"] = models.segments_s
    metrics["cooperative"] = dict(zip(models.pahmm.names,
                                      map(bool, models.pahmm.cooperative), strict=True))
    return metrics
