"""How a tracking run is set up: its options, their defaults and their checks against the plant's timestep."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjdetumble.control.computed_torque import HOLD_MODES
from mjdetumble.util.timing import whole_steps

MODES = ("computed_torque", "pd")
_CONTROL_DT = 0.01  # (Seconds) default control period: 100 Hz (docs/tracking.md, "control rate")
# (Seconds) the start phase's control period and length: the capture's torque transient (Case 2: 0 -> 245 N m within
# 0.3 s) is tracked at 500 Hz, the rest at 100 Hz. Case 2, first 3 s: base-rate error 2.0e-3 deg/s at 10 ms,
# 1.5e-4 at 2 ms; from 2 s on 2.1e-4 at 10 ms (docs/planning.md, "Tracking in MuJoCo")
_START_CONTROL_DT = 0.002
_START_CONTROL_S = 2.0
_LOCK_CONTROL_DT = 0.05  # (Seconds) control period of the lock (coast)
_SAMPLE_DT = 0.1  # (Seconds) recorded histories
_COAST = 60.0  # (Seconds) default coast after tf
# (Seconds) plant timestep of the locked coast (RK4 as in the maneuver). Case 1, 60 s coast, against the plant's own
# 0.5 ms: final transverse fraction 2.01e-6 vs 2.10e-6, weld residual 5.9e-10 vs 9.6e-11 m, momentum drift 3.9e-11 vs
# 2.1e-11; at 5 ms the welds soften (MuJoCo keeps the weld time constant >= 2 timesteps): 3.7e-9 m, 2.2e-10
# (docs/tracking.md, "The coast step"). PAPER_COAST_DT keeps the plant of the paper's numbers.
_COAST_DT = 0.002
PAPER_COAST_DT = 0.0005  # (Seconds) the plant's own timestep (assets/scene.xml): today's coast, one flag away
_REFERENCE_DT = 0.25  # (Seconds) grid of the planned rollout (error vs 0.025 s: case1 4e-8; vs 0.01 s: case2_20s 8e-6 deg/s)

START_MARGIN_S = 0.5  # (Seconds) the fast start phase runs this long past the plan's last torque transient

class TrackingError(ValueError):
    """Options that cannot run (period not a multiple of the timestep, negative coast, ...)."""


@dataclasses.dataclass(frozen=True)
class TrackOptions:
    """How to run a tracking simulation.

    Attributes:
        control_dt: control period during the maneuver, s (a multiple of the plant timestep).
        start_control_dt: control period of the maneuver's first ``start_control_s`` seconds, s (a
            multiple of the plant timestep).
        start_control_s: length of that start phase, s (0: none; rounded up to a whole number of both
            periods; the start period is at most ``control_dt``); with ``start_follows_plan`` its minimum.
        start_follows_plan: lengthen the start phase to cover the plan's torque transients
            (the plan file's ``torque_transient_s``: ``planning.torque.transient_end``, plus ``START_MARGIN_S``),
            wherever they end; plans without that field keep ``start_control_s``.
        lock_control_dt: control period of the lock after tf, s (holding a steady spin needs no more).
        sample_dt: interval of the recorded histories and diagnostics, s.
        coast: time simulated after tf with the joints locked, s (0 or a multiple of the plant timestep).
        coast_dt: the longest plant timestep of the coast, s (None, or ``PAPER_COAST_DT`` = 0.5 ms: the plant's
            own, as in the maneuver, what the reproduction runs). The coast runs at the longest whole multiple
            of the plant timestep up to it that divides every coast event (lock period, samples, frames, the
            end; ``coast_steps``), and at the plant's own in ``"pd"`` mode (the servos' damping is integrated
            inside each step: unstable at 2 ms). With the joints locked the system turns as one rigid body
            (docs/tracking.md, "The coast step"); metrics record the step that ran.
        mode: ``"computed_torque"`` (the paper's law) or ``"pd"`` (servo baseline).
        hold: ``"predictive"`` or ``"zoh"`` (see ``control.SampledHold``; computed torque only).
        reference_dt: grid step of the planned rollout the base rate is compared with, s.
        stop_time: end the run here instead of at tf + coast, s (previews and tests; a multiple of
            the plant timestep).
    """

    control_dt: float = _CONTROL_DT
    start_control_dt: float = _START_CONTROL_DT
    start_control_s: float = _START_CONTROL_S
    start_follows_plan: bool = True
    lock_control_dt: float = _LOCK_CONTROL_DT
    sample_dt: float = _SAMPLE_DT
    coast: float = _COAST
    coast_dt: float | None = _COAST_DT
    mode: str = "computed_torque"
    hold: str = "predictive"
    reference_dt: float = _REFERENCE_DT
    stop_time: float | None = None

    def validate(self) -> None:
        """Raises TrackingError on an option that cannot run."""
        if self.mode not in MODES:
            raise TrackingError(f"unknown tracking mode {self.mode!r}; choose from {list(MODES)}")
        if self.hold not in HOLD_MODES:
            raise TrackingError(f"unknown hold {self.hold!r}; choose from {list(HOLD_MODES)}")
        if not (math.isfinite(self.start_control_s) and self.start_control_s >= 0):
            raise TrackingError(f"start_control_s must be >= 0 s, got {self.start_control_s}")
        for name in ("control_dt", "start_control_dt", "lock_control_dt", "sample_dt", "reference_dt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise TrackingError(f"{name} must be a positive number of seconds, got {v}")
        if not (math.isfinite(self.coast) and self.coast >= 0):
            raise TrackingError(f"coast must be >= 0 s, got {self.coast}")
        if self.coast_dt is not None and not (math.isfinite(self.coast_dt) and self.coast_dt > 0):
            raise TrackingError(f"coast_dt must be a positive number of seconds, got {self.coast_dt}")
        if self.stop_time is not None and not (math.isfinite(self.stop_time) and self.stop_time > 0):
            raise TrackingError(f"stop_time must be positive, got {self.stop_time}")

    def check(self, *, timestep: float, duration: float) -> None:
        """``validate`` plus: every period a whole number of plant timesteps, for a maneuver of ``duration`` s.

        Raises:
            TrackingError: naming the offending option.
        """
        self.validate()
        whole_steps(duration, timestep, "maneuver duration", error=TrackingError)
        whole_steps(self.control_dt, timestep, "control period", error=TrackingError)
        start_steps(self, timestep=timestep)
        whole_steps(self.lock_control_dt, timestep, "lock control period", error=TrackingError)
        whole_steps(self.sample_dt, timestep, "sample interval", error=TrackingError)
        end_steps(self, timestep=timestep, duration=duration)

    def end_time(self, duration: float) -> float:
        """Where a run of a ``duration`` s maneuver ends: tf + coast, or ``stop_time`` if earlier, s."""
        t_end = duration + self.coast
        if self.stop_time is not None:
            t_end = min(t_end, self.stop_time)
        return t_end

    def grid_dt(self, *, timestep: float, duration: float) -> float:
        """The reference grid step actually used, s.

        About ``reference_dt``, and dividing the maneuver into whole numbers of plant timesteps (so
        the grid times are exact simulation times).
        """
        total = whole_steps(duration, timestep, "maneuver duration", error=TrackingError)
        n = max(1, int(round(duration / self.reference_dt)))  # "about reference_dt": a count of grid intervals, rounded
        while total % n:
            n += 1
        return duration / n


def start_steps(options: TrackOptions, *, timestep: float) -> tuple[int, int]:
    """(plant steps of the start phase, plant steps of its control period).

    The start phase's period is never longer than ``control_dt``, and the phase is rounded up to a
    whole number of both periods (the later updates keep the ``control_dt`` grid).

    Raises:
        TrackingError: a period that is not a whole number of timesteps.
    """
    k_ctrl = whole_steps(options.control_dt, timestep, "control period", error=TrackingError)
    k_start = min(k_ctrl, whole_steps(options.start_control_dt, timestep, "start control period", error=TrackingError))
    if not options.start_control_s:
        return 0, k_start
    unit = math.lcm(k_ctrl, k_start)
    return unit * math.ceil(options.start_control_s / timestep / unit - 1e-9), k_start


def start_phase(options: TrackOptions, *, timestep: float) -> dict:
    """The start phase as scheduled (``start_steps``): start_control_dt_s and start_control_s.

    What a run announces; its metrics record ``phases_run``: what ran, cut at tf and at the run's end.
    """
    n_start, k_start = start_steps(options, timestep=timestep)
    return {"start_control_dt_s": k_start * timestep, "start_control_s": n_start * timestep}


def phases_run(options: TrackOptions, *, timestep: float, n_maneuver: int, n_end: int) -> dict:
    """The control phases a run of ``n_maneuver`` maneuver steps ending at plant step ``n_end`` ran, for its metrics.

    Keys (s; None where that phase did not run): ``start_control_dt_s`` and ``start_control_s`` (the fast start
    phase's period and the window it covered, [0, start_control_s]: rounded up to whole periods, at most
    ``control_dt``'s period, cut at tf and at the run's end), ``control_dt_s`` (the maneuver's period after it),
    ``lock_control_dt_s`` (the lock's, after tf) and ``coast_s`` (the time simulated after tf: 0 if none).
    These are the periods of the schedule (``maneuver_control_steps``), not the options as given.
    """
    ts = timestep
    k_ctrl = whole_steps(options.control_dt, ts, "control period", error=TrackingError)
    k_lock = whole_steps(options.lock_control_dt, ts, "lock control period", error=TrackingError)
    n_start, k_start = start_steps(options, timestep=ts)
    n_man = min(n_maneuver, n_end)
    n_start = min(n_start, n_man)
    return {
        "start_control_dt_s": k_start * ts if n_start > 0 else None,
        "start_control_s": n_start * ts,
        "control_dt_s": k_ctrl * ts if n_man > n_start else None,
        "lock_control_dt_s": k_lock * ts if n_end > n_maneuver else None,
        "coast_s": max(0, n_end - n_maneuver) * ts,
    }


def maneuver_control_steps(options: TrackOptions, *, timestep: float, n_maneuver: int) -> np.ndarray:
    """The plant steps of the control updates in [0, n_maneuver): the start phase's, then every ``control_dt``."""
    k_ctrl = whole_steps(options.control_dt, timestep, "control period", error=TrackingError)
    n_start, k_start = start_steps(options, timestep=timestep)
    n_start = min(n_start, n_maneuver)
    return np.concatenate([np.arange(0, n_start, k_start), np.arange(n_start, n_maneuver, k_ctrl)]).astype(int)


def coast_steps(options: TrackOptions, *, timestep: float, offsets) -> int:
    """Plant timesteps per physics step of the coast: the longest k <= coast_dt / timestep dividing every offset.

    Args:
        options: the run's options (``coast_dt``, ``mode``).
        timestep: the plant timestep, s.
        offsets: the coast's events as plant steps after tf (empty: no coast runs, 1).

    Returns:
        k >= 1 (1: the plant's own timestep; always 1 in ``"pd"`` mode).
    """
    offsets = [int(n) for n in offsets if int(n) > 0]
    if not options.coast_dt or options.mode == "pd" or not offsets:
        return 1
    g = math.gcd(*offsets)
    k = max(1, int(math.floor(options.coast_dt / timestep + 1e-9)))
    while g % k:
        k -= 1
    return k


def end_steps(options: TrackOptions, *, timestep: float, duration: float) -> int:
    """The plant step at which a run ends (``TrackOptions.end_time`` in whole plant timesteps).

    Raises:
        TrackingError: the end time (tf + coast, or the stop time) is not a whole number of timesteps.
    """
    return whole_steps(options.end_time(duration), timestep, "end time tf + coast or stop_time", error=TrackingError)


DEFAULT_OPTIONS = TrackOptions()  # the defaults (frozen, so safe as a default argument)
