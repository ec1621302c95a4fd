"""Parallel HMMs (PaHMM) for recognising cooperative behaviours from one demonstration.

The learning and recognition parts of the baggage-handling study, in numpy/hmmlearn:

* **Features.** :func:`arm_angles` turns tracked joint positions (torso centroid, shoulders,
  elbows, wrists) into the per-arm shoulder orientation (flexion, abduction, rotation) and
  elbow angle; :class:`UserFeatureExtractor` appends their angular velocities, giving the
  16-D observation ``o_t^HRI``. :func:`object_state` discretises the bag position into
  ``{no object, with user, with partner, between}`` from its distances to both torsos.
* **Segmentation.** :func:`segment_by_rest` cuts a demonstration where both teachers are
  back at rest and rejects segments shorter than 1 s; :func:`cooperative_flags` is eq. (4).
* **Models.** One left-right Gaussian HMM per behaviour over ``o^HRI`` (N = 20, eqs. (1)-(3),
  Baum-Welch with hmmlearn), the per-state robot responses ``r_n = (theta_n, k_n, c_n)``, and
  one left-right categorical HMM per behaviour over the object state.
* **Recognition.** :class:`WindowScorer` gives, per tick and per behaviour, the exact
  log-likelihood of the last ``F`` observations (and the Viterbi end state) with constant
  work per tick; :func:`decide` is the decision layer, eq. (5), optionally with a modelled
  rest hypothesis (:func:`fit_rest_model`, :func:`decide_with_rest`); :class:`PaHMM` and
  :class:`SingleLayerHMM` (the HRIHMM and HOHMM baselines: joint features alone, or joint
  features and the one-hot object state in one Gaussian HMM) put them together, with
  ``reset()`` / ``step()`` for a control loop and ``save()`` / ``load()`` as .npz + JSON.

Nothing here imports pydrake.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.learning.hmm import fit_gaussian_hmm, left_right_transmat
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

__all__ = [
    "BEHAVIOURS",
    "OBJECT_STATES",
    "POINTS",
    "N_OBJECT_STATES",
    "OBJECT_INPUTS",
    "Demonstration",
    "MotionOnset",
    "OnlineState",
    "RestReturn",
    "RestScorer",
    "PaHMM",
    "Recognition",
    "SingleLayerHMM",
    "UserFeatureExtractor",
    "WindowScorer",
    "arm_angles",
    "away_from_rest",
    "cooperative_flags",
    "decide",
    "decide_with_rest",
    "diag_gaussian_log_emissions",
    "fit_left_right_categorical",
    "fit_rest_model",
    "hohmm_features",
    "hohmm_object_features",
    "object_distances",
    "object_state",
    "object_states",
    "segment_by_rest",
    "single_layer_observations",
    "user_features",
]

#: Behaviours of the baggage task, in demonstration order.
BEHAVIOURS: tuple[str, ...] = ("take", "scan", "give", "wave")
#: Object states (observation symbols of the object model).
OBJECT_STATES: tuple[str, ...] = ("none", "user", "partner", "between")
N_OBJECT_STATES = len(OBJECT_STATES)
#: Tracked skeleton points, in the order of the ``(…, 7, 3)`` arrays used here.
POINTS: tuple[str, ...] = ("torso", "left_shoulder", "left_elbow", "left_wrist",
                           "right_shoulder", "right_elbow", "right_wrist")
N_ANGLES = 8  # per arm: shoulder flexion, abduction, rotation, elbow
N_FEATURES = 16  # angles and their angular velocities
#: Angles used to detect rest and motion: flexion, abduction and elbow of both arms (the
#: humeral rotation is undefined for a nearly straight elbow, so a tracker reports noise).
MOTION_ANGLES = (0, 1, 3, 4, 5, 7)


# ================================================================== features
def _torso_axes(skel: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation R_WT whose columns are the torso x (forward), y (left), z (up).

    The torso frame is built from the shoulder line (y, projected on the horizontal) and the
    world vertical, as a skeleton tracker's torso orientation would be.
    """
    y = skel[..., 1, :] - skel[..., 4, :]
    y = y.copy()
    y[..., 2] = 0.0
    y /= np.linalg.norm(y, axis=-1, keepdims=True)
    z = np.zeros_like(y)
    z[..., 2] = 1.0
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def arm_angles(skeleton) -> np.ndarray:
    """Shoulder orientation and elbow angle of both arms from tracked joint positions.

    With ``u`` the upper arm (shoulder to elbow) and ``f`` the forearm (elbow to wrist),
    expressed in the torso frame (x forward, y left, z up, see :func:`_torso_axes`), and
    ``s = +1`` for the left arm, ``-1`` for the right:

    * flexion ``phi = atan2(u_x, -u_z)`` (0 hanging, pi/2 raised forward),
    * abduction ``psi = asin(s u_y / |u|)`` (raised sideways),
    * rotation ``rho = atan2(-s f'_y, f'_x)`` of the forearm ``f' = R_a^T f`` in the upper-arm
      frame ``R_a = R_y(-phi) R_x(s psi)`` (0 when the bent forearm points forward),
    * elbow ``e = arccos(u.f / |u||f|)`` (0 straight).

    This is the inverse of the human model's shoulder (flex, abd, rot) and elbow joints, so
    for noise-free points it returns the joint angles (rotation is ill-defined for a straight
    elbow, as it is for a real tracker).

    Args:
        skeleton: ``(7, 3)`` or ``(T, 7, 3)`` points in :data:`POINTS` order (NaN allowed).

    Returns:
        ``(8,)`` or ``(T, 8)``: ``[phi, psi, rho, e]`` of the left arm, then of the right arm.
        A frame with NaN points gives NaN for the affected arm.
    """
    skel = np.asarray(skeleton, dtype=float)
    single = skel.ndim == 2
    if single:
        skel = skel[None]
    if skel.ndim != 3 or skel.shape[1:] != (7, 3):
        raise ValueError(f"skeleton must have shape (7, 3) or (T, 7, 3), got {skel.shape}")
    with np.errstate(invalid="ignore", divide="ignore"):
        R = _torso_axes(skel)
        out = np.empty((skel.shape[0], N_ANGLES))
        for a, (s, i) in enumerate(((1.0, 1), (-1.0, 4))):
            u = np.einsum("tji,tj->ti", R, skel[:, i + 1] - skel[:, i])
            f = np.einsum("tji,tj->ti", R, skel[:, i + 2] - skel[:, i + 1])
            nu = np.linalg.norm(u, axis=-1)
            nf = np.linalg.norm(f, axis=-1)
            phi = np.arctan2(u[:, 0], -u[:, 2])
            psi = np.arcsin(np.clip(s * u[:, 1] / nu, -1.0, 1.0))
            # f' = R_x(s psi)^T R_y(-phi)^T f
            c, sn = np.cos(phi), np.sin(phi)
            fx = c * f[:, 0] + sn * f[:, 2]
            fz = -sn * f[:, 0] + c * f[:, 2]
            ca, sa = np.cos(s * psi), np.sin(s * psi)
            fy = ca * f[:, 1] + sa * fz
            rho = np.arctan2(-s * fy, fx)
            e = np.arccos(np.clip(np.sum(u * f, axis=-1) / (nu * nf), -1.0, 1.0))
            out[:, 4 * a:4 * a + 4] = np.stack([phi, psi, rho, e], axis=-1)
            bad = ~np.isfinite(out[:, 4 * a:4 * a + 4]).all(axis=1)
            out[bad, 4 * a:4 * a + 4] = np.nan
    return out[0] if single else out


class UserFeatureExtractor:
    """The 16-D observation ``o_t^HRI`` frame by frame: 8 arm angles and their velocities.

    Velocities are the causal difference ``(theta_t - theta_{t-L}) / (L dt)`` over
    ``L = velocity_lag`` frames (a one-frame difference of tracker output is mostly noise).
    Rotation differences are wrapped to ``(-pi, pi]``. A frame with NaN angles outputs NaN
    for those angles and their velocities and is not stored, so after a dropout the velocity
    uses the last good frame (and the elapsed time) until ``L`` good frames are available.

    Args:
        rate_hz: Frame rate of the tracker.
        velocity_lag: ``L`` above (>= 1).
    """

    def __init__(self, rate_hz: float = 30.0, velocity_lag: int = 3):
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        if int(velocity_lag) < 1:
            raise ValueError(f"velocity_lag must be >= 1, got {velocity_lag!r}")
        self.rate_hz = float(rate_hz)
        self.velocity_lag = int(velocity_lag)
        self.reset()

    def reset(self) -> None:
        self._hist = np.full((self.velocity_lag + 1, N_ANGLES), np.nan)
        self._age = np.full((self.velocity_lag + 1, N_ANGLES), np.inf)

    def step(self, angles) -> np.ndarray:
        """One frame: ``(8,)`` angles (NaN allowed) -> ``(16,)`` features (NaN where unknown)."""
        th = np.asarray(angles, dtype=float)
        if th.shape != (N_ANGLES,):
            raise ValueError(f"angles must have shape ({N_ANGLES},), got {th.shape}")
        self._age += 1.0
        ok = np.isfinite(th)
        # Oldest stored sample per dimension that is at most L frames old, else the oldest.
        ref = np.full(N_ANGLES, np.nan)
        dt = np.full(N_ANGLES, np.nan)
        for d in np.flatnonzero(ok):
            col_age = self._age[:, d]
            valid = np.isfinite(self._hist[:, d])
            if not valid.any():
                continue
            cand = np.where(valid & (col_age <= self.velocity_lag), col_age, -np.inf)
            k = int(np.argmax(cand)) if np.isfinite(cand.max()) else \
                int(np.argmin(np.where(valid, col_age, np.inf)))
            ref[d] = self._hist[k, d]
            dt[d] = col_age[k] / self.rate_hz
        diff = th - ref
        diff[2::4] = (diff[2::4] + np.pi) % (2 * np.pi) - np.pi
        vel = diff / dt
        vel[~ok] = np.nan
        # First frame after reset: velocity 0.
        vel[ok & ~np.isfinite(ref)] = 0.0
        self._hist = np.roll(self._hist, 1, axis=0)
        self._age = np.roll(self._age, 1, axis=0)
        self._hist[0] = np.where(ok, th, self._hist[0])
        self._age[0] = np.where(ok, 0.0, self._age[0])
        self._hist[0, ~ok] = np.nan
        return np.concatenate([th, vel])


def user_features(angles, rate_hz: float = 30.0, velocity_lag: int = 3) -> np.ndarray:
    """:class:`UserFeatureExtractor` over a ``(T, 8)`` angle sequence -> ``(T, 16)``."""
    ang = np.asarray(angles, dtype=float)
    if ang.ndim != 2 or ang.shape[1] != N_ANGLES:
        raise ValueError(f"angles must have shape (T, {N_ANGLES}), got {ang.shape}")
    ex = UserFeatureExtractor(rate_hz, velocity_lag)
    return np.stack([ex.step(a) for a in ang]) if len(ang) else np.empty((0, N_FEATURES))


