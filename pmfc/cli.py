"""The ``pmfc`` command line.

Each subcommand is one ``_add_<name>(subparsers)`` function that builds its parser
and sets ``func`` to the function that runs it; :data:`_COMMANDS` lists them, so
adding a subcommand is writing those two functions and listing the first.

Exit statuses (:data:`_EXIT_STATUS` words them per subcommand for ``--help``):

* 0: done; for ``pmfc plan`` the plan meets its targets (feasible, re-solve check
  passed), for ``pmfc check`` the orthosis delivers the plan.
* 1: an error that is the user's to fix (a missing file, an unknown name, an unsupported
  model feature, a task the muscles cannot carry, a missing optional package): one line
  ``pmfc <command>: error: ...`` on stderr.
* 2: a usage error: argparse's own, and a malformed option value that argparse cannot
  see (``NAME=VALUE`` lists with a missing ``=``, an empty name, value or item, a value
  that is not a number, a name given twice once abbreviations are resolved, options that
  cannot go together): the usage and ``pmfc <command>: error: argument --opt: ...``.
* 3: the result is not a pass: ``pmfc plan``'s targets are not met (infeasible or
  relaxed; a plan that failed its re-solve check is never returned: pmfc raises a
  CertificationError, status 1); ``pmfc check`` finds that the orthosis
  does not deliver the plan (which includes a plan that is not feasible).
* 141 (128 + SIGPIPE): the reader of the output went away (``pmfc estimate ... | head -1``):
  the status a tool killed by SIGPIPE gives, without a traceback; what was written so far
  is all the reader gets.

Errors the library raises in its own terms (radians, Python syntax) are said in the
command line's: a joint angle outside its range in degrees, naming ``--posture``; a target
suggestion as ``--target BRA=50N``, not ``pmfc.Force(50.0)``; for ``pmfc estimate --motion``,
a motion file that is missing or malformed, or lacks a coordinate of the model, naming
``--motion`` (status 1), a frame outside a range of motion in degrees with its frame and
time, naming ``--range-tol``, and infeasible frames with their times in the whole motion
(not in the batch of 200 frames the library was given).

``pmfc estimate --motion FILE.mot`` is the one command that reads a motion: it estimates
every frame (in batches, with a tqdm bar on stderr when it is a terminal) and writes
OpenSim storage files (``-o`` forces, ``--activations``) with :func:`pmfc.io.storage.write_storage`.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import textwrap
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .errors import PmfcError, RangeOfMotionError

__all__ = ["main", "build_parser"]


class _UsageError(Exception):
    """A malformed option value found after parsing: exit status 2, argparse's way.

    ``main`` hands it to the subcommand's ``parser.error`` as ``argument OPTION: MESSAGE``.
    """

    def __init__(self, option: str, message: str) -> None:
        super().__init__(f"argument {option}: {message}")
        self.option = option


def _items(text: str | None, option: str, form: str, unit: str) -> list[tuple[str, str, str]]:
    """``(item, name, value)`` of a ``NAME=VALUE,NAME=VALUE`` list; a malformed list is a usage error.

    Every item needs a name, an ``=`` and a value; an empty list or item (a trailing or
    doubled comma) is an error too: each may be input the shell lost.
    """
    if text is None or not text.strip():
        raise _UsageError(option, f"expected {form}, got {text!r}")
    out = []
    for raw in text.split(","):
        item = raw.strip()
        if not item:
            raise _UsageError(option, f"empty item in {text!r} (a trailing or doubled comma?): expected {form}")
        name, sep, value = (t.strip() for t in item.partition("="))
        if not sep or not name:
            raise _UsageError(option, f"expected {form}, got {item!r}")
        if not value:
            raise _UsageError(option, f"{name!r} has no value ({unit}) in {item!r}")
        out.append((item, name, value))
    return out


def _once(seen: dict[str, str], key: str, item: str, option: str, kind: str) -> None:
    """Record that ``item`` gives ``key``; a second item for the same key is a usage error."""
    if key in seen:
        raise _UsageError(option, f"{kind} {key!r} given twice ({seen[key]!r} and {item!r}); give each once")
    seen[key] = item


def _name_list(text: str | None, option: str) -> list[str] | None:
    """The names of a ``A,B,...`` list; an empty item or a name given twice is a usage error."""
    if text is None:
        return None
    seen: dict[str, str] = {}
    for raw in text.split(","):
        name = raw.strip()
        if not name:
            raise _UsageError(option, f"empty name in {text!r} (a trailing or doubled comma?)")
        _once(seen, name, name, option, "name")
    return list(seen)


# -- import-osim ------------------------------------------------------------------------
def _add_import_osim(sub: Any) -> None:
    p = sub.add_parser(
        "import-osim",
        help="convert an OpenSim model (.osim) into a pmfc model file (.json)",
        description=(
            "Import an OpenSim model with pmfc.io.opensim (needs the extra "
            "'pmfc[opensim]') and write it as a pmfc model file. Muscle lengths and "
            "moment arms are fitted by polynomials; the held-out fit errors are printed "
            "and stored in the file's metadata. The steps and the path fit's progress go to stderr; "
            "OpenSim's opensim.log is not written."
        ),
    )
    p.add_argument("osim", metavar="FILE.osim", type=_file_path, help="the OpenSim model file")
    p.add_argument(
        "-o", "--output", metavar="OUT.json", type=_file_path,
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

    def progress(step: str) -> None:  # on stderr, so that stdout stays the summary
        print(f"pmfc import-osim: [{time.perf_counter() - t0:6.1f} s] {step}", file=sys.stderr, flush=True)

    model = osim_io.convert(args.osim, out, progress=progress, **kwargs)
    elapsed = time.perf_counter() - t0
    progress(f"done, wrote {out}")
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
    print("  (how far the fitted polynomials miss OpenSim's own moment arms and lengths at random postures not "
          "used in the fit: rms over all muscles, the worst muscle's 90th percentile, the largest miss; "
          "per muscle: metadata['path_fit']['muscles'] in the file)")
    return 0



# -- import-mujoco ----------------------------------------------------------------------
def _add_import_mujoco(sub: Any) -> None:
    p = sub.add_parser(
        "import-mujoco",
        help="convert a MuJoCo model (MJCF .xml) into a pmfc model file (.json)",
        description=(
            "Import a MuJoCo model with pmfc.io.mujoco (needs the extra 'pmfc[mujoco]') and write it as a "
            "pmfc model file: hinge joints become coordinates, actuators with tendons muscles, and their "
            "lengths and moment arms are fitted by polynomials (or, with --geometric, kept as MuJoCo's exact "
            "paths). The held-out fit errors are printed and stored in the file's metadata."
        ),
        epilog="example: pmfc import-mujoco arm.xml --coordinates shoulder,elbow --fixed finger=40 "
               "--hand hand_site -o arm.json",
    )
    p.add_argument("mjcf", metavar="FILE.xml", type=_file_path, help="the MJCF model file")
    p.add_argument("-o", "--output", metavar="OUT.json", type=_file_path,
                   help="model file to write (default: FILE.json in the current folder)")
    p.add_argument("--coordinates", metavar="J1,J2,...",
                   help="MuJoCo hinge joints that become coordinates, in order (default: every free hinge)")
    p.add_argument("--fixed", metavar="JOINT=DEG,...", help="held angles [deg] of joints that are not coordinates")
    p.add_argument("--muscles", metavar="A1,A2,...", help="MuJoCo actuators that become muscles (default: all "
                                                          "with a tendon)")
    p.add_argument("--flip", metavar="J1,J2,...", help="joints whose sign pmfc reverses (q = -qpos)")
    p.add_argument("--hand", metavar="SITE", help="the site where a hand force acts")
    p.add_argument("--name", help="model name (default: the MuJoCo model's name)")
    p.add_argument("--max-degree", type=int, metavar="D", help="largest polynomial degree tried (default 20)")
    p.add_argument("--samples", type=int, metavar="N", help="training postures per muscle group (default 1600)")
    p.add_argument("--holdout", type=int, metavar="N", help="held-out postures per muscle group (default 400)")
    p.add_argument("--geometric", choices=("off", "misses", "all"),
                   help="where to keep MuJoCo's exact tendon path (sites, spheres, cylinders) instead of a fitted "
                        "length: nowhere, muscles whose fit misses a held-out moment arm by > 1 mm (default), or "
                        "every muscle (slower to evaluate, exact)")
    p.set_defaults(func=_cmd_import_mujoco)


def _cmd_import_mujoco(args: argparse.Namespace) -> int:
    import numpy as np

    from .io import mujoco as mj_io

    kwargs: dict[str, Any] = {k: getattr(args, k) for k in ("name", "max_degree", "samples", "holdout", "geometric")
                              if getattr(args, k) is not None}
    for key in ("coordinates", "muscles", "flip"):
        if getattr(args, key) is not None:
            kwargs[key] = _name_list(getattr(args, key), f"--{key}")
    if args.hand is not None:
        kwargs["hand"] = args.hand
    if args.fixed is not None:
        fixed: dict[str, float] = {}
        seen: dict[str, str] = {}
        for item, joint, value in _items(args.fixed, "--fixed", "JOINT=DEG,...", "degrees"):
            _once(seen, joint, item, "--fixed", "joint")
            fixed[joint] = float(np.radians(_number(value, "--fixed", joint, "degrees")))
        kwargs["fixed"] = fixed
    if not args.mjcf.is_file():
        raise ValueError(f"{args.mjcf}: no such MJCF file")
    out = args.output if args.output is not None else Path(args.mjcf.stem + ".json")
    t0 = time.perf_counter()
    model = mj_io.convert(args.mjcf, out, **kwargs)
    elapsed = time.perf_counter() - t0
    print(f"wrote {out} ({elapsed:.1f} s)")
    print(f"  model {model.name!r}: {model.n_coordinates} coordinates {list(model.coordinates)}")
    print(f"  {model.n_muscles} muscles: {', '.join(model.muscles)}")
    fit = model.metadata.get("path_fit", {}).get("holdout_summary")
    if fit:
        print("  held-out fit errors: moment arms rms {:.3f} mm, max {:.3f} mm ({}); lengths max {:.3f} mm".format(
            1e3 * fit["moment_arm_rms_m"], 1e3 * fit["moment_arm_max_m"], fit["worst_moment_arm"],
            1e3 * fit["length_max_m"]))
    return 0


# -- models -----------------------------------------------------------------------------
def _add_models(sub: Any) -> None:
    p = sub.add_parser(
        "models", help="list the bundled models with their coordinates and muscles",
        description="List the models bundled with pmfc (pmfc.list_models()), with their coordinates, "
                    "ranges of motion [deg], muscles and source.",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_models)


def _cmd_models(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from .bundled import list_models, load_model

    rows = []
    for name in list_models():
        m = load_model(name)
        rows.append({
            "name": name,
            "coordinates": {c: np.degrees(m.ranges[i]).round(2).tolist() for i, c in enumerate(m.coordinates)},
            "muscles": list(m.muscles),
            "dynamics": m.has_dynamics,
            "source": m.metadata.get("source", ""),
            "license": m.metadata.get("license", ""),
        })
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        print(f"{r['name']}: {len(r['coordinates'])} coordinates, {len(r['muscles'])} muscles"
              f"{', with dynamics' if r['dynamics'] else ''} (source {r['source'] or '?'}, "
              f"licence {r['license'] or '?'})")
        for c, (lo, hi) in r["coordinates"].items():
            print(f"  {c:24s} [{lo:g}, {hi:g}] deg")
        print("  muscles: " + " ".join(r["muscles"]))
    return 0


# -- estimate ---------------------------------------------------------------------------
def _load_model_arg(spec: str) -> Any:
    """A bundled model name or a model file path."""
    from .bundled import list_models, load_model
    from .model import Model

    if spec in list_models() or not (spec.endswith(".json") or Path(spec).exists()):
        return load_model(spec)
    return Model.from_file(spec)


def _resolve(name: str, names: Sequence[str], kind: str) -> int:
    """Index of ``name`` in ``names``: exact, else the one name containing it."""
    from .errors import UnknownNameError

    if name in names:
        return list(names).index(name)
    hits = [i for i, n in enumerate(names) if name.lower() in n.lower()]
    if len(hits) == 1:
        return hits[0]
    raise UnknownNameError(kind, name, names)


def _number(value: str, option: str, name: str, unit: str) -> float:
    """``float(value)``; anything else is a usage error naming the option and the name."""
    try:
        v = float(value)
    except ValueError:
        raise _UsageError(option, f"{name!r} needs a number ({unit}), got {value!r}") from None
    if not math.isfinite(v):
        raise _UsageError(option, f"{name!r} needs a finite number ({unit}), got {value!r}")
    return v


def _per_coordinate(text: str, model: Any, what: str, unit: str) -> dict[int, float]:
    """Parse ``name=value,name=value`` into {coordinate index: value}.

    Names may be abbreviated; a malformed item, or a coordinate given twice (once
    abbreviated, say), is a usage error.
    """
    option = f"--{what}"
    out: dict[int, float] = {}
    seen: dict[str, str] = {}
    for item, key, value in _items(text, option, "NAME=VALUE,...", unit):
        v = _number(value, option, key, unit)
        i = _resolve(key, model.coordinates, "coordinate")
        _once(seen, model.coordinates[i], item, option, "coordinate")
        out[i] = v
    return out


def _finite_float(text: str) -> float:
    """Read a finite number, an argparse type (``nan`` and ``inf`` are usage errors too)."""
    v = float(text)  # a ValueError is argparse's "invalid _finite_float value"
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


_finite_float.__name__ = "float"  # argparse names the type in its message: "invalid float value: 'x'"


def _file_path(text: str) -> Path:
    """A file path, an argparse type: an empty or blank one is a usage error (Path('') is '.')."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a file name, got an empty one")
    return Path(text)


