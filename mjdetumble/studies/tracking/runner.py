"""A tracking run of a case's plan: the (possibly perturbed) plant, reference and controller built, run, measured."""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from mjdetumble.control.computed_torque import ComputedTorque
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model, perturb_inertia
from mjdetumble.planning.plan_file import Plan, PlanError, check_family
from mjdetumble.planning.problem import PlanProblem
from mjdetumble.planning.torque import torque_profile
from mjdetumble.studies.tracking.loop import simulate
from mjdetumble.studies.tracking.measures import metrics
from mjdetumble.studies.tracking.options import DEFAULT_OPTIONS, START_MARGIN_S, TrackOptions
from mjdetumble.studies.tracking.reference import Reference
from mjdetumble.studies.tracking.result import TrackResult


@dataclasses.dataclass
class CaseRun:
    """Everything ``run_case`` built and measured."""

    case: Case
    plan: Plan
    reference: Reference
    result: TrackResult
    metrics: dict
    plant_model: Model


def plant_model_for(model: Model, *, inertia_error: float = 0.0, seed: int = 0) -> Model:
    """The plant's model: nominal, or with masses and inertias perturbed by up to ``inertia_error`` (seeded).

    Raises:
        ValueError: inertia_error outside [0, 1).
    """
    if inertia_error == 0.0:
        return model
    return perturb_inertia(model, inertia_error, np.random.default_rng(seed))


def check_plan_torque(plan: Plan, case: Case, problem: PlanProblem) -> np.ndarray:
    """Refuse, before the run, a plan whose predicted peak torque exceeds the case's joint-torque limit.

    Uses the plan file's ``peak_torque_per_joint_nm`` (the planner's check grid), or computes the
    torque profile if the plan carries none.

    Returns:
        (8,) the plan's predicted peak torque per controlled joint, N m.

    Raises:
        PlanError: a joint's predicted peak above its limit.
    """
    peaks = plan.peak_torque_per_joint_nm
    if peaks is None:
        peaks = torque_profile(problem, plan.x).peak_per_joint()
    peaks = np.asarray(peaks, float)
    limit = np.asarray(case.joint_torque_limit, float)[case.selected]
    over = np.flatnonzero(peaks > limit)
    if over.size:
        j = int(over[np.argmax(peaks[over] - limit[over])])
        raise PlanError(
            f"plan for {plan.case!r} needs {peaks[j]:.1f} N m at {case.selected_names[j]}, over the plant's joint-torque "
            f"limit {limit[j]:g} N m (the case's [limits]); re-plan with scripts/plan.py or raise the limit"
        )
    return peaks


@dataclasses.dataclass
class Setup:
    """A tracking run ready to go: the plant (possibly perturbed), reference and controller."""

    case: Case
    plan: Plan
    model: Model
    plant_model: Model
    problem: PlanProblem
    reference: Reference
    plant: object
    controller: ComputedTorque
    options: TrackOptions
    inertia_error: float
    seed: int


def prepare(
    case: Case,
    plan: Plan,
    *,
    model: Model,
    options: TrackOptions = DEFAULT_OPTIONS,
    inertia_error: float = 0.0,
    seed: int = 0,
    plant_factory: Callable[[Model], object] | None = None,
) -> Setup:
    """Build a tracking run of a case's plan and check its options (nothing is simulated or written).

    The planner's and the controller's model is ``model`` (nominal); the plant's is ``model`` or,
    with ``inertia_error`` > 0, a seeded perturbation of its masses and inertias (paper section 4.3).

    Args:
        case: the case (the plan must belong to it; see ``planning.load_plan``).
        plan: the plan.
        model: the nominal model.
        options: tracking options.
        inertia_error: relative error of the plant's masses and inertias, in [0, 1).
        seed: seed of the perturbation.
        plant_factory: builds the plant from a model (default ``plant.Plant(model=...)``).

    Returns:
        Setup.

    Raises:
        TrackingError: options that cannot run on this plant (periods vs. its timestep, ...).
        PlanError: a plan of another trajectory family than the case's, or one whose predicted peak
            torque exceeds the plant's joint-torque limit (``check_plan_torque``).
        ValueError: inertia_error outside [0, 1).
    """
    options.validate()
    plant_model = plant_model_for(model, inertia_error=inertia_error, seed=seed)
    if plant_factory is None:
        from mjdetumble.sim.plant import Plant

        plant = Plant(model=plant_model)
    else:
        plant = plant_factory(plant_model)
    options.check(timestep=plant.timestep, duration=case.duration)
    if hasattr(plant, "set_torque_limit"):
        plant.set_torque_limit(case.joint_torque_limit)  # the case's [limits]: MuJoCo saturates there
    problem = PlanProblem.for_plan(model, case, plan)
    check_family(plan, problem.family, where=f"plan for {plan.case!r}")
    check_plan_torque(plan, case, problem)
    if options.start_follows_plan and options.start_control_s > 0 and plan.torque_transient_s is not None:
        end = plan.torque_transient_s + START_MARGIN_S  # the plan's own measure (plans from before it: the fixed phase)
        if end > options.start_control_s:  # the fast start phase covers the plan's torque transients
            options = dataclasses.replace(options, start_control_s=math.ceil(end * 10) / 10)
    reference = Reference(problem, plan.x, dt=options.grid_dt(timestep=plant.timestep, duration=case.duration))
    controller = ComputedTorque(model, case.selected, kp=case.tracker["kp"], kd=case.tracker["kd"])
    return Setup(
        case=case, plan=plan, model=model, plant_model=plant_model, problem=problem, reference=reference, plant=plant,
        controller=controller, options=options, inertia_error=float(inertia_error), seed=int(seed),
    )


