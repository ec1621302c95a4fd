"""Ctrl-C during a Dask evaluation: the trials that finished reached ``on_outcome``, the
queued ones are cancelled on the cluster (nothing keeps running there), and the interrupt
reaches the caller (the CLI then writes the partial report, as for local workers)."""

from __future__ import annotations

import time

import pytest

from lfd_drake.eval.trials import run_trials

STARTED: list[int] = []   # the workers are threads of this process (processes=False)


def sleepy_trial(config, models, trial_id, seed):
    STARTED.append(trial_id)
    time.sleep(config["sleep_s"])
    return {"trial": trial_id}


def test_interrupt_cancels_the_queued_dask_trials():
    distributed = pytest.importorskip("dask.distributed")
    seen = []
    STARTED.clear()

    def on_outcome(outcome):
        seen.append(outcome.trial_id)
        raise KeyboardInterrupt  # what SIGINT raises in the main thread

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with pytest.raises(KeyboardInterrupt):
            run_trials(sleepy_trial, {"sleep_s": 0.2}, 12, seed=1,
                       scheduler=cluster.scheduler_address, progress=False,
                       on_outcome=on_outcome)
        assert len(seen) == 1  # the first finished trial was delivered, then the stop
        deadline = time.monotonic() + 10.0
        while cluster.scheduler.tasks and time.monotonic() < deadline:
            time.sleep(0.05)
        # Cancelled, not run to the end: no task is left on the scheduler, and far fewer
        # than the 12 trials ever ran (at most the one running at the interrupt finishes).
        assert not cluster.scheduler.tasks
        time.sleep(0.5)
        assert len(STARTED) <= 3, STARTED
