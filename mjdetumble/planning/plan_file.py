"""Plan files, the format only: the ``Plan`` record, JSON write and read with the schema and case/model digests.

The schema (``mjdetumble-plan/1``: ``planning.plan_schema``, tabulated in docs/inputs.md) is checked
on every read and write; ``read_plan`` refuses a plan made for another case or model. The checks that
need the planning problem (the trajectory family the case allows, the recorded cost re-evaluated) and
``finish_plan`` (a plan's last evaluation) live with it: ``planning.problem.load_plan``. A plan file
also records its family (``family``: ``JointTrajectories.spec()``, and ``family_digest``) and its
predicted torques on the check grid (``peak_torque_nm`` with joint and time, ``start_torque_nm``,
the limit it was planned for). ``shipped_plan_path`` names the plans shipped in the package, ``plan_path_for``
the plan a run uses. ``missed_target`` says why a plan is no success (the goal, the torque limit, the range), and
``unconverged_path`` names where ``scripts/plan.py`` writes such a plan instead of ``--out``
(``<stem>.unconverged.json``); ``check_plan_case`` refuses a plan whose case, joints or duration are another case's.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from mjdetumble import __version__
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.model.schema import SchemaError
from mjdetumble.planning.family import describe, family_digest, same_family
from mjdetumble.planning.plan_schema import check_plan_data
from mjdetumble.planning.trajectory import FAMILY, JointTrajectories
from mjdetumble.util.atomic import _default as _json_default
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.flags import UnreadableFile, read_text

PLAN_FORMAT = "mjdetumble-plan/1"
COST_RTOL = 1e-6  # recorded vs re-evaluated plan cost J (the shipped plans agree to 1e-9; an edit changes J by far more)
COST_ATOL = 1e-15  # J below this is zero for the comparison (the shipped plans' J are 1e-12 to 1e-9)
UNCONVERGED_SUFFIX = ".unconverged.json"  # a plan that missed its target is written only under this name (plan.py)
INFEASIBLE_STATUS = "over the torque limit"  # the planners' status of a plan over its limit (optimizers.Status.INFEASIBLE)
RANGE_RTOL = 1e-9  # range_rad vs the family's amplitude and the case's widest range (as same_family's numbers)
_OPTIONAL = ("family", "family_digest", "torque_limit_nm", "peak_torque_nm", "peak_torque_per_joint_nm", "peak_torque_joint",
             "peak_torque_time_s", "start_torque_nm", "torque_check_dt", "torque_transient_s",
             "checksum")  # keys that may be absent (None)


class PlanError(SchemaError):
    """A plan file is malformed or does not belong to the case/model it is used with."""


@dataclasses.dataclass
class Plan:
    """A detumbling plan: what the planner chose and how good it is (see docs/planning.md)."""

    case: str
    case_digest: str
    model_digest: str
    method: str
    seed: int
    x: np.ndarray
    cost: float
    omega_s: np.ndarray
    wall_s: float
    rollouts: int
    iterations: int
    status: str
    message: str
    history: np.ndarray
    selected: list[str]
    theta_f: np.ndarray
    rollout_dt: float
    duration: float
    range_rad: float
    family: dict | None = None
    family_digest: str | None = None
    torque_limit_nm: list | None = None
    peak_torque_nm: float | None = None
    peak_torque_per_joint_nm: list | None = None
    peak_torque_joint: str | None = None
    peak_torque_time_s: float | None = None
    start_torque_nm: float | None = None
    torque_check_dt: float | None = None
    torque_transient_s: float | None = None
    checksum: str | None = None  # of the file this plan was read from (``content_checksum``); None: not from a file
    # whether the file's fields match its checksum (read_plan; None: no checksum): ``problem.load_plan`` refuses False
    checksum_ok: bool | None = dataclasses.field(default=None, compare=False, repr=False)

    @property
    def feasible(self) -> bool:
        """Whether the recorded peak torque lies within the limit the plan was made for (True if unlimited)."""
        if self.torque_limit_nm is None or self.peak_torque_nm is None:
            return True
        return self.peak_torque_nm <= max(self.torque_limit_nm) and self.status != INFEASIBLE_STATUS

    def to_json(self) -> dict:
        """The plan file's content."""
        n = len(self.selected)
        return {
            "format": PLAN_FORMAT,
            "version": __version__,
            "case": self.case,
            "case_digest": self.case_digest,
            "model_digest": self.model_digest,
            "method": self.method,
            "seed": self.seed,
            "selected": self.selected,
            "duration": self.duration,
            "range_rad": self.range_rad,
            "rollout_dt": self.rollout_dt,
            "x": self.x.tolist(),
            "decision": {"a6": self.x[:n].tolist(), "a7": self.x[n : 2 * n].tolist(), "p_f": self.x[2 * n :].tolist()},
            "theta_f": self.theta_f.tolist(),
            "cost": self.cost,
            "omega_s": self.omega_s.tolist(),
            "omega_s_deg_s": np.degrees(self.omega_s).tolist(),
            "wall_s": self.wall_s,
            "rollouts": self.rollouts,
            "iterations": self.iterations,
            "status": self.status,
            "message": self.message,
            "history": self.history.tolist(),
            "family": self.family,
            "family_digest": self.family_digest,
            "torque_limit_nm": self.torque_limit_nm,
            "peak_torque_nm": self.peak_torque_nm,
            "peak_torque_per_joint_nm": self.peak_torque_per_joint_nm,
            "peak_torque_joint": self.peak_torque_joint,
            "peak_torque_time_s": self.peak_torque_time_s,
            "start_torque_nm": self.start_torque_nm,
            "torque_check_dt": self.torque_check_dt,
            "torque_transient_s": self.torque_transient_s,
        }


