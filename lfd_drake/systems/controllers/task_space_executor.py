"""Task-space execution on Baxter: differential IK at control rate for both arms.

:class:`TaskSpaceExecutor` turns a desired *task-frame* pose per arm into joint targets
for MultibodyPlant's joint-level PD controllers. The body schema
(:class:`lfd_drake.learning.primitives.body_schema.BodySchema`) decides what the task frame
is: the hand's grasp frame pointing down (``attached`` = 0) or, once a block is held
(``attached`` = k + 1, the block's pose in the grasp frame being the quarter-turn weld
``X_PB[k]``), the block's own frame. Every ``period`` each arm does one step of Drake's
``DoDifferentialInverseKinematics`` (the QP with joint position, velocity limits and a
joint-centring term towards the home posture in the nullspace) on the integrated joint
targets ``q_d`` (kept in the Context), for the spatial velocity
``V = [k_rot * axis-angle error, k_pos * position error]`` (plus the target's own rate
as feed-forward) clamped to the speed limits. When the QP reports no solution (a joint
at its limit blocks the commanded direction), the step is retried without the rotation
about world z.

Inputs carrying NaN/inf (a dropout) hold the previous target and raise ``fault``.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.primitives.body_schema import BodySchema, pose4_to_matrix

__all__ = ["SIDES", "TaskSpaceExecutor", "gripper_down"]

SIDES = ("right", "left")
_DOWN = np.diag([1.0, -1.0, -1.0])  # RotX(pi): the grasp frame's z pointing down


def wrap_rate(dyaw_dt: float, h: float) -> float:
    """A yaw rate from a finite difference, the difference wrapped to (-pi, pi]."""
    d = float(dyaw_dt) * h
    return float((d + np.pi) % (2 * np.pi) - np.pi) / h


def gripper_down(pose4) -> np.ndarray:
    """4x4 pose of a downward grasp frame at ``(x, y, z, yaw)``."""
    return pose4_to_matrix(pose4, _DOWN)


class TaskSpaceExecutor(LeafSystem):
    """Differential-IK tracking of task-frame poses for both arms of Baxter.

    .. pydrake_system::

        name: TaskSpaceExecutor
        input_ports:
        - baxter_state
        - task_targets
        - grip_commands
        - attached
        - head_targets (optional)
        output_ports:
        - baxter_desired_state
        - fault

    ``task_targets`` (8): ``(x, y, z, yaw)`` of the right then the left task frame;
    ``grip_commands`` (2): gripper joint targets (m); ``attached`` (2): 0 or k + 1;
    ``head_targets`` (2): pan, tilt. ``baxter_desired_state``: ``[q_d, v_d]`` over the
    robot's actuators in actuator order.

    Args:
        plant: The finalized station plant (a scratch Context is used for kinematics).
        robot: Baxter's model instance.
        grasp_frames: Side -> grasp frame.
        X_PB: Quarter turn k -> block pose in the grasp frame (RigidTransform).
        home: Joint name -> home angle (the joint-centring target and the initial ``q_d``).
        period: Control period (s).
        k_pos, k_rot: Task-space gains (1/s).
        v_max, w_max: Task-space speed limits (m/s, rad/s).
        centering_gain: Joint-centring gain of the nullspace term (1/s).
    """

    def __init__(self, plant, robot, grasp_frames: dict, X_PB: dict, home: dict,
                 period: float = 0.01, k_pos: float = 8.0, k_rot: float = 4.0,
                 v_max: float = 0.6, w_max: float = 1.5, centering_gain: float = 0.3):
        LeafSystem.__init__(self)
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self._plant, self._robot, self._frames = plant, robot, grasp_frames
        self._X_PB = {k: np.asarray(X.GetAsMatrix4()) for k, X in X_PB.items()}
        self._ctx = plant.CreateDefaultContext()
        self._h = float(period)
        self._gains = (float(k_pos), float(k_rot), float(v_max), float(w_max))
        nq = plant.num_positions(robot)
        gidx = plant.GetPositionsFromArray(robot, np.arange(plant.num_positions(),
                                                             dtype=float)).astype(int)
        local = {int(g): i for i, g in enumerate(gidx)}
        vidx = plant.GetVelocitiesFromArray(robot, np.arange(plant.num_velocities(),
                                                              dtype=float)).astype(int)
        self._nq, self._nv = nq, plant.num_velocities(robot)
        self._arm_q, self._arm_v, self._arm_vglobal = {}, {}, {}
        self._params = {}
        for side in SIDES:
            joints = [plant.GetJointByName(f"{side}_{j}", robot)
                      for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
            self._arm_q[side] = np.array([local[j.position_start()] for j in joints])
            self._arm_v[side] = np.array([list(vidx).index(j.velocity_start())
                                          for j in joints])
            self._arm_vglobal[side] = np.array([j.velocity_start() for j in joints])
            p = DifferentialInverseKinematicsParameters(7, 7)
            p.set_time_step(self._h)
            lo = np.array([j.position_lower_limits()[0] for j in joints])
            hi = np.array([j.position_upper_limits()[0] for j in joints])
            p.set_joint_position_limits((lo, hi))
            vl = np.array([j.velocity_upper_limits()[0] for j in joints])
            p.set_joint_velocity_limits((-vl, vl))
            p.set_nominal_joint_position(np.array([home[j.name()] for j in joints]))
            p.set_joint_centering_gain(centering_gain * np.eye(7))
            self._params[side] = p
        self._act = []  # (kind, side or joint local q index)
        for index in plant.GetJointActuatorIndices(robot):
            joint = plant.get_joint_actuator(index).joint()
            self._act.append(local[joint.position_start()])
        self._grip_q = {s: local[plant.GetJointByName(f"{s}_gripper", robot).position_start()]
                        for s in SIDES}
        self._head_q = [local[plant.GetJointByName(n, robot).position_start()]
                        for n in ("head_pan", "head_tilt") if plant.HasJointNamed(n, robot)]
        self._state_port = self.DeclareVectorInputPort("baxter_state", self._nq + self._nv)
        self._targets = self.DeclareVectorInputPort("task_targets", 8)
        self._grip = self.DeclareVectorInputPort("grip_commands", 2)
        self._attached = self.DeclareVectorInputPort("attached", 2)
        self._head = self.DeclareVectorInputPort("head_targets", 2)
        # state: q_d (nq), v_d (nq), fault (1), previous task targets (8) + valid flag (1)
        self._xd = self.DeclareDiscreteState(np.zeros(2 * nq + 10))
        self.DeclareInitializationDiscreteUpdateEvent(self._init)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self.DeclareVectorOutputPort("baxter_desired_state", 2 * len(self._act), self._calc,
                                     {self.xd_ticket()})
        self.DeclareVectorOutputPort("fault", 1, self._calc_fault, {self.xd_ticket()})

    # ------------------------------------------------------------------ events
    def _init(self, context, discrete_state):
        x = self._state_port.Eval(context)
        q = np.array(x[:self._nq])
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            np.concatenate([q, np.zeros(self._nq), [0.0], np.zeros(9)]))

    def desired_grasp_pose(self, target4, attached: int) -> np.ndarray:
        """4x4 grasp-frame pose that puts the task frame at ``target4``."""
        if attached <= 0:
            return gripper_down(target4)
        schema = BodySchema(("arm",))
        X_EO = self._X_PB[int(attached) - 1]
        schema.attach("arm", "block", np.eye(4), X_EO)
        return schema.effector_target("arm", pose4_to_matrix(target4))

    def _update(self, context, discrete_state):
        s = np.array(context.get_discrete_state(self._xd).get_value())
        q_d, fault = s[:self._nq].copy(), 0.0
        v_d = np.zeros(self._nq)
        targets = np.asarray(self._targets.Eval(context), dtype=float)
        attached = np.asarray(self._attached.Eval(context), dtype=float)
        grip = np.asarray(self._grip.Eval(context), dtype=float)
        k_pos, k_rot, v_max, w_max = self._gains
        n2 = 2 * self._nq + 1
        prev, have_prev = s[n2:n2 + 8], s[n2 + 8] > 0.5
        self._plant.SetPositions(self._ctx, self._robot, q_d)
        for i, side in enumerate(SIDES):
            tgt = targets[4 * i:4 * i + 4]
            if not (np.all(np.isfinite(tgt)) and np.isfinite(attached[i])):
                fault = 1.0
                continue
            X_des = self.desired_grasp_pose(tgt, int(round(attached[i])))
            frame = self._frames[side]
            X = frame.CalcPoseInWorld(self._ctx)
            dp = X_des[:3, 3] - X.translation()
            R_err = RotationMatrix(X_des[:3, :3]) @ X.rotation().inverse()
            aa = R_err.ToAngleAxis()
            w = k_rot * aa.angle() * aa.axis()
            v = k_pos * dp
            ptgt = prev[4 * i:4 * i + 4]
            if have_prev and np.all(np.isfinite(ptgt)):
                # feed-forward of the target's own rate (no lag at constant speed)
                ff = (tgt - ptgt) / self._h
                wz = wrap_rate(ff[3], self._h)
                if np.linalg.norm(ff[:3]) < 2 * v_max and abs(wz) < 2 * w_max:  # no jumps
                    v = v + ff[:3]
                    w = w + np.array([0.0, 0.0, wz])
            nv, nw = np.linalg.norm(v), np.linalg.norm(w)
            if nv > v_max:
                v *= v_max / nv
            if nw > w_max:
                w *= w_max / nw
            J = self._plant.CalcJacobianSpatialVelocity(
                self._ctx, JacobianWrtVariable.kV, frame, [0, 0, 0],
                self._plant.world_frame(), self._plant.world_frame())
            Ja = J[:, self._arm_vglobal[side]]
            qa = q_d[self._arm_q[side]]
            V = np.concatenate([w, v])
            res = DoDifferentialInverseKinematics(qa, np.zeros(7), V, Ja, self._params[side])
            if res.status != DifferentialInverseKinematicsStatus.kSolutionFound:
                # stuck at a joint limit: drop the rotation about world z (a cube is
                # symmetric; the yaw error is taken up again once free) and retry
                keep = [0, 1, 3, 4, 5]
                res = DoDifferentialInverseKinematics(qa, np.zeros(7), V[keep], Ja[keep],
                                                      self._params[side])
            if res.status == DifferentialInverseKinematicsStatus.kSolutionFound:
                va = np.asarray(res.joint_velocities).reshape(-1)
                q_d[self._arm_q[side]] = qa + self._h * va
                v_d[self._arm_q[side]] = va
        for i, side in enumerate(SIDES):
            if np.isfinite(grip[i]):
                q_d[self._grip_q[side]] = grip[i]
            else:
                fault = 1.0
        if self._head_q and self._head.HasValue(context):
            head = np.asarray(self._head.Eval(context), dtype=float)
            for j, qi in enumerate(self._head_q):
                if np.isfinite(head[j]):
                    q_d[qi] = head[j]
        tv = targets if np.all(np.isfinite(targets)) else prev
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            np.concatenate([q_d, v_d, [fault], tv, [1.0]]))

    def _calc(self, context, output):
        s = context.get_discrete_state(self._xd).get_value()
        q_d, v_d = s[:self._nq], s[self._nq:2 * self._nq]
        output.SetFromVector(np.concatenate([q_d[self._act], v_d[self._act]]))

    def _calc_fault(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._xd).GetAtIndex(2 * self._nq))

    def grasp_pose(self, context, side: str) -> RigidTransform:
        """Pose of ``side``'s grasp frame at the current joint targets (for tests)."""
        s = context.get_discrete_state(self._xd).get_value()
        ctx = self._plant.CreateDefaultContext()
        self._plant.SetPositions(ctx, self._robot, s[:self._nq])
        return self._frames[side].CalcPoseInWorld(ctx)
