"""The compiled path of ``analytic.rollout``: the same first-order rollout per candidate, in numba.

The arithmetic is ``rollout._track_closure`` and ``rollout._integrate_attitude`` written per candidate:
the velocity predictor plus the previous point's predictor error, at least one Newton correction of the
remaining joints (steps capped at 0.5 rad), the remaining joints' rates from the closure block, the
locked inertia and the joints' momentum at every half-step point, then RK4 on the base attitude. A
candidate that fails (Newton, a singular block, the rate limit) is frozen at its last point, as the
numpy path freezes its remaining joints; what a failed candidate reports beyond ``ok`` and ``reason``
is not meaningful on either path. The tests check both paths agree to roundoff on regular candidates
and fail the same candidates.

Candidates run in parallel over numba's threads from ``_PARALLEL_MIN`` on (``numba.set_num_threads``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from mjdetumble.analytic import batched_numba as BN
from mjdetumble.analytic import batched_numba_core as C
from mjdetumble.model.params import N_BODIES, N_JOINTS, load_model

_JIT = C.JIT
_PARALLEL_MIN = BN._PARALLEL_MIN

OK, NEWTON, SINGULAR, FAST = 0, 1, 2, 3  # the reason codes of ``rollout_batch``


@nb.njit(**_JIT)
def _inv3(A, out):
    """Out = A^-1 of a 3 x 3 (cofactors; the locked inertia is well conditioned)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    inv = 1.0 / det
    out[0, 0], out[1, 0], out[2, 0] = c00 * inv, c01 * inv, c02 * inv
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) * inv
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) * inv
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) * inv
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) * inv
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) * inv
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) * inv


@nb.njit(**_JIT)
def _sigma_extremes(A):
    """(smallest, largest) singular value of a square A (one-sided Jacobi on a copy's columns, to roundoff).

    LAPACK's SVD through numba allocates its workspace at every call, which cost more than the rest of a
    rollout point; Jacobi rotations of the columns of a 6 x 6 converge in a few sweeps, with the small
    singular values to full relative accuracy.
    """
    U = A.copy()
    n = U.shape[1]
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                a = b = g = 0.0
                for i in range(U.shape[0]):
                    a += U[i, p] * U[i, p]
                    b += U[i, q] * U[i, q]
                    g += U[i, p] * U[i, q]
                if abs(g) <= 1e-15 * np.sqrt(a * b) or g == 0.0:
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / np.sqrt(1.0 + t * t)
                sn = cs * t
                for i in range(U.shape[0]):
                    up, uq = U[i, p], U[i, q]
                    U[i, p], U[i, q] = cs * up - sn * uq, sn * up + cs * uq
        if not rotated:
            break
    lo, hi = np.inf, 0.0
    for c in range(n):
        acc = 0.0
        for i in range(U.shape[0]):
            acc += U[i, c] * U[i, c]
        lo, hi = min(lo, np.sqrt(acc)), max(hi, np.sqrt(acc))
    return lo, hi


@nb.njit(**_JIT)
def _omega(q, L0, Ai, b, out):
    """Base angular velocity (base frame) Ai (R(q)^T L0) - b at attitude q (normalised here)."""
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    Lb = np.empty(3)
    for i in range(3):
        Lb[i] = R[0, i] * L0[0] + R[1, i] * L0[1] + R[2, i] * L0[2]
    for i in range(3):
        out[i] = Ai[i, 0] * Lb[0] + Ai[i, 1] * Lb[1] + Ai[i, 2] * Lb[2] - b[i]


@nb.njit(**_JIT)
def _qdot(q, w, out):
    """dq/dt = q (x) (0, w) / 2."""
    out[0] = 0.5 * (-q[1] * w[0] - q[2] * w[1] - q[3] * w[2])
    out[1] = 0.5 * (q[0] * w[0] + q[2] * w[2] - q[3] * w[1])
    out[2] = 0.5 * (q[0] * w[1] - q[1] * w[2] + q[3] * w[0])
    out[3] = 0.5 * (q[0] * w[2] + q[1] * w[1] - q[2] * w[0])


