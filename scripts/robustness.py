"""Monte Carlo robustness of a detumbling plan to inertia errors in the plant (paper section 4.3, Fig. 10-11).

For every error level, N plants whose masses and principal moments are each scaled by an
independent uniform factor in [1 - e, 1 + e] (trial k of level e is always the same plant for the
same --seed, whatever N or the workers), each tracking the NOMINAL plan with the NOMINAL
computed-torque controller, the joints locked at tf, then coasting. Trials run on a local process
pool (--workers, default: the cores) or on a Dask distributed cluster (--scheduler; pip install
-e '.[cluster]'), with identical results. Also computes the first-order worst case over every draw
(the bound; --no-bound skips its 65 rollouts). Writes into the output folder (atomically):

    robustness.json          per trial: drawn errors, transverse fraction (end, tf, coast envelope,
                             first-order prediction), final omega_s, tracking error, status/message;
                             per level: median / p95 / max; the bound
    histories.npz            per trial: t and omega_s (the plant's principal axes at tf)
    omega_s_<e>pct.png       base angular velocity in the principal axes, one curve per trial (Fig. 10/11)
    transverse_fraction.png  final transverse fraction per level, with the bound

Examples:
    python scripts/robustness.py --case 1 --error 0.01 0.03 --trials 20 --seed 0
    python scripts/robustness.py --case 1 --error 0.03 --trials 100 --scheduler tcp://10.0.0.5:8786
    python scripts/robustness.py --error 0.03 --trials 4 --until 5 --no-bound --out out/preview
    python scripts/robustness.py --case 1 --error 0.01 0.03 0.1 --trials 20 --replan    # closed loop (issue 19)
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from mjdetumble.model.cases import add_case_arguments  # noqa: E402
from mjdetumble.studies import tracking  # noqa: E402
from mjdetumble.studies.jobs.replan import add_replan_arguments  # noqa: E402
from mjdetumble.studies.jobs.robustness import DEFAULT_COAST, run  # noqa: E402
from mjdetumble.studies.jobs.run_checks import below_one, parse_given, refuse_given  # noqa: E402
from mjdetumble.studies.robustness import default_workers  # noqa: E402
from mjdetumble.util import flags  # noqa: E402
from mjdetumble.util.outputs import run_main  # noqa: E402

# what --replot ignores (it only redraws an existing result): refused with it
_RUN_ONLY = ("plan", "error", "trials", "seed", "workers", "scheduler", "coast", "coast_dt", "until", "no_bound", "replan",
             "replan_at", "id_window", "sensor_noise")
_REPLAN_ONLY = ("replan_at", "id_window", "sensor_noise")  # options of the closed loop: refused without --replan


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = ap.add_argument
    add_case_arguments(ap, file_help="a case TOML file instead of a packaged case (needs --plan)")
    add("--plan", type=flags.input_file, help="plan file (default: the plan shipped for the case)")
    add("--error", type=below_one, nargs="+", default=[0.01, 0.03], metavar="E",
        help="relative inertia error levels, each in [0, 1) (default 0.01 0.03: the paper's 1%% and 3%%)")
    add("--trials", type=flags.positive_int, default=20, help="trials per level, >= 1 (default 20)")
    add("--seed", type=flags.seed, default=0, help="sweep seed, >= 0 (default 0)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--workers", type=flags.positive_int,
                       help=f"local worker processes, >= 1 (default: the cores, here {default_workers()}; "
                            "1 runs in this process)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on a Dask distributed cluster, e.g. tcp://host:8786 (workers: dask worker ADDRESS "
                            "--nthreads 1, same checkout installed)")
    add("--out", type=flags.output_dir, help="output folder (default out/robustness/<case>)")
    add("--json", type=flags.output_file, help="result file (default <out>/robustness.json)")
    add("--coast", type=flags.nonnegative_float, default=DEFAULT_COAST,
        help=f"seconds simulated after tf, joints locked (default {DEFAULT_COAST:g})")
    add("--coast-dt", type=flags.positive_float, default=tracking.TrackOptions.coast_dt,
        help=f"longest plant timestep of the locked coast, s (default {tracking.TrackOptions.coast_dt:g}; "
             f"{tracking.PAPER_COAST_DT:g}: the plant's own, as the reproduction runs)")
    add("--until", type=flags.positive_float, help="stop every trial at this time, s (a preview; the summary covers what ran)")
    add("--no-bound", action="store_true", help="skip the first-order worst-case bound (65 rollouts)")
    add("--quiet", action="store_true", help="no progress bar")
    add("--replot", action="store_true",
        help="only redraw the figures and reprint the summary of the result in --out (or --json); runs nothing")
    add_replan_arguments(ap)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, _RUN_ONLY, allowed=not args.replot,
                 why="options of a run, given with --replot (it only redraws; runs nothing)")
    refuse_given(ap, given, _REPLAN_ONLY, allowed=args.replan, why="options of the closed loop, given without --replan")
    refuse_given(ap, given, ("no_bound",), allowed=not args.replan, why="--replan computes no bound")
    return run(**vars(args))


if __name__ == "__main__":
    sys.exit(run_main(main))
