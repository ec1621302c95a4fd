"""Object saliency, the sorted attention list and the virtual gaze point (seed 003, §III-D,
eq. (7)).

Saliency ``s_i`` in [0, 1] per object, updated every frame (``dt``)::

    s_i <- s_i exp(-dt / decay_tau_s) + (1 - s_i exp(-dt / decay_tau_s)) (1 - exp(-r_i dt))

a temporal decay towards 0 plus a saturating rise at the rate ``r_i`` (1/s), the sum of

* motion (moving or shaking the object): ``motion_gain * max(0, |v_i| - motion_speed_m_s)``
  with ``|v_i|`` the object's speed (low-passed differences of the memory's positions);
* pointing: ``pointing_rate`` while the object is *pointed at*: its centre lies within
  ``pointing_radius_m`` of the ray from the tutor's shoulder through the hand (the
  extended arm; the tracker gives head and hands, so the shoulder is placed from the head
  as in the tutor model, :func:`~lfd_drake.learning.tutoring.tutor_model.
  shoulders_from_head`, with the tutor facing ``tutor_yaw``), beyond the hand, with the arm
  extended to at least ``pointing_min_extension`` of its reach and the hand not touching
  the object (hand to object centre > ``pointing_min_gap_m``);
* manipulation: ``handling_rate * max(0, 2 max_hand f_hi - 1)`` from the hand--object
  correlation f of eq. (2) (an object carried, f ~ 1, stays salient).

The sorted list (:meth:`Attention.ranking`) keeps its order until an object's saliency
exceeds the one ranked before it by more than ``hysteresis`` (no flicker between two
objects of similar saliency).

Eq. (7), the gaze point: ``p_g = sum_i p_i s_i w_i / sum_i s_i w_i`` over the objects with
``conf_i > c_s``, plus the tutor's head as one more term of weight ``w_head`` (saliency 1):
0 in normal gazing, raised by the sequence layer when the robot needs the tutor's response.
``w_i = 1 + border_gain * min(e_i, border_max)^2`` raises objects near the border of the
head camera's field of view, ``e_i = max(|azimuth_i| / (hfov / 2), |elevation_i| /
(vfov / 2))`` (0 at the image centre, 1 on the border), so that the robot keeps all
recently highlighted objects in view. With a zero total weight the gaze point is held.

Camera model (:class:`HeadGeometry`): the head camera sits at ``camera_position_W`` and
looks along yaw ``base_yaw + pan`` (pan about the world z axis) pitched *down* by the tilt
angle; field of view 70 deg x 55 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lfd_drake.learning.state_layout import state_slices
from lfd_drake.learning.tutoring.tutor_model import SIDES, height_from_head, shoulders_from_head
from lfd_drake.models.generate import HUMAN_LENGTH_RATIOS

#: Arm reach (shoulder to palm centre) as a fraction of the body height.
ARM_REACH_RATIO = (HUMAN_LENGTH_RATIOS["upper_arm"] + HUMAN_LENGTH_RATIOS["forearm"]
                   + 0.5 * HUMAN_LENGTH_RATIOS["hand"])

__all__ = ["Attention", "AttentionParams", "HeadGeometry", "gaze_point", "in_view",
           "eccentricity", "look_at", "rank_with_hysteresis", "view_angles"]


@dataclass
class HeadGeometry:
    """The robot's pan--tilt head camera (see the module docstring).

    ``pan_limits`` / ``tilt_limits`` are the joint limits of ``head_pan`` and ``head_tilt``
    of the ``baxter_head_tilt`` model (positive tilt looks down).
    """

    camera_position_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.5])
    base_yaw: float = 0.0
    hfov_deg: float = 70.0
    vfov_deg: float = 55.0
    pan_limits: list[float] = field(default_factory=lambda: [-1.3963, 1.3963])
    tilt_limits: list[float] = field(default_factory=lambda: [-0.35, 0.85])


def view_angles(point, pan: float, tilt: float, geometry: HeadGeometry) -> tuple[float, float]:
    """Azimuth (left positive) and elevation (up positive) of ``point`` in the camera."""
    c = geometry.camera_position_W
    vx, vy, vz = point[0] - c[0], point[1] - c[1], point[2] - c[2]
    yaw = geometry.base_yaw + pan
    cy, sy, ct, st = math.cos(yaw), math.sin(yaw), math.cos(tilt), math.sin(tilt)
    fwd = ct * cy * vx + ct * sy * vy - st * vz
    left = -sy * vx + cy * vy
    up = st * cy * vx + st * sy * vy + ct * vz
    return math.atan2(left, fwd), math.atan2(up, fwd)


def eccentricity(point, pan: float, tilt: float, geometry: HeadGeometry) -> float:
    """``max(|az| / (hfov/2), |el| / (vfov/2))``: < 1 inside the field of view."""
    az, el = view_angles(point, pan, tilt, geometry)
    return max(abs(az) / math.radians(0.5 * geometry.hfov_deg),
               abs(el) / math.radians(0.5 * geometry.vfov_deg))


def in_view(point, pan: float, tilt: float, geometry: HeadGeometry) -> bool:
    """Whether ``point`` lies inside the head camera's field of view."""
    return eccentricity(point, pan, tilt, geometry) < 1.0


