"""The tracking job (``scripts/track.py``): track a case's plan in MuJoCo, lock at tf, coast; write metrics and figures.

``run`` takes the script's options as keywords (its argparse ``dest`` names and defaults) and writes
into the output folder: metrics.json, fig5_omega_s.png, fig6_torques.png, fig7_omega_error.png,
joint_error.png, history.npz, and with ``render`` track.mp4 and still.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import Case, CaseError, case_for
from mjdetumble.model.params import load_model
from mjdetumble.planning.plan_file import Plan, PlanError
from mjdetumble.planning.problem import resolve_plan
from mjdetumble.sim.mjcf import CAMERAS
from mjdetumble.sim.plant import PlantWarning
from mjdetumble.studies import tracking
from mjdetumble.studies.jobs.options import DURATION, CaseFlags
from mjdetumble.studies.jobs.run_checks import (
    InputError,
    parse_given,
    refuse_given,
)
from mjdetumble.studies.replan.flags import ClosedLoopFlags
from mjdetumble.studies.tracking.options import MODES, PAPER_COAST_DT, TrackOptions
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_savez
from mjdetumble.util.outputs import OutputFolder

_PAPER_ERROR_DEG_S = 5e-6  # (deg/s) paper section 4.1: tracked vs planned base rate
_TRANSVERSE_TARGET = 1e-3  # transverse fraction at the end (issue 5; printed as "1e-3")


_FILES = ("metrics.json", "history.npz", "fig5_omega_s.png", "fig6_torques.png", "fig7_omega_error.png", "joint_error.png",
          "still.png", "track.mp4")  # what a run writes into its folder (an older run's are replaced with it)


# (Seconds) the longest coast: the case schema's longest maneuver. With the joints locked the system turns as one
# rigid body, so a longer coast only accumulates integration drift (and at 2 ms an hour is 1.8e6 plant steps)
COAST_MAX = DURATION.high
COAST_DT_MAX = 0.01  # (Seconds) at 5 ms MuJoCo's welds already soften 6x (docs/tracking.md, "The coast step")
CONTROL_DT_MAX = 1.0  # (Seconds) [choice] one update a second: Case 2's capture transient (0 -> 245 N m) lasts 0.3 s
FPS_MAX = 120.0  # [choice] frames per second no screen shows
CLIP_MAX = 600.0  # (Seconds) ten minutes of video: 18,000 frames at 30 fps, about 9 minutes of rendering at 29 ms a frame
_T = TrackOptions()


@dataclasses.dataclass(frozen=True)
class CoastFlags:
    """How long a tracking run goes on after tf, and at which step."""

    coast: float = opt.option(_T.coast, "seconds simulated after tf, joints locked", unit="s", low=0, high=COAST_MAX,
                          why="an hour: the locked system turns as one rigid body, a longer coast adds only drift")
    coast_dt: float | None = opt.option(
        _T.coast_dt, f"longest plant timestep of the locked coast ({PAPER_COAST_DT:g} or, from Python, None: the plant's "
        "own, as the reproduction runs; --mode pd always coasts at the plant's own; docs/tracking.md, 'The coast step')",
        unit="s", low=0, low_open=True, high=COAST_DT_MAX, why="at 5 ms MuJoCo's welds already soften 6x", none_ok=True)
    until: float | None = opt.option(None, "stop the simulation at this time (a preview; results cover what ran)", unit="s",
                                 low=0, low_open=True, high=DURATION.high + COAST_MAX,
                                 why="the longest maneuver plus the longest coast")


@dataclasses.dataclass(frozen=True)
class PlantFlags:
    """The plant's inertia perturbation (paper section 4.3)."""

    inertia_error: float = opt.option(0.0, "perturb the PLANT's masses and inertias by up to this relative error, e.g. 0.03; "
                                  "planner and controller keep the nominal model", low=0, high=1,
                                  high_open=True, why="a relative error")
    seed: int = opt.option(0, "seed of the inertia perturbation (needs --inertia-error)", kind="seed")


