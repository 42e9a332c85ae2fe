"""Monte Carlo robustness to inertia errors: seeds, trials, the bound, runners (serial, processes, Dask), script (issue 6)."""

import dataclasses
import itertools
import json
import re
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mjdetumble.model.cases import with_overrides
from mjdetumble.planning.plan_file import shipped_plan_path
from mjdetumble.planning.problem import PlanProblem, finish_plan, load_plan
from mjdetumble.studies import robustness as R
from mjdetumble.studies import tracking
from mjdetumble.studies.jobs import robustness as robustness_job
from mjdetumble.studies.robustness import trial as trial_module

_ERRORS = (0.01, 0.03)
_SEED = 7


@pytest.fixture(scope="module")
def plan1(model, case1):
    return load_plan(shipped_plan_path(case1.name), case=case1, model=model)


@pytest.fixture(scope="module")
def short(case1):
    """Case 1's trajectory family squeezed into 2 s (a 0.5 s start term), so a trial is about a second.

    Squeezed 30x in time, the shipped x needs about 470 N m: the variant's joints get a 1 kN m limit.
    """
    squeezed = dataclasses.replace(case1, trajectory={"start": "natural", "start_term_s": 0.5},
                                   limits={"joint_torque_nm": 1000.0})
    return with_overrides(squeezed, duration=2.0)


@pytest.fixture(scope="module")
def plan_short(model, short, plan1):
    """The shipped x in the squeezed family: a plan record of the short case (a plan is only valid in its family)."""
    return finish_plan(PlanProblem(model, short), plan1.x, method="gn", seed=0, wall_s=0, rollouts=0)


@pytest.fixture(scope="module")
def options():
    return tracking.TrackOptions(coast=1.0)


@pytest.fixture(scope="module")
def serial(model, short, plan_short, options):
    """2 trials at 1% and 3% in this process, with the first-order bound."""
    return R.sweep(short, plan_short, model=model, errors=_ERRORS, trials=2, seed=_SEED, options=options, bound=True)


# --- seeds and draws ---------------------------------------------------------------------------------
def test_trial_seed_depends_on_seed_level_and_trial_only():
    s = R.trial_seed(0, 0.03, 5)
    assert s == R.trial_seed(0, 0.03, 5) == R.trial_seed(0, 0.0300000001, 5)
    others = {R.trial_seed(1, 0.03, 5), R.trial_seed(0, 0.01, 5), R.trial_seed(0, 0.03, 4), R.trial_seed(0, 0.03, 6)}
    assert s not in others and len(others) == 4
    assert 0 <= s < 2**64


def test_records_carry_the_plant_of_their_seed(model, serial):
    for rec in serial.records:
        assert rec["plant_seed"] == R.trial_seed(_SEED, rec["error"], rec["trial"])
        pm = tracking.plant_model_for(model, inertia_error=rec["error"], seed=rec["plant_seed"])
        assert rec["mass_error"] == R.drawn_errors(model, pm)["mass_error"]
        assert rec["plant_model_digest"] == pm.digest()
        assert 0 < rec["max_abs_error"] <= rec["error"]
    assert [(r["error"], r["trial"]) for r in serial.records] == [(e, k) for e in _ERRORS for k in range(2)]
    assert len({r["plant_seed"] for r in serial.records}) == 4


@pytest.mark.parametrize("bad", [[1.0], [-0.01], [float("nan")], [0.01, 0.01], []])
def test_bad_levels_are_refused(bad):
    with pytest.raises(R.RobustnessError):
        R.check_levels(bad)


# --- the rigid coast and the bound ---------------------------------------------------------------------
def test_coast_envelope_is_the_largest_transverse_fraction_of_the_free_rigid_body():
    inertia = np.diag([2851.0, 2544.0, 1027.0])  # Case 1's locked moments at tf, kg m^2
    rot = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]
    w0 = np.array([0.08, 0.002, -0.003])  # rad/s, principal axes

    def euler(_, w):  # torque-free Euler equations in principal axes
        i = np.diag(inertia)
        return [(i[1] - i[2]) / i[0] * w[1] * w[2], (i[2] - i[0]) / i[1] * w[2] * w[0], (i[0] - i[1]) / i[2] * w[0] * w[1]]

    sol = solve_ivp(euler, (0, 600), w0, rtol=1e-11, atol=1e-14, max_step=0.5)
    frac = np.hypot(sol.y[1], sol.y[2]) / np.linalg.norm(sol.y, axis=0)
    env = R.coast_envelope(rot @ inertia @ rot.T, rot @ w0)  # any frame
    assert env == pytest.approx(frac.max(), rel=1e-5)
    assert env > np.hypot(w0[1], w0[2]) / np.linalg.norm(w0)


def test_linear_worst_case_bounds_the_box_exactly():
    rng = np.random.default_rng(3)
    v, W, eps = rng.normal(size=2) * 0.1, rng.normal(size=(2, 8)), 0.03
    vertices = np.array(list(itertools.product((-eps, eps), repeat=8)))
    exact = np.linalg.norm(v + vertices @ W.T, axis=1).max()
    b = R.linear_worst_case(v, W, eps)
    assert exact <= b <= exact * (1 + 1e-6)


