"""The robustness job (``scripts/robustness.py``): a Monte Carlo sweep over inertia errors, its files and its table.

Writes into the output folder (atomically): ``robustness.json`` (the ``Sweep``'s records, summary and
bound, plus the plan, tf, the end time and wall times), ``histories.npz`` (per trial t and omega_s,
and the planned omega_s), ``omega_s_<e>pct.png`` per level and ``transverse_fraction.png``.
"""

from __future__ import annotations

import dataclasses
import json as jsonlib
import os
import sys
import time
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import Case, CaseError, case_for, load_case
from mjdetumble.model.params import Model, load_model
from mjdetumble.planning.plan_file import Plan, PlanError
from mjdetumble.planning.problem import resolve_plan
from mjdetumble.studies import robustness as R
from mjdetumble.studies import tracking
from mjdetumble.studies.jobs.options import CaseFlags, RunnerFlags
from mjdetumble.studies.jobs.run_checks import (
    parse_given,
    refuse_given,
)
from mjdetumble.studies.jobs.track import CoastFlags
from mjdetumble.studies.replan.flags import ClosedLoopFlags
from mjdetumble.studies.robustness.report import check_result
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_savez
from mjdetumble.util.flags import read_text
from mjdetumble.util.journal import journal_path
from mjdetumble.util.outputs import OutputFolder, Terminated, interrupted

TRIALS_MAX = 10_000  # [choice] two levels of 10,000 trials at about 15 s each: two days on two cores
_HISTORIES = "histories.npz"
_RESULT = "robustness.json"
_FILES = (_RESULT, _HISTORIES, "omega_s_*pct.png", "transverse_fraction.png")  # what a sweep writes into its folder
_CLOSED_FILES = (_RESULT, "open_vs_closed.png")  # what a closed-loop sweep writes


def default_out(case_name: str) -> Path:
    """The default output folder of a case: out/robustness/<case>."""
    return Path("out") / "robustness" / case_name


@dataclasses.dataclass(frozen=True)
class _Files:
    """The sweep's plan, levels, trials and where it runs and writes."""

    plan: Path | None = opt.option(None, "plan file (default: the plan shipped for the case; needed with --case-file)",
                                   kind="in_file")
    error: tuple = opt.option((0.01, 0.03), "relative inertia error levels, each in [0, 1) (the paper's 1% and 3%)",
                              low=0, high=1, high_open=True, why="a relative error", nargs="+", metavar="E", distinct=True)
    trials: int = opt.option(20, "trials per level", kind="int", low=0, low_open=True, high=TRIALS_MAX,
                             why="two levels of 10,000 trials take about two days on two cores")
    seed: int = opt.option(0, "sweep seed", kind="seed")
    out: Path | None = opt.option(None, "output folder (default out/robustness/<case>)", kind="out_dir")
    json: Path | None = opt.option(None, "result file (default <out>/robustness.json)", kind="out_file")


@dataclasses.dataclass(frozen=True)
class RobustnessJob(ClosedLoopFlags, CoastFlags, RunnerFlags, _Files, CaseFlags):
    """The options of ``scripts/robustness.py`` and ``run``."""

    no_bound: bool = opt.option(False, "skip the first-order worst-case bound (65 rollouts)", kind="bool")
    quiet: bool = opt.option(False, "no progress bar", kind="bool")
    replot: bool = opt.option(False, "only redraw the figures and reprint the summary of the result in --out (or --json); "
                              "runs nothing", kind="bool")


OPTIONS = RobustnessJob  # the job's options, declared once (tests/test_options.py walks every job's)


# what --replot ignores (it only redraws an existing result): refused with it
_RUN_ONLY = ("plan", "error", "trials", "seed", "workers", "scheduler", "coast", "coast_dt", "until", "no_bound", "replan",
             "replan_at", "id_window", "sensor_noise", "resume")
