"""The behaviour adaptation of seed 002 (§III-C): "a simple proportional-derivative
controller to adapt the robot's behavior based on the difference between the predicted
and measured stability parameters". :class:`AdaptationLaw` is a pure step on a flat state
vector; :class:`AdaptationParams` holds its gains and limits.

Input: the observer's guidance (:data:`~lfd_drake.learning.gp.envelope.GUIDANCE_AXES`
order: the deviation beyond the envelope, signed so that positive is a pull forward, a
push to the left, a lift; metres for the default axes) and the nominal (commanded)
behaviour parameters. Output: the behaviour parameters
(:data:`~lfd_drake.learning.gp.stability.BEHAVIOUR_PARAMETERS` order) for the walking
controller. Per axis, with ``e`` the guidance while the axis is engaged (else 0) and
``ė = (e − e_prev) / dt``:

* **longitudinal** (walking velocity; Fig. 7: "the walking velocity is increased whenever
  the measured C_Px is outside the area of uncertainty", and it stays at the new velocity
  afterwards): the PD output is the *rate* of the velocity offset,
  ``Δv̇ = kp e + kd ė``, limited to ``max_accel``; ``v = nominal + Δv`` within
  ``[−max_backward, max_forward]`` (the offset is clipped with it: no wind-up). An
  optional leak ``forward_leak_s`` returns it to the nominal velocity.
* **lateral** (side-step velocity; Fig. 9: side steps "whenever the table is pushed"):
  the PD output *is* the side-step velocity offset, ``Δv_y → kp e + kd ė``, approached at
  most ``max_lateral_accel`` per second, within ``±max_lateral``; it returns to 0 when the
  push ends.
* **vertical** (stand up; Fig. 5: "the robot is standing up as long as the human is
  lifting it"): a lift (``e > 0``) advances the stand-up progress at
  ``kp e + kd ė`` ∈ [0, ``max_stand_rate``] per second; it never goes back (pushing down
  does not crouch); ``stand_up = max(nominal, progress)`` in [0, 1].
* **hysteresis**: an axis engages when ``|g| > engage`` and disengages when
  ``|g| < release`` (``release < engage``), so a guidance flickering at the envelope edge
  does not chatter the gait.
* ``turn_rate`` passes through.

Non-finite guidance entries count as 0 (no adaptation from a bad sample); non-finite
nominal entries are replaced by the last finite ones (zeros before any).

Nothing here imports pydrake.
"""


from dataclasses import dataclass

import numpy as np

__all__ = ["AdaptationLaw", "AdaptationParams", "LAW_STATE_NAMES"]

#: Entries of the law's state vector.
LAW_STATE_NAMES = ("forward_offset", "lateral_offset", "stand_progress", "prev_longitudinal",
                   "prev_lateral", "prev_vertical", "engaged_longitudinal", "engaged_lateral",
                   "engaged_vertical", "nominal_forward", "nominal_lateral", "nominal_turn",
                   "nominal_stand")
(FWD, LAT, STAND, PREV, ENGAGED, NOMINAL) = (0, 1, 2, slice(3, 6), slice(6, 9), slice(9, 13))


@dataclass
class AdaptationParams:
    """Gains and limits of the PD adaptation law (module docstring).

    Attributes:
        dt: Period of the law (s).
        kp_longitudinal: (m/s²) per metre of longitudinal guidance.
        kd_longitudinal: (m/s²) per (m/s) of the guidance rate (1/s).
        kp_lateral: (m/s) per metre of lateral guidance.
        kd_lateral: (m/s) per (m/s) of the guidance rate (s).
        kp_vertical: Stand-up progress (1/s) per metre of lift guidance.
        kd_vertical: Progress rate (1/s) per (m/s) of the guidance rate.
        max_forward, max_backward: Walking-velocity limits (m/s, both ≥ 0).
        max_lateral: Side-step velocity limit (m/s).
        max_accel: Rate limit of the walking velocity (m/s²).
        max_lateral_accel: Rate limit of the side-step velocity (m/s²).
        max_stand_rate: Largest stand-up progress rate (1/s).
        engage: |guidance| that engages an axis (m).
        release: |guidance| below which an engaged axis disengages (m; < engage).
        forward_leak_s: Time constant returning the velocity offset to 0 (s; 0: none).
    """

    dt: float = 0.01
    kp_longitudinal: float = 20.0
    kd_longitudinal: float = 0.0
    kp_lateral: float = 5.0
    kd_lateral: float = 0.0
    kp_vertical: float = 50.0
    kd_vertical: float = 0.0
    max_forward: float = 0.1
    max_backward: float = 0.1
    max_lateral: float = 0.05
    max_accel: float = 0.1
    max_lateral_accel: float = 0.2
    max_stand_rate: float = 1.0
    engage: float = 1e-3
    release: float = 2e-4
    forward_leak_s: float = 0.0

    def __post_init__(self):
        for name, v in vars(self).items():
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.dt <= 0:
            raise ValueError(f"dt must be > 0, got {self.dt!r}")
        if self.release > self.engage:
            raise ValueError(f"release ({self.release}) must not exceed engage "
                             f"({self.engage}): that is the hysteresis")


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


