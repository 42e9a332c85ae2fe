"""Plan files and the planning scripts' inputs (issue 16): the plan schema, the recorded cost re-evaluated, plans never
written non-finite, the plan / plan_seeds / reconstruct flags and the plan job's own checks."""

import importlib.util
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from mjdetumble.planning.plan_file import PlanError, save_plan, shipped_plan_path
from mjdetumble.planning.plan_schema import DECISION_SCHEMA, FAMILY_SCHEMA, PLAN_SCHEMA, ROLLOUT_MIN_STEPS
from mjdetumble.planning.problem import PlanProblem, check_recorded_cost, finish_plan, load_plan
from mjdetumble.studies import inputs_doc
from mjdetumble.studies.jobs import plan as plan_job
from mjdetumble.studies.jobs import plan_seeds as seeds_job

ROOT = Path(__file__).resolve().parents[1]


def _shipped(name="case1") -> dict:
    """A shipped plan's content without its checksum (so that an edit reaches the field's own check)."""
    d = json.loads(shipped_plan_path(name).read_text())
    d.pop("checksum")
    return d


def _write(tmp_path, d) -> Path:
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(d))
    return p


def _set_x(d, i, v):
    """Edit x[i] and its copy in 'decision' alike (so the edit reaches the box and cost checks)."""
    d["x"][i] = v
    key, j = ("a6", i) if i < 8 else ("a7", i - 8) if i < 16 else ("p_f", i - 16)
    d["decision"][key][j] = v


# --- 1. the plan schema: one case per error kind -----------------------------------------------------------------
_SCHEMA_CASES = [
    # unknown keys, with the nearest valid key (top level, family, decision)
    (lambda d: d.__setitem__("costt", d.pop("cost")), r"unknown key 'costt'; did you mean 'cost'\?"),
    (lambda d: d["family"].__setitem__("start_trm_s", d["family"].pop("start_term_s")),
     r"unknown key \[family\]\.start_trm_s; did you mean 'start_term_s'\?"),
    (lambda d: d["decision"].__setitem__("a66", d["decision"].pop("a6")), r"unknown key \[decision\]\.a66"),
    (lambda d: d.pop("x"), r"missing key 'x'"),
    # strict types
    (lambda d: d.__setitem__("seed", True), r"'seed' must be an integer, got bool True"),
    (lambda d: d.__setitem__("seed", 2.5), r"'seed' must be an integer, got float 2.5"),
    (lambda d: d.__setitem__("rollouts", "many"), r"'rollouts' must be an integer, got str"),
    (lambda d: d.__setitem__("duration", True), r"'duration' must be a number, got bool True"),
    (lambda d: d["x"].__setitem__(3, "a"), r"'x\[3\]' must be a number, got str"),
    (lambda d: d.__setitem__("selected", "H2"), r"'selected' must be a list"),
    (lambda d: d.__setitem__("family", [1]), r"'family' must be a table"),
    # finite numbers and ranges
    (lambda d: d.__setitem__("cost", float("nan")), r"'cost' must be finite, got nan"),
    (lambda d: d.__setitem__("cost", -1.0), r"'cost' = -1.0 is outside \[0, 2\]"),
    (lambda d: d.__setitem__("cost", 1e308), r"'cost' = 1e\+308 is outside"),
    (lambda d: d["omega_s"].__setitem__(0, float("inf")), r"'omega_s\[0\]' must be finite"),
    (lambda d: d["history"].__setitem__(0, float("nan")), r"'history\[0\]' must be finite"),
    (lambda d: d.__setitem__("rollout_dt", 0.0), r"'rollout_dt' = 0.0 is outside \(0, 120\]"),
    (lambda d: d.__setitem__("rollout_dt", 1000.0), r"'rollout_dt' = 1000.0 is outside"),
    (lambda d: d["family"].__setitem__("duration", -1.0), r"\[family\]\.duration = -1.0 is outside"),
    (lambda d: d.__setitem__("peak_torque_nm", -3.0), r"'peak_torque_nm' = -3.0 is outside"),
    # lengths
    (lambda d: d["x"].pop(), r"'x' must have 24 entries, got 23"),
    (lambda d: d.__setitem__("torque_limit_nm", [1.0, 2.0, 3.0]), r"'torque_limit_nm' must have 8 entries, got 3"),
    (lambda d: d["family"]["center"].pop(), r"\[family\]\.center must have 8 entries"),
    # cross-field rules
    (lambda d: d["x"].__setitem__(0, d["x"][0] + 1e-3), r"'decision' does not repeat 'x'"),
    (lambda d: d["selected"].__setitem__(1, d["selected"][0]), r"8 distinct joints of H2..H15: a joint is repeated"),
    (lambda d: d["selected"].__setitem__(0, "H1"), r"unknown joint 'H1'"),
    (lambda d: d.__setitem__("rollout_dt", 100.0), r"'rollout_dt' 100 s is more than duration / 30 = 2 s"),
    (lambda d: d.__setitem__("rollout_dt", 2.5), r"too coarse to resolve the 60 s trajectory"),
]


