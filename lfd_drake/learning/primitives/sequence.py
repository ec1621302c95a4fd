"""The sequence layer: movement primitives chained by event-driven transitions (§II-C).

The interaction cycle of experiment 2 (Fig. 5) as a finite-state machine. External
events are the tutor's postures (part 1's recogniser: ``right_up``, ``left_up``,
``both_up``) and the segmenter's ``demo_end``; internal ones come from the robot
(``grasped``, ``feasible``, ``infeasible``, ``converged``, ``released``, ``block_off_table``)::

    idle --demo_end--> await_confirm --left_up--> idle            (demonstration kept)
    idle --right_up--> grasping (one-handed)   idle --both_up--> grasping (bimanual)
          (entering grasping freezes the object memory and starts learning)
    grasping --grasped--> predicting
    predicting --feasible--> executing     predicting --infeasible--> asking
    asking --left_up--> executing (try anyway)   asking --right_up--> releasing (refrain)
    executing --converged--> releasing --released--> retreating --converged--> idle
          (reaching idle unfreezes the memory)
    any active state --block_off_table | timeout--> aborted   aborted --released--> idle

Events that have no transition from the current state are ignored (a posture held over
several frames fires once per rising edge in the caller, but a repeated event is harmless).
``step(None)`` is a tick without events. The cost of a step is constant.
"""

from __future__ import annotations

__all__ = ["EVENTS", "MODES", "STATES", "SequenceLayer"]

#: States in the order of their integer codes (the LeafSystem's ``state`` output).
STATES = ("idle", "await_confirm", "grasping", "predicting", "asking", "executing",
          "releasing", "retreating", "aborted")
#: Events understood by :meth:`SequenceLayer.step`.
EVENTS = ("demo_end", "left_up", "right_up", "both_up", "grasped", "feasible", "infeasible",
          "converged", "released", "block_off_table", "timeout")
#: Execution modes (``mode`` output): 0 none, 1 one-handed, 2 bimanual.
MODES = ("none", "one_handed", "bimanual")

_ACTIVE = frozenset({"grasping", "predicting", "asking", "executing", "releasing",
                     "retreating"})
_TRANSITIONS = {
    ("idle", "demo_end"): "await_confirm",
    ("await_confirm", "left_up"): "idle",
    ("idle", "right_up"): "grasping",
    ("idle", "both_up"): "grasping",
    ("grasping", "grasped"): "predicting",
    ("predicting", "feasible"): "executing",
    ("predicting", "infeasible"): "asking",
    ("asking", "left_up"): "executing",
    ("asking", "right_up"): "releasing",
    ("executing", "converged"): "releasing",
    ("releasing", "released"): "retreating",
    ("retreating", "converged"): "idle",
    ("aborted", "released"): "idle",
}


class SequenceLayer:
    """The interaction cycle as a state machine with a step API.

    Attributes (read after a step):
        state: Current state name (:data:`STATES`).
        mode: :data:`MODES` entry of the current execution.
        frozen: Object memory frozen (from ``grasping`` until back in ``idle``).
        gaze_at_tutor: The robot looks at the tutor (awaiting a confirmation or decision).
        n_confirmed: Demonstrations confirmed so far.
        tried_anyway: The tutor told the robot to try a plan predicted infeasible.
        refrained: The tutor told the robot to refrain.
    """

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.state = "idle"
        self.mode = "none"
        self.frozen = False
        self.n_confirmed = 0
        self.tried_anyway = False
        self.refrained = False

    @property
    def state_index(self) -> int:
        return STATES.index(self.state)

    @property
    def gaze_at_tutor(self) -> bool:
        return self.state in ("await_confirm", "asking")

    def step(self, events=None) -> str:
        """Absorb this tick's events (an event name, a list of them, or ``None``).

        Returns:
            The state after the tick.

        Raises:
            ValueError: an unknown event name.
        """
        if events is None:
            return self.state
        for ev in [events] if isinstance(events, str) else list(events):
            if ev not in EVENTS:
                raise ValueError(f"unknown event {ev!r}; expected one of {EVENTS}")
            self._fire(ev)
        return self.state

    def _fire(self, ev: str) -> None:
        if ev in ("block_off_table", "timeout") and self.state in _ACTIVE:
            self.state = "aborted"
            return
        nxt = _TRANSITIONS.get((self.state, ev))
        if nxt is None:
            return
        prev, self.state = self.state, nxt
        if prev == "await_confirm":
            self.n_confirmed += 1
        elif prev == "idle" and nxt == "grasping":
            self.mode = "bimanual" if ev == "both_up" else "one_handed"
            self.frozen, self.tried_anyway, self.refrained = True, False, False
        elif prev == "asking":
            self.tried_anyway, self.refrained = ev == "left_up", ev == "right_up"
        if nxt == "idle":
            self.frozen = False
            self.mode = "none"
