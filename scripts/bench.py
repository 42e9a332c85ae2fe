"""Benchmarks, each as a ratio to MuJoCo's mj_forward on the same model measured in the same run.

Sections (``--section NAME``, default all) are functions registered in ``SECTIONS``; each takes the
parsed arguments and a ``Context`` (model, case, initial state, the mj_forward baseline) and returns
a dict of results. To add one (planner, tracker, env, ...), write ``def bench_NAME(args, ctx)`` and
register it with ``@section("NAME")``.

Example:
    python scripts/bench.py --section dynamics --json out/bench.json
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from typing import Callable

import numpy as np

from mjdetumble.analytic import dynamics as D
from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import InitialState, initial_state
from mjdetumble.model.cases import Case, CaseError, add_case_arguments, case_from_args
from mjdetumble.model.params import Model, load_model
from mjdetumble.util import flags
from mjdetumble.util.atomic import atomic_write_json
from mjdetumble.util.outputs import run_main

SECTIONS: dict[str, Callable] = {}


def section(name: str):
    """Register a benchmark section under ``name``."""

    def deco(fn):
        SECTIONS[name] = fn
        return fn

    return deco


def per_call(fn: Callable[[], object], *, number: int, repeat: int) -> float:
    """Seconds per call of fn: the best over ``repeat`` rounds of the mean of ``number`` calls."""
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


@dataclasses.dataclass
class Context:
    """What every section gets: the model, the case and its initial state, the mj_forward baseline (s)."""

    model: Model
    case: Case
    state: InitialState
    mj_forward_s: float

    def ratio(self, seconds: float) -> float:
        """A duration as a multiple of mj_forward."""
        return seconds / self.mj_forward_s


def mj_forward_baseline(state: InitialState, *, number: int, repeat: int) -> float:
    """Seconds per mj_forward of the plant at ``state``."""
    import mujoco

    from mjdetumble.sim.plant import Plant

    plant = Plant()
    plant.set_state(state)
    return per_call(lambda: mujoco.mj_forward(plant.mj, plant.data), number=number, repeat=repeat)


@section("dynamics")
def bench_dynamics(args, ctx: Context) -> dict:
    """h, B; mixed dynamics; kinematics; the batched first-order rate (per candidate)."""
    from mjdetumble.analytic.rollout import base_rate

    model, case, st = ctx.model, ctx.case, ctx.state
    th, nu = st.theta, st.nu
    sel = case.selected
    n, r = args.number, args.repeat
    fr = K.forward(model, th)
    terms = D.tree_terms(model, th, nu, fr)
    h, B = D.condensed(terms)
    qdd2 = np.zeros(len(sel))
    t = {
        "forward_kinematics": per_call(lambda: K.forward(model, th), number=n, repeat=r),
        "tree_terms_given_frames": per_call(lambda: D.tree_terms(model, th, nu, fr), number=n, repeat=r),
        "condensed": per_call(lambda: D.condensed(terms), number=n, repeat=r),
        "hB_given_frames": per_call(lambda: D.condensed(D.tree_terms(model, th, nu, fr)), number=n, repeat=r),
        "hB": per_call(lambda: D.condensed(D.tree_terms(model, th, nu)), number=n, repeat=r),
        "mixed_dynamics_given_hB": per_call(lambda: D.mixed_dynamics(h, B, sel, qdd2), number=n, repeat=r),
        "mixed_dynamics_full": per_call(
            lambda: D.mixed_dynamics(*D.condensed(D.tree_terms(model, th, nu)), sel, qdd2), number=n, repeat=r
        ),
    }
    # batched first-order rate at closure-consistent random configurations
    rng = np.random.default_rng(0)
    nb = args.batch
    thb = np.tile(th, (4 * nb, 1))
    thb[:, sel] += rng.uniform(-0.1, 0.1, (4 * nb, len(sel)))
    thb, err = K.solve_closure(model, thb, case.remaining, max_step=0.1, raise_on_failure=False)
    thb = thb[err < 1e-12][:nb]  # the draws whose closure converged (any geometry)
    if len(thb) < nb:
        raise RuntimeError(f"only {len(thb)} closure-consistent candidates of {nb}")
    rates = rng.normal(0.0, 0.05, (nb, len(sel)))
    L = np.tile(st.momentum[3:], (nb, 1))
    t_rate = per_call(lambda: base_rate(model, thb, rates, sel, L), number=max(1, n // 20), repeat=r)
    t["first_order_rate_per_candidate"] = t_rate / nb
    t["first_order_rate_single"] = per_call(
        lambda: base_rate(model, th, st.theta_dot[sel], sel, st.momentum[3:]), number=n, repeat=r
    )
    targets = {"hB": 20.0, "first_order_rate_per_candidate": 3.0}
    out = {k: {"us": 1e6 * v, "x_mj_forward": ctx.ratio(v)} for k, v in t.items()}
    for k, lim in targets.items():
        out[k]["target_x"] = lim
        out[k]["meets_target"] = bool(ctx.ratio(t[k]) <= lim)
    out["batch"] = nb
    return out


@section("tracker")
def bench_tracker(args, ctx: Context) -> dict:
    """Computed-torque update, plant step, and a short tracking run of the case's shipped plan (projected to a full run)."""
    from mjdetumble.control.computed_torque import ComputedTorque
    from mjdetumble.planning.plan_file import PlanError
    from mjdetumble.planning.problem import resolve_plan
    from mjdetumble.sim.plant import Plant
    from mjdetumble.studies import tracking

    model, case, st = ctx.model, ctx.case, ctx.state
    n, r = args.number, args.repeat
    ctrl = ComputedTorque(model, case.selected, kp=case.tracker["kp"], kd=case.tracker["kd"])
    sel = case.selected
    z = np.zeros(len(sel))
    plant = Plant()
    plant.set_state(st)
    t = {
        "control_update": per_call(lambda: ctrl(st.theta, st.nu, st.theta[sel], z, z), number=n, repeat=r),
        "plant_step": per_call(lambda: plant.advance(1), number=20 * n, repeat=r),
    }
    out = {k: {"us": 1e6 * v, "x_mj_forward": ctx.ratio(v)} for k, v in t.items()}
    try:
        plan, _ = resolve_plan(case, model)
    except PlanError as exc:
        out["run"] = f"skipped: {exc}"
        print(f"  (tracking run skipped: {exc})")
        return out
    sim = 5.0
    opts = tracking.TrackOptions(stop_time=sim)
    setup = tracking.prepare(case, plan, model=model, options=opts)
    res = tracking.run(setup).result
    full = case.duration * (res.wall_s / sim) + opts.coast * (res.wall_s / sim) * (
        (t["plant_step"] / plant.timestep + t["control_update"] / opts.lock_control_dt)
        / (t["plant_step"] / plant.timestep + t["control_update"] / opts.control_dt)
    )
    out["wall_per_sim_second_maneuver_s"] = res.wall_s / sim
    out["projected_full_run_s"] = full
    out["full_run_target_s"] = 20.0
    out["meets_target"] = bool(full <= 20.0)
    print(f"  tracking: {res.wall_s / sim:.3f} s wall per simulated second of maneuver at {1 / opts.control_dt:g} Hz; "
          f"projected {case.duration:g} s + {opts.coast:g} s coast run {full:.1f} s (target <= 20 s: "
          f"{'ok' if full <= 20.0 else 'MISSED'})")
    return out


