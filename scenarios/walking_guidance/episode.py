"""One run of walking_guidance: the station, optionally the GP observer and the adapter,
a behaviour schedule, the person; logged at 100 Hz."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from lfd_drake.partners.guidance import GuidanceEpisode

#: Torso height below which the robot has fallen (m).
FALL_HEIGHT = 0.14
#: Training behaviours and the controller mode each runs in.
BEHAVIOUR_MODES = {"walk": "walk", "side_step": "walk", "stand": "stand"}


@dataclass
class Handles:
    """Named parts of :func:`build_diagram`'s Diagram."""

    station: object
    observer: object | None
    adapter: object | None
    command: object
    visualizer: object | None = None


def build_diagram(config, models=None, *, seed: int, mode: str = "walk",
                  behaviour: str = "walk", episode: GuidanceEpisode | None = None,
                  adapt: bool = True, initial_stand_up: float = 1.0, noise=None,
                  recording=None):
    """The station; with ``models``, the GP observer of ``behaviour`` watches it and (with
    ``adapt``) the guidance adapter turns the commanded behaviour (diagram input
    ``commanded_behaviour``) into the walking controller's parameters. Without ``models``
    or without ``adapt`` the commanded behaviour drives the controller directly.
    Returns ``(diagram, Handles)``."""
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.systems.stations.walking import MakeWalkingStation

    builder = DiagramBuilder()
    station_diagram, st = MakeWalkingStation(
        seed, mode=mode, params=config.gait, episode=episode, time_step=config.time_step_s,
        sensor_period=config.sensor_period_s, noise=noise or config.noise,
        initial_stand_up=initial_stand_up, recording=recording)
    station = builder.AddNamedSystem("station", station_diagram)
    observer = adapter = None
    if models is not None:
        from lfd_drake.systems.learners.gp_observer import GPPerturbationObserver

        observer = builder.AddNamedSystem("gp_observer", GPPerturbationObserver(
            models.stability[behaviour], models.envelope(behaviour, config),
            rate_hz=1.0 / config.sensor_period_s, mask=mask_params(config),
            std_cap=models.std_cap.get(behaviour)))
        builder.Connect(station.GetOutputPort("joint_angles"),
                        observer.GetInputPort("joint_angles"))
        builder.Connect(station.GetOutputPort("behaviour_applied"),
                        observer.GetInputPort("behaviour_parameters"))
        builder.Connect(station.GetOutputPort("stability_parameters"),
                        observer.GetInputPort("stability_parameters"))
    if observer is not None and adapt:
        from lfd_drake.systems.controllers.guidance_adapter import GuidanceAdapter

        adapter = builder.AddNamedSystem("guidance_adapter", GuidanceAdapter(
            models.adaptation_law(config)))
        builder.Connect(observer.GetOutputPort("guidance"), adapter.GetInputPort("guidance"))
        builder.Connect(adapter.GetOutputPort("behaviour_parameters"),
                        station.GetInputPort("behaviour_parameters"))
        builder.ExportInput(adapter.GetInputPort("commanded_behaviour"), "commanded_behaviour")
        command = adapter
    else:
        builder.ExportInput(station.GetInputPort("behaviour_parameters"), "commanded_behaviour")
        command = station
    diagram = builder.Build()
    diagram.set_name("walking_guidance")
    return diagram, Handles(st, observer, adapter, command)