def object_state(p_object, p_user_torso, p_partner_torso, near_fraction: float = 0.35) -> int:
    """Discretise the object position into :data:`OBJECT_STATES` (index).

    With ``d_u``, ``d_p`` the Euclidean distances of the object centre to the user's and the
    partner's torso centroids, measured in the floor plane (x, y: a bag hangs well below the
    hand that holds it, so its height says little about who holds it), and
    ``q = d_u / (d_u + d_p)``: *with user* if
    ``q < near_fraction``, *with partner* if ``q > 1 - near_fraction``, otherwise *between*.
    The ratio makes the states independent of how far apart the two stand. A missing
    detection (NaN object position) is *no object* (which :class:`PaHMM` by default treats
    as an unobserved frame, see its ``observe_none``).

    Returns:
        0 (none), 1 (user), 2 (partner) or 3 (between).
    """
    po = np.asarray(p_object, dtype=float)
    if po.shape != (3,):
        raise ValueError(f"p_object must have shape (3,), got {po.shape}")
    if not np.all(np.isfinite(po)):
        return 0
    du, dp = object_distances(po, p_user_torso, p_partner_torso)
    if not np.isfinite(du) or not np.isfinite(dp) or du + dp <= 0:
        return 0
    q = du / (du + dp)
    if q < near_fraction:
        return 1
    if q > 1.0 - near_fraction:
        return 2
    return 3


def object_distances(p_object, p_user_torso, p_partner_torso) -> tuple[float, float]:
    """Floor-plane distances of the object to the user's and the partner's torso centroids."""
    po = np.asarray(p_object, dtype=float)
    du = float(np.linalg.norm(po[:2] - np.asarray(p_user_torso, dtype=float)[:2]))
    dp = float(np.linalg.norm(po[:2] - np.asarray(p_partner_torso, dtype=float)[:2]))
    return du, dp


def object_states(P_object, P_user_torso, P_partner_torso, near_fraction: float = 0.35):
    """:func:`object_state` for ``(T, 3)`` arrays -> ``(T,)`` ints."""
    po = np.asarray(P_object, dtype=float)
    pu = np.broadcast_to(np.asarray(P_user_torso, dtype=float), po.shape)
    pp = np.broadcast_to(np.asarray(P_partner_torso, dtype=float), po.shape)
    return np.array([object_state(a, b, c, near_fraction)
                     for a, b, c in zip(po, pu, pp, strict=True)], dtype=int)


# ============================================================== segmentation
def _fill_nan(x: np.ndarray) -> np.ndarray:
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
    xf = _fill_nan(x[:, list(MOTION_ANGLES)] if x.shape[1] == N_ANGLES else x)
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
    u = _fill_nan(u[:, list(MOTION_ANGLES)] if u.shape[1] == N_ANGLES else u)
    lag = max(1, int(lag))
    pad = np.concatenate([np.repeat(u[:1], lag - 1, axis=0), u])
    u = np.stack([np.convolve(pad[:, d], np.ones(lag) / lag, mode="valid")
                  for d in range(u.shape[1])], axis=1)
    prev = np.concatenate([np.repeat(u[:1], lag, axis=0), u[:-lag]])[:len(u)]
    return (np.linalg.norm(u - prev, axis=1) / lag > alpha).astype(int)


# ============================================================ window scoring
def diag_gaussian_log_emissions(x, means, variances) -> np.ndarray:
    """``log b_j(x)`` of diagonal Gaussians, NaN dimensions marginalised out.

    Args:
        x: ``(D,)`` observation (NaN = missing dimension).
        means, variances: ``(..., N, D)``.

    Returns:
        ``(..., N)``; all zeros when every dimension is missing (callers treat that frame as
        a dropout instead).
    """
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    if ok.all():
        z = (x - means) ** 2 / variances
        return -0.5 * (z.sum(-1) + np.log(2 * np.pi * variances).sum(-1))
    m, v = means[..., ok], variances[..., ok]
    z = (x[ok] - m) ** 2 / v
    return -0.5 * (z.sum(-1) + np.log(2 * np.pi * v).sum(-1))


_TINY = 5e-324
_LOG_TINY = -745.0


class WindowScorer:
    """Per-tick window log-likelihoods of ``M`` HMMs with constant work per tick.

    Two definitions of "the likelihood of the last ``F`` observations" (eq. (5)):

    * ``anchored=True`` (default): the observations are filtered from the onset of the
      behaviour (the last :meth:`reset`) with the models' own start distribution (a
      left-right model starts in its first state), and the window score is the predictive
      log-likelihood of the last ``F`` frames given everything before them,
      ``log P(o_{t-F+1..t} | o_{1..t-F}, lambda) = sum_{s=t-F+1..t} log c_s`` -- the last
      ``F`` normalisers of one forward pass, kept in a ring buffer. It equals
      ``score(o_1..t) - score(o_1..t-F)`` of hmmlearn. The state order of a left-right
      model is thereby enforced over the whole behaviour, while the score weighs only the
      recent frames. With ``viterbi=True`` the max-product recursion runs from the onset
      too, so the reported state is the last state of the Viterbi path of ``o_1..t``.
    * ``anchored=False``: the window alone, ``log P(o_{t-F+1..t} | lambda)`` with start
      distribution ``startprobs`` (pass uniform ones: a window can begin at any phase). ``F``
      normalised forward filters, started at the last ``F`` ticks, advance together (one
      batched ``(M, F, N) @ (M, N, N)`` product per tick); the one started ``F - 1`` ticks ago
      has seen exactly the window and equals hmmlearn's ``score`` of the window. The Viterbi
      state is then the last state of the window's Viterbi path (hmmlearn's ``decode``).

    Each emission is evaluated once per tick by the caller. Left-right chains with single
    steps (eq. (3)) use an O(N) max-product. Dropouts (``log_b=None``): every filter is
    propagated through ``A`` without an observation (the frame is marginalised out) and adds
    nothing to the score or to the count of observed frames.

    Args:
        startprobs: ``(M, N)`` start distributions.
        transmats: ``(M, N, N)`` row-stochastic.
        window: ``F`` (>= 1).
        viterbi: Also run the max-product recursion.
        anchored: See above.
    """

    def __init__(self, startprobs, transmats, window: int, viterbi: bool = False,
                 anchored: bool = True):
        sp = np.asarray(startprobs, dtype=float)
        tm = np.asarray(transmats, dtype=float)
        if sp.ndim != 2 or tm.shape != sp.shape + (sp.shape[1],):
            raise ValueError(f"startprobs (M, N) and transmats (M, N, N) expected, got "
                             f"{sp.shape} and {tm.shape}")
        if int(window) < 1:
            raise ValueError(f"window must be >= 1, got {window!r}")
        if not (np.allclose(sp.sum(-1), 1) and np.allclose(tm.sum(-1), 1)) or \
                (sp < 0).any() or (tm < 0).any():
            raise ValueError("startprobs and transmats must be stochastic")
        self.startprobs, self.transmats = sp, tm
        self.n_models, self.n_states = sp.shape
        self.window = int(window)
        self.viterbi = bool(viterbi)
        self.anchored = bool(anchored)
        self._n_slots = 1 if self.anchored else self.window
        # Finite stand-ins for log(0) keep max-product free of inf - inf.
        self._log_start = np.log(np.maximum(sp, _TINY))
        self._log_trans = np.log(np.maximum(tm, _TINY))
        n = self.n_states
        band = np.triu(np.ones((n, n), dtype=bool)) & ~np.triu(np.ones((n, n), dtype=bool), 2)
        self._banded = bool(np.all(tm[:, ~band] == 0.0))
        if self._banded:
            self._log_diag = np.diagonal(self._log_trans, axis1=1, axis2=2)[:, None, :].copy()
            self._log_sup = np.diagonal(self._log_trans, offset=1,
                                        axis1=1, axis2=2)[:, None, :].copy()
        self.reset()

    def reset(self) -> None:
        """Forget everything (the next observation is the onset)."""
        M, K = self.n_models, self._n_slots
        # Slots not yet started hold the start distribution (never read before a restart).
        self._alpha = np.repeat(self.startprobs[:, None, :], K, axis=1)
        self._logdelta = np.repeat(self._log_start[:, None, :], K, axis=1)
        if self.anchored:
            self._ring = np.zeros((M, self.window))
            self._ring_obs = np.zeros(self.window, dtype=int)
        else:
            self._ll = np.zeros((M, K))
            self._nobs = np.zeros(K, dtype=int)
        self._t = 0

    @property
    def n_steps(self) -> int:
        return self._t

    def tail(self, k: int) -> tuple[np.ndarray, int]:
        """``(log-likelihood (M,), n_observed)`` of the last ``k <= F`` frames only: the sum
        of their normalisers, i.e. ``log P(o_{t-k+1..t} | o_{1..t-k}, lambda)`` (anchored
        scoring only; frames before the last :meth:`reset` count as nothing)."""
        if not self.anchored:
            raise ValueError("tail scores need anchored scoring")
        if not 1 <= int(k) <= self.window:
            raise ValueError(f"tail length must be in [1, {self.window}], got {k!r}")
        idx = (self._t - 1 - np.arange(int(k))) % self.window
        return self._ring[:, idx].sum(axis=1), int(self._ring_obs[idx].sum())

    def _max_product(self) -> np.ndarray:
        ld = self._logdelta
        if self._banded:
            d = ld + self._log_diag
            np.maximum(d[:, :, 1:], ld[:, :, :-1] + self._log_sup, out=d[:, :, 1:])
            return d
        return np.max(ld[:, :, :, None] + self._log_trans[:, None], axis=2)

    def step(self, log_b) -> tuple[np.ndarray, int, np.ndarray | None]:
        """Absorb one tick.

        Args:
            log_b: ``(M, N)`` log-emissions of the new observation, or ``None`` (dropout).

        Returns:
            ``(window_ll (M,), n_observed, viterbi_state (M,) or None)``.
        """
        if log_b is not None:
            lb = np.asarray(log_b, dtype=float)
            if lb.shape != (self.n_models, self.n_states):
                raise ValueError(f"log_b must have shape ({self.n_models}, {self.n_states}), "
                                 f"got {lb.shape}")
            if not np.all(np.isfinite(lb)):
                raise ValueError("log_b must be finite; pass None for a dropout")
        first = self._t == 0
        slot = 0 if self.anchored else self._t % self.window
        pred = np.matmul(self._alpha, self.transmats)  # (M, K, N)
        if self.viterbi:
            d = self._max_product()
        if first or not self.anchored:
            pred[:, slot] = self.startprobs
            if self.viterbi:
                d[:, slot] = self._log_start
        if not self.anchored:
            self._ll[:, slot] = 0.0
            self._nobs[slot] = 0
        if log_b is None:
            self._alpha = pred
            logc = np.zeros((self.n_models, self._n_slots))
            if self.viterbi:
                self._logdelta = d - d.max(-1, keepdims=True)
        else:
            # log(0) -> -744 instead of -inf: exp() of it is exactly 0 after the shift.
            w = np.log(np.maximum(pred, _TINY))
            w += lb[:, None, :]
            m = w.max(-1, keepdims=True)
            w -= m
            np.exp(w, out=w)
            c = w.sum(-1, keepdims=True)
            self._alpha = w / c
            logc = (np.log(c) + m)[..., 0]
            if self.viterbi:
                d = d + lb[:, None, :]
                self._logdelta = d - d.max(-1, keepdims=True)
        obs = int(log_b is not None)
        if self.anchored:
            k = self._t % self.window
            self._ring[:, k] = logc[:, 0]
            self._ring_obs[k] = obs
            self._t += 1
            state = np.argmax(self._logdelta[:, 0], axis=-1) if self.viterbi else None
            return self._ring.sum(axis=1), int(self._ring_obs.sum()), state
        self._ll += logc
        self._nobs += obs
        self._t += 1
        ws = (max(0, self._t - self.window)) % self.window  # slot started F - 1 ticks ago
        state = np.argmax(self._logdelta[:, ws], axis=-1) if self.viterbi else None
        return self._ll[:, ws].copy(), int(self._nobs[ws]), state


