"""The joint torques a plan needs, predicted by the mixed dynamics along its rollout, and the torque hinge.

Along a first-order rollout the state (joint angles and rates, base angular velocity) is known at
the step times; with the family's prescribed accelerations the direct-inverse mixed dynamics
(paper eq. 22-23, ``mjdetumble.analytic.dynamics``) give the selected joints' torques

    u2 = B22^-1 (theta_ddot_2 - h_2)        (the base CM velocity does not enter: set to zero)

``predicted_torques`` does this for a batch of plans at one rollout step; ``torque_profile``
resamples one plan on a fine grid (the check every returned plan passes, ``check_dt``) and
reports its peak (joint, time) and its start torque u(0). ``hinge_rows`` are the penalty
residuals max(0, |u| / L - 1) per joint that Gauss-Newton adds to the uniaxial residual when a
plan breaks the limit (``mjdetumble.planning.limits``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjdetumble.analytic import dynamics as D
from mjdetumble.analytic.rollout import RolloutResult, rollout
from mjdetumble.model.params import JOINT_NAMES

CHECK_DT = 0.05  # (Seconds) the grid every plan's torque is checked on (10x finer: peak within 0.3 %, see tests)


@dataclasses.dataclass(frozen=True)
class TorqueProfile:
    """A plan's predicted selected-joint torques on a time grid.

    Attributes:
        t: (n,) s.
        u: (n, 8) torques of the selected joints (case order), N m.
        selected: (8,) joint indices.
        ok: the rollout stayed regular.
    """

    t: np.ndarray
    u: np.ndarray
    selected: np.ndarray
    ok: bool

    @property
    def peak(self) -> float:
        """Max |u| over the grid and the joints, N m."""
        return float(np.abs(self.u).max())

    @property
    def peak_index(self) -> tuple[int, int]:
        """(time index, joint position in the selection) of the peak."""
        k = np.unravel_index(int(np.argmax(np.abs(self.u))), self.u.shape)
        return int(k[0]), int(k[1])

    @property
    def peak_joint(self) -> str:
        """Name of the joint with the peak (H2..H15)."""
        return JOINT_NAMES[int(self.selected[self.peak_index[1]])]

    @property
    def peak_time(self) -> float:
        """Time of the peak, s."""
        return float(self.t[self.peak_index[0]])

    @property
    def start(self) -> float:
        """Max |u(t0)| over the joints, N m."""
        return float(np.abs(self.u[0]).max())

    def peak_per_joint(self) -> np.ndarray:
        """(8,) max |u| per joint, N m."""
        return np.abs(self.u).max(0)


def selected_limit(case, torque_limit) -> np.ndarray | None:
    """(8,) joint-torque limits of a case's selected joints, N m, or None (unlimited), from a planner's argument.

    ``torque_limit``: ``"case"`` (the case's ``[limits]``), a number, (8,) numbers in case order, or None.

    Raises:
        ValueError: another string.
    """
    sel = np.asarray(case.selected)
    if isinstance(torque_limit, str):
        if torque_limit != "case":
            raise ValueError(f"torque_limit must be 'case', a number, 8 numbers or None, got {torque_limit!r}")
        lim = getattr(case, "joint_torque_limit", None)
        torque_limit = None if lim is None else np.asarray(lim, float)[sel]
    return None if torque_limit is None else np.broadcast_to(np.asarray(torque_limit, float), sel.shape).copy()


def predicted_torques(problem, X: np.ndarray, *, dt: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Torques of plans X (B, 24) at the step times of their rollout at step ``dt`` (default: the problem's).

    Args:
        problem: a ``PlanProblem`` (model, state, case, family).
        X: (B, 24) or (24,) decision vectors.
        dt: the rollout step, s.

    Returns:
        ((n,) times s, (B, n, 8) torques N m (zero where a rollout failed), (B,) rollout ok).
    """
    X = np.atleast_2d(np.asarray(X, float))
    step = problem.dt if dt is None else float(dt)
    res = rollout(problem.model, problem.state, np.asarray(problem.case.selected), problem.family, X, dt=step, record=True)
    return res.t, torques_of(problem, res, X), res.ok


def torques_of(problem, res: RolloutResult, X: np.ndarray) -> np.ndarray:
    """(B, n, 8) torques, N m, of plans X (B, 24) along their recorded rollout ``res`` (zero where it failed)."""
    return torques_along(problem.model, problem.case.selected, problem.family, res, X)


def torques_along(model, selected: np.ndarray, family, res: RolloutResult, X: np.ndarray) -> np.ndarray:
    """(B, n, 8) torques, N m, of decision vectors X (B, 24) of ``family`` along their recorded rollout ``res``."""
    sel = np.asarray(selected)
    nb, n = res.theta.shape[:2]
    nu = np.concatenate([np.zeros((nb, n, 3)), res.omega, res.theta_dot], -1)
    _, _, qdd = family.evaluate(X, res.t)
    h, B = D.condensed(D.tree_terms(model, res.theta, nu))
    idx = 6 + sel
    B22 = B[..., idx[:, None], idx]
    good = res.ok[:, None] & np.all(np.isfinite(B22), axis=(-1, -2)) & np.all(np.isfinite(h), -1)
    B22 = np.where(good[..., None, None], B22, np.eye(sel.size))
    rhs = np.where(good[..., None], qdd - h[..., idx], 0.0)
    return np.linalg.solve(B22, rhs[..., None])[..., 0]


def torque_profile(problem, x: np.ndarray, *, dt: float = CHECK_DT) -> TorqueProfile:
    """One plan's torque profile on the rollout grid of step ``dt`` (default: the check grid, 0.05 s)."""
    t, u, ok = predicted_torques(problem, np.asarray(x, float)[None], dt=dt)
    return TorqueProfile(t, u[0], np.asarray(problem.case.selected), bool(ok[0]))


TRANSIENT_SHARE = 0.25  # a torque transient: |du/dt| above this share of the plan's largest rate ...
TRANSIENT_RATE = 100.0  # (N m/s) ... and above this (a smooth plan's few N m/s are no transient)


def transient_end(profile: TorqueProfile, fine_window: float = 0.0) -> float:
    """The time after which the plan's torques change slowly, s (0: no transient).

    The later of a brake's window (``fine_window``: the family's brake time) and the last time at which
    some joint's torque rate |du/dt| exceeds both TRANSIENT_SHARE of the plan's largest rate and
    TRANSIENT_RATE, on the profile's grid. On the 0.05 s check grid: Case 1's shipped plan none (its
    largest rate is 15 N m/s), Case 2's 0.1 s (its start ramp, 2,400 N m/s). The tracker's fast start
    phase covers it (``studies.tracking.runner``).
    """
    if profile.t.size < 2:
        return float(fine_window)
    rate = np.abs(np.gradient(profile.u, profile.t, axis=0)).max(1)
    hot = np.flatnonzero(rate > max(TRANSIENT_SHARE * rate.max(), TRANSIENT_RATE))
    return max(float(fine_window), float(profile.t[hot[-1]]) if hot.size else 0.0)


def hinge_rows(u: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """(B, 8) penalty residuals sqrt(sum over time of max(0, |u| / L - 1)^2) per joint, from torques (B, n, 8)."""
    over = np.maximum(0.0, np.abs(u) / np.asarray(limit, float) - 1.0)
    return np.sqrt(np.sum(over**2, axis=1))
