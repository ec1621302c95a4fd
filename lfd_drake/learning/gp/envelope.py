"""The observer core (seed 002, §III-C, §IV-A): the measured stability parameters against the
GP's envelope, debounced detection, the guidance estimate per axis, and the sensor-fault
policy. :class:`Envelope` is a pure step on a flat state vector (so a Drake system keeps
it in its Context and an offline replay of the same step reproduces it exactly);
:func:`calibrate_k` chooses the envelope's width on guidance-free data.

Per stability parameter p, every tick:

* normalised deviation ``z = (y − μ) / σ`` (μ, σ: the GP's predictive mean and std of y);
* envelope ``μ ± k σ`` ("if the measurement is located outside the predictive uncertainty
  of the Gaussian process we assume that the human is guiding the robot");
* debounced detection with hysteresis: *detected* after ``on_ticks`` consecutive ticks
  with ``|z| > k``, cleared after ``off_ticks`` consecutive ticks with
  ``|z| < release_ratio · k``;
* guidance size: while detected, the part of the deviation the envelope cannot explain,
  ``sign(d) · max(|d| − k σ, 0)`` with ``d = y − μ`` (in the parameter's units; 0 while not
  detected).

Axes (:data:`GUIDANCE_AXES`): each axis reads one parameter (``EnvelopeParams.axes``;
default longitudinal ← ``cop_x`` (Fig. 7), lateral ← ``com_y`` (Fig. 9), vertical ←
``com_z`` (Fig. 5)) times a sign (``EnvelopeParams.signs``), so that a positive guidance is
a pull forward, a push to the left, a lift.

Bad samples: a parameter whose measurement is NaN/inf or beyond its absurd bound
(``max_abs``), or whose prediction is not finite (bad joint angles), is *held*: its mean,
std, z and detection state keep their last good values, the fault flag is raised, and no
new detection can start from it. After ``hold_ticks`` consecutive bad ticks its detection
is cleared (guidance 0: no guidance from stale data). The next good sample resumes.

Nothing here imports pydrake.
"""


import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Envelope", "EnvelopeParams", "calibrate_k", "count_detections", "GUIDANCE_AXES",
           "DEFAULT_AXES"]

#: Guidance axes, in the order of every guidance vector.
GUIDANCE_AXES = ("longitudinal", "lateral", "vertical")
#: Which stability parameter each axis reads by default.
DEFAULT_AXES = {"longitudinal": "cop_x", "lateral": "com_y", "vertical": "com_z"}


