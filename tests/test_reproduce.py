"""Tests of the one-command reproduction (issue 10): steps, cache, comparison, and the honesty check of the report."""

from __future__ import annotations

import copy
import dataclasses
import importlib
import importlib.util
import json
import os
import time
import warnings
from pathlib import Path

import pytest

from mjdetumble import reproduce as R
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.digest import relative_name

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def _load(path: Path) -> dict:
    return json.loads(path.read_text())


def _module_file(name: str) -> str:
    """A module's file relative to the checkout, as the library finds it (a module may be a file or a package)."""
    return relative_name(Path(importlib.util.find_spec(name).origin))


@pytest.mark.parametrize("mode", R.MODES)
def test_steps_are_well_formed(mode, tmp_path):
    steps = R.steps(mode)
    names = [s.name for s in steps]
    assert len(names) == len(set(names))
    for i, s in enumerate(steps):
        assert set(s.deps) <= set(names[:i]), f"{s.name}: dependencies must come first"
        assert (s.job is None) != (s.call is None)
        if s.call is not None:
            assert s.call in R.CALLS
        options = s.resolved_options(tmp_path)  # every placeholder resolves
        assert not any("{" in str(v) for v in options.values())
        assert s.command(tmp_path).startswith("python ")
    # what the issue asks for: both cases' plans, tracking, 1 % and 3 % sweeps, fuel, cross-validation
    assert {"initial", "plan_case1_gn", "plan_case2_gn", "track_case1", "track_case2", "robustness_case1", "fuel_case1",
            "crossval"} <= set(names)
    if mode == "full":
        assert {"plan_case1_pso", "plan_case2_pso", "robustness_case2", "fuel_case2"} <= set(names)
    rob = next(s for s in steps if s.name == "robustness_case1")
    assert dict(rob.options)["error"] == [0.01, 0.03]
    with pytest.raises(R.ReproduceError):
        R.steps("medium")


@pytest.mark.parametrize("job", sorted({s.job for s in R.steps("full") if s.job}))
def test_every_job_takes_the_options_its_steps_give(job):
    """Each job is a library function run(**options) whose keywords are its script's argparse dest names."""
    module = importlib.import_module(f"{R.JOB_PACKAGE}.{job}")
    params = {f.name for f in dataclasses.fields(module.OPTIONS)}  # run(**options) takes the options' fields
    for mode in R.MODES:
        for s in R.steps(mode):
            if s.job == job:
                assert {k for k, _ in s.options} <= set(params), f"{s.name}: options the job does not take"


@pytest.mark.parametrize("mode", R.MODES)
def test_commands_are_those_a_user_types(mode):
    """The printed command of each step is the script's command line for the same options (as the summaries record it)."""
    committed = DOCS / f"reproduction_{mode}.json"
    if not committed.is_file():
        pytest.skip(f"no committed {committed.name}")
    recorded = {n: s["command"] for n, s in _load(committed)["steps"].items()}
    work = ROOT / "out" / "reproduce" / mode
    assert {s.name: s.command(work) for s in R.steps(mode)} == recorded
    plan = next(s for s in R.steps(mode) if s.name == "plan_case1_gn")
    assert plan.command(work).startswith("python scripts/plan.py --case 1 --method gn")


def test_a_step_depends_on_the_modules_its_job_imports():
    track = next(s for s in R.steps("quick") if s.name == "track_case1")
    files = {relative_name(p) for p in R.step_sources(track)}
    wanted = {_module_file(m) for m in ("mjdetumble.studies.jobs.track", "mjdetumble.studies.tracking", "mjdetumble.sim.plant",
                                        "mjdetumble.planning.optimizers")}
    assert wanted | {"mjdetumble/model/data/model.toml", "assets/scene.xml"} <= files
    assert _module_file("mjdetumble.reproduce") not in files and _module_file("mjdetumble.studies.fuel") not in files
    initial = next(s for s in R.steps("quick") if s.name == "initial")
    initial_files = {relative_name(p) for p in R.step_sources(initial)}
    assert {_module_file("mjdetumble.analytic.kinematics"), "mjdetumble/model/data/cases/case1.toml"} <= initial_files


