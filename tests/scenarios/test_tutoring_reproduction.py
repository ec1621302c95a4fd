"""tutoring_reproduction: teach from the tutor, one reproduction that stacks, clean abort."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.scenario import check_scenario
from lfd_drake.scenarios import tutoring_reproduction as S
from lfd_drake.scenarios.tutoring_reproduction.analysis import stack_verdict
from lfd_drake.scenarios.tutoring_reproduction.demos import demonstrate, sample_reproduction


@pytest.fixture(scope="module")
def quick():
    config = S.Config.quick()
    return config, S.teach(config, 0, progress=False)


def test_contract_and_default_yaml():
    from pathlib import Path

    from pydrake.common.yaml import yaml_load_typed

    assert check_scenario(S) == []
    here = Path(S.__file__).parent
    # every key is in the file: loaded over other defaults it still gives Config()
    other = S.Config(n_tutors=2, time_step_s=0.005, optimizer=S.OptimizerParams(max_iter=3))
    assert yaml_load_typed(schema=S.Config, filename=str(here / "default.yaml"),
                           defaults=other) == S.Config()
    assert S.Config.quick().n_tutors == 1
    with pytest.raises(ValueError, match="high_demos"):
        S.Config(high_demos=9)


def test_demonstrations_are_one_handed_stacks_of_the_right_hand_block():
    from lfd_drake.partners.tutor import TutorParams

    rng = np.random.default_rng(3)
    d = demonstrate(TutorParams(), rng)
    assert d.carried.shape[1] == 4 and len(d.t) > 10
    assert d.carried[0, 1] > d.target[1]  # the +y block is carried
    np.testing.assert_allclose(d.carried[-1, :2], d.target[:2], atol=0.01)
    assert d.carried[-1, 2] == pytest.approx(d.target[2] + 0.052, abs=0.01)
    for kind in ("one_handed", "bimanual", "obstacle", "infeasible"):
        pl = sample_reproduction(np.random.default_rng(1), kind)
        assert pl["poses"]["red_block"][1] > pl["poses"]["green_block"][1]
        assert (pl["obstacle"] is not None) == (kind == "obstacle")


def test_teach_learns_one_primitive_per_tutor_and_files_round_trip(quick, tmp_path):
    config, models = quick
    assert len(models.primitives) == len(models.primitives_high) == config.n_tutors
    p = models.primitives[0]
    assert 2 <= p.n_components_ <= 8 and p.dtw_cost_ > 0
    # taught through part 1's perception: every demonstration's carry segment was found,
    # the saliency gave the roles, and the segments are close to the ground truth
    info = models.perception[0]
    demos = info["demonstrations"]
    assert len(demos) == config.demos_per_tutor + config.high_demos
    assert all(d["ok"] and d["roles_correct"] for d in demos)
    assert all(d["boundary_s"] < 0.6 for d in demos)
    vs = info["versus_ground_truth"]
    assert vs["end_error_m"] < 0.03 and vs["mean_rmse_m"] < 0.08
    # the primitive ends with the carried block on the target (relative z 5 cm; the
    # perceived end is biased upwards by the occluding hand, within 2 cm)
    np.testing.assert_allclose(p.mean_[-1, :2], [0.0, 0.0], atol=0.01)
    assert 0.045 < p.mean_[-1, 2] < 0.075
    # the high set varies more in height half-way than the ordinary one
    mid = p.n_steps // 2
    assert models.primitives_high[0].std_()[mid - 10:mid + 10, 2].max() > \
        p.std_()[mid - 10:mid + 10, 2].max()
    files = models.save(tmp_path)
    back = S.Models.load(tmp_path)
    assert "tutors.json" in files
    np.testing.assert_array_equal(back.primitives[0].mean_, p.mean_)


def test_one_reproduction_stacks(quick):
    config, models = quick
    placement = {"poses": {"red_block": [0.62, 0.25, 0.2], "green_block": [0.66, 0.0, -0.1]},
                 "obstacle": None}
    run = S.simulate(config, models, placement=placement, mode="one_handed",
                     primitive=models.primitives[0])
    states = [s for _, s in run.transitions]
    assert states[:2] == ["grasping", "predicting"] and states[-1] == "idle"
    assert run.success and run.stacked and not run.dropped and not run.collision
    assert run.error_xy_m < 0.015 and not run.predicted_infeasible


def test_a_block_off_the_table_aborts_cleanly(quick):
    config, models = quick
    # the target block stands beyond the table's far edge and falls to the floor
    placement = {"poses": {"red_block": [0.62, 0.25, 0.0], "green_block": [1.40, 0.0, 0.0]},
                 "obstacle": None}
    run = S.simulate(config, models, placement=placement, mode="one_handed",
                     primitive=models.primitives[0])
    assert run.aborted and run.final_state == "idle" and not run.success
    assert run.predicted_infeasible  # and it was predicted: the target is out of reach


def test_the_robots_saliency_after_the_highlights_decides_the_roles():
    from lfd_drake.partners.tutor import TutorParams
    from lfd_drake.scenarios.tutoring_reproduction.highlight import highlight_ranking

    pl = sample_reproduction(np.random.default_rng(2), "one_handed")
    for carried, target in (("red_block", "green_block"), ("green_block", "red_block")):
        r = highlight_ranking(pl["poses"], [target, carried], TutorParams(),
                              np.random.default_rng(5))
        assert (r["carried"], r["target"]) == (carried, target)
        i = ("red_block", "green_block").index(carried)
        assert r["ranking"][0] == i and r["saliency"][i] > r["saliency"][1 - i]


def test_ground_truth_source_and_bad_source():
    with pytest.raises(ValueError, match="demo_source"):
        S.Config(demo_source="oracle")
    config = S.Config(n_tutors=1, demos_per_tutor=3, high_demos=1,
                      demo_source="ground_truth")
    models = S.teach(config, 0, progress=False)
    assert models.perception == [] and len(models.primitives) == 1


def test_stack_verdict_needs_the_rest_window():
    class C:
        rest_s, tol_xy_m, tol_yaw_deg = 1.0, 0.015, 10.0

    t = np.arange(0, 3, 0.05)
    tgt = np.tile([0.6, 0.0, 0.925, 0.0], (len(t), 1))
    car = tgt + [0.005, 0.0, 0.05, np.radians(92.0)]  # a quarter turn + 2 deg: fine
    ok, exy, eyaw = stack_verdict(t, car, tgt, 1.0, C)
    assert ok and exy == pytest.approx(0.005) and eyaw == pytest.approx(2.0)
    assert not stack_verdict(t, car + [0.02, 0, 0, 0], tgt, 1.0, C)[0]
    assert not stack_verdict(t, car, tgt, 2.5, C)[0]  # released too late to rest 1 s
