"""Baselines of DualArmDetumble-v1 per tier (case1, case2, held-out captures), evaluated in MuJoCo (issue 28).

Zero action (the brake, in the velocity mode), random actions, a decoupled joint PD and the reference (the
shipped plan tracked through the rate loop; on the captures tier with --plan-captures: each start planned), one
table per tier: return mean and std, success rate, median final transverse fraction, episode length.

Examples:
    python scripts/baselines.py                          # 20 held-out captures, RK4 at 2 ms, out/baselines
    python scripts/baselines.py --plan-captures          # also plan and track every held-out capture
    python scripts/baselines.py --integrator default --captures 40 --out docs/baselines_v1
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.baselines import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
