"""Output folders written whole or not at all, and scripts that end cleanly on Ctrl-C / SIGTERM.

``staged_folder(out)`` hands out a temporary sibling of ``out``; the caller writes every file of
the run there, and on success the sibling replaces ``out`` in one rename (the old folder, if any,
is moved aside first and removed after). An exception or an interrupt removes the sibling, so an
interrupted run leaves the old folder whole, or no folder at all.

``OutputFolder`` is the one output folder of a job: checked before any work (writable, no files the
run does not write, a results file inside or outside it), then written through ``staged()``: the files
inside go into the staged sibling, the results file outside it is written once the folder is in place.

One writer per output folder: ``OutputFolder.checked`` takes an exclusive lock on the folder (``FolderLock``, an
advisory ``flock`` on a file named by the folder's resolved path, in ``<tmp>/mjdetumble-locks-<uid>/``) and holds
it until the run has written (``staged()`` ends) or the run's folder object is dropped. A second run into a folder
that is being written is refused at once. A crash cannot leave the lock stuck: the kernel releases a ``flock`` when
its holder's file is closed, which happens when the process exits however it exits (kill -9 included). A lock file
left behind (a crash) is only a file, not a lock: the next run takes the lock on it; the pid written inside it is
only for the message. A run that ends removes its lock file (a waiting run re-checks that the file it locked is still
the one at the path). Runs with different temporary folders (``TMPDIR``) do not see each other's locks.

``run_main(main)`` runs a script's ``main`` and turns SIGINT / SIGTERM into a one-line message
and the shell's exit status (130 / 143) instead of a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import fnmatch
import hashlib
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from mjdetumble.util import exits, flags
from mjdetumble.util.atomic import atomic_write_json


def foreign_files(folder: str | Path, patterns: Iterable[str]) -> list[str]:
    """The entries of ``folder`` a run does not write, sorted.

    Those are files matching none of ``patterns`` and sub-folders matching none of the patterns that end
    in "/" (``"plans/"``: a sub-folder the run writes).

    A run that replaces its folder whole (``staged_folder``) must refuse a folder holding any of
    these: it would delete them.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    patterns = tuple(patterns)
    files = tuple(g for g in patterns if not g.endswith("/"))
    dirs = tuple(g[:-1] for g in patterns if g.endswith("/"))
    return sorted(p.name for p in folder.iterdir()
                  if not any(fnmatch.fnmatch(p.name, g) for g in (dirs if p.is_dir() else files)))


@contextlib.contextmanager
def staged_folder(out: str | Path) -> Iterator[Path]:
    """Write a run's folder atomically (as a whole).

    Args:
        out: the folder the run produces.

    Yields:
        The temporary sibling folder to write into.

    Raises:
        OSError: if the parent cannot be created or written (before any work: enter this first).
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".partial"))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".old"))
        os.rmdir(old)
        os.replace(out, old)
    os.replace(tmp, out)
    os.chmod(out, 0o777 & ~_umask())
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


class OutputError(ValueError):
    """An output that cannot be written, or a folder the run would have to delete files of; names the option."""


def lock_dir() -> Path:
    """Where the output folders' lock files live (per user: another user's files are not writable)."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return Path(tempfile.gettempdir()) / f"mjdetumble-locks-{uid}"


class FolderLock:
    """An exclusive lock on an output folder for the life of a run (see the module docstring).

    Raises:
        OutputError: another live process holds it (the message gives its pid).
    """

    def __init__(self, folder: Path, option: str = "--out"):
        self.file = None
        try:
            import fcntl
        except ImportError:  # no flock (Windows): no lock
            return
        path = Path(folder).resolve()
        self.path = lock_dir() / f"{hashlib.sha256(str(path).encode()).hexdigest()[:24]}.lock"
        try:
            self.path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
            while True:  # the holder unlinks the file when done: lock a file that is still the one at the path
                f = open(self.path, "a+")
                try:
                    fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    f.seek(0)
                    holder = f.read().split(" ", 1)[0] or "?"
                    f.close()
                    raise OutputError(f"{option}: {path} is being written by another run (pid {holder}); wait for it "
                                      "to end, or choose another folder") from None
                try:
                    same = os.fstat(f.fileno()).st_ino == os.stat(self.path).st_ino
                except FileNotFoundError:
                    same = False
                if same:
                    break
                f.close()
            f.seek(0)
            f.truncate()
            f.write(f"{os.getpid()} {path}\n")
            f.flush()
        except OSError as exc:
            raise OutputError(f"{option}: cannot lock {path} for this run: {self.path}: {exc.strerror or exc}") from None
        self.file = f

    def release(self) -> None:
        """Let the next run take the folder (the lock file is removed, then its lock dropped)."""
        if self.file is not None:
            try:
                os.unlink(self.path)
            except OSError:
                pass
            self.file.close()  # closing the file releases the flock
            self.file = None


def _checked(option: str, path, kind) -> Path:
    try:
        return kind(str(path))
    except argparse.ArgumentTypeError as exc:
        raise OutputError(f"{option}: {exc}") from None


def inside(path: Path, folder: Path) -> Path | None:
    """``path`` relative to ``folder`` if it lies inside it, else None."""
    try:
        return Path(path).resolve().relative_to(Path(folder).resolve())
    except ValueError:
        return None


