"""The fuel study as one call: ``run(**options)`` does what ``scripts/fuel.py`` does after parsing its options.

Writes into ``out`` (default out/fuel): ``fuel.json`` (``studies.fuel.document``; or ``json``),
``fuel_table.txt`` (the printed summary), ``fuel_<case>.png`` per case, ``fuel_propellant.png``
(several cases side by side) and ``fuel_history.npz`` (the sampled histories).

Every input is checked before any work (the thruster schema, the overrides' ranges, the plan's
recorded cost, conflicting options, writable outputs). The folder is written whole
(``util.outputs.staged_folder``): an interrupted or failed run leaves the old folder as it was,
or none. A ``json`` outside ``out`` is written (atomically) after the folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

from mjdetumble.model.cases import Case, CaseError, load_case
from mjdetumble.model.params import Model, load_model
from mjdetumble.planning.plan_file import PlanError
from mjdetumble.planning.problem import resolve_plan
from mjdetumble.studies import figures
from mjdetumble.studies import fuel as F
from mjdetumble.studies.fuel.schema import field, flag_type
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_savez, atomic_write_text
from mjdetumble.util.outputs import OutputFolder

_OWN_FILES = ("fuel.json", "fuel_table.txt", "fuel_history.npz")  # with fuel_*.png: what a run writes into ``out``


def _cases(names: str | Sequence[str] | None) -> list[Case]:
    """The cases named (numbers or names; 'all' = 1 and 2 first), in order.

    Raises:
        ValueError: a case named twice (``--case all --case 1``, ``--case 1 --case case1``): it would run twice.
    """
    names = [names] if isinstance(names, str) else list(names or ["all"])
    if "all" in names:
        names = ["1", "2"] + [n for n in names if n != "all"]
    cases: list[Case] = []
    for n in names:
        c = load_case(n)
        if c.name in [x.name for x in cases]:
            raise ValueError(f"--case: {c.name} is named twice ({', '.join(repr(x) for x in names)}; 'all' is 1 and 2)")
        cases.append(c)
    return cases


def _checked(value, flag: str, parse) -> float:
    """A library caller's override through the script's flag type (``util.flags``), as a ValueError naming the flag."""
    try:
        return parse(value if isinstance(value, str) else repr(value))
    except argparse.ArgumentTypeError as exc:
        raise ValueError(f"{flag}: {exc}") from None


def _config(cases: list[Case], thrusters, max_torque: float | None, threshold: float | None) -> F.FuelConfig:
    """The thruster settings: file defaults, the one case's [thrusters] table, ``thrusters``, then the overrides."""
    config = F.load_config(thrusters, case=cases[0] if len(cases) == 1 else None)
    if max_torque is not None:
        config = config.with_max_torque(_checked(max_torque, "--max-torque", flag_type("pair.max_torque")))
    if threshold is not None:
        deg_s = _checked(threshold, "--threshold", flag_type("stop.rate_threshold_deg_s"))
        config = config.with_stop(rate_threshold=math.radians(deg_s))
    return config


def routes_list(text: str) -> list[str]:
    """The comma-separated routes of ``--routes``, each once, checked against ``ROUTES``.

    Raises:
        ValueError: an unknown or repeated route, or none.
    """
    routes = [r.strip() for r in str(text).split(",") if r.strip()]
    bad = [r for r in routes if r not in F.ROUTES]
    if bad or not routes:
        raise ValueError(f"unknown route(s) {bad}; choose from {list(F.ROUTES)}")
    if len(set(routes)) != len(routes):
        raise ValueError(f"a route is named twice in {routes}")
    return routes


def option_conflicts(*, case, plan, routes: str) -> list[str]:
    """Why these options cannot go together (empty if they can): usage errors whatever the values.

    Args:
        case: the ``--case`` names (None: all).
        plan: the ``--plan`` file or None.
        routes: the ``--routes`` text.

    Returns:
        One message per conflict.
    """
    names = [case] if isinstance(case, str) else list(case or ["all"])
    out = []
    if plan is not None and (len(set(names)) != 1 or names[0] == "all"):
        out.append("--plan needs exactly one --case (a plan belongs to one case)")
    if plan is not None and not any(r.strip().startswith("B") for r in str(routes).split(",")):
        out.append("--plan is route B's plan, but --routes runs no B route")
    return out


