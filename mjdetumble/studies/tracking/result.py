"""What a tracking run records: the sampled histories, the planned grid, the state at tf and at the end."""

from __future__ import annotations

import dataclasses

import numpy as np

from mjdetumble.analytic.state import NU_BASE_ANGULAR, NU_JOINTS
from mjdetumble.model.params import N_JOINTS

MOMENTUM_LINEAR = slice(0, 3)  # TrackResult.momentum[:, MOMENTUM_LINEAR]: linear momentum, N s
MOMENTUM_ANGULAR = slice(3, 6)  # angular momentum about the system CM, N m s


@dataclasses.dataclass
class TrackResult:
    """Histories of one tracking run, sampled at every control update (m samples).

    Attributes:
        t: (m,) s.
        theta: (m, 14) joint angles, rad.
        theta_dot: (m, 14) joint rates, rad/s.
        theta_ref: (m, 8) reference angles of the controlled joints, rad.
        omega_base: (m, 3) base angular velocity, base frame, rad/s.
        omega_world: (m, 3) base angular velocity, inertial frame, rad/s.
        quat: (m, 4) base attitude.
        torque: (m, 14) joint torques applied over the next period (computed torque) or the servo
            torques at the sample (pd), N m.
        weld_pos: (m,) largest weld position error, m.  weld_rot: (m,) rotation error, rad.
        momentum: (m, 6) linear (N s) and angular momentum about the system CM (N m s), inertial
            (``MOMENTUM_LINEAR``, ``MOMENTUM_ANGULAR``).
        grid_t: (g,) the planned rollout's grid times reached, s.
        grid_omega_world: (g, 3) tracked base angular velocity there, inertial, rad/s.
        tf: end of the maneuver, s.
        end_inertia: (3, 3) the plant's locked inertia at the end, inertial, kg m^2.
        end_omega_world: (3,) base angular velocity at the end, inertial, rad/s.
        end_base_x: (3,) the base's x axis at the end, inertial (fixes the spin axes' signs).
        tf_inertia, tf_omega_world, tf_base_x: the same at tf (None if the run stopped earlier).
        tf_theta: (14,) joint angles at tf, rad.  tf_base_R: (3, 3) base rotation at tf (None if it stopped earlier).
        mode, hold: the options used.  control_dt: the maneuver's control period after the start phase, as run, s
            (None if the run ended before it).
        phases: every control phase as run (``options.phases_run``: the start phase's period and window, the
            maneuver's and the lock's periods, the coast's length; None where a phase did not run).
        frames: number of frames handed to ``on_frame``.
        wall_s: wall time of the loop, s.
        torque_limit: (8,) the plant's torque limits of the controlled joints, N m (inf: unlimited).
        coast_steps: plant timesteps per physics step of the coast (``TrackOptions.coast_dt``; 1: the plant's own).
        saturated_periods: (8,) control periods of the maneuver in which each controlled joint's
            commanded torque exceeded its limit (MuJoCo then applied the limit); None in the PD mode.
        control_periods: control periods of the maneuver.
        saturated_any: control periods of the maneuver in which any controlled joint saturated.
    """

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ref: np.ndarray
    omega_base: np.ndarray
    omega_world: np.ndarray
    quat: np.ndarray
    torque: np.ndarray
    weld_pos: np.ndarray
    weld_rot: np.ndarray
    momentum: np.ndarray
    grid_t: np.ndarray
    grid_omega_world: np.ndarray
    tf: float
    end_inertia: np.ndarray
    end_omega_world: np.ndarray
    end_base_x: np.ndarray
    tf_inertia: np.ndarray | None
    tf_omega_world: np.ndarray | None
    tf_base_x: np.ndarray | None
    mode: str
    hold: str
    control_dt: float | None
    frames: int
    wall_s: float
    torque_limit: np.ndarray | None = None
    coast_steps: int = 1
    saturated_periods: np.ndarray | None = None
    control_periods: int = 0
    saturated_any: int = 0
    tf_theta: np.ndarray | None = None
    tf_base_R: np.ndarray | None = None
    phases: dict | None = None


