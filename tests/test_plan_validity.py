"""Issue 27 item 1: what is written and what is run is valid.

- every field of a plan file is checked against the case and model, recomputed from the decision vector, or refused
  as unknown (a table of tampered fields, each refused naming the file);
- ``plan.py`` writes a plan at ``--out`` only if it is a success; any other plan only as
  ``<out stem>.unconverged.json``, exit 3 (``util.exits.MISSED``), and the runs refuse it;
- physically degenerate cases (a range of 1e-12 deg, a maneuver of a millisecond, a capture at rest) are refused
  before any work, with the reason.
"""

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from mjdetumble.model.cases import CaseError, case_from_dict, load_case, with_overrides
from mjdetumble.planning.family import family_digest
from mjdetumble.planning.plan_file import (
    UNCONVERGED_SUFFIX,
    PlanError,
    missed_target,
    save_plan,
    shipped_plan_path,
    unconverged_path,
)
from mjdetumble.planning.plan_schema import PLAN_METHODS, PLAN_SCHEMA, PLAN_STATUSES, RULES
from mjdetumble.planning.problem import (
    PlanProblem,
    check_recorded_torques,
    finish_plan,
    load_plan,
    resolve_plan,
)
from mjdetumble.util.exits import BAD_INPUT, DONE, MISSED

ROOT = Path(__file__).resolve().parents[1]


def _shipped(name="case1", *, checksum: bool = False) -> dict:
    """A shipped plan's content; without its checksum unless asked (so an edit reaches the field's own check)."""
    d = json.loads(shipped_plan_path(name).read_text())
    if not checksum:
        d.pop("checksum")
    return d


def _with_family(d, **changes):
    """Edit the family and keep its digest (so that the edit reaches the family check, not the digest check)."""
    d["family"].update(changes)
    d["family_digest"] = family_digest(d["family"])


def _omega(d, omega):
    """Edit omega_s and its copy in deg/s alike (so that the edit reaches the re-evaluation)."""
    d["omega_s"] = omega
    d["omega_s_deg_s"] = np.degrees(omega).tolist()


