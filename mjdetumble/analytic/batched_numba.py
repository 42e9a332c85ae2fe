"""The compiled path of ``analytic.batched``: the same sub-stepped RK4 and closure projection per system, in numba.

Optional (``pip install numba``); ``analytic.batched`` falls back to numpy without it, and the tests
check that both agree to roundoff. The arithmetic is the one of the numpy path written per system:
forward kinematics along each arm, angular velocities and bias accelerations by a recursion over the
parents, the mass matrix from composite subtree inertias (Z_gl = s_g . h_l), the KKT system per RK4
stage by a Cholesky factor of Z and the 6 x 6 Schur complement of the weld (faster than one 26 x 26
LU here), and Newton plus velocity projection on the remaining joints.
Systems run in parallel over numba's threads (``numba.set_num_threads``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from mjdetumble.analytic import batched_numba_core as C
from mjdetumble.analytic import kinematics as K
from mjdetumble.model.params import BETA_END, N_BODIES, N_JOINTS, TARGET, Model, load_model

_NV = 6 + N_JOINTS
_JIT = C.JIT
_PARALLEL_MIN = 8  # below this many systems one thread is faster than waking numba's thread pool


@nb.njit(**_JIT)
def _accel(nu, tau, mass, inertia, parent, joint_of, support, R, p, o, k, g, e, out):
    """nu_dot (20,) of one system under joint torques tau (14,), given its frames."""
    A, rhs, G, zeta = _system(nu, tau, mass, inertia, parent, joint_of, support, R, p, o, k, g, e)
    C.kkt_solve(A, rhs, G, zeta, out)


@nb.njit(**_JIT)
def _system(nu, tau, mass, inertia, parent, joint_of, support, R, p, o, k, g, e):
    """The KKT system of one system given its frames: (mass matrix Z, z + u, weld Jacobian G, zeta)."""
    nb_ = N_BODIES
    w = np.zeros((nb_, 3))
    al = np.zeros((nb_, 3))
    a = np.zeros((nb_ + 2, 3))
    Iw = np.empty((nb_, 3, 3))
    tmp, tmp2, d = np.empty(3), np.empty(3), np.empty(3)
    _bias(nu, inertia, parent, joint_of, R, p, o, k, g, e, w, al, a, Iw, tmp, tmp2, d)
    msub, csub, Isub, Fs, Ns = _subtree_sums(mass, parent, Iw, p, a, al, w)
    return _assemble(nu, tau, support, msub, csub, Isub, Fs, Ns, a, al, w, o, k, g, e)


@nb.njit(**_JIT)
def _bias(nu, inertia, parent, joint_of, R, p, o, k, g, e, w, al, a, Iw, tmp, tmp2, d):
    """Into w, al, a, Iw: the bodies' angular velocities, bias angular and linear accelerations, world inertias."""
    nb_ = N_BODIES
    for i in range(3):
        w[0, i] = nu[3 + i]
    C.cross(nu[3:6], nu[0:3], tmp)
    for i in range(3):
        a[0, i] = tmp[i]
    for b in range(nb_):
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for m in range(3):
                    acc += R[b, r, m] * inertia[b, m] * R[b, c, m]
                Iw[b, r, c] = acc
    # angular velocities, bias angular and linear accelerations, body by body (parents first)
    for b in range(1, nb_):
        pa, j = parent[b], joint_of[b]
        for i in range(3):
            w[b, i] = w[pa, i]
            al[b, i] = al[pa, i]
        if j >= 0:
            for i in range(3):
                tmp2[i] = k[j, i] * nu[6 + j]
                w[b, i] += tmp2[i]
            C.cross(w[pa], tmp2, tmp)
            for i in range(3):
                al[b, i] += tmp[i]
        q = o[j] if j >= 0 else p[b]
        _seg(a, pa, b, al, w, p, q, p[b], pa, b, tmp, tmp2, d)
    _seg(a, TARGET, nb_, al, w, p, g, g, TARGET, TARGET, tmp, tmp2, d)
    _seg(a, BETA_END, nb_ + 1, al, w, p, e, e, BETA_END, BETA_END, tmp, tmp2, d)


