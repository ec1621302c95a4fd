"""One demonstration of the interactive-tutoring scene: the diagram and its simulation.

:func:`build_diagram` adds the robot's perception and attention to the tutoring station
(:func:`~lfd_drake.systems.stations.tutoring.MakeTutoringStation`)::

    SceneTracker.objects ──► ObjectMemory ──► memory_poses, memory_velocities, confidence
    SceneTracker.tutor ──► TutorModelFilter (+ memory_poses) ──► tutor_filtered
    tutor_filtered ──► PostureCommandRecognizer ──► posture
    tutor_filtered + memory ──► HandObjectSegmenter x 3 (nearest, centre, distance) ──► f, active
    memory + f(nearest) + head_pose ──► Attention ──► saliency, ranking, gaze_point
    gaze_point ──► HeadGazeServo ──► head_targets ──► the robot's head (PD)

:func:`simulate` plans the tutor's demonstration, builds the diagram and returns the logged
streams with the ground truth.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

SEGMENTATION_MODES = ("nearest", "centre", "distance")
#: The head camera's position (the head link's origin on the pan and tilt axes).
CAMERA_P_W = (0.06, 0.0, 1.616)


@dataclass
class Handles:
    """Named parts of the diagram of :func:`build_diagram`."""

    station: object
    memory: object = None
    tutor_filter: object = None
    posture: object = None
    segmenters: dict = field(default_factory=dict)
    attention: object = None
    gaze_servo: object = None
    ports: dict = field(default_factory=dict)


def head_geometry(config):
    """The attention's camera geometry with the scene's camera position and robot yaw."""
    return dataclasses.replace(config.attention.head, camera_position_W=list(CAMERA_P_W),
                               base_yaw=0.0)


def build_diagram(config, models=None, *, script, seed: int, recording=None):
    """The station with perception and attention (see the module docstring).

    Args:
        config: The scenario's :class:`~lfd_drake.scenarios.interactive_tutoring.Config`.
        models: Unused (the perception constants are the config's, chosen a priori).
        script: The tutor's :class:`~lfd_drake.partners.tutor.TutorScript`.
        seed: The demonstration's seed (the tracker's generator:
            ``rng(seed, "tracker")``).
        recording: Optional :class:`~lfd_drake.systems.recording.Recording` (the gaze
            point is drawn as a magenta sphere).

    Returns:
        ``(diagram, Handles)``; ``Handles.ports`` maps log names to output ports.
    """
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.seeds import rng
    from lfd_drake.systems.controllers.head_gaze import HeadGazeServo
    from lfd_drake.systems.signals.attention import Attention
    from lfd_drake.systems.signals.hand_object_segmentation import HandObjectSegmenter
    from lfd_drake.systems.signals.object_memory import ObjectMemory
    from lfd_drake.systems.signals.posture_commands import PostureCommandRecognizer
    from lfd_drake.systems.signals.tutor_model import TutorModelFilter
    from lfd_drake.systems.stations.tutoring import (
        HEAD_DEFAULT,
        MakeTutoringStation,
        add_gaze_marker,
    )

    builder = DiagramBuilder()
    _, st = MakeTutoringStation(script, rng(seed, "tracker"), time_step=config.time_step_s,
                                tracker_params=config.tracker, builder=builder)
    tracker = st.tracker
    period = 1.0 / 30.0
    add = builder.AddNamedSystem
    memory = add("object_memory", ObjectMemory(params=config.memory, period=period))
    builder.Connect(tracker.GetOutputPort("objects"), memory.GetInputPort("objects"))
    tparams = dataclasses.replace(config.tutor_model, tutor_yaw=math.pi)
    tutor_filter = add("tutor_filter", TutorModelFilter(params=tparams, period=period))
    builder.Connect(tracker.GetOutputPort("tutor"), tutor_filter.GetInputPort("tutor"))
    builder.Connect(memory.GetOutputPort("memory_poses"),
                    tutor_filter.GetInputPort("memory_poses"))
    filtered = tutor_filter.GetOutputPort("tutor_filtered")
    posture = add("posture_commands", PostureCommandRecognizer(params=config.posture,
                                                               period=period))
    builder.Connect(filtered, posture.GetInputPort("tutor"))
    segs = {}
    for mode in SEGMENTATION_MODES:
        seg = add(f"segmenter_{mode}", HandObjectSegmenter(mode, config.segmentation, period))
        builder.Connect(filtered, seg.GetInputPort("tutor_filtered"))
        builder.Connect(memory.GetOutputPort("memory_poses"), seg.GetInputPort("memory_poses"))
        builder.Connect(memory.GetOutputPort("memory_velocities"),
                        seg.GetInputPort("memory_velocities"))
        segs[mode] = seg
    aparams = dataclasses.replace(config.attention, head=head_geometry(config))
    attention = add("attention", Attention(params=aparams, period=period))
    builder.Connect(memory.GetOutputPort("memory_poses"), attention.GetInputPort("memory_poses"))
    builder.Connect(memory.GetOutputPort("confidence"), attention.GetInputPort("confidence"))
    builder.Connect(filtered, attention.GetInputPort("tutor_filtered"))
    builder.Connect(segs["nearest"].GetOutputPort("f"), attention.GetInputPort("f"))
    builder.Connect(st.head_pose.get_output_port(), attention.GetInputPort("head_pose"))
    servo = add("head_gaze", HeadGazeServo(head_geometry(config), period=period,
                                           initial=HEAD_DEFAULT))
    builder.Connect(attention.GetOutputPort("gaze_point"), servo.GetInputPort("gaze_point"))
    builder.Connect(servo.GetOutputPort("head_targets"),
                    st.robot_command.GetInputPort("head_targets"))
    if recording is not None:
        add_gaze_marker(builder, st.scene_graph, attention.GetOutputPort("gaze_point"))
        recording.add_to_builder(builder, st.scene_graph, plant=st.plant)
    ports = {name: tracker.GetOutputPort(name) for name in
             ("objects", "tutor", "objects_true", "tutor_true", "occlusion", "in_view")}
    ports.update(memory_poses=memory.GetOutputPort("memory_poses"),
                 confidence=memory.GetOutputPort("confidence"),
                 tutor_filtered=filtered, posture=posture.GetOutputPort("posture"),
                 saliency=attention.GetOutputPort("saliency"),
                 ranking=attention.GetOutputPort("ranking"),
                 gaze_point=attention.GetOutputPort("gaze_point"),
                 head_pose=st.head_pose.get_output_port())
    for mode, seg in segs.items():
        ports[f"f_{mode}"] = seg.GetOutputPort("f")
        ports[f"active_{mode}"] = seg.GetOutputPort("active")
    diagram = builder.Build()
    diagram.set_name("interactive_tutoring")
    return diagram, Handles(station=st, memory=memory, tutor_filter=tutor_filter,
                            posture=posture, segmenters=segs, attention=attention,
                            gaze_servo=servo, ports=ports)


def plan(config, tutor, trial_kind: str, seed: int):
    """The tutor's placement, program and script of one demonstration.

    ``trial_kind``: ``"stack"`` or ``"stick"``; highlights and postures as the config says.
    The tutor's own generator is ``rng(seed, "tutor")``.
    """
    from lfd_drake.partners.tutor import plan_demonstration, sample_placement, sample_program
    from lfd_drake.seeds import rng

    g = rng(seed, "tutor")
    stick = trial_kind == "stick"
    placement = sample_placement(g, stick_active=stick)
    program = sample_program(g, stick=stick, highlight=config.with_highlight,
                             posture=config.with_posture)
    return plan_demonstration(tutor, placement, program, g)


def simulate(config, tutor, trial_kind: str, seed: int, recording=None) -> dict:
    """Simulates one demonstration; returns ``{"t", streams..., "script", "rtf", ...}``."""
    from lfd_drake.systems.stations.tutoring import run_demonstration

    script = plan(config, tutor, trial_kind, seed)
    diagram, h = build_diagram(config, script=script, seed=seed, recording=recording)
    log = run_demonstration(diagram, h.station, ports=h.ports, recording=recording)
    return {"log": log, "script": script, "handles": h}
