"""Eq. (6)-(7) of seed 000: blending the learned response with the IK solution.

``theta*_t = phi_t w(d_t) + theta_t (1 - w(d_t))`` with ``w(d_t) = exp(-d_t / D)``.

``d_t`` is read as the paper defines it: "the Euclidean distance between the nearest
neighbouring learned wrist joints of the teachers at state q_t" -- a property of the
learned model, not of the live scene: :func:`nearest_wrist_distances` gives, per behaviour
``m`` and HRI state ``n``, the mean over the demonstration frames that the Viterbi path
assigns to ``n`` of the smallest of the four user-wrist / partner-wrist distances.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BLEND_INFO", "blend", "blend_weight", "nearest_wrist_distances"]

#: Entries of the IK blender's ``blend_info`` output
#: (:class:`~lfd_drake.systems.controllers.ik_blender.IKBlender`).
BLEND_INFO = ("d", "w", "ik_ok", "at_target", "settled", "fault", "target_x", "target_y",
              "target_z")

#: Wrist rows of a ``(7, 3)`` skeleton (left, right), see ``features.skeleton.POINTS``.
WRISTS = (3, 6)


def blend_weight(d, D: float = 0.3):
    """Eq. (7): ``w = exp(-d / D)``.

    Args:
        d: Distance(s) ``d_t`` (m), >= 0; NaN gives NaN.
        D: The constant ``D`` (m), > 0 (the paper: 0.3 m).

    Raises:
        ValueError: ``D <= 0`` or a negative ``d``.
    """
    if not D > 0:
        raise ValueError(f"D must be > 0, got {D!r}")
    d = np.asarray(d, dtype=float)
    if np.any(d < 0):
        raise ValueError(f"d must be >= 0, got {d}")
    w = np.exp(-d / D)
    return float(w) if w.ndim == 0 else w


def blend(phi, theta, w: float) -> np.ndarray:
    """Eq. (6): ``theta* = phi w + theta (1 - w)``.

    Args:
        phi: IK joint angles.
        theta: Learned joint angles (same shape).
        w: Weight in [0, 1].
    """
    phi = np.asarray(phi, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if phi.shape != theta.shape:
        raise ValueError(f"phi and theta must have the same shape, got {phi.shape} and "
                         f"{theta.shape}")
    if not 0.0 <= w <= 1.0:
        raise ValueError(f"w must be in [0, 1], got {w!r}")
    return w * phi + (1.0 - w) * theta


def nearest_wrist_distances(user_skeleton, partner_skeleton, segments, paths,
                            n_states: int) -> np.ndarray:
    """``d[m, n]``: the learned nearest-wrist distance of behaviour ``m``'s state ``n``.

    Args:
        user_skeleton, partner_skeleton: ``(T, 7, 3)`` tracked demonstration skeletons (NaN
            allowed: frames with no finite wrist pair are left out).
        segments: ``[(a, b)]`` frame ranges of the behaviours.
        paths: Per segment, the ``(b - a,)`` Viterbi state path.
        n_states: ``N``.

    Returns:
        ``(M, N)``; a state no frame visits gets the mean of its behaviour's other states
        (and a behaviour with no finite frame NaN).
    """
    us = np.asarray(user_skeleton, dtype=float)
    ps = np.asarray(partner_skeleton, dtype=float)
    if us.ndim != 3 or us.shape[1:] != (7, 3) or ps.shape != us.shape:
        raise ValueError(f"skeletons must be (T, 7, 3) each, got {us.shape} and {ps.shape}")
    if len(segments) != len(paths):
        raise ValueError(f"{len(segments)} segments but {len(paths)} paths")
    uw = us[:, WRISTS]  # (T, 2, 3)
    pw = ps[:, WRISTS]
    pair = np.linalg.norm(uw[:, :, None, :] - pw[:, None, :, :], axis=-1).reshape(len(us), 4)
    with np.errstate(invalid="ignore"):
        dmin = np.where(np.isfinite(pair).any(axis=1),
                        np.nanmin(np.where(np.isfinite(pair), pair, np.inf), axis=1), np.nan)
    out = np.full((len(segments), n_states), np.nan)
    for m, ((a, b), path) in enumerate(zip(segments, paths, strict=True)):
        path = np.asarray(path, dtype=int)
        if path.shape != (b - a,):
            raise ValueError(f"path {m} must have {b - a} entries, got {path.shape}")
        seg = dmin[a:b]
        for n in range(n_states):
            v = seg[(path == n) & np.isfinite(seg)]
            if len(v):
                out[m, n] = v.mean()
        if np.isfinite(out[m]).any():
            out[m, ~np.isfinite(out[m])] = np.nanmean(out[m])
    return out
