"""Routes A and B of one case: the locked bodies at capture and at tf, the route laws, and their MuJoCo + reference runs.

* A, conventional: all joints locked right at capture (t0); the tumbling combined body is stopped
  by the three-axis set with ``RateDamping`` or ``MomentumDumping``.
* B, the paper's: the planned maneuver (joint motors only, no propellant), joints locked at tf,
  then the uniaxial spin stopped with torque along one fixed base direction (p1, the maximum
  principal axis): ``MomentumDumping(axis=p1)`` with a pair aligned to p1, or with the three-axis set.

MuJoCo is reached through ``sim.thrusters_plant`` (and ``studies.tracking``), imported lazily.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import InitialState, initial_state, state_from
from mjdetumble.analytic.spin import principal_axes
from mjdetumble.model.cases import Case
from mjdetumble.model.params import N_JOINTS, Model
from mjdetumble.model.rotations import quat_to_matrix
from mjdetumble.studies.fuel.burn import BurnResult, burn, settle
from mjdetumble.studies.fuel.config import FuelConfig
from mjdetumble.studies.fuel.laws import MomentumDumping, RateDamping
from mjdetumble.studies.fuel.reference import reference_burn
from mjdetumble.studies.fuel.thrusters import lower_bound_to_stop_kg

ROUTES = ("A_rate", "A_momentum", "B_pair", "B_three_axis")
ROUTE_LABELS = {
    "A_rate": "A: lock at t0, rate damping, 3-axis set",
    "A_momentum": "A: lock at t0, momentum dumping, 3-axis set",
    "B_pair": "B: maneuver, lock at tf, pair along p1",
    "B_three_axis": "B: maneuver, lock at tf, 3-axis set along p1",
}


def locked_body(model: Model, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Locked inertia (3, 3) about the system CM and the CM (3,), base frame, of a joint configuration (14,) rad."""
    return K.locked_inertia(model, K.forward(model, np.asarray(theta, float)))


def locked_state(model: Model, theta: np.ndarray, omega_b: np.ndarray, *, base_quat, base_pos=(0.0, 0.0, 0.0)) -> InitialState:
    """Full state of the system moving as one rigid body: joints still, base rate omega_b, system CM at rest.

    Args:
        model: the physical model.
        theta: (14,) closure-consistent joint angles, rad.
        omega_b: (3,) angular velocity, base frame, rad/s.
        base_quat: (4,) base attitude.
        base_pos: (3,) base CM, inertial, m.
    """
    _, c = locked_body(model, theta)
    v_b = np.cross(np.asarray(omega_b, float), -c)  # base CM velocity (base frame) with the system CM at rest
    nu = np.concatenate([v_b, omega_b, np.zeros(N_JOINTS)])
    return state_from(model, theta, nu, base_pos=base_pos, base_quat=base_quat)


@dataclasses.dataclass
class RouteResult:
    """One route of one case, run in MuJoCo and on the rigid-body reference.

    Attributes:
        name: one of ``ROUTES``.
        case: the case whose state or plan was run.
        law: the stabilization law's name.
        thrusters: the axes used (text).
        mujoco: the MuJoCo run.
        reference: the rigid-body reference run (numpy).
        lock_time: when the joints were locked (t0 = 0 for A, tf for B), s.
        inertia: (3, 3) locked inertia the controller used, base frame, kg m^2.
        lower_bound_to_stop_kg: the bound for this route's stop rule and locked inertia, kg.
        tracking: the tracker's metrics of the maneuver (route B, when tracked), else None.
    """

    name: str
    case: str
    law: str
    thrusters: str
    mujoco: BurnResult
    reference: BurnResult
    lock_time: float
    inertia: np.ndarray
    lower_bound_to_stop_kg: float
    tracking: dict | None = None

    def summary(self) -> dict:
        """The route's numbers (JSON-ready): the MuJoCo run's, the reference's and their difference."""
        m, r = self.mujoco.summary(), self.reference.summary()
        rel = (m["propellant_kg"] - r["propellant_kg"]) / r["propellant_kg"] if r["propellant_kg"] > 0 else None
        out = {"route": self.name, "label": ROUTE_LABELS.get(self.name, self.name), "case": self.case, "law": self.law,
               "thrusters": self.thrusters, "lock_time_s": self.lock_time,
               "time_to_stop_from_capture_s": (self.mujoco.t_stop if self.mujoco.stopped else None),
               "lower_bound_to_stop_kg": self.lower_bound_to_stop_kg}
        out |= m
        out["reference"] = r
        out["reference_rel_diff"] = rel
        if self.tracking is not None:
            out["tracking"] = self.tracking
        return out


def _mujoco_plant(pairs, *, model: Model, config: FuelConfig):
    from mjdetumble.sim.thrusters_plant import ThrusterPlant

    return ThrusterPlant(pairs, model=model, lock_solref=config.lock_solref)


