"""Hand--object correlation segmentation (seed 003, §III-C, eqs. (1)--(6), Fig. 3, Fig. 4).

For a hand and an object, the nearest points P1 (on the object's box) and P2 (on the hand's
sphere) come from the shapes (:func:`~lfd_drake.learning.tutoring.objects.
sphere_boxes_nearest`). Their velocities follow eq. (1), ``v_i = v_ia + omega_i x r_i``:
for the object, ``v_ia`` is its centre's linear velocity, ``omega`` its yaw rate about z
and ``r`` the lever from its centre to P1; the hand is a sphere tracked by its centre only
(no orientation), so ``omega_hand = 0`` and ``v_2`` is the hand centre's velocity. Then

* eq. (2): ``f = f1(|p1 - p2|) / 2 + f2(v1, v2) / 2``,
* eqs. (3), (4): ``f1(d) = sigma(c1 (d - c2))``, ``sigma(x) = 1 / (1 + exp(-x))``,
* eq. (5): ``f2 = alpha(v1, v2) sigma(c3 (|v1 - v2| - c4))``,
* eq. (6): ``alpha = sigma(c5 (|v1| - c6)) sigma(c7 (|v2| - c8))``.

The paper's text says f1 switches "from Zero to One" as the hand comes near and f2 rises
when the points move "into similar directions with similar velocity": both need a
*negative* gain, so ``c1 < 0`` and ``c3 < 0`` here (the text's "f2 increases if the
difference is large" contradicts its own description of f, which we follow). The
constants (:class:`SegmentationParams`) are fixed, not fitted per demonstration, as in the
paper; they were set once from the sensor's error budget and checked on 12 demonstrations
of seeds outside the evaluation's (docs/scenarios/interactive_tutoring_perception.md):

* ``c2 = 5 cm``, ``c1 = -100 /m``: a gap below 5 cm counts as near (f1 = 0.99 in contact,
  0.05 at 8 cm). The tracker mis-places a grasping hand by 3--6 cm (§III-A) and the
  memory lags a carried object by a few cm; with c2 = 3--4 cm the estimated gap of a
  carried block crossed c2 and split the segments.
* ``c4 = 0.2 m/s``, ``c3 = -20 s/m``: velocity differences below ~0.2 m/s count as "the
  same" (the velocity estimates of hand and object, 7-sample slopes of 8 mm and 3 mm noisy
  positions, differ by 0.05--0.2 m/s while carried).
* ``c6 = c8 = 0.08 m/s``, ``c5 = c7 = 40 s/m``: "moving at all" -- above the velocity noise
  of a still object (~0.03 m/s), below a carry (0.1--0.7 m/s).

So f is ~0 apart, ~0.5 in contact without motion, ~1 when carried (the trimodal
distribution of §III-C). Thresholds: a segment starts when f rises above
``start_threshold = 0.65`` and ends when it falls below ``end_threshold = 0.45``, just
under the "in contact, still" mode: a pause while holding does not end it, the hand
leaving the object after the release does.

Modes (the baselines of the evaluation): ``"nearest"`` (the paper's method), ``"centre"``
(the same f with the velocities of the object's and the hand's centre points instead of
eq. (1) at P1 and P2 -- the paper's stick argument; the distance term keeps the shapes'
gap, so that only the velocity comparison differs), ``"distance"`` (``f = f1`` alone: a
distance-only threshold, the same two thresholds).

Helpers for the evaluation: :func:`hysteresis_segments` replays the thresholds over a
trace, :func:`intervals`, :func:`match_intervals` (IoU >= 0.5: precision, recall, F1 and
the mean boundary error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfd_drake.learning.state_layout import state_slices
from lfd_drake.learning.tutoring.memory import window_slope
from lfd_drake.learning.tutoring.objects import HAND_RADIUS_M, OBJECTS, SHAPES, _sphere_box

__all__ = ["MODES", "HandObjectSegmentation", "SegmentationParams", "correlation",
           "hysteresis_segments", "intervals", "iou", "match_intervals", "sigmoid"]

MODES = ("nearest", "centre", "distance")


@dataclass
class SegmentationParams:
    """The constants c1..c8 of eqs. (3)--(6) and the two thresholds (module docstring);
    ``position_bound_m`` and ``velocity_bound`` (m/s, rad/s) bound a plausible sample."""

    c1: float = -100.0
    c2: float = 0.05
    c3: float = -20.0
    c4: float = 0.2
    c5: float = 40.0
    c6: float = 0.08
    c7: float = 40.0
    c8: float = 0.08
    start_threshold: float = 0.65
    end_threshold: float = 0.45
    velocity_window: int = 7
    position_bound_m: float = 5.0
    velocity_bound: float = 50.0


def sigmoid(x: float) -> float:
    """Eq. (4), overflow-safe."""
    if x >= 0.0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


def correlation(d: float, v1, v2, params: SegmentationParams | None = None,
                mode: str = "nearest") -> tuple[float, float, float, float]:
    """Eqs. (2), (3), (5), (6) for a gap ``d`` and point velocities ``v1`` (object), ``v2``
    (hand).

    Returns:
        ``(f, f1, f2, alpha)``; in mode ``"distance"`` ``f = f1``.
    """
    c = params if params is not None else SegmentationParams()
    f1 = sigmoid(c.c1 * (d - c.c2))
    if mode == "distance":
        return f1, f1, 0.0, 0.0
    n1 = math.sqrt(v1[0] ** 2 + v1[1] ** 2 + v1[2] ** 2)
    n2 = math.sqrt(v2[0] ** 2 + v2[1] ** 2 + v2[2] ** 2)
    dv = math.sqrt((v1[0] - v2[0]) ** 2 + (v1[1] - v2[1]) ** 2 + (v1[2] - v2[2]) ** 2)
    alpha = sigmoid(c.c5 * (n1 - c.c6)) * sigmoid(c.c7 * (n2 - c.c8))
    f2 = alpha * sigmoid(c.c3 * (dv - c.c4))
    return 0.5 * f1 + 0.5 * f2, f1, f2, alpha


def point_velocity(v_centre, yaw_rate: float, centre, point) -> tuple[float, float, float]:
    """Eq. (1) for an upright object: ``v = v_a + omega x r``, ``omega = (0, 0, yaw_rate)``,
    ``r = point - centre``."""
    rx, ry = point[0] - centre[0], point[1] - centre[1]
    return (v_centre[0] - yaw_rate * ry, v_centre[1] + yaw_rate * rx, v_centre[2])


class HandObjectSegmentation:
    """f and the segment flags for both hands and every object, frame by frame.

    Inputs per frame: the tutor (9: head, right hand, left hand), the memory's poses and
    velocities (4n each). The hand velocities are the least-squares slopes of the last
    ``velocity_window`` hand positions (:func:`~lfd_drake.learning.tutoring.memory.
    window_slope`, the memory's velocity estimator).
    A non-finite or absurd hand or object (a position beyond ``position_bound_m``, a yaw
    beyond 2π, a velocity entry beyond ``velocity_bound`` m/s or rad/s) holds the f and the
    flags of its pairs and raises :meth:`fault`.

    State vector: hand velocities (6), the hands' ring buffers (time, x, y, z per sample),
    their counts and heads, a clock, f (2n), active (2n), fault (1). The pair order is right
    hand x objects, then left hand x objects.

    Args:
        mode: ``"nearest"``, ``"centre"`` or ``"distance"``.
        params: :class:`SegmentationParams`.
        period: Frame period (s).
        n_objects: Number of objects (shapes ``SHAPES[OBJECTS[i]]``).
    """

    def __init__(self, mode: str = "nearest", params: SegmentationParams | None = None,
                 period: float = 1.0 / 30.0, n_objects: int = len(OBJECTS)):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.mode = mode
        self.params = params if params is not None else SegmentationParams()
        self.period = float(period)
        self.n_objects = int(n_objects)
        if not 1 <= self.n_objects <= len(OBJECTS):
            raise ValueError(f"n_objects must be in [1, {len(OBJECTS)}], got {n_objects!r}")
        if not self.params.end_threshold <= self.params.start_threshold:
            raise ValueError("end_threshold must be <= start_threshold, got "
                             f"{self.params.end_threshold} > {self.params.start_threshold}")
        self._half = [SHAPES[OBJECTS[i]].half_extents.tolist() for i in range(self.n_objects)]
        self._win = int(self.params.velocity_window)
        if self._win < 2:
            raise ValueError(f"velocity_window must be >= 2, got {self.params.velocity_window!r}")
        n = self.n_objects
        self._slices, self.state_size = state_slices((
            ("vel", 6), ("buf", 2 * self._win * 4), ("count", 2), ("head", 2), ("clock", 1),
            ("f", 2 * n), ("active", 2 * n), ("fault", 1)))
        self.state = self.initial_state()

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.state_size)

    def view(self, state, name: str) -> np.ndarray:
        return state[self._slices[name]]

    def pair_terms(self, hand, v_hand, pose, v_obj, half) -> tuple[float, float, float, float]:
        """``(f, f1, f2, alpha)`` of one hand and one object in this segmenter's mode."""
        centre = (pose[0], pose[1], pose[2])
        p1, _, d = _sphere_box(hand, HAND_RADIUS_M, centre, pose[3], half)
        if self.mode == "nearest":
            v1 = point_velocity(v_obj, v_obj[3], centre, p1)
        else:
            v1 = v_obj[:3]
        return correlation(d, v1, v_hand, self.params, self.mode)

    def update(self, state, tutor, poses, velocities) -> np.ndarray:
        """One frame; returns the new state (``state`` unchanged).

        Raises:
            ValueError: inputs of the wrong size.
        """
        n, prm, dt = self.n_objects, self.params, self.period
        sl = self._slices
        y = np.asarray(tutor, dtype=float).reshape(-1)
        P = np.asarray(poses, dtype=float).reshape(-1)
        V = np.asarray(velocities, dtype=float).reshape(-1)
        for name, arr, size in (("tutor", y, 9), ("memory_poses", P, 4 * n),
                                ("memory_velocities", V, 4 * n)):
            if arr.size != size:
                raise ValueError(f"{name} must have {size} entries, got {arr.size}")
        s = np.asarray(state, dtype=float).tolist()   # plain floats: a few pairs per tick
        yl, Pl, Vl = y.tolist(), P.tolist(), V.tolist()
        bound = prm.position_bound_m
        o_vel, o_f, o_act = sl["vel"].start, sl["f"].start, sl["active"].start

        def ok(v) -> bool:   # finite (a NaN or inf makes the sum non-finite) and in bound
            return math.isfinite(sum(v)) and max(map(abs, v)) <= bound

        hands = [yl[3:6], yl[6:9]]
        hand_ok = [ok(h) for h in hands]
        # Hand velocities: least-squares slopes over the last velocity_window good samples
        # (the memory's estimator, so that hand and object velocities lag alike).
        W = self._win
        clock = s[sl["clock"].start] + dt
        s[sl["clock"].start] = clock
        o_buf, o_cnt, o_head = sl["buf"].start, sl["count"].start, sl["head"].start
        for k in range(2):
            if not hand_ok[k]:
                continue
            slot = int(s[o_head + k]) % W
            base = o_buf + (k * W + slot) * 4
            s[base] = clock
            s[base + 1:base + 4] = hands[k]
            s[o_head + k] = float((slot + 1) % W)
            cnt = min(int(s[o_cnt + k]) + 1, W)
            s[o_cnt + k] = float(cnt)
            rows = [s[o_buf + (k * W + (slot - j) % W) * 4:o_buf + (k * W + (slot - j) % W)
                      * 4 + 4] for j in range(cnt)]
            times = [r[0] for r in rows]
            for c in range(3):
                s[o_vel + 3 * k + c] = window_slope(times, [r[c + 1] for r in rows])
        v_bound = prm.velocity_bound
        obj_ok = [ok(Pl[4 * i:4 * i + 3]) and abs(Pl[4 * i + 3]) <= math.tau
                  and math.isfinite(sum(Vl[4 * i:4 * i + 4]))
                  and max(map(abs, Vl[4 * i:4 * i + 4])) <= v_bound
                  for i in range(n)]
        for k in range(2):
            if not hand_ok[k]:
                continue
            v_hand = s[o_vel + 3 * k:o_vel + 3 * k + 3]
            for i in range(n):
                if not obj_ok[i]:
                    continue
                j = k * n + i
                f = self.pair_terms(hands[k], v_hand, Pl[4 * i:4 * i + 4],
                                    Vl[4 * i:4 * i + 4], self._half[i])[0]
                s[o_f + j] = f
                if s[o_act + j] < 0.5 and f > prm.start_threshold:
                    s[o_act + j] = 1.0
                elif s[o_act + j] > 0.5 and f < prm.end_threshold:
                    s[o_act + j] = 0.0
        s[sl["fault"].start] = 0.0 if all(hand_ok) and all(obj_ok) else 1.0
        return np.array(s)

    def f(self, state) -> np.ndarray:
        return np.array(state[self._slices["f"]])

    def active(self, state) -> np.ndarray:
        return np.array(state[self._slices["active"]])

    def fault(self, state) -> float:
        return float(state[self._slices["fault"]][0])

    def reset(self) -> None:
        self.state = self.initial_state()

    def step(self, tutor, poses, velocities) -> tuple[np.ndarray, np.ndarray]:
        """One frame; returns ``(f, active)`` (2n each)."""
        self.state = self.update(self.state, tutor, poses, velocities)
        return self.f(self.state), self.active(self.state)


def hysteresis_segments(f, start_threshold: float, end_threshold: float) -> np.ndarray:
    """The 0/1 flags of the two thresholds over a trace ``f`` (the same rule as the
    online segmenter: on when ``f > start``, off when ``f < end``)."""
    out = np.zeros(len(f))
    on = False
    for t, v in enumerate(np.asarray(f, dtype=float)):
        if not on and v > start_threshold:
            on = True
        elif on and v < end_threshold:
            on = False
        out[t] = float(on)
    return out


def intervals(times, active) -> list[tuple[float, float]]:
    """``(start, end)`` of every run of 1s: from its first sample's time to the time of the
    first 0 after it (the last time if the run lasts to the end)."""
    t = np.asarray(times, dtype=float)
    a = np.asarray(active, dtype=float) > 0.5
    out, start = [], None
    for k in range(len(t)):
        if a[k] and start is None:
            start = t[k]
        elif not a[k] and start is not None:
            out.append((float(start), float(t[k])))
            start = None
    if start is not None:
        out.append((float(start), float(t[-1])))
    return out


def iou(a, b) -> float:
    """Intersection over union of two intervals."""
    inter = max(0.0, min(a[1], b[1]) - max(a[0], b[0]))
    union = max(a[1], b[1]) - min(a[0], b[0])
    return inter / union if union > 0.0 else 0.0


def match_intervals(predicted, truth, min_iou: float = 0.5) -> dict[str, float]:
    """One-to-one matching of intervals, greedy by IoU (highest first), a pair counting
    when IoU >= ``min_iou``.

    Returns:
        ``precision``, ``recall``, ``f1`` (1.0 when both lists are empty; precision 1.0
        without predictions, recall 1.0 without truth), ``boundary_error_s`` (mean over the
        matched pairs of ``(|start error| + |end error|) / 2``, NaN without a match),
        ``tp``, ``n_predicted``, ``n_true``.
    """
    pairs = sorted(((iou(p, t), i, j) for i, p in enumerate(predicted)
                    for j, t in enumerate(truth)), reverse=True)
    used_p, used_t, errors = set(), set(), []
    for v, i, j in pairs:
        if v < min_iou:
            break
        if i in used_p or j in used_t:
            continue
        used_p.add(i)
        used_t.add(j)
        p, t = predicted[i], truth[j]
        errors.append(0.5 * (abs(p[0] - t[0]) + abs(p[1] - t[1])))
    tp = len(errors)
    precision = tp / len(predicted) if predicted else 1.0
    recall = tp / len(truth) if truth else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return {"precision": precision, "recall": recall, "f1": f1,
            "boundary_error_s": float(np.mean(errors)) if errors else float("nan"),
            "tp": float(tp), "n_predicted": float(len(predicted)), "n_true": float(len(truth))}
