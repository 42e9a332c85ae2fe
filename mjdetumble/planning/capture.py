"""Planning the captures users bring: the hold test first, then the family and the range the capture needs.

``plan_capture`` is what ``scripts/plan.py`` runs for a case whose ``[trajectory].start`` is ``"auto"``
(every capture ``scripts/captures.py`` writes) and ``scripts/plan_suite.py`` for each capture:

1. **Hold test** (``planning.hold``): a capture that no brake holds is refused at once, in the category
   the test found (``singular at capture`` or ``torque limit``): no trajectory can begin without
   taking the capture's rates out of the joints.
2. **Attempts**, cheapest first, in blocks: the first block has, for each range of the ladder (the case's
   ``range_deg``, then multiples of it up to the maximum range, ``CaptureOptions.range_factors``), the brake
   family at the hold test's brake time, and at the widest range the natural start too; later blocks retry
   the ladder with slower brakes that also hold. Each block runs in two passes: first every
   point's quick screen (the local start pool: if none of its trajectories stays regular, the point is
   skipped) and Gauss-Newton from the gentle starts; then, where the gentle starts came within
   ``widen_above`` of the goal (and always at the widest range), Gauss-Newton from the wide starts. The
   first plan that reaches the goal within the torque limit is the result: the smallest range reached by
   the cheapest pass that reaches it (a wider range found by gentle starts wins over a narrower one that
   only the wide starts would reach: on the capture suite that halves the plan time of Case 1's
   range-limited captures, docs/planning.md, "Captures"). A plan that reaches the goal through an
   ill-conditioned chain is refined with the conditioning hinge first (``_recondition``) and refused only
   if that fails.
3. **The last resort**: when every block failed, the points that came closest get new wide and uniform starts
   (other seeds) for ``CaptureOptions.persist_s``.
4. **Failure categories** (``FAILURE_CATEGORIES``), one line each: ``singular at capture`` and
   ``torque limit`` (from the hold test, or: a plan reached the goal only above the torque limit),
   ``unreachable within the maximum range`` (every attempt ended above the goal, or reached it only through
   ill-conditioned configurations: ``CaptureOptions.min_sigma_ratio``),
   ``time budget`` (``CaptureOptions.budget_s`` ran out first).

The order of the starts and the ladder were chosen by measurement on the capture suite
(docs/planning.md, "Captures").
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import initial_state
from mjdetumble.analytic.spin import principal_axes
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.model.rotations import quat_to_matrix
from mjdetumble.planning.cost import FAILED_COST
from mjdetumble.planning.family import case_family, family_choices
from mjdetumble.planning.hold import BRAKE_TIMES, SINGULAR, TORQUE, HoldResult, brake_trial, hold_test, sigma_ratios
from mjdetumble.planning.optimizers import Status, method_options
from mjdetumble.planning.optimizers.restarts import start_pool
from mjdetumble.planning.plan_file import Plan
from mjdetumble.planning.problem import ROLLOUT_DT, PlanProblem, finish_plan, plan, planned_motion
from mjdetumble.planning.torque import selected_limit

BUDGET_MAX_S = 3600.0  # (Seconds) the largest search budget: an hour per capture is a unit typo, not a search
UNREACHABLE = "unreachable within the maximum range"
BUDGET = "time budget"
PERSIST_SEED_STEP = 1000  # the last resort's round k plans with seed + k * this (its pools: new starts)
FAILURE_CATEGORIES = (SINGULAR, UNREACHABLE, TORQUE, BUDGET)


@dataclasses.dataclass(frozen=True)
class CaptureOptions:
    """How ``plan_capture`` searches (the widest range is the case's: ``Case.widest_range_rad``).

    Attributes:
        budget_s: wall time for the whole search, s (then: ``time budget``).
        range_factors: the ladder, multiples of the case's range_deg (capped at the maximum, which is always tried).
        starts: the families tried, in order: the first at every range, the others at the widest only.
        max_iter: Gauss-Newton iterations per attempt.
        restarts, wide_restarts, global_restarts: starts per attempt from the local, wide and uniform pools
            below the widest range.
        final_wide_restarts, final_global_restarts: the same at the widest range (the last chance).
        skip_below: ranges below this share of the capture's momentum-to-major-axis angle
            (``momentum_axis_angle``) are not tried: the issue's measurement at +-15 deg (every success at an
            angle <= 15 deg, every failure >= 31 deg) and the suite's (docs/planning.md, "Captures").
        min_sigma_ratio: a plan whose remaining joints' closure block falls below this conditioning anywhere
            (``plan_conditioning``) is refused and the search goes on (0: no check). Measured on the suite
            (docs/planning.md, "Captures"): a plan at 5.2e-3 went unstable in MuJoCo; one at 1.5e-2 tracked to a
            final transverse fraction of 7.8e-7 (but 1.3e-4 deg/s of tracking error); with 0.02 seed 0 lost
            that capture (28 of 32 planned). The paper's cases start at 0.12 and 0.040.
        recondition: an ill-conditioned plan that reached the goal is refined by Gauss-Newton with the
            conditioning hinge at this multiple of ``min_sigma_ratio`` (``PlanProblem.conditioning_target``;
            the torque hinge at the limit too) before the search goes on (0: refused outright).
        more_brakes: after the first block, slower brakes that hold to try the ladder with again (``_blocks``).
        persist_s: when every block failed, the ``persist_points`` points that came closest to the goal get the
            widest range's wide and uniform starts again, with other seeds, for up to this long, s (within
            ``budget_s``; 0: none). The search runs a few seconds on the suite's captures (the compiled rollout),
            so a failing capture can afford more starts; the suite's p95 target (30 s) bounds it.
        persist_points: how many of the closest points the last resort retries, round by round.
        widen_above: below the widest range, a gentle start that ends above this J goes to the next range at once
            (J 0.1-0.8 on the suite's range-limited captures; plans that converge pass 1e-2 within a few iterations).
        dt: the rollout step, s.
    """

    budget_s: float = 120.0
    range_factors: tuple[float, ...] = (1.0, 2.0, 4.0)
    starts: tuple[str, ...] = ("brake", "natural")
    max_iter: int = 80
    restarts: int = 1
    wide_restarts: int = 3
    global_restarts: int = 0
    final_wide_restarts: int = 10
    final_global_restarts: int = 2
    widen_above: float = 0.5
    skip_below: float = 0.5
    more_brakes: int = 2
    min_sigma_ratio: float = 0.01
    recondition: float = 2.0
    persist_s: float = 20.0
    persist_points: int = 3
    dt: float = ROLLOUT_DT

    def validate(self) -> None:
        """Refuse options that cannot run (ValueError naming the option)."""
        if not (math.isfinite(self.budget_s) and 0 < self.budget_s <= BUDGET_MAX_S):
            raise ValueError(f"budget_s must lie in (0, {BUDGET_MAX_S:g}] s, got {self.budget_s}")
        if not self.range_factors or any(not (f >= 1) for f in self.range_factors):
            raise ValueError(f"range_factors must be >= 1, got {self.range_factors}")
        if not self.starts or any(s not in ("brake", "natural", "rest") for s in self.starts):
            raise ValueError(f"starts must name brake, natural or rest, got {self.starts}")
        if not (math.isfinite(self.persist_s) and 0 <= self.persist_s <= BUDGET_MAX_S):
            raise ValueError(f"persist_s must lie in [0, {BUDGET_MAX_S:g}] s, got {self.persist_s}")
        if isinstance(self.persist_points, bool) or not isinstance(self.persist_points, int) or self.persist_points < 1:
            raise ValueError(f"persist_points must be a positive integer, got {self.persist_points!r}")
        if not (math.isfinite(self.recondition) and (self.recondition == 0 or self.recondition >= 1)):
            raise ValueError(f"recondition must be 0 (off) or >= 1 (a multiple of min_sigma_ratio), got {self.recondition}")


@dataclasses.dataclass(frozen=True)
class Attempt:
    """One (range, start) tried: what it reached."""

    range_deg: float
    start: str
    start_term_s: float | None
    cost: float  # best J (FAILED_COST: every start singular)
    status: str  # the planner's status, or "skipped: ..." (the screen found no regular start)
    peak_torque_nm: float | None
    wall_s: float
    rollouts: int


@dataclasses.dataclass(frozen=True)
class CaptureOutcome:
    """The result of ``plan_capture``.

    Attributes:
        plan: the plan (J below the goal, within the torque limit), or None.
        category: "" on success, else one of FAILURE_CATEGORIES.
        message: one line for people.
        hold: the hold test's result.
        attempts: every attempt, in order.
        wall_s: the whole search, s.
    """

    plan: Plan | None
    category: str
    message: str
    hold: HoldResult
    attempts: tuple[Attempt, ...]
    wall_s: float
    momentum_axis_deg: float | None = None

    @property
    def success(self) -> bool:
        """Whether a plan was found."""
        return self.plan is not None

    def to_json(self) -> dict:
        """The outcome as JSON data (the suite's per-capture record, without the plan itself)."""
        p = self.plan
        best = min((a.cost for a in self.attempts), default=FAILED_COST)
        return {
            "success": self.success, "category": self.category, "message": self.message, "wall_s": self.wall_s,
            "cost": p.cost if p else (best if math.isfinite(best) else FAILED_COST),
            "attempts": len(self.attempts), "range_deg": math.degrees(p.range_rad) if p else None,
            "start": family_choices(p.family)["start"] if p and p.family else None,
            "peak_torque_nm": p.peak_torque_nm if p else None, "rollouts": sum(a.rollouts for a in self.attempts),
            "momentum_axis_deg": self.momentum_axis_deg,
            "hold": self.hold.to_json(), "tried": [dataclasses.asdict(a) for a in self.attempts],
        }


class _OutOfTime(Exception):
    """The budget ran out inside an attempt."""


def plan_conditioning(problem: PlanProblem, x: np.ndarray, *, dt: float = 0.1) -> float:
    """The smallest sigma_min / sigma_max of the remaining joints' closure block along a plan (first-order, step dt)."""
    motion = planned_motion(problem, x, dt=dt)
    return float(sigma_ratios(problem.model, motion.theta, problem.case.remaining).min())


def momentum_axis_angle(model: Model, state) -> float:
    """The angle between the angular momentum and the locked system's major principal axis at capture, deg (0..90).

    A uniaxial end needs the major axis along the momentum: the maneuver must turn the system's
    principal frame by about this much relative to the momentum.
    """
    inertia, _ = K.locked_inertia(model, K.forward(model, state.theta))
    p1 = quat_to_matrix(state.base_quat) @ principal_axes(inertia)[1][:, 0]
    L = np.asarray(state.momentum[3:], float)
    return math.degrees(math.acos(min(1.0, abs(float(p1 @ L)) / float(np.linalg.norm(L)))))


def range_ladder(range_deg: float, max_range_deg: float, factors: tuple[float, ...]) -> list[float]:
    """The ranges tried, deg: range_deg times each factor below the maximum, then the maximum (ascending, distinct)."""
    out = sorted({round(range_deg * f, 9) for f in factors if range_deg * f < max_range_deg} | {float(max_range_deg)})
    return [r for r in out if r >= range_deg] or [float(range_deg)]


def _until(deadline: float) -> Callable[[int, float, int], None]:
    """A planner's progress callback that stops it (``_OutOfTime``) once ``deadline`` (perf_counter s) has passed."""

    def check_time(_it, _best, _evals):
        if time.perf_counter() > deadline:
            raise _OutOfTime

    return check_time


def _attempt(problem: PlanProblem, *, seed: int, max_iter: int, deadline: float, **restarts) -> Plan:
    """One Gauss-Newton run over the given restart stages, stopped (``_OutOfTime``) at the deadline."""
    return plan(problem, method="gn", seed=seed, progress=_until(deadline),
                **method_options("gn", max_iter=max_iter, **restarts))


def _recondition(problem: PlanProblem, p: Plan, options: CaptureOptions, *, seed: int, deadline: float) -> Plan:
    """An ill-conditioned plan refined: the conditioning hinge (and the torque hinge), then the torque check.

    Gauss-Newton goes on from ``p.x`` with ``PlanProblem.conditioning_target`` at ``options.recondition`` times
    ``options.min_sigma_ratio`` and the torque hinge at the limit's margin (``limits.MARGIN``); then
    ``limits.enforce``. Returns the plan made of the result (its J without the hinges).
    """
    from mjdetumble.planning.limits import MARGIN, enforce, refine_options
    from mjdetumble.planning.optimizers import minimize

    check_time = _until(deadline)
    t0, r0 = time.perf_counter(), problem.rollouts
    gn = refine_options(method_options("gn", max_iter=options.max_iter))
    problem.conditioning_target = options.recondition * options.min_sigma_ratio
    problem.torque_target = None if problem.torque_limit is None else problem.torque_limit * MARGIN
    try:
        res = minimize(problem.optimizer_problem(seed=seed), method="gn", options=gn, init=p.x, progress=check_time)
    finally:
        problem.conditioning_target = problem.torque_target = None
    J = float(problem.cost(res.x[None])[0])
    goal = float(problem.case.pso["goal"])
    res = dataclasses.replace(res, cost=J, status=Status.GOAL if J < goal else res.status)
    res, profile = enforce(problem, res, seed=seed, options=gn, progress=check_time)
    return finish_plan(problem, res.x, method="gn", seed=seed, wall_s=time.perf_counter() - t0,
                       rollouts=problem.rollouts - r0, result=res, profile=profile)


def _blocks(model, case, state, hold: HoldResult, ladder: list[float], options: CaptureOptions, torque_limit):
    """The attempt points, in blocks: each a list of (range deg, start, brake time or None, at the widest range).

    The first block: every range of the ladder with the hold test's planning brake, and the other starts at the
    widest. Then, for up to ``options.more_brakes`` slower brakes that also hold (checked here, as the hold test
    does), the ladder again: on the suite's Case 2 captures a slower brake leaves the maneuver the torque it needs.
    (Slowest first was tried: seed 0's capture 6 planned in 58 s instead of 97 s, seed 1's capture 12 ran out of
    time instead of planning at 6 s; dropped.)
    Blocks are generated lazily (a slower brake's trial is rolled out only if the search gets that far).
    """
    first = []
    for r in ladder:
        final = r == ladder[-1]
        for start in options.starts if final else options.starts[:1]:
            first.append((r, start, (hold.plan_brake_s if start == "brake" else None), final))
    yield first
    if "brake" not in options.starts or not options.more_brakes:
        return
    limit = selected_limit(case, torque_limit)
    tried = {t.brake_s: t for t in hold.trials}  # the hold test's trials are not rolled out again
    found = 0
    for tb in (t for t in BRAKE_TIMES if hold.plan_brake_s < t < case.duration):
        tr = tried.get(tb) or brake_trial(model, case, state, tb, limit=limit)
        if not (tr.regular and tr.within_limit):
            continue
        found += 1
        yield [(r, "brake", tb, False) for r in ladder]
        if found >= options.more_brakes:
            return


def plan_capture(
    model: Model,
    case: Case,
    *,
    seed: int = 0,
    options: CaptureOptions = CaptureOptions(),
    torque_limit: str | float | np.ndarray | None = "case",
    progress: Callable[[str], None] | None = None,
) -> CaptureOutcome:
    """Plan a capture (module docstring): hold test, then attempts over starts and ranges within the budget.

    Args:
        model: the physical model.
        case: the capture.
        seed: the planner's seed.
        options: the search (``CaptureOptions``).
        torque_limit: as ``PlanProblem``'s.
        progress: optional callback with one line per step (hold test, attempt started, attempt ended).

    Returns:
        The CaptureOutcome (the plan, or the failure category with its one line).
    """
    options.validate()
    say = progress or (lambda _line: None)
    t0 = time.perf_counter()
    deadline = t0 + options.budget_s
    state = initial_state(model, case)
    top = math.degrees(case.widest_range_rad)  # the case's: a plan made wider would not load with its case file
    hold = hold_test(model, case, state, torque_limit=torque_limit)
    angle = momentum_axis_angle(model, state)
    say(hold.message)
    attempts: list[Attempt] = []

    def done(p, category, message):
        return CaptureOutcome(p, category, message, hold, tuple(attempts), time.perf_counter() - t0, angle)

    def out_of_time(r):
        return done(None, BUDGET, f"{BUDGET}: {options.budget_s:g} s spent after {len(attempts)} attempt(s) "
                    f"up to +-{r:g} deg; best J = {min(a.cost for a in attempts):.2e}")

    if not hold.holdable:
        return done(None, hold.category, hold.message)
    full = range_ladder(round(math.degrees(case.range_rad), 9), round(top, 9), options.range_factors)
    ladder = [r for r in full if r >= options.skip_below * angle] or full[-1:]
    if len(ladder) < len(full):
        say(f"  momentum {angle:.0f} deg from the major axis: ranges below {options.skip_below * angle:.0f} deg skipped")
    over_limit = ill = None
    goal = float(case.pso["goal"])

    def stages(final: bool) -> list[dict]:
        """The restart stages of one point: the gentle starts alone, then the wide (and uniform) ones."""
        out = [dict(restarts=options.restarts, wide_restarts=0, global_restarts=0)]
        wide = options.final_wide_restarts if final else options.wide_restarts
        glob = options.final_global_restarts if final else options.global_restarts
        return out + ([dict(restarts=0, wide_restarts=wide, global_restarts=glob)] if wide or glob else [])

    reached: dict[tuple, tuple[float, PlanProblem]] = {}  # every point Gauss-Newton ran: its best J, its problem

    def run(point, problem, stage: dict, *, run_seed: int, stop: float, label: str, rollouts0: int, ts: float):
        """One attempt at a point, judged: the outcome if it planned, "stop" when ``stop`` passed, else None.

        ``ts`` and ``rollouts0``: where the attempt's recorded time and rollouts start (the gentle pass's include
        its point's start-pool screen).
        """
        nonlocal over_limit, ill
        r, start, tb, _final = point
        try:
            p = _attempt(problem, seed=run_seed, max_iter=options.max_iter, deadline=stop, **stage)
        except _OutOfTime:
            attempts.append(Attempt(r, start, tb, FAILED_COST, "out of time", None, time.perf_counter() - ts,
                                    problem.rollouts - rollouts0))
            return "stop"
        attempts.append(Attempt(r, start, tb, p.cost, p.status, p.peak_torque_nm, time.perf_counter() - ts,
                                problem.rollouts - rollouts0))
        reached[point] = (min(p.cost, reached.get(point, (FAILED_COST,))[0]), problem)
        say(f"  {start} +-{r:g} deg{label}: J = {p.cost:.2e} ({p.status}, {attempts[-1].wall_s:.1f} s)")
        if p.cost < goal and p.feasible and options.min_sigma_ratio > 0:
            ratio = plan_conditioning(problem, p.x)
            if ratio < options.min_sigma_ratio:  # the chain passes too close to a singular configuration
                attempts[-1] = dataclasses.replace(attempts[-1], status=f"ill-conditioned: sigma ratio {ratio:.1e}")
                say(f"  ... refused: the closure block's conditioning falls to {ratio:.1e} < {options.min_sigma_ratio:g}")
            if ratio < options.min_sigma_ratio and options.recondition > 0:  # steer the plan away from it
                ts, r0 = time.perf_counter(), problem.rollouts
                try:
                    q = _recondition(problem, p, options, seed=run_seed, deadline=stop)
                except _OutOfTime:
                    attempts.append(Attempt(r, start, tb, FAILED_COST, "reconditioning: out of time", None,
                                            time.perf_counter() - ts, problem.rollouts - r0))
                    return "stop"
                q_ratio = plan_conditioning(problem, q.x) if q.cost < goal and q.feasible else 0.0
                attempts.append(Attempt(r, start, tb, q.cost, f"reconditioned: {q.status}, sigma ratio {q_ratio:.1e}",
                                        q.peak_torque_nm, time.perf_counter() - ts, problem.rollouts - r0))
                say(f"  ... reconditioned: J = {q.cost:.2e}, sigma ratio {q_ratio:.1e} ({attempts[-1].wall_s:.1f} s)")
                if q_ratio >= options.min_sigma_ratio:
                    p, ratio = q, q_ratio
                else:
                    ratio = max(ratio, q_ratio)
            if ratio < options.min_sigma_ratio:
                ill = ratio if ill is None else max(ill, ratio)
                return None
        if p.cost < goal and p.feasible:  # the plan file records the whole search's time and rollouts
            p = dataclasses.replace(p, wall_s=time.perf_counter() - t0, rollouts=sum(a.rollouts for a in attempts))
            return done(p, "", f"planned: J = {p.cost:.2e} at +-{r:g} deg, {start} start"
                        + (f" (brake {tb:g} s)" if tb else "") + f", peak torque {p.peak_torque_nm:.0f} N m")
        if p.cost < goal and p.status == Status.INFEASIBLE.value:
            over_limit = p
            reached.pop(point, None)  # reached only above the limit: no more starts here
        return None

    for block in _blocks(model, case, state, hold, ladder, options, torque_limit):
        # two passes over the block: every point's gentle starts first (cheap, and they find most plans), then the
        # wide starts where the gentle ones came close enough (or at the widest range)
        problems: dict[tuple, PlanProblem] = {}  # the points the gentle pass ran, for their wide stage
        for k in range(2):
            for point in block:
                r, start, tb, final = point
                if k == 0:
                    family = case_family(model, case, state, start=start, start_term=tb, range_rad=math.radians(r))
                    problem = PlanProblem(model, case, dt=options.dt, state=state, family=family, torque_limit=torque_limit)
                    ts = time.perf_counter()
                    _, J = start_pool(problem, seed=seed, size=12, kind="local")
                    if not np.any(J < FAILED_COST):
                        attempts.append(Attempt(r, start, tb, FAILED_COST, "skipped: no regular start in the local pool",
                                                None, time.perf_counter() - ts, problem.rollouts))
                        say(f"  {start} +-{r:g} deg: skipped (no regular start)")
                        continue
                    problems[point] = problem
                else:
                    ts = time.perf_counter()
                    if point not in problems or point not in reached or len(stages(final)) < 2:
                        continue
                    problem = problems[point]
                    if not final and options.widen_above < reached[point][0] < FAILED_COST:
                        continue  # far above the goal: the range is short (a singular gentle start says nothing)
                out = run(point, problem, stages(final)[k], run_seed=seed, stop=deadline, label=" (wide starts)" if k else "",
                          rollouts0=problem.rollouts if k else 0, ts=ts)
                if out == "stop" or (out is None and time.perf_counter() > deadline):
                    return out_of_time(r)
                if out is not None:
                    return out
    # the last resort: the closest points again, with the wide and uniform starts of other seeds, while time lasts
    stop = min(deadline, time.perf_counter() + options.persist_s)
    closest = sorted((v[0], i, point) for i, (point, v) in enumerate(reached.items()) if v[0] < FAILED_COST)
    if not (options.final_wide_restarts or options.final_global_restarts):
        closest = []  # no starts to draw anew
    for round_ in range(1, 1000):
        if not closest or time.perf_counter() > stop:
            break
        for _, _, point in closest[: options.persist_points]:
            if point not in reached:
                continue
            problem = reached[point][1]
            out = run(point, problem, dict(restarts=0, wide_restarts=options.final_wide_restarts,
                                           global_restarts=options.final_global_restarts),
                      run_seed=seed + PERSIST_SEED_STEP * round_, stop=stop, label=f" (last resort, round {round_})",
                      rollouts0=problem.rollouts, ts=time.perf_counter())
            if out is not None and out != "stop":  # a plan found, even one that finished after ``stop``
                return out
            if out == "stop" or time.perf_counter() > stop:
                break
    if over_limit is not None:  # (the last resort's time is extra: its end keeps the blocks' category)
        return done(None, TORQUE, f"{TORQUE}: the goal is reached only above the limit (peak "
                    f"{over_limit.peak_torque_nm:.0f} N m, at +-{math.degrees(over_limit.range_rad):g} deg)")
    best = min((a.cost for a in attempts), default=FAILED_COST)
    if ill is not None and best < goal:
        return done(None, UNREACHABLE, f"{UNREACHABLE}: the goal is reached only through ill-conditioned configurations "
                    f"(closure block sigma ratio {ill:.1e} at best < {options.min_sigma_ratio:g}) after {len(attempts)} "
                    f"attempt(s) up to +-{top:g} deg")
    return done(None, UNREACHABLE, f"{UNREACHABLE}: best J = {best:.2e} after {len(attempts)} attempt(s) up to "
                f"+-{top:g} deg")
