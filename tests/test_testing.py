"""pmfc.testing and pmfc's pytest plugin: the assertions users' own tests certify pmfc's answers with."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import pmfc
from pmfc.planning.results import TargetResult
from pmfc.testing import assert_kkt, assert_plan, assert_same_plans

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
ELBOW_90 = np.radians([0.0, 90.0])
DUMBBELL = [0.0, -19.8, 0.0]


def changed(obj, name, index, delta):
    """``obj`` with ``obj.name[index] += delta`` (its arrays are read-only: a copy is changed)."""
    x = np.array(getattr(obj, name), dtype=float)
    x[index] += delta
    return dataclasses.replace(obj, **{name: x})


@pytest.fixture(scope="module")
def seed(pmfc_arm26):
    return pmfc_arm26, pmfc_arm26.joint_torques(ELBOW_90, hand_force=DUMBBELL)


@pytest.fixture(scope="module")
def seed_batch(pmfc_arm26):
    Q = np.radians([[0.0, 60.0], [0.0, 80.0], [0.0, 90.0], [10.0, 110.0]])
    return pmfc_arm26, Q, pmfc_arm26.joint_torques(Q, hand_force=DUMBBELL)


# --- the plugin's fixtures ------------------------------------------------------------------


def test_plugin_fixtures_are_the_bundled_objects(pmfc_models, pmfc_arm26, pmfc_upper_limb, pmfc_device,
                                                 pmfc_orthosis):
    assert pmfc_models is pmfc.load_model
    assert pmfc_arm26 is pmfc.load_model("arm26") and pmfc_upper_limb is pmfc.load_model("upper_limb")
    assert pmfc_device("orthosis4") is pmfc.load_device("orthosis4")
    assert pmfc_orthosis("odemis2018") is pmfc.load_orthosis("odemis2018")


def test_plugin_is_registered_by_its_entry_point(pytestconfig):
    plugin = pytestconfig.pluginmanager.get_plugin("pmfc")
    assert plugin is not None and plugin.__name__ == "pmfc._pytest_plugin"


def test_the_readme_test_file_runs_and_passes(pytester):
    """The README's test file, copied into a fresh project, passes with the plugin's fixtures."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Testing your own work with pmfc", 1)[1].split("\n## ", 1)[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    pytester.makepyfile(test_user=code)
    result = pytester.runpytest("-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=code.count("\ndef test_"))


# --- assert_kkt -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", pmfc.list_models())
@pytest.mark.parametrize("exponent", [2.0, 3.0])
def test_assert_kkt_passes_pmfc_estimates(pmfc_models, name, exponent):
    model = pmfc_models(name)
    rng = np.random.default_rng(0)
    Q = np.zeros((20, model.n_coordinates))
    A = model.paths.moment_arms(Q)
    tau = np.einsum("tmn,tn->tm", A, rng.uniform(0.0, 0.4, (20, model.n_muscles)) * model.fmax)
    batch = pmfc.estimate(model, Q, tau, exponent=exponent)
    assert_kkt(batch)
    assert_kkt(batch.frame(3))
    assert_kkt(pmfc.estimate(model, Q[0], tau, exponent=exponent))  # one posture, many torques


def test_assert_kkt_passes_estimates_from_arrays():
    A = np.array([[0.03, -0.02, 0.01, 0.04, 0.0], [0.01, 0.02, -0.03, 0.0, 0.02]])
    est = pmfc.estimate_from_arrays(A, [[5.0, 2.0], [-3.0, 4.0]], pcsa=[5e-4, 8e-4, 3e-4, 2e-4, 6e-4])
    assert_kkt(est)


def test_assert_kkt_names_the_joint_of_a_torque_error(seed):
    model, tau = seed
    est = pmfc.estimate(model, ELBOW_90, tau)
    assert_kkt(est)
    bad = changed(est, "forces", model.muscles.index("BIClong"), 1e-3)  # 1 mN more biceps
    with pytest.raises(AssertionError, match=r"assert_kkt: worst: torque residual \|A f - tau\| [0-9.e+-]+ N·m > "
                                             r"[0-9.e+-]+ N·m at joint 'r_elbow_flex'") as info:
        assert_kkt(bad)
    assert "frame" not in str(info.value)  # a single posture has no frames
    assert_kkt(bad, tol=1e-4)  # within a looser certificate


def test_assert_kkt_names_the_muscle_of_a_bound_and_the_frame(seed_batch):
    model, Q, tau = seed_batch
    est = pmfc.estimate(model, Q, tau)
    j = model.muscles.index("TRIlat")
    bad = changed(est, "forces", (2, j), 1.01 * model.fmax[j])  # above fmax in frame 2
    with pytest.raises(AssertionError, match=r"worst: frame 2 of 4: .*1 of 4 frame\(s\) fail") as info:
        assert_kkt(bad)
    assert re.search(r"bounds residual [^;]* at muscle 'TRIlat'", str(info.value))


def test_assert_kkt_names_the_muscle_of_wrong_multipliers(seed):
    model, tau = seed
    est = pmfc.estimate(model, ELBOW_90, tau)
    bad = dataclasses.replace(est, eta=np.array(est.eta) * 1.05)  # the forces no longer the multipliers' answer
    with pytest.raises(AssertionError, match=r"worst: (stationarity|dual) residual [0-9.e+-]+ > 1.000e-09 at muscle "
                                             r"'(" + "|".join(model.muscles) + ")'"):
        assert_kkt(bad)


def test_assert_kkt_checks_activations_and_the_carried_report(seed):
    model, tau = seed
    est = pmfc.estimate(model, ELBOW_90, tau)
    with pytest.raises(AssertionError, match=r"activations != forces / fmax [^;]* at muscle 'BRA'"):
        assert_kkt(changed(est, "activations", model.muscles.index("BRA"), 0.01))
    report = dataclasses.replace(est.kkt, primal=1.0)
    with pytest.raises(AssertionError, match="estimate.kkt reports the answer not certified"):
        assert_kkt(dataclasses.replace(est, kkt=report))
    with pytest.raises(TypeError, match="pmfc.Estimate"):
        assert_kkt("not an estimate")


# --- assert_plan ----------------------------------------------------------------------------


def test_assert_plan_passes_pmfc_plans(seed, seed_batch, pmfc_device):
    model, tau = seed
    assert_plan(pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.5}), status="feasible")
    assert_plan(pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.9}, device=pmfc_device("orthosis4")))
    relaxed = pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.5}, device=pmfc_device("orthosis4"), relax=True)
    assert_plan(relaxed, status="relaxed")  # its targets are not met, and not checked
    model, Q, tau = seed_batch
    assert_plan(pmfc.plan(model, Q, tau, {"BIClong": 0.7}, device=pmfc_device("orthosis4"), relax=True))


