"""The region map (pmfc.regions) against a brute-force enumeration of every muscle-state pattern."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import pmfc
from pmfc import sweep
from pmfc.planning.regions import CONTAINS_TOL, TooManyRegionsError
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


class _Reference:
    """Every muscle-state pattern's LP written from the model and the device alone (not the map's data).

    The wearer's response is ``f = clip(PCSA^2 * (A^T eta), 0, fmax)`` (``pmfc.response``);
    in a pattern, with activations ``a = G xi`` (``G = diag(PCSA^2 / fmax) A^T``, columns
    scaled to 1, ``eta = xi * col_scale``): free ``t <= a_j <= 1 - t``, zero ``a_j <= -t``,
    saturated ``a_j >= 1 + t`` (``t = 0``: the closed region), and the balance
    ``A f + E p = tau`` with ``p`` in the device's box. Variables ``x = [xi, p, t]``.
    """

    def __init__(self, model, q, tau, device):
        A = np.asarray(model.paths.moment_arms(np.asarray(q)[None])[0])  # (M, N)
        G = (model.pcsa ** 2 / model.fmax)[:, None] * A.T
        col = np.abs(G).max(axis=0)
        self.col_scale = np.where(col > 0, 1.0 / np.where(col > 0, col, 1.0), 1.0)
        self.G = G * self.col_scale[None, :]
        ts = (device if device is not None else pmfc.IdealDevice()).torque_set(model, np.asarray(q))
        self.E, self.lo, self.hi = ts.E, ts.lower, ts.upper
        cap = np.abs(A) @ model.fmax + 1.0
        self.B = (A * model.fmax[None, :]) / cap[:, None]  # balance rows scaled by capacity
        self.Es, self.tau = ts.E / cap[:, None], np.asarray(tau) / cap
        self.model, self.q, self.A, self.N, self.M, self.K = model, q, A, A.shape[1], A.shape[0], ts.E.shape[1]
        # pmfc.response's definition, checked at random multipliers (in these units).
        eta = np.random.default_rng(0).normal(size=self.M) * self.col_scale * 0.3
        f = np.clip(model.pcsa ** 2 * (A.T @ eta), 0.0, model.fmax)
        np.testing.assert_allclose(pmfc.response(model, q, eta), f, rtol=1e-12, atol=1e-9)

    def lp(self, st, *, strict, fix=None):
        """``(c-free LP data)``: A_ub, b_ub, A_eq, b_eq, lb, ub over x = [xi, p, t]."""
        M, K = self.M, self.K
        n = M + K + 1
        free, zero, sat = st == FREE, st == ZERO, st == SAT
        rows, rhs = [], []
        for mask, sign, level, use_t in ((free, -1.0, 0.0, True), (free, 1.0, 1.0, True), (zero, 1.0, 0.0, strict),
                                         (sat, -1.0, -1.0, strict)):
            blk = np.zeros((int(mask.sum()), n))
            blk[:, :M] = sign * self.G[mask]
            if use_t:
                blk[:, -1] = 1.0
            rows.append(blk)
            rhs.append(np.full(blk.shape[0], level))
        A_eq = np.zeros((M, n))
        A_eq[:, :M] = self.B[:, free] @ self.G[free]
        A_eq[:, M:M + K] = self.Es
        b_eq = self.tau - self.B[:, sat].sum(axis=1)
        if fix:  # target activations of free muscles
            extra = np.zeros((len(fix), n))
            for r, j in enumerate(fix):
                extra[r, :M] = self.G[j]
            A_eq = np.vstack([A_eq, extra])
            b_eq = np.concatenate([b_eq, list(fix.values())])
        lb = np.concatenate([np.full(M, -np.inf), self.lo, [0.0 if not strict else -1.0]])
        ub = np.concatenate([np.full(M, np.inf), self.hi, [0.0 if not strict else 1.0]])
        return np.vstack(rows), np.concatenate(rhs), A_eq, b_eq, lb, ub

    def solve(self, st, c=None, *, strict=False, fix=None, box=None):
        A_ub, b_ub, A_eq, b_eq, lb, ub = self.lp(st, strict=strict, fix=fix)
        if box is not None:
            lb, ub = np.maximum(lb, -box), np.minimum(ub, box)
        c = np.zeros(len(lb)) if c is None else c
        res = solve_lp(c, lb, ub, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, primal_tol=1e-9)
        return res.x if res.status == "optimal" else None

    def strict_margin(self, st):
        """The largest margin of the open cell within the task (None: the closed region is empty)."""
        c = np.zeros(self.M + self.K + 1)
        c[-1] = -1.0
        x = self.solve(st, c, strict=True)
        return None if x is None else float(x[-1])

    def patterns(self):
        """Every pattern whose closed region is not empty, with its strict margin."""
        active = np.any(self.G != 0, axis=1)
        out = []
        for combo in itertools.product((ZERO, FREE, SAT), repeat=self.N):
            st = np.array(combo, dtype=np.int8)
            if np.any((st != ZERO) & ~active):
                continue
            if self.solve(st) is not None:
                out.append((st, self.strict_margin(st)))
        return out

    def activations(self, x):
        return self.G @ x[: self.M]

    def hits(self, st, idx, a):
        """Whether the pattern's closed region has the target activations ``a`` of muscles ``idx``."""
        s = st[idx]
        if np.any((s == ZERO) & (np.abs(a) > CONTAINS_TOL)) or np.any((s == SAT) & (np.abs(a - 1) > CONTAINS_TOL)):
            return False
        fix = {int(j): float(v) for j, v, sj in zip(idx, a, s, strict=True) if sj == FREE}
        return self.solve(st, fix=fix) is not None


