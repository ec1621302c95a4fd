"""The relative task space of the stacking primitive and the observation memory (§II-B).

A pose is ``(x, y, z, yaw)`` in the world frame (``yaw`` about world z, in (-pi, pi]). The
task space relates the *carried* object (the most salient one) to the *target* object (the
second most salient one)::

    p_rel = R_z(-yaw_T) (p_C - p_T),      yaw_rel = wrap(yaw_C - yaw_T)

so a primitive learned in it is invariant to where, and how turned, the blocks stand.
:func:`to_world` is the inverse map. The :class:`ObservationMemory` keeps the demonstrated
trajectories in this space (one ``(T_i, 4)`` array each, with their sample times).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ObservationMemory", "adapt_start", "check_trajectory", "relative_pose",
           "rotate_covariance", "to_world", "wrap_angle", "wrap_period", "TASK_DIM"]

#: Task-space dimension: relative x, y, z (m) and yaw (rad).
TASK_DIM = 4


def wrap_angle(a):
    """Angles wrapped to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def check_trajectory(x, name: str = "trajectory", min_samples: int = 2,
                     dim: int | None = TASK_DIM) -> np.ndarray:
    """A ``(T, dim)`` float array with ``T >= min_samples`` and no NaN/inf.

    Raises:
        ValueError: wrong shape, too short (e.g. a one-sample demonstration) or not finite.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or (dim is not None and a.shape[1] != dim):
        want = f"(T, {dim})" if dim is not None else "(T, D)"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if a.shape[0] < min_samples:
        raise ValueError(f"{name} has {a.shape[0]} sample(s); need at least {min_samples}")
    if not np.all(np.isfinite(a)):
        bad = int(np.argmax(~np.isfinite(a).all(axis=1)))
        raise ValueError(f"{name} contains NaN or inf (first at sample {bad})")
    return a


def wrap_period(a, period: float):
    """Angles wrapped to ``(-period/2, period/2]``."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + period / 2, period) - period / 2
    return np.where(w == -period / 2, period / 2, w)


def relative_pose(carried, target, yaw_period: float = 2 * np.pi) -> np.ndarray:
    """Carried pose(s) in the target's yaw-rotated frame.

    Args:
        carried: ``(4,)`` or ``(T, 4)`` world poses of the carried object.
        target: ``(4,)`` or ``(T, 4)`` world poses of the target object.
        yaw_period: Symmetry period of the relative yaw: ``2 pi`` (default) or ``pi / 2``
            for two cubes, whose yaw is only defined modulo a quarter turn; the relative
            yaw is wrapped to ``(-period/2, period/2]``.

    Returns:
        ``(4,)`` / ``(T, 4)`` relative poses.
    """
    c = np.asarray(carried, dtype=float)
    t = np.broadcast_to(np.asarray(target, dtype=float), c.shape)
    d = c[..., :3] - t[..., :3]
    cy, sy = np.cos(t[..., 3]), np.sin(t[..., 3])
    out = np.empty_like(c)
    out[..., 0] = cy * d[..., 0] + sy * d[..., 1]
    out[..., 1] = -sy * d[..., 0] + cy * d[..., 1]
    out[..., 2] = d[..., 2]
    out[..., 3] = wrap_period(c[..., 3] - t[..., 3], yaw_period)
    return out


def to_world(rel, target) -> np.ndarray:
    """Inverse of :func:`relative_pose`: world poses from relative ones and the target."""
    r = np.asarray(rel, dtype=float)
    t = np.broadcast_to(np.asarray(target, dtype=float), r.shape)
    cy, sy = np.cos(t[..., 3]), np.sin(t[..., 3])
    out = np.empty_like(r)
    out[..., 0] = t[..., 0] + cy * r[..., 0] - sy * r[..., 1]
    out[..., 1] = t[..., 1] + sy * r[..., 0] + cy * r[..., 1]
    out[..., 2] = t[..., 2] + r[..., 2]
    out[..., 3] = wrap_angle(t[..., 3] + r[..., 3])
    return out


