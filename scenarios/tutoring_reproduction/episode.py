"""One reproduction episode: the diagram, the grasp constraints, the loop, the logs."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from lfd_drake.learning.primitives.sequence import EVENTS, STATES

from .analysis import stack_verdict

__all__ = ["Handles", "Run", "build_diagram", "simulate"]


@dataclass
class Handles:
    """Named parts of :func:`build_diagram`'s Diagram."""

    station: object
    plant: object
    sequence: object
    planner: object
    executor: object
    commands: object
    poses: object
    logs: dict


@dataclass
class Run:
    """What one episode measured."""

    success: bool
    stacked: bool
    dropped: bool
    collision: bool
    collision_bodies: list
    predicted_infeasible: bool
    reasons: list
    asked: bool
    tried_anyway: bool
    refrained: bool
    aborted: bool
    final_state: str
    transitions: list
    optimiser_ms: float
    error_xy_m: float | None
    error_yaw_deg: float | None
    sim_time_s: float
    real_time_factor: float
    mode: str
    plan: object = None
    carried_log: np.ndarray | None = None
    target_log: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


def build_diagram(config, models, *, placement: dict, mode: str = "one_handed",
                  primitive="primitive", weighting: str = "variance",
                  decision: int = 2, ranking=(0, 1), recording=None):
    """Station + tutor commands + sequence layer + attractor planner + executor.

    ``primitive`` is a fitted MovementPrimitive or the name of an attribute of ``models``
    holding one; ``decision`` the tutor's answer when asked (2 try anyway, 1 refrain);
    ``ranking`` the blocks (0 red, 1 green) by saliency, most salient first, as the
    robot's attention left them after the tutor's highlights (:mod:`.highlight`)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from lfd_drake.learning.primitives.attractor import AttractorOptimizer
    from lfd_drake.systems.controllers.attractor_planner import AttractorPlanner, IKFeasibility
    from lfd_drake.systems.controllers.sequence_layer import SequenceLayerSystem
    from lfd_drake.systems.controllers.task_space_executor import TaskSpaceExecutor
    from lfd_drake.systems.stations.tutoring_reproduction import (
        BlockPoses,
        MakeReproductionStation,
        TutorCommands,
        home_positions,
    )

    if mode not in ("one_handed", "bimanual"):
        raise ValueError(f"mode must be 'one_handed' or 'bimanual', got {mode!r}")
    builder = DiagramBuilder()
    st_diagram, st = MakeReproductionStation(
        placement["poses"], obstacle_xy=placement.get("obstacle"),
        time_step=config.time_step_s, robot_model=config.robot_model, recording=recording)
    station = builder.AddNamedSystem("station", st_diagram)
    plant, h = st.plant, config.control_period_s
    poses = builder.AddNamedSystem("block_poses", BlockPoses(plant, st.bodies))
    commands = builder.AddNamedSystem("tutor_commands", TutorCommands(
        3 if mode == "bimanual" else 1, decision=decision, period=h))
    seq = builder.AddNamedSystem("sequence_layer", SequenceLayerSystem(h))
    opt = AttractorOptimizer(weighting=weighting, **config.optimizer.kwargs())
    feas = IKFeasibility(config.robot_model, st.X_PB)
    planner = builder.AddNamedSystem("attractor_planner", AttractorPlanner(
        plant, st.bodies, st.grasp_frames,
        getattr(models, primitive) if isinstance(primitive, str) else primitive, opt, feas,
        obstacle_xy=placement.get("obstacle"), period=h))
    home = home_positions(plant, st.robot)
    execu = builder.AddNamedSystem("task_space_executor", TaskSpaceExecutor(
        plant, st.robot, st.grasp_frames, st.X_PB, home, period=h))
    rank = builder.AddNamedSystem("ranking", ConstantVectorSource(
        np.asarray(ranking, dtype=float)))
    builder.Connect(station.GetOutputPort("plant_state"), poses.get_input_port(0))
    builder.Connect(station.GetOutputPort("plant_state"), planner.GetInputPort("plant_state"))
    builder.Connect(poses.get_output_port(0), planner.GetInputPort("object_poses"))
    builder.Connect(rank.get_output_port(), planner.GetInputPort("ranking"))
    builder.Connect(seq.GetOutputPort("state"), planner.GetInputPort("state"))
    builder.Connect(seq.GetOutputPort("mode"), planner.GetInputPort("mode"))
    builder.Connect(planner.GetOutputPort("events"), seq.GetInputPort("events"))
    builder.Connect(commands.GetOutputPort("posture"), seq.GetInputPort("posture"))
    builder.Connect(seq.GetOutputPort("gaze_at_tutor"), commands.GetInputPort("gaze_at_tutor"))
    builder.Connect(station.GetOutputPort("baxter_state"), execu.GetInputPort("baxter_state"))
    for port in ("task_targets", "grip_commands", "attached", "head_targets"):
        builder.Connect(planner.GetOutputPort(port), execu.GetInputPort(port))
    builder.Connect(execu.GetOutputPort("baxter_desired_state"),
                    station.GetInputPort("baxter_desired_state"))
    dt = config.log_period_s
    logs = {"state": LogVectorOutput(seq.GetOutputPort("state"), builder, dt),
            "poses": LogVectorOutput(poses.get_output_port(0), builder, dt),
            "targets": LogVectorOutput(planner.GetOutputPort("task_targets"), builder, dt),
            "baxter": LogVectorOutput(station.GetOutputPort("baxter_state"), builder, dt)}
    return builder.Build(), Handles(station=st, plant=plant, sequence=seq, planner=planner,
                                    executor=execu, commands=commands, poses=poses,
                                    logs=logs)


def _contact_bodies(station, contact_results) -> set:
    plant = station.plant
    out = set()
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        out.add(tuple(sorted((plant.get_body(info.bodyA_index()).name(),
                              plant.get_body(info.bodyB_index()).name()))))
    return out


def _collisions(pairs: set, robot_bodies: set) -> list:
    """Obstacle touched by anything, or the robot touching the table."""
    bad = []
    for a, b in pairs:
        if "obstacle" in (a, b) or ("tutoring_table" in (a, b) and (a in robot_bodies or
                                                                   b in robot_bodies)):
            bad.append(f"{a}/{b}")
    return bad


def simulate(config, models, *, placement: dict, mode: str = "one_handed",
             primitive="primitive", weighting: str = "variance", decision: int = 2,
             ranking=(0, 1), recording=None) -> Run:
    """Runs the interaction cycle from the tutor's command to the robot back at home."""
    from pydrake.systems.analysis import Simulator

    from lfd_drake.systems.stations.tutoring_reproduction import (
        deactivate_welds,
        grasp_contact,
    )

    diagram, h = build_diagram(config, models, placement=placement, mode=mode,
                               primitive=primitive, weighting=weighting, decision=decision,
                               ranking=ranking, recording=recording)
    st, plant = h.station, h.plant
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(root)
    deactivate_welds(st, pc)
    sim.Initialize()
    if recording is not None:
        recording.start()
    planner_ctx = h.planner.GetMyContextFromRoot(root)
    seq_ctx = h.sequence.GetMyContextFromRoot(root)
    robot_bodies = {plant.get_body(b).name() for b in plant.GetBodyIndices(st.robot)}
    active: dict[str, tuple] = {}
    collisions: set = set()
    transitions, last = [], "idle"
    t, t_done, chunk = 0.0, None, config.check_period_s
    dropped, first_collision = False, None
    start = time.perf_counter()
    while t < config.time_limit_s - 1e-9:
        t = min(t + chunk, config.time_limit_s)
        sim.AdvanceTo(t)
        state = STATES[int(h.sequence.GetOutputPort("state").Eval(seq_ctx)[0])]
        if state != last:
            transitions.append([round(t, 3), state])
            last = state
        rp = h.planner.robot_plan(planner_ctx)
        att = h.planner.GetOutputPort("attached").Eval(planner_ctx)
        grip = h.planner.GetOutputPort("grip_commands").Eval(planner_ctx)
        contacts = st.plant.get_contact_results_output_port().Eval(pc)
        pairs = _contact_bodies(st, contacts)
        bad = _collisions(pairs, robot_bodies)
        if bad and first_collision is None:
            first_collision = [round(t, 3), state]
        collisions.update(bad)
        for i, side in enumerate(("right", "left")):
            obj = rp.carried if side == rp.carry_side else rp.target
            if att[i] > 0 and side not in active and grip[i] < 0.015 and \
                    grasp_contact(st, contacts, side, obj) >= 1:
                cid = st.welds[(side, obj, int(att[i]) - 1)]
                plant.SetConstraintActiveStatus(pc, cid, True)
                active[side] = (cid, obj)
            elif att[i] == 0 and side in active:
                plant.SetConstraintActiveStatus(pc, active.pop(side)[0], False)
        if state in ("executing",) and rp.carry_side and rp.carry_side not in active:
            dropped = True
        done = len(transitions) > 1 and state == "idle"
        if done and t_done is None:
            t_done = t
        if t_done is not None and t >= t_done + config.final_hold_s:
            break
    wall = time.perf_counter() - start
    logs = {k: v.FindLog(root) for k, v in h.logs.items()}
    tt = logs["poses"].sample_times()
    P = logs["poses"].data().T
    carried_i = 0 if rp.carried == "red_block" else 1
    car, tgt = P[:, 4 * carried_i:4 * carried_i + 4], P[:, 4 * (1 - carried_i):
                                                         4 * (1 - carried_i) + 4]
    t_rel = next((tr for tr, s in transitions if s == "releasing"), None)
    stacked, exy, eyaw = stack_verdict(tt, car, tgt, t_rel, config)
    off_table = bool(np.any(P[:, 2::4] < config.table_top_z - 0.05))
    states = [s for _, s in transitions]
    coll = sorted(collisions)
    success = bool(stacked and not dropped and not off_table and not coll)
    return Run(success=success, stacked=bool(stacked), dropped=bool(dropped or off_table),
               collision=bool(coll), collision_bodies=coll,
               predicted_infeasible=bool(rp.predicted_infeasible), reasons=list(rp.reasons),
               asked="asking" in states, tried_anyway=h.sequence.tried_anyway(seq_ctx),
               refrained=h.sequence.refrained(seq_ctx), aborted="aborted" in states,
               final_state=last, transitions=transitions, optimiser_ms=rp.optimiser_s * 1e3,
               error_xy_m=exy, error_yaw_deg=eyaw, sim_time_s=t,
               real_time_factor=t / max(wall, 1e-9), mode=mode, plan=rp,
               carried_log=car, target_log=tgt,
               extra={"t": tt, "events": list(EVENTS), "penetration_m": rp.penetration,
                      "first_collision": first_collision,
                      "targets": logs["targets"].data().T, "baxter": logs["baxter"].data().T})
