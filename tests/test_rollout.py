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


@pytest.mark.parametrize("compiled", [False, True])
def test_rate_limit_marks_a_candidate_failed(model, problem, plan_x, compiled):
    res = rollout(model, problem.state, problem.case.selected, problem.family, np.vstack([plan_x, plan_x]), rate_limit=1e-3,
                  compiled=compiled)
    assert not res.ok.any()
    assert all("faster than" in r for r in res.reason)


@pytest.mark.parametrize("name", ["case1", "case2"])
@pytest.mark.parametrize("record", [False, True])
def test_compiled_rollout_equals_numpy(model, name, record, request):
    """The numba kernel (analytic.rollout_numba) and the numpy path: same failures, same numbers to roundoff.

    Candidates around the shipped plan, from near it to far out in the box (Case 2's fail), and on the
    brake family's fine grid (a capture's family) for Case 1.
    """
    case = request.getfixturevalue(name)
    pr = PlanProblem(model, case)
    x0 = load_plan(shipped_plan_path(name), case=case, model=model).x
    rng = np.random.default_rng(1)
    spread = np.repeat([0.0, 0.003, 0.03, 0.3], 4)[:, None] * (pr.upper - pr.lower)
    X = np.clip(x0 + rng.normal(size=(spread.shape[0], x0.size)) * spread, pr.lower, pr.upper)
    a = rollout(model, pr.state, case.selected, pr.family, X, dt=0.5, record=record, compiled=False)
    b = rollout(model, pr.state, case.selected, pr.family, X, dt=0.5, record=record, compiled=True)
    np.testing.assert_array_equal(a.ok, b.ok)
    np.testing.assert_array_equal(a.reason, b.reason)
    assert 0 < a.ok.sum() and (name == "case1" or not a.ok.all())  # regular ones, and failures where the case has them
    ok = a.ok
    np.testing.assert_array_equal(a.t, b.t)
    for f, tol in (("quat_f", 1e-13), ("omega_f", 1e-14), ("theta_f", 1e-13), ("inertia_f", 1e-11), ("max_rate_rest", 1e-13)):
        np.testing.assert_allclose(getattr(b, f)[ok], getattr(a, f)[ok], rtol=0, atol=tol, err_msg=f)
    if record:
        for f, tol in (("quat", 1e-13), ("omega", 1e-14), ("theta", 1e-13), ("theta_dot", 1e-13), ("sigma_min", 1e-13),
                       ("sigma_ratio", 1e-12)):
            np.testing.assert_allclose(getattr(b, f)[ok], getattr(a, f)[ok], rtol=0, atol=tol, err_msg=f)
    else:
        assert np.all(np.isinf(b.sigma_min))


@pytest.mark.parametrize("record", [False, True])
def test_both_rollouts_fail_a_nan_candidate_the_same_way(model, problem, plan_x, record):
    """A NaN in x (numba's max drops a NaN: the kernel checks apart); the regular candidate beside it is unaffected."""
    X = np.vstack([plan_x, plan_x])
    X[1, 3] = np.nan
    a, b = (rollout(model, problem.state, problem.case.selected, problem.family, X, record=record, compiled=c)
            for c in (False, True))
    assert a.ok.tolist() == b.ok.tolist() == [True, False]
    assert a.reason.tolist() == b.reason.tolist() == ["", "closure Newton did not converge"]
    np.testing.assert_allclose(b.omega_f[0], a.omega_f[0], rtol=0, atol=1e-14)


def test_the_kernels_singular_values_are_lapacks():
    """One-sided Jacobi (rollout_numba._sigma_extremes) against numpy's SVD, down to a nearly singular matrix."""
    from mjdetumble.analytic.rollout_numba import _sigma_extremes

    rng = np.random.default_rng(3)
    for scale in (1.0, 1e-3, 1e-6, 1e-9):
        u, _, vt = np.linalg.svd(rng.normal(size=(6, 6)))
        A = u @ np.diag([3.0, 1.0, 0.5, 0.2, 0.1, scale]) @ vt
        lo, hi = _sigma_extremes(A)
        s = np.linalg.svd(A, compute_uv=False)
        assert abs(hi - s[0]) <= 1e-14 * s[0] and abs(lo - s[-1]) <= 1e-12 * s[-1] + 1e-15, (scale, lo, s[-1])


def test_compiled_rollout_equals_numpy_on_a_capture_brake(model):
    """The brake family's grid (fine steps over the brake): Case 1's capture 0 of seed 0, its pure 2 s brake and
    candidates around it."""
    from mjdetumble.analytic.initial import initial_state
    from mjdetumble.model.captures import capture_case, draw_one
    from mjdetumble.planning.family import natural_acceleration
    from mjdetumble.planning.hold import hold_x
    from mjdetumble.planning.trajectory import JointTrajectories

    case = capture_case(draw_one(0, "case1", 0))
    st, sel = initial_state(model, case), np.asarray(case.selected)
    fam = JointTrajectories.braking(st.theta[sel], st.theta_dot[sel], natural_acceleration(model, st, sel),
                                    half_range=case.range_rad, duration=20.0, brake_s=2.0)
    x = hold_x(fam)
    X = x + np.random.default_rng(2).normal(size=(6, x.size)) * np.maximum(np.abs(x), 1e-3) * 0.05
    a = rollout(model, st, sel, fam, np.vstack([x, X]), dt=0.5, record=True, compiled=False)
    b = rollout(model, st, sel, fam, np.vstack([x, X]), dt=0.5, record=True, compiled=True)
    assert a.t.size > 41 and a.ok[0]  # the fine window's steps, then 0.5 s ones
    np.testing.assert_array_equal(a.ok, b.ok)
    np.testing.assert_array_equal(a.reason, b.reason)
    for f in ("quat_f", "omega_f", "theta_f"):
        np.testing.assert_allclose(getattr(b, f)[a.ok], getattr(a, f)[a.ok], rtol=0, atol=1e-13, err_msg=f)
    for f in ("quat", "omega", "theta", "theta_dot", "sigma_ratio"):
        np.testing.assert_allclose(getattr(b, f)[a.ok], getattr(a, f)[a.ok], rtol=0, atol=1e-12, err_msg=f)


def test_base_rate_matches_momentum(model, problem):
    st = problem.state
    sel = problem.case.selected
    w, thd, fr = base_rate(model, st.theta, st.theta_dot[sel], sel, st.momentum[3:])  # identity attitude at t0
    np.testing.assert_allclose(w, st.base_omega, atol=1e-12)
    np.testing.assert_allclose(thd, st.theta_dot, atol=1e-12)
