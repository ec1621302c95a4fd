"""Every scenario follows lfd_drake.scenario.Scenario; typed configuration and overrides."""

from __future__ import annotations

import dataclasses
import json

import pytest

from lfd_drake import cli
from lfd_drake.paths import scenarios_dir
from lfd_drake.scenario import (
    ConfigError,
    Scenario,
    apply_override,
    check_scenario,
    config_to_yaml,
    load_config,
)

NAMES = cli.scenario_names()


def test_the_shipped_scenarios_are_listed():
    assert {"models_tour", "collaborative_lifting", "baggage_recognition",
            "container_emptying"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_scenario_follows_the_contract(name):
    module = cli.load_scenario(name)
    assert check_scenario(module) == []
    assert isinstance(module, Scenario)
    assert module.NAME == name


@pytest.mark.parametrize("name", NAMES)
def test_default_yaml_is_config_and_yaml_round_trips(name):
    from pydrake.common.yaml import yaml_load_typed

    module = cli.load_scenario(name)
    default = scenarios_dir() / name / "default.yaml"
    if default.is_file():
        assert yaml_load_typed(schema=module.Config, filename=str(default)) == module.Config()
    for config in (module.Config(), module.Config.quick()):
        text = config_to_yaml(config)
        assert yaml_load_typed(schema=module.Config, data=text) == config


@pytest.mark.parametrize("name", NAMES)
def test_quick_differs_from_default(name):
    module = cli.load_scenario(name)
    assert module.Config.quick() != module.Config()


def _first_scalar_field(config):
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, float) and not isinstance(value, bool):
            return f.name, value
    raise AssertionError("no float field")


@pytest.mark.parametrize("name", NAMES)
def test_set_overrides_one_field_and_names_bad_keys(name):
    module = cli.load_scenario(name)
    config = module.Config()
    key, value = _first_scalar_field(config)
    changed = apply_override(config, f"{key}={value * 2 + 1}")
    assert getattr(changed, key) == value * 2 + 1
    assert dataclasses.replace(changed, **{key: value}) == config
    with pytest.raises(ConfigError, match="no field 'no_such_field'"):
        apply_override(config, "no_such_field=1")
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        apply_override(config, "no-equals-sign")
    with pytest.raises(ConfigError, match=key):
        apply_override(config, f"{key}=[1, 2")


@dataclasses.dataclass
class Inner:
    gain: float = 1.0
    names: list[str] = dataclasses.field(default_factory=lambda: ["a"])


@dataclasses.dataclass
class Outer:  # string annotations (from __future__ import annotations) are resolved
    steps: int = 3
    inner: Inner = dataclasses.field(default_factory=Inner)


def test_nested_override_and_config_file(tmp_path):
    config = apply_override(Outer(), "inner.gain=2.5")
    assert config == Outer(inner=Inner(gain=2.5))
    config = apply_override(config, "inner.names=[x, y]")
    assert config.inner.names == ["x", "y"]
    with pytest.raises(ConfigError, match="inner has no field 'gian'"):
        apply_override(config, "inner.gian=1")
    with pytest.raises(ConfigError, match="steps is not a section"):
        apply_override(config, "steps.x=1")

    class Module:  # a stand-in scenario module: only Config is used
        Config = Outer

    path = tmp_path / "c.yaml"
    path.write_text("steps: 7\ninner: {gain: 0.5}\n")
    assert load_config(Module, config_file=path, overrides=["inner.gain=4"]) == \
        Outer(steps=7, inner=Inner(gain=4.0))
    path.write_text("stepz: 7\n")
    with pytest.raises(ConfigError, match="stepz"):
        load_config(Module, config_file=path)
    with pytest.raises(ConfigError, match="no such file"):
        load_config(Module, config_file=tmp_path / "missing.yaml")


def test_cli_set_and_config_errors_exit_2_before_writing(tmp_path, capsys):
    out = tmp_path / "never"
    assert cli.main(["run", "models_tour", "--quick", "--out", str(out),
                     "--set", "no_such_field=1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no field 'no_such_field'" in err and len(err.splitlines()) == 1
    assert not out.exists()
    assert cli.main(["run", "models_tour", "--quick", "--out", str(out),
                     "--config", str(tmp_path / "missing.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["run", "models_tour", "--quick", "--out", ""]) == 2
    assert "--out must not be empty" in capsys.readouterr().err


def test_cli_set_reaches_the_report_config(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["run", "models_tour", "--quick", "--no-record", "--out", str(out),
                     "--set", "duration_s=0.3"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["config"]["duration_s"] == 0.3
    assert "duration_s: 0.3" in doc["config_yaml"]
    assert {"command", "git_commit", "date"} <= set(doc)


def test_the_cli_refuses_a_scenario_that_breaks_the_contract(monkeypatch, capsys):
    import types

    broken = types.ModuleType("lfd_drake.scenarios.broken")
    broken.NAME, broken.SUMMARY = "broken", "no teach"
    monkeypatch.setattr(cli, "scenario_names", lambda: ["broken"])
    monkeypatch.setattr(cli.importlib, "import_module", lambda name: broken)
    assert cli.main(["run", "broken", "--quick"]) == 2
    err = capsys.readouterr().err
    assert "does not follow the contract" in err and "missing teach" in err
