"""The sequence layer as a LeafSystem (seed 003, §II-C).

Wraps :class:`lfd_drake.learning.primitives.sequence.SequenceLayer`: every ``period`` it
turns the rising edges of the tutor's posture code into external events and the set flags
of the ``events`` input into internal ones, and steps the state machine. The machine's
state lives in the Context (discrete state: state index, mode index, frozen, confirmed
count, tried-anyway, refrained, last posture code); the Python object is rebuilt from it
at each tick, so a cloned Context replays identically.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from lfd_drake.learning.primitives.sequence import EVENTS, MODES, STATES, SequenceLayer

__all__ = ["POSTURE_EVENTS", "SequenceLayerSystem"]

#: Posture code (part 1's recogniser: 0 none, 1 right_up, 2 left_up, 3 both_up) -> event.
POSTURE_EVENTS = {1: "right_up", 2: "left_up", 3: "both_up"}


class SequenceLayerSystem(LeafSystem):
    """Event-driven interaction cycle with a ``state`` output.

    .. pydrake_system::

        name: SequenceLayerSystem
        input_ports:
        - posture
        - events
        output_ports:
        - state
        - mode
        - frozen
        - gaze_at_tutor

    ``posture`` (1): the tutor's posture code; a change to a non-zero code fires its event
    once. ``events`` (len(EVENTS)): internal event flags (> 0.5 fires that event this
    tick); the posture slots of this vector are ignored. ``state``: index into
    :data:`STATES`; ``mode``: index into :data:`MODES`; ``frozen``, ``gaze_at_tutor``: 0/1.
    A NaN posture is read as "none" (a dropout holds no command).

    Args:
        period: Update period (s).
    """

    def __init__(self, period: float = 0.01):
        LeafSystem.__init__(self)
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self._posture = self.DeclareVectorInputPort("posture", 1)
        self._events = self.DeclareVectorInputPort("events", len(EVENTS))
        self._state = self.DeclareDiscreteState(np.zeros(7))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("state", 1, self._out(0), {self.xd_ticket()})
        self.DeclareVectorOutputPort("mode", 1, self._out(1), {self.xd_ticket()})
        self.DeclareVectorOutputPort("frozen", 1, self._out(2), {self.xd_ticket()})
        self.DeclareVectorOutputPort("gaze_at_tutor", 1, self._gaze, {self.xd_ticket()})

    @staticmethod
    def _machine(s) -> SequenceLayer:
        m = SequenceLayer()
        m.state, m.mode = STATES[int(s[0])], MODES[int(s[1])]
        m.frozen, m.n_confirmed = bool(s[2] > 0.5), int(s[3])
        m.tried_anyway, m.refrained = bool(s[4] > 0.5), bool(s[5] > 0.5)
        return m

    def _out(self, i):
        def calc(context, output: BasicVector):
            output.SetAtIndex(0, context.get_discrete_state(self._state).GetAtIndex(i))
        return calc

    def _gaze(self, context, output):
        s = context.get_discrete_state(self._state).get_value()
        output.SetAtIndex(0, float(self._machine(s).gaze_at_tutor))

    def _update(self, context, discrete_state):
        s = np.array(context.get_discrete_state(self._state).get_value())
        m = self._machine(s)
        events = []
        code = float(self._posture.Eval(context)[0]) if self._posture.HasValue(context) else 0.0
        code = int(round(code)) if np.isfinite(code) else 0
        if code != int(s[6]) and code in POSTURE_EVENTS:
            events.append(POSTURE_EVENTS[code])
        if self._events.HasValue(context):
            flags = self._events.Eval(context)
            events += [ev for ev, f in zip(EVENTS, flags, strict=True)
                       if f > 0.5 and ev not in POSTURE_EVENTS.values()]
        m.step(events)
        discrete_state.get_mutable_vector(self._state).SetFromVector(np.array([
            STATES.index(m.state), MODES.index(m.mode), float(m.frozen), m.n_confirmed,
            float(m.tried_anyway), float(m.refrained), float(code)]))

    def tried_anyway(self, context) -> bool:
        return bool(context.get_discrete_state(self._state).GetAtIndex(4) > 0.5)

    def refrained(self, context) -> bool:
        return bool(context.get_discrete_state(self._state).GetAtIndex(5) > 0.5)