def _fake_steps(monkeypatch, calls, value):
    def write(folder):
        calls.append(Path(folder).name)
        return atomic_write_json(Path(folder) / "r.json", {"value": value[0]})

    monkeypatch.setitem(R.CALLS, "fake", write)
    return [
        R.Step("a", "a library call", "r.json", call="fake"),
        R.Step("b", "depends on a", "r.json", call="fake", deps=("a",)),
        R.Step("gone", "a job that is not there", "x.json", job="no_such_job"),
        R.Step("after_gone", "depends on a skipped step", "r.json", call="fake", deps=("gone",)),
        R.Step("bad", "a job that exits 2", "metrics.json", job="track", options=(("case", "99"), ("out", "{out}"))),
    ]


def test_run_steps_caches_skips_and_reports_failures(tmp_path, monkeypatch):
    calls: list[str] = []
    value = [1.5]
    steps = _fake_steps(monkeypatch, calls, value)
    lines: list[str] = []
    rec = R.run_steps(steps, tmp_path, jobs=2, echo=lines.append)
    assert {n: r.status for n, r in rec.items()} == {"a": "done", "b": "done", "gone": "skipped", "after_gone": "skipped",
                                                     "bad": "failed"}
    assert "no_such_job" in rec["gone"].reason and "gone" in rec["after_gone"].reason
    # the job ran in a worker process: its exit code and its output (into the log and the progress lines)
    assert "exit status 2" in rec["bad"].reason and "error" in (tmp_path / "logs" / "bad.log").read_text()
    assert any(ln.startswith("  bad | ") and "99" in ln for ln in lines)
    assert sorted(calls) == ["a", "b"] and any("[a] done" in ln for ln in lines)
    # a rerun redoes nothing that finished
    rec = R.run_steps(steps, tmp_path, jobs=1, echo=lines.append)
    assert rec["a"].status == rec["b"].status == "cached" and sorted(calls) == ["a", "b"]
    # a result file changed after the run is not trusted: redone (same content, so its dependent stays cached)
    atomic_write_json(tmp_path / "a" / "r.json", {"value": -1.0})
    rec = R.run_steps(steps, tmp_path, jobs=1, echo=lines.append)
    assert (rec["a"].status, rec["b"].status) == ("done", "cached")
    # a step redone with another result redoes its dependents
    value[0] = 2.5
    rec = R.run_steps(steps, tmp_path, jobs=1, force=True, echo=lines.append)
    assert (rec["a"].status, rec["b"].status) == ("done", "done")
    value[0] = 3.5
    record = tmp_path / "cache" / "a.json"
    record.write_text(json.dumps({**_load(record), "key": "stale"}))  # as if a's code had changed
    rec = R.run_steps(steps, tmp_path, jobs=1, echo=lines.append)
    assert (rec["a"].status, rec["b"].status) == ("done", "done") and _load(tmp_path / "b" / "r.json")["value"] == 3.5
    with pytest.raises(R.ReproduceError, match="precede"):
        R.run_steps(steps[1:], tmp_path, echo=lines.append)


def test_step_key_follows_options_and_dependency_results(tmp_path, monkeypatch):
    steps = _fake_steps(monkeypatch, [], [1.0])
    R.run_steps(steps[:2], tmp_path, echo=lambda _: None)
    b = steps[1]
    k0 = R.step_key(b, work=tmp_path)
    assert R.step_key(b, work=tmp_path) == k0
    assert R.step_key(R.Step("b", "b", "r.json", call="fake", deps=("a",), options=(("x", True),)), work=tmp_path) != k0
    atomic_write_json(tmp_path / "a" / "r.json", {"value": 3.0})
    assert R.step_key(b, work=tmp_path) != k0


def test_code_digest_covers_the_package_but_not_the_report_code():
    from mjdetumble.util.digest import package_files

    files = {relative_name(p) for p in package_files(exclude=("reproduce",))}
    assert _module_file("mjdetumble.studies.jobs.track") in files and "mjdetumble/model/data/model.toml" in files
    assert not any(f.startswith("mjdetumble/reproduce/") for f in files)
    assert len(R.code_digest()) == 64


def _summary(**results) -> dict:
    return {"results": results}


