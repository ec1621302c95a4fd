"""The simulated human tutor of the interactive-tutoring scene (seed 003, §III and §IV).

A pure behaviour model (numpy only): a tutor with per-person parameters
(:class:`TutorParams`) plans one demonstration as a :class:`TutorScript` -- Cartesian
targets of both palms over time, which object each hand holds when, the orientation each
held object is turned to, and the ground-truth event log -- from the scene's
:class:`Placement`. The Drake wrapper
(:class:`lfd_drake.systems.partners.tutor.TutorPartner`) turns the palm targets into arm
joint targets by the human model's arm IK, drives the model's PD joints, and switches a
grasp constraint between palm and object on only while the palm touches the object.

Actions (each a list of hand moves, planned on the placement as it will be after the
previous actions):

* ``stack``: reach, grasp (palm on top of the block), lift-carry-place in one minimum-jerk
  motion with a bump of ``path_height_m`` onto the other block, release (the palm lifts off
  quickly), retract.
* ``stick``: grasp the stick at the end nearer the hand, lift it a little, turn it by
  ``stick_turn_rad`` about the grasped end while the hand moves a short way, put it down,
  release, retract (the argument of §III-C: the stick's centre moves fast, the grasped end
  moves with the hand).
* ``point``: the arm stretches towards an object (no contact) and holds.
* ``shake``: grasp an object, shake it in place (a few cm, ~3 Hz), put it down, release.
* postures ``right_up``, ``left_up``, ``both_up``: the hand(s) raised above the head, held.

Every move is a :func:`~lfd_drake.partners.trajectories.min_jerk` in Cartesian space; the
tremor is a smooth random displacement (a sum of sinusoids of 6--10 Hz, drawn at planning
time), so the script is deterministic once planned. Ground truth (:attr:`TutorScript.events`,
:attr:`TutorScript.carries`, ``postures``, ``highlights``) carries the exact times.

Frames: the world has the robot at the origin facing +x, the table between robot and
tutor, the tutor at ``base_xy`` facing -x (yaw pi), so the tutor's right hand is on the
world's +y side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lfd_drake.learning.tutoring.objects import OBJECTS, SHAPES
from lfd_drake.models.generate import HUMAN_HEIGHT_RANGE, HUMAN_LENGTH_RATIOS
from lfd_drake.partners.trajectories import min_jerk_scaling

__all__ = ["ACTIONS", "GRASP_POINTS", "HANDS", "OBJECTS", "POSTURES", "TABLE_TOP_Z",
           "TUTOR_BASE_XY", "Placement", "TutorParams", "TutorScript", "arm_geometry",
           "plan_demonstration", "sample_placement", "sample_program"]

HANDS = ("right", "left")
POSTURES = ("none", "right_up", "left_up", "both_up")
ACTIONS = ("stack", "stick", "point", "shake", "right_up", "left_up", "both_up")
#: Height of the tutoring table's top (``models/gen_tutoring.TUTORING_TABLE_HEIGHT``).
TABLE_TOP_Z = 0.90
#: Where the tutor stands (pelvis x, y in the world), facing -x.
TUTOR_BASE_XY = (1.40, 0.0)
#: Grasp points per object in the object's frame (the palm centre while held): on top of a
#: block; on top of either end of the stick (index 0 the +x end, 1 the -x end).
GRASP_POINTS: dict[str, tuple[tuple[float, float, float], ...]] = {
    "red_block": ((0.0, 0.0, 0.06),),
    "green_block": ((0.0, 0.0, 0.06),),
    "stick": ((0.17, 0.0, 0.045), (-0.17, 0.0, 0.045)),
}
#: Region of the table where the tutor's objects are placed (world x, y ranges).
PLACEMENT_X = (1.07, 1.17)
PLACEMENT_Y = (-0.16, 0.16)


def arm_geometry(height_m: float, base_xy=TUTOR_BASE_XY) -> dict:
    """Shoulder positions (world), reach and head centre of a tutor of height ``height_m``.

    From the human model's ratios (:data:`~lfd_drake.models.generate.HUMAN_LENGTH_RATIOS`):
    shoulder joints at 0.818 H, +-0.1295 H to the sides; reach to the palm centre
    (upper arm + forearm + half hand) 0.386 H; head centre at 0.935 H.
    """
    r = HUMAN_LENGTH_RATIOS
    h = float(height_m)
    bx, by = base_xy
    sh_z, sh_y = r["shoulder_height"] * h, r["shoulder_width"] * h / 2
    # Facing -x: the tutor's +y (left) is the world's -y.
    return {"shoulder": {"right": np.array([bx, by + sh_y, sh_z]),
                         "left": np.array([bx, by - sh_y, sh_z])},
            "reach": (r["upper_arm"] + r["forearm"] + 0.5 * r["hand"]) * h,
            "head": np.array([bx, by, (r["chin_height"] + (1.0 - r["chin_height"]) / 2) * h]),
            "hip_z": r["hip_height"] * h}


@dataclass
class Placement:
    """Initial poses of the scene's free objects and the optional static obstacle.

    Attributes:
        poses: Object name -> ``[x, y, yaw]`` on the table top (world, m, rad); the object
            rests on the table (z from its size).
        obstacle: ``[x, y]`` of the yellow obstacle on the table, or None.
    """

    poses: dict[str, list[float]] = field(default_factory=lambda: {
        "red_block": [1.08, 0.14, 0.0], "green_block": [1.10, -0.10, 0.0],
        "stick": [0.80, 0.0, 1.5708]})
    obstacle: list[float] | None = None

    def pose_xyzyaw(self, name: str) -> np.ndarray:
        """``(x, y, z, yaw)`` of object ``name`` resting on the table."""
        x, y, yaw = self.poses[name]
        return np.array([x, y, TABLE_TOP_Z + SHAPES[name].size_m[2] / 2, yaw])


def sample_placement(rng: np.random.Generator, *, stick_active: bool = False,
                     min_gap_m: float = 0.12, obstacle: bool = False) -> Placement:
    """A random placement of both blocks (and the stick) on the tutor's side of the table.

    The blocks go into the tutor's region (:data:`PLACEMENT_X`, :data:`PLACEMENT_Y`) at
    least ``min_gap_m`` apart (drawn again until they are); the stick lies across the
    robot's half of the table (x 0.78-0.84) unless ``stick_active``: then the stick lies in
    the tutor's region, roughly parallel to y, and the blocks 0.3 m nearer the robot.
    """
    while True:
        xy = [(float(rng.uniform(*PLACEMENT_X)), float(rng.uniform(*PLACEMENT_Y)))
              for _ in range(2)]
        if math.dist(xy[0], xy[1]) >= min_gap_m:
            break
    poses = {}
    for k, name in enumerate(("red_block", "green_block")):
        # With the stick in use, the blocks lie on the robot's half, out of its way.
        x = xy[k][0] - 0.30 if stick_active else xy[k][0]
        poses[name] = [x, xy[k][1], float(rng.uniform(-0.4, 0.4))]
    if stick_active:
        # Stick along y in front of the blocks (nearer the robot), its ends reachable.
        poses["stick"] = [float(rng.uniform(1.08, 1.14)), float(rng.uniform(-0.06, 0.06)),
                          float(math.pi / 2 + rng.uniform(-0.2, 0.2))]
    else:
        poses["stick"] = [float(rng.uniform(0.78, 0.84)), float(rng.uniform(-0.1, 0.1)),
                          float(math.pi / 2 + rng.uniform(-0.2, 0.2))]
    obs = [0.75, float(rng.uniform(-0.35, -0.25))] if obstacle else None
    return Placement(poses=poses, obstacle=obs)


@dataclass
class TutorParams:
    """One simulated tutor.

    Attributes:
        height_m: Body height (the human model's range; sampled in 1.55-1.85 m).
        speed_m_s: Mean palm speed of a move (path length / duration).
        path_height_m: Height of the carry bump above the straight line.
        hand: Preferred hand ``"right"``, ``"left"`` or ``"nearest"`` (the hand on the
            object's side).
        pause_s: Mean pause between the phases of an action.
        tremor_m: Amplitude of the hand tremor.
        variability: Relative per-demonstration spread of speed, bump height and pauses
            (the paper's inter-trial variance).
        stick_turn_rad: Magnitude of the stick's turn.
    """

    height_m: float = 1.75
    speed_m_s: float = 0.35
    path_height_m: float = 0.10
    hand: str = "nearest"
    pause_s: float = 0.35
    tremor_m: float = 0.002
    variability: float = 0.15
    stick_turn_rad: float = 1.2

    def __post_init__(self):
        lo, hi = HUMAN_HEIGHT_RANGE
        if not lo <= self.height_m <= hi:
            raise ValueError(f"height_m must be in [{lo}, {hi}], got {self.height_m!r}")
        if self.hand not in ("right", "left", "nearest"):
            raise ValueError(f"hand must be 'right', 'left' or 'nearest', got {self.hand!r}")
        if not self.speed_m_s > 0:
            raise ValueError(f"speed_m_s must be > 0, got {self.speed_m_s!r}")

    @classmethod
    def sample(cls, rng: np.random.Generator, height_range=(1.55, 1.85)) -> TutorParams:
        """A random tutor: height, speed, path height, hand, pauses, tremor."""
        return cls(height_m=float(rng.uniform(*height_range)),
                   speed_m_s=float(rng.uniform(0.18, 0.35)),
                   path_height_m=float(rng.uniform(0.06, 0.14)),
                   hand=str(rng.choice(["nearest", "nearest", "right", "left"])),
                   pause_s=float(rng.uniform(0.25, 0.5)),
                   tremor_m=float(rng.uniform(0.001, 0.003)),
                   variability=float(rng.uniform(0.1, 0.2)),
                   stick_turn_rad=float(rng.uniform(0.9, 1.4)))


@dataclass
class _Move:
    """One min-jerk palm move ``a -> b`` in ``[t0, t0 + T]`` with a vertical bump and an
    optional in-place shake (amplitude along y, frequency)."""

    t0: float
    T: float
    a: np.ndarray
    b: np.ndarray
    bump: float = 0.0
    shake: tuple[float, float] = (0.0, 0.0)

    def eval(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s = (t - self.t0) / self.T
        g, dg = min_jerk_scaling(s)
        g, dg = float(g), float(dg) / self.T
        p = self.a + (self.b - self.a) * g
        v = (self.b - self.a) * dg
        if self.bump:
            p = p + np.array([0.0, 0.0, 4.0 * self.bump * g * (1.0 - g)])
            v = v + np.array([0.0, 0.0, 4.0 * self.bump * (1.0 - 2.0 * g) * dg])
        amp, freq = self.shake
        if amp and 0.0 <= s <= 1.0:
            env = math.sin(math.pi * s) ** 2  # smooth on and off
            denv = 2 * math.sin(math.pi * s) * math.cos(math.pi * s) * math.pi / self.T
            w = 2 * math.pi * freq
            tt = t - self.t0
            p = p + np.array([0.0, amp * env * math.sin(w * tt), 0.0])
            v = v + np.array([0.0, amp * (denv * math.sin(w * tt) + env * w * math.cos(w * tt)),
                              0.0])
        return p, v


@dataclass
class TutorScript:
    """One planned demonstration (see the module docstring).

    Attributes:
        params: The tutor.
        placement: The initial placement.
        base_xy: Where the tutor stands (pelvis x, y; facing -x).
        duration_s: End of the script (the tutor rests afterwards).
        moves: Hand -> list of :class:`_Move` (in time order, non-overlapping).
        rest: Hand -> rest palm position (world).
        grasps: List of ``(t_grasp, t_release, hand, object, grasp_point_index)``: the hand
            may hold the object from ``t_grasp`` (once its palm touches the grasp point)
            until ``t_release``.
        turns: List of ``(t0, T, object, yaw0, yaw1)``: a held object's yaw is turned by a
            min-jerk from ``yaw0`` to ``yaw1``; otherwise a held object keeps the yaw it had
            at the grasp.
        events: Ground-truth event log: dicts with ``t``, ``event`` (``grasp``,
            ``release``, ``motion_start``, ``motion_end``, ``posture_start``,
            ``posture_end``, ``highlight_start``, ``highlight_end``) and ``hand``,
            ``object``, ``kind`` where they apply; sorted by time.
        carries: Ground-truth object-movement segments ``(t_start, t_end, object, hand,
            kind)`` with ``kind`` in stack/stick/shake: from the start of the motion that
            moves the held object to the release.
        postures: ``(t_start, t_end, label)`` of the command postures (hands fully up).
        highlights: ``(t_start, t_end, object, kind)`` of point / shake highlights.
        tremor: Hand -> ``(amplitudes (3, k), frequencies (k,), phases (3, k))``.
        program: The actions, in order.
    """

    params: TutorParams
    placement: Placement
    base_xy: tuple
    duration_s: float
    moves: dict
    rest: dict
    grasps: list
    turns: list
    events: list
    carries: list
    postures: list
    highlights: list
    tremor: dict
    program: list

    def palm_target(self, hand: str, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(p_W, v_W)`` of the planned palm centre of ``hand`` at time ``t``."""
        moves = self.moves[hand]
        p, v = self.rest[hand].copy(), np.zeros(3)
        for m in moves:
            if t < m.t0:
                break
            p, v = m.eval(t)
            if t > m.t0 + m.T:
                v = np.zeros(3)
        amp, freq, phase = self.tremor[hand]
        w = 2 * math.pi * freq
        p = p + (amp * np.sin(w * t + phase)).sum(axis=1)
        v = v + (amp * w * np.cos(w * t + phase)).sum(axis=1)
        return p, v

    def grasp_request(self, hand: str, t: float):
        """``(object, grasp_point_index)`` the hand should hold at ``t``, or None."""
        for t0, t1, h, obj, k in self.grasps:
            if h == hand and t0 <= t < t1:
                return obj, k
        return None

    def object_yaw_target(self, obj: str, t: float, yaw_at_grasp: float) -> tuple[float, float]:
        """``(yaw, yaw_rate)`` a held object is turned to at ``t``."""
        for t0, T, o, y0, y1 in self.turns:
            if o == obj and t0 - 1e-9 <= t <= t0 + T + 0.5:
                g, dg = min_jerk_scaling((t - t0) / T)
                return float(y0 + (y1 - y0) * g), float((y1 - y0) * dg / T)
        return float(yaw_at_grasp), 0.0

    def posture_at(self, t: float) -> int:
        """Ground-truth posture label index (:data:`POSTURES`) at ``t``."""
        for t0, t1, label in self.postures:
            if t0 <= t < t1:
                return POSTURES.index(label)
        return 0


class _Planner:
    """Builds a :class:`TutorScript` action by action (internal)."""

    def __init__(self, params: TutorParams, placement: Placement, rng: np.random.Generator,
                 base_xy):
        self.p = params
        self.rng = rng
        self.base = tuple(base_xy)
        self.geo = arm_geometry(params.height_m, base_xy)
        self.poses = {n: placement.pose_xyzyaw(n) for n in OBJECTS}
        v = params.variability
        # Per-demonstration variability (inter-trial variance).
        self.speed = params.speed_m_s * float(np.exp(rng.normal(0.0, v)))
        self.bump = params.path_height_m * float(np.exp(rng.normal(0.0, v)))
        self.pause_scale = float(np.exp(rng.normal(0.0, v)))
        bx, by = base_xy
        self.rest = {}
        for hand in HANDS:
            sh = self.geo["shoulder"][hand]
            self.rest[hand] = np.array([bx - 0.15, sh[1] + (0.03 if hand == "right" else -0.03),
                                        max(self.geo["hip_z"] + 0.06, TABLE_TOP_Z + 0.08)])
        self.pos = {h: self.rest[h].copy() for h in HANDS}
        self.free_at = {h: 0.0 for h in HANDS}
        self.moves = {h: [] for h in HANDS}
        self.grasps, self.turns, self.events = [], [], []
        self.carries, self.postures, self.highlights = [], [], []
        self.t = 0.0

    # ---------------------------------------------------------------- helpers
    def pause(self, scale: float = 1.0) -> float:
        return max(0.05, scale * self.p.pause_s * self.pause_scale
                   * float(np.exp(self.rng.normal(0.0, 0.2))))

    def duration(self, a, b, bump: float = 0.0, minimum: float = 0.35) -> float:
        length = float(np.linalg.norm(np.asarray(b) - np.asarray(a))) + 1.5 * bump
        return max(minimum, length / self.speed * float(np.exp(self.rng.normal(0.0, 0.08))))

    def move(self, hand, b, T=None, bump=0.0, shake=(0.0, 0.0), t0=None) -> tuple[float, float]:
        a = self.pos[hand]
        b = self.clamp_reach(hand, np.asarray(b, float))
        t0 = max(self.t, self.free_at[hand]) if t0 is None else t0
        T = self.duration(a, b, bump) if T is None else T
        self.moves[hand].append(_Move(t0, T, a.copy(), b.copy(), bump, shake))
        self.pos[hand] = b.copy()
        self.free_at[hand] = t0 + T
        return t0, t0 + T

    def clamp_reach(self, hand, p):
        sh = self.geo["shoulder"][hand]
        d = p - sh
        n = float(np.linalg.norm(d))
        lim = 0.97 * self.geo["reach"]
        return sh + d * (lim / n) if n > lim else p

    def event(self, t, name, **kw):
        self.events.append({"t": float(t), "event": name, **kw})

    def reaches(self, hand, points) -> bool:
        sh = self.geo["shoulder"][hand]
        return all(np.linalg.norm(np.asarray(p) - sh) <= 0.95 * self.geo["reach"]
                   for p in points)

    def hand_for(self, obj, dest=None, points=()) -> str:
        """The preferred hand, or (``nearest``) the hand nearer the object (and the place
        it goes to); the other hand if only that one reaches all ``points``."""
        if self.p.hand != "nearest":
            hand = self.p.hand
        else:
            y = self.poses[obj][1] if dest is None else 0.5 * (self.poses[obj][1]
                                                               + self.poses[dest][1])
            hand = "right" if y >= self.base[1] else "left"
        other = "left" if hand == "right" else "right"
        if points and not self.reaches(hand, points) and self.reaches(other, points):
            return other
        return hand

    def grasp_world(self, obj, k) -> np.ndarray:
        x, y, z, yaw = self.poses[obj]
        g = np.asarray(GRASP_POINTS[obj][k])
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([x + c * g[0] - s * g[1], y + s * g[0] + c * g[1], z + g[2]])

    def approach(self, hand, target, above=0.07):
        """Reach above ``target`` and lower onto it; returns the time of contact."""
        self.move(hand, target + [0.0, 0.0, above])
        _, t = self.move(hand, target, T=max(0.3, 0.5 * above / self.speed * 3))
        return t

    def retract(self, hand, t_release):
        up = self.pos[hand] + [0.0, 0.0, 0.08]
        self.move(hand, up, T=0.25, t0=t_release)  # the palm leaves quickly: release
        self.move(hand, self.rest[hand])

    # ---------------------------------------------------------------- actions
    def stack(self, obj, onto):
        x, y, z, _ = self.poses[onto]
        goal = np.array([x, y, z + 0.05 + 0.002, self.poses[onto][3]])
        goal_palm = goal[:3] + np.asarray(GRASP_POINTS[obj][0])
        hand = self.hand_for(obj, onto, points=(self.grasp_world(obj, 0), goal_palm))
        tc = self.approach(hand, self.grasp_world(obj, 0))
        t_grasp = tc + self.pause(0.6)
        self.event(tc, "grasp", hand=hand, object=obj)
        t0 = t_grasp
        t0, t1 = self.move(hand, goal_palm, bump=self.bump, t0=t0)
        yaw0 = float(self.poses[obj][3])
        self.turns.append((t0, t1 - t0, obj, yaw0, yaw0 + _wrap(goal[3] - yaw0)))
        self.event(t0, "motion_start", hand=hand, object=obj, kind="stack")
        self.event(t1, "motion_end", hand=hand, object=obj, kind="stack")
        t_rel = t1 + self.pause(0.6)
        self.grasps.append((tc - 0.05, t_rel, hand, obj, 0))
        self.event(t_rel, "release", hand=hand, object=obj)
        self.carries.append((t0, t_rel, obj, hand, "stack"))
        self.poses[obj] = np.array([goal[0], goal[1], goal[2], goal[3]])
        self.retract(hand, t_rel)
        self.t = self.free_at[hand] + self.pause()

    def stick(self):
        obj = "stick"
        # The end nearer the tutor's preferred side.
        ends = [self.grasp_world(obj, k) for k in (0, 1)]
        hands = HANDS if self.p.hand == "nearest" else (self.p.hand,)
        dist = {(h, k): float(np.linalg.norm(ends[k] - self.geo["shoulder"][h]))
                for h in hands for k in (0, 1)}
        hand, k = min(dist, key=dist.get)
        tc = self.approach(hand, ends[k])
        self.event(tc, "grasp", hand=hand, object=obj)
        t_grasp = tc + self.pause(0.6)
        # Turn about the grasped end: the far end swings towards the tutor's body side.
        yaw0 = float(self.poses[obj][3])
        sign = 1.0 if self.rng.random() < 0.5 else -1.0
        dyaw = sign * self.p.stick_turn_rad * float(np.exp(self.rng.normal(0.0, 0.1)))
        shift = np.array([self.rng.uniform(0.04, 0.08), self.rng.uniform(-0.05, 0.05), 0.0])
        lift = 0.04
        goal_palm = ends[k] + shift
        T = max(0.9, abs(dyaw) / 1.6 * self.speed / self.p.speed_m_s)
        t0, t1 = self.move(hand, goal_palm, T=T, bump=lift, t0=t_grasp)
        self.turns.append((t0, T, obj, yaw0, yaw0 + dyaw))
        self.event(t0, "motion_start", hand=hand, object=obj, kind="stick")
        self.event(t1, "motion_end", hand=hand, object=obj, kind="stick")
        t_rel = t1 + self.pause(0.6)
        self.grasps.append((tc - 0.05, t_rel, hand, obj, k))
        self.event(t_rel, "release", hand=hand, object=obj)
        self.carries.append((t0, t_rel, obj, hand, "stick"))
        # New stick pose: the grasp point moved by shift, yaw turned about it.
        g = np.asarray(GRASP_POINTS[obj][k])
        yaw1 = yaw0 + dyaw
        c, s = math.cos(yaw1), math.sin(yaw1)
        centre = goal_palm - np.array([c * g[0] - s * g[1], s * g[0] + c * g[1], g[2]])
        self.poses[obj] = np.array([centre[0], centre[1], self.poses[obj][2], yaw1])
        self.retract(hand, t_rel)
        self.t = self.free_at[hand] + self.pause()

    def point(self, obj):
        hand = self.hand_for(obj)
        sh = self.geo["shoulder"][hand]
        target = self.poses[obj][:3]
        d = target - sh
        n = float(np.linalg.norm(d))
        # The arm stretches towards the object but stops short of it (0.10 m away).
        tip = sh + d / n * min(0.92 * self.geo["reach"], n - 0.10)
        t0, t1 = self.move(hand, tip)
        hold = 1.0 + self.pause(0.5)
        self.move(hand, tip + [0.0, 0.0, 0.01], T=hold)
        self.event(t1, "highlight_start", hand=hand, object=obj, kind="point")
        self.event(t1 + hold, "highlight_end", hand=hand, object=obj, kind="point")
        self.highlights.append((t1, t1 + hold, obj, "point"))
        self.move(hand, self.rest[hand])
        self.t = self.free_at[hand] + self.pause()

    def shake(self, obj):
        hand = self.hand_for(obj, points=(self.grasp_world(obj, 0),))
        tc = self.approach(hand, self.grasp_world(obj, 0))
        self.event(tc, "grasp", hand=hand, object=obj)
        t_grasp = tc + self.pause(0.5)
        palm = self.pos[hand].copy()
        up = palm + [0.0, 0.0, 0.03]
        T = float(self.rng.uniform(1.0, 1.4))
        t0, _ = self.move(hand, up, T=0.3, t0=t_grasp)
        _, t2 = self.move(hand, up, T=T, shake=(float(self.rng.uniform(0.025, 0.04)),
                                                float(self.rng.uniform(2.5, 3.5))))
        _, t3 = self.move(hand, palm + [0.0, 0.0, 0.002], T=0.3)
        t_rel = t3 + self.pause(0.4)
        self.grasps.append((tc - 0.05, t_rel, hand, obj, 0))
        self.event(t0, "motion_start", hand=hand, object=obj, kind="shake")
        self.event(t3, "motion_end", hand=hand, object=obj, kind="shake")
        self.event(t0, "highlight_start", hand=hand, object=obj, kind="shake")
        self.event(t3, "highlight_end", hand=hand, object=obj, kind="shake")
        self.event(t_rel, "release", hand=hand, object=obj)
        self.carries.append((t0, t_rel, obj, hand, "shake"))
        self.highlights.append((t0, t3, obj, "shake"))
        self.retract(hand, t_rel)
        self.t = self.free_at[hand] + self.pause()

    def posture(self, label):
        hands = {"right_up": ["right"], "left_up": ["left"], "both_up": ["right", "left"]}[label]
        t_start = max([self.t] + [self.free_at[h] for h in HANDS])
        ends = []
        for h in hands:
            sh = self.geo["shoulder"][h]
            side = 0.06 if h == "right" else -0.06
            up = np.array([sh[0] - 0.08, sh[1] + side, sh[2] + 0.93 * self.geo["reach"]])
            T = max(0.8, float(np.linalg.norm(up - self.pos[h])) / (2.5 * self.speed))
            ends.append(self.move(h, up, T=T, t0=t_start)[1])
        t_up = max(ends)
        hold = float(self.rng.uniform(1.0, 1.5))
        for h in hands:
            self.move(h, self.pos[h] + [0.0, 0.0, -0.005], T=t_up + hold - self.free_at[h])
        self.event(t_up, "posture_start", kind=label)
        self.event(t_up + hold, "posture_end", kind=label)
        self.postures.append((t_up, t_up + hold, label))
        for h in hands:
            T = max(0.8, float(np.linalg.norm(self.rest[h] - self.pos[h])) / (2.5 * self.speed))
            self.move(h, self.rest[h], T=T, t0=t_up + hold)
        self.t = max(self.free_at[h] for h in hands) + self.pause()

    def tremor(self):
        out = {}
        for h in HANDS:
            k = 3
            amp = self.rng.normal(0.0, 1.0, (3, k)) * (self.p.tremor_m / math.sqrt(k))
            out[h] = (amp, self.rng.uniform(6.0, 10.0, k), self.rng.uniform(0, 2 * math.pi,
                                                                              (3, k)))
        return out


def _wrap(a: float) -> float:
    """Angle wrapped to the turn of least magnitude modulo pi/2 (a cube's symmetry)."""
    q = math.pi / 2
    return float((a + q / 2) % q - q / 2)


def sample_program(rng: np.random.Generator, *, stick: bool = False,
                   highlight: bool = True, posture: bool = True) -> list[tuple[str, str]]:
    """A demonstration's actions ``[(action, object), ...]``: optionally a highlight (point
    or shake) of the object to move, then the main action (stack one block on the other,
    or turn the stick), then optionally a command posture."""
    src = str(rng.choice(["red_block", "green_block"]))
    dst = "green_block" if src == "red_block" else "red_block"
    prog = []
    if highlight:
        prog.append((str(rng.choice(["point", "shake"])), "stick" if stick else src))
    prog.append(("stick", "stick") if stick else ("stack", f"{src}:{dst}"))
    if posture:
        prog.append((str(rng.choice(["right_up", "left_up", "both_up"])), ""))
    return prog


def plan_demonstration(params: TutorParams, placement: Placement,
                       program: list[tuple[str, str]], rng: np.random.Generator, *,
                       base_xy=None, start_s: float = 0.5,
                       end_rest_s: float = 0.8) -> TutorScript:
    """Plans one demonstration (a :class:`TutorScript`) of ``program``.

    Args:
        params: The tutor.
        placement: Initial object placement.
        program: ``[(action, object), ...]`` with action in :data:`ACTIONS`; ``stack``
            takes ``"src:dst"``, postures take ``""``.
        rng: The tutor's generator (per-demonstration variability, pauses, tremor).
        base_xy: Where the tutor stands (pelvis x, y); default: x of
            :data:`TUTOR_BASE_XY`, y in front of the blocks' midpoint (within +-0.12 m), as
            a person steps in front of the work -- the upright model cannot lean to reach
            across.
        start_s: Rest before the first action.
        end_rest_s: Rest after the last action.

    Raises:
        ValueError: an unknown action or object.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if base_xy is None:
        y_mid = 0.5 * (placement.poses["red_block"][1] + placement.poses["green_block"][1])
        base_xy = (TUTOR_BASE_XY[0], float(np.clip(y_mid, -0.12, 0.12)))
    pl = _Planner(params, placement, rng, base_xy)
    pl.t = float(start_s)
    for action, obj in program:
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r}; expected one of {ACTIONS}")
        if action == "stack":
            src, _, dst = obj.partition(":")
            if src not in OBJECTS or dst not in OBJECTS or src == dst:
                raise ValueError(f"stack needs 'src:dst' of two objects, got {obj!r}")
            pl.stack(src, dst)
        elif action == "stick":
            pl.stick()
        elif action in ("point", "shake"):
            if obj not in OBJECTS:
                raise ValueError(f"unknown object {obj!r}; expected one of {OBJECTS}")
            getattr(pl, action)(obj)
        else:
            pl.posture(action)
    duration = max([pl.t] + list(pl.free_at.values())) + end_rest_s
    tremor = pl.tremor()
    pl.events.sort(key=lambda e: e["t"])
    return TutorScript(params=params, placement=placement, base_xy=tuple(map(float, base_xy)),
                       duration_s=float(duration),
                       moves=pl.moves, rest=pl.rest, grasps=pl.grasps, turns=pl.turns,
                       events=pl.events, carries=pl.carries, postures=pl.postures,
                       highlights=pl.highlights, tremor=tremor, program=list(program))
