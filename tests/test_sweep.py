"""pmfc.sweep: point-by-point agreement with pmfc.plan, shapes, executors, files, errors, the map."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import pmfc
import pmfc.plot
from pmfc.errors import NoDynamicsError, UnknownCoordinateError, UnknownMuscleError
from pmfc.planning.sweeping import METHODS, STATUSES, load, save, sweep
from pmfc.solvers import layout
from pmfc.targets import TargetError

ARM = pmfc.load_model("arm26")
Q90 = np.radians([0.0, 90.0])


def random_linear(seed=11, M=2, N=8, K=4, pmax=25.0):
    rng = np.random.default_rng(seed)
    A = rng.normal(0.0, 0.03, (M, N))
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(2e-4, 1e-3, N))
    tau = (rng.uniform(0.05, 0.3, N) * model.fmax) @ A.T
    device = pmfc.LinearDevice(rng.normal(0.0, 0.04, (M, K)), 0.0, pmax)
    f0 = pmfc.estimate(model, np.zeros(M), tau).forces
    active = [model.muscles[j] for j in np.flatnonzero(f0 > 1e-3 * model.fmax)]
    return model, tau, device, active


def flat_points(result, dims):
    return result.stack(pt=dims)


def assert_matches_plans(model, result, q, tau, dims, names, device, *, sample, tol, rng, nontarget="min_change"):
    flat = flat_points(result, dims)
    n = flat.sizes["pt"]
    checked = {"feasible": 0, "infeasible": 0}
    for k in rng.choice(n, min(sample, n), replace=False):
        pt = flat.isel(pt=int(k))
        targets = {m: float(pt[d]) for m, d in zip(names, dims, strict=True)}
        p = pmfc.plan(model, q, tau, targets, device=device, nontarget=nontarget)
        status = str(pt.status.values)
        assert status in ("feasible", "infeasible"), (targets, status, str(pt.reasons.values))
        assert p.feasible == bool(pt.feasible), (targets, p.status, status, p.reasons, str(pt.reasons.values))
        checked[p.status if p.status == "feasible" else "infeasible"] += 1
        if p.feasible:
            np.testing.assert_allclose(pt.forces.values, p.forces, rtol=0, atol=tol * model.fmax.max())
            cap = np.abs(np.asarray(p.nominal.moment_arms) * model.fmax).sum(axis=1).max()
            np.testing.assert_allclose(pt.tau_assist.values, p.tau_assist, rtol=0, atol=tol * cap)
            assert float(pt.verification_error) <= 1e-6
        else:
            assert np.all(np.isnan(pt.forces.values))
            # The point's own diagnosis (also where it came from a proof reused from another
            # point): lines that pmfc.plan gives there, in its order (it adds its nearest plan's).
            method, mine = str(pt.method.values), str(pt.reasons.values)
            if method == "fmax":
                assert p.reasons[0].startswith("target beyond fmax") and mine.startswith("target beyond fmax")
            else:
                kept = "; ".join(r for r in p.reasons if r in mine)  # the sweep leaves out nearest-plan lines
                assert mine and kept == mine, (targets, method, mine, p.reasons)
            checked["reused"] = checked.get("reused", 0) + (method == "proof-reused")
            checked["map"] = checked.get("map", 0) + (method == "map")
    return checked


SETUPS = {
    "arm26-ideal": lambda: (ARM, ARM.joint_torques(Q90, hand_force=[0, -19.8, 0]), None,
                            {"BIClong": np.linspace(0.0, 2.0, 11), "TRIlat": np.linspace(0.0, 2.0, 11)}),
    "arm26-orthosis4": lambda: (ARM, ARM.joint_torques(Q90, hand_force=[0, -19.8, 0]), pmfc.load_device("orthosis4"),
                                {"BIClong": np.linspace(0.85, 1.15, 11), "TRIlat": np.linspace(0.85, 1.15, 11)}),
}


def _random_setup():
    model, tau, device, active = random_linear()
    g = np.linspace(0.3, 1.7, 11)
    return model, tau, device, {active[0]: g, active[1]: g}


SETUPS["random-linear"] = _random_setup


@pytest.mark.parametrize("method", ["auto", "search"])
@pytest.mark.parametrize("name", list(SETUPS))
def test_random_sample_matches_single_plan_calls(name, method):
    # Two targets on two joints: the targets fix the multipliers, so the plan is unique and
    # both sides compute it to rounding.
    model, tau, device, targets = SETUPS[name]()
    q = Q90 if model is ARM else np.zeros(model.n_coordinates)
    kw = {"tau": tau} if model is not ARM else {"loads": 19.8}
    res = sweep(model, postures=q, targets=targets, device=device, progress=False, method=method, **kw)
    dims = [f"gamma_{m}" for m in targets]
    assert set(np.unique(res.status.values)) <= {"feasible", "infeasible"}
    checked = assert_matches_plans(model, res, q, tau, dims, list(targets), device, sample=16, tol=1e-9,
                                   rng=np.random.default_rng(0))
    assert checked["feasible"] > 0
    if device is not None:
        assert checked["infeasible"] > 0 and (res.status == "infeasible").any()
        # Reused proofs' (search) or the region map's (auto) reasons were compared too.
        assert checked["reused"] + checked["map"] > 0 and (method == "auto" or checked["map"] == 0)
        assert (res.method == "map").any() == (method == "auto")
        assert res.attrs["n_map_regions"] > 0 if method == "auto" else res.attrs["n_map_cells"] == 0
    # The fast path decided most points without a search of their own (closed form, a reused
    # proof or the region map).
    assert int(res.method.isin(["region", "proof-reused", "map", "fmax"]).sum()) > res.feasible.size // 2


@pytest.fixture
def exact_daqp(monkeypatch):
    """pmfc.plan's DAQP calls asked for an exact optimum (dual tolerance 1e-14, not DAQP's default)."""
    monkeypatch.setitem(layout.DAQP_OPTIONS, "dual_tol", 1e-14)


@pytest.mark.parametrize("nontarget", ["min_change", "weighted"])
def test_warm_false_gives_single_plan_calls_where_optima_are_not_unique(exact_daqp, nontarget):
    # Three joints, two targets: one free direction, and the non-target objective can have
    # several local optima across patterns. warm=False makes every point a single call's answer.
    model, tau, device, active = random_linear(M=3, N=10, K=5, pmax=60.0, seed=4)
    g = np.linspace(0.5, 1.5, 6)
    targets = {active[0]: g, active[1]: g}
    objective = nontarget if nontarget == "min_change" else {active[2]: 20.0, active[3]: 0.0}
    res = sweep(model, postures=np.zeros(3), tau=tau, targets=targets, device=device, warm=False, progress=False,
                nontarget=objective)
    assert not res.warm_started.any()
    dims = [f"gamma_{m}" for m in targets]
    checked = assert_matches_plans(model, res, np.zeros(3), tau, dims, list(targets), device, sample=10,
                                   tol=1e-9, rng=np.random.default_rng(3), nontarget=objective)
    assert checked["feasible"] > 0
    if nontarget == "weighted":
        assert res.attrs["nontarget"] == f"weighted {active[2]}=20, {active[3]}=0"


def test_one_target_over_postures_matches_plans(monkeypatch):
    # One target on two joints leaves one free direction for the non-target objective. The
    # sweep solves each region's QP exactly (a KKT system); pmfc.plan's DAQP calls stop at
    # DAQP's default dual tolerance (about 1e-7 fmax here). With DAQP asked for an exact
    # optimum the two agree to 1e-9 fmax.
    device = pmfc.load_device("orthosis4")
    elbow = np.radians([50.0, 90.0])
    res = sweep(ARM, postures={"r_elbow_flex": elbow}, loads=19.8, targets={"BIClong": np.linspace(0.75, 1.25, 21)},
                device=device, progress=False)
    assert res.feasible.dims == ("q_r_elbow_flex", "gamma_BIClong")
    for tol in (1e-6, 1e-9):
        if tol == 1e-9:
            monkeypatch.setitem(layout.DAQP_OPTIONS, "dual_tol", 1e-14)
        rng = np.random.default_rng(1)
        for a, e in enumerate(elbow):
            q = np.array([0.0, e])
            tau = ARM.joint_torques(q, hand_force=[0, -19.8, 0])
            sub = res.isel(q_r_elbow_flex=a).expand_dims("one")
            assert_matches_plans(ARM, sub.squeeze("one"), q, tau, ["gamma_BIClong"], ["BIClong"], device, sample=6,
                                 tol=tol, rng=rng)


def test_product_dimensions_coordinates_and_dataframe():
    P = np.radians([[0.0, 60.0], [0.0, 90.0], [10.0, 100.0]])
    res = sweep(ARM, postures=P, loads=[5.0, 19.8], targets={"BIClong": [0.9, 1.0, 1.1], "TRIlat": 1.0},
                progress=False)
    assert dict(res.feasible.sizes) == {"posture": 3, "load": 2, "gamma_BIClong": 3}
    assert res.forces.dims == ("posture", "load", "gamma_BIClong", "muscle")
    assert res.tau_assist.dims[-1] == "joint" and res.tau_task.dims == ("posture", "load", "joint")
    assert list(res.muscle.values) == list(ARM.muscles) and list(res.joint.values) == list(ARM.coordinates)
    np.testing.assert_allclose(res["q"].values, P)
    np.testing.assert_allclose(res["load"].values, [5.0, 19.8])
    assert float(res.gamma_TRIlat) == 1.0 and res.gamma_TRIlat.dims == ()
    assert res.forces.attrs["units"] == "N" and res.tau_assist.attrs["units"] == "N·m"
    # The task torque is the model's: gravity plus the load along g.
    g = ARM.gravity / np.linalg.norm(ARM.gravity)
    np.testing.assert_allclose(res.tau_task.values[1, 1], ARM.joint_torques(P[1], hand_force=19.8 * g))
    # Ratios are the targets where feasible (ideal device).
    ok = res.feasible.values
    np.testing.assert_allclose(res.ratios.sel(muscle="BIClong").values[ok],
                               np.broadcast_to(res.gamma_BIClong.values, ok.shape)[ok], rtol=1e-9)
    assert set(np.unique(res.status.values)) <= set(STATUSES)
    assert set(np.unique(res.method.values)) <= set(METHODS)
    df = res[["feasible", "nontarget_change"]].to_dataframe()
    assert len(df) == 18 and {"feasible", "nontarget_change"} <= set(df.columns)
    # The same points as a list: one dimension "point".
    lst = sweep(ARM, postures=P, loads=[5.0, 19.8, 10.0], targets={"BIClong": [0.9, 1.0, 1.1]}, grid="list",
                progress=False)
    assert dict(lst.feasible.sizes) == {"point": 3}
    np.testing.assert_allclose(lst.forces.isel(point=1), res.forces.isel(posture=1, load=1, gamma_BIClong=1),
                               atol=1e-9 * ARM.fmax.max())
    # Absolute targets and a mapping of postures.
    ab = sweep(ARM, postures={"r_elbow_flex": np.radians([80.0, 90.0])}, loads=19.8,
               targets={"BIClong": pmfc.Force([300.0, 360.0])}, progress=False)
    assert ab.feasible.dims == ("q_r_elbow_flex", "force_BIClong") and bool(ab.feasible.all())
    np.testing.assert_allclose(ab.forces.sel(muscle="BIClong").values, [[300.0, 360.0]] * 2, rtol=1e-9)


def test_tau_for_a_model_without_dynamics():
    model, tau, device, active = random_linear(M=3, N=8, K=4, pmax=60.0, seed=5)
    taus = np.array([tau, 0.8 * tau])
    res = sweep(model, postures=np.zeros(3), tau=taus, targets={active[0]: [0.8, 1.0]}, device=device,
                progress=False)
    assert dict(res.feasible.sizes) == {"task": 2, f"gamma_{active[0]}": 2}
    np.testing.assert_allclose(res.tau_task.values, taus)
    for s in range(2):
        p = pmfc.plan(model, np.zeros(3), taus[s], {active[0]: 0.8}, device=device)
        assert p.feasible == bool(res.feasible.isel(task=s)[0])
    with pytest.raises(NoDynamicsError, match="tau="):
        sweep(model, postures=np.zeros(3), loads=[1.0], targets={active[0]: 1.0})
    with pytest.raises(NoDynamicsError, match="tau="):
        sweep(model, postures=np.zeros(3), targets={active[0]: 1.0})


def test_dask_and_thread_pool_give_the_in_process_result():
    distributed = pytest.importorskip("distributed")
    kw = dict(postures={"r_elbow_flex": np.radians([60.0, 90.0])}, loads=[10.0, 19.8],
              targets={"BIClong": np.linspace(0.8, 1.2, 7)}, device=pmfc.load_device("orthosis4"), chunks=3,
              progress=False)
    here = sweep(ARM, **kw).assign_attrs(seconds=0.0)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as client:
        on_dask = sweep(ARM, executor=client, **kw).assign_attrs(seconds=0.0)
    _assert_same_result(here, on_dask)
    with ThreadPoolExecutor(2) as ex:
        threads = sweep(ARM, executor=ex, **kw).assign_attrs(seconds=0.0)
    _assert_same_result(here, threads)


def _assert_same_result(a, b):
    """The same sweep result: every label, verdict and method identical, numbers to rounding.

    BLAS called from several threads at once may sum in another order, so floats can
    differ in their last bits (seen once on a loaded machine); 1e-12 of each variable's
    scale is far below any tolerance the sweep certifies to.
    """
    assert set(a.data_vars) == set(b.data_vars) and a.attrs == b.attrs
    xr.testing.assert_identical(a.coords.to_dataset(), b.coords.to_dataset())
    for name in a.data_vars:
        x, y = a[name], b[name]
        assert x.dims == y.dims and x.attrs == y.attrs, name
        if x.dtype.kind == "f":
            scale = max(1.0, float(np.nanmax(np.abs(x.values), initial=0.0)))
            np.testing.assert_allclose(y.values, x.values, rtol=0, atol=1e-12 * scale, err_msg=name)
        else:
            np.testing.assert_array_equal(y.values, x.values, err_msg=name)


def test_save_and_load_round_trip(tmp_path):
    res = sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": [0.9, 1.1], "TRIlat": [1.0, 3.0]},
                device=pmfc.load_device("orthosis4"), progress=False)
    path = save(res, tmp_path / "sweep.nc")
    back = load(path)
    xr.testing.assert_identical(res, back)
    assert back.status.dtype.kind == "U"


def test_save_and_load_zarr(tmp_path):
    pytest.importorskip("zarr", reason="zarr is not installed (extras 'sweep' and 'test')")
    res = sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": [0.9, 1.1]}, progress=False)
    xr.testing.assert_identical(res, load(save(res, tmp_path / "sweep.zarr")))


def test_bad_input_names_what_is_wrong():
    with pytest.raises(UnknownMuscleError, match="BIClng.*BIClong"):
        sweep(ARM, postures=Q90, targets={"BIClng": [1.0]})
    with pytest.raises(UnknownCoordinateError, match="elbow"):
        sweep(ARM, postures={"elbow": [1.0]}, targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match=r"postures must have shape \(2,\) or \(P, 2\).*got shape \(3,\)"):
        sweep(ARM, postures=[0.0, 1.0, 2.0], targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match="postures: coordinate 'r_elbow_flex'"):
        sweep(ARM, postures=[0.0, 9.0], targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match=r"tau must be .*\(2,\) or \(S, 2\).*got shape \(2, 3\)"):
        sweep(ARM, postures=Q90, tau=np.zeros((2, 3)), targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match="not both"):
        sweep(ARM, postures=Q90, tau=np.zeros(2), loads=1.0, targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match=r"same length.*\[2, 3\]"):
        sweep(ARM, postures=np.zeros((2, 2)), targets={"BIClong": [1.0, 1.1, 1.2]}, grid="list")
    with pytest.raises(TargetError, match=r"targets\['BIClong'\].*>= 0, got -0.5"):
        sweep(ARM, postures=Q90, targets={"BIClong": [1.0, -0.5]})
    with pytest.raises(TargetError, match="1-D"):
        sweep(ARM, postures=Q90, targets={"BIClong": np.ones((2, 2))})
    with pytest.raises(TargetError, match="non-empty mapping"):
        sweep(ARM, postures=Q90, targets={})
    with pytest.raises(ValueError, match="grid must be"):
        sweep(ARM, postures=Q90, targets={"BIClong": 1.0}, grid="zip")
    with pytest.raises(ValueError, match="loads must be"):
        sweep(ARM, postures=Q90, loads=np.ones((2, 2)), targets={"BIClong": 1.0})


def test_ratio_of_an_idle_muscle_is_undefined_not_an_error():
    # BRA carries nothing at elbow 90 deg with a load (README): a ratio of it is undefined there.
    res = sweep(ARM, postures={"r_elbow_flex": np.radians([90.0])}, loads=19.8, targets={"BRA": [0.5, 1.0]},
                progress=False)
    assert (res.status == "undefined").all()
    assert "carries no force" in str(res.reasons.values.flat[0])


def test_search_limit_is_undecided_never_infeasible():
    sys.path.insert(0, str(Path(__file__).parent / "benchmarks"))
    from bench_plan import problem

    model, device, taus, _ = problem()
    f0 = pmfc.estimate(model, np.zeros(7), taus[0]).forces
    a, b = (model.muscles[j] for j in np.flatnonzero(f0 > 1e-3 * model.fmax)[:2])
    # x4 is infeasible: pmfc.plan proves it in 21 boxes of its torque search; 5 decide nothing.
    res = sweep(model, postures=np.zeros(7), tau=taus[0], targets={a: 1.0, b: [1.0, 4.0]}, device=device,
                max_nodes=5, progress=False)
    st = res.status.values.ravel()
    assert st[0] == "feasible" and st[1] == "undecided"
    assert "max_nodes=5" in str(res.reason.values.ravel()[1])
    assert pmfc.plan(model, np.zeros(7), taus[0], {a: 1.0, b: 4.0}, device=device).status == "infeasible"
    assert bool(np.isnan(res.forces.values.reshape(2, -1)[1]).all())


def test_feasibility_map_renders(tmp_path):
    import matplotlib.image

    g = np.linspace(0.85, 1.15, 9)
    res = sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": g, "TRIlat": g},
                device=pmfc.load_device("orthosis4"), progress=False)
    ax = pmfc.plot.feasibility_map(res, x="gamma_TRIlat", y="gamma_BIClong")
    assert ax.pmfc_reasons and all("device limits" in r for r in ax.pmfc_reasons.values())
    out = tmp_path / "map.png"
    ax.figure.savefig(out, dpi=60)
    img = matplotlib.image.imread(out)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 0.05
    # A ratio against a joint angle, other dimensions picked by index.
    res2 = sweep(ARM, postures={"r_elbow_flex": np.radians([60.0, 90.0, 120.0])}, loads=[10.0, 19.8],
                 targets={"BIClong": np.linspace(0.8, 1.2, 5)}, device=pmfc.load_device("orthosis4"), progress=False)
    ax2 = pmfc.plot.feasibility_map(res2, x="gamma_BIClong", y="q_r_elbow_flex", select={"load": 1})
    assert "deg" in ax2.get_ylabel()
    with pytest.raises(ValueError, match="several values"):
        pmfc.plot.feasibility_map(res2, x="gamma_BIClong", y="q_r_elbow_flex")
    with pytest.raises(ValueError, match="no dimension 'gamma_TRIlat'"):
        pmfc.plot.feasibility_map(res2, x="gamma_TRIlat", y="q_r_elbow_flex")


def test_fast_path_and_plain_loop_agree():
    model, tau, device, active = random_linear(M=2, N=8, K=4, pmax=40.0, seed=2)
    g = np.linspace(0.5, 1.5, 7)
    kw = dict(postures=np.zeros(2), tau=tau, targets={active[0]: g, active[1]: g}, device=device, progress=False)
    fast, slow = sweep(model, **kw), sweep(model, fast=False, **kw)
    assert (fast.status == slow.status).all()
    assert set(np.unique(slow.method.values)) <= {"plan", "fmax", "consistency"}
    ok = fast.feasible.values
    np.testing.assert_allclose(fast.forces.values[ok], slow.forces.values[ok], atol=1e-9 * model.fmax.max())


def test_sweep_agrees_with_plan_on_the_planners_regression_cases():
    """The planner's hypothesis-found cases give the same verdicts and forces through the sweep."""
    from test_plan_properties import REGRESSIONS

    for A, pcsa, tau, targets in REGRESSIONS:
        model = pmfc.Model.from_arrays(np.array(A), pcsa=pcsa)
        q = np.zeros(model.n_coordinates)
        ref = pmfc.plan(model, q, np.array(tau), targets)
        grid = {m: ([v.value] if isinstance(v, pmfc.Activation) else [v]) for m, v in targets.items()}
        grid = {m: (pmfc.Activation(np.array(g)) if isinstance(targets[m], pmfc.Activation) else np.array(g))
                for m, g in grid.items()}
        res = sweep(model, postures=q, tau=np.array(tau), targets=grid)
        assert bool(res.feasible.values.ravel()[0]) == ref.feasible
        if ref.feasible:
            np.testing.assert_allclose(res.forces.values.reshape(-1, model.n_muscles)[0], ref.forces,
                                       atol=1e-9 * model.fmax.max())


