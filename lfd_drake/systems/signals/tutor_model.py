"""The kinematic tutor model as a model-based filter of the tracked hands (seed 003,
§III-A)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.tutoring.objects import OBJECTS
from lfd_drake.learning.tutoring.tutor_model import TutorModel, TutorModelParams
from lfd_drake.systems.signals.core_state import CoreStateSystem

__all__ = ["TutorModelFilter"]


class TutorModelFilter(CoreStateSystem):
    """Tutor head and hands through the kinematic arm model (IK with joint and joint-speed
    limits), with the grasp axes aligned to nearby objects' major axes.

    The periodic update applies :meth:`lfd_drake.learning.tutoring.tutor_model.
    TutorModel.update` to the model state in the Context. A hand that is NaN (occluded,
    not tracked) or absurd is interpolated by the arm's own decaying joint motion and
    ``fault`` is 1 for that tick when a sample was absurd or inf; outputs stay finite.

    .. pydrake_system::

        name: TutorModelFilter
        input_ports:
        - tutor
        - memory_poses
        output_ports:
        - tutor_filtered
        - grasp_axes
        - fault

    ``tutor``: 9 (head, right hand, left hand, world; NaN where not tracked).
    ``memory_poses``: 4n from :class:`~lfd_drake.systems.signals.object_memory.ObjectMemory`
    (optional: unconnected, no grasp-axis alignment). ``tutor_filtered``: 9, same layout.
    ``grasp_axes``: 6 (the right and the left hand's grasp axis, unit vectors).

    Args:
        params: :class:`~lfd_drake.learning.tutoring.tutor_model.TutorModelParams`
            (``tutor_yaw``: the direction the tutor faces).
        period: Update period (s).
        n_objects: Number of objects in ``memory_poses``.
        offset_s: Time of the update after each frame (0.001 s: the tracker updates at
            offset 0, and all discrete updates at one instant read the state from before
            it, so a chain of stages at the same offset would add a frame of delay per
            stage; staggered by 1 ms each, every stage sees the frame of its own tick).
    """

    def __init__(self, params: TutorModelParams | None = None, period: float = 1.0 / 30.0,
                 n_objects: int = len(OBJECTS),
                 offset_s: float = 0.001):
        LeafSystem.__init__(self)
        self.core = TutorModel(params, period, n_objects)
        self._state = self.DeclareDiscreteState(self.core.initial_state())
        self._tutor = self.DeclareVectorInputPort("tutor", 9)
        self._poses = self.DeclareVectorInputPort("memory_poses", 4 * self.core.n_objects)
        self.DeclarePeriodicDiscreteUpdateEvent(period, float(offset_s), self._update)
        tick = {self.xd_ticket()}
        self.DeclareVectorOutputPort("tutor_filtered", 9, self._calc(self.core.filtered), tick)
        self.DeclareVectorOutputPort("grasp_axes", 6, self._calc(self.core.grasp_axes), tick)
        self.DeclareVectorOutputPort("fault", 1, self._calc(
            lambda s: np.array([self.core.fault(s)])), tick)

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value()
        poses = self._poses.Eval(context) if self._poses.HasValue(context) else None
        new = self.core.update(s, self._tutor.Eval(context), poses)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
