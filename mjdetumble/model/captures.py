"""Seeded random captures (issue 25): variants of the packaged cases with random initial motion, as case TOML.

One capture is a packaged case whose initial motion is drawn at random (``DISTRIBUTION``):

- the base angular velocity gets a direction uniform on the sphere and the case's norm times U[0.5, 2];
- each selected-joint rate is scaled by its own U[0.5, 1.5], and two of them (distinct, at random) change sign;
- the base linear velocity is turned by a uniformly random rotation (norm kept);
- everything else (angles, joints, closure guess, duration, range, solver and tracker settings, limits)
  is the case's; the ``[reference]`` table (the paper's printed values) is dropped, the description says
  where the capture comes from, and ``[trajectory].start`` is ``"auto"``: the planner chooses the family
  and the range (``planning.capture``: the paper's family was tuned to the paper's two captures, not to
  these; the start term and every other planner setting stay the case's).

Capture ``k`` of case ``c`` under seed ``s`` has its own generator (``capture_rng``), so it is the same
whatever the number of captures drawn with it: ``draw_one(s, c, k)`` gives it alone.

A draw the validation refuses is drawn again from the same generator (at most ``MAX_DRAWS`` draws). This
module always checks the case schema (``case_from_dict``: e.g. a rate above 1 rad/s); the closure and the
conditioning of the selected joints are ``analytic.initial.initial_state``'s, a higher layer, so they come in
through ``accept``: ``scripts/captures.py`` passes ``lambda case: initial_state(model, case)``.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import json
import math
import numbers
import re
import tomllib
from collections.abc import Callable, Iterable
from importlib import resources
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import AUTO, Case, CaseError, case_from_dict, packaged_cases
from mjdetumble.model.rotations import quat_to_matrix
from mjdetumble.util.atomic import atomic_write_text

CAPTURE_FORMAT = "mjdetumble-captures/1"  # the index's format tag; a change of the distribution bumps it
MAX_DRAWS = 100  # draws per capture, the first included, before giving up
OMEGA_SCALE = (0.5, 2.0)  # base angular velocity norm factor, uniform
RATE_SCALE = (0.5, 1.5)  # selected-rate factor, uniform, one per joint
N_FLIPS = 2  # selected rates that change sign
DISTRIBUTION = (
    "base angular velocity: uniform direction, the case's norm x U[0.5, 2]; selected rates: each x U[0.5, 1.5], "
    "two distinct ones sign-flipped; base linear velocity: uniformly random rotation (norm kept); the rest as the "
    "case, [reference] dropped, [trajectory].start = auto"
)
_DRAWN = ("base_angular_velocity", "selected_rate", "base_linear_velocity")  # the keys a draw changes

Accept = Callable[[Case], object]


class CaptureError(CaseError):
    """No acceptable capture within ``MAX_DRAWS`` draws, or a bad request (seed, count, case name)."""


@dataclasses.dataclass(frozen=True)
class Capture:
    """One drawn capture.

    Attributes:
        name: ``capture_s{seed}_{case}_{index:03d}`` (also the TOML file's stem).
        case: the parent (packaged) case's name.
        index: the capture's index among the captures of its case, from 0.
        seed: the seed it was drawn with.
        data: the case data, ready for TOML (``write_toml``) or ``case_from_dict`` (``capture_case``).
        draws: how many draws it took (1: the first was accepted).
    """

    name: str
    case: str
    index: int
    seed: int
    data: dict
    draws: int = 1


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def draw_capture(base: dict, rng: np.random.Generator) -> dict:
    """One draw of the distribution from a parsed case (not validated).

    The draws come from ``rng`` in a fixed order: the angular velocity's direction (3 normals) and norm factor,
    the 8 rate factors, the 2 flipped indices, the rotation (a unit quaternion from 4 normals, uniform on the
    rotations).

    Args:
        base: a parsed case TOML (e.g. ``tomllib.loads`` of mjdetumble/model/data/cases/case1.toml); not changed.
        rng: the generator.

    Returns:
        A new dict: ``base`` with the three drawn velocities (lists of floats), without ``reference``, and with
        ``[trajectory].start = "auto"``.
    """
    out = copy.deepcopy({k: v for k, v in base.items() if k != "reference"})
    w0 = np.asarray(base["base_angular_velocity"], float)
    direction = _unit(rng.standard_normal(3))
    w = direction * np.linalg.norm(w0) * rng.uniform(*OMEGA_SCALE)
    rates = np.asarray(base["selected_rate"], float) * rng.uniform(*RATE_SCALE, size=len(base["selected_rate"]))
    flips = rng.choice(len(rates), size=N_FLIPS, replace=False)
    rates[flips] = -rates[flips]
    q = _unit(rng.standard_normal(4))  # uniform on S^3: a uniformly random rotation
    v = quat_to_matrix(q) @ np.asarray(base.get("base_linear_velocity", [0.0, 0.0, 0.0]), float)
    out["base_angular_velocity"] = [float(x) for x in w]
    out["selected_rate"] = [float(x) for x in rates]
    out["base_linear_velocity"] = [float(x) for x in v]
    out["trajectory"] = {**base.get("trajectory", {}), "start": AUTO}  # the planner's choice (module docstring)
    return out


def _case_name(case: str) -> str:
    """The packaged case's name (``"1"`` -> ``"case1"``).

    Raises:
        CaptureError: not a packaged case.
    """
    name = str(case)
    name = name if name.startswith("case") else f"case{name}"
    if name not in packaged_cases():
        raise CaptureError(f"unknown case {case!r}; captures are drawn from the packaged cases {packaged_cases()}")
    return name


@functools.lru_cache(maxsize=None)
def _parent_text(name: str) -> str:
    return resources.files("mjdetumble").joinpath(f"model/data/cases/{name}.toml").read_text()


def _parent_data(name: str) -> dict:
    """The parsed TOML of a packaged case (a fresh copy)."""
    return tomllib.loads(_parent_text(name))


def _case_key(name: str) -> int:
    """A case's part of the seed: its name's hash, so a capture does not depend on which cases are drawn with it."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "big")


def _check_count(what: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise CaptureError(f"{what} must be an integer >= 0, got {value!r}")
    return int(value)


def capture_rng(seed: int, case: str, k: int) -> np.random.Generator:
    """The generator of capture ``k`` of ``case`` (``default_rng([seed, hash of the case name, k])``).

    Raises:
        CaptureError: a negative or non-integer seed or index, an unknown case.
    """
    seed, k = _check_count("seed", seed), _check_count("capture index", k)
    return np.random.default_rng([seed, _case_key(_case_name(case)), k])


def capture_name(seed: int, case: str, k: int) -> str:
    """``capture_s{seed}_{case}_{k:03d}``."""
    return f"capture_s{seed}_{case}_{k:03d}"


def draw_one(seed: int, case: str, k: int, accept: Accept | None = None) -> Capture:
    """Capture ``k`` of a packaged case under ``seed`` (the same as in any ``draw_captures`` that holds it).

    Args:
        seed: the seed, >= 0.
        case: a packaged case (``"case1"`` or ``"1"``).
        k: the capture's index among its case's captures, >= 0.
        accept: the validation beyond the schema: called with each schema-valid draw's ``Case``; raising
            ``CaseError`` refuses the draw (its return value is ignored). ``scripts/captures.py`` passes
            ``lambda case: initial_state(model, case)`` (closure and conditioning). None: the schema only.

    Returns:
        The capture: the first draw from ``capture_rng(seed, case, k)`` that passes.

    Raises:
        CaptureError: ``MAX_DRAWS`` draws refused (the message gives the last reason), or a bad argument.
    """
    case = _case_name(case)
    rng = capture_rng(seed, case, k)
    name = capture_name(seed, case, k)
    base = _parent_data(case)
    description = f"Random capture {k} of {case}, seed {seed} ({CAPTURE_FORMAT}); {case}: {base.get('description', '')}"
    last = None
    for attempt in range(1, MAX_DRAWS + 1):
        data = draw_capture(base, rng)
        data["description"] = description
        try:
            built = case_from_dict(data, name=name, source=f"random capture {k} of {case}, seed {seed}")
            if accept is not None:
                accept(built)
        except CaseError as exc:
            last = exc
            continue
        return Capture(name=name, case=case, index=k, seed=seed, data=_description_first(data), draws=attempt)
    raise CaptureError(f"{name}: all {MAX_DRAWS} draws were refused; the last: {last}")


def _description_first(data: dict) -> dict:
    """``data`` with ``description`` first (where a case file has it)."""
    return {"description": data["description"], **{k: v for k, v in data.items() if k != "description"}}


def split(n: int, m: int) -> list[int]:
    """``n`` captures over ``m`` cases: as even as possible, the first cases take the remainder."""
    return [n // m + (i < n % m) for i in range(m)]


def draw_captures(seed: int, n: int, *, cases: Iterable[str] = ("case1", "case2"),
                  accept: Accept | None = None) -> list[Capture]:
    """``n`` captures, split evenly over ``cases`` in order (the first cases take the remainder).

    For n = 48 over case1, case2: captures 0..23 of case1, then 0..23 of case2. Capture ``k`` of a case
    is ``draw_one(seed, case, k, accept)``, so it does not depend on ``n`` or on the other cases.

    Args:
        seed: the seed, >= 0.
        n: how many captures, >= 0.
        cases: packaged case names, distinct.
        accept: the validation beyond the schema (see ``draw_one``).

    Returns:
        The captures, case by case.

    Raises:
        CaptureError: a bad argument, or a capture with ``MAX_DRAWS`` refused draws.
    """
    names = [_case_name(c) for c in cases]
    if not names:
        raise CaptureError("no cases to draw captures from")
    dup = sorted({c for c in names if names.count(c) > 1})
    if dup:
        raise CaptureError(f"case(s) {dup} given more than once")
    _check_count("seed", seed)
    counts = split(_check_count("n", n), len(names))
    return [draw_one(seed, c, k, accept) for c, count in zip(names, counts, strict=True) for k in range(count)]


def capture_case(capture: Capture) -> Case:
    """The capture as a validated Case (name: the capture's name).

    Raises:
        CaseError: the data break the case schema (not for a capture from ``draw_one``).
    """
    return case_from_dict(capture.data, name=capture.name,
                          source=f"random capture {capture.index} of {capture.case}, seed {capture.seed}")


# --- TOML output: the flat structure of a case file (no TOML writer among the dependencies) ----------------------
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(s: str) -> str:
    # JSON's escapes (\" \\ \b \f \n \r \t \u00XX) are TOML's; DEL must be escaped in TOML, not in JSON
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key)


def _toml_value(v, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        return repr(float(v))  # the shortest repr that reads back to the same float; TOML spells inf and nan alike
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, where) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x, where)}" for k, x in v.items()) + "}"
    raise TypeError(f"{where}: cannot write a {type(v).__name__} to TOML")


