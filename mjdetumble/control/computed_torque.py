"""Joint-space tracking on the analytic closed-chain model: the computed-torque law (paper eqs. 41-47).

From the condensed dynamics nu_dot = h + B u with torque only on the 8 selected joints (u1 = u3 = 0),
the selected rows read q2_ddot = h2 + B22 u2. With e = theta_d - q2 the law

    u2 = B22^-1 (theta_d_ddot + K_D e_dot + K_P e - h2)                                  (eq. 44)

gives the error dynamics e_ddot + K_D e_dot + K_P e = 0 (eq. 45). h and B come from the NOMINAL
analytic model evaluated at the measured state (``dynamics.tree_terms`` + ``dynamics.condensed``).

A digital controller updates u2 every control period and holds it in between. ``SampledHold``
either holds u2 as computed (zero-order hold, ``"zoh"``) or holds the value extrapolated to the
middle of the coming period from the last two updates (``"predictive"``): the held torque is still
piecewise constant, but its half-period lag, which makes the tracking error proportional to the
period, is removed to first order (docs/tracking.md measures both).

Also here: the constant joint inertias that scale the PD baseline's gains. numpy only (no MuJoCo).
"""

from __future__ import annotations

import numpy as np

from mjdetumble.analytic import batched
from mjdetumble.analytic import dynamics as D
from mjdetumble.analytic.state import NU_SIZE, joint_index
from mjdetumble.model.params import N_JOINTS, Model

HOLD_MODES = ("predictive", "zoh")


def computed_torque(
    h: np.ndarray,
    B: np.ndarray,
    selected: np.ndarray,
    q2: np.ndarray,
    q2_dot: np.ndarray,
    theta_d: np.ndarray,
    theta_d_dot: np.ndarray,
    theta_d_ddot: np.ndarray,
    *,
    kp: np.ndarray | float,
    kd: np.ndarray | float,
) -> np.ndarray:
    """The computed-torque law (eq. 44) given h and B.

    Args:
        h: (..., 20) bias accelerations of the condensed dynamics.
        B: (..., 20, 20) input matrix of the condensed dynamics.
        selected: (8,) indices 0..13 of the controlled joints (any order).
        q2: (..., 8) measured angles of the controlled joints, rad.
        q2_dot: (..., 8) measured rates of the controlled joints, rad/s.
        theta_d: (..., 8) reference angles, rad.
        theta_d_dot: (..., 8) reference rates, rad/s.
        theta_d_ddot: (..., 8) reference accelerations, rad/s^2.
        kp: proportional gain, scalar or (8,), 1/s^2.
        kd: derivative gain, scalar or (8,), 1/s.

    Returns:
        (..., 8) joint torques u2, N m, in the order of ``selected``.
    """
    idx = joint_index(np.asarray(selected))
    return law_on_blocks(h[..., idx], B[..., idx[:, None], idx], q2, q2_dot, theta_d, theta_d_dot, theta_d_ddot, kp=kp, kd=kd)


def law_on_blocks(h2, B22, q2, q2_dot, theta_d, theta_d_dot, theta_d_ddot, *, kp, kd) -> np.ndarray:
    """``computed_torque`` given the controlled joints' blocks h2 (..., 8) and B22 (..., 8, 8) only."""
    v = theta_d_ddot + kd * (theta_d_dot - q2_dot) + kp * (theta_d - q2) - h2
    return np.linalg.solve(B22, v[..., None])[..., 0]


