"""The hold test: can the arms stop the capture's joint motion at all, within the torque limit, on a regular chain?

A capture is **holdable** when some brake of the brake family (``JointTrajectories.braking``: the
selected joints' capture rates brought to zero within a brake time t_b, starting torque-free with
their natural acceleration, and then held) keeps the closed chain regular and needs no more than
the joint-torque limit. Concretely, for t_b in ``BRAKE_TIMES`` (fastest first) the pure brake
(``hold_x``) is rolled out over t_b + ``SETTLE_S`` on the first-order model, and the first t_b
that passes all three checks holds:

* the rollout stays regular (closure solvable, remaining joints below 10 rad/s);
* the remaining joints' closure block stays conditioned, sigma_min / sigma_max >= ``SIGMA_RATIO_MIN``
  (the initial-state validation's threshold, ``analytic.initial``), at every step;
* the selected joints' torques, from the mixed dynamics along the rollout, stay within the limit.

A capture that no brake holds is refused before any planning ("singular at capture" or "torque
limit", by what stopped the gentlest brake that stayed regular longest): every trajectory of every
family must begin by taking the capture's momentum out of the joints, and here even the brake
that does nothing else cannot. It is a sufficient test of holdability, not a proof of its absence:
a plan that holds a capture this test refuses would count as a success of the planner
(docs/planning.md, "Captures").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import SIGMA_RATIO_MIN, InitialState, initial_state
from mjdetumble.analytic.rollout import rollout
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.planning.family import natural_acceleration
from mjdetumble.planning.torque import selected_limit, torques_along
from mjdetumble.planning.trajectory import N_VARS, JointTrajectories

# (Seconds) brake times tried, fastest first [choice]: on the suite the fastest that holds is 1-4 s; the longer
# ones let captures whose brake torque falls with its length pass (1,166 N m at 1 s, 262 N m at 8 s)
BRAKE_TIMES = (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0)
# A brake that takes most of the torque limit leaves the maneuver none: on the suite's Case 2 captures the
# fastest holding brakes need 200-240 of 250 N m and Gauss-Newton stalls at J 0.3-0.9, while an 8 s brake
# (63 N m) plans one of them in 13 s. Planning starts from the fastest brake within this share of the limit.
GENTLE_SHARE = 0.5
SETTLE_S = 1.0  # (Seconds) held after the brake: the chain must stay regular at rest, too
HOLD_DT = 0.05  # (Seconds) rollout step after the brake (the brake itself gets at least FINE_STEPS steps)
SINGULAR = "singular at capture"
TORQUE = "torque limit"


@dataclasses.dataclass(frozen=True)
class BrakeTrial:
    """One brake time tried: what it met."""

    brake_s: float
    regular: bool  # closure regular and conditioned over the brake and the settle time
    min_sigma_ratio: float  # smallest sigma_min / sigma_max of the remaining joints' closure block met
    peak_torque_nm: float  # largest |u| of the selected joints (nan if the chain went singular)
    within_limit: bool
    reason: str  # "" when it holds


@dataclasses.dataclass(frozen=True)
class HoldResult:
    """The outcome of the hold test.

    Attributes:
        holdable: some brake of ``BRAKE_TIMES`` holds the capture.
        brake_s: the fastest brake time that holds (None if none does).
        plan_brake_s: the brake time planning starts from: the fastest that holds within GENTLE_SHARE of the
            limit (torque left for the maneuver), else the holding one with the least torque (None if none holds).
        category: "" when holdable, else ``SINGULAR`` or ``TORQUE`` (the failure category).
        message: one line for people.
        trials: every brake tried, fastest first.
    """

    holdable: bool
    brake_s: float | None
    category: str
    message: str
    trials: tuple[BrakeTrial, ...]
    plan_brake_s: float | None = None

    def to_json(self) -> dict:
        """The result as JSON data (the suite's records)."""
        return {"holdable": self.holdable, "brake_s": self.brake_s, "plan_brake_s": self.plan_brake_s,
                "category": self.category, "message": self.message,
                "trials": [dataclasses.asdict(t) for t in self.trials]}


def _gentle(holds: list[BrakeTrial], limit: np.ndarray | None, *, strict: bool = False) -> float | None:
    """The brake time planning starts from (``HoldResult.plan_brake_s``); ``strict``: None unless one is within the share."""
    if limit is None:
        return holds[0].brake_s
    easy = [t for t in holds if t.peak_torque_nm <= GENTLE_SHARE * float(np.min(limit))]
    if strict:
        return easy[0].brake_s if easy else None
    return (easy[0] if easy else min(holds, key=lambda t: t.peak_torque_nm)).brake_s


def hold_x(family: JointTrajectories) -> np.ndarray:
    """(24,) the decision vector of a brake family's pure brake: a6 = a7 = 0 and P(1) = the braked value (rest)."""
    return np.concatenate([np.zeros(N_VARS - family.n_joints), np.asarray(family.a0, float)])


def sigma_ratios(model: Model, theta: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """(n,) sigma_min / sigma_max of the remaining joints' closure block at joint angles (n, 14)."""
    s = K.closure_block_singular_values(K.forward(model, theta), rest)
    return s[..., -1] / s[..., 0]


def brake_trial(model: Model, case: Case, state: InitialState, brake_s: float, *, limit: np.ndarray | None,
                half_range: float | None = None) -> BrakeTrial:
    """Roll out the pure brake of time ``brake_s`` and check regularity, conditioning and torques."""
    sel = np.asarray(case.selected)
    fam = JointTrajectories.braking(state.theta[sel], state.theta_dot[sel], natural_acceleration(model, state, sel),
                                    half_range=case.range_rad if half_range is None else half_range,
                                    duration=brake_s + SETTLE_S, brake_s=brake_s)
    x = hold_x(fam)[None]
    res = rollout(model, state, sel, fam, x, dt=HOLD_DT, record=True)
    if not res.ok[0]:
        return BrakeTrial(brake_s, False, 0.0, float("nan"), False, f"the chain turns singular ({res.reason[0]})")
    ratio = float(sigma_ratios(model, res.theta[0], case.remaining).min())
    if ratio < SIGMA_RATIO_MIN:
        return BrakeTrial(brake_s, False, ratio, float("nan"), False,
                          f"the closure block's conditioning falls to {ratio:.1e} < {SIGMA_RATIO_MIN:g}")
    u = torques_along(model, sel, fam, res, x)[0]
    peak = float(np.abs(u).max())
    within = limit is None or bool(np.all(np.abs(u) <= limit))
    why = "" if within else f"needs {peak:.0f} N m against the {float(np.max(limit)):g} N m limit"
    return BrakeTrial(brake_s, True, ratio, peak, within, why)


def hold_test(
    model: Model,
    case: Case,
    state: InitialState | None = None,
    *,
    torque_limit: str | float | np.ndarray | None = "case",
    brake_times: tuple[float, ...] = BRAKE_TIMES,
) -> HoldResult:
    """Whether a brake holds the capture (module docstring), and the fastest brake time that does.

    Args:
        model: the physical model.
        case: the capture (its selected joints, rates, range, limits).
        state: its closure-consistent initial state (default: ``initial_state(model, case)``).
        torque_limit: ``"case"`` (its ``[limits]``), a number, (8,) numbers in case order, or None (unlimited).
        brake_times: the brake times to try, s, in order.

    Returns:
        The HoldResult (one line in ``message``; ``category`` names the failure).
    """
    state = initial_state(model, case) if state is None else state
    limit = selected_limit(case, torque_limit)
    trials = []
    for tb in (t for t in brake_times if t < case.duration):
        trials.append(brake_trial(model, case, state, float(tb), limit=limit))
        if trials[-1].regular and trials[-1].within_limit and _gentle([trials[-1]], limit, strict=True):
            break  # a brake with torque to spare: no slower one is needed (Case 1's captures: the first)
    holds = [t for t in trials if t.regular and t.within_limit]
    if holds:
        tr = holds[0]
        return HoldResult(True, tr.brake_s, "", f"holdable: a {tr.brake_s:g} s brake keeps the chain regular (conditioning "
                          f">= {tr.min_sigma_ratio:.2g}) with {tr.peak_torque_nm:.0f} N m at most", tuple(trials),
                          _gentle(holds, limit))
    regular = [t for t in trials if t.regular]
    if regular:  # the chain stays regular but every brake needs more torque than the limit
        best = min(regular, key=lambda t: t.peak_torque_nm)
        return HoldResult(False, None, TORQUE, f"{TORQUE}: every brake of {list(brake_times)} s that keeps the chain regular "
                          f"needs more torque; the gentlest needs {best.peak_torque_nm:.0f} N m ({best.brake_s:g} s brake)",
                          tuple(trials))
    why = trials[-1].reason if trials else "no brake time shorter than the maneuver"
    return HoldResult(False, None, SINGULAR, f"{SINGULAR}: no brake of {list(brake_times)} s keeps the chain regular "
                      f"(slowest: {why})", tuple(trials))
