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
directory, unusable ``--scheduler``) print one line and exit with status 2; every option is
checked before anything is created. Ctrl-C prints one line and exits with status 130; an
interrupted ``evaluate`` first writes its partial report (``"partial": true``), and the same
command started again resumes from ``DIR/trials.jsonl`` (``--no-resume`` runs everything
again). ``--jobs`` above the CPU count is capped with a warning unless ``--force-jobs``.
"""

from __future__ import annotations

import argparse
import html
import importlib
import os
import pkgutil
import sys
from pathlib import Path
from types import ModuleType

from lfd_drake import __version__
from lfd_drake.scenario import (  # noqa: F401 - the running machinery, re-exported
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    UsageError,
    _add_eval_options,
    _add_run_options,
    _dispatch,
    _out_dir,
    _Parser,
    _seed_ok,
    evaluate_scenario,
    resolve_config,
    run_scenario,
    scenario_main,
    script_main,
)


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
    from lfd_drake.scenario import check_scenario

    module = importlib.import_module(f"lfd_drake.scenarios.{name}")
    problems = check_scenario(module)
    if problems:
        raise UsageError(f"lfd-drake: scenario {name!r} does not follow the contract of "
                         f"lfd_drake.scenario.Scenario: {'; '.join(problems)}")
    return module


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
    for name, short, long_, metavar, out in (
            ("pool", "pool several evaluations of one scenario",
             "Pool the report.json files of several evaluations (e.g. seeds) of one scenario "
             "with the scenario's own pooling; prints and optionally writes the result.",
             "REPORT.json", ("FILE.json", "also write the pooled result here")),
            ("report", "measured tables (docs/results) from report.json files",
             "Render the scenario's tables from one or more report.json files (or "
             "directories holding one), each stamped with the command, commit and date "
             "that produced it.", "REPORT.json|DIR", ("FILE.md", "write here, not stdout"))):
        p = sub.add_parser(name, help=short, description=long_)
        p.add_argument("reports", nargs="+", metavar=metavar)
        p.add_argument("--out", metavar=out[0], help=out[1])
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
    except KeyboardInterrupt:
        print("lfd-drake: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader stopped reading (``lfd-drake list | head -1``): not an error of ours.
        # Point stdout at /dev/null so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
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
    from lfd_drake.eval.results import render_results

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
    from lfd_drake.eval.pool import pool_main

    return pool_main(args.reports, out=args.out)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
