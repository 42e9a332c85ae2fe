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
from typing import Iterable

import numpy as np

from mjdetumble.model.cases import Case, CaseError, load_case
from mjdetumble.model.params import Model, load_model
from mjdetumble.planning.problem import Plan, PlanError, load_plan, plan_path_for
from mjdetumble.studies import robustness as R
from mjdetumble.studies import tracking
from mjdetumble.studies.jobs.run_checks import check_dir, check_file, check_replaceable, check_value, inside, staged
from mjdetumble.studies.robustness.report import check_result
from mjdetumble.util import flags
from mjdetumble.util.atomic import atomic_savez, atomic_write_json
from mjdetumble.util.outputs import staged_folder

DEFAULT_COAST = tracking.TrackOptions().coast  # s, the tracker's default coast after tf
_HISTORIES = "histories.npz"
_RESULT = "robustness.json"
_FILES = (_RESULT, _HISTORIES, "omega_s_*pct.png", "transverse_fraction.png")  # what a sweep writes into its folder


def default_out(case_name: str) -> Path:
    """The default output folder of a case: out/robustness/<case>."""
    return Path("out") / "robustness" / case_name


def run(
    *,
    case: str = "1",
    case_file: str | Path | None = None,
    plan: str | Path | None = None,
    error: Iterable[float] = (0.01, 0.03),
    trials: int = 20,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | Path | None = None,
    json: str | Path | None = None,
    coast: float = DEFAULT_COAST,
    coast_dt: float | None = tracking.TrackOptions.coast_dt,
    until: float | None = None,
    no_bound: bool = False,
    quiet: bool = False,
    replot: bool = False,
    replan: bool = False,
    replan_at: Iterable[float] = (20.0,),
    id_window: float | None = None,
    sensor_noise: str | None = None,
) -> int:
    """Run the sweep (or, with ``replot``, redraw an existing result) and write its files.

    Args:
        case: packaged case name or number.
        case_file: a case TOML file instead (needs ``plan``).
        plan: plan file (default: the plan shipped for the case).
        error: relative inertia error levels, each in [0, 1).
        trials: trials per level (>= 1).
        seed: sweep seed (>= 0).
        workers: local worker processes (default: the cores; 1 runs in this process).
        scheduler: a Dask scheduler address (``tcp://host:8786``) instead of local workers.
        out: output folder (default out/robustness/<case>).
        json: result file (default <out>/robustness.json).
        coast: seconds simulated after tf, joints locked.
        coast_dt: the plant timestep of the coast, s (``TrackOptions.coast_dt``; 0.0005: the plant's own).
        until: stop every trial at this time, s (a preview).
        no_bound: skip the first-order worst-case bound (65 rollouts).
        quiet: no progress bar.
        replot: only redraw the figures and reprint the summary of the result in ``out`` (or ``json``).
        replan: closed loop (issue 19): each plant identified and re-planned (``jobs.replan.sweep``;
            default folder out/robustness/<case>_replan, the same JSON summary; no bound).
        replan_at: with ``replan``, the re-plan times, s.
        id_window: with ``replan``, seconds of samples each identification fits (None: all since capture).
        sensor_noise: with ``replan``, the sensors: "none" (default), "typical" or a factor on it.

    Returns:
        The exit code: 0 done, 2 bad input or a runner that cannot start (nothing written; the inputs and the
        outputs are checked before any work), 130 interrupted (nothing written: the folder is staged whole).
    """
    if replot:
        return _replot(case, case_file, out, json)
    if replan:
        from mjdetumble.studies.jobs.replan import sweep as replan_sweep

        return replan_sweep(case=case, case_file=case_file, plan=plan, error=error, trials=trials, seed=seed, workers=workers,
                            scheduler=scheduler, out=out, json=json, coast=coast, coast_dt=coast_dt, until=until,
                            replan_at=replan_at,
                            id_window=id_window, sensor_noise=sensor_noise, quiet=quiet)
    try:
        job = _prepare(case, case_file, plan, error, trials, seed, workers, scheduler, coast, coast_dt, until)
        out_dir, json_path = _outputs(job.case, out, json)
    except (CaseError, PlanError, tracking.TrackingError, R.RobustnessError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t_end = min(job.case.duration + coast, until or np.inf)
    print(f"robustness of {job.case.name} ({job.plan_path}): {trials} trials at inertia error "
          f"{', '.join(f'{100 * e:g}%' for e in job.errors)}, seed {seed}; {job.case.duration:g} s maneuver + "
          f"{coast:g} s coast" + (f", stopped at {until:g} s" if until else ""), flush=True)
    t0 = time.perf_counter()
    bars = _ProgressBars(quiet)
    try:
        with job.runner:
            print(f"  running on {job.runner.description}", flush=True)
            sw = R.sweep(job.case, job.plan, model=job.model, errors=job.errors, trials=trials, seed=seed,
                         options=job.options, runner=job.runner, bound=not no_bound, progress=bars)
    except R.RobustnessError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    finally:
        bars.close()
    _write(job, sw, out_dir, json_path, t_end=t_end, t0=t0)
    return 0


def _outputs(case: Case, out, json) -> tuple[Path, Path]:
    """The output folder and the result file, checked before any work.

    Raises:
        InputError: a folder where a file is expected (or the reverse), a parent that cannot be created, or a folder
            holding other files (the sweep replaces it whole).
    """
    out_dir = check_dir("--out", out if out else default_out(case.name))
    json_path = check_file("--json", json if json else out_dir / _RESULT)
    check_replaceable("--out", out_dir, (*_FILES, *([json_path.name] if inside(json_path, out_dir) else [])))
    return out_dir, json_path


@dataclasses.dataclass(frozen=True)
class _Job:
    """The checked inputs of a sweep."""

    case: Case
    plan_path: Path
    model: Model
    plan: Plan
    errors: tuple[float, ...]
    options: tracking.TrackOptions
    setup: tracking.Setup
    runner: R.Runner


def _prepare(case, case_file, plan, error, trials, seed, workers, scheduler, coast, coast_dt, until) -> _Job:
    """Check every input and build the sweep's pieces (nothing runs, nothing is written).

    Raises:
        CaseError, PlanError, tracking.TrackingError, R.RobustnessError, InputError: naming the bad input (a plan
            whose recorded cost is not its own too).
    """
    errors = R.check_levels(error)
    check_value("--trials", trials, flags.positive_int)
    check_value("--seed", seed, flags.seed)
    if workers is not None:
        check_value("--workers", workers, flags.positive_int)
    the_case = load_case(Path(case_file) if case_file else case)
    plan_path = plan_path_for(the_case.name, plan, case_file)
    model = load_model()
    the_plan = load_plan(plan_path, case=the_case, model=model)
    options = tracking.TrackOptions(coast=coast, coast_dt=coast_dt, stop_time=until)
    # checks the options on the plant; the nominal reference
    setup = tracking.prepare(the_case, the_plan, model=model, options=options)
    runner = R.Runner(workers=workers, scheduler=scheduler)
    return _Job(the_case, plan_path, model, the_plan, errors, options, setup, runner)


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


def _write(job: _Job, sw: R.Sweep, out_dir: Path, json_path: Path, *, t_end: float, t0: float) -> None:
    """Write the result, the histories and the figures (the folder staged whole); print the table and what was written."""
    res = sw.to_json()
    res["plan"] = str(job.plan_path)
    res["tf_s"], res["t_end_s"] = job.case.duration, t_end
    res["wall_total_s"] = time.perf_counter() - t0
    res["load_average"] = list(os.getloadavg())
    arrays = {"planned_t": job.setup.reference.t, "planned_omega_s": job.setup.reference.omega_s, **sw.arrays()}
    with staged_folder(out_dir) as stage:
        figs = [out_dir / f.relative_to(stage) for f in R.result_figures(res, arrays, stage)]
        atomic_savez(stage / _HISTORIES, **arrays)
        if inside(json_path, out_dir) is not None:
            atomic_write_json(staged(json_path, out_dir, stage), res)
    if inside(json_path, out_dir) is None:
        atomic_write_json(json_path, res)
    R.print_summary(res)
    print(f"wall {res['wall_total_s']:.1f} s on {sw.meta['runner']} (trials {sw.meta['wall_trials_s']:.1f} s); "
          f"load average {', '.join(f'{x:.2f}' for x in res['load_average'])}")
    print("wrote " + ", ".join(str(p) for p in [json_path, out_dir / _HISTORIES, *figs]))


def _replot(case, case_file, out, json) -> int:
    """Redraw the figures and reprint the summary of an existing result (``out``, ``json``)."""
    try:
        out_dir = Path(out) if out else default_out(Path(case_file).stem if case_file else load_case(case).name)
        json_path = Path(json) if json else out_dir / _RESULT
        res = check_result(jsonlib.loads(json_path.read_text()), str(json_path), fmt=R.FORMAT)
        with np.load(out_dir / _HISTORIES) as h:
            arrays = dict(h)
    except (OSError, ValueError, KeyError, CaseError) as exc:
        print(f"error: cannot replot: {exc}", file=sys.stderr)
        return 2
    R.print_summary(res)
    print("wrote " + ", ".join(str(p) for p in R.result_figures(res, arrays, out_dir)))
    return 0
