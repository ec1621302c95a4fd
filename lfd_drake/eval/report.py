"""Report envelopes: ``metrics.json`` (one episode) and ``report.json``/``report.md``.

Every file carries the same envelope so results can be traced back::

    {"scenario": ..., "seed": ..., "lfd_drake_version": ..., "drake_version": ...,
     "wall_time_s": ..., "config": {...dataclass fields...}, "metrics": {...}}

``report.json`` adds ``trials`` (counts and, for each failing trial, its seed and
traceback). This module does not import pydrake at import time.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lfd_drake import __version__
from lfd_drake.eval.trials import TrialOutcome, run_trials, summarize


def drake_version() -> str:
    """Installed Drake version (from package metadata; does not import pydrake)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("drake")
    except PackageNotFoundError:  # pragma: no cover
        return "unknown"


def to_jsonable(value: Any) -> Any:
    """Converts numpy values, dataclasses, paths and tuples to plain JSON types.

    Non-finite floats become ``None`` (strict JSON has no NaN).
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def git_commit() -> str | None:
    """The commit of the lfd_drake checkout this runs from (``None`` outside a checkout)."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        res = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if res.returncode != 0:
        return None
    status = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--", "."],
                            capture_output=True, text=True, timeout=10).stdout.strip()
    return res.stdout.strip() + ("+dirty" if status else "")


def _config_yaml(config: Any) -> str | None:
    if not (dataclasses.is_dataclass(config) and not isinstance(config, type)):
        return None
    from lfd_drake.config import config_to_yaml

    try:
        return config_to_yaml(config)
    except Exception:  # noqa: BLE001 - a config yaml_dump_typed cannot write is echoed as JSON
        return None


def envelope(scenario: str, seed: int, config: Any, metrics: dict, wall_time_s: float,
             **extra: Any) -> dict:
    """The common header of ``metrics.json`` and ``report.json``.

    ``config`` is the resolved configuration as JSON, ``config_yaml`` the same as YAML that
    reads back exactly (infinities included); ``command``, ``git_commit`` and ``date`` say
    what produced the file.
    """
    import datetime
    import sys

    doc = {
        "scenario": scenario,
        "seed": int(seed),
        "lfd_drake_version": __version__,
        "drake_version": drake_version(),
        "wall_time_s": float(wall_time_s),
        "command": " ".join(["lfd-drake" if i == 0 else a for i, a in enumerate(sys.argv)]),
        "git_commit": git_commit(),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "config": to_jsonable(config),
        "config_yaml": _config_yaml(config),
        "metrics": to_jsonable(metrics),
    }
    doc.update(to_jsonable(extra))
    return doc


def write_json(path: str | Path, doc: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(to_jsonable(doc), indent=2, sort_keys=False, allow_nan=False)
                    + "\n", encoding="utf-8")
    return path


@dataclass
class Report:
    """What a scenario's ``evaluate`` returns.

    Attributes:
        metrics: The scenario's metrics (keys documented in the README).
        markdown: Body of ``report.md`` (tables beside the paper's numbers).
        figures: File names of figures written into the output directory.
        outcomes: All trial outcomes (failures are listed in ``report.json``).
    """

    metrics: dict
    markdown: str
    figures: list[str] = field(default_factory=list)
    outcomes: list[TrialOutcome] = field(default_factory=list)


@dataclass
class EvalContext:
    """How ``evaluate`` should run its trials, and where it writes.

    Scenarios call :meth:`run` for each batch of independent trials of their protocol.
    """

    seed: int
    n_trials: int | None
    out_dir: Path
    jobs: int = 1
    scheduler: str | None = None
    progress: bool = True

    def run(self, fn: Callable, config: Any, n_trials: int, *, batch: str, models: Any = None,
            desc: str | None = None) -> list[TrialOutcome]:
        """Runs the batch named ``batch`` of independent trials.

        Trial ``i`` runs with :func:`lfd_drake.seeds.trial_seed` ``(seed, batch, i)``; use
        the scenario's ``BATCHES`` key as the name. ``desc`` labels the progress bar
        (default: the batch name).
        """
        return run_trials(fn, config, n_trials, self.seed, models=models, jobs=self.jobs,
                          scheduler=self.scheduler, progress=self.progress,
                          desc=batch if desc is None else desc, batch=batch)


def write_report(out_dir: Path, scenario: str, seed: int, config: Any, report: Report,
                 wall_time_s: float, paper_md: str = "") -> tuple[Path, Path]:
    """Writes ``report.json`` and ``report.md`` into ``out_dir``."""
    summary = summarize(report.outcomes)
    doc = envelope(scenario, seed, config, report.metrics, wall_time_s, trials=summary,
                   figures=report.figures)
    json_path = write_json(out_dir / "report.json", doc)
    lines = [f"# {scenario} — evaluation report", "",
             f"- seed: {seed}", f"- lfd_drake {__version__}, drake {drake_version()}",
             f"- wall time: {wall_time_s:.1f} s",
             f"- trials: {summary['n_ok']} ok, {summary['n_failed']} failed", "",
             report.markdown.strip(), ""]
    if summary["failures"]:
        lines += ["## Failed trials", ""]
        for f in summary["failures"]:
            lines += [f"- trial {f['trial_id']} (seed {f['seed']}): `{f['error']}`"]
        lines.append("")
    for fig in report.figures:
        lines += [f"![{fig}]({fig})", ""]
    md_path = out_dir / "report.md"
    md_path.write_text("\n".join(lines) + paper_md, encoding="utf-8")
    return json_path, md_path
