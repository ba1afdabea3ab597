"""The ``pmfc`` command line.

Each subcommand is one ``_add_<name>(subparsers)`` function that builds its parser
and sets ``func`` to the function that runs it; :data:`_COMMANDS` lists them, so
adding a subcommand is writing those two functions and listing the first.

Errors that are the user's to fix (a missing file, an unsupported model feature, a
missing optional package) print one line ``pmfc <command>: error: ...`` on stderr and
return exit status 1; argparse usage errors return 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .errors import PmfcError

__all__ = ["main", "build_parser"]


# -- import-osim ------------------------------------------------------------------------
def _add_import_osim(sub: Any) -> None:
    p = sub.add_parser(
        "import-osim",
        help="convert an OpenSim model (.osim) into a pmfc model file (.json)",
        description=(
            "Import an OpenSim model with pmfc.io.opensim (needs the extra "
            "'pmfc[opensim]') and write it as a pmfc model file. Muscle lengths and "
            "moment arms are fitted by polynomials; the held-out fit errors are printed "
            "and stored in the file's metadata."
        ),
    )
    p.add_argument("osim", metavar="FILE.osim", type=Path, help="the OpenSim model file")
    p.add_argument(
        "-o", "--output", metavar="OUT.json", type=Path,
        help="model file to write (default: FILE.json in the current folder)",
    )
    p.add_argument(
        "--hand-marker", metavar="NAME",
        help="marker used as the hand point (default: r_radius_styloid if the model has it)",
    )
    p.add_argument("--name", help="model name (default: the OpenSim model's name)")
    p.add_argument("--max-degree", type=int, metavar="D", help="largest polynomial degree tried (default 20)")
    p.add_argument("--samples", type=int, metavar="N", help="training postures per muscle group (default 1600)")
    p.add_argument("--holdout", type=int, metavar="N", help="held-out postures per muscle group (default 400)")
    p.add_argument(
        "--moment-arms", choices=("ldot", "fd"), dest="moment_arm_source",
        help="moment arms from OpenSim's lengthening speed (ldot, default) or finite differences (fd)",
    )
    p.set_defaults(func=_cmd_import_osim)


def _cmd_import_osim(args: argparse.Namespace) -> int:
    from .io import opensim as osim_io

    out = args.output if args.output is not None else Path(args.osim.stem + ".json")
    kwargs = {
        k: getattr(args, k)
        for k in ("hand_marker", "name", "max_degree", "samples", "holdout", "moment_arm_source")
        if getattr(args, k) is not None
    }
    t0 = time.perf_counter()
    model = osim_io.convert(args.osim, out, **kwargs)
    elapsed = time.perf_counter() - t0
    fit = model.metadata["path_fit"]["holdout_summary"]
    hand = model.metadata.get("hand_marker")
    print(f"wrote {out} ({elapsed:.1f} s)")
    print(f"  model {model.name!r}: {model.n_coordinates} coordinates {list(model.coordinates)}")
    print(f"  {model.n_muscles} muscles; hand point: {hand if hand else 'none'}")
    print(
        "  held-out fit errors: moment arms rms {:.3f} mm, worst muscle's p90 {:.3f} mm, "
        "max {:.3f} mm ({}); lengths rms {:.3f} mm, max {:.3f} mm".format(
            1e3 * fit["moment_arm_rms_m"], 1e3 * fit["moment_arm_p90_m"], 1e3 * fit["moment_arm_max_m"],
            fit["worst_moment_arm"], 1e3 * fit["length_rms_m"], 1e3 * fit["length_max_m"],
        )
    )
    print("  (per-muscle statistics: metadata['path_fit']['muscles'] in the file)")
    return 0


#: Subcommand registrars, in the order ``pmfc --help`` lists them.
_COMMANDS: tuple[Callable[[Any], None], ...] = (_add_import_osim,)


def build_parser() -> argparse.ArgumentParser:
    """The ``pmfc`` argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="pmfc",
        description="Pinpointed muscle force control: models, estimation and device planning.",
    )
    parser.add_argument("--version", action="version", version=f"pmfc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in _COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pmfc`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        Exit status: 0 on success, 1 for an error the user can fix (the message goes
        to stderr), 2 for a usage error.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as e:  # argparse exits on --help, --version and usage errors
        return int(e.code or 0)
    try:
        return int(args.func(args))
    except (PmfcError, ImportError, NotImplementedError, FileNotFoundError, ValueError) as e:
        print(f"pmfc {args.command}: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
