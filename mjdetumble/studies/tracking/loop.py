"""The tracking loop: the plant along a reference, the controller updated every control period, lock, coast.

``simulate`` turns every event of the run (control updates, samples, the planned grid, frames) into
an integer plant step (``schedule``), advances the plant from event to event, updates the drive
(``Drive``: computed torque into the motors or PD servo targets) and records (``result.Recorder``).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from mjdetumble.analytic.initial import InitialState
from mjdetumble.analytic.spin import omega_principal, transverse_fraction
from mjdetumble.control.computed_torque import ComputedTorque, SampledHold, joint_inertias
from mjdetumble.model.params import N_JOINTS
from mjdetumble.planning.trajectory import LockedPlan
from mjdetumble.studies.tracking.options import (
    DEFAULT_OPTIONS,
    TrackingError,
    TrackOptions,
    coast_steps,
    end_steps,
    maneuver_control_steps,
    phases_run,
    start_steps,
)
from mjdetumble.studies.tracking.reference import Reference
from mjdetumble.studies.tracking.result import Recorder, TrackResult
from mjdetumble.util.timing import whole_steps


def principal_rate(plant) -> np.ndarray:
    """(3,) base angular velocity in the principal axes of the plant's locked inertia now, rad/s.

    The spin axes of ``mjdetumble.analytic.spin`` (largest moment first, omega_s1 >= 0, p2 on the
    base's +x side); from MuJoCo's data (needs ``plant.forward()``).
    """
    return omega_principal(plant.locked_inertia(), plant.base_omega_world(), plant.base_rotation()[:, 0])


@dataclasses.dataclass(frozen=True)
class Schedule:
    """Every event of a run as an integer plant step, with what happens there (e events).

    Attributes:
        timestep: plant timestep, s.
        k_coast: plant steps per physics step of the coast (``options.coast_steps``; 1: the plant's own timestep).
        n_maneuver: tf, plant steps.  n_end: end of the run, plant steps.
        k_control: control period of the maneuver (after its start phase), steps.  k_lock: of the lock, steps.
        steps: (e,) the events' plant steps, increasing.  t: (e,) their times, s.
        hold_steps: (e,) at a control update, the steps until the next one (the hold's period); 0 elsewhere.
        control, sample, grid, frame: (e,) bool, what happens at each event.
        theta_d, theta_d_dot, theta_d_ddot: (e, 8) the reference there (rad, rad/s, rad/s^2).
    """

    timestep: float
    k_coast: int
    n_maneuver: int
    n_end: int
    k_control: int
    k_lock: int
    steps: np.ndarray
    t: np.ndarray
    hold_steps: np.ndarray
    control: np.ndarray
    sample: np.ndarray
    grid: np.ndarray
    frame: np.ndarray
    theta_d: np.ndarray
    theta_d_dot: np.ndarray
    theta_d_ddot: np.ndarray


def schedule(reference: Reference | LockedPlan, options: TrackOptions, *, timestep: float,
             frame_every: float | None = None) -> Schedule:
    """The events of a run on a plant of ``timestep`` s (no frames if ``frame_every`` is None or 0).

    ``reference``: a ``Reference`` (its planned grid becomes events too) or a bare ``LockedPlan`` (no grid: the
    closed loop, whose reference changes at each re-plan).

    Raises:
        TrackingError: a period, the grid step, the frame interval or the end is not a whole number of steps.
    """
    ts = timestep
    path = getattr(reference, "path", reference)
    n_man = whole_steps(path.tf, ts, "maneuver duration", error=TrackingError)
    k_ctrl = whole_steps(options.control_dt, ts, "control period", error=TrackingError)
    k_lock = whole_steps(options.lock_control_dt, ts, "lock control period", error=TrackingError)
    k_samp = whole_steps(options.sample_dt, ts, "sample interval", error=TrackingError)
    grid_h = getattr(reference, "grid_dt", None)
    k_grid = whole_steps(grid_h, ts, "reference grid step", error=TrackingError) if grid_h else 0
    k_frame = whole_steps(frame_every, ts, "frame interval", error=TrackingError) if frame_every else 0
    n_end = end_steps(options, timestep=ts, duration=path.tf)

    ctrl = np.concatenate([maneuver_control_steps(options, timestep=ts, n_maneuver=min(n_man, n_end)),
                           np.arange(n_man, n_end, k_lock)])
    samp = np.concatenate([np.arange(0, n_end + 1, k_samp), [min(n_man, n_end), n_end]])
    grid = np.arange(0, min(n_man, n_end) + 1, k_grid) if k_grid else np.zeros(0, int)
    frame = np.arange(0, n_end + 1, k_frame) if k_frame else np.zeros(0, int)
    events = np.unique(np.concatenate([ctrl, samp, grid, frame]).astype(int))
    # each control update's hold: up to the next update (the lock's period after the last one)
    hold_steps = np.zeros(events.size, int)
    n_start, k_start = start_steps(options, timestep=ts)
    if ctrl.size:  # the last update's period is the one that applies there (a run may stop before tf)
        last = ctrl[-1]
        nxt = np.append(ctrl[1:], last + (k_lock if last >= n_man else k_start if last < n_start else k_ctrl))
    else:
        nxt = ctrl
    hold_steps[np.searchsorted(events, ctrl)] = nxt - ctrl
    k_coast = coast_steps(options, timestep=ts, offsets=events[events > n_man] - n_man)
    theta_d, theta_d_dot, theta_d_ddot = path.at(events * ts)
    return Schedule(
        timestep=ts, k_coast=k_coast, n_maneuver=n_man, n_end=n_end, k_control=k_ctrl, k_lock=k_lock, steps=events, t=events * ts,
        hold_steps=hold_steps, control=np.isin(events, ctrl), sample=np.isin(events, samp), grid=np.isin(events, grid),
        frame=np.isin(events, frame),
        theta_d=theta_d, theta_d_dot=theta_d_dot, theta_d_ddot=theta_d_ddot,
    )


class Drive:
    """What the controller does to the plant at each control update.

    ``"computed_torque"``: the law's torques on the controlled joints (zero on the others), held
    over the coming period by ``SampledHold``. ``"pd"``: the motors become position servos
    (stiffness K_P I_j, damping K_D I_j, I_j from ``joint_inertias`` at the start state) whose
    targets theta_d + (K_D / K_P) theta_d_dot are set at each update.

    Args:
        plant: the plant (its state already set to ``state``).
        controller: the computed-torque law (its gains and selection are also the PD baseline's).
        options: mode and hold.
        state: the start state.
    """

    def __init__(self, plant, controller: ComputedTorque, options: TrackOptions, state: InitialState):
        self.controller, self.mode = controller, options.mode
        sel = controller.selected
        if self.mode == "pd":
            gain = joint_inertias(controller.model, state.theta, sel)
            plant.set_position_servos(sel, controller.kp * gain, controller.kd * gain)
            self.lead = controller.kd / controller.kp  # servo target theta_d + lead * theta_d_dot
        self.hold = SampledHold(options.hold)
        self.tau = np.zeros(N_JOINTS)
        limit = plant.torque_limit() if hasattr(plant, "torque_limit") else np.full(N_JOINTS, np.inf)
        self.limit = np.asarray(limit, float)[sel]
        self.saturated = np.zeros(sel.size, int)  # maneuver control periods with the commanded torque over the limit
        self.saturated_any = 0
        self.periods = 0

    def reference_at(self, sched: Schedule, e: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference (angle, rate, acceleration) at event e: the schedule's (a closed loop's changes)."""
        return sched.theta_d[e], sched.theta_d_dot[e], sched.theta_d_ddot[e]

    def update(self, plant, sched: Schedule, e: int) -> None:
        """The control update at event e of the schedule (the plant at that event's step)."""
        sel = self.controller.selected
        th_d, thd_d = sched.theta_d[e], sched.theta_d_dot[e]
        if self.mode == "pd":
            plant.set_servo_targets(sel, th_d + self.lead * thd_d)
            return
        period = sched.hold_steps[e] * sched.timestep
        tau = np.zeros(N_JOINTS)
        u = self.controller(plant.joint_angles(), plant.nu(), th_d, thd_d, sched.theta_d_ddot[e])
        tau[sel] = self.hold(u, sched.t[e], period)
        if sched.steps[e] < sched.n_maneuver:
            over = np.abs(tau[sel]) > self.limit
            self.saturated += over
            self.saturated_any += int(over.any())
            self.periods += 1
        plant.set_joint_torques(tau)
        self.tau = tau

    def torque(self, plant) -> np.ndarray:
        """(14,) joint torques now, N m: held since the last update, or the servos' (after ``plant.forward()``)."""
        if self.mode == "pd":
            self.tau = plant.joint_actuator_torques()
        return self.tau


class _Progress:
    """Calls ``progress`` about every ``every`` simulated seconds and at the end (see ``simulate``)."""

    def __init__(self, progress: Callable[[dict], None] | None, every: float, sched: Schedule, selected: np.ndarray):
        self.progress, self.every, self.sched, self.selected = progress, every, sched, selected
        self.next = 0.0
        self.wall0 = time.perf_counter()

    def __call__(self, t: float, step: int, theta_d: np.ndarray, theta: np.ndarray, tau: np.ndarray) -> None:
        if not (self.progress and (t >= self.next or step == self.sched.n_end)):
            return
        self.next += self.every
        self.progress(
            dict(t=t, t_end=self.sched.n_end * self.sched.timestep, wall_s=time.perf_counter() - self.wall0,
                 joint_error=float(np.abs(theta_d - theta[self.selected]).max()), torque=float(np.abs(tau).max()))
        )


def _frame_info(plant, t: float, locked: bool) -> dict:
    """The ``on_frame`` info of ``simulate`` at t, s."""
    ws = principal_rate(plant)
    return dict(t=t, phase="coast" if locked else "maneuver", omega_s=ws, transverse=transverse_fraction(ws))


def simulate(
    plant,
    reference: Reference,
    state: InitialState,
    *,
    controller: ComputedTorque,
    options: TrackOptions = DEFAULT_OPTIONS,
    frame_every: float | None = None,
    on_frame: Callable[[object, dict], None] | None = None,
    progress: Callable[[dict], None] | None = None,
    progress_every: float = 10.0,
    drive: Callable[..., Drive] = Drive,
) -> TrackResult:
    """Run the plant along a reference: maneuver to tf, lock, coast (the one plant loop, open and closed).

    Args:
        plant: a ``plant.Plant`` (its masses may differ from the controller's model).
        reference: the plan's reference.
        state: the initial state the plant starts from (the case's, closure-consistent).
        controller: the computed-torque law on the nominal model (its gains and selection are also
            the PD baseline's).
        options: control periods, sampling, coast, mode, hold.
        frame_every: call ``on_frame`` every this many simulated seconds (a multiple of the plant
            timestep), from t = 0 on.
        on_frame: callback(plant, info) with info keys t (s), phase ("maneuver"/"coast"),
            omega_s (3,) rad/s (``principal_rate``), transverse (fraction); the plant's derived
            quantities are current.
        progress: callback(info) about every ``progress_every`` simulated seconds, info keys t,
            t_end, wall_s (s), joint_error (rad, max over the controlled joints now), torque (N m, max now).
        progress_every: s.
        drive: makes the ``Drive`` from (plant, controller, options, state): what happens at each control update
            (``Drive``: the law on the true state along the schedule's reference; the closed loop's drive,
            ``studies.replan.loop``, reads sensors, identifies and re-plans).

    Returns:
        TrackResult.

    Raises:
        TrackingError: bad options.
        plant.PlantWarning: MuJoCo raised a warning (instability) during the run.
    """
    options.validate()
    sched = schedule(reference, options, timestep=plant.timestep, frame_every=frame_every if on_frame else None)
    plant.set_state(state)
    drive = drive(plant, controller, options, state)
    rec = Recorder(int(sched.sample.sum()), controller.selected.size)
    report = _Progress(progress, progress_every, sched, controller.selected)
    frames = step = 0
    try:
        for e, ev in enumerate(sched.steps):
            if ev > step:
                if step >= sched.n_maneuver and sched.k_coast > 1:  # the locked coast: its own timestep
                    plant.set_timestep(sched.timestep * sched.k_coast)
                    plant.advance(int(ev - step) // sched.k_coast)
                else:
                    plant.advance(int(ev - step))
                step = int(ev)
            if sched.control[e]:
                drive.update(plant, sched, e)
            if not (sched.sample[e] or sched.grid[e] or sched.frame[e]):
                continue
            plant.forward()
            t, tau = sched.t[e], drive.torque(plant)
            if sched.grid[e]:
                rec.grid(plant, t)
            if step == sched.n_maneuver:
                rec.at_tf(plant)
            if sched.sample[e]:
                theta_d = drive.reference_at(sched, e)[0]
                theta = rec.sample(plant, t, theta_d, tau)
                report(t, step, theta_d, theta, tau)
            if sched.frame[e]:
                on_frame(plant, _frame_info(plant, t, step >= sched.n_maneuver))
                frames += 1
    finally:
        plant.set_timestep(sched.timestep)
    wall = time.perf_counter() - report.wall0
    hold = options.hold if options.mode == "computed_torque" else "servo"
    ran = phases_run(options, timestep=sched.timestep, n_maneuver=sched.n_maneuver, n_end=sched.n_end)
    out = rec.result(
        plant, tf=reference.tf, mode=options.mode, hold=hold, control_dt=ran["control_dt_s"], frames=frames, wall_s=wall
    )
    out.phases = ran
    out.torque_limit = drive.limit.copy()
    out.coast_steps = sched.k_coast
    if options.mode == "computed_torque":
        out.saturated_periods, out.control_periods, out.saturated_any = drive.saturated.copy(), drive.periods, drive.saturated_any
    return out
