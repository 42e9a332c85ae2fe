"""Monte Carlo robustness of a detumbling plan to inertia errors in the plant (paper section 4.3, Fig. 10-11).

For every error level, N plants whose masses and principal moments are each scaled by an
independent uniform factor in [1 - e, 1 + e] (trial k of level e is always the same plant for the
same --seed, whatever N or the workers), each tracking the NOMINAL plan with the NOMINAL
computed-torque controller, the joints locked at tf, then coasting. Trials run on a local process
pool (--workers, default: the cores) or on a Dask distributed cluster (--scheduler; pip install
-e '.[cluster]'), with identical results. Also computes the first-order worst case over every draw
(the bound; --no-bound skips its 65 rollouts). Writes into the output folder (atomically):

    robustness.json          per trial: drawn errors, transverse fraction (end, tf, coast envelope,
                             first-order prediction), final omega_s, tracking error, status/message;
                             per level: median / p95 / max; the bound
    histories.npz            per trial: t and omega_s (the plant's principal axes at tf)
    omega_s_<e>pct.png       base angular velocity in the principal axes, one curve per trial (Fig. 10/11)
    transverse_fraction.png  final transverse fraction per level, with the bound

Examples:
    python scripts/robustness.py --case 1 --error 0.01 0.03 --trials 20 --seed 0
    python scripts/robustness.py --case 1 --error 0.03 --trials 100 --scheduler tcp://10.0.0.5:8786
    python scripts/robustness.py --error 0.03 --trials 4 --until 5 --no-bound --out out/preview
    python scripts/robustness.py --case 1 --error 0.01 0.03 0.1 --trials 20 --replan    # closed loop (issue 19)
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from mjdetumble.studies.jobs.robustness import main  # noqa: E402
from mjdetumble.util.outputs import run_main  # noqa: E402

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
