"""The lifting controller as a Drake system: :class:`GMRAdmittanceController` (eqs. (2)-(4)
of the lifting paper at the control rate; the law itself is
:class:`lfd_drake.learning.lifting.admittance.AdmittanceLaw`)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.lifting.admittance import (
    FAULT,
    GUARD_ALPHA,
    LOG_LIKELIHOOD,
    P_LEADER,
    X_HAT,
    XD_HAT,
    XD_STAR,
    AdmittanceLaw,
    AdmittanceParams,
)
from lfd_drake.learning.lifting.roles import LiftingGMR
from lfd_drake.systems.guards import InputGuard

__all__ = ["GMRAdmittanceController"]


class GMRAdmittanceController(LeafSystem):
    """Eqs. (2)-(4): GMR targets from ``(x, xd, F)`` integrated to the reference velocity.

    Every period: ``xd_hat = E[xd | x, F]``, ``x_hat = E[x | xd, F]`` (GMR, eqs. (2)-(3)),
    ``xdd* = kp (x_hat - x) + kv (xd_hat - xd)`` (eq. (4)), ``xd* += dt xdd*`` (see
    :class:`lfd_drake.learning.lifting.admittance.AdmittanceLaw` for limits, guard and fault
    policy).
    ``x_ref`` (for the inner PD loop) integrates ``xd*`` and is kept within ``x_ref_window``
    of the measured height (anti-windup).

    .. pydrake_system::

        name: GMRAdmittanceController
        input_ports:
        - position
        - velocity
        - wrist_force
        output_ports:
        - reference_velocity
        - desired_state
        - role_split
        - log_likelihood
        - fault
        - guard_alpha
        - targets
        - law_state

    ``role_split`` is ``[p_leader, p_follower]``, the summed responsibilities of the
    components learned while the robot led / followed; ``fault`` is 1 while the last sample
    of any input was unusable: NaN, inf, or beyond the port's declared bound
    (``position_bound``, ``velocity_bound``, ``force_bound``; an impossible reading is a
    fault, not data). During a fault the law's state is held (the reference velocity decays
    after ``fault_hold_ticks``), ``x_ref`` is not pulled towards the glitch, and every
    output stays finite; the next good sample continues from the held state;
    ``targets`` is ``[xd_hat, x_hat]``; ``law_state`` is the whole
    state vector of :class:`~lfd_drake.learning.lifting.admittance.AdmittanceLaw`
    (layout :data:`~lfd_drake.learning.lifting.admittance.STATE_NAMES`, for logging).

    Cost: ``desired_state`` (read by the plant every step) and ``law_state`` are state
    output ports, computed without calling back into Python; the two discrete-state groups
    (the law's state and ``[x_ref, xd*]``) are written in place by the update.

    Args:
        model: Fitted :class:`~lfd_drake.learning.lifting.roles.LiftingGMR`.
        params: :class:`~lfd_drake.learning.lifting.admittance.AdmittanceParams` (``dt`` is
            the period).
        x0: Initial height (initial ``x_ref``).
        hmm: Optional ``(startprob, transmat)``: HMM forward-variable weights.
        x_ref_window: Anti-windup bound on ``|x_ref - x|`` (m).
        position_bound, velocity_bound, force_bound: Largest possible magnitudes of the
            ``position`` (m), ``velocity`` (m/s) and ``wrist_force`` (N) samples.
        law: Optional law object with the same state layout and ``step`` /
            ``initial_state`` (e.g. :class:`~lfd_drake.learning.lifting.blend.
            UncertaintyAwareLaw`) in place of ``AdmittanceLaw(model, params, hmm)``; its
            ``params.dt`` must equal ``params.dt``.
    """

    def __init__(self, model: LiftingGMR, params: AdmittanceParams, x0: float = 0.8, hmm=None,
                 x_ref_window: float = 0.03, position_bound: float = 10.0,
                 velocity_bound: float = 10.0, force_bound: float = 1e4, law=None):
        super().__init__()
        if not isinstance(model, LiftingGMR):
            raise TypeError(f"model must be a LiftingGMR, got {type(model).__name__}")
        if law is None:
            law = AdmittanceLaw(model, params, hmm=hmm)
        elif not isinstance(law, AdmittanceLaw) or law.params.dt != params.dt:
            raise TypeError("law must be an AdmittanceLaw (or subclass) with params.dt")
        self.law = law
        self._window = float(x_ref_window)
        self._dt = float(params.dt)
        self._in = [self.DeclareVectorInputPort(name, 1)
                    for name in ("position", "velocity", "wrist_force")]
        self._guards = [InputGuard(name, 1, bound) for name, bound in (
            ("position", position_bound), ("velocity", velocity_bound),
            ("wrist_force", force_bound))]
        self._state = self.DeclareDiscreteState(self.law.initial_state())
        self._desired = self.DeclareDiscreteState(np.array([x0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(params.dt, 0.0, self._update)
        st = self._state
        get = lambda c: c.get_discrete_state(st).value()  # noqa: E731
        self.DeclareVectorOutputPort("reference_velocity", 1,
                                     lambda c, o: o.SetAtIndex(0, get(c)[XD_STAR]))
        self.DeclareStateOutputPort("desired_state", self._desired)
        self.DeclareVectorOutputPort("role_split", 2,
                                     lambda c, o: o.SetFromVector([get(c)[P_LEADER],
                                                                   1 - get(c)[P_LEADER]]))
        self.DeclareVectorOutputPort("log_likelihood", 1,
                                     lambda c, o: o.SetAtIndex(0, get(c)[LOG_LIKELIHOOD]))
        self.DeclareVectorOutputPort("fault", 1, lambda c, o: o.SetAtIndex(0, get(c)[FAULT]))
        self.DeclareVectorOutputPort("guard_alpha", 1,
                                     lambda c, o: o.SetAtIndex(0, get(c)[GUARD_ALPHA]))
        self.DeclareVectorOutputPort("targets", 2,
                                     lambda c, o: o.SetFromVector([get(c)[XD_HAT],
                                                                   get(c)[X_HAT]]))
        self.DeclareStateOutputPort("law_state", self._state)

    def set_initial_height(self, context, x0: float) -> None:
        """Sets ``x_ref`` (and resets the law) in this system's ``context``."""
        context.SetDiscreteState(int(self._state), self.law.initial_state())
        context.SetDiscreteState(int(self._desired), [x0, 0.0])

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).value()
        x, xd, f = (g.read_scalar(port, context) for g, port in zip(self._guards, self._in,
                                                                     strict=True))
        new = self.law.step(s, x, xd, f)  # NaN (unusable) -> the law's fault policy
        if not np.all(np.isfinite(new[[XD_STAR, XD_HAT, X_HAT, P_LEADER, GUARD_ALPHA]])):
            new = np.array(s, dtype=float)  # defence in depth: never store a NaN command
            new[FAULT] = 1.0
        x_ref = context.get_discrete_state(self._desired).GetAtIndex(0) + self._dt * new[XD_STAR]
        if np.isfinite(x):
            lo, hi = x - self._window, x + self._window
            x_ref = lo if x_ref < lo else (hi if x_ref > hi else x_ref)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
        d = discrete_state.get_mutable_vector(self._desired)
        d.SetAtIndex(0, x_ref)
        d.SetAtIndex(1, new[XD_STAR])