class RestScorer:
    """Window log-likelihood of a one-state model (the rest hypothesis): the sum of the
    last ``F`` frames' log-emissions, from a ring buffer.

    A one-state chain has no memory, so this is exactly what :class:`WindowScorer` returns
    for it in both modes (anchored: the last ``F`` normalisers; sliding: the window alone);
    dropouts (``None``) add nothing and are not counted.
    """

    def __init__(self, window: int):
        if int(window) < 1:
            raise ValueError(f"window must be >= 1, got {window!r}")
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self._ring = np.zeros(self.window)
        self._obs = np.zeros(self.window, dtype=bool)
        self._t = 0

    def step(self, log_b) -> tuple[float, int]:
        """Absorb one frame (scalar log-emission or ``None``) -> ``(window_ll, n_observed)``."""
        k = self._t % self.window
        self._ring[k] = 0.0 if log_b is None else float(np.asarray(log_b).reshape(()))
        self._obs[k] = log_b is not None
        self._t += 1
        return float(self._ring.sum()), int(self._obs.sum())

    def tail(self, k: int) -> tuple[float, int]:
        """``(log-likelihood, n_observed)`` of the last ``k <= F`` frames only."""
        if not 1 <= int(k) <= self.window:
            raise ValueError(f"tail length must be in [1, {self.window}], got {k!r}")
        idx = (self._t - 1 - np.arange(int(k))) % self.window
        return float(self._ring[idx].sum()), int(self._obs[idx].sum())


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


def _one_model(ll) -> float:
    """A rest scorer's log-likelihood as a float (a :class:`RestScorer` returns one, the
    sticky model's one-model :class:`WindowScorer` a ``(1,)`` array)."""
    return float(np.asarray(ll).reshape(-1)[0])


@dataclass
class OnlineState:
    """What a running :class:`PaHMM` remembers (kept in a Drake system's abstract state).

    Attributes:
        hri, obj: Window scorers of the two model banks.
        onset: Motion-onset detector restarting the scorers at each new user behaviour
            (``None``: never restart).
        recent: The last frames ``(features, object symbol)`` replayed after an onset (the
            detector fires ``lag`` frames after the motion began).
        rest_hri, rest_obj: Window scorers of the rest model's two layers (``None``: no
            rest model).
        settle: Detector of the user's return to rest, which restarts every scorer so
            that a finished behaviour is not carried into the rest that follows
            (``None``: never).
    """

    hri: WindowScorer
    obj: WindowScorer
    onset: MotionOnset | None = None
    recent: list = field(default_factory=list)
    rest_hri: RestScorer | None = None
    rest_obj: RestScorer | WindowScorer | None = None
    settle: RestReturn | None = None

    def restart(self) -> None:
        """Restart every window scorer (the next observation is an onset)."""
        for sc in (self.hri, self.obj, self.rest_hri, self.rest_obj):
            if sc is not None:
                sc.reset()


# ============================================================ decision layer
def _posterior(ll: np.ndarray, n_scalars: float, candidates: np.ndarray) -> np.ndarray:
    s = np.full(ll.shape, -np.inf)
    s[candidates] = ll[candidates] / max(n_scalars, 1.0)
    s -= s[candidates].max()
    p = np.exp(s)
    return p / p.sum()


def decide(ll_hri, n_hri: int, ll_obj, n_obj: int, gamma: float, *, candidates=None,
           min_observed: int = 5, none_threshold: float = 0.5, dim_hri: int = N_FEATURES,
           dim_obj: int = 1, null: int | None = None):
    """Decision layer, eq. (5): ``m* = argmax_m P(O^HRI | l_m^HRI) + gamma P(O^OBJ | l_m^OBJ)``.

    Normalisation (the two likelihoods live on incomparable scales -- a density over 16
    continuous dimensions per frame and a probability of one symbol per frame -- and a
    window likelihood of a single-shot model is so peaked that any posterior computed from it
    is 0 or 1, which would make the weighted sum a plain vote of the HRI model): each
    model's window log-likelihood is divided by the number of scalars it observed in the
    window, ``n * D`` (frames times the model's observation dimension: 16 for the HRI model,
    1 for the object model), i.e. the geometric-mean likelihood per observed number, and
    normalised over the candidate behaviours, ``P_m = softmax_m(log P(O | l_m) / (n D))``.
    Eq. (5) is then applied to these posteriors and divided by the total weight, giving a
    confidence ``S_m = (P_m^HRI + gamma P_m^OBJ) / (1 + gamma)`` in [0, 1] with the same
    argmax. ``gamma = 0`` is exactly the HRI-only classifier (the argmax of the window
    likelihood).

    A model with fewer than ``min_observed`` frames in its window (dropouts, occlusion)
    abstains: its term and its weight are dropped, so the decision degrades to the other
    model. The output is *none* (``-1``) when both abstain or ``max_m S_m < none_threshold``.

    **Rest hypothesis** (``null``: index of a modelled "user at rest" entry in the
    likelihood vectors, itself a candidate): eq. (5) runs over the behaviours *and* rest --
    each layer's per-scalar posterior is soft-maxed over both, with the same ``gamma`` --
    and the decision is the argmax of ``S``; *none* when rest wins or both layers abstain.
    With rest modelled, "the user is doing none of the behaviours" is a hypothesis with its
    own likelihood instead of a fixed confidence bar, so ``none_threshold`` is not applied:
    the bar was the stand-in for exactly that hypothesis, and keeping it as well would
    reject a behaviour that beats rest whenever two similar behaviours share its evidence
    (the two hand-overs split the HRI posterior about evenly).

    Args:
        ll_hri, ll_obj: ``(M,)`` window log-likelihoods (``ll_obj`` may be ``None``).
        n_hri, n_obj: Frames observed in each window.
        gamma: Object-model weight (>= 0).
        candidates: Boolean ``(M,)`` mask of behaviours that may be recognised (default all).
        min_observed: Frames a model needs before it votes.
        none_threshold: Smallest confidence for a decision.
        dim_hri, dim_obj: Observation dimensions ``D`` of the two models.
        null: Index of the rest hypothesis (see above), or ``None``.

    Returns:
        ``(behaviour index or -1, confidence (M,))`` (zeros for non-candidates).
    """
    if gamma < 0:
        raise ValueError(f"gamma must be >= 0, got {gamma!r}")
    ll_hri = np.asarray(ll_hri, dtype=float)
    M = ll_hri.shape[0]
    cand = np.ones(M, dtype=bool) if candidates is None else np.asarray(candidates, bool)
    score = np.zeros(M)
    weight = 0.0
    if n_hri >= min_observed:
        score += _posterior(ll_hri, n_hri * dim_hri, cand)
        weight += 1.0
    if ll_obj is not None and gamma > 0 and n_obj >= min_observed:
        score += gamma * _posterior(np.asarray(ll_obj, dtype=float), n_obj * dim_obj, cand)
        weight += gamma
    if weight == 0.0:
        return -1, score
    score /= weight
    best = int(np.argmax(score))
    if null is not None:
        return (-1 if best == int(null) else best), score
    return (best if score[best] >= none_threshold else -1), score


def decide_with_rest(ll_hri, n_hri, ll_obj, n_obj, gamma, ll_rest_hri, ll_rest_obj, *,
                     candidates, **kw):
    """:func:`decide` with the rest hypothesis appended to the behaviours (``null = M``).

    ``ll_rest_hri`` / ``ll_rest_obj`` are the rest model's window log-likelihoods (scalars;
    the object one may be ``None`` with ``ll_obj``). Returns ``(behaviour or -1,
    confidence (M,), rest confidence)``.
    """
    ll_h = np.append(np.asarray(ll_hri, dtype=float), ll_rest_hri)
    ll_o = None if ll_obj is None else np.append(np.asarray(ll_obj, dtype=float),
                                                 ll_rest_obj)
    cand = np.append(np.asarray(candidates, dtype=bool), True)
    m, score = decide(ll_h, n_hri, ll_o, n_obj, gamma, candidates=cand,
                      null=len(ll_h) - 1, **kw)
    return m, score[:-1], float(score[-1])


def decide_two_stage(full, tail, gamma, *, candidates, min_observed: int = 5, **kw):
    """Rest detected on the recent frames, the behaviour identified on the whole window.

    ``full`` and ``tail`` are ``(ll_hri, n_hri, ll_obj, n_obj, ll_rest_hri, ll_rest_obj)``
    as for :func:`decide_with_rest`: the window of ``F`` frames and its last ``F_r`` frames.

    1. Detection: :func:`decide_with_rest` on ``tail``. If rest wins, the answer is *none*.
    2. Identification: otherwise eq. (5) (:func:`decide`) over the behaviours on ``full``,
       and the argmax is the answer (no ``none_threshold``: the rest test has been made).

    Why two windows: eq. (5) averages the evidence over its window, which is what tells
    two behaviours apart (a hand-over's direction shows only over a second or more), but
    when the user starts to move the window still holds the rest frames before it, and
    rest keeps winning for several frames after the evidence of every new frame has
    flipped (measured: the per-frame rest log-density falls below the behaviour's at the
    first moving frame, the window's rest posterior about 5 frames later); when the user
    stops, the window holds the finished motion and a behaviour keeps winning. Whether the
    user is acting is a question about the last few frames, and the body is the evidence
    of it: if the HRI layer abstains on the tail (fewer than ``min_observed`` observed
    frames: a dropout, occlusion), the one-stage decision on ``full`` is returned instead
    (the object layer alone cannot tell a resting user from a behaviour's start, where
    the bag also lies still).

    Returns:
        ``(behaviour or -1, confidence (M,), rest confidence of the deciding stage)``.
    """
    kw["min_observed"] = min_observed
    if tail[1] < min_observed:  # no body evidence on the last frames
        return decide_with_rest(*full[:4], gamma, *full[4:], candidates=candidates, **kw)
    m1, conf1, rest1 = decide_with_rest(*tail[:4], gamma, *tail[4:], candidates=candidates,
                                        **kw)
    if m1 < 0:  # rest won on the recent frames (the HRI layer voted, so no abstention)
        return -1, conf1, rest1
    m, conf = decide(*full[:4], gamma, candidates=candidates, **{**kw, "none_threshold": 0.0})
    return m, conf, rest1


@dataclass
class Recognition:
    """One tick of a recogniser.

    Attributes:
        behaviour: Index of the recognised behaviour, ``-1`` for none.
        confidence: ``(M,)`` decision-layer confidences (see :func:`decide`).
        state: Viterbi state of the recognised behaviour's HRI model (``-1`` for none).
        theta: Response joint angles of that state (NaN for none).
        k: Response wrist translation (NaN for none).
        c: Response cooperative flag in [0, 1] (NaN for none).
        rest: Confidence of the rest hypothesis (NaN without a rest model).
    """

    behaviour: int
    confidence: np.ndarray
    state: int = -1
    theta: np.ndarray = field(default_factory=lambda: np.full(N_ANGLES, np.nan))
    k: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    c: float = float("nan")
    rest: float = float("nan")


