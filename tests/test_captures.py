"""Seeded random captures (issue 25): determinism, the distribution, redraws, the TOML round trip, the script."""

import json
import subprocess
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model import captures as C
from mjdetumble.model.cases import CaseError, load_case
from mjdetumble.model.params import load_model

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts/captures.py"


def _parent(name):
    return tomllib.loads(resources.files("mjdetumble").joinpath(f"model/data/cases/{name}.toml").read_text())


@pytest.fixture(scope="module")
def drawn():
    return C.draw_captures(0, 48)


# --- determinism ---------------------------------------------------------------------------------------------------
def test_names_split_and_order(drawn):
    assert [c.name for c in drawn[:2]] == ["capture_s0_case1_000", "capture_s0_case1_001"]
    assert [c.case for c in drawn] == ["case1"] * 24 + ["case2"] * 24
    assert [c.index for c in drawn] == list(range(24)) * 2
    odd = C.draw_captures(0, 5)
    assert [(c.case, c.index) for c in odd] == [("case1", 0), ("case1", 1), ("case1", 2), ("case2", 0), ("case2", 1)]
    assert C.split(7, 3) == [3, 2, 2] and C.split(1, 2) == [1, 0]
    assert [c.case for c in C.draw_captures(3, 4, cases=("case2", "1"))] == ["case2", "case2", "case1", "case1"]


def test_same_seed_same_captures_another_seed_other_captures(drawn):
    again = C.draw_captures(0, 48)
    assert [c.data for c in again] == [c.data for c in drawn]
    other = C.draw_captures(1, 48)
    assert all(a.data["selected_rate"] != b.data["selected_rate"] for a, b in zip(drawn, other, strict=True))
    assert other[0].name == "capture_s1_case1_000"


def test_capture_k_does_not_depend_on_n_or_the_other_cases(drawn):
    small = C.draw_captures(0, 4)  # 2 of each
    assert small[0].data == drawn[0].data and small[1].data == drawn[1].data
    assert small[2].data == drawn[24].data and small[3].data == drawn[25].data
    assert C.draw_one(0, "case2", 17).data == drawn[24 + 17].data
    assert C.draw_one(0, "2", 17) == drawn[24 + 17]
    alone = C.draw_captures(0, 3, cases=("case2",))
    assert [c.data for c in alone] == [c.data for c in drawn[24:27]]


def test_bad_requests():
    for call, message in [
        (lambda: C.draw_captures(0, 2, cases=("case9",)), "unknown case"),
        (lambda: C.draw_captures(0, 2, cases=("case1", "1")), "more than once"),
        (lambda: C.draw_captures(0, 2, cases=()), "no cases"),
        (lambda: C.draw_captures(-1, 2), "seed must be"),
        (lambda: C.draw_captures(0, -2), "n must be"),
        (lambda: C.draw_one(0, "case1", 1.5), "index must be"),
    ]:
        with pytest.raises(C.CaptureError, match=message):
            call()
    assert C.draw_captures(0, 0) == []


# --- the distribution ----------------------------------------------------------------------------------------------
def test_distribution(drawn):
    for c in drawn:
        p, d = _parent(c.case), c.data
        w0, w = np.array(p["base_angular_velocity"]), np.array(d["base_angular_velocity"])
        assert 0.5 <= np.linalg.norm(w) / np.linalg.norm(w0) <= 2.0
        r0, r = np.array(p["selected_rate"]), np.array(d["selected_rate"])
        assert np.all((np.abs(r) / np.abs(r0) >= 0.5) & (np.abs(r) / np.abs(r0) <= 1.5))
        assert np.count_nonzero(np.sign(r) != np.sign(r0)) == 2
        v0, v = np.array(p["base_linear_velocity"]), np.array(d["base_linear_velocity"])
        assert np.linalg.norm(v) == pytest.approx(np.linalg.norm(v0), rel=1e-14)
        assert "reference" not in d
        assert d["description"].startswith(f"Random capture {c.index} of {c.case}, seed 0")
        kept = set(p) - {"reference", "description", "trajectory", *C._DRAWN}
        assert set(d) == kept | {"description", "trajectory", *C._DRAWN}
        assert all(d[k] == p[k] for k in kept)
        assert all(type(x) is float for k in C._DRAWN for x in d[k])
        # the planner chooses the family; the start term and the rest of the parent's table are kept
        assert d["trajectory"] == {**p.get("trajectory", {}), "start": "auto"}


