"""First-order rollout for planning: closure fixes the remaining joints, momentum the base rate.

With the 8 selected joints prescribed, theta_2(t), the other six follow from the position
closure Phi(theta) = 0 and the base's angular velocity from conservation of angular momentum
about the system CM (zero gravity, no external force):

    L0 = R0(q) (I_locked(theta) w_b + C(theta) theta_dot)   =>   w_b = I_locked^-1 (R0^T L0 - C theta_dot)

so only the base attitude q needs integrating (RK4 on dq/dt = q (x) w_b / 2); no second-order
dynamics. Everything is batched over candidate trajectories (leading axis B).

The closure is tracked along the time grid (all RK4 stage times, i.e. every half step) by a
velocity predictor and Newton corrections, batched over candidates. A candidate whose
remaining-joint closure block becomes singular, whose Newton iteration fails or whose
remaining joints move faster than ``rate_limit`` is marked failed (``ok`` False) with a reason
and frozen; the others continue.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import InitialState
from mjdetumble.model.params import N_JOINTS, Model
from mjdetumble.model.rotations import quat_derivative, quat_to_matrix


class TrajectoryFamily(Protocol):
    """What the rollout needs of a trajectory family (``mjdetumble.planning.trajectory.JointTrajectories``)."""

    def evaluate(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(angles, rates, accelerations), each (B, n_t, 8), of decision vectors x (B, n) at times t (n_t,)."""
        ...


_SIGMA_MIN = 1e-6  # smallest acceptable singular value of the remaining-joint closure block (m or rad per rad)
_RATE_LIMIT = 10.0  # rad/s, remaining-joint rate beyond which a candidate counts as singular


@dataclasses.dataclass
class RolloutResult:
    """Batched result of first-order rollouts (B candidates).

    Attributes:
        t: (n + 1,) step times, s.
        ok: (B,) bool, candidate stayed regular (closure solvable) over the whole maneuver.
        reason: (B,) str, why a candidate failed ("" when ok).
        quat_f: (B, 4) base attitude at tf (w, x, y, z).
        omega_f: (B, 3) base angular velocity at tf, base frame, rad/s (= every body's).
        theta_f: (B, 14) joint angles at tf, rad.
        inertia_f: (B, 3, 3) locked-system inertia about its CM at tf, base frame, kg m^2.
        sigma_min: (B,) smallest singular value of the remaining-joint closure block met (only with
            ``record``; inf otherwise). Without ``record`` singularities are caught by the rate limit.
        max_rate_rest: (B,) largest remaining-joint rate met, rad/s.
        quat: (B, n + 1, 4) base attitude at the step times (only with ``record``).
        omega: (B, n + 1, 3) base angular velocity, base frame, rad/s (only with ``record``).
        theta: (B, n + 1, 14) joint angles at the step times (only with ``record``).
        theta_dot: (B, n + 1, 14) joint rates (only with ``record``).
        sigma_ratio: (B, n + 1) sigma_min / sigma_max of the remaining-joint closure block (only with ``record``;
            a failed candidate's after its failure are not meaningful).
    """

    t: np.ndarray
    ok: np.ndarray
    reason: np.ndarray
    quat_f: np.ndarray
    omega_f: np.ndarray
    theta_f: np.ndarray
    inertia_f: np.ndarray
    sigma_min: np.ndarray
    max_rate_rest: np.ndarray
    quat: np.ndarray | None = None
    omega: np.ndarray | None = None
    theta: np.ndarray | None = None
    theta_dot: np.ndarray | None = None
    sigma_ratio: np.ndarray | None = None


def base_rate(
    model: Model, theta: np.ndarray, theta_dot_sel: np.ndarray, selected: np.ndarray, L_base: np.ndarray
) -> tuple[np.ndarray, np.ndarray, K.Frames]:
    """The first-order rates at a closure-consistent configuration (batched).

    Args:
        model: the physical model.
        theta: (..., 14) joint angles satisfying the closure, rad.
        theta_dot_sel: (..., 8) selected joint rates, rad/s.
        selected: (8,) selected joint indices.
        L_base: (..., 3) angular momentum about the system CM in base-frame components, N m s.

    Returns:
        ((..., 3) base angular velocity, base frame, rad/s; (..., 14) all joint rates, rad/s;
        the frames at theta).
    """
    fr = K.forward(model, theta)
    N = K.closure_nullspace(fr, selected)
    thd = np.einsum("...ij,...j->...i", N, theta_dot_sel)
    I_l, C = K.momentum_maps(model, fr)
    w = np.linalg.solve(I_l, (L_base - np.einsum("...aj,...j->...a", C, thd))[..., None])[..., 0]
    return w, thd, fr


