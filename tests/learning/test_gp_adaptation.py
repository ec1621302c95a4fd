"""The PD adaptation law of seed 002 (§III-C): pull -> faster, push back -> slower/backward,
lateral push -> side steps that stop with the push, lift -> stand up; limits, rate limits,
hysteresis, bad inputs."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gp.adaptation import AdaptationLaw, AdaptationParams

NOMINAL = np.array([0.03, 0.0, 0.0, 1.0])


def _run(law, guidance, nominal=NOMINAL):
    g = np.asarray(guidance, float)
    return law.run(g, np.broadcast_to(nominal, (len(g), 4)))


def test_a_forward_pull_raises_the_velocity_at_the_pd_rate_and_it_stays():
    p = AdaptationParams(kp_longitudinal=20.0, max_accel=0.1, max_forward=0.08, engage=1e-3)
    law = AdaptationLaw(p)
    g = np.zeros((300, 3))
    g[10:40, 0] = 0.004             # 4 mm beyond the envelope: rate 0.08 m/s^2 (< max_accel)
    B = _run(law, g)
    assert B[9, 0] == pytest.approx(0.03)
    assert B[10, 0] == pytest.approx(0.03 + 20 * 0.004 * 0.01, rel=1e-12)
    assert B[39, 0] == pytest.approx(0.03 + 30 * 0.0008, rel=1e-9)
    assert B[299, 0] == pytest.approx(B[39, 0])          # stays at the new velocity (Fig. 7)
    g[50:200, 0] = 0.05                                   # strong pull: rate-limited, capped
    B = _run(law, g)
    assert np.diff(B[:, 0]).max() <= 0.1 * 0.01 + 1e-15
    assert B[:, 0].max() == pytest.approx(0.08)


def test_a_backward_push_slows_down_and_walks_backward_within_the_limit():
    law = AdaptationLaw(AdaptationParams(max_backward=0.05))
    g = np.zeros((400, 3))
    g[:, 0] = -0.01
    B = _run(law, g)
    assert B[-1, 0] == pytest.approx(-0.05)
    assert np.all(np.diff(B[:, 0]) <= 1e-15)


def test_side_steps_follow_a_lateral_push_and_stop_after_it():
    p = AdaptationParams(kp_lateral=5.0, max_lateral_accel=0.2, max_lateral=0.05)
    law = AdaptationLaw(p)
    g = np.zeros((200, 3))
    g[0:100, 1] = 0.006                                 # target 0.03 m/s to the left
    B = _run(law, g)
    assert B[99, 1] == pytest.approx(0.03)
    assert np.abs(np.diff(B[:, 1])).max() <= 0.2 * 0.01 + 1e-15
    assert B[199, 1] == pytest.approx(0.0, abs=1e-15)   # returns to the nominal
    g[0:100, 1] = -0.1
    assert _run(law, g)[:100, 1].min() == pytest.approx(-0.05)


def test_lifting_advances_stand_up_and_it_never_goes_back():
    law = AdaptationLaw(AdaptationParams(kp_vertical=50.0, max_stand_rate=1.0))
    g = np.zeros((150, 3))
    g[0:40, 2] = 0.01                                   # rate 0.5 /s
    g[40:80, 2] = -0.02                                 # pushing down: no crouch
    B = _run(law, g, nominal=np.array([0.0, 0.0, 0.0, 0.0]))
    assert B[39, 3] == pytest.approx(40 * 0.5 * 0.01)
    assert B[149, 3] == pytest.approx(B[39, 3])
    g[:, 2] = 0.1                                       # strong lift: rate-limited, capped at 1
    B = _run(law, g, nominal=np.zeros(4))
    assert B[99, 3] == pytest.approx(1.0) and B[49, 3] == pytest.approx(0.5)


def test_hysteresis_engages_above_engage_and_releases_below_release():
    law = AdaptationLaw(AdaptationParams(engage=1e-3, release=2e-4, kp_longitudinal=10.0))
    g = np.zeros((6, 3))
    g[:, 0] = [5e-4, 2e-3, 5e-4, 3e-4, 1e-4, 5e-4]
    s = law.initial_state()
    engaged = []
    for row in g:
        s = law.step(s, row, NOMINAL)
        engaged.append(s[6])
    assert engaged == [0.0, 1.0, 1.0, 1.0, 0.0, 0.0]


def test_bad_inputs_are_ignored_or_held():
    law = AdaptationLaw()
    s = law.step(law.initial_state(), [np.nan, np.inf, np.nan], NOMINAL)
    np.testing.assert_array_equal(law.behaviour(s, NOMINAL), NOMINAL)
    held = law.behaviour(s, [np.nan, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(held, NOMINAL)
    with pytest.raises(ValueError, match="guidance must have 3"):
        law.step(s, [0.0, 0.0], NOMINAL)
    with pytest.raises(ValueError, match="commanded behaviour must have 4"):
        law.step(s, [0.0, 0.0, 0.0], [0.0])


def test_parameter_errors():
    with pytest.raises(ValueError, match="release"):
        AdaptationParams(engage=1e-4, release=1e-3)
    with pytest.raises(ValueError, match="max_accel"):
        AdaptationParams(max_accel=-1.0)
    with pytest.raises(TypeError, match="AdaptationParams"):
        AdaptationLaw({"dt": 0.01})