@nb.njit(**_JIT)
def _subtree_sums(mass, parent, Iw, p, a, al, w):
    """Per body's subtree: mass, first moment, inertia about the base origin, bias force and moment about the origin."""
    nb_ = N_BODIES
    tmp, tmp2, d = np.empty(3), np.empty(3), np.empty(3)
    # own terms, then accumulated backwards (children after parents)
    csub = np.zeros((nb_, 3))
    Isub = np.zeros((nb_, 3, 3))
    msub = np.zeros(nb_)
    Fs = np.zeros((nb_, 3))
    Ns = np.zeros((nb_, 3))
    for b in range(nb_):
        pp = p[b, 0] ** 2 + p[b, 1] ** 2 + p[b, 2] ** 2
        m = mass[b]
        msub[b] = m
        for r in range(3):
            csub[b, r] = m * p[b, r]
            for c in range(3):
                Isub[b, r, c] = Iw[b, r, c] + m * ((pp if r == c else 0.0) - p[b, r] * p[b, c])
            Fs[b, r] = m * a[b, r]
        # n = Iw al + w x Iw w; N = p x F + n
        for r in range(3):
            acc, acc2 = 0.0, 0.0
            for c in range(3):
                acc += Iw[b, r, c] * al[b, c]
                acc2 += Iw[b, r, c] * w[b, c]
            tmp[r] = acc
            tmp2[r] = acc2
        C.cross(w[b], tmp2, d)
        C.cross(p[b], Fs[b], tmp2)
        for r in range(3):
            Ns[b, r] = tmp[r] + d[r] + tmp2[r]
    for b in range(nb_ - 1, 0, -1):
        pa = parent[b]
        msub[pa] += msub[b]
        for r in range(3):
            csub[pa, r] += csub[b, r]
            Fs[pa, r] += Fs[b, r]
            Ns[pa, r] += Ns[b, r]
            for c in range(3):
                Isub[pa, r, c] += Isub[b, r, c]
    return msub, csub, Isub, Fs, Ns


@nb.njit(**_JIT)
def _seg(a, pa, dst, al, w, p, q, end, b1, b2, tmp, tmp2, d):
    """a[dst] = a[pa] + al_b1 x d1 + w_b1 x (w_b1 x d1) + al_b2 x d2 + w_b2 x (w_b2 x d2), d1 = q - p_pa, d2 = end - q."""
    for i in range(3):
        a[dst, i] = a[pa, i]
    for part in range(2):
        bb = b1 if part == 0 else b2
        for i in range(3):
            d[i] = (q[i] - p[pa, i]) if part == 0 else (end[i] - q[i])
        C.cross(al[bb], d, tmp)
        for i in range(3):
            a[dst, i] += tmp[i]
        C.cross(w[bb], d, tmp)
        C.cross(w[bb], tmp, tmp2)
        for i in range(3):
            a[dst, i] += tmp2[i]


