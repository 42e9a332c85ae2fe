"""N closed-chain systems stepped together: nu_dot = h + B u by one KKT solve, RK4 sub-steps, closure projection.

The engine of the batched environment (numpy only). Every array has a leading batch axis N; the
state of one system is the base position r0 (inertial, m), attitude q0 (w, x, y, z), the joint angles
theta (14, rad) and the quasi-velocities nu (20, ``analytic.state`` layout).

The accelerations are those of ``dynamics.tree_terms`` + ``dynamics.condensed`` (the tests check them
to roundoff), computed with less work:

* the mass matrix from composite subtree inertias: generator g (base translation e_a, base rotation
  e_a or joint j) is the screw s_g = (v0_g, w_g) = (e_a, 0), (0, e_a) or (o_j x k_j, k_j) acting on
  its subtree D_g; the subtree's momentum under it is h_g = (P_g, H_g) with P = m_D v0 + w x c_D and
  H = c_D x v0 + I_D w (c_D its first moment, I_D its inertia about the base origin), and
  Z_gl = s_g . h_l whenever D_l lies in D_g (zero when neither subtree holds the other): no 96 x 20
  body Jacobian is formed;
* the bias forces c_g = s_g . (F_g, N_g) from subtree sums of the bodies' bias wrenches;
* one solve of the KKT system [[Z, Theta^T], [Theta, 0]] [nu_dot; -lambda] = [z + u; zeta] per system
  instead of the inverse.

After the RK4 sub-steps of a period the remaining (dependent) joints are moved back onto the position
closure by Newton steps, and nu onto the velocity closure with the Jacobian at the projected angles.
A system whose state turns non-finite or whose projection fails only marks its own entries (NaN or
a large residual); the others are unaffected. ``COMPILED`` says whether the numba kernel of
``analytic.batched_numba`` is used (see ``set_backend``).
"""

from __future__ import annotations

import dataclasses
import os
import warnings

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.spin import omega_principal, principal_axes, transverse_fraction
from mjdetumble.analytic.state import NU_BASE_ANGULAR, NU_BASE_LINEAR, NU_JOINTS, NU_SIZE, joint_index
from mjdetumble.model.params import BETA_END, N_BODIES, N_JOINTS, TARGET, Model
from mjdetumble.model.rotations import cross3, quat_derivative, quat_to_matrix, skew

SUBSTEP = 0.05  # (Seconds) default RK4 sub-step: 2.7e-4 rad against MuJoCo over 2 s (docs/env.md)
N_CON = 6  # closure equations of the cut weld H17

# --- constant tree structure ---------------------------------------------------------------------
_SUP = K.SUPPORT.T.astype(float)  # (14, 16): joint j moves body i
_JOINT_PARENT = K.PARENT[1 : N_BODIES - 1]  # (14,) body on the inner side of joint j
# bias-acceleration path segments (as in dynamics.tree_terms): bodies 1..15, then the weld points G, E
_SEG_PARENT = np.concatenate([K.PARENT[1:], [TARGET, BETA_END]])  # (17,)
_SEG_CHILD = np.concatenate([np.arange(1, N_BODIES), [TARGET, BETA_END]])  # (17,)
_N_SEG = N_BODIES + 1
_ANC = np.zeros((N_BODIES + 2, _N_SEG))  # (18, 17): segment s lies on the path base -> point i
for _i in range(1, N_BODIES + 2):
    _ANC[_i, _i - 1] = 1.0
    _k = _SEG_PARENT[_i - 1]
    while _k > 0:
        _ANC[_i, _k - 1] = 1.0
        _k = K.PARENT[_k]
# generator ancestry: _UPPER[g, l] = 1 if D_l lies in D_g and g <= l (joint ancestors have lower indices)
_UPPER = np.zeros((NU_SIZE, NU_SIZE))
_UPPER[:6, :] = 1.0
_UPPER[6:, 6:] = K.SUPPORT[1 : N_BODIES - 1, :].T  # joint j on the path to body m + 1 (moved by joint m)
_UPPER = np.triu(_UPPER)
_DIAG = np.eye(NU_SIZE, dtype=bool)

