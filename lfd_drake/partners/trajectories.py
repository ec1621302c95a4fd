"""Minimum-jerk motion, the one implementation used by every simulated partner.

The minimum-jerk time scaling of a point-to-point motion (zero velocity and acceleration
at both ends)::

    g(s)  = s^3 (10 - 15 s + 6 s^2),      s = (t - t0) / T clipped to [0, 1]
    g'(s) = 30 s^2 (1 - s)^2

so ``x(t) = x0 + (x1 - x0) g(s)`` and ``xd(t) = (x1 - x0) g'(s) / T``.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["min_jerk", "min_jerk_scalar", "min_jerk_scaling"]


def min_jerk_scaling(s) -> tuple[np.ndarray, np.ndarray]:
    """``(g(s), g'(s))`` of the minimum-jerk scaling; ``s`` is clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2), 30.0 * s**2 * (1.0 - s) ** 2


def min_jerk(t, t0: float, duration: float, x0, x1) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk plan from ``x0`` (at ``t0``) to ``x1`` (at ``t0 + duration``).

    Args:
        t: Time(s), any shape.
        t0: Start of the motion.
        duration: ``T > 0``.
        x0, x1: Start and goal (scalars, or arrays broadcastable against ``t``).

    Returns:
        ``(position, velocity)``, zero velocity outside the motion.

    Raises:
        ValueError: ``duration <= 0``.
    """
    if not duration > 0:
        raise ValueError(f"duration must be > 0, got {duration}")
    g, dg = min_jerk_scaling((np.asarray(t, dtype=float) - t0) / duration)
    dx = np.asarray(x1, dtype=float) - np.asarray(x0, dtype=float)
    return x0 + dx * g, dx * dg / duration


def min_jerk_scalar(t: float, t0: float, duration: float, x0: float,
                    x1: float) -> tuple[float, float]:
    """:func:`min_jerk` for one time instant in plain floats (the per-tick partner path)."""
    s = (t - t0) / duration
    s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    dx = x1 - x0
    return (x0 + dx * (s**3 * (10.0 - 15.0 * s + 6.0 * s**2)),
            dx * (30.0 * s**2 * (1.0 - s) ** 2) / duration)
