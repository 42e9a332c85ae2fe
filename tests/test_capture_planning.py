"""Planning the captures users bring (issue 25): the brake family, the rollout's fine window, the hold test,
the auto planner's categories, the plan's family and range on load, the history bug, the start phase."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from mjdetumble.analytic.initial import initial_state
from mjdetumble.analytic.rollout import FINE_STEPS, step_times
from mjdetumble.model.captures import capture_case, draw_one
from mjdetumble.model.cases import AUTO, AUTO_MAX_RANGE_DEG, load_case
from mjdetumble.model.params import load_model
from mjdetumble.planning import capture as CP
from mjdetumble.planning.family import case_family, family_choices, natural_acceleration, plan_family
from mjdetumble.planning.hold import SINGULAR, TORQUE, hold_test, hold_x
from mjdetumble.planning.optimizers.restarts import best_so_far
from mjdetumble.planning.plan_file import PlanError, save_plan
from mjdetumble.planning.problem import PlanProblem, finish_plan, load_plan
from mjdetumble.planning.trajectory import BRAKE_SHARE, JointTrajectories

T = 60.0


@pytest.fixture(scope="module")
def model():
    return load_model()


def _brake(tb=2.0, b=None, rng_seed=4):
    rng = np.random.default_rng(rng_seed)
    th0, thd0 = rng.uniform(-2, 2, 8), rng.uniform(-0.2, 0.2, 8)
    b = rng.uniform(-0.05, 0.05, 8) if b is None else b
    return JointTrajectories.braking(th0, thd0, b, half_range=math.radians(30), duration=T, brake_s=tb), th0, thd0, b


def test_the_brake_family_matches_the_capture_and_stops_within_the_brake_time():
    fam, th0, thd0, b = _brake()
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-30, 30, (20, 16)), rng.uniform(-np.pi, np.pi, (20, 8))], 1)
    th, thd, thdd = fam.evaluate(x, np.array([0.0, T]))
    np.testing.assert_allclose(th[:, 0], np.broadcast_to(th0, (20, 8)), atol=1e-12)  # angle, rate, acceleration at t0
    np.testing.assert_allclose(thd[:, 0], np.broadcast_to(thd0, (20, 8)), atol=1e-12)
    np.testing.assert_allclose(thdd[:, 0], np.broadcast_to(b, (20, 8)), atol=1e-11)
    np.testing.assert_allclose(thd[:, 1], 0.0, atol=1e-9)  # at rest at tf, whatever x
    np.testing.assert_allclose(th[:, 1], fam.final_angle(x), atol=1e-9)
    # the pure brake: at rest from the brake time on, at the braked angle, and (b = 0) without reversing
    t = np.linspace(0, T, 1201)
    hb, hbd, _ = fam.evaluate(hold_x(fam), t)
    after = t >= 2.0
    np.testing.assert_allclose(hbd[after], 0.0, atol=1e-12)
    np.testing.assert_allclose(hb[after], np.broadcast_to(hb[-1], hb[after].shape), atol=1e-12)
    free, *_ = _brake(b=np.zeros(8))
    _, fd, _ = free.evaluate(hold_x(free), t[~after])
    assert np.all(fd * np.sign(thd0) >= -1e-15), "the brake reverses a joint"
    # the braked P is BRAKE_SHARE x t_b x P'(0): a joint travels about 0.4 t_b theta_dot0
    np.testing.assert_allclose(free.a0, BRAKE_SHARE * 2.0 * free.start_v, rtol=1e-12)
    with pytest.raises(ValueError, match="brake time"):
        JointTrajectories.braking(th0, thd0, b, half_range=0.5, duration=T, brake_s=T)


def test_the_rollout_grid_is_unchanged_without_a_fine_window_and_fine_within_one():
    t, th, h = step_times(60.0, 0.5)
    np.testing.assert_array_equal(t, np.arange(121) * 0.5)  # bit for bit the old grid
    np.testing.assert_array_equal(th, np.arange(241) * 0.25)
    t, th, h = step_times(60.0, 0.5, fine_window=1.5)
    assert t[0] == 0 and math.isclose(t[-1], 60.0) and np.all(h > 0) and math.isclose(h.sum(), 60.0)
    fine = t[:-1] < 1.5 - 1e-12
    assert fine.sum() >= FINE_STEPS and h[fine].max() <= 1.5 / FINE_STEPS + 1e-12 and h[~fine].max() <= 0.5 + 1e-12
    np.testing.assert_allclose(th[0::2], t) and np.testing.assert_allclose(th[1::2], t[:-1] + h / 2)


def test_the_hold_test_holds_case1_and_names_what_stops_a_capture(model):
    case = load_case(1)
    h = hold_test(model, case)
    assert h.holdable and h.brake_s == 1.0 and h.category == "" and "holdable" in h.message
    small = hold_test(model, case, torque_limit=0.5)  # no brake stops Case 1's joints with 0.5 N m
    assert not small.holdable and small.category == TORQUE and TORQUE in small.message
    assert all(t.regular for t in small.trials)


@pytest.fixture(scope="module")
def singular_capture(model):
    """Capture 0 of Case 2, seed 0: every brake turns the chain singular within a second."""
    return capture_case(draw_one(0, "case2", 0))


def test_a_capture_that_cannot_be_held_is_refused_fast(model, singular_capture):
    out = CP.plan_capture(model, singular_capture)
    assert not out.success and out.category == SINGULAR and out.wall_s < 30 and out.attempts == ()
    assert out.message.startswith(SINGULAR) and "\n" not in out.message
    rec = out.to_json()
    assert rec["category"] == SINGULAR and rec["hold"]["holdable"] is False and rec["cost"] == 2.0


@pytest.fixture(scope="module")
def capture1():
    return capture_case(draw_one(0, "case1", 0))


def test_the_failure_categories(model, capture1):
    quick = dict(max_iter=8, restarts=1, wide_restarts=0, final_wide_restarts=0, final_global_restarts=0, persist_s=0.0)
    # the widest range the case allows is its own 15 deg: Case 1's capture 0 needs more (it plans at 60 deg)
    narrow = dataclasses.replace(capture1, max_range_rad=capture1.range_rad)
    out = CP.plan_capture(model, narrow, options=CP.CaptureOptions(**quick))
    assert out.category == CP.UNREACHABLE and {a.range_deg for a in out.attempts} == {15.0}
    assert [a.start for a in out.attempts][:2] == ["brake", "natural"]  # then slower brakes (the second pass)
    assert [a.start_term_s for a in out.attempts[2:]] == [1.5, 2.0]  # the next slower brakes that hold
    assert out.to_json()["cost"] > 1e-8
    out = CP.plan_capture(model, capture1, options=CP.CaptureOptions(budget_s=0.05, **quick))
    assert out.category == CP.BUDGET and out.message.startswith(CP.BUDGET)
    out = CP.plan_capture(model, capture1, options=CP.CaptureOptions(**quick), torque_limit=1.0)
    assert out.category == TORQUE  # the hold test already needs more
    assert set(CP.FAILURE_CATEGORIES) == {SINGULAR, CP.UNREACHABLE, TORQUE, CP.BUDGET}


def test_the_range_ladder():
    assert CP.range_ladder(15, 85, (1, 2, 4)) == [15, 30, 60, 85]
    assert CP.range_ladder(30, 85, (1, 2, 4)) == [30, 60, 85]
    assert CP.range_ladder(15, 15, (1, 2, 4)) == [15]
    assert load_case(1).widest_range_rad == load_case(1).range_rad  # a named start: its own range
    auto = dataclasses.replace(load_case(1), trajectory={"start": AUTO, "start_term_s": 15.0})
    assert math.isclose(math.degrees(auto.widest_range_rad), AUTO_MAX_RANGE_DEG)


def test_a_plan_records_its_family_and_range_and_loads_only_where_the_case_allows_them(model, capture1, tmp_path):
    """A brake plan at a wider range loads under its auto case, not under the same capture with a named start."""
    st = initial_state(model, capture1)
    fam = case_family(model, capture1, st, start="brake", start_term=1.0, range_rad=math.radians(30))
    assert family_choices(fam.spec()) == {"start": "brake", "start_term": 1.0, "range_rad": math.radians(30)}
    problem = PlanProblem(model, capture1, state=st, family=fam)
    x = hold_x(fam)
    p = finish_plan(problem, x, method="gn", seed=0, wall_s=0.0, rollouts=1)
    assert math.isclose(p.range_rad, math.radians(30)) and p.torque_transient_s >= 1.0  # covers the brake
    path = save_plan(p, tmp_path / "p.json")
    q = load_plan(path, case=capture1, model=model)  # the capture's start is auto: its family, its range
    assert q.family == p.family
    named = dataclasses.replace(capture1, trajectory={"start": "natural", "start_term_s": 15.0})
    with pytest.raises(PlanError, match=r"the range must lie in \(0, 15\] deg"):  # a named start: its own range only
        load_plan(path, case=named, model=model)
    with pytest.raises(PlanError, match="another trajectory family"):  # allowed the range, still another start
        load_plan(path, case=dataclasses.replace(named, max_range_rad=math.radians(30)), model=model)
    narrow = dataclasses.replace(capture1, max_range_rad=math.radians(20))
    with pytest.raises(PlanError, match="the range must lie in"):
        load_plan(path, case=narrow, model=model)
    assert plan_family(model, capture1, st, p.family).spec() == p.family
    np.testing.assert_allclose(natural_acceleration(model, st, capture1.selected), fam.start_b * fam.amplitude, rtol=1e-12)


def test_the_history_is_finite_when_the_first_starts_are_singular():
    """Issue 25's bug: J = inf at the first iteration made the plan file's history refuse a successful plan."""
    h = best_so_far([np.inf, np.inf, 0.3, np.inf, 1e-9])
    np.testing.assert_array_equal(h, [2.0, 2.0, 0.3, 0.3, 1e-9])
    assert np.all(np.isfinite(h))


def test_a_suite_capture_the_paper_family_could_not_plan(model):
    """Case 2's capture 2 (seed 0): no start of the natural family stays regular; the brake family plans it (9 s)."""
    case = capture_case(draw_one(0, "case2", 2))
    st = initial_state(model, case)
    natural = PlanProblem(model, case, state=st, family=case_family(model, case, st, start="natural"))
    _, J = CP.start_pool(natural, seed=0, size=12, kind="local")
    assert not np.any(J < 2.0), "the paper-style family has a regular start here after all"
    out = CP.plan_capture(model, case)
    assert out.success, out.message
    p = out.plan
    assert p.cost < 1e-8 and p.feasible and family_choices(p.family)["start"] == "brake"


