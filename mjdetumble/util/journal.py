"""Finished trials kept as they complete, so that an interrupted study resumes (``--resume``) where it stopped.

A journal is a folder beside the study's output folder (``.<out>.resume/``): ``fingerprint.json``, everything the
records depend on (case, plan, model and option digests, levels, seed, code version), and one JSON file per
finished trial, each written atomically (a crash leaves whole files only). A rerun with ``--resume`` and the same
fingerprint takes those records and runs only the missing trials: the records, the summary and the result file's
trial data are then the same as an uninterrupted run's (JSON keeps every float exactly). A resume whose fingerprint
differs is refused (the message names what differs); a run without ``--resume`` into a folder whose journal holds
trials is refused too, so that no finished work is dropped silently. A run that completes removes its journal.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

from mjdetumble.util.atomic import _default, atomic_write_json

_FINGERPRINT = "fingerprint.json"
_SAFE = re.compile(r"^[A-Za-z0-9_.+-]+$")


class JournalError(ValueError):
    """A journal that cannot be used for this run (another run's, or unreadable)."""


def journal_path(out: str | Path) -> Path:
    """The journal folder of the output folder ``out``: its hidden sibling ``.<name>.resume``."""
    out = Path(out)
    return out.parent / f".{out.name}.resume"


def _canonical(obj) -> dict:
    return json.loads(json.dumps(obj, sort_keys=True, default=_default, allow_nan=True))


class Journal:
    """The finished trials of one study run (see the module docstring).

    Args:
        path: the journal folder (``journal_path(out)``).
        fingerprint: what the records depend on (JSON-able); a resume must match it exactly.
        resume: take the finished trials of an interrupted run with this fingerprint.

    Raises:
        JournalError: a resume whose fingerprint differs (or an unreadable journal), or a run without ``resume``
            where a journal holds finished trials.
    """

    def __init__(self, path: str | Path, fingerprint: dict, *, resume: bool):
        self.path = Path(path)
        self.fingerprint = _canonical(fingerprint)
        self.records: dict[str, dict] = {}
        self._fresh = True  # this run writes the fingerprint with its first record (a stale one is replaced)
        if not self.path.exists():
            return
        entries = sorted(p for p in self.path.glob("*.json") if p.name != _FINGERPRINT)
        if not resume:
            if entries:
                raise JournalError(f"{self.path} holds {len(entries)} finished trial(s) of an interrupted run: --resume "
                                   "continues it (same options), or remove that folder to start over")
            return
        try:
            theirs = json.loads((self.path / _FINGERPRINT).read_text())
            records = {p.stem: json.loads(p.read_text()) for p in entries}
        except (OSError, ValueError) as exc:
            raise JournalError(f"--resume: cannot read the journal {self.path}: {exc}") from None
        if theirs != self.fingerprint:
            keys = sorted(k for k in set(theirs) | set(self.fingerprint) if theirs.get(k) != self.fingerprint.get(k))
            raise JournalError(f"--resume: the interrupted run in {self.path} had other inputs ({', '.join(keys)} differ); "
                               "run with its options, or remove that folder to start over")
        self.records = records
        self._fresh = not records

    def add(self, key: str, record: dict) -> None:
        """Keep a finished trial's record (atomically; the fingerprint is written with the first)."""
        if not _SAFE.match(key):
            raise ValueError(f"journal key {key!r}: letters, digits and _.+- only")
        if self._fresh:  # replaces a fingerprint left without records (a crash before the first one)
            atomic_write_json(self.path / _FINGERPRINT, self.fingerprint)
            self._fresh = False
        atomic_write_json(self.path / f"{key}.json", record)
        self.records[key] = record

    def kept(self, what: str = "finished trials") -> str:
        """"; N <what> kept for --resume in <path>" for an interrupt's message ("" when it holds nothing)."""
        return f"; {len(self.records)} {what} kept for --resume in {self.path}" if self.records else ""

    def remove(self) -> None:
        """The run is complete: drop the journal."""
        shutil.rmtree(self.path, ignore_errors=True)
