"""The error model's constants of the tutoring scene's simulated vision (the robot's
colour-segmentation tracker, :class:`lfd_drake.systems.sensors.scene_tracker.SceneTracker`).

Kept apart from the system (numpy only) so that a scenario configuration nesting it loads
without pydrake. The model itself is described in the system's module docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TrackerParams"]


@dataclass
class TrackerParams:
    """Error model of :class:`~lfd_drake.systems.sensors.scene_tracker.SceneTracker` (see
    that module's docstring)."""

    sigma_object_m: float = 0.003
    sigma_yaw_rad: float = 0.03
    sigma_hand_m: float = 0.008
    sigma_head_m: float = 0.008
    p_drop_frame: float = 0.01
    p_miss_object: float = 0.02
    p_miss_hand: float = 0.02
    latency_frames: int = 2
    objects_need_view: bool = True
    occlusion_margin_m: float = 0.02
    p_occluded_miss: float = 0.3
    occluded_bias_m: float = 0.012
    grasp_radius_m: float = 0.05
    hand_bias_min_m: float = 0.01
    hand_bias_max_m: float = 0.03

    def __post_init__(self):
        if self.latency_frames < 0:
            raise ValueError(f"latency_frames must be >= 0, got {self.latency_frames}")
        for name in ("p_drop_frame", "p_miss_object", "p_miss_hand", "p_occluded_miss"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
