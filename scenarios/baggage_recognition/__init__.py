"""baggage_recognition: a Parallel-HMM behaviour recogniser learned from one demonstration.

The learning and prediction parts of the baggage-handling study (Table I, Table III), read
top to bottom (paper <-> code map: ``docs/scenarios/baggage_recognition.md``):

* **station** (:func:`~lfd_drake.systems.stations.baggage.MakeBaggageStation`, kinematic
  only): Baxter with a Kinect on its head, the bag, and human models. Teaching: two human
  teachers face each other in front of Baxter -- the *user* and the *interaction partner*
  (the robot's role). Evaluation: one participant (1.62-1.88 m) stands at one of three
  locations in front of Baxter, Baxter plays the partner's part (scripted).
* **partners** (:mod:`lfd_drake.partners.performers`): the task (take, scan, give, wave) as
  minimum-jerk joint trajectories between key poses, with each person's speed, amplitude
  and jitter, played by the station's motion source; the bag moves with whoever holds it.
* **sensors**: a skeleton tracker per human (30 Hz, per-joint noise, dropouts, occlusion by
  the bag) and the object detector, then
  :class:`~lfd_drake.systems.signals.skeleton_features.SkeletonFeatures` (16-D user
  features, object state).
* **learner**: :class:`~lfd_drake.learning.pahmm.PaHMM` fitted to the single demonstration,
  running online in :class:`~lfd_drake.systems.learners.pahmm.PaHMMRecognizer`; baselines
  HRIHMM (joints only), HOHMM (joints and the one-hot object state in one Gaussian HMM) and
  ``hohmm_distances`` (joints and the object-to-torso distances), all with a rest
  hypothesis.
* **metric** (:mod:`.analysis`, Sec. IV.E): per-tick predictions over every cooperative
  behaviour of 5 participants x 3 locations, on the ticks where the user has left the rest
  pose, as confusion matrices (row = predicted, column = actual); the same over all ticks
  of the scripted intervals and with one vote per behaviour instance; sweeps of gamma, the
  window F, the tracking noise and the occlusion radius; (gamma, F) calibrated on other
  participants. Markdown and figures: :mod:`.report`.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

from lfd_drake.seeds import rng

from . import analysis
from .analysis import (
    MODELS,
    calibrate,
    clips,
    occlusion_summary,
    offline_features,
    online_scores,
    shared_object_window,
    user_moving,
)
from .config import Config, Models
from .report import episode_figure, evaluate_figures, markdown

NAME = "baggage_recognition"
SUMMARY = ("Parallel-HMM recogniser of take/scan/give/wave learned from one two-teacher "
           "demonstration; Table III confusion matrices vs HOHMM and HRIHMM")
DEFAULT_TRIALS = 45  # 3 repetitions of 5 participants x 3 locations
QUICK_TRIALS = 3  # one participant at the three locations
FPS = 30.0


# ================================================================== diagram
@dataclass
class Handles:
    """The named parts of :func:`build_diagram`'s diagram.

    Attributes:
        station: :class:`~lfd_drake.systems.stations.baggage.BaggageStationHandles`.
        station_system: The station diagram inside the experiment's diagram.
        features: The features system (participant diagrams).
        recognizer: The PaHMM recogniser (participant diagrams with a model).
        logs: ``{name: VectorLogSink}``.
    """

    station: object
    station_system: object
    features: object = None
    recognizer: object = None
    logs: dict = field(default_factory=dict)


def build_diagram(config: Config, models: Models | None = None, *, script,
                  kind: str = "participant", height_m: float = 1.75, location=(1.2, 0.0),
                  partner_height_m: float = 1.80, seed: int = 0, recording=None):
    """The sensing (and, with ``models``, recognition) diagram of one performance.

    Args:
        config: Its ``noise_scale`` is the tracker noise.
        models: With a participant ``kind``, the recogniser runs
            :meth:`Models.online_pahmm` online (``None``: sensing only).
        script, kind, height_m, location, partner_height_m, seed, recording: See
            :func:`~lfd_drake.systems.stations.baggage.MakeBaggageStation`.

    Returns:
        ``(diagram, Handles)``.
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from lfd_drake.systems.learners.pahmm import PaHMMRecognizer
    from lfd_drake.systems.signals.skeleton_features import SkeletonFeatures
    from lfd_drake.systems.stations.baggage import BAXTER_TORSO_P_W, MakeBaggageStation

    builder = DiagramBuilder()
    station_diagram, st = MakeBaggageStation(
        script, kind=kind, height_m=height_m, location=location,
        partner_height_m=partner_height_m, seed=seed, noise_scale=config.noise_scale,
        recording=recording)
    station = builder.AddNamedSystem("station", station_diagram)
    h = Handles(st, station)
    period = 1.0 / FPS
    for name in st.trackers:
        for port, log in (("skeleton", "skeleton"), ("true_skeleton", "true")):
            h.logs[f"{name}_{log}"] = LogVectorOutput(station.GetOutputPort(f"{name}_{port}"),
                                                      builder, period)
    h.logs["object_position"] = LogVectorOutput(station.GetOutputPort("object_position"),
                                                builder, period)
    if kind == "participant":
        h.features = builder.AddNamedSystem("features", SkeletonFeatures(BAXTER_TORSO_P_W))
        builder.Connect(station.GetOutputPort("user_skeleton"),
                        h.features.GetInputPort("skeleton"))
        builder.Connect(station.GetOutputPort("object_position"),
                        h.features.GetInputPort("object_position"))
        for port in ("user_features", "object_state", "object_distances"):
            h.logs[port] = LogVectorOutput(h.features.GetOutputPort(port), builder, period)
        if models is not None:
            h.recognizer = builder.AddNamedSystem("recognizer",
                                                  PaHMMRecognizer(models.online_pahmm()))
            for port in ("user_features", "object_state"):
                builder.Connect(h.features.GetOutputPort(port),
                                h.recognizer.GetInputPort(port))
            for port in ("behaviour", "confidence", "state", "response_c"):
                h.logs[port] = LogVectorOutput(h.recognizer.GetOutputPort(port), builder,
                                               period)
    return builder.Build(), h


