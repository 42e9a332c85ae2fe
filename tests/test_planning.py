"""The planning problem and plan files: format, atomic writes, case/model checks."""

import json

import numpy as np
import pytest

from mjdetumble.planning.plan_file import PLAN_FORMAT, PlanError, save_plan
from mjdetumble.planning.problem import PlanProblem, finish_plan, load_plan
from mjdetumble.planning.trajectory import N_VARS


@pytest.fixture(scope="module")
def problem(model, case1):
    return PlanProblem(model, case1, dt=2.0)


def test_plan_file_round_trip(problem, tmp_path, model, case1):
    x = np.zeros(N_VARS)
    p = finish_plan(problem, x, method="gn", seed=7, wall_s=1.5, rollouts=10)
    path = save_plan(p, tmp_path / "plan.json")
    d = json.loads(path.read_text())
    for key in ("case", "case_digest", "model_digest", "method", "seed", "x", "cost", "omega_s", "wall_s", "rollouts"):
        assert key in d
    assert d["format"] == PLAN_FORMAT and d["seed"] == 7 and len(d["decision"]["a6"]) == 8
    back = load_plan(path, case=case1, model=model)
    np.testing.assert_array_equal(back.x, x)
    assert back.cost == p.cost and back.case == "case1"
    assert not list(tmp_path.glob("*.tmp*"))


def test_plan_for_another_case_or_model_is_refused(problem, tmp_path, model, case1, case2):
    path = save_plan(finish_plan(problem, np.zeros(N_VARS), method="gn", seed=0, wall_s=0, rollouts=0), tmp_path / "p.json")
    with pytest.raises(PlanError, match="made for case 'case1'"):
        load_plan(path, case=case2)
    other = model.replace(mass=model.mass * 1.01)
    with pytest.raises(PlanError, match="another model"):
        load_plan(path, model=other)


def test_malformed_plan_files_are_refused(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(PlanError, match="not valid JSON"):
        load_plan(bad)
    bad.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(PlanError, match="not a"):
        load_plan(bad)
    bad.write_text(json.dumps({"format": PLAN_FORMAT, "x": [0.0] * 3}))
    with pytest.raises(PlanError, match="missing key 'case'"):
        load_plan(bad)


def test_gentleness_gradient_matches_finite_differences(problem):
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (2, N_VARS))
    g, grad = problem.gentle(x)
    k = 5
    e = np.zeros(N_VARS)
    e[k] = 1e-4
    fd = (problem.gentle(x + e)[0] - problem.gentle(x - e)[0]) / 2e-4
    np.testing.assert_allclose(grad[:, k], fd, rtol=1e-3)
    assert np.all(g > 0)


def test_start_pools(problem):
    from mjdetumble.planning.cost import FAILED_COST
    from mjdetumble.planning.optimizers.restarts import POOL_SPREAD_WIDE, start_pool

    w = problem.upper - problem.lower
    X, J = start_pool(problem, seed=0, size=7, kind="local")
    assert np.any(np.all(X == 0, axis=1)) and np.all(np.diff(J) >= 0) and np.all(J <= FAILED_COST)
    X, _ = start_pool(problem, seed=0, size=7, kind="wide")
    assert np.all(np.abs(X) <= POOL_SPREAD_WIDE * w / 2)
    X, _ = start_pool(problem, seed=0, size=7, kind="uniform")
    assert np.all((X >= problem.lower) & (X <= problem.upper))
    with pytest.raises(ValueError, match="unknown start pool kind"):
        start_pool(problem, seed=0, size=3, kind="gaussian")


def test_coarse_step_choice(model, case1):
    from mjdetumble.planning.family import case_family
    from mjdetumble.planning.optimizers.restarts import coarse_step

    p = PlanProblem(model, case1, dt=0.5)
    p.family = case_family(model, case1, p.state, start="rest")  # the paper's family
    x0 = np.zeros(N_VARS)
    assert coarse_step(p, x0, "auto") == 2.0  # Case 1's start agrees to ~1e-5 at 4 dt
    assert coarse_step(p, x0, None) is None and coarse_step(p, x0, 0.5) is None and coarse_step(p, x0, 1.0) == 1.0
    assert p.coarse_rollouts == 1 and p.rollouts == 2  # auto: one fine and one coarse rollout
    natural = PlanProblem(model, case1, dt=0.5)  # the case's family: the 12 s start term needs the finer 1 s step
    assert coarse_step(natural, x0, "auto") == 1.0 and natural.coarse_rollouts == 2


