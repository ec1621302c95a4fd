"""Joint encoders of a robot: joint angles from the plant state, noisy, 100 Hz, dropouts."""

from __future__ import annotations

import numpy as np

from lfd_drake.systems.sensors.sampled import SampledSensor

__all__ = ["JointEncoders"]


class JointEncoders(SampledSensor):
    """Measured joint angles (rad) of ``joint_names`` (see :class:`SampledSensor`).

    .. pydrake_system::

        name: joint_encoders
        input_ports:
        - plant_state
        output_ports:
        - joint_angles
        - dropout

    ``plant_state``: the full plant state ``[q, v]`` (``plant.get_state_output_port()``).

    Args:
        plant: The finalized plant.
        joint_names: Names of the one-dof joints to read, in output order.
        period, rng, noise_std, bias, dropout_prob, dropout_len: see :class:`SampledSensor`.
    """

    def __init__(self, plant, joint_names, period: float, rng, noise_std: float = 5e-4,
                 bias: float = 0.0, dropout_prob: float = 0.0, dropout_len: int = 5):
        super().__init__(len(joint_names), "joint_angles", period, rng, noise_std, bias,
                         dropout_prob, dropout_len)
        self._idx = np.array([plant.GetJointByName(n).position_start() for n in joint_names])
        self._port = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities())

    def measure(self, context, memory):
        return self._port.Eval(context)[self._idx], memory