@nb.njit(**_JIT)
def _rollout_one(theta0, th2, thd2, sel, rest, c, tol, max_newton, rate_limit, record, sigma_min, L0, q0, h,
                 theta_out, q_out, w_out, Il_out, stats, th_hist, thd_hist, ratio_hist, q_hist, w_hist):
    """One candidate: the closure along th2 (M, 8), then the attitude over the steps h (n,).

    stats (3,): [reason code, smallest closure-block singular value met (record only; inf otherwise),
    largest remaining-joint rate met]. The histories (M or n + 1 rows) are written only with record.
    """
    E, Kc, KK, mount, to_target, to_grasp = c[0], c[1], c[2], c[3], c[4], c[5]
    mass, inertia, parent, joint_of = c[6], c[7], c[8], c[9]
    M = th2.shape[0]
    R, p = np.empty((N_BODIES, 3, 3)), np.empty((N_BODIES, 3))
    o, k = np.empty((N_JOINTS, 3)), np.empty((N_JOINTS, 3))
    g, e, gR = np.empty(3), np.empty(3), np.empty((3, 3))
    r = np.empty(6)
    G = np.empty((6, N_JOINTS))
    G3 = np.empty((6, 6))
    piv = np.empty(6, np.int64)
    b6 = np.empty(6)
    X = np.zeros((6, 8))
    corr = np.zeros(6)
    pred = np.empty(6)
    thd = np.zeros(N_JOINTS)
    nu = np.zeros(6 + N_JOINTS)
    Ainv = np.empty((M, 3, 3))
    bvec = np.empty((M, 3))
    theta = theta0.copy()
    code, smin, rmax = OK, np.inf, 0.0
    last = M  # the first point not reached (a failed candidate keeps its last point's maps)
    ratio_at = -1  # the last point whose closure-block ratio was computed (kept at a failing point, as numpy keeps it)
    for kk in range(M):
        if kk > 0:  # velocity predictor plus the previous point's predictor error
            for i in range(6):
                acc = corr[i]
                for j in range(8):
                    acc += X[i, j] * (th2[kk, j] - th2[kk - 1, j])
                theta[rest[i]] += acc
        for j in range(8):
            theta[sel[j]] = th2[kk, j]
        for i in range(6):
            pred[i] = theta[rest[i]]
        for it in range(max_newton + 1):  # Newton on the remaining joints, at least one correction
            C.forward(theta, E, Kc, KK, mount, to_target, to_grasp, R, p, o, k, g, e, gR)
            C.residual(R, gR, g, e, r)
            C.jacobian(k, o, g, e, G)
            err, finite = 0.0, True
            for i in range(6):
                finite = finite and np.isfinite(r[i])  # (numba's max drops a NaN: checked apart)
                err = max(err, abs(r[i]))
            if it > 0 and finite and err <= tol:
                break
            if it == max_newton:
                code = NEWTON
                break
            if not finite:  # no correction from a NaN residual: the point does not converge, as on the numpy path
                continue
            for i in range(6):
                b6[i] = r[i]
                for jj in range(6):
                    G3[i, jj] = G[i, rest[jj]]
            if not C.lu_solve(G3, b6):
                code = SINGULAR
                break
            big = 0.0
            for i in range(6):
                big = max(big, abs(b6[i]))
            scale = min(1.0, 0.5 / max(big, 1e-300))
            for i in range(6):
                theta[rest[i]] -= b6[i] * scale
        if code != OK:
            last = kk
            break
        if kk > 0:
            for i in range(6):
                corr[i] = theta[rest[i]] - pred[i]
        for i in range(6):  # remaining-joint rates: X = -G_rest^-1 G_sel
            for jj in range(6):
                G3[i, jj] = G[i, rest[jj]]
        if record:
            s_min, s_max = _sigma_extremes(G3)
            smin = min(smin, s_min)
            ratio_hist[kk] = s_min / s_max
            ratio_at = kk
            if s_min < sigma_min:
                code = SINGULAR
                last = kk
                break
        if not C.lu_factor(G3, piv):
            code = SINGULAR
            last = kk
            break
        for j in range(8):
            for i in range(6):
                b6[i] = G[i, sel[j]]
            C.lu_apply(G3, piv, b6)
            for i in range(6):
                X[i, j] = -b6[i]
        rate = 0.0
        for i in range(6):
            acc = 0.0
            for j in range(8):
                acc += X[i, j] * thd2[kk, j]
            thd[rest[i]] = acc
            rate = max(rate, abs(acc)) if np.isfinite(acc) and np.isfinite(rate) else np.nan
        for j in range(8):
            thd[sel[j]] = thd2[kk, j]
        rmax = max(rmax, rate) if np.isfinite(rate) else np.nan
        if not rate <= rate_limit:
            code = FAST
            last = kk
            break
        for j in range(N_JOINTS):
            nu[6 + j] = thd[j]
        Il, L = BN.locked_inertia_momentum(nu, mass, inertia, parent, joint_of, R, p, o, k)
        _inv3(Il, Ainv[kk])
        for i in range(3):
            bvec[kk, i] = Ainv[kk, i, 0] * L[0] + Ainv[kk, i, 1] * L[1] + Ainv[kk, i, 2] * L[2]
            for jj in range(3):
                Il_out[i, jj] = Il[i, jj]
        if record:
            th_hist[kk, :] = theta
            thd_hist[kk, :] = thd
    if last < M:  # frozen at the last point reached (the first point when none was)
        src = max(last - 1, 0)
        if last == 0:
            for j in range(N_JOINTS):
                nu[6 + j] = 0.0
            C.forward(theta0, E, Kc, KK, mount, to_target, to_grasp, R, p, o, k, g, e, gR)
            Il, L = BN.locked_inertia_momentum(nu, mass, inertia, parent, joint_of, R, p, o, k)
            _inv3(Il, Ainv[0])
            bvec[0, :] = 0.0
            for i in range(3):
                for jj in range(3):
                    Il_out[i, jj] = Il[i, jj]
            if record:
                th_hist[0, :] = theta0
                thd_hist[0, :] = 0.0
                if ratio_at != 0:
                    ratio_hist[0] = 0.0
        for kk in range(last, M):
            Ainv[kk] = Ainv[src] if last > 0 else Ainv[0]
            bvec[kk] = bvec[src] if last > 0 else bvec[0]
            if record and kk > 0:
                th_hist[kk] = th_hist[kk - 1]
                thd_hist[kk] = thd_hist[kk - 1]
                if kk != ratio_at:
                    ratio_hist[kk] = ratio_hist[kk - 1]
    theta_out[:] = theta
    stats[0], stats[1], stats[2] = code, smin, rmax
    q = q0.copy()
    y = np.empty(4)
    k1, k2, k3, k4 = np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    w = np.empty(3)
    if record:
        q_hist[0] = q
        _omega(q, L0, Ainv[0], bvec[0], w)
        w_hist[0] = w
    for i in range(h.size):
        kk = 2 * i
        hi = h[i]
        _omega(q, L0, Ainv[kk], bvec[kk], w)
        _qdot(q, w, k1)
        for m in range(4):
            y[m] = q[m] + hi / 2 * k1[m]
        _omega(y, L0, Ainv[kk + 1], bvec[kk + 1], w)
        _qdot(y, w, k2)
        for m in range(4):
            y[m] = q[m] + hi / 2 * k2[m]
        _omega(y, L0, Ainv[kk + 1], bvec[kk + 1], w)
        _qdot(y, w, k3)
        for m in range(4):
            y[m] = q[m] + hi * k3[m]
        _omega(y, L0, Ainv[kk + 2], bvec[kk + 2], w)
        _qdot(y, w, k4)
        n = 0.0
        for m in range(4):
            q[m] = q[m] + hi / 6 * (k1[m] + 2 * k2[m] + 2 * k3[m] + k4[m])
            n += q[m] * q[m]
        n = np.sqrt(n)
        for m in range(4):
            q[m] /= n
        if record:
            q_hist[i + 1] = q
            _omega(q, L0, Ainv[kk + 2], bvec[kk + 2], w)
            w_hist[i + 1] = w
    q_out[:] = q
    _omega(q, L0, Ainv[M - 1], bvec[M - 1], w_out)