def check_outputs(out, json) -> tuple[OutputFolder, Path]:
    """The output folder and results file, checked writable before any work (``util.flags`` rules).

    The run replaces ``out`` whole (``util.outputs.staged_folder``), so a folder holding files a
    fuel run does not write (a thruster file, another study's results) is refused, not deleted.

    Args:
        out: the output folder.
        json: the results file, or None for ``out``/fuel.json.

    Returns:
        (the output folder, the results file).

    Raises:
        ValueError: naming the option and the reason.
    """
    out, json_path = Path(out), (Path(json) if json is not None else Path(out) / "fuel.json")
    if json_path.resolve() == out.resolve() or out.resolve().is_relative_to(json_path.resolve()):
        raise ValueError(f"--json {json_path} is the --out folder or contains it")
    folder = OutputFolder.checked(out, (*_OWN_FILES, "fuel_*.png"), extra=(("--json", json_path),))
    return folder, json_path


def _progress(case_name: str, quiet: bool) -> Callable[[str, dict], None]:
    """The progress printer of one case's study (silent if quiet)."""

    def cb(route, info):
        if quiet:
            return
        if info.get("phase") == "maneuver":
            print(f"  {case_name} maneuver  t = {info['t']:6.1f} / {info['t_end']:.1f} s   wall {info['wall_s']:6.1f} s",
                  flush=True)
        else:
            print(f"  {case_name} {route:<13} t = {info['t']:7.2f} s   |w| = {info['rate_deg_s']:.4f} deg/s   "
                  f"propellant {info['propellant_kg']:.4f} kg   wall {info['wall_s']:5.1f} s", flush=True)

    return cb


def _print_thrusters(config: F.FuelConfig) -> None:
    p0 = config.three_axis.pairs[0]
    print(f"thrusters: three-axis set {config.three_axis.describe()}, pair max {p0.max_torque:g} N m, lever arm "
          f"{p0.lever_arm:g} m, Isp {p0.isp:g} s; stop at |w| < {math.degrees(config.stop.rate_threshold):g} deg/s "
          f"({config.source})", flush=True)


def _write(results: list[F.CaseFuel], summary: str, *, folder: Path) -> list[str]:
    """Write the figures, the table and the histories (not fuel.json) into ``folder``; their names."""
    panels, hist = F.propellant_panels(results)
    names = ["fuel_table.txt", "fuel_history.npz"] + [f"fuel_{cf.case}.png" for cf in results]
    for cf, panel in zip(results, panels, strict=True):
        figures.propellant_histories([panel], folder / f"fuel_{cf.case}.png", title="propellant used per route")
    if len(panels) > 1:
        figures.propellant_histories(panels, folder / "fuel_propellant.png", title="propellant used per route")
        names.append("fuel_propellant.png")
    atomic_write_text(folder / "fuel_table.txt", summary + "\n")
    atomic_savez(folder / "fuel_history.npz", **hist)
    return names


def _study_all(cases: list[Case], *, model: Model, config: F.FuelConfig, plan, routes: list[str], maneuver: str,
               quiet: bool) -> list[F.CaseFuel]:
    """Every case's study, printing its header and any note."""
    results = []
    for case in cases:
        print(f"{case.name}: routes {', '.join(routes)} (route B maneuver: {maneuver})", flush=True)
        cf = F.study(case, model=model, config=config, plan=plan, b_case=(case if plan is not None else None),
                     maneuver=maneuver, routes=routes, progress=_progress(case.name, quiet))
        if cf.note:
            print(f"  note: {cf.note}", flush=True)
        results.append(cf)
    return results


def _inputs(case, plan, thrusters, max_torque, threshold, routes, maneuver, out, json):
    """Every input checked, before any work: (cases, routes, model, config, plan, out, json path).

    Raises:
        CaseError, PlanError, FuelConfigError, ValueError: the message names the input and the rule.
    """
    conflicts = option_conflicts(case=case, plan=plan, routes=routes)
    if conflicts:
        raise ValueError(conflicts[0])
    if maneuver not in ("track", "planned"):
        raise ValueError(f"--maneuver must be 'track' or 'planned', got {maneuver!r}")
    out_dir, json_path = check_outputs(out, json)
    cases = _cases(case)
    route_list = routes_list(routes)
    if plan is not None and len(cases) != 1:
        raise ValueError("--plan needs exactly one --case")
    model = load_model()
    config = _config(cases, thrusters, max_torque, threshold)
    the_plan = resolve_plan(cases[0], model, Path(plan))[0] if plan is not None else None
    return cases, route_list, model, config, the_plan, out_dir, json_path


