"""Table I helpers: k-fold held-out RMSE per kernel and learning curves, deterministic for
a seed. (On a 1-D periodic signal the marginal likelihood's SE-like branch -- a period at
its upper bound -- often wins from every start, so the periodic kernel is only required
to be no worse than SE here; its periodic extrapolation, when the period is found, is
tested in test_gp_kernels.py.)"""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.gp.validation import cross_validated_rmse, rmse_vs_samples
from lfd_drake.seeds import rng

SMALL = {"n_inducing": 40, "n_subset": 60, "max_iter": 40, "n_behaviour": 0,
         "periodicity": [1.0, 4.0]}


def _periodic(n=160):
    t = np.linspace(0.0, 8.0, n)
    y = np.sin(2 * np.pi * t / 2.0) + 0.5 * np.sin(4 * np.pi * t / 2.0)
    y = y + 0.02 * rng(0, "periodic-data").standard_normal(n)
    return t[:, None], np.column_stack([y, 2 * y])


def test_cross_validated_rmse_is_deterministic_and_periodic_is_no_worse_than_se():
    X, Y = _periodic()
    se = cross_validated_rmse(X, Y, "se", ("a", "b"), folds=4, seed=0, shuffle=False, **SMALL)
    per = cross_validated_rmse(X, Y, "periodic", ("a", "b"), folds=4, seed=0, shuffle=False,
                               **SMALL)
    assert per["a"] < 1.1 * se["a"], (per, se)
    assert per["b"] == np.float64(2 * per["a"]) or abs(per["b"] - 2 * per["a"]) < 1e-6
    again = cross_validated_rmse(X, Y, "periodic", ("a", "b"), folds=4, seed=0, shuffle=False,
                                 **SMALL)
    assert again == per


def test_learning_curve_shape_and_improvement():
    X, Y = _periodic(200)
    out = rmse_vs_samples(X, Y[:, :1], ("a",), sizes=[10, 40, 120], kernels=("periodic",),
                          seed=1, **SMALL)
    assert out["sizes"] == [10, 40, 120]
    curve = out["periodic"]["a"]
    assert len(curve) == 3 and curve[-1] < curve[0]
