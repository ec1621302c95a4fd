"""LeafSystem of the guiding person: forces at the walking robot's hands.

Wraps :class:`lfd_drake.partners.guidance.GuidanceEpisode`: the episode's total force
(heading frame of the robot's torso) is rotated into the world and split equally over the
two hands, applied as :class:`ExternallyAppliedSpatialForce` at the palm points.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from lfd_drake.partners.guidance import GuidanceEpisode

__all__ = ["GuidanceForce"]


class GuidanceForce(LeafSystem):
    """The person's force on the robot's hands (no state: a function of time and motion).

    .. pydrake_system::

        name: guidance_partner
        input_ports:
        - body_poses
        - body_spatial_velocities
        output_ports:
        - applied_spatial_force
        - guidance_truth

    ``guidance_truth``: ``[active (0/1), F_x, F_y, F_z]`` (total force, world frame, N).

    Args:
        plant: The finalized plant.
        episode: The guidance episode, or None for no guidance.
        hands: ``(body name, p_BoBq_B)`` of each hand point.
        base_body: Body whose yaw defines the heading frame.
    """

    def __init__(self, plant, episode: GuidanceEpisode | None, hands, base_body: str = "torso"):
        super().__init__()
        self._episode = episode
        self._hands = [(plant.GetBodyByName(n).index(), np.asarray(p, float)) for n, p in hands]
        self._base = plant.GetBodyByName(base_body).index()
        self._poses = self.DeclareAbstractInputPort("body_poses",
                                                    Value[list[RigidTransform]]())
        self._vels = self.DeclareAbstractInputPort("body_spatial_velocities",
                                                   Value[list[SpatialVelocity]]())
        self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: Value[list[ExternallyAppliedSpatialForce]](),
            self._calc_forces)
        self.DeclareVectorOutputPort("guidance_truth", 4, self._calc_truth)

    def _force_world(self, context) -> np.ndarray:
        ep = self._episode
        t = context.get_time()
        if ep is None or not ep.active(t):
            return np.zeros(3)
        poses = self._poses.Eval(context)
        vels = self._vels.Eval(context)
        yaw = RollPitchYaw(poses[int(self._base)].rotation()).yaw_angle()
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        v = np.zeros(3)
        for body, p in self._hands:
            X = poses[int(body)]
            V = vels[int(body)]
            v += V.translational() + np.cross(V.rotational(), X.rotation().matrix() @ p)
        v_h = R.T @ (v / len(self._hands))
        return R @ ep.force(t, v_h)

    def _calc_forces(self, context, output) -> None:
        F = self._force_world(context) / len(self._hands)
        out = []
        for body, p in self._hands:
            f = ExternallyAppliedSpatialForce()
            f.body_index = body
            f.p_BoBq_B = p
            f.F_Bq_W = SpatialForce(np.zeros(3), F)
            out.append(f)
        output.set_value(out)

    def _calc_truth(self, context, output) -> None:
        F = self._force_world(context)
        ep = self._episode
        active = float(ep is not None and ep.active(context.get_time()))
        output.SetFromVector(np.concatenate([[active], F]))
