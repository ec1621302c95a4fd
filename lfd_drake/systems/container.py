"""Systems of the force-only container-emptying task.

Signal chain (all rates in Hz of simulated time)::

    plant.reaction_forces ──► ForceTorqueSensor (1 kHz: noise, box vibration, dropouts)
      ──► MassCompensation (removes the box's own gravity wrench for the current orientation)
      ──► ButterworthLowPass (1 kHz, scipy design, filter state in Drake discrete state)
      ──► HapticTeacher (demonstrations) or GMRaPolicy / GMRPolicy (100 Hz)
      ──► JointVelocityIntegrator (q_ref += omega dt, 1 kHz) ──► plant PD desired state,
          with GravityFeedforward on the actuation port.

Wrenches are 6-vectors ``[Tx, Ty, Tz, Fx, Fy, Fz]`` (Drake's SpatialForce order) of the
force the flange exerts on the container, about and expressed in the container's ``mount``
frame (the weld's child frame, the sensor frame). A missing sample is all-NaN.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from lfd_drake.learning.container import (
    WRENCH_CHANNELS,
    design_lowpass,
    forward_tick,
    sos_initial_state,
    sos_step,
)
from lfd_drake.learning.hmm import GMRa

__all__ = [
    "ButterworthLowPass",
    "ForceTorqueSensor",
    "GMRPolicy",
    "GMRaPolicy",
    "GravityFeedforward",
    "HapticTeacher",
    "JointVelocityIntegrator",
    "MassCompensation",
    "TeacherParams",
    "hole_wall",
]

_G = 9.81


def _arm_joints(plant, arm):
    """The 1-DOF actuated joints of ``arm`` in actuator order."""
    return [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices(arm)]


# =============================================================================== sensor
class ForceTorqueSensor(LeafSystem):
    """Six-axis F/T sensor at a weld joint: reaction wrench + noise + box vibration.

    Every ``period`` the weld's reaction force (``plant.get_reaction_forces_output_port()``:
    the spatial force on the child body at the child joint frame, expressed there) is read
    and corrupted by

    * white Gaussian noise (``noise_torque``, ``noise_force`` standard deviations), and
    * the container's vibration: the box is not rigid and rings when the arm moves. A
      lightly damped resonator ``x'' + 2 zeta w_n x' + w_n^2 x = |dv/dt|`` (``w_n =
      2 pi vibration_hz``), excited by the magnitude of the arm's joint accelerations,
      adds ``x * vibration_gain`` (a fixed, seeded direction in wrench space) to the
      reading. It is a sensor-level model of the flexibility; the plant's box stays rigid.
    * no reading before the plant's first step (its reaction-force port is sampled and
      reads zero until then) nor before ``start_s``: the output is all-NaN until the
      first sample after both (the initial state is all-NaN too);
    * dropouts: with probability ``dropout_prob`` per sample a dropout of
      ``dropout_len`` samples starts, during which the output is all-NaN.

    .. pydrake_system::

        name: ForceTorqueSensor
        input_ports:
        - reaction_forces
        - arm_state
        output_ports:
        - wrench

    Args:
        plant: The finalized plant (kept referenced).
        weld: The weld joint (``plant.GetJointByName(...)``).
        arm: Model instance of the arm (its velocities excite the vibration).
        period: Sample period (s).
        seed_rng: ``numpy.random.Generator`` for noise, vibration direction and dropouts.
        noise_torque, noise_force: Noise standard deviations (N m, N).
        vibration_hz, vibration_zeta, vibration_gain: Resonator (gain: wrench per unit of
            resonator state, split over the channels by a random unit direction scaled
            ``[0.01]*3 + [0.1]*3``).
        dropout_prob, dropout_len: Dropout model.
        start_s: The reading stream starts at this time (s); before it the output is
            all-NaN (e.g. while the ball, released at ``t = 0``, settles on the floor).
    """

    def __init__(self, plant, weld, arm, period: float, rng: np.random.Generator,
                 noise_torque: float = 2e-3, noise_force: float = 0.05,
                 vibration_hz: float = 18.0, vibration_zeta: float = 0.05,
                 vibration_gain: float = 0.02, dropout_prob: float = 0.0,
                 dropout_len: int = 20, start_s: float = 0.0):
        LeafSystem.__init__(self)
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        if not 0.0 <= dropout_prob < 1.0:
            raise ValueError(f"dropout_prob must lie in [0, 1), got {dropout_prob!r}")
        self._plant = plant
        self._weld_index = int(weld.index())
        self._n_arm = plant.num_velocities(arm)
        self._n_arm_q = plant.num_positions(arm)
        self._period = float(period)
        self._rng = rng
        self._noise = np.array([noise_torque] * 3 + [noise_force] * 3, dtype=float)
        direction = rng.standard_normal(6) * np.array([0.01] * 3 + [0.1] * 3)
        self._vib_dir = vibration_gain * direction / max(np.linalg.norm(direction), 1e-12)
        self._wn = 2 * np.pi * float(vibration_hz)
        self._zeta = float(vibration_zeta)
        self._dropout_prob = float(dropout_prob)
        self._dropout_len = int(dropout_len)
        self._start = float(start_s)
        self.DeclareAbstractInputPort("reaction_forces", Value[list[SpatialForce]]())
        self.DeclareVectorInputPort("arm_state", 2 * self._n_arm)
        # state: [wrench(6), vib x, vib xdot, previous v (n), dropout countdown, has_prev]
        self._n_state = 6 + 2 + self._n_arm + 2
        # No reading before the first sample: the wrench starts all-NaN, not a zero wrench
        # (a zero reading would pass compensation as minus the box's weight).
        x0 = np.zeros(self._n_state)
        x0[:6] = np.nan
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "wrench", 6, lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._state).get_value()[:6]),
            prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        forces = self.get_input_port(0).Eval(context)
        F = forces[self._weld_index]
        w = np.concatenate([F.rotational(), F.translational()])
        v = self.get_input_port(1).Eval(context)[self._n_arm:]
        n = self._n_arm
        v_prev = s[8:8 + n]
        acc = np.linalg.norm(v - v_prev) / self._period if s[-1] > 0 else 0.0
        x, xd = s[6], s[7]
        h = self._period
        xd = xd + h * (acc - 2 * self._zeta * self._wn * xd - self._wn ** 2 * x)
        x = x + h * xd  # semi-implicit Euler (stable for w_n h << 2)
        reading = w + self._noise * self._rng.standard_normal(6) + x * self._vib_dir
        countdown = s[8 + n]  # samples of the current dropout still to come
        if context.get_time() <= 0.0 or context.get_time() < self._start - 1e-9:
            # no plant step yet (the sampled reaction is empty), or not streaming yet
            reading = np.full(6, np.nan)
        elif countdown > 0:
            countdown -= 1
            reading = np.full(6, np.nan)
        elif self._dropout_prob > 0 and self._rng.random() < self._dropout_prob:
            countdown = self._dropout_len - 1
            reading = np.full(6, np.nan)
        s[:6] = reading
        s[6], s[7] = x, xd
        s[8:8 + n] = v
        s[8 + n] = countdown
        s[-1] = 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)


# ========================================================================= compensation
class MassCompensation(LeafSystem):
    """Removes the container's own gravity wrench from the sensor reading.

    For the current orientation ``R_WC`` of the sensor (container mount) frame, the box of
    mass ``m`` with centre of mass ``p_CBcm`` loads the sensor with
    ``f = m g R_CW z_W`` and ``tau = p_CBcm x f`` (what the flange must supply to hold
    it); both are subtracted. The remainder is the ball's effect (plus the box's inertial
    forces while accelerating, which are not compensated). NaN samples pass through.

    .. pydrake_system::

        name: MassCompensation
        input_ports:
        - wrench
        - arm_state
        output_ports:
        - compensated_wrench

    Args:
        plant: The finalized plant (kept referenced); its arm positions give ``R_WC``.
        arm: Arm model instance.
        sensor_frame: The sensor frame (container ``mount``).
        mass: Box mass (kg).
        p_com: Box centre of mass in the sensor frame (m).
    """

    def __init__(self, plant, arm, sensor_frame, mass: float, p_com):
        LeafSystem.__init__(self)
        if not mass > 0:
            raise ValueError(f"mass must be > 0, got {mass!r}")
        self._plant = plant
        self._arm = arm
        self._frame = sensor_frame
        self._ctx = plant.CreateDefaultContext()
        self._mass = float(mass)
        self._p = np.asarray(p_com, dtype=float).reshape(3)
        self._n = plant.num_positions(arm)
        self.DeclareVectorInputPort("wrench", 6)
        self.DeclareVectorInputPort("arm_state", 2 * plant.num_velocities(arm))
        self.DeclareVectorOutputPort("compensated_wrench", 6, self._calc)

    def box_wrench(self, q_arm) -> np.ndarray:
        """Gravity wrench of the box ``[tau, f]`` in the sensor frame for arm angles ``q``."""
        self._plant.SetPositions(self._ctx, self._arm, np.asarray(q_arm, dtype=float))
        R_WC = self._frame.CalcPoseInWorld(self._ctx).rotation()
        f = self._mass * _G * (R_WC.inverse() @ np.array([0.0, 0.0, 1.0]))
        return np.concatenate([np.cross(self._p, f), f])

    def _calc(self, context, output: BasicVector):
        w = self.get_input_port(0).Eval(context)
        if np.isnan(w).any():
            output.SetFromVector(np.full(6, np.nan))
            return
        q = self.get_input_port(1).Eval(context)[:self._n]
        output.SetFromVector(w - self.box_wrench(q))


# ============================================================================== filter
class ButterworthLowPass(LeafSystem):
    """Stepwise Butterworth low-pass filter, state in Drake discrete state.

    The coefficients come from ``scipy.signal.butter`` (second-order sections, sample
    rate ``1 / period``); each periodic update applies one sample of ``sosfilt``
    (:func:`lfd_drake.learning.container.sos_step`). The first good sample initialises the
    state in steady state (no start-up transient from the sensor's offset).

    Dropouts: a sample with NaN leaves the filter state unchanged (held), the output
    becomes NaN and ``dropout`` is 1; the next good sample continues from the held state.
    Before the first good sample the output is NaN and ``dropout`` is 1 as well, so that
    nothing downstream (a logged demonstration, a policy) takes the unset state for a
    zero wrench.

    .. pydrake_system::

        name: ButterworthLowPass
        input_ports:
        - u
        output_ports:
        - y
        - dropout

    Args:
        size: Number of channels.
        cutoff_hz: Cut-off frequency.
        period: Sample period (s).
        order: Filter order.
    """

    def __init__(self, size: int, cutoff_hz: float, period: float, order: int = 2):
        LeafSystem.__init__(self)
        self._size = int(size)
        self.sos = design_lowpass(cutoff_hz, 1.0 / period, order)
        self._ns = self.sos.shape[0]
        nz = self._ns * 2 * self._size
        self._nz = nz
        # [y (size), dropout, initialised, z (n_sections*2*size)]; until the first good
        # sample the output is NaN with ``dropout`` = 1 (no reading yet, not a zero wrench).
        x0 = np.zeros(self._size + 2 + nz)
        x0[:self._size] = np.nan
        x0[self._size] = 1.0
        self._state = self.DeclareDiscreteState(x0)
        self.DeclareVectorInputPort("u", self._size)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("y", self._size, self._calc_y,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("dropout", 1, self._calc_flag,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        u = self.get_input_port(0).Eval(context)
        n = self._size
        if np.isnan(u).any():
            s[:n] = np.nan
            s[n] = 1.0
        else:
            if s[n + 1] == 0.0:
                z = sos_initial_state(self.sos, u)
            else:
                z = s[n + 2:].reshape(self._ns, 2, n)
            y, z = sos_step(self.sos, z, u)
            s[:n] = y
            s[n] = 0.0
            s[n + 1] = 1.0
            s[n + 2:] = z.reshape(-1)
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _calc_y(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:self._size])

    def _calc_flag(self, context, output):
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[self._size]])


# ============================================================================ plumbing
class JointVelocityIntegrator(LeafSystem):
    """Joint-velocity command -> PD desired state ``[q_ref, omega]``.

    ``q_ref`` lives in discrete state and is integrated every ``period``
    (``q_ref += omega dt``, explicit Euler), starting from ``q0``; the desired velocity is
    the command itself, so the plant's joint PD tracks the integrated reference with
    velocity feed-forward. Non-finite commands are treated as zero velocity.

    .. pydrake_system::

        name: JointVelocityIntegrator
        input_ports:
        - joint_velocity
        output_ports:
        - desired_state

    Args:
        q0: Initial reference (n,).
        period: Integration period (s).
        q_lower, q_upper: Optional joint limits; the reference is clipped to them.
    """

    def __init__(self, q0, period: float, q_lower=None, q_upper=None):
        LeafSystem.__init__(self)
        q0 = np.asarray(q0, dtype=float).reshape(-1)
        self._n = q0.size
        self._h = float(period)
        self._lo = np.full(self._n, -np.inf) if q_lower is None else np.asarray(q_lower)
        self._hi = np.full(self._n, np.inf) if q_upper is None else np.asarray(q_upper)
        self._state = self.DeclareDiscreteState(q0)
        self.DeclareVectorInputPort("joint_velocity", self._n)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self.DeclareVectorOutputPort("desired_state", 2 * self._n, self._calc)

    def _omega(self, context):
        w = np.array(self.get_input_port(0).Eval(context), dtype=float)
        w[~np.isfinite(w)] = 0.0
        return w

    def _update(self, context, discrete_state):
        q = context.get_discrete_state(self._state).get_value()
        q = np.clip(q + self._h * self._omega(context), self._lo, self._hi)
        discrete_state.get_mutable_vector(self._state).SetFromVector(q)

    def _calc(self, context, output):
        q = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(np.concatenate([q, self._omega(context)]))


class GravityFeedforward(LeafSystem):
    """Feed-forward actuation that cancels gravity on the arm and the box it holds.

    ``u = -tau_g(q)`` of a controller-side model (the same plant, evaluated on a private
    context with the ball far away, i.e. the controller knows the arm and the box but not
    the ball). Without it the shoulder sags by ~0.01 rad under PD alone, which tilts the box
    enough to roll the ball. Actuator order is the arm's.

    .. pydrake_system::

        name: GravityFeedforward
        input_ports:
        - arm_state
        output_ports:
        - actuation
    """

    def __init__(self, plant, arm, ball_body=None):
        LeafSystem.__init__(self)
        self._plant = plant
        self._arm = arm
        self._ctx = plant.CreateDefaultContext()
        self._joints = _arm_joints(plant, arm)
        self._v_idx = np.array([j.velocity_start() for j in self._joints])
        self._n = len(self._joints)
        if ball_body is not None:  # the controller's model has no ball: park it far away
            from pydrake.math import RigidTransform
            plant.SetFreeBodyPose(self._ctx, ball_body, RigidTransform([0.0, 0.0, -50.0]))
        self.DeclareVectorInputPort("arm_state", 2 * plant.num_velocities(arm))
        self.DeclareVectorOutputPort("actuation", plant.num_actuators(), self._calc)
        self._last_q = None
        self._last_u = np.zeros(plant.num_actuators())

    def _calc(self, context, output):
        q = self.get_input_port(0).Eval(context)[:self._n]
        if self._last_q is None or np.max(np.abs(q - self._last_q)) > 1e-4:
            self._plant.SetPositions(self._ctx, self._arm, q)
            tau = self._plant.CalcGravityGeneralizedForces(self._ctx)
            self._last_u = -tau[self._v_idx]
            self._last_q = q.copy()
        output.SetFromVector(self._last_u)


# ============================================================================= teacher
class TeacherParams:
    """Per-demonstration parameters of :class:`HapticTeacher` (seeded draws).

    Attributes:
        tilt_wall: Tilt towards the wall adjacent to the hole (rad).
        tilt_along: Tilt along that wall towards the hole (rad).
        gain: Orientation P gain (1/s).
        max_rate: Largest box angular speed (rad/s).
        tremor: Standard deviation of the hand tremor on the commanded rate (rad/s),
            low-passed with time constant ``tremor_tau`` (s).
    """

    def __init__(self, tilt_wall=0.16, tilt_along=0.16, gain=2.5, max_rate=0.35,
                 tremor=0.01, tremor_tau=0.1):
        self.tilt_wall = float(tilt_wall)
        self.tilt_along = float(tilt_along)
        self.gain = float(gain)
        self.max_rate = float(max_rate)
        self.tremor = float(tremor)
        self.tremor_tau = float(tremor_tau)

    @classmethod
    def sample(cls, rng: np.random.Generator) -> TeacherParams:
        """A human's variability between demonstrations."""
        return cls(tilt_wall=rng.uniform(0.13, 0.19), tilt_along=rng.uniform(0.13, 0.19),
                   gain=rng.uniform(2.0, 3.0), max_rate=rng.uniform(0.3, 0.4))


#: Teacher phases (output ``phase``).
PHASE_TO_WALL, PHASE_ALONG_WALL, PHASE_DONE = 0, 1, 2

#: Container geometry seen by the teacher (inner half-width, floor top, ball radius, hole
#: side, hole centre in the container frame: against the middle of the +y wall).
INNER_HALF = 0.1
FLOOR_TOP = 0.005
BALL_R = 0.018
HOLE_SIDE = 0.05
HOLE_XY = (0.0, 0.075)


def hole_wall(hole_xy, inner_half: float = INNER_HALF) -> tuple[int, float]:
    """The wall a hole is adjacent to: ``(axis, sign)`` of its outward normal.

    The wall is the one nearest to the hole centre (axis 0: an x wall, 1: a y wall), e.g.
    ``(1, +1.0)`` for a hole against the +y wall.
    """
    h = np.asarray(hole_xy, dtype=float).reshape(2)
    gaps = inner_half - np.abs(h)
    axis = int(np.argmin(gaps))
    return axis, (1.0 if h[axis] >= 0 else -1.0)


class HapticTeacher(LeafSystem):
    """A simulated haptic teleoperator who sees the ball and feels the compensated wrench.

    Strategy (the paper's footnote 1): take the ball to the wall adjacent to the hole, then
    roll it along this wall to the hole. The hole lies against one wall, away from the
    corners, so a ball that reaches the wall on one side of the hole is rolled one way and
    a ball on the other side the opposite way -- the task's two solution branches. The
    teacher sets a target tilt of the box relative to its initial level orientation
    ``R_WC0``:

    * ``to wall``: tilt ``tilt_wall`` about the wall's in-plane axis so that the hole's
      wall goes down (for the +y wall: roll ``-tilt_wall`` about x);
    * ``along wall``: additionally tilt ``tilt_along`` so that the side of the wall towards
      the hole goes down (for the +y wall: pitch ``+-tilt_along`` about y, towards the hole
      from the ball's side). The direction is chosen from the seen ball position when the
      phase starts and re-chosen whenever the ball is beyond the hole's span along the wall
      (it rolled past the hole), so an overshoot is rolled back;
    * ``done`` once the ball has left the box: no motion.

    Phase changes: to-wall -> along-wall once the ball is within 6 mm of the wall, back if
    it leaves the wall by more than 2 cm. The orientation error (angle-axis of ``R_target
    R_WC^T``, world frame) becomes a box angular velocity ``gain * error`` clipped at
    ``max_rate``, plus a low-passed hand tremor. The box rate becomes joint velocities by
    weighted damped least squares on the box's spatial Jacobian: angular rows track the
    rate, linear rows (weight ``w_lin``) keep the box centre in place, and the
    shoulder/elbow joints are penalised (``joint_weights``) so that the wrist joints do most
    of the work.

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
        params: :class:`TeacherParams`.
        period: Control period (s).
        rng: Generator for the tremor.
        hole_xy: Hole centre in the container frame (m), e.g. from the model's ``hole``
            frame; its wall is found by :func:`hole_wall`.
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
        self._arm = arm
        self._frame = container_frame
        self._ball = ball_body
        self._p = params
        self._h = float(period)
        self._rng = rng
        self._ctx = plant.CreateDefaultContext()
        self._joints = _arm_joints(plant, arm)
        self._v_idx = np.array([j.velocity_start() for j in self._joints])
        self._n = len(self._joints)
        self._Wq = np.diag(np.asarray(joint_weights, dtype=float))
        self._w_lin = float(w_lin)
        self._damping = float(damping)
        self._hole = np.asarray(hole_xy, dtype=float).reshape(2)
        self._hole_half = 0.5 * float(hole_side)
        self._axis, self._sign = hole_wall(self._hole)
        self._R_WC0 = None
        # state: [omega (n), phase, along direction (+-1, 0 unset), tremor (3)]
        self._state = self.DeclareDiscreteState(self._n + 5)
        self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self.DeclareVectorInputPort("felt_wrench", 6)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self.DeclareVectorOutputPort("joint_velocity", self._n, self._calc_omega,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("phase", 1, self._calc_phase,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareInitializationDiscreteUpdateEvent(self._init)

    def _init(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state).SetFromVector(np.zeros(self._n + 5))
        return EventStatus.Succeeded()

    def ball_in_box(self, x) -> np.ndarray:
        """Ball centre in the container frame for plant state ``x``."""
        self._plant.SetPositionsAndVelocities(self._ctx, x)
        X_WC = self._frame.CalcPoseInWorld(self._ctx)
        p_WB = self._plant.EvalBodyPoseInWorld(self._ctx, self._ball).translation()
        return X_WC.inverse() @ p_WB

    def target_tilt(self, phase: int, direction: float) -> tuple[float, float]:
        """``(roll, pitch)`` of the target box orientation relative to ``R_WC0``."""
        prm = self._p
        down = np.zeros(2)  # in-plane direction the box floor should slope down towards
        down[self._axis] = self._sign * prm.tilt_wall
        if phase == PHASE_ALONG_WALL:
            down[1 - self._axis] = direction * prm.tilt_along
        # pitch > 0 sends the ball to +x, roll < 0 to +y
        return -down[1], down[0]

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        n = self._n
        x = self.get_input_port(0).Eval(context)
        p = self.ball_in_box(x)  # also loads the private context
        X_WC = self._frame.CalcPoseInWorld(self._ctx)
        if self._R_WC0 is None:
            self._R_WC0 = X_WC.rotation()
        prm = self._p
        wall_pos = INNER_HALF - BALL_R
        out = p[2] < FLOOR_TOP - 0.5 * BALL_R or np.max(np.abs(p[:2])) > INNER_HALF + 0.01
        phase = int(s[n])
        coord = self._sign * p[self._axis]        # towards the hole's wall
        rel = self._hole[1 - self._axis] - p[1 - self._axis]  # along it, to the hole
        if out:
            phase = PHASE_DONE
        elif phase == PHASE_TO_WALL and coord > wall_pos - 0.006:
            phase = PHASE_ALONG_WALL
            s[n + 1] = 1.0 if rel >= 0 else -1.0
        elif phase == PHASE_ALONG_WALL and coord < wall_pos - 0.02:
            phase = PHASE_TO_WALL
        if phase == PHASE_ALONG_WALL and abs(rel) > self._hole_half:
            s[n + 1] = 1.0 if rel > 0 else -1.0  # beyond the hole's span: roll towards it
        felt = self.get_input_port(1).Eval(context)
        if phase == PHASE_DONE or not np.all(np.isfinite(felt)):
            omega = np.zeros(n)  # done, or no haptic feedback yet / dropped: hold still
        else:
            roll, pitch = self.target_tilt(phase, s[n + 1])
            R_target = self._R_WC0 @ RotationMatrix.MakeXRotation(roll) @ \
                RotationMatrix.MakeYRotation(pitch)
            err = (R_target @ X_WC.rotation().inverse()).ToAngleAxis()
            w_des = prm.gain * err.angle() * err.axis()
            speed = np.linalg.norm(w_des)
            if speed > prm.max_rate:
                w_des *= prm.max_rate / speed
            a = self._h / (prm.tremor_tau + self._h)
            tremor = s[n + 2:n + 5]
            tremor += a * (prm.tremor * np.sqrt(2 * prm.tremor_tau / self._h)
                           * self._rng.standard_normal(3) - tremor)
            s[n + 2:n + 5] = tremor
            omega = self._solve(w_des + tremor)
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


# ============================================================================ policies
class _WrenchPolicyBase(LeafSystem):
    """Shared ports, validation and dropout handling of the two learned policies."""

    def __init__(self, gmra: GMRa, channels, period: float = 0.01, n_joints: int = 6,
                 max_hold_ticks: int = 5):
        LeafSystem.__init__(self)
        if not isinstance(gmra, GMRa):
            raise TypeError(f"model must be a GMRa, got {type(gmra).__name__}")
        ch = np.asarray(channels, dtype=int).reshape(-1)
        if ch.size == 0 or np.any(ch < 0) or np.any(ch >= 6) or np.unique(ch).size != ch.size:
            raise ValueError(f"channels must be distinct indices into the 6-D wrench "
                             f"{WRENCH_CHANNELS}, got {ch.tolist()}")
        r = gmra.regressor
        if r.d_in != ch.size:
            raise ValueError(f"model expects {r.d_in} input(s) but {ch.size} wrench "
                             f"channel(s) {[WRENCH_CHANNELS[c] for c in ch]} are routed to it")
        if r.d_out != int(n_joints):
            raise ValueError(f"model predicts {r.d_out} output(s) but the "
                             f"joint_velocity_command port has {n_joints}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self.model = gmra
        self.channels = ch
        self._n_out = int(n_joints)
        self._N = gmra.n_states
        self._max_hold = int(max_hold_ticks)
        # state: [alpha (N), omega (n_out), n_steps, hold_count, dropout_flag, n_dropouts]
        N, n = self._N, self._n_out
        self._iy, self._isteps = N, N + n
        x0 = np.concatenate([gmra.startprob, np.zeros(n), [0.0, 0.0, 0.0, 0.0]])
        self._state = self.DeclareDiscreteState(x0)
        self.DeclareVectorInputPort("wrench", 6)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("joint_velocity_command", n, self._calc_y,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("alpha", N, self._calc_alpha,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("dropout", 1, self._calc_flag,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _weights(self, alpha_prev, n_steps, log_b, x) -> np.ndarray:
        raise NotImplementedError

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        N, iy, ist = self._N, self._iy, self._isteps
        w = self.get_input_port(0).Eval(context)
        x = np.asarray(w, dtype=float)[self.channels]
        if not np.all(np.isfinite(x)):
            # Dropout: hold alpha, flag, hold the last command for max_hold ticks, then stop.
            s[ist + 1] += 1
            s[ist + 2] = 1.0
            if s[ist] > 0:  # count dropouts only once the stream has started
                s[ist + 3] += 1
            if s[ist + 1] > self._max_hold:
                s[iy:ist] = 0.0
        else:
            log_b, m_k = self.model.regressor.single_terms(x)
            try:
                alpha = self._weights(s[:N], int(s[ist]), log_b, x)
            except ValueError:
                alpha = self.model.startprob  # impossible observation: restart the filter
            s[:N] = alpha
            s[iy:ist] = alpha @ m_k
            s[ist] += 1
            s[ist + 1] = 0.0
            s[ist + 2] = 0.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _calc_y(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[
            self._iy:self._isteps])

    def _calc_alpha(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:self._N])

    def _calc_flag(self, context, output):
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[
            self._isteps + 2]])

    def n_dropouts(self, context) -> int:
        """Number of ticks without a usable wrench since the first usable one."""
        return int(context.get_discrete_state(self._state).get_value()[self._isteps + 3])


class GMRaPolicy(_WrenchPolicyBase):
    """HMM/GMRa policy, eq. (8): joint velocities from the wrench and its history.

    Every ``period`` the selected channels ``T`` of the filtered, compensated wrench update
    the normalised forward variable (one O(N^2) step on the input-space marginals
    ``b_i(T)``, :func:`lfd_drake.learning.container.forward_tick`), kept in Drake discrete
    state, and the command is ``omega = sum_i alpha(i) [mu_w,i + S_wT,i S_TT,i^-1 (T -
    mu_T,i)]``.

    Dropouts (NaN in a selected channel): ``alpha`` is held (not propagated), the last
    command is held for ``max_hold_ticks`` ticks and is zero afterwards, and ``dropout``
    reads 1; the next good sample continues the recursion from the held ``alpha``. An
    observation impossible under every reachable state restarts the filter from ``pi``.

    .. pydrake_system::

        name: GMRaPolicy
        input_ports:
        - wrench
        output_ports:
        - joint_velocity_command
        - alpha
        - dropout

    Args:
        gmra: Fitted :class:`lfd_drake.learning.hmm.GMRa` (inputs = selected channels).
        channels: Indices of the selected channels in ``[Tx, Ty, Tz, Fx, Fy, Fz]``.
        period: Control period (s).
        n_joints: Size of the command port (must equal the model's outputs).
        max_hold_ticks: Ticks the last command is held during a dropout.

    Raises:
        ValueError: the model's input/output sizes do not match ``channels``/``n_joints``.
    """

    def _weights(self, alpha_prev, n_steps, log_b, x):
        return forward_tick(alpha_prev, n_steps, self.model.startprob, self.model.transmat,
                            log_b)


class GMRPolicy(_WrenchPolicyBase):
    """Baseline GMM/GMR policy, eq. (7): weights from the current input only.

    Same components as the HMM; the weights are ``p_i b_i(T) / sum_l p_l b_l(T)`` with the
    priors ``p`` of the model (mean state occupancies). Same ports and dropout handling as
    :class:`GMRaPolicy`; ``alpha`` outputs these responsibilities.

    .. pydrake_system::

        name: GMRPolicy
        input_ports:
        - wrench
        output_ports:
        - joint_velocity_command
        - alpha
        - dropout
    """

    def _weights(self, alpha_prev, n_steps, log_b, x):
        lp = self.model.regressor.log_weights + log_b
        lp = np.exp(lp - lp.max())
        return lp / lp.sum()
