"""Pure gait geometry of the NAO-like biped: footsteps, ZMP knots, swing feet, leg IK;
and the walking station's parameter dataclasses (:class:`GaitParams`, :class:`SensorNoise`),
importable without pydrake (scenario configurations nest them).

numpy only (no pydrake), so every formula is tested by hand; the LeafSystem
:class:`~lfd_drake.systems.controllers.walking.WalkingController` calls these functions and
:class:`pydrake.planning.ZmpPlanner` for the centre-of-mass plan.

Conventions: a planar pose is ``[x, y, yaw]`` in the world; a foot's pose is that of its
ankle projected on the ground (the sole frame). ``foot`` index 0 is the left foot, 1 the
right foot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lfd_drake.models.gen_nao_like import (
    ARM_JOINTS,
    FOOT_HEIGHT,
    FSR_X,
    HIP_OFFSET_Y,
    JOINT_NAMES,
    LEG_JOINTS,
    THIGH,
    TIBIA,
)
from lfd_drake.partners.trajectories import min_jerk_scalar

#: Lateral sign of each foot (left +y, right -y).
FOOT_SIGN = (1.0, -1.0)
#: Support-polygon centre of a foot in its sole frame (between the FSR rows).
SUPPORT_CENTRE_X = 0.5 * (FSR_X[0] + FSR_X[1])


@dataclass
class GaitParams:
    """Gait timing and geometry (SI units).

    Attributes:
        step_time: Duration of one step (double support + single support), s.
        double_support: Double-support part of a step, s.
        step_height: Swing-foot apex above the ground, m.
        foot_separation: Lateral distance between the sole centres, m.
        walk_height: Hip-midpoint height above the ground when fully standing (behaviour
            ``stand_up`` = 1), m.
        crouch_height: Hip-midpoint height in the crouch (``stand_up`` = 0), m.
        height_rate: Slew limit of the hip height, m/s.
        max_forward, max_backward, max_lateral, max_turn: Behaviour limits (m/s, rad/s);
            ``max_backward`` is a positive number.
        horizon_steps: Footsteps previewed by each ZMP plan (then a stop).
        zmp_weight_r: ZmpPlanner control weight R (times the identity).
        control_period: Period of the controller's update, s.
        arm_posture: Shoulder pitch, |shoulder roll|, elbow of both arms (hands held
            forward for the partner), rad.
    """

    step_time: float = 0.5
    double_support: float = 0.15
    step_height: float = 0.018
    foot_separation: float = 2 * HIP_OFFSET_Y
    walk_height: float = 0.225
    crouch_height: float = 0.175
    height_rate: float = 0.08
    max_forward: float = 0.10
    max_backward: float = 0.06
    max_lateral: float = 0.04
    max_turn: float = 0.3
    horizon_steps: int = 6
    zmp_weight_r: float = 1e-4
    control_period: float = 0.005
    arm_posture: list[float] = field(default_factory=lambda: [-0.9, 0.15, -0.7])

    def clip_behaviour(self, b) -> np.ndarray:
        """Behaviour ``[forward, lateral, turn, stand_up]`` clipped to the limits."""
        b = np.asarray(b, float)
        return np.array([
            min(max(b[0], -self.max_backward), self.max_forward),
            min(max(b[1], -self.max_lateral), self.max_lateral),
            min(max(b[2], -self.max_turn), self.max_turn),
            min(max(b[3], 0.0), 1.0)])

    def hip_height(self, stand_up: float) -> float:
        """Hip height for a ``stand_up`` fraction in [0, 1]."""
        s = min(max(float(stand_up), 0.0), 1.0)
        return self.crouch_height + s * (self.walk_height - self.crouch_height)


@dataclass
class SensorNoise:
    """Sensor model of the walking station (standard deviations; dropout probability per
    sample and dropout length in samples; ``accel_bias`` None: (0.02, -0.015, 0.03) m/s²)."""

    encoder_std: float = 5e-4
    accel_std: float = 0.05
    accel_bias: list[float] | None = None
    pressure_std: float = 0.1
    dropout_prob: float = 0.0
    dropout_len: int = 5


def compose(pose, delta) -> np.ndarray:
    """Planar pose ``pose ⊕ delta`` (``delta`` expressed in ``pose``'s frame)."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return np.array([x + c * delta[0] - s * delta[1], y + s * delta[0] + c * delta[1],
                     th + delta[2]])


