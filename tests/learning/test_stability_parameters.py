"""Stability parameters (C_P, C_M, C_G) against hand-worked values."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning import stability_parameters as sp


def test_cop_of_four_corner_forces_by_hand():
    pts = np.array([[0.07, 0.03], [0.07, -0.03], [-0.03, 0.03], [-0.03, -0.03]])
    # 10 N front-left, 30 N front-right, 0 rear: x = 0.07, y = (0.3 - 0.9) / 40 = -0.015
    np.testing.assert_allclose(sp.centre_of_pressure(pts, [10, 30, 0, 0]), [0.07, -0.015])
    # equal forces: the centre of the corners
    np.testing.assert_allclose(sp.centre_of_pressure(pts, [5, 5, 5, 5]), [0.02, 0.0])
    # a negative (noisy) reading counts as zero
    np.testing.assert_allclose(sp.centre_of_pressure(pts, [10, 30, -1, 0]), [0.07, -0.015])


def test_cop_undefined_in_the_air_or_on_nan():
    pts = np.zeros((4, 2))
    assert np.all(np.isnan(sp.centre_of_pressure(pts, [0.1, 0.1, 0.1, 0.1])))
    assert np.all(np.isnan(sp.centre_of_pressure(pts, [np.nan, 1, 1, 1])))
    with pytest.raises(ValueError, match="pressures"):
        sp.centre_of_pressure(pts, [1, 1, 1])


def test_com_by_hand():
    p = [[0, 0, 0], [1, 0, 0], [0, 2, 0]]
    np.testing.assert_allclose(sp.centre_of_mass(p, [1, 1, 2]), [0.25, 1.0, 0.0])
    with pytest.raises(ValueError, match="masses"):
        sp.centre_of_mass(p, [0, 0, 0])


def test_cg_of_a_resting_robot_is_minus_m_g():
    m = 5.23
    np.testing.assert_allclose(sp.ground_reaction(m, [0, 0, 0]), -m * sp.GRAVITY)
    # the accelerometer at rest reads the specific force +g up
    np.testing.assert_allclose(sp.ground_reaction_from_accelerometer(m, [0, 0, 9.81]),
                               -m * sp.GRAVITY)


def test_heading_frame_and_stability_vector():
    np.testing.assert_allclose(sp.to_heading_frame([1.0, 1.0, 0.5], [1.0, 0.0, 0.0], np.pi / 2),
                               [1.0, 0.0, 0.5], atol=1e-12)
    pts = np.array([[1.1, 0.0, 0], [1.1, 0.2, 0]])
    v = sp.stability_vector(pts, [1.0, 3.0], [1.0, 0.05, 0.3], [0, 0, 9.81], 2.0,
                            [1.0, 0.0], 0.0, 0.0)
    np.testing.assert_allclose(v, [0.1, 0.15, 0.05, 0.3, 0.0, 0.0, 19.62])
