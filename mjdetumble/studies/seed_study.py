"""A seed study: plan one case with several methods and seeds, and summarise how often each reaches the goal."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.problem import ROLLOUT_DT, PlanProblem, plan
from mjdetumble.util.atomic import atomic_write_json

SEED_STUDY_FORMAT = "mjdetumble-seed-study/1"


def seed_study(
    model: Model,
    case: Case,
    *,
    methods: dict[str, dict],
    seeds: list[int],
    out: str | Path | None = None,
    dt: float = ROLLOUT_DT,
    echo: Callable[[str], None] = print,
) -> dict:
    """Plan one case with several methods and seeds: how often and how fast each reaches the goal.

    Args:
        model: the physical model.
        case: the case.
        methods: method name -> planner options (e.g. ``{"pso": {"max_iter": 300}, "gn": {}}``).
        seeds: the seeds, each run with every method.
        out: JSON file rewritten atomically after every run (a crash keeps the runs done so far).
        dt: rollout step, s.
        echo: progress output.

    Returns:
        ``{"format", "case", "case_digest", "model_digest", "goal", "dt", "methods", "runs": [{method,
        seed, cost, reached, wall_s, rollouts, iterations, status}], "summary": {method: {runs,
        reached, best_cost, median_cost, median_wall_s, median_rollouts}}}``.
    """
    goal = float(case.pso["goal"])
    doc = {
        "format": SEED_STUDY_FORMAT,
        "case": case.name,
        "case_digest": case.digest,
        "model_digest": model.digest(),
        "goal": goal,
        "dt": dt,
        "methods": methods,
        "runs": [],
        "summary": {},
    }
    for seed in seeds:
        for method, opts in methods.items():
            problem = PlanProblem(model, case, dt=dt)
            p = plan(problem, method=method, seed=seed, **opts)
            run = {
                "method": method,
                "seed": int(seed),
                "cost": p.cost,
                "reached": bool(p.cost < goal),
                "wall_s": p.wall_s,
                "rollouts": p.rollouts,
                "iterations": p.iterations,
                "status": p.status,
            }
            doc["runs"].append(run)
            echo(
                f"  {case.name} {method:3s} seed {seed:3d}: J = {p.cost:.2e} ({'goal' if run['reached'] else 'NOT reached'}) "
                f"in {p.wall_s:6.1f} s, {p.rollouts:6d} rollouts, {p.iterations} iterations"
            )
            doc["summary"] = _seed_summary(doc["runs"])
            if out is not None:
                atomic_write_json(Path(out), doc)
    return doc


def _seed_summary(runs: list[dict]) -> dict:
    """Per method: runs, how many reached the goal, best and median J, median wall time and rollouts."""
    out = {}
    for method in dict.fromkeys(r["method"] for r in runs):
        rs = [r for r in runs if r["method"] == method]
        out[method] = {
            "runs": len(rs),
            "reached": sum(r["reached"] for r in rs),
            "best_cost": min(r["cost"] for r in rs),
            "median_cost": float(np.median([r["cost"] for r in rs])),
            "median_wall_s": float(np.median([r["wall_s"] for r in rs])),
            "median_rollouts": float(np.median([r["rollouts"] for r in rs])),
        }
    return out
