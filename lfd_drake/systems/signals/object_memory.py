"""The Persistent Object Memory as a LeafSystem (seed 003, §II-A)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.tutoring.memory import MemoryParams
from lfd_drake.learning.tutoring.memory import ObjectMemory as MemoryCore
from lfd_drake.learning.tutoring.objects import OBJECTS
from lfd_drake.systems.signals.core_state import CoreStateSystem

__all__ = ["ObjectMemory"]


class ObjectMemory(CoreStateSystem):
    """Filtered object poses, velocities and confidences from the scene tracker.

    A periodic update (``period``, the tracker's 1/30 s) applies
    :meth:`lfd_drake.learning.tutoring.memory.ObjectMemory.update` to the state vector in
    the Context: median + low-pass filtering, velocities, confidence decay, freezing. A NaN
    object (a missed frame) updates nothing but its age; an inf or absurd pose is rejected
    and raises ``fault`` for that tick. Outputs are finite at all times (zeros and
    confidence 0 for an object never seen).

    .. pydrake_system::

        name: ObjectMemory
        input_ports:
        - objects
        - freeze (optional)
        output_ports:
        - memory_poses
        - memory_velocities
        - confidence
        - fault

    ``objects``: 4n (x, y, z, yaw per object in ``OBJECTS`` order, NaN = missed).
    ``freeze``: n, > 0.5 freezes object i (unconnected: none). ``memory_poses``: 4n, yaw in
    (-pi, pi]; ``memory_velocities``: 4n (vx, vy, vz, yaw rate); ``confidence``: n in [0, 1].

    Args:
        n_objects: Number of objects.
        params: :class:`~lfd_drake.learning.tutoring.memory.MemoryParams`.
        period: Update period (s).
        offset_s: Time of the update after each frame (0.001 s: the tracker updates at
            offset 0, and all discrete updates at one instant read the state from before
            it, so a chain of stages at the same offset would add a frame of delay per
            stage; staggered by 1 ms each, every stage sees the frame of its own tick).
    """

    def __init__(self, n_objects: int = len(OBJECTS), params: MemoryParams | None = None,
                 period: float = 1.0 / 30.0,
                 offset_s: float = 0.001):
        LeafSystem.__init__(self)
        self.core = MemoryCore(n_objects, params, period)
        n = self.core.n_objects
        self._n = n
        self._state = self.DeclareDiscreteState(self.core.initial_state())
        self._objects = self.DeclareVectorInputPort("objects", 4 * n)
        self._freeze = self.DeclareVectorInputPort("freeze", n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, float(offset_s), self._update)
        tick = {self.xd_ticket()}
        self.DeclareVectorOutputPort("memory_poses", 4 * n, self._calc(self.core.poses), tick)
        self.DeclareVectorOutputPort("memory_velocities", 4 * n,
                                     self._calc(self.core.velocities), tick)
        self.DeclareVectorOutputPort("confidence", n, self._calc(self.core.confidence), tick)
        self.DeclareVectorOutputPort("fault", 1, self._calc(
            lambda s: np.array([self.core.fault(s)])), tick)

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value()
        freeze = self._freeze.Eval(context) if self._freeze.HasValue(context) else None
        new = self.core.update(s, self._objects.Eval(context), freeze)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
