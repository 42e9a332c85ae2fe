"""Roll out DualArmDetumble-v0 with the reference policy and print its return beside zero and random actions.

The reference policy is the case's plan tracked by the paper's computed-torque controller: the baseline
a learner has to beat.

Examples:
    python scripts/env_demo.py                                # Case 1, default integrator
    python scripts/env_demo.py --integrator fast --coast 10   # 3x faster, 10 s of lock after the maneuver
    python scripts/env_demo.py --tumble-noise 0.2 --seed 3    # a randomized initial tumble
    python scripts/env_demo.py --video out/env/reference.mp4  # also render the reference episode (MUJOCO_GL=egl)
    python scripts/env_demo.py --case 2 --control-dt 0.02 --torque-limit 250    # Case 2 needs a shorter period
    python scripts/env_demo.py --fidelity                     # the batched analytic env against MuJoCo (docs/env.md)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

import envs  # noqa: E402, F401  (registers DualArmDetumble-v0)
from envs.detumble import DualArmDetumbleEnv  # noqa: E402
from envs.reference import ReferencePolicy  # noqa: E402
from mjdetumble.model.cases import CaseError  # noqa: E402
from mjdetumble.planning.plan_file import PlanError  # noqa: E402
from mjdetumble.studies.jobs.run_checks import parse_given, refuse_given  # noqa: E402
from mjdetumble.util import flags  # noqa: E402
from mjdetumble.util.outputs import run_main  # noqa: E402


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = ap.add_argument
    add("--case", default="case1", help="packaged case name or number, or a case TOML (default case1)")
    add("--plan", type=flags.input_file, help="plan file of the reference (default: the plan shipped for the case)")
    add("--integrator", default="default", choices=("default", "fast", "analytic"),
        help="physics preset: default (the scene's RK4 at 0.5 ms), fast (RK4 at 2 ms) or analytic (the batched env's model)")
    add("--control-dt", type=flags.positive_float, default=0.1, help="seconds per env step (default 0.1)")
    add("--coast", type=flags.number(low=0, high=3600), default=0.0,
        help="seconds simulated after the maneuver, at most an hour (the tracker's bound; default 0)")
    add("--action-mode", default="torque", choices=("torque", "residual"), help="torque (default) or residual on the tracker")
    add("--torque-limit", type=flags.positive_float, default=10.0, help="N m at |action| = 1 (default 10)")
    add("--tumble-noise", type=flags.fraction, default=0.0,
        help="relative spread of the initial tumble, in [0, 1] (default 0: the case's start)")
    add("--seed", type=flags.seed, default=0, help="seed of the resets and of the random actions (default 0)")
    add("--video", type=flags.video_file, help="render the reference episode into this MP4")
    add("--fps", type=flags.number(low=0, low_open=True, high=120), default=30.0,
        help="video frames per second, at most 120 (default 30; one frame per env step)")
    add("--fidelity", action="store_true", help="instead: compare the batched analytic env with the MuJoCo env")
    return ap


def _episode(env, policy, *, seed: int, frames: list | None = None) -> tuple[float, int, dict]:
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    total, n = 0.0, 0
    if frames is not None:
        frames.append(env.render())
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        total, n = total + r, n + 1
        if frames is not None:
            frames.append(env.render())
        if term or trunc:
            return total, n, info


def _fidelity(args) -> int:
    from envs.fidelity import reference_episode, smooth_run
    from envs.vector import DualArmDetumbleVectorEnv

    print(f"env 0 of the batched env vs the MuJoCo env (default integrator), 2 s of a_j = 0.3 sin(0.4 k + j), seed {args.seed}:")
    print("| RK4 sub-step | tumble_noise | joint angles, max error (rad) | base rate, max relative error | closure drift "
          "| momentum drift |")
    print("| --- | --- | --- | --- | --- | --- |")
    for noise in (0.0, 0.2):
        for sub in (0.1, 0.05, 0.025):
            r = smooth_run(substep=sub, seed=args.seed, tumble_noise=noise, case=args.case)
            print(f"| {sub:g} s | {noise:g} | {r['angle_error']:.1e} | {r['rate_error']:.1e} | {r['closure_drift']:.1e} | "
                  f"{r['momentum_drift']:.1e} |", flush=True)
    print(f"reference policy, one episode (seed {args.seed}):")
    print("| env | return | steps | final f | is_success | momentum drift | closure drift |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    mj = DualArmDetumbleEnv(case=args.case)
    envs_ = {"MuJoCo, default integrator": mj, "batched analytic (N = 1)": DualArmDetumbleVectorEnv(1, case=args.case)}
    for name, env in envs_.items():
        r = reference_episode(env, ReferencePolicy(mj), seed=args.seed)
        print(f"| {name} | {r['return']:+.5f} | {r['steps']} | {r['final_f']:.2e} | {r['success']} | {r['momentum_drift']:.1e} | "
              f"{r['closure_drift']:.1e} |", flush=True)
    return 0


# what --fidelity ignores: it compares the two envs on a fixed input of its own
_EPISODE_ONLY = ("plan", "integrator", "control_dt", "coast", "action_mode", "torque_limit", "tumble_noise", "video", "fps")


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, ("fps",), allowed=args.video is not None, why="the video's, given without --video")
    refuse_given(ap, given, _EPISODE_ONLY, allowed=not args.fidelity,
                 why="options of the episodes, given with --fidelity (it compares the envs on a fixed input)")
    if args.fidelity:
        return _fidelity(args)
    kwargs = dict(
        case=args.case, plan=args.plan, integrator=args.integrator, control_dt=args.control_dt, coast=args.coast,
        action_mode=args.action_mode, torque_limit=args.torque_limit, tumble_noise=args.tumble_noise,
    )
    try:
        env = gym.make("DualArmDetumble-v0", render_mode="rgb_array" if args.video else None, **kwargs)
        reference = ReferencePolicy(env)
    except (CaseError, PlanError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    base = env.unwrapped
    print(f"DualArmDetumble-v0: {base.case.name}, joints {', '.join(base.selected_names)}; {args.action_mode} actions, "
          f"{base.control_dt:g} s per step, {base.episode_time:g} s episodes, integrator {args.integrator!r}")
    rng = np.random.default_rng(args.seed)
    zero = np.zeros(env.action_space.shape, np.float32)
    policies = {
        "reference": reference,
        "zero": lambda obs: zero,
        "random": lambda obs: rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32),
    }
    frames = [] if args.video else None
    for name, policy in policies.items():
        t0 = time.perf_counter()
        ret, n, info = _episode(env, policy, seed=args.seed, frames=frames if name == "reference" else None)
        wall = time.perf_counter() - t0
        end = info["termination_reason"] or "truncated"
        print(f"  {name:9s} return {ret:+.5f}  ({n} steps, {end}; final transverse fraction "
              f"{info['transverse_fraction']:.2e}; {n / wall:.0f} steps/s)")
    if args.video:
        from mjdetumble.sim.render import write_mp4

        print(f"wrote {write_mp4(args.video, frames, fps=args.fps)} ({len(frames)} frames)")
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
