"""The reproduction cache: which files a step depends on, its key, and the record of a finished step.

A finished step is recorded in ``<work>/cache/<step>.json`` with a key: the sha256 of the step's
name, its options, the content of the package modules its job (or call) imports, transitively, and
of every data file and the MJCF, the library versions, and the content of the result files of the
steps it depends on. A step whose key matches and whose result file is unchanged is not redone.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.metadata
import importlib.util
import inspect
import json
import platform
import threading
from pathlib import Path

import numpy as np

from mjdetumble import __version__
from mjdetumble.reproduce.steps import CALLS, Step
from mjdetumble.util.digest import PACKAGE, data_files, digest_files, package_files


def sha(data: bytes) -> str:
    """sha256 (hex) of bytes."""
    return hashlib.sha256(data).hexdigest()


def versions() -> dict:
    """The versions of Python, this package and the libraries the results depend on (None: not installed)."""
    v = {"python": platform.python_version(), "mjdetumble": __version__, "numpy": np.__version__}
    for lib in ("mujoco", "scipy"):
        try:
            v[lib] = importlib.metadata.version(lib)
        except importlib.metadata.PackageNotFoundError:
            v[lib] = None
    return v


def code_digest() -> str:
    """sha256 over every package module except ``mjdetumble/reproduce/``, the data files, the MJCF and the versions."""
    return digest_files(package_files(exclude=("reproduce",)), extra=versions())


def _module_file(name: str) -> Path | None:
    """The file of a ``mjdetumble`` module (dotted name), or None if it is not one."""
    parts = name.split(".")
    if parts[0] != "mjdetumble":
        return None
    base = PACKAGE.joinpath(*parts[1:])
    for f in (base.with_suffix(".py"), base / "__init__.py"):
        if f.is_file():
            return f.resolve()
    return None


_PARSE = threading.Lock()  # CPython 3.11's ast.parse is not thread-safe: the runner keys steps from threads
# ("SystemError: AST constructor recursion depth mismatch", seen in CI when two steps were keyed at once)


def _imports(file: Path) -> set[str]:
    """Dotted ``mjdetumble`` modules a file imports anywhere (also inside functions)."""
    out = set()
    with _PARSE:
        tree = ast.parse(file.read_text(), filename=str(file))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)  # "from mjdetumble.studies import fuel" is a module
    return {m for m in out if m.split(".")[0] == "mjdetumble"}


def _imported_files(file: Path) -> list[Path]:
    """The package files that importing ``file``'s imports runs: each module and its packages' ``__init__``."""
    out = []
    for m in _imports(file):
        mf = _module_file(m)
        while mf is None and "." in m:  # "mjdetumble.planning.optimizers.METHODS" -> mjdetumble.planning.optimizers
            m = m.rsplit(".", 1)[0]
            mf = _module_file(m)
        if mf is None:
            continue
        out.append(mf)
        init = mf.parent / "__init__.py"  # importing a submodule runs its packages' __init__
        while init.is_file() and init.resolve().is_relative_to(PACKAGE):
            out.append(init.resolve())
            init = init.parent.parent / "__init__.py"
    return out


def source_closure(entry: list[Path]) -> list[Path]:
    """The package modules that ``entry`` files import, transitively, plus every data file and the MJCF.

    Args:
        entry: the files a step runs (its job's module, or the module of its library call).

    Returns:
        Sorted files (the entry files included) whose content enters the step's cache key.
    """
    seen: set[Path] = set()
    todo = [Path(f).resolve() for f in entry]
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            todo += _imported_files(f)
    return sorted(seen | set(data_files()))


def job_file(step: Step) -> Path | None:
    """The file of a step's job module (None: a library call, or a job that is not in this checkout)."""
    if step.job is None:
        return None
    spec = importlib.util.find_spec(step.module)
    return Path(spec.origin).resolve() if spec is not None and spec.origin else None


def step_sources(step: Step) -> list[Path]:
    """The files whose content a step's results depend on (:func:`source_closure` of its job or call)."""
    if step.call is not None:
        entry = [Path(inspect.getsourcefile(CALLS[step.call]))]
    else:
        entry = [f for f in (job_file(step),) if f is not None]
    return source_closure(entry)


def read_record(work: Path, name: str) -> dict | None:
    """The cache record of a finished step (None: none, or unreadable)."""
    try:
        return json.loads((Path(work) / "cache" / f"{name}.json").read_text())
    except (OSError, ValueError):
        return None


def result_path(work: Path, name: str) -> Path | None:
    """The result file a finished step recorded (None: the step has no record)."""
    rec = read_record(work, name)
    return Path(work) / name / rec["result"] if rec else None


def step_key(step: Step, *, work: Path) -> str:
    """The cache key of a step: its name, options, sources (:func:`step_sources`) and its dependencies' results.

    Args:
        step: the step.
        work: the work folder (the dependencies' result files are read from it).

    Returns:
        A sha256 hex digest.
    """
    parts = {"name": step.name, "options": [[k, v] for k, v in step.options], "job": step.job, "call": step.call,
             "result": step.result, "sources": digest_files(step_sources(step), extra=versions()), "deps": {}}
    for d in step.deps:
        f = result_path(work, d)
        parts["deps"][d] = sha(f.read_bytes()) if f is not None and f.is_file() else None
    return sha(json.dumps(parts, sort_keys=True).encode())
