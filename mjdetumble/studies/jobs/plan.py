"""Job of scripts/plan.py: plan one case, write the plan file and its figures (``run(**options) -> exit code``).

A plan is written at ``--out`` only if it is a success (``plan_file.missed_target``: J below the case's goal,
within the torque limit it was planned for and the case's range; finite, or the plan schema refuses it); any
other plan is written only as ``<out stem>.unconverged.json`` (its figures with that stem) and the job returns
``util.exits.MISSED``, leaving a file at ``--out`` as it was.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import AUTO, CASE_SCHEMA, START_MODES, TRAJECTORY_SCHEMA, CaseError, case_for, with_overrides
from mjdetumble.model.params import load_model
from mjdetumble.planning.capture import BUDGET_MAX_S, CaptureOptions, plan_capture
from mjdetumble.planning.family import case_family, describe
from mjdetumble.planning.hold import hold_test as run_hold_test
from mjdetumble.planning.optimizers import METHODS, method_options
from mjdetumble.planning.optimizers.defaults import CLI_MAX_ITER, RestartOptions
from mjdetumble.planning.plan_file import UNCONVERGED_SUFFIX, Plan, PlanError, missed_target, save_plan, unconverged_path
from mjdetumble.planning.plan_schema import ROLLOUT_MIN_STEPS, check_rollout_dt
from mjdetumble.planning.problem import ROLLOUT_DT, PlannedMotion, PlanProblem, plan, planned_motion
from mjdetumble.studies import figures as plots
from mjdetumble.studies.jobs.options import DURATION, TORQUE_MAX, CaseFlags
from mjdetumble.studies.jobs.run_checks import InputError, check_file, parse_given, refuse_given
from mjdetumble.util import flags
from mjdetumble.util import options as opt
from mjdetumble.util.exits import BAD_INPUT, DONE, FAILED, MISSED

ITER_MAX = 100_000  # [choice] Gauss-Newton ends its attempts in 5-80 iterations; PSO's paper budget is 200
RESTARTS_MAX = 1000  # [choice] a Case 2 attempt costs 1-5 s: a thousand are about an hour
_R = RestartOptions()
_PLANNER = "Gauss-Newton restarts (planning.optimizers.defaults.RestartOptions)"


@dataclasses.dataclass(frozen=True)
class RestartFlags:
    """The Gauss-Newton planner's budget: iterations per attempt and attempts per start pool."""

    max_iter: int | None = opt.option(None, f"iteration budget of each attempt (default: gn {CLI_MAX_ITER['gn']} per attempt, "
                                  f"pso {CLI_MAX_ITER['pso']})", kind="int", low=0, low_open=True, high=ITER_MAX,
                                  why="attempts end in 5-80 iterations", group=_PLANNER)
    restarts: int = opt.option(_R.restarts, "gn: attempts from the local start pool", kind="int", low=0, high=RESTARTS_MAX,
                           why="a thousand attempts are about an hour", group=_PLANNER)
    wide_restarts: int = opt.option(_R.wide_restarts, "gn: then attempts from a pool over the central 30% of the box",
                                kind="int", low=0, high=RESTARTS_MAX, why="a thousand attempts are about an hour",
                                group=_PLANNER)
    global_restarts: int = opt.option(_R.global_restarts, "gn: then attempts from a uniform pool over the box", kind="int",
                                  low=0, high=RESTARTS_MAX, why="a thousand attempts are about an hour", group=_PLANNER)


@dataclasses.dataclass(frozen=True)
class CaptureFlags:
    """The auto start's search (``planning.capture``)."""

    budget: float = opt.option(CaptureOptions.budget_s, "auto start: wall time of a capture's whole search (then 'no plan: "
                           "time budget')", unit="s", low=0, low_open=True, high=BUDGET_MAX_S,
                           why="an hour per capture is a unit typo, not a search")


_RANGE = CASE_SCHEMA.field("range_deg")
_TERM = TRAJECTORY_SCHEMA.field("start_term_s")


