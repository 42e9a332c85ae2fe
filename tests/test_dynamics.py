"""Analytic closed-chain dynamics: closed-form properties and invariants."""

import numpy as np
import pytest

from mjdetumble import dynamics as D
from mjdetumble import integrate as I
from mjdetumble import kinematics as K
from mjdetumble.rotations import quat_derivative, quat_to_matrix


def _random_consistent(model, case, state, rng, spread=0.1):
    th = np.array(state.theta)
    th[case.selected] += rng.uniform(-spread, spread, 8)
    th, _ = K.solve_closure(model, th, case.remaining, tol=1e-13)
    N = K.closure_nullspace(K.forward(model, th), case.selected)
    nu = np.concatenate([rng.normal(0, 0.05, 3), rng.normal(0, 0.02, 3), N @ rng.normal(0, 0.05, 8)])
    return th, nu


def test_mass_matrix_symmetric_positive_definite(model, case1, state1):
    rng = np.random.default_rng(0)
    for _ in range(5):
        th, nu = _random_consistent(model, case1, state1, rng)
        Z = D.tree_terms(model, th, nu).Z
        np.testing.assert_allclose(Z, Z.T, atol=1e-12)
        assert np.linalg.eigvalsh(Z).min() > 0


def test_mass_matrix_gives_kinetic_energy(model, case1, state1):
    th, nu = _random_consistent(model, case1, state1, np.random.default_rng(1))
    Z = D.tree_terms(model, th, nu).Z
    assert 0.5 * nu @ Z @ nu == pytest.approx(K.kinetic_energy(model, K.forward(model, th), nu), rel=1e-12)


def _along(model, th, nu, nud, q0, eps):
    """Quantities at t = +-eps along (theta_dot, nu_dot)."""
    q = q0 + eps * quat_derivative(q0, nu[3:6])
    th_e, nu_e = th + eps * nu[6:], nu + eps * nud
    fr = K.forward(model, th_e)
    P, L = K.system_momentum(model, fr, nu_e)
    R = quat_to_matrix(q)
    return R @ P, R @ L, 0.5 * nu_e @ D.tree_terms(model, th_e, nu_e).Z @ nu_e


@pytest.mark.parametrize("with_torque", [False, True])
def test_momentum_conserved_and_power_balance(model, case1, state1, with_torque):
    """Along nu_dot = h + B u: dP/dt = dL/dt = 0 in the inertial frame, dT/dt = nu . u (finite differences)."""
    rng = np.random.default_rng(2)
    th, nu = _random_consistent(model, case1, state1, rng)
    h, B = D.condensed(D.tree_terms(model, th, nu))
    u = np.concatenate([np.zeros(6), rng.normal(size=14) if with_torque else np.zeros(14)])
    nud = h + B @ u
    q0 = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    e = 1e-6
    P1, L1, T1 = _along(model, th, nu, nud, q0, e)
    P0, L0, T0 = _along(model, th, nu, nud, q0, -e)
    _, L, _ = _along(model, th, nu, nud, q0, 0.0)
    assert np.linalg.norm((L1 - L0) / (2 * e)) <= 1e-7 * max(1.0, np.linalg.norm(L))
    assert np.linalg.norm((P1 - P0) / (2 * e)) <= 1e-7
    assert (T1 - T0) / (2 * e) == pytest.approx(nu @ u, abs=1e-7)


def test_constraint_acceleration_is_satisfied(model, case1, state1):
    th, nu = _random_consistent(model, case1, state1, np.random.default_rng(3))
    terms = D.tree_terms(model, th, nu)
    h, B = D.condensed(terms)
    u = np.concatenate([np.zeros(6), np.random.default_rng(4).normal(size=14)])
    np.testing.assert_allclose(terms.Theta @ (h + B @ u), terms.zeta, atol=1e-11)
    # second-order closure: d/dt (Theta nu) = 0 along the motion (finite differences)
    e = 1e-6
    def tn(s):
        return K.closure_jacobian(K.forward(model, th + s * nu[6:])) @ (nu + s * (h + B @ u))[6:]
    np.testing.assert_allclose((tn(e) - tn(-e)) / (2 * e), 0.0, atol=1e-8)


def test_mixed_dynamics_reproduces_prescribed_accelerations(model, case1, state1):
    """Any index set, consecutive or not: prescribed rows equal qdd2 and u2 drives the forward model there."""
    rng = np.random.default_rng(5)
    th, nu = _random_consistent(model, case1, state1, rng)
    h, B = D.condensed(D.tree_terms(model, th, nu))
    for sel in (case1.selected, np.arange(8), np.array([10, 1, 7, 4, 0, 12, 2, 6])):
        qdd2 = rng.normal(size=8)
        try:
            nud, u2 = D.mixed_dynamics(h, B, sel, qdd2)
        except D.DependentJointsError:
            continue
        np.testing.assert_allclose(nud[6 + sel], qdd2, atol=1e-9)
        np.testing.assert_allclose(h + B @ D.joint_torque_vector(sel, u2), nud, atol=1e-9)


def test_dependent_joints_raise(collinear_model, state1):
    bad = collinear_model
    th = np.array(state1.theta)
    h, B = D.condensed(D.tree_terms(bad, th, np.zeros(20)))
    sel = np.array([2, 3, 4, 5, 6, 7, 8, 9])  # remaining: H2, H3 (collinear), H12..H15
    with pytest.raises(D.DependentJointsError, match="not independent"):
        D.mixed_dynamics(h, B, sel, np.zeros(8))


def test_mixed_integration_keeps_closure_and_momentum(model, case1, state1):
    """2 s of Case 1 with smooth prescribed motion: closure after projection <= 1e-10, momentum conserved."""
    sel = case1.selected
    th0, w0 = state1.theta[sel], state1.theta_dot[sel]
    om = 0.4

    def ref(t):
        s, c = np.sin(om * t), np.cos(om * t)
        return th0 + w0 * s / om, w0 * c, -w0 * om * s

    st = (state1.base_pos, state1.base_quat, state1.theta, state1.nu)
    tr = I.simulate_mixed(model, st, sel, ref, 2.0, dt=0.02)
    for th in tr.theta:
        assert np.abs(K.closure_residual(K.forward(model, th))).max() <= 1e-10
    L = [
        quat_to_matrix(q) @ K.system_momentum(model, K.forward(model, th), nu)[1]
        for q, th, nu in zip(tr.q0, tr.theta, tr.nu, strict=True)
    ]
    L = np.array(L)
    assert np.linalg.norm(L - L[0], axis=1).max() / np.linalg.norm(L[0]) <= 1e-9
    np.testing.assert_allclose(tr.theta[-1, sel], ref(2.0)[0], atol=1e-12)
    assert tr.drift_pos.max() < 1e-6
