"""Batched kinematics of the 16-body system in the base frame: poses, Jacobians, closure, momenta.

Everything here is expressed in the BASE frame B1 (origin at the base CM) and depends on the
14 joint angles only; the base's world pose enters through a rotation applied by the caller.
All functions accept a leading batch shape ``...`` on the joint angles.

The analytic tree keeps the target B16 rigidly attached to Arm-alpha's end link B8 (joint H16)
and cuts the weld H17 between Arm-beta's end link B15 and the target: the cut gives the six
closure equations Phi(theta) = 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjdetumble.model.params import ALPHA_END, ALPHA_JOINTS, BETA_END, N_BODIES, N_JOINTS, TARGET, Model
from mjdetumble.model.rotations import cross3, quat_to_matrix, skew, small_rotation_log

# Tree: parent body of each body (-1: none) and the joint moving it (-1: none, rigid or base)
PARENT = np.array([-1, 0, 1, 2, 3, 4, 5, 6, 0, 8, 9, 10, 11, 12, 13, 7])
JOINT_OF = np.array([-1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, -1])
# SUPPORT[i, j]: joint j lies on the path from the base to body i
SUPPORT = np.zeros((N_BODIES, N_JOINTS), dtype=bool)
for _i in range(N_BODIES):
    _k = _i
    while _k > 0:
        if JOINT_OF[_k] >= 0:
            SUPPORT[_i, JOINT_OF[_k]] = True
        _k = PARENT[_k]
ALPHA_MASK = np.zeros(N_JOINTS, dtype=bool)
ALPHA_MASK[list(ALPHA_JOINTS)] = True
BETA_MASK = ~ALPHA_MASK
CLOSURE_SIGN = np.where(ALPHA_MASK, 1.0, -1.0)[:, None]  # Arm-alpha joints move the grasp point +, Arm-beta's B15 -


@dataclasses.dataclass
class Frames:
    """Kinematic state of all bodies in the base frame (batch shape ``...``).

    Attributes:
        R: (..., 16, 3, 3) body orientations (body -> base).
        p: (..., 16, 3) CM positions, m.
        joint_pos: (..., 14, 3) joint positions, m.
        joint_axis: (..., 14, 3) unit joint axes in the base frame.
        grasp_beta_pos: (..., 3) the target's Arm-beta grasp point (target side of the cut), m.
        grasp_beta_R: (..., 3, 3) orientation B15 should have (target side of the cut).
        ee_beta_pos: (..., 3) B15's end point (arm side of the cut), m.
    """

    R: np.ndarray
    p: np.ndarray
    joint_pos: np.ndarray
    joint_axis: np.ndarray
    grasp_beta_pos: np.ndarray
    grasp_beta_R: np.ndarray
    ee_beta_pos: np.ndarray


@dataclasses.dataclass(frozen=True)
class KinematicConstants:
    """Per-model constants of the forward kinematics (computed once per Model object).

    Each joint j (moving body i = j + 1) contributes the homogeneous transform
    L_j = [[Rj, Rj d_i], [0, 1]] with Rj = I + sin(theta) k + (1 - cos(theta)) k^2 (Rodrigues) and
    d_i = a_i + b_i the link vector from joint j to the next joint in body i's frame. Body i's frame
    T_i = T_parent L_j sits at its outbound joint; two extra columns carry body i's CM [-b_i; 1] and
    joint axis [k_j; 0] along, so one (4 x 6) product per joint gives orientation, outbound joint, CM
    and axis: L'_j = L_j [I | X_i] = E + sin(theta) K + (1 - cos(theta)) KK with the constant
    (4 x 6) arrays below.
    """

    E: np.ndarray  # (..., 14, 4, 6) [[I, d], [0, 1]] [I | X]
    K: np.ndarray  # (..., 14, 4, 6) [[k, k d], [0, 0]] [I | X]
    KK: np.ndarray  # (..., 14, 4, 6) [[k^2, k^2 d], [0, 0]] [I | X]
    mount: np.ndarray  # (2, 4, 4) [[I, mount], [0, 1]] for Arm-alpha, Arm-beta
    to_target: np.ndarray  # (..., 4, 4) B8's end frame -> the target's CM frame
    to_grasp_beta: np.ndarray  # (..., 4, 4) the target's CM frame -> Arm-beta's grasp frame


def _homogeneous(R: np.ndarray, t: np.ndarray, last: float = 1.0) -> np.ndarray:
    """(..., 4, 4) [[R, t], [0, last]] from (..., 3, 3) and (..., 3), broadcast."""
    shape = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = last
    return T


def constants(model: Model) -> KinematicConstants:
    """The model's constant kinematic arrays (``KinematicConstants``), computed once per Model object."""
    cached = model.__dict__.get("_kinematics_constants")
    if cached is None:
        axes = np.asarray(model.axes, float)  # (..., 14, 3)
        k = skew(axes)
        kk = k @ k
        d = np.asarray(model.a[1:15] + model.b[1:15], float)  # (14, 3)
        X = np.zeros(axes.shape[:-1] + (4, 6))  # [I | X_i]: columns CM [-b_i; 1], axis [k_j; 0]
        X[..., :, :] = np.eye(4, 6)
        X[..., :3, 4] = -np.asarray(model.b[1:15], float)
        X[..., 3, 4] = 1.0
        X[..., :3, 5] = axes
        q_a = quat_to_matrix(model.grasp_alpha_quat)
        q_a_T = np.swapaxes(q_a, -1, -2)
        g_a = np.asarray(model.grasp_alpha, float)
        cached = KinematicConstants(
            E=_homogeneous(np.broadcast_to(np.eye(3), k.shape), d) @ X,
            K=_homogeneous(k, (k @ d[:, :, None])[..., 0], 0.0) @ X,
            KK=_homogeneous(kk, (kk @ d[:, :, None])[..., 0], 0.0) @ X,
            mount=_homogeneous(np.eye(3), np.stack([model.mount_alpha, model.mount_beta])),
            to_target=_homogeneous(q_a_T, -(q_a_T @ g_a[..., None])[..., 0]),
            to_grasp_beta=_homogeneous(quat_to_matrix(model.grasp_beta_quat), np.asarray(model.grasp_beta, float)),
        )
        object.__setattr__(model, "_kinematics_constants", cached)  # not a field: digest/eq unaffected
    return cached


