"""Reproduce the paper with one command: every step, a resumable cache, and the report docs/reproduction.md.

Runs the initial-state table of both cases, the planning of Case 1 and Case 2 (Gauss-Newton and the
paper's PSO), tracking of both plans in MuJoCo with a coast, the robustness sweeps at 1% and 3%
inertia error, the fuel study and the cross-validation, each as a library job (the function behind
the script of the same name, mjdetumble/studies/jobs/) in a worker process, or a library call. A
finished step is cached in <out>/<mode>/cache/ and not redone unless its code, options or inputs
changed. Then writes, from the steps' results only:

    <docs>/reproduction_<mode>.json   the summary: every number, per step status, command and wall time
    <docs>/reproduction.md            the report: the paper's statements beside this project's numbers
    <docs>/figures/reproduction/      the full run's figures (Fig. 4-11 and the rest)

Examples:
    python scripts/reproduce.py                 # the full run (under an hour on 2 cores)
    python scripts/reproduce.py --quick         # the reduced run (a few minutes); the test reruns it
    python scripts/reproduce.py --quick --out /tmp/repro --docs /tmp/repro/docs   # leave docs/ alone
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from mjdetumble import reproduce
from mjdetumble.studies.jobs.run_checks import parse_given, refuse_given
from mjdetumble.util import flags
from mjdetumble.util.outputs import run_main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the reduced run: fewer trials, shorter coast, no PSO")
    ap.add_argument("--out", type=flags.output_dir, default=Path("out/reproduce"),
                    help="work folder; the run uses <out>/quick or <out>/full (default out/reproduce)")
    ap.add_argument("--docs", type=flags.output_dir, default=Path("docs"),
                    help="folder of reproduction.md, reproduction_<mode>.json and figures/reproduction/ (default docs)")
    ap.add_argument("--jobs", type=flags.positive_int, default=min(2, os.cpu_count() or 1),
                    help="steps run at once (default: 2, or 1 on a single core)")
    ap.add_argument("--force", action="store_true", help="ignore the cache: redo every step")
    ap.add_argument("--list", action="store_true", help="print the steps and their commands, run nothing")
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, ("force", "docs", "jobs"), allowed=not args.list,
                 why="options of a run, given with --list (it prints the steps and runs nothing)")
    mode = "quick" if args.quick else "full"
    if args.list:
        work = args.out.resolve() / mode
        for s in reproduce.steps(mode):
            print(f"{s.name:18s} {s.title}\n{'':18s} {s.command(work)}")
        return 0
    try:
        return reproduce.reproduce(mode=mode, out=args.out, docs=args.docs, jobs=args.jobs, force=args.force)
    except KeyboardInterrupt:
        print("interrupted: the finished steps stay cached; rerun to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(run_main(main))