def route_law(name: str, config: FuelConfig, inertia: np.ndarray, *, p1: np.ndarray | None = None):
    """The law of a route: A_rate / A_momentum on the three-axis set, B_pair / B_three_axis along p1.

    Args:
        name: one of ``ROUTES``.
        config: thrusters and settings.
        inertia: (3, 3) locked inertia the controller uses, base frame, kg m^2.
        p1: (3,) route B's fixed axis (the maximum principal axis at tf), base frame.

    Raises:
        ValueError: unknown route, or a B route without p1.
    """
    tc, three = config.time_constant, config.three_axis
    if name == "A_rate":
        return RateDamping(three, inertia, time_constant=tc)
    if name == "A_momentum":
        return MomentumDumping(three, inertia, time_constant=tc)
    if name in ("B_pair", "B_three_axis"):
        if p1 is None:
            raise ValueError(f"route {name} needs the axis p1")
        th = config.aligned(p1) if name == "B_pair" else three
        return MomentumDumping(th, inertia, time_constant=tc, axis=p1)
    raise ValueError(f"unknown route {name!r}; choose from {list(ROUTES)}")


def capture_body(model: Model, case: Case) -> tuple[np.ndarray, np.ndarray, float]:
    """The system locked at capture: (I (3, 3) base frame kg m^2, w = I^-1 H (3,) base frame rad/s, |H| N m s)."""
    st = initial_state(model, case)
    I_b, _ = locked_body(model, st.theta)
    H_b = quat_to_matrix(st.base_quat).T @ st.momentum[3:]
    return I_b, np.linalg.solve(I_b, H_b), float(np.linalg.norm(H_b))


def final_body(model: Model, case: Case, plan) -> dict:
    """The system locked at the end of a plan (first-order rollout of the planner).

    Returns:
        dict with theta (14,) rad, omega_b (3,) rad/s and quat (4,) at tf, inertia (3, 3) base frame
        kg m^2, p1 (3,) its maximum principal axis in the base frame (largest component positive).
    """
    from mjdetumble.planning.problem import PlanProblem, planned_motion

    motion = planned_motion(PlanProblem.for_plan(model, case, plan), plan.x, dt=0.25)
    I_f, _ = locked_body(model, motion.theta[-1])
    p1 = principal_axes(I_f)[1][:, 0]
    p1 = p1 * np.sign(p1[np.argmax(np.abs(p1))])
    return dict(theta=motion.theta[-1], omega_b=motion.omega_base[-1], quat=motion.quat[-1], inertia=I_f, p1=p1)


def route_a(
    case: Case,
    *,
    model: Model,
    config: FuelConfig,
    laws: Sequence[str] = ("A_rate", "A_momentum"),
    progress: Callable[[str, dict], None] | None = None,
) -> list[RouteResult]:
    """Route A: lock every joint at capture and stop the tumbling body with the three-axis set.

    In MuJoCo the joint locks are enabled at t0 (their soft constraints stop the joints within
    milliseconds, angular momentum unchanged), the thrusters start after ``stop.settle``. The
    reference starts from w = I(theta0)^-1 H, the same locked body.

    Args:
        case: the case (its initial state; no plan needed).
        model: the physical model (plant and controller).
        config: thrusters and settings.
        laws: which of "A_rate", "A_momentum".
        progress: optional callback(route name, info) (see ``burn``; also info "phase").

    Returns:
        One RouteResult per law.
    """
    bad = [n for n in laws if n not in ("A_rate", "A_momentum")]
    if bad:
        raise ValueError(f"unknown route A law(s) {bad}; choose from ['A_rate', 'A_momentum']")
    st = initial_state(model, case)
    I_b, w_locked, H = capture_body(model, case)
    three = config.three_axis
    plant = _mujoco_plant(three.pairs, model=model, config=config)
    lb = lower_bound_to_stop_kg(H, I_b, config.stop.rate_threshold, three.pairs)
    out = []
    for name in laws:
        law = route_law(name, config, I_b)
        prog = (lambda info, _n=name: progress(_n, info)) if progress else None
        plant.set_state(st)
        plant.lock_joints()
        settle(plant, config.stop.settle)
        mj = burn(plant, law, control_dt=config.control_dt, stop=config.stop, progress=prog)
        ref = reference_burn(I_b, w_locked, law, config=config, t_lock=0.0)
        out.append(RouteResult(name, case.name, law.name, three.describe(), mj, ref, 0.0, I_b, lb))
    return out