BACKENDS = ("numpy", "numba")
_BACKEND_ENV = "MJDETUMBLE_BATCHED"  # "numpy" forces the numpy path; default: numba when installed
_kernel = None
COMPILED = False


def set_backend(name: str) -> bool:
    """Use the numba kernel (``"numba"``, when installed) or the numpy path for ``advance``; True if compiled.

    Raises:
        ValueError: an unknown name.
    """
    global _kernel, COMPILED
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; choose from {list(BACKENDS)}")
    _kernel = None
    if name == "numba":
        try:
            from mjdetumble.analytic import batched_numba as _kernel
        except ImportError:
            _kernel = None
    COMPILED = _kernel is not None
    return COMPILED


def backend() -> str:
    """The backend ``advance`` uses now: ``"numba"`` (the compiled kernel) or ``"numpy"``."""
    return "numba" if COMPILED else "numpy"


if not set_backend("numpy" if os.environ.get(_BACKEND_ENV, "numba") == "numpy" else "numba") and _BACKEND_ENV not in os.environ:
    # numba is a regular dependency (pyproject): a missing or broken install is worth a word, not an error
    warnings.warn("numba could not be imported: the batched env runs the numpy fallback (about 6x slower); "
                  f"set {_BACKEND_ENV}=numpy to choose it and silence this", RuntimeWarning, stacklevel=2)


@dataclasses.dataclass
class BatchState:
    """States of N systems.

    Attributes:
        base_pos: (N, 3) base CM, inertial frame, m.
        base_quat: (N, 4) base attitude (w, x, y, z), base -> inertial.
        theta: (N, 14) joint angles H2..H15, rad.
        nu: (N, 20) quasi-velocities (v_b, w_b in the base frame, theta_dot).
    """

    base_pos: np.ndarray
    base_quat: np.ndarray
    theta: np.ndarray
    nu: np.ndarray

    def copy(self) -> BatchState:
        """A deep copy."""
        return BatchState(self.base_pos.copy(), self.base_quat.copy(), self.theta.copy(), self.nu.copy())

    def rows(self, idx: np.ndarray) -> BatchState:
        """The systems idx (an index array or an (N,) bool mask) as a new batch."""
        return BatchState(self.base_pos[idx], self.base_quat[idx], self.theta[idx], self.nu[idx])

    def assign(self, idx: np.ndarray, other: BatchState) -> None:
        """Overwrite the systems idx (an index array or an (N,) bool mask) with ``other``'s, one per selected system."""
        for name in ("base_pos", "base_quat", "theta", "nu"):
            getattr(self, name)[idx] = getattr(other, name)


def frame_rows(fr: K.Frames, idx: np.ndarray) -> K.Frames:
    """The frames of the systems idx (index array or bool mask) of a batch."""
    return K.Frames(**{f.name: getattr(fr, f.name)[idx] for f in dataclasses.fields(fr)})


@dataclasses.dataclass
class Closed:
    """The closed-chain terms at N states: Z nu_dot = z + u + Theta^T lambda, Theta nu_dot = zeta.

    Attributes:
        Z: (N, 20, 20) mass matrix.
        z: (N, 20) generalized forces other than u (minus the bias forces).
        G: (N, 6, 14) joint block of the cut-weld Jacobian Theta = [0 | G].
        zeta: (N, 6) constraint acceleration term.
    """

    Z: np.ndarray
    z: np.ndarray
    G: np.ndarray
    zeta: np.ndarray


def _inertia_about_origin(model: Model, fr: K.Frames) -> tuple[np.ndarray, np.ndarray]:
    """Each body's rotational inertia about its CM (N, 16, 3, 3) and about the base origin (N, 16, 3, 3)."""
    Iw = (fr.R * model.inertia[:, None, :]) @ np.swapaxes(fr.R, -1, -2)
    p = fr.p
    pp = np.sum(p * p, -1)
    IO = Iw + model.mass[:, None, None] * (pp[..., None, None] * np.eye(3) - p[..., :, None] * p[..., None, :])
    return Iw, IO


