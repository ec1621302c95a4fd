"""Temporal alignment of demonstrations by dynamic time warping (§II-B).

DTW is dtaidistance's multi-dimensional C implementation (``dtw_ndim``, ``use_c=True``).
Its documented behaviour, relied on here: the local cost is the *squared* Euclidean
distance between samples, steps (1,0), (0,1), (1,1) with equal weight (dtw-python's
``symmetric1`` step pattern), and ``distance`` returns the square root of the accumulated
cost; ``warping_path`` the list of index pairs ``(i, j)`` from ``(0, 0)`` to the ends.

:func:`align` warps every demonstration onto one reference: sample ``j`` of the reference
receives the mean of the demonstration's samples matched to it, so all aligned
demonstrations share the reference's length and the spatial variance across them is not
blurred by timing differences (what the GMM then encodes).

The reference (documented choice; the paper does not say): the *medoid*, the demonstration
with the smallest summed DTW distance to all others. Dimensions are scaled by ``scale``
before warping (default: yaw in rad times 0.05 m/rad, positions in m unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dtaidistance import dtw_ndim

from lfd_drake.learning.primitives.taskspace import check_trajectory

__all__ = ["Alignment", "align", "dtw_distance", "dtw_path", "DEFAULT_SCALE"]

#: Per-dimension scale of (x, y, z, yaw) applied before warping (m, m, m, m/rad).
DEFAULT_SCALE = (1.0, 1.0, 1.0, 0.05)


def _prep(a, name):
    return np.ascontiguousarray(check_trajectory(a, name, min_samples=2, dim=None))


def dtw_distance(a, b) -> float:
    """dtaidistance's multi-dimensional DTW distance (sqrt of the summed squared costs)."""
    return float(dtw_ndim.distance(_prep(a, "a"), _prep(b, "b"), use_c=True))


def dtw_path(a, b) -> tuple[float, np.ndarray]:
    """``(distance, path)`` with ``path`` an ``(L, 2)`` int array of matched indices."""
    x, y = _prep(a, "a"), _prep(b, "b")
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"a and b must have the same dimension, got {x.shape[1]} and "
                         f"{y.shape[1]}")
    path, dist = dtw_ndim.warping_path(x, y, use_c=True, include_distance=True)
    return float(dist), np.asarray(path, dtype=int)


@dataclass
class Alignment:
    """Result of :func:`align`.

    Attributes:
        aligned: ``(N, T_ref, D)`` demonstrations warped onto the reference's time axis.
        paths: Warping path ``(L_i, 2)`` (demonstration index, reference index) per demo.
        costs: DTW distance of each demonstration to the reference (0 for itself).
        reference: Index of the reference demonstration.
    """

    aligned: np.ndarray
    paths: list
    costs: np.ndarray
    reference: int

    @property
    def mean_cost(self) -> float:
        """Mean DTW distance of the non-reference demonstrations to the reference."""
        others = np.delete(self.costs, self.reference)
        return float(others.mean()) if others.size else 0.0


def _warp_onto(demo: np.ndarray, path: np.ndarray, t_ref: int) -> np.ndarray:
    out = np.zeros((t_ref, demo.shape[1]))
    count = np.zeros(t_ref)
    np.add.at(out, path[:, 1], demo[path[:, 0]])
    np.add.at(count, path[:, 1], 1.0)
    return out / count[:, None]


def align(demos, reference: int | str = "medoid", scale=DEFAULT_SCALE) -> Alignment:
    """Warp every demonstration onto a reference demonstration.

    Args:
        demos: Sequence of ``(T_i, D)`` arrays (``T_i >= 2``, finite).
        reference: ``"medoid"`` (default) or the index of the reference demonstration.
        scale: ``(D,)`` scale applied to the samples for the distance only (the aligned
            output is in the original units); ``None`` for no scaling.

    Returns:
        An :class:`Alignment`.

    Raises:
        ValueError: no demonstration, a too-short or non-finite one, unequal dimensions,
            a bad reference.
    """
    xs = [check_trajectory(d, f"demos[{i}]", min_samples=2, dim=None)
          for i, d in enumerate(demos)]
    if not xs:
        raise ValueError("align needs at least one demonstration")
    dims = {x.shape[1] for x in xs}
    if len(dims) != 1:
        raise ValueError(f"all demonstrations must have the same dimension, got {sorted(dims)}")
    s = np.ones(xs[0].shape[1]) if scale is None else np.asarray(scale, dtype=float)
    if s.shape != (xs[0].shape[1],):
        raise ValueError(f"scale must have shape ({xs[0].shape[1]},), got {s.shape}")
    scaled = [np.ascontiguousarray(x * s) for x in xs]
    n = len(xs)
    if reference == "medoid":
        if n > 1:
            dm = np.asarray(dtw_ndim.distance_matrix_fast(scaled, compact=False))
            dm = np.where(np.isfinite(dm), dm, 0.0)  # the diagonal may be inf
            dm = np.maximum(dm, dm.T)
            ref = int(np.argmin(dm.sum(axis=1)))
        else:
            ref = 0
    else:
        ref = int(reference)
        if not 0 <= ref < n or ref != reference:
            raise ValueError(f"reference must be 'medoid' or an index in [0, {n}), got "
                             f"{reference!r}")
    t_ref = len(xs[ref])
    aligned, paths, costs = [], [], np.zeros(n)
    for i, (x, xsc) in enumerate(zip(xs, scaled, strict=True)):
        if i == ref:
            path = np.column_stack([np.arange(t_ref), np.arange(t_ref)])
        else:
            p, dist = dtw_ndim.warping_path(xsc, scaled[ref], use_c=True,
                                            include_distance=True)
            path, costs[i] = np.asarray(p, dtype=int), dist
        paths.append(path)
        aligned.append(_warp_onto(x, path, t_ref))
    return Alignment(aligned=np.stack(aligned), paths=paths, costs=costs, reference=ref)