def test_the_suite_job_writes_its_records_and_refuses_a_foreign_folder(tmp_path, capsys):
    """Two Case 2 captures of seed 0 that cannot be held: the whole job in seconds, one record each."""
    import json

    from mjdetumble.studies.jobs import plan_suite

    out = tmp_path / "suite"
    assert plan_suite.run(seed=0, n=2, cases=("case2",), workers=1, out=out, quiet=True) == 0
    d = json.loads((out / "suite.json").read_text())
    assert d["format"] == "mjdetumble-capture-suite/1" and d["n"] == 2 and len(d["records"]) == 2
    for r in d["records"]:
        assert r["case"] == "case2" and not r["holdable"] and r["category"] == SINGULAR and r["plan"] is None
        assert r["wall_s"] < 30 and (out / "captures" / f"{r['name']}.toml").is_file()
    s = d["summary"]
    assert s["captures"] == 2 and s["holdable"] == 0 and s["categories"][SINGULAR] == 2 and s["planned_share_of_holdable"] is None
    assert plan_suite.run(seed=0, n=2, cases=("case2",), workers=1, out=out, quiet=True) == 0  # its own folder: replaced
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert plan_suite.run(seed=0, n=2, workers=1, out=foreign, quiet=True) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds files this run does not write (notes.txt)" in err
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    assert plan_suite.run(seed=0, n=2, cases=("case9",), out=tmp_path / "x", quiet=True) == 2


