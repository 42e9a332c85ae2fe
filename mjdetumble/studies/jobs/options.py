"""The jobs' command-line options, each declared once (issue 26): groups the jobs share, composed per job.

A job's options are one frozen dataclass built from these groups (``TrackJob`` in ``jobs.track``); its
parser, the check of ``run(**kw)`` and the docs table (docs/options.md) come from that declaration
(``util.options``). Every number has a bound with its reason; values come from the library's own
defaults (``tracking.TrackOptions``, ``replan.options``), never repeated here.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from mjdetumble.model.cases import CASE_SCHEMA, LIMITS_SCHEMA, CaseName
from mjdetumble.planning.capture import BUDGET_MAX_S, CaptureOptions
from mjdetumble.planning.optimizers.defaults import CLI_MAX_ITER, RestartOptions
from mjdetumble.studies.jobs.run_checks import below_one
from mjdetumble.studies.replan.options import REPLAN_AT
from mjdetumble.studies.tracking.options import MODES, PAPER_COAST_DT, TrackOptions
from mjdetumble.util.options import cores, option

_T = TrackOptions()
_R = RestartOptions()
DURATION = CASE_SCHEMA.field("duration")
# (Seconds) the longest coast: the case schema's longest maneuver. With the joints locked the system turns as one
# rigid body, so a longer coast only accumulates integration drift (and at 2 ms an hour is 1.8e6 plant steps)
COAST_MAX = DURATION.high
COAST_DT_MAX = 0.01  # (Seconds) at 5 ms MuJoCo's welds already soften 6x (docs/tracking.md, "The coast step")
CONTROL_DT_MAX = 1.0  # (Seconds) [choice] one update a second: Case 2's capture transient (0 -> 245 N m) lasts 0.3 s
FPS_MAX = 120.0  # [choice] frames per second no screen shows
ITER_MAX = 100_000  # [choice] Gauss-Newton ends its attempts in 5-80 iterations; PSO's paper budget is 200
RESTARTS_MAX = 1000  # [choice] a Case 2 attempt costs 1-5 s: a thousand are about an hour
TORQUE_MAX = LIMITS_SCHEMA.field("joint_torque_nm").high  # N m, the case schema's joint-torque bound
CLIP_MAX = 600.0  # (Seconds) ten minutes of video: 18,000 frames at 30 fps, about 9 minutes of rendering at 29 ms a frame


@dataclasses.dataclass(frozen=True)
class CaseFlags:
    """Which case: a packaged one or a case file (mutually exclusive)."""

    case: str = option("1", "packaged case name or number", kind="text", parse=CaseName, exclusive="case")
    case_file: Path | None = option(None, "a case TOML file instead of a packaged case (needs --plan where no plan is "
                                    "shipped)", kind="text", parse=Path, exclusive="case")


@dataclasses.dataclass(frozen=True)
class CoastFlags:
    """How long a tracking run goes on after tf, and at which step."""

    coast: float = option(_T.coast, "seconds simulated after tf, joints locked", unit="s", low=0, high=COAST_MAX,
                          why="an hour: the locked system turns as one rigid body, a longer coast adds only drift")
    coast_dt: float = option(_T.coast_dt, f"longest plant timestep of the locked coast ({PAPER_COAST_DT:g}: the plant's "
                             "own, as the reproduction runs; --mode pd always coasts at the plant's own; docs/tracking.md, "
                             "'The coast step')", unit="s", low=0, low_open=True, high=COAST_DT_MAX,
                             why="at 5 ms MuJoCo's welds already soften 6x")
    until: float | None = option(None, "stop the simulation at this time (a preview; results cover what ran)", unit="s",
                                 low=0, low_open=True, high=DURATION.high + COAST_MAX,
                                 why="the longest maneuver plus the longest coast")


@dataclasses.dataclass(frozen=True)
class PlantFlags:
    """The plant's inertia perturbation (paper section 4.3)."""

    inertia_error: float = option(0.0, "perturb the PLANT's masses and inertias by up to this relative error, e.g. 0.03; "
                                  "planner and controller keep the nominal model", parse=below_one,
                                  low=0, high=1, high_open=True)
    seed: int = option(0, "seed of the inertia perturbation (needs --inertia-error)", kind="seed")


