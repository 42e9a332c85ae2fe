"""Inputs of the track, crossval and robustness studies (issue 16): flags, conflicts, outputs, staging, interrupts, plans.

The argparse-level checks live in the scripts (their ``main``), the rest in the jobs' ``run`` (also
called directly from Python), so both are tested: a bad flag exits 2 naming it before any work, a
direct call with a bad value returns 2 with a message naming the option and writes nothing.
"""

import importlib.util
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mjdetumble.model.cases import load_case
from mjdetumble.model.params import load_model
from mjdetumble.planning.plan_file import PlanError, shipped_plan_path
from mjdetumble.planning.problem import load_plan
from mjdetumble.studies import tracking
from mjdetumble.studies.jobs import crossval as crossval_job
from mjdetumble.studies.jobs import robustness as robustness_job
from mjdetumble.studies.jobs import track as track_job
from mjdetumble.studies.jobs.run_checks import InputError, check_value, parse_given
from mjdetumble.util import flags
from mjdetumble.util import options as opt

ROOT = Path(__file__).resolve().parents[1]
_QUICK_CV = dict(seconds=1.0, open_loop_seconds=0.0, states=2, no_figure=True)
_QUICK_RB = dict(error=[0.01], trials=1, until=0.5, workers=1, no_bound=True, quiet=True)


