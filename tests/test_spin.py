"""mjdetumble.analytic.spin: one right-handed principal-axes convention for every path (issue 15)."""

import math

import numpy as np
import pytest

from mjdetumble.analytic.spin import (
    momentum_angle,
    omega_principal,
    principal_axes,
    spin_axes,
    spin_measures,
    transverse_fraction,
)


def _random_inertias(n, seed=0):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, 3, 3))
    return A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(3)


def test_measures_by_hand():
    inertia = np.diag([3.0, 2.0, 1.0])  # p1 = x
    m = spin_measures(inertia, np.array([1.0, 1.0, 0.0]), np.array([1.0, 0.0, 1.0]))
    assert m.transverse_fraction == pytest.approx(1 / math.sqrt(2), rel=1e-14)
    assert m.momentum_angle == pytest.approx(math.pi / 4, rel=1e-14)
    m = spin_measures(inertia, np.array([-2.0, 0.0, 0.0]), np.array([-6.0, 0.0, 0.0]))
    assert m.transverse_fraction == 0.0 and m.momentum_angle == 0.0
    np.testing.assert_allclose(m.omega_s, [2.0, 0.0, 0.0], atol=1e-15)  # p1 turned along the spin
    m = spin_measures(inertia, np.zeros(3), np.zeros(3))
    assert (m.transverse_fraction, m.momentum_angle) == (0.0, 0.0)
    assert math.isnan(spin_measures(inertia, np.ones(3)).momentum_angle)


def test_frames_are_right_handed_and_ordered():
    inertia = _random_inertias(200)
    w = np.random.default_rng(1).normal(size=(200, 3))
    lam, P = principal_axes(inertia)
    assert np.all(np.diff(lam, axis=-1) <= 0)
    np.testing.assert_allclose(np.linalg.det(P), 1.0, atol=1e-12)
    S = spin_axes(inertia, w)
    np.testing.assert_allclose(np.linalg.det(S), 1.0, atol=1e-12)
    assert np.all(np.einsum("na,na->n", S[:, :, 0], w) >= 0)
    np.testing.assert_allclose(S @ np.swapaxes(S, -1, -2), np.broadcast_to(np.eye(3), (200, 3, 3)), atol=1e-12)


def test_omega_s3_sign_is_the_right_handed_one():
    # A frame with p1 against the spin: flipping p1 and p2 (not all three) keeps omega_s3's sign.
    inertia = np.diag([3.0, 2.0, 1.0])
    w = np.array([-1.0, 0.2, 0.3])
    ws = omega_principal(inertia, w)
    assert ws[0] > 0 and ws[1] == pytest.approx(-0.2) and ws[2] == pytest.approx(0.3)
    # batched and single agree
    I_b = _random_inertias(50, seed=2)
    w_b = np.random.default_rng(3).normal(size=(50, 3))
    batched = omega_principal(I_b, w_b)
    for k in range(50):
        np.testing.assert_allclose(batched[k], omega_principal(I_b[k], w_b[k]), atol=1e-14)
        # the rates are the coordinates in a right-handed frame: |omega_s| = |omega| and omega = S omega_s
        np.testing.assert_allclose(spin_axes(I_b[k], w_b[k]) @ batched[k], w_b[k], atol=1e-12)


def test_transverse_fraction_batched_and_zero():
    ws = np.array([[1.0, 0.0, 0.0], [3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(transverse_fraction(ws), [0.0, 0.8, 0.0])
    assert isinstance(transverse_fraction(ws[1]), float)
    assert momentum_angle(np.diag([3.0, 2.0, 1.0]), np.zeros(3)) == 0.0


def test_base_x_fixes_p2_in_any_frame():
    rng = np.random.default_rng(4)
    inertia, w = _random_inertias(1, seed=5)[0], rng.normal(size=3)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))  # a rotation
    ws_body = omega_principal(inertia, w, np.array([1.0, 0.0, 0.0]))
    ws_world = omega_principal(Q @ inertia @ Q.T, Q @ w, Q[:, 0])
    np.testing.assert_allclose(ws_world, ws_body, atol=1e-12)
    assert spin_axes(inertia, w, np.array([1.0, 0.0, 0.0]))[0, 1] >= 0


def test_every_path_gives_the_same_omega_s3_sign():
    """The planner's planned_motion, the tracker's Reference and principal_rate agree on the spin frame."""
    from mjdetumble.analytic import kinematics as K
    from mjdetumble.model.cases import load_case
    from mjdetumble.model.params import load_model
    from mjdetumble.model.rotations import quat_to_matrix
    from mjdetumble.planning.plan_file import shipped_plan_path
    from mjdetumble.planning.problem import PlanProblem, load_plan, planned_motion

    model, case = load_model(), load_case("case2")
    problem = PlanProblem(model, case)
    plan = load_plan(shipped_plan_path("case2"), case=case, model=model)
    motion = planned_motion(problem, plan.x, dt=0.5)
    R = quat_to_matrix(motion.quat[-1])
    I_f, _ = K.locked_inertia(model, K.forward(model, motion.theta[-1]))
    w_world = R @ motion.omega_base[-1]
    ws = omega_principal(R @ I_f @ R.T, w_world, R[:, 0])  # what the tracker's principal_rate computes
    np.testing.assert_allclose(ws, motion.omega_s[-1], atol=1e-12 * np.linalg.norm(ws))
