"""The movement-primitive layer on the robot: plan, grasp, execute, release, retreat.

:class:`AttractorPlanner` follows the sequence layer's ``state``
(:class:`~lfd_drake.systems.controllers.sequence_layer.SequenceLayerSystem`) and produces
the task-frame targets for :class:`~.task_space_executor.TaskSpaceExecutor`:

* entering ``grasping`` it freezes the object poses (the object memory is frozen while the
  robot cannot see the blocks), binds the roles by the saliency ranking (linked objects:
  carried = most salient, target = second most salient,
  :func:`~lfd_drake.learning.primitives.body_schema.link_objects`), and -- in parallel with
  the grasp, for the *predicted* state with the block(s) in hand -- optimises the attractor
  sequence (:class:`~lfd_drake.learning.primitives.attractor.AttractorOptimizer`) on the
  learned primitive mapped to the target's pose (its start moved to the block's actual
  start, :func:`~lfd_drake.learning.primitives.taskspace.adapt_start`), with the table,
  the target block and the obstacle as analytic boxes, a reach cost
  (:class:`ReachModel`) and an inverse-kinematics check with the joint limits on
  waypoints (:class:`IKFeasibility`): the infeasibility prediction;
* ``grasping``: min-jerk approach above the block(s), descent, gripper closing; a block
  counts as grasped (body schema: the task frame becomes the block) once the gripper has
  been closed 0.3 s with the block centre within 1.5 cm of the grasp frame;
* ``predicting`` emits ``feasible`` or ``infeasible``; ``asking`` holds and looks at the
  tutor;
* ``executing``: one-handed, the carrying arm follows the plan; bimanual, first the other
  arm moves the target block towards the robot's mid-plane (the meeting point the plan
  was made for), lets it go and clears the way, then the carrying arm follows the plan;
  the plan runs on its own clock, which slows down to ``min_rate`` while the carried
  block lags its target by up to ``lag_stop`` (phase stopping); ``converged`` at the
  end, ``timeout`` if it never gets there;
* ``releasing``/``aborted``: grippers open, ``released`` after 0.5 s; ``retreating``: up
  by ``retreat_height`` (clear of the 0.20 m obstacle), over to the home position at that
  height, ``converged``.

Internal events (``grasped``, ``feasible``, ``infeasible``, ``converged``, ``released``,
``block_off_table``, ``timeout``) are outputs for the sequence layer. All mutable state is
in the Context (discrete: timers, attachments, held targets, frozen poses, event flags;
abstract: the plan).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import Solve
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.primitives.attractor import AttractorOptimizer, Box
from lfd_drake.learning.primitives.body_schema import link_objects
from lfd_drake.learning.primitives.sequence import EVENTS, MODES, STATES
from lfd_drake.learning.primitives.taskspace import (
    adapt_start,
    relative_pose,
    rotate_covariance,
    to_world,
    wrap_angle,
)
from lfd_drake.partners.trajectories import min_jerk_scaling
from lfd_drake.systems.controllers.task_space_executor import SIDES, gripper_down

__all__ = ["AttractorPlanner", "IKFeasibility", "PlannerParams", "ReachModel", "RobotPlan"]


@dataclass
class PlannerParams:
    """Timing and geometry of the robot's movements (s, m)."""

    approach_s: float = 1.6
    descend_s: float = 0.8
    pre_grasp_height: float = 0.10
    grip_open: float = 0.020833
    grip_closed: float = 0.010
    grasp_hold_s: float = 0.3
    grasp_tolerance: float = 0.015
    grasp_timeout_s: float = 2.5
    time_scale: float = 2.5
    meeting_s: float = 1.5
    settle_s: float = 0.5
    lag_stop: float = 0.04
    min_rate: float = 0.25
    execution_timeout_s: float = 8.0
    release_s: float = 0.5
    retreat_up_s: float = 0.8
    retreat_height: float = 0.25
    retreat_home_s: float = 1.2
    reach_radius: float = 0.74
    ik_waypoints: int = 10
    obstacle_margin: float = 0.03
    start_blend: float = 1.0
    stack_clearance: float = 0.003
    goal_tolerance: float = 0.01
    table_top_z: float = 0.90
    table_center_xy: tuple = (0.90, 0.0)
    table_half_xy: tuple = (0.40, 0.60)
    block_half: float = 0.025


