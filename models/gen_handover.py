"""Generator of the hand-over scene's bag, ``handover_bag``.

Numpy only (the helpers of :mod:`lfd_drake.models.generate`); registered in
:func:`lfd_drake.models.generate.all_files`.

* ``handover_bag`` -- the travel bag of ``bag`` (0.40 x 0.18 x 0.30 m box, link frame at
  the centre of its bottom face, so the detector's centre offset 0.15 m and the handle
  height 0.37 m are the same), but 1.8 kg (within Baxter's 2.2 kg rated payload) and with a
  *vertical* grip post (a cylinder of 24 mm diameter, within the 16-58 mm opening of
  Baxter's gripper) from the top face up to 0.44 m. A vertical post is symmetric about the
  vertical, so a bag hanging from it (free to turn about its grip point) presents the same
  grasp to a horizontal gripper at any yaw. The post runs from the top face up to 0.44 m:
  frames ``handle`` (0.37 m, as ``bag``), ``user_grip`` (0.41 m: where a hand holds it) and
  ``robot_grip`` (0.335 m: where the gripper's pads close on it). The 7.5 cm between them
  leave ~1 cm between the 4.2 cm tall pads and the user's hand (a vertical slab 8.8 cm
  wide, 0.05 H, around the palm when the arm is held out), so the fingers often touch the
  hand (measured 50-190 N); with 12 cm (post to 0.50 m) the bag's longer swing and the
  palm estimate's error kept the pads > 3 cm from the grip point and no take succeeded.
"""

from __future__ import annotations

from .generate import Frame, Link, Shape, simple_sdf

__all__ = ["HANDOVER_BAG_MASS", "HANDOVER_BAG_POST", "handover_bag_sdf"]

#: Bag mass (kg).
HANDOVER_BAG_MASS = 1.8
#: Grip post (radius, bottom z, top z) in the bag frame, m.
HANDOVER_BAG_POST = (0.012, 0.30, 0.44)


def handover_bag_sdf() -> str:
    """SDFormat of the ``handover_bag`` (a free body)."""
    lx, ly, lz = 0.40, 0.18, 0.30
    r, z0, z1 = HANDOVER_BAG_POST
    link = Link("bag", HANDOVER_BAG_MASS, [
        Shape("box", (lx, ly, lz), (0, 0, lz / 2)),
        Shape("cylinder", (r, z1 - z0), (0, 0, (z0 + z1) / 2)),
        Shape("box", (0.06, 0.06, 0.01), (0, 0, z1 + 0.005)),
    ], (0.45, 0.25, 0.1, 1.0), mu=(0.6, 0.7))
    frames = [Frame("handle", "bag", (0, 0, 0.37)), Frame("user_grip", "bag", (0, 0, 0.41)),
              Frame("robot_grip", "bag", (0, 0, 0.335))]
    return simple_sdf("handover_bag", link, frames, f"""
handover_bag: travel bag {lx} x {ly} x {lz} m, {HANDOVER_BAG_MASS} kg, link 'bag' with its
frame at the centre of the bottom face; a vertical grip post (radius {r} m, z {z0}..{z1} m)
with a cap. Frames 'handle' (z 0.37), 'user_grip' (z 0.41) and 'robot_grip' (z 0.335).
Model file of models/gen_handover.py.""")
