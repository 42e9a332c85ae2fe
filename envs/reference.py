"""The scripted baseline of DualArmDetumble-v0: a case's plan tracked by the paper's computed-torque law.

``PlanTracker`` holds a plan's reference theta_d(t) (the selected joints' trajectory to tf, then
the final angles at rest: the lock) and the computed-torque law of ``mjdetumble.control.computed_torque`` on the
NOMINAL analytic model, with a sampled hold. The environment uses it for its residual action mode;
``ReferencePolicy`` wraps it as an observation -> action policy for the torque mode, the baseline
learners should beat. No MuJoCo here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjdetumble.analytic import dynamics as D
from mjdetumble.analytic.state import joint_index
from mjdetumble.control.computed_torque import ComputedTorque, SampledHold, computed_torque
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.plan_file import Plan, PlanError
from mjdetumble.planning.problem import PlanProblem, resolve_plan
from mjdetumble.planning.trajectory import LockedPlan


def plan_for(case: Case, model: Model, plan: str | Path | Plan | None = None) -> Plan:
    """The plan a case is tracked along: a given Plan, a plan file, or the one shipped for the case.

    Args:
        case: the case.
        model: the nominal model (the plan must have been made for it).
        plan: a ``Plan``, a plan file path, or None for ``mjdetumble/planning/plans/<case>.json``.

    Returns:
        The plan, checked against the case and the model.

    Raises:
        PlanError: no plan shipped for the case, or the plan belongs to another case or model, or was made
            in another trajectory family than the case's (``[trajectory]``; ``planning.plan_file.check_family``).
    """
    return resolve_plan(case, model, plan)[0]


class PlanTracker:
    """A plan's reference and the computed-torque law that tracks it (paper eq. 44).

    Args:
        case: the case (its gains ``case.tracker`` kp, kd are used).
        model: the nominal analytic model the controller believes in.
        plan: the case's plan (see ``plan_for``).
        hold: ``"predictive"`` or ``"zoh"`` (``control.SampledHold``).

    Attributes:
        tf: end of the maneuver, s; from then on the reference is the lock (theta_f, 0, 0).
        selected: (8,) indices of the controlled joints (case order).
        theta_f: (8,) final angles of the controlled joints, rad.
    """

    def __init__(self, case: Case, model: Model, plan: Plan, *, hold: str = "predictive"):
        self.problem = PlanProblem.for_plan(model, case, plan)
        self.family = self.problem.family
        self.x = np.asarray(plan.x, float)
        self.tf = float(case.duration)
        self.selected = np.asarray(case.selected, dtype=int)
        self.path = LockedPlan(self.family, self.x, self.tf)  # the one reference-with-lock (planning.trajectory)
        self.theta_f = self.path.theta_f
        self.controller = ComputedTorque(model, self.selected, kp=case.tracker["kp"], kd=case.tracker["kd"])
        self.hold = SampledHold(hold)

    def reset(self) -> None:
        """Forget the hold's previous update (start of an episode)."""
        self.hold.reset()

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference angle (rad), rate (rad/s), acceleration (rad/s^2) of the 8 controlled joints at t, s."""
        return self.path.joints(t)

    def torque(self, theta: np.ndarray, nu: np.ndarray, t: float, period: float) -> np.ndarray:
        """Torques of the controlled joints to hold over the coming period.

        Args:
            theta: (14,) measured joint angles H2..H15, rad.
            nu: (20,) measured quasi-velocities (base CM velocity and base angular velocity in the base
                frame, then the 14 joint rates); the joint rows of the law do not depend on the base CM
                velocity, so zeros there give the same torques.
            t: time of this update, s.
            period: length of the coming hold, s.

        Returns:
            (8,) torques u2, N m, in case order.
        """
        return self.hold(self.controller(theta, nu, *self.reference(t)), t, period)


class BatchPlanTracker:
    """``PlanTracker`` for N systems at once (the batched env's residual mode): same law, same hold, per system.

    Args:
        tracker: the single tracker whose plan, gains and hold mode are used.
        num: number of systems.
    """

    def __init__(self, tracker: PlanTracker, num: int):
        self.single = tracker
        self._t_last = np.full(num, np.nan)  # time of each system's last update, s (NaN: none since reset)
        self._u_last = np.zeros((num, tracker.selected.size))

    def reset(self, mask: np.ndarray) -> None:
        """Forget the hold's previous update of the systems where mask (N,) is True."""
        self._t_last[mask] = np.nan

    def reference(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference angles (n, 8) rad, rates rad/s, accelerations rad/s^2 at times t (n,) s (the lock from tf on)."""
        return self.single.path.at(t)

    def torque(self, idx: np.ndarray, theta: np.ndarray, nu: np.ndarray, t: np.ndarray, period: float) -> np.ndarray:
        """Held torques (n, 8) N m of the systems idx (n,) at angles (n, 14), nu (n, 20) and times t (n,) s."""
        tr = self.single
        ctrl, sel = tr.controller, tr.selected
        h, B = D.condensed(D.tree_terms(ctrl.model, theta, nu))
        u = computed_torque(h, B, sel, theta[:, sel], nu[:, joint_index(sel)], *self.reference(t), kp=ctrl.kp, kd=ctrl.kd)
        held = u.copy()
        t0 = self._t_last[idx]
        if tr.hold.mode == "predictive":
            has = np.isfinite(t0) & (t > t0)
            gain = 0.5 * period / np.where(has, t - t0, 1.0)
            held[has] = u[has] + (u[has] - self._u_last[idx][has]) * gain[has, None]
        self._t_last[idx] = t
        self._u_last[idx] = u
        return held


def velocity_kp(rate_time_constant: float) -> float:
    """The velocity-mode reference's position gain, 1/s^2: with K_D = 1 / rate_time_constant, critically damped."""
    return 0.25 / rate_time_constant**2


class ReferencePolicy:
    """The planned trajectory tracked by the paper's controller, as a policy of DualArmDetumble-v0 (and -v1).

    It reads only the observation: joint angles and rates, the base's angular velocity and the time
    left (from which t follows). In the ``"torque"`` action mode it returns the computed torque divided
    by the env's torque limit, clipped to [-1, 1]; in the ``"residual"`` mode the env already adds the
    same tracker and the policy returns zeros. In the ``"velocity"`` mode it returns the rate setpoint
    r = theta_d_dot + T theta_d_ddot + T K_P (theta_d - theta) over ``rate_scale`` (T the rate loop's time
    constant), for which the env's loop theta_ddot = (r - theta_dot) / T is the computed-torque law with
    K_D = 1 / T and K_P = ``velocity_kp(T)`` (critically damped; 2 and 1 at T = 0.5 s: slower than the paper's
    5 and 50, which the torque mode keeps). Call ``reset`` at the start of an episode (a time that
    does not advance also resets it).

    Args:
        env: a ``DualArmDetumbleEnv`` (or a wrapper of one) with a plan.
        hold: ``"predictive"`` or ``"zoh"``.
    """

    def __init__(self, env, *, hold: str = "predictive"):
        base = env.unwrapped
        self.env = base
        self.mode = base.action_mode
        self.tracker = PlanTracker(base.case, base.analytic_model, base.plan_or_raise(), hold=hold)
        self.limit = base.torque_limit.copy()
        self.period = base.control_dt
        self.total = base.episode_time
        self.layout = base.observation_layout
        self._last_t = -np.inf

    def reset(self) -> None:
        """Start of an episode."""
        self.tracker.reset()
        self._last_t = -np.inf

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Action (8,) float32 in [-1, 1] for an observation of the env."""
        if self.mode == "residual":
            return np.zeros(self.limit.shape, np.float32)
        obs = np.asarray(obs, float)
        lay = self.layout
        t = self.total - float(obs[lay["time_left"]][0])
        if t <= self._last_t:
            self.reset()
        self._last_t = t
        if self.mode == "velocity":  # the rate setpoint whose rate loop gives the tracking law (class docstring)
            th_d, thd_d, thdd_d = self.tracker.reference(t)
            task = self.env.task
            tau = task.rate_time_constant
            q2 = obs[lay["joint_angles"]][self.tracker.selected]
            r = thd_d + tau * thdd_d + tau * velocity_kp(tau) * (th_d - q2)
            return np.clip(r / task.rate_scale, -1.0, 1.0).astype(np.float32)
        nu = np.concatenate([np.zeros(3), obs[lay["base_omega"]], obs[lay["joint_rates"]]])
        u = self.tracker.torque(obs[lay["joint_angles"]], nu, t, self.period)
        return np.clip(u / self.limit, -1.0, 1.0).astype(np.float32)


__all__ = ["BatchPlanTracker", "PlanError", "PlanTracker", "ReferencePolicy", "plan_for", "velocity_kp"]