@section("main_job")
def bench_main_job(args, ctx: Context) -> dict:
    """The main job (``track.py --case C``, no video, in this process) against its physics floor in the same run.

    Floor: the whole run, maneuver and coast, as plant timesteps of one ``mj_step`` each (Case 1: 240,000 x 0.5 ms),
    timed before and after the jobs. The job runs twice: at the default coast step and at the plant's own
    (``--coast-dt 0.0005``), with the accuracy figures of both (issue 29's targets: ratio <= 0.65; transverse
    fraction and tracking error within 10 %, weld residual <= 1e-9 m, momentum drift <= 1e-10 at the default).
    """
    import contextlib
    import io
    import json as jsonlib
    import tempfile
    from pathlib import Path

    from mjdetumble.model.cases import packaged_cases
    from mjdetumble.sim.plant import Plant
    from mjdetumble.studies import tracking
    from mjdetumble.studies.jobs import track as job

    case = ctx.case
    if case.name not in packaged_cases():
        print("  (main job skipped: a packaged case only, its shipped plan)")
        return {"run": "skipped: not a packaged case"}
    plant = Plant()
    plant.set_state(ctx.state)
    d = tracking.TrackOptions()
    n_floor = round((case.duration + d.coast) / plant.timestep)

    def floor() -> float:
        return n_floor * per_call(lambda: plant.advance(100), number=100, repeat=3) / 100  # 30,000 steps, best third

    floors = [floor()]
    out = {"floor_steps": n_floor}
    keys = ("transverse_fraction", "tracking_error_deg_s", "weld_residual_m", "momentum_drift")
    for label, coast_dt in (("default", d.coast_dt), ("plant_step", tracking.PAPER_COAST_DT)):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                rc = job.run(case=case.name, out=Path(tmp) / "run", coast_dt=coast_dt, quiet=True)
            wall = time.perf_counter() - t0
            m = jsonlib.loads((Path(tmp) / "run" / "metrics.json").read_text()) if rc == 0 else {}
        floors.append(floor())  # the floor on either side of each run: the machine's speed drifts
        fl = 0.5 * (floors[-2] + floors[-1])
        out[label] = {"coast_dt_s": coast_dt, "exit": rc, "wall_s": wall, "floor_s": fl, "x_floor": wall / fl,
                      **{k: m.get(k) for k in keys}}
    out["floors_s"] = floors
    out["target_x_floor"] = 0.65
    out["meets_target"] = bool(out["default"]["x_floor"] <= 0.65)
    print(f"  floor {n_floor} x mj_step, timed before, between and after the runs: "
          + ", ".join(f"{f:.2f}" for f in floors) + " s")
    for label in ("default", "plant_step"):
        r = out[label]
        print(f"  {label:10s} coast step {r['coast_dt_s']:g} s: {r['wall_s']:.2f} s = {r['x_floor']:.3f} x floor; "
              + ", ".join(f"{k} {r[k]:.3g}" for k in keys if r[k] is not None))
    print(f"  target <= 0.65 x floor at the default: {'ok' if out['meets_target'] else 'MISSED'}")
    return out


