"""Job of scripts/baselines.py: DualArmDetumble-v1's baselines per tier (``studies.learning.baselines``)."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

from mjdetumble.studies.jobs.options import RunnerFlags
from mjdetumble.studies.learning import baselines as B
from mjdetumble.studies.robustness.draws import RobustnessError
from mjdetumble.studies.robustness.runner import Runner, environment
from mjdetumble.util import exits
from mjdetumble.util import options as opt
from mjdetumble.util.journal import Journal, JournalError, journal_path
from mjdetumble.util.outputs import OutputFolder, Terminated, interrupted

RESULT, TABLES = "baselines.json", "baselines.md"
CAPTURES_MAX = 1000  # [choice] held-out starts: at 3-8 s an episode and 3 policies, a thousand are about 5 hours


@dataclasses.dataclass(frozen=True)
class BaselinesJob(RunnerFlags):
    """The options of ``scripts/baselines.py`` and ``run``."""

    captures: int = opt.option(20, "held-out captures of the captures tier", kind="int", low=0, low_open=True,
                               high=CAPTURES_MAX, why="a thousand starts are about five hours")
    integrator: str = opt.option("fast", "MuJoCo preset of the episodes: fast (RK4 at 2 ms) or default (the scene's "
                                 "0.5 ms)", kind="choice", choices=("fast", "default"))
    plan_captures: bool = opt.option(False, "plan every held-out capture (planning.capture, up to --plan-budget s each) "
                                     "and track it: the reference row of the captures tier", kind="bool")
    plan_budget: float = opt.option(60.0, "wall-time budget of each capture's plan", unit="s", low=0, low_open=True,
                                    high=3600, why="an hour per capture is a unit typo")
    out: Path = opt.option(Path("out/baselines"), "output folder (baselines.json, baselines.md), replaced whole",
                           kind="out_dir")
    quiet: bool = opt.option(False, "no progress lines", kind="bool")


OPTIONS = BaselinesJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/baselines.py``: parse and run."""
    ap = opt.parser(BaselinesJob, description)
    args, _ = _parse(ap, argv)
    return run(**vars(args))


def _parse(ap, argv):
    from mjdetumble.studies.jobs.run_checks import parse_given, refuse_given

    args, given = parse_given(ap, argv)
    refuse_given(ap, given, ("plan_budget",), allowed=args.plan_captures, why="the captures' planning budget, given "
                 "without --plan-captures")
    return args, given


def plan_start(task: tuple) -> dict:
    """Plan held-out capture j (a runner task): {"j", "plan" (Plan.to_json or None), "message", "wall_s"}."""
    j, budget = task
    from mjdetumble.model.params import load_model
    from mjdetumble.planning.capture import CaptureOptions, plan_capture

    case = B.held_out_capture(j)  # the start the env draws for capture_index j
    res = plan_capture(load_model(), case, seed=0, options=CaptureOptions(budget_s=budget))
    return {"j": j, "plan": res.plan.to_json() if res.success else None, "message": res.message, "wall_s": res.wall_s}


def run(**options) -> int:
    """Evaluate the baselines and write ``baselines.json`` and ``baselines.md``; the exit code (2: nothing written)."""
    try:
        o = opt.from_kwargs(BaselinesJob, options)
        folder = OutputFolder.checked(o.out, (RESULT, TABLES))
        runner = Runner(workers=o.workers, scheduler=o.scheduler)
        fingerprint = {"format": B.FORMAT, "environment": environment(), "captures": o.captures,
                       "integrator": o.integrator, "plan_captures": o.plan_captures, "plan_budget": o.plan_budget}
        journal = Journal(journal_path(folder.path), fingerprint, resume=o.resume)
    except (ValueError, RobustnessError, JournalError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exits.BAD_INPUT
    say = (lambda _s: None) if o.quiet else (lambda s: print(s, flush=True))
    t0 = time.perf_counter()
    try:
        with runner:
            say(f"baselines of {B.ENV_ID_V1}: tiers {', '.join(B.TIERS)}, {o.captures} held-out captures, integrator "
                f"{o.integrator}, on {runner.description}" + (f" ({runner.note})" if runner.note else ""))
            plans = _plans(runner, o, journal, say) if o.plan_captures else {}
            eps = B.episodes(captures=o.captures, integrator=o.integrator, capture_plans=plans)
            records = _run(runner, eps, journal, say)
    except (KeyboardInterrupt, Terminated) as exc:
        return interrupted(exc, journal.kept("finished tasks"))
    except Exception as exc:  # noqa: BLE001 - a task that failed (a worker lost, an episode that raised): one line
        print(f"error: a baseline task failed, nothing written: {type(exc).__name__}: {exc}{journal.kept('finished tasks')}",
              file=sys.stderr)
        return exits.FAILED
    summary = B.summarize(records)
    tables = B.markdown(summary, captures_planned=len(plans), captures=o.captures, planned_asked=o.plan_captures)
    doc = {"format": B.FORMAT, "env": B.ENV_ID_V1, "tiers": B.TIERS, "policies": list(B.POLICIES),
           "captures": o.captures, "integrator": o.integrator, "captures_planned": len(plans),
           "runner": runner.description, "wall_s": time.perf_counter() - t0, "load_average": list(os.getloadavg()),
           "environment": environment(), "summary": summary, "records": records}
    from mjdetumble.util.atomic import atomic_write_json, atomic_write_text

    with folder.staged() as stage:
        atomic_write_json(stage.path / RESULT, doc)
        atomic_write_text(stage.path / TABLES, tables)
        stage.deferred.append(journal.remove)
    print(tables, end="")
    print(f"wall {doc['wall_s']:.1f} s; wrote {folder.path / RESULT}, {folder.path / TABLES}")
    return exits.DONE


def _plans(runner: Runner, o: BaselinesJob, journal: Journal, say) -> dict[int, dict]:
    """The held-out captures' plans (those found), planned on the runner, kept in the journal."""
    done = {int(k[5:]): r for k, r in journal.records.items() if k.startswith("plan_")}
    todo = [j for j in range(o.captures) if j not in done]
    for _, rec, exc in runner.map_unordered(plan_start, [(j, o.plan_budget) for j in todo]):
        if exc is not None:
            raise exc
        journal.add(f"plan_{rec['j']}", rec)
        done[rec["j"]] = rec
        say(f"  planned capture {rec['j']}: {rec['message']} ({rec['wall_s']:.1f} s)")
    return {j: r["plan"] for j, r in done.items() if r["plan"] is not None}


def _run(runner: Runner, eps: list, journal: Journal, say) -> list[dict]:
    """Every episode on the runner, records in episode order (the journal's taken, not rerun)."""
    keys = [f"{e.tier}_{e.policy}_{e.j}" for e in eps]
    records = [journal.records.get(k) for k in keys]
    todo = [i for i, r in enumerate(records) if r is None]
    n = len(eps) - len(todo)
    for i, rec, exc in runner.map_unordered(B.run_episode, [eps[i] for i in todo]):
        if exc is not None:
            raise exc
        records[todo[i]] = rec
        journal.add(keys[todo[i]], rec)
        n += 1
        say(f"  [{n}/{len(eps)}] {rec['tier']} {rec['policy']} #{rec['j']}: return {rec['return']:+.3f}, final f "
            f"{rec['final_transverse_fraction']:.2e}{', ' + rec['termination_reason'] if rec['termination_reason'] else ''}"
            f" ({rec['wall_s']:.1f} s)")
    return records
