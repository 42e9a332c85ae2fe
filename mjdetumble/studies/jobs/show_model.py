"""Job of scripts/show_model.py: a case's initial state printed beside the paper's, its JSON and a MuJoCo still."""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import CaseError, case_for
from mjdetumble.model.params import load_model
from mjdetumble.sim.mjcf import CAMERAS
from mjdetumble.studies.jobs.options import CaseFlags
from mjdetumble.studies.jobs.run_checks import parse_given, refuse_given
from mjdetumble.util import options as opt
from mjdetumble.util.atomic import atomic_write_json


@dataclasses.dataclass(frozen=True)
class ShowModelJob(CaseFlags):
    """The options of ``scripts/show_model.py`` and ``run``."""

    out: Path = opt.option(Path("out/model"), "output folder", kind="out_dir")
    camera: str = opt.option(CAMERAS[0], "camera of the still", kind="choice", choices=CAMERAS)
    no_render: bool = opt.option(False, "skip the PNG", kind="bool")


OPTIONS = ShowModelJob  # the job's options, declared once (tests/test_options.py walks every job's)


def main(argv: list[str] | None = None, *, description: str | None = None) -> int:
    """``scripts/show_model.py``: parse, refuse flags that cannot apply together, run."""
    ap = opt.parser(ShowModelJob, description)
    args, given = parse_given(ap, argv)
    refuse_given(ap, given, ("camera",), allowed=not args.no_render, why="the PNG's camera, given with --no-render")
    return run(**vars(args))


def run(**options) -> int:
    """Print a case's initial state, write initial_state.json and (unless ``no_render``) a MuJoCo still.

    Args:
        **options: ``ShowModelJob``'s fields (docs/inputs.md, "Command-line options").

    Returns:
        0 done; 2 options or a case that cannot run (nothing written).
    """
    try:
        args = opt.from_kwargs(ShowModelJob, options)
        case = case_for(args.case, args.case_file)
        model = load_model()
        st = initial_state(model, case)
    except (CaseError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    np.set_printoptions(precision=4, suppress=True)
    print(f"case {case.name}: selected {case.selected_names}, remaining {case.remaining_names}")
    print(f"  closure residual        {st.closure_residual:.2e}")
    print(f"  remaining angles (rad)  {st.theta[case.remaining]}")
    ref = case.reference
    if "remaining_angle" in ref:
        print(f"    paper                 {np.array(ref['remaining_angle'])}")
    print(f"  remaining rates (rad/s) {st.theta_dot[case.remaining]}")
    if "remaining_rate" in ref:
        print(f"    paper                 {np.array(ref['remaining_rate'])}")
    print(f"  target omega (rad/s)    {st.target_omega}")
    if "target_angular_velocity" in ref:
        print(f"    paper                 {np.array(ref['target_angular_velocity'])}")
    print(f"  angular momentum (N m s) {st.momentum[3:]}, |L| = {np.linalg.norm(st.momentum[3:]):.3f}")
    summary = {
        "case": case.name,
        "case_digest": case.digest,
        "model_digest": model.digest(),
        "closure_residual": st.closure_residual,
        "theta": st.theta,
        "theta_dot": st.theta_dot,
        "target_pos": st.target_pos,
        "target_omega": st.target_omega,
        "momentum": st.momentum,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "initial_state.json", summary)
    print(f"wrote {args.out / 'initial_state.json'}")
    if not args.no_render:
        from mjdetumble.sim.plant import Plant
        from mjdetumble.sim.render import Renderer, write_png

        t = time.perf_counter()
        plant = Plant()
        plant.set_state(st)
        pos, rot = plant.weld_residual()
        print(f"  MuJoCo weld residual at t0: {pos:.2e} m, {rot:.2e} rad")
        r = Renderer(plant, width=960, height=720, camera=args.camera)
        path = write_png(args.out / f"initial_{args.camera}.png", r.frame())
        r.close()
        print(f"wrote {path} ({time.perf_counter() - t:.2f} s)")
    return 0


