"""Input schemas (issue 16): unknown keys, strict types, ranges; every error kind of every schema."""

import tomllib
from importlib import resources

import pytest

from mjdetumble.model.cases import CASE_SCHEMA, CaseError, case_from_dict
from mjdetumble.model.schema import Field, SchemaError, Table, markdown


def _case1():
    return tomllib.loads(resources.files("mjdetumble").joinpath("model/data/cases/case1.toml").read_text())


def _refused(edit, pattern):
    d = _case1()
    edit(d)
    with pytest.raises(CaseError, match=pattern):
        case_from_dict(d, name="bad", source="bad.toml")


@pytest.mark.parametrize(
    "edit, pattern",
    [
        # unknown keys and tables, with the nearest valid key
        (lambda d: d.__setitem__("base_linear_velocty", d.pop("base_linear_velocity")),
         r"bad.toml.*unknown key 'base_linear_velocty'; did you mean 'base_linear_velocity'\?"),
        (lambda d: d.__setitem__("remaining_gues", d.pop("remaining_guess")), r"did you mean 'remaining_guess'"),
        (lambda d: d["pso"].__setitem__("particels", 10), r"unknown key \[pso\]\.particels; did you mean 'particles'"),
        (lambda d: d.__setitem__("pso_settings", d.pop("pso")), r"unknown key 'pso_settings'; did you mean 'pso'"),
        (lambda d: d["tracker"].__setitem__("kpp", 1.0), r"unknown key \[tracker\]\.kpp; did you mean 'kp'"),
        (lambda d: d.__setitem__("zzz", 1), r"unknown key 'zzz'; valid keys: description, duration"),
        # strict types
        (lambda d: d.__setitem__("duration", True), r"'duration' must be a number, got bool True"),
        (lambda d: d["pso"].__setitem__("particles", 2.9), r"\[pso\]\.particles must be an integer, got float 2.9"),
        (lambda d: d["pso"].__setitem__("particles", "many"), r"\[pso\]\.particles must be an integer, got str"),
        (lambda d: d.__setitem__("selected_rate", "fast"), r"'selected_rate' must be a list, got str"),
        (lambda d: d["selected_rate"].__setitem__(0, True), r"'selected_rate\[0\]' must be a number, got bool"),
        (lambda d: d.__setitem__("description", 3), r"'description' must be a string, got int 3"),
        (lambda d: d.__setitem__("selected", ["H2", 3] + d["selected"][2:]), r"'selected' must hold strings"),
        (lambda d: d.__setitem__("pso", 5), r"'pso' must be a table, got int 5"),
        (lambda d: d.__setitem__("thrusters", [1]), r"'thrusters' must be a table"),
        # non-finite and out-of-range numbers
        (lambda d: d["base_angular_velocity"].__setitem__(0, 1e308), r"'base_angular_velocity\[0\]' = 1e\+308 is outside"),
        (lambda d: d["selected_angle"].__setitem__(0, 1e308), r"'selected_angle\[0\]' = 1e\+308 is outside"),
        (lambda d: d.__setitem__("range_deg", 90.0), r"'range_deg' = 90.0 is outside \[1, 90\)"),
        (lambda d: d["pso"].__setitem__("particles", 1), r"\[pso\]\.particles = 1 is outside \[2, 10000\]"),
        (lambda d: d["pso"].__setitem__("goal", 0.0), r"\[pso\]\.goal = 0.0 is outside \(0, 1\)"),
        (lambda d: d["tracker"].__setitem__("kd", float("nan")), r"\[tracker\]\.kd must be finite"),
        (lambda d: d["reference"].__setitem__("tracking_error_deg_s", -1.0), r"\[reference\]\.tracking_error_deg_s"),
        # lengths, required keys, cross-field rules
        (lambda d: d.__setitem__("base_attitude", [1.0, 0.0, 0.0]), r"'base_attitude' must have 4 entries"),
        (lambda d: d.__setitem__("selected_rate", []), r"'selected_rate' must have 8 entries, got 0"),
        (lambda d: d.pop("duration"), r"missing key 'duration'"),
        (lambda d: d.__setitem__("base_attitude", [0.9, 0.0, 0.0, 0.0]), r"unit quaternion"),
    ],
)
def test_case_schema_refuses(edit, pattern):
    _refused(edit, pattern)


def test_case_errors_are_schema_errors():
    assert issubclass(CaseError, SchemaError) and issubclass(CaseError, ValueError)


def test_defaults_fill_absent_tables():
    d = _case1()
    for k in ("pso", "tracker", "reference", "remaining_guess", "base_linear_velocity", "description"):
        d.pop(k)
    c = case_from_dict(d, name="lean")
    assert c.pso == {"particles": 100, "inertia": 0.8, "c1": 1.5, "c2": 1.5, "goal": 1e-8}
    assert c.tracker == {"kp": 50.0, "kd": 5.0} and c.reference == {}
    assert list(c.remaining_guess) == [0.0] * 6 and list(c.base_linear_velocity) == [0.0] * 3


