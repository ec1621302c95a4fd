"""Teaching data: one-handed stacking demonstrations of part 1's tutor, and placements.

A demonstration is the ground-truth carry segment of a planned tutor script
(:func:`lfd_drake.partners.tutor.plan_demonstration`, action ``stack``): from the start of
the motion that moves the held block to its release, the carried block's world pose (the
palm target minus the grasp point on the block's top; the yaw the tutor turns it to),
sampled at the tracker's 30 Hz with tracking noise, and the target block's pose. The
tutor stacks the block on its right-hand side (world +y) onto the other one.

Reproduction placements lie on the robot's side of the table (the tutor puts the objects
there, §IV-B); the "really out of reach" placements put the target on the tutor's side.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lfd_drake.partners.tutor import (
    GRASP_POINTS,
    TutorParams,
    plan_demonstration,
    sample_placement,
)

__all__ = ["Demonstration", "demonstrate", "sample_reproduction"]


@dataclass
class Demonstration:
    """One carry segment: times ``t`` (s, from 0), carried ``(T, 4)``, target ``(4,)``."""

    t: np.ndarray
    carried: np.ndarray
    target: np.ndarray
    carried_name: str
    target_name: str
    path_height_m: float


def demonstrate(params: TutorParams, rng: np.random.Generator, *, rate_hz: float = 30.0,
                noise_m: float = 0.002, noise_yaw: float = 0.01,
                path_height_m: float | None = None) -> Demonstration:
    """Plan one stacking demonstration and return its carry segment.

    Args:
        params: The tutor.
        rng: The tutor's generator (placement, per-demonstration variability, noise).
        rate_hz: Sample rate (the tracker's).
        noise_m, noise_yaw: Tracking noise standard deviations.
        path_height_m: Override of the tutor's carry height for this demonstration.
    """
    placement = sample_placement(rng)
    src = max(("red_block", "green_block"), key=lambda n: placement.poses[n][1])
    dst = "green_block" if src == "red_block" else "red_block"
    p = params if path_height_m is None else replace(params, path_height_m=path_height_m)
    script = plan_demonstration(p, placement, [("stack", f"{src}:{dst}")], rng)
    t0, t1, obj, hand, _ = script.carries[0]
    t = np.arange(t0, t1, 1.0 / rate_hz)
    yaw0 = float(placement.poses[obj][2])
    off = np.asarray(GRASP_POINTS[obj][0], dtype=float)
    carried = np.array([[*(script.palm_target(hand, ti)[0] - off),
                         script.object_yaw_target(obj, ti, yaw0)[0]] for ti in t])
    carried[:, :3] += rng.normal(0.0, noise_m, (len(t), 3))
    carried[:, 3] += rng.normal(0.0, noise_yaw, len(t))
    return Demonstration(t=t - t[0], carried=carried, target=placement.pose_xyzyaw(dst),
                         carried_name=obj, target_name=dst,
                         path_height_m=float(p.path_height_m))


def sample_reproduction(rng: np.random.Generator, kind: str) -> dict:
    """A new placement ``{"poses": {block: [x, y, yaw]}, "obstacle": [x, y] | None}`` with
    the red block (the most salient, carried) on the +y side of the green one (target).

    Kinds: ``one_handed``, ``bimanual`` (target on the right arm's side), ``obstacle``
    (the obstacle midway on the straight path), ``infeasible`` (target on the tutor's
    side of the table, out of the robot's reach).
    """
    yaw = lambda: float(rng.uniform(-0.4, 0.4))  # noqa: E731
    obstacle = None
    if kind == "one_handed":
        xt, yt = rng.uniform(0.60, 0.72), rng.uniform(-0.12, 0.05)
        xc, yc = rng.uniform(0.58, 0.72), yt + rng.uniform(0.18, 0.30)
    elif kind == "bimanual":
        xt, yt = rng.uniform(0.60, 0.72), rng.uniform(-0.30, -0.16)
        xc, yc = rng.uniform(0.58, 0.72), rng.uniform(0.10, 0.28)
    elif kind == "obstacle":
        # (the obstacle must not stand under the left hand's home, 0.20 m above the
        # table at y = +0.3: its footprint then ends at y <= 0.225)
        xt, yt = rng.uniform(0.62, 0.68), rng.uniform(-0.12, -0.07)
        xc, yc = xt + rng.uniform(-0.02, 0.02), yt + rng.uniform(0.40, 0.44)
        obstacle = [float(0.5 * (xt + xc)), float(0.5 * (yt + yc))]
    elif kind == "infeasible":
        xt, yt = rng.uniform(1.00, 1.12), rng.uniform(-0.10, 0.10)
        xc, yc = rng.uniform(0.62, 0.72), rng.uniform(0.10, 0.25)
    else:
        raise ValueError(f"unknown placement kind {kind!r}")
    return {"poses": {"red_block": [float(xc), float(yc), yaw()],
                      "green_block": [float(xt), float(yt), yaw()]}, "obstacle": obstacle}
