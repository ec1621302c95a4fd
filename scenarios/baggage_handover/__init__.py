"""baggage_handover: Baxter takes, scans, gives back and waves in closed loop (seed 000).

The interaction phase of the baggage-handling study (Sec. III.B, eq. (6)-(7); Sec. IV,
Table II), read top to bottom (paper <-> code map: ``docs/scenarios/baggage_handover.md``):

* **teaching**: the single two-teacher demonstration of baggage_recognition (kinematic
  :func:`~lfd_drake.systems.stations.baggage.MakeBaggageStation`, tracked), fitted by
  :class:`~lfd_drake.learning.pahmm.PaHMM` (responses ``r_n = (theta_n, k_n, c_n)``) and
  the HRIHMM baseline; the learned nearest-wrist distance ``d`` per state
  (:func:`~lfd_drake.learning.handover.nearest_wrist_distances`) and the scan response.
* **station** (:func:`~lfd_drake.systems.stations.handover.MakeHandoverStation`, dynamic,
  SAP): Baxter PD + gravity compensation, the user's PD-actuated human model, the 1.8 kg
  ``handover_bag`` as a free body, ball-constraint grasps switched from measured contact,
  tracker and detector.
* **partner**: the reactive user (:class:`~lfd_drake.partners.handover_user.HandoverUser`).
* **robot**: features -> recogniser (PaHMM or HRIHMM) -> sequencer (task order, refusals)
  -> IK blender (eq. (6)-(7)) -> Baxter's PD desired state.
* **metric** (:mod:`.analysis`): Table II: per behaviour completed (the bag really changed
  hands / the wave performed within 10 s), response times, failure causes; ablations.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfd_drake.seeds import rng

from . import analysis
from .config import Config, Models
from .report import episode_figure, markdown

NAME = "baggage_handover"
SUMMARY = ("Baxter takes, scans, gives back and waves with a reactive simulated user in "
           "closed loop (PaHMM vs HRIHMM, IK blender eq. (7)); Table II")
DEFAULT_TRIALS = 15  # 5 participants x 3 locations, per recogniser
QUICK_TRIALS = 1
FPS = 30.0
LOOP_DT = 0.01  # the grasp constraints are switched between steps of this length


# ================================================================ teaching
def teach(config: Config, seed: int, progress: bool = True) -> Models:
    """Simulates the two-teacher demonstration (tracked) and fits PaHMM and HRIHMM."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from lfd_drake.learning.handover import nearest_wrist_distances
    from lfd_drake.learning.pahmm import Demonstration, PaHMM, SingleLayerHMM
    from lfd_drake.partners.performers import Performer, demonstration_script
    from lfd_drake.systems.stations.baggage import MakeBaggageStation

    gen = rng(seed, "demonstration")
    script = demonstration_script(gen, Performer(1.75, jitter_rad=0.0),
                                  Performer(1.80, jitter_rad=0.0))
    builder = DiagramBuilder()
    st_diag, _ = MakeBaggageStation(script, kind="demonstration",
                                    seed=int(gen.integers(2**63)))
    st = builder.AddNamedSystem("station", st_diag)
    logs = {p: LogVectorOutput(st.GetOutputPort(p), builder, 1.0 / FPS)
            for p in ("user_skeleton", "partner_skeleton", "object_position")}
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(script.duration_s)
    data = {k: v.FindLog(sim.get_context()).data().T for k, v in logs.items()}
    demo = Demonstration(data["user_skeleton"].reshape(-1, 7, 3),
                         data["partner_skeleton"].reshape(-1, 7, 3), data["object_position"])
    fit_seed = int(rng(seed, "hmm_fit").integers(2**31))
    pahmm, det = PaHMM.fit(demo, config.n_states, config.n_object_states, gamma=config.gamma,
                           window=config.window, min_covar=config.min_covar,
                           rest_tol=config.rest_tol, seed=fit_seed, return_details=True,
                           object_duration_prior=config.object_duration_prior)
    pahmm = pahmm.with_settings(none_threshold=config.none_threshold)
    d = nearest_wrist_distances(demo.user_skeleton, demo.partner_skeleton, det["segments"],
                                det["paths"], config.n_states)
    m = list(pahmm.names).index("scan")
    dwell = 1.0 / np.maximum(1.0 - np.diag(pahmm.transmats[m]), 1e-3) / FPS
    times = np.concatenate([[0.0], np.cumsum(dwell)[:-1]])
    return Models(pahmm, SingleLayerHMM.from_pahmm(pahmm), d, pahmm.theta[m].copy(), times,
                  [(a / FPS, b / FPS) for a, b in det["segments"]])


