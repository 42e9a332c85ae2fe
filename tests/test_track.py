"""Tracking in MuJoCo: control law on the plant, locking, metrics, video, inertia perturbation, script (issue 5)."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.spin import omega_principal
from mjdetumble.model.rotations import quat_to_matrix
from mjdetumble.planning.family import case_family
from mjdetumble.planning.plan_file import PlanError, shipped_plan_path
from mjdetumble.planning.problem import PlanProblem, finish_plan, load_plan
from mjdetumble.sim.plant import Plant
from mjdetumble.studies import tracking
from mjdetumble.studies.jobs import track as track_job

ROOT = Path(__file__).resolve().parents[1]

METRIC_KEYS = {
    "tracking_error_deg_s", "final_omega_s_deg_s", "transverse_fraction", "max_joint_torque_nm", "weld_residual_m",
    "weld_residual_rad", "momentum_drift", "wall_s",
}
_PAPER_ERROR_DEG_S = 5e-6


@pytest.fixture(scope="module")
def plan1(model, case1):
    return load_plan(shipped_plan_path(case1.name), case=case1, model=model)


@pytest.fixture(scope="module")
def first_seconds(model, case1, plan1):
    """The first 3 s of Case 1 with the default tracker (100 Hz computed torque, predictive hold)."""
    return tracking.run_case(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=3.0))


@pytest.fixture(scope="module")
def locked(model, case1, plan1):
    """A 5 s version of Case 1's trajectory family (the shipped x, squeezed), then 4 s locked."""
    short = dataclasses.replace(case1, duration=5.0, trajectory={"start": "natural", "start_term_s": 1.0})
    squeezed = finish_plan(PlanProblem(model, short), plan1.x, method="gn", seed=0, wall_s=0, rollouts=0)
    return tracking.run_case(short, squeezed, model=model, options=tracking.TrackOptions(coast=4.0))


# --- plant accessors the tracker relies on -------------------------------------------------
def test_plant_quasi_velocities_and_locked_inertia_match_the_analytic_model(model, state1):
    p = Plant()
    p.set_state(state1)
    np.testing.assert_allclose(p.nu(), state1.nu, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(p.base_rotation(), quat_to_matrix(state1.base_quat), atol=1e-15)
    I_b, _ = K.locked_inertia(model, K.forward(model, state1.theta))
    R0 = quat_to_matrix(state1.base_quat)
    np.testing.assert_allclose(p.locked_inertia(), R0 @ I_b @ R0.T, rtol=1e-10, atol=1e-9)
    ws = tracking.principal_rate(p)
    np.testing.assert_allclose(ws, omega_principal(R0 @ I_b @ R0.T, R0 @ state1.base_omega, R0[:, 0]), rtol=1e-9, atol=1e-12)


def test_position_servos_apply_pd_torque(state1):
    p = Plant()
    p.set_state(state1)
    p.set_position_servos([0, 3], [100.0, 200.0], [10.0, 20.0])
    target = state1.theta[[0, 3]] + np.array([0.01, -0.02])
    p.set_servo_targets([0, 3], target)
    p.forward()
    tau = p.joint_actuator_torques()
    expect = np.array([100.0, 200.0]) * (target - state1.theta[[0, 3]]) - np.array([10.0, 20.0]) * state1.theta_dot[[0, 3]]
    np.testing.assert_allclose(tau[[0, 3]], expect, rtol=1e-12)
    assert np.all(tau[[1, 2, 4, 5]] == 0.0)


# --- the control law on the plant ------------------------------------------------------------
def test_first_seconds_of_case1_track_the_plan(first_seconds):
    m = first_seconds.metrics
    assert m["sim_time_s"] == pytest.approx(3.0)
    assert m["tracking_error_deg_s"] <= 10 * _PAPER_ERROR_DEG_S  # issue 5 target: within 10x the paper's 5e-6 deg/s
    assert m["joint_tracking_error_rad"] <= 1e-5
    assert m["weld_residual_m"] <= 1e-6 and m["weld_residual_rad"] <= 1e-5
    assert m["momentum_drift"] <= 1e-9


def test_only_the_selected_joints_are_driven(first_seconds, case1):
    tau = first_seconds.result.torque
    assert np.all(tau[:, case1.remaining] == 0.0)
    assert np.abs(tau[:, case1.selected]).max() > 0.1


def test_zoh_is_worse_than_the_predictive_hold(model, case1, plan1, first_seconds):
    zoh = tracking.run_case(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=3.0, hold="zoh"))
    assert zoh.metrics["tracking_error_deg_s"] > 3 * first_seconds.metrics["tracking_error_deg_s"]


