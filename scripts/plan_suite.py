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
    python scripts/plan_suite.py --seed 0 --n 48 --track 8      # about 10-20 min on 2 cores
    python scripts/plan_suite.py --seed 1 --n 4 --workers 1     # a quick look
"""

from __future__ import annotations

import argparse
import sys

from mjdetumble.model.cases import packaged_cases
from mjdetumble.planning.capture import CaptureOptions
from mjdetumble.studies.jobs.plan import budget_flag
from mjdetumble.studies.jobs.plan_suite import run
from mjdetumble.util import flags
from mjdetumble.util.outputs import run_main


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = ap.add_argument
    add("--seed", type=flags.seed, default=0, help="the suite's seed, >= 0 (default 0)")
    add("--n", type=flags.positive_int, default=48, help="captures, split evenly over --cases (default 48)")
    add("--cases", nargs="+", choices=packaged_cases(), default=["case1", "case2"], help="cases to draw from (default both)")
    add("--track", type=flags.nonnegative_int, default=0, help="track the first K plans in MuJoCo (default 0)")
    add("--workers", type=flags.positive_int, help="local worker processes (default: the cores; 1: this process)")
    add("--scheduler", help="a Dask scheduler address (tcp://host:8786) instead of local workers")
    add("--out", type=flags.output_dir, help="output folder (default out/capture_suite/s<seed>), replaced whole")
    add("--budget", type=budget_flag, default=CaptureOptions.budget_s,
        help=f"each capture's search time, s (default {CaptureOptions.budget_s:g})")
    add("--quiet", action="store_true", help="no progress lines")
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.scheduler and args.workers:
        _parser().error("--workers: given with --scheduler (the cluster's workers run the trials)")
    return run(**{**vars(args), "cases": tuple(args.cases)})


if __name__ == "__main__":
    sys.exit(run_main(main))
