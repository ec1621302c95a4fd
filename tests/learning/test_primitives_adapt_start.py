"""adapt_start (the primitive mapped to the actual start) and the optimiser's lifted restarts."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.primitives.attractor import AttractorOptimizer, Box
from lfd_drake.learning.primitives.taskspace import adapt_start


def _line(T=11):
    s = np.linspace(0.0, 1.0, T)
    mean = np.zeros((T, 4))
    mean[:, 1] = 0.2 * (1.0 - s)  # from 0.2 m on the target's +y side to the target
    mean[:, 2] = 0.05
    cov = np.tile(np.diag([1e-4, 4e-4, 9e-4, 1e-3]), (T, 1, 1))
    return s, mean, cov


def test_adapt_start_scales_and_rotates_the_path_about_the_target():
    s, mean, cov = _line()
    # twice as far: every horizontal point doubles, the end (the target) stays put
    mu, cv = adapt_start(mean, cov, np.array([0.0, 0.4, 0.05, 0.0]))
    np.testing.assert_allclose(mu[:, 1], 2 * mean[:, 1], atol=1e-12)
    np.testing.assert_allclose(mu[-1, :3], [0.0, 0.0, 0.05], atol=1e-12)
    np.testing.assert_allclose(cv[:, 1, 1], 4 * 4e-4)  # variance scales with the square
    np.testing.assert_allclose(cv[:, 0, 0], 4 * 1e-4)
    np.testing.assert_allclose(cv[:, 3, 3], 1e-3)  # yaw untouched
    # a start on the +x side at 0.2 m: the path turns by -90 deg (y -> x), same length
    mu, cv = adapt_start(mean, cov, np.array([0.2, 0.0, 0.05, 0.0]))
    np.testing.assert_allclose(mu[:, 0], mean[:, 1], atol=1e-12)
    np.testing.assert_allclose(mu[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(cv[:, 0, 0], 4e-4)  # the y variance now lies along x
    np.testing.assert_allclose(cv[:, 1, 1], 1e-4)


def test_adapt_start_moves_the_height_by_a_decaying_min_jerk_offset():
    s, mean, cov = _line()
    mu, _ = adapt_start(mean, cov, np.array([0.0, 0.2, 0.02, 0.0]), fraction=1.0)
    w = 1.0 - (10 * s**3 - 15 * s**4 + 6 * s**5)
    np.testing.assert_allclose(mu[:, 2], 0.05 - 0.03 * w, atol=1e-12)
    assert mu[0, 2] == pytest.approx(0.02) and mu[-1, 2] == pytest.approx(0.05)
    # half the movement: the offset is gone from s = 0.5 on
    mu, _ = adapt_start(mean, cov, np.array([0.0, 0.2, 0.02, 0.0]), fraction=0.5)
    np.testing.assert_allclose(mu[s >= 0.5, 2], 0.05, atol=1e-12)
    # fraction 0: heights unchanged; a start on the target: horizontal path unchanged
    mu, cv = adapt_start(mean, cov, np.array([0.0, 0.005, 0.02, 0.0]), fraction=0.0)
    np.testing.assert_array_equal(mu, mean)
    np.testing.assert_array_equal(cv, cov)


def test_adapt_start_clips_the_scale():
    _, mean, cov = _line()
    mu, _ = adapt_start(mean, cov, np.array([0.0, 2.0, 0.05, 0.0]), max_scale=3.0)
    assert mu[0, 1] == pytest.approx(0.6)


def test_lifted_restarts_run_only_while_the_plan_collides_and_never_raise_the_cost():
    T = 60
    s = np.linspace(0.0, 1.0, T)
    mean = np.zeros((T, 4))
    mean[:, 1] = 0.3 - 0.4 * s
    mean[:, 2] = 0.03
    cov = np.tile(np.diag([1e-4, 1e-4, 1e-4, 1e-3]), (T, 1, 1))
    box = Box((0.0, 0.1, 0.1), (0.05, 0.05, 0.1), name="obstacle")
    plain = AttractorOptimizer().plan(mean, cov, mean[0], 0.05, shapes=[box])
    lifted = AttractorOptimizer(restart_lifts=(0.1, 0.2)).plan(mean, cov, mean[0], 0.05,
                                                                shapes=[box])
    assert plain.predicted_infeasible  # the tight tube leaves it in the box
    assert lifted.n_iter > plain.n_iter and lifted.cost <= plain.cost + 1e-9
    # without a collision the restarts are not tried: the same plan
    far = Box((1.0, 1.0, 0.1), (0.05, 0.05, 0.1), name="obstacle")
    a = AttractorOptimizer().plan(mean, cov, mean[0], 0.05, shapes=[far])
    b = AttractorOptimizer(restart_lifts=(0.1, 0.2)).plan(mean, cov, mean[0], 0.05,
                                                           shapes=[far])
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    assert a.n_iter == b.n_iter


def test_adapt_start_raises_an_end_inside_the_target():
    s, mean, cov = _line()
    mean[:, 2] = 0.045  # ends 5 mm inside a 5 cm target
    mu, _ = adapt_start(mean, cov, mean[0], fraction=0.0, end_min_z=0.053)
    g = 10 * s**3 - 15 * s**4 + 6 * s**5
    np.testing.assert_allclose(mu[:, 2], 0.045 + 0.008 * g, atol=1e-12)
    assert mu[0, 2] == pytest.approx(0.045) and mu[-1, 2] == pytest.approx(0.053)
    # an end already above it is left alone
    mu, _ = adapt_start(mean, cov, mean[0], fraction=0.0, end_min_z=0.04)
    np.testing.assert_array_equal(mu[:, 2], mean[:, 2])


def test_adapt_start_keeps_the_path_out_of_the_target_from_the_side():
    s, mean, cov = _line(21)
    mean[:, 1] = 0.2 * (1.0 - s)
    mean[:, 2] = 0.055
    mean[14:18, 2] = 0.040  # dips low while already over the target (y < 5.5 cm)
    mu, _ = adapt_start(mean, cov, mean[0], fraction=0.0, end_min_z=0.053,
                        over_target_xy=0.055)
    over = mean[:, 1] < 0.055
    assert np.all(mu[over, 2] >= 0.053 - 1e-12)
    np.testing.assert_array_equal(mu[~over, 2], mean[~over, 2])