def simulate(config, models, *, seed: int, duration: float, schedule, mode: str = "walk",
             behaviour: str = "walk", episode: GuidanceEpisode | None = None,
             adapt: bool = True, initial_stand_up: float = 1.0, noise=None,
             recording=None) -> dict:
    """Runs :func:`build_diagram` for ``duration`` s with ``schedule(t) -> commanded
    behaviour`` and logs at the sensor rate.

    Returns a dict of arrays ``t``, ``q`` (joint angles), ``stability``, ``behaviour`` (in
    effect), ``commanded``, ``truth`` (``[active, F_W]``), ``phase`` (the controller's
    ``gait_phase``), ``torso`` (xyz), ``yaw`` and, with
    an observer, ``mean``, ``std``, ``deviation``, ``guidance``, ``detected``; plus
    ``fell``, ``fall_time``, ``cause`` and ``real_time_factor``.
    """
    from pydrake.math import RollPitchYaw
    from pydrake.systems.analysis import Simulator

    diagram, h = build_diagram(config, models, seed=seed, mode=mode, behaviour=behaviour,
                               episode=episode, adapt=adapt, initial_stand_up=initial_stand_up,
                               noise=noise, recording=recording)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    from lfd_drake.systems.stations.walking import set_initial_state

    st = h.station
    set_initial_state(st, None, ctx)
    port = diagram.GetInputPort("commanded_behaviour")
    port.FixValue(ctx, np.asarray(schedule(0.0), float))
    sim.Initialize()
    if recording is not None:
        recording.start()
    station = diagram.GetSubsystemByName("station")
    sctx = station.GetMyContextFromRoot(ctx)
    octx = h.observer.GetMyContextFromRoot(ctx) if h.observer is not None else None
    outs = {"q": "joint_angles", "stability": "stability_parameters",
            "behaviour": "behaviour_applied", "truth": "guidance_truth", "phase": "gait_phase"}
    obs = {"mean": "predicted_mean", "std": "predicted_std",
           "deviation": "normalised_deviation", "guidance": "guidance", "detected": "detected"}
    log = {k: [] for k in ("t", "commanded", "torso", "yaw", *outs,
                           *(obs if h.observer is not None else ()))}
    plant = st.plant
    torso = plant.GetBodyByName("torso", st.robot)
    pc = plant.GetMyContextFromRoot(ctx)
    dt = config.sensor_period_s
    fell, fall_time, cause = False, float("nan"), ""
    start = time.perf_counter()
    n = int(round(duration / dt))
    for k in range(1, n + 1):
        t = k * dt
        cmd = np.asarray(schedule(t), float)
        port.FixValue(ctx, cmd)
        try:
            sim.AdvanceTo(t)
        except RuntimeError as exc:  # a solver failure ends the episode, not the evaluation
            fell, fall_time, cause = True, t, f"simulation error: {exc}"[:200]
            break
        log["t"].append(t)
        log["commanded"].append(cmd)
        for key, name in outs.items():
            log[key].append(np.array(station.GetOutputPort(name).Eval(sctx)))
        if h.observer is not None:
            for key, name in obs.items():
                log[key].append(np.array(h.observer.GetOutputPort(name).Eval(octx)))
        X = plant.EvalBodyPoseInWorld(pc, torso)
        log["torso"].append(X.translation().copy())
        log["yaw"].append(RollPitchYaw(X.rotation()).yaw_angle())
        if X.translation()[2] < FALL_HEIGHT:
            fell, fall_time, cause = True, t, "torso below 0.14 m (fallen)"
            break
    wall = time.perf_counter() - start
    out = {k: np.array(v) for k, v in log.items()}
    sim_t = out["t"][-1] if len(out["t"]) else 0.0
    out.update(fell=fell, fall_time=fall_time, cause=cause,
               real_time_factor=float(sim_t / wall) if wall > 0 else float("nan"))
    return out


def mask_params(config):
    """The observer's transient mask of ``config`` (``MaskParams``)."""
    from lfd_drake.learning.gp.observer import MaskParams

    return MaskParams(config.mask_startup_s, config.mask_after_change_s,
                      rate_hz=1.0 / config.sensor_period_s)


def validation_schedule(behaviour: str, duration: float, gait, rng, hold=(3.0, 8.0)):
    """A guidance-free validation walk of ``behaviour``: random commands, each held for a
    time uniform in ``hold`` (s) -- the conditions of the evaluation (start-up, replans
    at command changes), unlike the smooth training sweep. ``walk``: forward velocity
    uniform in [-max_backward, max_forward]; ``side_step``: lateral velocity in
    [-max_lateral, max_lateral]; ``stand``: stand-up fraction in [0, 1]."""
    times, values, t = [], [], 0.0
    while t < duration:
        times.append(t)
        if behaviour == "walk":
            values.append([float(rng.uniform(-gait.max_backward, gait.max_forward)), 0.0,
                           0.0, 1.0])
        elif behaviour == "side_step":
            values.append([0.0, float(rng.uniform(-gait.max_lateral, gait.max_lateral)),
                           0.0, 1.0])
        else:
            values.append([0.0, 0.0, 0.0, float(rng.uniform(0.0, 1.0))])
        t += float(rng.uniform(*hold))
    times = np.array(times)

    def schedule(tt):
        return values[int(np.searchsorted(times, tt, side="right")) - 1]

    return schedule


def training_schedule(behaviour: str, duration: float, gait, start: float = 0.6):
    """The §IV-B training walk of ``behaviour``: ``walk`` sweeps the forward velocity from
    the maximum forward to the maximum backward speed, ``side_step`` the lateral velocity
    from left to right, ``stand`` the stand-up fraction up and down (crouch -> standing ->
    crouch, twice)."""
    span = max(duration - start, 1e-6)

    def walk(t):
        s = min(max((t - start) / span, 0.0), 1.0)
        return [gait.max_forward - s * (gait.max_forward + gait.max_backward), 0.0, 0.0, 1.0]

    def side(t):
        s = min(max((t - start) / span, 0.0), 1.0)
        return [0.0, gait.max_lateral * (1.0 - 2.0 * s), 0.0, 1.0]

    def stand(t):
        s = (t / duration * 2.0) % 1.0
        return [0.0, 0.0, 0.0, 1.0 - abs(1.0 - 2.0 * s)]

    return {"walk": walk, "side_step": side, "stand": stand}[behaviour]
