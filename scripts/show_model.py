"""Solve a case's closure-consistent initial state, print it beside the paper's values, render a still.

Example:
    python scripts/show_model.py --case 1 --out out/case1
"""

from __future__ import annotations

import sys

from mjdetumble.studies.jobs.show_model import main
from mjdetumble.util.outputs import run_main

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