def _generators(model: Model, fr: K.Frames, mp: np.ndarray, IO: np.ndarray, ok: np.ndarray, kc: np.ndarray, cxok: np.ndarray):
    """Screws S (N, 20, 6) and subtree momenta Hm (N, 20, 6) of the 20 generators (module docstring).

    mp (N, 16, 3) are the bodies' first moments m_i p_i, IO their inertias about the base origin; ok, kc
    and cxok (N, 14, 3) the products o_j x k_j, k_j x c_j and c_j x (o_j x k_j), c_j the subtree first moments.
    """
    batch = fr.p.shape[0]
    m = model.mass
    I_sub = (_SUP @ IO.reshape(batch, N_BODIES, 9)).reshape(batch, N_JOINTS, 3, 3)
    ct, It, mt = mp.sum(1), IO.sum(1), m.sum()
    k = fr.joint_axis
    S = np.zeros((batch, NU_SIZE, 6))
    S[:, [0, 1, 2, 3, 4, 5], [0, 1, 2, 3, 4, 5]] = 1.0
    S[:, 6:, :3], S[:, 6:, 3:] = ok, k
    Hm = np.empty((batch, NU_SIZE, 6))
    sk = skew(ct)  # sk @ e_a = ct x e_a
    Hm[:, :3, :3] = mt * np.eye(3)
    Hm[:, :3, 3:] = np.swapaxes(sk, -1, -2)  # rows a: H = ct x e_a
    Hm[:, 3:6, :3] = sk  # rows a: P = e_a x ct = -(ct x e_a)
    Hm[:, 3:6, 3:] = It  # rows a: H = It e_a (It symmetric)
    Hm[:, 6:, :3] = (_SUP @ m)[:, None] * ok + kc
    Hm[:, 6:, 3:] = cxok + (I_sub @ k[..., None])[..., 0]
    return S, Hm


