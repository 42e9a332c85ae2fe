"""The schema of plan files (``mjdetumble-plan/1``): keys, strict types, ranges, and the cross-field rules.

``check_plan_data`` validates a plan file's parsed JSON on the shared ``model.schema`` machinery
(unknown keys refused with the nearest valid one, no bool for a number, no float for an integer,
finite numbers, fixed lengths), then the rules across fields: the decision table repeats ``x``,
the selected joints are 8 distinct joints, the rollout step resolves the maneuver
(``ROLLOUT_MIN_STEPS``), ``omega_s_deg_s`` is ``omega_s`` in deg/s, and ``method`` and ``status``
are a planner's (``PLAN_METHODS``, ``PLAN_STATUSES``). ``planning.plan_file`` runs it on every plan it reads and on every plan
it writes, so a plan whose cost or state is not finite is never written. What needs the case and
the model (the decision box, the recorded cost re-evaluated) is checked by ``planning.problem.load_plan``.
"""

from __future__ import annotations

import math

import numpy as np

from mjdetumble.model.cases import CASE_SCHEMA
from mjdetumble.model.params import JOINT_NAMES
from mjdetumble.model.schema import Field, SchemaError, Table
from mjdetumble.planning.cost import FAILED_COST
from mjdetumble.planning.trajectory import FAMILY, N_VARS

# RK4 steps per maneuver at least: rollout_dt <= duration / ROLLOUT_MIN_STEPS. On Case 1's shipped plan the
# final principal rates at T/30 (2 s) differ from a 0.05 s rollout by 2e-4 relative, at T/15 by 3e-3, at T/6
# by 8e-2; one step (plan.py --dt 100) gives a meaningless J of 1.6e-23. Case 2 already fails at T/30 (its
# planner reports it), so the bound only refuses steps that cannot resolve the trajectory at all.
ROLLOUT_MIN_STEPS = 30
_N_SEL = 8  # prescribed joints
_CASE_DURATION = CASE_SCHEMA.field("duration")  # a plan's duration is its case's: the case schema's bounds
_CASE_RANGE = CASE_SCHEMA.field("range_deg")  # and its range at least the case schema's smallest
# The planners a plan file may name (the keys of planning.optimizers.METHODS; not imported here, so that reading a
# plan does not load the optimizers; tests/test_plan_validity.py checks they agree)
PLAN_METHODS = ("gn", "pso")
# The statuses a plan file may record: the planners' (optimizers.Status values) and finish_plan's "evaluated" (a plan
# only evaluated); "" for files that record none
PLAN_STATUSES = ("goal reached", "budget exhausted", "no further progress", "over the torque limit", "evaluated", "")
OMEGA_DEG_RTOL = 1e-12  # omega_s_deg_s vs degrees(omega_s) (the writer computes one from the other)
_TORQUE = 1e6  # (N m) the case schema's largest joint-torque limit
_NULLABLE = ("decision", "family", "family_digest", "torque_limit_nm", "peak_torque_nm", "peak_torque_per_joint_nm",
             "peak_torque_joint", "peak_torque_time_s", "start_torque_nm", "torque_check_dt", "omega_s_deg_s",
             "torque_transient_s", "checksum")

FAMILY_SCHEMA = Table("family", (
    Field("family", "string", "", f"the family's name (`{FAMILY}`)"),
    Field("duration", "number", "s", "T of the family (a re-plan's continuation: the time left)", low=0, high=3600,
          low_open=True),
    Field("start_term_s", "number", "s", "t_b, the start term's length (0: none), at most `duration`", low=0, high=3600),
    Field("center", "numbers", "rad", "c_i, the range's centres", length=_N_SEL, low=-2 * math.pi, high=2 * math.pi),
    Field("amplitude", "numbers", "rad", "A_i, the half-ranges (the case's range_deg)", length=_N_SEL, low=0,
          high=math.pi / 2, low_open=True),
    Field("a0", "numbers", "", "a_i0 = P_i(0) (asin of the start's place in the range; a blended continuation's "
          "keeps the running plan's branch)", length=_N_SEL, low=-2 * math.pi, high=2 * math.pi),
    Field("a1", "numbers", "", "a_i1 = T P_i'(0)", length=_N_SEL),
    Field("a2", "numbers", "", "a_i2 = T^2 P_i''(0) / 2 (zero with a start term)", length=_N_SEL),
    Field("start_b", "numbers", "1/s^2", "b_i, the start term's P''(0) (zero without one)", length=_N_SEL),
    Field("start_p", "numbers", "rad", "p_i, the start term's P(0) (a blended continuation's; absent: zero)", None,
          length=_N_SEL),
    Field("start_v", "numbers", "1/s", "v_i, the start term's P'(0) (a blended continuation's or a brake's; absent: zero)",
          None, length=_N_SEL),
    Field("fine_window_s", "number", "s", "the first seconds the rollout resolves with finer steps (a brake's start "
          "term; absent: none)", None, low=0, high=3600),
), doc="`family`: the trajectory family the plan was made in (`JointTrajectories.spec()`, docs/planning.md).")

