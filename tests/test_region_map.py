"""The region map (pmfc.regions) against a brute-force enumeration of every muscle-state pattern."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import pmfc
from pmfc import sweep
from pmfc.planning.regions import CONTAINS_TOL, RegionMap, TooManyRegionsError
from pmfc.solvers.highs import solve_lp

FREE, ZERO, SAT = 0, -1, 1


def _small_case(seed: int):
    """A random model of 4-7 muscles on 1-3 joints (one-joint muscles, duplicates), a task and a device."""
    rng = np.random.default_rng(seed)
    M = int(rng.integers(1, 4))
    N = int(rng.integers(4, 8))
    A = np.zeros((M, N))
    for j in range(N):
        joints = rng.choice(M, int(rng.integers(1, min(M, 2) + 1)), replace=False)
        A[joints, j] = rng.uniform(0.01, 0.05, len(joints)) * rng.choice([-1.0, 1.0], len(joints))
    if N >= 5:  # a duplicate muscle: its hyperplanes coincide with another's
        A[:, -1] = A[:, 0]
    pcsa = rng.uniform(2e-4, 2e-3, N)
    if N >= 5:
        pcsa[-1] = pcsa[0]
    model = pmfc.Model.from_arrays(A, pcsa=pcsa)
    tau = A @ (rng.uniform(0.0, 0.4, N) * model.fmax)
    kind = seed % 4
    if kind == 0:  # bounded, as many actuators as joints or more
        K = M + int(rng.integers(0, 2))
        device = pmfc.LinearDevice(rng.normal(0, 0.04, (M, K)), 0.0, float(rng.uniform(20, 150)))
    elif kind == 1:  # bounded, fewer actuators than joints (a thin torque set) or two-sided
        K = max(1, M - 1)
        device = pmfc.LinearDevice(rng.normal(0, 0.04, (M, K)), -40.0, 40.0)
    elif kind == 2 and M > 1:  # ideal at some joints: the others unactuated
        device = pmfc.IdealDevice(joints=list(model.coordinates[: M - 1]))
    else:  # a bounded device that cannot make zero torque
        device = pmfc.LinearDevice(np.abs(rng.normal(0, 0.04, (M, M))), 10.0, 60.0)
    return model, tau, device


class _Cold:
    """A pattern's LP written out afresh over ``x = [mu, p, t]`` (the map's own LPs share one warm layout)."""

    def __init__(self, geo, st, strict):
        M, K, R = geo.sizes
        n = M + K + 1
        Hs, act = geo.Hs, geo.active
        free, zero, sat = (st == FREE) & act, (st == ZERO) & act, (st == SAT) & act
        blocks, rhs = [], []
        for mask, sign, level, use_t in ((free, -1.0, 0.0, True), (free, 1.0, 1.0, True), (zero, 1.0, 0.0, strict),
                                         (sat, -1.0, -1.0, strict)):
            blk = np.zeros((int(mask.sum()), n))
            blk[:, :M] = sign * Hs[mask]
            if use_t:
                blk[:, -1] = 1.0
            blocks.append(blk)
            rhs.append(np.full(blk.shape[0], level))
        self.A_ub, self.b_ub = np.vstack(blocks), np.concatenate(rhs)
        self.A_eq = np.zeros((R, n))
        self.A_eq[:, :M] = geo.B[:, free] @ Hs[free]
        self.A_eq[:, M:M + K] = geo.E
        self.b_eq = geo.tau - geo.B[:, sat].sum(axis=1)
        self.lb = np.concatenate([np.full(M, -np.inf), geo.lo, [-1.0]])
        self.ub = np.concatenate([np.full(M, np.inf), geo.hi, [1.0]])

    def solve(self, c, A_eq=None, b_eq=None):
        return solve_lp(c, self.lb, self.ub, A_ub=self.A_ub, b_ub=self.b_ub,
                        A_eq=self.A_eq if A_eq is None else A_eq, b_eq=self.b_eq if b_eq is None else b_eq,
                        primal_tol=1e-9)

    def margin(self):
        c = np.zeros(len(self.lb))
        c[-1] = -1.0
        res = self.solve(c)
        return None if res.status != "optimal" else (float(res.x[-1]), res.x)


def _brute_force(rm: RegionMap):
    """Every pattern's closed region at eps = 0: (states, margin on all muscles, margin on free ones, a point)."""
    geo = rm._geo
    N = rm.model.n_muscles
    out = []
    for combo in itertools.product((ZERO, FREE, SAT), repeat=N):
        st = np.array(combo, dtype=np.int8)
        if np.any((st != ZERO) & ~geo.active):
            continue
        closed = _Cold(geo, st, False).margin()
        if closed is None:
            continue
        strict = _Cold(geo, st, True).margin()
        out.append((st, None if strict is None else strict[0], closed[0], closed[1]))
    return out


