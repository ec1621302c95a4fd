"""Generator of the NAO-like biped ``models/nao_like/nao_like.sdf`` (numpy only).

A small humanoid with NAO's published proportions (Aldebaran H25 documentation: hip offset
0.05 m, thigh 0.100 m, tibia 0.1029 m, foot height 0.04519 m, shoulder offset 0.098 m, upper
arm 0.105 m, lower arm + hand 0.1137 m) and masses close to NAO's (5.2 kg in total). It is
about 0.57 m tall.

Kinematics (all link frames parallel to the model frame at zero angles; the legs hang
straight down, the arms hang down):

* ``torso`` is the floating base. Its frame origin is the midpoint between the two hip
  joints; frame ``imu`` is the accelerometer.
* per leg (``l_`` at +y, ``r_`` at -y): ``hip_yaw`` (z), ``hip_roll`` (x), ``hip_pitch``
  (y) whose axes intersect at the hip point; ``knee`` (y); ``ankle_pitch`` (y) and
  ``ankle_roll`` (x) whose axes intersect at the ankle point. This is the classic
  intersecting-axes leg, so the leg inverse kinematics is analytic. Positive pitch moves the
  distal link backwards (a crouch is hip pitch < 0, knee > 0, ankle pitch < 0).
* per arm: ``shoulder_pitch`` (y), ``shoulder_roll`` (x), ``elbow`` (y); frame
  ``{side}hand`` is the palm centre, where a person holds the robot.
* Each foot touches the ground only through four corner spheres (radius 5 mm) at NAO's four
  force-sensitive-resistor positions (x = +0.07 / -0.03 m from the ankle, y = +-0.03 m);
  frames ``{side}fsr_{fl,fr,rl,rr}`` are the sphere contact points on the sole. Every other
  shape is visual only, and collisions within the robot are filtered.

All 18 joints are actuated with effort limits and ``drake:controller_gains`` (the plant's
joint PD, used by the walking controller through the desired-state input).
"""

from __future__ import annotations

from lfd_drake.models.generate import GENERATED_BY, Frame, Joint, Link, Model, Shape, model_to_sdf

HIP_OFFSET_Y = 0.05
THIGH = 0.100
TIBIA = 0.1029
FOOT_HEIGHT = 0.04519
SHOULDER_Y = 0.098
SHOULDER_Z = 0.185  # above the hip midpoint (NAO: HipOffsetZ 0.085 + ShoulderOffsetZ 0.1)
UPPER_ARM = 0.105
LOWER_ARM = 0.1137  # lower arm 0.05595 + hand offset 0.05775
#: FSR positions in the foot (ankle) frame, x forward: front/rear and left/right columns.
FSR_X = (0.07, -0.03)
FSR_Y = 0.03
FSR_RADIUS = 0.005
#: Joint PD gains (p [N m/rad], d [N m s/rad]) and effort limits [N m].
LEG_GAINS = (120.0, 2.0)
ARM_GAINS = (40.0, 0.8)
LEG_EFFORT = {"hip_yaw": 5.0, "hip_roll": 8.0, "hip_pitch": 10.0, "knee": 10.0,
              "ankle_pitch": 10.0, "ankle_roll": 8.0}
ARM_EFFORT = 6.0
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "elbow")

_WHITE = (0.92, 0.92, 0.95, 1.0)
_GREY = (0.45, 0.47, 0.52, 1.0)
_ORANGE = (0.95, 0.55, 0.1, 1.0)


def _small(name: str, mass: float, xyz: tuple) -> Link:
    return Link(name, mass, [Shape("sphere", (0.012,), collision=False)], _GREY, xyz)


