"""Train a learning baseline on DualArmDetumble-v0 (issue 18): PPO or SAC on the batched analytic env, evaluated on MuJoCo.

Trains with Stable-Baselines3 (pip install -e '.[rl]') on the batched analytic env
(envs.vector) with a progress bar and a MuJoCo evaluation every --eval-every env steps, then
evaluates the final policy on the MuJoCo env (default integrator) over --episodes seeded
episodes, next to the zero, random and reference policies on the same episodes; the gap to the
same policy's return on the batched env is the sim-to-sim gap. With --inertia-error E the
training plants are perturbed by up to E, and the evaluation runs on the held-out plants of
scripts/robustness.py --seed 0 (trials 0..K-1). Writes into --out (atomically):

    policy.zip, policy.json   the policy (re-evaluate it with --eval)
    train.json                the result (also at --json)
    learning_curve.png        training and evaluation return vs env steps, with the baselines

Examples:
    python scripts/train.py --quick                                    # <= 10 min: PPO, torque mode, Case 1
    python scripts/train.py --steps 3000000 --out out/learning/ppo_torque
    python scripts/train.py --mode residual --inertia-error 0.03 --tumble-noise 0.1 --steps 1000000
    python scripts/train.py --eval out/learning/ppo_torque --video out/learning/ppo_torque.mp4
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from mjdetumble.studies.jobs.train import main  # noqa: E402
from mjdetumble.util.outputs import run_main  # noqa: E402

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
