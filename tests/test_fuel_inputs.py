"""The fuel study's inputs (issue 16): the thruster schema, the flags, the plans read back, and the outputs."""

import json
import re
import signal
import subprocess
import sys
import time
import tomllib
from importlib import resources
from pathlib import Path

import pytest

from mjdetumble.model.cases import load_case
from mjdetumble.model.params import load_model
from mjdetumble.model.schema import SchemaError
from mjdetumble.planning.plan_file import PlanError, shipped_plan_path
from mjdetumble.planning.problem import check_recorded_cost, resolve_plan
from mjdetumble.studies import fuel
from mjdetumble.studies.fuel.schema import THRUSTER_SCHEMA, field
from mjdetumble.studies.jobs import fuel as fuel_job

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts/fuel.py"
_THREE = "[[three_axis]]\nname = 'x'\naxis = [1, 0, 0]\n[[three_axis]]\nname = 'y'\naxis = [0, 1, 0]\n[[three_axis]]\nname = "


def _packaged() -> dict:
    return tomllib.loads(resources.files("mjdetumble").joinpath("model/data/thrusters.toml").read_text())


# --- the thruster schema: one case per error kind ------------------------------------------------------
@pytest.mark.parametrize(
    "text, pattern",
    [
        # unknown keys and tables, with the nearest valid key
        ("[pair]\nispp = 300.0\n", r"bad.toml: unknown key \[pair\]\.ispp; did you mean 'isp'\?"),
        ("[pair]\nthrust = 5.0\n", r"unknown key \[pair\]\.thrust; valid keys: isp, lever_arm, max_torque"),
        ("[Pair]\nisp = 300.0\n", r"unknown key 'Pair'; did you mean 'pair'\?"),
        ("[thrusterz]\nx = 1\n", r"unknown key 'thrusterz'; valid keys: pair, three_axis"),
        ("[[three_axis]]\nname = 'x'\naxs = [1, 0, 0]\n", r"unknown key \[three_axis\[0\]\]\.axs; did you mean 'axis'"),
        ("[aligned]\naxis = [1, 0, 0]\n", r"unknown key \[aligned\]\.axis"),  # p1 comes from the plan
        ("[stop]\ntreshold = 1.0\n", r"unknown key \[stop\]\.treshold"),
        ("[lock]\nsolrefs = [0.002, 1.0]\n", r"\[lock\]\.solrefs; did you mean 'solref'"),
        # strict types
        ("[pair]\nisp = true\n", r"\[pair\]\.isp must be a number, got bool True"),
        ("[pair]\nisp = 'high'\n", r"\[pair\]\.isp must be a number, got str 'high'"),
        ("[lock]\nsolref = [true, 1]\n", r"\[lock\]\.solref\[0\] must be a number, got bool True"),
        ("[lock]\nsolref = 'stiff'\n", r"\[lock\]\.solref must be a list, got str"),
        ("[[three_axis]]\nname = 3\naxis = [1, 0, 0]\n", r"\[three_axis\[0\]\]\.name must be a string, got int 3"),
        ("[[three_axis]]\nname = 'a'\naxis = [1, 0, true]\n", r"\[three_axis\[0\]\]\.axis\[2\] must be a number, got bool"),
        ("pair = 5\n", r"'pair' must be a table, got int 5"),
        ("three_axis = 5\n", r"\[\[three_axis\]\] must be a non-empty array of tables"),
        ("three_axis = []\n", r"\[\[three_axis\]\] must be a non-empty array of tables"),
        # non-finite and out-of-range numbers, with the bound's reason
        ("[pair]\nisp = nan\n", r"\[pair\]\.isp must be finite, got nan"),
        ("[stop]\nmax_time = inf\n", r"\[stop\]\.max_time must be finite"),
        ("[pair]\nisp = 1e308\n", r"\[pair\]\.isp = 1e\+308 is outside \[10, 10000\] s \(specific impulse"),
        ("[pair]\nlever_arm = 0\n", r"\[pair\]\.lever_arm = 0 is outside \[0.01, 20\] m"),
        ("[aligned]\nmax_torque = 0\n", r"\[aligned\]\.max_torque = 0 is outside \(0, 10000\] N m"),
        ("[control]\ntime_constant = 0\n", r"\[control\]\.time_constant = 0 is outside \(0, 1000\]"),
        ("[control]\ncontrol_dt = 20.0\n", r"\[control\]\.control_dt = 20.0 is outside \(0, 10\]"),
        ("[stop]\nrate_threshold_deg_s = 1e308\n", r"\[stop\]\.rate_threshold_deg_s = 1e\+308 is outside \(0, 10\] deg/s"),
        ("[stop]\nsettle = -0.1\n", r"\[stop\]\.settle = -0.1 is outside \[0, 60\]"),  # issue 16 item 3: not skipped
        ("[stop]\nverify = -1.0\n", r"\[stop\]\.verify = -1.0 is outside \[0, 3600\]"),
        ("[lock]\nsolref = [-100.0, -10.0]\n", r"\[lock\]\.solref\[0\] = -100.0 is outside \(0, 10\]"),
        # lengths
        ("[[three_axis]]\nname = 'a'\naxis = [1, 0]\n", r"\[three_axis\[0\]\]\.axis must have 3 entries, got 2"),
        ("[lock]\nsolref = [0.002]\n", r"\[lock\]\.solref must have 2 entries, got 1"),
        # cross-field rules (checked on the merged settings, which name every file merged)
        ("[[three_axis]]\nname = 'a'\naxis = [0, 0, 0]\n", r"thrusters.toml \+ .*bad.toml: \[three_axis\[0\]\]\.axis .* zero"),
        ("[[three_axis]]\nname = 'a'\naxis = [1, 0, 0]\n[[three_axis]]\nname = 'b'\naxis = [2, 0, 0]\n", r"do not span 3-D"),
        (_THREE + "'z'\naxis = [1, 1, 0.001]\n", r"do not span 3-D \(sigma_min / sigma_max = 0.000"),  # nearly dependent
        (_THREE + "'x'\naxis = [0, 0, 1]\n", r"\[three_axis\[2\]\]\.name = 'x' repeats a pair name"),
        ("[aligned]\nname = 'y'\n", r"\[aligned\]\.name = 'y' repeats a pair name"),  # one plant holds both sets
        (_THREE + "'z z'\naxis = [0, 0, 1]\n", r"\[three_axis\[2\]\]\.name = 'z z' must be letters, digits"),
        ("[control]\ncontrol_dt = 0.0003\n", r"\[control\]\.control_dt \(0.0003 s\) must be a positive multiple of the plant"),
        ("[control]\ntime_constant = 0.01\n", r"\[control\]\.time_constant = 0.01 s is shorter than the command period"),
        ("[stop]\nsettle = 0.0007\n", r"\[stop\]\.settle \(0.0007 s\) must be a positive multiple of the plant timestep"),
        ("[stop]\nsettle = 0.0025\n", r"\[stop\]\.settle .* multiple of the reference step control_dt / 10"),
        ("[stop]\nverify = 0.52\n", r"\[stop\]\.verify \(0.52 s\) must be a positive multiple of the command period"),
        ("[lock]\nsolref = [0.0005, 1.0]\n", r"\[lock\]\.solref\[0\] = 0.0005 s is below 2 plant steps"),
        # the file itself
        ("not toml = = 1", r"thruster file .*bad.toml: not valid TOML"),
    ],
)
def test_thruster_file_refused(tmp_path, text, pattern):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(fuel.FuelConfigError, match=pattern):
        fuel.load_config(f)


