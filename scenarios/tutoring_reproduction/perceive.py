"""Teaching through the robot's eyes: a tutor demonstrates in the physics scene and part 1's
perception turns what the robot sees into the demonstrations of the primitive.

One demonstration (:func:`perceive_demonstration`):

1. The tutor (:mod:`lfd_drake.partners.tutor`) points at the target block, then at the
   block to move, then stacks that block onto the target (the stick lies out of the way
   at :data:`STICK_PARKED`; program
   ``[("point", dst), ("point", src), ("stack", "src:dst")]``): the highlights tell the
   robot which objects matter (§III-D), as the paper's tutor does.
2. The tutoring station with the robot's perception
   (:func:`lfd_drake.scenarios.interactive_tutoring.episode.build_diagram`: tracker with
   noise, latency, misses and occlusion -> object memory -> tutor model filter ->
   hand-object segmentation with nearest points -> saliency) is simulated
   (:func:`~lfd_drake.systems.stations.tutoring.run_demonstration`).
3. **Roles from saliency**: at the middle of the longest detected hand-object segment,
   the most salient object is the carried one, the second most salient the target
   (linked objects, §II-B).
4. **Segment from the segmenter**: the demonstration is the longest detected segment on
   the carried object; its trajectory is the object memory's filtered pose of the carried
   object over that segment; the target's pose is the memory's median over the segment.

The ground truth (the script's carry interval and the simulator's true object poses over
it) is kept beside it only to score the perception and to fit the ground-truth primitive
the perceived one is compared with (:func:`compare_primitives`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lfd_drake.partners.tutor import OBJECTS, TutorParams, plan_demonstration, sample_placement

__all__ = ["PerceivedDemonstration", "compare_primitives", "perceive_demonstration",
           "perception_config"]

#: Shortest perceived segment kept as a demonstration (samples at 30 Hz).
MIN_SAMPLES = 6
#: Where the stick lies during the stacking demonstrations: along x at the table's side,
#: away from every shoulder-hand ray of the tutor reaching or pointing at the blocks.
#: Measured with part 1's default placement (the stick across the robot's half): a reach
#: for a block "pointed" at the stick behind it, its saliency passed the target's and it
#: became the target of the task space.
STICK_PARKED = (1.10, 0.50, 0.0)


@dataclass
class PerceivedDemonstration:
    """One demonstration as the robot perceived it, with its ground truth.

    Attributes:
        t, carried, target: The perceived demonstration (times from 0, ``(T, 4)`` carried
            memory poses, ``(4,)`` target pose); None when nothing usable was perceived.
        carried_name, target_name: Roles from the saliency ranking.
        t_gt, carried_gt, target_gt: The same from the ground truth (true poses over the
            script's carry interval).
        truth_carried, truth_target: The script's roles.
        roles_correct: Perceived roles equal the script's.
        segment, segment_gt: ``(t_start, t_end)`` perceived / true carry interval.
        boundary_s: Mean absolute start/end error of the perceived segment (s).
        path_height_m: The tutor's carry height for this demonstration.
        wall_s: Simulation wall time.
    """

    t: np.ndarray | None
    carried: np.ndarray | None
    target: np.ndarray | None
    carried_name: str | None
    target_name: str | None
    t_gt: np.ndarray
    carried_gt: np.ndarray
    target_gt: np.ndarray
    truth_carried: str
    truth_target: str
    roles_correct: bool
    segment: tuple | None
    segment_gt: tuple
    boundary_s: float | None
    path_height_m: float
    wall_s: float

    @property
    def ok(self) -> bool:
        return self.t is not None

    def summary(self) -> dict:
        return {"ok": self.ok, "roles_correct": bool(self.roles_correct),
                "carried": self.carried_name, "target": self.target_name,
                "truth": [self.truth_carried, self.truth_target],
                "segment": list(self.segment) if self.segment else None,
                "segment_gt": list(self.segment_gt), "boundary_s": self.boundary_s,
                "path_height_m": self.path_height_m, "wall_s": self.wall_s}


def perception_config(time_step_s: float = 0.004):
    """Part 1's configuration (its perception constants, chosen a priori) at ``time_step_s``."""
    from lfd_drake.scenarios.interactive_tutoring import Config as TutoringConfig

    return replace(TutoringConfig(), time_step_s=float(time_step_s))


def _segments(t, active, k: int) -> list[tuple[float, float, int, int]]:
    """Detected segments ``(t0, t1, i0, i1)`` of object ``k`` by either hand (indices into
    ``t``, ``i1`` exclusive)."""
    n = len(OBJECTS)
    out = []
    for h in range(2):
        on = np.asarray(active)[:, h * n + k] > 0.5
        i = 0
        while i < len(on):
            if on[i]:
                j = i
                while j < len(on) and on[j]:
                    j += 1
                out.append((float(t[i]), float(t[min(j, len(t) - 1)]), i, j))
                i = j
            else:
                i += 1
    return out


def perceive_demonstration(params: TutorParams, rng: np.random.Generator, *,
                           path_height_m: float | None = None, config=None,
                           seed: int | None = None) -> PerceivedDemonstration:
    """Simulate one stacking demonstration and perceive it (module docstring).

    Args:
        params: The tutor.
        rng: The tutor's generator (placement, variability; the tracker's seed).
        path_height_m: Override of the tutor's carry height for this demonstration.
        config: Part 1's configuration (:func:`perception_config`).
        seed: The tracker's seed (default: drawn from ``rng``).
    """
    from lfd_drake.scenarios.interactive_tutoring.episode import build_diagram
    from lfd_drake.systems.stations.tutoring import run_demonstration

    config = config if config is not None else perception_config()
    placement = sample_placement(rng)
    placement.poses["stick"] = list(STICK_PARKED)
    src = max(("red_block", "green_block"), key=lambda n: placement.poses[n][1])
    dst = "green_block" if src == "red_block" else "red_block"
    p = params if path_height_m is None else replace(params, path_height_m=path_height_m)
    script = plan_demonstration(p, placement, [("point", dst), ("point", src),
                                               ("stack", f"{src}:{dst}")], rng)
    seed = int(rng.integers(2**31)) if seed is None else int(seed)
    diagram, h = build_diagram(config, script=script, seed=seed)
    ports = {k: h.ports[k] for k in ("objects_true", "memory_poses", "ranking",
                                     "active_nearest")}
    log = run_demonstration(diagram, h.station, ports=ports)
    t, s = log.t, log.streams
    # ground truth: the script's stack carry, the simulator's true poses over it
    t0, t1, obj, _, _ = next(c for c in script.carries if c[4] == "stack")
    ks, kd = OBJECTS.index(obj), OBJECTS.index(dst)
    gt = (t >= t0) & (t <= t1)
    carried_gt = s["objects_true"][gt, 4 * ks:4 * ks + 4]
    target_gt = s["objects_true"][np.argmax(gt), 4 * kd:4 * kd + 4]
    t_gt = t[gt] - t[gt][0]
    base = dict(t_gt=t_gt, carried_gt=carried_gt, target_gt=target_gt, truth_carried=obj,
                truth_target=dst, segment_gt=(float(t0), float(t1)),
                path_height_m=float(p.path_height_m), wall_s=float(log.wall_s))
    # perception: the longest detected segment of any object; roles from the ranking
    segs = [(b - a, a, b, i0, i1, k) for k in range(len(OBJECTS))
            for a, b, i0, i1 in _segments(t, s["active_nearest"], k)]
    if not segs:
        return PerceivedDemonstration(t=None, carried=None, target=None, carried_name=None,
                                      target_name=None, roles_correct=False, segment=None,
                                      boundary_s=None, **base)
    _, a, b, i0, i1, _ = max(segs)
    ranking = [int(r) for r in s["ranking"][(i0 + i1) // 2]]
    kc, kt = ranking[0], ranking[1]
    mine = [sg for sg in segs if sg[5] == kc]
    carried_name, target_name = OBJECTS[kc], OBJECTS[kt]
    roles = carried_name == obj and target_name == dst
    if not mine or max(mine)[4] - max(mine)[3] < MIN_SAMPLES:
        return PerceivedDemonstration(t=None, carried=None, target=None,
                                      carried_name=carried_name, target_name=target_name,
                                      roles_correct=roles, segment=None, boundary_s=None,
                                      **base)
    _, a, b, i0, i1, _ = max(mine)
    mem = s["memory_poses"]
    carried = mem[i0:i1, 4 * kc:4 * kc + 4]
    target = np.median(mem[i0:i1, 4 * kt:4 * kt + 4], axis=0)
    boundary = 0.5 * (abs(a - t0) + abs(b - t1)) if carried_name == obj else None
    return PerceivedDemonstration(t=t[i0:i1] - t[i0], carried=carried, target=target,
                                  carried_name=carried_name, target_name=target_name,
                                  roles_correct=roles, segment=(a, b), boundary_s=boundary,
                                  **base)


def compare_primitives(perceived, truth) -> dict:
    """How the primitive learned from perceived segments differs from the ground-truth one:
    RMSE of the GMR means over normalised time (position in m, relative yaw in deg), the
    end-point difference (m) and the mean GMR standard deviation of each (m)."""
    a, b = np.asarray(perceived.mean_), np.asarray(truth.mean_)
    d = a - b
    return {"mean_rmse_m": float(np.sqrt(np.mean(np.sum(d[:, :3] ** 2, axis=1)))),
            "mean_rmse_yaw_deg": float(np.degrees(np.sqrt(np.mean(d[:, 3] ** 2)))),
            "end_error_m": float(np.linalg.norm(d[-1, :3])),
            "std_m_perceived": float(np.mean(perceived.std_()[:, :3])),
            "std_m_truth": float(np.mean(truth.std_()[:, :3]))}
