"""baggage_recognition: a Parallel-HMM behaviour recogniser learned from one demonstration.

The learning and prediction parts of the baggage-handling study (Table I, Table III), read
top to bottom:

* **plant** (kinematic only: a MultibodyPlant used for forward kinematics and drawing, no
  dynamics): Baxter (torso 0.93 m) with a Kinect on its head, the bag, and human models.
  Teaching: two human teachers face each other in front of Baxter -- the *user* and the
  *interaction partner* (the robot's role). Evaluation: one participant (1.62-1.88 m)
  stands at one of three locations in front of Baxter, Baxter plays the partner's part
  (scripted, since the closed-loop controller is not part of this scenario).
* **partners**: :class:`~lfd_drake.systems.baggage.BaggageMotionSource` plays the task
  (take, scan, give, wave) as minimum-jerk joint trajectories between key poses, with each
  person's speed, amplitude and jitter; the bag moves with whoever holds it.
* **sensors**: :class:`~lfd_drake.systems.baggage.SkeletonTracker` (30 Hz, per-joint noise,
  dropouts, occlusion by the bag: frozen or jumping joints) and
  :class:`~lfd_drake.systems.baggage.ObjectDetector` (noise, missed detections), then
  :class:`~lfd_drake.systems.baggage.BaggageFeatures` (16-D user features, object state).
* **learner**: :class:`~lfd_drake.learning.pahmm.PaHMM` fitted to the single demonstration
  (segmentation by return to rest, N = 20 left-right Gaussian HMMs, categorical object HMMs,
  per-state responses), running online in
  :class:`~lfd_drake.systems.baggage.PaHMMRecognizer`; baselines HRIHMM (joints only) and
  HOHMM (joints and the one-hot object state, the PaHMM's own two inputs, in one Gaussian
  HMM) learned from the same segments, plus ``hohmm_distances`` (joints and the continuous
  object-to-torso distances in one Gaussian HMM) as an informative extra. Every model also
  learns a rest hypothesis from the demonstration's frames where the user is at rest;
  *none* is "rest wins" on the last ``Config.rest_window`` frames (``Config.rest_model``;
  see :func:`~lfd_drake.learning.pahmm.decide_two_stage`).
* **metric** (``evaluate``, Sec. IV.E): per-tick predictions over every individual
  cooperative behaviour of 5 participants x 3 locations, on the ticks where the user has
  left the rest pose (:func:`user_moving`), as confusion matrices (row = predicted, column =
  actual) for PaHMM, HOHMM and HRIHMM (and ``hohmm_distances``) on the same recordings;
  the same over all ticks of
  the scripted intervals and with one vote per behaviour instance; sweeps of gamma, the
  window F and the tracking-noise level.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

NAME = "baggage_recognition"
SUMMARY = ("Parallel-HMM recogniser of take/scan/give/wave learned from one two-teacher "
           "demonstration; Table III confusion matrices vs HOHMM and HRIHMM")
N_LOCATIONS = 3
N_PARTICIPANTS = 5
DEFAULT_TRIALS = 45  # 3 repetitions of 5 participants x 3 locations
QUICK_TRIALS = 3  # one participant at the three locations

COOPERATIVE = ("take", "give", "wave")
ROWS = ("take", "give", "wave", "none")
#: Models of Table III (PaHMM, HOHMM on the PaHMM's inputs, HRIHMM).
TABLE_MODELS = ("pahmm", "hohmm", "hrihmm")
#: Everything scored: Table III's models and HOHMM fed the continuous object-to-torso
#: distances instead of the object state (more information than the PaHMM gets).
MODELS = (*TABLE_MODELS, "hohmm_distances")
LABELS = {"pahmm": "PAHMM", "hohmm": "HOHMM", "hrihmm": "HRIHMM",
          "hohmm_distances": "HOHMM (distances)"}
#: Rows of the occlusion sweep's table and figure (see :func:`occlusion_summary`).
OCCLUSION_MODELS = ("pahmm", "pahmm_calibrated", "hohmm", "hrihmm", "hohmm_distances")
OCCLUSION_LABELS = {**LABELS, "pahmm": "PAHMM (default gamma)",
                    "pahmm_calibrated": "PAHMM (gamma calibrated)"}
#: The single-layer Gaussian HMMs with object inputs.
SINGLE_LAYER = ("hohmm", "hohmm_distances")
#: Scorings besides the main one (see :func:`_score_clips`).
OTHER_SCORINGS = ("interval", "instances", "argmax", "threshold")
#: The main scoring split by what the object window holds (see :func:`shared_object_window`).
WINDOW_SCORINGS = ("shared_window", "informative_window")
#: Table III of the paper, rows take/give/wave/none, columns actual take/give/wave (%).
PAPER_CONFUSION = {
    "pahmm": [[83, 0, 0], [0, 100, 0], [17, 0, 100], [0, 0, 0]],
    "hohmm": [[19, 16, 0], [65, 84, 6], [16, 0, 94], [0, 0, 0]],
    "hrihmm": [[14, 22, 3], [85, 78, 26], [1, 0, 71], [0, 0, 0]],
}
CAMERA_P_W = (0.06, 0.0, 1.85)  # Kinect on Baxter's head
#: Ticks by which the logged features trail the true pose (tracker + feature system); a
#: logger samples its port before the tick's updates, so the logged true skeleton already
#: trails it by ``TRUE_LOG_LAG`` and needs only the difference.
FEATURE_LATENCY = 2
TRUE_LOG_LAG = 1
BAXTER_TORSO_P_W = (0.0, 0.0, 1.2)


@dataclass
class Config:
    """Settings of the experiment.

    Attributes:
        n_states: HRI HMM states N (the paper: 20).
        n_object_states: Object HMM states P.
        gamma: Object-model weight of eq. (5) (the paper: 0.4).
        window: Sliding window F in frames (30 = 1 s at 30 Hz).
        min_covar: Variance floor of the Gaussian HMMs (standardised features).
        rest_tol: Rest tolerance (rad) of the segmentation; the same test marks the ticks
            of a participant's behaviour where the user has left rest (the scored ticks,
            see :func:`user_moving`).
        none_threshold: Confidence below which the decision is *none* when there is no rest
            model (the "threshold" scoring; with a rest model *none* is rest winning).
        rest_model: Learn and use the rest hypothesis (all models, both layers) from the
            demonstration's frames where the user is at rest.
        rest_object: The object layer's rest model, ``"sticky"`` (the bag stays where it
            lies, :func:`~lfd_drake.learning.pahmm.sticky_rest_object_model`) or
            ``"histogram"`` (one state emitting the resting places' shares).
        rest_window: Frames on which rest is detected (``F_r`` of
            :func:`~lfd_drake.learning.pahmm.decide_two_stage`, all models; ``None``: the
            models' ``min_observed``, 5; 0: one window for both questions).
        heights_m: The participants' heights.
        locations: Participant positions (x, y) in front of Baxter (facing it).
        noise_scale: Tracker noise multiplier of the main experiment.
        participant_seed: Seed of the participants' styles (speed, amplitude, ...).
        gamma_sweep, window_sweep, noise_sweep: Sweep values.
        occlusion_sweep: Occlusion radii (m) of the tracker's error model
            (:class:`~lfd_drake.systems.baggage.TrackerErrors`; 0.28 is the live one) at
            which the recorded true skeletons are re-tracked offline and scored at each
            window of ``occlusion_windows`` (the paper's argument for the parallel
            structure is robustness to occluded joints, which the live tracker, with the
            camera on Baxter's head and the bag below the hand, rarely produces).
        object_duration_prior: Strength (pseudo-visits of the mean dwell) of the
            Dirichlet duration prior on the object HMMs' transitions
            (:func:`~lfd_drake.learning.pahmm.fit_left_right_categorical`; 0: maximum
            likelihood).
        calibration_trials: Trials of other simulated participants (another
            ``participant_seed``: other speeds, amplitudes and wave cycles) on which gamma
            and F are chosen empirically (:func:`calibrate`), as the paper chose its gamma
            on a separate test set (0: skip). Trials run through heights and locations as
            the evaluation's do, so the default 15 covers every height at every location
            once (6, the earlier default, covered only the two shortest participants).
    """

    n_states: int = 20
    n_object_states: int = 4
    gamma: float = 0.4
    window: int = 30
    min_covar: float = 0.05
    rest_tol: float = 0.25
    none_threshold: float = 0.5
    rest_model: bool = True
    rest_object: str = "sticky"
    rest_window: int | None = None
    object_duration_prior: float = 1.0
    heights_m: tuple[float, ...] = (1.62, 1.68, 1.74, 1.80, 1.88)
    locations: tuple[tuple[float, float], ...] = ((1.3, 0.35), (1.2, 0.0), (1.3, -0.35))
    noise_scale: float = 1.0
    participant_seed: int = 7
    gamma_sweep: tuple[float, ...] = (0.0, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0)
    window_sweep: tuple[int, ...] = (10, 20, 30, 45, 60, 90)
    noise_sweep: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, 3.0)
    occlusion_sweep: tuple[float, ...] = (0.28, 0.4, 0.5, 0.6, 0.8)
    occlusion_windows: tuple[int, ...] = (30, 60)
    calibration_trials: int = 15  # one pass of 5 heights x 3 locations, other styles

    @classmethod
    def quick(cls) -> Config:
        return cls(window_sweep=(15, 30, 60), noise_sweep=(1.0, 3.0), calibration_trials=2,
                   occlusion_sweep=(0.28, 0.8), occlusion_windows=(30,))

    def __post_init__(self):
        if self.n_states < 2 or self.n_object_states < 1:
            raise ValueError(f"n_states must be >= 2 and n_object_states >= 1, got "
                             f"{self.n_states}, {self.n_object_states}")
        if self.gamma < 0:
            raise ValueError(f"gamma must be >= 0, got {self.gamma}")
        if self.window < 1:
            raise ValueError(f"window must be >= 1, got {self.window}")
        if len(self.heights_m) < 1 or len(self.locations) < 1:
            raise ValueError("need at least one participant height and one location")


# ================================================================== diagram
def build_diagram(script, *, kind: str, height_m: float = 1.75, location=(1.2, 0.0),
                  partner_height_m: float = 1.80, pahmm=None, seed: int = 0,
                  noise_scale: float = 1.0, recording=None):
    """The sensing (and, with ``pahmm``, recognition) diagram of one performance.

    Args:
        script: :class:`~lfd_drake.systems.baggage.TaskScript` to play.
        kind: ``"demonstration"`` (two human teachers) or ``"participant"`` (with Baxter).
        height_m: Height of the user / participant.
        location: Participant position in front of Baxter.
        partner_height_m: Height of the partner teacher.
        pahmm: Fitted PaHMM to run online (participant diagrams).
        seed: Seed of the sensors' error generators.
        noise_scale: Tracker noise multiplier.
        recording: Optional :class:`~lfd_drake.systems.recording.Recording`.

    Returns:
        ``(diagram, handles)`` with the plant, instances, systems and loggers.
    """
    from pydrake.geometry import SceneGraph
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput
    from pydrake.systems.rendering import MultibodyPositionToGeometryPose

    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.baggage import (
        RATE_HZ,
        BaggageFeatures,
        BaggageMotionSource,
        ObjectDetector,
        PaHMMRecognizer,
        SkeletonTracker,
        TrackerErrors,
    )
    from lfd_drake.systems.models import add_human, add_model

    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    plant = MultibodyPlant(0.0)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    inst = {"baxter": add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))}
    if kind == "demonstration":
        inst["user"] = add_human(plant, height_m, instance_name="user", X_WB=RigidTransform(
            RollPitchYaw(0, 0, np.pi / 2), [1.25, -0.65, 0.0]))
        inst["partner"] = add_human(plant, partner_height_m, instance_name="partner",
                                    X_WB=RigidTransform(RollPitchYaw(0, 0, -np.pi / 2),
                                                        [1.25, 0.65, 0.0]))
    elif kind == "participant":
        x, y = location
        inst["user"] = add_human(plant, height_m, instance_name="user", X_WB=RigidTransform(
            RollPitchYaw(0, 0, float(np.arctan2(-y, -x))), [x, y, 0.0]))
        inst["partner"] = inst["baxter"]
    else:
        raise ValueError(f"kind must be 'demonstration' or 'participant', got {kind!r}")
    inst["bag"] = add_model(plant, "bag")
    plant.Finalize()

    source = builder.AddNamedSystem("motion", BaggageMotionSource(
        plant, script, inst["user"], inst["partner"], inst["bag"]))
    to_pose = builder.AddNamedSystem("to_pose", MultibodyPositionToGeometryPose(plant))
    builder.Connect(source.get_output_port(), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(),
                    scene_graph.get_source_pose_port(plant.get_source_id()))
    seeds = make_rng(seed, 11).integers(0, 2**31, size=3)
    errors = TrackerErrors(noise_scale=noise_scale)
    trackers = {"user": builder.AddNamedSystem("user_tracker", SkeletonTracker(
        plant, inst["user"], inst["bag"], CAMERA_P_W, errors, seed=int(seeds[0])))}
    if kind == "demonstration":
        trackers["partner"] = builder.AddNamedSystem("partner_tracker", SkeletonTracker(
            plant, inst["partner"], inst["bag"], CAMERA_P_W, errors, seed=int(seeds[1])))
    detector = builder.AddNamedSystem("object_detector", ObjectDetector(
        plant, inst["bag"], seed=int(seeds[2])))
    period = 1.0 / RATE_HZ
    logs = {}
    for name, tr in trackers.items():
        builder.Connect(source.get_output_port(), tr.get_input_port())
        logs[f"{name}_skeleton"] = LogVectorOutput(tr.GetOutputPort("skeleton"), builder, period)
        logs[f"{name}_true"] = LogVectorOutput(tr.GetOutputPort("true_skeleton"), builder,
                                               period)
    builder.Connect(source.get_output_port(), detector.get_input_port())
    logs["object_position"] = LogVectorOutput(detector.get_output_port(), builder, period)
    systems = {"source": source, "trackers": trackers, "detector": detector}
    if kind == "participant":
        features = builder.AddNamedSystem("features", BaggageFeatures(BAXTER_TORSO_P_W))
        builder.Connect(trackers["user"].GetOutputPort("skeleton"),
                        features.GetInputPort("skeleton"))
        builder.Connect(detector.get_output_port(), features.GetInputPort("object_position"))
        systems["features"] = features
        for port in ("user_features", "object_state", "object_distances"):
            logs[port] = LogVectorOutput(features.GetOutputPort(port), builder, period)
        if pahmm is not None:
            rec = builder.AddNamedSystem("recognizer", PaHMMRecognizer(pahmm))
            builder.Connect(features.GetOutputPort("user_features"),
                            rec.GetInputPort("user_features"))
            builder.Connect(features.GetOutputPort("object_state"),
                            rec.GetInputPort("object_state"))
            systems["recognizer"] = rec
            for port in ("behaviour", "confidence", "state", "response_c"):
                logs[port] = LogVectorOutput(rec.GetOutputPort(port), builder, period)
    if recording is not None:
        recording.add_to_builder(builder, scene_graph)
    diagram = builder.Build()
    return diagram, {"plant": plant, "instances": inst, "systems": systems, "logs": logs,
                     "scene_graph": scene_graph}


def simulate(diagram, handles, duration_s: float, recording=None) -> dict:
    """Runs the diagram for ``duration_s`` and returns the logs as arrays (and wall time)."""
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
        for name, tr in handles["systems"]["trackers"].items()}}
    for name, logger in handles["logs"].items():
        log = logger.FindLog(ctx)
        out[name] = log.data().T.copy()
        out["t"] = log.sample_times().copy()
    return out


# ================================================================ teaching
def _demonstration(config: Config, seed: int):
    from lfd_drake.learning.pahmm import Demonstration
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.baggage import Performer, demonstration_script

    script = demonstration_script(make_rng(seed, 0), Performer(1.75, jitter_rad=0.0),
                                  Performer(1.80, jitter_rad=0.0))
    diagram, h = build_diagram(script, kind="demonstration", seed=seed,
                               noise_scale=config.noise_scale)
    logs = simulate(diagram, h, script.duration_s)
    demo = Demonstration(logs["user_skeleton"].reshape(-1, 7, 3),
                         logs["partner_skeleton"].reshape(-1, 7, 3), logs["object_position"])
    return demo, script, logs


def teach(config: Config, seed: int, progress: bool = True) -> dict:
    """Simulates the single two-teacher demonstration and fits PaHMM, HOHMM and HRIHMM.

    HOHMM gets the PaHMM's two inputs (joint features, object state one-hot) in one vector;
    ``hohmm_distances`` the joint features and the object-to-torso distances.
    """
    from tqdm.auto import tqdm

    from lfd_drake.learning.pahmm import PaHMM, SingleLayerHMM, single_layer_observations

    bar = tqdm(total=3, desc=f"{NAME} teach", disable=not progress, leave=False)
    demo, script, demo_logs = _demonstration(config, seed)
    bar.update()
    pahmm, details = PaHMM.fit(demo, config.n_states, config.n_object_states,
                               gamma=config.gamma, window=config.window,
                               min_covar=config.min_covar, rest_tol=config.rest_tol,
                               seed=seed, return_details=True, rest_model=config.rest_model,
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
            config.window, seed=seed, label=key, object_input=inp,
            observe_none=pahmm.observe_none, rest=rest,
            rest_groups=details["rest_object_states"] if config.rest_model else None,
            standardiser=(pahmm.feature_mean, pahmm.feature_std),
        ).with_settings(none_threshold=config.none_threshold, rest_window=config.rest_window)
    hrihmm = SingleLayerHMM.from_pahmm(pahmm)
    bar.update()
    bar.close()
    fps = 30.0
    return {"pahmm": pahmm, **single, "hrihmm": hrihmm,
            "segments_s": [(a / fps, b / fps) for a, b in details["segments"]],
            "script_behaviours": script.behaviours,
            "cooperative": pahmm.cooperative.tolist(),
            "demo_duration_s": script.duration_s,
            "demo_tracker_errors": {**demo_logs["tracker_errors"],
                                    "frames": int(len(demo_logs["t"]))}}


# ================================================================== trials
def _participant(config: Config, trial_id: int):
    """Participant performer, location index and repetition of ``trial_id``."""
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.baggage import Performer

    n_loc = len(config.locations)
    n_part = len(config.heights_m)
    loc = trial_id % n_loc
    part = (trial_id // n_loc) % n_part
    rep = trial_id // (n_loc * n_part)
    r = make_rng(config.participant_seed, rep, part)
    perf = Performer(height_m=config.heights_m[part], speed=float(r.uniform(0.75, 1.3)),
                     amplitude=float(r.uniform(0.8, 1.15)), jitter_rad=0.08,
                     lag_s=0.4, wave_cycles=int(r.integers(2, 5)))
    return perf, loc, part, rep


def _clips(script, n_ticks: int, latency: int = FEATURE_LATENCY):
    """Tick ranges of the cooperative behaviours (the user's motion), shifted by latency."""
    out = []
    for name, t0, t1 in script.behaviours:
        if name in COOPERATIVE:
            a = min(n_ticks, int(round(t0 * 30.0)) + latency)
            b = min(n_ticks, int(round(t1 * 30.0)) + latency)
            out.append((name, a, b))
    return out


def user_moving(true_skeleton, rest_tol: float = 0.25,
                latency: int = FEATURE_LATENCY - TRUE_LOG_LAG) -> np.ndarray:
    """``(T,)`` bool: the user's true arm pose is away from its rest pose, shifted by the
    pipeline latency. The default shift is for the *logged* true skeleton, which already
    trails the pose by ``TRUE_LOG_LAG`` ticks: ``FEATURE_LATENCY - TRUE_LOG_LAG`` more puts
    it on the features' ticks.

    The same test as the segmentation of the demonstration (:func:`away_from_rest` on the
    arm angles, rest pose from the first 0.5 s, ``rest_tol`` rad), applied to the recorded
    true skeleton. A scripted behaviour interval starts and ends with minimum-jerk moves
    whose first and last ~0.3 s leave the arm within ``rest_tol`` of rest: there the user
    is still standing at rest and no recogniser can (or should) name a behaviour yet, so
    those ticks belong to no behaviour and are not scored in the main confusion matrices.
    """
    from lfd_drake.learning.pahmm import arm_angles, away_from_rest

    sk = np.asarray(true_skeleton, dtype=float).reshape(-1, 7, 3)
    away = away_from_rest(arm_angles(sk), 30.0, rest_tol)
    return np.concatenate([np.zeros(latency, dtype=bool), away])[:len(away)]


def shared_object_window(object_states, window: int) -> np.ndarray:
    """``(T,)`` bool: the object window of each tick holds nothing that tells the two
    hand-overs apart.

    The window is the last ``window`` frames of the clip up to and including the tick (the
    frames the object layer's score covers, :class:`~lfd_drake.learning.pahmm.WindowScorer`);
    it is *shared* when every observed object state in it is *between* (3) -- the middle of a
    hand-over, which take (user -> between -> partner) and give (partner -> between -> user)
    both contain -- or no state was observed (misses, 0). Such a window scores take and give
    alike in the object layer, whatever came before it.
    """
    o = np.asarray(object_states, dtype=int)
    telling = (o != 3) & (o > 0)
    c = np.concatenate([[0], np.cumsum(telling)])
    t = np.arange(len(o))
    lo = np.maximum(0, t - int(window) + 1)
    return (c[t + 1] - c[lo]) == 0


def _decide_series(ll_h, n_h, ll_o, n_o, gamma, cand, min_obs, thr, dim, rest_h=None,
                   rest_o=None, tail=None):
    """Decisions over a clip: :func:`decide`, or with the rest hypothesis
    (:func:`decide_with_rest`) when ``rest_h`` (and, with an object layer, ``rest_o``) are
    the rest model's window log-likelihoods, and with rest detected on the last frames
    (:func:`decide_two_stage`) when ``tail`` holds the ticks' tail scores (the object
    parts are dropped when ``ll_o`` is ``None``)."""
    from lfd_drake.learning.pahmm import decide, decide_two_stage, decide_with_rest

    kw = {"candidates": cand, "min_observed": min_obs, "none_threshold": thr,
          "dim_hri": dim}
    out = []
    for t in range(len(ll_h)):
        lo = None if ll_o is None else ll_o[t]
        no = 0 if n_o is None else int(n_o[t])
        if rest_h is None:
            out.append(decide(ll_h[t], int(n_h[t]), lo, no, gamma, **kw)[0])
            continue
        ro = None if rest_o is None else rest_o[t]
        if tail is None:
            out.append(decide_with_rest(ll_h[t], int(n_h[t]), lo, no, gamma, rest_h[t], ro,
                                        **kw)[0])
            continue
        th, tn, to, tno, trh, tro = tail[t]
        tl = (th, tn, None, 0, trh, None) if ll_o is None else (th, tn, to, tno, trh, tro)
        out.append(decide_two_stage((ll_h[t], int(n_h[t]), lo, no, rest_h[t], ro), tl,
                                    gamma, **kw)[0])
    return np.array(out)


def _count(pred, actual: str, names, counts: np.ndarray, skip: int, mask=None) -> None:
    """Adds the predictions ``pred[skip:]`` (where ``mask``, if given) to column ``actual``."""
    col = COOPERATIVE.index(actual)
    keep = np.ones(len(pred), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    for p in np.asarray(pred)[skip:][keep[skip:]]:
        row = 3 if p < 0 or names[p] not in COOPERATIVE else COOPERATIVE.index(names[p])
        counts[row, col] += 1


def _vote(pred, names, skip: int, mask=None) -> int:
    """One prediction per behaviour instance: the row (take/give/wave/none) most often
    predicted on the scored ticks, ignoring *none* ticks; *none* only if every tick is."""
    counts = np.zeros((4, 3))
    _count(pred, "take", names, counts, skip, mask)
    votes = counts[:3, 0]
    return int(np.argmax(votes)) if votes.sum() > 0 else 3


def _score_clips(models, clips, feats, obj, dist, gammas, window, moving=None,
                 argmax: bool = False):
    """Confusion counts (4 x 3) of the three models on the clips for one window length.

    Only ticks where ``moving`` (:func:`user_moving`) is set are counted; ``"interval"``
    holds the same counts over every tick of the scripted intervals (no mask) and
    ``"instances"`` one count per behaviour instance (:func:`_vote` over the scored ticks).
    The main decision uses the models' rest hypothesis when they have one (*none* = rest
    wins, see :func:`~lfd_drake.learning.pahmm.decide`). With ``argmax``, ``"argmax"``
    holds the scored-tick counts of the bare argmax over the behaviours (no rest model, no
    confidence threshold, *none* only when every model abstains) and ``"threshold"`` those
    of the decision without rest model, *none* below the confidence ``none_threshold``.
    """
    pa = models["pahmm"].with_settings(window=window)
    single = {k: models[k].with_settings(window=window) for k in SINGLE_LAYER}
    names = pa.names
    cand = pa.cooperative
    skip = pa.min_observed - 1

    def empty():
        return {"pahmm": {g: np.zeros((4, 3)) for g in gammas},
                **{m: np.zeros((4, 3)) for m in MODELS if m != "pahmm"}}

    out, full, inst, amax, thr_only = empty(), empty(), empty(), empty(), empty()
    shared_c, informative_c = empty(), empty()
    for name, a, b in clips:
        mask = None if moving is None else moving[a:b]
        shared = shared_object_window(obj[a:b], window)
        scored = np.ones(b - a, dtype=bool) if mask is None else np.asarray(mask, bool)
        ws = pa.window_scores(feats[a:b], obj[a:b])
        preds = {}
        hs = {k: sl.window_scores(sl.observations(feats[a:b], obj[a:b], dist[a:b]))
              for k, sl in single.items()}

        def series(m, g, thr, rest=True, ws=ws, hs=hs):
            if m in single:
                h = hs[m]
                return _decide_series(h["ll"], h["n"], None, None, 0.0, cand,
                                      single[m].min_observed, thr, single[m].n_features,
                                      h.get("ll_rest") if rest else None,
                                      tail=h.get("tail") if rest else None)
            obj_ll = (None, None) if m == "hrihmm" else (ws["ll_obj"], ws["n_obj"])
            rest_ll = (ws.get("ll_rest_hri"), None if m == "hrihmm" else
                       ws.get("ll_rest_obj")) if rest else (None, None)
            return _decide_series(ws["ll_hri"], ws["n_hri"], *obj_ll, g or 0.0, cand,
                                  pa.min_observed, thr, pa.means.shape[2], *rest_ll,
                                  tail=ws.get("tail") if rest else None)

        keys = [("pahmm", g) for g in gammas] + [(m, None) for m in MODELS if m != "pahmm"]
        for m, g in keys:
            thr = single[m].none_threshold if m in single else pa.none_threshold
            preds[(m, g)] = series(m, g, thr)
            if argmax:
                for dst, pred in ((amax, series(m, g, 0.0, rest=False)),
                                  (thr_only, series(m, g, thr, rest=False))):
                    _count(pred, name, names, dst[m][g] if g is not None else dst[m], skip,
                           mask)
        for (m, g), pred in preds.items():
            for dst, msk in ((out, mask), (full, None), (shared_c, scored & shared),
                             (informative_c, scored & ~shared)):
                _count(pred, name, names, dst[m][g] if g is not None else dst[m], skip, msk)
            (inst[m][g] if g is not None else inst[m])[
                _vote(pred, names, skip, mask), COOPERATIVE.index(name)] += 1
    out["interval"], out["instances"] = full, inst
    out["shared_window"], out["informative_window"] = shared_c, informative_c
    if argmax:
        out["argmax"], out["threshold"] = amax, thr_only
    return out


def online_scores(online, clips, moving, names, skip_s: float = 1.0):
    """What the recogniser running in the diagram did (``PaHMMRecognizer``'s ``behaviour``
    output, anchored by its own motion-onset restarts rather than at the scripted clip
    starts of :func:`_score_clips`).

    Returns ``(confusion counts (4, 3) over the scored ticks of the cooperative clips,
    n_rest, n_named_at_rest)``: rest ticks are those where the user's true pose is at rest
    (``~moving``) outside every cooperative clip -- waiting between behaviours, during the
    partner's scan -- after the first ``skip_s``; the right output there is *none*.
    """
    from lfd_drake.systems.baggage import RATE_HZ

    online = np.asarray(online, dtype=int)
    counts = np.zeros((4, 3))
    inside = np.zeros(len(online), dtype=bool)
    for name, a, b in clips:
        _count(online[a:b], name, names, counts, 0, moving[a:b])
        inside[a:b] = True
    rest = ~np.asarray(moving, dtype=bool) & ~inside
    rest[:int(round(skip_s * RATE_HZ))] = False
    return counts, int(rest.sum()), int(np.count_nonzero(online[rest] >= 0))


def _at_gamma(counts: dict, gamma: float) -> dict:
    """The per-model counts of :func:`_score_clips` with the PaHMM at ``gamma``."""
    return {m: counts[m][gamma] if m == "pahmm" else counts[m] for m in MODELS}


def _offline_features(true_skel, bag_p, errors_scale, seed, occlusion_radius_m=None,
                      stats=None):
    """Re-track recorded true points with another noise level (numpy, same error model).

    The recorded points trail the true pose by ``TRUE_LOG_LAG`` ticks, the live features by
    ``FEATURE_LATENCY``: the re-tracked rows are delayed by the difference (leading rows
    unobserved), so that row ``k`` lines up with the live features and the clips.
    ``occlusion_radius_m`` replaces the tracker's occlusion radius (the sphere around the
    bag that hides an elbow or wrist behind it); ``stats`` (a dict), if given, receives
    the re-tracking's ``occluded_joint_frames`` and ``frames``. The noise and dropout
    draws come from one stream and the occlusion episodes' draws from another, so calls
    with the same ``seed`` and noise level get the same noise and dropouts at every
    occlusion radius.
    """
    from lfd_drake.learning.pahmm import (
        UserFeatureExtractor,
        arm_angles,
        object_distances,
        object_state,
    )
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.baggage import SkeletonNoise, TrackerErrors

    errors = TrackerErrors(noise_scale=errors_scale)
    if occlusion_radius_m is not None:
        errors = replace(errors, occlusion_radius_m=float(occlusion_radius_m))
    noise = SkeletonNoise(make_rng(seed, 23), CAMERA_P_W, errors,
                          occlusion_rng=make_rng(seed, 24))
    ex = UserFeatureExtractor()
    feats, obj, dist = [], [], []
    for t in range(len(true_skel)):
        pts, _ = noise.apply(true_skel[t].reshape(7, 3), bag_p[t])
        feats.append(ex.step(arm_angles(pts)))
        if np.all(np.isfinite(pts[0])):
            obj.append(object_state(bag_p[t], pts[0], BAXTER_TORSO_P_W))
            dist.append(object_distances(bag_p[t], pts[0], BAXTER_TORSO_P_W)
                        if np.all(np.isfinite(bag_p[t])) else (np.nan, np.nan))
        else:
            obj.append(-1)
            dist.append((np.nan, np.nan))
    if stats is not None:
        stats.update(occluded_joint_frames=int(noise.n_occluded), frames=len(true_skel))
    d = FEATURE_LATENCY - TRUE_LOG_LAG
    feats, obj, dist = np.array(feats), np.array(obj, dtype=int), np.array(dist, dtype=float)
    if d > 0:
        feats = np.concatenate([np.full((d, feats.shape[1]), np.nan), feats[:-d]])
        obj = np.concatenate([np.full(d, -1, dtype=int), obj[:-d]])
        dist = np.concatenate([np.full((d, 2), np.nan), dist[:-d]])
    return feats, obj, dist


def _episode(config: Config, models, trial_id: int, seed: int, recording=None):
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.baggage import participant_script

    perf, loc, part, rep = _participant(config, trial_id)
    script = participant_script(make_rng(seed, 1), perf)
    diagram, h = build_diagram(script, kind="participant", height_m=perf.height_m,
                               location=config.locations[loc],
                               pahmm=models.get("pahmm_online", models["pahmm"]),
                               seed=seed, noise_scale=config.noise_scale, recording=recording)
    logs = simulate(diagram, h, script.duration_s, recording)
    return script, logs, {"participant": part, "location": loc, "repetition": rep,
                          "height_m": perf.height_m, "speed": perf.speed,
                          "amplitude": perf.amplitude}


def run_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """One participant at one location: record, then score all models and sweeps."""
    script, logs, info = _episode(config, models, trial_id, seed)
    feats = logs["user_features"]
    obj = np.round(logs["object_state"][:, 0]).astype(int)
    dist = logs["object_distances"]
    clips = _clips(script, len(feats))
    moving = user_moving(logs["user_true"], config.rest_tol,
                         latency=FEATURE_LATENCY - TRUE_LOG_LAG)
    gammas = sorted(set(config.gamma_sweep) | {config.gamma})
    windows = sorted(set(config.window_sweep) | {config.window})
    by_window = {w: _score_clips(models, clips, feats, obj, dist, gammas, w, moving,
                                 argmax=w == config.window) for w in windows}
    main = by_window[config.window]
    # Noise sweep: re-track the recorded true skeleton offline at each level.
    true_skel = logs["user_true"]
    bag_p = logs["object_position"]
    noise = {}
    for lvl in config.noise_sweep:
        f2, o2, d2 = _offline_features(true_skel, bag_p, lvl, seed)
        res = _score_clips(models, clips, f2, o2, d2, [config.gamma], config.window, moving)
        noise[lvl] = _at_gamma(res, config.gamma)
    # Occlusion sweep: the same, at the main noise level, with a larger occluding sphere
    # around the bag (more elbow and wrist frames hidden behind it), at each window of
    # occlusion_windows; the PaHMM at every gamma of the sweep (keyed "pahmm@gamma").
    occlusion = {}
    for r in config.occlusion_sweep:
        stats: dict = {}
        f2, o2, d2 = _offline_features(true_skel, bag_p, config.noise_scale, seed, r, stats)
        row: dict = {"occluded_joint_frames": stats["occluded_joint_frames"]}
        for w in config.occlusion_windows:
            res = _score_clips(models, clips, f2, o2, d2, gammas, w, moving)
            row[str(w)] = {**{m: res[m] for m in MODELS if m != "pahmm"},
                           **{f"pahmm@{g}": res["pahmm"][g] for g in gammas}}
        occlusion[str(r)] = row
    # Per-tick cost of the recogniser (pure step, M behaviours, N states, window F).
    pa = models["pahmm"]
    pa.reset()
    n = min(len(feats), 150)
    t0 = time.perf_counter()
    for t in range(n):
        pa.step(feats[t], int(obj[t]))
    step_us = (time.perf_counter() - t0) / max(n, 1) * 1e6
    online = logs["behaviour"][:, 0].astype(int)
    on_counts, n_rest, n_named = online_scores(online, clips, moving, pa.names)
    return {
        **info,
        "confusion": _at_gamma(main, config.gamma),
        **{f"confusion_{k}": _at_gamma(main[k], config.gamma)
           for k in (*OTHER_SCORINGS, *WINDOW_SCORINGS)},
        "gamma_window_sweep": {str(w): {str(g): by_window[w]["pahmm"][g] for g in gammas}
                               for w in windows},
        "window_sweep": {str(w): _at_gamma(by_window[w], config.gamma) for w in windows},
        "noise_sweep": {str(k): v for k, v in noise.items()},
        "occlusion_sweep": occlusion,
        "recognizer_step_us": step_us,
        "online_recognised": sorted({pa.names[b] for b in online if b >= 0}),
        "online_confusion": on_counts, "online_rest_ticks": n_rest,
        "online_named_at_rest": n_named,
        "sim_wall_s": logs["wall_s"],
        "tracker_errors": logs["tracker_errors"]["user"],
        "n_ticks": len(feats),
    }


# ================================================================ episode
def run_episode(config: Config, models, seed: int, out_dir: Path, record: bool) -> dict:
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
    pa = models["pahmm"]
    pa.save(out_dir / "pahmm.npz")
    beh = logs["behaviour"][:, 0].astype(int)
    clips = _clips(script, len(beh))
    per = {}
    for name, a, b in clips:
        seg = beh[a + pa.min_observed:b]
        per[name] = float(np.mean([b_ >= 0 and pa.names[b_] == name for b_ in seg])) \
            if len(seg) else 0.0
    _episode_figure(logs, script, pa, out_dir / "episode.png")
    return {**info, "tick_accuracy_online": per,
            "recognised": sorted({pa.names[b] for b in beh if b >= 0}),
            "demo_segments_s": models["segments_s"],
            "cooperative": dict(zip(pa.names, map(bool, pa.cooperative), strict=True)),
            "sim_wall_s": logs["wall_s"], "figures": ["episode.png"],
            "model_files": ["pahmm.npz"]}


def _episode_figure(logs, script, pa, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = logs["t"]
    fig, ax = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    colours = {"take": "tab:blue", "scan": "tab:gray", "give": "tab:orange",
               "wave": "tab:green"}
    for name, t0, t1 in script.behaviours:
        for a in ax:
            a.axvspan(t0, t1, color=colours[name], alpha=0.12)
        ax[0].text((t0 + t1) / 2, 3.6, name, ha="center")
    beh = logs["behaviour"][:, 0]
    ax[0].step(t, beh, where="post", color="k")
    ax[0].set_yticks(range(-1, len(pa.names)), ["none", *pa.names])
    ax[0].set_ylabel("recognised")
    ax[0].set_ylim(-1.5, 4.2)
    conf = logs["confidence"]
    for m, name in enumerate(pa.names):
        ax[1].plot(t, conf[:, m], color=colours.get(name, None), label=name)
    ax[1].set_ylabel("confidence eq. (5)")
    ax[1].legend(loc="upper right", ncol=4)
    ax[2].step(t, logs["object_state"][:, 0], where="post", label="object state")
    ax[2].step(t, logs["state"][:, 0] / 5.0, where="post", label="Viterbi state / 5")
    ax[2].set_ylabel("object / state")
    ax[2].set_xlabel("time (s)")
    ax[2].legend(loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


# =============================================================== evaluate
def _percent(counts) -> np.ndarray:
    c = np.asarray(counts, dtype=float)
    return 100.0 * c / np.maximum(c.sum(axis=0, keepdims=True), 1.0)


def _accuracy(counts) -> float:
    return float(np.mean(np.diag(_percent(counts)[:3])) / 100.0)


def _diagonal_or_none(counts) -> list:
    """Per-behaviour accuracy (fraction), ``None`` for a behaviour with no counted tick."""
    c = np.asarray(counts, dtype=float)
    n = c.sum(axis=0)
    return [float(c[i, i] / n[i]) if n[i] > 0 else None for i in range(len(COOPERATIVE))]


def calibrate(rows: list[dict], config: Config) -> dict:
    """Choose each model's free decision settings on calibration trials (other participants).

    The paper chose gamma "empirically by creating a test dataset of repeated behaviors and
    selecting a value that maximizes accurate behavior predictions"; it does not give F, so
    the same search covers both: for the PaHMM the pair of ``config.gamma_sweep`` x
    ``config.window_sweep`` with the highest mean accuracy (diagonal mean over take, give,
    wave) summed over ``rows``, ties going to the pair nearest the defaults (gamma first,
    then F). The baselines have no gamma; each gets its own best F by the same rule, so
    the comparison of calibrated models is as fair as that of the defaults.

    Returns ``{"gamma", "gamma_key", "window", "accuracy": {F: {gamma: acc}}, "n_trials",
    "baselines": {model: {"window", "accuracy": {F: acc}}}}``.
    """
    windows = list(rows[0]["gamma_window_sweep"])
    acc = {w: {g: _accuracy(np.sum([np.asarray(r["gamma_window_sweep"][w][g])
                                    for r in rows], axis=0))
               for g in rows[0]["gamma_window_sweep"][w]} for w in windows}
    pairs = [(w, g) for w in windows for g in acc[w]]
    w_star, g_star = max(pairs, key=lambda p: (acc[p[0]][p[1]],
                                               -abs(float(p[1]) - config.gamma),
                                               -abs(int(p[0]) - config.window)))
    baselines = {}
    for m in MODELS:
        if m == "pahmm":
            continue
        acc_m = {w: _accuracy(np.sum([np.asarray(r["window_sweep"][w][m]) for r in rows],
                                     axis=0)) for w in rows[0]["window_sweep"]}
        w_m = max(acc_m, key=lambda w: (acc_m[w], -abs(int(w) - config.window)))
        baselines[m] = {"window": int(w_m), "accuracy": acc_m}
    return {"gamma": float(g_star), "gamma_key": g_star, "window": int(w_star),
            "accuracy": acc, "n_trials": len(rows), "baselines": baselines}


def occlusion_summary(rows: list[dict], calib_rows: list[dict], config: Config) -> dict:
    """``{radius: {"occluded_arm_joint_share", F: {model: accuracy}}}`` of the occlusion
    sweep over the evaluation ``rows``.

    Models: the baselines, ``pahmm`` at ``config.gamma``, ``pahmm@gamma`` at every gamma of
    the sweep, and -- with calibration rows -- ``pahmm_calibrated``: the PaHMM at the
    gamma that is best on the calibration trials re-tracked with the same radius and scored
    with the same F (ties to the gamma nearest ``config.gamma``), the paper's "obtain gamma
    empirically" applied to each tracking condition; the chosen gamma is
    ``gamma_calibrated``.
    """
    out: dict = {}
    if not rows or not rows[0].get("occlusion_sweep"):
        return out
    n_arm = 4 * sum(r["n_ticks"] for r in rows)
    for k in rows[0]["occlusion_sweep"]:
        entry: dict = {"occluded_arm_joint_share": sum(
            r["occlusion_sweep"][k]["occluded_joint_frames"] for r in rows) / max(n_arm, 1)}
        for w in map(str, config.occlusion_windows):
            keys = list(rows[0]["occlusion_sweep"][k][w])
            acc = {m: _accuracy(np.sum([np.asarray(r["occlusion_sweep"][k][w][m])
                                        for r in rows], axis=0)) for m in keys}
            acc["pahmm"] = acc[f"pahmm@{config.gamma}"]
            cal_rows = [r for r in calib_rows if k in r.get("occlusion_sweep", {})]
            if cal_rows:
                gk = [m for m in keys if m.startswith("pahmm@")]
                cacc = {m: _accuracy(np.sum([np.asarray(r["occlusion_sweep"][k][w][m])
                                             for r in cal_rows], axis=0)) for m in gk}
                best = max(gk, key=lambda m: (cacc[m], -abs(float(m[6:]) - config.gamma)))
                acc["pahmm_calibrated"] = acc[best]
                acc["gamma_calibrated"] = float(best[6:])
            entry[w] = acc
        out[k] = entry
    return out


def evaluate(config: Config, models, ctx):
    """Table III: confusion of PaHMM, HOHMM and HRIHMM over 5 participants x 3 locations."""
    from lfd_drake.eval.report import Report

    # Calibration first (other participants), so that the recogniser running online in the
    # evaluation trials uses the calibrated (gamma, F); the offline scorings set their own
    # gamma and F and do not depend on it.
    calib_out, calib_ok, cal = [], [], None
    if config.calibration_trials > 0:
        calib = replace(config, participant_seed=config.participant_seed + 101,
                        noise_sweep=())
        calib_out = ctx.run(run_trial, calib, config.calibration_trials, models=models,
                            desc=f"{NAME} calibration", seed_offset=100_003)
        calib_ok = [o.metrics for o in calib_out if o.ok]
        if calib_ok:
            cal = calibrate(calib_ok, config)
    online_pa = models["pahmm"] if cal is None else models["pahmm"].with_settings(
        gamma=cal["gamma"], window=cal["window"])
    outcomes = ctx.run(run_trial, config, ctx.n_trials,
                       models={**models, "pahmm_online": online_pa}, desc=NAME)
    ok = [o.metrics for o in outcomes if o.ok]
    n_eval = len(outcomes)
    outcomes = outcomes + calib_out
    metrics: dict = {"n_trials": n_eval, "n_ok": len(ok)}
    if not ok:
        return Report(metrics=metrics, markdown="All trials failed.", outcomes=outcomes)
    conf = {m: np.sum([np.asarray(r["confusion"][m]) for r in ok], axis=0) for m in MODELS}
    if cal is not None:
        metrics["calibration"] = cal
        online_pa.save(Path(ctx.out_dir) / "pahmm_calibrated.npz")
        w_star, g_star = str(cal["window"]), cal["gamma_key"]
        conf["pahmm_calibrated"] = np.sum(
            [np.asarray(r["gamma_window_sweep"][w_star][g_star]) for r in ok], axis=0)
        for m, b in cal["baselines"].items():
            conf[f"{m}_calibrated"] = np.sum(
                [np.asarray(r["window_sweep"][str(b["window"])][m]) for r in ok], axis=0)
    metrics["confusion"] = {m: (_percent(c) / 100.0).tolist() for m, c in conf.items()}
    # The same over every tick of the scripted intervals (rest ticks included), with one
    # vote per behaviour instance, ..., and split by the object window's content (mean
    # accuracy over the behaviours that have counted ticks).
    for k in (*OTHER_SCORINGS, *WINDOW_SCORINGS):
        ck = {m: np.sum([np.asarray(r[f"confusion_{k}"][m]) for r in ok], axis=0)
              for m in MODELS}
        metrics[f"confusion_{k}"] = {m: (_percent(c) / 100.0).tolist() for m, c in ck.items()}
        metrics[f"accuracy_{k}"] = {
            m: float(np.mean([v for v in _diagonal_or_none(c) if v is not None] or [0.0]))
            for m, c in ck.items()}
        metrics[f"per_behaviour_accuracy_{k}"] = {
            m: dict(zip(COOPERATIVE, _diagonal_or_none(c), strict=True))
            for m, c in ck.items()}
    # Share of the scored ticks whose object window is shared by the two hand-overs.
    n_shared = np.sum([np.asarray(r["confusion_shared_window"]["pahmm"]) for r in ok],
                      axis=0).sum(axis=0)
    metrics["shared_window_share"] = dict(zip(
        COOPERATIVE, (n_shared / np.maximum(conf["pahmm"].sum(axis=0), 1.0)).tolist(),
        strict=True))
    oc = np.sum([np.asarray(r["online_confusion"]) for r in ok], axis=0)
    n_rest = sum(r["online_rest_ticks"] for r in ok)
    metrics["online"] = {
        "gamma": float(online_pa.gamma), "window": int(online_pa.window),
        "confusion": (_percent(oc) / 100.0).tolist(), "accuracy": _accuracy(oc),
        "per_behaviour_accuracy": dict(zip(COOPERATIVE, _diagonal_or_none(oc), strict=True)),
        "named_at_rest": sum(r["online_named_at_rest"] for r in ok) / max(n_rest, 1),
        "n_rest_ticks": n_rest}
    metrics["confusion_counts"] = {m: c.astype(int).tolist() for m, c in conf.items()}
    metrics["accuracy"] = {m: _accuracy(c) for m, c in conf.items()}
    metrics["per_behaviour_accuracy"] = {
        m: dict(zip(COOPERATIVE, (np.diag(_percent(c)[:3]) / 100.0).tolist(),
                    strict=True)) for m, c in conf.items()}
    metrics["recognizer_step_us"] = float(np.mean([r["recognizer_step_us"] for r in ok]))
    # Accuracy per repetition (the "across seeds" spread).
    reps = sorted({r["repetition"] for r in ok})
    metrics["accuracy_by_repetition"] = {
        m: [_accuracy(np.sum([np.asarray(r["confusion"][m]) for r in ok
                              if r["repetition"] == k], axis=0)) for k in reps]
        for m in MODELS}
    metrics["per_participant_accuracy"] = {
        m: [_accuracy(np.sum([np.asarray(r["confusion"][m]) for r in ok
                              if r["participant"] == k], axis=0))
            for k in sorted({r["participant"] for r in ok})] for m in MODELS}
    by_gamma = [r["gamma_window_sweep"][str(config.window)] for r in ok]
    gkeys = list(by_gamma[0])
    metrics["gamma_sweep"] = {g: _accuracy(np.sum([np.asarray(r[g]) for r in by_gamma],
                                                  axis=0)) for g in gkeys}
    wkeys = list(ok[0]["window_sweep"])
    metrics["window_sweep"] = {w: {m: _accuracy(np.sum([np.asarray(r["window_sweep"][w][m])
                                                        for r in ok], axis=0))
                                   for m in MODELS} for w in wkeys}
    metrics["window_sweep_per_behaviour"] = {
        w: {m: dict(zip(COOPERATIVE, _diagonal_or_none(np.sum(
            [np.asarray(r["window_sweep"][w][m]) for r in ok], axis=0)), strict=True))
            for m in MODELS} for w in wkeys}
    nkeys = list(ok[0]["noise_sweep"])
    metrics["noise_sweep"] = {k: {m: _accuracy(np.sum([np.asarray(r["noise_sweep"][k][m])
                                                       for r in ok], axis=0))
                                  for m in MODELS} for k in nkeys}
    metrics["occlusion_sweep"] = occlusion_summary(ok, calib_ok, config)
    # Calibration trials (other participants, for gamma) are listed after the evaluation
    # trials; their trial ids restart at 0, so each row names its set.
    metrics["per_trial"] = [{"trial_id": o.trial_id, "seed": o.seed, "ok": o.ok,
                             "set": "evaluation" if i < n_eval else "calibration",
                             **({k: o.metrics[k] for k in ("participant", "location",
                                                           "height_m", "speed", "amplitude")}
                                if o.ok else {}),
                             "accuracy": {m: _accuracy(o.metrics["confusion"][m])
                                          for m in MODELS} if o.ok else None}
                            for i, o in enumerate(outcomes)]
    # How often the tracker's error modes fired (occlusion: an elbow or wrist hidden by the
    # bag, counted per joint and frame; dropout: the whole skeleton lost).
    n_frames = sum(r["n_ticks"] for r in ok)
    n_occ = sum(r["tracker_errors"]["occluded_joint_frames"] for r in ok)
    metrics["tracker_errors"] = {
        "frames": n_frames, "occluded_joint_frames": n_occ,
        "dropout_frames": sum(r["tracker_errors"]["dropout_frames"] for r in ok),
        "occluded_arm_joint_share": n_occ / max(4 * n_frames, 1),
        "demonstration": models.get("demo_tracker_errors")}
    metrics["demo_segments_s"] = models["segments_s"]
    metrics["cooperative"] = dict(zip(models["pahmm"].names,
                                      map(bool, models["pahmm"].cooperative), strict=True))
    figures = _evaluate_figures(config, metrics, ctx.out_dir)
    return Report(metrics=metrics, markdown=_markdown(config, metrics), figures=figures,
                  outcomes=outcomes)


def _markdown(config: Config, metrics: dict) -> str:
    lines = ["## Table III: confusion matrices of cooperative behaviour predictions", "",
             f"Per-tick predictions over every individual take/give/wave of "
             f"{metrics['n_ok']} participant-location trials, on the ticks where the user "
             f"has left the rest pose (row = predicted, column = actual, % of the column); "
             f"gamma = {config.gamma}, F = {config.window}.", "",
             "| model | predicted | take (ours) | give (ours) | wave (ours) | take (paper) | "
             "give (paper) | wave (paper) |", "|---|---|---|---|---|---|---|---|"]
    for m in MODELS:
        ours = 100.0 * np.asarray(metrics["confusion"][m])
        for i, row in enumerate(ROWS):
            paper = [f"{v}%" for v in PAPER_CONFUSION[m][i]] if m in PAPER_CONFUSION \
                else ["—"] * 3
            lines.append(f"| {LABELS[m] if i == 0 else ''} | {row} | "
                         + " | ".join(f"{v:.0f}%" for v in ours[i]) + " | "
                         + " | ".join(paper) + " |")
    lines += ["", "HOHMM: joint features and the one-hot object state (the PaHMM's own inputs) "
              "in one Gaussian HMM; HOHMM (distances): joint features and the continuous "
              "object-to-torso distances (more information than the PaHMM gets)."]
    if "pahmm_calibrated" in metrics["confusion"]:
        cal = metrics["calibration"]
        ours = 100.0 * np.asarray(metrics["confusion"]["pahmm_calibrated"])
        lines += ["", f"PaHMM with gamma = {cal['gamma']:g} and window F = {cal['window']} "
                  f"chosen on {cal['n_trials']} trials of other simulated participants (the "
                  "paper's procedure for choosing gamma, applied to F as well):", "",
                  "| predicted | take | give | wave |", "|---|---|---|---|"]
        for i, row in enumerate(ROWS):
            lines.append(f"| {row} | " + " | ".join(f"{v:.0f}%" for v in ours[i]) + " |")
    lines += ["", "| model | take / give / wave (ours) | mean accuracy (ours) | "
              "mean accuracy (paper) |", "|---|---|---|---|"]
    for m in MODELS:
        paper = f"{np.mean(np.diag(np.asarray(PAPER_CONFUSION[m])[:3])):.1f}%" \
            if m in PAPER_CONFUSION else "—"
        pb = metrics["per_behaviour_accuracy"][m]
        lines.append(f"| {LABELS[m]} | " + "/".join(f"{100 * pb[b]:.1f}" for b in COOPERATIVE)
                     + f" | {100 * metrics['accuracy'][m]:.1f}% | {paper} |")
    if "pahmm_calibrated" in metrics["accuracy"]:
        cal = metrics["calibration"]
        for m in MODELS:
            pb = metrics["per_behaviour_accuracy"][f"{m}_calibrated"]
            how = f"gamma = {cal['gamma']:g}, F = {cal['window']}" if m == "pahmm" else \
                f"F = {cal['baselines'][m]['window']}"
            lines.append(f"| {LABELS[m]} (calibrated: {how}) | "
                         + "/".join(f"{100 * pb[b]:.1f}" for b in COOPERATIVE)
                         + f" | {100 * metrics['accuracy'][f'{m}_calibrated']:.1f}% | — |")
    lines += ["", "Other scorings (mean accuracy; take / give / wave): every tick of the "
              "scripted intervals (rest ticks included); one majority vote per behaviour "
              "instance; the bare argmax over the behaviours on the scored ticks (no rest "
              "model, no confidence threshold, as the paper's Table III has no *none* "
              "predictions); the decision without rest model, *none* below confidence "
              f"{config.none_threshold}:", "",
              "| model | all interval ticks | per instance | argmax | no rest model, "
              "threshold |", "|---|---|---|---|---|"]
    for m in MODELS:
        cells = []
        for k in OTHER_SCORINGS:
            pb = metrics[f"per_behaviour_accuracy_{k}"][m]
            cells.append(f"{100 * metrics[f'accuracy_{k}'][m]:.1f}% ("
                         + "/".join(f"{100 * pb[b]:.0f}" for b in COOPERATIVE) + ")")
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
    share = metrics["shared_window_share"]
    lines += ["", "Accuracy (take / give / wave, %) split by what the object window (the last "
              f"F = {config.window} frames) holds: *shared* -- only *between* or missed "
              "detections, the middle of a hand-over that take and give both contain, so the "
              "object layer scores them alike -- or *informative*. Shared windows are "
              + " / ".join(f"{100 * share[b]:.0f}" for b in COOPERATIVE)
              + " % of the scored take / give / wave ticks.", "",
              "| model | shared window | informative window |", "|---|---|---|"]
    for m in MODELS:
        cells = ["/".join("—" if (v := metrics[f"per_behaviour_accuracy_{k}"][m][b]) is None
                          else f"{100 * v:.1f}" for b in COOPERATIVE)
                 for k in WINDOW_SCORINGS]
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + " |")
    on = metrics["online"]
    lines += ["", "The PaHMM as it ran in the diagram (`PaHMMRecognizer`, scorers restarted at "
              "its own motion onsets instead of the scripted clip starts), same scored ticks: "
              + "/".join(f"{100 * on['per_behaviour_accuracy'][b]:.1f}" for b in COOPERATIVE)
              + f" – {100 * on['accuracy']:.1f}%; it named a behaviour on "
              f"{100 * on['named_at_rest']:.1f}% of the {on['n_rest_ticks']} ticks where the "
              "user stood at rest outside the cooperative behaviours (right answer: none)."]
    lines += ["", f"Recogniser cost: {metrics['recognizer_step_us']:.0f} µs per tick "
              f"(M = 4, N = {config.n_states}, F = {config.window}).", "",
              "Sweeps (mean accuracy): gamma " + ", ".join(
                  f"{g}: {100 * v:.1f}%" for g, v in metrics["gamma_sweep"].items()) + ".", ""]
    occ = metrics.get("occlusion_sweep") or {}
    if occ:
        cols = [m for m in OCCLUSION_MODELS if m in next(iter(occ.values()))[
            str(config.occlusion_windows[0])]]
        lines += ["Occlusion sweep (offline re-tracking with a larger occluding sphere around "
                  "the bag; mean accuracy %, " + " / ".join(OCCLUSION_LABELS[m] for m in cols)
                  + "; the calibrated gamma in brackets):", "",
                  "| radius (m) | occluded arm-joint frames | "
                  + " | ".join(f"F = {w}" for w in config.occlusion_windows) + " |",
                  "|---|---|" + "---|" * len(config.occlusion_windows)]
        for r, row in occ.items():
            cells = [" / ".join(f"{100 * row[str(w)][m]:.1f}" for m in cols)
                     + (f" ({row[str(w)]['gamma_calibrated']})"
                        if "gamma_calibrated" in row[str(w)] else "")
                     for w in config.occlusion_windows]
            lines.append(f"| {r} | {100 * row['occluded_arm_joint_share']:.1f} % | "
                         + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _evaluate_figures(config: Config, metrics: dict, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    fig, axes = plt.subplots(2, 3, figsize=(11, 7))
    for j, m in enumerate(TABLE_MODELS):
        for i, (mat, who) in enumerate(((100 * np.asarray(metrics["confusion"][m]), "ours"),
                                        (np.asarray(PAPER_CONFUSION[m], float), "paper"))):
            ax = axes[i, j]
            ax.imshow(mat, vmin=0, vmax=100, cmap="Blues")
            for r in range(4):
                for c in range(3):
                    ax.text(c, r, f"{mat[r, c]:.0f}", ha="center", va="center",
                            color="w" if mat[r, c] > 50 else "k")
            ax.set_xticks(range(3), COOPERATIVE)
            ax.set_yticks(range(4), ROWS)
            ax.set_title(f"{m.upper()} ({who})")
            ax.set_xlabel("actual")
            ax.set_ylabel("predicted")
    fig.tight_layout()
    fig.savefig(out_dir / "confusion.png", dpi=90)
    plt.close(fig)
    files.append("confusion.png")
    # gamma sweep
    fig, ax = plt.subplots(figsize=(6, 4))
    g = [float(k) for k in metrics["gamma_sweep"]]
    ax.plot(g, [100 * v for v in metrics["gamma_sweep"].values()], "o-", label="PaHMM")
    for m, colour in (("hohmm", "tab:orange"), ("hrihmm", "tab:red"),
                      ("hohmm_distances", "tab:purple")):
        ax.axhline(100 * metrics["accuracy"][m], ls="--", label=LABELS[m], color=colour)
    ax.axvline(config.gamma, color="gray", lw=0.8)
    ax.set_xlabel("gamma (object-model weight)")
    ax.set_ylabel("mean accuracy (%)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "sweep_gamma.png", dpi=90)
    plt.close(fig)
    files.append("sweep_gamma.png")
    for key, fname, xlabel in (("window_sweep", "sweep_window.png", "window F (frames)"),
                               ("noise_sweep", "sweep_noise.png", "tracker noise scale")):
        fig, ax = plt.subplots(figsize=(6, 4))
        xs = [float(k) for k in metrics[key]]
        for m in MODELS:
            ax.plot(xs, [100 * metrics[key][k][m] for k in metrics[key]], "o-",
                    label=LABELS[m])
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean accuracy (%)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out_dir / fname, dpi=90)
        plt.close(fig)
        files.append(fname)
    occ = metrics.get("occlusion_sweep") or {}
    if occ:  # accuracy against the share of occluded arm-joint frames, one panel per F
        wins = config.occlusion_windows
        fig, axes = plt.subplots(1, len(wins), figsize=(5 * len(wins), 4), squeeze=False)
        xs = [100 * row["occluded_arm_joint_share"] for row in occ.values()]
        for ax, w in zip(axes[0], wins, strict=True):
            for m in OCCLUSION_MODELS:
                if m in next(iter(occ.values()))[str(w)]:
                    ax.plot(xs, [100 * row[str(w)][m] for row in occ.values()], "o-",
                            label=OCCLUSION_LABELS[m])
            ax.set_xlabel("occluded arm-joint frames (%)")
            ax.set_ylabel("mean accuracy (%)")
            ax.set_title(f"F = {w}")
        axes[0][0].legend()
        fig.tight_layout()
        fig.savefig(out_dir / "sweep_occlusion.png", dpi=90)
        plt.close(fig)
        files.append("sweep_occlusion.png")
    if "calibration" in metrics:  # the PaHMM's (F, gamma) grid on the calibration trials
        cal = metrics["calibration"]
        ws = list(cal["accuracy"])
        gs = list(cal["accuracy"][ws[0]])
        grid = 100 * np.array([[cal["accuracy"][w][g] for g in gs] for w in ws])
        fig, ax = plt.subplots(figsize=(7, 4))
        im = ax.imshow(grid, cmap="viridis", aspect="auto")
        for r in range(len(ws)):
            for c in range(len(gs)):
                ax.text(c, r, f"{grid[r, c]:.1f}", ha="center", va="center", fontsize=8,
                        color="w" if grid[r, c] < grid.max() - 5 else "k")
        ax.plot(gs.index(cal["gamma_key"]), ws.index(str(cal["window"])), "rs", ms=18,
                mfc="none", mew=2)
        ax.set_xticks(range(len(gs)), gs)
        ax.set_yticks(range(len(ws)), ws)
        ax.set_xlabel("gamma")
        ax.set_ylabel("window F (frames)")
        ax.set_title(f"PaHMM mean accuracy (%) on {cal['n_trials']} calibration trials")
        fig.colorbar(im, ax=ax)
        fig.tight_layout()
        fig.savefig(out_dir / "calibration.png", dpi=90)
        plt.close(fig)
        files.append("calibration.png")
    return files


if __name__ == "__main__":
    import sys

    from lfd_drake.cli import scenario_main

    sys.exit(scenario_main(sys.modules[__name__]))
