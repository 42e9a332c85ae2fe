"""The other scripts' flags (issue 16 item 3): numeric and path flags by ``util.flags``, usage errors before any work.

show_model, make_model, initial_table, env_demo, bench, reproduce and inputs_doc: a bad number or an
unusable path exits 2 with argparse's ``argument --flag: rule`` message and writes nothing; every
script ends through ``util.outputs.run_main`` (Ctrl-C / SIGTERM: one line, 130 / 143).
"""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_SCRIPTS = ("show_model", "make_model", "initial_table", "env_demo", "bench", "reproduce", "inputs_doc")


def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"_script_{name}", ROOT / f"scripts/{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses in a script (bench.py) look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def scripts():
    return {name: _script(name) for name in _SCRIPTS}


@pytest.mark.parametrize(
    "script, args, message",
    [
        ("show_model", ["--out", "{tmp}/afile"], "argument --out: {tmp}/afile exists and is not a folder"),
        ("show_model", ["--out", "{tmp}/afile/sub"], "argument --out: {tmp}/afile/sub: {tmp}/afile is a file, not a folder"),
        ("show_model", ["--camera", "bogus", "--out", "{tmp}/m"], "argument --camera: invalid choice: 'bogus'"),
        ("show_model", ["--camera", "side", "--no-render", "--out", "{tmp}/m"], "--camera: the PNG's camera, given with"),
        ("make_model", ["--model", "{tmp}/none.toml"], "argument --model: {tmp}/none.toml does not exist"),
        ("make_model", ["--out", "{tmp}/afile"], "argument --out: {tmp}/afile exists and is not a folder"),
        ("initial_table", ["--out", "{tmp}"], "argument --out: {tmp} is a folder, not a file"),
        ("initial_table", ["--out", "{tmp}/afile/x.md"], "argument --out: "),
        ("env_demo", ["--control-dt", "0"], "argument --control-dt: must be > 0"),
        ("env_demo", ["--control-dt", "nan"], "argument --control-dt: must be finite"),
        ("env_demo", ["--coast", "-1"], "argument --coast: must be >= 0"),
        ("env_demo", ["--torque-limit", "0"], "argument --torque-limit: must be > 0"),
        ("env_demo", ["--tumble-noise", "5"], "argument --tumble-noise: must be <= 1"),
        ("env_demo", ["--seed", "-1"], "argument --seed: must be >= 0"),
        ("env_demo", ["--seed", "1.5"], "argument --seed: must be an integer"),
        ("env_demo", ["--fps", "0"], "argument --fps: must be > 0"),
        ("env_demo", ["--plan", "{tmp}/none.json"], "argument --plan: {tmp}/none.json does not exist"),
        ("env_demo", ["--video", "{tmp}"], "argument --video: {tmp} is a folder, not a file"),
        ("bench", ["--number", "0"], "argument --number: must be > 0"),
        ("bench", ["--repeat", "-1"], "argument --repeat: must be > 0"),
        ("bench", ["--batch", "2.5"], "argument --batch: must be an integer"),
        ("bench", ["--env-steps", "0"], "argument --env-steps: must be > 0"),
        ("bench", ["--vec-sizes", "1", "0"], "argument --vec-sizes: must be > 0"),
        ("bench", ["--vec-env-steps", "x"], "argument --vec-env-steps: must be an integer"),
        ("bench", ["--json", "{tmp}"], "argument --json: {tmp} is a folder, not a file"),
        ("reproduce", ["--jobs", "0"], "argument --jobs: must be > 0"),
        ("reproduce", ["--jobs", "many"], "argument --jobs: must be an integer"),
        ("reproduce", ["--out", "{tmp}/afile"], "argument --out: {tmp}/afile exists and is not a folder"),
        ("reproduce", ["--docs", "{tmp}/afile"], "argument --docs: {tmp}/afile exists and is not a folder"),
        ("inputs_doc", ["--out", "{tmp}"], "argument --out: {tmp} is a folder, not a file"),
    ],
)
def test_bad_flags_are_usage_errors_before_any_work(tmp_path, capsys, scripts, script, args, message):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(SystemExit) as exc:
        scripts[script].main([a.format(tmp=tmp_path) for a in args])
    assert exc.value.code == 2
    assert message.format(tmp=tmp_path) in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # nothing written


@pytest.mark.parametrize("name", _SCRIPTS)
def test_every_script_ends_through_run_main(name):
    assert re.search(r"sys\.exit\(run_main\(", (ROOT / f"scripts/{name}.py").read_text())


def test_valid_flags_keep_their_values(scripts):
    """The flag types convert as before (valid input unchanged): inputs_doc --check on the current page passes."""
    assert scripts["inputs_doc"].main(["--check"]) == 0
    reproduce = scripts["reproduce"]
    assert reproduce.main(["--list", "--quick"]) == 0  # (--jobs with --list is refused: it would be unused)