def _consistent(states, a, tol=1e-7):
    """Whether activations (drives) ``a`` lie in the closed cell of ``states``."""
    zero, sat, free = states == ZERO, states == SAT, states == FREE
    return bool(np.all(a[zero] <= tol) and np.all(a[sat] >= 1 - tol) and np.all(a[free] >= -tol)
                and np.all(a[free] <= 1 + tol))


@pytest.mark.parametrize("seed", range(16))
def test_map_equals_brute_force_enumeration(seed):
    model, tau, device = _small_case(seed)
    q = np.zeros(model.n_coordinates)
    rm = pmfc.regions(model, q, tau, device=device)
    ref = _Reference(model, q, tau, device)
    assert rm.coverage.complete
    mapped = {r.states.tobytes() for r in rm}
    rng = np.random.default_rng(seed)
    patterns = ref.patterns()
    for st, strict in patterns:
        if strict is not None and strict > 1e-7:  # a cell with interior points in the feasible set
            assert st.tobytes() in mapped, f"pattern {st} (margin {strict:.3g}) is missing from the map"
        for _ in range(4):  # every feasible multiplier lies in a region of the map
            c = rng.normal(size=ref.M + ref.K + 1)
            x = ref.solve(st, c, box=1e3)
            if x is not None:
                a = ref.activations(x)
                assert any(_consistent(r.states, a) for r in rm), f"a point of pattern {st} lies in no region"
    # Every region of the map is a true (non-empty) region, and its point is one: the wearer's
    # forces at eta are in its states, and they and the device forces balance the task.
    closed = {st.tobytes() for st, _ in patterns}
    ts = (device if device is not None else pmfc.IdealDevice()).torque_set(model, q)
    for i, r in enumerate(rm):
        assert r.states.tobytes() in closed, f"region {r.states} is empty by the enumeration"
        # The region written out in model units holds its own point, and its affine map is the response.
        poly = rm.polytope(i)
        x = np.concatenate([r.eta, r.device_forces])
        f_scale = model.fmax.max()
        assert np.all(poly.A_ub @ x <= poly.b_ub + 1e-6 * f_scale), (r.states, poly.A_ub @ x - poly.b_ub)
        np.testing.assert_allclose(poly.A_eq @ x, poly.b_eq, atol=1e-6 * (np.abs(ref.A) @ model.fmax).max())
        assert np.all(x >= poly.lb - 1e-6) and np.all(x <= poly.ub + 1e-6)
        np.testing.assert_allclose(poly.forces_const + poly.forces_lin @ r.eta, pmfc.response(model, q, r.eta),
                                   atol=1e-6 * f_scale)
        # and no looser than the region: its other points are the wearer's optima in these states.
        M = model.n_coordinates
        sc = np.concatenate([np.full(M, max(np.abs(r.eta).max(), 1.0)), np.ones(len(r.device_forces))])
        lo = np.where(np.isfinite(poly.lb), poly.lb, np.concatenate([r.eta, r.device_forces]) - 10 * sc)
        hi = np.where(np.isfinite(poly.ub), poly.ub, np.concatenate([r.eta, r.device_forces]) + 10 * sc)
        for _ in range(2):
            res = solve_lp(rng.normal(size=len(x)), lo / sc, hi / sc, A_ub=(poly.A_ub * sc) / f_scale,
                           b_ub=poly.b_ub / f_scale, A_eq=poly.A_eq * sc, b_eq=poly.b_eq, primal_tol=1e-10)
            assert res.status == "optimal"
            eta = res.x[:M] * sc[:M]
            assert _consistent(r.states, pmfc.response(model, q, eta) / model.fmax, tol=1e-6), r.states
        f = pmfc.response(model, q, r.eta)
        assert _consistent(r.states, f / model.fmax, tol=1e-6), (r.states, f / model.fmax)
        cap = (np.abs(ref.A) @ model.fmax).max()
        if isinstance(device, pmfc.IdealDevice):  # no device forces: the unactuated joints balance alone
            assert r.device_forces.shape == (0,)
            free_rows = np.any(ts.E != 0, axis=1)
            np.testing.assert_allclose((ref.A @ f - tau)[~free_rows], 0.0, atol=1e-6 * cap)
        else:
            assert r.device_forces.shape == (ts.E.shape[1],)
            assert np.all(r.device_forces >= ts.lower - 1e-6) and np.all(r.device_forces <= ts.upper + 1e-6)
            np.testing.assert_allclose(ref.A @ f + ts.E @ r.device_forces - tau, 0.0, atol=1e-6 * cap)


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
    ref = _Reference(model, q, tau, device)
    brute = ref.patterns()
    for a, g in zip(acts, got, strict=True):
        want = any(ref.hits(st, idx, a) for st, _ in brute)
        assert g == want, f"contains({a}) = {g}, enumeration says {want}"


