"""The closed-loop jobs (issue 19): ``track.py --replan`` and ``replan.py`` (the figure).

``track`` runs one closed-loop trial and writes ``metrics.json`` (``replan.replan_metrics``) and
``history.npz`` (t, omega_world), the folder staged whole; ``run`` (``scripts/replan.py``) draws the open-
against closed-loop figure of finished sweeps. The closed-loop sweep (``robustness.py --replan``) is the
robustness job's, with ``replan`` set (``jobs.robustness``).
"""

from __future__ import annotations

import dataclasses
import json as jsonlib
import sys
from pathlib import Path
from typing import Iterable

import numpy as np

from mjdetumble.control.sensors import sensor_noise as noise_model
from mjdetumble.model.cases import CaseError, case_for
from mjdetumble.model.params import load_model
from mjdetumble.planning.plan_file import PlanError
from mjdetumble.planning.problem import resolve_plan
from mjdetumble.studies import tracking
from mjdetumble.studies.replan.figures import open_vs_closed
from mjdetumble.studies.replan.options import ReplanOptions
from mjdetumble.studies.replan.trial import plan_family, run_trial
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_savez
from mjdetumble.util.flags import read_text
from mjdetumble.util.outputs import OutputFolder


def _case_and_plan(case, case_file, plan):
    """(case, model, plan, plan path), the plan checked against the case and model (its own family)."""
    the_case = case_for(case, case_file)
    model = load_model()
    # the plan runs in the family it was made in (replan.plan_family), so the case's family is not imposed
    the_plan, path = resolve_plan(the_case, model, plan, case_file=case_file, family=None)
    return the_case, model, the_plan, path


def replan_options(*, replan_at: Iterable[float], id_window: float | None, sensor_noise, noise_seed: int = 0) -> ReplanOptions:
    """The closed loop's options from the command-line values (``sensor_noise``: "none", "typical" or a factor)."""
    return ReplanOptions(replan_at=tuple(float(t) for t in replan_at), id_window=id_window,
                            sensor_noise=noise_model(sensor_noise), noise_seed=int(noise_seed))


def _print_record(rec: dict) -> None:
    """A closed-loop run's numbers."""
    f = lambda v: "-" if v is None else f"{v:.3e}"  # noqa: E731
    print(f"transverse fraction {f(rec['transverse_fraction'])} at the end, {f(rec['transverse_fraction_tf'])} at tf "
          f"(open loop, first-order at tf: {f(rec['open_loop_predicted_transverse_fraction_tf'])}; re-planned, first-order "
          f"on the true plant: {f(rec['predicted_transverse_fraction_tf'])})")
    print(f"locked inertia at tf vs MuJoCo: identified {f(rec['id_locked_inertia_error_tf'])} "
          f"(max axis {f(rec['id_axis_angle_deg_tf'])} deg), nominal {f(rec['nominal_locked_inertia_error_tf'])} "
          f"(max axis {f(rec['nominal_axis_angle_deg_tf'])} deg)")
    for s in rec["switches"]:
        print(f"re-plan at {s['t_s']:g} s: {s['samples']} samples, rank {s['rank']}, J {s['planned_cost']:.2e} "
              f"({s['attempts']}, {s['rollouts']} rollouts), wall {s['wall_s']:.2f} s, torque step {s['torque_step_nm']:.3f} N m")
    print(f"max joint torque {rec['max_joint_torque_nm']:.3f} N m; "
          f"joint tracking error {rec['joint_tracking_error_rad']:.2e} rad; "
          f"momentum drift {rec['momentum_drift']:.2e}; wall {rec['wall_s']:.1f} s")


def track(*, case, case_file, plan, out, json, coast, coast_dt, inertia_error: float, seed: int, control_dt: float,
          lock_control_dt: float, hold: str, until: float | None, replan_at: Iterable[float], id_window: float | None,
          sensor_noise: str | None, quiet: bool) -> int:
    """One closed-loop run (``track.py --replan``): the plant of ``inertia_error`` and ``seed`` (the open-loop run's).

    The options are ``jobs.track.TrackJob``'s (checked there; their defaults and bounds are declared there).

    Writes <out>/metrics.json (or ``json``) and <out>/history.npz; out defaults to out/<case>_replan.

    Returns:
        0 done, 2 options that cannot run (nothing written), 1 the run failed (nothing written).
    """
    try:
        the_case, model, the_plan, path = _case_and_plan(case, case_file, plan)
        options = replan_options(replan_at=replan_at, id_window=id_window, sensor_noise=sensor_noise, noise_seed=seed)
        options.check(duration=the_case.duration)
        track_opts = tracking.TrackOptions(control_dt=control_dt, lock_control_dt=lock_control_dt, coast=coast,
                                           coast_dt=coast_dt, hold=hold, stop_time=until)
        track_opts.validate()
        folder = OutputFolder.checked(out if out else Path("out") / f"{the_case.name}_replan", ("metrics.json", "history.npz"),
                                      extra=(("--json", json),) if json else ())
    except (CaseError, PlanError, tracking.TrackingError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"closed-loop tracking of {the_case.name} ({path}): plant inertia error {inertia_error:g} (seed {seed}); "
          f"re-plan at {', '.join(f'{t:g}' for t in options.replan_at)} s; sensors {sensor_noise or 'exact'}", flush=True)
    fam = plan_family(model, the_case, the_plan)
    rec = run_trial(the_case, the_plan, model=model, error=inertia_error, trial=0, seed=0, options=options,
                       track=track_opts, history=True, family=fam, plant_seed=seed)
    if rec["status"] != "ok":
        print(f"error: the closed-loop run failed, nothing written: {rec['message']}", file=sys.stderr)
        return 1
    hist = rec.pop("history")
    rec.update(case=the_case.name, plan=str(path), replan=options.to_json(), tf_s=the_case.duration)
    metrics = Path(json) if json else folder.path / "metrics.json"
    with folder.staged() as stage:  # replaced whole: an interrupted run leaves the older folder, or none
        atomic_savez(stage.path / "history.npz", t=np.asarray(hist["t"]), omega_world=np.asarray(hist["omega_world"]))
        stage.write_json(metrics, rec)
    out_dir = folder.path
    _print_record(rec)
    print(f"wrote {metrics}, {out_dir / 'history.npz'}")
    return 0


