"""Confusion matrices of per-tick class predictions (row = predicted, column = actual).

The layout is ``(K + 1, K)`` for ``K`` classes: one row per class and a last row for
*none* (no prediction, or a prediction outside the classes). Predictions are indices into
a list of model ``names`` (``-1`` = none), so a recogniser that knows more behaviours than
are scored (a non-cooperative one) counts them as *none*.

Nothing here imports pydrake.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["accuracy", "count", "diagonal_or_none", "percent", "vote"]


def count(pred, actual: str, names: Sequence[str], counts: np.ndarray, classes: Sequence[str],
          skip: int = 0, mask=None) -> None:
    """Adds the predictions ``pred[skip:]`` (where ``mask``, if given) to column ``actual``.

    Args:
        pred: ``(T,)`` predicted indices into ``names`` (``-1``: none).
        actual: The true class (one of ``classes``).
        names: Names of the predicted indices.
        counts: ``(K + 1, K)`` counts, updated in place.
        classes: The ``K`` scored classes (columns; rows with *none* last).
        skip: Leading ticks not counted.
        mask: ``(T,)`` bool, ticks to count (default all).
    """
    col = list(classes).index(actual)
    none = len(classes)
    keep = np.ones(len(pred), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    for p in np.asarray(pred)[skip:][keep[skip:]]:
        row = none if p < 0 or names[p] not in classes else list(classes).index(names[p])
        counts[row, col] += 1


def vote(pred, names: Sequence[str], classes: Sequence[str], skip: int = 0,
         mask=None) -> int:
    """One prediction per instance: the row most often predicted on the counted ticks,
    ignoring *none* ticks; *none* (``len(classes)``) only if every tick is."""
    K = len(classes)
    counts = np.zeros((K + 1, K))
    count(pred, classes[0], names, counts, classes, skip, mask)
    votes = counts[:K, 0]
    return int(np.argmax(votes)) if votes.sum() > 0 else K


def percent(counts) -> np.ndarray:
    """Counts as % of each column (an empty column stays 0)."""
    c = np.asarray(counts, dtype=float)
    return 100.0 * c / np.maximum(c.sum(axis=0, keepdims=True), 1.0)


def accuracy(counts) -> float:
    """Mean over the classes of the share of each column on the diagonal (an empty column
    counts as 0)."""
    c = np.asarray(counts, dtype=float)
    return float(np.mean(np.diag(percent(c)[:c.shape[1]])) / 100.0)


def diagonal_or_none(counts) -> list:
    """Per-class accuracy (fraction), ``None`` for a class with no counted tick."""
    c = np.asarray(counts, dtype=float)
    n = c.sum(axis=0)
    return [float(c[i, i] / n[i]) if n[i] > 0 else None for i in range(c.shape[1])]
