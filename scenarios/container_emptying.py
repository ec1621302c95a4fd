"""container_emptying: a robot empties a box blindly, from force/torque alone (HMM + GMRa).

The scene and the experiment, read top to bottom:

* **plant**: MultibodyPlant (SAP, 1 ms, point contact) with the 6-DOF arm ``arm6`` holding
  the ``container`` (a 0.2 m box with a 5 cm hole in its floor against the middle of the +y
  wall, away from the corners) on top of its
  upward-pointing flange (welded, 4 cm F/T standoff); a free ``ball`` (r = 18 mm, 50 g)
  rolls inside. The arm follows joint-velocity commands: ``q_ref`` is integrated from the
  command and fed to the plant's joint PD (desired state ``[q_ref, omega]``) with gravity
  feed-forward.
* **perception**: the weld's reaction wrench (``ForceTorqueSensor``: noise, the box's
  vibration, optional dropouts) -> ``MassCompensation`` (removes the box's weight for the
  current orientation, leaving the ball's effect) -> ``ButterworthLowPass`` (scipy design,
  stepwise, state in Drake discrete state).
* **teacher**: ``HapticTeacher`` sees the ball and feels the compensated wrench; it brings
  the ball to the wall adjacent to the hole (+y) and rolls it along that wall into the
  hole -- towards +x from one side of the hole, towards -x from the other: the task's two
  solution branches -- commanding joint velocities (mostly wrist joints). 3 demonstrations
  from each of 10 initial positions along the box edges (paper §V), sampled at the 100 Hz
  control rate.
* **learning**: mutual information ranks the six wrench channels against the joint
  velocities and keeps two; an ergodic 4-state full-covariance Gaussian HMM is fitted by
  Baum-Welch on ``d = (T_sel, omega_1..6)`` (also 3 states on the positions {1..4}, the
  paper's Fig. 3). ``GMRaPolicy`` (eq. (8), weights = online forward variable) drives the
  robot; ``GMRPolicy`` (eq. (7), weights from the current input only) is the baseline.
* **experiment** (``evaluate``): leave-one-out per initial position (MSE and smoothness
  against the held-out teacher demonstration), then closed loop from the 10 trained
  positions, ``n_trials`` random ones and ``n_centre`` starts near the floor centre (the
  one ambiguous reading, see :func:`centre_radius`) with a time limit (the policy keeps
  acting after a miss, which is the paper's "retries"); success = the ball leaves through
  the hole. Per condition: success, mean / median / 90th percentile time to empty, and a
  paired comparison of the two policies from the same starts.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

NAME = "container_emptying"
SUMMARY = "force-only container emptying: ergodic HMM + GMRa policy from F/T demonstrations"
DEFAULT_TRIALS = 40
QUICK_TRIALS = 2

#: Arm posture with the flange pointing up, holding the box level on top of it (rad).
ARM6_POSTURE = (0.0, -1.5708, 1.5708, -1.5708, 1.5708, 0.0)
#: The paper's 10 initial positions along the box edges (ball centre, container frame, m).
#: The hole is against the middle of the +y wall (x in [-0.025, 0.025]). 1-4 lie on the
#: opposite (-y) wall, 5-7 on the -x wall, 8 on the +x wall, 9 on the +y wall right of the
#: hole and 10 in the -x/+y corner. None is in line with the hole (|x| >= 0.045), so every
#: demonstration rolls along the +y wall: 1, 2, 5, 6, 7 and 10 towards +x, 3, 4, 8 and 9
#: towards -x.
INITIAL_POSITIONS = (
    (-0.075, -0.075), (-0.045, -0.075), (0.045, -0.075), (0.075, -0.075),
    (-0.075, -0.030), (-0.075, 0.010), (-0.075, 0.045), (0.075, -0.030),
    (0.060, 0.075), (-0.075, 0.075),
)
#: Box mass and centre of mass in the sensor (mount) frame, as the controller knows them.
BOX_MASS = 0.5
BOX_COM = (0.0, -0.002064978, 0.020110132)
STANDOFF = 0.04
#: Ball mass (kg), as in the ``ball`` model.
BALL_MASS = 0.05
#: Noise standard deviations within which a ball near the centre reads like no ball
#: (see :func:`centre_radius`).
CENTRE_K_SIGMA = 3.0

# Paper's numbers for report.md (qualitative where the paper gives no number).
PAPER = {
    "selected_features": "Tx, Ty",
    "n_states": "4 (all positions), 3 (positions 1-4)",
    "trained": "all 10 positions emptied",
    "random": "all emptied (some after a miss and more motion)",
}


@dataclass
class Config:
    """Settings of the scenario.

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
        settle_s: The ball is released onto the floor at ``t = 0``; the F/T stream, and
            with it the teacher or policy, starts once it has settled, at ``settle_s``.
            All times of an episode (logs, time to empty, limits) count from then.
        demo_time_limit_s: Longest demonstration.
        done_hold_s: Recording kept after the ball has left (the "no motion" state).
        n_features: Wrench channels kept by mutual information.
        n_states: HMM states on all positions; ``n_states_subset`` on ``subset_positions``.
        time_limit_s: Closed-loop time limit per trial.
        random_seed: Seed of the random initial positions (shared by both policies).
        n_centre: Closed-loop starts drawn in the centre disc (:func:`centre_position`).
        teacher_reference: Also run the teacher (nominal :class:`TeacherParams`, seeing the
            ball) from every closed-loop start, with the same seed: the demonstrator's own
            time from that start, a ceiling for any policy that sees only the wrench.
        fit_seed: Seed of hmmlearn's initialisation.
    """

    time_step_s: float = 1e-3
    sensor_period_s: float = 1e-3
    control_period_s: float = 0.01
    cutoff_hz: float = 5.0
    filter_order: int = 2
    noise_torque: float = 2e-3
    noise_force: float = 0.05
    vibration_gain: float = 0.02
    positions: tuple[int, ...] = tuple(range(1, 11))
    demos_per_position: int = 3
    position_jitter_m: float = 0.004
    settle_s: float = 0.2
    demo_time_limit_s: float = 10.0
    done_hold_s: float = 0.3
    n_features: int = 2
    n_states: int = 4
    n_states_subset: int = 3
    subset_positions: tuple[int, ...] = (1, 2, 3, 4)
    time_limit_s: float = 30.0
    random_seed: int = 2012
    fit_seed: int = 0
    trained_closed_loop: tuple[int, ...] = tuple(range(1, 11))
    n_centre: int = 20
    teacher_reference: bool = True

    @classmethod
    def quick(cls) -> Config:
        return cls(positions=(1, 2, 3, 4, 5, 8), demos_per_position=2, time_limit_s=10.0,
                   demo_time_limit_s=8.0, trained_closed_loop=(3,), n_centre=2)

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
        if len(set(self.trained_closed_loop)) != len(self.trained_closed_loop):
            raise ValueError("trained_closed_loop must not repeat a position (its runs are "
                             f"paired by position id), got {self.trained_closed_loop}")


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


@dataclass
class ContainerModels:
    """Everything ``teach`` produces (numpy-only, picklable)."""

    demos: list
    mi_scores: np.ndarray
    selected: np.ndarray
    gmra: object            # GMRa on all demonstrations
    gmra_subset: object     # GMRa, n_states_subset, subset positions
    gmra_loo: object        # GMRa without the held-out demonstrations
    loo_train: list
    loo_test: list
    teach_wall_s: float = 0.0


# ------------------------------------------------------------------------- diagram
def build_diagram(config: Config, *, driver: str, rng: np.random.Generator, models=None,
                  teacher_params=None, dropout_prob: float = 0.0, recording=None):
    """The scene with a teacher or a learned policy closing the loop.

    Args:
        config: Settings.
        driver: ``"teacher"``, ``"gmra"`` or ``"gmr"``.
        rng: Generator for sensor noise, vibration and tremor.
        models: :class:`ContainerModels` (policies only).
        teacher_params: ``TeacherParams`` (teacher only).
        dropout_prob: Sensor dropout probability per sample.
        recording: Optional :class:`lfd_drake.systems.recording.Recording`.

    Returns:
        ``(diagram, handles)``.
    """
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from lfd_drake.systems import container as C
    from lfd_drake.systems.models import add_model

    if driver not in ("teacher", "gmra", "gmr"):
        raise ValueError(f"driver must be 'teacher', 'gmra' or 'gmr', got {driver!r}")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, config.time_step_s)
    arm = add_model(plant, "arm6")
    box = add_model(plant, "container", parent_frame=plant.GetFrameByName("flange", arm),
                    X_PB=RigidTransform([0, 0, STANDOFF]))
    ball_inst = add_model(plant, "ball")
    joints = [plant.GetJointByName(n, arm) for n in
              ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")]
    for j, q in zip(joints, ARM6_POSTURE, strict=True):
        j.set_default_positions([q])
    plant.Finalize()
    weld = plant.GetJointByName("flange_welds_to_container", box)
    mount = plant.GetFrameByName("mount", box)
    ball = plant.GetBodyByName("ball", ball_inst)
    arm_state = plant.get_state_output_port(arm)

    h = config.sensor_period_s
    sensor = builder.AddNamedSystem("ft_sensor", C.ForceTorqueSensor(
        plant, weld, arm, h, rng, noise_torque=config.noise_torque,
        noise_force=config.noise_force, vibration_gain=config.vibration_gain,
        dropout_prob=dropout_prob, start_s=config.settle_s))
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.get_input_port(0))
    builder.Connect(arm_state, sensor.get_input_port(1))
    comp = builder.AddNamedSystem("mass_compensation", C.MassCompensation(
        plant, arm, mount, BOX_MASS, BOX_COM))
    builder.Connect(sensor.get_output_port(), comp.get_input_port(0))
    builder.Connect(arm_state, comp.get_input_port(1))
    lowpass = builder.AddNamedSystem("lowpass", C.ButterworthLowPass(
        6, config.cutoff_hz, h, config.filter_order))
    builder.Connect(comp.get_output_port(), lowpass.get_input_port(0))

    if driver == "teacher":
        hole_xy = plant.GetFrameByName("hole", box).GetFixedPoseInBodyFrame().translation()[:2]
        ctrl = builder.AddNamedSystem("teacher", C.HapticTeacher(
            plant, arm, mount, ball, teacher_params or C.TeacherParams(),
            config.control_period_s, rng, hole_xy=hole_xy))
        builder.Connect(plant.get_state_output_port(), ctrl.get_input_port(0))
        builder.Connect(lowpass.get_output_port(0), ctrl.get_input_port(1))
        cmd_port = ctrl.get_output_port(0)
        aux_port = ctrl.get_output_port(1)
    else:
        cls = C.GMRaPolicy if driver == "gmra" else C.GMRPolicy
        ctrl = builder.AddNamedSystem(f"{driver}_policy", cls(
            models.gmra, models.selected, config.control_period_s, n_joints=6))
        builder.Connect(lowpass.get_output_port(0), ctrl.get_input_port(0))
        cmd_port = ctrl.get_output_port(0)
        aux_port = ctrl.get_output_port(1)
    lo = np.array([j.position_lower_limits()[0] for j in joints])
    hi = np.array([j.position_upper_limits()[0] for j in joints])
    integ = builder.AddNamedSystem("velocity_integrator", C.JointVelocityIntegrator(
        ARM6_POSTURE, h, lo, hi))
    builder.Connect(cmd_port, integ.get_input_port(0))
    builder.Connect(integ.get_output_port(), plant.get_desired_state_input_port(arm))
    grav = builder.AddNamedSystem("gravity_feedforward", C.GravityFeedforward(plant, arm, ball))
    builder.Connect(arm_state, grav.get_input_port(0))
    builder.Connect(grav.get_output_port(), plant.get_actuation_input_port())

    dt = config.control_period_s
    logs = {
        "wrench": LogVectorOutput(lowpass.get_output_port(0), builder, dt),
        "omega": LogVectorOutput(cmd_port, builder, dt),
        "aux": LogVectorOutput(aux_port, builder, dt),
        "arm": LogVectorOutput(arm_state, builder, dt),
    }
    if recording is not None:
        recording.add_to_builder(builder, scene_graph, plant=plant, contact=True)
    diagram = builder.Build()
    return diagram, {"plant": plant, "mount": mount, "ball": ball, "logs": logs,
                     "controller": ctrl, "arm": arm}


def ball_in_box(plant, plant_ctx, mount, ball) -> np.ndarray:
    """Ball centre in the container (mount) frame."""
    X_WC = mount.CalcPoseInWorld(plant_ctx)
    return X_WC.inverse() @ plant.EvalBodyPoseInWorld(plant_ctx, ball).translation()


#: The ball has left the box when its centre is this far below the floor (m, box frame).
EXIT_DEPTH_M = -0.02


def crossing_time(t_prev: float, z_prev, t: float, z: float, level: float) -> float:
    """When a falling ball crossed ``level``: linear interpolation between two samples.

    The simulation is checked every 20 ms; the first sample below ``level`` at ``t``
    (height ``z``) and the one before at ``t_prev`` (``z_prev``, ``None`` if there is none)
    bracket the crossing, so the time to empty is not quantised to the check period.
    Without a bracketing sample above ``level`` the sample time ``t`` is returned.
    """
    if z_prev is None or not z_prev > level or not z < level:
        return float(t)
    return float(t_prev + (t - t_prev) * (z_prev - level) / (z_prev - z))


def exited_through_hole(p_exit, max_z: float) -> bool:
    """Whether a ball first seen 2 cm below the floor at ``p_exit`` left through the hole.

    It must be under the hole (3 cm of slack on its open sides and 1.5 cm beyond the wall,
    for the box moving while it falls) and must never have risen to the wall top (a ball
    thrown over a wall is a spill).
    """
    from lfd_drake.systems.container import HOLE_SIDE, HOLE_XY, INNER_HALF

    x, y = float(p_exit[0]), float(p_exit[1])
    half = HOLE_SIDE / 2
    return (abs(x - HOLE_XY[0]) < half + 0.03 and HOLE_XY[1] - half - 0.03 < y
            < INNER_HALF + 0.015 and max_z < 0.06)


def simulate(config: Config, *, driver: str, start_xy, seed: int, models=None,
             teacher_params=None, time_limit_s: float | None = None,
             dropout_prob: float = 0.0, recording=None, hold_after_s: float = 0.0) -> Demo:
    """Runs one episode from the ball at ``start_xy`` until it has left or time runs out.

    The ball has left through the hole when its centre is 2 cm below the box floor while
    inside the box's footprint; leaving elsewhere (over a wall) is a failure ("spilled").
    """
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.container import BALL_R, FLOOR_TOP

    rng = make_rng(seed, 1)
    diagram, h = build_diagram(config, driver=driver, rng=rng, models=models,
                               teacher_params=teacher_params, dropout_prob=dropout_prob,
                               recording=recording)
    plant, mount, ball = h["plant"], h["mount"], h["ball"]
    simulator = Simulator(diagram)
    ctx = simulator.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    X_WC = mount.CalcPoseInWorld(pc)
    x0, y0 = float(start_xy[0]), float(start_xy[1])
    plant.SetFreeBodyPose(pc, ball, X_WC @ RigidTransform([x0, y0, FLOOR_TOP + BALL_R]))
    simulator.Initialize()
    if recording is not None:
        recording.start()
    t0 = config.settle_s  # the task (and the F/T stream) starts once the ball rests
    limit = t0 + (config.time_limit_s if time_limit_s is None else float(time_limit_s))
    chunk = 0.02
    t_exit = None
    spilled = False
    max_z = -np.inf
    start = time.perf_counter()
    t = 0.0
    z_prev = None
    while t < limit - 1e-9:
        t_prev, t = t, min(t + chunk, limit)
        simulator.AdvanceTo(t)
        p = ball_in_box(plant, pc, mount, ball)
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
    logs = {k: v.FindLog(ctx) for k, v in h["logs"].items()}
    tt = logs["wrench"].sample_times() - t0
    aux = logs["aux"].data().T
    n_drop = h["controller"].n_dropouts(
        h["controller"].GetMyContextFromRoot(ctx)) if driver != "teacher" else 0
    success = t_exit is not None and not spilled
    wrench = logs["wrench"].data().T
    # A logger samples its port at tick k before the discrete updates of tick k, so the
    # command (and the teacher's phase, the policy's alpha) decided at tick k from the
    # wrench logged at k appears one row later: pair row k's wrench with row k + 1's
    # decision (the last row has none and is dropped). Unshifted, a demonstration taught
    # T_k -> omega_{k-1}, which the policy then executed one tick late, and its first row
    # paired the first reading with the teacher's "no reading yet" stand-still.
    def decided(rows):  # row k + 1 -> row k, NaN last row
        return np.vstack([rows[1:], np.full((1, rows.shape[1]), np.nan)])

    omega, aux = decided(logs["omega"].data().T), decided(aux)
    # Rows from the task start on; a demonstration also drops rows without a reading (no
    # sample yet, i.e. the first tick of the stream).
    keep = (tt > -1e-9) & np.isfinite(omega).all(axis=1)
    if driver == "teacher":
        keep &= ~np.isnan(wrench).any(axis=1)
    tt, wrench, aux, omega = tt[keep], wrench[keep], aux[keep], omega[keep]
    q_arm = logs["arm"].data()[:6].T[keep]
    return Demo(
        position_id=-1, t=tt, wrench=wrench, omega=omega, q=q_arm,
        phase=aux[:, 0] if driver == "teacher" else np.full(len(tt), -1.0),
        success=success, time_to_empty_s=t_exit if success else None,
        extra={"spilled": spilled, "sim_time_s": float(simulator.get_context().get_time()),
               "real_time_factor": float(simulator.get_context().get_time() / max(wall, 1e-9)),
               "alpha": aux if driver != "teacher" else None, "n_dropout_ticks": n_drop,
               "final_ball_xyz": ball_in_box(plant, pc, mount, ball).tolist()})


# -------------------------------------------------------------------------- teach
def _demo_task(config: Config, pos_id: int, rep: int, seed: int) -> Demo:
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.container import TeacherParams

    rng = make_rng(seed, 100 + pos_id, rep)
    params = TeacherParams.sample(rng)
    xy = np.asarray(INITIAL_POSITIONS[pos_id - 1]) + rng.uniform(
        -config.position_jitter_m, config.position_jitter_m, 2)
    demo = simulate(config, driver="teacher", start_xy=xy, seed=int(rng.integers(2**62)),
                    teacher_params=params, time_limit_s=config.demo_time_limit_s,
                    hold_after_s=config.done_hold_s)
    demo.position_id = pos_id
    demo.extra["rep"] = rep
    demo.extra["start_xy"] = xy.tolist()
    return demo


def record_demonstrations(config: Config, seed: int, progress: bool = True) -> list[Demo]:
    """``demos_per_position`` teacher demonstrations from every configured position."""
    from tqdm.auto import tqdm

    tasks = [(p, r) for r in range(config.demos_per_position) for p in config.positions]
    demos = []
    for p, r in tqdm(tasks, desc="demonstrations", disable=not progress, leave=False):
        demos.append(_demo_task(config, p, r, seed))
    return demos


def _stack(demos: list[Demo], selected) -> tuple[np.ndarray, np.ndarray, list[int]]:
    x = np.concatenate([d.wrench[:, selected] for d in demos])
    y = np.concatenate([d.omega for d in demos])
    return x, y, [len(d.t) for d in demos]


def fit_models(config: Config, demos: list[Demo]) -> ContainerModels:
    """MI feature selection, then the HMMs (all, subset, leave-one-out)."""
    from lfd_drake.learning.container import (
        demo_split,
        fit_gmra_policy,
        mutual_information_scores,
        select_features,
    )

    ok = [d for d in demos if d.success]
    if len(ok) < 2:
        raise RuntimeError(f"only {len(ok)} of {len(demos)} demonstrations emptied the box")
    W = np.concatenate([d.wrench for d in ok])
    Y = np.concatenate([d.omega for d in ok])
    scores = mutual_information_scores(W, Y, random_state=config.fit_seed)
    selected = select_features(scores, config.n_features)
    x, y, lengths = _stack(ok, selected)
    gmra = fit_gmra_policy(x, y, lengths, config.n_states, random_state=config.fit_seed)
    sub = [d for d in ok if d.position_id in config.subset_positions]
    xs, ys, ls = _stack(sub, selected) if sub else (x, y, lengths)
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
    start = time.perf_counter()
    demos = record_demonstrations(config, seed, progress)
    models = fit_models(config, demos)
    models.teach_wall_s = time.perf_counter() - start
    models.n_demos_recorded = len(demos)
    return models


# ------------------------------------------------------------------ evaluation parts
def leave_one_out(config: Config, models: ContainerModels) -> dict:
    """Synthesise every held-out demonstration's velocities from its wrench sequence."""
    from lfd_drake.learning.container import rms_acceleration, velocity_mse

    g = models.gmra_loo
    dt = config.control_period_s
    rows = []
    for i in models.loo_test:
        d = models.demos[i]
        x = d.wrench[:, models.selected]
        y_a = g.predict_sequence(x)
        y_r = g.predict_gmr(x)
        rows.append({"position_id": d.position_id,
                     "mse_gmra": velocity_mse(y_a, d.omega), "mse_gmr": velocity_mse(y_r, d.omega),
                     "smooth_teacher": rms_acceleration(d.omega, dt),
                     "smooth_gmra": rms_acceleration(y_a, dt),
                     "smooth_gmr": rms_acceleration(y_r, dt)})
    mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k != "position_id"}
    return {"per_position": rows, **mean}


