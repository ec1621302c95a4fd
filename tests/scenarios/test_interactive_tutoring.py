"""Scenario-level tests of interactive_tutoring: the quick run finds the one carry segment of
one demonstration, the metrics on hand-made traces, the tutor population file, the plan."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.scenarios import interactive_tutoring as it
from lfd_drake.scenarios.interactive_tutoring import analysis as A


@pytest.fixture(scope="module")
def quick_episode(tmp_path_factory):
    config = it.Config.quick()
    models = it.teach(config, seed=0, progress=False)
    out = tmp_path_factory.mktemp("it_quick")
    metrics = it.run_episode(config, models, seed=0, out_dir=out, record=False)
    return config, models, out, metrics


def test_quick_run_finds_the_one_carry_segment(quick_episode):
    _, _, out, m = quick_episode
    (carry,) = m["episode"]["carries"]
    assert carry[4] == "stack"
    seg = m["segmentation"]["nearest"]
    assert seg["n_truth"] == 1
    assert seg["n_match"] == 1 and seg["n_detected"] == 1
    assert seg["boundary_error_s"] < 0.5
    assert (out / "fig4_f_trace.png").is_file() and (out / "tutors.npz").is_file()


def test_scenario_contract_and_quick_config():
    from lfd_drake.scenario import check_scenario

    assert check_scenario(it) == []
    q = it.Config.quick()
    assert (q.n_tutors, q.demos_per_tutor, q.with_highlight, q.with_posture) == (1, 1, False,
                                                                                 False)
    with pytest.raises(ValueError, match="stick_demos_per_tutor"):
        it.Config(stick_demos_per_tutor=9)
    with pytest.raises(ValueError, match="heights"):
        it.Config(height_min_m=1.2)


def test_trial_plan_gives_every_tutor_stack_and_stick_demonstrations():
    c = it.Config()
    plans = [it.trial_plan(c, i) for i in range(c.n_tutors * c.demos_per_tutor)]
    assert len(plans) >= 50 and len({p[0] for p in plans}) >= 5
    for tutor in range(c.n_tutors):
        kinds = [k for t, k in plans if t == tutor]
        assert kinds.count("stick") == c.stick_demos_per_tutor
        assert kinds.count("stack") == c.demos_per_tutor - c.stick_demos_per_tutor


def test_tutor_population_is_seeded_and_round_trips(tmp_path):
    c = it.Config()
    a, b = it.teach(c, 4, progress=False), it.teach(c, 4, progress=False)
    assert a.tutors == b.tutors and len(a.tutors) == c.n_tutors
    assert a.tutors != it.teach(c, 5, progress=False).tutors
    assert all(1.55 <= t.height_m <= 1.95 for t in a.tutors)
    files = a.save(tmp_path)
    assert files == ["tutors.npz"]
    assert it.Models.load(tmp_path).tutors == a.tutors


def test_segments_of_a_hand_made_active_trace():
    t = np.arange(0, 10, 0.1)
    active = np.zeros((len(t), 6))
    active[(t >= 2.0) & (t < 4.0), 0] = 1  # right hand, red block: matches the truth
    active[(t >= 6.0) & (t < 6.3), 0] = 1  # a short spurious segment
    active[(t >= 7.0) & (t < 8.0), 4] = 1  # left hand, green: no truth
    carries = [(2.2, 4.1, "red_block", "right", "stack")]
    s = A.segment_scores(t, active, carries)
    assert (s["n_detected"], s["n_truth"], s["n_match"]) == (3, 1, 1)
    assert s["start_s"][0] == pytest.approx(-0.2) and s["end_s"][0] == pytest.approx(-0.1)
    assert s["boundary_s"][0] == pytest.approx(0.15)
    # The same segment on the other hand's channel does not match.
    other = [(2.2, 4.1, "red_block", "left", "stack")]
    assert A.segment_scores(t, active, other)["n_match"] == 0
    # IoU below the threshold does not match.
    assert A.match_segments([(0.0, 1.0)], [(0.6, 2.0)], 0.5) == []
    assert A.match_segments([(0.0, 1.0)], [(0.2, 1.0)], 0.5) == [(0, 0, pytest.approx(0.8))]
    assert A.prf(1, 3, 1) == {"precision": 1 / 3, "recall": 1.0, "f1": pytest.approx(0.5)}


def test_posture_and_attention_scores_by_hand():
    t = np.arange(0, 6, 0.1)
    post = np.zeros(len(t))
    post[(t >= 1.0) & (t < 2.0)] = 1  # right_up, as scripted
    post[(t >= 4.0) & (t < 4.5)] = 3  # both_up, not scripted
    p = A.posture_scores(t, post, [(1.1, 2.1, "right_up"), (3.0, 3.5, "left_up")])
    assert (p["n_detected"], p["n_truth"], p["n_match"]) == (2, 2, 1)
    ranking = np.tile([1.0, 0.0, 2.0], (len(t), 1))
    ranking[t >= 1.5] = [0.0, 1.0, 2.0]  # red becomes the most salient at 1.5 s
    view = np.ones((len(t), 3))
    view[t >= 5.0, 0] = 0.0
    a = A.attention_scores(t, ranking, view, [(1.0, 2.0, "red_block", "point"),
                                              (3.0, 4.0, "green_block", "shake")],
                           window_s=1.0, recent_s=10.0)
    assert a["hits"] == [True, False] and a["delays_s"][0] == pytest.approx(0.5)
    # Recent highlights from 1.0 s on (50 samples); red is out of view in the last 10.
    assert a["n_recent_samples"] == 50 and a["n_in_view_samples"] == 40


def test_tutor_filter_errors_hold_missed_raw_samples():
    truth = np.zeros((6, 9))
    raw = np.full((6, 9), np.nan)
    raw[0] = 0.0
    raw[0, 3] = 0.1  # right hand 0.1 m off, then missed (held)
    filt = np.zeros((6, 9))
    filt[:, 3] = 0.02
    filt[:2, 3] = 5.0  # the filter's default before its first update: not counted
    occ = np.zeros((6, 5))
    occ[:, 3] = 1.0
    e = A.tutor_filter_errors(raw, filt, truth, occ)
    assert e["n_occluded"] == 4 and e["occluded_raw"] == pytest.approx(0.4)
    assert e["occluded_filtered"] == pytest.approx(0.08)
    assert np.array_equal(A.hold_last([[1.0], [np.nan], [2.0]]), [[1.0], [1.0], [2.0]])
