"""Speed and accuracy of the GP perturbation observer's learning half (seed 002).

Prints, on a synthetic gait (``lfd_drake.learning.gp.synthetic``; 6000 samples at 100 Hz,
PCA posture of 3 components + walking velocity as inputs, the 7 stability parameters):

1. fit time of the sparse :class:`StabilityModel` for the periodic and the SE kernel;
2. held-out RMSE per parameter of the sparse predictor against the exact GP with the same
   hyperparameters on all training samples (the ratio must stay <= 1.5);
3. per-query cost (µs) of the sparse predictor (all outputs, mean + std) against the
   exact GP (scikit-learn ``predict(return_std=True)`` per output over all training
   points) measured in the same run, and the ratio;
4. per-tick cost of the observer step (embedding + prediction + envelope) and of the
   posture embedding alone (PCA vs LLE out-of-sample);
5. the real-time factor of the observer and the adapter as Drake systems at 100 Hz, fed
   by trajectory sources, headless, against the naive baseline of an observer that
   queries the exact GP (its per-tick cost from 3., measured in the same run).

``--table1`` prints instead Table I on the same data (5-fold CV RMSE of both kernels for
cop_x, com_y, com_z), learning curves (RMSE against training samples) and Fig. 3's
first-PC amplitude against speed.

Run: ``python benchmarks/bench_gp.py`` (about 3-5 minutes; ``--n 2000`` for a faster run).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.eval.timing import per_call_us, per_row_us
from lfd_drake.learning.gp import (
    STABILITY_PARAMETERS,
    AdaptationLaw,
    Envelope,
    PostureEmbedding,
    StabilityModel,
    exact_gp,
)
from lfd_drake.learning.gp.synthetic import synthetic_gait
from lfd_drake.seeds import rng


def _data(n: int):
    g = synthetic_gait(n, seed=0)
    emb = PostureEmbedding("pca", 3).fit(g["joint_angles"])
    X = StabilityModel.make_features(emb.transform(g["joint_angles"]), g["behaviour"])
    perm = rng(0, "bench_gp", "split").permutation(n)
    n_test = n // 5
    return g, emb, X, g["stability"], perm[n_test:], perm[:n_test]


def bench_fit_and_accuracy(n: int, exact_outputs: int):
    g, emb, X, Y, tr, te = _data(n)
    models = {}
    for kernel in ("periodic", "se"):
        t0, c0 = time.perf_counter(), time.process_time()
        models[kernel] = StabilityModel(kernel, embedding=emb).fit(X[tr], Y[tr])
        fit_s, fit_cpu = time.perf_counter() - t0, time.process_time() - c0
        print(f"fit {kernel:8s}: {fit_s:6.1f} s (CPU {fit_cpu:6.1f} s)  ({len(tr)} samples x "
              f"{int(models[kernel].active_.sum())} inputs x {Y.shape[1]} outputs, "
              f"m = {models[kernel].n_inducing})")
    model = models["periodic"]
    sparse = model.rmse(X[te], Y[te])
    Xs = ((X - model.x_mean_) / model.x_scale_)[:, model.active_]
    exact_models = []
    print("held-out RMSE, periodic kernel: sparse / exact (same hyperparameters, all "
          f"{len(tr)} training samples)")
    for p in range(exact_outputs):
        name = STABILITY_PARAMETERS[p]
        ys = (Y[:, p] - model.y_mean_[p]) / model.y_scale_[p]
        ex = exact_gp(model.gps_[p].kernel_, Xs[tr], ys[tr])
        exact_models.append(ex)
        rmse_ex = np.sqrt(np.mean((ex.predict(Xs[te]) * model.y_scale_[p] + model.y_mean_[p]
                                   - Y[te, p]) ** 2))
        print(f"  {name:6s}: {sparse[name]:.3e} / {rmse_ex:.3e}  ratio "
              f"{sparse[name] / rmse_ex:5.2f}")
    print("held-out RMSE, SE kernel (sparse):",
          {k: f"{v:.3e}" for k, v in models["se"].rmse(X[te], Y[te]).items()})
    return g, emb, X, te, model, Xs, exact_models


def _cpu_us(fn, rows) -> float:
    """CPU time (µs) per call: less inflated than wall time when other processes share
    the cores."""
    t0 = time.process_time()
    for r in rows:
        fn(r)
    return 1e6 * (time.process_time() - t0) / len(rows)


def bench_query(g, emb, X, te, model, Xs, exact_models):
    nq = min(500, len(te))
    rows = X[te[:nq]]
    sparse_us = per_row_us(model.predict, rows, warmup=20)
    sparse_cpu = _cpu_us(model.predict, np.tile(rows, (4, 1)))
    P = len(model.names)
    x1 = Xs[te[:50]]
    k = iter(range(10**9))

    def exact_one():
        i = next(k) % len(x1)
        for ex in exact_models:
            ex.predict(x1[i:i + 1], return_std=True)
    exact_us = per_call_us(exact_one, n=30, warmup=2) * P / len(exact_models)
    print(f"query, all {P} outputs, mean + std: sparse {sparse_us:7.1f} µs (CPU "
          f"{sparse_cpu:6.1f} µs), exact {exact_us:9.1f} µs (scaled from {len(exact_models)} "
          f"outputs), ratio {exact_us / sparse_us:6.0f}x")
    env = Envelope(model.names)
    Q, B, Y = g["joint_angles"][te[:nq]], g["behaviour"][te[:nq]], g["stability"][te[:nq]]
    state = [env.initial_state()]

    def tick(i):
        mean, std = model.predict_posture(Q[i], B[i])
        state[0] = env.step(state[0], Y[i], mean, std)
    step_us = per_row_us(tick, range(nq), warmup=20)
    step_cpu = _cpu_us(tick, list(range(nq)) * 2)
    env_us = per_row_us(lambda i: env.step(state[0], Y[i], Y[i], np.ones(P)), range(nq))
    print(f"observer step (embedding + prediction + envelope): {step_us:7.1f} µs (CPU "
          f"{step_cpu:6.1f} µs); envelope alone {env_us:5.1f} µs")
    pca_us = per_row_us(emb.transform_one, Q, warmup=10)
    lle = PostureEmbedding("lle", 3, n_neighbors=12).fit(g["joint_angles"][::2])
    lle_us = per_row_us(lle.transform_one, Q[:200], warmup=5)
    print(f"posture embedding per query: PCA {pca_us:6.1f} µs, LLE ({len(lle.training_)} "
          f"training postures) {lle_us:7.1f} µs")
    return exact_us


def bench_rtf(g, model, exact_us: float, seconds: float = 20.0):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from lfd_drake.systems.controllers.guidance_adapter import GuidanceAdapter
    from lfd_drake.systems.learners.gp_observer import GPPerturbationObserver

    n = int(seconds * 100)
    t = np.arange(n) / 100.0

    def build(with_observer: bool = True):
        builder = DiagramBuilder()
        srcs = {}
        for name, v in (("joint_angles", g["joint_angles"][:n]),
                        ("stability_parameters", g["stability"][:n])):
            srcs[name] = builder.AddSystem(TrajectorySource(
                PiecewisePolynomial.ZeroOrderHold(t, v.T)))
        nominal = builder.AddSystem(ConstantVectorSource(np.array([0.05, 0, 0, 1.0])))
        if with_observer:
            obs = builder.AddSystem(GPPerturbationObserver(model, Envelope(model.names)))
            ad = builder.AddSystem(GuidanceAdapter(AdaptationLaw()))
            for name, s in srcs.items():
                builder.Connect(s.get_output_port(), obs.GetInputPort(name))
            builder.Connect(obs.GetOutputPort("guidance"), ad.GetInputPort("guidance"))
            builder.Connect(nominal.get_output_port(), ad.GetInputPort("commanded_behaviour"))
            builder.Connect(ad.GetOutputPort("behaviour_parameters"),
                            obs.GetInputPort("behaviour_parameters"))
        return builder.Build()

    sim = Simulator(build(True))
    t0 = time.perf_counter()
    sim.AdvanceTo(seconds - 0.02)
    wall = time.perf_counter() - t0
    print(f"real-time factor, observer + adapter at 100 Hz: {(seconds - 0.02) / wall:8.1f}x "
          f"({1e6 * wall / n:6.1f} µs per 10 ms tick); an exact-GP observer: "
          f"{1e4 / exact_us:6.3f}x (its query alone, from above)")


def bench_table1(n: int) -> None:
    from lfd_drake.learning.gp import (
        cross_validated_rmse,
        pc_amplitude_by_velocity,
        rmse_vs_samples,
    )

    g = synthetic_gait(n, seed=0)
    emb = PostureEmbedding("pca", 3).fit(g["joint_angles"])
    E = emb.transform(g["joint_angles"])
    rel = pc_amplitude_by_velocity(E[:, 0], g["behaviour"][:, 0], 100.0, 2.0)
    print(f"Fig. 3: corr(|v|, first-PC amplitude) = {rel['correlation']:.3f} (PCA explained "
          f"variance {np.round(emb.explained_variance_ratio_, 3).tolist()})")
    X = StabilityModel.make_features(E, g["behaviour"])
    names = ("cop_x", "com_y", "com_z")
    Y = g["stability"][:, [STABILITY_PARAMETERS.index(n) for n in names]]
    for kernel in ("se", "periodic"):
        c0 = time.process_time()
        r = cross_validated_rmse(X, Y, kernel, names, folds=5, seed=0)
        print(f"5-fold CV RMSE {kernel:8s}: " + "  ".join(f"{k} {v:.3e}" for k, v in r.items())
              + f"  (CPU {time.process_time() - c0:.0f} s)")
    sizes = [s for s in (50, 200, 1000, 4800) if s <= 0.8 * n]
    lc = rmse_vs_samples(X, Y, names, sizes=sizes, seed=0)
    print(f"learning curves, held-out RMSE at n = {lc['sizes']}:")
    for kernel in ("se", "periodic"):
        for name, curve in lc[kernel].items():
            print(f"  {kernel:8s} {name:6s} " + " ".join(f"{v:.2e}" for v in curve))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=6000, help="samples of the synthetic gait")
    ap.add_argument("--table1", action="store_true",
                    help="Table I, learning curves and Fig. 3 instead of the speed benchmark")
    ap.add_argument("--exact-outputs", type=int, default=3,
                    help="outputs compared with the exact GP (each costs an O(n^3) fit)")
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if args.table1:
        with threadpool_limits(1):
            bench_table1(args.n)
        return
    with threadpool_limits(1):
        g, emb, X, te, model, Xs, exact_models = bench_fit_and_accuracy(args.n,
                                                                        args.exact_outputs)
        exact_us = bench_query(g, emb, X, te, model, Xs, exact_models)
        bench_rtf(g, model, exact_us)


if __name__ == "__main__":
    main()
