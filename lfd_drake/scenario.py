"""The scenario contract, typed configuration and the script entry of scenario packages.

A scenario is a package ``lfd_drake.scenarios.<name>`` (source ``scenarios/<name>/``) whose
``__init__.py`` wires one experiment and exposes the members of :class:`Scenario`. The CLI
(``lfd-drake list|run|evaluate|demo|report``) and ``tests/test_scenario_contract.py``
check every scenario against it with :func:`check_scenario`.

Configuration (:mod:`lfd_drake.config`, re-exported here): a dataclass read with
``yaml_load_typed`` in layers -- ``Config()``, ``quick.yaml``, ``--config FILE``, ``--set``.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol, runtime_checkable

from lfd_drake.config import (
    ConfigError,
    apply_override,
    config_to_yaml,
    load_config,
    load_quick,
    load_yaml,
)

__all__ = [
    "ConfigError",
    "Scenario",
    "apply_override",
    "check_scenario",
    "config_to_yaml",
    "load_config",
    "load_quick",
    "load_yaml",
    "evaluate_scenario",
    "run_scenario",
    "scenario_main",
    "script_main",
]

TrialFn = Callable[[Any, Any, int, int], dict]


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


# ------------------------------------------------------------------------- running
EXIT_USAGE = 2


class UsageError(Exception):
    """A user mistake reported as one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one readable line, status 2
        raise UsageError(f"{self.prog}: {message}")



def resolve_config(module: ModuleType, quick: bool = False, config_file: str | None = None,
                   overrides=()):
    """:func:`lfd_drake.scenario.load_config`, with a :class:`UsageError` on a bad key/value."""
    try:
        return load_config(module, quick=quick, config_file=config_file, overrides=overrides)
    except ConfigError as exc:
        raise UsageError(f"lfd-drake: {exc}") from None


def _out_dir(arg: str | None, default: str) -> Path:
    path = Path(arg if arg else default)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".lfd_drake_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"lfd-drake: cannot write to output directory {str(path)!r}: "
                         f"{exc.strerror or exc}") from exc
    return path


def run_scenario(module: ModuleType, *, seed: int = 0, out: Path, record: bool = True,
                 quick: bool = False, progress: bool = True, config=None) -> dict:
    """Teaches and runs one episode of ``module``; writes ``metrics.json``. Returns its doc.

    ``config`` (resolved) overrides the default / quick configuration.
    """
    from lfd_drake.eval.report import envelope, write_json

    if config is None:
        config = resolve_config(module, quick)
    start = time.perf_counter()
    models = module.teach(config, seed, progress=progress)
    metrics = module.run_episode(config, models, seed, out, record)
    doc = envelope(module.NAME, seed, config, metrics, time.perf_counter() - start,
                   quick=quick, recording="recording.html" if record else None)
    write_json(out / "metrics.json", doc)
    return doc


def evaluate_scenario(module: ModuleType, *, seed: int = 0, out: Path, trials: int | None = None,
                      jobs: int = 1, scheduler: str | None = None, quick: bool = False,
                      progress: bool = True, config=None) -> dict:
    """Runs the experiment protocol of ``module``; writes ``report.json`` and ``report.md``."""
    from lfd_drake.eval.report import EvalContext, write_report

    if config is None:
        config = resolve_config(module, quick)
    if trials is None:
        trials = module.QUICK_TRIALS if quick else module.DEFAULT_TRIALS
    start = time.perf_counter()
    models = module.teach(config, seed, progress=progress)
    ctx = EvalContext(seed=seed, n_trials=trials, out_dir=out, jobs=jobs, scheduler=scheduler,
                      progress=progress)
    report = module.evaluate(config, models, ctx)
    json_path, _ = write_report(out, module.NAME, seed, config, report,
                                time.perf_counter() - start)
    return json.loads(json_path.read_text())



# --------------------------------------------------------------------------- parsers
def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--out", metavar="DIR", help="output directory (default runs/SCENARIO/seedN)")
    p.add_argument("--no-record", action="store_true", help="skip the Meshcat recording")
    p.add_argument("--quick", action="store_true", help="the short variant used by tests")
    _add_config_options(p)


def _add_config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE.yaml",
                   help="YAML overrides of the scenario's Config (applied after --quick)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="sets",
                   help="override one field, dotted for nested ones (repeatable), "
                        "e.g. --set trial_duration_s=4.0")


def _add_eval_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=_positive, metavar="N",
                   help="number of trials (default: the scenario's protocol)")
    p.add_argument("--jobs", type=_positive, default=1, metavar="J",
                   help="local worker processes (default 1)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run trials on this Dask scheduler instead of local processes")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default runs/SCENARIO/eval-seedN)")
    p.add_argument("--quick", action="store_true", help="the short variant used by tests")
    _add_config_options(p)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _seed_ok(seed: int) -> int:
    """``--seed`` as an int in ``[0, 2**64)`` (every such seed works in every scenario:
    library seeds are derived through :func:`lfd_drake.seeds.rng`); a usage error otherwise."""
    from lfd_drake.seeds import check_seed

    try:
        return check_seed(seed, "--seed")
    except (TypeError, ValueError):
        raise UsageError(f"lfd-drake: --seed must be >= 0 and < 2**64, got {seed}") from None


def _dispatch(module: ModuleType, args: argparse.Namespace) -> int:
    """Runs ``run`` or ``evaluate`` for ``module`` with parsed options."""
    seed = _seed_ok(args.seed)
    if args.out is not None and not args.out.strip():
        raise UsageError("lfd-drake: --out must not be empty")
    config = resolve_config(module, args.quick, args.config, args.sets)  # before any output
    if args.command == "run":
        out = _out_dir(args.out, f"runs/{module.NAME}/seed{seed}")
        doc = run_scenario(module, seed=seed, out=out, record=not args.no_record,
                           quick=args.quick, config=config)
    else:
        out = _out_dir(args.out, f"runs/{module.NAME}/eval-seed{seed}")
        doc = evaluate_scenario(module, seed=seed, out=out, trials=args.trials,
                                jobs=args.jobs, scheduler=args.scheduler, quick=args.quick,
                                config=config)
    print(json.dumps(doc["metrics"], indent=2)[:4000])
    print(f"wrote {out}")
    return 0



def script_main(module: ModuleType, argv: list[str] | None = None) -> int:
    """Makes a scenario a script: ``python -m lfd_drake.scenarios.NAME {run,evaluate} ...``.

    The options are those of ``lfd-drake run`` / ``lfd-drake evaluate``; the module passed in
    is the one that runs, so an edited copy of a scenario runs its own code.
    """
    prog = module.__name__ if module.__name__ != "__main__" else \
        Path(getattr(module, "__file__", "scenario")).parent.name
    parser = _Parser(prog=prog, description=f"{module.NAME}: {module.SUMMARY}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=_Parser)
    _add_run_options(sub.add_parser("run", help="one teach-and-interact episode"))
    _add_eval_options(sub.add_parser("evaluate", help="the experiment protocol"))
    try:
        return _dispatch(module, parser.parse_args(argv))
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE


scenario_main = script_main
