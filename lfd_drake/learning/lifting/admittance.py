"""Eq. (4) of the lifting paper with the out-of-distribution guard and the sensor-fault
policy: :class:`AdmittanceParams` and :class:`AdmittanceLaw`, a pure step on a flat state
vector whose layout is named by the index constants below (so a Drake system keeps the
whole state in its Context and a replay of the same step reproduces it exactly).

State layout (``AdmittanceLaw.STATE``; the index constants name each entry):

* ``XD_STAR``: reference velocity ``xd*`` (m/s);
* ``FAULT``: 1 while the last sample was bad;
* ``P_LEADER``: share of the robot-leader components in the weights;
* ``LOG_LIKELIHOOD``: ``log p(xi)`` of the last good sample;
* ``GUARD_ALPHA``: blend factor ``alpha`` (1 = learned behaviour, 0 = passive follower);
* ``XD_HAT``, ``X_HAT``: velocity and position targets of eq. (2);
* ``BAD_TICKS``: consecutive bad samples;
* ``GUARD_ON``: the guard's latch;
* ``GUARD_COUNT``: while released the CUSUM statistic ``S`` (nats) or the consecutive ticks
  below the threshold (``guard_engage_nats = 0``); while engaged the consecutive ticks
  towards the release;
* ``XDD_STAR``: the last commanded acceleration;
* ``GUARD_RELEASES``: releases so far (sets the next release's time);
* ``FORWARD`` (a slice; HMM variant only): the ``K`` forward variables, NaN before the
  first sample.

Nothing here imports pydrake.
"""


from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from lfd_drake.learning.hmm.forward import forward_predict, forward_update
from lfd_drake.learning.lifting.roles import LiftingGMR

__all__ = ["AdmittanceParams", "AdmittanceLaw", "STATE_NAMES", "N_BASE", "XD_STAR", "FAULT",
           "P_LEADER", "LOG_LIKELIHOOD", "GUARD_ALPHA", "XD_HAT", "X_HAT", "BAD_TICKS",
           "GUARD_ON", "GUARD_COUNT", "XDD_STAR", "GUARD_RELEASES", "FORWARD"]

#: Names of the entries of the law's state vector, in order (see the module docstring).
STATE_NAMES = ("xd_star", "fault", "p_leader", "log_likelihood", "guard_alpha", "xd_hat",
               "x_hat", "bad_ticks", "guard_on", "guard_count", "xdd_star", "guard_releases")
(XD_STAR, FAULT, P_LEADER, LOG_LIKELIHOOD, GUARD_ALPHA, XD_HAT, X_HAT, BAD_TICKS, GUARD_ON,
 GUARD_COUNT, XDD_STAR, GUARD_RELEASES) = range(len(STATE_NAMES))
#: Length of the state without the forward variables.
N_BASE = len(STATE_NAMES)
#: The HMM variant's forward variables.
FORWARD = slice(N_BASE, None)


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


