"""DualArmDetumble-v0 (issue 7): Gymnasium contract, determinism, reward bookkeeping, robustness, baseline."""

import inspect
import math
import re
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs.detumble import OBS_SIZE, DualArmDetumbleEnv
from envs.reference import PlanError, ReferencePolicy
from mjdetumble.sim.render import RenderError

_RELAXED = dict(range_margin=1e6, remaining_range=1e6, rate_limit=1e6)  # only physics can end an episode


def _fast(**kw):
    return DualArmDetumbleEnv(integrator="fast", **kw)


def _rollout(env, actions, *, seed):
    """Observations (n + 1, 33) and rewards (n,) of a fixed action sequence, stopping at an episode end."""
    obs, _ = env.reset(seed=seed)
    out, rew = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rew.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rew)


def _episode(env, policy, *, seed=0):
    """Return, steps and the last info of one episode under policy(obs)."""
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    total, n = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        total += r
        n += 1
        if term or trunc:
            return total, n, info, term


def test_import_envs_registers_without_mujoco():
    code = (
        "import sys, envs, gymnasium; assert 'DualArmDetumble-v0' in gymnasium.registry; "
        "sys.exit(1 if 'mujoco' in sys.modules else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_make_with_module_prefix_needs_no_import():
    code = (
        "import gymnasium as gym; env = gym.make('envs:DualArmDetumble-v0', integrator='fast'); "
        "obs, _ = env.reset(seed=0); assert obs.shape == (33,); print(type(env.unwrapped).__name__)"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "DualArmDetumbleEnv"


def test_make_after_import():
    env = gym.make(envs.ENV_ID, integrator="fast")
    assert isinstance(env.unwrapped, DualArmDetumbleEnv)
    assert env.unwrapped.frame_skip == 50 and env.unwrapped.dt == pytest.approx(0.1)
    env.close()


def test_check_env_passes():
    env = _fast(render_mode="rgb_array", width=64, height=48)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    # the only warnings allowed: the unbounded angle/rate entries, and no spec (built without gymnasium.make)
    unexpected = [str(w.message) for w in caught if "infinity" not in str(w.message) and "spec" not in str(w.message)]
    assert unexpected == []
    env.close()
    env.close()  # closing twice is allowed


def test_check_env_passes_on_the_made_env():
    env = gym.make(envs.ENV_ID, integrator="fast")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)  # the render check would open the "human" viewer: no display here
    assert [str(w.message) for w in caught if "infinity" not in str(w.message)] == []
    env.close()


def test_pickles():
    import pickle

    env = _fast(tumble_noise=0.1, coast=1.0)
    clone = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(clone.reset(seed=2)[0], env.reset(seed=2)[0])
    assert clone.episode_time == 61.0


def test_render_rgb_array():
    env = _fast(render_mode="rgb_array", width=80, height=60, camera_name="side")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (60, 80, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


def test_spaces_and_layout():
    env = _fast()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (8,), np.float32)
    assert env.observation_space.shape == (OBS_SIZE,) == (33,) and env.observation_space.dtype == np.float64
    obs, info = env.reset(seed=0)
    lay = env.observation_layout
    np.testing.assert_array_equal(obs[lay["base_omega"]], env.plant.base_omega())
    np.testing.assert_array_equal(obs[lay["joint_angles"]], env.plant.joint_angles())
    np.testing.assert_array_equal(obs[lay["joint_rates"]], env.plant.joint_rates())
    assert obs[lay["time_left"]][0] == env.case.duration == 60.0
    assert obs[lay["momentum_angle"]][0] == info["momentum_angle"]
    # the case start: selected joints and the base rate are the case's
    np.testing.assert_allclose(obs[lay["joint_angles"]][env.case.selected], env.case.selected_angle, atol=1e-12)
    np.testing.assert_allclose(obs[lay["base_omega"]], env.case.base_angular_velocity, atol=1e-12)
    assert env.selected_names == ["H2", "H3", "H4", "H6", "H7", "H8", "H9", "H12"]
    assert obs in env.observation_space


def test_documented_defaults_match_signature():
    doc = DualArmDetumbleEnv.__doc__
    rows = re.findall(r"^\s*\| (\w+) \| ([^|]+) \| [^|]+ \|$", doc.split("## Arguments")[1].split("## Version")[0], re.M)
    documented = {name: eval(default, {"math": math}) for name, default in rows if name != "argument"}
    params = inspect.signature(DualArmDetumbleEnv.__init__).parameters
    actual = {n: p.default for n, p in params.items() if n != "self"}
    assert documented == actual
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for n, p in params.items() if n != "self")


