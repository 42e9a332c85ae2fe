"""Checks shared by the jobs: values, output paths before any work, flags given together.

Output folders are ``util.outputs.OutputFolder`` (writability, files the run does not write, staging).

The jobs' ``run(**options)`` functions are also called directly from Python (``reproduce``), so the
checks that must hold for every call live here and raise ``InputError`` (a ``ValueError``); they
reuse the scripts' argparse types (``mjdetumble.util.flags``), so a value is refused by the same
rule and message either way. ``parse_given`` and ``refuse_given`` are for the scripts: which flags
the command line set, and flags that make no sense together (whatever their values).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable, Iterable

from mjdetumble.util import flags

_UNSET = object()  # a flag the command line did not give


class InputError(ValueError):
    """An option that cannot run (a bad value, an output that cannot be written); the message names the option."""


def check_value(option: str, value, kind: Callable[[str], object]):
    """``value`` checked by the argparse type ``kind`` (e.g. ``flags.positive_float``), converted.

    Args:
        option: the option's name for the message (``--dt``).
        value: the value (a bool is refused where a number is expected).
        kind: a ``flags`` type.

    Returns:
        The converted value (float or int).

    Raises:
        InputError: naming the option and the rule.
    """
    try:
        return kind(str(value))
    except argparse.ArgumentTypeError as exc:
        raise InputError(f"{option}: {exc}") from None


def check_file(option: str, path: str | Path) -> Path:
    """An output file that can be written (``flags.output_file``).

    Raises:
        InputError: naming the option.
    """
    return check_value(option, path, flags.output_file)


def parse_given(parser: argparse.ArgumentParser, argv: list[str] | None) -> tuple[argparse.Namespace, set[str]]:
    """Parse a command line; also say which options it gave (rather than left at their defaults).

    Returns:
        (the parsed options with every default filled in, the ``dest`` names the command line set).
    """
    defaults = vars(parser.parse_args([]))
    args = parser.parse_args(argv, namespace=argparse.Namespace(**dict.fromkeys(defaults, _UNSET)))
    given = {k for k, v in vars(args).items() if v is not _UNSET}
    for k in defaults.keys() - given:
        setattr(args, k, defaults[k])
    return args, given


def refuse_given(parser: argparse.ArgumentParser, given: set[str], dests: Iterable[str], *, allowed: bool, why: str) -> None:
    """A usage error (exit 2) if any of ``dests`` was given while ``allowed`` is false.

    Args:
        parser: the script's parser (its ``error`` prints the usage and exits 2).
        given: from ``parse_given``.
        dests: the options that need ``allowed``.
        allowed: whether they may be given here.
        why: the rule, after the flags' names and a colon.
    """
    used = [d for d in dests if d in given]
    if used and not allowed:
        parser.error(f"{', '.join('--' + d.replace('_', '-') for d in used)}: {why}")