def _closed_loop(config: Config, models, driver: str, xy, seed: int) -> dict:
    run = simulate(config, driver=driver, start_xy=xy, seed=seed, models=models)
    return {"driver": driver, "start_xy": list(map(float, xy)), "success": run.success,
            "time_to_empty_s": run.time_to_empty_s, "spilled": run.extra["spilled"],
            "real_time_factor": run.extra["real_time_factor"],
            "final_ball_xyz": run.extra["final_ball_xyz"]}


def random_position(config: Config, index: int) -> np.ndarray:
    """Random initial position ``index`` (uniform on the floor, away from the hole).

    Rejected: starts within 2 cm of the hole's span, i.e. ``|x - x_hole| < 0.045`` and
    ``y > 0.03`` for the hole against the +y wall.
    """
    from lfd_drake.learning.random import make_rng
    from lfd_drake.systems.container import HOLE_SIDE, HOLE_XY

    rng = make_rng(config.random_seed, index)
    half = HOLE_SIDE / 2
    while True:
        xy = rng.uniform(-0.075, 0.075, 2)
        if not (abs(xy[0] - HOLE_XY[0]) < half + 0.02 and xy[1] > HOLE_XY[1] - half - 0.02):
            return xy


def _paired(config: Config, models, xy, seed: int, **tags) -> dict:
    """Both policies from the same start with the same seed (common random numbers: the
    same sensor noise, vibration and dropouts), so a paired difference is the policies'
    and not the noise draws'. ``{"runs": [GMRa row, GMR row(, teacher row)]}``, each row
    tagged. With ``config.teacher_reference`` the teacher (nominal parameters) runs from
    the same start with the same seed; its hand tremor draws from the same generator, so
    its noise stream is not draw-for-draw the policies'."""
    drivers = ("gmra", "gmr") + (("teacher",) if config.teacher_reference else ())
    return {"runs": [{**_closed_loop(config, models, d, xy, seed), **tags}
                     for d in drivers]}