_file_path.__name__ = "path"


def _add_task_args(p: argparse.ArgumentParser) -> None:
    """Model, posture and task-torque options shared by estimate and plan."""
    p.add_argument("--model", default="arm26", help="bundled model name or model file (default arm26)")
    p.add_argument("--posture", metavar="NAME=DEG,...",
                   help="joint angles [deg]; names may be abbreviated (elbow=90), each given once; others at the "
                        "default posture")
    p.add_argument("--hand-load", type=_finite_float, metavar="N",
                   help="weight held in the hand [N], pulling along gravity")
    p.add_argument("--hand-force", metavar="FX,FY,FZ", help="force on the hand [N], world frame")
    p.add_argument("--torque", metavar="NAME=NM,...",
                   help="joint torques [N·m] instead of the model's dynamics (for models without a skeleton)")


def _task(args: argparse.Namespace) -> tuple[Any, Any, Any, Any]:
    """(model, q [rad], tau [N·m], hand force [N] or None) from the shared options."""
    import numpy as np

    model = _load_model_arg(args.model)
    q = np.array(model.default_posture, dtype=float)
    if args.posture is not None:
        for i, deg in _per_coordinate(args.posture, model, "posture", "degrees").items():
            _in_range(model, i, deg, deg)
            q[i] = np.radians(deg)
    if args.torque is not None:
        if args.hand_load is not None or args.hand_force is not None:
            raise _UsageError("--torque", "not allowed with --hand-load/--hand-force (--torque replaces the "
                                          "model's dynamics)")
        tau = np.zeros(model.n_coordinates)
        for i, v in _per_coordinate(args.torque, model, "torque", "N·m").items():
            tau[i] = v
        return model, q, tau, None
    force = _hand_force(args, model)
    return model, q, model.joint_torques(q, hand_force=force), force


def _hand_force(args: argparse.Namespace, model: Any) -> Any:
    """The force on the hand [N], world frame, from ``--hand-force`` and ``--hand-load`` (zero without them)."""
    import numpy as np

    force = np.zeros(3)
    if args.hand_force is not None:
        parts = args.hand_force.split(",")
        try:
            if len(parts) != 3:
                raise ValueError
            values = [float(x) for x in parts]
            if not all(math.isfinite(v) for v in values):
                raise ValueError
        except ValueError:
            raise _UsageError("--hand-force", f"expected three numbers FX,FY,FZ [N], got {args.hand_force!r}") \
                from None
        force += np.array(values)
    if args.hand_load is not None:
        g = np.asarray(model.gravity if model.gravity is not None else [0.0, -1.0, 0.0])
        force += args.hand_load * g / np.linalg.norm(g)
    return force


def _in_range(model: Any, i: int, low_deg: float, high_deg: float) -> None:
    """A ValueError, in degrees and naming ``--posture``, for angles outside coordinate ``i``'s range of motion."""
    lo, hi = (math.degrees(float(v)) for v in model.ranges[i])
    tol = math.degrees(1e-9)  # Model.check_posture's
    bad = [v for v in (low_deg, high_deg) if not lo - tol <= v <= hi + tol]
    if bad:
        given = f"{low_deg:g}°" if low_deg == high_deg else f"{low_deg:g}° to {high_deg:g}°"
        raise ValueError(f"--posture: {model.coordinates[i]!r} at {given} is outside its range of motion "
                         f"[{lo:.4g}°, {hi:.4g}°]")


def _range_of_motion_message(e: RangeOfMotionError) -> str:
    """A RangeOfMotionError in degrees (the command line's unit), from its fields."""
    where = f" ({e.also})" if e.also else ""
    where += f" at frame {e.frame}" if e.frame is not None else ""
    when = f" at t = {e.time:.4g} s" if e.time is not None else ""
    return (f"joint {e.joint}{where}{when} is at {math.degrees(e.value):.4g}°, outside its range of motion "
            f"[{math.degrees(e.lower):.4g}°, {math.degrees(e.upper):.4g}°]")


#: The library's target suggestions in Python syntax, and their ``--target`` form.
_PY_TARGETS = (
    (re.compile(r"\{'([^']+)': pmfc\.Force\(([^)]*)\)\} \[N\] or pmfc\.Activation\(([^)]*)\)"),
     lambda m: f"--target {m[1]}={float(m[2]):g}N (a force) or --target {m[1]}={float(m[3]):g}act (an activation)"),
    (re.compile(r"\(?pmfc\.Force or pmfc\.Activation\)?"), lambda m: "NAME=FORCEN or NAME=ACTIVATIONact"),
    (re.compile(r"pmfc\.Force\(newtons\)"), lambda m: "NAME=FORCEN"),
    (re.compile(r"pmfc\.Activation\(values?\)"), lambda m: "NAME=ACTIVATIONact"),
)


def _cli_targets(message: str) -> str:
    """A target error's message with its Python-syntax suggestions in ``--target`` syntax.

    :class:`pmfc.targets.TargetError` carries no fields to format from, so its known
    suggestions are rewritten; anything else is left as it is.
    """
    for pattern, repl in _PY_TARGETS:
        message = pattern.sub(repl, message)
    return message


def _describe_task(model: Any, q: Any, tau: Any, force: Any) -> list[str]:
    import numpy as np

    posture = ", ".join(f"{c} {np.degrees(v):g}°" for c, v in zip(model.coordinates, q, strict=True))
    lines = [f"model {model.name}: {posture}"]
    if force is not None:
        lines.append(f"hand force {np.round(force, 6).tolist()} N (world frame)")
    lines.append("joint torques: " + ", ".join(f"{c} {t:.4f} N·m" for c, t in
                                                 zip(model.coordinates, tau, strict=True)))
    return lines