@nb.njit(**_JIT)
def _assemble(nu, tau, support, msub, csub, Isub, Fs, Ns, a, al, w, o, k, g, e):
    """(mass matrix Z, right-hand side z + u, weld Jacobian G, zeta) of one system from its subtree sums."""
    A = np.zeros((_NV, _NV))
    rhs = np.zeros(_NV)
    zeta = np.empty(6)
    S = np.zeros((_NV, 6))  # screws (v0, w)
    H = np.zeros((_NV, 6))  # subtree momenta (P, H)
    tmp = np.empty(3)
    mt = msub[0]
    for i in range(3):
        S[i, i] = 1.0
        S[3 + i, 3 + i] = 1.0
    for j in range(N_JOINTS):
        C.cross(o[j], k[j], tmp)
        for i in range(3):
            S[6 + j, i] = tmp[i]
            S[6 + j, 3 + i] = k[j, i]
    for col in range(_NV):
        if col < 6:
            ct, It, ms = csub[0], Isub[0], mt
        else:
            ct, It, ms = csub[col - 5], Isub[col - 5], msub[col - 5]
        v0, ww = S[col, :3], S[col, 3:]
        C.cross(ww, ct, tmp)
        for i in range(3):
            H[col, i] = ms * v0[i] + tmp[i]
        C.cross(ct, v0, tmp)
        for i in range(3):
            acc = tmp[i]
            for c in range(3):
                acc += It[i, c] * ww[c]
            H[col, 3 + i] = acc
    for gg in range(_NV):
        for col in range(gg, _NV):
            if gg < 6 or support[gg - 6, col - 6]:  # D_col lies in D_gg
                acc = 0.0
                for i in range(6):
                    acc += S[gg, i] * H[col, i]
                A[gg, col] = acc
                A[col, gg] = acc
    # bias forces c, constraint rows
    for i in range(3):
        rhs[i] = -Fs[0, i]
        rhs[3 + i] = -Ns[0, i]
    for j in range(N_JOINTS):
        acc = 0.0
        for i in range(3):
            acc += S[6 + j, i] * Fs[j + 1, i] + k[j, i] * Ns[j + 1, i]
        rhs[6 + j] = -acc + tau[j]
    G = np.empty((6, N_JOINTS))
    C.jacobian(k, o, g, e, G)
    tn = np.zeros(6)
    for r in range(6):
        for j in range(N_JOINTS):
            tn[r] += G[r, j] * nu[6 + j]
    wb = nu[3:6]
    C.cross(wb, tn[:3], tmp)
    for i in range(3):
        zeta[i] = tmp[i] - (a[N_BODIES, i] - a[N_BODIES + 1, i])
    C.cross(wb, tn[3:], tmp)
    for i in range(3):
        zeta[3 + i] = tmp[i] - (al[TARGET, i] - al[BETA_END, i])
    return A, rhs, G, zeta


@nb.njit(**_JIT)
def _derivs(y, tau, c, frames, dy):
    """Write into dy (41,) the time derivative of the packed state y = [r0 (3), q0 (4), theta (14), nu (20)]."""
    E, Kc, KK, mount, to_target, to_grasp, mass, inertia, parent, joint_of, support = c
    R, p, o, k, g, e, gR = frames
    th, nu = y[7:21], y[21:41]
    C.forward(th, E, Kc, KK, mount, to_target, to_grasp, R, p, o, k, g, e, gR)
    qn = np.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
    w_, x, yy, z = y[3] / qn, y[4] / qn, y[5] / qn, y[6] / qn
    R0 = np.array([[1 - 2 * (yy * yy + z * z), 2 * (x * yy - w_ * z), 2 * (x * z + w_ * yy)],
                   [2 * (x * yy + w_ * z), 1 - 2 * (x * x + z * z), 2 * (yy * z - w_ * x)],
                   [2 * (x * z - w_ * yy), 2 * (yy * z + w_ * x), 1 - 2 * (x * x + yy * yy)]])
    for i in range(3):
        dy[i] = R0[i, 0] * nu[0] + R0[i, 1] * nu[1] + R0[i, 2] * nu[2]
    aw, ax, ay, az = y[3], y[4], y[5], y[6]
    bx, by, bz = nu[3], nu[4], nu[5]
    dy[3] = 0.5 * (-ax * bx - ay * by - az * bz)
    dy[4] = 0.5 * (aw * bx + ay * bz - az * by)
    dy[5] = 0.5 * (aw * by - ax * bz + az * bx)
    dy[6] = 0.5 * (aw * bz + ax * by - ay * bx)
    for j in range(N_JOINTS):
        dy[7 + j] = nu[6 + j]
    _accel(nu, tau, mass, inertia, parent, joint_of, support, R, p, o, k, g, e, dy[21:41])