def _coarse_dt(text) -> str | float:
    """An argparse type for ``--coarse-dt``: ``auto`` or a finite number of seconds >= 0 (0: no coarse stage)."""
    if str(text) == "auto":
        return "auto"
    try:
        return flags.nonnegative_float(str(text))
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"must be 'auto', 0 (no coarse stage) or a step in s; {exc}") from None


@dataclasses.dataclass(frozen=True)
class PlanJob(CaptureFlags, RestartFlags, CaseFlags):
    """The options of ``scripts/plan.py`` and ``run``."""

    method: str = opt.option("gn", "gn: multi-start Gauss-Newton; pso: the paper's PSO", kind="choice",
                             choices=tuple(sorted(METHODS)))
    seed: int = opt.option(0, "random seed", kind="seed")
    out: Path | None = opt.option(None, "plan file (default out/plans/<case>_<method>.json); figures go next to it; a plan "
                                  f"that misses the goal, the torque limit or the range goes only to <stem>{UNCONVERGED_SUFFIX} "
                                  "(exit 3)", kind="out_file")
    coarse_dt: object = opt.option("auto", "gn: rollout step of the coarse stage; 'auto' (4 or 2 times --dt, whichever "
                                   "agrees with the fine rollout at the start) or 0 (none: every rollout at --dt)",
                                   kind="text", unit="s", parse=_coarse_dt)
    dt: float = opt.option(ROLLOUT_DT, "rollout RK4 step, at most the duration / 30", unit="s", low=0, low_open=True,
                           high=DURATION.high / ROLLOUT_MIN_STEPS, why="30 steps of the longest maneuver")
    duration: float | None = opt.option(None, "variant: another maneuver duration (new case name and digest)", unit="s",
                                        low=DURATION.low, low_open=DURATION.low_open, high=DURATION.high,
                                        why="the case schema's: " + DURATION.doc)
    range_deg: float | None = opt.option(None, "variant: another joint half-range (new case name and digest)", unit="deg",
                                         low=_RANGE.low, low_open=_RANGE.low_open, high=_RANGE.high, high_open=True,
                                         why="the case schema's: " + _RANGE.doc)
    start: str | None = opt.option(None, "trajectory start instead of the case's [trajectory] one: natural (zero torque at "
                                   "capture), rest (the paper's theta_ddot(0) = 0), brake (the capture rates braked within "
                                   "--start-term s, then the polynomial from rest) or auto (hold test, then brake and natural "
                                   "starts over a widening range: the captures' default, docs/planning.md 'Captures'); a "
                                   "run tracks the plan only if its case allows the family", kind="choice",
                                   choices=START_MODES)
    start_term: float | None = opt.option(None, "the natural start's start term, or the brake time of --start brake "
                                          "(default: the case's)", unit="s", low=0, low_open=True, high=_TERM.high,
                                          why="the case schema's")
    hold_test: bool = opt.option(False, "only run the hold test (can a within-limit brake stop the joints on a regular "
                                 "chain?): exit 0 if holdable, 3 if not", kind="bool")
    torque_limit: float | None = opt.option(None, "joint-torque limit instead of the case's [limits] (0: unlimited)",
                                            unit="N m", low=0, high=TORQUE_MAX, why="the case schema's joint-torque bound")
    figures: Path | None = opt.option(None, "folder for the figures (default: next to the plan file)", kind="out_dir")
    no_figures: bool = opt.option(False, "skip the PNG figures", kind="bool")


OPTIONS = PlanJob  # the job's options, declared once (tests/test_options.py walks every job's)


