"""The package's layers (issue 15): imports point one way, and only sim/ and envs/ touch MuJoCo.

model <- analytic <- planning / control <- sim <- studies <- reproduce <- scripts / envs, with util/
below everything. The checks walk every module (not a list), imports inside functions included.
"""

import ast
import subprocess
import sys
from pathlib import Path

import codebase
import pytest

ROOT = Path(__file__).resolve().parents[1]
RANK = {"util": 0, "model": 1, "analytic": 2, "planning": 3, "control": 3, "sim": 4, "studies": 5, "reproduce": 6}
MUJOCO_FREE = ("util", "model", "analytic", "planning", "control")
OPTIONAL = {"numba"}  # a dependency the fallback can do without (analytic.batched); without it a module is skipped here


def _modules(folder):
    return sorted(p for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts)


def _layer(path):
    rel = path.relative_to(ROOT / "mjdetumble").parts
    return rel[0] if len(rel) > 1 else None  # None: mjdetumble/__init__.py, the version


def _imports(path):
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import (use absolute mjdetumble.<layer> imports)"
            yield node.module or ""
            yield from (f"{node.module}.{a.name}" for a in node.names)


PACKAGE_MODULES = _modules("mjdetumble")


def test_every_module_sits_in_a_layer():
    for p in PACKAGE_MODULES:
        layer = _layer(p)
        assert layer is None or layer in RANK, f"{p.relative_to(ROOT)} is in no layer ({sorted(RANK)})"


@pytest.mark.parametrize("path", PACKAGE_MODULES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_imports_point_down(path):
    layer = _layer(path)
    for name in _imports(path):
        parts = name.split(".")
        if parts[0] == "mujoco":
            assert layer == "sim", f"{path.relative_to(ROOT)} imports {name}: only mjdetumble/sim/ may import mujoco"
        if parts[0] != "mjdetumble" or len(parts) < 2 or parts[1] not in RANK:
            continue
        if layer is None:
            pytest.fail(f"mjdetumble/__init__.py imports {name}")
        target = parts[1]
        assert RANK[target] <= RANK[layer], f"{path.relative_to(ROOT)} ({layer}) imports {name} ({target}, a higher layer)"
        if RANK[target] == RANK[layer] and target != layer:
            pytest.fail(f"{path.relative_to(ROOT)} ({layer}) imports {name}: planning and control stay independent")


def test_the_library_and_the_tests_never_run_or_import_scripts():
    """Scripts are thin: the library never builds paths to scripts/, and tests import the library instead."""
    offenders = []
    # codebase.py measures the scripts (their imports), never runs them; test_bad_inputs.py lists them to check that
    # its table has rows for every script (it calls the jobs' main, and a script's own main where it has no job)
    exempt = ("test_layers.py", "codebase.py", "test_bad_inputs.py")
    for p in _modules("mjdetumble") + _modules("tests"):
        tree = ast.parse(p.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and node.value == "scripts" and p.name not in exempt:
                offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}")
    assert not offenders, f"paths built to scripts/: {offenders}"


@pytest.mark.parametrize(
    "module",
    [".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
     for p in PACKAGE_MODULES if _layer(p) in MUJOCO_FREE],
)
def test_mujoco_free_layers_do_not_load_mujoco(module):
    code = (
        "import sys\n"
        f"try:\n    import {module}\n"
        f"except ModuleNotFoundError as exc:\n    sys.exit(3 if exc.name in {sorted(OPTIONAL)!r} else 4)\n"
        "sys.exit(1 if 'mujoco' in sys.modules else 0)"
    )
    rc = subprocess.run([sys.executable, "-c", code]).returncode
    if rc == 3:
        pytest.skip(f"{module} needs an optional extra that is not installed ({sorted(OPTIONAL)})")
    assert rc != 4, f"{module} does not import"
    assert rc == 0, f"{module} loads mujoco"


def test_no_import_circles():
    """Issue 26: no two modules import each other, through any path, function-level imports included."""
    assert codebase.circles() == []


def test_the_architecture_doc_lists_every_module():
    """Issue 26: docs/architecture.md lists every module (the table between its markers is generated)."""
    text = (ROOT / "docs/architecture.md").read_text()
    block = text.split("<!-- modules -->\n", 1)[1].split("<!-- /modules -->", 1)[0]
    assert block == codebase.module_table(), "docs/architecture.md is stale: python tests/codebase.py --update-doc"
