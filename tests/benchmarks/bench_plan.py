"""Plans per second against the straightforward nested way, in one run.

Run:  python tests/benchmarks/bench_plan.py [--plans 50] [--nested 3] [--frames 500]

A random model of 50 muscles x 7 joints, 3 targets (ratios in [0.5, 1.5]) and a bounded
device of 8 pull-only actuators. pmfc.plan is timed on ``--plans`` random postures'
torques; the straightforward way -- an outer ``scipy.optimize.minimize`` (SLSQP) over
the actuator forces ``p`` with the targets as a penalty, calling a cvxpy Crowninshield
solve for ``tau_task - E p`` inside, as a user of the paper would write it -- on
``--nested`` of them (it is slow), extrapolated per plan. Both verdicts are reported:
the nested way finds no proof of infeasibility and may stop at a non-plan.

A second part times a trajectory: ``--frames`` task torques moving smoothly between two
random tasks with the same 3 targets, planned in one batched ``pmfc.plan`` call (nominal
states and re-solve checks batched, each frame warm-started from the previous one's
pattern), against a loop of single-posture calls. The bounded device's feasible single
plans are also planned in one batched call with a targets mapping per frame.
"""

from __future__ import annotations

import argparse
import time

import cvxpy as cp
import numpy as np
from scipy.optimize import minimize

import pmfc


def problem(seed: int = 0):
    rng = np.random.default_rng(seed)
    M, N, K = 7, 50, 8
    A = rng.normal(0.0, 0.03, (M, N)) * (rng.uniform(size=(M, N)) < 0.6)
    model = pmfc.Model.from_arrays(A, pcsa=rng.uniform(1e-4, 2e-3, N))
    E = rng.normal(0.0, 0.04, (M, K))
    device = pmfc.LinearDevice(E, 0.0, 60.0)
    taus = [(rng.uniform(0, 0.3, N) ** 2 * model.fmax) @ A.T for _ in range(200)]
    return model, device, taus, rng


def tasks(model, taus, rng):
    """``(tau, targets)`` of each task: 3 of its active muscles (nominal above 1e-3 fmax), ratios in [0.5, 1.5]."""
    jobs = []
    for t in taus:
        f0 = pmfc.estimate(model, np.zeros(model.n_coordinates), t).forces
        chosen = rng.choice(np.flatnonzero(f0 > 1e-3 * model.fmax), 3, replace=False)
        jobs.append((t, {model.muscles[j]: float(rng.uniform(0.5, 1.5)) for j in chosen}))
    return jobs


