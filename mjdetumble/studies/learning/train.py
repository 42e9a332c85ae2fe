"""Train PPO or SAC (Stable-Baselines3) on the batched analytic env, with periodic evaluation on the MuJoCo env.

Stable-Baselines3 and PyTorch are imported inside the functions (``pip install -e '.[rl]'``).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from envs.sb3 import ObservationScaler, SameStepVecEnv, to_sb3
from mjdetumble.studies.learning import evaluate as ev
from mjdetumble.studies.learning.plants import batched_envs, plant_models
from mjdetumble.studies.learning.policy import LearnedPolicy, _require_sb3


@dataclasses.dataclass
class TrainConfig:
    """What to train, and how (the defaults are those of the study's torque-mode run)."""

    algo: str = "ppo"
    mode: str = "torque"
    steps: int = 1_000_000
    num_envs: int = 64
    seed: int = 0
    case: str = "case1"
    tumble_noise: float = 0.0
    inertia_error: float = 0.0
    plant_groups: int = 8  # perturbed plants in training (residual mode with --inertia-error)
    reward_scale: float = 10.0
    net: tuple[int, ...] = (64, 64)
    log_std_init: float = -1.0
    scale_obs: bool = True
    train_penalty: float | None = None  # termination penalty of the training env (None: the env's, 1); evaluation keeps 1
    gamma: float = 0.995
    gae_lambda: float = 0.95
    rollout: int = 8192  # PPO: env steps per rollout (all envs)
    eval_every: int = 100_000  # env steps between MuJoCo evaluations
    eval_episodes: int = 2
    eval_integrator: str = "fast"
    env: str = "v0"  # "v1": DualArmDetumble-v1's reward and control cost (envs.V1_DEFAULTS), on the same classes
    learning_rate: float = 3e-4

    @property
    def env_options(self) -> dict:
        """Options of both envs (batched and MuJoCo)."""
        out = {"case": self.case, "action_mode": self.mode, "tumble_noise": self.tumble_noise}
        if self.env == "v1":
            from envs import V1_DEFAULTS

            out.update({k: v for k, v in V1_DEFAULTS.items() if k != "action_mode"})
        return out


def scaler_for(cfg: TrainConfig, venv) -> ObservationScaler | None:
    """The fixed observation map of the config (None: raw observations)."""
    if not cfg.scale_obs:
        return None
    u = venv.unwrapped
    return ObservationScaler.for_task(u.task, float(np.linalg.norm(u.state0.base_omega)))


def _model(cfg: TrainConfig, vec):
    sb3 = _require_sb3()
    import torch

    torch.set_num_threads(1)  # the batched env's numba threads take the other core
    kw = {"policy_kwargs": {"net_arch": list(cfg.net), "log_std_init": cfg.log_std_init}, "seed": cfg.seed, "verbose": 0,
          "device": "cpu"}
    if cfg.algo == "ppo":
        n_steps = max(8, cfg.rollout // cfg.num_envs)
        return sb3.PPO("MlpPolicy", vec, n_steps=n_steps, batch_size=min(2048, n_steps * cfg.num_envs), n_epochs=5,
                       learning_rate=cfg.learning_rate, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=0.2,
                       ent_coef=0.0, **kw)
    if cfg.algo == "sac":
        kw["policy_kwargs"] = {"net_arch": list(cfg.net), "log_std_init": cfg.log_std_init}
        return sb3.SAC("MlpPolicy", vec, buffer_size=300_000, batch_size=256, learning_starts=5_000, gamma=cfg.gamma,
                       train_freq=1, gradient_steps=max(1, cfg.num_envs // 8), learning_rate=cfg.learning_rate, **kw)
    raise ValueError(f"algo must be ppo or sac, got {cfg.algo!r}")


def _callback(cfg: TrainConfig, scaler, curve: dict, progress: bool):
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    seeds = [10_000 + j for j in range(cfg.eval_episodes)]
    plants = plant_models(cfg.inertia_error, range(cfg.eval_episodes)) if cfg.inertia_error > 0 else [None]  # held out
    shaped = 0.0 if cfg.train_penalty is None else cfg.train_penalty - 1.0  # the curve shows the env's own return


    class Curve(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=cfg.steps, unit="step", disable=not progress, mininterval=2.0, desc=f"{cfg.algo} {cfg.mode}")
            self.next_eval, self.done = 0, []
            self._evaluate()

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            for d in self.locals.get("infos", []):
                if "episode" in d:
                    self.done.append((d["episode"]["r"] + shaped * bool(d["termination_reason"]), d["episode"]["l"]))
            if self.num_timesteps >= self.next_eval:
                self._evaluate()
            return True

        def _on_rollout_end(self) -> None:
            if self.done:
                r = np.array(self.done)
                curve["train"].append([int(self.num_timesteps), float(r[:, 0].mean()), float(r[:, 1].mean()), len(r)])
                self.bar.set_postfix(ret=f"{r[:, 0].mean():+.3f}", len=f"{r[:, 1].mean():.0f}")
                self.done = []

        def _evaluate(self) -> None:
            pol = LearnedPolicy(self.model, scaler or _identity, {})
            s = ev.evaluate(lambda env: pol, seeds, plants=plants, integrator=cfg.eval_integrator, **cfg.env_options)
            curve["eval"].append([int(self.num_timesteps), s["return"], s["return_std"], s["final_transverse_fraction"]])
            self.next_eval = self.num_timesteps + cfg.eval_every

        def _on_training_end(self) -> None:
            self.bar.close()

    return Curve()


def _identity(obs):
    return np.asarray(obs, np.float32)


def train(cfg: TrainConfig, *, progress: bool = True):
    """Train; returns (model, scaler, curve, wall seconds).

    The curve: ``train`` rows [env steps, mean return, mean length, episodes] of the episodes that
    ended in each rollout (the env's reward at its default termination penalty, unscaled), ``eval`` rows [env steps, mean
    return, std, median final f] of ``eval_episodes`` deterministic MuJoCo episodes (``eval_integrator``).
    """
    shaping = {} if cfg.train_penalty is None else {"termination_penalty": cfg.train_penalty}
    venvs = batched_envs(cfg.num_envs, error=cfg.inertia_error, groups=cfg.plant_groups, seed=cfg.seed, **cfg.env_options,
                         **shaping)
    scaler = scaler_for(cfg, venvs[0])
    core = SameStepVecEnv(venvs, scaler=scaler, reward_scale=cfg.reward_scale)
    vec = to_sb3(core)
    vec.seed(cfg.seed)
    model = _model(cfg, vec)
    curve: dict = {"train": [], "eval": [], "train_return": "env"}  # "env": at the env's termination penalty
    t0 = time.perf_counter()
    model.learn(total_timesteps=cfg.steps, callback=_callback(cfg, scaler, curve, progress))
    wall = time.perf_counter() - t0
    vec.close()
    return model, scaler or ObservationScaler(np.zeros(33), np.ones(33)), curve, wall


__all__ = ["TrainConfig", "scaler_for", "train"]
