"""Closed-chain dynamics of the cut tree: Z(q) nu_dot = z + u, constraints Theta, zeta, and h, B.

Generalized velocities are the quasi-velocities nu = (v_b, w_b, theta_dot) (20): the base CM
velocity and base angular velocity in BASE-frame components, then the 14 joint rates. The
base pose (position r0 in the inertial frame, attitude quaternion q0) completes the state;
the equations of motion depend on the joint angles and nu only (no gravity, no external load).

    Z(theta) nu_dot = z(theta, nu) + u                      tree dynamics (Z = mass matrix)
    Theta(theta) nu = 0,  Theta nu_dot = zeta(theta, nu)     cut weld H17 (6 equations)
    nu_dot = h + B u,  B = Z^-1 - Z^-1 Theta^T (Theta Z^-1 Theta^T)^-1 Theta Z^-1
                       h = B z + Z^-1 Theta^T (Theta Z^-1 Theta^T)^-1 zeta       (paper eq. 18-20)

u = (0, 0, tau): no base force or torque, tau the 14 joint torques (N m). All functions accept
a leading batch shape.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import kinematics as K
from .params import BETA_END, N_BODIES, TARGET, Model

N_V = 20  # number of quasi-velocities


@dataclasses.dataclass
class TreeTerms:
    """Tree dynamics and cut-joint terms at one state.

    Attributes:
        Z: (..., 20, 20) mass matrix (symmetric positive definite).
        z: (..., 20) generalized forces other than u (minus Coriolis/centrifugal), so Z nu_dot = z + u.
        Theta: (..., 6, 20) constraint Jacobian of the cut weld.
        zeta: (..., 6) constraint acceleration term, Theta nu_dot = zeta.
        phi: (..., 6) position-level closure error (m, rad).
        theta_nu: (..., 6) velocity-level closure error Theta nu.
    """

    Z: np.ndarray
    z: np.ndarray
    Theta: np.ndarray
    zeta: np.ndarray
    phi: np.ndarray
    theta_nu: np.ndarray


def _bias_accelerations(model: Model, fr: K.Frames, nu: np.ndarray, tw: np.ndarray):
    """Absolute CM and angular accelerations of every body at nu_dot = 0 (base-frame components)."""
    batch = nu.shape[:-1]
    a = np.empty(batch + (N_BODIES, 3))
    al = np.empty(batch + (N_BODIES, 3))
    w = tw[..., 3:]
    a[..., 0, :] = np.cross(nu[..., 3:6], nu[..., 0:3])
    al[..., 0, :] = 0.0
    for i in range(1, N_BODIES):
        p = K.PARENT[i]
        wp, alp = w[..., p, :], al[..., p, :]
        j = K.JOINT_OF[i]
        if j >= 0:
            r1 = fr.joint_pos[..., j, :] - fr.p[..., p, :]
            r2 = fr.p[..., i, :] - fr.joint_pos[..., j, :]
            al_i = alp + np.cross(wp, fr.joint_axis[..., j, :] * nu[..., 6 + j, None])
        else:  # rigidly attached (the target on B8)
            r1 = fr.p[..., i, :] - fr.p[..., p, :]
            r2 = np.zeros_like(r1)
            al_i = alp
        wi = w[..., i, :]
        a[..., i, :] = (
            a[..., p, :]
            + np.cross(alp, r1)
            + np.cross(wp, np.cross(wp, r1))
            + np.cross(al_i, r2)
            + np.cross(wi, np.cross(wi, r2))
        )
        al[..., i, :] = al_i
    return a, al


def _point_bias(a_cm, al, w, r):
    return a_cm + np.cross(al, r) + np.cross(w, np.cross(w, r))


def tree_terms(model: Model, theta: np.ndarray, nu: np.ndarray, fr: K.Frames | None = None) -> TreeTerms:
    """Mass matrix, bias forces and cut-weld terms.

    Args:
        model: the physical model.
        theta: (..., 14) joint angles, rad.
        nu: (..., 20) quasi-velocities.
        fr: precomputed ``kinematics.forward(model, theta)`` (optional).

    Returns:
        TreeTerms.
    """
    fr = K.forward(model, theta) if fr is None else fr
    J = K.body_jacobians(fr)  # (..., 16, 6, 20)
    Iw = K.world_inertia(model, fr)  # (..., 16, 3, 3)
    m = model.mass
    Jv, Jw = J[..., :3, :], J[..., 3:, :]
    Z = np.einsum("i,...iak,...ial->...kl", m, Jv, Jv) + np.einsum("...iak,...iab,...ibl->...kl", Jw, Iw, Jw)
    tw = np.einsum("...iab,...b->...ia", J, nu)
    w = tw[..., 3:]
    a, al = _bias_accelerations(model, fr, nu, tw)
    f_lin = m[:, None] * a
    f_ang = np.einsum("...iab,...ib->...ia", Iw, al) + np.cross(w, np.einsum("...iab,...ib->...ia", Iw, w))
    c = np.einsum("...iak,...ia->...k", Jv, f_lin) + np.einsum("...iak,...ia->...k", Jw, f_ang)
    # cut weld: grasp point on the target minus B15's end point
    G = K.closure_jacobian(fr)
    batch = theta.shape[:-1]
    Theta = np.zeros(batch + (6, N_V))
    Theta[..., 6:] = G
    theta_nu = np.einsum("...ij,...j->...i", G, nu[..., 6:])
    r_t = fr.grasp_beta_pos - fr.p[..., TARGET, :]
    r_e = fr.ee_beta_pos - fr.p[..., BETA_END, :]
    acc_rel = _point_bias(a[..., TARGET, :], al[..., TARGET, :], w[..., TARGET, :], r_t) - _point_bias(
        a[..., BETA_END, :], al[..., BETA_END, :], w[..., BETA_END, :], r_e
    )
    ang_rel = al[..., TARGET, :] - al[..., BETA_END, :]
    # Theta nu is a relative velocity in base components: d/dt adds -w_b x (Theta nu)
    wb = nu[..., 3:6]
    theta_dot_nu = np.concatenate(
        [acc_rel - np.cross(wb, theta_nu[..., :3]), ang_rel - np.cross(wb, theta_nu[..., 3:])], -1
    )
    return TreeTerms(Z=Z, z=-c, Theta=Theta, zeta=-theta_dot_nu, phi=K.closure_residual(fr), theta_nu=theta_nu)


def condensed(terms: TreeTerms, *, baumgarte: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """The condensed closed-chain form nu_dot = h + B u (paper eq. 18-20).

    Args:
        terms: tree terms at the state.
        baumgarte: (alpha, beta) in 1/s: zeta is replaced by
            zeta - 2 alpha Theta nu - beta^2 Phi to damp closure drift (0, 0: exact form).

    Returns:
        (h (..., 20), B (..., 20, 20)).
    """
    Z, Th = terms.Z, terms.Theta
    zeta = terms.zeta
    al, be = baumgarte
    if al or be:
        zeta = zeta - 2.0 * al * terms.theta_nu - be * be * terms.phi
    Zi = np.linalg.inv(Z)
    ZiT = Zi @ np.swapaxes(Th, -1, -2)  # (..., 20, 6)
    S = Th @ ZiT  # (..., 6, 6)
    X = np.linalg.solve(S, np.swapaxes(ZiT, -1, -2))  # S^-1 Theta Z^-1
    B = Zi - ZiT @ X
    h = np.einsum("...ij,...j->...i", B, terms.z) + np.einsum(
        "...ij,...j->...i", ZiT, np.linalg.solve(S, zeta[..., None])[..., 0]
    )
    return h, B


class DependentJointsError(ValueError):
    """The prescribed joints are not independent (B22 singular): the loop cannot follow them."""


def mixed_dynamics(h: np.ndarray, B: np.ndarray, selected: np.ndarray, qdd2: np.ndarray, *, cond_max: float = 1e10):
    """Direct-inverse mixed dynamics (paper eq. 22-23) for any set of prescribed joints.

    Args:
        h: (..., 20) from ``condensed``.
        B: (..., 20, 20) from ``condensed``.
        selected: (8,) indices 0..13 of the prescribed joints (any order, consecutive or not).
        qdd2: (..., 8) prescribed joint accelerations, rad/s^2.
        cond_max: largest accepted condition number of B22.

    Returns:
        (nu_dot (..., 20) with the prescribed rows equal to qdd2, u2 (..., 8) joint torques, N m).

    Raises:
        DependentJointsError: if B22 is singular or worse conditioned than ``cond_max``.
    """
    idx = 6 + np.asarray(selected)
    B22 = B[..., idx[:, None], idx]
    c = np.linalg.cond(B22)
    if np.any(~np.isfinite(c)) or np.any(c > cond_max):
        raise DependentJointsError(
            f"prescribed joints {np.asarray(selected).tolist()} are not independent: "
            f"B22 condition number {np.max(c):.3e} (the remaining joints cannot follow them)"
        )
    u2 = np.linalg.solve(B22, (qdd2 - h[..., idx])[..., None])[..., 0]
    nu_dot = h + np.einsum("...ij,...j->...i", B[..., :, idx], u2)
    return nu_dot, u2


def joint_torque_vector(selected: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """(..., 20) generalized force u with u2 on the prescribed joints and zeros elsewhere."""
    u = np.zeros(u2.shape[:-1] + (N_V,))
    u[..., 6 + np.asarray(selected)] = u2
    return u


__all__ = [
    "N_V",
    "TreeTerms",
    "tree_terms",
    "condensed",
    "mixed_dynamics",
    "DependentJointsError",
    "joint_torque_vector",
]
