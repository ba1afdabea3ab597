"""pmfc.estimate against OpenSim 4.6 StaticOptimization (../shared reference data).

The ``pathact_lb0`` cases of ``arm26_static_optimization_anchor.json`` are plain
Crowninshield bounds (0 <= f <= Fmax, objective sum (f/Fmax)^2), so pmfc must reproduce
OpenSim's forces given OpenSim's own moment arms and torques, and come close with its
own arm26 model (its fitted moment arms and Pinocchio inverse dynamics).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import pmfc
from pmfc.estimation import estimate_from_arrays


@pytest.fixture(scope="module")
def anchor(shared_models):
    return json.loads((shared_models / "arm26_static_optimization_anchor.json").read_text())["cases"]


def pcsa_of(case):
    return np.array(case["Fmax"]) / pmfc.SPECIFIC_TENSION


@pytest.mark.parametrize("case", ["noload_pathact_lb0__static_100", "load_pathact_lb0__static_100"])
def test_static_posture_with_opensim_inputs(anchor, case):
    c = anchor[case]
    sp = c["static_posture"]
    est = estimate_from_arrays(np.array(sp["moment_arms"]), np.array(sp["tau_analytic"]), pcsa=pcsa_of(c))
    assert est.kkt.ok
    np.testing.assert_allclose(est.forces, sp["so_force"], atol=1e-3)


@pytest.mark.parametrize("case", ["noload_pathact_lb0__sweep_1000", "load_pathact_lb0__sweep_1000"])
def test_sweep_with_opensim_inputs(anchor, case):
    """Within 0.05 N on every frame where StaticOptimization itself is optimal.

    Where OpenSim's answer is not optimal (its own forces, fed back as the torque
    A f_SO, have a larger criterion than pmfc's certified answer for that torque), the
    difference is OpenSim's error; such frames must be rare and pmfc strictly better.
    """
    c = anchor[case]
    pf = c["per_frame"]
    A = np.array(pf["moment_arms"])
    so = np.array(pf["so_force"])
    fmax = np.array(c["Fmax"])
    est = estimate_from_arrays(A, np.array(pf["tau_analytic"]), pcsa=pcsa_of(c))
    assert est.kkt.ok and est.forces.shape == (1000, 6)
    diff = np.abs(est.forces - so).max(axis=1)

    at_so = estimate_from_arrays(A, np.einsum("tmn,tn->tm", A, so), pcsa=pcsa_of(c))
    gap = np.sum((so / fmax) ** 2, axis=1) - np.sum(at_so.activations**2, axis=1)
    assert gap.min() > -1e-12  # pmfc is never worse than OpenSim at OpenSim's torque
    off = diff > 0.05
    assert off.sum() <= 5, f"{off.sum()} frames differ by more than 0.05 N"
    assert np.all(gap[off] > 1e-10), "a frame differs although OpenSim's answer is optimal"
    assert diff.max() < 0.1
    assert np.median(diff) < 1e-4


def test_end_to_end_with_pmfc_arm26(anchor):
    """pmfc's own arm26: 19.8 N at the hand, shoulder 0, elbow 90°: within 1 N of SO."""
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    est = pmfc.estimate(model, q, tau)
    sp = anchor["load_pathact_lb0__static_100"]["static_posture"]
    np.testing.assert_allclose(tau, sp["tau_analytic"], atol=1e-3)
    np.testing.assert_allclose(est.forces, sp["so_force"], atol=1.0)