def look_at(point, geometry: HeadGeometry) -> tuple[float, float]:
    """``(pan, tilt)`` that centre ``point`` in the camera, clipped to the joint limits."""
    c = geometry.camera_position_W
    vx, vy, vz = point[0] - c[0], point[1] - c[1], point[2] - c[2]
    pan = math.atan2(vy, vx) - geometry.base_yaw
    pan = (pan + math.pi) % (2.0 * math.pi) - math.pi
    tilt = math.atan2(-vz, math.hypot(vx, vy))
    lo, hi = geometry.pan_limits
    tlo, thi = geometry.tilt_limits
    return min(max(pan, lo), hi), min(max(tilt, tlo), thi)


def gaze_point(positions, saliency, confidence, weights, c_s: float, head=None,
               w_head: float = 0.0):
    """Eq. (7): ``sum p_i s_i w_i / sum s_i w_i`` over ``conf_i > c_s`` (plus the head with
    weight ``w_head``); ``None`` when the total weight is 0."""
    num = [0.0, 0.0, 0.0]
    den = 0.0
    for p, s, conf, w in zip(positions, saliency, confidence, weights, strict=True):
        if conf > c_s and s * w > 0.0:
            for k in range(3):
                num[k] += p[k] * s * w
            den += s * w
    if head is not None and w_head > 0.0:
        for k in range(3):
            num[k] += head[k] * w_head
        den += w_head
    if den <= 0.0:
        return None
    return [v / den for v in num]


def rank_with_hysteresis(order, saliency, margin: float) -> list[int]:
    """The sorted list with hysteresis: adjacent objects swap only when the later one's
    saliency exceeds the earlier one's by more than ``margin`` (repeated bubble passes)."""
    order = [int(i) for i in order]
    for _ in range(len(order)):
        swapped = False
        for p in range(len(order) - 1):
            i, j = order[p], order[p + 1]
            if saliency[j] > saliency[i] + margin:
                order[p], order[p + 1] = j, i
                swapped = True
        if not swapped:
            break
    return order


@dataclass
class AttentionParams:
    """Constants of saliency and gaze (chosen a priori; see the module docstring)."""

    decay_tau_s: float = 3.0
    motion_speed_m_s: float = 0.15
    motion_gain: float = 10.0
    speed_cutoff_hz: float = 3.0
    pointing_rate: float = 4.0
    pointing_radius_m: float = 0.08
    pointing_min_extension: float = 0.75
    tutor_yaw: float = math.pi
    pointing_min_gap_m: float = 0.0
    handling_rate: float = 2.0
    hysteresis: float = 0.1
    c_s: float = 0.2
    border_gain: float = 2.0
    border_max: float = 2.0
    w_head: float = 0.0
    default_gaze_W: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.8])
    head: HeadGeometry = field(default_factory=HeadGeometry)