def test_a_case_table_is_checked_with_its_key_path(tmp_path):
    case1 = (ROOT / "mjdetumble/model/data/cases/case1.toml").read_text()
    for table, pattern in [("[thrusters.pair]\nispp = 1.0\n", r"mycase.toml\): unknown key \[thrusters\.pair\]\.ispp; did you"),
                           ("[thrusters]\nisp = 300.0\n", r"unknown key \[thrusters\]\.isp; valid keys: pair"),
                           ("[thrusters.stop]\nverify = -1.0\n", r"\[thrusters\.stop\]\.verify = -1.0 is outside")]:
        f = tmp_path / "mycase.toml"
        f.write_text(case1 + "\n" + table)
        with pytest.raises(fuel.FuelConfigError, match=pattern):
            fuel.load_config(case=load_case(f))


def test_merged_settings_need_every_required_key():
    d = _packaged()
    del d["stop"]["verify"]
    with pytest.raises(fuel.FuelConfigError, match=r"<dict>: missing key \[stop\]\.verify"):
        fuel.config_from_dict(d)
    assert issubclass(fuel.FuelConfigError, SchemaError) and issubclass(fuel.FuelConfigError, ValueError)


def test_valid_thruster_settings_are_unchanged(tmp_path):
    """The packaged settings, as the loader read them before the schema (issue 16: valid inputs keep their values)."""
    c = fuel.load_config()
    assert c.to_json() == {
        "three_axis": {"name": "three_axis", "pairs": [
            {"name": n, "axis": a, "max_torque": 8.5, "lever_arm": 0.85, "isp": 220.0, "max_thrust": 10.0}
            for n, a in (("x", [1.0, 0.0, 0.0]), ("y", [0.0, 1.0, 0.0]), ("z", [0.0, 0.0, 1.0]))]},
        "aligned": {"name": "p1", "axis": "p1 of the plan", "max_torque": 8.5, "lever_arm": 0.85, "isp": 220.0,
                    "max_thrust": 10.0},
        "time_constant_s": 1.0, "control_dt_s": 0.05,
        "stop": {"rate_threshold_deg_s": 0.001, "max_time_s": 1200.0, "settle_s": 0.1, "verify_s": 5.0},
        "lock_solref": [0.002, 1.0], "g0": 9.80665, "source": "mjdetumble/model/data/thrusters.toml",
    }
    assert fuel.config_from_dict(_packaged(), source=c.source).to_json() == c.to_json()
    assert all(isinstance(v, float) for v in (c.time_constant, c.control_dt, c.stop.settle, *c.lock_solref))
    # integers are numbers, a pair overrides [pair], and a [[three_axis]] replaces the whole set
    f = tmp_path / "ok.toml"
    f.write_text("[pair]\nisp = 300\n[[three_axis]]\nname = 'a'\naxis = [0, 3, 4]\nmax_torque = 2\n"
                 "[[three_axis]]\nname = 'b'\naxis = [1, 0, 0]\n[[three_axis]]\nname = 'c'\naxis = [0, 0, 1]\n"
                 "[stop]\nsettle = 0\nverify = 0\n")
    c2 = fuel.load_config(f)
    assert c2.three_axis.names == ["a", "b", "c"] and c2.three_axis.pairs[0].axis.tolist() == [0.0, 0.6, 0.8]
    assert [p.max_torque for p in c2.three_axis.pairs] == [2.0, 8.5, 8.5] and c2.aligned_template.isp == 300.0
    assert (c2.stop.settle, c2.stop.verify) == (0.0, 0.0)


