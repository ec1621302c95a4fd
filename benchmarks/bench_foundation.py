"""Foundation benchmarks: real-time factor of models_tour and the trial runner's speed-up.

Run: ``python benchmarks/bench_foundation.py``. Prints, in one run:

* models_tour real-time factor headless (the baseline) and with the Meshcat recording
  attached (ratio = what recording costs);
* wall time of 4 models_tour trials with ``jobs=1`` (the baseline) and ``jobs=2``
  (ratio = speed-up of the process pool, spawn start-up included).

Numbers are for the machine it runs on; nothing here is asserted by tests.
"""

from __future__ import annotations

import time

from lfd_drake.eval.trials import run_trials
from lfd_drake.scenarios import models_tour


def _rtf(config, recording=False) -> float:
    if not recording:
        return models_tour.simulate(config, 0, perturb=False)["real_time_factor"]
    from lfd_drake.systems.recording import Recording

    with Recording() as rec:
        return models_tour.simulate(config, 0, perturb=False, recording=rec)["real_time_factor"]


def main() -> None:
    config = models_tour.Config(duration_s=1.0)
    headless = _rtf(config)
    recorded = _rtf(config, recording=True)
    print(f"models_tour real-time factor: headless {headless:.2f}x, recording {recorded:.2f}x "
          f"(recording/headless = {recorded / headless:.2f})")
    short = models_tour.Config(duration_s=2.0)
    models = models_tour.teach(short, 0, progress=False)
    trial = models_tour.BATCHES["perturbed"]
    times = {}
    for jobs in (1, 2):
        t0 = time.perf_counter()
        run_trials(trial, short, 4, seed=0, jobs=jobs, models=models, progress=False)
        times[jobs] = time.perf_counter() - t0
    print(f"4 models_tour trials: jobs=1 {times[1]:.1f} s, jobs=2 {times[2]:.1f} s "
          f"(speed-up {times[1] / times[2]:.2f}x)")


if __name__ == "__main__":
    main()