def test_valid_cases_keep_their_values_and_digest():
    from mjdetumble.model.cases import load_case

    c = load_case(1)
    assert c.digest == case_from_dict(_case1(), name="case1").digest
    assert isinstance(c.pso["particles"], int) and c.pso["particles"] == 100


def test_a_toy_schema_exercises_every_rule():
    t = Table("toy", (
        Field("n", "integer", low=0, high=3),
        Field("x", "number", "m", "a length", 1.0, low=0, low_open=True),
        Field("v", "numbers", length=2, default=[0.0, 0.0]),
        Field("s", "strings", default=None),
        Field("sub", "table", table=Table("sub", (Field("k", "number", default=2.0),)), default={}),
    ))
    assert t.check({"n": 3}, where="f") == {"n": 3, "x": 1.0, "v": [0.0, 0.0], "sub": {"k": 2.0}}
    for data, pattern in [
        ({"n": 4}, r"'n' = 4 is outside \[0, 3\]"), ({"n": 1, "x": 0}, r"'x' = 0 is outside > 0 m \(a length\)"),
        ({"n": 1, "v": [1.0]}, r"'v' must have 2 entries"), ({"n": 1, "s": "a"}, r"'s' must be a list"),
        ({"n": 1, "sub": {"kk": 1}}, r"unknown key \[sub\]\.kk; did you mean 'k'"), ([], r"the file must be a table"),
        ({}, r"missing key 'n'"),
    ]:
        with pytest.raises(SchemaError, match=pattern):
            t.check(data, where="f")
    with pytest.raises(ValueError, match="unknown field kind"):
        Field("bad", "complex")
    text = markdown(t)
    assert "| `x` | number | m | > 0 | `1.0` | a length |" in text and "### toy: sub" in text


def test_case_schema_documents_every_field():
    keys = CASE_SCHEMA.keys()
    assert keys[:3] == ["description", "duration", "range_deg"] and "thrusters" in keys
    assert all(f.doc for f in CASE_SCHEMA.fields if f.kind != "table")


def _model_text():
    return resources.files("mjdetumble").joinpath("model/data/model.toml").read_text()


@pytest.mark.parametrize(
    "edit, pattern",
    [
        (lambda t: t.replace("a = [0.0, 0.0, 0.25]", "aa = [0.0, 0.0, 0.25]", 1),
         r"unknown key \[bodies.B2\]\.aa; did you mean 'a'"),
        (lambda t: t.replace("B1  = { mass = 500.0,", "B1  = { mass = nan,", 1), r"\[bodies.B1\]\.mass must be finite"),
        (lambda t: t.replace("B1  = { mass = 500.0,", "B1  = { mass = 1e308,", 1), r"\[bodies.B1\]\.mass = 1e\+308 is outside"),
        (lambda t: t.replace("B1  = { mass = 500.0,", "B1  = { mass = true,", 1), r"\[bodies.B1\]\.mass must be a number"),
        (lambda t: t.replace("J = [240.0, 240.0, 240.0]", "J = [240.0, 24.0, 24.0]", 1),
         r"\[bodies.B1\].J .* triangle inequality"),
        (lambda t: t.replace("H2 = [-1.0, 0.0, 0.0]", "H2 = [0.0, 0.0, 0.0]", 1), r"\[axes\]\.H2 is zero"),
        (lambda t: t.replace("H2 = [-1.0, 0.0, 0.0]\n", "", 1), r"missing key \[axes\]\.H2"),
        (lambda t: t.replace("alpha_quat = [0.0, 1.0, 0.0, 0.0]", "alpha_quat = [0.0, 0.9, 0.0, 0.0]", 1),
         r"\[grasp\]\.alpha_quat must be a unit quaternion"),
        (lambda t: t.replace("[visual]", "[visuals]", 1), r"unknown key 'visuals'; did you mean 'visual'"),
        (lambda t: t.replace("link_radius = 0.06", "link_radius = 0.0", 1), r"\[visual\]\.link_radius = 0.0 is outside"),
    ],
)
def test_model_schema_refuses(tmp_path, edit, pattern):
    from mjdetumble.model.params import ModelFileError, load_model

    text = edit(_model_text())
    assert text != _model_text()
    path = tmp_path / "model.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError, match=pattern):
        load_model(path)


def test_model_file_errors_name_the_file(tmp_path):
    from mjdetumble.model.params import ModelFileError, load_model

    with pytest.raises(ModelFileError, match="model file .*none.toml does not exist"):
        load_model(tmp_path / "none.toml")
    (tmp_path / "bad.toml").write_text("[bodies\n")
    with pytest.raises(ModelFileError, match=r"bad.toml: not valid TOML"):
        load_model(tmp_path / "bad.toml")


def test_valid_model_file_is_unchanged(tmp_path):
    from mjdetumble.model.params import load_model

    (tmp_path / "m.toml").write_text(_model_text())
    assert load_model(tmp_path / "m.toml").digest() == load_model().digest()


def test_inputs_doc_is_current():
    from pathlib import Path

    from mjdetumble.studies import inputs_doc

    path = Path(__file__).resolve().parents[1] / "docs" / "inputs.md"
    assert path.read_text() == inputs_doc.render(), "docs/inputs.md is stale: run python scripts/inputs_doc.py"
