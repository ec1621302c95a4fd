"""GMM/GMR movement primitive: mean through a hand-made set, files, errors."""

import numpy as np
import pytest

from lfd_drake.learning.primitives.primitive import MovementPrimitive
from lfd_drake.learning.primitives.taskspace import (
    ObservationMemory,
    relative_pose,
    to_world,
    wrap_angle,
)
from lfd_drake.learning.serialization import ModelFileError


def _bump_demos(offsets, n=60):
    s = np.linspace(0, 1, n)
    base = np.column_stack([-0.3 * (1 - s), 0 * s, 0.05 + 0.1 * np.sin(np.pi * s), 0 * s])
    return base, [base + np.array([0.0, o, 0.0, 0.0]) for o in offsets]


def test_gmr_mean_goes_through_the_hand_made_demonstrations():
    # five copies of one path shifted in y by -2..2 cm, same timing: the mean is the
    # unshifted path, the y spread their standard deviation (sqrt(2) cm)
    base, demos = _bump_demos([-0.02, -0.01, 0.0, 0.01, 0.02])
    mp = MovementPrimitive(n_components=6, n_steps=60, random_state=0).fit(demos)
    assert mp.dtw_cost_ == pytest.approx(np.sqrt(60) * 0.015, rel=0.05)
    np.testing.assert_allclose(mp.mean_[:, 1], 0.0, atol=2e-3)
    np.testing.assert_allclose(mp.mean_[:, [0, 2]], base[:, [0, 2]], atol=0.01)
    assert np.median(mp.std_()[:, 1]) == pytest.approx(np.sqrt(2e-4), rel=0.15)


def test_bic_choice_and_save_load_round_trip(tmp_path):
    _, demos = _bump_demos([-0.01, 0.0, 0.01, 0.02])
    mp = MovementPrimitive(n_components="bic", bic_candidates=(1, 2, 3, 4), n_steps=30,
                           random_state=0).fit(demos)
    assert mp.n_components_ in (2, 3, 4) and set(mp.gmr_.bic_) == {1, 2, 3, 4}
    back = MovementPrimitive.load(mp.save(tmp_path / "prim.npz"))
    np.testing.assert_array_equal(back.mean_, mp.mean_)
    np.testing.assert_array_equal(back.cov_, mp.cov_)
    assert back.duration_ == mp.duration_ and back.dtw_cost_ == mp.dtw_cost_
    (tmp_path / "junk.npz").write_bytes(b"not a model")
    with pytest.raises(ModelFileError):
        MovementPrimitive.load(tmp_path / "junk.npz")


def test_bad_demonstrations_are_clear_errors():
    _, demos = _bump_demos([0.0, 0.01])
    with pytest.raises(ValueError, match="1 sample"):
        MovementPrimitive().fit([demos[0], demos[1][:1]])
    nan = demos[1].copy()
    nan[5, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        MovementPrimitive().fit([demos[0], nan])
    with pytest.raises(ValueError, match="at least one"):
        MovementPrimitive().fit([])
    with pytest.raises(RuntimeError, match="not fitted"):
        MovementPrimitive().predict(0.5)


def test_task_space_round_trip_and_invariance():
    rng = np.random.default_rng(3)
    target = np.array([0.7, -0.1, 0.775, 0.6])
    carried = np.column_stack([rng.uniform(0.4, 0.9, (20, 3)), rng.uniform(-3, 3, 20)])
    rel = relative_pose(carried, target)
    np.testing.assert_allclose(to_world(rel, target)[:, :3], carried[:, :3], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(to_world(rel, target)[:, 3] - carried[:, 3]), 0,
                               atol=1e-12)
    # the same relation at another placement gives the same task-space values
    moved_t = np.array([0.5, 0.2, 0.775, -1.0])
    np.testing.assert_allclose(relative_pose(to_world(rel, moved_t), moved_t), rel,
                               atol=1e-12)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)


def test_observation_memory_validates_and_freezes():
    mem = ObservationMemory(min_samples=5)
    c = np.column_stack([np.linspace(0.5, 0.7, 10), np.zeros(10), np.full(10, 0.8),
                         np.zeros(10)])
    rel = mem.add(c, np.array([0.7, 0.0, 0.775, 0.0]))
    np.testing.assert_allclose(rel[-1], [0.0, 0.0, 0.025, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="sample"):
        mem.add(c[:1], c[0])
    mem.freeze()
    with pytest.raises(RuntimeError, match="frozen"):
        mem.add(c, c[-1])
    mem.unfreeze()
    mem.add(c, c[-1])
    assert len(mem) == 2


def test_observation_memory_anchors_the_relative_yaw_at_the_end():
    # two cubes: the relative yaw is defined modulo a quarter turn. A demonstration that
    # starts just past +pi/4 (seen as -0.70 rad or, with tracking noise, +0.78 rad) and is
    # turned square onto the target must end at 0 either way, not a quarter turn apart.
    mem = ObservationMemory(min_samples=5, yaw_period=np.pi / 2)
    target = np.array([0.7, 0.0, 0.775, 0.0])
    n = 20
    for start in (-0.70, 0.78):
        turn = (0.0 - start) if start < 0 else (np.pi / 2 - start)
        yaw = start + turn * np.linspace(0.0, 1.0, n)
        c = np.column_stack([np.linspace(0.5, 0.7, n), np.zeros(n), np.full(n, 0.825), yaw])
        rel = mem.add(c, target)
        assert rel[-1, 3] == pytest.approx(0.0, abs=1e-12)
        assert np.all(np.abs(np.diff(rel[:, 3])) < 0.1)  # continuous
    # the second one starts at 0.78 - pi/2 = -0.79 rad: both turn by about +0.7 rad
    np.testing.assert_allclose(mem.trajectories[1][0, 3], 0.78 - np.pi / 2, atol=1e-12)