@pytest.mark.parametrize("edit, pattern", _SCHEMA_CASES)
def test_the_plan_schema_refuses(tmp_path, edit, pattern):
    d = _shipped()
    edit(d)
    with pytest.raises(PlanError, match=pattern):
        load_plan(_write(tmp_path, d))


def test_schema_messages_name_the_file(tmp_path):
    d = _shipped()
    d["seed"] = 1.5
    p = _write(tmp_path, d)
    with pytest.raises(PlanError, match=rf"^plan file {p}: 'seed'"):
        load_plan(p)


def test_nulls_count_as_absent_and_old_optional_keys_may_be_missing(tmp_path):
    d = _shipped()
    for k in ("family_digest", "peak_torque_joint", "torque_limit_nm"):
        d[k] = None
    for k in ("decision", "omega_s_deg_s", "version", "iterations", "status", "message", "history"):
        d.pop(k)
    p = load_plan(_write(tmp_path, d))
    assert p.family_digest is None and p.torque_limit_nm is None and p.iterations == 0 and p.history.size == 0


# --- the checks that need the case and the model: box, recorded cost --------------------------------------------
@pytest.mark.parametrize(
    "edit, pattern",
    [
        (lambda d: _set_x(d, 0, 1e6), r"x\[0\] = 1e\+06 lies outside the planning box \[-30, 30\]"),
        (lambda d: _set_x(d, 20, -4.0), r"x\[20\] = -4 lies outside the planning box \[-3.14159, 3.14159\]"),
        (lambda d: d.__setitem__("cost", 1e-30), r"recorded cost J = 1e-30 differs from its re-evaluation J = 3.2996"),
        (lambda d: d.__setitem__("cost", 0.5), r"recorded cost J = 0.5 differs"),
        (lambda d: _set_x(d, 5, d["x"][5] + 1e-3), r"differs from its re-evaluation"),
    ],
)
def test_load_plan_checks_the_box_and_re_evaluates_the_cost(tmp_path, model, case1, edit, pattern):
    d = _shipped()
    edit(d)
    with pytest.raises(PlanError, match=pattern):
        load_plan(_write(tmp_path, d), case=case1, model=model)


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_the_shipped_plans_load_with_their_numbers(name, model):
    from mjdetumble.model.cases import load_case

    case, d = load_case(name), _shipped(name)
    p = load_plan(shipped_plan_path(name), case=case, model=model)
    assert p.cost == d["cost"] and p.rollout_dt == d["rollout_dt"] and p.seed == d["seed"]
    np.testing.assert_array_equal(p.x, d["x"])
    np.testing.assert_array_equal(p.omega_s, d["omega_s"])
    assert p.family == d["family"] and p.peak_torque_per_joint_nm == d["peak_torque_per_joint_nm"]
    J = check_recorded_cost(p, case=case, model=model)
    assert math.isclose(J, d["cost"], rel_tol=1e-6)
    assert load_plan(shipped_plan_path(name), case=case, model=model, family=None).cost == d["cost"]  # its own family