# --- 1. every field: the table of tampered plan files --------------------------------------------------------------
# (field, edit, the message); each edit is refused by resolve_plan (the plan a run uses) naming the file
_TAMPERED = [
    ("format", lambda d: d.__setitem__("format", "mjdetumble-plan/2"), r"is not a mjdetumble-plan/1 plan file"),
    ("unknown key", lambda d: d.__setitem__("unknown_field", 1), r"unknown key 'unknown_field'"),
    ("case", lambda d: d.__setitem__("case", "case2"), r"names case 'case2', not 'case1'"),
    ("case_digest", lambda d: d.__setitem__("case_digest", "0" * 16), r"was made for case 'case1' \(digest 0000"),
    ("model_digest", lambda d: d.__setitem__("model_digest", "0" * 16), r"was made for another model"),
    ("method", lambda d: d.__setitem__("method", "bogus"), r"'method' must be one of \['gn', 'pso'\], got 'bogus'"),
    ("selected (reversed)", lambda d: d.__setitem__("selected", d["selected"][::-1]),
     r"records the selected joints \['H12', .*but case 'case1' prescribes \['H2', "),
    ("selected (another joint)", lambda d: d["selected"].__setitem__(7, "H13"), r"records the selected joints"),
    ("duration", lambda d: d.__setitem__("duration", 30.0), r"records a 30 s maneuver, but case 'case1' lasts 60 s"),
    ("range_rad", lambda d: d.__setitem__("range_rad", 0.3), r"'range_rad' = 0.3 is not its family's half-range"),
    ("range_rad and family", lambda d: (d.__setitem__("range_rad", 0.3), _with_family(d, amplitude=[0.3] * 8)),
     r"the range must lie in \(0, 15\] deg"),
    ("range_rad below the schema's", lambda d: d.__setitem__("range_rad", 1e-14), r"'range_rad' = 1e-14 is outside"),
    ("rollout_dt", lambda d: d.__setitem__("rollout_dt", 0.25), r"differs from its re-evaluation .*rollout step 0.25 s"),
    ("x", lambda d: (d["x"].__setitem__(5, d["x"][5] + 1e-3), d["decision"]["a6"].__setitem__(5, d["x"][5])),
     r"recorded cost J = .* differs from its re-evaluation"),
    ("decision", lambda d: d["decision"]["p_f"].__setitem__(0, 0.0), r"'decision' does not repeat 'x'"),
    ("theta_f", lambda d: d.__setitem__("theta_f", [t + 0.5 for t in d["theta_f"]]),
     r"recorded theta_f differs from the family's final angles of x by up to 0.5 rad"),
    ("cost", lambda d: d.__setitem__("cost", 1e-30), r"recorded cost J = 1e-30 differs from its re-evaluation"),
    ("omega_s", lambda d: _omega(d, [0.0, 1.0, 2.0]), r"recorded omega_s = \[0.0, 1.0, 2.0\] rad/s differs"),
    ("omega_s (a transverse rate zeroed)", lambda d: _omega(d, [d["omega_s"][0], 0.0, d["omega_s"][2]]),
     r"recorded omega_s = .* differs from its re-evaluation"),
    ("omega_s_deg_s", lambda d: d["omega_s_deg_s"].__setitem__(1, 0.0), r"'omega_s_deg_s' .* is not 'omega_s' in deg/s"),
    ("status", lambda d: d.__setitem__("status", "bogus"), r"'status' must be one of"),
    ("family (another start term)", lambda d: _with_family(d, start_term_s=12.0), r"another trajectory family"),
    ("family_digest", lambda d: d.__setitem__("family_digest", "0" * 16), r"'family_digest' 0{16} is not the digest"),
    ("peak_torque_nm", lambda d: d.__setitem__("peak_torque_nm", 1.0),
     r"recorded peak torque 1 N m differs from its recomputation 5.389"),
    ("peak_torque_per_joint_nm", lambda d: d["peak_torque_per_joint_nm"].__setitem__(2, 1.0),
     r"recorded peak torque of H4, 1 N m, differs from its recomputation 5.389"),
    ("peak_torque_joint", lambda d: d.__setitem__("peak_torque_joint", "H3"),
     r"recorded peak \(H3 at t = 4.05 s\) is not where the recomputed profile peaks \(H4 at t = 4.05 s\)"),
    ("peak_torque_joint (not selected)", lambda d: d.__setitem__("peak_torque_joint", "H5"),
     r"'peak_torque_joint' 'H5' is not one of the selected joints"),
    ("peak_torque_time_s", lambda d: d.__setitem__("peak_torque_time_s", 1.0), r"is not where the recomputed profile peaks"),
    ("start_torque_nm", lambda d: d.__setitem__("start_torque_nm", 1.0), r"recorded start torque 1 N m differs"),
    ("torque_check_dt", lambda d: d.__setitem__("torque_check_dt", 0.5), r"checked on a 0.5 s grid, not on the check grid"),
    ("torque_transient_s", lambda d: d.__setitem__("torque_transient_s", 3.0),
     r"recorded end of the torque transients, 3 s, differs from its recomputation 0 s"),
    ("torque_limit_nm (below the peaks)", lambda d: d.__setitem__("torque_limit_nm", [5.0] * 8),
     r"did not converge \(it needs 5.4 N m at H4, over its torque limit 5 N m"),
    ("status (over the limit)", lambda d: d.__setitem__("status", "over the torque limit"),
     r"did not converge \(the planner's status is 'over the torque limit'\)"),
]


@pytest.mark.parametrize("field, edit, pattern", _TAMPERED, ids=[t[0] for t in _TAMPERED])
def test_a_tampered_field_is_refused(tmp_path, model, case1, field, edit, pattern):
    d = _shipped()
    edit(d)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(d))
    with pytest.raises(PlanError, match=pattern) as exc:
        resolve_plan(case1, model, path)
    assert str(path) in str(exc.value)


# the recorded torques and the provenance: no cheap re-evaluation reaches them, the checksum does
_TORQUE_FIELDS = {"peak_torque_nm", "peak_torque_per_joint_nm", "start_torque_nm", "torque_transient_s"}


@pytest.mark.parametrize("field, edit, pattern", _TAMPERED + [("wall_s", lambda d: d.__setitem__("wall_s", 1.0), "")],
                         ids=[t[0] for t in _TAMPERED] + ["wall_s"])
def test_a_tampered_field_under_its_checksum_is_refused_without_the_torque_rollout(tmp_path, model, case1, field, edit,
                                                                                  pattern, monkeypatch):
    """With the checksum kept, every edit is refused (by the field's own check, else as an edit) and the torques are
    never recomputed (the checksum covers them)."""
    import mjdetumble.planning.problem as problem

    d = _shipped(checksum=True)
    edit(d)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(d))
    monkeypatch.setattr(problem, "check_recorded_torques", lambda *a, **k: pytest.fail("recomputed the torques"))
    with pytest.raises(PlanError, match=str(path)) as exc:
        resolve_plan(case1, model, path)
    if field.split(" ")[0] in _TORQUE_FIELDS | {"wall_s"}:  # what only the checksum covers
        assert "its fields do not match its 'checksum'" in str(exc.value)