def trained_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Closed loop from trained position ``config.trained_closed_loop[trial_id]``, both
    policies (:func:`_paired`)."""
    pos = config.trained_closed_loop[trial_id]
    return _paired(config, models, INITIAL_POSITIONS[pos - 1], seed, position_id=pos)


def random_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Closed loop from random position ``trial_id``, both policies (:func:`_paired`)."""
    return _paired(config, models, random_position(config, trial_id), seed,
                   random_index=trial_id)


def centre_radius(config: Config) -> float:
    """Radius (m) of the floor-centre disc where a resting ball reads like no ball.

    A ball of mass ``m`` resting at ``r`` from the floor centre (on the sensor axis) loads
    the level box with a torque of magnitude ``m g r`` (``Tx = m g y``, ``Ty = -m g x``);
    with the ball gone the compensated torques read zero plus noise. The policy decides
    whether to move on its first readings, and the low-pass filter is initialised on the
    first raw sample (:class:`ButterworthLowPass`), so these carry the sensor's own per-
    sample noise ``noise_torque`` (the filtered steady-state noise, about 0.1 of it, is
    reached only after ~0.1 s). The disc is where the ball's torque is within
    :data:`CENTRE_K_SIGMA` of those standard deviations of the "ball gone" reading:
    ``r = k noise_torque / (m g)`` -- 12.2 mm for 2e-3 N m, 50 g and k = 3.
    """
    from lfd_drake.systems.container import _G

    return CENTRE_K_SIGMA * config.noise_torque / (BALL_MASS * _G)


