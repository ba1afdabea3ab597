"""The bundled upper_limb: accuracy against MuJoCo, comparison with OpenSim MoBL, the seed's scenarios.

Run:  python tests/benchmarks/report_upper_limb.py [--postures 300] [--opensim 0]

Prints

1. the moment-arm and gravity-torque errors of ``upper_limb`` against MuJoCo's MyoArm
   itself at random postures in the range of motion (needs ``mujoco`` and ``myo-sim``);
2. per degree of freedom, the difference between ``upper_limb``'s moment arms and the
   OpenSim MoBL reference (``../shared/models/MOBL_ARMS_fixed_41_moment_arms.json``,
   geometric ``moment_arms_ldot``) at the reference postures inside upper_limb's range
   of motion: median and 90th percentile of |difference| and the sign agreement, over
   the entries where either model's moment arm exceeds 2 mm; with ``--opensim N`` also
   at N random postures computed by OpenSim itself (needs ``opensim``);
3. the seed's scenarios on upper_limb (ideal device, and the bundled ding2008): verdict,
   target ratios reached, the largest changes of other muscles, the assist, beside what
   Ding et al. (2008) report.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

import pmfc

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("PMFC_SHARED", ROOT.parent / "shared")) / "models"

#: The posture of the paper's Fig. 6 on upper_limb [deg]: upper arm vertical (in the
#: flexion plane), elbow 90°, forearm pronated (palm down), wrist straight, a 19.8 N
#: dumbbell at the hand point; the seed's FCU case also with the forearm supinated.
SEED_POSTURE_DEG = {"elv_angle": 90.0, "shoulder_elv": 0.0, "shoulder_rot": 0.0, "elbow_flexion": 90.0,
                    "pro_sup": 90.0, "deviation": 0.0, "flexion": 0.0}
SUPINATED_DEG = {**SEED_POSTURE_DEG, "pro_sup": -90.0}
SEED_POSTURE_NOTE = (
    "Palm down, the wrist extensors (ECU among them) hold the hand and FCU is idle; palm up, "
    "the flexors (FCU among them) hold it and ECU is idle. With gravity alone no forearm or "
    "wrist posture loads both in Crowninshield's optimum, so a ratio of the idle one is "
    "undefined (pmfc raises TargetError): Table II runs palm down, the FCU case palm up too."
)
HAND_FORCE = (0.0, -19.8, 0.0)
#: The seed's scenarios: name -> (targets, the paper's verdict).
SCENARIOS = {
    "nominal": ({}, "(nominal forces)"),
    "BRA x0.5": ({"BRA": 0.5}, "feasible (Fig. 7)"),
    "BRA x0.5, BRD x0.5, FCU x1.3": ({"BRA": 0.5, "BRD": 0.5, "FCU": 1.3}, "feasible (Fig. 7)"),
    "A: BRA 1.0, BRD 1.0, ECU 0.5": ({"BRA": 1.0, "BRD": 1.0, "ECU": 0.5}, "feasible (Table II)"),
    "B: BRA 1.0, BRD 1.0, ECU 1.3": ({"BRA": 1.0, "BRD": 1.0, "ECU": 1.3}, "feasible (Table II)"),
    "C: BRA 0.5, BRD 0.5, ECU 1.0": ({"BRA": 0.5, "BRD": 0.5, "ECU": 1.0}, "feasible (Table II)"),
    "D: BRA 0.5, BRD 0.5, ECU 0.5": ({"BRA": 0.5, "BRD": 0.5, "ECU": 0.5}, "feasible (Table II)"),
    "E: BRA 0.5, BRD 0.5, ECU 1.3": ({"BRA": 0.5, "BRD": 0.5, "ECU": 1.3}, "feasible (Table II)"),
}


def seed_posture(model: pmfc.Model, deg: dict | None = None) -> np.ndarray:
    """The Fig. 6 posture (or ``deg``) in ``model.coordinates`` order [rad]."""
    deg = SEED_POSTURE_DEG if deg is None else deg
    return np.array([math.radians(deg[c]) for c in model.coordinates])


def accuracy_vs_mujoco(model: pmfc.Model, n: int) -> None:
    try:
        from pmfc.io import mujoco as mjio

        src = mjio.myo_sim_model("myoarm_r")
    except ImportError as e:
        print(f"1. accuracy vs MuJoCo: skipped ({e})")
        return
    ref = mjio.Reference(src, model)
    rng = np.random.default_rng(7)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    Q = lo + (hi - lo) * rng.random((n, model.n_coordinates))
    crosses = _crosses(model)
    err = np.abs(model.moment_arms(Q) - ref.moment_arms(Q)) * 1e3
    print(f"1. upper_limb vs MuJoCo's MyoArm at {n} random postures in the range of motion")
    print("   moment arms [mm] (entries of crossed coordinates): median / p90 / p99 / max / share within 1 mm")
    for i, c in enumerate(model.coordinates):
        e = err[:, i, crosses[i]]
        print(f"   {c:14s} {np.median(e):7.3f} {np.percentile(e, 90):7.3f} {np.percentile(e, 99):7.3f} "
              f"{e.max():7.2f}  {np.mean(e <= 1):.4f}")
    e = err[:, crosses]
    print(f"   {'all':14s} {np.median(e):7.3f} {np.percentile(e, 90):7.3f} {np.percentile(e, 99):7.3f} "
          f"{e.max():7.2f}  {np.mean(e <= 1):.4f}")
    worst = np.argsort(err.max(axis=(0, 1)))[::-1][:8]
    print("   worst muscles (max mm):", ", ".join(f"{model.muscles[j]} {err[:, :, j].max():.1f}" for j in worst))
    g = np.stack([model.skeleton.gravity_torque(q) for q in Q])
    eg = np.abs(g - ref.gravity_torques(Q))
    print(f"   gravity torques: max error {eg.max():.2e} N·m, median {np.median(eg):.1e} N·m")


def _crosses(model: pmfc.Model) -> np.ndarray:
    out = np.zeros((model.n_coordinates, model.n_muscles), bool)
    for j, p in enumerate(model.paths.polynomials):
        for c in p.coordinates:
            out[model.coordinate_index(c), j] = True
    return out


def _compare(model: pmfc.Model, Q: np.ndarray, want: np.ndarray, label: str, names: list[str]) -> None:
    idx = [names.index(m) for m in model.muscles]
    want = want[:, :, idx]
    got = model.moment_arms(Q)
    print(f"   {label}: {len(Q)} postures; entries where either |moment arm| > 2 mm")
    print(f"   {'DoF':14s} {'entries':>7s} {'median':>7s} {'p90':>7s} [mm]  sign agreement")
    for i, c in enumerate(model.coordinates):
        a, b = got[:, i], want[:, i]
        sel = (np.abs(a) > 2e-3) | (np.abs(b) > 2e-3)
        d = np.abs(a - b)[sel] * 1e3
        agree = np.mean(np.sign(a[sel]) == np.sign(b[sel])) if sel.any() else float("nan")
        print(f"   {c:14s} {sel.sum():7d} {np.median(d):7.2f} {np.percentile(d, 90):7.2f}       {agree:.2f}")


def compare_with_mobl(model: pmfc.Model, n_opensim: int) -> None:
    path = SHARED / "MOBL_ARMS_fixed_41_moment_arms.json"
    if not path.is_file():
        print(f"2. comparison with OpenSim MoBL: skipped (no {path})")
        return
    ref = json.loads(path.read_text())
    names = ref["muscle_names"]
    Q = np.array([p["q_independent"] for p in ref["postures"]])
    inside = np.all((Q >= model.ranges[:, 0] - 1e-9) & (Q <= model.ranges[:, 1] + 1e-9), axis=1)
    print("2. upper_limb (MyoArm) vs OpenSim MoBL-ARMS 4.1, geometric moment arms (moment_arms_ldot)")
    print(f"   reference postures inside upper_limb's range of motion: {inside.sum()} of {len(Q)} "
          "(wrist flexion is ±45° in the MyoArm, ±70° in MoBL)")
    want = np.array([p["moment_arms_ldot"] for p in ref["postures"]])
    _compare(model, Q[inside], want[inside], "reference postures", names)
    g = np.array([p["gravity_torque"] for p in ref["postures"]])[inside]
    mine = model.joint_torques(Q[inside])
    print("   gravity torques, |upper_limb - MoBL| [N·m] median per DoF:",
          dict(zip(model.coordinates, np.round(np.median(np.abs(mine - g), axis=0), 3).tolist(), strict=True)))
    if n_opensim > 0:
        try:
            import opensim as osim

            from pmfc.io import opensim as po
        except ImportError as e:
            print(f"   random postures with OpenSim: skipped ({e})")
            return
        m = osim.Model(str(SHARED / "MOBL_ARMS_fixed_41.osim"))
        free, _ = po._classify_coordinates(osim, m, "mobl")
        couplers = po._couplers(osim, m, "mobl", {c.name: (c.lower, c.upper) for c in free})
        state = m.initSystem()
        muscles = po._muscles(osim, m, "mobl")[0]
        sampler = po._Sampler(m, state, free, muscles, "ldot", couplers)
        lo = np.maximum(model.ranges[:, 0], sampler.lo)
        hi = np.minimum(model.ranges[:, 1], sampler.hi)
        Qr = lo + (hi - lo) * np.random.default_rng(3).random((n_opensim, 7))
        _, A = sampler.sample(Qr, list(range(7)), range(len(muscles)))
        _compare(model, Qr, A, "random postures in both ranges (OpenSim evaluated now)", [mu.name for mu in muscles])


def scenarios(model: pmfc.Model) -> None:
    print("3. the seed's scenarios on upper_limb: an ideal device at all 7 joints, and the bundled ding2008")
    print(f"   {SEED_POSTURE_NOTE}")
    devices = (("ideal device at all 7 joints", None),
               ("ding2008 (8 pneumatic muscles on upper_limb's segments)", pmfc.load_device("ding2008")))
    for label, deg in (("palm down", SEED_POSTURE_DEG), ("palm up", SUPINATED_DEG)):
        q = seed_posture(model, deg)
        tau = model.joint_torques(q, hand_force=HAND_FORCE)
        f0 = pmfc.estimate(model, q, tau).forces
        print(f"   {label}: posture {deg} (deg); task torque {np.round(tau, 2).tolist()} N·m")
        loaded = [(model.muscles[j], f0[j]) for j in np.argsort(-f0) if f0[j] > 0.5]
        print("   nominal forces [N]:", ", ".join(f"{m} {f:.1f}" for m, f in loaded))
        for device_label, device in devices:
            print(f"   {device_label}:")
            print("   | scenario | verdict (pmfc) | targets reached (ratio) | largest other changes | assist [N·m] "
                  "| paper |")
            print("   | --- | --- | --- | --- | --- | --- |")
            for name, (targets, paper) in SCENARIOS.items():
                if targets:
                    _scenario_row(model, q, tau, f0, name, targets, paper, device)


def _scenario_row(model: pmfc.Model, q: np.ndarray, tau: np.ndarray, f0: np.ndarray, name: str, targets: dict,
                  paper: str, device: pmfc.Device | None) -> None:
    try:
        p = pmfc.plan(model, q, tau, targets, device=device)
    except pmfc.targets.TargetError as e:
        print(f"   | {name} | undefined: {str(e).split(',')[0]} | | | | {paper} |")
        return
    if not p.feasible:
        why = "; ".join(r for r in p.reasons if "wanted" in r or "limits hit" in r)
        print(f"   | {name} | {p.status} | {why} | | | {paper} |")
        return
    ok = p.verify().ok
    reached = ", ".join(f"{m} {p.forces[model.muscle_index(m)] / f0[model.muscle_index(m)]:.3f}" for m in targets)
    other = [j for j in range(model.n_muscles)
             if model.muscles[j] not in targets and max(f0[j], p.forces[j]) > 1.0]
    change = sorted(other, key=lambda j: -abs(p.forces[j] - f0[j]))[:4]
    notes = ", ".join(f"{model.muscles[j]} {f0[j]:.0f}→{p.forces[j]:.0f} N" for j in change)
    assist = ", ".join(f"{c} {t:+.2f}" for c, t in zip(model.coordinates, p.tau_assist, strict=True) if abs(t) > 0.01)
    if device is not None:
        assist += "; actuators " + ", ".join(f"{a} {f:.1f} N" for a, f in zip(p.actuators, p.device_forces,
                                                                             strict=True) if f > 0.05)
    print(f"   | {name} | {p.status}{'' if ok else ' (re-solve check FAILED)'} | {reached} | {notes} | "
          f"{assist} | {paper} |")


def main(argv: list[str] | None = None) -> int:
    """Print the three parts of the report."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--postures", type=int, default=300, help="random postures for the MuJoCo comparison")
    parser.add_argument("--opensim", type=int, default=0, help="random postures evaluated by OpenSim (slow)")
    args = parser.parse_args(argv)
    model = pmfc.load_model("upper_limb")
    accuracy_vs_mujoco(model, args.postures)
    compare_with_mobl(model, args.opensim)
    scenarios(model)
    return 0


if __name__ == "__main__":
    sys.exit(main())
