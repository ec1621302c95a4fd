"""The ``lfd-drake`` console script.

Commands::

    lfd-drake list
    lfd-drake run SCENARIO [--seed N] [--out DIR] [--no-record] [--quick]
                           [--config FILE.yaml] [--set KEY=VALUE ...]
    lfd-drake evaluate SCENARIO [--trials N] [--jobs J] [--scheduler tcp://HOST:PORT]
                                [--seed N] [--out DIR] [--quick]
                                [--config FILE.yaml] [--set KEY=VALUE ...]
    lfd-drake demo [--out DIR] [--seed N]
    lfd-drake pool REPORT.json ... [--out FILE.json]
    lfd-drake report REPORT.json|DIR ... [--out FILE.md]

A scenario is a package of :mod:`lfd_drake.scenarios` following the contract of
:class:`lfd_drake.scenario.Scenario`; its configuration is resolved by
:func:`lfd_drake.scenario.load_config` (defaults, ``--quick``, ``--config``, ``--set``).
Every scenario is also a script (``python -m lfd_drake.scenarios.NAME run --help``).

Usage errors (unknown scenario, bad option or configuration key, unwritable output
directory) print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import html
import importlib
import json
import pkgutil
import sys
import time
from pathlib import Path
from types import ModuleType

from lfd_drake import __version__

EXIT_USAGE = 2


class UsageError(Exception):
    """A user mistake reported as one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one readable line, status 2
        raise UsageError(f"{self.prog}: {message}")


# --------------------------------------------------------------------------- scenarios
def scenario_names() -> list[str]:
    """Names of the scenario modules shipped in :mod:`lfd_drake.scenarios`."""
    import lfd_drake.scenarios as pkg

    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.name.startswith("_"))


def load_scenario(name: str) -> ModuleType:
    """Imports scenario ``name``; raises :class:`UsageError` listing the known ones."""
    names = scenario_names()
    if name not in names:
        raise UsageError(f"lfd-drake: unknown scenario {name!r}; known: {', '.join(names)}")
    return importlib.import_module(f"lfd_drake.scenarios.{name}")


def resolve_config(module: ModuleType, quick: bool = False, config_file: str | None = None,
                   overrides=()):
    """:func:`lfd_drake.scenario.load_config`, with a :class:`UsageError` on a bad key/value."""
    from lfd_drake.scenario import ConfigError, load_config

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