def _toml_table(lines: list[str], path: tuple[str, ...], table: dict) -> None:
    if path:
        lines += ["", "[" + ".".join(_toml_key(p) for p in path) + "]"]
    for k, v in table.items():
        if not isinstance(v, dict):
            lines.append(f"{_toml_key(k)} = {_toml_value(v, '.'.join((*path, k)))}")
    for k, v in table.items():
        if isinstance(v, dict):
            _toml_table(lines, (*path, k), v)


def to_toml(data: dict, *, header: Iterable[str] = ()) -> str:
    """Case data as TOML text that ``tomllib`` reads back equal (floats bit-identical, ints stay ints).

    Top-level keys first, then each table (``[pso]``, ``[tracker]``, ...; nested tables as ``[a.b]``);
    lists become inline arrays.

    Args:
        data: parsed-TOML-like data (str keys; bool, int, float, str, list and dict values).
        header: comment lines for the top (without the ``#``).

    Raises:
        TypeError: a value TOML cannot hold (None, an object).
    """
    lines = [f"# {h}".rstrip() for h in header]
    _toml_table(lines, (), data)
    return "\n".join(lines) + "\n"


def capture_toml(capture: Capture) -> str:
    """The capture's case file: a header saying how it was drawn, then the data (``to_toml``)."""
    header = [
        f"Random capture {capture.index} of {capture.case}, seed {capture.seed} ({CAPTURE_FORMAT}, "
        f"mjdetumble.model.captures; draw {capture.draws} of at most {MAX_DRAWS}).",
        f"Distribution: {DISTRIBUTION}.",
        "Units: rad, rad/s, m/s, s. Written by scripts/captures.py; load with --case-file.",
    ]
    return to_toml(capture.data, header=header)