def route_b_case(case: Case, *, model: Model) -> tuple[Case, str]:
    """The case whose plan route B runs: the case itself, if its shipped plan reaches the goal.

    Returns:
        (case, note): note is empty (kept for callers that print why another case would be used).

    Raises:
        ValueError: the case has no shipped plan, or its plan does not reach the planning goal.
        PlanError: the plan's file is malformed, or its recorded cost differs from its re-evaluation.
    """
    from mjdetumble.planning.plan_file import shipped_plan_path
    from mjdetumble.planning.problem import resolve_plan

    goal = float(case.pso["goal"])
    path = shipped_plan_path(case.name)
    if not path.exists():
        raise ValueError(f"case {case.name!r} has no shipped plan; plan it (scripts/plan.py) and pass --plan")
    own, _ = resolve_plan(case, model, path)  # its recorded cost re-evaluated: it decides here
    if own.cost > goal:
        raise ValueError(
            f"case {case.name!r}: its shipped plan reaches only J = {own.cost:.3g} (goal {goal:g}); "
            "route B needs a plan that reaches the uniaxial goal (scripts/plan.py, then --plan)"
        )
    return case, ""


def _tracked_maneuver(case: Case, plan, pairs, *, model: Model, config: FuelConfig, progress) -> tuple[object, dict]:
    """Route B's maneuver run in MuJoCo by the computed-torque tracker: (the plant at tf, the tracker's metrics)."""
    from mjdetumble.studies import tracking

    opts = tracking.TrackOptions(coast=0.0, mode="computed_torque")
    setup = tracking.prepare(case, plan, model=model, options=opts,
                             plant_factory=lambda m: _mujoco_plant(pairs, model=m, config=config))
    prog = (lambda info: progress("maneuver", dict(info, phase="maneuver"))) if progress else None
    run = tracking.run(setup, progress=prog)
    metrics = {k: run.metrics[k] for k in ("tracking_error_deg_s", "transverse_fraction", "final_omega_s_deg_s",
                                           "weld_residual_m", "momentum_drift", "wall_s")}
    return setup.plant, metrics


def route_b(
    case: Case,
    plan,
    *,
    model: Model,
    config: FuelConfig,
    maneuver: str = "track",
    laws: Sequence[str] = ("B_pair", "B_three_axis"),
    progress: Callable[[str, dict], None] | None = None,
) -> list[RouteResult]:
    """Route B: the planned maneuver, lock every joint at tf, stop the spin along p1.

    p1 is the maximum principal axis of the locked system at the plan's final configuration, in the
    base frame; route B's dedicated pair lies along it, and the three-axis set produces torque along
    it too. ``maneuver="track"`` runs the maneuver in MuJoCo with the tracker (the paper's computed
    torque, ``tracking.prepare``/``run``, no propellant) and locks at the plant's state at tf;
    ``"planned"`` starts the plant at the plan's final state (the first-order rollout's), which
    skips the maneuver's simulation (tests, quick looks). The reference starts from the planned
    final state in both.

    Args:
        case: the case of the plan.
        plan: its ``planning.Plan``.
        model: the physical model.
        config: thrusters and settings.
        maneuver: "track" or "planned".
        laws: which of "B_pair", "B_three_axis".
        progress: optional callback(route name, info).

    Returns:
        One RouteResult per law.
    """
    if maneuver not in ("track", "planned"):
        raise ValueError(f"maneuver must be 'track' or 'planned', got {maneuver!r}")
    bad = [n for n in laws if n not in ("B_pair", "B_three_axis")]
    if bad:
        raise ValueError(f"unknown route B law(s) {bad}; choose from ['B_pair', 'B_three_axis']")
    fin = final_body(model, case, plan)
    p1, I_f = fin["p1"], fin["inertia"]
    pairs = config.three_axis.pairs + config.aligned(p1).pairs
    tf = float(case.duration)
    if maneuver == "track":
        plant, track_metrics = _tracked_maneuver(case, plan, pairs, model=model, config=config, progress=progress)
    else:
        plant, track_metrics = _mujoco_plant(pairs, model=model, config=config), None
        plant.set_state(locked_state(model, fin["theta"], fin["omega_b"], base_quat=fin["quat"]))
        plant.set_time(tf)
    plant.lock_joints()
    I_meas, _ = locked_body(model, plant.joint_angles())  # what the controller knows at the lock
    settle(plant, config.stop.settle)
    snap = plant.snapshot()
    H = float(np.linalg.norm(initial_state(model, case).momentum[3:]))
    out = []
    for name in laws:
        law = route_law(name, config, I_meas, p1=p1)
        prog = (lambda info, _n=name: progress(_n, info)) if progress else None
        plant.restore(snap)
        mj = burn(plant, law, control_dt=config.control_dt, stop=config.stop, progress=prog)
        ref = reference_burn(I_f, fin["omega_b"], route_law(name, config, I_f, p1=p1), config=config, t_lock=tf)
        th = law.thrusters
        desc = th.describe() + ("" if name == "B_pair" else f" along p1 = ({', '.join(f'{c:+.3f}' for c in p1)})")
        lb = lower_bound_to_stop_kg(H, I_f, config.stop.rate_threshold, th.pairs)
        out.append(RouteResult(name, case.name, law.name, desc, mj, ref, tf, I_meas, lb, track_metrics))
    return out