def demo(out: Path, seed: int = 0, progress: bool = True) -> Path:
    """Every scenario in quick mode with a recording, then ``index.html`` linking them."""
    rows = []
    for name in scenario_names():
        module = load_scenario(name)
        sub = out / name
        sub.mkdir(parents=True, exist_ok=True)
        print(f"[demo] {name}: {module.SUMMARY}", flush=True)
        try:
            doc = run_scenario(module, seed=seed, out=sub, record=True, quick=True,
                               progress=progress)
            rows.append((name, module.SUMMARY, doc, None))
        except Exception as exc:  # noqa: BLE001 - one broken scenario must not hide the rest
            rows.append((name, module.SUMMARY, None, f"{type(exc).__name__}: {exc}"))
            print(f"[demo] {name} FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
    index = out / "index.html"
    index.write_text(_index_html(rows, seed, out), encoding="utf-8")
    failed = [r[0] for r in rows if r[3]]
    print(f"[demo] wrote {index}" + (f" ({len(failed)} failed: {', '.join(failed)})"
                                     if failed else ""))
    if failed:
        raise RuntimeError(f"demo scenarios failed: {', '.join(failed)}")
    return index


def _scalar_rows(metrics: dict, limit: int = 14) -> list[tuple[str, str]]:
    """The first scalar metrics (numbers, booleans, short strings), flattened one level."""
    out = []
    for key, value in metrics.items():
        items = value.items() if isinstance(value, dict) else [(None, value)]
        for sub, v in items:
            if isinstance(v, bool) or (isinstance(v, str) and len(v) < 40):
                text = str(v)
            elif isinstance(v, (int, float)):
                text = f"{v:.4g}"
            else:
                continue
            out.append((key if sub is None else f"{key}.{sub}", text))
            if len(out) >= limit:
                return out
    return out


def _index_html(rows, seed, out: Path) -> str:
    esc = html.escape
    items = []
    for name, summary, doc, error in rows:
        if error:
            body = f"<p class='err'>failed: {esc(error)}</p>"
        else:
            table = "".join(f"<tr><td>{esc(k)}</td><td>{esc(v)}</td></tr>"
                            for k, v in _scalar_rows(doc["metrics"]))
            figures = "".join(
                f"<a href='{esc(name)}/{esc(f.name)}'><img src='{esc(name)}/{esc(f.name)}' "
                f"alt='{esc(f.name)}'></a>" for f in sorted((out / name).glob("*.png")))
            body = (f"<p><a href='{esc(name)}/recording.html'>recording</a> · "
                    f"<a href='{esc(name)}/metrics.json'>metrics.json</a> · "
                    f"wall time {doc['wall_time_s']:.1f} s</p>"
                    f"<table>{table}</table><div class='figs'>{figures}</div>")
        items.append(f"<section><h2>{esc(name)}</h2><p>{esc(summary)}</p>{body}</section>")
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>lfd_drake demo</title>"
            "<style>body{font-family:sans-serif;max-width:64em;margin:2em auto}"
            "td{padding:.1em .8em;border-bottom:1px solid #ddd;font-size:90%}"
            ".figs img{height:160px;margin:.3em;border:1px solid #ccc}.err{color:#b00}"
            "</style></head>"
            f"<body><h1>lfd_drake {__version__} demo (seed {seed})</h1>"
            "<p>Every scenario in quick mode; open a recording and press play in its "
            "Animations panel.</p>" + "".join(items) + "</body></html>\n")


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
    if seed < 0:
        raise UsageError(f"lfd-drake: --seed must be >= 0, got {seed}")
    return seed


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="lfd-drake",
                     description="Learning cooperative human-robot tasks from demonstration, "
                                 "as Drake diagrams.")
    parser.add_argument("--version", action="version", version=f"lfd_drake {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=_Parser)
    sub.add_parser("list", help="scenario names with one line each",
                   description="List the scenarios.")
    p = sub.add_parser("run", help="one teach-and-interact episode",
                       description="Teach from simulated demonstrations, run one episode, write "
                                   "DIR/metrics.json, DIR/recording.html and figures.")
    p.add_argument("scenario")
    _add_run_options(p)
    p = sub.add_parser("evaluate", help="the scenario's experiment protocol",
                       description="Run the scenario's experiment; write DIR/report.json, "
                                   "DIR/report.md and figures.")
    p.add_argument("scenario")
    _add_eval_options(p)
    p = sub.add_parser("demo", help="every scenario in quick mode with recordings (main job)",
                       description="Run every scenario in quick mode with a recording and write "
                                   "DIR/index.html linking them.")
    p.add_argument("--out", metavar="DIR", default="runs/demo", help="default runs/demo")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p = sub.add_parser("pool", help="pool several evaluations of one scenario",
                       description="Pool the report.json files of several evaluations (e.g. "
                                   "seeds) of one scenario with the scenario's own pooling; "
                                   "prints and optionally writes the pooled comparison.")
    p.add_argument("reports", nargs="+", metavar="REPORT.json")
    p.add_argument("--out", metavar="FILE.json", help="also write the pooled result here")
    p = sub.add_parser("report", help="measured tables (docs/results) from report.json files",
                       description="Render the scenario's tables from one or more report.json "
                                   "files (or directories holding one), each stamped with the "
                                   "command, commit and date that produced it.")
    p.add_argument("reports", nargs="+", metavar="REPORT.json|DIR")
    p.add_argument("--out", metavar="FILE.md", help="write here instead of printing")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lfd-drake``; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        if args.command == "list":
            for name in scenario_names():
                print(f"{name:24s} {load_scenario(name).SUMMARY}")
            return 0
        if args.command == "demo":
            demo(_out_dir(args.out, "runs/demo"), seed=_seed_ok(args.seed))
            return 0
        if args.command == "pool":
            return _pool(args)
        if args.command == "report":
            return _report(args)
        return _dispatch(load_scenario(args.scenario), args)
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE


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


def _report_paths(items: list[str]) -> list[Path]:
    paths = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            path = path / "report.json"
        if not path.is_file():
            raise UsageError(f"lfd-drake: no report.json at {str(path)!r}")
        paths.append(path)
    return paths


def _report(args: argparse.Namespace) -> int:
    """``lfd-drake report``: the scenario's markdown for each report, stamped."""
    from lfd_drake.eval.report import render_results

    paths = _report_paths(args.reports)
    try:
        text = render_results(paths, load_scenario)
    except ValueError as exc:
        raise UsageError(f"lfd-drake: {exc}") from None
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}")
    else:
        print(text)
    return 0


def _pool(args: argparse.Namespace) -> int:
    """``lfd-drake pool``: the scenario's pooled comparison over several reports."""
    from lfd_drake.eval.pool import pool_reports

    paths = _report_paths(args.reports)
    try:
        pooled = pool_reports(paths)
    except ValueError as exc:
        raise UsageError(f"lfd-drake: {exc}") from None
    text = json.dumps(pooled, indent=2)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
        print(f"wrote {args.out}")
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


scenario_main = script_main  # the name scenario files used before lfd_drake.scenario


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
