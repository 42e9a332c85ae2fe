"""Plan a detumbling maneuver: the paper's trajectories and uniaxial cost, solved by PSO or Gauss-Newton.

Writes a plan file (JSON, schema in docs/planning.md) and figures like the paper's Fig. 4
(joint angles) and Fig. 5 (base angular velocity in the final principal axes), plus the
convergence history.

Examples:
    python scripts/plan.py --case 1                       # Gauss-Newton, a few seconds
    python scripts/plan.py --case 2 --method pso --seed 3 # the paper's PSO (slow)
    python scripts/plan.py --case-file my_case.toml --out out/my_plan.json
    python scripts/plan.py --case 2 --duration 20          # a variant: Case 2 in 20 s
    python scripts/plan.py --case 2 --torque-limit 100     # plan within 100 N m per joint (exit 3 if impossible)
    python scripts/plan.py --case-file out/captures/capture_s0_case2_000.toml   # a capture: auto start
    python scripts/plan.py --case-file out/captures/capture_s0_case2_001.toml --hold-test

Exit codes (docs/inputs.md, "Exit codes"): 0 planned (goal reached within the torque limit and the range; written
at --out); 2 bad input (nothing written); 3 target missed: the goal not reached or the torque limit exceeded (written
only as <out stem>.unconverged.json, which no run accepts), an auto start with no plan (one line 'no plan:
<category>: ...', nothing written), or with --hold-test a capture that cannot be held; 1 a plan that could not be
written (a non-finite result).
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.plan import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