def test_compare_flags_what_was_not_reproduced():
    a = _summary(plan={"c": {"cost": 1e-3, "rollouts": 233, "status": "goal reached", "wall_s": 10.0}},
                 track={"c": {"err": [9.5e-6, 1.0], "wall_s": 3.0}})
    assert R.compare(a, copy.deepcopy(a)) == []
    b = copy.deepcopy(a)
    b["plan"] = None
    b["results"]["plan"]["c"]["wall_s"] = 99.0  # wall times are not compared
    b["results"]["track"]["c"]["err"][0] *= 1 + 1e-7  # within the simulation tolerance
    assert R.compare(a, b) == []
    b["results"]["plan"]["c"]["cost"] *= 1 + 1e-7  # beyond the analytic tolerance
    b["results"]["plan"]["c"]["rollouts"] = 234
    b["results"]["track"]["c"]["err"][1] = 1.01
    b["results"]["track"]["c"]["new"] = 1
    del b["results"]["plan"]["c"]["status"]
    bad = R.compare(a, b)
    assert len(bad) == 5
    assert any(s.startswith("plan.c.cost") for s in bad) and any(s.startswith("plan.c.rollouts") for s in bad)
    assert any("track.c.err.1" in s for s in bad) and any("missing" in s for s in bad) and any("new" in s for s in bad)


def _versions(summary: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in summary.get("environment", {}).items())


def test_compare_across_versions_uses_the_physical_table():
    """Issue 24: other library versions compare each number at its row of tolerances.toml, not at roundoff."""
    a = {"environment": {"mujoco": "4.0.1"},
         "results": {"track": {"c": {"max_joint_rate_locked_rad_s": 6.98668e-08, "transverse_fraction": 2.1e-6, "kp": 50.0,
                                     "final_omega_s_deg_s": [4.993835, 7e-6, 7.7e-6]}},
                     "plan": {"c_gn": {"cost": 3e-12, "iterations": 10, "rollouts": 217, "seed": 0}},
                     "robustness": {"c": {"levels": {"0.01": {"ok": 2, "transverse_fraction": {"median": 4.0e-3}}}}}}}
    b = copy.deepcopy(a)
    b["environment"] = {"mujoco": "4.2.0"}
    t = b["results"]["track"]["c"]
    t["max_joint_rate_locked_rad_s"] = 6.98712e-08  # measured with mujoco 4.2.0: a floor, 6.3e-5 relative
    b["results"]["plan"]["c_gn"].update(cost=7e-10, iterations=12, rollouts=250)  # effort not compared; both below the goal
    assert not R.same_environment(a, b)
    assert len(R.compare(a, b, across=False)) == 4  # at roundoff these are all changes
    assert R.compare(a, b) == []  # the environments differ: the physical table
    t["transverse_fraction"] *= 1.01  # a floor off by 1 %: more than 0.1 %
    t["final_omega_s_deg_s"][0] *= 1 + 1e-4  # the spin off by 1e-4: more than 1e-5
    b["results"]["plan"]["c_gn"]["cost"] = 2e-8  # above the goal
    b["results"]["plan"]["c_gn"]["seed"] = 1  # integers stay exact
    b["results"]["robustness"]["c"]["levels"]["0.01"]["ok"] = 1
    bad = R.compare(a, b)
    assert sorted(x.split(":")[0] for x in bad) == sorted([
        "track.c.transverse_fraction", "track.c.final_omega_s_deg_s.0", "plan.c_gn.cost", "plan.c_gn.seed",
        "robustness.c.levels.0.01.ok"])
    b["results"]["track"]["c"]["unknown_float"] = 1.0
    a["results"]["track"]["c"]["unknown_float"] = 1.0
    assert any("no cross-version tolerance" in x for x in R.compare(a, b))


@pytest.mark.parametrize("mode", R.MODES)
def test_every_committed_number_has_a_cross_version_row(mode):
    committed = _load(DOCS / f"reproduction_{mode}.json")
    floats = [".".join(p) for p, v in R.summary.leaves(committed["results"])
              if isinstance(v, float) and not p[-1].endswith("wall_s")]
    assert floats and [n for n in floats if R.summary.tolerance_for(n) is None] == []


