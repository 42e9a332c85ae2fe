"""Track a detumbling plan in MuJoCo: computed-torque control of the selected joints, lock at tf, coast.

Runs the case's plan (the shipped one unless --plan is given) on the MuJoCo plant through its
motor actuators, with the paper's computed-torque law on the nominal analytic model (or a PD servo
baseline), locks the joints at tf and lets the system coast. Writes into the output folder:

    metrics.json          tracking error, final spin in the plant's principal axes, torques, welds, momentum
    fig5_omega_s.png      base angular velocity in the final principal axes, planned (curves) vs tracked (points)
    fig6_torques.png      torques of the controlled joints
    fig7_omega_error.png  tracked minus planned base angular velocity
    joint_error.png       joint tracking error
    history.npz           the sampled histories
    track.mp4, still.png  with --render: a captioned time-lapse (MUJOCO_GL=egl) and its frame at tf

Examples:
    python scripts/track.py --case 1 --render --out out/case1
    python scripts/track.py --case 2 --plan out/plans/case2_gn.json
    python scripts/track.py --case 1 --inertia-error 0.03 --seed 2 --out out/case1_err3
    python scripts/track.py --case 1 --mode pd --out out/case1_pd
    python scripts/track.py --case 1 --inertia-error 0.03 --seed 2 --replan --replan-at 20   # closed loop (issue 19)
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from mjdetumble.studies.jobs.track import main  # noqa: E402
from mjdetumble.util.outputs import run_main  # noqa: E402

if __name__ == "__main__":
    sys.exit(run_main(lambda: main(description=__doc__)))