@section("planner")
def bench_planner(args, ctx: Context) -> dict:
    """Wall time and rollouts to J < goal for the paper's PSO and for Gauss-Newton on the case, same run."""
    from mjdetumble.planning.problem import PlanProblem, plan

    out = {}
    for method, opts in (("gn", {}), ("pso", {"max_iter": 300})):
        problem = PlanProblem(ctx.model, ctx.case)
        p = plan(problem, method=method, seed=0, **opts)
        reached = p.cost < float(ctx.case.pso["goal"])
        out[method] = {"cost": p.cost, "reached": reached, "wall_s": p.wall_s, "rollouts": p.rollouts}
        print(f"  {method:3s}: J = {p.cost:.2e} in {p.wall_s:6.1f} s, {p.rollouts:6d} rollouts ({p.status})", flush=True)
    out["rollout_ratio_pso_over_gn"] = out["pso"]["rollouts"] / out["gn"]["rollouts"]
    out["wall_ratio_pso_over_gn"] = out["pso"]["wall_s"] / out["gn"]["wall_s"]
    out["targets"] = "ratios >= 20, gn wall <= 30 s (2-core machine)"
    # a planner that never reached the goal spent its whole budget: its cost to the goal is larger still
    out["ratios_are_lower_bounds"] = bool(out["gn"]["reached"] and not out["pso"]["reached"])
    note = " - LOWER BOUNDS: PSO did not reach the goal within its budget" if out["ratios_are_lower_bounds"] else ""
    if not out["gn"]["reached"]:
        note = " - GN did not reach the goal"
    print(f"  PSO / GN: {out['rollout_ratio_pso_over_gn']:.1f}x rollouts, {out['wall_ratio_pso_over_gn']:.1f}x wall "
          f"(targets >= 20x; GN {out['gn']['wall_s']:.1f} s, target <= 30 s){note}")
    return out


