"""pmfc.check with the Hill-muscle arm (issue 24, item 6): activations that track the plan's
forces (ForceTracking), and what the check reports with real muscle dynamics."""

from __future__ import annotations

import numpy as np
import pytest

import pmfc
from pmfc.control import ForceTracking, SinusoidalExercise
from pmfc.errors import PmfcTypeError, PmfcValueError
from pmfc.muscle import HillMuscle, odemis_muscles
from pmfc.simulation import simulate

LOAD = (0.0, -9.8, 0.0)  # a 1 kg weight in the hand [N]


@pytest.fixture(scope="module")
def odemis7():
    return pmfc.load_model("odemis7")


@pytest.fixture(scope="module")
def worn(odemis7):
    return pmfc.load_orthosis("odemis2018").attach(odemis7)


def _plan(model, worn, deg, targets):
    q = np.radians(deg)
    return pmfc.plan(model, q, model.joint_torques(q, hand_force=LOAD), targets, device=worn)


def test_hill_check_passes_where_the_muscles_can_make_the_plan(odemis7, worn):
    """Shoulder 30°, elbow 30°: every planned force is between the muscle's passive force and its capacity."""
    p = _plan(odemis7, worn, [30.0, 30.0], {"BRA": 0.8})
    c = pmfc.check(p, orthosis=worn, duration=1.0, muscles="hill")
    assert c.ok, c.summary()
    assert c.drift.max() < 1e-6
    # the Hill muscles make the planned forces: the loop holds them to 1e-4 of fmax
    assert np.abs(c.forces_used - p.forces).max() < 1e-4 * odemis7.fmax.max()
    sim = c.simulation
    assert sim.activations is not None and sim.muscle_groups == odemis7.muscles
    # the excitations stay inside (0, 1) here: no muscle needed more than its capacity
    assert np.all((sim.excitations > 0) | (p.forces[None, :] == 0)) and np.all(sim.excitations < 1)


def test_hill_check_reports_a_passive_force_the_plan_does_not_know(odemis7, worn):
    """Elbow 90°: TRIlat's fibres are stretched; its 16.7 N of passive force pushes against the plan."""
    p = _plan(odemis7, worn, [30.0, 90.0], {"BIClong": 0.8, "BRA": 0.7})
    assert pmfc.check(p, orthosis=worn, duration=1.0).ok  # with the plan's forces it holds
    c = pmfc.check(p, orthosis=worn, duration=1.0, muscles="hill")
    assert not c.ok
    assert any(r.startswith("muscle TRIlat: its passive Hill force") for r in c.reasons)
    assert any(r.startswith("drift:") for r in c.reasons)
    tri = odemis7.muscle_index("TRIlat")
    assert c.forces_used[:, tri].min() > 16.0 and p.forces[tri] == 0.0


def test_a_planned_force_beyond_the_hill_muscle_is_reported(odemis7, worn):
    p = _plan(odemis7, worn, [30.0, 30.0], {"BRA": 0.8})
    hill = odemis_muscles(odemis7, tendon="centred")
    weak = HillMuscle(hill.fmax * 0.1, hill.optimal_fibre_length, hill.tendon_length, S=hill.S, dl_max=hill.dl_max,
                      max_contraction_velocity=hill.max_contraction_velocity, muscles=hill.muscles)
    c = pmfc.check(p, orthosis=worn, duration=0.3, muscles=weak)
    assert any("beyond its Hill force at full activation" in r for r in c.reasons)
    # saturated, the weak BRA cannot make the plan's force: the target finding names it
    assert any(r.startswith("target BRA (x0.8): the Hill muscle made") for r in c.reasons)
    bra = odemis7.muscle_index("BRA")
    assert np.all(c.simulation.excitations[1:, bra] == 1.0)


def test_hill_check_inputs(odemis7, worn):
    arm26 = pmfc.load_model("arm26")
    q = np.radians([30.0, 30.0])
    p26 = pmfc.plan(arm26, q, arm26.joint_torques(q, hand_force=LOAD), {"BIClong": 0.8})
    with pytest.raises(PmfcValueError, match="Table 3"):
        pmfc.check(p26, orthosis=pmfc.load_orthosis("odemis2018"), muscles="hill")
    p = _plan(odemis7, worn, [30.0, 30.0], {"BRA": 0.8})
    with pytest.raises(PmfcValueError, match="muscles must be None, 'hill'"):
        pmfc.check(p, orthosis=worn, muscles="thelen")
    with pytest.raises(PmfcValueError, match="muscles must be None, 'hill'"):
        pmfc.check(p, orthosis=worn, muscles=np.array([1, 2]))
    ul = pmfc.load_model("upper_limb")
    exo = pmfc.load_orthosis("alitokhi4").attach(ul)
    seed = np.radians([90.0, 0.0, 0.0, 90.0, 90.0, 0.0, 0.0])
    pu = pmfc.plan(ul, seed, ul.joint_torques(seed, hand_force=LOAD), {"BRA": 0.5}, device=exo)
    with pytest.raises(PmfcValueError, match="for a planar orthosis"):
        pmfc.check(pu, orthosis=exo, muscles="hill")


def test_force_tracking_controller():
    ft = ForceTracking(["a", "b"], [10.0, 0.0], kp=2.0, ki=5.0)
    a0 = np.array([0.3, 0.0])
    assert np.allclose(ft.activations([0.1, 0.0], [0.02, 0.0], a0), [0.3 + 0.2 + 0.1, 0.0])
    # anti-windup: saturated at 0 and driven further down, the integral holds; at 1 driven up, too
    assert np.array_equal(ft.integral_rate([0.1, -0.2], [0.0, 0.0], a0), [0.1, 0.0])
    assert np.array_equal(ft.integral_rate([0.5, 0.0], [0.0, 0.0], [0.9, 0.0]), [0.0, 0.0])
    # driven back down from above 1, it integrates again
    assert np.array_equal(ft.integral_rate([-0.5, 0.0], [0.0, 0.0], [1.2, 0.0]), [-0.5, 0.0])
    with pytest.raises(PmfcValueError, match="force_error must have 2 entries"):
        ft.activations([0.1], [0.0, 0.0], a0)
    with pytest.raises(PmfcValueError, match="NaN"):
        ft.activations([np.nan, 0.0], [0.0, 0.0], a0)
    with pytest.raises(PmfcTypeError, match="sequence of muscle names"):
        ForceTracking(5, [1.0])
    with pytest.raises(PmfcValueError, match="2 finite forces"):
        ForceTracking(["a", "b"], [1.0])
    with pytest.raises(PmfcValueError, match="kp"):
        ForceTracking(["a"], [1.0], kp=-1.0)
    with pytest.raises(PmfcTypeError, match="string"):
        ForceTracking("ab", [1.0, 2.0])


def test_force_tracking_needs_activation_dynamics(odemis7, worn):
    hold = SinusoidalExercise(center=np.radians([30.0, 30.0]), amplitude=0.0, frequency=0.0)
    with pytest.raises(PmfcValueError, match="activation_time_constants"):
        simulate(worn, hold, duration=0.1, muscles=odemis_muscles(odemis7),
                 muscle_controller=ForceTracking(odemis7.muscles, np.zeros(7)))
