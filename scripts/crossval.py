"""Cross-validate the analytic closed-chain model against MuJoCo; write a JSON report and a figure.

Static comparison at random closure-consistent states (energy, momenta, reduced mass matrix),
a torque-law run from the case's initial state in both simulators (joint angles, base attitude,
momentum drift, closure conditioning), and the open-loop version of it with the analytic model's
own sensitivity. See docs/crossval.md.

Example:
    python scripts/crossval.py --json out/crossval/report.json --out out/crossval
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.crossval import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
