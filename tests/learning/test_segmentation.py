"""Segmentation by rest and the online detectors (lfd_drake.learning.segmentation)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from lfd_drake.learning.pahmm import (
    MotionOnset,
    away_from_rest,
    cooperative_flags,
    segment_by_rest,
)

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
an = importlib.import_module("lfd_drake.scenarios.baggage_recognition.analysis")


def test_segmentation_known_boundaries_and_short_segments():
    rng = np.random.default_rng(3)
    T = 300
    u = np.zeros((T, 8)) + rng.normal(0, 0.02, (T, 8))
    p = np.zeros((T, 8)) + rng.normal(0, 0.02, (T, 8))
    u[40:100, 0] += 1.0  # user behaviour 40..100 (2 s)
    p[90:130, 4] += 1.0  # partner answers, overlapping: one segment 40..130
    p[180:250, 1] += 0.8  # partner alone: 180..250
    u[270:280, 3] += 1.0  # 1/3 s twitch: rejected
    segs, rejected = segment_by_rest(u, p, 30.0)
    # Boundaries within the smoothing half-window (3 frames = 0.1 s) of the truth.
    np.testing.assert_allclose(segs, [(40, 130), (180, 250)], atol=3)
    assert len(rejected) == 1 and abs(rejected[0][0] - 270) <= 3
    short = np.zeros((T, 8))
    short[100:120, 0] = 1.0
    with pytest.raises(ValueError, match="1.0 s"):
        segment_by_rest(short, np.zeros((T, 8)), 30.0)


def test_behaviour_type_ignores_tracker_noise():
    """A user standing still under tracker noise and dropouts is not "cooperative".

    Eq. (4)'s per-frame flag fires on noise (the seed-1 demonstration had c_t = 1 on 26 % of
    the scan segment with the user still, which made scan a recognition candidate); the
    behaviour type uses the user's departure from the rest pose instead.
    """
    rng = np.random.default_rng(5)
    T = 200
    still = np.tile([0.1, 0.08, 0.0, 0.3, 0.1, 0.08, 0.0, 0.3], (T, 1))
    still = still + rng.normal(0, 0.1, (T, 8))  # ~ the simulated tracker at rest
    still[120:127] = np.nan  # a dropout
    still[170:178] = np.nan
    assert away_from_rest(still, 30.0).mean() < 0.05
    assert cooperative_flags(still).mean() > 0.05  # what made c_t unusable for the type
    moving = still.copy()
    moving[60:140, 0] += np.concatenate([np.linspace(0, 1.1, 40), np.linspace(1.1, 0, 40)])
    assert away_from_rest(moving, 30.0)[60:140].mean() > 0.5


def test_cooperative_flag_eq4():
    u = np.zeros((120, 8))
    u[60:, 0] = np.linspace(0, 1.5, 60)  # 0.75 rad/s from frame 60
    c = cooperative_flags(u)
    assert c[:55].sum() == 0 and c[80:].all()


def test_motion_onset():
    on = MotionOnset()
    flags = [on.step(np.zeros(8)) for _ in range(40)]
    ramp = [on.step(np.full(8, 0.03 * k)) for k in range(30)]
    assert not any(flags) and sum(ramp) == 1
    # With the rest pose: a pause with the arm held out is not a rest, so moving on from it
    # is no onset; the same motion from the rest pose is one.
    rest = np.zeros(8)
    for start, expected in ((np.full(8, 0.5), 0), (rest, 1)):
        on = MotionOnset(rest_angles=rest, rest_tol=0.25)
        flags = [on.step(start) for _ in range(40)]
        ramp = [on.step(start + 0.03 * k) for k in range(30)]
        assert not any(flags) and sum(ramp) == expected
    with pytest.raises(ValueError):
        MotionOnset(rest_angles=np.zeros(3))


def test_rest_return_fires_once_per_return():
    from lfd_drake.learning.pahmm import RestReturn

    rest = np.zeros(8)
    det = RestReturn(rest, rest_tol=0.25, min_rest=15, smooth_frames=7)
    fired = []
    pose = np.zeros((120, 8))
    pose[30:70, 0] = 1.0  # away from rest (flexion, a motion angle) for 40 frames
    pose[50:52] = np.nan  # a dropout repeats the last good angles
    for t in range(120):
        if det.step(pose[t]):
            fired.append(t)
    # First return: 7 frames to fill the average, 15 at rest -> frame 20. Back from the
    # excursion at 70: the average is within 0.25 once <= 1 of its 7 frames is away
    # (1/7 = 0.14 rad), from frame 75, and 15 frames later -> frame 89. Once per return.
    assert fired == [20, 89], fired
    with pytest.raises(ValueError):
        RestReturn(np.zeros(3))
