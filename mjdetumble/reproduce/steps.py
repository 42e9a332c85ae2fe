"""The step graph of a reproduction run: :class:`Step` and the steps of each mode.

A step is either a job, ``mjdetumble.studies.jobs.<job>.run(**options)`` run in a worker process
(the same work as ``python scripts/<job>.py`` with those options, the command the report prints),
or a library call in :data:`CALLS` run as ``call(folder)``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

from mjdetumble.reproduce.config import (
    COAST,
    MODES,
    PAPER_INERTIA_ERRORS,
    PSO_CASE2_MAX_ITER,
    REPLAN_ERRORS,
    REPLAN_TRIALS,
    SEED,
    TRIALS,
    ReproduceError,
)
from mjdetumble.reproduce.initial import initial_states
from mjdetumble.studies.tracking.options import PAPER_COAST_DT
from mjdetumble.util.digest import relative_name

JOB_PACKAGE = "mjdetumble.studies.jobs"  # a step's job is the module JOB_PACKAGE.<job>, with run(**options) -> int

# The library calls a step can name: call(folder) writes the step's result into folder.
CALLS: dict[str, Callable[[Path], Path]] = {"initial_states": initial_states}


def _display(value) -> str:
    """One command-line word of an option value: floats as ``%g``, absolute paths relative to the checkout."""
    if isinstance(value, float):
        return f"{value:g}"
    text = str(value)
    return relative_name(Path(text)) if text.startswith("/") else text


@dataclasses.dataclass(frozen=True)
class Step:
    """One step of a reproduction run.

    Attributes:
        name: unique name; also the step's folder below the work folder.
        title: one line for the progress output and the report.
        result: the step's main result file, relative to its folder (JSON).
        job: the module ``mjdetumble.studies.jobs.<job>`` whose ``run(**options)`` the step runs in a worker
            process, or None.
        options: ``run``'s keyword options as (name, value) pairs, names as the job's script's argparse
            ``dest``; in string values ``{out}`` is replaced by the step's folder and ``{<dep>}`` by the folder
            of the dependency ``<dep>``.
        call: the name of a library call in :data:`CALLS` (instead of a job), run as ``call(folder)``.
        deps: steps whose results this one reads (they run first; their result files enter the key).
        ok_codes: exit codes that still mean "finished" when the result file was written (``util.exits.MISSED``, 3:
            plan.py when the planner misses its goal, crossval when a bound fails).
        missed_result: where the step's result is when it missed its target (plan.py writes an unconverged plan only
            as ``<out stem>.unconverged.json``), or None.
    """

    name: str
    title: str
    result: str
    job: str | None = None
    options: tuple[tuple[str, object], ...] = ()
    call: str | None = None
    deps: tuple[str, ...] = ()
    ok_codes: tuple[int, ...] = (0,)
    missed_result: str | None = None

    def result_file(self, folder: Path) -> Path:
        """The step's result in its folder: ``result``, or ``missed_result`` if only that was written."""
        main = Path(folder) / self.result
        if not main.is_file() and self.missed_result and (Path(folder) / self.missed_result).is_file():
            return Path(folder) / self.missed_result
        return main

    @property
    def module(self) -> str | None:
        """The dotted name of the job's module, or None for a library call."""
        return None if self.job is None else f"{JOB_PACKAGE}.{self.job}"

    def resolved_options(self, work: Path) -> dict:
        """The job's keyword options with ``{out}`` and ``{<dep>}`` replaced by absolute folders."""
        folders = {d: str(Path(work) / d) for d in self.deps}

        def resolve(v):
            if isinstance(v, str):
                return v.format(out=str(Path(work) / self.name), **folders)
            return [resolve(x) for x in v] if isinstance(v, (list, tuple)) else v

        return {k: resolve(v) for k, v in self.options}

    def argv(self, work: Path) -> list[str]:
        """The options as the job's script takes them on its command line (``--max-iter 300``, flags bare)."""
        out: list[str] = []
        for k, v in self.resolved_options(work).items():
            flag = "--" + k.replace("_", "-")
            if isinstance(v, bool):
                out += [flag] if v else []
            elif isinstance(v, (list, tuple)):
                out += [flag, *(_display(x) for x in v)]
            elif v is not None:
                out += [flag, _display(v)]
        return out

    def command(self, work: Path) -> str:
        """The command as a user would type it from the checkout (paths relative to it when possible)."""
        if self.call is not None:
            folder = relative_name(Path(work) / self.name)
            return f"python -c 'from mjdetumble import reproduce; reproduce.{self.call}(\"{folder}\")'"
        return " ".join(["python", f"scripts/{self.job}.py", *self.argv(work)])


