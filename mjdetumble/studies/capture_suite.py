"""The capture suite (issue 25): seeded random captures planned one by one, and some of the plans tracked in MuJoCo.

Each capture of ``model.captures.draw_captures(seed, n)`` is a trial of the one runner
(``studies.robustness.runner.Runner``: this process, a local process pool, or a Dask cluster): the
auto planner ``planning.capture.plan_capture`` (hold test, then brake and natural starts over the
range ladder) plans it, a plan that reaches the goal within the torque limit is written, and the
record says what happened. Then the first ``track`` plans are tracked in MuJoCo by the paper's
computed-torque law (``studies.jobs.track``, its default coast), and their final transverse fraction
and tracking error are added to their records.

Result files: ``suite.png`` (wall time against the capture's momentum-to-major-axis angle, by outcome) and
``suite.json`` (format ``SUITE_FORMAT``): ``seed``, ``n``, ``cases``, ``options``, the
runner, ``records`` (one per capture: ``name``, ``case``, ``index``, ``holdable``, ``brake_s``,
``success``, ``category``, ``message``, ``cost``, ``wall_s``, ``attempts``, ``range_deg``, ``start``,
``peak_torque_nm``, ``plan`` (file name or null), ``tried`` (every attempt), and, if tracked,
``transverse_fraction`` and ``tracking_error_deg_s``), and ``summary`` (``summarize``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np

from mjdetumble.model.captures import Capture, capture_case, draw_captures, write_toml
from mjdetumble.model.cases import CaseError
from mjdetumble.model.params import load_model
from mjdetumble.planning.capture import FAILURE_CATEGORIES, CaptureOptions, plan_capture
from mjdetumble.planning.plan_file import save_plan
from mjdetumble.studies.figures import pyplot, save_figure

SUITE_FORMAT = "mjdetumble-capture-suite/1"


def plan_trial(spec: tuple) -> dict:
    """One capture (a runner task): plan it, write the plan if there is one, return its record.

    Args:
        spec: (capture, plan folder, seed, CaptureOptions as a dict).
    """
    capture, folder, seed, options = spec
    model = load_model()
    case = capture_case(capture)
    out = plan_capture(model, case, seed=seed, options=CaptureOptions(**options))
    rec = {"name": capture.name, "case": capture.case, "index": capture.index, "holdable": out.hold.holdable,
           "brake_s": out.hold.brake_s, **out.to_json(), "plan": None}
    rec.pop("hold")
    if out.plan is not None:
        name = f"{capture.name}.json"
        save_plan(out.plan, Path(folder) / name)
        rec["plan"] = name
    return rec


def track_trial(spec: tuple) -> dict:
    """Track one suite plan in MuJoCo (a runner task): its metrics (``studies.jobs.track``)."""
    case_file, plan_file, out = spec
    from mjdetumble.studies.jobs import track  # the MuJoCo side, imported in the worker only

    said, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(said), contextlib.redirect_stderr(err):  # the suite prints one line per capture
        code = track.run(case_file=case_file, plan=plan_file, out=out, quiet=True)
    if code != 0:
        raise RuntimeError(f"track.py exited {code} on {plan_file}: {err.getvalue().strip()[-300:]}")
    return json.loads((Path(out) / "metrics.json").read_text())


def _quantile(values: list[float], q: float) -> float | None:
    return float(np.quantile(values, q)) if values else None


def summarize(records: list[dict]) -> dict:
    """The suite's figures: counts, success over the holdable captures, times, categories, tracked results."""
    hold = [r for r in records if r["holdable"]]
    ok = [r for r in records if r["success"]]
    refused = [r for r in records if not r["holdable"]]
    times = [r["wall_s"] for r in records]
    tracked = [r for r in records if r.get("transverse_fraction") is not None]
    out = {
        "captures": len(records), "holdable": len(hold), "planned": len(ok),
        "planned_share_of_holdable": len(ok) / len(hold) if hold else None,
        "categories": {c: sum(r["category"] == c for r in records) for c in FAILURE_CATEGORIES},
        "wall_s": {"median": _quantile(times, 0.5), "p95": _quantile(times, 0.95), "max": max(times, default=None)},
        "refusal_wall_s_max": max((r["wall_s"] for r in refused), default=None),
        "plan_wall_s": {"median": _quantile([r["wall_s"] for r in ok], 0.5), "p95": _quantile([r["wall_s"] for r in ok], 0.95)},
        "range_deg": {f"{g:g}": sum(r["range_deg"] is not None and math.isclose(r["range_deg"], g) for r in ok)
                      for g in sorted({r["range_deg"] for r in ok})},
        "start": {s: sum(r["start"] == s for r in ok) for s in sorted({r["start"] for r in ok})},
        "by_case": {c: {"captures": sum(r["case"] == c for r in records), "holdable": sum(r["case"] == c for r in hold),
                        "planned": sum(r["case"] == c for r in ok)} for c in sorted({r["case"] for r in records})},
        "tracked": len(tracked),
    }
    if tracked:
        tf = [r["transverse_fraction"] for r in tracked]
        te = [r["tracking_error_deg_s"] for r in tracked]
        out["tracked_transverse_fraction"] = {"median": _quantile(tf, 0.5), "max": max(tf)}
        out["tracked_tracking_error_deg_s"] = {"median": _quantile(te, 0.5), "max": max(te)}
    return out