class Attention:
    """Saliency, the sorted list and the gaze point, frame by frame (module docstring).

    State vector: saliency (n), ranking (n), gaze point (3), pointed flags (n), previous
    positions (3n), speeds (n), seen flags (n).

    Object speeds are the finite differences of the memory's positions, low-pass
    filtered (first order, ``speed_cutoff_hz``), so that the system needs no more inputs
    than the memory's poses.

    Args:
        params: :class:`AttentionParams`.
        period: Frame period (s).
        n_objects: Number of objects.
    """

    def __init__(self, params: AttentionParams | None = None, period: float = 1.0 / 30.0,
                 n_objects: int = 3):
        self.params = params if params is not None else AttentionParams()
        self.period = float(period)
        self.n_objects = int(n_objects)
        if not self.period > 0.0 or self.n_objects < 1:
            raise ValueError(f"period must be > 0 and n_objects >= 1, got {period!r}, "
                             f"{n_objects!r}")
        if not self.params.decay_tau_s > 0.0:
            raise ValueError(f"decay_tau_s must be > 0, got {self.params.decay_tau_s!r}")
        self._decay = math.exp(-self.period / self.params.decay_tau_s)
        self._speed_alpha = 1.0 - math.exp(-2.0 * math.pi * self.params.speed_cutoff_hz *
                                            self.period)
        n = self.n_objects
        self._slices, self.state_size = state_slices((
            ("saliency", n), ("ranking", n), ("gaze", 3), ("pointed", n), ("prev", 3 * n),
            ("speed", n), ("seen", n)))
        self.state = self.initial_state()

    def initial_state(self) -> np.ndarray:
        s = np.zeros(self.state_size)
        s[self._slices["ranking"]] = np.arange(self.n_objects)
        s[self._slices["gaze"]] = self.params.default_gaze_W
        return s

    def saliency(self, state) -> np.ndarray:
        return np.array(state[self._slices["saliency"]])

    def ranking(self, state) -> np.ndarray:
        """Object indices, most salient first."""
        return np.array(state[self._slices["ranking"]])

    def gaze(self, state) -> np.ndarray:
        """The gaze point p_g (3, world)."""
        return np.array(state[self._slices["gaze"]])

    def pointed(self, state) -> np.ndarray:
        """1.0 for the objects pointed at in the last frame."""
        return np.array(state[self._slices["pointed"]])

    def pointed_at(self, tutor, positions) -> list[bool]:
        """Which objects the tutor points at (the shoulder--hand rays; module docstring)."""
        prm = self.params
        out = [False] * len(positions)
        head = tutor[0:3]
        if not all(math.isfinite(v) for v in head):
            return out
        h = height_from_head(head[2])
        shoulders = shoulders_from_head(head, h, prm.tutor_yaw)
        reach_min = prm.pointing_min_extension * ARM_REACH_RATIO * h
        for k, (_, sign) in enumerate(SIDES):
            hand = tutor[3 + 3 * k:6 + 3 * k]
            if not all(math.isfinite(v) for v in hand):
                continue
            sh = shoulders[sign].tolist()
            u = [hand[j] - sh[j] for j in range(3)]
            reach = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
            if reach < reach_min:
                continue
            u = [v / reach for v in u]
            for i, p in enumerate(positions):
                w = [p[j] - sh[j] for j in range(3)]
                along = w[0] * u[0] + w[1] * u[1] + w[2] * u[2]
                if not along > reach:
                    continue
                perp2 = max(0.0, w[0] ** 2 + w[1] ** 2 + w[2] ** 2 - along * along)
                gap2 = sum((p[j] - hand[j]) ** 2 for j in range(3))
                if perp2 <= prm.pointing_radius_m ** 2 and gap2 > prm.pointing_min_gap_m ** 2:
                    out[i] = True
        return out

    def update(self, state, poses, confidence, tutor, f, head_pose, w_head=None):
        """One frame; returns the new state (``state`` unchanged).

        Args:
            poses, confidence: The memory's poses (4n) and confidences (n).
            tutor: ``tutor_filtered`` (9).
            f: Hand--object correlations (2n: right hand x objects, then left).
            head_pose: ``(pan, tilt)`` of the robot's head.
            w_head: The tutor-head weight (``None``: ``params.w_head``).

        A non-finite object pose, f or head pose leaves that object's saliency to decay
        and is not used for the gaze point; the state stays finite.

        Raises:
            ValueError: inputs of the wrong size.
        """
        n, prm = self.n_objects, self.params
        P = np.asarray(poses, dtype=float).reshape(-1)
        C = np.asarray(confidence, dtype=float).reshape(-1)
        F = np.asarray(f, dtype=float).reshape(-1)
        y = np.asarray(tutor, dtype=float).reshape(-1)
        hp = np.asarray(head_pose, dtype=float).reshape(-1)
        for name, arr, size in (("memory_poses", P, 4 * n), ("confidence", C, n),
                                ("tutor_filtered", y, 9), ("f", F, 2 * n),
                                ("head_pose", hp, 2)):
            if arr.size != size:
                raise ValueError(f"{name} must have {size} entries, got {arr.size}")
        s = np.array(state, dtype=float)
        sl = self._slices
        sal = s[sl["saliency"]].tolist()
        prev = s[sl["prev"]].reshape(n, 3).tolist()
        speed = s[sl["speed"]].tolist()
        seen = s[sl["seen"]].tolist()
        rows = P.reshape(n, 4).tolist()
        positions = [r[:3] for r in rows]
        conf = [v if math.isfinite(v) else 0.0 for v in C.tolist()]
        # An object counts once the memory has seen it (confidence > 0) and its pose is finite.
        ok = [all(math.isfinite(v) for v in r) and c > 0.0 for r, c in zip(rows, conf,
                                                                          strict=True)]
        pointed = self.pointed_at(y.tolist(), [p if o else [math.nan] * 3
                                               for p, o in zip(positions, ok, strict=True)])
        Fl = [v if math.isfinite(v) else 0.0 for v in F.tolist()]
        dt = self.period
        for i in range(n):
            if ok[i]:
                if seen[i] > 0.5:
                    d = [(positions[i][k] - prev[i][k]) / dt for k in range(3)]
                    raw = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
                    speed[i] += self._speed_alpha * (raw - speed[i])
                prev[i] = list(positions[i])
                seen[i] = 1.0
            else:
                speed[i] = 0.0
            rate = prm.motion_gain * max(0.0, speed[i] - prm.motion_speed_m_s)
            rate += prm.pointing_rate if pointed[i] else 0.0
            rate += prm.handling_rate * max(0.0, 2.0 * max(Fl[i], Fl[n + i]) - 1.0)
            kept = sal[i] * self._decay
            sal[i] = kept + (1.0 - kept) * (1.0 - math.exp(-rate * dt))
        order = rank_with_hysteresis(s[sl["ranking"]], sal, prm.hysteresis)
        if np.isfinite(hp).all():
            pan, tilt = float(hp[0]), float(hp[1])
            weights = [1.0 + prm.border_gain * min(eccentricity(p, pan, tilt, prm.head),
                                                   prm.border_max) ** 2 if o else 0.0
                       for p, o in zip(positions, ok, strict=True)]
        else:
            weights = [1.0 if o else 0.0 for o in ok]
        head = y[:3].tolist()
        wh = prm.w_head if w_head is None or not math.isfinite(w_head) else float(w_head)
        pg = gaze_point([p if o else [0.0] * 3 for p, o in zip(positions, ok, strict=True)],
                        sal, conf, weights, prm.c_s,
                        head if all(math.isfinite(v) for v in head) else None, max(wh, 0.0))
        s[sl["saliency"]] = sal
        s[sl["ranking"]] = order
        if pg is not None:
            s[sl["gaze"]] = pg
        s[sl["pointed"]] = [float(v) for v in pointed]
        s[sl["prev"]] = np.asarray(prev).reshape(-1)
        s[sl["speed"]] = speed
        s[sl["seen"]] = seen
        return s

    def reset(self) -> None:
        self.state = self.initial_state()

    def step(self, poses, confidence, tutor, f, head_pose, w_head=None):
        """One frame; returns ``(saliency, ranking, gaze_point)``."""
        self.state = self.update(self.state, poses, confidence, tutor, f, head_pose, w_head)
        return self.saliency(self.state), self.ranking(self.state), self.gaze(self.state)