# -- the device's pressures per posture, the progress bar, the inputs checked at the door -------
def _tiled_pressures(device, model, q, forces):
    """The pressures as computed before: the device's kinematics once per point (its posture tiled)."""
    return device.pressures(device.device_posture(model, np.tile(q, (len(forces), 1))), forces)


def test_pressures_take_each_postures_kinematics_once_and_are_unchanged(monkeypatch):
    from pmfc.device import Device
    from pmfc.planning import sweeping

    dev = pmfc.load_device("orthosis4")
    angles = np.radians([60.0, 90.0])
    g = np.linspace(0.85, 1.15, 7)
    calls, inside = [], []
    geometry, add = Device._geometry, sweeping._TaskSweep.add_pressures

    def counting_geometry(self, q, jac):
        if inside:
            calls[-1] += 1
        return geometry(self, q, jac)

    def counting_add(self):
        calls.append(0)
        inside.append(True)
        try:
            add(self)
        finally:
            inside.pop()

    monkeypatch.setattr(Device, "_geometry", counting_geometry)
    monkeypatch.setattr(sweeping._TaskSweep, "add_pressures", counting_add)
    res = sweep(ARM, postures={"r_elbow_flex": angles}, loads=19.8, targets={"BIClong": g, "TRIlat": g},
                device=dev, progress=False)
    assert calls == [1, 1]  # one kinematics pass per posture (task), whatever its feasible points
    for k, a in enumerate(angles):
        pt = res.isel(q_r_elbow_flex=k).stack(pt=("gamma_BIClong", "gamma_TRIlat"))
        ok = pt.feasible.values
        assert ok.sum() > 1
        forces = pt.device_forces.values.T[ok]
        q = np.array([0.0, a])
        np.testing.assert_array_equal(pt.pressures.values.T[ok], _tiled_pressures(dev, ARM, q, forces))
        assert np.isnan(pt.pressures.values.T[~ok]).all()


