"""Job of scripts/plan_suite.py: the capture suite (``studies.capture_suite``), its result file and its table."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import CaseError, packaged_cases
from mjdetumble.model.params import load_model
from mjdetumble.planning.capture import CaptureOptions
from mjdetumble.studies.capture_suite import SUITE_FORMAT, run_suite
from mjdetumble.studies.jobs.plan import budget_flag
from mjdetumble.studies.jobs.run_checks import InputError, check_value
from mjdetumble.studies.robustness.draws import RobustnessError
from mjdetumble.studies.robustness.runner import Runner
from mjdetumble.util import flags
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.outputs import staged_folder

RESULT = "suite.json"


def default_out(seed: int) -> Path:
    """The default output folder: out/capture_suite/s<seed>."""
    return Path("out") / "capture_suite" / f"s{seed}"


def _check_out(out: Path) -> None:
    """The folder must be new, empty, or a previous suite's (it is replaced whole)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        try:
            ok = json.loads((out / RESULT).read_text()).get("format") == SUITE_FORMAT
        except (OSError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"--out: {out} holds files that are not a capture suite's (no {RESULT}); it would be "
                             "replaced whole: choose another folder")


def run(*, seed: int = 0, n: int = 48, cases: tuple[str, ...] = ("case1", "case2"), track: int = 0,
        workers: int | None = None, scheduler: str | None = None, out: str | Path | None = None,
        budget: float = CaptureOptions.budget_s, quiet: bool = False) -> int:
    """Draw, plan (and track) a capture suite; write ``<out>/suite.json`` with captures/, plans/ and track/.

    Args:
        seed: the suite's seed (the captures' and the planner's).
        n: captures, split evenly over ``cases``.
        cases: packaged cases to draw from.
        track: how many of the planned captures to track in MuJoCo (the first ones).
        workers: local worker processes (default: the cores; 1 runs in this process).
        scheduler: a Dask scheduler address instead of local workers.
        out: output folder (default out/capture_suite/s<seed>), replaced whole.
        budget: each capture's search time, s.
        quiet: no progress lines.

    Returns:
        0 when the suite ran (whatever it planned), 2 for options that cannot run (nothing written).
    """
    try:
        seed = check_value("--seed", seed, flags.seed)
        n = check_value("--n", n, flags.positive_int)
        track = check_value("--track", track, flags.nonnegative_int)
        budget = check_value("--budget", budget, budget_flag)
        if workers is not None:
            workers = check_value("--workers", workers, flags.positive_int)
        cases = tuple(cases)
        bad = [c for c in cases if c not in packaged_cases()]
        if bad or len(set(cases)) != len(cases) or not cases:
            raise InputError(f"--cases: distinct packaged cases {packaged_cases()}, got {list(cases)}")
        out = Path(out) if out is not None else default_out(seed)
        _check_out(out)
        runner = Runner(workers=workers, scheduler=scheduler)
    except (InputError, RobustnessError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    echo = (lambda _line: None) if quiet else (lambda line: print(line, flush=True))
    model = load_model()
    options = CaptureOptions(budget_s=budget)
    try:
        with staged_folder(out) as stage, runner:
            echo(f"capture suite: seed {seed}, {n} captures of {', '.join(cases)}, on {runner.description}")
            res = run_suite(stage, seed=seed, n=n, cases=cases, track=track, runner=runner, options=options,
                            accept=lambda case: initial_state(model, case), echo=echo)
            atomic_write_json(stage / RESULT, {"format": SUITE_FORMAT, "seed": seed, "n": n, "cases": list(cases),
                                               "track": track, "options": options.__dict__, "runner": runner.description,
                                               "summary": res.summary, "records": res.records})
    except (CaseError, RobustnessError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    s = res.summary
    share = s["planned_share_of_holdable"]
    echo(f"planned {s['planned']} of {s['holdable']} holdable captures ({'-' if share is None else f'{100 * share:.0f} %'}); "
         f"{s['captures'] - s['holdable']} not holdable; categories {s['categories']}")
    echo(f"wall per capture: median {s['wall_s']['median']:.1f} s, p95 {s['wall_s']['p95']:.1f} s; -> {out / RESULT}")
    return 0
