"""One closed-loop trial on a perturbed plant (the robustness study's plants and seeds), and its record."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from mjdetumble.analytic import identification as ID
from mjdetumble.analytic.spin import omega_principal, transverse_fraction
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.plan_file import Plan
from mjdetumble.planning.problem import PlanProblem
from mjdetumble.planning.trajectory import JointTrajectories
from mjdetumble.studies import tracking
from mjdetumble.studies.replan.loop import ClosedLoopResult, closed_loop, measured_state
from mjdetumble.studies.replan.options import ReplanOptions
from mjdetumble.studies.robustness.bound import coast_envelope, predicted_residual
from mjdetumble.studies.robustness.draws import drawn_errors, trial_seed

_NUMBERS = (
    "transverse_fraction", "transverse_fraction_tf", "final_omega_s_deg_s", "transverse_envelope", "final_spin_deg_s",
    "predicted_transverse_fraction_tf", "open_loop_predicted_transverse_fraction_tf", "tracking_error_deg_s",
    "joint_tracking_error_rad", "max_joint_torque_nm", "max_hold_torque_nm", "momentum_drift", "replans", "replan_wall_s",
    "max_torque_step_nm", "id_locked_inertia_error_tf", "id_axis_angle_deg_tf", "nominal_locked_inertia_error_tf",
    "nominal_axis_angle_deg_tf", "plant_model_digest",
)


def run_plant(plant, case: Case, plan: Plan, *, model: Model, options: ReplanOptions,
              track: tracking.TrackOptions, family: JointTrajectories | None = None, progress=None) -> ClosedLoopResult:
    """A closed-loop run of a case's nominal plan on a plant (``closed_loop`` from the case's start state).

    ``family`` is the plan's trajectory family (default: the case's, ``PlanProblem(model, case).family``).
    """
    problem = PlanProblem(model, case, family=family) if family is not None else PlanProblem.for_plan(model, case, plan)
    return closed_loop(plant, case, plan.x, model=model, state=problem.state, family=problem.family, options=options,
                       track=track, progress=progress)


def replan_metrics(res: ClosedLoopResult, *, case: Case, model: Model, plant_model: Model, plant_mj_model: Model,
                   plan: Plan, rollout_dt: float, family: JointTrajectories | None = None) -> dict:
    """The numbers of a closed-loop run (JSON-ready).

    Keys: transverse_fraction (end) and transverse_fraction_tf in the plant's principal axes (MuJoCo's
    locked inertia), final_omega_s_deg_s, transverse_envelope (``coast_envelope`` at the end),
    final_spin_deg_s; predicted_transverse_fraction_tf (the last plan rolled out on the TRUE plant
    model from the true state at its switch: what perfect tracking would give) and
    open_loop_predicted_transverse_fraction_tf (the nominal plan on the plant, no re-plan);
    replans, replan_wall_s (the longest, identification + planning), max_torque_step_nm (at a switch),
    skipped_replans (re-plans that could not be made);
    id_locked_inertia_error_tf and id_axis_angle_deg_tf (the last identified model's locked inertia at the
    tf angles against MuJoCo's at tf, relative with the scale removed, and its maximum axis in degrees),
    the same for the nominal model; joint_tracking_error_rad, max_joint_torque_nm, max_hold_torque_nm,
    momentum_drift; switches (one dict per re-plan).

    Args:
        res: the run.
        case: the case.
        model: the nominal model.
        plant_model: the plant's model (for the predictions only).
        plant_mj_model: the masses and inertias MuJoCo compiled for the plant, as a Model (the check of the identification).
        plan: the nominal plan.
        rollout_dt: step of the predictions' rollouts, s.
        family: the nominal plan's family (default: the case's).
    """
    end_ws = omega_principal(res.end_inertia, res.end_omega_world, res.end_base_x)
    out = {"transverse_fraction": transverse_fraction(end_ws), "final_omega_s_deg_s": np.degrees(end_ws).tolist(),
           "transverse_envelope": coast_envelope(res.end_inertia, res.end_omega_world),
           "final_spin_deg_s": float(np.degrees(np.linalg.norm(res.end_omega_world))), "transverse_fraction_tf": None,
           "tracking_error_deg_s": None, "replans": len(res.switches), "switches": res.switches,
           "skipped_replans": res.skipped,
           "replan_wall_s": max((s["wall_s"] for s in res.switches), default=None),
           "max_torque_step_nm": max((s["torque_step_nm"] for s in res.switches), default=None),
           "joint_tracking_error_rad": res.joint_tracking_error_rad, "max_joint_torque_nm": res.max_joint_torque_nm,
           "max_hold_torque_nm": res.max_hold_torque_nm, "momentum_drift": res.momentum_drift,
           "plant_model_digest": plant_model.digest()}
    nominal = PlanProblem(model, case, family=family) if family is not None else PlanProblem.for_plan(model, case, plan)
    r0, _ = predicted_residual(nominal, plan.x, plant_model, dt=rollout_dt)
    out["open_loop_predicted_transverse_fraction_tf"] = float(np.linalg.norm(r0))
    out["predicted_transverse_fraction_tf"] = out["open_loop_predicted_transverse_fraction_tf"]
    if res.switches:
        th, nu, pos, q = res.true_states[-1]
        truth = measured_state(plant_model, case, th, nu, base_pos=pos, base_quat=q)
        seg = res.segments[-1]
        r, ok = PlanProblem(plant_model, case, dt=rollout_dt, state=truth, family=seg.family).residual(seg.x[None])
        out["predicted_transverse_fraction_tf"] = float(np.linalg.norm(r[0])) if ok[0] else None
    if res.tf_inertia is None:  # a run stopped before tf predicts nothing it can be compared with (as the open loop)
        out["predicted_transverse_fraction_tf"] = None
    for key in ("id", "nominal"):
        out[f"{key}_locked_inertia_error_tf"] = out[f"{key}_axis_angle_deg_tf"] = None
    if res.tf_inertia is not None:
        ws = omega_principal(res.tf_inertia, res.tf_omega_world, res.tf_base_x)
        out["transverse_fraction_tf"] = transverse_fraction(ws)
        I_mj = res.tf_inertia
        for key, m in (("nominal", model), ("id", res.fits[-1].model if res.fits else None)):
            if m is not None:
                rel, ang = ID.inertia_error(ID.locked_inertia_inertial(m, res.tf_theta, res.tf_base_R), I_mj)
                out[f"{key}_locked_inertia_error_tf"], out[f"{key}_axis_angle_deg_tf"] = rel, ang
        # MuJoCo's compiled parameters against the plant model it was built from (same geometry): a consistency check
        rel, _ = ID.inertia_error(ID.locked_inertia_inertial(plant_mj_model, res.tf_theta, res.tf_base_R), I_mj)
        out["mujoco_locked_inertia_consistency_tf"] = rel
    return out


def compiled_model(plant, model: Model) -> Model:
    """The masses and principal inertias MuJoCo compiled for the plant's bodies, on ``model``'s geometry."""
    ids = np.array([plant.body_id[n] for n in plant.body_id])
    return model.replace(mass=np.asarray(plant.mj.body_mass[ids], float), inertia=np.asarray(plant.mj.body_inertia[ids], float))


def empty_record(error: float, trial: int, seed: int, plant_seed: int) -> dict:
    """A trial's record before it runs (status "failed", every number None)."""
    rec = {"error": float(error), "trial": int(trial), "seed": int(seed), "plant_seed": int(plant_seed), "status": "failed",
           "message": "", "mass_error": None, "inertia_error": None, "max_abs_error": None, "switches": [], "skipped_replans": [],
           "wall_s": None}
    rec.update({k: None for k in _NUMBERS})
    return rec