# ================================================================== diagram
@dataclass
class Handles:
    """The named parts of :func:`build_diagram`'s diagram."""

    station: object
    station_system: object
    recogniser: object
    sequencer: object
    blender: object
    user: object
    features: object
    extra: dict = field(default_factory=dict)


def build_diagram(config: Config, models: Models, *, recogniser: str = "pahmm",
                  performer=None, location=(1.2, 0.0), seed: int = 0, recording=None):
    """The closed loop of one participant at one location.

    Args:
        config: Settings (noise, D, w mode, time step, ...).
        models: What :func:`teach` learned.
        recogniser: ``"pahmm"`` or ``"hrihmm"``.
        performer: The participant's :class:`~lfd_drake.partners.performers.Performer`.
        location: The participant's (x, y).
        seed: Seed of every generator of the trial (named keys).
        recording: Optional :class:`~lfd_drake.systems.recording.Recording`.
    """
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.learning.handover import Sequencer, baxter_key_pose_retarget
    from lfd_drake.partners.handover_user import HandoverUser
    from lfd_drake.partners.performers import Performer
    from lfd_drake.systems.controllers.handover_recognizers import HRIHMMRecognizer
    from lfd_drake.systems.controllers.handover_sequencer import HandoverSequencer
    from lfd_drake.systems.controllers.ik_blender import IKBlender
    from lfd_drake.systems.learners.pahmm import PaHMMRecognizer
    from lfd_drake.systems.partners.handover_user import HandoverUserSystem
    from lfd_drake.systems.signals.skeleton_features import SkeletonFeatures
    from lfd_drake.systems.stations.baggage import BAXTER_TORSO_P_W
    from lfd_drake.systems.stations.handover import MakeHandoverStation

    performer = performer or Performer()
    b = DiagramBuilder()
    st_diag, st = MakeHandoverStation(height_m=performer.height_m, location=location,
                                      seed=seed, time_step=config.time_step,
                                      noise_scale=config.noise_scale, recording=recording)
    station = b.AddNamedSystem("station", st_diag)
    feats = b.AddNamedSystem("features", SkeletonFeatures(BAXTER_TORSO_P_W))
    b.Connect(station.GetOutputPort("user_skeleton"), feats.GetInputPort("skeleton"))
    b.Connect(station.GetOutputPort("object_position"), feats.GetInputPort("object_position"))
    if recogniser == "pahmm":
        rec = b.AddNamedSystem("recogniser", PaHMMRecognizer(models.pahmm))
        b.Connect(feats.GetOutputPort("object_state"), rec.GetInputPort("object_state"))
    elif recogniser == "hrihmm":
        rec = b.AddNamedSystem("recogniser", HRIHMMRecognizer(models.hrihmm,
                                                              models.pahmm.theta))
    else:
        raise ValueError(f"recogniser must be 'pahmm' or 'hrihmm', got {recogniser!r}")
    b.Connect(feats.GetOutputPort("user_features"), rec.GetInputPort("user_features"))
    seq = b.AddNamedSystem("sequencer", HandoverSequencer(Sequencer(
        confirm_ticks=config.confirm_ticks, w_approach=config.w_approach,
        scan_duration_s=models.scan_duration_s), models.pahmm.names))
    blender = b.AddNamedSystem("ik_blender", IKBlender(
        st, baxter_key_pose_retarget(), models.d_table,
        (models.scan_theta, models.scan_times_s), D=config.D, w_mode=config.w_mode))
    user_model = HandoverUser(performer, rng(seed, "user"), give_up_s=config.give_up_s)
    q_user = st.plant.GetDefaultPositions()[st.user_q_index]
    user = b.AddNamedSystem("user", HandoverUserSystem(user_model, q_user,
                                                       st.user_arm_actuators))
    b.Connect(rec.GetOutputPort("behaviour"), seq.GetInputPort("behaviour"))
    b.Connect(blender.GetOutputPort("blend_info"), seq.GetInputPort("blend_info"))
    b.Connect(station.GetOutputPort("grasp_status"), seq.GetInputPort("grasp_status"))
    b.Connect(seq.GetOutputPort("sequencer_command"), blender.GetInputPort("sequencer_command"))
    for port in ("behaviour", "state", "response_theta"):
        b.Connect(rec.GetOutputPort(port), blender.GetInputPort(port))
    b.Connect(station.GetOutputPort("user_skeleton"), blender.GetInputPort("user_skeleton"))
    b.Connect(station.GetOutputPort("plant_state"), blender.GetInputPort("plant_state"))
    b.Connect(blender.GetOutputPort("baxter_desired_state"),
              station.GetInputPort("baxter_desired_state"))
    grip = b.AddNamedSystem("robot_grip", _GripCommand())
    b.Connect(seq.GetOutputPort("sequencer_command"), grip.get_input_port())
    b.Connect(grip.get_output_port(), station.GetInputPort("robot_grip_command"))
    b.Connect(station.GetOutputPort("grasp_status"), user.GetInputPort("grasp_status"))
    b.Connect(seq.GetOutputPort("phase"), user.GetInputPort("robot_phase"))
    b.Connect(user.GetOutputPort("user_desired_state"),
              station.GetInputPort("user_desired_state"))
    b.Connect(user.GetOutputPort("user_grip_command"), station.GetInputPort("user_grip_command"))
    diagram = b.Build()
    return diagram, Handles(st, station, rec, seq, blender, user, feats,
                            {"user_model": user_model})


