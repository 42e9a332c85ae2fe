"""A saved policy: the library's model file (``policy.zip``) and ``policy.json`` (algorithm, env options, observation scaling).

``load(path)`` takes the folder, the zip or the JSON and returns a ``LearnedPolicy``, a callable
observation (33,) -> action (8,) that applies the same fixed ``ObservationScaler`` as training and
acts deterministically (the mean of the Gaussian, clipped to [-1, 1]).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from envs.sb3 import ObservationScaler
from mjdetumble.util.atomic import atomic_write_json

MODEL_FILE, META_FILE = "policy.zip", "policy.json"
ALGOS = ("ppo", "sac")


def _require_sb3():
    # PyTorch's CUDA wheels ship triton, which bundles its own LLVM; Mesa's llvmpipe (MUJOCO_GL=egl on a CPU
    # machine) loads another. Importing triton after a frame was rendered crashed the process (a segfault in
    # triton/knobs.py, the first Adam optimizer's torch._dynamo import; tests/test_env.py then test_rl_adapter.py).
    # Training and inference here run on the CPU and never use triton, so torch is told it is absent.
    if "triton" not in sys.modules:
        sys.modules["triton"] = None  # import triton -> ImportError, which torch treats as "not installed"
    try:
        import stable_baselines3
    except ImportError as exc:
        raise ImportError("the learning baseline needs Stable-Baselines3: pip install -e '.[rl]'") from exc
    return stable_baselines3


class LearnedPolicy:
    """A trained policy as a callable on raw observations."""

    def __init__(self, model, scaler: ObservationScaler, meta: dict):
        self.model, self.scaler, self.meta = model, scaler, meta

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action of one observation (33,) or a batch (N, 33)."""
        a, _ = self.model.predict(self.scaler(obs), deterministic=True)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    @property
    def env_options(self) -> dict:
        """The env options the policy was trained with (case, action_mode, tumble_noise, ...)."""
        return dict(self.meta["env_options"])


def save(model, scaler: ObservationScaler, meta: dict, folder: Path) -> Path:
    """Write ``policy.zip`` and ``policy.json`` into folder; returns the JSON's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    model.save(str(folder / MODEL_FILE))
    path = folder / META_FILE
    atomic_write_json(path, {**meta, "scaler": scaler.to_json()})
    return path


def load(path: str | Path) -> LearnedPolicy:
    """The policy saved in a folder (or given by its zip or JSON file).

    Raises:
        FileNotFoundError: no policy there.
        ImportError: Stable-Baselines3 is not installed.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no policy at {path}: it does not exist")
    folder = path if path.is_dir() else path.parent
    meta_path, model_path = folder / META_FILE, folder / MODEL_FILE
    for p in (meta_path, model_path):
        if not p.is_file():
            raise FileNotFoundError(f"no policy at {path}: {p} is missing")
    meta = json.loads(meta_path.read_text())
    sb3 = _require_sb3()
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[meta["algo"]]
    model = cls.load(str(model_path), device="cpu")
    return LearnedPolicy(model, ObservationScaler.from_json(meta["scaler"]), meta)


__all__ = ["MODEL_FILE", "META_FILE", "ALGOS", "LearnedPolicy", "save", "load"]
