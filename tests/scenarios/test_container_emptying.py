"""Scenario-level tests of container_emptying: configuration, demonstrations, closed loop,
the target verdict, saved models and the quick evaluation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import paired_rows

from lfd_drake.eval import stats
from lfd_drake.learning.hmm import GMRa
from lfd_drake.scenarios import container_emptying as ce
from lfd_drake.scenarios.container_emptying import analysis as A

G = 9.81
HERE = Path(ce.__file__).parent


def test_default_yaml_equals_config_and_quick_yaml_loads():
    from pydrake.common.yaml import yaml_load_typed

    assert yaml_load_typed(schema=ce.Config, filename=str(HERE / "default.yaml"),
                           defaults=ce.Config()) == ce.Config()
    q = ce.Config.quick()
    assert q.positions == [1, 2, 3, 4, 5, 8] and q.trained_closed_loop == [3]
    assert (q.demos_per_position, q.time_limit_s, q.n_centre) == (2, 10.0, 2)


def test_scenario_contract():
    from lfd_drake.scenario import check_scenario

    assert check_scenario(ce) == []
    assert ce.Models is ce.ContainerModels and set(ce.BATCHES) == {"trained", "random",
                                                                   "centre", "aliased"}


def test_old_model_files_load_as_models():
    base = Path("/work/baseline/container_emptying-run")
    if not (base / "features.json").is_file():
        pytest.skip("baseline model files not on this machine")
    m = ce.Models.load(base)
    assert m.gmra.n_states == 4 and m.gmra_subset.n_states == 3
    assert m.selected.tolist() == [1, 0]


@pytest.fixture(scope="module")
def small_config():
    return ce.Config(positions=[1, 3, 5, 8], demos_per_position=2, demo_time_limit_s=6.0,
                     time_limit_s=8.0, trained_closed_loop=[3],
                     aliased=ce.AliasedConfig(positions=[2, 3, 4, 8], demos_per_position=2,
                                              n_trials=1))


@pytest.fixture(scope="module")
def small_models(small_config):
    return ce.teach(small_config, seed=3, progress=False)


def test_config_validation():
    with pytest.raises(ValueError, match="demos_per_position"):
        ce.Config(demos_per_position=1)
    with pytest.raises(ValueError, match="position ids"):
        ce.Config(positions=(0, 3))
    with pytest.raises(ValueError, match="driver"):
        ce.build_diagram(ce.Config.quick(), None, driver="robot", seed=0)


def test_teacher_demonstrations_empty_the_box_with_wrist_joints(small_models):
    demos = small_models.demos
    assert len(demos) == 8 and all(d.success for d in demos)
    omega = np.abs(np.concatenate([d.omega for d in demos]))
    assert omega[:, 3:].mean() > 2 * omega[:, :3].mean()
    assert all(d.time_to_empty_s < 4.0 for d in demos)


def test_demonstrations_start_from_the_resting_ball(small_models):
    """The first sample is the settled ball's torque (not a default state or a start jerk)."""
    m_g = 0.05 * G
    for d in small_models.demos:
        x, y = d.extra["start_xy"]
        np.testing.assert_allclose(d.wrench[0, :2], [y * m_g, -x * m_g], atol=6e-3)
        assert abs(d.t[0]) < 0.011  # times count from the task start
    # The HMM starts in a moving state (the approach to the wall), not in the ball-gone
    # state (T ~ 0, omega ~ 0) that ends every demonstration.
    g = small_models.gmra
    d_in = len(small_models.selected)
    first = int(np.argmax(g.startprob))
    assert g.startprob[first] > 0.9
    assert np.linalg.norm(g.means[first, d_in:]) > 0.1
    done = int(np.argmin(np.linalg.norm(g.means[:, :], axis=1)))
    assert done != first and np.linalg.norm(g.means[done, d_in:]) < 0.01
    assert g.transmat[done, done] > 0.99  # nothing follows the ball leaving


def test_teacher_rolls_along_the_hole_wall_from_either_side(small_models):
    """Positions 1, 5 (x < 0) roll towards +x along the +y wall, 3, 8 (x > 0) towards -x."""
    from lfd_drake.partners.haptic_teacher import PHASE_ALONG_WALL

    m_g = 0.05 * G
    for d in small_models.demos:
        along = d.phase == PHASE_ALONG_WALL
        assert along.sum() > 10
        x_side = -1.0 if d.position_id in (1, 5) else 1.0
        # On the +y wall: Tx = y m g with y = 0.1 - r; Ty = -x m g reads the side.
        assert np.median(d.wrench[along, 0]) == pytest.approx(0.082 * m_g, abs=0.01)
        assert np.sign(np.median(d.wrench[along, 1])) == -x_side
        # The ball leaves through the hole still rolling the way it was rolled.
        assert np.sign(d.extra["final_ball_xyz"][0]) == -x_side


