"""Systems of the baggage-handling recognition scenario.

* :class:`TaskScript` / :func:`demonstration_script` / :func:`participant_script` -- the
  choreography of the task of Table I (take, scan, give, wave) as minimum-jerk joint
  trajectories between key poses, with per-performer speed, amplitude and jitter.
* :class:`BaggageMotionSource` -- plays a script: outputs the plant positions of the humans,
  of Baxter and of the bag (carried by whoever holds it). The plant is used kinematically
  (forward kinematics on its own context); nothing is simulated dynamically, which is all a
  recognition experiment needs.
* :class:`SkeletonNoise` and :class:`SkeletonTracker` -- a Kinect/NITE-like 30 Hz tracker of
  torso centroid, shoulders, elbows and wrists: per-joint noise, short dropouts, and
  occlusion errors (frozen or jumping joints) when the bag hides an arm joint from the camera.
* :class:`ObjectDetector` -- bag centre with noise and missed detections.
* :class:`BaggageFeatures` -- the 16-D user features and the object state.
* :class:`PaHMMRecognizer` -- the PaHMM recogniser (behaviour, confidences, Viterbi state and
  the response ``(theta, k, c)`` for the robot).

Periodic systems at the same rate update simultaneously, so each stage of the chain
tracker -> features -> recogniser adds one tick (33 ms) of latency, like a real pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.pahmm import (
    N_FEATURES,
    N_OBJECT_STATES,
    PaHMM,
    UserFeatureExtractor,
    arm_angles,
    object_distances,
    object_state,
)

RATE_HZ = 30.0
HUMAN_ARM_JOINTS = ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist_flex",
                    "wrist_dev")
BAXTER_ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
#: Offset of the bag's handle frame above its body frame (bag.sdf).
BAG_HANDLE_Z = 0.37
#: Bag centre above its body frame.
BAG_CENTRE_Z = 0.15


# ============================================================ trajectories
def min_jerk(s):
    """Minimum-jerk time scaling ``10 s^3 - 15 s^4 + 6 s^5`` on ``s`` in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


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
        s = 1.0 if t1 <= t0 else float(min_jerk((t - t0) / (t1 - t0)))
        return self.poses[i - 1] + s * (self.poses[i] - self.poses[i - 1])


class _Timeline:
    """Builds a KeyPoseTrajectory by appending (move-to, hold) steps."""

    def __init__(self, pose):
        self.t = [0.0]
        self.q = [np.asarray(pose, dtype=float)]

    @property
    def now(self) -> float:
        return self.t[-1]

    @property
    def pose(self) -> np.ndarray:
        return self.q[-1]

    def move(self, pose, duration: float):
        self.t.append(self.t[-1] + max(duration, 1e-3))
        self.q.append(np.asarray(pose, dtype=float))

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
# Gripper positions (Baxter at the origin facing +x): rest/hold (0.12, -0.29, 0.95), reach
# (0.62, -0.05, 1.00), scan (0.35, -0.25, 1.19).
BAXTER_REST = np.array([0.272, -0.35, 0.0, 2.083, 0.0, 1.16, 0.0])
BAXTER_REACH = np.array([1.14, -0.836, 0.0, 1.558, 0.0, 0.992, 0.0])
BAXTER_SCAN = np.array([0.808, -1.103, 0.0, 1.901, 0.0, 1.80, 0.0])
BAXTER_WAVE_A = np.array([0.3, -1.0, 0.0, 1.2, 0.0, -0.6, 0.0])
BAXTER_WAVE_B = np.array([0.3, -1.0, 0.0, 1.9, 0.0, -0.6, 0.0])
#: Sign flips from a right-arm pose to the mirrored left-arm pose.
BAXTER_MIRROR = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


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
        return prev, who, float(min_jerk((t - t_swap) / blend_s))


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
    u, p = _Timeline(u_rest), _Timeline(p_rest)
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
            q[0] += 0.25 if i % 2 == 0 else -0.25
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
    p.move(pa, 0.8 / sp)
    for i in range(partner_perf.wave_cycles * 2):
        p.move(pb if i % 2 == 0 else pa, 0.4 / sp)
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


