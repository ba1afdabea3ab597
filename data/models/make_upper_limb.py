"""Make ``data/models/upper_limb.json`` and ``data/models/arm2d.json`` from the MuJoCo MyoArm.

The MyoArm of the PyPI package ``myo-sim`` (Apache-2.0; derived from MoBL-ARMS, Saul et
al. 2015, built on Holzbaur, Murray & Delp 2005) is imported by pmfc's own importer
(:mod:`pmfc.io.mujoco`), with the choices and corrections listed in ``CHANGES`` and
``CORRECTIONS`` below (also in each file's metadata and in ``UPPER_LIMB_LICENSE.md``).
``arm2d`` is ``upper_limb.reduce(...)``: the sagittal shoulder-elbow arm. Re-run from
the repository root after changing the importer::

    python data/models/make_upper_limb.py            # needs pmfc[mujoco,myo-sim]

It takes about 10 minutes on 2 cores (432 s for the bundled file); the import is
deterministic for a given myo-sim and MuJoCo.
The accuracy against MuJoCo itself at random postures goes into the metadata
(``accuracy_vs_mujoco``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))  # use this checkout's pmfc

#: The seven independent coordinates, MuJoCo joint -> pmfc (MoBL) name.
COORDINATES = {
    "elv_angle_r": "elv_angle",  # plane of elevation (0 abduction plane, 90° flexion plane)
    "shoulder_elv_r": "shoulder_elv",  # elevation in that plane
    "shoulder_rot_r": "shoulder_rot",  # axial rotation of the humerus
    "elbow_flexion_r": "elbow_flexion",
    "pro_sup_r": "pro_sup",  # pronation positive
    "deviation_r": "deviation",  # ulnar deviation positive (sign reversed, see CORRECTIONS)
    "flexion_r": "flexion",  # wrist flexion positive
}
#: The shoulder-girdle joints that MuJoCo's equality constraints tie to the elevation.
GIRDLE = [
    "sternoclavicular_r2", "sternoclavicular_r3", "unrotscap_r3", "unrotscap_r2",
    "acromioclavicular_r2", "acromioclavicular_r3", "acromioclavicular_r1",
    "unrothum_r1", "unrothum_r3", "unrothum_r2", "shoulder1_r2",
]
#: The 50 MoBL muscles in MoBL's order; MyoArm names where they differ.
MOBL_MUSCLES = [
    "DELT1", "DELT2", "DELT3", "SUPSP", "INFSP", "SUBSC", "TMIN", "TMAJ", "PECM1", "PECM2", "PECM3",
    "LAT1", "LAT2", "LAT3", "CORB", "TRIlong", "TRIlat", "TRImed", "ANC", "SUP", "BIClong", "BICshort",
    "BRA", "BRD", "ECRL", "ECRB", "ECU", "FCR", "FCU", "PL", "PT", "PQ", "FDSL", "FDSR", "FDSM", "FDSI",
    "FDPL", "FDPR", "FDPM", "FDPI", "EDCL", "EDCR", "EDCM", "EDCI", "EDM", "EIP", "EPL", "EPB", "FPL", "APL",
]
MYOARM_NAME = {
    "FDSL": "FDS5", "FDSR": "FDS4", "FDSM": "FDS3", "FDSI": "FDS2",
    "FDPL": "FDP5", "FDPR": "FDP4", "FDPM": "FDP3", "FDPI": "FDP2",
    "EDCL": "EDC5", "EDCR": "EDC4", "EDCM": "EDC3", "EDCI": "EDC2",
}
#: MuJoCo's world (z up, the body facing -y, the right arm on -x) -> pmfc's, which is
#: OpenSim's and MoBL's ground frame: x forward, y up, z to the right.
WORLD_ROTATION = [[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]
#: MoBL's deviation range [rad] (radial 10°, ulnar 25°), in MoBL's sign.
DEVIATION_RANGE = (-0.17453293, 0.43633231)
#: The hand point: the third metacarpophalangeal joint centre (origin of the MyoArm's
#: proximal phalanx body of the third finger), the middle of a power grip.
HAND = ("3proxph_r", [0.0, 0.0, 0.0])
#: arm2d: the sagittal arm (plane of elevation 90°: forward flexion), forearm neutral.
ARM2D_FREE = ["shoulder_elv", "elbow_flexion"]
ARM2D_FIXED = {"elv_angle": math.pi / 2, "shoulder_rot": 0.0, "pro_sup": 0.0, "deviation": 0.0, "flexion": 0.0}

ATTRIBUTION = (
    "MyoArm (MyoSuite, PyPI package myo-sim, Apache-2.0), derived from the MoBL-ARMS "
    "upper-extremity model (Saul et al., Comput Methods Biomech Biomed Eng 2015) built on "
    "Holzbaur, Murray & Delp, Ann Biomed Eng 33:829-840, 2005"
)
CHANGES = (
    "Converted by pmfc.io.mujoco from myo_sim.load_model('myoarm_r') (the right MyoArm on "
    "myo-sim's passive torso scaffold; the arm file alone does not compile: 17 thorax sites "
    "of PECM2/3 and LAT1-3 live in the torso files). Seven independent coordinates; the 11 "
    "shoulder-girdle joints that follow them through MuJoCo's joint equality constraints "
    "are dependent coordinates (moment arms and torques projected with the chain rule); "
    "finger and thumb joints held at 0 and the 13 intrinsic hand muscles left out; the 50 "
    "MoBL muscles under their MoBL names (FDS5->FDSL ... EDC2->EDCI). Muscle lengths are "
    "polynomial fits of MuJoCo's tendon lengths and tendon-Jacobian moment arms over the "
    "range of motion (sums of functions of separate joint groups where the path allows); "
    "where a polynomial misses a moment arm by more than 1 mm (15 shoulder muscles, BRD), "
    "square roots of fitted squared span lengths plus one polynomial per region of the "
    "tendon's wraps, regions picked by polynomials fitted to the quantities whose signs "
    "decide MuJoCo's wrapping; "
    "rigid bodies, inertias (MuJoCo's, meshes included), gravity and markers from the "
    "compiled model, turned into OpenSim's y-up frame. Muscle dynamics, passive forces, "
    "contacts and meshes are not included."
)


def corrections(src) -> dict:
    """The corrections of the MyoArm's data, with the values read from ``src``."""
    import mujoco

    def act(n: str) -> int:
        return mujoco.mj_name2id(src, mujoco.mjtObj.mjOBJ_ACTUATOR, n)

    fmax = {
        "SUPSP": float(src.actuator_biasprm[act("SUPSP")][2]),
        "INFSP": float(src.actuator_gainprm[act("INFSP")][2]) / 2,
        "TMIN": float(src.actuator_gainprm[act("TMIN")][2]) / 2,
        "TMAJ": float(src.actuator_gainprm[act("TMAJ")][2]) / 2,
    }
    notes = {
        "deviation": (
            "The MyoArm's wrist deviation axis has the opposite sign to MoBL's (ECU, FCU: "
            "negative moment arms about it; ECRL, APL: positive), while its range copies "
            "MoBL's numbers [-10°, 25°]. pmfc reverses the coordinate (q = -qpos, ulnar "
            "deviation positive as in MoBL) and keeps MoBL's range in that sense."
        ),
        "SUPSP": (
            f"The gain of SUPSP copies SUP's (gainprm 0.76 1.454 339.132); its own force is "
            f"the one in its biasprm: fmax = {fmax['SUPSP']:.3f} N (MoBL: 499.2 N)."
        ),
        "INFSP, TMIN, TMAJ": (
            "Peak forces twice MoBL's (2150.7, 539, 288 N vs 1075.8, 269.5, 144 N), taken as "
            "file errors: halved."
        ),
        "fmax": (
            "Otherwise fmax is the MyoArm's gainprm[2] (the peak active force of its muscle "
            "actuators), which myo-sim revised in 2026 and which differs from MoBL's for "
            "several muscles; PCSA = fmax / 0.7 MPa."
        ),
        "ranges": "The MyoArm's joint ranges (wrist flexion ±45°, MoBL ±70°), except deviation (above).",
    }
    return {"fmax": fmax, "notes": notes}