class ReachModel:
    """Workspace reach of one arm: a hinge cost on the distance from the shoulder (s1) of
    the wrist point (w2, ``wrist_offset`` above the grasp frame of a downward grasp) beyond
    ``radius`` -- the joint-limit avoidance of the optimiser, through the kinematics:
    beyond it the downward grasp needs joints at their limits. Calibrated by inverse
    kinematics with the joint limits: the reachable boundary over the table lies at
    wrist distances 0.75-0.83 m, so the default 0.74 m is on the safe side."""

    def __init__(self, shoulder, radius: float, wrist_offset: float = 0.256):
        self.shoulder = np.asarray(shoulder, dtype=float) - np.array([0.0, 0.0, wrist_offset])
        self.radius = float(radius)

    def excess(self, X) -> np.ndarray:
        return np.linalg.norm(np.asarray(X)[:, :3] - self.shoulder, axis=1) - self.radius

    def __call__(self, X) -> tuple[float, np.ndarray]:
        d = np.asarray(X)[:, :3] - self.shoulder
        n = np.linalg.norm(d, axis=1)
        over = np.maximum(n - self.radius, 0.0)
        g = np.zeros_like(np.asarray(X, dtype=float))
        g[:, :3] = 2.0 * over[:, None] * d / np.maximum(n, 1e-9)[:, None]
        return float(np.sum(over ** 2)), g


class IKFeasibility:
    """Inverse kinematics with the joint limits on a robot-only plant (the prediction)."""

    def __init__(self, robot_model: str, X_PB: dict, tolerance: float = 0.005):
        from lfd_drake.systems.models import add_model
        from lfd_drake.systems.stations.tutoring_reproduction import (
            grasp_frame_name,
            home_positions,
        )

        self.plant = MultibodyPlant(0.0)
        self.robot = add_model(self.plant, robot_model, X_PB=RigidTransform([0, 0, 0.93]))
        self.plant.Finalize()
        self.frames = {s: self.plant.GetFrameByName(grasp_frame_name(self.plant, self.robot, s),
                                                    self.robot) for s in SIDES}
        q0 = np.zeros(self.plant.num_positions())
        for name, q in home_positions(self.plant, self.robot).items():
            q0[self.plant.GetJointByName(name, self.robot).position_start()] = q
        self.q0 = q0
        self.X_PB = X_PB
        self.tolerance = float(tolerance)

    def reachable(self, side: str, pose4, k: int | None) -> bool:
        """Can the grasp frame reach the block pose ``pose4`` held at quarter turn ``k``
        (``None``: the bare grasp frame pointing down at ``pose4``)?"""
        if k is None:
            X = RigidTransform(gripper_down(pose4))
        else:
            X_WB = RigidTransform(RotationMatrix.MakeZRotation(float(pose4[3])), pose4[:3])
            X = X_WB @ self.X_PB[k].inverse()
        ik = InverseKinematics(self.plant, with_joint_limits=True)
        p = X.translation()
        tol = self.tolerance
        ik.AddPositionConstraint(self.frames[side], [0, 0, 0], self.plant.world_frame(),
                                 p - tol, p + tol)
        ik.AddOrientationConstraint(self.frames[side], RotationMatrix(),
                                    self.plant.world_frame(), X.rotation(), 0.05)
        prog = ik.prog()
        prog.SetInitialGuess(ik.q(), self.q0)
        prog.AddQuadraticErrorCost(0.01 * np.eye(len(self.q0)), self.q0, ik.q())
        return bool(Solve(prog).is_success())


@dataclass
class RobotPlan:
    """What the planner decided at the command (kept in abstract state)."""

    mode: str = "none"
    carried: str = ""
    target: str = ""
    carry_side: str = ""
    hold_side: str = ""
    k: dict = field(default_factory=dict)
    start: dict = field(default_factory=dict)
    meeting: np.ndarray | None = None
    trajectory: np.ndarray | None = None
    times: np.ndarray | None = None
    predicted_infeasible: bool = False
    reasons: list = field(default_factory=list)
    optimiser_s: float = 0.0
    penetration: float = 0.0
    terms: dict = field(default_factory=dict)

    def __deepcopy__(self, memo):
        # A plan is never mutated once made (the planner replaces it), so Contexts may
        # share it: Drake copies abstract state at every unrestricted update.
        return self