# ================================================================== learning
@dataclass
class Demonstration:
    """One tracked two-teacher demonstration.

    Attributes:
        user_skeleton: ``(T, 7, 3)`` tracked user points (:data:`POINTS`, NaN for lost).
        partner_skeleton: ``(T, 7, 3)`` tracked interaction-partner points.
        object_position: ``(T, 3)`` detected object centre (NaN for a miss).
        rate_hz: Frame rate.
        labels: Optional behaviour names in demonstration order (default :data:`BEHAVIOURS`).
    """

    user_skeleton: np.ndarray
    partner_skeleton: np.ndarray
    object_position: np.ndarray
    rate_hz: float = 30.0
    labels: tuple[str, ...] = BEHAVIOURS


#: Emission floor of the object-layer models (mixed with the uniform distribution).
OBJECT_EMISSION_FLOOR = 0.05
#: Rest models of the object layer (:class:`PaHMM`'s ``rest_object``).
REST_OBJECT_MODELS = ("sticky", "histogram")


def sticky_rest_object_model(places, emission_floor: float = OBJECT_EMISSION_FLOOR):
    """The object layer's rest model: the bag stays where it lies while the user rests.

    One state per object symbol (a resting place: with the user, with the partner, ...),
    start distribution ``places`` (where the bag was seen at rest), identity transitions
    (the bag does not move while nobody acts), and state ``k`` emitting symbol ``k`` with
    the behaviours' floor (``(1 - floor) I + floor / K``): a detector flicker is an
    emission error, not a move. The window likelihood is therefore a mixture over resting
    places of per-frame independent detections, and a rest window in which the bag keeps
    its place scores about as well as the first state of any behaviour that starts with
    the bag there. That is what the object layer knows at rest: nothing about whether the
    user is about to act. The one-state histogram model (``rest_object="histogram"``)
    instead scores each frame with the share of that place among all resting places, so
    it loses to such a behaviour by ``log(1 / share)`` per frame.

    Returns:
        ``(startprob (1, K), transmat (1, K, K), log_emission (K, 1, K))`` -- the last
        indexed by symbol: ``log_emission[s]`` is the ``(1, K)`` row the window scorer
        takes for an observed ``s``.
    """
    pi = np.asarray(places, dtype=float).reshape(-1)
    if len(pi) < 1 or np.any(pi < 0) or not np.isclose(pi.sum(), 1.0):
        raise ValueError(f"places must be a probability vector, got {places!r}")
    K = len(pi)
    B = (1.0 - emission_floor) * np.eye(K) + emission_floor / K
    return pi[None], np.eye(K)[None], np.log(B).T[:, None, :].copy()


def fit_left_right_categorical(symbols, n_states: int, n_symbols: int,
                               emission_floor: float = OBJECT_EMISSION_FLOOR, n_iter: int = 50,
                               random_state: int = 0, duration_prior: float = 0.0):
    """Left-right categorical HMM of one symbol sequence (hmmlearn ``CategoricalHMM``).

    Initialisation mirrors the Gaussian left-right one: state ``j`` gets the symbol
    histogram of the ``j``-th of ``n_states`` equal time segments (plus one pseudo-count per
    symbol), ``startprob = [1, 0, ...]`` and a left-right transition matrix whose
    self-transition matches the segment length. Baum-Welch (``init_params=""``,
    ``params="te"``) keeps the zeros of the transition matrix. Emissions are then mixed with
    the uniform distribution, ``B <- (1 - floor) B + floor / n_symbols``: a single
    demonstration never shows every detector error, and a zero emission would make one
    missed detection veto a behaviour.

    **Duration prior** (``duration_prior = kappa > 0``): a single left-right pass visits
    each state once, so maximum likelihood gives state ``j`` the self-transition
    ``(d_j - 1) / d_j`` of its one observed dwell ``d_j`` -- zero for a state that the
    demonstration crossed in one frame, which then cannot absorb a second frame of its
    symbol. The prior is a Dirichlet on each row's allowed entries with ``kappa``
    pseudo-visits of the mean dwell ``dbar = len(symbols) / n_states`` (the initialisation's
    own duration): pseudo-counts ``kappa (dbar - 1)`` on the self-transition and ``kappa``
    on the step, so the MAP estimate is ``(d_j - 1 + kappa (dbar - 1)) / (d_j + kappa
    dbar)``. A state of mean dwell keeps its ML value; ``kappa = 1`` pulls every other dwell
    half-way to the mean in expected-count terms. The last state is absorbing either way.

    Returns:
        ``(startprob (P,), transmat (P, P), emissionprob (P, n_symbols))``.
    """
    from hmmlearn.hmm import CategoricalHMM

    x = np.asarray(symbols, dtype=int).reshape(-1)
    n = int(n_states)
    if len(x) < n:
        raise ValueError(f"need at least n_states={n} symbols, got {len(x)}")
    if x.min() < 0 or x.max() >= n_symbols:
        raise ValueError(f"symbols must lie in [0, {n_symbols}), got {x.min()}..{x.max()}")
    labels = (np.arange(len(x)) * n) // len(x)
    emis = np.ones((n, n_symbols))
    for j in range(n):
        emis[j] += np.bincount(x[labels == j], minlength=n_symbols)
    emis /= emis.sum(1, keepdims=True)
    p_stay = float(np.clip(1.0 - n / len(x), 0.5, 0.999))
    start = np.zeros(n)
    start[0] = 1.0
    kappa = float(duration_prior)
    if not np.isfinite(kappa) or kappa < 0:
        raise ValueError(f"duration_prior must be finite and >= 0, got {duration_prior!r}")
    d_bar = len(x) / n
    prior = np.ones((n, n))  # Dirichlet 1 = no pseudo-count (and the zeros stay zero)
    idx = np.arange(n - 1)
    prior[idx, idx] += kappa * (d_bar - 1.0)
    prior[idx, idx + 1] += kappa
    model = CategoricalHMM(n_components=n, n_features=n_symbols, init_params="", params="te",
                           n_iter=n_iter, random_state=random_state, transmat_prior=prior)
    model.startprob_ = start
    model.transmat_ = left_right_transmat(n, p_stay)
    model.emissionprob_ = emis
    with threadpool_limits(1), warnings.catch_warnings(), _QuietHmmlearn():
        warnings.simplefilter("ignore", RuntimeWarning)
        model.fit(x[:, None])
    trans = model.transmat_ / model.transmat_.sum(1, keepdims=True)
    b = model.emissionprob_ / model.emissionprob_.sum(1, keepdims=True)
    b = (1.0 - emission_floor) * b + emission_floor / n_symbols
    return start, trans, b


def fit_rest_model(z_rest, symbols=None, tied_variance=None, min_covar: float = 0.05,
                   observe_none: bool = False, emission_floor: float = OBJECT_EMISSION_FLOOR,
                   groups=None):
    """The rest (null) hypothesis from the demonstration's frames where the user is at rest.

    Rest is one stationary pose (arms down, angular velocities ~0), so each layer's rest
    model has a single state (its window likelihood is the product of the frames' emission
    probabilities):

    * Gaussian layer: ``N(mean, variance)`` over the standardised features ``z_rest``, with
      ``mean`` the mean of the rest frames (missing values ignored) and ``variance`` the
      behaviours' tied variance when given (the same metric: comparing rest with a behaviour
      is comparing distances to the demonstrated means), else the rest frames' own variance,
      floored at ``min_covar``.
    * ``groups`` (single-layer models whose vector also holds the object input): the
      object state of each rest frame. At rest the bag is wherever the last behaviour left
      it -- with the user at one rest, with the partner at another -- so the object columns
      of the rest frames are multi-modal, and one Gaussian at their mean with the tied
      variance (at the floor for one-hot columns) explains none of them: the one-state rest
      model of HOHMM gave its own rest frames 26-63 nats per frame less than a behaviour
      state, so it never won. With ``groups`` the rest state's emission is a mixture with
      one component per observed group value (``observe_none`` as for the symbols): mean of
      that group's frames, the same variance, weight the group's share of the grouped
      frames -- the Gaussian counterpart of the object layer's histogram below. ``mean``
      is then ``(K, D)`` and the weights are returned as a fourth value.
    * Object layer: the histogram of the object symbols seen at rest (missed detections
      left out unless ``observe_none``, as for the behaviours), one pseudo-count per symbol,
      mixed with the uniform distribution like :func:`fit_left_right_categorical`: where
      the bag lies while the user rests. :class:`PaHMM` uses it as the start distribution
      of :func:`sticky_rest_object_model` (default) or as a one-state emission.

    Returns:
        ``(mean (D,), variance (D,), object emission (N_OBJECT_STATES,) or None)``, or with
        ``groups`` ``(mean (K, D), variance (D,), object emission or None, weights (K,))``.
    """
    z = np.asarray(z_rest, dtype=float)
    if z.ndim != 2 or len(z) == 0 or not np.isfinite(z).any(axis=1).any():
        raise ValueError("the rest model needs at least one observed rest frame")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(z, axis=0)
        own = np.nanmean((z - mean) ** 2, axis=0)
    mean = np.where(np.isfinite(mean), mean, 0.0)
    weights = None
    if groups is not None:
        g = np.asarray(groups, dtype=int).reshape(-1)
        if g.shape != (len(z),):
            raise ValueError(f"groups must have one entry per rest frame ({len(z)}), got "
                             f"{g.shape}")
        values = [v for v in np.unique(g[g >= (0 if observe_none else 1)])
                  if np.isfinite(z[g == v]).any()]
        if values:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                comp = np.stack([np.nanmean(z[g == v], axis=0) for v in values])
            mean = np.where(np.isfinite(comp), comp, mean)  # a column unseen in a group
            counts = np.array([np.sum(g == v) for v in values], dtype=float)
            weights = counts / counts.sum()
        else:
            mean, weights = mean[None], np.ones(1)
    if tied_variance is not None:
        var = np.maximum(np.asarray(tied_variance, dtype=float), min_covar)
    else:
        var = np.maximum(np.where(np.isfinite(own), own, 1.0), min_covar)
    emis = None
    if symbols is not None:
        x = np.asarray(symbols, dtype=int).reshape(-1)
        x = x[x >= (0 if observe_none else 1)]
        emis = np.ones(N_OBJECT_STATES) + np.bincount(x, minlength=N_OBJECT_STATES)
        emis /= emis.sum()
        emis = (1.0 - emission_floor) * emis + emission_floor / N_OBJECT_STATES
    if weights is not None:
        return mean, var, emis, weights
    return mean, var, emis