def forward(model: Model, theta: np.ndarray) -> Frames:
    """Forward kinematics of the cut tree.

    Args:
        model: the physical model.
        theta: (..., 14) joint angles H2..H15, rad.

    Returns:
        Frames in the base frame.

    The geometric fields ``axes``, ``grasp_*`` of ``model`` may carry leading batch
    dimensions that broadcast against ``theta``'s (used by the axis search to evaluate many
    candidate geometries at once); mass properties and link vectors are shared.

    Both arms advance together: one product of (..., 2, 4, 4) by (..., 2, 4, 6) per joint (the
    per-call overhead of small numpy operations, not arithmetic, sets the cost here).
    """
    theta = np.asarray(theta, dtype=float)
    c = constants(model)
    L = c.E + np.sin(theta)[..., None, None] * c.K + (1.0 - np.cos(theta))[..., None, None] * c.KK  # (..., 14, 4, 6)
    batch = np.broadcast_shapes(L.shape[:-3], c.to_target.shape[:-2], c.to_grasp_beta.shape[:-2])
    L = np.broadcast_to(L, batch + L.shape[-3:]).reshape(batch + (2, 7, 4, 6))
    T = np.empty(batch + (N_BODIES, 4, 6))  # per body: [orientation | outbound joint | CM | joint axis]
    chain = T[..., 1:15, :, :].reshape(batch + (2, 7, 4, 6))  # a view: bodies 1..7 and 8..14
    Tk = np.broadcast_to(c.mount, batch + (2, 4, 4))
    for k in range(7):
        Tk = np.matmul(Tk, L[..., :, k, :, :], out=chain[..., :, k, :, :])[..., :4]
    T[..., 0, :, :] = np.eye(4, 6)  # the base: identity, CM at the origin
    T[..., 0, 3, 4] = 1.0
    t_target = T[..., ALPHA_END, :, :4] @ c.to_target
    T[..., TARGET, :, :4] = t_target
    T[..., TARGET, :, 4] = t_target[..., 3]  # the target's frame sits at its CM
    grasp = t_target @ c.to_grasp_beta
    jp = np.empty(batch + (2, 7, 3))
    jp[..., :, 0, :] = c.mount[:, :3, 3]
    jp[..., :, 1:, :] = chain[..., :, :6, :3, 3]
    return Frames(
        R=T[..., :3, :3],
        p=np.ascontiguousarray(T[..., :3, 4]),
        joint_pos=jp.reshape(batch + (N_JOINTS, 3)),
        joint_axis=np.ascontiguousarray(T[..., 1:15, :3, 5]),
        grasp_beta_pos=grasp[..., :3, 3],
        grasp_beta_R=grasp[..., :3, :3],
        ee_beta_pos=T[..., BETA_END, :3, 3],
    )