_REPLAN_ONLY = ("replan_at", "id_window", "sensor_noise")  # options of the closed loop: refused without --replan


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/robustness.py``: parse, refuse flags that cannot apply together, run."""
    ap = opt.parser(RobustnessJob, description)
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, _RUN_ONLY, allowed=not args.replot,
                 why="options of a run, given with --replot (it only redraws; runs nothing)")
    refuse_given(ap, given, _REPLAN_ONLY, allowed=args.replan, why="options of the closed loop, given without --replan")
    refuse_given(ap, given, ("no_bound",), allowed=not args.replan, why="--replan computes no bound")
    return run(**vars(args))


def run(**options) -> int:
    """Run the sweep (or, with ``replot``, redraw an existing result) and write its files.

    Args:
        **options: ``RobustnessJob``'s fields (the command line's ``dest`` names; docs/inputs.md), each checked by its
            flag's rule; unknown names are a TypeError. With ``replot`` only the figures and the summary of the result
            in ``out`` (or ``json``) are redrawn; with ``replan`` each plant is identified and re-planned
            (the one sweep, ``robustness.sweep(closed_loop=...)``; default folder out/robustness/<case>_replan, the same
            JSON format with "replan", and open_vs_closed.png; no bound).

    Returns:
        The exit code: 0 done, 2 bad input or a runner that cannot start (nothing written; the inputs and the
        outputs are checked before any work; a journal of other inputs, or of finished trials without ``resume``),
        130 / 143 interrupted by Ctrl-C / SIGTERM (running trials cancelled within ``runner.CANCEL_S``; nothing
        written: the folder is staged whole; the finished trials are kept for ``resume``).
    """
    try:
        o = opt.from_kwargs(RobustnessJob, options)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if o.replot:
        return _replot(o.case, o.case_file, o.out, o.json)
    coast, until, trials, seed = o.coast, o.until, o.trials, o.seed
    try:
        job = _prepare(o)
        out_dir, json_path = _outputs(job.case, o.out, o.json, closed=job.replan is not None)
        journal = R.sweep_journal(journal_path(out_dir.path), job.case, job.plan, model=job.model, errors=job.errors,
                                  trials=trials, seed=seed, options=job.options, closed_loop=_closed_loop(job),
                                  resume=o.resume)
    except (CaseError, PlanError, tracking.TrackingError, R.RobustnessError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t_end = min(job.case.duration + coast, until or np.inf)
    loop = ("" if job.replan is None else f"closed loop, re-plan at {', '.join(f'{t:g}' for t in job.replan.replan_at)} s, "
            f"sensors {o.sensor_noise or 'exact'}; ")
    print(f"robustness of {job.case.name} ({job.plan_path}): {trials} trials at inertia error "
          f"{', '.join(f'{100 * e:g}%' for e in job.errors)}, seed {seed}; {loop}{job.case.duration:g} s maneuver + "
          f"{coast:g} s coast" + (f", stopped at {until:g} s" if until else ""), flush=True)
    if job.runner.note:
        print(f"  {job.runner.note}", flush=True)
    if journal.records:
        print(f"  resuming: {len(journal.records)} of {len(job.errors) * trials} trials finished before "
              f"({journal.path})", flush=True)
    t0 = time.perf_counter()
    bars = _ProgressBars(o.quiet)
    try:
        with job.runner:
            print(f"  running on {job.runner.description}", flush=True)
            sw = R.sweep(job.case, job.plan, model=job.model, errors=job.errors, trials=trials, seed=seed,
                         options=job.options, runner=job.runner, bound=not o.no_bound, progress=bars,
                         closed_loop=_closed_loop(job), journal=journal)
    except R.RobustnessError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Terminated) as exc:
        bars.close()
        return interrupted(exc, journal.kept("finished trials"))
    finally:
        bars.close()
    _write(job, sw, out_dir, json_path, t_end=t_end, t0=t0, journal=journal)
    return 0


def _closed_loop(job: _Job):
    """The closed loop's trials of a ``--replan`` sweep (loaded only then), or None."""
    if job.replan is None:
        return None
    from mjdetumble.studies.replan.trial import ClosedLoopTrials

    return ClosedLoopTrials(job.replan)


def _outputs(case: Case, out, json, *, closed: bool = False) -> tuple[OutputFolder, Path]:
    """The output folder and the result file, checked before any work (``closed``: a closed-loop sweep's).

    Raises:
        InputError: a folder where a file is expected (or the reverse), a parent that cannot be created, or a folder
            holding other files (the sweep replaces it whole).
    """
    folder = OutputFolder.checked(out if out else default_out(case.name + ("_replan" if closed else "")),
                                  _CLOSED_FILES if closed else _FILES, extra=(("--json", json),) if json else ())
    return folder, Path(json) if json else folder.path / _RESULT


@dataclasses.dataclass(frozen=True)
class _Job:
    """The checked inputs of a sweep."""

    case: Case
    plan_path: Path
    model: Model
    plan: Plan
    errors: tuple[float, ...]
    options: tracking.TrackOptions
    setup: tracking.Setup | None  # None in closed loop
    runner: R.Runner
    replan: object = None  # the closed loop's ReplanOptions, or None


def _prepare(o: RobustnessJob) -> _Job:
    """Check every input and build the sweep's pieces (nothing runs, nothing is written).

    Raises:
        CaseError, PlanError, tracking.TrackingError, R.RobustnessError, InputError: naming the bad input (a plan
            whose recorded cost is not its own too).
    """
    errors = R.check_levels(o.error)
    the_case = case_for(o.case, o.case_file)
    model = load_model()
    # the closed loop runs a plan in the family it was made in (replan.trial.plan_family): the case's is not imposed
    the_plan, plan_path = resolve_plan(the_case, model, o.plan, case_file=o.case_file, family=None if o.replan else "case")
    options = tracking.TrackOptions(coast=o.coast, coast_dt=o.coast_dt, stop_time=o.until)
    setup, replan = None, None
    if not o.replan:  # checks the options on the plant; the nominal reference (the histories' planned curve)
        setup = tracking.prepare(the_case, the_plan, model=model, options=options)
    else:  # the closed loop tracks the plan in its own family (as track.py --replan): no case family or torque check
        from mjdetumble.sim.mjcf import TIMESTEP

        options.check(timestep=TIMESTEP, duration=the_case.duration)
        from mjdetumble.studies.jobs.replan import replan_options

        replan = replan_options(replan_at=o.replan_at, id_window=o.id_window, sensor_noise=o.sensor_noise)
        replan.check(duration=the_case.duration)
    runner = R.Runner(workers=o.workers, scheduler=o.scheduler)
    return _Job(the_case, plan_path, model, the_plan, errors, options, setup, runner, replan)


