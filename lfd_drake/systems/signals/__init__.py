"""Signal conditioning systems: filters, mass compensation, integrators, feed-forward,
skeleton features."""

from lfd_drake.systems.signals.feedforward import GravityFeedforward
from lfd_drake.systems.signals.integrators import JointVelocityIntegrator
from lfd_drake.systems.signals.lowpass import ButterworthLowPass
from lfd_drake.systems.signals.mass_compensation import MassCompensation
from lfd_drake.systems.signals.skeleton_features import BaggageFeatures, SkeletonFeatures

__all__ = ["BaggageFeatures", "ButterworthLowPass", "GravityFeedforward",
           "JointVelocityIntegrator", "MassCompensation", "SkeletonFeatures"]