def test_tracking_and_fuel_use_the_one_cost_check(model, case1, tmp_path):
    """Every job finds its plan through planning.problem.resolve_plan, whose load re-evaluates the recorded cost."""
    import json

    from mjdetumble.planning.problem import check_recorded_cost, resolve_plan

    p = load_plan(shipped_plan_path("case1"))
    p.cost = 1e-30
    with pytest.raises(PlanError, match=r"^plan x.json: its recorded cost J = 1e-30 differs from its re-evaluation"):
        check_recorded_cost(p, case=case1, model=model, where="plan x.json")
    d = _shipped("case1")
    d["cost"] = 1e-30
    (tmp_path / "x.json").write_text(json.dumps(d))
    with pytest.raises(PlanError, match=r"its recorded cost J = 1e-30 differs from its re-evaluation"):
        resolve_plan(case1, model, tmp_path / "x.json")
    for module in ("studies/jobs/track.py", "studies/jobs/robustness.py", "studies/jobs/replan.py", "studies/jobs/fuel.py",
                   "studies/fuel/routes.py", "studies/fuel/study.py"):
        assert "resolve_plan(" in (ROOT / "mjdetumble" / module).read_text(), module


# --- 2. a plan whose cost or state is not finite is never written ---------------------------------------------------
@pytest.fixture(scope="module")
def plan_record(model, case1):
    return finish_plan(PlanProblem(model, case1, dt=2.0), np.zeros(24), method="gn", seed=0, wall_s=0, rollouts=0)


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("cost", float("nan"), r"'cost' must be finite"),
        ("omega_s", np.array([np.nan, 0.0, 0.0]), r"'omega_s\[0\]' must be finite"),
        ("theta_f", np.full(8, np.inf), r"'theta_f\[0\]' must be finite"),
        ("x", np.full(24, np.nan), r"'x\[0\]' must be finite"),
        ("rollout_dt", 100.0, r"more than duration / 30"),
        ("peak_torque_nm", float("nan"), r"'peak_torque_nm' must be finite"),
    ],
)
def test_save_plan_never_writes_a_bad_plan(tmp_path, plan_record, field, value, pattern):
    import dataclasses

    bad = dataclasses.replace(plan_record, **{field: value})
    out = tmp_path / "p.json"
    with pytest.raises(PlanError, match=rf"plan {out} \(not written\): .*{pattern}"):
        save_plan(bad, out)
    assert not out.exists()
    assert save_plan(plan_record, out).is_file()  # the good one is written, and reads back
    assert load_plan(out).cost == plan_record.cost


