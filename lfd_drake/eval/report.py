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
from lfd_drake.eval.trials import NOT_RUN, TrialOutcome, TrialStore, run_trials, summarize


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

    Attributes:
        store: Per-trial results file (:class:`~lfd_drake.eval.trials.TrialStore`); a
            trial found there is not run again, every finished one is appended.
        replay: Run nothing: :meth:`run` returns the finished trials and, for the others,
            failed outcomes marked :data:`~lfd_drake.eval.trials.NOT_RUN` (how the report
            of an interrupted evaluation is made from its finished trials).
    """

    seed: int
    n_trials: int | None
    out_dir: Path
    jobs: int = 1
    scheduler: str | None = None
    progress: bool = True
    store: TrialStore | None = None
    replay: bool = False
    finished: dict = field(default_factory=dict, repr=False)

    def run(self, fn: Callable, config: Any, n_trials: int, *, batch: str, models: Any = None,
            desc: str | None = None) -> list[TrialOutcome]:
        """Runs the batch named ``batch`` of independent trials.

        Trial ``i`` runs with :func:`lfd_drake.seeds.trial_seed` ``(seed, batch, i)``; use
        the scenario's ``BATCHES`` key as the name. ``desc`` labels the progress bar
        (default: the batch name).
        """
        key = _call_key(batch, fn, config, models)
        done = dict(self.store.done(key)) if self.store is not None and key else {}
        if self.replay:
            done.update({i: o for (k, i), o in self.finished.items() if k == key})
        for i, o in done.items():
            self.finished[key, i] = o

        def keep(outcome: TrialOutcome) -> None:
            self.finished[key, outcome.trial_id] = outcome
            if self.store is not None and key:
                self.store.put(key, outcome)

        return run_trials(fn, config, n_trials, self.seed, models=models, jobs=self.jobs,
                          scheduler=self.scheduler, progress=self.progress and not self.replay,
                          desc=batch if desc is None else desc, batch=batch, done=done,
                          on_outcome=keep, run_missing=not self.replay)

    @property
    def n_done(self) -> int:
        """Trials finished so far (ok or failed), over every batch."""
        return sum(o.error != NOT_RUN for o in self.finished.values())


def _call_key(batch: str, fn: Callable, config: Any, models: Any) -> str | None:
    """Store key of one ``ctx.run`` call: the batch name and a hash of the trial function,
    configuration and models (``None`` when they cannot be hashed: nothing is stored)."""
    import hashlib
    import pickle

    try:
        h = hashlib.sha256(f"{fn.__module__}.{fn.__qualname__}".encode())
        h.update(json.dumps(to_jsonable(config), sort_keys=True, default=repr).encode())
        h.update(pickle.dumps(models, protocol=4))
    except Exception:  # noqa: BLE001 - an unhashable call is simply not stored
        return None
    return f"{batch}:{h.hexdigest()[:20]}"


def write_report(out_dir: Path, scenario: str, seed: int, config: Any, report: Report,
                 wall_time_s: float, paper_md: str = "", *, partial: bool = False,
                 n_done: int | None = None) -> tuple[Path, Path]:
    """Writes ``report.json`` and ``report.md`` into ``out_dir``.

    ``partial``: the evaluation was interrupted; ``report.json`` then also holds
    ``"partial": true`` and ``n_done`` (trials that finished), and ``report.md`` says so.
    """
    summary = summarize(report.outcomes)
    extra = {"partial": True, "n_done": int(summary["n_trials"] if n_done is None
                                            else n_done)} if partial else {}
    doc = envelope(scenario, seed, config, report.metrics, wall_time_s, trials=summary,
                   figures=report.figures, **extra)
    json_path = write_json(out_dir / "report.json", doc)
    lines = [f"# {scenario} — evaluation report", ""]
    if partial:
        lines += [f"**Partial: the evaluation was interrupted after {extra['n_done']} "
                  "finished trials; run the same command again to resume.**", ""]
    lines += [f"- seed: {seed}", f"- lfd_drake {__version__}, drake {drake_version()}",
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
