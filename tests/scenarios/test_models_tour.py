"""models_tour through the scenario contract (the CLI runs are in tests/test_cli.py)."""

from __future__ import annotations

import dataclasses

import pytest

from lfd_drake.scenarios import models_tour as tour

ARTICULATED = ["baxter", "arm6", "lift_rig", "human_162cm", "human_188cm"]


def test_config_quick_is_the_quick_overrides():
    quick = tour.Config.quick()
    assert quick == dataclasses.replace(tour.Config(), **tour.QUICK)
    assert quick.duration_s == 0.5 and tour.Config().duration_s == 2.0
    assert isinstance(tour.Config().human_heights_m, list)


def test_config_reads_yaml_typed():
    from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

    config = tour.Config(duration_s=0.3, human_heights_m=[1.5, 1.9])
    assert yaml_load_typed(schema=tour.Config, data=yaml_dump_typed(config)) == config
    assert yaml_load_typed(schema=tour.Config, data="{}") == tour.Config()


@pytest.mark.parametrize("kwargs, field", [({"duration_s": 0.0}, "duration_s"),
                                           ({"time_step_s": 0.1}, "time_step_s")])
def test_config_rejects_bad_values(kwargs, field):
    with pytest.raises(ValueError, match=field):
        tour.Config(**kwargs)


def test_contract_members():
    assert tour.NAME == "models_tour" and tour.QUICK_TRIALS <= tour.DEFAULT_TRIALS
    assert set(tour.BATCHES) == {"perturbed"}
    models = tour.teach(tour.Config.quick(), seed=0, progress=False)
    assert isinstance(models, tour.Models) and dataclasses.is_dataclass(models)
    assert models.save("unused") == [] and tour.Models.load() == models


def test_contract_is_checked_by_the_integrator():
    scenario = pytest.importorskip("lfd_drake.scenario")
    assert scenario.check_scenario(tour) == []


def test_build_diagram_handles_name_the_parts():
    from pydrake.multibody.plant import MultibodyPlant

    config = tour.Config.quick()
    diagram, handles = tour.build_diagram(config, tour.teach(config, 0, progress=False))
    assert dataclasses.is_dataclass(handles)
    assert isinstance(handles.plant, MultibodyPlant) and handles.plant.is_finalized()
    assert handles.articulated == ARTICULATED
    assert set(handles.posture_holds) == set(ARTICULATED)
    assert {"baxter", "table", "bag", "block_red", "block_green", "obstacle", "arm6",
            "container", "ball", "lift_rig", "beam", *ARTICULATED} == set(handles.instances)
    for key, hold in handles.posture_holds.items():
        n = handles.plant.num_actuated_dofs(handles.instances[key])
        assert hold.get_output_port().size() == 2 * n, key
    assert handles.zero_actuation.get_output_port().size() == handles.plant.num_actuators()
    assert diagram.GetSubsystemByName("zero_actuation") is handles.zero_actuation


def test_run_episode_quick_metrics(tmp_path):
    config = tour.Config.quick()
    models = tour.teach(config, 0, progress=False)
    metrics = tour.run_episode(config, models, seed=0, out_dir=tmp_path, record=False)
    assert metrics["n_model_instances"] == 13 and metrics["n_actuators"] == 54
    # 78 bodies: Baxter's electric gripper base is a link of its own on each hand.
    assert metrics["n_positions"] == 84 and metrics["n_bodies"] == 78
    assert list(metrics["final_posture_error"]) == ARTICULATED
    assert max(metrics["max_posture_error"].values()) < 0.05
    assert metrics["ball_in_container"] is True
    assert metrics["sim_time_s"] == 0.5 and metrics["real_time_factor"] > 0
    assert metrics["recorded_models"] == []
    assert not list(tmp_path.iterdir())  # no recording, no model files


def test_markdown_from_metrics():
    metrics = {"n_trials": 4, "n_ok": 3, "ball_in_container_rate": 0.75,
               "real_time_factor_mean": 1.234,
               "final_posture_error": {"arm6": {"mean": 0.001, "max": 0.002}}}
    md = tour.markdown(tour.Config.quick(), metrics)
    assert "(3/4 trials ok), after 0.5 s." in md
    assert "| arm6 | 0.0010 | 0.0020 |" in md
    assert "75% of trials; mean real-time factor 1.23." in md