# ============================================================ motion source
class BaggageMotionSource(LeafSystem):
    """Plays a :class:`TaskScript` as plant positions.

    The user's (and a human partner's) arm joints follow the script; the planar base joints
    keep their default (the person's location); Baxter's arms follow the partner trajectory;
    the bag is placed with its handle at the holder's hand (human: ``left_hand_frame`` for the
    partner facing the user, ``right_hand_frame`` for the user; Baxter: ``right_gripper_frame``)
    -- evaluated by forward kinematics on a private plant context -- and moves from one hand
    to the other over 0.3 s at a hand-over (:meth:`TaskScript.handover_at`).

    .. pydrake_system::

        name: BaggageMotionSource
        output_ports:
        - plant_positions

    Args:
        plant: Finalized MultibodyPlant holding ``user``, the partner and ``bag``.
        script: The script to play.
        user: Model instance of the user.
        partner: Model instance of the partner (human or Baxter).
        bag: Model instance of the bag.
    """

    def __init__(self, plant, script: TaskScript, user, partner, bag):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._script = script
        self._q0 = plant.GetPositions(self._ctx).copy()
        self._user_idx = _arm_position_indices(plant, user, "human")
        self._partner_idx = _arm_position_indices(plant, partner, script.partner_kind)
        self._bag_body = plant.GetBodyByName("bag", bag)
        if script.partner_kind == "human":
            self._partner_hand = plant.GetFrameByName("left_hand_frame", partner)
        else:
            self._partner_hand = plant.GetFrameByName("right_gripper_frame", partner)
        self._user_hand = plant.GetFrameByName("right_hand_frame", user)
        self.DeclareVectorOutputPort("plant_positions", plant.num_positions(), self._calc)

    def positions_at(self, t: float) -> np.ndarray:
        q = self._q0.copy()
        q[self._user_idx] = self._script.user.value(t)
        q[self._partner_idx] = self._script.partner.value(t)
        self._plant.SetPositions(self._ctx, q)
        prev, who, s = self._script.handover_at(t)
        hands = {"user": self._user_hand, "partner": self._partner_hand}
        p = hands[who].CalcPoseInWorld(self._ctx).translation()
        if s < 1.0:
            p = s * p + (1.0 - s) * hands[prev].CalcPoseInWorld(self._ctx).translation()
        self._plant.SetFreeBodyPose(self._ctx, self._bag_body,
                                    RigidTransform(p - [0.0, 0.0, BAG_HANDLE_Z]))
        return self._plant.GetPositions(self._ctx).copy()

    def _calc(self, context, output):
        output.SetFromVector(self.positions_at(context.get_time()))


def _arm_position_indices(plant, instance, kind: str) -> np.ndarray:
    if kind == "human":
        names = [f"{s}_{j}" for s in ("left", "right") for j in HUMAN_ARM_JOINTS]
    elif kind == "baxter":
        names = [f"{s}_{j}" for s in ("right", "left") for j in BAXTER_ARM_JOINTS]
    else:
        raise ValueError(f"partner kind must be 'human' or 'baxter', got {kind!r}")
    return np.array([plant.GetJointByName(n, instance).position_start() for n in names])


# ================================================================= tracker
def skeleton_points(plant, context, instance) -> np.ndarray:
    """True ``(7, 3)`` points of a human model (torso centroid, shoulders, elbows, wrists).

    Shoulder = origin of ``{side}_shoulder_flex_link``, elbow = origin of ``{side}_forearm``,
    wrist = origin of ``{side}_wrist_link``; torso centroid = torso frame (hip height) raised
    by half the hip-to-shoulder height.
    """
    torso = plant.GetBodyByName("torso", instance)
    sh = plant.GetBodyByName("left_shoulder_flex_link", instance)
    X_WT = plant.EvalBodyPoseInWorld(context, torso)
    X_WS = plant.EvalBodyPoseInWorld(context, sh)
    half = 0.5 * (X_WS.translation()[2] - X_WT.translation()[2])
    pts = [X_WT.translation() + [0.0, 0.0, half]]
    for side in ("left", "right"):
        for body in (f"{side}_shoulder_flex_link", f"{side}_forearm", f"{side}_wrist_link"):
            pts.append(plant.EvalBodyPoseInWorld(
                context, plant.GetBodyByName(body, instance)).translation())
    return np.array(pts)


