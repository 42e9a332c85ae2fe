"""Where tasks run: this process, a local process pool or a Dask distributed cluster (the ``cluster`` extra).

Pool workers never outlive the main process: each watches its parent (on Linux the kernel sends it SIGKILL when the
parent dies, ``PR_SET_PDEATHSIG``; elsewhere, and as a fallback, a thread polls the parent every
``PARENT_POLL_S``) and ignores SIGINT (Ctrl-C reaches the whole process group: the main process decides). On an
exception in the main process (Ctrl-C, SIGTERM, an error) the running tasks are not awaited: queued ones are
cancelled and the workers terminated, then killed if still alive after ``CANCEL_S``.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import platform
import signal
import sys
import threading
import time
from typing import Callable, Iterator

import numpy as np

from mjdetumble import __version__
from mjdetumble.studies.robustness.draws import RobustnessError
from mjdetumble.util.digest import code_digest
from mjdetumble.util.options import cores

BACKENDS = ("serial", "processes", "dask")
CANCEL_S = 5.0  # (Seconds) after SIGTERM to the pool's workers, those still alive are killed (SIGKILL)
PARENT_POLL_S = 0.5  # (Seconds) how often a pool worker checks that its parent is alive (fallback to PDEATHSIG)
_PR_SET_PDEATHSIG = 1  # prctl option (linux/prctl.h)


def _die_with_parent(parent: int, threads: int = 0) -> None:
    """A pool worker's initializer: exit when ``parent`` dies; leave Ctrl-C to the parent; ``threads`` numba threads.

    The compiled kernels (the planner's rollout, the batched env) thread over their batch: with one pool
    worker per core, each worker keeps to its share of the cores (0: numba's default) instead of every
    worker waking a thread per core.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if threads > 0:
        try:
            import numba

            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        except ImportError:  # the numpy fallback has no threads to share
            pass
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the thread below still ends the worker
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def capped_workers(workers: int) -> tuple[int, str | None]:
    """``workers`` capped at the cores this process may use, and the note saying so (None if not capped).

    The trials are CPU-bound: processes beyond the cores only take turns on them (and cost memory each).
    """
    n = cores()
    if workers <= n:
        return workers, None
    return n, f"--workers {workers}: capped at {n}, the cores this process may use (more processes only share them)"


def environment() -> dict:
    """What must match between the client and the workers for identical results: versions and a code digest."""
    from mjdetumble.sim.plant import mujoco_version

    return {"mjdetumble": __version__, "code_digest": code_digest()[:16], "numpy": np.__version__,
            "mujoco": mujoco_version(), "python": platform.python_version()}


def _require_distributed():
    try:
        import distributed
    except ImportError:
        raise RobustnessError(
            "--scheduler needs dask.distributed, the optional 'cluster' extra: pip install -e '.[cluster]'"
        ) from None
    return distributed


def _warm(seconds: float) -> int:
    """A task that imports the trial's modules and waits (spreads one task onto every pool worker)."""
    from mjdetumble.sim import plant  # noqa: F401

    time.sleep(seconds)
    return os.getpid()


def _terminate(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel the queued tasks and end the running ones now: SIGTERM to every worker, SIGKILL after ``CANCEL_S``."""
    procs = list((pool._processes or {}).values())  # the executor has no public way to stop running tasks
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + CANCEL_S
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


class Runner:
    """Where tasks run (a context manager): this process, a local process pool or a Dask distributed cluster.

    Args:
        workers: processes of the local pool (default: the cores available; capped at them, with ``note`` saying
            so). 1 runs in this process.
        scheduler: address of a Dask scheduler (``tcp://host:8786``); overrides ``workers``.
        backend: force ``"serial"``, ``"processes"`` or ``"dask"`` (default: chosen from the above).
        check: with Dask, refuse workers whose ``environment()`` differs from this process's.
        connect_timeout: s to wait for the scheduler and at least one worker.

    Raises:
        RobustnessError: bad worker count, dask.distributed missing, scheduler unreachable, no workers,
            or workers running other code.
    """

    def __init__(self, *, workers: int | None = None, scheduler: str | None = None, backend: str | None = None,
                 check: bool = True, connect_timeout: float = 30.0):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise RobustnessError(f"workers must be a positive integer, got {workers!r}")
        self.workers, self.note = capped_workers(workers) if workers else (cores(), None)
        self.scheduler = scheduler
        self.backend = backend or ("dask" if scheduler else "processes" if self.workers > 1 else "serial")
        if self.backend not in BACKENDS:
            raise RobustnessError(f"unknown backend {self.backend!r}; choose from {list(BACKENDS)}")
        if self.backend == "dask" and not scheduler:
            raise RobustnessError("the dask backend needs a scheduler address")
        self.check, self.connect_timeout = check, connect_timeout
        self._pool = self._client = None
        self._depth = 0
        if self.backend == "dask":
            distributed = _require_distributed()
            try:  # a malformed address is bad input, found before any connection attempt
                protocol, loc = distributed.comm.parse_address(scheduler)
                if protocol in ("tcp", "tls"):
                    distributed.comm.parse_host_port(loc)
            except (ValueError, TypeError) as exc:
                raise RobustnessError(f"--scheduler {scheduler!r}: not a scheduler address like tcp://host:8786 "
                                      f"({exc})") from None

    @property
    def description(self) -> str:
        """A short line for logs and result files."""
        if self.backend == "dask":
            n = len(self._client.nthreads()) if self._client else "?"
            return f"dask cluster {self.scheduler} ({n} workers)"
        return "this process" if self.backend == "serial" else f"{self.workers} local processes"

    def __enter__(self) -> "Runner":
        self._depth += 1
        if self._depth > 1:
            return self
        if self.backend == "processes":
            self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=_die_with_parent,
                                                initargs=(os.getpid(), max(1, cores() // self.workers)))
        elif self.backend == "dask":
            distributed = _require_distributed()
            try:
                self._client = distributed.Client(self.scheduler, timeout=f"{self.connect_timeout}s")
                self._client.wait_for_workers(1, timeout=self.connect_timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                self._close()
                raise RobustnessError(f"cannot use the Dask scheduler at {self.scheduler}: {exc}") from None
            if self.check:
                mine = environment()
                theirs = self._client.run(environment)
                bad = {w: e for w, e in theirs.items() if e != mine}
                if bad:
                    self._close()
                    w, e = next(iter(bad.items()))
                    raise RobustnessError(
                        f"{len(bad)} Dask worker(s) run other code or versions than this client, e.g. {w}: {e} "
                        f"(here: {mine}); install the same checkout on every worker"
                    )
        return self

    def __exit__(self, *exc) -> None:
        self._depth -= 1
        if self._depth == 0:
            self._close(cancel=exc[0] is not None)

    def _close(self, cancel: bool = False) -> None:
        if self._pool is not None:
            if cancel:
                _terminate(self._pool)
            else:
                self._pool.shutdown(wait=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def warm_up(self) -> None:
        """Start every worker and import the trial code there (so timings exclude start-up)."""
        if self._pool is not None:
            list(self._pool.map(_warm, [0.5] * self.workers))

    def map_unordered(self, fn: Callable, items: list) -> Iterator[tuple[int, object, BaseException | None]]:
        """Run ``fn`` on every item; yield (index, result, None) or (index, None, exception) as they finish.

        A worker that dies (a crash, a killed process) shows up as an exception for its items.
        """
        if self._depth == 0:
            raise RuntimeError("use the Runner as a context manager")
        if self.backend == "serial":
            for i, it in enumerate(items):
                try:
                    yield i, fn(it), None
                except Exception as exc:  # noqa: BLE001
                    yield i, None, exc
        elif self.backend == "processes":
            futs = {self._pool.submit(fn, it): i for i, it in enumerate(items)}
            for f in cf.as_completed(futs):
                exc = f.exception()
                yield futs[f], (None if exc else f.result()), exc
        else:
            distributed = _require_distributed()
            futs = self._client.map(fn, items, pure=False)
            index = {f.key: i for i, f in enumerate(futs)}
            try:
                for f in distributed.as_completed(futs):
                    try:
                        yield index[f.key], f.result(), None
                    except Exception as exc:  # noqa: BLE001 - KilledWorker, a worker-side error
                        yield index[f.key], None, exc
            finally:
                self._client.cancel([f for f in futs if not f.done()])
