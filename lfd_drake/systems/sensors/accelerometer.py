"""Torso accelerometer: specific force from the sensor point's velocity, with bias, noise.

The reading is ``R_SW (a − g)`` in the sensor frame S, where ``a`` is the sensor point's
acceleration averaged over the sample period: the change of its world velocity since the
previous sample divided by the period (an accelerometer's anti-aliasing average). The
plant's own body-acceleration output is not used: with the SAP solver it reports a
non-zero acceleration for a body moving at constant velocity under the joint PD
constraints (measured here: −1.8 m/s² on a torso rising at 5 mm/s). A robot at rest reads
``+9.81`` along the sensor's up axis. The first sample (no previous velocity) reads ``−g``.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from lfd_drake.systems.sensors.sampled import SampledSensor

__all__ = ["NoisyAccelerometer"]


class NoisyAccelerometer(SampledSensor):
    """Three-axis accelerometer on ``body`` at ``X_BS`` (see the module docstring and
    :class:`SampledSensor`).

    .. pydrake_system::

        name: accelerometer
        input_ports:
        - body_poses
        - body_spatial_velocities
        output_ports:
        - specific_force
        - dropout
    """

    def __init__(self, body, X_BS: RigidTransform, period: float, rng,
                 gravity=(0.0, 0.0, -9.81), noise_std: float = 0.05,
                 bias=(0.02, -0.015, 0.03), dropout_prob: float = 0.0, dropout_len: int = 5):
        super().__init__(3, "specific_force", period, rng, noise_std, bias, dropout_prob,
                         dropout_len, memory_size=4)
        self._body = int(body.index())
        self._p_BS = np.asarray(X_BS.translation(), float)
        self._R_BS = X_BS.rotation().matrix()
        self._g = np.asarray(gravity, float)
        self._h = float(period)
        self._poses = self.DeclareAbstractInputPort("body_poses",
                                                    Value[list[RigidTransform]]())
        self._vels = self.DeclareAbstractInputPort("body_spatial_velocities",
                                                   Value[list[SpatialVelocity]]())

    def measure(self, context, memory):
        X_WB = self._poses.Eval(context)[self._body]
        V = self._vels.Eval(context)[self._body]
        R_WB = X_WB.rotation().matrix()
        v = V.translational() + np.cross(V.rotational(), R_WB @ self._p_BS)
        a = (v - memory[:3]) / self._h if memory[3] > 0 else np.zeros(3)
        R_WS = R_WB @ self._R_BS
        return R_WS.T @ (a - self._g), np.concatenate([v, [1.0]])
