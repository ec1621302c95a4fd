"""Generator of every model file of the ``lfd_drake_models`` Drake package (``models/``).

The committed files beside ``package.xml`` are plain data; this module only exists so that
they can be regenerated consistently::

    python -m lfd_drake.models.generate            # rewrites the committed files
    python -m lfd_drake.models.generate --out DIR  # writes them under DIR instead

Tests check that the committed files equal :func:`all_files`. The human is also generated on
the fly for any body height by :func:`human_sdf` (loaded into a plant by
:func:`lfd_drake.systems.models.add_human`). This module imports neither pydrake nor
anything of :mod:`lfd_drake`: numpy only.

Every link is described as a list of primitive :class:`Shape` parts. The link's mass is spread
over the parts in proportion to their volume, and the centre of mass and the rotational inertia
about it are computed from the parts (solid box / cylinder / sphere / capsule formulas, shifted
with the parallel-axis theorem), so that inertia always matches the geometry.

Regenerate the committed files with ``python -m lfd_drake.models.generate`` (a test checks
they equal this module's output).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PI = math.pi
HALF_PI = 1.57079632679
#: Origin named in the committed files' comments.
GENERATED_BY = "models/generate.py"

# ----------------------------------------------------------------------------------------------
# Geometry and inertia
# ----------------------------------------------------------------------------------------------


def rot_rpy(rpy) -> np.ndarray:
    """Rotation matrix of fixed-axis roll-pitch-yaw angles (R = Rz(y) Ry(p) Rx(r))."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass
class Shape:
    """One primitive part of a link: ``kind`` in box/cylinder/sphere/capsule.

    ``size`` is (x, y, z) for a box, (radius, length) for a cylinder or capsule (axis along
    the shape's local z), (radius,) for a sphere. ``xyz``/``rpy`` place it in the link frame.
    """

    kind: str
    size: tuple
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    visual: bool = True
    collision: bool = True

    def volume(self) -> float:
        if self.kind == "box":
            return float(np.prod(self.size))
        if self.kind == "cylinder":
            r, h = self.size
            return PI * r * r * h
        if self.kind == "sphere":
            return 4.0 / 3.0 * PI * self.size[0] ** 3
        if self.kind == "capsule":
            r, h = self.size
            return PI * r * r * h + 4.0 / 3.0 * PI * r**3
        raise ValueError(self.kind)

    def unit_inertia(self) -> np.ndarray:
        """Inertia per unit mass about the part's centre, in the part's own frame."""
        if self.kind == "box":
            x, y, z = self.size
            return np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) / 12.0
        if self.kind == "cylinder":
            r, h = self.size
            a = (3 * r * r + h * h) / 12.0
            return np.diag([a, a, r * r / 2.0])
        if self.kind == "sphere":
            r = self.size[0]
            return np.eye(3) * 0.4 * r * r
        if self.kind == "capsule":
            r, h = self.size
            mc = PI * r * r * h
            mh = 2.0 / 3.0 * PI * r**3  # one hemisphere
            m = mc + 2 * mh
            izz = mc * r * r / 2 + 2 * mh * 0.4 * r * r
            # Cylinder part plus two hemispheres shifted along the axis (standard result).
            ixx = mc * (h * h / 12 + r * r / 4) + 2 * mh * (0.4 * r * r + h * h / 4 + 3 * h * r / 8)
            return np.diag([ixx, ixx, izz]) / m
        raise ValueError(self.kind)


def mass_properties(mass: float, shapes: list[Shape]) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass and inertia about it (link frame) of ``shapes`` with total ``mass``."""
    parts = [s for s in shapes if s.collision or s.visual]
    vols = np.array([s.volume() for s in parts])
    masses = mass * vols / vols.sum()
    com = sum(m * np.array(s.xyz, float) for m, s in zip(masses, parts, strict=True)) / mass
    inertia = np.zeros((3, 3))
    for m, s in zip(masses, parts, strict=True):
        rot = rot_rpy(s.rpy)
        d = np.array(s.xyz, float) - com
        inertia += m * rot @ s.unit_inertia() @ rot.T
        inertia += m * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


def f(x: float) -> str:
    """Compact decimal formatting that round-trips to 1e-9."""
    s = f"{x:.9f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def vec(v) -> str:
    return " ".join(f(x) for x in v)


# ----------------------------------------------------------------------------------------------
# SDFormat writer
# ----------------------------------------------------------------------------------------------

DEFAULT_MU = (0.6, 0.7)  # (dynamic, static) Coulomb friction


@dataclass
class Link:
    """A link: its pose (relative to ``relative_to``, model frame if None), mass, parts."""

    name: str
    mass: float
    shapes: list[Shape]
    color: tuple = (0.7, 0.7, 0.7, 1.0)
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    relative_to: str | None = None
    mu: tuple = DEFAULT_MU
    #: Published mass properties ``(com xyz, (ixx, ixy, ixz, iyy, iyz, izz))`` in the link
    #: frame; None: computed from ``shapes`` (:func:`mass_properties`).
    inertial: tuple | None = None


def link_mass_properties(link: Link) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass and inertia about it of ``link``: its published ``inertial`` if given,
    else computed from its shapes."""
    if link.inertial is None:
        return mass_properties(link.mass, link.shapes)
    com, (ixx, ixy, ixz, iyy, iyz, izz) = link.inertial
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], float)
    return np.array(com, float), inertia


@dataclass
class Joint:
    """A joint; ``kind`` is revolute/prismatic/fixed. Actuated if ``gains`` is not None."""

    name: str
    kind: str
    parent: str
    child: str
    axis: tuple = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0
    gains: tuple | None = None  # (p, d)


@dataclass
class Frame:
    name: str
    attached_to: str
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)


@dataclass
class Model:
    name: str
    links: list[Link]
    joints: list[Joint] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)
    comment: str = ""
    self_collision: bool = False  # if False, all collisions among the model's links are filtered


def _material(color) -> str:
    c = vec(color)
    return f"<material><ambient>{c}</ambient><diffuse>{c}</diffuse></material>"


def _sdf_geometry(s: Shape) -> str:
    if s.kind == "box":
        return f"<box><size>{vec(s.size)}</size></box>"
    if s.kind == "sphere":
        return f"<sphere><radius>{f(s.size[0])}</radius></sphere>"
    r, h = s.size
    return f"<{s.kind}><radius>{f(r)}</radius><length>{f(h)}</length></{s.kind}>"


