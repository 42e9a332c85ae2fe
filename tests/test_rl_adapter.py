"""The learning baseline's adapter, plants and evaluation (issue 18): numpy only, no RL library needed.

The tests that train or load a policy need Stable-Baselines3 (``pip install -e '.[rl]'``) and skip without it.
"""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from envs.sb3 import ObservationScaler, SameStepVecEnv
from mjdetumble.model.params import load_model
from mjdetumble.studies.learning import evaluate as ev
from mjdetumble.studies.learning.plants import TRAIN_TRIAL0, batched_envs, plant_models, set_batched_plant
from mjdetumble.studies.robustness.draws import trial_seed
from mjdetumble.studies.tracking import plant_model_for

ID = "DualArmDetumble-v0"
HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None
needs_sb3 = pytest.mark.skipif(not HAS_SB3, reason="Stable-Baselines3 is not installed (pip install -e '.[rl]')")


def _vec(n, **kw):
    return gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def test_same_step_reset_and_episode_stats():
    v = _vec(3)
    start, _ = _vec(1).reset(seed=0)
    core = SameStepVecEnv([v])
    core.seed(0)
    obs = core.reset()
    assert obs.shape == (3, 33) and obs.dtype == np.float32
    rng = np.random.default_rng(0)
    total = np.zeros(3)
    ended = 0
    for _ in range(12):  # random torques: H9 leaves its range within a few steps
        obs, rew, done, infos = core.step(rng.uniform(-1, 1, (3, 8)))
        total += rew
        for i in np.flatnonzero(done):
            d = infos[i]
            ended += 1
            assert d["episode"]["r"] == pytest.approx(total[i])
            assert d["terminal_observation"].shape == (33,)
            assert not np.allclose(d["terminal_observation"], obs[i])
            np.testing.assert_allclose(obs[i], start[0], rtol=0, atol=1e-6)  # reset in this call: the start state
            assert d["termination_reason"].startswith("joint_")
            assert d["TimeLimit.truncated"] is False
            total[i] = 0.0
        assert not v.unwrapped._autoreset.any()  # never a step whose action is ignored
    assert ended >= 3


def test_concatenated_plants_scale_and_reward_scale():
    model = load_model()
    vs = batched_envs(5, error=0.03, groups=2, seed=0, action_mode="residual")
    assert [v.num_envs for v in vs] == [3, 2]
    assert not np.array_equal(vs[0].unwrapped.model.mass, model.mass)
    assert not np.array_equal(vs[0].unwrapped.model.mass, vs[1].unwrapped.model.mass)
    sc = ObservationScaler.for_task(vs[0].unwrapped.task, float(np.linalg.norm(vs[0].unwrapped.state0.base_omega)))
    back = ObservationScaler.from_json(sc.to_json())
    np.testing.assert_array_equal(back.scale, sc.scale)
    np.testing.assert_array_equal(back.center, sc.center)
    core = SameStepVecEnv(vs, scaler=sc, reward_scale=10.0)
    core.seed(3)
    obs = core.reset()
    assert obs.shape == (5, 33) and np.all(np.abs(obs) <= 1.5)
    _, rew, done, _ = core.step(np.zeros((5, 8)))
    raw = [v.step(np.zeros((v.num_envs, 8)))[1] for v in (_plant_vec(vs[0]), _plant_vec(vs[1], n=2))]
    np.testing.assert_allclose(rew, 10.0 * np.concatenate(raw), rtol=1e-5, atol=1e-9)
    assert not done.any()


def _plant_vec(like, n=3):
    v = _vec(n, action_mode="residual")
    set_batched_plant(v, like.unwrapped.model)
    v.reset(seed=3 if n == 3 else 6)
    return v


def test_plants_are_the_robustness_plants_and_training_plants_differ():
    model = load_model()
    held = plant_models(0.03, range(2), seed=0, model=model)
    for k, m in enumerate(held):
        ref = plant_model_for(model, inertia_error=0.03, seed=trial_seed(0, 0.03, k))
        np.testing.assert_array_equal(m.inertia, ref.inertia)
        np.testing.assert_array_equal(m.mass, ref.mass)
    train = [v.unwrapped.model for v in batched_envs(2, error=0.03, groups=2, seed=0)]
    np.testing.assert_array_equal(train[0].mass, plant_models(0.03, [TRAIN_TRIAL0], model=model)[0].mass)
    assert all(not np.array_equal(t.mass, h.mass) for t in train for h in held)
    assert batched_envs(4, error=0.0, groups=8, seed=0)[0].num_envs == 4


