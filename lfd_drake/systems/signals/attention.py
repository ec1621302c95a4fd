"""Object saliency, the sorted attention list and the gaze point of eq. (7) (seed 003,
§III-D)."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.tutoring.attention import Attention as AttentionCore
from lfd_drake.learning.tutoring.attention import AttentionParams
from lfd_drake.learning.tutoring.objects import OBJECTS
from lfd_drake.systems.signals.core_state import CoreStateSystem

__all__ = ["Attention"]


class Attention(CoreStateSystem):
    """Saliency per object, the ranking with hysteresis and the virtual gaze point.

    The periodic update applies :meth:`lfd_drake.learning.tutoring.attention.Attention.
    update` to its state in the Context. Non-finite inputs leave the affected objects'
    saliencies to decay and hold the gaze point; outputs stay finite.

    .. pydrake_system::

        name: Attention
        input_ports:
        - memory_poses
        - confidence
        - tutor_filtered
        - f
        - head_pose
        - head_weight (optional)
        output_ports:
        - saliency
        - ranking
        - gaze_point

    ``memory_poses`` (4n), ``confidence`` (n) from the object memory; ``tutor_filtered``
    (9); ``f`` (2n) from the hand--object segmenter; ``head_pose`` (2: the robot's
    head_pan, head_tilt); ``head_weight`` (1: w_head of eq. (7); unconnected:
    ``params.w_head``). ``ranking``: object indices, most salient first; ``gaze_point``:
    3, world.

    Args:
        params: :class:`~lfd_drake.learning.tutoring.attention.AttentionParams` (its
            ``head`` is the camera geometry).
        period: Update period (s).
        n_objects: Number of objects.
        offset_s: Time of the update after each frame (0.003 s: the tracker updates at
            offset 0, and all discrete updates at one instant read the state from before
            it, so a chain of stages at the same offset would add a frame of delay per
            stage; staggered by 1 ms each, every stage sees the frame of its own tick).
    """

    def __init__(self, params: AttentionParams | None = None, period: float = 1.0 / 30.0,
                 n_objects: int = len(OBJECTS),
                 offset_s: float = 0.003):
        LeafSystem.__init__(self)
        self.core = AttentionCore(params, period, n_objects)
        n = self.core.n_objects
        self._state = self.DeclareDiscreteState(self.core.initial_state())
        self._poses = self.DeclareVectorInputPort("memory_poses", 4 * n)
        self._conf = self.DeclareVectorInputPort("confidence", n)
        self._tutor = self.DeclareVectorInputPort("tutor_filtered", 9)
        self._f = self.DeclareVectorInputPort("f", 2 * n)
        self._head = self.DeclareVectorInputPort("head_pose", 2)
        self._w_head = self.DeclareVectorInputPort("head_weight", 1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, float(offset_s), self._update)
        tick = {self.xd_ticket()}
        self.DeclareVectorOutputPort("saliency", n, self._calc(self.core.saliency), tick)
        self.DeclareVectorOutputPort("ranking", n, self._calc(self.core.ranking), tick)
        self.DeclareVectorOutputPort("gaze_point", 3, self._calc(self.core.gaze), tick)

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value()
        w = float(self._w_head.Eval(context)[0]) if self._w_head.HasValue(context) else None
        new = self.core.update(s, self._poses.Eval(context), self._conf.Eval(context),
                               self._tutor.Eval(context), self._f.Eval(context),
                               self._head.Eval(context), w)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
