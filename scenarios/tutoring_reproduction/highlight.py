"""Linked objects through the robot's saliency: before the command the tutor points at the
target block, then at the block to move, and the robot's attention (part 1's
:class:`~lfd_drake.learning.tutoring.attention.Attention`, eq. (7) and the saliency with
decay and hysteresis) ranks the objects; the two most salient blocks are the roles the
primitive refers to (carried = most salient, target = second).

The tutor's gestures are the planned script of part 1's tutor
(:func:`~lfd_drake.partners.tutor.plan_demonstration` with ``point`` actions), its head
and palms observed at 30 Hz with the tracker's hand and head noise
(:class:`~lfd_drake.learning.tutoring.tracker_errors.TrackerParams`); the blocks stand
still on the robot's side of the table (their memory poses are the placement; the stick
is not in the reproduction scene: NaN pose, no confidence). Kinematic only -- the tutor
is not simulated in the reproduction's plant (documented simplification).
"""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.tutoring.attention import Attention, AttentionParams
from lfd_drake.learning.tutoring.tracker_errors import TrackerParams
from lfd_drake.partners.tutor import OBJECTS, Placement, TutorParams, plan_demonstration

__all__ = ["BLOCK_NAMES", "highlight_ranking"]

BLOCK_NAMES = ("red_block", "green_block")
#: The head pose the robot holds while watching the tutor (pan, tilt).
WATCH_HEAD = (0.0, 0.3)


def highlight_ranking(poses: dict, highlighted, params: TutorParams,
                      rng: np.random.Generator, *, rate_hz: float = 30.0,
                      attention: AttentionParams | None = None,
                      tracker: TrackerParams | None = None) -> dict:
    """The ranking the robot's attention computes after the tutor's highlights.

    Args:
        poses: Block name -> ``[x, y, yaw]`` on the table.
        highlighted: Objects pointed at, in order (the last one is meant to be carried).
        params: The tutor.
        rng: The tutor's generator (script variability and tracking noise).

    Returns:
        ``{"ranking": [block index (0 red, 1 green) most salient first],
        "carried", "target", "saliency": final saliency of the blocks, "t_s"}``.
    """
    tracker = tracker if tracker is not None else TrackerParams()
    att = Attention(attention if attention is not None else AttentionParams(),
                    period=1.0 / rate_hz, n_objects=len(OBJECTS))
    pl = Placement(poses={**{n: [float(v) for v in poses[n]] for n in BLOCK_NAMES},
                          "stick": [0.0, 0.0, 0.0]})
    script = plan_demonstration(params, pl, [("point", o) for o in highlighted], rng,
                                end_rest_s=0.3)
    from lfd_drake.partners.tutor import arm_geometry

    head = arm_geometry(params.height_m, script.base_xy)["head"]
    obj = np.full(4 * len(OBJECTS), np.nan)
    for k, n in enumerate(OBJECTS):
        if n in BLOCK_NAMES:
            obj[4 * k:4 * k + 4] = pl.pose_xyzyaw(n)
    conf = np.array([1.0 if n in BLOCK_NAMES else 0.0 for n in OBJECTS])
    f = np.zeros(2 * len(OBJECTS))
    state = att.initial_state()
    t = 0.0
    while t <= script.duration_s:
        tutor = np.concatenate([head + rng.normal(0.0, tracker.sigma_head_m, 3)] + [
            script.palm_target(h, t)[0] + rng.normal(0.0, tracker.sigma_hand_m, 3)
            for h in ("right", "left")])
        state = att.update(state, obj, conf, tutor, f, WATCH_HEAD)
        t += 1.0 / rate_hz
    ranking = [int(r) for r in att.ranking(state)]
    blocks = [OBJECTS[r] for r in ranking if OBJECTS[r] in BLOCK_NAMES]
    sal = att.saliency(state)
    return {"ranking": [BLOCK_NAMES.index(b) for b in blocks], "carried": blocks[0],
            "target": blocks[1],
            "saliency": [float(sal[OBJECTS.index(b)]) for b in BLOCK_NAMES],
            "t_s": float(script.duration_s)}
