"""What to imitate: input channels ranked by mutual information with the outputs, and how
multi-valued a demonstrated input-output relation is (no pydrake here).

* :func:`mutual_information_scores` ranks input channels (e.g. the six wrench channels)
  by their mutual information with the outputs (scikit-learn's k-nearest-neighbour
  estimator, :func:`sklearn.feature_selection.mutual_info_regression`);
  :func:`select_features` keeps the best ``k``.
* :func:`cross_demo_unexplained_variance`: how far the outputs are a function of the
  inputs, with neighbours taken from other demonstrations.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gmr import check_samples

__all__ = ["cross_demo_unexplained_variance", "mutual_information_scores", "select_features"]


def mutual_information_scores(W, Y, random_state: int = 0, n_neighbors: int = 3,
                              max_samples: int | None = 4000) -> np.ndarray:
    """Relevance of every input channel for the outputs, by mutual information.

    ``score_c = sum_j I(W_c ; Y_j)`` in nats, each term estimated by scikit-learn's
    k-nearest-neighbour estimator (Kraskov et al.) between one input channel and one output
    (the paper applies MI-based feature selection to the F/T channels against the
    commands; it does not say how multiple outputs are combined -- the sum is our choice).
    Each column is standardised first so the estimator's noise and neighbour scale are
    comparable across channels; with ``max_samples`` a seeded subsample keeps it fast.

    Args:
        W: ``(n, C)`` input channels (e.g. the six wrench components).
        Y: ``(n, J)`` outputs (e.g. the six joint velocities).
        random_state: Seed of the estimator's jitter and of the subsample.
        n_neighbors: ``k`` of the estimator.
        max_samples: Largest number of rows used (``None``: all).

    Returns:
        ``(C,)`` scores (>= 0).

    Raises:
        ValueError: shapes do not match, NaN/inf, or fewer than ``n_neighbors + 1`` rows.
    """
    from sklearn.feature_selection import mutual_info_regression

    w = check_samples(W, name="W")
    y = check_samples(Y, name="Y")
    if w.shape[0] != y.shape[0]:
        raise ValueError(f"W and Y must have the same number of rows, got {w.shape[0]} and "
                         f"{y.shape[0]}")
    if w.shape[0] <= n_neighbors:
        raise ValueError(f"need more than n_neighbors={n_neighbors} rows, got {w.shape[0]}")
    rng = np.random.default_rng(random_state)
    if max_samples is not None and w.shape[0] > max_samples:
        rows = np.sort(rng.choice(w.shape[0], size=max_samples, replace=False))
        w, y = w[rows], y[rows]
    w = (w - w.mean(axis=0)) / np.where(w.std(axis=0) > 0, w.std(axis=0), 1.0)
    scores = np.zeros(w.shape[1])
    with threadpool_limits(1):
        for j in range(y.shape[1]):
            if np.ptp(y[:, j]) == 0.0:
                continue  # a constant output carries no information
            scores += mutual_info_regression(w, y[:, j], n_neighbors=n_neighbors,
                                             random_state=int(rng.integers(2**31 - 1)))
    return scores


def select_features(scores, k: int) -> np.ndarray:
    """Indices of the ``k`` largest scores, best first (ties: lower index first).

    Raises:
        ValueError: ``scores`` empty or not finite (a NaN score has no rank: sorting would
            place it arbitrarily), or ``k`` outside ``[1, len(scores)]``.
    """
    s = np.asarray(scores, dtype=float).reshape(-1)
    if s.size == 0:
        raise ValueError("scores must be non-empty")
    bad = np.flatnonzero(~np.isfinite(s))
    if bad.size:
        raise ValueError(f"scores must be finite, got {s[bad[0]]} at index {int(bad[0])}")
    if isinstance(k, bool) or int(k) != k:
        raise ValueError(f"k must be an integer, got {k!r}")
    if not 1 <= int(k) <= s.size:
        raise ValueError(f"k must be in [1, {s.size}], got {k!r}")
    order = sorted(range(s.size), key=lambda i: (-s[i], i))
    return np.array(order[:int(k)], dtype=int)


def cross_demo_unexplained_variance(X, Y, groups, k: int = 10) -> float:
    """Fraction of the variance of ``Y`` that the inputs ``X`` leave unexplained.

    Every sample's output is predicted as the mean output of its ``k`` nearest neighbours
    in standardised ``X`` taken from *other* groups (demonstrations), so a demonstration
    never explains itself; the result is ``sum |y - y_hat|^2 / sum |y - mean(y)|^2``. Near
    0: the output is a single-valued function of the input (memoryless regression such as
    GMR suffices); near 1 or above: the same input comes with different outputs (a
    multi-valued relation that only context, e.g. the HMM's forward variable, can resolve).
    Appending context columns to ``X`` measures how much of the rest the context explains.

    Args:
        X: Inputs (n, d).
        Y: Outputs (n, m).
        groups: Group label of every sample (n,); neighbours come from other groups.
        k: Neighbours averaged.
    """
    from sklearn.neighbors import NearestNeighbors

    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float).reshape(len(X), -1)
    groups = np.asarray(groups).reshape(-1)
    if len(groups) != len(X) or len(np.unique(groups)) < 2:
        raise ValueError("need a group label per sample and at least two groups")
    scale = X.std(axis=0)
    Xs = (X - X.mean(axis=0)) / np.where(scale > 0, scale, 1.0)
    n_query = min(len(X), k + int(np.bincount(np.unique(groups, return_inverse=True)[1]).max()))
    with threadpool_limits(1):
        _, idx = NearestNeighbors(n_neighbors=n_query).fit(Xs).kneighbors(Xs)
    pred = np.empty_like(Y)
    for i in range(len(X)):
        j = idx[i][groups[idx[i]] != groups[i]][:k]
        pred[i] = Y[j].mean(axis=0)
    return float(np.sum((Y - pred) ** 2) / np.sum((Y - Y.mean(axis=0)) ** 2))
