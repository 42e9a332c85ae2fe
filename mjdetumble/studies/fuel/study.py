"""The fuel study of one case: every route run, the lower bound and the saving of B over A (``study``, ``CaseFuel``)."""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Sequence

import numpy as np

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import Case
from mjdetumble.model.params import Model
from mjdetumble.studies.fuel.config import FuelConfig
from mjdetumble.studies.fuel.routes import ROUTES, RouteResult, route_a, route_b, route_b_case
from mjdetumble.studies.fuel.thrusters import lower_bound_kg


@dataclasses.dataclass
class CaseFuel:
    """Every route of one case and the comparison.

    Attributes:
        case: the case (route A's initial state).
        route_b_case: the case whose plan route B ran.
        note: why route B uses a variant (empty if not).
        H_norm: |H| at capture, N m s (the same after any joint motion).
        lower_bound_kg: |H| / (l isp g0) of the best pair, kg.
        routes: the RouteResults, in ``ROUTES`` order.
        wall_s: wall time of the case, s.
    """

    case: str
    route_b_case: str
    note: str
    H_norm: float
    lower_bound_kg: float
    routes: list[RouteResult]
    wall_s: float

    @property
    def propellant_kg(self) -> dict[str, float]:
        """Route name -> propellant of its MuJoCo run, kg."""
        return {r.name: r.mujoco.propellant_kg for r in self.routes}

    def saving_percent(self) -> dict[str, float]:
        """'B_x_vs_A_y' -> 100 (m_A - m_B) / m_A for every B and A route run."""
        m = self.propellant_kg
        return {f"{b}_vs_{a}": 100.0 * (m[a] - m[b]) / m[a] for b in m if b.startswith("B") for a in m if a.startswith("A")}

    def ratio_to_lower_bound(self) -> dict[str, float]:
        """Route name -> propellant / lower bound."""
        return {k: v / self.lower_bound_kg for k, v in self.propellant_kg.items()}

    def to_json(self) -> dict:
        """The case's results (JSON-ready)."""
        return {
            "case": self.case, "route_b_case": self.route_b_case, "note": self.note, "H_nms": self.H_norm,
            "lower_bound_kg": self.lower_bound_kg, "propellant_kg": self.propellant_kg, "saving_percent": self.saving_percent(),
            "ratio_to_lower_bound": self.ratio_to_lower_bound(), "routes": {r.name: r.summary() for r in self.routes},
            "wall_s": self.wall_s,
        }


def study(
    case: Case,
    *,
    model: Model,
    config: FuelConfig,
    plan=None,
    b_case: Case | None = None,
    maneuver: str = "track",
    routes: Sequence[str] = ROUTES,
    progress: Callable[[str, dict], None] | None = None,
) -> CaseFuel:
    """Run the routes of one case (route A from its initial state, route B from its plan).

    Args:
        case: the case.
        model: the physical model.
        config: thrusters and settings.
        plan: route B's plan (default: the shipped plan of ``b_case``).
        b_case: the case of that plan (default: ``route_b_case(case)``, the case or its variant).
        maneuver: route B's maneuver, "track" (MuJoCo) or "planned" (see ``route_b``).
        routes: which of ``ROUTES``.
        progress: optional callback(route name, info).

    Returns:
        CaseFuel.
    """
    from mjdetumble.planning.problem import resolve_plan

    bad = [r for r in routes if r not in ROUTES]
    if bad:
        raise ValueError(f"unknown route(s) {bad}; choose from {list(ROUTES)}")
    wall0 = time.perf_counter()
    note = ""
    out: list[RouteResult] = []
    a_laws = [r for r in routes if r.startswith("A")]
    b_laws = [r for r in routes if r.startswith("B")]
    if a_laws:
        out += route_a(case, model=model, config=config, laws=a_laws, progress=progress)
    bcase = b_case or case
    if b_laws:
        if b_case is None and plan is None:
            bcase, note = route_b_case(case, model=model)
        if plan is None:
            plan, _ = resolve_plan(bcase, model)
        out += route_b(bcase, plan, model=model, config=config, maneuver=maneuver, laws=b_laws, progress=progress)
    st = initial_state(model, case)
    H = float(np.linalg.norm(st.momentum[3:]))
    pairs = list(config.three_axis.pairs) + [config.aligned_template]
    order = {r: i for i, r in enumerate(ROUTES)}
    out.sort(key=lambda r: order[r.name])
    return CaseFuel(case.name, bcase.name, note, H, lower_bound_kg(H, pairs), out, time.perf_counter() - wall0)
