"""Removes a held body's own gravity wrench from an F/T reading."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from lfd_drake.systems.guards import InputGuard

__all__ = ["STANDARD_GRAVITY", "MassCompensation"]

#: Gravity used by the compensation (m/s^2).
STANDARD_GRAVITY = 9.81


class MassCompensation(LeafSystem):
    """Removes the held body's own gravity wrench from the sensor reading.

    For the current orientation ``R_WC`` of the sensor frame, a body of mass ``m`` with
    centre of mass ``p_CBcm`` loads the sensor with ``f = m g R_CW z_W`` and
    ``tau = p_CBcm x f`` (what the flange must supply to hold it); both are subtracted.
    The remainder is the effect of what the body carries (plus the body's inertial forces
    while accelerating, which are not compensated). An unusable sample (NaN, inf, or beyond
    ``wrench_bound`` / ``state_bound`` in either input) gives NaN ("no reading", as the
    sensor's own dropout, which the low-pass downstream flags), never inf or a number from
    a glitch.
    Stateless (the private plant context is a scratch buffer for the kinematics).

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
        sensor_frame: The sensor frame (e.g. the container's ``mount``).
        mass: Body mass (kg).
        p_com: Body centre of mass in the sensor frame (m).
        wrench_bound: Largest possible magnitude of a wrench entry (N, N m).
        state_bound: Largest possible magnitude of an arm state entry (rad, rad/s).
    """

    def __init__(self, plant, arm, sensor_frame, mass: float, p_com,
                 wrench_bound: float = 1e4, state_bound: float = 1e3):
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
        self._guards = (InputGuard("wrench", 6, wrench_bound),
                        InputGuard("arm_state", 2 * plant.num_velocities(arm), state_bound))
        self.DeclareVectorOutputPort("compensated_wrench", 6, self._calc)

    def box_wrench(self, q_arm) -> np.ndarray:
        """Gravity wrench of the body ``[tau, f]`` in the sensor frame for arm angles ``q``."""
        self._plant.SetPositions(self._ctx, self._arm, np.asarray(q_arm, dtype=float))
        R_WC = self._frame.CalcPoseInWorld(self._ctx).rotation()
        f = self._mass * STANDARD_GRAVITY * (R_WC.inverse() @ np.array([0.0, 0.0, 1.0]))
        return np.concatenate([np.cross(self._p, f), f])

    def _usable(self, context) -> bool:
        return all(g.ok(self.get_input_port(i).Eval(context))
                   for i, g in enumerate(self._guards))

    def _calc(self, context, output: BasicVector):
        w = self.get_input_port(0).Eval(context)
        if not self._usable(context):  # no reading: NaN, like the sensor's dropout
            output.SetFromVector(np.full(6, np.nan))
            return
        q = self.get_input_port(1).Eval(context)[:self._n]
        output.SetFromVector(w - self.box_wrench(q))