def run(
    setup: Setup,
    *,
    frame_every: float | None = None,
    on_frame: Callable[[object, dict], None] | None = None,
    progress: Callable[[dict], None] | None = None,
) -> CaseRun:
    """Simulate a prepared run and measure it.

    Args:
        setup: from ``prepare``.
        frame_every: see ``simulate``.
        on_frame: see ``simulate``.
        progress: see ``simulate``.

    Returns:
        CaseRun (its metrics also name the case, the models' digests, the perturbation and the gains). The
        periods, windows and steps in the metrics are those that ran (``options.phases_run``: the start phase
        as lengthened for the plan and cut at the run's end, None for a phase that did not run), not the options
        as given; ``inertia_error`` is the level asked for, ``plant_inertia_error_max`` the largest relative
        deviation of the plant's masses and principal moments that was drawn.
    """
    s = setup
    result = simulate(
        s.plant, s.reference, s.problem.state, controller=s.controller, options=s.options,
        frame_every=frame_every, on_frame=on_frame, progress=progress,
    )
    met = metrics(result, s.reference)
    met.update(
        case=s.case.name, case_digest=s.case.digest, model_digest=s.model.digest(), plant_model_digest=s.plant_model.digest(),
        inertia_error=s.inertia_error, plant_inertia_error_max=_drawn_error(s.model, s.plant_model), seed=s.seed,
        planned_cost=s.plan.cost, kp=s.case.tracker["kp"], kd=s.case.tracker["kd"],
        plant_timestep_s=s.plant.timestep,
        coast_timestep_s=s.plant.timestep * result.coast_steps if result.t[-1] > s.case.duration + 1e-9 else None,
        **result.phases,
    )
    return CaseRun(case=s.case, plan=s.plan, reference=s.reference, result=result, metrics=met, plant_model=s.plant_model)


def _drawn_error(model: Model, plant_model: Model) -> float:
    """The largest relative deviation of the plant's masses and principal moments from the nominal model's."""
    dm = np.abs(np.asarray(plant_model.mass, float) / np.asarray(model.mass, float) - 1.0)
    dj = np.abs(np.asarray(plant_model.inertia, float) / np.asarray(model.inertia, float) - 1.0)
    return float(max(dm.max(), dj.max()))


def run_case(case: Case, plan: Plan, *, model: Model, options: TrackOptions = DEFAULT_OPTIONS, **kwargs) -> CaseRun:
    """``prepare`` and ``run`` in one call.

    Args:
        case: the case.
        plan: its plan.
        model: the nominal model.
        options: tracking options.
        **kwargs: inertia_error, seed, plant_factory (to ``prepare``); frame_every, on_frame,
            progress (to ``run``).

    Returns:
        CaseRun.
    """
    run_keys = ("frame_every", "on_frame", "progress")
    setup = prepare(case, plan, model=model, options=options, **{k: v for k, v in kwargs.items() if k not in run_keys})
    return run(setup, **{k: v for k, v in kwargs.items() if k in run_keys})
