"""Issue 20: a torque-continuous start, the joint-torque limit in the case file, planner and plant, the family check."""

import numpy as np
import pytest

from mjdetumble.analytic import dynamics as D
from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import JOINT_TORQUE_DEFAULT, CaseError, case_from_dict, load_case, with_overrides
from mjdetumble.planning.family import case_family, family_digest, natural_acceleration, same_family
from mjdetumble.planning.limits import CHECK_MARGIN, within
from mjdetumble.planning.plan_file import PlanError, save_plan
from mjdetumble.planning.problem import PlanProblem, finish_plan, load_plan, plan
from mjdetumble.planning.torque import CHECK_DT, torque_profile
from mjdetumble.planning.trajectory import N_VARS, JointTrajectories


class _Window:
    """The first ``duration`` seconds of a family (a rollout over them equals the full one's beginning)."""

    def __init__(self, family: JointTrajectories, duration: float):
        self.family, self.duration = family, duration

    def evaluate(self, x, t):
        return self.family.evaluate(x, t)


def _start_torque(model, case, family, x):
    st = initial_state(model, case)
    _, _, qdd = family.evaluate(x, np.array([0.0]))
    h, B = D.condensed(D.tree_terms(model, st.theta, st.nu))
    return np.abs(D.mixed_dynamics(h, B, case.selected, qdd[0])[1]).max()


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_natural_start_needs_no_torque_at_capture(model, name):
    """u(0) <= 1e-6 N m from the mixed dynamics, for any decision vector (the paper's family: 3.5 and 1,577 N m)."""
    case = load_case(name)
    st = initial_state(model, case)
    fam = case_family(model, case, st)
    assert fam.start_term == case.trajectory["start_term_s"] > 0
    rng = np.random.default_rng(1)
    for x in (np.zeros(N_VARS), rng.uniform(-3, 3, N_VARS)):
        assert _start_torque(model, case, fam, x) <= 1e-6
    rest = case_family(model, case, st, start="rest")
    assert _start_torque(model, case, rest, np.zeros(N_VARS)) > 3.0
    _, _, qdd = fam.evaluate(np.zeros(N_VARS), np.array([0.0]))
    np.testing.assert_allclose(qdd[0], natural_acceleration(model, st, case.selected), rtol=1e-9, atol=1e-12)


def test_case_file_limits_and_trajectory_table(case1):
    assert np.all(case1.joint_torque_limit == JOINT_TORQUE_DEFAULT) and case1.joint_torque_limit.shape == (14,)
    import tomllib
    from importlib import resources

    data = tomllib.loads(resources.files("mjdetumble").joinpath("model/data/cases/case1.toml").read_text())
    per = list(np.linspace(50, 180, 14))
    c = case_from_dict(data | {"limits": {"joint_torque_per_joint_nm": per}}, name="x")
    np.testing.assert_allclose(c.joint_torque_limit, per)
    assert c.digest == case1.digest  # limits and trajectory settings are not physical inputs of the plan
    for bad, match in (
        ({"limits": {"joint_torque_nm": 0.0}}, "outside"),
        ({"limits": {"joint_torque_nm": 1e9}}, "outside"),
        ({"trajectory": {"start": "fast"}}, "start must be one of"),
        ({"trajectory": {"start_term_s": 60.0}}, "below 'duration'"),
    ):
        with pytest.raises(CaseError, match=match):
            case_from_dict(data | bad, name="x")
    with pytest.raises(CaseError, match="start term"):
        with_overrides(case1, duration=10.0)


def test_problem_takes_the_case_limit_or_another(model, case2):
    sel = case2.selected
    assert np.all(PlanProblem(model, case2, dt=2.0).torque_limit == case2.joint_torque_limit[sel])
    assert PlanProblem(model, case2, dt=2.0, torque_limit=None).torque_limit is None
    assert np.all(PlanProblem(model, case2, dt=2.0, torque_limit=75.0).torque_limit == 75.0)


def test_family_digest_and_comparison(model, case1):
    st = initial_state(model, case1)
    a, b = case_family(model, case1, st).spec(), case_family(model, case1, st, start="rest").spec()
    assert same_family(a, a) and not same_family(a, b) and family_digest(a) != family_digest(b)
    jitter = dict(a, center=(np.asarray(a["center"]) * (1 + 1e-13)).tolist())
    assert same_family(a, jitter)