def test_a_checksummed_plan_loads_without_the_torque_rollout(tmp_path, model, case1, monkeypatch):
    """The checksum covers the torques: the 0.05 s check rollout (about 2.5 s) runs only for a file without one."""
    import mjdetumble.planning.problem as problem

    calls = []
    monkeypatch.setattr(problem, "check_recorded_torques", lambda *a, **k: calls.append(1))
    resolve_plan(case1, model, shipped_plan_path("case1"))
    assert calls == []
    path = tmp_path / "plain.json"
    path.write_text(json.dumps(_shipped()))  # no checksum
    resolve_plan(case1, model, path)
    assert calls == [1]


def test_the_table_covers_every_field_of_the_schema():
    """Each key of the plan schema is tampered above, or is provenance that enters no computation (below)."""
    tampered = {t[0].split(" ")[0] for t in _TAMPERED} | {"checksum"}
    provenance = {"version", "seed", "wall_s", "rollouts", "iterations", "message", "history"}
    assert set(PLAN_SCHEMA.keys()) - tampered == provenance
    rules = " ".join(RULES)
    assert all(f"`{k}`" in rules for k in provenance)  # docs/inputs.md says what happens to them


@pytest.mark.parametrize("edit", [
    lambda d: d.__setitem__("version", "9.9"),
    lambda d: d.__setitem__("seed", 12345),
    lambda d: d.__setitem__("wall_s", 1e5),
    lambda d: d.__setitem__("rollouts", 1),
    lambda d: d.__setitem__("iterations", 1),
    lambda d: d.__setitem__("message", "edited"),
    lambda d: d.__setitem__("history", [0.5, 1e-3]),
])
def test_provenance_fields_load_and_change_nothing_that_runs(tmp_path, model, case1, edit):
    d = _shipped()
    edit(d)
    path = tmp_path / "p.json"
    path.write_text(json.dumps(d))
    p, _ = resolve_plan(case1, model, path)
    shipped, _ = resolve_plan(case1, model)
    np.testing.assert_array_equal(p.x, shipped.x)
    assert (p.cost, p.peak_torque_per_joint_nm, p.family) == (shipped.cost, shipped.peak_torque_per_joint_nm, shipped.family)


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_the_shipped_plans_recompute_to_what_they_record(name, model):
    """Bit for bit here: the tolerances only leave room for another machine's floating point."""
    case = load_case(name)
    p, _ = resolve_plan(case, model)
    prof = check_recorded_torques(p, case=case, model=model)
    assert prof.peak == p.peak_torque_nm and prof.start == p.start_torque_nm
    assert prof.peak_per_joint().tolist() == p.peak_torque_per_joint_nm
    assert (prof.peak_joint, prof.peak_time) == (p.peak_torque_joint, p.peak_torque_time_s)
    assert p.range_rad == max(p.family["amplitude"]) and p.family_digest == family_digest(p.family)


def test_a_plan_record_is_checked_against_the_case_too(model, case1):
    """resolve_plan with a Plan (the env's plan=): its case, joints and duration; and it must have converged."""
    p, _ = resolve_plan(case1, model)
    with pytest.raises(PlanError, match="names case 'other', not 'case1'"):
        resolve_plan(case1, model, dataclasses.replace(p, case="other"))
    with pytest.raises(PlanError, match="records the selected joints"):
        resolve_plan(case1, model, dataclasses.replace(p, selected=p.selected[::-1]))
    with pytest.raises(PlanError, match="records a 20 s maneuver"):
        resolve_plan(case1, model, dataclasses.replace(p, duration=20.0))
    with pytest.raises(PlanError, match=r"did not converge \(J = 1.000e-03 is not below the case's goal 1e-08"):
        resolve_plan(case1, model, dataclasses.replace(p, cost=1e-3))
    assert resolve_plan(case1, model, p)[0] is p


def test_the_schema_lists_the_planners_and_their_statuses():
    from mjdetumble.planning.optimizers import METHODS, Status

    assert set(PLAN_METHODS) == set(METHODS)
    assert set(PLAN_STATUSES) == {s.value for s in Status} | {"evaluated", ""}


