"""Per-tick cost of the PaHMM recogniser against re-scoring the window with hmmlearn.

    python benchmarks/bench_baggage_recognition.py [--ticks 300]

Models: the PaHMM taught by the baggage_recognition scenario (M = 4 behaviours, N = 20
HRI states, P = 4 object states, F = 30). Input: 16-D features and object states of a
random walk around the demonstration's feature statistics. Compared per tick:

* ``PaHMM.step`` (anchored scoring: one forward/Viterbi step per model bank, the window
  score from a ring buffer; the rest model -- one Gaussian state, and the sticky object
  model with one state per object symbol; the two-stage decision, rest on the last
  ``rest_window`` frames; response lookup), the one-stage decision (``rest_window=0``) and
  the same without the rest model (``use_rest=False``);
* the sliding-window variant (``anchored=False``: F staggered filters advanced together);
* hmmlearn: for each behaviour, ``GaussianHMM.score`` of the last F feature frames and
  ``CategoricalHMM.score`` of the last F object states (what eq. (5) needs each tick
  without an incremental form), plus ``decode`` for the Viterbi state of the winner.

BLAS is limited to one thread (threadpoolctl) for every variant.
"""

from __future__ import annotations

import argparse
import importlib

import numpy as np
from hmmlearn.hmm import CategoricalHMM, GaussianHMM
from threadpoolctl import threadpool_limits

from lfd_drake.eval.timing import per_row_us


def _hmmlearn_models(pa):
    gs, cs = [], []
    for m in range(pa.n_behaviours):
        g = GaussianHMM(pa.n_states, covariance_type="diag")
        g.startprob_, g.transmat_ = pa.startprobs[m], pa.transmats[m]
        g.means_, g.covars_ = pa.means[m], pa.variances[m]
        c = CategoricalHMM(pa.obj_startprobs.shape[1], n_features=4)
        c.startprob_, c.transmat_ = pa.obj_startprobs[m], pa.obj_transmats[m]
        c.emissionprob_ = pa.obj_emissions[m]
        gs.append(g)
        cs.append(c)
    return gs, cs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=300)
    args = ap.parse_args(argv)
    sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
    with threadpool_limits(1):
        models = sc.teach(sc.Config.quick(), seed=0, progress=False)
        pa = models.pahmm
        F = pa.window
        rng = np.random.default_rng(0)
        T = args.ticks
        Z = np.cumsum(rng.normal(0, 0.2, (T, 16)), axis=0)
        X = Z * pa.feature_std + pa.feature_mean
        O = rng.integers(0, 4, T)
        rows = []
        for label, model in (("PaHMM.step, anchored (default)", pa),
                             ("PaHMM.step, anchored, one-stage decision",
                              pa.with_settings(rest_window=0)),
                             ("PaHMM.step, sliding window", pa.with_settings(anchored=False)),
                             ("PaHMM.step, anchored, no rest model",
                              pa.with_settings(use_rest=False))):
            model.reset()
            for t in range(min(F, T)):  # warm up
                model.step(X[t], int(O[t]))
            rows.append((label, per_row_us(lambda t, m=model: m.step(X[t], int(O[t])),
                                           range(T))))
        # As the diagram runs it: the online state with its onset and return-to-rest
        # restarts (MotionOnset + RestReturn).
        st = pa.new_state()
        for t in range(min(F, T)):
            pa.step(X[t], int(O[t]), st)
        rows.append(("PaHMM.step, online restarts (system)",
                     per_row_us(lambda t: pa.step(X[t], int(O[t]), st), range(T))))
        gs, cs = _hmmlearn_models(pa)
        zs = (X - pa.feature_mean) / pa.feature_std

        def rescore(t):
            a = max(0, t - F + 1)
            ll = [g.score(zs[a:t + 1]) / 16 + 0.4 * c.score(O[a:t + 1, None])
                  for g, c in zip(gs, cs, strict=True)]
            gs[int(np.argmax(ll))].decode(zs[a:t + 1])

        rows.append(("hmmlearn score x 2M + decode per tick", per_row_us(rescore, range(T))))
    hm = rows[-1][1]
    print(f"recogniser per tick, M = {pa.n_behaviours}, N = {pa.n_states}, F = {F}, "
          f"{T} ticks (BLAS 1 thread):")
    for label, us in rows:
        print(f"  {label:40s} {us:9.1f} us/tick")
    print(f"  speed-up of PaHMM.step over hmmlearn re-scoring: {hm / rows[0][1]:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