def _add_estimate(sub: Any) -> None:
    p = sub.add_parser(
        "estimate",
        help="estimate the muscle forces of a static posture or of every frame of a motion (Crowninshield's "
             "criterion)",
        description=(
            "Estimate muscle forces with pmfc.estimate: min sum (f/PCSA)^r subject to A(q) f = tau, "
            "a_min fmax <= f <= fmax, where tau is the model's gravity torque plus a hand load (or the torque "
            "given with --torque) at one posture (--posture), or, with --motion, the inverse dynamics of every "
            "frame of an OpenSim motion (.mot/.sto: angles, and their speeds and accelerations from quintic "
            "splines as OpenSim's AnalyzeTool computes them, after --lowpass), estimated in batches of "
            f"{_BATCH_FRAMES} frames (a progress bar on stderr when it is a terminal and the run takes more than "
            "2 s). With --physiology the capacities fmax are OpenSim's (Thelen force-length-velocity and "
            "pennation, the fibre velocities from the motion's speeds), as in its StaticOptimization with "
            "use_muscle_physiology. Angles in degrees on the command line (in a motion file, in the unit its "
            "header gives, read as OpenSim reads it), torques in N·m, forces in N.\n"
            "With --motion the forces go to -o FILE.sto (OpenSim storage: time [s], then one column per muscle "
            "[N]) and the activations (force / capacity, as StaticOptimization's _activation.sto) to "
            "--activations FILE.sto; --plot draws the forces over time, --json prints time, muscles, forces, "
            "activations, torques, a certified flag per frame and the solver, --csv one row per frame (time "
            "and forces). Otherwise it prints a summary: the frames and their time span, each muscle's "
            "largest and mean force and largest activation, how many frames the KKT certificate passed, the "
            "solver."
        ),
        epilog="examples:\n"
               "  pmfc estimate --model arm26 --posture shoulder=0,elbow=90 --hand-load 19.8\n"
               "  pmfc estimate --model arm26 --motion arm26_InverseKinematics.mot --lowpass 6 --physiology "
               "--min-activation 0.01 -o forces.sto --activations activations.sto --plot forces.png\n"
               "  (the second: the settings of OpenSim's arm26 StaticOptimization setup as OpenSim 4.6 runs it, "
               "its floor at 0.01)",
    )
    _add_task_args(p)
    p.add_argument("--motion", metavar="FILE.mot", type=_file_path,
                   help="estimate every frame of this OpenSim motion (coordinates file, .mot or .sto) instead "
                        "of one posture: it must have a column for each of the model's coordinates; not with "
                        "--posture or --torque (the torques come from the motion by inverse dynamics, with "
                        "--hand-load/--hand-force applied at every frame)")
    p.add_argument("--lowpass", type=_positive_float, metavar="HZ",
                   help="with --motion: low-pass the angles at HZ [Hz] first, as OpenSim's "
                        "lowpass_cutoff_frequency_for_coordinates (arm26's setups use 6); default none")
    p.add_argument("--range-tol", type=_range_tol, metavar="RAD",
                   help="with --motion: how far [rad] a frame's angle may lie outside the coordinate's range of "
                        "motion and still be used, in [0, 0.1] (default 1e-9); a filtered motion can leave a "
                        "range by a hair")
    p.add_argument("--physiology", action="store_true",
                   help="scale each muscle's capacity by Thelen force-length-velocity and pennation (the model "
                        "must carry muscle physiology, as arm26 does); the fibre velocities come from the "
                        "motion's speeds, a posture is taken at rest (isometric)")
    p.add_argument("--min-activation", type=_activation_floor, default=0.0, metavar="A",
                   help="activation floor a_min in [0, 1): every force at least A times its capacity (OpenSim's "
                        "min_control; OpenSim 4.6 uses 0.01 for Thelen muscles, so give 0.01 to compare with its "
                        "StaticOptimization); default 0")
    p.add_argument("--exponent", type=_finite_float, default=2.0, help="criterion exponent r in (1, 10] (default 2)")
    p.add_argument("--solver", help="first backend to try (default: pmfc's Newton method)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print JSON")
    out.add_argument("--csv", action="store_true",
                     help="print CSV (one row per muscle; with --motion one row per frame: time [s], forces [N])")
    p.add_argument("-o", "--output", metavar="FILE.sto", type=_file_path,
                   help="with --motion: write the forces [N] over time as an OpenSim storage file (time, then "
                        "one column per muscle)")
    p.add_argument("--activations", metavar="FILE.sto", type=_file_path,
                   help="with --motion: write the activations (force / capacity) over time as an OpenSim "
                        "storage file")
    p.add_argument("--plot", metavar="FILE.png", type=_file_path,
                   help="also draw the forces: a bar chart (a posture) or one line per muscle over time (--motion)")
    p.set_defaults(func=_cmd_estimate)


def _positive_float(text: str) -> float:
    """A cut-off frequency [Hz]: finite and > 0 (an argparse type)."""
    v = _finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a cut-off frequency > 0 [Hz], got {text!r}")
    return v


def _range_tol(text: str) -> float:
    """A range tolerance [rad] in [0, 0.1] (an argparse type; pmfc.estimate's range_tol)."""
    v = _finite_float(text)
    if not 0.0 <= v <= 0.1:
        raise argparse.ArgumentTypeError(f"expected a tolerance in [0, 0.1] rad, got {text!r}")
    return v


def _activation_floor(text: str) -> float:
    """An activation floor in [0, 1) (an argparse type; pmfc.estimate's min_activation)."""
    v = _finite_float(text)
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"expected an activation in [0, 1), got {text!r}")
    return v


for _type in (_positive_float, _range_tol, _activation_floor):
    _type.__name__ = "float"  # argparse's "invalid float value: 'x'"

#: Frames per pmfc.estimate call with ``--motion`` (the progress bar's step).
_BATCH_FRAMES = 200


def _check_estimate_options(args: argparse.Namespace) -> None:
    """The options of a posture and those of a motion do not mix: usage errors naming the option."""
    if args.motion is None:
        for option, value in (("-o/--output", args.output), ("--activations", args.activations),
                              ("--lowpass", args.lowpass), ("--range-tol", args.range_tol)):
            if value is not None:
                raise _UsageError(option, "needs --motion FILE.mot (a posture's forces: the summary, --json or "
                                          "--csv)" if option in ("-o/--output", "--activations") else
                                          "needs --motion FILE.mot (it applies to a motion's frames)")
        return
    for option, value in (("--posture", args.posture), ("--torque", args.torque)):
        if value is not None:
            raise _UsageError(option, "not allowed with --motion (the motion gives the postures, and inverse "
                                      "dynamics their torques)")


