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
from mjdetumble.control.computed_torque import ComputedTorque, SampledHold
from mjdetumble.control.sensors import Sensors
from mjdetumble.model.cases import Case
from mjdetumble.model.params import N_JOINTS, Model
from mjdetumble.planning.continuation import continuation, replan, warm_start
from mjdetumble.planning.trajectory import JointTrajectories, is_locked
from mjdetumble.studies.replan.options import ReplanError, ReplanOptions, ridge_for
from mjdetumble.studies.tracking.options import coast_steps, start_steps
from mjdetumble.util.timing import whole_steps


@dataclasses.dataclass(frozen=True)
class Segment:
    """The reference being tracked: a plan in its family, started at ``t0`` (s), locked at ``tf`` (s)."""

    family: JointTrajectories
    x: np.ndarray
    t0: float
    tf: float

    @property
    def theta_f(self) -> np.ndarray:
        """(8,) the final angles, rad."""
        return self.family.final_angle(self.x)

    def joints(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference angle (rad), rate (rad/s) and acceleration (rad/s^2) of the 8 joints at t, s (the lock after tf)."""
        if is_locked(t, self.tf):
            z = np.zeros(self.family.n_joints)
            return self.theta_f, z, z.copy()
        th, thd, thdd = self.family.evaluate(self.x, np.array([t - self.t0]))
        return th[0], thd[0], thdd[0]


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


class _Loop:
    """The state of one closed-loop run (see ``closed_loop``)."""

    def __init__(self, plant, case: Case, plan_x: np.ndarray, family: JointTrajectories, *, model: Model,
                 options: ReplanOptions, track, progress):
        self.plant, self.case, self.model, self.opt, self.track, self.progress = plant, case, model, options, track, progress
        ts = plant.timestep
        self.ts = ts
        self.k_ctrl = whole_steps(track.control_dt, ts, "control period", error=ReplanError)
        self.k_lock = whole_steps(track.lock_control_dt, ts, "lock control period", error=ReplanError)
        self.n_start, self.k_start = start_steps(track, timestep=ts)  # the capture's transient at the start period
        self.k_id = whole_steps(options.id_sample_dt, ts, "identification sample interval", error=ReplanError)
        self.k_rec = whole_steps(track.sample_dt, ts, "sample interval", error=ReplanError)
        self.n_tf = whole_steps(case.duration, ts, "maneuver duration", error=ReplanError)
        self.n_end = whole_steps(track.end_time(case.duration), ts, "end time", error=ReplanError)
        # the locked coast at its own timestep (TrackOptions.coast_dt), as in the open-loop tracker
        after = self.n_end - self.n_tf
        self.k_coast = coast_steps(track, timestep=ts, offsets=(self.k_lock, self.k_rec, after) if after > 0 else ())
        self.replan_steps = [whole_steps(t, ts, "re-plan time", error=ReplanError) for t in options.replan_at]
        for n, name in [(self.k_id, "identification sample interval"), (self.n_tf, "maneuver duration")] + [
            (n, f"re-plan time {n * ts:g} s") for n in self.replan_steps
        ]:
            if n % self.k_ctrl:
                raise ReplanError(f"the {name} must be a whole number of control periods ({track.control_dt:g} s)")
        self.sel = np.asarray(case.selected)
        self.isel = joint_index(self.sel)
        gains = dict(kp=case.tracker["kp"], kd=case.tracker["kd"])
        self.gains = gains
        self.ctrl = ComputedTorque(model, self.sel, **gains)
        self.seg = Segment(family, np.asarray(plan_x, float), 0.0, float(case.duration))
        self.segments = [self.seg]
        self.hold = SampledHold(track.hold)
        self.sensors = Sensors(options.sensor_noise, seed=options.noise_seed)
        avg = options.average
        self.ids = _IdReadings(options.id_sample_dt, avg)
        self.ridge = options.ridge or ridge_for(options.sensor_noise)
        self.switches: list[dict] = []
        self.fits: list[ID.Identification] = []
        self.skipped: list[dict] = []  # re-plans that could not be made (the running plan went on)
        self.true_states: list[tuple] = []  # the plant's true (theta, nu, base_pos, base_quat) at each switch
        self.max_tau = self.max_err = 0.0
        self.max_hold = None
        self.rec_t: list[float] = []
        self.rec_w: list[np.ndarray] = []

    def read(self):
        p = self.plant
        return self.sensors.read(p.joint_angles(), p.nu(), p.base_quat())

    def switch(self, step: int, theta_m, nu_m, quat_m, u_old: np.ndarray) -> None:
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
        state = measured_state(idm, case, theta_m, nu_m, base_pos=self.plant.base_pos(), base_quat=quat_m)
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
        self.seg = Segment(fam, rp.x, t, float(case.duration))
        self.segments.append(self.seg)
        self.ctrl = ComputedTorque(idm if o.switch_model else self.model, self.sel, **self.gains)
        th_d, thd_d, thdd_d = self.seg.joints(t)
        u_new = self.ctrl(theta_m, nu_m, th_d, thd_d, thdd_d)
        self.fits.append(fit)
        p = self.plant
        self.true_states.append((p.joint_angles(), p.nu(), p.base_pos(), p.base_quat()))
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

    def control(self, step: int, period: float) -> None:
        """One control update at plant step ``step`` (identification samples and re-plans included)."""
        t = step * self.ts
        theta_m, nu_m, quat_m = self.read()
        maneuver = step < self.n_tf
        if maneuver:
            self.ids.reading(t, theta_m, nu_m, self.plant.base_pos(), quat_m)
        th_d, thd_d, thdd_d = self.seg.joints(t)
        u = self.ctrl(theta_m, nu_m, th_d, thd_d, thdd_d)
        if maneuver and step in self.replan_steps:
            self.switch(step, theta_m, nu_m, quat_m, u)
            th_d, thd_d, thdd_d = self.seg.joints(t)
            u = self.ctrl(theta_m, nu_m, th_d, thd_d, thdd_d)
        tau = np.zeros(N_JOINTS)
        tau[self.sel] = self.hold(u, t, period)
        self.plant.set_joint_torques(tau)
        peak = float(np.abs(tau).max())
        if maneuver:
            self.max_tau = max(self.max_tau, peak)
            self.max_err = max(self.max_err, float(np.abs(th_d - self.plant.joint_angles()[self.sel]).max()))
        else:
            self.max_hold = max(self.max_hold or 0.0, peak)


def closed_loop(
    plant, case: Case, plan_x: np.ndarray, *, model: Model, state: InitialState, family: JointTrajectories,
    options: ReplanOptions, track, progress: Callable[[dict], None] | None = None,
) -> ClosedLoopResult:
    """Run the plant in closed loop: track, identify, re-plan and switch at ``options.replan_at``, lock at tf, coast.

    Args:
        plant: a ``sim.plant.Plant`` (its masses are the true ones; the controller never reads them).
        case: the case.
        plan_x: (24,) the nominal plan's decision vector.
        model: the nominal model (the first tracker's and the identification's prior).
        state: the start state (the case's, on the nominal model).
        family: the nominal plan's family.
        options: identification and re-planning.
        track: ``studies.tracking.TrackOptions`` (control periods, hold, coast, stop time, sample_dt).
        progress: optional callback(info): after each re-plan ({"replan": k, ...}) and about every 10
            simulated seconds ({"t", "t_end", "wall_s"}).

    Returns:
        ClosedLoopResult.

    Raises:
        ReplanError: options that cannot run on this plant.
        plant.PlantWarning: MuJoCo raised a warning during the run.
    """
    options.check(duration=case.duration)
    lp = _Loop(plant, case, plan_x, family, model=model, options=options, track=track, progress=progress)
    w0 = time.perf_counter()
    plant.set_state(state)
    P0, L0 = plant.momentum()
    step, tf_vals, next_report = 0, None, 0.0
    try:
        while step < lp.n_end:
            maneuver = step < lp.n_tf
            k = (lp.k_start if step < lp.n_start else lp.k_ctrl) if maneuver else lp.k_lock
            lp.control(step, k * lp.ts)
            if step % lp.k_rec == 0:
                lp.rec_t.append(step * lp.ts)
                lp.rec_w.append(plant.base_omega_world())
            k = min(k, lp.n_end - step, (lp.n_tf - step) if maneuver else k)
            if not maneuver and lp.k_coast > 1:
                plant.set_timestep(lp.ts * lp.k_coast)
                plant.advance(k // lp.k_coast)
            else:
                plant.advance(k)
            step += k
            if step == lp.n_tf:
                plant.forward()
                tf_vals = (plant.locked_inertia(), plant.base_omega_world(), plant.base_rotation()[:, 0].copy(),
                           plant.joint_angles(), plant.base_rotation())
            if progress and step * lp.ts >= next_report:
                next_report += 10.0
                progress({"t": step * lp.ts, "t_end": lp.n_end * lp.ts, "wall_s": time.perf_counter() - w0})
    finally:
        plant.set_timestep(lp.ts)
    plant.forward()
    P1, L1 = plant.momentum()
    drift = max(np.linalg.norm(L1 - L0) / np.linalg.norm(L0), np.linalg.norm(P1 - P0) / max(np.linalg.norm(P0), 1e-300))
    tf_i, tf_w, tf_x, tf_th, tf_R = tf_vals if tf_vals is not None else (None,) * 5
    return ClosedLoopResult(
        switches=lp.switches, skipped=lp.skipped, fits=lp.fits, true_states=lp.true_states, segments=lp.segments, tf_inertia=tf_i,
        tf_omega_world=tf_w, tf_base_x=tf_x,
        tf_theta=tf_th, tf_base_R=tf_R, end_inertia=plant.locked_inertia(), end_omega_world=plant.base_omega_world(),
        end_base_x=plant.base_rotation()[:, 0].copy(), max_joint_torque_nm=lp.max_tau, joint_tracking_error_rad=lp.max_err,
        max_hold_torque_nm=lp.max_hold, momentum_drift=float(drift), sample_t=np.array(lp.rec_t),
        sample_omega_world=np.array(lp.rec_w).reshape(-1, 3), wall_s=time.perf_counter() - w0,
    )