def _covered(rm: RegionMap, mu: np.ndarray, tol: float = 1e-7) -> bool:
    """Whether multiplier ``mu`` lies in the closed cell of some region of the map."""
    geo = rm._geo
    h = geo.Hs @ mu
    for r in rm:
        st = r.states
        ok = np.all(h[(st == ZERO) & geo.active] <= tol) and np.all(h[st == SAT] >= 1 - tol)
        free = st == FREE
        ok = ok and np.all(h[free & geo.active] >= -tol) and np.all(h[free] <= 1 + tol)
        if ok:
            return True
    return False


def _sample_points(rm: RegionMap, st: np.ndarray, rng, k: int = 4):
    """Points (mu, p) of a pattern's closed region: LP optima in random directions."""
    r = _Cold(rm._geo, st, False)
    r.lb[-1] = r.ub[-1] = 0.0
    r.lb, r.ub = np.maximum(r.lb, -1e3), np.minimum(r.ub, 1e3)
    pts = []
    for _ in range(k):
        c = rng.normal(size=len(r.lb))
        c[-1] = 0.0
        res = r.solve(c)
        if res.status == "optimal":
            pts.append(res.x)
    return pts


@pytest.mark.parametrize("seed", range(16))
def test_map_equals_brute_force_enumeration(seed):
    model, tau, device = _small_case(seed)
    q = np.zeros(model.n_coordinates)
    rm = pmfc.regions(model, q, tau, device=device)
    assert rm.coverage.complete
    mapped = {r.states.tobytes() for r in rm}
    rng = np.random.default_rng(seed)
    for st, strict, _, _ in _brute_force(rm):
        if strict is not None and strict > 1e-7:  # a cell with interior points in the feasible set
            assert st.tobytes() in mapped, f"pattern {st} (margin {strict:.3g}) is missing from the map"
        for x in _sample_points(rm, st, rng):  # every feasible multiplier lies in a region of the map
            assert _covered(rm, x[: model.n_coordinates]), f"a point of pattern {st} lies in no region"
    # Every region of the map is a true (non-empty) region.
    for r in rm:
        assert _Cold(rm._geo, r.states, False).margin() is not None


@pytest.mark.parametrize("seed", [0, 1, 3, 4, 7])
def test_reachable_sets_agree_with_brute_force(seed):
    """contains() against one LP per pattern of the enumeration, at random target points."""
    model, tau, device = _small_case(seed)
    q = np.zeros(model.n_coordinates)
    rm = pmfc.regions(model, q, tau, device=device)
    f0 = rm.nominal.forces
    on = [m for m, f in zip(model.muscles, f0, strict=True) if f > 1e-3]
    if len(on) < 2:
        pytest.skip("fewer than two active muscles in this random case")
    pair = on[:2]
    rs = rm.reachable(pair)
    rng = np.random.default_rng(seed)
    acts = rng.uniform(0.0, 1.0, (60, 2))
    got = rs.contains({pair[0]: pmfc.Activation(acts[:, 0]), pair[1]: pmfc.Activation(acts[:, 1])})
    idx = [model.muscle_index(m) for m in pair]
    brute = _brute_force(rm)
    for a, g in zip(acts, got, strict=True):
        want = any(_pattern_hits(rm, st, idx, a) for st, _, _, _ in brute)
        assert g == want, f"contains({a}) = {g}, enumeration says {want}"


def _pattern_hits(rm, st, idx, a):
    geo = rm._geo
    s = st[idx]
    if np.any((s == ZERO) & (a > CONTAINS_TOL)) or np.any((s == SAT) & (a < 1 - CONTAINS_TOL)):
        return False
    r = _Cold(geo, st, False)
    r.lb[-1] = r.ub[-1] = 0.0
    free = np.flatnonzero(s == FREE)
    extra = np.zeros((len(free), len(r.lb)))
    extra[:, : geo.Hs.shape[1]] = geo.Hs[np.array(idx)[free]]
    res = r.solve(np.zeros(len(r.lb)), np.vstack([r.A_eq, extra]), np.concatenate([r.b_eq, a[free]]))
    return res.status == "optimal"


