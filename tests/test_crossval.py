"""Analytic model vs MuJoCo in coordinate-free terms (the two trees differ: MuJoCo's target is free + 2 welds)."""

import mujoco
import numpy as np
import pytest

from mjdetumble import dynamics as D
from mjdetumble import kinematics as K
from mjdetumble.initial import state_from
from mjdetumble.plant import Plant
from mjdetumble.rotations import quat_to_matrix


def _states(model, case, state, n=20, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        th = np.array(state.theta)
        th[case.selected] += rng.uniform(-0.15, 0.15, 8)
        th, _ = K.solve_closure(model, th, case.remaining, tol=1e-13)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        yield th, q, rng.normal(0, 0.05, 3), rng.normal(0, 0.02, 3), rng.normal(0, 0.05, 8)


def _mujoco_nullspace(plant, case):
    """qvel = N_mj @ (v_b world, w_b body, selected rates) from MuJoCo's own weld Jacobians."""
    m, d = plant.mj, plant.data
    mujoco.mj_forward(m, d)
    Jw = np.asarray(d.efc_J).reshape(-1, m.nv)[: d.nefc]  # 12 weld rows (dense Jacobian option)
    indep = list(range(6)) + [6 + int(j) for j in case.selected]
    dep = [i for i in range(m.nv) if i not in indep]
    N = np.zeros((m.nv, 14))
    N[indep, np.arange(14)] = 1.0
    N[dep] = -np.linalg.solve(Jw[:, dep], Jw[:, indep])
    return N


def test_energy_momentum_and_reduced_mass_matrix_match_mujoco(model, case1, state1):
    plant = Plant()
    m, d = plant.mj, plant.data
    worst_em = worst_M = 0.0
    for th, q, vb, wb, rates in _states(model, case1, state1):
        fr = K.forward(model, th)
        N = K.closure_nullspace(fr, case1.selected)
        R0 = quat_to_matrix(q)
        nu = np.concatenate([R0.T @ vb, wb, N @ rates])
        st = state_from(model, th, nu, base_pos=np.zeros(3), base_quat=q)
        plant.set_state(st)
        Mmj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, Mmj, d.qM) if hasattr(d, "qM") else mujoco.mj_fullM(m, d, Mmj)
        T_mj = 0.5 * d.qvel @ Mmj @ d.qvel
        P_mj, L_mj = plant.momentum()
        T_an = float(K.kinetic_energy(model, fr, nu))
        scale = np.linalg.norm(st.momentum)
        worst_em = max(
            worst_em,
            abs(T_mj - T_an) / T_an,
            np.linalg.norm(np.concatenate([P_mj, L_mj]) - st.momentum) / scale,
        )
        # reduced mass matrices over (v_b world, w_b body, selected rates)
        Nmj = _mujoco_nullspace(plant, case1)
        Nan = np.zeros((20, 14))
        Nan[:3, :3] = R0.T
        Nan[3:6, 3:6] = np.eye(3)
        Nan[6:, 6:] = N
        Z = D.tree_terms(model, th, nu, fr).Z
        Mr_an, Mr_mj = Nan.T @ Z @ Nan, Nmj.T @ Mmj @ Nmj
        worst_M = max(worst_M, np.abs(Mr_an - Mr_mj).max() / np.abs(Mr_an).max())
    assert worst_em <= 1e-10
    assert worst_M <= 1e-10


@pytest.mark.parametrize("seconds", [2.0])
def test_short_torque_run_matches_mujoco(model, case1, state1, seconds):
    """Same smooth torques on the 8 Case-1 joints, analytic RK4 vs MuJoCo (soft welds): trajectories agree."""
    from mjdetumble.integrate import simulate_torques
    from mjdetumble.rotations import rotation_log

    amp = 0.3 * np.array([2, 1.5, 2, 1, 1, 0.5, 2, 1.5])
    freq = np.array([0.05, 0.07, 0.03, 0.11, 0.09, 0.13, 0.04, 0.06])

    def tau(t):
        u = np.zeros(14)
        u[case1.selected] = amp * np.sin(2 * np.pi * freq * t)
        return u

    dt = 0.01
    st = (state1.base_pos, state1.base_quat, state1.theta, state1.nu)
    tr = simulate_torques(model, st, tau, seconds, free=case1.remaining, dt=dt)
    p = Plant()
    p.set_state(state1)
    n = int(round(dt / p.timestep))
    th_err = att_err = 0.0
    for k in range(1, len(tr.t)):
        for _ in range(n):
            p.set_joint_torques(tau(p.time))
            p.step(1)
        th_err = max(th_err, np.abs(p.joint_angles() - tr.theta[k]).max())
        dR = quat_to_matrix(p.base_quat()).T @ quat_to_matrix(tr.q0[k])
        att_err = max(att_err, np.linalg.norm(rotation_log(dR)))
    assert th_err <= 5e-4 and att_err <= 5e-4