def _cmd_estimate(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from .estimation import estimate

    _check_estimate_options(args)
    if args.motion is not None:
        return _cmd_estimate_motion(args)
    model, q, tau, force = _task(args)
    est = estimate(model, q, tau, physiology=args.physiology, min_activation=args.min_activation,
                   exponent=args.exponent, solver=args.solver)
    if args.plot is not None:
        from .plot import muscle_forces

        _save_figure(muscle_forces(est).figure, args.plot)
    if args.json:
        print(json.dumps({
            "model": model.name, "posture_deg": dict(zip(model.coordinates, np.degrees(q).tolist(), strict=True)),
            "hand_force_N": None if force is None else force.tolist(),
            "tau_Nm": dict(zip(model.coordinates, est.tau.tolist(), strict=True)),
            "forces_N": dict(zip(model.muscles, est.forces.tolist(), strict=True)),
            "activations": dict(zip(model.muscles, est.activations.tolist(), strict=True)),
            "solver": est.solver, "kkt": {k: float(getattr(est.kkt, k)) for k in
                                          ("primal", "bounds", "stationarity", "dual", "complementarity")},
            "certified": est.kkt.ok,
        }, indent=1))
        return 0
    if args.csv:
        print("muscle,force_N,activation,fmax_N")
        for j, m in enumerate(model.muscles):
            print(f"{m},{est.forces[j]:.9g},{est.activations[j]:.9g},{est.fmax[j]:.9g}")
        return 0
    print("\n".join(_describe_task(model, q, est.tau, force)))
    print(est.table())
    print(f"solver {est.solver}; {est.kkt}")
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0


def _save_figure(fig: Any, path: Path) -> None:
    """``fig`` as ``path`` (PNG, or the format of its ending); a file that cannot be written names ``--plot``."""
    try:
        fig.savefig(path, dpi=120, bbox_inches="tight")
    except OSError as e:
        raise ValueError(f"--plot: cannot write {path}: {e.strerror or e}") from None
    except ValueError as e:  # matplotlib: an ending it has no format for
        raise _UsageError("--plot", f"{path}: {e}") from None
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def _cmd_estimate_motion(args: argparse.Namespace) -> int:
    """``pmfc estimate --motion``: every frame's forces, written (-o, --activations), drawn, printed."""
    import json

    import numpy as np

    from .io.storage import write_storage

    model = _load_model_arg(args.model)
    if not model.has_dynamics:
        raise ValueError(f"--motion: model {model.name!r} has no skeleton, so the joint torques of a motion "
                         "cannot be computed (inverse dynamics); give a model with dynamics, such as arm26")
    given = args.hand_load is not None or args.hand_force is not None
    force = _hand_force(args, model) if given else None
    motion = _read_motion_arg(args.motion, args.lowpass, model)
    tol = 1e-9 if args.range_tol is None else args.range_tol
    _motion_in_range(model, motion, tol)
    tau = model.joint_torques(motion.q, motion.qd, motion.qdd, hand_force=force, range_tol=tol)
    t0 = time.perf_counter()
    est = _estimate_frames(model, motion, tau, args, tol)
    elapsed = time.perf_counter() - t0
    passed = np.asarray(est.kkt.passed(), dtype=bool)
    written = []
    for path, values, what in ((args.output, est.forces, "force"), (args.activations, est.activations,
                                                                     "activation")):
        if path is not None:
            try:
                write_storage(path, motion.time, model.muscles, values, name=f"pmfc_estimate_{what}")
            except OSError as e:
                option = "-o/--output" if what == "force" else "--activations"
                raise ValueError(f"{option}: cannot write {path}: {e.strerror or e}") from None
            written.append(f"wrote {path} ({len(motion)} frames, {model.n_muscles} muscle {what}s"
                           f"{' [N]' if what == 'force' else ''})")
    if args.plot is not None:
        from .plot import muscle_forces_over_time

        _save_figure(muscle_forces_over_time(est, motion.time).figure, args.plot)
        written.append(f"wrote {args.plot}")
    if args.json:
        print(json.dumps({
            "model": model.name, "motion": str(args.motion), "lowpass_Hz": motion.lowpass,
            "physiology": bool(args.physiology), "min_activation": args.min_activation,
            "hand_force_N": None if force is None else force.tolist(),
            "coordinates": list(model.coordinates), "muscles": list(model.muscles),
            "time_s": motion.time.tolist(), "q_deg": np.degrees(motion.q).tolist(), "tau_Nm": est.tau.tolist(),
            "forces_N": est.forces.tolist(), "activations": est.activations.tolist(),
            "certified": passed.tolist(), "all_certified": bool(passed.all()), "solver": est.solver,
        }, indent=1))
        return 0
    if args.csv:
        print(",".join(["time_s", *(f"{m}_N" for m in model.muscles)]))
        for t, row in zip(motion.time, est.forces, strict=True):
            print(",".join(format(float(v), ".9g") for v in (t, *row)))
        return 0
    print("\n".join(_describe_motion(args, model, motion, est, force, passed)))
    print(f"solver {est.solver}; {len(motion)} frames estimated in {elapsed:.2f} s")
    for line in written:
        print(line)
    return 0


def _read_motion_arg(path: Path, lowpass: float | None, model: Any) -> Any:
    """``--motion``'s file read for ``model``'s coordinates; its errors (and warnings) say ``--motion``."""
    import warnings

    from .errors import ModelFileError
    from .io.storage import read_motion

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            motion = read_motion(path, lowpass=lowpass, coordinates=model)
    except ModelFileError as e:
        where = "" if e.field == "<file>" else f" ({e.field})"
        raise ValueError(f"--motion {path}{where}: {e.problem}") from None
    except PmfcError as e:  # a coordinate of the model that the file has no column for
        raise ValueError(f"--motion: {e} (model {model.name!r} needs the columns "
                         f"{', '.join(model.coordinates)})") from None
    for w in caught:
        option = "--lowpass: " if "lowpass" in str(w.message) else ""
        print(f"pmfc estimate: warning: {option}{w.message}", file=sys.stderr)
    return motion


def _motion_in_range(model: Any, motion: Any, tol: float) -> None:
    """A ValueError, in degrees, naming the frame, its time and ``--range-tol``, for a frame outside a range."""
    import numpy as np

    lo, hi = model.ranges[:, 0], model.ranges[:, 1]
    out = (motion.q < lo - tol) | (motion.q > hi + tol)
    if not out.any():
        return
    t, i = (int(k) for k in np.argwhere(out)[0])
    value = float(motion.q[t, i])
    excess = max(lo[i] - value, value - hi[i])
    frames = int(out.any(axis=1).sum())
    worst = float(np.max(np.maximum(lo - motion.q, motion.q - hi)))  # over every frame and coordinate
    need = float(f"{worst:.1g}") * 2
    hint = (f"; --range-tol {need:g} [rad] accepts it (a filtered motion can leave a range by a hair)"
            if need <= 0.1 else f"; up to {worst:.3g} rad out, more than --range-tol allows (0.1 rad): is the "
                                f"motion this model's?")
    raise ValueError(
        f"--motion: {model.coordinates[i]!r} at frame {t} (t = {motion.time[t]:.6g} s) is at "
        f"{math.degrees(value):.6g}°, outside its range of motion [{math.degrees(lo[i]):.4g}°, "
        f"{math.degrees(hi[i]):.4g}°] by {excess:.3g} rad ({math.degrees(excess):.3g}°)"
        + (f"; {frames} frames are outside a range, by up to {worst:.3g} rad" if frames > 1 else "") + hint)


def _stderr_is_terminal() -> bool:
    return sys.stderr.isatty()


def _estimate_frames(model: Any, motion: Any, tau: Any, args: argparse.Namespace, tol: float) -> Any:
    """pmfc.estimate of every frame, :data:`_BATCH_FRAMES` at a time, with a progress bar on a terminal.

    Infeasible frames are gathered over all batches into one error naming their frames
    (in the whole motion) and times.
    """
    import numpy as np
    from tqdm import tqdm

    from .errors import InfeasibleTorqueError
    from .estimation import estimate

    T = len(motion)
    parts, failed = [], []
    # On a terminal, as pmfc sweep: shown once the run has taken 2 s, at once for a motion of many batches.
    with tqdm(total=T, desc="pmfc estimate", unit="frame", file=sys.stderr, leave=False,
              disable=not _stderr_is_terminal(), delay=0.0 if T > 5 * _BATCH_FRAMES else 2.0) as bar:
        for a in range(0, T, _BATCH_FRAMES):
            s = slice(a, min(a + _BATCH_FRAMES, T))
            try:
                parts.append(estimate(model, motion.q[s], tau[s], qd=motion.qd[s] if args.physiology else None,
                                      physiology=args.physiology, min_activation=args.min_activation,
                                      range_tol=tol, exponent=args.exponent, solver=args.solver))
            except InfeasibleTorqueError as e:
                assert e.frames is not None  # a batch's error names its frames
                failed.append((e.frames + a, e))
            bar.update(s.stop - s.start)
    if failed:
        frames = np.concatenate([f for f, _ in failed])
        error = InfeasibleTorqueError(model.coordinates, np.concatenate([x.tau for _, x in failed]),
                                      np.concatenate([x.shortfall for _, x in failed]), frames=frames,
                                      floor=any(x.floor for _, x in failed))
        message = re.sub(r"frame (\d+):", lambda m: f"frame {m[1]} (t = {motion.time[int(m[1])]:.6g} s):",
                         str(error))
        raise ValueError(f"--motion: {message}" + ("; a lower --min-activation may help" if error.floor else ""))
    return _concatenate(parts)


def _concatenate(parts: list[Any]) -> Any:
    """Batch estimates of consecutive frames as one, its solver ``"newton"`` or ``"newton (998), daqp (2)"``."""
    import dataclasses
    from collections import Counter

    import numpy as np

    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def cat(name: str, frames_axis: bool = True) -> Any:
        values = [getattr(p, name) for p in parts]
        return np.concatenate(values) if frames_axis else values[0]

    counts: Counter[str] = Counter()
    for p in parts:
        for item in p.solver.split(", "):
            m = re.fullmatch(r"(.+) \((\d+)\)", item)
            counts[m[1] if m else item] += int(m[2]) if m else len(p)
    solver = next(iter(counts)) if len(counts) == 1 else ", ".join(f"{k} ({v})" for k, v in counts.items())
    report = first.kkt
    kkt = dataclasses.replace(report, **{
        f.name: np.concatenate([np.broadcast_to(getattr(p.kkt, f.name), (len(p),)) for p in parts])
        for f in dataclasses.fields(report) if f.name != "tol"})
    per_frame = {"q", "tau", "forces", "activations", "eta", "active_set", "objective"}
    per_frame |= {n for n, nd in (("moment_arms", 3), ("pcsa", 2), ("fmax", 2)) if getattr(first, n).ndim == nd}
    return dataclasses.replace(first, kkt=kkt, solver=solver, **{n: cat(n) for n in per_frame})


def _describe_motion(args: argparse.Namespace, model: Any, motion: Any, est: Any, force: Any,
                     passed: Any) -> list[str]:
    """The summary of a motion's estimate: the task, each muscle's largest and mean force, the certificate."""
    import numpy as np

    T = len(motion)
    lowpass = f", low-passed at {motion.lowpass:g} Hz" if motion.lowpass is not None else ""
    lines = [f"model {model.name}, motion {args.motion}{lowpass}: {T} frames, t = {motion.time[0]:.6g} to "
             f"{motion.time[-1]:.6g} s",
             "joint torques: inverse dynamics of the motion"
             + (f", hand force {np.round(force, 6).tolist()} N (world frame) at every frame" if force is not None
                else ""),
             "capacities: " + ("fmax scaled by force-length-velocity and pennation (--physiology)"
                               if args.physiology else "fmax (no --physiology)")
             + (f"; activation floor {args.min_activation:g}" if args.min_activation else "")]
    w = max(len("muscle"), *(len(m) for m in model.muscles))
    lines.append(f"{'muscle':<{w}}  {'max [N]':>10}  {'mean [N]':>10}  {'max act.':>8}")
    peak, mean, act = est.forces.max(axis=0), est.forces.mean(axis=0), est.activations.max(axis=0)
    for j, m in enumerate(model.muscles):
        lines.append(f"{m:<{w}}  {peak[j]:10.3f}  {mean[j]:10.3f}  {act[j]:8.4f}")
    n_ok = int(passed.sum())
    if n_ok == T:
        lines.append(f"certificate: all {T} frames certified; {est.kkt}")
    else:
        bad = int(np.flatnonzero(~passed)[0])
        lines.append(f"certificate: {T - n_ok} of {T} frames NOT certified (first: frame {bad}, t = "
                     f"{motion.time[bad]:.6g} s); {est.kkt}")
    return lines


# -- plan -------------------------------------------------------------------------------
def _nontarget(args: argparse.Namespace, model: Any) -> Any:
    """``--nontarget``, or the weights of ``--weight NAME=W`` (the weighted change)."""
    if not args.weight:
        return args.nontarget
    if args.nontarget != "min_change":
        raise _UsageError("--weight", f"not allowed with --nontarget {args.nontarget} (--weight weights "
                                      "min_change)")
    weights: dict[str, float] = {}
    seen: dict[str, str] = {}
    for text in args.weight:
        name, sep, value = (t.strip() for t in text.partition("="))
        if not sep or not name or not value:
            raise _UsageError("--weight", f"expected NAME=W with a number W >= 0, got {text!r}")
        w = _number(value, "--weight", name, "a weight W >= 0")
        muscle = model.muscles[_resolve(name, model.muscles, "muscle")]
        _once(seen, muscle, text, "--weight", "muscle")
        weights[muscle] = w
    return weights


def _parse_target(text: str, model: Any) -> tuple[str, Any]:
    """``NAME=RATIO``, ``NAME=120N`` (a force) or ``NAME=0.2act`` (an activation)."""
    from .planning.targets import Activation, Force

    form = "NAME=RATIO, NAME=FORCEN or NAME=ACTIVATIONact"
    name, sep, value = (t.strip() for t in text.partition("="))
    if not sep or not name:
        raise _UsageError("--target", f"expected {form}, got {text!r}")
    if not value:
        raise _UsageError("--target", f"{name!r} has no value in {text!r}: expected {form}")
    muscle = model.muscles[_resolve(name, model.muscles, "muscle")]
    try:
        if value.lower().endswith("act"):
            v, kind = float(value[:-3]), "act"
        elif value.upper().endswith("N"):
            v, kind = float(value[:-1]), "N"
        else:
            v, kind = float(value), ""
        if not math.isfinite(v):
            raise ValueError
    except ValueError:
        raise _UsageError("--target", f"{name!r}: expected a ratio (0.5), a force (120N) or an activation (0.2act), "
                                      f"got {value!r}") from None
    if v < 0:  # a usage error, as a value that is not a number is
        what = {"act": "an activation", "N": "a force [N]", "": "a ratio"}[kind]
        raise _UsageError("--target", f"{name!r}: {what} must be >= 0, got {value!r}")
    return muscle, Activation(v) if kind == "act" else Force(v) if kind == "N" else v


def _targets(texts: Sequence[str], model: Any, parse: Callable[[str, Any], tuple[str, Any]]) -> dict[str, Any]:
    """``{muscle: target}`` of the ``--target`` options.

    A muscle given twice (once abbreviated, say) is a usage error.
    """
    out: dict[str, Any] = {}
    seen: dict[str, str] = {}
    for text in texts:
        muscle, target = parse(text, model)
        _once(seen, muscle, text, "--target", "muscle")
        out[muscle] = target
    return out


def _load_device_arg(spec: str, model: Any) -> Any:
    """A bundled device name or a device file path; a file that names no model is attached to ``model``.

    A device made for another model is an error: its attachment points name that
    model's segments.
    """
    import json

    from .bundled import list_devices, load_device, load_model
    from .io.devicefile import read_device

    if spec in list_devices() or not (spec.endswith(".json") or Path(spec).exists()):
        device = load_device(spec)
    else:
        try:
            doc = json.loads(Path(spec).read_text())
        except (OSError, ValueError):
            doc = {}
        own = isinstance(doc, dict) and ("model" in doc or "skeleton" in doc)
        device = read_device(spec, kinematics=None if own else model, resolve_model=load_model)
    if device.model is not None and device.model != model.name:
        raise ValueError(f"device {device.name!r} fits model {device.model!r}, not {model.name!r} "
                         f"(give --model {device.model})")
    return device


def _add_plan(sub: Any) -> None:
    p = sub.add_parser(
        "plan",
        help="plan the assist torque that makes target muscles carry target loads",
        description=(
            "Plan with pmfc.plan: the device torque for which the wearer's own optimal response gives the "
            "target muscles their target forces, or a proof that none exists (with the reasons and, with "
            "--relax, the nearest plan). Prints the verdict, the torques [N·m], the device's actuator forces "
            "[N] and pressures [Pa], and the rate of change of every muscle."
        ),
        epilog="example: pmfc plan --posture elbow=90 --hand-load 19.8 --target BIClong=0.9 --device orthosis4",
    )
    _add_task_args(p)
    p.add_argument("--target", action="append", default=[], metavar="NAME=VALUE", required=True,
                   help="a target: ratio to the nominal force (BRA=0.5), a force (BRA=120N) or an activation "
                        "(BRA=0.2act); repeat for several")
    p.add_argument("--device", help="bundled device name or device file (default: an ideal device on every joint)")
    p.add_argument("--relax", action="store_true", help="return the nearest plan when the targets cannot be met")
    p.add_argument("--nontarget", default="min_change", choices=("min_change", "relative", "min_assist"),
                   help="what to minimise among the plans that hit the targets (default min_change)")
    p.add_argument("--weight", action="append", default=[], metavar="NAME=W",
                   help="weight a non-target muscle's change (min_change weighted; others weigh 1, 0 leaves a "
                        "muscle free); repeat for several")
    p.add_argument("--exact", action="store_true", help="search every pattern for the global optimum")
    p.add_argument("--method", default="auto", choices=("auto", "regions", "search"),
                   help="regions: from the posture's region map, an exact verdict and the global optimum "
                        "(slower to build than one search: seconds to minutes on 50-muscle models); search: the "
                        "pattern search; auto (default): the search")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", metavar="FILE.png", type=_file_path,
                   help="draw the rate of change of every muscle (Fig. 7)")
    p.set_defaults(func=_cmd_plan)


