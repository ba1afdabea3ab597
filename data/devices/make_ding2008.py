"""Make ``ding2008.json``: eight pneumatic muscles over the elbow and the forearm/wrist, on ``upper_limb``.

Run from the repository root: ``python data/devices/make_ding2008.py``.

"In spirit" of the device of Ding, Ueda & Ogasawara (2008, Fig. 3): 8 actuators
acting on 4 DoF of the right arm -- elbow flexion and the three forearm/wrist DoF --
attached to cuffs on the upper arm, the forearm and the hand. The paper gives no
coordinates, so the layout is pmfc's own. Its path points are fixed on the bundled
``upper_limb``'s bodies (``humerus_r``, ``ulna_r``, ``radius_r``, ``thirdmc_r``), placed
from the model's own joint centres and axes (``landmarks``): all its body frames are
parallel at ``q = 0`` (arm hanging, elbow straight, forearm neutral), x anterior, y up,
z lateral; MoBL's signs (pronation, ulnar deviation, wrist flexion positive). Distances
below are from the segment's long axis (shoulder-elbow, elbow-wrist, wrist-MCP line).

* Elbow: the flexor from the upper-arm cuff 22 cm above the elbow centre, 5.5 cm in
  front of the humeral shaft, to the proximal forearm cuff 5.5 cm below the elbow,
  4.5 cm in front (on the ulna); the extensor from the upper-arm cuff 5 cm behind to
  an olecranon lever on the forearm cuff 3 cm behind and 3 cm above the elbow.
* Forearm: a pronator and a supinator from the proximal forearm cuff (on the ulna,
  8 cm below the elbow, 5 cm from the forearm's axis: radial side for the pronator,
  ulnar side for the supinator), each to the wrist cuff (on the radius, 5 cm above the
  wrist, 3.5 cm from the pro_sup axis, 4.7-4.8 cm from the forearm's axis) placed a
  quarter turn about the pro_sup axis from its origin at the middle of the working
  range (45°): a line that skews around that axis turns the radius about it.
* Wrist: four actuators from the distal forearm cuff (on the radius, 11 cm above the
  wrist, corners 3 cm radial/ulnar and 3 cm palmar/dorsal: 4.2 cm out) to the hand
  cuff (on the third metacarpal, 7 cm below the wrist, 2 cm radial/ulnar and 3 cm
  palmar/dorsal: 3.6 cm out) at the palmar-radial, palmar-ulnar, dorsal-radial and
  dorsal-ulnar corners (each makes a flexion/extension and a deviation moment; the four
  together span both).

The working range is chosen for the paper's experiments: a dumbbell (19.8 N) held
still with the elbow at 90° (Figs. 6 and 8, Table II). On upper_limb ECU, a Table II
target, carries load only with the forearm pronated (palm down, ``pro_sup`` 90°), so:
elbow 60-120° (the experiments' 90° ±30°), pronation 0-90° (neutral, a hammer grip, to
palm down), deviation -10-20° (inside upper_limb's -10-25°), flexion ±30°. A
pronator/supinator pair of straight lines cannot cover ±90°: a line's moment arm about
an axis changes sign when its two ends pass opposite each other around it, which for
the full 180° of rotation happens somewhere in any layout. Palm up (-90°, the seed's
FCU case) is outside the range: there this pair's lines lie on the other side of the
axis (at -45° both pass through it), with the lengths they have at neutral, and each
turns the forearm the other way (the pronator supinates) -- the device as if strapped
on palm up; a worn device cannot move between the two.

The elbow flexor's lever is set by what Table II needs: with BRA and BRD halved (C-E),
plans at the seed posture need at least 2.8-2.9 N·m from it (3.0 N·m for the FCU case,
palm up; found by bisection on its rating, with upper_limb's geometric shoulder paths), more
than 60 N on orthosis4's geometry (3.7 cm at 90°, 2.2 N·m) makes. Here it has 5.6 cm at
90° (3.3 N·m at 60 N); the price is the elbow range (a ~30 % contraction covers 60° with
this lever) and a weak flexor near 120° (1.0 cm).

Moment arms over the working range: elbow flexor 1.0-7.2 cm, extensor -1.8 to -4.2 cm;
pronator 0.9-1.35 cm, supinator -0.8 to -1.2 cm; wrist corners 0.4-5.1 cm about
flexion and 0.7-4.1 cm about deviation, each with its corner's sign throughout (at the
seed posture 2.8-3.1 and 2.3-2.4 cm). Free lengths as for ``orthosis4``: slack at 0 Pa
at the longest and 60 N at 0.4 MPa at the shortest length over the working range
(1° grids; each actuator spans one joint group, the others held at the seed posture);
the contraction ``(l_0 - l_P)/l_0`` this needs is 16-30 %. Stiffness, pressure range,
rating and diameter are the paper's (20 mm, 0-0.4 MPa, 0-60 N, eta = 6250 N/m).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pmfc
from pmfc.device import PAM_DEFAULTS, Device, PneumaticMuscle
from pmfc.io.devicefile import write_device

HERE = Path(__file__).resolve().parent
MODEL = "upper_limb"
WORKING_RANGE_DEG = {"elbow_flexion": (60.0, 120.0), "pro_sup": (0.0, 90.0),
                     "deviation": (-10.0, 20.0), "flexion": (-30.0, 30.0)}
ACTS_ON = tuple(WORKING_RANGE_DEG)
#: Cuff levels [m]: along the upper arm above the elbow, along the forearm below the
#: elbow / above the wrist, along the hand below the wrist.
UPPER_ARM_CUFF, PROXIMAL_CUFF, WRIST_CUFF, FOREARM_CUFF, HAND_CUFF = 0.22, 0.08, 0.05, 0.11, 0.07
ELBOW_FLEXOR_LEVEL, ELBOW_FLEXOR_OFFSET = 0.055, 0.045  # the elbow flexor's forearm point [m]
UPPER_ARM_FRONT, UPPER_ARM_BACK = 0.055, 0.05  # the upper-arm cuff's points, from the humeral shaft [m]
OLECRANON_LEVER = np.array([-0.03, 0.03, 0.0])  # the elbow extensor's lever, ulna frame [m]
PROXIMAL_CUFF_RADIUS = 0.05  # from the forearm's centre line [m]
WRIST_CUFF_RADIUS = 0.035  # from the pro_sup axis [m]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def landmarks(model: pmfc.Model) -> dict[str, np.ndarray]:
    """Joint centres and segment axes of ``model`` [m], each in the frame named in its key.

    All of upper_limb's body frames are parallel to the world at ``q = 0`` (arm hanging,
    elbow straight, forearm neutral: thumb forward, palm towards the thigh), so their
    axes there are x anterior, y up, z lateral (right arm).
    """
    b = {x.name: x for x in model.skeleton.spec.bodies}
    for name in ("humerus_r", "ulna_r", "radius_r", "lunate_r__deviation", "lunate_r", "capitate_r", "thirdmc_r"):
        assert np.allclose(b[name].rotation, np.eye(3)), name  # the frames are parallel at q = 0
    elbow_h = b["ulna_r"].translation  # the elbow centre, in the humerus frame (origin: the shoulder)
    radius_u = b["radius_r"].translation  # the radius frame's origin, in the ulna frame
    wrist_r = b["lunate_r__deviation"].translation  # the wrist centre, in the radius frame
    wrist_u = radius_u + wrist_r  # at pro_sup = 0 the radius frame is the ulna frame shifted
    mc3 = b["capitate_r"].translation + b["thirdmc_r"].translation  # third metacarpal, in the lunate frame
    finger = mc3 + b["3proxph_r"].translation
    return {"elbow_h": elbow_h, "humerus_axis_h": _unit(-elbow_h),  # up the humeral shaft
            "radius_u": radius_u, "wrist_u": wrist_u, "forearm_axis_u": _unit(-wrist_u),  # up the forearm
            "pro_sup_axis": b["radius_r"].axis,  # up the forearm, through the radius frame's origin
            "mc3_l": mc3, "hand_axis_l": _unit(finger)}  # down the hand


def _ring(centre: np.ndarray, axis: np.ndarray, radius: float, angle_deg: float) -> np.ndarray:
    """A point ``radius`` [m] from ``centre`` around ``axis``; angle 0 radial (+x), 90 palmar (-z).

    The directions are those of the forearm at ``pro_sup = 0`` (radial side anterior,
    palm medial); the angle grows in the sense of pronation about an axis pointing up
    the limb.
    """
    radial = _unit(np.array([1.0, 0.0, 0.0]) - axis[0] * axis)
    palmar = np.cross(axis, radial)  # axis up the limb: up x radial = -z (palmar, medial)
    a = np.deg2rad(angle_deg)
    return centre + radius * (np.cos(a) * radial + np.sin(a) * palmar)


def _angle_about(point: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> float:
    """The ``_ring`` angle [deg] of ``point`` about the line through ``origin`` along ``axis``."""
    radial = _unit(np.array([1.0, 0.0, 0.0]) - axis[0] * axis)
    palmar = np.cross(axis, radial)
    r = point - origin
    return float(np.degrees(np.arctan2(r @ palmar, r @ radial)))


def layout(model: pmfc.Model) -> list[tuple[str, tuple[str, ...], list[np.ndarray]]]:
    """Actuator name, bodies and path points (each in its body's frame [m])."""
    k = landmarks(model)
    arm = k["elbow_h"] + UPPER_ARM_CUFF * k["humerus_axis_h"]  # humerus frame
    ax = k["forearm_axis_u"]
    origin, u = k["radius_u"], k["pro_sup_axis"]  # the pro_sup axis (through the radius origin), ulna frame
    prox = PROXIMAL_CUFF * -ax  # the proximal forearm cuff's centre, ulna frame (origin: the elbow)
    # Radius-frame points are written as the ulna-frame point at pro_sup = 0 minus the
    # radius frame's origin (the frames are parallel there).
    wrist = k["wrist_u"] + WRIST_CUFF * ax  # the wrist cuff's centre (ulna frame at pro_sup = 0)
    forearm = k["wrist_u"] + FOREARM_CUFF * ax - origin  # the distal forearm cuff's centre, radius frame
    hand = HAND_CUFF * k["hand_axis_l"] - k["mc3_l"]  # the hand cuff's centre, third-metacarpal frame
    out = [
        ("elbow_flexor", ("humerus_r", "ulna_r"),
         [arm + [UPPER_ARM_FRONT, 0.0, 0.0], ELBOW_FLEXOR_LEVEL * -ax + [ELBOW_FLEXOR_OFFSET, 0.0, 0.0]]),
        ("elbow_extensor", ("humerus_r", "ulna_r"), [arm + [-UPPER_ARM_BACK, 0.0, 0.0], OLECRANON_LEVER]),
    ]
    # Pronation/supination: each from the proximal cuff (ulna) winding a quarter turn
    # about the pro_sup axis to the wrist cuff (radius) at the middle of the working range.
    mid = np.mean(WORKING_RANGE_DEG["pro_sup"])
    axial = (wrist - origin) @ u
    for name, side, turn in (("pronator", 0.0, -90.0), ("supinator", 180.0, 90.0)):
        a = _ring(prox, ax, PROXIMAL_CUFF_RADIUS, side)
        theta = _angle_about(a, origin, u) + turn - mid  # the insertion's angle about the axis at pro_sup = 0
        b = _ring(origin + axial * u, u, WRIST_CUFF_RADIUS, theta) - origin
        out.append((name, ("ulna_r", "radius_r"), [a, b]))
    # Wrist: the four corners of the distal forearm cuff (radius) to the same corners of
    # the hand cuff (third metacarpal); radial +x, palmar -z.
    for name, (rx, pz) in {"palmar_radial": (1, 1), "palmar_ulnar": (-1, 1), "dorsal_radial": (1, -1),
                           "dorsal_ulnar": (-1, -1)}.items():
        out.append((f"wrist_{name}", ("radius_r", "thirdmc_r"),
                    [forearm + [0.03 * rx, 0.0, -0.03 * pz], hand + [0.02 * rx, 0.0, -0.03 * pz]]))
    return out


#: The posture the coordinates the device does not act on are held at while fitting
#: (the seed's Fig. 6 posture; the actuators do not depend on them) [deg].
SEED_DEG = {"elv_angle": 90.0, "shoulder_elv": 0.0, "shoulder_rot": 0.0, "elbow_flexion": 90.0,
            "pro_sup": 90.0, "deviation": 0.0, "flexion": 0.0}
#: The actuators' joint groups: each actuator spans exactly one of them.
GROUPS = (("elbow_flexion",), ("pro_sup",), ("deviation", "flexion"))


def working_range_rad() -> dict[str, list[float]]:
    """The working range [rad], rounded outwards to 1e-6 rad (so 90° is inside it)."""
    return {c: [float(np.floor(np.deg2rad(lo) * 1e6) / 1e6), float(np.ceil(np.deg2rad(hi) * 1e6) / 1e6)]
            for c, (lo, hi) in WORKING_RANGE_DEG.items()}


def fitting_grid(model: pmfc.Model) -> np.ndarray:
    """Postures over the working range, 1° apart: each joint group's box, the rest at ``SEED_DEG``."""
    wr = working_range_rad()
    base = np.radians([SEED_DEG[c] for c in model.coordinates])
    rows = []
    for group in GROUPS:
        axes = [np.linspace(*wr[c], int(round(np.diff(WORKING_RANGE_DEG[c])[0])) + 1) for c in group]
        box = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(group), -1).T
        g = np.tile(base, (len(box), 1))
        g[:, [model.coordinate_index(c) for c in group]] = box
        rows.append(g)
    return np.vstack(rows)