DECISION_SCHEMA = Table("decision", (
    Field("a6", "numbers", "", "x[0:8], the coefficients a_i6", length=_N_SEL),
    Field("a7", "numbers", "", "x[8:16], the coefficients a_i7", length=_N_SEL),
    Field("p_f", "numbers", "rad", "x[16:24], P_i(1)", length=_N_SEL),
), doc="`decision`: `x` split for people; it must repeat `x` exactly.")

PLAN_SCHEMA = Table("plan file", (
    Field("format", "string", "", "`mjdetumble-plan/1`"),
    Field("version", "string", "", "the mjdetumble version that wrote it", ""),
    Field("case", "string", "", "the case's name"),
    Field("case_digest", "string", "", "the case's digest (a plan of another case is refused)"),
    Field("model_digest", "string", "", "the model's digest (a plan of another model is refused)"),
    Field("method", "string", "", "the planner: " + ", ".join(f"`{m}`" for m in PLAN_METHODS)),
    Field("seed", "integer", "", "the planner's seed", low=0, high=2**64 - 1),
    Field("selected", "strings", "", "the 8 prescribed joints, in case order", length=_N_SEL),
    Field("duration", "number", "s", "the case's maneuver time (as in case files; equal to the case's when read for "
          "it)", low=_CASE_DURATION.low, high=_CASE_DURATION.high, low_open=_CASE_DURATION.low_open),
    Field("range_rad", "number", "rad", "the joint half-range the plan used: the case's range_deg in rad, or a wider "
          "one up to its max_range_deg (planning.capture); its family's largest amplitude; at least the case schema's "
          "smallest range", low=math.radians(_CASE_RANGE.low), high=math.pi / 2,
          low_open=_CASE_RANGE.low_open, high_open=True),
    Field("rollout_dt", "number", "s", f"RK4 step of the rollout the cost was evaluated with, at most duration / "
          f"{ROLLOUT_MIN_STEPS} (a coarser step cannot resolve the trajectory)", low=0, high=3600 / ROLLOUT_MIN_STEPS,
          low_open=True),
    Field("x", "numbers", "", "the decision vector (a_6, a_7, P(1)) of the 8 joints; inside the planning box "
          "(`PlanProblem.lower` / `upper`) when read for a case", length=N_VARS),
    Field("decision", "any-table", "", "`x` split (see its table below)", None),
    Field("theta_f", "numbers", "rad", "final angles of the selected joints (recomputed from `x` when read for a case)",
          length=_N_SEL, low=-4 * math.pi, high=4 * math.pi),
    Field("cost", "number", "", f"J of x at `rollout_dt` (J lies in [0, 1]; {FAILED_COST:g}: the closure turned "
          "singular); re-evaluated and compared (relative 1e-6) when read for a case", low=0, high=FAILED_COST),
    Field("omega_s", "numbers", "rad/s", "final base angular velocity in the final principal axes (of the rollout at "
          "`rollout_dt`; re-evaluated and compared when read for a case)", length=3),
    Field("omega_s_deg_s", "numbers", "deg/s", "the same in deg/s (must be `omega_s` in deg/s)", None, length=3),
    Field("wall_s", "number", "s", "planning wall time", low=0),
    Field("rollouts", "integer", "", "rollouts the planning used", low=0),
    Field("iterations", "integer", "", "planner iterations", 0, low=0),
    Field("status", "string", "", "the planner's status: " + ", ".join(f"`{v}`" for v in PLAN_STATUSES if v)
          + " (absent: none recorded)", ""),
    Field("message", "string", "", "the planner's message", ""),
    Field("history", "numbers", "", "best J after each iteration", [], low=0),
    Field("family", "any-table", "", "the trajectory family (see its table below); none: a plan from before "
          "families were recorded (refused by runs that check the family)", None),
    Field("family_digest", "string", "", "digest of `family` (must be it)", None),
    Field("torque_limit_nm", "numbers", "N m", "the selected joints' limits it was planned for (none: unlimited); a "
          "recomputed peak over it: not converged", None, length=_N_SEL, low=0, high=_TORQUE, low_open=True),
    Field("peak_torque_nm", "number", "N m", "predicted peak joint torque on the check grid (recomputed when read for a "
          "case)", None, low=0),
    Field("peak_torque_per_joint_nm", "numbers", "N m", "the same per selected joint", None, length=_N_SEL, low=0),
    Field("peak_torque_joint", "string", "", "the joint of the peak", None),
    Field("peak_torque_time_s", "number", "s", "the time of the peak", None, low=0),
    Field("start_torque_nm", "number", "N m", "predicted largest joint torque at t0", None, low=0),
    Field("torque_check_dt", "number", "s", "the check grid's step (`planning.torque.CHECK_DT`)", None, low=0, low_open=True),
    Field("torque_transient_s", "number", "s", "when the plan's torque transients end (planning.torque.transient_end; the "
          "tracker's fast start phase covers them; absent: the fixed start phase)", None, low=0, high=3600),
    Field("checksum", "string", "", "sha256 of the other fields (`planning.plan_file.content_checksum`, written by "
          "plan.py): an edited file no longer matches it and is refused", None),
), doc="A plan (`scripts/plan.py` writes it; `mjdetumble/planning/plans/*.json` are shipped).")