def centre_position(config: Config, index: int) -> np.ndarray:
    """Centre start ``index``: uniform in the disc of :func:`centre_radius` at the centre.

    Seeded by ``(random_seed, index, 1)``, a stream separate from :func:`random_position`'s
    ``(random_seed, index)`` (a stream path ending in zeros equals the shorter path, see
    :func:`~lfd_drake.learning.random.make_rng`: the earlier ``(random_seed, 1, index)``
    made centre start 0 the same draws as random start 1).
    """
    from lfd_drake.learning.random import make_rng

    rng = make_rng(config.random_seed, index, 1)
    r = centre_radius(config) * np.sqrt(rng.uniform())
    phi = rng.uniform(0.0, 2 * np.pi)
    return np.array([r * np.cos(phi), r * np.sin(phi)])


def centre_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """Closed loop from centre start ``trial_id``, both policies (:func:`_paired`)."""
    return _paired(config, models, centre_position(config, trial_id), seed,
                   centre_index=trial_id)


def run_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """One trial: the GMRa policy from random position ``trial_id``."""
    return _closed_loop(config, models, "gmra", random_position(config, trial_id), seed)


def gmra_tick_us(g, x) -> float:
    """Mean cost (µs) per row of ``x`` of the online forward step + eq. (8) of ``g``."""
    from lfd_drake.learning.container import forward_tick

    alpha, steps = g.startprob.copy(), 0
    t0 = time.perf_counter()
    for row in x:
        log_b, m_k = g.regressor.single_terms(row)
        alpha = forward_tick(alpha, steps, g.startprob, g.transmat, log_b)
        _ = alpha @ m_k
        steps += 1
    return 1e6 * (time.perf_counter() - t0) / len(x)


def policy_step_us(models: ContainerModels, n: int = 2000) -> dict:
    """Per-tick cost (µs) of eq. (8) with the online forward step, and of the GMR step."""
    g = models.gmra
    x = np.concatenate([d.wrench[:, models.selected] for d in models.demos])[:n]
    gmra = gmra_tick_us(g, x)
    t1 = time.perf_counter()
    lw = g.regressor.log_weights
    for row in x:
        log_b, m_k = g.regressor.single_terms(row)
        w = np.exp(lw + log_b - np.max(lw + log_b))
        _ = (w / w.sum()) @ m_k
    t2 = time.perf_counter()
    return {"gmra": gmra, "gmr": 1e6 * (t2 - t1) / len(x)}


# ------------------------------------------------------------------------ figures
def _ellipse(ax, mu, cov, color, label=None):
    from matplotlib.patches import Ellipse

    vals, vecs = np.linalg.eigh(cov)
    vals = np.maximum(vals, 1e-18)
    ang = np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1]))
    ax.add_patch(Ellipse(mu, 2 * 2 * np.sqrt(vals[-1]), 2 * 2 * np.sqrt(vals[0]), angle=ang,
                         facecolor=color, alpha=0.35, edgecolor=color, label=label))


def _top_joints(models, k=2) -> list[int]:
    y = np.concatenate([d.omega for d in models.demos])
    return list(np.argsort(-y.std(axis=0))[:k])


COLORS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def _colour(i: int) -> str:
    """Colour of state / joint ``i`` (cycles, so any ``n_states`` can be drawn)."""
    return COLORS[i % len(COLORS)]


JOINT_NAMES = ("ω1 pan", "ω2 lift", "ω3 elbow", "ω4 wrist1", "ω5 wrist2", "ω6 wrist3")


def figure_hmm(models, gmra, demos, path: Path, title: str):
    """Fig. 3/5 style: states' 2-sigma ellipses in input space and output space."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lfd_drake.learning.container import WRENCH_CHANNELS

    sel = models.selected
    jt = _top_joints(models)
    d_in = len(sel)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for d in demos:
        axes[0].plot(d.wrench[:, sel[0]], d.wrench[:, sel[1]], color="0.7", lw=0.5)
        axes[1].plot(d.omega[:, jt[0]], d.omega[:, jt[1]], color="0.7", lw=0.5)
    for i in range(gmra.n_states):
        mu, cov = gmra.means[i], gmra.covars[i]
        _ellipse(axes[0], mu[:2], cov[:2, :2], _colour(i), f"state {i}")
        o = [d_in + jt[0], d_in + jt[1]]
        _ellipse(axes[1], mu[o], cov[np.ix_(o, o)], _colour(i), f"state {i}")
    axes[0].set_xlabel(f"{WRENCH_CHANNELS[sel[0]]} (N m)")
    axes[0].set_ylabel(f"{WRENCH_CHANNELS[sel[1]]} (N m)")
    axes[0].set_title("input space")
    axes[1].set_xlabel(f"{JOINT_NAMES[jt[0]]} (rad/s)")
    axes[1].set_ylabel(f"{JOINT_NAMES[jt[1]]} (rad/s)")
    axes[1].set_title("output space")
    for ax in axes:
        ax.autoscale_view()
        ax.legend(fontsize=7)
    start = ", ".join(f"{p:.2f}" for p in gmra.startprob)
    fig.suptitle(f"{title}  (π = [{start}])")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def multivalued_analysis(models) -> dict:
    """The state pair most overlapping in input space, with its output separation.

    Also how multi-valued the demonstrations are: the fraction of the joint-velocity
    variance left unexplained by the selected torques alone (nearest neighbours from other
    demonstrations), and by the torques plus the teacher's phase (the context an HMM state
    can carry).
    """
    from lfd_drake.learning.container import (
        bhattacharyya_coefficient,
        cross_demo_unexplained_variance,
    )

    X = np.concatenate([d.wrench[:, models.selected] for d in models.demos])
    Y = np.concatenate([d.omega for d in models.demos])
    P = np.concatenate([d.phase for d in models.demos])
    groups = np.concatenate([np.full(len(d.t), i) for i, d in enumerate(models.demos)])
    unexplained = {
        "torques": cross_demo_unexplained_variance(X, Y, groups),
        # phase as a column far larger than any torque distance: neighbours share a phase
        "torques_and_phase": cross_demo_unexplained_variance(
            np.column_stack([X / X.std(axis=0), 100.0 * P]), Y, groups),
    }
    g = models.gmra
    d_in = len(models.selected)
    best = None
    for i in range(g.n_states):
        for j in range(i + 1, g.n_states):
            bc = bhattacharyya_coefficient(g.means[i, :d_in], g.covars[i, :d_in, :d_in],
                                           g.means[j, :d_in], g.covars[j, :d_in, :d_in])
            sep = float(np.linalg.norm(g.means[i, d_in:] - g.means[j, d_in:]))
            score = bc * sep
            if best is None or score > best["score"]:
                best = {"states": [i, j], "input_overlap_bc": bc,
                        "output_mean_distance_rad_s": sep, "score": score}
    best["unexplained_output_variance"] = unexplained
    return best


def figure_multivalued(models, config, path: Path, pair) -> dict:
    """alpha vs GMR weights along one demonstration; the overlapping pair highlighted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = models.gmra
    d = max(models.demos, key=lambda d: len(d.t))
    x = d.wrench[:, models.selected]
    _, alpha = g.predict_sequence(x, return_alpha=True)
    resp = g.regressor.responsibilities(x)
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(d.t, x)
    axes[0].set_ylabel("selected torques (N m)")
    for i in range(g.n_states):
        lw = 2.0 if i in pair["states"] else 0.8
        axes[1].plot(d.t, alpha[:, i], color=_colour(i), lw=lw, label=f"state {i}")
        axes[2].plot(d.t, resp[:, i], color=_colour(i), lw=lw)
    axes[1].set_ylabel("HMM α_t (GMRa)")
    axes[2].set_ylabel("GMM weights (GMR)")
    axes[2].set_xlabel("t (s)")
    axes[1].legend(fontsize=7, ncol=4)
    fig.suptitle(f"position {d.position_id}: states {pair['states']} overlap in input space "
                 f"(BC={pair['input_overlap_bc']:.2f}); α picks one, GMR mixes them")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    entropy = lambda w: float(np.mean(-np.sum(w * np.log(np.maximum(w, 1e-300)), axis=1)))  # noqa: E731
    return {"mean_entropy_alpha": entropy(alpha), "mean_entropy_gmr": entropy(resp)}


