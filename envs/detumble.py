"""DualArmDetumble-v0: post-capture detumbling by the dual-arm space robot as a Gymnasium MuJoCo environment."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gymnasium import utils
from gymnasium.error import ResetNeeded

from envs.mujoco_base import PlantMujocoEnv
from envs.reference import PlanTracker
from envs.task import (
    ACTION_MODE_TABLE,
    ACTION_MODES,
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
    check_options,
    check_scenario,
    env_plan,
    reset_capture_index,
)
from mjdetumble.analytic import batched
from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import InitialState, initial_state, state_from
from mjdetumble.analytic.spin import spin_measures
from mjdetumble.analytic.state import NU_BASE_LINEAR
from mjdetumble.model.cases import Case
from mjdetumble.model.params import JOINT_NAMES, N_JOINTS, load_model
from mjdetumble.planning.plan_file import Plan, PlanError
from mjdetumble.sim.plant import Plant
from mjdetumble.util.timing import whole_steps

# integrator presets: name -> (MuJoCo integrator name or None for the scene's, timestep in s or None for the scene's);
# "analytic" keeps the scene's options: MuJoCo is not stepped there
INTEGRATORS: dict[str, tuple[str | None, float | None]] = {
    "default": (None, None), "fast": ("RK4", 0.002), ANALYTIC: (None, None),
}


def make_plant(integrator: str) -> Plant:
    """The scene's plant with an integrator preset applied."""
    plant = Plant()
    integ, ts = INTEGRATORS[integrator]
    if integ is not None:
        import mujoco

        plant.mj.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integ.upper()}")
    if ts is not None:
        plant.mj.opt.timestep = ts
    return plant


def perturbed_start(model, st: InitialState, selected: np.ndarray, tumble_noise: float, rng) -> InitialState:
    """The start with the documented tumble noise drawn from rng (the class docstring's Starting State)."""
    s = tumble_noise
    if s == 0.0:
        return st
    w = st.base_omega + s * np.linalg.norm(st.base_omega) * rng.uniform(-1.0, 1.0, 3)
    rates = st.theta_dot[selected] + s * np.abs(st.theta_dot[selected]).max() * rng.uniform(-1.0, 1.0, selected.size)
    N = K.closure_nullspace(K.forward(model, st.theta), selected)
    nu = np.concatenate([st.nu[NU_BASE_LINEAR], w, N @ rates])
    return state_from(model, st.theta, nu, base_pos=st.base_pos, base_quat=st.base_quat)


