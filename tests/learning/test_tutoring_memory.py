"""Persistent object memory (seed 003 §II-A): filtering, confidence decay, freezing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfd_drake.learning.tutoring.memory import MemoryParams, ObjectMemory

DT = 1.0 / 30.0


def frame(*poses):
    return np.concatenate([np.asarray(p, dtype=float) for p in poses])


NAN = [np.nan] * 4


def test_confidence_decays_with_time_since_last_observation():
    m = ObjectMemory(3)
    _, _, c = m.step(None)
    np.testing.assert_array_equal(c, [0, 0, 0])          # never seen
    _, _, c = m.step(frame([0.5, 0, 0.8, 0], [0.6, 0.1, 0.8, 0], NAN))
    np.testing.assert_array_equal(c, [1, 1, 0])
    for k in range(1, 31):
        p, _, c = m.step(frame([0.5, 0, 0.8, 0], NAN, NAN))
        assert c[1] == pytest.approx(math.exp(-k * DT / 1.0))
    assert c[0] == 1.0
    np.testing.assert_allclose(p[4:8], [0.6, 0.1, 0.8, 0])   # held where last seen


def test_median_rejects_a_single_outlier_and_lowpass_converges():
    m = ObjectMemory(1, MemoryParams(median_window=3))
    for _ in range(20):
        m.step([0.5, 0.0, 0.8, 0.0])
    p, _, _ = m.step([0.9, 0.0, 0.8, 0.0])          # one wild frame
    assert p[0] == pytest.approx(0.5, abs=1e-9)
    for _ in range(60):
        p, v, _ = m.step([0.6, 0.0, 0.8, 0.0])
    assert p[0] == pytest.approx(0.6, abs=1e-6) and abs(v[0]) < 1e-6


def test_velocity_of_a_constant_motion():
    m = ObjectMemory(1)
    for k in range(90):
        p, v, _ = m.step([0.2 * k * DT, 0.0, 0.8, 0.5 * k * DT])
    assert v[0] == pytest.approx(0.2, rel=1e-3)
    assert v[3] == pytest.approx(0.5, rel=1e-3)
    # The filters' lag: the estimate trails the truth by a few frames only.
    assert 0.0 < 0.2 * 89 * DT - p[0] < 0.2 * 0.12


def test_yaw_unwraps_across_pi():
    m = ObjectMemory(1, MemoryParams(median_window=1))
    for k in range(60):
        yaw = 3.0 + 0.05 * k
        p, v, _ = m.step([0.5, 0.0, 0.8, (yaw + math.pi) % (2 * math.pi) - math.pi])
    assert v[3] == pytest.approx(0.05 / DT, rel=1e-3)
    assert -math.pi < p[3] <= math.pi


def test_freeze_holds_pose_and_confidence():
    m = ObjectMemory(2)
    for _ in range(5):
        m.step(frame([0.5, 0, 0.8, 0], [0.6, 0, 0.8, 0]))
    for _ in range(6):
        m.step(frame(NAN, NAN))
    _, _, c_before = m.step(frame(NAN, NAN), freeze=[1, 0])
    for _ in range(30):
        p, v, c = m.step(frame([0.9, 0.9, 0.8, 1.0], NAN), freeze=[1, 0])
    np.testing.assert_allclose(p[:4], [0.5, 0, 0.8, 0])      # observation ignored
    assert c[0] == pytest.approx(c_before[0])                  # confidence held
    assert c[1] < c_before[1]                                  # the other keeps decaying
    np.testing.assert_array_equal(v[:4], 0.0)
    for _ in range(30):
        p, _, c = m.step(frame([0.9, 0.9, 0.8, 1.0], NAN), freeze=[0, 0])
    assert c[0] == 1.0 and p[0] == pytest.approx(0.9, abs=1e-3)   # unfrozen: follows


def test_bad_samples_are_rejected_and_flagged():
    m = ObjectMemory(1, MemoryParams(position_bound_m=5.0))
    m.step([0.5, 0, 0.8, 0])
    assert m.fault(m.state) == 0.0
    p, _, c = m.step([np.inf, 0, 0.8, 0])
    assert m.fault(m.state) == 1.0 and p[0] == pytest.approx(0.5, abs=1e-3)
    assert c[0] < 1.0
    m.step([50.0, 0, 0.8, 0])
    assert m.fault(m.state) == 1.0
    m.step([np.nan, 0, 0.8, 0])                 # a miss, not a fault
    assert m.fault(m.state) == 0.0
    m.step([0.5, 0, 0.8, 0])
    assert m.fault(m.state) == 0.0 and m.confidence(m.state)[0] == 1.0
    assert np.isfinite(m.state).all()


def test_velocity_is_held_briefly_then_zero():
    m = ObjectMemory(1, MemoryParams(velocity_hold_s=0.2))
    for k in range(30):
        m.step([0.3 * k * DT, 0, 0.8, 0])
    _, v, _ = m.step(None)
    assert v[0] > 0.25
    for _ in range(6):
        _, v, _ = m.step(None)
    assert v[0] == 0.0


def test_errors_name_the_argument():
    with pytest.raises(ValueError, match="objects must have 12"):
        ObjectMemory(3).step(np.zeros(8))
    with pytest.raises(ValueError, match="median_window"):
        ObjectMemory(1, MemoryParams(median_window=0))
    with pytest.raises(ValueError, match="cutoff"):
        ObjectMemory(1, MemoryParams(pose_cutoff_hz=20.0))


def test_reset_and_replay_are_identical():
    rng = np.random.default_rng(1)
    frames = rng.normal(size=(40, 8))
    frames[5:9, :4] = np.nan
    a, b = ObjectMemory(2), ObjectMemory(2)
    out_a = [a.step(f)[0] for f in frames]
    b.step(frames[0])
    b.reset()
    out_b = [b.step(f)[0] for f in frames]
    np.testing.assert_array_equal(out_a, out_b)