def figure_traces(models, config, path: Path, robot: Demo | None = None,
                  position_id: int = 3):
    """Fig. 4 style: torques; joint trajectories and velocities, teacher vs GMRa."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = models.gmra_loo
    tests = [models.demos[i] for i in models.loo_test]
    d = next((t for t in tests if t.position_id == position_id), tests[0])
    x = d.wrench[:, models.selected]
    y_a = g.predict_sequence(x)
    jt = _top_joints(models)
    dt = config.control_period_s
    q_a = np.cumsum(y_a, axis=0) * dt  # joint displacement from the start, GMRa
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=False)
    axes[0].plot(d.t, d.wrench[:, 0], label="Tx")
    axes[0].plot(d.t, d.wrench[:, 1], label="Ty")
    axes[0].set_ylabel("torque (N m)")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"held-out demonstration from position {d.position_id}")
    for k, j in enumerate(jt):
        axes[1].plot(d.t, d.q[:, j] - d.q[0, j], color=_colour(k), label=f"q{j + 1} teacher")
        axes[1].plot(d.t, q_a[:, j], color=_colour(k), ls="--", label=f"q{j + 1} GMRa (LOO)")
        axes[2].plot(d.t, d.omega[:, j], color=_colour(k), label=f"ω{j + 1} teacher")
        axes[2].plot(d.t, y_a[:, j], color=_colour(k), ls="--", label=f"ω{j + 1} GMRa")
    if robot is not None and len(robot.t):
        for k, j in enumerate(jt):
            axes[1].plot(robot.t, robot.q[:, j] - robot.q[0, j], color=_colour(k), ls=":",
                         label=f"q{j + 1} robot closed loop")
    axes[1].set_ylabel("q - q(0) (rad)")
    axes[2].set_ylabel("joint velocity (rad/s)")
    axes[2].set_xlabel("t (s)")
    for ax in axes[1:]:
        ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_mi(models, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lfd_drake.learning.container import WRENCH_CHANNELS

    fig, ax = plt.subplots(figsize=(6, 3.2))
    colors = ["tab:red" if i in models.selected else "tab:gray" for i in range(6)]
    ax.bar(WRENCH_CHANNELS, models.mi_scores, color=colors)
    ax.set_ylabel("Σ_j I(channel; ω_j) (nats)")
    ax.set_title("what to imitate: mutual information (selected in red)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_success(metrics: dict, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sr = metrics["success_rate"]
    labels = [k for k in ("trained", "random", "centre") if sr.get(k, {}).get("gmra")
              is not None or sr.get(k, {}).get("gmr") is not None]
    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    xs = np.arange(len(labels))
    val = lambda v: np.nan if v is None else v  # noqa: E731
    bars = [("gmra", "HMM/GMRa"), ("gmr", "GMM/GMR")]
    if any(sr[k].get("teacher") is not None for k in labels):
        bars.append(("teacher", "teacher (sees the ball)"))
    w = 0.8 / len(bars)
    for i, (d, name) in enumerate(bars):
        ax.bar(xs + (i - (len(bars) - 1) / 2) * w, [val(sr[k].get(d)) for k in labels],
               w, label=name)
    ax.set_xticks(xs, labels)
    ax.set_ylim(0, 1.25)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("success rate")
    ax.legend(loc="upper center", ncol=len(bars), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: The key that names a start in each condition's trial rows (pairs runs by start).
_PAIR_KEYS = {"trained": "position_id", "random": "random_index", "centre": "centre_index"}


def figure_times(metrics: dict, path: Path, time_limit_s: float):
    """Time to empty per start condition and driver: one dot per run (a failure drawn at
    the time limit), the median as a bar; thin grey lines join the two policies' runs from
    the same start."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = [c for c in ("trained", "random", "centre") if metrics.get(f"trials_{c}")]
    if not conds:
        return
    drivers = [("gmra", "HMM/GMRa"), ("gmr", "GMM/GMR"), ("teacher", "teacher (sees the ball)")]
    present = {r["driver"] for c in conds for r in metrics[f"trials_{c}"]}
    drivers = [d for d in drivers if d[0] in present]
    fig, axes = plt.subplots(1, len(conds), figsize=(3.2 * len(conds), 3.4), squeeze=False)
    for ax, c in zip(axes[0], conds, strict=True):
        rows = metrics[f"trials_{c}"]
        by = {}
        for r in rows:
            by.setdefault(r[_PAIR_KEYS[c]], {})[r["driver"]] = _censored_time(r, time_limit_s)
        # one horizontal offset per start, shared by its dots and its pairing line
        offs = dict(zip(by, np.linspace(-0.15, 0.15, len(by)) if len(by) > 1 else [0.0],
                        strict=True))
        for i, (d, name) in enumerate(drivers):
            ks = [k for k, v in by.items() if d in v]
            t = np.array([by[k][d] for k in ks])
            ax.scatter([i + offs[k] for k in ks], t, s=9, alpha=0.7, label=name)
            if t.size:
                ax.hlines(np.median(t), i - 0.3, i + 0.3, color="k", lw=1.5)
        for k, v in by.items():
            if "gmra" in v and "gmr" in v:
                ax.plot([offs[k], 1 + offs[k]], [v["gmra"], v["gmr"]], color="0.7", lw=0.5,
                        zorder=0)
        ax.set_xticks(range(len(drivers)), [n.split(" ")[0] for _, n in drivers])
        ax.set_title(f"{c} ({len(by)} start{'' if len(by) == 1 else 's'})", fontsize=9)
        ax.set_ylim(bottom=0)
    axes[0][0].set_ylabel("time to empty (s)")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -------------------------------------------------------------------- run / evaluate
def _model_metrics(models: ContainerModels) -> dict:
    from lfd_drake.learning.container import WRENCH_CHANNELS

    return {
        "n_demonstrations": len(models.demos),
        "n_demonstrations_recorded": getattr(models, "n_demos_recorded", len(models.demos)),
        "selected_features": [WRENCH_CHANNELS[i] for i in models.selected],
        "mi_scores": {c: float(s) for c, s in zip(WRENCH_CHANNELS, models.mi_scores,
                                                    strict=True)},
        "hmm": {"n_states": models.gmra.n_states, "startprob": models.gmra.startprob,
                "transmat": models.gmra.transmat},
        "hmm_subset": {"n_states": models.gmra_subset.n_states,
                       "transmat": models.gmra_subset.transmat},
    }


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
    figure_traces(models, config, out_dir / "fig4_traces.png", robot=run)
    figure_hmm(models, models.gmra, models.demos, out_dir / "fig5_hmm_all.png",
               f"{models.gmra.n_states}-state ergodic HMM, all positions")
    files = save_models(models, out_dir)
    metrics = _model_metrics(models)
    metrics.update({"episode": {"start_position": 3, "success": run.success,
                                "time_to_empty_s": run.time_to_empty_s,
                                "spilled": run.extra["spilled"],
                                "real_time_factor": run.extra["real_time_factor"]},
                    "figures": ["fig4_traces.png", "fig5_hmm_all.png"],
                    "model_files": files})
    return metrics


def save_models(models: ContainerModels, out_dir: Path) -> list[str]:
    """Writes the fitted policies (``.npz`` + JSON header) and the feature selection."""
    import json

    from lfd_drake.learning.container import WRENCH_CHANNELS

    out_dir = Path(out_dir)
    models.gmra.save(out_dir / "gmra.npz")
    models.gmra_subset.save(out_dir / "gmra_subset.npz")
    (out_dir / "features.json").write_text(json.dumps({
        "channels": list(WRENCH_CHANNELS),
        "selected": [int(i) for i in models.selected],
        "mi_scores": [float(s) for s in models.mi_scores]}, indent=1) + "\n")
    return ["gmra.npz", "gmra_subset.npz", "features.json"]


def _rate(rows, driver):
    sel = [r for r in rows if r["driver"] == driver]
    return float(np.mean([r["success"] for r in sel])) if sel else None


def _mean_time(rows, driver):
    t = [r["time_to_empty_s"] for r in rows if r["driver"] == driver and r["success"]]
    return float(np.mean(t)) if t else None


