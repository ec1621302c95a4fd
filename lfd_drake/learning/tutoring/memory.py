"""The *Persistent Object Memory* (seed 003, §II-A): known objects with filtered poses,
velocities and a confidence that decays with the time since the last observation.

Per object and per frame (30 Hz), a tracked pose ``(x, y, z, yaw)``:

1. is checked: a pose with any NaN is a *miss* (the tracker's NaN), one with an inf, a
   position beyond ``position_bound_m`` or a yaw beyond 2π is *rejected* (treated as a
   miss and flagged in :attr:`fault`);
2. has its yaw unwrapped to the branch nearest the current estimate (no 2 pi jumps);
3. enters a ring buffer with its time; the element-wise median of the last
   ``median_window`` samples (removes single-frame outliers) is
4. low-pass filtered by a first-order Butterworth section
   (:func:`lfd_drake.learning.filters.design_lowpass`, cutoff ``pose_cutoff_hz``);
5. the velocity is the least-squares slope of the last ``velocity_window`` samples against
   their times (:func:`window_slope`; a first-order Savitzky--Golay derivative that also
   takes missed frames' gaps into account). A finite difference of noisy 30 Hz poses is
   too noisy for eq. (1) (3 mm of position noise gives 0.13 m/s; 0.03 rad of yaw noise
   1.3 rad/s, 0.25 m/s at the end of the stick); over 7 samples the noise is 7x lower for
   a lag of 3 frames.

A miss updates the age, and for up to ``velocity_hold_s`` the pose moves on with the held
velocity (dead reckoning through the short occlusions of a carried object: the hand in
front of it); then the velocity is zero and the pose held. The confidence
``exp(-age / confidence_tau_s)`` decays (0 until the object was seen once). The median
takes only the samples of the last ``median_window`` frames, so that samples from before
a miss do not drag the estimate back. After a gap longer than ``velocity_hold_s`` the
ring buffer and the pose filter restart at the new sample. A *frozen* object (used while
the robot manipulates, §IV-B) ignores observations; its pose and confidence are held and its
velocity is zero. Unfreezing continues from the held values.

The whole state is one float vector (:meth:`ObjectMemory.initial_state`,
:meth:`ObjectMemory.update` is a pure function of it), so a LeafSystem keeps it in discrete
state; :meth:`ObjectMemory.step` is the step API over the same update.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lfd_drake.learning.filters import design_lowpass
from lfd_drake.learning.state_layout import state_slices
from lfd_drake.learning.tutoring.objects import wrap_angle

__all__ = ["MemoryParams", "ObjectMemory", "window_slope"]


def _wrap(a: float) -> float:
    """``a`` wrapped to ``[-pi, pi)`` (plain float)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def window_slope(times: list[float], values: list[float]) -> float:
    """Least-squares slope of ``values`` against ``times`` (0 for fewer than 2 samples)."""
    m = len(times)
    if m < 2:
        return 0.0
    tm = sum(times) / m
    vm = sum(values) / m
    num = sum((t - tm) * (v - vm) for t, v in zip(times, values, strict=True))
    den = sum((t - tm) ** 2 for t in times)
    return num / den if den > 0.0 else 0.0


def _median(v: list[float]) -> float:
    v = sorted(v)
    m = len(v) // 2
    return v[m] if len(v) % 2 else 0.5 * (v[m - 1] + v[m])


@dataclass
class MemoryParams:
    """Constants of the object memory (chosen a priori; see the module docstring)."""

    median_window: int = 3
    pose_cutoff_hz: float = 10.0
    velocity_window: int = 7
    velocity_hold_s: float = 0.25
    confidence_tau_s: float = 1.0
    position_bound_m: float = 5.0


