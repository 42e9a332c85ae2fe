"""Job of scripts/plan_seeds.py: a seed study of one case (``run(**options) -> exit code``)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from mjdetumble.model.cases import CaseError, case_for
from mjdetumble.model.params import load_model
from mjdetumble.planning.optimizers import METHODS
from mjdetumble.planning.optimizers.defaults import CLI_MAX_ITER
from mjdetumble.studies.jobs.options import CaseFlags
from mjdetumble.studies.jobs.plan import ITER_MAX
from mjdetumble.studies.jobs.run_checks import InputError, check_file, parse_given, refuse_given
from mjdetumble.studies.seed_study import seed_study
from mjdetumble.util import options as opt


@dataclasses.dataclass(frozen=True)
class PlanSeedsJob(CaseFlags):
    """The options of ``scripts/plan_seeds.py`` and ``run``."""

    seeds: tuple = opt.option((0, 1, 2, 3), "seeds", kind="seed", nargs="+", distinct=True)
    methods: tuple = opt.option(("gn", "pso"), "planners", kind="choice", choices=tuple(sorted(METHODS)), nargs="+",
                                distinct=True)
    pso_max_iter: int = opt.option(CLI_MAX_ITER["pso"], "PSO iteration budget per seed", kind="int", low=0, low_open=True,
                                   high=ITER_MAX, why="[choice] the paper's budget is 200")
    json: Path | None = opt.option(None, "study file (default out/seeds_<case>.json)", kind="out_file")


OPTIONS = PlanSeedsJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/plan_seeds.py``: parse, refuse flags that cannot apply together, run."""
    ap = opt.parser(PlanSeedsJob, description)
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, ("pso_max_iter",), allowed="pso" in args.methods, why="PSO's budget, given without pso in "
                 "--methods")
    return run(**vars(args))


def run(**options) -> int:
    """Plan a case with each method over the seeds, print one line per run and a summary per method.

    Args:
        **options: ``PlanSeedsJob``'s fields (docs/inputs.md, "Command-line options"); the study file is rewritten
            atomically after every run.

    Returns:
        0; 2 (``error: ...`` on stderr, nothing run or written) for options that cannot run: a
        seed outside [0, 2^64), a repeated seed or method, an unknown method, a budget below 1, an
        unwritable study file, an unknown or invalid case.
    """
    try:
        o = opt.from_kwargs(PlanSeedsJob, options)
        c, out, chosen, seeds = _check(o.case, o.case_file, o.seeds, o.methods, o.pso_max_iter, o.json)
    except (CaseError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"seed study of {c.name}: methods {', '.join(chosen)}, seeds {seeds} -> {out}", flush=True)
    doc = seed_study(load_model(), c, methods=chosen, seeds=seeds, out=out, echo=lambda s: print(s, flush=True))
    for m, s in doc["summary"].items():
        print(
            f"{m:3s}: goal reached in {s['reached']} of {s['runs']} seeds; best J {s['best_cost']:.2e}, median J "
            f"{s['median_cost']:.2e}; median {s['median_wall_s']:.1f} s, {s['median_rollouts']:.0f} rollouts"
        )
    return 0


def _check(case, case_file, seeds, methods, pso_max_iter, json):
    """(case, study file, method -> options, seeds), checked by the script's flag rules before any work.

    Raises:
        CaseError, InputError: naming the option.
    """
    seeds, methods = list(seeds), list(methods)
    for option, values in (("--seeds", seeds), ("--methods", methods)):
        if not values or len(set(values)) != len(values):
            raise InputError(f"{option}: give at least one, each once, got {values}")
    c = case_for(case, case_file)
    out = json or check_file("--json", Path("out") / f"seeds_{c.name}.json")
    budgets = {"pso": {"max_iter": pso_max_iter}}  # method -> its options in the study
    return c, out, {m: budgets.get(m, {}) for m in methods}, seeds
