"""Input guards for online systems: a sample is usable only when it is finite and within the
port's declared physical bound.

Every online LeafSystem reads its vector inputs through an :class:`InputGuard` (one per
port, built in ``__init__`` and kept as a constant of the system, so the Context rule
holds). The guard turns an unusable entry -- NaN, +-inf, or ``|u| > bound`` (a value no
sensor of the scene can produce, e.g. a 1e12 N wrench or a 1e12 m position) -- into NaN.
The system then applies its one dropout policy to it: hold the last good value (or
state), raise its ``fault`` / ``dropout`` output, and continue from the held state when good
samples return. Treating "absurd" like "missing" means a glitch can neither overflow a
square (``(1e160)**2 = inf``) nor be followed as data.

Outputs go through :func:`clip_finite` (a clip that never passes NaN: a non-finite value
becomes the fallback) or :func:`finite_or` so a command, a desired state or a confidence is
always finite. Signals whose contract is "NaN marks a missing reading" (a sensor's sample
during a dropout, a low-pass filter's ``y`` before its first good sample or during a
dropout, the recogniser's responses while it names no behaviour) keep NaN for that
meaning, and are never ``inf`` or beyond their bound.

Adopting it in a new system (see docs/adding-a-method.md, "Bad samples")::

    self._guard = InputGuard("wrist_force", 3, bound=1e4)      # in __init__
    u = self._guard.read(self._port, context)                # in the update: NaN = unusable
    if not np.all(np.isfinite(u)): ...hold, flag...           # the system's dropout policy

and add one line for the system to ``tests/systems/test_bad_samples.py``.

Nothing here depends on a scenario; pydrake is only touched through ``port.Eval``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["InputGuard", "clip_finite", "finite_or", "usable"]


class InputGuard:
    """Validity check of one vector input port: finite and ``|u_i| <= bound_i``.

    Args:
        name: The port's name (used in error messages).
        size: The port's size.
        bound: The largest physically possible magnitude, a scalar or one per entry
            (``inf``: finiteness only). A value beyond it is a fault, not data.

    Raises:
        ValueError: ``size < 1``, or a bound that is NaN, not positive, or of the wrong size.
    """

    def __init__(self, name: str, size: int, bound=np.inf):
        self.name = str(name)
        self.size = int(size)
        if self.size < 1:
            raise ValueError(f"port {self.name!r}: size must be >= 1, got {size!r}")
        b = np.broadcast_to(np.asarray(bound, dtype=float), (self.size,)).copy() \
            if np.ndim(bound) == 0 else np.asarray(bound, dtype=float).reshape(-1)
        if b.shape != (self.size,) or np.any(np.isnan(b)) or np.any(b <= 0):
            raise ValueError(f"port {self.name!r}: bound must be > 0 (scalar or {self.size} "
                             f"entries), got {bound!r}")
        self.bound = b
        self._fast = float(b.min())  # sum |u_i| <= min bound: every entry usable

    def clean(self, u) -> np.ndarray:
        """A float copy of ``u`` with every unusable entry (non-finite or beyond the bound)
        set to NaN."""
        v = np.array(u, dtype=float).reshape(-1)
        if v.shape != (self.size,):
            raise ValueError(f"port {self.name!r} must have size {self.size}, got {v.shape}")
        if sum(map(abs, v.tolist())) <= self._fast:  # the per-tick fast path (NaN: False)
            return v
        with np.errstate(invalid="ignore"):
            good = np.abs(v) <= self.bound  # NaN compares False: bad as well
        if not good.all():
            v[~good] = np.nan
        return v

    def ok(self, u) -> bool:
        """Every entry of ``u`` is usable."""
        return bool(np.all(np.isfinite(self.clean(u))))

    def read(self, port, context) -> np.ndarray:
        """``port.Eval(context)`` through :meth:`clean`."""
        return self.clean(port.Eval(context))

    def read_scalar(self, port, context) -> float:
        """Entry 0 of ``port.Eval(context)`` as a float, NaN when unusable (the per-tick
        fast path of a size-1 port: no array work)."""
        x = float(port.Eval(context)[0])
        return x if abs(x) <= self.bound[0] else math.nan  # NaN compares False


def usable(u, bound=np.inf) -> bool:
    """``u`` is finite and within ``bound`` everywhere (a one-off :meth:`InputGuard.ok`)."""
    v = np.asarray(u, dtype=float)
    with np.errstate(invalid="ignore"):
        return bool(np.all(np.abs(v) <= bound) and np.all(np.isfinite(v)))


def finite_or(value, fallback) -> np.ndarray:
    """``value`` with every non-finite entry replaced by ``fallback`` (broadcast)."""
    v = np.array(value, dtype=float)
    bad = ~np.isfinite(v)
    if bad.any():
        v[bad] = np.broadcast_to(np.asarray(fallback, dtype=float), v.shape)[bad]
    return v


def clip_finite(value, lower, upper, fallback=0.0) -> np.ndarray:
    """``clip(value, lower, upper)`` that never passes NaN: non-finite entries first become
    ``fallback`` (itself clipped), so the result is finite whenever the limits are."""
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    v = finite_or(value, fallback)
    return np.clip(v, lo, hi)
