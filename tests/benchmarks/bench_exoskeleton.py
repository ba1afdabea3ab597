"""The Ali & Tokhi controllers and the worn exoskeleton (issue 25), timed beside the alternatives.

Run:  python tests/benchmarks/bench_exoskeleton.py [--points 200] [--hold 2.0]

* The fuzzy PD's control surface: ``pmfc.control.FuzzyPD.surface`` against
  scikit-fuzzy's control system (``skfuzzy.control.ControlSystemSimulation``, the
  straightforward library route) on the same Gaussian sets and Table II's rules, per
  evaluation, and their largest difference on inputs on the universe's grid (where both
  evaluate the same piecewise-linear memberships). Needs scikit-fuzzy (test extra).
* ``pmfc.experiments.alitokhi``: seconds per run with each controller (9 s simulated).
* The worn exoskeleton on upper_limb at the seed posture (BRA x0.5, DELT1 x0.7): the plan,
  and ``pmfc.check`` holding it for ``--hold`` seconds with each controller, with the
  drift and the linearisation error of the muscle torque.

Speeds are machine-dependent: report ratios from one run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pmfc
import pmfc.experiments as ex
from pmfc.control import ALI_TOKHI_RULES, FUZZY_LABELS, FUZZY_SIGMA, FuzzyPD


def fuzzy_surface(points: int) -> None:
    try:
        import skfuzzy as fuzz
        from skfuzzy import control as ctrl
    except ImportError:
        print("scikit-fuzzy is not installed (pip install 'pmfc[test]'): surface comparison skipped")
        return
    U = np.linspace(-1, 1, 201)
    e, de = ctrl.Antecedent(U, "e"), ctrl.Antecedent(U, "de")
    u = ctrl.Consequent(U, "u", defuzzify_method="centroid")
    for var in (e, de, u):
        for k, lab in enumerate(FUZZY_LABELS):
            var[lab] = fuzz.gaussmf(var.universe, -1 + 0.5 * k, FUZZY_SIGMA)
    rules = [ctrl.Rule(e[FUZZY_LABELS[a]] & de[FUZZY_LABELS[b]], u[FUZZY_LABELS[ALI_TOKHI_RULES[a, b] + 2]])
             for a in range(5) for b in range(5)]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))
    pts = U[np.random.default_rng(0).integers(0, 201, (points, 2))]
    f = FuzzyPD([1.0], [1.0], [1.0])
    t0 = time.perf_counter()
    ref = []
    for x, y in pts:
        sim.input["e"], sim.input["de"] = x, y
        sim.compute()
        ref.append(sim.output["u"])
    t_sk = (time.perf_counter() - t0) / points
    t0 = time.perf_counter()
    for x, y in pts:  # one point per call, as a simulation asks
        f.surface(x, y)
    t_one = (time.perf_counter() - t0) / points
    t0 = time.perf_counter()
    got = f.surface(pts[:, 0], pts[:, 1])
    t_batch = (time.perf_counter() - t0) / points
    print(f"fuzzy surface, {points} points on the universe's grid:")
    print(f"  scikit-fuzzy ControlSystemSimulation  {1e6 * t_sk:10.1f} µs/point")
    print(f"  pmfc FuzzyPD.surface, one per call    {1e6 * t_one:10.1f} µs/point   ({t_sk / t_one:,.0f}x faster)")
    print(f"  pmfc FuzzyPD.surface, batched         {1e6 * t_batch:10.1f} µs/point   ({t_sk / t_batch:,.0f}x faster)")
    print(f"  largest difference {np.abs(got - np.array(ref)).max():.2e}")


def experiment() -> None:
    print("pmfc.experiments.alitokhi (9 s simulated, Table I's arm on alitokhi4):")
    for c in ("pid", "fuzzy"):
        t0 = time.perf_counter()
        r = ex.alitokhi(c)
        print(f"  {c:<6} {time.perf_counter() - t0:6.2f} s   RMSE J1 {np.degrees(r.metrics.rmse[0]):.4g}°, "
              f"J4 {np.degrees(r.metrics.rmse[3]):.4g}°")


def worn(hold: float) -> None:
    ul = pmfc.load_model("upper_limb")
    w = pmfc.load_orthosis("alitokhi4").attach(ul)
    seed = np.radians([90, 0, 0, 90, 90, 0, 0])
    tau = ul.joint_torques(seed, hand_force=(0, -19.8, 0))
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        p = pmfc.plan(ul, seed, tau, {"BRA": 0.5, "DELT1": 0.7}, device=w)
        times.append(time.perf_counter() - t0)
    print(f"worn alitokhi4 on upper_limb, seed posture, BRA x0.5 + DELT1 x0.7: {p.status}, plan median "
          f"{1e3 * statistics.median(times):.1f} ms")
    for c in ("pid", "fuzzy"):
        t0 = time.perf_counter()
        chk = pmfc.check(p, orthosis=w, duration=hold, controller=c)
        verdict = "passed" if chk.ok else "FAILED"
        print(f"  check {c:<6} {hold:g} s held: {verdict} in {time.perf_counter() - t0:.2f} s, "
              f"drift {chk.drift.max():.2g} rad, linearisation error {chk.simulation.muscle_torque_error:.2g} N·m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200, help="surface evaluations per method (default 200)")
    ap.add_argument("--hold", type=float, default=2.0, help="seconds each check holds the plan (default 2)")
    a = ap.parse_args()
    fuzzy_surface(a.points)
    experiment()
    worn(a.hold)


if __name__ == "__main__":
    main()
