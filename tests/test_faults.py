"""Faults (issue 27 items 6-8): interrupted sweeps resume bit-identically, pool workers die with their parent and are
cancelled within a bound, and one writer per output folder."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mjdetumble.studies import robustness as R
from mjdetumble.studies.jobs import robustness as robustness_job
from mjdetumble.studies.robustness import trial as trial_module
from mjdetumble.util import exits
from mjdetumble.util.journal import journal_path

ROOT = Path(__file__).resolve().parents[1]
_QUICK = dict(case="1", error=[0.01, 0.03], trials=2, until=0.5, workers=1, no_bound=True, quiet=True)


def _interrupted_at(call: int, real, calls: dict):
    """``real`` wrapped to raise KeyboardInterrupt (Ctrl-C) on its ``call``-th call, counting calls in calls["n"]."""
    def wrapped(arg):
        calls["n"] += 1
        if calls["n"] == call:
            raise KeyboardInterrupt
        return real(arg)

    return wrapped


def _trial_data(out: Path) -> tuple[str, str, dict]:
    res = json.loads((out / "robustness.json").read_text())
    with np.load(out / "histories.npz") as h:
        arrays = {k: h[k].tobytes() for k in h.files}
    return R.comparable(res["records"]), json.dumps(res["summary"], sort_keys=True), arrays


def test_an_interrupted_sweep_resumes_bit_identical(tmp_path, monkeypatch, capsys):
    whole = tmp_path / "whole"
    assert robustness_job.run(**_QUICK, out=whole) == exits.DONE
    calls = {"n": 0}
    monkeypatch.setattr(trial_module, "_track", _interrupted_at(3, trial_module._track, calls))
    out = tmp_path / "resumed"
    assert robustness_job.run(**_QUICK, out=out) == exits.INTERRUPTED
    err = capsys.readouterr().err
    assert "2 finished trials kept for --resume" in err
    assert not out.exists() and len(list(journal_path(out).glob("e*.json"))) == 2
    assert robustness_job.run(**_QUICK, out=out) == exits.BAD_INPUT  # no silent restart over finished work
    assert "--resume continues it" in capsys.readouterr().err
    assert robustness_job.run(**{**_QUICK, "seed": 1}, out=out, resume=True) == exits.BAD_INPUT  # other options
    assert "seed differ" in capsys.readouterr().err
    calls["n"] = -100  # no more interrupts
    assert robustness_job.run(**_QUICK, out=out, resume=True) == exits.DONE
    assert calls["n"] == -98  # only the two missing trials ran
    assert "resuming: 2 of 4 trials finished before" in capsys.readouterr().out
    assert _trial_data(out) == _trial_data(whole)
    assert json.loads((out / "robustness.json").read_text())["resumed_trials"] == 2
    assert not journal_path(out).exists()  # a complete sweep drops its journal


def _children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append(int(d.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


_POOL = """
import os, signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)
from mjdetumble.studies.robustness.runner import Runner

def slow(x):
    time.sleep(60)
    return x

if __name__ == "__main__":
    with Runner(workers=2, backend="processes") as r:
        r.warm_up()
        print("ready", flush=True)
        for item in r.map_unordered(slow, [1, 2, 3]):
            print(item, flush=True)
