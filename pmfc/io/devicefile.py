"""The pmfc device file: a validated JSON document (format ``pmfc-device``, version 1).

The format is documented field by field in ``data/devices/README.md``. Reading checks
every field and raises :class:`~pmfc.errors.ModelFileError` naming the file and the
field (``actuators[2].free_length``) with what was expected; as for models, a field the
format does not list (in any object) is an error suggesting the close names, and a bool is
not a number (:mod:`pmfc.io._json`).

A device's actuators are attached to a kinematic chain: the one the caller gives
(``kinematics=``), the document's own ``skeleton`` block, or the model the document
names (``model``), which the reader does not look up itself: a *model resolver*
(``resolve_model=``, a callable ``name -> Model``) turns the name into a model. Without
one, the default resolver is used (:func:`set_default_model_resolver`); ``import pmfc``
installs :func:`pmfc.load_model` there, so by default a document's ``model`` names a
bundled model, as in ``pmfc.load_device``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ModelFileError
from ._json import Reader, load_json, read_skeleton

if TYPE_CHECKING:
    from ..device import Device
    from ..model import Model
    from ..skeleton import Skeleton

__all__ = [
    "read_device", "device_from_dict", "device_to_dict", "write_device", "set_default_model_resolver",
    "ModelResolver", "FORMAT", "VERSION",
]

FORMAT = "pmfc-device"
VERSION = 1

#: A model resolver: the model a device document names (its ``model`` field), by name.
ModelResolver = Callable[[str], "Model"]

_default_resolver: ModelResolver | None = None


def set_default_model_resolver(resolve_model: ModelResolver | None) -> ModelResolver | None:
    """Set the resolver used when a reader is given none (``resolve_model=None``).

    ``import pmfc`` sets :func:`pmfc.load_model` (the bundled models); this module
    itself knows no models.

    Parameters
    ----------
    resolve_model : callable or None
        ``resolve_model(name) -> Model``, raising ``KeyError`` (for example
        :class:`~pmfc.errors.UnknownNameError`) for a name it does not know; ``None``:
        no default, so a document that names a model needs ``resolve_model=`` or
        ``kinematics=``.

    Returns
    -------
    callable or None
        The resolver it replaces.
    """
    global _default_resolver
    previous, _default_resolver = _default_resolver, resolve_model
    return previous


def device_from_dict(doc: dict, path: str = "<dict>", kinematics: Model | Skeleton | None = None, *,
                     resolve_model: ModelResolver | None = None) -> Device:
    """Build a :class:`~pmfc.Device` from a parsed device document (validating it).

    Parameters
    ----------
    doc : dict
        The ``pmfc-device`` document, as parsed from JSON.
    path : str
        Where the document came from, for error messages.
    kinematics : Model or Skeleton, optional
        The chain to attach the actuators to. By default the document's own
        ``skeleton`` if it has one, else the model it names (``model``), found by
        ``resolve_model``.
    resolve_model : callable, optional
        ``resolve_model(name) -> Model`` for the document's ``model`` (used only when
        neither ``kinematics`` nor a ``skeleton`` block gives the chain); a ``KeyError``
        from it is reported as a bad ``model`` field. The default resolver by default
        (:func:`set_default_model_resolver`: the bundled models, :func:`pmfc.load_model`).

    Returns
    -------
    Device

    Raises
    ------
    ModelFileError
        Naming ``path`` and the offending field, for any invalid field, and for a
        ``model`` that the resolver does not know (or no resolver at all).
    """
    from ..device import Device
    from ..skeleton import Skeleton

    r = Reader(str(path))
    name = r.header(doc, FORMAT, VERSION)
    r.known(doc, "", _TOP_FIELDS)
    model_name = r.get(doc, "model", "", None, str)
    defaults = _defaults(r, doc)
    if kinematics is None:
        kinematics = _kinematics(r, doc, model_name, resolve_model)
    chain = kinematics if isinstance(kinematics, Skeleton) else kinematics.skeleton
    acts = _actuators(r, doc, set(chain.body_names()), defaults)
    coords, working = _coordinates(r, doc, list(chain.coordinates))
    description = r.get(doc, "description", "", "", str)
    r.get(doc, "provenance", "", "", str)
    r.done()
    try:
        return Device(acts, kinematics, coordinates=coords, name=name, model=model_name,
                      description=description, working_range=working)
    except (ValueError, KeyError) as e:
        raise ModelFileError(str(path), "<device>", str(e)) from e


def _defaults(r: Reader, doc: dict) -> dict[str, float]:
    """The actuators' default fields: pmfc's, overridden by the document's ``defaults``."""
    from ..device import PAM_DEFAULTS

    defaults = dict(PAM_DEFAULTS)
    dd = r.known(r.get(doc, "defaults", "", {}, dict), "defaults", PAM_DEFAULTS)
    for key in dd:
        defaults[key] = r.number(dd, key, "defaults")
    return defaults