def test_the_draws_spread(drawn):
    """Directions cover the sphere, the factors their ranges, and every joint gets flipped sometimes."""
    big = C.draw_captures(5, 400, cases=("case1",))
    w = np.array([c.data["base_angular_velocity"] for c in big])
    u = w / np.linalg.norm(w, axis=1, keepdims=True)
    assert np.all(np.abs(u.mean(axis=0)) < 0.15)  # uniform on the sphere: mean 0, second moment I/3
    assert np.allclose(u.T @ u / len(u), np.eye(3) / 3, atol=0.06)
    s = np.linalg.norm(w, axis=1) / np.linalg.norm(_parent("case1")["base_angular_velocity"])
    assert s.min() < 0.6 and s.max() > 1.9
    flipped = [f for c in big for f in C.capture_summary(c)["flipped"]]
    assert sorted(set(flipped)) == sorted(_parent("case1")["selected"])
    v = np.array([c.data["base_linear_velocity"] for c in big])
    assert np.all(np.abs((v / np.linalg.norm(v, axis=1, keepdims=True)).mean(axis=0)) < 0.15)


def test_draw_capture_leaves_its_input_alone():
    base = _parent("case1")
    before = json.dumps(base)
    out = C.draw_capture(base, np.random.default_rng(0))
    assert json.dumps(base) == before and "reference" in base and "reference" not in out
    assert out["description"] == base["description"]
    assert C.draw_capture(base, np.random.default_rng(0)) == out


# --- validation: a refused draw is drawn again ---------------------------------------------------------------------
def _refuse_first(m):
    seen = []

    def accept(case):
        seen.append(case.digest)
        if len(seen) <= m:
            raise CaseError(f"refused draw {len(seen)}")

    return accept, seen


def test_a_refused_draw_is_drawn_again_deterministically():
    accept, seen = _refuse_first(3)
    c = C.draw_one(2, "case1", 7, accept=accept)
    assert c.draws == 4 and len(seen) == 4 and len(set(seen)) == 4
    rng = C.capture_rng(2, "case1", 7)
    draws = [C.draw_capture(_parent("case1"), rng) for _ in range(4)]
    assert all(c.data[k] == draws[3][k] for k in C._DRAWN)
    assert c.data != C.draw_one(2, "case1", 7).data
    accept, _ = _refuse_first(3)
    assert C.draw_one(2, "case1", 7, accept=accept) == c


def test_the_schema_refuses_and_redraws(monkeypatch):
    """A case whose rates can leave |rate| <= 1 rad/s: the schema refuses those draws, before ``accept``."""
    base = _parent("case1")
    base["selected_rate"] = [0.9] + base["selected_rate"][1:]  # x U[0.5, 1.5] exceeds 1 rad/s a fifth of the time
    monkeypatch.setattr(C, "_parent_data", lambda name: json.loads(json.dumps(base)))
    accepted = []
    cs = [C.draw_one(0, "case1", k, accept=accepted.append) for k in range(30)]
    assert all(abs(c.data["selected_rate"][0]) <= 1.0 for c in cs)
    assert any(c.draws > 1 for c in cs) and len(accepted) == len(cs)  # accept sees only schema-valid draws


def test_giving_up_after_max_draws():
    accept, seen = _refuse_first(10**9)
    with pytest.raises(C.CaptureError, match=rf"capture_s0_case2_003: all {C.MAX_DRAWS} draws were refused; "
                                             rf"the last: refused draw {C.MAX_DRAWS}"):
        C.draw_one(0, "case2", 3, accept=accept)
    assert len(seen) == C.MAX_DRAWS
    with pytest.raises(CaseError):  # a CaptureError is a CaseError: the scripts' one-line errors
        C.draw_captures(0, 1, accept=accept)


def test_other_errors_of_accept_propagate():
    def broken(case):
        raise RuntimeError("a bug")

    with pytest.raises(RuntimeError, match="a bug"):
        C.draw_one(0, "case1", 0, accept=broken)


def test_every_capture_of_seed_0_passes_initial_state():
    model = load_model()
    for c in C.draw_captures(0, 8, accept=lambda case: initial_state(model, case)):
        st = initial_state(model, C.capture_case(c))
        assert st.closure_residual < 1e-10 and c.draws == 1