def _script(name: str):
    """The script module (its parser and ``main``): the argparse-level checks live only there."""
    spec = importlib.util.spec_from_file_location(f"_script_{name}", ROOT / f"scripts/{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def scripts():
    return {name: _script(name) for name in ("track", "crossval", "robustness")}


@pytest.fixture
def spots(tmp_path):
    """A file, a folder, a folder holding someone's file, a plan whose recorded cost was edited."""
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    plan = json.loads(shipped_plan_path("case1").read_text())
    plan["cost"] = 1e-30
    (tmp_path / "edited.json").write_text(json.dumps(plan))
    return {"file": tmp_path / "afile", "dir": tmp_path / "adir", "mine": tmp_path / "mine", "edited": tmp_path / "edited.json"}


def _argv(args, spots):
    return [a.format(**spots) for a in args]


# --- 1. every numeric flag through a ranged type: exit 2 naming the flag, before any work ---------------------------
@pytest.mark.parametrize(
    "script, args, message",
    [
        ("track", ["--control-dt", "0"], "argument --control-dt: must be > 0"),
        ("track", ["--lock-control-dt", "nan"], "argument --lock-control-dt: must be finite"),
        ("track", ["--coast", "-1"], "argument --coast: must be >= 0"),
        ("track", ["--until", "0"], "argument --until: must be > 0"),
        ("track", ["--inertia-error", "1"], "argument --inertia-error: must be < 1"),
        ("track", ["--inertia-error", "-0.1"], "argument --inertia-error: must be >= 0"),
        ("track", ["--seed", "-1"], "argument --seed: must be >= 0"),
        ("track", ["--seed", "2.5"], "argument --seed: must be an integer"),
        ("track", ["--render", "--fps", "0"], "argument --fps: must be > 0"),
        ("track", ["--render", "--clip-seconds", "inf"], "argument --clip-seconds: must be finite"),
        ("track", ["--render", "--size", "0x0"], "argument --size: must look like 640x480"),
        ("track", ["--out", "{file}"], "argument --out: "),
        ("track", ["--json", "{dir}"], "argument --json: "),
        ("track", ["--json", "{file}/sub/m.json"], "argument --json: "),
        ("track", ["--video", "{dir}"], "argument --video: "),
        ("track", ["--plan", "{dir}/none.json"], "argument --plan: "),
        ("crossval", ["--states", "0"], "argument --states: must be > 0"),
        ("crossval", ["--dt", "0"], "argument --dt: must be > 0"),
        ("crossval", ["--dt", "nan"], "argument --dt: must be finite"),
        ("crossval", ["--seconds", "-1"], "argument --seconds: must be > 0"),
        ("crossval", ["--open-loop-seconds", "-1"], "argument --open-loop-seconds: must be >= 0"),
        ("crossval", ["--seed", "-1"], "argument --seed: must be >= 0"),
        ("crossval", ["--bandwidth", "nan"], "argument --bandwidth: must be finite"),
        ("crossval", ["--json", "{dir}"], "argument --json: "),
        ("crossval", ["--out", "{file}"], "argument --out: "),
        ("robustness", ["--trials", "0"], "argument --trials: must be > 0"),
        ("robustness", ["--error", "0.01", "1"], "argument --error: must be < 1"),
        ("robustness", ["--error", "nan"], "argument --error: must be finite"),
        ("robustness", ["--seed", "-1"], "argument --seed: must be >= 0"),
        ("robustness", ["--workers", "0"], "argument --workers: must be > 0"),
        ("robustness", ["--coast", "-1"], "argument --coast: must be >= 0"),
        ("robustness", ["--until", "nan"], "argument --until: must be finite"),
        ("robustness", ["--out", "{file}"], "argument --out: "),
        ("robustness", ["--json", "{dir}"], "argument --json: "),
    ],
)
def test_bad_flags_exit_2_naming_the_flag(scripts, spots, capsys, script, args, message):
    with pytest.raises(SystemExit) as exit_:
        scripts[script].main(_argv(args, spots))
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


# --- conflicting flags: an error whatever the values ----------------------------------------------------------------
@pytest.mark.parametrize(
    "script, args, message",
    [
        ("track", ["--mode", "pd", "--hold", "predictive"], "--hold: for --mode computed_torque only"),
        ("track", ["--size", "640x480"], "--size: render options, given without --render"),
        ("track", ["--fps", "30", "--camera", "top"], "--camera, --fps: render options"),
        ("track", ["--seed", "0"], "--seed: the seed of the plant's inertia perturbation"),
        ("track", ["--inertia-error", "0", "--seed", "3"], "--seed: "),
        ("crossval", ["--no-figure", "--out", "out/crossval"], "--out: the figure's folder, given with --no-figure"),
        ("robustness", ["--replot", "--trials", "20"], "--trials: options of a run, given with --replot"),
        ("robustness", ["--replot", "--no-bound", "--plan", "{edited}"], "--plan, --no-bound: options of a run"),
        ("robustness", ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not allowed with argument"),
    ],
)
def test_conflicting_flags_are_a_usage_error(scripts, spots, capsys, script, args, message):
    with pytest.raises(SystemExit) as exit_:
        scripts[script].main(_argv(args, spots))
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_given_flags_and_defaults():
    ap = opt.parser(track_job.OPTIONS)
    args, given = parse_given(ap, ["--mode", "pd", "--render", "--size", "320x240"])
    assert given == {"mode", "render", "size"}
    assert vars(args) == {**vars(ap.parse_args([])), "mode": "pd", "render": True, "size": "320x240"}
    assert parse_given(ap, [])[1] == set() and vars(parse_given(ap, [])[0]) == vars(ap.parse_args([]))


# --- 2. a study that checked nothing is a usage error; direct calls check their values too -----------------------
@pytest.mark.parametrize(
    "options, message",
    [
        (dict(states=0), "--states: must be > 0"),
        (dict(states=2.5), "--states: must be an integer"),
        (dict(seed=-1), "--seed: must be >= 0"),
        (dict(bandwidth=float("nan")), "--bandwidth: must be finite"),
        (dict(dt=0.0), "--dt: must be > 0"),
        (dict(dt=0.0003), "--dt (0.0003 s) must be a positive multiple of the plant timestep"),
        (dict(seconds=0.0075, dt=0.005), "--seconds (0.0075 s) must be a positive multiple of the --dt"),
        (dict(dt=2.0), "--dt: must be <= 0.1, got 2.0 ([choice] ten samples a second at the least)"),
        (dict(seconds=1.0001), "--seconds (1.0001 s) must be a positive multiple"),
        (dict(open_loop_seconds=0.0001), "--open-loop-seconds"),
        (dict(open_loop_seconds=-1.0), "--open-loop-seconds: must be >= 0"),
    ],
)
def test_crossval_run_refuses_values_that_check_nothing_or_cannot_run(tmp_path, capsys, options, message):
    out = tmp_path / "cv"
    assert crossval_job.run(**{**_QUICK_CV, **options}, json=out / "r.json", out=out) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_crossval_check_options_raises():
    with pytest.raises(InputError, match="--seconds"):
        crossval_job.check_options(crossval_job.CrossvalJob(seconds=1.0001, open_loop_seconds=0.0))


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(seed=-1), "--seed: must be >= 0"),
        (dict(seed=True), "--seed: must be an integer"),
        (dict(inertia_error=float("nan")), "--inertia-error: must be finite"),
        (dict(inertia_error=1.0), "--inertia-error: must be < 1"),
        (dict(render=True, fps=0.0), "--fps: must be > 0"),
        (dict(render=True, clip_seconds=float("inf")), "--clip-seconds: must be finite"),
        (dict(render=True, size="100000x100000"), "--size: at most 1280x720"),
        (dict(render=True, camera="nope"), "--camera: must be one of ['overview', 'side', 'top'], got 'nope'"),
        (dict(out="{file}"), "--out: "),
        (dict(json="{dir}"), "--json: "),
        (dict(json="{file}/m.json"), "--json: "),
        (dict(video="{dir}"), "--video: "),
        (dict(out="{mine}"), "holds files this run does not write (notes.txt)"),
        (dict(plan="{edited}"), "its recorded cost J = 1e-30 differs from its re-evaluation"),
    ],
)
def test_track_run_refuses_bad_values_and_outputs_before_any_work(tmp_path, spots, capsys, options, message):
    options = {k: v.format(**spots) if isinstance(v, str) else v for k, v in options.items()}
    out = options.pop("out", tmp_path / "run")
    assert track_job.run(**options, out=out, until=0.1, quiet=True) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "run").exists() and (spots["mine"] / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in spots["mine"].iterdir()) == ["notes.txt"]


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(trials=2.5), "--trials: must be an integer"),
        (dict(trials=True), "--trials: must be an integer"),
        (dict(seed=-3), "--seed: must be >= 0"),
        (dict(workers=0), "--workers: must be > 0"),
        (dict(out="{file}"), "--out: "),
        (dict(json="{dir}"), "--json: "),
        (dict(out="{mine}"), "holds files this run does not write (notes.txt)"),
        (dict(plan="{edited}"), "its recorded cost J = 1e-30 differs"),
    ],
)
def test_robustness_run_refuses_bad_values_and_outputs_before_any_work(tmp_path, spots, capsys, options, message):
    options = {k: v.format(**spots) if isinstance(v, str) else v for k, v in options.items()}
    out = options.pop("out", tmp_path / "rb")
    assert robustness_job.run(**{**_QUICK_RB, **options}, out=out) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "rb").exists() and sorted(p.name for p in spots["mine"].iterdir()) == ["notes.txt"]