@section("env")
def bench_env(args, ctx: Context) -> dict:
    """DualArmDetumble-v0 steps per second: the single env's presets, and the batched env at N = 1..1024, same run."""
    out = {"single": _bench_single_env(args, ctx)}
    out["batched"] = _bench_vector_env(args, ctx, fast_steps_per_s=out["single"]["fast_random"]["steps_per_s"])
    return out


def _bench_single_env(args, ctx: Context) -> dict:
    """Single env: default / fast / analytic presets under zero, reference and random actions."""
    from envs import ReferencePolicy, steps_per_second
    from envs.detumble import DualArmDetumbleEnv
    from mjdetumble.planning.plan_file import PlanError

    target = 200.0
    out = {}
    for integrator in ("default", "fast", "analytic"):
        env = DualArmDetumbleEnv(case=ctx.case, integrator=integrator)
        env.action_space.seed(0)
        policies = {"zero": None, "random": lambda obs, env=env: env.action_space.sample()}
        try:
            policies["reference"] = ReferencePolicy(env)
        except PlanError as exc:
            print(f"  (reference policy skipped: {exc})")
        for name, policy in policies.items():
            r = steps_per_second(env, steps=args.env_steps, policy=policy)
            r["step_x_mj_forward"] = ctx.ratio(1.0 / r["steps_per_s"])  # load-independent: one env step in mj_forwards
            key = f"{integrator}_{name}"
            out[key] = r
            tgt = f"  (target >= {target:g}: {'ok' if r['steps_per_s'] >= target else 'MISSED'})" if integrator == "fast" else ""
            print(f"  {key:18s} {r['steps_per_s']:7.1f} steps/s  {r['sim_s_per_wall_s']:5.1f} simulated s per wall s  "
                  f"1 step = {r['step_x_mj_forward']:6.0f} x mj_forward{tgt}", flush=True)
        env.close()
    out["control_dt_s"] = DualArmDetumbleEnv.__init__.__kwdefaults__["control_dt"]
    out["target_steps_per_s_fast"] = target
    out["meets_target"] = bool(min(v["steps_per_s"] for k, v in out.items() if k.startswith("fast_")) >= target)
    return out


