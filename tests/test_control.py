"""The computed-torque law, the sampled hold and the PD gain scale (issue 5, item 1)."""

import numpy as np
import pytest

from mjdetumble.analytic import dynamics as D
from mjdetumble.analytic.state import joint_index
from mjdetumble.control.computed_torque import ComputedTorque, SampledHold, computed_torque, joint_inertias


def _random_hb(rng, n=20):
    A = rng.normal(size=(n, n))
    return rng.normal(size=n), A @ A.T + n * np.eye(n)


def test_law_gives_the_error_dynamics_closed_form():
    # with nu_dot = h + B u and u on the selected joints only, q2_ddot = theta_d_ddot + K_D e_dot + K_P e (eq. 45)
    rng = np.random.default_rng(0)
    h, B = _random_hb(rng)
    sel = np.array([0, 1, 2, 4, 5, 6, 7, 10])
    q2, q2d, th, thd, thdd = (rng.normal(size=8) for _ in range(5))
    kp, kd = 50.0, 5.0
    u2 = computed_torque(h, B, sel, q2, q2d, th, thd, thdd, kp=kp, kd=kd)
    qdd = (h + B[:, joint_index(sel)] @ u2)[joint_index(sel)]
    np.testing.assert_allclose(qdd, thdd + kd * (thd - q2d) + kp * (th - q2), rtol=1e-11, atol=1e-11)


def test_law_is_batched_and_takes_per_joint_gains():
    rng = np.random.default_rng(1)
    sel = np.arange(8)
    hs, Bs = zip(*(_random_hb(rng) for _ in range(3)), strict=True)
    h, B = np.stack(hs), np.stack(Bs)
    args = [rng.normal(size=(3, 8)) for _ in range(5)]
    kp, kd = rng.uniform(1, 60, 8), rng.uniform(1, 6, 8)
    u = computed_torque(h, B, sel, *args, kp=kp, kd=kd)
    for b in range(3):
        np.testing.assert_allclose(u[b], computed_torque(h[b], B[b], sel, *(a[b] for a in args), kp=kp, kd=kd), rtol=1e-12)


def test_on_the_reference_it_equals_the_mixed_dynamics_torque(model, case1, state1):
    # zero error: the law reduces to the inverse mixed dynamics of the planner's model (dynamics.mixed_dynamics)
    sel = case1.selected
    ctrl = ComputedTorque(model, sel, kp=50.0, kd=5.0)
    qdd = np.linspace(-0.01, 0.01, 8)
    u = ctrl(state1.theta, state1.nu, state1.theta[sel], state1.theta_dot[sel], qdd)
    h, B = D.condensed(D.tree_terms(model, state1.theta, state1.nu))
    _, u_ref = D.mixed_dynamics(h, B, sel, qdd)
    np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-10)


def test_controller_rejects_bad_setup(model):
    with pytest.raises(ValueError, match="distinct"):
        ComputedTorque(model, [0, 0, 1, 2, 3, 4, 5, 6])
    with pytest.raises(ValueError, match="0..13"):
        ComputedTorque(model, [0, 1, 2, 3, 4, 5, 6, 14])
    with pytest.raises(ValueError, match="positive"):
        ComputedTorque(model, np.arange(8), kp=-1.0)


def test_zoh_holds_the_update():
    hold = SampledHold("zoh")
    for t, u in ((0.0, 1.0), (0.01, 2.0), (0.02, 5.0)):
        assert hold(np.array([u]), t, 0.01)[0] == u


def test_predictive_hold_is_the_mid_period_value_of_a_ramp():
    hold = SampledHold("predictive")
    ramp = lambda t: np.array([3.0 - 40.0 * t, 1.0 + 2.0 * t])  # noqa: E731
    np.testing.assert_array_equal(hold(ramp(0.0), 0.0, 0.01), ramp(0.0))  # the first update is held as computed
    for t, period in ((0.01, 0.01), (0.02, 0.01), (0.03, 0.05), (0.08, 0.02)):
        np.testing.assert_allclose(hold(ramp(t), t, period), ramp(t + period / 2), rtol=1e-12)
    hold.reset()
    np.testing.assert_array_equal(hold(ramp(0.5), 0.5, 0.01), ramp(0.5))


def test_hold_rejects_unknown_mode():
    with pytest.raises(ValueError, match="hold mode"):
        SampledHold("foh")


def test_joint_inertias_are_the_diagonal_of_the_inverse_b22(model, case1, state1):
    sel = case1.selected
    inertia = joint_inertias(model, state1.theta, sel)
    _, B = D.condensed(D.tree_terms(model, state1.theta, state1.nu))  # B does not depend on velocities
    np.testing.assert_allclose(inertia, np.diag(np.linalg.inv(B[np.ix_(joint_index(sel), joint_index(sel))])), rtol=1e-9)
    assert np.all(inertia > 0)


@pytest.mark.parametrize("which", ["case1", "case2"])
def test_the_compiled_blocks_equal_the_condensed_dynamics(model, which, request):
    """Issue 29: the tracker's compiled h2 and B22 (batched_numba.mixed_selected) are dynamics.condensed's blocks."""
    pytest.importorskip("numba")
    from mjdetumble.analytic.batched_numba import mixed_selected
    from mjdetumble.analytic.initial import initial_state
    from mjdetumble.model.cases import load_case

    case = load_case(which)
    st = initial_state(model, case)
    rng = np.random.default_rng(3)
    sel = np.asarray(case.selected)
    for k in range(3):  # the capture, then states away from it (other angles and rates)
        theta = st.theta + (0.05 * rng.normal(size=14) if k else 0.0)
        nu = st.nu * (1 + k) + (0.1 * rng.normal(size=20) if k else 0.0)
        h, B = D.condensed(D.tree_terms(model, theta, nu))
        idx = joint_index(sel)
        h2, B22 = mixed_selected(model, theta, nu, sel)
        np.testing.assert_allclose(h2, h[idx], rtol=1e-11, atol=1e-13 * np.abs(h[idx]).max())
        np.testing.assert_allclose(B22, B[np.ix_(idx, idx)], rtol=1e-11, atol=1e-13 * np.abs(B22).max())
    fast = ComputedTorque(model, sel, compiled=True)
    slow = ComputedTorque(model, sel, compiled=False)
    assert fast.compiled and not slow.compiled
    args = (st.theta, st.nu, st.theta[sel] + 0.01, np.full(8, 0.02), np.full(8, -0.03))
    np.testing.assert_allclose(fast(*args), slow(*args), rtol=1e-10, atol=1e-10)
