"""Code digests: which source, data and MJCF files a result came from, as one sha256."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]  # the mjdetumble/ folder
ROOT = PACKAGE.parent  # a checkout's root (assets/ lives here)
_DATA_GLOBS = ("model/data/**/*.toml", "planning/plans/*.json")


def relative_name(path: Path) -> str:
    """A file's name relative to the checkout (or its absolute path outside it), POSIX style."""
    p = Path(path).resolve()
    return p.relative_to(ROOT).as_posix() if p.is_relative_to(ROOT) else p.as_posix()


def data_files() -> list[Path]:
    """The packaged data files (model, cases, thrusters, shipped plans) and the MJCF in assets/."""
    files = [p for g in _DATA_GLOBS for p in PACKAGE.glob(g)]
    files += list((ROOT / "assets").glob("*.xml"))
    return sorted({p.resolve() for p in files})


def package_files(*, exclude: tuple[str, ...] = ()) -> list[Path]:
    """Every module of the package (minus the subpackages named in ``exclude``) plus ``data_files()``.

    Args:
        exclude: subpackage or module names directly under mjdetumble/ to leave out, e.g. ("reproduce",).
    """
    mods = []
    for p in PACKAGE.rglob("*.py"):
        rel = p.relative_to(PACKAGE)
        if "__pycache__" in rel.parts or rel.parts[0] in exclude or rel.with_suffix("").as_posix() in exclude:
            continue
        mods.append(p.resolve())
    return sorted(set(mods) | set(data_files()))


def digest_files(files: list[Path], *, extra: dict | None = None) -> str:
    """sha256 (hex) over each file's relative name and bytes, in the given order, plus ``extra`` as JSON."""
    h = hashlib.sha256()
    for p in files:
        h.update(relative_name(p).encode() + b"\0" + Path(p).read_bytes() + b"\0")
    if extra is not None:
        h.update(json.dumps(extra, sort_keys=True).encode())
    return h.hexdigest()


def code_digest(*, exclude: tuple[str, ...] = (), extra: dict | None = None) -> str:
    """``digest_files(package_files(exclude=exclude), extra=extra)``: the code a result depends on."""
    return digest_files(package_files(exclude=exclude), extra=extra)


def json_digest(obj) -> str:
    """sha256 (hex) of ``obj`` as canonical JSON (sorted keys, numpy values as numbers; floats exactly)."""
    from mjdetumble.util.atomic import _default

    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=_default, allow_nan=True).encode()).hexdigest()