def test_sensitivity_linearizes_the_first_order_rollout(model, short, plan_short, serial):
    sens = serial.sensitivity
    assert sens.S.shape == (3, R.N_PARAMS)
    problem = PlanProblem(model, short)
    rng = np.random.default_rng(1)
    d = rng.uniform(-1e-3, 1e-3, R.N_PARAMS)  # small relative errors
    pm = model.replace(mass=model.mass * (1 + d[:16]), inertia=model.inertia * (1 + d[16:].reshape(16, 3)))
    r, _ = R.predicted_residual(problem, plan_short.x, pm, dt=sens.dt)
    np.testing.assert_allclose(r, sens.r0 + sens.S @ d, atol=2e-3 * np.linalg.norm(sens.S @ d))


def test_trials_match_the_first_order_prediction_and_the_bound(serial):
    for rec in serial.records:
        assert rec["status"] == "ok", rec["message"]
        tf_ = rec["transverse_fraction_tf"]
        # the 2 s squeeze drives the joints 30x faster than the plan (joint errors ~2e-3 rad); the full Case 1
        # agrees to about 1e-4 (docs/robustness.md)
        assert rec["predicted_transverse_fraction_tf"] == pytest.approx(tf_, rel=0.1)
        assert rec["transverse_fraction"] <= rec["transverse_envelope"] * (1 + 1e-3)
    for e in _ERRORS:
        s = serial.summary[f"{e:g}"]
        assert s["ok"] == 2 and s["failed"] == 0
        assert s["transverse_fraction"]["max"] >= s["transverse_fraction"]["median"]
        assert all(s["within_bound"].values()), s


# --- failures and runners ---------------------------------------------------------------------------
def test_a_failed_trial_is_recorded_and_the_sweep_goes_on(model, short, plan_short, options, monkeypatch):
    bad = R.trial_seed(_SEED, 0.03, 1)
    real = trial_module._track

    def track(setup):
        if setup.seed == bad:
            raise tracking.TrackingError("simulated divergence")
        return real(setup)

    monkeypatch.setattr(trial_module, "_track", track)
    sw = R.sweep(short, plan_short, model=model, errors=[0.03], trials=3, seed=_SEED, options=options, bound=False)
    status = [r["status"] for r in sw.records]
    assert status == ["ok", "failed", "ok"]
    assert sw.records[1]["message"] == "TrackingError: simulated divergence"
    assert sw.records[1]["transverse_fraction"] is None and sw.records[1]["mass_error"] is not None
    s = sw.summary["0.03"]
    assert (s["ok"], s["failed"], s["transverse_fraction"]["n"]) == (2, 1, 2)
    assert s["failures"] == [[1, "TrackingError: simulated divergence"]]
    assert set(sw.histories) == {"e0.03_k000", "e0.03_k002"}
    json.dumps(sw.to_json())  # JSON-ready


def test_process_pool_gives_the_serial_results(model, short, plan_short, options, serial):
    with R.Runner(workers=2) as pool:
        assert pool.backend == "processes"
        sw_pool = R.sweep(short, plan_short, model=model, errors=_ERRORS, trials=2, seed=_SEED, options=options, runner=pool,
                          bound=False)
    assert R.comparable(sw_pool.records) == R.comparable(serial.records)
    for k, h in serial.histories.items():
        np.testing.assert_array_equal(sw_pool.histories[k]["omega_s"], h["omega_s"])


def test_dask_local_cluster_gives_the_process_pool_results(model, short, plan_short, options, serial):
    """Issue 6: the same sweep on a Dask LocalCluster equals the process-pool run (which equals ``serial``, above)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with R.Runner(scheduler=cluster.scheduler_address) as dask_runner:
            assert dask_runner.description.endswith("(2 workers)")
            sw_dask = R.sweep(short, plan_short, model=model, errors=_ERRORS, trials=2, seed=_SEED, options=options,
                              runner=dask_runner, bound=True)
    assert R.comparable(sw_dask.records) == R.comparable(serial.records)
    for k, h in serial.histories.items():
        np.testing.assert_array_equal(sw_dask.histories[k]["omega_s"], h["omega_s"])
    np.testing.assert_array_equal(sw_dask.sensitivity.S, serial.sensitivity.S)
    assert sw_dask.summary == serial.summary


def _dies_once(flag: str, spec):
    """A trial whose worker dies (os._exit, as a killed process) the first time it runs trial 1 of 0.03."""
    import os

    from mjdetumble.studies.robustness.trial import run_spec

    if spec.trial == 1 and spec.error == 0.03 and not os.path.exists(flag):
        open(flag, "w").close()
        os._exit(1)
    return run_spec(spec)


@pytest.mark.slow
def test_a_killed_dask_worker_is_survived_with_the_same_records(model, short, plan_short, options, serial, tmp_path):
    """Issue 27: a Dask worker dies mid-sweep; the scheduler reruns its trial elsewhere and the records are the serial's."""
    import functools

    distributed = pytest.importorskip("distributed")
    cloudpickle = pytest.importorskip("cloudpickle")
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import the tests
    from mjdetumble.studies.robustness.sweep import run_trials
    from mjdetumble.studies.robustness.trial import TrialSpec

    specs = [TrialSpec(short, plan_short, model, options, e, k, _SEED, True) for e in _ERRORS for k in range(2)]
    flag = tmp_path / "died"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with R.Runner(scheduler=cluster.scheduler_address) as dask_runner:
            records = run_trials(dask_runner, specs, None, run=functools.partial(_dies_once, str(flag)))
    assert flag.exists()  # a worker did die
    histories = [r.pop("history") for r in records]
    assert R.comparable(records) == R.comparable(serial.records)
    for rec, h in zip(records, histories, strict=True):
        np.testing.assert_array_equal(h["omega_s"], serial.histories[R.history_key(rec["error"], rec["trial"])]["omega_s"])


