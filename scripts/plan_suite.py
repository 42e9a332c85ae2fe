"""The capture suite: seeded random captures of the packaged cases, each planned by the auto planner.

Draws --n captures (mjdetumble.model.captures: the base angular velocity in a random direction with its
norm x U[0.5, 2], each selected rate x U[0.5, 1.5] with two sign-flipped, the linear velocity rotated),
runs plan.py's auto start on each (hold test, then the brake and natural starts over a widening range;
docs/planning.md, "Captures"), and tracks the first --track plans in MuJoCo. Every capture is a trial of
the one runner: a local process pool by default, a Dask cluster with --scheduler.

Writes (the folder is replaced whole):
    <out>/suite.json          per capture: holdable, success, failure category, J, wall time, attempts, range,
                              start, peak torque; tracked: final transverse fraction and tracking error; a summary
    <out>/captures/*.toml     the captures' case files
    <out>/plans/*.json        the plans found
    <out>/track/<capture>/    the tracked runs' metrics and figures

Examples:
    python scripts/plan_suite.py --seed 0 --n 48 --track 8      # about 2 min on 2 cores
    python scripts/plan_suite.py --seed 1 --n 4 --workers 1     # a quick look
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.plan_suite import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
