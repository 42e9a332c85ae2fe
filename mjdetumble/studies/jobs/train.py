"""Job of scripts/train.py: a learning baseline on DualArmDetumble-v0, trained and evaluated (``studies.learning``).

The options are declared once (``TrainJob``); the training itself is ``studies.learning.job.run``. It needs
the optional learning stack (Stable-Baselines3 and PyTorch: ``pip install -e '.[rl]'``, ``make rl``).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from envs.task import TUMBLE_NOISE_MAX
from mjdetumble.model.cases import load_case
from mjdetumble.studies.jobs.run_checks import parse_given, refuse_given
from mjdetumble.util import options as opt

STEPS_MAX = 10**9  # [choice] at 20,000 env steps/s a billion steps is 14 hours
NUM_ENVS_MAX = 4096  # [choice] the batched env's memory grows with N; 256 is the default of PPO



@dataclasses.dataclass(frozen=True)
class TrainJob:
    """The options of ``scripts/train.py`` and ``run``."""

    algo: str = opt.option("ppo", "algorithm", kind="choice", choices=("ppo", "sac"))
    mode: str = opt.option("torque", "action mode: torques, a residual on the plan's computed-torque tracker, or joint-rate "
                           "setpoints (velocity: zero action brakes)", kind="choice", choices=("torque", "residual", "velocity"))
    env: str = opt.option("v0", "reward of the env: v0 (DualArmDetumble-v0's f(s) - f(s')) or v1 (DualArmDetumble-v1's "
                          "orders of magnitude and its control cost)", kind="choice", choices=("v0", "v1"))
    steps: int | None = opt.option(None, "env steps of training (default 1000000; --quick 300000)", kind="int", low=0,
                                   low_open=True, high=STEPS_MAX, why="a billion steps is 14 hours")
    num_envs: int | None = opt.option(None, "batched envs (default 256 for ppo, 32 for sac)", kind="int", low=0,
                                      low_open=True, high=NUM_ENVS_MAX, why="[choice] the batched env's memory")
    seed: int = opt.option(0, "seed of the learner and the training starts", kind="seed")
    case: str = opt.option("1", "packaged case name or number", kind="text")
    tumble_noise: float = opt.option(0.0, "start perturbation of the env", low=0, high=TUMBLE_NOISE_MAX,
                                     why="the env's own bound")
    inertia_error: float = opt.option(0.0, "relative plant inertia error in training, and the held-out plants of the "
                                      "evaluation", low=0, high=0.5, why="[choice] the robustness study's levels are 1-3 %")
    out: Path | None = opt.option(None, "output folder (default out/learning/<algo>_<mode>)", kind="out_dir")
    json: Path | None = opt.option(None, "also write the result here", kind="out_file")
    quick: bool = opt.option(False, "a short run (300000 steps, 3 evaluation episodes): <= 10 min on 2 cores", kind="bool")
    episodes: int | None = opt.option(None, "final MuJoCo evaluation episodes (default 10; --quick 3)", kind="int", low=0,
                                      low_open=True, high=1000, why="[choice] an episode takes about 2 s")
    eval: Path | None = opt.option(None, "re-evaluate a saved policy (its policy.json or policy.zip)", kind="in_file",
                                   metavar="POLICY")
    video: Path | None = opt.option(None, "also render one MuJoCo episode of the policy into this MP4", kind="video_file")
    reward_scale: float = opt.option(10.0, "factor on the rewards the learner sees", low=0, low_open=True, high=1e3,
                                     why="[choice]")
    net: tuple = opt.option((64, 64), "hidden layer sizes", kind="int", low=0, low_open=True, high=4096, why="[choice]",
                            nargs="+")
    log_std: float = opt.option(-1.0, "initial log std of the Gaussian policy", low=-10, high=2, why="[choice]")
    raw_obs: bool = opt.option(False, "feed the raw observation (default: the fixed scaling of envs.sb3)", kind="bool")
    termination_penalty: float | None = opt.option(None, "termination penalty of the training env only (reward shaping; "
                                                   "default: the env's, 1)", low=0, low_open=True, high=1e3,
                                                   why="[choice]")
    gamma: float = opt.option(0.995, "discount", low=0, low_open=True, high=1, why="a discount")
    gae_lambda: float = opt.option(0.95, "PPO's GAE lambda", low=0, high=1, why="a fraction")
    learning_rate: float = opt.option(3e-4, "Adam's learning rate (SB3's default)", low=0, low_open=True, high=1e-1,
                                      why="[choice] above 0.1 a step overshoots any of these networks")
    eval_every: int | None = opt.option(None, "env steps between MuJoCo evaluations (default 200000; --quick 75000)",
                                        kind="int", low=0, low_open=True, high=STEPS_MAX, why="at most the steps")
    quiet: bool = opt.option(False, "no progress bar", kind="bool")


OPTIONS = TrainJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/train.py``: parse, refuse flags that cannot apply together, check the learning stack, run."""
    ap = opt.parser(TrainJob, description)
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, _TRAINING_ONLY, allowed=args.eval is None,
                 why="options of a training run, given with --eval (it re-evaluates a saved policy with its own)")
    refuse_given(ap, given, ("gae_lambda",), allowed=args.algo == "ppo", why="PPO's, given with --algo sac")
    return run(**vars(args))


# what --eval ignores: the policy file holds the algorithm, env options and network it was trained with
_TRAINING_ONLY = ("algo", "mode", "env", "steps", "num_envs", "seed", "case", "tumble_noise", "out", "quick", "reward_scale",
                  "net", "log_std", "raw_obs", "termination_penalty", "gamma", "gae_lambda", "eval_every", "learning_rate")


def _check_policy_path(path: Path) -> None:
    """``--eval``'s path: a saved policy's folder, or its policy.json / policy.zip (OSError-free check before work).

    Raises:
        ValueError: naming ``--eval`` and what is missing.
    """
    from mjdetumble.studies.learning.policy import META_FILE, MODEL_FILE

    folder = path if path.is_dir() else path.parent
    if not path.is_dir() and path.name not in (META_FILE, MODEL_FILE):
        raise ValueError(f"--eval: {path} is not a saved policy (give the folder train.py wrote, or its {META_FILE} or "
                         f"{MODEL_FILE})")
    missing = [n for n in (META_FILE, MODEL_FILE) if not (folder / n).is_file()]
    if missing:
        raise ValueError(f"--eval: {folder} holds no saved policy ({', '.join(missing)} missing)")


def run(**options) -> int:
    """Train (or with ``eval`` re-evaluate) a policy; ``TrainJob``'s fields as keywords. Returns the exit code.

    Returns:
        0 done; 2 options that cannot run or no learning stack (nothing written).
    """
    try:
        o = opt.from_kwargs(TrainJob, options)
        if o.eval is not None:
            _check_policy_path(Path(o.eval))
        else:
            from mjdetumble.studies.learning.job import QUICK, STEPS

            load_case(o.case)  # an unknown or invalid case is bad input, found before the learning stack loads
            steps = o.steps or (QUICK["steps"] if o.quick else STEPS)
            if o.eval_every is not None and o.eval_every > steps:
                raise ValueError(f"--eval-every: at most the training steps ({steps}), got {o.eval_every}")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        print("train.py needs Stable-Baselines3: pip install -e '.[rl]'", file=sys.stderr)
        return 2
    from mjdetumble.studies.learning.job import run as train_and_evaluate

    return train_and_evaluate(dataclasses.asdict(o))
