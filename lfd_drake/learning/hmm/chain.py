"""Markov-chain helpers: stochastic-matrix checks, stationary distribution, left-right chains.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["left_right_transmat", "stationary_distribution", "validate_stochastic"]


def validate_stochastic(name: str, p, shape: tuple[int, ...], atol: float = 1e-6) -> np.ndarray:
    """Check a probability vector (1-D) or row-stochastic matrix (2-D).

    Entries must be finite and ``>= 0`` and every row must sum to 1 within ``atol``; the
    returned copy is renormalised exactly.

    Raises:
        ValueError: wrong shape, NaN/inf, negative entries or a row not summing to 1.
    """
    arr = np.array(p, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    if np.any(arr < 0):
        raise ValueError(f"{name} has negative entries")
    sums = arr.sum(axis=-1, keepdims=True)
    if np.any(np.abs(sums - 1.0) > atol):
        raise ValueError(f"{name} rows must sum to 1 (within {atol}), got sums "
                         f"{np.ravel(sums).tolist()}")
    return arr / sums


def stationary_distribution(transmat) -> np.ndarray:
    """The distribution ``p`` with ``p A = p``, ``sum p = 1`` (least squares, clipped >= 0).

    Unique for an irreducible chain. For a left-right chain it is the absorbing last state
    (``[0, ..., 0, 1]``), which is why :class:`GMRa` lets callers pass other priors.
    """
    a = np.asarray(transmat, dtype=float)
    n = a.shape[0]
    lhs = np.vstack([a.T - np.eye(n), np.ones((1, n))])
    rhs = np.zeros(n + 1)
    rhs[-1] = 1.0
    p = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    p = np.clip(p, 0.0, None)
    return p / p.sum()


# --------------------------------------------------------------------------- filter


def left_right_transmat(n_states: int, p_stay: float = 0.9, n_skip: int = 1) -> np.ndarray:
    """Left-right (Bakis) transition matrix.

    Row ``i`` keeps ``p_stay`` on the diagonal and splits ``1 - p_stay`` equally over the
    forward targets ``i+1 .. min(i + n_skip, N-1)``; everything below the diagonal and
    beyond ``i + n_skip`` is zero. ``n_skip`` is the largest forward jump: ``1`` allows only
    the next state, ``2`` also lets one state be skipped. The last state is absorbing
    (``a_NN = 1``). Under EM, hmmlearn keeps zero entries at zero, so this structure survives
    :func:`fit_gaussian_hmm`.

    Raises:
        ValueError: ``n_states < 1``, ``p_stay`` outside ``(0, 1]`` or ``n_skip < 1``.
    """
    n = int(n_states)
    if n < 1:
        raise ValueError(f"n_states must be >= 1, got {n_states!r}")
    if not 0.0 < p_stay <= 1.0:
        raise ValueError(f"p_stay must lie in (0, 1], got {p_stay!r}")
    if int(n_skip) < 1:
        raise ValueError(f"n_skip must be >= 1, got {n_skip!r}")
    a = np.zeros((n, n))
    for i in range(n):
        hi = min(i + int(n_skip), n - 1)
        if hi == i:
            a[i, i] = 1.0
            continue
        a[i, i] = p_stay
        a[i, i + 1:hi + 1] = (1.0 - p_stay) / (hi - i)
    return a
