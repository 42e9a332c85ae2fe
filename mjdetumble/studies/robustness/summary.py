"""Per-level statistics of a sweep's trial records, and the records in a runner-independent form."""

from __future__ import annotations

import json
from typing import Iterable

import numpy as np

from mjdetumble.studies.robustness.draws import level_id

_STAT_KEYS = (
    "transverse_fraction", "transverse_fraction_tf", "transverse_envelope", "predicted_transverse_fraction_tf",
    "tracking_error_deg_s", "joint_tracking_error_rad", "final_spin_deg_s",
)


def _stats(values: list[float]) -> dict:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if not len(v):
        return {"n": 0, "median": None, "p95": None, "max": None, "min": None, "mean": None}
    return {"n": int(len(v)), "median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v.max()),
            "min": float(v.min()), "mean": float(v.mean())}


def summarize(records: list[dict], errors: Iterable[float], bounds: dict | None = None) -> dict:
    """Per level: trial counts and median / 95th percentile (linear interpolation) / max of the trial numbers.

    Args:
        records: trial records (any order, any levels).
        errors: the levels to summarize.
        bounds: optional {level key: Sensitivity.bound(level)}; adds whether every ok trial lies below them
            (``within_bound``; None when the trials stop before tf).

    Returns:
        {level key (``f"{e:g}"``): {trials, ok, failed, failures: [(trial, message)], <stat key>: stats, ...}}.
    """
    out = {}
    for e in errors:
        key = f"{e:g}"
        rs = [r for r in records if level_id(r["error"]) == level_id(e)]
        ok = [r for r in rs if r["status"] == "ok"]
        s = {"trials": len(rs), "ok": len(ok), "failed": len(rs) - len(ok),
             "failures": [[r["trial"], r["message"]] for r in rs if r["status"] != "ok"]}
        for k in _STAT_KEYS:
            s[k] = _stats([r[k] for r in ok])
        gap = [abs(r["transverse_fraction_tf"] - r["predicted_transverse_fraction_tf"]) for r in ok
               if r["predicted_transverse_fraction_tf"] is not None]
        s["prediction_gap_tf"] = _stats(gap)
        if bounds and key in bounds:
            b = bounds[key]
            s["bound"] = b
            # the bound is about tf and the coast: trials stopped before tf are not compared
            reached = s["transverse_fraction_tf"]["n"] == len(ok) > 0
            s["within_bound"] = {
                "transverse_fraction": bool(s["transverse_fraction"]["max"] <= b["coast"]),
                "transverse_envelope": bool(s["transverse_envelope"]["max"] <= b["coast"]),
                "transverse_fraction_tf": bool(s["transverse_fraction_tf"]["max"] <= b["tf"]),
            } if reached else None
        out[key] = s
    return out


_REPLAN_STATS = (
    "open_loop_predicted_transverse_fraction_tf", "replan_wall_s", "max_torque_step_nm", "id_locked_inertia_error_tf",
    "id_axis_angle_deg_tf", "nominal_locked_inertia_error_tf", "nominal_axis_angle_deg_tf", "max_joint_torque_nm",
    "momentum_drift",
)


def replan_summary(records: list[dict], errors: Iterable[float]) -> dict:
    """``summarize`` per level, plus the closed loop's own numbers (same statistics) and the re-plan counts."""
    errors = list(errors)
    out = summarize(records, errors)
    for e in errors:
        ok = [r for r in records if level_id(r["error"]) == level_id(e) and r["status"] == "ok"]
        s = out[f"{e:g}"]
        for k in _REPLAN_STATS:
            s[k] = _stats([r.get(k) for r in ok])
        s["replans"] = sorted({int(r["replans"]) for r in ok})
    return out


def comparable(records: list[dict]) -> str:
    """Records without their wall times as canonical JSON text (what must be identical between runners; nan == nan)."""
    rows = [{k: v for k, v in r.items() if k not in ("wall_s", "history")} for r in records]
    return json.dumps(rows, sort_keys=True, allow_nan=True)
