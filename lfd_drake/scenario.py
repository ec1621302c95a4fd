"""The scenario contract, typed configuration and the script entry of scenario packages.

A scenario is a package ``lfd_drake.scenarios.<name>`` (source ``scenarios/<name>/``) whose
``__init__.py`` wires one experiment and exposes the members of :class:`Scenario`. The CLI
(``lfd-drake list|run|evaluate|demo|report``) and ``tests/test_scenario_contract.py``
check every scenario against it with :func:`check_scenario`.

Configuration is a dataclass (learners' own parameter dataclasses nested in it), read with
:func:`pydrake.common.yaml.yaml_load_typed` in layers, each over the previous one::

    Config()  ->  quick.yaml (--quick)  ->  --config FILE.yaml  ->  --set a.b=value ...

``default.yaml`` beside the scenario holds ``Config()`` in full (a test checks they are
equal); ``quick.yaml`` holds only what the quick variant changes. A key that is not a field,
or a value of the wrong type, is a :class:`ConfigError` naming it (the CLI exits 2).
"""

from __future__ import annotations

import dataclasses
import inspect
import sys
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol, runtime_checkable

__all__ = [
    "ConfigError",
    "Scenario",
    "apply_override",
    "check_scenario",
    "config_to_yaml",
    "load_config",
    "load_quick",
    "scenario_main",
]

TrialFn = Callable[[Any, Any, int, int], dict]


class ConfigError(ValueError):
    """A configuration file or override that does not fit the scenario's ``Config``."""


@runtime_checkable
class Scenario(Protocol):
    """What a scenario package exposes (checked by :func:`check_scenario`).

    Attributes:
        NAME: The package name, used on the command line.
        SUMMARY: One line for ``lfd-drake list``.
        DEFAULT_TRIALS: Trials of the full protocol.
        QUICK_TRIALS: Trials of the quick protocol (CI).
        Config: Configuration dataclass; ``Config()`` is the default, ``Config.quick()``
            the quick variant.
        Models: Dataclass of what :meth:`teach` returns (``save(out_dir) -> list[str]``).
        BATCHES: Name -> module-level trial function ``fn(config, models, trial_id, seed)
            -> dict`` of each batch of independent trials of the protocol.
    """

    NAME: str
    SUMMARY: str
    DEFAULT_TRIALS: int
    QUICK_TRIALS: int
    Config: type
    Models: type
    BATCHES: Mapping[str, TrialFn]

    def teach(self, config: Any, seed: int, progress: bool = True) -> Any:
        """Simulated demonstrations -> fitted learners (a ``Models`` instance)."""

    def build_diagram(self, config: Any, models: Any, **kwargs: Any) -> tuple[Any, Any]:
        """The experiment's Diagram and a dataclass of its named parts."""

    def run_episode(self, config: Any, models: Any, seed: int, out_dir: Path,
                    record: bool) -> dict:
        """One episode; writes figures (and ``recording.html`` if ``record``); metrics."""

    def evaluate(self, config: Any, models: Any, ctx: Any) -> Any:
        """The experiment protocol over ``ctx``; a :class:`lfd_drake.eval.report.Report`."""

    def markdown(self, config: Any, metrics: dict) -> str:
        """The body of ``report.md`` from a report's metrics (also ``lfd-drake report``)."""


_MEMBERS = ("NAME", "SUMMARY", "DEFAULT_TRIALS", "QUICK_TRIALS", "Config", "Models",
            "BATCHES", "teach", "build_diagram", "run_episode", "evaluate", "markdown")
_SIGNATURES = {"teach": ("config", "seed"), "build_diagram": ("config", "models"),
               "run_episode": ("config", "models", "seed", "out_dir", "record"),
               "evaluate": ("config", "models", "ctx"), "markdown": ("config", "metrics")}


def check_scenario(module: ModuleType) -> list[str]:
    """Problems of ``module`` against :class:`Scenario` (empty when it conforms)."""
    problems = [f"missing {m}" for m in _MEMBERS if not hasattr(module, m)]
    if problems:
        return problems
    for name, params in _SIGNATURES.items():
        fn = getattr(module, name)
        if not callable(fn):
            problems.append(f"{name} is not callable")
            continue
        got = tuple(inspect.signature(fn).parameters)[:len(params)]
        if got != params:
            problems.append(f"{name} takes {got}, expected leading parameters {params}")
    if not (isinstance(module.Config, type) and dataclasses.is_dataclass(module.Config)):
        problems.append("Config is not a dataclass")
    elif not callable(getattr(module.Config, "quick", None)):
        problems.append("Config has no quick() classmethod")
    if not (isinstance(module.Models, type) and dataclasses.is_dataclass(module.Models)):
        problems.append("Models is not a dataclass")
    if not isinstance(module.BATCHES, Mapping) or not module.BATCHES:
        problems.append("BATCHES is not a non-empty mapping")
    else:
        for batch, fn in module.BATCHES.items():
            if not (inspect.isfunction(fn) and fn.__qualname__ == fn.__name__):
                problems.append(f"BATCHES[{batch!r}] is not a module-level function")
    for attr in ("NAME", "SUMMARY"):
        if not isinstance(getattr(module, attr), str):
            problems.append(f"{attr} is not a str")
    for attr in ("DEFAULT_TRIALS", "QUICK_TRIALS"):
        value = getattr(module, attr)
        if not (isinstance(value, int) and value >= 1):
            problems.append(f"{attr} is not a positive int")
    return problems