"""


def _start_pool(tmp_path: Path) -> subprocess.Popen:
    script = tmp_path / "pool.py"
    script.write_text(_POOL)
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, start_new_session=True)
    assert p.stdout.readline().strip() == "ready"
    return p


def _gone_within(pids: list[int], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(q) for q in pids):
            return True
        time.sleep(0.1)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_die_with_a_killed_parent(tmp_path):
    p = _start_pool(tmp_path)
    kids = _children(p.pid)  # two workers and the resource tracker
    assert len(kids) >= 2
    p.kill()  # SIGKILL: no clean-up code runs in the parent
    p.wait()
    assert _gone_within(kids, 5.0), [q for q in kids if _alive(q)]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_cancels_running_trials_within_the_bound(tmp_path):
    from mjdetumble.studies.robustness.runner import CANCEL_S

    p = _start_pool(tmp_path)
    kids = _children(p.pid)
    t0 = time.monotonic()
    os.killpg(p.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    p.wait(timeout=CANCEL_S + 10)
    waited = time.monotonic() - t0
    assert waited < CANCEL_S + 3, waited  # the trials sleep 60 s: they were not awaited
    assert _gone_within(kids, 2.0)


def test_workers_beyond_the_cores_are_capped_with_a_note():
    from mjdetumble.util.options import cores

    r = R.Runner(workers=cores() + 7)
    assert r.workers == cores() and f"capped at {cores()}" in r.note
    assert R.Runner(workers=1).note is None


_HOLDER = """
import sys, time
from mjdetumble.util.outputs import OutputFolder
folder = OutputFolder.checked(sys.argv[1], ("metrics.json",))
print("locked", flush=True)
time.sleep(60)
"""


def test_one_writer_per_output_folder_and_a_crash_leaves_no_stuck_lock(tmp_path, capsys):
    from mjdetumble.studies.jobs import track as track_job
    from mjdetumble.util.outputs import OutputError, OutputFolder

    out = tmp_path / "case1"
    (tmp_path / "holder.py").write_text(_HOLDER)
    holder = subprocess.Popen([sys.executable, str(tmp_path / "holder.py"), str(out)], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert track_job.run(case="1", out=out, until=0.1, coast=0.0, quiet=True) == exits.BAD_INPUT
        err = capsys.readouterr().err
        assert f"is being written by another run (pid {holder.pid})" in err and len(err.strip().splitlines()) == 1
        assert not out.exists()
    finally:
        holder.kill()  # a crash: the kernel drops its lock
        holder.wait()
    first = OutputFolder.checked(out, ("metrics.json",))  # taken at once after the holder died
    with pytest.raises(OutputError, match="being written by another run"):
        OutputFolder.checked(out, ("metrics.json",))  # this process's own second writer is refused too
    with first.staged() as stage:
        (stage.path / "metrics.json").write_text("{}")
    OutputFolder.checked(out, ("metrics.json",))  # released once written


def _no_walls(obj):
    if isinstance(obj, dict):
        return {k: _no_walls(v) for k, v in obj.items() if "wall" not in k}
    if isinstance(obj, list):
        return [_no_walls(v) for v in obj]
    return obj


def test_an_interrupted_capture_suite_resumes(tmp_path, monkeypatch, capsys):
    """Two Case 2 captures that cannot be held (seconds each): interrupted after the first, resumed, same records."""
    from mjdetumble.studies import capture_suite
    from mjdetumble.studies.jobs import plan_suite

    quick = dict(seed=0, n=2, cases=("case2",), workers=1, quiet=True)
    whole = tmp_path / "whole"
    assert plan_suite.run(**quick, out=whole) == exits.DONE
    calls = {"n": 0}
    monkeypatch.setattr(capture_suite, "plan_trial", _interrupted_at(2, capture_suite.plan_trial, calls))
    out = tmp_path / "resumed"
    assert plan_suite.run(**quick, out=out) == exits.INTERRUPTED
    assert "1 planned captures kept for --resume" in capsys.readouterr().err and not out.exists()
    assert plan_suite.run(**{**quick, "n": 4}, out=out, resume=True) == exits.BAD_INPUT
    assert "n differ" in capsys.readouterr().err
    calls["n"] = -100
    assert plan_suite.run(**quick, out=out, resume=True) == exits.DONE
    assert calls["n"] == -99  # only the missing capture was planned
    a, b = (json.loads((d / "suite.json").read_text()) for d in (whole, out))
    assert _no_walls(a["records"]) == _no_walls(b["records"]) and not journal_path(out).exists()
    assert sorted(p.name for p in (out / "captures").iterdir()) == sorted(p.name for p in (whole / "captures").iterdir())
