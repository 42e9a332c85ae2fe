"""The planning problem of a case (trajectory family + first-order rollout + uniaxial cost), planning it, and its plans.

``PlanProblem`` turns a case into batched callables on decision vectors, which the planners in
``mjdetumble.planning.optimizers`` minimise (``PlanProblem.optimizer_problem``); ``plan`` runs a
planner by name and returns a ``Plan``; ``planned_motion`` rolls a plan out with histories;
``finish_plan`` builds a plan's record from a last evaluation; ``load_plan`` reads a plan file
(``planning.plan_file.read_plan``) and checks it against the problem: the trajectory family the
case allows, the decision box, its recorded rollout results re-evaluated (``check_recorded_cost``:
J, omega_s, theta_f) and its recorded torques recomputed (``check_recorded_torques``);
``resolve_plan``, the plan a run uses, also refuses a plan that missed its target
(``plan_file.missed_target``: the goal, the torque limit, the range).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from mjdetumble.analytic.initial import InitialState, initial_state
from mjdetumble.analytic.rollout import RolloutResult, rollout
from mjdetumble.analytic.spin import BASE_X, omega_principal, spin_axes
from mjdetumble.model.cases import Case
from mjdetumble.model.params import JOINT_NAMES, Model
from mjdetumble.model.rotations import quat_to_matrix
from mjdetumble.planning.cost import FAILED_COST, uniaxial_cost, uniaxial_residual
from mjdetumble.planning.family import case_family, family_digest, plan_family
from mjdetumble.planning.plan_file import (
    COST_ATOL,
    COST_RTOL,
    Plan,
    PlanError,
    check_family,
    check_plan_case,
    edited_message,
    family_from_spec,
    missed_target,
    plan_path_for,
    read_plan,
)
from mjdetumble.planning.torque import (
    CHECK_DT,
    TorqueProfile,
    hinge_rows,
    selected_limit,
    torque_profile,
    torques_of,
    transient_end,
)
from mjdetumble.planning.trajectory import N_VARS, JointTrajectories

# (Seconds) the first-order rollout step of planning: the shipped plans' (Case 1 starts agree with a 0.25 s rollout to
# 2e-5 in J; docs/planning.md); every planner, the re-plans and the scripts default to it
ROLLOUT_DT = 0.5
if TYPE_CHECKING:  # the optimizers are loaded when a plan is made, not when one is read and tracked
    from mjdetumble.planning.optimizers import OptProblem, OptResult

# Recorded vs re-evaluated results of a plan file (``check_recorded_cost``, ``check_recorded_torques``). The shipped
# plans re-evaluate bit for bit; the tolerances leave room for another machine's floating point only.
OMEGA_RTOL = COST_RTOL  # omega_s per component, relative (as J) ...
OMEGA_ATOL_SHARE = 1e-9  # ... plus this share of |omega_s| (a component below it enters J as 1e-18, under COST_ATOL)
THETA_F_ATOL = 1e-12  # (rad) theta_f = the family's final angle of x: algebra, no rollout
TORQUE_RTOL = 1e-6  # peak and start torques on the check grid, relative (tests/test_shipped_plans.py's) ...
TORQUE_ATOL = 1e-6  # (N m) ... plus this (a natural start's u(0) is 1e-13 N m: noise; the start criterion is 1e-6)
_PROFILES: dict[str, object] = {}  # torque profiles recomputed on load, by their inputs (a run loads a plan more than once)
_PROFILES_MAX = 8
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
        conditioning_target: the closure block's sigma_min / sigma_max the conditioning hinge acts below, or
            None (no hinge); set by ``mjdetumble.planning.capture`` while it refines an ill-conditioned plan.
    """

    def __init__(
        self, model: Model, case: Case, *, dt: float = ROLLOUT_DT, state: InitialState | None = None,
        family: JointTrajectories | None = None, torque_limit: str | float | np.ndarray | None = "case",
    ):
        self.model = model
        self.case = case
        self.dt = float(dt)
        self.state: InitialState = initial_state(model, case) if state is None else state
        self.family = family if family is not None else case_family(model, case, self.state)
        self.torque_limit = selected_limit(case, torque_limit)
        self.torque_target: np.ndarray | None = None
        self.conditioning_target: float | None = None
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
        each selected joint (``torque.hinge_rows``) on the rollout's step times; with a ``conditioning_target``
        c one more row, sqrt(sum over the step times of max(0, ln(c / ratio))^2), ratio the closure block's
        sigma_min / sigma_max (zero once the whole motion stays at c or above).
        """
        if self.torque_target is not None or self.conditioning_target is not None:
            return self._residual_with_hinge(np.atleast_2d(x), dt)
        res = self.run(x, dt=dt)
        r = uniaxial_residual(res.inertia_f, res.omega_f)
        ok = res.ok & np.all(np.isfinite(r), -1)
        return np.where(ok[:, None], r, 0.0), ok

    def _residual_with_hinge(self, x: np.ndarray, dt: float | None) -> tuple[np.ndarray, np.ndarray]:
        """``residual`` with the hinge rows (recorded rollouts: the torques and the conditioning need the histories)."""
        self.rollouts += x.shape[0]
        step = self.dt if dt is None else float(dt)
        if step != self.dt:
            self.coarse_rollouts += x.shape[0]
        res = rollout(self.model, self.state, self.case.selected, self.family, x, dt=step, record=True)
        rows = [uniaxial_residual(res.inertia_f, res.omega_f)]
        if self.torque_target is not None:
            rows.append(hinge_rows(torques_of(self, res, x), self.torque_target))
        if self.conditioning_target is not None:
            low = np.log(self.conditioning_target / np.maximum(res.sigma_ratio, 1e-300))
            rows.append(np.sqrt(np.sum(np.maximum(0.0, low) ** 2, -1))[:, None])
        r = np.concatenate(rows, -1)
        ok = res.ok & np.all(np.isfinite(r), -1)
        return np.where(ok[:, None], r, 0.0), ok

    def cost(self, x: np.ndarray) -> np.ndarray:
        """(B,) J of decision vectors (B, 24); FAILED_COST where the closure turned singular."""
        r, ok = self.residual(x)
        return np.where(ok, np.sum(r**2, -1), FAILED_COST)

    def optimizer_problem(self, *, seed: int = 0) -> OptProblem:
        """The problem as the optimizers see it: cost, residual (with its coarser steps), box, seed, the case's goal."""
        from mjdetumble.planning.optimizers import OptProblem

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
    from mjdetumble.planning.limits import enforce
    from mjdetumble.planning.optimizers import minimize

    res: OptResult = minimize(problem.optimizer_problem(seed=seed), method=method, options=opts, progress=progress)
    res, profile = enforce(problem, res, seed=seed, options=options, progress=progress)
    wall = time.perf_counter() - start
    rollouts = problem.rollouts - r0
    return finish_plan(problem, res.x, method=method, seed=seed, wall_s=wall, rollouts=rollouts, result=res, profile=profile)


