"""The aliased condition of container_emptying: the GMRa claim where its condition holds.

The paper's claim for GMRa (eq. (8)) over GMR (eq. (7)) is conditional: it should help when
*the same sensory input requires different actions* depending on the phase of the task. In
the paper's box it does not hold (the selected torques locate the ball and the teacher's
command is a function of the ball position), so the two policies tie there. This condition
makes it hold, in MultibodyPlant:

* **box** ``container_sill`` (``models/gen_container_aliased.py``): the paper's box with a
  6 mm sill across the floor in front of the hole; a resting ball cannot climb it at a
  human tilt, it hops it only with a run-up;
* **teacher** (:class:`~lfd_drake.partners.sill_teacher.SillTeacherLaw`): backs the ball up
  to the far wall, then tilts towards the hole so that it rolls back *through its own
  start* and hops the sill, then rolls it along the hole's wall -- the same ball position
  (the same wrench) with opposite commands;
* **learning**: as the paper's box (MI selection of ``n_features`` channels, an ergodic HMM
  of ``n_states`` states), on :data:`SILL_POSITIONS`' demonstrations;
* **evaluation**: GMRa, GMR and the teacher from the same random starts in the front of the
  box (:func:`aliased_start`), paired; plus the aliasing measure
  (:func:`~lfd_drake.learning.aliasing.conditional_spread`) on both boxes' demonstrations.
"""

# No `from __future__ import annotations`: yaml_load_typed reads AliasedConfig's real types.
from dataclasses import dataclass, field

import numpy as np

from lfd_drake.eval import stats
from lfd_drake.learning.aliasing import conditional_spread, opposed_share
from lfd_drake.seeds import rng

from .episode import SILL_STAGES, simulate, teacher_demo
from .models import ContainerModels, select_and_fit, stack

#: The box of this condition (a :data:`~lfd_drake.systems.stations.container.BOXES` name).
BOX = "container_sill"
#: Demonstrated initial positions in the front of the sill box (ball centre, box frame, m):
#: every |x| and depth, none against the back wall (where no back-up is needed).
SILL_POSITIONS = (
    (-0.075, -0.030), (-0.040, 0.000), (0.000, -0.020), (0.040, 0.010), (0.075, -0.030),
    (-0.060, -0.060), (0.060, -0.060), (0.000, 0.010), (-0.020, -0.050), (0.030, -0.040),
)
#: Random starts: x uniform in +-RANDOM_X, y uniform in RANDOM_Y (m): the front of the box,
#: up to 5 mm from the sill.
RANDOM_X, RANDOM_Y = 0.075, (-0.075, 0.012)
#: Neighbours and left-out window (ticks) of the aliasing measure.
SPREAD_K, SPREAD_WINDOW = 10, 10


@dataclass
class AliasedConfig:
    """Settings of the aliased condition (the sill box).

    Attributes:
        enabled: Teach and evaluate the condition (``False``: the paper's box only).
        positions: Ids (1-based) of :data:`SILL_POSITIONS` demonstrated.
        demos_per_position: Demonstrations per initial position.
        n_states: HMM states (the task has more phases than the paper's: back, run over
            the sill, along the wall, done).
        n_trials: Random starts run in closed loop by GMRa, GMR (and the teacher).
    """

    enabled: bool = True
    positions: list[int] = field(default_factory=lambda: list(range(1, 11)))
    demos_per_position: int = 3
    n_states: int = 6
    n_trials: int = 20

    def __post_init__(self):
        for p in self.positions:
            if not 1 <= p <= len(SILL_POSITIONS):
                raise ValueError(f"aliased.positions ids must lie in 1..{len(SILL_POSITIONS)}"
                                 f", got {p}")
        if self.demos_per_position < 1 or self.n_states < 2 or self.n_trials < 0:
            raise ValueError("aliased: need demos_per_position >= 1, n_states >= 2 and "
                             f"n_trials >= 0, got {self.demos_per_position}, "
                             f"{self.n_states}, {self.n_trials}")


def aliased_start(config, index: int) -> np.ndarray:
    """Random start ``index`` of the condition, from ``rng(random_seed, "aliased_start",
    index)`` (:func:`lfd_drake.seeds.rng`)."""
    gen = rng(config.random_seed, "aliased_start", index)
    return np.array([gen.uniform(-RANDOM_X, RANDOM_X), gen.uniform(*RANDOM_Y)])


# -------------------------------------------------------------------------- teach
def demo_task(config, pos_id: int, rep: int, seed: int):
    """One sill-box demonstration from :data:`SILL_POSITIONS` ``pos_id`` (jittered)."""
    from lfd_drake.partners.sill_teacher import SillTeacherParams

    return teacher_demo(config, "aliased_demonstration", SILL_POSITIONS, SillTeacherParams,
                        pos_id, rep, seed, box=BOX)


