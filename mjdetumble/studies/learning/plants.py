"""Envs on perturbed plants: the physics runs a plant whose masses and inertias are off; the tracker keeps the nominal model.

The plants are those of ``scripts/robustness.py``: trial k of level e at sweep seed s is
``tracking.plant_model_for(model, inertia_error=e, seed=trial_seed(s, e, k))``. The held-out plants
of the study are the robustness sweep's (seed 0, trials 0..K-1); training draws its plants from
trials ``TRAIN_TRIAL0`` on, so the two sets never meet.

Neither env takes a plant model as an option yet, so these helpers set it after construction:
the batched env's ``model`` (its physics and measures; its residual tracker was built with the
nominal model before) and the MuJoCo plant's masses and inertias (``sim.plant.apply_model_parameters``).
"""

from __future__ import annotations

import gymnasium as gym

import envs  # noqa: F401  (registers the id)
from envs.task import env_id
from mjdetumble.model.params import Model, load_model
from mjdetumble.studies.robustness.draws import trial_seed
from mjdetumble.studies.tracking import plant_model_for

TRAIN_TRIAL0 = 1000  # training plants are trials 1000, 1001, ... of the sweep seed: disjoint from the held-out 0..K-1


def plant_models(error: float, trials, *, seed: int = 0, model: Model | None = None) -> list[Model]:
    """The plants of robustness trials ``trials`` at level ``error`` and sweep seed ``seed`` (nominal if error is 0)."""
    model = model or load_model()
    return [plant_model_for(model, inertia_error=error, seed=trial_seed(seed, error, k)) for k in trials]


def batched_envs(num_envs: int, *, error: float, groups: int, seed: int, **env_options) -> list:
    """Batched envs for training: ``groups`` groups of envs, one perturbed plant each (one nominal group if error is 0)."""
    if error == 0.0:
        return [gym.make_vec(env_id(env_options), num_envs=num_envs, vectorization_mode="vector_entry_point", **env_options)]
    groups = max(1, min(groups, num_envs))
    sizes = [num_envs // groups + (1 if g < num_envs % groups else 0) for g in range(groups)]
    models = plant_models(error, range(TRAIN_TRIAL0 + seed * groups, TRAIN_TRIAL0 + (seed + 1) * groups))
    out = []
    for n, m in zip(sizes, models, strict=True):
        v = gym.make_vec(env_id(env_options), num_envs=n, vectorization_mode="vector_entry_point", **env_options)
        set_batched_plant(v, m)
        out.append(v)
    return out


def set_batched_plant(venv, plant_model: Model) -> None:
    """Make a batched env's physics and measures use ``plant_model`` (its tracker keeps the nominal model)."""
    venv.unwrapped.model = plant_model


def set_mujoco_plant(env, plant_model: Model) -> None:
    """Give a MuJoCo env's plant the masses and inertias of ``plant_model`` (takes effect at the next reset)."""
    from mjdetumble.sim.plant import apply_model_parameters

    u = env.unwrapped
    apply_model_parameters(u.plant.mj, plant_model)



__all__ = ["TRAIN_TRIAL0", "plant_models", "batched_envs", "set_batched_plant", "set_mujoco_plant"]
