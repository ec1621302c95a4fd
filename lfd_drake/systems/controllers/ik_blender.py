"""The IK blender of eq. (6)-(7): learned response and IK solution into Baxter joint targets.

Runs at the tracker rate (30 Hz, one IK solve per tick while a hand-over arm moves);
the plant's PD controllers (every plant step, 2 ms) track the rate-limited joint targets.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import SnoptSolver
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.handover.blend import BLEND_INFO, blend, blend_weight
from lfd_drake.learning.handover.sequencer import ARM_MODES
from lfd_drake.partners.performers import BAXTER_MIRROR, BAXTER_REST
from lfd_drake.systems.models import add_model
from lfd_drake.systems.sensors.skeleton_tracker import RATE_HZ

__all__ = ["ARM_JOINTS", "BLEND_INFO", "ArmIK", "IKBlender", "W_MODES", "approach_direction",
           "build_arm_ik", "palm_estimate", "solve_arm_ik_fresh"]

ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
#: ``eq7``: w = exp(-d/D); ``zero``: w = 0 (learned theta only); ``one``: w = 1 (IK only).
W_MODES = ("eq7", "zero", "one")
#: Palm centre beyond the wrist, as a fraction of the forearm (0.054 H / 0.146 H).
PALM_RATIO = 0.054 / 0.146


def palm_estimate(skeleton) -> np.ndarray:
    """The user's right palm from a tracked ``(21,)`` skeleton: the wrist extended along
    the forearm by :data:`PALM_RATIO` of its length (NaN when the arm is not tracked)."""
    s = np.asarray(skeleton, dtype=float).reshape(7, 3)
    wrist, elbow = s[6], s[5]
    return wrist + PALM_RATIO * (wrist - elbow)


def approach_direction(target) -> np.ndarray:
    """Unit horizontal direction from Baxter's right shoulder to ``target``."""
    t = np.asarray(target, dtype=float)
    horiz = np.array([t[0], t[1] + 0.26, 0.0])
    return horiz / max(np.linalg.norm(horiz), 1e-6)


class ArmIK:
    """The right arm's grasp IK (SNOPT), one program built once and re-solved.

    The program: joint limits as bounds; every joint but the right arm's fixed at 0; the
    pad frame within ``tol_m`` of the target (a :class:`PositionConstraint` whose bounds
    :meth:`solve` updates); the fingers' closing axis (pad y) within 0.1 rad of
    horizontal; the gripper's rear at most ``rear_up_rad`` above the pads and the approach
    (pad z) within 0.35 rad of the horizontal direction from the shoulder to the target
    (:func:`approach_direction`; this one constraint is replaced per solve, its vector
    depends on the target); the cost ``|q - seed|^2`` (coefficients updated per solve).
    :meth:`solve` sets every target-dependent part and the initial guess before each
    solve, so the result depends on ``(target, seed)`` alone -- the program is a
    workspace, not state -- and equals a program built afresh for the same inputs
    (:func:`build_arm_ik`; a test compares the two).

    Args:
        plant: The controller's finalized Baxter plant.
        pad: The right pad frame.
        arm_q: Plant position indices of the right arm's 7 joints.
        rear_up_rad: Bound of the gripper's rear above the pads.
        tol_m: Half-width of the position box.
    """

    def __init__(self, plant, pad, arm_q, *, rear_up_rad: float = 0.1, tol_m: float = 0.005):
        self._plant, self._pad, self._arm = plant, pad, np.asarray(arm_q)
        self._rear_up, self._tol = float(rear_up_rad), float(tol_m)
        self._solver = SnoptSolver()
        self._parts = build_arm_ik(plant, pad, self._arm, np.zeros(3), np.zeros(7),
                                   rear_up_rad=self._rear_up, tol_m=self._tol)

    def solve(self, target, seed) -> tuple[np.ndarray, bool]:
        """``(q_arm (7), success)`` for the pad at ``target``, seeded from ``seed``."""
        p = self._parts
        ik, prog, q = p["ik"], p["ik"].prog(), p["ik"].q()
        t = np.asarray(target, dtype=float)
        seed = np.asarray(seed, dtype=float)
        p["position"].evaluator().set_bounds(t - self._tol, t + self._tol)
        prog.RemoveConstraint(p["approach"])
        p["approach"] = ik.AddAngleBetweenVectorsConstraint(
            self._plant.world_frame(), approach_direction(t), self._pad, [0, 0, 1.0], 0.0,
            0.35)
        # |q - s|^2 = q'q - 2 s'q + s's (AddQuadraticErrorCost's Q = 2 I, b = -2 s)
        p["cost"].evaluator().UpdateCoefficients(2.0 * np.eye(7), -2.0 * seed,
                                                 float(seed @ seed))
        full = np.zeros(self._plant.num_positions())
        full[self._arm] = seed
        prog.SetInitialGuess(q, full)
        res = self._solver.Solve(prog)
        return res.GetSolution(q)[self._arm], bool(res.is_success())


