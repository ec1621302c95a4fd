"""Teaching helpers of tutoring_reproduction: the two sources of demonstrations."""

from __future__ import annotations

__all__ = ["Demo", "teach_ground_truth", "teach_perceived", "usable"]


def teach_ground_truth(config, params, i: int, seed: int) -> dict:
    """The script-based demonstrations (no physics, no perception): ``demo_source:
    ground_truth``."""
    from lfd_drake.seeds import rng as named_rng

    from .demos import demonstrate

    sets = {}
    for kind in ("ordinary", "high"):
        g = named_rng(seed, "demonstrations", kind, i)
        high = set(g.choice(config.demos_per_tutor, config.high_demos, replace=False)) \
            if kind == "high" else set()
        sets[kind] = [demonstrate(params, g, noise_m=config.noise_m,
                                  noise_yaw=config.noise_yaw,
                                  path_height_m=float(g.uniform(*config.high_path_height_m))
                                  if j in high else None)
                      for j in range(config.demos_per_tutor)]
    return sets


def teach_perceived(config, params, i: int, seed: int, progress: bool) -> tuple:
    """Demonstrations in the physics scene, perceived by part 1's chain (:mod:`.perceive`).

    The high-variance set is the ordinary set with ``high_demos`` of its demonstrations
    replaced by demonstrations carried high (so both sets share the others). Returns the
    two sets of perceived demonstrations, the ground-truth ordinary set and the per
    demonstration summaries."""
    from lfd_drake.seeds import rng as named_rng

    from .perceive import perceive_demonstration, perception_config

    pconf = perception_config(config.demo_time_step_s)
    g = named_rng(seed, "demonstrations", "perceived", i)
    high = [int(j) for j in g.choice(config.demos_per_tutor, config.high_demos,
                                     replace=False)]
    runs = {}
    for key in [("ordinary", j) for j in range(config.demos_per_tutor)] + \
            [("high", j) for j in high]:
        gj = named_rng(seed, "demonstration", key[0], i, key[1])
        height = float(gj.uniform(*config.high_path_height_m)) if key[0] == "high" else None
        runs[key] = perceive_demonstration(params, gj, path_height_m=height, config=pconf)
        if progress:
            print(f"  tutor {i} demonstration {key[0]} {key[1]}: "
                  f"{'perceived' if runs[key].ok else 'not perceived'} "
                  f"({runs[key].wall_s:.0f} s)", flush=True)
    ordinary = [runs[("ordinary", j)] for j in range(config.demos_per_tutor)]
    high_set = [runs[("high", j)] if j in high else ordinary[j]
                for j in range(config.demos_per_tutor)]
    return ordinary, high_set, [d.summary() | {"set": k[0], "index": k[1]}
                                for k, d in runs.items()]


class Demo:
    """The fields :func:`learn` reads, from a perceived demonstration or its truth."""

    def __init__(self, t, carried, target):
        self.t, self.carried, self.target = t, carried, target


def usable(perceived, truth: bool = False) -> list:
    if truth:
        return [Demo(d.t_gt, d.carried_gt, d.target_gt) for d in perceived]
    return [Demo(d.t, d.carried, d.target) for d in perceived if d.ok]
