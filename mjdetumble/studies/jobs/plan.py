"""Job of scripts/plan.py: plan one case, write the plan file and its figures (``run(**options) -> exit code``)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import AUTO, START_MODES, CaseError, load_case, with_overrides
from mjdetumble.model.params import load_model
from mjdetumble.planning.capture import BUDGET_MAX_S, CaptureOptions, plan_capture
from mjdetumble.planning.family import case_family, describe
from mjdetumble.planning.hold import hold_test as run_hold_test
from mjdetumble.planning.optimizers import METHODS, Status, method_options
from mjdetumble.planning.optimizers.defaults import CLI_MAX_ITER
from mjdetumble.planning.plan_schema import check_rollout_dt
from mjdetumble.planning.problem import Plan, PlanError, PlannedMotion, PlanProblem, plan, planned_motion, save_plan
from mjdetumble.studies import figures as plots
from mjdetumble.studies.jobs.run_checks import InputError, check_dir, check_file, check_value
from mjdetumble.util import flags


def run(
    *,
    case: str = "1",
    case_file: str | Path | None = None,
    method: str = "gn",
    seed: int = 0,
    out: str | Path | None = None,
    max_iter: int | None = None,
    restarts: int = 1,
    wide_restarts: int = 20,
    global_restarts: int = 3,
    coarse_dt: float | str = "auto",
    dt: float = 0.5,
    duration: float | None = None,
    range_deg: float | None = None,
    figures: str | Path | None = None,
    no_figures: bool = False,
    start: str | None = None,
    start_term: float | None = None,
    torque_limit: float | None = None,
    budget: float = CaptureOptions.budget_s,
    hold_test: bool = False,
) -> int:
    """Plan a case (see scripts/plan.py for the options), print progress, write the plan JSON and figures.

    Every option is checked before any work (``check_options``), by the scripts' flag rules.

    Args:
        case: packaged case name or number (ignored when ``case_file`` is given).
        case_file: a case TOML file.
        method: planner name (``mjdetumble.planning.optimizers.METHODS``).
        seed: random seed, in [0, 2^64).
        out: plan file (default ``out/plans/<case>_<method>.json``); the figures go next to it.
        max_iter: iteration budget, a positive integer (default ``CLI_MAX_ITER[method]``: gn 80 per attempt, pso 300).
        restarts: gn: attempts from the local start pool (>= 0).
        wide_restarts: gn: then attempts from the wide pool (>= 0).
        global_restarts: gn: then attempts from the uniform pool (>= 0).
        coarse_dt: gn: ``"auto"``, a coarse rollout step in s, or 0 (no coarse stage).
        dt: rollout RK4 step, s, in (0, duration / ``plan_schema.ROLLOUT_MIN_STEPS``].
        duration: variant: another maneuver duration, s.
        range_deg: variant: another joint half-range, deg.
        figures: folder for the figures (default: next to the plan file).
        no_figures: skip the PNG figures.
        start: the trajectory family's start (``"natural"`` or ``"rest"``) instead of the case's
            ``[trajectory]`` one (a run tracks the plan only if its case names the same family).
        start_term: the natural start's start term, s, instead of the case's.
        torque_limit: one joint-torque limit for the selected joints, N m, instead of the case's
            ``[limits]`` (0: unlimited).
        budget: an ``auto`` start's search time, s (``planning.capture.CaptureOptions.budget_s``).
        hold_test: only run the hold test (``planning.hold``) and print its line.

    With ``start = "auto"`` (the case's ``[trajectory]`` or ``start``) the search of
    ``planning.capture.plan_capture`` runs (hold test, then brake and natural starts over the range
    ladder); a capture it cannot plan gets one line ``no plan: <category>: ...`` and nothing is written.

    Returns:
        0 if the plan reaches the case's goal within the torque limit, 3 if it reaches the goal but
        needs more torque than the limit, else 2; also 2 (with ``error: ...`` on stderr, nothing
        written) for options that cannot run, and for a plan the plan schema refuses (a non-finite
        cost or state: not written). With an ``auto`` start: 0 planned, 3 no plan (nothing written).
        With ``hold_test``: 0 holdable, 3 not.
    """
    try:
        c, problem, out, opts = _prepare(
            case=case, case_file=case_file, method=method, seed=seed, out=out, max_iter=max_iter, restarts=restarts,
            wide_restarts=wide_restarts, global_restarts=global_restarts, coarse_dt=coarse_dt, dt=dt, duration=duration,
            range_deg=range_deg, figures=figures, no_figures=no_figures, start=start, start_term=start_term,
            torque_limit=torque_limit,
        )
        check_value("--budget", budget, budget_flag)
    except (CaseError, PlanError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if hold_test:
        h = run_hold_test(problem.model, c, problem.state, torque_limit=problem.torque_limit)
        print(f"{c.name}: {h.message}")
        return 0 if h.holdable else 3
    if (start or c.trajectory.get("start")) == AUTO:
        if method != "gn":
            print("error: --method: the auto start plans with gn only", file=sys.stderr)
            return 2
        return _run_auto(c, problem, out, opts, seed=seed, budget=budget, figures=figures, no_figures=no_figures)
    t0 = time.perf_counter()

    def progress(it, best, evals):
        print(f"  iter {it:4d}  best J = {best:.3e}  rollouts {evals:6d}  {time.perf_counter() - t0:6.1f} s", flush=True)

    print(
        f"planning {c.name} ({', '.join(c.selected_names)} prescribed, ±{np.degrees(c.range_rad):.0f} deg, "
        f"{c.duration:g} s) with {method}, seed {seed}",
        flush=True,
    )
    p = plan(problem, method=method, seed=seed, progress=progress, **opts)
    try:
        save_plan(p, out)
    except PlanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _print_plan(p, out)
    if not no_figures:
        stem = (Path(figures) / f"plan_{c.name}") if figures else out.with_suffix("")
        plan_figures(p, planned_motion(problem, p.x), c.selected, stem)
        print(f"figures: {stem}_joints.png, {stem}_omega_s.png, {stem}_history.png")
    if p.cost >= float(c.pso["goal"]):
        return 2
    return 0 if p.status != Status.INFEASIBLE.value else 3


def _run_auto(c, problem, out: Path, opts: dict, *, seed, budget, figures, no_figures) -> int:
    """The auto start: ``plan_capture``'s search, its progress lines, the plan file and figures on success."""
    options = CaptureOptions(budget_s=float(budget), dt=problem.dt, max_iter=int(opts["max_iter"]))
    print(f"planning {c.name} ({', '.join(c.selected_names)} prescribed, ±{np.degrees(c.range_rad):g} deg up to "
          f"±{np.degrees(c.widest_range_rad):g}, {c.duration:g} s), auto start, seed {seed}", flush=True)
    res = plan_capture(problem.model, c, seed=seed, options=options, torque_limit=problem.torque_limit,
                       progress=lambda line: print(line, flush=True))
    if not res.success:
        print(f"no plan: {res.message} ({res.wall_s:.1f} s)", file=sys.stderr)
        return 3
    p = res.plan
    try:
        save_plan(p, out)
    except PlanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(res.message)
    _print_plan(p, out)
    if not no_figures:
        stem = (Path(figures) / f"plan_{c.name}") if figures else out.with_suffix("")
        fam = PlanProblem.for_plan(problem.model, c, p, state=problem.state)
        plan_figures(p, planned_motion(fam, p.x), c.selected, stem)
        print(f"figures: {stem}_joints.png, {stem}_omega_s.png, {stem}_history.png")
    return 0


def check_options(*, method, seed, max_iter, restarts, wide_restarts, global_restarts, coarse_dt, dt, start, start_term,
                  torque_limit, out, figures, no_figures) -> dict:
    """The options that need no case, checked by the scripts' flag rules, converted.

    Returns:
        The converted values by name (``coarse_dt``: ``"auto"``, a step in s, or None for no coarse stage).

    Raises:
        InputError: naming the option and the rule.
    """
    if method not in METHODS:
        raise InputError(f"--method: unknown planner {method!r}; choose from {sorted(METHODS)}")
    if start is not None and start not in START_MODES:
        raise InputError(f"--start: unknown start {start!r}; choose from {list(START_MODES)}")
    if start in ("rest", AUTO) and start_term is not None:
        raise InputError(f"--start-term: the start term belongs to the natural and brake starts, not to --start {start}")
    if figures is not None and no_figures:
        raise InputError("--figures: given with --no-figures")
    v = dict(seed=check_value("--seed", seed, flags.seed), dt=check_value("--dt", dt, flags.positive_float),
             coarse_dt=coarse_step_option(coarse_dt))
    v["max_iter"] = None if max_iter is None else check_value("--max-iter", max_iter, flags.positive_int)
    for name, n in (("restarts", restarts), ("wide_restarts", wide_restarts), ("global_restarts", global_restarts)):
        v[name] = check_value("--" + name.replace("_", "-"), n, flags.nonnegative_int)
    v["start_term"] = None if start_term is None else check_value("--start-term", start_term, flags.positive_float)
    v["torque_limit"] = None if torque_limit is None else check_value("--torque-limit", torque_limit, torque_limit_flag)
    v["out"] = None if out is None else check_file("--out", out)
    v["figures"] = None if figures is None else check_dir("--figures", figures)
    return v


def coarse_step_option(text) -> str | float | None:
    """``--coarse-dt``: ``"auto"``, or a finite step >= 0 s (0: no coarse stage, returned as None).

    Raises:
        InputError: anything else.
    """
    if text == "auto":
        return "auto"
    try:
        x = flags.nonnegative_float(str(text))
    except argparse.ArgumentTypeError as exc:
        raise InputError(f"--coarse-dt: must be 'auto', 0 (no coarse stage) or a step in s; {exc}") from None
    return x if x > 0 else None


def coarse_dt_flag(text: str):
    """An argparse type for ``--coarse-dt``: ``auto`` or a finite number of seconds >= 0."""
    try:
        coarse_step_option(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--coarse-dt: ")) from None
    return text if text == "auto" else float(text)


budget_flag = flags.number(low=0, high=BUDGET_MAX_S, low_open=True)  # s; an auto start's search time
torque_limit_flag = flags.number(low=0, high=1e6)  # N m; 0: unlimited; the case schema's largest limit


def _prepare(*, case, case_file, method, seed, out, max_iter, restarts, wide_restarts, global_restarts, coarse_dt, dt,
             duration, range_deg, figures, no_figures, start, start_term, torque_limit):
    """(case, problem, plan file, planner options), every option checked before any work.

    Raises:
        CaseError, InputError, ValueError: an option that cannot run.
    """
    v = check_options(method=method, seed=seed, max_iter=max_iter, restarts=restarts, wide_restarts=wide_restarts,
                      global_restarts=global_restarts, coarse_dt=coarse_dt, dt=dt, start=start, start_term=start_term,
                      torque_limit=torque_limit, out=out, figures=figures, no_figures=no_figures)
    c = load_case(case_file if case_file else case)
    if duration is not None or range_deg is not None:
        c = with_overrides(c, duration=duration, range_deg=range_deg)
    why = check_rollout_dt(v["dt"], c.duration)
    if why:
        raise InputError(f"--dt: {why}")
    model = load_model()
    lim = v["torque_limit"]
    problem = PlanProblem(model, c, dt=v["dt"], torque_limit="case" if lim is None else (lim if lim > 0 else None))
    if start == AUTO:
        c = dataclasses.replace(c, trajectory={**c.trajectory, "start": AUTO})
    elif start is not None or start_term is not None:
        problem.family = case_family(model, c, problem.state, start=start, start_term=v["start_term"])
    plan_path = v["out"] or check_file("--out", Path("out/plans") / f"{c.name}_{method}.json")
    opts = method_options(method, max_iter=v["max_iter"] or CLI_MAX_ITER[method], restarts=v["restarts"],
                          wide_restarts=v["wide_restarts"], global_restarts=v["global_restarts"], coarse_dt=v["coarse_dt"])
    return c, problem, plan_path, opts


def _print_plan(p: Plan, out: Path) -> None:
    """The plan's summary lines."""
    print(p.message)
    print(f"J = {p.cost:.3e}; omega_s = {np.degrees(p.omega_s).round(5).tolist()} deg/s (principal axes, largest first)")
    lim = "unlimited" if p.torque_limit_nm is None else f"limit {max(p.torque_limit_nm):g} N m"
    print(
        f"torque: start {p.start_torque_nm:.3g} N m, peak {p.peak_torque_nm:.1f} N m ({p.peak_torque_joint} at "
        f"t = {p.peak_torque_time_s:.2f} s; {lim}); family {describe(p.family)}"
    )
    print(f"wall {p.wall_s:.1f} s, {p.rollouts} rollouts -> {out}")


def plan_figures(p: Plan, motion: PlannedMotion, selected: np.ndarray, stem: Path) -> None:
    """The plan's figures: ``<stem>_joints.png`` (paper Fig. 4), ``_omega_s.png`` (Fig. 5), ``_history.png``."""
    plots.joint_angles(
        motion.t, motion.theta, selected, Path(f"{stem}_joints.png"), title=f"{p.case}: joint angles ({p.method})"
    )
    plots.principal_rates(
        motion.t, motion.omega_s, Path(f"{stem}_omega_s.png"), title=f"{p.case}: base angular velocity, final principal axes"
    )
    plots.series(
        np.arange(len(p.history)), np.maximum(p.history, 1e-16), ["best J"], Path(f"{stem}_history.png"), ylabel="J", logy=True
    )