def natural_yaw(shoulder, p) -> float:
    """Comfortable yaw of a downward grasp at ``p``: the azimuth from the shoulder plus pi
    (the grasp frame's x axis points back to the robot, as at the home posture; measured
    by inverse kinematics from home over the table, within ~0.15 rad)."""
    return float(wrap_angle(np.arctan2(p[1] - shoulder[1], p[0] - shoulder[0]) + np.pi))


def quarter_turn(block_yaw, preferred) -> int:
    """``k`` whose gripper yaws ``block_yaw + k pi/2`` are nearest ``preferred`` (summed
    absolute differences; scalars or equal-length sequences, e.g. start and end)."""
    b, p = np.atleast_1d(np.asarray(block_yaw, float)), np.atleast_1d(np.asarray(preferred,
                                                                                 float))
    errs = [float(np.sum(np.abs(wrap_angle(b + k * np.pi / 2 - p)))) for k in range(4)]
    return int(np.argmin(errs))


def _mj(a, b, tau, T):
    g, _ = min_jerk_scaling(np.clip(tau / T, 0.0, 1.0))
    a, b = np.asarray(a, float), np.asarray(b, float)
    out = a + (b - a) * float(g)
    out[3] = a[3] + wrap_angle(b[3] - a[3]) * float(g)
    return out


# discrete state layout
_PREV, _TENTER, _ATT, _GRIPT, _EVT = 0, 1, 2, 4, 6
_HOLD = _EVT + len(EVENTS)       # 8 held targets (right, left)
_FROZEN = _HOLD + 8              # 8 frozen block poses (red, green)
_GRIP = _FROZEN + 8              # 2 grip commands
_START = _GRIP + 2               # 8 targets when the current state was entered
_CLOCK = _START + 8              # the plan's own clock (phase stopping)
_NSTATE = _CLOCK + 1