def test_exit_and_random_starts_respect_the_hole():
    assert A.exited_through_hole([0.0, 0.075, -0.03], max_z=0.03)
    assert A.exited_through_hole([0.04, 0.09, -0.03], max_z=0.03)   # slack: box moving
    assert not A.exited_through_hole([0.09, -0.05, -0.03], max_z=0.03)  # over the +x wall
    assert not A.exited_through_hole([0.0, 0.075, -0.03], max_z=0.07)   # thrown out
    cfg = ce.Config()
    xy = np.array([A.random_position(cfg, i) for i in range(200)])
    assert np.all(np.abs(xy) <= 0.075)
    assert not np.any((np.abs(xy[:, 0]) < 0.045) & (xy[:, 1] > 0.03))
    assert (xy[:, 0] < 0).sum() > 60 and (xy[:, 0] > 0).sum() > 60  # both sides of the hole
    for x, _ in ce.INITIAL_POSITIONS:
        assert abs(x) >= 0.045  # no trained start is in line with the hole


def test_exit_time_is_interpolated_between_checks():
    # Checked at 0.40 s (2 mm above the exit level) and 0.42 s (8 mm below): crossed at
    # 0.40 + 0.02 * 2 / 10 = 0.404 s.
    lvl = A.EXIT_DEPTH_M
    assert A.crossing_time(0.40, lvl + 0.002, 0.42, lvl - 0.008, lvl) == pytest.approx(0.404)
    # No bracketing sample above the level: the sample time itself.
    assert A.crossing_time(0.0, None, 0.02, lvl - 0.01, lvl) == pytest.approx(0.02)
    assert A.crossing_time(0.4, lvl - 0.001, 0.42, lvl - 0.01, lvl) == pytest.approx(0.42)


def test_mutual_information_ranks_the_locating_torques_over_the_forces(small_models):
    """Ty (which side of the hole the ball is on) ranks first; Tx beats every force.

    On this small set (4 positions) Tz -- the wall's reaction on the ball times its lever
    along the wall, which also reads the ball's x -- ties with Tx (both ~6.2 nats); the
    full 10-position set selects Tx, Ty (see README).
    """
    mi = small_models.mi_scores
    assert small_models.selected[0] == 1 and int(np.argmax(mi)) == 1
    assert mi[0] > mi[3:].max() and mi[1] > mi[3:].max()


def test_learned_hmm_is_ergodic_and_leave_one_out_is_sane(small_config, small_models):
    g = small_models.gmra
    assert g.n_states == 4 and np.all(np.isfinite(g.transmat))
    assert small_models.gmra_subset.n_states == 3
    loo = A.leave_one_out(small_config, small_models)
    assert loo["mse_gmra"] < 0.02 and loo["mse_gmr"] < 0.02
    assert loo["smooth_gmra"] < loo["smooth_teacher"]


def test_quick_closed_loop_from_a_trained_position_empties_the_box(small_config,
                                                                    small_models):
    run = ce.simulate(small_config, driver="gmra", start_xy=ce.INITIAL_POSITIONS[2], seed=11,
                      models=small_models, time_limit_s=8.0)
    assert run.success and not run.extra["spilled"]
    assert run.time_to_empty_s < 8.0
    assert np.allclose(run.extra["alpha"].sum(axis=1), 1.0)
    # Row k pairs the wrench logged at tick k with the command decided from it: the logged
    # commands are exactly the offline GMRa of the logged wrench sequence.
    ok = ~np.isnan(run.wrench).any(axis=1)
    x = run.wrench[ok][:, small_models.selected]
    omega, alpha = small_models.gmra.predict_sequence(x, return_alpha=True)
    np.testing.assert_allclose(run.omega[ok], omega, atol=1e-12)
    np.testing.assert_allclose(run.extra["alpha"][ok], alpha, atol=1e-12)
    # A demonstration's first row already carries the teacher's first decision.
    assert all(np.abs(d.omega[0]).max() > 0.05 for d in small_models.demos)


