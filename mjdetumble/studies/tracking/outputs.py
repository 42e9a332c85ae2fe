"""What a tracking run shows: the captioned time-lapse frames, the video's timing, the paper-like figures."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mjdetumble.studies.tracking.measures import omega_error
from mjdetumble.studies.tracking.options import TrackingError
from mjdetumble.util.timing import whole_steps

if TYPE_CHECKING:
    from mjdetumble.studies.tracking.runner import CaseRun


class FrameRecorder:
    """An ``on_frame`` callback that renders the plant, captions each frame and streams it into an MP4.

    The caption gives the case, simulated time, phase, the time-lapse factor, |omega| and the
    transverse rate sqrt(omega_s2^2 + omega_s3^2) in the plant's current principal axes.

    Args:
        writer: an open ``render.Mp4Writer``.
        renderer: a ``render.Renderer`` bound to the plant being simulated.
        label: first words of the caption (e.g. the case name).
        speed: time-lapse factor (simulated seconds per clip second).
        keep_at: also keep the frame nearest to this simulated time (``still``), s.
    """

    def __init__(self, writer, renderer, *, label: str, speed: float, keep_at: float | None = None):
        self.writer, self.renderer = writer, renderer
        self.label, self.speed, self.keep_at = label, float(speed), keep_at
        self.still: np.ndarray | None = None
        self._still_dt = np.inf

    def __call__(self, plant, info: dict) -> None:
        """Render, caption and append one frame (see ``simulate``'s on_frame)."""
        from mjdetumble.sim.render import caption

        ws = np.degrees(info["omega_s"])
        phase = "maneuver" if info["phase"] == "maneuver" else "joints locked, coasting"
        lines = [
            f"{self.label}   t = {info['t']:6.1f} s   {phase}   (x{self.speed:.3g})",
            f"|w| = {np.linalg.norm(ws):.4f} deg/s   transverse w = {np.hypot(ws[1], ws[2]):.2e} deg/s "
            f"({info['transverse']:.1e} of |w|)",
        ]
        img = caption(self.renderer.frame(), lines)
        self.writer.add(img)
        if self.keep_at is not None and abs(info["t"] - self.keep_at) < self._still_dt:
            self._still_dt = abs(info["t"] - self.keep_at)
            self.still = img


class BackgroundFrames:
    """A ``FrameRecorder`` whose frames are rendered, captioned and encoded on a thread of their own.

    The simulation hands over each frame's joint and base positions (``qpos``) and info and goes on; the
    thread poses its own ``MjData`` there (``render.PoseRenderer``), renders with its own GL context (made in
    that thread) and writes the MP4. MuJoCo's bindings release the GIL inside ``mj_step`` and the renderer, so
    the two overlap on two cores. At most ``queue`` frames wait (memory stays bounded; the simulation waits
    when the renderer falls behind). Use as a context manager: leaving it waits for the last frame and
    raises what the thread raised.

    Args:
        writer: an open ``render.Mp4Writer``.
        plant: the plant being simulated (its compiled model; the thread keeps its own data).
        width, height, camera, shadows: the view (``render.Renderer``'s).
        label, speed, keep_at: as ``FrameRecorder``'s.
        queue: frames that may wait for the renderer.
    """

    def __init__(self, writer, plant, *, width: int, height: int, camera: str, shadows: bool, label: str, speed: float,
                 keep_at: float | None = None, queue: int = 8):
        import queue as queue_
        import threading

        self._q: queue_.Queue = queue_.Queue(maxsize=queue)
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._plant, self._view = plant, dict(width=width, height=height, camera=camera, shadows=shadows)
        self._writer, self._args = writer, dict(label=label, speed=speed, keep_at=keep_at)
        self.still: np.ndarray | None = None
        self._thread = threading.Thread(target=self._work, name="render-frames", daemon=True)

    def __enter__(self) -> "BackgroundFrames":
        self._thread.start()
        self._ready.wait()
        self._raise()
        return self

    def __call__(self, plant, info: dict) -> None:
        """Hand one frame to the renderer (see ``simulate``'s on_frame)."""
        self._raise()
        self._q.put((plant.data.qpos.copy(), dict(info)))

    def __exit__(self, exc_type, exc, tb) -> None:
        self._q.put(None)
        self._thread.join()
        if exc_type is None:
            self._raise()

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def _work(self) -> None:
        from mjdetumble.sim.render import PoseRenderer

        renderer = None
        try:
            renderer = PoseRenderer(self._plant, width=self._view["width"], height=self._view["height"],
                                    camera=self._view["camera"])
            renderer.set_shadows(self._view["shadows"])
            rec = FrameRecorder(self._writer, renderer, **self._args)
        except BaseException as exc:  # noqa: BLE001 (handed to the simulation's thread)
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        try:
            while (item := self._q.get()) is not None:
                if self._error is not None:
                    continue  # drain: the simulation raises at its next frame
                qpos, info = item
                try:
                    renderer.pose(qpos)
                    rec(None, info)
                except BaseException as exc:  # noqa: BLE001
                    self._error = exc
            self.still = rec.still
        finally:
            renderer.close()


def video_timing(total: float, *, timestep: float, fps: float, clip_seconds: float) -> tuple[float, int, float]:
    """Frame interval of a time-lapse that shows ``total`` simulated seconds in about ``clip_seconds``.

    Args:
        total: simulated time, s (a whole number of plant timesteps).
        timestep: plant timestep, s (the interval is a multiple of it).
        fps: clip frames per second.
        clip_seconds: wanted clip length, s.

    Returns:
        (frame interval in simulated s, number of frames (from t = 0 to the end inclusive),
        speed-up factor).

    Raises:
        TrackingError: a non-positive argument, or ``total`` not a whole number of timesteps.
    """
    if not (fps > 0 and clip_seconds > 0 and total > 0):
        raise TrackingError(f"fps, clip length and simulated time must be positive, got {fps}, {clip_seconds}, {total}")
    k = max(1, int(round(total / (fps * clip_seconds) / timestep)))  # "about clip_seconds": the nearest whole interval
    n_end = whole_steps(total, timestep, "simulated time", error=TrackingError)
    return k * timestep, n_end // k + 1, k * timestep * fps


def save_figures(run: CaseRun, folder: Path, *, title: str | None = None) -> list[Path]:
    """Write the paper-like figures of a run into ``folder``.

    Files: fig5_omega_s.png (base rate in the plan's final principal axes, planned vs tracked),
    fig6_torques.png (controlled joints' torques), fig7_omega_error.png (tracked - planned base rate),
    joint_error.png (theta_d - theta of the controlled joints).

    Returns:
        The written paths.
    """
    from mjdetumble.model.params import JOINT_NAMES
    from mjdetumble.studies import figures

    res, ref = run.result, run.reference
    sel = ref.selected
    names = [JOINT_NAMES[j] for j in sel]
    head = title or f"{run.case.name} ({run.metrics['mode']})"
    folder = Path(folder)
    out = [
        figures.tracked_rates(
            ref.t, ref.omega_s, res.t, res.omega_world @ ref.axes, folder / "fig5_omega_s.png", tf=res.tf,
            title=f"{head}: base angular velocity, final principal axes",
        ),
        figures.time_series(
            res.t, res.torque[:, sel], names, folder / "fig6_torques.png", ylabel="joint torque (N m)", tf=res.tf,
            title=f"{head}: torques of the controlled joints",
        ),
    ]
    tg, err = omega_error(res, ref)
    out.append(
        figures.time_series(
            tg, np.degrees(err), ["Δω_s1", "Δω_s2", "Δω_s3"], folder / "fig7_omega_error.png",
            ylabel="tracked − planned (deg/s)", title=f"{head}: base angular velocity error (paper: < 5e-6 deg/s)",
        )
    )
    man = res.t <= res.tf + 1e-12
    out.append(
        figures.time_series(
            res.t[man], (res.theta_ref - res.theta[:, sel])[man], names, folder / "joint_error.png",
            ylabel="θd − θ (rad)", title=f"{head}: joint tracking error",
        )
    )
    return out
