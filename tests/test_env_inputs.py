"""Issue 27 item 2: both envs validate the same way (one check per keyword, in envs.task).

Each bad keyword is tried on the single env (``DualArmDetumbleEnv``) and on the batched env
(``DualArmDetumbleVectorEnv``) wherever the keyword applies: the same exception type and message fragment
at construction (never later, in ``reset``), and for a shared keyword the same message. Bad actions are
tried on both envs' ``step``.
"""

import math
import sys

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs import task as T
from envs.detumble import DualArmDetumbleEnv
from envs.vector import DualArmDetumbleVectorEnv, bytes_per_env
from mjdetumble.analytic import batched
from mjdetumble.model.cases import CaseError
from mjdetumble.planning.plan_file import PlanError, shipped_plan_path
from mjdetumble.sim.render import RenderError

BOTH, SINGLE, VECTOR = ("single", "vector"), ("single",), ("vector",)


def _make(kind: str, **kw):
    """A small env of the kind: the single env on the analytic preset (no MuJoCo stepping), or 2 batched envs."""
    if kind == "single":
        return DualArmDetumbleEnv(**{"integrator": "analytic", **kw})
    return DualArmDetumbleVectorEnv(**{"num_envs": 2, **kw})


@pytest.fixture(scope="module")
def case2_plan():
    from mjdetumble.model.cases import load_case
    from mjdetumble.model.params import load_model
    from mjdetumble.planning.problem import load_plan

    return load_plan(shipped_plan_path("case2"), case=load_case(2), model=load_model())


