"""Tracking in MuJoCo: a plan's joint motion driven through the plant's motors, then locked and coasting.

The loop (``simulate``) runs the MuJoCo plant at its own timestep and updates the controller every
``control_dt`` (the torque is held in between, see ``control.SampledHold``). Two controllers:

* ``"computed_torque"`` (the paper's, eq. 44): ``control.ComputedTorque`` on the NOMINAL analytic
  model at the plant's measured state, torques into the motor actuators of the 8 selected joints;
  the 6 remaining joints are passive (zero torque) and follow the loop.
* ``"pd"`` (baseline, no model at run time): the 8 motors become MuJoCo position servos with
  stiffness K_P I_j and damping K_D I_j, I_j the joint's apparent closed-chain inertia at t0
  (``control.joint_inertias``, nominal model), targets theta_d + (K_D / K_P) theta_d_dot so the
  servo force is I_j (K_P e + K_D e_dot); the servo acts inside every physics step.

At tf the reference becomes (theta_d(tf), 0, 0): the same controller holds the 8 selected joints at
their final angles, which locks the closed loop (it has 8 joint degrees of freedom), and the system
coasts as one rigid body. The planned base angular velocity is the first-order rollout's
(``planning.planned_motion``) on its own grid; tracked and planned are compared there, in the
inertial frame (both start from the case's base attitude).

``metrics`` reduces a run to the numbers of docs/tracking.md; ``run_case`` builds everything for a
case and a plan (optionally with a perturbed plant, paper section 4.3).

Modules (every public name is also importable from here):

* ``options``: ``TrackOptions``, ``TrackingError``, ``MODES``.
* ``reference``: ``Reference`` (the plan's joint trajectory, the lock, the planned base rate).
* ``loop``: ``simulate`` and its parts (``schedule``, ``Drive``), ``principal_rate``.
* ``result``: ``TrackResult`` and the ``Recorder`` that fills it.
* ``measures``: ``omega_error``, ``metrics``, ``history_arrays``.
* ``outputs``: ``FrameRecorder``, ``video_timing``, ``save_figures``.
* ``runner``: ``prepare``, ``run``, ``run_case``, ``Setup``, ``CaseRun``, ``plant_model_for``.
"""

from __future__ import annotations

from mjdetumble.analytic.spin import transverse_fraction
from mjdetumble.studies.tracking.loop import principal_rate, simulate
from mjdetumble.studies.tracking.measures import history_arrays, metrics, omega_error
from mjdetumble.studies.tracking.options import MODES, PAPER_COAST_DT, TrackingError, TrackOptions, start_phase
from mjdetumble.studies.tracking.outputs import BackgroundFrames, FrameRecorder, save_figures, video_timing
from mjdetumble.studies.tracking.reference import Reference
from mjdetumble.studies.tracking.result import TrackResult
from mjdetumble.studies.tracking.runner import CaseRun, Setup, plant_model_for, prepare, run, run_case

__all__ = [
    "MODES", "PAPER_COAST_DT", "TrackingError", "TrackOptions", "Reference", "TrackResult", "simulate", "omega_error", "metrics",
    "principal_rate", "transverse_fraction", "plant_model_for", "prepare", "run", "run_case", "Setup", "CaseRun", "FrameRecorder",
    "BackgroundFrames",
    "video_timing", "save_figures", "history_arrays", "start_phase",
]
