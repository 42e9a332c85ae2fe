"""Declarative schemas for the project's input files: strict types, ranges, no unknown keys.

A ``Table`` lists its ``Field`` s; ``Table.check`` validates parsed TOML (or JSON) against it and
returns the data with defaults filled in. The rules are the same for every file:

- an unknown key or table is an error that names it and suggests the nearest valid key;
- types are strict: a bool is not a number, a float is not an integer, a string is not a list;
- every number is finite and inside the field's documented range (the range's reason is in the
  field's ``doc``);
- list fields have a fixed length.

Cross-field rules (joint sets, the triangle inequality, unit quaternions) are checked by the
loaders after the per-field check. ``markdown`` renders a table of a schema for docs/inputs.md,
so the documentation comes from the schema itself.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers

REQUIRED = object()  # the default of a field that must be given

_KINDS = ("number", "integer", "string", "numbers", "strings", "table", "any-table")


class SchemaError(ValueError):
    """An input file breaks its schema; the message names the file, the key path and the rule."""


@dataclasses.dataclass(frozen=True)
class Field:
    """One key of a table.

    Attributes:
        key: the key.
        kind: "number" (int or float), "integer", "string", "numbers" / "strings" (lists),
            "table" (checked by ``table``), or "any-table" (a table checked elsewhere, named in doc).
        unit: SI unit for people ("" if dimensionless).
        doc: meaning, and the reason for the range.
        default: the value when absent; ``REQUIRED`` if it must be given.
        low, high: inclusive bounds of every number (None: unbounded on that side).
        low_open: the low bound is exclusive (x > low).
        high_open: the high bound is exclusive (x < high).
        length: the length of a list field (None: any length of at least one).
        table: the schema of a "table" field.
    """

    key: str
    kind: str
    unit: str = ""
    doc: str = ""
    default: object = REQUIRED
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    length: int | None = None
    table: "Table | None" = None

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"unknown field kind {self.kind!r}")

    def range_text(self) -> str:
        """The range as people read it, e.g. ``(0, 90)`` or ``>= 2``."""
        if self.low is None and self.high is None:
            return ""
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.low is None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"


@dataclasses.dataclass(frozen=True)
class Table:
    """A table of fields: the schema of a file or of one of its tables."""

    name: str
    fields: tuple[Field, ...]
    doc: str = ""

    def field(self, key: str) -> Field:
        """The field of ``key`` (KeyError if there is none)."""
        for f in self.fields:
            if f.key == key:
                return f
        raise KeyError(key)

    def keys(self) -> list[str]:
        """The valid keys, in schema order."""
        return [f.key for f in self.fields]

    def check(self, data, *, where: str, path: str = "") -> dict:
        """Validate ``data`` and return it with defaults filled in.

        Args:
            data: the parsed table.
            where: the file, for messages ("case file my.toml").
            path: the key path of this table ("pso" for ``[pso]``; "" at the top).

        Returns:
            A new dict: every field of the schema (defaults filled), nested tables checked.

        Raises:
            SchemaError: on the first rule broken.
        """
        if not isinstance(data, dict):
            raise SchemaError(f"{where}: {_label(path) if path else 'the file'} must be a table, got {_type(data)}")
        known = {f.key: f for f in self.fields}
        for key in data:
            if key not in known:
                near = _nearest(str(key), list(known))
                hint = f"; did you mean {near[0]!r}?" if near else f"; valid keys: {', '.join(known)}"
                raise SchemaError(f"{where}: unknown key {_label(_join(path, str(key)))}{hint}")
        out = {}
        for f in self.fields:
            if f.key not in data and f.kind == "table" and f.default is not REQUIRED:
                out[f.key] = f.table.check({}, where=where, path=_join(path, f.key))  # its own defaults
                continue
            if f.key not in data:
                if f.default is REQUIRED:
                    raise SchemaError(f"{where}: missing key {_label(_join(path, f.key))} ({f.doc or f.kind})")
                if f.default is not None:
                    out[f.key] = f.default
                continue
            out[f.key] = _check_value(f, data[f.key], where, _join(path, f.key))
        return out


def _nearest(key: str, valid: list[str]) -> list[str]:
    """The valid key closest to a typo: by edit similarity, else one that the key starts with (``pso_settings``)."""
    near = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
    return near or sorted((v for v in valid if len(v) >= 2 and key.startswith(v)), key=len, reverse=True)[:1]


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _label(path: str) -> str:
    """A key path as people write it: ``'duration'``, ``[pso].particles``, ``[bodies.B2].mass``."""
    table, _, leaf = path.rpartition(".")
    return f"[{table}].{leaf}" if table else repr(leaf)


def _type(v) -> str:
    return f"{type(v).__name__} {v!r}" if not isinstance(v, (dict, list)) else type(v).__name__


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _check_number(f: Field, v, where: str, path: str, integer: bool):
    if integer and not (isinstance(v, numbers.Integral) and not isinstance(v, bool)):
        raise SchemaError(f"{where}: {_label(path)} must be an integer, got {_type(v)}")
    if not _is_number(v):
        raise SchemaError(f"{where}: {_label(path)} must be a number, got {_type(v)}")
    x = float(v)
    if not math.isfinite(x):
        raise SchemaError(f"{where}: {_label(path)} must be finite, got {v!r}")
    lo_bad = f.low is not None and (x <= f.low if f.low_open else x < f.low)
    hi_bad = f.high is not None and (x >= f.high if f.high_open else x > f.high)
    if lo_bad or hi_bad:
        why = f" ({f.doc})" if f.doc else ""
        raise SchemaError(f"{where}: {_label(path)} = {v!r} is outside {f.range_text()} {f.unit}{why}")
    return int(v) if integer else x


def _check_value(f: Field, v, where: str, path: str):
    label = _label(path)
    if f.kind == "number":
        return _check_number(f, v, where, path, integer=False)
    if f.kind == "integer":
        return _check_number(f, v, where, path, integer=True)
    if f.kind == "string":
        if not isinstance(v, str):
            raise SchemaError(f"{where}: {label} must be a string, got {_type(v)}")
        return v
    if f.kind in ("numbers", "strings"):
        if not isinstance(v, list):
            raise SchemaError(f"{where}: {label} must be a list, got {_type(v)}")
        if (f.length is not None and len(v) != f.length) or not v:
            raise SchemaError(f"{where}: {label} must have {f.length or 'at least 1'} entries, got {len(v)}")
        if f.kind == "strings":
            bad = [x for x in v if not isinstance(x, str)]
            if bad:
                raise SchemaError(f"{where}: {label} must hold strings, got {_type(bad[0])}")
            return list(v)
        return [_check_number(f, x, where, f"{path}[{i}]", integer=False) for i, x in enumerate(v)]
    if f.kind == "table":
        return f.table.check(v, where=where, path=path)
    if not isinstance(v, dict):  # any-table
        raise SchemaError(f"{where}: {label} must be a table, got {_type(v)}")
    return v


def markdown(table: Table, *, title: str | None = None) -> str:
    """A Markdown table of a schema and its nested tables (key, type, unit, range, default, meaning)."""
    lines = [f"### {title or table.name}", ""] + ([table.doc, ""] if table.doc else [])
    lines += ["| key | type | unit | range | default | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    nested = []
    for f in table.fields:
        kind = f.kind if f.length is None else f"{f.kind}[{f.length}]"
        if f.kind == "table":
            kind = f"table `[{f.key}]`"
            nested.append(f)
        default = "required" if f.default is REQUIRED else ("none" if f.default is None else f"`{f.default!r}`")
        doc = f.doc
        if f.kind == "table":
            default = "required" if f.default is REQUIRED else "its keys' defaults"
            doc = f.doc or f.table.doc
        lines.append(f"| `{f.key}` | {kind} | {f.unit} | {f.range_text()} | {default} | {doc} |")
    text = "\n".join(lines) + "\n"
    seen = set()
    for f in nested:
        if f.table.name in seen:
            continue
        seen.add(f.table.name)
        text += "\n" + markdown(f.table, title=f"{title or table.name}: {f.table.name}")
    return text
