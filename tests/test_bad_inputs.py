"""Every script on a table of bad inputs (issue 27 item 4): one line, exit 2, nothing written.

Each row is one bad input to one script: an unreadable file (UTF-16, Latin-1, binary, a folder, /dev/null,
/proc/self/mem, no permission), a file of the wrong kind (a plan as a case, a case as a plan or model, a
model as a case, a JSON of another format, truncated JSON or TOML, an empty file), a plan file with a
tampered field, a bad model, a bad address, a bad number (nan, inf, -1, 1e300, '', 'abc', 0 where > 0 is
needed), a flag that is silently ignored or not cross-checked, or an input whose result would be
nonsense. Each row runs the script's ``main(argv)`` in this process, in a fresh folder holding the bad
inputs (``make_inputs``), and asserts:

- the exit code (``BAD_INPUT``, 2, unless the row says otherwise; argparse's ``SystemExit`` counts);
- stderr holds one message line (argparse's usage lines may come before it, nothing else: no traceback,
  no second line) and that line matches the row's pattern (it names the flag or the file), and not the
  row's ``unwanted`` pattern (a misleading message such as "does not exist" for a file that exists);
- nothing was written, changed or removed in the folder.

The campaign that measured the rows against the code before issue 27 (a subprocess per row, the same
table) and its results are in docs/bad_inputs.md.

A row gets ``ROW_BUDGET_S`` seconds: a bad input is refused before any work, so a row still running then
was accepted; it is stopped there (SIGALRM) and fails as "still running". Rows whose refusal cannot be fast
(a network connect timeout) are marked slow and get ``SLOW_BUDGET_S``. The permission rows skip when the
tests run as root (root reads a chmod 000 file).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import json
import os
import re
import shlex
import signal
import sys
import traceback
from importlib import resources
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BAD_INPUT = 2

# --------------------------------------------------------------------------------------------------------------------
# The bad input files, built fresh in each row's folder


def _package_text(rel: str) -> str:
    return resources.files("mjdetumble").joinpath(rel).read_text()


def _edit_lines(text: str, start: str, old: str, new: str) -> str:
    """``text`` with ``old`` replaced by ``new`` in the first line starting with ``start`` (which must hold it)."""
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.startswith(start):
            assert old in line, (start, old)
            lines[i] = line.replace(old, new, 1)
            return "".join(lines)
    raise AssertionError(f"no line starts with {start!r}")


def _drop_line(text: str, start: str) -> str:
    lines = text.splitlines(keepends=True)
    kept = [line for line in lines if not line.startswith(start)]
    assert len(kept) == len(lines) - 1, start
    return "".join(kept)


def _closed_result(**changes) -> dict:
    """A closed-loop sweep's result (``robustness.py --replan``, format mjdetumble-robustness/1), reduced to one trial."""
    res = {
        "format": "mjdetumble-robustness/1", "case": "case1", "seed": 0, "errors": [0.03], "trials": 1,
        "tf_s": 60.0, "t_end_s": 65.0, "replan": {"replan_at": [20.0]}, "bound": None,
        "summary": {"0.03": {"trials": 1, "ok": 1, "failed": 0}},
        "records": [{"error": 0.03, "trial": 0, "seed": 0, "status": "ok", "message": "",
                     "transverse_fraction": 1.9e-6, "transverse_fraction_tf": 1.9e-6,
                     "open_loop_predicted_transverse_fraction_tf": 3.0e-3}],
    }
    res.update(changes)
    return res


def _open_result(**changes) -> dict:
    """An open-loop sweep's result (``robustness.py``) of the same case, level and seed, reduced to one trial."""
    res = _closed_result(**changes)
    res.pop("replan", None)
    res["records"] = [{"error": 0.03, "trial": 0, "seed": 0, "status": "ok", "message": "",
                       "transverse_fraction": 4.1e-3, "transverse_fraction_tf": 3.9e-3}]
    res.update(changes)
    return res