def test_plan_py_runs_the_auto_start_and_the_hold_test_for_a_capture_file(tmp_path, capsys):
    from mjdetumble.model.captures import write_toml
    from mjdetumble.studies.jobs import plan as job

    f = write_toml(draw_one(0, "case2", 0), tmp_path / "c.toml")
    assert job.run(case_file=f, hold_test=True) == 3
    assert "singular at capture" in capsys.readouterr().out
    out = tmp_path / "p.json"
    assert job.run(case_file=f, out=out, no_figures=True) == 3  # auto: refused in its category, nothing written
    err = capsys.readouterr().err
    assert err.startswith("no plan: singular at capture") and err.count("\n") == 1 and not out.exists()
    assert job.run(case=1, hold_test=True) == 0
    assert "holdable: a 1 s brake" in capsys.readouterr().out


def test_the_start_phase_follows_the_plan(model):
    """A plan's recorded torque transient lengthens the tracker's 500 Hz phase; plans without one keep 2 s."""
    from mjdetumble.planning.plan_file import shipped_plan_path
    from mjdetumble.studies.tracking.options import START_MARGIN_S, TrackOptions
    from mjdetumble.studies.tracking.runner import prepare as setup

    case = load_case(2)
    p = load_plan(shipped_plan_path("case2"), case=case, model=model)
    assert p.torque_transient_s is None  # shipped before the field: the fixed phase, as before
    assert setup(case, p, model=model).options.start_control_s == TrackOptions().start_control_s
    late = dataclasses.replace(p, torque_transient_s=3.2)
    assert setup(case, late, model=model).options.start_control_s == pytest.approx(3.2 + START_MARGIN_S)
    off = TrackOptions(start_follows_plan=False)
    assert setup(case, late, model=model, options=off).options.start_control_s == off.start_control_s


