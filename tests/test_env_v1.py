"""DualArmDetumble-v1 (issue 28): the calibrated reward, the velocity action mode, the captures scenario."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs.detumble import DualArmDetumbleEnv
from envs.reference import ReferencePolicy
from envs.task import CTRL_BUDGET_V1, HELD_OUT_CAPTURE_SEED, SUCCESS_THRESHOLD
from envs.vector import DualArmDetumbleVectorEnv


def _run(env, policy, *, seed=0, steps=None, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    total, n, info = 0.0, 0, {}
    while steps is None or n < steps:
        obs, r, term, trunc, info = env.step(policy(obs))
        total, n = total + r, n + 1
        if term or trunc:
            break
    return total, n, info


def test_v1_is_registered_with_its_defaults_and_v0_is_unchanged():
    e1 = gym.make("DualArmDetumble-v1", integrator="analytic").unwrapped
    assert (e1.action_mode, e1.task.reward, e1.task.ctrl_cost_weight) == ("velocity", "log", CTRL_BUDGET_V1)
    assert envs.V1_DEFAULTS["ctrl_cost_weight"] == CTRL_BUDGET_V1
    e0 = gym.make("DualArmDetumble-v0", integrator="analytic").unwrapped
    assert (e0.action_mode, e0.task.reward, e0.task.ctrl_cost_weight) == ("torque", "telescoping", 1e-3)
    v1 = gym.make_vec("DualArmDetumble-v1", num_envs=2).unwrapped
    assert isinstance(v1, DualArmDetumbleVectorEnv) and v1.action_mode == "velocity" and v1.task.reward == "log"


def test_the_log_reward_telescopes_to_orders_of_magnitude_of_uniaxiality():
    task = DualArmDetumbleEnv(integrator="analytic", reward="log").task
    g = SUCCESS_THRESHOLD
    f = np.array([0.98, 0.5, 0.1, 1e-2, 1e-3, 3e-5, 2e-5])  # an episode's transverse fractions
    steps = task.progress(f[:-1], f[1:], f[0])
    assert steps.sum() == pytest.approx(1.0, abs=1e-12)  # a success: f_end <= 1e-4
    assert task.progress(0.98, 1e-2, 0.98) == pytest.approx(np.log10(98) / np.log10(0.98 / g), rel=1e-12)  # ~0.5
    assert task.progress(0.5, 0.5, 0.98) == 0.0 and task.progress(0.1, 0.2, 0.98) < 0  # no change, a worse spin
    assert task.progress(1e-5, 1e-6, 0.98) == 0.0  # below the goal nothing more is paid
    assert task.progress(5e-4, g, 5e-4) == pytest.approx(np.log10(5) / 1.0)  # a start near the goal: scale >= 1 decade
    v0 = DualArmDetumbleEnv(integrator="analytic").task
    assert v0.progress(0.5, 0.2, 0.98) == pytest.approx(0.3)  # v0's telescoping difference


def test_zero_velocity_action_brakes_and_survives_where_zero_torque_dies():
    zero = lambda obs: np.zeros(8, np.float32)  # noqa: E731
    ret, n, info = _run(gym.make("DualArmDetumble-v1", integrator="analytic"), zero)
    assert n == 600 and info["termination_reason"] == "" and 0.05 < ret < 0.2  # the brake: about an eighth
    # at rest relative to the base, holding against its rotation takes a few N m (3.2 measured), far below 250
    assert np.abs(info["torque"]).max() < 10.0
    _, n0, info0 = _run(gym.make("DualArmDetumble-v0", integrator="analytic"), zero)
    assert n0 < 30 and info0["termination_reason"].startswith("joint_range")


def test_the_reference_in_velocity_mode_succeeds_on_case1_with_return_one():
    env = gym.make("DualArmDetumble-v1", integrator="analytic")
    ret, n, info = _run(env, ReferencePolicy(env))
    assert n == 600 and info["is_success"] and info["transverse_fraction"] < SUCCESS_THRESHOLD
    assert ret == pytest.approx(1.0, abs=1e-3)  # the control cost is 1.2e-5 here (+0.9999879 measured)


@pytest.mark.parametrize("scenario", ["case", "captures"])
def test_the_batched_env_steps_the_single_envs_physics_in_velocity_mode(scenario):
    rng = np.random.default_rng(1)
    actions = rng.uniform(-0.3, 0.3, (40, 8)).astype(np.float32)
    single = DualArmDetumbleEnv(integrator="analytic", action_mode="velocity", reward="log", scenario=scenario)
    batch = DualArmDetumbleVectorEnv(1, action_mode="velocity", reward="log", scenario=scenario)
    o1, _ = single.reset(seed=5)
    o2, _ = batch.reset(seed=5)
    np.testing.assert_allclose(o2[0], o1, rtol=0, atol=1e-12)
    for a in actions:
        o1, r1, t1, _, i1 = single.step(a)
        o2, r2, t2, _, i2 = batch.step(a[None])
        np.testing.assert_allclose(o2[0], o1, rtol=1e-9, atol=1e-11)
        assert r2[0] == pytest.approx(r1, rel=1e-8, abs=1e-12) and bool(t2[0]) == t1
        np.testing.assert_allclose(i2["torque"][0], i1["torque"], rtol=1e-8, atol=1e-9)


def test_captures_draw_a_new_start_per_reset_and_the_held_out_set_is_fixed():
    env = DualArmDetumbleEnv(integrator="analytic", scenario="captures")
    first = env.reset(seed=0)[0]
    again = env.reset(seed=0)[0]
    other = env.reset(seed=1)[0]
    np.testing.assert_array_equal(first, again)
    assert not np.allclose(first[:3], other[:3])  # another base rate
    held = DualArmDetumbleEnv(integrator="analytic", scenario="captures", capture_seed=HELD_OUT_CAPTURE_SEED)
    h0 = held.reset(seed=123, options={"capture_index": 0})[0]
    np.testing.assert_array_equal(h0, held.reset(seed=9, options={"capture_index": 0})[0])  # the index, not the seed
    assert not np.allclose(h0[:3], held.reset(options={"capture_index": 1})[0][:3])
    np.testing.assert_array_equal(env.reset(options={"capture_index": 0})[0][3:17], h0[3:17])  # angles: the case's


@pytest.mark.parametrize("kwargs, message", [
    (dict(scenario="captures", action_mode="residual"), "residual mode and plan= need scenario='case'"),
    (dict(scenario="captures", tumble_noise=0.1), "tumble_noise applies to scenario='case'"),
    (dict(scenario="random"), "scenario"),
    (dict(reward="exp"), "reward"),
    (dict(rate_scale=0.0), "rate_scale"),
    (dict(rate_time_constant=float("nan")), "rate_time_constant"),
    (dict(scenario="captures", capture_seed=-1), "capture_seed"),
])
def test_v1_options_are_checked_in_both_envs(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DualArmDetumbleEnv(integrator="analytic", **kwargs)
    with pytest.raises(ValueError, match=message):
        DualArmDetumbleVectorEnv(1, **kwargs)


def test_capture_index_needs_the_captures_scenario():
    with pytest.raises(ValueError, match="capture_index needs scenario='captures'"):
        DualArmDetumbleEnv(integrator="analytic").reset(options={"capture_index": 0})
    with pytest.raises(ValueError, match="capture_index must be an integer"):
        DualArmDetumbleEnv(integrator="analytic", scenario="captures").reset(options={"capture_index": -2})


@pytest.mark.parametrize("kwargs", [dict(), dict(scenario="captures"), dict(action_mode="torque"),
                                    dict(case="case2", control_dt=0.02, rate_scale=1.0, rate_time_constant=0.1)])
def test_gymnasium_check_env_passes_for_v1(kwargs):
    check_env(gym.make("DualArmDetumble-v1", integrator="analytic", **kwargs).unwrapped, skip_render_check=True)


def test_the_baselines_job_writes_its_tables_through_the_runner(tmp_path, monkeypatch, capsys):
    """scripts/baselines.py's job on two short episodes (the analytic preset): the files, the table, the runner."""
    import json

    from mjdetumble.studies.jobs import baselines as job
    from mjdetumble.studies.learning import baselines as B

    picked = [B.Episode("case1", "zero", 0, "analytic"), B.Episode("captures", "pd", 1, "analytic")]
    monkeypatch.setattr(B, "episodes", lambda **kw: picked)
    out = tmp_path / "bl"
    assert job.run(captures=2, workers=1, out=out, quiet=True) == 0
    doc = json.loads((out / "baselines.json").read_text())
    assert doc["format"] == B.FORMAT and [r["policy"] for r in doc["records"]] == ["zero", "pd"]
    zero = doc["summary"]["case1"]["zero"]
    assert zero["episodes"] == 1 and zero["steps_mean"] == 600 and 0.05 < zero["return_mean"] < 0.2
    table = (out / "baselines.md").read_text()
    assert "**case1**" in table and "| zero | 1 |" in table and "not run (each held-out start needs its own plan" in table
    assert not (tmp_path / ".bl.resume").exists()
    with pytest.raises(SystemExit):
        job.main(["--plan-budget", "5", "--out", str(tmp_path / "x")])  # the budget without --plan-captures
    assert "--plan-budget: the captures' planning budget, given without --plan-captures" in capsys.readouterr().err


