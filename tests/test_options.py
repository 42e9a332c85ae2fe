"""Options declared once (issue 26): for every job, the parser, the options dataclass, run() and the docs agree."""

import dataclasses
import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

from mjdetumble.studies import inputs_doc, jobs
from mjdetumble.util import options as opt

ROOT = Path(__file__).resolve().parents[1]
NOT_JOBS = {"run_checks", "options"}  # helpers of the jobs, not jobs
JOBS = sorted(m.name for m in pkgutil.iter_modules(jobs.__path__) if m.name not in NOT_JOBS)


def _declared(module):
    """The job's options dataclass (its ``OPTIONS``), if its options are declared once, with a ``parser`` built from it."""
    cls = getattr(module, "OPTIONS", None)
    return cls if cls is not None and dataclasses.is_dataclass(cls) and hasattr(module, "main") else None


def test_every_job_is_walked():
    assert {"track", "robustness", "plan", "crossval", "fuel", "replan", "torque_study"} <= set(JOBS)


@pytest.mark.parametrize("name", JOBS)
def test_parser_dataclass_and_run_agree(name):
    module = importlib.import_module(f"mjdetumble.studies.jobs.{name}")
    cls = _declared(module)
    assert cls is not None, f"{name}: its options are not declared once (util.options)"
    fields = {f.name: f for f in dataclasses.fields(cls)}
    parsed = vars(opt.parser(cls).parse_args([]))
    assert set(parsed) == set(fields), name
    for k, v in parsed.items():
        assert (tuple(v) if isinstance(v, list) else v) == fields[k].default, (name, k)
    assert list(inspect.signature(module.run).parameters) == ["options"]  # run(**options): no second list of defaults
    assert opt.from_kwargs(cls, {}) == cls()  # run() with no options is the command line without flags


def test_the_docs_tables_come_from_the_declarations():
    text = (ROOT / "docs/inputs.md").read_text()
    for script, cls in inputs_doc.JOB_OPTIONS:
        assert opt.markdown(cls) in text, script
    declared = {cls for name in JOBS if (cls := _declared(importlib.import_module(f"mjdetumble.studies.jobs.{name}")))}
    assert declared == {cls for _, cls in inputs_doc.JOB_OPTIONS}


def test_every_number_has_a_bound_with_a_reason():
    """Issue 26: every numeric option is bounded above (or is a seed), and the bound says why."""
    for _, cls in inputs_doc.JOB_OPTIONS:
        for name, s in opt.specs(cls).items():
            if s.kind in ("float", "int") and s.parse is None:
                assert s.high is not None and s.why, (cls.__name__, name)


@pytest.mark.parametrize(
    "kind, value, ok",
    [("float", 1.5, 1.5), ("float", "2", 2.0), ("int", 3.0, 3), ("seed", 7, 7)],
)
def test_check_converts(kind, value, ok):
    spec = opt.Spec(help="x", kind=kind, low=0, high=10)
    assert opt.check("x", spec, value) == ok


@pytest.mark.parametrize(
    "kind, value, message",
    [
        ("float", 11.0, "--x: must be <= 10, got 11.0 (a reason)"),
        ("float", float("nan"), "--x: must be finite"),
        ("float", True, "--x: must be a number"),
        ("int", 2.5, "--x: must be an integer"),
        ("int", True, "--x: must be an integer"),
        ("seed", 2.5, "--x: must be an integer"),
        ("seed", float("nan"), "--x: must be an integer"),
        ("bool", 1, "--x: must be true or false"),
        ("choice", "c", "--x: must be one of ['a', 'b']"),
    ],
)
def test_check_refuses_with_the_flag_and_the_reason(kind, value, message):
    spec = opt.Spec(help="x", kind=kind, low=0, high=10, why="a reason", choices=("a", "b"))
    with pytest.raises(opt.OptionError) as exc:
        opt.check("x", spec, value)
    assert str(exc.value).startswith(message)


def test_unknown_options_are_a_type_error():
    from mjdetumble.studies.jobs.track import TrackJob

    with pytest.raises(TypeError, match="unknown option"):
        opt.from_kwargs(TrackJob, {"caost": 3})


def test_a_budget_refusal_names_the_estimate():
    with pytest.raises(opt.OptionError, match=r"about 3e\+07 plant steps, more than the budget of 2e\+07"):
        opt.within_budget("--coast", 3e7, 2e7, unit="plant steps", why="about 30 minutes here")


def test_an_open_upper_bound_is_refused_by_the_parser_and_the_check():
    spec = opt.Spec(help="x", kind="float", low=0, low_open=True, high=90, high_open=True, why="a reason")
    assert opt.check("x", spec, 89.9) == 89.9
    with pytest.raises(opt.OptionError, match=r"--x: must be < 90, got 90 \(a reason\)"):
        opt.check("x", spec, 90)
    from mjdetumble.studies.jobs.plan import PlanJob

    with pytest.raises(SystemExit):
        opt.parser(PlanJob).parse_args(["--range-deg", "90"])


def test_none_is_a_value_only_where_declared():
    from mjdetumble.studies.jobs.track import TrackJob

    assert opt.from_kwargs(TrackJob, {"coast_dt": None}).coast_dt is None  # the plant's own timestep
    with pytest.raises(opt.OptionError, match="--coast: must be a number"):
        opt.from_kwargs(TrackJob, {"coast": None})


def test_the_command_line_of_options_parses_back():
    from mjdetumble.studies.jobs.fuel import FuelJob

    o = opt.from_kwargs(FuelJob, {"case": ("1", "2"), "maneuver": "planned"})
    args = opt.command_line("scripts/fuel.py", o).split()[2:]
    assert opt.from_kwargs(FuelJob, vars(opt.parser(FuelJob).parse_args(args))) == opt.from_kwargs(FuelJob, vars(
        opt.parser(FuelJob).parse_args(["--case", "1", "--case", "2", "--maneuver", "planned"])))
