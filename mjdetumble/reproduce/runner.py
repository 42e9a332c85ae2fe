"""Running the steps: each job in its own worker process, the cache, logs, and Ctrl-C / SIGTERM.

A job step runs ``mjdetumble.studies.jobs.<job>.run(**options)`` in a spawned worker process in a
session of its own; the worker's stdout and stderr (and those of any process it starts) go through
a pipe into ``<work>/logs/<step>.log`` and the progress output. Its exit code is ``run``'s return
value (1 on an uncaught exception, as a script's). On an interrupt the runner ends the workers'
process groups; the finished steps stay cached.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import datetime
import importlib
import multiprocessing
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from mjdetumble.reproduce.cache import job_file, read_record, sha, step_key
from mjdetumble.reproduce.config import ReproduceError
from mjdetumble.reproduce.steps import CALLS, Step
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.digest import relative_name
from mjdetumble.util.journal import journal_path

_SPAWN = multiprocessing.get_context("spawn")  # a fresh interpreter per step: no state shared with the runner


@dataclasses.dataclass
class StepRecord:
    """What happened to a step in a run.

    Attributes:
        name: the step's name.
        status: ``done`` (ran now), ``cached`` (key matched), ``failed`` or ``skipped``.
        command: the command (display form).
        wall_s: wall time of the step when it ran (also for cached steps), s; None if it did not finish.
        returncode: the job's exit code (None for library calls and steps that did not run).
        reason: why it failed or was skipped; empty otherwise.
        finished: when it finished (ISO time, local).
        result: the result file's path, or None.
    """

    name: str
    status: str
    command: str
    wall_s: float | None = None
    returncode: int | None = None
    reason: str = ""
    finished: str = ""
    result: str | None = None

    @property
    def ok(self) -> bool:
        """The step has a result (done or cached)."""
        return self.status in ("done", "cached")


def _work(module: str, options: dict, out) -> None:
    """The worker process: its own session, output into the pipe ``out``, then ``sys.exit(module.run(**options))``."""
    os.setsid()  # the runner ends the whole group (the job's own workers too) on an interrupt
    os.dup2(out.fileno(), 1)
    os.dup2(out.fileno(), 2)
    out.close()
    for stream in (sys.stdout, sys.stderr):
        stream.reconfigure(line_buffering=True, write_through=True)
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ["PYTHONUNBUFFERED"] = "1"  # for the processes the job starts
    sys.exit(importlib.import_module(module).run(**options))


class _Runner:
    """Runs steps with the cache, streaming their output; knows its worker processes to end them on interrupt."""

    def __init__(self, work: Path, *, force: bool, echo: Callable[[str], None]):
        self.work, self.force, self.echo = work, force, echo
        self.workers: dict[str, multiprocessing.process.BaseProcess] = {}
        self.lock = threading.Lock()
        self.stopping = False

    def say(self, msg: str) -> None:
        with self.lock:
            self.echo(msg)

    def cached(self, step: Step, key: str) -> StepRecord | None:
        rec = read_record(self.work, step.name)
        if self.force or rec is None or rec.get("key") != key:
            return None
        f = self.work / step.name / rec["result"]
        if not f.is_file() or sha(f.read_bytes()) != rec.get("result_sha"):
            return None
        return StepRecord(step.name, "cached", rec["command"], rec["wall_s"], rec.get("returncode"), "", rec["finished"], str(f))

    def run(self, step: Step) -> StepRecord:
        cmd = step.command(self.work)
        key = step_key(step, work=self.work)
        hit = self.cached(step, key)
        if hit is not None:
            self.say(f"[{step.name}] cached (ran {hit.finished}, {hit.wall_s:.1f} s)")
            return hit
        if step.job is not None and job_file(step) is None:
            reason = f"{step.module} is not in this checkout"
            self.say(f"[{step.name}] skipped: {reason}")
            return StepRecord(step.name, "skipped", cmd, reason=reason)
        folder = self.work / step.name
        if folder.exists():
            shutil.rmtree(folder)
        shutil.rmtree(journal_path(folder), ignore_errors=True)  # a sweep's finished trials of an interrupted step
        folder.mkdir(parents=True)
        (self.work / "cache" / f"{step.name}.json").unlink(missing_ok=True)
        log_path = self.work / "logs" / f"{step.name}.log"
        log_path.parent.mkdir(parents=True, exist_ok=True)
        self.say(f"[{step.name}] running: {cmd}")
        t0 = time.perf_counter()
        rc = None
        try:
            if step.call is not None:
                CALLS[step.call](folder)
                log_path.write_text(f"library call {step.call}({folder})\n")
            else:
                rc = self._job(step, log_path)
        except Exception as exc:  # a library call's failure is the step's, not the run's
            return StepRecord(step.name, "failed", cmd, reason=f"{type(exc).__name__}: {exc}")
        return self._finish(step, key, cmd, rc, time.perf_counter() - t0, log_path)

    def _finish(self, step: Step, key: str, cmd: str, rc: int | None, wall: float, log_path: Path) -> StepRecord:
        """The record of a step that ran: failed (exit code not in ok_codes, or no result file) or done (cached now)."""
        result = step.result_file(self.work / step.name)
        if (rc is not None and rc not in step.ok_codes) or not result.is_file():
            text = log_path.read_text(errors="replace") if log_path.exists() else ""
            tail = [ln for ln in text.splitlines() if ln.strip()][-1:]
            reason = f"exit status {rc}" if rc not in (None, *step.ok_codes) else f"no {step.result} written"
            reason += f" (log {relative_name(log_path)}" + (f"; last line: {tail[0].strip()[:160]}" if tail else "") + ")"
            self.say(f"[{step.name}] FAILED after {wall:.1f} s: {reason}")
            return StepRecord(step.name, "failed", cmd, wall, rc, reason)
        finished = datetime.datetime.now().isoformat(timespec="seconds")
        atomic_write_json(self.work / "cache" / f"{step.name}.json", {
            "key": key, "step": step.name, "command": cmd, "returncode": rc, "wall_s": wall, "finished": finished,
            "result": result.name, "result_sha": sha(result.read_bytes()), "load_average": list(os.getloadavg()),
        })
        self.say(f"[{step.name}] done in {wall:.1f} s")
        return StepRecord(step.name, "done", cmd, wall, rc, "", finished, str(result))

    def _job(self, step: Step, log_path: Path) -> int:
        """Run a job step in a worker process; its output goes to the log and the progress lines. Returns its exit code."""
        options = step.resolved_options(self.work)
        read, write = _SPAWN.Pipe(duplex=False)
        proc = _SPAWN.Process(target=_work, args=(step.module, options, write), name=f"reproduce-{step.name}")
        with open(log_path, "w") as log:
            log.write(f"{step.command(self.work)}\n# in a worker process: {step.module}.run(**{options!r})\n")
            log.flush()
            proc.start()
            write.close()  # the worker holds the only writing end: end of file when it (and its children) exit
            with self.lock:
                self.workers[step.name] = proc
                stop = self.stopping
            if stop:  # the run was interrupted while this worker started
                self._end(proc)
            try:
                with open(read.fileno(), errors="replace", closefd=False) as stream:
                    for line in stream:  # universal newlines: progress bars' carriage returns end lines too
                        log.write(line)
                        log.flush()
                        if line.strip():
                            self.say(f"  {step.name} | {line.rstrip()}")
                proc.join()
                return proc.exitcode
            finally:
                read.close()
                with self.lock:
                    self.workers.pop(step.name, None)

    @staticmethod
    def _end(proc) -> None:
        """SIGTERM to a worker's process group (its session), or to the worker alone before it made its session."""
        if proc.exitcode is not None:
            return
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except (ProcessLookupError, PermissionError):
            proc.terminate()

    def stop_workers(self) -> None:
        """End the worker processes this run started, with everything they started."""
        with self.lock:
            self.stopping = True
            procs = list(self.workers.values())
        for p in procs:
            self._end(p)