def build_arm_ik(plant, pad, arm_q, target, seed, *, rear_up_rad: float = 0.1,
                 tol_m: float = 0.005) -> dict:
    """A fresh program of :class:`ArmIK` for ``(target, seed)``: ``{"ik", "position",
    "approach", "cost"}`` (the InverseKinematics and the bindings :meth:`ArmIK.solve`
    updates), the initial guess set from ``seed``."""
    ik = InverseKinematics(plant, with_joint_limits=True)
    q, prog = ik.q(), ik.prog()
    arm_q = np.asarray(arm_q)
    full = np.zeros(plant.num_positions())
    full[arm_q] = seed
    others = np.setdiff1d(np.arange(plant.num_positions()), arm_q)
    prog.AddBoundingBoxConstraint(full[others], full[others], q[others])
    t = np.asarray(target, dtype=float)
    position = ik.AddPositionConstraint(pad, np.zeros(3), plant.world_frame(), t - tol_m,
                                        t + tol_m)
    ik.AddAngleBetweenVectorsConstraint(plant.world_frame(), [0, 0, 1.0], pad, [0, 1.0, 0],
                                        np.pi / 2 - 0.1, np.pi / 2 + 0.1)
    # the gripper's rear (hand, gripper base) at most rear_up_rad above the pads: it
    # passes below the user's hand, which holds the post above the pads
    ik.AddAngleBetweenVectorsConstraint(plant.world_frame(), [0, 0, 1.0], pad, [0, 0, 1.0],
                                        np.pi / 2 - 0.35, np.pi / 2 + rear_up_rad)
    cost = prog.AddQuadraticErrorCost(np.eye(7), np.asarray(seed, dtype=float), q[arm_q])
    approach = ik.AddAngleBetweenVectorsConstraint(plant.world_frame(), approach_direction(t),
                                                   pad, [0, 0, 1.0], 0.0, 0.35)
    prog.SetInitialGuess(q, full)
    return {"ik": ik, "position": position, "approach": approach, "cost": cost}


def solve_arm_ik_fresh(plant, pad, arm_q, target, seed, *, rear_up_rad: float = 0.1,
                       tol_m: float = 0.005) -> tuple[np.ndarray, bool]:
    """The uncached path: builds :func:`build_arm_ik` for this one solve (reference of the
    tests and the benchmark's baseline)."""
    p = build_arm_ik(plant, pad, arm_q, target, seed, rear_up_rad=rear_up_rad, tol_m=tol_m)
    res = SnoptSolver().Solve(p["ik"].prog())
    return res.GetSolution(p["ik"].q())[np.asarray(arm_q)], bool(res.is_success())