def _sdf_link(link: Link, ind: str = "    ") -> list[str]:
    com, inertia = link_mass_properties(link)
    rel = f' relative_to="{link.relative_to}"' if link.relative_to else ""
    out = [f'{ind}<link name="{link.name}">',
           f"{ind}  <pose{rel}>{vec(link.xyz)} {vec(link.rpy)}</pose>",
           f"{ind}  <inertial>",
           f"{ind}    <pose>{vec(com)} 0 0 0</pose>",
           f"{ind}    <mass>{f(link.mass)}</mass>",
           f"{ind}    <inertia><ixx>{f(inertia[0, 0])}</ixx><ixy>{f(inertia[0, 1])}</ixy>"
           f"<ixz>{f(inertia[0, 2])}</ixz><iyy>{f(inertia[1, 1])}</iyy>"
           f"<iyz>{f(inertia[1, 2])}</iyz><izz>{f(inertia[2, 2])}</izz></inertia>",
           f"{ind}  </inertial>"]
    for i, s in enumerate(link.shapes):
        pose = f"<pose>{vec(s.xyz)} {vec(s.rpy)}</pose>"
        geom = _sdf_geometry(s)
        if s.visual:
            out.append(f'{ind}  <visual name="visual_{i}">{pose}<geometry>{geom}</geometry>'
                       f"{_material(link.color)}</visual>")
        if s.collision:
            out += [f'{ind}  <collision name="collision_{i}">{pose}<geometry>{geom}</geometry>',
                    f"{ind}    <drake:proximity_properties><drake:mu_dynamic>{f(link.mu[0])}"
                    f"</drake:mu_dynamic><drake:mu_static>{f(link.mu[1])}</drake:mu_static>"
                    f"</drake:proximity_properties>",
                    f"{ind}  </collision>"]
    out.append(f"{ind}</link>")
    return out


def _sdf_joint(j: Joint, ind: str = "    ") -> list[str]:
    out = [f'{ind}<joint name="{j.name}" type="{j.kind}">',
           f"{ind}  <parent>{j.parent}</parent><child>{j.child}</child>"]
    if j.kind != "fixed":
        out.append(f"{ind}  <axis><xyz>{vec(j.axis)}</xyz><limit><lower>{f(j.lower)}</lower>"
                   f"<upper>{f(j.upper)}</upper><effort>{f(j.effort if j.gains else 0)}</effort>"
                   f"<velocity>{f(j.velocity)}</velocity></limit></axis>")
        if j.gains:
            out.append(f'{ind}  <drake:controller_gains p="{f(j.gains[0])}" d="{f(j.gains[1])}"/>')
    out.append(f"{ind}</joint>")
    return out


def model_to_sdf(model: Model) -> str:
    """SDFormat 1.9 text of ``model``."""
    out = ['<?xml version="1.0"?>']
    if model.comment:
        out.append("<!--")
        out += ["  " + line if line else "" for line in model.comment.strip("\n").split("\n")]
        out.append("-->")
    out += ['<sdf version="1.9" xmlns:drake="http://drake.mit.edu">',
            f'  <model name="{model.name}">']
    for link in model.links:
        out += _sdf_link(link)
    for j in model.joints:
        out += _sdf_joint(j)
    for fr in model.frames:
        out.append(f'    <frame name="{fr.name}" attached_to="{fr.attached_to}">'
                   f"<pose>{vec(fr.xyz)} {vec(fr.rpy)}</pose></frame>")
    if not model.self_collision and len(model.links) > 1:
        out.append('    <drake:collision_filter_group name="no_self_collision">')
        out += [f"      <drake:member>{link.name}</drake:member>" for link in model.links]
        out.append("      <drake:ignored_collision_filter_group>no_self_collision"
                   "</drake:ignored_collision_filter_group>")
        out.append("    </drake:collision_filter_group>")
    out += ["  </model>", "</sdf>", ""]
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------
# URDF writer (used for Baxter: joint origins are parent-relative there)
# ----------------------------------------------------------------------------------------------


def _urdf_geometry(s: Shape) -> str:
    if s.kind == "box":
        return f'<box size="{vec(s.size)}"/>'
    if s.kind == "sphere":
        return f'<sphere radius="{f(s.size[0])}"/>'
    r, h = s.size
    if s.kind == "capsule":
        return f'<drake:capsule radius="{f(r)}" length="{f(h)}"/>'
    return f'<cylinder radius="{f(r)}" length="{f(h)}"/>'


def _urdf_link(link: Link) -> list[str]:
    com, inertia = link_mass_properties(link)
    out = [f'  <link name="{link.name}">',
           "    <inertial>",
           f'      <origin xyz="{vec(com)}" rpy="0 0 0"/>',
           f'      <mass value="{f(link.mass)}"/>',
           f'      <inertia ixx="{f(inertia[0, 0])}" ixy="{f(inertia[0, 1])}" '
           f'ixz="{f(inertia[0, 2])}" iyy="{f(inertia[1, 1])}" iyz="{f(inertia[1, 2])}" '
           f'izz="{f(inertia[2, 2])}"/>',
           "    </inertial>"]
    for s in link.shapes:
        origin = f'<origin xyz="{vec(s.xyz)}" rpy="{vec(s.rpy)}"/>'
        geom = _urdf_geometry(s)
        if s.visual:
            out.append(f'    <visual>{origin}<geometry>{geom}</geometry>'
                       f'<material><color rgba="{vec(link.color)}"/></material></visual>')
        if s.collision:
            out += [f"    <collision>{origin}<geometry>{geom}</geometry>",
                    f'      <drake:proximity_properties><drake:mu_dynamic value="{f(link.mu[0])}"/>'
                    f'<drake:mu_static value="{f(link.mu[1])}"/></drake:proximity_properties>',
                    "    </collision>"]
    out.append("  </link>")
    return out


