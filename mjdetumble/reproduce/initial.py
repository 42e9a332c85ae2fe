"""The ``initial`` step: both packaged cases' initial states beside the paper's printed values."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjdetumble.analytic import kinematics as K
from mjdetumble.analytic.initial import initial_state
from mjdetumble.model.cases import load_case, packaged_cases
from mjdetumble.model.params import load_model
from mjdetumble.util.atomic import atomic_write_json


def initial_states(folder: str | Path) -> Path:
    """The ``initial`` step: both packaged cases' initial states beside the paper's printed values.

    Args:
        folder: where ``initial.json`` is written.

    Returns:
        The path of ``initial.json``: per case the remaining joints' names, angles (rad) and rates
        (rad/s), the target's angular velocity (inertial, rad/s), the closure residual, |L| about
        the CM (N m s), the closure block's singular values at t0, and the paper's values.
    """
    model = load_model()
    doc = {"model_digest": model.digest(), "total_mass_kg": float(model.total_mass), "cases": {}}
    for name in packaged_cases():
        case = load_case(name)
        st = initial_state(model, case)
        s = K.closure_block_singular_values(K.forward(model, st.theta), case.remaining)
        doc["cases"][name] = {
            "case_digest": case.digest,
            "selected": case.selected_names,
            "remaining": case.remaining_names,
            "remaining_angle": st.theta[case.remaining].tolist(),
            "remaining_rate": st.theta_dot[case.remaining].tolist(),
            "target_angular_velocity": st.target_omega.tolist(),
            "closure_residual": float(st.closure_residual),
            "angular_momentum_nms": float(np.linalg.norm(st.momentum[3:])),
            "closure_sigma_min": float(s[-1]),
            "closure_sigma_ratio": float(s[-1] / s[0]),
        }
    return atomic_write_json(Path(folder) / "initial.json", doc)