def nested(model, device, tau, targets):
    """Outer SLSQP over p, inner cvxpy Crowninshield (the straightforward way)."""
    A, fmax, pcsa = model.paths.A, model.fmax, model.pcsa
    f = cp.Variable(model.n_muscles)
    th = cp.Parameter(model.n_coordinates)
    inner = cp.Problem(cp.Minimize(cp.sum_squares(cp.multiply(1 / pcsa, f))), [A @ f == th, f >= 0, f <= fmax])
    idx = np.array([model.muscle_index(m) for m in targets])
    f0 = pmfc.estimate(model, np.zeros(model.n_coordinates), tau).forces
    want = np.array([targets[m] for m in targets]) * f0[idx]
    E = device.moment_arms

    def forces(p):
        th.value = tau - E @ p
        inner.solve()
        return f.value if f.value is not None else np.full(model.n_muscles, np.nan)

    def objective(p):
        fv = forces(p)
        if not np.all(np.isfinite(fv)):
            return 1e6
        return 1e3 * np.sum(((fv[idx] - want) / want) ** 2) + np.sum(((fv - f0) / fmax) ** 2)

    res = minimize(objective, np.zeros(E.shape[1]), method="SLSQP", bounds=[(0.0, 60.0)] * E.shape[1],
                   options={"maxiter": 50})
    fv = forces(res.x)
    return bool(np.all(np.abs(fv[idx] - want) <= 1e-6 * want))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", type=int, default=50)
    ap.add_argument("--nested", type=int, default=3)
    ap.add_argument("--max-nodes", type=int, default=50000, help="search limit per plan (boxes, then nodes)")
    ap.add_argument("--frames", type=int, default=500, help="frames of the trajectory part")
    args = ap.parse_args()
    model, device, taus, rng = problem()
    jobs = tasks(model, taus, rng)
    q = np.zeros(7)
    pmfc.plan(model, q, *jobs[0], device=device)  # warm up imports
    t_indep = None
    print(f"50 muscles x 7 joints, 3 targets ({args.plans} plans each)")
    for label, dev in (("ideal device", None), ("8 bounded actuators", device)):
        t0 = time.perf_counter()
        verdicts, nodes, times, boxes, margins = [], [], [], [], []
        for t, tg in jobs[: args.plans]:
            t1 = time.perf_counter()
            try:
                p = pmfc.plan(model, q, t, tg, device=dev, max_nodes=args.max_nodes)
                verdicts.append(p.status)
                nodes.append(p.certificate["nodes"])
                boxes.append(p.certificate.get("torque_boxes", 0))
                margins.append(p.certificate.get("torque_margins"))
            except RuntimeError:  # the search limit: no verdict
                verdicts.append("no verdict (node limit)")
                nodes.append(args.max_nodes)
                boxes.append(args.max_nodes)
                margins.append(None)
            times.append(time.perf_counter() - t1)
        t_pmfc = (time.perf_counter() - t0) / args.plans
        print(f"  pmfc.plan, {label}: {t_pmfc * 1e3:9.2f} ms/plan {1 / t_pmfc:9.1f} plans/s; pattern nodes median "
              f"{int(np.median(nodes))}, max {max(nodes)}; verdicts: "
              + ", ".join(f"{v} {verdicts.count(v)}" for v in sorted(set(verdicts))))
        for v in sorted(set(verdicts)):
            tv = np.array([x for x, w in zip(times, verdicts, strict=True) if w == v]) * 1e3
            bv = [b for b, w in zip(boxes, verdicts, strict=True) if w == v]
            print(f"    {v}: median {np.median(tv):.2f} ms, max {tv.max():.1f} ms; torque-search boxes max {max(bv)}")
            mv = np.array([mg for mg, w in zip(margins, verdicts, strict=True) if w == v and mg is not None])
            if v == "infeasible" and len(mv):  # how near the proofs' problems came to a plan
                print(f"      gap relative to its scale: root bound median {np.median(mv[:, 0]):.2g}, least gap met "
                      f"median {np.median(mv[:, 1]):.2g} (range {mv[:, 1].min():.2g} to {mv[:, 1].max():.2g})")
        ok_times = [x for x, w in zip(times, verdicts, strict=True) if w == "feasible"]
        t_feasible = float(np.mean(ok_times)) if ok_times else float("nan")
        if label.startswith("8 bounded"):
            t_indep = independent(model, dev, jobs[: args.plans], verdicts, t_feasible, args.max_nodes)
    t0 = time.perf_counter()
    nested_ok = [nested(model, device, t, tg) for t, tg in jobs[: args.nested]]
    t_nested = (time.perf_counter() - t0) / args.nested
    print(f"  nested SLSQP + cvxpy, bounded device: {t_nested * 1e3:9.1f} ms/plan ({args.nested} plans); "
          f"targets met: {sum(nested_ok)} of {len(nested_ok)}")
    print(f"  ratio (last pmfc row, all verdicts): pmfc is {t_nested / t_pmfc:.2f}x the nested way's speed; "
          f"feasible plans alone {t_nested / t_feasible:.0f}x (the nested way proves nothing infeasible)")
    if t_indep is not None:
        print(f"  the feasible ones in one call: {t_nested / t_indep:.0f}x the nested way")
    trajectory(model, device, taus, args.frames, args.max_nodes, t_nested)


