"""Parallel HMMs (PaHMM) for recognising cooperative behaviours from one demonstration.

The learning and recognition parts of the baggage-handling study, in numpy/hmmlearn:

* **Features** (:mod:`lfd_drake.learning.features.skeleton`,
  :mod:`lfd_drake.learning.features.objects`): arm angles and their velocities
  (``o_t^HRI``), the discrete object state.
* **Segmentation** (:mod:`lfd_drake.learning.segmentation`): cut a demonstration where both
  teachers are back at rest; eq. (4); the online onset / return-to-rest detectors.
* **Models** (:mod:`.fit`, :mod:`.model`): one left-right Gaussian HMM per behaviour over
  ``o^HRI`` (N = 20, eqs. (1)-(3), Baum-Welch with hmmlearn), the per-state robot responses
  ``r_n = (theta_n, k_n, c_n)``, one left-right categorical HMM per behaviour over the
  object state, and a rest hypothesis.
* **Recognition**: :class:`WindowScorer` (:mod:`.scorers`) gives, per tick and per
  behaviour, the exact log-likelihood of the last ``F`` observations (and the Viterbi end
  state) with constant work per tick, through the one forward step of
  :mod:`lfd_drake.learning.hmm.forward`; :mod:`.decision` is the decision layer, eq. (5)
  (:func:`decide`, :func:`decide_with_rest`, :func:`decide_two_stage`, dispatched by
  :func:`decide_tick` online and :func:`decide_series` offline); :class:`PaHMM` and
  :class:`SingleLayerHMM` (the HRIHMM and HOHMM baselines) put them together, with
  ``reset()`` / ``step()`` for a control loop and ``save()`` / ``load()`` as .npz + JSON.

Nothing here imports pydrake.
"""

from lfd_drake.learning.features.objects import (
    N_OBJECT_STATES,
    OBJECT_STATES,
    hohmm_features,
    hohmm_object_features,
    object_distances,
    object_state,
    object_states,
)
from lfd_drake.learning.features.skeleton import (
    MOTION_ANGLES,
    N_ANGLES,
    N_FEATURES,
    POINTS,
    UserFeatureExtractor,
    arm_angles,
    user_features,
)
from lfd_drake.learning.pahmm.decision import (
    OnlineState,
    Recognition,
    decide,
    decide_series,
    decide_tick,
    decide_two_stage,
    decide_with_rest,
)
from lfd_drake.learning.pahmm.demonstration import BEHAVIOURS, Demonstration
from lfd_drake.learning.pahmm.fit import (
    OBJECT_EMISSION_FLOOR,
    REST_OBJECT_MODELS,
    _fit_gaussian_lr,
    fit_left_right_categorical,
    fit_rest_model,
    sticky_rest_object_model,
)
from lfd_drake.learning.pahmm.model import (
    OBJECT_INPUTS,
    PaHMM,
    SingleLayerHMM,
    single_layer_observations,
)
from lfd_drake.learning.pahmm.scorers import RestScorer, WindowScorer, diag_gaussian_log_emissions
from lfd_drake.learning.segmentation import (
    MotionOnset,
    RestReturn,
    away_from_rest,
    cooperative_flags,
    segment_by_rest,
)

__all__ = [
    "BEHAVIOURS",
    "MOTION_ANGLES",
    "N_ANGLES",
    "N_FEATURES",
    "N_OBJECT_STATES",
    "OBJECT_EMISSION_FLOOR",
    "OBJECT_INPUTS",
    "OBJECT_STATES",
    "POINTS",
    "REST_OBJECT_MODELS",
    "Demonstration",
    "MotionOnset",
    "OnlineState",
    "PaHMM",
    "Recognition",
    "RestReturn",
    "RestScorer",
    "SingleLayerHMM",
    "UserFeatureExtractor",
    "WindowScorer",
    "_fit_gaussian_lr",
    "arm_angles",
    "away_from_rest",
    "cooperative_flags",
    "decide",
    "decide_series",
    "decide_tick",
    "decide_two_stage",
    "decide_with_rest",
    "diag_gaussian_log_emissions",
    "fit_left_right_categorical",
    "fit_rest_model",
    "hohmm_features",
    "hohmm_object_features",
    "object_distances",
    "object_state",
    "object_states",
    "segment_by_rest",
    "single_layer_observations",
    "sticky_rest_object_model",
    "user_features",
]
