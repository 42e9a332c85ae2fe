"""A sweep: every trial of every level on a runner, with the bound and the per-level summary; and a benchmark."""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Callable, Iterable

import numpy as np

from mjdetumble import __version__
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.plan_file import Plan
from mjdetumble.studies import tracking
from mjdetumble.studies.robustness.bound import N_PARAMS, Sensitivity, inertia_sensitivity
from mjdetumble.studies.robustness.draws import RobustnessError, check_levels, trial_seed
from mjdetumble.studies.robustness.runner import Runner, environment
from mjdetumble.studies.robustness.summary import comparable, replan_summary, summarize
from mjdetumble.studies.robustness.trial import TrialSpec, empty_record, run_spec
from mjdetumble.util.digest import json_digest
from mjdetumble.util.journal import Journal

FORMAT = "mjdetumble-robustness/1"


@dataclasses.dataclass
class Sweep:
    """A finished sweep: its records (level order, then trial order), the per-level summary and histories."""

    meta: dict
    records: list[dict]
    summary: dict
    sensitivity: Sensitivity | None
    histories: dict[str, dict]

    def to_json(self) -> dict:
        """The result file's content (histories go to ``arrays``)."""
        sens = self.sensitivity.to_json(self.meta["errors"]) if self.sensitivity is not None else None
        return {**self.meta, "summary": self.summary, "bound": sens, "records": self.records}

    def arrays(self) -> dict[str, np.ndarray]:
        """The trials' base-rate histories as named arrays: t_<level>_<trial>, omega_s_<level>_<trial>."""
        out = {}
        for key, h in self.histories.items():
            out[f"t_{key}"], out[f"omega_s_{key}"] = np.asarray(h["t"]), np.asarray(h["omega_s"])
        return out


def history_key(error: float, trial: int) -> str:
    """Name of a trial's history: e<level>_k<trial>, e.g. e0.03_k007."""
    return f"e{error:g}_k{trial:03d}"


def sweep(
    case: Case, plan: Plan, *, model: Model, errors: Iterable[float], trials: int, seed: int,
    options: tracking.TrackOptions | None = None, runner: Runner | None = None, bound: bool = True,
    history: bool = True, progress: Callable[[dict], None] | None = None, closed_loop=None,
    journal: Journal | None = None,
) -> Sweep:
    """Run ``trials`` trials at every error level (and, with ``bound``, the first-order worst-case bound).

    The one sweep, open or closed loop: with ``closed_loop`` (``replan.trial.ClosedLoopTrials``) every plant is
    identified and re-planned, the same plants and seeds, the same file format plus "replan"; no bound and no
    histories then.

    Args:
        case: the case.
        plan: its nominal plan.
        model: the nominal model.
        errors: relative inertia error levels, each in [0, 1).
        trials: trials per level (>= 1).
        seed: the sweep's seed (>= 0); trial k of level e is the same plant whatever ``trials`` or the runner.
        options: tracking options of every trial (default ``TrackOptions()``).
        runner: where the trials run (default: this process).
        bound: also compute ``inertia_sensitivity`` (65 rollouts on the runner) and check the levels against it.
        history: keep every trial's base-rate history.
        progress: called with {"start": "bound" or "trials", "total": n} before each phase, {"sensitivity": i}
            after each bound rollout, and each finished trial record (any order).
        closed_loop: the closed loop's trials (their specs, trial function and result keys), or None (open loop).
        journal: keep each finished trial there and take those it already holds (``sweep_journal``: an interrupted
            sweep resumes); None keeps nothing.

    Returns:
        Sweep (records sorted by level, then trial; failed trials included with their message).

    Raises:
        RobustnessError: bad levels, trials or seed; a runner that cannot start.
    """
    errors = check_levels(errors)
    options = options or tracking.TrackOptions()
    _check_counts(trials, seed)
    options.validate()
    run, empty, extra = run_spec, empty_record, {}
    if closed_loop is not None:
        specs = closed_loop.specs(case, plan, model=model, track=options, errors=errors, trials=trials, seed=seed)
        run, empty, bound = closed_loop.run, closed_loop.empty, False
        extra = closed_loop.meta(case, plan, model=model)
    else:
        specs = [TrialSpec(case, plan, model, options, e, k, seed, history) for e in errors for k in range(trials)]
    env = environment()  # before anything runs: the code the trials import
    resumed = len(journal.records) if journal is not None else 0
    t0 = time.perf_counter()
    sens = None
    with runner or Runner(backend="serial", workers=1) as r:
        where = r.description
        if bound:
            sens = _bound_on(r, case, plan, model, options.reference_dt, progress)
        t_trials = time.perf_counter()
        records = run_trials(r, specs, progress, run=run, empty=empty, journal=journal)
        t_end = time.perf_counter()
    wall = t_end - t0
    histories = _pop_histories(records)
    bounds = {f"{e:g}": sens.bound(e) for e in errors} if sens is not None else None
    meta = {
        "format": FORMAT, "version": __version__, "case": case.name, "case_digest": case.digest,
        "model_digest": model.digest(), "plan_method": plan.method, "plan_cost": plan.cost, "seed": seed,
        "errors": list(errors), "trials": trials, "options": dataclasses.asdict(options), "runner": where,
        "wall_s": wall, "wall_trials_s": t_end - t_trials,
        "environment": env, "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(time.time() - wall)),
        "seeding": "plant_seed = SeedSequence(seed, spawn_key=(round(error * 1e6), trial)).generate_state(1, uint64)[0]",
        "resumed_trials": resumed,
        **extra,
    }
    summary = replan_summary(records, errors) if closed_loop is not None else summarize(records, errors, bounds)
    return Sweep(meta=meta, records=records, summary=summary, sensitivity=sens, histories=histories)


