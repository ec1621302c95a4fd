"""Skeleton tracker of a human model: a Kinect/NITE-like 30 Hz tracker of torso centroid,
shoulders, elbows and wrists with per-joint noise, short dropouts, and occlusion errors
(frozen or jumping joints) when the bag hides an arm joint from the camera.

:class:`SkeletonNoise` is the error model (numpy, one seeded Generator, also used offline to
re-track recorded true points); :class:`SkeletonTracker` is the periodic system.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from lfd_drake.systems.sensors.object_detector import BAG_CENTRE_Z

__all__ = ["RATE_HZ", "SkeletonNoise", "SkeletonTracker", "TrackerErrors", "skeleton_points"]

#: Frame rate of the tracker (and of the systems downstream of it).
RATE_HZ = 30.0


def skeleton_points(plant, context, instance) -> np.ndarray:
    """True ``(7, 3)`` points of a human model (torso centroid, shoulders, elbows, wrists).

    Shoulder = origin of ``{side}_shoulder_flex_link``, elbow = origin of ``{side}_forearm``,
    wrist = origin of ``{side}_wrist_link``; torso centroid = torso frame (hip height) raised
    by half the hip-to-shoulder height.
    """
    torso = plant.GetBodyByName("torso", instance)
    sh = plant.GetBodyByName("left_shoulder_flex_link", instance)
    X_WT = plant.EvalBodyPoseInWorld(context, torso)
    X_WS = plant.EvalBodyPoseInWorld(context, sh)
    half = 0.5 * (X_WS.translation()[2] - X_WT.translation()[2])
    pts = [X_WT.translation() + [0.0, 0.0, half]]
    for side in ("left", "right"):
        for body in (f"{side}_shoulder_flex_link", f"{side}_forearm", f"{side}_wrist_link"):
            pts.append(plant.EvalBodyPoseInWorld(
                context, plant.GetBodyByName(body, instance)).translation())
    return np.array(pts)


@dataclass
class TrackerErrors:
    """Error model of the skeleton tracker.

    Attributes:
        noise_scale: Multiplies every per-joint noise standard deviation.
        sigma_m: Per-point noise standard deviations (torso, shoulders, elbows, wrists).
        p_dropout: Per-frame probability that the skeleton is lost.
        dropout_frames: Range of a dropout's length in frames.
        occlusion_radius_m: Radius of the sphere around the bag centre that hides joints.
        p_jump: Probability that an occluded joint jumps (else it freezes).
        jump_m: Range of the jump offset magnitude.
    """

    noise_scale: float = 1.0
    sigma_m: tuple[float, ...] = (0.010, 0.012, 0.018, 0.022, 0.012, 0.018, 0.022)
    p_dropout: float = 0.004
    dropout_frames: tuple[int, int] = (3, 12)
    occlusion_radius_m: float = 0.28
    p_jump: float = 0.5
    jump_m: tuple[float, float] = (0.08, 0.25)


class SkeletonNoise:
    """Frame-by-frame tracker errors on true skeleton points (numpy, one seeded Generator).

    Per frame: Gaussian noise per point; with probability ``p_dropout`` a dropout starts and
    every point is NaN for a random number of frames; an elbow or wrist whose line of sight
    from the camera passes within ``occlusion_radius_m`` of the bag centre (the bag closer
    to the camera than the joint) is occluded: for the whole occlusion episode it either
    freezes at its last reported position or jumps to a random offset (like a tracker that
    snaps the joint onto the bag).

    Args:
        rng: ``numpy.random.Generator``.
        camera_p_W: Camera position in the world.
        errors: :class:`TrackerErrors`.
        occlusion_rng: Generator of the occlusion episodes' draws (freeze or jump, jump
            offset); default ``rng``. A separate one keeps the noise and dropout draws
            the same whatever the occlusion radius (the offline occlusion sweep).
    """

    ARM_JOINTS = (2, 3, 5, 6)

    def __init__(self, rng, camera_p_W, errors: TrackerErrors | None = None,
                 occlusion_rng=None):
        self.rng = rng
        self.occlusion_rng = rng if occlusion_rng is None else occlusion_rng
        self.camera = np.asarray(camera_p_W, dtype=float)
        self.errors = errors or TrackerErrors()
        self.reset()

    def reset(self):
        self.dropout_left = 0
        self.last = np.full((7, 3), np.nan)
        self.occ_mode = np.zeros(7, dtype=int)  # 0 visible, 1 frozen, 2 jump
        self.occ_offset = np.zeros((7, 3))
        self.n_occluded = 0
        self.n_dropped = 0

    def occluded(self, points: np.ndarray, bag_centre) -> np.ndarray:
        out = np.zeros(7, dtype=bool)
        if bag_centre is None or not np.all(np.isfinite(bag_centre)):
            return out
        c = np.asarray(bag_centre, dtype=float)
        for j in self.ARM_JOINTS:
            d = points[j] - self.camera
            s = float(np.clip(np.dot(c - self.camera, d) / np.dot(d, d), 0.0, 1.0))
            if s < 0.98 and np.linalg.norm(self.camera + s * d - c) < \
                    self.errors.occlusion_radius_m:
                out[j] = True
        return out

    def apply(self, points, bag_centre=None) -> tuple[np.ndarray, bool]:
        """Returns the reported ``(7, 3)`` points (NaN when lost) and whether tracked."""
        e = self.errors
        pts = np.asarray(points, dtype=float)
        if self.dropout_left == 0 and self.rng.random() < e.p_dropout:
            self.dropout_left = int(self.rng.integers(e.dropout_frames[0],
                                                      e.dropout_frames[1] + 1))
        noise = self.rng.normal(size=(7, 3)) * (np.asarray(e.sigma_m) * e.noise_scale)[:, None]
        if self.dropout_left > 0:
            self.dropout_left -= 1
            self.n_dropped += 1
            return np.full((7, 3), np.nan), False
        out = pts + noise
        occ = self.occluded(pts, bag_centre)
        for j in range(7):
            if not occ[j]:
                self.occ_mode[j] = 0
                continue
            self.n_occluded += 1
            if self.occ_mode[j] == 0:  # episode starts
                g = self.occlusion_rng
                self.occ_mode[j] = 2 if g.random() < e.p_jump else 1
                v = g.normal(size=3)
                self.occ_offset[j] = v / np.linalg.norm(v) * g.uniform(*e.jump_m)
            if self.occ_mode[j] == 1 and np.all(np.isfinite(self.last[j])):
                out[j] = self.last[j]
            else:
                out[j] = pts[j] + self.occ_offset[j] + noise[j]
        self.last = out.copy()
        return out, True


class SkeletonTracker(LeafSystem):
    """Kinect/NITE-like skeleton tracker of one human model, periodic at ``rate_hz``.

    Reads the plant positions, evaluates the true points (:func:`skeleton_points`) by
    forward kinematics on a private plant context and applies :class:`SkeletonNoise`
    (kept, with its Generator, in the abstract state). Lost points are NaN and
    ``tracked`` is 0 during a dropout.

    .. pydrake_system::

        name: SkeletonTracker
        input_ports:
        - plant_positions
        output_ports:
        - skeleton
        - tracked
        - true_skeleton

    Args:
        plant: Finalized plant (kept referenced by the system).
        human: Tracked model instance.
        bag: Bag model instance (occluder), or None.
        camera_p_W: Camera position in the world.
        errors: :class:`TrackerErrors`.
        rng: The tracker's own ``numpy.random.Generator`` for its errors (e.g.
            ``lfd_drake.seeds.rng(seed, "user_tracker")``); a copy is kept, in the
            :class:`SkeletonNoise` of the abstract state of the Context.
        rate_hz: Tracker rate.
    """

    def __init__(self, plant, human, bag, camera_p_W, errors: TrackerErrors | None = None, *,
                 rng: np.random.Generator, rate_hz: float = RATE_HZ):
        super().__init__()
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._human = human
        self._bag = plant.GetBodyByName("bag", bag) if bag is not None else None
        noise = SkeletonNoise(copy.deepcopy(rng), camera_p_W, errors)
        self._q_port = self.DeclareVectorInputPort("plant_positions", plant.num_positions())
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"noise": noise, "skeleton": np.full(21, np.nan), "tracked": 0.0,
             "true": np.full(21, np.nan)}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        self.DeclareVectorOutputPort("skeleton", 21, self._out("skeleton"),
                                     {self.abstract_state_ticket(self._state)})
        self.DeclareVectorOutputPort("tracked", 1, self._out("tracked"),
                                     {self.abstract_state_ticket(self._state)})
        self.DeclareVectorOutputPort("true_skeleton", 21, self._out("true"),
                                     {self.abstract_state_ticket(self._state)})

    def error_counts(self, context) -> dict:
        """Tracker errors so far: ``{"occluded_joint_frames", "dropout_frames"}`` (an
        occluded joint counts once per frame it is hidden)."""
        noise = context.get_abstract_state(self._state).get_value()["noise"]
        return {"occluded_joint_frames": int(noise.n_occluded),
                "dropout_frames": int(noise.n_dropped)}

    def _out(self, key):
        def calc(context, output):
            v = context.get_abstract_state(self._state).get_value()[key]
            output.SetFromVector(np.atleast_1d(v))
        return calc

    def _update(self, context, state):
        q = self._q_port.Eval(context)
        self._plant.SetPositions(self._ctx, q)
        pts = skeleton_points(self._plant, self._ctx, self._human)
        bag = None
        if self._bag is not None:
            bag = self._plant.EvalBodyPoseInWorld(self._ctx, self._bag).translation() + \
                [0.0, 0.0, BAG_CENTRE_Z]
        # The unrestricted-update state starts as a copy of the context's: mutate it.
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        out, ok = s["noise"].apply(pts, bag)
        s.update(skeleton=out.reshape(-1), tracked=float(ok), true=pts.reshape(-1))
