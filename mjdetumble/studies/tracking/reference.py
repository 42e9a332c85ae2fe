"""A plan's reference for the tracker: the selected joints' trajectory, the lock at tf, the planned base rate."""

from __future__ import annotations

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.spin import BASE_X, spin_axes
from mjdetumble.model.rotations import quat_to_matrix
from mjdetumble.planning.problem import PlanProblem, planned_motion
from mjdetumble.planning.trajectory import LockedPlan
from mjdetumble.studies.tracking.options import TrackOptions


class Reference:
    """A plan's reference: the selected joints' trajectory and the planned base angular velocity.

    Args:
        problem: the case's planning problem (nominal model).
        x: (24,) the plan's decision vector.
        dt: step of the planned first-order rollout, s.

    Attributes:
        tf: end of the maneuver, s.
        selected: (8,) controlled joint indices.
        theta_f: (8,) final angles of the controlled joints, rad.
        t: (g,) grid of the planned rollout, s.
        omega_world: (g, 3) planned base angular velocity, inertial frame, rad/s.
        axes: (3, 3) the plan's final principal axes as columns (largest moment first), inertial
            frame, signed so that omega_s1 >= 0 at tf; ``omega_world @ axes`` is the plan's omega_s.
        omega_s: (g, 3) planned base angular velocity in those axes, rad/s (the paper's Fig. 5 curve).
    """

    def __init__(self, problem: PlanProblem, x: np.ndarray, *, dt: float = TrackOptions.reference_dt):
        self.family = problem.family
        self.x = np.asarray(x, float)
        self.tf = float(problem.case.duration)
        self.selected = np.asarray(problem.case.selected)
        self.path = LockedPlan(self.family, self.x, self.tf)
        self.theta_f = self.path.theta_f
        motion = planned_motion(problem, self.x, dt=dt, uniform=True)  # the tracker's grid
        self.motion = motion
        self.t = motion.t
        R = quat_to_matrix(motion.quat)
        self.omega_world = np.einsum("nab,nb->na", R, motion.omega_base)
        I_f, _ = K.locked_inertia(problem.model, K.forward(problem.model, motion.theta[-1]))
        axes = R[-1] @ spin_axes(I_f, motion.omega_base[-1], BASE_X)  # the spin axes at tf, inertial frame
        self.axes = axes
        self.omega_s = self.omega_world @ axes

    @property
    def grid_dt(self) -> float:
        """The planned grid's step, s (the whole maneuver if the grid is one point)."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else self.tf

    def joints(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference (angle rad, rate rad/s, acceleration rad/s^2) of the 8 controlled joints at t, s (``LockedPlan``)."""
        return self.path.joints(t)
