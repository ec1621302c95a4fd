"""Station builders: plant + sensors (+ partners) in one Diagram with named ports.

``MakeBaggageStation`` (Baxter, user, bag, skeleton tracker, object detector),
``MakeContainerStation`` (arm6, container, ball, F/T sensor and its signal chain) and
``add_lift_station`` (lifting rig, beam, wrist sensor) build the scenes the scenarios,
tests and users share.
"""

from lfd_drake.systems.stations.baggage import BaggageStationHandles, MakeBaggageStation
from lfd_drake.systems.stations.container import ContainerStation, MakeContainerStation
from lfd_drake.systems.stations.lift import LiftStation, add_lift_station, build_lift_plant

__all__ = ["BaggageStationHandles", "ContainerStation", "LiftStation",
           "MakeBaggageStation", "MakeContainerStation", "add_lift_station", "build_lift_plant"]