@dataclasses.dataclass(frozen=True)
class ControlFlags:
    """The tracker: its law and its rates."""

    mode: str = opt.option(_T.mode, "computed_torque: the paper's law; pd: MuJoCo position servos, gains x joint inertia, "
                       "no model", kind="choice", choices=MODES)
    control_dt: float = opt.option(_T.control_dt, "control period of the maneuver", unit="s", low=0, low_open=True,
                               high=CONTROL_DT_MAX, why="Case 2's capture transient lasts 0.3 s")
    lock_control_dt: float = opt.option(_T.lock_control_dt, "control period of the lock after tf", unit="s", low=0,
                                    low_open=True, high=CONTROL_DT_MAX, why="[choice] one update a second")
    hold: str = opt.option(_T.hold, "torque held between updates: predictive (extrapolated to mid-period) or zoh (as "
                       "computed)", kind="choice", choices=("predictive", "zoh"))


def frame_size(text: str) -> tuple[int, int]:
    """(width, height) pixels from "WxH", at least 16x16.

    Raises:
        ValueError: another form.
    """
    w, _, h = str(text).partition("x")
    if not (w.isdigit() and h.isdigit() and int(w) >= 16 and int(h) >= 16):
        raise ValueError(f"--size must look like 640x480 (at least 16x16), got {text!r}")
    return int(w), int(h)


