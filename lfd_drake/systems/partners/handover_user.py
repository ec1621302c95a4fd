"""The reactive hand-over user as a periodic system driving the human model's PD joints."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.handover.sequencer import PHASES
from lfd_drake.partners.handover_user import USER_PHASES, HandoverUser

__all__ = ["HandoverUserSystem"]


class HandoverUserSystem(LeafSystem):
    """:class:`~lfd_drake.partners.handover_user.HandoverUser` every ``period``.

    .. pydrake_system::

        name: HandoverUserSystem
        input_ports:
        - grasp_status
        - robot_phase
        output_ports:
        - user_desired_state
        - user_grip_command
        - user_phase

    ``grasp_status`` = ``[robot_holds, user_holds]``; ``robot_phase`` the sequencer's phase
    index (the user is told the robot is ready for the next step when it is
    ``wait_give``). ``user_desired_state`` = ``[q_d, v_d]`` over the human's actuators (the
    planar base held at ``q_default``, the 12 arm joints from the model; ``v_d`` by finite
    difference over one period).

    Args:
        user: The behaviour model (its state is kept in the Context).
        q_default: ``(n,)`` the human's actuated positions at its location.
        arm_index: Positions of the 12 arm joints in the actuator order.
        period: Update period.
    """

    def __init__(self, user: HandoverUser, q_default, arm_index, period: float = 0.01):
        super().__init__()
        self._user = user
        self._q0 = np.asarray(q_default, dtype=float)
        self._arm = np.asarray(arm_index, dtype=int)
        self._dt = float(period)
        self._grasp = self.DeclareVectorInputPort("grasp_status", 2)
        self._phase = self.DeclareVectorInputPort("robot_phase", 1)
        n = len(self._q0)
        q = self._q0.copy()
        q[self._arm] = user.rest
        self._s = self.DeclareAbstractState(AbstractValue.Make(
            {"user": user.new_state(), "x": np.concatenate([q, np.zeros(n)]), "grip": 1.0}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._s)}
        self.DeclareVectorOutputPort(
            "user_desired_state", 2 * n,
            lambda c, o: o.SetFromVector(c.get_abstract_state(self._s).get_value()["x"]), tick)
        self.DeclareVectorOutputPort(
            "user_grip_command", 1,
            lambda c, o: o.SetFromVector([c.get_abstract_state(self._s).get_value()["grip"]]),
            tick)
        self.DeclareVectorOutputPort(
            "user_phase", 1, lambda c, o: o.SetFromVector([USER_PHASES.index(
                c.get_abstract_state(self._s).get_value()["user"]["phase"])]), tick)

    def user_state(self, context) -> dict:
        """The behaviour model's state (phase, onsets, ends, give-up)."""
        return context.get_abstract_state(self._s).get_value()["user"]

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._s).get_mutable_value()
        g = self._grasp.Eval(context)
        ph = float(self._phase.Eval(context)[0])
        ready = np.isfinite(ph) and int(ph) == PHASES.index("wait_give")
        q_arm, grip = self._user.step(context.get_time(), bool(g[0] > 0.5), bool(g[1] > 0.5),
                                      bool(ready), s["user"])
        n = len(self._q0)
        q = self._q0.copy()
        q[self._arm] = q_arm
        v = (q - s["x"][:n]) / self._dt
        s["x"] = np.concatenate([q, v])
        s["grip"] = float(grip)
