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
                      progress: bool = True, config=None, resume: bool = True) -> dict:
    """Runs the experiment protocol of ``module``; writes ``report.json`` and ``report.md``.

    Every finished trial is appended to ``out/trials.jsonl``
    (:class:`lfd_drake.eval.trials.TrialStore`). With ``resume`` (default) the trials found
    there from an earlier run with the same scenario, seed, configuration and code are not
    run again, so an interrupted evaluation started again with the same arguments gives the
    report of an uninterrupted one.

    On ``KeyboardInterrupt`` (Ctrl-C, SIGINT) queued trials are cancelled, the report is
    made by the scenario's ``evaluate`` from the finished trials only (the others count as
    not run) and written with ``"partial": true`` and ``n_done``; the returned document
    then has ``partial`` true (the CLI exits 130).
    """
    import signal

    from lfd_drake.eval.report import EvalContext, Report, write_report
    from lfd_drake.eval.trials import TrialStore

    if config is None:
        config = resolve_config(module, quick)
    if trials is None:
        trials = module.QUICK_TRIALS if quick else module.DEFAULT_TRIALS
    start = time.perf_counter()
    store = TrialStore(Path(out) / TRIALS_FILE, run_fingerprint(module, seed, config),
                       resume=resume)
    if store.n_loaded and progress:
        print(f"resuming: {store.n_loaded} finished trials from {store.path}", file=sys.stderr,
              flush=True)
    elif store.discarded and resume and progress:
        print(f"not resuming: {store.path} was written by another scenario, seed, "
              f"configuration or code; starting afresh", file=sys.stderr, flush=True)
    ctx = EvalContext(seed=seed, n_trials=trials, out_dir=out, jobs=jobs, scheduler=scheduler,
                      progress=progress, store=store)
    partial = False
    try:
        models = module.teach(config, seed, progress=progress)
        report = module.evaluate(config, models, ctx)
    except KeyboardInterrupt:
        partial = True
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # the partial report is kept
        try:
            ctx.replay = True
            report = None
            if "models" in locals():
                try:
                    report = module.evaluate(config, models, ctx)
                except Exception:  # noqa: BLE001 - too few trials for the scenario's tables
                    report = None
            if report is None:
                report = Report(metrics={}, markdown="The evaluation was interrupted before "
                                "the scenario's tables could be made.",
                                outcomes=list(ctx.finished.values()))
            json_path, _ = write_report(out, module.NAME, seed, config, report,
                                        time.perf_counter() - start, partial=True,
                                        n_done=ctx.n_done)
        finally:
            signal.signal(signal.SIGINT, previous)
    if not partial:
        json_path, _ = write_report(out, module.NAME, seed, config, report,
                                    time.perf_counter() - start)
    return json.loads(json_path.read_text())


#: The per-trial results file an evaluation writes into its output directory.
TRIALS_FILE = "trials.jsonl"


def run_fingerprint(module: ModuleType, seed: int, config) -> str:
    """What makes two evaluations' trials interchangeable: scenario, seed, resolved
    configuration, lfd_drake version and a hash of the code and model files (lfd_drake,
    the scenario's sources, the model package)."""
    import hashlib

    from lfd_drake import __version__
    from lfd_drake.eval.report import to_jsonable

    h = hashlib.sha256()
    h.update(json.dumps([module.NAME, int(seed), __version__, to_jsonable(config)],
                        sort_keys=True, default=repr).encode())
    for path in _code_files(module):
        h.update(str(path.name).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _code_files(module: ModuleType) -> list[Path]:
    import lfd_drake
    from lfd_drake.paths import models_dir

    roots = {Path(lfd_drake.__file__).resolve().parent, models_dir().resolve()}
    if getattr(module, "__file__", None):
        roots.add(Path(module.__file__).resolve().parent)
    files = set()
    for root in roots:
        for suffix in ("py", "yaml", "sdf", "urdf", "xml"):
            files.update(p for p in root.rglob(f"*.{suffix}") if "__pycache__" not in p.parts)
    return sorted(files)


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
                   help="local worker processes (default 1; capped at the CPU count)")
    p.add_argument("--force-jobs", action="store_true",
                   help="use --jobs even when it exceeds the CPU count")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run trials on this Dask scheduler instead of local processes")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (default runs/SCENARIO/eval-seedN)")
    p.add_argument("--quick", action="store_true", help="the short variant used by tests")
    p.add_argument("--no-resume", action="store_true",
                   help="run every trial again, ignoring DIR/trials.jsonl of an earlier run")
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