def test_the_compiled_velocity_torque_equals_the_numpy_one():
    """envs.task.velocity_torque: the batched numba blocks (mixed_selected_batch) against dynamics.condensed."""
    from envs.task import velocity_torque
    pytest.importorskip("numba")
    from mjdetumble.analytic import batched
    from mjdetumble.model.cases import load_case
    from mjdetumble.model.params import load_model

    model, case = load_model(), load_case(1)
    rng = np.random.default_rng(3)
    env = DualArmDetumbleVectorEnv(12, scenario="captures")
    env.reset(seed=0)
    theta, nu = env._s.theta, env._s.nu
    a = rng.uniform(-1, 1, (12, 8))
    kw = dict(rate_scale=0.25, rate_time_constant=0.5)
    if batched.backend() != "numba":  # (MJDETUMBLE_BATCHED=numpy): the comparison would be numpy with itself
        pytest.skip("the numba backend is off")
    fast = velocity_torque(model, case.selected, theta, nu, a, **kw)
    previous = batched.backend()
    try:
        batched.set_backend("numpy")
        slow = velocity_torque(model, case.selected, theta, nu, a, **kw)
    finally:
        batched.set_backend(previous)
    np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-9)
    one = velocity_torque(model, case.selected, theta[0], nu[0], a[0], **kw)  # a single state: the same law
    np.testing.assert_allclose(one, fast[0], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("mode", sorted(__import__("envs.task", fromlist=["x"]).ACTION_MODE_TABLE))
@pytest.mark.parametrize("reward", ["telescoping", "log"])
def test_every_action_mode_and_reward_runs_the_same_in_both_envs(mode, reward):
    """The mode table (envs.task.ACTION_MODE_TABLE) and the rewards: the batched env equals the single analytic env."""
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.2, 0.2, (25, 8)).astype(np.float32)
    kw = dict(action_mode=mode, reward=reward)
    single = DualArmDetumbleEnv(integrator="analytic", **kw)
    batch = DualArmDetumbleVectorEnv(1, **kw)
    o1, _ = single.reset(seed=2)
    o2, _ = batch.reset(seed=2)
    for a in actions:
        o1, r1, t1, _, i1 = single.step(a)
        o2, r2, t2, _, _ = batch.step(a[None])
        np.testing.assert_allclose(o2[0], o1, rtol=1e-9, atol=1e-11)
        assert r2[0] == pytest.approx(r1, rel=1e-8, abs=1e-12) and bool(t2[0]) == t1
        if t1:
            break