def _cmd_plan(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from .planning import plan

    model, q, tau, force = _task(args)
    targets = _targets(args.target, model, _parse_target)
    device = _load_device_arg(args.device, model) if args.device else None
    result = plan(model, q, tau, targets, device=device, relax=args.relax, nontarget=_nontarget(args, model),
                  exact=args.exact, method=args.method)
    assert not isinstance(result, list)
    if args.plot is not None:
        from .plot import rate_of_change

        rate_of_change(result).figure.savefig(args.plot, dpi=120, bbox_inches="tight")
    ver = result.certificate.get("verification")  # ok wherever it ran: a failed check raises (status 1)
    met = result.feasible
    if args.json:
        print(json.dumps({
            "model": model.name, "device": args.device, "status": result.status, "feasible": result.feasible,
            "targets_met": met,
            "reasons": list(result.reasons),
            "posture_deg": dict(zip(model.coordinates, np.degrees(q).tolist(), strict=True)),
            "tau_task_Nm": result.tau_task.tolist(), "tau_human_Nm": result.tau_human.tolist(),
            "tau_assist_Nm": result.tau_assist.tolist(),
            "targets": [{"muscle": t.muscle, "label": t.label, "nominal_N": t.nominal, "wanted_N": t.wanted,
                         "achieved_N": t.achieved} for t in result.targets],
            "forces_N": dict(zip(model.muscles, result.forces.tolist(), strict=True)),
            "nominal_N": dict(zip(model.muscles, result.nominal.forces.tolist(), strict=True)),
            # null where the verdict has no plan at all (no device forces: NaN in the Plan)
            "actuators": None if not result.certificate.verifiable else
            dict(zip(result.actuators, result.device_forces.tolist(), strict=True)),
            "pressures_Pa": None if result.pressures is None else
            dict(zip(result.actuators, result.pressures.tolist(), strict=True)),
            # True only for a plan that meets its targets; a nearest plan's check is in
            # "re_solve_check", never here.
            "verified": None if ver is None else met,
            "re_solve_check": None if ver is None else {
                "of": "plan" if result.feasible else "nearest plan",
                "passed": bool(ver.ok),
                "means": _re_solve_meaning(result),
                "forces_error_fmax": float(ver.forces_error), "target_error": float(ver.target_error),
            },
        }, indent=1))
        return 0 if met else 3
    print("\n".join(_describe_task(model, q, tau, force)))
    where = f" (device {args.device})" if args.device else " (ideal device)"
    verdict = {"infeasible": ": the targets cannot be met", "relaxed": ": the nearest plan, the targets are NOT met"}
    print(f"plan: {result.status}{where}{verdict.get(result.status, '')}")
    for r in result.reasons:
        print(f"  - {r}")
    if not result.feasible and not result.certificate.verifiable:
        print("no nearest plan: the torques and forces below are the nominal state")
    for label, v in (("tau_assist", result.tau_assist), ("tau_human", result.tau_human)):
        print(f"{label}: " + ", ".join(f"{c} {t:.4f} N·m" for c, t in zip(model.coordinates, v, strict=True)))
    if args.device and not result.certificate.verifiable:
        print("no actuator forces: no device action keeps the task")
    elif args.device:
        if result.status == "infeasible":
            print("actuator forces of the nearest plan (not commands: the targets cannot be met):")
        elif result.status == "relaxed":
            print("actuator forces of the nearest plan (the targets are not met):")
        for k, a in enumerate(result.actuators):
            pr = "" if result.pressures is None else f", {result.pressures[k] / 1e3:.2f} kPa"
            print(f"  {a:24s} {result.device_forces[k]:9.3f} N{pr}")
    print(result.table())
    if ver is not None:
        if result.feasible:
            print(f"re-solve check: passed (forces {ver.forces_error:.1e} fmax, targets {ver.target_error:.1e})")
        else:
            print(f"nearest plan's re-solve check: its forces are the wearer's optimum (forces "
                  f"{ver.forces_error:.1e} fmax), the targets are NOT met (targets {ver.target_error:.1e})")
    if not met:
        print(f"not a pass: the plan is {result.status}, the targets are not met (exit status 3)")
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0 if met else 3


def _re_solve_meaning(result: Any) -> str:
    """What a passed re-solve check says, in words that a nearest plan's check cannot be read as a pass by.

    Every returned plan passed its check (a failed one raises ``CertificationError``).
    """
    if result.feasible:
        return "the wearer's optimum under tau_human is the planned forces and meets the targets"
    return ("the nearest plan's forces are the wearer's optimum under its tau_human; the targets are not met "
            "(the check does not test them)")


# -- check ------------------------------------------------------------------------------
def _add_check(sub: Any) -> None:
    p = sub.add_parser(
        "check",
        help="simulate a plan on the orthosis: is the posture held, within the motors' limits?",
        description=(
            "Plan with the orthosis's motors as the device (pmfc.plan with device=the worn orthosis), then "
            "simulate the arm driven by the planned muscle forces and the orthosis by the plan's assist plus "
            "its own inverse dynamics plus PID feedback (pmfc.check). Prints the plan's verdict and the "
            "check: drift [rad], motor torques against their limits [N·m], target errors."
        ),
        epilog="example: pmfc check --posture elbow=90 --hand-load 19.8 --target BIClong=0.8 --duration 2",
    )
    _add_task_args(p)
    p.add_argument("--target", action="append", default=[], metavar="NAME=VALUE", required=True,
                   help="a target, as for 'pmfc plan' (BRA=0.5, BRA=120N, BRA=0.2act); repeat for several")
    p.add_argument("--orthosis", default="odemis2018", help="bundled orthosis (default odemis2018)")
    p.add_argument("--coordinates", metavar="SHOULDER,ELBOW",
                   help="the model coordinates that the orthosis' shoulder and elbow drive, in that order; names "
                        "may be abbreviated (default: the model's two coordinates; needed for a model with more)")
    p.add_argument("--ideal", action="store_true",
                   help="plan with an ideal device instead of the orthosis's motors (the check then shows "
                        "whether the motors can deliver it)")
    p.add_argument("--duration", type=_finite_float, default=2.0, help="how long to hold the posture [s] (default 2)")
    p.add_argument("--controller", choices=("computed-torque", "pid", "fuzzy"), default=None,
                   help="the orthosis' feedback: computed-torque (the planar orthosis' default, eq. 3) or Ali & "
                        "Tokhi's pid (Table III) or fuzzy (Table II) (4 joints; alitokhi4's default: pid)")
    p.add_argument("--plot", metavar="FILE.png", type=_file_path,
                   help="draw planned against simulated angles and the motor torques against their limits")
    p.set_defaults(func=_cmd_check)


def _cmd_check(args: argparse.Namespace) -> int:
    from .bundled import load_orthosis
    from .checking import check
    from .planning import plan

    model, q, tau, force = _task(args)
    targets = _targets(args.target, model, _parse_target)
    orthosis = load_orthosis(args.orthosis)
    if orthosis.kinematics == "dh":
        if args.coordinates is not None:
            raise _UsageError("--coordinates", f"{args.orthosis} is a DH exoskeleton: its joints are computed from "
                                               "the model's posture, not named coordinates")
        if args.ideal:
            raise _UsageError("--ideal", f"{args.orthosis} is a DH exoskeleton: its check needs a plan made with "
                                         "its motors (leave --ideal out)")
        worn: Any = orthosis.attach(model)
    else:
        worn = orthosis.attach(model, _orthosis_coordinates(args.coordinates, model))
    result = plan(model, q, tau, targets, device=None if args.ideal else worn)
    assert not isinstance(result, list)
    print("\n".join(_describe_task(model, q, tau, force)))
    print(f"plan: {result.status} ({'ideal device' if args.ideal else f'the motors of {args.orthosis}'})")
    for r in result.reasons:
        print(f"  - {r}")
    print("tau_assist: " + ", ".join(f"{c} {t:.4f} N·m" for c, t in
                                      zip(model.coordinates, result.tau_assist, strict=True)))
    controller = None if args.controller in (None, "computed-torque") else args.controller
    if args.controller == "computed-torque" and orthosis.kinematics == "dh":
        raise _UsageError("--controller", f"{args.orthosis} runs an independent-joint controller: pid or fuzzy")
    if controller is not None and orthosis.n_joints != 4:
        raise _UsageError("--controller", f"{controller} is Ali & Tokhi's 4-joint tuning; {args.orthosis} has "
                                          f"{orthosis.n_joints} joints (use computed-torque)")
    if args.duration < 0.01:
        raise _UsageError("--duration", f"must be at least 0.01 s (the output step), got {args.duration:g}")
    outcome = check(result, orthosis=worn, duration=args.duration, controller=controller)
    print(outcome.summary())
    if args.plot is not None:
        from .plot import check_result

        check_result(outcome)[0].figure.savefig(args.plot, dpi=120, bbox_inches="tight")
        print(f"wrote {args.plot}")
    return 0 if outcome.ok else 3


def _orthosis_coordinates(text: str | None, model: Any) -> tuple[str, str] | None:
    """``--coordinates SHOULDER,ELBOW`` as model coordinates; None (the model's two) where not given."""
    if text is None:
        if model.n_coordinates != 2:
            raise ValueError(f"model {model.name!r} has {model.n_coordinates} coordinates "
                             f"({', '.join(model.coordinates)}); name the two that the orthosis' shoulder and "
                             f"elbow drive with --coordinates SHOULDER,ELBOW")
        return None
    names = _name_list(text, "--coordinates") or []
    if len(names) != 2:
        raise _UsageError("--coordinates", f"expected two coordinates SHOULDER,ELBOW, got {text!r}")
    seen: dict[str, str] = {}
    for name in names:
        _once(seen, model.coordinates[_resolve(name, model.coordinates, "coordinate")], name, "--coordinates",
              "coordinate")
    shoulder, elbow = seen
    return shoulder, elbow


# -- sweep ------------------------------------------------------------------------------
def _parse_range_target(text: str, model: Any) -> tuple[str, Any]:
    """``NAME=START:STOP:COUNT`` (ratios to the nominal force) or a single target as for plan."""
    import numpy as np

    name, sep, value = (t.strip() for t in text.partition("="))
    if not sep or ":" not in value:
        return _parse_target(text, model)
    start, stop, count = _range(value, "--target", name, "a ratio range START:STOP:COUNT (0.85:1.15:31)")
    if min(start, stop) < 0:
        raise _UsageError("--target", f"{name!r}: ratios must be >= 0, got {value!r}")
    muscle = model.muscles[_resolve(name, model.muscles, "muscle")]
    return muscle, np.linspace(start, stop, count)


def _range(value: str, option: str, name: str, form: str) -> tuple[float, float, int]:
    """``START:STOP:COUNT`` as numbers (COUNT >= 1); anything else is a usage error."""
    parts = [t.strip() for t in value.split(":")]
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        if count < 1 or not (math.isfinite(start) and math.isfinite(stop)):
            raise ValueError
    except ValueError:
        raise _UsageError(option, f"{name!r}: expected {form}, got {value!r}") from None
    return start, stop, count


def _add_sweep(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        help="map where the targets are feasible over a grid of target ratios and joint angles",
        description=(
            "Sweep with pmfc.sweep: pmfc.plan's verdict at every point of the grid (the cartesian product of "
            "the --target ranges and of the joint-angle ranges in --posture, e.g. elbow=30:120:19 [deg]) with the "
            "--hand-load weight. Prints the number of points, the share feasible, the infeasible, undecided and "
            "undefined points with their most common reason, and the time; writes the result (netCDF, zarr or "
            "CSV) and the feasibility map (pmfc.plot.feasibility_map; --select picks the slice of a sweep over "
            "more than two dimensions)."
        ),
        epilog="examples: pmfc sweep --posture elbow=90 --hand-load 19.8 --target BIClong=0.85:1.15:31 "
               "--target TRIlat=0.85:1.15:31 --device orthosis4 -o results.nc --plot map.png; "
               "pmfc sweep --posture shoulder=0,elbow=20:110:19 --hand-load 19.8 --target BIClong=0.8:1.0:11 "
               "--device orthosis4 --plot angle.png",
    )
    _add_task_args(p)
    p.add_argument("--target", action="append", default=[], metavar="NAME=START:STOP:COUNT", required=True,
                   help="a range of ratios to the nominal force (BIClong=0.85:1.15:31: 31 ratios from 0.85 to "
                        "1.15), or one target as for 'pmfc plan' (BRA=0.5, BRA=120N, BRA=0.2act); repeat for "
                        "several")
    p.add_argument("--device", help="bundled device name or device file (default: an ideal device on every joint)")
    p.add_argument("--nontarget", default="min_change", choices=("min_change", "relative", "min_assist"),
                   help="what to minimise among the plans that hit the targets (default min_change)")
    p.add_argument("--weight", action="append", default=[], metavar="NAME=W",
                   help="weight a non-target muscle's change (min_change weighted; others weigh 1, 0 leaves a "
                        "muscle free); repeat for several")
    p.add_argument("-o", "--output", metavar="OUT.nc", type=_file_path,
                   help="write the result, the format by the name's ending: .nc netCDF (pmfc.load_sweep reads it), "
                        ".zarr zarr, .csv CSV (one row per point, angles in degrees)")
    p.add_argument("--plot", metavar="FILE.png", type=_file_path,
                   help="draw the feasibility map over the last two swept dimensions")
    p.add_argument("--method", default="auto", choices=("auto", "regions", "search"),
                   help="regions: each posture's region map decides every point (exact verdicts, global plans, "
                        "nothing undecided); search: pmfc.plan's search and reused proofs; auto (default): the "
                        "search, and the map at a posture's first infeasible point where it is small")
    p.add_argument("--select", action="append", default=[], metavar="NAME=VALUE",
                   help="with --plot over more than two swept dimensions: the slice to draw, a swept dimension "
                        "(a muscle's ratio, gamma_BIClong or BIClong; a joint angle [deg], q_r_elbow_flex or elbow) "
                        "at its grid value nearest VALUE; repeat for several")
    p.set_defaults(func=_cmd_sweep)


def _posture_ranges(text: str | None) -> tuple[str | None, list[tuple[str, str, str]]]:
    """Split ``--posture`` into its fixed ``NAME=DEG`` items and its ``NAME=START:STOP:COUNT`` ranges.

    The fixed items come back as one ``--posture`` string (None if none), the ranges as
    ``(item, name, value)`` each.
    """
    if text is None:
        return None, []
    fixed: list[str] = []
    ranges: list[tuple[str, str, str]] = []
    for item, name, value in _items(text, "--posture", "NAME=DEG or NAME=START:STOP:COUNT,...", "degrees"):
        if ":" in value:
            ranges.append((item, name, value))
        else:
            fixed.append(item)
    return (",".join(fixed) if fixed else None), ranges


def _cmd_sweep(args: argparse.Namespace) -> int:
    import numpy as np

    from .planning.sweeping import sweep

    args.posture, ranges = _posture_ranges(args.posture)
    model, q, tau, force = _task(args)
    swept = _swept_postures(args, model, ranges)
    targets = _targets(args.target, model, _parse_range_target)
    fmt = _output_format(args.output)
    # The dimensions the sweep will have, in its order (postures, then targets): --select needs them now.
    grid = {f"q_{c}": (np.degrees(a), "°") for c, (_, a) in swept.items()}
    grid.update({f"gamma_{m}": (np.asarray(t, dtype=float), "") for m, t in targets.items() if np.ndim(t) == 1})
    select = _selection(args.select, grid)
    _check_map_dimensions(args, grid, select)
    device = _load_device_arg(args.device, model) if args.device else None
    if args.torque is None and args.hand_force is None:
        kwargs: dict[str, Any] = {"loads": args.hand_load}  # None: the model's gravity torque
    else:
        kwargs = {"tau": tau}
    postures: Any = q
    if swept:  # swept joint angles: one dimension q_<name> each, the others fixed at q
        postures = {c: float(v) for c, v in zip(model.coordinates, q, strict=True)}
        for coordinate, (_, angles) in swept.items():
            postures[coordinate] = angles
    t0 = time.perf_counter()
    res = sweep(model, postures=postures, targets=targets, device=device, nontarget=_nontarget(args, model),
                method=args.method, progress=None if sys.stderr.isatty() else False,
                **kwargs)  # a bar after 2 s, on a terminal
    elapsed = time.perf_counter() - t0
    _print_sweep_summary(args, res, model, q, tau, force, swept, targets)
    print(f"time: {elapsed:.2f} s")
    _write_sweep_outputs(args, res, fmt, grid, select)
    return 0


def _swept_postures(args: argparse.Namespace, model: Any, ranges: list[tuple[str, str, str]],
                    ) -> dict[str, tuple[str, Any]]:
    """The swept coordinates: ``{coordinate: (the range as given, its angles [rad])}``; each coordinate once."""
    import numpy as np

    # A coordinate both fixed and swept, or swept twice, is given twice as well.
    seen: dict[str, str] = {}
    for item, name, _ in _items(args.posture, "--posture", "", "degrees") if args.posture else ():
        _once(seen, model.coordinates[_resolve(name, model.coordinates, "coordinate")], item, "--posture",
              "coordinate")
    swept: dict[str, tuple[str, Any]] = {}
    for item, name, value in ranges:
        start, stop, count = _range(value, "--posture", name,
                                    "degrees NAME=DEG or a range START:STOP:COUNT (30:120:19)")
        i = _resolve(name, model.coordinates, "coordinate")
        coordinate = model.coordinates[i]
        _once(seen, coordinate, item, "--posture", "coordinate")
        _in_range(model, i, min(start, stop), max(start, stop))
        swept[coordinate] = (value, np.radians(np.linspace(start, stop, count)))
    return swept


def _check_map_dimensions(args: argparse.Namespace, grid: dict[str, Any], select: dict[str, float]) -> None:
    """``--plot`` draws two swept dimensions, ``--select`` picking the others' slice: checked before the sweep runs."""
    if args.plot is not None:
        several = [d for d, (v, _) in grid.items() if v.size > 1 and d not in select]
        if len(several) > 2:
            keep = several[-2:]
            raise _UsageError("--plot", f"the map shows two swept dimensions, the sweep has {len(several)} with "
                                        f"several values ({', '.join(several)}); pick the slice of the others "
                                        f"with --select NAME=VALUE (e.g. --select {several[0]}="
                                        f"{grid[several[0]][0][0]:g}), the map then shows {keep[0]} and {keep[1]}")
        if len(grid) - len(select) < 2:
            left = [d for d in grid if d not in select]
            raise ValueError(f"--plot: the map needs two swept dimensions (targets or joint angles)"
                             f"{' left after --select' if select else ''}, the sweep has {left}")
    elif select:
        raise _UsageError("--select", "picks the slice that --plot draws; give --plot FILE.png too")


def _print_sweep_summary(args: argparse.Namespace, res: Any, model: Any, q: Any, tau: Any, force: Any,
                         swept: dict[str, tuple[str, Any]], targets: dict[str, Any]) -> None:
    """The task, the grid, the verdicts' counts and their most common reasons (in CLI syntax)."""
    import numpy as np

    status = np.asarray(res["status"].values).astype(str)
    n = status.size
    n_feasible = int((status == "feasible").sum())
    lines = _describe_task(model, q, tau, force)
    if swept:  # the swept angles as ranges; the torques then differ per posture
        lines[0] = f"model {model.name}: " + ", ".join(
            f"{c} {swept[c][0]}°" if c in swept else f"{c} {np.degrees(v):g}°"
            for c, v in zip(model.coordinates, q, strict=True))
        if args.torque is None:
            lines[-1] = "joint torques: the model's dynamics at each posture"
    print("\n".join(lines))
    dims = [d for d in res["feasible"].dims]
    print(f"sweep: {n} points over {', '.join(f'{d} ({res.sizes[d]})' for d in dims) or 'one point'}"
          + (f" (device {args.device})" if args.device else " (ideal device)"))
    print(f"feasible: {n_feasible} of {n} ({100.0 * n_feasible / max(n, 1):.1f} %); "
          + "; ".join(f"{s} {int((status == s).sum())}" for s in ("infeasible", "undecided", "undefined")))
    reason = np.asarray(res["reason"].values).astype(str)
    for kind, why in (("infeasible", "most common reason"),
                      ("undecided", "undecided (the search stopped before a verdict)"),
                      ("undefined", "undefined (no plan means anything there)")):
        reasons = reason[status == kind]
        if reasons.size:
            values, counts = np.unique(reasons, return_counts=True)
            print(f"{why}: {_cli_targets(values[np.argmax(counts)])} ({counts.max()} points)"
                  + (f"; {len(values) - 1} other reason{'s' if len(values) > 2 else ''}" if len(values) > 1 else ""))
    idle = _idle_ratio_targets(res, model, targets)
    if idle:
        print("  " + "; ".join(f"{m} has no nominal force to take a ratio of: give --target {m}=50N (a force) or "
                               f"--target {m}=0.1act (an activation) instead" for m in idle))


def _write_sweep_outputs(args: argparse.Namespace, res: Any, fmt: str | None, grid: dict[str, Any],
                         select: dict[str, float]) -> None:
    """``-o`` (netCDF, zarr or CSV by the name's ending) and ``--plot`` (the map at ``--select``'s slice)."""
    import numpy as np

    from .planning.sweeping import save

    if args.output is not None:
        if fmt == "CSV":
            _write_sweep_csv(res, args.output)
        else:
            save(res, args.output)
        print(f"wrote {args.output} ({fmt})")
    if args.plot is not None:
        from .plot import feasibility_map

        index = {d: int(np.argmin(np.abs(grid[d][0] - v))) for d, v in select.items()}
        for d, k in index.items():
            print(f"map at {d} = {grid[d][0][k]:g}{grid[d][1]}")
        several = [d for d, (v, _) in grid.items() if v.size > 1 and d not in select]
        y, x = several if len(several) == 2 else (None, None)
        feasibility_map(res, x, y, select=index or None).figure.savefig(args.plot, dpi=120, bbox_inches="tight")
        print(f"wrote {args.plot}")


#: ``sweep -o``'s formats by the name's ending.
_SWEEP_FORMATS = {".nc": "netCDF", ".zarr": "zarr", ".csv": "CSV"}


def _output_format(path: Path | None) -> str | None:
    """``sweep -o``'s format by suffix; another suffix is a usage error (not netCDF under a .csv name)."""
    if path is None:
        return None
    fmt = _SWEEP_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise _UsageError("-o/--output", f"cannot tell the format of {str(path)!r}: give a name ending in .nc "
                                         f"(netCDF), .zarr (zarr) or .csv (CSV, one row per point)")
    return fmt


def _selection(texts: Sequence[str], grid: dict[str, tuple[Any, str]]) -> dict[str, float]:
    """``--select NAME=VALUE`` as ``{dimension: value}``; NAME a dimension, a muscle or a coordinate (abbreviated).

    A value is a ratio for a target dimension and an angle [deg] for a joint angle's.
    """
    out: dict[str, float] = {}
    seen: dict[str, str] = {}
    for text in texts:
        name, sep, value = (t.strip() for t in text.partition("="))
        if not sep or not name or not value:
            raise _UsageError("--select", f"expected NAME=VALUE (a swept dimension and its value), got {text!r}")
        if not grid:
            raise _UsageError("--select", "the sweep has no swept dimension to pick from")
        names = list(grid)
        if name in names:
            dim = name
        else:  # a muscle or a coordinate: its gamma_ or q_ dimension
            short = [d.partition("_")[2] for d in names]
            dim = names[_resolve(name, short, "swept dimension")]
        _once(seen, dim, text, "--select", "dimension")
        out[dim] = _number(value, "--select", dim, "degrees" if dim.startswith("q_") else "a ratio")
    return out


def _idle_ratio_targets(res: Any, model: Any, targets: dict[str, Any]) -> list[str]:
    """The ratio-target muscles with no nominal force at some posture (their points are undefined)."""
    import numpy as np

    out = []
    for m, t in targets.items():
        if isinstance(t, (int, float, np.ndarray)) and "nominal_forces" in res:
            f0 = np.asarray(res["nominal_forces"].sel(muscle=m).values, dtype=float)
            if (f0 <= 1e-6 * model.fmax[model.muscles.index(m)]).any():
                out.append(m)
    return out


def _write_sweep_csv(res: Any, path: Path) -> None:
    """A sweep result as CSV: one row per point, the swept values then its variables.

    Joint angles are in degrees (``q_<name>_deg``); a variable over muscles, joints or
    actuators gives one column each (``forces_BIClong``, ``tau_assist_r_elbow_flex``).
    """
    import csv

    import numpy as np

    dims = list(res["feasible"].dims)
    shape = tuple(res.sizes[d] for d in dims)
    n = int(np.prod(shape)) if dims else 1
    header: list[str] = []
    columns: list[Any] = []
    grids = np.meshgrid(*[np.asarray(res[d].values, dtype=float) for d in dims], indexing="ij") if dims else []
    for d, g in zip(dims, grids, strict=True):
        deg = d.startswith("q_")
        header.append(f"{d}_deg" if deg else d)
        columns.append(np.degrees(g).ravel() if deg else g.ravel())
    for name, var in res.data_vars.items():
        inner = [d for d in var.dims if d not in dims]
        if any(d not in var.dims for d in dims) or len(inner) > 1:
            continue  # the task-level variables (tau_task, nominal_forces) are not per point
        values = var.transpose(*dims, *inner).values.reshape(n, -1)
        if inner:
            for k, label in enumerate(np.asarray(res[inner[0]].values).astype(str)):
                header.append(f"{name}_{label}")
                columns.append(values[:, k])
        else:
            header.append(str(name))
            columns.append(values[:, 0])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*columns, strict=True):
            w.writerow([v if isinstance(v, str) else
                        int(v) if isinstance(v, (bool, np.bool_)) else format(v, ".9g") if isinstance(v, float)
                        else v for v in (x.item() if hasattr(x, "item") else x for x in row)])


