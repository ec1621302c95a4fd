"""A ``numpy`` PCG64 generator whose state lives in a Drake discrete-state vector.

A LeafSystem that draws random numbers keeps the generator's state in its Context (so a
cloned Context replays the same draws) by reserving :data:`GeneratorState.SIZE` entries
of its discrete state: :meth:`GeneratorState.pack` writes a generator's state there (128-bit
``state`` and ``inc`` as 32-bit words, exact in float64), :meth:`GeneratorState.load` turns
such a slice into a scratch :class:`numpy.random.Generator` for one update, and
:meth:`GeneratorState.dump` reads it back after the draws. The draws are exactly those of
the original generator. Cheaper than an abstract-state Generator (which Drake deep-copies
on every update, ~70 µs).
"""

from __future__ import annotations

import numpy as np

__all__ = ["GeneratorState"]

_WORD = 1 << 32


def _split(value: int) -> list[float]:
    return [float((value >> (32 * k)) % _WORD) for k in range(4)]


def _join(words) -> int:
    return sum(int(w) << (32 * k) for k, w in enumerate(words))


class GeneratorState:
    """Packs and restores a PCG64 generator's state (see the module docstring)."""

    #: Entries of discrete state: state (4 words), inc (4 words), has_uint32, uinteger.
    SIZE = 10

    def __init__(self):
        self._bits = np.random.PCG64()
        self._gen = np.random.Generator(self._bits)

    @staticmethod
    def pack(rng: np.random.Generator) -> np.ndarray:
        """The state of ``rng`` as a ``(SIZE,)`` float vector.

        Raises:
            TypeError: ``rng`` is not a PCG64 ``numpy.random.Generator``.
        """
        if not isinstance(rng, np.random.Generator) or not isinstance(
                rng.bit_generator, np.random.PCG64):
            raise TypeError(f"rng must be a numpy Generator on PCG64 (np.random.default_rng), "
                            f"got {type(rng).__name__}")
        st = rng.bit_generator.state
        return np.array(_split(st["state"]["state"]) + _split(st["state"]["inc"])
                        + [float(st["has_uint32"]), float(st["uinteger"])])

    def load(self, vec) -> np.random.Generator:
        """A generator (a scratch object, valid until the next ``load``) in the state ``vec``."""
        v = np.asarray(vec, dtype=float)
        self._bits.state = {"bit_generator": "PCG64",
                            "state": {"state": _join(v[0:4]), "inc": _join(v[4:8])},
                            "has_uint32": int(v[8]), "uinteger": int(v[9])}
        return self._gen

    def dump(self) -> np.ndarray:
        """The state of the last loaded generator, after its draws."""
        return self.pack(self._gen)
