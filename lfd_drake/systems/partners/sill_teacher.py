"""The haptic teleoperator of the aliased container (``container_sill``) as a LeafSystem."""

from __future__ import annotations

from lfd_drake.partners.haptic_teacher import HOLE_SIDE, HOLE_XY
from lfd_drake.partners.sill_teacher import SillTeacherLaw, SillTeacherParams
from lfd_drake.systems.partners.haptic_teacher import HapticTeacher

__all__ = ["SillTeacher"]


class SillTeacher(HapticTeacher):
    """:class:`~lfd_drake.systems.partners.haptic_teacher.HapticTeacher` (same kinematics,
    ports, state and arguments) deciding by
    :class:`~lfd_drake.partners.sill_teacher.SillTeacherLaw`: back the ball up, let it run
    back over the sill, then roll it along the hole's wall.

    .. pydrake_system::

        name: SillTeacher
        input_ports:
        - plant_state
        - felt_wrench
        output_ports:
        - joint_velocity
        - phase
    """

    def __init__(self, plant, arm, container_frame, ball_body, params: SillTeacherParams,
                 period: float, rng, hole_xy=HOLE_XY, hole_side: float = HOLE_SIDE,
                 **kwargs):
        super().__init__(plant, arm, container_frame, ball_body, params, period, rng,
                         hole_xy=hole_xy, hole_side=hole_side, **kwargs)
        self.law = SillTeacherLaw(params, period, hole_xy, hole_side)
