"""How a closed-loop run identifies and re-plans: the re-plan times, the identification window, the sensors."""

from __future__ import annotations

import dataclasses
import math

from mjdetumble.analytic.identification import RIDGE
from mjdetumble.control.sensors import NOISE_FREE, SensorNoise
from mjdetumble.planning.continuation import REPLAN_GOAL
from mjdetumble.planning.problem import ROLLOUT_DT
from mjdetumble.studies.replan.flags import REPLAN_AT

_ID_SAMPLE_DT = 0.5  # (Seconds) identification samples: 2 Hz serve as well as 10 Hz (feasibility notes)
_NOISY_AVERAGE = _ID_SAMPLE_DT  # (Seconds) with noisy sensors every reading is used: each sample averages its interval
# (Seconds) the continuation's blend: the measured-minus-planned phase at a switch fades out over this long
# (planning.continuation; docs/replanning.md, "The continuation's blend", measured)
_BLEND = 2.0


class ReplanError(ValueError):
    """Re-plan options that cannot run (a re-plan time outside the maneuver, a bad window, ...)."""


@dataclasses.dataclass(frozen=True)
class ReplanOptions:
    """Identification and re-planning of a closed-loop run.

    Attributes:
        replan_at: re-plan times, s, increasing, inside the maneuver (multiples of the control period).
        id_window: seconds of samples before each re-plan that the identification fits (None: all
            since capture).
        id_sample_dt: interval of the identification samples, s.
        id_average: each identification sample averages the regressor rows of the readings over this
            many seconds before it (None: 0 noise-free, the whole sample interval with noisy sensors; 0:
            one reading).
        ridge: the identification's ridge toward the nominal model (None: ``RIDGE`` noise-free, else
            the squared relative noise of the momentum, ``ridge_for``).
        goal: J each re-plan aims at.
        rollout_dt: the re-plan's rollout step, s.
        planner_seed: the re-plans' seed.
        sensor_noise: what the controller measures (default exact).
        noise_seed: seed of the sensor noise.
        switch_model: after a re-plan the tracker uses the identified model (False: keeps the nominal one).
        blend: seconds over which the continuation fades the measured-minus-planned phase out
            (``planning.continuation.continuation``; 0: the measured start sets the polynomial itself).
    """

    replan_at: tuple[float, ...] = REPLAN_AT
    id_window: float | None = None
    id_sample_dt: float = _ID_SAMPLE_DT
    id_average: float | None = None
    ridge: float | None = None
    goal: float = REPLAN_GOAL
    rollout_dt: float = ROLLOUT_DT
    planner_seed: int = 0
    sensor_noise: SensorNoise = NOISE_FREE
    noise_seed: int = 0
    switch_model: bool = True
    blend: float = _BLEND

    def check(self, *, duration: float) -> None:
        """Raises ReplanError on options that cannot run on a maneuver of ``duration`` s."""
        times = tuple(float(t) for t in self.replan_at)
        if any(not (0 < t < duration) for t in times) or list(times) != sorted(set(times)):
            raise ReplanError(f"re-plan times must increase strictly inside (0, {duration:g}) s, got {list(times)}")
        if self.id_window is not None and not (math.isfinite(self.id_window) and self.id_window > 0):
            raise ReplanError(f"id_window must be a positive number of seconds, got {self.id_window}")
        if not (math.isfinite(self.id_sample_dt) and self.id_sample_dt > 0):
            raise ReplanError(f"id_sample_dt must be positive, got {self.id_sample_dt}")
        if self.id_average is not None and not (0 <= self.id_average <= self.id_sample_dt):
            raise ReplanError(f"id_average must lie in [0, id_sample_dt = {self.id_sample_dt}] s, got {self.id_average}")
        if self.ridge is not None and not (math.isfinite(self.ridge) and self.ridge > 0):
            raise ReplanError(f"ridge must be positive, got {self.ridge}")
        left = duration - (times[-1] if times else 0.0)
        if not (math.isfinite(self.blend) and 0 <= self.blend < left):
            raise ReplanError(f"blend must lie in [0, {left:g}) s (the time left after the last re-plan), "
                              f"got {self.blend}")
        if not (self.goal > 0 and self.rollout_dt > 0):
            raise ReplanError("goal and rollout_dt must be positive")

    @property
    def average(self) -> float:
        """The identification samples' averaging window, s."""
        if self.id_average is not None:
            return float(self.id_average)
        return 0.0 if self.sensor_noise.is_zero else min(_NOISY_AVERAGE, self.id_sample_dt)

    def to_json(self) -> dict:
        """The options, for result files."""
        d = dataclasses.asdict(self)
        d["replan_at"] = list(self.replan_at)
        d["sensor_noise"] = self.sensor_noise.to_json()
        d["id_average_used_s"] = self.average
        return d


_NOISY_RIDGE = 3e-6  # the ridge at the TYPICAL noise level (docs/replanning.md, "Sensor noise": Case 1, 3 %, one plant)


def ridge_for(noise: SensorNoise) -> float:
    """The identification ridge for a noise model: ``RIDGE`` noise-free, else 3e-6 times the squared noise level.

    The level is the largest ratio of a channel's standard deviation to ``control.sensors.TYPICAL``'s.
    Measured on Case 1, one 3 % plant, all readings of a 20 s window in 0.5 s groups, TYPICAL noise:
    locked-inertia error at tf 1.5e-3 (ridge 1e-8), 1.0e-3 (1e-7), 6.3e-4 (1e-6), 4.5e-4 (1e-5); over
    40 s: 3.1e-4, 2.6e-4, 2.6e-4, 4.0e-4 (nominal model: 3.6e-3). The ridge of a noisy fit scales with
    the squared noise (the noise's share of the regressor's spectrum).
    """
    if noise.is_zero:
        return RIDGE
    from mjdetumble.control.sensors import TYPICAL

    keys = ("joint_angle", "joint_rate", "gyro_rate", "gyro_bias", "attitude")
    level = max(getattr(noise, k) / getattr(TYPICAL, k) for k in keys)
    return max(RIDGE, _NOISY_RIDGE * level**2)