def test_assert_plan_names_the_muscle_of_a_wrong_force(seed):
    model, tau = seed
    p = pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.5})
    j = model.muscles.index("BRA")
    with pytest.raises(AssertionError, match=r"muscle torque balance [^;]* at joint 'r_elbow_flex'") as info:
        assert_plan(changed(p, "forces", j, 1e-3 * model.fmax[j]))
    assert re.search(r"re-solve force error [^;]* 1.000e-03 > 1.000e-06 at muscle 'BRA'", str(info.value))


def test_assert_plan_names_the_joint_the_actuator_and_the_target(seed, pmfc_device):
    model, tau = seed
    p = pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.5})
    with pytest.raises(AssertionError, match=r"worst: task torque balance [^;]* at joint 'r_shoulder_elev'"):
        assert_plan(changed(p, "tau_assist", 0, 0.01))
    t = p.targets[0]
    off = dataclasses.replace(p, targets=(TargetResult(t.muscle, t.label, t.nominal, 1.01 * t.wanted, t.achieved),))
    with pytest.raises(AssertionError, match=r"target error \(plan\) [^;]* at muscle 'BIClong' \(target x0.5"):
        assert_plan(off)
    assert_plan(off, targets=False)
    worn = pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.5}, device=pmfc_device("orthosis4"), relax=True)
    k = int(np.argmax(worn.device_forces))
    with pytest.raises(AssertionError, match=rf"worst: device force above upper bound 5.000e\+00 N > [^;]* "
                                             rf"at actuator '{worn.actuators[k]}'"):
        assert_plan(changed(worn, "device_forces", k, worn.torque_set.upper[k] - worn.device_forces[k] + 5.0))


def test_assert_plan_names_the_frame_of_a_batch(seed_batch):
    model, Q, tau = seed_batch
    plans = pmfc.plan(model, Q, tau, {"BIClong": 0.5})
    assert_plan(plans, status="feasible")
    bad = list(plans)
    bad[3] = changed(plans[3], "forces", model.muscles.index("BIClong"), 1.0)
    with pytest.raises(AssertionError, match=r"worst: frame 3 of 4: .* at joint 'r_elbow_flex'.*1 of 4 frame\(s\)"):
        assert_plan(bad)


