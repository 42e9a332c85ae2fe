"""Measure the propellant of post-capture stabilization: lock at capture (route A) vs after the planned maneuver (route B).

For each case, in MuJoCo (the welded closed-chain plant with thruster pairs on the base and every
joint lockable) and on a rigid-body reference (numpy, Euler's equations):

    A_rate        joints locked at capture, rate damping with saturation, three-axis set
    A_momentum    joints locked at capture, momentum dumping (torque against H), three-axis set
    B_pair        the planned maneuver (joint motors, no propellant), joints locked at tf, the uniaxial
                  spin stopped by a pair aligned with p1 (maximum principal axis, fixed in the base)
    B_three_axis  the same with the three-axis set producing torque along p1

and the lower bound |H| / (lever_arm Isp g0). Route B uses the case's shipped plan (or --plan).
Thrusters and stop rule: mjdetumble/model/data/thrusters.toml (docs/fuel.md).

Writes into the output folder (default out/fuel):
    fuel.json             per case: propellant_kg per route, saving_percent, lower_bound_kg, ratios, every route's numbers
    fuel_table.txt        the printed table
    fuel_<case>.png       propellant used over time per route
    fuel_propellant.png   all cases side by side
    fuel_history.npz      the sampled propellant and rate histories

Examples:
    python scripts/fuel.py                         # Case 1 and Case 2, about 2-4 min
    python scripts/fuel.py --case 1 --json out/fuel1.json
    python scripts/fuel.py --case 2 --maneuver planned --max-torque 17
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from mjdetumble.studies.jobs.fuel import main  # noqa: E402
from mjdetumble.util.outputs import run_main  # noqa: E402

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