# --- TOML round trip -----------------------------------------------------------------------------------------------
def _same_case(a, b):
    assert a.name == b.name and a.digest == b.digest
    for f in ("duration", "range_rad", "pso", "tracker", "reference", "limits", "trajectory"):
        assert getattr(a, f) == getattr(b, f), f
    for f in ("selected", "selected_angle", "selected_rate", "remaining_guess", "base_angular_velocity",
              "base_linear_velocity", "base_attitude"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_write_toml_round_trip(tmp_path, drawn):
    for c in (drawn[0], drawn[-1]):
        path = C.write_toml(c, tmp_path / f"{c.name}.toml")
        text = path.read_text()
        assert text.startswith(f"# Random capture {c.index} of {c.case}, seed 0")
        assert tomllib.loads(text) == c.data
        _same_case(load_case(path), C.capture_case(c))
        assert "\n[reference]" not in text and load_case(path).reference == {}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{c.name}.toml" for c in (drawn[0], drawn[-1]))


def test_to_toml_is_exact_for_awkward_values():
    data = {
        "s": 'quote " backslash \\ tab \t newline \n del \x7f bell \x07 unicode \u00e9\u2603',
        "i": 100, "b": True, "neg_zero": -0.0, "tiny": 5e-324, "big": 1.7976931348623157e308, "third": 1 / 3,
        "e": 1e16, "f": [0.1 + 0.2, -2.5e-8, 3.0], "names": ["H2", "a b"], "empty": [],
        "t": {"x": 1.0, "inner": {"y": [1, 2]}, "with space": "v"}, "u": {},
    }
    text = C.to_toml(data, header=["a header", ""])
    back = tomllib.loads(text)
    assert back == data and type(back["i"]) is int and type(back["e"]) is float
    assert str(back["neg_zero"]) == "-0.0"
    assert text.startswith("# a header\n#\n")
    with pytest.raises(TypeError, match="x.y"):
        C.to_toml({"x": {"y": None}})


# --- the index -----------------------------------------------------------------------------------------------------
def test_capture_index(drawn):
    index = C.capture_index(drawn, seed=0, cases=["case1", "case2"])
    assert index["format"] == "mjdetumble-captures/1" and index["n"] == 48 and index["seed"] == 0
    e = index["captures"][30]
    c = drawn[30]
    assert e["name"] == c.name and e["case"] == "case2" and e["index"] == 6 and e["file"] == f"{c.name}.toml"
    assert e["digest"] == C.capture_case(c).digest and len(e["flipped"]) == 2
    assert e["base_angular_velocity_norm"] == pytest.approx(np.linalg.norm(c.data["base_angular_velocity"]))
    assert 0.5 <= e["base_angular_velocity_scale"] <= 2 and 0 <= e["base_angular_velocity_turn_deg"] <= 180
    json.dumps(index, allow_nan=False)


# --- the script ----------------------------------------------------------------------------------------------------
def _run(*args, cwd):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_script_end_to_end(tmp_path):
    out = tmp_path / "caps"
    r = _run("--seed", "0", "--n", "4", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"wrote 4 captures to {out}" in r.stdout
    names = [f"capture_s0_case{i}_{k:03d}" for i in (1, 2) for k in (0, 1)]
    assert sorted(p.name for p in out.iterdir()) == sorted([*(f"{n}.toml" for n in names), "captures.json"])
    index = json.loads((out / "captures.json").read_text())
    assert index["format"] == "mjdetumble-captures/1" and index["seed"] == 0 and index["n"] == 4
    assert index["cases"] == ["case1", "case2"] and [e["name"] for e in index["captures"]] == names
    model = load_model()
    for e, c in zip(index["captures"], C.draw_captures(0, 4), strict=True):
        case = load_case(out / e["file"])
        _same_case(case, C.capture_case(c))
        assert e["digest"] == case.digest
        initial_state(model, case)
    # a re-run with another seed replaces the folder whole (its own files only)
    r = _run("--seed", "1", "--n", "1", "--out", str(out), "--cases", "case2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["capture_s1_case2_000.toml", "captures.json"]


def test_script_refuses_a_folder_with_foreign_files(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    r = _run("--n", "4", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "notes.txt" in r.stderr and r.stderr.startswith("error: --out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no staging folder left behind
    assert [p.name for p in out.iterdir()] == ["notes.txt"] and (out / "notes.txt").read_text() == "keep me"


def test_script_usage(tmp_path):
    r = _run("--help", cwd=tmp_path)
    assert r.returncode == 0 and "Example:" in r.stdout and "--seed 0 --n 48" in r.stdout
    for args, message in [
        (["--n", "0", "--out", "x"], "argument --n: must be > 0"),
        (["--seed", "-1", "--out", "x"], "argument --seed: must be >= 0"),
        (["--cases", "case9", "--out", "x"], "argument --cases: invalid choice"),
        (["--cases", "case1", "case1", "--out", "x"], "more than once"),
        ([], "the following arguments are required: --out"),
    ]:
        r = _run(*args, cwd=tmp_path)
        assert r.returncode == 2 and message in r.stderr, (args, r.stderr)
    assert list(tmp_path.iterdir()) == []