def closure_residual(fr: Frames) -> np.ndarray:
    """Closure error of the cut weld H17.

    Returns:
        (..., 6): grasp point minus B15's end point (m, base frame), then the rotation vector of
        R_target_side R_B15^T (rad, base frame).
    """
    dp = fr.grasp_beta_pos - fr.ee_beta_pos
    dr = small_rotation_log(fr.grasp_beta_R @ np.swapaxes(fr.R[..., BETA_END, :, :], -1, -2))
    return np.concatenate([dp, dr], -1)


def point_jacobian(fr: Frames, point: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Joint Jacobian of a point rigidly attached downstream of the joints in ``support``.

    Args:
        fr: frames.
        point: (..., 3) point in the base frame.
        support: (14,) bool, joints that move the point.

    Returns:
        (..., 6, 14): rows linear velocity (3) then angular velocity (3), base frame,
        relative to the base.
    """
    k = fr.joint_axis
    lin = np.cross(k, point[..., None, :] - fr.joint_pos) * support[:, None]
    ang = k * support[:, None]
    return np.concatenate([np.swapaxes(lin, -1, -2), np.swapaxes(ang, -1, -2)], -2)


def closure_jacobian(fr: Frames) -> np.ndarray:
    """d(closure twist)/d(theta_dot): the joint block of Theta (the base block is zero).

    Returns:
        (..., 6, 14) with Theta_joint @ theta_dot = (v_grasp - v_ee_beta, w_target - w_B15).

    Column j is +(k_j x (G - o_j), k_j) for an Arm-alpha joint (it moves the grasp point G on the
    target) and -(k_j x (E - o_j), k_j) for an Arm-beta joint (it moves B15's end point E); the same
    as ``point_jacobian(fr, G, ALPHA_MASK) - point_jacobian(fr, E, BETA_MASK)``, with fewer operations.
    """
    k = fr.joint_axis
    side = np.where(ALPHA_MASK[:, None], fr.grasp_beta_pos[..., None, :], fr.ee_beta_pos[..., None, :])
    lin = cross3(k, side - fr.joint_pos)
    return np.swapaxes(np.concatenate([lin, k], -1) * CLOSURE_SIGN, -1, -2)


def closure_block_singular_values(fr: Frames, joints: np.ndarray) -> np.ndarray:
    """(..., 6) singular values, largest first, of the closure Jacobian's columns ``joints``.

    For the remaining joints, sigma_min / sigma_max says how well they can follow the selected ones.
    """
    return np.linalg.svd(closure_jacobian(fr)[..., joints], compute_uv=False)


def body_jacobians(fr: Frames) -> np.ndarray:
    """Jacobians of every body's CM twist w.r.t. the 20 quasi-velocities.

    The quasi-velocities are nu = (v_b, w_b, theta_dot): base CM velocity and base angular
    velocity, both in base-frame components, then the 14 joint rates.

    Returns:
        (..., 16, 6, 20): rows (v_i, w_i) in base-frame components.
    """
    batch = fr.p.shape[:-2]
    J = np.zeros(batch + (N_BODIES, 6, 20))
    J[..., :, 0:3, 0:3] = np.eye(3)
    J[..., :, 0:3, 3:6] = -skew(fr.p)
    J[..., :, 3:6, 3:6] = np.eye(3)
    k = fr.joint_axis[..., None, :, :]  # (..., 1, 14, 3)
    lin = np.cross(k, fr.p[..., :, None, :] - fr.joint_pos[..., None, :, :]) * SUPPORT[..., None]
    J[..., :, 0:3, 6:] = np.swapaxes(lin, -1, -2)
    J[..., :, 3:6, 6:] = np.swapaxes(np.broadcast_to(k, lin.shape) * SUPPORT[..., None], -1, -2)
    return J


def world_inertia(model: Model, fr: Frames) -> np.ndarray:
    """(..., 16, 3, 3) each body's inertia about its CM in base-frame components."""
    return (fr.R * model.inertia[:, None, :]) @ np.swapaxes(fr.R, -1, -2)


def _about_cm(model: Model, fr: Frames):
    """Each body's inertia about the SYSTEM CM (..., 16, 3, 3), its CM offset r_i (..., 16, 3) and the CM (..., 3)."""
    m = model.mass
    c = (m @ fr.p) / m.sum() if fr.p.ndim == 2 else np.einsum("i,...ia->...a", m, fr.p) / m.sum()
    r = fr.p - c[..., None, :]
    rr = np.sum(r * r, -1)
    par = m[:, None, None] * (rr[..., None, None] * np.eye(3) - r[..., :, None] * r[..., None, :])
    return world_inertia(model, fr) + par, r, c


def locked_inertia(model: Model, fr: Frames) -> tuple[np.ndarray, np.ndarray]:
    """Inertia of the locked system about its total CM, and the CM.

    Returns:
        ((..., 3, 3) inertia in base-frame components, kg m^2; (..., 3) CM in the base frame, m).
    """
    A, _, c = _about_cm(model, fr)
    return A.sum(-3), c


_SUPPORT_T = SUPPORT.T.astype(float)  # (14, 16): joint j supports body i


def momentum_maps(model: Model, fr: Frames) -> tuple[np.ndarray, np.ndarray]:
    """Angular momentum about the system CM as a function of base and joint rates.

    L_cm = I_locked @ w_b + C @ theta_dot (base-frame components; independent of v_b).
    Column j of C sums over the bodies D_j moved by joint j (with r_i = p_i - c, e_j = c - q_j,
    and sum_i m_i r_i = 0 over all bodies):

        C_j = (sum_{D_j} A_i) k_j + (s_j . e_j) k_j - e_j (s_j . k_j),   s_j = sum_{D_j} m_i r_i,

    where A_i is body i's inertia about the system CM.

    Returns:
        ((..., 3, 3) I_locked, kg m^2; (..., 3, 14) C, kg m^2).
    """
    A, r, c = _about_cm(model, fr)
    batch = A.shape[:-3]
    I_l = A.sum(-3)
    A_sub = (_SUPPORT_T @ A.reshape(batch + (N_BODIES, 9))).reshape(batch + (N_JOINTS, 3, 3))
    s_sub = _SUPPORT_T @ (model.mass[:, None] * r)  # (..., 14, 3)
    k = fr.joint_axis
    e = c[..., None, :] - fr.joint_pos
    Cj = (A_sub @ k[..., None])[..., 0] + np.sum(s_sub * e, -1, keepdims=True) * k - e * np.sum(s_sub * k, -1, keepdims=True)
    return I_l, np.swapaxes(Cj, -1, -2)


def closure_nullspace(fr: Frames, selected: np.ndarray) -> np.ndarray:
    """Map from the 8 selected joint rates to all 14 joint rates through velocity closure.

    Args:
        fr: frames.
        selected: (8,) int indices of the prescribed joints (the other 6 follow).

    Returns:
        (..., 14, 8) matrix N with theta_dot = N @ theta_dot_selected.

    Raises:
        numpy.linalg.LinAlgError: if the remaining joints' closure block is singular.
    """
    selected = np.asarray(selected)
    rest = np.setdiff1d(np.arange(N_JOINTS), selected)
    G = closure_jacobian(fr)
    G3 = G[..., rest]
    G2 = G[..., selected]
    X = -np.linalg.solve(G3, G2)  # (..., 6, 8)
    batch = G.shape[:-2]
    N = np.zeros(batch + (N_JOINTS, len(selected)))
    N[..., selected, np.arange(len(selected))] = 1.0
    N[..., rest, :] = X
    return N


class ClosureError(RuntimeError):
    """The loop-closure Newton iteration did not converge (or met a singular Jacobian)."""


def solve_closure(
    model: Model,
    theta: np.ndarray,
    free: np.ndarray,
    *,
    tol: float = 1e-12,
    max_iter: int = 50,
    max_step: float = 0.5,
    raise_on_failure: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the position-level closure Phi(theta) = 0 for the ``free`` joints (batched Newton).

    Args:
        model: the physical model.
        theta: (..., 14) joint angles; the non-free entries are held, the free ones are the
            initial guess.
        free: (6,) int indices of the joints to solve for.
        tol: convergence threshold on max |Phi| (m and rad).
        max_iter: Newton iterations at most.
        max_step: largest joint update per iteration, rad (a damping for far starts).
        raise_on_failure: raise ClosureError when any batch member fails; otherwise return.

    Returns:
        (theta with the free joints solved, (...,) max |Phi| at the returned angles).

    Raises:
        ClosureError: if it does not converge (and ``raise_on_failure``).
    """
    free = np.asarray(free)
    th = np.array(theta, dtype=float, copy=True)
    for _ in range(max_iter):
        fr = forward(model, th)
        r = closure_residual(fr)
        err = np.abs(r).max(-1)
        if np.all(err < tol):
            return th, err
        G = closure_jacobian(fr)[..., free]
        try:
            step = -np.linalg.solve(G, r[..., None])[..., 0]
        except np.linalg.LinAlgError as exc:
            if raise_on_failure:
                raise ClosureError(f"closure Jacobian singular: {exc}") from exc
            break
        big = np.abs(step).max(-1, keepdims=True)
        step = step * np.minimum(1.0, max_step / np.maximum(big, 1e-300))
        step = np.where((err < tol)[..., None], 0.0, step)
        th[..., free] += step
    fr = forward(model, th)
    err = np.abs(closure_residual(fr)).max(-1)
    if raise_on_failure and not np.all(err < tol):
        raise ClosureError(
            f"loop closure did not converge in {max_iter} iterations (max residual {err.max():.3e})"
        )
    return th, err


def body_twists(fr: Frames, nu: np.ndarray) -> np.ndarray:
    """(..., 16, 6) every body's CM twist (v, w), base-frame components, from nu (..., 20)."""
    return np.einsum("...iab,...b->...ia", body_jacobians(fr), nu)


def system_momentum(model: Model, fr: Frames, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear momentum and angular momentum about the system CM.

    Args:
        model: the physical model.
        fr: frames.
        nu: (..., 20) quasi-velocities (v_b, w_b, theta_dot), base-frame components.

    Returns:
        ((..., 3) linear momentum, N s; (..., 3) angular momentum about the CM, N m s), both
        in base-frame components.
    """
    tw = body_twists(fr, nu)
    m = model.mass
    v = tw[..., :3]
    P = np.einsum("i,...ia->...a", m, v)
    c = np.einsum("i,...ia->...a", m, fr.p) / m.sum()
    r = fr.p - c[..., None, :]
    rel = v - (P / m.sum())[..., None, :]
    L = np.einsum("...iab,...ib->...a", world_inertia(model, fr), tw[..., 3:])
    L = L + np.einsum("i,...ia->...a", m, np.cross(r, rel))
    return P, L


def kinetic_energy(model: Model, fr: Frames, nu: np.ndarray) -> np.ndarray:
    """(...) total kinetic energy, J."""
    tw = body_twists(fr, nu)
    Iw = world_inertia(model, fr)
    lin = np.einsum("i,...ia,...ia->...", model.mass, tw[..., :3], tw[..., :3])
    ang = np.einsum("...ia,...iab,...ib->...", tw[..., 3:], Iw, tw[..., 3:])
    return 0.5 * (lin + ang)
