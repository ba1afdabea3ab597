"""The pmfc orthosis file: a validated JSON document (format ``pmfc-orthosis``, version 1).

Two kinds of orthosis: ``"kinematics": "planar"`` (the default: two links in the sagittal
plane, :class:`~pmfc.orthosis.OrthosisLink`) and ``"dh"`` (a serial chain from a
Denavit–Hartenberg table, :class:`~pmfc.orthosis.DHLink`).

The format is documented field by field in ``data/orthoses/README.md``. Reading checks
every field and raises :class:`~pmfc.errors.ModelFileError` naming the file and the
field (``links[1].mass``) with what was expected, like the model and device readers
(:mod:`pmfc.io.modelfile`, :mod:`pmfc.io.devicefile`), whose field reader
(:mod:`pmfc.io._json`) it shares.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelFileError, PmfcTypeError, PmfcValueError
from ..orthosis import DHLink, Orthosis, OrthosisLink, OrthosisParams
from ._json import Reader, load_json

__all__ = ["read_orthosis", "orthosis_from_dict", "orthosis_to_dict", "write_orthosis", "FORMAT", "VERSION"]

FORMAT = "pmfc-orthosis"
VERSION = 1

_ROM = ("flexion_deg", "extension_deg")
_ORTHOSIS_FIELDS = ("format", "version", "name", "description", "kinematics", "base_rotation", "gravity", "links",
                    "metadata")
KINEMATICS = ("planar", "dh")
_DH_FIELDS = ("body", "joint", "theta_offset_deg", "d", "a", "alpha_deg", "mass", "com", "inertia", "lower_deg",
              "upper_deg", "torque_lower", "torque_upper")
_LINK_FIELDS = ("body", "joint", "mass", "inertia", "com", "length", "flexion_deg", "extension_deg", "torque_limit")


def _read_link(r: Reader, ln: Any, w: str) -> OrthosisLink:
    r.known(ln, w, _LINK_FIELDS)
    body = r.get(ln, "body", w, kind=str)
    joint = r.get(ln, "joint", w, kind=str)
    for key, v in (("body", body), ("joint", joint)):
        if not v:
            raise r.fail(f"{w}.{key}", "must not be empty")
    vals = {key: r.number(ln, key, w, positive=True) for key in ("mass", "inertia", "length")}
    com = r.number(ln, "com", w)
    if com < 0:
        raise r.fail(f"{w}.com", f"expected a distance >= 0 [m], got {com}")
    rom = {}
    for key in _ROM:
        v = r.number(ln, key, w)
        if not 0 <= v <= 360:
            raise r.fail(f"{w}.{key}", f"expected an angle in [0, 360] degrees, got {v}")
        rom[key] = math.radians(v)
    if rom["flexion_deg"] + rom["extension_deg"] <= 0:
        raise r.fail(w, "the range of motion is empty (flexion_deg + extension_deg must be > 0)")
    limit = r.number(ln, "torque_limit", w, positive=True, default=None)
    return OrthosisLink(
        body=body, joint=joint, com=com, flexion=rom["flexion_deg"], extension=rom["extension_deg"],
        torque_limit=math.inf if limit is None else limit, **vals,
    )


def _read_dh_link(r: Reader, ln: Any, w: str) -> DHLink:
    r.known(ln, w, _DH_FIELDS)
    body = r.get(ln, "body", w, kind=str)
    joint = r.get(ln, "joint", w, kind=str)
    for key, v in (("body", body), ("joint", joint)):
        if not v or v == "ground":
            raise r.fail(f"{w}.{key}", "must be a non-empty name other than 'ground'")
    ang = {key: math.radians(r.number(ln, key, w)) for key in ("theta_offset_deg", "alpha_deg", "lower_deg",
                                                                 "upper_deg")}
    if not ang["lower_deg"] < ang["upper_deg"]:
        raise r.fail(w, "the range of motion is empty (lower_deg must be < upper_deg)")
    d, a = r.number(ln, "d", w), r.number(ln, "a", w)
    mass = r.number(ln, "mass", w, positive=True)
    com = r.array(r.get(ln, "com", w), f"{w}.com", (3,))
    inertia = r.array(r.get(ln, "inertia", w), f"{w}.inertia", (3, 3))
    lo = r.get(ln, "torque_lower", w, None, (int, float))
    hi = r.get(ln, "torque_upper", w, None, (int, float))
    lo = -math.inf if lo is None else r.number(ln, "torque_lower", w)
    hi = math.inf if hi is None else r.number(ln, "torque_upper", w, positive=True)
    if not lo < 0:
        raise r.fail(f"{w}.torque_lower", f"expected a negative torque [N·m] (the lower bound), got {lo}")
    return DHLink(body=body, joint=joint, theta_offset=ang["theta_offset_deg"], d=d, a=a, alpha=ang["alpha_deg"],
                  mass=mass, com=com, inertia=inertia, lower=ang["lower_deg"], upper=ang["upper_deg"],
                  torque_lower=lo, torque_upper=hi)


def orthosis_from_dict(doc: dict, path: str = "<dict>") -> Orthosis:
    """Build an :class:`~pmfc.orthosis.Orthosis` from a parsed ``pmfc-orthosis`` document (validating it).

    Parameters
    ----------
    doc : dict
        The document, as parsed from JSON (format: ``data/orthoses/README.md``).
    path : str
        Where the document came from, for error messages.

    Returns
    -------
    Orthosis

    Raises
    ------
    ModelFileError
        Naming ``path`` and the offending field (``links[1].mass``), for any invalid field.
    """
    r = Reader(str(path))
    name = r.header(doc, FORMAT, VERSION)
    r.known(doc, "", _ORTHOSIS_FIELDS)
    description = r.get(doc, "description", "", "", str)
    g = r.number(doc, "gravity", "", default=9.80665)
    if g < 0:
        raise r.fail("gravity", f"expected the magnitude of gravity (>= 0) [m/s²], acting along -y; got {g}")
    kinematics = r.get(doc, "kinematics", "", "planar", str)
    if kinematics not in KINEMATICS:
        raise r.fail("kinematics", f"expected one of {list(KINEMATICS)}, got {kinematics!r}")
    raw = r.get(doc, "links", "", kind=list)
    base = None
    links: list[Any]
    if kinematics == "planar":
        if isinstance(raw, list) and raw and isinstance(raw[0], dict) and "theta_offset_deg" in raw[0] \
                and "kinematics" not in doc:
            raise r.fail("kinematics", 'missing: the links are DH links (theta_offset_deg, ...); set '
                                       '"kinematics": "dh"')
        if "base_rotation" in doc:
            raise r.fail("base_rotation", "is for \"kinematics\": \"dh\"; a planar orthosis hangs in the x-y plane")
        if len(raw) != 2:
            raise r.fail("links", f"expected 2 links (upper arm, forearm), got {len(raw)}")
        links = [_read_link(r, ln, f"links[{k}]") for k, ln in enumerate(raw)]
        if links[0].body == "ground" or links[1].body == "ground":
            raise r.fail("links", "a body may not be called 'ground'")
    else:
        if not raw:
            raise r.fail("links", "expected at least one link")
        links = [_read_dh_link(r, ln, f"links[{k}]") for k, ln in enumerate(raw)]
        if "base_rotation" in doc:
            base = r.array(r.get(doc, "base_rotation", ""), "base_rotation", (3, 3))
            if np.abs(base.T @ base - np.eye(3)).max() > 1e-9 or np.linalg.det(base) < 0:
                raise r.fail("base_rotation", "expected a rotation matrix (rows; orthonormal, determinant +1)")
    for key in ("body", "joint"):
        seen: dict[str, int] = {}
        for k, ln in enumerate(links):
            v = getattr(ln, key)
            if v in seen:
                raise r.fail(f"links[{k}].{key}", f"must differ from links[{seen[v]}].{key} ({v!r})")
            seen[v] = k
    metadata = r.get(doc, "metadata", "", {}, dict)
    r.done()
    params = OrthosisParams(name=name, links=tuple(links), gravity=g, description=description, metadata=metadata,
                            base_rotation=None if base is None else tuple(map(tuple, base.tolist())))
    try:
        return Orthosis(params)
    except ValueError as e:
        raise ModelFileError(str(path), "<orthosis>", str(e)) from e


def read_orthosis(path: str | Path) -> Orthosis:
    """Read and validate a pmfc orthosis file (format ``pmfc-orthosis``, version 1).

    Parameters
    ----------
    path : str or Path
        The JSON file.

    Returns
    -------
    Orthosis

    Raises
    ------
    ModelFileError
        Naming the file and the field, for a missing file, invalid JSON or any invalid field.
    """
    if not isinstance(path, (str, Path)) or isinstance(path, bytes):
        raise PmfcTypeError(f"path must be a file path (str or pathlib.Path), got {type(path).__name__} {path!r:.60}")
    path = Path(path)
    return orthosis_from_dict(load_json(path), str(path))


def orthosis_to_dict(orthosis: Orthosis) -> dict:
    """The ``pmfc-orthosis`` document of an orthosis (inverse of :func:`orthosis_from_dict`).

    Parameters
    ----------
    orthosis : Orthosis
        The orthosis (its :attr:`~pmfc.orthosis.Orthosis.params`; the origin is not part of
        the format).

    Returns
    -------
    dict
        Ranges of motion in degrees, everything else in SI units; ``torque_limit`` only
        where finite.
    """
    p = orthosis.params
    if p.kinematics == "dh":
        dh = []
        for ln in p.links:
            e: dict[str, Any] = {
                "body": ln.body, "joint": ln.joint, "theta_offset_deg": math.degrees(ln.theta_offset), "d": ln.d,
                "a": ln.a, "alpha_deg": math.degrees(ln.alpha), "mass": ln.mass,
                "com": np.asarray(ln.com, float).tolist(), "inertia": np.asarray(ln.inertia, float).tolist(),
                "lower_deg": math.degrees(ln.lower), "upper_deg": math.degrees(ln.upper)}
            if math.isfinite(ln.torque_lower):
                e["torque_lower"] = ln.torque_lower
            if math.isfinite(ln.torque_upper):
                e["torque_upper"] = ln.torque_upper
            dh.append(e)
        out = {"format": FORMAT, "version": VERSION, "name": p.name, "description": p.description,
               "kinematics": "dh"}
        if p.base_rotation is not None:
            out["base_rotation"] = np.asarray(p.base_rotation, float).tolist()
        out.update({"gravity": p.gravity, "links": dh, "metadata": dict(p.metadata)})
        return out
    links = []
    for ln in p.links:
        d: dict[str, Any] = {"body": ln.body, "joint": ln.joint, "mass": ln.mass, "inertia": ln.inertia,
                             "com": ln.com, "length": ln.length, "flexion_deg": math.degrees(ln.flexion),
                             "extension_deg": math.degrees(ln.extension)}
        if math.isfinite(ln.torque_limit):
            d["torque_limit"] = ln.torque_limit
        links.append(d)
    return {"format": FORMAT, "version": VERSION, "name": p.name, "description": p.description,
            "gravity": p.gravity, "links": links, "metadata": dict(p.metadata)}


def write_orthosis(orthosis: Orthosis, path: str | Path) -> None:
    """Write an orthosis file (format ``pmfc-orthosis``).

    Parameters
    ----------
    orthosis : Orthosis
        The orthosis.
    path : str or Path
        Destination (JSON).
    """
    if not isinstance(orthosis, Orthosis):
        hint = f"; load it first: pmfc.load_orthosis({orthosis!r})" if isinstance(orthosis, str) else ""
        raise PmfcTypeError(f"orthosis must be a pmfc.Orthosis, got {type(orthosis).__name__}{hint}")
    if not isinstance(path, (str, Path)) or isinstance(path, bytes):
        raise PmfcTypeError(f"path must be a file path (str or pathlib.Path), got {type(path).__name__} {path!r:.60}")
    text = json.dumps(orthosis_to_dict(orthosis), indent=2, ensure_ascii=False) + "\n"
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as e:
        raise PmfcValueError(f"cannot write the orthosis file {str(path)!r}: {e.strerror or e}") from None
