"""Segmentation of a demonstration by return to rest, and the online rest/motion detectors.

* :func:`segment_by_rest` cuts a demonstration where both teachers are back at rest and
  rejects segments shorter than 1 s; :func:`away_from_rest` is its per-teacher test;
  :func:`cooperative_flags` is eq. (4) of the baggage-handling study.
* :class:`MotionOnset` and :class:`RestReturn` are the frame-by-frame detectors of a user
  behaviour's onset and end (constant memory), which restart the PaHMM's window scorers.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.features.skeleton import MOTION_ANGLES, N_ANGLES

__all__ = ["MotionOnset", "RestReturn", "away_from_rest", "cooperative_flags", "fill_nan",
           "segment_by_rest"]


def fill_nan(x: np.ndarray) -> np.ndarray:
    """Linear interpolation over NaN rows per column (edges held)."""
    x = np.array(x, dtype=float)
    t = np.arange(len(x))
    for d in range(x.shape[1]):
        ok = np.isfinite(x[:, d])
        if ok.all():
            continue
        if not ok.any():
            x[:, d] = 0.0
            continue
        x[:, d] = np.interp(t, t[ok], x[ok, d])
    return x


def away_from_rest(angles, rate_hz: float = 30.0, rest_tol: float = 0.25,
                   smooth_frames: int = 7, rest_pose_s: float = 0.5,
                   vote: bool = True) -> np.ndarray:
    """``(T,)`` bool: one teacher's arm pose is away from its rest pose (see
    :func:`segment_by_rest` for the rest pose, the smoothing and ``rest_tol``).

    With ``vote`` the per-frame flag is also smoothed by a centred majority vote over
    ``smooth_frames`` frames.
    """
    x = np.asarray(angles, dtype=float)
    n0 = max(1, int(round(rest_pose_s * rate_hz)))
    k = max(1, int(smooth_frames)) | 1
    xf = fill_nan(x[:, list(MOTION_ANGLES)] if x.shape[1] == N_ANGLES else x)
    if k > 1:
        pad = np.pad(xf, ((k // 2, k // 2), (0, 0)), mode="edge")
        xf = np.stack([np.convolve(pad[:, d], np.ones(k) / k, mode="valid")
                       for d in range(xf.shape[1])], axis=1)
    rest = np.median(xf[:n0], axis=0)
    away = np.linalg.norm(xf - rest, axis=1) > rest_tol
    if vote and k > 1:
        pad = np.pad(away.astype(float), k // 2, mode="edge")
        away = np.convolve(pad, np.ones(k) / k, mode="valid") > 0.5
    return away


def segment_by_rest(user_angles, partner_angles, rate_hz: float = 30.0,
                    rest_tol: float = 0.25, min_duration_s: float = 1.0,
                    smooth_frames: int = 7, rest_pose_s: float = 0.5):
    """Cut a demonstration into behaviours at the moments both teachers are back at rest.

    A teacher is at rest at frame ``t`` when the Euclidean norm of its arm angles
    (:data:`MOTION_ANGLES`: flexion, abduction, elbow) minus its rest pose is below
    ``rest_tol`` (rad); the rest pose is the median over the first ``rest_pose_s`` seconds
    (the demonstration starts at rest). NaN frames are interpolated, the angles are smoothed
    by a centred moving average over ``smooth_frames`` frames and the per-frame rest flag by
    a centred majority vote over the same window, so tracker noise does not split segments.
    A behaviour is a maximal run of frames where at least one teacher is not at rest; runs
    shorter than ``min_duration_s`` are rejected as unintentional movements.

    Args:
        user_angles, partner_angles: ``(T, 8)`` arm angles (:func:`arm_angles`).
        rate_hz: Frame rate.
        rest_tol: Rest tolerance (rad).
        min_duration_s: Shortest accepted behaviour (the paper: 1 s).
        smooth_frames: Majority-vote window (odd, >= 1).
        rest_pose_s: Length of the initial rest used as rest pose.

    Returns:
        ``(segments, rejected)``: lists of ``(start, stop)`` frame slices (stop exclusive).

    Raises:
        ValueError: bad shapes, or no segment reaches ``min_duration_s`` (the message lists
            the rejected lengths).
    """
    u = np.asarray(user_angles, dtype=float)
    p = np.asarray(partner_angles, dtype=float)
    if u.ndim != 2 or u.shape != p.shape:
        raise ValueError(f"user_angles and partner_angles must be (T, D) of the same shape, "
                         f"got {u.shape} and {p.shape}")
    moving = away_from_rest(u, rate_hz, rest_tol, smooth_frames, rest_pose_s, vote=False) | \
        away_from_rest(p, rate_hz, rest_tol, smooth_frames, rest_pose_s, vote=False)
    k = max(1, int(smooth_frames)) | 1
    if k > 1:
        pad = np.pad(moving.astype(float), k // 2, mode="edge")
        moving = np.convolve(pad, np.ones(k) / k, mode="valid") > 0.5
    edges = np.diff(np.concatenate([[0], moving.astype(int), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    min_len = int(np.ceil(min_duration_s * rate_hz))
    segs = [(int(a), int(b)) for a, b in zip(starts, stops, strict=True) if b - a >= min_len]
    rejected = [(int(a), int(b)) for a, b in zip(starts, stops, strict=True) if b - a < min_len]
    if not segs:
        raise ValueError(
            f"no behaviour of at least {min_duration_s} s in the demonstration: movement runs "
            f"of {[(b - a) / rate_hz for a, b in rejected]} s were all rejected")
    return segs, rejected


def cooperative_flags(user_angles, alpha: float = 0.015, lag: int = 10) -> np.ndarray:
    """Eq. (4): ``c_t = 1`` when the user's joint angles change by more than ``alpha``.

    The change is the Euclidean norm of ``o_t - o_{t-lag}`` divided by ``lag`` (rad per
    frame), over the angles of :data:`MOTION_ANGLES` after a causal moving average of
    ``lag`` frames: eq. (4) leaves the time step and ``alpha`` free so that sensor noise and
    small unintentional movements stay below the threshold. At 30 Hz the defaults flag a
    user whose arm angles move faster than about 0.45 rad/s (tracker noise of ~0.08 rad per
    angle gives ~0.01 rad/frame). NaN frames are interpolated first.

    Returns:
        ``(T,)`` array of 0/1 (the first ``lag`` frames compare with frame 0).
    """
    u = np.asarray(user_angles, dtype=float)
    u = fill_nan(u[:, list(MOTION_ANGLES)] if u.shape[1] == N_ANGLES else u)
    lag = max(1, int(lag))
    pad = np.concatenate([np.repeat(u[:1], lag - 1, axis=0), u])
    u = np.stack([np.convolve(pad[:, d], np.ones(lag) / lag, mode="valid")
                  for d in range(u.shape[1])], axis=1)
    prev = np.concatenate([np.repeat(u[:1], lag, axis=0), u[:-lag]])[:len(u)]
    return (np.linalg.norm(u - prev, axis=1) / lag > alpha).astype(int)



_MOTION_IDX = np.array(MOTION_ANGLES)


class _HeldMotionAngles:
    """The :data:`MOTION_ANGLES` of a frame, NaN entries repeating the last good ones
    (``None`` until a first good frame) -- the input of the online arm detectors."""

    @staticmethod
    def _rest_pose(rest_angles) -> np.ndarray:
        """The :data:`MOTION_ANGLES` of an ``(8,)`` rest pose (validated)."""
        r = np.asarray(rest_angles, dtype=float)
        if r.shape != (N_ANGLES,) or not np.all(np.isfinite(r)):
            raise ValueError(f"rest_angles must be {N_ANGLES} finite angles, got {r!r}")
        return r[_MOTION_IDX]

    def _reset_held(self) -> None:
        self._last = None

    def _held(self, angles) -> np.ndarray | None:
        a = np.asarray(angles, dtype=float)[_MOTION_IDX]
        if not np.all(np.isfinite(a)):
            if self._last is None:
                return None
            a = np.where(np.isfinite(a), a, self._last)
        self._last = a
        return a


class MotionOnset(_HeldMotionAngles):
    """Onset of a user behaviour: eq. (4)'s flag switching on after a rest, frame by frame.

    The flag compares the mean of the last ``lag`` frames of the arm angles
    (:data:`MOTION_ANGLES`) with the mean of the ``lag`` frames before (rad per frame, see
    :func:`cooperative_flags`); an onset is the first moving frame after at least
    ``min_rest`` frames without motion. NaN frames repeat the last good angles. Constant
    memory (``2 lag`` frames).

    With ``rest_angles`` a still frame counts only when the pose is also at rest (the
    mean of the last ``lag`` frames within ``rest_tol`` of ``rest_angles``, the
    segmentation's test): a user who holds the arm out while the partner reaches for the
    bag has paused inside a behaviour, and restarting the scorers there would throw away
    the behaviour's beginning (without the pose test an onset fired more than 0.5 s into
    the motion in 11 of 15 takes and 10 of 15 gives at seed 0, after it in none; the
    restarted object window then held only *between*).
    """

    def __init__(self, alpha: float = 0.015, lag: int = 10, min_rest: int = 15,
                 rest_angles=None, rest_tol: float = 0.25):
        self.alpha, self.lag, self.min_rest = float(alpha), int(lag), int(min_rest)
        self.rest = None if rest_angles is None else self._rest_pose(rest_angles)
        self.rest_tol = float(rest_tol)
        self.reset()

    def reset(self) -> None:
        self._buf = np.full((2 * self.lag, len(MOTION_ANGLES)), np.nan)
        self._n = 0
        self._rest = 0
        self._reset_held()

    def step(self, angles) -> bool:
        a = self._held(angles)
        if a is None:
            return False
        self._buf = np.roll(self._buf, -1, axis=0)
        self._buf[-1] = a
        self._n += 1
        if self._n < 2 * self.lag:
            return False
        recent = self._buf[self.lag:].mean(0)
        speed = np.linalg.norm(recent - self._buf[:self.lag].mean(0)) / self.lag
        moving = speed > self.alpha
        onset = moving and self._rest >= self.min_rest
        still = not moving and (self.rest is None or
                                np.linalg.norm(recent - self.rest) <= self.rest_tol)
        self._rest = self._rest + 1 if still else 0
        return bool(onset)


class RestReturn(_HeldMotionAngles):
    """End of a user behaviour, frame by frame: the arm pose back at rest and held there.

    The same test as the segmentation (:func:`away_from_rest`: Euclidean norm of the
    :data:`MOTION_ANGLES` minus the rest pose within ``rest_tol``, on angles smoothed over
    ``smooth_frames`` frames -- here a causal moving average), held for ``min_rest`` frames;
    fires once per return (re-armed when the pose leaves rest). The rest pose is the
    learned one (the rest hypothesis' mean). NaN frames repeat the last good angles.

    Args:
        rest_angles: ``(8,)`` rest pose (:func:`arm_angles` order).
        rest_tol: Rest tolerance (rad).
        min_rest: Frames at rest before the behaviour counts as over.
        smooth_frames: Moving-average length.
    """

    def __init__(self, rest_angles, rest_tol: float = 0.25, min_rest: int = 15,
                 smooth_frames: int = 7):
        self.rest = self._rest_pose(rest_angles)
        self.rest_tol, self.min_rest = float(rest_tol), int(min_rest)
        self.smooth_frames = max(1, int(smooth_frames))
        self.reset()

    def reset(self) -> None:
        self._buf = np.full((self.smooth_frames, len(MOTION_ANGLES)), np.nan)
        self._n = 0
        self._at_rest = 0
        self._fired = False
        self._reset_held()

    def step(self, angles) -> bool:
        a = self._held(angles)
        if a is None:
            return False
        self._buf[self._n % self.smooth_frames] = a
        self._n += 1
        if self._n < self.smooth_frames:
            return False
        if np.linalg.norm(self._buf.mean(axis=0) - self.rest) <= self.rest_tol:
            self._at_rest += 1
        else:
            self._at_rest, self._fired = 0, False
        if self._at_rest >= self.min_rest and not self._fired:
            self._fired = True
            return True
        return False


