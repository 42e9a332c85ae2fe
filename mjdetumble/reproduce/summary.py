"""The summary of a run (every number, extracted from the steps' result files) and its comparison with another.

The summary (``<docs>/reproduction_<mode>.json``) is extracted from the steps' result files only.
The paper's printed numbers come from the packaged case files' ``[reference]``, ``[pso]`` and
``[tracker]`` tables (never from outside the repository). :func:`compare` checks a fresh summary
against a committed one within :data:`~mjdetumble.reproduce.config.TOLERANCES` (same library versions) or
the physical tolerances of ``tolerances.toml`` (other versions).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import functools
import json
import math
import os
import platform
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import load_case, packaged_cases
from mjdetumble.reproduce.cache import code_digest, versions
from mjdetumble.reproduce.config import FORMAT, PAPER_INERTIA_ERRORS, SECTION_CLASS, TOLERANCES
from mjdetumble.reproduce.runner import StepRecord
from mjdetumble.reproduce.steps import Step
from mjdetumble.reproduce.text import data

TRACK_KEYS = ("tracking_error_deg_s", "tracking_error_time_s", "tracking_error_after_2s_deg_s", "joint_tracking_error_rad",
              "final_omega_s_deg_s", "planned_omega_s_deg_s", "transverse_fraction", "transverse_fraction_tf",
              "max_joint_torque_nm", "max_hold_torque_nm", "weld_residual_m", "weld_residual_rad", "momentum_drift",
              "max_joint_rate_locked_rad_s", "sim_time_s", "tf_s", "kp", "kd", "planned_cost", "wall_s")
CROSSVAL_KEYS = ("mass_matrix_rel_err", "energy_momentum_rel_err", "joint_angle_err_rad", "base_attitude_err_rad",
                 "momentum_drift_analytic", "momentum_drift_mujoco")


def load(path: Path) -> dict:
    """A JSON file."""
    return json.loads(Path(path).read_text())


def paper() -> dict:
    """The paper's printed numbers the report compares with, from the packaged cases and the run's settings."""
    out = {"inertia_errors": list(PAPER_INERTIA_ERRORS), "cases": {}}
    for name in packaged_cases():
        c = load_case(name)
        out["cases"][name] = {"reference": c.reference, "pso": c.pso, "tracker": c.tracker, "duration_s": c.duration,
                              "range_deg": math.degrees(c.range_rad), "selected": c.selected_names}
    return out


def _plan_summary(doc: dict, goal: float) -> dict:
    return {"method": doc["method"], "seed": doc["seed"], "cost": doc["cost"], "goal": goal, "goal_reached": doc["cost"] < goal,
            "omega_s_deg_s": doc["omega_s_deg_s"], "iterations": doc["iterations"], "rollouts": doc["rollouts"],
            "status": doc["status"], "wall_s": doc["wall_s"]}


def _track_summary(folder: Path, case_name: str) -> dict:
    m = load(folder / "metrics.json")
    out = {k: m.get(k) for k in TRACK_KEYS}
    case = load_case(case_name)
    with np.load(folder / "history.npz") as h:
        t, theta = h["t"], h["theta"]
    man = theta[t <= case.duration + 1e-9]
    d = np.abs(man - man[0])
    out["selected_excursion_deg"] = float(np.degrees(d[:, case.selected].max()))
    out["range_deg"] = math.degrees(case.range_rad)
    out["remaining_excursion_rad"] = float(d[:, case.remaining].max())
    return out


def _stats(s: dict) -> dict:
    return {k: s[k] for k in ("n", "median", "max", "min")}


def _robustness_summary(doc: dict) -> dict:
    out = {"trials": doc["trials"], "seed": doc["seed"], "t_end_s": doc["t_end_s"], "levels": {}, "wall_s": doc["wall_total_s"]}
    for e in doc["errors"]:
        s = doc["summary"][f"{e:g}"]
        lv = {"ok": s["ok"], "failed": s["failed"]}
        for k in ("transverse_fraction", "transverse_fraction_tf", "final_spin_deg_s", "tracking_error_deg_s",
                  "joint_tracking_error_rad"):
            lv[k] = _stats(s[k])
        if s.get("bound"):
            lv["bound_coast"] = s["bound"]["coast"]
            lv["within_bound"] = bool(s["within_bound"]["transverse_fraction"])
        out["levels"][f"{e:g}"] = lv
    if doc.get("bound"):
        out["nominal_transverse_tf"] = doc["bound"]["nominal_transverse_tf"]
    return out


def _replan_summary(doc: dict) -> dict:
    """The closed loop's numbers per level.

    Final transverse fraction (MuJoCo), the open loop's first-order prediction on the same plants, the
    identification's locked-inertia error at tf, the re-plan counts and their wall time.
    """
    out = {"trials": doc["trials"], "seed": doc["seed"], "t_end_s": doc["t_end_s"], "replan_at_s": doc["replan"]["replan_at"],
           "levels": {}, "wall_s": doc["wall_s"]}
    for e in doc["errors"]:
        s = doc["summary"][f"{e:g}"]
        lv = {"ok": s["ok"], "failed": s["failed"]}
        for k in ("transverse_fraction", "open_loop_predicted_transverse_fraction_tf", "id_locked_inertia_error_tf",
                  "nominal_locked_inertia_error_tf"):
            lv[k] = {q: s[k][q] for q in ("n", "median", "p95", "max")}
        lv["replans"] = list(s["replans"])  # the distinct re-plan counts of the level's trials
        lv["replan_wall_s"] = s["replan_wall_s"]["max"]
        out["levels"][f"{e:g}"] = lv
    return out


def _fuel_summary(doc: dict, case_name: str) -> dict:
    c = doc["cases"][case_name]
    routes = c["routes"]
    return {"maneuver": doc["maneuver"], "H_nms": c["H_nms"], "lower_bound_kg": c["lower_bound_kg"],
            "propellant_kg": c["propellant_kg"], "saving_percent": c["saving_percent"],
            "ratio_to_lower_bound": c["ratio_to_lower_bound"],
            "stop_after_capture_s": {r: v["time_to_stop_from_capture_s"] for r, v in routes.items()},
            "stopped": {r: bool(v["stopped"]) for r, v in routes.items()}, "wall_s": doc["wall_s"]}


def _crossval_summary(doc: dict) -> dict:
    out = {k: doc[k] for k in CROSSVAL_KEYS}
    out.update(bounds={k: doc["bounds"][k] for k in CROSSVAL_KEYS}, all_passed=bool(doc["all_passed"]),
               closure_sigma_min=doc["closure_sigma_min"], seconds=doc["torque_run"]["seconds"],
               open_loop_seconds=(doc["open_loop"] or {}).get("seconds", 0.0), wall_s=doc["wall_s"])
    return out


def _section(res: dict, step: Step, work: Path) -> None:
    """Add one finished step's numbers to the results ``res``, under its section."""
    f = step.result_file(work / step.name)
    name = step.name
    if name == "initial":
        res["initial"] = load(f)
    elif name.startswith("plan_"):
        goal = float(load_case(name.split("_")[1]).pso["goal"])
        res.setdefault("plan", {})[name[5:]] = _plan_summary(load(f), goal)
    elif name.startswith("track_"):
        res.setdefault("track", {})[name[6:]] = _track_summary(work / name, name[6:])
    elif name.startswith("replan_"):
        res.setdefault("replan", {})[name[7:]] = _replan_summary(load(f))
    elif name.startswith("robustness_"):
        res.setdefault("robustness", {})[name[11:]] = _robustness_summary(load(f))
    elif name.startswith("fuel_"):
        res.setdefault("fuel", {})[name[5:]] = _fuel_summary(load(f), name[5:])
    elif name == "crossval":
        res["crossval"] = _crossval_summary(load(f))