def simulate(diagram, handles: Handles, duration_s: float, recording=None) -> dict:
    """Runs the diagram for ``duration_s``; the logs as arrays, wall time, tracker errors."""
    from pydrake.systems.analysis import Simulator

    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    sim.Initialize()
    if recording is not None:
        recording.start()
    start = time.perf_counter()
    sim.AdvanceTo(duration_s)
    wall = time.perf_counter() - start
    out = {"wall_s": wall, "tracker_errors": {
        name: tr.error_counts(tr.GetMyContextFromRoot(ctx))
        for name, tr in handles.station.trackers.items()}}
    for name, logger in handles.logs.items():
        log = logger.FindLog(ctx)
        out[name] = log.data().T.copy()
        out["t"] = log.sample_times().copy()
    return out


# ================================================================ teaching
def _demonstration(config: Config, seed: int):
    from lfd_drake.learning.pahmm import Demonstration
    from lfd_drake.partners.performers import Performer, demonstration_script

    # The demonstration's generator draws the script, then the station's seed (its sensors'
    # streams then differ from those of run_episode's station, which has the run seed).
    gen = rng(seed, "demonstration")
    script = demonstration_script(gen, Performer(1.75, jitter_rad=0.0),
                                  Performer(1.80, jitter_rad=0.0))
    diagram, h = build_diagram(config, None, script=script, kind="demonstration",
                               seed=int(gen.integers(2**63)))
    logs = simulate(diagram, h, script.duration_s)
    demo = Demonstration(logs["user_skeleton"].reshape(-1, 7, 3),
                         logs["partner_skeleton"].reshape(-1, 7, 3), logs["object_position"])
    return demo, script, logs


