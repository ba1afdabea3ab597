"""Accuracy of the bundled arm26 against the OpenSim reference data in ../shared.

Run:  python tests/benchmarks/report_arm26.py

Prints the distribution of moment-arm errors against OpenSim's geometric moment arms
(``moment_arms_ldot``) at the 20 reference postures, per coordinate and muscle, the
gravity-torque and hand-load torque errors, and pmfc's forces against OpenSim
StaticOptimization (its own arm26 end to end, and with OpenSim's moment arms and torques).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import pmfc

SHARED = Path(__file__).resolve().parents[3] / "shared" / "models"


def main() -> int:
    if not SHARED.is_dir():
        print(f"reference data not found at {SHARED}", file=sys.stderr)
        return 1
    model = pmfc.load_model("arm26")
    ref = json.loads((SHARED / "arm26_moment_arms.json").read_text())
    Q = np.array([p["q_independent"] for p in ref["postures"]])
    err = np.abs(model.moment_arms(Q) - np.array([p["moment_arms_ldot"] for p in ref["postures"]])) * 1e3
    print("moment arms vs OpenSim ldot at 20 postures [mm]: max / median / p90")
    for i, c in enumerate(model.coordinates):
        for j, m in enumerate(model.muscles):
            e = err[:, i, j]
            print(f"  {c:16s} {m:9s} {e.max():7.3f} {np.median(e):7.3f} {np.percentile(e, 90):7.3f}")
    print(f"  all entries: max {err.max():.3f}, median {np.median(err):.4f}, p90 {np.percentile(err, 90):.3f}")
    Lerr = np.abs(model.muscle_lengths(Q) - np.array([p["mt_lengths"] for p in ref["postures"]])) * 1e3
    print("lengths vs OpenSim [mm], max per muscle:", dict(zip(model.muscles, Lerr.max(0).round(3).tolist(),
                                                               strict=True)))
    g = np.abs(model.joint_torques(Q) - np.array([p["gravity_torque"] for p in ref["postures"]]))
    print(f"gravity torque error [N·m]: max {g.max():.2e}, median {np.median(g):.2e}")
    anchor = json.loads((SHARED / "arm26_static_optimization_anchor.json").read_text())["cases"]
    sp = anchor["load_pathact_lb0__static_100"]["static_posture"]
    q = np.radians(sp["q_deg"])
    tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
    est = pmfc.estimate(model, q, tau)
    print(f"hand load 19.8 N at shoulder 0, elbow 90°: torque error {np.abs(tau - sp['tau_analytic']).max():.1e} "
          f"N·m; forces vs SO max {np.abs(est.forces - sp['so_force']).max():.3f} N")
    for case in ("noload_pathact_lb0__static_100", "load_pathact_lb0__static_100"):
        c = anchor[case]["static_posture"]
        e = pmfc.estimate_from_arrays(np.array(c["moment_arms"]), np.array(c["tau_analytic"]),
                                      pcsa=np.array(anchor[case]["Fmax"]) / pmfc.SPECIFIC_TENSION)
        print(f"{case}, OpenSim's A and tau: forces vs SO max {np.abs(e.forces - c['so_force']).max():.2e} N")
    for case in ("noload_pathact_lb0__sweep_1000", "load_pathact_lb0__sweep_1000"):
        pf = anchor[case]["per_frame"]
        e = pmfc.estimate_from_arrays(np.array(pf["moment_arms"]), np.array(pf["tau_analytic"]),
                                      pcsa=np.array(anchor[case]["Fmax"]) / pmfc.SPECIFIC_TENSION)
        d = np.abs(e.forces - np.array(pf["so_force"])).max(axis=1)
        print(f"{case}, OpenSim's A and tau: forces vs SO max {d.max():.4f} N, median {np.median(d):.1e} N, "
              f"frames > 0.05 N: {np.flatnonzero(d > 0.05).tolist()}")
        q, qd, qdd = (np.radians(pf[k]) for k in ("q_deg", "qdot_deg_s", "qddot_deg_s2"))
        e2 = pmfc.estimate(model, q, model.joint_torques(q, qd, qdd,
                                                       hand_force=[0, -19.8, 0] if case.startswith("load") else None))
        d2 = np.abs(e2.forces - np.array(pf["so_force"])).max(axis=1)
        print(f"{case}, pmfc's own arm26 end to end: forces vs SO max {d2.max():.3f} N, median {np.median(d2):.3f} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