EXIT_INTERRUPTED = 130


def _cpu_count() -> int:
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _jobs_ok(jobs: int, force: bool) -> int:
    """``--jobs`` capped at the CPU count (one warning line) unless ``--force-jobs``."""
    cpus = _cpu_count()
    if jobs > cpus and not force:
        print(f"lfd-drake: warning: --jobs {jobs} is more than the {cpus} CPUs here; using "
              f"{cpus} (each worker is a Drake process; --force-jobs keeps {jobs})",
              file=sys.stderr)
        return cpus
    return jobs


def check_scheduler(address: str, timeout_s: float = 10.0) -> None:
    """Raises :class:`UsageError` (one line) unless ``address`` is a Dask scheduler with at
    least one worker, reachable within ``timeout_s``."""
    import re

    if not re.fullmatch(r"(tcp|tls)://[^\s:/]+:\d{1,5}", address or ""):
        raise UsageError(f"lfd-drake: --scheduler must look like tcp://HOST:PORT, got "
                         f"{address!r}")
    if not 0 < int(address.rsplit(":", 1)[1]) < 65536:
        raise UsageError(f"lfd-drake: --scheduler port out of range in {address!r}")
    import socket

    host, port = address.split("://", 1)[1].rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise UsageError(f"lfd-drake: cannot reach the Dask scheduler at {address}: "
                         f"{exc.strerror or exc}") from None
    try:
        from dask.distributed import Client
    except ImportError:
        raise UsageError("lfd-drake: --scheduler needs dask.distributed: "
                         "pip install 'lfd_drake[cluster]'") from None
    import logging

    quiet = [logging.getLogger(n) for n in ("distributed", "distributed.client",
                                               "distributed.comm", "tornado", "asyncio")]
    levels = [lg.level for lg in quiet]
    for lg in quiet:
        lg.setLevel(logging.CRITICAL)
    try:
        with Client(address, timeout=f"{timeout_s}s") as client:
            workers = client.scheduler_info().get("workers", {})
            if not workers:
                raise UsageError(f"lfd-drake: the Dask scheduler at {address} has no workers")
    except UsageError:
        raise
    except Exception as exc:  # noqa: BLE001 - any connection failure is a usage error
        text = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise UsageError(f"lfd-drake: cannot use the Dask scheduler at {address}: "
                         f"{text}") from None
    finally:
        for lg, level in zip(quiet, levels, strict=True):
            lg.setLevel(level)


def _dispatch(module: ModuleType, args: argparse.Namespace) -> int:
    """Runs ``run`` or ``evaluate`` for ``module`` with parsed options.

    Every option is checked before anything is created (output directory, teaching):
    seed, ``--out``, configuration, and for ``evaluate`` ``--jobs`` (capped at the CPU
    count unless ``--force-jobs``) and ``--scheduler`` (reachable, with workers).
    Ctrl-C gives one line and exit status 130; an interrupted ``evaluate`` first writes its
    partial report (see :func:`evaluate_scenario`).
    """
    seed = _seed_ok(args.seed)
    if args.out is not None and not args.out.strip():
        raise UsageError("lfd-drake: --out must not be empty")
    config = resolve_config(module, args.quick, args.config, args.sets)  # before any output
    try:
        if args.command == "run":
            out = _out_dir(args.out, f"runs/{module.NAME}/seed{seed}")
            doc = run_scenario(module, seed=seed, out=out, record=not args.no_record,
                               quick=args.quick, config=config)
        else:
            jobs = _jobs_ok(args.jobs, args.force_jobs)
            if args.scheduler is not None:
                check_scheduler(args.scheduler)
            out = _out_dir(args.out, f"runs/{module.NAME}/eval-seed{seed}")
            doc = evaluate_scenario(module, seed=seed, out=out, trials=args.trials,
                                    jobs=jobs, scheduler=args.scheduler, quick=args.quick,
                                    config=config, resume=not args.no_resume)
            if doc.get("partial"):
                print(f"lfd-drake: interrupted: {doc['n_done']} trials finished; partial "
                      f"report in {out / 'report.json'} (the same command resumes)",
                      file=sys.stderr, flush=True)
                return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print("lfd-drake: interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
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
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


scenario_main = script_main