def _standardiser(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = np.isfinite(X).all(axis=1)
    mu = X[ok].mean(axis=0)
    sd = X[ok].std(axis=0)
    return mu, np.where(sd > 1e-9, sd, 1.0)


class _QuietHmmlearn:
    """Silences hmmlearn's convergence log messages (one short sequence rarely converges
    monotonically to 1e-4 and the fit is still fine)."""

    def __enter__(self):
        self._logger = logging.getLogger("hmmlearn")
        self._level = self._logger.level
        self._logger.setLevel(logging.ERROR)

    def __exit__(self, *exc):
        self._logger.setLevel(self._level)


def _fit_gaussian_lr(segments: list[np.ndarray], n_states: int, min_covar: float, seed: int,
                     tied_variance: bool = True):
    """Left-right diagonal Gaussian HMMs, one per (standardised) segment.

    Frames with missing values (tracker dropouts, NaN) are linearly interpolated before
    Baum-Welch (hmmlearn cannot marginalise missing frames). Both cheap alternatives distort
    a single short segment: interpolation trains the states covering a dropout on noise-free
    ramps (narrower variances), while dropping those frames makes the states look shorter
    (faster transitions). Dropping them was measured (seed 1, whose give segment has 16 %
    dropout frames, with per-state variances and every tick of the behaviour scored):
    HRIHMM give 14 % -> 1 % and PaHMM (gamma = 0.4) 80.6 % -> 71.1 %, so interpolation is
    kept.

    Variances (``tied_variance=True``, default): one diagonal variance shared by every state
    of every behaviour, the maximum-likelihood tied variance given the Viterbi alignment of
    the demonstration, ``sigma_d^2 = mean over all frames of (z_td - mu_{q_t, d})^2``
    (floored at ``min_covar``). With one demonstration a state's own variance comes from
    ~5 frames, so its relative sampling error is about sqrt(2 / 4) = 70 %, and one
    behaviour's states can come out systematically narrower than another's by chance
    (seed 0: 48 % of the *give* variances at the floor vs 21 % for *take*). For a new
    performer, who lies outside both single-shot models, the broader model then wins
    whichever trajectory is closer: with per-state variances the HRI model called 92 % of
    the *give* frames *take* (seed 0), although the two hand-overs have nearly the same arm
    motion. With a shared metric, comparing behaviours is comparing the distances of the
    observed features to the demonstrated state means. ``tied_variance=False`` keeps the
    per-state EM variances (floored).

    Returns:
        ``(startprobs, transmats, means, variances, paths)`` stacked over segments, with
        ``paths`` the demonstration's Viterbi state sequences.
    """
    sp, tm, mu, var, paths, zs = [], [], [], [], [], []
    for i, z_raw in enumerate(segments):
        z = _fill_nan(np.asarray(z_raw, dtype=float))
        with warnings.catch_warnings(), _QuietHmmlearn():
            warnings.simplefilter("ignore")
            model = fit_gaussian_hmm(z, n_states=n_states, topology="left-right",
                                     covariance_type="diag", min_covar=min_covar,
                                     random_state=seed + i, n_iter=30)
        with threadpool_limits(1):
            paths.append(model.predict(z))
        sp.append(model.startprob_)
        tm.append(model.transmat_)
        mu.append(model.means_)
        zs.append(z)
        # hmmlearn uses min_covar only to initialise; the floor is applied here, after EM.
        var.append(np.maximum(np.diagonal(model.covars_, axis1=1, axis2=2), min_covar))
    var = np.stack(var)
    if tied_variance:
        resid = np.concatenate([z - m[p] for z, m, p in zip(zs, mu, paths, strict=True)])
        var[:] = np.maximum(np.mean(resid ** 2, axis=0), min_covar)
    return np.stack(sp), np.stack(tm), np.stack(mu), var, paths


def _per_state_mean(values: np.ndarray, path: np.ndarray, n_states: int) -> np.ndarray:
    """Mean of ``values`` over the frames of each state; empty states take the nearest one."""
    out = np.full((n_states,) + values.shape[1:], np.nan)
    for j in range(n_states):
        sel = path == j
        if sel.any():
            out[j] = np.nanmean(values[sel], axis=0)
    filled = np.flatnonzero(np.isfinite(out.reshape(n_states, -1)).all(axis=1))
    for j in range(n_states):
        if j not in filled:
            out[j] = out[filled[np.argmin(np.abs(filled - j))]]
    return out


def _torso_frame_vector(skel_t: np.ndarray, v: np.ndarray) -> np.ndarray:
    R = _torso_axes(skel_t[None])[0]
    return R.T @ v


_Bank = TypeVar("_Bank", bound="_HMMBank")


class _HMMBank:
    """Shared parts of the recognisers: a bank of window-scored diagonal Gaussian HMMs.

    A subclass is built as ``cls(names, *arrays, **settings)``: ``_ARRAYS`` names its
    positional array arguments and ``_SETTINGS`` its keyword settings, both in order and
    stored as attributes of the same name; ``CLASS`` is the model-file class name.
    """

    CLASS: str
    _ARRAYS: tuple[str, ...]
    _SETTINGS: tuple[str, ...]
    #: Keyword array arguments that may be ``None`` (the rest hypothesis, see
    #: :meth:`_init_rest`); saved only when present.
    _OPTIONAL_ARRAYS: tuple[str, ...] = ()

    def with_settings(self: _Bank, **kw) -> _Bank:
        """A copy with some of the keyword settings (``_SETTINGS``) replaced.

        PaHMM: ``gamma``, ``window``, ``min_observed``, ``none_threshold``, ``anchored``,
        ``observe_none``, ``use_rest``, ``reset_at_rest``, ``rest_tol``, ``rest_object``,
        ``rest_window``; SingleLayerHMM: ``window``, ``label``, ``min_observed``,
        ``none_threshold``, ``anchored``, ``object_input``, ``observe_none``, ``use_rest``,
        ``rest_window``.
        """
        args = self._settings()
        args.update({a: getattr(self, a) for a in self._OPTIONAL_ARRAYS})
        args.update(kw)
        return type(self)(self.names, *(getattr(self, a) for a in self._ARRAYS), **args)

    #: Settings added after model files were first written, with the value that keeps an
    #: older file (which lacks them) deciding as it did when it was measured.
    _LEGACY_SETTINGS: dict = {}

    def _settings(self) -> dict:
        """The keyword settings as given (``rest_window=None`` stays ``None``, so that the
        default keeps following ``min_observed`` and ``anchored``)."""
        args = {s: getattr(self, s) for s in self._SETTINGS}
        if "rest_window" in args:
            args["rest_window"] = self._rest_window_arg
        return args

    # ---------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """Write the model to ``path`` (.npz arrays + JSON header)."""
        arrays = {a: getattr(self, a) for a in self._ARRAYS}
        arrays.update({a: getattr(self, a) for a in self._OPTIONAL_ARRAYS
                       if getattr(self, a) is not None})
        params = {"names": list(self.names), **self._settings()}
        return save_arrays(path, self.CLASS, arrays, params)

    @classmethod
    def load(cls: type[_Bank], path: str | Path) -> _Bank:
        """Read a file written by :meth:`save` (raises ``ModelFileError`` on bad files).

        A setting the file lacks takes its ``_LEGACY_SETTINGS`` value if it has one (the
        rule the file's model was written under), else the constructor default."""
        arrays, params = load_arrays(path, cls.CLASS)
        settings = {**cls._LEGACY_SETTINGS, **{s: params[s] for s in cls._SETTINGS
                                                if s in params}}
        try:
            return cls(params["names"], *(arrays[a] for a in cls._ARRAYS), **settings,
                       **{a: arrays[a] for a in cls._OPTIONAL_ARRAYS if a in arrays})
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"{path}: invalid {cls.CLASS} contents ({exc})") from exc

    def _init_gaussian(self, startprobs, transmats, means, variances, feature_mean,
                       feature_std, window):
        self.startprobs = np.asarray(startprobs, dtype=float)
        self.transmats = np.asarray(transmats, dtype=float)
        self.means = np.asarray(means, dtype=float)
        self.variances = np.asarray(variances, dtype=float)
        self.feature_mean = np.asarray(feature_mean, dtype=float)
        self.feature_std = np.asarray(feature_std, dtype=float)
        M, N, D = self.means.shape
        if self.variances.shape != (M, N, D) or self.transmats.shape != (M, N, N):
            raise ValueError("inconsistent Gaussian HMM arrays")
        if self.feature_mean.shape != (D,) or self.feature_std.shape != (D,):
            raise ValueError(f"feature_mean/feature_std must have shape ({D},)")
        self.window = int(window)
        self._window_start = np.full((M, N), 1.0 / N)  # for anchored=False

    def _init_rest(self, rest_mean, rest_variance, use_rest: bool,
                   rest_weights=None) -> None:
        """The rest (null) hypothesis of the Gaussian layer, in standardised units
        (``None``: no rest model): one state with emission ``N(rest_mean, rest_variance)``,
        or, with ``rest_mean`` of shape ``(K, D)`` and ``rest_weights`` ``(K,)``, the mixture
        ``sum_k w_k N(rest_mean[k], rest_variance)`` (see :func:`fit_rest_model`'s
        ``groups``)."""
        if (rest_mean is None) != (rest_variance is None):
            raise ValueError("rest_mean and rest_variance must be given together")
        D = self.means.shape[2]
        self.rest_mean = None if rest_mean is None else np.asarray(rest_mean, dtype=float)
        self.rest_variance = None if rest_variance is None else \
            np.asarray(rest_variance, dtype=float)
        self.rest_weights = None if rest_weights is None else \
            np.asarray(rest_weights, dtype=float)
        if self.rest_mean is not None:
            mixture = self.rest_mean.ndim == 2
            if self.rest_mean.shape[-1:] != (D,) or self.rest_mean.ndim not in (1, 2) or \
                    self.rest_variance.shape != (D,):
                raise ValueError(f"rest_mean must have shape ({D},) or (K, {D}) and "
                                 f"rest_variance ({D},)")
            if mixture != (self.rest_weights is not None) or (mixture and (
                    self.rest_weights.shape != self.rest_mean.shape[:1] or
                    np.any(self.rest_weights <= 0) or
                    not np.isclose(self.rest_weights.sum(), 1.0))):
                raise ValueError("a (K, D) rest_mean needs positive rest_weights (K,) summing "
                                 "to 1, and a (D,) rest_mean none")
            if mixture:
                self._rest_log_w = np.log(self.rest_weights)
        elif self.rest_weights is not None:
            raise ValueError("rest_weights given without rest_mean")
        self.use_rest = bool(use_rest)

    @property
    def has_rest(self) -> bool:
        """The rest hypothesis is modelled and used (see :func:`decide`'s ``null``)."""
        return self.use_rest and self.rest_mean is not None

    def _rest_scorer(self) -> RestScorer:
        return RestScorer(self.window)

    def _init_rest_window(self, rest_window: int | None) -> None:
        """``rest_window`` (``F_r``, see :func:`decide_two_stage`): ``None`` gives
        ``min_observed`` frames -- the fewest a model votes on -- with anchored scoring and
        0 (one window) without; 0 is the one-stage decision of :func:`decide_with_rest`."""
        self._rest_window_arg = rest_window
        if rest_window is None:
            rest_window = min(self.min_observed, self.window) if self.anchored else 0
        self.rest_window = int(rest_window)
        if not 0 <= self.rest_window <= self.window or (self.rest_window and
                                                         not self.anchored):
            raise ValueError(f"rest_window must be in [0, window={self.window}] (0: one "
                             f"window) and needs anchored scoring, got {rest_window!r}")

    def rest_log_b(self, x) -> np.ndarray | None:
        """``(1, 1)`` log-density of one raw observation under the rest model (``None``
        if it is all missing or there is no rest model)."""
        x = np.asarray(x, dtype=float)
        if self.rest_mean is None or not np.isfinite(x).any():
            return None
        z = (x - self.feature_mean) / self.feature_std
        if self.rest_weights is None:
            return diag_gaussian_log_emissions(z, self.rest_mean[None, None],
                                               self.rest_variance[None, None])
        lc = diag_gaussian_log_emissions(z, self.rest_mean, self.rest_variance[None])
        lc += self._rest_log_w
        top = lc.max()
        return np.array([[top + np.log(np.exp(lc - top).sum())]])

    def gaussian_log_b(self, x) -> np.ndarray | None:
        """``(M, N)`` log-emissions of one raw observation, ``None`` if it is all missing."""
        x = np.asarray(x, dtype=float)
        if x.shape != self.feature_mean.shape:
            raise ValueError(f"observation must have shape {self.feature_mean.shape}, got "
                             f"{x.shape}")
        if not np.isfinite(x).any():
            return None
        z = (x - self.feature_mean) / self.feature_std
        return diag_gaussian_log_emissions(z, self.means, self.variances)


