"""One episode of container_emptying: the ball placed, the loop closed, the logs read."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from lfd_drake.partners.haptic_teacher import BALL_R, FLOOR_TOP, TeacherParams

from .analysis import EXIT_DEPTH_M, ball_in_box, crossing_time, exited_through_hole


@dataclass
class Demo:
    """One demonstration (or closed-loop run), sampled at the control rate."""

    position_id: int
    t: np.ndarray
    wrench: np.ndarray      # (T, 6) filtered, compensated
    omega: np.ndarray       # (T, 6) commanded joint velocities
    q: np.ndarray           # (T, 6) arm joint angles
    phase: np.ndarray       # (T,) teacher phase (policy runs: -1)
    success: bool = False
    time_to_empty_s: float | None = None
    extra: dict = field(default_factory=dict)


# ------------------------------------------------------------------------- diagram
@dataclass
class Handles:
    """Named parts of :func:`build_diagram`'s Diagram: the station's parts, the plant, the
    container ``mount`` frame, the ball body, the controller (teacher or policy) and the
    loggers (``wrench``, ``omega``, ``aux`` = phase or alpha, ``arm``)."""

    station: object
    plant: object
    mount: object
    ball: object
    controller: object
    logs: dict


# ------------------------------------------------------------------------- diagram
def build_diagram(config, models=None, *, driver: str, seed: int,
                  teacher_params: TeacherParams | None = None, dropout_prob: float = 0.0,
                  recording=None, box: str = "container"):
    """The station with a teacher (``driver="teacher"``) or a learned policy (``"gmra"``,
    ``"gmr"``) closing the loop. The F/T sensor draws from ``rng(seed, "ft_sensor")``, the
    teacher's tremor from ``rng(seed, "teacher")`` (:func:`lfd_drake.seeds.rng`).
    ``box="container_sill"`` is the aliased condition: the sill box and its teacher
    (:class:`~lfd_drake.systems.partners.sill_teacher.SillTeacher`); the policies are the
    ``models`` given (for that box, the aliased condition's models).
    Returns ``(diagram, Handles)``."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from lfd_drake.seeds import rng
    from lfd_drake.systems.learners.wrench_policy import GMRaPolicy, GMRPolicy
    from lfd_drake.systems.partners.haptic_teacher import HapticTeacher
    from lfd_drake.systems.partners.sill_teacher import SillTeacher, SillTeacherParams
    from lfd_drake.systems.stations.container import MakeContainerStation

    if driver not in ("teacher", "gmra", "gmr"):
        raise ValueError(f"driver must be 'teacher', 'gmra' or 'gmr', got {driver!r}")
    builder = DiagramBuilder()
    station_diagram, st = MakeContainerStation(
        rng(seed, "ft_sensor"), time_step=config.time_step_s, sensor_period=config.sensor_period_s,
        noise_torque=config.noise_torque, noise_force=config.noise_force,
        vibration_gain=config.vibration_gain, dropout_prob=dropout_prob,
        start_s=config.settle_s, cutoff_hz=config.cutoff_hz,
        filter_order=config.filter_order, recording=recording, box=box)
    station = builder.AddNamedSystem("station", station_diagram)
    wrench = station.GetOutputPort("wrench")
    if driver == "teacher":
        hole_xy = st.plant.GetFrameByName("hole", st.box).GetFixedPoseInBodyFrame() \
            .translation()[:2]
        sill = box == "container_sill"
        cls, default = (SillTeacher, SillTeacherParams) if sill else (HapticTeacher,
                                                                      TeacherParams)
        ctrl = builder.AddNamedSystem("teacher", cls(
            st.plant, st.arm, st.mount, st.ball, teacher_params or default(),
            config.control_period_s, rng(seed, "teacher"), hole_xy=hole_xy))
        builder.Connect(station.GetOutputPort("plant_state"), ctrl.get_input_port(0))
        builder.Connect(wrench, ctrl.get_input_port(1))
    else:
        cls = GMRaPolicy if driver == "gmra" else GMRPolicy
        ctrl = builder.AddNamedSystem(f"{driver}_policy", cls(
            models.gmra, models.selected, config.control_period_s, n_joints=6))
        builder.Connect(wrench, ctrl.get_input_port(0))
    builder.Connect(ctrl.get_output_port(0), station.GetInputPort("joint_velocity_command"))
    dt = config.control_period_s
    logs = {"wrench": LogVectorOutput(wrench, builder, dt),
            "omega": LogVectorOutput(ctrl.get_output_port(0), builder, dt),
            "aux": LogVectorOutput(ctrl.get_output_port(1), builder, dt),
            "arm": LogVectorOutput(station.GetOutputPort("arm_state"), builder, dt)}
    return builder.Build(), Handles(station=st, plant=st.plant, mount=st.mount, ball=st.ball,
                                    controller=ctrl, logs=logs)


def teacher_demo(config, key: str, positions, params_cls, pos_id: int, rep: int, seed: int,
                 box: str = "container") -> Demo:
    """One teacher demonstration from ``positions[pos_id - 1]`` (jittered by
    ``config.position_jitter_m``), the teacher's parameters drawn by ``params_cls.sample``;
    every draw from ``rng(seed, key, pos_id, rep)``."""
    from lfd_drake.seeds import rng

    gen = rng(seed, key, pos_id, rep)
    params = params_cls.sample(gen)
    xy = np.asarray(positions[pos_id - 1]) + gen.uniform(
        -config.position_jitter_m, config.position_jitter_m, 2)
    demo = simulate(config, driver="teacher", start_xy=xy, seed=int(gen.integers(2**62)),
                    teacher_params=params, time_limit_s=config.demo_time_limit_s,
                    hold_after_s=config.done_hold_s, box=box)
    demo.position_id = pos_id
    demo.extra.update(rep=rep, start_xy=xy.tolist())
    return demo


def simulate(config, *, driver: str, start_xy, seed: int, models=None,
             teacher_params=None, time_limit_s: float | None = None,
             dropout_prob: float = 0.0, recording=None, hold_after_s: float = 0.0,
             box: str = "container") -> Demo:
    """Runs one episode from the ball at ``start_xy`` until it has left or time runs out.

    The ball has left through the hole when its centre is 2 cm below the box floor under
    the hole (:func:`~.analysis.exited_through_hole`); leaving elsewhere is a spill.
    """
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    diagram, h = build_diagram(config, models, driver=driver, seed=seed,
                               teacher_params=teacher_params, dropout_prob=dropout_prob,
                               recording=recording, box=box)
    plant, mount, ball = h.plant, h.mount, h.ball
    simulator = Simulator(diagram)
    ctx = simulator.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    X_WC = mount.CalcPoseInWorld(pc)
    plant.SetFreeBodyPose(pc, ball, X_WC @ RigidTransform(
        [float(start_xy[0]), float(start_xy[1]), FLOOR_TOP + BALL_R]))
    simulator.Initialize()
    if recording is not None:
        recording.start()
    t0 = config.settle_s  # the task (and the F/T stream) starts once the ball rests
    limit = t0 + (config.time_limit_s if time_limit_s is None else float(time_limit_s))
    t_exit, spilled, max_z, t, z_prev = None, False, -np.inf, 0.0, None
    trace = []  # (t - settle, ball x, y, z in the box) at every 20 ms check
    start = time.perf_counter()
    while t < limit - 1e-9:
        t_prev, t = t, min(t + 0.02, limit)
        simulator.AdvanceTo(t)
        p = ball_in_box(plant, pc, mount, ball)
        trace.append((t - t0, *p))
        if t_exit is None:
            max_z = max(max_z, float(p[2]))
            if p[2] < EXIT_DEPTH_M:
                t_exit = crossing_time(t_prev, z_prev, t, float(p[2]), EXIT_DEPTH_M) - t0
                spilled = not exited_through_hole(p, max_z)
                if hold_after_s <= 0:
                    break
                limit = min(limit, t + hold_after_s)
            z_prev = float(p[2])
    wall = time.perf_counter() - start
    logs = {k: v.FindLog(ctx) for k, v in h.logs.items()}
    tt = logs["wrench"].sample_times() - t0
    n_drop = h.controller.n_dropouts(h.controller.GetMyContextFromRoot(ctx)) \
        if driver != "teacher" else 0
    success = t_exit is not None and not spilled
    wrench = logs["wrench"].data().T

    # A logger samples its port at tick k before the discrete updates of tick k, so the
    # decision of tick k (command, phase, alpha) from the wrench logged at k appears one
    # row later: pair row k's wrench with row k + 1's decision (the last row has none).
    def decided(rows):
        return np.vstack([rows[1:], np.full((1, rows.shape[1]), np.nan)])

    omega, aux = decided(logs["omega"].data().T), decided(logs["aux"].data().T)
    # Rows from the task start on; a demonstration also drops rows without a reading.
    keep = (tt > -1e-9) & np.isfinite(omega).all(axis=1)
    if driver == "teacher":
        keep &= ~np.isnan(wrench).any(axis=1)
    tt, wrench, aux, omega = tt[keep], wrench[keep], aux[keep], omega[keep]
    return Demo(
        position_id=-1, t=tt, wrench=wrench, omega=omega, q=logs["arm"].data()[:6].T[keep],
        phase=aux[:, 0] if driver == "teacher" else np.full(len(tt), -1.0),
        success=success, time_to_empty_s=t_exit if success else None,
        extra={"spilled": spilled, "sim_time_s": float(simulator.get_context().get_time()),
               "real_time_factor": float(simulator.get_context().get_time() / max(wall, 1e-9)),
               "alpha": aux if driver != "teacher" else None, "n_dropout_ticks": n_drop,
               "final_ball_xyz": ball_in_box(plant, pc, mount, ball).tolist(),
               "ball_trace": np.array(trace).reshape(-1, 4)})


# ------------------------------------------------------------------------- runs
#: Where a sill-box run is (:func:`sill_stage`): before the ball first reached the back
#: wall, between that and hopping the sill, behind the sill.
SILL_STAGES = ("back", "run", "pocket")
#: The ball reached the back (-y) wall: its centre below this y (m, box frame).
BACK_WALL_Y = -0.07
#: Paired sill-box runs diverge once their ball positions differ by more than this (m).
DIVERGE_M = 0.01


def sill_stage(trace, t: float) -> str:
    """The stage (:data:`SILL_STAGES`) of a sill-box run at time ``t`` from its ball trace
    (``(t, x, y, z)`` rows of ``Demo.extra["ball_trace"]``)."""
    from lfd_drake.partners.sill_teacher import SILL_BACK_Y

    past = trace[trace[:, 0] <= t + 1e-9]
    if np.any(past[:, 2] > SILL_BACK_Y + BALL_R):
        return "pocket"
    return "run" if np.any(past[:, 2] < BACK_WALL_Y) else "back"


def closed_loop_row(config, models, driver: str, xy, seed: int,
                    box: str = "container") -> tuple[dict, Demo]:
    """One closed-loop run from ``xy``: its trial row and the run. A sill-box row also
    says whether the ball reached the back wall and hopped the sill."""
    run = simulate(config, driver=driver, start_xy=xy, seed=seed, models=models, box=box)
    row = {"driver": driver, "start_xy": list(map(float, xy)), "success": run.success,
           "time_to_empty_s": run.time_to_empty_s, "spilled": run.extra["spilled"],
           "real_time_factor": run.extra["real_time_factor"],
           "final_ball_xyz": run.extra["final_ball_xyz"]}
    if box == "container_sill":
        tr = run.extra["ball_trace"]
        row["reached_back_wall"] = bool(np.any(tr[:, 2] < BACK_WALL_Y))
        row["hopped_sill"] = sill_stage(tr, np.inf) == "pocket" or run.success
    return row, run


def divergence(a: Demo, b: Demo) -> dict:
    """Where two sill-box runs from the same start part: the first time their balls are
    more than :data:`DIVERGE_M` apart (in the floor plane, or one ball gone), and the stage
    of each run then. ``{"t_s": None}`` if they never part."""
    ta, tb = a.extra["ball_trace"], b.extra["ball_trace"]
    n = min(len(ta), len(tb))
    gap = np.linalg.norm(ta[:n, 1:3] - tb[:n, 1:3], axis=1)
    gone = (ta[:n, 3] < 0) != (tb[:n, 3] < 0)
    idx = np.flatnonzero((gap > DIVERGE_M) | gone)
    if n < max(len(ta), len(tb)) and not idx.size:
        idx = np.array([n - 1])  # one run ended (emptied) while the other went on
    if not idx.size:
        return {"t_s": None}
    t = float(ta[idx[0], 0])
    return {"t_s": t, "stage_a": sill_stage(ta, t), "stage_b": sill_stage(tb, t)}


def paired_runs(config, models, xy, seed: int, box: str = "container", **tags) -> dict:
    """Both policies (and the teacher) from the same start with the same seed: common
    random numbers, so a paired difference is the drivers' and not the noise draws'. The
    teacher's tremor draws from the same generator, so its noise stream is not
    draw-for-draw the policies'. In the sill box the GMRa and GMR rows also carry their
    :func:`divergence` (``a`` = GMRa)."""
    drivers = ("gmra", "gmr") + (("teacher",) if config.teacher_reference else ())
    out = {d: closed_loop_row(config, models, d, xy, seed, box) for d in drivers}
    rows = [{**out[d][0], **tags} for d in drivers]
    if box == "container_sill":
        div = divergence(out["gmra"][1], out["gmr"][1])
        for r in rows[:2]:
            r["divergence"] = div
    return {"runs": rows}
