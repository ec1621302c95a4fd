"""The kinematic tutor model (seed 003 §III-A): the human model's arm chain, IK with joint
and joint-speed limits, interpolation through occlusion, grasp-axis alignment."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from lfd_drake.learning.tutoring.tutor_model import (
    ARM_JOINTS,
    HEAD_CENTRE_RATIO,
    TutorModel,
    TutorModelParams,
    arm_fk,
    hold_last_valid,
)
from lfd_drake.partners.trajectories import min_jerk
from lfd_drake.paths import models_dir

H = 1.75
DT = 1.0 / 30.0
HEAD = np.array([0.0, 0.0, HEAD_CENTRE_RATIO * H])


def test_joint_table_matches_the_model_file():
    root = ET.parse(models_dir() / "human" / "human.sdf").getroot()
    joints = {j.get("name"): j for j in root.iter("joint")}
    for side, s in (("left", 1.0), ("right", -1.0)):
        for name, axis, lo, hi, speed in ARM_JOINTS:
            j = joints[f"{side}_{name}"]
            xyz = [float(v) for v in j.find("axis/xyz").text.split()]
            expected = list(axis)
            if s < 0:
                expected[0], expected[2] = -expected[0], -expected[2]
            np.testing.assert_allclose(xyz, expected, err_msg=f"{side}_{name}")
            assert float(j.find("axis/limit/lower").text) == lo
            assert float(j.find("axis/limit/upper").text) == hi
            assert float(j.find("axis/limit/velocity").text) == speed


def test_fk_by_hand():
    m = TutorModel(TutorModelParams(tutor_yaw=0.0, height_m=H))
    sh = m.shoulders(HEAD, H)
    np.testing.assert_allclose(sh[1.0], [0.0, 0.1295 * H, 0.818 * H])
    p, R, _, _ = arm_fk(np.zeros(6), 1.0, H, sh[1.0], np.eye(3))
    np.testing.assert_allclose(p, [0.0, 0.1295 * H, 0.432 * H])   # hanging: 0.432 H
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)
    arm = (0.186 + 0.146 + 0.054) * H
    p, _, _, _ = arm_fk([math.pi / 2, 0, 0, 0, 0, 0], 1.0, H, sh[1.0], np.eye(3))
    np.testing.assert_allclose(p - sh[1.0], [arm, 0, 0], atol=1e-12)     # flexed forward
    p, _, _, _ = arm_fk([0, math.pi / 2, 0, 0, 0, 0], -1.0, H, sh[-1.0], np.eye(3))
    np.testing.assert_allclose(p - sh[-1.0], [0, -arm, 0], atol=1e-12)   # right arm sideways
    # Elbow at 90 deg with the upper arm down: the forearm and hand point forward.
    p, _, _, _ = arm_fk([0, 0, 0, math.pi / 2, 0, 0], 1.0, H, sh[1.0], np.eye(3))
    np.testing.assert_allclose(p - sh[1.0], [(0.146 + 0.054) * H, 0, -0.186 * H],
                               atol=1e-12)


def test_jacobian_matches_finite_differences():
    q = np.array([0.4, 0.3, -0.2, 1.0, 0.3, -0.1])
    p, _, _, J = arm_fk(q, -1.0, H, [0.1, -0.2, 1.4], np.eye(3))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = 1e-6
        p2, _, _, _ = arm_fk(q + dq, -1.0, H, [0.1, -0.2, 1.4], np.eye(3))
        np.testing.assert_allclose((p2 - p) / 1e-6, J[:, i], atol=1e-5)


def test_tracks_a_reachable_hand_and_estimates_the_height():
    m = TutorModel(TutorModelParams(tutor_yaw=0.0))
    target = np.array([0.35, -0.2, 1.0])
    for _ in range(60):
        out = m.step(np.concatenate([HEAD, target, [0.1, 0.3, 0.9]]))
    assert np.linalg.norm(out[3:6] - target) < 0.01
    assert m.height(m.state) == pytest.approx(H)
    np.testing.assert_allclose(out[:3], HEAD)


def test_joint_speed_limits_bound_a_jump():
    m = TutorModel(TutorModelParams(tutor_yaw=0.0, height_m=H, task_gain=1.0))
    a, b = np.array([0.3, -0.25, 0.95]), np.array([0.3, -0.25, 1.35])
    for _ in range(60):
        m.step(np.concatenate([HEAD, a, [0.1, 0.3, 0.9]]))
    q0 = m.view(m.state, "q").copy()
    m.step(np.concatenate([HEAD, b, [0.1, 0.3, 0.9]]))
    dq = np.abs(m.view(m.state, "q") - q0)
    limits = np.tile([j[4] for j in ARM_JOINTS], 2) * DT
    assert np.all(dq <= limits + 1e-12)
    assert np.any(dq > 0.999 * limits)            # the jump saturates at least one joint


def _occluded_run(filtered: bool, noise=0.0, seed=0):
    """A reach 0.3 m forward in 1 s, occluded from 0.3 s to 0.7 s."""
    t = np.arange(0.0, 1.5, DT)
    start, goal = np.array([0.25, -0.22, 0.95]), np.array([0.5, -0.12, 1.05])
    truth, _ = min_jerk(t[:, None], 0.2, 1.0, start, goal)
    rng = np.random.default_rng(seed)
    tracked = truth + noise * rng.standard_normal(truth.shape)
    occluded = (t > 0.5) & (t < 0.9)
    tracked[occluded] = np.nan
    if not filtered:
        est = hold_last_valid(tracked)
    else:
        m = TutorModel(TutorModelParams(tutor_yaw=0.0))
        for _ in range(30):
            m.step(np.concatenate([HEAD, start, [0.1, 0.3, 0.9]]))
        est = np.array([m.step(np.concatenate([HEAD, x, [0.1, 0.3, 0.9]]))[3:6]
                        for x in tracked])
    err = np.linalg.norm(est - truth, axis=1)
    return err[occluded].mean()


def test_occlusion_error_is_smaller_with_the_model():
    raw, model = _occluded_run(False), _occluded_run(True)
    assert model < 0.75 * raw, (raw, model)   # measured: 0.067 m vs 0.097 m


def test_grasp_axis_aligns_with_a_near_objects_major_axis():
    m = TutorModel(TutorModelParams(tutor_yaw=0.0, height_m=H))
    stick_yaw = 0.7
    hand = np.array([0.4, -0.2, 0.84])
    objects = np.array([2, 2, 0.8, 0, 2, 3, 0.8, 0, 0.4, -0.2, 0.8, stick_yaw])
    for _ in range(90):
        m.step(np.concatenate([HEAD, hand, [0.1, 0.3, 0.9]]), objects)
    a = m.grasp_axes(m.state)[:3]
    major = np.array([math.cos(stick_yaw), math.sin(stick_yaw), 0.0])
    assert abs(a @ major) > 0.9
    far = TutorModel(TutorModelParams(tutor_yaw=0.0, height_m=H))
    objects_far = objects.copy()
    objects_far[8:10] = [3.0, 3.0]
    for _ in range(90):
        far.step(np.concatenate([HEAD, hand, [0.1, 0.3, 0.9]]), objects_far)
    assert abs(far.grasp_axes(far.state)[:3] @ major) < abs(a @ major) - 0.05


def test_bad_samples_interpolate_and_flag():
    m = TutorModel(TutorModelParams(tutor_yaw=0.0))
    y = np.concatenate([HEAD, [0.35, -0.2, 1.0], [0.1, 0.3, 0.9]])
    for _ in range(20):
        m.step(y)
    assert m.fault(m.state) == 0.0
    bad = y.copy()
    bad[3:6] = [50.0, 0.0, 0.0]
    out = m.step(bad)
    assert m.fault(m.state) == 1.0 and np.isfinite(out).all()
    out = m.step(None)
    assert np.isfinite(out).all() and m.fault(m.state) == 0.0
    with pytest.raises(ValueError, match="9 entries"):
        m.step(np.zeros(6))
    with pytest.raises(ValueError, match="height_m"):
        TutorModel(TutorModelParams(height_m=3.0))
