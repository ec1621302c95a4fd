"""Playing a scripted task performance (:class:`~lfd_drake.partners.performers.TaskScript`)
as plant positions: the humans, Baxter and the bag carried by whoever holds it."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from lfd_drake.partners.performers import TaskScript
from lfd_drake.systems.sensors.object_detector import BAG_HANDLE_Z

__all__ = ["BAXTER_ARM_JOINTS", "BaggageMotionSource", "HUMAN_ARM_JOINTS"]

HUMAN_ARM_JOINTS = ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist_flex",
                    "wrist_dev")
BAXTER_ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")


class BaggageMotionSource(LeafSystem):
    """Plays a :class:`TaskScript` as plant positions.

    The user's (and a human partner's) arm joints follow the script; the planar base joints
    keep their default (the person's location); Baxter's arms follow the partner trajectory;
    the bag is placed with its handle at the holder's hand (human: ``left_hand_frame`` for the
    partner facing the user, ``right_hand_frame`` for the user; Baxter: ``right_gripper_frame``)
    -- evaluated by forward kinematics on a private plant context -- and moves from one hand
    to the other over 0.3 s at a hand-over (:meth:`TaskScript.handover_at`).

    .. pydrake_system::

        name: BaggageMotionSource
        output_ports:
        - plant_positions

    Args:
        plant: Finalized MultibodyPlant holding ``user``, the partner and ``bag``.
        script: The script to play.
        user: Model instance of the user.
        partner: Model instance of the partner (human or Baxter).
        bag: Model instance of the bag.
    """

    def __init__(self, plant, script: TaskScript, user, partner, bag):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._script = script
        self._q0 = plant.GetPositions(self._ctx).copy()
        self._user_idx = _arm_position_indices(plant, user, "human")
        self._partner_idx = _arm_position_indices(plant, partner, script.partner_kind)
        self._bag_body = plant.GetBodyByName("bag", bag)
        if script.partner_kind == "human":
            self._partner_hand = plant.GetFrameByName("left_hand_frame", partner)
        else:
            self._partner_hand = plant.GetFrameByName("right_gripper_frame", partner)
        self._user_hand = plant.GetFrameByName("right_hand_frame", user)
        self.DeclareVectorOutputPort("plant_positions", plant.num_positions(), self._calc)

    def positions_at(self, t: float) -> np.ndarray:
        q = self._q0.copy()
        q[self._user_idx] = self._script.user.value(t)
        q[self._partner_idx] = self._script.partner.value(t)
        self._plant.SetPositions(self._ctx, q)
        prev, who, s = self._script.handover_at(t)
        hands = {"user": self._user_hand, "partner": self._partner_hand}
        p = hands[who].CalcPoseInWorld(self._ctx).translation()
        if s < 1.0:
            p = s * p + (1.0 - s) * hands[prev].CalcPoseInWorld(self._ctx).translation()
        self._plant.SetFreeBodyPose(self._ctx, self._bag_body,
                                    RigidTransform(p - [0.0, 0.0, BAG_HANDLE_Z]))
        return self._plant.GetPositions(self._ctx).copy()

    def _calc(self, context, output):
        output.SetFromVector(self.positions_at(context.get_time()))


def _arm_position_indices(plant, instance, kind: str) -> np.ndarray:
    if kind == "human":
        names = [f"{s}_{j}" for s in ("left", "right") for j in HUMAN_ARM_JOINTS]
    elif kind == "baxter":
        names = [f"{s}_{j}" for s in ("right", "left") for j in BAXTER_ARM_JOINTS]
    else:
        raise ValueError(f"partner kind must be 'human' or 'baxter', got {kind!r}")
    return np.array([plant.GetJointByName(n, instance).position_start() for n in names])
