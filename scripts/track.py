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

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from mjdetumble.model.cases import add_case_arguments  # noqa: E402
from mjdetumble.studies import tracking  # noqa: E402
from mjdetumble.studies.jobs.replan import add_replan_arguments  # noqa: E402
from mjdetumble.studies.jobs.run_checks import below_one, parse_given, refuse_given  # noqa: E402
from mjdetumble.studies.jobs.track import run, size_flag  # noqa: E402
from mjdetumble.util import flags  # noqa: E402
from mjdetumble.util.outputs import run_main  # noqa: E402

_RENDER_ONLY = ("camera", "shadows", "size", "fps", "clip_seconds")


def _parser() -> argparse.ArgumentParser:
    d = tracking.TrackOptions()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add = ap.add_argument
    add_case_arguments(ap, file_help="a case TOML file instead of a packaged case (needs --plan)")
    add("--plan", type=flags.input_file,
        help="plan file (default: the plan shipped for the case, mjdetumble/planning/plans/<case>.json)")
    add("--out", type=flags.output_dir, help="output folder (default out/<case>)")
    add("--json", type=flags.output_file, help="metrics file (default <out>/metrics.json)")
    add("--render", action="store_true", help="also render a captioned time-lapse MP4 and a still (MUJOCO_GL=egl)")
    add("--video", type=flags.output_file, help="MP4 path (default <out>/track.mp4; implies --render)")
    add("--coast", type=flags.nonnegative_float, default=d.coast,
        help=f"seconds simulated after tf, joints locked (default {d.coast:g})")
    add("--coast-dt", type=flags.positive_float, default=d.coast_dt,
        help=f"longest plant timestep of the locked coast, s (default {d.coast_dt:g}; {tracking.PAPER_COAST_DT:g}: the plant's "
             "own, as the reproduction runs; --mode pd always coasts at the plant's own; docs/tracking.md, 'The coast step')")
    add("--inertia-error", type=below_one, default=0.0,
        help="perturb the PLANT's masses and inertias by up to this relative error in [0, 1), e.g. 0.03; "
             "planner and controller keep the nominal model (default 0)")
    add("--seed", type=flags.seed, default=0, help="seed of the inertia perturbation, >= 0 (needs --inertia-error; default 0)")
    add("--mode", choices=tracking.MODES, default=d.mode,
        help="computed_torque: the paper's law (default); pd: MuJoCo position servos, gains x joint inertia, no model")
    add("--control-dt", type=flags.positive_float, default=d.control_dt,
        help=f"control period of the maneuver, s (default {d.control_dt:g})")
    add("--lock-control-dt", type=flags.positive_float, default=d.lock_control_dt,
        help=f"control period of the lock after tf, s (default {d.lock_control_dt:g})")
    add("--hold", choices=("predictive", "zoh"), default=d.hold,
        help="torque held between updates: predictive (extrapolated to mid-period, default) or zoh (as computed)")
    add("--until", type=flags.positive_float, help="stop the simulation at this time, s (a preview; metrics cover what ran)")
    add("--camera", default="overview", help="camera for --render: overview, side or top (default overview)")
    add("--shadows", action="store_true", help="render shadows (about 3x slower per frame on CPU)")
    add("--size", type=size_flag, default="640x480", help="video frame size WxH, pixels, at most 1280x720 (default 640x480)")
    add("--fps", type=flags.positive_float, default=30.0, help="video frames per second (default 30)")
    add("--clip-seconds", type=flags.positive_float, default=12.0, help="about how long the time-lapse lasts, s (default 12)")
    add("--quiet", action="store_true", help="no progress lines")
    add_replan_arguments(ap, sweep=False)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    args, given = parse_given(ap, argv)
    rendering = args.render or args.video is not None
    refuse_given(ap, given, _RENDER_ONLY, allowed=rendering, why="render options, given without --render or --video")
    refuse_given(ap, given, ("hold",), allowed=args.mode == "computed_torque",
                 why="for --mode computed_torque only (the pd servos act inside every physics step)")
    refuse_given(ap, given, ("seed",), allowed=args.inertia_error > 0,
                 why="the seed of the plant's inertia perturbation, given without --inertia-error > 0")
    refuse_given(ap, given, ("replan_at", "id_window", "sensor_noise"), allowed=args.replan,
                 why="options of the closed loop, given without --replan")
    refuse_given(ap, given, ("render", "video", "mode"), allowed=not args.replan,
                 why="--replan runs the computed-torque tracker without figures or video")
    return run(**vars(args))


if __name__ == "__main__":
    sys.exit(run_main(main))
