"""Confusion-matrix helpers (lfd_drake.eval.confusion)."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.eval.confusion import accuracy, count, diagonal_or_none, percent, vote

NAMES = ("take", "scan", "give", "wave")
CLASSES = ("take", "give", "wave")


def test_count_rows_columns_none_and_mask():
    counts = np.zeros((4, 3))
    # take, scan (not scored: none), give, none, wave; tick 0 skipped, tick 3 masked out.
    count(np.array([0, 1, 2, 0, -1, 3]), "give", NAMES, counts, CLASSES, skip=1,
          mask=np.array([1, 1, 1, 0, 1, 1], dtype=bool))
    np.testing.assert_array_equal(counts[:, 1], [0, 1, 1, 2])
    assert counts[:, [0, 2]].sum() == 0
    with pytest.raises(ValueError):
        count(np.array([0]), "scan", NAMES, counts, CLASSES)


def test_vote_ignores_none_ticks():
    assert vote(np.array([-1, -1, 2, 2, 0]), NAMES, CLASSES) == 1
    assert vote(np.array([-1, 1]), NAMES, CLASSES) == 3  # scan is none here
    assert vote(np.array([0, 0, 3, 3, 3]), NAMES, CLASSES, skip=2) == 2


def test_percent_accuracy_and_diagonal_known_values():
    c = np.array([[8, 0, 0], [2, 5, 0], [0, 0, 0], [0, 5, 0]])
    np.testing.assert_allclose(percent(c)[:, 0], [80, 20, 0, 0])
    np.testing.assert_allclose(percent(c)[:, 2], 0)  # empty column stays 0
    assert accuracy(c) == pytest.approx((0.8 + 0.5 + 0.0) / 3)
    assert diagonal_or_none(c) == [0.8, 0.5, None]
    # Two classes: the same rules on a 3 x 2 matrix.
    assert accuracy(np.array([[1, 0], [0, 3], [1, 1]])) == pytest.approx((0.5 + 0.75) / 2)