def accuracy(model, src, n: int = 300, seed: int = 1) -> dict:
    """Moment arms and gravity torques of ``model`` against MuJoCo at random postures."""
    from pmfc.io.mujoco import Reference

    ref = Reference(src, model)
    rng = np.random.default_rng(seed)
    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    Q = lo + (hi - lo) * rng.random((n, model.n_coordinates))
    crosses = np.zeros((model.n_coordinates, model.n_muscles), bool)
    for j, p in enumerate(model.paths.polynomials):
        for c in p.coordinates:
            crosses[model.coordinate_index(c), j] = True
    err = np.abs(model.moment_arms(Q) - ref.moment_arms(Q))  # (n, M, N)
    e = err[:, crosses]
    g = np.stack([model.skeleton.gravity_torque(q) for q in Q])
    eg = np.abs(g - ref.gravity_torques(Q))
    per_coord = {}
    for i, c in enumerate(model.coordinates):
        ec = err[:, i, crosses[i]]
        per_coord[c] = {
            "median_m": float(np.median(ec)), "p90_m": float(np.percentile(ec, 90)),
            "p99_m": float(np.percentile(ec, 99)), "max_m": float(ec.max()),
            "within_1mm": float(np.mean(ec <= 1e-3)),
        }
    per_muscle = {m: float(err[:, :, j].max()) for j, m in enumerate(model.muscles)}
    return {
        "postures": n, "seed": seed, "sampling": "uniform in the range of motion box",
        "moment_arm_m": {
            "median": float(np.median(e)), "p90": float(np.percentile(e, 90)), "p99": float(np.percentile(e, 99)),
            "max": float(e.max()), "within_1mm": float(np.mean(e <= 1e-3)),
        },
        "moment_arm_by_coordinate_m": per_coord,
        "moment_arm_max_by_muscle_m": per_muscle,
        "gravity_torque_Nm": {"max": float(eg.max()), "median": float(np.median(eg))},
    }


