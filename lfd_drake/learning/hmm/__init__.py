"""Hidden Markov models: one forward step, fitting, chains, and HMM-based GMR (eq. (8)).

* :mod:`.forward` -- the normalised forward recursion, the one implementation every
  caller uses (:class:`OnlineForward`, :func:`forward_predict`, :func:`forward_update`).
* :mod:`.fit` -- ergodic or left-right Gaussian HMMs with hmmlearn.
* :mod:`.chain` -- stochastic-matrix checks, stationary distribution, left-right chains.
* :mod:`.gmra` -- :class:`GMRa`, GMR weighted by the forward variable (one dropout
  policy, ``step(x | None)``), and :func:`fit_gmra_policy`.

Nothing here imports pydrake.
"""

from lfd_drake.learning.hmm.chain import (
    left_right_transmat,
    stationary_distribution,
    validate_stochastic,
)
from lfd_drake.learning.hmm.fit import (
    HMMFitWarning,
    HMMInit,
    fit_gaussian_hmm,
    gaussian_log_emissions,
    left_right_hmm_init,
    score_hmm,
)
from lfd_drake.learning.hmm.forward import (
    ImpossibleObservationError,
    OnlineForward,
    check_log_b,
    forward_predict,
    forward_update,
)
from lfd_drake.learning.hmm.gmra import GMRa, GMRaState, fit_gmra_policy

__all__ = [
    "GMRa",
    "GMRaState",
    "HMMFitWarning",
    "HMMInit",
    "ImpossibleObservationError",
    "OnlineForward",
    "check_log_b",
    "fit_gaussian_hmm",
    "fit_gmra_policy",
    "forward_predict",
    "forward_update",
    "gaussian_log_emissions",
    "left_right_hmm_init",
    "left_right_transmat",
    "score_hmm",
    "stationary_distribution",
    "validate_stochastic",
]
