"""Per-system building blocks of the numba kernel (``analytic.batched_numba``): frames, closure, small solves."""

from __future__ import annotations

import numba as nb
import numpy as np

from mjdetumble.model.params import ALPHA_END, BETA_END, N_JOINTS, TARGET

JIT = dict(cache=True, nogil=True, error_model="numpy")  # numpy's error model: a zero division gives inf, no exception


@nb.njit(**JIT)
def cross(a, b, out):
    """Set out (3,) = a x b."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@nb.njit(**JIT)
def matmul(A, B, out):
    """Set out = A @ B for small matrices (explicit loops: numba's BLAS call costs more at 3 x 3 and 4 x 4)."""
    for r in range(A.shape[0]):
        for c in range(B.shape[1]):
            acc = 0.0
            for m in range(A.shape[1]):
                acc += A[r, m] * B[m, c]
            out[r, c] = acc


@nb.njit(**JIT)
def forward(th, E, Kc, KK, mount, to_target, to_grasp, R, p, o, k, g, e, gR):
    """Frames of one system (as kinematics.forward): R (16,3,3), p (16,3), o, k (14,3), g, e (3,), gR (3,3)."""
    T = np.empty((4, 6))
    L = np.empty((4, 6))
    Tk = np.empty((4, 4))
    Ta = np.empty((4, 4))
    for i in range(3):
        for j in range(3):
            R[0, i, j] = 1.0 if i == j else 0.0
        p[0, i] = 0.0
    for arm in range(2):
        for r in range(4):
            for c in range(4):
                Tk[r, c] = mount[arm, r, c]
        for kk in range(7):
            j = 7 * arm + kk
            body = j + 1
            s, c1 = np.sin(th[j]), 1.0 - np.cos(th[j])
            for r in range(4):
                for c in range(6):
                    L[r, c] = E[j, r, c] + s * Kc[j, r, c] + c1 * KK[j, r, c]
            for i in range(3):
                o[j, i] = Tk[i, 3]
            for r in range(4):
                for c in range(6):
                    acc = 0.0
                    for m in range(4):
                        acc += Tk[r, m] * L[m, c]
                    T[r, c] = acc
            for r in range(4):
                for c in range(4):
                    Tk[r, c] = T[r, c]
            for i in range(3):
                for jj in range(3):
                    R[body, i, jj] = T[i, jj]
                p[body, i] = T[i, 4]
                k[j, i] = T[i, 5]
            if body == ALPHA_END:
                Ta[:, :] = Tk
            if body == BETA_END:
                for i in range(3):
                    e[i] = T[i, 3]
    Tt = np.empty((4, 4))
    Tg = np.empty((4, 4))
    matmul(Ta, to_target, Tt)
    matmul(Tt, to_grasp, Tg)
    for i in range(3):
        for jj in range(3):
            R[TARGET, i, jj] = Tt[i, jj]
            gR[i, jj] = Tg[i, jj]
        p[TARGET, i] = Tt[i, 3]
        g[i] = Tg[i, 3]


@nb.njit(**JIT)
def residual(R, gR, g, e, out):
    """Closure residual (6,) as kinematics.closure_residual (small-angle log of gR R_B15^T)."""
    M = np.empty((3, 3))
    matmul(gR, R[BETA_END].T, M)
    for i in range(3):
        out[i] = g[i] - e[i]
    c = 0.5 * (M[0, 0] + M[1, 1] + M[2, 2] - 1.0)
    v0, v1, v2 = 0.5 * (M[2, 1] - M[1, 2]), 0.5 * (M[0, 2] - M[2, 0]), 0.5 * (M[1, 0] - M[0, 1])
    s = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    scale = np.arctan2(s, c) / s if s > 1e-12 else 1.0
    out[3], out[4], out[5] = scale * v0, scale * v1, scale * v2


@nb.njit(**JIT)
def jacobian(k, o, g, e, G):
    """Joint block (6, 14) of the cut-weld Jacobian, as kinematics.closure_jacobian."""
    d = np.empty(3)
    x = np.empty(3)
    for j in range(N_JOINTS):
        sign = 1.0 if j < 7 else -1.0
        for i in range(3):
            d[i] = (g[i] if j < 7 else e[i]) - o[j, i]
        cross(k[j], d, x)
        for i in range(3):
            G[i, j] = sign * x[i]
            G[3 + i, j] = sign * k[j, i]


@nb.njit(**JIT)
def lu_factor(A, piv):
    """LU of A in place with partial pivoting (rows swapped in piv); False for a singular matrix."""
    n = A.shape[0]
    for c in range(n):
        pr, best = c, abs(A[c, c])
        for r in range(c + 1, n):
            if abs(A[r, c]) > best:
                pr, best = r, abs(A[r, c])
        if best == 0.0 or not np.isfinite(best):
            return False
        piv[c] = pr
        if pr != c:
            for j in range(n):
                A[c, j], A[pr, j] = A[pr, j], A[c, j]
        inv = 1.0 / A[c, c]
        for r in range(c + 1, n):
            A[r, c] *= inv
            f = A[r, c]
            if f != 0.0:
                for j in range(c + 1, n):
                    A[r, j] -= f * A[c, j]
    return True


@nb.njit(**JIT)
def lu_apply(A, piv, b):
    """Solve A x = b with the factor of ``lu_factor`` (x in b, in place)."""
    n = A.shape[0]
    for c in range(n):
        if piv[c] != c:
            b[c], b[piv[c]] = b[piv[c]], b[c]
    for r in range(n):
        acc = b[r]
        for j in range(r):
            acc -= A[r, j] * b[j]
        b[r] = acc
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for j in range(r + 1, n):
            acc -= A[r, j] * b[j]
        b[r] = acc / A[r, r]


@nb.njit(**JIT)
def lu_solve(A, b):
    """Solve A x = b in place (partial pivoting; A overwritten by its factor); x in b. Returns False for a singular matrix."""
    piv = np.empty(A.shape[0], np.int64)
    if not lu_factor(A, piv):
        return False
    lu_apply(A, piv, b)
    return True


@nb.njit(**JIT)
def kkt_solve(Z, r, G, zeta, out):
    """nu_dot (20,) of Z nu_dot = r + Theta^T mu, Theta nu_dot = zeta, Theta = [0 | G]: Cholesky of Z, 6 x 6 Schur.

    Z is overwritten by its Cholesky factor. out is NaN when Z is not positive definite or the Schur block singular.
    """
    n = Z.shape[0]
    for j in range(n):  # Z = L L^T, L in the lower triangle
        d = Z[j, j]
        for m in range(j):
            d -= Z[j, m] * Z[j, m]
        if not d > 0.0:
            out[:] = np.nan
            return
        d = np.sqrt(d)
        Z[j, j] = d
        for i in range(j + 1, n):
            acc = Z[i, j]
            for m in range(j):
                acc -= Z[i, m] * Z[j, m]
            Z[i, j] = acc / d
    X = np.zeros((7, n))  # rows: Z^-1 Theta^T (6 columns), then Z^-1 r
    for c in range(6):
        for j in range(N_JOINTS):
            X[c, 6 + j] = G[c, j]
    X[6, :] = r
    for c in range(7):
        x = X[c]
        for i in range(n):
            acc = x[i]
            for m in range(i):
                acc -= Z[i, m] * x[m]
            x[i] = acc / Z[i, i]
        for i in range(n - 1, -1, -1):
            acc = x[i]
            for m in range(i + 1, n):
                acc -= Z[m, i] * x[m]
            x[i] = acc / Z[i, i]
    S = np.empty((6, 6))
    mu = np.empty(6)
    for a in range(6):
        acc = zeta[a]
        for j in range(N_JOINTS):
            acc -= G[a, j] * X[6, 6 + j]
        mu[a] = acc
        for b in range(6):
            acc = 0.0
            for j in range(N_JOINTS):
                acc += G[a, j] * X[b, 6 + j]
            S[a, b] = acc
    if not lu_solve(S, mu):
        out[:] = np.nan
        return
    for i in range(n):
        acc = X[6, i]
        for a in range(6):
            acc += X[a, i] * mu[a]
        out[i] = acc


@nb.njit(**JIT)
def top_eigvec3(S, out):
    """Set out (3,) to the unit eigenvector of the largest eigenvalue of a symmetric 3 x 3 S (cyclic Jacobi; sign arbitrary).

    numba's ``np.linalg.eigh`` calls LAPACK with its workspace per matrix, which costs more than the whole rest of
    the measurement here; Jacobi converges to roundoff in a few sweeps.
    """
    A = S.copy()
    V = np.eye(3)
    for _ in range(30):
        off = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
        if off <= 1e-32 * (A[0, 0] ** 2 + A[1, 1] ** 2 + A[2, 2] ** 2):
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = A[p, q]
            if apq == 0.0:
                continue
            th = (A[q, q] - A[p, p]) / (2.0 * apq)
            t = (1.0 if th >= 0.0 else -1.0) / (abs(th) + np.sqrt(th * th + 1.0))
            cs = 1.0 / np.sqrt(t * t + 1.0)
            sn = t * cs
            for k in range(3):  # A <- A J
                akp, akq = A[k, p], A[k, q]
                A[k, p], A[k, q] = cs * akp - sn * akq, sn * akp + cs * akq
            for k in range(3):  # A <- J^T A
                apk, aqk = A[p, k], A[q, k]
                A[p, k], A[q, k] = cs * apk - sn * aqk, sn * apk + cs * aqk
            for k in range(3):
                vkp, vkq = V[k, p], V[k, q]
                V[k, p], V[k, q] = cs * vkp - sn * vkq, sn * vkp + cs * vkq
    best = 0
    for i in range(1, 3):
        if A[i, i] > A[best, best]:
            best = i
    for i in range(3):
        out[i] = V[i, best]


__all__ = ["JIT", "top_eigvec3", "cross", "forward", "jacobian", "kkt_solve", "lu_apply", "lu_factor", "lu_solve", "matmul",
           "residual"]
