"""The haptic teleoperator of the container-emptying task as a LeafSystem."""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import EventStatus, LeafSystem

from lfd_drake.partners.haptic_teacher import (
    HOLE_SIDE,
    HOLE_XY,
    PHASE_DONE,
    TeacherLaw,
    TeacherParams,
)
from lfd_drake.systems.rng_state import GeneratorState

__all__ = ["HapticTeacher"]


class HapticTeacher(LeafSystem):
    """A simulated haptic teleoperator who sees the ball and feels the compensated wrench.

    The decisions (phases, target tilt, rate limit, tremor) are
    :class:`lfd_drake.partners.haptic_teacher.TeacherLaw`; this system adds the kinematics.
    The target orientation is relative to the box's orientation ``R_WC0`` at the first
    update (kept in the Context). The orientation error (angle-axis of ``R_target
    R_WC^T``, world frame) becomes the box angular velocity of
    :meth:`~lfd_drake.partners.haptic_teacher.TeacherLaw.rate_command`. The box rate
    becomes joint velocities by weighted damped least squares on the box's spatial
    Jacobian: angular rows track the rate, linear rows (weight ``w_lin``) keep the box
    centre in place, and the shoulder/elbow joints are penalised (``joint_weights``) so
    that the wrist joints do most of the work.

    The felt wrench input is what the haptic handle reflects; the teacher's decisions use
    the seen ball position (the robot never gets it). While the felt wrench is missing (NaN:
    before the sensor's first reading, or a dropout) the teacher holds still, so the
    demonstration starts from rest and the low-pass filter is initialised on an at-rest
    reading rather than on the jerk of the first command.

    .. pydrake_system::

        name: HapticTeacher
        input_ports:
        - plant_state
        - felt_wrench
        output_ports:
        - joint_velocity
        - phase

    Args:
        plant: Finalized plant (kept referenced).
        arm, container_frame, ball_body: The arm instance, the container ``mount`` frame
            and the ball body.
        params: :class:`~lfd_drake.partners.haptic_teacher.TeacherParams`.
        period: Control period (s).
        rng: The teacher's own generator (PCG64; e.g. ``lfd_drake.seeds.rng(seed,
            "teacher")``) for the tremor; its state is copied into the Context.
        hole_xy: Hole centre in the container frame (m), e.g. from the model's ``hole``
            frame; its wall is found by :func:`~lfd_drake.partners.haptic_teacher.hole_wall`.
        hole_side: Side of the square hole (m).
        joint_weights: Penalty weights of the six joints in the least-squares solve.
        w_lin: Weight of the keep-in-place rows (per m/s vs rad/s).
        damping: Damping of the least-squares solve.
    """

    def __init__(self, plant, arm, container_frame, ball_body, params: TeacherParams,
                 period: float, rng: np.random.Generator, hole_xy=HOLE_XY,
                 hole_side: float = HOLE_SIDE,
                 joint_weights=(3.0, 3.0, 3.0, 1.0, 1.0, 1.0), w_lin: float = 0.5,
                 damping: float = 0.02):
        LeafSystem.__init__(self)
        self._plant = plant
        self._frame = container_frame
        self._ball = ball_body
        self.law = TeacherLaw(params, period, hole_xy, hole_side)
        self._h = float(period)
        self._ctx = plant.CreateDefaultContext()  # scratch for the kinematics
        joints = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices(arm)]
        self._v_idx = np.array([j.velocity_start() for j in joints])
        self._n = len(joints)
        self._Wq = np.diag(np.asarray(joint_weights, dtype=float))
        self._w_lin = float(w_lin)
        self._damping = float(damping)
        self._gen = GeneratorState()  # scratch generator of one update; state in the Context
        n = self._n
        # state: [omega (n), phase, along direction (+-1, 0 unset), tremor (3),
        #         R_WC0 set (0/1), R_WC0 (9, row-major), generator (GeneratorState.SIZE)]
        self._i_r0 = n + 5
        self._i_rng = n + 15
        self._x0 = np.concatenate([np.zeros(self._i_rng), GeneratorState.pack(rng)])
        self._state = self.DeclareDiscreteState(self._x0)
        self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self.DeclareVectorInputPort("felt_wrench", 6)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self.DeclareVectorOutputPort("joint_velocity", n, self._calc_omega,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("phase", 1, self._calc_phase,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareInitializationDiscreteUpdateEvent(self._init)

    def _init(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        s[:self._i_rng] = 0.0  # the generator's state is kept
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)
        return EventStatus.Succeeded()

    def ball_in_box(self, x) -> np.ndarray:
        """Ball centre in the container frame for plant state ``x``."""
        self._plant.SetPositionsAndVelocities(self._ctx, x)
        X_WC = self._frame.CalcPoseInWorld(self._ctx)
        p_WB = self._plant.EvalBodyPoseInWorld(self._ctx, self._ball).translation()
        return X_WC.inverse() @ p_WB

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        n, law = self._n, self.law
        x = self.get_input_port(0).Eval(context)
        p = self.ball_in_box(x)  # also loads the private context
        X_WC = self._frame.CalcPoseInWorld(self._ctx)
        i0 = self._i_r0
        if s[i0] == 0.0:
            s[i0] = 1.0
            s[i0 + 1:i0 + 10] = X_WC.rotation().matrix().reshape(-1)
        R_WC0 = RotationMatrix(s[i0 + 1:i0 + 10].reshape(3, 3))
        phase, s[n + 1] = law.next_phase(int(s[n]), s[n + 1], p)
        felt = self.get_input_port(1).Eval(context)
        if phase == PHASE_DONE or not np.all(np.isfinite(felt)):
            omega = np.zeros(n)  # done, or no haptic feedback yet / dropped: hold still
        else:
            roll, pitch = law.target_tilt(phase, s[n + 1])
            R_target = R_WC0 @ RotationMatrix.MakeXRotation(roll) @ \
                RotationMatrix.MakeYRotation(pitch)
            err = (R_target @ X_WC.rotation().inverse()).ToAngleAxis()
            noise = self._gen.load(s[self._i_rng:]).standard_normal(3)
            s[self._i_rng:] = self._gen.dump()
            w, s[n + 2:n + 5] = law.rate_command(err.angle(), err.axis(), s[n + 2:n + 5], noise)
            omega = self._solve(w)
        s[:n] = omega
        s[n] = phase
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _solve(self, w_des) -> np.ndarray:
        J = self._plant.CalcJacobianSpatialVelocity(
            self._ctx, JacobianWrtVariable.kV, self._frame, np.array([0.0, 0.0, 0.03]),
            self._plant.world_frame(), self._plant.world_frame())[:, self._v_idx]
        A = np.vstack([J[:3], self._w_lin * J[3:], self._damping * self._Wq])
        b = np.concatenate([w_des, np.zeros(3), np.zeros(self._n)])
        return np.linalg.lstsq(A, b, rcond=None)[0]

    def _calc_omega(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:self._n])

    def _calc_phase(self, context, output):
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[self._n]])