class ComputedTorque:
    """The computed-torque tracker of the controlled joints on a fixed (nominal) analytic model.

    Args:
        model: the model the controller believes in (the nominal one, also for a perturbed plant).
        selected: (8,) indices of the controlled joints.
        kp: proportional gain K_P (scalar or (8,)), 1/s^2; the paper's 50.
        kd: derivative gain K_D (scalar or (8,)), 1/s; the paper's 5.
        compiled: compute h2 and B22 with the numba kernel (``batched_numba.mixed_selected``, about 4x faster per
            update) or with ``dynamics.condensed``; None: the kernel when the batched backend is numba
            (``MJDETUMBLE_BATCHED=numpy`` selects the numpy path for both).
    """

    def __init__(self, model: Model, selected: np.ndarray, *, kp: float | np.ndarray = 50.0, kd: float | np.ndarray = 5.0,
                 compiled: bool | None = None):
        self.model = model
        self.selected = np.asarray(selected, dtype=int)
        if self.selected.ndim != 1 or len(set(self.selected.tolist())) != self.selected.size:
            raise ValueError(f"selected must be distinct joint indices, got {selected}")
        if self.selected.min() < 0 or self.selected.max() >= N_JOINTS:
            raise ValueError(f"selected joint indices must lie in 0..{N_JOINTS - 1}, got {self.selected.tolist()}")
        self.kp = np.broadcast_to(np.asarray(kp, float), self.selected.shape).copy()
        self.kd = np.broadcast_to(np.asarray(kd, float), self.selected.shape).copy()
        if not (np.all(self.kp > 0) and np.all(self.kd > 0)):
            raise ValueError("gains K_P and K_D must be positive")
        self.compiled = batched.backend() == "numba" if compiled is None else bool(compiled)
        if self.compiled:
            try:
                from mjdetumble.analytic.batched_numba import mixed_selected
            except ImportError as exc:
                raise ValueError(f"compiled=True needs numba ({exc})") from exc
            self._blocks = mixed_selected

    def __call__(
        self, theta: np.ndarray, nu: np.ndarray, theta_d: np.ndarray, theta_d_dot: np.ndarray, theta_d_ddot: np.ndarray
    ) -> np.ndarray:
        """Torques of the controlled joints at a measured state.

        Args:
            theta: (14,) measured joint angles H2..H15, rad.
            nu: (20,) measured quasi-velocities (base CM velocity and base angular velocity, both in
                the base frame, then the 14 joint rates; the layout of ``analytic.state``).
            theta_d: (8,) reference angles of the controlled joints (order of ``selected``), rad.
            theta_d_dot: (8,) reference rates, rad/s.
            theta_d_ddot: (8,) reference accelerations, rad/s^2.

        Returns:
            (8,) torques u2, N m.
        """
        sel = self.selected
        if self.compiled:  # the same blocks of h and B, compiled (agree with the numpy path to roundoff)
            h2, B22 = self._blocks(self.model, theta, nu, sel)
            return law_on_blocks(h2, B22, theta[sel], nu[joint_index(sel)], theta_d, theta_d_dot, theta_d_ddot,
                                 kp=self.kp, kd=self.kd)
        h, B = D.condensed(D.tree_terms(self.model, theta, nu))
        return computed_torque(
            h, B, sel, theta[sel], nu[joint_index(sel)], theta_d, theta_d_dot, theta_d_ddot, kp=self.kp, kd=self.kd
        )


class SampledHold:
    """What a digital controller applies between updates.

    Args:
        mode: ``"zoh"`` holds each update as computed; ``"predictive"`` holds the linear
            extrapolation of the last two updates to the middle of the coming period,
            u_k + (u_k - u_{k-1}) (T_next / 2) / (t_k - t_{k-1}) (the first update is held as computed).
    """

    def __init__(self, mode: str = "predictive"):
        if mode not in HOLD_MODES:
            raise ValueError(f"unknown hold mode {mode!r}; choose from {list(HOLD_MODES)}")
        self.mode = mode
        self._last: tuple[float, np.ndarray] | None = None

    def reset(self) -> None:
        """Forget the previous update (e.g. when the reference jumps)."""
        self._last = None

    def __call__(self, u: np.ndarray, t: float, period: float) -> np.ndarray:
        """The value to hold over the coming period.

        Args:
            u: this update (any shape, e.g. (8,) N m).
            t: time of this update, s.
            period: length of the coming hold, s.

        Returns:
            The held value, same shape as u.
        """
        u = np.asarray(u, float)
        held = u
        if self.mode == "predictive" and self._last is not None and t > self._last[0]:
            t0, u0 = self._last
            held = u + (u - u0) * (0.5 * period / (t - t0))
        self._last = (float(t), u.copy())
        return held


def joint_inertias(model: Model, theta: np.ndarray, selected: np.ndarray) -> np.ndarray:
    """Apparent inertia of each controlled joint in the closed chain: diag(B22^-1) at one configuration.

    Entry i is the torque joint i needs per unit acceleration while the other controlled joints are
    held and the remaining ones follow the loop. B does not depend on velocities.

    Args:
        model: the physical model.
        theta: (14,) joint angles, rad (closure-consistent).
        selected: (8,) indices of the controlled joints.

    Returns:
        (8,) kg m^2, in the order of ``selected``.
    """
    _, B = D.condensed(D.tree_terms(model, theta, np.zeros(NU_SIZE)))
    idx = joint_index(np.asarray(selected))
    return np.diag(np.linalg.inv(B[np.ix_(idx, idx)])).copy()


__all__ = ["HOLD_MODES", "computed_torque", "ComputedTorque", "SampledHold", "joint_inertias"]
