"""Tests of the PD adaptation law (lfd_drake.learning.gp.adaptation) with hand-worked ticks,
pinning what mutation testing found unchecked: the derivative terms of every axis, each
limit at its exact value, the leak, the hysteresis boundaries, bad inputs, the parameter
checks and their messages."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gp.adaptation import (
    LAW_STATE_NAMES,
    AdaptationLaw,
    AdaptationParams,
)

FREE = dict(dt=0.1, kp_longitudinal=2.0, kd_longitudinal=0.5, kp_lateral=3.0, kd_lateral=0.2,
            kp_vertical=4.0, kd_vertical=0.1, max_forward=1.0, max_backward=1.0,
            max_lateral=1.0, max_accel=10.0, max_lateral_accel=10.0, max_stand_rate=10.0,
            engage=0.01, release=0.005)
NOM = np.array([0.1, 0.05, 0.3, 0.2])


def test_two_ticks_by_hand_with_every_derivative_term():
    law = AdaptationLaw(AdaptationParams(**FREE))
    g = [0.02, -0.03, 0.05]
    s = law.step(law.initial_state(), g, NOM)
    # e = g, de = g / dt; longitudinal rate 2*0.02 + 0.5*0.2 = 0.14 -> offset 0.014;
    # lateral 3*(-0.03) + 0.2*(-0.3) = -0.15; vertical 4*0.05 + 0.1*0.5 = 0.25 -> 0.2 + 0.025.
    np.testing.assert_allclose(s[:3], [0.014, -0.15, 0.225], rtol=1e-12)
    np.testing.assert_allclose(s[3:6], g)
    np.testing.assert_array_equal(s[6:9], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(s[9:13], NOM)
    np.testing.assert_allclose(law.behaviour(s, NOM), [0.114, -0.1, 0.3, 0.225], rtol=1e-12)
    s = law.step(s, g, NOM)  # de = 0 now
    np.testing.assert_allclose(s[:3], [0.018, -0.09, 0.245], rtol=1e-12)
    np.testing.assert_allclose(law.behaviour(s, NOM), [0.118, -0.04, 0.3, 0.245], rtol=1e-12)


def test_limits_at_their_values():
    p = dict(FREE, kp_longitudinal=1e3, kp_lateral=1e3, kp_vertical=1e3, max_accel=0.5,
             max_lateral_accel=0.3, max_stand_rate=2.0, max_forward=0.17, max_backward=0.07,
             max_lateral=0.2)
    law = AdaptationLaw(AdaptationParams(**p))
    s = law.step(law.initial_state(), [0.02, 0.02, 0.02], NOM)
    np.testing.assert_allclose(s[:3], [0.05, 0.03, 0.4], rtol=1e-12)  # rate limits x dt
    s = law.step(law.initial_state(), [-0.02, -0.02, -0.02], NOM)
    np.testing.assert_allclose(s[:3], [-0.05, -0.03, 0.0], atol=1e-15)  # no crouch
    for _ in range(10):
        s = law.step(s, [0.02, 0.02, 0.02], NOM)
    b = law.behaviour(s, NOM)
    np.testing.assert_allclose(b, [0.17, 0.2, 0.3, 1.0], rtol=1e-12)
    np.testing.assert_allclose(s[:2], [0.17 - 0.1, 0.2 - 0.05], rtol=1e-12)  # no wind-up
    for _ in range(20):
        s = law.step(s, [-0.02, -0.02, 0.0], NOM)
    np.testing.assert_allclose(law.behaviour(s, NOM)[:2], [-0.07, -0.2], rtol=1e-12)
    assert s[2] == 1.0


def test_stand_progress_starts_from_the_nominal_and_behaviour_clips():
    law = AdaptationLaw(AdaptationParams(**FREE))
    s = law.step(law.initial_state(), [0.0, 0.0, 0.02], np.array([0.0, 0.0, 0.0, 0.5]))
    assert s[2] == pytest.approx(0.5 + (4.0 * 0.02 + 0.1 * 0.2) * 0.1, rel=1e-12)
    s = law.step(law.initial_state(), [0.0, 0.0, 0.0], np.array([0.0, 0.0, 0.0, 0.5]))
    assert s[2] == 0.0  # no lift: the progress is not moved to the nominal
    assert law.behaviour(s, np.array([0.0, 0.0, 0.0, 0.5]))[3] == 0.5
    t = law.initial_state()
    t[2] = 1.7  # a state from elsewhere: the behaviour is clipped
    t[0], t[1] = 5.0, -5.0
    np.testing.assert_allclose(law.behaviour(t, np.array([0.0, 0.0, 0.2, 1.5])),
                               [1.0, -1.0, 0.2, 1.0])


@pytest.mark.parametrize("leak, factor", [(0.5, 0.8), (0.05, 0.0)])
def test_forward_leak(leak, factor):
    law = AdaptationLaw(AdaptationParams(**dict(FREE, forward_leak_s=leak)))
    s = law.step(law.initial_state(), [0.02, 0.0, 0.0], NOM)
    assert s[0] == pytest.approx(0.014 * factor, rel=1e-12, abs=1e-18)


def test_hysteresis_boundaries_and_bad_inputs():
    law = AdaptationLaw(AdaptationParams(**FREE))
    s = law.step(law.initial_state(), [0.01, -0.01, 0.01], NOM)  # |g| = engage: not above
    np.testing.assert_array_equal(s[6:9], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(s[:3], [0.0, 0.0, 0.0])
    s = law.step(s, [0.011, 0.011, 0.011], NOM)
    np.testing.assert_array_equal(s[6:9], [1.0, 1.0, 1.0])
    s = law.step(s, [0.005, -0.005, 0.005], NOM)  # |g| = release: still engaged
    np.testing.assert_array_equal(s[6:9], [1.0, 1.0, 1.0])
    np.testing.assert_allclose(s[3:6], [0.005, -0.005, 0.005])
    s = law.step(s, [np.nan, np.inf, 0.0049], NOM)  # bad guidance is 0: released
    np.testing.assert_array_equal(s[6:9], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(s[3:6], [0.0, 0.0, 0.0])
    # A non-finite nominal entry is the last finite one.
    bad = np.array([np.nan, 0.05, np.inf, 0.2])
    t = law.step(s, [0.0, 0.0, 0.0], bad)
    np.testing.assert_array_equal(t[9:13], NOM)
    np.testing.assert_allclose(law.behaviour(t, bad), law.behaviour(t, NOM))
    with pytest.raises(ValueError, match=r"^guidance must have 3 entries, got shape \(2,\)$"):
        law.step(s, [0.0, 0.0], NOM)
    with pytest.raises(ValueError, match=r"^commanded behaviour must have 4 entries, got "
                                         r"shape \(3,\)$"):
        law.step(s, [0.0, 0.0, 0.0], NOM[:3])


def test_run_replays_step_and_behaviour():
    law = AdaptationLaw(AdaptationParams(**FREE))
    G = np.array([[0.02, -0.03, 0.05], [0.02, -0.03, 0.05], [0.0, 0.0, 0.0]])
    C = np.tile(NOM, (3, 1))
    B = law.run(G, C)
    s = law.initial_state()
    for t in range(3):
        s = law.step(s, G[t], C[t])
        np.testing.assert_array_equal(B[t], law.behaviour(s, C[t]))
    start = law.step(law.initial_state(), G[0], C[0])
    np.testing.assert_array_equal(law.run(G[1:], C[1:], state=start), B[1:])
    with pytest.raises(ValueError):
        law.run(G, C[:2])


def test_parameters_defaults_and_messages():
    d = AdaptationParams()
    assert (d.dt, d.kp_longitudinal, d.kd_longitudinal, d.kp_lateral, d.kd_lateral,
            d.kp_vertical, d.kd_vertical, d.max_forward, d.max_backward, d.max_lateral,
            d.max_accel, d.max_lateral_accel, d.max_stand_rate, d.engage, d.release,
            d.forward_leak_s) == (0.01, 20.0, 0.0, 5.0, 0.0, 50.0, 0.0, 0.1, 0.1, 0.05, 0.1,
                                  0.2, 1.0, 1e-3, 2e-4, 0.0)
    AdaptationParams(engage=1e-3, release=1e-3)  # equal is allowed
    with pytest.raises(ValueError, match=r"^kd_lateral must be a finite number >= 0, got "
                                         r"-1.0$"):
        AdaptationParams(kd_lateral=-1.0)
    with pytest.raises(ValueError, match=r"^max_accel must be a finite number >= 0, got inf$"):
        AdaptationParams(max_accel=np.inf)
    with pytest.raises(ValueError, match=r"^dt must be > 0, got 0.0$"):
        AdaptationParams(dt=0.0)
    with pytest.raises(ValueError, match=r"^release \(0.002\) must not exceed engage "
                                         r"\(0.001\): that is the hysteresis$"):
        AdaptationParams(release=2e-3)
    with pytest.raises(TypeError, match="^params must be AdaptationParams, got dict$"):
        AdaptationLaw({})
    law = AdaptationLaw()
    assert law.params == AdaptationParams()
    assert law.state_size == len(LAW_STATE_NAMES) == 13
    np.testing.assert_array_equal(law.initial_state(), np.zeros(13))


def test_step_copies_its_state_and_reads_integers_as_floats():
    law = AdaptationLaw(AdaptationParams(**FREE))
    s0 = law.initial_state()
    s1 = law.step(s0, [0.02, -0.03, 0.05], NOM)
    np.testing.assert_array_equal(s0, np.zeros(13))  # the caller's state is not modified
    assert s1 is not s0
    ints = [0] * 13
    np.testing.assert_array_equal(law.step(ints, [0.02, -0.03, 0.05], NOM), s1)
