"""``python -m lfd_drake.scenarios.walking_guidance {run,evaluate} ...``."""
import sys

from lfd_drake.scenario import scenario_main
from lfd_drake.scenarios import walking_guidance as scenario

sys.exit(scenario_main(scenario))
