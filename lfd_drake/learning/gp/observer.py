"""The observer's step API (architecture: ``reset()``, ``step(obs)``, ``step(None)``):
:class:`PerturbationObserver` combines the :class:`~lfd_drake.learning.gp.stability.
StabilityModel` prediction with the :class:`~lfd_drake.learning.gp.envelope.Envelope`.
Its pure :meth:`PerturbationObserver.tick` is what ``GPPerturbationObserver`` calls every
period, so an offline replay (:meth:`PerturbationObserver.replay`) reproduces the system's
outputs exactly.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.gp.envelope import Envelope
from lfd_drake.learning.gp.stability import StabilityModel

__all__ = ["PerturbationObserver"]


class PerturbationObserver:
    """Prediction + envelope, one tick at a time.

    ``step((joint_angles, behaviour, measured))`` absorbs one sample; ``step(None)`` is a
    tick with every measurement missing (a dropout: all parameters held, ``fault`` raised,
    no guidance can start). A non-finite posture or behaviour makes the prediction
    missing, with the same effect. The state has a fixed size.

    Args:
        model: Fitted :class:`StabilityModel` (with its embedding, or on raw joint angles).
        envelope: :class:`Envelope` over ``model.names``.
    """

    def __init__(self, model: StabilityModel, envelope: Envelope):
        if not isinstance(model, StabilityModel):
            raise TypeError(f"model must be a fitted StabilityModel, got "
                            f"{type(model).__name__}")
        if not isinstance(envelope, Envelope):
            raise TypeError(f"envelope must be an Envelope, got {type(envelope).__name__}")
        if tuple(envelope.names) != tuple(model.names):
            raise ValueError(f"envelope names {envelope.names} differ from the model's "
                             f"{model.names}")
        self.model = model
        self.envelope = envelope
        self._missing = np.full(len(model.names), np.nan)
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next step starts from the envelope's initial state."""
        self.state = self.envelope.initial_state()

    def tick(self, state, joint_angles, behaviour, measured) -> np.ndarray:
        """The pure step: the new envelope state after one sample (``None`` entries or
        non-finite inputs count as missing)."""
        if joint_angles is not None and behaviour is not None and \
                np.all(np.isfinite(joint_angles)) and np.all(np.isfinite(behaviour)):
            mean, std = self.model.predict_posture(joint_angles, behaviour)
        else:
            mean, std = self._missing, self._missing
        y = self._missing if measured is None else measured
        return self.envelope.step(state, y, mean, std)

    def step(self, obs) -> dict[str, np.ndarray]:
        """Absorb ``obs = (joint_angles, behaviour, measured)`` or ``None``; return the
        estimate (the same values as the system's output ports)."""
        q, b, y = (None, None, None) if obs is None else obs
        self.state = self.tick(self.state, q, b, y)
        return self.estimate(self.state)

    def estimate(self, state) -> dict[str, np.ndarray]:
        """The named outputs of ``state``."""
        e = self.envelope
        return {"predicted_mean": state[e.MEAN], "predicted_std": state[e.STD],
                "normalised_deviation": state[e.Z], "guidance": state[e.GUIDANCE],
                "detected": state[e.DETECTED], "fault": state[e.FAULT]}

    def replay(self, joint_angles, behaviour, measured) -> np.ndarray:
        """Offline replay from the initial state: the states (n, state_size) after each
        tick (rows with NaN count as missing)."""
        s = self.envelope.initial_state()
        out = np.empty((len(measured), self.envelope.state_size))
        for t, (q, b, y) in enumerate(zip(joint_angles, behaviour, measured, strict=True)):
            s = self.tick(s, q, b, y)
            out[t] = s
        return out
