"""container_emptying: a robot empties a box blindly, from force/torque alone (HMM + GMRa).

The experiment, read top to bottom (paper <-> code map: docs/scenarios/container_emptying.md):

* **station** (:func:`~lfd_drake.systems.stations.container.MakeContainerStation`): the
  6-DOF arm ``arm6`` holds the ``container`` (a 0.2 m box with a 5 cm hole in its floor
  against the middle of the +y wall) on its upward flange; a free ``ball`` rolls inside.
  F/T sensor (noise, vibration, dropouts) -> mass compensation -> Butterworth low-pass;
  joint-velocity commands are integrated into the PD reference, with gravity feed-forward.
* **teacher** (:class:`~lfd_drake.systems.partners.haptic_teacher.HapticTeacher`) sees the
  ball, feels the wrench, brings the ball to the hole's wall and rolls it along the wall
  into the hole (two solution branches). ``demos_per_position`` demonstrations from each
  of the paper's 10 initial positions, sampled at the 100 Hz control rate.
* **learning**: mutual information ranks the six wrench channels against the joint
  velocities and keeps two; an ergodic Gaussian HMM on ``d = (T_sel, omega)`` becomes the
  GMRa policy (eq. (8), ``GMRaPolicy``); GMR (eq. (7), ``GMRPolicy``) is the baseline.
* **evaluation**: leave-one-out per initial position, then closed loop from the trained
  positions, random ones and starts near the floor centre (the ambiguous reading), each
  run by GMRa, GMR and (``teacher_reference``) the teacher from the same start with the
  same seed; metrics in :mod:`.analysis`, report and figures in :mod:`.report`.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfd_drake.partners.haptic_teacher import TeacherParams

from . import aliased, analysis, report
from .aliased import AliasedConfig
from .analysis import centre_position, leave_one_out, random_position, target_verdict
from .episode import (  # noqa: F401 (contract)
    Demo,
    Handles,
    build_diagram,
    closed_loop_row,
    paired_runs,
    simulate,
    teacher_demo,
)
from .models import ContainerModels, select_and_fit
from .models import stack as _stack

NAME = "container_emptying"
SUMMARY = "force-only container emptying: ergodic HMM + GMRa policy from F/T demonstrations"
DEFAULT_TRIALS = 40
QUICK_TRIALS = 2

#: The paper's 10 initial positions along the box edges (ball centre, container frame, m).
#: 1-4 lie on the -y wall, 5-7 on the -x wall, 8 on the +x wall, 9 on the +y wall right of
#: the hole, 10 in the -x/+y corner; none is in line with the hole (|x| >= 0.045): 1, 2, 5,
#: 6, 7 and 10 roll towards +x along the +y wall, 3, 4, 8 and 9 towards -x.
INITIAL_POSITIONS = (
    (-0.075, -0.075), (-0.045, -0.075), (0.045, -0.075), (0.075, -0.075),
    (-0.075, -0.030), (-0.075, 0.010), (-0.075, 0.045), (0.075, -0.030),
    (0.060, 0.075), (-0.075, 0.075),
)


@dataclass
class Config:
    """Settings of the scenario (defaults: ``default.yaml``; quick: ``quick.yaml``).

    Attributes:
        time_step_s: Plant step (SAP, point contact).
        sensor_period_s: F/T sample and filter period.
        control_period_s: Teacher / policy period (demonstrations are sampled at it).
        cutoff_hz, filter_order: Butterworth low-pass.
        noise_torque, noise_force: F/T noise standard deviations.
        vibration_gain: Box vibration strength (see ``ForceTorqueSensor``).
        positions: Ids (1-based) of :data:`INITIAL_POSITIONS` demonstrated.
        demos_per_position: Demonstrations per initial position.
        position_jitter_m: Uniform jitter of a demonstration's ball placement.
        settle_s: The ball is released at ``t = 0``; the F/T stream, and with it the
            teacher or policy, starts at ``settle_s``. Episode times count from then.
        demo_time_limit_s: Longest demonstration.
        done_hold_s: Recording kept after the ball has left (the "no motion" state).
        n_features: Wrench channels kept by mutual information.
        n_states: HMM states on all positions; ``n_states_subset`` on ``subset_positions``.
        time_limit_s: Closed-loop time limit per trial.
        random_seed: Seed of the random and centre starts (shared by all drivers).
        fit_seed: Seed of hmmlearn's initialisation and of the MI estimator, in
            ``[0, 2**32)`` (hmmlearn's range).
        trained_closed_loop: Trained positions run in closed loop (no repeats).
        n_centre: Closed-loop starts drawn in the centre disc (:func:`centre_position`).
        teacher_reference: Also run the teacher (nominal parameters, seeing the ball)
            from every closed-loop start with the same seed: a ceiling for any policy.
        aliased: The aliased condition (the sill box, :mod:`.aliased`): the GMRa claim
            where the same wrench needs different commands.
    """

    time_step_s: float = 1e-3
    sensor_period_s: float = 1e-3
    control_period_s: float = 0.01
    cutoff_hz: float = 5.0
    filter_order: int = 2
    noise_torque: float = 2e-3
    noise_force: float = 0.05
    vibration_gain: float = 0.02
    positions: list[int] = field(default_factory=lambda: list(range(1, 11)))
    demos_per_position: int = 3
    position_jitter_m: float = 0.004
    settle_s: float = 0.2
    demo_time_limit_s: float = 10.0
    done_hold_s: float = 0.3
    n_features: int = 2
    n_states: int = 4
    n_states_subset: int = 3
    subset_positions: list[int] = field(default_factory=lambda: [1, 2, 3, 4])
    time_limit_s: float = 30.0
    random_seed: int = 2012
    fit_seed: int = 0
    trained_closed_loop: list[int] = field(default_factory=lambda: list(range(1, 11)))
    n_centre: int = 20
    teacher_reference: bool = True
    aliased: AliasedConfig = field(default_factory=AliasedConfig)

    @classmethod
    def quick(cls) -> "Config":
        from lfd_drake.scenario import load_quick

        return load_quick(cls)

    def __post_init__(self):
        if not 0 < self.time_step_s <= 0.005:
            raise ValueError(f"time_step_s must be in (0, 0.005], got {self.time_step_s}")
        if self.demos_per_position < 2:
            raise ValueError("demos_per_position must be >= 2 (leave-one-out needs two)")
        for p in (*self.positions, *self.trained_closed_loop, *self.subset_positions):
            if not 1 <= p <= len(INITIAL_POSITIONS):
                raise ValueError(f"position ids must lie in 1..{len(INITIAL_POSITIONS)}, "
                                 f"got {p}")
        if not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be > 0, got {self.time_limit_s}")
        if self.n_centre < 0:
            raise ValueError(f"n_centre must be >= 0, got {self.n_centre}")
        if not 0 <= self.fit_seed < 2**32:  # hmmlearn's (and numpy RandomState's) range
            raise ValueError(f"fit_seed must be in [0, 2**32), got {self.fit_seed}")
        if len(set(self.trained_closed_loop)) != len(self.trained_closed_loop):
            raise ValueError("trained_closed_loop must not repeat a position (its runs are "
                             f"paired by position id), got {self.trained_closed_loop}")


Models = ContainerModels


# -------------------------------------------------------------------------- teach
def _demo_task(config: Config, pos_id: int, rep: int, seed: int) -> Demo:
    return teacher_demo(config, "demonstration", INITIAL_POSITIONS, TeacherParams, pos_id, rep,
                        seed)


def fit_models(config: Config, demos: list[Demo]) -> ContainerModels:
    """MI feature selection, then the HMMs (all, subset, leave-one-out)."""
    from lfd_drake.learning.hmm.gmra import fit_gmra_policy
    from lfd_drake.learning.validation import demo_split

    ok = [d for d in demos if d.success]
    if len(ok) < 2:
        raise RuntimeError(f"only {len(ok)} of {len(demos)} demonstrations emptied the box")
    scores, selected, gmra = select_and_fit(ok, config.n_features, config.n_states,
                                            config.fit_seed)
    sub = [d for d in ok if d.position_id in config.subset_positions]
    xs, ys, ls = _stack(sub or ok, selected)
    gmra_subset = fit_gmra_policy(xs, ys, ls, config.n_states_subset,
                                  random_state=config.fit_seed)
    train, test = demo_split([d.position_id for d in ok])
    xt, yt, lt = _stack([ok[i] for i in train], selected)
    gmra_loo = fit_gmra_policy(xt, yt, lt, config.n_states, random_state=config.fit_seed)
    return ContainerModels(demos=ok, mi_scores=scores, selected=selected, gmra=gmra,
                           gmra_subset=gmra_subset, gmra_loo=gmra_loo, loo_train=train,
                           loo_test=test)


def teach(config: Config, seed: int, progress: bool = True) -> ContainerModels:
    """Simulated haptic demonstrations -> MI selection -> ergodic HMMs -> GMRa."""
    from tqdm.auto import tqdm

    start = time.perf_counter()
    tasks = [(p, r) for r in range(config.demos_per_position) for p in config.positions]
    demos = [_demo_task(config, p, r, seed) for p, r in
             tqdm(tasks, desc="demonstrations", disable=not progress, leave=False)]
    models = fit_models(config, demos)
    models.n_demos_recorded = len(demos)
    if config.aliased.enabled:
        models.aliased = aliased.teach(config, seed, progress)
    models.teach_wall_s = time.perf_counter() - start
    return models


# ------------------------------------------------------------------------- trials
def _closed_loop(config: Config, models, driver: str, xy, seed: int) -> dict:
    return closed_loop_row(config, models, driver, xy, seed)[0]


def _paired(config: Config, models, xy, seed: int, **tags) -> dict:
    """Both policies (and the teacher) from the same start with the same seed:
    :func:`.episode.paired_runs`."""
    return paired_runs(config, models, xy, seed, **tags)


def trained_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Closed loop from trained position ``config.trained_closed_loop[trial_id]``."""
    pos = config.trained_closed_loop[trial_id]
    return _paired(config, models, INITIAL_POSITIONS[pos - 1], seed, position_id=pos)


def random_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Closed loop from random position ``trial_id``."""
    return _paired(config, models, random_position(config, trial_id), seed,
                   random_index=trial_id)


def centre_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Closed loop from centre start ``trial_id``."""
    return _paired(config, models, centre_position(config, trial_id), seed,
                   centre_index=trial_id)


def aliased_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """The aliased condition: closed loop in the sill box from random start ``trial_id``
    (:func:`.aliased.aliased_start`), by the sill box's policies."""
    return paired_runs(config, models.aliased, aliased.aliased_start(config, trial_id), seed,
                       box=aliased.BOX, aliased_index=trial_id)


BATCHES = {"trained": trained_trial, "random": random_trial, "centre": centre_trial,
           "aliased": aliased_trial}


# -------------------------------------------------------------------- run / evaluate
def run_episode(config: Config, models: ContainerModels, seed: int, out_dir: Path,
                record: bool) -> dict:
    """The GMRa policy empties the box from trained position 3 (recorded), plus figures."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    xy = INITIAL_POSITIONS[2]
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(-0.85, -0.75, 1.05), target_xyz=(-0.49, -0.11, 0.62)) as rec:
            run = simulate(config, driver="gmra", start_xy=xy, seed=seed, models=models,
                           recording=rec, hold_after_s=0.5)
            rec.save(out_dir / "recording.html")
    else:
        run = simulate(config, driver="gmra", start_xy=xy, seed=seed, models=models,
                       hold_after_s=0.5)
    report.figure_traces(models, config, out_dir / "fig4_traces.png", robot=run)
    report.figure_hmm(models, models.gmra, models.demos, out_dir / "fig5_hmm_all.png",
                      f"{models.gmra.n_states}-state ergodic HMM, all positions")
    files = models.save(out_dir)
    metrics = analysis.model_metrics(models)
    metrics.update({"episode": {"start_position": 3, "success": run.success,
                                "time_to_empty_s": run.time_to_empty_s,
                                "spilled": run.extra["spilled"],
                                "real_time_factor": run.extra["real_time_factor"]},
                    "figures": ["fig4_traces.png", "fig5_hmm_all.png"],
                    "model_files": files})
    return metrics


def evaluate(config: Config, models: ContainerModels, ctx):
    """LOO synthesis, closed loop from trained, random and centre starts, figures."""
    from lfd_drake.eval.report import Report

    out = Path(ctx.out_dir)
    loo = leave_one_out(config, models)
    n_random = int(ctx.n_trials or DEFAULT_TRIALS)
    trained = ctx.run(BATCHES["trained"], config, len(config.trained_closed_loop),
                      batch="trained", models=models, desc="closed loop (trained)")
    rand = ctx.run(BATCHES["random"], config, n_random, batch="random", models=models,
                   desc="closed loop (random)")
    centre = ctx.run(BATCHES["centre"], config, config.n_centre, batch="centre",
                     models=models, desc="closed loop (centre)") if config.n_centre else []
    al = config.aliased
    sill = ctx.run(BATCHES["aliased"], config, al.n_trials, batch="aliased", models=models,
                   desc="closed loop (sill box)") if al.enabled and al.n_trials else []
    conds = {c: [r for o in outs if o.ok for r in o.metrics["runs"]]
             for c, outs in (("trained", trained), ("random", rand), ("centre", centre))}
    sill_rows = [r for o in sill if o.ok for r in o.metrics["runs"]]
    tr, rr = conds["trained"], conds["random"]
    drivers = ("gmra", "gmr") + (("teacher",) if config.teacher_reference else ())
    steps = analysis.policy_step_us(models)
    metrics = analysis.model_metrics(models)
    metrics.update({
        "loo_mse": {"gmra": loo["mse_gmra"], "gmr": loo["mse_gmr"]},
        "loo_smoothness_rad_s2": {"teacher": loo["smooth_teacher"], "gmra": loo["smooth_gmra"],
                                  "gmr": loo["smooth_gmr"]},
        "loo_per_position": loo["per_position"],
        **analysis.closed_loop_metrics(config, conds, drivers),
        "policy_step_us": steps["gmra"],
        "gmr_step_us": steps["gmr"],
        "closed_loop_real_time_factor": float(np.mean(
            [r["real_time_factor"] for r in tr + rr if r["driver"] != "teacher"]))
        if tr + rr else None,
        "n_random_positions": n_random,
        "time_limit_s": config.time_limit_s,
        "multivalued": analysis.multivalued_analysis(models),
        "trials_trained": tr,
        "trials_random": rr,
        "trials_centre": conds["centre"],
        **_aliased_metrics(config, models, sill_rows, out),
    })
    metrics["target"] = target_verdict(metrics["success_rate"]["random"],
                                       metrics["paired_time_to_empty"]["random"])
    report.figure_mi(models, out / "mi_scores.png")
    report.figure_hmm(models, models.gmra, models.demos, out / "fig5_hmm_all.png",
                      f"{models.gmra.n_states}-state ergodic HMM, all positions")
    sub = [d for d in models.demos if d.position_id in config.subset_positions]
    report.figure_hmm(models, models.gmra_subset, sub or models.demos,
                      out / "fig3_hmm_subset.png",
                      f"{models.gmra_subset.n_states}-state ergodic HMM, positions "
                      f"{list(config.subset_positions)}")
    metrics["multivalued"].update(report.figure_multivalued(
        models, config, out / "multivalued_alpha.png", metrics["multivalued"]))
    report.figure_traces(models, config, out / "fig4_traces.png")
    report.figure_success(metrics, out / "success_rates.png")
    report.figure_times(metrics, out / "time_to_empty.png", config.time_limit_s)
    figs = ["mi_scores.png", "fig5_hmm_all.png", "fig3_hmm_subset.png",
            "multivalued_alpha.png", "fig4_traces.png", "success_rates.png",
            "time_to_empty.png"] + metrics["aliased_figures"]
    metrics["model_files"] = models.save(out)
    return Report(metrics=metrics, markdown=markdown(config, metrics), figures=figs,
                  outcomes=trained + rand + centre + sill)


def _aliased_metrics(config: Config, models, rows: list[dict], out: Path) -> dict:
    """The GMRa claim where inputs alias, beside the paper's box: the aliasing measure on
    both boxes' demonstrations, the sill box's paired closed loop (with its alpha-trace
    figure) and the self-crossing trajectory benchmark."""
    from lfd_drake.learning.aliasing import crossing_benchmark

    res = {"aliasing": {"paper_box": aliased.aliasing(models), "aliased": None,
                        "opposed": {"paper_box": aliased.opposition(models), "aliased": None},
                        "k": aliased.SPREAD_K, "window_ticks": aliased.SPREAD_WINDOW},
           "crossing": crossing_benchmark(), "aliased": None, "trials_aliased": rows,
           "aliased_figures": []}
    if models.aliased is not None and config.aliased.enabled:
        res["aliasing"]["aliased"] = aliased.aliasing(models.aliased)
        res["aliasing"]["opposed"]["aliased"] = aliased.opposition(models.aliased)
        res["aliased"] = aliased.metrics(config, rows, models.aliased)
        runs = aliased.alpha_traces(config, models.aliased, seed=0)
        report.figure_aliased(models.aliased, runs, res["aliased"]["state_phases"],
                              out / "aliased_alpha.png")
        report.figure_hmm(models.aliased, models.aliased.gmra, models.aliased.demos,
                          out / "aliased_hmm.png",
                          f"{models.aliased.gmra.n_states}-state ergodic HMM, sill box")
        res["aliased_figures"] = ["aliased_alpha.png", "aliased_hmm.png"]
    return res


def markdown(config: Config, metrics: dict) -> str:
    """The body of ``report.md`` from a report's metrics."""
    return report.markdown(config, metrics)


def pool(docs: list[dict]) -> dict:
    """Pools several evaluation reports (``lfd-drake pool``): :func:`~.analysis.pool`."""
    return analysis.pool(docs, NAME)


pool_markdown = report.pool_markdown
