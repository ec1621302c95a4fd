"""Drake wrappers of the lifting task's people: the simulated partner
(:class:`LiftPartner`, behaviour from :mod:`lfd_drake.partners.lift_partner`), the teacher on
the haptic device (:class:`TeleopTeacher`) and, for recordings only, the drawn partner
(:func:`add_partner_figure`, :class:`PartnerFigure`, :func:`partner_arm_ik`).

* :class:`LiftPartner` -- a simulated person applying a vertical force at the human end.
* :class:`TeleopTeacher` -- the teacher on the haptic device, bilateral velocity-force
  coupling (device velocity -> robot reference; 0.3 x wrist force -> device).
* :func:`add_partner_figure` -- a visual human (own, never simulated plant) whose arm
  follows the beam end by the planar IK :func:`partner_arm_ik`.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

from lfd_drake.partners.lift_partner import PartnerParams, initial_memory, partner_force
from lfd_drake.partners.trajectories import min_jerk_scalar
from lfd_drake.systems.rng_state import GeneratorState

__all__ = ["LiftPartner", "TeleopTeacher", "FORCE_SCALE", "PARTNER_START_REACH",
           "PARTNER_ARM", "partner_arm_ik", "PartnerFigure", "add_partner_figure"]

#: Bilateral coupling force scale (Sec. II.B of the paper).
FORCE_SCALE = 0.3


def _draw_normal(system, context, discrete_state) -> float:
    """One standard normal draw from ``system``'s own generator, whose state is the
    discrete-state group ``system._rng`` (read from ``context``, written to
    ``discrete_state``)."""
    value = system._gen.load(context.get_discrete_state(system._rng).value()).normal()
    discrete_state.get_mutable_vector(system._rng).SetFromVector(system._gen.dump())
    return value


class LiftPartner(LeafSystem):
    """A simulated person at the human end of the beam (see
    :func:`lfd_drake.partners.lift_partner.partner_force`).

    Applied vertical force = weight support ``(m_beam/2 + m_hand) g`` + interaction force +
    tremor (Gaussian, ``params.tremor``), updated every ``period`` and applied to the hand
    body through ``ExternallyAppliedSpatialForce``. ``interaction_force`` (without the
    support) is a state output port; the memory of :func:`~lfd_drake.partners.lift_partner.
    partner_force` and the tremor generator's state are discrete state; ``spatial_forces``
    depends only on that state, so the plant's once-per-step read recomputes it only after
    an update.

    .. pydrake_system::

        name: LiftPartner
        input_ports:
        - rig_state
        output_ports:
        - spatial_forces
        - interaction_force

    Args:
        params: :class:`~lfd_drake.partners.lift_partner.PartnerParams`.
        hand_body_index: Body the force acts on.
        support: Weight support (N).
        x_start: Start height of the lift (m).
        rng: This partner's ``numpy.random.Generator`` (tremor), e.g.
            ``lfd_drake.seeds.rng(seed, "partner")``; its state is copied into the Context.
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
        self._gen = GeneratorState()
        self._rng = self.DeclareDiscreteState(GeneratorState.pack(rng))
        self._in = self.DeclareVectorInputPort("rig_state", 2)
        self._force = self.DeclareDiscreteState(1)
        self._memory = self.DeclareDiscreteState(initial_memory())
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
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
        f += self.params.tremor * _draw_normal(self, context, discrete_state)
        discrete_state.get_mutable_vector(self._force).SetAtIndex(0, f)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(mem)

    def _calc_forces(self, context, output):
        f = context.get_discrete_state(self._force).GetAtIndex(0) + self._support
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self._body
        applied.p_BoBq_B = self._zero3
        applied.F_Bq_W = SpatialForce(self._zero3, np.array([0.0, 0.0, f]))
        output.set_value([applied])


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
        rng: The teacher's own generator for the hand tremor (``tremor`` N), e.g.
            ``lfd_drake.seeds.rng(seed, "teacher")``; its state is copied into the Context.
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
        self._tremor = tremor
        self._gen = GeneratorState()
        self._rng = self.DeclareDiscreteState(GeneratorState.pack(rng))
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
            qp, vp = min_jerk_scalar(t, self._delay, self._dur, 0.0, self._lift)
            hand = self._k * (qp - q) + self._b * (vp - v)
        else:
            hand = -self._bf * v
        hand += self._tremor * _draw_normal(self, context, discrete_state)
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
        builder: The builder of
            :func:`~lfd_drake.systems.stations.lift.build_lift_plant` (not yet built).
        h: The :class:`~lfd_drake.systems.stations.lift.LiftPlant` it returned.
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

    plant, scene_graph, beam = h.plant, h.scene_graph, h.beam
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, h.rig, [x0])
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