def sweep_journal(path, case: Case, plan: Plan, *, model: Model, errors: Iterable[float], trials: int, seed: int,
                  options: tracking.TrackOptions | None = None, history: bool = True, closed_loop=None,
                  resume: bool = False) -> Journal:
    """The journal of a sweep with these inputs at ``path`` (``util.journal``): what its records depend on.

    Raises:
        JournalError: a resume of a sweep with other inputs, or a run without ``resume`` over finished trials.
    """
    options = options or tracking.TrackOptions()
    fingerprint = {
        "format": FORMAT, "environment": environment(), "case_digest": case.digest, "model_digest": model.digest(),
        "plan": json_digest(plan.to_json()),  # every field: the start phase follows torque_transient_s, ...
        "errors": [float(e) for e in check_levels(errors)], "trials": trials, "seed": seed,
        "options": dataclasses.asdict(options), "history": bool(history) and closed_loop is None,
        "closed_loop": closed_loop.options.to_json() if closed_loop is not None else None,
    }
    return Journal(path, fingerprint, resume=resume)


def _check_counts(trials: int, seed: int) -> None:
    """Refuse a trial count below 1 and a negative seed (RobustnessError)."""
    if not isinstance(trials, int) or trials < 1:
        raise RobustnessError(f"trials must be a positive integer, got {trials!r}")
    if not isinstance(seed, int) or seed < 0:
        raise RobustnessError(f"seed must be a non-negative integer, got {seed!r}")


def _bound_on(
    runner: Runner, case: Case, plan: Plan, model: Model, dt: float, progress: Callable[[dict], None] | None
) -> Sensitivity:
    """The sweep's bound phase: ``inertia_sensitivity`` on the runner, reporting each rollout."""
    if progress:
        progress({"start": "bound", "total": N_PARAMS + 1})
    count = iter(range(1, N_PARAMS + 2))
    return inertia_sensitivity(case, plan, model=model, runner=runner, dt=dt,
                               progress=(lambda: progress({"sensitivity": next(count)})) if progress else None)


