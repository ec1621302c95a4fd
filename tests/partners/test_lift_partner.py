"""Simulated lifting partners (pure numpy)."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.partners.lift_partner import (
    ADAPTATION_RANGES,
    MEMORY_SIZE,
    PartnerParams,
    adaptive_partner,
    initial_memory,
    partner_force,
    sample_adaptation,
    sample_partner,
)
from lfd_drake.partners.trajectories import min_jerk


def test_partner_models():
    assert min_jerk(0.0, 0.0, 2.0, 0.8, 1.1)[0] == pytest.approx(0.8)
    assert min_jerk(1.0, 0.0, 2.0, 0.8, 1.1)[1] == pytest.approx(0.3 / 2.0 * 1.875)
    p = PartnerParams(behaviour="follower", cue_force=0.0, follower_damping=80.0,
                      follower_damping_min=20.0, damping_speed=0.1, delay=0.0)
    f, _ = partner_force(p, np.array([-1, np.nan, np.nan]), 1.0, 0.9, 0.2, 0.8)
    assert f == pytest.approx(-(20.0 + 60.0 * np.exp(-2.0)) * 0.2)
    a = sample_partner(np.random.default_rng(3), "double_switch")
    b = sample_partner(np.random.default_rng(3), "double_switch")
    assert a == b and len(a.switch_times) == 2 and a.switch_times[0] < a.switch_times[1]
    with pytest.raises(ValueError):
        PartnerParams(behaviour="dancing")


def _lead(**kw):
    return PartnerParams(behaviour="leader", delay=0.0, duration=2.0, lift=0.3, **kw)


def test_non_adaptive_partner_is_unchanged_by_the_adaptation_memory():
    """With both adaptation gains 0 the 6-entry memory gives the 3-entry memory's forces,
    bit for bit, in every role."""
    for beh in ("leader", "follower", "double_switch", "abrupt_stop"):
        p = sample_partner(np.random.default_rng(5), beh)
        m3, m6 = np.array([-1.0, np.nan, np.nan]), initial_memory()
        assert m6.shape == (MEMORY_SIZE,)
        for k in range(600):
            t = 0.005 * k
            x, xd = 0.8 + 0.1 * np.sin(t), 0.1 * np.cos(t)
            f3, m3 = partner_force(p, m3, t, x, xd, 0.8)
            f6, m6 = partner_force(p, m6, t, x, xd, 0.8)
            assert f3 == f6
        assert m6[3] == 0.0 and m6[4] == 0.0


def test_adaptive_leader_yields_to_a_resisting_robot():
    """A robot that does not move (x = 0.8 throughout) resists the leader; the leader's
    stiffness falls to K / (1 + g r) with r the averaged |force|, down to the floor."""
    g = 0.1
    p = _lead(stiffness=200.0, damping=0.0, adapt_stiffness=g, resist_tau=0.5)
    still = PartnerParams(**{**p.to_dict(), "adapt_stiffness": 0.0})
    mem, mem0 = initial_memory(), initial_memory()
    for k in range(401):
        t = 0.005 * k
        f, mem = partner_force(p, mem, t, 0.8, 0.0, 0.8)
        f0, mem0 = partner_force(still, mem0, t, 0.8, 0.0, 0.8)
    assert 0 < f < f0  # yields
    r = mem[3]
    assert r > 0
    # the last force used the resistance of the tick before: f = K scale (x_p - x)
    assert f / f0 == pytest.approx(max(0.3, 1.0 / (1.0 + g * r)), rel=0.02)
    # first tick: nothing felt yet, the full stiffness
    f1, m1 = partner_force(p, initial_memory(), 0.0, 0.8, 0.0, 0.8)
    assert f1 == partner_force(still, initial_memory(), 0.0, 0.8, 0.0, 0.8)[0]
    # the average: after one tick of 5 ms, r = dt / tau |f|
    f2, m2 = partner_force(p, m1, 0.005, 0.8, 0.0, 0.8)
    assert m2[3] == pytest.approx(0.005 / 0.5 * abs(f2))
    with pytest.raises(ValueError):
        partner_force(p, np.array([-1.0, np.nan, np.nan]), 0.0, 0.8, 0.0, 0.8)


def test_adaptive_follower_damping_drops_with_the_travelled_path():
    p = PartnerParams(behaviour="follower", cue_force=0.0, delay=0.0, follower_damping=80.0,
                      follower_damping_min=20.0, damping_speed=0.1, adapt_damping=0.5,
                      familiar_path=0.1)
    mem = initial_memory()
    xd = 0.2
    for k in range(201):  # 1 s at 0.2 m/s: 0.2 m travelled
        f, mem = partner_force(p, mem, 0.005 * k, 0.8 + 0.2 * 0.005 * k, xd, 0.8)
    b_static = 20.0 + 60.0 * np.exp(-2.0)
    assert mem[4] == pytest.approx(0.2, rel=1e-9)  # the first call has no previous tick
    path = mem[4] - xd * 0.005  # the path before the last tick's update
    assert f == pytest.approx(-b_static * (1 - 0.5 * (1 - np.exp(-path / 0.1))) * xd)


def test_sample_adaptation_ranges_and_adaptive_partner():
    a = sample_adaptation(np.random.default_rng(1))
    assert a == sample_adaptation(np.random.default_rng(1))
    for k, (lo, hi) in ADAPTATION_RANGES.items():
        assert lo <= a[k] <= hi
    base = sample_partner(np.random.default_rng(2), "double_switch")
    p = adaptive_partner(base, a)
    assert p.adaptive and not base.adaptive
    assert p.switch_times == base.switch_times and p.stiffness == base.stiffness
    with pytest.raises(ValueError):
        PartnerParams(adapt_damping=1.0)
    with pytest.raises(ValueError):
        PartnerParams(resist_tau=0.0)