_MARKERS = {"": ("o", "tab:green", "planned"), "singular at capture": ("x", "tab:red", "singular at capture"),
            "torque limit": ("s", "tab:orange", "torque limit"),
            "unreachable within the maximum range": ("^", "tab:purple", "unreachable within the range"),
            "time budget": ("v", "tab:gray", "time budget")}


def figure(records: list[dict], path: Path, *, title: str = "") -> Path:
    """Wall time per capture against its momentum-to-major-axis angle, one marker per outcome; Case 2's hollow."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 4.2))
    for cat, (m, color, label) in _MARKERS.items():
        for case, fill in (("case1", True), ("case2", False)):
            rs = [r for r in records if r["category"] == cat and r["case"] == case]
            if not rs:
                continue
            x = [r["momentum_axis_deg"] if r["momentum_axis_deg"] is not None else np.nan for r in rs]
            kw = dict(color=color) if fill or m == "x" else dict(facecolors="none", edgecolors=color)
            ax.scatter(x, [r["wall_s"] for r in rs], marker=m, label=f"{label} ({case})", **kw)
    ax.set_xlabel("angle between the angular momentum and the major principal axis at capture, deg")
    ax.set_ylabel("wall time, s")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.subplots_adjust(right=0.72)
    ax.set_title(title, fontsize=10)
    return save_figure(fig, path)


@dataclasses.dataclass(frozen=True)
class SuiteRun:
    """What ``run_suite`` made: the records, the summary, and the captures (their case files are in the stage)."""

    records: list[dict]
    summary: dict


def run_suite(stage: Path, *, seed: int, n: int, cases: tuple[str, ...], track: int, runner, options: CaptureOptions,
              accept=None, echo=print, journal=None) -> SuiteRun:
    """Draw, plan and track the suite into the folder ``stage`` (captures/, plans/, track/<name>/).

    ``journal`` (``util.journal.Journal``) keeps each planned capture (its record and plan file) as it finishes and
    gives back those an interrupted run finished: they are not planned again (the tracking phase always runs).

    Raises:
        CaseError: a capture that cannot be drawn (see ``model.captures``).
    """
    captures: list[Capture] = draw_captures(seed, n, cases=cases, accept=accept)
    for sub in ("captures", "plans", "track"):
        (stage / sub).mkdir(parents=True, exist_ok=True)
    for c in captures:
        write_toml(c, stage / "captures" / f"{c.name}.toml")
    specs = [(c, str(stage / "plans"), seed, dataclasses.asdict(options)) for c in captures]
    records: list[dict | None] = [None] * len(specs)
    kept = journal.records if journal is not None else {}
    for i, c in enumerate(captures):
        if c.name in kept:
            records[i] = kept[c.name]["record"]
            if kept[c.name]["plan_text"] is not None:
                (stage / "plans" / records[i]["plan"]).write_text(kept[c.name]["plan_text"])
    todo = [i for i, r in enumerate(records) if r is None]
    if len(todo) < len(specs):
        echo(f"resuming: {len(specs) - len(todo)} of {len(specs)} captures planned before")
    done = len(specs) - len(todo)
    for j, rec, exc in runner.map_unordered(plan_trial, [specs[i] for i in todo]):
        i = todo[j]
        done += 1
        if exc is not None:
            raise CaseError(f"{captures[i].name}: the planner failed: {exc}") from exc
        records[i] = rec
        if journal is not None:
            text = (stage / "plans" / rec["plan"]).read_text() if rec["plan"] else None
            journal.add(rec["name"], {"record": rec, "plan_text": text})
        echo(f"[{done}/{len(specs)}] {rec['name']}: {rec['message']} ({rec['wall_s']:.1f} s)")
    chosen = [r for r in records if r["success"]][:track]
    tspecs = [(str(stage / "captures" / f"{r['name']}.toml"), str(stage / "plans" / r["plan"]), str(stage / "track" / r["name"]))
              for r in chosen]
    for i, m, exc in runner.map_unordered(track_trial, tspecs):
        r = chosen[i]
        if exc is not None:
            r["track_error"] = str(exc)
            echo(f"tracked {r['name']}: failed: {exc}")
            continue
        r["transverse_fraction"], r["tracking_error_deg_s"] = m["transverse_fraction"], m["tracking_error_deg_s"]
        r["max_joint_torque_nm"] = m["max_joint_torque_nm"]
        echo(f"tracked {r['name']}: final transverse fraction {m['transverse_fraction']:.2e}, tracking error "
             f"{m['tracking_error_deg_s']:.2e} deg/s")
    s = summarize(records)
    figure(records, stage / "suite.png", title=f"capture suite, seed {seed}: planned {s['planned']} of {s['holdable']} "
           f"holdable ({s['captures']} captures)")
    return SuiteRun(records, s)