def main(argv: list[str] | None = None) -> int:
    """Import the MyoArm and write ``upper_limb.json`` and ``arm2d.json``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=HERE / "upper_limb.json")
    parser.add_argument("--arm2d", type=Path, default=HERE / "arm2d.json")
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--max-degree", type=int, default=14)
    parser.add_argument("--check-postures", type=int, default=300)
    args = parser.parse_args(argv)

    import myo_sim

    from pmfc.io import mujoco as mjio

    t0 = time.perf_counter()
    src = mjio.myo_sim_model("myoarm_r")
    fix = corrections(src)
    names = {**COORDINATES, **{f"{g}_r": g for g in GIRDLE}, **{v: k for k, v in MYOARM_NAME.items()}}
    model = mjio.load(
        src, name="upper_limb", coordinates=list(COORDINATES), muscles=[MYOARM_NAME.get(m, m) for m in MOBL_MUSCLES],
        names=names, flip=["deviation_r"], ranges={"deviation": DEVIATION_RANGE}, fmax=fix["fmax"], hand=HAND,
        world_rotation=WORLD_ROTATION, samples=args.samples, max_degree=args.max_degree,
        # muscles whose polynomial misses a held-out moment arm by more than 1 mm (the
        # shoulder's wrapping ones) use their exact MuJoCo path on pmfc's skeleton instead
        structured=False, geometric="misses",
    )
    t_fit = time.perf_counter() - t0
    import mujoco

    model.metadata.update({
        "source": "myo_sim.load_model('myoarm_r')",
        "upstream": f"PyPI myo-sim {myo_sim.__version__} (myo_sim/models/arm), MuJoCo {mujoco.__version__}",
        "license": "Apache-2.0",
        "license_file": "data/models/UPPER_LIMB_LICENSE.md",
        "attribution": ATTRIBUTION,
        "changes": CHANGES,
        "corrections": fix["notes"],
        "corrected_fmax_N": fix["fmax"],
        "conventions": (
            "World frame x forward, y up, z to the right (OpenSim's); gravity -y. MoBL's "
            "coordinates and signs: elv_angle 0 = abduction plane, 90° = flexion plane; "
            "shoulder_elv elevation; shoulder_rot internal rotation positive; elbow_flexion; "
            "pro_sup pronation positive (0 = thumb up with the elbow at 90°); deviation ulnar "
            "positive; flexion wrist flexion positive. A dumbbell in the hand: "
            "hand_force=[0, -m g, 0]."
        ),
        "build_seconds": round(t_fit, 1),
    })
    model.metadata["accuracy_vs_mujoco"] = accuracy(model, src, args.check_postures)
    model.to_file(args.out)
    arm2d = model.reduce(ARM2D_FREE, ARM2D_FIXED, name="arm2d")
    arm2d.metadata["changes"] = (
        "upper_limb.reduce(free=['shoulder_elv', 'elbow_flexion'], fixed={elv_angle: 90°, "
        "shoulder_rot: 0, pro_sup: 0, deviation: 0, flexion: 0}): the sagittal shoulder-elbow "
        "arm (forward flexion), with the muscles that cross either joint. " + CHANGES
    )
    arm2d.metadata["conventions"] = (
        "shoulder_elv: shoulder flexion in the sagittal plane, 0 with the arm hanging, positive "
        "forward and up, about +z (to the right) in the y-up world; elbow_flexion: 0 extended, "
        "positive flexion, about +z at shoulder_rot 0. Both turn about the Ödemiş orthosis' "
        "axis +z (pmfc.load_orthosis('odemis2018').attach(arm2d))."
    )
    arm2d.metadata["accuracy_vs_mujoco"] = accuracy(arm2d, src, args.check_postures)
    arm2d.to_file(args.arm2d)
    acc = model.metadata["accuracy_vs_mujoco"]
    print(f"wrote {args.out} and {args.arm2d} in {time.perf_counter() - t0:.0f} s: {model}")
    print(f"moment arms vs MuJoCo: median {1e3 * acc['moment_arm_m']['median']:.3f} mm, p90 "
          f"{1e3 * acc['moment_arm_m']['p90']:.3f} mm, max {1e3 * acc['moment_arm_m']['max']:.2f} mm; "
          f"gravity torque max {acc['gravity_torque_Nm']['max']:.2g} N·m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