@dataclass
class TrackerErrors:
    """Error model of the skeleton tracker.

    Attributes:
        noise_scale: Multiplies every per-joint noise standard deviation.
        sigma_m: Per-point noise standard deviations (torso, shoulders, elbows, wrists).
        p_dropout: Per-frame probability that the skeleton is lost.
        dropout_frames: Range of a dropout's length in frames.
        occlusion_radius_m: Radius of the sphere around the bag centre that hides joints.
        p_jump: Probability that an occluded joint jumps (else it freezes).
        jump_m: Range of the jump offset magnitude.
    """

    noise_scale: float = 1.0
    sigma_m: tuple[float, ...] = (0.010, 0.012, 0.018, 0.022, 0.012, 0.018, 0.022)
    p_dropout: float = 0.004
    dropout_frames: tuple[int, int] = (3, 12)
    occlusion_radius_m: float = 0.28
    p_jump: float = 0.5
    jump_m: tuple[float, float] = (0.08, 0.25)


class SkeletonNoise:
    """Frame-by-frame tracker errors on true skeleton points (numpy, one seeded Generator).

    Per frame: Gaussian noise per point; with probability ``p_dropout`` a dropout starts and
    every point is NaN for a random number of frames; an elbow or wrist whose line of sight
    from the camera passes within ``occlusion_radius_m`` of the bag centre (the bag closer
    to the camera than the joint) is occluded: for the whole occlusion episode it either
    freezes at its last reported position or jumps to a random offset (like a tracker that
    snaps the joint onto the bag).

    Args:
        rng: ``numpy.random.Generator``.
        camera_p_W: Camera position in the world.
        errors: :class:`TrackerErrors`.
        occlusion_rng: Generator of the occlusion episodes' draws (freeze or jump, jump
            offset); default ``rng``. A separate one keeps the noise and dropout draws
            the same whatever the occlusion radius (the offline occlusion sweep).
    """

    ARM_JOINTS = (2, 3, 5, 6)

    def __init__(self, rng, camera_p_W, errors: TrackerErrors | None = None,
                 occlusion_rng=None):
        self.rng = rng
        self.occlusion_rng = rng if occlusion_rng is None else occlusion_rng
        self.camera = np.asarray(camera_p_W, dtype=float)
        self.errors = errors or TrackerErrors()
        self.reset()

    def reset(self):
        self.dropout_left = 0
        self.last = np.full((7, 3), np.nan)
        self.occ_mode = np.zeros(7, dtype=int)  # 0 visible, 1 frozen, 2 jump
        self.occ_offset = np.zeros((7, 3))
        self.n_occluded = 0
        self.n_dropped = 0

    def occluded(self, points: np.ndarray, bag_centre) -> np.ndarray:
        out = np.zeros(7, dtype=bool)
        if bag_centre is None or not np.all(np.isfinite(bag_centre)):
            return out
        c = np.asarray(bag_centre, dtype=float)
        for j in self.ARM_JOINTS:
            d = points[j] - self.camera
            s = float(np.clip(np.dot(c - self.camera, d) / np.dot(d, d), 0.0, 1.0))
            if s < 0.98 and np.linalg.norm(self.camera + s * d - c) < \
                    self.errors.occlusion_radius_m:
                out[j] = True
        return out

    def apply(self, points, bag_centre=None) -> tuple[np.ndarray, bool]:
        """Returns the reported ``(7, 3)`` points (NaN when lost) and whether tracked."""
        e = self.errors
        pts = np.asarray(points, dtype=float)
        if self.dropout_left == 0 and self.rng.random() < e.p_dropout:
            self.dropout_left = int(self.rng.integers(e.dropout_frames[0],
                                                      e.dropout_frames[1] + 1))
        noise = self.rng.normal(size=(7, 3)) * (np.asarray(e.sigma_m) * e.noise_scale)[:, None]
        if self.dropout_left > 0:
            self.dropout_left -= 1
            self.n_dropped += 1
            return np.full((7, 3), np.nan), False
        out = pts + noise
        occ = self.occluded(pts, bag_centre)
        for j in range(7):
            if not occ[j]:
                self.occ_mode[j] = 0
                continue
            self.n_occluded += 1
            if self.occ_mode[j] == 0:  # episode starts
                g = self.occlusion_rng
                self.occ_mode[j] = 2 if g.random() < e.p_jump else 1
                v = g.normal(size=3)
                self.occ_offset[j] = v / np.linalg.norm(v) * g.uniform(*e.jump_m)
            if self.occ_mode[j] == 1 and np.all(np.isfinite(self.last[j])):
                out[j] = self.last[j]
            else:
                out[j] = pts[j] + self.occ_offset[j] + noise[j]
        self.last = out.copy()
        return out, True


