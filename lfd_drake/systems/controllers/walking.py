"""ZMP walking controller of the NAO-like biped as a LeafSystem.

Every step (0.5 s by default) the controller plans the next footsteps from the behaviour
parameters it reads at that moment (forward / lateral velocity, turn rate; so a change of
the parameters is taken up at the next step), builds the ZMP reference of
:func:`~lfd_drake.systems.controllers.walking_gait.zmp_knots` and plans the centre of mass
with :class:`pydrake.planning.ZmpPlanner` (R = ``zmp_weight_r`` I; the default 0.1 I barely
moves the CoM). The plan starts from the previous plan's CoM state (open loop: the gait
does not react to the measured state; guidance enters only through the behaviour
parameters). At the control period it evaluates the CoM plan, the swing foot and the hip
height, solves the analytic leg IK and outputs the desired joint state for the plant's joint
PD controllers (``drake:controller_gains`` of the model, SAP solver).

Modes: ``"walk"`` (stepping; a zero velocity steps in place) and ``"stand"`` (feet still; the
``stand_up`` parameter moves the hips between the crouch and the standing height, the
stand-up-from-a-crouch behaviour).
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.planning import ZmpPlanner
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from lfd_drake.models.gen_nao_like import JOINT_NAMES
from lfd_drake.systems.controllers import walking_gait as gait
from lfd_drake.systems.controllers.walking_gait import GaitParams

GRAVITY = 9.81
N_JOINTS = len(JOINT_NAMES)
#: Number of behaviour parameters (forward, lateral, turn, stand_up).
N_BEHAVIOUR = 4


def plan_com(times, zmp_xy, x0, com_height: float, r_weight: float, duration: float,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
    """CoM positions and velocities sampled every ``dt`` over ``[0, duration]`` of the
    :class:`ZmpPlanner` plan that follows the ZMP knots ``(times, zmp_xy)`` from ``x0``
    (``[x, y, xd, yd]``)."""
    zmp = PiecewisePolynomial.FirstOrderHold(np.asarray(times), np.asarray(zmp_xy).T)
    planner = ZmpPlanner()
    planner.Plan(zmp, np.asarray(x0, float), com_height, GRAVITY, np.eye(2),
                 r_weight * np.eye(2))
    com, comd = planner.get_nominal_com(), planner.get_nominal_comd()
    ts = np.arange(0.0, duration + 1.5 * dt, dt)
    return (np.array([com.value(t).ravel() for t in ts]),
            np.array([comd.value(t).ravel() for t in ts]))


class WalkingController(LeafSystem):
    """Footsteps, ZMP/CoM plan, leg IK -> desired joint state of the NAO-like biped.

    .. pydrake_system::

        name: walking_controller
        input_ports:
        - behaviour_parameters
        output_ports:
        - desired_state
        - com_reference
        - gait_phase
        - behaviour_applied
        - feet

    ``behaviour_parameters``: ``[forward_velocity, lateral_velocity, turn_rate, stand_up]``
    (m/s, m/s, rad/s, [0, 1]); clipped to the gait limits, a non-finite entry is replaced by
    the last applied value. ``desired_state``: ``[q_d, v_d]`` (2 x 18, actuator order =
    :data:`JOINT_NAMES`), a first-order hold between the control updates.
    ``com_reference``: planned CoM (world, m). ``gait_phase``:
    ``[phase in the step (0..1), stance foot (0 left, 1 right, -1 both), walking (0/1)]``.
    ``behaviour_applied``: the parameters of the current step. ``feet``: the two planted
    sole poses ``[x, y, yaw]`` (left, right).

    Args:
        params: Gait parameters.
        mode: ``"walk"`` or ``"stand"``.
        com_offset: CoM minus the torso origin in the torso frame at the nominal posture
            (m, 3-vector): the torso is placed so that the CoM follows the plan.
        start_delay: Standing time before the first step, s.
        x0_frame: Initial walking frame ``[x, y, yaw]`` (midpoint of the feet).
    """

    def __init__(self, params: GaitParams, mode: str = "walk", com_offset=(0.0, 0.0, 0.0),
                 start_delay: float = 0.6, x0_frame=(0.0, 0.0, 0.0),
                 initial_stand_up: float = 1.0):
        super().__init__()
        if mode not in ("walk", "stand"):
            raise ValueError(f"mode: expected 'walk' or 'stand', got {mode!r}")
        self._p = params
        self._mode = mode
        self._offset = np.asarray(com_offset, float)
        self._delay = float(start_delay)
        frame = np.asarray(x0_frame, float)
        feet = np.array([gait.foot_from_frame(frame, i, params.foot_separation) for i in (0, 1)])
        height = params.hip_height(initial_stand_up)
        mid = 0.5 * (gait.support_centre(feet[0]) + gait.support_centre(feet[1]))
        init = {"feet": feet, "frame": frame, "swing": -1, "next_swing": 0,
                "step_start": 0.0, "step_time": 0.0, "target": feet[0].copy(),
                "next_frame": frame.copy(), "com": np.array([mid]), "comd": np.zeros((1, 2)),
                "zmp_end": mid, "height": height, "behaviour": np.array([0, 0, 0,
                                                                           initial_stand_up]),
                "started": False}
        q0 = self._posture(init, 0.0)
        self._q0 = q0
        self._h0 = height
        self._gait_index = self.DeclareAbstractState(AbstractValue.Make(init))
        # [q at the last update time, v over the period, that update's time]: the desired
        # state is their first-order hold, so the PD target moves without 200 Hz steps.
        self._x_index = self.DeclareDiscreteState(np.concatenate([q0, np.zeros(N_JOINTS),
                                                                  [0.0]]))
        self._b_port = self.DeclareVectorInputPort("behaviour_parameters",
                                                   BasicVector(N_BEHAVIOUR))
        self.DeclarePeriodicUnrestrictedUpdateEvent(params.control_period, 0.0, self._update)
        self.DeclareVectorOutputPort("desired_state", 2 * N_JOINTS, self._calc_desired,
                                     prerequisites_of_calc={self.xd_ticket(),
                                                            self.time_ticket()})
        self.DeclareVectorOutputPort("com_reference", 3, self._calc_com)
        self.DeclareVectorOutputPort("gait_phase", 3, self._calc_phase)
        self.DeclareVectorOutputPort("behaviour_applied", N_BEHAVIOUR, self._calc_behaviour)
        self.DeclareVectorOutputPort("feet", 6, self._calc_feet)

    # -- helpers ---------------------------------------------------------------------------

    @property
    def initial_positions(self) -> np.ndarray:
        """Joint angles at time 0 (actuator order)."""
        return self._q0.copy()

    @property
    def initial_height(self) -> float:
        """Torso (hip midpoint) height at time 0 (m)."""
        return self._h0

    def _com_at(self, g: dict, t: float) -> tuple[np.ndarray, np.ndarray]:
        com, comd = g["com"], g["comd"]
        if len(com) == 1:
            return com[0], comd[0]
        u = (t - g["step_start"]) / self._p.control_period
        i = int(min(max(np.floor(u), 0), len(com) - 2))
        w = min(max(u - i, 0.0), 1.0)
        return (1 - w) * com[i] + w * com[i + 1], (1 - w) * comd[i] + w * comd[i + 1]

    def _feet_at(self, g: dict, t: float) -> np.ndarray:
        feet = np.zeros((2, 4))
        feet[:, [0, 1, 3]] = g["feet"]
        sw = g["swing"]
        if sw >= 0:
            t0 = g["step_start"] + self._p.double_support
            ss = g["step_time"] - self._p.double_support
            feet[sw] = gait.swing_pose(t, t0, ss, g["feet"][sw], g["target"], self._p.step_height)
        return feet

    def _posture(self, g: dict, t: float) -> np.ndarray:
        com, _ = self._com_at(g, t)
        feet = self._feet_at(g, t)
        yaw = 0.5 * (feet[0, 3] + feet[1, 3])
        c, s = np.cos(yaw), np.sin(yaw)
        off = self._offset
        p_torso = np.array([com[0] - (c * off[0] - s * off[1]), com[1] - (s * off[0] + c * off[1]),
                            g["height"]])
        return gait.posture(p_torso, yaw, feet, self._p.arm_posture)

    def _behaviour(self, context, g: dict) -> np.ndarray:
        b = np.array(self._b_port.Eval(context), float)
        bad = ~np.isfinite(b)
        b[bad] = g["behaviour"][bad]
        return self._p.clip_behaviour(b)

    def _start_step(self, g: dict, b: np.ndarray) -> None:
        """Finish the current step and plan the next one (mutates ``g``)."""
        p = self._p
        if g["swing"] >= 0:
            g["feet"][g["swing"]] = g["target"]
            g["frame"] = g["next_frame"]
            g["next_swing"] = 1 - g["swing"]
            g["zmp_end"] = gait.support_centre(g["feet"][1 - g["swing"]])
        com0 = np.concatenate(self._com_at(g, g["step_start"] + g["step_time"]))
        g["step_start"] = g["step_start"] + g["step_time"]
        g["behaviour"] = b
        z_com = g["height"] + self._offset[2]
        if self._mode == "stand" or not g["started"]:
            hold = self._delay if self._mode == "walk" else p.control_period * 20
            g["swing"], g["step_time"] = -1, hold
            if self._mode == "stand":
                g["com"], g["comd"] = np.array([g["zmp_end"]]), np.zeros((1, 2))
                return
            steps = gait.plan_footsteps(g["frame"], g["next_swing"], b, p, p.horizon_steps)
            times, pts = gait.zmp_knots(g["feet"], g["next_swing"], steps, p, g["zmp_end"])
            times = np.concatenate([[0.0], times + hold])
            pts = np.vstack([g["zmp_end"], pts])
            g["started"] = True
        else:
            sw = g["next_swing"]
            steps = gait.plan_footsteps(g["frame"], sw, b, p, p.horizon_steps)
            times, pts = gait.zmp_knots(g["feet"], sw, steps, p, g["zmp_end"])
            g["swing"], g["step_time"] = sw, p.step_time
            g["target"], g["next_frame"] = steps[0][1], steps[0][2]
        g["com"], g["comd"] = plan_com(times, pts, com0, z_com, p.zmp_weight_r, g["step_time"],
                                       p.control_period)

    # -- events and outputs ----------------------------------------------------------------

    def _update(self, context, state) -> None:
        p = self._p
        g = copy.deepcopy(context.get_abstract_state(self._gait_index).get_value())
        t_next = context.get_time() + p.control_period
        while t_next >= g["step_start"] + g["step_time"] - 1e-9:
            self._start_step(g, self._behaviour(context, g))
        target_h = p.hip_height(self._behaviour(context, g)[3])
        dh = np.clip(target_h - g["height"], -p.height_rate * p.control_period,
                     p.height_rate * p.control_period)
        g["height"] = g["height"] + dh
        g["behaviour"][3] = self._behaviour(context, g)[3]
        x = context.get_discrete_state(self._x_index).get_value()
        t = context.get_time()
        q_now = x[:N_JOINTS] + x[N_JOINTS:2 * N_JOINTS] * (t - x[-1])
        q = self._posture(g, t_next)
        v = (q - q_now) / p.control_period
        state.get_mutable_abstract_state(self._gait_index).set_value(g)
        state.get_mutable_discrete_state(self._x_index).set_value(
            np.concatenate([q_now, v, [t]]))

    def _calc_desired(self, context, output) -> None:
        x = context.get_discrete_state(self._x_index).get_value()
        v = x[N_JOINTS:2 * N_JOINTS]
        q = x[:N_JOINTS] + v * (context.get_time() - x[-1])
        output.SetFromVector(np.concatenate([q, v]))

    def _gait(self, context) -> dict:
        return context.get_abstract_state(self._gait_index).get_value()

    def _calc_com(self, context, output) -> None:
        g = self._gait(context)
        com, _ = self._com_at(g, context.get_time())
        output.SetFromVector([com[0], com[1], g["height"] + self._offset[2]])

    def _calc_phase(self, context, output) -> None:
        g = self._gait(context)
        t = context.get_time()
        ph = 0.0 if g["step_time"] <= 0 else (t - g["step_start"]) / g["step_time"]
        in_ss = g["swing"] >= 0 and t - g["step_start"] >= self._p.double_support
        stance = float(1 - g["swing"]) if in_ss else -1.0
        output.SetFromVector([min(max(ph, 0.0), 1.0), stance, float(g["swing"] >= 0)])

    def _calc_behaviour(self, context, output) -> None:
        output.SetFromVector(self._gait(context)["behaviour"])

    def _calc_feet(self, context, output) -> None:
        output.SetFromVector(np.asarray(self._gait(context)["feet"]).ravel())
