"""Job of scripts/torque_study.py: the torque-limit sweep of issue 20 (``run(**options) -> exit code``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mjdetumble.model.cases import CaseError, load_case
from mjdetumble.model.params import load_model
from mjdetumble.planning.optimizers import method_options
from mjdetumble.planning.optimizers.defaults import CLI_MAX_ITER
from mjdetumble.studies.jobs.options import TORQUE_MAX
from mjdetumble.studies.jobs.plan import RestartFlags
from mjdetumble.studies.jobs.run_checks import InputError, parse_given, refuse_given
from mjdetumble.studies.torque_study import FAMILIES, LIMITS_NM, markdown, sweep
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_write_text

# --quick: Case 1 only, a small Gauss-Newton budget (Case 1 plans in 5-20 iterations from the local pool)
QUICK = {"cases": ("1",), "max_iter": 30, "wide_restarts": 2, "global_restarts": 0}


@dataclasses.dataclass(frozen=True)
class TorqueStudyJob(RestartFlags):
    """The options of ``scripts/torque_study.py`` and ``run``."""

    cases: tuple = opt.option(("1", "2"), "packaged case names or numbers, or case files", kind="text", nargs="+", distinct=True)
    families: tuple = opt.option(FAMILIES, "trajectory starts: rest (the paper's theta_ddot(0) = 0) and/or natural (zero "
                                 "torque at capture)", kind="choice", choices=FAMILIES, nargs="+", distinct=True)
    limits: tuple = opt.option(tuple(0.0 if v is None else v for v in LIMITS_NM), "joint-torque limits, one for all "
                               "selected joints; 0 = unlimited", unit="N m", low=0, high=TORQUE_MAX,
                               why="the case schema's joint-torque bound", nargs="+", distinct=True)
    seed: int = opt.option(0, "planning seed", kind="seed")
    json: Path = opt.option(Path("out/torque_study.json"), "study file", kind="out_file")
    markdown_out: Path | None = opt.option(None, "Markdown tables (default: the study file with .md)", kind="out_file",
                                           flag="--markdown")
    quick: bool = opt.option(False, "Case 1 only, small Gauss-Newton budget (a test run)", kind="bool")
    quiet: bool = opt.option(False, "no progress lines", kind="bool")


OPTIONS = TorqueStudyJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/torque_study.py``: parse and run (a bad case or output is a usage error)."""
    ap = opt.parser(TorqueStudyJob, description)
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, tuple(QUICK), allowed=not args.quick,
                 why="--quick sets the cases and the planner's budget itself")
    try:
        return run(**vars(args))
    except (CaseError, InputError) as exc:
        ap.error(str(exc))


def run(**options) -> int:
    """Run the sweep (see scripts/torque_study.py), print progress, write the JSON and the Markdown table.

    Args:
        **options: ``TorqueStudyJob``'s fields (docs/inputs.md, "Command-line options"); ``quick``: Case 1 only with a
            small budget (``QUICK``; overrides ``cases``, ``max_iter`` and the pools).

    Returns:
        0 (infeasible limits are results, not errors).

    Raises:
        InputError: a bad option value or an output that cannot be written.
        CaseError: an unknown or invalid case.
    """
    try:
        o = opt.from_kwargs(TorqueStudyJob, options)
    except opt.OptionError as exc:
        raise InputError(str(exc)) from None
    if o.quick:
        o = dataclasses.replace(o, **QUICK)
    if o.restarts == o.wide_restarts == o.global_restarts == 0:
        raise InputError("--restarts, --wide-restarts, --global-restarts: all 0 leaves the planner no start; give at "
                         "least one")
    cases, families, lims, seed, max_iter = o.cases, o.families, o.limits, o.seed, o.max_iter
    restarts, wide_restarts, global_restarts, quiet = o.restarts, o.wide_restarts, o.global_restarts, o.quiet
    out = o.json
    md = o.markdown_out or out.with_suffix(".md")
    if Path(md).resolve() == Path(out).resolve():
        raise InputError(f"--markdown: {md} is the study file (--json) too; the tables would overwrite it")
    loaded = [load_case(c) for c in cases]
    options = method_options("gn", max_iter=max_iter or CLI_MAX_ITER["gn"], restarts=restarts, wide_restarts=wide_restarts,
                             global_restarts=global_restarts, coarse_dt="auto")
    echo = (lambda s: None) if quiet else (lambda s: print(s, flush=True))
    echo(f"torque study: {', '.join(c.name for c in loaded)}; families {', '.join(families)}; limits "
         f"{', '.join('unlimited' if v == 0 else f'{v:g}' for v in lims)} N m; seed {seed} -> {out}")
    doc = sweep(load_model(), loaded, families=tuple(families), limits=tuple(None if v == 0 else v for v in lims),
                seed=seed, options=options, out=out, echo=echo)
    table = markdown(doc)
    atomic_write_text(md, table)
    print(table, end="")
    print(f"-> {out}, {md}")
    return 0
