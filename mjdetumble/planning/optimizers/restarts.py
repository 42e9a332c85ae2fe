"""The restart strategy around Gauss-Newton (method ``gn``): staged start pools and a coarse stage per attempt.

Starts are drawn lazily, pool by pool (``start_pool``), and tried one after the other until one
reaches the goal: the best of a small local pool of gentle trajectories, then the best regular
members of a pool over the central part of the box, then of a uniform pool over the whole box.
Each attempt first runs Gauss-Newton on a coarser model (``coarse_step``: a larger rollout step,
corrected by space mapping), then on the fine one (``gn_attempt``). Sizes, spreads and factors:
``RestartOptions`` in ``mjdetumble.planning.optimizers.defaults``.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Iterator

import numpy as np

from mjdetumble.planning.cost import FAILED_COST
from mjdetumble.planning.optimizers.defaults import TABLE, RestartOptions, split_options
from mjdetumble.planning.optimizers.gauss_newton import gauss_newton
from mjdetumble.planning.optimizers.result import OptProblem, OptResult, Status

_DEFAULT = RestartOptions()
POOL_SPREAD_WIDE = _DEFAULT.wide_spread  # the wide pool's half-width as a fraction of the box


def start_pool(
    problem,
    *,
    seed: int,
    size: int,
    kind: str = "local",
    local_spreads: tuple = _DEFAULT.local_spreads,
    wide_spread: float = _DEFAULT.wide_spread,
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate Gauss-Newton starts from a seeded pool, best first.

    Kinds:
        ``local``: x = 0 (a6 = a7 = 0, P(1) = 0: the joints end where they started) and random
            vectors at three spreads around it (``local_spreads``: 5, 15 and 30 % of the box):
            gentle trajectories.
        ``wide``: vectors uniform in the central ``wide_spread`` (30 %) of the box (per coordinate),
            for cases whose gentlest trajectories lead to a non-zero local minimum (Case 2: 15 % of
            these draws stay regular, against 1.5 % of uniform draws).
        ``uniform``: vectors drawn uniformly over the whole box.

    Args:
        problem: anything with ``cost`` (P, n) -> (P,), ``lower`` and ``upper`` (an ``OptProblem``
            or a ``PlanProblem``).
        seed: the pool's seed.
        size: vectors drawn.
        kind: see above.
        local_spreads: the local pool's spreads, fractions of the box width.
        wide_spread: the wide pool's width, fraction of the box width.

    Returns:
        ((size, n) decision vectors sorted by J, (size,) their J; FAILED_COST where singular).

    Raises:
        ValueError: unknown kind.
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
    width, n = hi - lo, lo.size
    if kind == "uniform":
        X = lo + width * rng.random((size, n))
    elif kind == "wide":
        X = wide_spread * width * rng.uniform(-0.5, 0.5, (size, n))
    elif kind == "local":
        spread = np.repeat(local_spreads, int(np.ceil((size - 1) / len(local_spreads))))[: size - 1]
        X = np.concatenate([np.zeros((1, n)), spread[:, None] * width * rng.uniform(-0.5, 0.5, (size - 1, n))])
    else:
        raise ValueError(f"unknown start pool kind {kind!r}; choose from local, wide, uniform")
    J = problem.cost(X)
    order = np.argsort(J, kind="stable")
    return X[order], J[order]


def attempts(problem: OptProblem, *, stages, ro: RestartOptions = _DEFAULT) -> Iterator[np.ndarray]:
    """Yield Gauss-Newton starts, (1, n) each, stage by stage.

    A pool is drawn only when the previous stages' starts are used up (pool s with seed
    ``problem.seed + s``). ``stages``: (kind, size, starts) triples: the best ``starts`` regular
    vectors of each pool.
    """
    for s, (kind, size, starts) in enumerate(stages):
        if not starts:
            continue
        X, J = start_pool(
            problem, seed=problem.seed + s, size=size, kind=kind, local_spreads=ro.local_spreads, wide_spread=ro.wide_spread
        )
        keep = np.flatnonzero(J < FAILED_COST)[:starts]
        if s == 0 and not keep.size:
            keep = np.arange(1)  # the first stage always yields its best start (GN then reports it stalled)
        for k in keep:
            yield X[k : k + 1]


def coarse_step(
    problem,
    x0: np.ndarray,
    coarse_dt: float | str | None = "auto",
    *,
    factors: tuple = _DEFAULT.coarse_factors,
    agree: float = _DEFAULT.coarse_agree,
) -> float | None:
    """The rollout step of Gauss-Newton's coarse stage from start ``x0``, or None for no coarse stage.

    ``"auto"``: the largest of ``factors`` times dt (4 dt and 2 dt; dt the problem's step) at which
    x0's rollout stays regular and its residual lies within ``agree`` (1e-4) of the fine one
    (measured: Case 1's starts differ by 0.5-2e-5 at 2 s, so it takes 2 s; Case 2's by 1-4e-4 at
    2 s and 3-9e-5 at 1 s, so it takes 1 s, and at 2 s its closure tracking loses the branch near
    the plan). A number: that step (None, or a step not above dt: no coarse stage). Costs one fine
    and up to ``len(factors)`` coarse rollouts.

    Args:
        problem: anything with ``residual(X, dt=None)`` and ``dt`` (an ``OptProblem`` or a ``PlanProblem``).
        x0: (n,) or (1, n) the start.
        coarse_dt: ``"auto"``, a step in s, or None.
        factors: the automatic choices, multiples of ``problem.dt``, largest first.
        agree: largest |r_coarse - r_fine| at the start for a coarse step to be used.

    Returns:
        The coarse step, s, or None.
    """
    if problem.dt is None:
        return None
    if coarse_dt != "auto":
        return float(coarse_dt) if coarse_dt is not None and float(coarse_dt) > problem.dt else None
    rf, okf = problem.residual(np.atleast_2d(x0))
    if not okf[0]:
        return None
    for f in factors:
        rc, okc = problem.residual(np.atleast_2d(x0), dt=f * problem.dt)
        if okc[0] and np.abs(rc - rf).max() <= agree:
            return f * problem.dt
    return None


@dataclasses.dataclass
class _Log:
    """Evaluations, iterations and the joined cost history of consecutive Gauss-Newton runs."""

    evals: int = 0
    its: int = 0
    hist: list = dataclasses.field(default_factory=list)

    def add(self, res: OptResult) -> None:
        self.evals += res.evaluations
        self.its += res.iterations
        self.hist.extend(res.history.tolist() if not self.hist else res.history[1:].tolist())

    def result(self, x, cost, status, message) -> OptResult:
        return OptResult(np.array(x, float), cost, status, message, self.evals, self.its, np.array(self.hist))


def gn_attempt(
    problem: OptProblem, x0: np.ndarray, *, ro: RestartOptions = _DEFAULT, gn: dict | None = None, progress=None
) -> OptResult:
    """One Gauss-Newton attempt from the start x0 (n,) or (1, n): a coarse stage, then the fine model.

    The coarse stage runs Gauss-Newton on the residual of rollouts at a larger step c, shifted by a
    constant so that it equals the fine residual at the last iterate (space mapping: the coarse model
    supplies the Jacobians and steps, the fine model the target). Once the shifted coarse residual
    reaches ``coarse_goal`` (1e-2) of the goal, one fine rollout checks the iterate; if the fine J
    misses ``fine_margin`` (0.1) of the goal (a margin for finer rollout steps), the shift is renewed
    there and the coarse stage goes on (``coarse_outer``, 3 times at most), then Gauss-Newton finishes
    on the fine residual. A coarse stage that stalls ends the attempt (the next start follows: its
    local minimum is the fine one's too, to the mismatch, measured below 1e-4 at the start). Without
    a suitable coarse step the attempt runs on the fine residual alone. The returned cost is always
    the fine one.

    Args:
        problem: the problem (``residual``, ``dt``, ``seed``, ``goal``, ``gentle``).
        x0: the start.
        ro: the restart options (coarse stage).
        gn: Gauss-Newton options (``GaussNewtonOptions`` names).
        progress: optional callback(iteration, best cost, evaluations), passed to Gauss-Newton.

    Returns:
        OptResult of the attempt (cost: the fine J).
    """
    gn = gn or {}
    x = np.asarray(x0, float).reshape(-1)
    c = coarse_step(problem, x, ro.coarse_dt, factors=ro.coarse_factors, agree=ro.coarse_agree)
    log = _Log()
    if c is not None:
        done, x = _coarse_stage(problem, x, c, ro=ro, gn=gn, progress=progress, log=log)
        if done is not None:
            return done
    res = gauss_newton(problem, init=x[None], progress=progress, **gn)
    log.add(res)
    return OptResult(res.x, res.cost, res.status, res.message, log.evals, log.its, np.array(log.hist))


def _coarse_stage(problem: OptProblem, x, c: float, *, ro, gn, progress, log: _Log) -> tuple[OptResult | None, np.ndarray]:
    """The coarse stage of ``gn_attempt`` at step c: (a finished attempt or None to go on on the fine model, x)."""
    shift = np.zeros(1)

    def coarse(X):
        r, ok = problem.residual(X, dt=c)
        return np.where(ok[:, None], r + shift, 0.0), ok

    sub = dataclasses.replace(problem, residual=coarse, goal=problem.goal * ro.coarse_goal, dt=None)
    for _ in range(ro.coarse_outer):
        res = gauss_newton(sub, init=x[None], progress=progress, **gn)
        log.add(res)
        x = res.x
        rf, okf = problem.residual(x[None])
        Jf = float(np.sum(rf**2)) if okf[0] else np.inf
        if Jf < problem.goal * ro.fine_margin:
            log.hist[-1] = Jf
            msg = f"GN: J = {Jf:.3e} after {log.its} iterations (coarse stage at dt {c:g} s): {Status.GOAL.value}"
            return log.result(x, Jf, Status.GOAL, msg), x
        if not (res.success and okf[0]):  # the coarse stage stalled: this start leads nowhere, try the next
            msg = f"GN: J = {Jf:.3e} after {log.its} iterations (coarse stage at dt {c:g} s): {res.status.value}"
            return log.result(x, Jf, res.status, msg), x
        rc, okc = problem.residual(x[None], dt=c)
        if not okc[0]:
            break
        shift = rf[0] - rc[0]
    return None, x


class _Counted:
    """The problem with counting callables: rollouts in all, and those at a coarser step than ``dt``."""

    def __init__(self, problem: OptProblem):
        self.total = 0
        self.coarse = 0
        fine_cost, fine_residual = problem.cost, problem.residual

        def cost(X):
            self.total += np.atleast_2d(X).shape[0]
            return fine_cost(X)

        def residual(X, dt=None):
            n = np.atleast_2d(X).shape[0]
            self.total += n
            if dt is None:
                return fine_residual(X)
            if float(dt) != problem.dt:
                self.coarse += n
            return fine_residual(X, dt=dt)

        self.problem = dataclasses.replace(problem, cost=cost if fine_cost is not None else None, residual=residual)


def restarted_gauss_newton(
    problem: OptProblem,
    *,
    init: np.ndarray | None = None,
    progress: Callable[[int, float, int], None] | None = None,
    **options,
) -> OptResult:
    """Method ``gn``: Gauss-Newton from the best start of a pool; on a stall, restart from the next one.

    Pools are drawn lazily, stage by stage (see ``start_pool``), and their starts tried one after
    the other: first the best ``restarts`` of a small local pool of gentle trajectories (one start
    usually suffices: Case 1, 5-20 iterations); then the best ``wide_restarts`` regular vectors of a
    pool over the central 30 % of the box (Case 2 needs this stage: its gentle starts end in a local
    minimum near J = 0.07, and about one wide start in four reaches the goal); then the best
    ``global_restarts`` of a uniform pool over the whole box. Each attempt runs a coarse stage
    first (``coarse_dt``, see ``gn_attempt`` and ``coarse_step``). Attempt k runs with seed
    ``problem.seed + k``.

    Args:
        problem: needs ``cost`` (the pools), ``residual``, ``dt`` (coarse stage), ``goal``, ``seed``;
            ``gentle`` optional.
        init: optional (n,) or (1, n) single start instead of the pools.
        progress: optional callback(iteration over all attempts, best cost, rollouts so far).
        **options: ``RestartOptions`` and ``GaussNewtonOptions`` names (e.g. ``max_iter`` per attempt).

    Returns:
        OptResult of the best attempt; ``evaluations`` counts every rollout (pools, coarse checks).

    Raises:
        TypeError: an unknown option.
    """
    ro, gno = split_options(TABLE["gn"], options)
    gn = dataclasses.asdict(gno)
    counted = _Counted(problem)
    stages = [
        ("local", ro.pool, ro.restarts),
        ("wide", ro.wide_pool, ro.wide_restarts),
        ("uniform", ro.global_pool, ro.global_restarts),
    ]
    inits = [np.atleast_2d(init)] if init is not None else attempts(counted.problem, stages=stages, ro=ro)
    log, best, k = _Log(), None, -1
    for k, X0 in enumerate(inits):

        def prog(it, f, e, _done=log.its, _best=(best.cost if best else np.inf)):
            if progress:
                progress(_done + it, min(f, _best), counted.total)

        res = gn_attempt(dataclasses.replace(counted.problem, seed=problem.seed + k), X0, ro=ro, gn=gn, progress=prog)
        log.add(res)
        if best is None or res.cost < best.cost:
            best = res
        if res.success:
            break
    if best is None:  # the stages asked for (e.g. wide starts alone) held no regular start
        x0 = 0.5 * (np.asarray(problem.lower, float) + np.asarray(problem.upper, float))
        msg = f"GN: no regular start in the pools ({counted.total} rollouts): {Status.STALLED.value}"
        return OptResult(x0, FAILED_COST, Status.STALLED, msg, counted.total, 0, np.array([FAILED_COST]))
    msg = (
        f"GN: best J = {best.cost:.3e} after {log.its} iterations in {k + 1} attempt(s) "
        f"({counted.total} rollouts incl. start pools, {counted.coarse} of them coarse): {best.status.value}"
    )
    return OptResult(best.x, best.cost, best.status, msg, counted.total, log.its, best_so_far(log.hist))


def best_so_far(history) -> np.ndarray:
    """The best cost after each iteration, with a singular start's J = inf counted as FAILED_COST.

    Every start of an attempt can be singular (J = inf in Gauss-Newton's own history) and a later one
    reach the goal: the history must still be finite (plan files refuse inf), and FAILED_COST is the
    cost the planners give a failed rollout anyway.
    """
    h = np.asarray(history, float)
    return np.minimum.accumulate(np.where(np.isfinite(h), h, FAILED_COST))
