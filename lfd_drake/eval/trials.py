"""Run independent trials locally (process pool) or on a Dask cluster.

Each trial is a call ``fn(config, models, trial_id, seed) -> dict`` of a module-level
function (pydrake systems cannot be pickled, so every trial builds its own diagram inside
the worker). The per-trial seed is :func:`lfd_drake.seeds.trial_seed` of
``(seed, batch, trial_id)``, so ``--jobs 1``, a local pool and a Dask cluster give identical
results. A trial that raises is reported with its seed and traceback; the others finish.

Local workers are started with the ``spawn`` method (forking a process that already runs
Drake/Meshcat threads is unsafe) and BLAS is pinned to one thread in every trial, which on
small matrices is faster and keeps results bit-identical across job counts.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from tqdm.auto import tqdm

from lfd_drake.seeds import rng, trial_seed

TrialFn = Callable[[Any, Any, int, int], dict]


@dataclass
class TrialOutcome:
    """Result of one trial.

    Attributes:
        trial_id: Index of the trial in ``range(n_trials)``.
        seed: The seed the trial ran with (re-run a single trial with it).
        ok: False when the trial raised.
        metrics: What the trial function returned (empty on failure).
        error: ``"ExceptionType: message"`` on failure.
        traceback: Formatted traceback on failure.
        wall_time_s: Wall time of the trial inside its worker.
    """

    trial_id: int
    seed: int
    ok: bool
    metrics: dict = field(default_factory=dict)
    error: str | None = None
    traceback: str | None = None
    wall_time_s: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


def run_one(fn: TrialFn, config: Any, models: Any, trial_id: int, seed: int) -> TrialOutcome:
    """Runs one trial, capturing any exception. This is what workers execute."""
    from threadpoolctl import threadpool_limits

    start = time.perf_counter()
    try:
        with threadpool_limits(limits=1):
            metrics = fn(config, models, trial_id, seed)
        if not isinstance(metrics, dict):
            raise TypeError(f"trial function must return a dict, got {type(metrics).__name__}")
        return TrialOutcome(trial_id, seed, True, metrics,
                            wall_time_s=time.perf_counter() - start)
    except Exception as exc:  # noqa: BLE001 - a failing trial must not stop the others
        return TrialOutcome(trial_id, seed, False, {}, f"{type(exc).__name__}: {exc}",
                            traceback.format_exc(), time.perf_counter() - start)


def run_trials(fn: TrialFn, config: Any, n_trials: int, seed: int, *, models: Any = None,
               jobs: int = 1, scheduler: str | None = None, progress: bool = True,
               desc: str = "trials", batch: str = "trials") -> list[TrialOutcome]:
    """Runs ``n_trials`` independent trials and returns their outcomes sorted by trial id.

    Args:
        fn: Module-level trial function ``fn(config, models, trial_id, seed) -> dict``.
        config: Scenario configuration (picklable, e.g. a dataclass).
        n_trials: Number of trials (>= 1).
        seed: Run seed, an int in ``[0, 2**64)``.
        models: Fitted learners shared by all trials (picklable; learners are numpy-based).
        jobs: Local worker processes; 1 runs in this process.
        scheduler: Dask scheduler address (``tcp://host:port``); overrides ``jobs``.
        progress: Show a tqdm bar.
        desc: Label of the bar.
        batch: Name of the batch: trial ``i`` runs with
            :func:`lfd_drake.seeds.trial_seed` ``(seed, batch, i)``, so two batches of one
            run, and the same batch of two run seeds, never share a trial seed.
    """
    if n_trials < 1:
        raise ValueError(f"n_trials must be >= 1, got {n_trials}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    seeds = [trial_seed(seed, batch, i) for i in range(n_trials)]
    bar = tqdm(total=n_trials, desc=desc, disable=not progress, leave=False)
    outcomes: list[TrialOutcome] = []
    try:
        if scheduler:
            outcomes = _run_dask(fn, config, models, seeds, scheduler, bar)
        elif jobs == 1 or n_trials == 1:
            for i, s in enumerate(seeds):
                outcomes.append(run_one(fn, config, models, i, s))
                bar.update()
        else:
            ctx = multiprocessing.get_context("spawn")
            with cf.ProcessPoolExecutor(max_workers=min(jobs, n_trials), mp_context=ctx) as ex:
                futures = [ex.submit(run_one, fn, config, models, i, s)
                           for i, s in enumerate(seeds)]
                for fut in cf.as_completed(futures):
                    outcomes.append(fut.result())
                    bar.update()
    finally:
        bar.close()
    return sorted(outcomes, key=lambda o: o.trial_id)


def _run_dask(fn, config, models, seeds, scheduler, bar) -> list[TrialOutcome]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError(
            "--scheduler needs dask.distributed: pip install 'lfd_drake[cluster]'") from exc
    with Client(scheduler, timeout="20s") as client:
        shared = client.scatter([config, models], broadcast=True)
        futures = [client.submit(run_one, fn, shared[0], shared[1], i, s, pure=False)
                   for i, s in enumerate(seeds)]
        outcomes = []
        for fut in as_completed(futures):
            outcomes.append(fut.result())
            bar.update()
    return outcomes


def summarize(outcomes: list[TrialOutcome]) -> dict:
    """Counts and failures of a list of outcomes, for reports."""
    failed = [o for o in outcomes if not o.ok]
    return {
        "n_trials": len(outcomes),
        "n_ok": len(outcomes) - len(failed),
        "n_failed": len(failed),
        "failures": [{"trial_id": o.trial_id, "seed": o.seed, "error": o.error,
                      "traceback": o.traceback} for o in failed],
    }


def probe_trial(config: dict, models: Any, trial_id: int, seed: int) -> dict:
    """A cheap trial for checking a runner or cluster setup.

    Draws three numbers from the trial's generator ``rng(seed, "probe")``; raises
    ``RuntimeError`` when ``trial_id`` is listed in ``config["fail"]``.
    """
    if trial_id in tuple(config.get("fail", ())):
        raise RuntimeError(f"trial {trial_id} was asked to fail")
    return {"draws": rng(seed, "probe").standard_normal(3).tolist(),
            "offset": config.get("offset", 0.0)}