class DualArmDetumbleEnv(PlantMujocoEnv, utils.EzPickle):
    """Detumbling a captured target with the dual-arm space robot (``DualArmDetumble-v0``).

    ## Description

    A free-floating base B1 holds a tumbling target B16 with two 7-joint arms (Arm-alpha H2..H8,
    Arm-beta H9..H15); two weld constraints close the kinematic loop, so the 14 joints have 8 degrees
    of freedom. There is no gravity and no external force: the angular momentum L about the system's
    CM is conserved and only the shape (the joint angles) can change where it points relative to the
    bodies. The task (Zhou et al. 2025) is to move the case's 8 selected joints within their ranges so
    that, at the end, the whole system spins about the maximum principal axis of its locked inertia
    (uniaxial rotation, no nutation). The plant is ``assets/scene.xml`` (``mjdetumble.sim.plant.Plant``);
    one env step holds the torques for ``control_dt`` seconds (several physics steps). With
    ``integrator="analytic"`` the analytic closed-chain model (``mjdetumble.analytic.batched``, the engine
    of the batched env ``envs.vector.DualArmDetumbleVectorEnv``) steps instead, and MuJoCo only shows
    and measures its state: train on it, evaluate on MuJoCo, with the same id.

    ## Action Space

    ``Box(-1, 1, (8,), float32)``: entry i is the torque of the case's i-th selected joint (the
    order of ``case.selected``, also ``env.selected_names``), normalized by ``torque_limit``:

    | mode | commanded torque of selected joint i, N m |
    | --- | --- |
    | ``"torque"`` (default) | c_i = torque_limit_i * a_i |
    | ``"residual"`` | c_i = u_CT,i + torque_limit_i * a_i, u_CT the paper's computed-torque tracker of the plan |
    | ``"velocity"`` (v1) | c = B22^-1 (theta_ddot - h2), theta_ddot_i = (rate_scale a_i - theta_dot_i) / rate_time_constant |

    In the velocity mode the action is a joint-rate setpoint (``rate_scale`` rad/s at abs(a) = 1) that the env
    realizes through the mixed dynamics on the nominal analytic model at the measured state, once per control
    period (``envs.task.velocity_torque``: the computed-torque law with K_P = 0 and K_D = 1 / rate_time_constant),
    in every preset and in the batched env alike: zero action brakes the selected joints (time constant
    ``rate_time_constant``) and then holds them at rest relative to the base.

    The joint applies tau_i = clip(c_i, -L_i, L_i), L_i the case's joint-torque limit (the case file's
    ``[limits]``, ``Case.joint_torque_limit``: 250 N m on the packaged cases), in every preset (the
    MuJoCo motors' ``forcerange`` is set to the same L; ``envs.task.Task.limit_torque`` is the one rule
    of this env and the batched one). ``torque_limit`` may not exceed L (``ValueError`` at
    construction), so the clip binds only in the residual mode, when u_CT + torque_limit * a passes L;
    ``info["saturated"]`` says where. The six remaining joints are passive (zero torque). For ``case1``:

    | index | joint | MJCF actuator | arm |
    | --- | --- | --- | --- |
    | 0 | H2 | motor_H2 | alpha |
    | 1 | H3 | motor_H3 | alpha |
    | 2 | H4 | motor_H4 | alpha |
    | 3 | H6 | motor_H6 | alpha |
    | 4 | H7 | motor_H7 | alpha |
    | 5 | H8 | motor_H8 | alpha |
    | 6 | H9 | motor_H9 | beta |
    | 7 | H12 | motor_H12 | beta |

    (``case2`` selects H2..H9.) u_CT = B22^-1 (theta_d_ddot + K_D e_dot + K_P e - h2)
    is ``mjdetumble.control.computed_torque.ComputedTorque`` on the nominal analytic model at the measured state, with
    the case's gains, updated once per env step and held as ``hold`` says; the reference theta_d(t) is
    the plan's trajectory until the case duration T, then the plan's final angles at rest (the lock).
    An action that is not real numbers (a bool, complex, str or object dtype), of the wrong shape, with a NaN or
    infinite entry, or outside [-1, 1] raises ``ValueError`` naming the entries (``envs.task.Task.check_action``,
    the batched env's check too).

    ## Observation Space

    ``Box((33,), float64)``; ``env.observation_layout`` names the slices:

    | index | observation | unit | MJCF element |
    | --- | --- | --- | --- |
    | 0, 1, 2 | base angular velocity, base frame x, y, z | rad/s | joint ``base_free`` (angular dofs) |
    | 3 .. 16 | joint angles H2 .. H15 | rad | hinge joints ``H2`` .. ``H15`` |
    | 17 .. 30 | joint rates H2 .. H15 | rad/s | hinge joints ``H2`` .. ``H15`` |
    | 31 | time left until truncation, T + coast - t, in [0, T + coast] | s | |
    | 32 | angle between L and the locked system's maximum principal axis p1, in [0, pi/2] | rad | |

    L is the angular momentum about the system CM and p1 the eigenvector of the largest moment of the
    inertia the system would have if its joints locked now (both from MuJoCo's data); the sign of p1
    does not matter. Index 32 is 0 exactly when locking now would give uniaxial rotation.

    ## Rewards

    With f(s) = |omega - p1 (p1 . omega)| / |omega| the transverse fraction of the base angular velocity
    omega in the locked system's current principal axes (0 for pure spin about p1; at the end of a
    maneuver with the joints at rest it is sqrt(J), J the paper's cost, eq. 40), the reward of a step
    from s to s' with applied (clipped) torques tau (N m, the 8 selected joints) is

        reward = reward_progress + reward_ctrl + reward_termination
        reward_progress    = f(s) - f(s')                (0 on a step ending with a MuJoCo warning or a
                                                          non-finite state: that state is not physical)
        reward_ctrl        = -ctrl_cost_weight * control_dt * sum_i (tau_i / torque_limit_i)^2
        reward_termination = -termination_penalty if the step terminates the episode, else 0

    The progress terms telescope: an episode's return is f(s_0) - f(s_end) minus the torque cost and
    the penalty, so it rewards the final spin, as the paper's cost does; ending early never pays
    (f <= 1 <= the default penalty). In the residual mode tau includes the tracker's torque. ``info``
    holds the three terms (they sum to the reward exactly), ``transverse_fraction`` (f(s')),
    ``momentum_angle`` (rad), ``time`` (s), ``torque`` ((8,) N m applied, after the clip), ``saturated``
    ((8,) bool, the command exceeded the case's limit L), ``weld_pos`` (m) and
    ``weld_rot`` (rad, the largest weld residuals) and ``termination_reason`` ("" while running);
    the ``info`` of ``reset`` has the diagnostic keys (``time`` to ``weld_rot``).

    With ``reward="log"`` (v1) the progress term measures orders of magnitude of uniaxiality, with g =
    ``SUCCESS_THRESHOLD`` = 1e-4 and f0 the episode's first f:

        reward_progress = [log10 max(f(s), g) - log10 max(f(s'), g)] / log10(max(f0, 10 g) / g)
        reward_ctrl     = -ctrl_cost_weight * mean_i (tau_i / L_i)^2 / n_steps      (L the case's joint limit)

    so an episode's progress sums to 1 at success (from any f0 >= 1e-3), about 0.5 at f_end = 1e-2 and 0.12 for the
    brake (zero action in the velocity mode, Case 1), and ``ctrl_cost_weight`` (v1: 0.1, ``task.CTRL_BUDGET_V1``)
    is what an episode at the joints' physical limits throughout would lose: less than the termination penalty,
    so saving control cost never pays for ending early (a spin that is about to worsen by more than the penalty's
    worth of progress still can). On the last step of an
    episode (terminated or truncated) ``info["is_success"]`` is True when the episode was not terminated
    and its final f is below ``envs.task.SUCCESS_THRESHOLD`` = 1e-4 (the planner's goal J < 1e-8).

    ## Starting State

    The case's closure-consistent initial state (``mjdetumble.analytic.initial.initial_state``): the selected
    joints' angles and rates and the base's attitude and velocities from the case file, the remaining
    joints from position and velocity closure, the target's pose and twist from the welds. With
    ``tumble_noise`` s > 0, drawn from ``np_random`` (seeded by ``reset(seed=...)``):

        base angular velocity   omega_b  <- omega_b + s |omega_b| u,            u ~ U[-1, 1]^3
        selected joint rates    q_dot_i  <- q_dot_i + s max_j |q_dot_j| v_i,    v_i ~ U[-1, 1]

    then the remaining joint rates and the target's twist are recomputed through velocity closure
    (``kinematics.closure_nullspace``), so the welds start satisfied; angles, base attitude and base CM
    velocity are unchanged. With ``scenario="captures"`` the start is instead a random capture of the case's
    family (``envs.task.capture_start``: the capture suite's distribution, ``mjdetumble.model.captures``), capture
    k of ``capture_seed`` with k drawn from ``np_random`` (or given: ``reset(options={"capture_index": k})``, the
    held-out starts with ``capture_seed=HELD_OUT_CAPTURE_SEED``); some captures cannot be held at all (docs/planning.md).
    ``reset`` rebuilds the whole MuJoCo state: episodes do not depend on
    earlier ones. Case 1's start has f = 0.984 and a momentum angle of 0.259 rad.

    ## Episode End

    Termination (``terminated=True``; ``info["termination_reason"]`` says which, checked in this order
    after every step):

    1. ``non_finite``: a non-finite position or velocity; ``non_finite_torque``: the residual tracker
       returned a non-finite torque (nothing is simulated).
    2. ``mujoco_warning:<names>``: MuJoCo raised a warning during the step (e.g. ``mjWARN_BADQACC``;
       MuJoCo has then reset its state).
    3. ``weld``: a weld position residual above ``weld_pos_limit`` or rotation residual above
       ``weld_rot_limit``.
    4. ``joint_range:<joints>``: a selected joint outside its case range widened by ``range_margin``
       (initial angle +- (range + range_margin); the range is the widest a plan of the case may use,
       ``Case.widest_range_rad``: ``range_deg`` for the packaged cases, ``max_range_deg`` if a case gives one, and
       85 deg for the captures scenario's auto-start captures), or a remaining joint (no case range) outside its
       initial angle +- ``remaining_range``.
    5. ``joint_rate:<joints>``: a joint rate above ``rate_limit`` in magnitude.

    With ``integrator="analytic"`` there are no MuJoCo warnings; ``non_finite`` then keeps the last finite
    state (its observation repeats), and ``weld`` means the closure projection failed.

    Truncation (``truncated=True``): after (T + coast) / control_dt steps, T the case duration
    (600 steps for Case 1 at the defaults). The truncation lives in the env, because its length depends
    on the case, ``control_dt`` and ``coast``: the id is registered without ``max_episode_steps``
    (``gymnasium.make`` adds no ``TimeLimit``).

    After the episode's end ``step`` raises ``gymnasium.error.ResetNeeded`` until ``reset`` (the batched env autoresets).

    ## Arguments

    Keyword-only; ``gymnasium.make("DualArmDetumble-v0", **kwargs)`` passes them on. Every one is checked at
    construction by the code the batched env shares (``envs.task.check_options`` and ``Task.build``): a bad value
    raises ``ValueError`` (``CaseError``, ``PlanError`` and ``RenderError`` are ValueErrors) naming the keyword; a
    number is a finite real (a bool is not one; NaN and inf are refused).

    | argument | default | meaning |
    | --- | --- | --- |
    | case | "case1" | packaged case name or number, a case TOML path, or a ``Case`` (no bool, float or None) |
    | plan | None | plan file or ``Plan`` of the tracker; None: the plan shipped for the case (if any); checked in every mode |
    | action_mode | "torque" | ``"torque"`` or ``"residual"`` (needs a plan) |
    | torque_limit | 10.0 | N m at abs(a) = 1, > 0, scalar or (8,), <= the case's ``[limits]`` (Case 1's plan peaks at 6 N m) |
    | control_dt | 0.1 | s per env step, a multiple of the physics timestep |
    | coast | 0.0 | s simulated after T (the reference policy holds the lock); T + coast a multiple of control_dt |
    | integrator | "default" | ``"default"``: the scene's RK4 at 0.5 ms; ``"fast"``: RK4 at 2 ms; ``"analytic"`` (see below) |
    | tumble_noise | 0.0 | s of the start's distribution in [0, 1] (0: the case's start; ``task.TUMBLE_NOISE_MAX``) |
    | ctrl_cost_weight | 1e-3 | 1/s, weight of the torque cost |
    | termination_penalty | 1.0 | subtracted on the terminating step |
    | range_margin | 0.01 | rad added to the selected joints' case range before terminating |
    | remaining_range | math.pi | rad, bound of the remaining joints about their initial angles |
    | rate_limit | 10.0 | rad/s, bound on every joint rate |
    | weld_pos_limit | 1e-3 | m, bound on the weld position residual |
    | weld_rot_limit | 1e-2 | rad, bound on the weld rotation residual |
    | hold | "predictive" | residual tracker's hold: ``"predictive"`` or ``"zoh"`` (``control.SampledHold``) |
    | render_mode | None | None, ``"rgb_array"`` or ``"human"`` (needs a display: DISPLAY or WAYLAND_DISPLAY) |
    | width | 480 | frame width, pixels, in [1, 1280] (the scene's offscreen buffer; checked at construction) |
    | height | 480 | frame height, pixels, in [1, 720] |
    | camera_name | "overview" | scene camera: ``"overview"``, ``"side"`` or ``"top"`` |
    | reward | "telescoping" | ``"telescoping"`` (v0's f(s) - f(s')) or ``"log"`` (v1: orders of magnitude, see Rewards) |
    | scenario | "case" | ``"case"``: the case's start; ``"captures"``: a random capture of the case's family per reset (below) |
    | capture_seed | 0 | captures: the starts' capture seed (0: training; ``task.HELD_OUT_CAPTURE_SEED``: held out) |
    | rate_scale | 0.25 | velocity mode: rad/s of the rate setpoint at abs(a) = 1, <= rate_limit (``task.RATE_SCALE``) |
    | rate_time_constant | 0.5 | velocity mode: s, rate loop time constant, >= control_dt; zero action brakes with it |

    ``scenario="captures"`` needs a packaged case and takes no plan, no residual mode and no ``tumble_noise``.
    A given ``plan`` of another case, model or trajectory family is refused in every action mode (the torque mode
    does not track it, but a wrong plan is a mistake: ``envs.task.env_plan``, the batched env's rule too).
    ``render_mode="human"`` with neither DISPLAY nor WAYLAND_DISPLAY set is a ``ValueError`` at construction
    (MuJoCo's viewer would make GLFW abort the interpreter at the first ``reset``).

    Integrators, measured on Case 1's reference episode with a 10 s coast (docs/env.md): ``"default"``
    largest weld residual 2.7e-10 m and 7.8e-8 rad, relative angular momentum drift 9.5e-12, final f
    1.15e-5; ``"fast"`` (timestep 2 ms; MuJoCo raises the welds' time constant to 2 timesteps, 4 ms)
    4.3e-9 m, 1.2e-6 rad, drift 1.5e-10, final f 1.27e-5, at about 3x the steps per second;
    on Case 2 (at ``control_dt=0.02``) it drifts more: 1.7e-7, welds 4.1e-7 m and 2.2e-4 rad.
    ``"analytic"``: nu_dot = h + B u of the analytic model, RK4 sub-steps of at most
    ``mjdetumble.analytic.batched.SUBSTEP`` = 0.05 s, each followed by the closure projection (docs/env.md
    measures it against ``"default"``: 2 s of smooth actions, joint angles within 1e-3 rad).

    ``gymnasium.make_vec("DualArmDetumble-v0", num_envs=N)`` gives the batched analytic env
    (``vectorization_mode="vector_entry_point"``, the default); ``vectorization_mode="sync"`` or ``"async"``
    vectorizes this class (any preset).

    Case 2's tracker needs up to 247 N m in its first 0.3 s (the shipped natural-start plan; the
    paper's family needed 1.6 kN m) and a short control period: ``case="case2", control_dt=0.02,
    torque_limit=250.0`` (``torque_limit`` also scales the torque cost; it may not exceed the case's
    250 N m limit) gives the reference a return of 0.979 and a final f of 6.4e-5 (docs/env.md); its
    plan moves the remaining joint H10 (Case 1's H15 by 1.08 rad) within the default ``remaining_range``.

    ## Version History

    * v0: initial version (observation of 33 entries, telescoping transverse-fraction reward).
      Issue 17 added, without changing observation, reward or episode end: the ``"analytic"`` preset,
      ``info["is_success"]``, and the batched env through the spec's ``vector_entry_point``.
      Issue 20 added, without changing the observation or the reward formula: the case's joint-torque
      limit L clips the applied torque in every preset (before, only MuJoCo's ``forcerange`` did, and
      ``info["torque"]`` and the torque cost used the unclipped command; the analytic preset and the
      batched env had no limit), ``info["saturated"]``, and a ``ValueError`` for a ``torque_limit`` above
      L. With the default ``torque_limit`` (10 N m) the clip never binds in the torque mode; in the
      residual mode only where u_CT + 10 a passes 250 N m (Case 2's first 0.3 s at full action).
      ``plan_for`` refuses a ``Plan`` of another trajectory family than the case's.
      Issue 16 added, for invalid use only: ``ResetNeeded`` on a step after the end; ``torque_limit``'s shape
      and type, ``tumble_noise`` <= 1, the render size and camera checked at construction.
      Issue 27, for invalid use only: the checks shared with the batched env (``envs.task``): an action of a bool,
      complex, str or object dtype is refused (a bool array used to pass as 0/1), ``render_mode="human"``
      without a display is a ``ValueError`` (it aborted the interpreter at ``reset``), a ``case``, ``plan``,
      mode or choice of another type is refused with its keyword.
    * v1 (issue 28, ``gymnasium.make("DualArmDetumble-v1")``): the same class with ``reward="log"``,
      ``action_mode="velocity"`` and ``ctrl_cost_weight=0.1`` (``envs.V1_DEFAULTS``); v0's defaults and numbers are
      unchanged. New keywords, also under v0: ``reward``, ``scenario`` (``"captures"``), ``capture_seed``,
      ``rate_scale``, ``rate_time_constant``, and the reset option ``capture_index``. The selected joints' bound is the
      case's widest range (``Case.widest_range_rad``): the packaged cases' is their ``range_deg``, so v0's numbers
      stand; a case file with ``max_range_deg`` or an auto start now bounds at that range, as its plans may move.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        *,
        case: str | int | Path | Case = "case1",
        plan: str | Path | Plan | None = None,
        action_mode: str = "torque",
        torque_limit: float | np.ndarray = TORQUE_LIMIT,
        control_dt: float = CONTROL_DT,
        coast: float = 0.0,
        integrator: str = "default",
        tumble_noise: float = 0.0,
        ctrl_cost_weight: float = CTRL_COST_WEIGHT,
        termination_penalty: float = TERMINATION_PENALTY,
        range_margin: float = RANGE_MARGIN,
        remaining_range: float = REMAINING_RANGE,
        rate_limit: float = RATE_LIMIT,
        weld_pos_limit: float = WELD_POS_LIMIT,
        weld_rot_limit: float = WELD_ROT_LIMIT,
        hold: str = "predictive",
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera_name: str = "overview",
        reward: str = "telescoping",
        scenario: str = "case",
        capture_seed: int = 0,
        rate_scale: float = RATE_SCALE,
        rate_time_constant: float = RATE_TIME_CONSTANT,
    ):
        options = dict(torque_limit=torque_limit, control_dt=control_dt, coast=coast, tumble_noise=tumble_noise,
                       ctrl_cost_weight=ctrl_cost_weight, termination_penalty=termination_penalty, range_margin=range_margin,
                       remaining_range=remaining_range, rate_limit=rate_limit, weld_pos_limit=weld_pos_limit,
                       weld_rot_limit=weld_rot_limit, reward=reward, rate_scale=rate_scale,
                       rate_time_constant=rate_time_constant)
        utils.EzPickle.__init__(self, case=case, plan=plan, action_mode=action_mode, integrator=integrator, hold=hold,
                                render_mode=render_mode, width=width, height=height, camera_name=camera_name,
                                scenario=scenario, capture_seed=capture_seed, **options)
        self.case: Case = check_options(case=case, plan=plan, action_mode=action_mode, integrator=integrator,
                                        integrators=INTEGRATORS, hold=hold, render_mode=render_mode,
                                        render_modes=type(self).metadata["render_modes"])
        check_scenario(scenario, self.case, action_mode=action_mode, plan=plan, tumble_noise=tumble_noise)
        self.scenario, self.capture_seed = scenario, check_capture_seed(capture_seed)
        self.analytic_model = load_model()
        self.state0: InitialState = initial_state(self.analytic_model, self.case)
        self.task = Task.build(self.case, self.state0, **options,
                               range_rad=capture_range_rad(self.case) if scenario == "captures" else None)
        self.action_mode, self.integrator = action_mode, integrator
        self._set_task_attributes(options)
        self._set_plan(plan, hold)
        self.plant = make_plant(integrator)
        self.plant.set_torque_limit(self.case.joint_torque_limit)  # the motors' forcerange: the case's [limits]
        from mjdetumble.sim.render import check_view  # lazily (GL settings); a size beyond the buffer is a fatal GL error
        check_view(self.plant.mj, width=width, height=height, camera=camera_name)
        frame_skip = whole_steps(self.control_dt, self.plant.timestep, "control_dt", step_name="physics timestep")
        self.metadata = {**type(self).metadata, "render_fps": int(round(1.0 / (frame_skip * self.plant.timestep)))}
        PlantMujocoEnv.__init__(
            self, self.plant, frame_skip, observation_space=self.task.observation_space(), render_mode=render_mode,
            width=width, height=height, camera_name=camera_name,
        )
        self._sel, self._rest = self.case.selected, self.case.remaining
        self._step_count = 0
        self._ended = False  # the episode terminated or was truncated: step needs a reset first
        self._f_prev = 0.0
        self._analytic: tuple[batched.BatchState, K.Frames | None] | None = None
        self._capture_index: int | None = None

    def _set_task_attributes(self, options: dict) -> None:
        """The options as attributes (floats, torque_limit as (8,)), and the episode length."""
        t = self.task
        for name in options:
            setattr(self, name, t.torque_limit if name == "torque_limit" else t.reward if name == "reward"
                    else float(options[name]))
        self.control_dt = t.control_dt
        self._n_steps = t.n_steps
        self.episode_time = t.episode_time

    def _set_plan(self, plan, hold: str) -> None:
        """The plan (needed by the residual mode and the reference policy only) and the residual tracker."""
        # the rule of both envs (envs.task.env_plan): a given plan is checked in every action mode
        self.plan: Plan | None
        if self.scenario == "captures":  # every start is new: no plan fits it
            self.plan, self._plan_error = None, "scenario='captures': each start is a new capture, with no plan"
            self._tracker = None
            return
        self.plan, self._plan_error = env_plan(self.case, self.analytic_model, plan, self.action_mode)
        residual = ACTION_MODE_TABLE[self.action_mode].needs_plan  # the residual mode: the plan's tracker
        self._tracker = PlanTracker(self.case, self.analytic_model, self.plan, hold=hold) if residual else None

    # --- MujocoEnv hooks ---------------------------------------------------------------------
    def _set_action_space(self):
        self.action_space = self.task.action_space()
        return self.action_space

    # --- public helpers --------------------------------------------------------------------------
    @property
    def observation_layout(self) -> dict[str, slice]:
        """Name -> slice of the observation vector (see the class docstring)."""
        return dict(OBSERVATION_LAYOUT)

    @property
    def selected_names(self) -> list[str]:
        """Names of the 8 actuated joints, in action order."""
        return [JOINT_NAMES[i] for i in self.case.selected]

    def plan_or_raise(self) -> Plan:
        """The plan the reference policy tracks.

        Raises:
            PlanError: the case has no plan (a case file without ``plan=``).
        """
        if self.plan is None:
            raise PlanError(self._plan_error)
        return self.plan

    # --- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode at the case's (optionally perturbed) initial state; see the class docstring.

        Args:
            seed: seeds the environment's generator (``tumble_noise``, and the captures scenario's draw).
            options: None, or ``{"capture_index": k}`` in the captures scenario: capture k of ``capture_seed``
                instead of a random one (the held-out evaluation starts: ``capture_seed=HELD_OUT_CAPTURE_SEED``,
                k = 0, 1, ...).

        Returns:
            (observation (33,), info dict).

        Raises:
            ValueError: another option, or ``capture_index`` outside the captures scenario.
        """
        self._capture_index = reset_capture_index(options, self.scenario)
        return super().reset(seed=seed)

    def reset_model(self) -> np.ndarray:
        """Set the initial state (MujocoEnv hook, after ``mj_resetData``) and return the first observation."""
        if self.scenario == "captures":
            st = capture_start(self.analytic_model, self.case, self.capture_seed, self.np_random, self._capture_index)
        else:
            st = perturbed_start(self.analytic_model, self.state0, self.case.selected, self.tumble_noise, self.np_random)
        self.start = st
        self.plant.set_state(st)
        if self.integrator == ANALYTIC:
            self._analytic = (batched.BatchState(st.base_pos[None].copy(), st.base_quat[None].copy(), st.theta[None].copy(),
                                                 st.nu[None].copy()), None)
        self._step_count = 0
        self._ended = False
        if self._tracker is not None:
            self._tracker.reset()
        d = self._diagnostics()
        self._f_prev = self._f0 = d["transverse_fraction"]
        self._reset_info = d
        return self._observation(d)

    def _get_reset_info(self) -> dict:
        return dict(self._reset_info)

    def step(self, action):
        """Apply torques for one control period; see the class docstring for the reward and the episode end.

        Args:
            action: (8,) values in [-1, 1] (float32 or float64), in the order of ``selected_names``.

        Returns:
            (observation (33,), reward, terminated, truncated, info).

        Raises:
            ValueError: an action that is not real numbers, of the wrong shape, with a NaN or infinite entry, or
                outside [-1, 1].
            gymnasium.error.ResetNeeded: the episode ended (terminated or truncated) and ``reset`` was not called.
        """
        if self._ended:
            raise ResetNeeded(f"{ENV_ID}: the episode ended (terminated or truncated); call reset() before step()")
        a = self.task.check_action(action, shape=(self.case.selected.size,), names=self.selected_names)
        theta, nu, t = self.plant.joint_angles(), self.plant.nu(), self._step_count * self.control_dt
        tracker = None if self._tracker is None else (lambda: self._tracker.torque(theta, nu, t, self.control_dt))
        command = self.task.command(self.action_mode, a, model=self.analytic_model, theta=theta, nu=nu, tracker=tracker)
        saturated = np.zeros(command.shape, bool)
        if np.all(np.isfinite(command)):
            tau_sel, saturated = self.task.limit_torque(command)
            tau = np.zeros(N_JOINTS)
            tau[self._sel] = tau_sel
            reason = self._simulate(tau)
            d = self._diagnostics()
            reason = reason or self._termination_reason(d)
        else:  # the residual tracker failed (singular closure block): nothing is simulated
            tau_sel = np.zeros_like(command)
            d = self._diagnostics()
            reason = "non_finite_torque"
        physical = not reason.startswith(("non_finite", "mujoco_warning"))
        progress = float(self.task.progress(self._f_prev, d["transverse_fraction"], self._f0)) if physical else 0.0
        self._f_prev = d["transverse_fraction"]
        ctrl = float(self.task.ctrl_reward(tau_sel))
        terminated = bool(reason)
        term = -self.termination_penalty if terminated else 0.0
        truncated = (not terminated) and self._step_count >= self._n_steps
        info = {"reward_progress": progress, "reward_ctrl": ctrl, "reward_termination": term, **d,
                "torque": tau_sel.copy(), "saturated": saturated, "termination_reason": reason}
        self._ended = terminated or truncated
        if terminated or truncated:
            info["is_success"] = bool(self.task.is_success(d["transverse_fraction"], terminated))
        obs = self._observation(d)
        if self.render_mode == "human":
            self.render()
        return obs, progress + ctrl + term, terminated, truncated, info

    # --- internals -------------------------------------------------------------------------------
    def _simulate(self, tau: np.ndarray) -> str:
        """Advance one control period under joint torques tau (14,) N m; "non_finite" if the analytic state diverged."""
        self._step_count += 1
        if self._analytic is None:
            self.plant.set_joint_torques(tau)
            self.do_simulation(self.data.ctrl.copy(), self.frame_skip)
            self.plant.forward()
            return ""
        s, fr = self._analytic
        s, fr, _ = batched.advance(self.analytic_model, s.copy(), tau[None], self.control_dt, self._rest, fr=fr)
        if not (np.all(np.isfinite(s.theta)) and np.all(np.isfinite(s.nu))):
            return "non_finite"  # the plant keeps the last finite state
        self._analytic = (s, fr)
        st = state_from(self.analytic_model, s.theta[0], s.nu[0], base_pos=s.base_pos[0], base_quat=s.base_quat[0])
        self.plant.set_state(st)
        return ""

    def _diagnostics(self) -> dict:
        p = self.plant
        m = spin_measures(p.locked_inertia(), p.base_omega_world(), p.momentum()[1])
        pos, rot = p.weld_residual()
        return {"time": self._step_count * self.control_dt, "transverse_fraction": m.transverse_fraction,
                "momentum_angle": m.momentum_angle, "weld_pos": pos, "weld_rot": rot}

    def _termination_reason(self, diag: dict) -> str:
        d, p = self.data, self.plant
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "non_finite"
        if d.warning.number.any():
            return "mujoco_warning:" + ",".join(sorted(p.warnings()))
        weld, out, fast = self.task.violations(p.joint_angles(), p.joint_rates(), diag["weld_pos"], diag["weld_rot"])
        return self.task.reason(bool(weld), out, fast)

    def _observation(self, d: dict) -> np.ndarray:
        p = self.plant
        return self.task.observation(p.base_omega(), p.joint_angles(), p.joint_rates(), self._step_count, d["momentum_angle"])


__all__ = [
    "ACTION_MODES", "ANALYTIC", "DualArmDetumbleEnv", "ENV_ID", "INTEGRATORS", "OBSERVATION_LAYOUT", "OBS_SIZE", "make_plant",
    "perturbed_start",
]
