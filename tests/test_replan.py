"""Closed-loop re-planning (issue 19 items 2 and 4): the continuation, the state estimate, the loop, the job."""

import json

import numpy as np
import pytest

from mjdetumble.analytic import kinematics as K
from mjdetumble.planning.continuation import continuation, replan, warm_start
from mjdetumble.studies import tracking
from mjdetumble.studies.replan.loop import measured_state
from mjdetumble.studies.replan.options import ReplanError, ReplanOptions, ridge_for
from mjdetumble.studies.replan.trial import compiled_model, plan_family, run_plant, run_trial


@pytest.fixture(scope="module")
def nominal(model, case1, state1):
    """Case 1's shipped plan in its own family (``plan_family``)."""
    from mjdetumble.planning.plan_file import shipped_plan_path
    from mjdetumble.planning.problem import PlanProblem, load_plan

    p = load_plan(shipped_plan_path(case1.name), case=case1, model=model, family=None)
    return PlanProblem(model, case1, state=state1, family=plan_family(model, case1, p)), p


def test_the_running_plan_is_a_member_of_its_continuation(nominal):
    problem, p = nominal
    fam = problem.family
    for ts in (fam.start_term + 1.0, 20.0, 41.5):  # after the start term; phases on both branches of asin occur
        th, thd, thdd = (v[0] for v in fam.evaluate(p.x, np.array([ts])))
        new = continuation(fam, ts, theta=th, theta_dot=thd, theta_ddot=thdd)
        assert new.duration == pytest.approx(fam.duration - ts)
        np.testing.assert_allclose(new.center, fam.center)
        t = np.linspace(0.0, new.duration, 13)
        for a, b in zip(fam.evaluate(p.x, ts + t), new.evaluate(warm_start(fam, p.x, ts, new), t), strict=True):
            np.testing.assert_allclose(b, a, atol=1e-11)


def test_the_continuation_matches_angle_rate_and_acceleration_at_the_switch(nominal):
    problem, p = nominal
    rng = np.random.default_rng(0)
    th, thd, thdd = (v[0] for v in problem.family.evaluate(p.x, np.array([20.0])))
    th, thd, thdd = th + 1e-4 * rng.normal(size=8), thd + 1e-4 * rng.normal(size=8), thdd + 1e-3 * rng.normal(size=8)
    new = continuation(problem.family, 20.0, theta=th, theta_dot=thd, theta_ddot=thdd)
    x = rng.uniform(-1, 1, 24)
    for got, want in zip(new.evaluate(x, np.array([0.0])), (th, thd, thdd), strict=True):
        np.testing.assert_allclose(got[0], want, atol=1e-12)
    with pytest.raises(ValueError, match="outside"):
        continuation(problem.family, 60.0, theta=th, theta_dot=thd, theta_ddot=thdd)


@pytest.mark.parametrize("after", [1.0, 5.0, 26.5])
def test_the_blended_continuation_matches_the_measured_start_and_keeps_the_running_plan(nominal, after):
    """blend > 0: the measured angle, rate and acceleration at the switch, the running plan itself after the blend."""
    problem, p = nominal
    fam = problem.family
    ts = fam.start_term + after  # a switch after the start term
    rng = np.random.default_rng(2)
    th, thd, thdd = (v[0] for v in fam.evaluate(p.x, np.array([ts])))
    meas = th + 1e-3 * rng.normal(size=8), thd + 1e-3 * rng.normal(size=8), thdd + 0.05 * rng.normal(size=8)
    new = continuation(fam, ts, theta=meas[0], theta_dot=meas[1], theta_ddot=meas[2], x=p.x, blend=2.0)
    warm = warm_start(fam, p.x, ts, new)
    for got, want in zip(new.evaluate(warm, np.array([0.0])), meas, strict=True):
        np.testing.assert_allclose(got[0], want, atol=1e-12)
    t = np.linspace(2.0, new.duration, 13)  # from the blend's end on: the running plan, exactly
    for a, b in zip(fam.evaluate(p.x, ts + t), new.evaluate(warm, t), strict=True):
        np.testing.assert_allclose(b, a, atol=1e-10)
    # the same measurement without the blend bends the whole rest of the path (what stalled Case 2's re-plans)
    old = continuation(fam, ts, theta=meas[0], theta_dot=meas[1], theta_ddot=meas[2])
    t = np.linspace(0.0, new.duration, 81)
    dev_blend = np.abs(new.evaluate(warm, t)[0] - fam.evaluate(p.x, ts + t)[0]).max()
    dev_old = np.abs(old.evaluate(warm_start(fam, p.x, ts, old), t)[0] - fam.evaluate(p.x, ts + t)[0]).max()
    assert dev_blend < 5e-3 < 0.1 < dev_old
    with pytest.raises(ValueError, match="decision vector"):
        continuation(fam, ts, theta=th, theta_dot=thd, theta_ddot=thdd, blend=2.0)
    with pytest.raises(ValueError, match="time left"):
        continuation(fam, ts, theta=th, theta_dot=thd, theta_ddot=thdd, x=p.x, blend=fam.duration)


