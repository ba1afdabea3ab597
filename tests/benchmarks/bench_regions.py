"""The region map (pmfc.regions) against single pmfc.plan calls: the issue-22 benchmark, in one run.

Run:  python tests/benchmarks/bench_regions.py [--grid 100] [--sample 40]
      [--cases sweep,bench_plan,upper_limb] [--methods auto,regions] [--proofs 0]

Three tasks at one posture, two target muscles on a ``--grid`` x ``--grid`` grid of ratios
over [0, 2] x [0, 2] (most of it infeasible):

* ``sweep``: a random model of 50 muscles x 7 joints (each muscle crosses one or two
  random joints, moment arms 5-50 mm of random sign, flexors and extensors at every
  joint, PCSA 1-30 cm^2), task torque ``A f`` with ``f / fmax ~ U(0, 0.3)``, a device of
  14 pull-only actuators (a pair per joint, moment arms +-0.04 m, 0-120 N); the two
  most activated muscles;
* ``bench_plan``: bench_plan.py's model and device (8 actuators, 0-60 N) at its first
  task, the two most activated muscles;
* ``upper_limb``: the bundled upper_limb with ding2008 at the seed's posture and 19.8 N
  dumbbell, BRA x BRD.

For each: the map (regions, cells walked, LPs, seconds; a map beyond its cell limit is
reported as such), ``pmfc.sweep`` with each of ``--methods`` on the whole grid, and single
``pmfc.plan`` calls (the default method) at ``--sample`` random grid points of the same
grid, which also check the sweep's verdicts. Reported: seconds per point of each and their
ratio (by the mean and by the median single call). ``--proofs N`` adds the maps of
bench_plan.py's first N tasks beside the search's proof times there; ``--growth S`` a
table of map sizes as the sweep case's muscles, joints and actuator strength change
(``--cases ""`` for that alone).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

import pmfc  # noqa: E402
from pmfc.planning.regions import MAX_REGIONS, TooManyRegionsError  # noqa: E402


def sweep_case(seed: int = 0, M: int = 7, N: int = 50, force_max: float = 120.0):
    """The issue's sweep case: (model, q, tau, device, two target muscles)."""
    rng = np.random.default_rng(seed)
    A = np.zeros((M, N))
    for j in range(N):
        joints = rng.choice(M, int(rng.integers(1, 3)), replace=False)
        A[joints, j] = rng.uniform(0.005, 0.05, len(joints)) * rng.choice([-1.0, 1.0], len(joints))
    for i in range(M):  # every joint has flexors and extensors
        for sign in (1.0, -1.0):
            if not np.any(np.sign(A[i]) == sign):
                A[i, int(rng.integers(N))] = sign * rng.uniform(0.005, 0.05)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 3e-3, N))
    tau = A @ (rng.uniform(0.0, 0.3, N) * model.fmax)
    E = np.zeros((M, 2 * M))
    for i in range(M):
        E[i, 2 * i], E[i, 2 * i + 1] = 0.04, -0.04
    return model, np.zeros(M), tau, pmfc.LinearDevice(E, 0.0, force_max), _top2(model, np.zeros(M), tau)


def _top2(model, q, tau):
    a0 = pmfc.estimate(model, q, tau).forces / model.fmax
    return [model.muscles[j] for j in np.argsort(-a0)[:2]]


def bench_plan_case():
    from bench_plan import problem

    model, device, taus, _ = problem()
    q = np.zeros(model.n_coordinates)
    return model, q, taus[0], device, _top2(model, q, taus[0])


def upper_limb_case():
    from report_upper_limb import HAND_FORCE, seed_posture

    model = pmfc.load_model("upper_limb")
    q = seed_posture(model)
    return model, q, model.joint_torques(q, hand_force=HAND_FORCE), pmfc.load_device("ding2008"), ["BRA", "BRD"]


CASES = {"sweep": sweep_case, "bench_plan": bench_plan_case, "upper_limb": upper_limb_case}


