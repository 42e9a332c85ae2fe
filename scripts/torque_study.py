"""The torque-limit sweep (issue 20): both cases in both trajectory families, held to limits of 50-500 N m and unlimited.

Each case is planned once per family (Gauss-Newton, seed 0, the scripts/plan.py settings) without
a limit; each limit then runs the planner's limit enforcement on that plan (check on the 0.05 s
grid, hinge refinement if it is over), as ``plan.py --torque-limit L`` would. Per case, family and
limit it records the peak torque (joint, time), the start torque u(0), J, the planning time and
the status ("feasible" or "over the torque limit"). Writes a JSON study file (format
``mjdetumble-torque-study/1``, documented in ``mjdetumble/studies/torque_study.py``, rewritten
atomically after every case and family) and the Markdown tables of docs/planning.md.

Examples:
    python scripts/torque_study.py                      # both cases, about 5-15 min on 2 cores
    python scripts/torque_study.py --quick              # Case 1 with a small budget, seconds
    python scripts/torque_study.py --cases 2 --families natural --limits 250 0
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.torque_study import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
