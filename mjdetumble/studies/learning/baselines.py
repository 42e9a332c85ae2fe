"""The baselines of DualArmDetumble-v1 (issue 28), one table per tier, evaluated in MuJoCo.

Tiers (``TIERS``): ``case1`` and ``case2``, the paper's captures (deterministic starts), and ``captures``, the
first ``captures`` held-out random captures of Case 1's family (``capture_seed=HELD_OUT_CAPTURE_SEED``,
``reset(options={"capture_index": j})``). Policies (``POLICIES``), all in the velocity mode:

- ``zero``: zero action, which in the velocity mode is the brake (the joints' rates driven to 0 with the rate loop's
  time constant, then held at rest relative to the base);
- ``random``: uniform actions in [-1, 1], seeded per episode;
- ``pd``: the brake plus a pull back to the start's angles, a_i = -(theta_i - theta_i(0)) / (4 T rate_scale): with the
  rate loop (time constant T) a critically damped joint PD, decoupled, with no model of the spin;
- ``reference``: the case's shipped plan tracked through the rate loop (``envs.reference.ReferencePolicy``); on the
  captures tier only with ``plan_captures`` (each held-out start planned by ``planning.capture.plan_capture``).

Every episode is one task of the one runner (``studies.robustness.runner.Runner``: this process, a pool, or Dask).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from envs.task import ENV_ID_V1, HELD_OUT_CAPTURE_SEED

FORMAT = "mjdetumble-baselines/1"
POLICIES = ("zero", "random", "pd", "reference")
RANDOM_EPISODES = 5  # random actions on a deterministic start: episodes (seeds 0..4)
# the tiers' env options (v1 defaults otherwise). Case 2 needs a short period and a faster, wider rate loop: its plan
# moves H9 at 0.69 rad/s and accelerates at 1.4 rad/s^2 in the first seconds (at the defaults the reference leaves
# H3's range within 3 s; at these it ends at f = 2.5e-4)
TIERS = {
    "case1": {"case": "case1"},
    "case2": {"case": "case2", "control_dt": 0.02, "rate_scale": 1.0, "rate_time_constant": 0.1},
    "captures": {"case": "case1", "scenario": "captures", "capture_seed": HELD_OUT_CAPTURE_SEED},
}


@dataclasses.dataclass(frozen=True)
class Episode:
    """One baseline episode (a runner task): tier, policy, episode index j (seed, or held-out capture j)."""

    tier: str
    policy: str
    j: int
    integrator: str = "fast"
    plan_json: dict | None = None  # captures tier, reference: the planned start's plan (``Plan.to_json``) and case


def held_out_capture(j: int):
    """Held-out start j as a Case.

    The capture the env draws for ``reset(options={"capture_index": j})`` with ``capture_seed=HELD_OUT_CAPTURE_SEED``
    (the same ``accept``: a draw with a singular closure is drawn again).
    """
    from mjdetumble.analytic.initial import initial_state
    from mjdetumble.model.captures import capture_case, draw_one
    from mjdetumble.model.params import load_model

    model = load_model()
    return capture_case(draw_one(HELD_OUT_CAPTURE_SEED, "case1", j, accept=lambda c: initial_state(model, c)))


def _pd(env) -> Callable:
    base = env.unwrapped
    task, sel = base.task, base.case.selected
    lay = base.observation_layout
    theta0 = {}

    def policy(obs):
        q = np.asarray(obs, float)[lay["joint_angles"]][sel]
        if "q0" not in theta0 or float(obs[lay["time_left"]][0]) >= task.episode_time - 1e-9:
            theta0["q0"] = q.copy()
        r = -(q - theta0["q0"]) / (4.0 * task.rate_time_constant)
        return np.clip(r / task.rate_scale, -1.0, 1.0).astype(np.float32)

    return policy


def _policy(name: str, env, j: int):
    n = env.action_space.shape[0]
    if name == "zero":
        return lambda obs: np.zeros(n, np.float32)
    if name == "random":
        rng = np.random.default_rng(j)
        return lambda obs: rng.uniform(-1.0, 1.0, n).astype(np.float32)
    if name == "pd":
        return _pd(env)
    from envs.reference import ReferencePolicy

    return ReferencePolicy(env)


def run_episode(ep: Episode) -> dict:
    """One episode in MuJoCo (the task the runner maps): its record."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)

    t0 = time.perf_counter()
    opts = dict(TIERS[ep.tier])
    reset_options = None
    if ep.tier == "captures":
        if ep.plan_json is not None:  # the planned held-out start, as a case of its own with its plan
            from mjdetumble.planning.plan_file import _plan_from_json
            from mjdetumble.planning.plan_schema import check_plan_data

            cap = held_out_capture(ep.j)
            opts = {"case": cap, "plan": _plan_from_json(check_plan_data(ep.plan_json, where=cap.name))}
        else:
            reset_options = {"capture_index": ep.j}
    env = gym.make(ENV_ID_V1, integrator=ep.integrator, **opts)
    try:
        policy = _policy(ep.policy, env, ep.j)
        obs, _ = env.reset(seed=ep.j, options=reset_options)
        ret, n, info = 0.0, 0, {}
        while True:
            obs, r, term, trunc, info = env.step(policy(obs))
            ret, n = ret + float(r), n + 1
            if term or trunc:
                break
    finally:
        env.close()
    return {"tier": ep.tier, "policy": ep.policy, "j": ep.j, "return": ret, "steps": n,
            "final_transverse_fraction": float(info["transverse_fraction"]), "is_success": bool(info["is_success"]),
            "termination_reason": str(info["termination_reason"]), "wall_s": time.perf_counter() - t0}