@pytest.mark.parametrize("kwargs", [dict(), dict(scenario="captures"), dict(action_mode="torque"),
                                    dict(action_mode="residual"),
                                    dict(case="case2", control_dt=0.02, rate_scale=1.0, rate_time_constant=0.1)])
def test_sb3_check_env_passes_for_v1(kwargs):
    """Stable-Baselines3's env checker, where the learning stack is installed (make rl)."""
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(gym.make("DualArmDetumble-v1", integrator="analytic", **kwargs).unwrapped, warn=True)


def test_the_batched_env_matches_single_envs_through_autoresets_and_masked_resets():
    """Three envs, captures and the log reward: env i is the single env seeded s + i, its next episodes included
    (each env's generator continues: the next capture and the next f0 are the single env's), and a masked reset."""
    n, s = 3, 11
    kw = dict(action_mode="velocity", reward="log", scenario="captures")
    singles = [DualArmDetumbleEnv(integrator="analytic", **kw) for _ in range(n)]
    batch = DualArmDetumbleVectorEnv(n, **kw)
    ob, _ = batch.reset(seed=s)
    np.testing.assert_allclose(ob, np.array([e.reset(seed=s + i)[0] for i, e in enumerate(singles)]), rtol=1e-9, atol=1e-11)
    rng = np.random.default_rng(0)
    ended, resets = np.zeros(n, bool), 0
    for _ in range(60):
        a = rng.uniform(-1.0, 1.0, (n, 8)).astype(np.float32)  # full-scale random actions: episodes of 10-20 steps
        ob, rb, tb, trb, _ = batch.step(a)
        for i, e in enumerate(singles):
            if ended[i]:  # the batched env reset env i on this step (next-step autoreset): reward 0
                o, r, done = e.reset()[0], 0.0, False
                resets += 1
            else:
                o, r, t, tr, _ = e.step(a[i])
                done = t or tr
            np.testing.assert_allclose(ob[i], o, rtol=1e-9, atol=1e-11)
            assert rb[i] == pytest.approx(r, rel=1e-8, abs=1e-12) and bool(tb[i] or trb[i]) == done
            ended[i] = done
    assert resets >= 3  # every env went through at least one more episode
    mask = np.array([False, True, False])
    before = ob.copy()
    ob2, _ = batch.reset(options={"reset_mask": mask})
    np.testing.assert_allclose(ob2[1], singles[1].reset()[0], rtol=1e-9, atol=1e-11)
    np.testing.assert_array_equal(ob2[[0, 2]], before[[0, 2]])
    o, r, *_ = singles[1].step(np.zeros(8, np.float32))
    ob3, rb3, *_ = batch.step(np.zeros((n, 8), np.float32))
    assert rb3[1] == pytest.approx(r, rel=1e-8, abs=1e-12)  # f0 of the masked reset's episode is the single env's


