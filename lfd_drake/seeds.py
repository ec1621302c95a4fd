"""Seeding: every random draw comes from a ``numpy.random.Generator`` keyed by names.

One rule for the whole library: a generator is derived with
:class:`numpy.random.SeedSequence` from the run seed and a *key path* of names and
integers, e.g. ``rng(seed, "random", 7)`` for trial 7 of the batch ``random``, or
``rng(trial_seed, "tracker")`` for the skeleton tracker of one trial. No additive offsets
(``seed + 1`` of one batch is ``seed`` of the next run), no magic stream integers.

The key path is encoded injectively: the seed and every integer as two 32-bit words, every
string as the first 8 bytes of its BLAKE2b digest, and the number of key elements in front,
so ``(s, 1, 0)`` and ``(s, 1)`` -- which ``SeedSequence([s, 1, 0])`` and
``SeedSequence([s, 1])`` would alias, as it pads with zeros -- are different streams, and any
seed in ``[0, 2**64)`` works.

Nothing here imports pydrake.
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["MAX_SEED", "check_seed", "rng", "seed_sequence", "trial_seed"]

#: Seeds are integers in ``[0, MAX_SEED]``.
MAX_SEED = 2**64 - 1


def check_seed(seed, name: str = "seed") -> int:
    """``seed`` as an int in ``[0, 2**64)``; ``ValueError``/``TypeError`` otherwise."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(seed).__name__}")
    seed = int(seed)
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"{name} must be in [0, 2**64), got {seed}")
    return seed


def _words(part) -> list[int]:
    if isinstance(part, str):
        digest = hashlib.blake2b(part.encode("utf-8"), digest_size=8).digest()
        return [int.from_bytes(digest[:4], "little"), int.from_bytes(digest[4:], "little"),
                1]
    value = check_seed(part, "key element")
    return [value & 0xFFFFFFFF, value >> 32, 0]


def seed_sequence(seed, *key: str | int) -> np.random.SeedSequence:
    """The :class:`numpy.random.SeedSequence` of ``seed`` and a key path (names, ints >= 0).

    Raises:
        TypeError, ValueError: a seed or key element that is not a name or an int in
            ``[0, 2**64)``.
    """
    entropy = [len(key), *_words(check_seed(seed))[:2]]
    for part in key:
        entropy += _words(part)
    return np.random.SeedSequence(entropy)


def rng(seed, *key: str | int) -> np.random.Generator:
    """A generator for ``seed`` and a key path: ``rng(s, "partner")``, ``rng(s, "demo", 3)``."""
    return np.random.default_rng(seed_sequence(seed, *key))


def trial_seed(seed, batch: str, trial_id: int) -> int:
    """The 63-bit seed of trial ``trial_id`` of the batch named ``batch`` of a run ``seed``.

    It depends on nothing else (not on the number of jobs, the order trials finish or the
    machine), so a trial can be re-run alone with it.
    """
    if not isinstance(batch, str) or not batch:
        raise ValueError(f"batch must be a non-empty name, got {batch!r}")
    state = seed_sequence(seed, "trial", batch, trial_id).generate_state(1, dtype=np.uint64)
    return int(state[0] >> np.uint64(1))
