"""Job of scripts/captures.py: seeded random captures of the packaged cases, written as case files (issue 25)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.captures import capture_index, draw_captures, write_toml
from mjdetumble.model.cases import CaseError, packaged_cases
from mjdetumble.model.params import load_model
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.outputs import OutputFolder

INDEX = "captures.json"
PATTERNS = ("capture_*.toml", INDEX)  # what a run writes in --out
# [choice] captures of a suite (and of plan_suite.py): at a median of 6-12 s and a p95 of 55 s per plan, 10,000 are a
# week on two cores
N_MAX = 10_000


@dataclasses.dataclass(frozen=True)
class CapturesJob:
    """The options of ``scripts/captures.py`` and ``run``."""

    seed: int = opt.option(0, "random seed", kind="seed")
    n: int = opt.option(48, "number of captures, split evenly over --cases, the first ones taking the remainder",
                        kind="int", low=0, low_open=True, high=N_MAX, why="a week of planning on two cores")
    out: Path | None = opt.option(None, "output folder (required; replaced whole)", kind="out_dir")
    cases: tuple = opt.option(("case1", "case2"), "packaged cases to draw from, in order", kind="choice",
                              choices=tuple(packaged_cases()), nargs="+", distinct=True)


OPTIONS = CapturesJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/captures.py``: parse, refuse a case given twice, run."""
    ap = opt.parser(CapturesJob, description)
    args = ap.parse_args(argv)
    if args.out is None:
        ap.error("the following arguments are required: --out")
    if len(set(args.cases)) != len(args.cases):
        ap.error(f"argument --cases: a case is given more than once: {args.cases}")
    return run(**vars(args))


def run(**options) -> int:
    """Draw the captures and write them (``CapturesJob``'s fields as keywords); the exit code (2: nothing written)."""
    try:
        args = opt.from_kwargs(CapturesJob, options)
        if args.out is None:
            raise ValueError("--out: the folder of the captures is required")
        folder = OutputFolder.checked(args.out, PATTERNS)
    except ValueError as exc:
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