def test_every_thruster_field_is_documented_with_its_range():
    for f in THRUSTER_SCHEMA.fields:
        assert f.doc or f.table.doc, f.key
        for g in (f.table.fields if f.table else ()):
            assert g.doc and (g.kind == "string" or g.range_text()), f"{f.key}.{g.key}"


# --- flags: exit status 2, the flag named, before any work ---------------------------------------------
@pytest.mark.parametrize(
    "argv, pattern",
    [
        (["--max-torque", "-1"], r"argument --max-torque: must be > 0, got -1"),
        (["--max-torque", "nan"], r"argument --max-torque: must be finite"),
        (["--max-torque", "1e308"], r"argument --max-torque: must be <= 10000"),
        (["--threshold", "x"], r"argument --threshold: must be a number, got 'x'"),
        (["--threshold", "0"], r"argument --threshold: must be > 0"),
        (["--routes", "A_rate,A_rate"], r"argument --routes: a route is named twice"),
        (["--routes", "A_rate,C"], r"argument --routes: unknown route\(s\) \['C'\]"),
        (["--plan", "missing.json", "--case", "1"], r"argument --plan: missing.json does not exist"),
        (["--thrusters", "missing.toml"], r"argument --thrusters: missing.toml does not exist"),
        (["--case", "1", "--case", "2", "--plan", str(shipped_plan_path("case1"))], r"--plan needs exactly one --case"),
        (["--case", "1", "--routes", "A_rate", "--plan", str(shipped_plan_path("case1"))], r"--routes runs no B route"),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(tmp_path, argv, pattern):
    res = subprocess.run([sys.executable, str(SCRIPT), *argv, "--out", str(tmp_path / "out")], capture_output=True,
                         text=True, cwd=tmp_path, timeout=60)
    assert res.returncode == 2 and res.stdout == ""
    assert re.search(pattern, res.stderr), res.stderr
    assert not (tmp_path / "out").exists()


def test_flag_ranges_are_the_schema_ranges():
    assert field("pair.max_torque").range_text() == "(0, 10000]" and field("stop.rate_threshold_deg_s").high == 10
    assert fuel_job._checked(1e4, "--max-torque", fuel_job.flag_type("pair.max_torque")) == 1e4
    for bad in (True, -1.0, 1e308, float("nan")):
        with pytest.raises(ValueError, match="--max-torque: must be"):
            fuel_job._checked(bad, "--max-torque", fuel_job.flag_type("pair.max_torque"))


def test_the_job_refuses_bad_options_before_any_work(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    bad = [
        (dict(max_torque=True), "--max-torque: must be a number"),
        (dict(threshold=float("nan")), "--threshold: must be finite"),
        (dict(maneuver="fly"), "--maneuver: must be one of"),
        (dict(routes="A_rate", plan=str(shipped_plan_path("case1"))), "no B route"),
        (dict(out=str(afile)), f"--out: {afile} exists and is not a folder"),
        (dict(out=str(afile / "sub")), "is a file, not a folder"),
        (dict(json=str(tmp_path)), "--json: .* is a folder, not a file"),
        (dict(out="/proc/fuel_study_out"), "--out: /proc/fuel_study_out: /proc is not writable"),  # even for root
    ]
    for options, pattern in bad:
        t0 = time.perf_counter()
        assert fuel_job.run(**({"case": ["1"], "out": str(tmp_path / "out"), "quiet": True} | options)) == 2, options
        io = capsys.readouterr()
        assert io.out == "" and re.search(pattern, io.err), (options, io.err)
        assert time.perf_counter() - t0 < 5 and not (tmp_path / "out").exists()


def test_an_out_folder_with_other_files_is_refused_not_deleted(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert fuel_job.run(case=["1"], out=str(tmp_path), quiet=True) == 2
    assert "holds files this run does not write (notes.txt)" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "mine"


# --- plans read back: the recorded cost re-evaluated ---------------------------------------------------
@pytest.fixture(scope="module")
def case1_plan():
    model, case = load_model(), load_case(1)
    return model, case, json.loads(shipped_plan_path("case1").read_text())


@pytest.mark.parametrize(
    "edit, pattern",
    [
        (lambda d: d.__setitem__("cost", 1e-14), r"recorded cost J = 1e-14 differs from its re-evaluation J = {shipped}"),
        (lambda d: d.__setitem__("cost", 0.5), r"recorded cost J = 0.5 differs"),
        (lambda d: d.__setitem__("cost", float("nan")), r"'cost' must be finite, got nan"),  # the plan schema
        (lambda d: (d["x"].__setitem__(0, d["x"][0] + 1e-3), d["decision"]["a6"].__setitem__(0, d["x"][0])),
         r"differs from its re-evaluation"),  # x (and its copy in 'decision') edited, not J
        (lambda d: d["x"].__setitem__(0, d["x"][0] + 1e-3), r"'decision' does not repeat 'x'"),  # x alone edited
        (lambda d: d.__setitem__("rollout_dt", 100.0), r"'rollout_dt' 100 s is more than duration / 30 = 2 s"),
    ],
)
def test_an_edited_plan_is_refused(tmp_path, case1_plan, edit, pattern):
    """Issue 16 item 5: the fuel study decides from a plan's recorded cost, so it is re-evaluated."""
    model, case, d = case1_plan
    d = json.loads(json.dumps(d))
    edit(d)
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(d))
    shipped = f"{case1_plan[2]['cost']:.9e}"[:3]  # the shipped plan's recorded J, first 2 digits (it re-evaluates to 1e-6)
    with pytest.raises(PlanError, match=pattern.replace("{shipped}", shipped)):
        resolve_plan(case, model, p)


def test_the_shipped_plans_pass_the_check(case1_plan):
    model, case, d = case1_plan
    plan, path = resolve_plan(case, model)
    assert path == shipped_plan_path("case1")
    J = check_recorded_cost(plan, case=case, model=model, where="case1.json")
    assert J == pytest.approx(d["cost"], rel=1e-6) and J < case.pso["goal"]


# --- an interrupted run leaves the old folder whole -----------------------------------------------------
def test_sigterm_leaves_the_old_folder_whole(tmp_path):
    out = tmp_path / "fuel"
    out.mkdir()
    (out / "fuel.json").write_text('{"old": true}')
    cmd = [sys.executable, str(SCRIPT), "--case", "1", "--routes", "A_rate", "--maneuver", "planned", "--out", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        for line in p.stdout:  # the first progress line of the burn: the work has started, a staged folder exists
            if "A_rate" in line and "|w|" in line:
                break
        assert [q.name for q in tmp_path.iterdir() if q.name.endswith(".partial")]
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == 143 and err.strip() == "fuel.py: terminated (SIGTERM)", err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["fuel"] and [q.name for q in out.iterdir()] == ["fuel.json"]
    assert json.loads((out / "fuel.json").read_text()) == {"old": True}