def _GripCommand():
    """``sequencer_command[1]`` (gripper closed) as the station's 1-D grip command."""
    from pydrake.systems.primitives import MatrixGain

    return MatrixGain(np.array([[0.0, 1.0, 0.0]]))


# ================================================================ episode
def simulate(config: Config, diagram, h: Handles, recording=None) -> dict:
    """Runs one interaction to its end (done, given up, bag dropped or ``max_duration_s``),
    switching the grasp constraints every ``LOOP_DT``; returns the per-tick log."""
    from pydrake.systems.analysis import Simulator

    from lfd_drake.systems.stations.handover import apply_grasps

    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    st = h.station
    plant_ctx = st.plant.GetMyMutableContextFromRoot(root)
    q0 = st.initial_positions(h.extra["user_model"].rest)
    st.plant.SetPositions(plant_ctx, q0)
    st.plant.SetConstraintActiveStatus(plant_ctx, st.constraints["robot"], False)
    st.plant.SetConstraintActiveStatus(plant_ctx, st.constraints["user"], True)
    sim.Initialize()
    if recording is not None:
        recording.start()
    log = analysis.EpisodeLog(st)
    start, t, end_at = time.perf_counter(), 0.0, None
    k = 0
    while t < config.max_duration_s:
        t = round(t + LOOP_DT, 9)
        sim.AdvanceTo(t)
        apply_grasps(diagram, st, None, root)
        k += 1
        if k % 3 == 0:
            status = log.record(root, h)
            if end_at is None and status != "running":
                end_at = t + 1.0
        if end_at is not None and t >= end_at:
            break
    out = log.arrays()
    out.update(wall_s=time.perf_counter() - start, sim_s=t,
               sequencer=dict(h.sequencer.sequencer_state(
                   h.sequencer.GetMyContextFromRoot(root))),
               user=dict(h.user.user_state(h.user.GetMyContextFromRoot(root))),
               ik_ms=h.blender.ik_solve_ms(h.blender.GetMyContextFromRoot(root)))
    return out