def test_metrics_have_the_documented_keys(first_seconds):
    m = first_seconds.metrics
    assert METRIC_KEYS <= set(m)
    assert len(m["final_omega_s_deg_s"]) == 3
    for k in METRIC_KEYS - {"final_omega_s_deg_s"}:
        assert np.isfinite(m[k]), k
    json.dumps(m)  # JSON-ready


def test_planned_axes_reproduce_the_plans_principal_rates(first_seconds):
    ref = first_seconds.reference
    np.testing.assert_allclose(ref.omega_s, ref.motion.omega_s, atol=1e-12)
    np.testing.assert_allclose(ref.axes.T @ ref.axes, np.eye(3), atol=1e-12)


# --- locking ---------------------------------------------------------------------------------------
def test_joints_lock_at_tf_and_the_system_coasts_rigidly(locked, case1):
    res = locked.result
    late = res.t >= res.tf + 2.0
    assert res.t[-1] == pytest.approx(9.0)
    assert np.abs(res.theta_dot[late]).max() <= 1e-5  # all 14 joints still
    assert np.ptp(res.theta[late], axis=0).max() <= 1e-6
    np.testing.assert_allclose(res.theta[late][:, case1.selected], res.theta_ref[late], atol=1e-6)
    after = res.theta_ref[res.t >= res.tf]
    np.testing.assert_array_equal(after, np.broadcast_to(locked.reference.theta_f, after.shape))
    assert np.abs(res.torque[late]).max() > 0.1  # the lock holds against the spin's loads
    assert locked.metrics["max_joint_rate_locked_rad_s"] <= 1e-5
    assert locked.metrics["momentum_drift"] <= 1e-9


def test_the_coast_at_its_own_timestep_matches_the_plant_timestep(model, case1, plan1, locked):
    """Issue 29: the locked coast at coast_dt (4 plant steps) against the plant's own 0.5 ms; the maneuver is the same run."""
    short = locked.case
    fine = tracking.run_case(short, locked.plan, model=model,
                             options=tracking.TrackOptions(coast=4.0, coast_dt=tracking.PAPER_COAST_DT))
    coarse, m = locked.result, locked.metrics
    assert m["coast_timestep_s"] == pytest.approx(0.002) and fine.metrics["coast_timestep_s"] == pytest.approx(0.0005)
    assert m["plant_timestep_s"] == pytest.approx(0.0005)
    at_tf = coarse.t <= short.duration
    np.testing.assert_array_equal(coarse.omega_world[at_tf], fine.result.omega_world[at_tf])  # bit for bit up to tf
    # the coast's lock transient at the softer weld (MuJoCo keeps the weld time constant >= 2 timesteps): measured
    # 2.1e-5 of the rate here (this squeezed plan ends with joint rates to brake); the issue's bar is 10 % of f
    np.testing.assert_allclose(coarse.omega_world, fine.result.omega_world, rtol=0, atol=1e-4 * np.abs(coarse.omega_world).max())
    assert m["transverse_fraction"] == pytest.approx(fine.metrics["transverse_fraction"], rel=0.1)
    assert m["weld_residual_m"] <= 1e-9 and m["momentum_drift"] <= 1e-9
    # coast_dt is the longest step: the run takes the longest multiple of 0.5 ms up to it that divides every coast event
    sched = tracking.loop.schedule
    ref = locked.reference
    assert sched(ref, tracking.TrackOptions(coast=4.0, coast_dt=0.003), timestep=0.0005).k_coast == 5  # 2.5 ms divides 50 ms
    assert sched(ref, tracking.TrackOptions(coast=4.0, coast_dt=0.00075), timestep=0.0005).k_coast == 1
    assert sched(ref, tracking.TrackOptions(coast=4.0, coast_dt=1.0), timestep=0.0005).k_coast == 100  # the lock period
    assert sched(ref, tracking.TrackOptions(coast=4.001), timestep=0.0005).k_coast == 2  # the end at 4.001 s: 1 ms
    assert sched(ref, tracking.TrackOptions(coast=0.0), timestep=0.0005).k_coast == 1
    assert sched(ref, tracking.TrackOptions(coast=4.0, mode="pd"), timestep=0.0005).k_coast == 1  # the servos: 0.5 ms
    early = tracking.run_case(short, locked.plan, model=model, options=tracking.TrackOptions(stop_time=1.0))
    assert early.metrics["coast_timestep_s"] is None  # no coast ran


