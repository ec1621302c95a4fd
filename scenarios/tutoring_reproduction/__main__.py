"""``python -m lfd_drake.scenarios.tutoring_reproduction {run,evaluate} ...``."""
import sys

from lfd_drake.scenario import scenario_main
from lfd_drake.scenarios import tutoring_reproduction as scenario

sys.exit(scenario_main(scenario))
