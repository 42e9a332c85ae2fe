"""One Monte Carlo trial: a perturbed plant tracks the nominal plan, then coasts (a pure function of its inputs)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from mjdetumble.analytic.spin import spin_axes
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.plan_file import Plan
from mjdetumble.studies import tracking
from mjdetumble.studies.robustness.bound import coast_envelope, predicted_residual
from mjdetumble.studies.robustness.draws import drawn_errors, trial_seed

_RECORD_METRICS = (
    "transverse_fraction", "transverse_fraction_tf", "final_omega_s_deg_s", "tracking_error_deg_s",
    "joint_tracking_error_rad", "max_joint_torque_nm", "weld_residual_m", "weld_residual_rad", "momentum_drift",
    "sim_time_s", "plant_model_digest",
)


def _track(setup: tracking.Setup) -> tracking.CaseRun:
    """The simulation of a trial (a seam for tests)."""
    return tracking.run(setup)


def empty_record(error: float, trial: int, seed: int, plant_seed: int) -> dict:
    """A trial's record before it runs (status "failed", every number None): what a lost worker leaves."""
    rec = {"error": float(error), "trial": int(trial), "seed": int(seed), "plant_seed": int(plant_seed),
           "status": "failed", "message": "", "mass_error": None, "inertia_error": None, "max_abs_error": None}
    rec.update({k: None for k in _RECORD_METRICS})
    rec.update(transverse_envelope=None, predicted_transverse_fraction_tf=None, final_spin_deg_s=None, wall_s=None)
    return rec


def run_trial(
    case: Case, plan: Plan, *, model: Model, error: float, trial: int, seed: int,
    options: tracking.TrackOptions | None = None, history: bool = True,
) -> dict:
    """One Monte Carlo trial: a perturbed plant tracks the nominal plan with the nominal controller, then coasts.

    A pure function of its arguments; it never raises on a failed simulation (the record says why).

    Args:
        case: the case.
        plan: its (nominal) plan.
        model: the nominal model (planner and controller).
        error: relative inertia error of the plant, in [0, 1).
        trial: the trial's index within its level.
        seed: the sweep's seed (see ``trial_seed``).
        options: tracking options (coast, stop time, ...; default ``TrackOptions()``).
        history: also return the base rate history (key ``history``: t (m,) s and omega_s (m, 3)
            rad/s in the plant's principal axes at tf, inertial, largest moment first, omega_s1 >= 0 at tf).

    Returns:
        dict: error, trial, seed, plant_seed, status ("ok" or "failed"), message, the drawn errors
        (mass_error (16,), inertia_error (16, 3), max_abs_error), the tracker's metrics
        (transverse_fraction at the end, transverse_fraction_tf, final_omega_s_deg_s,
        tracking_error_deg_s, joint_tracking_error_rad, ...), transverse_envelope (``coast_envelope`` at
        the end), predicted_transverse_fraction_tf (first-order rollout on the plant's model; None if
        the run stops before tf), final_spin_deg_s (|omega| at the end), wall_s. Failed trials carry None.
    """
    options = options or tracking.TrackOptions()
    plant_seed = trial_seed(seed, error, trial)
    rec = empty_record(error, trial, seed, plant_seed)
    t0 = time.perf_counter()
    try:
        plant_model = tracking.plant_model_for(model, inertia_error=error, seed=plant_seed)
        rec.update(drawn_errors(model, plant_model))
        setup = tracking.prepare(case, plan, model=model, options=options, inertia_error=error, seed=plant_seed)
        run = _track(setup)
        m, res = run.metrics, run.result
        rec.update({k: m[k] for k in _RECORD_METRICS})
        rec["transverse_envelope"] = coast_envelope(res.end_inertia, res.end_omega_world)
        rec["final_spin_deg_s"] = float(np.degrees(np.linalg.norm(res.end_omega_world)))
        if res.tf_inertia is not None:
            r, _ = predicted_residual(setup.problem, plan.x, setup.plant_model, dt=options.reference_dt)
            rec["predicted_transverse_fraction_tf"] = float(np.linalg.norm(r))
        numbers = [rec["transverse_fraction"], rec["tracking_error_deg_s"], rec["momentum_drift"], *rec["final_omega_s_deg_s"]]
        if not np.all(np.isfinite(numbers)):
            raise FloatingPointError(f"non-finite result (transverse fraction {rec['transverse_fraction']})")
        if history:
            at_tf = res.tf_inertia is not None
            I_ax, w_ax, x_ax = ((res.tf_inertia, res.tf_omega_world, res.tf_base_x) if at_tf
                                else (res.end_inertia, res.end_omega_world, res.end_base_x))
            axes = spin_axes(I_ax, w_ax, x_ax)
            rec["history"] = {"t": res.t, "omega_s": res.omega_world @ axes}
        rec["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - a failed trial is data; the sweep goes on
        rec.update({k: None for k in _RECORD_METRICS})
        rec.update(transverse_envelope=None, predicted_transverse_fraction_tf=None, final_spin_deg_s=None)
        rec.pop("history", None)
        rec["status"] = "failed"
        rec["message"] = f"{type(exc).__name__}: {exc}"
    rec["wall_s"] = time.perf_counter() - t0
    return rec


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """Everything one trial needs (picklable; sent to a worker process or a Dask worker)."""

    case: Case
    plan: Plan
    model: Model
    options: tracking.TrackOptions
    error: float
    trial: int
    seed: int
    history: bool = True


def run_spec(spec: TrialSpec) -> dict:
    """``run_trial`` of a TrialSpec (the function the runners map)."""
    return run_trial(spec.case, spec.plan, model=spec.model, error=spec.error, trial=spec.trial, seed=spec.seed,
                     options=spec.options, history=spec.history)
