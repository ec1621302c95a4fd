"""The aliasing measure (lfd_drake.learning.aliasing.conditional_spread) on hand-made
single- and two-valued data sets, and the self-crossing trajectory benchmark of the GMRa
claim (GMRa's reproduction error below GMR's)."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.aliasing import conditional_spread, crossing_benchmark, crossing_demos


def test_two_valued_set_has_spread_near_one_single_valued_near_zero():
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 1.0, (600, 1))
    two = np.where(rng.random(600) < 0.5, 1.0, -1.0)  # the same x needs +1 or -1
    assert conditional_spread(x, two, k=10) == pytest.approx(1.0, abs=0.05)
    assert conditional_spread(x, np.sin(3.0 * x[:, 0]), k=10) < 0.01


def test_hand_worked_value():
    # Four far-apart clusters, each with two samples of demonstration A (y = +1) and two of
    # demonstration B (y = -1) at nearly the same input. With k = 3 and window = 0 the
    # neighbours of an A sample are the rest of its cluster {+1, -1, -1}: variance
    # (ddof 1) 4/3; the total variance of the 16 commands is 16/15; spread = 1.25.
    base = np.repeat(np.arange(4) * 100.0, 2)
    xa, xb = base + np.tile([0.0, 0.1], 4), base + np.tile([0.2, 0.3], 4)
    x = np.r_[xa, xb][:, None]
    y = np.r_[np.ones(8), -np.ones(8)]
    assert conditional_spread(x, y, lengths=[8, 8], k=3, window=0) == pytest.approx(1.25)
    # window = 1 leaves out the A sample's own neighbour in A: {-1, -1, +1 from far}
    assert conditional_spread(x, y, lengths=[8, 8], k=3, window=1) != pytest.approx(1.25)
    with pytest.raises(ValueError):
        conditional_spread(x, np.ones(16), k=2)
    with pytest.raises(ValueError):
        conditional_spread(x, y, k=1)


def test_figure_eight_crosses_itself_with_two_velocities():
    p, v, lengths = crossing_demos(n_demos=1, n=400, noise=0.0)
    near = np.linalg.norm(p, axis=1) < 0.02
    vx = v[near, 0]
    assert vx.max() > 0.5 and vx.min() < -0.5  # same position, opposite x-velocities


def test_crossing_benchmark_gmra_beats_gmr():
    r = crossing_benchmark()
    # measured (seed 0, 12 states): RMS 0.216 vs 0.254, at the crossing 0.350 vs 0.617
    assert r["reproduction_error"]["gmra"] < r["reproduction_error"]["gmr"]
    assert r["crossing_error"]["gmra"] < 0.7 * r["crossing_error"]["gmr"]
    assert 0.0 < r["aliasing"] < 0.2  # aliased only near the crossing


def test_opposed_share_counts_only_opposite_commands():
    from lfd_drake.learning.aliasing import opposed_share

    rng = np.random.default_rng(1)
    x = rng.uniform(0.0, 1.0, (600, 1))
    two = np.where(rng.random(600) < 0.5, 1.0, -1.0)
    assert opposed_share(x, two, k=10) == pytest.approx(0.5, abs=0.05)
    # moving vs holding still at the same input: a large spread, but nothing opposed
    hold = np.where(rng.random(600) < 0.5, 1.0, 0.0)
    assert conditional_spread(x, hold, k=10) > 0.9
    assert opposed_share(x, hold, k=10) == 0.0
    # the same direction at two speeds: nothing opposed either
    assert opposed_share(x, np.where(rng.random(600) < 0.5, 1.0, 0.3), k=10) == 0.0
    # hand-worked: the four clusters of test_hand_worked_value (k = 3, window = 0): every
    # sample has one neighbour that agrees and two that oppose it
    base = np.repeat(np.arange(4) * 100.0, 2)
    xa, xb = base + np.tile([0.0, 0.1], 4), base + np.tile([0.2, 0.3], 4)
    xc = np.r_[xa, xb][:, None]
    yc = np.c_[np.r_[np.ones(8), -np.ones(8)], np.zeros(16)]  # 2-D commands, dot product
    assert opposed_share(xc, yc, lengths=[8, 8], k=3, window=0) == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="min_norm"):
        opposed_share(xc, yc, k=3, window=0, min_norm=-1.0)
    with pytest.raises(ValueError, match="no moving sample"):
        opposed_share(xc, np.zeros(16), k=3, window=0)