@nb.njit(**_JIT)
def _project(y, free, fixed, c, frames, tol, max_iter, report):
    """Newton on the free joints' angles, then their rates, as batched.project; report = [dp, dv, err]."""
    E, Kc, KK, mount, to_target, to_grasp = c[0], c[1], c[2], c[3], c[4], c[5]
    R, p, o, k, g, e, gR = frames
    th, nu = y[7:21], y[21:41]
    r = np.empty(6)
    G = np.empty((6, N_JOINTS))
    A = np.empty((6, 6))
    err = 0.0
    for it in range(max_iter + 1):
        C.forward(th, E, Kc, KK, mount, to_target, to_grasp, R, p, o, k, g, e, gR)
        C.residual(R, gR, g, e, r)
        err = 0.0
        for i in range(6):
            err = max(err, abs(r[i]))
        if not np.isfinite(r).all():
            err = np.nan
        C.jacobian(k, o, g, e, G)
        if it == 0:
            report[0] = max(report[0], err)
            dv = 0.0
            for i in range(6):
                acc = 0.0
                for j in range(N_JOINTS):
                    acc += G[i, j] * nu[6 + j]
                dv = max(dv, abs(acc))
            report[1] = max(report[1], dv)
        if not err >= tol or it == max_iter:
            break
        for i in range(6):
            for jj in range(6):
                A[i, jj] = G[i, free[jj]]
            r[i] = -r[i]
        if not C.lu_solve(A, r):
            r[:] = np.nan
        for jj in range(6):
            th[free[jj]] += r[jj]
    for i in range(6):
        for jj in range(6):
            A[i, jj] = G[i, free[jj]]
        acc = 0.0
        for jj in range(fixed.size):
            acc += G[i, fixed[jj]] * nu[6 + fixed[jj]]
        r[i] = -acc
    if not C.lu_solve(A, r):
        r[:] = np.nan
    for jj in range(6):
        nu[6 + free[jj]] = r[jj]
    report[2] = err


