"""Stepwise Butterworth low-pass filter with its state in the Context."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.filters import design_lowpass, sos_initial_state, sos_step
from lfd_drake.systems.guards import InputGuard

__all__ = ["ButterworthLowPass"]


class ButterworthLowPass(LeafSystem):
    """Stepwise Butterworth low-pass filter, state in Drake discrete state.

    The coefficients come from ``scipy.signal.butter`` (second-order sections, sample
    rate ``1 / period``); each periodic update applies one sample of ``sosfilt``
    (:func:`lfd_drake.learning.filters.sos_step`). The first good sample initialises the
    state in steady state (no start-up transient from the sensor's offset).

    Dropouts: a sample with NaN, +-inf or an entry beyond ``bound``
    (:class:`~lfd_drake.systems.guards.InputGuard`: an impossible reading is a fault, not
    data) leaves the filter state unchanged (held), the output becomes NaN ("no reading")
    and ``dropout`` is 1; the next good sample continues from the held state, so ``y`` is
    never inf and never follows a glitch.
    Before the first good sample the output is NaN and ``dropout`` is 1 as well, so that
    nothing downstream (a logged demonstration, a policy) takes the unset state for a
    zero wrench.

    .. pydrake_system::

        name: ButterworthLowPass
        input_ports:
        - u
        output_ports:
        - y
        - dropout

    Args:
        size: Number of channels.
        cutoff_hz: Cut-off frequency.
        period: Sample period (s).
        order: Filter order.
        bound: Largest possible magnitude of an input entry (default 1e6, beyond any force,
            torque or position of these scenes).
    """

    def __init__(self, size: int, cutoff_hz: float, period: float, order: int = 2,
                 bound: float = 1e6):
        LeafSystem.__init__(self)
        self._size = int(size)
        self._guard = InputGuard("u", self._size, bound)
        self.sos = design_lowpass(cutoff_hz, 1.0 / period, order)
        self._ns = self.sos.shape[0]
        nz = self._ns * 2 * self._size
        self._nz = nz
        # [y (size), dropout, initialised, z (n_sections*2*size)]; until the first good
        # sample the output is NaN with ``dropout`` = 1 (no reading yet, not a zero wrench).
        x0 = np.zeros(self._size + 2 + nz)
        x0[:self._size] = np.nan
        x0[self._size] = 1.0
        self._state = self.DeclareDiscreteState(x0)
        self.DeclareVectorInputPort("u", self._size)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("y", self._size, self._calc_y,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("dropout", 1, self._calc_flag,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        u = self._guard.read(self.get_input_port(0), context)
        n = self._size
        if np.isnan(u).any():
            s[:n] = np.nan
            s[n] = 1.0
        else:
            if s[n + 1] == 0.0:
                z = sos_initial_state(self.sos, u)
            else:
                z = s[n + 2:].reshape(self._ns, 2, n)
            y, z = sos_step(self.sos, z, u)
            s[:n] = y
            s[n] = 0.0
            s[n + 1] = 1.0
            s[n + 2:] = z.reshape(-1)
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _calc_y(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:self._size])

    def _calc_flag(self, context, output):
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[self._size]])