# --- the plan job: every option checked before any work ------------------------------------------------------------
@pytest.mark.parametrize(
    "options, message",
    [
        (dict(dt=100.0), r"--dt: 100 s is more than duration / 30 = 2 s"),
        (dict(dt=0.0), r"--dt: must be > 0"),
        (dict(dt=float("nan")), r"--dt: must be finite"),
        (dict(max_iter=0), r"--max-iter: must be > 0, got 0"),
        (dict(max_iter=-5), r"--max-iter: must be > 0"),
        (dict(max_iter=2.5), r"--max-iter: must be an integer"),
        (dict(max_iter=True), r"--max-iter: must be an integer"),
        (dict(seed=-1), r"--seed: must be >= 0"),
        (dict(restarts=-1), r"--restarts: must be >= 0"),
        (dict(wide_restarts=1.5), r"--wide-restarts: must be an integer"),
        (dict(coarse_dt="fast"), r"--coarse-dt: must be 'auto'"),
        (dict(coarse_dt=-1.0), r"--coarse-dt: must be 'auto'.*must be >= 0"),
        (dict(torque_limit=-1.0), r"--torque-limit: must be >= 0"),
        (dict(torque_limit=1e9), r"--torque-limit: must be <= 1e\+06"),
        (dict(start_term=0.0), r"--start-term: must be > 0"),
        (dict(start_term=100.0), r"start term must lie in \(0, 60\) s"),
        (dict(start="sideways"), r"--start: must be one of \['natural', 'rest', 'brake', 'auto'\], got 'sideways'"),
        (dict(start="rest", start_term=5.0), r"--start-term: the start term belongs to the natural and brake starts"),
        (dict(method="newton"), r"--method: must be one of \['gn', 'pso'\], got 'newton'"),
        (dict(figures="{tmp}/figs", no_figures=True), r"--figures: given with --no-figures"),
        (dict(out="{tmp}"), r"--out: .* is a folder, not a file"),
        (dict(out="{tmp}/afile/p.json"), r"--out: .*afile is a file, not a folder"),
        (dict(duration=-1.0), r"duration"),
        (dict(case="9"), r"unknown case '9'"),
    ],
)
def test_the_plan_job_refuses_before_any_work(tmp_path, capsys, options, message):
    (tmp_path / "afile").write_text("x")
    options = {k: (v.format(tmp=tmp_path) if isinstance(v, str) else v) for k, v in options.items()}
    out = options.pop("out", str(tmp_path / "p.json"))
    assert plan_job.run(**{"no_figures": "figures" not in options, **options, "out": out}) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "error: " in captured.err
    import re

    assert re.search(message, captured.err), captured.err
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(seeds=[-1]), r"--seeds: must be >= 0"),
        (dict(seeds=[1, 1]), r"--seeds: each value at most once, got 1 twice"),
        (dict(seeds=[]), r"--seeds: needs at least one value"),
        (dict(methods=["gn", "gn"]), r"--methods: each value at most once, got gn twice"),
        (dict(methods=["newton"]), r"--methods: must be one of \['gn', 'pso'\], got 'newton'"),
        (dict(pso_max_iter=0), r"--pso-max-iter: must be > 0"),
        (dict(pso_max_iter=True), r"--pso-max-iter: must be an integer"),
        (dict(json="{tmp}"), r"--json: .* is a folder, not a file"),
    ],
)
def test_the_seed_study_job_refuses_before_any_work(tmp_path, capsys, options, message):
    options = {k: (v.format(tmp=tmp_path) if isinstance(v, str) else v) for k, v in options.items()}
    assert seeds_job.run(**{"json": str(tmp_path / "s.json"), **options}) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and message.split(":")[0] in captured.err
    import re

    assert re.search(message, captured.err), captured.err
    assert not (tmp_path / "s.json").exists()


# --- the scripts' flags: argparse types, conflicts (usage errors, exit 2, before any work) ---------------------------
def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"_script_{name}", ROOT / f"scripts/{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def scripts():
    return {name: _script(name) for name in ("plan", "plan_seeds", "reconstruct")}


