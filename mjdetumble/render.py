"""Off-screen rendering (MUJOCO_GL=egl works on CPU through Mesa) to PNG and MP4."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402  (after MUJOCO_GL is chosen)


class Renderer:
    """A thin wrapper over mujoco.Renderer bound to one plant.

    Args:
        plant: a ``mjdetumble.plant.Plant``.
        width, height: image size, pixels.
        camera: camera name in the scene (``overview``, ``side``, ``top``).
    """

    def __init__(self, plant, *, width: int = 640, height: int = 480, camera: str = "overview"):
        self.plant = plant
        self.camera = camera
        self._r = mujoco.Renderer(plant.mj, height=height, width=width)

    def frame(self) -> np.ndarray:
        """(height, width, 3) uint8 image of the plant's current state."""
        self._r.update_scene(self.plant.data, camera=self.camera)
        return self._r.render().copy()

    def close(self) -> None:
        """Release the GL context."""
        self._r.close()


def _mediapy():
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an image atomically (temporary file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    _mediapy().write_image(tmp, image)
    os.replace(tmp, path)
    return path


def write_mp4(path: str | Path, frames, fps: float) -> Path:
    """Write frames (iterable of HxWx3 uint8) to an MP4 atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    _mediapy().write_video(tmp, list(frames), fps=fps)
    os.replace(tmp, path)
    return path
