"""Search the unpublished joint axes and grasp frame (issue 9); write the ranking as JSON + markdown.

Stages (see mjdetumble/planning/axis_search.py for the hypotheses and axis_report.py for the
ranking): pair the arms' axis assignments at the paper's Case-1 angles, derive Arm-beta's grasp
so the loop closes there, keep the plausible grasps, measure conditioning / regular-trajectory fractions / distance to the
paper's printed rates, then plan both cases on the best few with the Gauss-Newton planner.

Example:
    python scripts/reconstruct.py --out docs/reconstruct            # about 10 min on 2 cores
    python scripts/reconstruct.py --out docs/reconstruct --apply 0  # write candidate #0 into model.toml
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjdetumble.studies.axis_report import apply_candidate, reconstruct
from mjdetumble.studies.jobs.run_checks import parse_given, refuse_given
from mjdetumble.util import flags
from mjdetumble.util.outputs import run_main

_SEARCH = ("pairs", "samples", "plan_top", "plan_iter", "face_tol", "approach_deg", "rate_fit", "seed")


def _stem(text: str) -> Path:
    """An argparse type: an output stem whose .json and .md can be written."""
    path = Path(text)
    for suffix in (".json", ".md"):
        flags.output_file(str(path.with_suffix(suffix)))
    return path


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = ap.add_argument
    add("--out", type=_stem, default=Path("docs/reconstruct"), help="output stem (.json and .md are added)")
    add("--pairs", type=flags.positive_int, default=6000, help="arm pairs kept by the k-d tree stage")
    add("--samples", type=flags.positive_int, default=8, help="sampled trajectories per case for the regularity test")
    add("--plan-top", type=flags.nonnegative_int, default=6, help="candidates planned in stage (d)")
    add("--plan-iter", type=flags.positive_int, default=80, help="Gauss-Newton iterations per planning attempt")
    add("--face-tol", type=flags.positive_float, default=0.10, help="grasp point distance from the -z face plane, m")
    add("--approach-deg", type=flags.number(low=0, high=180, low_open=True), default=25.0,
        help="largest angle of B15 to the face normal, deg, in (0, 180]")
    add("--rate-fit", type=flags.nonnegative_int, default=40,
        help="also pair the N best rate-fitting assignments of each arm (0: off)")
    add("--seed", type=flags.seed, default=0, help="seed of the sampled trajectories and the planner")
    add("--apply", type=flags.nonnegative_int, metavar="RANK",
        help="write candidate RANK of an existing report (--out) into the model file and stop")
    add("--model-file", type=flags.input_file,
        default=Path(__file__).resolve().parents[1] / "mjdetumble/model/data/model.toml")
    return ap


def main(argv=None) -> int:
    ap = _parser()
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, _SEARCH, allowed=args.apply is None, why="options of the search, given with --apply")
    refuse_given(ap, given, ("model_file",), allowed=args.apply is not None, why="the file --apply rewrites, given "
                 "without --apply")
    if args.apply is not None:
        report = args.out.with_suffix(".json")
        try:
            flags.input_file(str(report))
            flags.output_file(str(args.model_file))
            print(apply_candidate(report, args.apply, args.model_file))
        except (argparse.ArgumentTypeError, ValueError) as exc:
            print(f"error: --apply: {exc}", file=sys.stderr)
            return 2
        except (KeyError, TypeError, IndexError) as exc:
            print(f"error: --apply: {report} holds no candidate {args.apply} of a reconstruction report "
                  f"({type(exc).__name__}: {exc})", file=sys.stderr)
            return 2
        return 0
    reconstruct(**vars(args))
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
