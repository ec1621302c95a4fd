"""Stability parameters of the walking biped from its sensors (paper §III-A) at 100 Hz.

Inputs are the sensor readings (measured joint angles, foot pressures, accelerometer) and
the torso orientation and position (an IMU/odometry estimate; taken from the plant state).
Every ``period`` the system poses its own kinematic copy of the robot with the measured
joint angles and evaluates, with the pure formulas of
:mod:`lfd_drake.learning.stability_parameters`:

* ``cop_x, cop_y``: ``C_P = Σ p_i r_i / Σ r_i`` over the eight pressure sensors, in the
  torso's heading frame at the torso origin's ground projection (m);
* ``com_y, com_z``: ``C_M`` from the kinematics: lateral offset from the midpoint of the
  soles in the heading frame, and height above the soles (m);
* ``cg_x, cg_y, cg_z``: ``C_G = m a − m g = m f`` from the accelerometer's specific force,
  rotated into the heading frame (N).

A NaN reading (a sensor dropout) makes the parameters it feeds NaN and raises ``fault``;
the GP observer holds its estimate through them.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.stability_parameters import stability_vector

__all__ = ["STABILITY_ORDER", "StabilityEstimator"]

#: Output order (the GP's STABILITY_PARAMETERS).
STABILITY_ORDER = ("cop_x", "cop_y", "com_y", "com_z", "cg_x", "cg_y", "cg_z")


class StabilityEstimator(LeafSystem):
    """Stability parameters of :data:`STABILITY_ORDER` (see the module docstring).

    .. pydrake_system::

        name: stability_parameters
        input_ports:
        - joint_angles
        - pressures
        - specific_force
        - plant_state
        output_ports:
        - stability_parameters
        - fault

    Args:
        plant: The finalized plant holding the robot (a kinematic copy is posed per update).
        instance: The robot's model instance.
        joint_names: Order of ``joint_angles``.
        fsr_frames: Frame names of the pressure sensors in the order of ``pressures``.
        imu_frame: Frame of the accelerometer.
        base_body: The floating base body (torso).
        soles: Sole frame names of the two feet.
        period: Sample period (s).
    """

    def __init__(self, plant, instance, joint_names, fsr_frames, imu_frame: str = "imu",
                 base_body: str = "torso", soles=("l_sole", "r_sole"), period: float = 0.01):
        super().__init__()
        self._plant = plant
        self._mass = float(sum(plant.get_body(b).default_mass()
                               for b in plant.GetBodyIndices(instance)))
        self._joints = [plant.GetJointByName(n, instance) for n in joint_names]
        self._fsr = [plant.GetFrameByName(n, instance) for n in fsr_frames]
        self._soles = [plant.GetFrameByName(n, instance) for n in soles]
        self._imu = plant.GetFrameByName(imu_frame, instance)
        self._base = plant.GetBodyByName(base_body, instance)
        self._instances = [instance]
        # Scratch kinematics context: every update overwrites all of its positions before
        # reading it, so nothing is carried from one update to the next (the Context rule).
        self._scratch = plant.CreateDefaultContext()
        nx = plant.num_positions() + plant.num_velocities()
        self._q_in = self.DeclareVectorInputPort("joint_angles", len(joint_names))
        self._p_in = self.DeclareVectorInputPort("pressures", len(fsr_frames))
        self._a_in = self.DeclareVectorInputPort("specific_force", 3)
        self._x_in = self.DeclareVectorInputPort("plant_state", nx)
        self._state = self.DeclareDiscreteState(np.concatenate([np.full(7, np.nan), [0.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)
        self.DeclareVectorOutputPort(
            "stability_parameters", 7,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).get_value()[:7]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "fault", 1,
            lambda c, o: o.SetFromVector(c.get_discrete_state(self._state).get_value()[7:]),
            prerequisites_of_calc={self.xd_ticket()})

    @property
    def mass(self) -> float:
        """Total mass of the robot (kg)."""
        return self._mass

    def _update(self, context, discrete_state) -> None:
        plant = self._plant
        q = np.asarray(self._q_in.Eval(context), float)
        r = np.asarray(self._p_in.Eval(context), float)
        f = np.asarray(self._a_in.Eval(context), float)
        x = np.asarray(self._x_in.Eval(context), float)
        pc = self._scratch
        plant.SetPositions(pc, x[:plant.num_positions()])
        X_WB = plant.EvalBodyPoseInWorld(pc, self._base)
        q_ok = np.nan_to_num(q)
        for joint, v in zip(self._joints, q_ok, strict=True):
            joint.set_angle(pc, float(v))
        fsr = np.array([fr.CalcPoseInWorld(pc).translation() for fr in self._fsr])
        soles = np.array([fr.CalcPoseInWorld(pc).translation() for fr in self._soles])
        com = plant.CalcCenterOfMassPositionInWorld(pc, self._instances)
        R_WS = self._imu.CalcPoseInWorld(pc).rotation().matrix()
        yaw = RollPitchYaw(X_WB.rotation()).yaw_angle()
        R_WH = RigidTransform(RollPitchYaw(0, 0, yaw), [0, 0, 0]).rotation().matrix()
        f_h = R_WH.T @ R_WS @ f
        p_t = X_WB.translation()
        mid = soles.mean(axis=0)
        cop_part = stability_vector(fsr, r, com, f_h, self._mass, p_t, yaw, mid[2])
        com_part = stability_vector(fsr, r, com, f_h, self._mass, mid, yaw, mid[2])
        out = np.concatenate([cop_part[:2], com_part[2:4], cop_part[4:]])
        if not np.all(np.isfinite(q)):
            out[2:4] = np.nan
        fault = float(not np.all(np.isfinite(out)))
        discrete_state.get_mutable_vector(self._state).SetFromVector(np.append(out, fault))