class _ProgressBars:
    """The sweep's progress callback: a tqdm bar per phase (bound rollouts, trials); silent when quiet."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.bars: dict = {}
        self.failed = 0

    def __call__(self, info: dict) -> None:
        if self.quiet:
            return
        if "start" in info:
            from tqdm import tqdm

            self.close()
            desc, unit = ("bound rollouts", "rollout") if info["start"] == "bound" else ("trials", "trial")
            self.bars[info["start"]] = tqdm(total=info["total"], desc=desc, unit=unit)
        elif "sensitivity" in info:
            self.bars["bound"].update(1)
        else:
            self.failed += info["status"] != "ok"
            tr = info["transverse_fraction"]
            last = f"{tr:.2e}" if tr is not None else "FAILED"
            self.bars["trials"].set_postfix_str(f"last {100 * info['error']:g}% #{info['trial']}: {last}"
                                                + (f"; {self.failed} failed" if self.failed else ""))
            self.bars["trials"].update(1)

    def close(self) -> None:
        """Close every bar opened so far."""
        for b in self.bars.values():
            b.close()


def _write(job: _Job, sw: R.Sweep, folder: OutputFolder, json_path: Path, *, t_end: float, t0: float,
           journal=None) -> None:
    """Write the result, the histories and the figures (the folder staged whole); print the table and what was written.

    A closed-loop sweep writes the result and ``open_vs_closed.png`` (its trials keep no histories).
    """
    res = sw.to_json()
    res["plan"] = str(job.plan_path)
    res["tf_s"], res["t_end_s"] = job.case.duration, t_end
    res["wall_total_s"] = time.perf_counter() - t0
    res["load_average"] = list(os.getloadavg())
    out_dir = folder.path
    with folder.staged() as stage:
        if job.replan is None:
            arrays = {"planned_t": job.setup.reference.t, "planned_omega_s": job.setup.reference.omega_s, **sw.arrays()}
            figs = [stage.final(f) for f in R.result_figures(res, arrays, stage.path)]
            atomic_savez(stage.path / _HISTORIES, **arrays)
        else:
            from mjdetumble.studies.replan.figures import open_vs_closed

            figs = [stage.final(open_vs_closed([(res, None)], stage.path / "open_vs_closed.png"))]
        stage.write_json(json_path, res)
        if journal is not None:  # once the files are in place, before the folder's lock is released
            stage.deferred.append(journal.remove)
    (R.print_summary if job.replan is None else _print_closed_summary)(res)
    print(f"wall {res['wall_total_s']:.1f} s on {sw.meta['runner']} (trials {sw.meta['wall_trials_s']:.1f} s); "
          f"load average {', '.join(f'{x:.2f}' for x in res['load_average'])}")
    print("wrote " + ", ".join(str(p) for p in [json_path, *([out_dir / _HISTORIES] if job.replan is None else []), *figs]))


def _print_closed_summary(res: dict) -> None:
    """The per-level table of a closed-loop result."""
    print(f"\n{'level':>6s} {'ok':>7s} {'median':>9s} {'p95':>9s} {'max':>9s}   {'open loop p95 (1st order)':>25s} "
          f"{'id error p95':>12s} {'re-plan max s':>13s}")
    for e in res["errors"]:
        s = res["summary"][f"{e:g}"]
        tr, ol = s["transverse_fraction"], s["open_loop_predicted_transverse_fraction_tf"]
        g = lambda v: f"{v:9.2e}" if v is not None else f"{'-':>9s}"  # noqa: E731
        print(f"{100 * e:5g}% {s['ok']:3d}/{s['trials']:<3d} {g(tr['median'])} {g(tr['p95'])} {g(tr['max'])}   "
              f"{g(ol['p95']):>25s} "
              f"{g(s['id_locked_inertia_error_tf']['p95']):>12s} {g(s['replan_wall_s']['max']):>13s}")


def _replot(case, case_file, out, json) -> int:
    """Redraw the figures and reprint the summary of an existing result (``out``, ``json``)."""
    try:
        out_dir = Path(out) if out else default_out(Path(case_file).stem if case_file else load_case(case).name)
        json_path = Path(json) if json else out_dir / _RESULT
        res = check_result(jsonlib.loads(read_text(json_path, "result file", max_bytes=None)), str(json_path), fmt=R.FORMAT)
        with np.load(out_dir / _HISTORIES) as h:
            arrays = dict(h)
    except (OSError, ValueError, KeyError, CaseError) as exc:
        print(f"error: cannot replot: {exc}", file=sys.stderr)
        return 2
    R.print_summary(res)
    print("wrote " + ", ".join(str(p) for p in R.result_figures(res, arrays, out_dir)))
    return 0
