"""The pmfc device file: a validated JSON document (format ``pmfc-device``, version 1).

The format is documented field by field in ``data/devices/README.md``. Reading checks
every field and raises :class:`~pmfc.errors.ModelFileError` naming the file and the
field (``actuators[2].free_length``) with what was expected.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ModelFileError
from .modelfile import _load_json, _read_skeleton, _Reader

if TYPE_CHECKING:
    from ..device import Device
    from ..model import Model
    from ..skeleton import Skeleton

__all__ = ["read_device", "device_from_dict", "device_to_dict", "write_device", "FORMAT", "VERSION"]

FORMAT = "pmfc-device"
VERSION = 1


def device_from_dict(doc: dict, path: str = "<dict>", kinematics: Model | Skeleton | None = None) -> Device:
    """Build a :class:`~pmfc.Device` from a parsed device document (validating it).

    Parameters
    ----------
    doc : dict
        The ``pmfc-device`` document, as parsed from JSON.
    path : str
        Where the document came from, for error messages.
    kinematics : Model or Skeleton, optional
        The chain to attach the actuators to. By default the document's own
        ``skeleton`` if it has one, else the bundled model it names (``model``).

    Returns
    -------
    Device

    Raises
    ------
    ModelFileError
        Naming ``path`` and the offending field, for any invalid field.
    """
    from ..bundled import list_models, load_model
    from ..device import PAM_DEFAULTS, Device, PneumaticMuscle
    from ..skeleton import Skeleton

    r = _Reader(str(path))
    name = r.header(doc, FORMAT, VERSION)
    model_name = r.get(doc, "model", "", None, str)
    defaults = dict(PAM_DEFAULTS)
    dd = r.get(doc, "defaults", "", {}, dict)
    for key in dd:
        if key not in PAM_DEFAULTS:
            raise r.fail(f"defaults.{key}", f"unknown field; expected one of {sorted(PAM_DEFAULTS)}")
        defaults[key] = r.number(dd, key, "defaults")

    if kinematics is None:
        if "skeleton" in doc:
            sk = r.get(doc, "skeleton", "", kind=dict)
            cnames = [r.get(c, "name", f"skeleton.coordinates[{i}]", kind=str)
                      for i, c in enumerate(r.get(sk, "coordinates", "skeleton", kind=list))]
            spec = _read_skeleton(r, sk, {c: i for i, c in enumerate(cnames)})
            kinematics = Skeleton(spec, cnames, np.zeros(3))
        elif model_name is not None:
            if model_name not in list_models():
                raise r.fail("model", f"names no bundled model (have {list_models()}); give kinematics= "
                                      "or a skeleton block")
            kinematics = load_model(model_name)
        else:
            raise r.fail("model", "is missing: a device without its own skeleton must name the model it fits")

    r.known(doc, "", _TOP_FIELDS)
    chain = kinematics if isinstance(kinematics, Skeleton) else kinematics.skeleton
    bodies_known = set(chain.body_names())
    acts = []
    for k, a in enumerate(r.get(doc, "actuators", "", kind=list)):
        w = f"actuators[{k}]"
        r.known(a, w, _ACTUATOR_FIELDS)
        aname = r.get(a, "name", w, kind=str)
        path_pts = r.get(a, "path", w, kind=list)
        if len(path_pts) < 2:
            raise r.fail(f"{w}.path", f"needs at least two points (origin, insertion), got {len(path_pts)}")
        bodies = tuple(r.get(pt, "body", f"{w}.path[{i}]", kind=str) for i, pt in enumerate(path_pts))
        for i, b in enumerate(bodies):
            if b not in bodies_known:
                from ..errors import close_names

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
    coords = r.get(doc, "coordinates", "", None, list)
    chain_coords = list(chain.coordinates)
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
    try:
        return Device(acts, kinematics, coordinates=coords, name=name, model=model_name,
                      description=r.get(doc, "description", "", "", str), working_range=working)
    except (ValueError, KeyError) as e:
        raise ModelFileError(str(path), "<device>", str(e)) from e


_TOP_FIELDS = ("format", "version", "name", "model", "skeleton", "coordinates", "description", "provenance",
               "working_range", "defaults", "actuators")
_ACTUATOR_FIELDS = ("name", "path", "free_length", "stiffness", "pressure_max", "force_min", "force_max",
                    "diameter")


def read_device(path: str | Path, kinematics: Model | Skeleton | None = None) -> Device:
    """Read and validate a pmfc device file.

    Parameters
    ----------
    path : str or Path
        A JSON file in the ``pmfc-device`` format.
    kinematics : Model or Skeleton, optional
        The chain to attach the actuators to (see :func:`device_from_dict`).

    Returns
    -------
    Device
    """
    path = Path(path)
    return device_from_dict(_load_json(path), str(path), kinematics)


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