def finish_plan(
    problem: PlanProblem,
    x: np.ndarray,
    *,
    method: str,
    seed: int,
    wall_s: float,
    rollouts: int,
    result: OptResult | None = None,
    profile: TorqueProfile | None = None,
) -> Plan:
    """Evaluate x once more and build the Plan record.

    Args:
        problem: the planning problem x belongs to.
        x: (24,) decision vector.
        method: the planner's name.
        seed: its seed.
        wall_s: planning wall time, s.
        rollouts: rollouts the planning used.
        result: the planner's result (status, message, iterations, history), or None (a plan only evaluated).
        profile: x's torque profile on the check grid (default: computed here, ``torque.torque_profile``).

    Returns:
        The Plan, with J and omega_s from a fresh rollout of x, its family and its torques.
    """
    profile = torque_profile(problem, x, dt=CHECK_DT) if profile is None else profile
    spec = problem.family.spec()
    lim = problem.torque_limit
    out = problem.run(x)
    J = float(uniaxial_cost(out.inertia_f, out.omega_f)[0]) if out.ok[0] else FAILED_COST
    ws = omega_principal(out.inertia_f, out.omega_f)[0]
    case = problem.case
    return Plan(
        case=case.name,
        case_digest=case.digest,
        model_digest=problem.model.digest(),
        method=method,
        seed=int(seed),
        x=np.asarray(x, float).copy(),
        cost=J,
        omega_s=ws,
        wall_s=float(wall_s),
        rollouts=int(rollouts),
        iterations=int(result.iterations) if result else 0,
        status=result.status.value if result else "evaluated",
        message=result.message if result else "",
        history=np.asarray(result.history if result else [J], float),
        selected=[JOINT_NAMES[i] for i in case.selected],
        theta_f=problem.family.final_angle(x),
        rollout_dt=problem.dt,
        duration=case.duration,
        range_rad=float(np.max(problem.family.amplitude)),
        family=spec,
        family_digest=family_digest(spec),
        torque_limit_nm=None if lim is None else [float(v) for v in lim],
        peak_torque_nm=profile.peak,
        peak_torque_per_joint_nm=[float(v) for v in profile.peak_per_joint()],
        peak_torque_joint=profile.peak_joint,
        peak_torque_time_s=profile.peak_time,
        start_torque_nm=profile.start,
        torque_check_dt=float(profile.t[1] - profile.t[0]),
        torque_transient_s=transient_end(profile, getattr(problem.family, "fine_window", 0.0)),
    )


