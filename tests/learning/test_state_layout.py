"""state_slices lays named parts end to end."""

import numpy as np
import pytest

from lfd_drake.learning.state_layout import state_slices


def test_parts_are_laid_end_to_end():
    slices, size = state_slices((("a", 2), ("b", 3), ("c", 0), ("d", 1)))
    assert size == 6
    s = np.arange(6.0)
    assert s[slices["a"]].tolist() == [0.0, 1.0]
    assert s[slices["b"]].tolist() == [2.0, 3.0, 4.0]
    assert s[slices["c"]].size == 0 and s[slices["d"]].tolist() == [5.0]


def test_repeated_or_negative_parts_are_refused():
    with pytest.raises(ValueError, match="twice"):
        state_slices((("a", 1), ("a", 2)))
    with pytest.raises(ValueError, match="negative"):
        state_slices((("a", -1),))
