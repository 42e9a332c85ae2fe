"""Stabilization settings: the stop rule, ``FuelConfig``, and loading data/thrusters.toml and a case's [thrusters] table."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from mjdetumble.model.cases import Case
from mjdetumble.model.schema import SchemaError
from mjdetumble.studies.fuel.schema import check_layer, check_merged
from mjdetumble.studies.fuel.thrusters import G0, FuelConfigError, ThrusterPair, ThrusterSet, make_pair
from mjdetumble.util.flags import UnreadableFile, read_text


@dataclasses.dataclass(frozen=True)
class StopRule:
    """When a stabilization run ends.

    Attributes:
        rate_threshold: stop when |w| of the base falls below this, rad/s.
        max_time: give up after this much firing, s (the route is then reported as not stopped).
        settle: s between locking the joints and the first thruster command.
        verify: s coasted after the stop to check the rate stays below the threshold.
    """

    rate_threshold: float
    max_time: float
    settle: float
    verify: float


@dataclasses.dataclass(frozen=True)
class FuelConfig:
    """The thruster hardware and the stabilization settings (``load_config``).

    Attributes:
        three_axis: the conventional set of pairs about the base body axes.
        aligned_template: hardware of route B's pair (its axis is set by ``aligned``).
        time_constant: linear regime of the laws, s.
        control_dt: thruster command period, s.
        stop: the stop rule.
        lock_solref: MuJoCo solref (time constant s, damping ratio) of the joint locks.
        source: where the settings came from.
    """

    three_axis: ThrusterSet
    aligned_template: ThrusterPair
    time_constant: float
    control_dt: float
    stop: StopRule
    lock_solref: tuple[float, float]
    source: str

    def aligned(self, axis: np.ndarray) -> ThrusterSet:
        """Route B's dedicated pair along ``axis`` (base frame) as a one-pair set."""
        t = self.aligned_template
        return ThrusterSet("aligned", (make_pair(t.name, axis, max_torque=t.max_torque, lever_arm=t.lever_arm, isp=t.isp),))

    def with_max_torque(self, max_torque: float) -> "FuelConfig":
        """The same settings with every pair's max_torque replaced (N m)."""
        pairs = tuple(make_pair(p.name, p.axis, max_torque=max_torque, lever_arm=p.lever_arm, isp=p.isp)
                      for p in self.three_axis.pairs)
        t = self.aligned_template
        return dataclasses.replace(
            self, three_axis=ThrusterSet(self.three_axis.name, pairs),
            aligned_template=make_pair(t.name, t.axis, max_torque=max_torque, lever_arm=t.lever_arm, isp=t.isp),
        )

    def with_stop(self, **changes) -> "FuelConfig":
        """The same settings with some ``StopRule`` fields replaced."""
        return dataclasses.replace(self, stop=dataclasses.replace(self.stop, **changes))

    def to_json(self) -> dict:
        """The settings as plain numbers."""
        return {
            "three_axis": self.three_axis.to_json(), "aligned": self.aligned_template.to_json() | {"axis": "p1 of the plan"},
            "time_constant_s": self.time_constant, "control_dt_s": self.control_dt,
            "stop": {"rate_threshold_deg_s": math.degrees(self.stop.rate_threshold), "max_time_s": self.stop.max_time,
                     "settle_s": self.stop.settle, "verify_s": self.stop.verify},
            "lock_solref": list(self.lock_solref), "g0": G0, "source": self.source,
        }


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _pair(entry: dict, hardware: dict, axis) -> ThrusterPair:
    """A pair of a checked entry: its own hardware keys, else [pair]'s."""
    vals = {k: (entry[k] if entry.get(k) is not None else hardware[k]) for k in ("max_torque", "lever_arm", "isp")}
    return make_pair(entry["name"], axis, **vals)


def config_from_dict(data: dict, *, source: str = "<dict>") -> FuelConfig:
    """Build a ``FuelConfig`` from complete thruster settings, checked by ``schema.THRUSTER_SCHEMA``.

    Args:
        data: the parsed settings (see data/thrusters.toml): every required key of the schema.
        source: where they came from (for messages and ``FuelConfig.source``).

    Raises:
        FuelConfigError: an unknown key, a wrong type, a non-finite or out-of-range number, a
            missing key, or a broken cross-field rule (names, axes, whole steps); the message names
            the source, the key path and the rule.
    """
    try:
        d = check_merged(data, where=source)
    except SchemaError as exc:
        raise FuelConfigError(str(exc)) from None
    hw = d["pair"]
    three = ThrusterSet("three_axis", tuple(_pair(e, hw, e["axis"]) for e in d["three_axis"]))
    aligned = _pair(d["aligned"], hw, [1.0, 0.0, 0.0])  # its axis is set by FuelConfig.aligned
    ctrl, stop, solref = d["control"], d["stop"], d["lock"]["solref"]
    return FuelConfig(
        three_axis=three,
        aligned_template=aligned,
        time_constant=ctrl["time_constant"],
        control_dt=ctrl["control_dt"],
        stop=StopRule(rate_threshold=math.radians(stop["rate_threshold_deg_s"]), max_time=stop["max_time"],
                      settle=stop["settle"], verify=stop["verify"]),
        lock_solref=(float(solref[0]), float(solref[1])),
        source=source,
    )


def _layer(data, *, where: str, path: str = "") -> dict:
    """One checked layer of overrides (``schema.check_layer``), as a FuelConfigError on a broken rule."""
    try:
        return check_layer(data, where=where, path=path)
    except SchemaError as exc:
        raise FuelConfigError(str(exc)) from None


def _read_toml(path: Path) -> dict:
    try:
        return tomllib.loads(read_text(path, "thruster file"))
    except UnreadableFile as exc:
        raise FuelConfigError(str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise FuelConfigError(f"thruster file {path}: not valid TOML: {exc}") from None


def _case_table(case: Case) -> dict:
    """The [thrusters] table of a case's file, if any (checked as one layer of overrides)."""
    src = case.source
    if src.startswith("mjdetumble/model/data/cases/"):
        text = resources.files("mjdetumble").joinpath(src.removeprefix("mjdetumble/")).read_text()
        data = tomllib.loads(text)
    elif Path(src).is_file():
        data = _read_toml(Path(src))
    else:
        return {}
    if not data.get("thrusters"):
        return {}
    return _layer(data["thrusters"], where=f"case {case.name!r} ({src})", path="thrusters")


def load_config(path: str | Path | None = None, *, case: Case | None = None) -> FuelConfig:
    """The thruster settings: packaged defaults, then the case file's [thrusters] table, then ``path``.

    Args:
        path: a thruster TOML file (same schema as data/thrusters.toml; may give only some keys;
            a ``[[three_axis]]`` replaces the whole set).
        case: a case whose file may hold a [thrusters] table (same keys).

    Returns:
        FuelConfig.

    Raises:
        FuelConfigError: an unreadable file, or a key that breaks the schema (``schema.THRUSTER_SCHEMA``:
            the message names the file it is in), or merged settings that break a cross-field rule.
    """
    packaged = "mjdetumble/model/data/thrusters.toml"
    text = resources.files("mjdetumble").joinpath("model/data/thrusters.toml").read_text()
    data = _layer(tomllib.loads(text), where=f"thruster file {packaged}")
    sources = [packaged]
    if case is not None:
        table = _case_table(case)
        if table:
            data = _merge(data, table)
            sources.append(f"{case.source} [thrusters]")
    if path is not None:
        data = _merge(data, _layer(_read_toml(Path(path)), where=f"thruster file {path}"))
        sources.append(str(path))
    return config_from_dict(data, source=" + ".join(sources))
