"""Single-plan time of this checkout against an earlier revision, interleaved in one process.

    python tests/benchmarks/ab_plan.py REV [--device bounded|ideal] [--verdict feasible|infeasible]
                                           [--plans 20] [--rounds 9] [--frames START:STOP]

``bench_plan.py``'s model, tasks and targets; the plans among the first ``--plans`` tasks
with the chosen verdict (``infeasible``: the proofs) are each timed ``--rounds`` times,
this checkout's ``pmfc`` and the revision's (``git archive REV pmfc``, imported as
``pmfc_rev``) one right after the other, so that the machine's load, which on a shared VM
can swing by 1.7x between two runs of ``bench_plan.py``, hits both alike. Prints each
side's median and mean of the per-plan best times (plans/s on the mean), the median and
range of the per-plan ratios, and where the two sides' search statistics (pattern nodes,
torque-search boxes) differ.

With ``--frames START:STOP`` it times instead one batched ``pmfc.plan`` call over those
frames of ``bench_plan.py``'s 200-frame trajectory (same targets throughout; played
backwards where START > STOP), each side ``--rounds`` times, alternating, and prints the
best times, the verdicts and the torque-search boxes examined and replayed.
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys
import tarfile
import tempfile
import time
import types

import numpy as np

import pmfc

HERE = pathlib.Path(__file__).resolve().parent


def revision_package(rev: str, where: pathlib.Path) -> types.ModuleType:
    """The ``pmfc`` package of git revision ``rev``, unpacked below ``where`` and imported as ``pmfc_rev``."""
    root = HERE.parent.parent
    archive = subprocess.run(["git", "-C", str(root), "archive", rev, "pmfc"], check=True, capture_output=True).stdout
    tar = where / "pmfc.tar"
    tar.write_bytes(archive)
    with tarfile.open(tar) as t:
        t.extractall(where, filter="data")
    (where / "pmfc").rename(where / "pmfc_rev")  # its own imports are relative
    sys.path.insert(0, str(where))
    import pmfc_rev  # noqa: PLC0415

    return pmfc_rev


def bench_module(package: str) -> types.ModuleType:
    """``bench_plan.py`` with ``pmfc`` replaced by ``package`` (its model and tasks from that package)."""
    src = (HERE / "bench_plan.py").read_text().replace("import pmfc\n", f"import {package} as pmfc\n")
    mod = types.ModuleType(f"bench_plan_{package}")
    exec(compile(src, f"bench_plan ({package})", "exec"), mod.__dict__)  # noqa: S102
    return mod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="git revision to compare with (e.g. a commit hash)")
    ap.add_argument("--device", choices=("bounded", "ideal"), default="bounded")
    ap.add_argument("--verdict", choices=("feasible", "infeasible"), default="feasible")
    ap.add_argument("--plans", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--frames", help="START:STOP of bench_plan.py's 200-frame trajectory, batched (see above)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = revision_package(args.rev, pathlib.Path(tmp))
        sides, problems = {}, {}
        for name, package in (("this checkout", "pmfc"), (args.rev, "pmfc_rev")):
            problems[name] = bench_module(package).problem()  # (model, device, taus, rng)
            model_, device_ = problems[name][:2]
            sides[name] = (sys.modules[package], model_, device_ if args.device == "bounded" else None)
        if args.frames:
            start, stop = (int(v) for v in args.frames.split(":"))
            trajectory(sides, problems, slice(start, stop, 1 if start < stop else -1), args.rounds, args.rev)
            return
        model, device, taus, rng = problems["this checkout"]
        device = device if args.device == "bounded" else None
        q = np.zeros(model.n_coordinates)
        jobs = bench_module("pmfc").tasks(model, taus[: args.plans], rng)  # bench_plan.py's (the same rng draws)
        chosen = [(t, tg) for t, tg in jobs if pmfc.plan(model, q, t, tg, device=device).status == args.verdict]
        times = {name: np.full((args.rounds, len(chosen)), np.inf) for name in sides}
        work: dict[str, list[tuple[int, int]]] = {name: [] for name in sides}
        order = list(sides)
        for r in range(args.rounds):
            for k, (t, tg) in enumerate(chosen):
                for name in order if r % 2 else order[::-1]:
                    pk, m, d = sides[name]
                    t0 = time.perf_counter()
                    p = pk.plan(m, q, t, tg, device=d)
                    times[name][r, k] = time.perf_counter() - t0
                    if r == 0:
                        work[name].append((p.certificate["nodes"], p.certificate.get("torque_boxes", 0)))
        print(f"{len(chosen)} {args.verdict} plans of {len(jobs)} ({args.device} device), best of {args.rounds} "
              f"each; {old.__name__} from {args.rev}")
        best = {name: v.min(axis=0) for name, v in times.items()}
        for name, b in best.items():
            print(f"  {name}: median {np.median(b) * 1e3:.3f} ms, mean {b.mean() * 1e3:.3f} ms "
                  f"({1 / b.mean():.0f} plans/s)")
        ratio = best["this checkout"] / best[args.rev]
        print(f"  this checkout / {args.rev} per plan: median {np.median(ratio):.3f}, "
              f"range {ratio.min():.2f}-{ratio.max():.2f}; total {best['this checkout'].sum() * 1e3:.1f} ms "
              f"vs {best[args.rev].sum() * 1e3:.1f} ms ({best['this checkout'].sum() / best[args.rev].sum():.3f})")
        differ = [(k, a, b) for k, (a, b) in enumerate(zip(work["this checkout"], work[args.rev], strict=True))
                  if a != b]
        print(f"  search statistics (nodes, boxes) differ in {len(differ)} of {len(chosen)} plans"
              + "".join(f"; plan {k}: {a} vs {b}" for k, a, b in differ[:5]))


def trajectory(sides: dict, problems: dict, frames: slice, rounds: int, rev: str) -> None:
    """One batched plan over ``frames`` of bench_plan.py's trajectory, each side in turn (see the docstring)."""
    model, _, taus, _ = problems["this checkout"]
    Q_all, Tau_all, targets = bench_module("pmfc").trajectory_case(model, taus, 200)  # bench_plan.py's trajectory
    Q, Tau = Q_all[frames], Tau_all[frames]
    best = dict.fromkeys(sides, np.inf)
    order = list(sides)
    for r in range(rounds):
        for name in order if r % 2 else order[::-1]:
            pk, m, d = sides[name]
            t0 = time.perf_counter()
            plans = pk.plan(m, Q, Tau, targets, device=d)
            best[name] = min(best[name], time.perf_counter() - t0)
            if r == 0:
                st = [p.status for p in plans]
                print(f"  {name}: " + ", ".join(f"{v} {st.count(v)}" for v in sorted(set(st)))
                      + f"; torque-search boxes {sum(p.certificate.get('torque_boxes', 0) for p in plans)}, "
                      f"replayed {sum(p.certificate.get('torque_replayed', 0) for p in plans)}")
    print(f"frames {frames.start}:{frames.stop} of the trajectory ({len(Tau)}), one batched call, best of {rounds}: "
          + ", ".join(f"{name} {b:.2f} s" for name, b in best.items())
          + f"; this checkout / {rev} {best['this checkout'] / best[rev]:.3f}")


if __name__ == "__main__":
    main()