def load_plan(
    path: str | Path,
    *,
    case: Case | None = None,
    model: Model | None = None,
    family: str | dict | JointTrajectories | None = "case",
) -> Plan:
    """Read a plan file, check it against the plan schema and, when given, against ``case``, ``model`` and the family.

    With ``case`` the plan's name, selected joints and duration must be the case's (``plan_file.check_plan_case``).
    With both ``case`` and ``model`` the decision vector must lie inside the planning box, the recorded results of
    its rollout are re-evaluated (``check_recorded_cost``: one rollout at the plan's own step; J, omega_s, theta_f),
    and, for a file without a ``checksum`` (``plan_file.content_checksum``, which ``read_plan`` checks), its
    recorded torques recomputed (``check_recorded_torques``: one rollout on the check grid, about 2.5 s).

    A plan that missed its target (J at or above the goal, over its torque limit) loads: it is what it says;
    ``resolve_plan`` (the plan a run uses) refuses it. A range beyond the case's widest is refused here.

    Args:
        path: the plan file.
        case: the run's case (None: not checked).
        model: the run's model (None: not checked).
        family: the run's trajectory family: ``"case"`` (default: the family the case allows for this plan,
            ``family.plan_family`` at its initial state, checked when ``case`` and ``model`` are given), a ``JointTrajectories``
            or its ``spec()``, or None (not checked; the results are then re-evaluated in the plan's own family).

    Raises:
        PlanError: unreadable file, a file that breaks the plan schema (``plan_schema``: the message
            names the key and the rule), a plan made for another case or model (or naming another case, other
            joints or another duration), or in another trajectory family (a plan file without a family, from
            before families were recorded, counts as another family), a decision vector outside the box, a range
            beyond the case's widest, or a recorded result (cost, omega_s, theta_f, torques) that is not its
            re-evaluation.
    """
    path = Path(path)
    p = read_plan(path, case=case, model=model)
    both = case is not None and model is not None
    state = initial_state(model, case) if both else None
    if isinstance(family, str):
        if family != "case":
            raise ValueError(f"family must be 'case', a JointTrajectories, a spec or None, got {family!r}")
        try:
            family = plan_family(model, case, state, p.family) if both else None
        except ValueError as exc:
            raise PlanError(f"plan {path}: {exc}") from None
    if family is not None:
        check_family(p, family, where=f"plan {path}")
    if case is not None and p.range_rad > case.widest_range_rad * (1 + 1e-9):
        raise PlanError(f"plan {path}: its range {math.degrees(p.range_rad):g} deg is beyond case {case.name!r}'s "
                        f"widest, {math.degrees(case.widest_range_rad):g} deg (range_deg, max_range_deg)")
    if both:
        fam = family if isinstance(family, JointTrajectories) else None
        check_recorded_cost(p, case=case, model=model, family=fam, state=state, where=f"plan {path}")
        if p.checksum is None:  # a checksum that matches covers them (plan_file.content_checksum)
            check_recorded_torques(p, case=case, model=model, family=fam, state=state, where=f"plan {path}")
        if p.checksum_ok is False:  # after the checks that name a field: an edit they did not catch
            raise PlanError(edited_message(f"plan file {path}"))
    return p