@nb.njit(parallel=True, cache=True)
def _rollout_all(theta0, th2, thd2, sel, rest, c, tol, max_newton, rate_limit, record, sigma_min, L0, q0, h,
                 theta_out, q_out, w_out, Il_out, stats, th_hist, thd_hist, ratio_hist, q_hist, w_hist):
    for b in nb.prange(th2.shape[0]):
        _rollout_one(theta0, th2[b], thd2[b], sel, rest, c, tol, max_newton, rate_limit, record, sigma_min, L0, q0, h,
                     theta_out[b], q_out[b], w_out[b], Il_out[b], stats[b], th_hist[b], thd_hist[b], ratio_hist[b], q_hist[b],
                     w_hist[b])


@nb.njit(**_JIT)
def _rollout_serial(theta0, th2, thd2, sel, rest, c, tol, max_newton, rate_limit, record, sigma_min, L0, q0, h,
                    theta_out, q_out, w_out, Il_out, stats, th_hist, thd_hist, ratio_hist, q_hist, w_hist):
    for b in range(th2.shape[0]):
        _rollout_one(theta0, th2[b], thd2[b], sel, rest, c, tol, max_newton, rate_limit, record, sigma_min, L0, q0, h,
                     theta_out[b], q_out[b], w_out[b], Il_out[b], stats[b], th_hist[b], thd_hist[b], ratio_hist[b], q_hist[b],
                     w_hist[b])