def build() -> tuple[Device, dict]:
    """The device, free lengths fitted over the working range, and a summary."""
    model = pmfc.load_model(MODEL)
    lay = [(n, b, [np.round(p, 6) for p in pts]) for n, b, pts in layout(model)]
    probe = Device([PneumaticMuscle(n, b, p, (1.0, 0.5)) for n, b, p in lay], model, coordinates=ACTS_ON)
    grid = fitting_grid(model)
    L, E = probe.lengths(grid), probe.moment_arms(grid)
    for k, a in enumerate(probe.actuators):  # each actuator spans one group: the boxes cover its range
        spans = {c for c in ACTS_ON if np.max(np.abs(E[:, model.coordinate_index(c), k])) > 1e-12}
        assert any(spans <= set(g) for g in GROUPS), (a, spans)
    stretch = PAM_DEFAULTS["force_max"] / PAM_DEFAULTS["stiffness"]
    free = np.c_[np.ceil(L.max(axis=0) * 1e6), np.floor((L.min(axis=0) - stretch) * 1e6)] / 1e6
    device = Device([PneumaticMuscle(n, b, p, tuple(f)) for (n, b, p), f in zip(lay, free, strict=True)],
                    model, coordinates=ACTS_ON, name="ding2008", model=MODEL, working_range=working_range_rad(),
                    description="Eight 20 mm pneumatic muscles over the elbow, pronation/supination and the "
                                "wrist, in the spirit of Ding, Ueda & Ogasawara (2008), on upper_limb's "
                                "segments; layout by pmfc.")
    rows = [model.coordinate_index(c) for c in ACTS_ON]
    seed = device.moment_arms(np.radians([SEED_DEG[c] for c in model.coordinates]))[rows]
    info = {"contraction": ((free[:, 0] - free[:, 1]) / free[:, 0]).round(3).tolist(),
            "length_m": [[float(a), float(b)] for a, b in zip(L.min(axis=0).round(4), L.max(axis=0).round(4),
                                                              strict=True)],
            "moment_arm_range_m": {a: [E[:, rows, k].min(axis=0).round(4).tolist(),
                                       E[:, rows, k].max(axis=0).round(4).tolist()]
                                   for k, a in enumerate(probe.actuators)},
            "seed_moment_arms_m": {a: seed[:, k].round(4).tolist() for k, a in enumerate(probe.actuators)}}
    return device, info


def main() -> None:
    """Write ``ding2008.json`` and print the moment-arm ranges."""
    device, info = build()
    write_device(
        device, HERE / "ding2008.json",
        working_range=working_range_rad(),
        provenance=(
            "pmfc's own layout on upper_limb's segments, made by data/devices/make_ding2008.py (see its "
            "docstring), in the spirit of Ding, Ueda & Ogasawara (2008), Fig. 3: 8 actuators on the elbow and "
            "3 forearm/wrist DoF. Actuator constants from the paper: 20 mm, 0-0.4 MPa, 0-60 N, eta = 6250 N/m. "
            f"Contraction (l_0 - l_P)/l_0 = {info['contraction']}."),
    )
    print(f"wrote {HERE / 'ding2008.json'}")
    for a, (lo, hi) in info["moment_arm_range_m"].items():
        print(f"  {a:22s} min {lo}  max {hi}")
    print("  contraction", info["contraction"])
    print("  lengths [m]", info["length_m"])
    print("  moment arms at the seed posture [m] (elbow_flexion, pro_sup, deviation, flexion):")
    for a, e in info["seed_moment_arms_m"].items():
        print(f"  {a:22s} {e}")


if __name__ == "__main__":
    main()
