"""Run independent trials locally (process pool) or on a Dask cluster.

Each trial is a call ``fn(config, models, trial_id, seed) -> dict`` of a module-level
function (pydrake systems cannot be pickled, so every trial builds its own diagram inside
the worker). The per-trial seed is :func:`lfd_drake.seeds.trial_seed` of
``(seed, batch, trial_id)``, so ``--jobs 1``, a local pool and a Dask cluster give identical
results. A trial that raises is reported with its seed and traceback; the others finish.

Local workers are started with the ``spawn`` method (forking a process that already runs
Drake/Meshcat threads is unsafe) and BLAS is pinned to one thread in every trial, which on
small matrices is faster and keeps results bit-identical across job counts.

Interruption (Ctrl-C / SIGINT): workers ignore SIGINT; the parent cancels the queued trials,
terminates the running ones and re-raises :class:`KeyboardInterrupt`, so the trials that
finished are kept by the caller (``on_outcome`` saw each of them as it finished).
:class:`TrialStore` is the per-trial results file (JSON lines) that lets an interrupted
evaluation resume: a trial found there is not run again, and its stored outcome (metrics
round-trip exactly, numpy arrays and tuples included) is used instead.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import signal
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from lfd_drake.seeds import rng, trial_seed

TrialFn = Callable[[Any, Any, int, int], dict]

#: ``TrialOutcome.error`` of a trial that an interrupted evaluation did not run.
NOT_RUN = "NotRun: the evaluation was interrupted before this trial finished"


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
               desc: str = "trials", batch: str = "trials",
               done: dict[int, TrialOutcome] | None = None,
               on_outcome: Callable[[TrialOutcome], None] | None = None,
               run_missing: bool = True) -> list[TrialOutcome]:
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
        done: Outcomes already known by trial id (e.g. from a :class:`TrialStore`); those
            trials are not run again (an outcome whose seed differs is ignored).
        on_outcome: Called with each newly finished outcome, as it finishes.
        run_missing: False: run nothing; trials not in ``done`` get a failed outcome whose
            ``error`` is :data:`NOT_RUN` (the replay of an interrupted evaluation).

    Raises:
        KeyboardInterrupt: SIGINT arrived; queued trials were cancelled and running ones
            terminated (each trial that finished before went through ``on_outcome``).
    """
    if n_trials < 1:
        raise ValueError(f"n_trials must be >= 1, got {n_trials}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    seeds = [trial_seed(seed, batch, i) for i in range(n_trials)]
    known = {i: o for i, o in (done or {}).items()
             if 0 <= i < n_trials and o.seed == seeds[i]}
    todo = [(i, s) for i, s in enumerate(seeds) if i not in known]
    outcomes: list[TrialOutcome] = list(known.values())
    if not run_missing:
        outcomes += [TrialOutcome(i, s, False, {}, NOT_RUN) for i, s in todo]
        return sorted(outcomes, key=lambda o: o.trial_id)

    def finished(outcome: TrialOutcome) -> None:
        outcomes.append(outcome)
        if on_outcome is not None:
            on_outcome(outcome)
        bar.update()

    bar = tqdm(total=n_trials, initial=len(known), desc=desc, disable=not progress,
               leave=False)
    try:
        if not todo:
            pass
        elif scheduler:
            _run_dask(fn, config, models, todo, scheduler, finished)
        elif jobs == 1 or len(todo) == 1:
            for i, s in todo:
                finished(run_one(fn, config, models, i, s))
        else:
            _run_pool(fn, config, models, todo, min(jobs, len(todo)), finished)
    finally:
        bar.close()
    return sorted(outcomes, key=lambda o: o.trial_id)


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (it terminates the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_pool(fn, config, models, todo, workers, finished) -> None:
    ctx = multiprocessing.get_context("spawn")
    ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                initializer=_ignore_sigint)
    try:
        futures = [ex.submit(run_one, fn, config, models, i, s) for i, s in todo]
        for fut in cf.as_completed(futures):
            finished(fut.result())
    except BaseException:
        # KeyboardInterrupt (or a worker crash): stop the running trials; the executor then
        # finds its pool broken and fails every queued trial itself. (Cancelling the queued
        # futures first races with that: CPython 3.11's manager thread then sets an
        # exception on a cancelled future and prints an InvalidStateError traceback.)
        for proc in list((getattr(ex, "_processes", None) or {}).values()):
            if proc.is_alive():
                proc.terminate()
        ex.shutdown(wait=True)
        raise
    ex.shutdown(wait=True)


def _run_dask(fn, config, models, todo, scheduler, finished) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise RuntimeError(
            "--scheduler needs dask.distributed: pip install 'lfd_drake[cluster]'") from exc
    with Client(scheduler, timeout="20s") as client:
        shared = client.scatter([config, models], broadcast=True)
        futures = [client.submit(run_one, fn, shared[0], shared[1], i, s, pure=False)
                   for i, s in todo]
        try:
            for fut in as_completed(futures):
                finished(fut.result())
        except BaseException:
            client.cancel(futures)
            raise


# ----------------------------------------------------------------- per-trial results file
def encode_value(value: Any) -> Any:
    """``value`` as JSON that :func:`decode_value` turns back into an equal value.

    Handles dicts (any hashable JSON-able keys), lists, tuples, str, bool, int, float
    (NaN and infinities included), None, numpy scalars and numeric/bool numpy arrays.

    Raises:
        TypeError: anything else (the trial is then not stored, only run again).
    """
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biufc":
            raise TypeError(f"cannot store an array of dtype {value.dtype}")
        return {"__ndarray__": value.dtype.str, "shape": list(value.shape),
                "data": [encode_value(v) for v in value.ravel().tolist()]}
    if isinstance(value, np.generic):
        if value.dtype.kind not in "biufc":
            raise TypeError(f"cannot store a numpy scalar of dtype {value.dtype}")
        return {"__npscalar__": value.dtype.str, "data": encode_value(value.item())}
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else {"__float__": repr(value)}
    if isinstance(value, complex):
        return {"__complex__": [encode_value(value.real), encode_value(value.imag)]}
    if isinstance(value, tuple):
        return {"__tuple__": [encode_value(v) for v in value]}
    if isinstance(value, list):
        return [encode_value(v) for v in value]
    if isinstance(value, dict):
        if all(isinstance(k, str) for k in value):
            if any(k.startswith("__") for k in value):
                return {"__dict__": [[k, encode_value(v)] for k, v in value.items()]}
            return {k: encode_value(v) for k, v in value.items()}
        return {"__dict__": [[encode_value(k), encode_value(v)] for k, v in value.items()]}
    raise TypeError(f"cannot store a {type(value).__name__}")


def decode_value(doc: Any) -> Any:
    """The inverse of :func:`encode_value`."""
    if isinstance(doc, list):
        return [decode_value(v) for v in doc]
    if not isinstance(doc, dict):
        return doc
    if "__float__" in doc:
        return float(doc["__float__"])
    if "__ndarray__" in doc:
        data = [decode_value(v) for v in doc["data"]]
        return np.array(data, dtype=np.dtype(doc["__ndarray__"])).reshape(doc["shape"])
    if "__npscalar__" in doc:
        return np.dtype(doc["__npscalar__"]).type(decode_value(doc["data"]))
    if "__complex__" in doc:
        return complex(*(decode_value(v) for v in doc["__complex__"]))
    if "__tuple__" in doc:
        return tuple(decode_value(v) for v in doc["__tuple__"])
    if "__dict__" in doc:
        return {_hashable(decode_value(k)): decode_value(v) for k, v in doc["__dict__"]}
    return {k: decode_value(v) for k, v in doc.items()}


def _hashable(key):
    return tuple(_hashable(k) for k in key) if isinstance(key, list) else key


def same_value(a: Any, b: Any) -> bool:
    """Exact structural equality (types, dtypes, shapes; NaN equals NaN)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and \
            bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, (float, np.floating)):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return list(a) == list(b) and all(same_value(a[k], b[k]) for k in a)
    return bool(a == b)


class TrialStore:
    """The per-trial results file of an evaluation (JSON lines), for resuming it.

    The first line is ``{"lfd_drake_trials": 1, "fingerprint": ...}``; every further line
    one finished trial: ``{"batch", "trial_id", "seed", "outcome"}``, appended (and flushed
    to disk) as the trial finishes. The fingerprint says what produced the trials (the
    caller hashes scenario, seed, configuration and code); a file with another
    fingerprint, or none, is started afresh. A damaged line (e.g. cut by a crash) is
    skipped, so its trial simply runs again. Outcomes whose metrics do not survive the
    JSON round trip exactly (see :func:`encode_value`) are not stored.

    Attributes:
        path: The file.
        n_loaded: Trials read from an earlier run of the same fingerprint.
        discarded: True when an existing file of another fingerprint was replaced.
    """

    VERSION = 1

    def __init__(self, path: str | Path, fingerprint: str, resume: bool = True):
        self.path = Path(path)
        self.fingerprint = str(fingerprint)
        self._done: dict[tuple[str, int], TrialOutcome] = {}
        self.discarded = False
        if resume and self.path.is_file():
            self._read()
        elif self.path.exists():
            self.discarded = True
        self.n_loaded = len(self._done)
        if not self._done:
            self._write_header()

    def _read(self) -> None:
        lines = self.path.read_text(encoding="utf-8", errors="replace").splitlines()
        try:
            head = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            head = None
        if not (isinstance(head, dict) and head.get("lfd_drake_trials") == self.VERSION and
                head.get("fingerprint") == self.fingerprint):
            self.discarded = True
            return
        for line in lines[1:]:
            try:
                row = json.loads(line)
                o = row["outcome"]
                outcome = TrialOutcome(int(o["trial_id"]), int(o["seed"]), bool(o["ok"]),
                                       decode_value(o["metrics"]), o["error"], o["traceback"],
                                       float(decode_value(o["wall_time_s"])))
                if outcome.trial_id != row["trial_id"] or outcome.seed != row["seed"] or \
                        not isinstance(outcome.metrics, dict):
                    continue
                self._done[str(row["batch"]), outcome.trial_id] = outcome
            except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError):
                continue  # a damaged line: that trial runs again

    def _write_header(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "w", encoding="utf-8") as fh:
            fh.write(json.dumps({"lfd_drake_trials": self.VERSION,
                                 "fingerprint": self.fingerprint}) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def done(self, batch: str) -> dict[int, TrialOutcome]:
        """The stored outcomes of ``batch`` by trial id."""
        return {i: o for (b, i), o in self._done.items() if b == batch}

    def __len__(self) -> int:
        return len(self._done)

    def put(self, batch: str, outcome: TrialOutcome) -> bool:
        """Appends one finished trial; False when its metrics cannot be stored exactly."""
        try:
            metrics = encode_value(outcome.metrics)
            if not same_value(decode_value(json.loads(json.dumps(metrics))), outcome.metrics):
                return False
        except (TypeError, ValueError, OverflowError):
            return False
        row = {"batch": batch, "trial_id": outcome.trial_id, "seed": outcome.seed,
               "outcome": {"trial_id": outcome.trial_id, "seed": outcome.seed,
                           "ok": outcome.ok, "metrics": metrics, "error": outcome.error,
                           "traceback": outcome.traceback,
                           "wall_time_s": encode_value(float(outcome.wall_time_s))}}
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(row, allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self._done[batch, outcome.trial_id] = outcome
        return True


def summarize(outcomes: list[TrialOutcome]) -> dict:
    """Counts and failures of a list of outcomes, for reports (trials an interrupted
    evaluation did not run, :data:`NOT_RUN`, are left out)."""
    outcomes = [o for o in outcomes if o.error != NOT_RUN]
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