class PaHMM(_HMMBank):
    """Parallel HMM recogniser: HRI and object models per behaviour, eq. (5) on top.

    Learned from one demonstration with :meth:`fit`. Per behaviour ``m``:

    * HRI model ``lambda_m^HRI``: left-right diagonal Gaussian HMM (N states, eqs. (1)-(3))
      over the user's 16-D features, standardised with the demonstration's mean and
      standard deviation. Diagonal covariances: one segment gives ~5 frames per state, too
      few for a 16-D full covariance. The variances are tied: one diagonal variance for all
      states of all behaviours (``tied_variance``, see :func:`_fit_gaussian_lr` for why a
      single demonstration cannot give per-state variances that compare fairly across
      behaviours), floored at ``min_covar`` (standardised units).
    * responses ``r_n = (theta_n, k_n, c_n)`` per state: mean partner arm angles, mean
      partner-minus-user wrist translation (active wrists: the ones that moved most in the
      segment; expressed in the user's torso frame so it can be projected at the user's
      current wrist), and the fraction of frames with ``c_t = 1`` (eq. (4)), over the frames
      the Viterbi path of the demonstration assigns to state ``n``.
    * object model ``lambda_m^OBJ``: left-right categorical HMM with ``P`` states over the
      object state (:func:`fit_left_right_categorical`).
    * behaviour type: cooperative when the *user* is away from its rest pose
      (:func:`away_from_rest`, the segmentation's own rest test) on at least
      ``min_coop_fraction`` of the segment; only cooperative behaviours are candidates of the
      decision layer (a non-cooperative behaviour is started by the robot, not recognised
      from the user). The per-frame flag ``c_t`` of eq. (4) is *not* used for this
      decision: with the simulated tracker's noise (elbow angles of a nearly straight arm
      jitter by ~0.15 rad per frame, and dropouts are bridged by interpolation) its
      frame-to-frame statistic has a median of ~0.011 rad/frame at rest, so ``c_t`` fires on
      6-26 % of the frames of the scan segment while the user stands still (true skeleton:
      0 %), which at 0.26 made scan "cooperative" and a recognition candidate (seed 1).
      ``c_t`` still gives the per-state responses ``c_n``.

    * rest hypothesis (``rest_mean``, ``rest_variance``, ``rest_obj_emission``; used unless
      ``use_rest=False``): "the user is at rest", learned in both layers from the
      demonstration's frames where the user is at rest by :func:`away_from_rest`
      (:func:`fit_rest_model`: one Gaussian state with the behaviours' tied variance; in
      the object layer, with ``rest_object="sticky"`` (default), the bag staying where it
      lies, :func:`sticky_rest_object_model`, whose start distribution is
      ``rest_obj_emission``, the resting places' shares; with ``"histogram"`` one state
      emitting those shares). The paper's recogniser has no such model; a robot in the
      loop needs to know that the user is doing nothing, and with rest modelled the
      decision layer names the behaviour that beats rest instead of applying a fixed
      confidence bar (see :func:`decide`). *None* is then "rest wins" (or no frames to
      judge). With ``rest_window = F_r > 0`` (default: ``min_observed`` frames) rest is
      judged on the last ``F_r`` frames and the behaviour on the whole window
      (:func:`decide_two_stage`); ``rest_window=0`` is the one-stage
      :func:`decide_with_rest`.
    * *no object* (symbol 0): with ``observe_none=False`` (default) it is treated as a
      missing object observation, in training (left out of the segment's sequence) and
      online (the object filter is propagated without an observation). The bag is present
      throughout this task, so the state only ever comes from a missed detection, and a
      single demonstration turns the random timing of its misses into a fake signature: at
      seed 0 one miss burst during *wave* gave that model a state emitting "none" with
      p = 0.96 (floor-mixed), and *take* a state with p = 0.11, so every miss of a new trial
      pushed the object vote towards whichever model happened to see misses at that phase.
      As missing data the misses cost nothing; measured offline on 15 trials per seed this
      raised PaHMM by 2-4 points at every gamma. ``observe_none=True`` keeps the paper's
      literal 4-symbol observation (for tasks where the object can really be absent).

    Online: :meth:`step` takes the 16-D features (NaN allowed) and the object state
    (``-1`` = not observed) and returns a :class:`Recognition`; the work per tick does not
    depend on elapsed time (:class:`WindowScorer`).
    """

    CLASS = "PaHMM"

    def __init__(self, names, startprobs, transmats, means, variances, feature_mean,
                 feature_std, obj_startprobs, obj_transmats, obj_emissions, theta, k, c,
                 cooperative, *, gamma: float = 0.4, window: int = 30, min_observed: int = 5,
                 none_threshold: float = 0.5, anchored: bool = True,
                 observe_none: bool = False, use_rest: bool = True, rest_mean=None,
                 rest_variance=None, rest_obj_emission=None, reset_at_rest: bool = True,
                 rest_tol: float = 0.25, rest_object: str = "sticky",
                 rest_window: int | None = None):
        self.names = tuple(names)
        self.reset_at_rest = bool(reset_at_rest)
        self.rest_tol = float(rest_tol)
        self.anchored = bool(anchored)
        self.observe_none = bool(observe_none)
        self._init_gaussian(startprobs, transmats, means, variances, feature_mean,
                            feature_std, window)
        self._init_rest(rest_mean, rest_variance, use_rest)
        if (rest_obj_emission is None) != (rest_mean is None):
            raise ValueError("the rest model needs both layers (rest_obj_emission)")
        self.rest_obj_emission = None if rest_obj_emission is None else \
            np.asarray(rest_obj_emission, dtype=float)
        if self.rest_obj_emission is not None and \
                self.rest_obj_emission.shape != (N_OBJECT_STATES,):
            raise ValueError(f"rest_obj_emission must have shape ({N_OBJECT_STATES},)")
        if rest_object not in REST_OBJECT_MODELS:
            raise ValueError(f"rest_object must be one of {REST_OBJECT_MODELS}, got "
                             f"{rest_object!r}")
        self.rest_object = str(rest_object)
        self._rest_obj_log_b = None
        if self.rest_obj_emission is not None:
            if self.rest_object == "sticky":
                self._rest_sticky = sticky_rest_object_model(self.rest_obj_emission)
                self._rest_obj_log_b = self._rest_sticky[2]
            else:
                self._rest_obj_log_b = np.log(self.rest_obj_emission).reshape(-1, 1, 1)
        M, N, _ = self.means.shape
        if len(self.names) != M:
            raise ValueError(f"{len(self.names)} names for {M} behaviours")
        self.obj_startprobs = np.asarray(obj_startprobs, dtype=float)
        self.obj_transmats = np.asarray(obj_transmats, dtype=float)
        self.obj_emissions = np.asarray(obj_emissions, dtype=float)
        self.theta = np.asarray(theta, dtype=float)
        self.k = np.asarray(k, dtype=float)
        self.c = np.asarray(c, dtype=float)
        self.cooperative = np.asarray(cooperative, dtype=bool)
        if self.theta.shape[:2] != (M, N) or self.k.shape != (M, N, 3) or \
                self.c.shape != (M, N) or self.cooperative.shape != (M,):
            raise ValueError("response arrays must be (M, N, ...) and cooperative (M,)")
        if gamma < 0:
            raise ValueError(f"gamma must be >= 0, got {gamma!r}")
        self.gamma = float(gamma)
        self.min_observed = int(min_observed)
        self.none_threshold = float(none_threshold)
        self._init_rest_window(rest_window)
        P = self.obj_startprobs.shape[1]
        self._obj_window_start = np.full((M, P), 1.0 / P)
        self._log_obj_emis = np.log(self.obj_emissions)
        self.reset()

    # ----------------------------------------------------------------- info
    @property
    def n_behaviours(self) -> int:
        return self.means.shape[0]

    @property
    def n_states(self) -> int:
        return self.means.shape[1]

    @property
    def candidates(self) -> np.ndarray:
        return self.cooperative.copy()

    # -------------------------------------------------------------- learning
    @classmethod
    def fit(cls, demo: Demonstration, n_states: int = 20, n_object_states: int = 4, *,
            gamma: float = 0.4, window: int = 30, min_covar: float = 0.05,
            rest_tol: float = 0.25, min_duration_s: float = 1.0, alpha: float = 0.015,
            min_coop_fraction: float = 0.2, velocity_lag: int = 3,
            near_fraction: float = 0.35, observe_none: bool = False, seed: int = 0,
            tied_variance: bool = True, return_details: bool = False,
            rest_model: bool = True, object_duration_prior: float = 1.0):
        """Learn all models from one demonstration (segments in ``demo.labels`` order).

        With ``rest_model`` also the rest hypothesis (:func:`fit_rest_model`) from the
        frames where the user is at rest by the segmentation's own test
        (:func:`away_from_rest`). ``object_duration_prior`` is the object HMMs' duration
        prior kappa (:func:`fit_left_right_categorical`; 1 as in the scenario, 0 is maximum
        likelihood).

        Returns:
            The fitted :class:`PaHMM`, or ``(pahmm, details)`` with ``details`` holding the
            segments, the standardised features and object states per segment (used to fit
            the baselines on exactly the same data).

        Raises:
            ValueError: no segment of at least ``min_duration_s``, or a number of segments
                different from the number of labels.
        """
        us = np.asarray(demo.user_skeleton, dtype=float)
        ps = np.asarray(demo.partner_skeleton, dtype=float)
        po = np.asarray(demo.object_position, dtype=float)
        if us.ndim != 3 or us.shape[1:] != (7, 3) or ps.shape != us.shape or \
                po.shape != (us.shape[0], 3):
            raise ValueError(f"demonstration arrays must be (T, 7, 3), (T, 7, 3), (T, 3); got "
                             f"{us.shape}, {ps.shape}, {po.shape}")
        ua, pa = arm_angles(us), arm_angles(ps)
        segs, _ = segment_by_rest(ua, pa, demo.rate_hz, rest_tol, min_duration_s)
        if len(segs) != len(demo.labels):
            raise ValueError(f"found {len(segs)} behaviours {segs} in the demonstration, "
                             f"expected {len(demo.labels)} ({', '.join(demo.labels)})")
        feats = user_features(ua, demo.rate_hz, velocity_lag)
        mu, sd = _standardiser(feats)
        ctf = cooperative_flags(ua, alpha)
        user_away = away_from_rest(ua, demo.rate_hz, rest_tol)
        ut, pt = _fill_nan(us[:, 0]), _fill_nan(ps[:, 0])  # torso centroids, gaps bridged
        obj = np.array([object_state(po[t], ut[t], pt[t], near_fraction)
                        for t in range(len(po))])
        z_segs = [(feats[a:b] - mu) / sd for a, b in segs]  # NaN: see _fit_gaussian_lr
        sp, tm, means, var, paths = _fit_gaussian_lr(z_segs, n_states, min_covar, seed,
                                                     tied_variance)
        theta, kk, cc, coop = [], [], [], []
        osp, otm, oem = [], [], []
        for (a, b), path in zip(segs, paths, strict=True):
            theta.append(_per_state_mean(_fill_nan(pa[a:b]), path, n_states))
            # Active wrists: largest excursion of each teacher within the segment.
            u_w = _fill_nan(us[a:b, [3, 6]].reshape(b - a, 6)).reshape(b - a, 2, 3)
            p_w = _fill_nan(ps[a:b, [3, 6]].reshape(b - a, 6)).reshape(b - a, 2, 3)
            iu = int(np.argmax(np.ptp(u_w, axis=0).sum(-1)))
            ip = int(np.argmax(np.ptp(p_w, axis=0).sum(-1)))
            u_torso = _fill_nan(us[a:b, :, :].reshape(b - a, 21)).reshape(b - a, 7, 3)
            kv = np.stack([_torso_frame_vector(u_torso[t], p_w[t, ip] - u_w[t, iu])
                           for t in range(b - a)])
            kk.append(_per_state_mean(kv, path, n_states))
            cc.append(_per_state_mean(ctf[a:b].astype(float), path, n_states))
            coop.append(bool(user_away[a:b].mean() >= min_coop_fraction))
            o_seg = obj[a:b]
            if not observe_none and np.count_nonzero(o_seg) >= n_object_states:
                o_seg = o_seg[o_seg != 0]  # missed detections are not observations
            s0, t0, e0 = fit_left_right_categorical(o_seg, n_object_states, N_OBJECT_STATES,
                                                    random_state=seed,
                                                    duration_prior=object_duration_prior)
            osp.append(s0)
            otm.append(t0)
            oem.append(e0)
        rest = np.flatnonzero(~user_away)
        rest_kw = {}
        if rest_model:
            r_mean, r_var, r_obj = fit_rest_model(
                (feats[rest] - mu) / sd, obj[rest], var[0, 0] if tied_variance else None,
                min_covar, observe_none)
            rest_kw = {"rest_mean": r_mean, "rest_variance": r_var,
                       "rest_obj_emission": r_obj}
        model = cls(demo.labels, sp, tm, means, var, mu, sd, np.stack(osp), np.stack(otm),
                    np.stack(oem), np.stack(theta), np.stack(kk), np.stack(cc),
                    np.array(coop), gamma=gamma, window=window, observe_none=observe_none,
                    rest_tol=rest_tol, **rest_kw)
        if return_details:
            details = {"segments": segs, "rest_frames": rest,
                       "rest_features": feats[rest], "rest_object_states": obj[rest],
                       "rest_object_distances": np.array([
                           object_distances(po[t], ut[t], pt[t]) for t in rest]),
                       "features": [feats[a:b] for a, b in segs],
                       "object_states": [obj[a:b] for a, b in segs],
                       "object_distances": [np.array([
                           object_distances(po[t], ut[t], pt[t]) for t in range(a, b)])
                           for a, b in segs],
                       "cooperative_flags": ctf, "paths": paths}
            return model, details
        return model

    # --------------------------------------------------------------- online
    def new_state(self, restart_on_onset: bool = True) -> OnlineState:
        """Fresh online state (what a system stores).

        Args:
            restart_on_onset: Restart both scorers whenever a new user motion begins after
                a rest (:class:`MotionOnset`), as the robot "begins observing when the user
                makes a movement", and (with a rest model and ``reset_at_rest``) when the
                user is back at the learned rest pose (:class:`RestReturn`). Only
                meaningful with ``anchored`` scoring.
        """
        if self.anchored:
            sc = (WindowScorer(self.startprobs, self.transmats, self.window, viterbi=True),
                  WindowScorer(self.obj_startprobs, self.obj_transmats, self.window))
        else:
            sc = (WindowScorer(self._window_start, self.transmats, self.window, viterbi=True,
                               anchored=False),
                  WindowScorer(self._obj_window_start, self.obj_transmats, self.window,
                               anchored=False))
        onset = None
        if restart_on_onset and self.anchored:
            onset = MotionOnset(rest_angles=self.rest_angles, rest_tol=self.rest_tol) \
                if self.has_rest else MotionOnset()
        if self.has_rest:
            settle = RestReturn(self.rest_angles, self.rest_tol) if (
                onset is not None and self.reset_at_rest) else None
            rest_obj = self._rest_scorer() if self.rest_object == "histogram" else \
                WindowScorer(*self._rest_sticky[:2], self.window, anchored=self.anchored)
            return OnlineState(sc[0], sc[1], onset, rest_hri=self._rest_scorer(),
                               rest_obj=rest_obj, settle=settle)
        return OnlineState(sc[0], sc[1], onset)

    @property
    def rest_angles(self) -> np.ndarray:
        """``(8,)`` the learned rest pose (arm angles of the rest hypothesis' mean)."""
        if self.rest_mean is None:
            raise ValueError("this model has no rest hypothesis")
        return (self.rest_mean * self.feature_std + self.feature_mean)[:N_ANGLES]

    def reset(self) -> None:
        """Forget all observations (both windows restart; no onset restarts afterwards)."""
        self._online = self.new_state(restart_on_onset=False)
        self.last_ll = (np.zeros(self.n_behaviours), 0, np.zeros(self.n_behaviours), 0)

    def object_log_b(self, symbol: int) -> np.ndarray | None:
        s = int(symbol)
        if s < 0 or (s == 0 and not self.observe_none):
            return None
        if s >= N_OBJECT_STATES:
            raise ValueError(f"object state must be in [-1, {N_OBJECT_STATES}), got {symbol}")
        return self._log_obj_emis[:, :, s]

    def rest_object_log_b(self, symbol: int) -> np.ndarray | None:
        """Log-probabilities of an object symbol under the rest model's states -- ``(1, K)``
        for the sticky model, ``(1, 1)`` for the histogram -- or ``None`` when unobserved
        (as :meth:`object_log_b`) or without a rest model."""
        if self.rest_obj_emission is None or self.object_log_b(symbol) is None:
            return None
        return self._rest_obj_log_b[int(symbol)]

    def step(self, features, object_symbol: int, state=None) -> Recognition:
        """One tick: 16-D features (NaN allowed) and object state (``-1``: not observed).

        Args:
            features: ``(16,)`` user features.
            object_symbol: Object state index, ``-1`` when not observed.
            state: Optional :class:`OnlineState` from :meth:`new_state` to advance instead
                of the model's own (a Drake system keeps it in its context).
        """
        st = self._online if state is None else state
        x = np.asarray(features, dtype=float)
        if st.onset is not None:
            st.recent.append((x.copy(), int(object_symbol)))
            del st.recent[:-st.onset.lag]
            if st.onset.step(x[:N_ANGLES]):
                st.restart()
                for xr, sr in st.recent[:-1]:
                    self._absorb(st, xr, sr)
        if st.settle is not None and st.settle.step(x[:N_ANGLES]):
            st.restart()
        ll_h, n_h, states, ll_o, n_o, r_h, r_o = self._absorb(st, x, object_symbol)
        self.last_ll = (ll_h, n_h, ll_o, n_o)
        kw = {"candidates": self.cooperative, "min_observed": self.min_observed,
              "none_threshold": self.none_threshold, "dim_hri": self.means.shape[2]}
        if r_h is not None and self.rest_window:
            m, conf, rest = decide_two_stage((ll_h, n_h, ll_o, n_o, r_h, r_o), self._tails(st),
                                             self.gamma, **kw)
        elif r_h is not None:
            m, conf, rest = decide_with_rest(ll_h, n_h, ll_o, n_o, self.gamma, r_h, r_o, **kw)
        else:
            (m, conf), rest = decide(ll_h, n_h, ll_o, n_o, self.gamma, **kw), float("nan")
        if m < 0:
            return Recognition(-1, conf, rest=rest)
        n = int(states[m])
        return Recognition(m, conf, n, self.theta[m, n].copy(), self.k[m, n].copy(),
                           float(self.c[m, n]), rest)

    def _absorb(self, st: OnlineState, x, symbol):
        """Advance every scorer of ``st`` by one frame; the rest scores are ``None`` when
        ``st`` has no rest scorers."""
        ll_h, n_h, states = st.hri.step(self.gaussian_log_b(x))
        ll_o, n_o, _ = st.obj.step(self.object_log_b(symbol))
        r_h = r_o = None
        if st.rest_hri is not None:
            r_h = st.rest_hri.step(self.rest_log_b(x))[0]
            r_o = _one_model(st.rest_obj.step(self.rest_object_log_b(symbol))[0])
        return ll_h, n_h, states, ll_o, n_o, r_h, r_o

    def _tails(self, st: OnlineState) -> tuple:
        """The scores of the last ``rest_window`` frames (:func:`decide_two_stage`)."""
        k = self.rest_window
        (th, nh), (to, no) = st.hri.tail(k), st.obj.tail(k)
        return th, nh, to, no, st.rest_hri.tail(k)[0], _one_model(st.rest_obj.tail(k)[0])

    def window_scores(self, features, object_symbols) -> dict:
        """:meth:`reset`, then the per-tick window log-likelihoods over a recorded clip.

        Returns:
            dict with ``ll_hri (T, M)``, ``n_hri (T,)``, ``ll_obj (T, M)``, ``n_obj (T,)`` and
            ``state (T, M)`` -- enough to apply :func:`decide` for any ``gamma`` offline --
            and, with a rest model, ``ll_rest_hri (T,)`` and ``ll_rest_obj (T,)`` (for
            :func:`decide_with_rest`); with a rest model and ``rest_window`` also ``tail``,
            a list of the ``T`` ticks' tail scores (the ``tail`` of
            :func:`decide_two_stage`).
        """
        X = np.asarray(features, dtype=float)
        o = np.asarray(object_symbols, dtype=int)
        self.reset()
        keys = ("ll_hri", "n_hri", "state", "ll_obj", "n_obj", "ll_rest_hri", "ll_rest_obj")
        out = {k: [] for k in keys}
        rest = self._online.rest_hri is not None
        tails = []
        for x, s in zip(X, o, strict=True):
            for key, v in zip(keys, self._absorb(self._online, x, s), strict=True):
                out[key].append(v)
            if rest and self.rest_window:
                tails.append(self._tails(self._online))
        if not rest:
            del out["ll_rest_hri"], out["ll_rest_obj"]
        res = {k: np.array(v) for k, v in out.items()}
        if tails:
            res["tail"] = tails
        return res

    # with_settings / save / load: _HMMBank, driven by these constructor arguments.
    _ARRAYS = ("startprobs", "transmats", "means", "variances", "feature_mean", "feature_std",
               "obj_startprobs", "obj_transmats", "obj_emissions", "theta", "k", "c",
               "cooperative")
    _SETTINGS = ("gamma", "window", "min_observed", "none_threshold", "anchored",
                 "observe_none", "use_rest", "reset_at_rest", "rest_tol",
                 "rest_object", "rest_window")
    _LEGACY_SETTINGS = {"rest_object": "histogram", "rest_window": 0}
    _OPTIONAL_ARRAYS = ("rest_mean", "rest_variance", "rest_obj_emission")


