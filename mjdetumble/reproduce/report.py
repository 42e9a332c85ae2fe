"""The report ``docs/reproduction.md``, rendered from the full and quick summaries only.

Every number in it comes from the run that wrote the summaries; every word from the templates and
data files beside this module (``report_page.md``, ``report_full.md``, ``report_quick.md``,
``report.toml``, and ``paper.toml`` for the main table).
"""

from __future__ import annotations

from mjdetumble.reproduce.config import COAST, TOLERANCES, TRIALS
from mjdetumble.reproduce.paper_rows import paper_rows
from mjdetumble.reproduce.summary import CROSSVAL_KEYS
from mjdetumble.reproduce.text import Value, command, data, duration, fmt, images, status_note, table, template


def display_leaves(obj, prefix=()):
    """(path, text) of every value in nested dicts and lists; a list of scalars is one value, floats in full (``repr``)."""

    def show(v):
        return repr(v) if isinstance(v, float) else str(v)

    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from display_leaves(v, (*prefix, str(k)))
    elif isinstance(obj, (list, tuple)) and all(not isinstance(v, (dict, list, tuple)) for v in obj):
        yield prefix, "[" + ", ".join(show(v) for v in obj) + "]"
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            yield from display_leaves(v, (*prefix, str(i)))
    else:
        yield prefix, show(obj)


def _fuel_rows(S: dict) -> list[str]:
    F, text = S["results"].get("fuel", {}), data("report.toml")
    if not F:
        return [text["fuel"]["not_run"].format(note=status_note(S, "fuel_case1"))]
    routes = sorted({r for f in F.values() for r in f["propellant_kg"]})
    heads = text["tables"]
    columns = [*heads["fuel_before"], *(heads["fuel_route"].format(route=r) for r in routes), *heads["fuel_after"]]
    rows = []
    for c, f in F.items():
        cells = [text["fuel"]["route_cell"].format(kg=Value(f["propellant_kg"][r]), ratio=Value(f["ratio_to_lower_bound"][r]))
                 if r in f["propellant_kg"] else "-" for r in routes]
        saving = "; ".join(text["fuel"]["saving"].format(pair=k.replace("_vs_", " vs "), percent=f"{v:+.1f}")
                           for k, v in f["saving_percent"].items())
        rows.append([c, fmt(f["H_nms"], 5), fmt(f["lower_bound_kg"], 4), *cells, saving, command(S, "fuel_" + c)])
    return table(columns, rows)


def _plan_rows(S: dict) -> list[str]:
    text = data("report.toml")
    plans = S["results"].get("plan", {})
    rows = [[k, fmt(p["cost"]), fmt(p["goal_reached"]), fmt(p["iterations"]), fmt(p["rollouts"]), fmt(p["wall_s"]),
             fmt(1e3 * p["wall_s"] / max(p["rollouts"], 1)), command(S, "plan_" + k)]
            for k, p in sorted(plans.items())]
    out = table(text["tables"]["plans"], rows)
    for c in ("case1", "case2"):
        gn, pso = plans.get(f"{c}_gn"), plans.get(f"{c}_pso")
        if gn and pso:
            note = "" if pso["goal_reached"] else text["plans"]["pso_missed"]
            out += ["", text["plans"]["speedup"].format(case=c, ratio=fmt(pso["rollouts"] / gn["rollouts"]), note=note)]
    return out


def _replan_rows(S: dict) -> list[str]:
    text, R = data("report.toml"), S["results"].get("replan", {})
    if not R:
        return [text["replan"]["not_run"].format(note=status_note(S, "replan_case1"))]
    rows = []
    for c, r in R.items():
        for e, lv in r["levels"].items():
            f, o = lv["transverse_fraction"], lv["open_loop_predicted_transverse_fraction_tf"]
            rows.append([c, f"{100 * float(e):g} %", f"{lv['ok']}/{lv['ok'] + lv['failed']}",
                         " / ".join(fmt(f[q]) for q in ("median", "p95", "max")), fmt(o["p95"]),
                         fmt(lv["id_locked_inertia_error_tf"]["max"]), fmt(lv["nominal_locked_inertia_error_tf"]["median"]),
                         fmt(lv["replan_wall_s"]), command(S, "replan_" + c)])
    return table(text["tables"]["replan"], rows)


def _crossval_rows(S: dict) -> list[str]:
    text, c = data("report.toml"), S["results"].get("crossval")
    if not c:
        return [text["crossval"]["not_run"].format(note=status_note(S, "crossval"))]
    open_loop = text["crossval"]["open_loop"].format(seconds=fmt(c["open_loop_seconds"])) if c["open_loop_seconds"] else ""
    run = text["crossval"]["run"].format(seconds=fmt(c["seconds"]), open_loop=open_loop, command=command(S, "crossval"),
                                         passed=fmt(c["all_passed"]))
    rows = [[f"`{k}`", fmt(c[k]), fmt(c["bounds"][k])] for k in CROSSVAL_KEYS]
    rows.append(["`closure_sigma_min`", fmt(c["closure_sigma_min"]), "-"])
    return [run, "", *table(text["tables"]["crossval"], rows)]


