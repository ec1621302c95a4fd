"""Grasp decisions of the hand-over scene, the damping of a held bag and the gravity
compensation of its plant.

:class:`GraspSupervisor` decides, from the plant state, whether the robot's and the user's
grasp constraints (ball constraints at the bag's grip post, see
:func:`~lfd_drake.systems.stations.handover.MakeHandoverStation`) are active;
:class:`GraspDamper` applies the rotational friction of a hand (or of pads) closed on the
post, which the frictionless ball constraint lacks; :class:`GravityCompensation` feeds
``-tau_g(q)`` of every actuated joint into the plant's actuation input (added to the PD
torques before the effort clamp).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

__all__ = ["GraspDamper", "GraspSupervisor", "GravityCompensation"]


class GraspSupervisor(LeafSystem):
    """Which grasp holds the bag, decided every ``period`` from the plant state.

    * robot: active while the right gripper is commanded closed, its fingers are stopped by
      the post (the finger position is inside ``stall_range_m``: they closed *on*
      something thin, not on air -- fully closed -- nor are they still open) and the bag's
      ``robot_grip`` point lies between the pads
      (within ``robot_tol_m`` of the pad frame). It releases when the gripper is commanded
      open. This is the measured-contact rule of the grasp: a ball constraint, switched on
      only while the fingers close on the handle, never a teleport.
    * user: active while the user's hand grips (``user_grip_command``) and, to start, its
      palm is within ``user_tol_m`` of the bag's ``user_grip`` point; it stays active while
      the hand grips.

    .. pydrake_system::

        name: GraspSupervisor
        input_ports:
        - plant_state
        - robot_grip_command
        - user_grip_command
        output_ports:
        - grasp_status

    ``grasp_status`` is ``[robot_holds, user_holds]`` (0/1). A NaN command counts as open.

    Args:
        plant: The finalized station plant (kept referenced).
        pad_frame: The gripper's pad frame (grasp centre).
        finger_joint: The gripper's prismatic joint (half opening).
        robot_grip, user_grip: The bag's grip frames.
        palm_frame: The user's palm frame.
        user_holds_initially: Initial user grasp.
        period: Update period.
    """

    def __init__(self, plant, pad_frame, finger_joint, robot_grip, user_grip, palm_frame, *,
                 stall_range_m=(0.0015, 0.008), user_holds_initially: bool = True,
                 period: float = 0.01, robot_tol_m: float = 0.03, user_tol_m: float = 0.05):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._frames = (pad_frame, robot_grip, palm_frame, user_grip)
        self._finger = finger_joint
        self._stall = (float(stall_range_m[0]), float(stall_range_m[1]))
        self._tol = (float(robot_tol_m), float(user_tol_m))
        nx = plant.num_positions() + plant.num_velocities()
        self._x = self.DeclareVectorInputPort("plant_state", nx)
        self._rc = self.DeclareVectorInputPort("robot_grip_command", 1)
        self._uc = self.DeclareVectorInputPort("user_grip_command", 1)
        self._s = self.DeclareDiscreteState(np.array([0.0, float(user_holds_initially)]))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.DeclareStateOutputPort("grasp_status", self._s)

    def distances(self, x) -> tuple[float, float, float]:
        """``(|pad - robot_grip|, |palm - user_grip|, finger position)`` at state ``x``."""
        self._plant.SetPositionsAndVelocities(self._ctx, x)
        p = [f.CalcPoseInWorld(self._ctx).translation() for f in self._frames]
        return (float(np.linalg.norm(p[0] - p[1])), float(np.linalg.norm(p[2] - p[3])),
                float(self._finger.GetOnePosition(self._ctx)))

    def _update(self, context, discrete_state):
        robot, user = context.get_discrete_state(self._s).get_value()
        rc = float(self._rc.Eval(context)[0])
        uc = float(self._uc.Eval(context)[0])
        closed = np.isfinite(rc) and rc > 0.5
        grips = np.isfinite(uc) and uc > 0.5
        d_robot, d_user, finger = self.distances(self._x.Eval(context))
        tol_r, tol_u = self._tol
        on_post = self._stall[0] < finger < self._stall[1]
        robot = 1.0 if closed and (robot > 0.5 or (on_post and d_robot < tol_r)) else 0.0
        user = 1.0 if grips and (user > 0.5 or d_user < tol_u) else 0.0
        discrete_state.get_mutable_vector(self._s).SetFromVector([robot, user])
        return EventStatus.Succeeded()


class GraspDamper(LeafSystem):
    """Rotational damping between the bag and whatever holds it.

    A ball constraint is a frictionless pivot: a bag hanging from it swings freely after
    every motion of the holder (measured: 15-60 deg of tilt while the user held it out,
    so the post below the palm moved 3-5 cm and the gripper's pads missed it). A hand
    closed round the post, or pads squeezing it, resist its rotation; this system applies
    ``tau = -c (omega_bag - omega_holder)`` to the bag and ``-tau`` to the holder's body for
    each active grasp (``grasp_status``), as pure torques. ``c`` defaults to half the
    critical damping of the 1.8 kg bag about its grip (``2 sqrt(m g l I)`` = 1.7 N m s /
    rad with l = 0.26 m, I = 0.16 kg m^2), so a swing decays within about one period
    (1.2 s) instead of persisting. Direct feedthrough from the plant state, which does
    not depend on the applied forces (discrete plant), so no loop.

    .. pydrake_system::

        name: GraspDamper
        input_ports:
        - plant_state
        - grasp_status
        output_ports:
        - spatial_forces

    Args:
        plant: The finalized plant (kept referenced).
        bag: The bag's body.
        holders: ``(robot body, user body)``: the bodies of the two grasps, in
            ``grasp_status`` order.
        damping: ``c`` (N m s / rad).
    """

    def __init__(self, plant, bag, holders, damping: float = 0.85):
        super().__init__()
        if not damping >= 0:
            raise ValueError(f"damping must be >= 0, got {damping!r}")
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._bag = bag
        self._holders = tuple(holders)
        self._c = float(damping)
        self._x = self.DeclareVectorInputPort("plant_state",
                                              plant.num_positions() + plant.num_velocities())
        self._grasp = self.DeclareVectorInputPort("grasp_status", 2)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc)

    def torque(self, x, grasp) -> list[tuple[object, np.ndarray]]:
        """``[(body, torque_W)]`` at state ``x`` for the grasps active in ``grasp``."""
        holding = [b for b, g in zip(self._holders, grasp, strict=True)
                   if np.isfinite(g) and g > 0.5]
        if not holding or self._c == 0.0:
            return []
        self._plant.SetPositionsAndVelocities(self._ctx, x)
        w_bag = self._bag.EvalSpatialVelocityInWorld(self._ctx).rotational()
        out, total = [], np.zeros(3)
        for body in holding:
            tau = -self._c * (w_bag - body.EvalSpatialVelocityInWorld(self._ctx).rotational())
            total += tau
            out.append((body, -tau))
        out.append((self._bag, total))
        return out

    def _calc(self, context, output):
        forces = []
        for body, tau in self.torque(self._x.Eval(context), self._grasp.Eval(context)):
            f = ExternallyAppliedSpatialForce()
            f.body_index = body.index()
            f.p_BoBq_B = np.zeros(3)
            f.F_Bq_W = SpatialForce(np.asarray(tau, dtype=float), np.zeros(3))
            forces.append(f)
        output.set_value(forces)


class GravityCompensation(LeafSystem):
    """``u = -tau_g(q)`` for every actuator of the plant (robot and human joints alike).

    Evaluated on a private context of the same plant with the free bag parked far below
    (the controllers know the arms, not the load). Direct feedthrough from the plant state,
    which itself does not depend on the actuation input (discrete plant), so no loop.

    .. pydrake_system::

        name: GravityCompensation
        input_ports:
        - plant_state
        output_ports:
        - actuation

    Args:
        plant: The finalized plant (kept referenced).
        park_body: Free body to park (the bag), or None.
    """

    def __init__(self, plant, park_body=None):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._nq = plant.num_positions()
        self._park = park_body
        self._v_idx = np.array([plant.get_joint_actuator(a).joint().velocity_start()
                                for a in plant.GetJointActuatorIndices()])
        self._x = self.DeclareVectorInputPort("plant_state",
                                              self._nq + plant.num_velocities())
        self.DeclareVectorOutputPort("actuation", BasicVector(plant.num_actuators()),
                                     self._calc)

    def _calc(self, context, output):
        x = self._x.Eval(context)
        self._plant.SetPositions(self._ctx, x[:self._nq])
        if self._park is not None:
            self._plant.SetFreeBodyPose(self._ctx, self._park, RigidTransform([0, 0, -50.0]))
        tau = self._plant.CalcGravityGeneralizedForces(self._ctx)
        output.SetFromVector(-tau[self._v_idx])