def test_the_rate_loop_cannot_be_faster_than_the_control_period():
    with pytest.raises(ValueError, match=r"rate_time_constant \(0.01 s\) must be at least control_dt \(0.1 s\)"):
        DualArmDetumbleEnv(integrator="analytic", rate_time_constant=0.01)
    with pytest.raises(ValueError, match=r"rate_scale \(20 rad/s\) must be at most rate_limit \(10 rad/s\)"):
        DualArmDetumbleVectorEnv(1, rate_scale=20.0)


def test_the_captures_bound_the_selected_joints_at_the_range_their_plans_may_use():
    """A capture's plan may move its joints up to 85 deg (the auto start's widest range): so does the env's bound."""
    import math

    sel = DualArmDetumbleEnv(integrator="analytic").case.selected
    for env in (DualArmDetumbleEnv(integrator="analytic", scenario="captures"), DualArmDetumbleVectorEnv(1, scenario="captures")):
        half = (env.task.hi - env.task.lo)[sel] / 2
        np.testing.assert_allclose(half, math.radians(85.0) + 0.01, rtol=1e-12)
    case1 = DualArmDetumbleEnv(integrator="analytic").task
    np.testing.assert_allclose(((case1.hi - case1.lo) / 2)[sel], math.radians(15.0) + 0.01, rtol=1e-12)  # v0's