def teach(config: Config, seed: int, progress: bool = True) -> Models:
    """Simulates the single two-teacher demonstration and fits PaHMM, HOHMM and HRIHMM.

    HOHMM gets the PaHMM's two inputs (joint features, object state one-hot) in one vector;
    ``hohmm_distances`` the joint features and the object-to-torso distances.
    """
    from tqdm.auto import tqdm

    from lfd_drake.learning.pahmm import PaHMM, SingleLayerHMM, single_layer_observations

    bar = tqdm(total=3, desc=f"{NAME} teach", disable=not progress, leave=False)
    # hmmlearn takes seeds below 2**32: one is drawn for the fits, never the raw run seed.
    fit_seed = int(rng(seed, "hmm_fit").integers(2**31))
    demo, script, demo_logs = _demonstration(config, seed)
    bar.update()
    pahmm, details = PaHMM.fit(demo, config.n_states, config.n_object_states,
                               gamma=config.gamma, window=config.window,
                               min_covar=config.min_covar, rest_tol=config.rest_tol,
                               seed=fit_seed, return_details=True, rest_model=config.rest_model,
                               object_duration_prior=config.object_duration_prior)
    pahmm = pahmm.with_settings(none_threshold=config.none_threshold,
                                rest_object=config.rest_object,
                                rest_window=config.rest_window)
    bar.update()
    single = {}
    for key, inp in (("hohmm", "state"), ("hohmm_distances", "distances")):
        segs = [single_layer_observations(inp, f, o, d, pahmm.observe_none)
                for f, o, d in zip(details["features"], details["object_states"],
                                   details["object_distances"], strict=True)]
        rest = single_layer_observations(
            inp, details["rest_features"], details["rest_object_states"],
            details["rest_object_distances"], pahmm.observe_none) if config.rest_model else None
        single[key] = SingleLayerHMM.fit(
            pahmm.names, segs, pahmm.cooperative, config.n_states, config.min_covar,
            config.window, seed=fit_seed, label=key, object_input=inp,
            observe_none=pahmm.observe_none, rest=rest,
            rest_groups=details["rest_object_states"] if config.rest_model else None,
            standardiser=(pahmm.feature_mean, pahmm.feature_std),
        ).with_settings(none_threshold=config.none_threshold, rest_window=config.rest_window)
    hrihmm = SingleLayerHMM.from_pahmm(pahmm)
    bar.update()
    return Models(pahmm, single["hohmm"], single["hohmm_distances"], hrihmm,
                  segments_s=[(a / FPS, b / FPS) for a, b in details["segments"]],
                  script_behaviours=script.behaviours,
                  cooperative=pahmm.cooperative.tolist(), demo_duration_s=script.duration_s,
                  demo_tracker_errors={**demo_logs["tracker_errors"],
                                       "frames": int(len(demo_logs["t"]))})