@dataclass
class UJoint:
    """URDF joint with parent-relative origin. ``mimic`` = (joint, multiplier, offset)."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple
    rpy: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0
    gains: tuple | None = None
    mimic: tuple | None = None


def urdf_text(name: str, links: list[Link], joints: list[UJoint], frames: list[Frame],
              comment: str) -> str:
    out = ['<?xml version="1.0"?>', "<!--"]
    out += ["  " + line if line else "" for line in comment.strip("\n").split("\n")]
    out += ["-->", f'<robot name="{name}" xmlns:drake="http://drake.mit.edu">']
    for link in links:
        out += _urdf_link(link)
    for j in joints:
        out.append(f'  <joint name="{j.name}" type="{j.kind}">')
        out.append(f'    <parent link="{j.parent}"/><child link="{j.child}"/>')
        out.append(f'    <origin xyz="{vec(j.xyz)}" rpy="{vec(j.rpy)}"/>')
        if j.kind != "fixed":
            out.append(f'    <axis xyz="{vec(j.axis)}"/>')
            out.append(f'    <limit lower="{f(j.lower)}" upper="{f(j.upper)}" '
                       f'effort="{f(j.effort)}" velocity="{f(j.velocity)}"/>')
        if j.mimic:
            out.append(f'    <mimic joint="{j.mimic[0]}" multiplier="{f(j.mimic[1])}" '
                       f'offset="{f(j.mimic[2])}"/>')
        out.append("  </joint>")
    for j in joints:
        if j.gains is None:
            continue
        out += [f'  <transmission name="{j.name}_transmission">',
                "    <type>transmission_interface/SimpleTransmission</type>",
                f'    <joint name="{j.name}"><hardwareInterface>EffortJointInterface'
                "</hardwareInterface></joint>",
                f'    <actuator name="{j.name}_motor"><mechanicalReduction>1</mechanicalReduction>'
                f'<drake:controller_gains p="{f(j.gains[0])}" d="{f(j.gains[1])}"/></actuator>',
                "  </transmission>"]
    for fr in frames:
        out.append(f'  <frame name="{fr.name}" link="{fr.attached_to}" xyz="{vec(fr.xyz)}" '
                   f'rpy="{vec(fr.rpy)}"/>')
    out.append('  <drake:collision_filter_group name="no_self_collision">')
    out += [f'    <drake:member link="{link.name}"/>' for link in links]
    out.append('    <drake:ignored_collision_filter_group name="no_self_collision"/>')
    out.append("  </drake:collision_filter_group>")
    out += ["</robot>", ""]
    return "\n".join(out)


def segment_cylinder(radius: float, end: tuple, **kw) -> Shape:
    """Cylinder from the link origin to ``end`` (``end`` along one axis of the link frame)."""
    e = np.array(end, float)
    axis = int(np.argmax(np.abs(e)))
    length = float(np.linalg.norm(e))
    rpy = {0: (0.0, HALF_PI, 0.0), 1: (HALF_PI, 0.0, 0.0), 2: (0.0, 0.0, 0.0)}[axis]
    return Shape("cylinder", (radius, length), tuple(e / 2), rpy, **kw)


# ----------------------------------------------------------------------------------------------
# Baxter
# ----------------------------------------------------------------------------------------------

# Published values: Rethink Robotics' baxter_common, release 1.2.0 (baxter_description:
# urdf/baxter_base/baxter_base.urdf.xacro for the torso, head and arms; the electric gripper
# of urdf/electric_gripper/ with its default extended narrow fingers and paddle tips, in
# finger slot 2). Geometry stays primitive; kinematics, limits, masses and the published
# inertias of s0..hand are the published numbers.
BAXTER_ARM = [
    # joint, xyz, rpy, lower, upper, velocity, effort, child link, child mass, radius
    ("s0", (0.055695, 0, 0.011038), (0, 0, 0), -1.70167993878, 1.70167993878, 1.5, 50.0,
     "upper_shoulder", 5.70044, 0.06),
    ("s1", (0.069, 0, 0.27035), (-HALF_PI, 0, 0), -2.147, 1.047, 1.5, 50.0,
     "lower_shoulder", 3.22698, 0.055),
    ("e0", (0.102, 0, 0), (HALF_PI, 0, HALF_PI), -3.05417993878, 3.05417993878, 1.5, 50.0,
     "upper_elbow", 4.31272, 0.05),
    ("e1", (0.069, 0, 0.26242), (-HALF_PI, -HALF_PI, 0), -0.05, 2.618, 1.5, 50.0,
     "lower_elbow", 2.07206, 0.045),
    ("w0", (0.10359, 0, 0), (HALF_PI, 0, HALF_PI), -3.059, 3.059, 4.0, 15.0,
     "upper_forearm", 2.24665, 0.04),
    ("w1", (0.01, 0, 0.2707), (-HALF_PI, -HALF_PI, 0), -HALF_PI, 2.094, 4.0, 15.0,
     "lower_forearm", 1.60979, 0.04),
    ("w2", (0.115975, 0, 0), (HALF_PI, 0, HALF_PI), -3.059, 3.059, 4.0, 15.0,
     "wrist", 0.35093, 0.035),
]
#: Published centres of mass and inertia tensors (ixx, ixy, ixz, iyy, iyz, izz) of the arm
#: links and the hand, in the link frames (which are the joint child frames).
BAXTER_INERTIALS = {
    "upper_shoulder": ((0.01783, 0.00086, 0.19127),
                       (0.04709102262, 0.00012787556, 0.00614870039, 0.03766976455,
                        0.00078086899, 0.03595988478)),
    "lower_shoulder": ((0.06845, 0.00269, -0.00529),
                       (0.01175209419, -0.00030096398, 0.00207675762, 0.0278859752,
                        -0.00018821993, 0.02078749298)),
    "upper_elbow": ((-0.00276, 0.00132, 0.18086),
                    (0.02661733557, 0.00029270634, 0.00392189887, 0.02844355207,
                     0.0010838933, 0.01248008322)),
    "lower_elbow": ((0.02611, 0.00159, -0.01117),
                    (0.00711582686, 0.00036036173, 0.0007459496, 0.01318227876,
                     -0.00019663418, 0.00926852064)),
    "upper_forearm": ((-0.00168, 0.0046, 0.13952),
                      (0.01667742825, 0.00018403705, 0.00018657629, 0.01675457264,
                       -0.00064732352, 0.0037463115)),
    "lower_forearm": ((0.06041, 0.00697, 0.006),
                      (0.00387607152, -0.00044384784, -0.00021115038, 0.00700537914,
                       0.00015348067, 0.0055275524)),
    "wrist": ((0.00198, 0.00125, 0.01855),
              (0.00025289155, 0.00000575311, -0.00000159345, 0.0002688601, -0.00000519818,
               0.0003074118)),
    "hand": ((0.01093, 0.00042, -0.01532),
             (0.00017588, 0.00000147073, 0.0000243633, 0.00021166377, 0.00000172689,
              0.00023745397)),
}
BAXTER_HAND_OFFSET = 0.11355
BAXTER_HAND_MASS = 0.19125
BAXTER_PEDESTAL_HEIGHT = 0.93
BAXTER_TORSO_MASS = 35.336455
BAXTER_PEDESTAL_MASS = 60.86397744
BAXTER_HEAD_PAN_ORIGIN = (0.06, 0.0, 0.686)
BAXTER_HEAD_PAN_LIMIT = 1.3963
#: Published head (pan body) and screen masses.
BAXTER_HEAD_MASS, BAXTER_SCREEN_MASS = 0.547767, 0.440171
# Electric gripper (published): base 0.3 kg, its finger mount plane 0.045 m along the hand z
# (gripper base 0.025 + 0.02), extended narrow fingers 0.1127 m long (0.02 kg) with paddle
# tips (0.01 kg): endpoint {side}_gripper at hand + 0.1577 m, pad centre 0.015 m below it.
BAXTER_GRIPPER_BASE_MASS = 0.3
BAXTER_FINGER_MASS = 0.02 + 0.01  # finger + paddle tip
BAXTER_FINGER_BASE_Z = 0.045
BAXTER_FINGER_LENGTH = 0.1127
BAXTER_GRIPPER_FRAME_Z = BAXTER_FINGER_BASE_Z + BAXTER_FINGER_LENGTH  # 0.1577, the endpoint
BAXTER_PAD_FRAME_Z = BAXTER_GRIPPER_FRAME_Z - 0.015  # 0.1427, the pad centre
#: Finger stroke (published prismatic joint limit) and the half opening at the pads when
#: closed: opening = 2 (BAXTER_PAD_HALF_GAP + q), 16 .. 57.7 mm.
BAXTER_FINGER_STROKE = 0.020833
BAXTER_PAD_HALF_GAP = 0.008
BAXTER_GRIPPER_EFFORT = 20.0
BAXTER_GRIPPER_VELOCITY = 0.2  # ours: the published 5.0 m/s is a simulator placeholder


#: Head tilt joint of the ``baxter_head_tilt`` variant (not on the real Baxter): lower, upper
#: (rad; positive pitches the screen down), velocity (rad/s), effort (N m).
BAXTER_HEAD_TILT_LIMITS = (-0.35, 0.85, 2.0, 10.0)


def _baxter_head(head_tilt: bool, dark) -> tuple[list[Link], list[UJoint]]:
    """Head links and joints: pan only, or pan then tilt (``head_tilt``)."""
    head_shapes = [Shape("box", (0.03, 0.26, 0.18), (0.1, 0, 0.0)),
                   Shape("cylinder", (0.03, 0.06), (0.05, 0, 0), (0, HALF_PI, 0))]
    lim = BAXTER_HEAD_PAN_LIMIT
    if not head_tilt:
        return ([Link("head", BAXTER_HEAD_MASS + BAXTER_SCREEN_MASS, head_shapes, dark)],
                [UJoint("head_pan", "revolute", "base", "head", BAXTER_HEAD_PAN_ORIGIN,
                        lower=-lim, upper=lim, velocity=2.0, effort=10.0,
                        gains=(100.0, 5.0))])
    lo, up, vel, eff = BAXTER_HEAD_TILT_LIMITS
    links = [Link("head_pan_link", BAXTER_HEAD_MASS,
                  [Shape("cylinder", (0.03, 0.04), (0, 0, -0.02))], dark),
             Link("head", BAXTER_SCREEN_MASS, head_shapes, dark)]
    joints = [UJoint("head_pan", "revolute", "base", "head_pan_link", BAXTER_HEAD_PAN_ORIGIN,
                     lower=-lim, upper=lim, velocity=2.0, effort=10.0, gains=(100.0, 5.0)),
              UJoint("head_tilt", "revolute", "head_pan_link", "head", (0, 0, 0),
                     axis=(0, 1, 0), lower=lo, upper=up, velocity=vel, effort=eff,
                     gains=(100.0, 5.0))]
    return links, joints


def _baxter_gripper(side: str, dark, grey) -> tuple[list[Link], list[UJoint], list[Frame]]:
    """Hand, electric gripper base, two fingers (one actuated, one mimic) and grasp frames."""
    hand = f"{side}_hand"
    links = [Link(hand, BAXTER_HAND_MASS,
                  [Shape("cylinder", (0.04, 0.0464), (0, 0, -0.0232))], grey,
                  inertial=BAXTER_INERTIALS["hand"]),
             # Gripper base: a cylinder along the hand y axis (the opening direction).
             Link(f"{side}_gripper_base", BAXTER_GRIPPER_BASE_MASS,
                  [Shape("cylinder", (0.029, 0.1), (0, 0, 0.025), (HALF_PI, 0, 0))], dark)]
    joints = [UJoint(f"{side}_gripper_base_fixed", "fixed", hand, f"{side}_gripper_base",
                     (0, 0, 0))]
    # finger_a is driven by {side}_gripper (opening along +y of the hand), finger_b mirrors
    # it via <mimic> (along -y). q = stroke from closed, in [0, 0.020833]; the pads' inner
    # faces are BAXTER_PAD_HALF_GAP + q from the hand's z axis.
    z_shaft = BAXTER_FINGER_BASE_Z + BAXTER_FINGER_LENGTH / 2
    for finger, ay in (("a", 1.0), ("b", -1.0)):
        fl = f"{side}_finger_{finger}"
        shaft = Shape("box", (0.01, 0.0135, BAXTER_FINGER_LENGTH),
                      (0, ay * (BAXTER_PAD_HALF_GAP + 0.001 + 0.00675), z_shaft))
        pad = Shape("box", (0.042, 0.0065, 0.037),
                    (0, ay * (BAXTER_PAD_HALF_GAP + 0.00325), BAXTER_PAD_FRAME_Z))
        links.append(Link(fl, BAXTER_FINGER_MASS, [shaft, pad], dark))
        joints.append(UJoint(
            f"{side}_gripper" if finger == "a" else f"{side}_gripper_mimic", "prismatic",
            f"{side}_gripper_base", fl, (0, 0, 0), axis=(0, ay, 0), lower=0.0,
            upper=BAXTER_FINGER_STROKE, velocity=BAXTER_GRIPPER_VELOCITY,
            effort=BAXTER_GRIPPER_EFFORT,
            gains=(2000.0, 40.0) if finger == "a" else None,
            mimic=None if finger == "a" else (f"{side}_gripper", 1.0, 0.0)))
    frames = [Frame(f"{side}_gripper_frame", hand, (0, 0, BAXTER_GRIPPER_FRAME_Z)),
              Frame(f"{side}_pad_frame", hand, (0, 0, BAXTER_PAD_FRAME_Z))]
    return links, joints, frames


def baxter_urdf(head_tilt: bool = False) -> str:
    """URDF text of Baxter; with ``head_tilt`` the ``baxter_head_tilt`` variant.

    The variant adds a revolute joint ``head_tilt`` (about the head's pitch axis y, positive
    looks down) between the pan link ``head_pan_link`` and the camera-bearing ``head``.
    """
    dark, red, grey = (0.2, 0.2, 0.2, 1.0), (0.75, 0.1, 0.1, 1.0), (0.55, 0.55, 0.6, 1.0)
    h = BAXTER_PEDESTAL_HEIGHT
    links = [
        Link("base", BAXTER_TORSO_MASS, [Shape("box", (0.28, 0.32, 0.62), (-0.04, 0, 0.21))],
             red),
        Link("pedestal", BAXTER_PEDESTAL_MASS, [
            Shape("cylinder", (0.09, h - 0.15), (-0.04, 0, -h / 2 - 0.025)),
            Shape("box", (0.7, 0.7, 0.05), (-0.04, 0, -h + 0.025)),
            Shape("box", (0.3, 0.3, 0.05), (-0.04, 0, -0.075))], dark),
    ]
    joints = [UJoint("pedestal_fixed", "fixed", "base", "pedestal", (0, 0, 0))]
    head_links, head_joints = _baxter_head(head_tilt, dark)
    links += head_links
    joints += head_joints
    frames = []
    for side, sy in (("right", -1.0), ("left", 1.0)):
        mount = f"{side}_arm_mount"
        links.append(Link(mount, 0.5, [Shape("cylinder", (0.06, 0.02), (0, 0, 0.01))], grey))
        joints.append(UJoint(f"{side}_arm_mount_fixed", "fixed", "base", mount,
                             (0.024645, sy * 0.219645, 0.118588), (0, 0, sy * 0.7854)))
        parent = mount
        for k, (jn, xyz, rpy, lo, up, vel, eff, child, mass, rad) in enumerate(BAXTER_ARM):
            # The geometry of link k runs from its origin to the next joint's origin.
            nxt = BAXTER_ARM[k + 1][1] if k + 1 < len(BAXTER_ARM) else (0, 0, BAXTER_HAND_OFFSET)
            e = np.array(nxt, float)
            main = int(np.argmax(np.abs(e)))
            end = tuple(e[i] if i == main else 0.0 for i in range(3))
            shapes = [segment_cylinder(rad, end)]
            lateral = e - np.array(end)
            if np.linalg.norm(lateral) > 1e-6:
                # Joint housing reaching the sideways offset of the next joint.
                shapes.append(Shape("sphere", (rad,), tuple(e)))
            p, d = (3000.0, 60.0) if eff > 20 else (800.0, 12.0)
            color = red if k % 2 == 0 else dark
            links.append(Link(f"{side}_{child}", mass, shapes, color,
                              inertial=BAXTER_INERTIALS[child]))
            joints.append(UJoint(f"{side}_{jn}", "revolute", parent, f"{side}_{child}", xyz, rpy,
                                 lower=lo, upper=up, velocity=vel, effort=eff, gains=(p, d)))
            parent = f"{side}_{child}"
        joints.append(UJoint(f"{side}_hand_fixed", "fixed", parent, f"{side}_hand",
                             (0, 0, BAXTER_HAND_OFFSET)))
        g_links, g_joints, g_frames = _baxter_gripper(side, dark, grey)
        links += g_links
        joints += g_joints
        frames += g_frames
    comment = """