class SkeletonTracker(LeafSystem):
    """Kinect/NITE-like skeleton tracker of one human model, periodic at ``rate_hz``.

    Reads the plant positions, evaluates the true points (:func:`skeleton_points`) by
    forward kinematics on a private plant context and applies :class:`SkeletonNoise`
    (kept, with its Generator, in the abstract state). Lost points are NaN and
    ``tracked`` is 0 during a dropout.

    .. pydrake_system::

        name: SkeletonTracker
        input_ports:
        - plant_positions
        output_ports:
        - skeleton
        - tracked
        - true_skeleton

    Args:
        plant: Finalized plant (kept referenced by the system).
        human: Tracked model instance.
        bag: Bag model instance (occluder), or None.
        camera_p_W: Camera position in the world.
        errors: :class:`TrackerErrors`.
        seed: Seed of the error Generator.
        rate_hz: Tracker rate.
    """

    def __init__(self, plant, human, bag, camera_p_W, errors: TrackerErrors | None = None,
                 seed: int = 0, rate_hz: float = RATE_HZ):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._human = human
        self._bag = plant.GetBodyByName("bag", bag) if bag is not None else None
        noise = SkeletonNoise(np.random.default_rng(seed), camera_p_W, errors)
        self._q_port = self.DeclareVectorInputPort("plant_positions", plant.num_positions())
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"noise": noise, "skeleton": np.full(21, np.nan), "tracked": 0.0,
             "true": np.full(21, np.nan)}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        self.DeclareVectorOutputPort("skeleton", 21, self._out("skeleton"),
                                     {self.abstract_state_ticket(self._state)})
        self.DeclareVectorOutputPort("tracked", 1, self._out("tracked"),
                                     {self.abstract_state_ticket(self._state)})
        self.DeclareVectorOutputPort("true_skeleton", 21, self._out("true"),
                                     {self.abstract_state_ticket(self._state)})

    def error_counts(self, context) -> dict:
        """Tracker errors so far: ``{"occluded_joint_frames", "dropout_frames"}`` (an
        occluded joint counts once per frame it is hidden)."""
        noise = context.get_abstract_state(self._state).get_value()["noise"]
        return {"occluded_joint_frames": int(noise.n_occluded),
                "dropout_frames": int(noise.n_dropped)}

    def _out(self, key):
        def calc(context, output):
            v = context.get_abstract_state(self._state).get_value()[key]
            output.SetFromVector(np.atleast_1d(v))
        return calc

    def _update(self, context, state):
        q = self._q_port.Eval(context)
        self._plant.SetPositions(self._ctx, q)
        pts = skeleton_points(self._plant, self._ctx, self._human)
        bag = None
        if self._bag is not None:
            bag = self._plant.EvalBodyPoseInWorld(self._ctx, self._bag).translation() + \
                [0.0, 0.0, BAG_CENTRE_Z]
        # The unrestricted-update state starts as a copy of the context's: mutate it.
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        out, ok = s["noise"].apply(pts, bag)
        s.update(skeleton=out.reshape(-1), tracked=float(ok), true=pts.reshape(-1))


