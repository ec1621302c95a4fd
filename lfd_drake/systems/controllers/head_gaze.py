"""Head servo to the virtual gaze point (seed 003, §III-D)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.tutoring.attention import HeadGeometry, look_at

__all__ = ["HeadGazeServo"]


class HeadGazeServo(LeafSystem):
    """Pan and tilt targets that centre the gaze point in the head camera.

    Each period the target moves towards :func:`lfd_drake.learning.tutoring.attention.
    look_at` of ``gaze_point`` (pan about world z from ``geometry.base_yaw``, positive tilt
    looking down, both within the joint limits of ``geometry``) by at most
    ``max_speed_rad_s * period`` per joint: a rate-limited reference for the head's PD
    control. A non-finite gaze point holds the target. ``head_state_targets`` is
    ``[pan, tilt, pan_rate, tilt_rate]`` (the rates of the last step), the layout of a
    desired-state input.

    .. pydrake_system::

        name: HeadGazeServo
        input_ports:
        - gaze_point
        output_ports:
        - head_targets
        - head_state_targets

    Args:
        geometry: :class:`~lfd_drake.learning.tutoring.attention.HeadGeometry`.
        max_speed_rad_s: Speed limit of the targets (rad/s).
        period: Update period (s).
        initial: Initial ``(pan, tilt)``.
        offset_s: Time of the update after each frame (0.004 s: the tracker updates at
            offset 0, and all discrete updates at one instant read the state from before
            it, so a chain of stages at the same offset would add a frame of delay per
            stage; staggered by 1 ms each, every stage sees the frame of its own tick).
    """

    def __init__(self, geometry: HeadGeometry | None = None, max_speed_rad_s: float = 1.5,
                 period: float = 1.0 / 30.0, initial=(0.0, 0.5),
                 offset_s: float = 0.004):
        LeafSystem.__init__(self)
        self.geometry = geometry if geometry is not None else HeadGeometry()
        if not max_speed_rad_s > 0.0 or not period > 0.0:
            raise ValueError(f"max_speed_rad_s and period must be > 0, got "
                             f"{max_speed_rad_s!r}, {period!r}")
        self._step = float(max_speed_rad_s) * float(period)
        self._period = float(period)
        lo, hi = self.geometry.pan_limits
        tlo, thi = self.geometry.tilt_limits
        x0 = np.array([min(max(initial[0], lo), hi), min(max(initial[1], tlo), thi), 0.0, 0.0])
        self._state = self.DeclareDiscreteState(x0)
        self._gaze = self.DeclareVectorInputPort("gaze_point", 3)
        self.DeclarePeriodicDiscreteUpdateEvent(period, float(offset_s), self._update)
        tick = {self.xd_ticket()}
        self.DeclareVectorOutputPort("head_targets", 2, self._calc_targets, tick)
        self.DeclareVectorOutputPort("head_state_targets", 4, self._calc_state, tick)

    def _calc_targets(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:2])

    def _calc_state(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value())

    def _update(self, context, discrete_state):
        s = np.array(context.get_discrete_state(self._state).get_value())
        g = np.asarray(self._gaze.Eval(context), dtype=float)
        if np.isfinite(g).all():
            pan, tilt = look_at(g.tolist(), self.geometry)
            d = [min(max(pan - s[0], -self._step), self._step),
                 min(max(tilt - s[1], -self._step), self._step)]
            s[:2] = [s[0] + d[0], s[1] + d[1]]
            s[2:] = [d[0] / self._period, d[1] / self._period]
        else:
            s[2:] = 0.0
        if not math.isfinite(s[0] + s[1]):
            s[:] = 0.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)