def test_a_plan_through_ill_conditioned_configurations_is_refused(model):
    """Capture 6 of Case 1 (seed 0) plans at 15 deg staying above 0.1; asked for more, the search refuses the plan."""
    case = capture_case(draw_one(0, "case1", 6))
    case = dataclasses.replace(case, max_range_rad=case.range_rad)
    quick = dict(max_iter=20, restarts=1, wide_restarts=0, final_wide_restarts=0, final_global_restarts=0, more_brakes=0,
                 persist_s=0.0, recondition=0.0)
    out = CP.plan_capture(model, case, options=CP.CaptureOptions(**quick))
    assert out.success and CP.plan_conditioning(PlanProblem.for_plan(model, case, out.plan), out.plan.x) > 0.1
    strict = CP.plan_capture(model, case, options=CP.CaptureOptions(min_sigma_ratio=0.5, **quick))
    assert not strict.success and strict.category == CP.UNREACHABLE and "ill-conditioned" in strict.message
    assert strict.attempts[0].status.startswith("ill-conditioned")


def test_the_last_resort_retries_the_closest_points_with_other_seeds_within_its_time(model, capture1):
    """Every block failed (the range capped at 15 deg): the closest points get new wide starts, for persist_s."""
    quick = dict(max_iter=8, restarts=1, wide_restarts=0, final_wide_restarts=1, final_global_restarts=0, more_brakes=0)
    narrow = dataclasses.replace(capture1, max_range_rad=capture1.range_rad)
    blocks = CP.plan_capture(model, narrow, options=CP.CaptureOptions(persist_s=0.0, **quick))
    more = CP.plan_capture(model, narrow, options=CP.CaptureOptions(persist_s=1.0, persist_points=1, **quick))
    assert blocks.category == more.category == CP.UNREACHABLE
    extra = more.attempts[len(blocks.attempts):]
    assert [dataclasses.replace(a, wall_s=0) for a in more.attempts[: len(blocks.attempts)]] == [
        dataclasses.replace(a, wall_s=0) for a in blocks.attempts]  # the blocks unchanged
    best = min(blocks.attempts, key=lambda a: a.cost)
    assert extra and all((a.range_deg, a.start, a.start_term_s) == (best.range_deg, best.start, best.start_term_s)
                         for a in extra)
    assert sum(a.wall_s for a in extra) < 1.0 + max(a.wall_s for a in extra) + 0.5  # stops at its time (one attempt over)


def test_the_last_resort_draws_new_seeds_and_keeps_the_blocks_category(model, capture1, monkeypatch):
    """Round k plans with seed + k * PERSIST_SEED_STEP; a last resort cut by the budget leaves the blocks' category."""
    seeds = []
    real = CP._attempt

    def attempt(problem, *, seed, **kw):
        seeds.append(seed)
        return real(problem, seed=seed, **kw)

    monkeypatch.setattr(CP, "_attempt", attempt)
    quick = dict(max_iter=8, restarts=1, wide_restarts=0, final_wide_restarts=1, final_global_restarts=0, more_brakes=0)
    narrow = dataclasses.replace(capture1, max_range_rad=capture1.range_rad)
    out = CP.plan_capture(model, narrow, seed=5, options=CP.CaptureOptions(persist_s=60.0, persist_points=2, budget_s=4.0,
                                                                          **quick))
    assert out.category == CP.UNREACHABLE  # not "time budget": the blocks had ended, the last resort is extra
    extra = [s for s in seeds if s != 5]
    assert extra[:2] == [5 + CP.PERSIST_SEED_STEP] * min(2, len(extra))  # round 1: its points, one seed
    assert sorted(set(extra)) == [5 + CP.PERSIST_SEED_STEP * k for k in range(1, len(set(extra)) + 1)]
    with pytest.raises(ValueError, match="persist_points"):
        CP.CaptureOptions(persist_points=0).validate()
    with pytest.raises(ValueError, match="recondition"):
        CP.CaptureOptions(recondition=0.5).validate()