def foot_from_frame(frame, foot: int, separation: float) -> np.ndarray:
    """Sole pose of ``foot`` for a walking frame (the midpoint between the feet)."""
    return compose(frame, (0.0, FOOT_SIGN[foot] * separation / 2, 0.0))


def support_centre(foot_pose) -> np.ndarray:
    """World xy of the support-polygon centre of a foot at ``foot_pose``."""
    return compose(foot_pose, (SUPPORT_CENTRE_X, 0.0, 0.0))[:2]


def next_frame(frame, behaviour, step_time: float) -> np.ndarray:
    """Walking frame one step later at behaviour ``[forward, lateral, turn, ...]``."""
    b = np.asarray(behaviour, float)
    return compose(frame, (b[0] * step_time, b[1] * step_time, b[2] * step_time))


def plan_footsteps(frame, swing: int, behaviour, p: GaitParams, n: int) -> list[tuple]:
    """The next ``n`` footsteps ``(foot, sole pose, frame)`` from the current walking frame.

    The walking frame advances by the behaviour velocities times the step time at every
    step; the stepping foot lands at the frame's side. A lateral step leads with the foot
    on the side of the motion: if the lateral velocity points to the right foot's side
    while the left foot is to swing, that step is made in place, so the feet never cross.
    """
    out = []
    fr = np.asarray(frame, float)
    foot = swing
    for _ in range(n):
        b = np.array(behaviour, float)
        if b[1] * FOOT_SIGN[foot] < 0.0:  # lateral motion away from this foot's side
            b[1] = 0.0
            fr_next = next_frame(fr, (b[0], 0.0, b[2]), p.step_time)
        else:
            fr_next = next_frame(fr, (b[0], 2.0 * b[1], b[2]), p.step_time)
        out.append((foot, foot_from_frame(fr_next, foot, p.foot_separation), fr_next))
        fr = fr_next
        foot = 1 - foot
    return out