Baxter (Rethink Robotics) built from primitive shapes, with the published description
(baxter_common 1.2.0, default electric gripper with extended narrow fingers and paddle
tips): joint origins, axes, position/velocity/effort limits of s0..w2, head pan limits,
link masses, and the published centres of mass and inertia tensors of s0..hand. Link
geometry is approximate (cylinders along each link); the other inertias (torso, pedestal,
head, gripper base, fingers) are computed from the masses and shapes. The 'base' link is
the torso; the 'pedestal' link (welded to it) puts the torso base frame 0.93 m above the
floor. The loader welds 'base' to the world.
Gripper: {side}_gripper_base (0.3 kg) on the hand; one actuated prismatic joint
{side}_gripper (finger stroke from closed, 0..0.020833 m, 20 N) drives {side}_finger_a;
{side}_finger_b follows through a URDF <mimic> joint {side}_gripper_mimic (needs the SAP
discrete solver). Opening between the pads 16..57.7 mm. {side}_gripper_frame is the
published endpoint (hand + 0.1577 m along z), {side}_pad_frame the pad centre (hand +
0.1427 m). All self-collisions are filtered.
"""
    if head_tilt:
        comment += """Variant with a pan-tilt head (an addition: the real Baxter has no tilt joint):
head_tilt (about y of head_pan_link, positive looks down, -0.35..0.85 rad) carries 'head'.
"""
    comment += f"Generated by {GENERATED_BY}.\n"
    return urdf_text("baxter_head_tilt" if head_tilt else "baxter", links, joints, frames,
                     comment)


# ----------------------------------------------------------------------------------------------
# arm6 (UR5-like)
# ----------------------------------------------------------------------------------------------

UR_D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
UR_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR_ALPHA = (HALF_PI, 0.0, 0.0, HALF_PI, -HALF_PI, 0.0)
UR_MASSES = (3.7, 8.393, 2.275, 1.219, 1.219, 0.1879)
UR_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
UR_LINKS = ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
            "wrist_3_link")


def arm6_sdf() -> str:
    """Link i's frame sits on joint i's axis (its z axis), at offset d_i along it.

    Pose of link i in link i-1 is Tx(a_{i-1}) Rx(alpha_{i-1}) Tz(d_i) (DH parameters); this
    reproduces the DH chain exactly, and link 6's frame is the DH tool frame (the flange).
    """
    blue, grey = (0.3, 0.45, 0.75, 1.0), (0.75, 0.75, 0.78, 1.0)
    links = [Link("base_link", 4.0, [Shape("cylinder", (0.075, 0.06), (0, 0, 0.03))], grey)]
    joints = []
    parent = "base_link"
    for i in range(6):
        a_prev = UR_A[i - 1] if i > 0 else 0.0
        alpha_prev = UR_ALPHA[i - 1] if i > 0 else 0.0
        rot = rot_rpy((alpha_prev, 0.0, 0.0))
        xyz = np.array([a_prev, 0.0, 0.0]) + rot @ np.array([0.0, 0.0, UR_D[i]])
        # Geometry: a joint housing on the axis, plus a segment to the next joint's origin.
        rad = (0.06, 0.06, 0.05, 0.045, 0.045, 0.04)[i]
        shapes = [Shape("cylinder", (rad, 2.0 * rad), (0, 0, 0))]
        if i < 5:
            a, alpha, d_next = UR_A[i], UR_ALPHA[i], UR_D[i + 1]
            nxt = np.array([a, 0.0, 0.0]) + rot_rpy((alpha, 0.0, 0.0)) @ np.array([0, 0, d_next])
            if abs(a) > 1e-9:
                shapes.append(segment_cylinder(rad * 0.8, (a, 0, 0)))
            if abs(d_next) > 1e-9 and i in (3, 4):
                shapes.append(segment_cylinder(rad * 0.8, tuple(nxt)))
        else:
            shapes = [Shape("cylinder", (rad, 0.03), (0, 0, -0.015))]
        links.append(Link(UR_LINKS[i], UR_MASSES[i], shapes, blue if i % 2 == 0 else grey,
                          tuple(xyz), (alpha_prev, 0, 0), parent))
        lim = PI if UR_JOINTS[i] == "elbow" else 2 * PI
        effort = 150.0 if i < 3 else 28.0
        gains = (4000.0, 200.0) if i < 3 else (600.0, 20.0)
        joints.append(Joint(UR_JOINTS[i], "revolute", parent, UR_LINKS[i], (0, 0, 1), -lim, lim,
                            3.15, effort, gains))
        parent = UR_LINKS[i]
    comment = """
