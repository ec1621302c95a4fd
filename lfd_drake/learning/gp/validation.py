"""Table I of seed 002: held-out RMSE of the squared-exponential and the periodic kernel by
k-fold cross-validation (:func:`cross_validated_rmse`), and learning curves, RMSE against
the number of training samples (:func:`rmse_vs_samples`; the paper's "when using a
periodic kernel, less training data is needed").

Folds and subsets are drawn from ``lfd_drake.seeds.rng(seed, ...)``; the same seed gives
the same numbers. The paper does not say how its folds were cut; the default here
shuffles the samples (``shuffle=True``), which makes a test sample's neighbours in time
training samples (interpolation within the gait), and ``shuffle=False`` cuts contiguous
blocks of the run (extrapolation to unseen speeds at the ends of the sweep).

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np
from sklearn.model_selection import KFold

from lfd_drake.learning.gp.kernels import KERNELS
from lfd_drake.learning.gp.stability import StabilityModel
from lfd_drake.seeds import rng

__all__ = ["cross_validated_rmse", "rmse_vs_samples"]


def _sklearn_seed(seed, *key) -> int:
    return int(rng(seed, *key).integers(2**31 - 1))


def cross_validated_rmse(X, Y, kernel: str, names, folds: int = 5, seed: int = 0,
                         shuffle: bool = True, **model_kw) -> dict[str, float]:
    """k-fold held-out RMSE per stability parameter for one kernel.

    The RMSE pools the squared errors of all held-out samples of all folds.

    Args:
        X: Inputs (n, D). Y: Outputs (n, P). kernel: ``"se"`` or ``"periodic"``.
        names: The P output names. folds: Number of folds. seed: Seed of the folds (and of
            each fold's model). shuffle: Shuffle before cutting the folds.
        **model_kw: Further :class:`StabilityModel` arguments (``n_inducing`` ...).

    Returns:
        ``{name: rmse}``.
    """
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float).reshape(X.shape[0], -1)
    names = tuple(names)
    kf = KFold(n_splits=int(folds), shuffle=shuffle,
               random_state=_sklearn_seed(seed, "cv", "folds") if shuffle else None)
    sq = np.zeros(Y.shape[1])
    for f, (tr, te) in enumerate(kf.split(X)):
        model = StabilityModel(kernel=kernel, random_state=_sklearn_seed(seed, "cv", f),
                               **model_kw).fit(X[tr], Y[tr], names)
        mean, _ = model.predict_batch(X[te])
        sq += ((mean - Y[te]) ** 2).sum(axis=0)
    return {n: float(v) for n, v in zip(names, np.sqrt(sq / X.shape[0]), strict=True)}


def rmse_vs_samples(X, Y, names, sizes, kernels=KERNELS, test_fraction: float = 0.2,
                    seed: int = 0, **model_kw) -> dict:
    """Held-out RMSE per kernel and parameter against the number of training samples.

    One random test set (``test_fraction`` of the samples) is kept out; for each size n a
    random n-subset of the rest trains a :class:`StabilityModel` (``n_inducing`` capped at
    n). The subsets are nested (the first n of one permutation), so a larger size only
    adds samples.

    Returns:
        ``{"sizes": [...], "<kernel>": {name: [rmse per size]}}``.
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float).reshape(X.shape[0], -1)
    names = tuple(names)
    perm = rng(seed, "learning_curve", "split").permutation(X.shape[0])
    n_test = max(1, int(round(test_fraction * X.shape[0])))
    test, pool = perm[:n_test], perm[n_test:]
    sizes = [int(n) for n in sizes]
    if any(n < 1 or n > pool.size for n in sizes):
        raise ValueError(f"sizes must be in [1, {pool.size}], got {sizes}")
    out: dict = {"sizes": sizes}
    n_inducing = model_kw.pop("n_inducing", 100)
    for kernel in kernels:
        curves = {n: [] for n in names}
        for n in sizes:
            model = StabilityModel(kernel=kernel, n_inducing=min(n_inducing, n),
                                   random_state=_sklearn_seed(seed, "learning_curve", n),
                                   **model_kw).fit(X[pool[:n]], Y[pool[:n]], names)
            for name, v in model.rmse(X[test], Y[test]).items():
                curves[name].append(v)
        out[kernel] = curves
    return out
