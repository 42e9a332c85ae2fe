import numpy as np
import pytest

from mjdetumble import kinematics as K


def _fd(f, x, eps=1e-6):
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = eps
        cols.append((f(x + e) - f(x - e)) / (2 * eps))
    return np.stack(cols, -1)


def test_closure_jacobian_matches_finite_differences(model):
    rng = np.random.default_rng(0)
    th = rng.uniform(-np.pi, np.pi, 14)
    fr = K.forward(model, th)
    G = K.closure_jacobian(fr)
    # translational rows: exact derivative of the position error
    Gfd = _fd(lambda t: K.forward(model, t).grasp_beta_pos - K.forward(model, t).ee_beta_pos, th)
    np.testing.assert_allclose(G[:3], Gfd, atol=1e-8)
    # rotational rows: angular velocity of the target side minus that of B15
    def omega(get, j):
        e = np.zeros(14)
        e[j] = 1e-6
        dR = (get(K.forward(model, th + e)) - get(K.forward(model, th - e))) / 2e-6
        W = dR @ get(fr).T
        return np.array([W[2, 1], W[0, 2], W[1, 0]])

    for j in range(14):
        w_rel = omega(lambda f: f.grasp_beta_R, j) - omega(lambda f: f.R[14], j)
        np.testing.assert_allclose(w_rel, G[3:, j], atol=1e-8)


def test_body_jacobians_match_finite_differences(model):
    rng = np.random.default_rng(1)
    th = rng.uniform(-np.pi, np.pi, 14)
    J = K.body_jacobians(K.forward(model, th))
    Jfd = _fd(lambda t: K.forward(model, t).p.reshape(-1), th).reshape(16, 3, 14)
    np.testing.assert_allclose(J[:, :3, 6:], Jfd, atol=1e-8)


def test_batched_equals_single(model):
    rng = np.random.default_rng(2)
    th = rng.uniform(-1, 1, (5, 14))
    fb = K.forward(model, th)
    for k in range(5):
        f = K.forward(model, th[k])
        np.testing.assert_allclose(fb.p[k], f.p, atol=1e-15)
        np.testing.assert_allclose(K.closure_residual(fb)[k], K.closure_residual(f), atol=1e-14)


def test_locked_inertia_of_rigid_rotation(model):
    """Momentum of a rigid rotation (no joint motion) equals I_locked @ w."""
    rng = np.random.default_rng(3)
    th = rng.uniform(-1, 1, 14)
    fr = K.forward(model, th)
    w = rng.normal(size=3)
    nu = np.concatenate([rng.normal(size=3), w, np.zeros(14)])
    _, L = K.system_momentum(model, fr, nu)
    I_l, _ = K.locked_inertia(model, fr)
    np.testing.assert_allclose(L, I_l @ w, rtol=1e-12)
    Il, C = K.momentum_maps(model, fr)
    td = rng.normal(size=14)
    nu[6:] = td
    _, L2 = K.system_momentum(model, fr, nu)
    np.testing.assert_allclose(L2, Il @ w + C @ td, rtol=1e-12)


def test_solve_closure_failure_is_an_error(model):
    th = np.zeros(14)
    with pytest.raises(K.ClosureError):
        K.solve_closure(model, th, np.arange(8, 14), max_iter=2)