def test_pd_mode_coasts_at_the_plant_step(model, locked):
    """The PD servos' damping is integrated inside each step: at 2 ms the locked coast went unstable (drift 1.3)."""
    pd = tracking.run_case(locked.case, locked.plan, model=model, options=tracking.TrackOptions(coast=2.0, mode="pd"))
    m = pd.metrics
    assert m["coast_timestep_s"] == pytest.approx(0.0005)
    assert m["momentum_drift"] <= 1e-6 and m["weld_residual_m"] <= 1e-8


def test_pd_baseline_runs_on_servos(model, case1, plan1, first_seconds):
    pd = tracking.run_case(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=1.0, mode="pd"))
    m = pd.metrics
    assert m["mode"] == "pd" and m["hold"] == "servo"
    assert 0 < m["joint_tracking_error_rad"] <= 1e-2
    assert np.all(pd.result.torque[:, case1.remaining] == 0.0)


# --- inertia perturbation (paper section 4.3) -------------------------------------------------
def test_perturbed_plant_model_is_valid_and_seeded(model):
    a = tracking.plant_model_for(model, inertia_error=0.03, seed=4)
    assert a.digest() == tracking.plant_model_for(model, inertia_error=0.03, seed=4).digest()
    assert a.digest() != tracking.plant_model_for(model, inertia_error=0.03, seed=5).digest() != model.digest()
    assert tracking.plant_model_for(model, inertia_error=0.0, seed=4) is model
    assert np.all(np.abs(a.mass / model.mass - 1) <= 0.03) and np.all(np.abs(a.inertia / model.inertia - 1) <= 0.03)
    J = a.inertia
    assert np.all(J <= J.sum(-1, keepdims=True) - J + 1e-15)  # triangle inequality of every body
    np.testing.assert_array_equal(a.axes, model.axes)
    with pytest.raises(ValueError):
        tracking.plant_model_for(model, inertia_error=1.0)


def test_perturbation_changes_the_plant_only(model, case1, plan1):
    run = tracking.run_case(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=0.5), inertia_error=0.03, seed=2)
    m = run.metrics
    assert m["model_digest"] == model.digest() != m["plant_model_digest"]
    plant = Plant(model=run.plant_model)
    for i, name in enumerate(plant.body_id):
        assert plant.mj.body_mass[plant.body_id[name]] == pytest.approx(run.plant_model.mass[i], rel=1e-12)
    assert m["tracking_error_deg_s"] > 0 and np.isfinite(m["transverse_fraction"])
    assert m["inertia_error"] == 0.03 and 0.0 < m["plant_inertia_error_max"] <= 0.03  # asked for, and drawn


