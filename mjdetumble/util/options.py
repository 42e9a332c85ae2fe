"""Options declared once (issue 26): a job's options are one frozen dataclass; each field's metadata is its flag.

A field made by ``option`` carries its kind, unit, help, bounds and the reason for them. From the one
declaration come:

- the argparse options (``add_arguments``): types that refuse a value out of bounds with the reason,
  defaults and units in the help;
- the check of ``run(**kw)`` called from Python (``from_kwargs``): the same rule and message, an unknown
  keyword a ``TypeError``;
- the docs' tables (``markdown``).

In the style of ``planning/optimizers/defaults.py``: the default lives in the field, nowhere else.

Example::

    @dataclasses.dataclass(frozen=True)
    class Job:
        coast: float = option(60.0, "seconds simulated after tf", unit="s", low=0, high=3600, why="an hour")
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from typing import Callable, Iterable

from mjdetumble.util import flags


def cores() -> int:
    """The cores this process may use (the default of a ``--workers`` option)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


KINDS = ("float", "int", "seed", "bool", "choice", "text", "in_file", "out_file", "out_dir", "video_file")


class OptionError(ValueError):
    """A value an option refuses; the message names the option's flag and the rule (with its reason)."""


@dataclasses.dataclass(frozen=True)
class Spec:
    """What one option is: the metadata ``option`` stores (see there)."""

    help: str
    kind: str = "float"
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    why: str = ""
    choices: tuple = ()
    flag: str | None = None
    nargs: str | None = None
    metavar: str | None = None
    group: str | None = None
    exclusive: str | None = None
    parse: Callable[[str], object] | None = None
    none_ok: bool = False
    distinct: bool = False

    def range_text(self) -> str:
        """The bounds as people read them: ``[0, 3600]``, ``> 0``, or ""."""
        if self.kind == "seed":
            return "[0, 2^64)"
        if self.low is None and self.high is None:
            return ""
        lo = "" if self.low is None else f"{'(' if self.low_open else '['}{self.low:g}"
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        return f"{lo or '(-inf'}, {self.high:g}{')' if self.high_open else ']'}"


def option(default, help: str, **spec) -> dataclasses.Field:
    """A dataclass field that is a command-line option (``Spec``'s attributes as keywords).

    Args:
        default: the default (None: unset; a list is stored as a tuple).
        help: one line for ``--help`` and the docs (the default and unit are appended there).
        **spec: ``Spec``'s other attributes:
        kind: "float" (default), "int", "seed", "bool" (a switch, default False), "choice" (``choices``),
            "text", "in_file" (an existing readable file), "out_file", "out_dir", "video_file" (an out_file named .mp4).
        unit: SI unit ("" if none).
        low, high, low_open, high_open: the bounds of a number (inclusive unless ``low_open`` / ``high_open``; with
            ``parse`` they are for the docs, ``parse`` enforces them).
        why: the reason for the bounds (shown when a value is refused, and in the docs).
        flag: the flag, if not ``--`` + the name with dashes.
        nargs, metavar, group: as argparse's (``group``: an argument group's title); ``nargs="append"``: a flag
            that may be repeated (argparse's ``action="append"``), a list of values.
        exclusive: the name of a mutually exclusive group.
        parse: an argparse type of its own (e.g. "WxH"), used for the check too.
        none_ok: None is a value too (from Python), though the default is not None.
        distinct: a list whose values must differ (a repeated one would run or draw the same thing twice).
    """
    s = Spec(help=help, **spec)
    if s.kind not in KINDS:
        raise ValueError(f"unknown option kind {s.kind!r}; kinds: {KINDS}")
    if isinstance(default, list):
        default = tuple(default)
    return dataclasses.field(default=default, metadata={"option": s})


def specs(cls) -> dict[str, Spec]:
    """Name -> Spec of every option of an options dataclass."""
    return {f.name: f.metadata["option"] for f in dataclasses.fields(cls) if "option" in f.metadata}