def test_same_seed_same_trajectory():
    acts = [0.3 * np.random.default_rng(1).uniform(-1, 1, 8).astype(np.float32) for _ in range(25)]
    a = _fast(tumble_noise=0.3)
    b = _fast(tumble_noise=0.3)
    oa, ra = _rollout(a, acts, seed=7)
    ob, rb = _rollout(b, acts, seed=7)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(ra, rb)
    oc, _ = _rollout(b, acts[:1], seed=8)
    assert not np.array_equal(oa[0], oc[0])  # another seed, another tumble


def test_reset_ignores_earlier_episodes():
    acts = [0.3 * np.random.default_rng(2).uniform(-1, 1, 8).astype(np.float32) for _ in range(25)]
    fresh = _fast(tumble_noise=0.3, action_mode="residual")
    expected, rew_expected = _rollout(fresh, acts, seed=11)
    used = _fast(tumble_noise=0.3, action_mode="residual")
    used.action_space.seed(0)
    used.reset(seed=3)
    for _ in range(40):  # an earlier episode, run to its end (full random torques: a joint leaves its range)
        *_, term, trunc, _ = used.step(used.action_space.sample())
        if term or trunc:
            break
    got, rew_got = _rollout(used, acts, seed=11)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(rew_got, rew_expected)


def test_tumble_noise_follows_documented_distribution(model):
    env = _fast(tumble_noise=0.5)
    st = env.state0
    sel = env.case.selected
    lay = env.observation_layout
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        dw = obs[lay["base_omega"]] - st.base_omega
        dr = obs[lay["joint_rates"]][sel] - st.theta_dot[sel]
        assert np.abs(dw).max() <= 0.5 * np.linalg.norm(st.base_omega) + 1e-15 and np.abs(dw).min() > 0
        assert np.abs(dr).max() <= 0.5 * np.abs(st.theta_dot[sel]).max() + 1e-15
        np.testing.assert_array_equal(obs[lay["joint_angles"]], env.plant.joint_angles())
        np.testing.assert_allclose(obs[lay["joint_angles"]], st.theta, atol=1e-12)
        assert info["weld_pos"] < 1e-9 and info["weld_rot"] < 1e-9  # closure-consistent start
        # velocity closure: no relative twist across the cut weld
        from mjdetumble.analytic import kinematics as K

        G = K.closure_jacobian(K.forward(model, obs[lay["joint_angles"]]))
        assert np.abs(G @ obs[lay["joint_rates"]]).max() < 1e-12


def test_reward_is_sum_of_info_terms():
    seen_term = False
    for env in (_fast(), _fast(action_mode="residual", tumble_noise=0.2)):
        env.action_space.seed(4)
        env.reset(seed=4)
        for _ in range(60):
            a = env.action_space.sample() * (0.05 if env.action_mode == "residual" else 1.0)
            _, r, term, trunc, info = env.step(a)
            assert r == info["reward_progress"] + info["reward_ctrl"] + info["reward_termination"]
            assert info["reward_ctrl"] <= 0.0 and info["reward_termination"] == (-1.0 if term else 0.0)
            assert info["reward_ctrl"] == pytest.approx(
                -1e-3 * 0.1 * np.sum((info["torque"] / env.torque_limit) ** 2), rel=1e-12
            )
            if term or trunc:
                seen_term = seen_term or term
                env.reset()
        env.close()
    assert seen_term