def _kinematics(r: Reader, doc: dict, model_name: str | None, resolve_model: ModelResolver | None,
                ) -> Model | Skeleton:
    """The document's own chain: its ``skeleton`` block, else the model it names (by the resolver)."""
    from ..skeleton import Skeleton

    if "skeleton" in doc:
        sk = r.get(doc, "skeleton", "", kind=dict)
        cnames = []
        for i, c in enumerate(r.get(sk, "coordinates", "skeleton", kind=list)):
            w = f"skeleton.coordinates[{i}]"
            r.known(c, w, ("name", "range"))
            cnames.append(r.get(c, "name", w, kind=str))
            if "range" in c:  # descriptive: the device's limits are its actuators'
                rg = r.array(r.get(c, "range", w), f"{w}.range", (2,), finite=False)
                if rg[0] >= rg[1]:
                    raise r.fail(f"{w}.range", f"expected [lower, upper] with lower < upper [rad], got {rg.tolist()}")
        spec = read_skeleton(r, sk, {c: i for i, c in enumerate(cnames)}, extra=("coordinates",))
        return Skeleton(spec, cnames, np.zeros(3))
    if model_name is None:
        raise r.fail("model", "is missing: a device without its own skeleton must name the model it fits")
    resolve = resolve_model if resolve_model is not None else _default_resolver
    if resolve is None:
        raise r.fail("model", f"names model {model_name!r} but no model resolver is set; give kinematics=, "
                              "resolve_model= or a skeleton block")
    try:
        return resolve(model_name)
    except KeyError as e:  # UnknownNameError is a KeyError
        raise r.fail("model", f"names no known model ({e}); give kinematics= or a skeleton block") from None


def _actuators(r: Reader, doc: dict, bodies_known: set[str], defaults: dict[str, float]) -> list[Any]:
    """The document's ``actuators`` as pneumatic muscles on the chain's bodies ``bodies_known``."""
    from ..device import PAM_DEFAULTS, PneumaticMuscle
    from ..errors import close_names

    acts = []
    for k, a in enumerate(r.get(doc, "actuators", "", kind=list)):
        w = f"actuators[{k}]"
        r.known(a, w, _ACTUATOR_FIELDS)
        aname = r.get(a, "name", w, kind=str)
        path_pts = r.get(a, "path", w, kind=list)
        if len(path_pts) < 2:
            raise r.fail(f"{w}.path", f"needs at least two points (origin, insertion), got {len(path_pts)}")
        bodies = tuple(r.get(r.known(pt, f"{w}.path[{i}]", ("body", "point")), "body", f"{w}.path[{i}]", kind=str)
                       for i, pt in enumerate(path_pts))
        for i, b in enumerate(bodies):
            if b not in bodies_known:
                hint = close_names(b, bodies_known)
                raise r.fail(f"{w}.path[{i}].body", f"unknown body {b!r}" +
                             (f"; did you mean {', '.join(map(repr, hint))}?" if hint else
                              f"; the chain has {sorted(bodies_known)}"))
        points = np.array([r.array(r.get(pt, "point", f"{w}.path[{i}]"), f"{w}.path[{i}].point", (3,))
                           for i, pt in enumerate(path_pts)])
        fl = r.array(r.get(a, "free_length", w), f"{w}.free_length", (2,), positive=True)
        extra = {key: r.number(a, key, w, default=defaults[key]) for key in PAM_DEFAULTS}
        try:
            acts.append(PneumaticMuscle(aname, bodies, points, (float(fl[0]), float(fl[1])), **extra))
        except ValueError as e:
            raise r.fail(w, str(e)) from None
    if not acts:
        raise r.fail("actuators", "expected at least one actuator")
    return acts


