"""An uncertainty-aware variant of eq. (4): :class:`TrustCalibration`,
:func:`calibrate_trust`, :func:`trust_weight` and :class:`UncertaintyAwareLaw`.

The paper's controller trusts the GMR targets ``(xd_hat, x_hat)`` everywhere, also where the
sample ``xi = (x, xd, F)`` lies outside everything the demonstrations contain and the
regression extrapolates (the measured failures: ``xd_hat`` jumps by ~1 m/s within a few
ticks, eq. (4) saturates, the beam jerks). The model itself says where it knows: the
mixture log-likelihood ``l = log p(xi)`` and the GMR conditional variance
``s^2 = Var[xd | x, F]`` (law of total variance over the components). The variant scales
how much the learned targets are trusted by a continuous weight ``w in [0, 1]``::

    w_l = smoothstep((l - (l_in - l_w)) / l_w)             1 for l >= l_in, 0 for l <= l_in - l_w
    w_s = smoothstep((s2_out - s^2) / (s2_out - s2_in))    1 for s^2 <= s2_in, 0 for s^2 >= s2_out
    w_raw = w_l * w_s
    P = kv (F / B_c - xd)                                  passive, damped follower
    u = clip((|F| - F_d) / (F_max - F_d), 0, 1)            force beyond the demonstrated
    r = J dt / |P| + u dt / tau_f                          the hand-over's rate bound
    w_t = w_(t-1) + clip(w_raw - w_(t-1), -min(dt / tau_f, r), min(dt / tau, r))
    a_L = w [kp (x_hat - x) + kv (xd_hat - xd)]            learned part of eq. (4)
    |a_L,t - a_L,(t-1)| <= J dt     while w < 1            jerk-bounded learned command
    a_P = (1 - w) P
    xdd* = clip(a_L + a_P)                                 (= eq. (4) for w = 1)

where ``smoothstep(u) = 3u^2 - 2u^3`` on ``[0, 1]`` (clamped). There is no latch: the
weight is a function of the current sample and the last weight only.

Every parameter comes from the demonstrations or held-out demonstration data
(:func:`calibrate_trust`): ``l_in`` is the guard's held-out threshold (the
``guard_quantile`` of the log-likelihood of demonstrations by a teaching partner the model
never saw), ``l_w`` the held-out CUSUM engage level (the largest accumulated deficit any
held-out lift reaches: a deficit of that size in one tick is beyond every held-out lift);
``s2_in`` the ``variance_quantile`` of ``s^2`` over the demonstration samples and
``s2_out = variance_ratio * s2_in``; ``B_c`` the least-squares damping ``F = B_c xd`` of the
demonstrations in which the robot followed (how the teacher's follower responded; the
lifting scenario passes the guard's damping instead, see
docs/scenarios/collaborative_lifting.md); ``J`` the largest demonstrated jerk; ``F_d`` the
largest demonstrated ``|F|`` and ``F_max`` the task's force limit (the success
definition's, not a tuned value); ``tau_f`` the guard's blend time constant (how fast the
hand-over to the follower may be) and ``tau`` the guard's release time (how long the
evidence must last before the learned law is trusted again). The fall is rate-limited
too: an instant fall lets the sensor noise in ``l`` (a few nats per tick near the
threshold) switch the passive term on and off, and each switch is a jerk
(measured: 77 m/s^3 at the goal, where the partner holds against the learned drift).

Where the sample is in the data (``l >= l_in`` and ``s^2 <= s2_in``, and the weight has
recovered) the command is *bit-identical* to eq. (4) as published (the same float
operations in the same order as :class:`~lfd_drake.learning.lifting.admittance.AdmittanceLaw`
without the guard); far outside it the law is the passive follower ``xd -> F / B_c``.
Per tick the law calls :meth:`~lfd_drake.learning.lifting.roles.LiftingGMR.tick_var` (the
paper's per-tick path plus the variance, one mat-vec), not the dict-returning ``query``.
The weight is stored in the ``GUARD_ALPHA`` entry of the state (same layout as the paper's
law, so logging and the Drake system are shared); ``GUARD_ON`` holds ``1 - w_raw`` (how far
out of the data the current sample is), ``GUARD_COUNT`` the last learned part ``a_L``.

Only the learned part is jerk-bounded: a rate limit on the whole command (the passive
follower included) adds phase lag to the follower's loop and, measured, makes it
oscillate against a partner who brakes stiffly (the abrupt stop: a limit cycle of
+-90 N). The passive term's *weight* is bounded instead (``r``): the hand-over itself
changes ``a_P`` by ``|dw| |P|`` per tick, which at the weight's own rate ``dt / tau_f``
and a follower target ~4 m/s^2 away was the jerk of most failed lifts (measured at seed 0:
~40 m/s^3 ramps while the beam was still moving up, against a limit of 3 J = 37 m/s^3);
with ``|dw| |P| <= J dt`` the hand-over adds at most the largest demonstrated jerk, while
the passive term still reacts to ``F`` at once (no lag in the follower's loop). Where the
wrist force exceeds the largest demonstrated one ``F_d`` the interaction is beyond
anything the teacher did -- a partner braking against the robot -- and limiting the force
matters more than the smoothness: the bound opens linearly with the excess, to the
weight's own rate ``dt / tau_f`` at the task's force limit ``F_max`` (measured at seed 0:
with the jerk bound alone the abrupt stop's peak force rose from 25 N to ~45 N; with the
opening it is ~26 N).

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_drake.learning.lifting.admittance import (
    GUARD_ALPHA,
    GUARD_COUNT,
    GUARD_ON,
    LOG_LIKELIHOOD,
    P_LEADER,
    X_HAT,
    XD_HAT,
    XD_STAR,
    XDD_STAR,
    AdmittanceLaw,
    AdmittanceParams,
    _clip,
    begin_tick,
)
from lfd_drake.learning.lifting.roles import XD, F, LiftingGMR

__all__ = ["TrustCalibration", "calibrate_trust", "smoothstep", "trust_weight",
           "UncertaintyAwareLaw"]


def smoothstep(u: float) -> float:
    """``3u^2 - 2u^3`` for ``u`` clamped to ``[0, 1]`` (exactly 0 and 1 at the ends)."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class TrustCalibration:
    """Learned parameters of the trust weight and the passive follower.

    Attributes:
        loglik_in: ``l_in`` (nats): full trust at or above it.
        loglik_width: ``l_w`` (nats, > 0): no trust at or below ``l_in - l_w``.
        var_in: ``s2_in`` ((m/s)^2): full trust at or below it.
        var_out: ``s2_out`` ((m/s)^2, > ``var_in``): no trust at or above it.
        damping: ``B_c`` of the passive follower (N s/m, > 0).
        max_jerk: ``J``, the command's jerk bound while ``w < 1`` (m/s^3, > 0).
        recover_tau: ``tau`` (s, > 0): the weight rises by at most ``dt / tau`` per tick.
        fall_tau: ``tau_f`` (s, > 0): the weight falls by at most ``dt / tau_f`` per tick.
        force_peak: ``F_d`` (N, > 0; ``inf``: the hand-over is always jerk-bounded).
        force_width: ``F_max - F_d`` (N, > 0; ``nan``: ``F_d``), the excess at which the
            bound reaches the full rate.
    """

    loglik_in: float
    loglik_width: float
    var_in: float
    var_out: float
    damping: float
    max_jerk: float
    recover_tau: float
    fall_tau: float = 0.1
    force_peak: float = float("inf")
    force_width: float = float("nan")

    def __post_init__(self):
        for name in ("loglik_in", "loglik_width", "var_in", "var_out", "damping",
                     "max_jerk", "recover_tau", "fall_tau"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        if min(self.loglik_width, self.damping, self.max_jerk, self.recover_tau,
               self.fall_tau, self.force_peak) <= 0:
            raise ValueError("loglik_width, damping, max_jerk, recover_tau, fall_tau and "
                             "force_peak must be > 0")
        if np.isnan(self.force_width):
            object.__setattr__(self, "force_width", self.force_peak)
        if not self.force_width > 0:
            raise ValueError(f"force_width must be > 0, got {self.force_width!r}")
        if not 0.0 <= self.var_in < self.var_out:
            raise ValueError(f"need 0 <= var_in < var_out, got {self.var_in}, {self.var_out}")

    def to_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in self.__dataclass_fields__}