def test_a_plan_of_another_family_is_refused(model, case1, tmp_path):
    """A plan made in the paper's family is refused by a run configured for the natural start, and back."""
    rest = PlanProblem(model, case1, dt=2.0)
    rest.family = case_family(model, case1, rest.state, start="rest")
    path = save_plan(finish_plan(rest, np.zeros(N_VARS), method="gn", seed=0, wall_s=0, rollouts=0), tmp_path / "rest.json")
    with pytest.raises(PlanError, match="another trajectory family"):
        load_plan(path, case=case1, model=model)  # the case's family: the natural start
    assert load_plan(path, case=case1, model=model, family=rest.family).family_digest == family_digest(rest.family.spec())
    legacy = tmp_path / "legacy.json"
    d = __import__("json").loads(path.read_text())
    del d["family"], d["family_digest"], d["checksum"]  # a file from before families (and checksums) were recorded
    legacy.write_text(__import__("json").dumps(d))
    with pytest.raises(PlanError, match="records no trajectory family"):
        load_plan(legacy, case=case1, model=model)
    assert load_plan(legacy, family=None).family is None


def test_plan_file_records_the_torques(model, case1, tmp_path):
    problem = PlanProblem(model, case1, dt=2.0)
    p = load_plan(save_plan(finish_plan(problem, np.zeros(N_VARS), method="gn", seed=0, wall_s=0, rollouts=0),
                            tmp_path / "p.json"), case=case1, model=model)  # fmt: skip
    assert p.start_torque_nm <= 1e-6 and p.torque_check_dt == pytest.approx(CHECK_DT)
    assert 1.0 < p.peak_torque_nm < 50.0 and p.peak_torque_joint in case1.selected_names
    assert 0.0 <= p.peak_torque_time_s <= case1.duration
    assert p.torque_limit_nm == [JOINT_TORQUE_DEFAULT] * 8 and p.feasible


def _fine_peak(problem, x, until: float) -> float:
    """Peak |u| over [0, until] on a grid 10x finer than the check grid."""
    short = PlanProblem(problem.model, problem.case, dt=problem.dt, state=problem.state, family=problem.family)
    short.family = _Window(problem.family, until)
    return torque_profile(short, x, dt=CHECK_DT / 10).peak


@pytest.mark.slow
@pytest.mark.parametrize("limit", [5.0, 4.5])
def test_the_planner_never_returns_a_plan_over_the_limit(model, case1, limit):
    """Case 1 in the paper's family peaks at 5.8 N m (H7, 44 s): the torque hinge brings it within 5 N m (12 s),
    not within 4.5 N m; a returned plan holds on a 10x finer grid, a failed one says so."""
    problem = PlanProblem(model, case1, torque_limit=limit)
    problem.family = case_family(model, case1, problem.state, start="rest")
    p = plan(problem, method="gn", seed=0, max_iter=40)
    if p.status == "goal reached":
        assert p.peak_torque_nm <= CHECK_MARGIN * limit and p.cost < 1e-8 and p.feasible
        assert _fine_peak(problem, p.x, case1.duration) <= limit
    else:
        assert p.status == "over the torque limit" and p.peak_torque_nm > CHECK_MARGIN * limit and not p.feasible
    assert (p.status == "goal reached") == (limit == 5.0)  # measured (docs/planning.md, "Torque limits")


def test_within_uses_the_margin(model, case1):
    problem = PlanProblem(model, case1, dt=2.0)
    prof = torque_profile(problem, np.zeros(N_VARS), dt=0.5)
    assert within(prof, None) and within(prof, np.full(8, prof.peak / CHECK_MARGIN * 1.0001))
    assert not within(prof, np.full(8, prof.peak))


def test_mujoco_saturates_at_the_limit():
    from mjdetumble.sim.plant import Plant

    plant = Plant()
    np.testing.assert_allclose(plant.torque_limit(), JOINT_TORQUE_DEFAULT)  # the committed scene: the default limit
    plant.reset_home()
    for limit in (JOINT_TORQUE_DEFAULT, 100.0):
        plant.set_torque_limit(limit)
        cmd = np.where(np.arange(14) % 2, 5e3, -5e3)
        cmd[0] = 0.5 * limit  # within the limit: passed through
        plant.set_joint_torques(cmd)
        plant.step()
        tau = plant.joint_actuator_torques()
        np.testing.assert_allclose(tau[1:], np.sign(cmd[1:]) * limit, rtol=1e-12)
        assert tau[0] == pytest.approx(0.5 * limit)
    plant.set_torque_limit(None)
    assert np.all(np.isinf(plant.torque_limit()))
    with pytest.raises(ValueError, match="positive"):
        plant.set_torque_limit(-1.0)
