"""The HRIHMM baseline recogniser in the hand-over loop, with the PaHMM's responses."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.features.skeleton import N_FEATURES
from lfd_drake.learning.pahmm import SingleLayerHMM
from lfd_drake.systems.sensors.skeleton_tracker import RATE_HZ

__all__ = ["HRIHMMRecognizer"]


class HRIHMMRecognizer(LeafSystem):
    """A :class:`~lfd_drake.learning.pahmm.SingleLayerHMM` (joints only) run online, with
    the responses ``theta`` of the recognised (behaviour, Viterbi state) from ``theta``
    (the PaHMM's: the HRIHMM *is* the PaHMM's HRI layer, so its states are the same).

    .. pydrake_system::

        name: HRIHMMRecognizer
        input_ports:
        - user_features
        output_ports:
        - behaviour
        - state
        - response_theta

    Outputs as :class:`~lfd_drake.systems.learners.pahmm.PaHMMRecognizer`'s ports of the
    same names (``-1`` and NaN for none).

    Args:
        model: The HRIHMM.
        theta: ``(M, N, 8)`` responses.
        rate_hz: Update rate.
    """

    def __init__(self, model: SingleLayerHMM, theta, rate_hz: float = RATE_HZ):
        super().__init__()
        if not isinstance(model, SingleLayerHMM):
            raise TypeError(f"model must be a SingleLayerHMM, got {type(model).__name__}")
        self.model = model
        self._theta = np.asarray(theta, dtype=float)
        self._f = self.DeclareVectorInputPort("user_features", N_FEATURES)
        self._s = self.DeclareAbstractState(AbstractValue.Make(
            {"model": None, "out": np.array([-1.0, -1.0])}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._s)}
        self.DeclareVectorOutputPort("behaviour", 1, self._o(slice(0, 1)), tick)
        self.DeclareVectorOutputPort("state", 1, self._o(slice(1, 2)), tick)
        self.DeclareVectorOutputPort("response_theta", self._theta.shape[2], self._th, tick)

    def _o(self, sl):
        def calc(context, output):
            output.SetFromVector(context.get_abstract_state(self._s).get_value()["out"][sl])
        return calc

    def _th(self, context, output):
        m, n = context.get_abstract_state(self._s).get_value()["out"]
        output.SetFromVector(self._theta[int(m), int(n)] if m >= 0 else
                             np.full(self._theta.shape[2], np.nan))

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._s).get_mutable_value()
        if s["model"] is None:  # the scorer lives in the Context: a private copy per run
            s["model"] = self.model.with_settings()
        rec = s["model"].step(np.asarray(self._f.Eval(context), dtype=float))
        s["out"] = np.array([float(rec.behaviour), float(rec.state)])