# -- devices ----------------------------------------------------------------------------
def _add_devices(sub: Any) -> None:
    p = sub.add_parser(
        "devices", help="list the bundled devices with their actuators and the model each fits",
        description="List the assist devices bundled with pmfc (pmfc.list_devices()): the coordinates each "
                    "acts on, the model it fits and its actuators' ratings.",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=_cmd_devices)


def _cmd_devices(args: argparse.Namespace) -> int:
    import json

    from .bundled import list_devices, load_device

    rows: list[dict[str, Any]] = []
    for name in list_devices():
        d = load_device(name)
        rows.append({
            "name": name, "model": d.model, "coordinates": list(d.coordinates), "description": d.description,
            "actuators": [{"name": a.name, "force_N": [a.force_min, a.force_max], "pressure_max_Pa": a.pressure_max,
                           "stiffness_N_per_m": a.stiffness, "free_length_m": list(a.free_length)} for a in d.pams],
        })
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        fits = f"fits model {r['model']}" if r["model"] else "on its own kinematic frame"
        print(f"{r['name']}: {len(r['actuators'])} pneumatic muscles on {', '.join(r['coordinates'])} ({fits})")
        print(f"  {r['description']}")
        for a in r["actuators"]:
            print(f"  {a['name']:24s} {a['force_N'][0]:g}-{a['force_N'][1]:g} N, 0-{a['pressure_max_Pa'] / 1e6:g} MPa, "
                  f"eta {a['stiffness_N_per_m']:g} N/m")
    return 0