def _participant(config: Config, trial_id: int):
    from lfd_drake.partners.performers import Performer

    n_loc, n_part = len(config.locations), len(config.heights_m)
    loc, part = trial_id % n_loc, (trial_id // n_loc) % n_part
    r = rng(config.participant_seed, "participant", 0, part)  # the participant's style
    perf = Performer(height_m=config.heights_m[part], speed=float(r.uniform(0.75, 1.3)),
                     amplitude=float(r.uniform(0.8, 1.15)), jitter_rad=0.08,
                     wave_cycles=int(r.integers(2, 5)))
    return perf, loc, part


def _episode(config: Config, models: Models, trial_id: int, seed: int, recogniser: str,
             recording=None, offset_m: float = 0.0):
    perf, loc, part = _participant(config, trial_id)
    x, y = config.locations[loc]
    if offset_m:
        x, y = (np.array([x, y]) * (1.0 + offset_m / float(np.hypot(x, y)))).tolist()
    diagram, h = build_diagram(config, models, recogniser=recogniser, performer=perf,
                               location=(x, y), seed=seed, recording=recording)
    out = simulate(config, diagram, h, recording)
    info = {"participant": part, "location": loc, "height_m": perf.height_m,
            "recogniser": recogniser}
    return out, info, h


def _trial(config, models, trial_id, seed, recogniser="pahmm", offset_m=0.0):
    out, info, h = _episode(config, models, trial_id, seed, recogniser, offset_m=offset_m)
    return {**info, **analysis.score_episode(config, out, h.station)}


def trial_pahmm(config: Config, models: Models, trial_id: int, seed: int) -> dict:
    """One participant at one location with the PaHMM recogniser."""
    return _trial(config, models, trial_id, seed, "pahmm")


def trial_hrihmm(config: Config, models: Models, trial_id: int, seed: int) -> dict:
    """One participant at one location with the HRIHMM recogniser."""
    return _trial(config, models, trial_id, seed, "hrihmm")


def trial_outside(config: Config, models: Models, trial_id: int, seed: int) -> dict:
    """PaHMM with the user 0.3 m further out than the demonstrated location."""
    return _trial(config, models, trial_id, seed, "pahmm", offset_m=0.3)


#: The protocol's batches (ablations and robustness rows reuse ``pahmm`` / ``outside``
#: with a modified config; each call has its own batch name in :func:`evaluate`).
BATCHES = {"pahmm": trial_pahmm, "hrihmm": trial_hrihmm, "outside": trial_outside}


def run_episode(config: Config, models: Models, seed: int, out_dir: Path, record: bool) -> dict:
    """One participant (the first, middle location) with PaHMM; recording and d/w plot."""
    out_dir = Path(out_dir)
    trial_id = min(1, len(config.locations) - 1)
    if record:
        from lfd_drake.systems.recording import Recording

        with Recording(camera_xyz=(2.6, -2.4, 2.2), target_xyz=(0.6, 0.0, 1.0)) as rec:
            out, info, h = _episode(config, models, trial_id, seed, "pahmm", recording=rec)
            rec.save(out_dir / "recording.html")
    else:
        out, info, h = _episode(config, models, trial_id, seed, "pahmm")
    episode_figure(out, models, out_dir / "episode.png")
    files = models.save(out_dir)
    return {**info, **analysis.score_episode(config, out, h.station),
            "sim_wall_s": out["wall_s"], "sim_s": out["sim_s"],
            "real_time_factor": out["sim_s"] / max(out["wall_s"], 1e-9),
            "figures": ["episode.png"], "model_files": files}


# =============================================================== evaluate
def evaluate(config: Config, models: Models, ctx):
    """Table II (PaHMM vs HRIHMM), then the blender ablations and the robustness rows."""
    from lfd_drake.eval.report import Report

    rows, outcomes = {}, []
    for name in config.recognisers:
        res = ctx.run(BATCHES[name], config, ctx.n_trials, batch=name, models=models,
                      desc=f"{NAME} {name}")
        outcomes += res
        rows[name] = [o.metrics for o in res if o.ok]
    ablation = {}
    if config.ablations:
        n = min(config.ablation_trials, ctx.n_trials)
        variants = {"w0": {"w_mode": "zero"}, "w1": {"w_mode": "one"}}
        variants.update({f"D{d:g}": {"D": float(d)} for d in config.D_sweep})
        for key, change in variants.items():
            res = ctx.run(BATCHES["pahmm"], dataclasses.replace(config, **change), n,
                          batch="pahmm", models=models, desc=f"{NAME} {key}")
            outcomes += res
            ablation[key] = [o.metrics for o in res if o.ok]
    robust = {}
    if config.robustness:
        n = min(config.robustness_trials, ctx.n_trials)
        res = ctx.run(BATCHES["pahmm"], dataclasses.replace(
            config, noise_scale=2.0 * config.noise_scale), n, batch="pahmm", models=models,
            desc=f"{NAME} noise x2")
        robust["noise_x2"] = [o.metrics for o in res if o.ok]
        res = ctx.run(BATCHES["outside"], config, n, batch="outside", models=models,
                      desc=f"{NAME} outside")
        robust["outside_0.3m"] = [o.metrics for o in res if o.ok]
        outcomes += res
    metrics = analysis.summarise(rows, ablation, robust)
    metrics.update(analysis.timing(config, models))
    return Report(metrics=metrics, markdown=markdown(config, metrics), outcomes=outcomes)


__all__ = ["BATCHES", "DEFAULT_TRIALS", "NAME", "QUICK_TRIALS", "SUMMARY", "Config",
           "Handles", "Models", "build_diagram", "evaluate", "markdown", "run_episode",
           "simulate", "teach", "trial_hrihmm", "trial_outside", "trial_pahmm"]