_NAN, _INF = float("nan"), float("inf")
# (kwargs, exception, message fragment (regex), the envs it applies to); "PLAN2" is replaced by Case 2's plan
KEYWORD_CASES = [
    # case
    (dict(case=True), ValueError, r"case must be a packaged case name or number.* got bool True", BOTH),
    (dict(case=1.5), ValueError, r"case must be .* got float 1.5", BOTH),
    (dict(case=None), ValueError, r"case must be .* got NoneType None", BOTH),
    (dict(case=""), ValueError, r"case must be", BOTH),
    (dict(case="case9"), CaseError, r"unknown case 'case9'", BOTH),
    # plan: a plan of another case is refused in every action mode, with the reason
    (dict(plan="PLAN2"), PlanError, r"plan for 'case2' does not belong to case 'case1'", BOTH),
    (dict(plan="PLAN2", action_mode="residual"), PlanError, r"plan for 'case2' does not belong to case 'case1'", BOTH),
    (dict(plan=str(shipped_plan_path("case2"))), PlanError, r"was made for case 'case2'.* not for case 'case1'", BOTH),
    (dict(plan=3), ValueError, r"plan must be None .* got int 3", BOTH),
    (dict(plan=""), ValueError, r"plan must be None", BOTH),
    # modes and choices
    (dict(action_mode="position"), ValueError, r"unknown action_mode 'position'", BOTH),
    (dict(action_mode=None), ValueError, r"unknown action_mode NoneType None", BOTH),
    (dict(integrator="euler"), ValueError, r"unknown integrator 'euler'", BOTH),
    (dict(integrator="fast"), ValueError, r"unknown integrator 'fast'; choose from \['analytic'\]", VECTOR),
    (dict(hold="foh"), ValueError, r"unknown hold 'foh'", BOTH),
    (dict(hold=["zoh"]), ValueError, r"unknown hold list \['zoh'\]", BOTH),
    # torque_limit
    (dict(torque_limit=True), ValueError, r"torque_limit must be a number .* got bool True", BOTH),
    (dict(torque_limit=1 + 0j), ValueError, r"torque_limit must be a number .* got complex", BOTH),
    (dict(torque_limit=_NAN), ValueError, r"torque_limit must be positive and finite", BOTH),
    (dict(torque_limit=[[1.0], [2.0, 3.0]]), ValueError, r"torque_limit must be a number", BOTH),
    # numbers > 0
    (dict(control_dt=0.0), ValueError, r"control_dt must be a finite number > 0, got 0.0", BOTH),
    (dict(control_dt=True), ValueError, r"control_dt must be a finite number > 0, got bool True", BOTH),
    (dict(control_dt=_INF), ValueError, r"control_dt must be a finite number > 0, got inf", BOTH),
    (dict(control_dt="0.1"), ValueError, r"control_dt must be a finite number > 0, got str '0.1'", BOTH),
    (dict(control_dt=10**400), ValueError, r"control_dt must be a finite number > 0, got int 1000", BOTH),
    (dict(control_dt=0.0003), ValueError, r"control_dt .* multiple of the physics timestep", SINGLE),
    (dict(remaining_range=0.0), ValueError, r"remaining_range must be a finite number > 0", BOTH),
    (dict(rate_limit=-1.0), ValueError, r"rate_limit must be a finite number > 0", BOTH),
    (dict(rate_limit=_INF), ValueError, r"rate_limit must be a finite number > 0", BOTH),
    (dict(weld_pos_limit=True), ValueError, r"weld_pos_limit must be a finite number > 0, got bool", BOTH),
    (dict(weld_rot_limit=_NAN), ValueError, r"weld_rot_limit must be a finite number > 0", BOTH),
    # numbers >= 0
    (dict(coast=-1.0), ValueError, r"coast must be a finite number >= 0", BOTH),
    (dict(coast=_NAN), ValueError, r"coast must be a finite number >= 0", BOTH),
    (dict(coast=0.05), ValueError, r"case duration \+ coast .* positive multiple of the control period", BOTH),
    (dict(tumble_noise=True), ValueError, r"tumble_noise must be a finite number >= 0, got bool", BOTH),
    (dict(tumble_noise=2.0), ValueError, r"tumble_noise must be at most 1", BOTH),
    (dict(ctrl_cost_weight=-1e-3), ValueError, r"ctrl_cost_weight must be a finite number >= 0", BOTH),
    (dict(ctrl_cost_weight=_INF), ValueError, r"ctrl_cost_weight must be a finite number >= 0", BOTH),
    (dict(termination_penalty=_NAN), ValueError, r"termination_penalty must be a finite number >= 0", BOTH),
    (dict(range_margin=np.bool_(True)), ValueError, r"range_margin must be a finite number >= 0, got bool", BOTH),
    # render
    (dict(render_mode="depth_array"), ValueError, r"render_mode must be None", BOTH),
    (dict(render_mode=1), ValueError, r"render_mode must be None.* got int 1", BOTH),
    (dict(render_mode="rgb_array"), ValueError, r"batched: render_mode must be None \(this env does not render\)", VECTOR),
    (dict(width=0), RenderError, r"render width must be an integer in \[1, 1280\]", SINGLE),
    (dict(height=True), RenderError, r"render height must be an integer", SINGLE),
    (dict(camera_name="nowhere"), RenderError, r"unknown camera 'nowhere'", SINGLE),
    # the batch's own: num_envs and substep
    (dict(num_envs=0), ValueError, r"num_envs must be a positive int, got int 0", VECTOR),
    (dict(num_envs=2.0), ValueError, r"num_envs must be a positive int, got float 2.0", VECTOR),
    (dict(num_envs=np.True_), ValueError, r"num_envs must be a positive int, got bool", VECTOR),
    (dict(num_envs="2"), ValueError, r"num_envs must be a positive int, got str '2'", VECTOR),
    (dict(num_envs=10**8), ValueError, r"num_envs=100000000 needs about .* GiB \(\d+ bytes per env.* above the budget", VECTOR),
    (dict(substep=-0.01), ValueError, r"substep must be a finite number > 0, got -0.01", VECTOR),
    (dict(substep=0), ValueError, r"substep must be a finite number > 0, got 0", VECTOR),
    (dict(substep=_NAN), ValueError, r"substep must be a finite number > 0, got nan", VECTOR),
    (dict(substep=True), ValueError, r"substep must be a finite number > 0, got bool True", VECTOR),
    (dict(substep=0.0037), ValueError, r"substep \(0.0037 s\) must divide control_dt \(0.1 s\) into whole steps", VECTOR),
    (dict(substep=1.0), ValueError, r"substep \(1 s\) must not exceed control_dt \(0.1 s\)", VECTOR),
    (dict(substep=0.05, control_dt=0.02, case="case2", torque_limit=250.0), ValueError, r"substep .* must not exceed", VECTOR),
    # v1's keywords (issue 28)
    (dict(reward="exp"), ValueError, r"reward", BOTH),
    (dict(scenario="random"), ValueError, r"scenario", BOTH),
    (dict(scenario="captures", capture_seed=True), ValueError, r"capture_seed must be an integer >= 0", BOTH),
    (dict(scenario="captures", case="PATHCASE"), ValueError, r"scenario='captures' draws random captures", BOTH),
    (dict(rate_scale=-1.0), ValueError, r"rate_scale", BOTH),
    (dict(rate_time_constant=0), ValueError, r"rate_time_constant", BOTH),
]

