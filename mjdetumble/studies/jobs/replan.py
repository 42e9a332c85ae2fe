"""The closed-loop jobs (issue 19): ``track.py --replan``, ``robustness.py --replan`` and ``replan.py`` (the figure).

``track`` runs one closed-loop trial and writes ``metrics.json`` (``replan.replan_metrics``) and
``history.npz`` (t, omega_world); ``sweep`` runs the robustness study's plants in closed loop and writes
``robustness.json`` (the open-loop sweep's format: ``summary[level]["transverse_fraction"]`` with
median, p95 and max) and ``open_vs_closed.png``; ``run`` (``scripts/replan.py``) draws the open- against
closed-loop figure of finished sweeps.
"""

from __future__ import annotations

import json as jsonlib
import sys
import time
from pathlib import Path
from typing import Iterable

import numpy as np

from mjdetumble.control.sensors import sensor_noise as noise_model
from mjdetumble.model.cases import CaseError, load_case
from mjdetumble.model.params import load_model
from mjdetumble.planning.problem import PlanError, load_plan, plan_path_for
from mjdetumble.studies import replan as RP
from mjdetumble.studies import tracking
from mjdetumble.studies.replan.figures import open_vs_closed
from mjdetumble.studies.replan.sweep import sweep as replan_sweep
from mjdetumble.studies.robustness import RobustnessError, Runner, check_levels
from mjdetumble.util.atomic import atomic_savez, atomic_write_json

DEFAULT_REPLAN_AT = RP.ReplanOptions().replan_at  # s
_T = tracking.TrackOptions()  # the tracker's defaults


def add_replan_arguments(parser, *, sweep: bool = True) -> None:
    """The closed loop's command-line options (``--replan``, ``--replan-at``, ``--id-window``, ``--sensor-noise``).

    Args:
        parser: an argparse parser (``track.py`` or ``robustness.py``).
        sweep: whether the parser is the sweep's (only the help text differs).
    """
    from mjdetumble.util import flags

    g = parser.add_argument_group("closed loop (issue 19, docs/replanning.md)")
    what = "every plant" if sweep else "the plant"
    g.add_argument("--replan", action="store_true",
                   help=f"identify {what}'s inertia from the motion and re-plan the rest of the maneuver on it")
    g.add_argument("--replan-at", type=flags.positive_float, nargs="+", default=list(DEFAULT_REPLAN_AT), metavar="T",
                   help=f"re-plan times, s (default {' '.join(f'{t:g}' for t in DEFAULT_REPLAN_AT)})")
    g.add_argument("--id-window", type=flags.positive_float, metavar="S",
                   help="seconds of samples each identification fits (default: all since capture)")
    g.add_argument("--sensor-noise", metavar="LEVEL",
                   help="sensor noise: none (default), typical (control.sensors.TYPICAL) or a factor on typical")


def _case_and_plan(case, case_file, plan):
    """(case, model, plan, plan path), the plan checked against the case and model (its own family)."""
    the_case = load_case(Path(case_file) if case_file else case)
    path = plan_path_for(the_case.name, plan, case_file)
    model = load_model()
    # the plan runs in the family it was made in (replan.plan_family), so the case's family is not imposed
    the_plan = load_plan(path, case=the_case, model=model, family=None)
    return the_case, model, the_plan, path


