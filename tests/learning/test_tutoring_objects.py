"""Known-object database and the sphere--box nearest points (seed 003, Fig. 3), by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_drake.learning.tutoring.objects import (
    HAND_RADIUS_M,
    OBJECTS,
    SHAPES,
    box_closest_point,
    centre_points,
    major_axis,
    sphere_box_nearest,
    sphere_boxes_nearest,
    wrap_angle,
)

CUBE = [0.025, 0.025, 0.025]
STICK = [0.2, 0.0125, 0.0125]


def test_database_matches_the_interfaces():
    assert OBJECTS == ("red_block", "green_block", "stick")
    assert SHAPES["red_block"].size_m == (0.05, 0.05, 0.05)
    assert SHAPES["stick"].size_m == (0.40, 0.025, 0.025)
    assert SHAPES["stick"].mass_kg == 0.10
    np.testing.assert_allclose(SHAPES["stick"].half_extents, STICK)
    assert HAND_RADIUS_M == 0.04


def test_block_model_file_has_the_database_size():
    from lfd_drake.models.generate import block_sdf
    assert '<size>0.05 0.05 0.05</size>' in block_sdf("red", (1, 0, 0, 1)).replace(
        "0.050", "0.05")


def test_sphere_outside_a_cube_face():
    # Hand centre 10 cm in front of the +x face's centre: P1 on the face, P2 4 cm along.
    p1, p2, d = sphere_box_nearest([0.1, 0, 0], 0.04, [0, 0, 0], 0.0, CUBE)
    np.testing.assert_allclose(p1, [0.025, 0, 0])
    np.testing.assert_allclose(p2, [0.06, 0, 0])
    assert d == pytest.approx(0.035)


def test_sphere_near_a_cube_corner():
    # Off the (+x, +y, +z) corner by (0.03, 0.04, 0) -> 0.05 from the corner edge point.
    p1, p2, d = sphere_box_nearest([0.055, 0.065, 0.0], 0.04, [0, 0, 0], 0.0, CUBE)
    np.testing.assert_allclose(p1, [0.025, 0.025, 0.0])
    np.testing.assert_allclose(p2, [0.055 - 0.024, 0.065 - 0.032, 0.0])
    assert d == pytest.approx(0.05 - 0.04)


def test_touching_and_inside_give_zero_gap_and_equal_points():
    p1, p2, d = sphere_box_nearest([0.01, 0, 0], 0.04, [0, 0, 0], 0.0, CUBE)
    assert d == 0.0
    np.testing.assert_allclose(p1, [0.025, 0, 0])
    np.testing.assert_allclose(p2, p1)
    p1, _, d = sphere_box_nearest([0.06, 0.0, 0.0], 0.04, [0, 0, 0], 0.0, CUBE)
    assert d == 0.0 and p1[0] == pytest.approx(0.025)


def test_rotated_stick():
    # Stick turned by 90 deg (its x axis along world y): the end at y = 0.2.
    p1, p2, d = sphere_box_nearest([0.2, 0.1, 0], 0.04, [0, 0, 0], math.pi / 2, STICK)
    np.testing.assert_allclose(p1, [0.0125, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(p2, [0.16, 0.1, 0.0], atol=1e-12)
    assert d == pytest.approx(0.1475)
    # Beyond its end along y: nearest point is the end face.
    p1, _, d = sphere_box_nearest([0.0, 0.3, 0.0], 0.04, [0, 0, 0], math.pi / 2, STICK)
    np.testing.assert_allclose(p1, [0.0, 0.2, 0.0], atol=1e-12)
    assert d == pytest.approx(0.06)


def test_box_closest_point_inside_projects_to_the_nearest_face():
    q, inside = box_closest_point([0.18, 0.0, 0.001], [0, 0, 0], 0.0, STICK)
    assert inside
    np.testing.assert_allclose(q, [0.18, 0.0, 0.0125])


def test_vectorised_equals_scalar_and_skips_nan():
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-0.3, 0.3, (5, 3)), rng.uniform(-3, 3, 5)])
    poses[2] = np.nan
    halves = np.array([CUBE, STICK, CUBE, STICK, CUBE])
    hand = np.array([0.05, -0.1, 0.02])
    p1, p2, d = sphere_boxes_nearest(hand, 0.04, poses, halves)
    assert np.isinf(d[2]) and np.isnan(p1[2]).all()
    for i in (0, 1, 3, 4):
        q1, q2, di = sphere_box_nearest(hand, 0.04, poses[i, :3], poses[i, 3], halves[i])
        np.testing.assert_allclose(p1[i], q1)
        np.testing.assert_allclose(p2[i], q2)
        assert d[i] == pytest.approx(di)


def test_centre_points_major_axis_and_wrap():
    c1, c2 = centre_points([1, 2, 3], [4, 5, 6])
    np.testing.assert_allclose(c1, [4, 5, 6])
    np.testing.assert_allclose(c2, [1, 2, 3])
    np.testing.assert_allclose(major_axis(math.pi / 2, STICK), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(major_axis(0.0, [0.01, 0.2, 0.01]), [0, 1, 0])
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
