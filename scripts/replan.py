"""Open-loop against closed-loop detumbling (issue 19): the figure of finished ``robustness.py --replan`` sweeps.

Draws, per case, the final transverse fraction of every plant at every level: open loop (the
open-loop sweep's results given with --open, same plants and seed; else the first-order open-loop
prediction each closed-loop trial stores) and closed loop. The sweeps themselves run with
``scripts/robustness.py --replan`` (one plant: ``scripts/track.py --replan``); docs/replanning.md.

Example:
    python scripts/replan.py --out docs/figures/replanning/open_vs_closed.png
        --closed out/robustness/case1_replan/robustness.json out/robustness/case2_replan/robustness.json
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.replan import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