@dataclasses.dataclass(frozen=True)
class OutputFolder:
    """A job's output folder, replaced whole by each run, and the files of the run outside it.

    Attributes:
        path: the folder.
        files: glob patterns of the names the run writes into it.
        option: the option that names it, for messages.
        shared: the folder may hold other files (a docs/figures folder): then the run's files are replaced one by one,
            each atomically, and nothing else is touched; otherwise the folder is replaced whole.
    """

    path: Path
    files: tuple[str, ...]
    option: str = "--out"
    shared: bool = False
    lock: FolderLock | None = dataclasses.field(default=None, compare=False, repr=False)

    @classmethod
    def checked(cls, path, files, *, option: str = "--out", extra: tuple = (), shared: bool = False) -> OutputFolder:
        """The folder, checked before any work.

        Args:
            path: the folder (may not exist yet).
            files: glob patterns of the names the run writes into it.
            option: the option naming the folder.
            extra: (option, path) of the run's other files (a results file, a video): each must be writable; one
                inside the folder is the run's own there.
            shared: see the class (no files are refused then).

        Raises:
            OutputError: a folder that cannot be made or written, a file that cannot be written, or a folder holding
                entries the run does not write (it replaces the folder whole: they would be deleted).
        """
        folder = cls(_checked(option, path, flags.output_dir), tuple(files), option, shared)
        own = list(folder.files)
        for name, p in extra:
            p = _checked(name, p, flags.output_file)
            rel = inside(p, folder.path)
            if rel is not None:
                own.append(rel.parts[0])
        folder = dataclasses.replace(folder, files=tuple(own))  # a results file inside the folder is the run's own
        foreign = folder.foreign()
        if foreign and not shared:
            shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
            raise OutputError(f"{option}: {folder.path} holds files this run does not write ({shown}); the run replaces "
                              "the folder whole, so choose a new or empty folder")
        return dataclasses.replace(folder, lock=FolderLock(folder.path, option))

    def foreign(self) -> list[str]:
        """The folder's entries this run does not write (a results file inside may sit in a sub-folder of its own)."""
        return [n for n in foreign_files(self.path, self.files) if n not in self.files]

    @contextlib.contextmanager
    def staged(self) -> Iterator[Stage]:
        """Write the run: the folder staged and renamed into place at the end, then the files outside it.

        An exception or an interrupt leaves the older folder whole and writes nothing outside (``staged_folder``).
        The folder's lock is released at the end.
        """
        try:
            yield from self._staged()
        finally:
            if self.lock is not None:
                self.lock.release()

    def _staged(self) -> Iterator[Stage]:
        stage = Stage(self, None, [])
        if self.shared and self.foreign():  # others' files: replace the run's own, one by one
            self.path.mkdir(parents=True, exist_ok=True)
            stage.path = self.path
            yield stage
            for write in stage.deferred:
                write()
            return
        with staged_folder(self.path) as tmp:
            stage.path = tmp
            yield stage
        for write in stage.deferred:
            write()


@dataclasses.dataclass
class Stage:
    """A run being written (``OutputFolder.staged``): ``path`` is the staged folder."""

    folder: OutputFolder
    path: Path | None
    deferred: list

    def where(self, final: Path) -> Path:
        """Where to write ``final`` now: its place in the staged folder, or itself if it lies outside the folder."""
        rel = inside(final, self.folder.path)
        return Path(final) if rel is None else self.path / rel

    def final(self, staged: Path) -> Path:
        """The final path of a file written into the staged folder."""
        return self.folder.path / Path(staged).relative_to(self.path)

    def write_json(self, final: Path, data) -> Path:
        """A JSON file at ``final``: into the staged folder now, or (outside it) once the folder is in place."""
        if inside(final, self.folder.path) is None:
            self.deferred.append(lambda: atomic_write_json(Path(final), data))
            return Path(final)
        return atomic_write_json(self.where(final), data)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM, so that ``finally`` blocks and staged folders clean up.

    A BaseException, like KeyboardInterrupt, so that a study's ``except Exception`` (a failed trial is
    data) does not swallow it.
    """


def _on_sigterm(signum, frame):
    raise Terminated()


def interrupted(exc: BaseException, note: str = "") -> int:
    """A run ended by Ctrl-C or SIGTERM (``exc``): its one line and exit code (130 / 143).

    For a job that catches the interrupt to say what it kept (``note``: ``Journal.kept``): "interrupted (Ctrl-C):
    nothing written<note>".
    """
    what = "interrupted (Ctrl-C)" if isinstance(exc, KeyboardInterrupt) else "terminated (SIGTERM)"
    print(f"{what}: nothing written{note}", file=sys.stderr)
    return exits.INTERRUPTED if isinstance(exc, KeyboardInterrupt) else exits.TERMINATED


def run_main(main: Callable[[], int | None], *, name: str | None = None) -> int:
    """Run a script's ``main``; Ctrl-C and SIGTERM end it with one line and status 130 / 143.

    Args:
        main: the script's main function (returns an exit status or None).
        name: the script's name for the message (default: ``sys.argv[0]``'s file name).

    Returns:
        The exit status, to pass to ``sys.exit``.
    """
    label = name or Path(sys.argv[0]).name
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        status = main()
        return 0 if status is None else int(status)
    except KeyboardInterrupt:
        print(f"{label}: interrupted (Ctrl-C)", file=sys.stderr)
        return exits.INTERRUPTED
    except Terminated:
        print(f"{label}: terminated (SIGTERM)", file=sys.stderr)
        return exits.TERMINATED
    finally:
        signal.signal(signal.SIGTERM, previous)