def _plan_steps(quick: bool) -> list[Step]:
    """The planning steps: Gauss-Newton for both cases, and (full run) the paper's PSO for Case 2 first."""
    out = []
    if not quick:
        out.append(Step("plan_case2_pso", f"plan Case 2 with the paper's PSO ({PSO_CASE2_MAX_ITER} iterations at most)",
                        "plan.json", job="plan", ok_codes=(0, 3), missed_result="plan.unconverged.json",
                        options=(("case", "2"), ("method", "pso"), ("seed", SEED), ("max_iter", PSO_CASE2_MAX_ITER),
                                 ("out", "{out}/plan.json"))))
    for c in (1, 2):
        extra = (("restarts", 0),) if quick and c == 2 else ()
        out.append(Step(f"plan_case{c}_gn", f"plan Case {c} with Gauss-Newton", "plan.json", job="plan",
                        options=(("case", str(c)), ("method", "gn"), ("seed", SEED), *extra, ("out", "{out}/plan.json"))))
    return out


def _study_steps(mode: str) -> list[Step]:
    """Tracking, robustness and fuel of the Gauss-Newton plans."""
    quick = mode == "quick"
    coast = COAST[mode]
    out = []
    for c in (1, 2):
        out.append(Step(f"track_case{c}", f"track Case {c}'s plan in MuJoCo, {coast:g} s coast", "metrics.json",
                        job="track", deps=(f"plan_case{c}_gn",),
                        options=(("case", str(c)), ("plan", f"{{plan_case{c}_gn}}/plan.json"), ("coast", coast),
                                 ("coast_dt", PAPER_COAST_DT), ("out", "{out}"), ("quiet", True))))
    for c in (1,) if quick else (1, 2):
        levels = ", ".join(f"{100 * e:g}%" for e in PAPER_INERTIA_ERRORS)
        out.append(Step(f"robustness_case{c}", f"robustness of Case {c}: {TRIALS[mode]} trials at each of {levels} inertia "
                        "error", "robustness.json", job="robustness", deps=(f"plan_case{c}_gn",),
                        options=(("case", str(c)), ("plan", f"{{plan_case{c}_gn}}/plan.json"),
                                 ("error", list(PAPER_INERTIA_ERRORS)), ("trials", TRIALS[mode]), ("seed", SEED),
                                 ("coast", coast), ("coast_dt", PAPER_COAST_DT), *((("no_bound", True),) if quick else ()),
                                 ("out", "{out}"), ("quiet", True))))
    levels = ", ".join(f"{100 * e:g}%" for e in REPLAN_ERRORS[mode])
    out.append(Step("replan_case1", f"closed loop of Case 1 (identify + re-plan at 20 s): {REPLAN_TRIALS[mode]} trials at "
                    f"each of {levels} inertia error", "robustness.json", job="robustness", deps=("plan_case1_gn",),
                    options=(("case", "1"), ("plan", "{plan_case1_gn}/plan.json"), ("error", list(REPLAN_ERRORS[mode])),
                             ("trials", REPLAN_TRIALS[mode]), ("seed", SEED), ("coast", coast), ("coast_dt", PAPER_COAST_DT),
                             ("replan", True),
                             ("out", "{out}"), ("quiet", True))))
    for c in (1,) if quick else (1, 2):
        extra = (("maneuver", "planned"), ("routes", "A_momentum,B_pair")) if quick else ()
        out.append(Step(f"fuel_case{c}", f"fuel of stopping Case {c}'s spin, before vs after the maneuver", "fuel.json",
                        job="fuel", deps=(f"plan_case{c}_gn",),
                        options=(("case", [str(c)]), ("plan", f"{{plan_case{c}_gn}}/plan.json"), *extra, ("out", "{out}"),
                                 ("quiet", True))))
    return out


def steps(mode: str) -> list[Step]:
    """The steps of a run, in the order they are started (the longest independent ones first).

    Args:
        mode: ``"full"`` (the paper's settings) or ``"quick"`` (Gauss-Newton plans only, Case 2 from
            the uniform restart pool directly, 5 s coast, 2 robustness trials per level of Case 1
            without the first-order bound, 2 closed-loop trials of Case 1 at 3 %, the fuel of Case 1 from
            the planned final state for two
            routes, a 5 s cross-validation run without the open-loop part).

    Returns:
        The steps; dependencies always precede their dependents.

    Raises:
        ReproduceError: an unknown mode.
    """
    if mode not in MODES:
        raise ReproduceError(f"unknown mode {mode!r}; choose from {MODES}")
    quick = mode == "quick"
    out = [Step("initial", "initial states of both cases (closure, rates, target twist)", "initial.json",
                call="initial_states")]
    out += _plan_steps(quick) + _study_steps(mode)
    cv = (("seconds", 5.0), ("open_loop_seconds", 0.0)) if quick else ()
    out.append(Step("crossval", "cross-validation of the analytic model against MuJoCo (Case 1)", "report.json",
                    job="crossval", ok_codes=(0, 3), options=(*cv, ("json", "{out}/report.json"), ("out", "{out}"))))
    if not quick:
        out.append(Step("plan_case1_pso", "plan Case 1 with the paper's PSO", "plan.json", job="plan", ok_codes=(0, 3),
                        missed_result="plan.unconverged.json",
                        options=(("case", "1"), ("method", "pso"), ("seed", SEED), ("out", "{out}/plan.json"))))
    return out