def teach(config, seed: int, progress: bool = True) -> ContainerModels:
    """The condition's demonstrations -> MI selection -> ergodic HMM -> GMRa."""
    from tqdm.auto import tqdm

    a = config.aliased
    tasks = [(p, r) for r in range(a.demos_per_position) for p in a.positions]
    demos = [demo_task(config, p, r, seed) for p, r in
             tqdm(tasks, desc="demonstrations (sill box)", disable=not progress, leave=False)]
    ok = [d for d in demos if d.success]
    if len(ok) < 2:
        raise RuntimeError(f"only {len(ok)} of {len(demos)} sill-box demonstrations emptied "
                           "the box")
    scores, selected, gmra = select_and_fit(ok, config.n_features, a.n_states,
                                            config.fit_seed)
    return ContainerModels(demos=ok, mi_scores=scores, selected=selected, gmra=gmra,
                           gmra_subset=gmra, gmra_loo=None, loo_train=[], loo_test=[],
                           n_demos_recorded=len(demos))


# ------------------------------------------------------------------------ metrics
def aliasing(models: ContainerModels) -> float:
    """The conditional spread of the teacher's joint velocities given the selected wrench
    channels over ``models``' demonstrations
    (:func:`~lfd_drake.learning.aliasing.conditional_spread`, k = :data:`SPREAD_K`, window
    :data:`SPREAD_WINDOW` ticks)."""
    x, y, lengths = stack(models.demos, models.selected)
    return conditional_spread(x, y, lengths, k=SPREAD_K, window=SPREAD_WINDOW)


def opposition(models: ContainerModels) -> float:
    """The share of opposed commands at the same input over ``models``' demonstrations
    (:func:`~lfd_drake.learning.aliasing.opposed_share`, the neighbours of
    :func:`aliasing`): the part of the aliasing where the actions really differ."""
    x, y, lengths = stack(models.demos, models.selected)
    return opposed_share(x, y, lengths, k=SPREAD_K, window=SPREAD_WINDOW)


def state_phases(models: ContainerModels) -> list[int]:
    """Each HMM state's teacher phase: the phase of the demonstration samples it holds
    most forward weight on (``alpha`` along every demonstration)."""
    g = models.gmra
    acc = {}
    for d in models.demos:
        _, alpha = g.predict_sequence(d.wrench[:, models.selected], return_alpha=True)
        for ph in np.unique(d.phase):
            acc[int(ph)] = acc.get(int(ph), 0.0) + alpha[d.phase == ph].sum(axis=0)
    phases = sorted(acc)
    return [phases[int(np.argmax([acc[p][i] for p in phases]))] for i in range(g.n_states)]


def metrics(config, rows: list[dict], models: ContainerModels) -> dict:
    """The condition's metrics from its trial rows (``aliased_index`` pairs the runs)."""
    lim = config.time_limit_s
    drivers = sorted({r["driver"] for r in rows}, key=("gmra", "gmr", "teacher").index)
    div = [r["divergence"] for r in rows if r["driver"] == "gmra" and "divergence" in r]
    parted = [d for d in div if d.get("t_s") is not None]
    return {
        "box": BOX,
        "n_trials": len({r["aliased_index"] for r in rows}),
        "n_demonstrations": len(models.demos),
        "n_states": models.gmra.n_states,
        "selected_features": _channels(models.selected),
        "success_rate": {d: stats.success_rate(rows, d) for d in drivers},
        "mean_time_to_empty_s": {d: stats.mean_success_time(rows, d) for d in drivers},
        "time_to_empty_s_quantiles": {d: stats.time_quantiles(rows, d, lim) for d in drivers},
        "paired_time_to_empty": stats.paired_comparison(rows, "aliased_index", lim, "gmra",
                                                        "gmr"),
        "reached_back_wall": {d: _share(rows, d, "reached_back_wall") for d in drivers},
        "hopped_sill": {d: _share(rows, d, "hopped_sill") for d in drivers},
        "divergence": {
            "n_parted": len(parted), "n_pairs": len(div),
            "median_t_s": float(np.median([d["t_s"] for d in parted])) if parted else None,
            "stage_gmra": {s: sum(d["stage_a"] == s for d in parted) for s in SILL_STAGES},
            "stage_gmr": {s: sum(d["stage_b"] == s for d in parted) for s in SILL_STAGES}},
        "state_phases": state_phases(models) if models.demos else None,
    }


def _share(rows, driver, key):
    sel = [bool(r[key]) for r in rows if r["driver"] == driver and key in r]
    return float(np.mean(sel)) if sel else None


def _channels(selected) -> list[str]:
    from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS

    return [WRENCH_CHANNELS[i] for i in selected]


def alpha_traces(config, models: ContainerModels, seed: int = 0, position_id: int = 2):
    """GMRa and GMR from :data:`SILL_POSITIONS` ``position_id`` (the same seed), for the
    alpha-trace figure: ``{driver: Demo}`` (``extra["alpha"]``: GMRa's forward variable, or
    GMR's weights; ``extra["ball_trace"]``)."""
    xy = SILL_POSITIONS[position_id - 1]
    return {d: simulate(config, driver=d, start_xy=xy, seed=seed, models=models, box=BOX)
            for d in ("gmra", "gmr")}
