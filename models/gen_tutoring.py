"""Generators of the interactive-tutoring models: the ``stick``, the ``tutoring_table`` and
the ``tutoring_block_red`` / ``tutoring_block_green``.

Numpy only (the helpers of :mod:`lfd_drake.models.generate`); registered in
:func:`lfd_drake.models.generate.all_files`.

* ``stick`` -- a long box 0.40 x 0.025 x 0.025 m along its x axis, 0.10 kg, link frame at
  its centre; frames ``end_pos`` / ``end_neg`` at the two end faces' centres. It is the
  object of the segmentation paper's stick argument: grasped at one end and turned, its
  centre moves fast while the grasped end moves with the hand.
* ``tutoring_table`` -- a counter-height table, 0.80 m deep (x) x 1.20 m wide (y), top
  surface 0.90 m above the floor (frame ``top``). The upright human model (no trunk or knee
  flexion) of 1.95 m cannot reach down to a 0.75 m table top (its palm centre hangs at
  0.432 H = 0.84 m), so the tutoring scene uses this higher table for the whole height
  range 1.55-1.95 m.
* ``tutoring_block_red`` / ``tutoring_block_green`` -- the 5 cm, 0.1 kg blocks of
  ``block_red`` / ``block_green`` with corner contact spheres added: with point contact a
  box resting on another box (a block stacked on a block) slowly sinks into it.
"""

from __future__ import annotations

from .generate import Frame, Link, Shape, simple_sdf

__all__ = ["BLOCK_SIDE", "STICK_LENGTH", "STICK_MASS", "STICK_SECTION", "TUTORING_TABLE_DEPTH",
           "TUTORING_TABLE_HEIGHT", "TUTORING_TABLE_WIDTH", "stick_sdf", "tutoring_block_sdf",
           "tutoring_table_sdf"]

#: Stick length along x, square section side and mass.
STICK_LENGTH = 0.40
STICK_SECTION = 0.025
STICK_MASS = 0.10
#: Side of the tutoring blocks (as models/block_red, block_green).
BLOCK_SIDE = 0.05
#: Tutoring table: top height, depth (x) and width (y), m.
TUTORING_TABLE_HEIGHT = 0.90
TUTORING_TABLE_DEPTH = 0.80
TUTORING_TABLE_WIDTH = 1.20


def stick_sdf() -> str:
    """SDFormat of the ``stick`` (a free body; contact geometry = the box)."""
    half = STICK_LENGTH / 2
    # Contact through small spheres along the edges (a thin box on a box sinks with point
    # contact; sphere-box contact is robust); the box itself is visual only.
    size = (STICK_LENGTH, STICK_SECTION, STICK_SECTION)
    shapes = [Shape("box", size, collision=False)]
    shapes += _sphere_corners(size, 0.004, xs=(half - 0.004, 0.0, -half + 0.004))
    link = Link("stick", STICK_MASS, shapes, (0.55, 0.35, 0.15, 1.0), mu=(0.6, 0.7))
    return simple_sdf("stick", link, [Frame("end_pos", "stick", (half, 0, 0)),
                                      Frame("end_neg", "stick", (-half, 0, 0))], f"""
stick: box {STICK_LENGTH} x {STICK_SECTION} x {STICK_SECTION} m along its x axis,
{STICK_MASS} kg, link frame at its centre; contact through 12 spheres of radius 4 mm at
the corners and the middle of the long edges. Frames 'end_pos' (+x end face) and 'end_neg'
(-x end face). Model file of models/gen_tutoring.py.""")


def _sphere_corners(size, r: float, xs=None) -> list[Shape]:
    """Contact spheres of radius ``r`` inside the corners (and at ``xs`` along x) of a box."""
    hx, hy, hz = (0.5 * v - r for v in size)
    xs = (hx, -hx) if xs is None else xs
    return [Shape("sphere", (r,), (x, sy * hy, sz * hz), visual=False)
            for x in xs for sy in (-1, 1) for sz in (-1, 1)]


def tutoring_block_sdf(color_name: str, rgba: tuple) -> str:
    """A 5 cm block as ``models/generate.block_sdf`` (0.1 kg, same friction), with eight
    corner contact spheres added to the box."""
    name = f"tutoring_block_{color_name}"
    size = (BLOCK_SIDE,) * 3
    shapes = [Shape("box", size)] + _sphere_corners(size, 0.004)
    link = Link(name, 0.1, shapes, rgba, mu=(0.7, 0.8))
    return simple_sdf(name, link, [], f"""
{name}: {color_name} cube of side {BLOCK_SIDE} m, 0.1 kg, link frame at its centre (as
block_{color_name}); contact geometry: the box plus eight spheres of radius 4 mm in its
corners: with
point contact a box resting on a box sinks into it (measured: 5 mm in 3 s for a block on a
block at a 2 ms step), a sphere on a box does not. Model file of models/gen_tutoring.py.""")


def tutoring_table_sdf() -> str:
    """SDFormat of the ``tutoring_table`` (welded by the loader)."""
    top_z, th = TUTORING_TABLE_HEIGHT, 0.04
    lx, ly = TUTORING_TABLE_DEPTH, TUTORING_TABLE_WIDTH
    shapes = [Shape("box", (lx, ly, th), (0, 0, top_z - th / 2))]
    leg_h = top_z - th
    for sx in (-1, 1):
        for sy in (-1, 1):
            shapes.append(Shape("box", (0.05, 0.05, leg_h),
                                (sx * (lx / 2 - 0.05), sy * (ly / 2 - 0.05), leg_h / 2)))
    link = Link("tutoring_table", 25.0, shapes, (0.75, 0.75, 0.78, 1.0), mu=(0.6, 0.7))
    return simple_sdf("tutoring_table", link, [Frame("top", "tutoring_table",
                                                     (0, 0, top_z))], f"""
tutoring_table: counter-height table, top {lx} m deep (x) x {ly} m wide (y), upper surface
{top_z} m above the link frame (at the floor, centre of the footprint); four legs. Frame
'top' is the centre of the top surface. Welded by the loader. Model file of
models/gen_tutoring.py.""")
