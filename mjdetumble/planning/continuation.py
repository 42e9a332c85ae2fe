"""Re-planning a running maneuver: the continuation family at a switch, its warm start, and the re-plan.

At a switch time t_s of a maneuver planned in ``family`` (t0 = 0, tf = T), the rest of the maneuver
is planned again from the measured state, on another model, in the continuation family
(``JointTrajectories.from_initial`` with the ORIGINAL range centre, so the joints keep their
range, and the measured angle, rate and acceleration at its start: the join is smooth to the
second derivative, so the computed torque does not jump with the reference). The continuation's
duration is the time left, T - t_s.

The running plan itself is a member of the continuation family (up to the start values): its
phase polynomial P(tau), re-expanded in the continuation's normalised time tau' = (t - t_s) / (T -
t_s), is again of degree 7, with P'(1) = P''(1) = 0 and the same end value. ``warm_start`` returns
those re-expanded a_6, a_7 and p_f: Gauss-Newton starts from the running plan instead of a pool.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from mjdetumble.analytic.initial import InitialState
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.limits import enforce
from mjdetumble.planning.optimizers import OptResult, Status, minimize
from mjdetumble.planning.problem import ROLLOUT_DT, PlanProblem, case_options
from mjdetumble.planning.trajectory import JointTrajectories

REPLAN_GOAL = 1e-10  # J a re-plan aims at (the case files' 1e-8 is a transverse fraction of 1e-4: the target itself)
WARM_SPREADS = (0.02, 0.05, 0.1)  # [choice] perturbed warm starts tried before the pools, fractions of the box (Case 2)
# A re-plan whose remaining joints move faster than this times the warm start's may be refused (``rate_growth``);
# off by default: on Case 2 it refused plans that tracked well (0.40-0.48 rad/s against 0.16-0.18) and missed the one
# that diverged (0.27 against 0.35), docs/replanning.md.
RATE_GROWTH = None


def continuation(
    family: JointTrajectories, t_switch: float, *, theta: np.ndarray, theta_dot: np.ndarray, theta_ddot: np.ndarray,
    x: np.ndarray | None = None, blend: float = 0.0,
) -> JointTrajectories:
    """The continuation family of a maneuver at ``t_switch`` (its range kept, its start matched).

    Two forms (docs/replanning.md, "Re-plan"):

    * ``blend = 0``: the polynomial's a_0..a_2 are set by the measured angle, rate and acceleration
      (``JointTrajectories.from_initial``). The running plan is a member only if the measurement
      equals its reference: a tracking error in the acceleration moves a_2 = T'^2 P''(0) / 2, and
      with it the whole remaining path (T' = 40 s: an error of 0.05 rad/s^2 bends it by tenths of a
      radian), which is what stalled Case 2's re-plans.
    * ``blend > 0`` (needs the running plan ``x``): the polynomial's a_0..a_2 are the running plan's
      own, re-expanded at the switch, and the difference between the measured and the planned P,
      P' and P'' at the switch is carried by the start term over ``blend`` seconds. The running
      plan is then a member of the family exactly (``warm_start``), up to that short transient.

    Args:
        family: the running maneuver's family (t = 0 at its start).
        t_switch: the switch time, s, inside (start term, duration).
        theta: (8,) the selected joints' angles at the switch, rad.
        theta_dot: (8,) their rates, rad/s.
        theta_ddot: (8,) their accelerations, rad/s^2.
        x: (24,) the running plan's decision vector (needed with ``blend``).
        blend: the start term's length t_b, s (0: the first form), at most the time left.

    Returns:
        The family of the rest of the maneuver (t = 0 at the switch, duration T - t_switch).

    Raises:
        ValueError: a switch outside the maneuver or inside its start term, joints with different
            ranges, a blend without the plan or longer than the time left, or an angle outside the range.
    """
    amp = np.asarray(family.amplitude, float)
    if not np.allclose(amp, amp[0], rtol=0, atol=1e-15):
        raise ValueError("the continuation keeps one half-range for every joint; this family has several")
    if not (family.start_term <= t_switch < family.duration):
        raise ValueError(f"switch at {t_switch} s outside [{family.start_term}, {family.duration}) s of the maneuver")
    rest = family.duration - t_switch
    if blend <= 0:
        return JointTrajectories.from_initial(
            theta, theta_dot, half_range=float(amp[0]), duration=rest, theta_ddot0=theta_ddot, center=family.center,
        )
    if x is None:
        raise ValueError("a blended continuation needs the running plan's decision vector x")
    if not (blend <= rest):
        raise ValueError(f"the blend ({blend} s) must not be longer than the time left ({rest} s)")
    b = _reexpanded(family, x, t_switch)  # the running plan's P in tau' = (t - t_switch) / rest
    ratio = (np.asarray(theta, float) - family.center) / amp
    if np.any(np.abs(ratio) >= 1.0 - 1e-9):
        raise ValueError(f"the angles must lie inside the range c +- A (|theta - c| / A = {np.abs(ratio).max():.6f})")
    # the measured phase on the running plan's branch of asin: the candidate nearest its P(t_switch)
    cand = np.stack([np.arcsin(ratio), math.pi - np.arcsin(ratio)])
    cand = cand + 2 * math.pi * np.round((b[:, 0] - cand) / (2 * math.pi))
    p0 = cand[np.argmin(np.abs(cand - b[:, 0]), axis=0), np.arange(ratio.size)]
    p1 = np.asarray(theta_dot, float) / (amp * np.cos(p0))
    p2 = (np.asarray(theta_ddot, float) / amp + np.sin(p0) * p1**2) / np.cos(p0)
    return JointTrajectories(
        float(rest), np.asarray(family.center, float), amp, b[:, 1], a0=b[:, 0], a2=b[:, 2], start_term=float(blend),
        start_b=p2 - 2 * b[:, 2] / rest**2, start_p=p0 - b[:, 0], start_v=p1 - b[:, 1] / rest,
    )


def _reexpanded(family: JointTrajectories, x: np.ndarray, t_switch: float) -> np.ndarray:
    """(8 joints, 8 powers) the running plan's phase polynomial in tau' = (t - t_switch) / (T - t_switch)."""
    a = family.coefficients(np.asarray(x, float))
    s0, r = t_switch / family.duration, 1.0 - t_switch / family.duration  # tau = s0 + r tau'
    n = a.shape[-1]
    # a'_k = sum_j a_j C(j, k) s0^(j-k) r^k
    M = np.array([[math.comb(j, k) * s0 ** (j - k) * r**k if j >= k else 0.0 for k in range(n)] for j in range(n)])
    return a @ M


def warm_start(family: JointTrajectories, x: np.ndarray, t_switch: float, new: JointTrajectories) -> np.ndarray:
    """The running plan as a decision vector of the continuation ``new`` at ``t_switch`` (module docstring).

    A blended continuation (``continuation(..., blend > 0)``) keeps the running plan's polynomial:
    the warm start is its a_6, a_7 and p_f re-expanded. Otherwise the continuation's phase starts
    on the principal branch of asin; where the running phase sits on the other branch (cos P < 0),
    the same angles come from pi - P: the re-expanded polynomial is mapped by P' = sigma P + kappa
    (sigma = +-1) onto the continuation's start phase.

    Args:
        family: the running maneuver's family.
        x: (24,) its decision vector.
        t_switch: the switch time, s.
        new: the continuation family at ``t_switch`` (``continuation``).

    Returns:
        (24,) [a_6, a_7, p_f] of the running plan re-expanded in tau' = (t - t_switch) / (T - t_switch).
    """
    b = _reexpanded(family, x, t_switch)  # b[:, 0] = P(t_switch)
    nj = family.n_joints
    pf = np.asarray(x, float)[2 * nj:]
    if new.start_term > 0:
        return np.concatenate([b[:, 6], b[:, 7], pf])
    sigma = np.where(np.cos(b[:, 0]) * np.cos(new.a0) < 0, -1.0, 1.0)
    kappa = new.a0 - sigma * b[:, 0]
    return np.concatenate([sigma * b[:, 6], sigma * b[:, 7], sigma * pf + kappa])


@dataclasses.dataclass(frozen=True)
class Replan:
    """A re-plan: its decision vector in the continuation family, its problem, and how it was found.

    Attributes:
        x: (24,) the decision vector (in ``problem.family``).
        cost: its J at the problem's rollout step (the optimizer's value).
        status: the optimizer's status ("goal reached", ...).
        message: the optimizer's message.
        rollouts: rollouts the re-plan used.
        problem: the planning problem it solves (model, measured state, continuation family).
        warm_cost: J of the warm start (the running plan on the new model; nan without one).
        attempts: "warm" (Gauss-Newton from the warm start reached the goal), "warm~<spread>" (from a
            perturbed warm start), "warm+pools" or "pools"; with "/refused" when the result was refused.
        max_rate_rest: the largest remaining-joint rate along the result, rad/s.
        warm_rate_rest: the same along the warm start (nan without one).
        accepted: False when the result was refused: no attempt found a plan within the problem's
            joint-torque limit (``attempts`` ends in "/over-limit"), or ``rate_growth`` refused it (its
            remaining joints faster than ``rate_growth`` times the warm start's, "/refused"); ``x`` is
            then the warm start itself (the running plan goes on).
        wall_s: wall time of the whole re-plan, s.
        peak_torque_nm: the largest predicted joint torque of the accepted plan on the check grid
            (``planning.torque.CHECK_DT``), N m (nan when refused or without a limit check).
    """

    x: np.ndarray
    cost: float
    status: str
    message: str
    rollouts: int
    problem: PlanProblem
    warm_cost: float
    attempts: str
    max_rate_rest: float
    warm_rate_rest: float
    accepted: bool
    wall_s: float
    peak_torque_nm: float = float("nan")


def replan(
    model: Model, case: Case, state: InitialState, family: JointTrajectories, *, warm: np.ndarray | None = None,
    goal: float = REPLAN_GOAL, dt: float = ROLLOUT_DT, seed: int = 0, rate_growth: float | None = RATE_GROWTH, **options,
) -> Replan:
    """Plan the rest of a maneuver with Gauss-Newton: from the warm start, then (if it stalls) from the start pools.

    Every attempt that reaches the goal is held to the problem's joint-torque limit (the case's
    ``[limits]``) as the planner holds its plans (``planning.limits.enforce``: the torques on the
    0.05 s check grid, hinge refinement when over); an attempt still over the limit counts as
    failed, and the next start is tried. When none is within the limit the re-plan is refused and
    the running plan goes on: a plan over the plant's limit saturates its motors and can diverge
    (Case 2, 3 %, trial 18: 385 N m planned at 43 s, the plant left its regular region at 45 s).
    No plan file is made (``finish_plan`` would add a fresh rollout); the optimizer's own J is reported.

    Args:
        model: the model to plan on (the identified one).
        case: the case (selected joints, range).
        state: the measured state at the switch, closure-consistent, its momentum on ``model``.
        family: the continuation family (``continuation``).
        warm: (24,) a start (``warm_start``), or None for the pools only.
        goal: J to reach.
        dt: rollout step, s.
        seed: the planner's seed.
        rate_growth: refuse a result whose remaining joints move faster than this times the warm start's (None: never).
        **options: Gauss-Newton options (``planning.optimizers.defaults``).

    Returns:
        Replan (the better of the two attempts when both ran).
    """
    t0 = time.perf_counter()
    problem = PlanProblem(model, case, dt=dt, state=state, family=family)
    op = dataclasses.replace(problem.optimizer_problem(seed=seed), goal=float(goal))
    opts = case_options(case, "gn") | options
    res, how = None, "pools"
    starts = []
    if warm is not None:
        warm = np.asarray(warm, float)
        rng = np.random.default_rng(seed)
        width = problem.upper - problem.lower
        starts = [("warm", warm)] + [(f"warm~{s:g}", warm + s * width * rng.uniform(-0.5, 0.5, warm.size)) for s in WARM_SPREADS]
    peak = [float("nan")]

    def attempt(**kw) -> OptResult:
        r = minimize(op, method="gn", options=opts, **kw)
        if r.success and problem.torque_limit is not None:
            r, prof = enforce(problem, r, seed=seed, options=opts)  # status INFEASIBLE when still over the limit
            if r.success:
                peak[0] = prof.peak
        return r

    for name, x0 in starts:
        r = attempt(init=np.clip(x0, problem.lower, problem.upper))
        if res is None or (r.success, -r.cost) > (res.success, -res.cost):
            res, how = r, name
        if r.success:
            break
    if res is None or not res.success:
        pooled = attempt()
        how = "warm+pools" if res is not None else "pools"
        if res is None or (pooled.success, -pooled.cost) > (res.success, -res.cost):
            res = pooled
    x = np.asarray(res.x, float).copy()
    cost, status, message = float(res.cost), res.status.value, res.message
    rates = problem.run(np.stack([x] + ([warm] if warm is not None else [])))
    rate, warm_rate = float(rates.max_rate_rest[0]), float(rates.max_rate_rest[1]) if warm is not None else float("nan")
    warm_cost = float(problem.cost(warm[None])[0]) if warm is not None else float("nan")
    accepted = True
    if warm is not None and res.status is Status.INFEASIBLE:  # no attempt within the torque limit
        accepted, how = False, how + "/over-limit"
    elif warm is not None and rate_growth is not None and rate > rate_growth * warm_rate:
        accepted, how = False, how + "/refused"
    if not accepted:
        x, cost, peak[0] = warm.copy(), warm_cost, float("nan")
    return Replan(x, cost, status, message, problem.rollouts, problem, warm_cost, how, rate, warm_rate, accepted,
                  time.perf_counter() - t0, peak[0])


__all__ = ["REPLAN_GOAL", "Replan", "continuation", "replan", "warm_start"]
