"""Thrusters, propellant accounting, stabilization laws and routes A/B (issue 8)."""

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjdetumble.model.cases import load_case
from mjdetumble.planning.plan_file import shipped_plan_path
from mjdetumble.planning.problem import load_plan
from mjdetumble.studies import fuel
from mjdetumble.studies.jobs import fuel as fuel_job

ROOT = Path(__file__).resolve().parents[1]

_KG_PER_NMS = 1.0 / (0.85 * 220.0 * 9.80665)  # default pair: lever arm 0.85 m, Isp 220 s
_FAST_TORQUE = 170.0  # (N m) 20x the default pair: MuJoCo stops in a few simulated seconds


@pytest.fixture(scope="module")
def config():
    return fuel.load_config()


@pytest.fixture(scope="module")
def fast(config):
    """Strong thrusters, a shorter linear tail and verify coast: the MuJoCo routes in a few seconds of wall time."""
    return dataclasses.replace(config.with_max_torque(_FAST_TORQUE).with_stop(verify=0.5), time_constant=0.5)


def test_fuel_module_does_not_import_mujoco():
    code = "import sys, mjdetumble.studies.fuel; sys.exit(1 if 'mujoco' in sys.modules else 0)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# --- thruster model and configuration -----------------------------------------------------------------
def test_default_thrusters_are_the_documented_ones(config):
    three = config.three_axis
    np.testing.assert_array_equal(three.axes, np.eye(3))
    assert three.names == ["x", "y", "z"]
    for p in three.pairs + (config.aligned_template,):
        assert p.max_torque == pytest.approx(2 * 5.0 * 0.85)  # two 5 N thrusters at 0.85 m
        assert (p.lever_arm, p.isp) == (0.85, 220.0)
        assert p.max_thrust == pytest.approx(10.0)
        assert p.kg_per_nms == pytest.approx(_KG_PER_NMS, rel=1e-15)
    assert config.stop.rate_threshold == pytest.approx(math.radians(1e-3))
    assert round(config.control_dt / 0.0005) * 0.0005 == pytest.approx(config.control_dt)
    doc = (ROOT / "docs" / "fuel.md").read_text()
    for text in ("8.5 N m", "0.85 m", "220 s", "0.001 deg/s", "1.0 s", "0.05 s"):
        assert text in doc, f"docs/fuel.md does not state the default {text}"


def test_propellant_rate_and_thrust_by_hand(config):
    three = config.three_axis
    u = np.array([3.0, -4.0, 0.5])
    assert three.propellant_rate(u) == pytest.approx(7.5 / (0.85 * 220.0 * 9.80665), rel=1e-14)
    assert three.thrust(u) == pytest.approx(7.5 / 0.85, rel=1e-14)
    np.testing.assert_allclose(three.torque(u), u)
    np.testing.assert_allclose(three.allocate(np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0], atol=1e-14)
    pair = config.aligned(np.array([0.0, 3.0, 4.0]))
    np.testing.assert_allclose(pair.axes[0], [0.0, 0.6, 0.8])
    np.testing.assert_allclose(pair.allocate(np.array([1.0, 1.0, 1.0])), [1.4], atol=1e-14)  # only the axial part
    np.testing.assert_allclose(three.scale_to_limits(np.array([17.0, -8.5, 0.0])), [8.5, -4.25, 0.0])
    np.testing.assert_allclose(three.clip(np.array([17.0, -8.5, 0.0])), [8.5, -8.5, 0.0])


def test_lower_bounds(config):
    pairs = config.three_axis.pairs
    assert fuel.lower_bound_kg(230.0, pairs) == pytest.approx(230.0 * _KG_PER_NMS)
    cheap = fuel.make_pair("c", [1, 0, 0], max_torque=1.0, lever_arm=2.0, isp=300.0)
    assert fuel.lower_bound_kg(10.0, pairs + (cheap,)) == pytest.approx(10.0 / (2.0 * 300.0 * fuel.G0))  # best pair
    inertia = np.diag([3000.0, 2000.0, 1000.0])
    assert fuel.lower_bound_to_stop_kg(230.0, inertia, 1e-4, pairs) == pytest.approx((230.0 - 0.3) * _KG_PER_NMS)