def test_closed_loop_survives_sensor_dropouts(small_config, small_models):
    run = ce.simulate(small_config, driver="gmra", start_xy=ce.INITIAL_POSITIONS[0], seed=12,
                      models=small_models, time_limit_s=8.0, dropout_prob=0.002)
    assert run.extra["n_dropout_ticks"] > 1
    assert run.success
    # The robot's dropout policy is the model's: replaying the logged wrench (NaN rows =
    # dropouts) through GMRa.step gives the logged commands and alphas bit for bit.
    x = run.wrench[:, small_models.selected]
    assert np.isnan(x).any(axis=1).sum() > 1
    omega, alpha = small_models.gmra.predict_sequence(x, return_alpha=True,
                                                      allow_missing=True)
    np.testing.assert_array_equal(run.omega, omega)
    np.testing.assert_array_equal(run.extra["alpha"], alpha)


def test_saved_policy_files_load_back_without_pickle(small_models, tmp_path):
    import json

    files = small_models.save(tmp_path)
    assert files == ["gmra.npz", "gmra_subset.npz", "features.json", "gmra_aliased.npz",
                     "features_aliased.json"]
    g = GMRa.load(tmp_path / "gmra.npz")
    x = small_models.demos[0].wrench[:, small_models.selected]
    np.testing.assert_allclose(g.predict_sequence(x), small_models.gmra.predict_sequence(x),
                               atol=1e-12)
    with np.load(tmp_path / "gmra.npz", allow_pickle=False) as data:
        assert "__header__" in data.files
    feats = json.loads((tmp_path / "features.json").read_text())
    assert feats["selected"] == small_models.selected.tolist()
    back = ce.Models.load(tmp_path)
    xa = small_models.aliased.demos[0].wrench[:, small_models.aliased.selected]
    np.testing.assert_allclose(back.aliased.gmra.predict_sequence(xa),
                               small_models.aliased.gmra.predict_sequence(xa), atol=1e-12)


# ------------------------------------------------------------ the aliased condition
def test_sill_stops_a_ball_without_a_run_up(small_config):
    """Tilting straight towards the hole from rest (no back-up: ``tilt_back`` < 0 sends the
    ball to +y at once), the ball stays in front of the sill."""
    from lfd_drake.partners.sill_teacher import SILL_FRONT_Y, SillTeacherParams

    run = ce.simulate(small_config, driver="teacher", start_xy=(0.0, 0.0), seed=1,
                      teacher_params=SillTeacherParams(tilt_back=-0.25), time_limit_s=3.0,
                      box="container_sill")
    tr = run.extra["ball_trace"]
    assert not run.success and tr[-1, 2] < SILL_FRONT_Y and tr[-1, 3] > 0.0
    assert tr[-1, 2] > 0.0  # it did roll towards the hole, up to the sill


def test_sill_teacher_backs_up_rolls_back_through_its_start_and_empties(small_models):
    from lfd_drake.partners.sill_teacher import PHASE_BACK, PHASE_RUN

    al = small_models.aliased
    assert len(al.demos) == al.n_demos_recorded == 8
    for d in al.demos:
        assert d.success and d.phase[0] == PHASE_BACK
        run = np.flatnonzero(d.phase == PHASE_RUN)
        assert run.size and d.extra["ball_trace"][:, 2].min() < ce.episode.BACK_WALL_Y
        # in the run the ball passes its start again (the same torques), moving to the hole
        tx0 = d.wrench[0, 0]
        assert np.min(np.abs(d.wrench[run, 0] - tx0)) < 2e-3
    # the teacher's command is multi-valued in the torques here, not in the paper's box
    spread_sill = ce.aliased.aliasing(al)
    spread_paper = ce.aliased.aliasing(small_models)
    assert spread_sill > 2.0 * spread_paper, (spread_sill, spread_paper)
    # and opposite commands at the same torques: there, not in the paper's box
    assert ce.aliased.opposition(al) > 0.1 > ce.aliased.opposition(small_models)


