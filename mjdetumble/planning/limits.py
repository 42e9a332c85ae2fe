"""Keep a plan within the joint-torque limit: check it on the fine grid, refine it with a torque hinge if needed.

Computing torques on every candidate would slow every planner down (recorded rollouts plus the
mixed dynamics), and most plans never come near the limit (Case 1 peaks at 6 N m). So the
planner first plans as before; then ``enforce`` checks the plan's torque profile on the check
grid (``torque.CHECK_DT``, 0.05 s):

1. within the limit: done;
2. over it: Gauss-Newton goes on from that plan with hinge residuals max(0, |u| / L' - 1) per
   joint on the rollout grid (``PlanProblem.torque_target`` = L'), at a target L' below the limit
   by the ratio of the coarse to the fine peak read (the rollout grid misses part of a fast peak)
   and a ``MARGIN``; then the check again, up to ``ROUNDS`` times;
3. still over: the result's status is ``Status.INFEASIBLE`` (never ``GOAL``), with the peak in
   its message. A peak in the start transient (the first seconds) is set by the family's start,
   which the decision variables barely move (the polynomial's terms grow as (t / T)^3), so there
   the hinge cannot help: such a plan is infeasible in its family, not a tuning matter.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from mjdetumble.planning.optimizers import OptResult, Status, minimize
from mjdetumble.planning.torque import CHECK_DT, TorqueProfile, predicted_torques, torque_profile

MARGIN = 0.98  # the hinge's target as a fraction of the limit (below CHECK_MARGIN: room for the coarse grid's error)
# the check grid must read a peak at most this fraction of the limit: it under-reads a peak by up to 0.12 %
# against a 10x finer resampling (Case 2's start peak, 246.54 N m at 0.05 s against 246.86 at 0.005 s)
CHECK_MARGIN = 0.995
ROUNDS = 3  # hinge refinements at most
_READ_FLOOR = 0.2  # smallest accepted ratio of the coarse to the fine peak read of a joint


def within(profile: TorqueProfile, limit: np.ndarray | None) -> bool:
    """Whether a profile on the check grid stays within the limit (8,) N m with ``CHECK_MARGIN`` (None: unlimited).

    A failed rollout never does.
    """
    if limit is None:
        return profile.ok
    return profile.ok and bool(np.all(profile.peak_per_joint() <= CHECK_MARGIN * np.asarray(limit, float)))


REFINE_OPTIONS = ("max_iter", "patience", "radius", "jacobian_every", "null_probes")  # Gauss-Newton's own, no pools


def refine_options(options: dict) -> dict:
    """The options of a Gauss-Newton refinement from one start (``REFINE_OPTIONS``; pool options dropped)."""
    return {k: v for k, v in options.items() if k in REFINE_OPTIONS}


def enforce(
    problem,
    res: OptResult,
    *,
    seed: int,
    options: dict,
    progress: Callable[[int, float, int], None] | None = None,
    check_dt: float = CHECK_DT,
) -> tuple[OptResult, TorqueProfile]:
    """The planner's result kept within ``problem.torque_limit`` (module docstring), and its torque profile.

    Args:
        problem: the ``PlanProblem`` (its ``torque_limit``; None: only the profile is computed).
        res: the planner's result.
        seed: the planning seed (the refinement uses it too).
        options: Gauss-Newton options for the refinement (``max_iter`` and the like; pool options ignored).
        progress: optional callback(iteration, best cost, rollouts).
        check_dt: the check grid's rollout step, s.

    Returns:
        (the result: the refined one, or one with status INFEASIBLE if the plan stays over the limit;
        the returned x's torque profile on the check grid).
    """
    limit = problem.torque_limit
    prof = torque_profile(problem, res.x, dt=check_dt)
    if limit is None or within(prof, limit) or not res.success:
        return res, prof
    gn = refine_options(options)
    best, evals, its = res, res.evaluations, res.iterations
    for _ in range(ROUNDS):
        _, u_coarse, _ = predicted_torques(problem, best.x)
        fine = prof.peak_per_joint()
        read = np.clip(np.abs(u_coarse[0]).max(0) / np.maximum(fine, 1e-12), _READ_FLOOR, 1.0)
        problem.torque_target = limit * MARGIN * read
        try:
            ref = minimize(problem.optimizer_problem(seed=seed), method="gn", options=gn, init=best.x, progress=progress)
        finally:
            problem.torque_target = None
        evals, its = evals + ref.evaluations, its + ref.iterations
        J = float(problem.cost(ref.x[None])[0])
        if J >= problem.case.pso["goal"]:
            break
        best = dataclasses.replace(ref, cost=J)
        prof = torque_profile(problem, best.x, dt=check_dt)
        if within(prof, limit):
            msg = f"{res.message}; torque refinement by gn: J = {J:.3e}, peak {prof.peak:.1f} N m: {Status.GOAL.value}"
            return dataclasses.replace(best, status=Status.GOAL, message=msg, evaluations=evals, iterations=its), prof
    prof = torque_profile(problem, best.x, dt=check_dt)
    msg = (
        f"{res.message}; but the plan needs {prof.peak:.1f} N m ({prof.peak_joint} at t = {prof.peak_time:.2f} s), "
        f"over its joint-torque limit {float(limit[prof.peak_index[1]]):g} N m: {Status.INFEASIBLE.value}"
    )
    return dataclasses.replace(best, status=Status.INFEASIBLE, message=msg, evaluations=evals, iterations=its), prof
