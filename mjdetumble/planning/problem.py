"""The planning problem of a case (trajectory family + first-order rollout + uniaxial cost), and planning it.

``PlanProblem`` turns a case into batched callables on decision vectors, which the planners in
``mjdetumble.planning.optimizers`` minimise (``PlanProblem.optimizer_problem``); ``plan`` runs a
planner by name and returns a ``Plan``; ``planned_motion`` rolls a plan out with histories.

The other pieces of planning are re-exported here, so ``from mjdetumble.planning.problem import X``
works for each: plan files (``Plan``, ``PlanError``, ``PLAN_FORMAT``, ``finish_plan``,
``save_plan``, ``load_plan``, ``shipped_plan_path``: ``mjdetumble.planning.plan_file``), the seed
study (``seed_study``, ``SEED_STUDY_FORMAT``: ``mjdetumble.planning.seed_study``), the start pools
and the coarse step (``start_pool``, ``coarse_step``, ``POOL_SPREAD_WIDE``:
``mjdetumble.planning.optimizers.restarts``) and ``FAILED_COST`` (``mjdetumble.planning.cost``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import numpy as np

from mjdetumble.analytic.initial import InitialState, initial_state
from mjdetumble.analytic.rollout import RolloutResult, rollout
from mjdetumble.analytic.spin import BASE_X, spin_axes
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.model.rotations import quat_to_matrix
from mjdetumble.planning.cost import FAILED_COST, uniaxial_cost, uniaxial_residual
from mjdetumble.planning.family import case_family, plan_family
from mjdetumble.planning.limits import enforce
from mjdetumble.planning.optimizers import OptProblem, OptResult, minimize
from mjdetumble.planning.optimizers.restarts import POOL_SPREAD_WIDE, coarse_step, start_pool
from mjdetumble.planning.plan_file import (
    PLAN_FORMAT,
    Plan,
    PlanError,
    check_family,
    finish_plan,
    load_plan,
    plan_path_for,
    save_plan,
    shipped_plan_path,
)
from mjdetumble.planning.seed_study import SEED_STUDY_FORMAT, seed_study
from mjdetumble.planning.torque import hinge_rows, selected_limit, torques_of
from mjdetumble.planning.trajectory import N_VARS, JointTrajectories

__all__ = [
    "FAILED_COST",
    "PLAN_FORMAT",
    "POOL_SPREAD_WIDE",
    "SEED_STUDY_FORMAT",
    "Plan",
    "PlanError",
    "PlanProblem",
    "PlannedMotion",
    "case_options",
    "check_family",
    "coarse_step",
    "finish_plan",
    "load_plan",
    "plan",
    "planned_motion",
    "save_plan",
    "seed_study",
    "plan_path_for",
    "shipped_plan_path",
    "start_pool",
]

_A67_BOUND = 30.0  # |a_i6|, |a_i7| at most (dimensionless)
_PF_BOUND = math.pi  # |P_i(1)| at most, rad
_CASE_TABLES = {"pso": ("particles", "inertia", "c1", "c2")}  # method -> the case file's [pso] keys that are its options


class PlanProblem:
    """A case's planning problem on the analytic model (no MuJoCo).

    Args:
        model: the physical model.
        case: the case (its selected joints, range, duration and start).
        dt: RK4 step of the rollout, s.
        state: the state the maneuver starts from (default: the case's closure-consistent initial
            state); a re-plan passes the measured state at the switch.
        family: the trajectory family (default: the case's, ``family.case_family``: its
            ``[trajectory]`` start from ``state``, the range and the duration); a re-plan passes a
            continuation (``JointTrajectories.from_initial`` with ``center`` and ``theta_ddot0``), whose
            ``duration`` is the time left.
        torque_limit: the selected joints' torque limit, N m: ``"case"`` (default: the case's
            ``[limits]``), a number or (8,) numbers in case order, or None (unlimited).

    Attributes:
        torque_limit: (8,) limits of the selected joints, N m, or None.
        torque_target: (8,) the limits the torque hinge acts at, N m, or None (no hinge: the
            uniaxial residual alone); set by ``mjdetumble.planning.limits`` while it refines a plan.
    """

    def __init__(
        self, model: Model, case: Case, *, dt: float = 0.5, state: InitialState | None = None,
        family: JointTrajectories | None = None, torque_limit: str | float | np.ndarray | None = "case",
    ):
        self.model = model
        self.case = case
        self.dt = float(dt)
        self.state: InitialState = initial_state(model, case) if state is None else state
        self.family = family if family is not None else case_family(model, case, self.state)
        self.torque_limit = selected_limit(case, torque_limit)
        self.torque_target: np.ndarray | None = None
        self.lower = np.concatenate([np.full(16, -_A67_BOUND), np.full(8, -_PF_BOUND)])
        self.upper = -self.lower
        self.rollouts = 0  # every rollout, whatever its step
        self.coarse_rollouts = 0  # those at another step than ``dt`` (the coarse stage of Gauss-Newton)

    @classmethod
    def for_plan(cls, model: Model, case: Case, plan_: Plan, **kwargs) -> PlanProblem:
        """The problem a plan of ``case`` belongs to: its family rebuilt from the case and the plan (``family.plan_family``).

        Raises:
            PlanError: the plan's family is not one the case allows (another start, a range beyond its maximum).
        """
        state = kwargs.pop("state", None)
        state = initial_state(model, case) if state is None else state
        try:
            family = plan_family(model, case, state, plan_.family)
        except ValueError as exc:
            raise PlanError(f"the plan for {plan_.case!r}: {exc}") from None
        return cls(model, case, state=state, family=family, **kwargs)

    def run(self, x: np.ndarray, *, record: bool = False, dt: float | None = None) -> RolloutResult:
        """Roll out decision vectors (B, 24) or (24,) (``dt``: another rollout step than the problem's)."""
        x = np.atleast_2d(x)
        self.rollouts += x.shape[0]
        step = self.dt if dt is None else float(dt)
        if step != self.dt:
            self.coarse_rollouts += x.shape[0]
        return rollout(self.model, self.state, self.case.selected, self.family, x, dt=step, record=record)

    def residual(self, x: np.ndarray, *, dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """((B, 3) uniaxial residuals, (B,) valid) of decision vectors (B, 24), at the problem's rollout step or ``dt``.

        With a ``torque_target`` the residuals are (B, 11): the uniaxial three, then the torque hinge of
        each selected joint (``torque.hinge_rows``) on the rollout's step times.
        """
        if self.torque_target is not None:
            return self._residual_with_hinge(np.atleast_2d(x), dt)
        res = self.run(x, dt=dt)
        r = uniaxial_residual(res.inertia_f, res.omega_f)
        ok = res.ok & np.all(np.isfinite(r), -1)
        return np.where(ok[:, None], r, 0.0), ok

    def _residual_with_hinge(self, x: np.ndarray, dt: float | None) -> tuple[np.ndarray, np.ndarray]:
        """``residual`` with the torque hinge rows (recorded rollouts: the torques need the histories)."""
        self.rollouts += x.shape[0]
        step = self.dt if dt is None else float(dt)
        if step != self.dt:
            self.coarse_rollouts += x.shape[0]
        res = rollout(self.model, self.state, self.case.selected, self.family, x, dt=step, record=True)
        hinge = hinge_rows(torques_of(self, res, x), self.torque_target)
        r = np.concatenate([uniaxial_residual(res.inertia_f, res.omega_f), hinge], -1)
        ok = res.ok & np.all(np.isfinite(r), -1)
        return np.where(ok[:, None], r, 0.0), ok

    def cost(self, x: np.ndarray) -> np.ndarray:
        """(B,) J of decision vectors (B, 24); FAILED_COST where the closure turned singular."""
        r, ok = self.residual(x)
        return np.where(ok, np.sum(r**2, -1), FAILED_COST)

    def optimizer_problem(self, *, seed: int = 0) -> OptProblem:
        """The problem as the optimizers see it: cost, residual (with its coarser steps), box, seed, the case's goal."""
        return OptProblem(
            cost=self.cost,
            residual=self.residual,
            lower=self.lower,
            upper=self.upper,
            seed=int(seed),
            goal=float(self.case.pso["goal"]),
            gentle=self.gentle,
            dt=self.dt,
        )

    def gentle(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean squared joint rate (B,) (rad/s)^2 and its gradient (B, 24), by finite differences (no rollout)."""
        x = np.atleast_2d(x)
        g0 = self.family.rate_norm(x) ** 2
        h = 1e-6
        xp = x[:, None, :] + h * np.eye(N_VARS)[None]
        gp = self.family.rate_norm(xp) ** 2
        return g0, (gp - g0[:, None]) / h


@dataclasses.dataclass
class PlannedMotion:
    """The time histories of one plan (first-order rollout).

    Attributes:
        t: (n,) s.
        theta: (n, 14) joint angles, rad.
        theta_dot: (n, 14) joint rates, rad/s.
        quat: (n, 4) base attitude.
        omega_base: (n, 3) base angular velocity, base frame, rad/s.
        omega_s: (n, 3) base angular velocity in the FINAL principal axes (inertial), largest moment first, rad/s.
        cost: J at tf.
        ok: the closure stayed regular.
        sigma_min: smallest singular value of the remaining-joint closure block met.
    """

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    quat: np.ndarray
    omega_base: np.ndarray
    omega_s: np.ndarray
    cost: float
    ok: bool
    sigma_min: float


def planned_motion(problem: "PlanProblem", x: np.ndarray, *, dt: float | None = None, uniform: bool = False) -> PlannedMotion:
    """Roll out one decision vector (24,) with histories, for figures, tracking and checks.

    ``uniform``: on the uniform grid of step ``dt`` even where the family asks for a finer start (a brake's
    ``fine_window``): the grid a tracker samples the plan on.
    """
    dt = problem.dt if dt is None else dt
    family = dataclasses.replace(problem.family, fine_window=0.0) if uniform else problem.family
    res = rollout(problem.model, problem.state, problem.case.selected, family, np.asarray(x)[None], dt=dt, record=True)
    R = quat_to_matrix(res.quat[0])  # (n, 3, 3)
    A_sr = R[-1] @ spin_axes(res.inertia_f[0], res.omega[0][-1], BASE_X)  # final spin axes in the inertial frame
    ws = np.einsum("nab,nb->na", R, res.omega[0]) @ A_sr
    J = float(uniaxial_cost(res.inertia_f, res.omega_f)[0]) if res.ok[0] else FAILED_COST
    return PlannedMotion(
        res.t, res.theta[0], res.theta_dot[0], res.quat[0], res.omega[0], ws, J, bool(res.ok[0]), float(res.sigma_min[0])
    )


def case_options(case: Case, method: str) -> dict:
    """The planner options a case file sets for ``method``: its ``[pso]`` table's particles, inertia, c1, c2 for PSO."""
    return {k: case.pso[k] for k in _CASE_TABLES.get(method, ())}


def plan(
    problem: PlanProblem,
    *,
    method: str = "gn",
    seed: int = 0,
    progress: Callable[[int, float, int], None] | None = None,
    **options,
) -> Plan:
    """Plan a case with a planner from ``mjdetumble.planning.optimizers.METHODS``.

    Args:
        problem: the planning problem.
        method: planner name ("gn" or "pso").
        seed: random seed.
        progress: optional callback(iteration, best J, rollouts).
        **options: the planner's options (``mjdetumble.planning.optimizers.defaults``; pso: particles,
            max_iter, ...; gn: max_iter per attempt, pool, restarts, global_pool, global_restarts,
            jacobian_every, ...), over the case file's (``case_options``).

    Returns:
        The Plan (J, omega_s from a fresh rollout of the chosen x; its torque profile on the check grid).
        With a torque limit, a plan over it is refined (``mjdetumble.planning.limits.enforce``); one that
        stays over it has status "over the torque limit", never "goal reached".

    Raises:
        ValueError: unknown method.
        TypeError: an option the method does not have.
    """
    start = time.perf_counter()
    r0 = problem.rollouts
    opts = case_options(problem.case, method) | options
    res: OptResult = minimize(problem.optimizer_problem(seed=seed), method=method, options=opts, progress=progress)
    res, profile = enforce(problem, res, seed=seed, options=options, progress=progress)
    wall = time.perf_counter() - start
    rollouts = problem.rollouts - r0
    return finish_plan(problem, res.x, method=method, seed=seed, wall_s=wall, rollouts=rollouts, result=res, profile=profile)
