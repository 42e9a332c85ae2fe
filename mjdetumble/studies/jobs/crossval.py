"""The cross-validation job (``scripts/crossval.py``): the report, its figure and the printed verdicts."""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import CaseError, case_for
from mjdetumble.model.params import load_model
from mjdetumble.sim.mjcf import TIMESTEP
from mjdetumble.studies.crossval import crossval_report, plot_report
from mjdetumble.studies.jobs.options import CaseFlags
from mjdetumble.studies.jobs.run_checks import InputError, parse_given, refuse_given
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.outputs import OutputFolder
from mjdetumble.util.timing import whole_steps

SECONDS_MAX = 3600.0  # (Seconds) the case schema's longest maneuver
DT_MAX = 0.1  # (Seconds) [choice] the comparison samples MuJoCo at dt: ten samples a second at the least
BANDWIDTH_MAX = 100.0  # (rad/s) bandwidth x dt must stay small for RK4: 100 rad/s x 5 ms = 0.5 already


@dataclasses.dataclass(frozen=True)
class CrossvalJob(CaseFlags):
    """The options of ``scripts/crossval.py`` and ``run``."""

    json: Path = opt.option(Path("out/crossval/report.json"), "report path", kind="out_file")
    out: Path = opt.option(Path("out/crossval"), "folder of the figure crossval.png", kind="out_dir")
    seconds: float = opt.option(60.0, "length of the torque-law run, a multiple of --dt", unit="s", low=0, low_open=True,
                                high=SECONDS_MAX, why="the case schema's longest maneuver")
    open_loop_seconds: float = opt.option(10.0, "length of the open-loop run, a multiple of --dt (0: skip)", unit="s", low=0,
                                          high=SECONDS_MAX, why="the case schema's longest maneuver")
    states: int = opt.option(20, "random states of the static comparison", kind="int", low=0, low_open=True, high=10_000,
                             why="[choice] a state costs about 0.1 s")
    seed: int = opt.option(0, "random seed of the static comparison", kind="seed")
    dt: float = opt.option(0.005, "analytic RK4 step and sampling period, a multiple of the plant timestep", unit="s", low=0,
                           low_open=True, high=DT_MAX, why="[choice] ten samples a second at the least")
    bandwidth: float = opt.option(4.0, "torque-law bandwidth (0: open loop)", unit="rad/s", low=0, high=BANDWIDTH_MAX,
                                  why="bandwidth x dt must stay small for RK4")
    no_figure: bool = opt.option(False, "skip the PNG", kind="bool")


OPTIONS = CrossvalJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/crossval.py``: parse, refuse flags that cannot apply together, run."""
    ap = opt.parser(CrossvalJob, description)
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, ("out",), allowed=not args.no_figure, why="the figure's folder, given with --no-figure")
    return run(**vars(args))


def command(options: CrossvalJob) -> str:
    """The command line of these options: ``python scripts/crossval.py`` plus every option off its default."""
    return opt.command_line("scripts/crossval.py", options)


def check_options(o: CrossvalJob) -> None:
    """The numbers of a cross-validation run (direct calls too): a run that would check nothing is refused.

    ``states`` >= 1 (0 states compare nothing); ``dt`` a whole number of plant timesteps (MuJoCo is
    sampled at it); ``seconds`` and a non-zero ``open_loop_seconds`` whole numbers of ``dt`` (the
    runs take that many RK4 steps).

    Raises:
        InputError: naming the option and the rule.
    """
    whole_steps(o.dt, TIMESTEP, "--dt", error=InputError)
    whole_steps(o.seconds, o.dt, "--seconds", step_name="--dt", error=InputError)
    if o.open_loop_seconds > 0:
        whole_steps(o.open_loop_seconds, o.dt, "--open-loop-seconds", step_name="--dt", error=InputError)


def _outputs(json, out, no_figure: bool) -> tuple[Path, OutputFolder | None]:
    """The report path and the figure's folder, checked before any work.

    A figure folder holding nothing but this run's files (``crossval.png``, the report) is staged and replaced whole;
    a shared one (``docs/figures``) only gets its ``crossval.png`` (and the report, if inside) replaced.

    Raises:
        OutputError: a folder where a file is expected (or the reverse), or a parent that cannot be created.
    """
    folder = None if no_figure else OutputFolder.checked(out, ("crossval.png",), extra=(("--json", json),), shared=True)
    return Path(json), folder


def _write(report: dict, series: dict, json_path: Path, folder: OutputFolder | None) -> None:
    """Write the report and the figure, each atomically (``_outputs``)."""
    if folder is None:
        atomic_write_json(json_path, report)
    else:
        with folder.staged() as stage:
            plot_report(report, series, stage.path / "crossval.png")
            stage.write_json(json_path, report)
    print(f"wrote {json_path}")
    if folder is not None:
        print(f"wrote {folder.path / 'crossval.png'}")


def run(**options) -> int:
    """Cross-validate the analytic model against MuJoCo: write the JSON report and ``<out>/crossval.png``.

    Args:
        **options: ``CrossvalJob``'s fields (docs/inputs.md, "Command-line options"), each checked by its flag's rule;
            unknown names are a TypeError.

    Returns:
        The exit code: 0 when every bound holds, 3 when one fails (the report is written), 2 for an unknown or
        invalid case or an option
        that cannot run (checked before any work, see ``check_options``; an unwritable report or figure folder).
    """
    try:
        o = opt.from_kwargs(CrossvalJob, options)
        check_options(o)
        json_path, folder = _outputs(o.json, o.out, o.no_figure)
        the_case = case_for(o.case, o.case_file)
    except (CaseError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    model = load_model()
    state = initial_state(model, the_case)
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", flush=True)

    report, series = crossval_report(
        model, the_case, state, seconds=o.seconds, open_loop_seconds=o.open_loop_seconds, n_states=o.states, seed=o.seed,
        dt=o.dt, bandwidth=o.bandwidth, progress=say,
    )
    report["wall_s"] = time.perf_counter() - t0
    report["command"] = command(o)
    _write(report, series, json_path, folder)
    print_verdicts(report)
    return 0 if report["all_passed"] else 3  # util.exits.MISSED: written, and it says which checks failed


def print_verdicts(report: dict) -> None:
    """Print each bound's value and verdict, the closure conditioning and the open-loop run's story."""
    for key, ok in report["passed"].items():
        print(f"  {key:26s} {report[key]:.3e}  (bound {report['bounds'][key]:.1e})  {'ok' if ok else 'FAIL'}")
    run_ = report["torque_run"]
    print(f"  closure sigma_min met      {report['closure_sigma_min']:.3e} (initial {run_['closure_sigma_initial']:.3e})")
    if report["open_loop"] is not None:
        ol = report["open_loop"]
        print(
            f"  open loop ({ol['seconds']:g} s): joint angles within 0.5 mrad for {ol['agreement_s']:.2f} s, "
            f"max err {ol['joint_angle_err_rad']:.2e} rad ({ol['stiff_weld_joint_angle_err_rad']:.2e} with 4x stiffer welds); "
            f"sensitivity {ol['amplification_s']:.2e} rad per rad/s"
        )