def test_thruster_file_and_case_table_override_the_defaults(tmp_path, config):
    f = tmp_path / "thr.toml"
    f.write_text("[pair]\nmax_torque = 17.0\n[stop]\nrate_threshold_deg_s = 0.01\n")
    c = fuel.load_config(f)
    assert all(p.max_torque == 17.0 for p in c.three_axis.pairs) and c.aligned_template.max_torque == 17.0
    assert c.stop.rate_threshold == pytest.approx(math.radians(0.01))
    assert c.three_axis.pairs[0].isp == 220.0 and str(f) in c.source
    case_file = tmp_path / "mycase.toml"
    case1_text = (ROOT / "mjdetumble" / "model" / "data" / "cases" / "case1.toml").read_text()
    case_file.write_text(case1_text + "\n[thrusters.pair]\nisp = 300.0\n")
    case = load_case(case_file)
    assert case.digest == load_case(1).digest  # the thruster table is not a physical input of the case
    c = fuel.load_config(case=case)
    assert all(p.isp == 300.0 for p in c.three_axis.pairs) and "[thrusters]" in c.source


@pytest.mark.parametrize(
    "text, match",
    [
        ("[pair]\nisp = -1.0\n", "isp"),
        ("[pair]\nlever_arm = 0\n", "lever_arm"),
        ("[[three_axis]]\nname = 'a'\naxis = [0, 0, 0]\n", "axis"),
        ("[[three_axis]]\nname = 'a'\naxis = [1, 0, 0]\n[[three_axis]]\nname = 'b'\naxis = [2, 0, 0]\n", "span"),
        ("[[three_axis]]\naxis = [1, 0, 0]\n", "name"),
        ("[thrusterz]\nx = 1\n", "unknown"),
        ("[control]\ncontrol_dt = 'fast'\n", "control_dt"),
        ("[lock]\nsolref = [0.002]\n", "solref"),
        ("not toml = = 1", "TOML"),
        ("[stop]\nsettle = -0.1\n", "settle"),  # issue 15: a negative coast is refused, not silently skipped
        ("[stop]\nverify = -1.0\n", "verify"),
    ],
)
def test_bad_thruster_files_are_refused_naming_the_field(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(fuel.FuelConfigError, match=match):
        fuel.load_config(f)


# --- laws --------------------------------------------------------------------------------------------
def test_laws_saturate_as_documented(config):
    inertia = np.diag([3000.0, 2000.0, 1000.0])
    three = config.three_axis
    rate = fuel.RateDamping(three, inertia, time_constant=1.0)
    assert rate.gain == pytest.approx(3000.0)
    np.testing.assert_allclose(rate(np.array([0.1, -0.001, 0.0])), [-8.5, 3.0, 0.0])  # clipped pair by pair
    mom = fuel.MomentumDumping(three, inertia, time_constant=1.0)
    u = mom(np.array([0.01, 0.01, 0.0]))  # H = (30, 20, 0): scaled as a vector, direction kept
    np.testing.assert_allclose(u, -8.5 * np.array([1.0, 2.0 / 3.0, 0.0]))
    np.testing.assert_allclose(mom(np.array([1e-4, 0.0, 0.0])), [-0.3, 0.0, 0.0])  # linear regime
    fixed = fuel.MomentumDumping(three, inertia, time_constant=1.0, axis=np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(fixed(np.array([1e-4, 1e-3, 1e-3])), [-0.3, 0.0, 0.0])  # along the axis only


# --- hand computation: a single-axis spin of a rigid body ------------------------------------------------
def _hand_single_axis(moment, w0, *, tau_max, tc, dt, w_stop):
    """Scalar recurrence of a spin about a principal axis braked by a pair on that axis (held commands)."""
    w, n, impulse = w0, 0, 0.0
    while w >= w_stop:
        u = min(tau_max, moment * w / tc)
        impulse += u * dt
        w -= u * dt / moment
        n += 1
    return n, w, impulse


_SPIN_XML = """
<mujoco>
  <option timestep="0.0005" gravity="0 0 0" integrator="RK4"/>
  <worldbody>
    <body name="box">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="500" diaginertia="1000 800 600"/>
    </body>
  </worldbody>
</mujoco>
"""


def _spin_setup(config):
    pair = fuel.make_pair("x", [1, 0, 0], max_torque=8.5, lever_arm=0.85, isp=220.0)
    th = fuel.ThrusterSet("x", (pair,))
    law = fuel.MomentumDumping(th, np.diag([1000.0, 800.0, 600.0]), time_constant=1.0, axis=np.array([1.0, 0.0, 0.0]))
    stop = dataclasses.replace(config.stop, verify=0.5)
    return pair, th, law, stop


def test_single_axis_spin_propellant_equals_the_hand_computation_rigid_reference(config):
    pair, th, law, stop = _spin_setup(config)
    w0 = 0.05  # rad/s about x: |H| = 50 N m s
    n, w_end, impulse = _hand_single_axis(1000.0, w0, tau_max=8.5, tc=1.0, dt=0.05, w_stop=stop.rate_threshold)
    assert impulse == pytest.approx(1000.0 * (w0 - w_end), rel=1e-12)  # the torque never reverses
    body = fuel.RigidBody(np.diag([1000.0, 800.0, 600.0]), [w0, 0.0, 0.0], th.pairs, timestep=0.005)
    res = fuel.burn(body, law, control_dt=0.05, stop=stop)
    assert res.stopped and len(res.t) == n + 1  # n commands, then the stop
    assert res.t_stop == pytest.approx(n * 0.05)
    assert res.omega_b[-1, 0] == pytest.approx(w_end, rel=1e-9)
    assert res.propellant_kg == pytest.approx(1000.0 * (w0 - w_end) * pair.kg_per_nms, rel=1e-9)
    assert res.thrust_impulse[-1] == pytest.approx(1000.0 * (w0 - w_end) / 0.85, rel=1e-9)
    s = res.summary()
    assert s["spread_factor"] == pytest.approx(1.0) and s["direction_factor"] == pytest.approx(1 - w_end / w0, rel=1e-9)
    assert res.peak_torque == pytest.approx(8.5)
    assert res.propellant_kg >= fuel.lower_bound_to_stop_kg(50.0, np.diag([1000.0, 800.0, 600.0]), stop.rate_threshold, th.pairs)


def test_coasts_are_whole_control_periods_and_never_negative(config):
    """Issue 15: settle and verify coasts go through util.timing.whole_steps; 0 s is no coast, a negative time is refused."""
    _, th, law, stop = _spin_setup(config)

    def body():
        return fuel.RigidBody(np.diag([1000.0, 800.0, 600.0]), [0.05, 0.0, 0.0], th.pairs, timestep=0.005)

    res = fuel.burn(body(), law, control_dt=0.05, stop=dataclasses.replace(stop, verify=0.0))
    assert res.stopped and res.max_rate_after == 0.0
    for bad in (-0.5, 0.52, 0.01):
        with pytest.raises(fuel.FuelConfigError, match="verify time"):
            fuel.burn(body(), law, control_dt=0.05, stop=dataclasses.replace(stop, verify=bad))
    b = body()
    fuel.settle(b, 0.0)
    assert b.time == 0.0
    fuel.settle(b, 0.1)
    assert b.time == pytest.approx(0.1)
    with pytest.raises(fuel.FuelConfigError, match="settle time"):
        fuel.settle(body(), -0.1)


def test_single_axis_spin_in_mujoco_matches_the_hand_computation(config):
    from mjdetumble.sim.thrusters_plant import FreeBody

    pair, th, law, stop = _spin_setup(config)
    w0 = 0.05
    n, w_end, _ = _hand_single_axis(1000.0, w0, tau_max=8.5, tc=1.0, dt=0.05, w_stop=stop.rate_threshold)
    body = FreeBody(_SPIN_XML, th.pairs, joint="root")
    body.set_omega([w0, 0.0, 0.0])
    _, L0 = body.momentum()
    res = fuel.burn(body, law, control_dt=0.05, stop=stop)
    assert res.stopped and len(res.t) == n + 1
    assert res.propellant_kg == pytest.approx(1000.0 * (w0 - w_end) * pair.kg_per_nms, rel=1e-9)
    np.testing.assert_allclose(res.H_start, np.linalg.norm(L0), rtol=1e-12)
    # MuJoCo delivered exactly the booked torque impulse: H lost = sum u dt
    assert res.H_start - res.H_end == pytest.approx(res.torque_impulse[-1], rel=1e-9)
    assert res.max_rate_after < stop.rate_threshold


# --- the MuJoCo plant with thrusters ---------------------------------------------------------------------
def test_thruster_plant_keeps_the_scene_and_applies_base_frame_torques(model, state1, config):
    from mjdetumble.sim.plant import Plant
    from mjdetumble.sim.thrusters_plant import ThrusterPlant

    p0 = Plant()
    p = ThrusterPlant(config.three_axis.pairs)
    np.testing.assert_array_equal(p.mj.body_mass, p0.mj.body_mass)
    np.testing.assert_array_equal(p.mj.body_inertia, p0.mj.body_inertia)
    np.testing.assert_array_equal(p.mj.eq_data[p.weld_ids], p0.mj.eq_data[p0.weld_ids])
    assert p.mj.nu == p0.mj.nu + 3 and p.thruster_names == ["x", "y", "z"]
    p.set_state(state1)
    p.lock_joints()
    assert p.joints_locked
    p.advance(200)  # 0.1 s: the locks stop the joints
    p.forward()
    assert np.abs(p.joint_rates()).max() < 1e-5 and p.lock_residual() < 1e-5
    _, L0 = p.momentum()
    np.testing.assert_allclose(L0, state1.momentum[3:], rtol=1e-7)  # locking does not change H
    snap = p.snapshot()
    u = np.array([8.0, -4.0, 2.0])
    R = p.base_rotation()
    p.set_thrust(["x", "y", "z"], u)
    p.advance(1)
    p.forward()
    np.testing.assert_allclose(p.thruster_torques(), u)
    _, L1 = p.momentum()
    np.testing.assert_allclose((L1 - L0) / p.timestep, R @ u, rtol=1e-4)  # a pure torque about the base axes
    p.restore(snap)
    p.forward()
    np.testing.assert_allclose(p.momentum()[1], L0, rtol=1e-12)


# --- the routes ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plans(model):
    """Route B's case and plan for Case 1 and Case 2 (their shipped plans)."""
    out = {}
    for name in ("case1", "case2"):
        bcase, _ = fuel.route_b_case(load_case(name), model=model)
        out[name] = (bcase, load_plan(shipped_plan_path(bcase.name), case=bcase, model=model))
    return out


@pytest.mark.parametrize("case_name", ["case1", "case2"])
def test_every_route_stops_and_none_beats_the_lower_bound_rigid_reference(model, config, plans, case_name):
    """Default thrusters, rigid-body reference of every route (route A from capture, route B from the plan's tf)."""
    case = load_case(case_name)
    I0, w0, H = fuel.capture_body(model, case)
    bcase, plan = plans[case_name]
    assert plan.cost <= bcase.pso["goal"]
    fin = fuel.final_body(model, bcase, plan)
    lb = fuel.lower_bound_kg(H, config.three_axis.pairs)
    kg = {}
    for name in fuel.ROUTES:
        inertia, w = (I0, w0) if name.startswith("A") else (fin["inertia"], fin["omega_b"])
        res = fuel.reference_burn(inertia, w, fuel.route_law(name, config, inertia, p1=fin["p1"]), config=config)
        assert res.stopped and res.max_rate_after < config.stop.rate_threshold, name
        assert res.H_start == pytest.approx(H, rel=1e-9)  # the maneuver does not change |H|
        pairs = fuel.route_law(name, config, inertia, p1=fin["p1"]).thrusters.pairs
        assert res.propellant_kg >= fuel.lower_bound_to_stop_kg(H, inertia, config.stop.rate_threshold, pairs)
        assert res.propellant_kg >= 0.999 * lb  # at most the stop rule's 0.02 % residual below the full-stop bound
        kg[name] = res.propellant_kg
    assert kg["B_pair"] == pytest.approx(lb, rel=1e-3)  # torque always along H: the bound itself
    assert min(kg["A_rate"], kg["A_momentum"]) > 1.3 * lb  # a tumble spread over three axes costs more


def test_mujoco_routes_stop_and_match_the_rigid_reference(model, case1, plans, fast):
    res = fuel.route_a(case1, model=model, config=fast)
    res += fuel.route_b(*plans["case1"], model=model, config=fast, maneuver="planned")
    _, _, H = fuel.capture_body(model, case1)
    lb = fuel.lower_bound_kg(H, fast.three_axis.pairs)
    assert [r.name for r in res] == list(fuel.ROUTES)
    for r in res:
        m = r.mujoco
        assert m.stopped and m.max_rate_after < fast.stop.rate_threshold, r.name
        assert m.H_start == pytest.approx(H, rel=1e-7), r.name
        assert m.propellant_kg >= r.lower_bound_to_stop_kg and m.propellant_kg >= 0.999 * lb, r.name
        assert m.propellant_kg == pytest.approx(r.reference.propellant_kg, rel=1e-5), r.name
        assert m.peak_torque <= _FAST_TORQUE * math.sqrt(3) + 1e-9
    b = {r.name: r for r in res}
    assert b["B_pair"].mujoco.t_start == pytest.approx(case1.duration + fast.stop.settle)
    assert np.all(np.abs(b["B_pair"].mujoco.u) <= _FAST_TORQUE + 1e-12)


def test_route_b_runs_the_case_own_plan_and_refuses_a_missing_one(model, case2):
    bcase, note = fuel.route_b_case(case2, model=model)
    assert (bcase.name, bcase.digest, note) == (case2.name, case2.digest, "")
    c1, note1 = fuel.route_b_case(load_case(1), model=model)
    assert (c1.name, c1.digest, note1) == ("case1", load_case(1).digest, "")
    from mjdetumble.model.cases import with_overrides

    with pytest.raises(ValueError, match="no shipped plan"):
        fuel.route_b_case(with_overrides(load_case(1), duration=30.0), model=model)


# --- the job and the script --------------------------------------------------------------------------
def test_script_help():
    """The script's command line (its parser) only: the work is ``jobs.fuel.run``, tested below."""
    res = subprocess.run([sys.executable, str(ROOT / "scripts/fuel.py"), "--help"], capture_output=True, text=True)
    assert res.returncode == 0
    assert "--max-torque" in res.stdout


def test_job_refuses_bad_input(capsys):
    assert fuel_job.run(routes="A_rate,C") == 2
    assert "unknown route" in capsys.readouterr().err
    assert fuel_job.run(case=["1"], max_torque=-1.0) == 2
    assert fuel_job.run(case=["7"]) == 2
    assert fuel_job.run(case=["1", "2"], plan="x.json") == 2


def test_job_writes_the_table_json_and_figure(tmp_path, capsys):
    thr = tmp_path / "fast.toml"
    thr.write_text("[control]\ntime_constant = 0.5\n[stop]\nverify = 0.5\n")
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "fuel_case2.png").write_text("a stale figure of an earlier run")
    assert fuel_job.run(case=["1"], routes="A_momentum,B_pair", maneuver="planned", max_torque=_FAST_TORQUE,
                        thrusters=str(thr), out=str(folder), quiet=True) == 0
    out = capsys.readouterr().out
    assert "B_pair vs A_momentum" in out and "lower bound" in out
    # issue 16: the folder is replaced whole (the stale figure is gone), with no leftover sibling
    assert not (folder / "fuel_case2.png").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["fast.toml", "out"]
    doc = json.loads((folder / "fuel.json").read_text())
    assert set(doc["propellant_kg"]["case1"]) == {"A_momentum", "B_pair"}
    assert doc["saving_percent"]["case1"]["B_pair_vs_A_momentum"] > 0
    assert doc["lower_bound_kg"]["case1"] == pytest.approx(230.577 * _KG_PER_NMS, rel=1e-5)
    assert doc["thrusters"]["time_constant_s"] == 0.5 and doc["thrusters"]["three_axis"]["pairs"][0]["max_torque"] == _FAST_TORQUE
    assert (folder / "fuel_case1.png").stat().st_size > 1000
    assert (folder / "fuel_table.txt").exists() and (folder / "fuel_history.npz").exists()


@pytest.mark.slow
def test_full_study_of_case1_with_the_tracked_maneuver(model, case1, config):
    cf = fuel.study(case1, model=model, config=config)
    assert all(r.mujoco.stopped for r in cf.routes)
    for r in cf.routes:
        assert r.mujoco.propellant_kg >= r.lower_bound_to_stop_kg
        assert r.mujoco.propellant_kg == pytest.approx(r.reference.propellant_kg, rel=1e-5)
    assert cf.saving_percent()["B_pair_vs_A_momentum"] > 30.0