@nb.njit(**_JIT)
def _advance_one(y, tau, n, h, free, fixed, c, report):
    R, p = np.empty((N_BODIES, 3, 3)), np.empty((N_BODIES, 3))
    o, k = np.empty((N_JOINTS, 3)), np.empty((N_JOINTS, 3))
    g, e, gR = np.empty(3), np.empty(3), np.empty((3, 3))
    frames = (R, p, o, k, g, e, gR)
    m = y.size
    k1, k2, k3, k4, ys = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for _ in range(n):
        _derivs(y, tau, c, frames, k1)
        for i in range(m):
            ys[i] = y[i] + 0.5 * h * k1[i]
        _derivs(ys, tau, c, frames, k2)
        for i in range(m):
            ys[i] = y[i] + 0.5 * h * k2[i]
        _derivs(ys, tau, c, frames, k3)
        for i in range(m):
            ys[i] = y[i] + h * k3[i]
        _derivs(ys, tau, c, frames, k4)
        for i in range(m):
            y[i] += h * ((k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0)
        qn = np.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
        for i in range(3, 7):
            y[i] /= qn
        _project(y, free, fixed, c, frames, 1e-12, 4, report)


@nb.njit(parallel=True, cache=True)
def _advance_all(Y, tau, n, h, free, fixed, c, reports):
    for s in nb.prange(Y.shape[0]):
        _advance_one(Y[s], tau[s], n, h, free, fixed, c, reports[s])


@nb.njit(**_JIT)
def _advance_serial(Y, tau, n, h, free, fixed, c, reports):
    for s in range(Y.shape[0]):
        _advance_one(Y[s], tau[s], n, h, free, fixed, c, reports[s])



@nb.njit(**_JIT)
def locked_inertia_momentum(nu, mass, inertia, parent, joint_of, R, p, o, k):
    """Locked inertia about the system CM (3, 3) and angular momentum about it (3,), base frame, from the frames."""
    w, v = np.zeros((N_BODIES, 3)), np.zeros((N_BODIES, 3))
    tmp, d, e = np.empty(3), np.empty(3), np.empty(3)
    for i in range(3):
        w[0, i], v[0, i] = nu[3 + i], nu[i]
    for b in range(1, N_BODIES):  # CM velocities through each segment: parent CM -> joint (parent), joint -> CM (child)
        pa, j = parent[b], joint_of[b]
        for i in range(3):
            w[b, i] = w[pa, i] + (k[j, i] * nu[6 + j] if j >= 0 else 0.0)
            d[i] = (o[j, i] if j >= 0 else p[b, i]) - p[pa, i]
        C.cross(w[pa], d, tmp)
        for i in range(3):
            v[b, i] = v[pa, i] + tmp[i]
            d[i] = p[b, i] - (o[j, i] if j >= 0 else p[b, i])
        C.cross(w[b], d, tmp)
        for i in range(3):
            v[b, i] += tmp[i]
    mt, cm, P = 0.0, np.zeros(3), np.zeros(3)
    for b in range(N_BODIES):
        mt += mass[b]
        for i in range(3):
            cm[i] += mass[b] * p[b, i]
            P[i] += mass[b] * v[b, i]
    cm /= mt
    P /= mt
    Il, L = np.zeros((3, 3)), np.zeros(3)
    for b in range(N_BODIES):
        for i in range(3):
            d[i] = p[b, i] - cm[i]
        rr = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        for i in range(3):
            for jj in range(3):
                acc = 0.0
                for m in range(3):
                    acc += R[b, i, m] * inertia[b, m] * R[b, jj, m]
                Il[i, jj] += acc + mass[b] * ((rr if i == jj else 0.0) - d[i] * d[jj])
                L[i] += acc * w[b, jj]
        for i in range(3):
            tmp[i] = v[b, i] - P[i]
        C.cross(d, tmp, e)
        for i in range(3):
            L[i] += mass[b] * e[i]
    return Il, L


@nb.njit(**_JIT)
def _measure_one(y, c, out):
    """Write into out (7,) [f, momentum angle, weld pos, weld rot, L (3, inertial)] of the packed state y (spin_report)."""
    E, Kc, KK, mount, to_target, to_grasp, mass, inertia = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]
    parent, joint_of = c[8], c[9]
    R, p = np.empty((N_BODIES, 3, 3)), np.empty((N_BODIES, 3))
    o, k = np.empty((N_JOINTS, 3)), np.empty((N_JOINTS, 3))
    g, e, gR = np.empty(3), np.empty(3), np.empty((3, 3))
    th, nu = y[7:21], y[21:41]
    C.forward(th, E, Kc, KK, mount, to_target, to_grasp, R, p, o, k, g, e, gR)
    r = np.empty(6)
    C.residual(R, gR, g, e, r)
    out[2] = max(abs(r[0]), abs(r[1]), abs(r[2]))
    out[3] = max(abs(r[3]), abs(r[4]), abs(r[5]))
    Il, L = locked_inertia_momentum(nu, mass, inertia, parent, joint_of, R, p, o, k)
    p1 = np.empty(3)
    C.top_eigvec3(Il, p1)
    wb = nu[3:6]
    a_w = p1[0] * wb[0] + p1[1] * wb[1] + p1[2] * wb[2]
    a_l = p1[0] * L[0] + p1[1] * L[1] + p1[2] * L[2]
    tw, tl, nw = 0.0, 0.0, 0.0
    for i in range(3):
        tw += (wb[i] - p1[i] * a_w) ** 2
        tl += (L[i] - p1[i] * a_l) ** 2
        nw += wb[i] ** 2
    out[0] = np.sqrt(tw) / np.sqrt(nw) if nw > 0.0 else 0.0
    out[1] = np.arctan2(np.sqrt(tl), abs(a_l))
    qn = np.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
    qw, x, yy, z = y[3] / qn, y[4] / qn, y[5] / qn, y[6] / qn
    R0 = np.array([[1 - 2 * (yy * yy + z * z), 2 * (x * yy - qw * z), 2 * (x * z + qw * yy)],
                   [2 * (x * yy + qw * z), 1 - 2 * (x * x + z * z), 2 * (yy * z - qw * x)],
                   [2 * (x * z - qw * yy), 2 * (yy * z + qw * x), 1 - 2 * (x * x + yy * yy)]])
    for i in range(3):
        out[4 + i] = R0[i, 0] * L[0] + R0[i, 1] * L[1] + R0[i, 2] * L[2]