def content_checksum(content: dict) -> str:
    """sha256 (hex) of a plan file's fields other than ``checksum``, as canonical JSON (sorted keys).

    ``save_plan`` records it; ``read_plan`` refuses a file whose fields no longer match it, so that the results a
    run does not recompute on load (the torques on the check grid: ``problem.check_recorded_torques``, a 0.05 s
    rollout of about 2.5 s) cannot be edited unnoticed. ``read_plan`` sets ``Plan.checksum_ok``; ``problem.load_plan``
    refuses a mismatch after the checks that name a field (so an edited cost is reported as such). It detects edits
    and corruption, not a forgery that recomputes it (plan files are not signed); a file without one has its torques
    recomputed on load.
    """
    body = {k: v for k, v in content.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=_json_default, allow_nan=True).encode()).hexdigest()


def read_plan(path: str | Path, *, case: Case | None = None, model: Model | None = None) -> Plan:
    """Read a plan file and check it against the plan schema and, when given, the digests of ``case`` and ``model``.

    The file format only: ``planning.problem.load_plan`` adds the trajectory family and the recorded results. With
    ``case`` also its name, selected joints and duration (``check_plan_case``).

    Raises:
        PlanError: unreadable file, a file that breaks the plan schema (``plan_schema``: the message names the key and
            the rule; also a ``family_digest`` that is not its family's, a ``range_rad`` that is not its family's
            amplitude), a plan made for another case or model.
    """
    path = Path(path)
    try:
        d = json.loads(read_text(path, "plan file"))
    except UnreadableFile as exc:
        raise PlanError(str(exc)) from None
    except json.JSONDecodeError as exc:
        raise PlanError(f"plan file {path}: not valid JSON: {exc}") from None
    if not isinstance(d, dict) or d.get("format") != PLAN_FORMAT:
        raise PlanError(f"{path} is not a {PLAN_FORMAT} plan file")
    try:
        p = _plan_from_json(check_plan_data(d, where=f"plan file {path}"))
    except SchemaError as exc:
        raise PlanError(str(exc)) from None
    p.checksum_ok = None if p.checksum is None else p.checksum == content_checksum(d)
    _check_family_fields(p, where=f"plan file {path}")
    if case is not None and p.case_digest != case.digest:
        raise PlanError(
            f"plan {path} was made for case {p.case!r} (digest {p.case_digest}), not for case "
            f"{case.name!r} (digest {case.digest}); re-plan with scripts/plan.py"
        )
    if case is not None:
        check_plan_case(p, case, where=f"plan {path}")
    if model is not None and p.model_digest != model.digest():
        raise PlanError(
            f"plan {path} was made for another model (digest {p.model_digest}, this one {model.digest()}); "
            "re-plan with scripts/plan.py"
        )
    return p


