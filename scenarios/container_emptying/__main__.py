"""``python -m lfd_drake.scenarios.container_emptying {run,evaluate} ...``."""
import sys

from lfd_drake.scenario import scenario_main
from lfd_drake.scenarios import container_emptying as scenario

sys.exit(scenario_main(scenario))
