"""Sensors as Drake systems: force/torque, wrist force, skeleton tracker, object detector.

Each samples the plant periodically, adds its own noise and faults from a generator kept in
the Context, and outputs NaN (plus a flag where it has one) during a dropout.
"""

from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS, ForceTorqueSensor
from lfd_drake.systems.sensors.object_detector import ObjectDetector
from lfd_drake.systems.sensors.skeleton_tracker import SkeletonNoise, SkeletonTracker, TrackerErrors
from lfd_drake.systems.sensors.wrist_force import WristSensor

__all__ = ["WRENCH_CHANNELS", "ForceTorqueSensor", "ObjectDetector", "SkeletonNoise",
           "SkeletonTracker", "TrackerErrors", "WristSensor"]
