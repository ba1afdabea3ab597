"""Make ``data/models/arm26.json`` from OpenSim's ``arm26.osim``.

The bundled arm26 model is exactly what pmfc's own importer (:mod:`pmfc.io.opensim`,
default settings) makes from the upstream file, plus the credit and licence block
below. Re-run it from the repository root after changing the importer::

    python data/models/make_arm26.py                 # reads ../shared/models/arm26.osim
    python data/models/make_arm26.py --osim PATH/arm26.osim --out data/models/arm26.json

It needs the ``opensim`` package (``pip install 'pmfc[opensim]'``). The import is
deterministic, so an unchanged importer reproduces the file; ``tests/
test_opensim_import.py`` checks that the bundled moment arms are what the importer
makes.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT))  # use this checkout's pmfc

#: Attribution required by CC BY 3.0 (also in ARM26_LICENSE.md).
ATTRIBUTION = (
    "The OpenSim Development Team (Reinbolt, J; Seth, A; Habib, A; Hamner, S), adapted "
    "from a model by Kate Holzbaur; Holzbaur, Murray, Delp, Ann Biomed Eng 33:829-840, "
    "2005; licence CC BY 3.0"
)

METADATA = {
    "license": "CC-BY-3.0",
    "license_url": "http://creativecommons.org/licenses/by/3.0/",
    "license_file": "data/models/ARM26_LICENSE.md",
    "attribution": ATTRIBUTION,
    "upstream": (
        "opensim-org/opensim-models, Models/Arm26/arm26.osim (snapshot "
        "20a888b9655e73fb84963d6e03eee3752cf6074b, blob "
        "2ff458149668bb2f0de24572f80658f8dd9db1d9)"
    ),
    "changes": (
        "Converted by pmfc.io.opensim: the two joint coordinates, the six muscles "
        "(max isometric forces kept, PCSA = Fmax / 0.7 MPa), polynomial fits of the "
        "OpenSim muscle-tendon lengths and moment arms, the rigid bodies, markers and "
        "gravity. Muscle dynamics (Thelen2003) and geometry meshes are not included."
    ),
}


def main(argv: list[str] | None = None) -> int:
    """Import arm26.osim and write the bundled model file."""
    shared = Path(os.environ.get("PMFC_SHARED", ROOT.parent / "shared"))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--osim", type=Path, default=shared / "models" / "arm26.osim")
    parser.add_argument("--out", type=Path, default=HERE / "arm26.json")
    args = parser.parse_args(argv)

    from pmfc.io import opensim as osim_io

    t0 = time.perf_counter()
    model = osim_io.load(args.osim, name="arm26")
    model.metadata.update(METADATA)
    model.to_file(args.out)
    fit = model.metadata["path_fit"]["holdout_summary"]
    print(f"wrote {args.out} in {time.perf_counter() - t0:.1f} s: {model}")
    print(
        f"held-out moment-arm rms {1e3 * fit['moment_arm_rms_m']:.3f} mm, "
        f"length rms {1e3 * fit['length_rms_m']:.3f} mm"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
