"""Simulated performers of the baggage task (lfd_drake.partners.performers)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from lfd_drake.partners.performers import (
    KeyPoseTrajectory,
    Performer,
    demonstration_script,
    participant_script,
)
from lfd_drake.partners.trajectories import min_jerk_scaling


def test_key_pose_trajectory_is_minimum_jerk_between_knots():
    traj = KeyPoseTrajectory([0.0, 1.0, 1.0, 3.0], [[0.0], [2.0], [5.0], [1.0]])
    assert traj.value(-1.0)[0] == 0.0 and traj.value(10.0)[0] == 1.0
    assert traj.value(0.25)[0] == pytest.approx(2.0 * min_jerk_scaling(0.25)[0])
    assert traj.value(2.0)[0] == pytest.approx(5.0 - 4.0 * 0.5)  # g(1/2) = 1/2
    with pytest.raises(ValueError):
        KeyPoseTrajectory([1.0, 0.0], [[0.0], [1.0]])


def test_scripts_are_reproducible_and_ordered():
    a = participant_script(np.random.default_rng(4), Performer(1.7, speed=1.2))
    b = participant_script(np.random.default_rng(4), Performer(1.7, speed=1.2))
    np.testing.assert_array_equal(a.user.poses, b.user.poses)
    assert [n for n, _, _ in a.behaviours] == ["take", "scan", "give", "wave"]
    assert all(t0 < t1 <= a.duration_s for _, t0, t1 in a.behaviours)
    assert a.partner_kind == "baxter" and a.partner.poses.shape[1] == 14
    demo = demonstration_script(np.random.default_rng(0))
    assert demo.partner_kind == "human" and demo.partner.poses.shape[1] == 12
    # The bag goes user -> partner (take) -> user (give), blended over 0.3 s.
    assert [h for _, h in demo.holder] == ["user", "partner", "user"]
    t_take = demo.holder[1][0]
    assert demo.handover_at(t_take + 0.15)[2] == pytest.approx(0.5)
    assert demo.holder_at(t_take + 0.01) == "partner"


def test_partners_never_import_pydrake():
    code = ("import sys, lfd_drake.partners.performers; "
            "assert not [m for m in sys.modules if m.startswith('pydrake')]")
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0
