"""The tutor behaviour model (lfd_drake.partners.tutor): plans, ground truth, variability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_drake.partners.tutor import (
    GRASP_POINTS,
    POSTURES,
    TABLE_TOP_Z,
    Placement,
    TutorParams,
    arm_geometry,
    plan_demonstration,
    sample_placement,
    sample_program,
)
from lfd_drake.seeds import rng


def _plan(seed=0, program=None, params=None, stick=False):
    g = rng(seed, "tutor")
    params = params or TutorParams.sample(g)
    placement = sample_placement(g, stick_active=stick)
    program = program or sample_program(g, stick=stick)
    return plan_demonstration(params, placement, program, g)


def test_same_generator_same_script_and_variability_between_demonstrations():
    a, b = _plan(3), _plan(3)
    assert a.events == b.events and a.duration_s == b.duration_s
    t = np.linspace(0, a.duration_s, 50)
    pa = np.array([a.palm_target("right", x)[0] for x in t])
    pb = np.array([b.palm_target("right", x)[0] for x in t])
    assert np.array_equal(pa, pb)
    # Same tutor, same placement, another demonstration: other timing (inter-trial variance).
    params = TutorParams(height_m=1.7)
    place = Placement()
    prog = [("stack", "red_block:green_block")]
    s1 = plan_demonstration(params, place, prog, rng(1, "d"))
    s2 = plan_demonstration(params, place, prog, rng(2, "d"))
    assert abs(s1.carries[0][1] - s2.carries[0][1]) > 0.01


def test_stack_ground_truth_and_palm_path():
    params = TutorParams(height_m=1.75, tremor_m=0.0)
    place = Placement()
    s = plan_demonstration(params, place, [("stack", "red_block:green_block")], rng(0, "t"))
    names = [e["event"] for e in s.events]
    assert names == ["grasp", "motion_start", "motion_end", "release"]
    assert [e["t"] for e in s.events] == sorted(e["t"] for e in s.events)
    (t0, t1, obj, hand, kind), = s.carries
    assert (obj, kind) == ("red_block", "stack") and t0 < t1
    # Red is at y = +0.14 (the tutor's right side, facing -x), green at -0.10: their
    # midpoint is on the right, so "nearest" picks the right hand.
    assert hand == "right"
    g0, g1, h, o, k = s.grasps[0]
    assert (h, o, k) == ("right", "red_block", 0) and g0 < t0 < t1 == g1
    # At the grasp the palm is on the block's grasp point; at the motion's end it is above
    # the green block by one block (plus 2 mm) and the grasp offset.
    red, green = place.pose_xyzyaw("red_block"), place.pose_xyzyaw("green_block")
    p_grasp, v_grasp = s.palm_target("right", g0 + 0.05)
    assert np.allclose(p_grasp, red[:3] + GRASP_POINTS["red_block"][0], atol=1e-9)
    assert np.allclose(v_grasp, 0.0)
    motion_end = next(e["t"] for e in s.events if e["event"] == "motion_end")
    p_end, _ = s.palm_target("right", motion_end)
    assert np.allclose(p_end, green[:3] + [0, 0, 0.052] + np.asarray(GRASP_POINTS["red_block"][0]))
    # The path bumps above the straight line by path_height_m (scaled per demonstration).
    zs = [s.palm_target("right", x)[0][2] for x in np.linspace(t0, motion_end, 200)]
    assert max(zs) > p_end[2] + 0.5 * params.path_height_m
    # The other hand rests.
    assert np.allclose(s.palm_target("left", 0.5 * (t0 + t1))[0], s.rest["left"])


def test_palm_velocity_is_the_derivative_of_the_position():
    s = _plan(5)
    for hand in ("right", "left"):
        for t in np.linspace(0.2, s.duration_s - 0.2, 40):
            h = 1e-5
            fd = (s.palm_target(hand, t + h)[0] - s.palm_target(hand, t - h)[0]) / (2 * h)
            assert np.allclose(s.palm_target(hand, t)[1], fd, atol=2e-3)


def test_postures_raise_the_hands_above_the_head():
    params = TutorParams(height_m=1.6, tremor_m=0.0)
    for label in ("right_up", "left_up", "both_up"):
        s = plan_demonstration(params, Placement(), [(label, "")], rng(0, label))
        (t0, t1, got), = s.postures
        assert got == label and t1 > t0 + 0.9
        head = arm_geometry(params.height_m)["head"]
        mid = 0.5 * (t0 + t1)
        for hand in ("right", "left"):
            up = s.palm_target(hand, mid)[0][2] > head[2]
            assert up == (label in (f"{hand}_up", "both_up"))
        assert s.posture_at(mid) == POSTURES.index(label) and s.posture_at(t1 + 0.01) == 0


def test_stick_is_grasped_at_an_end_and_turned():
    s = _plan(2, program=[("stick", "stick")], stick=True)
    (t0, t1, obj, hand, kind), = s.carries
    assert (obj, kind) == ("stick", "stick")
    _, _, h, o, k = s.grasps[0]
    assert o == "stick" and k in (0, 1) and h == hand
    (tt, T, o2, y0, y1), = s.turns
    assert o2 == "stick" and 0.7 < abs(y1 - y0) < 2.0 and tt == t0
    yaw_mid, rate_mid = s.object_yaw_target("stick", tt + T / 2, 0.0)
    assert math.isclose(yaw_mid, 0.5 * (y0 + y1), abs_tol=1e-9) and abs(rate_mid) > 0.5
    # The hand's path is short compared with the stick's centre's (radius 0.17 m arc).
    move = np.linalg.norm(s.palm_target(hand, t1)[0] - s.palm_target(hand, t0)[0])
    assert move < 0.17 * abs(y1 - y0)


def test_highlights_are_logged():
    for action in ("point", "shake"):
        s = plan_demonstration(TutorParams(), Placement(), [(action, "green_block")],
                               rng(0, action))
        (t0, t1, obj, kind), = s.highlights
        assert (obj, kind) == ("green_block", action) and t1 > t0
        assert ("highlight_start" in [e["event"] for e in s.events])
        # Pointing never touches (no grasp; the palm stops 0.10 m short of the object);
        # shaking does, and it moves the object.
        assert bool(s.grasps) == (action == "shake")
        assert bool(s.carries) == (action == "shake")
        if action == "point":
            obj_p = Placement().pose_xyzyaw("green_block")[:3]
            gap = min(np.linalg.norm(s.palm_target(h, t)[0] - obj_p)
                      for h in ("right", "left") for t in np.linspace(0, s.duration_s, 200))
            assert gap >= 0.09  # tremor and the slight drift of the held pose


def test_placement_and_tutor_sampling_ranges():
    for seed in range(20):
        g = rng(seed, "p")
        pl = sample_placement(g)
        a, b = (np.array(pl.poses[n][:2]) for n in ("red_block", "green_block"))
        assert np.linalg.norm(a - b) >= 0.12 and max(abs(a[1]), abs(b[1])) <= 0.16
        assert pl.pose_xyzyaw("red_block")[2] == pytest.approx(TABLE_TOP_Z + 0.025)
        p = TutorParams.sample(g)
        assert 1.55 <= p.height_m <= 1.85 and p.hand in ("nearest", "right", "left")


def test_every_planned_palm_target_is_within_reach_and_grasps_touch():
    for seed in range(40):
        g = rng(seed, "reach")
        params = TutorParams.sample(g)
        stick = seed % 3 == 0
        place = sample_placement(g, stick_active=stick)
        s = plan_demonstration(params, place, sample_program(g, stick=stick), g)
        geo = arm_geometry(params.height_m, s.base_xy)
        for hand in ("right", "left"):
            for t in np.linspace(0, s.duration_s, 100):
                d = np.linalg.norm(s.palm_target(hand, t)[0] - geo["shoulder"][hand])
                assert d <= geo["reach"] + 0.01
        # The first grasp of each object: the palm target is on the grasp point (nothing
        # was clamped), within the touch tolerance of the grasp.
        seen = set()
        for g0, _, hand, obj, k in s.grasps:
            if obj in seen:
                continue
            seen.add(obj)
            x, y, z, yaw = place.pose_xyzyaw(obj)
            c, sn = math.cos(yaw), math.sin(yaw)
            gx, gy, gz = GRASP_POINTS[obj][k]
            point = np.array([x + c * gx - sn * gy, y + sn * gx + c * gy, z + gz])
            assert np.linalg.norm(s.palm_target(hand, g0 + 0.06)[0] - point) < 0.01


def test_bad_arguments():
    with pytest.raises(ValueError, match="height_m"):
        TutorParams(height_m=2.5)
    with pytest.raises(ValueError, match="hand"):
        TutorParams(hand="both")
    with pytest.raises(ValueError, match="unknown action"):
        plan_demonstration(TutorParams(), Placement(), [("dance", "")], rng(0, "x"))
    with pytest.raises(ValueError, match="stack needs"):
        plan_demonstration(TutorParams(), Placement(), [("stack", "red_block")], rng(0, "x"))
    with pytest.raises(TypeError, match="rng"):
        plan_demonstration(TutorParams(), Placement(), [], 0)