def test_every_cross_version_row_is_used_and_explained():
    names = [".".join(p) for mode in R.MODES for p, _ in R.summary.leaves(_load(DOCS / f"reproduction_{mode}.json")["results"])]
    for row in R.summary.cross_version_tolerances():
        assert len(row.meaning) > 40 and (not row.compare or row.rel >= 0 and row.abs >= 0)
        assert any(row.matches(n) for n in names), f"no committed number matches {row.match}"


def test_report_renders_without_a_full_run():
    text = R.render_report(None, None)
    assert "Not run yet" in text and "scripts/reproduce.py --quick" in text


def test_the_package_works_without_the_shared_folder():
    folder = Path(R.__file__).parent
    for f in [*folder.glob("*.py"), *folder.glob("*.md"), *folder.glob("*.toml")]:
        src = f.read_text()
        assert "../shared" not in src and "shared/" not in src, f
    paper = R.paper()  # the paper's numbers come from the packaged case files
    assert paper["cases"]["case1"]["reference"]["tracking_error_deg_s"] == 5e-6
    assert paper["inertia_errors"] == [0.01, 0.03]


def test_the_report_prose_is_data():
    """Issue 15: the report's fixed text lives in the templates and data files, not in the code."""
    folder = Path(R.__file__).parent
    code = "".join(f.read_text() for f in folder.glob("*.py"))
    for phrase in ("MuJoCo's soft welds take up", "The title's claim, measured", "near-uniaxial as in the paper",
                   "Does it reproduce the paper?", "reruns this and compares every value"):
        assert phrase not in code, phrase
        assert any(phrase in f.read_text() for f in [*folder.glob("*.md"), *folder.glob("*.toml")]), phrase


def test_committed_report_is_rendered_from_the_committed_summaries():
    """docs/reproduction.md is exactly what its JSON summaries render to: no number in it was typed by hand."""
    quick = _load(DOCS / "reproduction_quick.json")
    full_path = DOCS / "reproduction_full.json"
    full = _load(full_path) if full_path.is_file() else None
    assert quick["format"] == R.FORMAT and quick["mode"] == "quick"
    md = (DOCS / "reproduction.md").read_text()
    assert md == R.render_report(full, quick), "docs/reproduction.md is stale: rerun python scripts/reproduce.py --quick"
    assert R.quick_section(quick) in md
    for f in (full or {}).get("figures", []):
        assert (DOCS / R.FIGURE_DIR / f).is_file(), f


def test_quick_run_reproduces_the_committed_report(tmp_path):
    """Issue 10 honesty check: a fresh --quick run gives every number of the committed quick section (TOLERANCES)."""
    committed = _load(DOCS / "reproduction_quick.json")
    lines: list[str] = []
    options = {"mode": "quick", "out": tmp_path / "work", "docs": tmp_path / "docs", "jobs": 2, "echo": lines.append}
    assert R.reproduce(**options) == 0, "\n".join(lines[-60:])
    fresh = _load(tmp_path / "docs" / "reproduction_quick.json")
    assert all(s["status"] == "done" for s in fresh["steps"].values())
    across = not R.same_environment(committed, fresh)
    versions = f"committed {_versions(committed)}; fresh {_versions(fresh)}"
    if os.environ.get("MJDETUMBLE_ENVIRONMENT") == "locked":
        assert not across, f"make test installed requirements/lock.txt, yet the versions differ ({versions}): regenerate it"
    if across:  # another install (make test-latest): every number at its physical tolerance (tolerances.toml)
        warnings.warn(f"reproduction compared across versions at mjdetumble/reproduce/tolerances.toml: {versions}", stacklevel=1)
    bad = R.compare(committed, fresh)
    how = "physical tolerances (tolerances.toml)" if across else "roundoff (config.TOLERANCES)"
    assert not bad, (f"the committed quick report is not reproduced at {how}, {versions} "
                     "(rerun python scripts/reproduce.py --quick):\n" + "\n".join(bad))
    # resumable: a second run redoes nothing and renders the same numbers
    t0 = time.perf_counter()
    assert R.reproduce(**options) == 0 and time.perf_counter() - t0 < 30, "\n".join(lines[-20:])
    second = _load(tmp_path / "docs" / "reproduction_quick.json")
    assert all(s["status"] == "cached" for s in second["steps"].values())
    assert second["results"] == fresh["results"]
    assert R.quick_section(second) in (tmp_path / "docs" / "reproduction.md").read_text()
