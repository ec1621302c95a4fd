"""Gravity feed-forward actuation for an arm and the body it holds."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

from lfd_drake.systems.guards import InputGuard

__all__ = ["GravityFeedforward"]


class GravityFeedforward(LeafSystem):
    """Feed-forward actuation that cancels gravity on the arm and the body it holds.

    ``u = -tau_g(q)`` of a controller-side model (the same plant, evaluated on a private
    scratch context with ``ball_body`` far away, i.e. the controller knows the arm and the
    held body but not the free one). Without it a shoulder sags by ~0.01 rad under PD
    alone, enough to tilt a held box and roll a ball. Actuator order is the arm's.

    ``tau_g`` is re-evaluated only when ``q`` has moved by more than ``tolerance`` (rad,
    any joint) from the posture it was last evaluated at (the anchor); otherwise the
    anchor's value is output. The anchor lives in the Context: set at initialization to
    the initial posture, then moved by a discrete update every ``period`` -- the plant's
    time step, so that it sees every posture the plant steps through -- with the same rule
    the output applies (the output is that of a cache updated at every plant step).

    An unusable ``arm_state`` (NaN, inf, or beyond ``state_bound``) keeps the anchor's
    torques (zero before the first usable posture), so ``actuation`` stays finite (held,
    the single output port is kept).

    .. pydrake_system::

        name: GravityFeedforward
        input_ports:
        - arm_state
        output_ports:
        - actuation

    Args:
        plant: The finalized plant (kept referenced).
        arm: Arm model instance.
        ball_body: Optional free body the controller does not model (parked at z = -50 m).
        period: The plant's time step (s).
        tolerance: Largest joint motion (rad) that reuses the anchor's torques.
        state_bound: Largest possible magnitude of an arm state entry (rad, rad/s).
    """

    def __init__(self, plant, arm, ball_body=None, period: float = 1e-3,
                 tolerance: float = 1e-4, state_bound: float = 1e3):
        LeafSystem.__init__(self)
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self._plant = plant
        self._arm = arm
        self._ctx = plant.CreateDefaultContext()
        joints = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices(arm)]
        self._v_idx = np.array([j.velocity_start() for j in joints])
        self._n = len(joints)
        self._tol = float(tolerance)
        if ball_body is not None:  # the controller's model has no ball: park it far away
            plant.SetFreeBodyPose(self._ctx, ball_body, RigidTransform([0.0, 0.0, -50.0]))
        self._n_u = plant.num_actuators()
        # state: [anchor set (0/1), anchor q (n), anchor u (n_u)]
        self._state = self.DeclareDiscreteState(np.zeros(1 + self._n + self._n_u))
        self.DeclareVectorInputPort("arm_state", 2 * plant.num_velocities(arm))
        self._guard = InputGuard("arm_state", 2 * plant.num_velocities(arm), state_bound)
        self.DeclareInitializationDiscreteUpdateEvent(self._init)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.DeclareVectorOutputPort("actuation", self._n_u, self._calc)


    def _torques(self, q) -> np.ndarray:
        self._plant.SetPositions(self._ctx, self._arm, q)
        tau = self._plant.CalcGravityGeneralizedForces(self._ctx)
        return -tau[self._v_idx]

    def _anchor(self, context) -> tuple[bool, np.ndarray, np.ndarray]:
        """``(reuse, q, u)``: whether the anchor's torques apply to the current posture."""
        s = context.get_discrete_state(self._state).get_value()
        q_a = s[1:1 + self._n]
        if not self._guard.ok(self.get_input_port(0).Eval(context)):
            return True, q_a, s[1 + self._n:]  # hold the anchor's torques (zero if unset)
        q = self.get_input_port(0).Eval(context)[:self._n]
        reuse = s[0] > 0 and not np.max(np.abs(q - q_a)) > self._tol
        return reuse, q, s[1 + self._n:]

    def _init(self, context, discrete_state):
        if not self._guard.ok(self.get_input_port(0).Eval(context)):
            return EventStatus.Succeeded()  # no usable posture yet: anchor unset, u = 0
        q = np.array(self.get_input_port(0).Eval(context)[:self._n])
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            np.concatenate([[1.0], q, self._torques(q)]))
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        reuse, q, _ = self._anchor(context)
        if not reuse:
            s = np.concatenate([[1.0], q, self.get_output_port().Eval(context)])
            discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _calc(self, context, output):
        reuse, q, u = self._anchor(context)
        output.SetFromVector(u if reuse else self._torques(np.array(q)))
