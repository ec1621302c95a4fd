"""LeafSystem wrappers of the pure partner models in :mod:`lfd_drake.partners`."""

from lfd_drake.systems.partners.haptic_teacher import HapticTeacher
from lfd_drake.systems.partners.lift import LiftPartner, PartnerFigure, TeleopTeacher
from lfd_drake.systems.partners.performer import BaggageMotionSource

__all__ = ["BaggageMotionSource", "HapticTeacher", "LiftPartner", "PartnerFigure",
           "TeleopTeacher"]
