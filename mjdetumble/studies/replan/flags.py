"""The closed loop's command-line options (``track.py --replan``, ``robustness.py --replan``), declared once.

Kept apart from ``replan.options`` (which loads the identification, the sensors and the continuation) so that a
script loads only the flags until a closed loop runs.
"""

from __future__ import annotations

import dataclasses

from mjdetumble.model.cases import CASE_SCHEMA
from mjdetumble.util import options as opt

REPLAN_AT = (20.0,)  # (Seconds) docs/replanning.md, "Choosing the window": 10 s leaves 1e-4 on some 3 % plants, 20 s 1e-5

_DURATION_MAX = CASE_SCHEMA.field("duration").high  # s, the case schema's longest maneuver
_LOOP = "closed loop (issue 19, docs/replanning.md)"


@dataclasses.dataclass(frozen=True)
class ClosedLoopFlags:
    """The closed loop: identification and re-plans (``replan.ReplanOptions``)."""

    replan: bool = opt.option(False, "identify the plant's inertia (in a sweep: every plant's) from the motion and "
                              "re-plan the rest of the maneuver on it",
                          kind="bool", group=_LOOP)
    replan_at: tuple = opt.option(REPLAN_AT, "re-plan times", unit="s", low=0, low_open=True,
                                  high=_DURATION_MAX,
                              why="inside the maneuver", nargs="+", metavar="T", group=_LOOP, distinct=True)
    id_window: float | None = opt.option(None, "seconds of samples each identification fits (default: all since capture)",
                                     unit="s", low=0, low_open=True, high=_DURATION_MAX, why="inside the maneuver",
                                     metavar="S", group=_LOOP)
    sensor_noise: str | None = opt.option(None, "sensor noise: none (default), typical (control.sensors.TYPICAL) or a factor "
                                      "on typical", kind="text", metavar="LEVEL", group=_LOOP)