def _bench_vector_env(args, ctx: Context, *, fast_steps_per_s: float) -> dict:
    """Batched env (random actions, autoresets included) at N = 1, 64, 256, 1024; sync/async MuJoCo on 2 workers."""
    import gymnasium as gym
    import mujoco

    import envs
    from envs.benchmark import vector_steps_per_second
    from mjdetumble.analytic import batched
    from mjdetumble.sim.plant import Plant

    plant = Plant()
    plant.set_state(ctx.state)
    mj_step_s = per_call(lambda: mujoco.mj_step(plant.mj, plant.data), number=20 * args.number, repeat=args.repeat)
    out = {"mj_step_us": 1e6 * mj_step_s, "fast_random_steps_per_s": fast_steps_per_s, "substep_s": batched.SUBSTEP,
           "compiled": batched.COMPILED}
    print(f"  mj_step of the scene {1e6 * mj_step_s:.1f} us; batched backend: {'numba' if batched.COMPILED else 'numpy'}")
    for n in args.vec_sizes:
        venv = gym.make_vec(envs.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", case=ctx.case)
        r = vector_steps_per_second(venv, steps=max(5, min(200, args.vec_env_steps // n)))
        r["x_single_fast"] = r["steps_per_s"] / fast_steps_per_s
        r["env_step_x_mj_step"] = 1.0 / (r["steps_per_s"] * mj_step_s)
        out[f"vector_N{n}"] = r
        print(f"  vector N={n:5d} {r['steps_per_s']:9.0f} env steps/s  {r['x_single_fast']:7.1f} x single fast  "
              f"1 env step = {r['env_step_x_mj_step']:6.1f} x mj_step  ({r['episode_ends']} episode ends in {r['steps']} steps)",
              flush=True)
    if 256 in args.vec_sizes:  # the SB3 adapter's same-step resets against the env alone, same actions, same run
        from envs.benchmark import adapter_steps_per_second

        steps = max(5, min(200, args.vec_env_steps // 256))
        pair = []
        for _ in range(3):  # alternated, the median ratio kept (a shared machine drifts)
            alone = vector_steps_per_second(gym.make_vec(envs.ENV_ID, num_envs=256, vectorization_mode="vector_entry_point",
                                                         case=ctx.case), steps=steps)
            through = adapter_steps_per_second(gym.make_vec(envs.ENV_ID, num_envs=256,
                                                            vectorization_mode="vector_entry_point", case=ctx.case), steps=steps)
            pair.append((through["steps_per_s"] / alone["steps_per_s"], alone, through))
        ratio, alone, through = sorted(pair, key=lambda p: p[0])[1]
        out["adapter_N256"] = {"env_steps_per_s": alone["steps_per_s"], "adapter_steps_per_s": through["steps_per_s"],
                               "x_env": ratio, "overhead": 1.0 - ratio, "target_overhead": 0.15,
                               "episode_ends": through["episode_ends"]}
        print(f"  SB3 adapter N=256 {through['steps_per_s']:9.0f} env steps/s against {alone['steps_per_s']:.0f} alone: "
              f"overhead {100 * (1 - ratio):.1f} % (median of 3 pairs; target <= 15 %: "
              f"{'ok' if 1 - ratio <= 0.15 else 'MISSED'}; {through['episode_ends']} same-step resets)", flush=True)
    if batched.COMPILED and 256 in args.vec_sizes:  # the numpy fallback in the same run
        batched.set_backend("numpy")
        try:
            venv = gym.make_vec(envs.ENV_ID, num_envs=256, vectorization_mode="vector_entry_point", case=ctx.case)
            r = vector_steps_per_second(venv, steps=max(5, min(200, args.vec_env_steps // 256)))
        finally:
            batched.set_backend("numba")
        r["x_single_fast"] = r["steps_per_s"] / fast_steps_per_s
        r["x_compiled"] = r["steps_per_s"] / out["vector_N256"]["steps_per_s"]
        out["vector_N256_numpy"] = r
        print(f"  numpy N=  256 {r['steps_per_s']:9.0f} env steps/s  {r['x_single_fast']:7.1f} x single fast  "
              f"{r['x_compiled']:.2f} x compiled (target >= 3000: {'ok' if r['steps_per_s'] >= 3000 else 'MISSED'})", flush=True)
    for mode in ("sync", "async"):
        venv = gym.make_vec(envs.ENV_ID, num_envs=2, vectorization_mode=mode, case=ctx.case, integrator="fast")
        r = vector_steps_per_second(venv, steps=max(5, args.env_steps // 2))
        venv.close()
        r["x_single_fast"] = r["steps_per_s"] / fast_steps_per_s
        out[f"{mode}_fast_2"] = r
        print(f"  {mode:5s} 2 x fast {r['steps_per_s']:9.1f} env steps/s  {r['x_single_fast']:7.2f} x single fast", flush=True)
    key = "vector_N256"
    if key in out:
        out["target_steps_per_s_N256"] = 20000.0 if batched.COMPILED else 3000.0
        out["meets_target"] = bool(out[key]["steps_per_s"] >= out["target_steps_per_s_N256"])
        print(f"  N=256: {out[key]['steps_per_s']:.0f} env steps/s (target >= {out['target_steps_per_s_N256']:g} "
              f"{'compiled' if batched.COMPILED else 'numpy'}: {'ok' if out['meets_target'] else 'MISSED'})")
    return out


@section("robustness")
def bench_robustness(args, ctx: Context) -> dict:
    """Monte Carlo trials per second on 1 and 2 local worker processes, same trials, same run (target >= 1.7x on 2 cores)."""
    from mjdetumble.planning.plan_file import PlanError
    from mjdetumble.planning.problem import resolve_plan
    from mjdetumble.studies.robustness import benchmark

    try:
        plan, _ = resolve_plan(ctx.case, ctx.model)
    except PlanError as exc:
        print(f"  (robustness skipped: {exc})")
        return {"run": f"skipped: {exc}"}
    out = benchmark(ctx.case, plan, model=ctx.model, workers=(1, 2), trials=4, stop_time=6.0)
    out["target_scaling"] = 1.7
    out["meets_target"] = bool(out["scaling"] >= 1.7)
    print(f"  4 trials (3% error, first 6 s): {out['1_workers']['trials_per_s']:.3f} trials/s on 1 worker, "
          f"{out['2_workers']['trials_per_s']:.3f} on 2; scaling {out['scaling']:.2f}x (target >= 1.7x: "
          f"{'ok' if out['meets_target'] else 'MISSED'}); cores in use {out['1_workers']['cores_used']:.2f} and "
          f"{out['2_workers']['cores_used']:.2f}; identical results: {out['2_workers']['identical_to_first']}; "
          f"load average {out['load_average'][0]:.2f}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--section", default="all", help=f"one of {sorted(SECTIONS)} or 'all' (default)")
    add_case_arguments(parser)
    parser.add_argument("--number", type=flags.positive_int, default=200, help="calls per timing round (default 200)")
    parser.add_argument("--repeat", type=flags.positive_int, default=5, help="timing rounds, the best is kept (default 5)")
    parser.add_argument("--batch", type=flags.positive_int, default=100,
                        help="candidates of the batched first-order rate (default 100)")
    parser.add_argument("--env-steps", type=flags.positive_int, default=300,
                        help="env steps per timing of the env section (default 300)")
    parser.add_argument("--vec-sizes", type=flags.positive_int, nargs="+", default=[1, 64, 256, 1024],
                        help="num_envs of the batched env in the env section (default 1 64 256 1024)")
    parser.add_argument("--vec-env-steps", type=flags.positive_int, default=5000,
                        help="env steps per batched timing, at most 200 batched steps (default 5000)")
    parser.add_argument("--json", type=flags.output_file, help="also write the results here")
    args = parser.parse_args(argv)
    names = sorted(SECTIONS) if args.section == "all" else [args.section]
    unknown = [s for s in names if s not in SECTIONS]
    if unknown:
        print(f"error: unknown section {unknown[0]!r}; known: {sorted(SECTIONS)}", file=sys.stderr)
        return 2
    try:
        case = case_from_args(args)
    except CaseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    model = load_model()
    state = initial_state(model, case)
    base = mj_forward_baseline(state, number=20 * args.number, repeat=args.repeat)
    ctx = Context(model, case, state, base)
    print(f"mj_forward baseline: {1e6 * base:.2f} us")
    results = {"mj_forward_us": 1e6 * base, "case": case.name, "model_digest": model.digest(), "sections": {}}
    for name in names:
        res = SECTIONS[name](args, ctx)
        results["sections"][name] = res
        print(f"[{name}]")
        for key, v in res.items():
            if isinstance(v, dict) and "us" in v:
                tgt = f"  (target <= {v['target_x']:g}x: {'ok' if v['meets_target'] else 'MISSED'})" if "target_x" in v else ""
                print(f"  {key:34s} {v['us']:10.2f} us  {v['x_mj_forward']:8.2f} x mj_forward{tgt}")
    if args.json:
        atomic_write_json(args.json, results)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
