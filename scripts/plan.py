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

Exit codes: 0 planned (goal reached within the torque limit), 2 bad input (nothing written), 3 no plan
(auto start: one line 'no plan: <category>: ...', nothing written; otherwise: over the torque limit).
"""

from __future__ import annotations

import argparse
import sys

from mjdetumble.model.cases import add_case_arguments
from mjdetumble.planning.capture import CaptureOptions
from mjdetumble.planning.optimizers import METHODS
from mjdetumble.studies.jobs.plan import budget_flag, coarse_dt_flag, run, torque_limit_flag
from mjdetumble.studies.jobs.run_checks import parse_given, refuse_given
from mjdetumble.util import flags
from mjdetumble.util.outputs import run_main

_GN_ONLY = ("restarts", "wide_restarts", "global_restarts", "coarse_dt")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = ap.add_argument
    add_case_arguments(ap)
    add("--method", choices=sorted(METHODS), default="gn", help="gn: multi-start Gauss-Newton (default); pso: the paper's PSO")
    add("--seed", type=flags.seed, default=0, help="random seed, >= 0 (default 0)")
    add("--out", type=flags.output_file, help="plan file (default out/plans/<case>_<method>.json); figures go next to it")
    add("--max-iter", type=flags.positive_int, help="iteration budget, >= 1 (default: gn 80 per attempt, pso 300)")
    add("--restarts", type=flags.nonnegative_int, default=1, help="gn: attempts from the local start pool (default 1)")
    add("--wide-restarts", type=flags.nonnegative_int, default=20,
        help="gn: then attempts from a pool over the central 30%% of the box (default 20)")
    add("--global-restarts", type=flags.nonnegative_int, default=3,
        help="gn: then attempts from a uniform pool over the box (default 3)")
    add("--coarse-dt", type=coarse_dt_flag, default="auto",
        help="gn: rollout step of the coarse stage, s; 'auto' (default: 4 or 2 times --dt, whichever agrees with "
             "the fine rollout at the start) or 0 (none: every rollout at --dt)")
    add("--dt", type=flags.positive_float, default=0.5,
        help="rollout RK4 step, s, at most the duration / 30 (default 0.5)")
    add("--duration", type=flags.positive_float, help="variant: another maneuver duration, s (new case name and digest)")
    add("--range-deg", type=flags.positive_float, help="variant: another joint half-range, deg (new case name and digest)")
    add("--start", choices=("natural", "rest", "brake", "auto"),
        help="trajectory start instead of the case's [trajectory] one: natural (zero torque at capture), rest "
             "(the paper's theta_ddot(0) = 0), brake (the capture rates braked within --start-term s, then the "
             "polynomial from rest) or auto (hold test, then brake and natural starts over a widening range: the "
             "captures' default, docs/planning.md 'Captures'); a run tracks the plan only if its case allows the family")
    add("--start-term", type=flags.positive_float,
        help="the natural start's start term, or the brake time of --start brake, s (default: the case's)")
    add("--budget", type=budget_flag, default=CaptureOptions.budget_s,
        help=f"auto start: wall time of the whole search, s (default {CaptureOptions.budget_s:g}; then 'no plan: time budget')")
    add("--hold-test", action="store_true",
        help="only run the hold test (can a within-limit brake stop the joints on a regular chain?): exit 0 if "
             "holdable, 3 if not")
    add("--torque-limit", type=torque_limit_flag,
        help="joint-torque limit, N m, instead of the case's [limits] (0: unlimited)")
    add("--figures", type=flags.output_dir, help="folder for the figures (default: next to the plan file)")
    add("--no-figures", action="store_true", help="skip the PNG figures")
    return ap


def main(argv=None) -> int:
    ap = _parser()
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, _GN_ONLY, allowed=args.method == "gn", why="options of the Gauss-Newton planner, given with "
                 "--method pso")
    refuse_given(ap, given, ("start_term",), allowed=args.start not in ("rest", "auto"),
                 why="the start term belongs to the natural and brake starts")
    refuse_given(ap, given, ("figures",), allowed=not args.no_figures, why="given with --no-figures")
    return run(**vars(args))


if __name__ == "__main__":
    sys.exit(run_main(main))