def test_the_blend_terms_have_the_stated_start_and_vanish_at_its_end():
    from mjdetumble.planning.trajectory import JointTrajectories

    z = np.zeros(8)
    p, v, b = np.linspace(-1, 1, 8), np.linspace(0.5, -0.3, 8), np.linspace(0.2, 0.9, 8)
    fam = JointTrajectories(10.0, z, np.full(8, 0.5), z, start_term=3.0, start_b=b, start_p=p, start_v=v)
    S, S1, S2 = fam._start(np.array([0.0, 3.0, 5.0]))
    for got, want in zip((S[0], S1[0], S2[0]), (p, v, b), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-14)
    assert not np.any(S[1:]) and not np.any(S1[1:]) and not np.any(S2[1:])
    h = 1e-5  # the derivatives are those of S
    t = np.array([1.1 - h, 1.1, 1.1 + h])
    S, S1, S2 = fam._start(t)
    np.testing.assert_allclose((S[2] - S[0]) / (2 * h), S1[1], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose((S1[2] - S1[0]) / (2 * h), S2[1], rtol=1e-7, atol=1e-9)
    assert "start_p" in fam.spec() and "start_p" not in JointTrajectories(10.0, z, np.full(8, 0.5), z).spec()


def test_measured_state_closes_the_loop(model, case1, state1):
    rng = np.random.default_rng(1)
    th = state1.theta + 2e-6 * rng.normal(size=14)
    nu = state1.nu + 1e-5 * rng.normal(size=20)
    st = measured_state(model, case1, th, nu, base_pos=state1.base_pos, base_quat=state1.base_quat)
    assert st.closure_residual < 1e-12
    np.testing.assert_array_equal(st.theta[case1.selected], th[case1.selected])
    G = K.closure_jacobian(K.forward(model, st.theta))
    assert np.abs(G @ st.theta_dot).max() < 1e-12


@pytest.fixture(scope="module")
def state_at_20(model, nominal):
    """A 3 % plant's model, its state at 20 s of Case 1's plan (the planned motion), that time and the reference there."""
    from mjdetumble.analytic.initial import state_from
    from mjdetumble.planning.problem import planned_motion

    problem, p = nominal
    other = tracking.plant_model_for(model, inertia_error=0.03, seed=5)
    mo = planned_motion(problem, p.x, dt=0.5)
    k = int(np.argmin(np.abs(mo.t - 20.0)))
    nu = np.concatenate([np.zeros(3), mo.omega_base[k], mo.theta_dot[k]])
    st = state_from(other, mo.theta[k], nu, base_pos=np.zeros(3), base_quat=mo.quat[k])
    th, thd, thdd = (v[0] for v in problem.family.evaluate(p.x, np.array([mo.t[k]])))
    return other, st, mo.t[k], dict(theta=th, theta_dot=thd, theta_ddot=thdd)


def test_replan_from_the_warm_start_on_another_model(case1, nominal, state_at_20):
    """A re-plan at 20 s on a 3 % plant's model: the warm start (the running plan) converges without the pools."""
    problem, p = nominal
    other, st, ts, ref = state_at_20
    fam = continuation(problem.family, ts, **ref)
    rp = replan(other, case1, st, fam, warm=warm_start(problem.family, p.x, ts, fam))
    assert rp.attempts == "warm" and rp.cost < 1e-10 < rp.warm_cost
    assert rp.wall_s < 30


@pytest.fixture(scope="module")
def switch_at_20(nominal, state_at_20):
    """``state_at_20`` with the blended continuation there and its warm start."""
    problem, p = nominal
    other, st, ts, ref = state_at_20
    fam = continuation(problem.family, ts, **ref, x=p.x, blend=2.0)
    return other, st, fam, warm_start(problem.family, p.x, ts, fam)


def test_a_replan_is_checked_against_the_cases_torque_limit(case1, switch_at_20):
    """Within the 250 N m default the check passes untouched and records the predicted peak (check grid)."""
    from mjdetumble.planning.torque import torque_profile

    other, st, fam, warm = switch_at_20
    rp = replan(other, case1, st, fam, warm=warm)
    assert rp.accepted and rp.attempts == "warm" and rp.cost < 1e-10
    assert rp.peak_torque_nm == pytest.approx(torque_profile(rp.problem, rp.x).peak) and rp.peak_torque_nm < 250


@pytest.mark.slow
def test_a_replan_over_the_limit_is_refused(case1, switch_at_20):
    """No start reaches a plan within the limit (4.8 N m; the re-plan needs 5.4): the running plan goes on (30-60 s)."""
    import dataclasses

    other, st, fam, warm = switch_at_20
    rp = replan(other, dataclasses.replace(case1, limits={"joint_torque_nm": 4.8}), st, fam, warm=warm)
    assert not rp.accepted and rp.attempts.endswith("/over-limit") and np.isnan(rp.peak_torque_nm)
    np.testing.assert_array_equal(rp.x, warm)


def test_options_are_checked():
    with pytest.raises(ReplanError, match="increase strictly"):
        ReplanOptions(replan_at=(30.0, 20.0)).check(duration=60.0)
    with pytest.raises(ReplanError, match="inside"):
        ReplanOptions(replan_at=(60.0,)).check(duration=60.0)
    with pytest.raises(ReplanError, match="id_window"):
        ReplanOptions(id_window=0.0).check(duration=60.0)
    from mjdetumble.control.sensors import TYPICAL

    assert ridge_for(TYPICAL) == pytest.approx(3e-6) and ridge_for(TYPICAL.scaled(0)) == 1e-12
    assert ReplanOptions().average == 0.0 and ReplanOptions(sensor_noise=TYPICAL).average == 0.5


def _short_run(model, case1, nominal, *, noise=None, replan_at=None, stop=None):
    from mjdetumble.control.sensors import sensor_noise
    from mjdetumble.sim.plant import Plant

    problem, p = nominal
    t_s = float(np.ceil(problem.family.start_term)) + 2.0  # the first re-plan time after the start term, s
    replan_at, stop = replan_at or (t_s,), stop or t_s + 1.0
    true = tracking.plant_model_for(model, inertia_error=0.03, seed=11)
    plant = Plant(model=true)
    opts = ReplanOptions(replan_at=replan_at, sensor_noise=sensor_noise(noise))
    res = run_plant(plant, case1, p, model=model, options=opts, track=tracking.TrackOptions(stop_time=stop),
                       family=problem.family)
    return plant, true, res


def test_a_short_closed_loop_run_identifies_switches_smoothly_and_checks_against_mujoco(model, case1, nominal):
    """Issue 19: one re-plan after the start term, the identified locked inertia against MuJoCo's compiled one."""
    plant, true, res = _short_run(model, case1, nominal)
    assert len(res.switches) == 1 and len(res.segments) == 2 and res.tf_inertia is None
    sw = res.switches[0]
    assert sw["samples"] == int(round(sw["t_s"] / 0.5)) + 1 and sw["status"] == "goal reached"
    assert sw["torque_step_nm"] < 0.2  # the reference joins smoothly; what is left is the model's change
    mj = compiled_model(plant, model)
    np.testing.assert_allclose(mj.mass, true.mass, rtol=1e-12)
    np.testing.assert_allclose(mj.inertia, true.inertia, rtol=1e-12)
    from mjdetumble.analytic import identification as ID

    plant.forward()
    theta, R = plant.joint_angles(), plant.base_rotation()
    I_mj = plant.locked_inertia()
    assert ID.inertia_error(ID.locked_inertia_inertial(mj, theta, R), I_mj)[0] < 1e-9  # same geometry, same numbers
    identified = ID.inertia_error(ID.locked_inertia_inertial(res.fits[0].model, theta, R), I_mj)[0]
    nominal_err = ID.inertia_error(ID.locked_inertia_inertial(model, theta, R), I_mj)[0]
    assert identified < 0.2 * nominal_err, (identified, nominal_err)  # 4 s of motion gave 2.3e-4 against 2.2e-3


@pytest.mark.slow
def test_a_full_closed_loop_trial_reaches_the_target(model, case1, nominal):
    """One 3 % plant of the robustness sweep, re-planned at 20 s: below 1e-4 where the open loop leaves ~1e-2."""
    problem, p = nominal
    rec = run_trial(case1, p, model=model, error=0.03, trial=0, seed=0, options=ReplanOptions(),
                       family=problem.family)
    assert rec["status"] == "ok", rec["message"]
    assert rec["transverse_fraction"] < 1e-4 < 1e-3 < rec["open_loop_predicted_transverse_fraction_tf"]
    assert rec["replans"] == 1 and rec["id_locked_inertia_error_tf"] < 1e-4 < rec["nominal_locked_inertia_error_tf"]


@pytest.mark.slow
def test_the_sweep_job_writes_the_robustness_format(tmp_path, case1):
    from mjdetumble.studies.jobs.robustness import run

    code = run(case="1", error=[0.03], trials=1, seed=0, workers=1, out=tmp_path, until=21.0, replan=True, replan_at=[20.0],
               quiet=True)
    assert code == 0
    res = json.loads((tmp_path / "robustness.json").read_text())
    s = res["summary"]["0.03"]
    assert s["ok"] == 1 and set(s["transverse_fraction"]) >= {"median", "p95", "max"}
    assert res["replan"]["replan_at"] == [20.0] and (tmp_path / "open_vs_closed.png").exists()