class IKBlender(LeafSystem):
    """Eq. (6)-(7): ``theta* = phi w + theta (1 - w)``, ``w = exp(-d/D)``, per arm.

    Every tick (``rate_hz``):

    * ``theta``: the recogniser's ``response_theta`` (the human partner's arm angles of the
      recognised state), retargeted to Baxter
      (:class:`~lfd_drake.learning.handover.KeyPoseRetarget`); without a response the last
      one is held.
    * ``d``: the learned nearest-wrist distance of the recognised (behaviour, state)
      (:func:`~lfd_drake.learning.handover.nearest_wrist_distances`), ``w`` by eq. (7) (or
      fixed by ``w_mode``).
    * ``phi``: Drake ``InverseKinematics`` (SNOPT) for the right arm that puts the pad frame
      within 5 mm of the target -- the user's palm estimated from the tracked wrist and
      elbow (:func:`palm_estimate`, median of the last ``median_frames`` accepted frames; a
      frame more than ``gate_m`` from that median -- a joint that jumped when the bag
      occluded it -- is rejected and flagged as a fault, unless the jump persists for
      ``gate_reset_ticks`` ticks, when the user has really moved), lowered by
      ``grip_drop_m`` (the bag's grip points are that far apart) -- with the fingers'
      closing axis horizontal and the approach within 20 deg of horizontal, joint limits as
      bounds, the quadratic cost ``|q - seed|^2``, seeded from ``theta`` in ``blend`` mode
      (so the blend never mixes two IK branches) and from the last ``phi`` in ``ik`` mode
      (warm-started tracking).
    * per ``arm_mode`` of the sequencer (:data:`~lfd_drake.learning.handover.sequencer.
      ARM_MODES`): rest / hold (rest pose), blend (eq. (6)), ik (``phi``), scan (the scan
      behaviour's learned states in their learned order and dwell times, retargeted),
      retreat (after a give: the pad backs off ``retreat_m`` along the horizontal approach
      from the release point, so the open fingers slide off the post), pregrasp (before a
      take's approach: the IK solution for the target moved back ``pregrasp_m`` along the
      horizontal approach, the open fingertips clear of the post), wave
      (left arm: eq. (6) with ``phi = theta``: no IK for the wave, whose ``w <= 0.05``).
    * the target is clipped to the joint limits and moved towards at no more than
      ``velocity_fraction`` of each joint's velocity limit (the desired velocity is that
      rate), so commands respect position and velocity limits; efforts are clamped by the
      plant.

    Bad input: a NaN / lost wrist gives ``fault`` = 1, ``w = 0`` in blend mode and the last
    target in ik mode; an IK failure keeps the last feasible ``phi`` (``ik_ok`` = 0). The
    joint targets are always finite.

    .. pydrake_system::

        name: IKBlender
        input_ports:
        - sequencer_command
        - behaviour
        - state
        - response_theta
        - user_skeleton
        - plant_state
        output_ports:
        - baxter_desired_state
        - blend_info

    ``sequencer_command`` = ``[arm_mode index, gripper_closed, phase_time_s]``.
    ``blend_info``: :data:`BLEND_INFO` (``d`` = -1 without a recognised state).

    Args:
        station: :class:`~lfd_drake.systems.stations.handover.HandoverStationHandles`.
        retarget: The :class:`~lfd_drake.learning.handover.KeyPoseRetarget`.
        d_table: ``(M, N)`` learned nearest-wrist distances.
        scan: ``(thetas (K, 8), start_times_s (K,))`` of the scan response.
        D: Eq. (7)'s constant (m).
        w_mode: One of :data:`W_MODES`.
        rate_hz: Update rate.
    """

    def __init__(self, station, retarget, d_table, scan, *, D: float = 0.3,
                 w_mode: str = "eq7", rate_hz: float = RATE_HZ, grip_drop_m: float = 0.075,
                 median_frames: int = 9, velocity_fraction: float = 0.9,
                 target_tol_m: float = 0.02, retreat_m: float = 0.15,
                 rear_up_rad: float = 0.1, gate_m: float = 0.12, gate_reset_ticks: int = 45,
                 pregrasp_m: float = 0.10):
        super().__init__()
        if w_mode not in W_MODES:
            raise ValueError(f"w_mode must be one of {W_MODES}, got {w_mode!r}")
        self._st = station
        self._retarget = retarget
        self._d = np.asarray(d_table, dtype=float)
        self._scan_theta = np.asarray(scan[0], dtype=float)
        self._scan_t = np.asarray(scan[1], dtype=float)
        self._D, self._w_mode, self._dt = float(D), w_mode, 1.0 / rate_hz
        self._drop, self._K = float(grip_drop_m), int(median_frames)
        self._vfrac, self._tol = float(velocity_fraction), float(target_tol_m)
        self._retreat = float(retreat_m)
        self._pregrasp = float(pregrasp_m)
        self._rear_up = float(rear_up_rad)
        self._gate, self._gate_n = float(gate_m), int(gate_reset_ticks)
        lim = station.limits
        self._lo, self._hi, self._vmax = lim["lower"], lim["upper"], lim["velocity"]
        self._right = station.baxter_arm_actuators["right"]
        self._left = station.baxter_arm_actuators["left"]
        self._grip = station.gripper_actuators["right"]
        # The controller's own Baxter model for IK and forward kinematics.
        self._ik_plant = MultibodyPlant(0.0)
        add_model(self._ik_plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))
        self._ik_plant.Finalize()
        from lfd_drake.systems.stations.handover import BAXTER_LEFT_IDLE, grasp_frame_name
        self._pad = self._ik_plant.GetFrameByName(
            grasp_frame_name(self._ik_plant, self._ik_plant.GetModelInstanceByName("baxter")))
        self._ik_ctx = self._ik_plant.CreateDefaultContext()
        self._ik_right = np.array([self._ik_plant.GetJointByName(f"right_{j}").position_start()
                                   for j in ARM_JOINTS])
        self._arm_ik = ArmIK(self._ik_plant, self._pad, self._ik_right,
                             rear_up_rad=self._rear_up)
        n = len(station.baxter_q_index)
        q0 = np.zeros(n)
        q0[self._right], q0[self._left] = BAXTER_REST, BAXTER_LEFT_IDLE
        q0[self._grip] = self._hi[self._grip]
        q0[station.gripper_actuators["left"]] = self._hi[station.gripper_actuators["left"]]
        self._q_rest = q0
        self._cmd = self.DeclareVectorInputPort("sequencer_command", 3)
        self._beh = self.DeclareVectorInputPort("behaviour", 1)
        self._state_in = self.DeclareVectorInputPort("state", 1)
        self._theta = self.DeclareVectorInputPort("response_theta", 8)
        self._skel = self.DeclareVectorInputPort("user_skeleton", 21)
        plant = station.plant
        self._x = self.DeclareVectorInputPort("plant_state",
                                              plant.num_positions() + plant.num_velocities())
        self._s = self.DeclareAbstractState(AbstractValue.Make({
            "q": q0.copy(), "v": np.zeros(n), "phi": BAXTER_REST.copy(), "theta": None,
            "palms": [], "rejected": 0, "target": np.full(3, np.nan),
            "retreat": np.full(3, np.nan),
            "info": np.zeros(len(BLEND_INFO)),
            "ik_ms": []}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._dt, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._s)}
        self.DeclareVectorOutputPort("baxter_desired_state", 2 * n, self._out_x, tick)
        self.DeclareVectorOutputPort("blend_info", len(BLEND_INFO), self._out_info, tick)

    # ------------------------------------------------------------------ outputs
    def _out_x(self, context, output):
        s = context.get_abstract_state(self._s).get_value()
        output.SetFromVector(np.concatenate([s["q"], s["v"]]))

    def _out_info(self, context, output):
        output.SetFromVector(context.get_abstract_state(self._s).get_value()["info"])

    def ik_solve_ms(self, context) -> list[float]:
        """Wall times (ms) of the IK solves of the last ticks (at most 512; diagnostics,
        not an output)."""
        return list(context.get_abstract_state(self._s).get_value()["ik_ms"])

    # ------------------------------------------------------------------- IK
    def solve_ik(self, target, seed) -> tuple[np.ndarray, bool]:
        """Right-arm joints putting the pad frame at ``target`` (see the class docstring),
        seeded (initial guess and cost) from ``seed`` (7); ``(q, success)``. Solves the
        program built once at construction (:class:`ArmIK`)."""
        return self._arm_ik.solve(target, seed)

    @staticmethod
    def approach_direction(target) -> np.ndarray:
        """Unit horizontal direction from Baxter's right shoulder to ``target``."""
        return approach_direction(target)

    def pad_position(self, q_right) -> np.ndarray:
        """World position of the right pad frame at right-arm joints ``q_right``."""
        full = np.zeros(self._ik_plant.num_positions())
        full[self._ik_right] = q_right
        self._ik_plant.SetPositions(self._ik_ctx, full)
        return self._pad.CalcPoseInWorld(self._ik_ctx).translation()

    # ---------------------------------------------------------------- update
    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._s).get_mutable_value()
        mode_i, closed, t_phase = (float(v) for v in self._cmd.Eval(context))
        mode = ARM_MODES[int(mode_i)] if np.isfinite(mode_i) and \
            0 <= mode_i < len(ARM_MODES) else "rest"
        m, n = (float(self._beh.Eval(context)[0]), float(self._state_in.Eval(context)[0]))
        th = np.asarray(self._theta.Eval(context), dtype=float)
        if np.all(np.isfinite(th)) and np.all(np.abs(th) < 10.0):
            s["theta"] = th.copy()
        theta_b = self._retarget.baxter(s["theta"]) if s["theta"] is not None else \
            np.concatenate([BAXTER_REST, BAXTER_REST * BAXTER_MIRROR])
        d = np.nan
        if np.isfinite(m) and np.isfinite(n) and 0 <= m < self._d.shape[0] and \
                0 <= n < self._d.shape[1]:
            d = self._d[int(m), int(n)]
        w = {"zero": 0.0, "one": 1.0}.get(self._w_mode, blend_weight(d, self._D)
                                             if np.isfinite(d) else 0.0)
        palm = palm_estimate(self._skel.Eval(context))
        fault = not (np.all(np.isfinite(palm)) and np.all(np.abs(palm) < 5.0))
        if not fault and mode != "retreat":
            # outlier gate: a tracked joint that jumps (occlusion by the bag) is skipped
            # unless the jump persists for gate_reset_ticks ticks (the user really moved)
            centre = np.median(np.array(s["palms"]), axis=0) if s["palms"] else palm
            if np.linalg.norm(palm - centre) < self._gate or s["rejected"] >= self._gate_n:
                if s["rejected"] >= self._gate_n:
                    s["palms"] = []
                s["palms"] = (s["palms"] + [palm])[-self._K:]
                s["rejected"] = 0
            else:
                s["rejected"] += 1
                fault = True
            s["target"] = np.median(np.array(s["palms"]), axis=0) - [0.0, 0.0, self._drop]
        x = np.asarray(self._x.Eval(context), dtype=float)
        q_now = x[self._st.baxter_q_index]
        target_q = self._q_rest.copy()
        ik_ok = 1.0
        goal = s["target"]
        if mode == "retreat":  # back off along the approach, the target frozen at release
            if not np.all(np.isfinite(s["retreat"])):
                s["retreat"] = goal - self._retreat * self.approach_direction(goal)
            goal = s["retreat"]
        else:
            s["retreat"] = np.full(3, np.nan)
        if mode == "pregrasp" and np.all(np.isfinite(goal)):  # behind the post
            goal = goal - self._pregrasp * self.approach_direction(goal)
        if mode in ("blend", "ik", "retreat", "pregrasp") and np.all(np.isfinite(goal)):
            seed = theta_b[:7] if mode == "blend" else s["phi"]
            start = time.perf_counter()
            phi, ok = self.solve_ik(goal, seed)
            s["ik_ms"] = (s["ik_ms"] + [1e3 * (time.perf_counter() - start)])[-512:]
            if ok and np.all(np.isfinite(phi)):
                s["phi"] = phi
            else:
                ik_ok = 0.0
        if mode == "blend":
            w_eff = 0.0 if fault else w
            target_q[self._right] = blend(s["phi"], theta_b[:7], w_eff)
        elif mode in ("ik", "retreat", "pregrasp"):
            target_q[self._right] = s["phi"]
        elif mode == "scan" and len(self._scan_t):
            k = int(np.clip(np.searchsorted(self._scan_t, t_phase, side="right") - 1, 0,
                            len(self._scan_t) - 1))
            target_q[self._right] = self._retarget.baxter(self._scan_theta[k])[:7]
        elif mode == "wave":
            target_q[self._left] = blend(theta_b[7:], theta_b[7:], w)
        target_q[self._grip] = self._lo[self._grip] if closed > 0.5 else self._hi[self._grip]
        target_q = np.clip(np.nan_to_num(target_q, nan=0.0), self._lo, self._hi)
        step = self._vfrac * self._vmax * self._dt
        dq = np.clip(target_q - s["q"], -step, step)
        s["q"] = s["q"] + dq
        s["v"] = dq / self._dt
        pad = self.pad_position(q_now[self._right])
        at = bool(np.all(np.isfinite(goal)) and np.linalg.norm(pad - goal) < self._tol)
        settled = bool(np.max(np.abs(q_now - s["q"])) < 0.03 and
                       np.max(np.abs(target_q - s["q"])) < 1e-3)
        s["info"] = np.array([d if np.isfinite(d) else -1.0, w, ik_ok, float(at),
                              float(settled), float(fault),
                              *np.nan_to_num(s["target"], nan=0.0)])
