"""Seed 002's perturbation observer as a Drake system: :class:`GPPerturbationObserver`
(the sparse-GP prediction of the stability parameters from the posture and behaviour, and
the envelope test of the measured ones, §III-C; the numerical core is
:class:`lfd_drake.learning.gp.stability.StabilityModel` and
:class:`lfd_drake.learning.gp.envelope.Envelope`)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.gp.envelope import GUIDANCE_AXES, Envelope
from lfd_drake.learning.gp.observer import MaskParams, PerturbationObserver
from lfd_drake.learning.gp.stability import StabilityModel

__all__ = ["GPPerturbationObserver"]


class GPPerturbationObserver(LeafSystem):
    """Predicted stability parameters, their envelope, and the guidance read from it.

    Every period (``1 / rate_hz``, first update at t = 0) it calls
    :meth:`lfd_drake.learning.gp.observer.PerturbationObserver.tick`: if the joint angles
    and the behaviour parameters are finite, ``(μ, σ) = model.predict_posture(q, b)`` (else
    the prediction is missing and every parameter counts as a bad sample), then
    ``envelope.step(state, y, μ, σ)`` with the measured stability parameters ``y``. All
    state (the envelope's state vector) is one discrete-state group of the Context; the
    offline ``PerturbationObserver.replay`` reproduces the outputs exactly.

    .. pydrake_system::

        name: GPPerturbationObserver
        input_ports:
        - joint_angles
        - behaviour_parameters
        - stability_parameters
        output_ports:
        - predicted_mean
        - predicted_std
        - normalised_deviation
        - guidance
        - detected
        - fault

    Port sizes (P = ``len(model.names)``, in ``model.names`` order, by default
    :data:`~lfd_drake.learning.gp.stability.STABILITY_PARAMETERS`):

    * ``joint_angles``: ``model.n_joints`` (rad, the order the model was trained on);
    * ``behaviour_parameters``: ``model.n_behaviour`` (4:
      :data:`~lfd_drake.learning.gp.stability.BEHAVIOUR_PARAMETERS`);
    * ``stability_parameters`` (measured), ``predicted_mean``, ``predicted_std`` (std of the
      measurement, noise included), ``normalised_deviation`` ``(y − μ)/σ``: P;
    * ``guidance``, ``detected``: 3 (:data:`~lfd_drake.learning.gp.envelope.GUIDANCE_AXES`
      = longitudinal, lateral, vertical; guidance in the axis parameter's units, positive =
      pull forward / push left / lift; detected 0 or 1);
    * ``fault``: 1 (1 while any measured parameter or the prediction is bad: the outputs
      of that parameter are held, see :class:`~lfd_drake.learning.gp.envelope.Envelope`).

    Outputs depend on the state only (no direct feedthrough), so the observer can close a
    loop through the walking controller without an algebraic loop. All outputs are finite.

    Args:
        model: A fitted :class:`~lfd_drake.learning.gp.stability.StabilityModel` (with
            its posture embedding, or trained on raw joint angles).
        envelope: An :class:`~lfd_drake.learning.gp.envelope.Envelope` over
            ``model.names``.
        rate_hz: Update rate (Hz).
        mask: Optional :class:`~lfd_drake.learning.gp.observer.MaskParams`: no new
            detection during the gait's start-up and after a change of the behaviour
            parameters (its ``rate_hz`` is replaced by this system's).
        std_cap: Optional bound (P,) on the predictive std the envelope uses
            (:class:`~lfd_drake.learning.gp.observer.PerturbationObserver`).
    """

    def __init__(self, model: StabilityModel, envelope: Envelope, rate_hz: float = 100.0,
                 mask: MaskParams | None = None, std_cap=None):
        super().__init__()
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be a positive number, got {rate_hz!r}")
        if mask is not None:
            if not isinstance(mask, MaskParams):
                raise TypeError(f"mask must be MaskParams, got {type(mask).__name__}")
            mask = MaskParams(mask.startup_s, mask.after_change_s, mask.change_threshold,
                              float(rate_hz))
        self.core = PerturbationObserver(model, envelope, mask, std_cap)   # checks
        self.model = model
        self.envelope = envelope
        P = len(model.names)
        self._q = self.DeclareVectorInputPort("joint_angles", model.n_joints)
        self._b = self.DeclareVectorInputPort("behaviour_parameters", int(model.n_behaviour))
        self._y = self.DeclareVectorInputPort("stability_parameters", P)
        self._state = self.DeclareDiscreteState(self.core.initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        env = envelope
        for name, sl in (("predicted_mean", env.MEAN), ("predicted_std", env.STD),
                         ("normalised_deviation", env.Z), ("guidance", env.GUIDANCE),
                         ("detected", env.DETECTED), ("fault", env.FAULT)):
            size = sl.stop - sl.start
            self.DeclareVectorOutputPort(name, size, self._slice_calc(sl),
                                         prerequisites_of_calc={self.xd_ticket()})

    def _slice_calc(self, sl: slice):
        st = self._state

        def calc(context, output):
            output.SetFromVector(context.get_discrete_state(st).value()[sl])
        return calc

    @property
    def axes(self) -> tuple[str, ...]:
        """The guidance axes (order of ``guidance`` and ``detected``)."""
        return GUIDANCE_AXES

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).value()
        new = self.core.tick(s, self._q.Eval(context), self._b.Eval(context),
                             self._y.Eval(context))
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