def test_assert_plan_fails_a_verdict_without_a_plan(pmfc_arm26, pmfc_device):
    q = np.array([-0.9, 0.0])
    tau = pmfc_arm26.joint_torques(q, hand_force=[0.0, 5.0, 0.0])
    p = pmfc.plan(pmfc_arm26, q, tau, {"BIClong": pmfc.Force(20.0)}, device=pmfc_device("orthosis4"))
    with pytest.raises(AssertionError, match=r"'infeasible' verdict without a plan \(certificate.verifiable is "
                                             r"False\): nothing to re-solve \(the device cannot be used"):
        assert_plan(p)
    with pytest.raises(AssertionError, match=r"status 'infeasible', expected 'feasible'"):
        assert_plan(pmfc.plan(pmfc_arm26, ELBOW_90, pmfc_arm26.joint_torques(ELBOW_90, hand_force=DUMBBELL),
                              {"BIClong": 0.5}, device=pmfc_device("orthosis4")), status="feasible")
    with pytest.raises(TypeError, match="pmfc.Plan"):
        assert_plan([p, "plan"])


# --- assert_same_plans ----------------------------------------------------------------------


def test_assert_same_plans_passes_a_batch_and_its_single_plans(seed_batch, pmfc_device):
    model, Q, tau = seed_batch
    for device in (None, pmfc_device("orthosis4")):
        plans = pmfc.plan(model, Q, tau, {"BIClong": 0.8}, device=device, relax=True)
        singles = [pmfc.plan(model, Q[t], tau[t], {"BIClong": 0.8}, device=device, relax=True) for t in range(4)]
        assert_same_plans(plans, singles)
        assert_same_plans(plans[1], singles[1])


def test_assert_same_plans_names_muscle_joint_actuator_and_frame(seed_batch, pmfc_device):
    model, Q, tau = seed_batch
    plans = pmfc.plan(model, Q, tau, {"BIClong": 0.8}, device=pmfc_device("orthosis4"), relax=True)
    j = model.muscles.index("TRIlong")
    other = list(plans)
    other[1] = changed(plans[1], "forces", j, 1e-4 * model.fmax[j])
    with pytest.raises(AssertionError, match=r"worst: frame 1 of 4: force difference \|f_a - f_b\| / fmax "
                                             r"1.000e-04 > 1.000e-06 at muscle 'TRIlong'"):
        assert_same_plans(plans, other)
    assert_same_plans(plans, other, atol=1e-3)
    with pytest.raises(AssertionError, match=r"assist torque difference [^;]* at joint 'r_elbow_flex'"):
        assert_same_plans(plans[0], changed(plans[0], "tau_assist", 1, 1.0))
    with pytest.raises(AssertionError, match=rf"device force difference [^;]* at actuator '{plans[0].actuators[2]}'"):
        assert_same_plans(plans[0], changed(plans[0], "device_forces", 2, 1.0))


def test_assert_same_plans_statuses_lengths_and_options(seed):
    model, tau = seed
    p = pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.5})
    q = dataclasses.replace(p, status="relaxed", feasible=False)
    with pytest.raises(AssertionError, match=r"status 'feasible' != 'relaxed'"):
        assert_same_plans(p, q)
    with pytest.raises(AssertionError, match=r"a is one plan but b is a batch of 2 plans"):
        assert_same_plans(p, [p, p])
    with pytest.raises(AssertionError, match=r"a batch of 2 plans but b is a batch of 1 plans"):
        assert_same_plans([p, p], [p])
    with pytest.raises(AssertionError, match=r"different actuators"):
        assert_same_plans(p, pmfc.plan(model, ELBOW_90, tau, {"BIClong": 0.9}, device="orthosis4"))
    with pytest.raises(ValueError, match="atol"):
        assert_same_plans(p, p, atol=-1.0)


def test_the_helpers_options_are_checked_not_taken_for_failures():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    est = pmfc.estimate(model, q, tau)
    for tol, err in ((-1.0, pmfc.PmfcValueError), (float("nan"), pmfc.PmfcValueError), (0.0, pmfc.PmfcValueError),
                     ("a", pmfc.PmfcTypeError), (True, pmfc.PmfcTypeError)):
        with pytest.raises(err, match="tol must be a number > 0"):
            assert_kkt(est, tol=tol)
    assert_kkt(est, tol=1e-6)
    with pytest.raises(pmfc.PmfcTypeError, match="targets must be True or False"):
        assert_plan(pmfc.plan(model, q, tau, {"BIClong": 0.9}), targets="no")