def test_centre_starts_lie_in_the_derived_disc_and_are_seeded():
    from pydrake.multibody.plant import MultibodyPlant

    from lfd_drake.systems.models import add_model

    plant = MultibodyPlant(0.0)
    inst = add_model(plant, "ball")
    plant.Finalize()
    assert plant.GetBodyByName("ball", inst).default_mass() == pytest.approx(A.BALL_MASS)
    cfg = ce.Config()
    r = A.centre_radius(cfg)
    # the ball's torque m g r equals k noise standard deviations at the rim
    assert A.BALL_MASS * G * r == pytest.approx(A.CENTRE_K_SIGMA * cfg.noise_torque)
    assert r == pytest.approx(0.01223, abs=1e-5)
    xy = np.array([A.centre_position(cfg, i) for i in range(400)])
    rad = np.linalg.norm(xy, axis=1)
    assert np.all(rad <= r + 1e-12)
    # uniform in the disc: P(r < R/2) = 1/4, every quadrant visited
    assert 0.18 < np.mean(rad < r / 2) < 0.32
    for sx in (-1, 1):
        for sy in (-1, 1):
            assert np.sum((np.sign(xy[:, 0]) == sx) & (np.sign(xy[:, 1]) == sy)) > 60
    np.testing.assert_array_equal(A.centre_position(cfg, 7), A.centre_position(cfg, 7))
    assert not np.allclose(A.centre_position(cfg, 7), A.centre_position(cfg, 8))
    other = ce.Config(random_seed=cfg.random_seed + 1)
    assert not np.allclose(A.centre_position(cfg, 7), A.centre_position(other, 7))
    # No centre start reuses a random start's draws: rebuild each centre start from the
    # first two uniforms of every random-start stream (the polar map centre_position uses).
    from lfd_drake.seeds import rng

    for j in range(40):
        u = rng(cfg.random_seed, "random_start", j).uniform(size=2)
        rebuilt = r * np.sqrt(u[0]) * np.array([np.cos(2 * np.pi * u[1]),
                                                np.sin(2 * np.pi * u[1])])
        assert not np.any(np.all(np.isclose(xy[:40], rebuilt), axis=1)), j
    with pytest.raises(ValueError, match="n_centre"):
        ce.Config(n_centre=-1)
    with pytest.raises(ValueError, match="repeat"):
        ce.Config(trained_closed_loop=(3, 3))


def pc(rows, key, lim):
    return stats.paired_comparison(rows, key, lim, "gmra", "gmr")


def test_paired_tests_and_the_target_verdict():
    # Ten starts, GMRa faster at all: exact two-sided p = 2 / 2^10 for both tests.
    p = pc(paired_rows(-0.01 * np.arange(1, 11)), "k", 30.0)
    assert p["wilcoxon_p"] == pytest.approx(2 / 1024)
    assert p["sign_test_p"] == pytest.approx(2 / 1024)
    # Hodges-Lehmann: median of the 55 Walsh averages of -0.01..-0.10 = -0.055.
    assert p["hodges_lehmann_s"] == pytest.approx(-0.055)
    assert (p["gmra_only_success"], p["gmr_only_success"], p["mcnemar_p"]) == (0, 0, 1.0)
    v = A.target_verdict({"gmra": 1.0, "gmr": 1.0}, p)
    assert v["met"] and v["comparison"] == "gmra" and v["decided_on"] == "paired time to empty"
    # The mirror image: GMR faster everywhere.
    q = pc(paired_rows(0.01 * np.arange(1, 11)), "k", 30.0)
    v = A.target_verdict({"gmra": 1.0, "gmr": 1.0}, q)
    assert not v["met"] and v["comparison"] == "gmr"
    # The direction comes from the tested (untied) pairs: ten GMRa wins of 10-100 ms and
    # eleven ties of +0.5 ms put the all-pairs median inside the tie band (+0.0005 s).
    mixed = pc(paired_rows([*(-0.01 * np.arange(1, 11)), *[5e-4] * 11]), "k", 30.0)
    assert mixed["median_diff_s"] > 0 and mixed["ties"] == 11
    assert A.target_verdict({"gmra": 1.0, "gmr": 1.0}, mixed)["comparison"] == "gmra"
    # All ties: no test can reject; a tie is not a win.
    t = pc(paired_rows(np.zeros(5)), "k", 30.0)
    assert (t["ties"], t["wilcoxon_p"], t["sign_test_p"], t["hodges_lehmann_s"]) == \
        (5, 1.0, 1.0, 0.0)
    assert A.target_verdict({"gmra": 1.0, "gmr": 1.0}, t)["comparison"] == "tie"
    # A GMRa lead of 3 of 4 starts is not significant: a tie.
    few = pc(paired_rows([-0.1, -0.2, -0.3, 0.05]), "k", 30.0)
    assert few["wilcoxon_p"] > 0.05
    assert A.target_verdict({"gmra": 1.0, "gmr": 1.0}, few)["comparison"] == "tie"
    # Success on the same starts: GMR fails at 8 of 10 where GMRa is slower but succeeds.
    # Exact McNemar on 8 discordant pairs, all one way: p = 2 / 2^8; success decides.
    s8 = pc(paired_rows(0.01 * np.arange(1, 11), fail_b=range(8)), "k", 30.0)
    assert (s8["gmra_only_success"], s8["gmr_only_success"]) == (8, 0)
    assert s8["mcnemar_p"] == pytest.approx(2 / 256)
    v = A.target_verdict({"gmra": 1.0, "gmr": 0.2}, s8)
    assert v["met"] and v["decided_on"] == "success (paired)"
    # One start more emptied is not a win by itself (McNemar p = 1); here the censored
    # times (GMR's failure counts 30 s) do not reject either: a tie.
    s1 = pc(paired_rows([0.05, -0.05, 0.02], fail_b=[0]), "k", 30.0)
    assert s1["mcnemar_p"] == 1.0
    assert A.target_verdict({"gmra": 1.0, "gmr": 2 / 3}, s1)["comparison"] == "tie"
    # >= 90 % is needed as well as the win.
    low = A.target_verdict({"gmra": 0.85, "gmr": 0.5}, p)
    assert low["comparison"] == "gmra" and not low["met"] and not low["gmra_success_ok"]
    assert not A.target_verdict({"gmra": None, "gmr": None}, None)["met"]
    assert A.target_verdict({"gmra": 1.0, "gmr": 1.0}, None)["comparison"] == "not run"