@dataclass
class AdmittanceParams:
    """Gains and limits of eq. (4) and the out-of-distribution guard.

    The guard is a latch on the GMM log-likelihood ``l = log p(xi)`` with hysteresis in
    level and in time, so that it reacts to a sustained departure from everything the
    demonstrations contain (the abrupt stop) and not to the few-tick dips that a new
    person's ordinary lift produces:

    * *engage* on accumulated evidence (``guard_engage_nats > 0``, the default of the
      scenario): a one-sided CUSUM of the log-likelihood deficit,
      ``S <- max(0, S + guard_threshold - l)``, engages once ``S >= guard_engage_nats``.
      ``guard_engage_nats`` is calibrated like the threshold, on held-out demonstration
      replays (:func:`~lfd_drake.learning.lifting.guard.cusum_engage_level`: the largest
      ``S`` any held-out lift reaches), so
      a lift like the demonstrated ones by a person the model never saw does not engage
      it, a few samples slightly below the threshold never trip it, and a departure of
      hundreds of nats per tick (the abrupt stop) engages within one or two ticks instead
      of after a fixed dwell -- during a fixed dwell the learned law keeps accelerating up
      against the brake, raising force and jerk. With ``guard_engage_nats = 0`` the
      older rule is used: engage after ``guard_engage_s`` of consecutive ticks with
      ``l < guard_threshold``;
    * *release* after ``guard_release_s`` of consecutive ticks with
      ``l > guard_threshold + guard_release_nats`` (the state must be well back inside
      the data, for a while, before the learned behaviour is trusted again);
    * the blend factor ``alpha`` (1 = learned, 0 = passive follower) follows the latch
      through a first-order filter of time constant ``guard_tau`` (a smooth hand-over, not
      a switch; it changes by at most ``dt / guard_tau`` per tick) and is snapped to
      exactly 1 once it is within ``1e-3`` of it after a release, so a trial in which the
      guard never engages is bit-identical to the unguarded controller;
    * *escalating release*: the ``k``-th release of a trial (``k = 0, 1, ...``) needs
      ``guard_release_s * guard_release_backoff**k`` of sustained recovery, so every
      re-engagement -- the evidence that the previous hand-back was premature -- doubles
      (for ``guard_release_backoff = 2``) the evidence the next one needs. The first
      release is unchanged; in a trial of length ``T`` at most
      ``floor(log2(T / guard_release_s + 1))`` releases fit (the hold times sum to
      ``guard_release_s (2**n - 1)``), so the guard engages at most one time more than
      that, however long the partner keeps releasing and resisting. Without it a partner
      who stops at mid-height goes quiet, the quiet rule hands back to a learned law that
      restarts from rest at a height no demonstration rests at, the partner resists and
      the guard engages again 0.1-0.3 s later, every ``guard_release_s`` until the end.
      ``guard_release_backoff = 1`` (default) keeps a fixed release time;
    * *predicted quiet release* (``guard_quiet_predicted``): the quiet rule counts a tick
      only if the sample the learned law would command at the current state,
      ``(x, xd_hat, F)``, lies ``guard_release_nats`` above the threshold -- a hand-back at
      rest is allowed only where the law's own next move is a demonstrated one, not where
      it would restart from rest at a height no demonstration rests at. Off by default;
    * *goal hold*: while the guard is engaged and the beam is within ``guard_goal_band`` of
      the taught goal height ``guard_goal_x`` (the mean end height of the demonstrations),
      neither release rule applies: the lift is finished there, the passive follower holds
      it (and still moves with the person, who can take the beam out of the band, after
      which the release rules apply again). Handing back at the goal gains nothing -- the
      learned law should rest there -- and measured it does not rest: its velocity target
      at the goal keeps a small upward drift, the partner resists (``F < 0``), and with the
      robot-leader components a resisting force maps to an upward velocity target, so the
      learned law lurches up, leaves the data and the guard engages again about once per
      second (release/re-engage cycling until the time limit, ending unsettled).
      ``guard_goal_x = None`` (default; ``nan`` is read the same) disables the hold.

    Attributes:
        kp: Position gain ``kappa^p`` (1/s^2).
        kv: Velocity gain ``kappa^v`` (1/s).
        dt: Control period (s).
        max_accel: ``|xdd*|`` limit (m/s^2).
        max_speed: ``|xd*|`` limit (m/s).
        guard: Enable the out-of-distribution guard.
        guard_threshold: ``log p(xi)`` below which a tick counts as out of distribution
            (nats; see :func:`~lfd_drake.learning.lifting.guard.guard_threshold`).
        guard_engage_nats: CUSUM level of the accumulated deficit ``sum(threshold - l)``
            that engages the guard (nats; see
            :func:`~lfd_drake.learning.lifting.guard.cusum_engage_level`); ``0`` selects
            the consecutive-time rule ``guard_engage_s``.
        guard_engage_s: Sustained time below the threshold that engages the guard when
            ``guard_engage_nats = 0`` (s).
        guard_release_nats: Level hysteresis of the release (nats above the threshold).
        guard_release_s: Sustained time above the release level that releases it (s);
            the time of the first release of a trial.
        guard_release_backoff: Growth factor (``>= 1``) of the release time after each
            release: the ``k``-th release (``k`` releases before it) needs
            ``guard_release_s * guard_release_backoff**k``; ``1``: fixed time.
        guard_quiet_predicted: The quiet release also needs
            ``log p(x, xd_hat, F) > guard_threshold + guard_release_nats`` (the learned
            law's commanded velocity ``xd_hat`` in place of the measured one).
        guard_tau: Time constant of the blend factor's first-order filter (s).
        guard_damping: Damping ``B_c`` of the passive follower ``xd = F / B_c`` (N s/m).
        guard_max_jerk: While the guard blends (``alpha < 1``) the commanded acceleration
            changes by at most ``guard_max_jerk dt`` per tick (m/s^3; ``inf``: no limit), so
            the hand-over to the passive follower -- a velocity reversal against a braking
            partner -- is not itself a jerk. The learned behaviour (``alpha = 1``) is never
            limited (eq. (4) as in the paper).
        guard_quiet_force, guard_quiet_speed: Second release condition: the interaction
            has gone quiet, ``|F| < guard_quiet_force`` and ``|xd| < guard_quiet_speed``
            (nobody pushes and the beam rests), for ``guard_release_s``. Without it a beam
            left at rest at mid-height -- a state no demonstration contains, so ``log p``
            stays low -- keeps both partners passive forever. ``guard_quiet_force = 0``
            disables it.
        guard_goal_x: Taught goal height of the goal hold (m; ``None`` or ``nan``: no hold).
        guard_goal_band: Half-width of the goal hold's band around ``guard_goal_x`` (m).
        fault_hold_ticks: Consecutive bad samples after which the held command decays
            to zero (the robot stops rather than coasting blind).
    """

    kp: float = 4.0
    kv: float = 12.0
    dt: float = 0.005
    max_accel: float = 3.0
    max_speed: float = 0.6
    guard: bool = False
    guard_threshold: float = -np.inf
    guard_engage_nats: float = 0.0
    guard_engage_s: float = 0.1
    guard_release_nats: float = 5.0
    guard_release_s: float = 0.5
    guard_release_backoff: float = 1.0
    guard_quiet_predicted: bool = False
    guard_tau: float = 0.1
    guard_damping: float = 60.0
    guard_max_jerk: float = np.inf
    guard_quiet_force: float = 0.0
    guard_quiet_speed: float = 0.0
    guard_goal_x: float | None = None
    guard_goal_band: float = 0.0
    fault_hold_ticks: int = 40

    def __post_init__(self):
        for name in ("kp", "kv", "dt", "max_accel", "max_speed", "guard_engage_nats",
                     "guard_engage_s",
                     "guard_release_nats", "guard_release_s", "guard_tau", "guard_damping",
                     "guard_quiet_force", "guard_quiet_speed", "guard_goal_band"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (np.isfinite(self.guard_release_backoff) and self.guard_release_backoff >= 1.0):
            raise ValueError(f"guard_release_backoff must be finite and >= 1, got "
                             f"{self.guard_release_backoff!r}")
        if not self.guard_max_jerk > 0:
            raise ValueError(f"guard_max_jerk must be > 0, got {self.guard_max_jerk!r}")
        if self.dt <= 0 or self.guard_damping <= 0:
            raise ValueError("dt and guard_damping must be > 0")
        if self.guard_goal_x is not None and np.isinf(self.guard_goal_x):
            raise ValueError(f"guard_goal_x must be finite, nan or None, got "
                             f"{self.guard_goal_x!r}")

    @property
    def engage_ticks(self) -> int:
        """``guard_engage_s`` in control ticks (at least 1)."""
        return max(1, int(round(self.guard_engage_s / self.dt)))

    @property
    def release_ticks(self) -> int:
        """``guard_release_s`` in control ticks (at least 1): the first release's time."""
        return max(1, int(round(self.guard_release_s / self.dt)))

    def release_ticks_after(self, k: int) -> int:
        """Control ticks of sustained recovery the release needs after ``k`` releases of
        the trial: ``guard_release_s * guard_release_backoff**k`` (at least 1)."""
        if k < 0:
            raise ValueError(f"k must be >= 0, got {k}")
        if self.guard_release_backoff == 1.0:
            return self.release_ticks
        growth = self.guard_release_backoff ** min(int(k), 1000)
        return max(1, int(round(min(self.guard_release_s * growth / self.dt, 2.0**62))))


def begin_tick(state, size: int, x: float, xd: float, f: float, fault_hold_ticks: int,
               decay: float) -> tuple[np.ndarray, bool]:
    """The fault handling every admittance law starts its tick with.

    Copies ``state`` (checking its shape). On a non-finite sample it raises ``FAULT``,
    counts the bad tick and, once more than ``fault_hold_ticks`` bad ticks follow each other,
    decays ``XD_STAR`` by ``decay``; on a good sample it clears both.

    Returns:
        ``(new_state, good)``: when ``good`` is False the tick is over and ``new_state`` is
        its result.
    """
    s = np.array(state, dtype=float)
    if s.shape != (size,):
        raise ValueError(f"state must have shape ({size},), got {s.shape}")
    if not (np.isfinite(x) and np.isfinite(xd) and np.isfinite(f)):
        s[FAULT] = 1.0
        s[BAD_TICKS] += 1.0
        if s[BAD_TICKS] > fault_hold_ticks:
            s[XD_STAR] *= decay
        return s, False
    s[FAULT] = 0.0
    s[BAD_TICKS] = 0.0
    return s, True


class AdmittanceLaw:
    """Eq. (4) with the guard and the fault policy, as a step on a flat state vector.

    The state layout is the module's (:data:`STATE_NAMES`, named by the index constants
    :data:`XD_STAR` ... :data:`GUARD_RELEASES`, then :data:`FORWARD` for the HMM variant).

    Per tick with a finite sample ``(x, xd, F)``::

        xd_hat, x_hat = GMR(x, xd, F)                        eqs. (2)-(3)
        on = latch(log p(xi), x)                             guard (see AdmittanceParams)
        a  = lowpass(1 - on)                                 1 when the guard is disabled
        xd_t = a xd_hat + (1 - a) F / B_c                    passive follower blend
        xdd* = a kp (x_hat - x) + kv (xd_t - xd)             eq. (4), clipped
                                                             (and jerk-limited if a < 1)
        xd*  <- clip(xd* + dt xdd*)                          explicit Euler

    A non-finite sample holds ``xd*`` for ``fault_hold_ticks`` ticks then lets it decay
    towards 0 with the guard's time constant, raises ``fault`` and leaves every other state
    untouched (the HMM's forward variable too); the next good sample clears ``fault`` and
    the law resumes from the held command.

    HMM weights (``hmm`` given): the forward variable ``alpha_t`` over the merged
    components, updated by :func:`lfd_drake.learning.hmm.forward.forward_predict` /
    :func:`~lfd_drake.learning.hmm.forward.forward_update` with the joint emission
    ``N(xi; mu_k, S_k)``, replaces the GMR weights of both regressions and gives the role
    split.

    Args:
        model: :class:`~lfd_drake.learning.lifting.roles.LiftingGMR`.
        params: :class:`AdmittanceParams`.
        hmm: Optional ``(startprob, transmat)`` over the ``K`` components.
    """

    STATE = STATE_NAMES

    def __init__(self, model: LiftingGMR, params: AdmittanceParams, hmm=None):
        if not isinstance(model, LiftingGMR):
            raise TypeError(f"model must be a LiftingGMR, got {type(model).__name__}")
        if not isinstance(params, AdmittanceParams):
            raise TypeError(f"params must be AdmittanceParams, got {type(params).__name__}")
        self.model = model
        self.params = params
        self.n_base = N_BASE
        k = model.n_components
        if hmm is not None:
            start, trans = (np.asarray(a, dtype=float) for a in hmm)
            if start.shape != (k,) or trans.shape != (k, k):
                raise ValueError(f"hmm must be (startprob ({k},), transmat ({k},{k})), got "
                                 f"{start.shape}, {trans.shape}")
            self._start = start
            self._trans = trans
        self.hmm = hmm is not None
        self.size = N_BASE + (k if self.hmm else 0)
        self._engage = params.engage_ticks
        self._release_ticks = lru_cache(maxsize=64)(params.release_ticks_after)
        self._blend = min(1.0, params.dt / params.guard_tau) if params.guard_tau > 0 else 1.0
        self._decay = float(np.exp(-params.dt / max(params.guard_tau, params.dt)))
        goal = params.guard_goal_x
        self._goal_x = float("nan") if goal is None else float(goal)

    def initial_state(self, xd_star: float = 0.0) -> np.ndarray:
        """The state before the first tick: commanded ``xd_star``, ``p_leader = 0.5``,
        ``alpha = 1`` and (HMM) the forward variable not started."""
        s = np.zeros(self.size)
        s[XD_STAR] = xd_star
        s[P_LEADER] = 0.5
        s[GUARD_ALPHA] = 1.0
        if self.hmm:
            s[FORWARD] = np.nan  # forward variable not started
        return s

    def _guard(self, s: np.ndarray, ll: float, x: float, xd: float, f: float,
               xd_hat: float = 0.0) -> None:
        """Latch with level/time hysteresis and the goal hold, then the smooth blend factor
        (in place)."""
        p = self.params
        if s[GUARD_ON] < 0.5:  # learned behaviour: accumulate the evidence of a departure
            if p.guard_engage_nats > 0.0:
                s[GUARD_COUNT] = max(0.0, s[GUARD_COUNT] + (p.guard_threshold - ll))
                engage = s[GUARD_COUNT] >= p.guard_engage_nats
            else:
                s[GUARD_COUNT] = s[GUARD_COUNT] + 1.0 if ll < p.guard_threshold else 0.0
                engage = s[GUARD_COUNT] >= self._engage
            if engage:
                s[GUARD_ON], s[GUARD_COUNT] = 1.0, 0.0
        elif abs(x - self._goal_x) <= p.guard_goal_band:  # goal hold (False for nan)
            s[GUARD_COUNT] = 0.0
        else:  # passive: count the sustained recovery
            back = ll > p.guard_threshold + p.guard_release_nats or (
                abs(f) < p.guard_quiet_force and abs(xd) < p.guard_quiet_speed and (
                    not p.guard_quiet_predicted or self.model.log_likelihood(
                        (x, xd_hat, f)) > p.guard_threshold + p.guard_release_nats))
            s[GUARD_COUNT] = s[GUARD_COUNT] + 1.0 if back else 0.0
            if s[GUARD_COUNT] >= self._release_ticks(int(s[GUARD_RELEASES])):
                s[GUARD_ON], s[GUARD_COUNT] = 0.0, 0.0
                s[GUARD_RELEASES] += 1.0
        target = 1.0 - s[GUARD_ON]
        a = s[GUARD_ALPHA] + (target - s[GUARD_ALPHA]) * self._blend
        if target == 1.0 and a > 1.0 - 1e-3:
            a = 1.0
        s[GUARD_ALPHA] = a

    def step(self, state, x: float, xd: float, f: float) -> np.ndarray:
        """One control tick; returns the new state (the input ``state`` is not modified)."""
        p = self.params
        s, good = begin_tick(state, self.size, x, xd, f, p.fault_hold_ticks, self._decay)
        if not good:
            return s
        weights = None
        if self.hmm:
            log_b = self.model.joint_log_terms(np.array([x, xd, f])) - self.model.log_weights
            alpha = s[FORWARD]
            pred = forward_predict(alpha, self._trans, bool(np.isnan(alpha[0])), self._start)
            weights, _ = forward_update(pred, log_b)
            s[FORWARD] = weights
        xd_hat, x_hat, p_leader, ll = self.model.tick(x, xd, f, weights)
        s[P_LEADER] = float(self.model.leader_mask @ weights) if self.hmm else p_leader
        s[LOG_LIKELIHOOD] = ll
        if p.guard:
            self._guard(s, ll, x, xd, f, xd_hat)
        else:
            s[GUARD_ALPHA] = 1.0
        a = s[GUARD_ALPHA]
        s[XD_HAT], s[X_HAT] = xd_hat, x_hat
        if a == 1.0:
            acc = _clip(p.kp * (x_hat - x) + p.kv * (xd_hat - xd), -p.max_accel, p.max_accel)
        else:
            xd_target = a * xd_hat + (1.0 - a) * f / p.guard_damping
            acc = _clip(a * p.kp * (x_hat - x) + p.kv * (xd_target - xd), -p.max_accel,
                        p.max_accel)
            step = p.guard_max_jerk * p.dt
            acc = _clip(acc, s[XDD_STAR] - step, s[XDD_STAR] + step)
        s[XDD_STAR] = acc
        s[XD_STAR] = _clip(s[XD_STAR] + p.dt * acc, -p.max_speed, p.max_speed)
        return s
