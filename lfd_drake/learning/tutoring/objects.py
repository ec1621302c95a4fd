"""The known-object database and the shape geometry of hand and objects (seed 003, §II-A,
§III-C).

The robot's *Persistent Object Memory* takes the shapes of the tracked objects from a
database of known objects. Here the database is :data:`SHAPES`: boxes with their half
extents in the object's own frame (the link frame at the box centre, as the model files
``block_red``, ``block_green`` and ``stick`` define them). An object's pose is
``(x, y, z, yaw)`` in the world: the box is upright and turned by ``yaw`` about world z.
The tutor's hand is a sphere of radius :data:`HAND_RADIUS_M` at the hand frame.

:func:`sphere_box_nearest` gives the nearest points P1 (on the object) and P2 (on the hand)
of Fig. 3 exactly; :func:`centre_points` gives the centre points used by the baseline that
the paper argues against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["HAND_RADIUS_M", "OBJECTS", "SHAPES", "ObjectShape", "box_closest_point",
           "centre_points", "major_axis", "sphere_box_nearest", "sphere_boxes_nearest",
           "wrap_angle"]

#: The tracked objects, in this order in every pose vector (4 entries each).
OBJECTS: tuple[str, ...] = ("red_block", "green_block", "stick")
#: Radius of the sphere standing for the tutor's hand (m).
HAND_RADIUS_M = 0.04


@dataclass(frozen=True)
class ObjectShape:
    """One entry of the known-object database.

    Attributes:
        name: Object name (as in :data:`OBJECTS`).
        model: Model name under ``models/``.
        size_m: Box side lengths along the object's x, y, z axes (m).
        mass_kg: Mass (kg).
    """

    name: str
    model: str
    size_m: tuple[float, float, float]
    mass_kg: float

    @property
    def half_extents(self) -> np.ndarray:
        """Half side lengths ``(3,)``."""
        return 0.5 * np.asarray(self.size_m, dtype=float)


#: The database of known objects (the blocks as ``models/generate.block_sdf``, the stick as
#: the scene's ``stick`` model: 0.40 m along its x axis).
SHAPES: dict[str, ObjectShape] = {
    "red_block": ObjectShape("red_block", "block_red", (0.05, 0.05, 0.05), 0.10),
    "green_block": ObjectShape("green_block", "block_green", (0.05, 0.05, 0.05), 0.10),
    "stick": ObjectShape("stick", "stick", (0.40, 0.025, 0.025), 0.10),
}


def wrap_angle(a):
    """Angle(s) wrapped to ``(-pi, pi]``."""
    w = np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def major_axis(yaw: float, half_extents) -> np.ndarray:
    """Unit vector of the object's longest axis in the world (its x or y axis; x on a tie)."""
    c, s = np.cos(yaw), np.sin(yaw)
    h = np.asarray(half_extents, dtype=float)
    return np.array([c, s, 0.0]) if h[0] >= h[1] else np.array([-s, c, 0.0])


def _closest_local(lx: float, ly: float, lz: float, hx: float, hy: float, hz: float):
    """Closest surface point of an axis-aligned box (half extents h) to a local point, and
    whether the point is inside (plain floats: this runs for every hand and object pair at
    every tick, and numpy's per-call cost dominates for 3-vectors)."""
    inside = abs(lx) < hx and abs(ly) < hy and abs(lz) < hz
    if inside:
        gx, gy, gz = hx - abs(lx), hy - abs(ly), hz - abs(lz)
        if gx <= gy and gx <= gz:
            lx = hx if lx >= 0.0 else -hx
        elif gy <= gz:
            ly = hy if ly >= 0.0 else -hy
        else:
            lz = hz if lz >= 0.0 else -hz
        return lx, ly, lz, True
    return (min(max(lx, -hx), hx), min(max(ly, -hy), hy), min(max(lz, -hz), hz), False)


def _box_closest(p, centre, yaw, half_extents):
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy, dz = p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]
    lx, ly, lz, inside = _closest_local(c * dx + s * dy, -s * dx + c * dy, dz,
                                        half_extents[0], half_extents[1], half_extents[2])
    return (centre[0] + c * lx - s * ly, centre[1] + s * lx + c * ly, centre[2] + lz), inside


def _sphere_box(hand, radius, centre, yaw, half_extents):
    (qx, qy, qz), inside = _box_closest(hand, centre, yaw, half_extents)
    ex, ey, ez = qx - hand[0], qy - hand[1], qz - hand[2]
    dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    if inside or dist <= radius:
        return (qx, qy, qz), (qx, qy, qz), 0.0
    k = radius / dist
    return (qx, qy, qz), (hand[0] + k * ex, hand[1] + k * ey, hand[2] + k * ez), dist - radius


def box_closest_point(p, centre, yaw: float, half_extents) -> tuple[np.ndarray, bool]:
    """The point of an upright box (turned by ``yaw`` about z) nearest to ``p``.

    Outside the box this is the clamp of ``p`` in the box frame; inside, the projection of
    ``p`` onto the nearest face (so the point is always on the surface).

    Returns:
        ``(q, inside)``: the point in the world frame and whether ``p`` lies inside the box.
    """
    q, inside = _box_closest([float(v) for v in p], [float(v) for v in centre], float(yaw),
                             [float(v) for v in half_extents])
    return np.array(q), inside


def sphere_box_nearest(hand, radius: float, centre, yaw: float, half_extents):
    """Nearest points of a hand sphere and an object box (Fig. 3).

    Args:
        hand: Sphere centre ``(3,)``.
        radius: Sphere radius.
        centre, yaw, half_extents: The box.

    Returns:
        ``(p1, p2, d)``: P1 on the object's surface, P2 on the hand's surface (towards P1),
        and the distance ``d = |p1 - p2|``. When the sphere touches or penetrates the box
        (the hand holds the object), ``P2 = P1`` and ``d = 0``: the paper's distance is the
        gap between the shapes, and a penetration is no gap.
    """
    p1, p2, d = _sphere_box([float(v) for v in hand], float(radius),
                            [float(v) for v in centre], float(yaw),
                            [float(v) for v in half_extents])
    return np.array(p1), np.array(p2), d


def sphere_boxes_nearest(hand, radius: float, poses, half_extents):
    """:func:`sphere_box_nearest` for ``n`` boxes.

    Args:
        hand: Sphere centre ``(3,)``.
        radius: Sphere radius.
        poses: ``(n, 4)`` box poses (x, y, z, yaw).
        half_extents: ``(n, 3)``.

    Returns:
        ``(p1 (n, 3), p2 (n, 3), d (n,))`` as :func:`sphere_box_nearest`; a box with a
        non-finite pose gives NaN points and ``d = inf``.
    """
    hand = [float(v) for v in hand]
    rows = np.asarray(poses, dtype=float).tolist()
    halves = np.asarray(half_extents, dtype=float).tolist()
    n = len(rows)
    p1, p2, d = np.full((n, 3), np.nan), np.full((n, 3), np.nan), np.full(n, np.inf)
    for i, (x, y, z, yaw) in enumerate(rows):
        if math.isfinite(x + y + z + yaw):
            p1[i], p2[i], d[i] = _sphere_box(hand, radius, (x, y, z), yaw, halves[i])
    return p1, p2, d


def centre_points(hand, centre):
    """The baseline's points: P1 = the object's centre, P2 = the hand's centre."""
    return np.asarray(centre, dtype=float).copy(), np.asarray(hand, dtype=float).copy()
