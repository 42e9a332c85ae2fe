"""Plan files, the format only: the ``Plan`` record, JSON write and read with the schema and case/model digests.

The schema (``mjdetumble-plan/1``: ``planning.plan_schema``, tabulated in docs/inputs.md) is checked
on every read and write; ``read_plan`` refuses a plan made for another case or model. The checks that
need the planning problem (the trajectory family the case allows, the recorded cost re-evaluated) and
``finish_plan`` (a plan's last evaluation) live with it: ``planning.problem.load_plan``. A plan file
also records its family (``family``: ``JointTrajectories.spec()``, and ``family_digest``) and its
predicted torques on the check grid (``peak_torque_nm`` with joint and time, ``start_torque_nm``,
the limit it was planned for). ``shipped_plan_path`` names the plans shipped in the package, ``plan_path_for``
the plan a run uses.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mjdetumble import __version__
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.model.schema import SchemaError
from mjdetumble.planning.family import describe, family_digest, same_family
from mjdetumble.planning.plan_schema import check_plan_data
from mjdetumble.planning.trajectory import FAMILY, JointTrajectories
from mjdetumble.util.atomic import atomic_write_json

PLAN_FORMAT = "mjdetumble-plan/1"
COST_RTOL = 1e-6  # recorded vs re-evaluated plan cost J (the shipped plans agree to 1e-9; an edit changes J by far more)
COST_ATOL = 1e-15  # J below this is zero for the comparison (the shipped plans' J are 1e-12 to 1e-9)
_OPTIONAL = ("family", "family_digest", "torque_limit_nm", "peak_torque_nm", "peak_torque_per_joint_nm", "peak_torque_joint",
             "peak_torque_time_s", "start_torque_nm", "torque_check_dt", "torque_transient_s")  # keys that may be absent (None)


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

    @property
    def feasible(self) -> bool:
        """Whether the recorded peak torque lies within the limit the plan was made for (True if unlimited)."""
        if self.torque_limit_nm is None or self.peak_torque_nm is None:
            return True
        return self.peak_torque_nm <= max(self.torque_limit_nm) and self.status != "over the torque limit"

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


def read_plan(path: str | Path, *, case: Case | None = None, model: Model | None = None) -> Plan:
    """Read a plan file and check it against the plan schema and, when given, the digests of ``case`` and ``model``.

    The file format only: ``planning.problem.load_plan`` adds the trajectory family and the recorded cost.

    Raises:
        PlanError: unreadable file, a file that breaks the plan schema (``plan_schema``: the message names the key and
            the rule), a plan made for another case or model.
    """
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PlanError(f"cannot read plan {path}: {exc}") from None
    if not isinstance(d, dict) or d.get("format") != PLAN_FORMAT:
        raise PlanError(f"{path} is not a {PLAN_FORMAT} plan file")
    try:
        p = _plan_from_json(check_plan_data(d, where=f"plan file {path}"))
    except SchemaError as exc:
        raise PlanError(str(exc)) from None
    if case is not None and p.case_digest != case.digest:
        raise PlanError(
            f"plan {path} was made for case {p.case!r} (digest {p.case_digest}), not for case "
            f"{case.name!r} (digest {case.digest}); re-plan with scripts/plan.py"
        )
    if model is not None and p.model_digest != model.digest():
        raise PlanError(
            f"plan {path} was made for another model (digest {p.model_digest}, this one {model.digest()}); "
            "re-plan with scripts/plan.py"
        )
    return p


def save_plan(plan_: Plan, path: str | Path) -> Path:
    """Write a plan file atomically (JSON), after checking it against the plan schema.

    Raises:
        PlanError: the plan breaks the schema (a non-finite cost or state, a rollout step that cannot
            resolve the maneuver, ...): nothing is written.
    """
    content = plan_.to_json()
    try:
        check_plan_data(json.loads(json.dumps(content)), where=f"plan {path} (not written)")
    except SchemaError as exc:
        raise PlanError(str(exc)) from None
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