def test_intervals_and_polygons_on_arm26():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    rm = pmfc.regions(model, q, tau, device=pmfc.IdealDevice(joints=["r_elbow_flex"]))
    iv = rm.reachable("BIClong").intervals
    assert iv.shape[1] == 2 and np.all(iv[:, 0] <= iv[:, 1])
    f0 = rm.nominal.forces[model.muscle_index("BIClong")]
    assert np.any((iv[:, 0] <= f0 + 1e-6) & (iv[:, 1] >= f0 - 1e-6))  # the nominal force is reachable
    # A plan's verdict agrees with the reachable set, on both sides of its boundary.
    gammas = np.array([0.2, 0.5, 0.8, 0.84, 1.0, 1.5, 1.7, 1.74, 3.0])
    got = rm.reachable("BIClong").contains({"BIClong": gammas})
    assert got.shape == (len(gammas),) and got.any() and not got.all()
    for g, hit in zip(gammas, got, strict=True):
        p = pmfc.plan(model, q, tau, {"BIClong": float(g)}, device=pmfc.IdealDevice(joints=["r_elbow_flex"]))
        assert hit == (p.status == "feasible"), g
    assert rm.reachable("BRA").contains({"BRA": pmfc.Force(500.0)})
    polys = rm.reachable(["BRA", "BIClong"]).polygons
    assert polys and all(P["activations"].shape[1] == 2 for P in polys)


def test_errors():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    with pytest.raises(TooManyRegionsError, match="max_regions=3"):
        pmfc.regions(model, q, tau, max_regions=3)
    with pytest.raises(pmfc.PmfcValueError, match="norm"):
        pmfc.regions(model, q, tau, hand_force=pmfc.HandForceBounds(norm=10.0))
    rm = pmfc.regions(model, q, tau, device="orthosis4")
    with pytest.raises(pmfc.UnknownMuscleError, match="BRA"):
        rm.reachable("BRAA")
    with pytest.raises(pmfc.PmfcValueError, match="two muscles"):
        _ = rm.reachable("BRA").polygons
    with pytest.raises(pmfc.targets.TargetError, match="each of"):
        rm.reachable(["BRA", "BIClong"]).contains({"BRA": 0.5})


def _enumerated_optimum(model, q, tau, device, targets):
    """The least non-target change over every full pattern (3^N node QPs), or None: the brute force."""
    from pmfc.planning.engine import solve_node, target_state
    from pmfc.planning.targets import resolve_targets
    from pmfc.planning.task import TaskSetup

    nominal = pmfc.estimate(model, q, tau)
    setup = TaskSetup.build(model, q, tau, nominal, device, "min_change")
    wanted = resolve_targets(targets, model.muscles, nominal.forces, model.fmax)
    alpha = wanted.desired / model.fmax[wanted.muscles]
    fixed = {int(j): float(a) for j, a in zip(wanted.muscles, alpha, strict=True)}
    pb = setup.problem(fixed, setup.weights(wanted.muscles, "min_change"), setup.a0)
    if pb is None:
        return None
    best = None
    stats = {"nodes": 0, "pruned_infeasible": 0}
    for combo in itertools.product((ZERO, FREE, SAT), repeat=model.n_muscles):
        st = np.array(combo, dtype=np.int8)
        if any(st[j] != target_state(a) for j, a in fixed.items()):
            continue
        node = solve_node(pb, st, stats)
        if node is not None and (best is None or node.value < best.value):
            best = node
    return best


@pytest.mark.parametrize("seed", range(12))
def test_region_plans_are_the_enumerated_global_optimum(seed):
    model, tau, device = _small_case(seed)
    q = np.zeros(model.n_coordinates)
    f0 = pmfc.estimate(model, q, tau).forces
    rng = np.random.default_rng(100 + seed)
    active = [m for m, f, fm in zip(model.muscles, f0, model.fmax, strict=True) if f > 1e-3 * fm]
    if not active:
        pytest.skip("no active muscle in this random case")
    for k in range(3):
        chosen = rng.choice(active, min(len(active), 1 + k % 2), replace=False)
        targets = {str(m): float(rng.uniform(0.3, 1.7)) for m in chosen}
        p = pmfc.plan(model, q, tau, targets, device=device, method="regions")
        best = _enumerated_optimum(model, q, tau, device, targets)
        search = pmfc.plan(model, q, tau, targets, device=device)
        assert p.status == search.status == ("feasible" if best is not None else "infeasible"), targets
        if best is None:  # proved by the map, or by targets beyond fmax or inconsistent before any search
            assert p.certificate.get("proof") == "region map" or any(
                "beyond fmax" in r or "inconsistent" in r for r in p.reasons)
            continue
        assert p.certificate["optimum"] == "global" and p.verify().ok
        assert p.nontarget_change == pytest.approx(best.value, abs=1e-9, rel=1e-7)
        assert p.nontarget_change <= search.nontarget_change + 1e-9


