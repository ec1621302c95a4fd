"""Per-call cost measurement for benchmarks and reports (never asserted by tests).

Benchmarks and scenario reports import these instead of timing loops of their own.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any

__all__ = ["per_call_us", "per_row_us"]


def per_row_us(step: Callable[[Any], Any], rows: Iterable[Any], warmup: int = 0) -> float:
    """Mean wall time (µs) of ``step(row)`` over ``rows``; the first ``warmup`` rows are run
    untimed first (caches, lazy allocations).

    Raises:
        ValueError: no rows to time.
    """
    rows = list(rows)
    if not rows:
        raise ValueError("per_row_us needs at least one row")
    for row in rows[:warmup]:
        step(row)
    start = time.perf_counter()
    for row in rows:
        step(row)
    return 1e6 * (time.perf_counter() - start) / len(rows)


def per_call_us(fn: Callable[[], Any], n: int = 1000, warmup: int = 10) -> float:
    """Mean wall time (µs) of ``fn()`` over ``n`` calls after ``warmup`` untimed ones."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    for _ in range(warmup):
        fn()
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return 1e6 * (time.perf_counter() - start) / n
