"""tutoring_reproduction: learn a stacking movement from a tutor, reproduce it anywhere.

Part 2 of the interactive-tutoring seed (003, §II-B, §II-C, §IV-B/C, Figs. 5-6); read top
to bottom as the experiment (paper <-> code: docs/scenarios/tutoring_reproduction.md):

* **tutor** (:mod:`lfd_drake.partners.tutor`, part 1): each of ``n_tutors`` simulated
  tutors stacks a block onto the other ``demos_per_tutor`` times, one-handed, in part 1's
  physics scene, after pointing at the target and at the block; part 1's perception
  (tracker, object memory, nearest-point segmentation, saliency) gives the carry segments
  and the roles (:mod:`.perceive`); ground truth only scores them. The high-variance set
  replaces ``high_demos`` of them by demonstrations carried high.
* **learning** (:mod:`lfd_drake.learning.primitives`): the carried block relative to the
  target (task space, observation memory) -> DTW to the medoid (dtaidistance) -> GMM on
  (time, task space) with BIC -> GMR mean and covariance: one primitive per tutor and set.
* **station** (:func:`~lfd_drake.systems.stations.tutoring_reproduction.MakeReproductionStation`):
  Baxter with a pan-tilt head in part 1's scene (``add_tutoring_scene`` without the
  stick), optionally the yellow obstacle, weld grasp constraints switched by the episode
  loop.
* **robot**: the tutor highlights the target, then the block to move; the robot's
  saliency ranks them (linked objects, :mod:`.highlight`); the tutor's posture command
  (right hand up: one hand, both hands: two) ->
  sequence layer -> attractor planner (variance-weighted or uniform similarity, collisions,
  reach; infeasibility prediction; asks the tutor, who says "try anyway") -> differential
  IK executor -> joint PD (:mod:`.episode`).
* **evaluation**: per tutor ``n`` new placements one-handed and bimanual, the linked
  placements (the green block highlighted instead: green carried onto red), the obstacle
  placements (two demonstration sets x two weightings, paired), the out-of-reach
  placements; metrics in :mod:`.analysis`, report and figures in :mod:`.report`.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import analysis, report
from .episode import Handles, build_diagram, simulate  # noqa: F401 (contract)
from .models import ReproductionModels

NAME = "tutoring_reproduction"
SUMMARY = ("tutoring part 2: DTW+GMM primitive, attractor optimisation, one-handed -> "
           "bimanual stacking, obstacle from variance")
DEFAULT_TRIALS = 20
QUICK_TRIALS = 1


@dataclass
class OptimizerParams:
    """:class:`~lfd_drake.learning.primitives.attractor.AttractorOptimizer` settings
    (``finger_sphere``, ``hand_sphere``: ``[dx, dy, dz, r]`` of the fingers around and the
    hand above a block held from the top, checked against the obstacle;
    ``restart_lifts``: heights of the lifted restarts while a plan still collides)."""

    n_attractors: int = 20
    stiffness: float = 100.0
    similarity_weight: float = 1.0
    collision_weight: float = 1e5
    kinematics_weight: float = 1e5
    object_radius: float = 0.025
    variance_floor: float = 0.002
    collision_tolerance: float = 0.005
    max_iter: int = 200
    finger_sphere: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.02, 0.06])
    hand_sphere: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.10, 0.07])
    restart_lifts: list[float] = field(default_factory=lambda: [0.1, 0.2, 0.3])

    def kwargs(self) -> dict:
        d = dataclasses.asdict(self)
        d["extra_spheres"] = [d.pop("finger_sphere"), d.pop("hand_sphere")]
        return d


@dataclass
class Config:
    """Settings (defaults: ``default.yaml``; quick: ``quick.yaml``).

    Attributes:
        time_step_s: Plant step (SAP; hydroelastic blocks).
        control_period_s: Sequence layer, planner and differential IK period.
        check_period_s: Episode loop step (grasp constraints, contacts, state log).
        log_period_s: Logger period.
        robot_model: ``baxter_head_tilt`` (or ``baxter``).
        n_tutors, demos_per_tutor: Tutors and one-handed demonstrations each.
        high_demos: Demonstrations carried high in the second set (of demos_per_tutor).
        high_path_height_m: Range of their carry height above the straight line.
        noise_m, noise_yaw: Tracking noise of the demonstrations.
        demo_source: ``perception`` (part 1's tracker, segmentation and saliency on
            demonstrations simulated in the physics scene, :mod:`.perceive`) or
            ``ground_truth`` (the tutor scripts' carry segments with ``noise_m`` /
            ``noise_yaw``, :mod:`.demos`).
        demo_time_step_s: Plant step of the demonstration scene (part 1's).
        n_components: GMM components; 0 = chosen by BIC over ``bic_candidates``.
        n_steps: Samples of the GMR mean/covariance table (and of the plan).
        obstacle_per_tutor, linked_per_tutor, infeasible_per_tutor: Placements per tutor
            of those batches
            (the reproduction batches take ``--trials`` placements per tutor).
        time_limit_s, final_hold_s: Episode limit; time kept after the robot is home.
        rest_s, tol_xy_m, tol_yaw_deg: Success: the carried block rests on the target
            for ``rest_s`` with its centre within ``tol_xy_m`` and yaw within
            ``tol_yaw_deg`` (modulo a quarter turn).
        table_top_z: Table height (m).
        optimizer: :class:`OptimizerParams`.
    """

    time_step_s: float = 0.01
    control_period_s: float = 0.02
    check_period_s: float = 0.02
    log_period_s: float = 0.05
    robot_model: str = "baxter_head_tilt"
    n_tutors: int = 5
    demos_per_tutor: int = 5
    high_demos: int = 2
    high_path_height_m: list[float] = field(default_factory=lambda: [0.28, 0.34])
    noise_m: float = 0.002
    noise_yaw: float = 0.01
    demo_source: str = "perception"
    demo_time_step_s: float = 0.004
    n_components: int = 0
    bic_candidates: list[int] = field(default_factory=lambda: [2, 3, 4, 5, 6, 7, 8])
    n_steps: int = 100
    obstacle_per_tutor: int = 4
    linked_per_tutor: int = 2
    infeasible_per_tutor: int = 2
    time_limit_s: float = 30.0
    final_hold_s: float = 1.2
    rest_s: float = 1.0
    tol_xy_m: float = 0.015
    tol_yaw_deg: float = 10.0
    table_top_z: float = 0.90
    optimizer: OptimizerParams = field(default_factory=OptimizerParams)

    @classmethod
    def quick(cls) -> "Config":
        from lfd_drake.scenario import load_quick

        return load_quick(cls)

    def __post_init__(self):
        if self.n_tutors < 1 or self.demos_per_tutor < 2:
            raise ValueError("need n_tutors >= 1 and demos_per_tutor >= 2, got "
                             f"{self.n_tutors}, {self.demos_per_tutor}")
        if not 0 <= self.high_demos <= self.demos_per_tutor:
            raise ValueError(f"high_demos must be in [0, {self.demos_per_tutor}], got "
                             f"{self.high_demos}")
        if not 0 < self.time_step_s <= self.control_period_s:
            raise ValueError("need 0 < time_step_s <= control_period_s")
        if self.demo_source not in ("perception", "ground_truth"):
            raise ValueError("demo_source must be 'perception' or 'ground_truth', got "
                             f"{self.demo_source!r}")
        if self.n_components < 0:
            raise ValueError(f"n_components must be >= 0 (0 = BIC), got {self.n_components}")


Models = ReproductionModels


# -------------------------------------------------------------------------- teach
def learn(config: Config, demos) -> object:
    """The primitive of one set of demonstrations (DTW + GMM/BIC + GMR)."""
    from lfd_drake.learning.primitives.primitive import MovementPrimitive
    from lfd_drake.learning.primitives.taskspace import ObservationMemory

    memory = ObservationMemory(yaw_period=np.pi / 2)
    for d in demos:
        memory.add(d.carried, d.target, d.t)
    prim = MovementPrimitive(n_components=config.n_components or "bic",
                             bic_candidates=tuple(config.bic_candidates),
                             n_steps=config.n_steps, random_state=0)
    return prim.fit(memory.trajectories, durations=[float(d.t[-1]) for d in demos]), \
        memory.trajectories


def teach(config: Config, seed: int, progress: bool = True) -> ReproductionModels:
    """Each tutor demonstrates; one primitive per tutor from each demonstration set.

    ``demo_source: perception`` (default): the demonstrations are the carry segments
    part 1's perception finds in the physics scene (:mod:`.perceive`); the primitive fitted
    to the ground-truth carries of the same runs is kept only for the comparison in
    ``models.perception``. ``ground_truth``: the script's carry segments (:mod:`.demos`).
    """
    from lfd_drake.partners.tutor import TutorParams
    from lfd_drake.seeds import rng as named_rng

    from .perceive import compare_primitives
    from .teaching import teach_ground_truth, teach_perceived, usable

    models = ReproductionModels(primitives=[], primitives_high=[])
    for i in range(config.n_tutors):
        params = TutorParams.sample(named_rng(seed, "tutor", i))
        info = None
        if config.demo_source == "ground_truth":
            sets = teach_ground_truth(config, params, i, seed)
            ordinary, high = sets["ordinary"], sets["high"]
        else:
            perceived, perceived_high, summaries = teach_perceived(config, params, i, seed,
                                                                    progress)
            ordinary, high = usable(perceived), usable(perceived_high)
            if len(ordinary) < 2 or len(high) < 2:
                raise RuntimeError(f"tutor {i}: perception kept {len(ordinary)} / "
                                   f"{len(high)} demonstrations, need 2")
            truth, _ = learn(config, usable(perceived, truth=True))
            info = {"demonstrations": summaries, "n_used": len(ordinary),
                    "n_used_high": len(high)}
        start = time.perf_counter()
        prim, rel = learn(config, ordinary)
        models.learn_s.append(time.perf_counter() - start)
        prim_h, rel_h = learn(config, high)
        if info is not None:
            info["versus_ground_truth"] = compare_primitives(prim, truth)
            models.perception.append(info)
        models.primitives.append(prim)
        models.primitives_high.append(prim_h)
        models.demos.append(rel)
        models.demos_high.append(rel_h)
        models.tutors.append(dataclasses.asdict(params))
    return models


# ------------------------------------------------------------------------- trials
def _row(run, **tags) -> dict:
    return {**tags, **analysis.run_row(run)}


def _placement(seed: int, kind: str) -> dict:
    from lfd_drake.seeds import rng as named_rng

    from .demos import sample_reproduction

    return sample_reproduction(named_rng(seed, "placement"), kind)


def _tutor(config: Config, trial_id: int, per_tutor: int) -> int:
    return (trial_id // max(per_tutor, 1)) % config.n_tutors


def _roles(models, i: int, placement: dict, seed: int, carried: str = "red_block") -> dict:
    """The tutor points at the target, then at ``carried``; the robot's saliency ranks."""
    from lfd_drake.partners.tutor import TutorParams
    from lfd_drake.seeds import rng as named_rng

    from .highlight import highlight_ranking

    target = "green_block" if carried == "red_block" else "red_block"
    return highlight_ranking(placement["poses"], [target, carried],
                             TutorParams(**models.tutors[i]), named_rng(seed, "highlight"))


def _linked(run, roles: dict, carried: str = "red_block") -> dict:
    return {"ranking": roles["ranking"], "roles_correct": roles["carried"] == carried,
            "moved_intended": run.plan is not None and run.plan.carried == carried}


def _reproduction_trial(config: Config, models, trial_id: int, seed: int, mode: str) -> dict:
    i = trial_id % config.n_tutors
    pl = _placement(seed, mode)
    roles = _roles(models, i, pl, seed)
    run = simulate(config, models, placement=pl, mode=mode,
                   primitive=models.primitives[i], ranking=roles["ranking"])
    return _row(run, tutor=i, batch=mode, **_linked(run, roles))


def one_handed_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Right hand up: reproduce with one hand at a new placement."""
    return _reproduction_trial(config, models, trial_id, seed, "one_handed")


def bimanual_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Both hands up: one block in each hand, the task-space relation unchanged."""
    return _reproduction_trial(config, models, trial_id, seed, "bimanual")


def linked_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Linked objects: the tutor highlights the green block instead; the same primitive
    should now carry green onto red (no new primitive)."""
    i = trial_id % config.n_tutors
    pl = _placement(seed, "one_handed")
    roles = _roles(models, i, pl, seed, carried="green_block")
    run = simulate(config, models, placement=pl, mode="one_handed",
                   primitive=models.primitives[i], ranking=roles["ranking"])
    return _row(run, tutor=i, batch="linked", **_linked(run, roles, "green_block"))


def obstacle_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """The obstacle on the straight path: two demonstration sets x two weightings."""
    i = trial_id % config.n_tutors
    pl = _placement(seed, "obstacle")
    roles = _roles(models, i, pl, seed)
    runs = []
    for demos, prims in (("high_variance", models.primitives_high),
                         ("ordinary", models.primitives)):
        for weighting in ("variance", "uniform"):
            run = simulate(config, models, placement=pl, mode="one_handed",
                           primitive=prims[i], weighting=weighting, ranking=roles["ranking"])
            runs.append(_row(run, tutor=i, demos=demos, weighting=weighting,
                             **_linked(run, roles)))
    return {"runs": runs}


def infeasible_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """The target out of reach: predicted? and, told to try anyway, what happens."""
    i = trial_id % config.n_tutors
    pl = _placement(seed, "infeasible")
    roles = _roles(models, i, pl, seed)
    run = simulate(config, models, placement=pl, mode="one_handed",
                   primitive=models.primitives[i], decision=2, ranking=roles["ranking"])
    return _row(run, tutor=i, batch="infeasible", **_linked(run, roles))


BATCHES = {"one_handed": one_handed_trial, "bimanual": bimanual_trial,
           "linked": linked_trial,
           "obstacle": obstacle_trial, "infeasible": infeasible_trial}


# -------------------------------------------------------------------- run / evaluate
def run_episode(config: Config, models: ReproductionModels, seed: int, out_dir: Path,
                record: bool) -> dict:
    """The interaction cycle of experiment 2, recorded: both hands up -> grasp both ->
    (prediction; asking the tutor if too difficult) -> stack -> release -> retreat."""
    from .demos import sample_reproduction

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    from lfd_drake.seeds import rng as named_rng

    pl = sample_reproduction(named_rng(seed, "episode"), "bimanual")
    roles = _roles(models, 0, pl, seed)
    kw = dict(placement=pl, mode="bimanual", primitive=models.primitives[0],
              ranking=roles["ranking"])
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(1.9, -0.9, 1.7), target_xyz=(0.65, 0.0, 0.95)) as rec:
            run = simulate(config, models, recording=rec, **kw)
            rec.save(out_dir / "recording.html")
    else:
        run = simulate(config, models, **kw)
    figs = report.figure_demonstrations(models, out_dir / "fig_demonstrations.png")
    figs += report.figure_episode(run, out_dir / "fig_episode.png")
    metrics = analysis.primitive_metrics(models)
    metrics.update({"episode": {**analysis.run_row(run), "ranking": roles["ranking"]},
                    "figures": figs,
                    "model_files": models.save(out_dir)})
    return metrics


def evaluate(config: Config, models: ReproductionModels, ctx):
    """Reproduction (one-handed, bimanual), obstacle and out-of-reach batches."""
    from lfd_drake.eval.report import Report

    out = Path(ctx.out_dir)
    n = int(ctx.n_trials or DEFAULT_TRIALS) * config.n_tutors
    outs = {}
    for batch, count in (("one_handed", n), ("bimanual", n),
                         ("linked", config.linked_per_tutor * config.n_tutors),
                         ("obstacle", config.obstacle_per_tutor * config.n_tutors),
                         ("infeasible", config.infeasible_per_tutor * config.n_tutors)):
        outs[batch] = ctx.run(BATCHES[batch], config, count, batch=batch, models=models,
                              desc=batch) if count else []
    rows = {b: [o.metrics for o in v if o.ok] for b, v in outs.items()}
    rows["obstacle"] = [r for m in rows["obstacle"] for r in m["runs"]]
    metrics = analysis.evaluation_metrics(config, models, rows)
    figs = report.figure_demonstrations(models, out / "fig_demonstrations.png")
    figs += report.figure_obstacle(config, models, out / "fig_obstacle.png", metrics)
    figs += report.figure_rates(metrics, out / "fig_success.png")
    metrics["model_files"] = models.save(out)
    return Report(metrics=metrics, markdown=markdown(config, metrics), figures=figs,
                  outcomes=[o for v in outs.values() for o in v])


def markdown(config: Config, metrics: dict) -> str:
    """The body of ``report.md`` from a report's metrics."""
    return report.markdown(config, metrics)
