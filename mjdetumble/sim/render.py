"""Off-screen rendering (MUJOCO_GL=egl works on CPU through Mesa) to PNG and MP4."""

from __future__ import annotations

import os
import types
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402  (after MUJOCO_GL is chosen)


class RenderError(ValueError):
    """A render size or camera the scene cannot give."""


def cameras(mj: mujoco.MjModel) -> list[str]:
    """The scene's camera names."""
    return [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(mj.ncam)]


def check_view(mj: mujoco.MjModel, *, width: int, height: int, camera: str) -> None:
    """Refuse a size outside [1, the scene's offscreen buffer] or an unknown camera.

    Raises:
        RenderError: naming the limit or the valid cameras.
    """
    wmax, hmax = int(mj.vis.global_.offwidth), int(mj.vis.global_.offheight)
    for name, v, vmax in (("width", width, wmax), ("height", height, hmax)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= vmax:
            raise RenderError(f"render {name} must be an integer in [1, {vmax}] (the scene's offscreen buffer), got {v!r}")
    if camera not in cameras(mj):
        raise RenderError(f"unknown camera {camera!r}; the scene's cameras: {cameras(mj)}")


class Renderer:
    """A thin wrapper over mujoco.Renderer bound to one plant.

    Args:
        plant: a ``mjdetumble.sim.plant.Plant``.
        width, height: image size, pixels (at most the scene's offscreen buffer).
        camera: camera name in the scene (``overview``, ``side``, ``top``).

    Raises:
        RenderError: a size outside the offscreen buffer or an unknown camera (``check_view``).
    """

    def __init__(self, plant, *, width: int = 640, height: int = 480, camera: str = "overview"):
        check_view(plant.mj, width=width, height=height, camera=camera)
        self.plant = plant
        self.camera = camera
        self._r = mujoco.Renderer(plant.mj, height=height, width=width)

    def frame(self) -> np.ndarray:
        """(height, width, 3) uint8 image of the plant's current state."""
        self._r.update_scene(self.plant.data, camera=self.camera)
        return self._r.render().copy()

    def set_shadows(self, on: bool) -> None:
        """Switch shadow casting on or off (off renders about 3x faster on CPU Mesa)."""
        self._r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(on)

    def close(self) -> None:
        """Release the GL context."""
        self._r.close()


class PoseRenderer(Renderer):
    """A ``Renderer`` with an ``MjData`` of its own: it renders positions it is given, not the plant's data.

    For a renderer on another thread than the simulation's (``studies.tracking.BackgroundFrames``): ``pose``
    sets the joint and base positions and computes the poses (``mj_forward``); ``frame`` renders them.
    Create and use it on one thread (its GL context is made current there).
    """

    def __init__(self, plant, *, width: int = 640, height: int = 480, camera: str = "overview"):
        self._data = mujoco.MjData(plant.mj)
        super().__init__(types.SimpleNamespace(mj=plant.mj, data=self._data), width=width, height=height, camera=camera)

    def pose(self, qpos: np.ndarray) -> None:
        """Place the system at ``qpos`` (the plant's ``data.qpos`` layout)."""
        self._data.qpos[:] = qpos
        mujoco.mj_forward(self.plant.mj, self._data)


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


def caption(image: np.ndarray, lines: list[str], *, size: int = 16, margin: int = 8) -> np.ndarray:
    """A copy of an image with text lines drawn in its top-left corner (white on a dark band).

    Args:
        image: (height, width, 3) uint8.
        lines: text lines, top to bottom.
        size: font size, pixels.
        margin: distance from the image border, pixels.

    Returns:
        (height, width, 3) uint8.
    """
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(np.ascontiguousarray(image))
    draw = ImageDraw.Draw(img, "RGBA")
    font = ImageFont.load_default(size=size)
    text = "\n".join(lines)
    box = draw.multiline_textbbox((margin, margin), text, font=font, spacing=4)
    draw.rectangle((box[0] - 4, box[1] - 4, box[2] + 4, box[3] + 4), fill=(0, 0, 0, 150))
    draw.multiline_text((margin, margin), text, font=font, fill=(255, 255, 255, 255), spacing=4)
    return np.asarray(img).copy()


def video_frame_count(path: str | Path) -> int:
    """Number of video frames in a file, counted by the ffmpeg binary that wrote it (decodes the stream).

    mediapy's reader rejects imageio-ffmpeg's binary, so this parses ffmpeg's own progress output.

    Raises:
        RuntimeError: ffmpeg failed or printed no frame count.
    """
    import re
    import subprocess

    import imageio_ffmpeg

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    run = subprocess.run([exe, "-nostdin", "-i", str(path), "-map", "0:v:0", "-f", "null", "-"], capture_output=True, text=True)
    counts = re.findall(r"frame=\s*(\d+)", run.stderr)
    if run.returncode != 0 or not counts:
        raise RuntimeError(f"ffmpeg could not read {path}: {run.stderr.strip()[-300:]}")
    return int(counts[-1])


class Mp4Writer:
    """Stream frames into an MP4 (no list of frames in memory), renamed into place atomically on close.

    Use as a context manager; if the block raises, the partial file is deleted and nothing is written.

    Args:
        path: the MP4 to write.
        shape: (height, width) of every frame, pixels.
        fps: frames per second of the clip.
    """

    def __init__(self, path: str | Path, shape: tuple[int, int], *, fps: float):
        self.path = Path(path)
        self.shape = (int(shape[0]), int(shape[1]))
        self.fps = float(fps)
        self.frames = 0
        self._tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        self._w = None

    def __enter__(self) -> "Mp4Writer":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._w = _mediapy().VideoWriter(self._tmp, self.shape, fps=self.fps)
        self._w.__enter__()
        return self

    def add(self, image: np.ndarray) -> None:
        """Append one (height, width, 3) uint8 frame."""
        self._w.add_image(image)
        self.frames += 1

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self._w.__exit__(exc_type, exc, tb)
        finally:
            if exc_type is None:
                os.replace(self._tmp, self.path)
            elif self._tmp.exists():
                self._tmp.unlink()