def _censored_time(row, time_limit_s: float) -> float:
    """Time to empty, a failure counting as the time limit (a lower bound on its time)."""
    return float(row["time_to_empty_s"]) if row["success"] else float(time_limit_s)


def time_quantiles(rows, driver, time_limit_s: float) -> dict | None:
    """Median and 90th percentile of the time to empty over all runs of ``driver``.

    Failures count as ``time_limit_s`` (censored), so a slow tail is not hidden by
    dropping the runs that never emptied the box.
    """
    t = [_censored_time(r, time_limit_s) for r in rows if r["driver"] == driver]
    if not t:
        return None
    return {"median": float(np.median(t)), "p90": float(np.percentile(t, 90)),
            "n": len(t)}


#: Paired times closer than this (s) are ties (exit times are interpolated between 20 ms
#: checks, so a real difference below 1 ms is not resolved).
TIE_S = 1e-3


def paired_differences(rows, key: str, time_limit_s: float, a: str = "gmra",
                       b: str = "gmr") -> dict:
    """``{start: (t_a - t_b, success_a, success_b)}`` over the starts (rows sharing
    ``row[key]``) that both drivers ran; a failure's time counts as ``time_limit_s``."""
    by = {}
    for r in rows:
        by.setdefault(r[key], {})[r["driver"]] = r
    return {k: (_censored_time(v[a], time_limit_s) - _censored_time(v[b], time_limit_s),
                bool(v[a]["success"]), bool(v[b]["success"]))
            for k, v in by.items() if a in v and b in v}


def difference_tests(d, a: str = "gmra", b: str = "gmr") -> dict:
    """Two-sided tests that paired differences ``d = t_a - t_b`` are centred on zero.

    Over the untied differences (``|d| > TIE_S``): the Wilcoxon signed-rank test
    (``wilcoxon_p``, scipy), the exact sign test on the faster counts (``sign_test_p``) and
    the Hodges-Lehmann estimate that goes with the Wilcoxon test (``hodges_lehmann_s``, the
    median of the Walsh averages (d_i + d_j) / 2, i <= j; negative: ``a`` faster). Ties are
    counted, not tested; with no untied difference both p-values are 1.0 and the estimate
    0.0. ``median_diff_s`` / ``mean_diff_s`` are over all differences, ties included.
    """
    from scipy.stats import binomtest, wilcoxon

    d = np.asarray(d, dtype=float)
    untied = d[np.abs(d) > TIE_S]
    faster = int(np.sum(untied < 0))
    if untied.size:
        i, j = np.triu_indices(untied.size)
        hl = float(np.median(0.5 * (untied[i] + untied[j])))
        w_p = float(wilcoxon(untied).pvalue)
        s_p = float(binomtest(faster, untied.size).pvalue)
    else:
        hl, w_p, s_p = 0.0, 1.0, 1.0
    return {"n_pairs": int(d.size), f"{a}_faster": faster,
            f"{b}_faster": int(untied.size - faster), "ties": int(d.size - untied.size),
            "median_diff_s": float(np.median(d)), "mean_diff_s": float(np.mean(d)),
            "hodges_lehmann_s": hl, "wilcoxon_p": w_p, "sign_test_p": s_p}


def paired_comparison(rows, key: str, time_limit_s: float, a: str = "gmra",
                      b: str = "gmr") -> dict | None:
    """Driver ``a`` vs driver ``b`` (default GMRa vs GMR) from the same starts (rows sharing
    ``row[key]``), failures censored at the time limit.

    The time fields are :func:`difference_tests` of ``t_a - t_b`` (starts where each was
    faster, ties within :data:`TIE_S`, median / mean / Hodges-Lehmann difference, Wilcoxon
    and sign tests). Success is compared on the same pairs: ``{a}_only_success`` /
    ``{b}_only_success`` count the starts only one of them emptied, and ``mcnemar_p`` is
    the exact McNemar test on those discordant pairs (1.0 when there are none). ``None``
    when no start was run by both.
    """
    from scipy.stats import binomtest

    pd = paired_differences(rows, key, time_limit_s, a, b)
    if not pd:
        return None
    out = difference_tests([v[0] for v in pd.values()], a, b)
    only_a = sum(1 for _, sa, sb in pd.values() if sa and not sb)
    only_b = sum(1 for _, sa, sb in pd.values() if sb and not sa)
    out.update({f"{a}_only_success": only_a, f"{b}_only_success": only_b,
                "mcnemar_p": float(binomtest(only_a, only_a + only_b).pvalue)
                if only_a + only_b else 1.0})
    return out


#: Significance level of the paired comparisons in :func:`target_verdict`.
TARGET_ALPHA = 0.05
#: Success rate the target asks of GMRa from random positions.
TARGET_SUCCESS = 0.9


def target_verdict(success_random: dict, paired_random: dict | None) -> dict:
    """The issue's target, checked: GMRa empties the box from >= 90 % of the random
    positions and beats GMR there.

    "Beats" is decided on the paired runs from the same starts, each test two-sided at
    :data:`TARGET_ALPHA`: first on success (exact McNemar test on the starts only one
    policy emptied; the one with more wins), else on the time to empty (Wilcoxon
    signed-rank test, failures counted at the time limit; the sign of the Hodges-Lehmann
    estimate says who is faster); otherwise the two tie. A lead that the tests cannot tell
    from noise -- one start more emptied, or a few milliseconds -- is a tie.
    """
    g, b = success_random.get("gmra"), success_random.get("gmr")
    if g is None or b is None or paired_random is None:
        return {"met": False, "comparison": "not run", "gmra_success_ok": False}
    p = paired_random
    if p["mcnemar_p"] < TARGET_ALPHA:
        comp = "gmra" if p["gmra_only_success"] > p["gmr_only_success"] else "gmr"
        basis = "success (paired)"
    elif p["wilcoxon_p"] < TARGET_ALPHA:
        comp = "gmra" if p["hodges_lehmann_s"] < 0 else "gmr"
        basis = "paired time to empty"
    else:
        comp, basis = "tie", "paired success and time to empty"
    ok = bool(g >= TARGET_SUCCESS)
    return {"met": bool(ok and comp == "gmra"), "gmra_success_ok": ok, "comparison": comp,
            "decided_on": basis, "alpha": TARGET_ALPHA}


#: The pairs :func:`pool_reports` compares: (first driver, second driver).
POOL_PAIRS = (("gmra", "gmr"), ("gmra", "teacher"), ("gmr", "teacher"))


