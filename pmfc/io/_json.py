"""The shared pieces of pmfc's JSON file readers (private module; its names are public to pmfc.io).

:class:`Reader` (field access with errors naming the file and the field),
:func:`load_json` (parse a file) and :func:`read_skeleton` (the ``skeleton`` entry of
a model or device document) are used by :mod:`pmfc.io.modelfile`,
:mod:`pmfc.io.devicefile` and :mod:`pmfc.io.orthosisfile`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelFileError
from ..skeleton import BodySpec, JointFunction, SkeletonSpec

__all__ = ["Reader", "load_json", "read_skeleton"]


class Reader:
    """Field access with errors that name the file and the field.

    Parameters
    ----------
    path : str
        Where the document came from, for error messages.
    """

    def __init__(self, path: str):
        self.path = path

    def fail(self, field: str, problem: str) -> ModelFileError:
        """The error (to raise) for ``problem`` with ``field`` of this file."""
        return ModelFileError(self.path, field, problem)

    def get(self, d: Any, key: str, where: str, default: Any = ..., kind: type | tuple = object) -> Any:
        """Entry ``key`` of the object ``d`` at ``where``, of type ``kind``; ``default`` if missing and given."""
        field = f"{where}.{key}" if where else key
        if not isinstance(d, dict):
            raise self.fail(where or "<top>", f"expected an object, got {type(d).__name__}")
        if key not in d:
            if default is ...:
                raise self.fail(field, "is missing")
            return default
        v = d[key]
        if kind is not object and not isinstance(v, kind):
            names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
            raise self.fail(field, f"expected {names}, got {type(v).__name__}")
        return v

    def known(self, d: Any, where: str, fields: tuple[str, ...]) -> None:
        """A field the format does not have is a typo, not a default: name it."""
        if not isinstance(d, dict):
            return
        from ..errors import close_names

        for key in d:
            if key not in fields:
                hint = close_names(key, fields)
                raise self.fail(f"{where}.{key}" if where else key, "unknown field" + (
                    f"; did you mean {', '.join(map(repr, hint))}?" if hint else f"; expected one of {fields}"))

    def array(
        self, v: Any, field: str, shape: tuple, *, positive: bool = False, dtype: Any = float,
        finite: bool = True,
    ) -> np.ndarray:
        """``v`` as an array of ``shape`` (``None``: any length) and ``dtype``, checked."""
        try:
            a = np.asarray(v, dtype=dtype)
        except (TypeError, ValueError):
            raise self.fail(field, f"expected numbers of shape {shape}, got {v!r:.80}") from None
        if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape, strict=True)):
            raise self.fail(field, f"expected shape {shape}, got {a.shape}")
        if dtype is float and (np.any(np.isnan(a)) or (finite and not np.all(np.isfinite(a)))):
            raise self.fail(field, "must be finite numbers")
        if dtype is int and not np.array_equal(np.asarray(v, dtype=float), a):
            raise self.fail(field, f"expected integers, got {v!r:.80}")
        if positive and np.any(a <= 0):
            raise self.fail(field, "must be positive")
        return a

    def number(self, d: Any, key: str, where: str, *, positive: bool = False, default: Any = ...) -> Any:
        """Entry ``key`` of ``d`` as a finite (``positive``) float; ``default`` (may be None) if missing."""
        v = self.get(d, key, where, default, (int, float))
        if v is None:
            return v
        if not np.isfinite(v) or (positive and v <= 0):
            kind = "positive finite" if positive else "finite"
            raise self.fail(f"{where}.{key}" if where else key, f"expected a {kind} number, got {v}")
        return float(v)

    def header(self, doc: Any, fmt: str, version: int) -> str:
        """Check the document's ``format`` and ``version``; return its ``name``."""
        got = self.get(doc, "format", "", kind=str)
        if got != fmt:
            raise self.fail("format", f"expected {fmt!r}, got {got!r}")
        v = self.get(doc, "version", "", kind=int)
        if isinstance(v, bool) or v != version:
            raise self.fail("version", f"this pmfc reads version {version}, got {v!r}")
        return self.get(doc, "name", "", kind=str)