def run_trials(
    runner: Runner, specs: list, progress: Callable[[dict], None] | None, *, run: Callable = run_spec,
    empty: Callable = empty_record, journal: Journal | None = None,
) -> list[dict]:
    """A sweep's trial phase: every spec on the runner, records in spec order (a lost worker still gives one).

    Args:
        runner: where the trials run.
        specs: picklable trial specs with ``error``, ``trial`` and ``seed``.
        progress: called with {"start": "trials", "total": n}, then each finished record.
        run: the trial function (module level, so a worker can unpickle it): the open-loop one by default.
        empty: ``empty(error, trial, seed, plant_seed)``, the record of a trial whose worker failed.
        journal: where finished records are kept as they come (a lost worker's is not: a resume reruns it); the
            records it already holds are taken, not rerun.
    """
    keys = [history_key(s.error, s.trial) for s in specs]
    kept = journal.records if journal is not None else {}
    records: list[dict | None] = [kept.get(k) for k in keys]
    todo = [i for i, r in enumerate(records) if r is None]
    if progress:
        progress({"start": "trials", "total": len(todo)})
    for j, rec, exc in runner.map_unordered(run, [specs[i] for i in todo]):
        i = todo[j]
        if exc is not None:  # the worker itself failed (crash, lost worker): still a record
            s = specs[i]
            rec = empty(s.error, s.trial, s.seed, trial_seed(s.seed, s.error, s.trial))
            rec["message"] = f"worker failed: {type(exc).__name__}: {exc}"
        elif journal is not None:
            journal.add(keys[i], rec)
        records[i] = rec
        if progress:
            progress(rec)
    return records


def _pop_histories(records: list[dict]) -> dict[str, dict]:
    """Take the base-rate histories out of the records: {history_key: history}."""
    histories = {}
    for rec in records:
        h = rec.pop("history", None)
        if h is not None:
            histories[history_key(rec["error"], rec["trial"])] = h
    return histories


def _timed_spec(spec: TrialSpec) -> tuple[dict, float]:
    """``run_spec`` and the CPU seconds it used in its worker."""
    c0 = time.process_time()
    rec = run_spec(spec)
    return rec, time.process_time() - c0


def benchmark(
    case: Case, plan: Plan, *, model: Model, workers: Iterable[int] = (1, 2), trials: int = 4, stop_time: float = 6.0,
    error: float = 0.03, seed: int = 0,
) -> dict:
    """Trials per second on local process pools of each size, same trials, same run (pool start-up excluded).

    Args:
        case: the case.
        plan: its plan.
        model: the nominal model.
        workers: pool sizes to time.
        trials: trials per pool size.
        stop_time: each trial's simulated time, s (short trials: the first seconds of the maneuver).
        error: the trials' inertia error.
        seed: the sweep seed.

    Returns:
        {"<w>_workers": {"wall_s", "trials_per_s", "cpu_s" (the trials' CPU time in the workers), "cores_used"
        (cpu_s / wall_s: below w when other jobs hold the cores), "identical_to_first"}, "scaling": rate(max w) /
        rate(min w), "load_average", ...}.
    """
    options = tracking.TrackOptions(stop_time=stop_time)
    specs = [TrialSpec(case, plan, model, options, error, k, seed, False) for k in range(trials)]
    out, rates, ref = {}, {}, None
    for w in workers:
        with Runner(workers=w, backend="processes") as r:
            if r.workers != w:  # capped at the cores: that pool size cannot run here
                out[f"{w}_workers"] = {"skipped": r.note}
                continue
            r.warm_up()
            t0 = time.perf_counter()
            recs, cpu = [None] * trials, 0.0
            for i, value, exc in r.map_unordered(_timed_spec, specs):
                if exc is not None:
                    raise exc
                recs[i], c = value
                cpu += c
            wall = time.perf_counter() - t0
        rates[w] = trials / wall
        out[f"{w}_workers"] = {"wall_s": wall, "trials_per_s": rates[w], "cpu_s": cpu, "cores_used": cpu / wall}
        ref = ref or comparable(recs)
        out[f"{w}_workers"]["identical_to_first"] = comparable(recs) == ref
    lo, hi = min(rates), max(rates)
    out["scaling"] = rates[hi] / rates[lo]
    out["trials"], out["stop_time_s"] = trials, stop_time
    out["load_average"] = list(os.getloadavg())
    return out
