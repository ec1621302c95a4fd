"""The PaHMM recogniser as a periodic system."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.features.objects import N_OBJECT_STATES
from lfd_drake.learning.features.skeleton import N_FEATURES
from lfd_drake.learning.pahmm import PaHMM, Recognition
from lfd_drake.systems.guards import InputGuard
from lfd_drake.systems.sensors.skeleton_tracker import RATE_HZ

__all__ = ["PaHMMRecognizer"]


class PaHMMRecognizer(LeafSystem):
    """The PaHMM recogniser as a periodic system (one :meth:`PaHMM.step` per tick).

    The abstract state holds the :class:`~lfd_drake.learning.pahmm.OnlineState` of
    :meth:`PaHMM.new_state` (window scorers restarted at every onset of user motion and,
    with the model's ``reset_at_rest``, when the user is back at the learned rest pose) and
    the last :class:`~lfd_drake.learning.pahmm.Recognition`; the fitted model is a constant of
    the system. Per tick the work is one emission evaluation and one batched forward/Viterbi step
    per model bank (no re-scoring of the window). NaN features (occlusion, dropout) are
    marginalised or skipped by the scorers; with the HRI window empty the decision uses the
    object model alone, and with neither it outputs none.

    Outputs: ``behaviour`` (index, ``-1`` for none), ``confidence`` (M), ``state`` (Viterbi
    state of the recognised behaviour's HRI model, ``-1`` for none), and the response of
    that state for the robot: ``response_theta`` (partner arm angles, 8), ``response_k``
    (partner-minus-user wrist translation in the user's torso frame, 3) and ``response_c``
    (cooperative fraction in [0, 1]); NaN while none; ``rest_confidence``: the confidence of
    the model's rest hypothesis ("user at rest" -- on the last ``rest_window`` frames with
    the two-stage decision, :func:`~lfd_drake.learning.pahmm.decide_two_stage`; NaN for a
    model without one); ``fault``: 1 when the last sample had an unusable entry (a missing
    or impossible feature, an object state that is neither a state nor ``-1``).

    Bad samples: a feature that is inf or beyond ``feature_bound`` (the features are arm
    angles in rad and their rates in rad/s; no arm moves at 1e3 rad/s) is a fault, not
    data: it is treated like an occluded feature (NaN, marginalised), so a glitch can
    neither overflow the Gaussian terms nor be recognised as a behaviour, and ``fault``
    reads 1 for that tick. An object state that is not one of the states is "not
    observed". ``behaviour``, ``confidence`` and ``state`` are always finite.

    .. pydrake_system::

        name: PaHMMRecognizer
        input_ports:
        - user_features
        - object_state
        output_ports:
        - behaviour
        - confidence
        - state
        - response_theta
        - response_k
        - response_c
        - rest_confidence
        - fault

    Args:
        model: A fitted :class:`~lfd_drake.learning.pahmm.PaHMM`.
        rate_hz: Update rate (the tracker's).
        feature_bound: Largest possible magnitude of a feature (rad, rad/s).
    """

    def __init__(self, model: PaHMM, rate_hz: float = RATE_HZ, feature_bound: float = 1e3):
        super().__init__()
        if not isinstance(model, PaHMM):
            raise TypeError(f"model must be a PaHMM, got {type(model).__name__}")
        self.model = model
        M = model.n_behaviours
        self._features = self.DeclareVectorInputPort("user_features", N_FEATURES)
        self._guard = InputGuard("user_features", N_FEATURES, feature_bound)
        self._object = self.DeclareVectorInputPort("object_state", 1)
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"online": model.new_state(), "rec": Recognition(-1, np.zeros(M)), "fault": 0.0}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._state)}
        outs = (("behaviour", 1, lambda r: [r.behaviour]),
                ("confidence", M, lambda r: r.confidence),
                ("state", 1, lambda r: [r.state]),
                ("response_theta", model.theta.shape[2], lambda r: r.theta),
                ("response_k", 3, lambda r: r.k),
                ("response_c", 1, lambda r: [r.c]),
                ("rest_confidence", 1, lambda r: [r.rest]))
        for name, n, get in outs:
            self.DeclareVectorOutputPort(name, n, self._out(get), tick)
        self.DeclareVectorOutputPort(
            "fault", 1, lambda c, o: o.SetAtIndex(
                0, c.get_abstract_state(self._state).get_value().get("fault", 0.0)), tick)

    def _out(self, get):
        def calc(context, output):
            rec = context.get_abstract_state(self._state).get_value()["rec"]
            output.SetFromVector(np.asarray(get(rec), dtype=float))
        return calc

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        raw = np.asarray(self._features.Eval(context), dtype=float)
        x = self._guard.clean(raw)
        sym = float(self._object.Eval(context)[0])
        s["fault"] = float(bool(np.any(np.isnan(x))) or
                           not (sym == -1 or (np.isfinite(sym) and 0 <= sym < N_OBJECT_STATES)))
        symbol = int(sym) if np.isfinite(sym) and 0 <= sym < N_OBJECT_STATES else -1
        s["rec"] = self.model.step(x, symbol, state=s["online"])
