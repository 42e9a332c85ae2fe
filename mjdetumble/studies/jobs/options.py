"""The option groups every kind of job shares (issue 26): the case, the batch runner, the schema's bounds.

A job's options are one frozen dataclass composed of groups (``TrackJob`` in ``jobs.track``); its parser,
the check of ``run(**kw)`` and the docs table (docs/inputs.md) come from that declaration
(``util.options``). Groups that belong to one family of jobs live with it, so a job loads only what it
uses: the tracker's (coast, plant, control, render) in ``jobs.track``, the planner's (restarts, capture
budget) in ``jobs.plan``, the closed loop's in ``replan.flags``. Every number has a bound with its
reason; defaults come from the library, never repeated here.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mjdetumble.model.cases import CASE_SCHEMA, LIMITS_SCHEMA, CaseName
from mjdetumble.util.options import option

DURATION = CASE_SCHEMA.field("duration")
TORQUE_MAX = LIMITS_SCHEMA.field("joint_torque_nm").high  # N m, the case schema's joint-torque bound


@dataclasses.dataclass(frozen=True)
class CaseFlags:
    """Which case: a packaged one or a case file (mutually exclusive)."""

    case: str = option("1", "packaged case name or number", kind="text", parse=CaseName, exclusive="case")
    case_file: Path | None = option(None, "a case TOML file instead of a packaged case", kind="text", parse=Path,
                                    exclusive="case")


@dataclasses.dataclass(frozen=True)
class RunnerFlags:
    """Where a batch study's trials run: local processes or a Dask cluster (``studies.robustness.Runner``)."""

    workers: int | None = option(None, "local worker processes (default: the cores this process may use; 1 runs in "
                                 "this process)", kind="int", low=0, low_open=True, high=1024, why="[choice]", exclusive="where")
    scheduler: str | None = option(None, "run on a Dask distributed cluster, e.g. tcp://host:8786 (workers: dask worker "
                                   "ADDRESS --nthreads 1, same checkout installed)", kind="text", metavar="ADDRESS",
                                   exclusive="where")
    resume: bool = option(False, "keep the finished trials of an interrupted run with the same options (kept in "
                          ".<out>.resume/ beside the output folder) and run only the missing ones", kind="bool")
