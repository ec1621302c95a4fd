"""Train/test splits of demonstration sets (no pydrake here)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["demo_split"]


def demo_split(position_ids: Sequence[int], holdout_rank: int = -1) -> tuple[list[int],
                                                                            list[int]]:
    """Leave-one-out per initial position: hold out one demonstration of every position.

    Args:
        position_ids: Initial-position id of each demonstration (in recording order).
        holdout_rank: Which repetition of each position is held out (default the last).

    Returns:
        ``(train_indices, test_indices)``.

    Raises:
        ValueError: a position has fewer than two demonstrations.
    """
    ids = list(position_ids)
    test = []
    for p in sorted(set(ids)):
        rows = [i for i, q in enumerate(ids) if q == p]
        if len(rows) < 2:
            raise ValueError(f"position {p} has {len(rows)} demonstration(s); leave-one-out "
                             "needs at least 2")
        test.append(rows[holdout_rank])
    train = [i for i in range(len(ids)) if i not in set(test)]
    return train, test


# ------------------------------------------------------------------ parameter checks
# Shared by the fitted models' constructors, so a model read from a file passes exactly
# the checks of a freshly fitted one. Every message starts with the argument's name.
def check_finite(name: str, value, shape: tuple[int, ...] | None = None, *,
                 positive: bool = False, nonnegative: bool = False):
    """``value`` as a float array: of ``shape`` (``None``: any), finite, and ``> 0`` with
    ``positive`` / ``>= 0`` with ``nonnegative``.

    Raises:
        ValueError: naming ``name``, what was expected and what arrived.
    """
    import numpy as np

    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {type(value).__name__} ({exc})") from None
    if shape is not None and arr.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be > 0, got a minimum of {arr.min()!r}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name} must be >= 0, got a minimum of {arr.min()!r}")
    return arr


def check_int(name: str, value, minimum: int | None = None) -> int:
    """``value`` as an int (bools and non-integral numbers refused), ``>= minimum``."""
    import math
    import numbers

    import numpy as np

    if isinstance(value, (bool, np.bool_)) or not (
            isinstance(value, numbers.Integral) or
            (isinstance(value, numbers.Real) and math.isfinite(value) and
             float(value).is_integer())):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    out = int(value)
    if minimum is not None and out < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {out}")
    return out


def check_real(name: str, value, *, minimum: float | None = None) -> float:
    """``value`` as a finite float (bools refused), ``>= minimum``."""
    import math
    import numbers

    if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
            not math.isfinite(float(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    out = float(value)
    if minimum is not None and out < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {out}")
    return out


def check_stochastic(name: str, value, shape: tuple[int, ...], atol: float = 1e-6):
    """Probability vectors along the last axis (any leading shape): finite, ``>= 0``, rows
    summing to 1 within ``atol`` (see :func:`lfd_drake.learning.hmm.chain.validate_stochastic`).
    Returns the array unchanged (not renormalised, so a fitted model keeps its values)."""
    import numpy as np

    arr = check_finite(name, value, shape)
    if np.any(arr < 0):
        raise ValueError(f"{name} has negative entries")
    if arr.size and np.any(np.abs(arr.sum(axis=-1) - 1.0) > atol):
        raise ValueError(f"{name} rows must sum to 1 (within {atol})")
    return arr