@dataclasses.dataclass(frozen=True)
class ControlFlags:
    """The tracker: its law and its rates."""

    mode: str = option(_T.mode, "computed_torque: the paper's law; pd: MuJoCo position servos, gains x joint inertia, "
                       "no model", kind="choice", choices=MODES)
    control_dt: float = option(_T.control_dt, "control period of the maneuver", unit="s", low=0, low_open=True,
                               high=CONTROL_DT_MAX, why="Case 2's capture transient lasts 0.3 s")
    lock_control_dt: float = option(_T.lock_control_dt, "control period of the lock after tf", unit="s", low=0,
                                    low_open=True, high=CONTROL_DT_MAX, why="[choice] one update a second")
    hold: str = option(_T.hold, "torque held between updates: predictive (extrapolated to mid-period) or zoh (as "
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

    render: bool = option(False, "also render a captioned time-lapse MP4 and a still (MUJOCO_GL=egl)", kind="bool")
    video: Path | None = option(None, "MP4 path (default <out>/track.mp4; implies --render)", kind="out_file")
    camera: str = option("overview", "camera for --render: overview, side or top", kind="text")
    shadows: bool = option(False, "render shadows (about 3x slower per frame on CPU)", kind="bool")
    size: str = option("640x480", "video frame size WxH, pixels, at most 1280x720", kind="text", parse=size_flag)
    fps: float = option(30.0, "video frames per second", low=0, low_open=True, high=FPS_MAX, why="[choice] no screen shows more")
    clip_seconds: float = option(12.0, "about how long the time-lapse lasts", unit="s", low=0, low_open=True, high=CLIP_MAX,
                                 why="ten minutes: about 9 minutes of rendering")


_LOOP = "closed loop (issue 19, docs/replanning.md)"


@dataclasses.dataclass(frozen=True)
class ClosedLoopFlags:
    """The closed loop: identification and re-plans (``replan.ReplanOptions``)."""

    replan: bool = option(False, "identify the plant's inertia (in a sweep: every plant's) from the motion and re-plan the rest "
                          "of the maneuver on it",
                          kind="bool", group=_LOOP)
    replan_at: tuple = option(REPLAN_AT, "re-plan times", unit="s", low=0, low_open=True, high=DURATION.high,
                              why="inside the maneuver", nargs="+", metavar="T", group=_LOOP)
    id_window: float | None = option(None, "seconds of samples each identification fits (default: all since capture)",
                                     unit="s", low=0, low_open=True, high=DURATION.high, why="inside the maneuver",
                                     metavar="S", group=_LOOP)
    sensor_noise: str | None = option(None, "sensor noise: none (default), typical (control.sensors.TYPICAL) or a factor "
                                      "on typical", kind="text", metavar="LEVEL", group=_LOOP)


_PLANNER = "Gauss-Newton restarts (planning.optimizers.defaults.RestartOptions)"


@dataclasses.dataclass(frozen=True)
class RestartFlags:
    """The Gauss-Newton planner's budget: iterations per attempt and attempts per start pool."""

    max_iter: int | None = option(None, f"iteration budget of each attempt (default: gn {CLI_MAX_ITER['gn']} per attempt, "
                                  f"pso {CLI_MAX_ITER['pso']})", kind="int", low=0, low_open=True, high=ITER_MAX,
                                  why="attempts end in 5-80 iterations", group=_PLANNER)
    restarts: int = option(_R.restarts, "gn: attempts from the local start pool", kind="int", low=0, high=RESTARTS_MAX,
                           why="a thousand attempts are about an hour", group=_PLANNER)
    wide_restarts: int = option(_R.wide_restarts, "gn: then attempts from a pool over the central 30% of the box",
                                kind="int", low=0, high=RESTARTS_MAX, why="a thousand attempts are about an hour",
                                group=_PLANNER)
    global_restarts: int = option(_R.global_restarts, "gn: then attempts from a uniform pool over the box", kind="int",
                                  low=0, high=RESTARTS_MAX, why="a thousand attempts are about an hour", group=_PLANNER)


@dataclasses.dataclass(frozen=True)
class RunnerFlags:
    """Where a batch study's trials run: local processes or a Dask cluster (``studies.robustness.Runner``)."""

    workers: int | None = option(None, f"local worker processes (default: the cores, here {cores()}; 1 runs in this "
                                 "process)", kind="int", low=0, low_open=True, high=1024, why="[choice]", exclusive="where")
    scheduler: str | None = option(None, "run on a Dask distributed cluster, e.g. tcp://host:8786 (workers: dask worker "
                                   "ADDRESS --nthreads 1, same checkout installed)", kind="text", metavar="ADDRESS",
                                   exclusive="where")


@dataclasses.dataclass(frozen=True)
class CaptureFlags:
    """The auto start's search (``planning.capture``)."""

    budget: float = option(CaptureOptions.budget_s, "auto start: wall time of a capture's whole search (then 'no plan: "
                           "time budget')", unit="s", low=0, low_open=True, high=BUDGET_MAX_S,
                           why="an hour per capture is a unit typo, not a search")