# -- demo -------------------------------------------------------------------------------
def _add_demo(sub: Any) -> None:
    p = sub.add_parser(
        "demo", help="the scenario of Ding, Ueda & Ogasawara (2008) end to end on the bundled models, with its figures",
        description=(
            "Run the scenario of Ding, Ueda & Ogasawara (2008) on the bundled arm26: shoulder 0°, "
            "elbow 90°, a 19.8 N dumbbell. Prints the nominal muscle forces (Fig. 6), a single target, a mixed "
            "assist/resist pair and a three-target set that two joints cannot meet (with its proof and the "
            "nearest plan), each with the rate of change of every muscle (Fig. 7), then the same with the "
            "bundled pneumatic device orthosis4 (actuator forces and pressures). Figures go to --out."
        ),
    )
    p.add_argument("--out", type=_file_path, default=Path("pmfc-demo"),
                   help="folder for the figures (default pmfc-demo)")
    p.add_argument("--no-plots", action="store_true", help="print only")
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args: argparse.Namespace) -> int:
    import numpy as np

    from .bundled import load_device, load_model
    from .estimation import estimate
    from .planning import Plan
    from .planning import plan as plan_any

    def plan(*a: Any, **k: Any) -> Plan:
        result = plan_any(*a, **k)
        assert isinstance(result, Plan)  # one posture: one plan
        return result

    model = load_model("arm26")
    q = np.radians([0.0, 90.0])
    load = [0.0, -19.8, 0.0]
    tau = model.joint_torques(q, hand_force=load)
    figures: list[tuple[str, Any]] = []
    print("\n".join(_describe_task(model, q, tau, np.array(load))))
    nominal = estimate(model, q, tau)
    print("\n== nominal muscle forces (Crowninshield; Fig. 6 of Ding et al. 2008) ==")
    print(nominal.table())
    print("note: BRA carries no force here in Crowninshield's optimum, so Ding et al.'s 'brachialis x0.5' is a ratio "
          "of zero; BIClong takes its place. Brachioradialis and the wrist muscles are not in arm26.")
    figures.append(("fig6_nominal.png", ("forces", nominal)))

    def show(title: str, result: Plan, fig: str) -> None:
        print(f"\n== {title}: {result.status} ==")
        for r in result.reasons:
            print(f"  - {r}")
        print("tau_assist: " + ", ".join(f"{c} {t:.4f} N·m" for c, t in
                                          zip(model.coordinates, result.tau_assist, strict=True)))
        if result.pressures is not None:
            for k, a in enumerate(result.actuators):
                print(f"  {a:20s} {result.device_forces[k]:8.3f} N  {result.pressures[k] / 1e3:8.2f} kPa")
        print(result.table())
        figures.append((fig, ("plan", result)))

    ideal = [("single target BIClong x0.5 (ideal device)", {"BIClong": 0.5}, "fig7_single.png"),
             ("assist BIClong x0.5, resist TRIlat x1.3 (ideal device)", {"BIClong": 0.5, "TRIlat": 1.3},
              "fig7_pair.png")]
    for title, targets, fig in ideal:
        show(title, plan(model, q, tau, targets), fig)
    three = {"BIClong": 0.5, "TRIlat": 1.3, "TRImed": 0.7}
    verdict = plan(model, q, tau, three)
    print(f"\n== three targets on two joints: {verdict.status} ==")
    for r in verdict.reasons:
        print(f"  - {r}")
    show("the nearest plan (relax=True)", plan(model, q, tau, three, relax=True), "fig7_three_nearest.png")
    device = load_device("orthosis4")
    show("BIClong x0.9 with the pneumatic orthosis4", plan(model, q, tau, {"BIClong": 0.9}, device=device),
         "fig7_orthosis4.png")
    show("BIClong x0.5 with orthosis4, nearest plan within its 60 N actuators",
         plan(model, q, tau, {"BIClong": 0.5}, device=device, relax=True), "fig7_orthosis4_nearest.png")
    if args.no_plots:
        return 0
    try:
        from .plot import muscle_forces, rate_of_change
    except ImportError as e:  # pragma: no cover - without matplotlib
        print(f"(no figures: {e})")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    for name, (kind, obj) in figures:
        ax = muscle_forces(obj) if kind == "forces" else rate_of_change(obj)
        ax.figure.savefig(args.out / name, dpi=120, bbox_inches="tight")
    print(f"\nwrote {len(figures)} figures to {args.out}/: " + ", ".join(n for n, _ in figures))
    return 0