arm6: a 6-DOF industrial arm with UR5-like kinematics (DH d1=0.089159, a2=-0.425,
a3=-0.39225, d4=0.10915, d5=0.09465, d6=0.0823; alpha = pi/2, 0, 0, pi/2, -pi/2, 0).
Every joint rotates about the z axis of its child link frame. Link i's frame is placed at
Tx(a_{i-1}) Rx(alpha_{i-1}) Tz(d_i) from link i-1, so at zero angles the arm is stretched
along -x of the base. Frame 'flange' is the tool flange (z out of the flange).
The loader welds base_link to the world. All self-collisions are filtered.
""" + f"Generated by {GENERATED_BY}.\n"
    model = Model("arm6", links, joints, [Frame("flange", "wrist_3_link")], comment)
    return model_to_sdf(model)


# ----------------------------------------------------------------------------------------------
# lift_rig
# ----------------------------------------------------------------------------------------------

LIFT_X = 0.45  # gripper distance in front of the rig's base frame


def lift_rig_sdf() -> str:
    grey, skin, dark = (0.6, 0.6, 0.65, 1.0), (0.85, 0.7, 0.6, 1.0), (0.25, 0.25, 0.3, 1.0)
    base = Link("base", 40.0, [
        Shape("box", (0.5, 0.5, 0.04), (0, 0, 0.02)),                   # foot plate
        Shape("box", (0.2, 0.36, 1.45), (0, 0, 0.04 + 1.45 / 2)),       # torso column
        Shape("sphere", (0.06,), (0.05, -0.2, 1.42)),                   # shoulder
        Shape("cylinder", (0.045, 0.3), (0.05, -0.2, 1.27)),            # upper arm
        Shape("box", (0.06, 0.06, 1.1), (LIFT_X + 0.06, 0, 0.04 + 0.55)),  # guide rail
    ], grey)
    gripper = Link("gripper", 1.0, [Shape("box", (0.08, 0.1, 0.06), (0, 0, 0)),
                                    Shape("box", (0.02, 0.06, 0.06), (-0.05, 0, 0))], dark,
                   (LIFT_X, 0, 0))
    joint = Joint("lift_z", "prismatic", "base", "gripper", (0, 0, 1), 0.4, 1.4, 1.0, 200.0,
                  (20000.0, 1500.0))
    comment = """