def test_perturbed_plant_changes_the_physics_not_the_tracker():
    a, b = _vec(1, action_mode="residual"), _vec(1, action_mode="residual")
    set_batched_plant(b, plant_models(0.03, [0])[0])
    oa, ob = a.reset(seed=0)[0], b.reset(seed=0)[0]
    np.testing.assert_array_equal(oa[:, :31], ob[:, :31])  # same start (kinematic); the momentum angle sees the inertia
    for _ in range(3):
        oa, ra = a.step(np.zeros((1, 8)))[:2]
        ob, rb = b.step(np.zeros((1, 8)))[:2]
    assert 1e-9 < np.abs(oa - ob).max() < 0.1


def test_zero_policy_episode_and_summary_on_mujoco():
    env = ev.make_env(integrator="fast")
    try:
        e = ev.episode(env, ev.zero_policy(env), 0)
    finally:
        env.close()
    assert e["termination_reason"].startswith("joint_range") and e["steps"] < 30 and e["return"] < -0.8
    s = ev.summary([e, {**e, "return": e["return"] + 1.0}])
    assert s["return"] == pytest.approx(e["return"] + 0.5) and s["return_std"] == pytest.approx(0.5)


@needs_sb3
def test_sb3_vec_env_trains_saves_and_loads(tmp_path):
    from envs.sb3 import to_sb3
    from mjdetumble.studies.learning import policy as pol
    from mjdetumble.studies.learning.train import TrainConfig, _model, scaler_for

    cfg = TrainConfig(steps=64, num_envs=4, eval_every=10**9, rollout=32)
    v = _vec(4)
    sc = scaler_for(cfg, v)
    vec = to_sb3(SameStepVecEnv([v], scaler=sc))
    vec.seed(0)
    model = _model(cfg, vec)
    model.learn(total_timesteps=128)
    assert model.num_timesteps >= 128
    pol.save(model, sc, {"algo": "ppo", "env_options": cfg.env_options}, tmp_path)
    p = pol.load(tmp_path)
    obs = v.reset(seed=0)[0][0]
    a = p(obs)
    assert a.shape == (8,) and np.all(np.abs(a) <= 1)
    np.testing.assert_array_equal(a, pol.LearnedPolicy(model, sc, {})(obs))
    with pytest.raises(FileNotFoundError):
        pol.load(tmp_path / "nothing")


def test_sim_to_sim_gap_of_zero_action_is_small():
    from mjdetumble.studies.learning.job import batched_return

    zero = lambda obs: np.zeros((np.atleast_2d(obs).shape[0], 8), np.float32)  # noqa: E731
    bat = batched_return(zero, [0], [None], {"case": "case1", "action_mode": "torque", "tumble_noise": 0.0})
    mj = ev.evaluate(ev.zero_policy, [0], integrator="default")
    assert bat["return"] == pytest.approx(mj["return"], abs=0.01) and bat["return"] < -0.9


def test_learning_curve_and_study(tmp_path):
    import json

    from mjdetumble.studies.learning.study import collect

    res = {"algo": "ppo", "mode": "torque", "env_options": {"case": "case1"}, "env_steps": 200, "wall_s": 1.0,
           "eval_return": -0.1, "eval_return_std": 0.0, "final_transverse_fraction": 0.1, "zero_return": -0.94,
           "random_return": -0.88, "reference_return": 0.95, "config": {"train_penalty": 3.0},
           "curve": {"train": [[100, -0.5, 10, 3], [200, -0.2, 20, 2]], "eval": [[0, -0.9, 0.0, 0.9], [200, -0.1, 0.0, 0.1]]},
           "eval_episodes": [{"return": -0.1, "steps": 20, "final_transverse_fraction": 0.1, "termination_reason": "x",
                              "is_success": False}]}
    (tmp_path / "r.json").write_text(json.dumps(res))
    study = collect({"a": tmp_path / "r.json"}, json_path=tmp_path / "s.json", figures=tmp_path / "fig")
    assert (tmp_path / "fig" / "a.png").read_bytes()[:4] == b"\x89PNG"
    assert "eval_episodes" not in study["runs"]["a"] and study["runs"]["a"]["episodes"][0]["steps"] == 20
    assert json.loads((tmp_path / "s.json").read_text())["runs"]["a"]["algo"] == "ppo"
