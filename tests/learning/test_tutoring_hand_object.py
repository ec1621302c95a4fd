"""Hand--object segmentation, eqs. (1)--(6) of seed 003 §III-C, checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_drake.learning.tutoring.hand_object import (
    HandObjectSegmentation,
    SegmentationParams,
    correlation,
    hysteresis_segments,
    intervals,
    iou,
    match_intervals,
    point_velocity,
    sigmoid,
)


def s(x):
    return 1.0 / (1.0 + math.exp(-x))


P = SegmentationParams()


def test_f_terms_by_hand():
    # d = 1 cm, both points moving at (0.3, 0, 0) and (0.25, 0.05, 0) m/s.
    v1, v2 = (0.3, 0.0, 0.0), (0.25, 0.05, 0.0)
    f, f1, f2, alpha = correlation(0.01, v1, v2, P)
    f1_hand = s(-100.0 * (0.01 - 0.05))                          # eq. (3)
    alpha_hand = s(40.0 * (0.3 - 0.08)) * s(40.0 * (math.hypot(0.25, 0.05) - 0.08))  # (6)
    f2_hand = alpha_hand * s(-20.0 * (math.hypot(0.05, 0.05) - 0.2))                # (5)
    assert f1 == pytest.approx(f1_hand, rel=1e-12)
    assert alpha == pytest.approx(alpha_hand, rel=1e-12)
    assert f2 == pytest.approx(f2_hand, rel=1e-12)
    assert f == pytest.approx(0.5 * f1_hand + 0.5 * f2_hand, rel=1e-12)       # eq. (2)


def test_trimodal_values():
    # Apart and still ~0, together and still ~0.5, together and moving alike ~1.
    assert correlation(0.2, (0, 0, 0), (0, 0, 0), P)[0] < 0.01
    assert correlation(0.0, (0, 0, 0), (0, 0, 0), P)[0] == pytest.approx(0.5, abs=0.01)
    assert correlation(0.0, (0.3, 0, 0), (0.3, 0, 0), P)[0] > 0.97
    # Moving in opposite directions: no f2.
    assert correlation(0.0, (0.3, 0, 0), (-0.3, 0, 0), P)[0] == pytest.approx(0.5, abs=0.01)


def test_sigmoid_switches_at_c2():
    f1 = [correlation(d, (0, 0, 0), (0, 0, 0), P, "distance")[0]
          for d in (P.c2 - 0.02, P.c2, P.c2 + 0.02)]
    assert f1[1] == pytest.approx(0.5, abs=1e-15)
    assert f1[0] == pytest.approx(s(2.0)) and f1[2] == pytest.approx(s(-2.0))
    assert sigmoid(-800.0) == pytest.approx(0.0) and sigmoid(800.0) == 1.0  # no overflow


def test_eq1_point_velocity():
    # A stick turning at 2 rad/s about its centre; P1 0.2 m along x: v = w x r = (0, 0.4, 0).
    np.testing.assert_allclose(point_velocity((0, 0, 0), 2.0, (0, 0, 0), (0.2, 0, 0)),
                               (0, 0.4, 0))
    np.testing.assert_allclose(point_velocity((0.1, 0, 0.05), 1.0, (1, 1, 0), (1, 1.3, 0)),
                               (0.1 - 0.3, 0.0, 0.05))


def _stick_turn(mode):
    """Hand holding the stick near one end (on top, 0.18 m from the centre), the stick
    turning about its centre at 2 rad/s: the hand moves at 0.36 m/s while the stick's
    centre stands still (Fig. 3)."""
    seg = HandObjectSegmentation(mode)
    dt = seg.period
    for k in range(30):
        yaw = 2.0 * k * dt
        hand = np.array([0.18 * math.cos(yaw), 0.18 * math.sin(yaw), 0.8 + 0.045])
        tutor = np.concatenate([[0, 0, 1.6], hand, [0.0, 1.0, 0.8]])
        poses = np.array([1, 1, 0.8, 0, 1.2, 1, 0.8, 0, 0, 0, 0.8, yaw])
        vel = np.zeros(12)
        vel[11] = 2.0
        f, active = seg.step(tutor, poses, vel)
    return f[2], active[2]


def test_stick_nearest_points_see_the_carry_and_centre_points_do_not():
    f_near, a_near = _stick_turn("nearest")
    f_centre, a_centre = _stick_turn("centre")
    assert f_near > 0.85 and a_near == 1.0
    assert f_centre < 0.55 and a_centre == 0.0


def test_two_thresholds_segment_a_hand_made_trace_exactly():
    f = [0.0, 0.5, 0.74, 0.76, 0.9, 0.5, 0.41, 0.39, 0.5, 0.8, 0.76, 0.2]
    expected = [0, 0, 0, 1, 1, 1, 1, 0, 0, 1, 1, 0]
    np.testing.assert_array_equal(hysteresis_segments(f, 0.75, 0.4), expected)
    # The defaults: on above 0.65, off below 0.45.
    f_default = [0.0, 0.5, 0.64, 0.66, 0.9, 0.5, 0.46, 0.44, 0.5, 0.7]
    np.testing.assert_array_equal(hysteresis_segments(f_default, 0.65, 0.45),
                                  [0, 0, 0, 1, 1, 1, 1, 0, 0, 1])
    t = np.arange(len(f)) * 0.1
    assert intervals(t, expected) == [(pytest.approx(0.3), pytest.approx(0.7)),
                                      (pytest.approx(0.9), pytest.approx(1.1))]


def test_intervals_to_the_end_and_iou():
    assert intervals([0, 1, 2], [0, 1, 1]) == [(1.0, 2.0)]
    assert iou((0, 2), (1, 3)) == pytest.approx(1 / 3)
    assert iou((0, 1), (2, 3)) == 0.0


def test_match_intervals_by_hand():
    truth = [(1.0, 3.0), (5.0, 7.0), (9.0, 10.0)]
    pred = [(1.2, 3.1), (5.0, 5.5), (9.0, 10.2), (12.0, 13.0)]
    m = match_intervals(pred, truth)
    # (1.2, 3.1): IoU 1.8/2.1; (5, 5.5): 0.25 < 0.5; (9, 10.2): 1/1.2; (12, 13): none.
    assert m["tp"] == 2
    assert m["precision"] == pytest.approx(0.5)
    assert m["recall"] == pytest.approx(2 / 3)
    assert m["f1"] == pytest.approx(2 * 0.5 * (2 / 3) / (0.5 + 2 / 3))
    assert m["boundary_error_s"] == pytest.approx(((0.2 + 0.1) / 2 + (0.0 + 0.2) / 2) / 2)
    empty = match_intervals([], [])
    assert empty["f1"] == 1.0 and math.isnan(empty["boundary_error_s"])


def _carry(seg, noise=0.0, seed=0):
    """Hand reaches the block, holds 0.5 s, carries it 0.3 m in 1.5 s, holds, leaves."""
    rng = np.random.default_rng(seed)
    dt = seg.period
    t = np.arange(0.0, 6.0, dt)
    block0, block1 = np.array([0.5, 0.0, 0.775]), np.array([0.5, 0.3, 0.775])
    grasp_off = np.array([0.0, 0.0, 0.055])
    f_log, act_log = [], []
    for tk in t:
        if tk < 1.5:        # approach from 0.3 m above
            u = min(1.0, tk / 1.0)
            block = block0
            hand = block0 + grasp_off + (1 - u) * np.array([0, 0, 0.3])
            vb = np.zeros(3)
        elif tk < 2.0:      # hold
            block, hand, vb = block0, block0 + grasp_off, np.zeros(3)
        elif tk < 3.5:      # carry (cosine speed profile)
            u = (tk - 2.0) / 1.5
            sfac = 0.5 - 0.5 * math.cos(math.pi * u)
            block = block0 + sfac * (block1 - block0)
            hand = block + grasp_off
            vb = (block1 - block0) * 0.5 * math.pi * math.sin(math.pi * u) / 1.5
        elif tk < 4.0:
            block, hand, vb = block1, block1 + grasp_off, np.zeros(3)
        else:               # leave upwards at 0.4 m/s
            block, vb = block1, np.zeros(3)
            hand = block1 + grasp_off + np.array([0, 0, 0.4 * (tk - 4.0)])
        hand = hand + noise * rng.standard_normal(3)
        tutor = np.concatenate([[0.9, 0.0, 1.6], hand, [0.9, 0.4, 0.8]])
        poses = np.array([*block, 0.0, 1.0, 1.0, 0.775, 0.0, 1.0, -1.0, 0.7625, 0.0])
        vel = np.concatenate([vb, [0.0], np.zeros(8)])
        f, act = seg.step(tutor, poses, vel)
        f_log.append(f[0])
        act_log.append(act[0])
    return t, np.array(f_log), np.array(act_log)


def test_one_carry_gives_one_segment_near_the_truth():
    seg = HandObjectSegmentation("nearest")
    t, f, act = _carry(seg, noise=0.002)
    found = intervals(t, act)
    assert len(found) == 1
    m = match_intervals(found, [(2.0, 4.0)])
    assert m["f1"] == 1.0
    # f is ~0.5 while only holding (no segment yet), ~1 while carrying.
    assert 0.4 < f[int(1.8 / seg.period)] < 0.6
    assert f[(t > 2.5) & (t < 3.0)].mean() > 0.85
    (start, end), = found
    assert 2.0 < start < 2.3 and 4.0 < end < 4.2
    # The hysteresis online rule equals the offline replay of the trace.
    np.testing.assert_array_equal(act, hysteresis_segments(f, 0.65, 0.45))


def test_distance_mode_starts_at_the_grasp():
    seg = HandObjectSegmentation("distance")
    t, f, act = _carry(seg)
    (start, _end), = intervals(t, act)
    assert start < 1.5   # distance alone fires on approach/grasp, before the carry


def test_bad_input_holds_and_flags():
    seg = HandObjectSegmentation()
    tutor = np.array([0, 0, 1.6, 0.5, 0, 0.83, 0, 1, 0.8])
    poses = np.array([0.5, 0, 0.775, 0, 1, 1, 0.775, 0, 1, -1, 0.76, 0])
    f0, _ = seg.step(tutor, poses, np.zeros(12))
    assert seg.fault(seg.state) == 0.0
    bad = tutor.copy()
    bad[3] = np.nan
    f1, _ = seg.step(bad, poses, np.zeros(12))
    assert seg.fault(seg.state) == 1.0
    np.testing.assert_array_equal(f1[:3], f0[:3])
    bad[3] = 1e6
    seg.step(bad, poses, np.zeros(12))
    assert seg.fault(seg.state) == 1.0 and np.isfinite(seg.state).all()
    seg.step(tutor, poses, np.zeros(12))
    assert seg.fault(seg.state) == 0.0
    with pytest.raises(ValueError, match="memory_poses"):
        seg.step(tutor, poses[:4], np.zeros(12))
    with pytest.raises(ValueError, match="mode"):
        HandObjectSegmentation("centroid")