def test_progress_telescopes_over_an_episode():
    env = _fast()
    obs, info0 = env.reset(seed=0)
    total = 0.0
    for _ in range(30):
        _, _, term, trunc, info = env.step(np.full(8, 0.05, np.float32))
        total += info["reward_progress"]
        if term or trunc:
            break
    assert total == pytest.approx(info0["transverse_fraction"] - info["transverse_fraction"], abs=1e-12)


@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([np.nan] + [0.0] * 7), "non-finite"),
        (np.array([0.0] * 7 + [np.inf]), "non-finite"),
        (np.array([0.0] * 3 + [1.5] + [0.0] * 4), r"outside \[-1, 1\]"),
        (np.zeros(7), r"shape \(8,\)"),
        (np.zeros(14), r"shape \(8,\)"),
    ],
)
def test_bad_action_raises_clear_error(action, match):
    env = _fast()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    assert env.plant.time == 0.0  # nothing was simulated


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(torque_limit=np.ones(3)), ValueError, r"torque_limit must be a number or \(8,\) numbers .* got shape \(3,\)"),
        (dict(torque_limit=np.ones((2, 8))), ValueError, r"got shape \(2, 8\)"),
        (dict(torque_limit=True), ValueError, r"torque_limit must be a number .* got bool True"),
        (dict(torque_limit="10"), ValueError, r"torque_limit must be a number .* got str '10'"),
        (dict(torque_limit=[1.0] * 7 + [np.nan]), ValueError, r"torque_limit must be positive and finite"),
        (dict(torque_limit=[1.0] * 7 + [0.0]), ValueError, r"torque_limit must be positive and finite"),
        (dict(tumble_noise=2.0), ValueError, r"tumble_noise must be at most 1 .*TUMBLE_NOISE_MAX"),
        (dict(tumble_noise=1e6), ValueError, r"tumble_noise must be at most 1"),
        (dict(tumble_noise=-0.1), ValueError, r"tumble_noise must be a finite number >= 0"),
        (dict(width=0), RenderError, r"render width must be an integer in \[1, 1280\]"),
        (dict(width=100000), RenderError, r"render width must be an integer in \[1, 1280\]"),
        (dict(height=721, render_mode="rgb_array"), RenderError, r"render height must be an integer in \[1, 720\]"),
        (dict(width=64.5), RenderError, r"render width must be an integer"),
        (dict(camera_name="nowhere"), RenderError, r"unknown camera 'nowhere'"),
    ],
)
def test_construction_refuses_bad_arrays_noise_and_views(kwargs, error, match):
    """Issue 16 item 5: checked at construction (a width of 100000 used to be a fatal GL error at the first frame)."""
    with pytest.raises(error, match=match):
        _fast(**kwargs)


def test_step_after_the_episode_end_needs_a_reset():
    """Issue 16 item 5: as Gymnasium's env checker expects; reset clears it."""
    from gymnasium.error import ResetNeeded

    env = _fast(coast=0.0, control_dt=0.1)
    env.reset(seed=0)
    env.unwrapped._step_count = env.unwrapped._n_steps - 1  # the next step truncates
    *_, term, trunc, _ = env.step(np.zeros(8, np.float32))
    assert trunc and not term
    with pytest.raises(ResetNeeded, match="call reset"):
        env.step(np.zeros(8, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(8, np.float32))  # fine again


def test_valid_torque_limits_are_unchanged():
    for limit in (10.0, 5, np.full(8, 7.0), [3.0] * 8, np.float32(2.0)):
        env = _fast(torque_limit=limit)
        np.testing.assert_array_equal(env.torque_limit, np.broadcast_to(np.asarray(limit, float), (8,)))


def test_bad_options_raise():
    with pytest.raises(ValueError, match="multiple of the physics timestep"):
        DualArmDetumbleEnv(control_dt=0.0003)
    with pytest.raises(ValueError, match="positive multiple of the control period"):
        _fast(coast=0.05)
    with pytest.raises(ValueError, match="unknown integrator"):
        DualArmDetumbleEnv(integrator="euler")
    with pytest.raises(ValueError, match="unknown action_mode"):
        DualArmDetumbleEnv(action_mode="position")
    with pytest.raises(ValueError, match="torque_limit"):
        _fast(torque_limit=-1.0)
    with pytest.raises(ValueError, match="coast must be a finite number >= 0"):
        _fast(coast=-1.0)
    with pytest.raises(ValueError, match="control_dt must be a finite number > 0"):
        _fast(control_dt=float("nan"))
    with pytest.raises(ValueError, match="unknown hold"):
        _fast(hold="foh")
    with pytest.raises(ValueError, match="render_mode"):
        _fast(render_mode="depth_array")
    env = _fast()
    with pytest.raises(ValueError, match="no reset options"):
        env.reset(options={"state": 1})


def test_case_file_without_plan(tmp_path):
    from importlib import resources

    src = resources.files("mjdetumble").joinpath("model/data/cases/case1.toml").read_text()
    path = tmp_path / "mycase.toml"
    path.write_text(src.replace("duration = 60.0", "duration = 30.0"))
    env = _fast(case=str(path))  # the torque mode needs no plan
    obs, _ = env.reset(seed=0)
    assert obs[env.observation_layout["time_left"]][0] == 30.0
    with pytest.raises(PlanError, match="no plan shipped for case 'mycase'"):
        ReferencePolicy(env)
    with pytest.raises(PlanError, match="no plan"):
        _fast(case=str(path), action_mode="residual")


def test_joint_leaving_its_range_terminates_cleanly():
    env = _fast()
    env.reset(seed=0)
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.ones(8, np.float32))
        if term:
            break
    assert term and not trunc and info["termination_reason"].startswith("joint_range:")
    assert info["reward_termination"] == -1.0 and np.all(np.isfinite(obs))