def test_a_last_resort_plan_that_ends_after_its_time_is_kept(model, capture1, monkeypatch):
    """Every block made to miss; the last resort's attempt finds the plan but ends past persist_s: it is the result."""
    real = CP._attempt

    def attempt(problem, *, seed, deadline, **kw):
        if seed < CP.PERSIST_SEED_STEP:
            return dataclasses.replace(real(problem, seed=seed, deadline=deadline, **kw), cost=0.3)  # close, and a miss
        p = real(problem, seed=seed, deadline=math.inf, **kw)
        time.sleep(max(0.0, deadline - time.perf_counter()) + 0.1)  # ends past the last resort's time
        return p

    monkeypatch.setattr(CP, "_attempt", attempt)
    opts = CP.CaptureOptions(max_iter=40, wide_restarts=0, final_wide_restarts=3, final_global_restarts=0, more_brakes=0,
                             persist_s=0.2, persist_points=3)
    out = CP.plan_capture(model, capture1, options=opts)
    assert out.success, out.message


def test_an_ill_conditioned_plan_is_reconditioned(model):
    """Capture 20 of Case 2 (seed 0): the search reaches the goal only through sigma ratio < 0.01 (2e-3 at best);
    the conditioning hinge (PlanProblem.conditioning_target) steers one of those plans above it."""
    case = capture_case(draw_one(0, "case2", 20))
    out = CP.plan_capture(model, case, options=CP.CaptureOptions(persist_s=0.0))
    assert out.success, out.message
    statuses = [a.status for a in out.attempts]
    assert any(s.startswith("ill-conditioned") for s in statuses) and statuses[-1].startswith("reconditioned")
    pr = PlanProblem.for_plan(model, case, out.plan)
    assert CP.plan_conditioning(pr, out.plan.x) >= CP.CaptureOptions().min_sigma_ratio
    assert out.plan.cost < 1e-8 and out.plan.peak_torque_nm <= 250


@pytest.mark.slow  # a whole failing search: 10-15 s (the default suite stays under 10 min on 2 cores)
def test_without_reconditioning_the_capture_is_refused_as_ill_conditioned(model):
    """The same capture with recondition = 0: refused, as the suite's seed 0 recorded before the step existed."""
    case = capture_case(draw_one(0, "case2", 20))
    off = CP.plan_capture(model, case, options=CP.CaptureOptions(persist_s=0.0, recondition=0.0))
    assert not off.success and off.category == CP.UNREACHABLE and "ill-conditioned" in off.message


@pytest.mark.slow  # a whole two-block search: 28 s (the default suite stays under 10 min on 2 cores)
def test_the_gentle_starts_of_every_range_run_before_any_wide_start(model, capture1):
    """The two passes of a block: each point's gentle starts first, then the wide starts; rollouts counted once each."""
    few = dict(max_iter=2, restarts=1, wide_restarts=1, final_wide_restarts=1, final_global_restarts=0, more_brakes=0,
               widen_above=10.0, skip_below=0.0, persist_s=0.0)  # (every gentle start "comes close": each gets its wide stage)
    narrow = dataclasses.replace(capture1, max_range_rad=math.radians(30))  # the ladder 15, 30 deg
    out = CP.plan_capture(model, narrow, options=CP.CaptureOptions(**few))
    points = [(a.range_deg, a.start) for a in out.attempts]
    first = points[: len(set(points))]
    assert len(set(first)) == len(first) and len(set(points)) >= 2  # every point once, before any repeats
    assert points[len(first):] == [p for p in first if p in points[len(first):]]  # then the wide pass, in the same order
    assert out.to_json()["rollouts"] == sum(a.rollouts for a in out.attempts) > 0
