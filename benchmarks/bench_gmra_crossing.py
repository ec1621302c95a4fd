"""The GMRa claim on its textbook case: a 2-D figure-eight that crosses itself (the same
position visited with two velocities), GMR (eq. (7)) vs GMRa (eq. (8)) of the force-based
task paper, both from one HMM over (position, velocity).

Prints, per HMM size, the velocity reproduction error (RMS, whole path and within 0.15 of
the crossing) of a held-out demonstration, the aliasing measure of the training set
(:func:`lfd_drake.learning.aliasing.conditional_spread`), and the per-tick cost (µs) of
GMRa's online step against the stateless GMR query measured in the same run (the naive
baseline), with their ratio.

Run: ``python benchmarks/bench_gmra_crossing.py`` (about a minute).
"""

from __future__ import annotations

import argparse

from lfd_drake.eval.timing import per_row_us
from lfd_drake.learning.aliasing import crossing_benchmark, crossing_demos
from lfd_drake.learning.hmm.gmra import fit_gmra_policy
from lfd_drake.seeds import rng


def main(states=(8, 12, 16), seed: int = 0) -> None:
    print("| HMM states | RMS GMRa | RMS GMR | at crossing GMRa | at crossing GMR | aliasing |")
    print("|---|---|---|---|---|---|")
    for n in states:
        r = crossing_benchmark(n_states=n, seed=seed)
        e, c = r["reproduction_error"], r["crossing_error"]
        print(f"| {n} | {e['gmra']:.3f} | {e['gmr']:.3f} | {c['gmra']:.3f} | {c['gmr']:.3f} "
              f"| {r['aliasing']:.3f} |")
    p, v, lengths = crossing_demos(4, 200, 0.01, rng(seed, "crossing_demos"))
    model = fit_gmra_policy(p, v, lengths, 12, random_state=seed)
    state = [model.initial_state()]

    def gmra_tick(row):
        state[0] = model.advance(state[0], row)

    def gmr_tick(row):
        model.predict_gmr(row)

    us_a = per_row_us(gmra_tick, p)
    us_g = per_row_us(gmr_tick, p)
    print(f"\nper tick: GMRa {us_a:.1f} µs, GMR (baseline) {us_g:.1f} µs, "
          f"ratio {us_a / us_g:.2f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    main(seed=ap.parse_args().seed)
