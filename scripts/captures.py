"""Draw seeded random captures of the packaged cases (issue 25) and write them as case files.

Each capture is a packaged case with random initial motion (mjdetumble.model.captures): the base angular
velocity in a uniform direction with the case's norm x U[0.5, 2], every selected rate x U[0.5, 1.5] with two
of them sign-flipped, the base linear velocity uniformly rotated; the rest as the case, [reference] dropped.
Every capture passes the case schema and the closure and conditioning checks of the initial state (a refused
draw is drawn again), so each file loads with --case-file and its initial state solves. These checks look at
the angles only, not at the rates the draw changes: whether a plan exists is for plan.py to tell.

Writes DIR/capture_s<seed>_<case>_<k>.toml per capture and the index DIR/captures.json; DIR is replaced whole,
so a folder holding other files is refused (exit 2, nothing written).

Example:
    python scripts/captures.py --seed 0 --n 48 --out out/captures/s0    # 24 of case1, then 24 of case2
    python scripts/plan.py --case-file out/captures/s0/capture_s0_case1_000.toml
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.captures import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
