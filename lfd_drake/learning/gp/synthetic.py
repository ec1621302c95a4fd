"""A synthetic gait: periodic joint angles, behaviour and stability parameters shaped like a
small biped's walk from maximum forward to maximum backward speed (seed 002, §IV's
training run), for tests, documentation and benchmarks that need no simulator.

The step frequency is constant (``step_hz``); the sagittal joints swing with an amplitude
proportional to the signed walking velocity (so the first principal component's amplitude
follows the speed, Fig. 3), the frontal joints sway with a constant amplitude, and the
stability parameters (:data:`~lfd_drake.learning.gp.stability.STABILITY_PARAMETERS`) are
smooth functions of the gait phase and the velocity, plus noise. Nothing here is a physics
model; it only has the structure the learning layer relies on.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.seeds import rng

__all__ = ["synthetic_gait", "N_JOINTS", "MASS_KG"]

#: Joints of the synthetic leg pair: (hip yaw, hip roll, hip pitch, knee, ankle pitch,
#: ankle roll) x (left, right).
N_JOINTS = 12
#: Mass used for C_G = m a − m g (kg).
MASS_KG = 5.0

_SAGITTAL = (2, 3, 4, 8, 9, 10)
_FRONTAL = (1, 5, 7, 11)


def synthetic_gait(n: int = 6000, rate_hz: float = 100.0, v_max: float = 0.1,
                   step_hz: float = 1.8, seed: int = 0, noise: float = 1.0,
                   velocity=None) -> dict[str, np.ndarray]:
    """A walk whose velocity falls linearly from ``v_max`` to ``-v_max`` (or ``velocity``).

    Args:
        n: Samples.
        rate_hz: Sample rate.
        v_max: Largest forward/backward speed (m/s).
        step_hz: Gait frequency (cycles of the left-right pattern per second).
        seed: Noise seed (``lfd_drake.seeds.rng(seed, "synthetic_gait")``).
        noise: Scale of the sensor noise (1 = default levels; 0 = noise-free).
        velocity: Optional (n,) forward velocity profile in place of the sweep.

    Returns:
        ``{"t", "phase", "joint_angles" (n, 12), "behaviour" (n, 4), "stability" (n, 7)}``;
        behaviour columns in ``BEHAVIOUR_PARAMETERS`` order (lateral velocity, turn rate
        zero; stand_up one), stability columns in ``STABILITY_PARAMETERS`` order.
    """
    gen = rng(seed, "synthetic_gait")
    t = np.arange(n) / rate_hz
    v = np.linspace(v_max, -v_max, n) if velocity is None else np.asarray(velocity, float)
    if v.shape != (n,):
        raise ValueError(f"velocity must have shape ({n},), got {v.shape}")
    phi = 2 * np.pi * step_hz * t
    s = v / v_max
    q = np.zeros((n, N_JOINTS))
    offsets = np.array([0.0, 0.02, -0.35, 0.7, -0.35, -0.02] * 2)
    for k, j in enumerate(_SAGITTAL):
        lag = 0.4 * k + (np.pi if j >= 6 else 0.0)
        q[:, j] = 0.35 * s * np.sin(phi + lag) + 0.03 * np.sin(2 * phi + 0.2 * k)
    for k, j in enumerate(_FRONTAL):
        q[:, j] = 0.06 * np.sin(phi + 0.3 * k)
    q += offsets + noise * 0.003 * gen.standard_normal(q.shape)
    behaviour = np.zeros((n, 4))
    behaviour[:, 0] = v
    behaviour[:, 3] = 1.0
    com_y = 0.015 * np.sin(phi - 0.3)
    a_x = 0.3 * s * np.cos(2 * phi)
    a_y = -(2 * np.pi * step_hz) ** 2 * com_y
    a_z = 0.5 * np.cos(2 * phi) * (0.5 + 0.5 * np.abs(s))
    Y = np.column_stack([
        0.01 + 0.2 * v + 0.008 * s * np.sin(2 * phi),                 # cop_x (m)
        0.03 * np.sin(phi),                                            # cop_y (m)
        com_y,                                                         # com_y (m)
        0.25 - 0.002 * np.abs(s) + 0.001 * np.cos(2 * phi),            # com_z (m)
        MASS_KG * a_x,                                                 # cg_x (N)
        MASS_KG * a_y,                                                 # cg_y (N)
        MASS_KG * (a_z + 9.81),                                        # cg_z (N)
    ])
    Y += noise * gen.standard_normal(Y.shape) * np.array([1e-3, 1e-3, 5e-4, 3e-4, 0.2, 0.2,
                                                          0.2])
    return {"t": t, "phase": phi, "joint_angles": q, "behaviour": behaviour, "stability": Y}
