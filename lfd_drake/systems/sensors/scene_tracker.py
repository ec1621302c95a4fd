"""The robot's vision of the tutoring scene: a 30 Hz stand-in for stereo colour
segmentation (seed 003, §III-A and §IV): 3-D position and 1-D orientation (yaw) of each
object, position of the tutor's head and hands.

Error model (:class:`~lfd_drake.learning.tutoring.tracker_errors.TrackerParams`, numpy
only so that configurations load without pydrake), per frame, all in the world frame:

* **noise**: Gaussian on object positions (``sigma_object_m``), object yaw
  (``sigma_yaw_rad``), hands (``sigma_hand_m``) and head (``sigma_head_m``);
* **missed frames**: the whole frame is lost with ``p_drop_frame`` (all NaN); a single
  object or hand is missed with ``p_miss_object`` / ``p_miss_hand``;
* **field of view**: an object outside the head camera's field of view (70 deg horizontal x
  55 deg vertical about the ``head`` link's +x axis) is NaN when ``objects_need_view``; the
  tutor (head, hands) is tracked whatever the gaze (a wide-angle skin-colour detector);
* **occlusion** (§III-A): a hand in front of an object (nearer the camera, its sphere of
  :data:`HAND_RADIUS_M` within ``occlusion_margin_m`` of the line of sight to the object's
  centre) hides part of the colour blob: the object is missed with ``p_occluded_miss``,
  else its position is pushed away from the hand by ``occluded_bias_m`` and its yaw noise
  is 5x. A hand grasping an object (palm within ``grasp_radius_m`` of the object's surface)
  or behind one is mis-estimated: for the whole episode it is offset away from the
  object (the centroid of the visible part of the skin blob), by a vector of length
  ``hand_bias_min_m``..``hand_bias_max_m`` whose direction is spread by a random normal of
  half that weight (drawn once per episode),
  or missed with ``p_occluded_miss`` per frame;
* **latency**: every output shows the frame measured ``latency_frames`` periods earlier;
  ``objects_true`` / ``tutor_true`` are the current truth, so the latency counts as error.

All state (the PCG64 generator, the latency ring buffer, the hands' occlusion episodes) is
discrete state of the Context (:class:`~lfd_drake.systems.rng_state.GeneratorState`).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.tutoring.objects import (
    HAND_RADIUS_M,
    OBJECTS,
    SHAPES,
    box_closest_point,
)
from lfd_drake.learning.tutoring.tracker_errors import TrackerParams
from lfd_drake.models.generate import HUMAN_LENGTH_RATIOS
from lfd_drake.systems.rng_state import GeneratorState

__all__ = ["FOV_DEG", "RATE_HZ", "SceneTracker", "TrackerParams", "head_centre_offset",
           "in_field_of_view", "yaw_of"]

#: Frame rate of the tracker.
RATE_HZ = 30.0
#: Field of view of the robot's head camera (horizontal, vertical), degrees.
FOV_DEG = (70.0, 55.0)


def yaw_of(R: np.ndarray) -> float:
    """Rotation about world z of the x axis of rotation matrix ``R``, in (-pi, pi]."""
    y = float(np.arctan2(R[1, 0], R[0, 0]))
    return np.pi if y == -np.pi else y


def head_centre_offset(height_m: float) -> np.ndarray:
    """Centre of the human model's head sphere in its ``head`` body frame (hip height)."""
    r = HUMAN_LENGTH_RATIOS
    chin = (r["chin_height"] - r["hip_height"]) * height_m
    return np.array([0.0, 0.0, chin + (1.0 - r["chin_height"]) * height_m / 2])


def in_field_of_view(X_WC: RigidTransform, p_W, fov_deg=FOV_DEG) -> bool:
    """Whether world point ``p_W`` lies in the camera's field of view (camera looks along
    its frame's +x; +y is left, +z up)."""
    d = X_WC.inverse() @ np.asarray(p_W, float)
    if d[0] <= 0.0:
        return False
    return (abs(np.degrees(np.arctan2(d[1], d[0]))) <= fov_deg[0] / 2
            and abs(np.degrees(np.arctan2(d[2], d[0]))) <= fov_deg[1] / 2)