def zmp_knots(feet: np.ndarray, swing: int, steps: list[tuple], p: GaitParams,
              start_zmp, tail: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """ZMP reference knots (times from the step's start, xy) of a plan of ``steps``.

    Step j lasts ``step_time``: during its double support the ZMP moves linearly to the
    stance foot's support centre, where it stays through the single support; after the
    last step it moves to the midpoint of the feet and stays there for ``tail`` seconds.
    """
    feet = np.array(feet, float)
    t, ds, ts = 0.0, p.double_support, p.step_time
    times, pts = [0.0], [np.asarray(start_zmp, float)]
    foot = swing
    for (sw, pose, _fr) in steps:
        stance = 1 - sw
        c = support_centre(feet[stance])
        times += [t + ds, t + ts]
        pts += [c, c]
        feet[sw] = pose
        t += ts
        foot = 1 - foot
    mid = 0.5 * (support_centre(feet[0]) + support_centre(feet[1]))
    times += [t + ds, t + ds + tail]
    pts += [mid, mid]
    return np.array(times), np.array(pts)


def swing_pose(t: float, t0: float, duration: float, start, target,
               height: float) -> np.ndarray:
    """Swing-foot ``[x, y, z, yaw]`` at time ``t``: minimum-jerk in x, y, yaw, and a bell
    ``16 h s² (1 - s)²`` in z (zero height and vertical velocity at lift-off and touch-down).
    """
    s = min(max((t - t0) / duration, 0.0), 1.0)
    out = np.empty(4)
    for i in range(2):
        out[i] = min_jerk_scalar(t, t0, duration, float(start[i]), float(target[i]))[0]
    out[2] = 16.0 * height * s * s * (1.0 - s) ** 2
    out[3] = min_jerk_scalar(t, t0, duration, float(start[2]), float(target[2]))[0]
    return out


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def leg_ik(p_hip, R_torso, p_ankle, R_foot, thigh: float = THIGH,
           tibia: float = TIBIA) -> np.ndarray:
    """Analytic inverse kinematics of one leg (Kajita et al., *Introduction to Humanoid
    Robotics*, §2.5): hip yaw, roll, pitch, knee, ankle pitch, roll.

    Args:
        p_hip: World position of the hip point (where the three hip axes intersect).
        R_torso: World rotation of the torso.
        p_ankle: World position of the ankle point (where the two ankle axes intersect).
        R_foot: World rotation of the foot.

    Returns:
        The six joint angles; an out-of-reach target is met with a straight knee.
    """
    r = R_foot.T @ (np.asarray(p_hip, float) - np.asarray(p_ankle, float))
    c = float(np.linalg.norm(r))
    c5 = (c * c - thigh * thigh - tibia * tibia) / (2.0 * thigh * tibia)
    knee = 0.0 if c5 >= 1.0 else math.pi if c5 <= -1.0 else math.acos(c5)
    q6a = math.asin(min(1.0, thigh / c * math.sin(math.pi - knee)))
    roll = math.atan2(r[1], r[2])
    if roll > math.pi / 2:
        roll -= math.pi
    elif roll < -math.pi / 2:
        roll += math.pi
    pitch = -math.atan2(r[0], math.copysign(math.hypot(r[1], r[2]), r[2])) - q6a
    R = R_torso.T @ R_foot @ rot_x(-roll) @ rot_y(-pitch - knee)
    yaw = math.atan2(-R[0, 1], R[1, 1])
    cz, sz = math.cos(yaw), math.sin(yaw)
    hip_roll = math.atan2(R[2, 1], -R[0, 1] * sz + R[1, 1] * cz)
    hip_pitch = math.atan2(-R[2, 0], R[2, 2])
    return np.array([yaw, hip_roll, hip_pitch, knee, pitch, roll])


def posture(p_torso, yaw_torso: float, feet: np.ndarray, arm) -> np.ndarray:
    """Joint angles (:data:`JOINT_NAMES` order) for an upright torso at ``p_torso`` (its
    frame origin, the hip midpoint) with yaw ``yaw_torso``, feet at ``feet`` (2 x
    ``[x, y, z, yaw]`` sole poses) and the arm posture ``arm``.
    """
    R_t = rot_z(yaw_torso)
    q = {}
    for foot, side in enumerate(("l_", "r_")):
        p_hip = np.asarray(p_torso, float) + R_t @ np.array([0.0, FOOT_SIGN[foot] * HIP_OFFSET_Y,
                                                               0.0])
        x, y, z, yaw = feet[foot]
        p_ankle = np.array([x, y, z + FOOT_HEIGHT])
        for name, v in zip(LEG_JOINTS, leg_ik(p_hip, R_t, p_ankle, rot_z(yaw)), strict=True):
            q[side + name] = v
        sign = FOOT_SIGN[foot]
        for name, v in zip(ARM_JOINTS, (arm[0], sign * arm[1], arm[2]), strict=True):
            q[side + name] = v
    return np.array([q[n] for n in JOINT_NAMES])


def standing_posture(p: GaitParams, stand_up: float = 1.0) -> np.ndarray:
    """Joint angles of the robot standing at the origin, feet apart, at ``stand_up``."""
    feet = np.array([[0.0, FOOT_SIGN[i] * p.foot_separation / 2, 0.0, 0.0] for i in (0, 1)])
    return posture([0.0, 0.0, p.hip_height(stand_up)], 0.0, feet, p.arm_posture)