def run_trial(case: Case, plan: Plan, *, model: Model, error: float, trial: int, seed: int, options: ReplanOptions,
              track: tracking.TrackOptions | None = None, history: bool = False,
              family: JointTrajectories | None = None, plant_seed: int | None = None) -> dict:
    """One closed-loop trial: plant k of level ``error`` of a sweep seeded ``seed`` (the robustness study's plant).

    Never raises on a failed run (the record says why). ``history`` adds t (m,) s and omega_world (m, 3)
    rad/s; ``family`` is the plan's family (default: the case's); ``plant_seed`` overrides the plant's
    seed (``track.py --seed``: the plant of ``tracking.plant_model_for(..., seed=plant_seed)``).

    Returns:
        dict: error, trial, seed, plant_seed, status, message, the drawn errors and ``replan_metrics``, wall_s.
    """
    from mjdetumble.sim.plant import Plant

    track = track or tracking.TrackOptions()
    plant_seed = trial_seed(seed, error, trial) if plant_seed is None else int(plant_seed)
    rec = empty_record(error, trial, seed, plant_seed)
    t0 = time.perf_counter()
    try:
        plant_model = tracking.plant_model_for(model, inertia_error=error, seed=plant_seed)
        rec.update(drawn_errors(model, plant_model))
        plant = Plant(model=plant_model)
        noise_opts = dataclasses.replace(options, noise_seed=plant_seed ^ options.noise_seed)
        res = run_plant(plant, case, plan, model=model, options=noise_opts, track=track, family=family)
        rec.update(replan_metrics(res, case=case, model=model, plant_model=plant_model,
                                  plant_mj_model=compiled_model(plant, model), plan=plan, rollout_dt=options.rollout_dt,
                                  family=family))
        if not np.isfinite(rec["transverse_fraction"]):
            raise FloatingPointError(f"non-finite result (transverse fraction {rec['transverse_fraction']})")
        if history:
            rec["history"] = {"t": res.sample_t, "omega_world": res.sample_omega_world}
        rec["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - a failed trial is data; the sweep goes on
        rec.update({k: None for k in _NUMBERS})
        rec["status"], rec["message"] = "failed", f"{type(exc).__name__}: {exc}"
    rec["wall_s"] = time.perf_counter() - t0
    return rec


@dataclasses.dataclass(frozen=True)
class ReplanSpec:
    """Everything one closed-loop trial needs (picklable, for the robustness runners)."""

    case: Case
    plan: Plan
    model: Model
    options: ReplanOptions
    track: tracking.TrackOptions
    error: float
    trial: int
    seed: int
    family: JointTrajectories | None = None


def run_spec(spec: ReplanSpec) -> dict:
    """``run_trial`` of a ReplanSpec (the function the runners map)."""
    return run_trial(spec.case, spec.plan, model=spec.model, error=spec.error, trial=spec.trial, seed=spec.seed,
                     options=spec.options, track=spec.track, family=spec.family)


@dataclasses.dataclass(frozen=True)
class ClosedLoopTrials:
    """What the one sweep (``robustness.sweep(closed_loop=...)``) needs to run closed-loop trials."""

    options: ReplanOptions
    run = staticmethod(run_spec)
    empty = staticmethod(empty_record)

    def specs(self, case: Case, plan: Plan, *, model: Model, track: tracking.TrackOptions, errors, trials: int,
              seed: int) -> list[ReplanSpec]:
        """One spec per plant: plant k of level e, the open-loop sweep's (``trial_seed``)."""
        family = plan_family(model, case, plan)
        return [ReplanSpec(case, plan, model, self.options, track, e, k, seed, family) for e in errors for k in range(trials)]

    def meta(self, case: Case, plan: Plan, *, model: Model) -> dict:
        """The result file's closed-loop keys: the options and the plan's family."""
        return {"replan": self.options.to_json(), "plan_family": plan_family(model, case, plan).spec()}


def plan_family(model: Model, case: Case, plan: Plan) -> JointTrajectories:
    """The trajectory family a plan was made in: the one its file records, else (an older file) the paper's.

    The paper's family starts at rest acceleration with the range centred on the case's initial angles.
    """
    spec = getattr(plan, "family", None)
    if spec:
        from mjdetumble.planning.plan_file import family_from_spec

        return family_from_spec(spec)
    from mjdetumble.analytic.initial import initial_state

    st = initial_state(model, case)
    sel = case.selected
    return JointTrajectories.from_initial(st.theta[sel], st.theta_dot[sel], half_range=case.range_rad, duration=case.duration)
