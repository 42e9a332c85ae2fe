"""Search for the unpublished joint axes (issue 9): batched over candidate geometries.

The paper gives Table 1 but no joint axes and no grasp frames. Hypotheses searched:

* every joint turns about one signed axis (+-x, +-y, +-z) of its link frame (all frames parallel
  at zero angles), with CONSECUTIVE AXES PERPENDICULAR (the roll/pitch alternation of 7-DOF
  arms): 24,576 assignments per arm; Arm-beta is searched independently of Arm-alpha (so
  mirrored and non-mirrored pairs are both in the set);
* Arm-alpha's grasp is fixed (Table 1's grasp point on the target's +z face, B8 along the face
  normal: Rx(pi)); Arm-beta's grasp frame is DERIVED: the pose of B15's end in the target frame
  at the paper's printed Case-1 angles (selected + remaining), so the loop closes exactly there;
  a candidate is plausible only if that grasp lies on the target's -z face (within
  ``face_tol``) with B15 approaching along the face normal (within ``approach_deg``).

Stage 1 pairs the arms with a k-d tree (Arm-alpha's target face point and normal against
Arm-beta's end point and link direction). Stage 2 measures, batched over all paired candidates:
(a) closure at the paper's Case-1 angles (exact by construction: the grasp offset from the
nominal point is reported instead), (b) the remaining-joint closure conditioning at the paper's
configuration and the fraction of sampled trajectories of each case's family (the planner's
own parameterisation, +-range) that stay regular over the whole maneuver, (c) the distance of
the derived remaining rates and target angular velocity from the paper's printed values.
Stage 3 (d) — planning — and the ranking rule, the report and the model-file rewriting are in
``mjdetumble.studies.axis_report`` (command line: scripts/reconstruct.py).
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from mjdetumble.analytic import kinematics as K
from mjdetumble.model.cases import Case
from mjdetumble.model.params import ALPHA_JOINTS, BETA_END, BETA_JOINTS, N_JOINTS, Model
from mjdetumble.model.rotations import axis_angle_matrix, matrix_to_quat, quat_to_matrix
from mjdetumble.planning.cost import uniaxial_cost
from mjdetumble.planning.trajectory import JointTrajectories

AX6 = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
AX_NAMES = ["+x", "-x", "+y", "-y", "+z", "-z"]


def perpendicular_assignments() -> np.ndarray:
    """(24576, 7) indices into AX6: signed axes with consecutive axes perpendicular."""
    combos = np.array(list(itertools.product(range(6), repeat=7)))
    perp = np.all(combos[:, 1:] // 2 != combos[:, :-1] // 2, axis=1)
    return combos[perp]


def axes_label(idx) -> str:
    """Readable axis list, e.g. '+y -x +z ...'."""
    return " ".join(AX_NAMES[i] for i in idx)


def paper_configuration(case1: Case) -> np.ndarray:
    """(14,) the paper's printed Case-1 angles: selected + reference remaining angles, rad."""
    th = np.zeros(N_JOINTS)
    th[case1.selected] = case1.selected_angle
    th[case1.remaining] = case1.reference["remaining_angle"]
    return th


def _chain(model: Model, idx: np.ndarray, theta: np.ndarray, joints, mount):
    """End pose of one arm for many axis assignments at one configuration."""
    n = idx.shape[0]
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    pos = np.broadcast_to(mount, (n, 3))
    for k, j in enumerate(joints):
        R = R @ axis_angle_matrix(AX6[idx[:, k]], np.full(n, theta[j]))
        pos = pos + R @ model.a[j + 1] + R @ model.b[j + 1]
    return R, pos


def nominal_grasp_beta(model: Model) -> np.ndarray:
    """The pairing stage's nominal Arm-beta grasp point: Arm-alpha's mirrored to the -z face, m (target frame)."""
    return np.asarray(model.grasp_alpha) * np.array([1.0, 1.0, -1.0])


