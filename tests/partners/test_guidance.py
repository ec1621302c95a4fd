"""The guiding person (pure): envelope, magnitude, compliance, ground truth, draws."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.partners.guidance import (
    DURATION_RANGE,
    GUIDANCE_KINDS,
    MAGNITUDE_RANGE,
    GuidanceEpisode,
    Person,
    draw_episode,
)

CALM = Person(rise_time=0.2, hand_damping=10.0, tremor_amplitude=0.0, off_axis=0.0)


def test_force_zero_outside_and_full_magnitude_inside():
    ep = GuidanceEpisode("forward", onset=1.0, duration=2.0, magnitude=8.0, person=CALM)
    assert not ep.active(0.99) and ep.active(1.0) and not ep.active(3.0)
    np.testing.assert_allclose(ep.force(0.5), 0.0)
    np.testing.assert_allclose(ep.force(2.0), [8.0, 0.0, 0.0])
    np.testing.assert_allclose(ep.force(1.1), [4.0, 0.0, 0.0])  # min-jerk rise at its middle
    np.testing.assert_allclose(ep.force(3.5), 0.0)


def test_directions_and_hand_compliance():
    for kind, d in (("backward", [-1, 0, 0]), ("left", [0, 1, 0]), ("right", [0, -1, 0]),
                    ("lift", [0, 0, 1])):
        ep = GuidanceEpisode(kind, 0.0, 2.0, 5.0, CALM)
        np.testing.assert_allclose(ep.force(1.0), 5.0 * np.array(d))
    ep = GuidanceEpisode("forward", 0.0, 2.0, 5.0, CALM)
    # the robot's hands moving along the pull at 0.1 m/s take 10 N s/m * 0.1 m/s = 1 N off
    np.testing.assert_allclose(ep.force(1.0, [0.1, 0, 0]), [4.0, 0, 0])
    # never pulls the other way
    np.testing.assert_allclose(ep.force(1.0, [1.0, 0, 0]), 0.0)


def test_errors():
    with pytest.raises(ValueError, match="kind"):
        GuidanceEpisode("sideways", 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="duration"):
        GuidanceEpisode("lift", 0.0, 0.0, 1.0)


def test_draws_within_ranges_and_deterministic():
    rng = np.random.default_rng(3)
    for k in range(50):
        person = Person.draw(rng)
        ep = draw_episode(rng, person, GUIDANCE_KINDS[k % len(GUIDANCE_KINDS)])
        assert DURATION_RANGE[0] <= ep.duration <= DURATION_RANGE[1]
        assert MAGNITUDE_RANGE[0] <= ep.magnitude <= MAGNITUDE_RANGE[1]
        assert abs(np.dot(ep.off_axis_direction, ep.direction)) < 1e-9
    a = draw_episode(np.random.default_rng(1), CALM, "left")
    b = draw_episode(np.random.default_rng(1), CALM, "left")
    assert a == b
