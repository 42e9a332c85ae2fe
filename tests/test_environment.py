"""The tested environment (issue 24): the committed lock, the installed versions, and the committed reports' versions.

``make test`` installs ``requirements/lock.txt`` exactly and sets ``MJDETUMBLE_ENVIRONMENT=locked``;
``make test-latest`` installs pyproject's ranges into ``.venv-latest`` and sets ``latest``.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import re
import tomllib
from pathlib import Path

import pytest

from mjdetumble.analytic import batched

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "lock.txt"
LOCK_RL = ROOT / "requirements" / "lock-rl.txt"
KEY_PACKAGES = ("mujoco", "numpy", "scipy", "gymnasium", "numba")
PIN = re.compile(r"^([A-Za-z0-9_.-]+)==([^ ;\\]+)(?: *;([^\\]*))?")


def _pins(path: Path) -> dict[str, list[tuple[str, str]]]:
    """name -> [(version, marker)] of a pip requirements lock (a universal lock may pin a package per platform)."""
    out: dict[str, list[tuple[str, str]]] = {}
    for line in path.read_text().splitlines():
        if m := PIN.match(line):
            out.setdefault(m[1].lower(), []).append((m[2], (m[3] or "").strip()))
    return out


def _only(pins: dict, name: str) -> str:
    (version, marker), = pins[name]  # the key packages have one pin for every platform
    assert marker == "", f"{name} is pinned per platform ({marker}): the reproduction's versions would depend on it"
    return version


def test_the_lock_pins_every_dependency_with_hashes():
    text = LOCK.read_text()
    pins = _pins(LOCK)
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = [*project["dependencies"], *project["optional-dependencies"]["test"], *project["optional-dependencies"]["cluster"]]
    names = {re.split(r"[<>=\[ ;]", d, maxsplit=1)[0].lower() for d in wanted}
    assert names <= set(pins), f"not in the lock: {sorted(names - set(pins))}"
    assert set(KEY_PACKAGES) <= names
    blocks = [b for b in re.split(r"\n(?=[A-Za-z0-9_.-]+==)", text) if PIN.match(b)]
    assert blocks and all("--hash=sha256:" in b for b in blocks), "every pin carries its hashes (pip --require-hashes)"
    # the learning lock extends the main one: every shared package at the same version
    rl = _pins(LOCK_RL)
    assert {"stable-baselines3", "torch"} <= set(rl)
    assert all(rl[n] == v for n, v in pins.items() if n in rl), "lock-rl.txt moved a package of lock.txt: run make lock"


@pytest.mark.parametrize("mode", ["quick", "full"])
def test_the_committed_reports_were_made_with_the_locked_versions(mode):
    """A lock refreshed without regenerating the reports would make make test compare across versions."""
    summary = json.loads((ROOT / "docs" / f"reproduction_{mode}.json").read_text())
    pins = _pins(LOCK)
    env = summary["environment"]
    libs = ("mujoco", "numpy", "scipy")
    assert {lib: env[lib] for lib in libs} == {lib: _only(pins, lib) for lib in libs}


def test_the_locked_environment_is_installed():
    """Under make test the installed key packages are the lock's (the issue's 'lock equals pip list')."""
    if os.environ.get("MJDETUMBLE_ENVIRONMENT") != "locked":
        pytest.skip("not make test's locked environment (MJDETUMBLE_ENVIRONMENT=locked is set by make test)")
    pins = _pins(LOCK)
    installed = {name: importlib.metadata.version(name) for name in KEY_PACKAGES}
    assert installed == {name: _only(pins, name) for name in KEY_PACKAGES}


def test_the_default_install_uses_the_compiled_kernel():
    """numba is a regular dependency: the batched env runs compiled unless MJDETUMBLE_BATCHED=numpy forces numpy."""
    if os.environ.get("MJDETUMBLE_BATCHED") == "numpy":
        pytest.skip("MJDETUMBLE_BATCHED=numpy forces the fallback")
    importlib.metadata.version("numba")
    assert batched.COMPILED and batched.backend() == "numba"


def test_the_vector_env_reports_its_kernel():
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)

    vec = gym.make_vec("DualArmDetumble-v0", num_envs=2, vectorization_mode="vector_entry_point")
    try:
        assert vec.unwrapped.backend == batched.backend()
        if os.environ.get("MJDETUMBLE_BATCHED") != "numpy":
            assert vec.unwrapped.backend == "numba"
    finally:
        vec.close()


@pytest.mark.parametrize(("env", "block_numba", "backend", "warns"), [
    ({"MJDETUMBLE_BATCHED": "numpy"}, False, "numpy", False),  # forced: the fallback, silently
    ({}, True, "numpy", True),  # numba missing or broken: the fallback, with a warning
])
def test_the_numpy_fallback_is_chosen_or_forced(env, block_numba, backend, warns):
    import subprocess
    import sys

    code = ("import sys, warnings\n" + ("sys.modules['numba'] = None\n" if block_numba else "")
            + "warnings.simplefilter('always')\nwith warnings.catch_warnings(record=True) as w:\n"
            "    from mjdetumble.analytic import batched\n"
            "print(batched.backend(), any('numpy fallback' in str(x.message) for x in w))\n")
    clean = {k: v for k, v in os.environ.items() if k != "MJDETUMBLE_BATCHED"}
    out = subprocess.run([sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True, check=True)
    assert out.stdout.split() == [backend, str(warns)]