def make_inputs(folder: Path) -> list[str]:
    """Write every bad input file into ``folder``; returns their names.

    Named files (a row names them relative to its folder):
        case_ok.toml, model.toml, plan.json, plan2.json, closed.json, open.json: valid inputs of their kind
            (Case 1, the packaged model, the shipped plans of Case 1 and Case 2, a closed- and an open-loop result),
            used where a row needs a good file beside the bad one, or a file of one kind given as another;
        the rest: one defect each (the name says which).
    """
    folder = Path(folder)
    case1 = _package_text("model/data/cases/case1.toml")
    model = _package_text("model/data/model.toml")
    plan1 = json.loads(_package_text("planning/plans/case1.json"))
    plan2 = json.loads(_package_text("planning/plans/case2.json"))
    files: dict[str, str | bytes] = {
        # good files of each kind
        "case_ok.toml": case1,
        "model.toml": model,
        "plan.json": json.dumps(plan1, indent=1),
        "plan2.json": json.dumps(plan2, indent=1),
        "closed.json": json.dumps(_closed_result()),
        "open.json": json.dumps(_open_result()),
        "afile": "x\n",
        # unreadable or not text
        "case_utf16.toml": case1.encode("utf-16"),
        "case_latin1.toml": case1.replace("Paper Case 1", "Paper Case 1 \u00e9t\u00e9").encode("latin-1"),
        "model_utf16.toml": model.encode("utf-16"),
        "plan_utf16.json": json.dumps(plan1).encode("utf-16"),
        "garbage.bin": bytes(range(256)) * 8,
        "empty.toml": "",
        "empty.json": "",
        # broken syntax
        "syntax.toml": "duration = = 60\n",
        "truncated.toml": case1[: len(case1) // 2],
        "plan_truncated.json": json.dumps(plan1)[:2000],
        "plan_list.json": "[]\n",
        # case files, one defect each
        "case_tiny_range.toml": _edit_lines(case1, "range_deg", "15.0", "1e-9"),
        "case_still.toml": _edit_lines(
            _edit_lines(case1, "base_angular_velocity", "[3.14e-3, -5.28e-3, 1.69e-3]", "[0.0, 0.0, 0.0]"),
            "selected_rate", "[-6.25e-2, 1.14e-2, -2.42e-2, 1.83e-2, -2.74e-2, 4.62e-2, 1.96e-2, -1.75e-2]",
            "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"),
        "case_nan.toml": _edit_lines(case1, "duration", "60.0", "nan"),
        "case_inf.toml": _edit_lines(case1, "duration", "60.0", "inf"),
        "case_string.toml": _edit_lines(case1, "duration", "60.0", '"60"'),
        "case_bool.toml": _edit_lines(case1, "duration", "60.0", "true"),
        "case_short_list.toml": _edit_lines(case1, "selected_angle", "-2.62, ", ""),
        "case_dup_selected.toml": _edit_lines(case1, "selected =", '"H3"', '"H2"'),
        "case_unknown_key.toml": case1.replace("duration = 60.0", "duration = 60.0\ndurration = 30.0", 1),
        "case_bad_quat.toml": _edit_lines(case1, "base_attitude", "[1.0, 0.0, 0.0, 0.0]", "[1.0, 1.0, 0.0, 0.0]"),
        "case_rate_typo.toml": _edit_lines(case1, "selected_rate", "-6.25e-2", "-3.58"),
        "case_start_bogus.toml": _edit_lines(case1, "start =", '"natural"', '"bogus"'),
        "case_term_over.toml": _edit_lines(case1, "start_term_s", "15.0", "100.0"),
        # model files, one defect each
        "model_neg_mass.toml": _edit_lines(model, "B2 ", "mass = 5.2", "mass = -5.2"),
        "model_nan.toml": _edit_lines(model, "B1 ", "mass = 500.0", "mass = nan"),
        "model_triangle.toml": _edit_lines(model, "B2 ", "J = [0.06, 0.06, 0.01]", "J = [0.06, 0.06, 1.0]"),
        "model_zero_axis.toml": _edit_lines(model, "H2 ", "[-1.0, 0.0, 0.0]", "[0.0, 0.0, 0.0]"),
        "model_missing_body.toml": _drop_line(model, "B16 "),
        # thruster files
        "thrusters_bad.toml": "[pair]\nisp = -1.0\n",
        "thrusters_unknown.toml": "[pair]\nispp = 220.0\n",
        # closed- and open-loop results, one defect each
        "closed_format.json": json.dumps(_closed_result(format="mjdetumble-robustness/9")),
        "closed_errors.json": json.dumps(_closed_result(errors=[2.0], summary={"2": {"trials": 1, "ok": 1}})),
        "open_case2.json": json.dumps(_open_result(case="case2")),
    }

    def tampered(name: str, **changes) -> None:
        d = dict(plan1)
        for key, value in changes.items():
            if value is _DROP:
                d.pop(key)
            else:
                d[key] = value
        files[name] = json.dumps(d, indent=1)

    tampered("plan_format.json", format="mjdetumble-plan/2")
    tampered("plan_reversed.json", selected=list(reversed(plan1["selected"])))
    tampered("plan_othercase.json", case="case2")
    tampered("plan_duration.json", duration=30.0)
    tampered("plan_peak.json", peak_torque_nm=1.0)
    tampered("plan_omega.json", omega_s=[0.0, 1.0, 2.0])
    tampered("plan_theta.json", theta_f=[t + 0.5 for t in plan1["theta_f"]])
    tampered("plan_unknown.json", unknown_field=1)
    tampered("plan_cost.json", cost=0.5)
    tampered("plan_nan.json", cost=float("nan"))
    tampered("plan_method.json", method="bogus")
    tampered("plan_digest.json", case_digest="0000000000000000")
    tampered("plan_no_x.json", x=_DROP)
    x = list(plan1["x"])
    x[0] += 1e-3
    tampered("plan_x.json", x=x, decision={**plan1["decision"], "a6": x[0:8]})

    for name, content in files.items():
        path = folder / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    (folder / "adir").mkdir()
    names = [*files, "adir"]
    if os.geteuid() != 0:  # root reads a chmod 000 file: these rows skip then
        for name, content in (("case_noperm.toml", case1), ("plan_noperm.json", json.dumps(plan1)),
                              ("model_noperm.toml", model)):
            (folder / name).write_text(content)
            (folder / name).chmod(0)
            names.append(name)
    return names


_DROP = object()

# --------------------------------------------------------------------------------------------------------------------
# The table


@dataclasses.dataclass(frozen=True)
class Row:
    """One bad input: ``scripts/<script>.py <argv>`` must exit ``code`` with one line matching ``want``."""

    id: str
    script: str
    argv: tuple[str, ...]
    want: str  # regex (case-insensitive) the message line must match: it names the flag or the file
    kind: str
    unwanted: str | None = None  # regex the message must not match (a misleading message)
    code: int = BAD_INPUT
    slow: bool = False
    nonroot: bool = False  # a permission row: skipped as root


ROWS: list[Row] = []


def row(script: str, id: str, argv: str, want: str, kind: str, **kw) -> None:
    ROWS.append(Row(f"{script}-{id}", script, tuple(shlex.split(argv)), want, kind, **kw))


# a run that, if the bad input is accepted, does little (so the table stays fast); the bad input is the row's
TRACK = "--until 0.1 --coast 0 --quiet --out o"
PLAN = "--no-figures --max-iter 1 --wide-restarts 0 --global-restarts 0 --out p.json"
ROB = "--trials 1 --until 0.1 --no-bound --quiet --workers 1 --out r"
ENV = "--integrator fast"
SHOW = "--no-render --out m"
MAKE = "--out assets"
SEEDS = "--methods gn --seeds 0 --json s.json"
CROSS = "--states 1 --seconds 0.005 --open-loop-seconds 0 --no-figure --json r.json"
FUEL = "--routes A_rate --quiet --out f"
TORQUE = "--quick --families rest --quiet --json t.json"
SUITE = "--n 1 --workers 1 --budget 1 --quiet --out s"

NOT_EXIST = r"does not exist|no such"  # misleading for a file that exists (a folder, /dev/null)
CASE_EMPTY = r"--case|case\b.*''"  # an empty --case: the message names the flag or the empty name

# ---- track.py
row("track", "case-empty", f"--case '' {TRACK}", CASE_EMPTY, "misleading", unwanted=r"case file \. ")
row("track", "case-unknown", f"--case 3 {TRACK}", r"'3'|--case", "bad-name")
row("track", "case-file-utf16", f"--case-file case_utf16.toml {TRACK}", r"case_utf16\.toml", "unreadable")
row("track", "case-file-latin1", f"--case-file case_latin1.toml {TRACK}", r"case_latin1\.toml", "unreadable")
row("track", "case-file-devnull", f"--case-file /dev/null {TRACK}", r"/dev/null", "unreadable", unwanted=NOT_EXIST)
row("track", "case-file-dir", f"--case-file adir {TRACK}", r"adir", "unreadable", unwanted=NOT_EXIST)
row("track", "case-file-proc-mem", f"--case-file /proc/self/mem {TRACK}", r"/proc/self/mem", "unreadable")
row("track", "case-file-binary", f"--case-file garbage.bin {TRACK}", r"garbage\.bin", "unreadable")
row("track", "case-file-noperm", f"--case-file case_noperm.toml {TRACK}", r"case_noperm\.toml", "unreadable",
    nonroot=True)
row("track", "case-file-is-plan", f"--case-file plan.json --plan plan.json {TRACK}", r"plan\.json", "wrong-kind")
row("track", "case-file-is-model", f"--case-file model.toml --plan plan.json {TRACK}", r"model\.toml", "wrong-kind")
row("track", "case-file-empty", f"--case-file empty.toml --plan plan.json {TRACK}", r"empty\.toml", "wrong-kind")
row("track", "plan-is-case", f"--plan case_ok.toml {TRACK}", r"case_ok\.toml", "wrong-kind")
row("track", "plan-utf16", f"--plan plan_utf16.json {TRACK}", r"plan_utf16\.json", "unreadable")
row("track", "plan-devnull", f"--plan /dev/null {TRACK}", r"/dev/null", "unreadable")
row("track", "plan-dir", f"--plan adir {TRACK}", r"adir", "unreadable")
row("track", "plan-proc-mem", f"--plan /proc/self/mem {TRACK}", r"/proc/self/mem", "unreadable")
row("track", "plan-noperm", f"--plan plan_noperm.json {TRACK}", r"plan_noperm\.json", "unreadable", nonroot=True)
row("track", "plan-truncated", f"--plan plan_truncated.json {TRACK}", r"plan_truncated\.json", "wrong-kind")
row("track", "plan-empty", f"--plan empty.json {TRACK}", r"empty\.json", "wrong-kind")
row("track", "plan-list", f"--plan plan_list.json {TRACK}", r"plan_list\.json", "wrong-kind")
row("track", "plan-format", f"--plan plan_format.json {TRACK}", r"plan_format\.json", "wrong-kind")
row("track", "plan-binary", f"--plan garbage.bin {TRACK}", r"garbage\.bin", "wrong-kind")
row("track", "plan-reversed-selected", f"--plan plan_reversed.json {TRACK}", r"plan_reversed\.json", "tampered-plan")
row("track", "plan-other-case", f"--plan plan_othercase.json {TRACK}", r"plan_othercase\.json", "tampered-plan")
row("track", "plan-duration", f"--plan plan_duration.json {TRACK}", r"plan_duration\.json", "tampered-plan")
row("track", "plan-peak-torque", f"--plan plan_peak.json {TRACK}", r"plan_peak\.json", "tampered-plan")
row("track", "plan-omega-s", f"--plan plan_omega.json {TRACK}", r"plan_omega\.json", "tampered-plan")
row("track", "plan-theta-f", f"--plan plan_theta.json {TRACK}", r"plan_theta\.json", "tampered-plan")
row("track", "plan-unknown-field", f"--plan plan_unknown.json {TRACK}", r"plan_unknown\.json", "tampered-plan")
row("track", "plan-cost", f"--plan plan_cost.json {TRACK}", r"plan_cost\.json", "tampered-plan")
row("track", "plan-x", f"--plan plan_x.json {TRACK}", r"plan_x\.json", "tampered-plan")
row("track", "plan-nan-cost", f"--plan plan_nan.json {TRACK}", r"plan_nan\.json", "tampered-plan")
row("track", "plan-method", f"--plan plan_method.json {TRACK}", r"plan_method\.json", "tampered-plan")
row("track", "plan-digest", f"--plan plan_digest.json {TRACK}", r"plan_digest\.json", "tampered-plan")
row("track", "plan-no-x", f"--plan plan_no_x.json {TRACK}", r"plan_no_x\.json", "tampered-plan")
row("track", "plan-of-case2", f"--case 1 --plan plan2.json {TRACK}", r"plan2\.json", "wrong-kind")
row("track", "case-file-without-plan", f"--case-file case_ok.toml {TRACK}", r"--plan", "cross-check")
row("track", "case-file-tiny-range", f"--case-file case_tiny_range.toml --plan plan.json {TRACK}", r"plan\.json|range",
    "nonsense")
row("track", "video-txt", f"--video out/v.txt {TRACK}", r"--video", "traceback")
row("track", "video-dir", f"--video adir {TRACK}", r"--video", "bad-output")
row("track", "out-is-file", "--until 0.1 --coast 0 --quiet --out afile", r"--out", "bad-output")
row("track", "json-dir", f"--json adir {TRACK}", r"--json", "bad-output")
row("track", "size-huge", f"--render --size 100000x100000 {TRACK}", r"--size", "bad-number")
row("track", "size-text", f"--render --size big {TRACK}", r"--size", "bad-number")
row("track", "camera-bogus", f"--render --camera bogus {TRACK}", r"--camera", "bad-name")
row("track", "fps-without-render", f"--fps 10 {TRACK}", r"--fps", "cross-check")
row("track", "seed-without-error", f"--seed 3 {TRACK}", r"--seed", "cross-check")
row("track", "inertia-error-1", f"--inertia-error 1 {TRACK}", r"--inertia-error", "bad-number")
row("track", "coast-nan", "--coast nan --until 0.1 --quiet --out o", r"--coast", "bad-number")
row("track", "coast-negative", "--coast -1 --until 0.1 --quiet --out o", r"--coast", "bad-number")
row("track", "coast-1e300", "--coast 1e300 --until 0.1 --quiet --out o", r"--coast", "bad-number")
row("track", "coast-empty", "--coast '' --until 0.1 --quiet --out o", r"--coast", "bad-number")
row("track", "control-dt-abc", f"--control-dt abc {TRACK}", r"--control-dt", "bad-number")
row("track", "control-dt-0", f"--control-dt 0 {TRACK}", r"--control-dt", "bad-number")
row("track", "control-dt-inf", f"--control-dt inf {TRACK}", r"--control-dt", "bad-number")
row("track", "coast-dt-0.02", f"--coast-dt 0.02 {TRACK}", r"--coast-dt", "bad-number")
row("track", "until-0", "--until 0 --coast 0 --quiet --out o", r"--until", "bad-number")
row("track", "replan-at-after-tf", f"--replan --replan-at 100 {TRACK}", r"--replan-at|re-plan times", "cross-check")
row("track", "replan-at-twice", f"--replan --replan-at 20 20 {TRACK}", r"--replan-at|re-plan times", "cross-check")
row("track", "replan-at-without-replan", f"--replan-at 20 {TRACK}", r"--replan-at", "cross-check")
row("track", "sensor-noise-bogus", f"--replan --sensor-noise bogus {TRACK}", r"--sensor-noise|sensor noise", "bad-name")
row("track", "id-window-0", f"--replan --id-window 0 {TRACK}", r"--id-window", "bad-number")

# ---- plan.py
row("plan", "restarts-all-0", "--restarts 0 --wide-restarts 0 --global-restarts 0 --no-figures --out p.json",
    r"restarts", "traceback")
row("plan", "case-file-tiny-range", f"--case-file case_tiny_range.toml {PLAN}", r"range_deg", "nonsense")
row("plan", "case-file-still", f"--case-file case_still.toml {PLAN}", r"case_still\.toml|momentum|angular_velocity",
    "nonsense")
row("plan", "case-file-utf16", f"--case-file case_utf16.toml {PLAN}", r"case_utf16\.toml", "unreadable")
row("plan", "case-file-latin1", f"--case-file case_latin1.toml {PLAN}", r"case_latin1\.toml", "unreadable")
row("plan", "case-file-binary", f"--case-file garbage.bin {PLAN}", r"garbage\.bin", "unreadable")
row("plan", "case-file-dir", f"--case-file adir {PLAN}", r"adir", "unreadable", unwanted=NOT_EXIST)
row("plan", "case-file-devnull", f"--case-file /dev/null {PLAN}", r"/dev/null", "unreadable", unwanted=NOT_EXIST)
row("plan", "case-file-proc-mem", f"--case-file /proc/self/mem {PLAN}", r"/proc/self/mem", "unreadable")
row("plan", "case-file-missing", f"--case-file none.toml {PLAN}", r"none\.toml", "unreadable")
row("plan", "case-file-syntax", f"--case-file syntax.toml {PLAN}", r"syntax\.toml", "wrong-kind")
row("plan", "case-file-truncated", f"--case-file truncated.toml {PLAN}", r"truncated\.toml", "wrong-kind")
row("plan", "case-file-empty", f"--case-file empty.toml {PLAN}", r"empty\.toml", "wrong-kind")
row("plan", "case-file-is-plan", f"--case-file plan.json {PLAN}", r"plan\.json", "wrong-kind")
row("plan", "case-file-is-model", f"--case-file model.toml {PLAN}", r"model\.toml", "wrong-kind")
row("plan", "case-file-nan", f"--case-file case_nan.toml {PLAN}", r"duration", "bad-number")
row("plan", "case-file-inf", f"--case-file case_inf.toml {PLAN}", r"duration", "bad-number")
row("plan", "case-file-string-number", f"--case-file case_string.toml {PLAN}", r"duration", "bad-number")
row("plan", "case-file-bool-number", f"--case-file case_bool.toml {PLAN}", r"duration", "bad-number")
row("plan", "case-file-short-list", f"--case-file case_short_list.toml {PLAN}", r"selected_angle", "wrong-kind")
row("plan", "case-file-dup-selected", f"--case-file case_dup_selected.toml {PLAN}", r"selected", "wrong-kind")
row("plan", "case-file-unknown-key", f"--case-file case_unknown_key.toml {PLAN}", r"durration", "wrong-kind")
row("plan", "case-file-bad-quat", f"--case-file case_bad_quat.toml {PLAN}", r"base_attitude", "bad-number")
row("plan", "case-file-rate-typo", f"--case-file case_rate_typo.toml {PLAN}", r"selected_rate", "bad-number")
row("plan", "case-file-start-bogus", f"--case-file case_start_bogus.toml {PLAN}", r"start", "bad-name")
row("plan", "case-file-term-over", f"--case-file case_term_over.toml {PLAN}", r"start_term_s", "cross-check")
row("plan", "case-and-case-file", f"--case 1 --case-file case_ok.toml {PLAN}", r"--case", "cross-check")
row("plan", "case-empty", f"--case '' {PLAN}", CASE_EMPTY, "misleading", unwanted=r"case file \. ")
row("plan", "dt-0", f"--dt 0 {PLAN}", r"--dt", "bad-number")
row("plan", "dt-nan", f"--dt nan {PLAN}", r"--dt", "bad-number")
row("plan", "dt-over-duration", f"--dt 10 {PLAN}", r"--dt", "cross-check")
row("plan", "duration-0", f"--duration 0 {PLAN}", r"--duration", "bad-number")
row("plan", "duration-1e300", f"--duration 1e300 {PLAN}", r"--duration", "bad-number")
row("plan", "duration-below-term", f"--duration 5 {PLAN}", r"duration", "cross-check")
row("plan", "range-deg-90", f"--range-deg 90 {PLAN}", r"--range-deg", "bad-number")
row("plan", "range-deg-negative", f"--range-deg -1 {PLAN}", r"--range-deg", "bad-number")
row("plan", "start-term-over-duration", f"--start-term 100 {PLAN}", r"--start-term|start term", "cross-check")
row("plan", "torque-limit-negative", f"--torque-limit -1 {PLAN}", r"--torque-limit", "bad-number")
row("plan", "torque-limit-nan", f"--torque-limit nan {PLAN}", r"--torque-limit", "bad-number")
row("plan", "pso-with-restarts", "--method pso --restarts 3 --no-figures --max-iter 1 --out p.json", r"--restarts",
    "cross-check")
row("plan", "out-dir", "--no-figures --max-iter 1 --wide-restarts 0 --global-restarts 0 --out adir", r"--out",
    "bad-output")
row("plan", "figures-is-file", "--figures afile --max-iter 1 --wide-restarts 0 --global-restarts 0 --out p.json",
    r"--figures", "bad-output")
row("plan", "seed-1.5", f"--seed 1.5 {PLAN}", r"--seed", "bad-number")
row("plan", "seed-2-64", f"--seed 18446744073709551616 {PLAN}", r"--seed", "bad-number")
row("plan", "seed-empty", f"--seed '' {PLAN}", r"--seed", "bad-number")
row("plan", "max-iter-0", "--no-figures --max-iter 0 --out p.json", r"--max-iter", "bad-number")
row("plan", "coarse-dt-abc", f"--coarse-dt abc {PLAN}", r"--coarse-dt", "bad-number")
row("plan", "coarse-dt-negative", f"--coarse-dt -1 {PLAN}", r"--coarse-dt", "bad-number")
row("plan", "coarse-dt-duration", f"--coarse-dt 60 {PLAN}", r"--coarse-dt", "nonsense")
row("plan", "budget-0", f"--budget 0 {PLAN}", r"--budget", "bad-number")
row("plan", "hold-test-with-out", "--hold-test --out p.json", r"--out", "cross-check")

# ---- robustness.py
row("robustness", "workers-100000", "--workers 100000 --trials 1 --until 0.1 --no-bound --quiet --out r", r"--workers",
    "bad-number")
row("robustness", "workers-0", "--workers 0 --trials 1 --until 0.1 --no-bound --quiet --out r", r"--workers",
    "bad-number")
row("robustness", "scheduler-not-an-address", "--scheduler not-an-address --trials 1 --until 0.1 --no-bound --quiet "
    "--out r", r"--scheduler", "bad-address")
row("robustness", "scheduler-refused", "--scheduler tcp://127.0.0.1:9 --trials 1 --until 0.1 --no-bound --quiet "
    "--out r", r"--scheduler|scheduler at", "bad-address", slow=True)
row("robustness", "workers-and-scheduler", f"--scheduler tcp://127.0.0.1:9 {ROB}", r"--scheduler|--workers",
    "cross-check")
row("robustness", "error-1", f"--error 1 {ROB}", r"--error", "bad-number")
row("robustness", "error-nan", f"--error nan {ROB}", r"--error", "bad-number")
row("robustness", "error-negative", f"--error -0.1 {ROB}", r"--error", "bad-number")
row("robustness", "error-twice", f"--error 0.01 0.01 {ROB}", r"--error|error level", "cross-check")
row("robustness", "trials-0", "--trials 0 --until 0.1 --no-bound --quiet --workers 1 --out r", r"--trials",
    "bad-number")
row("robustness", "trials-1e300", "--trials 1e300 --until 0.1 --no-bound --quiet --workers 1 --out r", r"--trials",
    "bad-number")
row("robustness", "until-1e300", "--until 1e300 --trials 1 --no-bound --quiet --workers 1 --out r", r"--until",
    "bad-number")
row("robustness", "coast-dt-0.02", f"--coast-dt 0.02 {ROB}", r"--coast-dt", "bad-number")
row("robustness", "replot-missing", "--replot --out r", r"robustness\.json|--out", "unreadable")
row("robustness", "replot-plan-file", "--replot --out r --json plan.json", r"plan\.json", "wrong-kind")
row("robustness", "replot-closed-loop", "--replot --out r --json closed.json", r"closed\.json|histories", "wrong-kind")
row("robustness", "replot-utf16", "--replot --out r --json plan_utf16.json", r"plan_utf16\.json", "unreadable")
row("robustness", "replot-with-trials", "--replot --trials 5 --out r", r"--trials", "cross-check")
row("robustness", "replan-at-without-replan", f"--replan-at 20 {ROB}", r"--replan-at", "cross-check")
row("robustness", "replan-no-bound", "--replan --no-bound --trials 1 --until 0.1 --quiet --workers 1 --out r",
    r"--no-bound", "cross-check")
row("robustness", "case-file-without-plan", f"--case-file case_ok.toml {ROB}", r"--plan", "cross-check")
row("robustness", "case-file-utf16", f"--case-file case_utf16.toml --plan plan.json {ROB}", r"case_utf16\.toml",
    "unreadable")
row("robustness", "case-file-devnull", f"--case-file /dev/null --plan plan.json {ROB}", r"/dev/null", "unreadable",
    unwanted=NOT_EXIST)
row("robustness", "plan-cost", f"--plan plan_cost.json {ROB}", r"plan_cost\.json", "tampered-plan")
row("robustness", "plan-peak-torque", f"--plan plan_peak.json {ROB}", r"plan_peak\.json", "tampered-plan")
row("robustness", "plan-reversed-selected", f"--plan plan_reversed.json {ROB}", r"plan_reversed\.json",
    "tampered-plan")
row("robustness", "plan-is-case", f"--plan case_ok.toml {ROB}", r"case_ok\.toml", "wrong-kind")
row("robustness", "json-dir", f"--json adir {ROB}", r"--json", "bad-output")

# ---- replan.py
row("replan", "closed-also-open-twice", "--closed closed.json --open closed.json closed.json --out f.png", r"--open",
    "cross-check")
row("replan", "closed-twice", "--closed closed.json closed.json --out f.png", r"--closed", "cross-check")
row("replan", "closed-as-open", "--closed closed.json --open closed.json --out f.png", r"--open", "cross-check")
row("replan", "open-as-closed", "--closed open.json --out f.png", r"--closed|open\.json", "wrong-kind")
row("replan", "open-other-case", "--closed closed.json --open open_case2.json --out f.png", r"--open|open_case2",
    "cross-check")
row("replan", "closed-plan-file", "--closed plan.json --out f.png", r"plan\.json", "wrong-kind")
row("replan", "closed-empty", "--closed empty.json --out f.png", r"empty\.json", "wrong-kind")
row("replan", "closed-truncated", "--closed plan_truncated.json --out f.png", r"plan_truncated\.json", "wrong-kind")
row("replan", "closed-utf16", "--closed plan_utf16.json --out f.png", r"plan_utf16\.json", "unreadable")
row("replan", "closed-dir", "--closed adir --out f.png", r"adir", "unreadable")
row("replan", "closed-proc-mem", "--closed /proc/self/mem --out f.png", r"/proc/self/mem", "unreadable")
row("replan", "closed-format", "--closed closed_format.json --out f.png", r"closed_format\.json|format", "wrong-kind")
row("replan", "closed-errors-2", "--closed closed_errors.json --out f.png", r"closed_errors\.json|errors", "nonsense")
row("replan", "out-txt", "--closed closed.json --out f.txt", r"--out", "traceback")
row("replan", "closed-missing-value", "--closed --out f.png", r"--closed", "bad-name")

# ---- env_demo.py
row("env_demo", "fps-without-video", f"--fps 10 {ENV}", r"--fps", "cross-check")
row("env_demo", "case-empty", f"--case '' {ENV}", CASE_EMPTY, "misleading", unwanted=r"case file \. ")
row("env_demo", "case-utf16", f"--case case_utf16.toml {ENV}", r"case_utf16\.toml", "unreadable")
row("env_demo", "case-devnull", f"--case /dev/null {ENV}", r"/dev/null", "unreadable", unwanted=NOT_EXIST)
row("env_demo", "case-dir", f"--case adir {ENV}", r"adir", "unreadable", unwanted=NOT_EXIST)
row("env_demo", "plan-of-case2", f"--plan plan2.json {ENV}", r"plan2\.json", "wrong-kind")
row("env_demo", "plan-peak-torque", f"--plan plan_peak.json {ENV}", r"plan_peak\.json", "tampered-plan")
row("env_demo", "plan-is-case", f"--plan case_ok.toml {ENV}", r"case_ok\.toml", "wrong-kind")
row("env_demo", "control-dt-1e300", f"--control-dt 1e300 {ENV}", r"--control-dt|control period", "bad-number")
row("env_demo", "torque-limit-1e300", f"--torque-limit 1e300 {ENV}", r"--torque-limit|torque_limit", "bad-number")
row("env_demo", "coast-1e300", f"--coast 1e300 {ENV}", r"--coast", "bad-number")
row("env_demo", "video-txt", f"--video v.txt {ENV}", r"--video", "traceback")
row("env_demo", "fidelity-with-video", "--fidelity --video v.mp4", r"--video", "cross-check")
row("env_demo", "fidelity-with-plan", "--fidelity --plan plan.json", r"--plan", "cross-check")
row("env_demo", "integrator-bogus", "--integrator bogus", r"--integrator", "bad-name")

# ---- show_model.py
row("show_model", "camera-bogus-no-render", "--camera bogus --no-render --out m", r"--camera", "bad-name")
row("show_model", "camera-bogus", "--camera bogus --out m", r"--camera", "bad-name")
row("show_model", "camera-with-no-render", "--camera side --no-render --out m", r"--camera", "cross-check")
row("show_model", "case-empty", f"--case '' {SHOW}", CASE_EMPTY, "misleading", unwanted=r"case file \. ")
row("show_model", "case-file-utf16", f"--case-file case_utf16.toml {SHOW}", r"case_utf16\.toml", "unreadable")
row("show_model", "case-file-latin1", f"--case-file case_latin1.toml {SHOW}", r"case_latin1\.toml", "unreadable")
row("show_model", "case-file-devnull", f"--case-file /dev/null {SHOW}", r"/dev/null", "unreadable", unwanted=NOT_EXIST)
row("show_model", "case-file-proc-mem", f"--case-file /proc/self/mem {SHOW}", r"/proc/self/mem", "unreadable")
row("show_model", "case-file-binary", f"--case-file garbage.bin {SHOW}", r"garbage\.bin", "unreadable")
row("show_model", "case-file-is-model", f"--case-file model.toml {SHOW}", r"model\.toml", "wrong-kind")
row("show_model", "case-file-bad-quat", f"--case-file case_bad_quat.toml {SHOW}", r"base_attitude", "bad-number")
row("show_model", "case-file-noperm", f"--case-file case_noperm.toml {SHOW}", r"case_noperm\.toml", "unreadable",
    nonroot=True)
row("show_model", "out-is-file", "--no-render --out afile", r"--out", "bad-output")

# ---- make_model.py
row("make_model", "model-utf16", f"--model model_utf16.toml {MAKE}", r"model_utf16\.toml", "unreadable")
row("make_model", "model-binary", f"--model garbage.bin {MAKE}", r"garbage\.bin", "unreadable")
row("make_model", "model-proc-mem", f"--model /proc/self/mem {MAKE}", r"/proc/self/mem", "unreadable")
row("make_model", "model-devnull", f"--model /dev/null {MAKE}", r"/dev/null", "unreadable")
row("make_model", "model-noperm", f"--model model_noperm.toml {MAKE}", r"model_noperm\.toml", "unreadable",
    nonroot=True)
row("make_model", "model-empty", f"--model empty.toml {MAKE}", r"empty\.toml", "bad-model")
row("make_model", "model-syntax", f"--model syntax.toml {MAKE}", r"syntax\.toml", "bad-model")
row("make_model", "model-is-case", f"--model case_ok.toml {MAKE}", r"case_ok\.toml", "wrong-kind")
row("make_model", "model-is-plan", f"--model plan.json {MAKE}", r"plan\.json", "wrong-kind")
row("make_model", "model-negative-mass", f"--model model_neg_mass.toml {MAKE}", r"mass", "bad-model")
row("make_model", "model-nan-mass", f"--model model_nan.toml {MAKE}", r"mass", "bad-model")
row("make_model", "model-triangle", f"--model model_triangle.toml {MAKE}", r"B2|triangle", "bad-model")
row("make_model", "model-zero-axis", f"--model model_zero_axis.toml {MAKE}", r"H2|axis", "bad-model")
row("make_model", "model-missing-body", f"--model model_missing_body.toml {MAKE}", r"B16", "bad-model")
row("make_model", "home-case-unknown", f"--home-case 9 {MAKE}", r"--home-case|'9'", "bad-name")
row("make_model", "home-case-empty", f"--home-case '' {MAKE}", r"--home-case", "misleading",
    unwanted=r"case file \. ")
row("make_model", "out-is-file", "--out afile", r"--out", "bad-output")

# ---- initial_table.py, inputs_doc.py, reproduce.py, reconstruct.py
row("initial_table", "out-dir", "--out adir", r"--out", "bad-output")
row("initial_table", "out-under-file", "--out afile/x.md", r"--out", "bad-output")
row("inputs_doc", "check-missing-file", "--check --out none.md", r"none\.md|--out", "misleading")
row("inputs_doc", "out-dir", "--out adir", r"--out", "bad-output")
row("reproduce", "jobs-0", "--jobs 0", r"--jobs", "bad-number")
row("reproduce", "jobs-1e300", "--jobs 1e300", r"--jobs", "bad-number")
row("reproduce", "list-with-force", "--list --force", r"--force", "cross-check")
row("reproduce", "out-is-file", "--list --out afile", r"--out", "bad-output")
row("reconstruct", "apply-missing-report", "--apply 0 --out none --model-file model.toml", r"none\.json", "unreadable")
row("reconstruct", "apply-plan-as-report", "--apply 0 --out plan --model-file model.toml", r"plan\.json", "wrong-kind")
row("reconstruct", "pairs-0", "--pairs 0", r"--pairs", "bad-number")
row("reconstruct", "approach-deg-0", "--approach-deg 0", r"--approach-deg", "bad-number")
row("reconstruct", "face-tol-nan", "--face-tol nan", r"--face-tol", "bad-number")
row("reconstruct", "model-file-without-apply", "--model-file model.toml", r"--model-file", "cross-check")

# ---- bench.py
row("bench", "section-bogus", "--section bogus", r"bogus|--section", "bad-name")
row("bench", "case-file-utf16", "--section dynamics --number 1 --repeat 1 --case-file case_utf16.toml",
    r"case_utf16\.toml", "unreadable")
row("bench", "case-file-devnull", "--section dynamics --number 1 --repeat 1 --case-file /dev/null", r"/dev/null",
    "unreadable", unwanted=NOT_EXIST)
row("bench", "case-empty", "--section dynamics --number 1 --repeat 1 --case ''", CASE_EMPTY, "misleading",
    unwanted=r"case file \. ")
row("bench", "number-0", "--section dynamics --number 0", r"--number", "bad-number")
row("bench", "vec-sizes-0", "--section env --vec-sizes 0", r"--vec-sizes", "bad-number")
row("bench", "json-dir", "--section bogus --json adir", r"--json", "bad-output")

# ---- captures.py
row("baselines", "captures-0", "--captures 0 --out b", r"--captures", "bad-number")
row("baselines", "captures-huge", "--captures 1e9 --out b", r"--captures", "bad-number")
row("baselines", "integrator-unknown", "--integrator analytic --out b", r"--integrator", "bad-name")
row("baselines", "plan-budget-without-plan", "--plan-budget 5 --out b", r"--plan-budget", "cross-check")
row("baselines", "plan-budget-nan", "--plan-captures --plan-budget nan --out b", r"--plan-budget", "bad-number")
row("baselines", "out-is-file", "--out afile", r"--out", "bad-output")
row("baselines", "out-holds-other-files", "--out .", r"--out", "bad-output")
row("baselines", "workers-0", "--workers 0 --out b", r"--workers", "bad-number")
row("baselines", "scheduler-bad", "--scheduler nowhere --out b", r"--scheduler", "bad-address")
row("captures", "n-0", "--n 0 --out c", r"--n", "bad-number")
row("captures", "n-1e300", "--n 1e300 --out c", r"--n", "bad-number")
row("captures", "cases-twice", "--cases case1 case1 --out c", r"--cases", "cross-check")
row("captures", "cases-unknown", "--cases case3 --out c", r"--cases", "bad-name")
row("captures", "out-missing", "--n 2", r"--out", "cross-check")
row("captures", "out-is-file", "--out afile", r"--out", "bad-output")
row("captures", "out-holds-other-files", "--n 2 --out .", r"--out", "bad-output")
row("captures", "seed-negative", "--seed -1 --out c", r"--seed", "bad-number")

# ---- plan_suite.py
row("plan_suite", "track-over-n", f"--track 2 {SUITE}", r"--track", "cross-check")
row("plan_suite", "scheduler-not-an-address", "--scheduler not-an-address --n 1 --budget 1 --quiet --out s",
    r"--scheduler", "bad-address")
row("plan_suite", "workers-0", "--workers 0 --n 1 --quiet --out s", r"--workers", "bad-number")
row("plan_suite", "cases-twice", "--cases case1 case1 --n 2 --workers 1 --quiet --out s", r"--cases", "cross-check")
row("plan_suite", "budget-0", "--budget 0 --n 1 --workers 1 --quiet --out s", r"--budget", "bad-number")
row("plan_suite", "n-0", "--n 0 --workers 1 --quiet --out s", r"--n", "bad-number")
row("plan_suite", "out-holds-other-files", "--n 1 --workers 1 --budget 1 --quiet --out .", r"--out", "bad-output")

# ---- plan_seeds.py
row("plan_seeds", "seeds-twice", "--seeds 1 1 --methods gn --json s.json", r"--seeds", "cross-check")
row("plan_seeds", "methods-twice", "--methods gn gn --seeds 0 --json s.json", r"--methods", "cross-check")
row("plan_seeds", "pso-budget-without-pso", f"--pso-max-iter 5 {SEEDS}", r"--pso-max-iter", "cross-check")
row("plan_seeds", "json-dir", "--methods gn --seeds 0 --json adir", r"--json", "bad-output")
row("plan_seeds", "seeds-negative", "--seeds -1 --methods gn --json s.json", r"--seeds", "bad-number")
row("plan_seeds", "case-file-utf16", f"--case-file case_utf16.toml {SEEDS}", r"case_utf16\.toml", "unreadable")
row("plan_seeds", "case-empty", f"--case '' {SEEDS}", CASE_EMPTY, "misleading", unwanted=r"case file \. ")

# ---- crossval.py
row("crossval", "states-0", "--states 0 --seconds 0.005 --open-loop-seconds 0 --no-figure --json r.json", r"--states",
    "bad-number")
row("crossval", "dt-not-plant-multiple", "--dt 0.0007 --states 1 --seconds 0.007 --open-loop-seconds 0 --no-figure "
    "--json r.json", r"--dt", "cross-check")
row("crossval", "seconds-not-dt-multiple", "--seconds 0.007 --states 1 --open-loop-seconds 0 --no-figure "
    "--json r.json", r"--seconds", "cross-check")
row("crossval", "out-with-no-figure", f"--out o {CROSS}", r"--out", "cross-check")
row("crossval", "json-dir", "--json adir --states 1 --seconds 0.005 --open-loop-seconds 0 --no-figure", r"--json",
    "bad-output")
row("crossval", "bandwidth-1e300", f"--bandwidth 1e300 {CROSS}", r"--bandwidth", "bad-number")
row("crossval", "seed-nan", f"--seed nan {CROSS}", r"--seed", "bad-number")
row("crossval", "case-file-devnull", f"--case-file /dev/null {CROSS}", r"/dev/null", "unreadable", unwanted=NOT_EXIST)
row("crossval", "case-file-utf16", f"--case-file case_utf16.toml {CROSS}", r"case_utf16\.toml", "unreadable")
row("crossval", "case-empty", f"--case '' {CROSS}", CASE_EMPTY, "misleading", unwanted=r"case file \. ")

# ---- fuel.py
row("fuel", "case-twice", f"--case 1 --case 1 {FUEL}", r"--case", "cross-check")
row("fuel", "case-all-and-1", f"--case all --case 1 {FUEL}", r"--case", "cross-check")
row("fuel", "case-empty", f"--case '' {FUEL}", CASE_EMPTY, "misleading", unwanted=r"case file \. ")
row("fuel", "case-utf16", f"--case case_utf16.toml {FUEL}", r"case_utf16\.toml", "unreadable")
row("fuel", "case-devnull", f"--case /dev/null {FUEL}", r"/dev/null", "unreadable", unwanted=NOT_EXIST)
row("fuel", "case-is-plan", f"--case plan.json {FUEL}", r"plan\.json", "wrong-kind")
row("fuel", "thrusters-bad-isp", f"--case 1 --thrusters thrusters_bad.toml {FUEL}", r"isp", "bad-number")
row("fuel", "thrusters-unknown-key", f"--case 1 --thrusters thrusters_unknown.toml {FUEL}", r"ispp", "wrong-kind")
row("fuel", "thrusters-is-case", f"--case 1 --thrusters case_ok.toml {FUEL}", r"case_ok\.toml", "wrong-kind")
row("fuel", "thrusters-is-plan", f"--case 1 --thrusters plan.json {FUEL}", r"plan\.json", "wrong-kind")
row("fuel", "thrusters-utf16", f"--case 1 --thrusters model_utf16.toml {FUEL}", r"model_utf16\.toml", "unreadable")
row("fuel", "thrusters-proc-mem", f"--case 1 --thrusters /proc/self/mem {FUEL}", r"/proc/self/mem", "unreadable")
row("fuel", "max-torque-0", f"--case 1 --max-torque 0 {FUEL}", r"--max-torque", "bad-number")
row("fuel", "threshold-nan", f"--case 1 --threshold nan {FUEL}", r"--threshold", "bad-number")
row("fuel", "routes-twice", "--case 1 --routes A_rate,A_rate --quiet --out f", r"--routes", "cross-check")
row("fuel", "routes-empty", "--case 1 --routes '' --quiet --out f", r"--routes", "bad-name")
row("fuel", "routes-bogus", "--case 1 --routes bogus --quiet --out f", r"--routes", "bad-name")
row("fuel", "plan-without-case", "--plan plan.json --quiet --out f", r"--plan", "cross-check")
row("fuel", "plan-without-b-route", f"--case 1 --plan plan.json {FUEL}", r"--plan", "cross-check")
row("fuel", "plan-of-case2", "--case 1 --plan plan2.json --routes B_pair --maneuver planned --quiet --out f",
    r"plan2\.json", "wrong-kind")
row("fuel", "plan-peak-torque", "--case 1 --plan plan_peak.json --routes B_pair --maneuver planned --quiet --out f",
    r"plan_peak\.json", "tampered-plan")
row("fuel", "json-is-out", "--case 1 --routes A_rate --quiet --out f --json f", r"--json", "bad-output")
row("fuel", "out-is-file", "--case 1 --routes A_rate --quiet --out afile", r"--out", "bad-output")

# ---- torque_study.py
row("torque_study", "limits-twice", f"--limits 250 250 {TORQUE}", r"--limits", "cross-check")
row("torque_study", "quick-with-cases", "--quick --cases 2 --families rest --limits 0 --quiet --json t.json",
    r"--cases|--quick", "cross-check")
row("torque_study", "quick-with-restarts", "--quick --wide-restarts 5 --families rest --limits 0 --quiet "
    "--json t.json", r"--wide-restarts|--quick", "cross-check")
row("torque_study", "restarts-all-0", "--restarts 0 --wide-restarts 0 --global-restarts 0 --cases 1 --families rest "
    "--limits 0 --quiet --json t.json", r"restarts", "traceback")
row("torque_study", "limits-negative", f"--limits -1 {TORQUE}", r"--limits", "bad-number")
row("torque_study", "limits-nan", f"--limits nan {TORQUE}", r"--limits", "bad-number")
row("torque_study", "families-twice", "--quick --families rest rest --limits 0 --quiet --json t.json", r"--families",
    "cross-check")
row("torque_study", "cases-unknown", "--cases 9 --families rest --limits 0 --quiet --json t.json", r"'9'|--cases",
    "bad-name")
row("torque_study", "cases-utf16", "--cases case_utf16.toml --families rest --limits 0 --quiet --json t.json",
    r"case_utf16\.toml", "unreadable")
row("torque_study", "cases-empty", "--cases '' --families rest --limits 0 --quiet --json t.json", r"--cases|" + CASE_EMPTY,
    "misleading", unwanted=r"case file \. ")
row("torque_study", "json-dir", "--quick --families rest --quiet --json adir", r"--json", "bad-output")
row("torque_study", "markdown-dir", f"--markdown adir {TORQUE}", r"--markdown", "bad-output")
row("torque_study", "markdown-is-json", f"--markdown t.json {TORQUE}", r"--markdown|--json", "cross-check")

# ---- train.py (the learning stack may be missing: the options are checked first)
row("train", "sac-with-gae-lambda", "--algo sac --gae-lambda 0.9 --out l", r"--gae-lambda", "cross-check")
row("train", "eval-plan-file", "--eval plan.json", r"--eval|plan\.json", "wrong-kind")
row("train", "eval-dir", "--eval adir", r"--eval", "unreadable")
row("train", "eval-with-steps", "--eval plan.json --steps 100", r"--steps|--eval", "cross-check")
row("train", "steps-0", "--steps 0 --out l", r"--steps", "bad-number")
row("train", "num-envs-0", "--num-envs 0 --out l", r"--num-envs", "bad-number")
row("train", "gamma-0", "--gamma 0 --out l", r"--gamma", "bad-number")
row("train", "gamma-1.5", "--gamma 1.5 --out l", r"--gamma", "bad-number")
row("train", "net-0", "--net 0 --out l", r"--net", "bad-number")
row("train", "log-std-nan", "--log-std nan --out l", r"--log-std", "bad-number")
row("train", "episodes-0", "--episodes 0 --out l", r"--episodes", "bad-number")
row("train", "tumble-noise-2", "--tumble-noise 2 --out l", r"--tumble-noise", "bad-number")
row("train", "inertia-error-0.9", "--inertia-error 0.9 --out l", r"--inertia-error", "bad-number")
row("train", "case-unknown", "--case 9 --out l", r"--case|'9'", "bad-name")
row("train", "case-empty", "--case '' --out l", CASE_EMPTY, "misleading", unwanted=r"case file \. ")
row("train", "video-txt", "--video v.txt --out l", r"--video", "traceback")
row("train", "eval-every-over-steps", "--steps 1000 --eval-every 2000000 --out l", r"--eval-every", "cross-check")

# --------------------------------------------------------------------------------------------------------------------
# Running a row in this process

JOB_MODULES = {"track", "plan", "robustness", "replan", "show_model", "captures", "plan_suite", "plan_seeds",
               "crossval", "fuel", "torque_study", "train"}  # scripts whose main is mjdetumble.studies.jobs.<name>.main
_ENTRIES: dict = {}


def entry(script: str):
    """The ``main(argv)`` of ``scripts/<script>.py``: its job module's, or the script's own (loaded by path)."""
    if script not in _ENTRIES:
        if script in JOB_MODULES:
            _ENTRIES[script] = importlib.import_module(f"mjdetumble.studies.jobs.{script}").main
        else:
            spec = importlib.util.spec_from_file_location(f"_bad_inputs_{script}", ROOT / f"scripts/{script}.py")
            module = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = module  # dataclasses in a script (bench.py) look their module up
            spec.loader.exec_module(module)
            _ENTRIES[script] = module.main
    return _ENTRIES[script]


ROW_BUDGET_S = 5.0  # a bad input is refused at once: a row still running after this was accepted (work started)
SLOW_BUDGET_S = 120.0  # a slow row's budget (a connect timeout)


class StillRunning(BaseException):
    """Raised in the row's run when its budget is spent (a BaseException: a study's ``except Exception`` lets it by)."""


def _out_of_time(signum, frame):
    raise StillRunning()


def call(script: str, argv, *, budget: float | None = None) -> int | str:
    """Run the script's main; the exit code.

    argparse's SystemExit counts; an exception is "traceback" (printed to stderr), a run still going after
    ``budget`` seconds is "still running" (it is stopped there: the input was accepted and work started).
    """
    main = entry(script)  # imported before the clock starts
    previous = signal.signal(signal.SIGALRM, _out_of_time) if budget else None
    if budget:
        signal.setitimer(signal.ITIMER_REAL, budget)
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
        if isinstance(rc, str):  # sys.exit("message"): Python prints it and exits 1
            print(rc, file=sys.stderr)
            rc = 1
    except StillRunning:
        print(f"(still running after {budget:g} s: the input was accepted and work started; stopped)", file=sys.stderr)
        return "still running"
    except Exception:  # noqa: BLE001 - a traceback is what the row measures
        traceback.print_exc()
        return "traceback"
    finally:
        if budget:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
    return 0 if rc is None else rc


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under ``folder``: relative path -> (kind, size, mtime)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        st = p.lstat()
        out[str(p.relative_to(folder))] = ("dir" if p.is_dir() else "file", 0 if p.is_dir() else st.st_size,
                                           st.st_mtime_ns)
    return out


def changes(before: dict, after: dict) -> list[str]:
    """What a run wrote, changed or removed."""
    new = [f"+{k}" for k in after if k not in before]
    gone = [f"-{k}" for k in before if k not in after]
    changed = [f"~{k}" for k in after if k in before and after[k] != before[k] and after[k][0] == "file"]
    return new + gone + changed


def message_problems(stderr: str, r: Row) -> tuple[str, list[str]]:
    """(the message line, what is wrong with stderr): one line (after argparse's usage, if any) naming the input."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    if not lines:
        return "", ["stderr is empty"]
    last, problems = lines[-1], []
    if any("Traceback" in line for line in lines):
        problems.append("a traceback")
    before = lines[:-1]
    usage_only = before and before[0].startswith("usage:") and ": error: " in last and all(
        line.startswith(("usage:", " ")) for line in before)
    if before and not usage_only:
        problems.append(f"{len(lines)} lines on stderr, not one")
    if not re.search(r.want, last, re.IGNORECASE):
        problems.append(f"the message does not match {r.want!r}")
    if r.unwanted and re.search(r.unwanted, last, re.IGNORECASE):
        problems.append(f"a misleading message (matches {r.unwanted!r})")
    return last, problems


def _param(r: Row):
    marks = [pytest.mark.slow] if r.slow else []
    if r.nonroot:
        marks.append(pytest.mark.skipif(os.geteuid() == 0, reason="root reads a chmod 000 file"))
    return pytest.param(r, id=r.id, marks=marks)


def test_the_table_is_large_and_its_ids_unique():
    assert len({r.id for r in ROWS}) == len(ROWS)
    assert len([r for r in ROWS if not r.nonroot]) >= 100
    scripts = {p.stem for p in (ROOT / "scripts").glob("*.py")}
    assert {r.script for r in ROWS} == scripts  # every script has rows


@pytest.mark.parametrize("r", [_param(r) for r in ROWS])
def test_bad_input_is_refused_with_one_line(r: Row, tmp_path, monkeypatch, capfd):
    make_inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    before = snapshot(tmp_path)
    capfd.readouterr()
    rc = call(r.script, r.argv, budget=SLOW_BUDGET_S if r.slow else ROW_BUDGET_S)
    err = capfd.readouterr().err
    written = changes(before, snapshot(tmp_path))
    line, problems = message_problems(err, r)
    if rc != r.code:
        problems.insert(0, f"exit {rc}, not {r.code}")
    if written:
        problems.append(f"wrote {written[:6]}")
    tail = "\n".join(err.strip().splitlines()[-4:])
    assert not problems, (f"{r.script}.py {shlex.join(r.argv)}: " + "; ".join(problems) + f" [last line: {line[:240]!r}]"
                          + f"\n--- stderr (end):\n{tail}")


# --------------------------------------------------------------------------------------------------------------------
# The good inputs the rows are built from are good: a row fails for its defect, not for a broken fixture


def test_the_good_fixtures_are_accepted(tmp_path, monkeypatch, capfd):
    from mjdetumble.model.cases import load_case
    from mjdetumble.model.params import load_model
    from mjdetumble.planning.problem import load_plan

    make_inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    model = load_model(tmp_path / "model.toml")
    case = load_case(tmp_path / "case_ok.toml")
    load_plan(tmp_path / "plan.json", case=load_case(1), model=model)
    load_plan(tmp_path / "plan2.json", case=load_case(2), model=model)
    assert case.duration == load_case(1).duration
    assert call("replan", ["--closed", "closed.json", "--open", "open.json", "--out", "f.png"]) == 0
    assert (tmp_path / "f.png").is_file()
