"""Drake systems of the collaborative lifting task.

* :func:`build_lift_plant` -- MultibodyPlant (SAP) with the ``lift_rig`` (vertical gripper
  on the prismatic joint ``lift_z``), the ``beam`` welded to the gripper by its
  ``end_robot`` frame, the partner's hand/forearm as a 4.5 cm solid sphere welded at ``end_human``
  and, for teleoperation, a 1-DOF haptic device (a 2 kg slider -- handle plus the operator's
  hand -- on a horizontal prismatic
  joint, so gravity-free like a real gravity-compensated device).
* Inner velocity loop: the plant's own joint PD on ``lift_z`` with *finite* gains
  (``Kp = 1500 N/m``, ``Kd = 300 N s/m``) acting on the desired state ``[x_ref, xd*]``, where
  ``x_ref`` is the integral of ``xd*`` kept within ``±x_ref_window`` of the measured height;
  plus a feed-forward of the robot's nominal load (gripper + half the beam). The closed loop
  is a PI velocity controller of ~67 rad/s bandwidth: the robot yields ~3 mm/s per newton of
  unexpected force at high frequency instead of being infinitely stiff.
* :class:`WristSensor` -- 200 Hz samples of ``x``, ``xd`` and the tared vertical wrist force
  ``F`` (weld reaction force + Gaussian noise, NaN during scheduled dropouts).
* :class:`GMRAdmittanceController` -- eqs. (2)-(4) at 200 Hz.
* :class:`LiftPartner` -- a simulated person applying a vertical force at the human end.
* :class:`TeleopTeacher` -- the teacher on the haptic device, bilateral velocity-force
  coupling (device velocity -> robot reference; 0.3 x wrist force -> device).
* :func:`add_partner_figure` -- for recordings only: a visual human (own, never simulated
  plant) whose arm follows the beam end by the planar IK :func:`partner_arm_ik`.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ExternallyAppliedSpatialForce
from pydrake.multibody.tree import PdControllerGains, PrismaticJoint, SpatialInertia
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from lfd_drake.learning.lifting import (
    AdmittanceLaw,
    AdmittanceParams,
    LiftingGMR,
    PartnerParams,
    min_jerk,
    partner_force,
)
from lfd_drake.systems.models import add_model

__all__ = ["build_lift_plant", "WristSensor", "GMRAdmittanceController", "LiftPartner",
           "TeleopTeacher", "INNER_KP", "INNER_KD", "GRAVITY", "FORCE_SCALE",
           "add_partner_figure", "partner_arm_ik", "PartnerFigure"]

GRAVITY = 9.81
#: Inner velocity loop gains on ``lift_z`` (N/m, N s/m).
INNER_KP, INNER_KD = 1500.0, 300.0
#: Bilateral coupling force scale (Sec. II.B of the paper).
FORCE_SCALE = 0.3
#: Haptic handle plus the operator's hand and forearm on it (kg); with the 0.3 force scale the
#: sampled coupling gain 0.3 x (object + partner hand mass) / DEVICE_MASS stays below 1.
DEVICE_MASS = 2.0


def build_lift_plant(builder, time_step: float = 5e-3, hand_mass: float = 1.0,
                     x0: float = 0.8, teleop: bool = False, sampled_outputs: bool = True):
    """Adds the lifting plant to ``builder`` and finalizes it.

    Args:
        builder: DiagramBuilder.
        time_step: Plant step (SAP; the joint PD is implicit in the SAP solve, so the
            inner loop is stable at the 5 ms control period).
        hand_mass: Partner hand/forearm point mass at ``end_human`` (kg).
        x0: Initial gripper height (m).
        teleop: Add the haptic device (instance ``haptic_device``, joint ``device_x``).
        sampled_outputs: ``False`` makes reaction forces direct (for unit tests).

    Returns:
        dict with ``plant``, ``scene_graph``, ``rig``, ``beam``, ``hand`` (body), ``weld``
        (joint index of the beam weld), ``device`` (instance or None), ``load_ff`` (N),
        ``beam_mass``.
    """
    if not hand_mass > 0:
        raise ValueError(f"hand_mass must be > 0, got {hand_mass}")
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    if not sampled_outputs:
        plant.SetUseSampledOutputPorts(False)
    rig = add_model(plant, "lift_rig")
    plant.GetJointByName("lift_z", rig).set_default_positions([x0])
    grip = plant.GetFrameByName("grip_frame", rig)
    beam = add_model(plant, "beam", parent_frame=grip, X_PB=RigidTransform([0.6, 0.0, 0.0]))
    partner = plant.AddModelInstance("partner")
    hand = plant.AddRigidBody("partner_hand", partner,
                              SpatialInertia.SolidSphereWithMass(hand_mass, 0.045))
    plant.WeldFrames(plant.GetFrameByName("end_human", beam), hand.body_frame(),
                     RigidTransform())
    plant.RegisterVisualGeometry(hand, RigidTransform(), Sphere(0.045), "hand_visual",
                                 np.array([0.87, 0.72, 0.6, 1.0]))
    device = None
    if teleop:
        device = plant.AddModelInstance("haptic_device")
        slider = plant.AddRigidBody("device_handle", device, SpatialInertia.SolidSphereWithMass(
            DEVICE_MASS, 0.03))
        plant.AddJoint(PrismaticJoint("device_x", plant.world_frame(), slider.body_frame(),
                                      [1.0, 0.0, 0.0]))
        plant.RegisterVisualGeometry(slider, RigidTransform(), Sphere(0.03), "device_visual",
                                     np.array([0.2, 0.2, 0.8, 1.0]))
    from pydrake.multibody.tree import JointActuatorIndex

    for i in range(plant.num_actuators()):  # (GetJointActuatorIndices is empty pre-Finalize)
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() == rig:
            actuator.set_controller_gains(PdControllerGains(p=INNER_KP, d=INNER_KD))
    plant.Finalize()
    # No contact is part of the task: filter the beam/hand against the rig.
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

    ids = lambda inst: [g for b in plant.GetBodyIndices(inst)  # noqa: E731
                        for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeBetween(
        GeometrySet(ids(rig)), GeometrySet(ids(beam) + ids(partner))))
    weld = None
    beam_body = plant.GetBodyByName("beam", beam)
    for j in plant.GetJointIndices(beam):
        joint = plant.get_joint(j)
        if joint.child_body().index() == beam_body.index():
            weld = j
    if weld is None:
        raise RuntimeError("the beam weld joint was not found")
    beam_mass = beam_body.default_mass()
    grip_mass = plant.GetBodyByName("gripper", rig).default_mass()
    load_ff = (grip_mass + 0.5 * beam_mass) * GRAVITY
    ff = builder.AddNamedSystem("load_feedforward", ConstantVectorSource([load_ff]))
    builder.Connect(ff.get_output_port(), plant.get_actuation_input_port(rig))
    return {"plant": plant, "scene_graph": scene_graph, "rig": rig, "beam": beam,
            "hand": hand, "weld": weld, "device": device, "load_ff": load_ff,
            "beam_mass": beam_mass, "partner_instance": partner}


class WristSensor(LeafSystem):
    """Robot proprioception and wrist F/T, sampled at the control rate.

    ``F = -R_z + m_beam g / 2`` where ``R_z`` is the vertical component of the weld
    reaction force on the beam (the gripper's force on the object, expressed in the weld
    frame, which stays parallel to the world); ``-R_z`` is the object's force on the wrist
    and the tare removes the robot's nominal share of the beam's weight, so ``F > 0`` when
    the partner lifts more than their half. Optionally (``compensate_inertia``) the known
    object mass also removes its inertia, ``+ m_beam a`` with ``a`` the gripper acceleration
    from the plant (a wrist accelerometer). Noise: zero-mean Gaussian (``force_noise``,
    ``position_noise``, ``velocity_noise``) from the seeded ``rng``. The force then passes
    the sensor's anti-aliasing filter, a first-order low-pass with cut-off
    ``force_cutoff_hz`` (discretised exactly at the sampling period; default ``inf``: the
    raw 200 Hz samples, as the demonstrations were recorded). During a dropout
    ``(t0, t1)`` the force output is NaN and the filter holds its state.

    .. pydrake_system::

        name: WristSensor
        input_ports:
        - rig_state
        - reaction_forces
        - rig_acceleration
        output_ports:
        - measurement
        - position
        - velocity
        - wrist_force

    ``measurement`` is the held sample ``[x, xd, F]`` (a state output port: no Python
    callback when it is read); ``position``, ``velocity`` and ``wrist_force`` are its
    components. The update reads its inputs through cached port objects and writes the
    state in place (no per-tick arrays besides the three noise draws).

    Args:
        weld_index: Joint index of the beam weld in the plant's reaction forces.
        beam_mass: Beam mass (kg) for the tare.
        rng: ``numpy.random.Generator``.
        period: Sampling period (s).
        force_noise, position_noise, velocity_noise: Standard deviations.
        force_cutoff_hz: Low-pass cut-off of the force channel (``inf``: no filter).
        compensate_inertia: Add ``m_beam a`` (needs ``rig_acceleration`` connected).
        dropouts: Sequence of ``(t0, t1)`` windows with NaN force.
    """

    def __init__(self, weld_index, beam_mass: float, rng: np.random.Generator,
                 period: float = 0.005, force_noise: float = 0.3, position_noise: float = 2e-4,
                 velocity_noise: float = 2e-3, force_cutoff_hz: float = np.inf,
                 compensate_inertia: bool = False, dropouts=()):
        super().__init__()
        if not force_cutoff_hz > 0:
            raise ValueError(f"force_cutoff_hz must be > 0, got {force_cutoff_hz}")
        self._beta = 1.0 - float(np.exp(-2.0 * np.pi * force_cutoff_hz * period))
        self._comp = bool(compensate_inertia)
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._weld = int(weld_index)
        self._tare = 0.5 * beam_mass * GRAVITY
        self._beam_mass = float(beam_mass)
        self._rng = rng
        self._sig = (float(position_noise), float(velocity_noise), float(force_noise))
        self._dropouts = [(float(a), float(b)) for a, b in dropouts]
        self._in_state = self.DeclareVectorInputPort("rig_state", 2)
        self._in_forces = self.DeclareAbstractInputPort("reaction_forces",
                                                        AbstractValue.Make([SpatialForce()]))
        self._in_acc = self.DeclareVectorInputPort("rig_acceleration", 1)
        self._state = self.DeclareDiscreteState(3)
        self._filter = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("measurement", self._state)
        for i, name in enumerate(("position", "velocity", "wrist_force")):
            self.DeclareVectorOutputPort(name, 1, lambda c, o, i=i: o.SetAtIndex(
                0, c.get_discrete_state(self._state).GetAtIndex(i)))

    def set_initial_measurement(self, context, x0: float) -> None:
        """Sets the held sample to ``(x0, 0, 0)`` and the force filter to 0."""
        context.SetDiscreteState(int(self._state), [x0, 0.0, 0.0])
        context.SetDiscreteState(int(self._filter), [0.0])

    def _update(self, context, discrete_state):
        xs = self._in_state.Eval(context)
        rz = self._in_forces.Eval(context)[self._weld].translational()[2]
        t = context.get_time()
        noise = self._rng.standard_normal(3)
        f_prev = context.get_discrete_state(self._filter).GetAtIndex(0)
        raw = -rz + self._tare + self._sig[2] * noise[2]
        if self._comp:
            raw += self._beam_mass * self._in_acc.Eval(context)[0]
        f = f_prev + self._beta * (raw - f_prev)
        out = f
        for a, b in self._dropouts:
            if a <= t < b:
                f, out = f_prev, np.nan
                break
        discrete_state.get_mutable_vector(self._filter).SetAtIndex(0, f)
        m = discrete_state.get_mutable_vector(self._state)
        m.SetAtIndex(0, xs[0] + self._sig[0] * noise[0])
        m.SetAtIndex(1, xs[1] + self._sig[1] * noise[1])
        m.SetAtIndex(2, out)


class GMRAdmittanceController(LeafSystem):
    """Eqs. (2)-(4): GMR targets from ``(x, xd, F)`` integrated to the reference velocity.

    Every period: ``xd_hat = E[xd | x, F]``, ``x_hat = E[x | xd, F]`` (GMR, eqs. (2)-(3)),
    ``xdd* = kp (x_hat - x) + kv (xd_hat - xd)`` (eq. (4)), ``xd* += dt xdd*`` (see
    :class:`lfd_drake.learning.lifting.AdmittanceLaw` for limits, guard and fault policy).
    ``x_ref`` (for the inner PD loop) integrates ``xd*`` and is kept within ``x_ref_window``
    of the measured height (anti-windup).

    .. pydrake_system::

        name: GMRAdmittanceController
        input_ports:
        - position
        - velocity
        - wrist_force
        output_ports:
        - reference_velocity
        - desired_state
        - role_split
        - log_likelihood
        - fault
        - guard_alpha
        - targets
        - law_state

    ``role_split`` is ``[p_leader, p_follower]``, the summed responsibilities of the
    components learned while the robot led / followed; ``fault`` is 1 while the last force
    sample was not finite; ``targets`` is ``[xd_hat, x_hat]``; ``law_state`` is the whole
    :attr:`~lfd_drake.learning.lifting.AdmittanceLaw.STATE` vector (for logging).

    Cost: ``desired_state`` (read by the plant every step) and ``law_state`` are state
    output ports, computed without calling back into Python; the two discrete-state groups
    (the law's state and ``[x_ref, xd*]``) are written in place by the update.

    Args:
        model: Fitted :class:`~lfd_drake.learning.lifting.LiftingGMR`.
        params: :class:`~lfd_drake.learning.lifting.AdmittanceParams` (``dt`` is the period).
        x0: Initial height (initial ``x_ref``).
        hmm: Optional ``(startprob, transmat)``: HMM forward-variable weights.
        x_ref_window: Anti-windup bound on ``|x_ref - x|`` (m).
    """

    def __init__(self, model: LiftingGMR, params: AdmittanceParams, x0: float = 0.8, hmm=None,
                 x_ref_window: float = 0.03):
        super().__init__()
        if not isinstance(model, LiftingGMR):
            raise TypeError(f"model must be a LiftingGMR, got {type(model).__name__}")
        self.law = AdmittanceLaw(model, params, hmm=hmm)
        self._window = float(x_ref_window)
        self._dt = float(params.dt)
        self._in = [self.DeclareVectorInputPort(name, 1)
                    for name in ("position", "velocity", "wrist_force")]
        self._state = self.DeclareDiscreteState(self.law.initial_state())
        self._desired = self.DeclareDiscreteState(np.array([x0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(params.dt, 0.0, self._update)
        st = self._state
        get = lambda c: c.get_discrete_state(st).value()  # noqa: E731
        self.DeclareVectorOutputPort("reference_velocity", 1,
                                     lambda c, o: o.SetAtIndex(0, get(c)[0]))
        self.DeclareStateOutputPort("desired_state", self._desired)
        self.DeclareVectorOutputPort("role_split", 2,
                                     lambda c, o: o.SetFromVector([get(c)[2], 1 - get(c)[2]]))
        self.DeclareVectorOutputPort("log_likelihood", 1,
                                     lambda c, o: o.SetAtIndex(0, get(c)[3]))
        self.DeclareVectorOutputPort("fault", 1, lambda c, o: o.SetAtIndex(0, get(c)[1]))
        self.DeclareVectorOutputPort("guard_alpha", 1, lambda c, o: o.SetAtIndex(0, get(c)[4]))
        self.DeclareVectorOutputPort("targets", 2,
                                     lambda c, o: o.SetFromVector([get(c)[5], get(c)[6]]))
        self.DeclareStateOutputPort("law_state", self._state)

    def set_initial_height(self, context, x0: float) -> None:
        """Sets ``x_ref`` (and resets the law) in this system's ``context``."""
        context.SetDiscreteState(int(self._state), self.law.initial_state())
        context.SetDiscreteState(int(self._desired), [x0, 0.0])

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).value()
        x = self._in[0].Eval(context)[0]
        xd = self._in[1].Eval(context)[0]
        f = self._in[2].Eval(context)[0]
        new = self.law.step(s, x, xd, f)
        x_ref = context.get_discrete_state(self._desired).GetAtIndex(0) + self._dt * new[0]
        if np.isfinite(x):
            lo, hi = x - self._window, x + self._window
            x_ref = lo if x_ref < lo else (hi if x_ref > hi else x_ref)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)
        d = discrete_state.get_mutable_vector(self._desired)
        d.SetAtIndex(0, x_ref)
        d.SetAtIndex(1, new[0])