def rollout_batch(model, theta0, base_quat, L0, selected, th2, thd2, h, *, record, tol, max_newton, rate_limit, sigma_min):
    """The compiled rollout of B candidates (``rollout.rollout`` calls it; its arguments, unpacked).

    Args:
        model: the physical model.
        theta0: (14,) initial joint angles (closure-consistent), rad.
        base_quat: (4,) initial base attitude.
        L0: (3,) angular momentum about the system CM, inertial, N m s.
        selected: (8,) selected joint indices.
        th2: (B, M, 8) selected angles at the M = 2n + 1 half-step points, rad.
        thd2: (B, M, 8) their rates, rad/s.
        h: (n,) step lengths, s.
        record: keep the histories (and check the closure block's smallest singular value).
        tol: closure tolerance of a point (as ``rollout.rollout``'s).
        max_newton: Newton corrections per point at most.
        rate_limit: remaining-joint rate beyond which a candidate fails, rad/s.
        sigma_min: with record, the closure block's smallest singular value below which a candidate fails.

    Returns:
        dict of arrays: theta (B, 14), quat (B, 4), omega (B, 3), inertia (B, 3, 3), code (B,) int,
        sigma_min (B,), max_rate (B,); with record also theta_hist, theta_dot_hist (B, M, 14), ratio_hist (B, M)
        (the closure block's sigma_min / sigma_max),
        quat_hist (B, n + 1, 4), omega_hist (B, n + 1, 3).
    """
    sel = np.asarray(selected, np.int64)
    rest = np.setdiff1d(np.arange(N_JOINTS), sel).astype(np.int64)
    th2, thd2 = np.ascontiguousarray(th2, float), np.ascontiguousarray(thd2, float)
    nb_, M = th2.shape[:2]
    h = np.ascontiguousarray(h, float)
    n = h.size
    hist = (nb_, M) if record else (nb_, 1)
    shist = (nb_, n + 1) if record else (nb_, 1)
    out = dict(theta=np.empty((nb_, N_JOINTS)), quat=np.empty((nb_, 4)), omega=np.empty((nb_, 3)),
               inertia=np.empty((nb_, 3, 3)), stats=np.empty((nb_, 3)),
               theta_hist=np.empty(hist + (N_JOINTS,)), theta_dot_hist=np.empty(hist + (N_JOINTS,)), ratio_hist=np.empty(hist),
               quat_hist=np.empty(shist + (4,)), omega_hist=np.empty(shist + (3,)))
    if nb_:
        kernel = _rollout_all if nb_ >= _PARALLEL_MIN else _rollout_serial
        kernel(np.ascontiguousarray(theta0, float), th2, thd2, sel, rest, BN._constants_of(model)[:10], float(tol),
               int(max_newton), float(rate_limit), bool(record), float(sigma_min), np.ascontiguousarray(L0, float),
               np.ascontiguousarray(base_quat, float), h, out["theta"], out["quat"], out["omega"], out["inertia"],
               out["stats"], out["theta_hist"], out["theta_dot_hist"], out["ratio_hist"], out["quat_hist"], out["omega_hist"])
    stats = out.pop("stats")
    out["code"], out["sigma_min"], out["max_rate"] = stats[:, 0].astype(np.int64), stats[:, 1], stats[:, 2]
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel: the tracker's and env's (``batched_numba.warm_up``) and the rollout.

    ``make setup`` runs it once: the rollout's parallel kernel takes about 10 s to compile at its first call in a
    fresh checkout. The values of these calls are not used.
    """
    BN.warm_up()
    model = load_model()
    z = np.zeros(N_JOINTS)
    for n in (1, _PARALLEL_MIN):
        th2 = np.zeros((n, 3, 8))
        rollout_batch(model, z, np.array([1.0, 0, 0, 0]), np.zeros(3), np.arange(8), th2, th2, np.ones(1), record=True,
                      tol=1e-7, max_newton=1, rate_limit=10.0, sigma_min=1e-6)


__all__ = ["FAST", "NEWTON", "OK", "SINGULAR", "rollout_batch", "warm_up"]
