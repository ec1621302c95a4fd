"""Posture commands from the tutor's hands relative to the head (seed 003, §III-B)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.tutoring.posture import POSTURES, PostureParams, PostureRecognizer

__all__ = ["POSTURES", "PostureCommandRecognizer"]


class PostureCommandRecognizer(LeafSystem):
    """The debounced posture command: 0 none, 1 right_up, 2 left_up, 3 both_up.

    The periodic update applies :meth:`lfd_drake.learning.tutoring.posture.
    PostureRecognizer.update` to its state in the Context. Connect either the tracker's
    raw ``tutor`` or the tutor model's ``tutor_filtered`` (same layout). An untracked (NaN)
    hand keeps its last state, an untracked head holds the posture.

    .. pydrake_system::

        name: PostureCommandRecognizer
        input_ports:
        - tutor
        output_ports:
        - posture

    Args:
        params: :class:`~lfd_drake.learning.tutoring.posture.PostureParams`.
        period: Update period (s).
        offset_s: Time of the update after each frame (0.002 s: the tracker updates at
            offset 0, and all discrete updates at one instant read the state from before
            it, so a chain of stages at the same offset would add a frame of delay per
            stage; staggered by 1 ms each, every stage sees the frame of its own tick).
    """

    def __init__(self, params: PostureParams | None = None, period: float = 1.0 / 30.0,
                 offset_s: float = 0.002):
        LeafSystem.__init__(self)
        self.core = PostureRecognizer(params, period)
        self._state = self.DeclareDiscreteState(self.core.initial_state())
        self._tutor = self.DeclareVectorInputPort("tutor", 9)
        self.DeclarePeriodicDiscreteUpdateEvent(period, float(offset_s), self._update)
        self.DeclareVectorOutputPort("posture", 1, self._calc, {self.xd_ticket()})

    def _calc(self, context, output):
        output.SetFromVector([float(self.core.posture(
            context.get_discrete_state(self._state).get_value()))])

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value()
        y = np.asarray(self._tutor.Eval(context), dtype=float)
        y = np.where(np.isinf(y), np.nan, y)  # inf: not tracked, like NaN
        discrete_state.get_mutable_vector(self._state).SetFromVector(self.core.update(s, y))