def write_toml(capture: Capture, path: str | Path) -> Path:
    """Write the capture's case file atomically.

    ``load_case(path)`` then gives ``capture_case(capture)``, named after the file's stem.

    Returns:
        The path.
    """
    return atomic_write_text(path, capture_toml(capture))


# --- the index of a set of captures: what this layer can say about each ------------------------------------------
def capture_summary(capture: Capture) -> dict:
    """What the model layer can say about a capture (no closure, no momenta).

    Returns:
        name, case, index, file, digest, draws, base_angular_velocity_norm (rad/s), base_angular_velocity_scale
        (over the case's), base_angular_velocity_turn_deg (angle to the case's), rate_scale (8 factors,
        |capture| / |case|) and flipped (the joints whose rate changed sign).
    """
    parent = _parent_data(capture.case)
    w0, w = np.asarray(parent["base_angular_velocity"], float), np.asarray(capture.data["base_angular_velocity"], float)
    r0, r = np.asarray(parent["selected_rate"], float), np.asarray(capture.data["selected_rate"], float)
    cos = float(np.clip(_unit(w0) @ _unit(w), -1.0, 1.0))
    return {
        "name": capture.name,
        "case": capture.case,
        "index": capture.index,
        "file": f"{capture.name}.toml",
        "digest": capture_case(capture).digest,
        "draws": capture.draws,
        "base_angular_velocity_norm": float(np.linalg.norm(w)),
        "base_angular_velocity_scale": float(np.linalg.norm(w) / np.linalg.norm(w0)),
        "base_angular_velocity_turn_deg": math.degrees(math.acos(cos)),
        "rate_scale": [float(x) for x in np.abs(r) / np.abs(r0)],
        "flipped": [s for s, a, b in zip(capture.data["selected"], r0, r, strict=True) if np.sign(a) != np.sign(b)],
    }


def capture_index(captures: list[Capture], *, seed: int, cases: Iterable[str]) -> dict:
    """The index of a set of captures (``captures.json``).

    Returns:
        format tag, seed, n, cases, distribution, max_draws, and one ``capture_summary`` per capture.
    """
    return {
        "format": CAPTURE_FORMAT,
        "seed": seed,
        "n": len(captures),
        "cases": list(cases),
        "distribution": DISTRIBUTION,
        "max_draws": MAX_DRAWS,
        "captures": [capture_summary(c) for c in captures],
    }
