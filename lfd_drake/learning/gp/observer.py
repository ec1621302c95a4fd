"""The observer's step API (architecture: ``reset()``, ``step(obs)``, ``step(None)``):
:class:`PerturbationObserver` combines the :class:`~lfd_drake.learning.gp.stability.
StabilityModel` prediction with the :class:`~lfd_drake.learning.gp.envelope.Envelope`.
Its pure :meth:`PerturbationObserver.tick` is what ``GPPerturbationObserver`` calls every
period, so an offline replay (:meth:`PerturbationObserver.replay`) reproduces the system's
outputs exactly.

Bounded envelope width (``std_cap``): a force at the hands also bends the compliant joints,
so the measured posture leaves the training manifold and the GP's predictive std grows
towards its prior std -- the envelope widens exactly when the guidance starts and hides it
(measured on the biped: σ of cop_x 0.003 -> 0.022 m within 0.2 s of a pull's onset). With
``std_cap`` the std used by the envelope is ``min(σ, cap)`` per parameter, the cap being a
high quantile of σ on guidance-free validation walking (so the cap almost never acts
there and the calibration of k stays valid): a posture the robot never had when walking
alone does not buy the measurement a wider envelope.

Transient masking (:class:`MaskParams`): the GP models the *steady* gait of a behaviour;
the first steps after the start and the step after a change of the behaviour parameters
(a replan of the gait) are transients it has never seen, and on the biped they were the
main source of false alarms on guidance-free walking. While masked, no new detection can
start (a parameter's run outside the envelope is reset), an active detection goes on and
can be released. The mask covers ``startup_s`` from the first tick and ``after_change_s``
after every tick at which a behaviour parameter changed by more than
``change_threshold``; :func:`mask_flags` gives the same mask offline from a behaviour
trace (calibration uses it, tested equal to the system's).

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_drake.learning.gp.envelope import Envelope
from lfd_drake.learning.gp.stability import StabilityModel

__all__ = ["BEHAVIOUR_BOUND", "JOINT_BOUND_RAD", "MaskParams", "PerturbationObserver",
           "mask_flags"]

#: Largest plausible joint angle (rad): beyond it a sample is a sensor fault, not a posture.
JOINT_BOUND_RAD = 10.0
#: Largest plausible behaviour parameter (m/s, rad/s, or the 0..1 stand-up progress).
BEHAVIOUR_BOUND = 10.0


@dataclass
class MaskParams:
    """Transient masking of new detections (module docstring); all zero: no masking.

    Attributes:
        startup_s: Masked time from the first tick (the gait's start-up), s.
        after_change_s: Masked time after a change of the behaviour parameters, s.
        change_threshold: A change larger than this in any behaviour parameter (its units)
            starts a mask.
        rate_hz: Tick rate (converts the times to ticks).
    """

    startup_s: float = 0.0
    after_change_s: float = 0.0
    change_threshold: float = 1e-3
    rate_hz: float = 100.0

    def __post_init__(self):
        for name in ("startup_s", "after_change_s", "change_threshold"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz!r}")

    @property
    def startup_ticks(self) -> int:
        return int(round(self.startup_s * self.rate_hz))

    @property
    def change_ticks(self) -> int:
        return int(round(self.after_change_s * self.rate_hz))


def mask_flags(behaviour, params: MaskParams) -> np.ndarray:
    """The mask (n,) bool of the ticks of a behaviour trace (n, n_behaviour), exactly as
    :class:`PerturbationObserver` applies it (tick 0 is the first tick; a non-finite row
    neither starts a mask nor becomes the reference of the next comparison)."""
    B = np.asarray(behaviour, float)
    out = np.zeros(len(B), bool)
    remaining, last = params.startup_ticks, None
    for i, b in enumerate(B):
        if last is not None and np.all(np.isfinite(b)) and \
                np.max(np.abs(b - last)) > params.change_threshold:
            remaining = max(remaining, params.change_ticks)
        if np.all(np.isfinite(b)):
            last = b
        out[i] = remaining > 0
        remaining = max(remaining - 1, 0)
    return out


class PerturbationObserver:
    """Prediction + envelope, one tick at a time.

    ``step((joint_angles, behaviour, measured))`` absorbs one sample; ``step(None)`` is a
    tick with every measurement missing (a dropout: all parameters held, ``fault`` raised,
    no guidance can start). A non-finite posture or behaviour makes the prediction
    missing, with the same effect. The state has a fixed size.

    The state is the envelope's state followed by the mask's: the last finite behaviour
    (``n_behaviour``), a flag that one was seen, and the masked ticks remaining (1).

    Args:
        model: Fitted :class:`StabilityModel` (with its embedding, or on raw joint angles).
        envelope: :class:`Envelope` over ``model.names``.
        mask: :class:`MaskParams` (default: no masking).
        std_cap: Optional upper bound (P,) on the predictive std used by the envelope
            (module docstring; None: the GP's std as is).
    """

    def __init__(self, model: StabilityModel, envelope: Envelope,
                 mask: MaskParams | None = None, std_cap=None):
        if not isinstance(model, StabilityModel):
            raise TypeError(f"model must be a fitted StabilityModel, got "
                            f"{type(model).__name__}")
        if not isinstance(envelope, Envelope):
            raise TypeError(f"envelope must be an Envelope, got {type(envelope).__name__}")
        if tuple(envelope.names) != tuple(model.names):
            raise ValueError(f"envelope names {envelope.names} differ from the model's "
                             f"{model.names}")
        mask = MaskParams() if mask is None else mask
        if not isinstance(mask, MaskParams):
            raise TypeError(f"mask must be MaskParams, got {type(mask).__name__}")
        if std_cap is not None:
            std_cap = np.asarray(std_cap, float)
            if std_cap.shape != (len(model.names),) or not np.all(std_cap > 0):
                raise ValueError(f"std_cap must hold {len(model.names)} positive numbers, "
                                 f"got {std_cap!r}")
        self.model = model
        self.envelope = envelope
        self.mask = mask
        self.std_cap = std_cap
        nb = int(model.n_behaviour)
        e0 = envelope.state_size
        #: Slices of the mask's part of the state.
        self.LAST_B, self.SEEN, self.MASK = slice(e0, e0 + nb), e0 + nb, e0 + nb + 1
        self.state_size = e0 + nb + 2
        self._missing = np.full(len(model.names), np.nan)
        self.reset()

    def initial_state(self) -> np.ndarray:
        """The envelope's initial state, no behaviour seen, the start-up mask."""
        s = np.zeros(self.state_size)
        s[:self.envelope.state_size] = self.envelope.initial_state()
        s[self.MASK] = self.mask.startup_ticks
        return s

    def reset(self) -> None:
        """Forget everything: the next step starts from :meth:`initial_state`."""
        self.state = self.initial_state()

    def tick(self, state, joint_angles, behaviour, measured) -> np.ndarray:
        """The pure step: the new state after one sample (``None`` entries, non-finite
        inputs and absurd ones -- a joint angle beyond :data:`JOINT_BOUND_RAD`, a behaviour
        parameter beyond :data:`BEHAVIOUR_BOUND` -- count as missing: the prediction is
        missing, so the envelope holds and raises its fault)."""
        state = np.asarray(state, float)
        b_ok = behaviour is not None and bool(np.all(np.abs(behaviour) <= BEHAVIOUR_BOUND))
        if joint_angles is not None and b_ok and \
                bool(np.all(np.abs(joint_angles) <= JOINT_BOUND_RAD)):
            mean, std = self.model.predict_posture(joint_angles, behaviour)
            if self.std_cap is not None:
                std = np.minimum(std, self.std_cap)
        else:
            mean, std = self._missing, self._missing
        y = self._missing if measured is None else measured
        e = self.envelope
        n_env = e.state_size
        new = np.empty(self.state_size)
        new[:n_env] = e.step(state[:n_env], y, mean, std)
        remaining = state[self.MASK]
        new[self.LAST_B], new[self.SEEN] = state[self.LAST_B], state[self.SEEN]
        if b_ok:
            b = np.asarray(behaviour, float)
            if state[self.SEEN] > 0.5 and \
                    np.max(np.abs(b - state[self.LAST_B])) > self.mask.change_threshold:
                remaining = max(remaining, self.mask.change_ticks)
            new[self.LAST_B], new[self.SEEN] = b, 1.0
        if remaining > 0:
            # No new detection while masked: parameters that were not active stay so and
            # their run outside the envelope restarts; their axes carry no guidance.
            was = state[e.ACTIVE] > 0.5
            active = new[e.ACTIVE]
            exceed = new[e.EXCEED]
            active[~was] = 0.0
            exceed[~was] = 0.0
            for a, i in enumerate(e.axis_index):
                if i >= 0 and not was[i]:
                    new[e.GUIDANCE.start + a] = 0.0
                    new[e.DETECTED.start + a] = 0.0
        new[self.MASK] = max(remaining - 1.0, 0.0)
        return new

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
        s = self.initial_state()
        out = np.empty((len(measured), self.state_size))
        for t, (q, b, y) in enumerate(zip(joint_angles, behaviour, measured, strict=True)):
            s = self.tick(s, q, b, y)
            out[t] = s
        return out
