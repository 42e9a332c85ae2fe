"""The first-order bound: the uniaxial residual at tf linearized in the 64 inertia parameters, its worst case."""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Iterable

import numpy as np

from mjdetumble.analytic.initial import state_from
from mjdetumble.analytic.rollout import rollout
from mjdetumble.analytic.spin import principal_axes
from mjdetumble.model.cases import Case
from mjdetumble.model.params import BODY_NAMES, N_BODIES, Model
from mjdetumble.planning.cost import uniaxial_residual
from mjdetumble.planning.plan_file import Plan
from mjdetumble.planning.problem import PlanProblem
from mjdetumble.studies import tracking
from mjdetumble.studies.robustness.draws import RobustnessError
from mjdetumble.studies.robustness.runner import Runner

_FD_STEP = 1e-4  # relative finite-difference step of the inertia sensitivities (dimensionless)
_ANGLES = 7200  # directions searched by the worst case over the error box (2-D, exact up to cos(pi / _ANGLES))
N_PARAMS = 4 * N_BODIES  # masses, then the 3 principal moments of each body
PARAM_NAMES: tuple[str, ...] = tuple(f"m {b}" for b in BODY_NAMES) + tuple(
    f"J{a} {b}" for b in BODY_NAMES for a in ("x", "y", "z")
)


def coast_envelope(inertia: np.ndarray, omega: np.ndarray) -> float:
    """Largest transverse fraction a torque-free rigid body reaches from this state (its polhode).

    With I1 > I2 > I3 the principal moments and w the rate in those axes, C = I2 (I1 - I2) w2^2 +
    I3 (I1 - I3) w3^2 and |L|^2 are conserved; the transverse rate peaks where w3 = 0 or w2 = 0.

    Args:
        inertia: (3, 3) locked inertia, kg m^2, in the frame of ``omega``.
        omega: (3,) angular velocity, rad/s.

    Returns:
        max of sqrt(w2^2 + w3^2) / |w| over the torque-free motion (nan if the state does not spin
        about the maximum axis).
    """
    lam, P = principal_axes(np.asarray(inertia, float))
    w = P.T @ np.asarray(omega, float)
    i1, i2, i3 = lam
    a2, a3 = i2 * (i1 - i2), i3 * (i1 - i3)
    c = a2 * w[1] ** 2 + a3 * w[2] ** 2
    l2 = float(np.sum((lam * w) ** 2))
    best = 0.0
    for ik, ak in ((i2, a2), (i3, a3)):
        if ak <= 0:
            return float("nan")
        wk2 = c / ak
        w12 = (l2 - ik**2 * wk2) / i1**2
        if w12 <= 0:
            return float("nan")
        best = max(best, math.sqrt(wk2 / (w12 + wk2)))
    return best


