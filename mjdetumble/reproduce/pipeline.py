"""The command: run a mode's steps (cached), write the summary, copy the figures and render the report."""

from __future__ import annotations

import datetime
import os
import signal
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from mjdetumble.reproduce.cache import code_digest
from mjdetumble.reproduce.config import FIGURE_DIR, FIGURES, MODES, ROBUSTNESS_FIGURES, ReproduceError
from mjdetumble.reproduce.report import render_report, timing
from mjdetumble.reproduce.runner import StepRecord, run_steps
from mjdetumble.reproduce.steps import steps
from mjdetumble.reproduce.summary import load, summarize
from mjdetumble.reproduce.text import data
from mjdetumble.util.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from mjdetumble.util.digest import relative_name


def copy_figures(summary: dict, work: Path, docs: Path) -> list[str]:
    """Copy the run's figures into ``<docs>/figures/reproduction/`` (atomically), and draw Fig. 10-11.

    Args:
        summary: the run's summary (which steps finished).
        work: the work folder.
        docs: the docs folder.

    Returns:
        The file names written, in ``FIGURES`` then ``ROBUSTNESS_FIGURES`` order.
    """
    def ok(step):
        st = summary["steps"].get(step)
        return st is not None and st["status"] in ("done", "cached")

    copied = []
    for name, step, file in FIGURES:
        src = work / step / file
        if not src.is_file() and file.startswith("plan_"):  # a plan that missed its goal: figures of its own stem
            src = work / step / file.replace("plan_", "plan.unconverged_", 1)
        if ok(step) and src.is_file():
            atomic_write_bytes(docs / FIGURE_DIR / name, src.read_bytes())
            copied.append(name)
    for name, step, fig, e in ROBUSTNESS_FIGURES:
        if ok(step) and (work / step / "histories.npz").is_file():
            if _robustness_figure(work / step, e, docs / FIGURE_DIR / name, paper_figure=fig):
                copied.append(name)
    return copied


def _robustness_figure(folder: Path, error: float, path: Path, *, paper_figure: str) -> bool:
    """One level of a robustness step as the paper's Fig. 10/11 (one curve per trial); False if the level is absent."""
    from mjdetumble.studies import figures

    res = load(folder / "robustness.json")
    with np.load(folder / "histories.npz") as h:
        arrays = dict(h)
    keys = sorted(k[2:] for k in arrays if k.startswith(f"t_e{error:g}_k"))
    if not keys:
        return False
    title = data("report.toml")["robustness_figure"]["title"].format(
        case=res["case"].replace("case", "Case "), pct=f"{100 * error:g}", trials=len(keys), figure=paper_figure)
    figures.trial_rates(
        [arrays[f"t_{k}"] for k in keys], [arrays[f"omega_s_{k}"] for k in keys], path, tf=res["tf_s"],
        planned=(arrays["planned_t"], arrays["planned_omega_s"]), title=title,
    )
    return True


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _fresh_run(summary: dict, work: Path) -> dict | None:
    """The timing of the last run of this work folder in which every step ran (none cached), kept in fresh_run.json."""
    path = work / "fresh_run.json"
    if all(s["status"] == "done" for s in summary["steps"].values()):
        atomic_write_json(path, {**summary["run"], "code_digest": summary["code_digest"]})
    elif not path.is_file() and (work / "summary.json").is_file():  # the previous summary was a fresh run
        prev = load(work / "summary.json")
        if prev["steps"] and all(s["status"] == "done" for s in prev["steps"].values()) and "run" in prev:
            atomic_write_json(path, {**prev["run"], "code_digest": prev["code_digest"]})
    return load(path) if path.is_file() else None


def _run_interruptible(step_list, work: Path, *, jobs: int, force: bool, echo) -> dict[str, StepRecord]:
    """:func:`run_steps`, with SIGTERM ending the running workers too, as Ctrl-C does."""
    old = None
    if threading.current_thread() is threading.main_thread():
        old = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return run_steps(step_list, work, jobs=jobs, force=force, echo=echo)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def _write(mode: str, summary: dict, docs: Path) -> Path:
    """Write the summary into docs and render the report from it (and the other mode's committed summary)."""
    atomic_write_json(docs / f"reproduction_{mode}.json", summary)
    summary = load(docs / f"reproduction_{mode}.json")  # render exactly what was written (JSON round trip)
    other = docs / f"reproduction_{'quick' if mode == 'full' else 'full'}.json"
    others = load(other) if other.is_file() else None
    full, quick = (summary, others) if mode == "full" else (others, summary)
    return atomic_write_text(docs / "reproduction.md", render_report(full, quick))


def reproduce(*, mode: str = "full", out: str | Path = "out/reproduce", docs: str | Path = "docs", jobs: int = 2,
              force: bool = False, echo: Callable[[str], None] = print) -> int:
    """Run every step of a mode (cached), write its summary, copy the figures (full run) and render the report.

    Args:
        mode: ``full`` or ``quick``.
        out: the work root; the run uses ``<out>/<mode>/`` (step folders, ``cache/``, ``logs/``).
        docs: where ``reproduction.md``, ``reproduction_<mode>.json`` and (full run) ``figures/reproduction/`` go.
        jobs: steps run at once.
        force: ignore the cache.
        echo: receives the progress lines.

    Returns:
        0 if every step finished, 3 otherwise (the report is written either way).

    Raises:
        ReproduceError: an unknown mode, or jobs < 1.
        KeyboardInterrupt: Ctrl-C or SIGTERM, after ending the running workers; finished steps stay cached.
    """
    if mode not in MODES:
        raise ReproduceError(f"unknown mode {mode!r}; choose from {MODES}")
    work, docs = Path(out).resolve() / mode, Path(docs)
    step_list = steps(mode)
    load0, code = list(os.getloadavg()), code_digest()[:16]  # the load and the code the run starts with
    t0, started = time.perf_counter(), datetime.datetime.now().isoformat(timespec="seconds")
    echo(f"reproduce ({mode}): {len(step_list)} steps, {jobs} at a time, in {relative_name(work)} "
         f"(cache {relative_name(work / 'cache')})")
    records = _run_interruptible(step_list, work, jobs=jobs, force=force, echo=echo)
    summary = summarize(mode, step_list, records, work, code=code)
    summary["run"] = {"started": started, "finished": datetime.datetime.now().isoformat(timespec="seconds"),
                      "elapsed_s": time.perf_counter() - t0, "jobs": jobs, "load_average_start": load0,
                      "load_average_end": list(os.getloadavg()), "work": relative_name(work)}
    summary["fresh_run"] = _fresh_run(summary, work)
    if mode == "full":
        summary["figures"] = copy_figures(summary, work, docs)
    atomic_write_json(work / "summary.json", summary)
    report = _write(mode, summary, docs)
    tm = timing(summary)
    echo(f"reproduce ({mode}): {sum(r.ok for r in records.values())}/{len(records)} steps finished "
         f"({sum(r.status == 'cached' for r in records.values())} cached), elapsed {summary['run']['elapsed_s']:.1f} s "
         f"(steps {tm['sum']:.1f} s when run)")
    for r in records.values():
        if not r.ok:
            echo(f"  {r.name}: {r.status}: {r.reason}")
    echo(f"wrote {report}, {docs / f'reproduction_{mode}.json'}" + (f", {len(summary['figures'])} figures in "
                                                                       f"{docs / FIGURE_DIR}" if mode == "full" else ""))
    return 0 if all(r.ok for r in records.values()) else 3  # util.exits.MISSED: the report says which rows missed