def check_plan_case(plan_: Plan, case: Case, *, where: str = "the plan") -> None:
    """Refuse a plan whose ``case``, ``selected`` or ``duration`` is not the case's (its digest already matched).

    The digest covers the case's physical inputs; these fields repeat some of them, so they must agree too: a plan
    file is never run with fields that say something else than what runs.

    Raises:
        PlanError: another case name, other selected joints (or another order), another duration.
    """
    if plan_.case != case.name:
        raise PlanError(
            f"{where} names case {plan_.case!r}, not {case.name!r} (the same physical inputs, digest {case.digest}): "
            f"a plan is run only for the case it names; re-plan with scripts/plan.py (or name the case file {plan_.case})"
        )
    if list(plan_.selected) != case.selected_names:
        raise PlanError(
            f"{where} records the selected joints {list(plan_.selected)}, but case {case.name!r} prescribes "
            f"{case.selected_names} (in this order): the file was edited; re-plan with scripts/plan.py"
        )
    if not math.isclose(plan_.duration, case.duration, rel_tol=1e-12, abs_tol=0.0):
        raise PlanError(
            f"{where} records a {plan_.duration:g} s maneuver, but case {case.name!r} lasts {case.duration:g} s: "
            "the file was edited; re-plan with scripts/plan.py"
        )


def missed_target(plan_: Plan, case: Case) -> str | None:
    """Why a plan is no success for ``case`` (None if it is one): the goal, the torque limit, the range.

    A success reaches the case's goal (J < ``pso.goal``), stays within the torque limit it was planned for (its
    per-joint peaks on the check grid at most ``torque_limit_nm``, and not the planners' status "over the torque
    limit") and within the case's widest range (``Case.widest_range_rad``). ``scripts/plan.py`` writes any other
    plan only as ``unconverged_path(out)``; the runs refuse it (``planning.problem.resolve_plan``).
    """
    goal = float(case.pso["goal"])
    why = []
    if not plan_.cost < goal:
        why.append(f"J = {plan_.cost:.3e} is not below the case's goal {goal:g}")
    lim = plan_.torque_limit_nm
    if lim is not None:
        peaks = plan_.peak_torque_per_joint_nm
        if peaks is None and plan_.peak_torque_nm is not None:
            peaks = [plan_.peak_torque_nm] * len(lim)
            lim = [max(lim)] * len(lim)
        over = [] if peaks is None else [i for i, (u, m) in enumerate(zip(peaks, lim, strict=True)) if u > m]
        if over:
            i = max(over, key=lambda k: peaks[k] - lim[k])
            why.append(f"it needs {peaks[i]:.1f} N m at {plan_.selected[i]}, over its torque limit {lim[i]:g} N m")
        elif plan_.status == INFEASIBLE_STATUS:
            why.append(f"the planner's status is {INFEASIBLE_STATUS!r}")
    if plan_.range_rad > case.widest_range_rad * (1 + RANGE_RTOL):
        why.append(f"its range {math.degrees(plan_.range_rad):g} deg is beyond the case's widest, "
                   f"{math.degrees(case.widest_range_rad):g} deg")
    return "; ".join(why) or None


def unconverged_path(out: str | Path) -> Path:
    """Where ``scripts/plan.py`` writes a plan that missed its target instead of ``out``: ``<stem>.unconverged.json``."""
    out = Path(out)
    return out.with_name(out.stem + UNCONVERGED_SUFFIX) if out.suffix else out.with_name(out.name + UNCONVERGED_SUFFIX)


def _check_family_fields(plan_: Plan, *, where: str) -> None:
    """``family_digest`` is the digest of ``family`` and ``range_rad`` its amplitude (the fields that repeat it)."""
    if plan_.family is None:
        if plan_.family_digest is not None:
            raise PlanError(f"{where}: 'family_digest' is given without 'family'")
        return
    if plan_.family_digest is not None and plan_.family_digest != family_digest(plan_.family):
        raise PlanError(f"{where}: 'family_digest' {plan_.family_digest} is not the digest of its 'family' "
                        f"({family_digest(plan_.family)}): one of them was edited")
    amp = float(max(plan_.family["amplitude"]))
    if not math.isclose(plan_.range_rad, amp, rel_tol=RANGE_RTOL):
        raise PlanError(f"{where}: 'range_rad' = {plan_.range_rad!r} is not its family's half-range (the largest "
                        f"'amplitude', {amp!r}): one of them was edited")


def edited_message(where: str) -> str:
    """The refusal of a plan file whose fields do not match its checksum."""
    return (f"{where}: its fields do not match its 'checksum' (written by plan.py): the file was edited; re-plan with "
            "scripts/plan.py (or delete 'checksum' to have every result recomputed on load)")