def follower_damping(follower_demos, min_speed: float = 0.05) -> float:
    """Least-squares ``B`` of ``F = B xd`` over the follower demonstrations' samples with
    ``|xd| > min_speed`` (N s/m)."""
    d = np.concatenate([np.asarray(a, dtype=float) for a in follower_demos])
    m = np.abs(d[:, XD]) > min_speed
    if m.sum() < 2:
        raise ValueError("too few moving samples in the follower demonstrations")
    xd, f = d[m, XD], d[m, F]
    return float(xd @ f / (xd @ xd))


def calibrate_trust(model: LiftingGMR, demos: dict, guard_threshold: float,
                    guard_engage_nats: float, max_jerk: float, recover_tau: float = 0.5,
                    fall_tau: float = 0.1,
                    variance_quantile: float = 0.995, variance_ratio: float = 4.0,
                    min_width_nats: float = 1.0,
                    damping: float | None = None,
                    force_limit: float | None = None) -> TrustCalibration:
    """The trust weight's parameters from the demonstrations and the held-out calibration.

    Args:
        model: The controller's :class:`LiftingGMR`.
        demos: ``{"leader": [(T, 3)...], "follower": [...]}`` (the training lifts).
        guard_threshold: Held-out log-likelihood threshold (``l_in``).
        guard_engage_nats: Held-out CUSUM engage level (``l_w``; at least
            ``min_width_nats``).
        max_jerk: Largest demonstrated jerk (``J``).
        recover_tau: ``tau``.
        fall_tau: ``tau_f``.
        variance_quantile: Quantile of ``s^2`` over the demonstration samples (``s2_in``).
        variance_ratio: ``s2_out / s2_in``.
        min_width_nats: Lower bound on ``l_w`` (a zero CUSUM level means the fixed-dwell
            rule, not a zero width).
        damping: ``B_c``; ``None``: :func:`follower_damping` of the follower
            demonstrations.
        force_limit: ``F_max``, the task's force limit (``None``: ``2 F_d``); ``F_d`` is the
            largest ``|F|`` of the demonstrations.
    """
    every = [np.asarray(a, dtype=float) for a in demos["leader"] + demos["follower"]]
    data = np.concatenate(every)
    var = np.array([model.tick_var(*row)[4] for row in data])
    s2_in = float(np.quantile(var, variance_quantile))
    s2_in = max(s2_in, 1e-12)
    force_peak = float(np.max(np.abs(data[:, F])))
    damping = follower_damping(demos["follower"]) if damping is None else float(damping)
    if not damping > 0:
        raise ValueError(f"the follower demonstrations give a non-positive damping {damping}")
    return TrustCalibration(loglik_in=float(guard_threshold),
                            loglik_width=max(float(guard_engage_nats), min_width_nats),
                            var_in=s2_in, var_out=variance_ratio * s2_in, damping=damping,
                            max_jerk=float(max_jerk), recover_tau=float(recover_tau),
                            fall_tau=float(fall_tau), force_peak=max(force_peak, 1e-9),
                            force_width=max(1.0, force_limit - force_peak)
                            if force_limit is not None else float("nan"))