def _leg(side: str, sign: float) -> tuple[list[Link], list[Joint], list[Frame]]:
    y = sign * HIP_OFFSET_Y
    hip, knee, ankle = (0.0, y, 0.0), (0.0, y, -THIGH), (0.0, y, -THIGH - TIBIA)
    p = side
    links = [
        _small(f"{p}hip_yaw_link", 0.07, hip),
        _small(f"{p}hip_roll_link", 0.14, hip),
        Link(f"{p}thigh", 0.39, [Shape("capsule", (0.024, 0.06), (0, 0, -THIGH / 2),
                                       collision=False)], _WHITE, hip),
        Link(f"{p}tibia", 0.30, [Shape("capsule", (0.022, 0.06), (0, 0, -TIBIA / 2),
                                       collision=False)], _WHITE, knee),
        _small(f"{p}ankle_link", 0.13, ankle),
    ]
    foot_shapes = [Shape("box", (0.16, 0.088, 0.02), (0.02, 0, -FOOT_HEIGHT + 0.016),
                         collision=False)]
    frames = []
    z_c = -FOOT_HEIGHT + FSR_RADIUS
    for fx, nx in zip(FSR_X, ("f", "r"), strict=True):
        for fy, ny in ((FSR_Y, "l"), (-FSR_Y, "r")):
            foot_shapes.append(Shape("sphere", (FSR_RADIUS,), (fx, fy, z_c), visual=False))
            frames.append(Frame(f"{p}fsr_{nx}{ny}", f"{p}foot", (fx, fy, -FOOT_HEIGHT)))
    links.append(Link(f"{p}foot", 0.17, foot_shapes, _GREY, ankle, mu=(0.9, 1.0)))
    frames.append(Frame(f"{p}sole", f"{p}foot", (0, 0, -FOOT_HEIGHT)))
    chain = [("torso", f"{p}hip_yaw_link", (0, 0, 1), -0.8, 0.8),
             (f"{p}hip_yaw_link", f"{p}hip_roll_link", (1, 0, 0), -0.6, 0.6),
             (f"{p}hip_roll_link", f"{p}thigh", (0, 1, 0), -1.7, 0.5),
             (f"{p}thigh", f"{p}tibia", (0, 1, 0), -0.05, 2.1),
             (f"{p}tibia", f"{p}ankle_link", (0, 1, 0), -1.2, 0.9),
             (f"{p}ankle_link", f"{p}foot", (1, 0, 0), -0.5, 0.5)]
    joints = [Joint(f"{p}{name}", "revolute", parent, child, axis, lo, hi, 7.0,
                    LEG_EFFORT[name], LEG_GAINS)
              for name, (parent, child, axis, lo, hi) in zip(LEG_JOINTS, chain, strict=True)]
    return links, joints, frames


def _arm(side: str, sign: float) -> tuple[list[Link], list[Joint], list[Frame]]:
    p = side
    sh = (0.0, sign * SHOULDER_Y, SHOULDER_Z)
    el = (0.0, sign * SHOULDER_Y, SHOULDER_Z - UPPER_ARM)
    links = [
        _small(f"{p}shoulder_link", 0.07, sh),
        Link(f"{p}upper_arm", 0.16, [Shape("capsule", (0.02, 0.07), (0, 0, -UPPER_ARM / 2),
                                           collision=False)], _WHITE, sh),
        Link(f"{p}lower_arm", 0.26, [
            Shape("capsule", (0.018, 0.06), (0, 0, -0.045), collision=False),
            Shape("sphere", (0.022,), (0, 0, -LOWER_ARM), collision=False)], _WHITE, el),
    ]
    roll = (-0.3, 1.3) if sign > 0 else (-1.3, 0.3)
    chain = [("torso", f"{p}shoulder_link", (0, 1, 0), -2.0, 2.0),
             (f"{p}shoulder_link", f"{p}upper_arm", (1, 0, 0), *roll),
             (f"{p}upper_arm", f"{p}lower_arm", (0, 1, 0), -1.5, 0.0)]
    joints = [Joint(f"{p}{name}", "revolute", parent, child, axis, lo, hi, 7.0,
                    ARM_EFFORT, ARM_GAINS)
              for name, (parent, child, axis, lo, hi) in zip(ARM_JOINTS, chain, strict=True)]
    frames = [Frame(f"{p}hand", f"{p}lower_arm", (0, 0, -LOWER_ARM))]
    return links, joints, frames


def nao_like_sdf() -> str:
    """SDFormat text of the NAO-like biped (see the module docstring)."""
    torso = Link("torso", 1.85, [
        Shape("box", (0.09, 0.13, 0.16), (-0.005, 0, 0.115), collision=False),
        Shape("sphere", (0.055,), (0, 0, 0.27), collision=False),
        Shape("box", (0.07, 0.11, 0.03), (0, 0, 0.02), collision=False),
    ], _ORANGE)
    links, joints = [torso], []
    frames = [Frame("imu", "torso", (-0.008, 0.006, 0.115))]
    for side, sign in (("l_", 1.0), ("r_", -1.0)):
        for part in (_leg(side, sign), _arm(side, sign)):
            links += part[0]
            joints += part[1]
            frames += part[2]
    comment = f"""
nao_like: NAO-like biped, {sum(lk.mass for lk in links):.2f} kg, about 0.57 m tall. Floating
base 'torso' (frame origin between the hip joints, frame 'imu' the accelerometer). Legs:
hip_yaw (z), hip_roll (x), hip_pitch (y), knee (y), ankle_pitch (y), ankle_roll (x); arms:
shoulder_pitch (y), shoulder_roll (x), elbow (y); prefixes l_ / r_. Zero angles: straight
legs, arms hanging down. Each foot touches the ground through four corner spheres at the
FSR positions (frames <side>fsr_fl/fr/rl/rr on the sole; frame <side>sole below the ankle);
other shapes are visual only; self-collisions are filtered. Frames l_hand / r_hand: palms.
Generated by {GENERATED_BY} (models/gen_nao_like.py).
"""
    return model_to_sdf(Model("nao_like", links, joints, frames, comment))


#: Names of the 18 actuated joints in the order the generator declares them.
JOINT_NAMES: tuple[str, ...] = tuple(
    f"{s}{j}" for s in ("l_", "r_") for j in LEG_JOINTS + ARM_JOINTS)
