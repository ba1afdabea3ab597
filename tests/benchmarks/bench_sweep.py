"""pmfc.sweep against a loop of single plans: the issue-7 benchmark, in one run.

Run:  python tests/benchmarks/bench_sweep.py [--grid 100] [--loop 100] [--nested 2]
      [--sizes 10,32,100,316] [--muscles 7,50,200] [--muscle-span 0.8,1.2] [--workers 2]

The model is bench_plan.py's random 50-muscle x 7-joint model with 8 pull-only actuators
(0-60 N); two target muscles, their ratios on a grid over [0.5, 1.5] x [0.5, 1.5] at one
posture and task torque. Measured, side by side:

* pmfc.sweep on the whole grid (in process, and over a ProcessPoolExecutor);
* a loop of single ``pmfc.plan`` calls, timed on ``--loop`` random grid points and
  EXTRAPOLATED to the grid (the loop is not run on the whole grid); the same calls check
  the sweep's verdicts and forces;
* the straightforward nested way of bench_plan.py (an outer SLSQP over the actuator
  forces, a cvxpy Crowninshield solve inside), timed on ``--nested`` points and
  EXTRAPOLATED;
* ``sweep(fast=False)`` (pmfc.plan's search at every point, warm-started) on a 20 x 20
  grid, extrapolated per point: what the fast path buys;
* how the sweep's time grows with the grid (``--sizes``, n x n points) and with the number
  of muscles (``--muscles``, on a ``--grid`` x ``--grid`` grid, 7 joints, 8 actuators).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from bench_plan import nested  # noqa: E402

import pmfc  # noqa: E402
from pmfc.sweeping import sweep  # noqa: E402


def problem(N: int = 50, seed: int = 0):
    """bench_plan.py's random model, with N muscles (7 joints, 8 actuators of 0-60 N)."""
    rng = np.random.default_rng(seed)
    M, K = 7, 8
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.6)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 2e-3, N))
    device = pmfc.LinearDevice(rng.normal(0.0, 0.04, (M, K)), 0.0, 60.0)
    tau = (rng.uniform(0, 0.3, N) ** 2 * model.fmax) @ A.T
    f0 = pmfc.estimate(model, np.zeros(M), tau).forces
    a, b = (model.muscles[j] for j in np.flatnonzero(f0 > 1e-3 * model.fmax)[:2])
    return model, device, tau, a, b


def timed_sweep(model, device, tau, a, b, n, repeat=1, span=(0.5, 1.5), **kw):
    g = np.linspace(*span, n)
    best, res = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = sweep(model, postures=np.zeros(model.n_coordinates), tau=tau, targets={a: g, b: g}, device=device,
                    progress=False, **kw)
        best = min(best, time.perf_counter() - t0)
    return best, res, g


