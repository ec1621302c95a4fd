"""A vector sensor sampled at a fixed rate with bias, white noise and NaN dropouts.

:class:`SampledSensor` is the common part of the walking robot's sensors (encoders,
accelerometer, foot pressure): every ``period`` it reads :meth:`SampledSensor.measure`
(implemented by the subclass from its input ports), adds ``bias + noise_std * N(0, 1)`` and
holds the sample. With probability ``dropout_prob`` per sample a dropout of ``dropout_len``
samples starts, during which the reading is all-NaN and the ``dropout`` output is 1. The
value, the dropout countdown, an optional sensor memory (e.g. the previous velocity of a
finite-difference accelerometer) and the generator
(:class:`~lfd_drake.systems.rng_state.GeneratorState`) are discrete state of the Context.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.systems.rng_state import GeneratorState

__all__ = ["SampledSensor"]


class SampledSensor(LeafSystem):
    """Base class: see the module docstring. Subclasses declare their input ports after
    calling ``super().__init__`` and implement ``measure(context, memory) -> (reading,
    memory)`` (``memory``: the sensor's own ``memory_size`` state entries, initially 0).

    Args:
        size: Length of the reading.
        output_name: Name of the reading's output port.
        period: Sample period (s), e.g. 0.01 for 100 Hz.
        rng: The sensor's own PCG64 Generator (``lfd_drake.seeds.rng(seed, name)``).
        noise_std: White-noise standard deviation per entry (scalar or (size,)).
        bias: Constant offset per entry (scalar or (size,)).
        dropout_prob: Probability per sample that a dropout starts, in [0, 1).
        dropout_len: Samples per dropout.
        memory_size: Entries of sensor memory.
    """

    def __init__(self, size: int, output_name: str, period: float, rng: np.random.Generator,
                 noise_std=0.0, bias=0.0, dropout_prob: float = 0.0, dropout_len: int = 5,
                 memory_size: int = 0):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        if not 0.0 <= dropout_prob < 1.0:
            raise ValueError(f"dropout_prob must lie in [0, 1), got {dropout_prob!r}")
        self._n = int(size)
        self._m = int(memory_size)
        self._noise = np.broadcast_to(np.asarray(noise_std, float), (self._n,)).copy()
        self._bias = np.broadcast_to(np.asarray(bias, float), (self._n,)).copy()
        self._p_drop = float(dropout_prob)
        self._len_drop = int(dropout_len)
        self._gen = GeneratorState()  # scratch generator of one update; state in the Context
        x0 = np.concatenate([np.full(self._n, np.nan), [0.0, 0.0], np.zeros(self._m),
                             GeneratorState.pack(rng)])
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        n = self._n
        self.DeclareVectorOutputPort(
            output_name, n, lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._state).get_value()[:n]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "dropout", 1, lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._state).get_value()[n + 1:n + 2]),
            prerequisites_of_calc={self.xd_ticket()})

    def measure(self, context, memory: np.ndarray):  # pragma: no cover - abstract
        raise NotImplementedError

    def _update(self, context, discrete_state) -> None:
        s = context.get_discrete_state(self._state).get_value().copy()
        n, m = self._n, self._m
        rng = self._gen.load(s[n + 2 + m:])
        value, memory = self.measure(context, s[n + 2:n + 2 + m].copy())
        value = np.asarray(value, float) + self._bias
        value = value + self._noise * rng.standard_normal(n)
        countdown = s[n]
        if countdown > 0:
            countdown -= 1
            value[:] = np.nan
        elif self._p_drop > 0 and rng.random() < self._p_drop:
            countdown = self._len_drop - 1
            value[:] = np.nan
        s[:n] = value
        s[n] = countdown
        s[n + 1] = float(not np.all(np.isfinite(value)))
        s[n + 2:n + 2 + m] = memory
        s[n + 2 + m:] = self._gen.dump()
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)