class ObjectDetector(LeafSystem):
    """Bag detector: centre position with noise, missed detections as NaN.

    Misses come in bursts: a miss starts with probability ``p_miss`` per frame and lasts
    1..``miss_frames`` frames.

    .. pydrake_system::

        name: ObjectDetector
        input_ports:
        - plant_positions
        output_ports:
        - object_position

    Args:
        plant: Finalized plant.
        bag: Bag model instance.
        sigma_m: Position noise standard deviation.
        p_miss: Per-frame probability that a miss starts.
        miss_frames: Longest miss.
        seed: Seed of the detector's Generator.
        rate_hz: Detector rate.
    """

    def __init__(self, plant, bag, sigma_m: float = 0.03, p_miss: float = 0.03,
                 miss_frames: int = 6, seed: int = 0, rate_hz: float = RATE_HZ):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._bag = plant.GetBodyByName("bag", bag)
        self.sigma_m, self.p_miss, self.miss_frames = float(sigma_m), float(p_miss), \
            int(miss_frames)
        self._q_port = self.DeclareVectorInputPort("plant_positions", plant.num_positions())
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"rng": np.random.default_rng(seed), "left": 0, "p": np.full(3, np.nan)}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "object_position", 3,
            lambda c, o: o.SetFromVector(c.get_abstract_state(self._state).get_value()["p"]),
            {self.abstract_state_ticket(self._state)})

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        self._plant.SetPositions(self._ctx, self._q_port.Eval(context))
        p = self._plant.EvalBodyPoseInWorld(self._ctx, self._bag).translation() + \
            [0.0, 0.0, BAG_CENTRE_Z]
        rng = s["rng"]
        if s["left"] == 0 and rng.random() < self.p_miss:
            s["left"] = int(rng.integers(1, self.miss_frames + 1))
        noise = rng.normal(0.0, self.sigma_m, 3)
        if s["left"] > 0:
            s["left"] -= 1
            s["p"] = np.full(3, np.nan)
        else:
            s["p"] = p + noise


# ================================================================ features
class BaggageFeatures(LeafSystem):
    """User features and object state from the tracker and the detector.

    ``user_features``: the 16-D ``o^HRI`` (:class:`~lfd_drake.learning.pahmm.
    UserFeatureExtractor`; NaN while the skeleton is lost). ``object_state``: index into
    ``OBJECT_STATES`` (``-1`` if the user's torso is not tracked); ``object_distances``: the
    floor-plane distances of the bag to the user's and the partner's torso (NaN on a miss),
    the object features of the HOHMM baseline.

    .. pydrake_system::

        name: BaggageFeatures
        input_ports:
        - skeleton
        - object_position
        output_ports:
        - user_features
        - object_state
        - object_distances

    Args:
        partner_torso_p_W: Torso centroid of the partner (the robot) in the world.
        rate_hz: Update rate (the tracker's).
        velocity_lag: See :class:`~lfd_drake.learning.pahmm.UserFeatureExtractor`.
        near_fraction: See :func:`~lfd_drake.learning.pahmm.object_state`.
    """

    def __init__(self, partner_torso_p_W, rate_hz: float = RATE_HZ, velocity_lag: int = 3,
                 near_fraction: float = 0.35):
        super().__init__()
        self._partner = np.asarray(partner_torso_p_W, dtype=float)
        self._near = float(near_fraction)
        self._skel = self.DeclareVectorInputPort("skeleton", 21)
        self._obj = self.DeclareVectorInputPort("object_position", 3)
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"extractor": UserFeatureExtractor(rate_hz, velocity_lag),
             "features": np.full(N_FEATURES, np.nan), "object_state": -1.0,
             "distances": np.full(2, np.nan)}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._state)}
        for name, key, n in (("user_features", "features", N_FEATURES),
                             ("object_state", "object_state", 1),
                             ("object_distances", "distances", 2)):
            self.DeclareVectorOutputPort(name, n, self._out(key), tick)

    def _out(self, key):
        def calc(context, output):
            output.SetFromVector(np.atleast_1d(
                context.get_abstract_state(self._state).get_value()[key]))
        return calc

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        skel = np.asarray(self._skel.Eval(context), dtype=float).reshape(7, 3)
        p_obj = np.asarray(self._obj.Eval(context), dtype=float)
        s["features"] = s["extractor"].step(arm_angles(skel))
        torso = skel[0]
        if np.all(np.isfinite(torso)):
            s["object_state"] = float(object_state(p_obj, torso, self._partner, self._near))
            s["distances"] = np.array(object_distances(p_obj, torso, self._partner)) \
                if np.all(np.isfinite(p_obj)) else np.full(2, np.nan)
        else:
            s["object_state"] = -1.0
            s["distances"] = np.full(2, np.nan)


