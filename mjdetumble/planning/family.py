"""Which trajectory family a case plans in, and how plan files name a family (spec, digest, comparison).

Two starts (a case file's ``[trajectory]`` table, ``mjdetumble.model.cases.TRAJECTORY_SCHEMA``):

* ``natural`` (the default): the selected joints start with their natural acceleration, the one
  the closed chain takes with zero joint torque at t0 (``natural_acceleration``: nu_dot = h + B u
  with u = 0), carried by a start term of ``start_term_s`` (``JointTrajectories.from_initial`` with
  ``theta_ddot0`` and ``start_term``). The prescribed motion then needs no torque at capture:
  u(0) = 0 from the mixed dynamics (3e-12 N m on the paper's cases).
* ``rest``: the paper's family, theta_ddot(0) = 0, whatever the chain's own motion; the mixed
  dynamics then need 3.5 N m (Case 1) and 1,577 N m (Case 2) at t0.
* ``brake``: the natural start's acceleration, but the capture rates are braked to zero within
  ``start_term_s`` (the brake time t_b) and the polynomial starts from rest
  (``JointTrajectories.braking``): the family that shapes the first seconds, for captures whose
  natural motion runs into a singular chain (``planning.hold``, ``planning.capture``).

The range is the case's ``range_deg`` unless a plan was made at a wider one, within the case's
``max_range_deg``; ``family_choices`` reads a plan's start, start term and range back from its spec.

A plan is valid only in the family it was made in: ``spec`` (``JointTrajectories.spec``) and its
``family_digest`` go into the plan file, and ``same_family`` compares a plan's family with a run's
(numbers to a relative 1e-9: the spec holds computed values, which may differ in the last bits
between machines).
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from mjdetumble.analytic import dynamics as D
from mjdetumble.analytic.initial import InitialState
from mjdetumble.model.cases import AUTO, START_MODES, TRAJECTORY_DEFAULTS, Case
from mjdetumble.model.params import Model
from mjdetumble.planning.trajectory import JointTrajectories

_SPEC_RTOL = 1e-9  # relative tolerance of spec numbers in ``same_family``
_SPEC_ATOL = 1e-12  # absolute tolerance (for zeros), same units as the spec's entries
_DIGEST_DIGITS = 10  # significant digits of the spec's numbers that enter ``family_digest``


def natural_acceleration(model: Model, state: InitialState, selected: np.ndarray) -> np.ndarray:
    """(8,) the selected joints' acceleration at the state with zero joint torque (nu_dot = h), rad/s^2.

    Args:
        model: the physical model.
        state: a closure-consistent state.
        selected: (8,) indices of the selected joints.
    """
    h, _ = D.condensed(D.tree_terms(model, state.theta, state.nu))
    return h[6 + np.asarray(selected)]


def case_family(
    model: Model, case: Case, state: InitialState, *, start: str | None = None, start_term: float | None = None,
    range_rad: float | None = None,
) -> JointTrajectories:
    """The trajectory family of a case from a state: its ``[trajectory]`` start, or ``start`` / ``start_term`` / range.

    Args:
        model: the physical model.
        case: the case (selected joints, range, duration, ``trajectory`` settings).
        state: the start state (the case's initial state, or a measured one).
        start: ``"natural"``, ``"rest"`` or ``"brake"`` instead of the case's.
        start_term: t_b, s, instead of the case's (the natural start's start term; the brake's time).
        range_rad: the joints' half-range instead of the case's ``range_deg`` (within its ``max_range_deg``:
            ``planning.capture`` widens it step by step).

    Raises:
        ValueError: an unknown start, a start term not below the duration, or a range outside (0, max range].
    """
    tj = getattr(case, "trajectory", None) or TRAJECTORY_DEFAULTS
    start = tj.get("start", TRAJECTORY_DEFAULTS["start"]) if start is None else start
    if start == AUTO:  # the planner's choice (planning.capture); before it has chosen, the natural start
        start = "natural"
    if start not in START_MODES:
        raise ValueError(f"unknown trajectory start {start!r}; choose from {list(START_MODES)}")
    sel = np.asarray(case.selected)
    rng = case.range_rad if range_rad is None else float(range_rad)
    top = case.widest_range_rad
    if not 0 < rng <= top * (1 + 1e-12):
        raise ValueError(f"the range must lie in (0, {np.degrees(top):g}] deg (the case's max_range_deg), "
                         f"got {np.degrees(rng):g}")
    common = dict(half_range=rng, duration=case.duration)
    if start == "rest":
        return JointTrajectories.from_initial(state.theta[sel], state.theta_dot[sel], **common)
    tb = float(tj.get("start_term_s", TRAJECTORY_DEFAULTS["start_term_s"]) if start_term is None else start_term)
    if not 0 < tb < case.duration:
        raise ValueError(f"the start term must lie in (0, {case.duration:g}) s, got {tb:g}")
    b = natural_acceleration(model, state, sel)
    if start == "brake":
        return JointTrajectories.braking(state.theta[sel], state.theta_dot[sel], b, brake_s=tb, **common)
    return JointTrajectories.from_initial(state.theta[sel], state.theta_dot[sel], theta_ddot0=b, start_term=tb, **common)


def plan_family(model: Model, case: Case, state: InitialState, spec: dict | None) -> JointTrajectories:
    """The family a plan of ``case`` was made in, rebuilt from the case and the plan's recorded choices.

    A case that names its start (``natural``, ``rest``, ``brake``) fixes the start and its term; a plan
    may differ only in its range, within ``max_range_deg``. A case with ``start = "auto"`` lets the
    planner choose (``planning.capture``): the start, start term and range are the plan's. Either way
    the result is built by ``case_family``, so a plan whose spec is not a member of what the case allows
    fails ``same_family`` (``plan_file.check_family``).

    Args:
        model: the physical model.
        case: the case.
        state: its initial state.
        spec: the plan's family spec (None: the case's own family).

    Raises:
        ValueError: the plan's range lies beyond the case's maximum, or its start term is not one the case allows.
    """
    if spec is None:
        return case_family(model, case, state)
    ch = family_choices(spec)
    tj = getattr(case, "trajectory", None) or TRAJECTORY_DEFAULTS
    if tj.get("start", TRAJECTORY_DEFAULTS["start"]) == AUTO:
        return case_family(model, case, state, **ch)
    return case_family(model, case, state, range_rad=ch["range_rad"])


def family_choices(spec: dict) -> dict:
    """The ``case_family`` keywords (start, start_term, range_rad) that a plan's family spec was built with.

    A brake is told by its fine window, a natural start by its start term, the paper's rest start by neither;
    the range is the (common) amplitude. ``case_family(model, case, state, **family_choices(spec))`` rebuilds
    the family, so that ``same_family`` can check the plan against it.
    """
    amp = np.asarray(spec.get("amplitude", [np.nan]), float)
    tb = float(spec.get("start_term_s", 0.0))
    if float(spec.get("fine_window_s", 0.0)) > 0:
        start = "brake"
    elif tb > 0:
        start = "natural"
    else:
        start = "rest"
    return {"start": start, "start_term": tb if tb > 0 else None, "range_rad": float(amp.max())}


def family_digest(spec: dict) -> str:
    """A 16-hex-digit digest of a family spec (its numbers to 10 significant digits)."""

    def rounded(v):
        if isinstance(v, float):
            return float(f"{v:.{_DIGEST_DIGITS}g}")
        if isinstance(v, list):
            return [rounded(w) for w in v]
        return v

    text = json.dumps({k: rounded(v) for k, v in spec.items()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def same_family(a: dict, b: dict) -> bool:
    """Whether two family specs describe the same family (same keys and names, numbers to a relative 1e-9)."""
    if set(a) != set(b):
        return False
    for k in a:
        va, vb = a[k], b[k]
        if isinstance(va, str) or isinstance(vb, str):
            if va != vb:
                return False
            continue
        xa, xb = np.asarray(va, float), np.asarray(vb, float)
        if xa.shape != xb.shape or not np.allclose(xa, xb, rtol=_SPEC_RTOL, atol=_SPEC_ATOL):
            return False
    return True


def describe(spec: dict) -> str:
    """A few words for messages: the family's name and its start (``start term 8 s`` or ``theta_ddot(0) = 0``)."""
    tb = float(spec.get("start_term_s", 0.0))
    if float(spec.get("fine_window_s", 0.0)) > 0:
        start = f"brake {tb:g} s"
    elif tb > 0:
        start = f"start term {tb:g} s"
    elif np.any(np.asarray(spec.get("a2", [0.0]), float) != 0):
        start = "start acceleration in a_i2"
    else:
        start = "theta_ddot(0) = 0"
    return f"{spec.get('family', '?')}, {start}, {spec.get('duration', float('nan')):g} s"
