"""argparse types with ranges, shared by every script: a bad number is a usage error that names its flag.

``type=`` callables raise ``argparse.ArgumentTypeError``; argparse prefixes the flag's name
(``argument --dt: must be > 0, got 0``) and exits with status 2 before any work.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path


def _number(text: str, kind):
    try:
        x = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {'an integer' if kind is int else 'a number'}, got {text!r}") from None
    if kind is float and not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return x


def number(*, low: float | None = None, high: float | None = None, low_open: bool = False, high_open: bool = False,
           integer: bool = False):
    """An argparse type: a finite number (an integer if ``integer``) in [low, high] (exclusive where ``*_open``).

    Example: ``ap.add_argument("--dt", type=number(low=0, low_open=True))``.
    """
    kind = int if integer else float

    def parse(text: str):
        x = _number(text, kind)
        if low is not None and (x <= low if low_open else x < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if low_open else '>='} {low:g}, got {text}")
        if high is not None and (x >= high if high_open else x > high):
            raise argparse.ArgumentTypeError(f"must be {'<' if high_open else '<='} {high:g}, got {text}")
        return x

    parse.__name__ = "integer" if integer else "number"  # argparse names the type in its messages
    return parse


positive_float = number(low=0, low_open=True)
nonnegative_float = number(low=0)
positive_int = number(low=0, low_open=True, integer=True)
nonnegative_int = number(low=0, integer=True)
seed = number(low=0, high=2**64 - 1, integer=True)  # numpy SeedSequence takes any; the robustness trial seeds are uint64
fraction = number(low=0, high=1)


def _writable_dir(folder: Path) -> str | None:
    """Why ``folder`` (existing or to be created) cannot take new files, or None."""
    p = folder
    while not p.exists():
        if p.parent == p:
            return f"{folder}: no existing parent"
        p = p.parent
    if not p.is_dir():
        return f"{folder}: {p} is a file, not a folder"
    if not os.access(p, os.W_OK | os.X_OK):
        return f"{folder}: {p} is not writable"
    try:  # os.access says yes to root everywhere (even /proc, a read-only mount): try it
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        return f"{folder}: {p} is not writable ({exc.strerror or exc})"
    return None


def output_dir(text: str) -> Path:
    """An argparse type: a folder that exists and is writable, or can be created."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} exists and is not a folder")
    why = _writable_dir(path)
    if why:
        raise argparse.ArgumentTypeError(why)
    return path


def output_file(text: str) -> Path:
    """An argparse type: a file path whose folder is (or can be made) writable and that is not a folder."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a folder, not a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{path} is not writable")
    why = _writable_dir(path.parent if str(path.parent) else Path("."))
    if why:
        raise argparse.ArgumentTypeError(why)
    return path


def input_file(text: str) -> Path:
    """An argparse type: an existing, readable file."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{path} is not a file" if path.exists() else f"{path} does not exist")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"{path} is not readable")
    return path
