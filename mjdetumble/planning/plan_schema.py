"""The schema of plan files (``mjdetumble-plan/1``): keys, strict types, ranges, and the cross-field rules.

``check_plan_data`` validates a plan file's parsed JSON on the shared ``model.schema`` machinery
(unknown keys refused with the nearest valid one, no bool for a number, no float for an integer,
finite numbers, fixed lengths), then the rules across fields: the decision table repeats ``x``,
the selected joints are 8 distinct joints, and the rollout step resolves the maneuver
(``ROLLOUT_MIN_STEPS``). ``planning.plan_file`` runs it on every plan it reads and on every plan
it writes, so a plan whose cost or state is not finite is never written. What needs the case and
the model (the decision box, the recorded cost re-evaluated) is checked by ``planning.problem.load_plan``.
"""

from __future__ import annotations

import math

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
_TORQUE = 1e6  # (N m) the case schema's largest joint-torque limit
_NULLABLE = ("decision", "family", "family_digest", "torque_limit_nm", "peak_torque_nm", "peak_torque_per_joint_nm",
             "peak_torque_joint", "peak_torque_time_s", "start_torque_nm", "torque_check_dt", "omega_s_deg_s",
             "torque_transient_s")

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
    Field("method", "string", "", "the planner (`gn`, `pso`)"),
    Field("seed", "integer", "", "the planner's seed", low=0, high=2**64 - 1),
    Field("selected", "strings", "", "the 8 prescribed joints, in case order", length=_N_SEL),
    Field("duration", "number", "s", "the case's maneuver time (as in case files)", low=0, high=3600, low_open=True),
    Field("range_rad", "number", "rad", "the joint half-range the plan used: the case's range_deg in rad, or a wider "
          "one up to its max_range_deg (planning.capture)", low=0, high=math.pi / 2,
          low_open=True, high_open=True),
    Field("rollout_dt", "number", "s", f"RK4 step of the rollout the cost was evaluated with, at most duration / "
          f"{ROLLOUT_MIN_STEPS} (a coarser step cannot resolve the trajectory)", low=0, high=3600 / ROLLOUT_MIN_STEPS,
          low_open=True),
    Field("x", "numbers", "", "the decision vector (a_6, a_7, P(1)) of the 8 joints; inside the planning box "
          "(`PlanProblem.lower` / `upper`) when read for a case", length=N_VARS),
    Field("decision", "any-table", "", "`x` split (see its table below)", None),
    Field("theta_f", "numbers", "rad", "final angles of the selected joints", length=_N_SEL, low=-4 * math.pi,
          high=4 * math.pi),
    Field("cost", "number", "", f"J of x at `rollout_dt` (J lies in [0, 1]; {FAILED_COST:g}: the closure turned "
          "singular); re-evaluated and compared (relative 1e-6) when read for a case", low=0, high=FAILED_COST),
    Field("omega_s", "numbers", "rad/s", "final base angular velocity in the final principal axes", length=3),
    Field("omega_s_deg_s", "numbers", "deg/s", "the same in deg/s", None, length=3),
    Field("wall_s", "number", "s", "planning wall time", low=0),
    Field("rollouts", "integer", "", "rollouts the planning used", low=0),
    Field("iterations", "integer", "", "planner iterations", 0, low=0),
    Field("status", "string", "", "the planner's status", ""),
    Field("message", "string", "", "the planner's message", ""),
    Field("history", "numbers", "", "best J after each iteration", [], low=0),
    Field("family", "any-table", "", "the trajectory family (see its table below); none: a plan from before "
          "families were recorded (refused by runs that check the family)", None),
    Field("family_digest", "string", "", "digest of `family`", None),
    Field("torque_limit_nm", "numbers", "N m", "the selected joints' limits it was planned for (none: unlimited)",
          None, length=_N_SEL, low=0, high=_TORQUE, low_open=True),
    Field("peak_torque_nm", "number", "N m", "predicted peak joint torque on the check grid", None, low=0),
    Field("peak_torque_per_joint_nm", "numbers", "N m", "the same per selected joint", None, length=_N_SEL, low=0),
    Field("peak_torque_joint", "string", "", "the joint of the peak", None),
    Field("peak_torque_time_s", "number", "s", "the time of the peak", None, low=0),
    Field("start_torque_nm", "number", "N m", "predicted largest joint torque at t0", None, low=0),
    Field("torque_check_dt", "number", "s", "the check grid's step", None, low=0, low_open=True),
    Field("torque_transient_s", "number", "s", "when the plan's torque transients end (planning.torque.transient_end; the "
          "tracker's fast start phase covers them; absent: the fixed start phase)", None, low=0, high=3600),
), doc="A plan (`scripts/plan.py` writes it; `mjdetumble/planning/plans/*.json` are shipped).")

RULES = (
    "`format` is `mjdetumble-plan/1`; keys whose value is `null` count as absent (their default: none).",
    "`decision`, if given, repeats `x` exactly (a6 = x[0:8], a7 = x[8:16], p_f = x[16:24]).",
    "`selected`: 8 distinct joints of H2..H15.",
    f"`rollout_dt` <= `duration` / {ROLLOUT_MIN_STEPS} (`mjdetumble.planning.plan_schema.ROLLOUT_MIN_STEPS`: at least "
    f"{ROLLOUT_MIN_STEPS} RK4 steps; at T/15 the final rates of Case 1's plan err by 3e-3, one step gives a "
    "meaningless J). `plan.py --dt` has the same bound.",
    "Read for a case and model (`load_plan(..., case=, model=)`): the case and model digests match, the family is the "
    "run's, `x` lies inside the planning box (`PlanProblem.lower` / `upper`: |a_6|, |a_7| <= 30, |P(1)| <= pi), and "
    "`cost` is re-evaluated by one rollout at `rollout_dt` and must agree to a relative 1e-6 (1e-15 absolute).",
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
    return out