def _check_problem(plan_: Plan, case: Case, model: Model, family: JointTrajectories | None,
                   state: InitialState | None) -> PlanProblem:
    """The problem a plan's recorded results are re-evaluated in: its step, its family (default: the recorded one)."""
    if family is None and plan_.family is not None:
        family = family_from_spec(plan_.family)
    return PlanProblem(model, case, dt=plan_.rollout_dt, state=state, family=family)


def check_recorded_cost(
    plan_: Plan,
    *,
    case: Case,
    model: Model,
    family: JointTrajectories | None = None,
    state: InitialState | None = None,
    where: str = "the plan",
) -> float:
    """Re-evaluate a plan's rollout (one first-order rollout at its own step) and compare it with what the plan records.

    The one definition of this check (issue 16): the tracking metrics and the fuel study copy or
    decide from the recorded cost, so an edited cost or decision vector must not get through. The same
    rollout gives ``omega_s`` (compared per component to OMEGA_RTOL, plus OMEGA_ATOL_SHARE of its norm), and the
    family gives ``theta_f`` (to THETA_F_ATOL).

    Args:
        plan_: the plan (its case and model digests already checked).
        case: its case.
        model: its (nominal) model.
        family: the family to roll out in (default: the plan's recorded family, else the case's).
        state: the start state (default: the case's initial state).
        where: the plan file, for messages.

    Returns:
        The re-evaluated J.

    Raises:
        PlanError: x outside the planning box (``PlanProblem.lower`` / ``upper``), a recorded cost
            that differs from its re-evaluation beyond COST_RTOL / COST_ATOL, or a recorded omega_s or theta_f
            that differs from its re-evaluation.
    """
    problem = _check_problem(plan_, case, model, family, state)
    out = np.flatnonzero((plan_.x < problem.lower) | (plan_.x > problem.upper))
    if out.size:
        i = int(out[0])
        raise PlanError(
            f"{where}: x[{i}] = {plan_.x[i]:g} lies outside the planning box [{problem.lower[i]:g}, {problem.upper[i]:g}] "
            "(PlanProblem.lower / upper); re-plan with scripts/plan.py"
        )
    run = problem.run(plan_.x)  # as finish_plan evaluated it
    J = float(uniaxial_cost(run.inertia_f, run.omega_f)[0]) if run.ok[0] else FAILED_COST
    if not (math.isfinite(J) and math.isclose(plan_.cost, J, rel_tol=COST_RTOL, abs_tol=COST_ATOL)):
        raise PlanError(
            f"{where}: its recorded cost J = {plan_.cost:.9g} differs from its re-evaluation J = {J:.9g} "
            f"(rollout step {plan_.rollout_dt:g} s): the file was edited; re-plan with scripts/plan.py"
        )
    ws = omega_principal(run.inertia_f, run.omega_f)[0]
    tol = OMEGA_RTOL * np.abs(ws) + OMEGA_ATOL_SHARE * np.linalg.norm(ws)
    # magnitudes per component: without base_x the principal axes' signs are the eigensolver's (another LAPACK may
    # flip p2 and p3), and J, the uniaxiality, depends on the squares only
    if not (np.all(np.isfinite(ws)) and np.all(np.abs(np.abs(np.asarray(plan_.omega_s, float)) - np.abs(ws)) <= tol)):
        raise PlanError(
            f"{where}: its recorded omega_s = {np.asarray(plan_.omega_s).tolist()} rad/s differs from its re-evaluation "
            f"{ws.tolist()} (relative {OMEGA_RTOL:g}): the file was edited; re-plan with scripts/plan.py"
        )
    th = problem.family.final_angle(plan_.x)
    if not np.allclose(plan_.theta_f, th, rtol=0.0, atol=THETA_F_ATOL):
        raise PlanError(
            f"{where}: its recorded theta_f differs from the family's final angles of x by up to "
            f"{np.abs(np.asarray(plan_.theta_f) - th).max():.3g} rad: the file was edited; re-plan with scripts/plan.py"
        )
    return J