def counts(res) -> str:
    st = res.status.values.ravel()
    me = res.method.values.ravel()
    return (", ".join(f"{s} {int((st == s).sum())}" for s in ("feasible", "infeasible", "undecided") if (st == s).any())
            + "; decided by " + ", ".join(f"{m} {int((me == m).sum())}" for m in np.unique(me)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=100, help="n for the n x n benchmark grid")
    ap.add_argument("--loop", type=int, default=100, help="grid points timed with single pmfc.plan calls")
    ap.add_argument("--nested", type=int, default=2, help="grid points timed with the nested SLSQP+cvxpy way")
    ap.add_argument("--sizes", default="10,32,100,316", help="n of the n x n grids for the growth table")
    ap.add_argument("--muscles", default="7,50,200", help="numbers of muscles for the growth table")
    ap.add_argument("--workers", type=int, default=2, help="processes for the executor run (0: skip)")
    ap.add_argument("--max-nodes", type=int, default=2000, help="search limit per point")
    ap.add_argument("--muscle-span", default="0.8,1.2", help="ratio range of the muscles table (with 200 muscles "
                    "part of [0.5, 1.5] is undecided, and each undecided point costs max-nodes nodes)")
    args = ap.parse_args()
    model, device, tau, a, b = problem()
    n = args.grid
    timed_sweep(model, device, tau, a, b, 5)  # imports, caches
    print(f"{n} x {n} grid of ratios of {a} and {b} in [0.5, 1.5]; 50 muscles x 7 joints, 8 actuators 0-60 N; "
          f"{os.cpu_count()} cores")
    t_sweep, res, g = timed_sweep(model, device, tau, a, b, n, repeat=2, max_nodes=args.max_nodes)
    print(f"  pmfc.sweep, in process:          {t_sweep:8.3f} s  ({t_sweep / n**2 * 1e6:7.1f} us/point; best of 2)"
          f"  [{counts(res)}]")
    if args.workers:
        with ProcessPoolExecutor(args.workers) as ex:
            sweep(model, postures=np.zeros(7), tau=tau, targets={a: g[:4], b: g[:4]}, device=device,
                  executor=ex, chunks=args.workers, progress=False)  # start the workers
            t_ex, res_ex, _ = timed_sweep(model, device, tau, a, b, n, executor=ex, chunks=args.workers,
                                          max_nodes=args.max_nodes)
        same = bool((res_ex.status == res.status).all())
        print(f"  pmfc.sweep, {args.workers} processes:         {t_ex:8.3f} s  ({t_ex / n**2 * 1e6:7.1f} us/point)"
              f"  [same verdicts as in process: {same}; chunks are separate regions]")
    rng = np.random.default_rng(1)
    picks = rng.integers(0, n, (args.loop, 2))
    t0 = time.perf_counter()
    mism, worst, undecided = 0, 0.0, 0
    for i, j in picks:
        try:
            p = pmfc.plan(model, np.zeros(7), tau, {a: g[i], b: g[j]}, device=device, max_nodes=args.max_nodes)
        except RuntimeError:
            undecided += 1
            continue
        pt = res.isel({f"gamma_{a}": i, f"gamma_{b}": j})
        if str(pt.status.values) == "undecided":
            continue
        if p.feasible != bool(pt.feasible):
            mism += 1
        elif p.feasible:
            worst = max(worst, float(np.max(np.abs(p.forces - pt.forces.values) / model.fmax)))
    t_loop = (time.perf_counter() - t0) / args.loop
    print(f"  loop of pmfc.plan calls:         {t_loop * n**2:8.1f} s  EXTRAPOLATED from {args.loop} random points "
          f"({t_loop * 1e3:.2f} ms/point) -> sweep is {t_loop * n**2 / t_sweep:6.0f}x faster")
    print(f"      check on those points: verdict mismatches {mism}, largest force difference "
          f"{worst:.2e} fmax, plan undecided at {undecided}")
    if args.nested:
        t0 = time.perf_counter()
        for i, j in picks[: args.nested]:
            nested(model, device, tau, {a: g[i], b: g[j]})
        t_nested = (time.perf_counter() - t0) / args.nested
        print(f"  nested SLSQP + cvxpy loop:       {t_nested * n**2:8.0f} s  EXTRAPOLATED from {args.nested} points "
              f"({t_nested:.2f} s/point) -> sweep is {t_nested * n**2 / t_sweep:6.0f}x faster")
    t_slow, res_slow, _ = timed_sweep(model, device, tau, a, b, 20, fast=False, max_nodes=args.max_nodes)
    t_fast20, _, _ = timed_sweep(model, device, tau, a, b, 20, max_nodes=args.max_nodes)
    print(f"  sweep(fast=False), 20 x 20:      {t_slow:8.3f} s  ({t_slow / 400 * 1e3:.2f} ms/point; "
          f"fast=True on the same grid {t_fast20:.3f} s; extrapolated to {n} x {n}: {t_slow / 400 * n**2:.1f} s, "
          f"{t_slow / 400 * n**2 / t_sweep:.0f}x the fast path)")
    print("growth with the grid (50 muscles):")
    for s in (int(v) for v in args.sizes.split(",")):
        t, r, _ = timed_sweep(model, device, tau, a, b, s, max_nodes=args.max_nodes)
        print(f"  {s:4d} x {s:<4d} = {s * s:7d} points: {t:8.3f} s  ({t / s**2 * 1e6:7.1f} us/point)  [{counts(r)}]")
    span = tuple(float(v) for v in args.muscle_span.split(","))
    print(f"growth with the number of muscles ({n} x {n} grid of ratios in [{span[0]}, {span[1]}], 7 joints, "
          "8 actuators):")
    for N in (int(v) for v in args.muscles.split(",")):
        mN, dN, tN, aN, bN = problem(N)
        timed_sweep(mN, dN, tN, aN, bN, 3)
        t, r, _ = timed_sweep(mN, dN, tN, aN, bN, n, span=span, max_nodes=args.max_nodes)
        print(f"  {N:4d} muscles: {t:8.3f} s  ({t / n**2 * 1e6:7.1f} us/point)  [{counts(r)}]")


if __name__ == "__main__":
    main()
