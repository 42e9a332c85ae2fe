"""Job of scripts/plan_suite.py: the capture suite (``studies.capture_suite``), its result file and its table."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import CaseError, packaged_cases
from mjdetumble.model.params import load_model
from mjdetumble.planning.capture import CaptureOptions
from mjdetumble.studies.capture_suite import SUITE_FORMAT, run_suite
from mjdetumble.studies.jobs.captures import N_MAX
from mjdetumble.studies.jobs.options import RunnerFlags
from mjdetumble.studies.jobs.plan import CaptureFlags
from mjdetumble.studies.jobs.run_checks import InputError
from mjdetumble.studies.robustness.draws import RobustnessError
from mjdetumble.studies.robustness.runner import Runner, environment
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.journal import Journal, journal_path
from mjdetumble.util.outputs import OutputFolder, Terminated, interrupted

RESULT = "suite.json"
_FILES = (RESULT, "suite.png", "captures/", "plans/", "track/")  # what a suite writes into its folder


def default_out(seed: int) -> Path:
    """The default output folder: out/capture_suite/s<seed>."""
    return Path("out") / "capture_suite" / f"s{seed}"




@dataclasses.dataclass(frozen=True)
class PlanSuiteJob(CaptureFlags, RunnerFlags):
    """The options of ``scripts/plan_suite.py`` and ``run``."""

    seed: int = opt.option(0, "the suite's seed (the captures' and the planner's)", kind="seed")
    n: int = opt.option(48, "captures, split evenly over --cases", kind="int", low=0, low_open=True, high=N_MAX,
                        why="a week of planning on two cores")
    cases: tuple = opt.option(("case1", "case2"), "packaged cases to draw from", kind="choice",
                              choices=tuple(packaged_cases()), nargs="+", distinct=True)
    track: int = opt.option(0, "track the first K plans in MuJoCo", kind="int", low=0, high=N_MAX, why="at most --n")
    out: Path | None = opt.option(None, "output folder (default out/capture_suite/s<seed>), replaced whole", kind="out_dir")
    quiet: bool = opt.option(False, "no progress lines", kind="bool")


OPTIONS = PlanSuiteJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/plan_suite.py``: parse and run."""
    return run(**vars(opt.parser(PlanSuiteJob, description).parse_args(argv)))


def run(**options) -> int:
    """Draw, plan (and track) a capture suite; write ``<out>/suite.json`` with captures/, plans/ and track/.

    Args:
        **options: ``PlanSuiteJob``'s fields (docs/inputs.md, "Command-line options"); ``out`` is replaced whole.

    Returns:
        0 when the suite ran (whatever it planned), 2 for options that cannot run (nothing written), 130 / 143 when
        interrupted (nothing written; the planned captures are kept for ``resume``).
    """
    try:
        o = opt.from_kwargs(PlanSuiteJob, options)
        seed, n, track, budget, cases, quiet = o.seed, o.n, o.track, o.budget, o.cases, o.quiet
        if track > n:
            raise InputError(f"--track: at most --n plans can be tracked, got --track {track} with --n {n}")
        if len(set(cases)) != len(cases):
            raise InputError(f"--cases: distinct packaged cases {packaged_cases()}, got {list(cases)}")
        if o.workers and o.scheduler:
            raise InputError("--workers: given with --scheduler (the cluster's workers run the trials)")
        out, workers, scheduler = o.out, o.workers, o.scheduler
        folder = OutputFolder.checked(out if out is not None else default_out(seed), _FILES)
        out = folder.path
        runner = Runner(workers=workers, scheduler=scheduler)
    except (ValueError, RobustnessError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    echo = (lambda _line: None) if quiet else (lambda line: print(line, flush=True))
    model = load_model()
    options = CaptureOptions(budget_s=budget)
    fingerprint = {"format": SUITE_FORMAT, "environment": environment(), "seed": seed, "n": n, "cases": list(cases),
                   "options": dataclasses.asdict(options), "model_digest": model.digest()}
    try:
        journal = Journal(journal_path(out), fingerprint, resume=o.resume)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        with folder.staged() as staged, runner:
            staged.deferred.append(journal.remove)  # once the folder is in place, before its lock is released
            stage = staged.path
            echo(f"capture suite: seed {seed}, {n} captures of {', '.join(cases)}, on {runner.description}"
                 + (f" ({runner.note})" if runner.note else ""))
            res = run_suite(stage, seed=seed, n=n, cases=cases, track=track, runner=runner, options=options,
                            accept=lambda case: initial_state(model, case), echo=echo, journal=journal)
            atomic_write_json(stage / RESULT, {"format": SUITE_FORMAT, "seed": seed, "n": n, "cases": list(cases),
                                               "track": track, "options": options.__dict__, "runner": runner.description,
                                               "summary": res.summary, "records": res.records})
    except (CaseError, RobustnessError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Terminated) as exc:
        return interrupted(exc, journal.kept("planned captures"))
    s = res.summary
    share = s["planned_share_of_holdable"]
    echo(f"planned {s['planned']} of {s['holdable']} holdable captures ({'-' if share is None else f'{100 * share:.0f} %'}); "
         f"{s['captures'] - s['holdable']} not holdable; categories {s['categories']}")
    echo(f"wall per capture: median {s['wall_s']['median']:.1f} s, p95 {s['wall_s']['p95']:.1f} s; -> {out / RESULT}")
    return 0
