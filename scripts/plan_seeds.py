"""Plan a case over several seeds with PSO and Gauss-Newton: how often each reaches J < goal, at what cost.

A study, not a unit test (PSO takes minutes per seed). Writes a JSON file (format
``mjdetumble-seed-study/1``, rewritten atomically after every run) and prints one line per run
and a summary per method.

Examples:
    python scripts/plan_seeds.py --case 2 --seeds 0 1 2 3 --pso-max-iter 300 --json out/seeds_case2.json
    python scripts/plan_seeds.py --case 1 --seeds 0 1 2 --methods gn
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.plan_seeds import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
