"""Skeleton features of a tracked person: arm angles and their velocities (``o_t^HRI``).

:func:`arm_angles` turns tracked joint positions (torso centroid, shoulders, elbows,
wrists) into the per-arm shoulder orientation (flexion, abduction, rotation) and elbow
angle; :class:`UserFeatureExtractor` appends their angular velocities, giving the 16-D
observation ``o_t^HRI`` of the PaHMM recogniser (baggage-handling study).

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MOTION_ANGLES", "N_ANGLES", "N_FEATURES", "POINTS", "UserFeatureExtractor",
           "arm_angles", "torso_frame_vector", "user_features"]

#: Tracked skeleton points, in the order of the ``(…, 7, 3)`` arrays used here.
POINTS: tuple[str, ...] = ("torso", "left_shoulder", "left_elbow", "left_wrist",
                           "right_shoulder", "right_elbow", "right_wrist")
N_ANGLES = 8  # per arm: shoulder flexion, abduction, rotation, elbow
N_FEATURES = 16  # angles and their angular velocities
#: Angles used to detect rest and motion: flexion, abduction and elbow of both arms (the
#: humeral rotation is undefined for a nearly straight elbow, so a tracker reports noise).
MOTION_ANGLES = (0, 1, 3, 4, 5, 7)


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



def torso_frame_vector(skel_t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World vector ``v`` expressed in the torso frame of one ``(7, 3)`` skeleton."""
    R = _torso_axes(skel_t[None])[0]
    return R.T @ v
