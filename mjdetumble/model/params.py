"""Physical parameters of the combined system (Table 1 + documented choices), read from data/model.toml."""

from __future__ import annotations

import dataclasses
import hashlib
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from mjdetumble.model.schema import Field, SchemaError, Table
from mjdetumble.util.flags import UnreadableFile, read_text

BODY_NAMES: tuple[str, ...] = tuple(f"B{i}" for i in range(1, 17))
JOINT_NAMES: tuple[str, ...] = tuple(f"H{i}" for i in range(2, 16))
N_BODIES = 16
N_JOINTS = 14
BASE = 0  # index of B1
TARGET = 15  # index of B16
ALPHA_END = 7  # index of B8 (Arm-alpha end link)
BETA_END = 14  # index of B15 (Arm-beta end link)
ALPHA_JOINTS = tuple(range(0, 7))  # H2..H8
BETA_JOINTS = tuple(range(7, 14))  # H9..H15


def _frozen(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True)
class Model:
    """Constant model data of the 16-body system (never mutated; see ``replace``).

    Index conventions: body i is ``BODY_NAMES[i]`` (B1 = 0 ... B16 = 15); joint j is
    ``JOINT_NAMES[j]`` (H2 = 0 ... H15 = 13) and moves body j + 1. Vectors are in the owning
    body's frame, SI units.

    Attributes:
        mass: (16,) kg.
        inertia: (16, 3) principal moments about the CM along the body axes, kg m^2.
        a: (16, 3) inner joint -> CM (zero for B1 and B16), m.
        b: (16, 3) CM -> outer joint (zero for B1 and B16), m.
        axes: (14, 3) unit joint axes in the child body's frame.
        mount_alpha, mount_beta: (3,) base CM -> H2 / H9 in the base frame, m.
        grasp_alpha, grasp_beta: (3,) target CM -> grasp point of B8 / B15, target frame, m.
        grasp_alpha_quat, grasp_beta_quat: (4,) orientation of B8 / B15 in the target frame.
        visual: dict of visual sizes (m), used only for rendering.
    """

    mass: np.ndarray
    inertia: np.ndarray
    a: np.ndarray
    b: np.ndarray
    axes: np.ndarray
    mount_alpha: np.ndarray
    mount_beta: np.ndarray
    grasp_alpha: np.ndarray
    grasp_beta: np.ndarray
    grasp_alpha_quat: np.ndarray
    grasp_beta_quat: np.ndarray
    visual: dict = dataclasses.field(default_factory=dict, compare=False, hash=False)

    @property
    def total_mass(self) -> float:
        """Total mass of the 16 bodies, kg."""
        return float(self.mass.sum())

    def replace(self, **changes) -> "Model":
        """Return a copy with some fields replaced (arrays are copied and frozen)."""
        fixed = {k: (v if k == "visual" else _frozen(v)) for k, v in changes.items()}
        return dataclasses.replace(self, **fixed)

    def digest(self) -> str:
        """Short hash of every physical number, to tie plans and results to a model."""
        h = hashlib.sha256()
        for f in dataclasses.fields(self):
            if f.name == "visual":
                continue
            h.update(f.name.encode())
            h.update(np.ascontiguousarray(getattr(self, f.name), dtype=np.float64).tobytes())
        return h.hexdigest()[:16]


class ModelFileError(SchemaError):
    """A model file is malformed; the message names the file, the key path and the rule."""


_LENGTH = 20.0  # (m) |component| bound of a link vector: the arms span about 4 m, so more is a unit typo
_ZEROS = [0.0, 0.0, 0.0]
BODY_SCHEMA = Table("body", (
    Field("mass", "number", "kg", "body mass (over 1e5 kg is no spacecraft part: a typo)", low=0, high=1e5, low_open=True),
    Field("J", "numbers", "kg m^2", "principal moments about the CM along the body axes (triangle inequality)",
          length=3, low=0, high=1e6, low_open=True),
    Field("a", "numbers", "m", "inner joint -> CM, body frame (zero for B1 and B16)", _ZEROS, length=3,
          low=-_LENGTH, high=_LENGTH),
    Field("b", "numbers", "m", "CM -> outer joint, body frame (zero for B1 and B16)", _ZEROS, length=3,
          low=-_LENGTH, high=_LENGTH),
), doc="One body `B1`..`B16` of `[bodies]`.")
_VEC = dict(length=3, low=-_LENGTH, high=_LENGTH)
MODEL_SCHEMA = Table("model file", (
    Field("bodies", "table", doc="the 16 bodies", table=Table("bodies", tuple(
        Field(n, "table", doc=f"body {n}", table=BODY_SCHEMA) for n in BODY_NAMES))),
    Field("mounts", "table", doc="base CM -> first joint of each arm, base frame", table=Table("mounts", (
        Field("alpha", "numbers", "m", "base CM -> H2", **_VEC),
        Field("beta", "numbers", "m", "base CM -> H9", **_VEC),
    ))),
    Field("grasp", "table", doc="grasp points and end-link orientations, target frame", table=Table("grasp", (
        Field("alpha", "numbers", "m", "target CM -> B8's grasp point", **_VEC),
        Field("beta", "numbers", "m", "target CM -> B15's grasp point", **_VEC),
        Field("alpha_quat", "numbers", "", "B8's orientation in the target frame, unit quaternion (w, x, y, z)",
              length=4, low=-1, high=1),
        Field("beta_quat", "numbers", "", "B15's orientation in the target frame, unit quaternion (w, x, y, z)",
              length=4, low=-1, high=1),
    ))),
    Field("axes", "table", doc="joint axes in the child body's frame", table=Table("axes", tuple(
        Field(n, "numbers", "", f"axis of {n} (normalized on load; not zero)", length=3, low=-1e3, high=1e3)
        for n in JOINT_NAMES))),
    Field("visual", "table", default={}, table=Table("visual", (
        Field("base_half_size", "number", "m", "B1's box half-size (rendering only)", 0.85, low=0, high=10, low_open=True),
        Field("target_half_size", "number", "m", "B16's box half-size (rendering only)", 0.79, low=0, high=10,
              low_open=True),
        Field("link_radius", "number", "m", "capsule radius of the links (rendering only)", 0.06, low=0, high=1,
              low_open=True),
    ))),
), doc="The physical model (`mjdetumble/model/data/model.toml`): Table 1 plus every geometric choice.")
_UNIT_TOL = 1e-6  # |(|q| - 1)| allowed of a quaternion before it is normalized