class SingleLayerHMM(_HMMBank):
    """One left-right Gaussian HMM per behaviour over one feature vector (the baselines).

    What the vector holds is the setting ``object_input`` (built by :meth:`observations`):

    * ``"none"`` -- HRIHMM: the user's 16-D joint features only (:meth:`from_pahmm` reuses
      the PaHMM's HRI models, which is :func:`decide` with ``gamma = 0``).
    * ``"state"`` -- HOHMM: the joint features and the PaHMM's own object observation in one
      vector, ``[o^HRI, onehot(object state)]`` (:func:`hohmm_object_features`): the same
      detector output and the same discretisation the PaHMM's object models see, so the
      two recognisers differ only in the model structure (parallel layers vs one HMM).
      The one-hot columns are standardised with the joints; a frame whose object state is
      not observed (missed detection, or "no object" when ``observe_none`` is false, as
      for :class:`PaHMM`) has NaN object columns, marginalised online by
      :func:`diag_gaussian_log_emissions` exactly as the PaHMM's object filter skips it.
    * ``"distances"`` -- a variant with more information than the PaHMM gets:
      ``[o^HRI, d_user, d_partner]``, the continuous object-to-torso distances from which
      the object state is computed (:func:`hohmm_features`; a missed detection repeats the
      last detected distances).

    Fitted with :meth:`fit` on the demonstration's segments. The decision is the argmax of
    the per-frame-normalised window likelihoods over the cooperative behaviours, with the
    same ``none`` rule as :func:`decide`.
    """

    CLASS = "SingleLayerHMM"

    def __init__(self, names, startprobs, transmats, means, variances, feature_mean,
                 feature_std, cooperative, *, window: int = 30, min_observed: int = 5,
                 none_threshold: float = 0.5, label: str = "hmm", anchored: bool = True,
                 object_input: str = "none", observe_none: bool = False,
                 use_rest: bool = True, rest_mean=None, rest_variance=None,
                 rest_weights=None, rest_window: int | None = None):
        if object_input not in OBJECT_INPUTS:
            raise ValueError(f"object_input must be one of {OBJECT_INPUTS}, got "
                             f"{object_input!r}")
        self.names = tuple(names)
        self.anchored = bool(anchored)
        self.object_input = str(object_input)
        self.observe_none = bool(observe_none)
        self._init_gaussian(startprobs, transmats, means, variances, feature_mean,
                            feature_std, window)
        self._init_rest(rest_mean, rest_variance, use_rest, rest_weights)
        self.cooperative = np.asarray(cooperative, dtype=bool)
        self.min_observed = int(min_observed)
        self.none_threshold = float(none_threshold)
        self.label = str(label)
        self._init_rest_window(rest_window)
        self.reset()

    @classmethod
    def from_pahmm(cls, pahmm: PaHMM, label: str = "hrihmm") -> SingleLayerHMM:
        return cls(pahmm.names, pahmm.startprobs, pahmm.transmats, pahmm.means,
                   pahmm.variances, pahmm.feature_mean, pahmm.feature_std, pahmm.cooperative,
                   window=pahmm.window, min_observed=pahmm.min_observed,
                   none_threshold=pahmm.none_threshold, label=label, anchored=pahmm.anchored,
                   use_rest=pahmm.use_rest, rest_mean=pahmm.rest_mean,
                   rest_variance=pahmm.rest_variance, rest_window=pahmm._rest_window_arg)

    @classmethod
    def fit(cls, names: Sequence[str], segments: Sequence[np.ndarray], cooperative,
            n_states: int = 20, min_covar: float = 0.05, window: int = 30, seed: int = 0,
            label: str = "hohmm", tied_variance: bool = True, object_input: str = "state",
            observe_none: bool = False, rest=None, rest_groups=None,
            standardiser=None) -> SingleLayerHMM:
        """Fit one left-right diagonal Gaussian HMM per raw observation segment (built with
        :meth:`observations` for the given ``object_input``), standardised with the mean
        and standard deviation of the complete frames; variances tied over all states and
        behaviours as for the PaHMM and missing values (dropouts, unobserved object
        states) interpolated for Baum-Welch, see :func:`_fit_gaussian_lr`. ``rest``: raw
        observations of the frames where the user is at rest, for the rest hypothesis
        (:func:`fit_rest_model`; ``None``: none); ``rest_groups``: the object state of each
        of those frames, which makes the rest emission a mixture over where the bag was
        (pass it whenever the vector holds an object input); ``standardiser``: ``(mean,
        std)`` for the leading columns (the joint features), e.g. the PaHMM's, so that both
        recognisers measure the joints in the same units (same variance floor); the other
        columns are standardised on the segments."""
        segs = [np.asarray(s, dtype=float) for s in segments]
        mu, sd = _standardiser(np.concatenate(segs))
        if standardiser is not None:
            m0, s0 = (np.asarray(a, dtype=float).reshape(-1) for a in standardiser)
            k = len(m0)
            if s0.shape != (k,) or k > len(mu) or not np.all(s0 > 0):
                raise ValueError(f"standardiser must be (mean, std) of at most {len(mu)} "
                                 f"columns with std > 0")
            mu, sd = mu.copy(), sd.copy()
            mu[:k], sd[:k] = m0, s0
        z = [(s - mu) / sd for s in segs]  # NaN rows left to _fit_gaussian_lr
        sp, tm, means, var, _ = _fit_gaussian_lr(z, n_states, min_covar, seed, tied_variance)
        rest_kw = {}
        if rest is not None:
            fitted = fit_rest_model((np.asarray(rest, dtype=float) - mu) / sd, None,
                                    var[0, 0] if tied_variance else None, min_covar,
                                    observe_none=observe_none, groups=rest_groups)
            rest_kw = {"rest_mean": fitted[0], "rest_variance": fitted[1]}
            if rest_groups is not None:
                rest_kw["rest_weights"] = fitted[3]
        return cls(names, sp, tm, means, var, mu, sd, cooperative, window=window, label=label,
                   object_input=object_input, observe_none=observe_none, **rest_kw)

    def observations(self, features, object_states=None, object_distances=None):
        """The ``(T, D)`` observation vectors of this model from the recogniser's inputs.

        Args:
            features: ``(T, 16)`` user features.
            object_states: ``(T,)`` object state indices (``-1``: not observed); needed for
                ``object_input="state"``.
            object_distances: ``(T, 2)`` object-to-torso distances (NaN: missed); needed
                for ``object_input="distances"``.
        """
        return single_layer_observations(self.object_input, features, object_states,
                                         object_distances, self.observe_none)

    def reset(self) -> None:
        self._scorer = WindowScorer(self.startprobs if self.anchored else self._window_start,
                                    self.transmats, self.window, viterbi=True,
                                    anchored=self.anchored)
        self._rest = self._rest_scorer() if self.has_rest else None

    def _absorb(self, x):
        ll, n, states = self._scorer.step(self.gaussian_log_b(x))
        rest = None if self._rest is None else self._rest.step(self.rest_log_b(x))[0]
        return ll, n, states, rest

    def _tail(self) -> tuple:
        """The last ``rest_window`` frames' scores, as :func:`decide_two_stage`'s ``tail``."""
        tl, tn = self._scorer.tail(self.rest_window)
        return tl, tn, None, 0, self._rest.tail(self.rest_window)[0], None

    def step(self, features) -> Recognition:
        ll, n, states, r = self._absorb(features)
        kw = {"candidates": self.cooperative, "min_observed": self.min_observed,
              "none_threshold": self.none_threshold, "dim_hri": self.n_features}
        if r is not None and self.rest_window:
            m, conf, rest = decide_two_stage((ll, n, None, 0, r, None), self._tail(), 0.0,
                                             **kw)
        elif r is not None:
            m, conf, rest = decide_with_rest(ll, n, None, 0, 0.0, r, None, **kw)
        else:
            (m, conf), rest = decide(ll, n, None, 0, 0.0, **kw), float("nan")
        return Recognition(m, conf, int(states[m]) if m >= 0 else -1, rest=rest)

    def window_scores(self, features) -> dict:
        """:meth:`reset`, then ``ll (T, M)``, ``n (T,)`` and ``state (T, M)`` over a clip
        (and ``ll_rest (T,)`` with a rest model, and with ``rest_window`` also ``tail``,
        the list of the ticks' tail scores for :func:`decide_two_stage`)."""
        self.reset()
        keys = ("ll", "n", "state", "ll_rest")
        out = {k: [] for k in keys}
        tails = []
        for x in np.asarray(features, dtype=float):
            for key, v in zip(keys, self._absorb(x), strict=True):
                out[key].append(v)
            if self._rest is not None and self.rest_window:
                tails.append(self._tail())
        if self._rest is None:
            del out["ll_rest"]
        res = {k: np.array(v) for k, v in out.items()}
        if tails:
            res["tail"] = tails
        return res

    @property
    def n_features(self) -> int:
        return self.means.shape[2]

    # with_settings / save / load: _HMMBank, driven by these constructor arguments.
    _ARRAYS = ("startprobs", "transmats", "means", "variances", "feature_mean", "feature_std",
               "cooperative")
    _SETTINGS = ("window", "label", "min_observed", "none_threshold", "anchored",
                 "object_input", "observe_none", "use_rest", "rest_window")
    _LEGACY_SETTINGS = {"rest_window": 0}
    _OPTIONAL_ARRAYS = ("rest_mean", "rest_variance", "rest_weights")


