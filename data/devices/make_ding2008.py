"""Make ``ding2008.json``: eight pneumatic muscles over the elbow and the forearm/wrist.

Run from the repository root: ``python data/devices/make_ding2008.py``.

"In spirit" of the device of Ding, Ueda & Ogasawara (2008, Fig. 3): 8 actuators
acting on 4 DoF of the right arm -- elbow flexion and the three forearm/wrist DoF --
attached to cuffs on the upper arm, the forearm and the hand. The paper gives no
coordinates, so the layout is pmfc's own:

* elbow: a flexor and an extensor, upper-arm cuff to forearm cuff (as ``orthosis4``);
* forearm: a pronator and a supinator, each from the ulnar cuff near the elbow,
  winding a quarter turn to the distal radius (a line that skews around the forearm's
  long axis turns the radius about it);
* wrist: four actuators from the distal forearm cuff to the back of the hand at the
  palmar-radial, palmar-ulnar, dorsal-radial and dorsal-ulnar corners (each makes a
  flexion/extension and a deviation moment; the four together span both).

Until the full upper-limb model lands the device carries its own kinematic frame (the
``skeleton`` block): humerus fixed, ulna on ``elbow_flexion`` (+z, flexion), radius on
``pro_sup`` (+y, the forearm's long axis pointing proximally: positive is pronation
for a right arm in the anatomical position), ``proximal_row`` on ``deviation`` (+x:
positive is ulnar deviation) and the hand on ``flexion`` (+z: positive is palmar
flexion); the names follow MoBL-ARMS, whose signs the upper-limb issue will reconcile.
Segment lengths: forearm 0.25 m, wrist to the hand cuff 0.08 m (a 50th-percentile arm).
The frame is x anterior (palm side in the anatomical position), y up, z lateral (radial).

Free lengths as for ``orthosis4``: slack at 0 Pa at the longest and 60 N at 0.4 MPa at
the shortest length over the working range (elbow 20-110°, pronation/supination and
flexion/extension ±30°, deviation ±15°).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pmfc.device import PAM_DEFAULTS, Device, PneumaticMuscle
from pmfc.io.devicefile import device_from_dict, write_device

HERE = Path(__file__).resolve().parent
WORKING_RANGE_DEG = {"elbow_flexion": (20.0, 110.0), "pro_sup": (-30.0, 30.0),
                     "deviation": (-15.0, 15.0), "flexion": (-30.0, 30.0)}
FOREARM, HAND = 0.25, 0.08


def body(name: str, parent: str, coordinate: str | None, axis: list[float], translation: list[float]) -> dict:
    """A massless body of the device's kinematic frame (pmfc-model skeleton format)."""
    return {"name": name, "parent": parent, "joint": "revolute" if coordinate else "fixed",
            **({"coordinate": coordinate, "axis": axis} if coordinate else {}),
            "translation": translation, "mass": 0.0, "com": [0.0, 0.0, 0.0],
            "inertia": np.zeros((3, 3)).tolist()}


SKELETON = {
    "coordinates": [{"name": c, "range": np.deg2rad(r).round(6).tolist()} for c, r in WORKING_RANGE_DEG.items()],
    "bodies": [
        body("humerus", "ground", None, [0, 0, 1], [0.0, 0.0, 0.0]),
        body("ulna", "humerus", "elbow_flexion", [0, 0, 1], [0.0, -0.29, 0.0]),
        body("radius", "ulna", "pro_sup", [0, 1, 0], [0.0, 0.0, 0.0]),
        body("proximal_row", "radius", "deviation", [1, 0, 0], [0.0, -FOREARM, 0.0]),
        body("hand", "proximal_row", "flexion", [0, 0, 1], [0.0, 0.0, 0.0]),
    ],
}