def _routes(text: str) -> str:
    """The --routes type: the text, once every route is known and named once."""
    try:
        routes_list(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _schema_option(path: str, help: str):
    """An option whose value is a thruster-file key: the key's range and reason, the same rule either way."""
    f = field(path)
    return opt.option(None, f"{help} (default from the thruster file)", unit=f.unit, low=f.low, high=f.high,
                      low_open=f.low_open, why=f.doc, parse=flag_type(path))


@dataclasses.dataclass(frozen=True)
class FuelJob:
    """The options of ``scripts/fuel.py`` and ``run``."""

    case: tuple | None = opt.option(None, "packaged case name or number, or a case file; repeat for several; 'all' = 1 "
                                    "and 2 (default all)", kind="text", nargs="append", distinct=True)
    plan: Path | None = opt.option(None, "route B's plan file (one --case only; default: the shipped plan of the case or "
                                   "its variant)", kind="in_file")
    thrusters: Path | None = opt.option(None, "thruster TOML overriding mjdetumble/model/data/thrusters.toml (same keys, "
                                        "any subset; docs/inputs.md)", kind="in_file")
    max_torque: float | None = _schema_option("pair.max_torque", "override every pair's maximum torque")
    threshold: float | None = _schema_option("stop.rate_threshold_deg_s", "stop when the base rate is below this")
    routes: str = opt.option(",".join(F.ROUTES), f"comma-separated subset of {','.join(F.ROUTES)}", kind="text",
                             parse=_routes)
    maneuver: str = opt.option("track", "route B's maneuver: track = run it in MuJoCo with the computed-torque tracker; "
                               "planned = start MuJoCo at the plan's final state (fast preview)", kind="choice",
                               choices=("track", "planned"))
    out: Path = opt.option(Path("out/fuel"), "output folder, replaced whole at the end", kind="out_dir")
    json: Path | None = opt.option(None, "results file (default <out>/fuel.json)", kind="out_file")
    quiet: bool = opt.option(False, "no progress lines", kind="bool")


OPTIONS = FuelJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/fuel.py``: parse, refuse flags that cannot apply together, run."""
    ap = opt.parser(FuelJob, description)
    args = ap.parse_args(argv)
    for conflict in option_conflicts(case=args.case, plan=args.plan, routes=args.routes):
        ap.error(conflict)
    return run(**vars(args))


def run(**options) -> int:
    """Run the fuel study of the cases and write its files (the options of ``scripts/fuel.py``).

    Args:
        **options: ``FuelJob``'s fields (docs/inputs.md, "Command-line options"); ``case`` may also be one string.

    Returns:
        0 on success, 2 on a usage or input error (the message on stderr).
    """
    if isinstance(options.get("case"), str):
        options = {**options, "case": (options["case"],)}
    try:
        o = opt.from_kwargs(FuelJob, options)
        maneuver, quiet = o.maneuver, o.quiet
        cases, route_list, model, config, the_plan, out, json_path = _inputs(
            o.case, o.plan, o.thrusters, o.max_torque, o.threshold, o.routes, maneuver, o.out, o.json)
    except (CaseError, PlanError, F.FuelConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _print_thrusters(config)
    wall0 = time.perf_counter()
    try:
        with out.staged() as stage:
            results = _study_all(cases, model=model, config=config, plan=the_plan, routes=route_list, maneuver=maneuver,
                                 quiet=quiet)
            summary = F.summary_text(results, config)
            print(summary)
            names = _write(results, summary, folder=stage.path)
            total = time.perf_counter() - wall0
            doc = F.document(results, model=model, config=config, maneuver=maneuver, routes=route_list, wall_s=total)
            stage.write_json(json_path, doc)
    except (PlanError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wall {total:.1f} s")
    print("wrote " + ", ".join(str(p) for p in [json_path] + [out.path / n for n in names]))
    return 0
