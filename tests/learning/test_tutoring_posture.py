"""Posture commands from hands relative to the head (seed 003 §III-B), fixed poses."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.tutoring.posture import (
    POSTURES,
    PostureParams,
    PostureRecognizer,
    match_events,
    posture_events,
)

HEAD = [1.2, 0.0, 1.64]
DOWN_R, DOWN_L = [0.9, -0.2, 0.9], [0.9, 0.2, 0.9]
UP_R, UP_L = [1.1, -0.3, 1.85], [1.1, 0.3, 1.85]


def pose(right, left, head=HEAD):
    return np.array([*head, *right, *left], dtype=float)


def run(rec, frames):
    return [rec.step(f) for f in frames]


def test_each_posture_from_fixed_poses_after_the_debounce():
    for right, left, code in ((DOWN_R, DOWN_L, 0), (UP_R, DOWN_L, 1), (DOWN_R, UP_L, 2),
                              (UP_R, UP_L, 3)):
        rec = PostureRecognizer()
        out = run(rec, [pose(right, left)] * 10)
        assert out[-1] == code, POSTURES[code]
        if code:
            assert out[4] == 0 and out[5] == code     # 6 frames = 0.2 s at 30 Hz


def test_a_short_blip_is_not_a_command():
    rec = PostureRecognizer()
    out = run(rec, [pose(DOWN_R, DOWN_L)] * 5 + [pose(UP_R, DOWN_L)] * 3
              + [pose(DOWN_R, DOWN_L)] * 10)
    assert max(out) == 0


def test_hysteresis_band_keeps_a_trembling_hand_up():
    rec = PostureRecognizer(PostureParams(up_m=0.0, down_m=-0.10))
    frames = [pose([1.1, -0.3, HEAD[2] + 0.05], DOWN_L)] * 8
    frames += [pose([1.1, -0.3, HEAD[2] + dz], DOWN_L) for dz in (-0.05, 0.01, -0.08) * 4]
    out = run(rec, frames)
    assert out[-1] == 1 and out[7:] == [1] * (len(out) - 7)
    out = run(rec, [pose([1.1, -0.3, HEAD[2] - 0.15], DOWN_L)] * 8)
    assert out[-1] == 0


def test_untracked_hand_keeps_its_state_and_untracked_head_holds():
    rec = PostureRecognizer()
    run(rec, [pose(UP_R, UP_L)] * 8)
    nan = [np.nan] * 3
    assert run(rec, [pose(nan, UP_L)] * 8)[-1] == 3
    assert run(rec, [pose(DOWN_R, DOWN_L, head=nan)] * 8)[-1] == 3


def test_events_and_matching():
    t = np.arange(12) * 0.1
    codes = [0, 0, 1, 1, 0, 0, 3, 3, 3, 2, 0, 0]
    ev = posture_events(t, codes)
    assert ev == [(pytest.approx(0.2), 1), (pytest.approx(0.6), 3), (pytest.approx(0.9), 2)]
    truth = [(0.1, 1), (0.5, 3), (2.0, 1)]
    m = match_events(ev, truth, tolerance_s=0.5)
    assert m["tp"] == 2 and m["precision"] == pytest.approx(2 / 3)
    assert m["recall"] == pytest.approx(2 / 3)
    assert m["mean_delay_s"] == pytest.approx(0.1)


def test_bad_arguments():
    with pytest.raises(ValueError, match="down_m"):
        PostureRecognizer(PostureParams(up_m=0.0, down_m=0.1))
    with pytest.raises(ValueError, match="9 entries"):
        PostureRecognizer().step(np.zeros(6))
