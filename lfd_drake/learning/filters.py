"""Stepwise digital filters with an explicit state (no pydrake here).

:func:`design_lowpass` is a scipy Butterworth design as second-order sections and
:func:`sos_step` one sample of the transposed direct form II recursion with an explicit
state, so that the state can live outside (e.g. in Drake's discrete state).
:func:`sos_initial_state` starts the filter in steady state for a first sample.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

__all__ = ["design_lowpass", "sos_initial_state", "sos_step"]


def design_lowpass(cutoff_hz: float, sample_rate_hz: float, order: int = 2) -> np.ndarray:
    """Butterworth low-pass as second-order sections (``scipy.signal.butter``).

    Raises:
        ValueError: cutoff not in ``(0, sample_rate / 2)`` or order < 1.
    """
    if int(order) < 1:
        raise ValueError(f"order must be >= 1, got {order!r}")
    if not 0.0 < cutoff_hz < 0.5 * sample_rate_hz:
        raise ValueError(f"cutoff_hz must lie in (0, {0.5 * sample_rate_hz}) for a sample "
                         f"rate of {sample_rate_hz} Hz, got {cutoff_hz!r}")
    return signal.butter(int(order), cutoff_hz, btype="low", fs=sample_rate_hz, output="sos")


def sos_initial_state(sos, x0) -> np.ndarray:
    """Filter state ``(n_sections, 2, C)`` in steady state for a constant input ``x0`` (C,)."""
    zi = signal.sosfilt_zi(np.asarray(sos, dtype=float))  # (n_sections, 2), unit input
    x = np.asarray(x0, dtype=float).reshape(-1)
    return zi[:, :, None] * x[None, None, :]


def sos_step(sos, zi, x) -> tuple[np.ndarray, np.ndarray]:
    """One sample of ``scipy.signal.sosfilt`` for ``C`` channels at once.

    Transposed direct form II per section ``[b0 b1 b2 a0 a1 a2]`` (``a0 = 1``)::

        y = b0 u + z0;  z0' = b1 u - a1 y + z1;  z1' = b2 u - a2 y,

    the output of one section being the input ``u`` of the next.

    Args:
        sos: ``(n_sections, 6)``.
        zi: ``(n_sections, 2, C)`` state before the sample.
        x: ``(C,)`` input sample.

    Returns:
        ``(y, z_new)``: ``(C,)`` output and the new state (a fresh array).
    """
    s = np.asarray(sos, dtype=float)
    z = np.array(zi, dtype=float)
    u = np.array(x, dtype=float).reshape(-1)
    if z.shape != (s.shape[0], 2, u.size):
        raise ValueError(f"zi must have shape ({s.shape[0]}, 2, {u.size}), got {z.shape}")
    for k in range(s.shape[0]):
        b0, b1, b2, _, a1, a2 = s[k]
        y = b0 * u + z[k, 0]
        z[k, 0] = b1 * u - a1 * y + z[k, 1]
        z[k, 1] = b2 * u - a2 * y
        u = y
    return u, z
