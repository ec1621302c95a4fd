"""Quick closed loop: one participant completes take, scan, give and wave with PaHMM; the
bag really changed hands and ends in the user's hand."""

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import lfd_drake.scenarios.baggage_handover as sc


@pytest.fixture(scope="module")
def episode():
    cfg = sc.Config.quick()
    with threadpool_limits(1):
        models = sc.teach(cfg, 0, progress=False)
        out, info, h = sc._episode(cfg, models, 1, 0, "pahmm")
    return cfg, models, out, h


def test_one_participant_completes_the_four_steps(episode):
    cfg, _, out, h = episode
    res = sc.analysis.score_episode(cfg, out, h.station)
    assert {b: r["completed"] for b, r in res["behaviours"].items()} == \
        {"take": True, "scan": True, "give": True, "wave": True}
    assert res["bag_in_user_hand"] and not res["dropped"]
    for b in ("take", "give"):
        assert 0.0 < res["behaviours"][b]["response_time_s"] < cfg.give_up_s
    # the wave may be recognised from the return after the give, before the wave's onset
    assert -1.5 < res["behaviours"]["wave"]["response_time_s"] < cfg.give_up_s
    # the bag was really carried by the robot between take and give
    seq = out["sequencer"]
    sel = (out["t"] > seq["end"]["take"] + 0.2) & (out["t"] < seq["start"]["give"])
    assert np.all(out["robot_holds"][sel] > 0.5) and np.all(out["user_holds"][sel] < 0.5)
    assert np.all(out["limit_excess"] <= 1e-3)  # joint position limits respected


def test_learned_distances_give_small_d_at_the_handover(episode):
    _, models, _, _ = episode
    names = list(models.pahmm.names)
    assert np.nanmin(models.d_table[names.index("take")]) < 0.3
    assert np.nanmin(models.d_table[names.index("wave")]) > 0.6