RULES = (
    "`format` is `mjdetumble-plan/1`; keys whose value is `null` count as absent (their default: none); an unknown key "
    "is refused.",
    "`decision`, if given, repeats `x` exactly (a6 = x[0:8], a7 = x[8:16], p_f = x[16:24]).",
    "`selected`: 8 distinct joints of H2..H15; `peak_torque_joint`, if given, one of them.",
    f"`rollout_dt` <= `duration` / {ROLLOUT_MIN_STEPS} (`mjdetumble.planning.plan_schema.ROLLOUT_MIN_STEPS`: at least "
    f"{ROLLOUT_MIN_STEPS} RK4 steps; at T/15 the final rates of Case 1's plan err by 3e-3, one step gives a "
    "meaningless J). `plan.py --dt` has the same bound.",
    "`method` is a planner's (" + ", ".join(f"`{m}`" for m in PLAN_METHODS) + "), `status` a planner's or "
    "`evaluated`; `omega_s_deg_s` is `omega_s` in deg/s (relative 1e-12); `family_digest` is the digest of `family` "
    "(`planning.family.family_digest`), `range_rad` its largest `amplitude` (relative 1e-9).",
    "Read for a case (`load_plan(..., case=)`): the case digest matches, and `case`, `selected` (in order) and "
    "`duration` are the case's; `range_rad` is not beyond the case's widest range (`range_deg`, `max_range_deg`).",
    "Read for a case and model (`load_plan(..., case=, model=)`): the model digest matches, the family is the "
    "run's (`family`: the family the case allows, `planning.family.plan_family`), `x` lies inside the planning box "
    "(`PlanProblem.lower` / `upper`: |a_6|, |a_7| <= 30, |P(1)| <= pi), and every result is recomputed from `x` and "
    "compared (`planning.problem.check_recorded_cost`, `check_recorded_torques`): `cost` and `omega_s` by one rollout "
    "at `rollout_dt` (J to a relative 1e-6, 1e-15 absolute; each omega_s component in magnitude, the axes' signs "
    "being the eigensolver's, to a relative 1e-6 plus 1e-9 of |omega_s|), `theta_f` by the family (1e-12 rad). The "
    "torques are covered by `checksum` (after the checks above, a file whose fields do not match it is refused as "
    "edited; it detects edits, not a forgery that recomputes it: plan files are not signed); a file without one has "
    "them recomputed by one rollout on the check grid "
    "(`torque_check_dt` must be `planning.torque.CHECK_DT`, 0.05 s): `peak_torque_nm`, `peak_torque_per_joint_nm`, "
    "`start_torque_nm` to a relative 1e-6 plus 1e-6 N m, `peak_torque_joint` and `peak_torque_time_s` where the "
    "recomputed profile peaks, `torque_transient_s` within one check step of `planning.torque.transient_end` (a plan "
    "that records no torques, from before they were recorded, passes: the tracker computes its profile itself).",
    "Not recomputable, so checked by the schema only (type, range) and entering no computation: `version`, `seed`, "
    "`wall_s`, `rollouts`, `iterations`, `message`, `history` (drawn in plan.py's history figure only); "
    "`torque_limit_nm` is the limit the plan was made for (plan.py `--torque-limit`): the run checks the recomputed "
    "peaks against its own case's `[limits]` (the tracker).",
    "A run (`planning.problem.resolve_plan`: track, robustness, fuel, the env) also refuses a plan that did not "
    "converge (`planning.plan_file.missed_target`): J at or above the case's `[pso].goal`, a recomputed peak over "
    "`torque_limit_nm` or the status `over the torque limit`, a range beyond the case's widest. `plan.py` writes such "
    "a plan only as `<out stem>.unconverged.json` and exits 3.",
    "A plan whose cost or state is not finite, or that breaks any rule here, is never written (`save_plan`).",
)


