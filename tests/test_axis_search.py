"""The axis search (issue 9): its pieces agree with the kinematics, the ranking rule, and a small run end to end."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from mjdetumble.analytic import kinematics as K
from mjdetumble.model.cases import load_case
from mjdetumble.planning import axis_search as A
from mjdetumble.planning.problem import PlanProblem
from mjdetumble.planning.trajectory import N_VARS
from mjdetumble.studies import axis_report as AR

ROOT = Path(__file__).resolve().parent.parent


def own_candidate(model):
    """The model's own geometry as a search candidate (grasp re-derived at the paper's angles)."""
    idx = np.array([[int(np.flatnonzero(np.all(A.AX6 == ax, 1))[0]) for ax in model.axes]])
    return A.derive_grasps(model, idx, A.paper_configuration(load_case(1)))


def test_perpendicular_assignments():
    a = A.perpendicular_assignments()
    assert a.shape == (24576, 7)
    assert np.all(np.abs(np.einsum("nka,nka->nk", A.AX6[a[:, 1:]], A.AX6[a[:, :-1]])) == 0)


def test_derived_grasp_of_the_model_is_the_model_grasp(model, case1):
    thp = A.paper_configuration(case1)
    c = own_candidate(model)
    np.testing.assert_allclose(c.grasp_beta[0], model.grasp_beta, atol=1e-12)
    q = c.grasp_beta_quat[0] * np.sign(c.grasp_beta_quat[0] @ model.grasp_beta_quat)
    np.testing.assert_allclose(q, model.grasp_beta_quat, atol=1e-12)
    assert np.abs(K.closure_residual(K.forward(c.model(model, 0), thp))).max() < 1e-12


def test_rate_fit_error_is_the_angular_closure(model, state1, case1):
    """With the model's own derived rates, the angular closure of each arm is exact."""
    idx = np.array([[int(np.flatnonzero(np.all(A.AX6 == ax, 1))[0]) for ax in model.axes]])
    th = A.paper_configuration(case1)
    for joints in (range(7), range(7, 14)):
        e = A.rate_fit_error(idx[:, list(joints)], th, state1.theta_dot, list(joints), state1.base_omega, state1.target_omega)
        assert e[0] < 1e-12


def test_regularity_agrees_with_the_rollout(model, case1):
    """Two implementations of closure tracking along a trajectory: the search's and the planner's."""
    c = own_candidate(model)
    thp = A.paper_configuration(case1)
    rng = np.random.default_rng(4)
    xs = np.concatenate([np.zeros((1, N_VARS)), np.concatenate([rng.uniform(-5, 5, (3, 16)), rng.uniform(-1.5, 1.5, (3, 8))], 1)])
    regular = []
    for x in xs:
        c1 = dataclasses.replace(c)
        c1.regular = {}
        A.regular_fraction(model, c1, case1, thp, x[None])
        regular.append(c1.regular["case1"][0])
    ok = PlanProblem(model, case1, dt=0.25).run(xs).ok
    np.testing.assert_array_equal(np.array(regular) == 1.0, ok)


@pytest.mark.slow  # the reconstruction study, small: 35 s (the default suite stays under 10 min on 2 cores)
def test_reconstruct_small_run(tmp_path):
    """The whole search, small: every stage runs, the report files are written, the top rows are planned."""
    out = tmp_path / "r"
    lines = []
    # a small search with the plausibility filter opened up, so that a few candidates reach every stage
    rep = AR.reconstruct(
        out=out, pairs=60, samples=2, plan_top=1, plan_iter=1, rate_fit=3, face_tol=2, approach_deg=180, echo=lines.append
    )
    assert rep == json.loads(out.with_suffix(".json").read_text())
    assert rep["n_ranked"] == len(rep["ranking"]) > 0
    row = rep["ranking"][0]
    for key in ("axes_alpha", "axes_beta", "regular_case1", "regular_case2", "cond_case1", "rate_err_case1", "j0_case1"):
        assert key in row
    assert "plan_J_case1" in row and "plan_J_case1" not in rep["ranking"][1]
    assert out.with_suffix(".md").read_text().startswith("# Axis search results")
    assert lines[0].startswith("[1] ") and lines[-1].startswith("wrote ")


def test_ranking_rule_puts_the_weaker_case_first():
    """Both cases must be feasible: a candidate regular in both outranks one regular in a single case."""
    n = 3
    z = np.zeros(n)
    c = A.Candidates(np.zeros((n, 14), int), np.zeros((n, 3)), np.zeros((n, 4)), z, np.ones(n, bool), z)
    c.regular = {"case1": np.array([1.0, 0.5, 0.5]), "case2": np.array([0.0, 0.5, 0.5])}
    c.j0 = {"case1": np.array([0.1, 0.3, 0.2]), "case2": z}
    c.rate_err = c.target_err = {"case1": z, "case2": z}
    order, _ = AR.rank_candidates(c)
    assert order.tolist() == [2, 1, 0]


def test_sample_decisions_stay_in_the_sampling_box():
    xs = AR.sample_decisions(np.random.default_rng(0), 50)
    a, p = AR.SAMPLE_BOX
    assert xs.shape == (50, N_VARS) and np.all(xs[0] == 0)
    assert np.all(np.abs(xs[:, :16]) <= a) and np.all(np.abs(xs[:, 16:]) <= p)


def test_apply_candidate_rewrites_the_model_file(tmp_path, model):
    from mjdetumble.model.params import load_model

    text = (ROOT / "mjdetumble/model/data/model.toml").read_text()
    model_file = tmp_path / "model.toml"
    model_file.write_text(text)
    c = own_candidate(model)
    idx = c.axes_idx[0].tolist()
    report = tmp_path / "r.json"
    row = {"rank": 0, "axes_idx": idx, "axes_alpha": "a", "axes_beta": "b"}
    row |= {"grasp_beta": c.grasp_beta[0].tolist(), "grasp_beta_quat": c.grasp_beta_quat[0].tolist()}
    report.write_text(json.dumps({"ranking": [row]}))
    assert AR.apply_candidate(report, 0, model_file).startswith("applied rank 0")
    back = load_model(model_file)
    np.testing.assert_array_equal(back.axes, model.axes)
    np.testing.assert_allclose(back.grasp_beta, model.grasp_beta, atol=1e-12)
    with pytest.raises(ValueError, match="rank 5 is not in"):
        AR.apply_candidate(report, 5, model_file)
