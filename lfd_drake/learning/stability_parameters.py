"""Stability parameters of a walking robot from its sensors (the paper's §III-A), pure numpy.

* centre of mass ``C_M = (1/M) Σ p_i m_i`` (:func:`centre_of_mass`);
* ground reaction vector ``C_G = m a − m g`` (:func:`ground_reaction`): with an
  accelerometer, which measures the specific force ``f = a − g``, ``C_G = m f``; a robot at
  rest reads ``C_G = −m g``;
* centre of pressure ``C_P = (1/R) Σ p_i r_i``, ``R = Σ r_i`` (:func:`centre_of_pressure`)
  from the foot pressure sensors (four per foot on NAO).

Positions are expressed in the robot's heading frame by :func:`to_heading_frame` (origin at a
reference point on the ground, x along the robot's heading), so the values do not depend on
where the robot has walked to. No pydrake: the formulas are tested by hand.
"""

from __future__ import annotations

import numpy as np

#: Standard gravity vector (world frame, z up), m/s².
GRAVITY = np.array([0.0, 0.0, -9.81])
#: Total pressure below which the CoP is undefined (the feet do not touch the ground), N.
MIN_TOTAL_PRESSURE = 1.0


def centre_of_mass(positions, masses) -> np.ndarray:
    """``C_M = (1/M) Σ p_i m_i`` of ``positions`` (n, 3) with ``masses`` (n,).

    Raises:
        ValueError: Shapes disagree or the total mass is not positive.
    """
    p = np.asarray(positions, float)
    m = np.asarray(masses, float)
    if p.ndim != 2 or p.shape[0] != m.shape[0]:
        raise ValueError(f"positions (n, 3) and masses (n,) expected, got {p.shape}, {m.shape}")
    total = m.sum()
    if not total > 0:
        raise ValueError(f"masses: total mass must be > 0, got {total}")
    return (m[:, None] * p).sum(axis=0) / total


def ground_reaction(mass: float, acceleration, gravity=GRAVITY) -> np.ndarray:
    """``C_G = m a − m g`` for the body acceleration ``a`` (m/s²) and gravity ``g``."""
    return float(mass) * (np.asarray(acceleration, float) - np.asarray(gravity, float))


def ground_reaction_from_accelerometer(mass: float, specific_force) -> np.ndarray:
    """``C_G`` from an accelerometer reading (specific force ``f = a − g``): ``m f``."""
    return float(mass) * np.asarray(specific_force, float)


def centre_of_pressure(points, pressures, min_total: float = MIN_TOTAL_PRESSURE) -> np.ndarray:
    """``C_P = (1/R) Σ p_i r_i`` with ``R = Σ r_i`` (negative readings count as 0).

    Args:
        points: Sensor positions (n, d).
        pressures: Readings (n,), e.g. normal contact forces in N.
        min_total: Below this total the CoP is undefined.

    Returns:
        The CoP (d,), or all-NaN when ``R < min_total`` or a reading is not finite.
    """
    p = np.asarray(points, float)
    r = np.clip(np.asarray(pressures, float), 0.0, None)
    if p.shape[0] != r.shape[0]:
        raise ValueError(f"points ({p.shape[0]}) and pressures ({r.shape[0]}) differ in length")
    total = r.sum()
    if not np.isfinite(total) or total < min_total:
        return np.full(p.shape[1], np.nan)
    return (r[:, None] * p).sum(axis=0) / total


def to_heading_frame(p_world, origin, yaw: float) -> np.ndarray:
    """World points (…, 3) in the frame at ``origin`` rotated by ``yaw`` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    d = np.asarray(p_world, float) - np.asarray(origin, float)
    out = d.copy()
    out[..., 0] = c * d[..., 0] + s * d[..., 1]
    out[..., 1] = -s * d[..., 0] + c * d[..., 1]
    return out


def stability_vector(fsr_points, pressures, com, specific_force_h, mass: float,
                     origin, yaw: float, ground_z: float) -> np.ndarray:
    """The seven stability parameters ``[cop_x, cop_y, com_y, com_z, cg_x, cg_y, cg_z]``.

    CoP and CoM in the heading frame at ``origin`` (xy) with ``yaw``; ``com_z`` is the CoM
    height above ``ground_z``; ``C_G`` from the specific force already expressed in the
    heading frame. Any non-finite input gives NaN in the entries it feeds.
    """
    cop = centre_of_pressure(np.asarray(fsr_points, float)[:, :2], pressures)
    o = np.array([origin[0], origin[1], 0.0])
    cop_h = to_heading_frame(np.array([cop[0], cop[1], 0.0]), o, yaw)
    com_h = to_heading_frame(np.asarray(com, float), o, yaw)
    cg = ground_reaction_from_accelerometer(mass, specific_force_h)
    return np.array([cop_h[0], cop_h[1], com_h[1], float(com[2]) - ground_z,
                     cg[0], cg[1], cg[2]])