# ============================================================== recogniser
class PaHMMRecognizer(LeafSystem):
    """The PaHMM recogniser as a periodic system (one :meth:`PaHMM.step` per tick).

    The abstract state holds the :class:`~lfd_drake.learning.pahmm.OnlineState` of
    :meth:`PaHMM.new_state` (window scorers restarted at every onset of user motion and,
    with the model's ``reset_at_rest``, when the user is back at the learned rest pose) and
    the last :class:`~lfd_drake.learning.pahmm.Recognition`; the fitted model is a constant of
    the system. Per tick the work is one emission evaluation and one batched forward/Viterbi step
    per model bank (no re-scoring of the window). NaN features (occlusion, dropout) are
    marginalised or skipped by the scorers; with the HRI window empty the decision uses the
    object model alone, and with neither it outputs none.

    Outputs: ``behaviour`` (index, ``-1`` for none), ``confidence`` (M), ``state`` (Viterbi
    state of the recognised behaviour's HRI model, ``-1`` for none), and the response of
    that state for the robot: ``response_theta`` (partner arm angles, 8), ``response_k``
    (partner-minus-user wrist translation in the user's torso frame, 3) and ``response_c``
    (cooperative fraction in [0, 1]); NaN while none; ``rest_confidence``: the confidence of
    the model's rest hypothesis ("user at rest" -- on the last ``rest_window`` frames with
    the two-stage decision, :func:`~lfd_drake.learning.pahmm.decide_two_stage`; NaN for a
    model without one).

    .. pydrake_system::

        name: PaHMMRecognizer
        input_ports:
        - user_features
        - object_state
        output_ports:
        - behaviour
        - confidence
        - state
        - response_theta
        - response_k
        - response_c
        - rest_confidence

    Args:
        model: A fitted :class:`~lfd_drake.learning.pahmm.PaHMM`.
        rate_hz: Update rate (the tracker's).
    """

    def __init__(self, model: PaHMM, rate_hz: float = RATE_HZ):
        super().__init__()
        if not isinstance(model, PaHMM):
            raise TypeError(f"model must be a PaHMM, got {type(model).__name__}")
        self.model = model
        M = model.n_behaviours
        self._features = self.DeclareVectorInputPort("user_features", N_FEATURES)
        self._object = self.DeclareVectorInputPort("object_state", 1)
        from lfd_drake.learning.pahmm import Recognition

        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"online": model.new_state(), "rec": Recognition(-1, np.zeros(M))}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._state)}
        outs = (("behaviour", 1, lambda r: [r.behaviour]),
                ("confidence", M, lambda r: r.confidence),
                ("state", 1, lambda r: [r.state]),
                ("response_theta", model.theta.shape[2], lambda r: r.theta),
                ("response_k", 3, lambda r: r.k),
                ("response_c", 1, lambda r: [r.c]),
                ("rest_confidence", 1, lambda r: [r.rest]))
        for name, n, get in outs:
            self.DeclareVectorOutputPort(name, n, self._out(get), tick)

    def _out(self, get):
        def calc(context, output):
            rec = context.get_abstract_state(self._state).get_value()["rec"]
            output.SetFromVector(np.asarray(get(rec), dtype=float))
        return calc

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        x = np.asarray(self._features.Eval(context), dtype=float)
        sym = float(self._object.Eval(context)[0])
        symbol = int(sym) if np.isfinite(sym) and 0 <= sym < N_OBJECT_STATES else -1
        s["rec"] = self.model.step(x, symbol, state=s["online"])


__all__ = [
    "BAG_CENTRE_Z",
    "BaggageFeatures",
    "BaggageMotionSource",
    "KeyPoseTrajectory",
    "ObjectDetector",
    "PaHMMRecognizer",
    "Performer",
    "RATE_HZ",
    "SkeletonNoise",
    "SkeletonTracker",
    "TaskScript",
    "TrackerErrors",
    "demonstration_script",
    "min_jerk",
    "participant_script",
    "skeleton_points",
]
