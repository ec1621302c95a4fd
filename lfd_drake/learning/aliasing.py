"""How multi-valued a demonstrated policy is in its input features: :func:`conditional_spread`
(the aliasing measure) and the textbook case of the GMRa claim, a self-crossing trajectory
(:func:`crossing_demos`, :func:`crossing_benchmark`).

The GMRa claim of the force-based task paper is conditional: HMM-weighted regression
(eq. (8)) should beat GMR (eq. (7)) when *the same sensory input requires different actions*
depending on the phase of the task. :func:`conditional_spread` measures that condition on
the demonstrations themselves: the share of the command's variance that the input features
do not explain,

``spread = mean_i Var[y_j : j in kNN(x_i), j not near i in time] / Var[y]``

with the ``k`` nearest neighbours of sample ``i`` in the (standardised) features, leaving
out the samples of ``i``'s own demonstration within ``window`` ticks of it (a sample's
temporal neighbours always agree with it; the same demonstration's *other* visits of the
same input -- a crossing -- are kept). A single-valued policy ``y = g(x)`` gives
``spread -> 0`` as the data densify; a policy that takes two values ``+-c`` for the same
``x`` with equal frequency gives ``spread -> 1`` (``Var`` of the neighbours equals the
total variance). The variance of a multi-output command is the trace of its covariance.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from lfd_drake.learning.gmr import check_samples
from lfd_drake.seeds import rng as named_rng

__all__ = ["conditional_spread", "crossing_benchmark", "crossing_demos", "opposed_share"]


def _neighbours(X, Y, lengths, k: int, window: int):
    """Checked ``(x, y (n, d_out), neighbour indices (n, k))``: the ``k`` nearest
    neighbours of every sample in the standardised features, the own demonstration's
    samples within ``window`` ticks left out (the rule of the module docstring)."""
    x = check_samples(X, lengths, name="X")
    y = np.asarray(Y, dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    if y.ndim != 2 or y.shape[0] != x.shape[0] or not np.all(np.isfinite(y)):
        raise ValueError(f"Y must be finite with {x.shape[0]} rows, got shape {y.shape}")
    if int(k) < 2 or int(window) < 0:
        raise ValueError(f"need k >= 2 and window >= 0, got k={k}, window={window}")
    k, window = int(k), int(window)
    n = x.shape[0]
    lengths = np.array([n]) if lengths is None else np.asarray(lengths, dtype=int)
    demo = np.repeat(np.arange(len(lengths)), lengths)
    tick = np.concatenate([np.arange(m) for m in lengths])
    q = min(n, k + 2 * window + 1)
    if n - (2 * window + 1) < k:
        raise ValueError(f"too few samples ({n}) for k={k} neighbours outside the window")
    s = x.std(axis=0)
    z = (x - x.mean(axis=0)) / np.where(s > 1e-12, s, 1.0)
    _, idx = cKDTree(z).query(z, k=q)
    idx = np.atleast_2d(idx)
    near = (demo[idx] == demo[:, None]) & (np.abs(tick[idx] - tick[:, None]) <= window)
    return x, y, np.array([row[~m][:k] for row, m in zip(idx, near, strict=True)])


def conditional_spread(X, Y, lengths=None, k: int = 10, window: int = 10) -> float:
    """The aliasing measure of the module docstring (dimensionless, ``>= 0``).

    Args:
        X: ``(n, d_in)`` input features.
        Y: ``(n,)`` or ``(n, d_out)`` commands.
        lengths: Demonstration lengths (sum to ``n``); ``None``: one sequence.
        k: Neighbours per sample (``>= 2``; the variance uses ``ddof = 1``).
        window: Samples of the own demonstration within this many ticks are left out
            (``0``: only the sample itself).

    Raises:
        ValueError: shapes disagree, non-finite data, ``k < 2``, ``window < 0``, too few
            samples, or a constant command.
    """
    _, y, nb = _neighbours(X, Y, lengths, k, window)
    total = float(np.trace(np.atleast_2d(np.cov(y, rowvar=False))))
    if not total > 0:
        raise ValueError("the command is constant: the spread is undefined")
    spreads = y[nb].var(axis=1, ddof=1).sum(axis=1)
    return float(np.mean(spreads) / total)


def opposed_share(X, Y, lengths=None, k: int = 10, window: int = 10,
                  min_norm: float = 0.25) -> float:
    """How often the same input needs an *opposite* command (dimensionless, in ``[0, 1]``).

    :func:`conditional_spread` counts every difference between the commands at the same
    input, also a harmless one (the same direction at two speeds, or moving vs holding
    still). This counts only opposed directions: over the *moving* samples (command norm
    ``>= min_norm`` times the RMS command norm), the mean fraction of their moving
    neighbours (the neighbours of :func:`conditional_spread`) whose command points the
    other way (negative dot product). A single-valued policy gives 0; one that takes
    ``+c`` or ``-c`` at the same input with equal frequency gives 0.5.

    Args:
        X, Y, lengths, k, window: As :func:`conditional_spread`.
        min_norm: Threshold of a moving sample, relative to the RMS command norm.

    Raises:
        ValueError: as :func:`conditional_spread`, a negative ``min_norm``, or no moving
            sample with a moving neighbour.
    """
    if not min_norm >= 0:
        raise ValueError(f"min_norm must be >= 0, got {min_norm!r}")
    _, y, nb = _neighbours(X, Y, lengths, k, window)
    norm = np.linalg.norm(y, axis=1)
    moving = (norm > 0) & (norm >= float(min_norm) * np.sqrt(np.mean(norm ** 2)))
    dots = np.einsum("id,ikd->ik", y, y[nb])
    valid = moving[:, None] & moving[nb]
    count = valid.sum(axis=1)
    use = moving & (count > 0)
    if not use.any():
        raise ValueError("no moving sample with a moving neighbour: the share is undefined")
    return float(np.mean(((dots < 0) & valid).sum(axis=1)[use] / count[use]))


def crossing_demos(n_demos: int = 4, n: int = 200, noise: float = 0.01, rng=None):
    """A figure-eight ``p(s) = (sin s, sin(2s) / 2)``, ``s in [0, 2 pi)``: it crosses itself
    at the origin, visited once moving ``(1, 1)`` and once ``(-1, 1)`` (the same position
    with two velocities). Each demonstration has a random phase-rate jitter (time warp) and
    position noise ``noise`` (m); the velocity is the exact derivative of the warped path
    (m per unit time, ``T = 2 pi``).

    Returns:
        ``(positions (n_demos * n, 2), velocities (n_demos * n, 2), lengths)``.
    """
    rng = named_rng(0, "crossing_demos") if rng is None else rng
    pos, vel = [], []
    for _ in range(n_demos):
        u = np.linspace(0.0, 1.0, n, endpoint=False)
        a = rng.uniform(-0.05, 0.05)
        s = 2 * np.pi * (u + a * np.sin(2 * np.pi * u))  # monotone time warp
        ds = 2 * np.pi * (1.0 + 2 * np.pi * a * np.cos(2 * np.pi * u)) / (2 * np.pi)
        p = np.c_[np.sin(s), 0.5 * np.sin(2 * s)]
        v = np.c_[np.cos(s), np.cos(2 * s)] * ds[:, None]
        pos.append(p + rng.normal(0.0, noise, p.shape))
        vel.append(v)
    return np.concatenate(pos), np.concatenate(vel), np.full(n_demos, n)


def crossing_benchmark(n_states: int = 12, n_demos: int = 4, n: int = 200,
                       noise: float = 0.01, seed: int = 0, k: int = 10) -> dict:
    """GMR (eq. (7)) vs GMRa (eq. (8)) on the figure-eight: both from one HMM
    (:func:`~lfd_drake.learning.hmm.gmra.fit_gmra_policy` on ``(position, velocity)``) of
    ``n_demos`` demonstrations, reproducing a held-out demonstration (same generator);
    the error is the RMS of the velocity error over the whole path and within 0.15 of the
    crossing point.

    Returns:
        ``{"reproduction_error": {"gmra", "gmr"}, "crossing_error": {"gmra", "gmr"},
        "aliasing": conditional_spread of the training set, "n_states": ...}``.
    """
    from lfd_drake.learning.hmm.gmra import fit_gmra_policy

    rng = named_rng(seed, "crossing_demos")
    p, v, lengths = crossing_demos(n_demos + 1, n, noise, rng)
    train = slice(0, n_demos * n)
    test = slice(n_demos * n, None)
    model = fit_gmra_policy(p[train], v[train], lengths[:-1], n_states, random_state=seed)
    y_a = model.predict_sequence(p[test])
    y_g = model.predict_gmr(p[test])
    near = np.linalg.norm(p[test], axis=1) < 0.15
    err = lambda y, m: float(np.sqrt(np.mean(np.sum((y[m] - v[test][m]) ** 2, axis=1))))  # noqa: E731
    every = np.ones(n, dtype=bool)
    return {"reproduction_error": {"gmra": err(y_a, every), "gmr": err(y_g, every)},
            "crossing_error": {"gmra": err(y_a, near), "gmr": err(y_g, near)},
            "aliasing": conditional_spread(p[train], v[train], lengths[:-1], k=k),
            "n_states": int(n_states)}