def closed_terms(model: Model, theta: np.ndarray, nu: np.ndarray, fr: K.Frames | None = None) -> Closed:
    """Mass matrix, bias forces and cut-weld terms of N systems (the values of ``dynamics.tree_terms``).

    Args:
        model: the physical model.
        theta: (N, 14) joint angles, rad.
        nu: (N, 20) quasi-velocities.
        fr: ``kinematics.forward(model, theta)`` if already computed.

    Returns:
        The terms (``Closed``).
    """
    fr = K.forward(model, theta) if fr is None else fr
    batch = theta.shape[0]
    m = model.mass
    p, o, k = fr.p, fr.joint_pos, fr.joint_axis
    g, e = fr.grasp_beta_pos, fr.ee_beta_pos
    vb, wb, thd = nu[:, NU_BASE_LINEAR], nu[:, NU_BASE_ANGULAR], nu[:, NU_JOINTS]
    Iw, IO = _inertia_about_origin(model, fr)
    mp = m[:, None] * p  # (N, 16, 3) first moments
    c_sub = _SUP @ mp  # (N, 14, 3) of the joints' subtrees

    # angular velocities, then the first round of cross products (one call: numpy's per-call cost dominates)
    kq = k * thd[..., None]
    w = wb[:, None, :] + K.SUPPORT.astype(float) @ kq  # (N, 16, 3)
    Iww = (Iw @ w[..., None])[..., 0]
    pts = np.concatenate([p, g[:, None, :], e[:, None, :]], 1)  # (N, 18, 3): CMs, G, E
    q = np.concatenate([o, pts[:, TARGET:, :]], 1)  # (N, 17, 3) inbound point of each segment
    d1 = q - p[:, _SEG_PARENT, :]
    d2 = pts[:, 1:, :] - q
    wp, wc = w[:, _SEG_PARENT, :], w[:, _SEG_CHILD, :]
    n, nj = _N_SEG, N_JOINTS
    X1 = cross3(
        np.concatenate([w[:, _JOINT_PARENT, :], wp, wc, w, wb[:, None, :], o, k], 1),
        np.concatenate([kq, d1, d2, Iww, vb[:, None, :], k, c_sub], 1),
    )
    al = K.SUPPORT.astype(float) @ X1[:, :nj, :]  # (N, 16, 3) bias angular accelerations
    wxd = X1[:, nj : nj + 2 * n, :]
    wIw = X1[:, nj + 2 * n : nj + 2 * n + N_BODIES, :]
    wxv = X1[:, nj + 2 * n + N_BODIES, :]
    ok = X1[:, -2 * nj : -nj, :]  # o_j x k_j
    kc = X1[:, -nj:, :]  # k_j x c_sub_j

    # cut weld: G (6, 14) and its velocity error
    arm = np.where(K.ALPHA_MASK[:, None], g[:, None, :], e[:, None, :]) - o  # (N, 14, 3)
    G = np.swapaxes(np.concatenate([cross3(k, arm), k], -1) * K.CLOSURE_SIGN, -1, -2)
    theta_nu = (G @ thd[..., None])[..., 0]

    # second round: bias accelerations of the CMs and weld points, and c_sub x (o x k)
    X2 = cross3(
        np.concatenate([al[:, _SEG_PARENT, :], al[:, _SEG_CHILD, :], wp, wc, wb[:, None, :], wb[:, None, :], c_sub], 1),
        np.concatenate([d1, d2, wxd, theta_nu.reshape(batch, 2, 3), ok], 1),
    )
    inc = X2[:, 0:n] + X2[:, n : 2 * n] + X2[:, 2 * n : 3 * n] + X2[:, 3 * n : 4 * n]
    a = wxv[:, None, :] + _ANC @ inc  # (N, 18, 3)
    cxok = X2[:, 4 * n + 2 :, :]

    # bias wrenches, their subtree sums about the base origin, and the generalized bias forces
    F = m[:, None] * a[:, :N_BODIES, :]
    nt = (Iw @ al[..., None])[..., 0] + wIw
    Nl = cross3(p, F) + nt
    S, Hm = _generators(model, fr, mp, IO, ok, kc, cxok)
    c = np.empty((batch, NU_SIZE))
    c[:, :3], c[:, 3:6] = F.sum(1), Nl.sum(1)  # base generators: total force and moment about the base origin
    c[:, 6:] = np.sum(ok * (_SUP @ F) + k * (_SUP @ Nl), -1)  # joint j: (o_j x k_j) . F_j + k_j . N_j
    X = (S @ np.swapaxes(Hm, -1, -2)) * _UPPER
    Z = X + np.swapaxes(X, -1, -2)
    Z[:, _DIAG] *= 0.5

    acc = np.concatenate([a[:, N_BODIES] - a[:, N_BODIES + 1], al[:, TARGET] - al[:, BETA_END]], -1)
    zeta = X2[:, 4 * n : 4 * n + 2].reshape(batch, 6) - acc
    return Closed(Z=Z, z=-c, G=G, zeta=zeta)