def test_batched_region_plans_equal_single_plans():
    """The reproducer: a batch's frame settles on another local optimum by the search, never by the map."""
    model = pmfc.load_model("arm26")
    Q = np.array([[-0.25, 1.31], [0.81, 1.79]])
    tau = np.array([[1.36, 3.48], [7.06, 1.41]])
    batch = pmfc.plan(model, Q, tau, [{"BIClong": 0.9}] * 2, method="regions")
    for t in range(2):
        single = pmfc.plan(model, Q[t], tau[t], {"BIClong": 0.9}, method="regions")
        assert batch[t].status == single.status == "feasible"
        np.testing.assert_allclose(batch[t].forces, single.forces, atol=1e-6 * model.fmax.max())
        assert batch[t].certificate["optimum"] == "global"
    assert batch[1].nontarget_change < 1e-9  # the search's batch frame had 1.70 here


def test_plan_method_errors():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    with pytest.raises(pmfc.PmfcValueError, match="method must be one of"):
        pmfc.plan(model, q, tau, {"BIClong": 0.9}, method="map")
    with pytest.raises(pmfc.PmfcValueError, match="norm"):
        pmfc.plan(model, q, tau, {"BIClong": 0.9}, method="regions", hand_force=pmfc.HandForceBounds(norm=5.0))


# -- sweeps from the map ----------------------------------------------------------------------
def _sweep_case(seed=11, M=2, N=8, K=4):
    rng = np.random.default_rng(seed)
    A = rng.normal(0.0, 0.03, (M, N))
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(2e-4, 1e-3, N))
    tau = (rng.uniform(0.05, 0.3, N) * model.fmax) @ A.T
    device = pmfc.LinearDevice(rng.normal(0.0, 0.04, (M, K)), 0.0, 25.0)
    f0 = pmfc.estimate(model, np.zeros(M), tau).forces
    active = [model.muscles[j] for j in np.argsort(-f0 / model.fmax)[:2]]
    return model, tau, device, active


def test_sweep_by_regions_agrees_with_the_search_and_is_never_undecided():
    model, tau, device, (m0, m1) = _sweep_case()
    g = np.linspace(0.0, 2.0, 9)
    kw = dict(postures=np.zeros(2), tau=tau, targets={m0: g, m1: g}, device=device, progress=False)
    by_map, by_search = sweep(model, method="regions", **kw), sweep(model, method="search", **kw)
    assert (by_map.status == by_search.status).all()
    assert (by_map.status == "infeasible").any() and (by_map.status == "feasible").any()
    infeasible = by_map.status == "infeasible"
    assert set(np.unique(by_map.method.values[infeasible.values])) <= {"map", "fmax", "consistency"}
    assert by_map.attrs["n_map_regions"] == len(pmfc.regions(model, np.zeros(2), tau, device=device))
    assert by_map.attrs["n_proof_nodes"] == 0  # no search proof: the map decided every infeasible point


def test_sweep_by_regions_answers_where_the_search_runs_out_of_nodes():
    model, tau, device, (m0, m1) = _sweep_case(seed=3, M=3, N=12, K=6)
    g = np.linspace(0.0, 2.0, 7)
    kw = dict(postures=np.zeros(3), tau=tau, targets={m0: g, m1: g}, device=device, progress=False, fast=False)
    tiny = sweep(model, method="search", max_nodes=1, **kw)
    assert (tiny.status == "undecided").any()
    mapped = sweep(model, method="regions", max_nodes=1, **kw)
    assert not (mapped.status == "undecided").any()
    full = sweep(model, method="search", **kw)
    assert (mapped.status == full.status).all()
    ok = mapped.feasible.values
    assert ok.any() and np.all(mapped.verification_error.values[ok] <= 1e-6)


def test_exact_sweep_by_regions_is_the_global_optimum():
    model, tau, device, (m0, m1) = _sweep_case()
    g = np.linspace(0.4, 1.6, 4)
    res = sweep(model, postures=np.zeros(2), tau=tau, targets={m0: g}, device=device, progress=False,
                method="regions", exact=True)
    for k, v in enumerate(g):
        best = _enumerated_optimum(model, np.zeros(2), tau, device, {m0: float(v)})
        assert bool(res.feasible[k]) == (best is not None)
        if best is not None:
            assert float(res.nontarget_change[k]) == pytest.approx(best.value, abs=1e-9, rel=1e-7)


def test_sweep_method_errors():
    model, tau, device, (m0, _) = _sweep_case()
    with pytest.raises(pmfc.PmfcValueError, match="method must be one of 'auto', 'regions', 'search'"):
        sweep(model, postures=np.zeros(2), tau=tau, targets={m0: 1.0}, method="map", progress=False)
