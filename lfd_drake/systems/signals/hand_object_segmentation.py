"""Hand--object correlation f and the two-threshold segmentation (seed 003, §III-C,
eqs. (1)--(6))."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.tutoring.hand_object import HandObjectSegmentation, SegmentationParams
from lfd_drake.learning.tutoring.objects import OBJECTS
from lfd_drake.systems.signals.core_state import CoreStateSystem

__all__ = ["HandObjectSegmenter"]


class HandObjectSegmenter(CoreStateSystem):
    """f of eq. (2) for every hand and object pair, and the start/end-threshold flags.

    The periodic update applies :meth:`lfd_drake.learning.tutoring.hand_object.
    HandObjectSegmentation.update` to its state in the Context. A non-finite or absurd
    hand or object holds the f and flags of its pairs and raises ``fault``; the next good
    sample continues.

    .. pydrake_system::

        name: HandObjectSegmenter
        input_ports:
        - tutor_filtered
        - memory_poses
        - memory_velocities
        output_ports:
        - f
        - active
        - fault

    ``f``, ``active``: 2n (right hand x objects in ``OBJECTS`` order, then left hand).

    Args:
        mode: ``"nearest"`` (the paper's nearest points), ``"centre"`` (centre-point
            velocities, the baseline) or ``"distance"`` (f = f1 alone).
        params: :class:`~lfd_drake.learning.tutoring.hand_object.SegmentationParams`.
        period: Update period (s).
        n_objects: Number of objects.
        offset_s: Time of the update after each frame (0.002 s: the tracker updates at
            offset 0, and all discrete updates at one instant read the state from before
            it, so a chain of stages at the same offset would add a frame of delay per
            stage; staggered by 1 ms each, every stage sees the frame of its own tick).
    """

    def __init__(self, mode: str = "nearest", params: SegmentationParams | None = None,
                 period: float = 1.0 / 30.0, n_objects: int = len(OBJECTS),
                 offset_s: float = 0.002):
        LeafSystem.__init__(self)
        self.core = HandObjectSegmentation(mode, params, period, n_objects)
        n = self.core.n_objects
        self._state = self.DeclareDiscreteState(self.core.initial_state())
        self._tutor = self.DeclareVectorInputPort("tutor_filtered", 9)
        self._poses = self.DeclareVectorInputPort("memory_poses", 4 * n)
        self._vel = self.DeclareVectorInputPort("memory_velocities", 4 * n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, float(offset_s), self._update)
        tick = {self.xd_ticket()}
        self.DeclareVectorOutputPort("f", 2 * n, self._calc(self.core.f), tick)
        self.DeclareVectorOutputPort("active", 2 * n, self._calc(self.core.active), tick)
        self.DeclareVectorOutputPort("fault", 1, self._calc(
            lambda s: np.array([self.core.fault(s)])), tick)

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value()
        new = self.core.update(s, self._tutor.Eval(context), self._poses.Eval(context),
                               self._vel.Eval(context))
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
