import tomllib
from importlib import resources

import numpy as np
import pytest

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import CaseError, case_from_dict, load_case, packaged_cases


def _case1_data():
    return tomllib.loads(resources.files("mjdetumble").joinpath("model/data/cases/case1.toml").read_text())


def test_packaged_cases():
    assert packaged_cases() == ["case1", "case2"]
    for key in (1, "1", "case1"):
        assert load_case(key).name == "case1"
    c = load_case(1)
    assert c.selected_names == ["H2", "H3", "H4", "H6", "H7", "H8", "H9", "H12"]
    assert c.remaining_names == ["H5", "H10", "H11", "H13", "H14", "H15"]
    assert c.range_rad == pytest.approx(np.radians(15))


def test_load_from_path(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text(resources.files("mjdetumble").joinpath("model/data/cases/case1.toml").read_text())
    c = load_case(p)
    assert c.name == "mine" and c.digest == load_case(1).digest


def test_unknown_case_name():
    with pytest.raises(CaseError, match="unknown case"):
        load_case("case9")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d["selected"].__setitem__(0, "H1"), "unknown joint"),
        (lambda d: d["selected"].__setitem__(1, "H2"), "more than once"),
        (lambda d: d.__setitem__("selected_rate", d["selected_rate"][:7]), "must have 8 entries"),
        (lambda d: d["selected_angle"].__setitem__(2, float("nan")), r"'selected_angle\[2\]' must be finite"),
        (lambda d: d["base_angular_velocity"].__setitem__(0, float("inf")), r"'base_angular_velocity\[0\]' must be finite"),
        (lambda d: d.__setitem__("duration", 0.0), r"'duration' = 0.0 is outside \[1, 3600\] s"),
        (lambda d: d.__setitem__("duration", -5.0), r"'duration' = -5.0 is outside"),
        (lambda d: d.__setitem__("range_deg", 0.0), r"'range_deg' = 0.0 is outside \[1, 90\) deg"),
        (lambda d: d["selected"].append("H5"), "got 9: that over-constrains"),
        (lambda d: d["selected"].pop(), "got 7: that under-constrains"),
        (lambda d: d.__setitem__("remaining", ["H5"]), "must be the other six joints"),
        (lambda d: d.pop("selected_rate"), "missing key 'selected_rate'"),
    ],
)
def test_validation_errors(edit, message):
    d = _case1_data()
    edit(d)
    with pytest.raises(CaseError, match=message):
        case_from_dict(d, name="bad")


def test_dependent_joint_set_is_rejected(collinear_model):
    bad = collinear_model
    d = _case1_data()
    d["selected"] = ["H4", "H5", "H6", "H7", "H8", "H9", "H10", "H11"]
    d.pop("remaining")
    d["remaining_guess"] = [0.0, 0.0, 2.69, -0.5, 0.0, 0.0]
    case = case_from_dict(d, name="dependent")
    with pytest.raises(CaseError, match="not independent|does not close"):
        initial_state(bad, case)


def test_case_digest_ignores_reference():
    d = _case1_data()
    base = case_from_dict(d, name="x").digest
    d["reference"]["remaining_rate"] = [0.0] * 6
    assert case_from_dict(d, name="x").digest == base
    d["duration"] = 30.0
    assert case_from_dict(d, name="x").digest != base


def test_overrides_make_a_new_case_with_its_own_digest():
    from mjdetumble.model.cases import with_overrides

    c = load_case(2)
    v = with_overrides(c, duration=20.0)
    assert v.name == "case2@20s" and v.duration == 20.0 and v.digest != c.digest
    assert with_overrides(c, duration=20.0).digest == v.digest
    w = with_overrides(c, range_deg=20.0)
    assert np.isclose(w.range_rad, np.radians(20.0)) and w.digest not in (c.digest, v.digest)
    with pytest.raises(CaseError, match=r"duration must lie in \[1, 3600\] s, got -1.0"):
        with_overrides(c, duration=-1.0)
    with pytest.raises(CaseError, match="range"):
        with_overrides(c, range_deg=95.0)


def test_scripts_case_options(tmp_path):
    """--case / --case-file as every script parses them; a missing file is a CaseError."""
    import argparse

    from mjdetumble.model.cases import CaseError, add_case_arguments, case_from_args

    ap = argparse.ArgumentParser()
    add_case_arguments(ap)
    assert case_from_args(ap.parse_args([])).name == "case1"
    assert case_from_args(ap.parse_args(["--case", "2"])).name == "case2"
    with pytest.raises(CaseError, match="does not exist"):
        case_from_args(ap.parse_args(["--case-file", str(tmp_path / "none.toml")]))
    with pytest.raises(SystemExit):
        ap.parse_args(["--case", "2", "--case-file", "x.toml"])


def test_conditioning_threshold_refuses_ill_conditioned_sets(model, monkeypatch):
    """Issue 16: a set at sigma_min/sigma_max 6e-6 passed the old 1e-8 check and planned with 2,800 rad/s.

    The rule is exercised at Case 1's own ratio: a threshold just above it refuses the case with the
    conditioning message, one just below accepts it; the shipped threshold leaves both paper cases a margin.
    """
    import mjdetumble.analytic.initial as initial
    from mjdetumble.analytic import kinematics as K

    case = load_case(1)
    st = initial_state(model, case)
    s = np.linalg.svd(K.closure_jacobian(K.forward(model, st.theta))[:, case.remaining], compute_uv=False)
    ratio = s[-1] / s[0]
    monkeypatch.setattr(initial, "SIGMA_RATIO_MIN", ratio * 1.01)
    with pytest.raises(CaseError, match=r"not independent enough .* sigma_min/sigma_max = .* < "):
        initial.initial_state(model, case)
    monkeypatch.setattr(initial, "SIGMA_RATIO_MIN", ratio * 0.99)
    initial.initial_state(model, case)
    monkeypatch.undo()
    for c in (load_case(1), load_case(2)):
        st = initial_state(model, c)
        s = np.linalg.svd(K.closure_jacobian(K.forward(model, st.theta))[:, c.remaining], compute_uv=False)
        assert s[-1] / s[0] > 10 * initial.SIGMA_RATIO_MIN


def test_case_and_case_file_exclude_each_other_whatever_the_value(tmp_path):
    import argparse

    from mjdetumble.model.cases import add_case_arguments, case_from_args

    ap = argparse.ArgumentParser(exit_on_error=False)
    add_case_arguments(ap)
    for value in ("1", "2", "case1"):  # "1" is interned like the default: argparse used to let it through
        with pytest.raises(argparse.ArgumentError, match="not allowed with argument"):
            ap.parse_args(["--case", value, "--case-file", str(tmp_path / "x.toml")])
    assert case_from_args(ap.parse_args([])).name == "case1"
    assert case_from_args(ap.parse_args(["--case", "2"])).name == "case2"