# --- options and video ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "opts, match",
    [
        (dict(control_dt=0.0003), "control period"),
        (dict(coast=-1.0), "coast"),
        (dict(mode="lqr"), "mode"),
        (dict(hold="foh"), "hold"),
        (dict(sample_dt=0.0), "sample_dt"),
        (dict(stop_time=0.12345), "stop_time"),  # the end must be a whole number of plant steps
        (dict(coast=0.00025), "coast"),
        (dict(start_control_dt=0.0007), "start control period"),
        (dict(start_control_s=-1.0), "start_control_s"),
        (dict(coast_dt=-0.002), "coast_dt"),
        (dict(coast_dt=float("nan")), "coast_dt"),
    ],
)
def test_bad_options_are_rejected(opts, match):
    with pytest.raises(tracking.TrackingError, match=match):
        tracking.TrackOptions(**opts).check(timestep=0.0005, duration=60.0)


def test_video_has_the_expected_frame_count(tmp_path, model, case1, plan1):
    from mjdetumble.sim.render import Mp4Writer, Renderer, video_frame_count

    setup = tracking.prepare(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=0.6))
    frame_dt, n_frames, speed = tracking.video_timing(0.6, timestep=setup.plant.timestep, fps=10.0, clip_seconds=1.0)
    assert (frame_dt, n_frames, speed) == pytest.approx((0.06, 11, 0.6))
    r = Renderer(setup.plant, width=96, height=64)
    r.set_shadows(False)
    path = tmp_path / "clip.mp4"
    try:
        with Mp4Writer(path, (64, 96), fps=10.0) as w:
            rec = tracking.FrameRecorder(w, r, label="case1", speed=speed, keep_at=0.3)
            run = tracking.run(setup, frame_every=frame_dt, on_frame=rec)
    finally:
        r.close()
    assert run.result.frames == n_frames == w.frames
    assert video_frame_count(path) == n_frames
    assert rec.still is not None and rec.still.shape == (64, 96, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.mp4"]  # no temporary file left


def test_frames_rendered_on_their_own_thread_are_the_same_frames(tmp_path, model, case1, plan1):
    """BackgroundFrames (the job's default): the same still, frame for frame, and the same run; errors reach the caller."""
    from mjdetumble.sim.render import Mp4Writer, Renderer, video_frame_count

    def record(threaded: bool):
        setup = tracking.prepare(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=0.3))
        path = tmp_path / f"clip{int(threaded)}.mp4"
        kw = dict(label="case1", speed=1.0, keep_at=0.15)
        with Mp4Writer(path, (64, 96), fps=10.0) as w:
            if threaded:
                with tracking.BackgroundFrames(w, setup.plant, width=96, height=64, camera="overview", shadows=False,
                                               **kw) as rec:
                    run = tracking.run(setup, frame_every=0.03, on_frame=rec)
            else:
                r = Renderer(setup.plant, width=96, height=64)
                r.set_shadows(False)
                try:
                    rec = tracking.FrameRecorder(w, r, **kw)
                    run = tracking.run(setup, frame_every=0.03, on_frame=rec)
                finally:
                    r.close()
        return run, rec.still, video_frame_count(path), w.frames

    a, b = record(True), record(False)
    assert a[2] == b[2] == a[3] == 11 and np.array_equal(a[1], b[1])
    assert a[0].metrics["transverse_fraction"] == b[0].metrics["transverse_fraction"]
    setup = tracking.prepare(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=0.3))
    with pytest.raises(Exception, match="camera"):  # a bad view: raised in the caller's thread, before any frame
        with Mp4Writer(tmp_path / "bad.mp4", (64, 96), fps=10.0) as w:
            with tracking.BackgroundFrames(w, setup.plant, width=96, height=64, camera="nope", shadows=False,
                                           label="x", speed=1.0):
                pass
    assert not (tmp_path / "bad.mp4").exists()


# --- the job (scripts/track.py's library call) and the command line --------------------------------
def test_script_writes_metrics_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    assert track_job.run(case="1", until=0.5, out=str(out), quiet=True) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= set(m)
    for name in ("fig5_omega_s.png", "fig6_torques.png", "fig7_omega_error.png", "joint_error.png", "history.npz"):
        assert (out / name).stat().st_size > 0, name
    assert "tracking error" in capsys.readouterr().out