class Recorder:
    """Fills a ``TrackResult`` from the plant during a run (the plant's derived quantities must be current).

    Args:
        samples: number of samples the run will take (m).
        controlled: number of controlled joints (8).
    """

    def __init__(self, samples: int, controlled: int):
        m = samples
        self.rec = {
            "t": np.empty(m), "theta": np.empty((m, N_JOINTS)), "theta_dot": np.empty((m, N_JOINTS)),
            "theta_ref": np.empty((m, controlled)), "omega_base": np.empty((m, 3)), "omega_world": np.empty((m, 3)),
            "quat": np.empty((m, 4)), "torque": np.empty((m, N_JOINTS)), "weld_pos": np.empty(m), "weld_rot": np.empty(m),
            "momentum": np.empty((m, 6)),
        }
        self.i = 0
        self.grid_t: list[float] = []
        self.grid_w: list[np.ndarray] = []
        self.tf_inertia = self.tf_omega = self.tf_base_x = self.tf_theta = self.tf_base_R = None

    def grid(self, plant, t: float) -> None:
        """Record the base rate (inertial, rad/s) at a grid time t, s, of the planned rollout."""
        self.grid_t.append(t)
        self.grid_w.append(plant.base_omega_world())

    def at_tf(self, plant) -> None:
        """Record the locked inertia, base rate and base x axis at tf (inertial frame)."""
        self.tf_inertia, self.tf_omega = plant.locked_inertia(), plant.base_omega_world()
        self.tf_base_x = plant.base_rotation()[:, 0].copy()
        self.tf_theta, self.tf_base_R = plant.joint_angles(), plant.base_rotation()

    def sample(self, plant, t: float, theta_d: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Record one sample at t, s, with the reference angles (8,) rad and the torques (14,) N m.

        Returns:
            (14,) the joint angles recorded, rad.
        """
        rec, i = self.rec, self.i
        theta, nu = plant.joint_angles(), plant.nu()
        P, L = plant.momentum()
        rec["t"][i] = t
        rec["theta"][i] = theta
        rec["theta_dot"][i] = nu[NU_JOINTS]
        rec["theta_ref"][i] = theta_d
        rec["omega_base"][i] = nu[NU_BASE_ANGULAR]
        rec["omega_world"][i] = plant.base_omega_world()
        rec["quat"][i] = plant.base_quat()
        rec["torque"][i] = torque
        rec["weld_pos"][i], rec["weld_rot"][i] = plant.weld_residual()
        rec["momentum"][i, MOMENTUM_LINEAR], rec["momentum"][i, MOMENTUM_ANGULAR] = P, L
        self.i = i + 1
        return theta

    def result(self, plant, *, tf: float, mode: str, hold: str, control_dt: float | None, frames: int,
               wall_s: float) -> TrackResult:
        """The finished run, with the plant's state at the end (its derived quantities current).

        Args:
            plant: the plant at the end of the run.
            tf: end of the maneuver, s.
            mode: the tracking mode.
            hold: the hold used (``"servo"`` for pd).
            control_dt: control period of the maneuver after its start phase, as run, s (None: it did not run).
            frames: frames handed to ``on_frame``.
            wall_s: wall time of the loop, s.
        """
        out = {k: v[: self.i].copy() for k, v in self.rec.items()}
        return TrackResult(
            **out,
            grid_t=np.array(self.grid_t),
            grid_omega_world=np.array(self.grid_w).reshape(-1, 3),
            tf=tf,
            end_inertia=plant.locked_inertia(),
            end_omega_world=plant.base_omega_world(),
            end_base_x=plant.base_rotation()[:, 0].copy(),
            tf_inertia=self.tf_inertia,
            tf_omega_world=self.tf_omega,
            tf_base_x=self.tf_base_x,
            tf_theta=self.tf_theta,
            tf_base_R=self.tf_base_R,
            mode=mode,
            hold=hold,
            control_dt=control_dt,
            frames=frames,
            wall_s=wall_s,
        )
