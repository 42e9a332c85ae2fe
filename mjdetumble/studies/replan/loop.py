"""The closed loop: the plant tracks the plan, the measured state is sampled, identified, re-planned and switched.

``closed_loop`` drives a MuJoCo plant with the computed-torque tracker on the measured state (the
sensors' readings, ``control.sensors``). Every ``id_sample_dt`` it keeps an identification sample.
At each re-plan time t_s it fits the inertial parameters to the samples (``analytic.identification``),
estimates the state on the identified model (the reading projected onto the loop closure), plans
the rest of the maneuver from there in the continuation family (``planning.continuation``: range
kept; angle, rate and acceleration matched, the acceleration being the one the running law
commands), and switches the tracker to the new plan and the identified model. Simulated time stands
still while it plans (the re-plan's wall time is recorded: a real controller would plan from a
predicted state, docs/replanning.md). After tf the joints are locked at the last plan's final
angles and the system coasts, as in the open-loop tracker.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from mjdetumble.analytic import identification as ID
from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import InitialState, state_from
from mjdetumble.analytic.state import NU_BASE, joint_index
from mjdetumble.control.computed_torque import ComputedTorque
from mjdetumble.control.sensors import Sensors
from mjdetumble.model.cases import Case
from mjdetumble.model.params import N_JOINTS, Model
from mjdetumble.planning.continuation import continuation, replan, warm_start
from mjdetumble.planning.trajectory import JointTrajectories, LockedPlan
from mjdetumble.studies.replan.options import ReplanError, ReplanOptions, ridge_for
from mjdetumble.studies.tracking.loop import Drive, simulate
from mjdetumble.util.timing import whole_steps

Segment = LockedPlan  # the reference being tracked: a plan in its family from t0 (s), locked at tf (s)


class _IdReadings:
    """The readings kept for identification: sample k at t_k = k id_sample_dt is the group of readings in (t_k - average, t_k]."""

    def __init__(self, sample_dt: float, average: float):
        self.dt, self.average = float(sample_dt), float(average)
        self.t: list[float] = []
        self.rows: list[tuple] = []

    def reading(self, t: float, *values) -> None:
        """Keep a reading (theta, nu, base position, attitude) at t, s, if it belongs to a sample."""
        g = np.ceil(t / self.dt - 1e-9)
        if g * self.dt - t <= self.average + 1e-9:
            self.t.append(t)
            self.rows.append(values)

    def window(self, t_start: float) -> ID.Samples:
        """The samples from ``t_start`` on (s), their readings grouped."""
        t = np.array(self.t)
        keep = np.flatnonzero(t >= t_start - 1e-9)
        th, nu, pos, q = (np.array([self.rows[i][j] for i in keep]) for j in range(4))
        return ID.Samples(th, nu, pos, q, groups=np.ceil(t[keep] / self.dt - 1e-9).astype(int))


@dataclasses.dataclass
class ClosedLoopResult:
    """What a closed-loop run measured (angles rad, rates rad/s, inertias kg m^2 inertial, times s).

    Attributes:
        switches: one dict per re-plan (time, identification and planning numbers, the torque step).
        skipped: one dict (t_s, message, wall_s) per re-plan that could not be made (the running plan went on).
        fits: the identifications, in the order of ``switches``.
        true_states: the plant's true (theta, nu, base_pos, base_quat) at each switch (for checks; the
            controller never sees them).
        segments: the references tracked, the first the nominal plan.
        tf_inertia, tf_omega_world, tf_base_x, tf_theta, tf_base_R: the plant at tf (None if it stopped earlier).
        end_inertia, end_omega_world, end_base_x: at the end.
        max_joint_torque_nm, joint_tracking_error_rad: over the maneuver.  max_hold_torque_nm: over the coast.
        momentum_drift: largest relative change of the momentum between the start and the end.
        sample_t, sample_omega_world: the base rate every ``sample_dt`` (inertial).
        wall_s: the run's wall time, s.
    """

    switches: list[dict]
    skipped: list[dict]
    fits: list[ID.Identification]
    true_states: list[tuple]
    segments: list[Segment]
    tf_inertia: np.ndarray | None
    tf_omega_world: np.ndarray | None
    tf_base_x: np.ndarray | None
    tf_theta: np.ndarray | None
    tf_base_R: np.ndarray | None
    end_inertia: np.ndarray
    end_omega_world: np.ndarray
    end_base_x: np.ndarray
    max_joint_torque_nm: float
    joint_tracking_error_rad: float
    max_hold_torque_nm: float | None
    momentum_drift: float
    sample_t: np.ndarray
    sample_omega_world: np.ndarray
    wall_s: float


def measured_state(model: Model, case: Case, theta: np.ndarray, nu: np.ndarray, *, base_pos, base_quat) -> InitialState:
    """The state estimate a re-plan starts from: a reading projected onto the loop closure, its momentum on ``model``.

    The remaining joints' angles are corrected (Newton) so the loop closes exactly, and all joint
    rates follow from the selected ones through velocity closure (a noisy reading closes neither).

    Args:
        model: the model the state's momentum is computed on (the identified one).
        case: the case (selected and remaining joints).
        theta: (14,) measured joint angles, rad.
        nu: (20,) measured quasi-velocities.
        base_pos: (3,) base CM, inertial, m.
        base_quat: (4,) measured base attitude.
    """
    theta_c, _ = K.solve_closure(model, np.asarray(theta, float), case.remaining, tol=1e-13, max_iter=20)
    N = K.closure_nullspace(K.forward(model, theta_c), case.selected)
    nu_c = np.concatenate([np.asarray(nu, float)[NU_BASE], N @ np.asarray(nu, float)[joint_index(case.selected)]])
    return state_from(model, theta_c, nu_c, base_pos=base_pos, base_quat=base_quat)


class ClosedLoopDrive(Drive):
    """The closed loop as a drive of the one plant loop (``tracking.simulate``).

    At each control update it reads the sensors and keeps identification readings; at a re-plan time it
    identifies, re-plans and switches the tracker.

    Args:
        plant, controller, track, state: as ``tracking.loop.Drive`` (``controller``: the nominal law; ``track``: the
            ``TrackOptions``, computed-torque mode).
        case: the case.  model: the nominal model (the first law's and the identification's prior).
        path: the nominal plan's ``LockedPlan``.  options: identification and re-planning.
        progress: optional callback(info) after each re-plan ({"replan": k, ...}).
    """

    def __init__(self, plant, controller: ComputedTorque, track, state: InitialState, *, case: Case, model: Model,
                 path: LockedPlan, options: ReplanOptions, progress=None):
        super().__init__(plant, controller, track, state)
        self.case, self.model, self.opt, self.progress = case, model, options, progress
        ts = plant.timestep
        self.ts = ts
        k_ctrl = whole_steps(track.control_dt, ts, "control period", error=ReplanError)
        k_id = whole_steps(options.id_sample_dt, ts, "identification sample interval", error=ReplanError)
        self.n_tf = whole_steps(case.duration, ts, "maneuver duration", error=ReplanError)
        self.replan_steps = [whole_steps(t, ts, "re-plan time", error=ReplanError) for t in options.replan_at]
        for n, name in [(k_id, "identification sample interval"), (self.n_tf, "maneuver duration")] + [
            (n, f"re-plan time {n * ts:g} s") for n in self.replan_steps
        ]:
            if n % k_ctrl:
                raise ReplanError(f"the {name} must be a whole number of control periods ({track.control_dt:g} s)")
        self.sel = np.asarray(case.selected)
        self.isel = joint_index(self.sel)
        self.gains = dict(kp=case.tracker["kp"], kd=case.tracker["kd"])
        self.ctrl = controller
        self.seg = path
        self.segments = [path]
        self.sensors = Sensors(options.sensor_noise, seed=options.noise_seed)
        self.ids = _IdReadings(options.id_sample_dt, options.average)
        self.ridge = options.ridge or ridge_for(options.sensor_noise)
        self.switches: list[dict] = []
        self.fits: list[ID.Identification] = []
        self.skipped: list[dict] = []  # re-plans that could not be made (the running plan went on)
        self.true_states: list[tuple] = []  # the plant's true (theta, nu, base_pos, base_quat) at each switch
        self.max_tau = self.max_err = 0.0
        self.max_hold = None

    def reference_at(self, sched, e: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference of the segment running at event e (the latest re-plan's)."""
        return self.seg.joints(sched.t[e])

    def switch(self, plant, step: int, theta_m, nu_m, quat_m, u_old: np.ndarray) -> None:
        """Identify, re-plan from the measured state and switch the tracker (at plant step ``step``)."""
        t = step * self.ts
        o, case = self.opt, self.case
        w0 = time.perf_counter()
        start = 0.0 if o.id_window is None else t - o.id_window
        samples = self.ids.window(start)
        fit = ID.identify(self.model, samples, ridge=self.ridge)
        id_wall = time.perf_counter() - w0
        idm = fit.model
        w1 = time.perf_counter()
        state = measured_state(idm, case, theta_m, nu_m, base_pos=plant.base_pos(), base_quat=quat_m)
        state_wall = time.perf_counter() - w1
        th_d, thd_d, thdd_d = self.seg.joints(t)
        start_error = float(np.abs(th_d - theta_m[self.sel]).max())
        acc = thdd_d + self.ctrl.kd * (thd_d - nu_m[self.isel]) + self.ctrl.kp * (th_d - theta_m[self.sel])
        t_local = t - self.seg.t0
        try:
            fam = continuation(self.seg.family, t_local, theta=state.theta[self.sel], theta_dot=state.theta_dot[self.sel],
                               theta_ddot=acc, x=self.seg.x, blend=o.blend)
            rp = replan(idm, case, state, fam, warm=warm_start(self.seg.family, self.seg.x, t_local, fam), goal=o.goal,
                        dt=o.rollout_dt, seed=o.planner_seed)
        except ValueError as exc:  # e.g. a joint measured on (or, with noise, past) its range's edge: keep the running plan
            self.skipped.append({"t_s": t, "message": f"{type(exc).__name__}: {exc}", "wall_s": time.perf_counter() - w0})
            return
        self.seg = LockedPlan(fam, rp.x, float(case.duration), t)
        self.segments.append(self.seg)
        self.ctrl = ComputedTorque(idm if o.switch_model else self.model, self.sel, **self.gains)
        th_d, thd_d, thdd_d = self.seg.joints(t)
        u_new = self.ctrl(theta_m, nu_m, th_d, thd_d, thdd_d)
        self.fits.append(fit)
        self.true_states.append((plant.joint_angles(), plant.nu(), plant.base_pos(), plant.base_quat()))
        self.switches.append({
            "t_s": t, "samples": samples.count, "readings": len(samples), "rank": fit.identifiability.rank,
            "condition": fit.identifiability.condition,
            "residual_rms": fit.residual_rms, "ridge": fit.ridge, "identify_wall_s": id_wall, "plan_wall_s": rp.wall_s,
            "wall_s": time.perf_counter() - w0, "planned_cost": rp.cost, "planned_transverse_fraction_tf": float(
                np.sqrt(max(rp.cost, 0.0))), "status": rp.status, "attempts": rp.attempts, "warm_cost": rp.warm_cost,
            "rollouts": rp.rollouts, "accepted": rp.accepted, "max_rate_rest": rp.max_rate_rest,
            "warm_rate_rest": rp.warm_rate_rest, "planned_peak_torque_nm": rp.peak_torque_nm,
            "torque_step_nm": float(np.abs(u_new - u_old).max()),
            "start_error_rad": start_error, "state_wall_s": state_wall,
        })
        if self.progress:
            self.progress({"replan": len(self.switches), **self.switches[-1]})

    def update(self, plant, sched, e: int) -> None:
        """One control update at event e (identification readings and re-plans included)."""
        step, t = int(sched.steps[e]), float(sched.t[e])
        period = sched.hold_steps[e] * sched.timestep
        theta_m, nu_m, quat_m = self.sensors.read(plant.joint_angles(), plant.nu(), plant.base_quat())
        maneuver = step < self.n_tf
        if maneuver:
            self.ids.reading(t, theta_m, nu_m, plant.base_pos(), quat_m)
        th_d, thd_d, thdd_d = self.seg.joints(t)
        u = self.ctrl(theta_m, nu_m, th_d, thd_d, thdd_d)
        if maneuver and step in self.replan_steps:
            self.switch(plant, step, theta_m, nu_m, quat_m, u)
            th_d, thd_d, thdd_d = self.seg.joints(t)
            u = self.ctrl(theta_m, nu_m, th_d, thd_d, thdd_d)
        tau = np.zeros(N_JOINTS)
        tau[self.sel] = self.hold(u, t, period)
        plant.set_joint_torques(tau)
        self.tau = tau
        peak = float(np.abs(tau).max())
        if maneuver:
            self.max_tau = max(self.max_tau, peak)
            self.max_err = max(self.max_err, float(np.abs(th_d - plant.joint_angles()[self.sel]).max()))
        else:
            self.max_hold = max(self.max_hold or 0.0, peak)