_CASES = [pytest.param(kind, kw, err, match, id=f"{kind}-{'-'.join(f'{k}={v!r}'[:40] for k, v in kw.items())}")
          for kw, err, match, kinds in KEYWORD_CASES for kind in kinds]


def _resolve(kw: dict, plan) -> dict:
    import dataclasses

    from mjdetumble.model.cases import load_case

    # a case of one's own (not a packaged case's family): Case 1 renamed
    special = {"PLAN2": lambda: plan, "PATHCASE": lambda: dataclasses.replace(load_case(1), name="mine")}
    return {k: (special[v]() if isinstance(v, str) and v in special else v) for k, v in kw.items()}


def test_the_table_is_large_and_covers_every_keyword():
    single = set(DualArmDetumbleEnv.__init__.__code__.co_varnames[1:DualArmDetumbleEnv.__init__.__code__.co_kwonlyargcount + 1])
    vec_code = DualArmDetumbleVectorEnv.__init__.__code__
    vector = set(vec_code.co_varnames[1:vec_code.co_argcount + vec_code.co_kwonlyargcount])
    covered = {k for kw, *_ in KEYWORD_CASES for k in kw}
    assert single | vector <= covered, sorted((single | vector) - covered)
    assert len(_CASES) >= 25


@pytest.mark.parametrize("kind, kwargs, error, match", _CASES)
def test_bad_keyword_is_refused_at_construction(kind, kwargs, error, match, case2_plan):
    with pytest.raises(error, match=match):
        _make(kind, **_resolve(kwargs, case2_plan))


def test_both_envs_give_the_same_message(case2_plan):
    """One check per keyword: a keyword of both envs is refused with the very same message (but the render mode's and
    the integrator's, whose choices differ: the batched env has the analytic preset only)."""
    shared = [kw for kw, _, _, kinds in KEYWORD_CASES if kinds == BOTH and not {"render_mode", "integrator"} & set(kw)]
    for kw in shared:
        got = []
        for kind in BOTH:
            with pytest.raises(ValueError) as exc:
                _make(kind, **_resolve(kw, case2_plan))
            got.append((type(exc.value), str(exc.value)))
        assert got[0] == got[1], kw


def test_through_gymnasium_make_and_make_vec(case2_plan):
    with pytest.raises(PlanError, match="does not belong to case 'case1'"):
        gym.make(envs.ENV_ID, integrator="analytic", plan=case2_plan)
    with pytest.raises(PlanError, match="does not belong to case 'case1'"):
        gym.make_vec(envs.ENV_ID, num_envs=2, plan=case2_plan)
    with pytest.raises(ValueError, match="substep"):
        gym.make_vec(envs.ENV_ID, num_envs=2, substep=0.0037)
    with pytest.raises(ValueError, match="num_envs=100000000 needs about"):
        gym.make_vec(envs.ENV_ID, num_envs=10**8)


# --- actions: (single action (8,), message fragment); the batched env gets it as row 1 of zeros (2, 8) -------------
def _at(i, v, dtype=float):
    a = np.zeros(8, dtype)
    a[i] = v
    return a


ACTION_CASES = [
    (np.zeros(8, bool), r"action must be real numbers .* got dtype bool"),
    ([False] * 8, r"action must be real numbers .* got dtype bool"),
    (np.zeros(8, complex), r"action must be real numbers .* got dtype complex128"),
    (np.array([0.0] * 7 + [None]), r"action must be real numbers .* got dtype object"),
    (np.array(["0.5"] * 8), r"action must be real numbers .* got dtype <U3"),
    (np.zeros(7), r"action must have shape"),
    (0.0, r"action must have shape"),
    (_at(3, np.nan), r"action has non-finite entries \(NaN or inf\) at .*H6"),
    (_at(7, -np.inf), r"action has non-finite entries \(NaN or inf\) at .*H12"),
    (_at(2, 1.5), r"action outside \[-1, 1\] at .*H4"),
    (_at(0, -2, int), r"action outside \[-1, 1\] at .*H2"),
]


@pytest.fixture(scope="module")
def single_env():
    env = _make("single")
    env.reset(seed=0)
    return env


@pytest.fixture(scope="module")
def vector_env():
    venv = _make("vector")
    venv.reset(seed=0)
    return venv


