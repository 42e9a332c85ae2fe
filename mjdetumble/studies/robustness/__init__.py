"""Robustness to plant inertia errors (paper section 4.3): seeded Monte Carlo trials, local or on a Dask cluster.

A trial is a pure function of (case, plan, error level, trial seed) (``run_trial``): the plant's masses
and principal moments are perturbed by up to the error level (``params.perturb_inertia``), the NOMINAL
plan is tracked by the NOMINAL controller (``tracking.prepare`` / ``tracking.run``), the joints lock at
tf and the system coasts. The plant of trial k at level e is drawn from

    plant_seed = SeedSequence(seed, spawn_key=(round(e * 1e6), k)).generate_state(1, uint64)[0]

so it does not depend on the number of trials, the other levels or where the trial runs, and
``scripts/track.py --inertia-error e --seed <plant_seed>`` reproduces it alone.

``Runner`` runs trials in this process, on a local process pool or on a Dask distributed cluster
(the optional ``cluster`` extra); ``sweep`` maps the trials of every level over it and aggregates
(``summarize``). ``inertia_sensitivity`` linearizes the uniaxial residual at tf in the 64 inertia
parameters with the first-order (closure + momentum) rollout; ``Sensitivity.bound`` turns that into
the worst case over every draw of a level and every phase of the coast (docs/robustness.md).

The parts: ``draws`` (levels, seeds, drawn errors), ``bound`` (the first-order bound), ``trial``
(one trial), ``runner`` (where tasks run), ``sweep`` (the sweep and the benchmark), ``summary``
(per-level statistics) and ``report`` (the result's figures and printed table).
"""

from mjdetumble.studies.robustness.bound import (
    N_PARAMS,
    PARAM_NAMES,
    Sensitivity,
    coast_envelope,
    inertia_sensitivity,
    linear_worst_case,
    perturb_parameter,
    predicted_residual,
)
from mjdetumble.studies.robustness.draws import RobustnessError, check_levels, drawn_errors, level_id, trial_seed
from mjdetumble.studies.robustness.report import print_summary, result_figures
from mjdetumble.studies.robustness.runner import BACKENDS, Runner, environment
from mjdetumble.studies.robustness.summary import comparable, summarize
from mjdetumble.studies.robustness.sweep import FORMAT, Sweep, benchmark, history_key, sweep, sweep_journal
from mjdetumble.studies.robustness.trial import TrialSpec, empty_record, run_spec, run_trial

__all__ = [
    "FORMAT", "N_PARAMS", "PARAM_NAMES", "BACKENDS", "RobustnessError", "trial_seed", "drawn_errors", "check_levels",
    "coast_envelope", "predicted_residual", "perturb_parameter", "linear_worst_case", "Sensitivity", "inertia_sensitivity",
    "run_trial", "TrialSpec", "run_spec", "environment", "Runner", "summarize", "Sweep", "history_key",
    "sweep", "sweep_journal", "comparable", "benchmark", "level_id", "empty_record", "result_figures", "print_summary",
]
