"""Learned force-only policies: joint velocities from selected F/T channels (GMRa, GMR).

Both systems keep the complete :class:`lfd_drake.learning.hmm.gmra.GMRaState` in their
discrete state and call :meth:`lfd_drake.learning.hmm.gmra.GMRa.advance` every period, the
same step the offline model runs (``GMRa.step(x | None)``), so replaying a logged wrench
sequence offline reproduces the commands exactly, dropouts included.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.hmm.gmra import GMRa, GMRaState
from lfd_drake.systems.guards import InputGuard, clip_finite
from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS

__all__ = ["GMRPolicy", "GMRaPolicy"]


class _WrenchPolicyBase(LeafSystem):
    """Shared ports, validation and state of the two learned policies."""

    _GMR = False

    def __init__(self, gmra: GMRa, channels, period: float = 0.01, n_joints: int = 6,
                 max_hold_ticks: int | None = None, wrench_bound: float = 1e4,
                 max_joint_speed: float | None = None):
        LeafSystem.__init__(self)
        if not isinstance(gmra, GMRa):
            raise TypeError(f"model must be a GMRa, got {type(gmra).__name__}")
        ch = np.asarray(channels, dtype=int).reshape(-1)
        if ch.size == 0 or np.any(ch < 0) or np.any(ch >= 6) or np.unique(ch).size != ch.size:
            raise ValueError(f"channels must be distinct indices into the 6-D wrench "
                             f"{WRENCH_CHANNELS}, got {ch.tolist()}")
        r = gmra.regressor
        if r.d_in != ch.size:
            raise ValueError(f"model expects {r.d_in} input(s) but {ch.size} wrench "
                             f"channel(s) {[WRENCH_CHANNELS[c] for c in ch]} are routed to it")
        if r.d_out != int(n_joints):
            raise ValueError(f"model predicts {r.d_out} output(s) but the "
                             f"joint_velocity_command port has {n_joints}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        if max_hold_ticks is not None and int(max_hold_ticks) != gmra.max_hold_ticks:
            gmra = GMRa(gmra.startprob, gmra.transmat, gmra.means, gmra._joint_covars,
                        gmra.in_idx, gmra.out_idx, priors=gmra.priors, reg=gmra.reg,
                        max_hold_ticks=int(max_hold_ticks))
        self.model = gmra
        self.channels = ch
        self._guard = InputGuard("wrench", 6, wrench_bound)
        self.max_joint_speed = _speed_limit(gmra) if max_joint_speed is None else \
            float(max_joint_speed)
        if not self.max_joint_speed > 0:
            raise ValueError(f"max_joint_speed must be > 0, got {max_joint_speed!r}")
        self._N = gmra.n_states
        self._n_out = int(n_joints)
        self._state = self.DeclareDiscreteState(gmra.initial_state().to_vector())
        self.DeclareVectorInputPort("wrench", 6)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        N, n = self._N, self._n_out
        self.DeclareVectorOutputPort("joint_velocity_command", n, self._calc_y,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("alpha", N, self._calc_alpha,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("dropout", 1, self._calc_flag,
                                     prerequisites_of_calc={self.xd_ticket()})

    def policy_state(self, context) -> GMRaState:
        """The policy's :class:`GMRaState` in ``context``."""
        return GMRaState.from_vector(context.get_discrete_state(self._state).get_value(),
                                     self._N, self._n_out)

    def _update(self, context, discrete_state):
        x = self._guard.read(self.get_input_port(0), context)[self.channels]
        new = self.model.advance(self.policy_state(context),
                                 x if np.all(np.isfinite(x)) else None, gmr=self._GMR)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new.to_vector())

    def _calc_y(self, context, output):
        v = context.get_discrete_state(self._state).get_value()
        lim = self.max_joint_speed
        output.SetFromVector(clip_finite(v[self._N:self._N + self._n_out], -lim, lim, 0.0))

    def _calc_alpha(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:self._N])

    def _calc_flag(self, context, output):
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[
            self._N + self._n_out + 2]])

    def n_dropouts(self, context) -> int:
        """Number of ticks without a usable wrench since the first usable one."""
        return self.policy_state(context).n_dropouts


def _speed_limit(gmra: GMRa) -> float:
    """Default command limit: twice the largest speed the demonstrations explain (each
    state's output mean plus four standard deviations, over every joint)."""
    r = gmra.regressor
    mu = np.abs(r.means[:, r.out_idx])
    sd = np.sqrt(np.maximum(np.diagonal(r.covariances[:, r.out_idx][:, :, r.out_idx],
                                        axis1=1, axis2=2), 0.0))
    return float(2.0 * np.max(mu + 4.0 * sd))


class GMRaPolicy(_WrenchPolicyBase):
    """HMM/GMRa policy, eq. (8): joint velocities from the wrench and its history.

    Every ``period`` the selected channels ``T`` of the filtered, compensated wrench update
    the normalised forward variable (one O(N^2) step on the input-space marginals
    ``b_i(T)``, :func:`lfd_drake.learning.hmm.forward.forward_update`), kept in Drake
    discrete state, and the command is ``omega = sum_i alpha(i) [mu_w,i + S_wT,i S_TT,i^-1
    (T - mu_T,i)]`` (:meth:`lfd_drake.learning.hmm.gmra.GMRa.advance`).

    Dropouts (NaN, inf or beyond ``wrench_bound`` in a selected channel: an impossible
    wrench is a fault, not data) follow the model's one policy: ``alpha``
    is held (not propagated), the last command is held for ``max_hold_ticks`` ticks and is
    zero afterwards, and ``dropout`` reads 1; the next good sample continues the recursion
    from the held ``alpha``. An observation impossible under every reachable state restarts
    the filter from ``pi``.

    .. pydrake_system::

        name: GMRaPolicy
        input_ports:
        - wrench
        output_ports:
        - joint_velocity_command
        - alpha
        - dropout

    Args:
        gmra: Fitted :class:`lfd_drake.learning.hmm.GMRa` (inputs = selected channels).
        channels: Indices of the selected channels in ``[Tx, Ty, Tz, Fx, Fy, Fz]``.
        period: Control period (s).
        n_joints: Size of the command port (must equal the model's outputs).
        max_hold_ticks: Ticks the last command is held during a dropout (default the
            model's ``max_hold_ticks``; another value runs a copy of the model with it).
        wrench_bound: Largest possible magnitude of a wrench entry (N, N m; default 1e4).
        max_joint_speed: ``joint_velocity_command`` is clipped to ``+-max_joint_speed``
            (rad/s) and is never NaN; default twice the largest speed the model's states
            explain (output mean + 4 sd), so a legitimate command is never clipped.

    Raises:
        ValueError: the model's input/output sizes do not match ``channels``/``n_joints``.
        TypeError: ``gmra`` is not a GMRa.
    """


class GMRPolicy(_WrenchPolicyBase):
    """Baseline GMM/GMR policy, eq. (7): weights from the current input only.

    Same components as the HMM; the weights are ``p_i b_i(T) / sum_l p_l b_l(T)`` with the
    priors ``p`` of the model (mean state occupancies),
    :meth:`lfd_drake.learning.gaussian.ConditionalMixture.weights_from_log_marginal`. Same
    ports, arguments and dropout policy as :class:`GMRaPolicy`; ``alpha`` outputs these
    responsibilities.

    .. pydrake_system::

        name: GMRPolicy
        input_ports: [wrench]
        output_ports: [joint_velocity_command, alpha, dropout]
    """

    _GMR = True