class ObjectMemory:
    """Persistent object memory for ``n_objects`` objects (see the module docstring).

    Args:
        n_objects: Number of objects (4 pose entries each).
        params: :class:`MemoryParams`.
        period: Frame period (s), 1/30 for the 30 Hz tracker.

    Raises:
        ValueError: a non-positive period or object count, a median window < 1, or cut-offs
            outside ``(0, rate/2)``.
    """

    def __init__(self, n_objects: int = 3, params: MemoryParams | None = None,
                 period: float = 1.0 / 30.0):
        self.n_objects = int(n_objects)
        self.params = params if params is not None else MemoryParams()
        self.period = float(period)
        if self.n_objects < 1:
            raise ValueError(f"n_objects must be >= 1, got {n_objects!r}")
        if not self.period > 0.0:
            raise ValueError(f"period must be > 0, got {period!r}")
        if int(self.params.median_window) < 1:
            raise ValueError(f"median_window must be >= 1, got {self.params.median_window!r}")
        if int(self.params.velocity_window) < 2:
            raise ValueError(f"velocity_window must be >= 2, got "
                             f"{self.params.velocity_window!r}")
        rate = 1.0 / self.period
        # First-order Butterworth sections [b0 b1 0 1 a1 0]: y = b0 u + z, z' = b1 u - a1 y.
        sos_p = design_lowpass(self.params.pose_cutoff_hz, rate, 1)[0]
        self._coef_p = (float(sos_p[0]), float(sos_p[1]), float(sos_p[4]))
        n = self.n_objects
        self._med = int(self.params.median_window)
        self._win = int(self.params.velocity_window)
        k = max(self._med, self._win)
        self._k = k
        # buf: per object and slot (time, x, y, z, yaw); clock: time of the memory.
        sizes = [("pose", 4 * n), ("vel", 4 * n), ("zp", 4 * n), ("buf", k * 5 * n),
                 ("count", n), ("head", n), ("age", n), ("seen", n), ("since", n),
                 ("frozen", n), ("clock", 1), ("fault", 1)]
        self._slices, self.state_size = state_slices(sizes)
        self.state = self.initial_state()

    # ------------------------------------------------------------------ state vector
    def initial_state(self) -> np.ndarray:
        """The state before any frame: nothing seen, confidence 0."""
        return np.zeros(self.state_size)

    def view(self, state, name: str) -> np.ndarray:
        """A named part of ``state`` (``pose``, ``vel``, ``age``, ``seen``, ``frozen``...)."""
        return state[self._slices[name]]

    def poses(self, state) -> np.ndarray:
        """Filtered poses ``(4n,)``, yaw wrapped to ``(-pi, pi]``."""
        p = np.array(state[self._slices["pose"]]).reshape(self.n_objects, 4)
        p[:, 3] = wrap_angle(p[:, 3])
        return p.reshape(-1)

    def velocities(self, state) -> np.ndarray:
        """Velocities ``(4n,)``: vx, vy, vz, yaw rate per object."""
        return np.array(state[self._slices["vel"]])

    def confidence(self, state) -> np.ndarray:
        """``exp(-age / tau)`` per object, 0 for an object never seen."""
        age = state[self._slices["age"]]
        seen = state[self._slices["seen"]]
        return np.where(seen > 0.5, np.exp(-age / self.params.confidence_tau_s), 0.0)

    def fault(self, state) -> float:
        """1.0 if a sample was rejected (inf, beyond the position bound, yaw beyond 2π) in the
        last frame."""
        return float(state[self._slices["fault"]][0])

    # ------------------------------------------------------------------ the update
    def update(self, state, objects, freeze=None) -> np.ndarray:
        """One frame: the new state (a fresh vector; ``state`` is not modified).

        Args:
            state: The current state vector.
            objects: ``(4n,)`` tracked poses, NaN for a missed object, or ``None`` (every
                object missed).
            freeze: ``(n,)`` values > 0.5 freeze an object, or ``None`` (none frozen).

        Raises:
            ValueError: a frame of the wrong size.
        """
        n, k, dt, prm = self.n_objects, self._k, self.period, self.params
        sl = self._slices
        s = np.asarray(state, dtype=float).tolist()   # plain floats: 12 channels per tick
        if objects is None:
            x = [math.nan] * (4 * n)
        else:
            x = np.asarray(objects, dtype=float).reshape(-1).tolist()
            if len(x) != 4 * n:
                raise ValueError(f"objects must have {4 * n} entries (x, y, z, yaw per "
                                 f"object), got {len(x)}")
        frozen = [False] * n if freeze is None else \
            [v > 0.5 for v in np.asarray(freeze, dtype=float).reshape(n).tolist()]
        pb0, pb1, pa1 = self._coef_p
        o_pose, o_vel, o_zp, o_buf = (sl[m].start for m in ("pose", "vel", "zp", "buf"))
        o_cnt, o_head, o_age = (sl[m].start for m in ("count", "head", "age"))
        o_seen, o_since, o_frz = (sl[m].start for m in ("seen", "since", "frozen"))
        clock = s[sl["clock"].start] + dt
        s[sl["clock"].start] = clock
        rejected_any = False
        bound = prm.position_bound_m
        for i in range(n):
            xi = x[4 * i:4 * i + 4]
            total = xi[0] + xi[1] + xi[2] + xi[3]
            miss = total != total          # NaN anywhere: the tracker's miss
            good = not miss and math.isfinite(total) and max(
                abs(xi[0]), abs(xi[1]), abs(xi[2])) <= bound and abs(xi[3]) <= math.tau
            if not good and not miss:
                rejected_any = True
            s[o_frz + i] = 1.0 if frozen[i] else 0.0
            if frozen[i]:
                for c in range(4):
                    s[o_vel + 4 * i + c] = 0.0
                continue
            if not good:
                s[o_age + i] += dt
                s[o_since + i] += dt
                if s[o_since + i] > prm.velocity_hold_s or s[o_seen + i] < 0.5:
                    for c in range(4):
                        s[o_vel + 4 * i + c] = 0.0
                else:   # dead reckoning: the held velocity moves the pose (and the filter)
                    for c in range(4):
                        jp = o_pose + 4 * i + c
                        s[jp] += s[o_vel + 4 * i + c] * dt
                        s[o_zp + 4 * i + c] = (1.0 - pb0) * s[jp]
                continue
            first = s[o_seen + i] < 0.5
            restart = first or s[o_since + i] + dt > prm.velocity_hold_s + 1e-9
            ref = xi[3] if first else s[o_pose + 4 * i + 3]
            xi = [xi[0], xi[1], xi[2], ref + _wrap(xi[3] - ref)]
            if restart:
                s[o_cnt + i] = 0.0
            slot = int(s[o_head + i]) % k
            base = o_buf + (i * k + slot) * 5
            s[base] = clock
            s[base + 1:base + 5] = xi
            s[o_head + i] = float((slot + 1) % k)
            cnt = min(int(s[o_cnt + i]) + 1, k)
            s[o_cnt + i] = float(cnt)
            # The last cnt samples, newest first.
            rows = [s[o_buf + (i * k + (slot - j) % k) * 5:o_buf + (i * k + (slot - j) % k)
                      * 5 + 5] for j in range(cnt)]
            # The median over the samples of the last median_window frames only: after a
            # missed frame the older samples would drag the estimate back.
            recent = clock - (self._med - 0.5) * dt
            med_rows = [r for r in rows[:min(cnt, self._med)] if r[0] >= recent]
            vel_rows = rows[:min(cnt, self._win)]
            times = [r[0] for r in vel_rows]
            for c in range(4):
                med = _median([r[c + 1] for r in med_rows])
                jp = o_zp + 4 * i + c
                if restart:
                    s[jp] = (1.0 - pb0) * med        # steady state for a constant input
                filt = pb0 * med + s[jp]
                s[jp] = pb1 * med - pa1 * filt
                s[o_pose + 4 * i + c] = filt
                s[o_vel + 4 * i + c] = window_slope(times, [r[c + 1] for r in vel_rows])
            s[o_age + i] = 0.0
            s[o_since + i] = 0.0
            s[o_seen + i] = 1.0
        s[sl["fault"].start] = 1.0 if rejected_any else 0.0
        return np.array(s)

    # ------------------------------------------------------------------ step API
    def reset(self) -> None:
        """Forget everything."""
        self.state = self.initial_state()

    def step(self, objects, freeze=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Absorb one frame (``None``: every object missed); returns
        ``(poses, velocities, confidence)``."""
        self.state = self.update(self.state, objects, freeze)
        return self.poses(self.state), self.velocities(self.state), self.confidence(self.state)