def _check(step_list: list[Step], jobs: int) -> None:
    """Raise ReproduceError for jobs < 1 or a dependency that does not precede its step."""
    if jobs < 1:
        raise ReproduceError(f"jobs must be >= 1, got {jobs}")
    names = [s.name for s in step_list]
    for s in step_list:
        missing = [d for d in s.deps if d not in names[: names.index(s.name)]]
        if missing:
            raise ReproduceError(f"step {s.name!r} depends on {missing}, which do not precede it")


def _start_ready(pending: list[Step], records: dict, running: dict, pool, runner: _Runner, jobs: int, work: Path) -> None:
    """Start the pending steps whose dependencies finished (skip those whose dependency did not), up to ``jobs``."""
    progressed = True
    while progressed and len(running) < jobs:
        progressed = False
        for s in list(pending):
            if any(d not in records for d in s.deps):
                continue
            pending.remove(s)
            bad = [d for d in s.deps if not records[d].ok]
            if bad:
                reason = f"needs {', '.join(bad)}, which {'was' if len(bad) == 1 else 'were'} not run"
                records[s.name] = StepRecord(s.name, "skipped", s.command(work), reason=reason)
                runner.say(f"[{s.name}] skipped: {reason}")
            else:
                running[pool.submit(runner.run, s)] = s
            progressed = True
            break


def run_steps(step_list: list[Step], work: str | Path, *, jobs: int = 1, force: bool = False,
              echo: Callable[[str], None] = print) -> dict[str, StepRecord]:
    """Run steps in dependency order with the cache, ``jobs`` at a time.

    Args:
        step_list: the steps (dependencies first).
        work: the work folder (step folders, ``cache/``, ``logs/``).
        jobs: how many steps run at once (>= 1).
        force: ignore the cache.
        echo: receives the progress lines.

    Returns:
        Every step's record, by name. A step whose dependency failed or was skipped is skipped.

    Raises:
        ReproduceError: a dependency that is not in the list, or jobs < 1.
        KeyboardInterrupt: after ending the running workers; finished steps stay cached.
    """
    work = Path(work).resolve()
    _check(step_list, jobs)
    runner = _Runner(work, force=force, echo=echo)
    records: dict[str, StepRecord] = {}
    pending = list(step_list)
    running: dict[cf.Future, Step] = {}
    pool = cf.ThreadPoolExecutor(max_workers=jobs)
    try:
        while pending or running:
            _start_ready(pending, records, running, pool, runner, jobs, work)
            if not running:
                break
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                records[running.pop(fut).name] = fut.result()
    except BaseException:
        runner.stop_workers()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return {s.name: records[s.name] for s in step_list}
