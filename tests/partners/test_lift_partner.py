"""Simulated lifting partners (pure numpy)."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.partners.lift_partner import PartnerParams, partner_force, sample_partner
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
