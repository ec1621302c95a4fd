"""Degenerate training data: a ValueError naming the argument and what was expected, never
an IndexError, a numpy message, a silently wrong answer or a model fitted from nothing."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.features.mutual_information import (
    mutual_information_scores,
    select_features,
)
from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.hmm.fit import fit_gaussian_hmm
from lfd_drake.learning.hmm.gmra import fit_gmra_policy
from lfd_drake.learning.pahmm.fit import fit_left_right_categorical
from lfd_drake.learning.pahmm.model import SingleLayerHMM
from lfd_drake.learning.validation import check_finite, check_int, check_real, check_stochastic

RNG = np.random.default_rng(0)
GOOD = RNG.normal(size=(30, 4))


@pytest.mark.parametrize("call, match", [
    (lambda: fit_left_right_categorical([0, 1, 2], 0, 4), "n_states must be an integer >= 1"),
    (lambda: fit_left_right_categorical([0, 1, 2], -1, 4), "n_states must be an integer >= 1"),
    (lambda: fit_left_right_categorical([0, 1, 2], 1.5, 4), "n_states must be an integer"),
    (lambda: fit_left_right_categorical([0, 1], 1, 0), "n_symbols must be an integer >= 1"),
    (lambda: fit_left_right_categorical([], 2, 4), "symbols must hold at least n_states=2"),
    (lambda: fit_left_right_categorical([0.5, 1.0], 1, 4), "symbols must be integer"),
    (lambda: select_features([0.1, np.nan, 0.5, 0.3], 2), "scores must be finite.*index 1"),
    (lambda: select_features([], 1), "scores must be non-empty"),
    (lambda: select_features([0.1, 0.2], 1.5), "k must be an integer"),
    (lambda: select_features([0.1, 0.2], 3), r"k must be in \[1, 2\]"),
    (lambda: mutual_information_scores(np.zeros((0, 3)), np.zeros((0, 2))),
     "W needs at least 1 samples"),
    (lambda: SingleLayerHMM.fit(["a", "b"], [GOOD, np.full((30, 4), np.nan)], [True, True],
                                n_states=3, object_input="none"),
     r"segments\[1\] \('b'\) has no finite value"),
    (lambda: SingleLayerHMM.fit([], [], [], n_states=3, object_input="none"),
     "names and segments must be non-empty"),
    (lambda: SingleLayerHMM.fit(["a"], [np.zeros((0, 4))], [True], n_states=3,
                                object_input="none"), r"segments\[0\] \('a'\) must be a non-empty"),
    (lambda: SingleLayerHMM.fit(["a"], [GOOD], [True], n_states=0, object_input="none"),
     "n_states must be an integer >= 1"),
    (lambda: SingleLayerHMM.fit(["a"], [np.where(GOOD > 2, np.inf, GOOD)], [True], n_states=2,
                                object_input="none"), "contains inf"),
    (lambda: GMR(n_components=2).fit(np.zeros((0, 3))), "X needs at least 1 samples"),
    (lambda: GMR(n_components=2).fit([[1.0, "a"]]), "X must be a numeric"),
    (lambda: fit_gaussian_hmm(np.zeros((0, 3)), n_states=2), "X needs at least 1 samples"),
    (lambda: fit_gmra_policy(np.zeros((0, 2)), np.zeros((0, 2)), [0], 2),
     "X_in needs at least 1 samples"),
    (lambda: fit_gmra_policy(GOOD[:, :2], np.full((30, 2), np.nan), [30], 2),
     "Y_out contains NaN"),
])
def test_degenerate_training_data_is_a_value_error_naming_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_select_features_still_ranks_finite_scores():
    assert select_features([0.1, 0.7, 0.5, 0.7], 3).tolist() == [1, 3, 2]


def test_parameter_checks_name_the_argument():
    with pytest.raises(ValueError, match="means contains NaN"):
        check_finite("means", [1.0, np.nan])
    with pytest.raises(ValueError, match=r"variances must be > 0"):
        check_finite("variances", [1.0, 0.0], positive=True)
    with pytest.raises(ValueError, match=r"theta must have shape \(2,\)"):
        check_finite("theta", [1.0], (2,))
    with pytest.raises(ValueError, match="window must be an integer"):
        check_int("window", True)
    with pytest.raises(ValueError, match="window must be >= 1"):
        check_int("window", 0, 1)
    with pytest.raises(ValueError, match="gamma must be a finite number"):
        check_real("gamma", float("nan"))
    with pytest.raises(ValueError, match="transmat rows must sum to 1"):
        check_stochastic("transmat", [[0.5, 0.6], [0.5, 0.5]], (2, 2))
    with pytest.raises(ValueError, match="transmat has negative"):
        check_stochastic("transmat", [[1.5, -0.5], [0.5, 0.5]], (2, 2))
    p = check_stochastic("p", [[0.25, 0.75]], (1, 2))
    assert p.tolist() == [[0.25, 0.75]]
