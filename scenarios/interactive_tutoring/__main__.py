"""``python -m lfd_drake.scenarios.interactive_tutoring {run,evaluate} ...``."""
import sys

from lfd_drake.scenario import scenario_main
from lfd_drake.scenarios import interactive_tutoring as scenario

sys.exit(scenario_main(scenario))