def test_quick_evaluation_reports_the_centre_condition(small_config, small_models, tmp_path):
    from dataclasses import replace

    from lfd_drake.eval.report import EvalContext

    cfg = replace(small_config, n_centre=1)
    ctx = EvalContext(seed=0, n_trials=1, out_dir=tmp_path, progress=False)
    rep = ce.evaluate(cfg, small_models, ctx)
    m = rep.metrics
    for cond in ("trained", "random", "centre"):
        for d in ("gmra", "gmr", "teacher"):
            assert 0.0 <= m["success_rate"][cond][d] <= 1.0
            t = m["mean_time_to_empty_s_by_condition"][cond][d]
            assert t is None or 0.0 < t <= cfg.time_limit_s
            qd = m["time_to_empty_s_quantiles"][cond][d]
            assert 0.0 < qd["median"] <= qd["p90"] <= cfg.time_limit_s
        pc = m["paired_time_to_empty"][cond]
        assert pc["gmra_faster"] + pc["gmr_faster"] + pc["ties"] == pc["n_pairs"]
        for pol in ("gmra", "gmr"):  # each policy against the teacher, same start
            pt = m["paired_vs_teacher"][cond][pol]
            assert pt[f"{pol}_faster"] + pt["teacher_faster"] + pt["ties"] == pt["n_pairs"]
    assert m["paired_time_to_empty"]["centre"]["n_pairs"] == 1
    assert [r["driver"] for r in m["trials_centre"]] == ["gmra", "gmr", "teacher"]
    assert m["success_rate"]["centre"]["teacher"] == 1.0  # the teacher sees the ball
    assert "teacher success" in rep.markdown
    for row in m["trials_centre"]:
        assert np.hypot(*row["start_xy"]) <= m["centre_disc"]["radius_m"]
    assert set(m["mean_time_to_empty_s"]) == {"gmra", "gmr"}  # unchanged key
    assert "centre disc" in rep.markdown and "90th" in rep.markdown
    assert set(m["target"]) >= {"met", "comparison", "gmra_success_ok"}
    assert "Target" in rep.markdown and "Wilcoxon" in rep.markdown
    assert (tmp_path / "success_rates.png").stat().st_size > 1000
    assert (tmp_path / "time_to_empty.png").stat().st_size > 1000
    assert "time_to_empty.png" in rep.figures
    # the aliased condition, side by side with the paper's box
    al = m["aliased"]
    assert m["aliasing"]["aliased"] > 2.0 * m["aliasing"]["paper_box"] > 0.0
    assert m["aliasing"]["opposed"]["aliased"] > 0.1 > m["aliasing"]["opposed"]["paper_box"]
    assert [r["driver"] for r in m["trials_aliased"]] == ["gmra", "gmr", "teacher"]
    assert al["success_rate"]["teacher"] == 1.0
    assert al["success_rate"]["gmra"] == 1.0 and al["hopped_sill"]["gmra"] == 1.0
    assert al["reached_back_wall"]["gmra"] == 1.0  # GMRa backs up first, as taught
    assert 0.0 < al["mean_time_to_empty_s"]["gmra"] <= cfg.time_limit_s
    assert set(al["success_rate"]) == {"gmra", "gmr", "teacher"}
    assert al["paired_time_to_empty"]["n_pairs"] == 1
    assert al["divergence"]["n_pairs"] == 1
    cr = m["crossing"]["reproduction_error"]
    assert cr["gmra"] < cr["gmr"]
    assert "where inputs alias" in rep.markdown and "sill box" in rep.markdown
    assert (tmp_path / "aliased_alpha.png").stat().st_size > 1000
    assert "aliased_alpha.png" in rep.figures