#: What a :class:`SingleLayerHMM` appends to the joint features.
OBJECT_INPUTS: tuple[str, ...] = ("none", "state", "distances")


def hohmm_object_features(object_states, observe_none: bool = False) -> np.ndarray:
    """One-hot encoding of the object state for the single-layer HOHMM.

    Column ``j`` is 1 when the state is the ``j``-th *observable* symbol: with
    ``observe_none`` false (the :class:`PaHMM` default) these are *with user*, *with
    partner* and *between* (3 columns), and *no object* (0) -- in this task only a missed
    detection -- is unobserved, like ``-1``; with ``observe_none`` true all 4 states
    (4 columns). An unobserved frame is a row of NaN (missing data for the Gaussian HMM:
    interpolated in training, marginalised online), so the HOHMM sees exactly the object
    observations the PaHMM's object model sees. No "hold the last state": the PaHMM does not
    hold it either.

    Args:
        object_states: ``(T,)`` indices into :data:`OBJECT_STATES`, ``-1`` = not observed.
        observe_none: See above.

    Returns:
        ``(T, 3)`` or ``(T, 4)`` floats (0/1, NaN rows for unobserved frames).
    """
    s = np.asarray(object_states, dtype=int).reshape(-1)
    if s.size and (s.min() < -1 or s.max() >= N_OBJECT_STATES):
        raise ValueError(f"object states must lie in [-1, {N_OBJECT_STATES}), got "
                         f"{s.min()}..{s.max()}")
    first = 0 if observe_none else 1
    n = N_OBJECT_STATES - first
    out = np.zeros((len(s), n))
    seen = s >= first
    out[np.flatnonzero(seen), s[seen] - first] = 1.0
    out[~seen] = np.nan
    return out


def single_layer_observations(object_input: str, features, object_states=None,
                              object_distances=None, observe_none: bool = False):
    """``[o^HRI]``, ``[o^HRI, onehot(object state)]`` or ``[o^HRI, d_user, d_partner]``
    (see :class:`SingleLayerHMM`)."""
    f = np.asarray(features, dtype=float)
    if object_input == "none":
        return f
    if object_input == "state":
        if object_states is None:
            raise ValueError("object_input='state' needs object_states")
        return np.concatenate([f, hohmm_object_features(object_states, observe_none)], axis=1)
    if object_input == "distances":
        if object_distances is None:
            raise ValueError("object_input='distances' needs object_distances")
        return hohmm_features(f, object_distances)
    raise ValueError(f"object_input must be one of {OBJECT_INPUTS}, got {object_input!r}")


def hohmm_features(features, object_distances) -> np.ndarray:
    """``[o^HRI, d_user, d_partner]`` with missed detections (NaN) holding the last distances."""
    f = np.asarray(features, dtype=float)
    d = np.array(object_distances, dtype=float)
    last = np.full(2, np.nan)
    for t in range(len(d)):
        if np.isfinite(d[t]).all():
            last = d[t].copy()
        else:
            d[t] = last
    return np.concatenate([f, d], axis=1)
