"""The tutor as a Drake system: drives the human model's PD joints along a planned
:class:`~lfd_drake.partners.tutor.TutorScript` and holds objects by grasp constraints.

* **Arm IK** (:func:`solve_arm_ik`): the palm targets of the script are turned into joint
  targets of the human model's arm chain (shoulder flexion, abduction, rotation, elbow;
  the two wrist joints stay at 0, so the palm continues the forearm) by damped
  least-squares IK on the plant's own kinematics, warm-started along the script, with the
  joint limits clamped and a null-space pull towards a relaxed posture. The table of joint
  targets (100 Hz) is computed once, at construction: it is a constant of the system.
  Velocity targets are the finite differences of the table.
* **Grasp**: one ball constraint per (hand, object, grasp point) is declared on the plant
  (:func:`add_grasp_constraints`), all inactive. The system's periodic update decides per
  hand: while the script requests a grasp and the palm centre is within ``touch_tol_m`` of
  the object's grasp point, the hand holds the object; the hold ends at the scripted
  release. The decision lives in the system's discrete state (``grasp_state``);
  :func:`sync_grasp_constraints` copies it into the plant Context's constraint statuses,
  which the episode loop calls after every tutor period. A ball constraint transmits no
  moment, so the fingers' grip moment is modelled by an orientation PD on the held object
  (``spatial_forces``: a torque towards the scripted yaw with the object level, plus the
  gravity moment about the grasp point); its reaction on the hand is not applied.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from lfd_drake.partners.tutor import GRASP_POINTS, HANDS, OBJECTS, TutorScript

__all__ = ["ARM_JOINTS", "IK_RATE_HZ", "TutorPartner", "add_grasp_constraints",
           "solve_arm_ik", "sync_grasp_constraints"]

#: The arm joints the IK moves (per side); the wrist joints stay at 0.
ARM_JOINTS = ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow")
#: Rate of the precomputed joint-target table.
IK_RATE_HZ = 100.0
#: Relaxed posture the IK's null space is pulled to (flex, abd, rot, elbow), rad.
_RELAXED = np.array([0.4, 0.15, 0.0, 1.0])


def add_grasp_constraints(plant, human, bodies: dict) -> dict:
    """Declares the (inactive until synced) ball constraints palm <-> grasp point.

    Call before ``Finalize()``. One constraint per hand, object and grasp point of
    :data:`~lfd_drake.partners.tutor.GRASP_POINTS`: point P at the palm centre (the hand
    frame's origin in the hand body) and point Q at the grasp point in the object.

    Args:
        plant: The plant (not finalized; SAP solver).
        human: The human model instance.
        bodies: Object name -> body.

    Returns:
        ``{(hand, object, k): MultibodyConstraintId}``.
    """
    ids = {}
    for hand in HANDS:
        frame = plant.GetFrameByName(f"{hand}_hand_frame", human)
        body = frame.body()
        p_AP = frame.GetFixedPoseInBodyFrame().translation()
        for name in OBJECTS:
            for k, p_BQ in enumerate(GRASP_POINTS[name]):
                ids[(hand, name, k)] = plant.AddBallConstraint(body, p_AP, bodies[name],
                                                               np.asarray(p_BQ, float))
    return ids


def sync_grasp_constraints(tutor: TutorPartner, plant, plant_context, tutor_context) -> None:
    """Activates exactly the constraints of the grasps in ``tutor``'s ``grasp_state``."""
    held = tutor.held(tutor_context)
    for key, cid in tutor.constraint_ids.items():
        want = held.get(key[0]) == (key[1], key[2])
        if plant.GetConstraintActiveStatus(plant_context, cid) != want:
            plant.SetConstraintActiveStatus(plant_context, cid, want)


def solve_arm_ik(plant, context, human, hand: str, targets: np.ndarray,
                 iterations: int = 30, damping: float = 0.02,
                 tol_m: float = 5e-4) -> tuple[np.ndarray, np.ndarray]:
    """Damped least-squares IK of one arm along a sequence of palm targets.

    Args:
        plant: Finalized plant with the human.
        context: A private plant context holding the human's base pose (modified).
        human: The human model instance.
        hand: ``"right"`` or ``"left"``.
        targets: ``(T, 3)`` palm-centre targets in the world.
        iterations: Most DLS iterations per target (warm-started from the previous one).
        damping: DLS damping (m).
        tol_m: Stop when the palm is this close.

    Returns:
        ``(q, err)``: ``(T, 4)`` joint positions of :data:`ARM_JOINTS` and ``(T,)`` final
        palm errors (m; large where a target is out of reach).
    """
    joints = [plant.GetJointByName(f"{hand}_{j}", human) for j in ARM_JOINTS]
    qi = np.array([j.position_start() for j in joints])
    vi = np.array([j.velocity_start() for j in joints])
    lo = np.array([j.position_lower_limits()[0] for j in joints]) + 1e-3
    hi = np.array([j.position_upper_limits()[0] for j in joints]) - 1e-3
    frame = plant.GetFrameByName(f"{hand}_hand_frame", human)
    world = plant.world_frame()
    q_all = plant.GetPositions(context)
    q = np.clip(_RELAXED.copy(), lo, hi)
    out, errs = np.zeros((len(targets), 4)), np.zeros(len(targets))
    zero = np.zeros(3)
    for n, target in enumerate(np.asarray(targets, float)):
        for _ in range(iterations):
            q_all[qi] = q
            plant.SetPositions(context, q_all)
            p = frame.CalcPoseInWorld(context).translation()
            e = target - p
            if float(e @ e) < tol_m * tol_m:
                break
            J = plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kV, frame, zero, world, world)[:, vi]
            JJt = J @ J.T + damping**2 * np.eye(3)
            dq = J.T @ np.linalg.solve(JJt, e)
            # Null-space pull towards the relaxed posture.
            N = np.eye(4) - J.T @ np.linalg.solve(JJt, J)
            dq += 0.05 * N @ (_RELAXED - q)
            q = np.clip(q + dq, lo, hi)
        q_all[qi] = q
        plant.SetPositions(context, q_all)
        errs[n] = float(np.linalg.norm(target - frame.CalcPoseInWorld(context).translation()))
        out[n] = q
    return out, errs