def test_crossval_run_refuses_unwritable_outputs(spots, capsys):
    assert crossval_job.run(**_QUICK_CV, json=spots["dir"]) == 2
    assert "--json: " in capsys.readouterr().err
    assert crossval_job.run(**{**_QUICK_CV, "no_figure": False}, json=spots["dir"] / "r.json", out=spots["file"]) == 2
    assert "--out: " in capsys.readouterr().err
    assert list(spots["dir"].iterdir()) == []


def test_crossval_figure_into_a_shared_folder_keeps_its_other_files(spots):
    """docs/figures holds other figures: only crossval.png is replaced there (the folder is staged only when it is ours)."""
    mine = spots["mine"]
    assert crossval_job.run(**{**_QUICK_CV, "no_figure": False}, json=mine / "r.json", out=mine) == 0
    assert sorted(p.name for p in mine.iterdir()) == ["crossval.png", "notes.txt", "r.json"]
    assert (mine / "notes.txt").read_text() == "keep me"


def test_check_value_reuses_the_flag_rules():
    assert check_value("--dt", 0.5, flags.positive_float) == 0.5
    assert check_value("--trials", 3, flags.positive_int) == 3
    for bad, kind in ((True, flags.positive_int), (float("nan"), flags.positive_float), (-1, flags.seed), ("x", flags.fraction)):
        with pytest.raises(InputError, match="^--x: "):
            check_value("--x", bad, kind)


