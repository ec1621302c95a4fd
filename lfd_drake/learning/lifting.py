"""Learning side of the collaborative lifting task: role-merged GMM, GMR eqs. (2)-(4).

The robot's behaviour is described by the joint variable ``xi = (x, xd, F)``: gripper
height ``x`` (m), vertical gripper velocity ``xd`` (m/s) and the vertical wrist force ``F``
(N, positive when the partner pulls the object up, i.e. the force that the object exerts on
the robot's wrist, tared by the robot's nominal share of the object weight).

Pieces (all numpy, no Drake):

* :func:`min_jerk` -- the minimum-jerk position/velocity plan used by simulated partners.
* :func:`fit_role_mixture` -- one GMM (scikit-learn EM, k-means init, ``K`` by BIC) per
  demonstrated role, merged into one mixture with *equal* role priors ``P = 1/2`` (each role
  was demonstrated on purpose; the prior should not depend on how long the lifts were).
  ``component_source_ == 0`` marks components learned while the robot *led* (teacher leads,
  partner follows) and ``1`` those learned while it *followed*.
* :class:`LiftingGMR` -- the two regressions of the control scheme, eq. (2) with weights
  (3): ``xd_hat = E[xd | x, F]`` and ``x_hat = E[x | xd, F]``, each with its conditional
  variance, plus the joint log-likelihood ``log p(xi)`` and the per-role responsibility split
  ``sum_{k in role} h_k(xi)`` of the current sample (eq. (3) on the full ``xi``). All
  per-component matrices are cached, so one tick is a handful of 2x2 / 3x3 mat-vecs.
* :class:`AdmittanceLaw` -- eq. (4), ``xdd* = kp (x_hat - x) + kv (xd_hat - xd)``, integrated
  (explicit Euler, one control period) to the reference velocity ``xd*`` with acceleration and
  velocity limits, the out-of-distribution guard and the sensor-fault policy, written as a
  pure function of a flat state vector so a Drake system can keep the state in its context.
* :func:`fit_role_hmm` -- the HMM the paper argues against (end of its Sec. IV.C): states are
  the merged components, start and transition probabilities learned by Baum-Welch (hmmlearn)
  on the demonstrations with the emissions frozen.
* :class:`PartnerParams`, :func:`sample_partner`, :func:`partner_force` -- simulated human
  partners (leader impedance, variable-damping follower, switching, abrupt stop).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy import linalg
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gmr import GMR, check_samples
from lfd_drake.learning.serialization import load_arrays, save_arrays

__all__ = [
    "X", "XD", "F", "LEADER", "FOLLOWER", "min_jerk", "fit_role_mixture", "LiftingGMR",
    "AdmittanceParams", "AdmittanceLaw", "fit_role_hmm", "PartnerParams", "sample_partner",
    "partner_force", "BEHAVIOURS", "guard_threshold", "heldout_loglik", "cusum_engage_level",
    "GuardCalibration", "LiftingModelFile", "LIFTING_FORMAT", "save_lifting_model",
    "load_lifting_model",
]

#: Column indices of the joint vector ``(x, xd, F)``.
X, XD, F = 0, 1, 2
#: ``component_source_`` labels: components learned while the robot led / followed.
LEADER, FOLLOWER = 0, 1
_LOG_2PI = float(np.log(2.0 * np.pi))


def logsumexp(a) -> float:
    """``log(sum(exp(a)))`` of a 1-D array (numpy only; scipy's is ~10x slower per tick)."""
    m = float(np.max(a))
    if m == -np.inf:
        return -np.inf
    return m + float(np.log(np.sum(np.exp(a - m))))


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


# ------------------------------------------------------------------------------ plans
def min_jerk(t, t0: float, duration: float, x0: float, x1: float) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk plan from ``x0`` (at ``t0``) to ``x1`` (at ``t0 + duration``).

    ``x(s) = x0 + (x1 - x0)(10 s^3 - 15 s^4 + 6 s^5)`` with ``s = (t - t0)/duration`` clipped
    to [0, 1]; the velocity is its time derivative (zero outside the motion).

    Returns:
        ``(position, velocity)`` with the shape of ``t``.
    """
    if not duration > 0:
        raise ValueError(f"duration must be > 0, got {duration}")
    tt = np.asarray(t, dtype=float)
    s = np.clip((tt - t0) / duration, 0.0, 1.0)
    pos = x0 + (x1 - x0) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    vel = (x1 - x0) / duration * (30 * s**2 - 60 * s**3 + 30 * s**4)
    return pos, vel


def _min_jerk_scalar(t: float, t0: float, duration: float, x0: float,
                     x1: float) -> tuple[float, float]:
    """:func:`min_jerk` for one time instant in plain floats (the per-tick partner path)."""
    s = _clip((t - t0) / duration, 0.0, 1.0)
    s2 = s * s
    return (x0 + (x1 - x0) * s2 * s * (10.0 - 15.0 * s + 6.0 * s2),
            (x1 - x0) / duration * 30.0 * s2 * (1.0 - 2.0 * s + s2))


# ------------------------------------------------------------------------------ fitting
def fit_role_mixture(leader_demos, follower_demos, n_components="bic", bic_candidates=(2, 3, 4,
                     5, 6), covariance_reg: float = 1e-5, random_state=None) -> GMR:
    """Fit one GMM per role and merge them (robot-leader components first).

    Args:
        leader_demos: List of ``(T_i, 3)`` arrays ``(x, xd, F)`` recorded while the robot
            (teleoperated by the teacher) led.
        follower_demos: Same, recorded while the robot followed.
        n_components: ``int`` or ``"bic"`` (per role, over ``bic_candidates``).
        bic_candidates: Candidates for BIC.
        covariance_reg: Added to every covariance diagonal (degenerate data stay PD).
        random_state: Seed or ``numpy.random.Generator`` for the EM initialisation.

    Returns:
        Merged :class:`GMR` with equal role priors and ``component_source_`` labels
        :data:`LEADER` / :data:`FOLLOWER`.

    Raises:
        ValueError: empty role, wrong shapes, NaN, or fewer samples than components.
    """
    gmrs = []
    for name, demos in (("leader_demos", leader_demos), ("follower_demos", follower_demos)):
        if len(demos) == 0:
            raise ValueError(f"{name} is empty; both roles need demonstrations")
        arrs = [check_samples(d) for d in demos]
        for a in arrs:
            if a.shape[1] != 3:
                raise ValueError(f"{name}: every demonstration must have 3 columns (x, xd, F),"
                                 f" got shape {a.shape}")
        data = np.concatenate(arrs)
        k = n_components
        if isinstance(k, int) and data.shape[0] < k:
            raise ValueError(f"{name}: fewer samples ({data.shape[0]}) than components ({k})")
        gmrs.append(GMR(n_components=k, bic_candidates=bic_candidates,
                        covariance_reg=covariance_reg, random_state=random_state,
                        n_init=1).fit(data, [len(a) for a in arrs]))
    return GMR.merge(gmrs, priors=[0.5, 0.5])


# ------------------------------------------------------------------------------ GMR
class LiftingGMR:
    """The two GMR queries of the lifting controller with cached per-component matrices.

    For component ``k`` with joint mean ``mu_k`` and covariance ``S_k`` over ``(x, xd, F)``:

    * velocity regression (inputs ``(x, F)``): ``m^v_k = mu_xd + A^v_k ([x, F] - mu^v_k)``,
      ``A^v_k = S_(xd,in) S_(in,in)^-1``, conditional variance ``s^v_k``;
    * position regression (inputs ``(xd, F)``): same with ``x`` as the output.

    Weights: ``mode="input"`` (default) uses the textbook GMR weights -- eq. (3) evaluated on
    the *input* marginals, ``h_k ∝ pi_k N([x,F]; mu^v_k, S^v_k)`` for the velocity and
    ``∝ pi_k N([xd,F]; ...)`` for the position -- so each output is exactly ``E[. | inputs]``
    (and matches the ``gmr`` package). ``mode="joint"`` uses eq. (3) as printed, one set of
    weights from the full sample, ``h_k ∝ pi_k N(xi; mu_k, S_k)``, for both outputs;
    ``mode="mixed"`` uses the input weights for the velocity and the joint weights for the
    position. The
    role split and the log-likelihood always use the full sample (they describe the current
    ``(x, xd, F)``, not one regression). The paper's ``N(.)`` in (3) omits ``pi_k``; with the
    merged, fitted priors we keep them (EM's responsibilities).

    The mixture variances (law of total variance) are returned for both outputs.

    Args:
        gmr: Fitted (merged) :class:`GMR` over ``(x, xd, F)``.
        mode: ``"input"``, ``"joint"`` or ``"mixed"``.
    """

    def __init__(self, gmr: GMR, mode: str = "input"):
        gmr._check_fitted()
        if gmr.n_features_in_ != 3:
            raise ValueError(f"the lifting GMR needs a 3-D mixture (x, xd, F), got "
                             f"{gmr.n_features_in_}-D")
        if mode not in ("input", "joint", "mixed"):
            raise ValueError(f"mode must be 'input', 'joint' or 'mixed', got {mode!r}")
        self.gmr = gmr
        self.mode = mode
        self.n_components = gmr.n_components_
        self.source = gmr.component_source_.copy()
        self.leader_mask = (self.source == LEADER).astype(float)
        self.log_weights = np.log(np.maximum(gmr.weights_, 1e-300))
        self.vel = gmr.regressor([X, F], [XD])
        self.pos = gmr.regressor([XD, F], [X])
        mu, cov = gmr.means_, gmr.covariances_
        chol = np.stack([linalg.cholesky(c, lower=True) for c in cov])
        self._mu = mu.copy()
        self._linv = np.stack([linalg.solve_triangular(c, np.eye(3), lower=True) for c in chol])
        self._log_norm = -0.5 * (3 * _LOG_2PI + 2.0 * np.log(
            np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1))
        # Flattened copies of the cached regression terms for the per-tick path.
        self._vA, self._vb = self.vel.A[:, 0, :].copy(), self.vel.b[:, 0].copy()
        self._pA, self._pb = self.pos.A[:, 0, :].copy(), self.pos.b[:, 0].copy()
        self._vvar = self.vel.cond_cov[:, 0, 0].copy()
        self._pvar = self.pos.cond_cov[:, 0, 0].copy()
        self._W = self._tick_matrix()
        k = self.n_components
        self._phi = np.empty(10)
        self._phi[9] = 1.0
        self._sl = (slice(0, k), slice(k, 2 * k), slice(2 * k, 3 * k), slice(3 * k, 4 * k),
                    slice(4 * k, 5 * k))

    def _tick_matrix(self) -> np.ndarray:
        """``(5K, 10)`` matrix ``W`` with ``W phi(xi)`` = every per-component term of a tick.

        ``phi = [x^2, xd^2, F^2, x xd, x F, xd F, x, xd, F, 1]``. A Gaussian log term over a
        subset ``S`` of ``(x, xd, F)`` with mean ``m``, precision ``P`` and constant ``c``
        (``log pi_k`` + normaliser) is the quadratic ``c - 0.5 (z - m)^T P (z - m)``, i.e.
        linear in ``phi``: ``-0.5 P_ii`` on ``z_i^2``, ``-P_ij`` on ``z_i z_j``, ``(P m)_i``
        on ``z_i`` and ``c - 0.5 m^T P m`` on 1. Rows ``0:K`` are the joint terms (eq. (3)
        on the full sample), ``K:2K`` the ``(x, F)`` marginal terms (velocity regression
        weights), ``2K:3K`` the ``(xd, F)`` ones (position regression), ``3K:4K`` the
        velocity component means ``b + A [x, F]`` and ``4K:5K`` the position ones -- so one
        tick is one ``(5K, 10)`` mat-vec and a few length-``K`` reductions.
        """
        k = self.n_components
        mu, cov = self.gmr.means_, self.gmr.covariances_
        quad = {(0, 0): 0, (1, 1): 1, (2, 2): 2, (0, 1): 3, (0, 2): 4, (1, 2): 5}
        w = np.zeros((5 * k, 10))
        for row0, idx in ((0, [X, XD, F]), (k, [X, F]), (2 * k, [XD, F])):
            ii = np.array(idx)
            for j in range(k):
                m = mu[j, ii]
                prec = np.linalg.inv(cov[j][np.ix_(ii, ii)])
                sign, logdet = np.linalg.slogdet(cov[j][np.ix_(ii, ii)])
                c = self.log_weights[j] - 0.5 * (ii.size * _LOG_2PI + logdet)
                r = w[row0 + j]
                for a in range(ii.size):
                    for b in range(a, ii.size):
                        key = (int(ii[a]), int(ii[b]))
                        r[quad[key]] += -0.5 * prec[a, b] if a == b else -prec[a, b]
                pm = prec @ m
                for a in range(ii.size):
                    r[6 + ii[a]] += pm[a]
                r[9] = c - 0.5 * m @ pm
        for j in range(k):
            w[3 * k + j, [6, 8]] = self._vA[j]
            w[3 * k + j, 9] = self._vb[j]
            w[4 * k + j, [7, 8]] = self._pA[j]
            w[4 * k + j, 9] = self._pb[j]
        return w

    def _terms(self, x: float, xd: float, f: float):
        phi = self._phi
        phi[0], phi[1], phi[2] = x * x, xd * xd, f * f
        phi[3], phi[4], phi[5] = x * xd, x * f, xd * f
        phi[6], phi[7], phi[8] = x, xd, f
        return self._W @ phi

    def tick(self, x: float, xd: float, f: float, weights=None) -> tuple:
        """Per-tick fast path of :meth:`query`: ``(xd_hat, x_hat, p_leader, log_lik)``.

        Same numbers as :meth:`query` (to round-off), without the variances, the dict and
        the input validation (the caller checks finiteness).
        """
        out = self._terms(x, xd, f)
        sj, sv, sp, smv, smp = self._sl
        lj = out[sj]
        m = lj.max()
        e = np.exp(lj - m)
        tot = e.sum()
        ll = float(m + np.log(tot))
        p_leader = float(self.leader_mask @ e) / float(tot)
        mv, mp = out[smv], out[smp]
        if weights is not None:
            xd_hat = float(weights @ mv)
            x_hat = float(weights @ mp)
        elif self.mode == "joint":
            xd_hat = float(e @ mv) / float(tot)
            x_hat = float(e @ mp) / float(tot)
        else:
            lv = out[sv]
            ev = np.exp(lv - lv.max())
            xd_hat = float(ev @ mv) / float(ev.sum())
            if self.mode == "mixed":
                x_hat = float(e @ mp) / float(tot)
            else:
                lp = out[sp]
                ep = np.exp(lp - lp.max())
                x_hat = float(ep @ mp) / float(ep.sum())
        return xd_hat, x_hat, p_leader, ll

    # ----------------------------------------------------------------- pieces
    def joint_log_terms(self, xi) -> np.ndarray:
        """``log pi_k + log N(xi; mu_k, S_k)`` for every component, ``(K,)``."""
        z = np.matmul(self._linv, (np.asarray(xi, dtype=float) - self._mu)[:, :, None])[:, :, 0]
        return self.log_weights + self._log_norm - 0.5 * np.einsum("ki,ki->k", z, z)

    def log_likelihood(self, xi) -> float:
        """``log p(xi)`` of one sample under the merged GMM."""
        return float(logsumexp(self.joint_log_terms(xi)))

    def log_likelihood_many(self, data) -> np.ndarray:
        """``log p(xi)`` of every row of an ``(N, 3)`` array."""
        d = np.asarray(data, dtype=float)
        z = np.einsum("kij,nkj->nki", self._linv, d[:, None, :] - self._mu[None])
        lp = self.log_weights + self._log_norm - 0.5 * np.einsum("nki,nki->nk", z, z)
        m = lp.max(axis=1, keepdims=True)
        return (m + np.log(np.exp(lp - m).sum(axis=1, keepdims=True)))[:, 0]

    def responsibilities(self, xi) -> np.ndarray:
        """Eq. (3) on the full sample: ``h_k(xi)``, ``(K,)``."""
        lp = self.joint_log_terms(xi)
        return np.exp(lp - logsumexp(lp))

    # ----------------------------------------------------------------- query
    def query(self, x: float, xd: float, f: float, weights=None) -> dict:
        """One tick: both regressions, variances, role split and log-likelihood.

        Args:
            x, xd, f: Current measured sample (finite).
            weights: Optional ``(K,)`` component weights used for *both* regressions (the
                HMM forward variable); default as set by ``mode``.

        Returns:
            dict with ``xd_hat``, ``x_hat``, ``xd_var``, ``x_var``, ``p_leader`` (share of the
            robot-leader components in ``h(xi)``), ``log_likelihood`` and ``h`` (``(K,)``).

        Raises:
            ValueError: non-finite input.
        """
        if not (np.isfinite(x) and np.isfinite(xd) and np.isfinite(f)):
            raise ValueError(f"lifting GMR input must be finite, got x={x}, xd={xd}, F={f}")
        xi = np.array([x, xd, f])
        lj = self.joint_log_terms(xi)
        ll = float(logsumexp(lj))
        h_joint = np.exp(lj - ll)
        vin = np.array([x, f])
        pin = np.array([xd, f])
        mv = self._vA @ vin + self._vb
        mp = self._pA @ pin + self._pb
        if weights is not None:
            hv = hp = np.asarray(weights, dtype=float)
        elif self.mode == "joint":
            hv = hp = h_joint
        else:
            lv = self.vel.log_weights + self.vel.single_terms(vin)[0]
            hv = np.exp(lv - logsumexp(lv))
            if self.mode == "mixed":
                hp = h_joint
            else:
                lp = self.pos.log_weights + self.pos.single_terms(pin)[0]
                hp = np.exp(lp - logsumexp(lp))
        xd_hat = float(hv @ mv)
        x_hat = float(hp @ mp)
        xd_var = float(hv @ (self._vvar + mv * mv) - xd_hat * xd_hat)
        x_var = float(hp @ (self._pvar + mp * mp) - x_hat * x_hat)
        return {"xd_hat": xd_hat, "x_hat": x_hat, "xd_var": max(xd_var, 0.0),
                "x_var": max(x_var, 0.0), "p_leader": float(self.leader_mask @ h_joint),
                "log_likelihood": ll, "h": h_joint}


def heldout_loglik(leader_demos, follower_demos, groups, n_components: tuple[int, int],
                   covariance_reg: float = 1e-5, random_state=None, per_lift: bool = False):
    """``log p(xi)`` of every demonstration sample under a mixture that never saw its group.

    Leave-one-group-out: for every group ``g`` (the teaching partner of a lift), both role
    GMMs are refitted (EM, k-means init, the role's ``K`` of the full model, so no BIC per
    fold) on the lifts of the *other* groups, merged with equal priors as in
    :func:`fit_role_mixture`, and the lifts of ``g`` are scored. This is the likelihood a
    lift by a person the model has not seen gets, i.e. what a new test subject looks like
    when nothing unusual happens -- the in-sample likelihood of the training lifts is
    several nats too optimistic for that (the fitted mixture hugs its own data).

    Args:
        leader_demos, follower_demos: ``(T_i, 3)`` arrays per lift and role.
        groups: ``{"leader": [g_i], "follower": [g_i]}`` group label of every lift.
        n_components: ``(K_leader, K_follower)``.
        covariance_reg: As in :func:`fit_role_mixture`.
        random_state: Seed or generator of the EM initialisations.

        per_lift: Return one array per lift instead of their concatenation.

    Returns:
        1-D array of the held-out log-likelihoods of all samples (ordered by group, then
        role, then lift), or with ``per_lift`` the list of the per-lift arrays (same order).

    Raises:
        ValueError: fewer than two groups.
    """
    demos = {"leader": [check_samples(d) for d in leader_demos],
             "follower": [check_samples(d) for d in follower_demos]}
    labels = sorted(set(groups["leader"]) | set(groups["follower"]))
    if len(labels) < 2:
        raise ValueError("held-out calibration needs demonstrations of at least two groups")
    out = []
    for g in labels:
        parts = []
        for role, k in zip(("leader", "follower"), n_components, strict=True):
            train = [d for d, gi in zip(demos[role], groups[role], strict=True) if gi != g]
            if not train:
                raise ValueError(f"group {g!r} holds every {role} demonstration")
            parts.append(GMR(n_components=int(k), covariance_reg=covariance_reg,
                             random_state=random_state, n_init=1).fit(np.concatenate(train)))
        model = LiftingGMR(GMR.merge(parts, priors=[0.5, 0.5]), mode="joint")
        for role in ("leader", "follower"):
            for d, gi in zip(demos[role], groups[role], strict=True):
                if gi == g:
                    out.append(model.log_likelihood_many(d))
    return out if per_lift else np.concatenate(out)


def guard_threshold(loglik, quantile: float = 0.005, margin: float = 0.0) -> float:
    """Out-of-distribution threshold: a low quantile of held-out log-likelihoods (nats).

    Args:
        loglik: Log-likelihood samples, normally :func:`heldout_loglik`.
        quantile: Share of normal samples allowed below the threshold.
        margin: Nats subtracted from that quantile.
    """
    ll = np.asarray(loglik, dtype=float).reshape(-1)
    if ll.size == 0 or not np.all(np.isfinite(ll)):
        raise ValueError("guard_threshold needs a non-empty finite log-likelihood sample")
    if not 0.0 < quantile < 1.0:
        raise ValueError(f"quantile must be in (0, 1), got {quantile}")
    return float(np.quantile(ll, quantile) - margin)


def cusum_engage_level(loglik_sequences, threshold: float) -> float:
    """CUSUM engage level: the largest accumulated deficit of any held-out lift (nats).

    For every sequence ``l_t`` (one held-out demonstration replay, normally from
    :func:`heldout_loglik` with ``per_lift=True``) the one-sided CUSUM
    ``S_t = max(0, S_{t-1} + threshold - l_t)`` is run from ``S_0 = 0``; the level is the
    largest ``S_t`` over all of them, i.e. the smallest level at which none of the held-out
    lifts would have engaged the guard (``S >= level`` engages; a lift reaching exactly the
    level does, which is why the level is raised by a relative ``1e-9`` and ``1e-9`` nats).
    If no held-out sample falls below the threshold the level is the deficit of a single
    sample one nat below it (1 nat).

    Raises:
        ValueError: no sequence, or non-finite values.
    """
    seqs = [np.asarray(s, dtype=float).reshape(-1) for s in loglik_sequences]
    if not seqs or not all(s.size and np.all(np.isfinite(s)) for s in seqs):
        raise ValueError("cusum_engage_level needs non-empty finite log-likelihood sequences")
    if not np.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold}")
    top = 0.0
    for seq in seqs:
        c = 0.0
        for v in threshold - seq:
            c = c + v if c + v > 0.0 else 0.0
            top = c if c > top else top
    return float(top * (1.0 + 1e-9) + 1e-9) if top > 0.0 else 1.0


# ------------------------------------------------------------------------------ eq. (4)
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
      replays (:func:`cusum_engage_level`: the largest ``S`` any held-out lift reaches), so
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
      ``guard_goal_x = nan`` (default) disables the hold.

    Attributes:
        kp: Position gain ``kappa^p`` (1/s^2).
        kv: Velocity gain ``kappa^v`` (1/s).
        dt: Control period (s).
        max_accel: ``|xdd*|`` limit (m/s^2).
        max_speed: ``|xd*|`` limit (m/s).
        guard: Enable the out-of-distribution guard.
        guard_threshold: ``log p(xi)`` below which a tick counts as out of distribution
            (nats; see :func:`guard_threshold`).
        guard_engage_nats: CUSUM level of the accumulated deficit ``sum(threshold - l)``
            that engages the guard (nats; see :func:`cusum_engage_level`); ``0`` selects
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
        guard_goal_x: Taught goal height of the goal hold (m; ``nan``: no hold).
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
    guard_goal_x: float = np.nan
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
        if np.isinf(self.guard_goal_x):
            raise ValueError(f"guard_goal_x must be finite or nan, got {self.guard_goal_x!r}")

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


class AdmittanceLaw:
    """Eq. (4) with the guard and the fault policy, as a step on a flat state vector.

    State layout (:attr:`STATE`): ``xd_star`` (reference velocity), ``fault`` (1 while the
    last sample was bad), ``p_leader``, ``log_likelihood``, ``guard_alpha`` (1 = learned
    behaviour, 0 = passive follower), ``xd_hat``, ``x_hat``, ``bad_ticks``, ``guard_on``
    (the latch), ``guard_count`` (while released: the CUSUM statistic ``S`` in nats, or
    the consecutive ticks below the threshold with ``guard_engage_nats = 0``; while engaged:
    the consecutive ticks towards the release), ``guard_releases`` (releases so far; sets
    the next release's time, see ``guard_release_backoff``),
    ``xdd_star`` (the last commanded acceleration), then,
    for the HMM-weighted variant, the ``K`` forward variables.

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
    untouched; the next good sample clears ``fault`` and the law resumes from the held
    command.

    HMM weights (``hmm`` given): the forward variable ``alpha_t`` over the merged
    components, updated with the joint emission ``N(xi; mu_k, S_k)``, replaces the GMR
    weights of both regressions and gives the role split.

    Args:
        model: :class:`LiftingGMR`.
        params: :class:`AdmittanceParams`.
        hmm: Optional ``(startprob, transmat)`` over the ``K`` components.
    """

    STATE = ("xd_star", "fault", "p_leader", "log_likelihood", "guard_alpha", "xd_hat",
             "x_hat", "bad_ticks", "guard_on", "guard_count", "xdd_star", "guard_releases")

    def __init__(self, model: LiftingGMR, params: AdmittanceParams, hmm=None):
        self.model = model
        self.params = params
        self.n_base = len(self.STATE)
        k = model.n_components
        if hmm is not None:
            start, trans = (np.asarray(a, dtype=float) for a in hmm)
            if start.shape != (k,) or trans.shape != (k, k):
                raise ValueError(f"hmm must be (startprob ({k},), transmat ({k},{k})), got "
                                 f"{start.shape}, {trans.shape}")
            self._log_start = np.log(np.maximum(start, 1e-300))
            self._trans = trans
        self.hmm = hmm is not None
        self.size = self.n_base + (k if self.hmm else 0)
        self._engage = params.engage_ticks
        self._release_ticks = lru_cache(maxsize=64)(params.release_ticks_after)
        self._blend = min(1.0, params.dt / params.guard_tau) if params.guard_tau > 0 else 1.0
        self._decay = float(np.exp(-params.dt / max(params.guard_tau, params.dt)))

    def initial_state(self, xd_star: float = 0.0) -> np.ndarray:
        s = np.zeros(self.size)
        s[0] = xd_star
        s[2] = 0.5
        s[4] = 1.0
        if self.hmm:
            s[self.n_base:] = np.nan  # forward variable not started
        return s

    def _guard(self, s: np.ndarray, ll: float, x: float, xd: float, f: float,
               xd_hat: float = 0.0) -> None:
        """Latch with level/time hysteresis and the goal hold, then the smooth blend factor
        (in place)."""
        p = self.params
        if s[8] < 0.5:  # learned behaviour: accumulate the evidence of a departure
            if p.guard_engage_nats > 0.0:
                s[9] = max(0.0, s[9] + (p.guard_threshold - ll))
                engage = s[9] >= p.guard_engage_nats
            else:
                s[9] = s[9] + 1.0 if ll < p.guard_threshold else 0.0
                engage = s[9] >= self._engage
            if engage:
                s[8], s[9] = 1.0, 0.0
        elif abs(x - p.guard_goal_x) <= p.guard_goal_band:  # goal hold (False for nan)
            s[9] = 0.0
        else:  # passive: count the sustained recovery
            back = ll > p.guard_threshold + p.guard_release_nats or (
                abs(f) < p.guard_quiet_force and abs(xd) < p.guard_quiet_speed and (
                    not p.guard_quiet_predicted or self.model.log_likelihood(
                        (x, xd_hat, f)) > p.guard_threshold + p.guard_release_nats))
            s[9] = s[9] + 1.0 if back else 0.0
            if s[9] >= self._release_ticks(int(s[11])):
                s[8], s[9] = 0.0, 0.0
                s[11] += 1.0
        target = 1.0 - s[8]
        a = s[4] + (target - s[4]) * self._blend
        if target == 1.0 and a > 1.0 - 1e-3:
            a = 1.0
        s[4] = a

    def step(self, state, x: float, xd: float, f: float) -> np.ndarray:
        """One control tick; returns the new state (the input ``state`` is not modified)."""
        p = self.params
        s = np.array(state, dtype=float)
        if s.shape != (self.size,):
            raise ValueError(f"state must have shape ({self.size},), got {s.shape}")
        if not (np.isfinite(x) and np.isfinite(xd) and np.isfinite(f)):
            s[1] = 1.0
            s[7] += 1.0
            if s[7] > p.fault_hold_ticks:
                s[0] *= self._decay
            return s
        s[1] = 0.0
        s[7] = 0.0
        weights = None
        if self.hmm:
            lj = self.model.joint_log_terms(np.array([x, xd, f])) - self.model.log_weights
            alpha = s[self.n_base:]
            if np.isnan(alpha[0]):
                la = self._log_start + lj
            else:
                with np.errstate(divide="ignore"):
                    la = np.log(alpha @ self._trans) + lj
            alpha = np.exp(la - logsumexp(la))
            s[self.n_base:] = alpha
            weights = alpha
        xd_hat, x_hat, p_leader, ll = self.model.tick(x, xd, f, weights)
        s[2] = float(self.model.leader_mask @ weights) if self.hmm else p_leader
        s[3] = ll
        if p.guard:
            self._guard(s, ll, x, xd, f, xd_hat)
        else:
            s[4] = 1.0
        a = s[4]
        s[5], s[6] = xd_hat, x_hat
        if a == 1.0:
            acc = _clip(p.kp * (x_hat - x) + p.kv * (xd_hat - xd), -p.max_accel, p.max_accel)
        else:
            xd_target = a * xd_hat + (1.0 - a) * f / p.guard_damping
            acc = _clip(a * p.kp * (x_hat - x) + p.kv * (xd_target - xd), -p.max_accel,
                        p.max_accel)
            step = p.guard_max_jerk * p.dt
            acc = _clip(acc, s[10] - step, s[10] + step)
        s[10] = acc
        s[0] = _clip(s[0] + p.dt * acc, -p.max_speed, p.max_speed)
        return s


# ------------------------------------------------------------------------------ HMM
def fit_role_hmm(gmr: GMR, demos, random_state=None, n_iter: int = 20):
    """Start and transition probabilities over the merged components by Baum-Welch.

    The emissions are the merged GMM's components (frozen, ``params="st"``); hmmlearn's EM
    learns only ``startprob`` and ``transmat`` from the demonstrations (every demonstration is
    one sequence, so nothing ever moves from a leader-role to a follower-role component).

    Returns:
        ``(startprob (K,), transmat (K, K))``.
    """
    from hmmlearn.hmm import GaussianHMM

    arrs = [check_samples(d) for d in demos]
    k = gmr.n_components_
    seed = None if random_state is None else int(np.random.default_rng(
        random_state).integers(2**31 - 1)) if not isinstance(
        random_state, np.random.Generator) else int(random_state.integers(2**31 - 1))
    hmm = GaussianHMM(n_components=k, covariance_type="full", init_params="", params="st",
                      n_iter=n_iter, random_state=seed)
    hmm.startprob_ = gmr.weights_.copy()
    hmm.transmat_ = np.full((k, k), 1.0 / k)
    hmm.means_ = gmr.means_.copy()
    hmm.covars_ = gmr.covariances_.copy()
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hmm.fit(np.concatenate(arrs), [len(a) for a in arrs])
    start = np.clip(hmm.startprob_, 0.0, None)
    trans = np.clip(hmm.transmat_, 0.0, None)
    bad = trans.sum(axis=1) <= 0
    trans[bad] = np.eye(k)[bad]  # states never visited: stay put
    return start / start.sum(), trans / trans.sum(axis=1, keepdims=True)


# ------------------------------------------------------------------------------ partners
#: Behaviours of a simulated partner: a sequence of (role, start time offset) phases.
BEHAVIOURS = ("leader", "follower", "follower_to_leader", "leader_to_follower",
              "double_switch", "abrupt_stop")


@dataclass
class PartnerParams:
    """One simulated person holding the human end of the beam.

    Attributes:
        stiffness: Leader impedance stiffness ``K`` towards the own plan (N/m).
        damping: Leader impedance damping ``B`` (N s/m).
        follower_damping: Follower damping at rest ``B_0`` (N s/m).
        follower_damping_min: Follower damping at speed ``B_min`` (N s/m).
        damping_speed: Speed ``v_c`` of the damping's exponential decay (m/s).
        hand_mass: Effective mass of hand and forearm welded to the beam end (kg).
        duration: Preferred lift duration (s) -- sets the preferred speed.
        lift: Target altitude above the start height (m).
        delay: Reaction delay: onset of the own plan and of every role change (s).
        cue_force: Upward cue a follower gives at its onset (N, held for ``cue_time``).
        cue_time: Length of that cue (s).
        tremor: Standard deviation of the force noise (N).
        behaviour: One of :data:`BEHAVIOURS`.
        switch_times: Times of the role changes (s, for the switching behaviours), or of
            the brake (abrupt stop).
    """

    stiffness: float = 250.0
    damping: float = 40.0
    follower_damping: float = 80.0
    follower_damping_min: float = 25.0
    damping_speed: float = 0.1
    hand_mass: float = 1.0
    duration: float = 2.0
    lift: float = 0.3
    delay: float = 0.2
    cue_force: float = 3.0
    cue_time: float = 0.3
    tremor: float = 0.3
    behaviour: str = "leader"
    switch_times: list = field(default_factory=list)

    def __post_init__(self):
        if self.behaviour not in BEHAVIOURS:
            raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {self.behaviour!r}")
        for name in ("stiffness", "damping", "follower_damping", "follower_damping_min",
                     "damping_speed", "hand_mass", "duration", "delay", "cue_time", "tremor"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if self.duration <= 0 or self.damping_speed <= 0 or self.hand_mass <= 0:
            raise ValueError("duration, damping_speed and hand_mass must be > 0")

    def to_dict(self) -> dict:
        return asdict(self)

    def phases(self) -> list[tuple[str, float]]:
        """``[(role, start_time)]`` with roles ``lead``, ``follow``, ``brake``."""
        b, ts = self.behaviour, list(self.switch_times)
        if b == "leader":
            return [("lead", 0.0)]
        if b == "follower":
            return [("follow", 0.0)]
        if b == "follower_to_leader":
            return [("follow", 0.0), ("lead", ts[0])]
        if b == "leader_to_follower":
            return [("lead", 0.0), ("follow", ts[0])]
        if b == "double_switch":
            return [("lead", 0.0), ("follow", ts[0]), ("lead", ts[1])]
        return [("lead", 0.0), ("brake", ts[0])]


def sample_partner(rng: np.random.Generator, behaviour: str = "leader",
                   base: PartnerParams | None = None, spread: float = 1.0) -> PartnerParams:
    """Random person (or a trial of ``base`` with the behaviour's switch times drawn).

    With ``base=None`` the person's parameters are drawn (log-uniform/uniform ranges around
    typical values); with ``base`` given only the trial-level quantities (switch times and a
    small trial-to-trial variation of ``duration``/``lift``/``delay``) are drawn.

    Args:
        rng: The generator (the only source of randomness).
        behaviour: One of :data:`BEHAVIOURS`.
        base: A person from an earlier call.
        spread: Scales the width of the person-level ranges (1 = nominal).
    """
    if behaviour not in BEHAVIOURS:
        raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {behaviour!r}")

    def lu(lo, hi):  # log-uniform, widened by spread around the geometric mean
        c, h = np.sqrt(lo * hi), np.sqrt(hi / lo) ** spread
        return float(np.exp(rng.uniform(np.log(c / h), np.log(c * h))))

    if base is None:
        p = PartnerParams(
            stiffness=lu(150.0, 400.0), damping=lu(25.0, 60.0), follower_damping=lu(50.0, 130.0),
            follower_damping_min=lu(15.0, 35.0), damping_speed=lu(0.05, 0.15),
            hand_mass=lu(0.6, 1.6), duration=lu(1.6, 2.6), lift=float(rng.uniform(0.26, 0.34)),
            delay=lu(0.12, 0.35), cue_force=float(rng.uniform(1.0, 5.0)),
            cue_time=float(rng.uniform(0.2, 0.4)), tremor=lu(0.2, 0.8), behaviour=behaviour)
    else:
        p = PartnerParams(**{**base.to_dict(), "behaviour": behaviour, "switch_times": []})
        p.duration *= float(np.exp(rng.normal(0.0, 0.08)))
        p.lift += float(rng.normal(0.0, 0.01))
        p.delay *= float(np.exp(rng.normal(0.0, 0.15)))
    t0 = p.delay
    if behaviour in ("follower_to_leader", "leader_to_follower"):
        p.switch_times = [t0 + float(rng.uniform(0.3, 0.6)) * p.duration]
    elif behaviour == "double_switch":
        a = t0 + float(rng.uniform(0.25, 0.4)) * p.duration
        p.switch_times = [a, a + float(rng.uniform(0.3, 0.45)) * p.duration]
    elif behaviour == "abrupt_stop":
        p.switch_times = [t0 + float(rng.uniform(0.4, 0.6)) * p.duration]
    return p


def partner_force(p: PartnerParams, memory: np.ndarray, t: float, x: float, xd: float,
                  x_start: float) -> tuple[float, np.ndarray]:
    """Interaction force of a simulated partner (without its weight support).

    Roles (each role change takes effect ``delay`` after its scheduled time, modelling the
    person's reaction; the very first phase starts at ``delay``):

    * ``lead``: impedance ``K (x_p - x) + B (xd_p - xd)`` towards a minimum-jerk plan from
      the height where the phase began to ``x_start + lift`` in the remaining share of
      ``duration`` (at least 40 % of it);
    * ``follow``: variable damping ``-B(xd) xd`` with ``B = B_min + (B_0 - B_min)
      exp(-|xd|/v_c)`` (dominated by damping, high at rest and low in motion), plus an upward
      cue of ``cue_force`` for ``cue_time`` at the onset if the lift has not started yet;
    * ``brake``: the abrupt stop -- a stiff (3 K, 3 B) impedance to the height at the brake
      instant.

    Args:
        p: The person.
        memory: ``(3,)`` array ``[phase_index_started, phase_x0, phase_t0]`` updated in place
            semantics (a new array is returned); start with ``[-1, nan, nan]``.
        t, x, xd: Time and beam end state.
        x_start: Height at the start of the trial.

    Returns:
        ``(force, memory)``.
    """
    phases = p.phases()
    idx = -1
    for i, (_, ts) in enumerate(phases):
        if t >= ts + p.delay:
            idx = i
    mem = np.array(memory, dtype=float)
    if idx < 0:
        return 0.0, mem
    role, ts = phases[idx]
    if int(mem[0]) != idx:
        mem[:] = (idx, x, t)
    x0, t0 = float(mem[1]), float(mem[2])
    goal = x_start + p.lift
    if role == "lead":
        remaining = (goal - x0) / max(p.lift, 1e-6)
        dur = p.duration * _clip(remaining, 0.4, 1.0)
        xp, vp = _min_jerk_scalar(t, t0, dur, x0, goal)
        return float(p.stiffness * (xp - x) + p.damping * (vp - xd)), mem
    if role == "brake":
        return float(3.0 * p.stiffness * (x0 - x) - 3.0 * p.damping * xd), mem
    b = p.follower_damping_min + (p.follower_damping - p.follower_damping_min) * np.exp(
        -abs(xd) / p.damping_speed)
    cue = p.cue_force if (idx == 0 and t - t0 < p.cue_time) else 0.0
    return float(-b * xd + cue), mem


# ------------------------------------------------------------------------------ files
#: Layout version of the lifting model file (header parameter ``lifting_format``). 1: only
#: ``guard_threshold`` (files without the parameter); 2: the full :class:`GuardCalibration`.
LIFTING_FORMAT = 2


@dataclass(frozen=True)
class GuardCalibration:
    """The out-of-distribution guard's learned parameters (all from the demonstrations).

    Attributes:
        threshold: Log-likelihood threshold (nats, :func:`guard_threshold` of the held-out
            log-likelihoods).
        engage_nats: CUSUM engage level (nats, :func:`cusum_engage_level`; ``0`` selects the
            fixed-dwell rule).
        goal_x: Taught goal height of the goal hold (m, the mean end height of the
            demonstrations; ``nan``: no goal hold).
    """

    threshold: float
    engage_nats: float = 0.0
    goal_x: float = float("nan")

    def __post_init__(self):
        if not np.isfinite(self.threshold):
            raise ValueError(f"threshold must be finite, got {self.threshold!r}")
        if not (np.isfinite(self.engage_nats) and self.engage_nats >= 0.0):
            raise ValueError(f"engage_nats must be finite and >= 0, got {self.engage_nats!r}")
        if np.isinf(self.goal_x):
            raise ValueError(f"goal_x must be finite or nan, got {self.goal_x!r}")


class LiftingModelFile(NamedTuple):
    """What :func:`load_lifting_model` returns.

    Attributes:
        gmr: The merged :class:`GMR`.
        hmm: ``(startprob, transmat)``.
        guard: :class:`GuardCalibration`.
        extra: The caller's additional JSON parameters and arrays stored with
            :func:`save_lifting_model`, ``{"params": {...}, "arrays": {...}}``.
    """

    gmr: GMR
    hmm: tuple
    guard: GuardCalibration
    extra: dict


def save_lifting_model(path: str | Path, gmr: GMR, hmm, guard: GuardCalibration,
                       extra_params: dict | None = None,
                       extra_arrays: dict | None = None) -> Path:
    """Write the merged mixture, the HMM and the guard calibration as ``.npz`` + JSON header.

    The header's ``params`` hold ``lifting_format`` (:data:`LIFTING_FORMAT`), the guard's
    ``guard_threshold``, ``guard_engage_nats`` and ``guard_goal_x`` (JSON ``null`` for
    ``nan``), ``n_samples`` and, under ``extra``, ``extra_params`` (JSON-serialisable).
    ``extra_arrays`` are stored as ``extra__<name>`` arrays.

    Args:
        path: Target file (``.npz`` appended when missing).
        gmr: The merged mixture.
        hmm: ``(startprob, transmat)``.
        guard: :class:`GuardCalibration` (a bare ``float`` is read as a threshold with the
            fixed-dwell rule and no goal hold).
        extra_params, extra_arrays: Optional caller data (e.g. demonstration statistics).
    """
    if not isinstance(guard, GuardCalibration):
        guard = GuardCalibration(float(guard))
    start, trans = hmm
    arrays = {"weights": gmr.weights_, "means": gmr.means_, "covariances": gmr.covariances_,
              "component_source": gmr.component_source_, "startprob": start,
              "transmat": trans}
    for name, value in (extra_arrays or {}).items():
        arrays[f"extra__{name}"] = value
    goal = None if np.isnan(guard.goal_x) else float(guard.goal_x)
    return save_arrays(path, "LiftingModel", arrays, {
        "lifting_format": LIFTING_FORMAT, "guard_threshold": float(guard.threshold),
        "guard_engage_nats": float(guard.engage_nats), "guard_goal_x": goal,
        "n_samples": int(gmr.n_samples_), "extra": dict(extra_params or {})})


def load_lifting_model(path: str | Path) -> LiftingModelFile:
    """Read :func:`save_lifting_model`'s file.

    Files of format 1 (no ``lifting_format`` in the header; they stored only the threshold)
    load with ``engage_nats = 0`` (the fixed-dwell rule, the only engage rule their
    calibration defines) and no goal hold. A format newer than :data:`LIFTING_FORMAT` is
    refused.

    Returns:
        :class:`LiftingModelFile` ``(gmr, (startprob, transmat), GuardCalibration, extra)``.

    Raises:
        FileNotFoundError: no such file.
        lfd_drake.learning.serialization.ModelFileError: not a lifting model file, or of an
            unknown format.
    """
    from lfd_drake.learning.serialization import ModelFileError

    arrays, params = load_arrays(path, "LiftingModel")
    fmt = params.get("lifting_format", 1)
    if not isinstance(fmt, int) or not 1 <= fmt <= LIFTING_FORMAT:
        raise ModelFileError(f"{path}: lifting_format {fmt!r} is not supported (this version "
                             f"reads 1..{LIFTING_FORMAT})")
    try:
        gmr = GMR.from_params(arrays["weights"], arrays["means"], arrays["covariances"],
                              arrays["component_source"], n_samples=int(params["n_samples"]))
        hmm = (arrays["startprob"], arrays["transmat"])
        if fmt == 1:
            guard = GuardCalibration(float(params["guard_threshold"]))
        else:
            goal = params.get("guard_goal_x")
            guard = GuardCalibration(float(params["guard_threshold"]),
                                     float(params["guard_engage_nats"]),
                                     float("nan") if goal is None else float(goal))
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{path}: invalid LiftingModel contents ({exc!r})") from exc
    extra = {"params": dict(params.get("extra", {})),
             "arrays": {k[len("extra__"):]: v for k, v in arrays.items()
                        if k.startswith("extra__")}}
    return LiftingModelFile(gmr, hmm, guard, extra)
