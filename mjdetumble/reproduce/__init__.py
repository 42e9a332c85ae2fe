"""One-command reproduction of the paper: the steps, a resumable cache, the summary and the report.

``scripts/reproduce.py`` only parses arguments and calls :func:`reproduce`. A run is a list of
:class:`Step` s (:mod:`.steps`), each a job ``mjdetumble.studies.jobs.<job>.run(**options)`` run in a
worker process of its own (:mod:`.runner`), or one library call, in dependency order (tracking,
robustness and fuel use the plans the run itself made). A finished step is recorded in
``<work>/cache/<step>.json`` with a key (:mod:`.cache`): the sha256 of the step's name, its options,
the content of the package modules its job imports and of every data file and the MJCF, the
library versions, and the content of the result files of the steps it depends on. A step whose key
matches and whose result file is unchanged is not redone ("cached").

The summary (``<docs>/reproduction_<mode>.json``, :mod:`.summary`) is extracted from the steps'
result files only; the report (``<docs>/reproduction.md``, :mod:`.report`) is rendered from the
summaries only, so every number in it comes from the run that wrote it, and every word from the
templates and data files beside these modules (``report_*.md``, ``report.toml``, ``paper.toml``).
The paper's printed numbers come from the packaged case files' ``[reference]``, ``[pso]`` and
``[tracker]`` tables (never from outside the repository). :func:`compare` checks a fresh summary
against a committed one within :data:`TOLERANCES` (``tests/test_reproduce.py``).

Modules: ``config`` (settings, tolerances, figures), ``steps`` (the step graph), ``initial`` (the
initial-state call), ``cache``, ``runner``, ``summary``, ``text`` (formatting, templates),
``paper_rows`` (the main table), ``report``, ``pipeline`` (:func:`reproduce`).
"""

from mjdetumble.reproduce import summary
from mjdetumble.reproduce.cache import code_digest, source_closure, step_key, step_sources
from mjdetumble.reproduce.config import (
    FIGURE_DIR,
    FORMAT,
    MODES,
    PAPER_INERTIA_ERRORS,
    TOLERANCES,
    ReproduceError,
)
from mjdetumble.reproduce.initial import initial_states
from mjdetumble.reproduce.pipeline import copy_figures, reproduce
from mjdetumble.reproduce.report import quick_section, render_report
from mjdetumble.reproduce.runner import StepRecord, run_steps
from mjdetumble.reproduce.steps import CALLS, JOB_PACKAGE, Step, steps
from mjdetumble.reproduce.summary import compare, paper, same_environment, summarize

__all__ = [
    "CALLS", "FIGURE_DIR", "FORMAT", "JOB_PACKAGE", "MODES", "PAPER_INERTIA_ERRORS", "TOLERANCES", "ReproduceError",
    "Step", "StepRecord", "code_digest", "compare", "copy_figures", "initial_states", "paper", "quick_section",
    "render_report", "reproduce", "run_steps", "same_environment", "source_closure", "step_key", "step_sources", "steps",
    "summarize", "summary",
]
