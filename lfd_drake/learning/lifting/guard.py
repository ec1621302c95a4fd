"""Calibration of the lifting controller's out-of-distribution guard, all from the
demonstrations: the held-out log-likelihood, its low quantile (the threshold), the CUSUM
engage level, and :class:`GuardCalibration` that holds them with the taught goal height.

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_drake.learning.gmr import GMR, check_samples
from lfd_drake.learning.lifting.roles import LiftingGMR

__all__ = ["heldout_loglik", "guard_threshold", "cusum_engage_level", "GuardCalibration"]


def heldout_loglik(leader_demos, follower_demos, groups, n_components: tuple[int, int],
                   covariance_reg: float = 1e-5, random_state=None, per_lift: bool = False):
    """``log p(xi)`` of every demonstration sample under a mixture that never saw its group.

    Leave-one-group-out: for every group ``g`` (the teaching partner of a lift), both role
    GMMs are refitted (EM, k-means init, the role's ``K`` of the full model, so no BIC per
    fold) on the lifts of the *other* groups, merged with equal priors as in
    :func:`~lfd_drake.learning.lifting.roles.fit_role_mixture`, and the lifts of ``g`` are
    scored. This is the likelihood a lift by a person the model has not seen gets, i.e. what
    a new test subject looks like when nothing unusual happens -- the in-sample likelihood
    of the training lifts is several nats too optimistic for that (the fitted mixture hugs
    its own data).

    Args:
        leader_demos, follower_demos: ``(T_i, 3)`` arrays per lift and role.
        groups: ``{"leader": [g_i], "follower": [g_i]}`` group label of every lift.
        n_components: ``(K_leader, K_follower)``.
        covariance_reg: As in :func:`~lfd_drake.learning.lifting.roles.fit_role_mixture`.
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