@nb.njit(parallel=True, cache=True)
def _measure_all(Y, c, out):
    for s in nb.prange(Y.shape[0]):
        _measure_one(Y[s], c, out[s])


@nb.njit(**_JIT)
def _measure_serial(Y, c, out):
    for s in range(Y.shape[0]):
        _measure_one(Y[s], c, out[s])


@nb.njit(**_JIT)
def _mixed_one(th, nu, idx, c, h_out, B_out):
    """Into h_out (8,) and B_out (8, 8): the rows idx of h and the block (idx, idx) of B in nu_dot = h + B u.

    B is the KKT solve of the unit torque e_j with zeta = 0 (no bias), on the same mass matrix: no
    difference of nearly equal terms.
    """
    E, Kc, KK, mount, to_target, to_grasp, mass, inertia, parent, joint_of, support = c
    R, p = np.empty((N_BODIES, 3, 3)), np.empty((N_BODIES, 3))
    o, k = np.empty((N_JOINTS, 3)), np.empty((N_JOINTS, 3))
    g, e, gR = np.empty(3), np.empty(3), np.empty((3, 3))
    C.forward(th, E, Kc, KK, mount, to_target, to_grasp, R, p, o, k, g, e, gR)
    acc = np.empty(_NV)
    Z, rhs0, G, zeta = _system(nu, np.zeros(N_JOINTS), mass, inertia, parent, joint_of, support, R, p, o, k, g, e)
    C.kkt_solve(Z.copy(), rhs0, G, zeta, acc)  # (the solve overwrites Z by its factor)
    for r in range(idx.size):
        h_out[r] = acc[idx[r]]
    zero = np.zeros(6)
    for col in range(idx.size):
        rhs = np.zeros(_NV)
        rhs[idx[col]] = 1.0
        C.kkt_solve(Z.copy(), rhs, G, zero, acc)
        for r in range(idx.size):
            B_out[r, col] = acc[idx[r]]