#: Subcommand registrars, in the order ``pmfc --help`` lists them.
_COMMANDS: tuple[Callable[[Any], None], ...] = (
    _add_models, _add_devices, _add_estimate, _add_plan, _add_check, _add_sweep, _add_demo, _add_import_osim,
    _add_import_mujoco,
)


#: Each subcommand's exit statuses, as its ``--help`` lists them (1 and 2 are the same for all).
_EXIT_STATUS: dict[str, str] = {
    "models": "0 listed",
    "devices": "0 listed",
    "estimate": "0 estimated: the posture, or every frame of --motion (and the files written)",
    "plan": "0 the plan meets its targets (feasible, re-solve check passed); 3 the targets are not met: "
            "the plan is infeasible or relaxed (the nearest plan, --relax); 1 includes a CertificationError",
    "check": "0 the check passed: the plan is feasible and the orthosis delivers it; 3 the check failed: the plan is "
             "infeasible, or the simulation misses the posture, a motor limit or a "
             "target",
    "sweep": "0 the sweep ran, whatever share of its points is feasible (the map says which)",
    "demo": "0 the demo ran (its infeasible and nearest plans are part of the scenario)",
    "import-osim": "0 the model file is written",
    "import-mujoco": "0 the model file is written",
}
_EXIT_COMMON = ("1 an error (an unknown name, a missing file or package, a task the model cannot carry): one "
                "line on stderr; 2 a usage error (an unknown option, a malformed NAME=VALUE, a name given twice)")


class _HelpFormatter(argparse.HelpFormatter):
    """Argparse's formatter, but each line of a description or epilog wrapped on its own.

    A line's leading spaces are kept as its indent, so an epilog can list the exit statuses.
    """

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        out = []
        for line in text.splitlines():
            lead = indent + line[: len(line) - len(line.lstrip())]
            out.append(textwrap.fill(" ".join(line.split()), width, initial_indent=lead,
                                     subsequent_indent=lead + "    ") if line.strip() else "")
        return "\n".join(out)


def _exit_epilog(statuses: str) -> str:
    """The ``exit status:`` paragraph of a ``--help``, one status a line."""
    lines = [f"  {t.strip()}" for t in (statuses + "; " + _EXIT_COMMON).split("; ")]
    return "exit status:\n" + "\n".join(sorted(lines, key=lambda t: t.strip()[0]))


class _Subcommands:
    """``add_subparsers()``'s action as the registrars see it.

    ``add_parser`` adds the subcommand's exit statuses to its epilog and wraps its help
    with :class:`_HelpFormatter`.
    """

    def __init__(self, action: Any) -> None:
        self.action = action

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:
        epilog = kwargs.get("epilog")
        exits = _exit_epilog(_EXIT_STATUS[name])
        kwargs["epilog"] = exits if not epilog else f"{epilog}\n\n{exits}"
        kwargs.setdefault("formatter_class", _HelpFormatter)
        parser: argparse.ArgumentParser = self.action.add_parser(name, **kwargs)
        return parser


def _build() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The parser and its subcommands' parsers by name."""
    parser = argparse.ArgumentParser(
        prog="pmfc",
        description="Pinpointed muscle force control: models, estimation and device planning.",
        epilog="exit status:\n"
               "  0 done (plan: the targets are met; check: the orthosis delivers the plan)\n"
               "  1 an error (an unknown name, a missing file or package, a task the model cannot carry): one "
               "line on stderr\n"
               "  2 a usage error (an unknown option, a malformed NAME=VALUE, a name given twice)\n"
               "  3 not a pass: plan's targets are not met (infeasible or relaxed); check: the orthosis does "
               "not deliver the plan\n"
               "  141 the output's reader went away (pmfc ... | head -1): quietly, as for a tool that SIGPIPE "
               "killed\n"
               "'pmfc COMMAND --help' lists each command's own.",
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"pmfc {__version__}")
    action = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    sub = _Subcommands(action)
    for add in _COMMANDS:
        add(sub)
    return parser, dict(action.choices)


def build_parser() -> argparse.ArgumentParser:
    """The ``pmfc`` argument parser with every subcommand."""
    return _build()[0]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pmfc`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        Exit status: 0 on success; 1 for an error the user can fix (the message goes to
        stderr); 2 for a usage error (argparse's, or a malformed ``NAME=VALUE`` such as a
        name given twice); 3 when the result is not a pass: ``pmfc plan``'s targets are
        not met (infeasible or relaxed), or
        ``pmfc check`` finds that the orthosis does not deliver the plan; 141 when the
        reader of the output has gone (``pmfc ... | head -1``), quietly.
    """
    parser, commands = _build()
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as e:  # argparse exits on --help, --version and usage errors
        return int(e.code or 0)
    try:
        status = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return status
    except BrokenPipeError:
        return _broken_pipe(redirect=argv is None)
    except _UsageError as e:
        try:
            commands[args.command].error(str(e))  # the usage and "pmfc <command>: error: ...", exit 2
        except SystemExit as exit_:
            return int(exit_.code or 0)
        return 2  # pragma: no cover - error() always exits
    except RangeOfMotionError as e:
        print(f"pmfc {args.command}: error: {_range_of_motion_message(e)}", file=sys.stderr)
        return 1
    except OSError as e:  # a file that cannot be read or written (not pmfc's own FileNotFoundError text)
        if e.filename is not None and e.strerror:
            print(f"pmfc {args.command}: error: cannot use {str(e.filename)!r}: {e.strerror}", file=sys.stderr)
        else:
            print(f"pmfc {args.command}: error: {e}", file=sys.stderr)
        return 1
    except (PmfcError, ImportError, NotImplementedError, ValueError) as e:
        from .planning.targets import TargetError

        message = _cli_targets(str(e)) if isinstance(e, TargetError) else str(e)
        print(f"pmfc {args.command}: error: {message}", file=sys.stderr)
        return 1


#: ``main``'s status when the output's reader has gone (``| head``): 128 + SIGPIPE, as for a tool killed by it.
EXIT_BROKEN_PIPE = 141


def _broken_pipe(redirect: bool) -> int:
    """Give 141; as the console script (``redirect``), first point stdout at devnull.

    Python's way (its ``signal`` docs, "Note on SIGPIPE"): the interpreter's last flush
    then has nowhere to fail. The status is the one a shell reports for a tool that
    SIGPIPE killed, so ``set -o pipefail`` scripts see the same as for ``yes | head -1``.
    Called in-process (``main([...])``) the process's stdout is left as it is.
    """
    if not redirect:
        return EXIT_BROKEN_PIPE
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - a stdout without a file descriptor
        pass
    return EXIT_BROKEN_PIPE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