def closed_loop(
    plant, case: Case, plan_x: np.ndarray, *, model: Model, state: InitialState, family: JointTrajectories,
    options: ReplanOptions, track, progress: Callable[[dict], None] | None = None,
) -> ClosedLoopResult:
    """Run the plant in closed loop: track, identify, re-plan and switch at ``options.replan_at``, lock at tf, coast.

    The one plant loop (``tracking.simulate``) with ``ClosedLoopDrive``.

    Args:
        plant: a ``sim.plant.Plant`` (its masses are the true ones; the controller never reads them).
        case: the case.
        plan_x: (24,) the nominal plan's decision vector.
        model: the nominal model (the first tracker's and the identification's prior).
        state: the start state (the case's, on the nominal model).
        family: the nominal plan's family.
        options: identification and re-planning.
        track: ``studies.tracking.TrackOptions`` (control periods, hold, coast, stop time, sample_dt; computed torque).
        progress: optional callback(info): after each re-plan ({"replan": k, ...}) and about every 10
            simulated seconds ({"t", "t_end", "wall_s", ...}).

    Returns:
        ClosedLoopResult.

    Raises:
        ReplanError: options that cannot run on this plant.
        plant.PlantWarning: MuJoCo raised a warning during the run.
    """
    options.check(duration=case.duration)
    if track.mode != "computed_torque":
        raise ReplanError("the closed loop runs the computed-torque tracker (mode 'computed_torque')")
    path = LockedPlan(family, np.asarray(plan_x, float), float(case.duration))
    sel = np.asarray(case.selected)
    controller = ComputedTorque(model, sel, kp=case.tracker["kp"], kd=case.tracker["kd"])
    drives = []

    def make(plant_, controller_, track_, state_):
        drives.append(ClosedLoopDrive(plant_, controller_, track_, state_, case=case, model=model, path=path,
                                      options=options, progress=progress))
        return drives[-1]

    res = simulate(plant, path, state, controller=controller, options=track, progress=progress, drive=make)
    d = drives[0]
    P, L = res.momentum[:, :3], res.momentum[:, 3:]
    drift = max(np.linalg.norm(L[-1] - L[0]) / np.linalg.norm(L[0]),
                np.linalg.norm(P[-1] - P[0]) / max(np.linalg.norm(P[0]), 1e-300))
    tf_R = res.tf_base_R
    return ClosedLoopResult(
        switches=d.switches, skipped=d.skipped, fits=d.fits, true_states=d.true_states, segments=d.segments,
        tf_inertia=res.tf_inertia, tf_omega_world=res.tf_omega_world, tf_base_x=res.tf_base_x, tf_theta=res.tf_theta,
        tf_base_R=tf_R, end_inertia=res.end_inertia, end_omega_world=res.end_omega_world, end_base_x=res.end_base_x,
        max_joint_torque_nm=d.max_tau, joint_tracking_error_rad=d.max_err, max_hold_torque_nm=d.max_hold,
        momentum_drift=float(drift), sample_t=res.t, sample_omega_world=res.omega_world, wall_s=res.wall_s,
    )
