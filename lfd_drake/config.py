"""Typed configuration of scenarios: dataclasses read with ``yaml_load_typed`` in layers.

A scenario's configuration is a dataclass (learners' own parameter dataclasses nested in
it), read with :func:`pydrake.common.yaml.yaml_load_typed` in layers, each over the previous
one::

    Config()  ->  quick.yaml (--quick)  ->  --config FILE.yaml  ->  --set a.b=value ...

``default.yaml`` beside the scenario holds ``Config()`` in full (a test checks they are
equal); ``quick.yaml`` holds only what the quick variant changes. A key that is not a field,
or a value of the wrong type, is a :class:`ConfigError` naming it (the CLI exits 2).
Dataclasses written with ``from __future__ import annotations`` work: their string
annotations are resolved before loading.
"""

from __future__ import annotations

import dataclasses
import sys
import typing
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType
from typing import Any

__all__ = ["ConfigError", "apply_override", "config_to_yaml", "load_config", "load_quick",
           "load_yaml", "resolve_types"]


class ConfigError(ValueError):
    """A configuration file or override that does not fit the scenario's ``Config``."""


def resolve_types(cls: type) -> type:
    """Replaces string annotations of dataclass ``cls`` (and of the dataclasses nested in
    it) by the types they name, as ``yaml_load_typed`` reads ``dataclasses.fields`` as is."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)) or \
            getattr(cls, "__lfd_types_resolved__", False):
        return cls
    hints = typing.get_type_hints(cls, vars(sys.modules[cls.__module__]))
    for f in dataclasses.fields(cls):
        f.type = hints.get(f.name, f.type)
    cls.__lfd_types_resolved__ = True
    for f in dataclasses.fields(cls):
        for arg in (f.type, *typing.get_args(f.type)):
            resolve_types(arg)
    return cls


def load_yaml(schema: type, defaults: Any, *, data: str | None = None,
               filename: str | Path | None = None, what: str) -> Any:
    """``yaml_load_typed`` of a file or text over ``defaults``; :class:`ConfigError` naming
    ``what`` on a missing file, an unknown key or a bad value."""
    from pydrake.common.yaml import yaml_load_typed

    resolve_types(schema)
    try:
        if filename is not None:
            return yaml_load_typed(schema=schema, filename=str(filename), defaults=defaults)
        return yaml_load_typed(schema=schema, data=data, defaults=defaults)
    except FileNotFoundError:
        raise ConfigError(f"{what}: no such file") from None
    except Exception as exc:  # noqa: BLE001 - yaml, type and schema errors alike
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

        return load_yaml(cls, cls(), data=yaml_dump(dict(quick)),
                          what=f"{cls.__module__}.QUICK")
    path = folder / "quick.yaml"
    if not path.is_file():
        raise ConfigError(f"{cls.__module__}: no quick.yaml beside it and no QUICK overrides")
    return load_yaml(cls, cls(), filename=path, what=str(path))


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
    return load_yaml(type(config), config, data=text, what=f"--set {key}")


def load_config(module: ModuleType, *, quick: bool = False,
                config_file: str | Path | None = None, overrides: Iterable[str] = ()) -> Any:
    """The resolved configuration of ``module``: defaults, quick, file, then overrides."""
    config = module.Config.quick() if quick else module.Config()
    if config_file is not None:
        config = load_yaml(module.Config, config, filename=config_file, what=str(config_file))
    for assignment in overrides:
        config = apply_override(config, assignment)
    return config


def config_to_yaml(config: Any) -> str:
    """The full configuration as YAML that :func:`load_config` reads back exactly."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(config)
