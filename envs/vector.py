"""DualArmDetumble-v0 as a native batched ``gymnasium.vector.VectorEnv`` on the analytic closed-chain model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.reference import BatchPlanTracker, PlanTracker
from envs.task import (
    ACTION_MODE_TABLE,
    ANALYTIC,
    CONTROL_DT,
    CTRL_COST_WEIGHT,
    ENV_ID,
    OBS_SIZE,
    OBSERVATION_LAYOUT,
    RANGE_MARGIN,
    RATE_LIMIT,
    RATE_SCALE,
    RATE_TIME_CONSTANT,
    REMAINING_RANGE,
    TERMINATION_PENALTY,
    TORQUE_LIMIT,
    WELD_POS_LIMIT,
    WELD_ROT_LIMIT,
    Task,
    capture_range_rad,
    capture_start,
    check_capture_seed,
    check_num_envs,
    check_options,
    check_scenario,
    check_substep,
    env_plan,
)
from mjdetumble.analytic import batched
from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import initial_state
from mjdetumble.analytic.state import NU_BASE_ANGULAR, NU_JOINTS
from mjdetumble.model.cases import Case
from mjdetumble.model.params import JOINT_NAMES, N_JOINTS, load_model
from mjdetumble.planning.plan_file import Plan

_STEP_KEYS = ("reward_progress", "reward_ctrl", "reward_termination", "torque", "saturated", "termination_reason",
              "closure_drift", "velocity_drift", "momentum_drift")


_MEASURES = ("transverse_fraction", "momentum_angle", "weld_pos", "weld_rot")  # the per-env measures of batched.spin_report
# (bytes) one env's numpy Generator (PCG64 and its state; 877 bytes measured with tracemalloc)
RNG_BYTES = 1024
# (bytes) one env's share of a step's temporaries, the largest measured (peak RSS of one step of 20000 envs, per env):
# 4.2 kB with the compiled kernel in the torque mode, 45 kB with the numpy kernel, 69 kB in the residual mode
# (the tracker's tree terms)
STEP_WORK_BYTES = 72 * 1024


def bytes_per_env(n_act: int, n_nu: int, *, residual: bool) -> int:
    """Estimated bytes one env of the batch allocates: what ``check_num_envs`` multiplies by N.

    The batch state (base position 3, quaternion 4, joint angles, quasi-velocities n_nu), the observation
    buffer and the batched spaces' bounds and masks, the per-env counters and measures, the residual
    tracker's hold, the generator (``RNG_BYTES``) and a step's work arrays (``STEP_WORK_BYTES``).
    """
    f8 = 8
    state = (3 + 4 + N_JOINTS + n_nu) * f8
    obs = 3 * OBS_SIZE * f8 + 2 * OBS_SIZE  # buffer, Box low/high (float64), bounded_below/above (bool)
    act = 2 * n_act * 4 + 2 * n_act  # Box low/high (float32), bounded masks
    per_env = (1 + 1 + 3 + 3 + 1 + len(_MEASURES)) * f8 + 1  # steps, f_prev, L0, L_world, time, measures; autoreset
    tracker = (1 + n_act) * f8 if residual else 0
    return state + obs + act + per_env + tracker + RNG_BYTES + STEP_WORK_BYTES


class DualArmDetumbleVectorEnv(VectorEnv):
    """N copies of ``DualArmDetumble-v0`` stepped together on the analytic closed-chain model.

    ``gymnasium.make_vec("DualArmDetumble-v0", num_envs=N)`` (``vectorization_mode="vector_entry_point"``,
    the default for this id) builds it. Everything a learner sees is that of the single env
    ``envs.detumble.DualArmDetumbleEnv``, whose class docstring is the manual: the single action and
    observation spaces and the observation layout, the reward (progress of the transverse fraction,
    torque cost, termination penalty), the starting state and its ``tumble_noise``, termination (in the
    same order, without MuJoCo warnings) and truncation after (T + coast) / control_dt steps, and
    ``info["is_success"]``. The physics is that of the single env's ``integrator="analytic"`` preset:
    nu_dot = h + B u with the torques held over the control period, RK4 sub-steps of ``substep``
    seconds, each followed by the closure projection (``mjdetumble.analytic.batched``).

    Batched conventions (Gymnasium 1.x):

    * Autoreset ``metadata["autoreset_mode"] = NEXT_STEP``: the step after an episode ends resets that
      env (its action is ignored, reward 0, not terminated or truncated) and returns its first observation.
    * ``reset(seed=s)`` seeds env i with s + i: its start equals the single env's ``reset(seed=s + i)``;
      each env keeps its own generator over its episodes. ``options={"reset_mask": mask}`` resets only
      the envs where the (N,) bool mask is True; no other option is taken.
    * ``info`` is a dict of (N,) or (N, ...) arrays, each key ``k`` with a bool mask ``_k``: the diagnostic
      keys of the single env for every env; the step keys (reward terms, ``torque``, ``saturated``, ``termination_reason``)
      for the envs stepped, not reset, in this call; ``is_success`` for the envs whose episode ended. Three
      keys report the integrator: ``closure_drift`` (largest max |Phi| before a projection in the step,
      m / rad; below 1e-6 over Case 1's reference episode), ``velocity_drift`` (largest max |Theta nu|
      before a projection) and ``momentum_drift`` (|L - L_0| / |L_0|, the angular momentum about the CM in
      the inertial frame against its value at reset; below 1e-6 over the reference episode: docs/env.md).
    * An env whose state turns non-finite terminates alone (``"non_finite"``, its last finite state and
      observation kept, progress 0); one whose closure projection fails terminates with ``"weld"``.

    Args:
        num_envs: N, a positive int (no bool, no float) whose memory estimate fits the budget: N times
            ``bytes_per_env`` (about 76 kB an env: state, observations, spaces, generator, a step's work arrays)
            at most ``envs.task.memory_budget()`` (``envs.task.MEMORY_FRACTION`` = half of the machine's RAM).
        case, plan, action_mode, torque_limit, control_dt, coast, tumble_noise, ctrl_cost_weight,
        termination_penalty, range_margin, remaining_range, rate_limit, weld_pos_limit, weld_rot_limit,
        hold, reward, scenario, capture_seed, rate_scale, rate_time_constant: as in the single env, checked by the
            same code (``envs.task``; the residual mode runs the paper's
            tracker on every env). A given ``plan`` is checked against the case in every action mode.
        integrator: only ``"analytic"`` (MuJoCo presets: ``make_vec(..., vectorization_mode="sync")``).
        substep: the RK4 sub-step, s: a finite number > 0, at most ``control_dt``, dividing it into whole
            sub-steps (0.05, 0.025: 2.7e-4 rad against MuJoCo over 2 s at control_dt 0.1). None (default): the
            largest that is at most ``batched.SUBSTEP`` = 0.05 s, i.e. ceil(control_dt / 0.05) equal sub-steps.
        render_mode: only None (no rendering; render env 0 of the single ``"analytic"`` env instead).

    Raises:
        ValueError: an option the single env rejects (the same checks, ``envs.task.check_options`` and
            ``Task.build``; ``PlanError`` and ``CaseError`` are ValueErrors), another integrator, a render mode,
            a bad ``num_envs`` or one above the memory budget (the estimate in the message), or a bad ``substep``.

    The applied torque is clipped at the case's joint-torque limit (``[limits]``) by the single env's
    rule (``envs.task.Task.limit_torque``), and ``torque_limit`` may not exceed that limit.

    Version history: v0 (issue 17), the single env's v0 (issue 20: the torque clip and ``saturated``). Issue 27: the
    single env's option and action checks, shared (``envs.task``): a given plan of another case refused in the torque
    mode too, bool/complex actions refused, ``num_envs`` bounded by a memory estimate; one change of meaning:
    ``substep`` is now the sub-step itself and must divide ``control_dt`` (before, it was the largest sub-step, so
    0.03 s at control_dt 0.1 ran four of 0.025 s; now refused, the message says why). Its default None gives the same
    sub-steps as the former default 0.05, bit for bit.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        *,
        case: str | int | Path | Case = "case1",
        plan: str | Path | Plan | None = None,
        action_mode: str = "torque",
        torque_limit: float | np.ndarray = TORQUE_LIMIT,
        control_dt: float = CONTROL_DT,
        coast: float = 0.0,
        integrator: str = ANALYTIC,
        tumble_noise: float = 0.0,
        ctrl_cost_weight: float = CTRL_COST_WEIGHT,
        termination_penalty: float = TERMINATION_PENALTY,
        range_margin: float = RANGE_MARGIN,
        remaining_range: float = REMAINING_RANGE,
        rate_limit: float = RATE_LIMIT,
        weld_pos_limit: float = WELD_POS_LIMIT,
        weld_rot_limit: float = WELD_ROT_LIMIT,
        hold: str = "predictive",
        substep: float | None = None,
        render_mode: str | None = None,
        reward: str = "telescoping",
        scenario: str = "case",
        capture_seed: int = 0,
        rate_scale: float = RATE_SCALE,
        rate_time_constant: float = RATE_TIME_CONSTANT,
    ):
        # the single env's checks (envs.task), then the batch's own: num_envs and substep
        num_envs = check_num_envs(num_envs)
        self.case: Case = check_options(case=case, plan=plan, action_mode=action_mode, integrator=integrator,
                                        integrators={ANALYTIC: None}, hold=hold, render_mode=render_mode,
                                        render_modes=type(self).metadata["render_modes"], env=f"{ENV_ID} batched")
        check_scenario(scenario, self.case, action_mode=action_mode, plan=plan, tumble_noise=tumble_noise)
        self.scenario, self.capture_seed = scenario, check_capture_seed(capture_seed)
        self.num_envs, self.render_mode = num_envs, None
        self.model = load_model()
        self.nominal_model = self.model  # the controller's (velocity mode) even when a study perturbs self.model
        self.state0 = initial_state(self.model, self.case)
        self.task = Task.build(self.case, self.state0, torque_limit=torque_limit, control_dt=control_dt, coast=coast,
                               tumble_noise=tumble_noise, ctrl_cost_weight=ctrl_cost_weight,
                               termination_penalty=termination_penalty, range_margin=range_margin,
                               remaining_range=remaining_range, rate_limit=rate_limit, weld_pos_limit=weld_pos_limit,
                               weld_rot_limit=weld_rot_limit, reward=reward, rate_scale=rate_scale,
                               rate_time_constant=rate_time_constant,
                               range_rad=capture_range_rad(self.case) if scenario == "captures" else None)
        self.action_mode = action_mode
        self.control_dt, self.episode_time = self.task.control_dt, self.task.episode_time
        self.substep = check_substep(substep, self.control_dt, default=batched.SUBSTEP)
        check_num_envs(num_envs, bytes_per_env(self.case.selected.size, self.state0.nu.size, residual=action_mode == "residual"))
        # the single env's rule (envs.task.env_plan): a given plan is checked in every action mode
        plan_ = None if scenario == "captures" else env_plan(self.case, self.model, plan, action_mode, shipped=False)[0]
        self._tracker = None
        if ACTION_MODE_TABLE[action_mode].needs_plan:  # the residual mode: the plan's tracker on every env
            tracker = PlanTracker(self.case, self.model, plan_, hold=hold)
            self._tracker = BatchPlanTracker(tracker, num_envs)
        self.single_observation_space = self.task.observation_space()
        self.single_action_space = self.task.action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        st = self.state0
        self._nullspace = K.closure_nullspace(K.forward(self.model, st.theta), self.case.selected)  # (14, 8)
        one = lambda a: np.tile(np.asarray(a, float), (num_envs, 1))  # noqa: E731
        self._s = batched.BatchState(one(st.base_pos), one(st.base_quat), one(st.theta), one(st.nu))
        self._fr: K.Frames | None = None
        self._rngs = [seeding.np_random()[0] for _ in range(num_envs)]
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._f_prev = np.zeros(num_envs)
        self._f0 = np.ones(num_envs)  # each episode's first transverse fraction (the v1 reward's scale)
        self._L0 = np.zeros((num_envs, 3))
        self._obs = np.zeros((num_envs,) + self.single_observation_space.shape)
        self._diag: dict[str, np.ndarray] = {}
        self._L_world = np.zeros((num_envs, 3))
        self._autoreset = np.zeros(num_envs, dtype=bool)

    @property
    def observation_layout(self) -> dict[str, slice]:
        """Name -> slice of an observation row (the single env's)."""
        return dict(OBSERVATION_LAYOUT)

    @property
    def backend(self) -> str:
        """The batched kernel that steps the envs: ``"numba"`` (compiled, the default install) or ``"numpy"``."""
        return batched.backend()

    @property
    def selected_names(self) -> list[str]:
        """Names of the 8 actuated joints, in action order."""
        return [JOINT_NAMES[i] for i in self.case.selected]

    # --- Gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Start episodes (all envs, or those of ``options["reset_mask"]``); env i gets seed s + i.

        Args:
            seed: None, an int s (env i: s + i) or a list of N seeds (None entries keep the generator).
            options: None, or ``{"reset_mask": (N,) bool}``.

        Returns:
            (observations (N, 33), info dict of arrays with ``_key`` masks).

        Raises:
            ValueError: another option, or a seed list of the wrong length.
        """
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, bool)), dtype=bool)
        if options:
            raise ValueError(f"{ENV_ID} takes no reset options but reset_mask, got {sorted(options)}")
        if isinstance(seed, int):
            super().reset(seed=seed)
            seed = [seed + i for i in range(self.num_envs)]
        if seed is not None:
            if len(seed) != self.num_envs:
                raise ValueError(f"seed list has {len(seed)} entries for {self.num_envs} envs")
            for i, s in enumerate(seed):
                if s is not None and mask[i]:
                    self._rngs[i] = seeding.np_random(s)[0]
        self._restart(mask)
        self._autoreset[mask] = False
        return self._obs.copy(), self._info(mask, np.zeros(self.num_envs, bool), {})

    def step(self, actions):
        """Step every env one control period (resetting those whose episode ended on the previous call).

        Args:
            actions: (N, 8) values in [-1, 1], rows in the order of ``selected_names``.

        Returns:
            (observations (N, 33), rewards (N,), terminations (N,), truncations (N,), info).

        Raises:
            ValueError: actions that are not real numbers (bool, complex, str or object dtype), of the wrong shape,
                with a NaN or infinite entry, or outside [-1, 1] (the single env's check; the message names env and joint).
        """
        a = self.task.check_action(actions, shape=(self.num_envs, self.case.selected.size), names=self.selected_names)
        reset = self._autoreset.copy()
        run = ~reset
        command = self._torques(run, a)
        bad_tau = run & ~np.all(np.isfinite(command), -1)  # the residual tracker failed: nothing is simulated
        command[bad_tau] = 0.0
        tau_sel, saturated = self.task.limit_torque(command)  # the single env's rule: clipped at the case's limit
        finite, drift = self._simulate(run & ~bad_tau, tau_sel)
        self._steps[run] += 1
        self._set_start(reset)
        diag, L_world = self._measure()
        self._L0[reset] = L_world[reset]
        self._f0[reset] = diag["transverse_fraction"][reset]
        step = self._judge(run, finite, bad_tau, diag)
        self._f_prev = diag["transverse_fraction"].copy()  # a diverged env's is that of its kept state
        self._update_obs(reset | (run & finite & ~bad_tau), diag)
        term = step.pop("terminated")
        trunc = (~term) & run & (self._steps >= self.task.n_steps)
        ctrl = self.task.ctrl_reward(tau_sel)
        rewards = np.where(run, step["reward_progress"] + ctrl + step["reward_termination"], 0.0)  # the single env's order
        l0 = np.linalg.norm(self._L0, axis=-1)
        step.update(reward_ctrl=ctrl, torque=tau_sel, saturated=saturated, closure_drift=drift[0], velocity_drift=drift[1],
                    momentum_drift=np.linalg.norm(L_world - self._L0, axis=-1) / np.where(l0 > 0, l0, 1.0))
        self._autoreset = term | trunc
        info = self._info(np.ones(self.num_envs, bool), run, step)
        ended = term | trunc
        if ended.any():
            info["is_success"] = self.task.is_success(diag["transverse_fraction"], term) & ended
            info["_is_success"] = ended
        return self._obs.copy(), rewards, term, trunc, info

    # --- internals -----------------------------------------------------------------------------
    def _start_states(self, idx: np.ndarray) -> batched.BatchState:
        """Starting states of the envs idx, with the tumble noise drawn from each env's generator."""
        st, s, sel, n = self.state0, self.task.tumble_noise, self.case.selected, idx.size
        if self.scenario == "captures":  # a new capture of the case's family per env (envs.task.capture_start)
            starts = [capture_start(self.nominal_model, self.case, self.capture_seed, self._rngs[i]) for i in idx]
            rows = lambda name: np.array([getattr(x, name) for x in starts], float)  # noqa: E731
            return batched.BatchState(rows("base_pos"), rows("base_quat"), rows("theta"), rows("nu"))
        nu = np.tile(st.nu, (n, 1))
        if s > 0.0:
            draws = np.array([np.concatenate([self._rngs[i].uniform(-1.0, 1.0, 3), self._rngs[i].uniform(-1.0, 1.0, sel.size)])
                              for i in idx])
            w = st.base_omega + s * np.linalg.norm(st.base_omega) * draws[:, :3]
            rates = st.theta_dot[sel] + s * np.abs(st.theta_dot[sel]).max() * draws[:, 3:]
            nu[:, NU_BASE_ANGULAR] = w
            nu[:, NU_JOINTS] = rates @ self._nullspace.T
        one = lambda a: np.tile(np.asarray(a, float), (n, 1))  # noqa: E731
        return batched.BatchState(one(st.base_pos), one(st.base_quat), one(st.theta), nu)

    def _set_start(self, mask: np.ndarray) -> None:
        """Put the envs of mask at their starting states (not measured yet)."""
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        self._s.assign(idx, self._start_states(idx))
        self._fr = None
        self._steps[idx] = 0
        if self._tracker is not None:
            self._tracker.reset(mask)

    def _restart(self, mask: np.ndarray) -> None:
        """Put the envs of mask at their starting states and refresh their observation and diagnostics.

        Only the restarted envs are measured when the others' measures are current (the same-step reset of
        ``envs.sb3``: a few envs of the batch); each env's measure is its own, so the numbers are the same.
        """
        self._set_start(mask)
        diag, L_world = self._measure() if mask.all() or not self._diag else self._measure_rows(np.flatnonzero(mask))
        self._L0[mask] = L_world[mask]
        self._f_prev[mask] = diag["transverse_fraction"][mask]
        self._f0[mask] = self._f_prev[mask]
        self._update_obs(mask, diag)

    def _measure(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Diagnostics (N,) of the current states, and the angular momentum about the CM (N, 3) in the inertial frame."""
        s = self._s
        if self._fr is None and not batched.COMPILED:
            self._fr = K.forward(self.model, s.theta)  # kept for the next step's first RK4 stage
        m = batched.spin_report(self.model, s, self._fr)
        diag = {"time": self._steps * self.control_dt, **{key: getattr(m, key) for key in _MEASURES}}
        self._diag, self._L_world = diag, m.momentum
        return diag, m.momentum

    def _measure_rows(self, idx: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """``_measure`` with only the envs idx measured again (the others keep their last measures)."""
        m = batched.spin_report(self.model, self._s.rows(idx))
        diag = {k: v.copy() for k, v in self._diag.items()}
        diag["time"] = self._steps * self.control_dt
        for key in _MEASURES:
            diag[key][idx] = getattr(m, key)
        L_world = self._L_world.copy()
        L_world[idx] = m.momentum
        self._diag, self._L_world = diag, L_world
        return diag, L_world

    def _update_obs(self, mask: np.ndarray, diag: dict[str, np.ndarray]) -> None:
        s = self._s
        obs = self.task.observation(s.nu[mask][:, NU_BASE_ANGULAR], s.theta[mask], s.nu[mask][:, NU_JOINTS], self._steps[mask],
                                    diag["momentum_angle"][mask])
        self._obs[mask] = obs

    def _torques(self, run: np.ndarray, a: np.ndarray) -> np.ndarray:
        """(N, 8) torques of the selected joints (zero where not run), N m; the tracker's added in the residual mode."""
        tau_sel = np.zeros_like(a)
        idx = np.flatnonzero(run)
        if idx.size:
            s = self._s
            theta, nu = s.theta[idx], s.nu[idx]
            tracker = None if self._tracker is None else (lambda: self._tracker.torque(
                idx, theta, nu, self._steps[idx] * self.control_dt, self.control_dt))
            tau_sel[idx] = self.task.command(self.action_mode, a[idx], model=self.nominal_model, theta=theta, nu=nu,
                                             tracker=tracker)
        return tau_sel

    def _simulate(self, sim: np.ndarray, tau_sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance the envs of sim (N,) one control period; a diverged env keeps its last finite state.

        Returns:
            ((N,) False where the state diverged, (2, N) closure and velocity drift of the step).
        """
        n = self.num_envs
        idx = np.flatnonzero(sim)
        finite = np.ones(n, dtype=bool)
        drift = np.zeros((2, n))
        if idx.size == 0:
            return finite, drift
        tau = np.zeros((idx.size, N_JOINTS))
        tau[:, self.case.selected] = tau_sel[idx]
        fr = batched.frame_rows(self._fr, idx) if self._fr is not None and not batched.COMPILED else None
        new, _, rep = batched.advance(self.model, self._s.rows(idx), tau, self.control_dt, self.case.remaining,
                                      substep=self.substep, fr=fr)
        ok = np.all(np.isfinite(new.theta), -1) & np.all(np.isfinite(new.nu), -1)
        self._s.assign(idx[ok], new.rows(ok))
        finite[idx[~ok]] = False
        drift[:, idx] = rep.drift_pos, rep.drift_vel
        self._fr = None
        return finite, drift

    def _judge(self, run: np.ndarray, finite: np.ndarray, bad_tau: np.ndarray, diag: dict[str, np.ndarray]) -> dict:
        """Termination reasons, progress and penalty of the envs of run (the single env's rules, in its order)."""
        s = self._s
        weld, out, fast = self.task.violations(s.theta, s.nu[:, NU_JOINTS], diag["weld_pos"], diag["weld_rot"])
        reason = np.full(self.num_envs, "", dtype=object)
        for i in np.flatnonzero(run & (weld | out.any(-1) | fast.any(-1))):
            reason[i] = self.task.reason(bool(weld[i]), out[i], fast[i])
        reason[run & ~finite] = "non_finite"
        reason[bad_tau] = "non_finite_torque"
        terminated = run & (reason != "")
        physical = finite & ~bad_tau
        progress = np.where(run & physical, self.task.progress(self._f_prev, diag["transverse_fraction"], self._f0), 0.0)
        return {"reward_progress": progress, "reward_termination": np.where(terminated, -self.task.termination_penalty, 0.0),
                "termination_reason": reason, "terminated": terminated}

    def _info(self, diag_mask: np.ndarray, step_mask: np.ndarray, extra: dict[str, np.ndarray]) -> dict:
        info: dict[str, np.ndarray] = {}
        for k, v in self._diag.items():
            info[k], info["_" + k] = np.where(diag_mask, v, 0.0) if k != "time" else v.copy(), diag_mask.copy()
        for k in _STEP_KEYS:
            if k in extra:
                info[k], info["_" + k] = extra[k], step_mask.copy()
        return info

    def close_extras(self, **kwargs) -> None:
        """Nothing to release (no renderer, no worker)."""


__all__ = ["DualArmDetumbleVectorEnv"]
