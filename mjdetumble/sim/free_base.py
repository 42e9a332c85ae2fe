"""What every MuJoCo plant shares: a free base body addressed by name, the clock, momentum and stepping."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

_POS, _QUAT = 3, 4  # qpos entries of a free joint: position, then attitude (w, x, y, z)
_LIN, _ANG = 3, 3  # qvel entries of a free joint: linear, then angular velocity


class PlantWarning(RuntimeError):
    """MuJoCo raised a warning (instability, bad constraint, ...) during simulation."""


@dataclass(frozen=True)
class FreeJoint:
    """Where one free joint's coordinates sit in MuJoCo's ``qpos`` and ``qvel`` (resolved by name once).

    Attributes:
        body: id of the body the joint moves.
        pos: ``qpos`` slice of the body origin, world frame, m (3,).
        quat: ``qpos`` slice of the attitude (w, x, y, z), body -> world (4,).
        vel: ``qvel`` slice of the origin's velocity, world frame, m/s (3,).
        omega: ``qvel`` slice of the angular velocity, BODY frame, rad/s (3,).
    """

    body: int
    pos: slice
    quat: slice
    vel: slice
    omega: slice

    @classmethod
    def named(cls, mj: mujoco.MjModel, name: str) -> FreeJoint:
        """Resolve the free joint ``name`` of a compiled model.

        Raises:
            ValueError: no free joint of that name.
        """
        j = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0 or mj.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"no free joint named {name!r}")
        q, v = int(mj.jnt_qposadr[j]), int(mj.jnt_dofadr[j])
        return cls(
            body=int(mj.jnt_bodyid[j]),
            pos=slice(q, q + _POS),
            quat=slice(q + _POS, q + _POS + _QUAT),
            vel=slice(v, v + _LIN),
            omega=slice(v + _LIN, v + _LIN + _ANG),
        )


class FreeBasePlant:
    """Named accessors shared by the plants (``plant.Plant``, ``thrusters_plant.FreeBody``).

    Contract for subclasses:

    1. Set ``self.mj`` (``MjModel``) and ``self.data`` (``MjData``), then call ``_bind_base`` once,
       before any accessor is used.
    2. ``_bind_base(joint, momentum_root=...)`` names the free joint of the base body (the one
       ``base_*`` reads) and the body whose subtree ``momentum`` sums (0, the world: every body).
    3. Accessors return copies; setters leave derived quantities to ``forward``.
    """

    mj: mujoco.MjModel
    data: mujoco.MjData
    _base: FreeJoint
    _momentum_root: int

    def _bind_base(self, joint: str, *, momentum_root: int | None = None) -> None:
        """Resolve the base's free joint by name (ValueError if missing); momentum about ``momentum_root``'s subtree.

        Args:
            joint: name of the base body's free joint.
            momentum_root: body id whose subtree ``momentum`` covers (default: the base body).
        """
        self._base = FreeJoint.named(self.mj, joint)
        self._momentum_root = self._base.body if momentum_root is None else int(momentum_root)

    # --- clock ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics timestep, s."""
        return float(self.mj.opt.timestep)

    def set_timestep(self, timestep: float) -> None:
        """Change the physics timestep, s (the tracking loop's locked coast: ``TrackOptions.coast_dt``)."""
        if not (np.isfinite(timestep) and timestep > 0):
            raise ValueError(f"timestep must be a positive number of seconds, got {timestep}")
        self.mj.opt.timestep = float(timestep)

    # --- the base body ----------------------------------------------------------------------
    def base_pos(self) -> np.ndarray:
        """(3,) base CM position, inertial frame, m."""
        return self.data.qpos[self._base.pos].copy()

    def base_quat(self) -> np.ndarray:
        """(4,) base attitude (w, x, y, z), base -> inertial."""
        return self.data.qpos[self._base.quat].copy()

    def base_vel(self) -> np.ndarray:
        """(3,) base CM velocity, inertial frame, m/s."""
        return self.data.qvel[self._base.vel].copy()

    def base_omega(self) -> np.ndarray:
        """(3,) base angular velocity in the base frame, rad/s."""
        return self.data.qvel[self._base.omega].copy()

    def base_rotation(self) -> np.ndarray:
        """(3, 3) base attitude as a rotation matrix, base -> inertial (from qpos, always current)."""
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, self.data.qpos[self._base.quat])
        return R.reshape(3, 3)

    def base_omega_world(self) -> np.ndarray:
        """(3,) base angular velocity in the inertial frame, rad/s."""
        return self.base_rotation() @ self.base_omega()

    # --- diagnostics and stepping -----------------------------------------------------------
    def forward(self) -> None:
        """Recompute every derived quantity (positions, constraint rows) at the current state.

        After ``step`` MuJoCo's position-dependent fields belong to the last integrator stage, not
        to the new state; call this before reading them (``Plant.locked_inertia``, ``Plant.weld_residual``,
        ...). It does not change the trajectory.
        """
        mujoco.mj_forward(self.mj, self.data)

    def momentum(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear momentum (N s) and angular momentum about the subtree's CM (N m s), inertial.

        The subtree is the momentum root's (``_bind_base``): the whole system for ``Plant``.
        """
        mujoco.mj_subtreeVel(self.mj, self.data)
        b = self._momentum_root
        P = self.data.subtree_linvel[b] * self.mj.body_subtreemass[b]
        return P.copy(), self.data.subtree_angmom[b].copy()

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far: {name: count} (empty when clean)."""
        return {
            mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(self.data.warning) if w.number
        }

    def _raise_on_warning(self) -> None:
        w = self.warnings()
        raise PlantWarning(f"MuJoCo warnings at t = {self.time:.4f} s: {w or 'non-finite state'}")

    def advance(self, n: int = 1) -> None:
        """Advance n physics steps, like ``step`` but with a cheaper check (for long loops).

        Raises:
            PlantWarning: if MuJoCo raised a warning or the state became non-finite.
        """
        mujoco.mj_step(self.mj, self.data, nstep=int(n))
        if self.data.warning.number.any() or not np.isfinite(self.data.qpos).all():
            self._raise_on_warning()

    def step(self, n: int = 1) -> None:
        """Advance n physics steps.

        Raises:
            PlantWarning: if MuJoCo raised a warning or the state became non-finite.
        """
        mujoco.mj_step(self.mj, self.data, nstep=int(n))
        if self.warnings() or not np.all(np.isfinite(self.data.qpos)):
            self._raise_on_warning()