def _random_steps(env, n, *, seed):
    """Run n random-action steps (resetting at episode ends); count episode ends by reason."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    ends = {}
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(r), info
        assert obs.dtype == np.float64 and obs.shape == (33,)
        if term or trunc:
            key = (info["termination_reason"] or "truncated").split(":")[0]
            ends[key] = ends.get(key, 0) + 1
            obs, _ = env.reset()
    return ends


def _check_random_steps(n, bounds, *, integrator="fast", seed=0):
    # default bounds: episodes end when a joint leaves its range (after ~0.5 s); relaxed bounds: 60 s
    # episodes of full random torques, joint rates up to ~40 rad/s, through closure singularities
    env = DualArmDetumbleEnv(integrator=integrator, tumble_noise=0.2, **(_RELAXED if bounds == "relaxed" else {}))
    ends = _random_steps(env, n, seed=seed)
    assert set(ends) <= {"joint_range", "joint_rate", "truncated"}, ends  # no warning, weld or non-finite end
    if bounds == "relaxed":
        assert ends == {"truncated": n // 600}
    else:
        assert sum(ends.values()) > n // 20


@pytest.mark.parametrize("bounds", ["default", "relaxed"])
def test_2000_random_steps_stay_finite_and_warning_free(bounds):
    _check_random_steps(2000, bounds)


@pytest.mark.slow
@pytest.mark.parametrize("bounds", ["default", "relaxed"])
def test_10000_random_steps_stay_finite_and_warning_free(bounds):
    _check_random_steps(10_000, bounds)


@pytest.mark.slow
def test_10000_random_steps_default_integrator():
    _check_random_steps(10_000, "relaxed", integrator="default", seed=1)


def _baselines(env):
    ref, steps_ref, info_ref, term_ref = _episode(env, ReferencePolicy(env))
    zero, *_ = _episode(env, lambda obs: np.zeros(8, np.float32))
    env.action_space.seed(0)
    rand, *_ = _episode(env, lambda obs: env.action_space.sample())
    return ref, zero, rand, steps_ref, info_ref, term_ref


def test_reference_policy_beats_zero_and_random_actions():
    env = _fast()
    ref, zero, rand, steps, info, term = _baselines(env)
    assert not term and steps == 600 and info["termination_reason"] == ""
    assert info["transverse_fraction"] < 1e-4  # the plan's goal (J < 1e-8) reached in MuJoCo
    assert ref > 0.9 and ref > zero and ref > rand, (ref, zero, rand)
    assert info["weld_pos"] < 1e-7 and info["weld_rot"] < 1e-5  # the fast integrator's documented residuals


def test_residual_zero_action_reproduces_reference_policy():
    torque = _fast()
    residual = _fast(action_mode="residual")
    policy = ReferencePolicy(torque)
    assert np.array_equal(ReferencePolicy(residual)(residual.reset(seed=0)[0]), np.zeros(8, np.float32))
    obs_t, _ = torque.reset(seed=0)
    residual.reset(seed=0)
    policy.reset()
    for _ in range(100):
        obs_t, r_t, *_ = torque.step(policy(obs_t))
        obs_r, r_r, term, _, _ = residual.step(np.zeros(8, np.float32))
        assert not term
    # equal up to the float32 rounding of the policy's normalized action
    np.testing.assert_allclose(obs_r, obs_t, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_reference_policy_default_integrator():
    ref, zero, rand, steps, info, term = _baselines(DualArmDetumbleEnv())
    assert not term and steps == 600 and info["transverse_fraction"] < 1e-4
    assert ref > zero and ref > rand
    assert info["weld_pos"] < 1e-9 and info["weld_rot"] < 1e-6


@pytest.mark.slow
def test_reference_policy_case2():
    # Case 2 needs a short control period and the case's whole torque limit (class docstring)
    env = _fast(case="case2", control_dt=0.02, torque_limit=250.0)
    ref, steps, info, term = _episode(env, ReferencePolicy(env))
    assert not term and steps == 3000 and info["transverse_fraction"] < 1e-4 and ref > 0.9


# --- issue 17: presets, conventions --------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["default", "fast", "analytic"])
def test_check_env_passes_in_every_preset(integrator):
    env = DualArmDetumbleEnv(integrator=integrator, render_mode="rgb_array", width=32, height=24)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught if "infinity" not in str(w.message) and "spec" not in str(w.message)] == []
    assert env.metadata["render_fps"] == round(1.0 / env.dt) == 10 and env.dt == pytest.approx(env.control_dt)
    env.close()


def test_render_fps_follows_control_dt():
    env = _fast(control_dt=0.02)
    assert env.metadata["render_fps"] == 50 == round(1.0 / env.dt)


def test_stable_baselines3_check_env():
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3.check_env(_fast(), warn=False)


def test_is_success_at_episode_end():
    from envs.task import SUCCESS_THRESHOLD

    assert SUCCESS_THRESHOLD == 1e-4 and "SUCCESS_THRESHOLD`` = 1e-4" in DualArmDetumbleEnv.__doc__
    env = _fast()
    env.reset(seed=0)
    _, _, term, trunc, info = env.step(np.zeros(8, np.float32))
    assert not (term or trunc) and "is_success" not in info
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.ones(8, np.float32))
        if term or trunc:
            break
    assert term and info["is_success"] is False


def test_analytic_preset_follows_mujoco():
    """The single env's "analytic" preset against the "fast" MuJoCo preset: 1 s of smooth actions."""
    wide = dict(range_margin=1.0)  # H9 leaves its case range at 0.5 s; the comparison runs on (no step after the end)
    a, m = DualArmDetumbleEnv(integrator="analytic", **wide), _fast(**wide)
    oa, _ = a.reset(seed=0)
    om, _ = m.reset(seed=0)
    for k in range(10):
        act = (0.3 * np.sin(0.4 * k + np.arange(8))).astype(np.float32)
        oa, ra, *_ = a.step(act)
        om, rm, *_ = m.step(act)
    assert np.abs(oa[3:17] - om[3:17]).max() < 1e-3 and ra == pytest.approx(rm, abs=1e-4)
    assert a.plant.weld_residual()[0] < 1e-9  # MuJoCo shows the projected, closed state


