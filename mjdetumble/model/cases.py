"""Detumbling cases (paper section 4) as validated data, loaded from TOML by name or path."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from mjdetumble.model.params import JOINT_NAMES, N_JOINTS
from mjdetumble.model.schema import Field, SchemaError, Table
from mjdetumble.util.flags import UnreadableFile, read_text


class CaseError(SchemaError):
    """A case file is malformed; the message names the file, the key and the rule."""


_ANGLE = 2 * math.pi  # (rad) |angle| bound: a larger value is a degrees-for-radians typo
_RATE = 1.0  # (rad/s) |rate| bound: the paper's joint rates are 0.01-0.14 rad/s, its base rates ~5e-3
PSO_DEFAULTS = {"particles": 100, "inertia": 0.8, "c1": 1.5, "c2": 1.5, "goal": 1e-8}  # the paper's settings
TRACKER_DEFAULTS = {"kp": 50.0, "kd": 5.0}  # the paper's gains (eq. 44)
# (N m) default joint-torque limit of every actuator. [choice]: the upper part of "tens to a few hundred
# N m" a space-manipulator joint gives (issue 20; no joint datasheet was consulted), and the limit at which
# both paper cases stay plannable in the natural-start family (docs/planning.md, "Torque limits").
JOINT_TORQUE_DEFAULT = 250.0
_TORQUE_MAX = 1e6  # (N m) largest accepted limit: larger is a unit typo (and 1e6 already means "unlimited" here)
AUTO = "auto"  # [trajectory].start: the planner chooses the family (planning.capture)
# (deg) the widest half-range of an "auto" case that states no max_range_deg [choice]: a space arm's joints
# travel far more (+-170 deg is common), and the capture suite's range-limited captures need 30-60 deg
# (docs/planning.md, "Captures")
AUTO_MAX_RANGE_DEG = 85.0
# (deg) the smallest joint half-range of a case [choice]. The joints must turn the system's principal axes onto the
# angular momentum: the paper's cases use 15 and 30 deg with the momentum 15 and 24 deg off the major axis, and the
# capture planner skips ranges below half that angle (planning.capture, skip_below). Measured (plan.py --range-deg,
# Case 1, gn, seed 0, 130-140 s each): at 3 deg the planner stops at J = 4.1e-2, at 1 deg at J = 9.9e-2 (goal 1e-8);
# below 1 deg a plan only drives the joints ever faster (range_deg = 1e-12: a 2.9e14 N m plan after 85 s).
RANGE_MIN_DEG = 1.0
# (s) the shortest maneuver [choice]: the joint torques grow as 1/T^2 (Case 1's 60 s plan needs 5.4 N m, in 1 s it
# would need 19 kN m, far over the tens to hundreds of N m of a space-manipulator joint), and a shorter maneuver is
# over before the fastest brake the hold test tries (1 s, planning.hold.BRAKE_TIMES)
DURATION_MIN_S = 1.0
START_MODES = ("natural", "rest", "brake", AUTO)  # the trajectory family's start (see TRAJECTORY_SCHEMA)
TRAJECTORY_DEFAULTS = {"start": "natural", "start_term_s": 12.0}

PSO_SCHEMA = Table("pso", (
    Field("particles", "integer", "", "swarm size", PSO_DEFAULTS["particles"], low=2, high=10_000),
    Field("inertia", "number", "", "particle inertia weight (a swarm diverges well above 1)", PSO_DEFAULTS["inertia"],
          low=0, high=1.5, low_open=True),
    Field("c1", "number", "", "cognitive coefficient", PSO_DEFAULTS["c1"], low=0, high=4, low_open=True),
    Field("c2", "number", "", "social coefficient", PSO_DEFAULTS["c2"], low=0, high=4, low_open=True),
    Field("goal", "number", "", "cost J at which the planners stop (J lies in [0, 1])", PSO_DEFAULTS["goal"],
          low=0, high=1, low_open=True, high_open=True),
), doc="The paper's PSO settings; `goal` is every planner's goal.")
TRACKER_SCHEMA = Table("tracker", (
    Field("kp", "number", "1/s^2", "proportional gain of the computed-torque law", TRACKER_DEFAULTS["kp"],
          low=0, high=1e4, low_open=True),
    Field("kd", "number", "1/s", "derivative gain", TRACKER_DEFAULTS["kd"], low=0, high=1e3, low_open=True),
), doc="Gains of the paper's computed-torque tracker (eq. 44).")
REFERENCE_SCHEMA = Table("reference", (
    Field("remaining_angle", "numbers", "rad", "the paper's printed remaining-joint angles", None, length=6,
          low=-_ANGLE, high=_ANGLE),
    Field("remaining_rate", "numbers", "rad/s", "the paper's printed remaining-joint rates", None, length=6,
          low=-_RATE, high=_RATE),
    Field("target_angular_velocity", "numbers", "rad/s", "the paper's printed target angular velocity", None,
          length=3, low=-_RATE, high=_RATE),
    Field("tracking_error_deg_s", "number", "deg/s", "the paper's printed tracking error", None, low=0),
), doc="The paper's derived values, for comparison only (they enter no computation but the axis search).")
LIMITS_SCHEMA = Table("limits", (
    Field("joint_torque_nm", "number", "N m", "torque limit of every joint actuator, |u| <= this (default: the upper "
          "part of the tens to a few hundred N m of a space-manipulator joint [choice], see docs/planning.md)",
          JOINT_TORQUE_DEFAULT, low=0, high=_TORQUE_MAX, low_open=True),
    Field("joint_torque_per_joint_nm", "numbers", "N m", "per-joint limits H2..H15, overriding `joint_torque_nm`",
          None, length=14, low=0, high=_TORQUE_MAX, low_open=True),
), doc="Actuator limits: the planner, the MuJoCo plant and the tracker all use them.")
TRAJECTORY_SCHEMA = Table("trajectory", (
    Field("start", "string", "", "start of the selected joints: `natural` (their zero-torque acceleration at t0, "
          "carried by a start term, so u(0) = 0), `rest` (the paper's theta_ddot(0) = 0) or `brake` (the natural "
          "start, with the capture rates braked to zero within `start_term_s`); `auto`: the planner chooses among "
          "`brake` and `natural` and the range up to `max_range_deg` (planning.capture; the plan records its choice)",
          TRAJECTORY_DEFAULTS["start"]),
    Field("start_term_s", "number", "s", "length t_b of the start term of the `natural` start, or the brake time of "
          "`brake` (below `duration`)", TRAJECTORY_DEFAULTS["start_term_s"], low=0, high=3600, low_open=True),
), doc="The trajectory family (docs/planning.md); a plan is only valid in the family it was made in.")
CASE_SCHEMA = Table("case file", (
    Field("description", "string", "", "one line for people", ""),
    Field("duration", "number", "s", "maneuver time tf - t0 (the paper: 60 s; over an hour is a unit typo; at least "
          f"{DURATION_MIN_S:g} s [choice]: the joint torques grow as 1/T^2, in 1 s 3600 times a 60 s plan's, and a "
          "shorter maneuver is over before the hold test's fastest brake)", low=DURATION_MIN_S, high=3600),
    Field("range_deg", "number", "deg", "half-range of every selected joint about its initial angle (at least "
          f"{RANGE_MIN_DEG:g} deg [choice]: the joints must turn the principal axes onto the momentum, 15 and 24 deg "
          "apart in the paper's cases, which use 15 and 30 deg; Case 1 at 1 deg ends at J = 0.099; a range of 1e-12 deg "
          "gave a 2.9e14 N m plan)", low=RANGE_MIN_DEG, high=90, high_open=True),
    Field("max_range_deg", "number", "deg", "the widest half-range a plan may use when `range_deg` does not reach the "
          f"goal (absent: `range_deg`, or {AUTO_MAX_RANGE_DEG:g} with the `auto` start; at least `range_deg`)", None,
          low=RANGE_MIN_DEG, high=90, high_open=True),
    Field("selected", "strings", "", "the 8 prescribed joints (H2..H15), independent at t0"),
    Field("selected_angle", "numbers", "rad", "initial angles of the selected joints, in `selected` order",
          length=8, low=-_ANGLE, high=_ANGLE),
    Field("selected_rate", "numbers", "rad/s", "initial rates of the selected joints (above 1 rad/s: a deg/s typo)",
          length=8, low=-_RATE, high=_RATE),
    Field("remaining", "strings", "", "the other six joints, ascending (optional, checked)", None),
    Field("remaining_guess", "numbers", "rad", "closure start of the remaining joints (picks the closure branch)",
          [0.0] * 6, length=6, low=-_ANGLE, high=_ANGLE),
    Field("base_angular_velocity", "numbers", "rad/s", "base angular velocity at t0, base frame (it and `selected_rate` "
          "not all zero: a capture at rest has no angular momentum, so no spin to make uniaxial: J = 0/0)", length=3,
          low=-_RATE, high=_RATE),
    Field("base_linear_velocity", "numbers", "m/s", "base CM velocity at t0, inertial frame (10 m/s: far beyond a "
          "capture)", [0.0, 0.0, 0.0], length=3, low=-10, high=10),
    Field("base_attitude", "numbers", "", "base attitude at t0, unit quaternion (w, x, y, z)", [1.0, 0.0, 0.0, 0.0],
          length=4, low=-1, high=1),
    Field("pso", "table", table=PSO_SCHEMA, default={}),
    Field("tracker", "table", table=TRACKER_SCHEMA, default={}),
    Field("reference", "table", table=REFERENCE_SCHEMA, default={}),
    Field("limits", "table", table=LIMITS_SCHEMA, default={}),
    Field("trajectory", "table", table=TRAJECTORY_SCHEMA, default={}),
    Field("thrusters", "any-table", "", "thruster overrides for the fuel study (checked by its thruster schema)", None),
), doc="A detumbling case (`mjdetumble/model/data/cases/*.toml`, or `--case-file`).")


@dataclasses.dataclass(frozen=True)
class Case:
    """One detumbling case.

    Attributes:
        name: case name (file stem for packaged cases).
        duration: maneuver time T = tf - t0, s.
        range_rad: half-range of every selected joint about its initial angle, rad.
        selected: (8,) indices of the prescribed joints (0 = H2 ... 13 = H15), in file order.
        selected_angle: (8,) initial angles of the selected joints, rad.
        selected_rate: (8,) initial rates of the selected joints, rad/s.
        remaining_guess: (6,) initial guess for the remaining joints' angles (closure start), rad.
        base_angular_velocity: (3,) base angular velocity at t0 in the base frame, rad/s.
        base_linear_velocity: (3,) base CM velocity at t0 in the inertial frame, m/s.
        base_attitude: (4,) base attitude quaternion (w, x, y, z) at t0.
        pso: PSO settings (particles, inertia, c1, c2, goal).
        tracker: tracking gains (kp, kd).
        reference: the paper's printed derived values, for comparison only.
        source: where the case was read from.
        digest: hash of the case data (ties plans to cases).
        limits: actuator limits (joint_torque_nm, joint_torque_per_joint_nm); see ``joint_torque_limit``.
        trajectory: the trajectory family's settings (start, start_term_s).
        max_range_rad: the widest half-range a plan may use, rad (None: ``range_rad`` only).
    """

    name: str
    duration: float
    range_rad: float
    selected: np.ndarray
    selected_angle: np.ndarray
    selected_rate: np.ndarray
    remaining_guess: np.ndarray
    base_angular_velocity: np.ndarray
    base_linear_velocity: np.ndarray
    base_attitude: np.ndarray
    pso: dict
    tracker: dict
    reference: dict
    source: str
    digest: str
    limits: dict = dataclasses.field(default_factory=lambda: {"joint_torque_nm": JOINT_TORQUE_DEFAULT})
    trajectory: dict = dataclasses.field(default_factory=lambda: dict(TRAJECTORY_DEFAULTS))
    max_range_rad: float | None = None

    @property
    def joint_torque_limit(self) -> np.ndarray:
        """(14,) joint-torque limits H2..H15, N m (``[limits]``: per joint if given, else one for all)."""
        per = self.limits.get("joint_torque_per_joint_nm")
        if per is not None:
            return np.array(per, float)
        return np.full(N_JOINTS, float(self.limits.get("joint_torque_nm", JOINT_TORQUE_DEFAULT)))

    @property
    def widest_range_rad(self) -> float:
        """The widest half-range a plan of this case may use, rad.

        ``max_range_deg``, else for an ``auto`` start ``AUTO_MAX_RANGE_DEG``, else ``range_deg`` (never below it).
        """
        if self.max_range_rad is not None:
            top = self.max_range_rad
        elif self.trajectory.get("start") == AUTO:
            top = math.radians(AUTO_MAX_RANGE_DEG)
        else:
            top = self.range_rad
        return max(top, self.range_rad)

    @property
    def remaining(self) -> np.ndarray:
        """(6,) indices of the joints that follow by closure, ascending."""
        return np.setdiff1d(np.arange(N_JOINTS), self.selected)

    @property
    def selected_names(self) -> list[str]:
        """Names of the selected joints, in case order."""
        return [JOINT_NAMES[i] for i in self.selected]

    @property
    def remaining_names(self) -> list[str]:
        """Names of the remaining joints, ascending."""
        return [JOINT_NAMES[i] for i in self.remaining]


def case_from_dict(data: dict, *, name: str, source: str = "<dict>") -> Case:
    """Validate parsed case data and build a Case.

    Args:
        data: the parsed TOML (see mjdetumble/model/data/cases/case1.toml for the format).
        name: the case's name.
        source: where it came from (for messages).

    Returns:
        The validated Case.

    Raises:
        CaseError: on anything ``CASE_SCHEMA`` refuses (unknown keys, wrong types, lengths,
            non-finite or out-of-range numbers), unknown or duplicated joint names, a wrong
            'remaining' set or a non-unit quaternion. (Independence and conditioning of the 8
            joints are checked by ``analytic.initial.initial_state``.)
    """
    where = f"case {name!r} ({source})"
    try:
        data = CASE_SCHEMA.check(data, where=where)
    except CaseError:
        raise
    except SchemaError as exc:
        raise CaseError(str(exc)) from None
    sel = data["selected"]
    unknown = [s for s in sel if s not in JOINT_NAMES]
    if unknown:
        raise CaseError(f"{where}: 'selected': unknown joint name(s) {unknown}; joints are H2..H15")
    dup = sorted({s for s in sel if sel.count(s) > 1})
    if dup:
        raise CaseError(f"{where}: 'selected': joint(s) {dup} selected more than once")
    if len(sel) != 8:
        kind = "over-constrains" if len(sel) > 8 else "under-constrains"
        raise CaseError(
            f"{where}: exactly 8 joints must be selected (the closed loop leaves 8 joint DOFs), "
            f"got {len(sel)}: that {kind} the loop"
        )
    selected = np.array([JOINT_NAMES.index(s) for s in sel])
    remaining = [JOINT_NAMES[i] for i in np.setdiff1d(np.arange(N_JOINTS), selected)]
    if data.get("remaining") is not None and list(data["remaining"]) != remaining:
        raise CaseError(f"{where}: 'remaining' {data['remaining']} must be the other six joints {remaining}")
    tj = data["trajectory"]
    if tj["start"] not in START_MODES:
        raise CaseError(f"{where}: [trajectory].start must be one of {list(START_MODES)}, got {tj['start']!r}")
    if data.get("max_range_deg") is not None and data["max_range_deg"] < data["range_deg"]:
        raise CaseError(f"{where}: 'max_range_deg' = {data['max_range_deg']!r} must be at least "
                        f"'range_deg' = {data['range_deg']!r}")
    if tj["start"] != "rest" and not tj["start_term_s"] < data["duration"]:
        raise CaseError(f"{where}: [trajectory].start_term_s = {tj['start_term_s']!r} must be below 'duration'")
    if not any(data["base_angular_velocity"]) and not any(data["selected_rate"]):
        raise CaseError(f"{where}: 'base_angular_velocity' and 'selected_rate' are all zero: a capture at rest has no "
                        "angular momentum, so there is no spin to make uniaxial (J = |omega_perp|^2 / |omega|^2 is 0/0)")
    q = np.array(data["base_attitude"])
    if abs(np.linalg.norm(q) - 1.0) > 1e-9:
        raise CaseError(f"{where}: 'base_attitude' must be a unit quaternion (w, x, y, z), |q| = {np.linalg.norm(q)!r}")
    case = Case(
        name=name,
        duration=data["duration"],
        range_rad=math.radians(data["range_deg"]),
        selected=selected,
        selected_angle=np.array(data["selected_angle"]),
        selected_rate=np.array(data["selected_rate"]),
        remaining_guess=np.array(data["remaining_guess"]),
        base_angular_velocity=np.array(data["base_angular_velocity"]),
        base_linear_velocity=np.array(data["base_linear_velocity"]),
        base_attitude=q,
        pso=data["pso"],
        tracker=data["tracker"],
        reference={k: v for k, v in data["reference"].items()},
        source=source,
        digest="",
        limits=data["limits"],
        trajectory=tj,
        max_range_rad=None if data.get("max_range_deg") is None else math.radians(data["max_range_deg"]),
    )
    return dataclasses.replace(case, digest=case_digest(case))


def case_digest(case: Case) -> str:
    """Hash of a case's physical inputs (duration, range, joints, initial angles/rates, base motion).

    Descriptions, guesses, reference values and solver settings do not enter it, nor do the actuator limits
    (a plan records its peak torque, checked against the limit of the run) or the trajectory settings (a
    plan records its family, checked by ``planning.problem.load_plan``).
    """
    physical = {
        "duration": case.duration,
        "range_rad": case.range_rad,
        "selected": [int(i) for i in case.selected],
        "selected_angle": [float(v) for v in case.selected_angle],
        "selected_rate": [float(v) for v in case.selected_rate],
        "base_angular_velocity": [float(v) for v in case.base_angular_velocity],
        "base_linear_velocity": [float(v) for v in case.base_linear_velocity],
        "base_attitude": [float(v) for v in case.base_attitude],
    }
    return hashlib.sha256(json.dumps(physical, sort_keys=True).encode()).hexdigest()[:16]


def with_overrides(case: Case, *, duration: float | None = None, range_deg: float | None = None) -> Case:
    """A variant of a case with another maneuver duration and/or joint range (new name and digest).

    Raises:
        CaseError: a duration outside the case schema's [DURATION_MIN_S, 3600] s (or not above the natural start's
            start term), or a range outside its [RANGE_MIN_DEG, 90) degrees.
    """
    name = case.name
    changes = {}
    if duration is not None:
        f = CASE_SCHEMA.field("duration")
        if not (math.isfinite(duration) and f.low <= duration <= f.high):
            raise CaseError(f"duration must lie in [{f.low:g}, {f.high:g}] s, got {duration} ({f.doc})")
        tj = case.trajectory
        if tj.get("start") == "natural" and not tj.get("start_term_s", 0.0) < duration:
            raise CaseError(f"duration {duration:g} s must exceed the start term ({tj['start_term_s']:g} s)")
        changes["duration"] = float(duration)
        name += f"@{duration:g}s"
    if range_deg is not None:
        f = CASE_SCHEMA.field("range_deg")
        if not (math.isfinite(range_deg) and f.low <= range_deg < f.high):
            raise CaseError(f"range must be in [{f.low:g}, {f.high:g}) degrees, got {range_deg} ({f.doc})")
        changes["range_rad"] = math.radians(range_deg)
        name += f"@{range_deg:g}deg"
    out = dataclasses.replace(case, name=name, **changes)
    return dataclasses.replace(out, digest=case_digest(out))


def packaged_cases() -> list[str]:
    """Names of the cases shipped in mjdetumble/model/data/cases/."""
    files = resources.files("mjdetumble").joinpath("model/data/cases")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def load_case(name_or_path: str | int | Path) -> Case:
    """Load a case by packaged name (``1``, ``"case1"``) or from a TOML path.

    Raises:
        CaseError: unknown name, unreadable or invalid file.
    """
    key = str(name_or_path)
    if not key.strip():
        raise CaseError(f"case {key!r}: an empty name; packaged cases: {packaged_cases()} (or give a .toml path)")
    path = Path(key)
    if path.suffix == ".toml" or path.exists() or isinstance(name_or_path, Path) or "/" in key:
        try:
            text = read_text(path, "case file")
        except UnreadableFile as exc:
            raise CaseError(str(exc)) from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise CaseError(f"case file {path}: not valid TOML: {exc}") from None
        return case_from_dict(data, name=path.stem, source=str(path))
    name = key if key.startswith("case") else f"case{key}"
    if name not in packaged_cases():
        raise CaseError(f"unknown case {key!r}; packaged cases: {packaged_cases()} (or give a .toml path)")
    text = resources.files("mjdetumble").joinpath(f"model/data/cases/{name}.toml").read_text()
    return case_from_dict(tomllib.loads(text), name=name, source=f"mjdetumble/model/data/cases/{name}.toml")


class CaseName(str):
    """A ``--case`` value: a str, but never the interned default object.

    argparse tells a given option from its default by identity, and CPython interns one-character
    strings, so a plain ``--case 1`` would look like the default and slip past the mutual exclusion
    with ``--case-file``.
    """


def add_case_arguments(parser, *, file_help: str = "a case TOML file instead of a packaged case"):
    """Add the scripts' ``--case NAME|N`` (default 1) and ``--case-file PATH`` options (mutually exclusive).

    Args:
        parser: an ``argparse.ArgumentParser``.
        file_help: the help text of ``--case-file``.

    Returns:
        The argument group; :func:`case_from_args` reads the parsed options.
    """
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--case", default="1", type=CaseName, help="packaged case name or number (default 1)")
    group.add_argument("--case-file", type=Path, help=file_help)
    return group


def case_for(case: str | int = "1", case_file: str | Path | None = None) -> Case:
    """The case a run names: the case file if given, else the packaged case ``case`` (the scripts' ``--case`` rule).

    Raises:
        CaseError: unknown name, unreadable or invalid file.
    """
    return load_case(Path(case_file) if case_file else case)


def case_from_args(args) -> Case:
    """The case the options of :func:`add_case_arguments` name (``--case-file`` if given; ``case_for``).

    Raises:
        CaseError: unknown name, unreadable or invalid file.
    """
    return case_for(args.case, args.case_file)
