"""``python -m lfd_drake.scenarios.baggage_recognition {run,evaluate} ...``."""
import sys

from lfd_drake.scenario import scenario_main
from lfd_drake.scenarios import baggage_recognition as scenario

sys.exit(scenario_main(scenario))