# --- issue 20: the case's joint-torque limit, saturation, the plan's family ----------------------------


def _limited(case, limit: float):
    """The case with every joint limited to ``limit`` N m (same name and digest: its shipped plan still fits)."""
    import dataclasses

    return dataclasses.replace(case, limits={"joint_torque_nm": float(limit)})


def test_action_scale_above_the_case_limit_raises(case1):
    low = _limited(case1, 5.0)
    with pytest.raises(ValueError, match=r"exceeds the case's joint-torque limit \[5.0, .*H2"):
        DualArmDetumbleEnv(case=low)  # the default scale, 10 N m
    env = DualArmDetumbleEnv(case=low, torque_limit=5.0, integrator="analytic")
    assert np.all(env.task.joint_limit == 5.0) and np.all(env.plant.torque_limit() == 5.0)
    assert np.all(DualArmDetumbleEnv(integrator="analytic").plant.torque_limit() == 250.0)  # the packaged cases' default


def test_task_limit_torque_rule(case1):
    env = DualArmDetumbleEnv(case=_limited(case1, 2.0), torque_limit=1.5, integrator="analytic")
    cmd = np.array([[-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 2.5, np.nan]])
    tau, sat = env.task.limit_torque(cmd)
    np.testing.assert_array_equal(tau[0, :7], [-2.0, -2.0, -1.0, 0.0, 1.0, 2.0, 2.0])
    assert sat[0].tolist() == [True, False, False, False, False, False, True, False] and np.isnan(tau[0, 7])