def summarize(mode: str, step_list: list[Step], records: dict[str, StepRecord], work: str | Path, *,
              code: str | None = None) -> dict:
    """Extract the numbers of a run from its steps' result files.

    Args:
        mode: ``quick`` or ``full``.
        step_list: the run's steps.
        records: :func:`~mjdetumble.reproduce.runner.run_steps`' records.
        work: the work folder.
        code: the code digest to record (default: :func:`~mjdetumble.reproduce.cache.code_digest` now; pass the
            one taken when the run started).

    Returns:
        The summary: ``results`` (by section: initial, plan, track, robustness, replan, fuel, crossval; compared by
        :func:`compare`), ``steps`` (status, command, wall time), ``paper`` (the printed values) and the
        run's metadata.
    """
    work = Path(work).resolve()
    res: dict = {}
    for s in step_list:
        if records[s.name].ok:
            _section(res, s, work)
    titles = {s.name: s.title for s in step_list}
    return {
        "format": FORMAT, "mode": mode, "code_digest": code or code_digest()[:16], "environment": versions(),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "steps": {n: {"title": titles[n], "status": r.status, "command": r.command, "wall_s": r.wall_s, "reason": r.reason,
                      "finished": r.finished} for n, r in records.items()},
        "paper": paper(), "results": res,
    }


