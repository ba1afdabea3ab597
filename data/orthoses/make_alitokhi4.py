"""Make ``data/orthoses/alitokhi4.json``: the 4-DoF upper-limb exoskeleton of Ali & Tokhi.

S. K. Ali, M. O. Tokhi, "Control Design of a De-Weighting Upper Limb Exoskeleton"
(the seed paper ``002_…`` in ``../shared/seeds``). Its DH table (Fig. 3b) keeps only the
link lengths, ``a_i = (L2, 0, L3, L4)``; the joint angles' offsets, the twists, ``d_i``
and ``L2`` are lost, and so are the exoskeleton's masses. What this script takes from
the paper and what it chooses is written into the file's ``metadata``; in short:

* joints, from the paper's text: J1 shoulder abduction/adduction (about ``z_0``), J2
  shoulder internal/external rotation (``z_1``), J3 shoulder flexion/extension (``z_2``),
  J4 elbow flexion/extension (``z_3``); ``O_4`` the exoskeleton's end point;
* ``L3 = 0.3132 m``, ``L4 = 0.2808 m``: Table I's upper and lower arm (31.32, 28.08 cm);
* ``L2 = 0``, ``d_i = 0``, ``alpha = (90°, 90°, 0, 0)``, offsets ``(0, 90°, 90°, 0)``
  and the base rotation below are pmfc's choice: the three shoulder axes meet at one
  point (z1 and z2 intersect, a2 = 0, as the paper's table has it; L2 = 0 makes z0 meet
  them too, a spherical shoulder like the glenohumeral joint), joints 3 and 4 are
  parallel (alpha3 = 0, a3 = L3), and at ``q = 0`` the arm hangs straight down with
  every positive angle the anatomical one the joint is named after first: abduction,
  external rotation, flexion, elbow flexion (world frame ``y`` up, ``x`` anterior, ``z``
  lateral, a right arm);
* motor torque bounds: Table V's human strength [N·m], shoulder abduction/adduction
  134/94, flexion/extension 115/110, elbow flexion/extension 72.5/42; none for the
  rotation (Table V gives none);
* ranges of motion: clinical norms (pmfc's choice; the paper gives none);
* masses: pmfc's estimate of an aluminium frame (the paper's SolidWorks masses are not
  printed); the wearer's arm (Table I) is not part of the exoskeleton: the experiment
  (:func:`pmfc.experiments.alitokhi`) straps it on, and attached to a model the model
  carries its own.

Run from the repository root (well under a second)::

    python data/orthoses/make_alitokhi4.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import pmfc
from pmfc.io.orthosisfile import write_orthosis
from pmfc.orthosis import DHLink, OrthosisParams

L3, L4 = 0.3132, 0.2808  # Table I: upper arm 31.32 cm, lower arm 28.08 cm

#: DH frame 0 in the world: x0 lateral (z_w), y0 up (y_w), z0 posterior (-x_w), so that
#: a positive J1 lifts the right arm sideways (abduction).
BASE_ROTATION = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def cylinder(mass: float, radius: float, length: float) -> np.ndarray:
    """Inertia [kg m^2] of a solid cylinder about its centre, its axis along x."""
    axial = mass * radius**2 / 2
    transverse = mass * (3 * radius**2 + length**2) / 12
    return np.diag([axial, transverse, transverse])


def sphere(mass: float, radius: float) -> np.ndarray:
    """Inertia [kg m^2] of a solid sphere about its centre."""
    return np.eye(3) * (2 / 5 * mass * radius**2)


def link(body, joint, offset_deg, a, alpha_deg, lower_deg, upper_deg, torque, parts) -> DHLink:
    """A DH link whose inertial data are the sum of ``parts`` (mass, com in frame i, inertia)."""
    (m0, c0, I0), *rest = parts
    ln = DHLink(body=body, joint=joint, theta_offset=math.radians(offset_deg), d=0.0, a=a,
                alpha=math.radians(alpha_deg), mass=m0, com=np.asarray(c0, float), inertia=I0,
                lower=math.radians(lower_deg), upper=math.radians(upper_deg),
                torque_lower=-torque[0], torque_upper=torque[1])
    for m, c, inertia in rest:
        ln = ln.carrying(m, c, inertia)
    return ln


def build() -> pmfc.Orthosis:
    inf = math.inf
    links = (
        # J1: abduction bracket with the J2 drive, at the shoulder centre.
        link("exo_shoulder_bracket", "shoulder_abduction", 0.0, 0.0, 90.0, -30.0, 180.0, (94.0, 134.0),
             [(0.6, (0, 0, 0), sphere(0.6, 0.06))]),
        # J2: rotation ring with the J3 drive, at the shoulder centre.
        link("exo_rotation_ring", "shoulder_rotation", 90.0, 0.0, 90.0, -70.0, 90.0, (inf, inf),
             [(0.5, (0, 0, 0), sphere(0.5, 0.06))]),
        # J3: upper-arm bar (uniform, along -x3 from the elbow) and the elbow drive at the elbow.
        link("exo_upper_arm", "shoulder_flexion", 90.0, L3, 0.0, -60.0, 180.0, (110.0, 115.0),
             [(0.4, (-L3 / 2, 0, 0), cylinder(0.4, 0.015, L3)), (0.6, (0, 0, 0), cylinder(0.6, 0.04, 0.06))]),
        # J4: forearm bar (uniform) with its cuff.
        link("exo_forearm", "elbow_flexion", 0.0, L4, 0.0, -5.0, 145.0, (42.0, 72.5),
             [(0.4, (-L4 / 2, 0, 0), cylinder(0.4, 0.015, L4))]),
    )
    metadata = {
        "source": "S. K. Ali, M. O. Tokhi, 'Control Design of a De-Weighting Upper Limb Exoskeleton' (seed paper)",
        "joints": "Section II.B and III: 'The O0 also represents the shoulder adduction/abduction motion. The O1, O2 "
                  "and O3 represent shoulder internal/external motion, shoulder extension/flexion and elbow "
                  "extension/flexion respectively. O4 represents the end-point of the exoskeleton.'",
        "dh_from_paper": "Fig. 3b keeps only a_i = (L2, 0, L3, L4); L3 = 0.3132 m and L4 = 0.2808 m are Table I's "
                         "upper arm (31.32 cm) and lower arm (28.08 cm)",
        "dh_chosen_by_pmfc": "L2 = 0, d_i = 0, alpha = (90, 90, 0, 0) deg, theta offsets (0, 90, 90, 0) deg, "
                             "base_rotation x0 = lateral, y0 = up, z0 = posterior: the shoulder axes meet at one "
                             "point, joints 3 and 4 are parallel, the arm hangs down at q = 0, and positive angles "
                             "are abduction, external rotation, flexion and elbow flexion (a right arm)",
        "torque_limits": "Table V 'Torque limits of human arm' [N m]: shoulder abduction/adduction 134/94, "
                         "flexion/extension 115/110, elbow flexion/extension 72.5/42; the table gives none for "
                         "the shoulder rotation (unbounded here)",
        "ranges": "pmfc's choice (clinical norms; the paper gives none): abduction -30..180, rotation "
                  "-70 (internal)..90 (external), flexion -60..180, elbow -5..145 deg",
        "masses": "pmfc's estimate of an aluminium frame (the paper prints none): shoulder bracket 0.6 kg and "
                  "rotation ring 0.5 kg at the shoulder centre (spheres of 6 cm radius); upper-arm bar 0.4 kg "
                  "(cylinder 1.5 cm x L3) and elbow drive 0.6 kg at the elbow; forearm bar 0.4 kg (cylinder "
                  "1.5 cm x L4). The wearer's segments (Table I) are not included",
        "made_by": "data/orthoses/make_alitokhi4.py",
    }
    params = OrthosisParams(
        name="alitokhi4", links=links, gravity=9.80665, base_rotation=BASE_ROTATION, metadata=metadata,
        description="4-DoF upper-limb exoskeleton (shoulder abduction, rotation, flexion; elbow flexion) of "
                    "Ali & Tokhi, from its DH table",
    )
    return pmfc.Orthosis(params)


def main() -> None:
    out = Path(__file__).resolve().parent / "alitokhi4.json"
    write_orthosis(build(), out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
