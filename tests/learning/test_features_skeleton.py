"""Skeleton and object features (lfd_drake.learning.features)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from lfd_drake.learning.pahmm import (
    UserFeatureExtractor,
    object_state,
)

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
an = importlib.import_module("lfd_drake.scenarios.baggage_recognition.analysis")


def test_features_and_object_state():
    ex = UserFeatureExtractor(30.0, velocity_lag=3)
    outs = [ex.step(np.full(8, 0.1 * t)) for t in range(6)]
    np.testing.assert_allclose(outs[-1][8:], 3.0)  # 0.1 rad per frame at 30 Hz
    assert np.isnan(ex.step(np.full(8, np.nan))).all()
    np.testing.assert_allclose(ex.step(np.full(8, 0.7))[8:], 3.0)  # across the gap
    user, partner = np.array([0.0, 0, 1.2]), np.array([1.0, 0, 1.2])
    assert object_state([0.1, 0, 0.7], user, partner) == 1
    assert object_state([0.9, 0, 0.7], user, partner) == 2
    assert object_state([0.5, 0.1, 0.9], user, partner) == 3
    assert object_state([np.nan] * 3, user, partner) == 0


def test_hohmm_object_encoding_known_sequence():
    from lfd_drake.learning.pahmm import hohmm_object_features

    states = np.array([1, 2, 3, 0, -1, 2])
    X = hohmm_object_features(states)  # default: "no object" is a missed detection
    nan = [np.nan] * 3
    np.testing.assert_array_equal(X, [[1, 0, 0], [0, 1, 0], [0, 0, 1], nan, nan, [0, 1, 0]])
    X4 = hohmm_object_features(states, observe_none=True)  # all four states observable
    np.testing.assert_array_equal(X4, [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                                       [1, 0, 0, 0], [np.nan] * 4, [0, 0, 1, 0]])
    with pytest.raises(ValueError):
        hohmm_object_features([4])
