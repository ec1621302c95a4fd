"""``python -m lfd_drake.scenarios.collaborative_lifting {run,evaluate} ...``."""
import sys

from lfd_drake.scenario import scenario_main
from lfd_drake.scenarios import collaborative_lifting as scenario

sys.exit(scenario_main(scenario))