def check_recorded_torques(
    plan_: Plan,
    *,
    case: Case,
    model: Model,
    family: JointTrajectories | None = None,
    state: InitialState | None = None,
    where: str = "the plan",
) -> TorqueProfile | None:
    """Recompute a plan's torque profile on the check grid and compare it with the torques the plan records.

    ``peak_torque_nm``, ``peak_torque_per_joint_nm`` and ``start_torque_nm`` to TORQUE_RTOL / TORQUE_ATOL; the
    recorded peak's joint and time must be where the recomputed profile reaches that peak; ``torque_check_dt`` must
    be the check grid's (``torque.CHECK_DT``); ``torque_transient_s`` within one check step of
    ``torque.transient_end``. The tracker refuses a plan by these peaks and sizes its fast start phase by the
    transient, so they are not taken on trust: a file either has a checksum that matches (``plan_file.content_checksum``:
    edits are detected; plan files are not signed) or has them recomputed here. A plan that records no torques (from
    before they were recorded) passes: the tracker computes the profile itself.

    Returns:
        The recomputed profile (None if the plan records no torques).

    Raises:
        PlanError: a recorded torque field that is not its recomputation.
    """
    fields = (plan_.peak_torque_nm, plan_.peak_torque_per_joint_nm, plan_.peak_torque_joint, plan_.peak_torque_time_s,
              plan_.start_torque_nm, plan_.torque_check_dt, plan_.torque_transient_s)
    if all(v is None for v in fields):
        return None
    dt = plan_.torque_check_dt
    if dt is not None and not math.isclose(dt, CHECK_DT, rel_tol=1e-9):
        raise PlanError(f"{where}: its torques were checked on a {dt:g} s grid, not on the check grid of {CHECK_DT:g} s "
                        "(planning.torque.CHECK_DT); re-plan with scripts/plan.py")
    problem = _check_problem(plan_, case, model, family, state)
    prof = _profile(problem, plan_.x)
    edited = ": the file was edited; re-plan with scripts/plan.py"

    def close(a, b) -> bool:
        return bool(np.all(np.abs(np.asarray(a, float) - b) <= TORQUE_RTOL * np.abs(b) + TORQUE_ATOL))

    if plan_.peak_torque_nm is not None and not close(plan_.peak_torque_nm, prof.peak):
        raise PlanError(f"{where}: its recorded peak torque {plan_.peak_torque_nm:.9g} N m differs from its "
                        f"recomputation {prof.peak:.9g} N m (check grid {CHECK_DT:g} s){edited}")
    per = prof.peak_per_joint()
    if plan_.peak_torque_per_joint_nm is not None and not close(plan_.peak_torque_per_joint_nm, per):
        k = int(np.argmax(np.abs(np.asarray(plan_.peak_torque_per_joint_nm) - per)))
        raise PlanError(f"{where}: its recorded peak torque of {case.selected_names[k]}, "
                        f"{plan_.peak_torque_per_joint_nm[k]:.9g} N m, differs from its recomputation {per[k]:.9g} N m"
                        f"{edited}")
    if plan_.start_torque_nm is not None and not close(plan_.start_torque_nm, prof.start):
        raise PlanError(f"{where}: its recorded start torque {plan_.start_torque_nm:.9g} N m differs from its "
                        f"recomputation {prof.start:.9g} N m{edited}")
    if plan_.peak_torque_joint is not None or plan_.peak_torque_time_s is not None:
        names = case.selected_names
        j = names.index(plan_.peak_torque_joint) if plan_.peak_torque_joint in names else prof.peak_index[1]
        k = int(np.argmin(np.abs(prof.t - plan_.peak_torque_time_s))) if plan_.peak_torque_time_s is not None \
            else prof.peak_index[0]
        on_grid = plan_.peak_torque_time_s is None or abs(prof.t[k] - plan_.peak_torque_time_s) <= 1e-9 * max(1.0, prof.t[-1])
        if plan_.peak_torque_joint not in (None, *names) or not on_grid or not close(abs(prof.u[k, j]), prof.peak):
            raise PlanError(f"{where}: its recorded peak ({plan_.peak_torque_joint} at t = {plan_.peak_torque_time_s} s) "
                            f"is not where the recomputed profile peaks ({prof.peak_joint} at t = {prof.peak_time:g} s)"
                            f"{edited}")
    if plan_.torque_transient_s is not None:
        end = transient_end(prof, getattr(problem.family, "fine_window", 0.0))
        if abs(plan_.torque_transient_s - end) > CHECK_DT * (1 + 1e-9):
            raise PlanError(f"{where}: its recorded end of the torque transients, {plan_.torque_transient_s:g} s, "
                            f"differs from its recomputation {end:g} s by more than one check step{edited}")
    return prof


