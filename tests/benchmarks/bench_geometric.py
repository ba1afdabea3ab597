"""Moment arms and lengths of upper_limb (16 geometric muscles), per call.

Run:  PYTHONPATH=. python tests/benchmarks/bench_geometric.py [--calls 50] [--frames 300]

Prints the median time of ``moment_arms`` and ``muscle_lengths`` for one random posture
(over ``--calls`` calls) and for ``--frames`` postures (over 5 calls), and the same for
``Skeleton.body_frames`` and the batched geometric evaluation
(``SpatialTendons.evaluate``) on their own. Postures are uniform in the model's ranges
(seed 0). To compare with another checkout, run it with that checkout on ``PYTHONPATH``.

Beside it, the straightforward alternative: MuJoCo itself computing the same moment
arms (``pmfc.io.mujoco.Reference.moment_arms``: the MyoArm's kinematics, tendons and
actuator moments per posture, projected onto the 7 coordinates), with the ratio; it
needs the ``myo-sim`` extra and is left out without it.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import pmfc
from pmfc.paths import MuscleGeometric, PolynomialPaths
from pmfc.wrapping import SpatialTendons


def median_ms(f: Callable[[], object], n: int) -> float:
    """Median wall time of ``n`` calls of ``f`` [ms], after one warm-up call."""
    f()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e3


def main() -> None:
    """Parse the options, time, print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=50)
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args()
    model = pmfc.load_model("upper_limb")
    rng = np.random.default_rng(0)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    paths = model.paths
    assert isinstance(paths, PolynomialPaths)
    geo = [p for p in paths.polynomials if isinstance(p, MuscleGeometric)]
    bodies = sorted(set().union(*(g.bodies() for g in geo)))
    tendons = SpatialTendons([(g.sites, g.wraps) for g in geo])
    try:
        from pmfc.io import mujoco as pm

        reference = pm.Reference(pm.myo_sim_model("myoarm_r"), model)
    except ImportError:
        reference = None
    for T, n in ((1, args.calls), (args.frames, 5)):
        Q = lo + (hi - lo) * rng.random((T, len(lo)))
        frames = model.skeleton.body_frames(Q, bodies)
        t_arms = median_ms(lambda Q=Q: model.moment_arms(Q), n)
        print(f"{T} postures (median of {n} calls): "
              f"moment_arms {t_arms:.3f} ms, "
              f"muscle_lengths {median_ms(lambda Q=Q: model.muscle_lengths(Q), n):.3f} ms, "
              f"body_frames {median_ms(lambda Q=Q: model.skeleton.body_frames(Q, bodies), n):.3f} ms, "
              f"geometric paths with Jacobians {median_ms(lambda frames=frames: tendons.evaluate(frames), n):.3f} ms")
        if reference is not None:
            t_mj = median_ms(lambda Q=Q: reference.moment_arms(Q), n)
            print(f"  MuJoCo's own moment arms (Reference.moment_arms): {t_mj:.3f} ms; "
                  f"pmfc is {t_mj / t_arms:.2f}x its speed")


if __name__ == "__main__":
    main()
