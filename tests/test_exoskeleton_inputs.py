"""Bad inputs to the exoskeleton, its controllers, simulations, experiment and check (issue 26's
rule for issue 25's code): a pmfc error naming the argument, never a silent wrong answer or a
raw traceback. The cases come from a probe of the new API."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pmfc
import pmfc.experiments as ex
from pmfc.control import ALI_TOKHI_PID, FuzzyPD, activated_reference, joint_activation
from pmfc.errors import PmfcError
from pmfc.io.orthosisfile import orthosis_from_dict, orthosis_to_dict, read_orthosis, write_orthosis
from pmfc.orthosis import Orthosis, dh_transform
from pmfc.simulation import simulate_joints, simulate_worn

SEED = np.radians([90.0, 0.0, 0.0, 90.0, 90.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def exo():
    return pmfc.load_orthosis("alitokhi4")


@pytest.fixture(scope="module")
def ul():
    return pmfc.load_model("upper_limb")


@pytest.fixture(scope="module")
def worn(exo, ul):
    return exo.attach(ul)


def _hold(q):
    return lambda t: (np.asarray(q, float), np.zeros(len(q)), np.zeros(len(q)))


CASES = [
    ("check_posture tol nan", lambda o, w: o.check_posture([0, 0, 0, 3.0], tol=float("nan")), "tol"),
    ("check_posture tol < 0", lambda o, w: o.check_posture(np.zeros(4), tol=-1), "tol"),
    ("acceleration batch", lambda o, w: o.acceleration(np.zeros((2, 4)), np.zeros(4), np.zeros(4)), "one posture"),
    ("coriolis batch", lambda o, w: o.coriolis_matrix(np.zeros((3, 4)), np.zeros(4)), "one posture"),
    ("joint_positions batch", lambda o, w: o.joint_positions(np.zeros((3, 4))), "one posture"),
    ("empty batch", lambda o, w: o.mass_matrix(np.zeros((0, 4))), "empty batch"),
    ("same segments", lambda o, w: o.attach(w.model, segments=("humerus_r", "humerus_r")), "two different"),
    ("segments int", lambda o, w: o.attach(w.model, segments=5), "segments"),
    ("negative forces", lambda o, w: simulate_worn(w, SEED, duration=0.1, controller=ALI_TOKHI_PID,
                                                    muscle_forces=-np.ones(50)), ">= 0"),
    ("worn flag", lambda o, w: simulate_worn(w, SEED, duration=0.1, controller=ALI_TOKHI_PID, limit_torque="no"),
     "limit_torque must be True or False"),
    ("worn rtol", lambda o, w: simulate_worn(w, SEED, duration=0.1, controller=ALI_TOKHI_PID, rtol="x"), "rtol"),
    ("worn atol 0", lambda o, w: simulate_worn(w, SEED, duration=0.1, controller=ALI_TOKHI_PID, atol=0.0), "atol"),
    ("worn dt", lambda o, w: simulate_worn(w, SEED, duration=0.1, controller=ALI_TOKHI_PID, dt="x"), "dt"),
    ("angles check flag", lambda o, w: w.exoskeleton_angles(SEED, check="no"), "check must be True or False"),
    ("model_torque str", lambda o, w: w.model_torque(SEED, "abcd"), "tau_exoskeleton"),
    ("model_torque batch", lambda o, w: w.model_torque(np.stack([SEED, SEED]), np.zeros(4)), "model_torque takes"),
    ("joints flag", lambda o, w: simulate_joints(o, _hold(np.zeros(4)), ALI_TOKHI_PID, duration=0.1,
                                                 gravity_compensation="no"), "gravity_compensation"),
    ("joints method", lambda o, w: simulate_joints(o, _hold(np.zeros(4)), ALI_TOKHI_PID, duration=0.1,
                                                   method="euler"), "method"),
    ("joints duration", lambda o, w: simulate_joints(o, _hold(np.zeros(4)), ALI_TOKHI_PID, duration="x"),
     "duration"),
    ("joints q0 batch", lambda o, w: simulate_joints(o, _hold(np.zeros(4)), ALI_TOKHI_PID, duration=0.1,
                                                     q0=np.zeros((2, 4))), "one posture"),
    ("joints start out of range", lambda o, w: simulate_joints(o, _hold([5.0, 0, 0, 0]), ALI_TOKHI_PID,
                                                               duration=0.1), r"trajectory\(0\)"),
    ("controller shape", lambda o, w: simulate_joints(o, _hold(np.zeros(4)), _Bad(), duration=0.1),
     "4 finite torques"),
    ("fuzzy sigma", lambda o, w: FuzzyPD([1.0], [1.0], [1.0], sigma=1e-3), "sigma"),
    ("surface nan", lambda o, w: ex.ALI_TOKHI_FUZZY.surface(np.nan, 0.0), "NaN"),
    ("surface shapes", lambda o, w: ex.ALI_TOKHI_FUZZY.surface(np.zeros(3), np.zeros(2)), "broadcast"),
    ("membership str", lambda o, w: ex.ALI_TOKHI_FUZZY.membership("a"), "numbers"),
    ("activation nan", lambda o, w: joint_activation([np.nan], [0.0]), "NaN"),
    ("activation shapes", lambda o, w: joint_activation([0.1, 0.2, 0.3], [0.0, 0.1]), "same shape"),
    ("reference nan", lambda o, w: activated_reference([[np.nan, 0.0]], [0.0, 0.0]), "NaN"),
    ("raised cosine nan", lambda o, w: ex.RaisedCosine([0.1], 1.0)(float("nan")), "finite"),
    ("raised cosine array", lambda o, w: ex.RaisedCosine([0.1], 1.0)(np.array([0.1, 0.2])), "one time"),
    ("table_vi swapped", lambda o, w: ex.table_vi(*_runs()[::-1]), "PID run then the fuzzy"),
    ("table_vi same", lambda o, w: ex.table_vi(_runs()[0], _runs()[0]), "PID run then the fuzzy"),
    ("table_vi types", lambda o, w: ex.table_vi(_runs()[0].simulation, _runs()[1]), "AliTokhiResult"),
    ("alitokhi duration", lambda o, w: ex.alitokhi("pid", duration="x"), "duration"),
    ("alitokhi startup", lambda o, w: ex.alitokhi("pid", duration=0.1, startup=1.0), "startup"),
    ("alitokhi unknown option", lambda o, w: ex.alitokhi("pid", foo=1), r"unknown options \['foo'\]"),
    ("alitokhi planar", lambda o, w: ex.alitokhi("pid", orthosis=pmfc.load_orthosis("odemis2018")), "4-joint DH"),
    ("metrics start", lambda o, w: _runs()[0].simulation.metrics(start="a"), "start"),
    ("dh_transform str", lambda o, w: dh_transform("a", 0, 0, 0), "dh_transform takes numbers"),
    ("params name", lambda o, w: Orthosis(dataclasses.replace(o.params, name="")), "name"),
    ("params metadata", lambda o, w: Orthosis(dataclasses.replace(o.params, metadata=[1])), "metadata"),
    ("range in degrees", lambda o, w: Orthosis(dataclasses.replace(o.params, links=(
        dataclasses.replace(o.params.links[0], lower=-1000.0, upper=1000.0),) + o.params.links[1:])), "radians"),
    ("write_orthosis name", lambda o, w: write_orthosis("alitokhi4", "/tmp/x.json"), "load it first"),
    ("write_orthosis dir", lambda o, w: write_orthosis(o, "/"), "cannot write"),
    ("read_orthosis int", lambda o, w: read_orthosis(5), "file path"),
    ("plan device orthosis", lambda o, w: pmfc.plan(w.model, SEED, w.model.joint_torques(SEED), {"BRA": 0.5},
                                                    device=o), "device=orthosis.attach"),
    ("check atol 0", lambda o, w: pmfc.check(_plan(w), orthosis=w, atol=0.0), "atol"),
    ("check tol str", lambda o, w: pmfc.check(_plan(w), orthosis=w, tol="0.01"), "tol"),
    ("check None", lambda o, w: pmfc.check(None, orthosis=w), "plan must be a Plan"),
    ("check duration bool", lambda o, w: pmfc.check(_plan(w), orthosis=w, duration=True), "duration"),
    ("check fuzzy on planar", lambda o, w: pmfc.check(_planar_plan(), orthosis=_planar(), controller="fuzzy"),
     "4-joint tunings"),
]


class _Bad:
    integrates, n_joints = False, 4

    def torque(self, e, ed, z):
        return np.zeros(3)


_CACHE: dict = {}


def _runs():
    if "runs" not in _CACHE:
        _CACHE["runs"] = (ex.alitokhi("pid", duration=0.2), ex.alitokhi("fuzzy", duration=0.2))
    return _CACHE["runs"]


def _plan(w):
    if "plan" not in _CACHE:
        _CACHE["plan"] = pmfc.plan(w.model, SEED, w.model.joint_torques(SEED, hand_force=(0, -19.8, 0)),
                                   {"BRA": 0.5}, device=w)
    return _CACHE["plan"]


def _planar():
    return pmfc.load_orthosis("odemis2018").attach(pmfc.load_model("arm26"))


def _planar_plan():
    arm26 = pmfc.load_model("arm26")
    q = np.radians([20.0, 90.0])
    return pmfc.plan(arm26, q, arm26.joint_torques(q, hand_force=(0, -9.8, 0)), {"BIClong": 0.8}, device=_planar())


@pytest.mark.parametrize("label, call, match", CASES, ids=[c[0] for c in CASES])
def test_bad_inputs_get_pmfc_errors(exo, worn, label, call, match):
    with pytest.raises(PmfcError, match=match):
        call(exo, worn)


def test_a_dh_file_without_its_kinematics_says_so(exo):
    d = orthosis_to_dict(exo)
    del d["kinematics"], d["base_rotation"]
    with pytest.raises(PmfcError, match='set "kinematics": "dh"'):
        orthosis_from_dict(d, "exo.json")


def test_cli_check_usage_errors(capsys):
    from pmfc.cli import main

    base = ["check", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.8"]
    assert main(base + ["--plot", ""]) == 2
    assert "expected a file name" in capsys.readouterr().err
    assert main(base + ["--controller", "pid"]) == 2
    assert "4-joint tuning" in capsys.readouterr().err
    assert main(base + ["--duration", "0.001"]) == 2
    assert "at least 0.01 s" in capsys.readouterr().err
