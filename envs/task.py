"""The task of DualArmDetumble-v0 on plain arrays: options, spaces, observation, reward, termination, success.

dm_control's split: the plant (MuJoCo ``Plant`` or the batched analytic model) holds the world; this
``Task`` holds what the single env and the batched env both measure and decide, on arrays with an
optional leading batch axis. No MuJoCo here.

The options are checked here too, once for both envs (issue 27): ``check_options`` (case, plan, modes,
render mode), ``Task.build`` (the numbers: finite reals, no bool), ``env_plan`` (a given plan belongs to the
case in every action mode), ``Task.check_action`` (real, finite, shaped, in [-1, 1]), and the batch's own
``check_num_envs`` (with a memory estimate) and ``check_substep``. Each refusal is a ``ValueError`` naming the
keyword, at construction.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import sys
from collections.abc import Callable

import numpy as np
from gymnasium import spaces

from mjdetumble.analytic.initial import InitialState
from mjdetumble.control.computed_torque import HOLD_MODES
from mjdetumble.model.cases import AUTO, Case, load_case
from mjdetumble.model.params import JOINT_NAMES, N_JOINTS
from mjdetumble.planning.plan_file import Plan, PlanError
from mjdetumble.util.timing import TIME_EPS, whole_steps

ENV_ID = "DualArmDetumble-v0"
ENV_ID_V1 = "DualArmDetumble-v1"
ACTION_MODES = ("torque", "residual", "velocity")  # the keys of ACTION_MODE_TABLE (below)
REWARDS = ("telescoping", "log")  # v0's f(s) - f(s'), v1's orders of magnitude of uniaxiality
SCENARIOS = ("case", "captures")  # the case's own start (with tumble_noise), or a random capture of its family per reset
# (rad/s) velocity mode: the joint-rate setpoint at |a| = 1. The shipped plans' selected joints move at up to 0.15 rad/s
# (Case 1) and 0.69 rad/s (Case 2's H9, a 1 s burst); the captures start at 0.01-0.2 rad/s
RATE_SCALE = 0.25
# (Seconds) velocity mode: time constant of the rate loop, theta_ddot = (rate setpoint - rate) / RATE_TIME_CONSTANT;
# five control periods (at 0.1 s the held loop stays well damped: gain * period = 0.2). Zero action brakes the
# joints with this time constant (the hold test brakes in 0.25-1 s)
RATE_TIME_CONSTANT = 0.5
# v1: the return lost by an episode whose applied torques sit at the joints' physical limit throughout (the control
# cost is mean((tau / L)^2) * this / n_steps): a tenth of the return of a success, and below the termination penalty
# whatever the policy does, so saving control cost never pays for ending an episode early
CTRL_BUDGET_V1 = 0.1
HELD_OUT_CAPTURE_SEED = 1000  # captures scenario: the capture seed of the held-out evaluation starts (training uses 0)
ANALYTIC = "analytic"  # the integrator preset of the analytic closed-chain model (the batched env's physics)

CONTROL_DT = 0.1  # (Seconds) control period: one env step
TORQUE_LIMIT = 10.0  # (N m) torque at |action| = 1
CTRL_COST_WEIGHT = 1e-3  # (1/s) weight of the squared normalized torque
TERMINATION_PENALTY = 1.0  # (dimensionless) reward subtracted when the episode terminates
RANGE_MARGIN = 0.01  # (rad) tolerance on the selected joints' case range
REMAINING_RANGE = math.pi  # (rad) bound of the remaining joints about their initial angles
RATE_LIMIT = 10.0  # (rad/s) bound on every joint rate
WELD_POS_LIMIT = 1e-3  # (m) bound on the weld position residual
WELD_ROT_LIMIT = 1e-2  # (rad) bound on the weld rotation residual
SUCCESS_THRESHOLD = 1e-4  # (dimensionless) final transverse fraction of a success: sqrt of the planner's goal J < 1e-8
# (dimensionless) largest tumble_noise: a spread of 1 already lets each base rate and selected joint rate change by up
# to its own size (the largest), so the start can stop or double a rate; beyond it the start is another tumble, not a
# perturbed case, and the closure's remaining rates grow without bound (1e6 gives rates of 1e5 rad/s)
TUMBLE_NOISE_MAX = 1.0

# observation layout: name -> slice (see the single env's class docstring)
OBSERVATION_LAYOUT: dict[str, slice] = {
    "base_omega": slice(0, 3),
    "joint_angles": slice(3, 3 + N_JOINTS),
    "joint_rates": slice(3 + N_JOINTS, 3 + 2 * N_JOINTS),
    "time_left": slice(3 + 2 * N_JOINTS, 4 + 2 * N_JOINTS),
    "momentum_angle": slice(4 + 2 * N_JOINTS, 5 + 2 * N_JOINTS),
}
OBS_SIZE = 5 + 2 * N_JOINTS
# (dimensionless) share of the machine's RAM the batched env may plan to use (``check_num_envs``); the rest is the
# learner's, the OS's and the other processes'
MEMORY_FRACTION = 0.5
MEMORY_FALLBACK = 8 * 2**30  # (bytes) the budget where the RAM cannot be read (no os.sysconf)


def _show(v, limit: int = 80) -> str:
    """The type and repr of a refused value, the repr cut at limit characters (an int of 400 digits)."""
    r = repr(v)
    return f"{type(v).__name__} {r if len(r) <= limit else r[:limit] + '...'}"


def _real(v) -> bool:
    """True for a real number that is not a bool (numpy's bool_ is not a numbers.Real either)."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _finite(v) -> bool:
    """math.isfinite that says False, not OverflowError, for an int beyond the floats (10**400)."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def check_number(name: str, v, *, positive: bool) -> None:
    """ValueError unless v is a finite real number > 0 (positive) or >= 0: no bool, str, array, NaN or inf."""
    ok = _real(v) and _finite(v) and (v > 0 if positive else v >= 0)
    if not ok:
        got = _show(v) if not _real(v) or len(repr(v)) > 80 else repr(v)
        raise ValueError(f"{name} must be a finite number {'> 0' if positive else '>= 0'}, got {got}")


def torque_limits(torque_limit, n: int) -> np.ndarray:
    """(n,) the action scale from a scalar or an (n,) array of finite numbers > 0 (no bools, no strings).

    Raises:
        ValueError: another shape or type, or a value that is not finite and positive.
    """
    try:
        a = np.asarray(torque_limit) if not isinstance(torque_limit, (str, bytes)) else None
    except (ValueError, TypeError):  # a ragged nesting
        a = None
    ok_type = a is not None and a.dtype.kind in "iuf"
    if not ok_type or a.shape not in ((), (n,)):
        got = (_show(torque_limit) if a is None or a.ndim == 0 else f"dtype {a.dtype}" if not ok_type
               else f"shape {a.shape}")
        raise ValueError(f"torque_limit must be a number or ({n},) numbers (N m at |a| = 1), got {got}")
    lim = np.broadcast_to(a.astype(float), (n,)).copy()
    if not (np.all(np.isfinite(lim)) and np.all(lim > 0)):
        raise ValueError(f"torque_limit must be positive and finite (scalar or ({n},)), got {torque_limit!r}")
    return lim


def check_choice(name: str, value, choices) -> None:
    """ValueError unless value is one of choices (strings: a value of another type is refused, never hashed)."""
    if not isinstance(value, str) or value not in choices:
        listed = sorted(choices) if isinstance(choices, dict) else list(choices)
        got = repr(value) if isinstance(value, str) else _show(value)
        raise ValueError(f"unknown {name} {got}; choose from {listed}")


def has_display() -> bool:
    """A window can be opened: macOS and Windows, or an X11 / Wayland display named in the environment."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_render_mode(render_mode, render_modes, *, env: str = ENV_ID) -> None:
    """ValueError unless render_mode is None or one of render_modes, and ``"human"`` only with a display.

    The display is checked here, at construction, because without one GLFW (MuJoCo's viewer, opened at the
    first ``reset``) aborts the interpreter: no exception to catch.
    """
    if render_mode is None:
        return
    modes = list(render_modes)
    if not isinstance(render_mode, str) or render_mode not in modes:
        allowed = f"None or one of {modes}" if modes else "None (this env does not render)"
        got = repr(render_mode) if isinstance(render_mode, str) else _show(render_mode)
        raise ValueError(f"{env}: render_mode must be {allowed}, got {got}")
    if render_mode == "human" and not has_display():
        raise ValueError(
            f"{env}: render_mode='human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set (MuJoCo's "
            "viewer would abort the interpreter); use render_mode='rgb_array' for frames, or run under a display"
        )


def check_case(case) -> Case:
    """The case of a ``case`` option: a ``Case``, a packaged case name or number, or a case TOML path.

    Raises:
        ValueError: another type (a bool, a float, None), an empty name, or a case ``load_case`` refuses (``CaseError``).
    """
    if isinstance(case, Case):
        return case
    integral = isinstance(case, numbers.Integral) and not isinstance(case, (bool, np.bool_))
    if not (integral or isinstance(case, (str, os.PathLike))) or (isinstance(case, str) and not case.strip()):
        raise ValueError(f"case must be a packaged case name or number, a case TOML path or a Case, got {_show(case)}")
    return load_case(int(case) if integral else case)


def check_plan(plan) -> None:
    """ValueError unless plan is None, a ``Plan`` or a plan file path (a non-empty str or a path)."""
    ok = plan is None or isinstance(plan, (Plan, os.PathLike)) or (isinstance(plan, str) and plan.strip() != "")
    if not ok:
        raise ValueError(f"plan must be None (the plan shipped for the case), a plan file path or a Plan, got {_show(plan)}")


def env_plan(case: Case, model, plan, action_mode: str, *, shipped: bool = True) -> tuple[Plan | None, str]:
    """The plan of an env, by the one rule of both envs.

    A given plan (a ``Plan`` or a file) is checked against the case and the model in every action mode, so
    a plan of another case, model or trajectory family is refused even where it would not be tracked; the
    residual mode needs a plan (the given one or the one shipped for the case).

    Args:
        case: the env's case.
        model: the nominal analytic model.
        plan: the ``plan`` option (``check_plan``).
        action_mode: the env's action mode.
        shipped: with no plan given in the torque mode, load the case's shipped plan anyway (the single env's
            reference policy uses it); False: leave it (the batched env does not use it).

    Returns:
        (the plan or None, why there is none: "" when there is one).

    Raises:
        PlanError: a given plan that does not belong to the case (its reason), or no plan for the residual mode.
    """
    from envs.reference import plan_for  # lazily: the planning problem is not needed by a torque-mode env without plan

    check_plan(plan)
    if plan is None and action_mode != "residual" and not shipped:
        return None, "no plan loaded (the torque mode without a plan)"
    try:
        return plan_for(case, model, plan), ""
    except PlanError as exc:
        if plan is not None or action_mode == "residual":
            raise
        return None, str(exc)


def check_substep(substep, control_dt: float, *, default: float) -> float:
    """The RK4 sub-step of the analytic model: control_dt / n for a whole number n >= 1.

    Args:
        substep: the option: None, or a sub-step in s that divides control_dt into whole steps (at most control_dt).
        control_dt: the control period, s (checked).
        default: the largest sub-step taken for None: control_dt is split into ceil(control_dt / default) equal
            sub-steps (``batched.advance``'s rule).

    Returns:
        The sub-step, s: control_dt / n exactly, so ``batched.advance`` takes the n sub-steps checked here.

    Raises:
        ValueError: not a finite number > 0, longer than control_dt, or not dividing it into whole steps.
    """
    if substep is None:
        return control_dt / max(1, int(np.ceil(control_dt / default - 1e-9)))
    check_number("substep", substep, positive=True)
    if substep > control_dt * (1.0 + TIME_EPS):
        raise ValueError(f"substep ({substep:g} s) must not exceed control_dt ({control_dt:g} s): it is a sub-step of "
                         "one control period")
    try:
        n = whole_steps(control_dt, float(substep), "control_dt", step_name="substep")
    except ValueError as exc:
        raise ValueError(f"substep ({substep:g} s) must divide control_dt ({control_dt:g} s) into whole steps: {exc}") from None
    return control_dt / n


def memory_budget() -> int:
    """Bytes the batched env may plan to allocate: ``MEMORY_FRACTION`` of the machine's RAM (``MEMORY_FALLBACK`` unknown)."""
    try:
        ram = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return MEMORY_FALLBACK
    return int(MEMORY_FRACTION * ram) if ram > 0 else MEMORY_FALLBACK


def check_num_envs(num_envs, bytes_per_env: int | None = None, *, budget: int | None = None) -> int:
    """The number of envs of a batch: a positive int (no bool, no float) whose memory estimate fits the budget.

    Args:
        num_envs: the option.
        bytes_per_env: the env's estimate of what one env of the batch allocates (None: no memory check).
        budget: bytes allowed (None: ``memory_budget()``).

    Raises:
        ValueError: not a positive integer, or num_envs * bytes_per_env above the budget (the estimate in the message).
    """
    if isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
        raise ValueError(f"num_envs must be a positive int, got {_show(num_envs)}")
    n = int(num_envs)
    if bytes_per_env is None:
        return n
    budget = memory_budget() if budget is None else int(budget)
    need = n * int(bytes_per_env)
    if need > budget:
        raise ValueError(
            f"num_envs={n} needs about {need / 2**30:.3g} GiB ({int(bytes_per_env)} bytes per env: its state, observation, "
            f"spaces, generator and one step's work arrays), above the budget of {budget / 2**30:.3g} GiB "
            f"({MEMORY_FRACTION:g} of this machine's RAM: envs.task.memory_budget); at most "
            f"{budget // int(bytes_per_env)} envs"
        )
    return n


def check_options(*, case, plan, action_mode, integrator, integrators, hold, render_mode, render_modes,
                  env: str = ENV_ID) -> Case:
    """The checks of both envs on the options that are not numbers (``Task.build`` checks those): the loaded case.

    Raises:
        ValueError: an unknown action mode, integrator preset, hold or render mode, ``"human"`` without a display,
            a case or plan of another type, or a case that ``load_case`` refuses.
    """
    check_modes(action_mode=action_mode, integrator=integrator, integrators=integrators, hold=hold)
    check_render_mode(render_mode, render_modes, env=env)
    check_plan(plan)
    return check_case(case)


@dataclasses.dataclass(frozen=True)
class Task:
    """Everything of DualArmDetumble-v0 that is not the plant (see ``Task.build`` for the arguments).

    Attributes:
        case: the case.
        torque_limit: (8,) N m at |a| = 1 (the action scale), at most ``joint_limit``.
        joint_limit: (8,) the selected joints' physical torque limits, N m: the case's ``[limits]``
            (``Case.joint_torque_limit``, also the MuJoCo motors' ``forcerange``); ``limit_torque`` clips there.
        control_dt: s per env step.
        n_steps: env steps of an episode (truncation).
        episode_time: T + coast, s.
        lo: (14,) lower joint bounds, rad.
        hi: (14,) upper joint bounds, rad.
        ctrl_cost_weight: 1/s.
        termination_penalty: dimensionless.
        rate_limit: rad/s.
        weld_pos_limit: m.
        weld_rot_limit: rad.
        tumble_noise: relative spread of the start (0: deterministic), at most ``TUMBLE_NOISE_MAX``.
        reward: ``"telescoping"`` (v0) or ``"log"`` (v1), see ``progress`` and ``ctrl_reward``.
        rate_scale: velocity mode, rad/s at |a| = 1.
        rate_time_constant: velocity mode, s.
    """

    case: Case
    torque_limit: np.ndarray
    joint_limit: np.ndarray
    control_dt: float
    n_steps: int
    episode_time: float
    lo: np.ndarray
    hi: np.ndarray
    ctrl_cost_weight: float
    termination_penalty: float
    rate_limit: float
    weld_pos_limit: float
    weld_rot_limit: float
    tumble_noise: float
    reward: str = "telescoping"
    rate_scale: float = RATE_SCALE
    rate_time_constant: float = RATE_TIME_CONSTANT

    @classmethod
    def build(cls, case: Case, state0: InitialState, *, torque_limit, control_dt, coast, tumble_noise, ctrl_cost_weight,
              termination_penalty, range_margin, remaining_range, rate_limit, weld_pos_limit, weld_rot_limit,
              reward: str = "telescoping", rate_scale: float = RATE_SCALE,
              rate_time_constant: float = RATE_TIME_CONSTANT, range_rad: float | None = None) -> Task:
        """Check the options and derive the bounds and the episode length.

        Raises:
            ValueError: an option out of its domain, a ``torque_limit`` (the action scale) above the case's
                joint-torque limit, or T + coast not a multiple of control_dt.
        """
        check_choice("reward", reward, REWARDS)
        for name, v in (("control_dt", control_dt), ("rate_limit", rate_limit), ("weld_pos_limit", weld_pos_limit),
                        ("weld_rot_limit", weld_rot_limit), ("remaining_range", remaining_range),
                        ("rate_scale", rate_scale), ("rate_time_constant", rate_time_constant)):
            check_number(name, v, positive=True)
        for name, v in (("coast", coast), ("tumble_noise", tumble_noise), ("ctrl_cost_weight", ctrl_cost_weight),
                        ("termination_penalty", termination_penalty), ("range_margin", range_margin)):
            check_number(name, v, positive=False)
        if rate_time_constant < control_dt * (1.0 - TIME_EPS):
            raise ValueError(f"rate_time_constant ({rate_time_constant:g} s) must be at least control_dt ({control_dt:g} s): "
                             "the velocity mode's torque is held over a control period, and a loop faster than that "
                             "oscillates (diverges below control_dt / 2)")
        if rate_scale > rate_limit:
            raise ValueError(f"rate_scale ({rate_scale:g} rad/s) must be at most rate_limit ({rate_limit:g} rad/s): a "
                             "setpoint beyond the rate bound ends the episode")
        if tumble_noise > TUMBLE_NOISE_MAX:
            raise ValueError(f"tumble_noise must be at most {TUMBLE_NOISE_MAX:g} (a spread of the start's own rates; beyond, "
                             f"the start is another tumble: envs.task.TUMBLE_NOISE_MAX), got {tumble_noise!r}")
        lim = torque_limits(torque_limit, case.selected.size)
        joint_limit = np.asarray(case.joint_torque_limit, float)[case.selected]
        over = lim > joint_limit
        if over.any():
            names = [JOINT_NAMES[j] for j in case.selected[over]]
            raise ValueError(
                f"torque_limit (the action scale, N m at |a| = 1) {lim[over].tolist()} exceeds the case's joint-torque "
                f"limit {joint_limit[over].tolist()} N m at {names} (the case file's [limits]); choose a torque_limit "
                "at most the case's limit, or a case with larger [limits]"
            )
        total = case.duration + float(coast)
        n_steps = whole_steps(total, float(control_dt), "case duration + coast", step_name="control period")
        sel, rest, th0 = case.selected, case.remaining, state0.theta
        # the selected joints' bound: the widest half-range a plan of the case may use (range_deg, or max_range_deg, or
        # the auto start's: Case.widest_range_rad; the packaged cases' is their range_deg), or the given one
        half = (case.widest_range_rad if range_rad is None else float(range_rad)) + float(range_margin)
        lo, hi = np.empty(N_JOINTS), np.empty(N_JOINTS)
        lo[sel], hi[sel] = th0[sel] - half, th0[sel] + half
        lo[rest], hi[rest] = th0[rest] - float(remaining_range), th0[rest] + float(remaining_range)
        return cls(case=case, torque_limit=lim, joint_limit=joint_limit, control_dt=float(control_dt), n_steps=n_steps,
                   episode_time=total, lo=lo, hi=hi, ctrl_cost_weight=float(ctrl_cost_weight),
                   termination_penalty=float(termination_penalty),
                   rate_limit=float(rate_limit), weld_pos_limit=float(weld_pos_limit), weld_rot_limit=float(weld_rot_limit),
                   tumble_noise=float(tumble_noise), reward=reward, rate_scale=float(rate_scale),
                   rate_time_constant=float(rate_time_constant))

    # --- spaces and observation ----------------------------------------------------------------
    def observation_space(self) -> spaces.Box:
        """Box((33,), float64): time left in [0, T + coast], momentum angle in [0, pi/2], the rest unbounded."""
        low, high = np.full(OBS_SIZE, -np.inf), np.full(OBS_SIZE, np.inf)
        low[OBSERVATION_LAYOUT["time_left"]], high[OBSERVATION_LAYOUT["time_left"]] = 0.0, self.episode_time
        low[OBSERVATION_LAYOUT["momentum_angle"]], high[OBSERVATION_LAYOUT["momentum_angle"]] = 0.0, math.pi / 2
        return spaces.Box(low=low, high=high, dtype=np.float64)

    def action_space(self) -> spaces.Box:
        """Box(-1, 1, (8,), float32)."""
        return spaces.Box(low=-1.0, high=1.0, shape=(self.case.selected.size,), dtype=np.float32)

    def observation(self, base_omega, theta, theta_dot, step_count, momentum_angle) -> np.ndarray:
        """(..., 33) observation from base rate (..., 3) rad/s, angles and rates (..., 14), steps (...), angle (...)."""
        base_omega = np.asarray(base_omega, float)
        obs = np.empty(base_omega.shape[:-1] + (OBS_SIZE,))
        lay = OBSERVATION_LAYOUT
        obs[..., lay["base_omega"]] = base_omega
        obs[..., lay["joint_angles"]] = theta
        obs[..., lay["joint_rates"]] = theta_dot
        obs[..., lay["time_left"]] = (self.episode_time * (self.n_steps - np.asarray(step_count)) / self.n_steps)[..., None]
        obs[..., lay["momentum_angle"]] = np.asarray(momentum_angle)[..., None]
        return obs

    # --- action, reward ------------------------------------------------------------------------
    def check_action(self, action, *, shape: tuple[int, ...], names: list[str]) -> np.ndarray:
        """The action as float64 of the given shape ((8,) or (N, 8)), checked the same way in both envs.

        Raises:
            ValueError: not an array of real numbers (a bool, complex, str or object dtype, or a ragged sequence),
                another shape, a NaN or infinite entry, or an entry outside [-1, 1]; the message names the
                entries (env index and joint).
        """
        shape = tuple(shape)
        try:
            raw = np.asarray(action)
        except (ValueError, TypeError) as exc:  # a ragged nesting
            raise ValueError(f"{ENV_ID}: action must be an array of shape {shape} (joints {names}), got "
                             f"{type(action).__name__} that is not one: {exc}") from None
        if raw.dtype.kind not in "iuf":
            raise ValueError(f"{ENV_ID}: action must be real numbers (an integer or floating dtype, not bool, complex, "
                             f"str or object), got dtype {raw.dtype}")
        if raw.shape != shape:
            raise ValueError(f"{ENV_ID}: action must have shape {shape} (joints {names}), got {raw.shape}")
        a = np.asarray(raw, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            bad = ~np.isfinite(a)
            raise ValueError(f"{ENV_ID}: action has non-finite entries (NaN or inf) at {_entries(bad, names)}: "
                             f"{a[bad][:_SHOWN]}")
        bad = np.abs(a) > 1.0
        if bad.any():
            raise ValueError(f"{ENV_ID}: action outside [-1, 1] at {_entries(bad, names)}: {a[bad][:_SHOWN]} "
                             "(scale is torque_limit)")
        return a

    def command(self, action_mode: str, a: np.ndarray, *, model, theta: np.ndarray, nu: np.ndarray,
                tracker: Callable | None = None) -> np.ndarray:
        """The commanded torques (..., 8) N m of checked actions ``a`` in ``action_mode`` (``ACTION_MODE_TABLE``)."""
        return ACTION_MODE_TABLE[action_mode].command(self, a, model=model, theta=theta, nu=nu, tracker=tracker)

    def limit_torque(self, tau_sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The torques the joints apply: commanded torques (..., 8) N m clipped at +-``joint_limit``.

        The one rule of both envs (MuJoCo's ``forcerange`` clips at the same limit). NaN stays NaN (the
        envs refuse a non-finite command before clipping).

        Returns:
            ((..., 8) applied torques N m, (..., 8) bool: the command exceeded the limit, the joint saturated).
        """
        tau_sel = np.asarray(tau_sel, float)
        return np.clip(tau_sel, -self.joint_limit, self.joint_limit), np.abs(tau_sel) > self.joint_limit

    def ctrl_reward(self, tau_sel: np.ndarray) -> np.ndarray:
        """(...) the control cost of applied torques (..., 8) N m.

        telescoping (v0): -ctrl_cost_weight * control_dt * sum((tau / torque_limit)^2);
        log (v1): -ctrl_cost_weight * mean((tau / joint_limit)^2) / n_steps, so that ``ctrl_cost_weight`` is the
        return an episode at the joints' physical limits throughout would lose (default ``CTRL_BUDGET_V1``).
        """
        if self.reward == "log":
            return -self.ctrl_cost_weight * np.mean((tau_sel / self.joint_limit) ** 2, -1) / self.n_steps
        return -self.ctrl_cost_weight * self.control_dt * np.sum((tau_sel / self.torque_limit) ** 2, -1)

    def progress(self, f_prev, f_new, f0) -> np.ndarray:
        """(...) the progress reward of a step from transverse fraction f_prev to f_new, in an episode started at f0.

        telescoping (v0): f_prev - f_new (an episode's sum is f0 - f_end).
        log (v1): [log10 max(f_prev, g) - log10 max(f_new, g)] / log10(max(f0, 10 g) / g), g = SUCCESS_THRESHOLD:
        an episode's sum is the orders of magnitude of uniaxiality gained over those a success gains: 1 at success
        (f_end <= 1e-4) from any f0 >= 1e-3 (from 1e-4 < f0 < 1e-3 it is log10(f0 / g) < 1, from f0 <= g 0), about
        0.5 at f_end = 1e-2 from f0 near 1, 0 for no change, negative for a worse spin.
        """
        f_prev, f_new = np.asarray(f_prev, float), np.asarray(f_new, float)
        if self.reward == "telescoping":
            return f_prev - f_new
        g = SUCCESS_THRESHOLD
        scale = np.log10(np.maximum(np.asarray(f0, float), 10.0 * g) / g)
        return (np.log10(np.maximum(f_prev, g)) - np.log10(np.maximum(f_new, g))) / scale

    def is_success(self, f_final, terminated) -> np.ndarray:
        """(...) bool: the episode ended without termination and its final transverse fraction is below the threshold."""
        return np.logical_and(np.logical_not(terminated), np.asarray(f_final) < SUCCESS_THRESHOLD)

    # --- termination ---------------------------------------------------------------------------
    def violations(self, theta, theta_dot, weld_pos, weld_rot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Masks of the bounds (rows of a batch): weld (N,), joint range (N, 14), joint rate (N, 14)."""
        weld = (np.asarray(weld_pos) > self.weld_pos_limit) | (np.asarray(weld_rot) > self.weld_rot_limit)
        return weld, (theta < self.lo) | (theta > self.hi), np.abs(theta_dot) > self.rate_limit

    @staticmethod
    def reason(weld: bool, out: np.ndarray, fast: np.ndarray) -> str:
        """The termination reason of one state from its masks (weld, then range, then rate; "" if none)."""
        if weld:
            return "weld"
        if out.any():
            return "joint_range:" + ",".join(JOINT_NAMES[j] for j in np.flatnonzero(out))
        if fast.any():
            return "joint_rate:" + ",".join(JOINT_NAMES[j] for j in np.flatnonzero(fast))
        return ""


_SHOWN = 8  # entries a message lists


def _entries(mask: np.ndarray, names: list[str]) -> str:
    """The entries of mask named: "indices [1, 3] (joints H3, H6)" of one action, "env 0 joint H2, ..." of a batch."""
    idx = np.argwhere(mask)
    more = f" and {len(idx) - _SHOWN} more" if len(idx) > _SHOWN else ""
    if mask.ndim == 1:
        cols = idx[:_SHOWN, 0].tolist()
        return f"indices {cols} (joints {', '.join(names[j] for j in cols)}){more}"
    return ", ".join(f"env {i} joint {names[j]} [{i}, {j}]" for i, j in idx[:_SHOWN].tolist()) + more


def velocity_torque(model, selected: np.ndarray, theta: np.ndarray, nu: np.ndarray, a: np.ndarray, *,
                    rate_scale: float, rate_time_constant: float) -> np.ndarray:
    """The velocity mode's torques (..., 8) N m: the selected joints' rates driven to ``rate_scale * a``.

    theta_ddot = (rate_scale a - theta_dot) / rate_time_constant, realized through the mixed dynamics on the nominal
    analytic model at the measured state, tau = B22^-1 (theta_ddot - h2) (``control.computed_torque.computed_torque``
    with K_P = 0 and K_D = 1 / rate_time_constant): zero action brakes the joints with that time constant.

    Args:
        model: the nominal analytic model.
        selected: (8,) the actuated joints.
        theta: (..., 14) measured joint angles, rad.
        nu: (..., 20) measured quasi-velocities (the base CM velocity rows may be zeros: the joint rows do not use them).
        a: (..., 8) actions in [-1, 1].
        rate_scale: rad/s of the setpoint at abs(a) = 1.
        rate_time_constant: s.
    """
    from mjdetumble.analytic import batched
    from mjdetumble.analytic import dynamics as D
    from mjdetumble.analytic.state import joint_index
    from mjdetumble.control.computed_torque import computed_torque, law_on_blocks

    sel = np.asarray(selected, int)
    theta, nu = np.asarray(theta, float), np.asarray(nu, float)
    q2, q2_dot = theta[..., sel], nu[..., joint_index(sel)]
    zero = np.zeros_like(q2)
    rate, kd = rate_scale * np.asarray(a, float), 1.0 / rate_time_constant
    if batched.backend() == "numba":  # the compiled blocks (equal to the numpy path to roundoff: tests/test_env_v1.py)
        from mjdetumble.analytic.batched_numba import mixed_selected_batch

        h2, B22 = mixed_selected_batch(model, theta.reshape(-1, theta.shape[-1]), nu.reshape(-1, nu.shape[-1]), sel)
        shape = q2.shape
        return law_on_blocks(h2, B22, q2.reshape(-1, sel.size), q2_dot.reshape(-1, sel.size), q2.reshape(-1, sel.size),
                             rate.reshape(-1, sel.size), zero.reshape(-1, sel.size), kp=0.0, kd=kd).reshape(shape)
    h, B = D.condensed(D.tree_terms(model, theta, nu))
    return computed_torque(h, B, sel, q2, q2_dot, q2, rate, zero, kp=0.0, kd=kd)


def check_scenario(scenario, case: Case, *, action_mode: str, plan, tumble_noise) -> None:
    """The captures scenario's rules: a packaged case's family, no plan (the starts have none), no residual mode.

    Raises:
        ValueError: naming the keyword.
    """
    check_choice("scenario", scenario, SCENARIOS)
    if scenario != "captures":
        return
    from mjdetumble.model.cases import packaged_cases

    if case.name not in packaged_cases():
        raise ValueError(f"scenario='captures' draws random captures of a packaged case's family "
                         f"({packaged_cases()}), got case {case.name!r}")
    if ACTION_MODE_TABLE[action_mode].needs_plan or plan is not None:
        raise ValueError("scenario='captures': every reset draws a new start, which has no plan: the residual mode "
                         "and plan= need scenario='case'")
    check_number("tumble_noise", tumble_noise, positive=False)
    if tumble_noise:
        raise ValueError("scenario='captures' draws the start itself; tumble_noise applies to scenario='case'")


def capture_range_rad(case: Case) -> float:
    """The widest half-range, rad, of the captures of ``case``'s family (the captures scenario's joint bound).

    A capture is the case with an ``auto`` start (``model.captures``), so ``max_range_deg`` if the case gives one,
    else the auto start's 85 deg.
    """
    return dataclasses.replace(case, trajectory={**case.trajectory, "start": AUTO}).widest_range_rad


def check_capture_seed(capture_seed) -> int:
    """The captures scenario's capture seed: an integer >= 0 (0: the training starts; ``HELD_OUT_CAPTURE_SEED``)."""
    if isinstance(capture_seed, bool) or not isinstance(capture_seed, numbers.Integral) or capture_seed < 0:
        raise ValueError(f"capture_seed must be an integer >= 0, got {_show(capture_seed)}")
    return int(capture_seed)


def reset_capture_index(options, scenario: str, *, env: str = ENV_ID) -> int | None:
    """The capture index of ``reset``'s options (None: a capture drawn from the generator).

    ``options``: None or {}, or ``{"capture_index": k}`` (captures scenario: capture k of the capture seed, e.g.
    held-out start k).

    Raises:
        ValueError: another option, or capture_index outside the captures scenario or not an integer >= 0.
    """
    options = dict(options or {})
    k = options.pop("capture_index", None)
    if options:
        raise ValueError(f"{env} takes no reset options but capture_index, got {sorted(options)}")
    if k is None:
        return None
    if scenario != "captures":
        raise ValueError("reset option capture_index needs scenario='captures'")
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or k < 0:
        raise ValueError(f"reset option capture_index must be an integer >= 0, got {_show(k)}")
    return int(k)


def capture_start(model, case: Case, capture_seed: int, rng: np.random.Generator | None,
                  index: int | None = None) -> InitialState:
    """A random capture of ``case``'s family (``model.captures.draw_one``, the capture suite's distribution).

    Capture k of ``capture_seed``, k drawn from ``rng`` (the env's generator, seeded by ``reset(seed=...)``): the
    training starts use capture seed 0, the held-out evaluation starts ``HELD_OUT_CAPTURE_SEED``. Angles, joints
    and limits are the case's; the base rate, the selected rates and the base linear velocity are drawn; a draw whose
    closure is singular is drawn again (``draw_one``'s ``accept``).
    """
    from mjdetumble.analytic.initial import initial_state
    from mjdetumble.model.captures import draw_one

    states = []
    k = int(rng.integers(0, 2**31 - 1)) if index is None else int(index)
    draw_one(capture_seed, case.name, k, accept=lambda c: states.append(initial_state(model, c)))
    return states[-1]


@dataclasses.dataclass(frozen=True)
class ActionMode:
    """One action interface: how an action (..., 8) in [-1, 1] becomes the commanded torques (..., 8) N m.

    ``command(task, a, model=, theta=, nu=, tracker=)``: ``theta`` (..., 14) and ``nu`` (..., 20) the measured state,
    ``tracker`` a zero-argument callable giving the plan tracker's torques (..., 8) for those rows (None when the
    env has no tracker). Both envs call ``Task.command``, never a mode's code of their own: a new mode is one entry of
    ``ACTION_MODE_TABLE``.
    """

    name: str
    scale: str  # what abs(a) = 1 means, for the docs
    command: Callable
    needs_plan: bool = False  # the env builds the plan tracker (``tracker`` is given)


ACTION_MODE_TABLE = {m.name: m for m in (
    ActionMode("torque", "torque_limit N m",
               lambda task, a, **_: task.torque_limit * a),
    ActionMode("residual", "torque_limit N m added to the plan tracker's torque",
               lambda task, a, *, tracker, **_: task.torque_limit * a + tracker(), needs_plan=True),
    ActionMode("velocity", "rate_scale rad/s of the joint-rate setpoint",
               lambda task, a, *, model, theta, nu, **_: velocity_torque(
                   model, task.case.selected, theta, nu, a, rate_scale=task.rate_scale,
                   rate_time_constant=task.rate_time_constant)),
)}
assert tuple(ACTION_MODE_TABLE) == ACTION_MODES


def env_id(options: dict) -> str:
    """The registered id whose reward ``options`` use: v1 for the log reward, else v0 (same classes, same numbers)."""
    return ENV_ID_V1 if options.get("reward") == "log" else ENV_ID


def check_modes(*, action_mode: str, integrator: str, integrators, hold: str) -> None:
    """ValueError for an unknown action mode, integrator preset or hold."""
    check_choice("action_mode", action_mode, ACTION_MODES)
    check_choice("integrator", integrator, integrators)
    check_choice("hold", hold, HOLD_MODES)


__all__ = [
    "ACTION_MODES", "ANALYTIC", "ENV_ID", "MEMORY_FRACTION", "OBSERVATION_LAYOUT", "OBS_SIZE", "SUCCESS_THRESHOLD", "Task",
    "check_case", "check_choice", "check_modes", "check_num_envs", "check_number", "check_options", "check_plan",
    "check_render_mode", "check_substep", "env_plan", "has_display", "memory_budget", "ENV_ID_V1", "REWARDS", "SCENARIOS",
    "RATE_SCALE", "RATE_TIME_CONSTANT", "CTRL_BUDGET_V1", "HELD_OUT_CAPTURE_SEED", "check_scenario", "capture_start",
    "velocity_torque", "check_capture_seed", "reset_capture_index", "ActionMode", "ACTION_MODE_TABLE", "env_id",
    "capture_range_rad",
]