lift_rig: a humanoid-arm stand-in whose gripper only moves vertically. The base link (torso,
shoulder and upper arm are static visuals on it, plus a guide rail) is welded to the world by
the loader at the floor. The prismatic joint lift_z (axis +z) carries the 1 kg gripper link; its
position equals the gripper height above the base frame (range 0.4 .. 1.4 m, 200 N, 1 m/s;
the loader sets its default position to 0.9 m, as 0 is outside the range).
Frame grip_frame is where scenarios weld a beam end. All self-collisions are filtered.
""" + f"Generated by {GENERATED_BY}.\n"
    del skin
    model = Model("lift_rig", [base, gripper], [joint],
                  [Frame("grip_frame", "gripper", (0, 0, 0))], comment)
    return model_to_sdf(model)


# ----------------------------------------------------------------------------------------------
# Objects
# ----------------------------------------------------------------------------------------------

CONTAINER_INNER = 0.20
CONTAINER_WALL_H = 0.06
CONTAINER_T = 0.005
CONTAINER_HOLE = 0.05
#: Centre of the hole along the +y wall (its x coordinate); 0 = the middle of the wall.
CONTAINER_HOLE_X = 0.0


def container_sdf() -> str:
    s, t, hole, wh = CONTAINER_INNER / 2, CONTAINER_T, CONTAINER_HOLE, CONTAINER_WALL_H
    c = CONTAINER_HOLE_X
    # The hole spans [c - hole/2, c + hole/2] x [s - hole, s]: against the +y wall, away
    # from the corners, so a ball rolled along that wall from either side drops out.
    x_lo, x_hi, y0 = c - hole / 2, c + hole / 2, s - hole
    if not -s < x_lo < x_hi < s:
        raise ValueError("the hole must lie inside the +y wall, away from its corners")
    shapes = [
        # Floor plates (z in [0, t]): everything but the hole.
        Shape("box", (2 * s, y0 + s, t), (0, (y0 - s) / 2, t / 2)),
        Shape("box", (x_lo + s, hole, t), ((x_lo - s) / 2, (y0 + s) / 2, t / 2)),
        Shape("box", (s - x_hi, hole, t), ((x_hi + s) / 2, (y0 + s) / 2, t / 2)),
        # Walls, from the underside to wh above the floor's top.
        Shape("box", (t, 2 * s + 2 * t, wh + t), (s + t / 2, 0, (wh + t) / 2)),
        Shape("box", (t, 2 * s + 2 * t, wh + t), (-s - t / 2, 0, (wh + t) / 2)),
        Shape("box", (2 * s, t, wh + t), (0, s + t / 2, (wh + t) / 2)),
        Shape("box", (2 * s, t, wh + t), (0, -s - t / 2, (wh + t) / 2)),
    ]
    link = Link("container", 0.5, shapes, (0.2, 0.5, 0.8, 1.0), mu=(0.5, 0.6))
    where = "the middle" if c == 0 else f"x = {c} m"
    comment = f"""
container: open box for a ball of radius 0.018 m. Inner floor {CONTAINER_INNER} x
{CONTAINER_INNER} m, walls {wh} m high, plates {t} m thick. The floor is three plates that
leave a square hole of side {hole} m against the +y wall, centred at {where} of that wall
(not in a corner), so a ball rolled along the +y wall from either side drops out, and a
fast one can roll over it. The link frame (and frame 'mount') is the centre of the
underside, z up into the box; frame 'hole' is the centre of the hole (mid-plate height).
Generated by {GENERATED_BY}.
"""
    return model_to_sdf(Model("container", [link], [], [
        Frame("mount", "container"), Frame("hole", "container", (c, (y0 + s) / 2, t / 2))],
        comment))


def simple_sdf(name: str, link: Link, frames: list[Frame], comment: str) -> str:
    return model_to_sdf(Model(name, [link], [], frames, comment
                              + f"\nGenerated by {GENERATED_BY}.\n"))


def bag_sdf() -> str:
    lx, ly, lz = 0.40, 0.18, 0.30
    grip_z = lz + 0.07
    link = Link("bag", 4.0, [
        Shape("box", (lx, ly, lz), (0, 0, lz / 2)),
        Shape("box", (0.02, 0.03, 0.07), (-0.08, 0, lz + 0.035)),
        Shape("box", (0.02, 0.03, 0.07), (0.08, 0, lz + 0.035)),
        Shape("cylinder", (0.012, 0.18), (0, 0, grip_z), (0, HALF_PI, 0)),
    ], (0.45, 0.25, 0.1, 1.0))
    return simple_sdf("bag", link, [Frame("handle", "bag", (0, 0, grip_z))], """
bag: travel bag 0.40 x 0.18 x 0.30 m, 4 kg, link frame at the centre of its bottom face.
The handle (two posts and a grip bar along x) is part of the same rigid link; frame 'handle'
is the centre of the grip bar.""")


def beam_sdf() -> str:
    link = Link("beam", 2.5, [Shape("box", (1.2, 0.05, 0.05))], (0.6, 0.45, 0.25, 1.0))
    return simple_sdf("beam", link, [Frame("end_robot", "beam", (-0.6, 0, 0)),
                                     Frame("end_human", "beam", (0.6, 0, 0))], """
beam: rigid beam 1.2 m along x, 0.05 x 0.05 m section, 2.5 kg; link frame at its centre.
Frames 'end_robot' (-x end) and 'end_human' (+x end).""")


def ball_sdf() -> str:
    link = Link("ball", 0.05, [Shape("sphere", (0.018,))], (0.9, 0.9, 0.9, 1.0), mu=(0.5, 0.6))
    return simple_sdf("ball", link, [], "ball: sphere of radius 0.018 m, 0.05 kg.")


def block_sdf(color_name: str, rgba: tuple) -> str:
    name = f"block_{color_name}"
    link = Link(name, 0.1, [Shape("box", (0.05, 0.05, 0.05))], rgba, mu=(0.7, 0.8))
    return simple_sdf(name, link, [], f"{name}: {color_name} cube of side 0.05 m, 0.1 kg, link "
                      "frame at its centre.")


def obstacle_sdf() -> str:
    link = Link("obstacle", 2.0, [Shape("box", (0.15, 0.15, 0.20), (0, 0, 0.10))],
                (0.95, 0.85, 0.1, 1.0))
    return simple_sdf("obstacle", link, [], "obstacle: yellow box 0.15 x 0.15 x 0.20 m, link "
                      "frame at the centre of its bottom face (welded by the loader).")


def table_sdf() -> str:
    top_z, th, lx, ly = 0.75, 0.04, 1.2, 0.8
    shapes = [Shape("box", (lx, ly, th), (0, 0, top_z - th / 2))]
    leg_h = top_z - th
    for sx in (-1, 1):
        for sy in (-1, 1):
            shapes.append(Shape("box", (0.05, 0.05, leg_h),
                                (sx * (lx / 2 - 0.05), sy * (ly / 2 - 0.05), leg_h / 2)))
    link = Link("table", 20.0, shapes, (0.55, 0.4, 0.25, 1.0), mu=(0.6, 0.7))
    return simple_sdf("table", link, [Frame("top", "table", (0, 0, top_z))], """