def run_case(name: str, grid: int, sample: int, methods: list[str], max_regions: int) -> None:
    model, q, tau, device, (m0, m1) = CASES[name]()
    print(f"\n== {name}: {model.n_muscles} muscles x {model.n_coordinates} joints, targets {m0} x {m1}, "
          f"{grid} x {grid} ratios on [0, 2]^2", flush=True)
    t = time.perf_counter()
    try:
        rmap = pmfc.regions(model, q, tau, device=device, max_regions=max_regions)
        c = rmap.coverage
        print(f"map: {len(rmap)} regions, {c.cells} cells walked, {c.lps} LPs, {time.perf_counter() - t:.2f} s "
              f"({c.hyperplanes} hyperplanes, {c.muscles_on_shared} muscles on shared ones)", flush=True)
    except TooManyRegionsError as e:
        print(f"map: beyond {max_regions} cells after {time.perf_counter() - t:.1f} s ({str(e)[:100]})", flush=True)
    g = np.linspace(0.0, 2.0, grid)
    results = {}
    for method in methods:
        t = time.perf_counter()
        try:
            res = pmfc.sweep(model, postures=q, tau=tau, targets={m0: g, m1: g}, device=device, progress=False,
                             method=method)
        except TooManyRegionsError as e:
            print(f"sweep(method={method!r}): map beyond its limit ({str(e)[:80]})", flush=True)
            continue
        dt = time.perf_counter() - t
        st = res.status.values.ravel()
        counts = {s: int((st == s).sum()) for s in ("feasible", "infeasible", "undecided") if (st == s).any()}
        a = res.attrs
        print(f"sweep(method={method!r}): {dt:.2f} s, {1e3 * dt / st.size:.3f} ms/point; {counts}; "
              f"map {a['n_map_regions']} regions / {a['n_map_cells']} cells; plans {a['n_plans']}, "
              f"proof nodes {a['n_proof_nodes']}", flush=True)
        results[method] = (res, dt / st.size)
    rng = np.random.default_rng(0)
    times, mism = [], 0
    for _ in range(sample):
        i, j = rng.integers(grid, size=2)
        t = time.perf_counter()
        p = pmfc.plan(model, q, tau, {m0: float(g[i]), m1: float(g[j])}, device=device)
        times.append(time.perf_counter() - t)
        for res, _ in results.values():
            sw = str(res.status.values[i, j])
            mism += (sw == "feasible") != p.feasible or sw == "undecided"
    times = np.array(times)
    print(f"single pmfc.plan at {sample} grid points: median {1e3 * np.median(times):.1f} ms, mean "
          f"{1e3 * times.mean():.1f} ms, max {1e3 * times.max():.0f} ms; verdicts differing from the sweeps: {mism}")
    for method, (_, per) in results.items():
        print(f"ratio single / sweep(method={method!r}) per point: {times.mean() / per:.3g}x by the mean, "
              f"{np.median(times) / per:.3g}x by the median", flush=True)


def proofs(n: int, max_regions: int) -> None:
    from bench_plan import problem, tasks

    model, device, taus, rng = problem()
    q = np.zeros(model.n_coordinates)
    print(f"\n== bench_plan.py's first {n} tasks: the search's verdict and time beside the map's", flush=True)
    for tau, targets in tasks(model, taus[:n], rng):
        t = time.perf_counter()
        p = pmfc.plan(model, q, tau, targets, device=device)
        ts = time.perf_counter() - t
        t = time.perf_counter()
        try:
            rmap = pmfc.regions(model, q, tau, device=device, max_regions=max_regions)
            mp = f"{len(rmap)} regions / {rmap.coverage.cells} cells in {time.perf_counter() - t:.2f} s"
        except TooManyRegionsError:
            mp = f"beyond {max_regions} cells after {time.perf_counter() - t:.1f} s"
        print(f"  search: {p.status:10s} {1e3 * ts:8.1f} ms   map: {mp}", flush=True)


def growth(seeds: int, max_regions: int) -> None:
    """Map sizes of the sweep case as muscles, joints and the device's strength change (median over seeds)."""
    print(f"\n== how the map grows (sweep case; median [min-max] over {seeds} seeds)", flush=True)
    rows = [(7, n, 120.0) for n in (10, 20, 50, 100)] + [(m, 50, 120.0) for m in (3, 5)] + [
        (7, 50, f) for f in (30.0, 60.0, 240.0)]
    for M, N, fm in rows:
        sizes, secs, over = [], [], 0
        for seed in range(seeds):
            model, q, tau, device, _ = sweep_case(seed, M, N, fm)
            t = time.perf_counter()
            try:
                sizes.append(len(pmfc.regions(model, q, tau, device=device, max_regions=max_regions)))
                secs.append(time.perf_counter() - t)
            except TooManyRegionsError:
                over += 1
        tail = f", {over} beyond {max_regions} cells" if over else ""
        if sizes:
            print(f"  {N:4d} muscles x {M} joints, 0-{fm:.0f} N: regions {int(np.median(sizes))} "
                  f"[{min(sizes)}-{max(sizes)}], {np.median(secs):.2f} s [{min(secs):.2f}-{max(secs):.2f}]{tail}",
                  flush=True)
        else:
            print(f"  {N:4d} muscles x {M} joints, 0-{fm:.0f} N: every map beyond {max_regions} cells", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--sample", type=int, default=40)
    ap.add_argument("--cases", default="sweep,bench_plan,upper_limb")
    ap.add_argument("--methods", default="auto,regions")
    ap.add_argument("--max-regions", type=int, default=MAX_REGIONS)
    ap.add_argument("--proofs", type=int, default=0)
    ap.add_argument("--growth", type=int, default=0, help="seeds of the growth table (0: none)")
    args = ap.parse_args()
    for name in args.cases.split(","):
        if name:
            run_case(name, args.grid, args.sample, args.methods.split(","), args.max_regions)
    if args.proofs:
        proofs(args.proofs, args.max_regions)
    if args.growth:
        growth(args.growth, args.max_regions)


if __name__ == "__main__":
    main()