def predicted_residual(problem: PlanProblem, x: np.ndarray, plant_model: Model, *, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Uniaxial residual at tf of a plan on a plant with other masses, by the first-order rollout (perfect joint tracking).

    The plant starts from the nominal problem's joint angles and velocities (as ``tracking.simulate``
    does), so its momentum is the plant's at those velocities.

    Args:
        problem: the NOMINAL planning problem (initial state, trajectory family).
        x: (24,) the plan's decision vector.
        plant_model: the plant's model (same geometry).
        dt: rollout step, s.

    Returns:
        ((3,) residual r = (w - p1 (p1 . w)) / |w| at tf, base frame, |r| = transverse fraction;
        (3, 3) the plant's locked inertia at tf, base frame, kg m^2). nan if the closure turned singular.
    """
    st = problem.state
    sp = st if plant_model is problem.model else state_from(plant_model, st.theta, st.nu, base_pos=st.base_pos,
                                                            base_quat=st.base_quat)
    res = rollout(plant_model, sp, problem.case.selected, problem.family, np.asarray(x, float), dt=dt)
    if not res.ok[0]:
        return np.full(3, np.nan), np.full((3, 3), np.nan)
    return uniaxial_residual(res.inertia_f, res.omega_f)[0], res.inertia_f[0]


def perturb_parameter(model: Model, index: int, step: float) -> Model:
    """The model with parameter ``index`` (``PARAM_NAMES``: 16 masses, then Jx, Jy, Jz per body) scaled by 1 + step."""
    if index < N_BODIES:
        mass = np.array(model.mass)
        mass[index] *= 1.0 + step
        return model.replace(mass=mass)
    inertia = np.array(model.inertia)
    b, a = divmod(index - N_BODIES, 3)
    inertia[b, a] *= 1.0 + step
    return model.replace(inertia=inertia)


def linear_worst_case(v: np.ndarray, W: np.ndarray, error: float, *, angles: int = _ANGLES) -> float:
    """Max |v + W d| over the box |d_i| <= error, for 2-D v, an upper bound exact to a factor 1 / cos(pi / angles).

    max over the box of |y| = max over unit u of (u . v + error sum_i |u . W_i|), searched on ``angles``
    directions; the result is divided by cos(pi / angles), so it never falls below the true maximum.

    Args:
        v: (2,) the value at d = 0.
        W: (2, n) the linear map.
        error: half-width of the box (>= 0).
        angles: directions searched.

    Returns:
        The bound (same unit as v).
    """
    phi = np.arange(angles) * (2 * np.pi / angles)
    u = np.stack([np.cos(phi), np.sin(phi)], -1)
    g = u @ np.asarray(v, float) + error * np.abs(u @ np.asarray(W, float)).sum(-1)
    return float(g.max() / math.cos(math.pi / angles))


@dataclasses.dataclass(frozen=True)
class Sensitivity:
    """The uniaxial residual at tf, linearized in the 64 relative inertia errors (first-order rollout).

    Attributes:
        r0: (3,) nominal residual, base frame at tf (|r0| = the plan's transverse fraction).
        S: (3, 64) d r / d (relative error) of each parameter (``PARAM_NAMES``), base frame.
        moments: (3,) nominal principal moments at tf, kg m^2, largest first.
        axes: (3, 3) nominal principal axes at tf as columns, base frame.
        dt: rollout step, s.
        step: relative finite-difference step.
    """

    r0: np.ndarray
    S: np.ndarray
    moments: np.ndarray
    axes: np.ndarray
    dt: float
    step: float

    def bound(self, error: float) -> dict:
        """First-order worst case of the transverse fraction over every draw of a level.

        Returns:
            dict with tf (at tf), coast (largest over the coast's polhode, any phase), expected_rms_tf
            (sqrt(|r0|^2 + error^2 / 3 |S|_F^2): the RMS for independent uniform draws), all dimensionless.
        """
        P23 = self.axes[:, 1:]
        v, W = P23.T @ self.r0, P23.T @ self.S
        i1, i2, i3 = self.moments
        a = np.array([i2 * (i1 - i2), i3 * (i1 - i3)])
        D = np.sqrt(a)[:, None]
        return {
            "tf": linear_worst_case(v, W, error),
            "coast": linear_worst_case(D[:, 0] * v, D * W, error) / math.sqrt(a.min()),
            "expected_rms_tf": float(math.sqrt(self.r0 @ self.r0 + error**2 / 3 * np.sum(self.S**2))),
        }

    def to_json(self, errors: Iterable[float] = ()) -> dict:
        """The sensitivity, its largest terms and the bounds at ``errors`` (JSON-ready)."""
        norms = np.linalg.norm(self.S, axis=0)
        top = np.argsort(norms)[::-1][:8]
        i1, i2, i3 = self.moments
        a2, a3 = i2 * (i1 - i2), i3 * (i1 - i3)
        return {
            "method": "first-order rollout (perfect joint tracking), forward differences, worst case over the error box "
                      "and the coast's polhode (docs/robustness.md)",
            "dt_s": self.dt, "fd_step": self.step, "nominal_transverse_tf": float(np.linalg.norm(self.r0)),
            "moments_kg_m2": self.moments.tolist(), "polhode_gain": float(math.sqrt(max(a2, a3) / min(a2, a3))),
            "sum_column_norms": float(norms.sum()), "frobenius": float(np.linalg.norm(self.S)),
            "largest": [{"parameter": PARAM_NAMES[i], "norm": float(norms[i])} for i in top],
            "levels": {f"{e:g}": self.bound(e) for e in errors},
            "S": self.S.tolist(), "r0": self.r0.tolist(), "axes": self.axes.tolist(),
        }


def _sensitivity_column(spec: tuple) -> np.ndarray:
    """One finite-difference evaluation (a Runner task): the residual with parameter ``index`` perturbed (-1: nominal)."""
    case, plan, model, index, step, dt = spec
    problem = PlanProblem.for_plan(model, case, plan)
    pm = model if index < 0 else perturb_parameter(model, index, step)
    r, inertia = predicted_residual(problem, plan.x, pm, dt=dt)
    return np.concatenate([r, inertia.ravel()])


def inertia_sensitivity(
    case: Case, plan: Plan, *, model: Model, runner: "Runner | None" = None, dt: float = tracking.TrackOptions.reference_dt,
    step: float = _FD_STEP, progress: Callable[[], None] | None = None,
) -> Sensitivity:
    """Linearize the plan's uniaxial residual at tf in the 64 relative inertia errors (65 first-order rollouts).

    Args:
        case: the case.
        plan: its plan.
        model: the nominal model.
        runner: where the rollouts run (default: this process).
        dt: rollout step, s.
        step: relative finite-difference step.
        progress: called after each rollout.

    Returns:
        Sensitivity.

    Raises:
        RobustnessError: a rollout failed (closure singular at the nominal or a perturbed model).
    """
    specs = [(case, plan, model, i, step, dt) for i in range(-1, N_PARAMS)]
    out = np.empty((len(specs), 12))
    with runner or Runner(backend="serial", workers=1) as r:
        for i, value, exc in r.map_unordered(_sensitivity_column, specs):
            if exc is not None:
                raise RobustnessError(f"sensitivity rollout {i - 1} failed: {exc}")
            out[i] = value
            if progress:
                progress()
    if not np.all(np.isfinite(out)):
        raise RobustnessError("the first-order rollout turned singular at the nominal or a perturbed model")
    r0 = out[0, :3]
    S = (out[1:, :3] - r0).T / step
    moments, axes = principal_axes(out[0, 3:].reshape(3, 3))
    return Sensitivity(r0=r0, S=S, moments=moments, axes=axes, dt=float(dt), step=float(step))