def _coordinates(r: Reader, doc: dict, chain_coords: list[str],
                 ) -> tuple[list[str] | None, dict[str, tuple[float, float]]]:
    """The document's ``coordinates`` (None: all the chain's) and ``working_range`` [rad], checked on the chain."""
    coords = r.names(doc, "coordinates", "", None)
    for i, c in enumerate(coords or []):
        if c not in chain_coords:
            raise r.fail(f"coordinates[{i}]", f"unknown coordinate {c!r}; the chain has {chain_coords}")
    if coords is not None and len(set(coords)) != len(coords):
        raise r.fail("coordinates", f"names a coordinate twice: {coords}")
    working: dict[str, tuple[float, float]] = {}
    for c, rg in r.get(doc, "working_range", "", {}, dict).items():
        if c not in chain_coords:
            raise r.fail(f"working_range.{c}", f"unknown coordinate {c!r}; the chain has {chain_coords}")
        lo, hi = r.array(rg, f"working_range.{c}", (2,))
        working[c] = (float(lo), float(hi))
    return coords, working


_TOP_FIELDS = ("format", "version", "name", "model", "skeleton", "coordinates", "description", "provenance",
               "working_range", "defaults", "actuators")
_ACTUATOR_FIELDS = ("name", "path", "free_length", "stiffness", "pressure_max", "force_min", "force_max",
                    "diameter")


def read_device(path: str | Path, kinematics: Model | Skeleton | None = None, *,
                resolve_model: ModelResolver | None = None) -> Device:
    """Read and validate a pmfc device file.

    Parameters
    ----------
    path : str or Path
        A JSON file in the ``pmfc-device`` format.
    kinematics : Model or Skeleton, optional
        The chain to attach the actuators to (see :func:`device_from_dict`).
    resolve_model : callable, optional
        ``resolve_model(name) -> Model`` for the model the file names, when neither
        ``kinematics`` nor a ``skeleton`` block gives the chain (see
        :func:`device_from_dict`); by default the default resolver, the bundled models
        (:func:`pmfc.load_model`).

    Returns
    -------
    Device
    """
    path = Path(path)
    return device_from_dict(load_json(path), str(path), kinematics, resolve_model=resolve_model)


def device_to_dict(device: Device) -> dict:
    """The ``pmfc-device`` document of a device (actuators, model, coordinates).

    Parameters
    ----------
    device : Device
        The device. Its kinematics are referred to by ``device.model``; a device on its
        own skeleton needs that block added by the caller.

    Returns
    -------
    dict
    """
    doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "name": device.name}
    if device.model is not None:
        doc["model"] = device.model
    if device.working_range:
        doc["working_range"] = {c: list(r) for c, r in device.working_range.items()}
    return doc | {
        "description": device.description, "coordinates": list(device.coordinates),
        "actuators": [
            {"name": a.name, "path": [{"body": b, "point": p.tolist()} for b, p in zip(a.bodies, a.points,
                                                                                      strict=True)],
             "free_length": list(a.free_length), "stiffness": a.stiffness, "pressure_max": a.pressure_max,
             "force_min": a.force_min, "force_max": a.force_max, "diameter": a.diameter}
            for a in device.pams
        ],
    }


def write_device(device: Device, path: str | Path, **extra: Any) -> None:
    """Write a device file.

    Parameters
    ----------
    device : Device
        The device.
    path : str or Path
        Destination (JSON).
    **extra
        Further top-level fields (``provenance``, ``skeleton``, ``working_range``).
    """
    doc = device_to_dict(device)
    doc.update(extra)
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")