def model_from_dict(data: dict, *, where: str = "model file") -> Model:
    """Build a Model from the parsed model TOML (see data/model.toml for the format).

    Args:
        data: the parsed TOML.
        where: the file, for messages.

    Raises:
        ModelFileError: on anything ``MODEL_SCHEMA`` refuses (unknown or missing keys, wrong types,
            lengths, non-finite or out-of-range numbers), principal moments that break the triangle
            inequality, a zero axis or a non-unit grasp quaternion.
    """
    try:
        data = MODEL_SCHEMA.check(data, where=where)
    except SchemaError as exc:
        raise ModelFileError(str(exc)) from None
    bodies = data["bodies"]
    inertia = np.array([bodies[n]["J"] for n in BODY_NAMES])
    for n, J in zip(BODY_NAMES, inertia, strict=True):
        if np.any(J > J.sum() - J + 1e-12 * J.sum()):
            raise ModelFileError(f"{where}: [bodies.{n}].J = {J.tolist()} breaks the triangle inequality "
                                 "(each principal moment at most the sum of the other two)")
    axes = []
    for n in JOINT_NAMES:
        v = np.array(data["axes"][n])
        if np.linalg.norm(v) < 1e-9:
            raise ModelFileError(f"{where}: [axes].{n} is zero")
        axes.append(v / np.linalg.norm(v))
    g = data["grasp"]
    quats = {}
    for k in ("alpha_quat", "beta_quat"):
        q = np.array(g[k])
        if abs(np.linalg.norm(q) - 1.0) > _UNIT_TOL:
            raise ModelFileError(f"{where}: [grasp].{k} must be a unit quaternion, |q| = {np.linalg.norm(q)!r}")
        quats[k] = q / np.linalg.norm(q)
    return Model(
        mass=_frozen([bodies[n]["mass"] for n in BODY_NAMES]),
        inertia=_frozen(inertia),
        a=_frozen([bodies[n]["a"] for n in BODY_NAMES]),
        b=_frozen([bodies[n]["b"] for n in BODY_NAMES]),
        axes=_frozen(axes),
        mount_alpha=_frozen(data["mounts"]["alpha"]),
        mount_beta=_frozen(data["mounts"]["beta"]),
        grasp_alpha=_frozen(g["alpha"]),
        grasp_beta=_frozen(g["beta"]),
        grasp_alpha_quat=_frozen(quats["alpha_quat"]),
        grasp_beta_quat=_frozen(quats["beta_quat"]),
        visual=dict(data["visual"]),
    )


def load_model(path: str | Path | None = None) -> Model:
    """Load the physical model.

    Args:
        path: a model TOML; default the packaged ``mjdetumble/model/data/model.toml``.

    Returns:
        The frozen Model.

    Raises:
        ModelFileError: an unreadable file, invalid TOML, or a model that breaks ``MODEL_SCHEMA``.
    """
    where = "mjdetumble/model/data/model.toml" if path is None else f"model file {path}"
    if path is None:
        text = resources.files("mjdetumble").joinpath("model/data/model.toml").read_text()
    else:
        try:
            text = read_text(path, "model file")
        except UnreadableFile as exc:
            raise ModelFileError(str(exc)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"{where}: not valid TOML: {exc}") from None
    return model_from_dict(data, where=where)


def perturb_inertia(model: Model, error: float, rng: np.random.Generator) -> Model:
    """Randomly perturb masses and principal moments by up to +-error (relative), validly.

    Each mass and each principal moment is scaled by an independent factor drawn uniformly
    from [1 - error, 1 + error]; a draw that breaks a body's triangle inequality
    (J_x <= J_y + J_z and cyclic) is redrawn for that body. Geometry is unchanged.

    Args:
        model: nominal model.
        error: maximum relative error, 0 <= error < 1.
        rng: random generator (the only source of randomness).

    Returns:
        The perturbed Model.

    Raises:
        ValueError: if error is outside [0, 1).
    """
    if not (0.0 <= error < 1.0) or not np.isfinite(error):
        raise ValueError(f"inertia error must be in [0, 1), got {error}")
    mass = model.mass * rng.uniform(1 - error, 1 + error, N_BODIES)
    inertia = np.array(model.inertia)
    for i in range(N_BODIES):
        for _ in range(1000):
            cand = model.inertia[i] * rng.uniform(1 - error, 1 + error, 3)
            if np.all(cand <= cand.sum() - cand + 1e-15):
                inertia[i] = cand
                break
        else:  # pragma: no cover - the nominal bodies satisfy it with margin
            raise RuntimeError(f"could not draw a valid inertia for {BODY_NAMES[i]}")
    return model.replace(mass=mass, inertia=inertia)