def trust_weight(cal: TrustCalibration, loglik: float, xd_var: float) -> float:
    """``w_raw = w_l * w_s`` (module docstring); exactly 1 where the sample is in the data."""
    w_l = smoothstep((loglik - (cal.loglik_in - cal.loglik_width)) / cal.loglik_width)
    w_s = smoothstep((cal.var_out - xd_var) / (cal.var_out - cal.var_in))
    return w_l * w_s


class UncertaintyAwareLaw(AdmittanceLaw):
    """Eq. (4) with the continuous trust blend of the module docstring.

    Same state layout, fault policy and ``initial_state`` as
    :class:`~lfd_drake.learning.lifting.admittance.AdmittanceLaw`; ``params`` gives the
    gains, limits, ``dt`` and ``fault_hold_ticks`` (its guard settings are not used), the
    :class:`TrustCalibration` the rest. GMR weights only (no HMM).

    Args:
        model: :class:`LiftingGMR`.
        params: :class:`AdmittanceParams`.
        calibration: :class:`TrustCalibration`.
    """

    def __init__(self, model: LiftingGMR, params: AdmittanceParams,
                 calibration: TrustCalibration):
        if not isinstance(calibration, TrustCalibration):
            raise TypeError(f"calibration must be a TrustCalibration, got "
                            f"{type(calibration).__name__}")
        super().__init__(model, params)
        self.calibration = calibration
        self._rise = params.dt / calibration.recover_tau
        self._fall = params.dt / calibration.fall_tau
        self._jerk_step = calibration.max_jerk * params.dt

    def step(self, state, x: float, xd: float, f: float) -> np.ndarray:
        """One control tick; returns the new state (the input is not modified)."""
        p, c = self.params, self.calibration
        s, good = begin_tick(state, self.size, x, xd, f, p.fault_hold_ticks, self._decay)
        if not good:
            return s
        xd_hat, x_hat, p_leader, ll, var = self.model.tick_var(x, xd, f)
        w_raw = trust_weight(c, ll, var)
        prev_w = s[GUARD_ALPHA]
        passive_target = p.kv * (f / c.damping - xd)
        if w_raw != prev_w:
            bound = abs(passive_target)
            bound = self._jerk_step / bound if bound > 0.0 else np.inf
            if abs(f) > c.force_peak:  # beyond the demonstrated force: open the bound
                excess = (abs(f) - c.force_peak) / c.force_width
                bound += self._fall * (excess if excess < 1.0 else 1.0)
            w = _clip(w_raw, prev_w - min(self._fall, bound), prev_w + min(self._rise, bound))
        else:
            w = w_raw
        if w > 1.0:
            w = 1.0
        s[P_LEADER] = p_leader
        s[LOG_LIKELIHOOD] = ll
        s[GUARD_ALPHA] = w
        s[GUARD_ON] = 1.0 - w_raw
        s[XD_HAT], s[X_HAT] = xd_hat, x_hat
        if w == 1.0:  # in the data: eq. (4) exactly as published
            acc = _clip(p.kp * (x_hat - x) + p.kv * (xd_hat - xd), -p.max_accel, p.max_accel)
            learned = acc
        else:
            raw = w * (p.kp * (x_hat - x) + p.kv * (xd_hat - xd))
            prev = s[GUARD_COUNT]
            learned = _clip(raw, prev - self._jerk_step, prev + self._jerk_step)
            passive = (1.0 - w) * passive_target
            acc = _clip(learned + passive, -p.max_accel, p.max_accel)
        s[GUARD_COUNT] = learned
        s[XDD_STAR] = acc
        s[XD_STAR] = _clip(s[XD_STAR] + p.dt * acc, -p.max_speed, p.max_speed)
        return s
