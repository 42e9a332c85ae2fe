"""The plans shipped in mjdetumble/planning/plans/ belong to the current model and cases and do what they claim."""

import json

import numpy as np
import pytest

from mjdetumble.model.cases import load_case
from mjdetumble.planning.plan_file import shipped_plan_path
from mjdetumble.planning.problem import PlanProblem, load_plan

SHIPPED = ["case1", "case2"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_plan_reevaluates_to_its_recorded_cost(model, name):
    case = load_case(name)
    p = load_plan(shipped_plan_path(name), case=case, model=model)
    problem = PlanProblem(model, case, dt=p.rollout_dt)
    J = problem.cost(p.x[None])[0]
    assert np.isclose(J, p.cost, rtol=1e-6, atol=1e-15)
    goal = float(case.pso["goal"])
    assert J < goal and p.status == "goal reached"
    # a finer rollout step agrees: the plan is not an artefact of the 0.5 s step
    assert PlanProblem(model, case, dt=0.1).cost(p.x[None])[0] < goal


def test_shipped_plans_have_the_documented_keys():
    for name in SHIPPED:
        d = json.loads(shipped_plan_path(name).read_text())
        for key in ("case", "case_digest", "model_digest", "method", "seed", "x", "cost", "omega_s", "wall_s", "rollouts",
                    "family", "family_digest", "peak_torque_nm", "peak_torque_per_joint_nm", "peak_torque_joint",
                    "peak_torque_time_s", "start_torque_nm", "torque_limit_nm"):  # fmt: skip
            assert key in d, (name, key)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_plans_start_without_torque_and_stay_within_the_limit(model, name):
    """Issue 20: u(0) <= 1e-6 N m, the recorded peak is the check grid's and within the case's limit."""
    from mjdetumble.planning.torque import torque_profile

    case = load_case(name)
    p = load_plan(shipped_plan_path(name), case=case, model=model)  # the case's family (natural start)
    assert p.start_torque_nm <= 1e-6 and p.feasible
    assert p.peak_torque_nm <= 0.995 * case.joint_torque_limit[case.selected].min()
    prof = torque_profile(PlanProblem(model, case), p.x)
    assert np.isclose(prof.peak, p.peak_torque_nm, rtol=1e-6) and prof.start <= 1e-6
