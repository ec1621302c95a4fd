"""The baggage-handling station: Baxter, one or two humans, the bag, a skeleton tracker per
human and the bag detector in one Diagram with exported named ports.

The plant is kinematic (a MultibodyPlant used for forward kinematics and drawing, not
simulated): :class:`~lfd_drake.systems.partners.performer.BaggageMotionSource` plays a
:class:`~lfd_drake.partners.performers.TaskScript` as plant positions, which feed the
scene graph, the trackers and the detector.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from lfd_drake.partners.performers import TaskScript
from lfd_drake.seeds import rng
from lfd_drake.systems.models import add_human, add_model
from lfd_drake.systems.partners.performer import BaggageMotionSource
from lfd_drake.systems.sensors.object_detector import ObjectDetector
from lfd_drake.systems.sensors.skeleton_tracker import SkeletonTracker, TrackerErrors

__all__ = ["BAXTER_TORSO_P_W", "CAMERA_P_W", "KINDS", "BaggageStationHandles",
           "MakeBaggageStation"]

#: Kinect on Baxter's head.
CAMERA_P_W = (0.06, 0.0, 1.85)
#: Baxter's torso centroid (the partner torso of the object state in participant trials).
BAXTER_TORSO_P_W = (0.0, 0.0, 1.2)
#: ``"demonstration"``: two human teachers face each other in front of Baxter (user and
#: interaction partner); ``"participant"``: one participant facing Baxter, Baxter the partner.
KINDS = ("demonstration", "participant")


@dataclass
class BaggageStationHandles:
    """The named parts of a station built by :func:`MakeBaggageStation`.

    Attributes:
        plant: The kinematic plant (keep a reference: the systems use its contexts).
        scene_graph: The SceneGraph drawing it.
        instances: ``{"baxter", "user", "partner", "bag"}`` model instances (``partner`` is
            Baxter in participant stations).
        source: The motion source.
        trackers: ``{"user"[, "partner"]}`` skeleton trackers.
        detector: The object detector.
    """

    plant: object
    scene_graph: object
    instances: dict
    source: object
    trackers: dict = field(default_factory=dict)
    detector: object = None


def MakeBaggageStation(script: TaskScript, *, kind: str, height_m: float = 1.75,
                       location=(1.2, 0.0), partner_height_m: float = 1.80, seed: int = 0,
                       noise_scale: float = 1.0, recording=None):
    """Builds the station diagram of one performance.

    .. pydrake_system::

        name: baggage_station
        output_ports:
        - plant_positions
        - user_skeleton
        - user_tracked
        - user_true_skeleton
        - partner_skeleton (demonstration)
        - partner_tracked (demonstration)
        - partner_true_skeleton (demonstration)
        - object_position

    Args:
        script: The :class:`~lfd_drake.partners.performers.TaskScript` to play.
        kind: One of :data:`KINDS`.
        height_m: Height of the user / participant.
        location: Participant position (x, y) in front of Baxter, facing it.
        partner_height_m: Height of the partner teacher (demonstration).
        seed: Seed of the sensors' error generators: each sensor draws from its own
            ``lfd_drake.seeds.rng(seed, name)``, ``name`` its system name
            (``user_tracker``, ``partner_tracker``, ``object_detector``).
        noise_scale: Tracker noise multiplier (:class:`TrackerErrors`).
        recording: Optional :class:`~lfd_drake.systems.recording.Recording` drawing the
            scene graph.

    Returns:
        ``(diagram, handles)`` with :class:`BaggageStationHandles`.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be 'demonstration' or 'participant', got {kind!r}")
    builder = DiagramBuilder()
    scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
    plant = MultibodyPlant(0.0)
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    inst = {"baxter": add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))}
    if kind == "demonstration":
        inst["user"] = add_human(plant, height_m, instance_name="user", X_WB=RigidTransform(
            RollPitchYaw(0, 0, np.pi / 2), [1.25, -0.65, 0.0]))
        inst["partner"] = add_human(plant, partner_height_m, instance_name="partner",
                                    X_WB=RigidTransform(RollPitchYaw(0, 0, -np.pi / 2),
                                                        [1.25, 0.65, 0.0]))
    else:
        x, y = location
        inst["user"] = add_human(plant, height_m, instance_name="user", X_WB=RigidTransform(
            RollPitchYaw(0, 0, float(np.arctan2(-y, -x))), [x, y, 0.0]))
        inst["partner"] = inst["baxter"]
    inst["bag"] = add_model(plant, "bag")
    plant.Finalize()

    source = builder.AddNamedSystem("motion", BaggageMotionSource(
        plant, script, inst["user"], inst["partner"], inst["bag"]))
    to_pose = builder.AddNamedSystem("to_pose", MultibodyPositionToGeometryPose(plant))
    builder.Connect(source.get_output_port(), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(),
                    scene_graph.get_source_pose_port(plant.get_source_id()))
    builder.ExportOutput(source.get_output_port(), "plant_positions")
    errors = TrackerErrors(noise_scale=noise_scale)
    trackers = {"user": builder.AddNamedSystem("user_tracker", SkeletonTracker(
        plant, inst["user"], inst["bag"], CAMERA_P_W, errors, rng=rng(seed, "user_tracker")))}
    if kind == "demonstration":
        trackers["partner"] = builder.AddNamedSystem("partner_tracker", SkeletonTracker(
            plant, inst["partner"], inst["bag"], CAMERA_P_W, errors,
            rng=rng(seed, "partner_tracker")))
    detector = builder.AddNamedSystem("object_detector", ObjectDetector(
        plant, inst["bag"], rng=rng(seed, "object_detector")))
    for name, tr in trackers.items():
        builder.Connect(source.get_output_port(), tr.get_input_port())
        for port in ("skeleton", "tracked", "true_skeleton"):
            builder.ExportOutput(tr.GetOutputPort(port), f"{name}_{port}")
    builder.Connect(source.get_output_port(), detector.get_input_port())
    builder.ExportOutput(detector.get_output_port(), "object_position")
    if recording is not None:
        recording.add_to_builder(builder, scene_graph)
    diagram = builder.Build()
    diagram.set_name("baggage_station")
    return diagram, BaggageStationHandles(plant, scene_graph, inst, source, trackers, detector)