# 1: a thin device (no area); 50: polygons whose shared edges leave a sliver hole in the union
@pytest.mark.parametrize("seed", [0, 1, 4, 7, 10, 17, 20, 26, 32, 50])
def test_boundary_pieces_separate_reachable_from_unreachable(seed):
    """Just inside each boundary piece the enumeration reaches the targets, just outside it does not."""
    model, tau, device = _small_case(seed)
    q = np.zeros(model.n_coordinates)
    rm = pmfc.regions(model, q, tau, device=device)
    on = [m for m, f in zip(model.muscles, rm.nominal.forces, strict=True) if f > 1e-3]
    if len(on) < 2:
        pytest.skip("fewer than two active muscles in this random case")
    pair = on[:2]
    rs = rm.reachable(pair)
    pieces = rs.boundary()
    polygons = rs._polygons_act()
    assert bool(pieces) == any(V is not None and len(V) >= 3 for V in polygons)
    idx = [model.muscle_index(m) for m in pair]
    ref = _Reference(model, q, tau, device)
    brute = ref.patterns()
    for piece in pieces:
        a, b = piece["activations"]
        e = b - a
        n = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # outward: the pieces run counter-clockwise
        mid = 0.5 * (a + b)
        centre = polygons[piece["region"]].mean(axis=0)  # inside the piece's own (convex) polygon
        inside = any(ref.hits(st, idx, mid + 1e-3 * (centre - mid)) for st, _ in brute)
        outside = any(ref.hits(st, idx, mid + 1e-6 * n) for st, _ in brute)
        assert inside and not outside, (piece, inside, outside)
        assert piece["bound"] and piece["label"] != "?"  # the duals name what bounds it
        np.testing.assert_allclose(piece["forces"], piece["activations"] * model.fmax[idx])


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
    with pytest.raises(TooManyRegionsError, match="max_regions=3") as stopped:
        pmfc.regions(model, q, tau, max_regions=3)
    assert stopped.value.cells == 4 and isinstance(stopped.value, pmfc.PmfcError)
    with pytest.raises(pmfc.PmfcValueError, match="norm"):
        pmfc.regions(model, q, tau, hand_force=pmfc.HandForceBounds(norm=10.0))
    rm = pmfc.regions(model, q, tau, device="orthosis4")
    with pytest.raises(pmfc.UnknownMuscleError, match="BRA"):
        rm.reachable("BRAA")
    with pytest.raises(pmfc.PmfcValueError, match="two muscles"):
        _ = rm.reachable("BRA").polygons
    with pytest.raises(pmfc.targets.TargetError, match="each of"):
        rm.reachable(["BRA", "BIClong"]).contains({"BRA": 0.5})
    with pytest.raises(pmfc.PmfcTypeError, match="a muscle name or a sequence of names"):
        rm.reachable(3)
    assert rm.reachable(np.array(["BRA", "BIClong"])).muscles == ("BRA", "BIClong")  # any iterable of names
    with pytest.raises(pmfc.PmfcValueError, match="twice"):
        rm.reachable(["BRA", "BRA"])
    with pytest.raises(pmfc.PmfcValueError, match="finite; point 1"):
        rm.reachable("BRA").contains_activations(np.array([[0.1], [np.nan]]))
    with pytest.raises(pmfc.PmfcValueError, match=r"shape \(P, 2\)"):
        rm.reachable(["BRA", "BIClong"]).regions_reaching(np.zeros(2))
    with pytest.raises(pmfc.PmfcValueError, match="one posture"):
        pmfc.regions(model, np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(pmfc.PmfcValueError, match="finite"):
        pmfc.regions(model, [np.nan, 1.0], tau)
    with pytest.raises(pmfc.InfeasibleTorqueError):  # no nominal state to start from, as for pmfc.plan
        pmfc.regions(model, q, 1000 * tau)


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
            if p.certificate.get("proof") == "region map":  # a Farkas certificate for every region tried
                assert p.certificate["region_farkas"] == p.certificate["region_qps"], p.certificate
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


def test_a_map_proof_carries_a_farkas_certificate_per_region():
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    for device in (pmfc.IdealDevice(joints=["r_elbow_flex"]), pmfc.load_device("orthosis4")):
        p = pmfc.plan(model, q, tau, {"BIClong": 0.5}, device=device, method="regions")
        c = p.certificate
        assert p.status == "infeasible" and c["proof"] == "region map"
        assert c["region_qps"] >= 1 and c["region_farkas"] == c["region_qps"]
    # The certificate itself: multipliers that sum the node's constraints to a contradiction.
    from pmfc.planning.engine import node_qp
    from pmfc.planning.task import TaskSetup
    from pmfc.solvers.layout import farkas

    device = pmfc.load_device("orthosis4")
    nominal = pmfc.estimate(model, q, tau)
    setup = TaskSetup.build(model, q, tau, nominal, device, "min_change")
    j = model.muscle_index("BIClong")
    pb = setup.problem({j: 0.5 * nominal.activations[j]}, setup.weights(np.array([j]), "min_change"), setup.a0)
    rm = pmfc.regions(model, q, tau, device=device)
    qp = node_qp(pb, rm[0].states)[0]
    cert = farkas(qp)
    assert cert is not None and cert.value < -1e-7
    assert np.all(cert.u >= 0) and np.all(cert.wl >= 0) and np.all(cert.wu >= 0)
    G = np.zeros((0, len(qp.lb))) if qp.G is None else qp.G
    A = np.zeros((0, len(qp.lb))) if qp.A is None else qp.A
    stationarity = G.T @ cert.u + A.T @ cert.v - cert.wl + cert.wu
    np.testing.assert_allclose(stationarity, 0.0, atol=1e-12)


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


@pytest.mark.parametrize("delta", [1e-13, 1e-10, 1e-8, 1e-6])
def test_nearly_coinciding_hyperplanes_keep_the_map_whole(delta):
    """Two flexors whose moment arms differ by ``delta`` (relative): no side of the map is lost.

    Their hyperplanes ``h = 0`` nearly coincide (merged to ``MERGE_TOL``). The map must
    still hold every pattern the enumeration finds with a margin, and never less of the
    first muscle's forces than the exactly coinciding model reaches (more is right: far
    from the origin the hyperplanes part, and patterns with huge multipliers appear).
    """
    def model_of(r, d):
        A = np.array([[0.03, 0.03, -0.03, -0.01], [0.03 * r, 0.03 * r * (1 + d), -0.01, -0.03]])
        return pmfc.Model.from_arrays(A, pcsa=np.array([1e-3, 6e-4, 1e-3, 1e-3]))

    tau, q = np.array([-5.0, -5.0]), np.zeros(2)
    device = pmfc.LinearDevice(-0.05 * np.eye(2), 0.0, 400.0)
    for r in np.random.default_rng(1).uniform(0.5, 0.9, 6):
        model = model_of(r, delta)
        rm = pmfc.regions(model, q, tau, device=device)
        mapped = {x.states.tobytes() for x in rm}
        for st, strict in _Reference(model, q, tau, device).patterns():
            if strict is not None and strict > 1e-6:
                assert st.tobytes() in mapped, (r, st, strict)
        same = pmfc.regions(model_of(r, 0.0), q, tau, device=device).reachable("m0").intervals
        assert rm.reachable("m0").intervals[-1, 1] >= same[-1, 1] - 1e-6 * model.fmax[0]
        targets = {"m0": pmfc.Force(100.0)}
        by_map = pmfc.plan(model, q, tau, targets, device=device, method="regions")
        assert by_map.status == pmfc.plan(model, q, tau, targets, device=device).status


def test_the_docs_example_runs_and_says_what_it_shows():
    import pathlib
    import re

    text = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "regions.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks
    space: dict = {}
    exec(compile(blocks[0], "docs/regions.md", "exec"), space)  # noqa: S102 - the project's own docs
    rmap, reach = space["rmap"], space["reach"]
    assert len(rmap) == 8  # as its comment says
    ratios = reach.intervals / rmap.nominal.forces[rmap.model.muscle_index("BIClong")]
    np.testing.assert_allclose(ratios, [[0.83, 1.73]], atol=0.01)


def test_devices_of_every_kind_and_an_unusable_one():
    """A box hand force, the orthosis's motors, and a pneumatic device that cannot be used here (no region)."""
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    motors = pmfc.load_orthosis("odemis2018").attach(model)
    for kw in ({"device": "orthosis4", "hand_force": 5.0}, {"device": motors}):
        rm = pmfc.regions(model, q, tau, **kw)
        assert len(rm) >= 1
        for g in (0.5, 0.8, 1.2):
            by_map = pmfc.plan(model, q, tau, {"BIClong": g}, method="regions", **kw)
            search = pmfc.plan(model, q, tau, {"BIClong": g}, **kw)
            assert by_map.status == search.status, (kw, g)
            assert bool(rm.reachable("BIClong").contains({"BIClong": g})) == (by_map.status == "feasible")
            if by_map.feasible:
                assert by_map.nontarget_change <= search.nontarget_change + 1e-9
    q0 = np.zeros(2)  # orthosis4's pressures cannot make its force bounds at the straight elbow
    device = pmfc.load_device("orthosis4")
    ts = device.torque_set(model, q0)
    assert np.any(ts.lower > ts.upper)
    rm = pmfc.regions(model, q0, model.joint_torques(q0, hand_force=[0.0, -19.8, 0.0]), device=device)
    assert len(rm) == 0 and not rm.reachable("BIClong").contains({"BIClong": 1.0})


def test_probe_findings_stay_fixed():
    """What a probe of the map's inputs found: each now an answer or a clear error."""
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    rm = pmfc.regions(model, q, tau, device="orthosis4")
    reach = rm.reachable(["BIClong", "TRIlat"])
    point = {"BIClong": [1.0], "TRIlat": [1.0]}
    assert reach.contains(point)[0]
    with pytest.raises(ValueError, match="read-only"):  # the map's own polygons cannot be edited from outside
        reach.polygons[0]["activations"][:] *= 0.5
    assert reach.contains(point)[0] and rm.reachable(["BIClong", "TRIlat"]).contains(point)[0]
    for i, what in ((5, "0..0"), (True, "0..0"), (1.0, "0..0")):
        with pytest.raises(pmfc.PmfcValueError, match=what):
            rm.polytope(i)
    for tol, err in ((-1.0, pmfc.PmfcValueError), (float("nan"), pmfc.PmfcValueError), ("a", pmfc.PmfcTypeError)):
        with pytest.raises(err, match="tol must be a number >= 0"):
            reach.regions_reaching(np.zeros((1, 2)), tol=tol)
    # An empty map says why, as pmfc.plan does.
    q_end = np.array(model.ranges)[:, 1]
    empty = pmfc.regions(model, q_end, model.joint_torques(q_end, hand_force=[0.0, -5.0, 0.0]), device="orthosis4")
    assert len(empty) == 0 and empty.reasons[0].startswith("the device cannot be used at this posture")
    with pytest.raises(pmfc.PmfcValueError, match="no region"):
        empty.polytope(0)
    assert rm.reasons == ()
    # A muscle whose only moment arm is negligible crosses no joint for the map (it stays at zero).
    tiny = pmfc.Model.from_arrays([[0.02, 1e-12], [0.03, 0.0]], pcsa=[5e-4, 5e-4])
    t = tiny.paths.moment_arms(np.zeros((1, 2)))[0] @ (np.array([0.2, 0.1]) * tiny.fmax)
    tm = pmfc.regions(tiny, np.zeros(2), t)
    assert len(tm) >= 1 and all(r.states[1] == ZERO for r in tm)
    for g in (0.5, 1.0, 1.5):
        assert (pmfc.plan(tiny, np.zeros(2), t, {"m0": g}, method="regions").status
                == pmfc.plan(tiny, np.zeros(2), t, {"m0": g}).status)
