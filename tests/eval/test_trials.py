"""Trial runner: identical results with 1 job, 2 jobs and a Dask LocalCluster."""

from __future__ import annotations

import pytest

from lfd_drake.eval.report import EvalContext
from lfd_drake.eval.trials import probe_trial, run_trials, summarize
from lfd_drake.seeds import rng, trial_seed


def test_trial_seed_depends_only_on_seed_batch_and_id():
    assert trial_seed(3, "trials", 5) == trial_seed(3, "trials", 5)
    assert trial_seed(3, "trials", 5) != trial_seed(3, "trials", 6)
    assert trial_seed(3, "trials", 5) != trial_seed(4, "trials", 5)
    assert trial_seed(3, "trials", 5) != trial_seed(3, "random", 5)
    assert 0 <= trial_seed(0, "trials", 0) < 2**63
    with pytest.raises(ValueError):
        trial_seed(-1, "trials", 0)
    with pytest.raises(ValueError):
        trial_seed(0, "", 0)
    a = rng(trial_seed(1, "trials", 2), "probe").standard_normal(4)
    b = rng(trial_seed(1, "trials", 2), "probe").standard_normal(4)
    assert (a == b).all()


def test_run_trials_seeds_are_the_named_batch_seeds():
    outcomes = run_trials(probe_trial, {}, 3, seed=2**64 - 1, batch="random", progress=False)
    assert [o.seed for o in outcomes] == [trial_seed(2**64 - 1, "random", i) for i in range(3)]
    assert outcomes[0].metrics["draws"] == rng(outcomes[0].seed, "probe").standard_normal(
        3).tolist()
    default = run_trials(probe_trial, {}, 2, seed=4, progress=False)
    assert [o.seed for o in default] == [trial_seed(4, "trials", i) for i in range(2)]


def test_batches_and_neighbouring_run_seeds_give_disjoint_trial_seeds(tmp_path):
    """Two batches of one run, and one batch of the neighbouring run seeds, share no trial
    seed and no draw (the old ``seed + seed_offset`` made batch k of seed s batch k-1 of
    seed s + 1)."""
    n = 8
    seeds, draws = {}, set()
    for run_seed in (0, 1, 2):
        ctx = EvalContext(seed=run_seed, n_trials=n, out_dir=tmp_path, progress=False)
        for batch in ("trained", "random", "centre"):
            outs = ctx.run(probe_trial, {}, n, batch=batch)
            assert all(o.ok for o in outs)
            assert [o.seed for o in outs] == [trial_seed(run_seed, batch, i) for i in range(n)]
            seeds[run_seed, batch] = {o.seed for o in outs}
            draws |= {d for o in outs for d in o.metrics["draws"]}
    assert len(set().union(*seeds.values())) == 3 * 3 * n
    assert len(draws) == 3 * 3 * n * 3
    # The same run seed and batch give the same trials again.
    again = EvalContext(seed=1, n_trials=n, out_dir=tmp_path, progress=False)
    assert {o.seed for o in again.run(probe_trial, {}, n, batch="random")} == seeds[1, "random"]


def test_eval_context_run_needs_a_batch_name(tmp_path):
    ctx = EvalContext(seed=0, n_trials=1, out_dir=tmp_path, progress=False)
    with pytest.raises(TypeError):
        ctx.run(probe_trial, {}, 1)  # batch is required
    with pytest.raises(TypeError):
        ctx.run(probe_trial, {}, 1, batch="trials", seed_offset=1)  # removed


def _draws(outcomes):
    return [(o.trial_id, o.seed, o.ok, o.metrics.get("draws")) for o in outcomes]


def test_failing_trial_is_reported_and_others_finish():
    outcomes = run_trials(probe_trial, {"fail": (1, 3)}, 5, seed=7, jobs=1, progress=False)
    assert [o.ok for o in outcomes] == [True, False, True, False, True]
    summary = summarize(outcomes)
    assert summary["n_failed"] == 2
    failure = summary["failures"][0]
    assert failure["trial_id"] == 1 and failure["seed"] == trial_seed(7, "trials", 1)
    assert "asked to fail" in failure["error"] and "Traceback" in failure["traceback"]


def test_local_pool_equals_inline():
    inline = run_trials(probe_trial, {"fail": (2,)}, 6, seed=11, jobs=1, progress=False)
    pooled = run_trials(probe_trial, {"fail": (2,)}, 6, seed=11, jobs=2, progress=False)
    assert _draws(inline) == _draws(pooled)
    assert not pooled[2].ok and pooled[2].traceback


def test_real_scenario_trials_identical_inline_pool_and_dask():
    """models_tour trials (real Drake diagrams) give the same numbers everywhere."""
    distributed = pytest.importorskip("dask.distributed")
    from lfd_drake.scenarios import models_tour

    config = models_tour.Config(duration_s=0.1)
    inline = run_trials(models_tour.run_trial, config, 3, seed=5, jobs=1, progress=False)
    pooled = run_trials(models_tour.run_trial, config, 3, seed=5, jobs=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask = run_trials(models_tour.run_trial, config, 3, seed=5,
                          scheduler=cluster.scheduler_address, progress=False)
        probes = run_trials(probe_trial, {"fail": (0,)}, 3, seed=5,
                            scheduler=cluster.scheduler_address, progress=False)
    assert all(o.ok for o in inline), [o.error for o in inline]

    def key(outs):
        return [(o.trial_id, o.seed, o.metrics["final_posture_error"],
                 o.metrics["ball_position_in_container_m"]) for o in outs]

    assert key(inline) == key(pooled) == key(dask)
    # Different trials really start from different perturbed postures.
    assert key(inline)[0][2] != key(inline)[1][2]
    assert _draws(probes)[1:] == _draws(run_trials(probe_trial, {"fail": (0,)}, 3, seed=5,
                                                   progress=False))[1:]
    assert not probes[0].ok