@pytest.mark.parametrize("integrator", ["fast", "analytic"])
def test_residual_torque_is_clipped_at_the_case_limit(case1, integrator):
    """Scale = limit = 2 N m and a = 1: the command u_CT + 2 passes the limit wherever u_CT > 0, and saturates there.

    The tumble noise puts the start off the plan, so u_CT(0) is not zero (on the plan it is, u(0) = 0).
    """
    lim = 2.0
    opts = dict(torque_limit=lim, action_mode="residual", integrator=integrator, tumble_noise=0.3)
    env = DualArmDetumbleEnv(case=_limited(case1, lim), **opts)
    free = DualArmDetumbleEnv(case=case1, **opts)
    env.reset(seed=0)
    free.reset(seed=0)
    _, r, _, _, info = env.step(np.ones(8, np.float32))
    _, _, _, _, info_free = free.step(np.ones(8, np.float32))  # 250 N m: the same command, not clipped
    cmd = info_free["torque"]
    assert not info_free["saturated"].any() and info["saturated"].dtype == bool
    np.testing.assert_array_equal(info["saturated"], np.abs(cmd) > lim)
    assert info["saturated"].any()
    np.testing.assert_allclose(info["torque"], np.clip(cmd, -lim, lim), rtol=0, atol=1e-12)
    assert r == pytest.approx(info["reward_progress"] + info["reward_ctrl"] + info["reward_termination"], abs=1e-15)
    assert info["reward_ctrl"] == pytest.approx(-1e-3 * 0.1 * np.sum((info["torque"] / lim) ** 2), rel=1e-12)
    if integrator == "fast":  # MuJoCo applied the clipped torques (its forcerange agrees)
        applied = env.plant.joint_actuator_torques()[case1.selected]
        np.testing.assert_allclose(applied, info["torque"], rtol=0, atol=1e-9)


def test_torque_mode_never_saturates_at_full_action(case1):
    env = DualArmDetumbleEnv(case=_limited(case1, 3.0), torque_limit=3.0, integrator="analytic")
    env.reset(seed=0)
    _, _, _, _, info = env.step(-np.ones(8, np.float32))
    assert not info["saturated"].any() and np.all(info["torque"] == -3.0)


def test_plan_of_another_family_is_refused(model, case1):
    import dataclasses

    from envs.reference import plan_for
    from mjdetumble.planning.plan_file import shipped_plan_path
    from mjdetumble.planning.problem import load_plan

    plan = load_plan(shipped_plan_path("case1"), case=case1, model=model)
    assert plan_for(case1, model, plan) is plan
    rest = dataclasses.replace(case1, trajectory={"start": "rest", "start_term_s": 12.0})  # same digest, other family
    for given in (plan, shipped_plan_path("case1")):
        with pytest.raises(PlanError, match="another trajectory family"):
            plan_for(rest, model, given)
    with pytest.raises(PlanError, match="another trajectory family"):
        DualArmDetumbleEnv(case=rest, plan=plan, action_mode="residual", integrator="analytic")
