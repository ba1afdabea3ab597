"""Feasibility sweeps: plans over grids of postures, loads and targets (:func:`sweep`), saved as netCDF.

The points of one task (posture and task torque) are visited in snake order and decided
by a plan's affine region (every point inside it, in closed form), a seed QP in the
neighbour's pattern or :func:`pmfc.plan` itself, or a proof tree whose Farkas
certificates cover the infeasible points near it; verdicts are exact, never
interpolated. The method, and what "the same as ``pmfc.plan``" means: ``docs/planning.md``.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import os
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._common import FREE, SATURATED, ZERO
from ..device import Device, IdealDevice, LinearDevice
from ..errors import CertificationError, InfeasibleTorqueError, NoDynamicsError, UnknownMuscleError
from ..estimation import Estimate, estimate
from ..model import Model
from ..solvers.highs import solve_lp
from ..solvers.layout import solve_daqp, violation
from .engine import OPEN, STATE_TOL, Node, NodeFailure, Problem, inconsistency, node_qp, solve_node, target_state
from .inputs import check_nontarget, nontarget_label
from .planner import PlanOptions, plan_one
from .results import Plan, verification_errors, verification_ok
from .targets import Activation, Force, TargetError
from .task import TaskSetup, diagnose

__all__ = ["sweep", "save", "load", "STATUSES", "METHODS"]

#: Values of the ``status`` variable.
STATUSES = ("feasible", "infeasible", "undecided", "undefined")
#: Values of the ``method`` variable: how each point was decided.
METHODS = ("region", "qp", "plan", "proof", "proof-reused", "fmax", "consistency", "device", "error")

_TOL = STATE_TOL
#: A muscle counts as strictly inside its pattern beyond this activation margin (2x the planner's).
_MARGIN = 2 * _TOL
#: Margin [normalised certificate units] by which a Farkas certificate must hold at a reused point.
_CERT_MARGIN = 1e-7
#: Pattern nodes a reusable (certified, affine in the ratios) infeasibility proof may take.
_TREE_NODES = 500


# -- inputs -----------------------------------------------------------------------------
@dataclass
class _TargetSpec:
    muscle: str
    index: int
    kind: str  # "gamma", "force", "activation"
    values: np.ndarray  # 1-D
    scalar: bool

    @property
    def dim(self) -> str:
        return f"{self.kind}_{self.muscle}"

    def spec(self, v: float) -> Any:
        """The target as ``pmfc.plan`` takes it."""
        return float(v) if self.kind == "gamma" else Force(float(v)) if self.kind == "force" else Activation(float(v))


def _target_specs(model: Model, targets: Any) -> list[_TargetSpec]:
    if not isinstance(targets, Mapping) or not targets:
        raise TargetError("targets must be a non-empty mapping of muscle name -> ratios (numbers or an array), "
                          "pmfc.Force(newtons) or pmfc.Activation(values)")
    out = []
    for name, raw in targets.items():
        if name not in model.muscles:
            raise UnknownMuscleError(name, model.muscles)
        kind, vals = "gamma", raw
        if isinstance(raw, Force):
            kind, vals = "force", raw.newtons
        elif isinstance(raw, Activation):
            kind, vals = "activation", raw.value
        try:
            arr = np.asarray(vals, dtype=float)
        except (TypeError, ValueError):
            raise TargetError(f"targets[{name!r}] must be numbers (ratios), pmfc.Force or pmfc.Activation of numbers, "
                              f"got {type(raw).__name__}") from None
        if arr.ndim > 1:
            raise TargetError(f"targets[{name!r}] must be a number or a 1-D array, got shape {arr.shape}")
        if arr.size == 0:
            raise TargetError(f"targets[{name!r}] is empty")
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            bad = arr[~(np.isfinite(arr) & (arr >= 0))][0]
            unit = {"gamma": "ratio", "force": "force [N]", "activation": "activation"}[kind]
            raise TargetError(f"targets[{name!r}]: every {unit} must be finite and >= 0, got {bad}")
        out.append(_TargetSpec(name, model.muscle_index(name), kind, arr.reshape(-1), arr.ndim == 0))
    return out


@dataclass
class _Axis:
    """One input dimension of the sweep (or a scalar coordinate when ``dim`` is None)."""

    dim: str | None
    coords: dict[str, tuple[tuple[str, ...], np.ndarray, dict]]
    size: int


def _posture_axes(model: Model, postures: Any, list_mode: bool) -> tuple[list[_Axis], np.ndarray]:
    """Axes of the postures and the postures themselves, shape (*sizes, M) (or (n, M) in list mode)."""
    M = model.n_coordinates
    unit = {"units": "rad"}
    if isinstance(postures, Mapping):
        if not postures:
            raise ValueError("postures: an empty mapping; give coordinate name -> angles [rad]")
        axes, grids = [], []
        for name, vals in postures.items():
            i = model.coordinate_index(name)
            arr = np.asarray(vals, dtype=float)
            if arr.ndim > 1:
                raise ValueError(f"postures[{name!r}] must be a number or a 1-D array of angles [rad], "
                                 f"got shape {arr.shape}")
            arr = arr.reshape(-1) if arr.ndim else arr
            dim = None if arr.ndim == 0 else ("point" if list_mode else f"q_{name}")
            axes.append(_Axis(dim, {f"q_{name}": ((dim,) if dim else (), arr, unit)}, 1 if arr.ndim == 0 else arr.size))
            grids.append((i, arr))
        if list_mode:
            n = _common_length([a.size for a in axes if a.dim], "postures")
            Q = np.tile(model.default_posture, (n, 1))
            for i, arr in grids:
                Q[:, i] = arr
            _check(model, Q)
            return [_Axis("point", {k: v for a in axes for k, v in a.coords.items()}, n)], Q
        sizes = [a.size for a in axes if a.dim]
        Q = np.tile(model.default_posture, (*sizes, 1)) if sizes else model.default_posture.copy()
        k = 0
        for (i, arr), a in zip(grids, axes, strict=True):
            if a.dim is None:
                Q[..., i] = arr
            else:
                shape = [1] * len(sizes)
                shape[k] = a.size
                Q[..., i] = arr.reshape(shape)
                k += 1
        _check(model, Q.reshape(-1, M))
        return axes, Q
    Q = np.asarray(postures, dtype=float)
    if Q.ndim not in (1, 2) or Q.shape[-1] != M:
        raise ValueError(f"postures must have shape ({M},) or (P, {M}) [rad] in the order {list(model.coordinates)} "
                         f"(or be a mapping coordinate -> angles), got shape {Q.shape}")
    _check(model, Q.reshape(-1, M))
    if Q.ndim == 1:
        return [_Axis(None, {"q": (("joint",), Q, unit)}, 1)], Q
    dim = "point" if list_mode else "posture"
    return [_Axis(dim, {"q": ((dim, "joint"), Q, unit)}, len(Q))], Q


def _check(model: Model, Q: np.ndarray) -> None:
    model.check_posture(Q, "postures")


def _common_length(lengths: Sequence[int], what: str) -> int:
    ls = sorted(set(lengths))
    if len(ls) > 1:
        raise ValueError(f"grid='list' needs every varying input to have the same length; {what} have {ls}")
    return ls[0] if ls else 1


# -- the planning problem of one task ---------------------------------------------------
@dataclass
class _Region:
    """The affine solution of one pattern's QP with fixed active device bounds (see the module docstring)."""

    pattern: np.ndarray
    sig: tuple
    alpha0: np.ndarray
    z0: np.ndarray
    dz: np.ndarray  # (nz, T)
    G: np.ndarray | None
    h0: np.ndarray
    dh: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    S: np.ndarray  # (nz,) variables held at a bound
    at_lo: np.ndarray  # over S: at the lower bound (else the upper)
    g0: np.ndarray  # gradient of the Lagrangian at the bounds' variables
    dg: np.ndarray
    D: int
    warm: bool


@dataclass
class _Leaf:
    """A pruned node of an infeasibility proof: ``value(alpha) = c0 + c1 @ (alpha - alpha0) < 0`` proves it."""

    c0: float
    c1: np.ndarray
    actuators: tuple[str, ...]


@dataclass
class _Tree:
    sig: tuple
    alpha0: np.ndarray
    leaves: list[_Leaf]
    reason: str


