"""DTW and multi-demonstration alignment, with dtw-python as the oracle."""

import numpy as np
import pytest
from dtw import dtw as dtw_oracle

from lfd_drake.learning.primitives.alignment import align, dtw_distance, dtw_path


def _pair(seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(23, 4)), rng.normal(size=(31, 4))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dtw_cost_and_path_match_dtw_python(seed):
    a, b = _pair(seed)
    dist, path = dtw_path(a, b)
    ref = dtw_oracle(a, b, dist_method="sqeuclidean", step_pattern="symmetric1")
    # dtaidistance returns sqrt of the accumulated squared-Euclidean cost
    assert dist == pytest.approx(np.sqrt(ref.distance), rel=1e-12)
    assert dtw_distance(a, b) == pytest.approx(dist, rel=1e-12)
    np.testing.assert_array_equal(path, np.column_stack([ref.index1, ref.index2]))


def test_dtw_hand_worked_value():
    # 1-D: a = [0, 1, 2], b = [0, 2]: best path (0,0),(1,0)|(1,1),(2,1): cost 0+1+0 = 1
    assert dtw_distance(np.array([[0.0], [1.0], [2.0]]), np.array([[0.0], [2.0]])) == \
        pytest.approx(1.0)


def test_align_recovers_a_time_warped_copy():
    s = np.linspace(0, 1, 80)
    ref = np.column_stack([np.sin(np.pi * s), s, 0 * s, 0 * s])
    s2 = np.linspace(0, 1, 50) ** 1.5  # same path, other timing
    warped = np.column_stack([np.sin(np.pi * s2), s2, 0 * s2, 0 * s2])
    al = align([ref, warped], reference=0)
    assert al.aligned.shape == (2, 80, 4)
    # after warping, the copy lies on the reference (up to the coarser sampling)
    assert np.max(np.abs(al.aligned[1] - ref)) < 0.05
    assert al.costs[0] == 0.0 and al.costs[1] > 0.0
    assert al.paths[1][0].tolist() == [0, 0] and al.paths[1][-1].tolist() == [49, 79]


def test_medoid_reference_is_the_middle_demo():
    s = np.linspace(0, 1, 40)
    demos = [np.column_stack([s * k, s, s, s]) for k in (0.8, 1.0, 1.2)]
    assert align(demos).reference == 1


def test_bad_input_is_a_clear_error():
    good = np.zeros((10, 4))
    with pytest.raises(ValueError, match="1 sample"):
        align([good, np.zeros((1, 4))])
    bad = good.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        align([good, bad])
    with pytest.raises(ValueError, match="same dimension"):
        align([good, np.zeros((10, 3))])
    with pytest.raises(ValueError, match="reference"):
        align([good, good], reference=5)