def load_json(path: Path) -> Any:
    """The parsed JSON of a file; a missing file or invalid JSON raises ModelFileError naming it."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelFileError(str(path), "<file>", "no such file") from None
    except json.JSONDecodeError as e:
        raise ModelFileError(str(path), "<file>", f"not valid JSON: {e}") from None


def _read_couplings(r: Reader, sk: Any, cindex: dict) -> dict[str, JointFunction]:
    """The ``couplings`` of a skeleton document: dependent coordinate -> its function."""
    couplings: dict[str, JointFunction] = {}
    for name, fn in r.get(sk, "couplings", "skeleton", {}, dict).items():
        w = f"skeleton.couplings.{name}"
        if name in cindex:
            raise r.fail(w, f"{name!r} is a model coordinate, so it cannot be a dependent one")
        coord = r.get(fn, "coordinate", w, kind=str)
        if coord not in cindex:
            raise r.fail(f"{w}.coordinate", f"unknown coordinate {coord!r}; the model has {list(cindex)}")
        breaks = r.array(r.get(fn, "breaks", w, []), f"{w}.breaks", (None,))
        origins = r.array(r.get(fn, "origins", w), f"{w}.origins", (len(breaks) + 1,))
        coef = r.array(r.get(fn, "coefficients", w), f"{w}.coefficients", (len(breaks) + 1, None))
        if np.any(np.diff(breaks) <= 0):
            raise r.fail(f"{w}.breaks", f"must increase [rad], got {breaks.tolist()}")
        if coef.shape[1] < 1:
            raise r.fail(f"{w}.coefficients", "each piece needs at least a constant term")
        couplings[name] = JointFunction(coord, breaks, origins, coef)
    return couplings


def read_skeleton(r: Reader, sk: Any, cindex: dict) -> SkeletonSpec:
    """Read and validate the ``skeleton`` entry of a model or device document.

    Parameters
    ----------
    r : Reader
        The field reader of the document (its errors name the file).
    sk : Any
        The parsed ``skeleton`` entry.
    cindex : dict
        The model's coordinates: name -> index.

    Returns
    -------
    SkeletonSpec

    Raises
    ------
    ModelFileError
        Naming the file and the offending ``skeleton.`` field.
    """
    bodies = []
    seen = {"ground"}
    driven: dict[str, str] = {}
    couplings = _read_couplings(r, sk, cindex)
    for b, body in enumerate(r.get(sk, "bodies", "skeleton", kind=list)):
        w = f"skeleton.bodies[{b}]"
        name = r.get(body, "name", w, kind=str)
        parent = r.get(body, "parent", w, kind=str)
        if parent not in seen:
            raise r.fail(f"{w}.parent", f"{parent!r} is not 'ground' or a body listed before this one")
        joint = r.get(body, "joint", w, kind=str)
        coord, axis = None, np.array([0.0, 0.0, 1.0])
        if joint == "revolute":
            coord = r.get(body, "coordinate", w, kind=str)
            if coord not in cindex and coord not in couplings:
                raise r.fail(f"{w}.coordinate", f"unknown coordinate {coord!r}; the model has {list(cindex)}"
                             + (f" and the dependent coordinates {list(couplings)}" if couplings else ""))
            if coord in driven:
                raise r.fail(f"{w}.coordinate", f"{coord!r} already drives body {driven[coord]!r}")
            driven[coord] = name
            axis = r.array(r.get(body, "axis", w), f"{w}.axis", (3,))
            if np.linalg.norm(axis) < 1e-12:
                raise r.fail(f"{w}.axis", "must be a non-zero vector")
        elif joint != "fixed":
            raise r.fail(f"{w}.joint", f"expected 'revolute' or 'fixed', got {joint!r}")
        R = r.array(r.get(body, "rotation", w, np.eye(3).tolist()), f"{w}.rotation", (3, 3))
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise r.fail(f"{w}.rotation", "must be a proper rotation matrix")
        mass = r.number(body, "mass", w)
        if mass < 0:
            raise r.fail(f"{w}.mass", f"must be >= 0 [kg], got {mass}")
        inertia = r.array(r.get(body, "inertia", w), f"{w}.inertia", (3, 3))
        if not np.allclose(inertia, inertia.T) or np.linalg.eigvalsh(inertia).min() < -1e-12:
            raise r.fail(f"{w}.inertia", "must be a symmetric positive semi-definite 3x3 tensor [kg m²]")
        bodies.append(BodySpec(
            name=name, parent=parent, joint=joint, coordinate=coord, axis=axis,
            translation=r.array(r.get(body, "translation", w), f"{w}.translation", (3,)),
            rotation=R, mass=mass,
            com=r.array(r.get(body, "com", w), f"{w}.com", (3,)), inertia=inertia,
        ))
        seen.add(name)
    through = {f.coordinate for d, f in couplings.items() if d in driven}
    missing = [c for c in cindex if c not in driven and c not in through]
    if missing:
        raise r.fail("skeleton.bodies", f"coordinates {missing} drive no revolute joint")
    unused = [d for d in couplings if d not in driven]
    if unused:
        raise r.fail("skeleton.couplings", f"dependent coordinates {unused} drive no revolute joint")
    markers = {}
    for name, mk in r.get(sk, "markers", "skeleton", {}, dict).items():
        w = f"skeleton.markers.{name}"
        body = r.get(mk, "body", w, kind=str)
        if body not in seen:
            raise r.fail(f"{w}.body", f"unknown body {body!r}")
        markers[name] = (body, r.array(r.get(mk, "point", w), f"{w}.point", (3,)))
    hand = r.get(sk, "hand", "skeleton", None, (str, dict))
    hand_body = hand_point = None
    if isinstance(hand, str):
        if hand not in markers:
            raise r.fail("skeleton.hand", f"unknown marker {hand!r}; markers: {sorted(markers)}")
        hand_body, hand_point = markers[hand]
    elif isinstance(hand, dict):
        hand_body = r.get(hand, "body", "skeleton.hand", kind=str)
        if hand_body not in seen:
            raise r.fail("skeleton.hand.body", f"unknown body {hand_body!r}")
        hand_point = r.array(r.get(hand, "point", "skeleton.hand"), "skeleton.hand.point", (3,))
    return SkeletonSpec(tuple(bodies), markers, hand_body, hand_point, couplings)
