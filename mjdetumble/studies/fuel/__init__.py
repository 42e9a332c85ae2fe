"""Propellant of post-capture stabilization: thruster pairs on the base, stabilization laws, routes A and B.

The paper's title claims a FUEL saving but never measures one (paper-notes section 8). This
subpackage measures it. Thrusters (``ThrusterPair``, ``ThrusterSet``, read from
``model/data/thrusters.toml``) are pairs producing pure torques about base-fixed axes; a pair
delivering |u| burns

    m_dot = |u| / (lever_arm * isp * g0)                               (kg/s, u in N m)

Routes (docs/fuel.md):

* A, conventional: all joints locked right at capture (t0); the tumbling combined body is stopped
  by the three-axis set with ``RateDamping`` (tau = -sat(K w) per axis) or ``MomentumDumping``
  (tau against the angular momentum, scaled to the pair limits).
* B, the paper's: the planned maneuver (joint motors only, no propellant), joints locked at tf,
  then the uniaxial spin stopped with torque along one fixed base direction (p1, the maximum
  principal axis): ``MomentumDumping(axis=p1)`` with a pair aligned to p1, or with the three-axis set.
* The lower bound |H| / (lever_arm * isp * g0): every route must remove |H|, and internal (joint)
  motion cannot change H.

Modules, in dependency order:

=============  ===================================================================================
``thrusters``  ``ThrusterPair``, ``ThrusterSet``, ``G0``, the lower bounds, ``FuelConfigError``
``schema``     ``THRUSTER_SCHEMA``: the thruster files' keys, types, ranges and cross-field rules
``config``     ``StopRule``, ``FuelConfig``, ``load_config`` (data/thrusters.toml, a case's [thrusters])
``laws``       ``RateDamping``, ``MomentumDumping``
``burn``       the control loop ``burn`` (any plant with its small interface) and ``BurnResult``
``reference``  ``RigidBody`` (Euler's equations, numpy) and ``reference_burn``: the cross-check
``routes``     the locked bodies, ``route_law``, ``route_a``, ``route_b``, ``RouteResult``
``study``      ``study`` of one case, ``CaseFuel``
``report``     ``table``, ``summary_text``, ``history``/``propellant_panels``, the ``fuel.json`` ``document``
=============  ===================================================================================

numpy only: MuJoCo is reached through ``sim.thrusters_plant``, imported lazily by the route functions.
"""

from mjdetumble.studies.fuel.burn import BurnResult, burn, coast_steps, settle
from mjdetumble.studies.fuel.config import FuelConfig, StopRule, config_from_dict, load_config
from mjdetumble.studies.fuel.laws import MomentumDumping, RateDamping
from mjdetumble.studies.fuel.reference import RigidBody, reference_burn
from mjdetumble.studies.fuel.report import FUEL_FORMAT, document, history, propellant_panels, summary_text, table
from mjdetumble.studies.fuel.routes import (
    ROUTE_LABELS,
    ROUTES,
    RouteResult,
    capture_body,
    final_body,
    locked_body,
    locked_state,
    route_a,
    route_b,
    route_b_case,
    route_law,
)
from mjdetumble.studies.fuel.study import CaseFuel, study
from mjdetumble.studies.fuel.thrusters import (
    G0,
    FuelConfigError,
    ThrusterPair,
    ThrusterSet,
    lower_bound_kg,
    lower_bound_to_stop_kg,
    make_pair,
)

__all__ = [
    "G0", "FUEL_FORMAT", "ROUTES", "ROUTE_LABELS", "FuelConfigError", "ThrusterPair", "make_pair",
    "ThrusterSet", "StopRule", "FuelConfig", "config_from_dict", "load_config", "RateDamping", "MomentumDumping", "BurnResult",
    "burn", "RigidBody", "reference_burn", "route_law", "capture_body", "final_body", "lower_bound_kg", "lower_bound_to_stop_kg",
    "locked_body", "locked_state", "RouteResult", "route_a", "route_b_case", "route_b", "CaseFuel", "study", "history", "table",
    "coast_steps", "settle", "summary_text", "propellant_panels", "document",
]
