"""``run(options)``: everything ``scripts/train.py`` does after parsing (train, or re-evaluate with ``eval``).

A training run writes, into its output folder (whole or not at all: ``staged_folder``):

    policy.zip, policy.json   the policy (Stable-Baselines3 model; algorithm, env options, observation scaling)
    train.json                the result (also at --json): the keys of issue 18 and the learning curve
    learning_curve.png        training return and MuJoCo evaluation return vs env steps, with the baselines
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import CaseError, load_case
from mjdetumble.studies.learning import evaluate as ev
from mjdetumble.studies.learning import policy as pol
from mjdetumble.studies.learning.figure import learning_curve
from mjdetumble.studies.learning.plants import plant_models
from mjdetumble.studies.learning.train import TrainConfig, train
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.outputs import OutputFolder

QUICK = {"steps": 300_000, "episodes": 3, "eval_every": 75_000}
STEPS = 1_000_000  # env steps of a training run by default
_FILES = ("policy.zip", "policy.json", "train.json", "learning_curve.png")  # what a training run writes into its folder
HELD_OUT_SEED = 0  # the held-out plants: scripts/robustness.py --seed 0, trials 0..K-1


def _eval_setup(options: dict, inertia_error: float, episodes: int) -> tuple[list[int], list]:
    """Seeds and plants of the final evaluation (one episode when nothing in it is random)."""
    plants = plant_models(inertia_error, range(episodes), seed=HELD_OUT_SEED) if inertia_error > 0 else [None]
    distinct = episodes if (options.get("tumble_noise", 0.0) > 0 or inertia_error > 0) else 1
    return list(range(distinct)), plants


def batched_return(policy, seeds, plants, options: dict) -> dict:
    """The same episodes on the batched analytic env (one env each): mean return and median final f."""
    import gymnasium as gym

    from envs.task import env_id
    from mjdetumble.studies.learning.plants import set_batched_plant

    rets, fs = [], []
    for j, s in enumerate(seeds):
        v = gym.make_vec(env_id(options), num_envs=1, vectorization_mode="vector_entry_point", **options)
        if plants[j % len(plants)] is not None:
            set_batched_plant(v, plants[j % len(plants)])
        obs, _ = v.reset(seed=int(s))
        ret = 0.0
        while True:
            obs, r, term, trunc, info = v.step(policy(obs))
            ret += float(r[0])
            if term[0] or trunc[0]:
                break
        rets.append(ret)
        fs.append(float(info["transverse_fraction"][0]))
        v.close()
    return {"return": float(np.mean(rets)), "final_transverse_fraction": float(np.median(fs)), "returns": rets}


def evaluation(policy, options: dict, inertia_error: float, episodes: int) -> dict:
    """The policy and the baselines on the MuJoCo env (default integrator), and the policy on the batched env."""
    seeds, plants = _eval_setup(options, inertia_error, episodes)
    mj = ev.evaluate(lambda env: policy, seeds, plants=plants, **options)
    base = ev.baselines(seeds, plants=plants, **options)
    bat = batched_return(policy, seeds, plants, options)
    return {
        "eval_return": mj["return"], "eval_return_std": mj["return_std"],
        "final_transverse_fraction": mj["final_transverse_fraction"],
        "final_transverse_fraction_max": mj["final_transverse_fraction_max"],
        "success_rate": mj["success_rate"], "eval_episodes": mj["episodes"], "eval_seeds": seeds,
        "held_out_plants": None if plants == [None] else {"robustness_seed": HELD_OUT_SEED, "trials": list(range(len(plants))),
                                                          "inertia_error": inertia_error},
        "zero_return": base["zero"]["return"], "random_return": base["random"]["return"],
        "reference_return": base["reference"]["return"],
        "reference_final_transverse_fraction": base["reference"]["final_transverse_fraction"],
        "reference_final_transverse_fraction_max": base["reference"]["final_transverse_fraction_max"],
        "reference_episodes": base["reference"]["episodes"],
        "batched_return": bat["return"], "batched_final_transverse_fraction": bat["final_transverse_fraction"],
        "sim_to_sim_gap": bat["return"] - mj["return"],
    }


def machine() -> dict:
    """Where it ran."""
    import os

    return {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
            "load_average": list(os.getloadavg())}


def _print(res: dict) -> None:
    print(f"{res['algo']} {res['mode']}: {res['env_steps']} env steps in {res['wall_s']:.0f} s")
    print(f"  MuJoCo return {res['eval_return']:+.3f} +- {res['eval_return_std']:.3f},"
          f" final f {res['final_transverse_fraction']:.3g}"
          f" (batched {res['batched_return']:+.3f}, gap {res['sim_to_sim_gap']:+.3f})")
    print(f"  zero {res['zero_return']:+.3f}, random {res['random_return']:+.3f}, reference {res['reference_return']:+.3f}"
          f" (final f {res['reference_final_transverse_fraction']:.3g})")


def _video(policy, options: dict, path: Path, inertia_error: float) -> Path:
    from mjdetumble.sim.render import write_mp4

    plants = plant_models(inertia_error, [0], seed=HELD_OUT_SEED) if inertia_error > 0 else [None]
    env = ev.make_env(plant_model=plants[0], render=True, **options)
    frames: list = []
    try:
        ev.episode(env, policy, 0, frames=frames)
        fps = env.metadata.get("render_fps", 10)
    finally:
        env.close()
    return write_mp4(path, frames, fps=fps)


def _reevaluate(policy_path: Path, *, episodes: int, inertia_error: float | None, json_path, video) -> int:
    p = pol.load(policy_path)
    options = p.env_options
    e = p.meta.get("inertia_error", 0.0) if inertia_error is None else inertia_error
    t0 = time.perf_counter()
    res = {"algo": p.meta["algo"], "mode": options["action_mode"], "env_steps": p.meta.get("env_steps"),
           "wall_s": p.meta.get("wall_s"), "policy": str(policy_path), "inertia_error": e, "env_options": options}
    res.update(evaluation(p, options, e, episodes))
    res["eval_wall_s"] = time.perf_counter() - t0
    _print(res)
    if json_path:
        atomic_write_json(Path(json_path), res)
        print(f"wrote {json_path}")
    if video:
        print(f"wrote {_video(p, options, Path(video), e)}")
    return 0


def _config(o: dict) -> TrainConfig:
    quick = o["quick"]
    return TrainConfig(
        algo=o["algo"], mode=o["mode"], steps=o["steps"] or (QUICK["steps"] if quick else STEPS),
        num_envs=o["num_envs"] or (256 if o["algo"] == "ppo" else 32), seed=o["seed"], case=load_case(o["case"]).name,
        tumble_noise=o["tumble_noise"], inertia_error=o["inertia_error"], reward_scale=o["reward_scale"], net=tuple(o["net"]),
        log_std_init=o["log_std"], scale_obs=not o["raw_obs"], train_penalty=o["termination_penalty"],
        gamma=o["gamma"], gae_lambda=o["gae_lambda"], env=o["env"], learning_rate=o["learning_rate"],
        eval_every=o["eval_every"] or (QUICK["eval_every"] if quick else 200_000))


def run(o: dict) -> int:
    """Train a policy and evaluate it (or, with ``eval``, re-evaluate a saved one); the exit code.

    Args:
        o: the options of ``scripts/train.py`` (``studies.jobs.train.TrainJob``'s fields, checked there).
    """
    quick, episodes, eval, json, video = o["quick"], o["episodes"], o["eval"], o["json"], o["video"]  # noqa: A001
    inertia_error, out, quiet = o["inertia_error"], o["out"], o["quiet"]
    episodes = episodes or (QUICK["episodes"] if quick else 10)
    if eval is not None:
        return _reevaluate(Path(eval), episodes=episodes, inertia_error=inertia_error or None, json_path=json, video=video)
    try:  # before any work: a case that cannot load, a folder that cannot be written (or holds other files)
        cfg = _config(o)
        folder = OutputFolder.checked(out if out else Path("out/learning") / f"{cfg.algo}_{cfg.mode}", _FILES,
                                      extra=(("--json", json),) if json else ())
    except (CaseError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = folder.path
    with folder.staged() as stage:
        tmp = stage.path
        model, scaler, curve, wall = train(cfg, progress=not quiet)
        meta = {"algo": cfg.algo, "mode": cfg.mode, "env_options": cfg.env_options, "inertia_error": cfg.inertia_error,
                "env_steps": int(model.num_timesteps), "wall_s": wall, "config": {**vars(cfg), "net": list(cfg.net)}}
        pol.save(model, scaler, meta, tmp)
        policy = pol.LearnedPolicy(model, scaler, meta)
        t0 = time.perf_counter()
        res = {**meta, **evaluation(policy, cfg.env_options, cfg.inertia_error, episodes)}
        res.update(eval_wall_s=time.perf_counter() - t0, curve=curve, machine=machine(), quick=bool(quick))
        atomic_write_json(tmp / "train.json", res)
        learning_curve(res, tmp / "learning_curve.png")
    if json:
        atomic_write_json(Path(json), res)
    _print(res)
    print(f"wrote {out}/ (policy.zip, policy.json, train.json, learning_curve.png)" + (f" and {json}" if json else ""))
    if video:
        print(f"wrote {_video(policy, cfg.env_options, Path(video), cfg.inertia_error)}")
    return 0


__all__ = ["QUICK", "STEPS", "HELD_OUT_SEED", "run", "evaluation", "batched_return", "machine"]
