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

import argparse
import sys

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.captures import capture_index, draw_captures, write_toml
from mjdetumble.model.cases import CaseError, packaged_cases
from mjdetumble.model.params import load_model
from mjdetumble.util import flags
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.outputs import OutputError, OutputFolder, run_main

INDEX = "captures.json"
PATTERNS = ("capture_*.toml", INDEX)  # what a run writes in --out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=flags.seed, default=0, help="random seed, >= 0 (default 0)")
    ap.add_argument("--n", type=flags.positive_int, default=48,
                    help="number of captures, >= 1, split evenly over --cases, the first ones taking the remainder "
                         "(default 48)")
    ap.add_argument("--out", type=flags.output_dir, required=True, help="output folder (replaced whole)")
    ap.add_argument("--cases", nargs="+", choices=packaged_cases(), default=["case1", "case2"],
                    help="packaged cases to draw from, in order (default: case1 case2)")
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args = ap.parse_args(argv)
    if len(set(args.cases)) != len(args.cases):
        ap.error(f"argument --cases: a case is given more than once: {args.cases}")
    try:
        folder = OutputFolder.checked(args.out, PATTERNS)
    except OutputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    model = load_model()
    refused: list[str] = []

    def accept(case):  # closure + conditioning, beyond the schema that draw_captures always checks
        try:
            initial_state(model, case)
        except CaseError as exc:
            refused.append(str(exc))
            raise

    try:
        captures = draw_captures(args.seed, args.n, cases=args.cases, accept=accept)
    except CaseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with folder.staged() as stage:
        for c in captures:
            write_toml(c, stage.path / f"{c.name}.toml")
        atomic_write_json(stage.path / INDEX, capture_index(captures, seed=args.seed, cases=args.cases))
    extra = sum(c.draws - 1 for c in captures)
    per_case = ", ".join(f"{sum(c.case == n for c in captures)} of {n}" for n in args.cases)
    print(f"wrote {len(captures)} captures to {args.out} ({per_case}; {extra} draws refused and drawn again, "
          f"{len(refused)} of them by initial_state)")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
