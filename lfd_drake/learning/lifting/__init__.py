"""Learning side of the collaborative lifting task (numpy/scipy/sklearn/hmmlearn, no Drake).

* :mod:`~lfd_drake.learning.lifting.roles` -- the role-merged GMM (:func:`fit_role_mixture`),
  the two GMR queries of eqs. (2)-(3) (:class:`LiftingGMR`) and the role HMM
  (:func:`fit_role_hmm`);
* :mod:`~lfd_drake.learning.lifting.admittance` -- eq. (4) with the out-of-distribution
  guard and the fault policy (:class:`AdmittanceParams`, :class:`AdmittanceLaw`) on a state
  vector with a named layout;
* :mod:`~lfd_drake.learning.lifting.guard` -- the guard's calibration from held-out
  demonstrations (:func:`heldout_loglik`, :func:`guard_threshold`,
  :func:`cusum_engage_level`, :class:`GuardCalibration`);
* :mod:`~lfd_drake.learning.lifting.blend` -- the uncertainty-aware variant of eq. (4)
  (:class:`~lfd_drake.learning.lifting.blend.UncertaintyAwareLaw`: trust from the
  log-likelihood and the GMR variance, blended towards a damped follower);
* :mod:`~lfd_drake.learning.lifting.model` -- the taught model :class:`LiftModels`, its
  file, and :func:`admittance_params` (model + user parameters -> controller parameters).

The simulated partners are in :mod:`lfd_drake.partners.lift_partner`.
"""

from lfd_drake.learning.lifting.admittance import AdmittanceLaw, AdmittanceParams
from lfd_drake.learning.lifting.guard import (
    GuardCalibration,
    cusum_engage_level,
    guard_threshold,
    heldout_loglik,
)
from lfd_drake.learning.lifting.model import (
    LIFTING_FORMAT,
    MODEL_FILE,
    LiftingModelFile,
    LiftModels,
    admittance_params,
    load_lifting_model,
    save_lifting_model,
)
from lfd_drake.learning.lifting.roles import (
    FOLLOWER,
    LEADER,
    XD,
    F,
    LiftingGMR,
    X,
    fit_role_hmm,
    fit_role_mixture,
)

__all__ = [
    "X", "XD", "F", "LEADER", "FOLLOWER", "fit_role_mixture", "LiftingGMR", "fit_role_hmm",
    "AdmittanceParams", "AdmittanceLaw", "guard_threshold", "heldout_loglik",
    "cusum_engage_level", "GuardCalibration", "LiftingModelFile", "LIFTING_FORMAT",
    "MODEL_FILE", "save_lifting_model", "load_lifting_model", "LiftModels",
    "admittance_params",
]
