"""A learning baseline on ``DualArmDetumble-v0`` (issue 18): train on the batched analytic env, evaluate on MuJoCo.

Parts: ``plants`` (perturbed plants: the training draws and the held-out ones of ``scripts/robustness.py``),
``evaluate`` (seeded episodes of a policy on the MuJoCo env; zero, random and reference baselines),
``policy`` (a saved policy: the library's file plus a JSON of its observation scaling and env options),
``train`` (the training loop with periodic MuJoCo evaluation), ``figure`` (the learning curve) and
``job`` (``run(**options)``: everything ``scripts/train.py`` does). Only ``train`` and ``policy``
import the RL library (Stable-Baselines3), and only inside functions: ``pip install -e '.[rl]'``.
"""
