"""Free-drift invariants of the MuJoCo plant (issue: combined-system model, item 6)."""

import numpy as np
import pytest

from mjdetumble.plant import Plant


@pytest.fixture(scope="module")
def drift(state1):
    p = Plant()
    p.set_state(state1)
    P0, L0 = p.momentum()
    worst_pos = worst_rot = 0.0
    steps = int(round(60.0 / p.timestep))
    chunk = 20
    for _ in range(steps // chunk):
        p.step(chunk)
        pos, rot = p.weld_residual()
        worst_pos, worst_rot = max(worst_pos, pos), max(worst_rot, rot)
    P, L = p.momentum()
    return dict(time=p.time, P0=P0, L0=L0, P=P, L=L, pos=worst_pos, rot=worst_rot, warnings=p.warnings())


def test_initial_momentum_matches_analytic(state1):
    p = Plant()
    p.set_state(state1)
    P, L = p.momentum()
    np.testing.assert_allclose(P, state1.momentum[:3], rtol=1e-12)
    np.testing.assert_allclose(L, state1.momentum[3:], rtol=1e-12)


def test_free_drift_conserves_momentum(drift):
    assert drift["time"] == pytest.approx(60.0)
    assert np.linalg.norm(drift["L"] - drift["L0"]) / np.linalg.norm(drift["L0"]) <= 1e-8
    assert np.linalg.norm(drift["P"] - drift["P0"]) / np.linalg.norm(drift["P0"]) <= 1e-8


def test_free_drift_keeps_welds_tight(drift):
    assert drift["pos"] <= 1e-6
    assert drift["rot"] <= 1e-5
    assert drift["warnings"] == {}