def test_gauss_newton_with_a_coarse_stage_plans_case1(model, case1):
    """The default planner reaches the goal on Case 1; the plan's J is the fine rollout's, with margin."""
    from mjdetumble.planning.problem import plan

    p = PlanProblem(model, case1)
    res = plan(p, method="gn", seed=0)
    goal = float(case1.pso["goal"])
    assert res.status == "goal reached" and res.cost < 0.1 * goal
    assert p.coarse_rollouts > res.rollouts / 2  # most rollouts at the coarse step
    check = PlanProblem(model, case1, dt=0.1).cost(res.x[None])[0]  # finer than planned: still below the goal
    assert check < goal
    assert "of them coarse" in res.message


def test_seed_study_file(model, case1, tmp_path):
    from mjdetumble.studies.seed_study import SEED_STUDY_FORMAT, seed_study

    out = tmp_path / "study.json"
    lines = []
    doc = seed_study(model, case1, methods={"gn": {}}, seeds=[4], out=out, echo=lines.append)
    on_disk = json.loads(out.read_text())
    assert on_disk == json.loads(json.dumps(doc))
    assert doc["format"] == SEED_STUDY_FORMAT and doc["case_digest"] == case1.digest
    (run,) = doc["runs"]
    assert run["method"] == "gn" and run["seed"] == 4 and run["reached"] and run["cost"] < doc["goal"]
    assert doc["summary"]["gn"]["reached"] == 1 and len(lines) == 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["--coarse-dt", "fast"], "argument --coarse-dt: must be 'auto', 0 (no coarse stage) or a step in s"),
        (["--coarse-dt", "-1"], "argument --coarse-dt: must be 'auto', 0 (no coarse stage) or a step in s; must be >= 0"),
        (["--wide-restarts", "-2"], "argument --wide-restarts: must be >= 0, got -2"),
        (["--dt", "0"], "argument --dt: must be > 0"),
        (["--seed", "-1"], "argument --seed: must be >= 0"),
    ],
)
def test_plan_cli_refuses_bad_options(tmp_path, args, message):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "p.json"
    res = subprocess.run(
        [sys.executable, str(root / "scripts/plan.py"), "--case", "1", "--out", str(out), *args], capture_output=True, text=True
    )
    assert res.returncode == 2 and message in res.stderr
    assert not out.exists()


def test_plan_file_is_the_format_and_the_problem_checks_against_it():
    """Issue 26: plan_file.py is the file format only (no planning problem), problem.py checks plans against one."""
    from mjdetumble.planning import plan_file as F
    from mjdetumble.planning import problem as P

    assert {"Plan", "PlanError", "PLAN_FORMAT", "save_plan", "read_plan", "shipped_plan_path"} <= set(vars(F))
    assert not {"load_plan", "finish_plan", "check_recorded_cost", "PlanProblem"} & set(vars(F))
    assert {"load_plan", "finish_plan", "check_recorded_cost", "PlanProblem", "plan", "planned_motion"} <= set(vars(P))
    assert not hasattr(P, "__all__") and not hasattr(P, "seed_study")  # no re-exports


def test_plan_job_writes_the_plan_and_returns_the_exit_code(tmp_path, capsys):
    """The job of scripts/plan.py, called as the library: str paths, the printed summary, exit 0 at the goal."""
    from mjdetumble.planning.plan_file import unconverged_path
    from mjdetumble.studies.jobs.plan import run

    out = tmp_path / "p.json"
    code = run(case="1", out=str(out), dt=1.0, no_figures=True)
    printed = capsys.readouterr().out
    written = out if out.exists() else unconverged_path(out)  # a plan that missed the goal: only under that name
    p = load_plan(written)
    assert code == (0 if p.cost < 1e-8 else 3) and p.method == "gn" and p.rollout_dt == 1.0
    assert out.exists() == (code == 0) and unconverged_path(out).exists() == (code == 3)
    assert printed.startswith("planning case1") and f"-> {written}" in printed
