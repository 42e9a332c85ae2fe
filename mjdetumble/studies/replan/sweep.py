"""A closed-loop sweep: the robustness study's plants and seeds, each identified and re-planned; the same JSON summary."""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Iterable

import numpy as np

from mjdetumble import __version__
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.plan_file import Plan
from mjdetumble.studies import tracking
from mjdetumble.studies.replan.options import ReplanOptions
from mjdetumble.studies.replan.trial import ReplanSpec, empty_record, plan_family, run_spec
from mjdetumble.studies.robustness.draws import check_levels, level_id
from mjdetumble.studies.robustness.runner import Runner, environment
from mjdetumble.studies.robustness.summary import summarize
from mjdetumble.studies.robustness.sweep import run_trials

FORMAT = "mjdetumble-robustness/1"  # the open-loop sweep's format, with "replan" set: the files compare one to one
_REPLAN_STATS = (
    "open_loop_predicted_transverse_fraction_tf", "replan_wall_s", "max_torque_step_nm", "id_locked_inertia_error_tf",
    "id_axis_angle_deg_tf", "nominal_locked_inertia_error_tf", "nominal_axis_angle_deg_tf", "max_joint_torque_nm",
    "momentum_drift",
)


def _stats(values) -> dict:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if not len(v):
        return {"n": 0, "median": None, "p95": None, "max": None, "min": None}
    return {"n": int(len(v)), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v.max()),
            "min": float(v.min())}


def replan_summary(records: list[dict], errors: Iterable[float]) -> dict:
    """``robustness.summarize`` per level, plus the closed loop's own numbers (same statistics)."""
    errors = list(errors)
    out = summarize(records, errors)
    for e in errors:
        ok = [r for r in records if level_id(r["error"]) == level_id(e) and r["status"] == "ok"]
        s = out[f"{e:g}"]
        for k in _REPLAN_STATS:
            s[k] = _stats([r.get(k) for r in ok])
        s["replans"] = sorted({int(r["replans"]) for r in ok})
    return out


def sweep(
    case: Case, plan: Plan, *, model: Model, errors: Iterable[float], trials: int, seed: int, options: ReplanOptions,
    track: tracking.TrackOptions | None = None, runner: Runner | None = None, progress: Callable[[dict], None] | None = None,
) -> dict:
    """Every closed-loop trial of every level (plant k of level e: the open-loop sweep's, ``trial_seed``).

    Args:
        case: the case.
        plan: its nominal plan.
        model: the nominal model.
        errors: relative inertia error levels.
        trials: trials per level (>= 1).
        seed: the sweep's seed (>= 0).
        options: identification and re-planning (with the sensor noise).
        track: tracking options (default ``TrackOptions()``).
        runner: where the trials run (default: this process).
        progress: called with {"start": "trials", "total": n}, then each finished record.

    Returns:
        The result file's content: the open-loop sweep's keys (format, case, seed, errors, trials,
        options, summary, records, ...) plus "replan" (the options) and "bound": None.
    """
    errors = check_levels(errors)
    track = track or tracking.TrackOptions()
    family = plan_family(model, case, plan)
    specs = [ReplanSpec(case, plan, model, options, track, e, k, seed, family) for e in errors for k in range(trials)]
    env, t0 = environment(), time.perf_counter()
    with runner or Runner(backend="serial", workers=1) as r:
        where = r.description
        records = run_trials(r, specs, progress, run=run_spec, empty=empty_record)
    wall = time.perf_counter() - t0
    return {
        "format": FORMAT, "version": __version__, "case": case.name, "case_digest": case.digest,
        "model_digest": model.digest(), "plan_method": plan.method, "plan_cost": plan.cost, "seed": seed,
        "errors": list(errors), "trials": trials, "options": dataclasses.asdict(track), "runner": where, "wall_s": wall,
        "environment": env, "replan": options.to_json(), "plan_family": family.spec(),
        "summary": replan_summary(records, errors), "bound": None, "records": records,
        "seeding": "plant_seed = SeedSequence(seed, spawn_key=(round(error * 1e6), trial)).generate_state(1, uint64)[0]",
    }