_GN_ONLY = ("restarts", "wide_restarts", "global_restarts", "coarse_dt")


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/plan.py``: parse, refuse flags that cannot apply together, run."""
    ap = opt.parser(PlanJob, description)
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, _GN_ONLY, allowed=args.method == "gn", why="options of the Gauss-Newton planner, given with "
                 "--method pso")
    refuse_given(ap, given, ("start_term",), allowed=args.start not in ("rest", "auto"),
                 why="the start term belongs to the natural and brake starts")
    refuse_given(ap, given, ("figures",), allowed=not args.no_figures, why="given with --no-figures")
    refuse_given(ap, given, _PLANNING, allowed=not args.hold_test,
                 why="options of planning, given with --hold-test (it only runs the hold test and writes nothing)")
    return run(**vars(args))


# what --hold-test ignores (the case, its variants and the torque limit are what it tests)
_PLANNING = ("method", "seed", "out", "coarse_dt", "dt", "start", "start_term", "figures", "no_figures", "budget", "max_iter",
             "restarts", "wide_restarts", "global_restarts")


def run(**options) -> int:
    """Plan a case (see scripts/plan.py for the options), print progress, write the plan JSON and figures.

    Every option is checked before any work, by its flag's rule (``PlanJob``).

    Args:
        **options: ``PlanJob``'s fields (docs/inputs.md, "Command-line options"), each checked by its flag's rule;
            unknown names are a TypeError.

    With ``start = "auto"`` (the case's ``[trajectory]`` or ``start``) the search of
    ``planning.capture.plan_capture`` runs (hold test, then brake and natural starts over the range
    ladder); a capture it cannot plan gets one line ``no plan: <category>: ...`` and nothing is written.

    Returns:
        ``util.exits``: DONE (0) if the plan reaches the case's goal within the torque limit and the range: written
        at ``out``. MISSED (3) if it does not (``plan_file.missed_target``): written only as
        ``<out stem>.unconverged.json`` (``plan_file.unconverged_path``; its figures with that stem), one line on
        stderr saying why and where, nothing at ``out``. BAD_INPUT (2, ``error: ...`` on stderr, nothing written) for
        options that cannot run. FAILED (1, nothing written) for a plan the plan schema refuses (a non-finite state).
        With an ``auto`` start: DONE planned, MISSED no plan (nothing written). With ``hold_test``: DONE holdable,
        MISSED not.
    """
    try:
        o = opt.from_kwargs(PlanJob, options)
        c, problem, out, opts = _prepare(o)
    except (CaseError, PlanError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return BAD_INPUT
    method, seed, figures, no_figures, start = o.method, o.seed, o.figures, o.no_figures, o.start
    if o.hold_test:
        h = run_hold_test(problem.model, c, problem.state, torque_limit=problem.torque_limit)
        print(f"{c.name}: {h.message}")
        return DONE if h.holdable else MISSED
    if (start or c.trajectory.get("start")) == AUTO:
        if method != "gn":
            print("error: --method: the auto start plans with gn only", file=sys.stderr)
            return BAD_INPUT
        return _run_auto(c, problem, out, opts, seed=seed, budget=o.budget, figures=figures, no_figures=no_figures)
    t0 = time.perf_counter()

    def progress(it, best, evals):
        print(f"  iter {it:4d}  best J = {best:.3e}  rollouts {evals:6d}  {time.perf_counter() - t0:6.1f} s", flush=True)

    print(
        f"planning {c.name} ({', '.join(c.selected_names)} prescribed, ±{np.degrees(c.range_rad):.0f} deg, "
        f"{c.duration:g} s) with {method}, seed {seed}",
        flush=True,
    )
    p = plan(problem, method=method, seed=seed, progress=progress, **opts)
    return _write(p, c, problem, out, figures=figures, no_figures=no_figures)


def _write(p: Plan, c, problem: PlanProblem, out: Path, *, figures, no_figures) -> int:
    """Write a plan where its outcome says (``out``, or ``unconverged_path(out)`` if it missed), its figures; the exit code.

    ``problem``: the problem the plan was made in (its family draws the figures).
    """
    why = missed_target(p, c)
    dest = out if why is None else unconverged_path(out)
    try:
        save_plan(p, dest)
    except PlanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return FAILED
    _print_plan(p, dest)
    if not no_figures:
        stem = (Path(figures) / f"plan_{c.name}") if figures else dest.with_suffix("")
        if figures and why is not None:
            stem = stem.with_name(stem.name + UNCONVERGED_SUFFIX.removesuffix(".json"))
        plan_figures(p, planned_motion(problem, p.x), c.selected, stem)
        print(f"figures: {stem}_joints.png, {stem}_omega_s.png, {stem}_history.png")
    if why is not None:
        print(f"missed: {why}: the plan is written only as {dest}, not at {out}", file=sys.stderr)
        return MISSED
    return DONE


def _run_auto(c, problem, out: Path, opts: dict, *, seed, budget, figures, no_figures) -> int:
    """The auto start: ``plan_capture``'s search, its progress lines, the plan file and figures on success."""
    options = CaptureOptions(budget_s=float(budget), dt=problem.dt, max_iter=int(opts["max_iter"]))
    print(f"planning {c.name} ({', '.join(c.selected_names)} prescribed, ±{np.degrees(c.range_rad):g} deg up to "
          f"±{np.degrees(c.widest_range_rad):g}, {c.duration:g} s), auto start, seed {seed}", flush=True)
    res = plan_capture(problem.model, c, seed=seed, options=options, torque_limit=problem.torque_limit,
                       progress=lambda line: print(line, flush=True))
    if not res.success:
        print(f"no plan: {res.message} ({res.wall_s:.1f} s)", file=sys.stderr)
        return MISSED
    print(res.message)
    fam = PlanProblem.for_plan(problem.model, c, res.plan, state=problem.state)  # the family the search chose
    return _write(res.plan, c, fam, out, figures=figures, no_figures=no_figures)


def _prepare(o: PlanJob):
    """(case, problem, plan file, planner options), every option checked before any work.

    Raises:
        CaseError, InputError, ValueError: an option that cannot run.
    """
    if o.start in ("rest", AUTO) and o.start_term is not None:
        raise InputError(f"--start-term: the start term belongs to the natural and brake starts, not to --start {o.start}")
    if o.figures is not None and o.no_figures:
        raise InputError("--figures: given with --no-figures")
    start, start_term, method = o.start, o.start_term, o.method
    c = case_for(o.case, o.case_file)
    if o.duration is not None or o.range_deg is not None:
        c = with_overrides(c, duration=o.duration, range_deg=o.range_deg)
    why = check_rollout_dt(o.dt, c.duration)
    if why:
        raise InputError(f"--dt: {why}")
    if isinstance(o.coarse_dt, float) and o.coarse_dt > 0:
        why = check_rollout_dt(o.coarse_dt, c.duration)
        if why:
            raise InputError(f"--coarse-dt: {why}")
    if o.method == "gn" and o.restarts == o.wide_restarts == o.global_restarts == 0:
        raise InputError("--restarts, --wide-restarts, --global-restarts: all 0 leaves Gauss-Newton no start; give at "
                         "least one")
    model = load_model()
    lim = o.torque_limit
    problem = PlanProblem(model, c, dt=o.dt, torque_limit="case" if lim is None else (lim if lim > 0 else None))
    if start == AUTO:
        c = dataclasses.replace(c, trajectory={**c.trajectory, "start": AUTO})
    elif start is not None or start_term is not None:
        problem.family = case_family(model, c, problem.state, start=start, start_term=start_term)
    plan_path = o.out or check_file("--out", Path("out/plans") / f"{c.name}_{method}.json")
    if str(plan_path).endswith(UNCONVERGED_SUFFIX):
        raise InputError(f"--out: {plan_path}: names ending {UNCONVERGED_SUFFIX} are where plans that miss their target "
                         "go (plan.py writes them itself)")
    check_file("--out", unconverged_path(plan_path))  # where a plan that misses its target would go
    coarse = None if o.coarse_dt == 0 else o.coarse_dt  # 0: no coarse stage
    opts = method_options(method, max_iter=o.max_iter or CLI_MAX_ITER[method], restarts=o.restarts,
                          wide_restarts=o.wide_restarts, global_restarts=o.global_restarts, coarse_dt=coarse)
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