# --- 2. what plan.py writes: a success at --out, anything else only as <stem>.unconverged.json -----------------------
def test_missed_target_names_each_reason(model, case1):
    p, _ = resolve_plan(case1, model)
    assert missed_target(p, case1) is None
    assert "J = 1.000e-02 is not below the case's goal 1e-08" in missed_target(dataclasses.replace(p, cost=1e-2), case1)
    over = missed_target(dataclasses.replace(p, torque_limit_nm=[5.0] * 8), case1)
    assert over == "it needs 5.4 N m at H4, over its torque limit 5 N m"
    assert missed_target(dataclasses.replace(p, torque_limit_nm=None), case1) is None  # unlimited
    assert "beyond the case's widest, 15 deg" in missed_target(dataclasses.replace(p, range_rad=math.radians(20)), case1)
    assert unconverged_path("plans/plan_case1.json") == Path("plans/plan_case1" + UNCONVERGED_SUFFIX)
    assert unconverged_path("p") == Path("p.unconverged.json")


@pytest.fixture(scope="module")
def missed(tmp_path_factory):
    """plan.py on Case 1 with one PSO iteration (far from the goal), over an older plan at --out, with figures."""
    from mjdetumble.studies.jobs import plan as plan_job

    folder = tmp_path_factory.mktemp("missed")
    out = folder / "plans" / "plan_case1.json"
    out.parent.mkdir()
    out.write_text("an older plan\n")
    import contextlib
    import io

    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        code = plan_job.run(case="1", method="pso", max_iter=1, dt=2.0, out=str(out))
    return code, out, err.getvalue(), std.getvalue()


def test_a_plan_that_misses_the_goal_is_written_only_as_unconverged(missed, model, case1):
    code, out, err, std = missed
    bad = out.parent / "plan_case1.unconverged.json"
    assert code == MISSED == 3
    assert out.read_text() == "an older plan\n"  # left alone
    p = load_plan(bad, case=case1, model=model)  # a valid file: it says what it is
    assert p.cost >= case1.pso["goal"] and p.status == "budget exhausted"
    assert err.count("\n") == 1 and err.startswith("missed: J = ") and f"written only as {bad}, not at {out}" in err
    figures = sorted(f.name for f in out.parent.glob("*.png"))
    assert figures == [f"plan_case1.unconverged_{k}.png" for k in ("history", "joints", "omega_s")]
    assert f"-> {bad}" in std


def test_a_run_refuses_a_plan_that_did_not_converge(missed, model, case1, tmp_path, capsys):
    from mjdetumble.studies.jobs import track as track_job

    bad = missed[1].parent / "plan_case1.unconverged.json"
    with pytest.raises(PlanError, match=r"did not converge \(J = .* is not below the case's goal 1e-08; status "
                                        r"'budget exhausted'\)"):
        resolve_plan(case1, model, bad)
    renamed = tmp_path / "plan.json"  # the name does not matter: what the file records does
    renamed.write_text(bad.read_text())
    out = tmp_path / "run"
    assert track_job.run(case="1", plan=str(renamed), out=str(out), until=0.1, quiet=True) == BAD_INPUT
    err = capsys.readouterr().err
    assert f"plan {renamed} did not converge" in err and err.count("\n") == 1
    assert not out.exists()


def test_a_plan_over_the_torque_limit_is_written_only_as_unconverged(tmp_path, capsys, monkeypatch, model, case1):
    """The job's other miss: the goal reached, but over the limit it was planned for (--torque-limit)."""
    from mjdetumble.studies.jobs import plan as plan_job

    shipped, _ = resolve_plan(case1, model)

    def planned(problem, **_):  # the shipped plan's x, planned for a 1 N m limit: J below the goal, 5.4 N m peak
        return finish_plan(problem, shipped.x, method="gn", seed=0, wall_s=0.0, rollouts=1)

    monkeypatch.setattr(plan_job, "plan", planned)
    out = tmp_path / "p.json"
    assert plan_job.run(case="1", torque_limit=1.0, out=str(out), no_figures=True) == MISSED
    err = capsys.readouterr().err
    assert "missed: it needs 5.4 N m at H4, over its torque limit 1 N m" in err and err.count("\n") == 1
    assert not out.exists() and load_plan(unconverged_path(out)).cost < case1.pso["goal"]
    assert plan_job.run(case="1", out=str(out), no_figures=True) == DONE  # within the case's 250 N m: a success
    assert load_plan(out, case=case1, model=model).cost == shipped.cost


def test_the_unconverged_name_is_not_an_out(tmp_path, capsys):
    from mjdetumble.studies.jobs import plan as plan_job

    out = tmp_path / f"p{UNCONVERGED_SUFFIX}"
    assert plan_job.run(case="1", out=str(out), no_figures=True) == BAD_INPUT
    assert "--out: " in capsys.readouterr().err and not out.exists()


