"""Object features: the bag's discrete state relative to two people, and its distances.

:func:`object_state` discretises the object position into ``{no object, with user, with
partner, between}`` from its floor-plane distances to both torsos (the PaHMM's object
observation); :func:`hohmm_object_features` and :func:`hohmm_features` are the object
inputs of the single-layer baselines (one-hot state, or held continuous distances).

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["N_OBJECT_STATES", "OBJECT_STATES", "hohmm_features", "hohmm_object_features",
           "object_distances", "object_state", "object_states"]

#: Object states (observation symbols of the object model).
OBJECT_STATES: tuple[str, ...] = ("none", "user", "partner", "between")
N_OBJECT_STATES = len(OBJECT_STATES)


def object_state(p_object, p_user_torso, p_partner_torso, near_fraction: float = 0.35) -> int:
    """Discretise the object position into :data:`OBJECT_STATES` (index).

    With ``d_u``, ``d_p`` the Euclidean distances of the object centre to the user's and the
    partner's torso centroids, measured in the floor plane (x, y: a bag hangs well below the
    hand that holds it, so its height says little about who holds it), and
    ``q = d_u / (d_u + d_p)``: *with user* if
    ``q < near_fraction``, *with partner* if ``q > 1 - near_fraction``, otherwise *between*.
    The ratio makes the states independent of how far apart the two stand. A missing
    detection (NaN object position) is *no object* (which :class:`PaHMM` by default treats
    as an unobserved frame, see its ``observe_none``).

    Returns:
        0 (none), 1 (user), 2 (partner) or 3 (between).
    """
    po = np.asarray(p_object, dtype=float)
    if po.shape != (3,):
        raise ValueError(f"p_object must have shape (3,), got {po.shape}")
    if not np.all(np.isfinite(po)):
        return 0
    du, dp = object_distances(po, p_user_torso, p_partner_torso)
    if not np.isfinite(du) or not np.isfinite(dp) or du + dp <= 0:
        return 0
    q = du / (du + dp)
    if q < near_fraction:
        return 1
    if q > 1.0 - near_fraction:
        return 2
    return 3


def object_distances(p_object, p_user_torso, p_partner_torso) -> tuple[float, float]:
    """Floor-plane distances of the object to the user's and the partner's torso centroids."""
    po = np.asarray(p_object, dtype=float)
    du = float(np.linalg.norm(po[:2] - np.asarray(p_user_torso, dtype=float)[:2]))
    dp = float(np.linalg.norm(po[:2] - np.asarray(p_partner_torso, dtype=float)[:2]))
    return du, dp


def object_states(P_object, P_user_torso, P_partner_torso, near_fraction: float = 0.35):
    """:func:`object_state` for ``(T, 3)`` arrays -> ``(T,)`` ints."""
    po = np.asarray(P_object, dtype=float)
    pu = np.broadcast_to(np.asarray(P_user_torso, dtype=float), po.shape)
    pp = np.broadcast_to(np.asarray(P_partner_torso, dtype=float), po.shape)
    return np.array([object_state(a, b, c, near_fraction)
                     for a, b, c in zip(po, pu, pp, strict=True)], dtype=int)



def hohmm_object_features(object_states, observe_none: bool = False) -> np.ndarray:
    """One-hot encoding of the object state for the single-layer HOHMM.

    Column ``j`` is 1 when the state is the ``j``-th *observable* symbol: with
    ``observe_none`` false (the :class:`PaHMM` default) these are *with user*, *with
    partner* and *between* (3 columns), and *no object* (0) -- in this task only a missed
    detection -- is unobserved, like ``-1``; with ``observe_none`` true all 4 states
    (4 columns). An unobserved frame is a row of NaN (missing data for the Gaussian HMM:
    interpolated in training, marginalised online), so the HOHMM sees exactly the object
    observations the PaHMM's object model sees. No "hold the last state": the PaHMM does not
    hold it either.

    Args:
        object_states: ``(T,)`` indices into :data:`OBJECT_STATES`, ``-1`` = not observed.
        observe_none: See above.

    Returns:
        ``(T, 3)`` or ``(T, 4)`` floats (0/1, NaN rows for unobserved frames).
    """
    s = np.asarray(object_states, dtype=int).reshape(-1)
    if s.size and (s.min() < -1 or s.max() >= N_OBJECT_STATES):
        raise ValueError(f"object states must lie in [-1, {N_OBJECT_STATES}), got "
                         f"{s.min()}..{s.max()}")
    first = 0 if observe_none else 1
    n = N_OBJECT_STATES - first
    out = np.zeros((len(s), n))
    seen = s >= first
    out[np.flatnonzero(seen), s[seen] - first] = 1.0
    out[~seen] = np.nan
    return out



def hohmm_features(features, object_distances) -> np.ndarray:
    """``[o^HRI, d_user, d_partner]`` with missed detections (NaN) holding the last distances."""
    f = np.asarray(features, dtype=float)
    d = np.array(object_distances, dtype=float)
    last = np.full(2, np.nan)
    for t in range(len(d)):
        if np.isfinite(d[t]).all():
            last = d[t].copy()
        else:
            d[t] = last
    return np.concatenate([f, d], axis=1)
