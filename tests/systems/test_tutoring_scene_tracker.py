"""The SceneTracker of the tutoring station through its ports: truth, latency, misses,
field of view, noise, determinism and parameter checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from lfd_drake.partners.tutor import Placement, TutorParams, plan_demonstration
from lfd_drake.seeds import rng
from lfd_drake.systems.sensors.scene_tracker import (
    TrackerParams,
    in_field_of_view,
    yaw_of,
)
from lfd_drake.systems.stations.tutoring import MakeTutoringStation, run_demonstration

EXACT = TrackerParams(sigma_object_m=0.0, sigma_yaw_rad=0.0, sigma_hand_m=0.0, sigma_head_m=0.0,
                      p_drop_frame=0.0, p_miss_object=0.0, p_miss_hand=0.0, latency_frames=0,
                      p_occluded_miss=0.0, occluded_bias_m=0.0, hand_bias_min_m=0.0,
                      hand_bias_max_m=0.0)


@pytest.fixture(scope="module")
def script():
    # The right hand points at the red block: it moves from the start, nothing is grasped.
    return plan_demonstration(TutorParams(height_m=1.75, speed_m_s=0.45), Placement(),
                              [("point", "red_block")], rng(0, "tutor"), start_s=0.0)


def _run(script, params, seed=0, duration=1.0, head=None):
    diagram, station = MakeTutoringStation(script, rng(seed, "tracker"), tracker_params=params)
    return run_demonstration(diagram, station, duration_s=duration, sample_hz=100.0,
                             head_targets=head)


def test_latency_delays_every_reading_by_whole_frames(script):
    log = _run(script, dataclasses.replace(EXACT, latency_frames=3))
    s = log.streams

    def frames(x):
        """First sample index of each new value (one per tracker frame; the hand moves)."""
        x = np.asarray(x)
        return [i for i in range(len(x)) if np.isfinite(x[i]) and (i == 0 or x[i] != x[i - 1])]

    shown = frames(s["tutor"][:, 3])
    truth = frames(s["tutor_true"][:, 3])
    assert len(shown) > 20
    # The k-th frame shown is the k-th measured, and it appears with the (k + 3)-th truth.
    for k, i in enumerate(shown):
        assert s["tutor"][i, 3] == s["tutor_true"][truth[k], 3]
        assert i == truth[k + 3]
    # The pointing hand moved between those frames, so the delay is visible.
    assert np.nanmax(np.abs(s["tutor"][:, 3:6] - s["tutor_true"][:, 3:6])) > 0.02


def test_misses_and_dropped_frames_are_nan(script):
    log = _run(script, dataclasses.replace(EXACT, p_miss_object=1.0), duration=0.4)
    assert np.all(np.isnan(log.streams["objects"]))
    assert np.all(np.isfinite(log.streams["tutor"][log.t > 0.04]))
    log = _run(script, dataclasses.replace(EXACT, p_drop_frame=1.0), duration=0.4)
    assert np.all(np.isnan(log.streams["objects"])) and np.all(np.isnan(log.streams["tutor"]))
    assert np.all(np.isfinite(log.streams["objects_true"][log.t > 0.04]))


def test_objects_outside_the_field_of_view_are_not_seen(script):
    log = _run(script, EXACT, duration=1.5, head=(1.39, -0.3))  # looking far left and up
    late = log.t > 1.2
    assert np.all(log.streams["in_view"][late] == 0.0)
    assert np.all(np.isnan(log.streams["objects"][late]))
    assert np.all(np.isfinite(log.streams["tutor"][late]))  # the tutor is tracked anyway


def test_noise_statistics_and_determinism(script):
    params = dataclasses.replace(EXACT, sigma_object_m=0.01, sigma_yaw_rad=0.05)
    a = _run(script, params, seed=7)
    b = _run(script, params, seed=7)
    c = _run(script, params, seed=8)
    assert np.array_equal(a.streams["objects"], b.streams["objects"], equal_nan=True)
    assert not np.array_equal(a.streams["objects"], c.streams["objects"], equal_nan=True)
    ok = np.isfinite(a.streams["objects"][:, 4])
    err = a.streams["objects"][ok, 4:7] - a.streams["objects_true"][ok, 4:7]  # green: static
    frames = np.unique(np.round(err, 12), axis=0)  # one row per tracker frame
    assert 0.006 < frames.std() < 0.014 and abs(frames.mean()) < 0.004


def test_geometry_helpers():
    R = RollPitchYaw(0, 0, 2.0).ToRotationMatrix().matrix()
    assert yaw_of(R) == pytest.approx(2.0)
    assert yaw_of(RollPitchYaw(0, 0, np.pi).ToRotationMatrix().matrix()) == pytest.approx(np.pi)
    X = RigidTransform([0, 0, 1.0])
    assert in_field_of_view(X, [1.0, 0.0, 1.0])
    assert in_field_of_view(X, [1.0, np.tan(np.radians(34.0)), 1.0])
    assert not in_field_of_view(X, [1.0, np.tan(np.radians(36.0)), 1.0])
    assert not in_field_of_view(X, [1.0, 0.0, 1.0 + np.tan(np.radians(28.5))])
    assert not in_field_of_view(X, [-1.0, 0.0, 1.0])


def test_bad_parameters():
    with pytest.raises(ValueError, match="latency_frames"):
        TrackerParams(latency_frames=-1)
    with pytest.raises(ValueError, match="p_miss_hand"):
        TrackerParams(p_miss_hand=1.5)
