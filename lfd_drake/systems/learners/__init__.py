"""Every learner's LeafSystem: a fitted model, named ports, all state in the Context.

Each calls its learner's step API from a periodic update, so an offline replay of the
learner reproduces the system's outputs exactly.
"""

from lfd_drake.systems.learners.admittance import GMRAdmittanceController
from lfd_drake.systems.learners.gp_observer import GPPerturbationObserver
from lfd_drake.systems.learners.pahmm import PaHMMRecognizer
from lfd_drake.systems.learners.wrench_policy import GMRaPolicy, GMRPolicy

__all__ = [
    "GMRAdmittanceController", "GMRPolicy", "GMRaPolicy", "GPPerturbationObserver",
    "PaHMMRecognizer",
]
