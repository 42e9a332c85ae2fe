"""The reproduction run's fixed settings: modes, budgets, tolerances and the figures the report shows."""

from __future__ import annotations

FORMAT = "mjdetumble-reproduction/1"  # the summary's format tag
MODES = ("quick", "full")
PAPER_INERTIA_ERRORS = (0.01, 0.03)  # paper section 4.3: "1%" and "up to 3%" random error of the inertia parameters
PSO_CASE2_MAX_ITER = 300  # PSO iteration budget of Case 2 in the full run (plan.py's default for pso)
TRIALS = {"quick": 2, "full": 20}  # robustness trials per error level
COAST = {"quick": 5.0, "full": 60.0}  # (seconds) simulated after tf with the joints locked
# Beyond the paper: the closed loop (identify the inertia, re-plan at 20 s) on the robustness study's plants
# (docs/replanning.md); its error levels and trials per level
REPLAN_ERRORS = {"quick": (0.03,), "full": (0.03,)}
REPLAN_TRIALS = {"quick": 2, "full": 20}
SEED = 0  # every seeded step uses this seed

# Tolerance classes of the summary's numbers (relative, absolute), by top-level section of "results".
# "analytic": numpy only (initial states, planning with fixed seeds); "simulation": MuJoCo runs and the
# analytic model integrated beside them. Both are deterministic on one machine with the same library
# versions (MuJoCo, numpy/BLAS): two --quick runs agree bit for bit there. The tolerances only leave
# room for the last bits of roundoff (e.g. another BLAS thread split); anything larger is a real change.
TOLERANCES: dict[str, tuple[float, float]] = {"analytic": (1e-9, 1e-15), "simulation": (1e-6, 1e-12)}
SECTION_CLASS = {"initial": "analytic", "plan": "analytic", "track": "simulation", "robustness": "simulation",
                 "replan": "simulation", "fuel": "simulation", "crossval": "simulation"}

# Copied into docs/figures/reproduction/ from the full run: (file, step, file in the step folder).
FIGURES: tuple[tuple[str, str, str], ...] = (
    ("fig04_case1_joints.png", "plan_case1_gn", "plan_joints.png"),
    ("fig05_case1_omega_s.png", "track_case1", "fig5_omega_s.png"),
    ("fig06_case1_torques.png", "track_case1", "fig6_torques.png"),
    ("fig07_case1_omega_error.png", "track_case1", "fig7_omega_error.png"),
    ("fig08_case2_omega_s.png", "track_case2", "fig5_omega_s.png"),
    ("fig09_case2_omega_error.png", "track_case2", "fig7_omega_error.png"),
    ("case2_joints.png", "plan_case2_gn", "plan_joints.png"),
    ("case2_torques.png", "track_case2", "fig6_torques.png"),
    ("case1_pso_history.png", "plan_case1_pso", "plan_history.png"),
    ("case2_pso_history.png", "plan_case2_pso", "plan_history.png"),
    ("case1_gn_history.png", "plan_case1_gn", "plan_history.png"),
    ("case2_gn_history.png", "plan_case2_gn", "plan_history.png"),
    ("case1_transverse_fraction.png", "robustness_case1", "transverse_fraction.png"),
    ("case2_transverse_fraction.png", "robustness_case2", "transverse_fraction.png"),
    ("fuel_case1.png", "fuel_case1", "fuel_case1.png"),
    ("fuel_case2.png", "fuel_case2", "fuel_case2.png"),
    ("crossval.png", "crossval", "crossval.png"),
)
# Drawn from the robustness steps' histories (the paper's Fig. 10 is Case 1 and Fig. 11 Case 2, each with
# both error levels; the robustness job's own figure titles go by level): (file, step, paper figure, level).
ROBUSTNESS_FIGURES: tuple[tuple[str, str, str, float], ...] = tuple(
    (f"fig{n}_case{c}_{100 * e:g}pct.png", f"robustness_case{c}", f"Fig. {n}", e)
    for c, n in ((1, 10), (2, 11)) for e in PAPER_INERTIA_ERRORS
)
FIGURE_DIR = "figures/reproduction"  # below the docs folder


class ReproduceError(RuntimeError):
    """A run that cannot start: unknown mode, bad jobs count, a step list with a missing dependency."""