@dataclasses.dataclass(frozen=True)
class ReplanFigureJob:
    """The options of ``scripts/replan.py`` and ``run``."""

    closed: tuple = opt.option(None, "closed-loop results (one panel per case; required)", kind="in_file", nargs="+",
                               distinct=True)
    open: tuple | None = opt.option(None, "open-loop results of the same cases and seed", kind="in_file", nargs="+",
                                     distinct=True)
    out: Path = opt.option(Path("open_vs_closed.png"), "the PNG", kind="out_file")


OPTIONS = ReplanFigureJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/replan.py``: parse and draw."""
    ap = opt.parser(ReplanFigureJob, description)
    args = ap.parse_args(argv)
    if not args.closed:
        ap.error("the following arguments are required: --closed")
    return run(**vars(args))


def _result(path, option: str, *, closed: bool) -> dict:
    """A robustness result read for the figure: a sweep's file (checked), closed loop (``closed``) or open loop.

    Raises:
        ValueError: not a robustness result, or one of the other loop (the message names the option and file).
    """
    from mjdetumble.studies.robustness import FORMAT
    from mjdetumble.studies.robustness.report import check_result

    text = read_text(path, f"{option} file", max_bytes=None)
    try:
        res = check_result(jsonlib.loads(text), f"{option} {path}", fmt=FORMAT)
    except jsonlib.JSONDecodeError as exc:
        raise ValueError(f"{option} {path}: not a JSON result file ({exc})") from None
    if ("replan" in res) != closed:
        kind = "an open-loop" if closed else "a closed-loop"
        raise ValueError(f"{option} {path}: {kind} result (robustness.py{'' if closed else ' --replan'} writes those); "
                         f"{option} takes {'closed' if closed else 'open'}-loop results")
    return res


def run(**options) -> int:
    """Draw the open- against closed-loop figure of finished sweeps (``scripts/replan.py``).

    Args:
        **options: ``ReplanFigureJob``'s fields: ``closed``, the closed-loop results (``robustness.py --replan``; those
            of one case are one panel); ``open``, open-loop results (matched to the panels by case; a case without one
            shows the first-order open-loop prediction stored with each closed-loop trial); ``out``, the PNG.

    Returns:
        0 done, 2 unreadable inputs.
    """
    try:
        o = opt.from_kwargs(ReplanFigureJob, options)
        if not o.closed:
            raise ValueError("--closed: give at least one closed-loop result")
        cl = [_result(p, "--closed", closed=True) for p in o.closed]
        ol = [_result(p, "--open", closed=False) for p in (o.open or [])]
        cases = [r["case"] for r in ol]
        twice = sorted({c for c in cases if cases.count(c) > 1})
        if twice:
            raise ValueError(f"--open: one open-loop result per case, got {cases.count(twice[0])} of {twice[0]} (one would be "
                             "dropped)")
        stray = sorted(set(cases) - {r["case"] for r in cl})
        if stray:
            raise ValueError(f"--open: a result of {stray[0]}, a case no --closed result has (it would not be drawn)")
        if Path(o.out).suffix.lower() != ".png":
            raise ValueError(f"--out: the figure is written as PNG: name it {Path(o.out).with_suffix('.png').name}")
    except (OSError, UnicodeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    merged: dict[str, dict] = {}  # results of one case (other levels, the same seed) become one panel
    for c in cl:
        m = merged.setdefault(c["case"], {**c, "records": [], "errors": []})
        m["records"] = m["records"] + c["records"]
        m["errors"] = sorted(set(m["errors"]) | set(c["errors"]))
        m["trials"] = max(m["trials"], c["trials"])
    opens = {o["case"]: o for o in ol}
    pairs = [(m, opens.get(name)) for name, m in merged.items()]
    print(f"wrote {open_vs_closed(pairs, o.out)}")
    return 0
