"""Seeded episodes of a policy on the MuJoCo env (or any single env), and the zero / random / reference baselines."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the id)
from envs.task import env_id
from mjdetumble.model.params import Model
from mjdetumble.studies.learning.plants import set_mujoco_plant

Policy = Callable[[np.ndarray], np.ndarray]  # observation (33,) -> action (8,)


def episode(env, policy: Policy, seed: int, *, frames: list | None = None) -> dict:
    """One episode from ``reset(seed=seed)``: return, length, final f, success, termination reason."""
    obs, _ = env.reset(seed=seed)
    ret, n, info = 0.0, 0, {}
    if frames is not None:
        frames.append(env.render())
    while True:
        obs, r, term, trunc, info = env.step(np.asarray(policy(obs), np.float32))
        ret += float(r)
        n += 1
        if frames is not None:
            frames.append(env.render())
        if term or trunc:
            break
    return {"return": ret, "steps": n, "final_transverse_fraction": float(info["transverse_fraction"]),
            "is_success": bool(info.get("is_success", False)), "termination_reason": str(info.get("termination_reason", ""))}


def summary(episodes: Sequence[dict]) -> dict:
    """Mean / std of the returns and final f over episodes, with the episodes."""
    r = np.array([e["return"] for e in episodes])
    f = np.array([e["final_transverse_fraction"] for e in episodes])
    return {"return": float(r.mean()), "return_std": float(r.std()), "final_transverse_fraction": float(np.median(f)),
            "final_transverse_fraction_max": float(f.max()), "steps": float(np.mean([e["steps"] for e in episodes])),
            "success_rate": float(np.mean([e["is_success"] for e in episodes])), "episodes": list(episodes)}


def make_env(*, integrator: str = "default", plant_model: Model | None = None, render: bool = False, **options):
    """The single MuJoCo env (``gym.make``), its plant perturbed to ``plant_model`` if given."""
    env = gym.make(env_id(options), integrator=integrator, render_mode="rgb_array" if render else None, **options)
    if plant_model is not None:
        set_mujoco_plant(env, plant_model)
    return env


def evaluate(policy_for: Callable[[object], Policy], seeds: Sequence[int], *, plants: Sequence[Model | None] = (None,),
             integrator: str = "default", **options) -> dict:
    """Episodes of ``policy_for(env)`` on the MuJoCo env, one per seed, cycling through ``plants``.

    Args:
        policy_for: builds the policy for an env (e.g. ``lambda env: ReferencePolicy(env)``).
        seeds: reset seeds, one episode each.
        plants: plant models (None: the scene's); episode j runs on ``plants[j % len(plants)]``.
        integrator: the MuJoCo preset.
        **options: env options (case, action_mode, tumble_noise, ...).
    """
    eps = []
    for j, s in enumerate(seeds):
        env = make_env(integrator=integrator, plant_model=plants[j % len(plants)], **options)
        try:
            eps.append(episode(env, policy_for(env), int(s)))
        finally:
            env.close()
    return summary(eps)


def zero_policy(env) -> Policy:
    """All-zero actions (in the residual mode: the reference tracker alone)."""
    n = env.action_space.shape[0]
    return lambda obs: np.zeros(n, np.float32)


def random_policy(seed: int) -> Callable[[object], Policy]:
    """Uniform random actions from the action space, seeded."""
    def build(env) -> Policy:
        env.action_space.seed(seed)
        return lambda obs: env.action_space.sample()

    return build


def reference_policy(env) -> Policy:
    """The shipped plan tracked by the paper's computed-torque law (torque mode); zero residual in the residual mode."""
    if env.unwrapped.action_mode == "residual":
        return zero_policy(env)
    from envs.reference import ReferencePolicy

    return ReferencePolicy(env)


def baselines(seeds: Sequence[int], *, plants: Sequence[Model | None] = (None,), integrator: str = "default",
              **options) -> dict[str, dict]:
    """The zero, random and reference policies' summaries over the same episodes."""
    zero = evaluate(zero_policy, seeds, plants=plants, integrator=integrator, **options)
    residual = options.get("action_mode") == "residual"  # there the reference is the zero residual: run it once
    return {"zero": zero, "random": evaluate(random_policy(0), seeds, plants=plants, integrator=integrator, **options),
            "reference": zero if residual else evaluate(reference_policy, seeds, plants=plants, integrator=integrator, **options)}


__all__ = ["Policy", "episode", "summary", "make_env", "evaluate", "zero_policy", "random_policy", "reference_policy",
           "baselines"]