def flag_of(name: str, spec: Spec) -> str:
    """The option's command-line flag."""
    return spec.flag or "--" + name.replace("_", "-")


def _with_reason(parse: Callable[[str], object], why: str) -> Callable[[str], object]:
    if not why:
        return parse

    def checked(text: str):
        try:
            return parse(text)
        except argparse.ArgumentTypeError as exc:
            if "must be <" in str(exc):  # the upper bounds carry reasons; the lower ones say what the value is
                raise argparse.ArgumentTypeError(f"{exc} ({why})") from None
            raise

    checked.__name__ = getattr(parse, "__name__", "value")
    return checked


def argtype(spec: Spec) -> Callable[[str], object] | None:
    """The argparse type of an option (None for switches and choices)."""
    if spec.parse is not None:
        return _with_reason(spec.parse, spec.why)
    if spec.kind in ("float", "int"):
        return _with_reason(flags.number(low=spec.low, high=spec.high, low_open=spec.low_open, high_open=spec.high_open,
                                         integer=spec.kind == "int"), spec.why)
    return {"seed": flags.seed, "in_file": flags.input_file, "out_file": flags.output_file, "out_dir": flags.output_dir,
            "video_file": flags.video_file, "text": str}.get(spec.kind)


def _shown(value) -> str:
    if isinstance(value, tuple):
        return " ".join(_shown(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def help_text(spec: Spec, default) -> str:
    """The help line: the text, then the unit, range and default in parentheses."""
    if spec.kind == "bool":
        return spec.help
    parts = [p for p in (spec.unit, spec.range_text() and f"in {spec.range_text()}") if p]
    if default is not None:
        parts.append(f"default {_shown(default)}")
    text = spec.help + (f" ({'; '.join(parts)})" if parts else "")
    return text.replace("%", "%%")


def add_arguments(parser: argparse.ArgumentParser, cls) -> None:
    """Add the options of ``cls`` to ``parser``, in declaration order."""
    groups, exclusive = {}, {}
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("option")
        if spec is None:
            continue
        target = parser
        if spec.group:
            if spec.group not in groups:
                groups[spec.group] = parser.add_argument_group(spec.group)
            target = groups[spec.group]
        if spec.exclusive:
            if spec.exclusive not in exclusive:
                exclusive[spec.exclusive] = target.add_mutually_exclusive_group()
            target = exclusive[spec.exclusive]
        kw = {"dest": f.name, "help": help_text(spec, f.default)}
        if spec.kind == "bool":
            kw["action"] = "store_true"
        else:
            kw["default"] = list(f.default) if isinstance(f.default, tuple) else f.default
            if spec.kind == "choice":
                kw["choices"] = spec.choices
            else:
                kw["type"] = argtype(spec)
            for k in ("nargs", "metavar"):
                if getattr(spec, k):
                    kw[k] = getattr(spec, k)
            if spec.nargs == "append":
                kw["action"] = kw.pop("nargs")
        target.add_argument(flag_of(f.name, spec), **kw)


def parser(cls, description: str | None = None) -> argparse.ArgumentParser:
    """A script's command line: an argparse parser with every option of ``cls``.

    ``description`` (the script's docstring) is shown as written.
    """
    ap = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(ap, cls)
    return ap


def check(name: str, spec: Spec, value, default=None):
    """One value checked by its option's rule (the command line's), converted.

    Raises:
        OptionError: naming the flag and the rule.
    """
    flag = flag_of(name, spec)
    if value is None and (default is None or spec.none_ok):
        return None
    if spec.nargs in ("+", "*", "append"):
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise OptionError(f"{flag}: must be a list of values, got {value!r}")
        items = tuple(check(name, dataclasses.replace(spec, nargs=None), v) for v in value)
        if spec.nargs in ("+", "append") and not items:
            raise OptionError(f"{flag}: needs at least one value")
        if spec.distinct:
            seen = [v for i, v in enumerate(items) if v in items[:i]]
            if seen:
                raise OptionError(f"{flag}: each value at most once, got {_shown(seen[0])} twice "
                                  f"({' '.join(_shown(v) for v in items)})")
        return items
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise OptionError(f"{flag}: must be true or false, got {value!r}")
        return value
    if spec.kind == "choice":
        if value not in spec.choices:
            raise OptionError(f"{flag}: must be one of {list(spec.choices)}, got {value!r}")
        return value
    if spec.kind in ("float", "int", "seed") and (isinstance(value, bool) or not isinstance(value, (int, float, str))):
        raise OptionError(f"{flag}: must be {'a number' if spec.kind == 'float' else 'an integer'}, got {value!r}")
    if spec.kind in ("int", "seed") and isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        raise OptionError(f"{flag}: must be an integer, got {value!r}")
    parse = argtype(spec)
    if parse is None:
        return value
    try:
        out = parse(str(int(value)) if spec.kind in ("int", "seed") and isinstance(value, float) else str(value))
    except argparse.ArgumentTypeError as exc:
        raise OptionError(f"{flag}: {exc}") from None
    return out


def from_kwargs(cls, kwargs: dict):
    """An options object from ``run(**kwargs)``, every given value checked (``check``); the rest are the defaults.

    Raises:
        TypeError: a keyword that is no option.
        OptionError: a value an option refuses.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(kwargs) - set(fields))
    if unknown:
        raise TypeError(f"unknown option(s) {unknown}; options: {sorted(fields)}")
    values = {}
    for name, f in fields.items():
        spec = f.metadata.get("option")
        if name in kwargs:
            values[name] = kwargs[name] if spec is None else check(name, spec, kwargs[name], f.default)
        elif spec is not None and f.default is not None and spec.kind in ("in_file", "out_file", "out_dir", "video_file"):
            values[name] = check(name, spec, f.default)  # a default path must be usable too (writable, ...)
    return cls(**values)


def within_budget(what: str, estimate: float, budget: float, *, unit: str, why: str) -> None:
    """Refuse a run whose estimated size exceeds its budget, before any work.

    Raises:
        OptionError: ``what`` would need ``estimate`` (more than ``budget``), with the reason for the budget.
    """
    if not estimate <= budget:
        raise OptionError(f"{what}: this run would need about {estimate:.3g} {unit}, more than the budget of {budget:.3g} "
                          f"{unit} ({why}); shorten it")


def command_line(script: str, options) -> str:
    """``python <script>`` plus every option of ``options`` (an options object) that is off its default."""
    args = ["python", script]
    for f in dataclasses.fields(options):
        spec, value = f.metadata.get("option"), getattr(options, f.name)
        if spec is None or value == f.default:
            continue
        if spec.kind == "bool":
            args += [flag_of(f.name, spec)] if value else []
        elif value is not None and spec.nargs == "append":
            for v in value:
                args += [flag_of(f.name, spec), _shown(v)]
        elif value is not None:
            args += [flag_of(f.name, spec), _shown(value)]
    return " ".join(args)


def markdown(cls) -> str:
    """The options of ``cls`` as a Markdown table (flag, default, unit, range, meaning and reason)."""
    rows = ["| flag | default | unit | range | meaning |", "| --- | --- | --- | --- | --- |"]
    for f in dataclasses.fields(cls):
        s = f.metadata.get("option")
        if s is None:
            continue
        default = "" if f.default is None or s.kind == "bool" else f"`{_shown(f.default)}`"
        rng = s.range_text() or (", ".join(f"`{c}`" for c in s.choices) if s.choices else "")
        meaning = s.help + (f" (bounds: {s.why})" if s.why else "")
        rows.append(f"| `{flag_of(f.name, s)}` | {default} | {s.unit} | {rng} | {meaning.replace('|', '/')} |")
    return "\n".join(rows) + "\n"