def test_device_pressures_of_one_posture_and_many_force_vectors():
    dev = pmfc.load_device("orthosis4")
    q = dev.device_posture(ARM, Q90)
    lo, hi = dev.force_limits(q)
    F = lo + np.linspace(0.0, 1.0, 5)[:, None] * (hi - lo)
    P = dev.pressures(q, F)
    assert P.shape == F.shape
    np.testing.assert_array_equal(P, dev.pressures(np.tile(q, (5, 1)), F))
    np.testing.assert_array_equal(P[2], dev.pressures(q, F[2]))
    with pytest.raises(ValueError, match=r"forces must have shape \(4,\) or \(T, 4\).*got shape \(5, 3\)"):
        dev.pressures(q, F[:, :3])
    with pytest.raises(ValueError, match=r"forces must have shape .*\(2, 4\).*got shape \(5, 4\)"):
        dev.pressures(np.tile(q, (2, 1)), F)


class _RecordingBar:
    """A stand-in for tqdm that logs its updates (and the sweep's steps, through ``events``)."""

    events: list = []

    def __init__(self, total, **kw):
        self.total, self.n, self.closed = total, 0, False
        _RecordingBar.events.append(("open", total))

    def update(self, k):
        assert k > 0 and not self.closed
        self.n += k
        _RecordingBar.events.append(("update", self.n))

    def close(self):
        self.closed = True
        _RecordingBar.events.append(("close", self.n))