# ================================================================== trials
def _participant(config: Config, trial_id: int, group: str = "participant"):
    """Participant performer, location index and repetition of ``trial_id``; ``group``
    names the population (``"participant"``, or ``"calibration_participant"``)."""
    from lfd_drake.partners.performers import Performer

    n_loc = len(config.locations)
    n_part = len(config.heights_m)
    loc = trial_id % n_loc
    part = (trial_id // n_loc) % n_part
    rep = trial_id // (n_loc * n_part)
    r = rng(config.participant_seed, group, rep, part)  # the participant's style
    perf = Performer(height_m=config.heights_m[part], speed=float(r.uniform(0.75, 1.3)),
                     amplitude=float(r.uniform(0.8, 1.15)), jitter_rad=0.08,
                     lag_s=0.4, wave_cycles=int(r.integers(2, 5)))
    return perf, loc, part, rep


def _episode(config: Config, models: Models, trial_id: int, seed: int, recording=None,
             group: str = "participant"):
    from lfd_drake.partners.performers import participant_script

    perf, loc, part, rep = _participant(config, trial_id, group)
    script = participant_script(rng(seed, "participant_script"), perf)
    diagram, h = build_diagram(config, models, script=script, kind="participant",
                               height_m=perf.height_m, location=config.locations[loc],
                               seed=seed, recording=recording)
    logs = simulate(diagram, h, script.duration_s, recording)
    return script, logs, {"participant": part, "location": loc, "repetition": rep,
                          "height_m": perf.height_m, "speed": perf.speed,
                          "amplitude": perf.amplitude}


def _scored_trial(config: Config, models: Models, trial_id: int, seed: int, group: str):
    script, logs, info = _episode(config, models, trial_id, seed, group=group)
    return {**info, **analysis.score_trial(config, models.recognisers(), script, logs, seed)}


def run_trial(config: Config, models: Models, trial_id: int, seed: int) -> dict:
    """One participant at one location: record, then score all models and sweeps."""
    return _scored_trial(config, models, trial_id, seed, "participant")


def calibration_trial(config: Config, models: Models, trial_id: int, seed: int) -> dict:
    """:func:`run_trial` for a calibration participant: other people (speeds, amplitudes
    and wave cycles from ``rng(participant_seed, "calibration_participant", ...)``)."""
    return _scored_trial(config, models, trial_id, seed, "calibration_participant")


#: The protocol's batches: the evaluation trials and the calibration trials (other
#: participants; :func:`analysis.calibration_config` drops the noise sweep).
BATCHES = {"evaluation": run_trial, "calibration": calibration_trial}


# ================================================================ episode
def run_episode(config: Config, models: Models, seed: int, out_dir: Path, record: bool) -> dict:
    """One participant (the first, at the middle location) with the recogniser online."""
    out_dir = Path(out_dir)
    trial_id = min(1, len(config.locations) - 1)
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(2.6, -2.4, 2.2), target_xyz=(0.6, 0.0, 1.0)) as rec:
            script, logs, info = _episode(config, models, trial_id, seed, recording=rec)
            rec.save(out_dir / "recording.html")
    else:
        script, logs, info = _episode(config, models, trial_id, seed)
    pa = models.pahmm
    pa.save(out_dir / "pahmm.npz")
    beh = logs["behaviour"][:, 0].astype(int)
    episode_figure(logs, script, pa, out_dir / "episode.png")
    return {**info, "tick_accuracy_online": analysis.episode_accuracy(beh, script, pa),
            "recognised": sorted({pa.names[b] for b in beh if b >= 0}),
            "demo_segments_s": models.segments_s,
            "cooperative": dict(zip(pa.names, map(bool, pa.cooperative), strict=True)),
            "sim_wall_s": logs["wall_s"], "figures": ["episode.png"],
            "model_files": ["pahmm.npz"]}


# =============================================================== evaluate
def evaluate(config: Config, models: Models, ctx):
    """Table III: confusion of PaHMM, HOHMM and HRIHMM over 5 participants x 3 locations."""
    from lfd_drake.eval.report import Report

    # Calibration first (other participants), so that the recogniser running online in the
    # evaluation trials uses the calibrated (gamma, F); the offline scorings set their own
    # gamma and F and do not depend on it.
    calib_out, calib_ok, cal = [], [], None
    if config.calibration_trials > 0:
        calib_out = ctx.run(BATCHES["calibration"], analysis.calibration_config(config),
                            config.calibration_trials, batch="calibration", models=models,
                            desc=f"{NAME} calibration")
        calib_ok = [o.metrics for o in calib_out if o.ok]
        if calib_ok:
            cal = calibrate(calib_ok, config)
    if cal is not None:
        models = dataclasses.replace(models, online_gamma=cal["gamma"],
                                     online_window=cal["window"])
    outcomes = ctx.run(BATCHES["evaluation"], config, ctx.n_trials, batch="evaluation",
                       models=models, desc=NAME)
    ok = [o.metrics for o in outcomes if o.ok]
    n_eval = len(outcomes)
    outcomes = outcomes + calib_out
    if not ok:
        return Report(metrics={"n_trials": n_eval, "n_ok": 0},
                      markdown="All trials failed.", outcomes=outcomes)
    if cal is not None:
        models.online_pahmm().save(Path(ctx.out_dir) / "pahmm_calibrated.npz")
    metrics = analysis.summarise(config, models, ok, outcomes, n_eval, calib_ok, cal)
    figures = evaluate_figures(config, metrics, ctx.out_dir)
    return Report(metrics=metrics, markdown=markdown(config, metrics), figures=figures,
                  outcomes=outcomes)


__all__ = ["BATCHES", "DEFAULT_TRIALS", "MODELS", "NAME", "QUICK_TRIALS", "SUMMARY", "Config",
           "Handles", "Models", "build_diagram", "calibrate", "calibration_trial", "clips",
           "evaluate", "markdown", "occlusion_summary", "offline_features", "online_scores",
           "run_episode", "run_trial", "shared_object_window", "simulate", "teach",
           "user_moving"]