def leaves(obj, prefix=()):
    """(path, value) of every scalar in nested dicts and lists; a path is a tuple of keys and indices as strings."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from leaves(v, (*prefix, str(k)))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            yield from leaves(v, (*prefix, str(i)))
    else:
        yield prefix, obj


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """One row of ``tolerances.toml``: the numbers its patterns match, how they are compared, and why."""

    match: tuple[str, ...]
    meaning: str
    rel: float = 0.0
    abs: float = 0.0
    compare: bool = True

    def matches(self, name: str) -> bool:
        """Whether the dotted path ``name`` is one of this row's numbers."""
        return any(fnmatch.fnmatchcase(name, p) for p in self.match)


@functools.cache
def cross_version_tolerances() -> tuple[Tolerance, ...]:
    """The rows of ``tolerances.toml`` (first match wins): how numbers compare under other library versions."""
    return tuple(Tolerance(match=tuple(r["match"]), meaning=r["meaning"], rel=float(r.get("rel", 0.0)),
                           abs=float(r.get("abs", 0.0)), compare=bool(r.get("compare", True)))
                 for r in data("tolerances.toml")["row"])


def tolerance_for(name: str) -> Tolerance | None:
    """The cross-version row of the dotted path ``name`` (None: no row matches)."""
    return next((t for t in cross_version_tolerances() if t.matches(name)), None)


def same_environment(committed: dict, fresh: dict) -> bool:
    """Whether two summaries were made with the same library versions (their ``environment`` blocks)."""
    return committed.get("environment") == fresh.get("environment")


def _is_float(v) -> bool:
    return isinstance(v, float)


def _mismatch(name: str, section: str, v, w, *, across: bool) -> str | None:
    """Why the fresh value ``w`` does not reproduce the committed ``v`` (None: it does)."""
    row = tolerance_for(name) if across else None
    if row is not None and not row.compare:
        return None
    if _is_float(v) and isinstance(w, (int, float)) and not isinstance(w, bool):
        if across:
            if row is None:
                return f"{name}: no cross-version tolerance (add a row to mjdetumble/reproduce/tolerances.toml)"
            rel, ab = row.rel, row.abs
        else:
            rel, ab = TOLERANCES[SECTION_CLASS.get(section, "simulation")]
        if not (math.isclose(v, w, rel_tol=rel, abs_tol=ab) or (math.isnan(v) and math.isnan(w))):
            return f"{name}: committed {v!r}, fresh {w!r} (tolerance rel {rel:g}, abs {ab:g})"
        return None
    return f"{name}: committed {v!r}, fresh {w!r}" if v != w else None


def compare(committed: dict, fresh: dict, *, across: bool | None = None) -> list[str]:
    """Every number of ``committed["results"]`` that ``fresh`` does not reproduce within the tolerances.

    Two summaries of the same library versions (``environment``) compare at
    :data:`~mjdetumble.reproduce.config.TOLERANCES` (roundoff only); summaries of other versions compare
    each float at its row of ``tolerances.toml`` (:func:`tolerance_for`), which states its physical meaning.
    Wall times (keys ending in ``wall_s``) are not compared. Strings, booleans and integers must be equal
    (across versions, unless their row says ``compare = false``).

    Args:
        committed: a summary (e.g. ``docs/reproduction_quick.json``).
        fresh: a summary of a new run of the same mode.
        across: compare at the cross-version table (default: when the environments differ).

    Returns:
        One line per mismatch (empty: reproduced).
    """
    across = not same_environment(committed, fresh) if across is None else across
    bad = []
    fresh_leaves = dict(leaves(fresh.get("results", {})))
    committed_leaves = dict(leaves(committed.get("results", {})))
    for path, v in committed_leaves.items():
        if path[-1].endswith("wall_s"):
            continue
        name = ".".join(path)
        if path not in fresh_leaves:
            bad.append(f"{name}: missing from the fresh run")
        elif (why := _mismatch(name, path[0], v, fresh_leaves[path], across=across)) is not None:
            bad.append(why)
    for path in fresh_leaves:
        if path not in committed_leaves and not path[-1].endswith("wall_s"):
            bad.append(f"{'.'.join(path)}: new in the fresh run")
    return bad
