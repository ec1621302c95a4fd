"""Seed 002's behaviour adaptation as a Drake system: :class:`GuidanceAdapter`, the PD law
of §III-C from the observer's guidance to the walking controller's behaviour parameters
(the law itself is :class:`lfd_drake.learning.gp.adaptation.AdaptationLaw`)."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.gp.adaptation import AdaptationLaw

__all__ = ["GuidanceAdapter"]


class GuidanceAdapter(LeafSystem):
    """Guidance (per axis) + nominal behaviour → adapted behaviour parameters.

    Every period ``law.params.dt`` (first update at t = 0) the law's state absorbs the
    ``guidance`` input (:meth:`AdaptationLaw.step`). The output is
    :meth:`AdaptationLaw.behaviour` of the state and the current ``commanded_behaviour``,
    so a change of the nominal command passes straight through (direct feedthrough from
    ``commanded_behaviour`` only; ``guidance`` acts through the state, so a loop
    observer → adapter → walking controller → plant → observer has no algebraic loop).

    .. pydrake_system::

        name: GuidanceAdapter
        input_ports:
        - guidance
        - commanded_behaviour
        output_ports:
        - behaviour_parameters
        - adapter_state

    Port sizes: ``guidance`` 3 (:data:`~lfd_drake.learning.gp.envelope.GUIDANCE_AXES`:
    longitudinal, lateral, vertical; the observer's ``guidance`` output);
    ``commanded_behaviour`` and ``behaviour_parameters`` 4
    (:data:`~lfd_drake.learning.gp.stability.BEHAVIOUR_PARAMETERS`: forward velocity m/s,
    lateral velocity m/s, turn rate rad/s, stand-up progress 0..1); ``adapter_state``
    the law's state (:data:`~lfd_drake.learning.gp.adaptation.LAW_STATE_NAMES`, for
    logging). Non-finite guidance is ignored; non-finite commanded entries are replaced by
    the last finite ones.

    Args:
        law: An :class:`~lfd_drake.learning.gp.adaptation.AdaptationLaw`; its
            ``params.dt`` is the period.
    """

    def __init__(self, law: AdaptationLaw):
        super().__init__()
        if not isinstance(law, AdaptationLaw):
            raise TypeError(f"law must be an AdaptationLaw, got {type(law).__name__}")
        self.law = law
        self._g = self.DeclareVectorInputPort("guidance", 3)
        self._c = self.DeclareVectorInputPort("commanded_behaviour", 4)
        self._state = self.DeclareDiscreteState(law.initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(law.params.dt, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "behaviour_parameters", 4, self._calc_behaviour,
            prerequisites_of_calc={self.xd_ticket(),
                                   self.input_port_ticket(self._c.get_index())})
        self.DeclareStateOutputPort("adapter_state", self._state)

    def _calc_behaviour(self, context, output):
        s = context.get_discrete_state(self._state).value()
        output.SetFromVector(self.law.behaviour(s, self._c.Eval(context)))

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).value()
        new = self.law.step(s, self._g.Eval(context), self._c.Eval(context))
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