def independent(model, device, jobs, verdicts, t_single, max_nodes):
    """The same independent plans (each its own task and targets) in one batched call, feasible ones alone."""
    ok = [j for j, v in zip(jobs, verdicts, strict=True) if v == "feasible"]
    if not ok:
        return
    Tau = np.array([t for t, _ in ok])
    Q = np.zeros((len(ok), model.n_coordinates))
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        pmfc.plan(model, Q, Tau, [tg for _, tg in ok], device=device, max_nodes=max_nodes)
        best = min(best, (time.perf_counter() - t0) / len(ok))
    print(f"    the {len(ok)} feasible ones in one call (targets per frame, best of 3): {best * 1e3:.2f} ms/plan "
          f"{1 / best:.0f} plans/s; {t_single / best:.1f}x their single calls (mean)")
    # The single calls again, each the best of 3 in a row (the figure above times each once,
    # after proofs that leave the caches cold, and swings with the machine's load).
    warm = []
    for t, tg in ok:
        runs = []
        for _ in range(3):
            t0 = time.perf_counter()
            pmfc.plan(model, np.zeros(model.n_coordinates), t, tg, device=device, max_nodes=max_nodes)
            runs.append(time.perf_counter() - t0)
        warm.append(min(runs))
    print(f"    the same single calls, each best of 3 in a row: median {np.median(warm) * 1e3:.2f} ms, mean "
          f"{np.mean(warm) * 1e3:.2f} ms ({1 / np.mean(warm):.0f} plans/s)")
    return best


def trajectory_case(model, taus, T):
    """``(Q, Tau, targets)``: T task torques from the first task to the second, 3 muscles active throughout."""
    s = np.linspace(0.0, 1.0, T)[:, None]
    Tau = (1 - s) * taus[0] + s * taus[1]
    Q = np.zeros((T, model.n_coordinates))
    f0 = pmfc.estimate(model, Q, Tau).forces
    active = np.flatnonzero(np.all(f0 > 1e-3 * model.fmax, axis=0))
    return Q, Tau, {model.muscles[j]: r for j, r in zip(active[:3], (0.9, 1.1, 0.95), strict=True)}


def trajectory(model, device, taus, T, max_nodes, t_nested):
    """One batched plan call over a smooth trajectory of task torques, same targets throughout."""
    Q, Tau, targets = trajectory_case(model, taus, T)
    print(f"trajectory of {T} frames, targets {targets}")
    for label, dev in (("ideal device", None), ("8 bounded actuators", device)):
        t0 = time.perf_counter()
        try:
            plans = pmfc.plan(model, Q, Tau, targets, device=dev, max_nodes=max_nodes)
        except RuntimeError as e:
            print(f"  batch, {label}: no verdict for some frame ({e}) after {time.perf_counter() - t0:.1f} s")
            continue
        t_batch = (time.perf_counter() - t0) / T
        n = min(T, 100)
        t0 = time.perf_counter()
        for t in range(n):
            pmfc.plan(model, Q[t], Tau[t], targets, device=dev, max_nodes=max_nodes)
        t_loop = (time.perf_counter() - t0) / n
        st = [p.status for p in plans]
        print(f"  batch, {label}: {t_batch * 1e3:7.3f} ms/frame {1 / t_batch:8.1f} plans/s; single-posture loop "
              f"{t_loop * 1e3:7.3f} ms/plan (first {n} frames): {t_loop / t_batch:.1f}x; nested way "
              f"{t_nested / t_batch:.0f}x; verdicts " + ", ".join(f"{v} {st.count(v)}" for v in sorted(set(st))))
        ok = np.flatnonzero([p.feasible for p in plans])
        if 0 < len(ok) < T:  # the feasible frames alone, batched: the throughput of plans proper
            t0 = time.perf_counter()
            pmfc.plan(model, Q[ok], Tau[ok], targets, device=dev, max_nodes=max_nodes)
            t_ok = (time.perf_counter() - t0) / len(ok)
            print(f"    the {len(ok)} feasible frames alone: {t_ok * 1e3:7.3f} ms/frame {1 / t_ok:8.1f} plans/s; "
                  f"nested way {t_nested / t_ok:.0f}x; the infeasible ones (proofs) "
                  f"{(t_batch * T - t_ok * len(ok)) / (T - len(ok)) * 1e3:.0f} ms/frame")


if __name__ == "__main__":
    main()
