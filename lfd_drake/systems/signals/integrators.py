"""Joint-velocity command -> PD desired state, integrated in discrete state."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.systems.guards import InputGuard

__all__ = ["JointVelocityIntegrator"]


class JointVelocityIntegrator(LeafSystem):
    """Joint-velocity command -> PD desired state ``[q_ref, omega]``.

    ``q_ref`` lives in discrete state and is integrated every ``period``
    (``q_ref += omega dt``, explicit Euler), starting from ``q0``; the desired velocity is
    the command itself, so the plant's joint PD tracks the integrated reference with
    velocity feed-forward. Unusable commands (NaN, inf, or beyond ``velocity_bound``) are
    treated as zero velocity: the reference holds and the desired velocity reads 0 (the
    fault shows in-band; the system keeps its single output port).

    .. pydrake_system::

        name: JointVelocityIntegrator
        input_ports:
        - joint_velocity
        output_ports:
        - desired_state

    Args:
        q0: Initial reference (n,).
        period: Integration period (s).
        q_lower, q_upper: Optional joint limits; the reference is clipped to them.
        velocity_bound: Largest possible magnitude of a command entry (rad/s).
    """

    def __init__(self, q0, period: float, q_lower=None, q_upper=None,
                 velocity_bound: float = 100.0):
        LeafSystem.__init__(self)
        q0 = np.asarray(q0, dtype=float).reshape(-1)
        if not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be finite, got {q0.tolist()}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self._n = q0.size
        self._h = float(period)
        self._lo = np.full(self._n, -np.inf) if q_lower is None else np.asarray(q_lower)
        self._hi = np.full(self._n, np.inf) if q_upper is None else np.asarray(q_upper)
        self._state = self.DeclareDiscreteState(q0)
        self.DeclareVectorInputPort("joint_velocity", self._n)
        self._guard = InputGuard("joint_velocity", self._n, velocity_bound)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self.DeclareVectorOutputPort("desired_state", 2 * self._n, self._calc)

    def _omega(self, context):
        w = self._guard.read(self.get_input_port(0), context)
        w[~np.isfinite(w)] = 0.0
        return w

    def _update(self, context, discrete_state):
        q = context.get_discrete_state(self._state).get_value()
        q = np.clip(q + self._h * self._omega(context), self._lo, self._hi)
        discrete_state.get_mutable_vector(self._state).SetFromVector(q)

    def _calc(self, context, output):
        q = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(np.concatenate([q, self._omega(context)]))