table: 1.2 x 0.8 m top whose upper surface is 0.75 m above the link frame (at the floor,
centre of the footprint); four legs. Frame 'top' is the centre of the top surface.
Welded by the loader.""")


# ----------------------------------------------------------------------------------------------
# Human
# ----------------------------------------------------------------------------------------------

#: Segment lengths / landmark heights as fractions of body height H (Drillis & Contini).
HUMAN_LENGTH_RATIOS: dict[str, float] = {
    "shoulder_height": 0.818,
    "shoulder_width": 0.259,
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hand": 0.108,
    "hip_height": 0.530,
    "chin_height": 0.870,
}
#: Segment masses as fractions of body mass M (Winter). The legs get the remainder.
HUMAN_MASS_RATIOS: dict[str, float] = {
    "head_neck": 0.081,
    "trunk": 0.497,
    "upper_arm": 0.028,
    "forearm": 0.016,
    "hand": 0.006,
}
HUMAN_HEIGHT_RANGE = (1.40, 2.10)
_SKIN = (0.87, 0.72, 0.6, 1.0)
_SHIRT = (0.2, 0.35, 0.6, 1.0)
_TROUSERS = (0.2, 0.2, 0.3, 1.0)
_SMALL_MASS = 0.05  # kg, the massless-ish links between the joints of one anatomical joint


def human_body_mass(height_m: float) -> float:
    """Body mass ``M = 23 H^2`` kg (body-mass index 23)."""
    return 23.0 * height_m**2


def human_sdf(height_m: float = 1.75, model_name: str = "human") -> str:
    """SDFormat text of the upper-body human model for a body height ``height_m``.

    Geometry follows Drillis & Contini segment ratios of the height H
    (:data:`HUMAN_LENGTH_RATIOS`): shoulder joint height 0.818 H, shoulder width 0.259 H
    (joint centres at +-0.1295 H), upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, hip height
    0.530 H, chin 0.870 H and head top H. Masses follow Winter's fractions
    (:data:`HUMAN_MASS_RATIOS`) of the body mass M = 23 H^2 kg: head+neck 0.081 M, trunk
    0.497 M, upper arm 0.028 M, forearm 0.016 M, hand 0.006 M; the legs (a visual/collision on
    the pelvis link, feet at z = 0) get the remaining 0.322 M.

    Structure (the human faces +x of its own frame, +y is its left):

    * planar base from the world: ``base_x`` (prismatic x) -> ``base_y`` (prismatic y) ->
      ``base_yaw`` (revolute z) -> ``pelvis`` (at hip height, above the joints' origin);
      joint positions are the pelvis x, y and yaw in the world.
    * ``torso`` welded to the pelvis, ``head`` welded to the torso.
    * per side in {left, right}: ``{side}_shoulder_flex`` (positive raises the arm forward),
      ``{side}_shoulder_abd`` (positive raises it sideways), ``{side}_shoulder_rot`` (positive
      is internal rotation), ``{side}_elbow`` (flexion), ``{side}_wrist_flex`` (flexion towards
      the palm), ``{side}_wrist_dev`` (positive is radial deviation), ending in ``{side}_hand``;
      the links between the joints of the shoulder and wrist carry 0.05 kg each.
      Frame ``{side}_hand_frame`` is the palm centre (middle of the hand segment), axes parallel
      to the hand link. At zero angles the arms hang straight down, palms facing the thighs,
      so the hand frame is at height (0.818 - 0.186 - 0.146 - 0.054) H = 0.432 H.

    All joints are actuated with PD gains (``drake:controller_gains``); the base gains are
    stiff enough to hold the body in place. Self-collisions are filtered.

    Args:
        height_m: Body height H in metres, within [1.40, 2.10].
        model_name: Name of the SDFormat model (the Drake model instance name).

    Returns:
        The SDFormat 1.9 document as a string.

    Raises:
        ValueError: If ``height_m`` is outside [1.40, 2.10].
    """
    lo, hi = HUMAN_HEIGHT_RANGE
    if not (isinstance(height_m, int | float) and lo <= height_m <= hi):
        raise ValueError(f"human height must be in [{lo}, {hi}] m, got {height_m!r}")
    h = float(height_m)
    mass = human_body_mass(h)
    r = HUMAN_LENGTH_RATIOS
    mr = HUMAN_MASS_RATIOS
    hip = r["hip_height"] * h
    sh_z = r["shoulder_height"] * h - hip  # shoulder joints, relative to the pelvis
    sh_y = r["shoulder_width"] * h / 2
    l_ua, l_fa, l_hand = r["upper_arm"] * h, r["forearm"] * h, r["hand"] * h
    chin_z = r["chin_height"] * h - hip
    head_r = (1.0 - r["chin_height"]) * h / 2
    leg_mass = mass * (1.0 - mr["head_neck"] - mr["trunk"] - 2 * (
        mr["upper_arm"] + mr["forearm"] + mr["hand"]))
    leg_r, leg_y = 0.035 * h, 0.05 * h
    pelvis_h = 0.06 * h
    clearance = 0.01  # leg collision geometry stops 1 cm above the floor
    leg_len = hip - pelvis_h / 2 - clearance

    def small(name: str, parent_rel: str, xyz=(0.0, 0.0, 0.0)) -> Link:
        return Link(name, _SMALL_MASS, [Shape("sphere", (0.01,))], _SHIRT, xyz,
                    relative_to=parent_rel)

    links = [
        small("base_x_link", None, (0, 0, hip)),
        small("base_y_link", "base_x_link"),
        Link("pelvis", leg_mass, [
            Shape("box", (0.11 * h, 0.18 * h, pelvis_h)),
            Shape("cylinder", (leg_r, leg_len), (0, leg_y, -pelvis_h / 2 - leg_len / 2)),
            Shape("cylinder", (leg_r, leg_len), (0, -leg_y, -pelvis_h / 2 - leg_len / 2)),
            Shape("box", (0.15 * h, 0.05 * h, clearance), (0.04 * h, leg_y, clearance / 2 - hip),
                  collision=False),
            Shape("box", (0.15 * h, 0.05 * h, clearance), (0.04 * h, -leg_y, clearance / 2 - hip),
                  collision=False),
        ], _TROUSERS, relative_to="base_y_link"),
        Link("torso", mr["trunk"] * mass, [
            Shape("box", (0.12 * h, 0.2 * h, sh_z - pelvis_h / 2 + 0.02 * h),
                  (0, 0, (sh_z + pelvis_h / 2 + 0.02 * h) / 2)),
        ], _SHIRT, relative_to="pelvis"),
        Link("head", mr["head_neck"] * mass, [
            Shape("cylinder", (0.03 * h, chin_z - sh_z), (0, 0, (chin_z + sh_z) / 2)),
            Shape("sphere", (head_r,), (0, 0, chin_z + head_r)),
        ], _SKIN, relative_to="torso"),
    ]
    joints = [
        Joint("base_x", "prismatic", "world", "base_x_link", (1, 0, 0), -10.0, 10.0, 2.0,
              5000.0, (30000.0, 5000.0)),
        Joint("base_y", "prismatic", "base_x_link", "base_y_link", (0, 1, 0), -10.0, 10.0, 2.0,
              5000.0, (30000.0, 5000.0)),
        Joint("base_yaw", "revolute", "base_y_link", "pelvis", (0, 0, 1), -2 * math.pi,
              2 * math.pi, 3.0, 1000.0, (3000.0, 400.0)),
        Joint("torso_fixed", "fixed", "pelvis", "torso"),
        Joint("neck_fixed", "fixed", "torso", "head"),
    ]
    frames = []
    for side, s in (("left", 1.0), ("right", -1.0)):
        flex_l, abd_l = f"{side}_shoulder_flex_link", f"{side}_shoulder_abd_link"
        ua, fa, wr, hand = f"{side}_upper_arm", f"{side}_forearm", f"{side}_wrist_link", \
            f"{side}_hand"
        links += [
            small(flex_l, "torso", (0, s * sh_y, sh_z)),
            small(abd_l, flex_l),
            Link(ua, mr["upper_arm"] * mass,
                 [Shape("cylinder", (0.025 * h, l_ua), (0, 0, -l_ua / 2))], _SHIRT,
                 relative_to=abd_l),
            Link(fa, mr["forearm"] * mass,
                 [Shape("cylinder", (0.019 * h, l_fa), (0, 0, -l_fa / 2))], _SKIN,
                 (0, 0, -l_ua), relative_to=ua),
            small(wr, fa, (0, 0, -l_fa)),
            Link(hand, mr["hand"] * mass,
                 [Shape("box", (0.05 * h, 0.017 * h, l_hand), (0, 0, -l_hand / 2))], _SKIN,
                 relative_to=wr),
        ]
        joints += [
            Joint(f"{side}_shoulder_flex", "revolute", "torso", flex_l, (0, -1, 0), -1.0, 3.0,
                  3.0, 120.0, (600.0, 30.0)),
            Joint(f"{side}_shoulder_abd", "revolute", flex_l, abd_l, (s, 0, 0), -0.5, 2.8, 3.0,
                  120.0, (600.0, 30.0)),
            Joint(f"{side}_shoulder_rot", "revolute", abd_l, ua, (0, 0, -s), -1.0, 1.4, 3.0,
                  60.0, (300.0, 15.0)),
            Joint(f"{side}_elbow", "revolute", ua, fa, (0, -1, 0), 0.0, 2.5, 3.0, 80.0,
                  (300.0, 15.0)),
            Joint(f"{side}_wrist_flex", "revolute", fa, wr, (-s, 0, 0), -1.2, 1.4, 4.0, 20.0,
                  (50.0, 2.0)),
            Joint(f"{side}_wrist_dev", "revolute", wr, hand, (0, -1, 0), -0.6, 0.35, 4.0, 20.0,
                  (50.0, 2.0)),
        ]
        frames.append(Frame(f"{side}_hand_frame", hand, (0, 0, -l_hand / 2)))
    comment = f"""
Upper-body human for body height H = {h:g} m (body mass M = 23 H^2 = {mass:.3f} kg), made by
lfd_drake.systems.models.human_sdf() from Drillis & Contini length ratios and Winter mass
ratios. Planar base base_x / base_y / base_yaw from the world to the pelvis (hip height);
arms with 3 shoulder, 1 elbow and 2 wrist joints each, all actuated with PD gains.
Faces +x; arms hang down at zero angles. Frames left_hand_frame / right_hand_frame: palm centre.
"""
    model = Model(model_name, links, joints, frames, comment)
    return model_to_sdf(model)


def all_files() -> dict[str, str]:
    """Relative path under ``models/`` -> file text, for every committed model file."""
    return {
        "baxter/baxter.urdf": baxter_urdf(),
        "baxter_head_tilt/baxter_head_tilt.urdf": baxter_urdf(head_tilt=True),
        "human/human.sdf": human_sdf(1.75),
        "arm6/arm6.sdf": arm6_sdf(),
        "lift_rig/lift_rig.sdf": lift_rig_sdf(),
        "bag/bag.sdf": bag_sdf(),
        "beam/beam.sdf": beam_sdf(),
        "container/container.sdf": container_sdf(),
        "ball/ball.sdf": ball_sdf(),
        "container_sill/container_sill.sdf": __import__(f"{__package__}.gen_container_aliased", fromlist=["_"]).container_sill_sdf(),  # noqa: E501
        "block_red/block_red.sdf": block_sdf("red", (0.85, 0.1, 0.1, 1.0)),
        "block_green/block_green.sdf": block_sdf("green", (0.1, 0.7, 0.2, 1.0)),
        "obstacle/obstacle.sdf": obstacle_sdf(),
        "table/table.sdf": table_sdf(),
        "nao_like/nao_like.sdf": __import__(f"{__package__}.gen_nao_like", fromlist=["_"]).nao_like_sdf(),  # noqa: E501
        "handover_bag/handover_bag.sdf": __import__(f"{__package__}.gen_handover", fromlist=["_"]).handover_bag_sdf(),  # noqa: E501
        "stick/stick.sdf": __import__(f"{__package__}.gen_tutoring", fromlist=["_"]).stick_sdf(),  # noqa: E501
        "tutoring_table/tutoring_table.sdf": __import__(f"{__package__}.gen_tutoring", fromlist=["_"]).tutoring_table_sdf(),  # noqa: E501
        "tutoring_block_red/tutoring_block_red.sdf": __import__(f"{__package__}.gen_tutoring", fromlist=["_"]).tutoring_block_sdf("red", (0.85, 0.1, 0.1, 1.0)),  # noqa: E501
        "tutoring_block_green/tutoring_block_green.sdf": __import__(f"{__package__}.gen_tutoring", fromlist=["_"]).tutoring_block_sdf("green", (0.1, 0.7, 0.2, 1.0)),  # noqa: E501
    }


#: Directory of this package (holds ``package.xml``): where :func:`main` writes by default.
PACKAGE_DIR = Path(__file__).resolve().parent


def write_all(root: str | Path = PACKAGE_DIR) -> list[Path]:
    """Writes every file of :func:`all_files` under ``root``; returns the paths written."""
    written = []
    for rel, text in all_files().items():
        path = Path(root, rel)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> None:
    """``python -m lfd_drake.models.generate [--out DIR]``."""
    parser = argparse.ArgumentParser(prog="python -m lfd_drake.models.generate",
                                     description="Regenerate the lfd_drake_models files.")
    parser.add_argument("--out", default=str(PACKAGE_DIR),
                        help="target directory (default: the package itself, beside package.xml)")
    args = parser.parse_args(argv)
    for path in write_all(args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