class TutorPartner(LeafSystem):
    """The tutor: PD joint targets of the human model and grasp decisions (module docstring).

    .. pydrake_system::

        name: TutorPartner
        input_ports:
        - plant_state
        output_ports:
        - desired_state
        - spatial_forces
        - grasp_state

    ``desired_state`` is ``[q_d, v_d]`` over the human's actuators (actuator order): the
    planar base held at the standing pose, the arm joints from the IK table, the wrists at
    0. ``grasp_state`` is per hand (right, left) ``[object index or -1, grasp point index,
    yaw of the object at the grasp]``. ``plant_state`` is the plant's state output: the
    held objects' poses and velocities are read from their floating-joint entries, the palms
    by forward kinematics on a private context at the (100 Hz) grasp update only.

    Args:
        plant: The finalized plant (kept referenced; a private context is made for the IK).
        human: The human model instance (its base already at the standing pose by default).
        bodies: Object name -> body (of :data:`~lfd_drake.partners.tutor.OBJECTS`).
        script: The planned demonstration.
        constraint_ids: From :func:`add_grasp_constraints`.
        period: Update period of the grasp decision (s).
        touch_tol_m: Palm-to-grasp-point distance at which a requested grasp closes.
        grip_omega: Natural frequency of the orientation PD on a held object (rad/s).
    """

    def __init__(self, plant, human, bodies: dict, script: TutorScript, constraint_ids: dict,
                 *, period: float = 0.01, touch_tol_m: float = 0.03,
                 grip_omega: float = 25.0):
        super().__init__()
        if not isinstance(script, TutorScript):
            raise TypeError(f"script must be a TutorScript, got {type(script).__name__}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        self.script = script
        self.constraint_ids = dict(constraint_ids)
        self._plant = plant
        self._bodies = [bodies[n] for n in OBJECTS]
        self._nq = plant.num_positions()
        self._q_obj = [b.floating_positions_start() for b in self._bodies]
        self._v_obj = [self._nq + b.floating_velocities_start_in_v() for b in self._bodies]
        self._com = [np.asarray(b.default_com(), float) for b in self._bodies]
        self._human = human
        self._fk = plant.CreateDefaultContext()
        self._tol = float(touch_tol_m)
        self._omega = float(grip_omega)
        self._hand_frames = {h: plant.GetFrameByName(f"{h}_hand_frame", human) for h in HANDS}
        # Grip PD: rotational inertia about each grasp point (body frame); the torque is
        # I_Q (omega^2 err + 2 omega (w_ref - w)), critically damped on every axis.
        self._grip = {}
        ctx = plant.CreateDefaultContext()
        for name, body in zip(OBJECTS, self._bodies, strict=True):
            m = body.default_mass()
            I_com = body.default_rotational_inertia().CopyToFullMatrix3()
            for k, p in enumerate(GRASP_POINTS[name]):
                r = np.asarray(p, float) - body.default_com()
                I_p = I_com + m * (r @ r * np.eye(3) - np.outer(r, r))
                self._grip[(name, k)] = (I_p, m, np.asarray(p, float))
        # The IK table (a constant of the system).
        n_t = int(np.ceil(script.duration_s * IK_RATE_HZ)) + 2
        self._t = np.arange(n_t) / IK_RATE_HZ
        act = [plant.get_joint_actuator(i).joint() for i in plant.GetJointActuatorIndices(human)]
        q_def = plant.GetPositions(ctx)
        q0 = np.array([q_def[j.position_start()] for j in act])
        self._q_table = np.tile(q0, (n_t, 1))
        self.ik_error_m = {}
        col = {j.name(): c for c, j in enumerate(act)}
        for hand in HANDS:
            targets = np.array([script.palm_target(hand, t)[0] for t in self._t])
            q, err = solve_arm_ik(plant, ctx, human, hand, targets)
            for c, jn in enumerate(ARM_JOINTS):
                self._q_table[:, col[f"{hand}_{jn}"]] = q[:, c]
            self.ik_error_m[hand] = err
        self._v_table = np.gradient(self._q_table, 1.0 / IK_RATE_HZ, axis=0)
        self._v_table[-1] = 0.0
        self._n_act = len(act)
        self._q_index = np.array([j.position_start() for j in act])

        self._state_in = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._grasp = self.DeclareDiscreteState(np.array([-1.0, 0.0, 0.0] * len(HANDS)))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.DeclareVectorOutputPort("desired_state", 2 * self._n_act, self._calc_desired)
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_forces)
        self.DeclareStateOutputPort("grasp_state", self._grasp)

    # ------------------------------------------------------------------ helpers
    def set_initial_arm_positions(self, plant, plant_context) -> None:
        """Puts the human's actuated joints at the first joint targets (no start-up jump)."""
        q = plant.GetPositions(plant_context)
        q[self._q_index] = self._q_table[0]
        plant.SetPositions(plant_context, q)

    def held(self, context) -> dict:
        """Hand -> ``(object name, grasp point index)`` for the hands holding something."""
        g = context.get_discrete_state(self._grasp).value()
        out = {}
        for i, hand in enumerate(HANDS):
            if g[3 * i] >= 0:
                out[hand] = (OBJECTS[int(g[3 * i])], int(g[3 * i + 1]))
        return out

    def object_pose(self, x, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(R_WO, p_WO)`` of object ``n`` from the plant state ``x``."""
        i = self._q_obj[n]
        R = RotationMatrix(Quaternion(x[i:i + 4] / np.linalg.norm(x[i:i + 4]))).matrix()
        return R, np.asarray(x[i + 4:i + 7])

    def _update(self, context, discrete_state):
        t = context.get_time()
        x = self._state_in.Eval(context)
        g = context.get_discrete_state(self._grasp).value().copy()
        fk_done = False
        for i, hand in enumerate(HANDS):
            req = self.script.grasp_request(hand, t)
            cur = (OBJECTS[int(g[3 * i])], int(g[3 * i + 1])) if g[3 * i] >= 0 else None
            if cur is not None and cur != req:
                g[3 * i:3 * i + 3] = [-1.0, 0.0, 0.0]
                cur = None
            if cur is None and req is not None:
                obj, k = req
                R, p = self.object_pose(x, OBJECTS.index(obj))
                p_grasp = p + R @ np.asarray(GRASP_POINTS[obj][k], float)
                if not fk_done:
                    self._plant.SetPositions(self._fk, x[:self._nq])
                    fk_done = True
                palm = self._hand_frames[hand].CalcPoseInWorld(self._fk).translation()
                if np.linalg.norm(palm - p_grasp) < self._tol:
                    g[3 * i:3 * i + 3] = [OBJECTS.index(obj), k, np.arctan2(R[1, 0], R[0, 0])]
        discrete_state.get_mutable_vector(self._grasp).SetFromVector(g)

    def _calc_desired(self, context, output):
        t = context.get_time()
        s = t * IK_RATE_HZ
        i = int(min(max(np.floor(s), 0), len(self._t) - 2))
        a = min(max(s - i, 0.0), 1.0)
        q = (1 - a) * self._q_table[i] + a * self._q_table[i + 1]
        v = (1 - a) * self._v_table[i] + a * self._v_table[i + 1]
        if t > self._t[-1]:
            v = np.zeros_like(v)
        output.SetFromVector(np.concatenate([q, v]))

    def _calc_forces(self, context, output):
        g = context.get_discrete_state(self._grasp).value()
        t = context.get_time()
        x = self._state_in.Eval(context) if g[0] >= 0 or g[3] >= 0 else None
        forces = []
        for i in range(len(HANDS)):
            if g[3 * i] < 0:
                continue
            n = int(g[3 * i])
            name, k = OBJECTS[n], int(g[3 * i + 1])
            I, m, p_BQ = self._grip[(name, k)]
            R, _ = self.object_pose(x, n)
            w = np.asarray(x[self._v_obj[n]:self._v_obj[n] + 3])  # w_WO, world frame
            yaw, rate = self.script.object_yaw_target(name, t, float(g[3 * i + 2]))
            err = _rotation_vector(_rot_z(yaw) @ R.T)
            I_W = R @ I @ R.T  # inertia about the grasp point, world frame
            tau = I_W @ (self._omega**2 * err
                         + 2.0 * self._omega * (np.array([0.0, 0.0, rate]) - w))
            r_W = R @ (self._com[n] - p_BQ)
            tau += np.cross(-r_W, np.array([0.0, 0.0, -9.81 * m]))  # gravity moment about Q
            f = ExternallyAppliedSpatialForce()
            f.body_index = self._bodies[n].index()
            f.p_BoBq_B = np.zeros(3)
            f.F_Bq_W = SpatialForce(tau, np.zeros(3))
            forces.append(f)
        output.set_value(forces)


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """Axis times angle of rotation matrix ``R`` (angle in [0, pi])."""
    c = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    angle = float(np.arccos(c))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return np.zeros(3) if angle < 1e-6 else _pi_axis(R) * angle
    return v / s * angle


def _pi_axis(R: np.ndarray) -> np.ndarray:
    """Axis of a rotation by pi."""
    k = int(np.argmax(np.diag(R)))
    a = np.sqrt(max((R[k, k] + 1.0) / 2.0, 0.0))
    axis = (R[:, k] + np.eye(3)[k]) / 2.0 / a if a > 0 else np.eye(3)[k]
    return axis / np.linalg.norm(axis)
