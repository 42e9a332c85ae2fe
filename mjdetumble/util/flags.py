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


VIDEO_SUFFIXES = (".mp4",)  # what the renderer writes (mediapy with H.264)


def video_file(text: str) -> Path:
    """An argparse type: an output file (``output_file``) named .mp4, the container the video is written in."""
    path = output_file(text)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise argparse.ArgumentTypeError(f"{path}: a video is written as MP4: name it {path.with_suffix('.mp4').name}")
    return path


def _not_a_file(text: str) -> str | None:
    """Why ``text`` names no regular file ("an empty path", "<path> does not exist", ...), or None.

    The one rule of ``input_file`` (a flag) and ``read_text`` (a loader).
    """
    if not text.strip():
        return "an empty path"
    path = Path(text)
    if path.is_file():
        return None
    if not path.exists():
        return f"{path} does not exist"
    return f"{path} is a folder, not a file" if path.is_dir() else f"{path} is not a regular file (a device, pipe or socket)"


def input_file(text: str) -> Path:
    """An argparse type: an existing, readable file."""
    path = Path(text)
    why = _not_a_file(text)
    if why:
        raise argparse.ArgumentTypeError(why)
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"{path} is not readable")
    return path


class UnreadableFile(ValueError):
    """An input file that cannot be read as text: missing, a folder or device, no permission, not UTF-8, I/O error."""


MAX_INPUT_BYTES = 64 * 1024 * 1024  # (bytes) the largest input file (a plan or a case is a few kB; a model 10 kB)


def read_text(path, what: str = "file", *, max_bytes: int | None = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of an input file, or one clear reason it cannot be read.

    Args:
        path: the file.
        what: what it is for the message ("case file", "plan file", ...).
        max_bytes: the largest file read (None: any; a study's own result files, 4 kB a trial, have no bound).

    Raises:
        UnreadableFile: naming ``what``, the path and the reason (empty path, does not exist, a folder, not a regular
            file such as /dev/null or a pipe, not readable, larger than ``MAX_INPUT_BYTES``, not UTF-8 text, an
            I/O error such as /proc/self/mem's).
    """
    text = str(path)
    why = _not_a_file(text)
    if why:
        raise UnreadableFile(f"{what}: {why}" if not text.strip() else f"{what} {why}")
    p = Path(text)
    try:
        size = p.stat().st_size
        if max_bytes is not None and size > max_bytes:
            raise UnreadableFile(f"{what} {p} is {size / 2**20:.0f} MiB, more than a file of this kind can be "
                                 f"({max_bytes / 2**20:.0f} MiB)")
        data = p.read_bytes()
    except PermissionError:
        raise UnreadableFile(f"{what} {p} is not readable (permission denied)") from None
    except OSError as exc:
        raise UnreadableFile(f"{what} {p} cannot be read: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        hint = " (it looks like UTF-16: save it as UTF-8)" if data[:2] in (b"\xff\xfe", b"\xfe\xff") else ""
        raise UnreadableFile(f"{what} {p} is not UTF-8 text{hint}: byte {exc.start} is "
                             f"{data[exc.start:exc.start + 1]!r}") from None