def size_flag(text: str) -> str:
    """An argparse type for ``--size``: "WxH", at least 16x16 pixels (the text, as ``run`` takes it)."""
    try:
        frame_size(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must look like 640x480 (at least 16x16), got {text!r}") from None
    return text


@dataclasses.dataclass(frozen=True)
class RenderFlags:
    """The time-lapse video."""

    render: bool = opt.option(False, "also render a captioned time-lapse MP4 and a still (MUJOCO_GL=egl)", kind="bool")
    video: Path | None = opt.option(None, "MP4 path (default <out>/track.mp4; implies --render)", kind="video_file")
    camera: str = opt.option(CAMERAS[0], "camera for --render", kind="choice", choices=CAMERAS)
    shadows: bool = opt.option(False, "render shadows (about 3x slower per frame on CPU)", kind="bool")
    size: str = opt.option("640x480", "video frame size WxH, pixels, at most 1280x720", kind="text", parse=size_flag)
    fps: float = opt.option(30.0, "video frames per second", low=0, low_open=True, high=FPS_MAX,
                            why="[choice] no screen shows more")
    clip_seconds: float = opt.option(12.0, "about how long the time-lapse lasts", unit="s", low=0, low_open=True,
                                     high=CLIP_MAX, why="ten minutes: about 9 minutes of rendering")


@dataclasses.dataclass(frozen=True)
class _Files:
    """The job's own files: the plan it runs and where it writes."""

    plan: Path | None = opt.option(None, "plan file (default: the plan shipped for the case, "
                                   "mjdetumble/planning/plans/<case>.json; needed with --case-file)", kind="in_file")
    out: Path | None = opt.option(None, "output folder (default out/<case>)", kind="out_dir")
    json: Path | None = opt.option(None, "metrics file (default <out>/metrics.json)", kind="out_file")


@dataclasses.dataclass(frozen=True)
class TrackJob(ClosedLoopFlags, RenderFlags, ControlFlags, PlantFlags, CoastFlags, _Files, CaseFlags):
    """The options of ``scripts/track.py`` and ``run``: the shared groups (``jobs.options``) and the job's own."""

    quiet: bool = opt.option(False, "no progress lines", kind="bool")


OPTIONS = TrackJob  # the job's options, declared once (tests/test_options.py walks every job's)


_RENDER_ONLY = ("camera", "shadows", "size", "fps", "clip_seconds")


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/track.py``: parse, refuse flags that cannot apply together, run."""
    ap = opt.parser(TrackJob, description)
    args, given = parse_given(ap, argv)
    rendering = args.render or args.video is not None
    refuse_given(ap, given, _RENDER_ONLY, allowed=rendering, why="render options, given without --render or --video")
    refuse_given(ap, given, ("hold",), allowed=args.mode == "computed_torque",
                 why="for --mode computed_torque only (the pd servos act inside every physics step)")
    refuse_given(ap, given, ("seed",), allowed=args.inertia_error > 0,
                 why="the seed of the plant's inertia perturbation, given without --inertia-error > 0")
    refuse_given(ap, given, ("replan_at", "id_window", "sensor_noise"), allowed=args.replan,
                 why="options of the closed loop, given without --replan")
    refuse_given(ap, given, ("render", "video", "mode"), allowed=not args.replan,
                 why="--replan runs the computed-torque tracker without figures or video")
    return run(**vars(args))


@dataclasses.dataclass
class _Job:
    """What the options resolve to before anything runs."""

    case: Case
    plan_path: Path
    plan: Plan
    setup: tracking.Setup
    size: tuple[int, int]
    total: float  # simulated time, s
    frame_dt: float | None = None  # frame interval of the video, simulated s (None: no video)
    speed: float = 1.0  # time-lapse factor


@dataclasses.dataclass(frozen=True)
class _Paths:
    """Where a run writes: its folder (staged whole), the metrics file and the video (in it or elsewhere)."""

    out: OutputFolder
    metrics: Path
    video: Path


def _paths(case: Case, out, json, video, render: bool) -> _Paths:
    """The run's output paths, checked before any work.

    Raises:
        InputError: a folder where a file is expected (or the reverse), a parent that cannot be created, or a folder
            holding other files (the run replaces it whole).
    """
    extra = (("--json", json),) if json is not None else ()
    extra += (("--video", video),) if video is not None else ()
    folder = OutputFolder.checked(out or Path("out") / case.name, _FILES, extra=extra)
    return _Paths(folder, Path(json) if json else folder.path / "metrics.json",
                  Path(video) if video is not None else folder.path / "track.mp4")


def _check_render(job: _Job, camera: str) -> None:
    """The frame size and camera against the plant's scene (its offscreen buffer, its cameras).

    Raises:
        InputError: naming the option.
    """
    mj = job.setup.plant.mj
    w, h = job.size
    limit = (mj.vis.global_.offwidth, mj.vis.global_.offheight)
    if w > limit[0] or h > limit[1]:
        raise InputError(f"--size: at most {limit[0]}x{limit[1]} (the scene's offscreen buffer), got {w}x{h}")
    cameras = [mj.camera(i).name for i in range(mj.ncam)]
    if camera not in cameras:
        raise InputError(f"--camera: the scene has no camera {camera!r}; choose from {cameras}")


def _job(o: dict, case: Case) -> _Job:
    """Resolve the options: plan (its recorded cost re-checked), prepared run, video timing.

    Raises:
        CaseError, PlanError, TrackingError, ValueError: options that cannot run.
    """
    model = load_model()
    plan, plan_path = resolve_plan(case, model, o["plan"], case_file=o["case_file"])
    size = frame_size(o["size"])
    options = tracking.TrackOptions(
        control_dt=o["control_dt"], lock_control_dt=o["lock_control_dt"], coast=o["coast"], coast_dt=o["coast_dt"],
        mode=o["mode"], hold=o["hold"], stop_time=o["until"],
    )
    setup = tracking.prepare(case, plan, model=model, options=options, inertia_error=o["inertia_error"], seed=o["seed"])
    total = min(case.duration + o["coast"], o["until"] or np.inf)
    job = _Job(case=case, plan_path=plan_path, plan=plan, setup=setup, size=size, total=total)
    if o["render"]:
        _check_render(job, o["camera"])
        step = max(setup.plant.timestep, o["coast_dt"] or 0.0)  # frames on the coast's grid, too
        job.frame_dt, _, job.speed = tracking.video_timing(total, timestep=step, fps=o["fps"], clip_seconds=o["clip_seconds"])
    return job


def _simulate(o: dict, job: _Job, *, video_path: Path, progress) -> tuple[tracking.CaseRun, np.ndarray | None]:
    """Run the prepared tracking, rendering into an MP4 when the job has a frame interval.

    Returns:
        (the run, the still frame or None).
    """
    if job.frame_dt is None:
        return tracking.run(job.setup, progress=progress), None
    from mjdetumble.sim.render import Mp4Writer, Renderer

    width, height = job.size
    keep_at = min(job.case.duration, job.total)
    if os.environ.get("MJDETUMBLE_RENDER_THREAD", "1") != "0":  # frames on a thread of their own (default)
        with Mp4Writer(video_path, (height, width), fps=o["fps"]) as writer:
            with tracking.BackgroundFrames(writer, job.setup.plant, width=width, height=height, camera=o["camera"],
                                           shadows=o["shadows"], label=job.case.name, speed=job.speed,
                                           keep_at=keep_at) as rec:
                result = tracking.run(job.setup, frame_every=job.frame_dt, on_frame=rec, progress=progress)
        return result, rec.still
    renderer = Renderer(job.setup.plant, width=width, height=height, camera=o["camera"])
    renderer.set_shadows(o["shadows"])
    try:
        with Mp4Writer(video_path, (height, width), fps=o["fps"]) as writer:
            rec = tracking.FrameRecorder(writer, renderer, label=job.case.name, speed=job.speed, keep_at=keep_at)
            result = tracking.run(job.setup, frame_every=job.frame_dt, on_frame=rec, progress=progress)
    finally:
        renderer.close()
    return result, rec.still


def _announce(o: dict, job: _Job) -> None:
    """Print what is about to run."""
    case = job.case
    extra = f", plant inertia error {o['inertia_error']:g} (seed {o['seed']})" if o["inertia_error"] else ""
    print(f"tracking {case.name} ({', '.join(case.selected_names)} controlled; {case.duration:g} s maneuver, "
          f"{o['coast']:g} s coast) with {job.plan_path}", flush=True)
    sp = tracking.start_phase(job.setup.options, timestep=job.setup.plant.timestep)
    start = f" ({1 / sp['start_control_dt_s']:g} Hz for the first {sp['start_control_s']:g} s)" if sp["start_control_s"] else ""
    lock = f"lock {1 / o['lock_control_dt']:g} Hz"
    print(f"  {o['mode']}, control {1 / o['control_dt']:g} Hz{start} ({o['hold']} hold), {lock}{extra}",
          flush=True)


def _progress_printer(quiet: bool):
    """The ``progress`` callback: one line per report unless quiet."""

    def progress(info):
        if not quiet:
            print(f"  t = {info['t']:6.1f} / {info['t_end']:.1f} s   wall {info['wall_s']:6.1f} s   "
                  f"|e| = {info['joint_error']:.2e} rad   |u| = {info['torque']:.2f} N m", flush=True)

    return progress


def _write(o: dict, job: _Job, result: tracking.CaseRun, still, *, folder: Path, video_path: Path, t0: float) -> list[Path]:
    """Write the figures, history.npz (and with render the still) into ``folder``; complete the metrics; returns the files."""
    m = result.metrics
    m["wall_total_s"] = time.perf_counter() - t0
    m["plan"] = str(job.plan_path)
    figs = tracking.save_figures(result, folder)
    atomic_savez(folder / "history.npz", **tracking.history_arrays(result.result, result.reference))
    if o["render"]:
        m["video"] = str(video_path)
        m["video_frames"] = result.result.frames
        m["video_fps"] = o["fps"]
        if still is not None:
            from mjdetumble.sim.render import write_png

            figs.append(write_png(folder / "still.png", still))
    return figs


def _simulate_and_write(o: dict, job: _Job, paths: _Paths, *, quiet: bool) -> tuple[dict, list[Path]]:
    """Simulate and write every file: the folder staged and renamed into place whole, files outside it after.

    Returns:
        (the metrics, the written files at their final paths).

    Raises:
        PlantWarning: the simulation became unstable (nothing written; an older folder stays whole).
    """
    t0 = time.perf_counter()
    with paths.out.staged() as stage:
        result, still = _simulate(o, job, video_path=stage.where(paths.video), progress=_progress_printer(quiet))
        figs = [stage.final(f) for f in _write(o, job, result, still, folder=stage.path, video_path=paths.video, t0=t0)]
        stage.write_json(paths.metrics, result.metrics)
    return result.metrics, [paths.metrics, paths.out.path / "history.npz", *figs] + ([paths.video] if o["render"] else [])


def _verdict(value: float, limit: float) -> str:
    return "ok" if value <= limit else "MISSED"


def _summary(m: dict) -> None:
    """Print the run's numbers against the paper's and the issue's targets."""
    err, tr = m["tracking_error_deg_s"], m["transverse_fraction"]
    lim = 10 * _PAPER_ERROR_DEG_S
    print(f"tracking error      {err:.3e} deg/s at t = {m['tracking_error_time_s']:g} s "
          f"(paper {_PAPER_ERROR_DEG_S:g}; target <= {lim:g}: {_verdict(err, lim)})")
    if m["tracking_error_after_2s_deg_s"] is not None:
        print(f"  from t = 2 s on    {m['tracking_error_after_2s_deg_s']:.3e} deg/s (after the soft welds' start-up transient)")
    print(f"final omega_s       {np.round(m['final_omega_s_deg_s'], 7).tolist()} deg/s (plant's principal axes, largest first)")
    print(f"transverse fraction {tr:.3e} at t = {m['sim_time_s']:g} s "
          f"(target <= 1e-3: {_verdict(tr, _TRANSVERSE_TARGET)})")
    print(f"max joint torque    {m['max_joint_torque_nm']:.3f} N m;  weld residual {m['weld_residual_m']:.2e} m, "
          f"{m['weld_residual_rad']:.2e} rad;  momentum drift {m['momentum_drift']:.2e}")
    if m.get("saturation_fraction") is not None:
        worst = max(m["saturation_fraction_per_joint"].items(), key=lambda kv: kv[1])
        print(f"torque saturation   {100 * m['saturation_fraction']:.2f} % of the control periods "
              f"(most: {worst[0]} {100 * worst[1]:.2f} %; limit {max(v or 0 for v in m['torque_limit_nm']):g} N m)")
    print(f"wall {m['wall_total_s']:.1f} s (simulation {m['wall_s']:.1f} s)")


# what the closed loop (jobs.replan.track) takes of the options: it runs the computed-torque tracker without figures
_CLOSED_LOOP_KEYS = ("case", "case_file", "plan", "out", "json", "coast", "coast_dt", "inertia_error", "seed", "control_dt",
                     "lock_control_dt", "hold", "until", "replan_at", "id_window", "sensor_noise", "quiet")


def run(**options) -> int:
    """Track a case's plan in MuJoCo (``scripts/track.py``; the options are its command line's).

    Args:
        **options: ``TrackJob``'s fields (the command line's ``dest`` names; docs/inputs.md), each checked by its
            flag's rule; unknown names are a TypeError.

    Returns:
        0 on success; 2 on options that cannot run, checked before any work (bad values, unwritable
        outputs, a folder holding other files, a plan whose recorded cost is not its own: nothing
        written); 1 if the simulation became unstable (nothing written). Messages go to stderr. The
        output folder is written into a temporary sibling and renamed into place at the end, so an
        interrupted run leaves the older folder whole, or none.
    """
    try:
        job_options = opt.from_kwargs(TrackJob, options)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    o = {f.name: getattr(job_options, f.name) for f in dataclasses.fields(TrackJob)}
    if o["replan"]:
        from mjdetumble.studies.jobs.replan import track as replan_track

        return replan_track(**{k: o[k] for k in _CLOSED_LOOP_KEYS})
    o["render"] = render = o["render"] or o["video"] is not None
    try:
        the_case = case_for(o["case"], o["case_file"])
        paths = _paths(the_case, o["out"], o["json"], o["video"], render)
        job = _job(o, the_case)
    except (CaseError, PlanError, tracking.TrackingError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    _announce(o, job)
    try:
        metrics, written = _simulate_and_write(o, job, paths, quiet=o["quiet"])
    except PlantWarning as exc:
        hint = " (the PD servos' damping can exceed RK4's explicit stability limit)" if o["mode"] == "pd" else ""
        print(f"error: the simulation became unstable{hint}, nothing written: {exc}", file=sys.stderr)
        return 1
    _summary(metrics)
    print("wrote " + ", ".join(str(f) for f in written))
    return 0