def pair_arms(model: Model, theta: np.ndarray, *, k: int = 16, max_pairs: int = 3000, weight: float = 0.7):
    """Stage 1: pair Arm-alpha and Arm-beta assignments whose sides of the cut nearly meet.

    Returns:
        ((P, 14) axis indices, (P,) embedding distance), nearest first; targets overlapping
        the base are dropped.
    """
    combos = perpendicular_assignments()
    qa = quat_to_matrix(model.grasp_alpha_quat)
    Ra, pa = _chain(model, combos, theta, ALPHA_JOINTS, model.mount_alpha)
    Rt = Ra @ qa.T
    pt = pa - Rt @ model.grasp_alpha
    g = pt + Rt @ nominal_grasp_beta(model)  # nominal grasp point on the -z face
    normal_in = Rt[:, :, 2]  # approach direction into the -z face
    Rb, pb = _chain(model, combos, theta, BETA_JOINTS, model.mount_beta)
    link_dir = -Rb[:, :, 2]  # B15 joint -> end (its b vector is along -z)
    tree = cKDTree(np.concatenate([pb, weight * link_dir], 1))
    d, j = tree.query(np.concatenate([g, weight * normal_in], 1), k=k)
    half = model.visual.get("base_half_size", 0.85) + model.visual.get("target_half_size", 0.79)
    sep = np.max(np.abs(pt) - half, axis=1)
    d = np.where((sep > 0.05)[:, None], d, np.inf)
    flat = np.argsort(d, axis=None)[:max_pairs]
    flat = flat[np.isfinite(d.flat[flat])]
    pairs = np.concatenate([combos[flat // k], combos[j.flat[flat]]], 1)
    return pairs, d.flat[flat]


@dataclasses.dataclass
class Candidates:
    """Candidate geometries and their stage-2 measures (P candidates).

    Attributes:
        axes_idx: (P, 14) indices into AX6.
        grasp_beta: (P, 3) derived grasp point in the target frame, m.
        grasp_beta_quat: (P, 4) derived B15 orientation in the target frame.
        face_offset: (P,) distance of the grasp point from the -z face plane, m.
        face_inside: (P,) bool, grasp point within the face's square.
        approach_deg: (P,) angle between B15's link and the face normal, deg.
        cond: dict case -> (P,) closure-block condition (sigma_min / sigma_max) at t0.
        regular: dict case -> (P,) fraction of sampled trajectories that stay regular.
        rate_err: dict case -> (P,) relative distance of the remaining rates from the paper's.
        target_err: dict case -> (P,) relative distance of the target angular velocity.
        remaining_rate: dict case -> (P, 6) derived remaining rates, rad/s.
        j0: dict case -> (P,) uniaxial cost if the system locked at t0 (how far the momentum
            starts from the maximum principal axis; the planner must remove it).
    """

    axes_idx: np.ndarray
    grasp_beta: np.ndarray
    grasp_beta_quat: np.ndarray
    face_offset: np.ndarray
    face_inside: np.ndarray
    approach_deg: np.ndarray
    cond: dict = dataclasses.field(default_factory=dict)
    regular: dict = dataclasses.field(default_factory=dict)
    rate_err: dict = dataclasses.field(default_factory=dict)
    target_err: dict = dataclasses.field(default_factory=dict)
    remaining_rate: dict = dataclasses.field(default_factory=dict)
    j0: dict = dataclasses.field(default_factory=dict)

    def subset(self, idx: np.ndarray) -> Candidates:
        """The candidates ``idx`` (an index array), with their measures."""
        kw = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            kw[f.name] = v[idx] if isinstance(v, np.ndarray) else {k: a[idx] for k, a in v.items()}
        return Candidates(**kw)

    def model(self, base: Model, i: int) -> Model:
        """The candidate's Model (unbatched)."""
        return base.replace(axes=AX6[self.axes_idx[i]], grasp_beta=self.grasp_beta[i], grasp_beta_quat=self.grasp_beta_quat[i])

    def batched_model(self, base: Model, index: np.ndarray | None = None, repeat: int = 1) -> Model:
        """A Model whose axes/grasp-beta fields carry a leading candidate axis (each repeated ``repeat`` times)."""
        sl = slice(None) if index is None else index

        def rep(a):
            return np.repeat(a[sl], repeat, axis=0)

        return dataclasses.replace(
            base, axes=rep(AX6[self.axes_idx]), grasp_beta=rep(self.grasp_beta), grasp_beta_quat=rep(self.grasp_beta_quat)
        )


def derive_grasps(model: Model, axes_idx: np.ndarray, theta: np.ndarray) -> Candidates:
    """Derive Arm-beta's grasp frame per candidate so the loop closes at ``theta`` exactly."""
    P = axes_idx.shape[0]
    bm = dataclasses.replace(model, axes=AX6[axes_idx])
    fr = K.forward(bm, np.broadcast_to(theta, (P, N_JOINTS)))
    Rt, pt = fr.R[:, -1], fr.p[:, -1]
    g = np.einsum("pba,pb->pa", Rt, fr.ee_beta_pos - pt)
    Rg = np.swapaxes(Rt, 1, 2) @ fr.R[:, BETA_END]
    s = model.visual.get("target_half_size", 0.79)
    link_dir = -Rg[:, :, 2]  # in the target frame
    approach = np.degrees(np.arccos(np.clip(link_dir @ np.array([0.0, 0.0, 1.0]), -1, 1)))
    return Candidates(
        axes_idx=axes_idx,
        grasp_beta=g,
        grasp_beta_quat=matrix_to_quat(Rg),
        face_offset=np.abs(g[:, 2] + s),
        face_inside=np.all(np.abs(g[:, :2]) <= s, axis=1),
        approach_deg=approach,
    )


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b)


def measure_paper_values(model: Model, cands: Candidates, case: Case, theta_paper: np.ndarray) -> None:
    """(b) conditioning at t0 and (c) distance of derived rates from the paper's, in place."""
    P = cands.axes_idx.shape[0]
    bm = cands.batched_model(model)
    th = np.array(np.broadcast_to(theta_paper, (P, N_JOINTS)))
    th[:, case.selected] = case.selected_angle
    fr = K.forward(bm, th)
    G = K.closure_jacobian(fr)
    G3 = G[..., case.remaining]
    s = np.linalg.svd(G3, compute_uv=False)
    cands.cond[case.name] = s[:, -1] / s[:, 0]
    sing = cands.cond[case.name] < 1e-12
    X = -np.linalg.solve(np.where(sing[:, None, None], np.eye(6), G3), G[..., case.selected])
    X[sing] = np.nan
    rr = X @ case.selected_rate
    cands.remaining_rate[case.name] = rr
    thd = np.zeros((P, N_JOINTS))
    thd[:, case.selected] = case.selected_rate
    thd[:, case.remaining] = rr
    w_t = case.base_angular_velocity + np.einsum("pja,pj->pa", fr.joint_axis * K.ALPHA_MASK[:, None], thd)
    R0 = quat_to_matrix(case.base_attitude)
    nu = np.concatenate(
        [np.broadcast_to(R0.T @ case.base_linear_velocity, (P, 3)), np.broadcast_to(case.base_angular_velocity, (P, 3)), thd], 1
    )
    _, L = K.system_momentum(bm, fr, np.nan_to_num(nu))
    I_l, _ = K.locked_inertia(bm, fr)
    cands.j0[case.name] = np.where(sing, np.nan, uniaxial_cost(I_l, np.linalg.solve(I_l, L[..., None])[..., 0]))
    ref = case.reference
    cands.rate_err[case.name] = _rel(rr, np.array(ref["remaining_rate"])) if "remaining_rate" in ref else np.zeros(P)
    tw = ref.get("target_angular_velocity")
    cands.target_err[case.name] = _rel(w_t, np.array(tw)) if tw is not None else np.zeros(P)


def regular_fraction(
    model: Model,
    cands: Candidates,
    case: Case,
    theta_paper: np.ndarray,
    x_samples: np.ndarray,
    *,
    dt: float = 0.25,
    chunk: int = 500,
    sigma_min: float = 1e-3,
    rate_limit: float = 10.0,
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """(b) fraction of sampled trajectories (decision vectors ``x_samples``) that stay regular, in place.

    The case's trajectory family is the planner's own (t0 angles and rates of the case); along
    each trajectory the remaining joints are continued by a velocity predictor plus Newton, and
    a trajectory counts as regular if the closure block's smallest singular value stays above
    ``sigma_min`` and the remaining joints stay slower than ``rate_limit``.
    """
    P = cands.axes_idx.shape[0]
    S = x_samples.shape[0]
    fam = JointTrajectories.from_initial(
        case.selected_angle, case.selected_rate, half_range=case.range_rad, duration=case.duration
    )
    n = int(round(case.duration / dt))
    th2, thd2, _ = fam.evaluate(x_samples, np.linspace(0, case.duration, n + 1))  # (S, M, 8)
    out = np.zeros(P)
    sel, rest = case.selected, case.remaining
    for c0 in range(0, P, chunk):
        idx = np.arange(c0, min(P, c0 + chunk))
        bm = cands.batched_model(model, idx, repeat=S)
        B = len(idx) * S
        theta = np.array(np.broadcast_to(theta_paper, (B, N_JOINTS)))
        theta[:, sel] = case.selected_angle
        alive = np.ones(B, bool)
        X = None
        for k in range(n + 1):
            new2 = np.tile(th2[:, k], (len(idx), 1))
            if X is not None:
                theta[:, rest] += np.einsum("bij,bj->bi", X, new2 - theta[:, sel])
            theta[:, sel] = new2
            for _ in range(4):
                fr = K.forward(bm, theta)
                r = K.closure_residual(fr)
                G = K.closure_jacobian(fr)
                G3 = np.where(alive[:, None, None], G[..., rest], np.eye(6))
                if np.abs(r[alive]).max(initial=0.0) < 1e-10:
                    break
                try:
                    d = np.linalg.solve(G3, r[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    d = np.zeros_like(r)
                    alive &= np.abs(np.linalg.det(G3)) > 1e-14
                theta[:, rest] -= np.where(alive[:, None], np.clip(d, -0.5, 0.5), 0.0)
            err = np.abs(r).max(-1)
            s = np.linalg.svd(G3, compute_uv=False)[:, -1]
            alive &= np.abs(np.linalg.det(G3)) > 1e-14
            X = -np.linalg.solve(np.where(alive[:, None, None], G3, np.eye(6)), G[..., sel])
            rate = np.abs(np.einsum("bij,bj->bi", X, np.tile(thd2[:, k], (len(idx), 1)))).max(-1)
            alive &= (err < 1e-7) & (s > sigma_min) & (rate < rate_limit)
            X = np.where(alive[:, None, None], X, 0.0)
        out[idx] = alive.reshape(len(idx), S).mean(1)
        if progress:
            progress(int(idx[-1]) + 1, P)
    cands.regular[case.name] = out


def all_assignments() -> np.ndarray:
    """(279936, 7) every signed-axis assignment of a 7-joint arm (indices into AX6)."""
    return np.array(list(itertools.product(range(6), repeat=7)))


def rate_fit_error(combos: np.ndarray, theta: np.ndarray, rates: np.ndarray, joints, w_base, w_target) -> np.ndarray:
    """Relative error of the angular closure of one arm against the paper's printed rates.

    For either arm, w_target - w_base = sum_k theta_dot_k k_k (axes in the base frame at the
    printed angles), independent of link lengths. Returns (P,) |lhs - rhs| / |w_target - w_base|.
    """
    n = combos.shape[0]
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    w = np.zeros((n, 3))
    for k, j in enumerate(joints):
        R = R @ axis_angle_matrix(AX6[combos[:, k]], np.full(n, theta[j]))
        w += np.einsum("nab,nb->na", R, AX6[combos[:, k]]) * rates[j]
    d = np.asarray(w_target) - np.asarray(w_base)
    return np.linalg.norm(w - d, axis=1) / np.linalg.norm(d)


def rate_fit_pairs(case1: Case, *, top: int = 60, perpendicular: bool = False) -> np.ndarray:
    """Pairs of the best rate-fitting Arm-alpha and Arm-beta assignments: (top^2, 14) indices."""
    combos = perpendicular_assignments() if perpendicular else all_assignments()
    th = paper_configuration(case1)
    rates = np.zeros(N_JOINTS)
    rates[case1.selected] = case1.selected_rate
    rates[case1.remaining] = case1.reference["remaining_rate"]
    wt = case1.reference["target_angular_velocity"]
    ea = rate_fit_error(combos, th, rates, ALPHA_JOINTS, case1.base_angular_velocity, wt)
    eb = rate_fit_error(combos, th, rates, BETA_JOINTS, case1.base_angular_velocity, wt)
    ia = combos[np.argsort(ea)[:top]]
    ib = combos[np.argsort(eb)[:top]]
    return np.concatenate([np.repeat(ia, top, 0), np.tile(ib, (top, 1))], 1)
