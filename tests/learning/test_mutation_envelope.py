"""Tests of the observer core (lfd_drake.learning.gp.envelope) with hand-worked ticks,
pinning what mutation testing found unchecked: every parameter check and its message, the
state layout, the exact boundaries of the envelope, the release level, the absurd bound
and the hold, per-parameter widths, and the calibration rule's grid and rate boundary."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gp.envelope import (
    DEFAULT_AXES,
    GUIDANCE_AXES,
    Envelope,
    EnvelopeParams,
    _run_reaches,
    calibrate_k,
    count_detections,
)


# ------------------------------------------------------------ parameters
@pytest.mark.parametrize("kw, match", [
    ({"k": 0.0}, r"^k must be a finite number > 0, got 0.0$"),
    ({"k": np.inf}, r"^k must be a finite number > 0"),
    ({"k": np.nan}, r"^k must be a finite number > 0"),
    ({"default_max_abs": 0.0}, r"^default_max_abs must be a finite number > 0, got 0.0$"),
    ({"release_ratio": 0.0}, r"^release_ratio must be in \(0, 1\], got 0.0$"),
    ({"release_ratio": 1.01}, r"^release_ratio must be in \(0, 1\]"),
    ({"on_ticks": 0}, r"^on_ticks must be an integer >= 1, got 0$"),
    ({"off_ticks": True}, r"^off_ticks must be an integer >= 1, got True$"),
    ({"hold_ticks": 2.0}, r"^hold_ticks must be an integer >= 1, got 2.0$"),
    ({"axes": {"up": "com_z"}}, r"^unknown guidance axis 'up'; axes are \('longitudinal', "),
    ({"signs": {"up": 1.0}}, r"^unknown guidance axis 'up'"),
    ({"signs": {"lateral": 0.5}}, r"^signs\['lateral'\] must be \+1 or -1, got 0.5$"),
    ({"signs": {"lateral": 2.0}}, r"^signs\['lateral'\] must be \+1 or -1, got 2.0$"),
    ({"signs": {"vertical": -2}}, r"^signs\['vertical'\] must be \+1 or -1, got -2$"),
    ({"k_per_parameter": {"cop_x": 0.0}}, r"^the value for 'cop_x' must be finite and > 0, "
                                          r"got 0.0$"),
    ({"max_abs": {"com_y": np.inf}}, r"^the value for 'com_y' must be finite and > 0"),
])
def test_parameter_checks_and_messages(kw, match):
    with pytest.raises(ValueError, match=match):
        EnvelopeParams(**kw)


def test_parameter_boundaries_and_defaults():
    p = EnvelopeParams(release_ratio=1.0, on_ticks=1, off_ticks=1, hold_ticks=1,
                       signs={"longitudinal": -1, "lateral": 1, "vertical": -1.0})
    assert p.release_ratio == 1.0
    d = EnvelopeParams()
    assert (d.k, d.release_ratio, d.on_ticks, d.off_ticks, d.hold_ticks, d.default_max_abs) \
        == (3.0, 0.8, 3, 10, 10, 1e3)
    assert d.axes == DEFAULT_AXES and d.axes is not DEFAULT_AXES
    assert d.signs == {a: 1.0 for a in GUIDANCE_AXES}
    assert d.k_per_parameter == {} and d.max_abs == {}


def test_envelope_checks_and_messages():
    with pytest.raises(ValueError, match=r"^names must be distinct stability parameter names, "
                                         r"got \(\)$"):
        Envelope([])
    with pytest.raises(ValueError, match=r"^names must be distinct .* got \('a', 'a'\)$"):
        Envelope(["a", "a"])
    with pytest.raises(TypeError, match="^params must be EnvelopeParams, got dict$"):
        Envelope(["cop_x"], {"k": 3.0})
    with pytest.raises(ValueError, match=r"^'cg_x' \(in k_per_parameter/max_abs\) is not one "
                                         r"of \('cop_x',\)$"):
        Envelope(["cop_x"], EnvelopeParams(max_abs={"cg_x": 1.0}))
    assert Envelope(["cop_x"]).params == EnvelopeParams()
    assert Envelope(["cop_x", "com_y"]).names == ("cop_x", "com_y")


def test_state_layout_and_initial_state():
    env = Envelope(["cop_x", "com_y"])
    P = 2
    want = {}
    off = 0
    for attr, size in (("MEAN", P), ("STD", P), ("Z", P), ("DEV", P), ("EXCEED", P),
                       ("CLEAR", P), ("ACTIVE", P), ("BAD", P), ("GUIDANCE", 3),
                       ("DETECTED", 3), ("FAULT", 1)):
        want[attr] = slice(off, off + size)
        off += size
    assert {a: getattr(env, a) for a in want} == want
    assert env.state_size == 8 * P + 7 == off and env.n_parameters == P
    s = env.initial_state()
    assert s.shape == (23,) and s[env.STD].tolist() == [1.0, 1.0]
    assert s.sum() == 2.0
    # Axes: default map, parameters the model lacks are -1; signs default +1.
    assert env.axis_index == [0, 1, -1] and env.axis_sign == [1.0, 1.0, 1.0]


# ----------------------------------------------------------------- ticks
def one(k=2.0, **kw):
    return Envelope(["cop_x"], EnvelopeParams(k=k, **kw))


def test_exactly_on_the_envelope_is_inside_and_exactly_on_the_release_level_is_not_released():
    env = one(k=2.0, on_ticks=1, off_ticks=1, release_ratio=0.5)
    s = env.step(env.initial_state(), [2.0], [0.0], [1.0])  # |z| = k: not outside
    assert s[env.EXCEED][0] == 0 and s[env.ACTIVE][0] == 0 and s[env.CLEAR][0] == 0
    s = env.step(s, [2.5], [0.0], [1.0])
    assert s[env.ACTIVE][0] == 1 and s[env.EXCEED][0] == 1
    s = env.step(s, [1.0], [0.0], [1.0])  # |z| = release_ratio k: not below it
    assert s[env.ACTIVE][0] == 1 and s[env.CLEAR][0] == 0 and s[env.EXCEED][0] == 0
    s = env.step(s, [0.99], [0.0], [1.0])
    assert s[env.ACTIVE][0] == 0 and s[env.CLEAR][0] == 1


def test_counters_latch_and_guidance_by_hand():
    env = Envelope(["cop_x", "com_y", "com_z"],
                   EnvelopeParams(k=2.0, on_ticks=2, off_ticks=2, release_ratio=0.5,
                                  k_per_parameter={"com_y": 4.0},
                                  signs={"lateral": -1.0}))
    s = env.initial_state()
    mean, std = [0.1, 0.0, 0.0], [0.5, 1.0, 2.0]
    s = env.step(s, [1.6, -4.5, 0.0], mean, std)   # z = 3, -4.5, 0
    np.testing.assert_allclose(s[env.Z], [3.0, -4.5, 0.0], rtol=1e-14)
    np.testing.assert_allclose(s[env.DEV], [1.5, -4.5, 0.0], rtol=1e-14)
    np.testing.assert_allclose(s[env.MEAN], mean)
    np.testing.assert_allclose(s[env.STD], std)
    assert s[env.EXCEED].tolist() == [1, 1, 0] and s[env.CLEAR].tolist() == [0, 0, 1]
    assert s[env.ACTIVE].tolist() == [0, 0, 0] and s[env.DETECTED].tolist() == [0, 0, 0]
    s = env.step(s, [1.6, -4.5, 0.0], mean, std)
    assert s[env.EXCEED].tolist() == [2, 2, 0] and s[env.ACTIVE].tolist() == [1, 1, 0]
    # Guidance: sign(d) max(|d| - k_i sigma, 0) times the axis sign.
    np.testing.assert_allclose(s[env.GUIDANCE], [1.5 - 2.0 * 0.5, -1.0 * -(4.5 - 4.0), 0.0],
                               rtol=1e-13)
    assert s[env.DETECTED].tolist() == [1, 1, 0] and s[env.FAULT][0] == 0
    # Inside the release level once: still active (off_ticks = 2), guidance 0 inside k.
    s = env.step(s, [0.2, -1.0, 0.0], mean, std)
    assert s[env.ACTIVE].tolist() == [1, 1, 0] and s[env.CLEAR].tolist() == [1, 1, 3]
    assert s[env.GUIDANCE].tolist() == [0.0, 0.0, 0.0]
    assert s[env.DETECTED].tolist() == [1, 1, 0]
    s = env.step(s, [0.2, -1.0, 0.0], mean, std)
    assert s[env.ACTIVE].tolist() == [0, 0, 0] and s[env.DETECTED].tolist() == [0, 0, 0]


def test_absurd_bound_hold_and_prediction_faults():
    env = Envelope(["cop_x", "com_y"], EnvelopeParams(k=1.0, on_ticks=1, hold_ticks=2,
                                                      max_abs={"cop_x": 5.0}))
    s = env.step(env.initial_state(), [5.0, 1000.0], [0.0, 0.0], [1.0, 1.0])  # on the bounds
    assert s[env.FAULT][0] == 0 and s[env.ACTIVE].tolist() == [1, 1]
    s = env.step(s, [5.001, 1000.5], [0.1, 0.2], [2.0, 3.0])  # beyond: bad, prediction kept
    assert s[env.FAULT][0] == 1 and s[env.BAD].tolist() == [1, 1]
    np.testing.assert_allclose(s[env.MEAN], [0.1, 0.2])
    np.testing.assert_allclose(s[env.STD], [2.0, 3.0])
    np.testing.assert_allclose(s[env.Z], [5.0, 1000.0])  # held
    assert s[env.ACTIVE].tolist() == [1, 1]
    s = env.step(s, [np.nan, np.nan], [0.0, 0.0], [1.0, 1.0])
    assert s[env.BAD].tolist() == [2, 2] and s[env.ACTIVE].tolist() == [1, 1]  # = hold_ticks
    s = env.step(s, [np.nan, np.nan], [0.0, 0.0], [1.0, 1.0])
    assert s[env.BAD].tolist() == [3, 3] and s[env.ACTIVE].tolist() == [0, 0]  # > hold_ticks
    assert s[env.EXCEED].tolist() == [0, 0] and s[env.CLEAR].tolist() == [0, 0]
    # The hold clears the release counters of every parameter.
    u = env.step(env.initial_state(), [3.0, 3.0], [0.0, 0.0], [1.0, 1.0])
    u = env.step(u, [0.1, 0.1], [0.0, 0.0], [1.0, 1.0])
    assert u[env.CLEAR].tolist() == [1, 1] and u[env.ACTIVE].tolist() == [1, 1]
    for _ in range(3):
        u = env.step(u, [np.nan, np.nan], [0.0, 0.0], [1.0, 1.0])
    assert u[env.CLEAR].tolist() == [0, 0] and u[env.EXCEED].tolist() == [0, 0]
    # A zero or non-finite predicted std is a bad prediction: nothing of it is stored.
    for mu, sd in ((0.0, 0.0), (np.inf, 1.0), (0.0, np.nan)):
        t = env.step(env.initial_state(), [0.5, 0.5], [mu, 0.0], [sd, 1.0])
        assert t[env.FAULT][0] == 1 and t[env.BAD].tolist() == [1, 0]
        assert t[env.MEAN][0] == 0.0 and t[env.STD][0] == 1.0
    # A good sample after bad ones resumes and clears the counter.
    s = env.step(s, [3.0, 0.0], [0.0, 0.0], [1.0, 1.0])
    assert s[env.BAD].tolist() == [0, 0] and s[env.FAULT][0] == 0
    assert s[env.ACTIVE].tolist() == [1, 0]


def test_run_continues_from_a_given_state_and_needs_equal_lengths():
    env = one(k=1.0, on_ticks=2)
    Y, M, S = np.full((3, 1), 2.0), np.zeros((3, 1)), np.ones((3, 1))
    full = env.run(Y, M, S)
    assert full.shape == (3, env.state_size)
    part = env.run(Y[1:], M[1:], S[1:], state=full[0])
    np.testing.assert_array_equal(part, full[1:])
    assert full[1, env.ACTIVE][0] == 1 and part[0, env.ACTIVE][0] == 1
    with pytest.raises(ValueError):
        env.run(Y, M[:2], S)


# ------------------------------------------------------------- detections
def test_run_reaches_by_hand():
    f = np.array([True, True, False, True, True, True, False])
    assert _run_reaches(f, 2).tolist() == [1, 4]
    assert _run_reaches(f, 3).tolist() == [5]
    assert _run_reaches(f, 1).tolist() == [0, 3]
    assert _run_reaches(np.zeros(3, bool), 1).tolist() == []


def test_count_detections_defaults_boundaries_and_nan():
    # Defaults on 3, off 10, release 0.8: a second burst after only 9 quiet ticks is the
    # same detection; after 10 quiet ticks, a new one.
    burst = [4.0] * 3
    z9 = np.array(burst + [0.0] * 9 + burst)
    z10 = np.array(burst + [0.0] * 10 + burst)
    assert count_detections(z9, 3.0).tolist() == [1]
    assert count_detections(z10, 3.0).tolist() == [2]
    assert count_detections(z10, [3.0]).dtype.kind == "i"
    # |z| equal to k is not outside; equal to the release level is not inside.
    assert count_detections(np.array([3.0] * 5), [3.0]).tolist() == [0]
    z = np.array([5.0] * 3 + [2.0] * 10 + [5.0] * 3)
    assert count_detections(z, [4.0], release_ratio=0.5).tolist() == [1]
    assert count_detections(z, [4.0], release_ratio=0.51).tolist() == [2]
    # Negative deviations count by magnitude; NaN samples are skipped.
    assert count_detections(-z10, [3.0]).tolist() == [2]
    gap = np.concatenate([z10[:2], [np.nan], z10[2:]])
    assert count_detections(gap, [3.0]).tolist() == [2]
    assert count_detections(z10, [3.0], on_ticks=4).tolist() == [0]
    assert count_detections(z10, [3.0], off_ticks=11).tolist() == [1]
    # An onset on the very first samples counts.
    assert count_detections(np.array([5.0, 0.0, 0.0]), [3.0], on_ticks=1).tolist() == [1]
    assert count_detections(np.array([5.0, 5.0, 0.0]), [3.0], on_ticks=2).tolist() == [1]


# ------------------------------------------------------------- calibration
def one_burst_minute():
    z = np.zeros(60)
    z[20:23] = 2.0  # one detection for any k < 2 (on_ticks 3), none for k >= 2
    return z


def test_calibrate_k_rate_boundary_grid_and_columns():
    z = one_burst_minute()
    k = calibrate_k(z, 1.0, 0.5)  # one alarm per minute is too many: k reaches 2
    assert type(k) is float
    assert k == pytest.approx(2.0, abs=1e-9) and count_detections(z, [k])[0] == 0
    assert calibrate_k(z, 1.0, 1.0) == 1.0  # exactly the target rate is allowed: k_min
    assert calibrate_k(z, 2.0, 1.5) == pytest.approx(2.0, abs=1e-9)  # 60 ticks at 2 Hz...
    assert calibrate_k(z, 0.5, 0.5) == 1.0  # ... are half a minute, at 0.5 Hz 2 minutes
    assert calibrate_k(z, 1.0, 0.5, k_min=1.5) == pytest.approx(2.0, abs=1e-9)
    assert calibrate_k(z, 1.0, 0.5, k_min=2.5) == 2.5  # all of z inside: k_min
    assert calibrate_k(z, 1.0, 0.5, step=0.3) == pytest.approx(2.2, abs=1e-9)
    # Columns: the target rate is split between them.
    zz = np.column_stack([z, 1.5 * z])
    np.testing.assert_allclose(calibrate_k(zz, 1.0, 2.0), [1.0, 1.0])
    np.testing.assert_allclose(calibrate_k(zz, 1.0, 1.0), [2.0, 3.0], atol=1e-9)
    # NaN samples are not time.
    zn = np.concatenate([z, np.full(60, np.nan)])
    assert calibrate_k(zn, 1.0, 0.5) == pytest.approx(2.0, abs=1e-9)
    # The latch settings come from params, for one column and for several.
    assert calibrate_k(z, 1.0, 0.5, EnvelopeParams(on_ticks=4)) == 1.0
    np.testing.assert_array_equal(calibrate_k(zz, 1.0, 1.0, EnvelopeParams(on_ticks=4)),
                                  [1.0, 1.0])
    np.testing.assert_allclose(calibrate_k(zz, 1.0, 1.0, step=0.3), [2.2, 3.1], atol=1e-9)
    two = np.zeros(60)
    two[10:13] = two[18:21] = 2.0  # two bursts 5 ticks apart
    assert calibrate_k(two, 1.0, 1.0) == 1.0  # off_ticks 10: one detection
    assert calibrate_k(two, 1.0, 1.0, EnvelopeParams(off_ticks=2)) == pytest.approx(2.0,
                                                                                  abs=1e-9)
    assert calibrate_k(two, 1.0, 1.0, EnvelopeParams(release_ratio=0.1, off_ticks=5)) == \
        pytest.approx(2.0, abs=1e-9)
    half = np.zeros(60)
    half[10:13] = half[25:28] = 2.0
    half[13:25] = 1.0  # between the bursts: inside the release level only for 0.8 k > 1
    assert calibrate_k(half, 1.0, 1.5, EnvelopeParams(off_ticks=5)) == pytest.approx(2.0,
                                                                                   abs=1e-9)
    assert calibrate_k(half, 1.0, 1.5, EnvelopeParams(off_ticks=5, release_ratio=0.4)) == 1.0


def test_calibrate_k_messages():
    with pytest.raises(ValueError, match=r"^rate_hz must be > 0 and false_alarms_per_min >= 0, "
                                         r"got 0.0, 1.0$"):
        calibrate_k(np.zeros(10), 0.0, 1.0)
    with pytest.raises(ValueError, match=r"^rate_hz must be > 0 and false_alarms_per_min >= 0, "
                                         r"got 1.0, -0.1$"):
        calibrate_k(np.zeros(10), 1.0, -0.1)
    assert calibrate_k(np.zeros(10), 1.0, 0.0) == 1.0
    with pytest.raises(ValueError, match="^z holds no finite samples$"):
        calibrate_k(np.full(5, np.nan), 1.0, 1.0)