class LiftPartner(LeafSystem):
    """A simulated person at the human end of the beam (see
    :func:`lfd_drake.learning.lifting.partner_force`).

    Applied vertical force = weight support ``(m_beam/2 + m_hand) g`` + interaction force +
    tremor (Gaussian, ``params.tremor``), updated every ``period`` and applied to the hand
    body through ``ExternallyAppliedSpatialForce``. ``interaction_force`` (without the
    support) is a state output port; ``spatial_forces`` depends only on that state, so the
    plant's once-per-step read recomputes it only after an update, refilling one
    preallocated force object.

    .. pydrake_system::

        name: LiftPartner
        input_ports:
        - rig_state
        output_ports:
        - spatial_forces
        - interaction_force

    Args:
        params: :class:`~lfd_drake.learning.lifting.PartnerParams`.
        hand_body_index: Body the force acts on.
        support: Weight support (N).
        x_start: Start height of the lift (m).
        rng: ``numpy.random.Generator`` (tremor).
        period: Update period (s).
    """

    def __init__(self, params: PartnerParams, hand_body_index, support: float, x_start: float,
                 rng: np.random.Generator, period: float = 0.005):
        super().__init__()
        if not isinstance(params, PartnerParams):
            raise TypeError(f"params must be PartnerParams, got {type(params).__name__}")
        self.params = params
        self._body = hand_body_index
        self._support = float(support)
        self._x_start = float(x_start)
        self._rng = rng
        self._in = self.DeclareVectorInputPort("rig_state", 2)
        self._force = self.DeclareDiscreteState(1)
        self._memory = self.DeclareDiscreteState(np.array([-1.0, np.nan, np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        # One force object, refilled by _calc_forces (the body and point never change).
        self._applied = ExternallyAppliedSpatialForce()
        self._applied.body_index = self._body
        self._applied.p_BoBq_B = np.zeros(3)
        self._zero3 = np.zeros(3)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_forces, prerequisites_of_calc={self.discrete_state_ticket(self._force)})
        self.DeclareStateOutputPort("interaction_force", self._force)

    def _update(self, context, discrete_state):
        xs = self._in.Eval(context)
        mem = context.get_discrete_state(self._memory).value()
        f, mem = partner_force(self.params, mem, context.get_time(), xs[0], xs[1],
                               self._x_start)
        f += self.params.tremor * self._rng.normal()
        discrete_state.get_mutable_vector(self._force).SetAtIndex(0, f)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(mem)

    def _calc_forces(self, context, output):
        f = context.get_discrete_state(self._force).GetAtIndex(0) + self._support
        self._applied.F_Bq_W = SpatialForce(self._zero3, np.array([0.0, 0.0, f]))
        output.set_value([self._applied])


class TeleopTeacher(LeafSystem):
    """The teacher on the haptic device, bilaterally coupled to the robot (2-channel).

    Channel 1: device position/velocity -> robot desired state ``[x0 + q_d, v_d]``.
    Channel 2: ``0.3 F`` (the scaled wrist force) pushes the device. The teacher's hand on
    the device applies, as *leader*, an impedance ``K_t (q_p - q_d) + B_t (v_p - v_d)``
    towards a minimum-jerk plan of ``lift`` in ``duration`` starting at ``delay``, and as
    *follower* (eyes closed) a pure damping ``-B_f v_d``, so the robot moves at
    ``~0.3 F / B_f`` -- an admittance felt through the device.

    .. pydrake_system::

        name: TeleopTeacher
        input_ports:
        - device_state
        - wrist_force
        output_ports:
        - generalized_force
        - desired_state

    Args:
        lead: Teacher leads (True) or follows (False).
        x0: Robot height at device position 0.
        nv: Number of plant velocities; ``device_v_index`` is the device's.
        stiffness, damping, follower_damping, duration, lift, delay: Teacher parameters.
        rng: Generator for the teacher's hand tremor (``tremor`` N).
        period: Update period (s).
    """

    def __init__(self, lead: bool, x0: float, nv: int, device_v_index: int,
                 rng: np.random.Generator, stiffness: float = 60.0, damping: float = 12.0,
                 follower_damping: float = 9.0, duration: float = 2.0, lift: float = 0.3,
                 delay: float = 0.3, tremor: float = 0.05, period: float = 0.005):
        super().__init__()
        self.lead = bool(lead)
        self._x0 = float(x0)
        self._nv, self._iv = int(nv), int(device_v_index)
        self._k, self._b, self._bf = stiffness, damping, follower_damping
        self._dur, self._lift, self._delay = duration, lift, delay
        self._rng, self._tremor = rng, tremor
        self.DeclareVectorInputPort("device_state", 2)
        self.DeclareVectorInputPort("wrist_force", 1)
        self._state = self.DeclareDiscreteState(2)  # [device force, last good wrist force]
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("generalized_force", BasicVector(nv), self._calc_gf)
        self.DeclareVectorOutputPort("desired_state", 2, self._calc_desired)

    def _update(self, context, discrete_state):
        q, v = self.get_input_port(0).Eval(context)
        f = self.get_input_port(1).Eval(context)[0]
        s = context.get_discrete_state(self._state).value()
        f = f if np.isfinite(f) else s[1]
        t = context.get_time()
        if self.lead:
            qp, vp = min_jerk(t, self._delay, self._dur, 0.0, self._lift)
            hand = self._k * (qp - q) + self._b * (vp - v)
        else:
            hand = -self._bf * v
        hand += self._tremor * self._rng.normal()
        discrete_state.set_value(self._state, [hand + FORCE_SCALE * f, f])

    def _calc_gf(self, context, output):
        g = np.zeros(self._nv)
        g[self._iv] = context.get_discrete_state(self._state).GetAtIndex(0)
        output.SetFromVector(g)

    def _calc_desired(self, context, output):
        q, v = self.get_input_port(0).Eval(context)
        output.SetFromVector([self._x0 + q, v])


# ------------------------------------------------------------------------ partner figure
#: Fraction of the arm's reach at which the partner holds the beam end at the start height
#: (a slightly bent elbow); see :func:`add_partner_figure`.
PARTNER_START_REACH = 0.95
#: Arm of the drawn partner that holds the beam end.
PARTNER_ARM = "right"


def partner_arm_ik(forward: float, up: float, l_upper: float, l_lower: float,
                   elbow_max: float = 2.5) -> tuple[float, float, bool]:
    """Planar two-link IK of a human arm in its shoulder's sagittal plane.

    The arm is modelled as the upper arm (``l_upper``, shoulder to elbow) and the lower arm
    (``l_lower``, elbow to the palm centre, wrist straight). Angles follow
    :func:`lfd_drake.systems.models.human_sdf`: ``shoulder_flex`` is measured from the
    hanging arm (pointing down) towards the front, ``elbow`` is the flexion of the lower arm
    relative to the upper arm, so the palm is at
    ``l_upper (sin q1, -cos q1) + l_lower (sin(q1 + q2), -cos(q1 + q2))`` in (forward, up)
    coordinates from the shoulder. Of the two solutions the one with positive elbow flexion
    (elbow pointing down and back) is taken. A target farther than the reach
    ``l_upper + l_lower`` gives the straight arm pointing at it; one closer than the
    distance reachable with ``elbow_max`` of flexion gives the arm at ``elbow_max``, pointing
    at it.

    Args:
        forward: Target in front of the shoulder (m).
        up: Target above the shoulder (m).
        l_upper: Shoulder-to-elbow length (m).
        l_lower: Elbow-to-palm-centre length (m).
        elbow_max: Upper limit of the elbow flexion (rad).

    Returns:
        ``(shoulder_flex, elbow, reachable)``.
    """
    d = float(np.hypot(forward, up))
    reach = l_upper + l_lower
    d_min = float(np.sqrt(l_upper**2 + l_lower**2 + 2 * l_upper * l_lower * np.cos(elbow_max)))
    reachable = d_min <= d <= reach
    if d >= reach:
        q2 = 0.0
    elif d <= d_min:
        q2 = float(elbow_max)
    else:
        c2 = (d**2 - l_upper**2 - l_lower**2) / (2 * l_upper * l_lower)
        q2 = float(np.arccos(np.clip(c2, -1.0, 1.0)))
    alpha = float(np.arctan2(forward, -up))  # direction of the target, from "down" to the front
    q1 = alpha - float(np.arctan2(l_lower * np.sin(q2), l_upper + l_lower * np.cos(q2)))
    return q1, q2, reachable


class PartnerFigure(LeafSystem):
    """Poses the drawn partner so its hand holds the beam's ``end_human`` frame.

    Input ``body_poses`` (the simulated plant's body poses); output ``positions`` (the
    positions of the visual plant: fixed planar base, the holding arm's ``shoulder_flex`` and
    ``elbow`` from :func:`partner_arm_ik`, all other joints at zero). Stateless: it only
    reads the simulated plant, so it changes nothing of the simulation.
    """

    def __init__(self, figure: dict):
        super().__init__()
        self._f = figure
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareVectorOutputPort("positions", figure["q0"].size, self._calc)

    def positions_for(self, p_WE) -> np.ndarray:
        """Visual-plant positions that put the hand at the world point ``p_WE``."""
        f = self._f
        d = np.asarray(p_WE, dtype=float) - f["p_WS"]
        q1, q2, _ = partner_arm_ik(float(d @ f["forward_W"]), float(d[2]), f["l_upper"],
                                   f["l_lower"])
        q = f["q0"].copy()
        q[f["i_flex"]], q[f["i_elbow"]] = q1, q2
        return q

    def _calc(self, context, output):
        X_WB = self.get_input_port(0).Eval(context)[self._f["beam_body_index"]]
        output.SetFromVector(self.positions_for(X_WB @ self._f["p_BE"]))


def add_partner_figure(builder, h: dict, height_m: float, x0: float = 0.8) -> dict:
    """Draws a human partner (:func:`~lfd_drake.systems.models.add_human`) holding the beam.

    Visual only: the human lives in its own continuous :class:`MultibodyPlant` that is never
    simulated -- it is only a geometry source of the scene graph, posed by
    :class:`PartnerFigure` through a ``MultibodyPositionToGeometryPose`` -- and its proximity
    roles are removed, so it adds no dynamics, no contact and no force to the simulated
    plant. The person stands beyond the beam's human end facing the robot (yaw pi), with the
    holding arm's shoulder in the vertical plane of the beam; the standing distance puts the
    beam end at :data:`PARTNER_START_REACH` of the arm's reach at the start height ``x0``
    (but at least the chest depth plus 5 cm in front of the shoulder). The figure stands
    upright (no knees or trunk flexion), so a person much taller than 1.75 m cannot reach the
    0.8 m start height: the arm then points straight down-forward at the beam end, the palm a
    few centimetres above it, until the lift brings the end within reach.

    Args:
        builder: The builder of :func:`build_lift_plant` (not yet built).
        h: The dict returned by :func:`build_lift_plant`.
        height_m: Body height of the drawn person (m, within [1.40, 2.10]).
        x0: Start height of the gripper (m), for the standing distance.

    Returns:
        dict with ``plant`` (the visual plant), ``instance``, ``figure`` (the
        :class:`PartnerFigure`) and ``to_pose``.
    """
    from pydrake.geometry import Role
    from pydrake.math import RollPitchYaw
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.rendering import MultibodyPositionToGeometryPose

    from lfd_drake.systems.models import HUMAN_LENGTH_RATIOS, add_human

    plant, scene_graph, beam = h["plant"], h["scene_graph"], h["beam"]
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, h["rig"], [x0])
    end = plant.GetFrameByName("end_human", beam)
    p_WE0 = end.CalcPoseInWorld(ctx).translation()
    r = HUMAN_LENGTH_RATIOS
    l_upper = r["upper_arm"] * height_m
    l_lower = (r["forearm"] + 0.5 * r["hand"]) * height_m
    sh_z = r["shoulder_height"] * height_m
    sh_y = r["shoulder_width"] * height_m / 2
    drop = sh_z - p_WE0[2]
    reach = PARTNER_START_REACH * (l_upper + l_lower)
    ahead = max(float(np.sqrt(max(reach**2 - drop**2, 0.0))), 0.06 * height_m + 0.05)
    side = 1.0 if PARTNER_ARM == "left" else -1.0  # shoulder's y in the person's frame
    # Facing -x (yaw pi), the person's own +y is the world's -y.
    base = np.array([p_WE0[0] + ahead, p_WE0[1] + side * sh_y])
    vis = MultibodyPlant(0.0)
    vis.set_name("partner_figure_plant")
    vis.RegisterAsSourceForSceneGraph(scene_graph)
    inst = add_human(vis, height_m, instance_name="partner_figure",
                     X_WB=RigidTransform(RollPitchYaw(0, 0, np.pi), [*base, 0.0]))
    vis.Finalize()
    for b in vis.GetBodyIndices(inst):
        for g in vis.GetCollisionGeometriesForBody(vis.get_body(b)):
            scene_graph.RemoveRole(vis.get_source_id(), g, Role.kProximity)
    vctx = vis.CreateDefaultContext()
    q0 = vis.GetPositions(vctx)
    flex = vis.GetJointByName(f"{PARTNER_ARM}_shoulder_flex", inst)
    elbow = vis.GetJointByName(f"{PARTNER_ARM}_elbow", inst)
    p_WS = flex.frame_on_parent().CalcPoseInWorld(vctx).translation()
    figure = {"q0": q0, "i_flex": flex.position_start(), "i_elbow": elbow.position_start(),
              "p_WS": p_WS, "forward_W": np.array([-1.0, 0.0, 0.0]), "l_upper": l_upper,
              "l_lower": l_lower, "beam_body_index": int(plant.GetBodyByName("beam", beam).index()),
              "p_BE": end.GetFixedPoseInBodyFrame().translation()}
    fig = builder.AddNamedSystem("partner_figure", PartnerFigure(figure))
    to_pose = builder.AddNamedSystem("partner_figure_pose", MultibodyPositionToGeometryPose(vis))
    builder.Connect(plant.get_body_poses_output_port(), fig.get_input_port(0))
    builder.Connect(fig.get_output_port(0), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(),
                    scene_graph.get_source_pose_port(vis.get_source_id()))
    return {"plant": vis, "instance": inst, "figure": fig, "to_pose": to_pose,
            "hand_frame": vis.GetFrameByName(f"{PARTNER_ARM}_hand_frame", inst)}