def pool_reports(paths) -> dict:
    """Pools the paired comparisons over several evaluations (e.g. one per ``--seed``).

    Each path is an evaluation directory or its ``report.json`` (each report once). Every
    comparison is recomputed from the reports' trial rows, so reports written before a
    field was added pool too. For each condition and each pair of :data:`POOL_PAIRS`:

    * ``per_report``: :func:`paired_comparison` within each report;
    * ``pooled``: all reports' pairs together, paired by (report, start) -- a start is
      never paired across reports. The tests then treat every pair as independent;
    * ``per_start``: the evaluations share their start positions (the seed changes the
      demonstrations, the models and the noise, not the starts), so the pairs from one
      start are not independent draws. Here each start's difference is averaged over the
      reports first and :func:`difference_tests` runs on those means (one per start).

    Each report's ``target`` is :func:`target_verdict` recomputed from its rows (not the
    stored one, which older reports lack or decided under an earlier rule).

    Returns ``{"reports": [{path, seed, target, n_teacher_runs}], "per_report": {pair:
    {condition: [comparison per report]}}, "pooled": {pair: {condition: comparison}},
    "per_start": {pair: {condition: tests}}, "success_rate": {condition: {driver: pooled
    rate}}}`` with pair keys like ``"gmra-gmr"``; a comparison is ``None`` where no report
    has both drivers (e.g. no teacher runs), and ``n_reports`` in it says how many did.

    Raises:
        FileNotFoundError: a path has no ``report.json``.
        ValueError: a report is not a ``container_emptying`` evaluation, is given twice,
            or has another time limit than the first.
    """
    import json

    reports, seen, lim = [], set(), None
    for path in paths:
        f = Path(path)
        f = f / "report.json" if f.is_dir() else f
        if not f.is_file():
            raise FileNotFoundError(f"no evaluation report at {f}")
        if f.resolve() in seen:
            raise ValueError(f"{f} is given twice")
        seen.add(f.resolve())
        rep = json.loads(f.read_text())
        m = rep.get("metrics", {})
        if rep.get("scenario") != NAME or "trials_random" not in m:
            raise ValueError(f"{f} is not a {NAME} evaluation report")
        lim = float(m["time_limit_s"]) if lim is None else lim
        if float(m["time_limit_s"]) != lim:
            raise ValueError(f"{f}: time limit {m['time_limit_s']} s differs from {lim} s")
        reports.append((f, rep, m))
    out = {"reports": [], "per_report": {}, "pooled": {}, "per_start": {},
           "success_rate": {}}
    for f, rep, m in reports:
        rr = m["trials_random"]
        out["reports"].append({
            "path": str(f), "seed": rep.get("seed"),
            "target": target_verdict({d: _rate(rr, d) for d in ("gmra", "gmr")},
                                     paired_comparison(rr, _PAIR_KEYS["random"], lim)),
            "n_teacher_runs": sum(r["driver"] == "teacher" for c in _PAIR_KEYS
                                  for r in m.get(f"trials_{c}", []))})
    for a, b in POOL_PAIRS:
        name = f"{a}-{b}"
        per, pooled, per_start = {}, {}, {}
        for c, key in _PAIR_KEYS.items():
            runs = [m.get(f"trials_{c}", []) for _, _, m in reports]
            per[c] = [paired_comparison(r, key, lim, a, b) for r in runs]
            tagged = [{**r, "_pair": (n, r[key])} for n, rs in enumerate(runs) for r in rs]
            pooled[c] = paired_comparison(tagged, "_pair", lim, a, b)
            by_start = {}
            for rs in runs:
                for k, (d, _, _) in paired_differences(rs, key, lim, a, b).items():
                    by_start.setdefault(k, []).append(d)
            per_start[c] = (None if not by_start else
                            {**difference_tests([np.mean(v) for v in by_start.values()], a, b),
                             "n_starts": len(by_start)})
            n_rep = sum(p is not None for p in per[c])
            for res in (pooled[c], per_start[c]):
                if res is not None:
                    res["n_reports"] = n_rep
        out["per_report"][name], out["pooled"][name] = per, pooled
        out["per_start"][name] = per_start
    for c in _PAIR_KEYS:
        rows = [r for _, _, m in reports for r in m.get(f"trials_{c}", [])]
        out["success_rate"][c] = {d: _rate(rows, d) for d in ("gmra", "gmr", "teacher")}
    return out


def evaluate(config: Config, models: ContainerModels, ctx):
    """LOO synthesis, closed loop from trained and random positions, figures, tables."""
    from lfd_drake.eval.report import Report

    out = Path(ctx.out_dir)
    loo = leave_one_out(config, models)
    n_random = int(ctx.n_trials or DEFAULT_TRIALS)
    trained = ctx.run(trained_trial, config, len(config.trained_closed_loop),
                      models=models, desc="closed loop (trained)", seed_offset=1)
    rand = ctx.run(random_trial, config, n_random, models=models,
                   desc="closed loop (random)", seed_offset=2)
    centre = ctx.run(centre_trial, config, config.n_centre, models=models,
                     desc="closed loop (centre)", seed_offset=3) if config.n_centre else []
    tr = [r for o in trained if o.ok for r in o.metrics["runs"]]
    rr = [r for o in rand if o.ok for r in o.metrics["runs"]]
    cr = [r for o in centre if o.ok for r in o.metrics["runs"]]
    conds = {c: (rows, _PAIR_KEYS[c])
             for c, rows in (("trained", tr), ("random", rr), ("centre", cr))}
    lim = config.time_limit_s
    drivers = ("gmra", "gmr") + (("teacher",) if config.teacher_reference else ())
    steps = policy_step_us(models)
    pair = multivalued_analysis(models)
    metrics = _model_metrics(models)
    metrics.update({
        "loo_mse": {"gmra": loo["mse_gmra"], "gmr": loo["mse_gmr"]},
        "loo_smoothness_rad_s2": {"teacher": loo["smooth_teacher"], "gmra": loo["smooth_gmra"],
                                  "gmr": loo["smooth_gmr"]},
        "loo_per_position": loo["per_position"],
        "success_rate": {c: {d: _rate(rows, d) for d in drivers}
                         for c, (rows, _) in conds.items()},
        "mean_time_to_empty_s": {"gmra": _mean_time(tr + rr, "gmra"),
                                 "gmr": _mean_time(tr + rr, "gmr")},
        "mean_time_to_empty_s_by_condition": {
            c: {d: _mean_time(rows, d) for d in drivers}
            for c, (rows, _) in conds.items()},
        "time_to_empty_s_quantiles": {
            c: {d: time_quantiles(rows, d, lim) for d in drivers}
            for c, (rows, _) in conds.items()},
        "paired_time_to_empty": {c: paired_comparison(rows, key, lim)
                                 for c, (rows, key) in conds.items()},
        "paired_vs_teacher": {c: {p: paired_comparison(rows, key, lim, p, "teacher")
                                  for p in ("gmra", "gmr")}
                              for c, (rows, key) in conds.items()}
        if config.teacher_reference else None,
        "centre_disc": {"radius_m": centre_radius(config), "k_sigma": CENTRE_K_SIGMA,
                        "noise_torque_n_m": config.noise_torque, "ball_mass_kg": BALL_MASS,
                        "n_starts": config.n_centre},
        "spill_rate": {d: float(np.mean([r["spilled"] for r in tr + rr if r["driver"] == d]))
                       if tr + rr else None for d in ("gmra", "gmr")},
        "policy_step_us": steps["gmra"],
        "gmr_step_us": steps["gmr"],
        "closed_loop_real_time_factor": float(np.mean(
            [r["real_time_factor"] for r in tr + rr if r["driver"] != "teacher"]))
        if tr + rr else None,
        "n_random_positions": n_random,
        "time_limit_s": config.time_limit_s,
        "multivalued": pair,
        "trials_trained": tr,
        "trials_random": rr,
        "trials_centre": cr,
    })
    metrics["target"] = target_verdict(metrics["success_rate"]["random"],
                                       metrics["paired_time_to_empty"]["random"])
    figs = []
    figure_mi(models, out / "mi_scores.png")
    figs.append("mi_scores.png")
    figure_hmm(models, models.gmra, models.demos, out / "fig5_hmm_all.png",
               f"{models.gmra.n_states}-state ergodic HMM, all positions")
    sub = [d for d in models.demos if d.position_id in config.subset_positions]
    figure_hmm(models, models.gmra_subset, sub or models.demos, out / "fig3_hmm_subset.png",
               f"{models.gmra_subset.n_states}-state ergodic HMM, positions "
               f"{list(config.subset_positions)}")
    figs += ["fig5_hmm_all.png", "fig3_hmm_subset.png"]
    metrics["multivalued"].update(figure_multivalued(models, config,
                                                     out / "multivalued_alpha.png", pair))
    figs.append("multivalued_alpha.png")
    figure_traces(models, config, out / "fig4_traces.png")
    figs.append("fig4_traces.png")
    figure_success(metrics, out / "success_rates.png")
    figs.append("success_rates.png")
    figure_times(metrics, out / "time_to_empty.png", lim)
    figs.append("time_to_empty.png")
    metrics["model_files"] = save_models(models, out)
    return Report(metrics=metrics, markdown=_markdown(config, metrics), figures=figs,
                  outcomes=trained + rand + centre)


def _fmt(v, spec=".3f"):
    return "—" if v is None else format(v, spec)


