"""interactive_tutoring: a robot watches a human tutor stack blocks and turn a stick (seed 003).

The experiment, read top to bottom (paper <-> code map: docs/scenarios/interactive_tutoring.md):

* **station** (:func:`~lfd_drake.systems.stations.tutoring.MakeTutoringStation`): a
  counter-height table with the red and the green block and a 40 cm stick (free bodies
  with contact); Baxter with a pan-tilt head 0.5 m from the table; the human model (1.55 to
  1.85 m; the model accepts up to 1.95 m) on the far side, driven through its PD joints by the
  :class:`~lfd_drake.systems.partners.tutor.TutorPartner`, holding objects by ball
  constraints switched on only while the palm touches them; the
  :class:`~lfd_drake.systems.sensors.scene_tracker.SceneTracker` (30 Hz, noise, latency,
  misses, occlusion) as the robot's vision.
* **tutors** (:mod:`lfd_drake.partners.tutor`): ``n_tutors`` simulated people (height,
  speed, path height, hand, pauses, tremor), each giving ``demos_per_tutor``
  demonstrations: a highlight (point at or shake the object), then stacking one block on
  the other (or, for ``stick_demos_per_tutor`` of them, grasping the stick at one end and
  turning it), then a command posture (right, left or both hands up).
* **perception and attention** (the paper's §III, systems over ``learning/tutoring``):
  object memory, tutor model filter, posture commands, hand-object segmentation with
  nearest points (and the centre-point and distance-only baselines in the same run),
  saliency with the gaze point of eq. (7) servoing the head.
* **evaluation**: segments against the ground-truth object movements, posture commands,
  highlight hits and the in-view fraction, hand error through occlusion; metrics in
  :mod:`.analysis`, report and figures in :mod:`.report`.

Nothing is learned in part 1: :class:`Models` is the tutor population (drawn by
:func:`teach` from the seed), saved as a model file so evaluations can be repeated on the
same people.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfd_drake.config import resolve_types
from lfd_drake.learning.tutoring.attention import AttentionParams
from lfd_drake.learning.tutoring.hand_object import SegmentationParams
from lfd_drake.learning.tutoring.memory import MemoryParams
from lfd_drake.learning.tutoring.posture import PostureParams
from lfd_drake.learning.tutoring.tracker_errors import TrackerParams
from lfd_drake.learning.tutoring.tutor_model import TutorModelParams
from lfd_drake.partners.tutor import TutorParams

from . import analysis, report
from .episode import SEGMENTATION_MODES, Handles, simulate  # noqa: F401 (contract)
from .episode import build_diagram as _build_diagram

NAME = "interactive_tutoring"
SUMMARY = ("tutoring scene: object memory, tutor model, posture commands, hand-object "
           "segmentation (nearest points vs centre vs distance), saliency and gaze")
DEFAULT_TRIALS = 50
QUICK_TRIALS = 1


@dataclass
class Config:
    """Settings of the scenario (defaults: ``default.yaml``; quick: ``quick.yaml``).

    Attributes:
        time_step_s: Plant step (SAP, point contact).
        n_tutors: Simulated tutors (drawn by :func:`teach`).
        demos_per_tutor: Demonstrations per tutor; the last ``stick_demos_per_tutor`` of
            each tutor's are stick demonstrations, the others stacking.
        stick_demos_per_tutor: See above.
        with_highlight: Each demonstration starts with a highlight (point or shake).
        with_posture: Each demonstration ends with a command posture.
        height_min_m, height_max_m: Range of the tutors' heights.
        iou_threshold: A detected segment matches a true one at this IoU.
        highlight_window_s: A highlight is hit if its object ranks first within this time.
        recent_highlight_s: Objects highlighted this recently should stay in view.
        n_trace_trials: Trials (the first stack and the first stick demonstration are
            always among them) that return traces for the figures.
        tracker: The scene tracker's error model.
        memory, tutor_model, posture, segmentation, attention: The perception constants
            (chosen a priori; ``tutor_model.tutor_yaw`` and the attention's camera
            position and base yaw are set from the scene).
    """

    time_step_s: float = 0.004
    n_tutors: int = 10
    demos_per_tutor: int = 5
    stick_demos_per_tutor: int = 2
    with_highlight: bool = True
    with_posture: bool = True
    height_min_m: float = 1.55
    height_max_m: float = 1.85
    iou_threshold: float = 0.5
    highlight_window_s: float = 1.0
    recent_highlight_s: float = 10.0
    tracker: TrackerParams = field(default_factory=TrackerParams)
    memory: MemoryParams = field(default_factory=MemoryParams)
    tutor_model: TutorModelParams = field(default_factory=TutorModelParams)
    posture: PostureParams = field(default_factory=PostureParams)
    segmentation: SegmentationParams = field(default_factory=SegmentationParams)
    attention: AttentionParams = field(default_factory=AttentionParams)

    @classmethod
    def quick(cls) -> "Config":
        from lfd_drake.scenario import load_quick

        return load_quick(cls)

    def __post_init__(self):
        if not 0 < self.time_step_s <= 0.005:
            raise ValueError(f"time_step_s must be in (0, 0.005], got {self.time_step_s}")
        if self.n_tutors < 1 or self.demos_per_tutor < 1:
            raise ValueError("n_tutors and demos_per_tutor must be >= 1, got "
                             f"{self.n_tutors}, {self.demos_per_tutor}")
        if not 0 <= self.stick_demos_per_tutor <= self.demos_per_tutor:
            raise ValueError(f"stick_demos_per_tutor must be in [0, demos_per_tutor], got "
                             f"{self.stick_demos_per_tutor}")
        if not 1.55 <= self.height_min_m <= self.height_max_m <= 1.95:
            raise ValueError("heights must satisfy 1.55 <= height_min_m <= height_max_m "
                             f"<= 1.95, got {self.height_min_m}, {self.height_max_m}")


resolve_types(Config)  # the nested parameter dataclasses use string annotations


@dataclass
class Models:
    """The tutor population (nothing is fitted in part 1)."""

    tutors: list

    def save(self, out_dir) -> list[str]:
        from lfd_drake.learning.serialization import save_arrays

        heights = np.array([t.height_m for t in self.tutors])
        path = save_arrays(Path(out_dir) / "tutors.npz", "TutorPopulation",
                           {"height_m": heights},
                           {"tutors": [dataclasses.asdict(t) for t in self.tutors]})
        return [path.name]

    @classmethod
    def load(cls, path) -> "Models":
        from lfd_drake.learning.serialization import load_arrays

        path = Path(path)
        path = path / "tutors.npz" if path.is_dir() else path
        _, params = load_arrays(path, "TutorPopulation")
        return cls(tutors=[TutorParams(**t) for t in params["tutors"]])


def teach(config: Config, seed: int, progress: bool = True) -> Models:
    """Draws the tutor population: tutor ``i`` from ``rng(seed, "tutor_population", i)``."""
    from lfd_drake.seeds import rng

    return Models(tutors=[TutorParams.sample(rng(seed, "tutor_population", i),
                                             (config.height_min_m, config.height_max_m))
                          for i in range(config.n_tutors)])


def build_diagram(config: Config, models: Models, **kwargs):
    """The station with perception and attention: :func:`.episode.build_diagram`."""
    return _build_diagram(config, models, **kwargs)


# ------------------------------------------------------------------------- trials
def trial_plan(config: Config, trial_id: int) -> tuple[int, str]:
    """``(tutor index, "stack" | "stick")`` of demonstration ``trial_id``."""
    tutor, k = divmod(trial_id, config.demos_per_tutor)
    kind = "stick" if k >= config.demos_per_tutor - config.stick_demos_per_tutor else "stack"
    return tutor % config.n_tutors, kind


def _trace_trials(config: Config) -> set:
    first_stick = config.demos_per_tutor - config.stick_demos_per_tutor \
        if config.stick_demos_per_tutor else None
    return {0} | ({first_stick} if first_stick is not None else set())


def score_run(config: Config, run: dict, kind: str) -> dict:
    """The per-demonstration metrics of a simulated demonstration (``simulate``'s dict)."""
    log, script = run["log"], run["script"]
    s = log.streams
    t = log.t
    out = {"kind": kind, "height_m": script.params.height_m, "program": script.program,
           "duration_s": script.duration_s, "real_time_factor": log.real_time_factor,
           "carries": [list(c) for c in script.carries],
           "segmentation": {m: analysis.segment_scores(t, s[f"active_{m}"], script.carries,
                                                       config.iou_threshold)
                            for m in SEGMENTATION_MODES},
           "posture": analysis.posture_scores(t, s["posture"], script.postures),
           "attention": analysis.attention_scores(t, s["ranking"], s["in_view"],
                                                  script.highlights,
                                                  config.highlight_window_s,
                                                  config.recent_highlight_s),
           "tutor_filter": analysis.tutor_filter_errors(s["tutor"], s["tutor_filtered"],
                                                        s["tutor_true"], s["occlusion"]),
           "miss_fraction_objects": float(np.mean(np.isnan(s["objects"][:, 0::4]))),
           "ik_error_m": log.ik_error_m}
    return out


def _traces(run: dict) -> dict:
    log, script = run["log"], run["script"]
    s = log.streams
    return {"t": log.t, "f_nearest": s["f_nearest"], "f_centre": s["f_centre"],
            "f_distance": s["f_distance"], "saliency": s["saliency"],
            "carries": [list(c) for c in script.carries],
            "highlights": [list(h) for h in script.highlights],
            "postures": [list(p) for p in script.postures], "posture": s["posture"]}


def demo_trial(config: Config, models: Models, trial_id: int, seed: int) -> dict:
    """Demonstration ``trial_id``: tutor ``trial_id // demos_per_tutor``, stack or stick."""
    tutor_id, kind = trial_plan(config, trial_id)
    run = simulate(config, models.tutors[tutor_id % len(models.tutors)], kind, seed)
    out = score_run(config, run, kind)
    out["tutor_id"] = tutor_id
    if trial_id in _trace_trials(config):
        out["traces"] = _traces(run)
    return out


BATCHES = {"demonstrations": demo_trial}


# -------------------------------------------------------------------- run / evaluate
def run_episode(config: Config, models: Models, seed: int, out_dir: Path,
                record: bool) -> dict:
    """One stacking demonstration by tutor 0 (recorded, gaze point drawn), plus figures."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tutor = models.tutors[0]
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(-0.6, -1.6, 2.2), target_xyz=(1.0, 0.0, 1.0)) as rec:
            run = simulate(config, tutor, "stack", seed, recording=rec)
            rec.save(out_dir / "recording.html")
    else:
        run = simulate(config, tutor, "stack", seed)
    metrics = analysis.summarize([score_run(config, run, "stack")], SEGMENTATION_MODES)
    traces = _traces(run)
    figs = [report.figure_f(traces, config, out_dir / "fig4_f_trace.png"),
            report.figure_saliency(traces, out_dir / "saliency_trace.png")]
    metrics.update({"episode": {"program": run["script"].program,
                                "carries": [list(c) for c in run["script"].carries],
                                "real_time_factor": run["log"].real_time_factor,
                                "tutor_height_m": tutor.height_m},
                    "figures": figs, "model_files": models.save(out_dir)})
    return metrics


def evaluate(config: Config, models: Models, ctx):
    """All demonstrations through the perception chain; metrics, report and figures."""
    from lfd_drake.eval.report import Report

    out = Path(ctx.out_dir)
    n = int(ctx.n_trials or config.n_tutors * config.demos_per_tutor)
    outcomes = ctx.run(BATCHES["demonstrations"], config, n, batch="demonstrations",
                       models=models, desc="demonstrations")
    results = [o.metrics for o in outcomes if o.ok]
    metrics = analysis.summarize(results, SEGMENTATION_MODES)
    metrics.update({
        "n_demonstrations": len(results),
        "n_tutors": len({r["tutor_id"] for r in results}),
        "n_stick_demonstrations": sum(r["kind"] == "stick" for r in results),
        "real_time_factor": float(np.mean([r["real_time_factor"] for r in results]))
        if results else None,
        "tutor_heights_m": [t.height_m for t in models.tutors],
        "targets": report.targets(metrics),
        "trials": [{k: v for k, v in r.items() if k != "traces"} for r in results],
    })
    figs = []
    traced = [r for r in results if "traces" in r]
    for r in traced:
        tag = r["kind"]
        figs.append(report.figure_f(r["traces"], config, out / f"fig4_f_{tag}.png"))
        figs.append(report.figure_saliency(r["traces"], out / f"saliency_{tag}.png"))
    figs.append(report.figure_segmentation(metrics, out / "segmentation_f1.png"))
    metrics["model_files"] = models.save(out)
    return Report(metrics=metrics, markdown=markdown(config, metrics), figures=figs,
                  outcomes=outcomes)


def markdown(config: Config, metrics: dict) -> str:
    """The body of ``report.md`` from a report's metrics."""
    return report.markdown(config, metrics)