@pytest.mark.parametrize(
    "script, args, message",
    [
        ("plan", ["--max-iter", "0"], "argument --max-iter: must be > 0, got 0"),
        ("plan", ["--max-iter", "-5"], "argument --max-iter: must be > 0, got -5"),
        ("plan", ["--max-iter", "2.5"], "argument --max-iter: must be an integer, got '2.5'"),
        ("plan", ["--dt", "nan"], "argument --dt: must be finite"),
        ("plan", ["--dt", "-1"], "argument --dt: must be > 0"),
        ("plan", ["--seed", "x"], "argument --seed: must be an integer"),
        ("plan", ["--global-restarts", "-1"], "argument --global-restarts: must be >= 0"),
        ("plan", ["--torque-limit", "inf"], "argument --torque-limit: must be finite"),
        ("plan", ["--duration", "0"], "argument --duration: must be >= 1"),
        ("plan", ["--range-deg", "-3"], "argument --range-deg: must be >= 1"),
        ("plan", ["--start-term", "0"], "argument --start-term: must be > 0"),
        ("plan", ["--out", "{tmp}"], "argument --out: "),
        ("plan", ["--figures", "{tmp}/afile"], "argument --figures: "),
        ("plan", ["--case", "1", "--case-file", "x.toml"], "--case-file: not allowed with argument --case"),
        ("plan", ["--case", "2", "--case-file", "x.toml"], "not allowed with argument --case"),
        ("plan_seeds", ["--case", "1", "--case-file", "x.toml"], "--case-file: not allowed with argument --case"),
        ("plan", ["--method", "pso", "--restarts", "2"], "--restarts: options of the Gauss-Newton planner"),
        ("plan", ["--method", "pso", "--coarse-dt", "auto"], "--coarse-dt: options of the Gauss-Newton planner"),
        ("plan", ["--start", "rest", "--start-term", "5"],
         "--start-term: the start term belongs to the natural and brake starts"),
        ("plan", ["--no-figures", "--figures", "{tmp}/f"], "--figures: given with --no-figures"),
        ("plan_seeds", ["--seeds", "-1"], "argument --seeds: must be >= 0"),
        ("plan_seeds", ["--pso-max-iter", "0"], "argument --pso-max-iter: must be > 0"),
        ("plan_seeds", ["--methods", "gn", "--pso-max-iter", "5"], "--pso-max-iter: PSO's budget, given without pso"),
        ("plan_seeds", ["--json", "{tmp}"], "argument --json: "),
        ("reconstruct", ["--pairs", "0"], "argument --pairs: must be > 0"),
        ("reconstruct", ["--face-tol", "-0.1"], "argument --face-tol: must be > 0"),
        ("reconstruct", ["--approach-deg", "200"], "argument --approach-deg: must be <= 180"),
        ("reconstruct", ["--seed", "-2"], "argument --seed: must be >= 0"),
        ("reconstruct", ["--apply", "-1"], "argument --apply: must be >= 0"),
        ("reconstruct", ["--apply", "0", "--pairs", "5"], "--pairs: options of the search, given with --apply"),
        ("reconstruct", ["--model-file", "{tmp}/none.toml"], "argument --model-file: "),
        ("reconstruct", ["--out", "{tmp}/afile/r"], "argument --out: "),
    ],
)
def test_script_flags_are_usage_errors(tmp_path, capsys, scripts, script, args, message):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(SystemExit) as exc:
        scripts[script].main([a.format(tmp=tmp_path) for a in args])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # nothing written


def test_reconstruct_apply_without_a_report_fails_cleanly(tmp_path, scripts, capsys):
    model_file = tmp_path / "model.toml"
    model_file.write_text("x = 1\n")
    assert scripts["reconstruct"].main(["--out", str(tmp_path / "r"), "--apply", "0", "--model-file", str(model_file)]) == 2
    assert re.search(r"^error: --apply: .*r.json does not exist\n$", capsys.readouterr().err)  # exit 2: bad input
    assert model_file.read_text() == "x = 1\n"


def test_the_planning_scripts_end_through_run_main():
    for name in ("plan", "plan_seeds", "reconstruct"):
        assert re.search(r"sys\.exit\(run_main\(", (ROOT / f"scripts/{name}.py").read_text())


# --- docs/inputs.md lists the plan schema ----------------------------------------------------------------------------
def test_inputs_doc_lists_the_plan_schema():
    text = inputs_doc.render()
    for schema in (PLAN_SCHEMA, FAMILY_SCHEMA, DECISION_SCHEMA):
        assert all(f"| `{k}` |" in text for k in schema.keys())
    assert f"`duration` / {ROLLOUT_MIN_STEPS}" in text
    assert (ROOT / "docs/inputs.md").read_text() == text
