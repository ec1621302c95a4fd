"""The simulated haptic teacher of the container-emptying task, as pure numpy logic.

The teacher sees the ball and feels the compensated wrench (paper's footnote 1): take the
ball to the wall adjacent to the hole, then roll it along this wall to the hole. The hole
lies against one wall, away from the corners, so a ball that reaches the wall on one side
of the hole is rolled one way and a ball on the other side the opposite way -- the task's
two solution branches. The teacher sets a target tilt of the box relative to its initial
level orientation:

* ``to wall``: tilt ``tilt_wall`` about the wall's in-plane axis so that the hole's wall
  goes down (for the +y wall: roll ``-tilt_wall`` about x);
* ``along wall``: additionally tilt ``tilt_along`` so that the side of the wall towards
  the hole goes down (for the +y wall: pitch ``+-tilt_along`` about y, towards the hole
  from the ball's side). The direction is chosen from the seen ball position when the
  phase starts and re-chosen whenever the ball is beyond the hole's span along the wall
  (it rolled past the hole), so an overshoot is rolled back;
* ``done`` once the ball has left the box: no motion.

Phase changes: to-wall -> along-wall once the ball is within 6 mm of the wall, back if it
leaves the wall by more than 2 cm. The box's angular-velocity command is ``gain * error``
clipped at ``max_rate`` plus a low-passed hand tremor (:meth:`TeacherLaw.rate_command`).

:class:`TeacherLaw` holds these decisions; the LeafSystem
:class:`lfd_drake.systems.partners.haptic_teacher.HapticTeacher` adds the kinematics
(orientation error, Jacobian solve). Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "BALL_R",
    "FLOOR_TOP",
    "HOLE_SIDE",
    "HOLE_XY",
    "INNER_HALF",
    "PHASE_ALONG_WALL",
    "PHASE_DONE",
    "PHASE_TO_WALL",
    "TeacherLaw",
    "TeacherParams",
    "hole_wall",
]

#: Teacher phases (output ``phase``).
PHASE_TO_WALL, PHASE_ALONG_WALL, PHASE_DONE = 0, 1, 2

#: Container geometry seen by the teacher (inner half-width, floor top, ball radius, hole
#: side, hole centre in the container frame: against the middle of the +y wall).
INNER_HALF = 0.1
FLOOR_TOP = 0.005
BALL_R = 0.018
HOLE_SIDE = 0.05
HOLE_XY = (0.0, 0.075)


@dataclass
class TeacherParams:
    """Per-demonstration parameters of the teacher (seeded draws).

    Attributes:
        tilt_wall: Tilt towards the wall adjacent to the hole (rad).
        tilt_along: Tilt along that wall towards the hole (rad).
        gain: Orientation P gain (1/s).
        max_rate: Largest box angular speed (rad/s).
        tremor: Standard deviation of the hand tremor on the commanded rate (rad/s),
            low-passed with time constant ``tremor_tau`` (s).
    """

    tilt_wall: float = 0.16
    tilt_along: float = 0.16
    gain: float = 2.5
    max_rate: float = 0.35
    tremor: float = 0.01
    tremor_tau: float = 0.1

    def __post_init__(self):
        for name in ("tilt_wall", "tilt_along", "gain", "max_rate", "tremor", "tremor_tau"):
            setattr(self, name, float(getattr(self, name)))

    @classmethod
    def sample(cls, rng: np.random.Generator) -> TeacherParams:
        """A human's variability between demonstrations."""
        return cls(tilt_wall=rng.uniform(0.13, 0.19), tilt_along=rng.uniform(0.13, 0.19),
                   gain=rng.uniform(2.0, 3.0), max_rate=rng.uniform(0.3, 0.4))


def hole_wall(hole_xy, inner_half: float = INNER_HALF) -> tuple[int, float]:
    """The wall a hole is adjacent to: ``(axis, sign)`` of its outward normal.

    The wall is the one nearest to the hole centre (axis 0: an x wall, 1: a y wall), e.g.
    ``(1, +1.0)`` for a hole against the +y wall.
    """
    h = np.asarray(hole_xy, dtype=float).reshape(2)
    gaps = inner_half - np.abs(h)
    axis = int(np.argmin(gaps))
    return axis, (1.0 if h[axis] >= 0 else -1.0)


class TeacherLaw:
    """The teacher's decisions, stateless: the caller keeps phase, direction and tremor.

    Args:
        params: :class:`TeacherParams`.
        period: Control period (s), for the tremor filter.
        hole_xy: Hole centre in the container frame (m); its wall by :func:`hole_wall`.
        hole_side: Side of the square hole (m).
    """

    def __init__(self, params: TeacherParams, period: float, hole_xy=HOLE_XY,
                 hole_side: float = HOLE_SIDE):
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self.params = params
        self.period = float(period)
        self.hole = np.asarray(hole_xy, dtype=float).reshape(2)
        self.hole_half = 0.5 * float(hole_side)
        self.axis, self.sign = hole_wall(self.hole)

    def next_phase(self, phase: int, direction: float, p_ball) -> tuple[int, float]:
        """Phase and along-wall direction (+-1, 0 unset) after seeing the ball at ``p_ball``
        (container frame, m)."""
        p = p_ball
        wall_pos = INNER_HALF - BALL_R
        out = p[2] < FLOOR_TOP - 0.5 * BALL_R or np.max(np.abs(p[:2])) > INNER_HALF + 0.01
        coord = self.sign * p[self.axis]        # towards the hole's wall
        rel = self.hole[1 - self.axis] - p[1 - self.axis]  # along it, to the hole
        if out:
            phase = PHASE_DONE
        elif phase == PHASE_TO_WALL and coord > wall_pos - 0.006:
            phase = PHASE_ALONG_WALL
            direction = 1.0 if rel >= 0 else -1.0
        elif phase == PHASE_ALONG_WALL and coord < wall_pos - 0.02:
            phase = PHASE_TO_WALL
        if phase == PHASE_ALONG_WALL and abs(rel) > self.hole_half:
            direction = 1.0 if rel > 0 else -1.0  # beyond the hole's span: roll towards it
        return phase, direction

    def target_tilt(self, phase: int, direction: float) -> tuple[float, float]:
        """``(roll, pitch)`` of the target box orientation relative to the initial one."""
        prm = self.params
        down = np.zeros(2)  # in-plane direction the box floor should slope down towards
        down[self.axis] = self.sign * prm.tilt_wall
        if phase == PHASE_ALONG_WALL:
            down[1 - self.axis] = direction * prm.tilt_along
        # pitch > 0 sends the ball to +x, roll < 0 to +y
        return -down[1], down[0]

    def rate_command(self, angle: float, axis, tremor, noise) -> tuple[np.ndarray, np.ndarray]:
        """Box angular velocity for an orientation error ``angle * axis`` (angle-axis of
        ``R_target R_WC^T``): ``gain * error`` clipped at ``max_rate``, plus the tremor.

        Args:
            angle, axis: Orientation error.
            tremor: ``(3,)`` low-passed tremor before this tick.
            noise: ``(3,)`` standard normal draws for this tick.

        Returns:
            ``(w, tremor_new)``: commanded rate (world frame) and the new tremor.
        """
        prm = self.params
        w_des = prm.gain * angle * axis
        speed = np.linalg.norm(w_des)
        if speed > prm.max_rate:
            w_des *= prm.max_rate / speed
        h = self.period
        a = h / (prm.tremor_tau + h)
        tremor = np.array(tremor, dtype=float)
        tremor += a * (prm.tremor * np.sqrt(2 * prm.tremor_tau / h) * noise - tremor)
        return w_des + tremor, tremor
