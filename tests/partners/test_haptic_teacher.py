"""The haptic teacher's decisions as pure numpy (no pydrake)."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.partners.haptic_teacher import (
    BALL_R,
    FLOOR_TOP,
    HOLE_XY,
    INNER_HALF,
    PHASE_ALONG_WALL,
    PHASE_DONE,
    PHASE_TO_WALL,
    TeacherLaw,
    TeacherParams,
    hole_wall,
)


def test_hole_wall_and_target_tilts():
    assert hole_wall(HOLE_XY) == (1, 1.0)
    assert hole_wall((-0.075, 0.01)) == (0, -1.0)
    law = TeacherLaw(TeacherParams(tilt_wall=0.15, tilt_along=0.12), 0.01)
    tilt = law.target_tilt
    assert tilt(PHASE_TO_WALL, 1.0) == pytest.approx((-0.15, 0.0))  # +y side down
    assert tilt(PHASE_ALONG_WALL, 1.0) == pytest.approx((-0.15, 0.12))  # and +x
    assert tilt(PHASE_ALONG_WALL, -1.0) == pytest.approx((-0.15, -0.12))


def test_phases_follow_the_ball():
    law = TeacherLaw(TeacherParams(), 0.01)
    z = FLOOR_TOP + BALL_R
    wall = INNER_HALF - BALL_R
    assert law.next_phase(PHASE_TO_WALL, 0.0, [0.05, -0.05, z]) == (PHASE_TO_WALL, 0.0)
    # At the +y wall, right of the hole: roll towards -x (the hole is at x = 0).
    assert law.next_phase(PHASE_TO_WALL, 0.0, [0.05, wall, z]) == (PHASE_ALONG_WALL, -1.0)
    # Rolled past the hole: direction re-chosen towards it.
    assert law.next_phase(PHASE_ALONG_WALL, -1.0, [-0.04, wall, z]) == (PHASE_ALONG_WALL, 1.0)
    # Left the wall by more than 2 cm: back to the wall.
    assert law.next_phase(PHASE_ALONG_WALL, 1.0, [0.0, wall - 0.03, z])[0] == PHASE_TO_WALL
    # Below the floor: done.
    assert law.next_phase(PHASE_ALONG_WALL, 1.0, [0.0, 0.075, -0.02])[0] == PHASE_DONE


def test_rate_command_clips_and_filters_the_tremor():
    prm = TeacherParams(gain=2.0, max_rate=0.3, tremor=0.0)
    law = TeacherLaw(prm, 0.01)
    w, tremor = law.rate_command(1.0, np.array([0.0, 0.0, 1.0]), np.zeros(3), np.ones(3))
    np.testing.assert_allclose(w, [0.0, 0.0, 0.3])  # 2 rad/s clipped to 0.3
    np.testing.assert_array_equal(tremor, 0.0)
    w, _ = law.rate_command(0.05, np.array([1.0, 0.0, 0.0]), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(w, [0.1, 0.0, 0.0])
    # First-order tremor filter: a = h / (tau + h), drive sigma sqrt(2 tau / h).
    law = TeacherLaw(TeacherParams(tremor=0.01, tremor_tau=0.1), 0.01)
    _, tremor = law.rate_command(0.0, np.zeros(3), np.zeros(3), np.array([1.0, 0.0, -1.0]))
    a = 0.01 / 0.11
    np.testing.assert_allclose(tremor, a * 0.01 * np.sqrt(20.0) * np.array([1.0, 0.0, -1.0]))
    with pytest.raises(ValueError, match="period"):
        TeacherLaw(prm, 0.0)


def test_sampled_parameters_are_seeded():
    a = TeacherParams.sample(np.random.default_rng(4))
    b = TeacherParams.sample(np.random.default_rng(4))
    assert a == b and 0.13 <= a.tilt_wall <= 0.19 and 2.0 <= a.gain <= 3.0
