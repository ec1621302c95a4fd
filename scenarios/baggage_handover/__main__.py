"""``python -m lfd_drake.scenarios.baggage_handover {run,evaluate} ...``."""
import sys

from lfd_drake.scenario import scenario_main
from lfd_drake.scenarios import baggage_handover as scenario

sys.exit(scenario_main(scenario))