@pytest.mark.parametrize(
    "options, match",
    [
        (dict(inertia_error=1.5), "--inertia-error"),
        (dict(control_dt=0.0003), "control period"),
        (dict(coast=-2.0), "coast"),
        (dict(case_file="mjdetumble/model/data/cases/case1.toml"), "--plan"),
        (dict(plan="{other_plan}"), "made for case"),
        (dict(plan="{tmp}/missing.json"), "does not exist"),
        (dict(size="big"), "--size"),
    ],
)
def test_script_bad_input_writes_nothing(tmp_path, capsys, options, match):
    out = tmp_path / "run"
    other = json.loads(shipped_plan_path("case1").read_text())
    other["case_digest"] = "0123456789abcdef"  # a plan made for some other case
    (tmp_path / "other.json").write_text(json.dumps(other))
    options = {
        k: (str(ROOT / v) if v.startswith("mjdetumble/") else v.format(other_plan=tmp_path / "other.json", tmp=tmp_path))
        if isinstance(v, str) else v
        for k, v in options.items()
    }
    assert track_job.run(**options, out=out, until=0.1) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_script_help_explains_every_option():
    run = subprocess.run([sys.executable, str(ROOT / "scripts/track.py"), "--help"], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    text = run.stdout
    options = ("--case", "--case-file", "--plan", "--render", "--video", "--coast", "--inertia-error", "--seed", "--json")
    for opt in (*options, "--out"):
        assert opt in text


@pytest.mark.slow
def test_full_case1_run_meets_the_issue_targets(model, case1, plan1):
    """Issue 5 item 4: 60 s maneuver + 60 s coast on the nominal plant."""
    m = tracking.run_case(case1, plan1, model=model).metrics
    assert m["tracking_error_deg_s"] <= 10 * _PAPER_ERROR_DEG_S
    assert m["transverse_fraction"] <= 1e-3
    assert m["momentum_drift"] <= 1e-8
    assert m["weld_residual_m"] <= 1e-6 and m["weld_residual_rad"] <= 1e-5


# --- issue 20: the joint-torque limit and the trajectory family ------------------------------
def test_the_tracker_refuses_a_plan_over_the_plants_limit(model, case1, plan1):
    weak = dataclasses.replace(case1, limits={"joint_torque_nm": 1.0})
    with pytest.raises(PlanError, match="over the plant's joint-torque limit 1 N m"):
        tracking.prepare(weak, plan1, model=model)


def test_the_tracker_refuses_a_plan_of_another_family(model, case1, plan1):
    rest = PlanProblem(model, case1, dt=2.0)
    rest.family = case_family(model, case1, rest.state, start="rest")
    other = finish_plan(rest, plan1.x, method="gn", seed=0, wall_s=0, rollouts=0)
    with pytest.raises(PlanError, match="another trajectory family"):
        tracking.prepare(case1, other, model=model)


def test_saturation_is_reported_per_joint(model, case1, plan1, first_seconds):
    m = first_seconds.metrics
    assert m["torque_limit_nm"] == [case1.joint_torque_limit[0]] * 8 and m["saturation_fraction"] == 0.0
    setup = tracking.prepare(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=3.0))
    setup.plant.set_torque_limit(3.0)  # below the plan's 3 s torques (H4 reaches 5.9 N m at 2.85 s)
    run = tracking.run(setup)
    m = run.metrics
    assert 0.0 < m["saturation_fraction"] < 1.0 and m["saturation_fraction_per_joint"]["H4"] > 0
    assert np.abs(setup.plant.joint_actuator_torques()).max() <= 3.0 + 1e-9


