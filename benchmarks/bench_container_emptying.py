"""Speed of the container-emptying policy and of its closed loop.

Prints

1. the per-tick cost (µs) of the online forward step + eq. (8) (what ``GMRaPolicy`` does
   every 10 ms) against re-scoring a sliding window of the last ``W`` inputs with hmmlearn
   (``score_samples``: its posterior at the last frame is the same filtered ``alpha_T``
   when the window starts at the first sample), for several ``W``;
2. the real-time factor of one closed-loop GMRa episode (1 ms SAP plant, point contact,
   F/T sensor, filter, compensation and policy as Python systems), headless;
3. the aliased condition (the sill box): the per-tick cost of its GMRa step against the
   stateless GMR step (eq. (7), the naive baseline, same model) and the real-time factor
   of one sill-box episode.

Run: ``python benchmarks/bench_container_emptying.py`` (teaches the quick configuration
first, about 15-25 s).
"""

from __future__ import annotations

import time

import numpy as np
from hmmlearn.hmm import GaussianHMM
from threadpoolctl import threadpool_limits

from lfd_drake.eval.timing import per_call_us, per_row_us
from lfd_drake.scenarios import container_emptying as ce


def _hmmlearn_marginal(g) -> GaussianHMM:
    ii = g.in_idx
    m = GaussianHMM(n_components=g.n_states, covariance_type="full", init_params="",
                    params="")
    m.startprob_ = g.startprob
    m.transmat_ = g.transmat
    m.means_ = g.means[:, ii]
    m.covars_ = g.covars[:, ii[:, None], ii[None, :]]
    m.n_features = ii.size
    return m


def bench_tick(models, n_ticks: int = 3000) -> None:
    g = models.gmra
    x = np.concatenate([d.wrench[:, models.selected] for d in models.demos])
    reps = int(np.ceil(n_ticks / len(x)))
    x = np.tile(x, (reps, 1))[:n_ticks]
    g.reset()
    online = per_row_us(g.step, x)
    print(f"online forward + GMRa step : {online:8.1f} µs/tick  ({g.n_states} states, "
          f"{len(x)} ticks)")
    hm = _hmmlearn_marginal(g)
    with threadpool_limits(1):
        _, post = hm.score_samples(x[:400])
    a_ref = g.predict_sequence(x[:400], return_alpha=True)[1][-1]
    print(f"  check: hmmlearn posterior at frame 400 vs online alpha, max |diff| = "
          f"{np.max(np.abs(post[-1] - a_ref)):.2e}")
    for window in (50, 200, 1000):
        k = iter(range(10**9))

        def rescore(window=window, k=k):
            end = window + next(k) % (len(x) - window)
            seg = x[end - window:end]
            _, post = hm.score_samples(seg)
            return post[-1] @ g.regressor.single_terms(seg[-1])[1]

        with threadpool_limits(1):
            cost = per_call_us(rescore, n=200, warmup=0)
        print(f"hmmlearn re-score, W={window:5d} : {cost:8.1f} µs/tick  "
              f"({cost / online:6.1f}x the online step)")


def bench_closed_loop(config, models) -> None:
    t0 = time.perf_counter()
    run = ce.simulate(config, driver="gmra", start_xy=ce.INITIAL_POSITIONS[0], seed=1,
                      models=models, time_limit_s=6.0, hold_after_s=2.0)
    wall = time.perf_counter() - t0
    print(f"closed loop (GMRa, position 1): success={run.success}, time to empty "
          f"{run.time_to_empty_s} s, simulated {run.extra['sim_time_s']:.2f} s, real-time "
          f"factor {run.extra['real_time_factor']:.2f} (wall incl. build {wall:.1f} s)")


def bench_aliased(config, models) -> None:
    from lfd_drake.scenarios.container_emptying.analysis import policy_step_us

    al = models.aliased
    steps = policy_step_us(al)
    print(f"sill box, GMRa step ({al.gmra.n_states} states): {steps['gmra']:8.1f} µs/tick; "
          f"GMR step {steps['gmr']:8.1f} µs/tick (ratio {steps['gmra'] / steps['gmr']:.2f})")
    run = ce.simulate(config, driver="gmra", start_xy=ce.aliased.SILL_POSITIONS[1], seed=1,
                      models=al, time_limit_s=8.0, box=ce.aliased.BOX)
    print(f"closed loop (GMRa, sill box, position 2): success={run.success}, time to empty "
          f"{run.time_to_empty_s} s, real-time factor {run.extra['real_time_factor']:.2f}")


def main() -> None:
    config = ce.Config.quick()
    t0 = time.perf_counter()
    models = ce.teach(config, seed=0, progress=False)
    print(f"taught {len(models.demos)} + {len(models.aliased.demos)} (sill box) "
          f"demonstrations in {time.perf_counter() - t0:.1f} s")
    bench_tick(models)
    bench_closed_loop(config, models)
    bench_aliased(config, models)


if __name__ == "__main__":
    main()