# --- 4. fields read back: the plan's recorded cost -------------------------------------------------------------------
def test_a_plan_whose_recorded_cost_was_edited_is_refused(spots):
    from mjdetumble.planning.problem import check_recorded_cost

    model, case = load_model(), load_case("1")
    plan = load_plan(shipped_plan_path(case.name), case=case, model=model)
    J = check_recorded_cost(plan, case=case, model=model)
    assert J == pytest.approx(plan.cost, rel=1e-6)
    with pytest.raises(PlanError, match="recorded cost J = 1e-30 differs from its re-evaluation"):
        load_plan(spots["edited"], case=case, model=model)  # load_plan re-evaluates (planning.plan_file.check_recorded_cost)
    edited = load_plan(spots["edited"])  # without the case and model: the schema only
    with pytest.raises(PlanError, match="recorded cost J = 1e-30 differs"):
        check_recorded_cost(edited, case=case, model=model, where=f"plan {spots['edited']}")
    edited.cost, edited.x = plan.cost, plan.x + 1e-3  # the decision vector edited instead
    with pytest.raises(PlanError, match="differs from its re-evaluation"):
        check_recorded_cost(edited, case=case, model=model)


# --- 3. outputs staged whole: an interrupted run leaves the old folder whole, or none ------------------------------
def _old_folder(folder: Path, names) -> dict:
    folder.mkdir()
    for n in names:
        (folder / n).write_text("old")
    return {n: "old" for n in names}


def _listing(folder: Path) -> dict:
    return {p.name: p.read_text() for p in folder.iterdir()}


def test_interrupted_track_run_leaves_the_old_folder_whole(tmp_path, monkeypatch):
    out = tmp_path / "run"
    old = _old_folder(out, ["metrics.json", "track.mp4"])

    def crash(*args, **kwargs):
        (args[1] / "fig5_omega_s.png").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(tracking, "save_figures", crash)
    with pytest.raises(KeyboardInterrupt):
        track_job.run(out=out, until=0.1, quiet=True)
    assert _listing(out) == old and sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_track_run_replaces_its_folder_whole(tmp_path):
    out = tmp_path / "run"
    _old_folder(out, ["track.mp4", "still.png"])  # an older --render run's files go with it
    assert track_job.run(out=str(out), json=str(tmp_path / "m.json"), until=0.1, quiet=True) == 0
    assert sorted(p.name for p in out.iterdir()) == ["fig5_omega_s.png", "fig6_torques.png", "fig7_omega_error.png",
                                                     "history.npz", "joint_error.png"]
    assert json.loads((tmp_path / "m.json").read_text())["sim_time_s"] == pytest.approx(0.1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "run"]


@pytest.mark.parametrize("thread", ["1", "0"])
def test_interrupted_render_leaves_no_folder(tmp_path, monkeypatch, thread):
    """Ctrl-C at a frame (on the simulation's thread), with frames rendered on their own thread or on it."""
    monkeypatch.setenv("MJDETUMBLE_RENDER_THREAD", thread)
    recorder = tracking.BackgroundFrames if thread == "1" else tracking.FrameRecorder

    class Interrupting(recorder):
        def __call__(self, plant, info):
            super().__call__(plant, info)
            raise KeyboardInterrupt

    monkeypatch.setattr(tracking, recorder.__name__, Interrupting)
    with pytest.raises(KeyboardInterrupt):
        track_job.run(out=tmp_path / "run", render=True, size="64x48", until=0.1, quiet=True)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_robustness_and_crossval_leave_the_old_folder_whole(tmp_path, monkeypatch):
    from mjdetumble.studies import robustness as R

    out = tmp_path / "rb"
    old = _old_folder(out, ["robustness.json", "omega_s_1pct.png"])

    def crash(res, arrays, folder):
        (folder / "transverse_fraction.png").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(R, "result_figures", crash)
    with pytest.raises(KeyboardInterrupt):
        robustness_job.run(**_QUICK_RB, out=out)
    assert _listing(out) == old
    cv = tmp_path / "cv"
    old = _old_folder(cv, ["crossval.png", "report.json"])
    monkeypatch.setattr(crossval_job, "plot_report", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        crossval_job.run(**{**_QUICK_CV, "no_figure": False}, json=cv / "report.json", out=cv)
    assert _listing(cv) == old
    # nothing else written, but the sweep's finished trial is kept for --resume (issue 27 item 7)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".rb.resume", "cv", "rb"]
    assert sorted(p.name for p in (tmp_path / ".rb.resume").iterdir()) == ["e0.01_k000.json", "fingerprint.json"]


def test_sigterm_ends_track_with_one_line_and_status_143(tmp_path):
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, str(ROOT / "scripts/track.py"), "--until", "30", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    assert p.stdout.readline().startswith("tracking case1")  # the simulation starts after this line
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 143 and err.strip() == "track.py: terminated (SIGTERM)"
    assert list(tmp_path.iterdir()) == []
