"""Speed of DualArmDetumble-v0: environment steps per second of wall time."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np


def steps_per_second(env, *, steps: int = 200, policy: Callable[[np.ndarray], np.ndarray] | None = None, seed: int = 0) -> dict:
    """Time ``steps`` env steps (resetting whenever an episode ends), excluding the first reset.

    Args:
        env: a DualArmDetumble-v0 environment (wrapped or not).
        steps: number of steps to time.
        policy: observation -> action; default zero action.
        seed: seed of the first reset.

    Returns:
        dict with steps_per_s (env steps per wall second), sim_s_per_wall_s (simulated seconds per wall
        second), steps, episodes (resets inside the timed loop), wall_s.
    """
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    zero = np.zeros(env.action_space.shape, env.action_space.dtype)
    episodes = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        a = zero if policy is None else policy(obs)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            episodes += 1
            obs, _ = env.reset()
            if hasattr(policy, "reset"):
                policy.reset()
    wall = time.perf_counter() - t0
    dt = env.unwrapped.control_dt
    return {
        "steps_per_s": steps / wall, "sim_s_per_wall_s": steps * dt / wall, "steps": steps, "episodes": episodes, "wall_s": wall,
    }


def vector_steps_per_second(venv, *, steps: int = 20, seed: int = 0) -> dict:
    """Time ``steps`` calls of ``venv.step`` under random actions (autoresets included), after one untimed step.

    Args:
        venv: a ``gymnasium.vector.VectorEnv`` of DualArmDetumble-v0 (native, sync or async).
        steps: batched steps to time; N env steps each.
        seed: seed of the reset and of the action sampler.

    Returns:
        dict with steps_per_s (env steps per wall second, all N envs), num_envs, steps (env steps timed),
        episode_ends (terminations plus truncations), wall_s.
    """
    venv.action_space.seed(seed)
    venv.reset(seed=seed)
    venv.step(venv.action_space.sample())  # warm-up (a compiled kernel's first call loads or compiles it)
    venv.reset(seed=seed)
    actions = [venv.action_space.sample() for _ in range(steps)]
    ends = 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = venv.step(a)
        ends += int(np.sum(term | trunc))
    wall = time.perf_counter() - t0
    n = venv.num_envs * steps
    return {"steps_per_s": n / wall, "num_envs": venv.num_envs, "steps": n, "episode_ends": ends, "wall_s": wall}


def adapter_steps_per_second(venv, *, steps: int = 20, seed: int = 0) -> dict:
    """``vector_steps_per_second`` through the SB3 adapter (``envs.sb3.SameStepVecEnv``: same-step resets), same actions.

    Returns:
        dict with steps_per_s, num_envs, steps, episode_ends, wall_s.
    """
    from envs.sb3 import SameStepVecEnv

    venv.action_space.seed(seed)
    core = SameStepVecEnv([venv])
    core.seed(seed)
    core.reset()
    core.step(venv.action_space.sample())  # warm-up
    core.reset()
    actions = [venv.action_space.sample() for _ in range(steps)]
    ends = 0
    t0 = time.perf_counter()
    for a in actions:
        _, _, done, _ = core.step(a)
        ends += int(np.sum(done))
    wall = time.perf_counter() - t0
    n = venv.num_envs * steps
    return {"steps_per_s": n / wall, "num_envs": venv.num_envs, "steps": n, "episode_ends": ends, "wall_s": wall}


__all__ = ["adapter_steps_per_second", "steps_per_second", "vector_steps_per_second"]