# ------------------------------------------------------------------------- configuration
def _yaml_load(schema: type, defaults: Any, *, data: str | None = None,
               filename: str | Path | None = None, what: str) -> Any:
    from pydrake.common.yaml import yaml_load_typed

    try:
        if filename is not None:
            return yaml_load_typed(schema=schema, filename=str(filename), defaults=defaults)
        return yaml_load_typed(schema=schema, data=data, defaults=defaults)
    except FileNotFoundError:
        raise ConfigError(f"{what}: no such file") from None
    except (RuntimeError, ValueError, TypeError, KeyError) as exc:
        message = " ".join(str(exc).split())
        raise ConfigError(f"{what}: {message}") from None


def _scenario_dir(cls: type) -> tuple[Path, ModuleType]:
    module = sys.modules[cls.__module__]
    return Path(module.__file__).resolve().parent, module


def load_quick(cls: type) -> Any:
    """``cls()`` with the quick overrides of its scenario applied.

    The overrides are ``quick.yaml`` beside the module that defines ``cls`` or, for a
    one-file scenario, that module's ``QUICK`` dict (nested like the YAML).
    """
    folder, module = _scenario_dir(cls)
    quick = getattr(module, "QUICK", None)
    if quick is not None:
        from pydrake.common.yaml import yaml_dump

        return _yaml_load(cls, cls(), data=yaml_dump(dict(quick)),
                          what=f"{cls.__module__}.QUICK")
    path = folder / "quick.yaml"
    if not path.is_file():
        raise ConfigError(f"{cls.__module__}: no quick.yaml beside it and no QUICK overrides")
    return _yaml_load(cls, cls(), filename=path, what=str(path))


def apply_override(config: Any, assignment: str) -> Any:
    """``config`` with one ``dotted.key=value`` override (the value is YAML: ``0.5``,
    ``true``, ``[1, 2]``, ``{a: 1}``, ``null``). Raises :class:`ConfigError`."""
    key, sep, value = assignment.partition("=")
    key = key.strip()
    if not sep or not key or any(not part.isidentifier() for part in key.split(".")):
        raise ConfigError(f"--set {assignment!r}: expected KEY=VALUE with a dotted key, "
                          f"e.g. admittance.kp=4.0")
    parts = key.split(".")
    target: Any = config
    for i, part in enumerate(parts):  # name the first unknown part precisely
        fields = {f.name for f in dataclasses.fields(target)} \
            if dataclasses.is_dataclass(target) else None
        if fields is None:
            if isinstance(target, dict):
                break
            raise ConfigError(f"--set {key}: {'.'.join(parts[:i])} is not a section")
        if part not in fields:
            where = ".".join(parts[:i]) or type(config).__name__
            raise ConfigError(f"--set {key}: {where} has no field {part!r}; fields: "
                              f"{', '.join(sorted(fields))}")
        target = getattr(target, part)
    text = "".join(f"{'  ' * i}{p}:\n" for i, p in enumerate(parts[:-1]))
    text += f"{'  ' * (len(parts) - 1)}{parts[-1]}: {value.strip() or 'null'}\n"
    return _yaml_load(type(config), config, data=text, what=f"--set {key}")


def load_config(module: ModuleType, *, quick: bool = False,
                config_file: str | Path | None = None, overrides: Iterable[str] = ()) -> Any:
    """The resolved configuration of ``module``: defaults, quick, file, then overrides."""
    config = module.Config.quick() if quick else module.Config()
    if config_file is not None:
        config = _yaml_load(module.Config, config, filename=config_file, what=str(config_file))
    for assignment in overrides:
        config = apply_override(config, assignment)
    return config


def config_to_yaml(config: Any) -> str:
    """The full configuration as YAML that :func:`load_config` reads back exactly."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(config)


# ------------------------------------------------------------------------- script entry
def scenario_main(module: ModuleType, argv: list[str] | None = None) -> int:
    """Makes a scenario a script: ``python -m lfd_drake.scenarios.NAME {run,evaluate} ...``.

    The options are those of ``lfd-drake run`` / ``lfd-drake evaluate``; the module passed in
    is the one that runs, so an edited copy of a scenario runs its own code.
    """
    from lfd_drake.cli import script_main

    return script_main(module, argv)
