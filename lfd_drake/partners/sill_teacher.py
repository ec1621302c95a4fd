"""The teacher of the aliased container (``container_sill``), as pure numpy logic.

In the sill box (``models/gen_container_aliased.py``) a low sill runs across the floor in
front of the hole; a ball resting against it cannot climb it at a moderate tilt, it hops it
only with a run-up. The teacher (who sees the ball, as in the paper's footnote 1) therefore:

* ``back`` (the first phase): tilts the box by ``tilt_back`` so that the ball rolls away
  from the hole, to the opposite (-y) wall;
* ``run``: once the ball is within 6 mm of that wall, tilts by ``tilt_run`` towards the
  hole: the ball rolls back *through its own start* and hops the sill. If it fails (it
  rolls back 1 cm from the furthest point of the run while still in front of the sill),
  ``back`` again;
* ``along wall``: once the ball is behind the sill (in the hole's strip along the +y wall),
  the paper's teacher (:class:`~lfd_drake.partners.haptic_teacher.TeacherLaw`): tilt
  towards the hole's wall and roll the ball along it into the hole;
* ``done`` once the ball has left the box.

So the same ball position -- the same wrench -- needs opposite commands: tilt away from the
hole at the start, tilt towards it (or hold) when the ball passes there in the run. This is
the condition of the GMRa claim ("the same sensory input requires different actions"),
which the paper's box lacks (there the commanded tilt is a function of the ball position).

In the ``run`` phase the teacher's along-wall ``direction`` slot holds the furthest
``y`` the ball reached in the run (the teacher's memory; its sign has no meaning there).
Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_drake.partners.haptic_teacher import (
    BALL_R,
    FLOOR_TOP,
    INNER_HALF,
    PHASE_ALONG_WALL,
    PHASE_DONE,
    TeacherLaw,
    TeacherParams,
)

__all__ = ["PHASE_BACK", "PHASE_RUN", "SILL_FRONT_Y", "SILL_BACK_Y", "SillTeacherLaw",
           "SillTeacherParams"]

#: Phases of the sill teacher (output ``phase``): ``back`` is 0 (the first phase, where the
#: paper's teacher has ``to wall``), ``along wall`` 1 and ``done`` 2 as the paper's teacher,
#: ``run`` 3.
PHASE_BACK, PHASE_RUN = 0, 3
#: Front and back faces of the sill (y, container frame, m): ``models/gen_container_aliased``
#: (centre 0.04 m, width 0.01 m).
SILL_FRONT_Y, SILL_BACK_Y = 0.035, 0.045
#: The ball counts as at the back (-y) wall within this distance (m), as the paper's teacher
#: counts it at the hole's wall.
AT_WALL_M = 0.006
#: A run has failed once the ball is this far back from its furthest point (m).
RUN_FAILED_M = 0.01


@dataclass
class SillTeacherParams(TeacherParams):
    """:class:`~lfd_drake.partners.haptic_teacher.TeacherParams` plus the two tilts of the
    run-up (rad): ``tilt_back`` away from the hole, ``tilt_run`` towards it."""

    tilt_back: float = 0.16
    tilt_run: float = 0.2

    def __post_init__(self):
        super().__post_init__()
        self.tilt_back, self.tilt_run = float(self.tilt_back), float(self.tilt_run)

    @classmethod
    def sample(cls, rng: np.random.Generator) -> SillTeacherParams:
        """A human's variability between demonstrations (the paper's teacher's draws, then
        the run-up's)."""
        base = TeacherParams.sample(rng)
        return cls(tilt_wall=base.tilt_wall, tilt_along=base.tilt_along, gain=base.gain,
                   max_rate=base.max_rate, tilt_back=rng.uniform(0.13, 0.19),
                   tilt_run=rng.uniform(0.18, 0.22))


class SillTeacherLaw(TeacherLaw):
    """The sill teacher's decisions (module docstring); the hole must be against the +y
    wall, the sill across the floor in front of it. Same arguments as
    :class:`~lfd_drake.partners.haptic_teacher.TeacherLaw`, with ``params`` a
    :class:`SillTeacherParams`.

    Raises:
        ValueError: the hole is not against the +y wall, or ``params`` lacks the run-up.
    """

    def __init__(self, params: SillTeacherParams, period: float, *args, **kwargs):
        super().__init__(params, period, *args, **kwargs)
        if (self.axis, self.sign) != (1, 1.0):
            raise ValueError(f"the sill box has its hole against the +y wall, got the wall "
                             f"(axis {self.axis}, sign {self.sign:+.0f})")
        if not isinstance(params, SillTeacherParams):
            raise ValueError(f"params must be SillTeacherParams, got {type(params).__name__}")

    def next_phase(self, phase: int, direction: float, p_ball) -> tuple[int, float]:
        p = p_ball
        out = p[2] < FLOOR_TOP - 0.5 * BALL_R or np.max(np.abs(p[:2])) > INNER_HALF + 0.01
        if out:
            return PHASE_DONE, direction
        if phase == PHASE_DONE:
            return phase, direction
        if p[1] > SILL_BACK_Y:  # behind the sill: the paper's teacher
            # the pocket is the hole's wall strip: the paper's along-wall rule (roll towards
            # the hole whenever the ball is beyond its span), never its "to wall" (a ball
            # hopping the sill is briefly more than 2 cm from the wall)
            direction = 0.0 if phase != PHASE_ALONG_WALL else direction
            rel = self.hole[0] - p[0]
            if abs(rel) > self.hole_half:
                direction = 1.0 if rel > 0 else -1.0
            return PHASE_ALONG_WALL, direction
        if phase == PHASE_ALONG_WALL:  # back in front of the sill
            return PHASE_BACK, 0.0
        if phase == PHASE_BACK and p[1] < -(INNER_HALF - BALL_R) + AT_WALL_M:
            return PHASE_RUN, float(p[1])
        if phase == PHASE_RUN:
            furthest = max(direction, float(p[1]))
            if p[1] < furthest - RUN_FAILED_M:
                return PHASE_BACK, 0.0
            return PHASE_RUN, furthest
        return phase, direction

    def target_tilt(self, phase: int, direction: float) -> tuple[float, float]:
        # roll > 0 sends the ball to -y, roll < 0 to +y (the paper's teacher's convention)
        if phase == PHASE_BACK:
            return self.params.tilt_back, 0.0
        if phase == PHASE_RUN:
            return -self.params.tilt_run, 0.0
        return super().target_tilt(phase, direction)
