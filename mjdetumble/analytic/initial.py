"""Closure-consistent initial state of a case: remaining joints, rates, target pose and twist."""

from __future__ import annotations

import dataclasses

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.state import NU_BASE_ANGULAR, NU_BASE_LINEAR, NU_JOINTS
from mjdetumble.model.cases import Case, CaseError
from mjdetumble.model.params import N_JOINTS, TARGET, Model
from mjdetumble.model.rotations import quat_to_matrix


@dataclasses.dataclass(frozen=True)
class InitialState:
    """The full state at t0.

    Attributes:
        theta: (14,) joint angles H2..H15, rad.
        theta_dot: (14,) joint rates, rad/s.
        base_pos: (3,) base CM in the inertial frame, m (origin at t0).
        base_quat: (4,) base attitude (w, x, y, z), base -> inertial.
        base_omega: (3,) base angular velocity, base frame, rad/s.
        base_vel: (3,) base CM velocity, inertial frame, m/s.
        target_pos: (3,) target CM, inertial frame, m.
        target_R: (3, 3) target orientation, target -> inertial.
        target_omega: (3,) target angular velocity, inertial frame, rad/s.
        target_vel: (3,) target CM velocity, inertial frame, m/s.
        closure_residual: max |Phi| at theta (m and rad).
        momentum: (6,) linear (N s) and angular momentum about the system CM (N m s), inertial.
    """

    theta: np.ndarray
    theta_dot: np.ndarray
    base_pos: np.ndarray
    base_quat: np.ndarray
    base_omega: np.ndarray
    base_vel: np.ndarray
    target_pos: np.ndarray
    target_R: np.ndarray
    target_omega: np.ndarray
    target_vel: np.ndarray
    closure_residual: float
    momentum: np.ndarray

    @property
    def nu(self) -> np.ndarray:
        """(20,) quasi-velocities (v_b, w_b in base frame, theta_dot) of the analytic model."""
        R0 = quat_to_matrix(self.base_quat)
        return np.concatenate([R0.T @ self.base_vel, self.base_omega, self.theta_dot])


# Conditioning threshold of the remaining joints' closure block at t0 (sigma_min / sigma_max). The
# remaining rates are the selected ones times up to sigma_max / sigma_min, so below 1e-3 a
# 0.05 rad/s prescribed rate can demand 50 rad/s (a set at 6e-6 planned with 2,800 rad/s). The
# paper's cases sit at 0.12 (Case 1) and 0.040 (Case 2).
SIGMA_RATIO_MIN = 1e-3


def initial_state(model: Model, case: Case, *, tol: float = 1e-12) -> InitialState:
    """Solve the closure-consistent initial state of a case.

    The selected joints' angles and rates and the base's attitude and twist are the case's;
    the six remaining joints' angles come from position-level closure (Newton from
    ``case.remaining_guess``), their rates from velocity-level closure.

    Raises:
        CaseError: if the 8 selected joints are dependent or nearly so at this configuration
            (closure block sigma_min / sigma_max below ``SIGMA_RATIO_MIN``) or the closure does
            not converge.
    """
    theta = np.zeros(N_JOINTS)
    theta[case.selected] = case.selected_angle
    theta[case.remaining] = case.remaining_guess
    try:
        theta, _ = K.solve_closure(model, theta, case.remaining, tol=tol, max_step=0.2, max_iter=200)
    except K.ClosureError as exc:
        raise CaseError(
            f"case {case.name!r}: the loop does not close at the selected angles ({exc}); "
            "change 'remaining_guess' or the selected angles"
        ) from None
    fr = K.forward(model, theta)
    s = K.closure_block_singular_values(fr, case.remaining)
    if s[-1] < SIGMA_RATIO_MIN * s[0]:
        raise CaseError(
            f"case {case.name!r}: the selected joints {case.selected_names} are not independent enough "
            f"(the remaining joints {case.remaining_names} cannot follow: closure block sigma_min/sigma_max = "
            f"{s[-1] / s[0]:.2e} < {SIGMA_RATIO_MIN:g}, singular values {s.round(6).tolist()})"
        )
    N = K.closure_nullspace(fr, case.selected)
    R0 = quat_to_matrix(case.base_attitude)
    nu = np.concatenate([R0.T @ case.base_linear_velocity, case.base_angular_velocity, N @ case.selected_rate])
    return state_from(model, theta, nu, base_pos=np.zeros(3), base_quat=case.base_attitude)


def state_from(model: Model, theta: np.ndarray, nu: np.ndarray, *, base_pos, base_quat) -> InitialState:
    """Full physical state (target pose and twist, momenta) from joint angles, nu and the base pose.

    Args:
        model: the physical model.
        theta: (14,) closure-consistent joint angles, rad.
        nu: (20,) quasi-velocities (v_b, w_b in the base frame, theta_dot).
        base_pos: (3,) base CM, inertial, m.
        base_quat: (4,) base attitude (w, x, y, z).
    """
    fr = K.forward(model, theta)
    R0 = quat_to_matrix(base_quat)
    tw = K.body_twists(fr, nu)  # (16, 6) base-frame components
    P, L = K.system_momentum(model, fr, nu)
    base_pos = np.asarray(base_pos, float)
    return InitialState(
        theta=np.array(theta, float),
        theta_dot=np.array(nu[NU_JOINTS], float),
        base_pos=base_pos,
        base_quat=np.array(base_quat, float),
        base_omega=np.array(nu[NU_BASE_ANGULAR], float),
        base_vel=R0 @ nu[NU_BASE_LINEAR],
        target_pos=base_pos + R0 @ fr.p[TARGET],
        target_R=R0 @ fr.R[TARGET],
        target_omega=R0 @ tw[TARGET, 3:],
        target_vel=R0 @ tw[TARGET, :3],
        closure_residual=float(np.abs(K.closure_residual(fr)).max()),
        momentum=np.concatenate([R0 @ P, R0 @ L]),
    )
