"""Seed 002's GP perturbation observer, the learning half (no pydrake): the periodic ARD
kernel, a sparse GP predictor for control-rate queries, the stability model, the posture
embedding, Table I's validation, the envelope observer core and the PD adaptation law.

The module constants fix the order of every vector the walking systems exchange:
:data:`STABILITY_PARAMETERS`, :data:`BEHAVIOUR_PARAMETERS`, :data:`GUIDANCE_AXES`.
"""

from lfd_drake.learning.gp.adaptation import AdaptationLaw, AdaptationParams
from lfd_drake.learning.gp.embedding import PostureEmbedding, pc_amplitude_by_velocity
from lfd_drake.learning.gp.envelope import (
    GUIDANCE_AXES,
    Envelope,
    EnvelopeParams,
    calibrate_k,
    count_detections,
)
from lfd_drake.learning.gp.kernels import PeriodicARD, make_kernel, periodic_ard, se_ard
from lfd_drake.learning.gp.observer import MaskParams, PerturbationObserver, mask_flags
from lfd_drake.learning.gp.sparse import SparseGP, SparseGPBank, exact_gp
from lfd_drake.learning.gp.stability import (
    BEHAVIOUR_PARAMETERS,
    STABILITY_PARAMETERS,
    STABILITY_UNITS,
    StabilityModel,
)
from lfd_drake.learning.gp.validation import cross_validated_rmse, rmse_vs_samples

__all__ = ["AdaptationLaw", "AdaptationParams", "PostureEmbedding", "pc_amplitude_by_velocity",
           "GUIDANCE_AXES", "Envelope", "EnvelopeParams", "calibrate_k", "count_detections",
           "PeriodicARD", "make_kernel", "periodic_ard", "se_ard", "SparseGP", "SparseGPBank",
           "exact_gp", "BEHAVIOUR_PARAMETERS", "STABILITY_PARAMETERS", "STABILITY_UNITS",
           "StabilityModel", "cross_validated_rmse", "rmse_vs_samples", "PerturbationObserver",
           "MaskParams", "mask_flags"]