class AttractorPlanner(LeafSystem):
    """Plans and sequences the robot's reproduction (see the module docstring).

    .. pydrake_system::

        name: AttractorPlanner
        input_ports:
        - plant_state
        - object_poses
        - state
        - mode
        - ranking (optional)
        output_ports:
        - task_targets
        - grip_commands
        - attached
        - events
        - head_targets

    Args:
        plant: The station plant (block poses are read from ``plant_state``).
        blocks: Block name -> body.
        grasp_frames: Side -> grasp frame (the home targets are their home poses).
        primitive: A fitted :class:`~lfd_drake.learning.primitives.primitive.MovementPrimitive`
            in the relative task space.
        optimizer: The :class:`AttractorOptimizer` (variance-weighted or uniform).
        feasibility: An :class:`IKFeasibility`.
        obstacle_xy: Footprint centre of the obstacle (for the planner's shapes) or None.
        params: :class:`PlannerParams`.
        period: Update period (s).
    """

    def __init__(self, plant, blocks: dict, grasp_frames: dict, primitive,
                 optimizer: AttractorOptimizer, feasibility: IKFeasibility,
                 obstacle_xy=None, params: PlannerParams | None = None,
                 period: float = 0.01, names=("red_block", "green_block")):
        LeafSystem.__init__(self)
        self._plant, self._blocks, self._names = plant, blocks, tuple(names)
        self._frames = dict(grasp_frames)
        self._prim, self._opt, self._feas = primitive, optimizer, feasibility
        self._p = params or PlannerParams()
        self._h = float(period)
        self._ctx = plant.CreateDefaultContext()
        hctx = plant.CreateDefaultContext()
        self._home = {}
        self._shoulder = {}
        for s in SIDES:
            X = grasp_frames[s].CalcPoseInWorld(hctx)
            self._home[s] = np.array([*X.translation(), 0.0])
            self._home[s][3] = float(np.arctan2(X.rotation().matrix()[1, 0],
                                                X.rotation().matrix()[0, 0]))
            self._shoulder[s] = plant.GetJointByName(f"{s}_s1").frame_on_parent() \
                .CalcPoseInWorld(hctx).translation()
        p = self._p
        self._shapes = [Box((p.table_center_xy[0], p.table_center_xy[1], p.table_top_z - 0.02),
                            (p.table_half_xy[0], p.table_half_xy[1], 0.02), name="table",
                            object_only=True)]
        if obstacle_xy is not None:
            self._shapes.append(Box((float(obstacle_xy[0]), float(obstacle_xy[1]),
                                     p.table_top_z + 0.10), (0.075, 0.075, 0.10),
                                    margin=p.obstacle_margin, name="obstacle"))
        self._x_port = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._obj_port = self.DeclareVectorInputPort("object_poses", 4 * len(self._names))
        self._state_port = self.DeclareVectorInputPort("state", 1)
        self._mode_port = self.DeclareVectorInputPort("mode", 1)
        self._rank_port = self.DeclareVectorInputPort("ranking", 2)
        x0 = np.zeros(_NSTATE)
        x0[_PREV] = -1
        x0[_HOLD:_HOLD + 4], x0[_HOLD + 4:_HOLD + 8] = self._home["right"], self._home["left"]
        x0[_GRIP:_GRIP + 2] = p.grip_open
        self._xd = self.DeclareDiscreteState(x0)
        self._plan = self.DeclareAbstractState(AbstractValue.Make(RobotPlan()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._h, 0.0, self._update)
        deps = {self.xd_ticket(), self.abstract_state_ticket(self._plan),
                self.time_ticket()}
        self.DeclareVectorOutputPort("task_targets", 8, self._calc_targets, deps)
        self.DeclareVectorOutputPort("grip_commands", 2, self._calc_grip, {self.xd_ticket()})
        self.DeclareVectorOutputPort("attached", 2, self._calc_att, {self.xd_ticket()})
        self.DeclareVectorOutputPort("events", len(EVENTS), self._calc_events,
                                     {self.xd_ticket()})
        self.DeclareVectorOutputPort("head_targets", 2, self._calc_head, {self.xd_ticket()})

    # ---------------------------------------------------------------- planning
    def plan(self, poses: dict, mode: str, ranking=(0, 1)) -> RobotPlan:
        """The plan for the predicted grasped state (public: tests and benchmarks)."""
        p = self._p
        roles = link_objects(ranking, self._names)
        carried, target = roles["carried"], roles["target"]
        xc, xt = np.asarray(poses[carried], float), np.asarray(poses[target], float)
        dist = {s: np.linalg.norm(self._shoulder[s][:2] - xc[:2]) for s in SIDES}
        if mode == "bimanual":
            carry = min(SIDES, key=lambda s: dist[s])
            hold = "left" if carry == "right" else "right"
            # the hold arm brings the target towards the mid-plane, keeping 0.15 m from
            # the carried block (documented choice: both arms reach it comfortably)
            meeting = xt.copy()
            meeting[1] = min(0.0, xc[1] - 0.15) if xc[1] > xt[1] else max(0.0, xc[1] + 0.15)
        else:
            mid = 0.5 * (xc[:2] + xt[:2])
            carry = min(SIDES, key=lambda s: np.linalg.norm(self._shoulder[s][:2] - mid))
            hold, meeting = "", xt.copy()
        rp = RobotPlan(mode=mode, carried=carried, target=target, carry_side=carry,
                       hold_side=hold, meeting=meeting)
        rp.start = {carried: xc, target: xt}
        prim = self._prim
        end_yaw = float(meeting[3] + prim.mean_[-1, 3])
        rp.k[carry] = quarter_turn([xc[3], end_yaw], [natural_yaw(self._shoulder[carry], xc),
                                                     natural_yaw(self._shoulder[carry],
                                                                 meeting)])
        if hold:
            rp.k[hold] = quarter_turn([xt[3], meeting[3]],
                                      [natural_yaw(self._shoulder[hold], xt),
                                       natural_yaw(self._shoulder[hold], meeting)])
        mean_rel, cov_rel = adapt_start(prim.mean_, prim.cov_, relative_pose(xc, meeting),
                                        p.start_blend,
                                        end_min_z=2 * p.block_half + p.stack_clearance,
                                        over_target_xy=2 * p.block_half + 0.005)
        mean = to_world(mean_rel, meeting)
        cov = rotate_covariance(cov_rel, float(meeting[3]))
        dt = prim.duration_ * p.time_scale / (prim.n_steps - 1)
        shapes = list(self._shapes) + [Box(tuple(meeting[:3]), (p.block_half,) * 3,
                                           float(meeting[3]), name="target_block",
                                           object_only=True)]
        reach = ReachModel(self._shoulder[carry], p.reach_radius)
        k_c = rp.k[carry]

        def feasible(X):
            idx = np.linspace(0, len(X) - 1, p.ik_waypoints).round().astype(int)
            for i in idx:
                pose = X[i].copy()
                if not self._feas.reachable(carry, pose, k_c):
                    return False, f"{carry} arm: joint limits at waypoint {i}"
            return True, ""

        start = time.perf_counter()
        plan = self._opt.plan(mean, cov, xc, dt, shapes=shapes,
                              kinematics=lambda X: reach(X), feasible=feasible)
        reasons = list(plan.reasons)
        for side, pose, k in ((carry, xc, rp.k[carry]),) + (
                ((hold, xt, rp.k[hold]), (hold, meeting, rp.k[hold])) if hold else ()):
            if not self._feas.reachable(side, pose, k):
                reasons.append(f"{side} arm cannot grasp/hold at {np.round(pose[:2], 3)}")
        if np.max(reach.excess(plan.trajectory)) > 0.03:
            reasons.append("beyond the reach of the arm")
        # the goal itself: the plan may have traded the stack for reach
        goal = mean[-1]
        miss = float(np.linalg.norm(plan.trajectory[-1, :3] - goal[:3]))
        if miss > p.goal_tolerance:
            reasons.append(f"the plan ends {miss * 100:.1f} cm from the goal")
        if not self._feas.reachable(carry, goal, k_c):
            reasons.append(f"{carry} arm cannot reach the goal at {np.round(goal[:3], 3)}")
        rp.trajectory, rp.times = plan.trajectory, plan.times
        rp.predicted_infeasible, rp.reasons = bool(reasons), reasons
        rp.optimiser_s, rp.penetration, rp.terms = time.perf_counter() - start, \
            plan.penetration, dict(plan.terms)
        return rp

    # ------------------------------------------------------------------ update
    def _block_poses(self, context) -> dict:
        self._plant.SetPositionsAndVelocities(self._ctx, self._x_port.Eval(context))
        out = {}
        for n in self._names:
            X = self._plant.EvalBodyPoseInWorld(self._ctx, self._blocks[n])
            R = X.rotation().matrix()
            out[n] = np.array([*X.translation(), np.arctan2(R[1, 0], R[0, 0])])
        return out

    def _update(self, context, state):
        xd = np.array(context.get_discrete_state(self._xd).get_value())
        rp: RobotPlan = context.get_abstract_state(self._plan).get_value()
        t = context.get_time()
        st = STATES[int(round(float(self._state_port.Eval(context)[0])))]
        prev = int(xd[_PREV])
        xd[_EVT:_EVT + len(EVENTS)] = 0.0
        events = []
        if STATES.index(st) != prev:
            xd[_PREV], xd[_TENTER] = STATES.index(st), t
            if st in ("releasing", "aborted"):
                # the task frame returns from the block to the bare grasp frame
                for i in range(2):
                    if xd[_ATT + i] > 0:
                        xd[_HOLD + 4 * i + 3] += (xd[_ATT + i] - 1) * np.pi / 2
                xd[_GRIP:_GRIP + 2] = self._p.grip_open
                xd[_ATT:_ATT + 2] = 0.0
            xd[_START:_START + 8] = xd[_HOLD:_HOLD + 8]
            xd[_CLOCK] = 0.0
            if st == "grasping":
                obj = np.asarray(self._obj_port.Eval(context), dtype=float)
                xd[_FROZEN:_FROZEN + 8] = obj[:8]
                poses = {n: obj[4 * i:4 * i + 4] for i, n in enumerate(self._names)}
                ranking = (0, 1)
                if self._rank_port.HasValue(context):
                    ranking = tuple(int(r) for r in self._rank_port.Eval(context))
                mode = "bimanual" if self._mode_from(context) == "bimanual" else "one_handed"
                rp = self.plan(poses, mode, ranking)
                state.get_mutable_abstract_state(self._plan).set_value(rp)
        tau = t - xd[_TENTER]
        targets = self._targets(st, tau, xd, rp)
        xd[_HOLD:_HOLD + 8] = np.concatenate([targets["right"], targets["left"]])
        p = self._p
        # (the grasp check below may replace a side's target by its block's pose)
        blocks = self._block_poses(context)
        if st in ("grasping", "predicting", "asking", "executing", "releasing") and any(
                b[2] < p.table_top_z - 0.02 for b in blocks.values()):
            events.append("block_off_table")
        if st == "grasping":
            sides = self._used_sides(rp)
            closing = tau > p.approach_s + p.descend_s
            for i, s in enumerate(SIDES):
                if s in sides and closing:
                    xd[_GRIP + i] = p.grip_closed
                    if xd[_GRIPT + i] <= 0:
                        xd[_GRIPT + i] = t
            self._plant.SetPositionsAndVelocities(self._ctx, self._x_port.Eval(context))
            for i, s in enumerate(SIDES):
                if s in sides and xd[_ATT + i] == 0 and xd[_GRIPT + i] > 0 and \
                        t - xd[_GRIPT + i] >= p.grasp_hold_s:
                    obj = rp.carried if s == rp.carry_side else rp.target
                    X = self._grasp_frame(s).CalcPoseInWorld(self._ctx)
                    if np.linalg.norm(X.translation() - blocks[obj][:3]) < p.grasp_tolerance:
                        xd[_ATT + i] = rp.k[s] + 1
                        # body schema: from now on the task frame is the block
                        xd[_HOLD + 4 * i:_HOLD + 4 * i + 4] = rp.start[obj]
            if all(xd[_ATT + SIDES.index(s)] > 0 for s in sides):
                events.append("grasped")
            elif tau > p.approach_s + p.descend_s + p.grasp_timeout_s:
                events.append("timeout")
        else:
            xd[_GRIPT:_GRIPT + 2] = 0.0
        if st == "predicting":
            events.append("infeasible" if rp.predicted_infeasible else "feasible")
        if st == "executing" and rp.hold_side and tau >= p.meeting_s:
            # bimanual: the target block stands at the meeting point; the hold arm lets it
            # go and clears the way before the carried block comes down onto it
            i = SIDES.index(rp.hold_side)
            xd[_ATT + i], xd[_GRIP + i] = 0.0, p.grip_open
        if st == "executing" and rp.trajectory is not None and \
                tau >= self._carry_start_s(rp):
            # phase stopping: the plan's clock slows down, and stops, while the carried
            # block lags its target by more than ``lag_stop`` (it resumes once caught up)
            err = np.linalg.norm(blocks[rp.carried][:3] - self._plan_target(rp, xd[_CLOCK])[:3])
            xd[_CLOCK] += self._h * float(np.clip(1.0 - err / p.lag_stop, p.min_rate, 1.0))
            if xd[_CLOCK] > float(rp.times[-1]) + p.settle_s:
                events.append("converged")
            elif tau > self._execution_s(rp) + p.execution_timeout_s:
                events.append("timeout")
        if st in ("releasing", "aborted") and tau > p.release_s:
            events.append("released")
        if st == "retreating" and tau > p.retreat_up_s + p.retreat_home_s + 0.2:
            events.append("converged")
        for ev in events:
            xd[_EVT + EVENTS.index(ev)] = 1.0
        state.get_mutable_discrete_state(self._xd).SetFromVector(xd)

    def _grasp_frame(self, side):
        return self._frames[side]

    def _mode_from(self, context) -> str:
        if not self._mode_port.HasValue(context):
            return "one_handed"
        return MODES[int(round(float(self._mode_port.Eval(context)[0])))]

    @staticmethod
    def _used_sides(rp: RobotPlan) -> list:
        return [s for s in (rp.carry_side, rp.hold_side) if s]

    def _carry_start_s(self, rp: RobotPlan) -> float:
        """When the carrying arm starts the plan in ``executing`` (bimanual: after the
        hold arm has placed the target, released it and is half-way home)."""
        p = self._p
        if not rp.hold_side:
            return 0.0
        return p.meeting_s + p.release_s + p.retreat_up_s + 0.5 * p.retreat_home_s

    def _execution_s(self, rp: RobotPlan) -> float:
        if rp.times is None:
            return 0.0
        return float(rp.times[-1]) + self._carry_start_s(rp)

    def _plan_target(self, rp: RobotPlan, tau: float) -> np.ndarray:
        tt = rp.times
        X = rp.trajectory
        i = int(np.clip(np.searchsorted(tt, tau), 1, len(tt) - 1))
        a = float(np.clip((tau - tt[i - 1]) / (tt[i] - tt[i - 1]), 0.0, 1.0))
        return X[i - 1] + a * (X[i] - X[i - 1])

    def _targets(self, st: str, tau: float, xd, rp: RobotPlan) -> dict:
        p = self._p
        held = {"right": xd[_HOLD:_HOLD + 4].copy(), "left": xd[_HOLD + 4:_HOLD + 8].copy()}
        begin = {"right": xd[_START:_START + 4].copy(), "left": xd[_START + 4:_START + 8].copy()}
        out = dict(held)
        if st in ("idle", "await_confirm"):
            return {s: self._home[s].copy() for s in SIDES}
        if st == "grasping":
            for s in self._used_sides(rp):
                obj = rp.carried if s == rp.carry_side else rp.target
                b = rp.start[obj]
                grasp = np.array([b[0], b[1], b[2], b[3] + rp.k[s] * np.pi / 2])
                pre = grasp + np.array([0.0, 0.0, p.pre_grasp_height, 0.0])
                if tau <= p.approach_s:
                    g = _mj(begin[s], pre, tau, p.approach_s)
                else:
                    g = _mj(pre, grasp, tau - p.approach_s, p.descend_s)
                att = xd[_ATT + SIDES.index(s)]
                # once attached, the task frame is the block (body schema)
                out[s] = np.array([*b[:3], b[3]]) if att > 0 else g
            return out
        if st == "executing" and rp.trajectory is not None:
            t_b = self._carry_start_s(rp)
            if rp.hold_side:
                hs = rp.hold_side
                if tau < p.meeting_s:
                    a = rp.start[rp.target]
                    out[hs] = _mj(a, rp.meeting, tau, p.meeting_s)
                    g = np.clip(tau / p.meeting_s, 0, 1)
                    out[hs][2] += 4 * 0.03 * g * (1 - g)  # lifted 3 cm on the way
                else:  # released: the bare grasp frame, up and home
                    grasp = rp.meeting + np.array([0.0, 0.0, 0.0, rp.k[hs] * np.pi / 2])
                    up = grasp + np.array([0.0, 0.0, p.retreat_height, 0.0])
                    home = self._home[hs].copy()
                    home[2] = max(home[2], up[2])
                    tr = tau - p.meeting_s - p.release_s
                    out[hs] = (grasp if tr < 0 else _mj(grasp, up, tr, p.retreat_up_s)
                               if tr <= p.retreat_up_s else
                               _mj(up, home, tr - p.retreat_up_s, p.retreat_home_s))
            if tau >= t_b:
                out[rp.carry_side] = self._plan_target(rp, xd[_CLOCK])
            return out
        if st == "retreating":
            out = {}
            for s_ in SIDES:
                up = begin[s_] + np.array([0.0, 0.0, p.retreat_height, 0.0])
                home = self._home[s_].copy()
                home[2] = max(home[2], up[2])  # home at the raised height (over the obstacle)
                out[s_] = (_mj(begin[s_], up, tau, p.retreat_up_s) if tau <= p.retreat_up_s
                           else _mj(up, home, tau - p.retreat_up_s, p.retreat_home_s))
            return out
        return out

    # ----------------------------------------------------------------- outputs
    def _calc_targets(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[_HOLD:_HOLD + 8])

    def _calc_grip(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[_GRIP:_GRIP + 2])

    def _calc_att(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._xd).get_value()[_ATT:_ATT + 2])

    def _calc_events(self, context, output):
        output.SetFromVector(
            context.get_discrete_state(self._xd).get_value()[_EVT:_EVT + len(EVENTS)])

    def _calc_head(self, context, output):
        st = STATES[int(context.get_discrete_state(self._xd).GetAtIndex(_PREV))] \
            if context.get_discrete_state(self._xd).GetAtIndex(_PREV) >= 0 else "idle"
        output.SetFromVector([0.0, 0.0] if st in ("asking", "await_confirm") else [0.0, 0.55])

    def robot_plan(self, context) -> RobotPlan:
        return context.get_abstract_state(self._plan).get_value()