def timing(S: dict) -> dict:
    """The steps' summed wall time (s), and whether the run was fresh (nothing cached) and complete (nothing failed)."""
    walls = [s["wall_s"] for s in S["steps"].values() if s["wall_s"] is not None]
    return {"sum": float(sum(walls)), "fresh": all(s["status"] in ("done", "skipped") for s in S["steps"].values()),
            "complete": all(s["status"] in ("done", "cached") for s in S["steps"].values())}


def _steps_table(S: dict) -> list[str]:
    rows = []
    for n, s in S["steps"].items():
        status = s["status"] + (f": {s['reason']}" if s["reason"] else "")
        wall = f"{s['wall_s']:.1f}" if s["wall_s"] is not None else "-"
        rows.append([n, s["title"], status, wall, s["finished"] or "-", f"`{s['command']}`"])
    return table(data("report.toml")["tables"]["steps"], rows)


def _time_sentence(S: dict) -> str:
    text = data("report.toml")["time"]
    run, fr, total = S["run"], S.get("fresh_run"), duration(timing(S)["sum"])
    if fr is not None:
        earlier = "" if fr["code_digest"] == S["code_digest"] else text["earlier"].format(digest=fr["code_digest"])
        head = text["fresh"].format(elapsed=duration(fr["elapsed_s"]), jobs=fr["jobs"], cpus=S["machine"]["cpus"],
                                    finished=fr["finished"], earlier=earlier, load_start=fmt(fr["load_average_start"][0]),
                                    load_end=fmt(fr["load_average_end"][0]))
    else:
        head = text["estimate"].format(total=total)
    cached = sum(s["status"] == "cached" for s in S["steps"].values())
    return head + text["this_run"].format(total=total, elapsed=duration(run["elapsed_s"]), cached=cached,
                                          steps=len(S["steps"]), finished=run["finished"])


def _environment(S: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in S["environment"].items())


def quick_section(Q: dict | None) -> str:
    """The report's quick-run section: every number of the ``--quick`` summary, as the honesty test checks it."""
    if Q is None:
        return data("report.toml")["quick_missing"]
    (rel_a, abs_a), (rel_s, abs_s) = TOLERANCES["analytic"], TOLERANCES["simulation"]
    values = [[".".join(path), v] for path, v in display_leaves(Q["results"]) if not path[-1].endswith("wall_s")]
    return template("report_quick.md").format(
        coast=fmt(COAST["quick"]), trials=TRIALS["quick"], crossval_seconds=fmt(Q["results"].get("crossval", {}).get("seconds")),
        code_digest=Q["code_digest"], environment=_environment(Q), time=_time_sentence(Q), rel_analytic=f"{rel_a:g}",
        abs_analytic=f"{abs_a:g}", rel_simulation=f"{rel_s:g}", abs_simulation=f"{abs_s:g}",
        values_table="\n".join(table(data("report.toml")["tables"]["quick"], values)),
        steps_table="\n".join(_steps_table(Q)),
    )


def full_section(S: dict | None) -> str:
    """The report's main part: the paper beside the full run, its figures, what the paper does not report, the steps."""
    text = data("report.toml")
    if S is None:
        return text["full_missing"]
    figures = table(text["tables"]["figures"], [[f["label"], images(S, *f["files"])] for f in text["figure"]])
    return template("report_full.md").format(
        time=_time_sentence(S), code_digest=S["code_digest"], environment=_environment(S),
        paper_table="\n".join(paper_rows(S)), figure_table="\n".join(figures),
        fuel_table="\n".join(_fuel_rows(S)), fuel_figures=images(S, "fuel_case1.png", "fuel_case2.png"),
        plan_table="\n".join(_plan_rows(S)),
        plan_figures=images(S, "case1_pso_history.png", "case2_pso_history.png", "case1_gn_history.png",
                            "case2_gn_history.png"),
        crossval_table="\n".join(_crossval_rows(S)), crossval_figure=images(S, "crossval.png"),
        replan_table="\n".join(_replan_rows(S)),
        steps_table="\n".join(_steps_table(S)),
    )


def render_report(full: dict | None, quick: dict | None) -> str:
    """The whole ``docs/reproduction.md``, from the full and quick summaries only (either may be None)."""
    return template("report_page.md").format(full=full_section(full), quick=quick_section(quick)) + "\n"
