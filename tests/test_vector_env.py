"""The batched DualArmDetumble-v0 (issue 17): make_vec in three modes, single-env equivalence, autoreset, fidelity."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv

import envs
from envs.detumble import DualArmDetumbleEnv
from envs.reference import BatchPlanTracker, PlanTracker
from envs.vector import DualArmDetumbleVectorEnv

_RELAXED = dict(range_margin=1e6, remaining_range=1e6, rate_limit=1e6)  # only physics can end an episode


def _smooth(k: int, n: int = 1) -> np.ndarray:
    """The prototype's smooth actions a_k,j = 0.3 sin(0.4 k + j), as (n, 8) float32."""
    return np.tile(0.3 * np.sin(0.4 * k + np.arange(8)), (n, 1)).astype(np.float32)


def test_batched_env_does_not_load_mujoco():
    import subprocess
    import sys

    code = ("import sys, gymnasium as gym, envs; v = gym.make_vec('DualArmDetumble-v0', num_envs=2); v.reset(seed=0); "
            "v.step(v.action_space.sample()); sys.exit(1 if 'mujoco' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_make_vec_vector_entry_point_is_native():
    spec = gym.spec(envs.ENV_ID)
    assert spec.vector_entry_point == "envs.vector:DualArmDetumbleVectorEnv" and spec.max_episode_steps is None
    venv = gym.make_vec(envs.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", tumble_noise=0.1)
    assert isinstance(venv, VectorEnv) and isinstance(venv, DualArmDetumbleVectorEnv) and venv.num_envs == 3
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    single = DualArmDetumbleEnv(integrator="fast")
    assert venv.single_action_space == single.action_space and venv.single_observation_space == single.observation_space
    assert venv.action_space.shape == (3, 8) and venv.observation_space.shape == (3, 33)
    assert venv.observation_layout == single.observation_layout
    assert type(gym.make_vec(envs.ENV_ID, num_envs=2)) is DualArmDetumbleVectorEnv  # the default mode
    obs, info = venv.reset(seed=0)
    assert obs in venv.observation_space and obs.dtype == np.float64
    assert all(info["_" + k].all() for k in ("time", "transverse_fraction", "momentum_angle", "weld_pos", "weld_rot"))


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_sync_and_async_on_mujoco(mode):
    venv = gym.make_vec(envs.ENV_ID, num_envs=2, vectorization_mode=mode, integrator="fast", tumble_noise=0.2)
    try:
        obs, _ = venv.reset(seed=5)
        ref = DualArmDetumbleEnv(integrator="fast", tumble_noise=0.2)
        for i in range(2):
            np.testing.assert_array_equal(obs[i], ref.reset(seed=5 + i)[0])
        obs, rew, term, trunc, info = venv.step(np.zeros((2, 8), np.float32))
        assert obs.shape == (2, 33) and rew.shape == (2,) and not term.any() and info["_reward_ctrl"].all()
    finally:
        venv.close()


def test_reset_seed_i_matches_single_env_seed():
    venv = DualArmDetumbleVectorEnv(4, tumble_noise=0.3)
    single = DualArmDetumbleEnv(integrator="fast", tumble_noise=0.3)
    obs, info = venv.reset(seed=10)
    for i in range(4):
        o, inf = single.reset(seed=10 + i)
        np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-12)
        assert info["transverse_fraction"][i] == pytest.approx(inf["transverse_fraction"], abs=1e-12)
    assert not np.allclose(obs[0], obs[1])
    again, _ = venv.reset(seed=10)
    np.testing.assert_array_equal(again, obs)
    masked, info = venv.reset(options={"reset_mask": np.array([False, True, False, False])})
    assert info["_time"].tolist() == [False, True, False, False]
    with pytest.raises(ValueError, match="no reset options"):
        venv.reset(options={"state": 1})


@pytest.mark.parametrize("action_mode", ["torque", "residual"])
def test_env0_matches_the_analytic_single_env(action_mode):
    venv = DualArmDetumbleVectorEnv(3, tumble_noise=0.2, action_mode=action_mode)
    single = DualArmDetumbleEnv(integrator="analytic", tumble_noise=0.2, action_mode=action_mode)
    ov, _ = venv.reset(seed=4)
    os_, _ = single.reset(seed=4)
    for k in range(12):
        ov, rv, tv, _, iv = venv.step(0.05 * _smooth(k, 3))
        os_, rs, ts, _, is_ = single.step(0.05 * _smooth(k)[0])
        np.testing.assert_allclose(ov[0], os_, rtol=0, atol=1e-9)
        assert rv[0] == pytest.approx(rs, abs=1e-9) and tv[0] == ts
        np.testing.assert_allclose(iv["torque"][0], is_["torque"], rtol=1e-9, atol=1e-9)


def test_batch_tracker_matches_single_tracker(model, case1):
    from envs.reference import plan_for

    single = PlanTracker(case1, model, plan_for(case1, model), hold="predictive")
    batch = BatchPlanTracker(PlanTracker(case1, model, plan_for(case1, model), hold="predictive"), 2)
    venv = DualArmDetumbleVectorEnv(2)
    venv.reset(seed=0)
    s = venv._s
    for t in (0.0, 0.1, 0.2, 59.95, 60.0, 60.1):
        u = batch.torque(np.arange(2), s.theta, s.nu, np.full(2, t), 0.1)
        np.testing.assert_allclose(u[0], single.torque(s.theta[0], s.nu[0], t, 0.1), rtol=1e-10, atol=1e-9)


def test_reward_terms_info_masks_and_autoreset():
    venv = DualArmDetumbleVectorEnv(6, tumble_noise=0.2)
    venv.action_space.seed(1)
    obs, _ = venv.reset(seed=1)
    first = obs.copy()
    ended_before = np.zeros(6, bool)
    seen_reset = False
    for _ in range(25):
        obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
        stepped = info["_reward_progress"]
        assert np.array_equal(stepped, ~ended_before)  # the envs that ended last call are reset, not stepped
        total = info["reward_progress"] + info["reward_ctrl"] + info["reward_termination"]
        np.testing.assert_array_equal(rew[stepped], total[stepped])
        assert np.all(rew[~stepped] == 0) and not (term | trunc)[~stepped].any()
        if ended_before.any():
            seen_reset = True
            idx = np.flatnonzero(ended_before)
            assert np.all(obs[idx, 31] == 60.0)  # a fresh start: the whole episode left
        ended = term | trunc
        if ended.any():
            assert np.array_equal(info["_is_success"], ended) and not info["is_success"][term].any()
            assert all(r.startswith("joint_range") for r in info["termination_reason"][term])
        assert np.all(np.isfinite(obs)) and obs in venv.observation_space
        ended_before = ended
    assert seen_reset and not np.array_equal(obs, first)


def test_diverging_env_terminates_alone():
    venv = DualArmDetumbleVectorEnv(3, **_RELAXED)
    obs, _ = venv.reset(seed=0)
    venv._s.nu[1, 10] = np.nan  # a state gone bad in env 1 only
    obs2, rew, term, trunc, info = venv.step(np.zeros((3, 8), np.float32))
    assert term.tolist() == [False, True, False] and info["termination_reason"][1] == "non_finite"
    assert np.all(np.isfinite(obs2)) and info["reward_progress"][1] == 0.0
    np.testing.assert_array_equal(obs2[1], obs[1])  # its last finite observation is kept
    obs3, rew, term, *_ = venv.step(np.zeros((3, 8), np.float32))  # env 1 autoresets, the others go on
    np.testing.assert_array_equal(obs3[1], obs[1])
    assert not term.any() and obs3[0, 31] == pytest.approx(59.8)


def test_bad_actions_and_options_raise():
    venv = DualArmDetumbleVectorEnv(2)
    venv.reset(seed=0)
    for bad, match in ((np.zeros((2, 7)), r"shape \(2, 8\)"), (np.full((2, 8), 1.5), r"outside \[-1, 1\]"),
                       (np.full((2, 8), np.nan), "non-finite")):
        with pytest.raises(ValueError, match=match):
            venv.step(bad)
    with pytest.raises(ValueError, match="unknown integrator"):
        DualArmDetumbleVectorEnv(2, integrator="fast")
    with pytest.raises(ValueError, match="render_mode"):
        DualArmDetumbleVectorEnv(2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="coast must be"):
        DualArmDetumbleVectorEnv(2, coast=-1.0)
    # issue 16 item 5: the same array and noise checks as the single env (envs.task), and a bool is not a count
    for kwargs, match in ((dict(torque_limit=np.ones(3)), r"got shape \(3,\)"), (dict(torque_limit=False), "got bool"),
                          (dict(torque_limit=np.inf), "positive and finite"), (dict(tumble_noise=5.0), "at most 1"),
                          (dict(num_envs=True), "num_envs must be a positive int")):
        with pytest.raises(ValueError, match=match):
            DualArmDetumbleVectorEnv(**{"num_envs": 2, **kwargs})


def test_fidelity_against_mujoco_default_integrator():
    """Issue 17 item 3: env 0 vs the MuJoCo env (default integrator), same seed, same smooth actions, 2 s."""
    venv = DualArmDetumbleVectorEnv(2, **_RELAXED)
    mj = DualArmDetumbleEnv(**_RELAXED)
    ov, _ = venv.reset(seed=0)
    om, _ = mj.reset(seed=0)
    lay = mj.observation_layout
    worst_angle = worst_rate = 0.0
    for k in range(20):
        ov, rv, _, _, iv = venv.step(_smooth(k, 2))
        om, rm, *_ = mj.step(_smooth(k)[0])
        worst_angle = max(worst_angle, np.abs(ov[0, lay["joint_angles"]] - om[lay["joint_angles"]]).max())
        w = om[lay["base_omega"]]
        worst_rate = max(worst_rate, np.linalg.norm(ov[0, lay["base_omega"]] - w) / np.linalg.norm(w))
        assert iv["closure_drift"][0] < 1e-6 and iv["momentum_drift"][0] < 1e-3 and iv["weld_pos"][0] < 1e-12
    assert worst_angle <= 1e-3 and worst_rate <= 0.01, (worst_angle, worst_rate)


@pytest.mark.slow
def test_reference_episode_matches_mujoco():
    from envs.reference import ReferencePolicy

    venv = DualArmDetumbleVectorEnv(1)
    policy = ReferencePolicy(DualArmDetumbleEnv(integrator="analytic"))
    obs, _ = venv.reset(seed=0)
    total, drift, closure = 0.0, 0.0, 0.0
    while True:
        obs, r, term, trunc, info = venv.step(policy(obs[0])[None])
        total += r[0]
        drift, closure = max(drift, info["momentum_drift"][0]), max(closure, info["closure_drift"][0])
        if term[0] or trunc[0]:
            break
    assert trunc[0] and info["is_success"][0] and info["transverse_fraction"][0] < 1e-4
    assert total == pytest.approx(0.9473, abs=2e-3)  # the MuJoCo env's +0.94727 (scripts/env_demo.py, docs/env.md)
    assert drift < 1e-6 and closure < 1e-6


# --- issue 20: the case's joint-torque limit, the single env's rule ------------------------------------


def _limited(case, limit: float):
    import dataclasses

    return dataclasses.replace(case, limits={"joint_torque_nm": float(limit)})


def test_action_scale_above_the_case_limit_raises(case1):
    with pytest.raises(ValueError, match="exceeds the case's joint-torque limit"):
        DualArmDetumbleVectorEnv(2, case=_limited(case1, 5.0))
    assert np.all(DualArmDetumbleVectorEnv(2).task.joint_limit == 250.0)


def test_clip_and_saturation_match_the_single_env(case1):
    """Residual mode at scale = limit = 2 N m, a = 1: env 0 clips and saturates as the single analytic env."""
    opts = dict(case=_limited(case1, 2.0), torque_limit=2.0, action_mode="residual", tumble_noise=0.3)
    venv = DualArmDetumbleVectorEnv(3, **opts)
    single = DualArmDetumbleEnv(integrator="analytic", **opts)
    venv.reset(seed=0)
    single.reset(seed=0)
    for _ in range(3):
        ov, rv, _, _, iv = venv.step(np.ones((3, 8), np.float32))
        os_, rs, _, _, is_ = single.step(np.ones(8, np.float32))
        np.testing.assert_array_equal(iv["saturated"][0], is_["saturated"])
        np.testing.assert_allclose(iv["torque"][0], is_["torque"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(ov[0], os_, rtol=0, atol=1e-9)
        assert rv[0] == pytest.approx(rs, abs=1e-9)
    assert iv["_saturated"].all() and iv["saturated"].any() and np.all(np.abs(iv["torque"]) <= 2.0)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_masked_reset_measures_only_the_reset_envs_with_the_same_numbers(backend):
    """Issue 29 item 2: a reset of some envs (the SB3 adapter's same-step reset) measures those alone, to the same bits."""
    from mjdetumble.analytic import batched

    was = batched.backend()
    batched.set_backend(backend)
    try:
        venv = DualArmDetumbleVectorEnv(5, tumble_noise=0.2, **_RELAXED)
        venv.reset(seed=3)
        for k in range(3):
            venv.step(_smooth(k, 5))
        mask = np.array([True, False, True, False, False])
        obs, info = venv.reset(options={"reset_mask": mask})
        partial = {k: v.copy() for k, v in venv._diag.items()}
        L_partial = venv._L_world.copy()
        full, L_full = venv._measure()  # every env measured again
        for k in full:
            np.testing.assert_array_equal(partial[k], full[k], err_msg=k)
        np.testing.assert_array_equal(L_partial, L_full)
        np.testing.assert_array_equal(venv._L0[mask], L_full[mask])
        assert np.array_equal(info["_transverse_fraction"], mask)
    finally:
        batched.set_backend(was)