def _markdown(config: Config, m: dict) -> str:
    sr = m["success_rate"]
    mi = ", ".join(f"{k} {v:.3f}" for k, v in m["mi_scores"].items())
    per = "\n".join(f"| {r['position_id']} | {r['mse_gmra']:.4f} | {r['mse_gmr']:.4f} |"
                    for r in m["loo_per_position"])
    mv = m["multivalued"]
    sm = m["loo_smoothness_rad_s2"]
    tte = m["mean_time_to_empty_s"]
    spill = m["spill_rate"]
    pct = lambda v: _fmt(v, ".0%")  # noqa: E731
    rows = [
        f"| trained positions {list(config.trained_closed_loop)} | "
        f"{pct(sr['trained']['gmra'])} | {pct(sr['trained']['gmr'])} | {PAPER['trained']} |",
        f"| random positions | {pct(sr['random']['gmra'])} | {pct(sr['random']['gmr'])} | "
        f"{PAPER['random']} |",
        f"| mean time to empty (s) | {_fmt(tte['gmra'], '.2f')} | {_fmt(tte['gmr'], '.2f')} | "
        "not given |",
        f"| spilled over a wall | {pct(spill['gmra'])} | {pct(spill['gmr'])} | — |",
    ]
    cd = m["centre_disc"]
    if sr.get("centre", {}).get("gmra") is not None:
        rows.insert(2, f"| centre disc (r ≤ {1e3 * cd['radius_m']:.1f} mm, "
                       f"{cd['n_starts']} starts) | {pct(sr['centre']['gmra'])} | "
                       f"{pct(sr['centre']['gmr'])} | T ≈ 0 is ambiguous (footnote 3) |")
    closed = "\n".join(rows)
    by = m["mean_time_to_empty_s_by_condition"]
    qs = m["time_to_empty_s_quantiles"]
    pr = m["paired_time_to_empty"]
    q = lambda v, k: _fmt(None if v is None else v[k], ".2f")  # noqa: E731
    trows = []
    for c in ("trained", "random", "centre"):
        p_ = pr.get(c)
        if qs[c]["gmra"] is None and qs[c]["gmr"] is None:
            continue
        pair_s = ("— | — | —" if p_ is None else
                  f"{p_['gmra_faster']} / {p_['gmr_faster']} / {p_['ties']} | "
                  f"{p_['median_diff_s']:+.3f} | {p_['wilcoxon_p']:.3g}")
        trows.append(
            f"| {c} | {_fmt(by[c]['gmra'], '.2f')} / {_fmt(by[c]['gmr'], '.2f')} | "
            f"{q(qs[c]['gmra'], 'median')} / {q(qs[c]['gmr'], 'median')} | "
            f"{q(qs[c]['gmra'], 'p90')} / {q(qs[c]['gmr'], 'p90')} | {pair_s} |")
    times = "\n".join(trows)
    rtf = _fmt(m["closed_loop_real_time_factor"], ".2f")
    pt = m.get("paired_vs_teacher") or {}
    tt_rows = []
    for c in ("trained", "random", "centre"):
        cmp_ = pt.get(c) or {}
        if not cmp_ or cmp_.get("gmra") is None:
            continue
        cells = " | ".join(f"{cmp_[p]['median_diff_s']:+.3f} (p {cmp_[p]['wilcoxon_p']:.2g})"
                           for p in ("gmra", "gmr"))
        tt_rows.append(f"| {c} | {pct(sr[c].get('teacher'))} | "
                       f"{_fmt(by[c].get('teacher'), '.2f')} | {cells} |")
    teacher = ("" if not tt_rows else
               "The teacher (nominal parameters; it sees the ball) from the same starts, the "
               "ceiling for a policy that feels only the wrench; median paired difference of "
               "each policy's time minus the teacher's, Wilcoxon p:\n\n"
               "| start | teacher success | teacher mean (s) | GMRa − teacher (s) | "
               "GMR − teacher (s) |\n|---|---|---|---|---|\n" + "\n".join(tt_rows) + "\n")
    tv = m.get("target", {})
    target = (("met" if tv.get("met") else "not met")
              + f" (comparison: {tv.get('comparison', '—')}"
              + (f", decided on {tv['decided_on']}" if "decided_on" in tv else "") + ")")
    return f"""## What to imitate

MI scores (nats, Σ over the six joint velocities): {mi}.
Selected: **{', '.join(m['selected_features'])}** (paper: {PAPER['selected_features']}).

## HMM

{m['hmm']['n_states']}-state ergodic HMM on all {m['n_demonstrations']} demonstrations
(paper: {PAPER['n_states']}); {m['hmm_subset']['n_states']} states on positions
{list(config.subset_positions)}. Most overlapping state pair in input space: states
{mv['states']} (Bhattacharyya coefficient {mv['input_overlap_bc']:.2f}, output means
{mv['output_mean_distance_rad_s']:.3f} rad/s apart); mean weight entropy along a
demonstration: α {mv.get('mean_entropy_alpha', float('nan')):.3f} vs GMR
{mv.get('mean_entropy_gmr', float('nan')):.3f} nats. Joint-velocity variance left
unexplained by the torques alone (nearest neighbours from other demonstrations):
{mv['unexplained_output_variance']['torques']:.3f}; by the torques and the teacher's phase:
{mv['unexplained_output_variance']['torques_and_phase']:.3f} (near 0: single-valued, GMR
suffices; the difference is what temporal context can add).

## Leave-one-out (one demonstration per position held out)

| metric | HMM/GMRa | GMM/GMR | teacher | paper |
|---|---|---|---|---|
| velocity MSE (rad²/s²) | {m['loo_mse']['gmra']:.4f} | {m['loo_mse']['gmr']:.4f} | — | not given |
| RMS acceleration (rad/s², lower = smoother) | {sm['gmra']:.3f} | {sm['gmr']:.3f} | \
{sm['teacher']:.3f} | GMRa smoother than teacher |

| position | MSE GMRa | MSE GMR |
|---|---|---|
{per}

## Closed loop (time limit {config.time_limit_s:.0f} s, {m['n_random_positions']} random positions)

| start | HMM/GMRa | GMM/GMR | paper (HMM/GMRa) |
|---|---|---|---|
{closed}

Time to empty per start condition, GMRa / GMR (mean over successes; median and 90th
percentile over all runs, a failure counting as the {config.time_limit_s:.0f} s limit).
Paired: the same start run by both policies; starts where GMRa / GMR was faster / ties, and
the median of t_GMRa − t_GMR (negative: GMRa faster). The centre disc is where the ball's
torque m g r is within {cd['k_sigma']:.0f} noise standard deviations
({cd['noise_torque_n_m']:.0e} N m) of the "ball gone" reading.

| start | mean (s) | median (s) | p90 (s) | GMRa / GMR faster / ties | median Δt (s) | Wilcoxon p |
|---|---|---|---|---|---|---|
{times}

{teacher}
Target (GMRa ≥ {100 * TARGET_SUCCESS:.0f} % from random positions and beats GMR there; on
the paired runs at p < {TARGET_ALPHA}: success by McNemar, else time by Wilcoxon):
**{target}**.

Policy tick (online forward + eq. (8)): {m['policy_step_us']:.1f} µs; GMR tick
{m['gmr_step_us']:.1f} µs. Closed-loop real-time factor {rtf}.
"""


def _pool_main(argv: list[str]) -> int:
    """``python scenarios/container_emptying.py pool DIR [DIR ...]``: pooled paired tables."""
    if not argv:
        print("usage: container_emptying.py pool EVAL_DIR [EVAL_DIR ...]", file=sys.stderr)
        return 2
    try:
        res = pool_reports(argv)
    except (FileNotFoundError, ValueError) as exc:
        print(str(exc), file=sys.stderr)
        return 2
    print("| pair | condition | over | first / second faster / ties | median Δt (s) | "
          "Hodges-Lehmann (s) | Wilcoxon p | sign p | verdict |")
    print("|---|---|---|---|---|---|---|---|---|")
    for a, b in POOL_PAIRS:
        name = f"{a}-{b}"
        for c in _PAIR_KEYS:
            lines = [(f"seed {r['seed']}", p, r["target"]["comparison"]
                      if (a, b, c) == ("gmra", "gmr", "random") else "")
                     for r, p in zip(res["reports"], res["per_report"][name][c], strict=True)]
            pooled, per_start = res["pooled"][name][c], res["per_start"][name][c]
            lines.append(("all pairs", pooled, ""))
            lines.append((f"per start ({(per_start or {}).get('n_starts', 0)})", per_start, ""))
            for over, p, verdict in lines:
                if p is None:
                    continue
                print(f"| {a} − {b} | {c} | {over} | {p[f'{a}_faster']} / {p[f'{b}_faster']} "
                      f"/ {p['ties']} | {p['median_diff_s']:+.3f} | "
                      f"{p['hodges_lehmann_s']:+.3f} | {p['wilcoxon_p']:.2g} | "
                      f"{p['sign_test_p']:.2g} | {verdict} |")
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["pool"]:
        sys.exit(_pool_main(sys.argv[2:]))
    from lfd_drake.cli import scenario_main

    sys.exit(scenario_main(sys.modules[__name__]))