def mixed_selected(model: Model, theta: np.ndarray, nu: np.ndarray, selected: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(h2 (8,), B22 (8, 8)) of the condensed dynamics for the joints ``selected`` (``dynamics.condensed``'s blocks).

    One system, compiled: what ``control.ComputedTorque`` needs per update (the tests check it against
    ``dynamics.condensed`` to roundoff).
    """
    idx = 6 + np.asarray(selected, np.int64)
    h2, B22 = np.empty(idx.size), np.empty((idx.size, idx.size))
    _mixed_one(np.ascontiguousarray(theta, float), np.ascontiguousarray(nu, float), idx, _constants_of(model), h2, B22)
    return h2, B22


@nb.njit(parallel=True, cache=True)
def _mixed_all(th, nu, idx, c, h_out, B_out):
    for s in nb.prange(th.shape[0]):
        _mixed_one(th[s], nu[s], idx, c, h_out[s], B_out[s])


@nb.njit(**_JIT)
def _mixed_serial(th, nu, idx, c, h_out, B_out):
    for s in range(th.shape[0]):
        _mixed_one(th[s], nu[s], idx, c, h_out[s], B_out[s])


def mixed_selected_batch(model: Model, theta: np.ndarray, nu: np.ndarray,
                         selected: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``mixed_selected`` of N systems at once (theta (N, 14), nu (N, 20)): h2 (N, 8), B22 (N, 8, 8), compiled.

    The velocity action mode of the batched env (``envs.task.velocity_torque``); threads over the systems
    from ``_PARALLEL_MIN`` on.
    """
    idx = 6 + np.asarray(selected, np.int64)
    th, v = np.ascontiguousarray(theta, float), np.ascontiguousarray(nu, float)
    h2, B22 = np.empty((th.shape[0], idx.size)), np.empty((th.shape[0], idx.size, idx.size))
    if th.shape[0]:
        kernel = _mixed_all if th.shape[0] >= _PARALLEL_MIN else _mixed_serial
        kernel(th, v, idx, _constants_of(model), h2, B22)
    return h2, B22


def _constants_of(model: Model) -> tuple:
    cached = model.__dict__.get("_batched_numba_constants")
    if cached is None:
        cached = constants(model)
        object.__setattr__(model, "_batched_numba_constants", cached)  # not a field: digest/eq unaffected
    return cached


def measure_packed(model: Model, Y: np.ndarray) -> np.ndarray:
    """(N, 7) [f, momentum angle (rad), weld pos (m), weld rot (rad), L (3, N m s, inertial)] of packed states Y (N, 41)."""
    out = np.empty((Y.shape[0], 7))
    if Y.shape[0]:
        kernel = _measure_all if Y.shape[0] >= _PARALLEL_MIN else _measure_serial
        kernel(np.ascontiguousarray(Y), _constants_of(model), out)
    return out


def constants(model: Model) -> tuple:
    """The kernel's constant arrays of a model (kinematics constants, masses, tree structure)."""
    kc = K.constants(model)
    return (np.ascontiguousarray(kc.E), np.ascontiguousarray(kc.K), np.ascontiguousarray(kc.KK), np.ascontiguousarray(kc.mount),
            np.ascontiguousarray(kc.to_target), np.ascontiguousarray(kc.to_grasp_beta), np.asarray(model.mass, float),
            np.asarray(model.inertia, float), K.PARENT.astype(np.int64), K.JOINT_OF.astype(np.int64),
            np.ascontiguousarray(K.SUPPORT[1 : N_BODIES - 1, :].T))


def advance_packed(model: Model, Y: np.ndarray, tau: np.ndarray, n: int, h: float, free: np.ndarray) -> np.ndarray:
    """Advance packed states Y (N, 41) = [r0, q0, theta, nu] in place: n RK4 sub-steps of h s, each projected.

    Returns:
        (N, 3) [largest max |Phi| before a projection, largest max |Theta nu| before, max |Phi| after the last].
    """
    cached = _constants_of(model)
    free = np.asarray(free, np.int64)
    fixed = np.setdiff1d(np.arange(N_JOINTS), free).astype(np.int64)
    reports = np.zeros((Y.shape[0], 3))
    kernel = _advance_all if Y.shape[0] >= _PARALLEL_MIN else _advance_serial
    kernel(Y, np.ascontiguousarray(tau, float), int(n), float(h), free, fixed, cached, reports)
    return reports


def warm_up() -> None:
    """Compile (or load from numba's cache) the tracker's kernels: ``make setup`` runs it once.

    ``mixed_selected``, and the batched env's velocity mode's ``mixed_selected_batch``.

    A fresh checkout compiles it at its first call (7.5 s measured; a fresh clone's first ``make demo``
    reached its first frame after 24.5 s, against under 1 s once compiled). The values of this call (the
    model at zero angles and rates) are not used.
    """
    model = load_model()
    mixed_selected(model, np.zeros(N_JOINTS), np.zeros(_NV), np.arange(8))
    for n in (1, _PARALLEL_MIN):  # the velocity action mode's batch kernel, serial and threaded (issue 28)
        mixed_selected_batch(model, np.zeros((n, N_JOINTS)), np.zeros((n, _NV)), np.arange(8))


__all__ = ["advance_packed", "constants", "measure_packed", "mixed_selected", "mixed_selected_batch", "warm_up"]