def test_scheduler_without_dask_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(R.RobustnessError, match=r"pip install -e '\.\[cluster\]'"):
        R.Runner(scheduler="tcp://127.0.0.1:1")


def test_unreachable_scheduler_is_a_clear_error():
    pytest.importorskip("distributed")
    with pytest.raises(R.RobustnessError, match="cannot use the Dask scheduler"):
        with R.Runner(scheduler="tcp://127.0.0.1:1", connect_timeout=1.0):
            pass


# --- the job (scripts/robustness.py's one call) ----------------------------------------------------------
@pytest.mark.parametrize(
    "options",
    [{"error": [1.5]}, {"error": [0.01, 0.01]}, {"trials": 0}, {"seed": -1}, {"workers": 0},
     {"case": "nope"}, {"coast": -1.0}],
)
def test_script_refuses_bad_input_and_writes_nothing(tmp_path, capsys, options):
    out = tmp_path / "out"
    assert robustness_job.run(**options, out=str(out)) == 2
    assert "error:" in capsys.readouterr().err
    assert not out.exists()


def test_script_runs_both_levels_and_writes_its_files(tmp_path, capsys):
    out = tmp_path / "rb"
    assert robustness_job.run(case="1", error=[0.01, 0.03], trials=1, until=1.0, workers=1, no_bound=True, quiet=True,
                              out=out) == 0
    text = capsys.readouterr().out
    assert "1%" in text and "3%" in text
    res = json.loads((out / "robustness.json").read_text())
    assert res["format"] == R.FORMAT and res["errors"] == [0.01, 0.03] and res["bound"] is None
    assert [r["status"] for r in res["records"]] == ["ok", "ok"]
    assert set(res["summary"]) == {"0.01", "0.03"}
    assert {"median", "p95", "max"} <= set(res["summary"]["0.03"]["transverse_fraction"])
    for name in ("histories.npz", "omega_s_1pct.png", "omega_s_3pct.png", "transverse_fraction.png"):
        assert (out / name).stat().st_size > 0
    with np.load(out / "histories.npz") as h:
        assert h["omega_s_e0.03_k000"].shape == (len(h["t_e0.03_k000"]), 3)
    (out / "transverse_fraction.png").unlink()
    assert robustness_job.run(replot=True, out=str(out)) == 0  # redraws from the files, runs nothing
    assert (out / "transverse_fraction.png").exists()
    capsys.readouterr()
    good = json.loads((out / "robustness.json").read_text())
    for edit, pattern in [  # issue 16: a result read back is checked before its numbers are drawn
        (lambda d: d.__setitem__("format", "other/1"), "'format' must be"),
        (lambda d: d.__setitem__("errors", [1.5]), "'errors' must be a non-empty list of levels"),
        (lambda d: d.__setitem__("t_end_s", "long"), "'t_end_s' must be a positive finite number"),
        (lambda d: d["summary"].pop("0.03"), "'summary' must hold a table for every level"),
        (lambda d: d["records"][1].__setitem__("transverse_fraction", -1.0), r"'records\[1\].transverse_fraction'"),
        (lambda d: d["records"][0].__setitem__("error", 0.5), r"'records\[0\]' must be a table whose 'error'"),
    ]:
        bad = json.loads(json.dumps(good))
        edit(bad)
        (out / "robustness.json").write_text(json.dumps(bad))
        assert robustness_job.run(replot=True, out=str(out)) == 2
        err = capsys.readouterr().err
        assert "cannot replot" in err and re.search(pattern, err), err


def test_trial_curves_are_drawn_with_the_plans_axis_signs():
    """p2's sign is an eigenvector's: a trial running against the plan is turned by pi about p1, others kept."""
    from mjdetumble.studies.figures import align_to_plan

    t = np.linspace(0.0, 10.0, 41)
    planned = (t, np.stack([np.ones_like(t), np.sin(t), np.cos(t)], -1))
    same = planned[1] + 0.01
    flipped = planned[1] * np.array([1.0, -1.0, -1.0])
    np.testing.assert_array_equal(align_to_plan(t, same, planned, 6.0), same)
    np.testing.assert_allclose(align_to_plan(t, flipped, planned, 6.0), planned[1])
