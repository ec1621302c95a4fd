"""walking_guidance: a small biped infers a person's guidance from its own sensors (GP).

The experiment, read top to bottom (paper <-> code map: docs/scenarios/walking_guidance.md
and docs/scenarios/walking_guidance_learning.md):

* **station** (:func:`~lfd_drake.systems.stations.walking.MakeWalkingStation`): the
  NAO-like biped on flat ground (SAP, 1 ms, four corner contacts per foot), the ZMP walking
  controller, 100 Hz joint encoders, accelerometer and foot pressure, and the stability
  parameters C_P, C_M, C_G of §III-A.
* **teach** (§IV-B): training walks without interaction, 100 Hz, ``training_s`` per
  behaviour (walk: max forward -> max backward; side-step: left -> right; stand: crouch <->
  standing); PCA posture embedding; one periodic-kernel sparse GP per stability parameter
  and behaviour; Table I (5-fold CV RMSE, SE vs periodic) and RMSE vs training samples;
  the envelope width calibrated on a guidance-free validation walk for the stated
  false-alarm rate; the raw-CoP fixed-threshold baseline calibrated the same way.
* **evaluate** (§IV-A, B): guidance episodes by ``n_partners`` simulated people (pulls and
  pushes at the hands, lateral pushes, lifting), each run with the GP observer and the
  PD adaptation law and, with the same seed, without adaptation; guidance-free walks at
  varying commanded speeds count false alarms; metrics in :mod:`.analysis`, figures and
  tables in :mod:`.report`.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfd_drake.config import resolve_types
from lfd_drake.learning.gp.adaptation import AdaptationParams
from lfd_drake.learning.gp.envelope import EnvelopeParams
from lfd_drake.partners.guidance import GUIDANCE_KINDS
from lfd_drake.seeds import rng as _rng
from lfd_drake.systems.controllers.walking_gait import GaitParams, SensorNoise

from . import analysis, report
from .analysis import KIND_BEHAVIOUR
from .episode import (
    BEHAVIOUR_MODES,
    Handles,
    build_diagram,
    mask_params,
    simulate,
    training_schedule,
    validation_schedule,
)
from .models import WalkingModels

__all__ = ["Handles", "build_diagram"]

NAME = "walking_guidance"
SUMMARY = "biped infers human guidance from its own sensors: periodic-kernel GP observer"
DEFAULT_TRIALS = 60
QUICK_TRIALS = 5


def _adaptation_defaults() -> AdaptationParams:
    g = GaitParams()
    return AdaptationParams(max_forward=g.max_forward, max_backward=g.max_backward,
                            max_lateral=g.max_lateral)


@dataclass
class Config:
    """Settings of the scenario (defaults: ``default.yaml``; quick: ``quick.yaml``).

    Attributes:
        time_step_s: Plant step (SAP). sensor_period_s: Sensor / observer period.
        gait: Walking-controller parameters. noise: Sensor model.
        behaviours: Trained behaviours (``walk``, ``side_step``, ``stand``).
        training_s: Training walk per behaviour (60 s = 6000 samples, §IV-B).
        validation_s: Guidance-free validation walk per behaviour (envelope calibration).
        n_components: PCA posture dimensions. n_inducing, n_subset, max_iter: sparse GP.
        observer_kernel: Kernel of the online models: ``"periodic"`` (the paper's),
            ``"se"``, or ``"auto"``: both are fitted and the one with the lower RMSE on
            the validation walk (the guidance axes' parameters, in units of their std)
            is used, the paper's own criterion (Table I) applied to this robot's data.
        magnitude_n: Range of the guidance force magnitude (N).
        cv_folds: Table I folds. cv_max_samples: samples (evenly thinned) in Table I.
        samples_grid: Training sizes of the RMSE-vs-samples curve.
        false_alarms_per_min: Target of the envelope (and raw-CoP) calibration.
        behaviour_axes: The one guidance axis each behaviour's observer watches (one model
            per task: walk -> C_Px Fig. 7, side-step -> C_My Fig. 9, stand -> C_Mz Fig. 5).
        mask_startup_s, mask_after_change_s: No new detection in the gait's start-up and
            this long after a change of the applied behaviour (``MaskParams``).
        validation_hold_s: Range of the hold time of a validation walk's commands (s).
        std_cap_quantile: Envelope std cap: this quantile of the GP's std on the
            validation walk (None: no cap; ``PerturbationObserver``).
        envelope: Envelope parameters (k is replaced by the calibrated widths).
        adaptation: PD adaptation law.
        partner_seed: Seed of the simulated people (shared by all runs).
        n_partners, episodes_per_partner: Guidance episodes (kinds cycle through
            ``kinds``).
        kinds: Guidance kinds of the episodes.
        onset_s: Onset range of an episode (s). after_s: Run time after its end.
        walk_speed: Commanded forward speed in longitudinal episodes (m/s).
        free_trials, free_s: Guidance-free walks (count and length) for false alarms.
        hold_s: Commanded speed held for 5..``hold_s`` s in a free walk.
    """

    time_step_s: float = 1e-3
    sensor_period_s: float = 0.01
    gait: GaitParams = field(default_factory=GaitParams)
    noise: SensorNoise = field(default_factory=SensorNoise)
    behaviours: list[str] = field(default_factory=lambda: ["walk", "side_step", "stand"])
    training_s: float = 60.0
    validation_s: float = 45.0
    n_components: int = 6
    n_inducing: int = 100
    n_subset: int = 300
    max_iter: int = 100
    observer_kernel: str = "auto"
    cv_folds: int = 5
    cv_max_samples: int = 2000
    samples_grid: list[int] = field(default_factory=lambda: [100, 250, 500, 1000, 2000])
    false_alarms_per_min: float = 0.5
    behaviour_axes: dict[str, str] = field(default_factory=lambda: {
        "walk": "longitudinal", "side_step": "lateral", "stand": "vertical"})
    mask_startup_s: float = 1.6
    mask_after_change_s: float = 0.5
    validation_hold_s: list[float] = field(default_factory=lambda: [3.0, 8.0])
    std_cap_quantile: float | None = 0.9
    envelope: EnvelopeParams = field(default_factory=EnvelopeParams)
    adaptation: AdaptationParams = field(default_factory=_adaptation_defaults)
    partner_seed: int = 2014
    n_partners: int = 6
    episodes_per_partner: int = 10
    kinds: list[str] = field(default_factory=lambda: list(GUIDANCE_KINDS))
    onset_s: list[float] = field(default_factory=lambda: [2.0, 4.0])
    magnitude_n: list[float] = field(default_factory=lambda: [2.0, 15.0])
    after_s: float = 2.0
    walk_speed: float = 0.03
    free_trials: int = 10
    free_s: float = 60.0
    hold_s: float = 10.0

    @classmethod
    def quick(cls) -> "Config":
        from lfd_drake.scenario import load_quick

        return load_quick(cls)

    def __post_init__(self):
        if not 0 < self.time_step_s <= 0.002:
            raise ValueError(f"time_step_s must be in (0, 0.002], got {self.time_step_s}")
        for b in self.behaviours:
            if b not in BEHAVIOUR_MODES:
                raise ValueError(f"behaviours: unknown {b!r}; known {sorted(BEHAVIOUR_MODES)}")
        for k in self.kinds:
            if k not in GUIDANCE_KINDS or KIND_BEHAVIOUR[k][0] not in self.behaviours:
                raise ValueError(f"kinds: {k!r} needs behaviour {KIND_BEHAVIOUR[k][0]!r} "
                                 f"in behaviours {self.behaviours}")
        if self.training_s < 5.0 or self.validation_s < 3.0:
            raise ValueError("training_s must be >= 5 s and validation_s >= 3 s")
        for b in self.behaviours:
            if self.behaviour_axes.get(b) not in self.envelope.axes:
                raise ValueError(f"behaviour_axes[{b!r}] must be one of "
                                 f"{sorted(self.envelope.axes)}, got "
                                 f"{self.behaviour_axes.get(b)!r}")
        if len(self.validation_hold_s) != 2 or not \
                0 < self.validation_hold_s[0] <= self.validation_hold_s[1]:
            raise ValueError(f"validation_hold_s must be [lo, hi] with 0 < lo <= hi, got "
                             f"{self.validation_hold_s}")
        if self.observer_kernel not in ("auto", "se", "periodic"):
            raise ValueError(f"observer_kernel must be auto, se or periodic, got "
                             f"{self.observer_kernel!r}")
        if len(self.magnitude_n) != 2 or not 0 <= self.magnitude_n[0] <= self.magnitude_n[1]:
            raise ValueError(f"magnitude_n must be [lo, hi], got {self.magnitude_n}")
        if len(self.onset_s) != 2 or not 1.5 <= self.onset_s[0] <= self.onset_s[1]:
            raise ValueError(f"onset_s must be [lo, hi] with 1.5 <= lo <= hi, got "
                             f"{self.onset_s}")


# Nested dataclasses use postponed annotations: resolve them once for yaml_load_typed.
resolve_types(Config)

Models = WalkingModels


# -------------------------------------------------------------------------- teach
def _training_run(config: Config, behaviour: str, seed: int, duration: float, key: str):
    """The training sweep (``key="training"``) or a validation walk (``"validation"``:
    random commands held ``validation_hold_s``, the conditions of the evaluation)."""
    from lfd_drake.seeds import rng

    g = rng(seed, key, behaviour)
    s = int(g.integers(2**62))
    schedule = (training_schedule(behaviour, duration, config.gait) if key == "training"
                else validation_schedule(behaviour, duration, config.gait, g,
                                         tuple(config.validation_hold_s)))
    log = simulate(config, None, seed=s, duration=duration, schedule=schedule,
                   mode=BEHAVIOUR_MODES[behaviour],
                   initial_stand_up=0.0 if behaviour == "stand" else 1.0)
    if log["fell"]:
        raise RuntimeError(f"the {key} walk of {behaviour!r} fell at {log['fall_time']:.2f} s "
                           f"({log['cause']})")
    return log


def teach(config: Config, seed: int, progress: bool = True) -> WalkingModels:
    """Training walks -> PCA -> periodic-kernel sparse GPs -> Table I -> calibration."""
    from tqdm.auto import tqdm

    from lfd_drake.learning.gp import PostureEmbedding, StabilityModel, calibrate_k, mask_flags

    start = time.perf_counter()
    stability, ks, raw, training, validation, caps = {}, {}, {}, {}, {}, {}
    fit_s, chosen = {}, {}
    rate = 1.0 / config.sensor_period_s
    for b in tqdm(config.behaviours, desc="training walks", disable=not progress, leave=False):
        log = _training_run(config, b, seed, config.training_s, "training")
        val = _training_run(config, b, seed, config.validation_s, "validation")
        Q, B, Y = analysis.gp_dataset(log)
        emb = PostureEmbedding("pca", config.n_components).fit(Q)
        Qv, Bv, Yv = analysis.gp_dataset(val)
        masked = mask_flags(val["behaviour"], mask_params(config))[analysis.gp_rows(val)]
        Xv = StabilityModel.make_features(emb.transform(Qv), Bv)
        candidates = {}
        for kernel in (["se", "periodic"] if config.observer_kernel == "auto"
                       else [config.observer_kernel]):
            t0 = time.perf_counter()
            candidates[kernel] = StabilityModel(
                kernel=kernel, n_inducing=config.n_inducing, n_subset=config.n_subset,
                max_iter=config.max_iter, embedding=emb, random_state=0).fit(
                StabilityModel.make_features(emb.transform(Q), B), Y)
            fit_s[f"{b}_{kernel}"] = time.perf_counter() - t0
        kernel = analysis.choose_kernel(candidates, Xv, Yv, config.envelope)
        chosen[b] = kernel
        model = candidates[kernel]
        mean, std = model.predict_batch(Xv)
        if config.std_cap_quantile is not None:
            caps[b] = np.quantile(std, config.std_cap_quantile, axis=0)
            std = np.minimum(std, caps[b])
        # Each parameter gets the whole target: only the behaviour's axis parameter can
        # raise a detection. Masked ticks count as inside the envelope (no new detection).
        z = (Yv - mean) / std
        z[masked] = 0.0
        ks[b] = np.array([calibrate_k(z[:, j], rate, config.false_alarms_per_min,
                                      config.envelope) for j in range(z.shape[1])])
        m, s = Y[:, :2].mean(axis=0), Y[:, :2].std(axis=0)
        zr = (Yv[:, :2] - m) / s
        zr[masked] = 0.0
        raw[b] = {"mean": m.tolist(), "std": s.tolist(),
                  "k": [calibrate_k(zr[:, j], rate, config.false_alarms_per_min,
                                    config.envelope) for j in range(2)]}
        stability[b] = model
        training[b] = {"t": log["t"], "q": Q, "behaviour": B, "stability": Y}
        validation[b] = {"q": Qv, "behaviour": Bv, "stability": Yv, "mean": mean, "std": std,
                         "masked": masked}
    models = WalkingModels(stability=stability, k=ks, raw_cop=raw, training=training,
                           validation=validation, std_cap=caps)
    models.learning = analysis_learning(config, models, fit_s, seed)
    models.learning["observer_kernel"] = chosen
    models.teach_wall_s = time.perf_counter() - start
    return models


def analysis_learning(config: Config, models: WalkingModels, fit_s: dict, seed: int) -> dict:
    """Table I, the learning curve, Fig. 3's relation and the GP timing."""
    from lfd_drake.learning.gp import (
        STABILITY_PARAMETERS,
        cross_validated_rmse,
        pc_amplitude_by_velocity,
        rmse_vs_samples,
    )

    b0 = "walk" if "walk" in models.stability else next(iter(models.stability))
    tr = models.training[b0]
    emb = models.stability[b0].embedding
    X = models.stability[b0].make_features(emb.transform(tr["q"]), tr["behaviour"])
    Y = tr["stability"]
    step = max(1, len(X) // config.cv_max_samples)
    Xc, Yc = X[::step], Y[::step]
    kw = dict(n_inducing=config.n_inducing, n_subset=config.n_subset,
              max_iter=config.max_iter)
    rmse = {k: cross_validated_rmse(Xc, Yc, k, STABILITY_PARAMETERS, folds=config.cv_folds,
                                    seed=seed, **kw) for k in ("se", "periodic")}
    sizes = [n for n in config.samples_grid if n <= int(0.8 * len(Xc))]
    curve = rmse_vs_samples(Xc, Yc, STABILITY_PARAMETERS, sizes, seed=seed, **kw)
    pcs = emb.transform(tr["q"])[:, 0]
    fig3 = pc_amplitude_by_velocity(pcs, tr["behaviour"][:, 0], 1.0 / config.sensor_period_s)
    timing = report.gp_timing(models.stability[b0], Xc, Yc)
    return {"rmse": rmse, "rmse_behaviour": b0, "rmse_samples": int(len(Xc)),
            "rmse_vs_samples": curve, "fig3": fig3,
            "gp": {"fit_s": float(max(fit_s.values())), "fit_s_by_behaviour": fit_s, **timing},
            "k": {b: dict(zip(m.names, map(float, models.k[b]), strict=True))
                  for b, m in models.stability.items()},
            "raw_cop": models.raw_cop}


# ------------------------------------------------------------------------- trials
def _episode_setup(config: Config, trial_id: int, seed: int):
    from lfd_drake.partners.guidance import Person, draw_episode
    from lfd_drake.seeds import rng

    partner = trial_id // config.episodes_per_partner
    kind = config.kinds[trial_id % len(config.kinds)]
    person = Person.draw(rng(config.partner_seed, "person", partner))
    ep = draw_episode(rng(seed, "episode"), person, kind, tuple(config.onset_s),
                      magnitude_range=tuple(config.magnitude_n))
    behaviour, mode = KIND_BEHAVIOUR[kind]
    cmd = {"walk": [config.walk_speed, 0.0, 0.0, 1.0], "side_step": [0.0, 0.0, 0.0, 1.0],
           "stand": [0.0, 0.0, 0.0, 0.0]}[behaviour]
    return partner, kind, ep, behaviour, mode, cmd


def guided_run(config: Config, models, trial_id: int, seed: int, adapt: bool,
               recording=None) -> tuple[dict, object]:
    partner, kind, ep, behaviour, mode, cmd = _episode_setup(config, trial_id, seed)
    log = simulate(config, models, seed=seed, duration=ep.end + config.after_s,
                   schedule=lambda t: cmd, mode=mode, behaviour=behaviour, episode=ep,
                   adapt=adapt, initial_stand_up=cmd[3], recording=recording)
    return log, ep


def guidance_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Guidance episode ``trial_id``: with the adaptation loop and, same seed, without."""
    partner, kind, *_ = _episode_setup(config, trial_id, seed)
    out = {"partner": partner, "kind": kind}
    for name, adapt in (("adaptive", True), ("no_adaptation", False)):
        log, ep = guided_run(config, models, trial_id, seed, adapt)
        behaviour = KIND_BEHAVIOUR[kind][0]
        out[name] = analysis.episode_metrics(log, ep, kind, models.raw_cop[behaviour],
                                             config.envelope, mask_params(config))
        if trial_id < len(config.kinds) and adapt:
            out["trace"] = report.compact_trace(log, ep, models.k[behaviour])
    return out


def free_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """A guidance-free walk at commanded speeds changing every 5..hold_s s."""
    schedule = validation_schedule("walk", config.free_s, config.gait,
                                   _rng(seed, "schedule"), (5.0, max(config.hold_s, 5.0)))
    log = simulate(config, models, seed=seed, duration=config.free_s, schedule=schedule,
                   behaviour="walk")
    return analysis.free_metrics(log, models.raw_cop["walk"], config.envelope,
                                 mask_params(config))


BATCHES = {"guidance": guidance_trial, "free": free_trial}


# -------------------------------------------------------------------- run / evaluate
def run_episode(config: Config, models: WalkingModels, seed: int, out_dir: Path,
                record: bool) -> dict:
    """A forward pull during a guided walk (recorded, the person's force drawn), figures."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    trial = config.kinds.index("forward") if "forward" in config.kinds else 0
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(0.4, -1.0, 0.5), target_xyz=(0.2, 0.0, 0.2)) as rec:
            log, ep = guided_run(config, models, trial, seed, True, recording=rec)
            report.draw_force(rec, log)
            rec.save(out_dir / "recording.html")
    else:
        log, ep = guided_run(config, models, trial, seed, True)
    kind = config.kinds[trial]
    m = analysis.episode_metrics(log, ep, kind, models.raw_cop[KIND_BEHAVIOUR[kind][0]],
                                 config.envelope, mask_params(config))
    figs = report.learning_figures(models, out_dir)
    trace = report.compact_trace(log, ep, models.k[KIND_BEHAVIOUR[kind][0]])
    figs += report.trace_figures([trace | {"kind": kind}], out_dir)
    files = models.save(out_dir)
    return {"episode": m, **report.learning_metrics(models), "figures": figs,
            "model_files": files}


def evaluate(config: Config, models: WalkingModels, ctx):
    """Table I, guidance episodes (with / without adaptation), free walks, figures."""
    from lfd_drake.eval.report import Report

    out = Path(ctx.out_dir)
    n = int(ctx.n_trials or config.n_partners * config.episodes_per_partner)
    guided = ctx.run(BATCHES["guidance"], config, n, batch="guidance", models=models,
                     desc="guidance episodes")
    free = ctx.run(BATCHES["free"], config, config.free_trials, batch="free", models=models,
                   desc="guidance-free walks")
    g_ok = [o.metrics for o in guided if o.ok]
    f_ok = [o.metrics for o in free if o.ok]
    metrics = report.learning_metrics(models)
    metrics["guidance"] = analysis.summarise(g_ok, f_ok)
    rtf = [e["adaptive"]["real_time_factor"] for e in g_ok] + [f["real_time_factor"]
                                                               for f in f_ok]
    metrics["closed_loop_real_time_factor"] = float(np.mean(rtf)) if rtf else None
    metrics["episodes"] = [{k: v for k, v in e.items() if k != "trace"} for e in g_ok]
    metrics["free_walks"] = f_ok
    figs = report.learning_figures(models, out)
    figs += report.trace_figures([e["trace"] | {"kind": e["kind"]} for e in g_ok
                                  if "trace" in e], out)
    metrics["model_files"] = models.save(out)
    return Report(metrics=metrics, markdown=markdown(config, metrics), figures=figs,
                  outcomes=guided + free)


def markdown(config: Config, metrics: dict) -> str:
    """The body of ``report.md`` from a report's metrics."""
    return report.markdown(config, metrics)
