"""Base of the systems whose whole state is one discrete vector kept by a pure core."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

__all__ = ["CoreStateSystem"]


class CoreStateSystem(LeafSystem):
    """A LeafSystem that declares ``self._state`` and reads outputs from it through ``_calc``.

    Subclasses call ``LeafSystem.__init__(self)``, declare ``self._state`` with
    ``DeclareDiscreteState(core.initial_state())`` and their output ports with
    ``self._calc(fn)``, ``fn`` a pure function of the state vector.
    """

    def _calc(self, fn):
        def calc(context, output):
            output.SetFromVector(fn(context.get_discrete_state(self._state).get_value()))
        return calc
