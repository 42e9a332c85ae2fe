"""First-order rollout (closure + momentum) against the second-order mixed dynamics, and its invariants."""

import numpy as np
import pytest

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.integrate import simulate_mixed
from mjdetumble.analytic.rollout import base_rate, rollout
from mjdetumble.model.rotations import quat_multiply, quat_to_matrix, rotation_log
from mjdetumble.planning.plan_file import shipped_plan_path
from mjdetumble.planning.problem import PlanProblem, load_plan


@pytest.fixture(scope="module")
def problem(model, case1):
    return PlanProblem(model, case1)


@pytest.fixture(scope="module")
def plan_x(model, case1):
    return load_plan(shipped_plan_path("case1"), case=case1, model=model).x


def test_batched_equals_one_by_one(problem, plan_x):
    rng = np.random.default_rng(0)
    X = np.vstack([plan_x, plan_x + 0.01 * rng.normal(size=(2, 24))])
    both = problem.run(X)
    for i in range(3):
        one = problem.run(X[i])
        np.testing.assert_allclose(one.quat_f[0], both.quat_f[i], atol=1e-12)
        np.testing.assert_allclose(one.omega_f[0], both.omega_f[i], atol=1e-14)


def test_momentum_and_closure_hold_along_the_rollout(model, problem, plan_x):
    res = rollout(model, problem.state, problem.case.selected, problem.family, plan_x, dt=0.5, record=True)
    assert res.ok[0]
    fr = K.forward(model, res.theta[0])
    assert np.abs(K.closure_residual(fr)).max() < 1e-7
    nu = np.concatenate([np.zeros((len(res.t), 3)), res.omega[0], res.theta_dot[0]], 1)
    _, L = K.system_momentum(model, fr, nu)
    L_in = np.einsum("nab,nb->na", quat_to_matrix(res.quat[0]), L)
    L0 = problem.state.momentum[3:]
    assert np.abs(L_in - L0).max() / np.linalg.norm(L0) < 1e-12
    # the closure's velocity level: Theta theta_dot = 0
    assert np.abs(np.einsum("nij,nj->ni", K.closure_jacobian(fr), res.theta_dot[0])).max() < 1e-10


def test_agrees_with_second_order_mixed_dynamics_over_case1(model, case1, problem, plan_x):
    """Issue 3: base attitude and angular velocity to 1e-6 relative over the whole maneuver."""
    dt = 0.1
    fam, sel = problem.family, case1.selected

    def reference(t):
        th, thd, thdd = fam.evaluate(plan_x, np.array([t]))
        return th[0], thd[0], thdd[0]

    st = problem.state
    traj = simulate_mixed(model, (st.base_pos, st.base_quat, st.theta, st.nu), sel, reference, case1.duration, dt=dt)
    fo = rollout(model, st, sel, fam, plan_x, dt=dt, record=True)
    assert fo.ok[0]
    np.testing.assert_allclose(fo.t, traj.t, atol=1e-12)
    # attitude: angle of the relative rotation, relative to the total rotation over the maneuver
    dq = quat_multiply(traj.q0 * np.array([1, -1, -1, -1]), fo.quat[0])
    err_att = np.linalg.norm(rotation_log(quat_to_matrix(dq)), axis=1).max()
    total = np.linalg.norm(rotation_log(quat_to_matrix(quat_multiply(st.base_quat * np.array([1, -1, -1, -1]), traj.q0[-1]))))
    err_w = np.abs(traj.nu[:, 3:6] - fo.omega[0]).max() / np.abs(fo.omega[0]).max()
    assert err_att / total < 1e-6, (err_att, total)
    assert err_w < 1e-6
    assert np.abs(traj.theta - fo.theta[0]).max() < 1e-6


def test_rate_limit_marks_a_candidate_failed(model, problem, plan_x):
    res = rollout(model, problem.state, problem.case.selected, problem.family, np.vstack([plan_x, plan_x]), rate_limit=1e-3)
    assert not res.ok.any()
    assert all("faster than" in r for r in res.reason)


def test_base_rate_matches_momentum(model, problem):
    st = problem.state
    sel = problem.case.selected
    w, thd, fr = base_rate(model, st.theta, st.theta_dot[sel], sel, st.momentum[3:])  # identity attitude at t0
    np.testing.assert_allclose(w, st.base_omega, atol=1e-12)
    np.testing.assert_allclose(thd, st.theta_dot, atol=1e-12)
