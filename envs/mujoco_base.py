"""A base class with the contract of Gymnasium's ``MujocoEnv``, built on an ``mjdetumble.sim.plant.Plant``.

Gymnasium's own ``gymnasium.envs.mujoco.MujocoEnv`` needs the ``imageio`` package (its renderer
module imports it) and loads the XML itself; this one keeps its contract and takes the plant:

1. ``model``, ``data`` (the plant's ``MjModel`` / ``MjData``), ``init_qpos``, ``init_qvel``, ``frame_skip``
   and ``dt = model.opt.timestep * frame_skip`` (one env step); ``metadata["render_fps"]`` equals
   ``round(1 / dt)`` (checked).
2. ``reset(seed=, options=)`` seeds ``np_random``, calls ``mj_resetData`` and then the subclass's
   ``reset_model()`` (returns the observation) and ``_get_reset_info()`` (returns the info dict).
3. ``do_simulation(ctrl, n_frames)`` writes all actuator controls and advances ``n_frames`` physics
   steps; ``set_state(qpos, qvel)`` and ``state_vector()`` as in MujocoEnv.
4. The subclass defines ``step``, ``reset_model``, ``_set_action_space`` and passes the observation space.
5. ``render()`` returns an (height, width, 3) uint8 frame for ``render_mode="rgb_array"`` (through
   ``mjdetumble.sim.render``, imported on first use, so headless runs need no GL) and opens MuJoCo's passive
   viewer for ``"human"`` (needs a display); ``close()`` releases both and may be called twice.
"""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np

from envs.task import check_render_mode


class PlantMujocoEnv(gym.Env):
    """MujocoEnv's contract (module docstring) on a plant.

    Args:
        plant: the ``mjdetumble.sim.plant.Plant`` to simulate (its options already set).
        frame_skip: physics steps per env step.
        observation_space: the observation space.
        render_mode: None, ``"rgb_array"`` or ``"human"`` (``ValueError`` without a display: ``envs.task.check_render_mode``).
        width: frame width, pixels.
        height: frame height, pixels.
        camera_name: camera of the scene used for ``rgb_array`` frames.
    """

    metadata = {"render_modes": ["human", "rgb_array"]}

    def __init__(
        self,
        plant,
        frame_skip: int,
        *,
        observation_space: gym.spaces.Space,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera_name: str = "overview",
    ):
        check_render_mode(render_mode, self.metadata["render_modes"], env=type(self).__name__)  # "human" needs a display
        self.plant = plant
        self.model, self.data = plant.mj, plant.data
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name) < 0:
            raise ValueError(f"the scene has no camera {camera_name!r}")
        self.width, self.height = int(width), int(height)
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, self.width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, self.height)
        self.init_qpos = self.data.qpos.ravel().copy()
        self.init_qvel = self.data.qvel.ravel().copy()
        self.frame_skip = int(frame_skip)
        if "render_fps" in self.metadata:
            assert int(np.round(1.0 / self.dt)) == self.metadata["render_fps"], (
                f"render_fps {self.metadata['render_fps']} does not match 1 / dt = {1.0 / self.dt:g}"
            )
        self.observation_space = observation_space
        self._set_action_space()
        self.render_mode = render_mode
        self.camera_name = camera_name
        self._renderer = None
        self._viewer = None

    @property
    def dt(self) -> float:
        """Duration of one env step, s."""
        return float(self.model.opt.timestep) * self.frame_skip

    def _set_action_space(self):
        raise NotImplementedError

    def reset_model(self) -> np.ndarray:
        """Set the initial state after ``mj_resetData`` and return the first observation (subclass hook)."""
        raise NotImplementedError

    def _get_reset_info(self) -> dict:
        return {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Seed, reset MuJoCo's data, then ``reset_model`` (the MujocoEnv sequence).

        Args:
            seed: seed of ``np_random``.
            options: passed on by subclasses; unused here.

        Returns:
            (observation, info).
        """
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        obs = self.reset_model()
        info = self._get_reset_info()
        if self.render_mode == "human":
            self.render()
        return obs, info

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Set MuJoCo's qpos (nq,) and qvel (nv,) and recompute derived quantities."""
        assert qpos.shape == (self.model.nq,) and qvel.shape == (self.model.nv,)
        self.data.qpos[:] = np.copy(qpos)
        self.data.qvel[:] = np.copy(qvel)
        mujoco.mj_forward(self.model, self.data)

    def do_simulation(self, ctrl: np.ndarray, n_frames: int) -> None:
        """Write all actuator controls (nu,) and advance n_frames physics steps.

        Raises:
            ValueError: ctrl of the wrong shape.
        """
        if np.shape(ctrl) != (self.model.nu,):
            raise ValueError(f"Action dimension mismatch. Expected {(self.model.nu,)}, found {np.shape(ctrl)}")
        self.data.ctrl[:] = ctrl
        mujoco.mj_step(self.model, self.data, nstep=n_frames)

    def state_vector(self) -> np.ndarray:
        """(nq + nv,) MuJoCo's qpos and qvel."""
        return np.concatenate([self.data.qpos.flat, self.data.qvel.flat])

    def render(self):
        """A frame (rgb_array: (height, width, 3) uint8) or a viewer update (human); None without a render mode."""
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                from mjdetumble.sim.render import Renderer

                self._renderer = Renderer(self.plant, width=self.width, height=self.height, camera=self.camera_name)
            return self._renderer.frame()
        if self.render_mode == "human":
            if self._viewer is None:
                check_render_mode("human", ["human"], env=type(self).__name__)  # GLFW without a display aborts
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        """Release the renderer and the viewer (safe to call more than once)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