def _record_progress(monkeypatch):
    import tqdm.auto

    from pmfc.planning import sweeping

    _RecordingBar.events = events = []
    monkeypatch.setattr(tqdm.auto, "tqdm", _RecordingBar)
    add, assemble = sweeping._TaskSweep.add_pressures, sweeping._assemble

    def logged_add(self):
        add(self)
        events.append(("pressures", None))

    def logged_assemble(*a):
        out = assemble(*a)
        events.append(("assembled", None))
        return out

    monkeypatch.setattr(sweeping._TaskSweep, "add_pressures", logged_add)
    monkeypatch.setattr(sweeping, "_assemble", logged_assemble)
    return events


@pytest.mark.parametrize("threads", [False, True])
def test_progress_bar_is_full_only_when_the_sweep_is_done(monkeypatch, threads):
    events = _record_progress(monkeypatch)
    kw = dict(postures={"r_elbow_flex": np.radians([60.0, 90.0, 120.0])}, loads=19.8,
              targets={"BIClong": np.linspace(0.85, 1.15, 6), "TRIlat": np.linspace(0.85, 1.15, 6)},
              device=pmfc.load_device("orthosis4"), progress=True)
    if threads:
        with ThreadPoolExecutor(2) as ex:
            res = sweep(ARM, executor=ex, chunks=3, **kw)
    else:
        res = sweep(ARM, **kw)
    total = res.status.size
    assert events[0] == ("open", total) and events[-1] == ("close", total)
    updates = [i for i, (e, _) in enumerate(events) if e == "update"]
    full = [i for i in updates if events[i][1] == total]
    assert full == [updates[-1]]  # full once, at the last update
    last_pressures = max(i for i, (e, _) in enumerate(events) if e == "pressures")
    assembled = events.index(("assembled", None))
    assert last_pressures < assembled < full[0]  # ... after every task's pressures and the dataset
    assert sum(e == "pressures" for e, _ in events) == 3
    if not threads:
        # In process, each task's last point is reported after its own pressures: the bar counts that work.
        per_task = total // 3
        for k in range(1, 3):
            done = next(i for i in updates if events[i][1] >= k * per_task)
            nth_pressures = [i for i, (e, _) in enumerate(events) if e == "pressures"][k - 1]
            assert nth_pressures < done


