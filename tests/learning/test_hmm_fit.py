"""Tests of lfd_drake.learning.hmm.fit (left-right and ergodic Gaussian HMMs) and the
no-pydrake guard of the learning layer."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from lfd_drake.learning.hmm import (
    HMMFitWarning,
    OnlineForward,
    fit_gaussian_hmm,
    left_right_hmm_init,
    left_right_transmat,
)


# --------------------------------------------------------- left-right
def test_left_right_transmat_values():
    a = left_right_transmat(4, p_stay=0.8, n_skip=1)
    np.testing.assert_allclose(a, [[0.8, 0.2, 0, 0], [0, 0.8, 0.2, 0], [0, 0, 0.8, 0.2],
                                   [0, 0, 0, 1]])
    b = left_right_transmat(4, p_stay=0.6, n_skip=2)
    np.testing.assert_allclose(b, [[0.6, 0.2, 0.2, 0], [0, 0.6, 0.2, 0.2], [0, 0, 0.6, 0.4],
                                   [0, 0, 0, 1]])
    with pytest.raises(ValueError):
        left_right_transmat(3, p_stay=0.0)


def test_left_right_init_uses_time_segments():
    # Two sequences 0..11 and 100..105 (lengths 12 and 6), 3 states:
    # state 0 <- {0..3} + {100, 101} -> mean (6 + 201) / 6 = 34.5, etc.
    s1 = np.arange(12.0)[:, None]
    s2 = np.arange(100.0, 106.0)[:, None]
    init = left_right_hmm_init([s1, s2], 3, min_covar=0.0)
    np.testing.assert_allclose(init.means[:, 0], [(6 + 201) / 6, (22 + 205) / 6,
                                                  (38 + 209) / 6])
    np.testing.assert_array_equal(init.startprob, [1.0, 0.0, 0.0])
    # Mean segment length 18 / 6 = 3 -> p_stay = 1 - 1/3.
    np.testing.assert_allclose(np.diag(init.transmat)[:2], [2 / 3, 2 / 3])
    with pytest.raises(ValueError, match="no sample"):
        left_right_hmm_init(np.zeros((2, 1)), 3)


def demo(t, noise=0.01, seed=0):
    rng = np.random.default_rng(seed)
    return np.c_[t, np.sin(3 * t)] + rng.normal(0.0, noise, size=(len(t), 2))


@pytest.mark.parametrize("n_skip", [1, 2])
def test_left_right_structure_preserved_by_fit(n_skip):
    x = demo(np.linspace(0.0, 1.0, 30))
    model = fit_gaussian_hmm(x, n_states=5, topology="left-right", random_state=0,
                             n_skip=n_skip, n_iter=50)
    a = model.transmat_
    allowed = np.zeros((5, 5), dtype=bool)
    for i in range(5):
        allowed[i, i:i + n_skip + 1] = True
    assert np.all(a[~allowed] == 0.0)
    assert np.all(a[allowed] > 0.0)
    np.testing.assert_array_equal(model.startprob_, [1, 0, 0, 0, 0])
    np.testing.assert_allclose(a.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.isfinite(model.means_)) and np.all(np.isfinite(model.covars_))
    # Means stay ordered in time (first coordinate is time).
    assert np.all(np.diff(model.means_[:, 0]) > 0)


def unlucky_setup():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(0, 1, (50, 2)), rng.normal(5, 1, (50, 2))])
    init_means = np.array([[0.0, 0.0], [5.0, 5.0], [1e3, 1e3]])  # state 2 gets nothing
    return x, init_means


def test_unlucky_ergodic_init_gives_no_nan():
    x, init_means = unlucky_setup()
    # Plain hmmlearn: the empty state divides 0 by 0 and EM breaks.
    plain = GaussianHMM(3, covariance_type="full", init_params="", n_iter=20)
    plain.startprob_ = np.full(3, 1 / 3)
    plain.transmat_ = np.full((3, 3), 1 / 3)
    plain.means_ = init_means
    plain.covars_ = np.stack([np.eye(2)] * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            plain.fit(x)
            broke = not np.all(np.isfinite(plain.means_))
        except ValueError:
            broke = True
    assert broke
    # Guarded fit (priors): finite, stochastic, all states used.
    model = fit_gaussian_hmm(x, n_states=3, init_means=init_means, random_state=0)
    for arr in (model.startprob_, model.transmat_, model.means_, model.covars_):
        assert np.all(np.isfinite(arr))
    np.testing.assert_allclose(model.transmat_.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(model.predict_proba(x).sum(axis=0) > 1e-3)
    OnlineForward(model.startprob_, model.transmat_)  # valid stochastic parameters
    # Without priors the retry path moves the dead mean onto a sample and warns.
    with pytest.warns(HMMFitWarning, match="attempt 0"):
        model0 = fit_gaussian_hmm(x, n_states=3, init_means=init_means, random_state=0,
                                  prior_strength=0.0)
    assert np.all(np.isfinite(model0.means_)) and np.all(np.isfinite(model0.transmat_))


def test_fit_gaussian_hmm_input_errors():
    with pytest.raises(ValueError, match="fewer samples"):
        fit_gaussian_hmm(np.zeros((2, 2)), n_states=3)
    x = demo(np.linspace(0, 1, 20))
    x[4, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_gaussian_hmm(x, n_states=2)
    with pytest.raises(ValueError, match="topology"):
        fit_gaussian_hmm(demo(np.linspace(0, 1, 20)), n_states=2, topology="ring")


# --------------------------------------------------------------- guard
def test_learning_does_not_import_pydrake():
    code = (
        "import importlib, pkgutil, sys\n"
        "import lfd_drake.learning as pkg\n"
        "import lfd_drake.learning.gmr, lfd_drake.learning.hmm, lfd_drake.learning.gaussian\n"
        "for info in pkgutil.iter_modules(pkg.__path__, pkg.__name__ + '.'):\n"
        "    importlib.import_module(info.name)\n"
        "bad = sorted(m for m in sys.modules if m.startswith('pydrake'))\n"
        "assert not bad, bad\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