def _line_distance(a, b, p) -> tuple[float, float]:
    """Distance of ``p`` from segment a->b and the segment parameter of the closest point."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    s = ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy + (p[2] - a[2]) * dz) / (
        dx * dx + dy * dy + dz * dz)
    s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    ex, ey, ez = a[0] + s * dx - p[0], a[1] + s * dy - p[1], a[2] + s * dz - p[2]
    return math.sqrt(ex * ex + ey * ey + ez * ez), s


class SceneTracker(LeafSystem):
    """Tracks the objects and the tutor at 30 Hz with noise, latency, misses and occlusion.

    .. pydrake_system::

        name: SceneTracker
        input_ports:
        - plant_state
        output_ports:
        - objects
        - tutor
        - objects_true
        - tutor_true
        - occlusion
        - in_view

    ``objects``: ``4 n`` = ``(x, y, z, yaw)`` per object in
    :data:`~lfd_drake.learning.tutoring.objects.OBJECTS` order, NaN where missed;
    ``tutor``: 9 = head, right hand, left hand positions, NaN where missed;
    ``objects_true``, ``tutor_true``: the current ground truth in the same layouts;
    ``occlusion``: ``n + 2`` flags (1 = occluded in the frame shown): objects, then right
    and left hand; ``in_view``: ``n`` flags, whether each object's true centre is inside the
    head camera's field of view now. All outputs are zero-order held between frames.

    Args:
        plant: Finalized plant (kept referenced; a private context is used for the forward
            kinematics of the tutor and the camera).
        bodies: Object name -> body.
        human: Human model instance.
        human_height_m: The human's body height (head centre).
        camera_frame: The robot's head camera frame (looks along +x).
        rng: The tracker's own generator (e.g. ``lfd_drake.seeds.rng(seed, "tracker")``);
            its state is copied into the Context.
        params: :class:`TrackerParams`.
        rate_hz: Frame rate.
    """

    def __init__(self, plant, bodies: dict, human, human_height_m: float, camera_frame,
                 rng: np.random.Generator, params: TrackerParams | None = None,
                 rate_hz: float = RATE_HZ):
        super().__init__()
        self.params = params if params is not None else TrackerParams()
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        self._n = len(OBJECTS)
        self._radius = [float(np.max(SHAPES[n].half_extents[:2])) for n in OBJECTS]
        self._half = [SHAPES[n].half_extents for n in OBJECTS]
        head = plant.GetBodyByName("head", human)
        self._p_head = head_centre_offset(human_height_m)
        self._plant = plant
        self._fk = plant.CreateDefaultContext()
        self._nq = plant.num_positions()
        self._q_obj = [bodies[n].floating_positions_start() for n in OBJECTS]
        self._head_body = head
        self._hand_frames = [plant.GetFrameByName(f"{side}_hand_frame", human)
                             for side in ("right", "left")]
        self._camera = camera_frame
        n = self._n
        self._width = 4 * n + 9 + n + 2  # measured objects, tutor, occlusion flags
        L = int(self.params.latency_frames) + 1
        self._gen = GeneratorState()
        self._rng = self.DeclareDiscreteState(GeneratorState.pack(rng))
        self._ring = self.DeclareDiscreteState(np.full(L * self._width, np.nan))
        self._truth = self.DeclareDiscreteState(np.full(4 * n + 9 + n, np.nan))
        # per hand: [episode active (0/1), offset xyz]
        self._episode = self.DeclareDiscreteState(np.zeros(8))
        self._state_in = self.DeclareVectorInputPort("plant_state",
                                                     plant.num_multibody_states())
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        ring_ticket = {self.discrete_state_ticket(self._ring)}
        truth_ticket = {self.discrete_state_ticket(self._truth)}
        self.DeclareVectorOutputPort("objects", 4 * n, self._shown(0, 4 * n), ring_ticket)
        self.DeclareVectorOutputPort("tutor", 9, self._shown(4 * n, 4 * n + 9), ring_ticket)
        self.DeclareVectorOutputPort("objects_true", 4 * n, self._true(0, 4 * n), truth_ticket)
        self.DeclareVectorOutputPort("tutor_true", 9, self._true(4 * n, 4 * n + 9),
                                     truth_ticket)
        self.DeclareVectorOutputPort("occlusion", n + 2,
                                     self._shown(4 * n + 9, self._width, nan_to=0.0),
                                     ring_ticket)
        self.DeclareVectorOutputPort("in_view", n, self._true(4 * n + 9, 4 * n + 9 + n,
                                                              nan_to=0.0), truth_ticket)

    # ------------------------------------------------------------------ outputs
    def _shown(self, a, b, nan_to=None):
        def calc(context, output):
            v = context.get_discrete_state(self._ring).value()[a:b]  # oldest frame first
            output.SetFromVector(v if nan_to is None else np.nan_to_num(v, nan=nan_to))
        return calc

    def _true(self, a, b, nan_to=None):
        def calc(context, output):
            v = context.get_discrete_state(self._truth).value()[a:b]
            output.SetFromVector(v if nan_to is None else np.nan_to_num(v, nan=nan_to))
        return calc

    # ------------------------------------------------------------------ truth
    def truth(self, x) -> tuple[np.ndarray, np.ndarray, RigidTransform]:
        """``(objects (4n,), tutor (9,), X_WC)`` of the plant state ``x``: the objects from
        their floating-joint entries, the tutor and the camera by forward kinematics."""
        objs = []
        for i in self._q_obj:
            R = RotationMatrix(Quaternion(x[i:i + 4] / np.linalg.norm(x[i:i + 4]))).matrix()
            objs += [*x[i + 4:i + 7], yaw_of(R)]
        self._plant.SetPositions(self._fk, x[:self._nq])
        tutor = [*(self._head_body.EvalPoseInWorld(self._fk) @ self._p_head)]
        for fr in self._hand_frames:
            tutor += [*fr.CalcPoseInWorld(self._fk).translation()]
        return np.array(objs), np.array(tutor), self._camera.CalcPoseInWorld(self._fk)

    # ------------------------------------------------------------------ frame
    def _measure(self, rng, objs, tutor, X_WC, episode):
        """One measured frame: ``(row (width,), new episode state)``."""
        P = self.params
        n = self._n
        row = np.full(self._width, np.nan)
        flags = np.zeros(n + 2)
        cam = X_WC.translation()
        hands = [tutor[3:6], tutor[6:9]]
        drop = rng.random() < P.p_drop_frame
        u_obj = rng.random(n)
        u_hand = rng.random(2)
        u_occ = rng.random(n + 2)
        noise_o = rng.normal(size=(n, 4))
        noise_t = rng.normal(size=(3, 3))
        episode = episode.copy()
        for i in range(n):
            p = objs[4 * i:4 * i + 3]
            yaw_sigma = P.sigma_yaw_rad
            # A hand in front of the object, close to the line of sight.
            occluded, push = False, np.zeros(3)
            for h in hands:
                dist, s = _line_distance(cam, p, h)
                if s < 0.999 and dist < HAND_RADIUS_M + P.occlusion_margin_m:
                    occluded = True
                    away = p - h
                    away[2] = 0.0
                    nrm = float(np.linalg.norm(away))
                    push = away / nrm * P.occluded_bias_m if nrm > 1e-9 else push
            flags[i] = float(occluded)
            if occluded:
                yaw_sigma *= 5.0
            if (u_obj[i] < P.p_miss_object or (occluded and u_occ[i] < P.p_occluded_miss)
                    or (P.objects_need_view and not in_field_of_view(X_WC, p))):
                continue
            row[4 * i:4 * i + 3] = p + push + P.sigma_object_m * noise_o[i, :3]
            yaw = objs[4 * i + 3] + yaw_sigma * noise_o[i, 3]
            row[4 * i + 3] = float(np.arctan2(np.sin(yaw), np.cos(yaw)))
        base = 4 * n
        row[base:base + 3] = tutor[0:3] + P.sigma_head_m * noise_t[0]
        for j, h in enumerate(hands):
            hidden, away = False, np.zeros(3)
            for i in range(n):
                c = objs[4 * i:4 * i + 3]
                q, inside = box_closest_point(h, c, objs[4 * i + 3], self._half[i])
                if inside or np.linalg.norm(h - q) < P.grasp_radius_m:
                    hidden, away = True, h - c  # grasping
                dist, s = _line_distance(cam, h, c)
                if s < 0.999 and dist < self._radius[i] + 0.5 * HAND_RADIUS_M:
                    hidden, away = True, h - c  # behind the object
            flags[n + j] = float(hidden)
            ep = episode[4 * j:4 * j + 4]
            if hidden and ep[0] == 0.0:
                a = away / max(float(np.linalg.norm(away)), 1e-9)
                v = a + 0.5 * rng.normal(size=3)
                length = rng.uniform(P.hand_bias_min_m, P.hand_bias_max_m)
                ep[:] = [1.0, *(v / np.linalg.norm(v) * length)]
            elif not hidden:
                ep[:] = 0.0
            episode[4 * j:4 * j + 4] = ep
            if u_hand[j] < P.p_miss_hand or (hidden and u_occ[n + j] < P.p_occluded_miss):
                continue
            row[base + 3 + 3 * j:base + 6 + 3 * j] = h + ep[1:4] + P.sigma_hand_m * noise_t[1 + j]
        if drop:
            row[:4 * n + 9] = np.nan
        row[4 * n + 9:] = flags
        return row, episode

    def _update(self, context, discrete_state):
        objs, tutor, X_WC = self.truth(self._state_in.Eval(context))
        rng = self._gen.load(context.get_discrete_state(self._rng).value())
        episode = context.get_discrete_state(self._episode).value()
        row, episode = self._measure(rng, objs, tutor, X_WC, episode)
        ring = context.get_discrete_state(self._ring).value()
        ring = np.concatenate([ring[self._width:], row])  # oldest first; shown = ring[0]
        discrete_state.get_mutable_vector(self._rng).SetFromVector(self._gen.dump())
        discrete_state.get_mutable_vector(self._ring).SetFromVector(ring)
        view = [float(in_field_of_view(X_WC, objs[4 * i:4 * i + 3])) for i in range(self._n)]
        discrete_state.get_mutable_vector(self._truth).SetFromVector(
            np.concatenate([objs, tutor, view]))
        discrete_state.get_mutable_vector(self._episode).SetFromVector(episode)
