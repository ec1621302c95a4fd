"""Motion metrics of sampled trajectories: smoothing, jerk, RMS acceleration, velocity error.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["jerk_of", "moving_average", "rms_acceleration", "velocity_mse"]


def moving_average(v, n: int) -> np.ndarray:
    """Centred ``n``-sample moving average of a 1-D signal, edges padded with the end values
    (``n <= 1`` returns ``v`` unchanged)."""
    v = np.asarray(v, dtype=float)
    if n <= 1:
        return v
    k = np.ones(n) / n
    return np.convolve(np.pad(v, (n // 2, n - 1 - n // 2), mode="edge"), k, mode="valid")


def jerk_of(xd, dt: float, window_s: float = 0.025) -> np.ndarray:
    """Jerk from a sampled velocity: a ``window_s`` centred moving average of the velocity,
    a central difference, the same moving average of that acceleration, and a second central
    difference. On a measured velocity the result is dominated by sensor noise (white
    2e-3 m/s at 200 Hz alone peaks at ~16 m/s^3 over 4 s), so apply it to true motion."""
    n = max(1, int(round(window_s / dt)))
    v = moving_average(np.asarray(xd, dtype=float), n)
    a = moving_average(np.gradient(v, dt), n)
    return np.gradient(a, dt)


def velocity_mse(Y_hat, Y_ref) -> float:
    """Mean over samples and joints of ``(y_hat - y_ref)^2`` (rad^2/s^2)."""
    a, b = np.asarray(Y_hat, dtype=float), np.asarray(Y_ref, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    return float(np.mean((a - b) ** 2))


def rms_acceleration(Y, dt: float) -> float:
    """Smoothness of a velocity profile: RMS of its finite-difference derivative.

    ``sqrt(mean((y_{t+1} - y_t)^2)) / dt`` over samples and joints (rad/s^2); smaller is
    smoother. A sine ``A sin(w t)`` sampled finely gives ``A w / sqrt(2)``.
    """
    y = np.asarray(Y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if y.shape[0] < 2:
        raise ValueError("need at least two samples")
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    return float(np.sqrt(np.mean(np.diff(y, axis=0) ** 2)) / dt)