def test_a_plan_that_cannot_be_written_is_a_failure_not_bad_input(tmp_path, capsys, monkeypatch, model, case1):
    from mjdetumble.studies.jobs import plan as plan_job
    from mjdetumble.util.exits import FAILED

    def planned(problem, **_):
        p = finish_plan(problem, np.zeros(24), method="gn", seed=0, wall_s=0.0, rollouts=1)
        return dataclasses.replace(p, omega_s=np.full(3, np.nan))

    monkeypatch.setattr(plan_job, "plan", planned)
    out = tmp_path / "p.json"
    assert plan_job.run(case="1", dt=2.0, out=str(out), no_figures=True) == FAILED
    assert "'omega_s[0]' must be finite" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# --- 3. physically degenerate cases: refused before any work, with the reason --------------------------------------
def _case1_data() -> dict:
    import tomllib

    return tomllib.loads((ROOT / "mjdetumble/model/data/cases/case1.toml").read_text())


@pytest.mark.parametrize("edit, pattern", [
    (lambda d: d.__setitem__("range_deg", 1e-12), r"'range_deg' = 1e-12 is outside \[1, 90\) deg \(.*at least 1 deg"),
    (lambda d: d.__setitem__("range_deg", 0.5), r"'range_deg' = 0.5 is outside \[1, 90\)"),
    (lambda d: d.__setitem__("max_range_deg", 0.5), r"'max_range_deg' = 0.5 is outside \[1, 90\)"),
    (lambda d: d.__setitem__("duration", 1e-3), r"'duration' = 0.001 is outside \[1, 3600\] s \(.*grow as 1/T\^2"),
    (lambda d: (d.__setitem__("base_angular_velocity", [0.0] * 3), d.__setitem__("selected_rate", [0.0] * 8)),
     r"'base_angular_velocity' and 'selected_rate' are all zero: a capture at rest has no angular momentum"),
])
def test_a_degenerate_case_is_refused_with_the_reason(edit, pattern):
    d = _case1_data()
    edit(d)
    with pytest.raises(CaseError, match=pattern):
        case_from_dict(d, name="degenerate")


def test_a_case_at_the_bounds_loads():
    d = _case1_data()
    d.update(range_deg=1.0, duration=1.0, trajectory={"start": "rest"})
    c = case_from_dict(d, name="edge")
    assert c.duration == 1.0 and math.isclose(c.range_rad, math.radians(1.0))
    d = _case1_data()
    d["selected_rate"] = [0.0] * 8  # the base still turns: a capture with momentum
    assert case_from_dict(d, name="still_joints").selected_rate.tolist() == [0.0] * 8


def test_plan_py_refuses_a_degenerate_range_before_any_work(tmp_path, capsys):
    from mjdetumble.studies.jobs import plan as plan_job

    f = tmp_path / "tiny.toml"
    f.write_text((ROOT / "mjdetumble/model/data/cases/case1.toml").read_text().replace("range_deg = 15.0", "range_deg = 1e-12"))
    out = tmp_path / "p.json"
    t0 = time.perf_counter()
    assert plan_job.run(case_file=str(f), out=str(out), no_figures=True) == BAD_INPUT
    assert time.perf_counter() - t0 < 30  # was 85 s of planning, then a 2.9e14 N m plan
    err = capsys.readouterr().err
    assert "'range_deg' = 1e-12 is outside [1, 90) deg" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.toml"]
    assert plan_job.run(case="1", range_deg=0.5, out=str(out), no_figures=True) == BAD_INPUT
    assert "--range-deg: must be >= 1" in capsys.readouterr().err
    with pytest.raises(CaseError, match=r"range must be in \[1, 90\) degrees, got 0.5"):
        with_overrides(load_case(1), range_deg=0.5)
    with pytest.raises(CaseError, match=r"duration must lie in \[1, 3600\] s, got 0.01"):
        with_overrides(load_case(1), duration=0.01)


def test_save_plan_refuses_a_family_digest_that_is_not_its_family(tmp_path, model, case1):
    p = finish_plan(PlanProblem(model, case1, dt=2.0), np.zeros(24), method="gn", seed=0, wall_s=0, rollouts=0)
    out = tmp_path / "p.json"
    with pytest.raises(PlanError, match=r"\(not written\): 'family_digest'"):
        save_plan(dataclasses.replace(p, family_digest="0" * 16), out)
    assert not out.exists()