def test_progress_bar_off_and_default(monkeypatch):
    events = _record_progress(monkeypatch)
    kw = dict(postures=Q90, loads=19.8, targets={"BIClong": [0.9, 1.0]}, device=pmfc.load_device("orthosis4"))
    sweep(ARM, progress=False, **kw)
    assert not any(e in ("open", "update", "close") for e, _ in events)
    sweep(ARM, **kw)  # progress=None: the bar is made (tqdm shows it after 2 s) and ends full
    bar = [ev for ev in events if ev[0] in ("open", "update", "close")]
    assert bar[0] == ("open", 2) and bar[-2:] == [("update", 2), ("close", 2)]


class _TwiceMapping(Mapping):
    """A mapping whose items name one muscle twice (as a hand-made Mapping can)."""

    def __init__(self, items):
        self._items = items

    def __getitem__(self, key):
        return dict(self._items)[key]

    def __iter__(self):
        return iter(k for k, _ in self._items)

    def __len__(self):
        return len(self._items)


def test_inputs_are_checked_at_the_door():
    kw = dict(postures=Q90, loads=19.8, targets={"BIClong": [1.0]})
    for bad in ("x", 3, object()):
        with pytest.raises(TypeError, match=r"executor must be None .*submit"):
            sweep(ARM, executor=bad, **{**kw, "progress": False})
    with pytest.raises(TypeError, match=r"executor .*the class ThreadPoolExecutor \(pass an instance\)"):
        sweep(ARM, executor=ThreadPoolExecutor, **kw)
    with pytest.raises(ValueError, match="chunks must be an integer >= 1, got 0"):
        sweep(ARM, chunks=0, **kw)
    for bad in (1.5, "2", True, None.__class__):
        with pytest.raises(TypeError, match="chunks must be an integer >= 1"):
            sweep(ARM, chunks=bad, **kw)
    for bad in ("yes", 1, 0, [True]):
        with pytest.raises(TypeError, match="progress must be True, False or None"):
            sweep(ARM, progress=bad, **kw)
    # targets: empty, NaN, negative, not numbers, a muscle twice
    for bad in ([], np.array([]), np.zeros((0,))):
        with pytest.raises(TargetError, match=r"targets\['BIClong'\] is empty"):
            sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": bad})
    for bad in ([1.0, np.nan], -0.1, [np.inf], [0.9, -1.0]):
        with pytest.raises(TargetError, match=r"targets\['BIClong'\]: every ratio must be finite and >= 0"):
            sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": bad})
    for bad in (True, [1.0, False], "1.0", ["0.9", "1.1"], np.array([True])):
        with pytest.raises(TargetError, match=r"targets\['BIClong'\] must be numbers"):
            sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": bad})
    # ... and given as Force or Activation (refused by them, or by the sweep)
    for make, vals in ((pmfc.Force, []), (pmfc.Activation, np.zeros(0)), (pmfc.Force, [np.nan]),
                       (pmfc.Activation, [0.2, -1.0]), (pmfc.Force, "10"), (pmfc.Force, [True])):
        with pytest.raises(TargetError, match=r"empty|finite|>= 0|numbers|force|activation"):
            sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": make(vals)})
    with pytest.raises(UnknownMuscleError):
        sweep(ARM, postures=Q90, loads=19.8, targets={3: [1.0]})
    with pytest.raises(TargetError, match="muscle 'BIClong' is given twice"):
        sweep(ARM, postures=Q90, loads=19.8, targets=_TwiceMapping([("BIClong", [1.0]), ("BIClong", [0.9])]))
    # postures and task torques: none given
    with pytest.raises(ValueError, match=r"postures\['r_elbow_flex'\] is empty"):
        sweep(ARM, postures={"r_elbow_flex": []}, loads=19.8, targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match="postures: an empty mapping"):
        sweep(ARM, postures={}, loads=19.8, targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match=r"postures is empty \(shape \(0, 2\)\)"):
        sweep(ARM, postures=np.zeros((0, 2)), loads=19.8, targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match="loads is empty"):
        sweep(ARM, postures=Q90, loads=[], targets={"BIClong": [1.0]})
    with pytest.raises(ValueError, match=r"tau is empty \(shape \(0, 2\)\)"):
        sweep(ARM, postures=Q90, tau=np.zeros((0, 2)), targets={"BIClong": [1.0]})
    # integer targets, numpy integer chunks and pmfc.Ratio grids are accepted
    res = sweep(ARM, postures=Q90, loads=19.8, targets={"BIClong": [1]}, chunks=np.int64(1), progress=False)
    assert res.status.size == 1 and "gamma_BIClong" in res.dims
    kw = dict(postures=Q90, loads=19.8, device=pmfc.load_device("orthosis4"), progress=False)
    as_ratio = sweep(ARM, targets={"BIClong": pmfc.Ratio(np.array([0.9, 1.1]))}, **kw)
    xr.testing.assert_identical(as_ratio.drop_attrs(), sweep(ARM, targets={"BIClong": [0.9, 1.1]}, **kw).drop_attrs())


def test_short_reasons_are_cut_at_a_word_with_an_ellipsis():
    from pmfc.planning.sweeping import _cut

    assert _cut("device limits: p1", 80) == "device limits: p1"
    long = "the muscles cannot produce this torque within 0 <= f <= fmax (r_shoulder_elev: asked 7774.25 N·m)"
    cut = _cut(long, 80)
    assert len(cut) <= 80 and cut.endswith("…") and long.startswith(cut[:-1]) and long[len(cut) - 1] in " ,;:"
