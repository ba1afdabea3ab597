"""Public parameters checked at the door: devices' names, a model's inverse dynamics beyond double precision."""

from __future__ import annotations

import numpy as np
import pytest

import pmfc
from pmfc.io.modelfile import model_from_dict, model_to_dict


def test_a_device_names_each_joint_and_actuator_once():
    with pytest.raises(ValueError, match=r"joints names \['r_elbow_flex'\] more than once"):
        pmfc.LinearDevice(np.ones((2, 1)), 0.0, 10.0, joints=["r_elbow_flex", "r_elbow_flex"])
    with pytest.raises(ValueError, match=r"actuators names \['a'\] more than once"):
        pmfc.LinearDevice(np.ones((1, 2)), 0.0, 10.0, joints=["r_elbow_flex"], actuators=["a", "a"])
    with pytest.raises(ValueError, match="joints names"):
        pmfc.IdealDevice(joints=["r_elbow_flex", "r_elbow_flex"])
    with pytest.raises(TypeError, match="sequence of names"):
        pmfc.IdealDevice(joints="r_elbow_flex")
    with pytest.raises(TypeError, match="names"):
        pmfc.LinearDevice(np.ones((1, 1)), 0.0, 10.0, joints=[1])
    # One joint, one row: the device's torque lands where it says.
    model = pmfc.load_model("arm26")
    ts = pmfc.LinearDevice([[0.04, -0.04]], 0.0, 60.0, joints=["r_elbow_flex"]).torque_set(model, np.zeros(2))
    np.testing.assert_array_equal(ts.E[model.coordinate_index("r_elbow_flex")], [0.04, -0.04])
    np.testing.assert_array_equal(ts.E[model.coordinate_index("r_shoulder_elev")], [0.0, 0.0])


def test_inverse_dynamics_beyond_double_precision_is_an_error_not_nan():
    doc = model_to_dict(pmfc.load_model("arm26"))
    heavy = next(b for b in doc["skeleton"]["bodies"] if b["mass"] > 0)
    heavy["mass"] = 1e308
    model = model_from_dict(doc)
    with pytest.raises(ValueError, match="too large for double precision"):
        model.joint_torques(np.radians([0.0, 90.0]), qdd=[1e10, 1e10])
    with pytest.raises(ValueError, match="qd"):
        model.joint_torques(np.zeros(2), qd=[np.nan, 0.0])


def test_plan_names_a_model_given_by_name_and_device_errors_are_pmfc_errors():
    q = np.radians([0.0, 90.0])
    with pytest.raises(pmfc.PmfcTypeError, match=r"model must be a pmfc.Model.*load_model"):
        pmfc.plan("arm26", q, np.ones(2), {"BIClong": 0.5})
    with pytest.raises(pmfc.PmfcError):
        pmfc.IdealDevice(joints=["r_elbow_flex", "r_elbow_flex"])
    with pytest.raises(pmfc.PmfcError):
        pmfc.LinearDevice(np.ones((1, 2)), 0.0, 10.0, actuators=["a", "a"])


def test_zero_dimensional_arrays_count_as_the_numbers_they_hold():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    assert pmfc.estimate(model, q, tau, tol=np.array(1e-8), exponent=np.array(2.0)).kkt.ok
    p = pmfc.plan(model, q, tau, {"BIClong": 0.5}, relax=np.array(5.0), max_nodes=np.array(1000),
                  exact=np.array(False))
    assert p.feasible and p.verify().ok
