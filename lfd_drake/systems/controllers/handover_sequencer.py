"""The behaviour sequencer of the hand-over task as a periodic system."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.handover.blend import BLEND_INFO
from lfd_drake.learning.handover.sequencer import (
    ARM_MODES,
    PHASES,
    Sequencer,
    SequencerInput,
)
from lfd_drake.systems.sensors.skeleton_tracker import RATE_HZ

__all__ = ["HandoverSequencer"]


class HandoverSequencer(LeafSystem):
    """:class:`~lfd_drake.learning.handover.Sequencer` once per tick (``rate_hz``).

    .. pydrake_system::

        name: HandoverSequencer
        input_ports:
        - behaviour
        - blend_info
        - grasp_status
        output_ports:
        - sequencer_command
        - phase
        - refusals

    ``behaviour`` is the recogniser's index into ``names`` (``-1``: none; NaN or out of
    range counts as none). ``sequencer_command`` = ``[arm_mode index, gripper_closed,
    phase_time_s]`` for the :class:`~lfd_drake.systems.controllers.ik_blender.IKBlender`;
    ``phase`` the index in :data:`~lfd_drake.learning.handover.sequencer.PHASES`.

    Args:
        sequencer: The state machine (its settings; its state is kept in the Context).
        names: Behaviour names of the recogniser's indices.
        rate_hz: Update rate.
    """

    def __init__(self, sequencer: Sequencer, names, rate_hz: float = RATE_HZ):
        super().__init__()
        self._seq = sequencer
        self._names = tuple(names)
        self._b = self.DeclareVectorInputPort("behaviour", 1)
        self._info = self.DeclareVectorInputPort("blend_info", len(BLEND_INFO))
        self._grasp = self.DeclareVectorInputPort("grasp_status", 2)
        self._s = self.DeclareAbstractState(AbstractValue.Make(
            {"seq": sequencer.new_state(), "out": np.array([0.0, 0.0, 0.0, 0.0, 0.0])}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._s)}
        for name, sl in (("sequencer_command", slice(0, 3)), ("phase", slice(3, 4)),
                         ("refusals", slice(4, 5))):
            self.DeclareVectorOutputPort(name, sl.stop - sl.start, self._out(sl), tick)

    def _out(self, sl):
        def calc(context, output):
            output.SetFromVector(context.get_abstract_state(self._s).get_value()["out"][sl])
        return calc

    def sequencer_state(self, context) -> dict:
        """The state machine's state (phase, response start / end times, refusals)."""
        return context.get_abstract_state(self._s).get_value()["seq"]

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._s).get_mutable_value()
        b = float(self._b.Eval(context)[0])
        name = self._names[int(b)] if np.isfinite(b) and 0 <= b < len(self._names) else None
        info = dict(zip(BLEND_INFO, self._info.Eval(context), strict=True))
        robot, user = (bool(v > 0.5) for v in self._grasp.Eval(context))
        out = self._seq.step(SequencerInput(
            context.get_time(), name, float(info["w"]) if info["d"] >= 0 else float("nan"),
            bool(info["at_target"] > 0.5), bool(info["settled"] > 0.5), robot, user),
            s["seq"])
        s["out"] = np.array([ARM_MODES.index(out.arm_mode), float(out.gripper_closed),
                             out.phase_time_s, PHASES.index(out.phase), out.refusals],
                            dtype=float)
