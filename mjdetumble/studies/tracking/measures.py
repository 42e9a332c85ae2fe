"""What a tracking run measured: the base-rate error on the planned grid, the metrics, the history arrays."""

from __future__ import annotations

import numpy as np

from mjdetumble.analytic.spin import omega_principal, transverse_fraction
from mjdetumble.model.params import JOINT_NAMES
from mjdetumble.studies.tracking.reference import Reference
from mjdetumble.studies.tracking.result import MOMENTUM_ANGULAR, MOMENTUM_LINEAR, TrackResult

_SETTLED = 2.0  # (Seconds) the welds' start-up transient is over (tracking_error_after_2s_deg_s)


def omega_error(result: TrackResult, reference: Reference) -> tuple[np.ndarray, np.ndarray]:
    """Tracked minus planned base angular velocity on the planned grid, in the plan's final principal axes.

    Returns:
        ((g,) times, s; (g, 3) error, rad/s, components along p1, p2, p3 of ``reference.axes``).
    """
    g = len(result.grid_t)
    return result.grid_t, (result.grid_omega_world - reference.omega_world[:g]) @ reference.axes


def _momentum_drift(result: TrackResult) -> tuple[float, float]:
    """(angular, linear) largest relative change of the momentum over the run."""
    L, P = result.momentum[:, MOMENTUM_ANGULAR], result.momentum[:, MOMENTUM_LINEAR]
    dL = np.linalg.norm(L - L[0], axis=-1).max() / np.linalg.norm(L[0])
    dP = np.linalg.norm(P - P[0], axis=-1).max() / max(np.linalg.norm(P[0]), 1e-300)
    return dL, dP


def metrics(result: TrackResult, reference: Reference) -> dict:
    """The numbers of a run (JSON-ready; angles in the keys' units).

    Keys: tracking_error_deg_s (max over the maneuver grid of |omega tracked - planned|, inertial),
    tracking_error_time_s (where it occurs), tracking_error_after_2s_deg_s (the same from t = 2 s on,
    after the soft welds' start-up transient, docs/tracking.md),
    joint_tracking_error_rad (max |theta_d - theta| over the maneuver, controlled joints),
    final_omega_s_deg_s (base rate at the end in the principal axes of the PLANT's locked inertia,
    largest moment first), transverse_fraction (at the end), transverse_fraction_tf (at tf),
    max_joint_torque_nm (maneuver), max_hold_torque_nm (coast), weld_residual_m / _rad (max over
    the run), momentum_drift (max relative change of angular and linear momentum over the run;
    both also separately), max_joint_rate_locked_rad_s (all 14 joints over the second half of the
    coast), sim_time_s, wall_s, control_dt_s (the maneuver's control period after the start phase, as
    run: None if the run ended before it; the start phase, the lock and the coast as run are added by
    ``runner.run`` from ``TrackResult.phases``); torque_limit_nm (the plant's, controlled joints; None: unlimited),
    saturation_fraction (share of the maneuver's control periods in which some controlled joint's
    commanded torque exceeded the limit) and saturation_fraction_per_joint (the same per joint;
    both None in the PD mode).
    """
    man = result.t <= result.tf + 1e-12
    coast = ~man
    tg, err = omega_error(result, reference)
    sel = reference.selected
    ws = omega_principal(result.end_inertia, result.end_omega_world, result.end_base_x)
    dL, dP = _momentum_drift(result)
    late = result.t >= result.tf + 0.5 * (result.t[-1] - result.tf)
    en = np.degrees(np.linalg.norm(err, axis=-1))
    settled = tg >= _SETTLED
    return {
        "tracking_error_deg_s": float(en.max()) if len(en) else float("nan"),
        "tracking_error_time_s": float(tg[np.argmax(en)]) if len(en) else float("nan"),
        "tracking_error_after_2s_deg_s": float(en[settled].max()) if settled.any() else None,
        "tracking_error_components_deg_s": np.degrees(np.abs(err).max(0)).tolist() if len(err) else [],
        "joint_tracking_error_rad": float(np.abs(result.theta_ref[man] - result.theta[man][:, sel]).max()),
        "final_omega_s_deg_s": np.degrees(ws).tolist(),
        "transverse_fraction": transverse_fraction(ws),
        "transverse_fraction_tf": (
            transverse_fraction(omega_principal(result.tf_inertia, result.tf_omega_world, result.tf_base_x))
            if result.tf_inertia is not None else None
        ),
        "planned_omega_s_deg_s": np.degrees(reference.omega_s[-1]).tolist(),
        "max_joint_torque_nm": float(np.abs(result.torque[man]).max()),
        "max_hold_torque_nm": float(np.abs(result.torque[coast]).max()) if coast.any() else None,
        "weld_residual_m": float(result.weld_pos.max()),
        "weld_residual_rad": float(result.weld_rot.max()),
        "momentum_drift": float(max(dL, dP)),
        "angular_momentum_drift": float(dL),
        "linear_momentum_drift": float(dP),
        "max_joint_rate_locked_rad_s": float(np.abs(result.theta_dot[late & coast]).max()) if (late & coast).any() else None,
        "sim_time_s": float(result.t[-1]),
        "tf_s": result.tf,
        "mode": result.mode,
        "hold": result.hold,
        "control_dt_s": result.control_dt,
        "wall_s": result.wall_s,
        **_saturation(result, sel),
    }


def _saturation(result: TrackResult, selected: np.ndarray) -> dict:
    """The saturation keys of ``metrics``: the plant's limit and the share of control periods over it, per joint."""
    names = [JOINT_NAMES[i] for i in selected]
    lim = result.torque_limit
    out = {"torque_limit_nm": None if lim is None else [float(v) if np.isfinite(v) else None for v in lim]}
    if result.saturated_periods is None or not result.control_periods:
        return out | {"saturation_fraction": None, "saturation_fraction_per_joint": None}
    n = result.control_periods
    return out | {
        "saturation_fraction": result.saturated_any / n,
        "saturation_fraction_per_joint": {k: int(v) / n for k, v in zip(names, result.saturated_periods, strict=True)},
    }


def history_arrays(result: TrackResult, reference: Reference) -> dict[str, np.ndarray]:
    """The run's histories as named arrays (for ``util.atomic.atomic_savez``)."""
    tg, err = omega_error(result, reference)
    names = (
        "t", "theta", "theta_dot", "theta_ref", "omega_base", "omega_world", "quat", "torque", "weld_pos", "weld_rot", "momentum",
    )
    out = {k: getattr(result, k) for k in names}
    out.update(
        grid_t=tg, grid_omega_world=result.grid_omega_world, grid_omega_error_s=err, planned_t=reference.t,
        planned_omega_world=reference.omega_world, planned_omega_s=reference.omega_s, principal_axes=reference.axes,
    )
    return out
