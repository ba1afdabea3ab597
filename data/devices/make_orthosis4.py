"""Make ``orthosis4.json``: four pneumatic muscles on the bundled ``arm26`` model.

Run from the repository root: ``python data/devices/make_orthosis4.py``.

The layout is pmfc's own (no published drawing is copied): two antagonistic pairs in
the sagittal plane, one about the shoulder and one about the elbow, on an orthosis
strapped to the arm26 segments.

* Shoulder: each actuator runs from a bracket on the torso 22 cm above the shoulder
  (3 cm in front of or behind it) over a standoff fixed on the upper-arm cuff 4 cm
  from the joint (at -60° for the flexor, at 120° for the extensor, measured from the
  anterior axis in the sagittal plane), to the cuff 12 cm below the shoulder.
* Elbow: the flexor runs from the upper-arm cuff 20 cm above the elbow, 2.5 cm in
  front, to the forearm cuff 3.5 cm below the elbow, 2.5 cm in front; the extensor from
  the upper-arm cuff 4.5 cm behind to a lever on the forearm cuff 3 cm behind and 3 cm
  above the elbow (an olecranon standoff).

Moment arms over the working range (shoulder 0–90°, elbow 20–110°) stay between 1.8
and 4.3 cm with the right sign. Free lengths: each actuator is slack at 0 Pa at its
longest length in the working range (``l_0 = l_max``) and pulls the 60 N rating at
0.4 MPa at its shortest (``l_P = l_min - 60 N / 6250 N/m``), so within that range
every actuator can deliver anything from 0 to 60 N. The needed contraction
``(l_0 - l_P) / l_0`` is 16–31 %, about what 20 mm McKibben muscles reach at 0.4 MPa.
Stiffness, pressure range, rating and diameter are Ding, Ueda & Ogasawara (2008)'s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pmfc
from pmfc.device import PAM_DEFAULTS, Device, PneumaticMuscle
from pmfc.io.devicefile import write_device

HERE = Path(__file__).resolve().parent
WORKING_RANGE_DEG = {"r_shoulder_elev": (0.0, 90.0), "r_elbow_flex": (20.0, 110.0)}


def standoff(angle_deg: float, radius: float) -> list[float]:
    """A point in the sagittal plane at ``radius`` [m] from a joint, ``angle_deg`` from anterior."""
    a = np.deg2rad(angle_deg)
    return [radius * np.cos(a), radius * np.sin(a), 0.0]


def build() -> tuple[Device, dict]:
    """The device, free lengths fitted over the working range, and a summary."""
    model = pmfc.load_model("arm26")
    bodies = {b.name: b for b in model.skeleton.spec.bodies}
    shoulder = bodies["r_humerus"].translation  # in the torso ("base") frame
    elbow = bodies["r_ulna_radius_hand"].translation  # in the humerus frame
    layout = [
        ("shoulder_flexor", ("base", "r_humerus", "r_humerus"),
         [shoulder + [0.03, 0.22, 0.0], standoff(-60.0, 0.04), [0.03, -0.12, 0.0]]),
        ("shoulder_extensor", ("base", "r_humerus", "r_humerus"),
         [shoulder + [-0.03, 0.22, 0.0], standoff(120.0, 0.04), [-0.03, -0.12, 0.0]]),
        ("elbow_flexor", ("r_humerus", "r_ulna_radius_hand"),
         [elbow + [0.025, 0.20, 0.0], [0.025, -0.035, 0.0]]),
        ("elbow_extensor", ("r_humerus", "r_ulna_radius_hand"),
         [elbow + [-0.045, 0.20, 0.0], [-0.03, 0.03, 0.0]]),
    ]
    probe = Device([PneumaticMuscle(n, b, p, (1.0, 0.5)) for n, b, p in layout], model)
    grid = np.array([[a, b] for a in np.linspace(*WORKING_RANGE_DEG["r_shoulder_elev"], 46)
                     for b in np.linspace(*WORKING_RANGE_DEG["r_elbow_flex"], 46)])
    L = probe.lengths(np.deg2rad(grid))
    stretch = PAM_DEFAULTS["force_max"] / PAM_DEFAULTS["stiffness"]
    free = np.c_[np.ceil(L.max(axis=0) * 1e6), np.floor((L.min(axis=0) - stretch) * 1e6)] / 1e6
    device = Device([PneumaticMuscle(n, b, np.round(p, 6), tuple(f)) for (n, b, p), f in
                     zip(layout, free, strict=True)], model, name="orthosis4", model="arm26",
                    description="Two antagonistic pairs of 20 mm pneumatic muscles (shoulder, elbow) on a "
                                "sagittal-plane orthosis strapped to arm26; layout by pmfc.")
    E = probe.moment_arms(np.deg2rad(grid))
    info = {
        "contraction": ((free[:, 0] - free[:, 1]) / free[:, 0]).round(3).tolist(),
        "moment_arm_range_m": [[float(E[:, i, k].min().round(4)), float(E[:, i, k].max().round(4))]
                               for k, i in enumerate([0, 0, 1, 1])],
    }
    return device, info


def main() -> None:
    """Write ``orthosis4.json``."""
    device, info = build()
    write_device(
        device, HERE / "orthosis4.json",
        working_range={c: np.deg2rad(r).round(6).tolist() for c, r in WORKING_RANGE_DEG.items()},
        provenance=(
            "pmfc's own layout, made by data/devices/make_orthosis4.py (see its docstring). Actuator "
            "constants from Ding, Ueda & Ogasawara (2008): 20 mm diameter, 0-0.4 MPa, 0-60 N, eta = "
            "6250 N/m. Free lengths: slack at 0 Pa at the longest and 60 N at 0.4 MPa at the shortest "
            f"length over the working range; contraction (l_0 - l_P)/l_0 = {info['contraction']}; "
            f"moment arms over the working range [m]: {info['moment_arm_range_m']}."),
    )
    print(f"wrote {HERE / 'orthosis4.json'}: {info}")


if __name__ == "__main__":
    main()