def _profile(problem: PlanProblem, x: np.ndarray) -> TorqueProfile:
    """``torque_profile`` on the check grid, remembered by its inputs (model, start state, family, joints, x)."""
    st = problem.state
    h = hashlib.sha256()
    h.update(problem.model.digest().encode())
    h.update(json.dumps(problem.family.spec(), sort_keys=True).encode())
    h.update(np.asarray(problem.case.selected, np.int64).tobytes())
    for f in dataclasses.fields(st):
        v = getattr(st, f.name)
        h.update(np.asarray(v, float).tobytes())
    h.update(np.asarray(x, float).tobytes())
    key = h.hexdigest()
    if key not in _PROFILES:
        if len(_PROFILES) >= _PROFILES_MAX:
            _PROFILES.pop(next(iter(_PROFILES)))
        _PROFILES[key] = torque_profile(problem, x, dt=CHECK_DT)
    return _PROFILES[key]


def refuse_missed(plan_: Plan, case: Case, *, where: str = "the plan") -> None:
    """Refuse to run a plan that missed its target (``plan_file.missed_target``): it did not converge.

    Raises:
        PlanError: saying why (J at or above the case's goal, over its torque limit, beyond the range).
    """
    why = missed_target(plan_, case)
    if why:
        status = "" if plan_.status in why else f"; status {plan_.status!r}"
        raise PlanError(
            f"{where} did not converge ({why}{status}): a run tracks only a plan that reached its goal within its "
            "limits (scripts/plan.py writes the others as <out>.unconverged.json); re-plan with scripts/plan.py"
        )


def resolve_plan(
    case: Case,
    model: Model,
    plan: str | Path | Plan | None = None,
    *,
    case_file: str | Path | None = None,
    family: str | dict | JointTrajectories | None = "case",
) -> tuple[Plan, Path | None]:
    """The plan a run of ``case`` uses, checked against the case and model: the one way every job and env finds it.

    Args:
        case: the run's case.
        model: the nominal model (the plan must have been made for it).
        plan: a ``Plan`` (checked: digests and family), a plan file, or None: the plan shipped for the case.
        case_file: the case file the case came from, if any (a case file has no shipped plan: ``plan`` is required).
        family: as ``load_plan``'s (``"case"``: the family the case allows for the plan; None: the plan's own).

    Returns:
        (the plan, its file; None for a given ``Plan``).

    Raises:
        PlanError: a case file without a plan, a missing file, no plan shipped for the case, a plan that
            ``load_plan`` refuses (another case, model or family; an edited result), or one that did not converge
            (``refuse_missed``: J at or above the case's goal, over its torque limit).
    """
    if isinstance(plan, Plan):
        if plan.case_digest != case.digest or plan.model_digest != model.digest():
            raise PlanError(f"plan for {plan.case!r} does not belong to case {case.name!r} on this model")
        check_plan_case(plan, case, where=f"the plan for {plan.case!r}")
        if family is not None:
            want = PlanProblem.for_plan(model, case, plan).family if isinstance(family, str) else family
            check_family(plan, want, where=f"the plan for {plan.case!r}")
        refuse_missed(plan, case, where=f"the plan for {plan.case!r}")
        return plan, None
    path = plan_path_for(case.name, plan, case_file)
    p = load_plan(path, case=case, model=model, family=family)
    refuse_missed(p, case, where=f"plan {path}")
    return p, path