@dataclass
class _Result:
    """Per-point outputs of one chunk (arrays over its points)."""

    n: int
    N: int
    M: int
    K: int
    status: np.ndarray = field(init=False)
    method: np.ndarray = field(init=False)
    reason: np.ndarray = field(init=False)
    reasons: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n, N, M, K = self.n, self.N, self.M, self.K
        self.status = np.full(n, "", dtype=object)
        self.method = np.full(n, "", dtype=object)
        self.reason = np.full(n, "", dtype=object)
        self.reasons = np.full(n, "", dtype=object)
        self.warm = np.zeros(n, dtype=bool)
        self.forces = np.full((n, N), np.nan)
        self.states = np.zeros((n, N), dtype=np.int8)
        self.tau_assist = np.full((n, M), np.nan)
        self.device_forces = np.full((n, K), np.nan)
        self.nontarget = np.full(n, np.nan)
        self.verr = np.full(n, np.nan)
        self.nodes = np.zeros(n, dtype=np.int64)
        self.pressures: np.ndarray | None = None
        self.nominal: np.ndarray | None = None


class _Task:
    """One posture and task torque: the planner's setup, shared by every target point of it."""

    def __init__(self, model: Model, q: np.ndarray, tau: np.ndarray, nominal: Estimate, specs: list[_TargetSpec],
                 device: Any, nontarget: str | np.ndarray, exact: bool, max_nodes: int):
        self.model, self.q, self.tau, self.nominal = model, q, tau, nominal
        self.specs, self.device, self.nontarget, self.exact, self.max_nodes = specs, device, nontarget, exact, max_nodes
        self.fmax = model.fmax
        self.idx = np.array([s.index for s in specs], dtype=int)
        # The planner's own setup (pmfc.plan builds the same): one problem builder for both.
        self.setup = setup = TaskSetup.build(model, q, tau, nominal, device, nontarget)
        self.dev, self.ts, self.B, self.H, self.a0 = setup.device, setup.ts, setup.B, setup.H, setup.a0
        self.Qp, self.ideal, self.sc, self.cap = setup.Qp, setup.ideal, setup.sc, setup.cap
        self.M, self.N, self.K = model.n_coordinates, model.n_muscles, setup.ts.E.shape[1]
        self.w_a = setup.weights(self.idx, nontarget)
        self.nominal_pattern = np.asarray(nominal.active_set).astype(np.int8)
        self._free_cache: dict[tuple, Any] = {}

    def problem(self, alpha: np.ndarray) -> Problem | None:
        """The planner's problem for target activations ``alpha`` (None if the targets are inconsistent)."""
        fixed = {int(j): float(a) for j, a in zip(self.idx, alpha, strict=True)}
        return self.setup.problem(fixed, self.w_a, self.a0)

    def sig(self, alpha: np.ndarray) -> tuple:
        return tuple(target_state(float(a)) for a in alpha)

    def free_system(self, sig: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """``(free target positions, pinv, Z, rank)`` of the free targets' equalities for a signature."""
        if sig not in self._free_cache:
            pos = np.array([t for t, s in enumerate(sig) if s == FREE], dtype=int)
            if len(pos) == 0:
                self._free_cache[sig] = (pos, np.zeros((self.M, 0)), np.eye(self.M), 0)
            else:
                HT = self.H[self.idx[pos]]
                pinv = np.linalg.lstsq(HT, np.eye(len(pos)), rcond=None)[0]
                _, sv, Vt = np.linalg.svd(HT)
                rank = int(np.sum(sv > 1e-12 * sv[0]))
                self._free_cache[sig] = (pos, pinv, Vt[rank:].T, rank)
        return self._free_cache[sig]

    def full_pattern(self, pattern: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        st = pattern.astype(np.int8).copy()
        st[self.idx] = [target_state(float(a)) for a in alpha]
        return st

    # -- the closed form of one pattern --------------------------------------------------
    def _affine_node(self, states: np.ndarray, alpha0: np.ndarray) -> tuple[Any, list[Any], np.ndarray] | None:
        """The node QP at ``alpha0`` and at one step along each free target (its right-hand sides are affine)."""
        pb = self.problem(alpha0)
        if pb is None:
            return None
        base = node_qp(pb, states)[0]
        steps, perturbed = np.zeros(len(alpha0)), list[Any]()
        for t, s in enumerate(self.sig(alpha0)):
            if s != FREE:
                perturbed.append(None)
                continue
            d = 0.5 * (0.5 - alpha0[t]) if abs(0.5 - alpha0[t]) > 1e-3 else 0.1
            a1 = alpha0.copy()
            a1[t] += d
            pb1 = self.problem(a1)
            if pb1 is None:
                return None
            steps[t] = d
            perturbed.append(node_qp(pb1, states)[0])
        return base, perturbed, steps

    @staticmethod
    def _vec(x: Any, n: int) -> np.ndarray:
        return np.zeros(n) if x is None else np.asarray(x, dtype=float)

    def region(self, pattern: np.ndarray, alpha0: np.ndarray, z_seed: np.ndarray, warm: bool) -> _Region | None:
        """The affine law of the pattern QP around a solved point ``z_seed`` (None if degenerate)."""
        aff = self._affine_node(pattern, alpha0)
        if aff is None:
            return None
        prob, perturbed, steps = aff
        nz = prob.P.shape[0]
        T = len(alpha0)
        mg = 0 if prob.G is None else prob.G.shape[0]
        ma = 0 if prob.A is None else prob.A.shape[0]

        def diff(get: Callable[[Any], np.ndarray], n: int) -> np.ndarray:
            d0 = get(prob)
            out = np.zeros((n, T))
            for t, p1 in enumerate(perturbed):
                if p1 is not None:
                    out[:, t] = (get(p1) - d0) / steps[t]
            return out

        qv = self._vec(prob.q, nz)
        dq = diff(lambda p: self._vec(p.q, nz), nz)
        h0 = self._vec(prob.h, mg)
        dh = diff(lambda p: self._vec(p.h, mg), mg)
        b0 = self._vec(prob.b, ma)
        db = diff(lambda p: self._vec(p.b, ma), ma)
        lb, ub = np.asarray(prob.lb, dtype=float), np.asarray(prob.ub, dtype=float)
        at_lo = np.isfinite(lb) & (z_seed <= lb + 1e-9)
        at_hi = np.isfinite(ub) & (z_seed >= ub - 1e-9) & ~at_lo
        S = at_lo | at_hi
        F = ~S
        zS = np.where(at_lo, lb, np.where(at_hi, ub, 0.0))
        P = np.asarray(prob.P, dtype=float)
        A = np.zeros((0, nz)) if prob.A is None else np.asarray(prob.A, dtype=float)
        nF = int(F.sum())
        KKT = np.zeros((nF + ma, nF + ma))
        KKT[:nF, :nF] = P[np.ix_(F, F)]
        KKT[:nF, nF:] = A[:, F].T
        KKT[nF:, :nF] = A[:, F]
        rhs = np.zeros((nF + ma, 1 + T))
        rhs[:nF, 0] = -qv[F] - P[np.ix_(F, S)] @ zS[S]
        rhs[:nF, 1:] = -dq[F]
        rhs[nF:, 0] = b0 - A[:, S] @ zS[S]
        rhs[nF:, 1:] = db
        if KKT.size:
            sol, *_ = np.linalg.lstsq(KKT, rhs, rcond=None)
            if np.max(np.abs(KKT @ sol - rhs)) > 1e-9 * max(1.0, np.abs(rhs).max()):
                return None
        else:
            sol = np.zeros((0, 1 + T))
        z0 = zS.copy()
        z0[F] = sol[:nF, 0]
        dz = np.zeros((nz, T))
        dz[F] = sol[:nF, 1:]
        # DAQP's answer only guides the active set (its optimality is good to ~1e-7 with the planner's
        # settings); the region's own KKT test at the seed decides whether this active set is right.
        if nz and np.max(np.abs(z0 - z_seed)) > 1e-4 * max(1.0, np.abs(z_seed).max()):
            return None
        mu0, dmu = sol[nF:, 0], sol[nF:, 1:]
        # Gradient of the Lagrangian at the bound variables: P z + q + A^T mu (>= 0 at lower, <= 0 at upper).
        g0 = (P @ z0 + qv + A.T @ mu0)[S]
        dg = (P @ dz + dq + A.T @ dmu)[S]
        D = prob.P.shape[0] - (0 if self.ideal else self.K)
        return _Region(pattern, self.sig(alpha0), alpha0.copy(), z0, dz, prob.G, h0, dh, lb, ub, S, at_lo[S],
                       g0, dg, D, warm)

    def in_region(self, R: _Region, alpha: np.ndarray) -> np.ndarray:
        """Which points (rows of ``alpha``) the region's affine law solves, strictly inside its pattern."""
        d = alpha - R.alpha0
        z = R.z0[None, :] + d @ R.dz.T
        ok = np.ones(len(alpha), dtype=bool)
        if R.G is not None and R.G.shape[0]:
            viol = z @ np.asarray(R.G).T - (R.h0[None, :] + d @ R.dh.T)
            ok &= np.all(viol <= -_MARGIN, axis=1)
        if R.S.any():
            g = R.g0[None, :] + d @ R.dg.T
            ok &= np.all(np.where(R.at_lo[None, :], g >= -1e-10, g <= 1e-10), axis=1)
        free = ~R.S
        zf = z[:, free]
        ok &= np.all(zf >= R.lb[free] - 1e-10, axis=1) & np.all(zf <= R.ub[free] + 1e-10, axis=1)
        return ok

    def region_outputs(self, R: _Region, alpha: np.ndarray) -> dict[str, np.ndarray]:
        """Forces, assist torques and device forces at points of a region (as ``_package`` builds a plan)."""
        d = alpha - R.alpha0
        z = R.z0[None, :] + d @ R.dz.T
        pos, pinv, Z, _ = self.free_system(R.sig)
        nu = alpha[:, pos] @ pinv.T + z[:, :R.D] @ Z.T
        a = np.clip(nu @ self.H.T, 0.0, 1.0)
        forces = a * self.fmax
        if self.ideal:
            ts = self.ts
            r = self.tau[None, :] - a @ self.B.T  # the acted-on joints' torque, exactly
            p = r @ ts.E  # unit columns
        else:  # within the bounds to the region test's 1e-10 (scaled): held exactly inside them
            p = np.clip(z[:, R.D:] * self.sc[None, :], self.ts.lower, self.ts.upper)
        tau_assist = p @ self.ts.E.T
        return {"forces": forces, "a": a, "p": p, "tau_assist": tau_assist}

    # -- one QP in a given pattern (the planner's first guess) ---------------------------
    def pattern_qp(self, pattern: np.ndarray, alpha: np.ndarray) -> np.ndarray | None:
        """DAQP's answer of the node QP in a full pattern (None where it finds none)."""
        pb = self.problem(alpha)
        if pb is None:
            return None
        prob = node_qp(pb, pattern)[0]
        if prob.P.shape[0] == 0:
            return np.zeros(0) if violation(prob, np.zeros(0)) <= 1e-10 else None
        sol = solve_daqp(prob)  # None where DAQP raised: the planner's own search decides then
        if sol is None or not sol.found or sol.x is None or violation(prob, sol.x) > 1e-10:
            return None
        return np.asarray(sol.x)

    # -- infeasibility proofs with certificates --------------------------------------------
    def prove(self, alpha: np.ndarray, limit: int | None = None) -> tuple[str, _Tree | None, int]:
        """Branch and bound on feasibility alone: ("feasible" | "infeasible" | "undecided", tree, nodes).

        At most ``limit`` nodes (``max_nodes`` by default): a proof that takes longer is left
        to the planner, whose torque-space search is faster but gives no certificate to reuse.
        """
        limit = self.max_nodes if limit is None else limit
        pb = self.problem(alpha)
        assert pb is not None
        root = np.full(self.N, OPEN, dtype=np.int8)
        root[self.idx] = [target_state(float(a)) for a in alpha]
        stack, leaves, nodes = [root], [], 0
        stats: dict[str, Any] = {"nodes": 0, "pruned_infeasible": 0, "moves": 0, "truncated": False}
        while stack:
            if nodes >= limit:
                return "undecided", None, nodes
            st = stack.pop()
            nodes += 1
            prob, a_const, L, _ = node_qp(pb, st)
            node = None
            if prob.P.shape[0] == 0:
                if violation(prob, np.zeros(0)) <= 1e-10:
                    node = Node(0.0, np.zeros(0), a_const.copy(), np.zeros(0))
            else:
                sol = solve_daqp(prob)  # None where DAQP raised: decided by the LP below
                if sol is not None and sol.found and sol.x is not None and violation(prob, sol.x) <= 1e-10:
                    D, _, K = pb.sizes
                    x = np.asarray(sol.x)
                    node = Node(0.0, x[:D], a_const + L @ x, x[len(x) - K:] if K else np.zeros(0))
            if node is None:
                leaf = self._certificate(st, alpha)
                if leaf is None:
                    # No certificate (the node may be feasible where DAQP gave up): the planner's own solve.
                    try:
                        node = solve_node(pb, st, stats)
                    except NodeFailure:
                        return "undecided", None, nodes
                    if node is None:  # infeasible by HiGHS's LP (as in the planner) but no certificate to reuse
                        leaves.append(_Leaf(np.inf, np.zeros(len(alpha)), ()))
                        continue
                else:
                    leaves.append(leaf)
                    continue
            gap = inconsistency(pb, st, node)
            if gap.max() <= _TOL:
                return "feasible", None, nodes
            k = int(np.argmax(gap))
            for s in (ZERO, FREE, SATURATED):
                child = st.copy()
                child[k] = s
                stack.append(child)
        count = Counter(a for lf in leaves for a in lf.actuators)
        if count:
            top = [a for a, _ in count.most_common(2)]
            reason = "device limits: " + ", ".join(top)
        else:
            reason = self.generic_reason(alpha)
        return "infeasible", _Tree(self.sig(alpha), alpha.copy(), leaves, reason), nodes

    def _certificate(self, states: np.ndarray, alpha0: np.ndarray) -> _Leaf | None:
        """A Farkas certificate of the node's infeasibility, affine in ``alpha`` (None if the LP finds none)."""
        aff = self._affine_node(states, alpha0)
        if aff is None:
            return None
        prob, perturbed, steps = aff
        G = np.zeros((0, prob.P.shape[0])) if prob.G is None else np.asarray(prob.G)
        A = np.zeros((0, prob.P.shape[0])) if prob.A is None else np.asarray(prob.A)
        n = prob.P.shape[0]
        lb, ub = np.asarray(prob.lb, dtype=float), np.asarray(prob.ub, dtype=float)
        fl, fu = np.flatnonzero(np.isfinite(lb)), np.flatnonzero(np.isfinite(ub))
        mg, ma = G.shape[0], A.shape[0]
        # Variables [u (mg) >= 0, v+ (ma), v- (ma), wl (fl), wu (fu)] >= 0.
        cols = [G.T, A.T, -A.T, -np.eye(n)[:, fl], np.eye(n)[:, fu]]
        Aeq = np.vstack([np.hstack(cols), np.ones((1, mg + 2 * ma + len(fl) + len(fu)))])
        beq = np.concatenate([np.zeros(n), [1.0]])
        h = self._vec(prob.h, mg)
        b = self._vec(prob.b, ma)
        c = np.concatenate([h, b, -b, -lb[fl], ub[fu]])
        res = solve_lp(c, np.zeros(len(c)), np.full(len(c), np.inf), A_eq=Aeq, b_eq=beq)
        if res.status != "optimal" or res.x is None or res.fun is None or res.fun >= -_CERT_MARGIN:
            return None
        x = res.x
        u, v = x[:mg], x[mg:mg + ma] - x[mg + ma:mg + 2 * ma]
        wl, wu = np.zeros(n), np.zeros(n)
        wl[fl] = x[mg + 2 * ma:mg + 2 * ma + len(fl)]
        wu[fu] = x[mg + 2 * ma + len(fl):]
        rho = G.T @ u + A.T @ v - wl + wu
        # The unbounded variables' residual is taken out by a least-squares change of the equality
        # multipliers and of the inequality multipliers already in use (kept >= 0).
        unb = ~np.isfinite(lb) & ~np.isfinite(ub)
        if unb.any() and np.abs(rho[unb]).max() > 0:
            act = np.flatnonzero(u > 1e-12)
            Mx = np.hstack([G[act][:, unb].T, A[:, unb].T])
            if Mx.size:
                delta = np.linalg.lstsq(Mx, -rho[unb], rcond=None)[0]
                du, dv = delta[:len(act)], delta[len(act):]
                if np.all(u[act] + du >= 0):
                    u = u.copy()
                    u[act] += du
                    v = v + dv
                    rho = G.T @ u + A.T @ v - wl + wu
        # Fold the stationarity residual into the finite bounds' multipliers; where a variable is
        # unbounded on the side needed, the residual must be at rounding level.
        for i in range(n):
            if rho[i] > 0 and np.isfinite(lb[i]):
                wl[i] += rho[i]
                rho[i] = 0.0
            elif rho[i] < 0 and np.isfinite(ub[i]):
                wu[i] -= rho[i]
                rho[i] = 0.0
        if np.max(np.abs(rho), initial=0.0) > 1e-12:
            return None
        T = len(alpha0)
        c1 = np.zeros(T)
        const = float(u @ h + v @ b - wl[fl] @ lb[fl] + wu[fu] @ ub[fu])
        for t, p1 in enumerate(perturbed):
            if p1 is not None:
                v1 = float(u @ self._vec(p1.h, mg) + v @ self._vec(p1.b, ma) - wl[fl] @ lb[fl] + wu[fu] @ ub[fu])
                c1[t] = (v1 - const) / steps[t]
        if const >= -_CERT_MARGIN:
            return None
        # Which device bounds the certificate leans on (the actuators' variables are the last K).
        names: list[str] = []
        if not self.ideal and self.K:
            off = n - self.K
            for k in range(self.K):
                if wl[off + k] > 1e-9:
                    names.append(f"{self.ts.actuators[k]} at lower bound")
                if wu[off + k] > 1e-9:
                    names.append(f"{self.ts.actuators[k]} at upper bound")
        return _Leaf(const, c1, tuple(names))

    def tree_covers(self, tree: _Tree, alpha: np.ndarray) -> np.ndarray:
        d = alpha - tree.alpha0
        ok = np.ones(len(alpha), dtype=bool)
        for lf in tree.leaves:
            ok &= lf.c0 + d @ lf.c1 <= -_CERT_MARGIN
            if not ok.any():
                break
        return ok

    def generic_reason(self, alpha: np.ndarray) -> str:
        fixed = {int(j): float(a) for j, a in zip(self.idx, alpha, strict=True)}
        rs = diagnose(self.model, self.H, self.ts, fixed)
        return _short_reason(rs)

    def diagnose(self, alpha: np.ndarray) -> list[str]:
        fixed = {int(j): float(a) for j, a in zip(self.idx, alpha, strict=True)}
        return diagnose(self.model, self.H, self.ts, fixed)


def _short_reason(reasons: Sequence[str]) -> str:
    """The reason of a verdict in a few words (for maps and tables)."""
    for r in reasons:
        if r.startswith("target beyond fmax"):
            return "target beyond fmax: " + ", ".join(p.split(" wants")[0] for p in r.split(": ", 1)[1].split(", "))
    for r in reasons:
        if "inconsistent" in r:
            return "inconsistent targets"
    for r in reasons:
        if r.startswith("limits hit: "):
            return "device limits: " + ", ".join(r[len("limits hit: "):].split(", ")[:2])
    for r in reasons:
        if r.startswith("the device cannot be used"):
            return "device unusable at this posture"
    for r in reasons:
        if r.startswith("no assist at"):
            return r.split(":")[0]
    for r in reasons:
        if r.startswith("device force limits"):
            return "device limits"
    return reasons[0][:80] if reasons else ""


# -- one chunk: tasks and their target points -----------------------------------------------
def _snake(shape: tuple[int, ...]) -> np.ndarray:
    """Flat indices of a grid in boustrophedon order (each point a neighbour of the one before)."""
    if not shape:
        return np.zeros(1, dtype=int)
    order: list[tuple[int, ...]] = [()]
    for k, n in enumerate(shape):
        nxt: list[tuple[int, ...]] = []
        for i, pre in enumerate(order):
            rng = range(n) if (i % 2 == 0 or k == 0) else range(n - 1, -1, -1)
            nxt.extend(pre + (j,) for j in rng)
        order = nxt
    return np.ravel_multi_index(tuple(np.array(order).T), shape)


@dataclass(frozen=True)
class SweepContext:
    """What every task of one :func:`sweep` shares, handed to each chunk of work (and to executors).

    Attributes
    ----------
    model : Model
    device : TorqueDevice or None
        The assist device (None: ideal at every joint).
    specs : list of _TargetSpec
        The swept target muscles, in order.
    Q, TAU : ndarray, shape (T, M)
        The tasks' postures [rad] and task torques [N·m].
    values : ndarray, shape (P, n_targets)
        Every point's target values (ratio, N or activation, by each spec's kind).
    nontarget : str or ndarray
        The checked non-target objective; ``nontarget_label`` its one-line name.
    exact, max_nodes, fast, warm
        :func:`sweep`'s options of the same names.
    actuators : tuple of str
        The device's actuator names.
    """

    model: Model
    device: Any
    specs: list[_TargetSpec]
    Q: np.ndarray
    TAU: np.ndarray
    values: np.ndarray
    nontarget: str | np.ndarray
    nontarget_label: str
    exact: bool
    max_nodes: int
    fast: bool
    warm: bool
    actuators: tuple[str, ...]


def _run_chunk(ctx: SweepContext, items: list[tuple[int, np.ndarray]], on_progress: Callable[[int], None] | None = None,
               ) -> list[tuple[int, np.ndarray, _Result, dict]]:
    """Decide the points of some tasks: ``items`` = [(task, target-point indices in visiting order)]."""
    model: Model = ctx.model
    Q, TAU, values = ctx.Q, ctx.TAU, ctx.values
    tasks = sorted({t for t, _ in items})
    nominal: dict[int, Estimate | Exception] = {}
    try:
        est = estimate(model, Q[tasks], TAU[tasks])
        for k, t in enumerate(tasks):
            nominal[t] = est.frame(k)
    except InfeasibleTorqueError:
        for t in tasks:
            try:
                nominal[t] = estimate(model, Q[t], TAU[t])
            except InfeasibleTorqueError as e:
                nominal[t] = e
    out = []
    hint: dict = {}
    for t, pts in items:
        r, st = _solve_task(ctx, t, nominal[t], values[pts], on_progress, hint)
        nom = nominal[t]
        r.nominal = None if isinstance(nom, Exception) else np.asarray(nom.forces)
        out.append((t, pts, r, st))
    return out


def _solve_task(ctx: SweepContext, t: int, nominal: Estimate | Exception, vals: np.ndarray,
                on_progress: Callable[[int], None] | None, hint: dict) -> tuple[_Result, dict]:
    model: Model = ctx.model
    specs: list[_TargetSpec] = ctx.specs
    q, tau = ctx.Q[t], ctx.TAU[t]
    device = ctx.device
    n = len(vals)
    K = len(ctx.actuators)
    res = _Result(n, model.n_muscles, model.n_coordinates, K)
    stats = {"regions": 0, "trees": 0, "plans": 0, "qps": 0, "proof_nodes": 0, "seconds": 0.0}
    t0 = time.perf_counter()

    def one(i: int) -> np.ndarray:
        m = np.zeros(n, dtype=bool)
        m[i] = True
        return m

    def done(mask: np.ndarray) -> None:
        if on_progress is not None and mask.any():
            on_progress(int(mask.sum()))

    def undefined(msg: str) -> tuple[_Result, dict]:
        res.status[:] = "undefined"
        res.method[:] = "error"
        res.reason[:] = msg.split(";")[0][:120]
        res.reasons[:] = msg
        done(np.ones(n, dtype=bool))
        return res, stats

    if isinstance(nominal, Exception):
        return undefined(f"the muscles cannot make the task torque: {nominal}")
    task = _Task(model, q, tau, nominal, specs, device, ctx.nontarget, ctx.exact, ctx.max_nodes)
    fmax, f0 = task.fmax, np.asarray(nominal.forces)
    desired = np.empty_like(vals)
    for k, s in enumerate(specs):
        j = s.index
        if s.kind == "gamma":
            if f0[j] <= 1e-6 * fmax[j]:
                return undefined(f"{s.muscle!r} carries no force in the nominal state (f0 = {f0[j]:.3g} N), so a "
                                 "ratio of it means nothing; give absolute targets (pmfc.Force or pmfc.Activation)")
            desired[:, k] = vals[:, k] * f0[j]
        elif s.kind == "force":
            desired[:, k] = vals[:, k]
        else:
            desired[:, k] = vals[:, k] * fmax[j]
    alpha = desired / fmax[task.idx][None, :]
    pending = np.ones(n, dtype=bool)
    empty = np.flatnonzero(task.ts.lower > task.ts.upper)
    if empty.size:
        why = "the device cannot be used at this posture: " + "; ".join(
            task.ts.notes[k] if task.ts.notes else task.ts.actuators[k] for k in empty)
        res.status[:], res.method[:], res.reason[:], res.reasons[:] = "infeasible", "device", \
            "device unusable at this posture", why
        done(pending)
        return res, stats
    over = np.any(alpha > 1.0 + _TOL, axis=1)
    for i in map(int, np.flatnonzero(over)):
        names = [f"{s.muscle} wants {desired[i, k]:.4g} N > fmax {fmax[s.index]:.4g} N"
                 for k, s in enumerate(specs) if alpha[i, k] > 1.0 + _TOL]
        res.status[i], res.method[i] = "infeasible", "fmax"
        res.reasons[i] = "target beyond fmax: " + ", ".join(names)
        res.reason[i] = _short_reason([res.reasons[i]])
    pending &= ~over
    done(over)
    sigs = [task.sig(a) for a in alpha]
    # Inconsistent free targets (more than the rank of A_T): no plan, by the planner's own test.
    for i in map(int, np.flatnonzero(pending)):
        pos, pinv, Z, rank = task.free_system(sigs[i])
        if len(pos) > rank:
            if task.problem(alpha[i]) is None:
                rs = task.diagnose(alpha[i])
                res.status[i], res.method[i], res.reasons[i] = "infeasible", "consistency", "; ".join(rs)
                res.reason[i] = _short_reason(rs)
                pending[i] = False
                done(one(i))
    fast = ctx.fast and not ctx.exact
    regions: list[_Region] = []
    trees: list[_Tree] = []
    sig_id: dict[Any, int] = {}  # one integer per distinct target signature (no hash collisions)
    sig_arr = np.array([sig_id.setdefault(s, len(sig_id)) for s in sigs])
    scale = np.maximum(np.ptp(alpha, axis=0), 1e-12) if n else np.ones(len(specs))
    # The first point's prediction: the previous task's first point (a neighbour in posture or load).
    prev_status, last_pattern = hint.get("first", (None, None))
    last_feasible: bool | None = None if prev_status is None else prev_status == "feasible"
    if prev_status == "undecided":
        last_feasible = None
    pressures_dev = isinstance(task.dev, Device)
    # Certified trees that could not be built in a row: after two, this task's infeasible points
    # go straight to pmfc.plan's torque-space search (a tree that fails costs _TREE_NODES nodes).
    tree_misses = 0
    # The torque search's split tree, from point to point (with warm starts only: it changes
    # the work of a proof, and so which plan a feasible point's search meets first).
    carry: dict[str, Any] | None = {} if ctx.warm else None

    def accept_region(R: _Region, seed: int | None = None) -> None:
        if R.warm and not ctx.warm:
            return  # not provably what a single pmfc.plan call returns
        mask = pending.copy()
        if seed is not None:  # the seed itself gets the closed form too (exact where DAQP is good to ~1e-7)
            mask[seed] = True
        cand = np.flatnonzero(mask & (sig_arr == sig_id.get(R.sig, -1)))
        if cand.size == 0:
            return
        # Candidates in order of distance from the seed, in growing shells; a shell with no hit
        # ends the test (a region is convex in alpha). A point left out is only decided later.
        dist = np.abs((alpha[cand] - R.alpha0) / scale).max(axis=1)
        cand = cand[np.argsort(dist, kind="stable")]
        hits, lo, size = [], 0, 64
        while lo < cand.size:
            part = cand[lo:lo + size]
            got = part[task.in_region(R, alpha[part])]
            if got.size == 0:
                break
            hits.append(got)
            lo, size = lo + size, 2 * size
        if not hits:
            return
        hit = np.concatenate(hits)
        o = task.region_outputs(R, alpha[hit])
        res.forces[hit] = o["forces"]
        res.tau_assist[hit] = o["tau_assist"]
        res.device_forces[hit] = o["p"]
        a = o["a"]
        res.states[hit] = np.where(a <= 0.0, -1, np.where(a >= 1.0, 1, 0))
        res.nontarget[hit] = np.sum(task.w_a * (a - task.a0) ** 2, axis=1) + np.einsum(
            "ik,kl,il->i", o["p"], task.Qp, o["p"])
        res.status[hit], res.method[hit] = "feasible", "region"
        res.warm[hit] = R.warm
        newly = np.zeros(n, dtype=bool)
        newly[hit] = pending[hit]
        pending[hit] = False
        done(newly)

    def accept_tree(tree: _Tree) -> None:
        cand = np.flatnonzero(pending & (sig_arr == sig_id.get(tree.sig, -1)))
        if cand.size == 0:
            return
        hit = cand[task.tree_covers(tree, alpha[cand])]
        res.status[hit], res.method[hit], res.reason[hit] = "infeasible", "proof-reused", tree.reason
        # Each point's own diagnosis: it depends on alpha only through an inconsistency of the
        # free targets, and inconsistent points were decided before any proof (same signature).
        res.reasons[hit] = "; ".join(task.diagnose(tree.alpha0))
        pending[hit] = False
        done(np.isin(np.arange(n), hit))

    def record_plan(i: int, p: Plan) -> None:
        res.forces[i] = p.forces
        res.tau_assist[i] = p.tau_assist
        res.device_forces[i] = p.device_forces
        res.states[i] = p.states
        res.nontarget[i] = p.nontarget_change
        res.nodes[i] = p.certificate.get("nodes", 0)

    def observe(i: int) -> None:
        nonlocal last_pattern, last_feasible
        if res.status[i] == "feasible":
            last_pattern, last_feasible = res.states[i].copy(), True
        elif res.status[i] == "infeasible":
            last_feasible = False

    for i in range(n):
        if i > 0:
            observe(i - 1)
        if not pending[i]:
            continue
        al = alpha[i]
        targets = {s.muscle: s.spec(vals[i, k]) for k, s in enumerate(specs)}
        warm = last_pattern if ctx.warm else None
        if fast and (warm is not None or not ctx.warm) and last_feasible is not False:
            # The planner's first guess, alone: one QP in the neighbour's pattern (the nominal one
            # with warm=False, where every answer must be a single pmfc.plan call's).
            pat = task.full_pattern(warm if warm is not None else task.nominal_pattern, al)
            z = task.pattern_qp(pat, al)
            stats["qps"] += 1
            if z is not None:
                R = task.region(pat, al, z, warm=not np.array_equal(pat, task.full_pattern(task.nominal_pattern, al)))
                if R is not None and task.in_region(R, al[None, :])[0]:
                    stats["regions"] += 1
                    regions.append(R)
                    accept_region(R)
                    res.method[i] = "qp"
                    continue
        budget = task.max_nodes
        if fast and last_feasible is False and tree_misses < 2:  # predicted infeasible: a proof for the points around
            verdict, tree, nodes = task.prove(al, limit=min(task.max_nodes, _TREE_NODES))
            tree_misses = 0 if verdict == "infeasible" and tree is not None else tree_misses + 1
            stats["proof_nodes"] += nodes
            res.nodes[i] = nodes
            if verdict == "infeasible" and tree is not None:
                stats["trees"] += 1
                trees.append(tree)
                res.status[i], res.method[i], res.reason[i] = "infeasible", "proof", tree.reason
                res.reasons[i] = "; ".join(task.diagnose(al))
                pending[i] = False
                done(one(i))
                accept_tree(tree)
                continue
        try:
            p = plan_one(model, q, tau, targets, PlanOptions(device, ctx.nontarget, False, ctx.exact, budget),
                         warm=warm, nominal=nominal, verify=False, setup=task.setup, carry=carry)
        except RuntimeError as e:
            if isinstance(e, CertificationError):
                raise
            res.status[i], res.method[i] = "undecided", "plan"
            res.nodes[i] += budget
            res.reason[i] = f"undecided: the search reached max_nodes={task.max_nodes} without a proof"
            res.reasons[i] = str(e).replace(f"max_nodes={budget}", f"max_nodes={task.max_nodes}")
            pending[i] = False
            done(one(i))
            continue
        stats["plans"] += 1
        res.warm[i] = warm is not None and not np.array_equal(
            task.full_pattern(warm, al), task.full_pattern(task.nominal_pattern, al))
        if p.feasible:
            record_plan(i, p)
            res.status[i], res.method[i] = "feasible", "plan"
            pending[i] = False
            done(one(i))
            if fast:
                pat = task.full_pattern(p.states, al)
                z = task.pattern_qp(pat, al)
                if z is not None:
                    R = task.region(pat, al, z, warm=not np.array_equal(
                        pat, task.full_pattern(task.nominal_pattern, al)))
                    if R is not None:
                        stats["regions"] += 1
                        regions.append(R)
                        cold = not res.warm[i]
                        accept_region(R, seed=int(i))
                        if res.method[i] == "region":  # the seed: pmfc.plan's pattern, its QP solved exactly
                            res.method[i], res.nodes[i] = "plan", p.certificate.get("nodes", 0)
                            res.warm[i] = not cold
            continue
        res.status[i], res.method[i] = "infeasible", "plan"
        res.reasons[i] = "; ".join(r for r in p.reasons if "nearest plan" not in r)
        res.reason[i] = _short_reason(p.reasons)
        res.nodes[i] = p.certificate.get("nodes", 0)
        pending[i] = False
        done(one(i))
        if fast and last_feasible is not False and tree_misses < 2:  # the certified tree, for the points around
            verdict, tree, nodes = task.prove(al, limit=min(task.max_nodes, _TREE_NODES))
            tree_misses = 0 if verdict == "infeasible" and tree is not None else tree_misses + 1
            stats["proof_nodes"] += nodes
            if verdict == "infeasible" and tree is not None:
                stats["trees"] += 1
                trees.append(tree)
                accept_tree(tree)
    assert not pending.any()
    first_pattern = res.states[0].copy() if res.status[0] == "feasible" else hint.get("first", (None, None))[1]
    hint["first"] = (res.status[0], first_pattern)
    _certify(task, res, alpha, desired, ctx, vals)
    if pressures_dev:
        ok = res.status == "feasible"
        res.pressures = np.full((n, K), np.nan)
        if ok.any():
            pdev = task.dev
            assert isinstance(pdev, Device)
            dq = pdev.device_posture(model, np.tile(q, (int(ok.sum()), 1)))
            res.pressures[ok] = pdev.pressures(dq, res.device_forces[ok])
    stats["seconds"] = time.perf_counter() - t0
    return res, stats


def _certify(task: _Task, res: _Result, alpha: np.ndarray, desired: np.ndarray, ctx: SweepContext,
             vals: np.ndarray) -> None:
    """The re-solve check of every feasible point (as ``Plan.verify``), batched; failures are re-planned."""
    ok = np.flatnonzero(res.status == "feasible")
    if ok.size == 0:
        return
    model = task.model
    for lo in range(0, ok.size, 20000):
        sel = ok[lo:lo + 20000]
        tau_h = task.tau[None, :] - res.tau_assist[sel]
        est = estimate(model, task.q, tau_h)
        ferr, terr, balance, dev, cap = verification_errors(
            model, np.asarray(est.forces).reshape(len(sel), -1), np.asarray(est.moment_arms), res.forces[sel],
            task.idx, desired[sel], np.broadcast_to(task.tau, tau_h.shape), tau_h, res.tau_assist[sel],
            res.device_forces[sel], task.ts)
        good = verification_ok(ferr, terr, balance, dev, cap)
        res.verr[sel] = ferr
        for i in sel[~good]:  # re-planned by pmfc.plan itself, which raises if its plan fails too
            targets = {s.muscle: s.spec(vals[i, k]) for k, s in enumerate(task.specs)}
            p = plan_one(model, task.q, task.tau, targets,
                         PlanOptions(task.device, ctx.nontarget, False, ctx.exact, task.max_nodes),
                         nominal=task.nominal, setup=task.setup)
            if not p.feasible:
                raise CertificationError(f"sweep point {i}: the sweep's plan failed its re-solve check and "
                                         "pmfc.plan calls the point infeasible")
            res.forces[i], res.tau_assist[i], res.device_forces[i] = p.forces, p.tau_assist, p.device_forces
            res.states[i], res.nontarget[i], res.method[i] = p.states, p.nontarget_change, "plan"
            res.verr[i] = p.certificate["verification"].forces_error


# -- the public function ------------------------------------------------------------------
def sweep(
    model: Model,
    *,
    postures: Any,
    targets: Mapping[str, Any],
    loads: Any = None,
    tau: Any = None,
    device: IdealDevice | LinearDevice | Device | None = None,
    grid: str = "product",
    nontarget: str | Mapping[str, float] = "min_change",
    exact: bool = False,
    max_nodes: int = 20_000,
    fast: bool = True,
    warm: bool = True,
    executor: Any = None,
    chunks: int | None = None,
    progress: bool | None = None,
) -> Any:
    r"""Plan over a grid (or a list) of postures, loads or task torques, and targets.

    Every point gets the verdict and the plan of :func:`pmfc.plan` for that posture,
    task torque and targets, with the same guarantees (an infeasible verdict is a proof;
    every feasible plan passes the re-solve check); whole blocks of points are decided
    at once where the closed form of the planning problem allows it (see
    :mod:`pmfc.sweeping`).

    Parameters
    ----------
    model : Model
        The wearer's musculoskeletal model.
    postures : array_like or mapping
        Postures [rad]: shape ``(M,)`` (one posture, no dimension), ``(P, M)`` (dimension
        ``posture``), or a mapping coordinate name -> angle(s) [rad] (one dimension
        ``q_<name>`` per array; the other coordinates at ``model.default_posture``).
    targets : mapping
        Muscle name -> target values: ratios to the nominal force (a number or a 1-D
        array: dimension ``gamma_<muscle>``), ``pmfc.Force(newtons)`` [N] (dimension
        ``force_<muscle>``) or ``pmfc.Activation(values)`` (dimension
        ``activation_<muscle>``); each may hold a number or a 1-D array.
    loads : float or array_like, optional
        Weights held in the hand [N] (dimension ``load`` for an array): the task torque is
        ``model.joint_torques(q, hand_force=w * g / |g|)``. Needs a model with dynamics.
    tau : array_like, optional
        Task torques given directly [N·m], shape ``(M,)`` or ``(S, M)`` (dimension
        ``task``), for models without dynamics. Without ``loads`` and ``tau`` the task
        is the model's gravity torque at each posture.
    device : IdealDevice, LinearDevice, Device or None
        The assist device, as for :func:`pmfc.plan` (``None``: ideal at every joint).
    grid : {"product", "list"}
        ``"product"``: the cartesian product of every array given. ``"list"``: the
        arrays (rows of ``postures``/``tau``, entries of ``loads`` and of each target)
        are zipped into one dimension ``point``; all must have the same length (or be
        scalars).
    nontarget : {"min_change", "relative", "min_assist"} or mapping
        The non-target objective, as for :func:`pmfc.plan` (a mapping muscle -> weight
        for the weighted change).
    exact : bool
        As for :func:`pmfc.plan`: the global optimum of the non-target objective at every
        point, by ``pmfc.plan``'s exhaustive search at each (no fast path).
    max_nodes : int
        Node limit of each point's search [nodes]; a point that reaches it is
        ``"undecided"``, never infeasible.
    fast : bool
        Use the closed-form regions and reusable proofs (default). ``False`` runs
        ``pmfc.plan``'s search at every point, warm-started from its neighbour.
    warm : bool
        Start each point's search from its neighbour's pattern (default), as
        ``pmfc.plan`` does for the frames of a batch. The non-target objective can have
        several local optima across patterns; where it has, a warm-started point can
        settle on another (equally certified) plan than a single ``pmfc.plan`` call.
        ``False``: every point is exactly a single call's answer (closed-form regions
        only in the nominal pattern, ``pmfc.plan`` itself elsewhere; slower).
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Runs chunks of the sweep in parallel (a ``ProcessPoolExecutor``, a
        ``ThreadPoolExecutor``, or a dask client, whose ``get_executor()`` is used).
    chunks : int, optional
        Number of chunks the points are split into [-] (whole tasks where there are
        several, else blocks of one task's grid in visiting order). Default: 1 in
        process, ``4 x os.cpu_count()`` with an executor. The result does not depend
        on the executor, only on ``chunks``.
    progress : bool, optional
        Show a tqdm progress bar; by default it appears when the sweep runs for more
        than 2 s.

    Returns
    -------
    xarray.Dataset
        Dimensions: the sweep's (``posture`` or ``q_<name>``, ``load`` or ``task``, one
        per target array; or ``point``), and ``muscle``, ``joint``, ``actuator``.
        Variables: ``feasible`` (bool), ``status`` (one of :data:`STATUSES`), ``reason``
        (a few words) and ``reasons`` (the verdict's reasons), ``tau_assist``,
        ``tau_human`` and ``tau_task`` [N·m], ``forces`` [N], ``nominal_forces`` [N],
        ``ratios`` (forces / nominal), ``states`` (-1 zero, 0 free, 1 saturated),
        ``nontarget_change``, ``device_forces`` [N] (or [N·m] for an ideal device),
        ``pressures`` [Pa] (pneumatic devices), ``method`` (how the point was decided,
        one of :data:`METHODS`), ``warm_started`` (False where the plan is provably the
        one a single ``pmfc.plan`` call returns), ``verification_error`` (the re-solve
        check's force error [fmax]) and ``nodes`` (search nodes spent there). Plan
        variables are NaN where no plan exists. ``result.to_dataframe()`` gives a
        pandas table; :func:`save` and :func:`load` write and read it.

    Raises
    ------
    UnknownMuscleError
        For a target muscle the model does not have.
    UnknownCoordinateError
        For a posture coordinate the model does not have.
    pmfc.targets.TargetError
        For malformed targets (negative, non-finite, not 1-D).
    ValueError
        For postures, loads or torques of the wrong shape or outside the model's ranges,
        or list inputs of different lengths, naming the argument.
    NoDynamicsError
        For ``loads`` (or no ``tau``) on a model without dynamics.
    """
    import xarray as xr

    if grid not in ("product", "list"):
        raise ValueError(f"grid must be 'product' or 'list', got {grid!r}")
    objective = check_nontarget(model, nontarget)
    if loads is not None and tau is not None:
        raise ValueError("give loads= (hand loads [N], through the model's dynamics) or tau= (task torques [N·m]), "
                         "not both")
    if not isinstance(model, Model):
        raise TypeError(f"model must be a pmfc.Model, got {type(model).__name__}")
    list_mode = grid == "list"
    M = model.n_coordinates
    specs = _target_specs(model, targets)
    p_axes, Qgrid = _posture_axes(model, postures, list_mode)
    # Tasks: postures x loads (or torques).
    t_axis: _Axis | None = None
    if tau is not None:
        T_in = np.asarray(tau, dtype=float)
        if T_in.ndim not in (1, 2) or T_in.shape[-1] != M or not np.all(np.isfinite(T_in)):
            raise ValueError(f"tau must be finite task torques [N·m] of shape ({M},) or (S, {M}) in the order "
                             f"{list(model.coordinates)}, got shape {T_in.shape}")
        if T_in.ndim == 2:
            t_axis = _Axis("point" if list_mode else "task", {}, len(T_in))
    else:
        if not model.has_dynamics:
            raise NoDynamicsError(f"model {model.name!r} has no dynamics: give the task torques with tau= [N·m]")
        L_in = np.asarray(0.0 if loads is None else loads, dtype=float)
        if L_in.ndim > 1 or not np.all(np.isfinite(L_in)):
            raise ValueError(f"loads must be a number or a 1-D array of finite weights [N], got shape {L_in.shape}")
        if L_in.ndim == 1:
            if L_in.size == 0:
                raise ValueError("loads is empty")
            t_axis = _Axis("point" if list_mode else "load", {}, len(L_in))
        g = np.asarray(model.gravity, dtype=float)
        down = g / np.linalg.norm(g)
    sizes_p = [a.size for a in p_axes if a.dim]
    tgt_arrays = [s for s in specs if not s.scalar]

    if list_mode:
        lengths = sizes_p + ([t_axis.size] if t_axis else []) + [s.values.size for s in tgt_arrays]
        n = _common_length(lengths, "the inputs (postures, loads/tau, targets)")
        Qp_ = Qgrid if Qgrid.ndim == 2 else np.tile(Qgrid, (n, 1))
        if tau is not None:
            TAU = T_in if T_in.ndim == 2 else np.tile(T_in, (n, 1))
        else:
            W = L_in if L_in.ndim == 1 else np.full(n, float(L_in))
            TAU = np.asarray(model.joint_torques(Qp_, hand_force=W[:, None] * down[None, :])).reshape(n, M)
        # Group equal tasks; points keep their order within a task.
        keys = np.concatenate([Qp_, TAU], axis=1)
        _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
        Qt, TAUt = Qp_[first], TAU[first]
        values = np.column_stack([np.broadcast_to(s.values, (n,)) if not s.scalar else np.full(n, s.values[0])
                                  for s in specs])
        point_task = inv
        items_all = [(int(t), np.flatnonzero(inv == t)) for t in range(len(first))]
        out_shape: tuple[int, ...] = (n,)
        dims: list[str] = ["point"]
    else:
        Qflat = Qgrid.reshape(-1, M)
        P_n = len(Qflat)
        if tau is not None:
            Tl = T_in.reshape(-1, M)
            Qt = np.repeat(Qflat, len(Tl), axis=0)
            TAUt = np.tile(Tl, (P_n, 1))
        else:
            Wl = L_in.reshape(-1)
            Qt = np.repeat(Qflat, len(Wl), axis=0)
            Wt = np.tile(Wl, P_n)
            TAUt = np.asarray(model.joint_torques(Qt, hand_force=Wt[:, None] * down[None, :])).reshape(-1, M)
        tshape = tuple(sizes_p) + ((t_axis.size,) if t_axis else ())
        gshape = tuple(s.values.size for s in tgt_arrays)
        grid_vals = np.array(list(itertools.product(*[s.values for s in specs]))).reshape(-1, len(specs))
        values = grid_vals
        n_t = int(np.prod(tshape)) if tshape else 1
        order = _snake(gshape)
        items_all = [(t, order) for t in range(n_t)]
        out_shape = tshape + gshape
        dims = [str(a.dim) for a in p_axes if a.dim] + ([str(t_axis.dim)] if t_axis else [])
        dims += [s.dim for s in tgt_arrays]
        point_task = None

    ts0 = (device if device is not None else IdealDevice()).torque_set(model, Qt[0])
    actuators = ts0.actuators
    ctx = SweepContext(model=model, device=device, specs=specs, Q=Qt, TAU=TAUt, values=values,
                       nontarget=objective, nontarget_label=nontarget_label(objective, model.muscles),
                       exact=bool(exact), max_nodes=int(max_nodes), fast=bool(fast), warm=bool(warm),
                       actuators=actuators)
    # Chunks: whole tasks where there are several, else blocks of the one task's points.
    n_chunks = chunks if chunks is not None else (1 if executor is None else 4 * (os.cpu_count() or 1))
    if n_chunks < 1:
        raise ValueError(f"chunks must be >= 1, got {chunks}")
    if len(items_all) >= n_chunks:
        bounds = np.linspace(0, len(items_all), n_chunks + 1).astype(int)
        work = [items_all[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]
    else:
        work = []
        per = int(np.ceil(n_chunks / len(items_all)))
        for t, pts in items_all:
            for part in np.array_split(pts, min(per, len(pts))):
                if len(part):
                    work.append([(t, part)])
    total = int(sum(len(p) for _, p in items_all))
    bar = _progress_bar(total, progress)
    t_start = time.perf_counter()
    results: list[tuple[int, np.ndarray, _Result, dict]] = []
    try:
        if executor is None:
            for w in work:
                results.extend(_run_chunk(ctx, w, bar.update if bar is not None else None))
        else:
            ex = executor.get_executor() if hasattr(executor, "get_executor") and hasattr(executor, "gather") \
                else executor
            futures = {ex.submit(_run_chunk, ctx, w): w for w in work}
            for fut in cf.as_completed(futures):
                part = fut.result()
                results.extend(part)
                if bar is not None:
                    bar.update(sum(len(p) for _, p, _, _ in part))
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t_start
    return _assemble(xr, model, ctx, specs, p_axes, t_axis, tgt_arrays, dims, out_shape, results, point_task,
                     Qt, TAUt, values, actuators, loads, tau, elapsed, device, list_mode)


def _progress_bar(total: int, progress: bool | None) -> Any:
    if progress is False:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, desc="pmfc.sweep", unit="pt", delay=0.0 if progress else 2.0, leave=False)


def _assemble(xr: Any, model: Model, ctx: SweepContext, specs: list[_TargetSpec], p_axes: list[_Axis],
              t_axis: _Axis | None,
              tgt_arrays: list[_TargetSpec], dims: list[str], out_shape: tuple[int, ...],
              results: list, point_task: np.ndarray | None, Qt: np.ndarray, TAUt: np.ndarray, values: np.ndarray,
              actuators: tuple[str, ...], loads: Any, tau: Any, elapsed: float, device: Any, list_mode: bool) -> Any:
    N, M, K = model.n_muscles, model.n_coordinates, len(actuators)
    n_pts = int(np.prod(out_shape)) if out_shape else 1
    n_g = len(values) if not list_mode else 1
    status = np.full(n_pts, "", dtype=object)
    method = np.full(n_pts, "", dtype=object)
    reason = np.full(n_pts, "", dtype=object)
    reasons = np.full(n_pts, "", dtype=object)
    warm = np.zeros(n_pts, dtype=bool)
    forces = np.full((n_pts, N), np.nan)
    states = np.zeros((n_pts, N), dtype=np.int8)
    tau_assist = np.full((n_pts, M), np.nan)
    devf = np.full((n_pts, K), np.nan)
    pres = np.full((n_pts, K), np.nan) if isinstance(device, Device) else None
    nontarget = np.full(n_pts, np.nan)
    verr = np.full(n_pts, np.nan)
    nodes = np.zeros(n_pts, dtype=np.int64)
    totals: Counter = Counter()
    for t, pts, r, st in results:
        flat = pts if list_mode else t * n_g + pts
        status[flat], method[flat], reason[flat], reasons[flat] = r.status, r.method, r.reason, r.reasons
        warm[flat], forces[flat], states[flat], tau_assist[flat] = r.warm, r.forces, r.states, r.tau_assist
        devf[flat], nontarget[flat], verr[flat], nodes[flat] = r.device_forces, r.nontarget, r.verr, r.nodes
        if pres is not None and r.pressures is not None:
            pres[flat] = r.pressures
        totals.update({k: v for k, v in st.items() if k != "seconds"})
    task_of = point_task if list_mode else np.repeat(np.arange(len(Qt)), n_g)
    tau_task = TAUt[task_of]
    # Nominal forces per task, as the chunks estimated them (NaN where the muscles cannot make the task).
    nominal = np.full((len(Qt), N), np.nan)
    for t, _, r, _ in results:
        if r.nominal is not None:
            nominal[t] = r.nominal
    nom_pts = nominal[task_of]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(nom_pts > 1e-9 * model.fmax, forces / nom_pts, np.nan)
    sh = out_shape

    def v(arr: np.ndarray, extra: tuple[str, ...] = (), attrs: dict | None = None) -> tuple:
        return (tuple(dims) + extra, arr.reshape(sh + arr.shape[1:]), attrs or {})

    feasible = status == "feasible"
    data = {
        "feasible": v(feasible),
        "status": v(status.astype(str)),
        "reason": v(reason.astype(str)),
        "reasons": v(reasons.astype(str)),
        "method": v(method.astype(str)),
        "warm_started": v(warm),
        "tau_assist": v(tau_assist, ("joint",), {"units": "N·m"}),
        "tau_human": v(tau_task - tau_assist, ("joint",), {"units": "N·m"}),
        "forces": v(forces, ("muscle",), {"units": "N"}),
        "ratios": v(ratios, ("muscle",), {"units": "1", "long_name": "forces / nominal forces"}),
        "states": v(states, ("muscle",), {"long_name": "-1 zero, 0 free, 1 saturated"}),
        "nontarget_change": v(nontarget, (), {"long_name": f"non-target objective ({ctx.nontarget_label})"}),
        "device_forces": v(devf, ("actuator",), {"units": "N·m" if device is None or
                                                 isinstance(device, IdealDevice) else "N"}),
        "verification_error": v(verr, (), {"units": "fmax", "long_name": "re-solve check: max |f - f_est| / fmax"}),
        "nodes": v(nodes),
    }
    if pres is not None:
        data["pressures"] = v(pres, ("actuator",), {"units": "Pa"})
    # Task-level variables: over the task dimensions only (product) or per point (list).
    if list_mode:
        data["tau_task"] = (("point", "joint"), tau_task, {"units": "N·m"})
        data["nominal_forces"] = (("point", "muscle"), nom_pts, {"units": "N"})
    else:
        tdims = tuple(dims[:len(dims) - len(tgt_arrays)])
        tsh = sh[:len(tdims)]
        data["tau_task"] = (tdims + ("joint",), TAUt.reshape(tsh + (M,)), {"units": "N·m"})
        data["nominal_forces"] = (tdims + ("muscle",), nominal.reshape(tsh + (N,)), {"units": "N"})
    coords: dict[str, Any] = {"muscle": list(model.muscles), "joint": list(model.coordinates),
                              "actuator": list(actuators)}
    for a in p_axes:
        for name, (cd, arr, attrs) in a.coords.items():
            coords[name] = (cd, arr, attrs)
    if t_axis is not None and tau is None:
        coords["load"] = (("point",) if list_mode else ("load",), np.asarray(loads, dtype=float).reshape(-1),
                          {"units": "N"})
    elif tau is None:
        coords["load"] = ((), float(np.asarray(0.0 if loads is None else loads)), {"units": "N"})
    for s in specs:
        unit = {"gamma": "1", "force": "N", "activation": "1"}[s.kind]
        if s.scalar:
            coords[s.dim] = ((), float(s.values[0]), {"units": unit})
        else:
            coords[s.dim] = (("point",) if list_mode else (s.dim,), s.values, {"units": unit})
    attrs = {"model": model.name, "device": repr(device) if device is not None else "IdealDevice(joints=all)",
             "nontarget": ctx.nontarget_label, "exact": int(ctx.exact), "max_nodes": ctx.max_nodes,
             "fast": int(ctx.fast), "warm": int(ctx.warm),
             "targets": ", ".join(f"{s.muscle} ({s.kind})" for s in specs),
             "seconds": elapsed, **{f"n_{k}": int(v_) for k, v_ in totals.items()},
             "pmfc_sweep": "pmfc.sweep result (issue 7); see the pmfc.sweeping module docstring"}
    return xr.Dataset(data, coords=coords, attrs=attrs)


# -- saving and loading -------------------------------------------------------------------
def save(result: Any, path: str | Path, *, engine: str | None = None) -> Path:
    """Write a sweep result to netCDF (``.nc``) or zarr (``.zarr``).

    Parameters
    ----------
    result : xarray.Dataset
        A :func:`sweep` result.
    path : str or Path
        Where to write; a name ending in ``.zarr`` writes a zarr store (needs the
        ``zarr`` package), anything else netCDF.
    engine : str, optional
        The xarray netCDF engine (``"scipy"``, always available, by default; ``"h5netcdf"``
        or ``"netcdf4"`` where installed).

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    if path.suffix == ".zarr":
        import warnings

        with warnings.catch_warnings():  # zarr 3 warns that fixed-width strings have no v3 spec yet
            warnings.simplefilter("ignore")
            result.to_zarr(path, mode="w")
    else:
        result.to_netcdf(path, engine=engine or "scipy")
    return path


def load(path: str | Path, *, engine: str | None = None) -> Any:
    """Read a sweep result written by :func:`save` (netCDF or zarr).

    Parameters
    ----------
    path : str or Path
        A ``.nc`` file or a ``.zarr`` store.
    engine : str, optional
        The xarray engine for netCDF (``"scipy"`` by default).

    Returns
    -------
    xarray.Dataset
        The result, loaded into memory, with its string variables as ``str`` arrays.
    """
    import xarray as xr

    path = Path(path)
    if path.suffix == ".zarr":
        ds = xr.open_zarr(path).load()
    else:
        with xr.open_dataset(path, engine=engine or "scipy") as f:
            ds = f.load()
    for name in ("status", "reason", "reasons", "method"):
        if name in ds:
            ds[name] = ds[name].astype(str)
    return ds