def _solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched solve of A x = b ((N, n, n), (N, n)); a singular member gets NaN instead of failing all."""
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.full(b.shape, np.nan)
        for i in range(A.shape[0]):
            try:
                out[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError:
                pass
        return out


def accelerations(terms: Closed, tau: np.ndarray) -> np.ndarray:
    """nu_dot (N, 20) of the closed chain under joint torques tau (N, 14) N m: one KKT solve per system."""
    batch = tau.shape[0]
    n = NU_SIZE + N_CON
    kkt = np.zeros((batch, n, n))
    kkt[:, :NU_SIZE, :NU_SIZE] = terms.Z
    kkt[:, 6:NU_SIZE, NU_SIZE:] = np.swapaxes(terms.G, -1, -2)
    kkt[:, NU_SIZE:, 6:NU_SIZE] = terms.G
    rhs = np.concatenate([terms.z, terms.zeta], -1)
    rhs[:, 6:NU_SIZE] += tau
    return _solve(kkt, rhs)[:, :NU_SIZE]


def _derivatives(model: Model, s: BatchState, tau: np.ndarray, fr: K.Frames | None = None) -> tuple[np.ndarray, ...]:
    nu = s.nu
    R0 = quat_to_matrix(s.base_quat)
    nu_dot = accelerations(closed_terms(model, s.theta, nu, fr), tau)
    r_dot = (R0 @ nu[:, NU_BASE_LINEAR, None])[..., 0]
    return r_dot, quat_derivative(s.base_quat, nu[:, NU_BASE_ANGULAR]), nu[:, NU_JOINTS], nu_dot


def _shifted(s: BatchState, d: tuple[np.ndarray, ...], h: float) -> BatchState:
    return BatchState(s.base_pos + h * d[0], s.base_quat + h * d[1], s.theta + h * d[2], s.nu + h * d[3])


def rk4_step(model: Model, s: BatchState, tau: np.ndarray, dt: float, fr: K.Frames | None = None) -> BatchState:
    """One RK4 step of length dt (s) under torques tau (N, 14) held constant; the quaternion renormalized.

    Args:
        model: the physical model.
        s: the states.
        tau: (N, 14) joint torques, N m.
        dt: step, s.
        fr: frames at ``s.theta`` if known.

    Returns:
        The states after dt (not projected onto the closure).
    """
    k1 = _derivatives(model, s, tau, fr)
    k2 = _derivatives(model, _shifted(s, k1, dt / 2), tau)
    k3 = _derivatives(model, _shifted(s, k2, dt / 2), tau)
    k4 = _derivatives(model, _shifted(s, k3, dt), tau)
    d = tuple((a + 2.0 * b + 2.0 * c + e) / 6.0 for a, b, c, e in zip(k1, k2, k3, k4, strict=True))
    out = _shifted(s, d, dt)
    out.base_quat /= np.linalg.norm(out.base_quat, axis=-1, keepdims=True)
    return out


def project(
    model: Model, s: BatchState, free: np.ndarray, *, tol: float = 1e-12, max_iter: int = 4
) -> tuple[K.Frames, np.ndarray, np.ndarray, np.ndarray]:
    """Project every system onto the closure (in place): Newton on the ``free`` joints' angles, then their rates.

    Args:
        model: the physical model.
        s: the states (theta and nu are overwritten).
        free: (6,) indices of the joints the projection moves (the remaining joints).
        tol: Newton stops for a system once max |Phi| < tol (m, rad).
        max_iter: Newton steps at most.

    Returns:
        (frames at the projected angles, (N,) max |Phi| before, (N,) max |Theta nu| before, (N,) max |Phi|
        after the projection: above ``tol`` where Newton did not converge, NaN where the state is not finite).
    """
    free = np.asarray(free)
    fixed = np.setdiff1d(np.arange(N_JOINTS), free)
    for it in range(max_iter + 1):
        fr = K.forward(model, s.theta)
        r = K.closure_residual(fr)
        err = np.abs(r).max(-1)
        G = K.closure_jacobian(fr)
        if it == 0:
            before_pos = err
            before_vel = np.abs((G @ s.nu[:, NU_JOINTS, None])[..., 0]).max(-1)
        todo = err >= tol
        if it == max_iter or not todo.any():
            break
        step = -_solve(G[todo][:, :, free], r[todo])
        s.theta[np.ix_(np.flatnonzero(todo), free)] += step
    s.nu[:, joint_index(free)] = -_solve(G[:, :, free], (G[:, :, fixed] @ s.nu[:, joint_index(fixed), None])[..., 0])
    return fr, before_pos, before_vel, err


@dataclasses.dataclass
class StepReport:
    """Closure bookkeeping of one ``advance`` (each (N,)).

    Attributes:
        drift_pos: largest max |Phi| before a projection, m / rad.
        drift_vel: largest max |Theta nu| before a projection (m/s, rad/s).
        closure: max |Phi| after the last projection (NaN for a non-finite state).
    """

    drift_pos: np.ndarray
    drift_vel: np.ndarray
    closure: np.ndarray


def advance(
    model: Model,
    s: BatchState,
    tau: np.ndarray,
    duration: float,
    free: np.ndarray,
    *,
    substep: float = SUBSTEP,
    fr: K.Frames | None = None,
) -> tuple[BatchState, K.Frames | None, StepReport]:
    """Hold torques tau over ``duration`` seconds: RK4 sub-steps, each followed by the closure projection.

    Args:
        model: the physical model.
        s: the states at the start (closure-consistent).
        tau: (N, 14) joint torques, N m, held over the whole duration.
        duration: s; split into ceil(duration / substep) equal sub-steps.
        free: (6,) joints moved by the projection.
        substep: largest RK4 sub-step, s.
        fr: frames at ``s.theta`` if known.

    Returns:
        (the new states, frames at their angles (None from the compiled path), the closure report).
    """
    n = max(1, int(np.ceil(duration / substep - 1e-9)))
    h = duration / n
    if _kernel is not None:
        return _advance_compiled(model, s, tau, n, h, free)
    dp = np.zeros(len(tau))
    dv = np.zeros(len(tau))
    for _ in range(n):
        s = rk4_step(model, s, tau, h, fr)
        fr, p0, v0, err = project(model, s, free)
        dp, dv = np.fmax(dp, p0), np.fmax(dv, v0)
    bad = ~(np.all(np.isfinite(s.theta), -1) & np.all(np.isfinite(s.nu), -1))
    err = np.where(bad, np.nan, err)
    return s, fr, StepReport(drift_pos=dp, drift_vel=dv, closure=err)


@dataclasses.dataclass
class SpinReport:
    """What the task measures of N states (each (N,) unless noted).

    Attributes:
        transverse_fraction: f of the base angular velocity in the locked system's principal axes (``analytic.spin``).
        momentum_angle: angle between L and the maximum principal axis p1, rad.
        weld_pos: largest position residual of the cut weld, m.
        weld_rot: largest rotation residual of the cut weld, rad.
        momentum: (N, 3) angular momentum about the system CM, inertial frame, N m s.
    """

    transverse_fraction: np.ndarray
    momentum_angle: np.ndarray
    weld_pos: np.ndarray
    weld_rot: np.ndarray
    momentum: np.ndarray


def spin_report(model: Model, s: BatchState, fr: K.Frames | None = None) -> SpinReport:
    """The task's measures of N states (finite ones; the compiled kernel when in use).

    Args:
        model: the physical model.
        s: the states.
        fr: frames at ``s.theta`` if known (numpy path).

    Returns:
        The measures (``SpinReport``).
    """
    if _kernel is not None:
        m = _kernel.measure_packed(model, np.concatenate([s.base_pos, s.base_quat, s.theta, s.nu], -1))
        return SpinReport(m[:, 0], m[:, 1], m[:, 2], m[:, 3], m[:, 4:7])
    fr = K.forward(model, s.theta) if fr is None else fr
    I_l, C = K.momentum_maps(model, fr)
    w = s.nu[:, NU_BASE_ANGULAR]
    L = (I_l @ w[..., None])[..., 0] + (C @ s.nu[:, NU_JOINTS, None])[..., 0]
    f = np.asarray(transverse_fraction(omega_principal(I_l, w)))
    p1 = principal_axes(I_l)[1][..., :, 0]
    along = np.sum(p1 * L, -1)
    angle = np.arctan2(np.linalg.norm(L - p1 * along[..., None], axis=-1), np.abs(along))
    r = np.abs(K.closure_residual(fr))
    L_world = (quat_to_matrix(s.base_quat) @ L[..., None])[..., 0]
    return SpinReport(f, angle, r[:, :3].max(-1), r[:, 3:].max(-1), L_world)


def _advance_compiled(model: Model, s: BatchState, tau: np.ndarray, n: int, h: float, free: np.ndarray):
    Y = np.concatenate([s.base_pos, s.base_quat, s.theta, s.nu], -1)
    rep = _kernel.advance_packed(model, Y, tau, n, h, free)
    out = BatchState(Y[:, 0:3].copy(), Y[:, 3:7].copy(), Y[:, 7:21].copy(), Y[:, 21:41].copy())
    bad = ~(np.all(np.isfinite(out.theta), -1) & np.all(np.isfinite(out.nu), -1))
    closure = np.where(bad, np.nan, rep[:, 2])
    return out, None, StepReport(drift_pos=rep[:, 0], drift_vel=rep[:, 1], closure=closure)


__all__ = [
    "BACKENDS", "COMPILED", "BatchState", "Closed", "N_CON", "SUBSTEP", "SpinReport", "StepReport", "accelerations", "advance",
    "closed_terms", "frame_rows", "project", "rk4_step", "set_backend", "spin_report",
]
