"""Simulated performers of the baggage-handling task (Table I: take, scan, give, wave).

:class:`TaskScript` / :func:`demonstration_script` / :func:`participant_script` are the
choreography of the task as minimum-jerk joint trajectories between key poses
(:class:`KeyPoseTrajectory`), with per-performer speed, amplitude and jitter
(:class:`Performer`); the partner (a human teacher or Baxter) responds to the user.

Baxter's moves respect the robot's joint velocity limits: every Baxter segment lasts at least
:func:`min_move_time` for the limits of the model (:data:`BAXTER_VELOCITY_LIMITS`, read from
the model generator) at :data:`BAXTER_SPEED_MARGIN` of them, so a scripted duration shorter
than that is stretched (time scaling; the poses are kept).

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lfd_drake.models.generate import BAXTER_ARM
from lfd_drake.partners.trajectories import min_jerk_scaling

__all__ = ["ARM_REST", "BAXTER_MIRROR", "BAXTER_REST", "BAXTER_SCAN_SWEEP",
           "BAXTER_SPEED_MARGIN", "BAXTER_VELOCITY_LIMITS", "BAXTER_WAVE_HALF_CYCLE_S",
           "KeyPoseTrajectory", "MIN_JERK_PEAK", "Performer", "TaskScript",
           "demonstration_script", "min_move_time", "participant_script"]

#: Peak of the minimum-jerk velocity profile: ``max |xd| = 15/8 |x1 - x0| / T``.
MIN_JERK_PEAK = 15.0 / 8.0


class KeyPoseTrajectory:
    """Minimum-jerk segments between key poses (zero velocity and acceleration at each).

    Args:
        times: ``(K,)`` increasing knot times.
        poses: ``(K, D)`` poses at the knots (held before the first and after the last).
    """

    def __init__(self, times, poses):
        self.times = np.asarray(times, dtype=float)
        self.poses = np.asarray(poses, dtype=float)
        if self.times.ndim != 1 or self.poses.ndim != 2 or len(self.times) != len(self.poses):
            raise ValueError(f"times (K,) and poses (K, D) expected, got {self.times.shape} "
                             f"and {self.poses.shape}")
        if np.any(np.diff(self.times) < 0):
            raise ValueError("times must be non-decreasing")

    def value(self, t: float) -> np.ndarray:
        i = int(np.searchsorted(self.times, t, side="right"))
        if i == 0:
            return self.poses[0].copy()
        if i >= len(self.times):
            return self.poses[-1].copy()
        t0, t1 = self.times[i - 1], self.times[i]
        s = 1.0 if t1 <= t0 else float(min_jerk_scaling((t - t0) / (t1 - t0))[0])
        return self.poses[i - 1] + s * (self.poses[i] - self.poses[i - 1])

    def velocity(self, t: float) -> np.ndarray:
        """Time derivative of :meth:`value` (zero at the knots and outside them)."""
        i = int(np.searchsorted(self.times, t, side="right"))
        if i == 0 or i >= len(self.times) or self.times[i] <= self.times[i - 1]:
            return np.zeros(self.poses.shape[1])
        t0, t1 = self.times[i - 1], self.times[i]
        ds = float(min_jerk_scaling((t - t0) / (t1 - t0))[1])
        return ds / (t1 - t0) * (self.poses[i] - self.poses[i - 1])


def min_move_time(q0, q1, v_max, margin: float = 1.0) -> float:
    """Shortest duration of a minimum-jerk move ``q0 -> q1`` whose peak joint speeds stay
    within ``margin * v_max`` (per joint)."""
    dq = np.abs(np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float))
    return float(np.max(MIN_JERK_PEAK * dq / (margin * np.asarray(v_max, dtype=float))))


class _Timeline:
    """Builds a KeyPoseTrajectory by appending (move-to, hold) steps; with ``v_max`` (per
    joint) every move lasts at least :func:`min_move_time` at ``margin`` of it."""

    def __init__(self, pose, v_max=None, margin: float = 1.0):
        self.t = [0.0]
        self.q = [np.asarray(pose, dtype=float)]
        self.v_max = None if v_max is None else np.asarray(v_max, dtype=float)
        self.margin = margin

    @property
    def now(self) -> float:
        return self.t[-1]

    @property
    def pose(self) -> np.ndarray:
        return self.q[-1]

    def move(self, pose, duration: float):
        pose = np.asarray(pose, dtype=float)
        if self.v_max is not None:
            duration = max(duration, min_move_time(self.pose, pose, self.v_max, self.margin))
        self.t.append(self.t[-1] + max(duration, 1e-3))
        self.q.append(pose)

    def hold_until(self, t: float):
        if t > self.now:
            self.move(self.pose, t - self.now)

    def build(self) -> KeyPoseTrajectory:
        return KeyPoseTrajectory(self.t, np.stack(self.q))


# Key poses of one human arm: (shoulder_flex, shoulder_abd, shoulder_rot, elbow, wrist_flex,
# wrist_dev).
ARM_REST = np.array([0.10, 0.08, 0.0, 0.30, 0.0, 0.0])
ARM_REACH = np.array([1.15, 0.05, 0.15, 0.35, 0.0, 0.0])  # hand the bag over
ARM_REACH_TAKE = np.array([1.05, 0.12, 0.10, 0.45, 0.0, 0.0])  # reach to take it
ARM_WAVE_A = np.array([0.35, 1.25, 0.0, 1.25, 0.0, 0.0])
ARM_WAVE_B = np.array([0.35, 1.25, -0.45, 1.95, 0.0, 0.0])
ARM_SCAN_HOLD = np.array([0.85, 0.10, 0.30, 1.30, 0.0, 0.0])
ARM_SCAN_A = np.array([0.80, 0.25, 0.55, 1.40, 0.0, 0.0])
ARM_SCAN_B = np.array([0.80, 0.00, -0.10, 1.20, 0.0, 0.0])
# Baxter right arm (s0, s1, e0, e1, w0, w1, w2); the left arm mirrors s0, e0, w0, w2.
# Grasp frame (right_gripper_frame, the published endpoint hand + 0.1577 m) positions with
# Baxter's torso base at (0, 0, 0.93) facing +x: rest/hold (0.12, -0.29, 0.95), reach
# (0.62, -0.05, 1.00), scan (0.35, -0.25, 1.19) -- solved by inverse kinematics for these
# points with the hand's orientation kept within 2 degrees of the earlier poses.
BAXTER_REST = np.array([0.272, -0.449, 0.0, 1.952, 0.0, 1.365, 0.0])
BAXTER_REACH = np.array([1.14, -0.965, 0.0, 1.528, 0.0, 1.135, 0.0])
BAXTER_SCAN = np.array([0.808, -1.068, 0.0, 1.646, 0.0, 1.986, 0.0])
#: Baxter's wave (left arm raised, mirrored): elbow and wrist swing together.
BAXTER_WAVE_A = np.array([0.3, -1.0, 0.0, 1.35, 0.0, -0.3, 0.0])
BAXTER_WAVE_B = np.array([0.3, -1.0, 0.0, 1.75, 0.0, -0.9, 0.0])
#: Sign flips from a right-arm pose to the mirrored left-arm pose.
BAXTER_MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
#: Velocity limits (rad/s) of the 14 Baxter arm joints of a partner trajectory (right arm
#: s0..w2, then left arm), from the model generator (the published 1.5 / 4.0 rad/s).
BAXTER_VELOCITY_LIMITS = np.tile([row[5] for row in BAXTER_ARM], 2)
#: Fraction of the velocity limits Baxter's scripted moves use at most.
BAXTER_SPEED_MARGIN = 0.9
#: Baxter's scan sweep (s0 +- this, rad) and wave half-cycle (s, at partner speed 1).
BAXTER_SCAN_SWEEP = 0.25
BAXTER_WAVE_HALF_CYCLE_S = 0.6


@dataclass
class Performer:
    """How one person performs the task.

    Attributes:
        height_m: Body height.
        speed: Time scale (> 1 is faster).
        amplitude: Scale of every excursion from the rest pose.
        jitter_rad: Standard deviation of the per-key-pose joint offsets.
        lag_s: Reaction time of a responding partner.
        wave_cycles: Number of wave oscillations.
    """

    height_m: float = 1.75
    speed: float = 1.0
    amplitude: float = 1.0
    jitter_rad: float = 0.05
    lag_s: float = 0.4
    wave_cycles: int = 3


@dataclass
class TaskScript:
    """One performance of the task.

    Attributes:
        user: Trajectory of the user's 12 arm joints (left arm, then right arm).
        partner: Trajectory of the partner's arm joints (12 for a human, 14 for Baxter:
            right arm then left arm).
        partner_kind: ``"human"`` or ``"baxter"``.
        holder: ``[(t_start, "user" | "partner")]`` who holds the bag from ``t_start`` on.
        behaviours: ``[(name, t_start, t_end)]`` ground-truth intervals of the user's part
            (for ``scan``: the partner's).
        duration_s: End of the script.
    """

    user: KeyPoseTrajectory
    partner: KeyPoseTrajectory
    partner_kind: str
    holder: list[tuple[float, str]]
    behaviours: list[tuple[str, float, float]]
    duration_s: float
    user_performer: Performer = field(default_factory=Performer)

    def holder_at(self, t: float) -> str:
        who = self.holder[0][1]
        for t0, h in self.holder:
            if t >= t0:
                who = h
        return who

    def handover_at(self, t: float, blend_s: float = 0.3) -> tuple[str, str, float]:
        """``(previous holder, holder, s)``: the bag moves from one hand to the other over
        ``blend_s`` seconds after each hand-over (minimum-jerk ``s`` from 0 to 1)."""
        prev, who, t_swap = self.holder[0][1], self.holder[0][1], -np.inf
        for t0, h in self.holder:
            if t >= t0:
                prev, who, t_swap = who, h, t0
        return prev, who, float(min_jerk_scaling((t - t_swap) / blend_s)[0])


def _vary(pose, rest, perf: Performer, rng) -> np.ndarray:
    out = rest + perf.amplitude * (pose - rest)
    return out + rng.normal(0.0, perf.jitter_rad, size=out.shape) * (pose != rest)


def _script(user_perf: Performer, partner_perf: Performer, partner_kind: str, rng,
            rest_s: float = 1.5) -> TaskScript:
    """The four behaviours of Table I, the partner responding to the user."""
    su, sp = user_perf.speed, partner_perf.speed
    human_partner = partner_kind == "human"
    p_rest_arm = ARM_REST if human_partner else BAXTER_REST
    u_rest = np.concatenate([ARM_REST, ARM_REST])
    u_rest = u_rest + rng.normal(0, 0.03, 12) * (u_rest != 0)
    p_rest = np.concatenate([p_rest_arm, p_rest_arm if human_partner
                             else p_rest_arm * BAXTER_MIRROR])
    u = _Timeline(u_rest)
    p = (_Timeline(p_rest) if human_partner
         else _Timeline(p_rest, BAXTER_VELOCITY_LIMITS, BAXTER_SPEED_MARGIN))
    holder = [(0.0, "user")]
    behaviours = []

    def user_arm(right=None, left=None):
        q = u_rest.copy()
        if left is not None:
            q[:6] = _vary(left, ARM_REST, user_perf, rng)
        if right is not None:
            q[6:] = _vary(right, ARM_REST, user_perf, rng)
        return q

    def partner_arm(right=None, left=None):
        q = p_rest.copy()
        n = len(p_rest_arm)
        rest = p_rest_arm
        if right is not None:
            q[n:] = _vary(right, rest, partner_perf, rng) if human_partner else right
        if left is not None:
            q[:n] = _vary(left, rest, partner_perf, rng) if human_partner else left
        return q

    # The human partner faces the user, so its right arm is opposite the user's right arm;
    # it uses its left arm for the handovers. Baxter uses its right arm (index 0..6).
    def p_hand(pose_h, pose_b):
        if human_partner:
            return partner_arm(left=pose_h)
        q = p_rest.copy()
        q[:7] = pose_b
        return q

    def handover(name, user_pose, partner_pose, lag_s, new_holder):
        """Both reach (user's right arm), the bag changes hands, both return and rest."""
        t0 = u.now
        u.move(user_arm(right=user_pose), 1.2 / su)
        p.hold_until(t0 + lag_s)
        p.move(p_hand(partner_pose, BAXTER_REACH), 1.1 / sp)
        t_swap = max(u.now, p.now) + 0.3
        holder.append((t_swap, new_holder))
        u.hold_until(t_swap + 0.15)
        p.hold_until(t_swap + 0.1)
        u.move(u_rest, 1.1 / su)
        p.move(p_rest, 1.1 / sp)
        behaviours.append((name, t0, u.now))
        t = max(u.now, p.now) + rest_s * 0.8
        u.hold_until(t)
        p.hold_until(t)

    u.move(u_rest, rest_s)
    p.move(p_rest, rest_s)
    # 1. take: the user hands the bag over, the partner takes it.
    handover("take", ARM_REACH, ARM_REACH_TAKE, partner_perf.lag_s, "partner")
    # 2. scan: the user waits, the partner scans the tag on its own.
    t0 = p.now
    if human_partner:
        p.move(partner_arm(left=ARM_SCAN_HOLD, right=ARM_SCAN_A), 1.0 / sp)
        for i in range(3):
            p.move(partner_arm(left=ARM_SCAN_HOLD, right=ARM_SCAN_B if i % 2 == 0
                               else ARM_SCAN_A), 0.5 / sp)
    else:
        scan = p_rest.copy()
        scan[:7] = BAXTER_SCAN
        p.move(scan, 1.0 / sp)
        for i in range(3):
            q = scan.copy()
            q[0] += BAXTER_SCAN_SWEEP if i % 2 == 0 else -BAXTER_SCAN_SWEEP
            p.move(q, 0.5 / sp)
    p.move(p_rest, 1.0 / sp)
    behaviours.append(("scan", t0, p.now))
    u.hold_until(p.now)
    t = p.now + rest_s * 0.8
    u.hold_until(t)
    p.hold_until(t)
    # 3. give: the partner hands the bag back, the user takes it.
    handover("give", ARM_REACH_TAKE, ARM_REACH, partner_perf.lag_s * 0.5, "user")
    # 4. wave: the user waves (left arm, the bag is in the right hand), the partner waves back.
    t0 = u.now
    wa, wb = user_arm(left=ARM_WAVE_A), user_arm(left=ARM_WAVE_B)
    u.move(wa, 0.8 / su)
    for i in range(user_perf.wave_cycles * 2):
        u.move(wb if i % 2 == 0 else wa, 0.4 / su)
    u.move(u_rest, 0.8 / su)
    p.hold_until(t0 + partner_perf.lag_s)
    if human_partner:
        pa, pb = partner_arm(right=ARM_WAVE_A), partner_arm(right=ARM_WAVE_B)
    else:
        pa, pb = p_rest.copy(), p_rest.copy()
        pa[7:], pb[7:] = BAXTER_WAVE_A * BAXTER_MIRROR, BAXTER_WAVE_B * BAXTER_MIRROR
    half = 0.4 if human_partner else BAXTER_WAVE_HALF_CYCLE_S
    p.move(pa, 0.8 / sp)
    for i in range(partner_perf.wave_cycles * 2):
        p.move(pb if i % 2 == 0 else pa, half / sp)
    p.move(p_rest, 0.8 / sp)
    behaviours.append(("wave", t0, u.now))
    end = max(u.now, p.now) + rest_s
    u.hold_until(end)
    p.hold_until(end)
    return TaskScript(u.build(), p.build(), partner_kind, holder, behaviours, end, user_perf)


def demonstration_script(rng, user: Performer | None = None,
                         partner: Performer | None = None) -> TaskScript:
    """The single two-teacher demonstration (both teachers human)."""
    return _script(user or Performer(1.75), partner or Performer(1.80), "human", rng)


def participant_script(rng, participant: Performer) -> TaskScript:
    """A participant performing the task with Baxter as the (scripted) partner."""
    return _script(participant, Performer(speed=1.0, amplitude=1.0, jitter_rad=0.0,
                                          lag_s=0.5), "baxter", rng)