def episodes(*, captures: int, integrator: str = "fast", capture_plans: dict[int, dict] | None = None) -> list[Episode]:
    """The study's episodes: per tier and policy, one per deterministic start (``RANDOM_EPISODES`` for random)."""
    out = []
    for tier in TIERS:
        for pol in POLICIES:
            if tier == "captures":
                if pol == "reference":
                    out += [Episode(tier, pol, j, integrator, (capture_plans or {})[j]) for j in range(captures)
                            if j in (capture_plans or {})]
                else:
                    out += [Episode(tier, pol, j, integrator) for j in range(captures)]
            else:
                out += [Episode(tier, pol, j, integrator) for j in range(RANDOM_EPISODES if pol == "random" else 1)]
    return out


def summarize(records: list[dict]) -> dict:
    """Per tier and policy: return mean and std, success rate, median final f, mean length, episodes."""
    out: dict[str, dict] = {}
    for tier in TIERS:
        for pol in POLICIES:
            rs = [r for r in records if r["tier"] == tier and r["policy"] == pol]
            if not rs:
                continue
            ret = np.array([r["return"] for r in rs])
            out.setdefault(tier, {})[pol] = {
                "episodes": len(rs), "return_mean": float(ret.mean()), "return_std": float(ret.std()),
                "success_rate": float(np.mean([r["is_success"] for r in rs])),
                "final_transverse_fraction_median": float(np.median([r["final_transverse_fraction"] for r in rs])),
                "steps_mean": float(np.mean([r["steps"] for r in rs])),
                "terminated": sum(bool(r["termination_reason"]) for r in rs),
            }
    return out


def markdown(summary: dict, *, captures_planned: int, captures: int, planned_asked: bool = False) -> str:
    """The tables (one per tier) of docs/learning.md."""
    lines = []
    for tier, rows in summary.items():
        lines += [f"**{tier}**", "", "| policy | episodes | return (mean ± std) | success | median final f | "
                  "mean length (steps) | terminated |", "| --- | --- | --- | --- | --- | --- | --- |"]
        for pol, s in rows.items():
            lines.append(f"| {pol} | {s['episodes']} | {s['return_mean']:+.3f} ± {s['return_std']:.3f} | "
                         f"{100 * s['success_rate']:.0f} % | {s['final_transverse_fraction_median']:.2e} | "
                         f"{s['steps_mean']:.0f} | {s['terminated']} |")
        if tier == "captures" and "reference" not in rows:
            why = (f"0 of {captures} held-out starts planned" if captures_planned == 0 and planned_asked else
                   "not run (each held-out start needs its own plan: `--plan-captures`)")
            lines.append(f"| reference | - | {why} | | | | |")
        elif tier == "captures":
            lines.append(f"| (reference planned) | {captures_planned} of {captures} starts | | | | | |")
        lines.append("")
    lines.append("| PPO | - | trained on case1 only, with scripts/train.py --env v1 --mode velocity: see docs/learning.md, "
                 "'PPO on v1' (docs/learning_v1.json) | | | | |")
    return "\n".join(lines) + "\n"


__all__ = ["FORMAT", "POLICIES", "TIERS", "Episode", "run_episode", "episodes", "summarize", "markdown"]
