"""Seeding: every random draw comes from a ``numpy.random.Generator`` derived from seeds."""

from __future__ import annotations

import numpy as np


def trial_seed(seed: int, trial_id: int) -> int:
    """A 63-bit seed for trial ``trial_id`` of a run seeded with ``seed``.

    Derived with :class:`numpy.random.SeedSequence` from ``(seed, trial_id)``, so it depends
    on nothing else (not on the number of jobs, the order trials finish or the machine).
    """
    if seed < 0 or trial_id < 0:
        raise ValueError(f"seed and trial_id must be >= 0, got seed={seed}, trial_id={trial_id}")
    ss = np.random.SeedSequence([int(seed), int(trial_id)])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def make_rng(seed: int, *stream: int) -> np.random.Generator:
    """A generator for ``seed`` and an optional stream path (e.g. ``make_rng(s, trial, 3)``).

    Caveat: :class:`numpy.random.SeedSequence` pads its entropy with zeros, so a path that
    ends in zeros gives the same generator as the path without them (``make_rng(s, 1, 0)``
    is ``make_rng(s, 1)``). Keep stream tags of one namespace non-zero in the last place, or
    of equal length.
    """
    return np.random.default_rng(np.random.SeedSequence([int(seed), *map(int, stream)]))
