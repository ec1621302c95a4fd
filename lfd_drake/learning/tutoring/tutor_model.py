"""The kinematic tutor model used as a model-based filter of the tracked hands (seed 003,
§III-A).

The model is the arm chain of the repository's human model (``models/generate.human_sdf``):
per side a shoulder with flexion, abduction and rotation, an elbow, and a wrist with flexion
and deviation, ending at the palm centre (``{side}_hand_frame``), with the segment lengths
of the Drillis & Contini ratios of the body height H (:data:`HUMAN_LENGTH_RATIOS` of the
generator), the joint limits and the joint-speed limits of the model file
(:data:`ARM_JOINTS`; a test reads them back from ``models/human/human.sdf``).

The tracker gives the 9-D task space of the paper: head, right hand, left hand (world
frame). The model's torso is placed from the tracked head: the head sphere centre is at
``0.935 H`` above the floor (chin 0.870 H plus half the head), the shoulder joints
``(0.935 - 0.818) H`` below it and ``+-0.1295 H`` to the side along the tutor's left axis
(the tutor faces ``tutor_yaw``, known from the scene). H is the mean of ``head_z / 0.935``
over the first ``height_frames`` frames with the head tracked, unless given.

Each frame, per arm, a damped least-squares IK step (``n_iterations`` of them) moves the
hand frame a fraction ``task_gain`` of the way to the tracked hand; a weak pull towards a
rest posture resolves the redundancy. The joint increments are clipped to the joint-speed
limits times the frame period, the joints to their limits: the model cannot move
unnaturally fast (the first sighting of a hand places the arm on it at once). When a hand
is not tracked (occlusion, NaN) or a sample is absurd
(beyond ``reach_margin`` times the arm's reach from the shoulder), the joints continue with
their last velocity, decaying with ``occlusion_tau_s``: the hand is interpolated by the
arm's own motion, not frozen.

Grasp axis (§III-A): when the model's hand is within ``grasp_distance_m`` of an object (gap
between the hand sphere and the object's box), two orientation rows are added to the IK
task: the hand's grasp axis (the hand frame's x axis, across the palm) is turned towards
the object's major axis (its sign chosen nearest the current axis). The model's grasp axes
are an output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lfd_drake.learning.state_layout import state_slices
from lfd_drake.learning.tutoring.objects import (
    HAND_RADIUS_M,
    OBJECTS,
    SHAPES,
    major_axis,
    sphere_boxes_nearest,
)
from lfd_drake.models.generate import HUMAN_HEIGHT_RANGE, HUMAN_LENGTH_RATIOS

__all__ = ["ARM_JOINTS", "HEAD_CENTRE_RATIO", "TutorModel", "TutorModelParams", "arm_fk",
           "height_from_head", "hold_last_valid", "shoulders_from_head"]

#: Height of the head sphere centre as a fraction of H (chin 0.870 H + (1 - 0.870) H / 2).
HEAD_CENTRE_RATIO = HUMAN_LENGTH_RATIOS["chin_height"] + \
    (1.0 - HUMAN_LENGTH_RATIOS["chin_height"]) / 2.0

#: Per arm joint: (name suffix, axis for the LEFT arm (the right arm mirrors y), lower,
#: upper, speed limit rad/s), as in ``human_sdf``. Right-arm axes: x and z components flip.
ARM_JOINTS = (
    ("shoulder_flex", (0.0, -1.0, 0.0), -1.0, 3.0, 3.0),
    ("shoulder_abd", (1.0, 0.0, 0.0), -0.5, 2.8, 3.0),
    ("shoulder_rot", (0.0, 0.0, -1.0), -1.0, 1.4, 3.0),
    ("elbow", (0.0, -1.0, 0.0), 0.0, 2.5, 3.0),
    ("wrist_flex", (-1.0, 0.0, 0.0), -1.2, 1.4, 4.0),
    ("wrist_dev", (0.0, -1.0, 0.0), -0.6, 0.35, 4.0),
)
_LOWER = np.array([j[2] for j in ARM_JOINTS])
_UPPER = np.array([j[3] for j in ARM_JOINTS])
_SPEED = np.array([j[4] for j in ARM_JOINTS])
#: Sides in the order of the tracker's layout (right hand first) and their sign s (+1 left).
SIDES = (("right", -1.0), ("left", 1.0))


def _joint_axes(s: float) -> tuple[tuple[int, float], ...]:
    """(local axis index, sign) per joint; the right arm (s = -1) flips the x and z axes."""
    out = []
    for j in ARM_JOINTS:
        k = int(np.flatnonzero(j[1])[0])
        sign = j[1][k] * (s if k in (0, 2) else 1.0)
        out.append((k, sign))
    return tuple(out)


_AXES = {s: _joint_axes(s) for _, s in SIDES}
#: Index pairs of the two columns an elementary rotation about axis k mixes.
_PAIRS = {0: (1, 2), 1: (2, 0), 2: (0, 1)}


def arm_fk(q, side_sign: float, height_m: float, shoulder_W, R_WT):
    """Forward kinematics of one arm.

    Args:
        q: The six joint angles (flex, abd, rot, elbow, wrist flex, wrist dev).
        side_sign: +1 for the left arm, -1 for the right.
        height_m: Body height H.
        shoulder_W: Shoulder joint centre in the world.
        R_WT: Orientation of the torso in the world (3, 3).

    Returns:
        ``(p_hand, R_hand, axes (6, 3), J (3, 6))``: palm centre and hand orientation in
        the world, each joint's world axis and the position Jacobian of the palm centre.
    """
    r = HUMAN_LENGTH_RATIOS
    offsets = (0.0, 0.0, 0.0, r["upper_arm"] * height_m, r["forearm"] * height_m, 0.0)
    # Plain floats: for 3-vectors they are several times faster than numpy calls.
    Rw = R_WT.tolist() if isinstance(R_WT, np.ndarray) else R_WT
    cols = [[Rw[0][j], Rw[1][j], Rw[2][j]] for j in range(3)]
    px, py, pz = (float(v) for v in shoulder_W)
    origins, axes = [], []
    for i, (k, sign) in enumerate(_AXES[side_sign]):
        off = offsets[i]
        if off:
            z = cols[2]
            px, py, pz = px - off * z[0], py - off * z[1], pz - off * z[2]
        origins.append((px, py, pz))
        ck = cols[k]
        axes.append((sign * ck[0], sign * ck[1], sign * ck[2]))
        # R <- R Rot(sign e_k, q_i): columns a, b of the pair turn about column k.
        ia, ib = _PAIRS[k]
        c, sn = math.cos(q[i]), sign * math.sin(q[i])
        ca, cb = cols[ia], cols[ib]
        cols[ia] = [c * ca[0] + sn * cb[0], c * ca[1] + sn * cb[1], c * ca[2] + sn * cb[2]]
        cols[ib] = [c * cb[0] - sn * ca[0], c * cb[1] - sn * ca[1], c * cb[2] - sn * ca[2]]
    half = 0.5 * r["hand"] * height_m
    z = cols[2]
    hx, hy, hz = px - half * z[0], py - half * z[1], pz - half * z[2]
    # Position Jacobian: column i = axis_i x (p_hand - origin_i).
    jac = [[], [], []]
    for (ax, ay, az), (ox, oy, oz) in zip(axes, origins, strict=True):
        dx, dy, dz = hx - ox, hy - oy, hz - oz
        jac[0].append(ay * dz - az * dy)
        jac[1].append(az * dx - ax * dz)
        jac[2].append(ax * dy - ay * dx)
    return np.array([hx, hy, hz]), np.array(cols).T, np.array(axes), np.array(jac)


def shoulders_from_head(head_W, height_m: float, tutor_yaw: float) -> dict[float, np.ndarray]:
    """Shoulder joint centres of the human model (side sign, +1 left -> (3,)) from its head
    centre, body height and facing yaw: ``(0.935 - 0.818) H`` below the head, ``0.1295 H``
    to each side."""
    r = HUMAN_LENGTH_RATIOS
    drop = (HEAD_CENTRE_RATIO - r["shoulder_height"]) * height_m
    half = 0.5 * r["shoulder_width"] * height_m
    c, s = math.cos(tutor_yaw), math.sin(tutor_yaw)
    h = np.asarray(head_W, dtype=float)
    return {sg: h + np.array([-s * sg * half, c * sg * half, -drop]) for _, sg in SIDES}


def height_from_head(head_z: float) -> float:
    """Body height H from the head centre's height (``0.935 H``), within the model's range."""
    lo, hi = HUMAN_HEIGHT_RANGE
    return min(max(head_z / HEAD_CENTRE_RATIO, lo), hi)


def hold_last_valid(samples) -> np.ndarray:
    """A zero-order hold over NaN rows of ``(T, d)`` samples (the unfiltered baseline);
    rows before the first valid one stay NaN."""
    x = np.array(samples, dtype=float)
    last = None
    for t in range(x.shape[0]):
        if np.isfinite(x[t]).all():
            last = x[t].copy()
        elif last is not None:
            x[t] = last
    return x


@dataclass
class TutorModelParams:
    """Constants of the tutor model (chosen a priori; see the module docstring).

    ``tutor_yaw`` is the direction the tutor faces (the human model's ``base_yaw``);
    ``height_m`` None estimates H from the tracked head; ``default_head_W`` is the head
    estimate before the head was ever tracked (outputs stay finite).
    """

    tutor_yaw: float = 0.0
    height_m: float | None = None
    height_frames: int = 30
    task_gain: float = 0.5
    n_iterations: int = 1
    damping: float = 0.05
    rest_weight: float = 0.1
    rest_posture: list[float] = field(default_factory=lambda: [0.3, 0.1, 0.0, 0.6, 0.0, 0.0])
    occlusion_tau_s: float = 0.3
    reach_margin: float = 1.3
    grasp_distance_m: float = 0.05
    grasp_gain: float = 0.5
    grasp_weight: float = 0.05
    min_elbow_rad: float = 0.2
    head_gain: float = 0.5
    default_head_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.64])


class TutorModel:
    """The tutor's arm chain as a model-based filter (see the module docstring).

    Args:
        params: :class:`TutorModelParams`.
        period: Frame period (s).
        n_objects: Objects in the memory's pose vector (shapes from ``SHAPES[OBJECTS[i]]``).

    State vector: ``q`` (12: right arm, left arm), ``qdot`` (12), head (3), head seen,
    height sum, head count, fault, hands (6), grasp axes (6).
    """

    _NAMES = (("q", 12), ("qdot", 12), ("head", 3), ("head_seen", 1), ("hsum", 1),
              ("hcount", 1), ("fault", 1), ("hands", 6), ("axes", 6), ("hand_seen", 2))

    def __init__(self, params: TutorModelParams | None = None, period: float = 1.0 / 30.0,
                 n_objects: int = len(OBJECTS)):
        self.params = params if params is not None else TutorModelParams()
        self.period = float(period)
        self.n_objects = int(n_objects)
        if not self.period > 0.0:
            raise ValueError(f"period must be > 0, got {period!r}")
        if len(self.params.rest_posture) != 6:
            raise ValueError(f"rest_posture must have 6 joint angles, got "
                             f"{len(self.params.rest_posture)}")
        h = self.params.height_m
        lo, hi = HUMAN_HEIGHT_RANGE
        if h is not None and not lo <= h <= hi:
            raise ValueError(f"height_m must be in [{lo}, {hi}] m or None, got {h!r}")
        if self.n_objects > len(OBJECTS):
            raise ValueError(f"n_objects must be <= {len(OBJECTS)} (the known objects "
                             f"{OBJECTS}), got {n_objects!r}")
        self._half = np.array([SHAPES[OBJECTS[i]].half_extents for i in range(self.n_objects)])
        # The elbow stays min_elbow_rad away from the straight arm: at full extension the
        # hand cannot be pulled closer by a first-order (Jacobian) step, the IK would stick.
        self._lower = _LOWER.copy()
        self._lower[3] = max(_LOWER[3], float(self.params.min_elbow_rad))
        c, s = np.cos(self.params.tutor_yaw), np.sin(self.params.tutor_yaw)
        self._R_WT = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._R_WT_rows = self._R_WT.tolist()
        self._slices, self.state_size = state_slices(self._NAMES)
        self.state = self.initial_state()

    # ------------------------------------------------------------------ geometry
    def height(self, state) -> float:
        """The body height H in use (given, or estimated from the head; 1.75 m before)."""
        if self.params.height_m is not None:
            return float(self.params.height_m)
        cnt = state[self._slices["hcount"]][0]
        lo, hi = HUMAN_HEIGHT_RANGE
        return float(np.clip(state[self._slices["hsum"]][0] / cnt, lo, hi)) if cnt else 1.75

    def shoulders(self, head_W, height_m: float) -> dict[float, np.ndarray]:
        """Shoulder joint centres (side sign -> (3,)) from the head centre."""
        return shoulders_from_head(head_W, height_m, self.params.tutor_yaw)

    def arm_reach(self, height_m: float) -> float:
        r = HUMAN_LENGTH_RATIOS
        return (r["upper_arm"] + r["forearm"] + 0.5 * r["hand"]) * height_m

    # ------------------------------------------------------------------ state vector
    def initial_state(self) -> np.ndarray:
        s = np.zeros(self.state_size)
        rest = np.asarray(self.params.rest_posture, dtype=float)
        s[self._slices["q"]] = np.tile(rest, 2)
        s[self._slices["head"]] = self.params.default_head_W
        self._write_outputs(s)
        return s

    def view(self, state, name: str) -> np.ndarray:
        return state[self._slices[name]]

    def filtered(self, state) -> np.ndarray:
        """``tutor_filtered`` (9): head, right hand, left hand."""
        return np.concatenate([state[self._slices["head"]], state[self._slices["hands"]]])

    def grasp_axes(self, state) -> np.ndarray:
        """The model's grasp axes (6): right hand x axis, then left."""
        return np.array(state[self._slices["axes"]])

    def fault(self, state) -> float:
        return float(state[self._slices["fault"]][0])

    def _write_outputs(self, s) -> None:
        h = self.height(s)
        sh = self.shoulders(s[self._slices["head"]], h)
        q = s[self._slices["q"]].reshape(2, 6)
        hands, axes = np.empty((2, 3)), np.empty((2, 3))
        for k, (_, sign) in enumerate(SIDES):
            p, R, _, _ = arm_fk(q[k], sign, h, sh[sign], self._R_WT_rows)
            hands[k], axes[k] = p, R[:, 0]
        s[self._slices["hands"]] = hands.reshape(-1)
        s[self._slices["axes"]] = axes.reshape(-1)

    # ------------------------------------------------------------------ the update
    def _grasp_target(self, p_hand, axis, objects):
        poses = objects.reshape(self.n_objects, 4)
        _, _, d = sphere_boxes_nearest(p_hand, HAND_RADIUS_M, poses, self._half)
        d = np.where(np.isfinite(d), d, np.inf)
        i = int(np.argmin(d))
        if not d[i] <= self.params.grasp_distance_m:
            return None
        target = major_axis(poses[i, 3], self._half[i])
        return -target if target @ axis < 0.0 else target

    def _ik(self, q, sign, h, shoulder, p_target, objects, converge: bool = False):
        """Damped least-squares steps of one arm towards ``p_target``.

        ``dq = J# e + (I - J# J) rest_weight (q_rest - q)`` with the damped pseudo-inverse
        ``J# = J^T (J J^T + damping^2 I)^-1`` and ``e = task_gain (p_target - p)``: the pull
        to the rest posture acts in the task's null space only. With a grasp-axis target,
        three more task rows ``grasp_weight (omega(dq) = grasp_gain a x a_t)`` (the angular
        rows of the joint axes) turn the grasp axis ``a`` towards ``a_t``.
        """
        prm = self.params
        rest = np.asarray(prm.rest_posture, dtype=float)
        lam2 = prm.damping**2
        dq_max = np.full(6, np.inf) if converge else _SPEED * self.period
        q0 = q.copy()
        p_goal = p_target if converge else None
        a_t = None
        for it in range(50 if converge else max(1, int(prm.n_iterations))):
            p, R, axes, J = arm_fk(q, sign, h, shoulder, self._R_WT_rows)
            if p_goal is None:
                p_goal = p + prm.task_gain * (p_target - p)
            err = p_goal - p
            if objects is not None:
                if it == 0:
                    a_t = self._grasp_target(p, R[:, 0], objects)
                elif a_t is not None and a_t @ R[:, 0] < 0.0:
                    a_t = -a_t
                if a_t is not None:
                    a = R[:, 0]
                    w = prm.grasp_weight
                    rot = prm.grasp_gain * np.array([a[1] * a_t[2] - a[2] * a_t[1],
                                                     a[2] * a_t[0] - a[0] * a_t[2],
                                                     a[0] * a_t[1] - a[1] * a_t[0]])
                    J = np.vstack([J, w * axes.T])
                    err = np.concatenate([err, w * rot])
            null = prm.rest_weight * (rest - q)
            free = np.ones(6)
            for _ in range(2):   # joints driven into a limit leave the task (re-solved once)
                Jf = J * free
                Jpinv = np.linalg.solve(Jf @ Jf.T + lam2 * np.eye(J.shape[0]), Jf).T
                dq = Jpinv @ (err - Jf @ (null * free)) + null * free
                q_new = q + dq
                blocked = ((q_new < self._lower) & (dq < 0.0)) | ((q_new > _UPPER) & (dq > 0.0))
                if not blocked.any():
                    break
                free = free * ~blocked
            q = np.clip(q0 + np.clip(q + dq - q0, -dq_max, dq_max), self._lower, _UPPER)
        return q

    def update(self, state, tutor, objects=None) -> np.ndarray:
        """One frame: the new state (``state`` unchanged).

        Args:
            state: Current state vector.
            tutor: ``(9,)`` tracked head, right hand, left hand (NaN where not tracked), or
                ``None`` (nothing tracked).
            objects: The memory's poses ``(4n,)`` for the grasp axis, or ``None``.

        Raises:
            ValueError: a frame of the wrong size.
        """
        prm = self.params
        s = np.array(state, dtype=float)
        sl = self._slices
        if tutor is None:
            y = np.full(9, np.nan)
        else:
            y = np.asarray(tutor, dtype=float).reshape(-1)
            if y.size != 9:
                raise ValueError(f"tutor must have 9 entries (head, right hand, left hand "
                                 f"xyz), got {y.size}")
        fault = False
        if objects is not None:
            objects = np.asarray(objects, dtype=float).reshape(-1)
            if objects.size != 4 * self.n_objects:
                raise ValueError(f"memory_poses must have {4 * self.n_objects} entries, got "
                                 f"{objects.size}")
            rows = objects.reshape(-1, 4)
            # NaN marks an object the memory has not seen (not a fault); inf or a pose
            # beyond 5 m / a yaw beyond 2π is a fault, and that frame's grasp axes use no
            # object.
            if np.isinf(rows).any() or np.nanmax(np.abs(rows[:, :3]), initial=0.0) > 5.0 \
                    or np.nanmax(np.abs(rows[:, 3]), initial=0.0) > 2 * np.pi:
                fault, objects = True, None
        head = y[:3]
        if np.isfinite(head).all() and abs(head[2]) < 5.0:
            if s[sl["head_seen"]][0] < 0.5:
                s[sl["head"]] = head
            else:
                s[sl["head"]] += prm.head_gain * (head - s[sl["head"]])
            s[sl["head_seen"]] = 1.0
            if prm.height_m is None and s[sl["hcount"]][0] < prm.height_frames:
                s[sl["hsum"]] += head[2] / HEAD_CENTRE_RATIO
                s[sl["hcount"]] += 1.0
        elif not np.isnan(head).all():
            fault = True
        h = self.height(s)
        sh = self.shoulders(s[sl["head"]], h)
        reach = prm.reach_margin * self.arm_reach(h)
        q = s[sl["q"]].reshape(2, 6)
        qdot = s[sl["qdot"]].reshape(2, 6)
        decay = np.exp(-self.period / prm.occlusion_tau_s)
        for k, (_, sign) in enumerate(SIDES):
            target = y[3 + 3 * k:6 + 3 * k]
            ok = bool(np.isfinite(target).all()) and \
                float(np.linalg.norm(target - sh[sign])) <= reach
            if not ok and not np.isnan(target).all():
                fault = True
            if ok and s[sl["hand_seen"].start + k] < 0.5:
                # The first sighting: the model is placed on it (IK to convergence, no speed
                # limit), not walked there from the rest posture at the joints' speed limits.
                q_new = self._ik(q[k], sign, h, sh[sign], target, None, converge=True)
                qdot[k] = 0.0
                s[sl["hand_seen"].start + k] = 1.0
            elif ok:
                q_new = self._ik(q[k], sign, h, sh[sign], target, objects)
                qdot[k] = (q_new - q[k]) / self.period
            else:
                qdot[k] *= decay
                q_new = np.clip(q[k] + qdot[k] * self.period, self._lower, _UPPER)
            q[k] = q_new
        s[sl["q"]] = q.reshape(-1)
        s[sl["qdot"]] = qdot.reshape(-1)
        s[sl["fault"]] = float(fault)
        self._write_outputs(s)
        return s

    # ------------------------------------------------------------------ step API
    def reset(self) -> None:
        self.state = self.initial_state()

    def step(self, tutor, objects=None) -> np.ndarray:
        """Absorb one frame (``None``: nothing tracked); returns ``tutor_filtered`` (9)."""
        self.state = self.update(self.state, tutor, objects)
        return self.filtered(self.state)