@dataclass
class EnvelopeParams:
    """Envelope width, debouncing and fault policy (see the module docstring).

    Attributes:
        k: Envelope half-width in predictive standard deviations.
        k_per_parameter: Overrides of ``k`` by parameter name (from :func:`calibrate_k`).
        release_ratio: Detection clears below ``release_ratio · k`` (hysteresis, in (0, 1]).
        on_ticks: Consecutive ticks outside the envelope that make a detection.
        off_ticks: Consecutive ticks inside the release level that clear it.
        hold_ticks: Bad ticks after which a parameter's detection is cleared.
        max_abs: Absurd bound on ``|y|`` by parameter name (units of the parameter).
        default_max_abs: Absurd bound for parameters not in ``max_abs``.
        axes: Parameter name read by each guidance axis.
        signs: Sign of each axis (+1 or −1) mapping the deviation to the guidance.
    """

    k: float = 3.0
    k_per_parameter: dict[str, float] = field(default_factory=dict)
    release_ratio: float = 0.8
    on_ticks: int = 3
    off_ticks: int = 10
    hold_ticks: int = 10
    max_abs: dict[str, float] = field(default_factory=dict)
    default_max_abs: float = 1e3
    axes: dict[str, str] = field(default_factory=lambda: dict(DEFAULT_AXES))
    signs: dict[str, float] = field(default_factory=lambda: {a: 1.0 for a in GUIDANCE_AXES})

    def __post_init__(self):
        for name in ("k", "default_max_abs"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        if not 0 < self.release_ratio <= 1:
            raise ValueError(f"release_ratio must be in (0, 1], got {self.release_ratio!r}")
        for name in ("on_ticks", "off_ticks", "hold_ticks"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        for axis in list(self.axes) + list(self.signs):
            if axis not in GUIDANCE_AXES:
                raise ValueError(f"unknown guidance axis {axis!r}; axes are {GUIDANCE_AXES}")
        for axis, s in self.signs.items():
            if s not in (1.0, -1.0, 1, -1):
                raise ValueError(f"signs[{axis!r}] must be +1 or -1, got {s!r}")
        for name, v in list(self.k_per_parameter.items()) + list(self.max_abs.items()):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"the value for {name!r} must be finite and > 0, got {v!r}")


class Envelope:
    """The observer core as a pure step (module docstring).

    Args:
        names: Stability parameter names, in the order of the measured vector.
        params: :class:`EnvelopeParams`.

    State layout (slices are attributes): ``MEAN``, ``STD``, ``Z``, ``DEV`` (last good
    ``y − μ``), ``EXCEED``, ``CLEAR``, ``ACTIVE``, ``BAD`` (P each), ``GUIDANCE``,
    ``DETECTED`` (3 each), ``FAULT`` (1).
    """

    def __init__(self, names, params: EnvelopeParams | None = None):
        names = tuple(names)
        if not names or len(set(names)) != len(names):
            raise ValueError(f"names must be distinct stability parameter names, got {names!r}")
        params = EnvelopeParams() if params is None else params
        if not isinstance(params, EnvelopeParams):
            raise TypeError(f"params must be EnvelopeParams, got {type(params).__name__}")
        for name in list(params.k_per_parameter) + list(params.max_abs):
            if name not in names:
                raise ValueError(f"{name!r} (in k_per_parameter/max_abs) is not one of {names}")
        self.names = names
        self.params = params
        P = len(names)
        self.n_parameters = P
        self.k = [float(params.k_per_parameter.get(n, params.k)) for n in names]
        self.max_abs = [float(params.max_abs.get(n, params.default_max_abs)) for n in names]
        self.axis_index = [names.index(params.axes[a]) if params.axes.get(a) in names else -1
                           for a in GUIDANCE_AXES]
        self.axis_sign = [float(params.signs.get(a, 1.0)) for a in GUIDANCE_AXES]
        off = 0
        for attr, size in (("MEAN", P), ("STD", P), ("Z", P), ("DEV", P), ("EXCEED", P),
                           ("CLEAR", P), ("ACTIVE", P), ("BAD", P), ("GUIDANCE", 3),
                           ("DETECTED", 3), ("FAULT", 1)):
            setattr(self, attr, slice(off, off + size))
            off += size
        self.state_size = off

    def initial_state(self) -> np.ndarray:
        """Mean 0, std 1, nothing detected, no fault."""
        s = np.zeros(self.state_size)
        s[self.STD] = 1.0
        return s

    def step(self, state, y, mean, std) -> np.ndarray:
        """One tick: measured ``y`` (P,), predicted ``mean``, ``std`` (P,) → new state.

        A scalar loop over the P parameters (P is small; ~10x cheaper than the same logic
        as numpy array operations at P = 7). :func:`count_detections` reproduces its
        latch in event form (tested).
        """
        p = self.params
        s = np.array(state, dtype=float)
        P = self.n_parameters
        y = np.asarray(y, dtype=float).tolist()
        mean = np.asarray(mean, dtype=float).tolist()
        std = np.asarray(std, dtype=float).tolist()
        st = s.tolist()
        o_mean, o_std, o_z, o_dev = self.MEAN.start, self.STD.start, self.Z.start, \
            self.DEV.start
        o_ex, o_cl, o_ac, o_bad = self.EXCEED.start, self.CLEAR.start, self.ACTIVE.start, \
            self.BAD.start
        any_bad = False
        for i in range(P):
            mu, sd, yi = mean[i], std[i], y[i]
            pred_ok = math.isfinite(mu) and math.isfinite(sd) and sd > 0
            if pred_ok:
                st[o_mean + i], st[o_std + i] = mu, sd
            if pred_ok and math.isfinite(yi) and abs(yi) <= self.max_abs[i]:
                dev = yi - mu
                z = dev / sd
                k = self.k[i]
                exceed = st[o_ex + i] + 1.0 if abs(z) > k else 0.0
                clear = st[o_cl + i] + 1.0 if abs(z) < p.release_ratio * k else 0.0
                active = st[o_ac + i]
                if active == 0.0 and exceed >= p.on_ticks:
                    active = 1.0
                elif active == 1.0 and clear >= p.off_ticks:
                    active = 0.0
                st[o_ex + i], st[o_cl + i], st[o_ac + i] = exceed, clear, active
                st[o_z + i], st[o_dev + i], st[o_bad + i] = z, dev, 0.0
            else:
                any_bad = True
                bad = st[o_bad + i] + 1.0
                st[o_bad + i] = bad
                if bad > p.hold_ticks:
                    st[o_ex + i] = st[o_cl + i] = st[o_ac + i] = 0.0
        # Guidance per axis from the parameter it reads.
        g0, d0 = self.GUIDANCE.start, self.DETECTED.start
        for a, i in enumerate(self.axis_index):
            st[g0 + a] = st[d0 + a] = 0.0
            if i < 0 or st[o_ac + i] < 0.5:
                continue
            d = st[o_dev + i]
            excess = max(abs(d) - self.k[i] * st[o_std + i], 0.0)
            st[g0 + a] = self.axis_sign[a] * math.copysign(excess, d)
            st[d0 + a] = 1.0
        st[self.FAULT.start] = 1.0 if any_bad else 0.0
        return np.array(st)

    def run(self, Y, means, stds, state=None) -> np.ndarray:
        """Offline replay: the states (n, state_size) after each of the n ticks."""
        s = self.initial_state() if state is None else np.asarray(state, float)
        out = np.empty((len(Y), self.state_size))
        for t, (y, m, sd) in enumerate(zip(Y, means, stds, strict=True)):
            s = self.step(s, y, m, sd)
            out[t] = s
        return out


def _run_reaches(flags: np.ndarray, n: int) -> np.ndarray:
    """Indices at which a run of consecutive True in ``flags`` reaches length ``n``."""
    idx = np.arange(flags.size)
    last_false = np.maximum.accumulate(np.where(flags, -1, idx))
    return np.nonzero(idx - last_false == n)[0]


def count_detections(z, ks, on_ticks: int = 3, off_ticks: int = 10,
                     release_ratio: float = 0.8) -> np.ndarray:
    """Detection onsets of the :class:`Envelope` latch on one trace ``z`` (n,), per k in
    ``ks`` (NaN samples are skipped, as the envelope holds through them).

    Event form of the latch (equal to running :meth:`Envelope.step`, tested): a detection
    starts where a run of ``|z| > k`` reaches ``on_ticks`` while none is active, and ends
    where a run of ``|z| < release_ratio k`` reaches ``off_ticks``; a run inside the release
    level resets the run outside it and vice versa, so onsets and releases alternate.
    """
    z = np.abs(np.asarray(z, dtype=float).ravel())
    z = z[np.isfinite(z)]
    out = []
    for k in np.atleast_1d(np.asarray(ks, dtype=float)):
        on = _run_reaches(z > k, int(on_ticks))
        off = _run_reaches(z < release_ratio * k, int(off_ticks))
        count, t = 0, -1
        while True:
            i = np.searchsorted(on, t, side="right")
            if i == on.size:
                break
            count += 1
            j = np.searchsorted(off, on[i], side="right")
            if j == off.size:
                break
            t = off[j]
        out.append(count)
    return np.array(out, dtype=int)


def calibrate_k(z, rate_hz: float, false_alarms_per_min: float,
                params: EnvelopeParams | None = None, k_min: float = 1.0,
                step: float = 0.05):
    """The envelope width k for a stated false-alarm rate on guidance-free data.

    Rule: run the envelope's own debounced latch (``on_ticks``, ``off_ticks``,
    ``release_ratio`` of ``params``) on the normalised deviations ``z`` of guidance-free
    walking (held-out data, not the GP's training data, whose deviations are too small),
    for every k on a grid of spacing ``step`` from ``k_min`` to just above ``max |z|``;
    return the smallest k such that it and every larger grid value give at most
    ``false_alarms_per_min`` detection onsets per minute of data. With a 2-D ``z``
    (n, P) each column gets its own k and the rate is split evenly among the columns
    (so the union of their alarms stays within the target).

    Returns:
        A float (1-D ``z``) or an array of P floats.

    Raises:
        ValueError: empty data, a non-positive rate or a negative target.
    """
    params = EnvelopeParams() if params is None else params
    z = np.asarray(z, dtype=float)
    if rate_hz <= 0 or false_alarms_per_min < 0:
        raise ValueError(f"rate_hz must be > 0 and false_alarms_per_min >= 0, got {rate_hz!r}, "
                         f"{false_alarms_per_min!r}")
    if z.ndim == 2:
        target = false_alarms_per_min / z.shape[1]
        return np.array([calibrate_k(z[:, j], rate_hz, target, params, k_min, step)
                         for j in range(z.shape[1])])
    finite = z[np.isfinite(z)]
    if finite.size == 0:
        raise ValueError("z holds no finite samples")
    minutes = finite.size / rate_hz / 60.0
    top = max(k_min, float(np.abs(finite).max())) + step
    ks = np.arange(k_min, top + 0.5 * step, step)
    rates = count_detections(finite, ks, params.on_ticks, params.off_ticks,
                             params.release_ratio) / minutes
    bad = np.nonzero(rates > false_alarms_per_min)[0]
    return float(ks[bad[-1] + 1]) if bad.size else float(ks[0])