def replan_options(*, replan_at: Iterable[float], id_window: float | None, sensor_noise, noise_seed: int = 0) -> RP.ReplanOptions:
    """The closed loop's options from the command-line values (``sensor_noise``: "none", "typical" or a factor)."""
    return RP.ReplanOptions(replan_at=tuple(float(t) for t in replan_at), id_window=id_window,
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


def track(*, case="1", case_file=None, plan=None, out=None, json=None, coast=_T.coast, coast_dt=_T.coast_dt,
          inertia_error: float = 0.0, seed: int = 0, control_dt: float = _T.control_dt,
          lock_control_dt: float = _T.lock_control_dt, hold: str = _T.hold,
          until: float | None = None, replan_at: Iterable[float] = DEFAULT_REPLAN_AT, id_window: float | None = None,
          sensor_noise: str | None = None, quiet: bool = False) -> int:
    """One closed-loop run (``track.py --replan``): the plant of ``inertia_error`` and ``seed`` (the open-loop run's).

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
    except (CaseError, PlanError, tracking.TrackingError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out_dir = Path(out) if out else Path("out") / f"{the_case.name}_replan"
    print(f"closed-loop tracking of {the_case.name} ({path}): plant inertia error {inertia_error:g} (seed {seed}); "
          f"re-plan at {', '.join(f'{t:g}' for t in options.replan_at)} s; sensors {sensor_noise or 'exact'}", flush=True)
    fam = RP.plan_family(model, the_case, the_plan)
    rec = RP.run_trial(the_case, the_plan, model=model, error=inertia_error, trial=0, seed=0, options=options,
                       track=track_opts, history=True, family=fam, plant_seed=seed)
    if rec["status"] != "ok":
        print(f"error: the closed-loop run failed, nothing written: {rec['message']}", file=sys.stderr)
        return 1
    hist = rec.pop("history")
    rec.update(case=the_case.name, plan=str(path), replan=options.to_json(), tf_s=the_case.duration)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics = Path(json) if json else out_dir / "metrics.json"
    atomic_write_json(metrics, rec)
    atomic_savez(out_dir / "history.npz", t=np.asarray(hist["t"]), omega_world=np.asarray(hist["omega_world"]))
    _print_record(rec)
    print(f"wrote {metrics}, {out_dir / 'history.npz'}")
    return 0


def sweep(*, case="1", case_file=None, plan=None, error=(0.01, 0.03), trials: int = 20, seed: int = 0,
          workers: int | None = None, scheduler: str | None = None, out=None, json=None,
          coast: float = _T.coast, coast_dt: float | None = _T.coast_dt, until: float | None = None,
          replan_at: Iterable[float] = DEFAULT_REPLAN_AT, id_window: float | None = None, sensor_noise: str | None = None,
          quiet: bool = False) -> int:
    """The closed-loop sweep (``robustness.py --replan``): the open-loop sweep's plants and seeds, identified and re-planned.

    Writes <out>/robustness.json (or ``json``) and <out>/open_vs_closed.png; out defaults to
    out/robustness/<case>_replan (the open-loop sweep's folder is out/robustness/<case>).

    Returns:
        0 done, 2 options that cannot run (nothing written), 130 interrupted (nothing written).
    """
    try:
        errors = check_levels(error)
        the_case, model, the_plan, path = _case_and_plan(case, case_file, plan)
        options = replan_options(replan_at=replan_at, id_window=id_window, sensor_noise=sensor_noise)
        options.check(duration=the_case.duration)
        track_opts = tracking.TrackOptions(coast=coast, coast_dt=coast_dt, stop_time=until)
        track_opts.validate()
        runner = Runner(workers=workers, scheduler=scheduler)
    except (CaseError, PlanError, tracking.TrackingError, RobustnessError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out_dir = Path(out) if out else Path("out") / "robustness" / f"{the_case.name}_replan"
    print(f"closed-loop robustness of {the_case.name} ({path}): {trials} trials at inertia error "
          f"{', '.join(f'{100 * e:g}%' for e in errors)}, seed {seed}; re-plan at "
          f"{', '.join(f'{t:g}' for t in options.replan_at)} s; sensors {sensor_noise or 'exact'}", flush=True)
    t0 = time.perf_counter()

    def progress(info):
        if quiet or "status" not in info:
            return
        tr = info["transverse_fraction"]
        print(f"  {100 * info['error']:g}% #{info['trial']}: {'FAILED ' + info['message'] if tr is None else f'{tr:.2e}'} "
              f"(re-plan {info['replan_wall_s'] or 0:.2f} s; {time.perf_counter() - t0:.0f} s so far)", flush=True)

    try:
        res = replan_sweep(the_case, the_plan, model=model, errors=errors, trials=trials, seed=seed, options=options,
                           track=track_opts, runner=runner, progress=progress)
    except KeyboardInterrupt:
        print("interrupted: nothing written", file=sys.stderr)
        return 130
    res.update(plan=str(path), tf_s=the_case.duration, t_end_s=min(the_case.duration + coast, until or np.inf))
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = Path(json) if json else out_dir / "robustness.json"
    atomic_write_json(json_path, res)
    fig = open_vs_closed([(res, None)], out_dir / "open_vs_closed.png")
    print_summary(res)
    print(f"wrote {json_path}, {fig}")
    return 0


def print_summary(res: dict) -> None:
    """The per-level table of a closed-loop result."""
    print(f"\n{'level':>6s} {'ok':>7s} {'median':>9s} {'p95':>9s} {'max':>9s}   {'open loop p95 (1st order)':>25s} "
          f"{'id error p95':>12s} {'re-plan max s':>13s}")
    for e in res["errors"]:
        s = res["summary"][f"{e:g}"]
        tr, ol = s["transverse_fraction"], s["open_loop_predicted_transverse_fraction_tf"]
        g = lambda v: f"{v:9.2e}" if v is not None else f"{'-':>9s}"  # noqa: E731
        print(f"{100 * e:5g}% {s['ok']:3d}/{s['trials']:<3d} {g(tr['median'])} {g(tr['p95'])} {g(tr['max'])}   "
              f"{g(ol['p95']):>25s} "
              f"{g(s['id_locked_inertia_error_tf']['p95']):>12s} {g(s['replan_wall_s']['max']):>13s}")


def run(*, closed: list[str | Path], open: list[str | Path] | None = None, out: str | Path = "open_vs_closed.png") -> int:  # noqa: A002
    """Draw the open- against closed-loop figure of finished sweeps (``scripts/replan.py``).

    Args:
        closed: closed-loop results (``robustness.py --replan``); those of one case are one panel.
        open: open-loop results (matched to the panels by case; a case without one shows the
            first-order open-loop prediction stored with each closed-loop trial).
        out: the PNG.

    Returns:
        0 done, 2 unreadable inputs.
    """
    try:
        cl = [jsonlib.loads(Path(p).read_text()) for p in closed]
        ol = [jsonlib.loads(Path(p).read_text()) for p in (open or [])]
    except (OSError, ValueError) as exc:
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
    print(f"wrote {open_vs_closed(pairs, Path(out))}")
    return 0
