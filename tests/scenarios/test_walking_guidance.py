"""walking_guidance quick closed loop: a forward pull at the hands is detected by the GP
observer as forward guidance and the robot does not fall; that the adaptation then speeds
the walk up is a known gap (strict xfail, see its reason)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lfd_drake.partners.guidance import GuidanceEpisode, Person
from lfd_drake.scenarios import walking_guidance as wg
from lfd_drake.scenarios.walking_guidance import analysis


@pytest.fixture(scope="module")
def taught():
    config = dataclasses.replace(wg.Config.quick(), behaviours=["walk"], kinds=["forward"])
    return config, wg.teach(config, seed=0, progress=False)


def test_teach_outputs(taught, tmp_path):
    config, models = taught
    rm = models.learning["rmse"]
    assert set(rm) == {"se", "periodic"}
    assert all(np.isfinite(v) and v > 0 for k in rm for v in rm[k].values())
    # the envelope widths are calibrated per stability parameter, after the std cap (a
    # quantile of the GP's std on the validation walk, whose start-up is masked)
    assert len(models.k["walk"]) == 7 and np.all(np.asarray(models.k["walk"]) >= 1.0)
    cap, std = models.std_cap["walk"], models.validation["walk"]["std"]   # std: capped
    assert np.all(std <= cap) and np.all(np.mean(std == cap, axis=0) >= 0.05)
    masked = models.validation["walk"]["masked"]
    assert masked[0] and masked.mean() < 0.5
    files = models.save(tmp_path)
    back = wg.Models.load(tmp_path)
    x = np.zeros(models.stability["walk"].n_features_in_)
    np.testing.assert_array_equal(back.stability["walk"].predict(x)[0],
                                  models.stability["walk"].predict(x)[0])
    assert "observer.json" in files


@pytest.fixture(scope="module")
def pulled(taught):
    """A 3 N forward pull from 2.5 s to 5.0 s during a quick walk: (log, metrics, episode)."""
    config, models = taught
    person = Person(rise_time=0.2, hand_damping=5.0, tremor_amplitude=0.0, off_axis=0.0)
    ep = GuidanceEpisode("forward", onset=2.5, duration=2.5, magnitude=3.0, person=person)
    cmd = [config.walk_speed, 0.0, 0.0, 1.0]
    log = wg.simulate(config, models, seed=5, duration=6.0, schedule=lambda t: cmd,
                      behaviour="walk", episode=ep)
    m = analysis.episode_metrics(log, ep, "forward", models.raw_cop["walk"], config.envelope,
                                 wg.mask_params(config))
    return log, m, ep


def test_forward_pull_is_detected_as_forward_guidance_and_the_robot_stays_up(pulled):
    log, m, ep = pulled
    assert not m["fell"], m["cause"]
    assert m["detected"]
    # the walk's observer watches the longitudinal axis only
    assert log["detected"][:, 1:].max() == 0.0
    pull = (log["t"] >= ep.onset) & (log["t"] <= ep.end)
    # the observer reads the pull as forward guidance
    assert log["guidance"][pull, 0].sum() > 0


@pytest.mark.xfail(strict=True, reason=(
    "known gap (issue 17): with k calibrated for <= 1 false alarm/min (4.65 sigma on cop_x) "
    "the guidance, the deviation beyond k sigma, is too small for the PD law to raise the "
    "walking velocity by 0.01 m/s at 3 N; the full evaluation followed 15 % of episodes"))
def test_forward_pull_speeds_up_the_walk(pulled):
    log, m, ep = pulled
    pull = (log["t"] >= ep.onset) & (log["t"] <= ep.end)
    assert m["followed"] and m["applied_change"] >= 0.01
    v = log["behaviour"][:, 0]
    assert v[pull].max() > v[(log["t"] > 1.5) & (log["t"] < ep.onset)].max() + 0.005
