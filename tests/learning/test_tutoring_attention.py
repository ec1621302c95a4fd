"""Saliency, the sorted list with hysteresis and the gaze point eq. (7) (seed 003 §III-D)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_drake.learning.tutoring.attention import (
    Attention,
    AttentionParams,
    HeadGeometry,
    eccentricity,
    gaze_point,
    in_view,
    look_at,
    rank_with_hysteresis,
    view_angles,
)
from lfd_drake.learning.tutoring.tutor_model import shoulders_from_head

DT = 1.0 / 30.0
GEOM = HeadGeometry(camera_position_W=[0.0, 0.0, 1.5], base_yaw=0.0)
FAR_TUTOR = np.array([2.0, 0.0, 1.64, 2.0, -0.2, 0.9, 2.0, 0.2, 0.9])  # hands at rest


def test_gaze_point_eq7_by_hand():
    p = [[1.0, 0.0, 0.8], [1.0, 0.4, 0.8], [0.0, 0.0, 0.0]]
    s, conf, w = [1.0, 0.5, 0.9], [0.9, 0.8, 0.1], [1.0, 2.0, 1.0]
    # Object 3 is below c_s = 0.2: left out. p_g = (1*1*p1 + 0.5*2*p2) / (1 + 1).
    np.testing.assert_allclose(gaze_point(p, s, conf, w, 0.2), [1.0, 0.2, 0.8])
    # The tutor's head with w_head = 2 (saliency 1).
    head = [2.0, 0.0, 1.6]
    np.testing.assert_allclose(gaze_point(p, s, conf, w, 0.2, head, 2.0),
                               np.add(np.add(p[0], p[1]), np.multiply(head, 2.0)) / 4.0)
    assert gaze_point(p, [0, 0, 0], conf, w, 0.2) is None


def test_field_of_view_border_weight_geometry():
    # Camera at (0, 0, 1.5) looking along +x level: a point at 35 deg azimuth is on the
    # 70 deg border (e = 1); with 0.5 rad tilt a point straight along the axis has e = 0.
    p = [1.0, math.tan(math.radians(35.0)), 1.5]
    az, el = view_angles(p, 0.0, 0.0, GEOM)
    assert az == pytest.approx(math.radians(35.0)) and el == pytest.approx(0.0)
    assert eccentricity(p, 0.0, 0.0, GEOM) == pytest.approx(1.0)
    axis = [math.cos(0.5), 0.0, 1.5 - math.sin(0.5)]
    assert eccentricity(axis, 0.0, 0.5, GEOM) == pytest.approx(0.0, abs=1e-12)
    assert in_view([1.0, 0.0, 1.0], 0.0, 0.5, GEOM)
    assert not in_view([-1.0, 0.0, 1.0], 0.0, 0.5, GEOM)
    # Elevation: 27.5 deg below the axis is the lower border.
    low = [1.0, 0.0, 1.5 - math.tan(math.radians(27.5))]
    assert eccentricity(low, 0.0, 0.0, GEOM) == pytest.approx(1.0)


def test_look_at_inverts_the_view_and_clips():
    pan, tilt = look_at([1.0, 0.5, 1.0], GEOM)
    az, el = view_angles([1.0, 0.5, 1.0], pan, tilt, GEOM)
    assert az == pytest.approx(0.0, abs=1e-12) and el == pytest.approx(0.0, abs=1e-12)
    pan, tilt = look_at([0.0, 0.0, 0.0], GEOM)   # straight down: tilt clipped to 0.85
    assert tilt == pytest.approx(0.85)
    pan, _ = look_at([-1.0, 0.01, 1.5], GEOM)
    assert pan == pytest.approx(1.3963)


def test_ranking_hysteresis():
    assert rank_with_hysteresis([0, 1, 2], [0.5, 0.55, 0.2], 0.1) == [0, 1, 2]
    assert rank_with_hysteresis([0, 1, 2], [0.5, 0.65, 0.2], 0.1) == [1, 0, 2]
    assert rank_with_hysteresis([0, 1, 2], [0.1, 0.3, 0.9], 0.1) == [2, 1, 0]


def static_inputs():
    poses = np.array([1.0, -0.2, 0.8, 0.0, 1.0, 0.2, 0.8, 0.0, 1.1, 0.0, 0.8, 0.0])
    return poses, np.ones(3), FAR_TUTOR, np.zeros(6), np.array([0.0, 0.5])


def test_saliency_decays_exponentially():
    att = Attention(AttentionParams(decay_tau_s=3.0, head=GEOM))
    poses, conf, tutor, f, head = static_inputs()
    att.state[att._slices["saliency"]] = [0.9, 0.5, 0.0]
    for _ in range(30):
        s, _, _ = att.step(poses, conf, tutor, f, head)
    np.testing.assert_allclose(s, np.array([0.9, 0.5, 0.0]) * math.exp(-1.0 / 3.0))


def test_saliency_rise_by_hand_while_shaken():
    prm = AttentionParams(motion_gain=10.0, motion_speed_m_s=0.05, speed_cutoff_hz=3.0,
                          head=GEOM)
    att = Attention(prm)
    poses, conf, tutor, f, head = static_inputs()
    att.step(poses, conf, tutor, f, head)
    # Object 0 moves at 0.35 m/s along y; after the speed filter settles, r = 10 * 0.3.
    for k in range(1, 120):
        p = poses.copy()
        p[1] += 0.35 * k * DT
        s, _, _ = att.step(p, conf, tutor, f, head)
    speed = att.state[att._slices["speed"]][0]
    assert speed == pytest.approx(0.35, rel=1e-6)
    s_prev = s[0]
    p[1] += 0.35 * DT
    s, _, _ = att.step(p, conf, tutor, f, head)
    kept = s_prev * math.exp(-DT / prm.decay_tau_s)
    assert s[0] == pytest.approx(kept + (1 - kept) * (1 - math.exp(-3.0 * DT)))
    assert s[1] == 0.0


def test_pointing_raises_the_pointed_object_and_the_ranking_follows_within_1s():
    att = Attention(AttentionParams(head=GEOM))
    poses, conf, _, f, head = static_inputs()
    att.state[att._slices["saliency"]] = [0.8, 0.0, 0.0]
    # A 1.75 m tutor facing -x; the right arm extended from its shoulder (0.2266 m to the
    # tutor's right, +y, 0.205 m below the head centre) towards object 1 at (1, 0.2, 0.8).
    head_W = np.array([1.8, 0.0, 0.935 * 1.75])
    shoulder = head_W + [0.0, 0.1295 * 1.75, -(0.935 - 0.818) * 1.75]
    np.testing.assert_allclose(shoulders_from_head(head_W, 1.75, math.pi)[-1.0], shoulder,
                               atol=1e-12)
    d = np.array([1.0, 0.2, 0.8]) - shoulder
    tip = shoulder + d / np.linalg.norm(d) * 0.92 * 0.386 * 1.75
    tutor = np.concatenate([head_W, tip, [2.0, -0.2, 0.9]])
    assert att.pointed_at(tutor.tolist(), poses.reshape(3, 4)[:, :3].tolist()) == \
        [False, True, False]
    first = None
    for k in range(30):
        s, r, _ = att.step(poses, conf, tutor, f, head)
        if first is None and r[0] == 1:
            first = k
    assert first is not None and first * DT < 1.0
    assert att.pointed(att.state).tolist() == [0.0, 1.0, 0.0]


def test_gaze_prefers_objects_near_the_border():
    att = Attention(AttentionParams(head=GEOM, border_gain=2.0))
    poses, conf, tutor, f, _ = static_inputs()
    att.state[att._slices["saliency"]] = [0.5, 0.5, 0.0]
    att.state[att._slices["saliency"]] *= math.exp(DT / 3.0)   # cancel one decay step
    _, _, g = att.step(poses, conf, tutor, f, np.array([-0.4, 0.5]))
    e = [eccentricity(poses[4 * i:4 * i + 3], -0.4, 0.5, GEOM) for i in range(2)]
    w = [1 + 2 * min(v, 2.0) ** 2 for v in e]
    expected = (w[0] * poses[0:3] + w[1] * poses[4:7]) / (w[0] + w[1])
    np.testing.assert_allclose(g, expected, rtol=1e-9)
    assert g[1] > 0.0   # looking right (pan -0.4), the object at y = +0.2 is nearer the border


def test_low_confidence_objects_are_left_out_and_nan_is_harmless():
    att = Attention(AttentionParams(head=GEOM))
    poses, _, tutor, f, head = static_inputs()
    att.state[att._slices["saliency"]] = [0.5, 0.5, 0.5]
    _, _, g = att.step(poses, np.array([0.1, 0.9, 0.1]), tutor, f, head)
    np.testing.assert_allclose(g, poses[4:7])
    bad = poses.copy()
    bad[4:8] = np.nan
    s, r, g2 = att.step(bad, np.ones(3), tutor * np.nan, f * np.nan, head * np.nan)
    assert np.isfinite(s).all() and np.isfinite(g2).all() and sorted(r) == [0, 1, 2]
    with pytest.raises(ValueError, match="head_pose"):
        att.step(poses, np.ones(3), tutor, f, np.zeros(3))