@pytest.mark.parametrize("action, match", ACTION_CASES)
def test_bad_action_is_refused_by_both_envs(action, match, single_env, vector_env):
    with pytest.raises(ValueError, match=match):
        single_env.step(action)
    if np.ndim(action) == 1 and len(action) == 8:
        batch = np.stack([np.zeros(8, np.asarray(action).dtype), np.asarray(action)])
        bad = match if "at " not in match else match.replace(r"at .*", r"at env 1 joint ")
    else:  # a wrong shape: (7,) or a scalar is a wrong batch too
        batch, bad = action, match
    with pytest.raises(ValueError, match=bad):
        vector_env.step(batch)
    assert single_env._step_count == 0 and not vector_env._steps.any()  # nothing was simulated


def test_a_ragged_action_names_the_action(single_env, vector_env):
    with pytest.raises(ValueError, match=r"action must be an array of shape \(8,\)"):
        single_env.step([[0.0] * 8, [0.0] * 7])
    with pytest.raises(ValueError, match=r"action must be an array of shape \(2, 8\)"):
        vector_env.step([[0.0] * 8, [0.0] * 7])


def test_valid_actions_of_every_real_dtype_still_step():
    env, venv = _make("single"), _make("vector")
    for a in (np.zeros(8, np.float32), np.zeros(8), np.zeros(8, np.int64), [0.0] * 8, [0] * 8, np.full(8, 1, np.int8)):
        env.reset(seed=0)
        venv.reset(seed=0)
        env.step(a)
        venv.step(np.stack([np.asarray(a)] * 2))


# --- render_mode="human": refused without a display, before any GLFW call ---------------------------------------
@pytest.mark.skipif(sys.platform in ("darwin", "win32"), reason="no DISPLAY needed there")
def test_human_render_mode_without_a_display_raises(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for make in (lambda: gym.make(envs.ENV_ID, render_mode="human"), lambda: DualArmDetumbleEnv(render_mode="human")):
        with pytest.raises(ValueError, match=r"render_mode='human' needs a display.*DISPLAY nor WAYLAND_DISPLAY"):
            make()
    with pytest.raises(ValueError, match=r"batched: render_mode must be None"):
        DualArmDetumbleVectorEnv(2, render_mode="human")
    assert "glfw" not in sys.modules or not T.has_display()


@pytest.mark.skipif(sys.platform in ("darwin", "win32"), reason="no DISPLAY needed there")
def test_human_render_mode_with_a_display_is_still_built(monkeypatch):
    """The check is the display variable only: construction opens no window (the viewer opens at reset)."""
    monkeypatch.setenv("DISPLAY", ":99")
    env = DualArmDetumbleEnv(render_mode="human", integrator="analytic")
    assert env.render_mode == "human"
    env.close()


# --- valid values are unchanged -------------------------------------------------------------------------------
def test_default_substep_gives_the_former_sub_steps():
    """None splits control_dt into ceil(control_dt / 0.05) sub-steps: what batched.advance did with substep=0.05."""
    for dt in (0.1, 0.02, 0.12, 0.2, 0.03):
        sub = T.check_substep(None, dt, default=batched.SUBSTEP)
        n_old = max(1, int(np.ceil(dt / batched.SUBSTEP - 1e-9)))
        assert max(1, int(np.ceil(dt / sub - 1e-9))) == n_old and dt / n_old == sub
    assert _make("vector").substep == 0.05
    assert _make("vector", case="case2", control_dt=0.02, torque_limit=250.0).substep == 0.02
    for sub in (0.1, 0.05, 0.025, 0.1 / 3):
        assert _make("vector", substep=sub).substep == pytest.approx(sub, rel=1e-12)


def test_valid_counts_and_the_memory_estimate():
    assert _make("vector", num_envs=np.int64(3)).num_envs == 3
    per = bytes_per_env(8, 20, residual=False)
    assert 70_000 < per < 100_000
    assert T.check_num_envs(100, per, budget=100 * per) == 100
    with pytest.raises(ValueError, match=r"num_envs=101 needs about .* at most 100 envs"):
        T.check_num_envs(101, per, budget=100 * per)
    assert T.memory_budget() > 0


def test_a_given_plan_of_the_case_is_still_taken():
    env = _make("single", plan=str(shipped_plan_path("case1")))
    assert env.plan.case == "case1"
    _make("vector", plan=shipped_plan_path("case1"))
    _make("vector", plan=env.plan, action_mode="residual")
    assert math.isclose(_make("single").plan.x[0], env.plan.x[0])
