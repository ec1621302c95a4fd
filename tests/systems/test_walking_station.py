"""The walking station: the biped walks, its sensors read physically sensible values."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from lfd_drake.partners.guidance import GuidanceEpisode, Person
from lfd_drake.systems.stations.walking import (
    MakeWalkingStation,
    SensorNoise,
    run_walk,
    set_initial_state,
)

G = 9.81


@pytest.fixture(scope="module")
def forward_walk():
    return run_walk(0, lambda t: [0.1, 0.0, 0.0, 1.0], 4.0)


def test_walks_forward_without_falling(forward_walk):
    w = forward_walk
    assert not w["fell"]
    # 0.6 s standing, then ~3.4 s at 0.1 m/s
    assert 0.2 < w["torso"][-1, 0] < 0.4
    assert np.all(w["torso"][:, 2] > 0.2)
    np.testing.assert_allclose(w["behaviour"][-1], [0.1, 0, 0, 1])


def test_sensors_at_rest_and_walking(forward_walk):
    w = forward_walk
    s = w["stability"]
    # the first samples precede the first sensor readings (NaN, as a dropout)
    assert np.all(np.isfinite(s[3:]))
    rest = s[20:50]  # standing, before the first step
    m = 5.23
    # C_G of the resting robot = -m g (up), within noise and the accelerometer bias
    np.testing.assert_allclose(rest[:, 6].mean(), m * G, rtol=0.02)
    # horizontal C_G: the bias (0.1 N) and the CoM already shifting towards the first
    # stance foot (the ZMP preview starts at once; ~0.1 m/s^2 sideways)
    np.testing.assert_allclose(rest[:, 4:6].mean(axis=0), 0.0, atol=1.0)
    # CoM between the feet, at about the planned height
    assert abs(rest[:, 2].mean()) < 0.005 and 0.24 < rest[:, 3].mean() < 0.27
    # walking: the CoP swings between the feet (support centres +-0.05 m)
    walking = s[150:]
    assert walking[:, 1].max() > 0.03 and walking[:, 1].min() < -0.03


def test_pressure_sums_to_weight_and_dropouts_flag():
    d, st = MakeWalkingStation(1, noise=SensorNoise(dropout_prob=0.3, dropout_len=2))
    sim = Simulator(d)
    ctx = sim.get_mutable_context()
    set_initial_state(st, d, ctx)
    d.get_input_port(0).FixValue(ctx, [0.0, 0.0, 0.0, 1.0])
    sums, faults = [], []
    for k in range(1, 41):
        sim.AdvanceTo(0.01 * k)
        r = d.GetOutputPort("pressures").Eval(ctx)
        faults.append(d.GetOutputPort("stability_fault").Eval(ctx)[0])
        if np.all(np.isfinite(r)):
            sums.append(r.sum())
        else:
            assert d.GetOutputPort("sensor_dropout").Eval(ctx)[0] == 1.0
    assert len(sums) > 5 and 0 < sum(faults) < 40
    np.testing.assert_allclose(np.median(sums[3:]), 5.23 * G, rtol=0.05)


def test_guidance_force_reaches_the_hands():
    ep = GuidanceEpisode("forward", 0.2, 1.0, 4.0, Person(tremor_amplitude=0.0, off_axis=0.0,
                                                            hand_damping=0.0))
    w = run_walk(2, lambda t: [0.0, 0.0, 0.0, 1.0], 0.8, episode=ep)
    tr = w["truth"]
    assert tr[10, 0] == 0 and tr[-1, 0] == 1
    np.testing.assert_allclose(tr[-1, 1:], [4.0, 0, 0], atol=0.2)
    # the pull shifts the CoP forward (it is balanced by the feet)
    s = w["stability"]
    assert s[-10:, 0].mean() > s[5:18, 0].mean() + 0.008


def test_context_clone_replays_identically():
    d, st = MakeWalkingStation(3)
    sim = Simulator(d)
    ctx = sim.get_mutable_context()
    set_initial_state(st, d, ctx)
    d.get_input_port(0).FixValue(ctx, [0.05, 0.0, 0.0, 1.0])
    sim.AdvanceTo(0.8)
    clone = ctx.Clone()
    sim.AdvanceTo(1.1)
    a = d.GetOutputPort("stability_parameters").Eval(ctx).copy()
    sim2 = Simulator(d, clone)
    sim2.AdvanceTo(1.1)
    b = d.GetOutputPort("stability_parameters").Eval(clone)
    np.testing.assert_array_equal(a, b)