class AdaptationLaw:
    """The PD adaptation law as ``step(state, guidance, commanded) -> state`` and
    ``behaviour(state, commanded) -> (4,)`` (module docstring).

    Args:
        params: :class:`AdaptationParams`.
    """

    state_size = len(LAW_STATE_NAMES)

    def __init__(self, params: AdaptationParams | None = None):
        params = AdaptationParams() if params is None else params
        if not isinstance(params, AdaptationParams):
            raise TypeError(f"params must be AdaptationParams, got {type(params).__name__}")
        self.params = params

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.state_size)

    def _nominal(self, state, commanded) -> np.ndarray:
        c = np.asarray(commanded, dtype=float)
        if c.shape != (4,):
            raise ValueError(f"commanded behaviour must have 4 entries, got shape {c.shape}")
        return np.where(np.isfinite(c), c, state[NOMINAL])

    def step(self, state, guidance, commanded) -> np.ndarray:
        """One period: absorb ``guidance`` (3,) given the nominal ``commanded`` (4,)."""
        p = self.params
        s = np.array(state, dtype=float, copy=True)
        g = np.asarray(guidance, dtype=float)
        if g.shape != (3,):
            raise ValueError(f"guidance must have 3 entries, got shape {g.shape}")
        g = np.where(np.isfinite(g), g, 0.0)
        nominal = self._nominal(s, commanded)
        s[NOMINAL] = nominal
        engaged = s[ENGAGED].copy()
        mag = np.abs(g)
        engaged = np.where(engaged > 0.5, (mag >= p.release).astype(float),
                           (mag > p.engage).astype(float))
        e = np.where(engaged > 0.5, g, 0.0)
        de = (e - s[PREV]) / p.dt
        s[PREV] = e
        s[ENGAGED] = engaged
        # Longitudinal: PD on the rate of the velocity offset.
        rate = _clip(p.kp_longitudinal * e[0] + p.kd_longitudinal * de[0], -p.max_accel,
                     p.max_accel)
        off = s[FWD] + rate * p.dt
        if p.forward_leak_s > 0:
            off -= off * min(1.0, p.dt / p.forward_leak_s)
        v = _clip(nominal[0] + off, -p.max_backward, p.max_forward)
        s[FWD] = v - nominal[0]
        # Lateral: PD velocity offset, rate-limited.
        target = p.kp_lateral * e[1] + p.kd_lateral * de[1]
        dv = _clip(target - s[LAT], -p.max_lateral_accel * p.dt, p.max_lateral_accel * p.dt)
        vy = _clip(nominal[1] + s[LAT] + dv, -p.max_lateral, p.max_lateral)
        s[LAT] = vy - nominal[1]
        # Vertical: lifting advances the stand-up progress.
        up = _clip(p.kp_vertical * e[2] + p.kd_vertical * de[2], 0.0, p.max_stand_rate)
        s[STAND] = _clip(max(s[STAND], nominal[3]) + up * p.dt, 0.0, 1.0) if up > 0 else \
            s[STAND]
        return s

    def behaviour(self, state, commanded) -> np.ndarray:
        """The behaviour parameters (4,) for ``state`` and the nominal ``commanded``."""
        p = self.params
        s = np.asarray(state, dtype=float)
        nominal = self._nominal(s, commanded)
        return np.array([
            _clip(nominal[0] + s[FWD], -p.max_backward, p.max_forward),
            _clip(nominal[1] + s[LAT], -p.max_lateral, p.max_lateral),
            nominal[2],
            _clip(max(nominal[3], s[STAND]), 0.0, 1.0),
        ])

    def run(self, guidance, commanded, state=None) -> np.ndarray:
        """Offline replay: the behaviour parameters (n, 4) after each tick."""
        s = self.initial_state() if state is None else np.asarray(state, float)
        out = np.empty((len(guidance), 4))
        for t, (g, c) in enumerate(zip(guidance, commanded, strict=True)):
            s = self.step(s, g, c)
            out[t] = self.behaviour(s, c)
        return out