def rotate_covariance(cov, yaw: float) -> np.ndarray:
    """Relative-frame covariances ``(T, 4, 4)`` expressed in the world (rotation by yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.eye(TASK_DIM)
    R[:2, :2] = [[c, -s], [s, c]]
    return R @ np.asarray(cov, dtype=float) @ R.T


class ObservationMemory:
    """The demonstrated trajectories in the relative task space.

    ``add`` projects a carry segment (world poses of the carried and the target object,
    sampled together) into the task space and keeps it; ``freeze``/``unfreeze`` mirror the
    interaction cycle (a frozen memory refuses new demonstrations).

    Args:
        min_samples: Shortest demonstration accepted (a one-sample segment has no motion).
        yaw_period: Symmetry period of the relative yaw (:func:`relative_pose`).
    """

    def __init__(self, min_samples: int = 5, yaw_period: float = 2 * np.pi):
        self.min_samples = min_samples
        self.yaw_period = yaw_period
        self.trajectories: list[np.ndarray] = []
        self.times: list[np.ndarray] = []
        self.frozen = False

    def __len__(self) -> int:
        return len(self.trajectories)

    def add(self, carried, target, t=None) -> np.ndarray:
        """Project and store one demonstration; returns its ``(T, 4)`` task-space array.

        Raises:
            ValueError: too short, NaN/inf, mismatched lengths; RuntimeError when frozen.
        """
        if self.frozen:
            raise RuntimeError("the observation memory is frozen; unfreeze() before adding")
        c = check_trajectory(carried, "carried", self.min_samples)
        tg = np.asarray(target, dtype=float)
        tg = check_trajectory(np.broadcast_to(tg, c.shape) if tg.ndim == 1 else tg,
                              "target", self.min_samples)
        if tg.shape != c.shape:
            raise ValueError(f"target must be (4,) or match carried {c.shape}, got {tg.shape}")
        tt = np.arange(len(c), dtype=float) if t is None else np.asarray(t, dtype=float)
        if tt.shape != (len(c),) or np.any(np.diff(tt) <= 0):
            raise ValueError(f"t must be increasing with {len(c)} samples, got {tt.shape}")
        rel = relative_pose(c, tg, self.yaw_period)
        # unwrap yaw along the demonstration so a turn through the period stays continuous,
        # then shift it by whole periods so that its END lies in (-period/2, period/2]: the
        # end is the relation all demonstrations share (one block square on the other);
        # anchored at the start instead, a demonstration starting near +-period/2 ended a
        # whole quarter turn away from the others and the GMR mean's end yaw was their
        # average (measured: 16-18 deg yaw errors of the stacks of one tutor)
        rel[:, 3] = np.unwrap(rel[:, 3], period=self.yaw_period)
        rel[:, 3] -= self.yaw_period * np.round(rel[-1, 3] / self.yaw_period)
        self.trajectories.append(rel)
        self.times.append(tt - tt[0])
        return rel

    def freeze(self) -> None:
        self.frozen = True

    def unfreeze(self) -> None:
        self.frozen = False

    def clear(self) -> None:
        self.trajectories, self.times, self.frozen = [], [], False


def adapt_start(mean, cov, x0, fraction: float = 1.0, max_scale: float = 3.0,
                min_radius: float = 0.02, end_min_z: float | None = None,
                over_target_xy: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The primitive's relative mean and covariance mapped so that the movement starts
    where the carried object really is (``x0``, relative to the target like ``mean``).

    Documented choice (the paper leaves it open): in the horizontal plane the relative
    path is rotated and scaled about the target (the end, the stacking relation, is a
    fixed point) so that its start lands on ``x0``, i.e. multiplied by the complex ratio
    ``x0 / mean[0]`` (scale clipped to ``[1/max_scale, max_scale]``; unchanged when the
    mean starts within ``min_radius`` of the target); the covariance's horizontal block
    is rotated and scaled with it. Heights get the start offset added with a weight
    falling from 1 to 0 by a minimum-jerk profile over the first ``fraction`` of the
    movement. Without it the similarity term pulls the plan from where the block is
    straight to the demonstrations' start, which for a placement wider apart than the
    tutor's lies inside the obstacle of experiment 3; a decaying additive offset in the
    plane instead (tried) makes the block come down beside the target.

    ``end_min_z``: the lowest relative height the movement may end at (the carried object
    resting on the target: the sum of their half heights from the object memory's shapes,
    plus a small drop). A mean ending lower (perceived demonstrations end up to 5 mm low:
    tracker latency and occlusion) is raised by the missing height with a weight rising
    from 0 to 1 by a minimum-jerk profile over the movement; measured without it: the
    held block pressed into the target and pushed it away (4 of 4 stacks of one tutor).
    ``over_target_xy``: samples whose horizontal offset from the target is within this
    (both coordinates; the two footprints overlap) are kept at least at ``end_min_z``: a
    perceived approach that comes in low from the side otherwise dips into the target
    before it rises to the end (measured: 6.5 mm planned penetration, the same tutor).

    Args:
        mean: ``(T, 4)`` relative mean; ``cov``: ``(T, 4, 4)``.
        x0: ``(4,)`` the carried object's relative pose now.
        fraction: Share of the movement over which the height offset decays.
        max_scale, min_radius, end_min_z, over_target_xy: See above.

    Returns:
        ``(mean, cov)`` adapted (new arrays).
    """
    mu = np.array(mean, dtype=float)
    cv = np.array(cov, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    p0 = complex(mu[0, 0], mu[0, 1])
    q0 = complex(x0[0], x0[1])
    if abs(p0) >= min_radius and abs(q0) >= min_radius:
        c = q0 / p0
        scale = float(np.clip(abs(c), 1.0 / max_scale, max_scale))
        ang = float(np.angle(c))
        ca, sa = np.cos(ang), np.sin(ang)
        R = np.array([[ca, -sa], [sa, ca]]) * scale
        mu[:, :2] = mu[:, :2] @ R.T
        A = np.eye(TASK_DIM)
        A[:2, :2] = R
        cv = A @ cv @ A.T
    if fraction > 0.0:
        s = np.clip(np.linspace(0.0, 1.0, len(mu)) / float(fraction), 0.0, 1.0)
        w = 1.0 - s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
        mu[:, 2] += w * (x0[2] - mu[0, 2])
    if end_min_z is not None and mu[-1, 2] < end_min_z:
        s = np.linspace(0.0, 1.0, len(mu))
        mu[:, 2] += (end_min_z - mu[-1, 2]) * s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
    if end_min_z is not None and over_target_xy is not None:
        over = np.max(np.abs(mu[:, :2]), axis=1) < over_target_xy
        mu[over, 2] = np.maximum(mu[over, 2], end_min_z)
    return mu, cv