def save_plan(plan_: Plan, path: str | Path) -> Path:
    """Write a plan file atomically (JSON), after checking it against the plan schema.

    Raises:
        PlanError: the plan breaks the schema (a non-finite cost or state, a rollout step that cannot
            resolve the maneuver, ...): nothing is written.
    """
    content = json.loads(json.dumps(plan_.to_json(), default=_json_default, allow_nan=True))  # as it will read back
    content["checksum"] = content_checksum(content)
    try:
        check_plan_data(json.loads(json.dumps(content)), where=f"plan {path} (not written)")
    except SchemaError as exc:
        raise PlanError(str(exc)) from None
    _check_family_fields(plan_, where=f"plan {path} (not written)")
    return atomic_write_json(Path(path), content)


def family_from_spec(spec: dict) -> JointTrajectories:
    """The ``JointTrajectories`` a plan file's ``family`` spec (``JointTrajectories.spec()``) describes.

    Raises:
        PlanError: another family's name, or a spec the family refuses.
    """
    if spec.get("family") != FAMILY:
        raise PlanError(f"unknown trajectory family {spec.get('family')!r} (this code knows {FAMILY!r})")
    arr = {k: np.asarray(spec[k], float) for k in ("center", "amplitude", "a0", "a1", "a2", "start_b")}
    blend = {k: np.asarray(spec[k], float) for k in ("start_p", "start_v") if spec.get(k) is not None}
    try:
        return JointTrajectories(float(spec["duration"]), arr["center"], arr["amplitude"], arr["a1"], a0=arr["a0"],
                                 a2=arr["a2"], start_term=float(spec["start_term_s"]), start_b=arr["start_b"],
                                 fine_window=float(spec.get("fine_window_s", 0.0)), **blend)
    except ValueError as exc:
        raise PlanError(f"the plan's family: {exc}") from None


def check_family(plan_: Plan, family: dict | JointTrajectories, *, where: str = "the plan") -> None:
    """Refuse a plan made in another trajectory family than ``family`` (a ``JointTrajectories`` or its spec).

    Raises:
        PlanError: the plan records another family, or none (made before families were recorded).
    """
    want = family.spec() if isinstance(family, JointTrajectories) else dict(family)
    if plan_.family is None:
        raise PlanError(
            f"{where} records no trajectory family (made before families were recorded); this run uses "
            f"{describe(want)} (digest {family_digest(want)}); re-plan with scripts/plan.py"
        )
    if not same_family(plan_.family, want):
        raise PlanError(
            f"{where} was made in another trajectory family ({describe(plan_.family)}, digest "
            f"{plan_.family_digest}) than this run's ({describe(want)}, digest {family_digest(want)}); "
            "re-plan with scripts/plan.py, or set the case's [trajectory] table to the plan's family"
        )


def _plan_from_json(d: dict) -> Plan:
    """The Plan of a plan file's content, checked by ``plan_schema.check_plan_data``."""
    return Plan(
        case=d["case"],
        case_digest=d["case_digest"],
        model_digest=d["model_digest"],
        method=d["method"],
        seed=d["seed"],
        x=np.array(d["x"], float),
        cost=d["cost"],
        omega_s=np.array(d["omega_s"], float),
        wall_s=d["wall_s"],
        rollouts=d["rollouts"],
        iterations=d["iterations"],
        status=d["status"],
        message=d["message"],
        history=np.array(d["history"], float),
        selected=list(d["selected"]),
        theta_f=np.array(d["theta_f"], float),
        rollout_dt=d["rollout_dt"],
        duration=d["duration"],
        range_rad=d["range_rad"],
        **{k: d[k] for k in _OPTIONAL},
    )


def shipped_plan_path(case_name: str) -> Path:
    """Path of the plan shipped in the package for a packaged case (``mjdetumble/planning/plans/<case>.json``)."""
    return Path(__file__).parent / "plans" / f"{case_name}.json"


def plan_path_for(case_name: str, plan: str | Path | None = None, case_file: str | Path | None = None) -> Path:
    """The plan file a run of a case uses: ``plan``, or the one shipped for the case (the scripts' ``--plan`` rule).

    Raises:
        PlanError: a case file without a plan, a given plan that does not exist, or no plan shipped for the case.
    """
    if case_file and not plan:
        raise PlanError(f"a case file needs its plan: pass --plan (make one: scripts/plan.py --case-file {case_file})")
    path = Path(plan) if plan else shipped_plan_path(case_name)
    if plan and not path.is_file():
        raise PlanError(f"plan file {path} does not exist")
    if not path.is_file():
        raise PlanError(f"no plan shipped for case {case_name!r} ({path}); plan it with scripts/plan.py and pass --plan")
    return path
