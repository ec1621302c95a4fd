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
    min_move_time,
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


def test_key_pose_trajectory_velocity_is_the_derivative():
    traj = KeyPoseTrajectory([0.0, 1.0, 1.0, 3.0], [[0.0], [2.0], [5.0], [1.0]])
    # Peak of a minimum-jerk move at mid-segment: 15/8 * dq / T.
    assert traj.velocity(0.5)[0] == pytest.approx(15 / 8 * 2.0)
    assert traj.velocity(2.0)[0] == pytest.approx(15 / 8 * -4.0 / 2.0)
    assert traj.velocity(-1.0)[0] == 0.0 and traj.velocity(4.0)[0] == 0.0
    assert traj.velocity(1.0)[0] == pytest.approx(0.0)  # knot (zero-length segment skipped)
    h = 1e-6
    for t in (0.3, 1.7, 2.9):
        fd = (traj.value(t + h) - traj.value(t - h)) / (2 * h)
        np.testing.assert_allclose(traj.velocity(t), fd, atol=1e-6)


def test_min_move_time_bounds_the_peak_speed():
    # 0.5 rad on a 1.5 rad/s joint at 90 %: T = 15/8 * 0.5 / 1.35 = 0.6944 s.
    assert min_move_time([0.0, 0.0], [0.5, 0.1], [1.5, 4.0], 0.9) == pytest.approx(
        15 / 8 * 0.5 / 1.35)
    # The slowest joint decides: 1 rad on a 4 rad/s joint is quicker than 0.5 on 1.5.
    assert min_move_time([0.0, 0.0], [0.5, 1.0], [1.5, 4.0]) == pytest.approx(0.625)
    assert min_move_time([1.0], [1.0], [1.5]) == 0.0


def test_baxter_moves_are_time_scaled_to_the_model_limits():
    """Baxter's limits come from the model generator (published 1.5 / 4.0 rad/s); every
    scripted segment keeps below BAXTER_SPEED_MARGIN of them, the scan still sweeps s0 by
    +-0.25 rad and the wave swings the left elbow and wrist."""
    from lfd_drake.models.generate import BAXTER_ARM
    from lfd_drake.partners import performers as pf

    np.testing.assert_allclose(pf.BAXTER_VELOCITY_LIMITS[:7], [r[5] for r in BAXTER_ARM])
    np.testing.assert_allclose(pf.BAXTER_VELOCITY_LIMITS[:4], 1.5)
    np.testing.assert_allclose(pf.BAXTER_VELOCITY_LIMITS[4:7], 4.0)
    script = participant_script(np.random.default_rng(1), Performer(1.7, speed=1.3))
    poses, times = script.partner.poses, script.partner.times
    dq = np.abs(np.diff(poses, axis=0))
    dt = np.diff(times)
    moving = dq.max(axis=1) > 0
    peak = 15 / 8 * dq[moving] / dt[moving, None]
    assert np.max(peak / pf.BAXTER_VELOCITY_LIMITS) <= pf.BAXTER_SPEED_MARGIN + 1e-9
    (t0, t1), = [(a, b) for name, a, b in script.behaviours if name == "scan"]
    s0 = poses[(times >= t0) & (times <= t1), 0]
    assert np.max(s0) == pytest.approx(pf.BAXTER_SCAN[0] + 0.25)
    assert np.min(s0[s0 > 0.5]) == pytest.approx(pf.BAXTER_SCAN[0] - 0.25)
    left_e1 = poses[:, 7 + 3]
    assert {round(v, 6) for v in left_e1} >= {pf.BAXTER_WAVE_A[3], pf.BAXTER_WAVE_B[3]}
    # A human partner is not time-scaled: the demonstration keeps its scripted tempo.
    demo = demonstration_script(np.random.default_rng(0))
    assert np.min(np.diff(demo.partner.times)[np.diff(demo.partner.times) > 0]) < 0.45
