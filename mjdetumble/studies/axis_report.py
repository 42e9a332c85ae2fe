"""The axis search run end to end (issue 9): its stages, the ranking rule, the report files, and writing a candidate.

``reconstruct`` runs the stages of ``mjdetumble.planning.axis_search`` (pair the arms, derive
Arm-beta's grasp, keep the plausible grasps, measure, sample trajectories in ``SAMPLE_BOX``,
rank by ``rank_candidates``, plan the best few) and writes ``<out>.json`` and ``<out>.md``;
``apply_candidate`` writes a ranked candidate's axes and grasp into the model TOML.
scripts/reconstruct.py is its command line.
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
from pathlib import Path
from typing import Callable

import numpy as np

from mjdetumble.model.cases import Case, load_case
from mjdetumble.model.params import JOINT_NAMES, Model, load_model
from mjdetumble.planning import axis_search as A
from mjdetumble.planning.problem import PlanProblem, plan
from mjdetumble.planning.trajectory import N_VARS
from mjdetumble.util.atomic import atomic_write_json, atomic_write_text

SAMPLE_BOX = (5.0, 1.5)  # half-widths of the sampled decision vectors: |a6|, |a7| (16 values); |P(1)| (8 values), rad
HYPOTHESES = (
    "signed link-frame axes, consecutive axes perpendicular (24,576 per arm), Arm-beta independent; "
    "Arm-alpha grasp fixed (Table 1 point, Rx(pi)); Arm-beta grasp derived at the paper's Case-1 angles"
)


def sample_decisions(rng: np.random.Generator, samples: int) -> np.ndarray:
    """(samples, 24) decision vectors for the regularity test: x = 0, then uniform in ``SAMPLE_BOX``."""
    a, p = SAMPLE_BOX
    rand = np.concatenate([rng.uniform(-a, a, (samples - 1, 16)), rng.uniform(-p, p, (samples - 1, 8))], 1)
    return np.concatenate([np.zeros((1, N_VARS)), rand])


def rank_candidates(cand: A.Candidates) -> tuple[np.ndarray, np.ndarray]:
    """The ranking rule: (order, best first; (P,) closeness to the paper's printed rates).

    Both cases must be feasible: rank by the weaker case's regular fraction, then the sum of both,
    then the cost J0 at t0 (both cases), then the mean relative distance of the remaining and target
    rates from the paper's.
    """
    closeness = (cand.rate_err["case1"] + cand.rate_err["case2"] + cand.target_err["case1"] + cand.target_err["case2"]) / 4
    feas = cand.regular["case1"] + cand.regular["case2"]
    j0 = np.nan_to_num(cand.j0["case1"] + cand.j0["case2"], nan=9.0)
    both = np.minimum(cand.regular["case1"], cand.regular["case2"])
    return np.lexsort((closeness, j0, -np.round(feas, 6), -np.round(both, 6))), closeness


def ranking_rows(cand: A.Candidates, order: np.ndarray, closeness: np.ndarray) -> list[dict]:
    """One report row per candidate, in ranking order."""
    rows = []
    for rank, i in enumerate(order):
        row = {
            "rank": rank,
            "axes_alpha": A.axes_label(cand.axes_idx[i, :7]),
            "axes_beta": A.axes_label(cand.axes_idx[i, 7:]),
            "axes_idx": cand.axes_idx[i].tolist(),
            "grasp_beta": cand.grasp_beta[i].tolist(),
            "grasp_beta_quat": cand.grasp_beta_quat[i].tolist(),
            "face_offset_m": float(cand.face_offset[i]),
            "approach_deg": float(cand.approach_deg[i]),
        }
        for c in ("case1", "case2"):
            row[f"cond_{c}"] = float(cand.cond[c][i])
        for c in ("case1", "case2"):
            row[f"regular_{c}"] = float(cand.regular[c][i])
        for key, field in (("rate_err", cand.rate_err), ("target_err", cand.target_err)):
            for c in ("case1", "case2"):
                row[f"{key}_{c}"] = float(field[c][i])
        row["closeness"] = float(closeness[i])
        for c in ("case1", "case2"):
            row[f"j0_{c}"] = float(cand.j0[c][i])
        for c in ("case1", "case2"):
            row[f"remaining_rate_{c}"] = cand.remaining_rate[c][i].tolist()
        rows.append(row)
    return rows


def _best_rate_fit(base: Model, cand: A.Candidates, hyp: np.ndarray, cases, thp) -> dict:
    """The best rate-fitting pair, plausible or not, for the record."""
    rsub = cand.subset(np.flatnonzero(hyp == 1))
    for c in cases:
        A.measure_paper_values(base, rsub, c, thp)
    k = int(np.nanargmin(rsub.rate_err["case1"] + rsub.rate_err["case2"]))
    return {
        "axes_alpha": A.axes_label(rsub.axes_idx[k, :7]),
        "axes_beta": A.axes_label(rsub.axes_idx[k, 7:]),
        "rate_err_case1": float(rsub.rate_err["case1"][k]),
        "rate_err_case2": float(rsub.rate_err["case2"][k]),
        "cond_case1": float(rsub.cond["case1"][k]),
        "cond_case2": float(rsub.cond["case2"][k]),
        "grasp_beta": rsub.grasp_beta[k].round(3).tolist(),
        "approach_deg": float(rsub.approach_deg[k]),
        "face_offset_m": float(rsub.face_offset[k]),
    }


def search_cases() -> tuple[Case, Case, np.ndarray]:
    """(Case 1, Case 2 at Case 1's configuration, the paper's Case-1 angles (14,) rad)."""
    c1 = load_case(1)
    thp = A.paper_configuration(c1)
    # Case 2 keeps Case 1's configuration: its selected angles are the paper's Case-1 angles
    c2 = load_case(2)
    return c1, dataclasses.replace(c2, selected_angle=thp[c2.selected], remaining_guess=thp[c2.remaining]), thp


def _candidates(base, thp, cases, *, pairs, rate_fit, face_tol, approach_deg, t0, echo):
    """Stage 1: the paired, plausible, distinct candidates, measured at the paper's values; and the counts."""
    pair_idx, _ = A.pair_arms(base, thp, max_pairs=pairs)
    hyp = np.zeros(len(pair_idx), int)
    if rate_fit:
        rf = A.rate_fit_pairs(cases[0], top=rate_fit)
        pair_idx = np.concatenate([pair_idx, rf])
        hyp = np.concatenate([hyp, np.ones(len(rf), int)])
    cand = A.derive_grasps(base, pair_idx, thp)
    plaus = (cand.face_offset <= face_tol) & cand.face_inside & (cand.approach_deg <= approach_deg)
    echo(
        f"[1] {int((hyp == 0).sum())} k-d tree arm pairs + {int((hyp == 1).sum())} rate-fit pairs; "
        f"{int(plaus.sum())} with a plausible Arm-beta grasp ({int(plaus[hyp == 1].sum())} of them rate-fit) "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    rf_best = _best_rate_fit(base, cand, hyp, cases, thp) if rate_fit else None
    cand = cand.subset(np.flatnonzero(plaus))
    _, uniq = np.unique(cand.axes_idx, axis=0, return_index=True)  # duplicates (same axes, different pairing) removed
    cand = cand.subset(np.sort(uniq))
    for c in cases:
        A.measure_paper_values(base, cand, c, thp)
    return cand, rf_best, {"n_pairs": int(len(pair_idx)), "n_plausible": int(plaus.sum())}


def _plan_best(rows, cand, order, base, cases, *, seed, plan_iter, echo) -> None:
    """Stage 3 (d): plan both cases on the given rows' candidates with Gauss-Newton (in place)."""
    for row in rows:
        m = cand.model(base, order[row["rank"]])
        for c in cases:
            tp = time.perf_counter()
            try:
                p = plan(PlanProblem(m, c), method="gn", seed=seed, max_iter=plan_iter)
                row[f"plan_J_{c.name}"], row[f"plan_s_{c.name}"] = p.cost, p.wall_s
            except Exception as exc:  # a candidate may make a case's initial state singular
                row[f"plan_J_{c.name}"], row[f"plan_s_{c.name}"] = None, time.perf_counter() - tp
                row[f"plan_error_{c.name}"] = str(exc)
            echo(f"[3] rank {row['rank']}: {c.name} J = {row[f'plan_J_{c.name}']} ({time.perf_counter() - tp:.0f} s)")


def reconstruct(
    *,
    out: str | Path = Path("docs/reconstruct"),
    pairs: int = 6000,
    samples: int = 8,
    plan_top: int = 6,
    plan_iter: int = 80,
    face_tol: float = 0.10,
    approach_deg: float = 25.0,
    rate_fit: int = 40,
    seed: int = 0,
    echo: Callable[[str], None] = lambda s: print(s, flush=True),
    **settings,
) -> dict:
    """Run the axis search and write ``<out>.json`` and ``<out>.md`` (see scripts/reconstruct.py for the options).

    Args:
        out: output stem.
        pairs: arm pairs kept by the k-d tree stage.
        samples: sampled trajectories per case for the regularity test.
        plan_top: candidates planned in stage (d).
        plan_iter: Gauss-Newton iterations per planning attempt.
        face_tol: largest grasp point distance from the -z face plane, m.
        approach_deg: largest angle of B15 to the face normal, deg.
        rate_fit: also pair the N best rate-fitting assignments of each arm (0: off).
        seed: seed of the sampled trajectories and the planner.
        echo: progress output.
        **settings: further settings recorded in the report (e.g. the command line's).

    Returns:
        The report (as written to ``<out>.json``).
    """
    out = Path(out)
    options = {"pairs": pairs, "samples": samples, "plan_top": plan_top, "plan_iter": plan_iter}
    options |= {"face_tol": face_tol, "approach_deg": approach_deg, "rate_fit": rate_fit, "seed": seed}
    t0 = time.perf_counter()
    base = load_model()
    c1, c2, thp = search_cases()
    cases = (c1, c2)
    cand, rf_best, counts = _candidates(
        base, thp, cases, pairs=pairs, rate_fit=rate_fit, face_tol=face_tol, approach_deg=approach_deg, t0=t0, echo=echo
    )
    xs = sample_decisions(np.random.default_rng(seed), samples)
    for c in cases:
        tc = time.perf_counter()

        def progress(i, n, c=c, tc=tc):
            echo(f"[2] {c.name}: regularity {i}/{n} candidates ({time.perf_counter() - tc:.0f} s)")

        A.regular_fraction(base, cand, c, thp, xs, progress=progress)
    order, closeness = rank_candidates(cand)
    rows = ranking_rows(cand, order, closeness)
    echo(f"[2] {len(rows)} candidates ranked ({time.perf_counter() - t0:.0f} s)")
    _plan_best(rows[:plan_top], cand, order, base, cases, seed=seed, plan_iter=plan_iter, echo=echo)
    wall = time.perf_counter() - t0
    report = {
        "hypotheses": HYPOTHESES,
        "settings": {"out": str(out)} | options | settings,
        **counts,
        "n_ranked": len(rows),
        "wall_s": wall,
        "best_rate_fit": rf_best,
        "ranking": rows,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out.with_suffix(".json"), report)
    atomic_write_text(out.with_suffix(".md"), report_markdown(report, plan_top))
    echo(f"wrote {out.with_suffix('.json')} and .md in {wall:.0f} s")
    return report


def report_markdown(rep: dict, top: int) -> str:
    """The report as markdown: the first ``max(top, 20)`` rows of the ranking, and the best rate-fitting pair."""
    lines = [
        "# Axis search results (generated by scripts/reconstruct.py; do not edit)",
        "",
        f"{rep['n_pairs']} arm pairs from the k-d tree, {rep['n_plausible']} with a plausible Arm-beta grasp, "
        f"{rep['n_ranked']} distinct candidates ranked; run time {rep['wall_s']:.0f} s.",
        "",
        "Columns: `reg1`/`reg2` fraction of sampled trajectories of Case 1 / Case 2 that stay regular; "
        "`cond` closure-block condition at t0; `J0` the uniaxial cost if the system locked at t0; "
        "`rate err` relative distance of the derived remaining rates from the paper's; "
        "`tgt err` the same for the target's angular velocity; `J` best J of the Gauss-Newton planner "
        "(stage d, best candidates only).",
        "",
        "| rank | Arm-α axes | Arm-β axes | reg1 | reg2 | cond1 | cond2 | J0 1 | J0 2 | rate err 1 | rate err 2 "
        "| tgt err 1 | tgt err 2 | J case1 | J case2 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def fmt(v):
        return "-" if v is None else f"{v:.1e}"

    for r in rep["ranking"][: max(top, 20)]:
        lines.append(
            f"| {r['rank']} | {r['axes_alpha']} | {r['axes_beta']} | {r['regular_case1']:.2f} | {r['regular_case2']:.2f} | "
            f"{r['cond_case1']:.3f} | {r['cond_case2']:.3f} | {r['j0_case1']:.3f} | {r['j0_case2']:.3f} | "
            f"{r['rate_err_case1']:.2f} | {r['rate_err_case2']:.2f} | "
            f"{r['target_err_case1']:.2f} | {r['target_err_case2']:.2f} | "
            f"{fmt(r.get('plan_J_case1'))} | {fmt(r.get('plan_J_case2'))} |"
        )
    rf = rep.get("best_rate_fit")
    if rf:
        lines += [
            "",
            f"Best pair by the paper's printed rates alone (not necessarily plausible): Arm-α {rf['axes_alpha']}, "
            f"Arm-β {rf['axes_beta']}: rate errors {rf['rate_err_case1']:.2f} / {rf['rate_err_case2']:.2f}, "
            f"closure-block condition {rf['cond_case1']:.3f} / {rf['cond_case2']:.3f}, derived Arm-β grasp "
            f"{[round(v, 3) for v in rf['grasp_beta']]} m ({rf['face_offset_m']:.2f} m off the -z face plane, "
            f"{rf['approach_deg']:.0f} deg from its normal).",
        ]
    lines.append("")
    lines.append("Joint order: Arm-α " + ", ".join(JOINT_NAMES[:7]) + "; Arm-β " + ", ".join(JOINT_NAMES[7:]) + ".")
    return "\n".join(lines) + "\n"


def apply_candidate(report: str | Path, rank: int, model_file: str | Path) -> str:
    """Write a ranked candidate's axes and derived Arm-beta grasp into the model TOML (in place, atomically).

    Args:
        report: the search's JSON report.
        rank: the candidate's rank.
        model_file: the model TOML to rewrite.

    Returns:
        A sentence saying what was applied.

    Raises:
        ValueError: no such rank, or the model file lacks a unique line to rewrite.
    """
    report, model_file = Path(report), Path(model_file)
    rows = json.loads(report.read_text())["ranking"]
    row = next((r for r in rows if r["rank"] == rank), None)
    if row is None:
        raise ValueError(f"rank {rank} is not in {report}")
    text = model_file.read_text()
    for j, name in enumerate(JOINT_NAMES):
        ax = A.AX6[row["axes_idx"][j]]
        text, n = re.subn(rf"^{name} = \[[^\]]*\].*$", f"{name} = {[float(v) for v in ax]}", text, flags=re.M)
        if n != 1:
            raise ValueError(f"{model_file}: no unique line for {name}")
    src = f"# [choice] derived by scripts/reconstruct.py (rank {rank}, {report.name}): B15's end at the paper's Case-1 angles"
    text, n1 = re.subn(r"^beta = \[[^\]]*\].*$", f"beta = {row['grasp_beta']}  {src}", text, flags=re.M)
    q = [float(v) for v in row["grasp_beta_quat"]]
    text, n2 = re.subn(r"^beta_quat = \[[^\]]*\].*$", f"beta_quat = {q}  {src}", text, flags=re.M)
    if n1 != 1 or n2 != 1:
        raise ValueError(f"{model_file}: no unique [grasp] beta / beta_quat line")
    atomic_write_text(model_file, text)
    return f"applied rank {rank} ({row['axes_alpha']} | {row['axes_beta']}) to {model_file}; now run scripts/make_model.py"