def layout() -> list[tuple[str, tuple[str, ...], list[list[float]]]]:
    """Actuator name, bodies and path points (each in its body's frame [m])."""
    w = -FOREARM  # the wrist, in the radius frame
    return [
        ("elbow_flexor", ("humerus", "ulna"), [[0.025, -0.09, 0.0], [0.025, -0.035, 0.0]]),
        ("elbow_extensor", ("humerus", "ulna"), [[-0.045, -0.09, 0.0], [-0.03, 0.03, 0.0]]),
        ("pronator", ("ulna", "radius"), [[0.0, -0.10, -0.045], [0.045, w + 0.06, 0.0]]),
        ("supinator", ("ulna", "radius"), [[0.0, -0.10, 0.045], [0.045, w + 0.06, 0.0]]),
        ("wrist_palmar_radial", ("radius", "hand"), [[0.035, w + 0.10, 0.03], [0.03, -HAND, 0.02]]),
        ("wrist_palmar_ulnar", ("radius", "hand"), [[0.035, w + 0.10, -0.03], [0.03, -HAND, -0.02]]),
        ("wrist_dorsal_radial", ("radius", "hand"), [[-0.035, w + 0.10, 0.03], [-0.03, -HAND, 0.02]]),
        ("wrist_dorsal_ulnar", ("radius", "hand"), [[-0.035, w + 0.10, -0.03], [-0.03, -HAND, -0.02]]),
    ]


def build() -> tuple[Device, dict]:
    """The device, free lengths fitted over the working range, and a summary."""
    doc = {"format": "pmfc-device", "version": 1, "name": "ding2008", "skeleton": SKELETON,
           "actuators": [{"name": n, "path": [{"body": b, "point": p} for b, p in zip(bs, ps, strict=True)],
                          "free_length": [1.0, 0.5]} for n, bs, ps in layout()]}
    probe = device_from_dict(doc)
    axes = [np.linspace(*np.deg2rad(r), 9) for r in WORKING_RANGE_DEG.values()]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(4, -1).T
    L = probe.lengths(grid)
    stretch = PAM_DEFAULTS["force_max"] / PAM_DEFAULTS["stiffness"]
    free = np.c_[np.ceil(L.max(axis=0) * 1e6), np.floor((L.min(axis=0) - stretch) * 1e6)] / 1e6
    device = Device([PneumaticMuscle(a.name, a.bodies, a.points, tuple(f)) for a, f in
                     zip(probe.pams, free, strict=True)], probe.skeleton, name="ding2008",
                    description="Eight 20 mm pneumatic muscles over the elbow, pronation/supination and the "
                                "wrist, in the spirit of Ding, Ueda & Ogasawara (2008); layout by pmfc.")
    E = probe.moment_arms(grid)
    info = {"contraction": ((free[:, 0] - free[:, 1]) / free[:, 0]).round(3).tolist(),
            "moment_arm_range_m": {a: [E[:, :, k].min(axis=0).round(4).tolist(),
                                       E[:, :, k].max(axis=0).round(4).tolist()]
                                   for k, a in enumerate(probe.actuators)}}
    return device, info


def main() -> None:
    """Write ``ding2008.json`` and print the moment-arm ranges."""
    device, info = build()
    write_device(
        device, HERE / "ding2008.json", skeleton=SKELETON,
        working_range={c: np.deg2rad(r).round(6).tolist() for c, r in WORKING_RANGE_DEG.items()},
        provenance=(
            "pmfc's own layout, made by data/devices/make_ding2008.py (see its docstring), in the spirit of "
            "Ding, Ueda & Ogasawara (2008), Fig. 3: 8 actuators on the elbow and 3 forearm/wrist DoF. "
            "Actuator constants from the paper: 20 mm, 0-0.4 MPa, 0-60 N, eta = 6250 N/m. "
            f"Contraction (l_0 - l_P)/l_0 = {info['contraction']}."),
    )
    print(f"wrote {HERE / 'ding2008.json'}")
    for a, (lo, hi) in info["moment_arm_range_m"].items():
        print(f"  {a:22s} min {lo}  max {hi}")
    print("  contraction", info["contraction"])


if __name__ == "__main__":
    main()
