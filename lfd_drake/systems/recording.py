"""Headless Meshcat recordings written as self-contained HTML pages.

One helper, :class:`Recording`, owns a Drake :class:`~pydrake.geometry.Meshcat` bound to
``localhost`` only, adds a :class:`~pydrake.geometry.MeshcatVisualizer` (and, where contact
matters, a :class:`~pydrake.multibody.meshcat.ContactVisualizer`) to a diagram builder,
records the simulation and writes ``meshcat.StaticHtml()`` to disk. Closing it (or leaving
its ``with`` block) deletes the Meshcat server, so nothing is left listening.

Example::

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    ...
    plant.Finalize()
    with Recording() as rec:
        rec.add_to_builder(builder, scene_graph, plant=plant, contact=True)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        rec.start()
        simulator.AdvanceTo(2.0)
        rec.save("runs/x/recording.html")
"""

from __future__ import annotations

from pathlib import Path

from pydrake.geometry import (
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
)
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams


class Recording:
    """Adds Meshcat visualisation to a builder and saves what it recorded as HTML.

    Args:
        publish_period: Visualiser frame period in seconds (default 1/30 s keeps files small).
        camera_xyz: Optional camera position ``(x, y, z)`` in the world frame, looking at
            ``target_xyz``.
        target_xyz: Camera target when ``camera_xyz`` is given.
    """

    def __init__(self, publish_period: float = 1.0 / 30.0, camera_xyz=None,
                 target_xyz=(0.0, 0.0, 0.8)):
        if publish_period <= 0:
            raise ValueError(f"publish_period must be > 0, got {publish_period}")
        self.publish_period = publish_period
        self.camera_xyz = camera_xyz
        self.target_xyz = target_xyz
        self._meshcat: Meshcat | None = Meshcat(
            MeshcatParams(host="localhost", show_stats_plot=False))
        self._visualizer: MeshcatVisualizer | None = None

    @property
    def meshcat(self) -> Meshcat:
        """The underlying Meshcat (e.g. to add extra shapes); raises after :meth:`close`."""
        if self._meshcat is None:
            raise RuntimeError("this Recording is closed")
        return self._meshcat

    @property
    def animation(self):
        """The MeshcatAnimation being recorded (to animate extra shapes, e.g. a force arrow).

        Raises:
            RuntimeError: Before :meth:`add_to_builder` or after :meth:`close`.
        """
        if self._visualizer is None:
            raise RuntimeError("this Recording has no visualizer yet (call add_to_builder)")
        return self._visualizer.get_mutable_recording()

    def add_to_builder(self, builder, scene_graph, plant=None, contact: bool = False):
        """Connects an illustration-role visualiser (and a contact visualiser) to ``builder``.

        Args:
            builder: The :class:`~pydrake.systems.framework.DiagramBuilder` (not yet built).
            scene_graph: The SceneGraph of the plant.
            plant: The MultibodyPlant; required when ``contact`` is True.
            contact: Also draw contact forces (ContactVisualizer).

        Returns:
            The MeshcatVisualizer system.
        """
        if self._visualizer is not None:
            raise RuntimeError("add_to_builder was already called on this Recording")
        params = MeshcatVisualizerParams(role=Role.kIllustration,
                                         publish_period=self.publish_period)
        self._visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, self.meshcat, params)
        if contact:
            if plant is None:
                raise ValueError("contact=True needs the plant")
            ContactVisualizer.AddToBuilder(
                builder, plant, self.meshcat,
                ContactVisualizerParams(publish_period=self.publish_period, newtons_per_meter=50.0))
        if self.camera_xyz is not None:
            self.meshcat.SetCameraPose(list(self.camera_xyz), list(self.target_xyz))
        return self._visualizer

    def shown_instances(self, plant) -> list[str]:
        """Names of the plant's model instances that the visualiser has drawn in Meshcat."""
        names = (plant.GetModelInstanceName(plant.GetModelInstanceByName(n))
                 for n in _instance_names(plant))
        return sorted(n for n in names if self.meshcat.HasPath(f"/drake/visualizer/{n}"))

    def start(self) -> None:
        """Starts recording frames (call after ``builder.Build()``, before simulating)."""
        if self._visualizer is None:
            raise RuntimeError("call add_to_builder before start")
        self._visualizer.StartRecording(set_transforms_while_recording=False)

    def save(self, path: str | Path) -> Path:
        """Stops recording, publishes the animation and writes the self-contained HTML page."""
        if self._visualizer is None:
            raise RuntimeError("nothing to save: add_to_builder and start were not called")
        self._visualizer.StopRecording()
        self._visualizer.PublishRecording()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.meshcat.StaticHtml(), encoding="utf-8")
        return path

    def close(self) -> None:
        """Deletes the Meshcat server (its port is released at once)."""
        self._visualizer = None
        self._meshcat = None

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _instance_names(plant) -> list[str]:
    from pydrake.multibody.tree import ModelInstanceIndex

    return [plant.GetModelInstanceName(ModelInstanceIndex(i))
            for i in range(plant.num_model_instances())]