def test_the_start_phase_controls_faster_and_keeps_the_later_grid(model, case1, plan1):
    """2 ms updates for the first 2 s, then every control_dt; each hold lasts until the next update."""
    from mjdetumble.studies.tracking.loop import schedule
    from mjdetumble.studies.tracking.options import start_phase

    setup = tracking.prepare(case1, plan1, model=model, options=tracking.TrackOptions(stop_time=3.0))
    ts = setup.plant.timestep
    sched = schedule(setup.reference, setup.options, timestep=ts)
    c = sched.steps[sched.control]
    t = c * ts
    np.testing.assert_allclose(np.diff(t[t < 2.0 - 1e-9]), 0.002, atol=1e-12)
    np.testing.assert_allclose(np.diff(t[t >= 2.0 - 1e-9]), 0.01, atol=1e-12)
    np.testing.assert_array_equal(sched.hold_steps[sched.control][:-1], np.diff(c))
    assert sched.hold_steps[sched.control][-1] == round(0.01 / ts)  # stopped before tf: the period that applies there
    assert not np.any(sched.hold_steps[~sched.control])
    # rounded up to whole periods of both, and never slower than control_dt; 0 switches it off
    assert start_phase(tracking.TrackOptions(start_control_s=1.005, control_dt=0.01), timestep=ts) == pytest.approx(
        {"start_control_dt_s": 0.002, "start_control_s": 1.01})
    assert start_phase(tracking.TrackOptions(control_dt=0.001), timestep=ts)["start_control_dt_s"] == pytest.approx(0.001)
    off = schedule(setup.reference, tracking.TrackOptions(stop_time=3.0, start_control_s=0.0), timestep=ts)
    np.testing.assert_allclose(np.diff(off.steps[off.control] * ts), 0.01, atol=1e-12)


# --- issue 27: metrics record what ran, not what was asked --------------------------------------------------------
def test_metrics_record_the_control_phases_that_ran(model, case1, plan1, first_seconds, locked):
    """Each phase's period and the start window as scheduled and cut at the run's end; None for a phase that did not run."""
    from mjdetumble.studies.tracking.options import phases_run

    m = first_seconds.metrics  # 3 s of the defaults: 500 Hz for 2 s, then 100 Hz; no lock, no coast
    assert (m["start_control_dt_s"], m["start_control_s"], m["control_dt_s"]) == pytest.approx((0.002, 2.0, 0.01))
    assert m["lock_control_dt_s"] is None and m["coast_s"] == 0.0 and m["plant_inertia_error_max"] == 0.0
    m = locked.metrics  # 5 s maneuver, then 4 s locked
    assert m["lock_control_dt_s"] == pytest.approx(0.05) and m["coast_s"] == pytest.approx(4.0)
    assert m["control_dt_s"] == pytest.approx(0.01) and 0 < m["start_control_s"] < 5.0
    # --control-dt 0.5 --until 1: what ran is the start phase's first second at 500 Hz, never the 2 Hz period
    run = tracking.run_case(case1, plan1, model=model, options=tracking.TrackOptions(control_dt=0.5, stop_time=1.0))
    m = run.metrics
    assert (m["start_control_dt_s"], m["start_control_s"]) == pytest.approx((0.002, 1.0))
    assert m["control_dt_s"] is None and m["lock_control_dt_s"] is None and m["coast_s"] == 0.0
    t = run.result.t
    assert t[-1] == pytest.approx(1.0)
    # the schedule's numbers, not the options': a 2.3 s start phase at --control-dt 0.5 runs 2.5 s (whole periods)
    ts = 0.0005
    ran = phases_run(tracking.TrackOptions(control_dt=0.5, start_control_s=2.3), timestep=ts, n_maneuver=120_000,
                     n_end=240_000)
    assert ran == pytest.approx({"start_control_dt_s": 0.002, "start_control_s": 2.5, "control_dt_s": 0.5,
                                 "lock_control_dt_s": 0.05, "coast_s": 60.0})
    # a start period slower than control_dt runs at control_dt; no start phase: none recorded
    ran = phases_run(tracking.TrackOptions(control_dt=0.001), timestep=ts, n_maneuver=120_000, n_end=120_000)
    assert ran["start_control_dt_s"] == pytest.approx(0.001) and ran["lock_control_dt_s"] is None
    ran = phases_run(tracking.TrackOptions(start_control_s=0.0), timestep=ts, n_maneuver=120_000, n_end=120_000)
    assert ran["start_control_dt_s"] is None and ran["start_control_s"] == 0.0 and ran["control_dt_s"] == pytest.approx(0.01)