def check_rollout_dt(dt: float, duration: float) -> str | None:
    """Why a rollout step cannot resolve a maneuver of ``duration`` s (None if it can): not in (0, duration / 30]."""
    if not (math.isfinite(dt) and dt > 0):
        return f"must be a finite step > 0 s, got {dt!r}"
    if dt * ROLLOUT_MIN_STEPS > duration:
        return (f"{dt:g} s is more than duration / {ROLLOUT_MIN_STEPS} = {duration / ROLLOUT_MIN_STEPS:g} s: too coarse "
                f"to resolve the {duration:g} s trajectory (ROLLOUT_MIN_STEPS)")
    return None


def check_plan_data(d, *, where: str) -> dict:
    """Validate a plan file's content; return it with defaults filled in (absent optional keys: None).

    Args:
        d: the parsed JSON.
        where: the file, for messages (``plan file out/p.json``).

    Returns:
        The checked dict: every key of ``PLAN_SCHEMA``, ``family`` and ``decision`` checked by their tables.

    Raises:
        SchemaError: naming the file, the key path and the rule.
    """
    if not isinstance(d, dict):
        raise SchemaError(f"{where}: the file must hold a JSON object, got {type(d).__name__}")
    data = {k: v for k, v in d.items() if not (k in _NULLABLE and v is None) and not (k == "history" and v == [])}
    out = PLAN_SCHEMA.check(data, where=where)
    for key in _NULLABLE:
        out.setdefault(key, None)
    if out["family"] is not None:
        out["family"] = FAMILY_SCHEMA.check(out["family"], where=where, path="family")
    if out["decision"] is not None:
        dec = DECISION_SCHEMA.check(out["decision"], where=where, path="decision")
        if dec["a6"] + dec["a7"] + dec["p_f"] != out["x"]:
            raise SchemaError(f"{where}: 'decision' does not repeat 'x' (a6, a7, p_f = x[0:8], x[8:16], x[16:24]): "
                              "one of them was edited")
        out["decision"] = dec
    sel = out["selected"]
    bad = [s for s in sel if s not in JOINT_NAMES]
    if bad or len(set(sel)) != len(sel):
        why = f"unknown joint {bad[0]!r}" if bad else "a joint is repeated"
        raise SchemaError(f"{where}: 'selected' must hold 8 distinct joints of {JOINT_NAMES[0]}..{JOINT_NAMES[-1]}: {why}")
    why = check_rollout_dt(out["rollout_dt"], out["duration"])
    if why:
        raise SchemaError(f"{where}: 'rollout_dt' {why}")
    if out["method"] not in PLAN_METHODS:
        raise SchemaError(f"{where}: 'method' must be one of {list(PLAN_METHODS)}, got {out['method']!r}")
    if out["status"] not in PLAN_STATUSES:
        raise SchemaError(f"{where}: 'status' must be one of {[v for v in PLAN_STATUSES if v]} (or absent), "
                          f"got {out['status']!r}")
    if out["omega_s_deg_s"] is not None:
        want = np.degrees(np.asarray(out["omega_s"], float))
        if not np.allclose(out["omega_s_deg_s"], want, rtol=OMEGA_DEG_RTOL, atol=0.0):
            raise SchemaError(f"{where}: 'omega_s_deg_s' {out['omega_s_deg_s']} is not 'omega_s' in deg/s "
                              f"({want.tolist()}): one of them was edited")
    if out["peak_torque_joint"] is not None and out["peak_torque_joint"] not in sel:
        raise SchemaError(f"{where}: 'peak_torque_joint' {out['peak_torque_joint']!r} is not one of the selected joints")
    return out
