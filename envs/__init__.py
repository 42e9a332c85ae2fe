"""Gymnasium environments of mjdetumble: ``DualArmDetumble-v0`` (registered on import).

Usage::

    import gymnasium as gym
    import envs  # registers the id; or gym.make("envs:DualArmDetumble-v0") with no import

    env = gym.make("DualArmDetumble-v0", case="case1", integrator="fast")
    venv = gym.make_vec("DualArmDetumble-v0", num_envs=256)  # the batched analytic env (envs.vector), no MuJoCo
    venv = gym.make_vec("DualArmDetumble-v0", num_envs=2, vectorization_mode="sync")  # N MuJoCo envs

The environment class and the reference policy load lazily (``envs.DualArmDetumbleEnv``,
``envs.ReferencePolicy``), so importing ``envs`` does not import MuJoCo.
"""

from __future__ import annotations

import gymnasium

ENV_ID = "DualArmDetumble-v0"
ENV_ID_V1 = "DualArmDetumble-v1"
# v1 (issue 28): the same classes with the calibrated reward (orders of magnitude of uniaxiality, 1 at success), the
# velocity action mode (zero action brakes) and a control cost that is a share of that return (docs/env.md, "v1")
V1_DEFAULTS = {"reward": "log", "action_mode": "velocity", "ctrl_cost_weight": 0.1}  # envs.task.CTRL_BUDGET_V1

for _id, _kwargs in ((ENV_ID, {}), (ENV_ID_V1, V1_DEFAULTS)):
    if _id not in gymnasium.registry:
        # no max_episode_steps: the env truncates itself after (T + coast) / control_dt steps (its docstring)
        gymnasium.register(id=_id, entry_point="envs.detumble:DualArmDetumbleEnv",
                           vector_entry_point="envs.vector:DualArmDetumbleVectorEnv", kwargs=dict(_kwargs))

_LAZY = {
    "DualArmDetumbleEnv": "envs.detumble",
    "DualArmDetumbleVectorEnv": "envs.vector",
    "ReferencePolicy": "envs.reference",
    "PlanTracker": "envs.reference",
    "steps_per_second": "envs.benchmark",
}


def __getattr__(name: str):
    """Load the environment class, the reference policy and the benchmark on first use."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'envs' has no attribute {name!r}")


__all__ = ["ENV_ID", "ENV_ID_V1", "V1_DEFAULTS", "DualArmDetumbleEnv", "DualArmDetumbleVectorEnv", "ReferencePolicy",
           "PlanTracker", "steps_per_second"]