FINE_STEPS = 10  # steps at least over a family's fine window (a brake: the torque transient of its first seconds)


def step_times(duration: float, dt: float, fine_window: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rollout's grid: ((n + 1,) step times, (2n + 1,) half-step times, (n,) step lengths), s.

    Without a fine window: round(T / dt) equal steps (at least one). With one (0 < w < T): w is covered by
    equal steps of at most min(dt, w / FINE_STEPS), and the rest of the maneuver by about ``dt``.
    """
    if not fine_window > 0:
        n = max(1, int(round(duration / dt)))
        h = duration / n
        return np.arange(n + 1) * h, np.arange(2 * n + 1) * (h / 2), np.full(n, h)
    n1 = max(FINE_STEPS, int(math.ceil(fine_window / dt - 1e-9)))
    n2 = max(1, int(round((duration - fine_window) / dt)))
    h = np.concatenate([np.full(n1, fine_window / n1), np.full(n2, (duration - fine_window) / n2)])
    t = np.concatenate([np.arange(n1) * h[0], fine_window + np.arange(n2 + 1) * h[-1]])
    t_half = np.empty(2 * h.size + 1)
    t_half[0::2], t_half[1::2] = t, t[:-1] + h / 2
    return t, t_half, h


def rollout(
    model: Model,
    state: InitialState,
    selected: np.ndarray,
    family: TrajectoryFamily,
    x: np.ndarray,
    *,
    dt: float = 0.25,
    record: bool = False,
    tol: float = 1e-7,
    max_newton: int = 6,
    rate_limit: float = _RATE_LIMIT,
    compiled: bool | None = None,
) -> RolloutResult:
    """Roll out candidate trajectories with the first-order (closure + momentum) model.

    Args:
        model: the physical model.
        state: the case's closure-consistent initial state (its selected angles and rates must
            be the family's t0 values).
        selected: (8,) selected joint indices, in the family's order.
        family: the trajectory family of the case.
        x: (B, 24) or (24,) decision vectors (see ``trajectory``).
        dt: RK4 step of the attitude integration, s (the closure is solved at every half step).
        record: keep the time histories.
        tol: closure tolerance (max |Phi|, m and rad) for accepting a time point. At least one
            Newton correction follows the predictor at every point, which typically leaves 1e-8 or
            less; the fixed correction count keeps the result smooth in x (for finite differences).
        max_newton: Newton corrections per time point at most.
        rate_limit: remaining-joint rate beyond which a candidate fails, rad/s.
        compiled: run the numba kernel (``analytic.rollout_numba``, the same arithmetic per candidate) or
            the numpy path below; None: the kernel when the batched backend is numba
            (``MJDETUMBLE_BATCHED=numpy`` selects numpy for both).

    Returns:
        RolloutResult (batch axis B; for a 1-D x, B = 1).
    """
    selected = np.asarray(selected)
    x = np.atleast_2d(np.asarray(x, float))
    t, t_half, h = step_times(family.duration, dt, getattr(family, "fine_window", 0.0))
    th2, thd2, _ = family.evaluate(x, t_half)  # (B, M, 8)
    if compiled is None:
        from mjdetumble.analytic import batched

        compiled = batched.backend() == "numba"
    if compiled:
        return _compiled(model, state, selected, th2, thd2, t, h, record=record, tol=tol, max_newton=max_newton,
                         rate_limit=rate_limit)
    tr = _track_closure(model, state, selected, th2, thd2, record=record, tol=tol, max_newton=max_newton, rate_limit=rate_limit)
    q, q_hist, w_hist, w_f = _integrate_attitude(state, tr, h, record=record)
    res = RolloutResult(
        t=t,
        ok=tr.ok,
        reason=tr.reason.astype(str),
        quat_f=q,
        omega_f=w_f,
        theta_f=tr.theta.copy(),
        inertia_f=np.linalg.inv(tr.Ainv[-1]),
        sigma_min=tr.sig_min,
        max_rate_rest=tr.max_rate,
    )
    if record:
        res.quat = np.stack(q_hist, 1)
        res.omega = np.stack(w_hist, 1)
        res.theta = np.swapaxes(tr.th_hist[::2], 0, 1)
        res.theta_dot = np.swapaxes(tr.thd_hist[::2], 0, 1)
        res.sigma_ratio = np.swapaxes(tr.ratio_hist[::2], 0, 1)
    return res


_REASONS = ("", "closure Newton did not converge", "closure block singular",
            "remaining joints faster than {rate_limit:g} rad/s (near-singular closure)")  # rollout_numba's codes


def _compiled(model, state, selected, th2, thd2, t, h, *, record, tol, max_newton, rate_limit) -> RolloutResult:
    """``rollout`` by the numba kernel (``analytic.rollout_numba``)."""
    from mjdetumble.analytic.rollout_numba import rollout_batch

    out = rollout_batch(model, state.theta, state.base_quat, state.momentum[3:], selected, th2, thd2, h, record=record,
                        tol=tol, max_newton=max_newton, rate_limit=rate_limit, sigma_min=_SIGMA_MIN)
    reason = np.array([_REASONS[c].format(rate_limit=rate_limit) for c in out["code"].tolist()])
    res = RolloutResult(t=t, ok=out["code"] == 0, reason=reason, quat_f=out["quat"], omega_f=out["omega"],
                        theta_f=out["theta"], inertia_f=out["inertia"],
                        sigma_min=out["sigma_min"] if record else np.full(th2.shape[0], np.inf), max_rate_rest=out["max_rate"])
    if record:
        res.quat, res.omega = out["quat_hist"], out["omega_hist"]
        res.theta, res.theta_dot = out["theta_hist"][:, ::2], out["theta_dot_hist"][:, ::2]
        res.sigma_ratio = out["ratio_hist"][:, ::2]
    return res


@dataclasses.dataclass
class _Track:
    """The closure tracked along the half-step grid (B candidates, M points), and what the attitude needs of it."""

    theta: np.ndarray  # (B, 14) current joint angles, rad
    ok: np.ndarray  # (B,) still regular
    reason: np.ndarray  # (B,) object, why a candidate failed
    sig_min: np.ndarray  # (B,) smallest closure-block singular value met (with record)
    max_rate: np.ndarray  # (B,) largest remaining-joint rate met, rad/s
    Ainv: np.ndarray  # (M, B, 3, 3) I_locked^-1 at each point
    bvec: np.ndarray  # (M, B, 3) I_locked^-1 C theta_dot at each point, rad/s
    th_hist: np.ndarray | None = None  # (M, B, 14) with record
    thd_hist: np.ndarray | None = None  # (M, B, 14) with record
    ratio_hist: np.ndarray | None = None  # (M, B) closure-block sigma_min / sigma_max, with record
    k: int = 0  # the point being tracked

    def fail(self, mask: np.ndarray, why: str) -> None:
        """Mark the still-regular candidates of ``mask`` failed, with a reason."""
        new = mask & self.ok
        self.reason[new] = why
        self.ok = self.ok & ~mask


def _track_closure(model, state, selected, th2, thd2, *, record, tol, max_newton, rate_limit) -> _Track:
    """Follow the closure over every half-step point (predictor + Newton), with the momentum maps at each."""
    rest = np.setdiff1d(np.arange(N_JOINTS), selected)
    nb, M = th2.shape[0], th2.shape[1]
    tr = _Track(
        theta=np.tile(state.theta, (nb, 1)),
        ok=np.ones(nb, bool),
        reason=np.array([""] * nb, dtype=object),
        sig_min=np.full(nb, np.inf),
        max_rate=np.zeros(nb),
        Ainv=np.empty((M, nb, 3, 3)),
        bvec=np.empty((M, nb, 3)),
        th_hist=np.empty((M, nb, N_JOINTS)) if record else None,
        thd_hist=np.empty((M, nb, N_JOINTS)) if record else None,
        ratio_hist=np.zeros((M, nb)) if record else None,
    )
    theta = tr.theta
    X = None
    corr = 0.0
    for k in range(M):
        tr.k = k
        prev2 = theta[:, selected].copy()
        theta[:, selected] = th2[:, k]
        if X is not None:
            # velocity predictor plus the previous step's predictor error (smooth in time)
            step = np.einsum("bij,bj->bi", X, th2[:, k] - prev2) + corr
            theta[:, rest] += np.where(tr.ok[:, None], step, 0.0)
        pred = theta[:, rest].copy()
        fr, G = _newton(model, theta, rest, tr, tol=tol, max_newton=max_newton)
        corr = np.where(tr.ok[:, None], theta[:, rest] - pred, 0.0) if X is not None else 0.0
        X, thd = _joint_rates(G, selected, rest, thd2[:, k], tr, record=record, rate_limit=rate_limit)
        I_l, C = K.momentum_maps(model, fr)
        Ai = np.linalg.inv(I_l)
        tr.Ainv[k] = Ai
        tr.bvec[k] = np.einsum("bij,bj->bi", Ai, np.einsum("baj,bj->ba", C, thd))
        if record:
            tr.th_hist[k] = theta
            tr.thd_hist[k] = thd
    return tr


def _newton(model, theta, rest, tr: _Track, *, tol, max_newton) -> tuple[K.Frames, np.ndarray]:
    """Newton corrections of the remaining joints (in place, at least one); the frames and closure Jacobian at the end."""
    eye6 = np.eye(6)
    for it in range(max_newton + 1):
        fr = K.forward(model, theta)
        r = K.closure_residual(fr)
        err = np.abs(r).max(-1)
        G = K.closure_jacobian(fr)
        todo = tr.ok & ~(err <= tol) if it > 0 else tr.ok.copy()
        if not todo.any():
            break
        if it == max_newton:
            tr.fail(todo, "closure Newton did not converge")
            break
        G3 = np.where(todo[:, None, None], G[..., rest], eye6)
        try:
            dth = np.linalg.solve(G3, np.where(todo[:, None], r, 0.0)[..., None])[..., 0]
        except np.linalg.LinAlgError:
            tr.fail(todo & (np.abs(np.linalg.det(G3)) < 1e-300), "closure block singular")
            continue
        big = np.abs(dth).max(-1, keepdims=True)
        dth = dth * np.minimum(1.0, 0.5 / np.maximum(big, 1e-300))
        theta[:, rest] -= dth
    return fr, G


def _joint_rates(G, selected, rest, thd_sel, tr: _Track, *, record, rate_limit) -> tuple[np.ndarray, np.ndarray]:
    """((B, 6, 8) d theta_rest / d theta_sel, (B, 14) all joint rates) at a point; fails singular or too fast candidates."""
    eye6 = np.eye(6)
    G3 = np.where(tr.ok[:, None, None], G[..., rest], eye6)
    if record:
        s = np.linalg.svd(G3, compute_uv=False)
        tr.sig_min = np.where(tr.ok, np.minimum(tr.sig_min, s[:, -1]), tr.sig_min)
        tr.ratio_hist[tr.k] = np.where(tr.ok, s[:, -1] / s[:, 0], tr.ratio_hist[tr.k - 1] if tr.k else 0.0)
        tr.fail(s[:, -1] < _SIGMA_MIN, "closure block singular")
        G3 = np.where(tr.ok[:, None, None], G3, eye6)
    try:
        X = -np.linalg.solve(G3, G[..., selected])  # (B, 6, 8)
    except np.linalg.LinAlgError:
        bad = np.abs(np.linalg.det(G3)) < 1e-300
        tr.fail(bad, "closure block singular")
        G3 = np.where(bad[:, None, None], eye6, G3)
        X = -np.linalg.solve(G3, G[..., selected])
    thd_rest = np.einsum("bij,bj->bi", X, thd_sel)
    rate = np.abs(thd_rest).max(-1)
    tr.max_rate = np.where(tr.ok, np.maximum(tr.max_rate, rate), tr.max_rate)
    tr.fail(~(rate <= rate_limit), f"remaining joints faster than {rate_limit:g} rad/s (near-singular closure)")
    X = np.where(tr.ok[:, None, None], X, 0.0)
    thd = np.zeros((G.shape[0], N_JOINTS))
    thd[:, selected] = thd_sel
    thd[:, rest] = thd_rest
    return X, thd


def _integrate_attitude(state, tr: _Track, steps: np.ndarray, *, record: bool):
    """RK4 on the base attitude over the steps (s): (final quat (B, 4), quat and omega histories or None, final omega)."""
    L0 = state.momentum[3:]  # inertial, constant

    def omega(q, k):
        Lb = np.einsum("bji,j->bi", quat_to_matrix(q), L0)  # R0^T L0
        return np.einsum("bij,bj->bi", tr.Ainv[k], Lb) - tr.bvec[k]

    q = np.tile(state.base_quat, (tr.ok.shape[0], 1))
    q_hist = [q] if record else None
    w_hist = [omega(q, 0)] if record else None
    for i, h in enumerate(steps.tolist()):
        k = 2 * i
        k1 = quat_derivative(q, omega(q, k))
        y = q + h / 2 * k1
        k2 = quat_derivative(y, omega(y, k + 1))
        y = q + h / 2 * k2
        k3 = quat_derivative(y, omega(y, k + 1))
        y = q + h * k3
        k4 = quat_derivative(y, omega(y, k + 2))
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        if record:
            q_hist.append(q)
            w_hist.append(omega(q, k + 2))
    return q, q_hist, w_hist, omega(q, tr.Ainv.shape[0] - 1)
