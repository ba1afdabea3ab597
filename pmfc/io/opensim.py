"""Import OpenSim models (``.osim``) into pmfc.

:func:`load` reads an OpenSim model (extra ``pmfc[opensim]``) into a :class:`pmfc.Model`:
the independent, unlocked rotational coordinates in CoordinateSet order [rad] (locked
ones frozen at their default; those of CoordinateCouplerConstraints and non-linear
``TransformAxis`` functions become dependent ones), every enabled ``PathActuator`` as a
muscle (``fmax``: ``max_isometric_force``, a plain ``PathActuator``'s ``optimal_force``
[N]; other forces are left out and listed in the metadata), fitted length polynomials
(:mod:`pmfc.io.pathfit`) and the skeleton, checked against OpenSim before it is
returned. :func:`convert` writes it as a model file. Moment arms are geometric,
``-dL/dq``, not OpenSim's force-based ``computeMomentArm``.

What is not handled yet raises :class:`NotImplementedError` naming the joint,
coordinate or constraint: constraints other than coordinate couplers, couplers of
several independent coordinates, unlocked translational coordinates, joints other than
``CustomJoint``, ``PinJoint`` and ``WeldJoint``, ``TransformAxis`` functions other than
linear ones and splines (``SimmSpline``, ``NaturalCubicSpline``, piecewise linear),
and coordinates that drive a translation.

The method: ``docs/importers.md``.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PmfcValueError
from ..model import SPECIFIC_TENSION, Model
from ..muscle import PHYSIOLOGY_FIELDS, MusclePhysiology
from ..paths import PolynomialPaths
from ..skeleton import BodySpec, JointFunction, Skeleton, SkeletonSpec
from ._frames import inv as _inv
from ._frames import rot as _rot
from ._frames import tf as _tf
from .pathfit import FIT_METHOD, fit_sampled_paths, holdout_summary
from .storage import Motion, read_motion, write_storage  # re-exported: motion files (no opensim needed)

__all__ = ["load", "convert", "DEFAULT_HAND_MARKER", "read_motion", "write_storage", "Motion"]

#: Marker used as the hand point when ``hand_marker`` is not given (if the model has it).
DEFAULT_HAND_MARKER = "r_radius_styloid"

_INSTALL_HINT = (
    "pmfc.io.opensim needs the OpenSim Python package ('opensim'), which is not "
    "installed: pip install 'pmfc[opensim]' (or conda install -c opensim-org opensim)"
)


def _check_osim_document(path: Path) -> None:
    """A PmfcValueError naming ``path`` unless it is XML whose root element is ``<OpenSimDocument>``.

    OpenSim's own message for anything else is Simbody's XML internals ("The given Node was
    not an Element"); this says what the file is instead.
    """
    import xml.etree.ElementTree as ET

    try:
        for _, elem in ET.iterparse(str(path), events=("start",)):
            root = elem.tag
            break
        else:  # pragma: no cover - iterparse raises on an empty document
            root = None
    except ET.ParseError as e:
        raise PmfcValueError(f"{path}: not an OpenSim model file: it is not XML ({e})") from None
    except UnicodeDecodeError:
        raise PmfcValueError(f"{path}: not an OpenSim model file: it is not XML text") from None
    if root != "OpenSimDocument":
        raise PmfcValueError(f"{path}: not an OpenSim model file: its root element is <{root}>, an .osim model's is "
                             "<OpenSimDocument>")


def _import_opensim() -> Any:
    try:
        import opensim
    except ImportError as e:  # pragma: no cover - exercised only without opensim
        raise ImportError(_INSTALL_HINT) from e
    return opensim


@contextmanager
def _quiet_logger(osim: Any) -> Iterator[None]:
    """Silence OpenSim's info/warning output (missing meshes) while importing.

    OpenSim's logger also writes everything it logs to ``opensim.log`` in the current
    folder (a file it creates on its first message, here the "Set log level" of the
    restore); the import removes that file sink first, so it leaves no ``opensim.log``
    behind (``opensim.Logger.addFileSink()`` adds one back).
    """
    try:
        osim.Logger.removeFileSink()
    except Exception:  # noqa: BLE001 - bindings without it (OpenSim < 4.2) have no opensim.log either
        pass
    try:
        old = osim.Logger.getLevelString()
    except Exception:  # noqa: BLE001 - older bindings
        old = None
    osim.Logger.setLevelString("error")
    try:
        yield
    finally:
        if old:  # OpenSim announces the restored level on stdout ("[info] Set log level to Info."): not ours to print
            _without_stdout(lambda: osim.Logger.setLevelString(old))


def _without_stdout(call: Any) -> None:
    """Run ``call`` with the process's file descriptor 1 sent to ``os.devnull`` (C++ logging goes there)."""
    import os
    import sys

    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):  # no file descriptor 1 to redirect: say it, then
        call()
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            call()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _vec3(v: Any) -> np.ndarray:
    return np.array([float(v[0]), float(v[1]), float(v[2])])


def _from_simtk(X: Any) -> np.ndarray:
    R = X.R()
    return _tf(np.array([[R.get(i, j) for j in range(3)] for i in range(3)]), _vec3(X.p()))



def _names(arr: Any) -> list[str]:
    return [arr.get(i) for i in range(arr.getSize())]


def _body_names(model: Any) -> list[str]:
    """Names of the model's bodies (excluding ground)."""
    bs = model.getBodySet()
    return [bs.get(i).getName() for i in range(bs.getSize())]


# -- coordinates and constraints --------------------------------------------------------
@dataclass
class _Coordinate:
    name: str
    joint: str
    obj: Any
    lower: float
    upper: float
    default: float


def _property_double(obj: Any, name: str, default: float) -> float:
    try:
        import opensim

        return float(opensim.PropertyHelper.getValueDouble(obj.getPropertyByName(name)))
    except Exception:  # noqa: BLE001 - bindings without the property helper
        return default


#: Spline-like OpenSim functions: piecewise cubics (or lower) between their knots.
_SPLINES = ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction", "GCVSpline", "PiecewiseConstantFunction")


def _joint_function(
    osim: Any, f: Any, coordinate: str, lo: float, hi: float, what: str, scale: float = 1.0
) -> JointFunction:
    """An OpenSim function of one coordinate as an exact piecewise polynomial (times ``scale``).

    LinearFunction and Constant convert exactly; spline-like functions become a cubic
    Hermite piece per knot interval (exact for cubic splines and their linear or
    cubic extrapolation), checked against OpenSim's own values around the range.
    """
    cls = f.getConcreteClassName()
    lin = osim.LinearFunction.safeDownCast(f)
    if lin is not None:
        return JointFunction.linear(coordinate, scale * float(lin.getSlope()), scale * float(lin.getIntercept()))
    con = osim.Constant.safeDownCast(f)
    if con is not None:
        return JointFunction(coordinate, np.zeros(0), np.zeros(1), np.array([[scale * float(con.getValue())]]))
    if cls not in _SPLINES:
        raise NotImplementedError(
            f"{what}: coordinate {coordinate!r} acts through a {cls}; pmfc.io.opensim handles "
            f"LinearFunction, Constant and {', '.join(_SPLINES)}"
        )
    down = getattr(osim, cls).safeDownCast(f)
    knots = np.array([float(down.getX(i)) for i in range(down.getNumberOfPoints())])

    def value(x: float) -> float:
        return float(f.calcValue(osim.Vector(1, float(x))))

    # A cubic (in x - a) through 4 values inside [a, b]: exact for a cubic piece, and it
    # needs no derivative (calcDerivative's SWIG signature clashes with Pinocchio's
    # std::vector<int> converter once both are imported).
    def cubic(a: float, b: float) -> np.ndarray:
        u = (b - a) * np.array([0.05, 0.35, 0.65, 0.95])
        return np.linalg.solve(np.vander(u, 4, increasing=True), [value(a + x) for x in u])

    # piece 0 below the first knot, one per knot interval, the last from the last knot up
    origins = [knots[0] - 1.0] + list(knots)
    C = np.array([cubic(knots[0] - 1.0, knots[0])]
                 + [cubic(a, b) for a, b in zip(knots[:-1], knots[1:], strict=True)]
                 + [cubic(knots[-1], knots[-1] + 1.0)])
    out = JointFunction(coordinate, knots, np.array(origins), scale * C)
    xs = np.concatenate([np.linspace(min(lo, knots[0]) - 0.5, max(hi, knots[-1]) + 0.5, 301), knots])
    want = scale * np.array([value(x) for x in xs])
    err = float(np.abs(out.evaluate(xs) - want).max())
    if err > 1e-8 * max(1.0, float(np.abs(want).max())):
        raise NotImplementedError(
            f"{what}: the {cls} of coordinate {coordinate!r} is not a cubic between its knots "
            f"(off by {err:.3g}); pmfc.io.opensim cannot represent it exactly"
        )
    return out


def _couplers(osim: Any, model: Any, path: str, ranges: dict[str, tuple[float, float]]) -> dict[str, JointFunction]:
    """Dependent coordinates of the enforced CoordinateCouplerConstraints, as functions."""
    cs = model.getConstraintSet()
    out: dict[str, JointFunction] = {}
    for i in range(cs.getSize()):
        c = cs.get(i)
        if not c.get_isEnforced():
            continue
        cc = osim.CoordinateCouplerConstraint.safeDownCast(c)
        if cc is None:
            raise NotImplementedError(
                f"{path}: constraint {c.getName()!r} ({c.getConcreteClassName()}) is not supported "
                "by pmfc.io.opensim; it handles CoordinateCouplerConstraints only"
            )
        indep = _names(cc.getIndependentCoordinateNames())
        dep = cc.getDependentCoordinateName()
        if len(indep) != 1:
            raise NotImplementedError(
                f"{path}: CoordinateCouplerConstraint {c.getName()!r} makes {dep!r} a function of "
                f"{indep}; pmfc.io.opensim handles couplers with one independent coordinate"
            )
        if indep[0] not in ranges:
            raise NotImplementedError(
                f"{path}: CoordinateCouplerConstraint {c.getName()!r} makes {dep!r} a function of "
                f"{indep[0]!r}, which is not an independent, unlocked rotational coordinate"
            )
        scale = _property_double(cc, "scale_factor", 1.0)
        out[dep] = _joint_function(osim, cc.getFunction(), indep[0], *ranges[indep[0]],
                                   f"{path}: CoordinateCouplerConstraint {c.getName()!r}", scale)
    chained = [d for d, f in out.items() if f.coordinate in out]
    if chained:
        raise NotImplementedError(f"{path}: coupled coordinates {chained} follow other coupled coordinates")
    return out


def _coupled_how(osim: Any, coord: Any) -> str:
    """Say how a coordinate with OpenSim's 'coupled' motion type drives its joint."""
    cj = osim.CustomJoint.safeDownCast(coord.getJoint())
    if cj is None:
        return "drives its joint non-linearly"
    st = cj.getSpatialTransform()
    uses = []
    for k in range(6):
        ta = st.getTransformAxis(k)
        if coord.getName() in _names(ta.getCoordinateNamesInArray()):
            uses.append(f"{ta.getName()} through a {ta.get_function().getConcreteClassName()}")
    return "drives " + (", ".join(uses) if uses else "its joint non-linearly")


def _dependent_names(osim: Any, model: Any) -> set[str]:
    """Names of the coordinates that enforced CoordinateCouplerConstraints make dependent."""
    cs = model.getConstraintSet()
    out = set()
    for i in range(cs.getSize()):
        cc = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i))
        if cc is not None and cs.get(i).get_isEnforced():
            out.add(cc.getDependentCoordinateName())
    return out


def _classify_coordinates(osim: Any, model: Any, path: str) -> tuple[list[_Coordinate], dict[str, float]]:
    """Free (independent, unlocked, rotational) coordinates and frozen (locked) ones.

    Coordinates made dependent by coordinate couplers are neither; coordinates whose
    motion OpenSim calls 'coupled' (they turn joint axes through non-linear functions)
    are free, and :func:`_joint_motion` makes those axes dependent coordinates.
    """
    free: list[_Coordinate] = []
    frozen: dict[str, float] = {}
    dependent = _dependent_names(osim, model)
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        c = cs.get(i)
        name, joint = c.getName(), c.getJoint().getName()
        default = float(c.getDefaultValue())
        motion = c.getMotionType()
        if c.get_locked():
            frozen[name] = default
            continue
        if name in dependent:
            continue
        if motion == osim.Coordinate.Translational:
            raise NotImplementedError(
                f"{path}: coordinate {name!r} of joint {joint!r} is translational; "
                "pmfc.io.opensim handles rotational coordinates only (lock it in the .osim "
                "to freeze it at its default value)"
            )
        if motion not in (osim.Coordinate.Rotational, osim.Coordinate.Coupled):
            raise NotImplementedError(
                f"{path}: coordinate {name!r} of joint {joint!r} {_coupled_how(osim, c)}; "
                "pmfc.io.opensim handles rotational coordinates"
            )
        lo, hi = float(c.getRangeMin()), float(c.getRangeMax())
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise PmfcValueError(f"{path}: coordinate {name!r} has an invalid range [{lo}, {hi}] rad")
        if not lo <= default <= hi:
            raise PmfcValueError(
                f"{path}: coordinate {name!r}: default value {default} rad is outside its "
                f"range [{lo}, {hi}] rad"
            )
        free.append(_Coordinate(name, joint, c, lo, hi, default))
    if not free:
        raise PmfcValueError(f"{path}: the model has no unlocked rotational coordinate")
    return free, frozen


# -- skeleton ---------------------------------------------------------------------------
@dataclass
class _Axis:
    """One rotation of a joint: ``R(axis, sign * q + offset)``, a constant angle, or a function.

    With ``function`` set, ``coordinate`` names a dependent coordinate (a coupler's, or
    one made for a TransformAxis driven through a non-linear function) whose value
    ``function(q)`` is the angle; ``sign`` is then 1 and ``offset`` 0.
    """

    axis: np.ndarray
    coordinate: str | None  # None: constant rotation by ``offset``
    sign: float
    offset: float
    function: JointFunction | None = None


def _joint_motion(
    osim: Any, joint: Any, free: dict[str, tuple[float, float]], frozen: dict[str, float],
    couplers: dict[str, JointFunction], path: str,
) -> tuple[np.ndarray, list[_Axis]]:
    """Constant translation (parent frame) and the rotation sequence of a joint.

    The joint transform is ``X_PC(q) = Trans(p) * R_1 * R_2 * R_3``, each ``R_k`` about
    its axis in the frame rotated by the ones before (this is how OpenSim's
    CustomJoint composes its TransformAxes; :func:`load` checks the result against
    OpenSim's own kinematics). ``free`` maps the free coordinates to their ranges;
    ``couplers`` the coupled (dependent) coordinates to their functions.
    """
    jname, cls = joint.getName(), joint.getConcreteClassName()
    where = f"{path}: joint {jname!r} ({cls})"
    own = [joint.get_coordinates(i).getName() for i in range(joint.numCoordinates())]
    p = np.zeros(3)
    axes: list[_Axis] = []
    if cls == "WeldJoint":
        pass
    elif cls == "PinJoint":
        c = own[0]
        z = np.array([0.0, 0.0, 1.0])
        axes.append(_Axis(z, None, 0.0, frozen[c]) if c in frozen else _Axis(z, c, 1.0, 0.0))
    elif cls == "CustomJoint":
        st = osim.CustomJoint.safeDownCast(joint).getSpatialTransform()
        for k in range(6):
            ta = st.getTransformAxis(k)
            axis = _vec3(ta.getAxis())
            n = np.linalg.norm(axis)
            names = _names(ta.getCoordinateNamesInArray())
            f = ta.get_function()
            fcls = f.getConcreteClassName()
            what = f"{where}, {ta.getName()}"
            if len(names) > 1:
                raise NotImplementedError(f"{what} is a function of several coordinates {names}")
            coord = names[0] if names else None
            if coord is None or coord in frozen:
                value = float(f.calcValue(osim.Vector(1, 0.0 if coord is None else frozen[coord])))
                if value != 0.0 and n < 1e-12:
                    raise PmfcValueError(f"{what} has a zero axis")
                if value == 0.0:
                    continue
                if k < 3:
                    axes.append(_Axis(axis / n, None, 0.0, value))
                else:
                    p += value * axis / n
                continue
            if coord not in free and coord not in couplers:
                raise NotImplementedError(f"{what} is driven by {coord!r}, which is not an independent coordinate")
            if k >= 3:
                raise NotImplementedError(
                    f"{what}: rotational coordinate {coord!r} drives a translation; "
                    "pmfc.io.opensim handles joints whose translations are constant"
                )
            if n < 1e-12:
                raise PmfcValueError(f"{what} has a zero axis")
            lin = osim.LinearFunction.safeDownCast(f)
            unit = lin is not None and abs(abs(float(lin.getSlope())) - 1.0) <= 1e-12
            if coord in free and unit:
                axes.append(_Axis(axis / n, coord, float(np.sign(lin.getSlope())), float(lin.getIntercept())))
            elif coord in free:  # a non-linear (or scaled) function of a free coordinate
                fn = _joint_function(osim, f, coord, *free[coord], what)
                axes.append(_Axis(axis / n, f"{jname}_{ta.getName()}", 1.0, 0.0, fn))
            elif lin is not None:  # a linear function of a coupled coordinate: compose
                g = couplers[coord]
                a, b = float(lin.getSlope()), float(lin.getIntercept())
                c = a * np.asarray(g.coefficients, float)
                c[:, 0] += b
                fn = JointFunction(g.coordinate, g.breaks, g.origins, c)
                name = coord if (a, b) == (1.0, 0.0) else f"{jname}_{ta.getName()}"
                axes.append(_Axis(axis / n, name, 1.0, 0.0, fn))
            else:
                raise NotImplementedError(
                    f"{what}: coupled coordinate {coord!r} drives the rotation through a {fcls}; "
                    "pmfc.io.opensim handles linear functions of coupled coordinates"
                )
    else:
        raise NotImplementedError(
            f"{where} is not supported; pmfc.io.opensim handles CustomJoint, PinJoint and WeldJoint"
        )
    driven = [a.coordinate for a in axes if a.coordinate is not None and a.function is None]
    for c in own:
        if c in free and driven.count(c) > 1:
            raise NotImplementedError(
                f"{where}: coordinate {c!r} drives {driven.count(c)} rotation axes directly; pmfc needs "
                "every coordinate to drive at most one revolute axis with slope ±1"
            )
    return p, axes


def _inertia_matrix(inertia: Any) -> np.ndarray:
    """SimTK inertia (moments Ixx Iyy Izz, products Ixy Ixz Iyz) as a 3x3 tensor [kg m²]."""
    m, pr = _vec3(inertia.getMoments()), _vec3(inertia.getProducts())
    return np.array([[m[0], pr[0], pr[1]], [pr[0], m[1], pr[2]], [pr[1], pr[2], m[2]]])


@dataclass
class _SkeletonBuild:
    spec: SkeletonSpec
    body_frames: dict[str, np.ndarray]  # OpenSim body -> pose of its pmfc frame in the body
    joint_kinds: dict[str, str]
    hand_marker: str | None


def _build_skeleton(
    osim: Any, model: Any, free: list[_Coordinate], frozen: dict[str, float],
    couplers: dict[str, JointFunction], hand_marker: str | None, path: str,
) -> _SkeletonBuild:
    ground = model.getGround().getName()
    free_ranges = {c.name: (c.lower, c.upper) for c in free}
    couplings: dict[str, JointFunction] = {}
    joints = _joint_list(model, path)
    # pose of each pmfc body frame in its OpenSim body frame
    X_BF: dict[str, np.ndarray] = {ground: np.eye(4)}
    bodies: list[BodySpec] = []
    # pmfc's root is called "ground" whatever OpenSim calls it; intermediate frames of
    # multi-axis joints get names no OpenSim body has.
    pmfc_name = {ground: "ground"}
    used_names = {"ground"} | set(_body_names(model))
    kinds: dict[str, str] = {}
    pending = list(joints)
    while pending:
        ready = [j for j in pending if j.getParentFrame().findBaseFrame().getName() in X_BF]
        if not ready:
            names = [j.getName() for j in pending]
            raise NotImplementedError(f"{path}: joints {names} do not connect to ground as a tree")
        for j in ready:
            pending.remove(j)
            P, C = j.getParentFrame(), j.getChildFrame()
            pname, bname = P.findBaseFrame().getName(), C.findBaseFrame().getName()
            body = osim.Body.safeDownCast(C.findBaseFrame())
            if body is None:
                raise NotImplementedError(f"{path}: joint {j.getName()!r} has a child that is not a Body")
            kinds[j.getName()] = j.getConcreteClassName()
            p, axes = _joint_motion(osim, j, free_ranges, frozen, couplers, path)
            for a in axes:
                if a.function is not None:
                    if a.coordinate in couplings:
                        raise NotImplementedError(f"{path}: coupled coordinate {a.coordinate!r} drives two axes")
                    couplings[str(a.coordinate)] = a.function
            X = _inv(X_BF[pname]) @ _from_simtk(P.findTransformInBaseFrame()) @ _tf(p=p)
            if bname == "ground":
                raise PmfcValueError(f"{path}: a body is called 'ground', which pmfc reserves for the root")
            pmfc_name[bname] = bname
            chain, X = _axis_chain(axes, X, bname, pmfc_name[pname], used_names)
            # X is now the pose of the child frame C in the last pmfc frame F.
            X_BF[bname] = _from_simtk(C.findTransformInBaseFrame()) @ _inv(X)
            bodies.extend(_chain_bodies(chain, bname, body, X_BF[bname]))
    markers = _skeleton_markers(model, pmfc_name, X_BF)
    if hand_marker is None and DEFAULT_HAND_MARKER in markers:
        hand_marker = DEFAULT_HAND_MARKER
    hand_body = hand_point = None
    if hand_marker is not None:
        if hand_marker not in markers:
            raise PmfcValueError(
                f"{path}: hand marker {hand_marker!r} is not a marker of the model; "
                f"markers: {sorted(markers)}"
            )
        hand_body, hand_point = markers[hand_marker]
    spec = SkeletonSpec(tuple(bodies), markers, hand_body, hand_point, couplings)
    return _SkeletonBuild(spec, X_BF, kinds, hand_marker)


def _joint_list(model: Any, path: str) -> list[Any]:
    """The model's joints; a body that is the child of two joints (a closed loop) raises."""
    js = model.getJointSet()
    joints = [js.get(i) for i in range(js.getSize())]
    by_child: dict[str, Any] = {}
    for j in joints:
        child = j.getChildFrame().findBaseFrame().getName()
        if child in by_child:
            raise NotImplementedError(
                f"{path}: body {child!r} is the child of joints {by_child[child].getName()!r} "
                f"and {j.getName()!r} (a closed loop)"
            )
        by_child[child] = j
    return joints


def _axis_chain(
    axes: list[_Axis], X: np.ndarray, bname: str, parent: str, used_names: set[str],
) -> tuple[list[tuple[str, str, str | None, np.ndarray, np.ndarray]], np.ndarray]:
    """The pmfc bodies of one joint's axes, and the pose left over after the last one.

    ``X`` is the pose of the joint's first frame in the ``parent`` pmfc frame. Each
    driven axis becomes a revolute body (``bname`` for the last one, a new name from
    ``used_names``, which is updated, for the others); a joint without one becomes a
    fixed body. Returns ``(name, parent, coordinate, axis, pose)`` per body and the
    pose of what follows in the last body's frame.
    """
    driven = [a for a in axes if a.coordinate is not None]
    chain: list[tuple[str, str, str | None, np.ndarray, np.ndarray]] = []
    for a in axes:
        # R(axis, sign q + offset) = R(axis, offset) R(sign axis, q)
        X = X @ _tf(_rot(a.axis, a.offset))
        if a.coordinate is None:
            continue
        if a is driven[-1]:
            name = bname
        else:
            name = f"{bname}__{a.coordinate}"
            while name in used_names:
                name += "_"
            used_names.add(name)
        chain.append((name, parent, a.coordinate, a.sign * a.axis, X))
        parent = name
        X = np.eye(4)
    if not driven:
        chain.append((bname, parent, None, np.array([0.0, 0.0, 1.0]), X))
        X = np.eye(4)
    return chain, X


def _chain_bodies(
    chain: list[tuple[str, str, str | None, np.ndarray, np.ndarray]], bname: str, body: Any, X_BF: np.ndarray,
) -> list[BodySpec]:
    """The BodySpecs of a joint's chain; the OpenSim body's mass properties go on ``bname``.

    ``X_BF`` is the pose of the pmfc frame of ``bname`` in the OpenSim body's frame.
    """
    X_FB = _inv(X_BF)
    R_FB = X_FB[:3, :3]
    com = R_FB @ _vec3(body.getMassCenter()) + X_FB[:3, 3]
    inertia = R_FB @ _inertia_matrix(body.getInertia()) @ R_FB.T
    inertia = (inertia + inertia.T) / 2
    out = []
    for name, par, coord, axis, T in chain:
        real = name == bname
        out.append(BodySpec(
            name=name, parent=par, joint="fixed" if coord is None else "revolute",
            coordinate=coord, axis=np.asarray(axis, float),
            translation=T[:3, 3].copy(), rotation=T[:3, :3].copy(),
            mass=float(body.getMass()) if real else 0.0,
            com=com if real else np.zeros(3),
            inertia=inertia if real else np.zeros((3, 3)),
        ))
    return out


def _skeleton_markers(
    model: Any, pmfc_name: dict[str, str], X_BF: dict[str, np.ndarray],
) -> dict[str, tuple[str, np.ndarray]]:
    """The model's markers as (pmfc body, point in its pmfc frame [m])."""
    markers: dict[str, tuple[str, np.ndarray]] = {}
    ms = model.getMarkerSet()
    for i in range(ms.getSize()):
        mk = ms.get(i)
        fr = mk.getParentFrame()
        base = fr.findBaseFrame().getName()
        pt = _from_simtk(fr.findTransformInBaseFrame()) @ np.append(_vec3(mk.get_location()), 1.0)
        markers[mk.getName()] = (pmfc_name[base], (_inv(X_BF[base]) @ pt)[:3])
    return markers


class _Dependents:
    """The coupled coordinates of a model: set from the free ones by their functions.

    OpenSim's ``Model.assemble()`` is not used (it moves independent coordinates; see
    ``../shared/models/README.md``): each dependent value is ``f(q_free)``, its speed
    ``f'(q_free) qd_free``.
    """

    def __init__(self, model: Any, free_names: Sequence[str], couplers: dict[str, JointFunction]):
        cs = model.getCoordinateSet()
        index = {n: i for i, n in enumerate(free_names)}
        self.items = [(cs.get(d), index[f.coordinate], f) for d, f in couplers.items()]

    def set(self, state: Any, q: np.ndarray) -> None:
        """Set the dependent coordinates of ``state`` for the free posture ``q``."""
        for c, i, f in self.items:
            c.setValue(state, float(f.evaluate(q[i])), False)

    def set_speeds(self, state: Any, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the dependent speeds of ``state`` for free speeds ``qd`` at ``q``."""
        for c, i, f in self.items:
            c.setSpeedValue(state, float(f.evaluate(q[i], 1)) * float(qd[i]))


def _check_skeleton(
    osim: Any, model: Any, state: Any, build: _SkeletonBuild, free: list[_Coordinate],
    couplers: dict[str, JointFunction], gravity: np.ndarray, rng: np.random.Generator, path: str,
    n_postures: int = 5,
) -> dict[str, float]:
    """Compare body poses and inverse dynamics of the pmfc skeleton with OpenSim.

    With coupled coordinates, OpenSim's inverse dynamics (every mobility, no constraint
    forces) is projected onto the free coordinates, ``tau = C^T tau_all``, with the
    accelerations ``C qdd + f'' qd²`` of the coupled ones.
    """
    names = [c.name for c in free]
    spec = build.spec
    extra = dict(spec.markers)
    probes = np.vstack([np.zeros(3), 0.1 * np.eye(3)])
    bodies = _body_names(model)
    for b in bodies:
        for k, pt in enumerate(probes):
            extra[f"__check_{b}_{k}"] = (b, pt)
    skel = Skeleton(SkeletonSpec(spec.bodies, extra, spec.hand_body, spec.hand_point, spec.couplings),
                    names, gravity)
    deps = _Dependents(model, names, couplers)
    m2, s2, deps2, c2, u_index = _dynamics_copy(osim, model, names, couplers, path)
    M = len(names)
    ids = osim.InverseDynamicsSolver(m2)
    lo = np.array([c.lower for c in free])
    hi = np.array([c.upper for c in free])
    pos_err = tau_err = tau_scale = 0.0
    body_objs = {b: model.getBodySet().get(b) for b in bodies}
    for t in range(n_postures):
        q = np.array([c.default for c in free]) if t == 0 else lo + (hi - lo) * rng.random(len(free))
        qd = np.zeros(len(free)) if t == 0 else rng.uniform(-2.0, 2.0, len(free))
        qdd = np.zeros(len(free)) if t == 0 else rng.uniform(-5.0, 5.0, len(free))
        for c, v in zip(free, q, strict=True):
            c.obj.setValue(state, float(v), False)
        deps.set(state, q)
        model.realizePosition(state)
        for b in bodies:
            X_GF = _from_simtk(body_objs[b].getTransformInGround(state)) @ build.body_frames[b]
            for k, pt in enumerate(probes):
                want = (X_GF @ np.append(pt, 1.0))[:3]
                got = skel.marker_position(f"__check_{b}_{k}", q)
                pos_err = max(pos_err, float(np.abs(got - want).max()))
        # every mobility's value, speed and acceleration; C = d(all)/d(free)
        C = np.vstack([np.eye(M), np.zeros((len(deps2.items), M))])
        v_all, vd_all, vdd_all = list(q), list(qd), list(qdd)
        for r, (_, i, f) in enumerate(deps2.items):
            d1, d2 = float(f.evaluate(q[i], 1)), float(f.evaluate(q[i], 2))
            C[M + r, i] = d1
            v_all.append(float(f.evaluate(q[i])))
            vd_all.append(d1 * qd[i])
            vdd_all.append(d1 * qdd[i] + d2 * qd[i] ** 2)
        for c, v, vd in zip(c2, v_all, vd_all, strict=True):
            c.setValue(s2, float(v), False)
            c.setSpeedValue(s2, float(vd))
        m2.realizeVelocity(s2)
        udot = osim.Vector(s2.getNU(), 0.0)
        for k, v in zip(u_index, vdd_all, strict=True):
            udot.set(k, float(v))
        tau_os = ids.solve(s2, udot)
        want_tau = C.T @ np.array([tau_os.get(k) for k in u_index])
        got_tau = skel.inverse_dynamics(q, qd, qdd, None)
        tau_err = max(tau_err, float(np.abs(got_tau - want_tau).max()))
        tau_scale = max(tau_scale, float(np.abs(want_tau).max()))
    for c in free:
        c.obj.setValue(state, c.default, False)
    deps.set(state, np.array([c.default for c in free]))
    model.realizePosition(state)
    if pos_err > 1e-9 or tau_err > 1e-7 * max(1.0, tau_scale):
        raise RuntimeError(
            f"{path}: the pmfc skeleton does not reproduce OpenSim's (body poses off by "
            f"{pos_err:.3g} m, inverse dynamics off by {tau_err:.3g} N·m); this model uses a "
            "joint convention pmfc.io.opensim gets wrong - please report it"
        )
    return {"postures": n_postures, "max_body_position_error_m": pos_err, "max_inverse_dynamics_error_Nm": tau_err}


def _dynamics_copy(
    osim: Any, model: Any, names: list[str], couplers: dict[str, JointFunction], path: str,
) -> tuple[Any, Any, _Dependents, list[Any], list[int]]:
    """A copy of the model without forces, for inverse dynamics (:func:`_check_skeleton`).

    Returns the copy, its state, its dependent coordinates, its free then dependent
    coordinates, and the index of each one's mobility in the state's speeds.
    """
    m2 = osim.Model(model)
    fs = m2.getForceSet()
    for i in range(fs.getSize()):
        fs.get(i).set_appliesForce(False)
    s2 = m2.initSystem()
    deps2 = _Dependents(m2, names, couplers)
    c2 = [m2.getCoordinateSet().get(n) for n in names] + [c for c, _, _ in deps2.items]
    u_index = []
    for c in c2:
        for cc in c2:
            cc.setSpeedValue(s2, 0.0)
        c.setSpeedValue(s2, 1.0)
        u = s2.getU()
        hits = [i for i in range(u.size()) if u.get(i) == 1.0]
        if len(hits) != 1:
            raise NotImplementedError(f"{path}: coordinate {c.getName()!r} does not map to one mobility")
        u_index.append(hits[0])
        c.setSpeedValue(s2, 0.0)
    return m2, s2, deps2, c2, u_index


# -- muscles ----------------------------------------------------------------------------
#: Thelen2003Muscle's curve properties read into :class:`pmfc.muscle.MusclePhysiology`:
#: OpenSim property -> (MusclePhysiology field, OpenSim 4.6 default).
_THELEN_PROPERTIES: dict[str, tuple[str, float]] = {
    opensim_name: (field, float(default))
    for field, (opensim_name, default) in PHYSIOLOGY_FIELDS.items()
    if default is not None and opensim_name not in ("max_contraction_velocity", "min_control")
}


def _physiology(picked: list[_Muscle]) -> tuple[MusclePhysiology | None, str]:
    """The muscles' Thelen 2003 parameters, or None and why (another muscle type among them)."""
    others = sorted({m.info["type"] for m in picked if m.info["type"] != "Thelen2003Muscle"})
    if others:
        return None, (f"not imported: pmfc has the Thelen 2003 curves only, and the model has muscles of type "
                      f"{', '.join(others)}")
    values: dict[str, Any] = {field: np.array([m.info[name] for m in picked])
                              for field, (name, _) in PHYSIOLOGY_FIELDS.items()}
    try:
        return MusclePhysiology(**values, muscles=[m.name for m in picked]), "Thelen2003Muscle parameters, all muscles"
    except PmfcValueError as e:  # a value pmfc's curves do not take: import the paths anyway
        return None, f"not imported: {e}"


@dataclass
class _Muscle:
    name: str
    obj: Any  # PathActuator
    fmax: float
    info: dict[str, Any]


def _muscles(osim: Any, model: Any, path: str) -> tuple[list[_Muscle], list[str], list[str]]:
    out: list[_Muscle] = []
    ignored: list[str] = []
    disabled: list[str] = []
    fs = model.getForceSet()
    for i in range(fs.getSize()):
        f = fs.get(i)
        pa = osim.PathActuator.safeDownCast(f)
        if pa is None:
            ignored.append(f"{f.getName()} ({f.getConcreteClassName()})")
            continue
        if not f.get_appliesForce():
            disabled.append(f.getName())
            continue
        mus = osim.Muscle.safeDownCast(f)
        info: dict[str, Any] = {"type": f.getConcreteClassName()}
        if mus is not None:
            fmax = float(mus.getMaxIsometricForce())
            info.update(
                max_isometric_force=fmax,
                optimal_fiber_length=float(mus.getOptimalFiberLength()),
                tendon_slack_length=float(mus.getTendonSlackLength()),
                pennation_angle_at_optimal=float(mus.getPennationAngleAtOptimalFiberLength()),
                max_contraction_velocity=float(mus.getMaxContractionVelocity()),
                min_control=float(mus.getMinControl()),
            )
            if info["type"] == "Thelen2003Muscle":
                for prop, (_, default) in _THELEN_PROPERTIES.items():
                    info[prop] = _property_double(f, prop, default)
        else:
            fmax = float(pa.getOptimalForce())
            info.update(max_isometric_force=fmax, optimal_force=fmax)
        if not (np.isfinite(fmax) and fmax > 0):
            raise PmfcValueError(f"{path}: actuator {f.getName()!r} has a non-positive maximal force {fmax} N")
        out.append(_Muscle(f.getName(), pa, fmax, info))
    if not out:
        raise PmfcValueError(f"{path}: the model has no enabled Muscle or PathActuator")
    return out, ignored, disabled


class _Sampler:
    """Muscle lengths and geometric moment arms from OpenSim at given postures."""

    def __init__(self, model: Any, state: Any, free: list[_Coordinate], muscles: list[_Muscle], source: str,
                 couplers: dict[str, JointFunction] | None = None):
        self.model, self.state, self.free, self.muscles = model, state, free, muscles
        self.n_muscles = len(muscles)
        self.source = source
        self.lo = np.array([c.lower for c in free])
        self.hi = np.array([c.upper for c in free])
        self.default = np.array([c.default for c in free])
        self.deps = _Dependents(model, [c.name for c in free], couplers or {})
        for c in free:
            c.obj.setSpeedValue(state, 0.0)
        self.deps.set_speeds(state, self.default, np.zeros(len(free)))
        self._q = self.default

    def _set(self, q: np.ndarray) -> None:
        for c, v in zip(self.free, q, strict=True):
            c.obj.setValue(self.state, float(v), False)
        self.deps.set(self.state, q)
        self._q = q
        self.model.realizePosition(self.state)

    def lengths(self, Q: np.ndarray, which: Sequence[int]) -> np.ndarray:
        """Lengths [m], shape (S, len(which)), at full postures ``Q`` (S, M)."""
        out = np.empty((len(Q), len(which)))
        for s, q in enumerate(Q):
            self._set(q)
            out[s] = [self.muscles[j].obj.getLength(self.state) for j in which]
        return out

    def sample(self, Q: np.ndarray, coords: Sequence[int], which: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Lengths (S, n) and moment arms (S, C, n) about ``coords`` [m]."""
        L = self.lengths(Q, which)
        A = np.empty((len(Q), len(coords), len(which)))
        st = self.state
        if self.source == "ldot":
            for s, q in enumerate(Q):
                self._set(q)
                for k, i in enumerate(coords):
                    c = self.free[i].obj
                    c.setSpeedValue(st, 1.0)
                    unit = np.zeros(len(self.free))
                    unit[i] = 1.0
                    self.deps.set_speeds(st, q, unit)  # coupled coordinates move with it
                    self.model.realizeVelocity(st)
                    A[s, k] = [-self.muscles[j].obj.getLengtheningSpeed(st) for j in which]
                    c.setSpeedValue(st, 0.0)
                    self.deps.set_speeds(st, q, np.zeros(len(self.free)))
        else:  # central finite differences, one-sided at the ends of the range
            h = 1e-6
            for k, i in enumerate(coords):
                Qp, Qm = Q.copy(), Q.copy()
                Qp[:, i] = np.minimum(Q[:, i] + h, self.hi[i])
                Qm[:, i] = np.maximum(Q[:, i] - h, self.lo[i])
                A[:, k] = -(self.lengths(Qp, which) - self.lengths(Qm, which)) / (Qp[:, i] - Qm[:, i])[:, None]
        self._set(self.default)
        return L, A


class _ReportingSampler:
    """A :class:`_Sampler` that reports the path fit's samplings of groups of muscles.

    (Each muscle's fit is reported by :func:`~pmfc.io.pathfit.fit_sampled_paths` itself,
    its ``progress``.)
    """

    def __init__(self, sampler: _Sampler, report: Callable[[str], None]):
        self._sampler, self._report = sampler, report

    def __getattr__(self, name: str) -> Any:  # lo, hi, default, n_muscles, ...
        return getattr(self._sampler, name)

    def _note(self, which: Sequence[int], n_postures: int) -> None:
        if len(which) > 1 and n_postures > 50:
            self._report(f"path fit: sampling {n_postures} postures of {len(which)} muscles")

    def lengths(self, Q: np.ndarray, which: Sequence[int]) -> np.ndarray:
        return self._sampler.lengths(Q, which)

    def sample(self, Q: np.ndarray, coords: Sequence[int], which: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        self._note(which, len(Q))
        return self._sampler.sample(Q, coords, which)


_LICENSE_RE = re.compile(r"\bLicen[cs]e[ds]?\b\s*[:\-]?\s*(.+?)(?:\.\s|\.$|$)", re.IGNORECASE | re.DOTALL)


def _license(*texts: str) -> str | None:
    """The licence a model states in its credits or publications ("License: ..."), if any."""
    for text in texts:
        m = _LICENSE_RE.search(text)
        if m:
            return " ".join(m.group(1).split())
    return None


def load(
    path: str | Path,
    *,
    hand_marker: str | None = None,
    name: str | None = None,
    max_degree: int = 20,
    samples: int = 1600,
    holdout: int = 400,
    moment_arm_source: str = "ldot",
    length_weight: float = 0.1,
    crossing_tol: float = 1e-7,
    jump_tol: float | None = 0.5e-3,
    kink_tol: float | None = 2e-3,
    specific_tension: float = SPECIFIC_TENSION,
    seed: int = 0,
    muscles: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> Model:
    """Import an OpenSim model file as a :class:`pmfc.Model`.

    Parameters
    ----------
    path : str or Path
        The ``.osim`` file. Mesh (``.vtp``) files are not needed.
    hand_marker : str, optional
        Marker whose point becomes the model's hand point (where ``hand_force`` acts).
        By default ``"r_radius_styloid"`` if the model has it, else no hand point.
    name : str, optional
        Model name; the OpenSim model's name by default.
    max_degree : int
        Largest total degree of the length polynomials tried.
    samples : int
        Training postures per group of muscles that cross the same coordinates: a
        tensor grid of Chebyshev-Lobatto points with ``floor(samples**(1/C))`` points
        per coordinate (at most 400), or scrambled Sobol points (``samples`` rounded
        up to a power of 2) plus the corners of the range when that grid would have
        fewer than 5 points per coordinate.
    holdout : int
        Random postures (uniform over the range) per group, used to choose each
        polynomial's degree and reported in the metadata.
    moment_arm_source : {"ldot", "fd"}
        Geometric moment arms from OpenSim's lengthening speed at unit coordinate
        speed (``"ldot"``) or from central finite differences of the length (step
        1e-6 rad, ``"fd"``).
    length_weight : float
        Weight of the length samples against the moment-arm samples in the fit
        [1/rad] (see :func:`pmfc.io.pathfit.fit_path`).
    crossing_tol : float
        A muscle crosses a coordinate when moving that coordinate over its range
        changes the muscle's length by more than this [m].
    jump_tol : float or None
        A moment arm that jumps by more than this [m] between samples 5 mrad apart,
        at the same angle whatever the other coordinates (OpenSim's wrapping surfaces
        do this), splits the muscle's length into pieces at those angles
        (:class:`~pmfc.paths.MusclePiecewise`), each fitted on its own. ``None``
        fits one polynomial whatever the data.
    kink_tol : float or None
        A moment arm whose slope jumps by more than this [m/rad] at a fixed angle (a
        path that starts wrapping over a surface: arm26's triceps at 71° of elbow flexion,
        its brachialis at 45°) splits the length there too; a single polynomial cannot
        follow a kink and spreads its error over the range (0.2–0.3 mm of moment arm on
        arm26). ``None`` looks for no kinks.
    specific_tension : float
        ``eps`` [N/m²]: ``pcsa = fmax / eps``, so that the model's ``fmax`` is
        OpenSim's maximal isometric force.
    seed : int
        Seed of the random postures (the import is deterministic for a given seed).
    muscles : sequence of str, optional
        The muscles to import, in order; every enabled muscle and PathActuator by
        default.
    progress : callable, optional
        Called with a line of text as each step of the import starts (reading the
        file, the skeleton and its check, then the path fit muscle by muscle), for a
        caller to show; the import is silent without it.

    Returns
    -------
    Model
        The model, with ``metadata`` holding the source file, its credits,
        publications and licence (if the file states one), the OpenSim version, each
        actuator's OpenSim parameters, the fit accuracy on held-out postures and the
        result of the skeleton check.

    Raises
    ------
    ImportError
        Without the ``opensim`` package (``pip install 'pmfc[opensim]'``).
    FileNotFoundError
        If ``path`` does not exist.
    NotImplementedError
        For model features that pmfc cannot represent yet (couplers and other
        constraints, translational or dependent coordinates, unsupported joints or
        TransformAxis functions); the message names the joint, coordinate or
        constraint.
    ValueError
        For an unknown ``hand_marker``, invalid ranges, or no muscles.
    RuntimeError
        If the converted skeleton does not reproduce OpenSim's body poses (to 1 nm)
        and inverse dynamics at random states (a joint convention this importer gets
        wrong; please report it).

    Notes
    -----
    OpenSim's logger writes to ``opensim.log`` in the current folder; the import removes
    that file sink (for the rest of the process: ``opensim.Logger.addFileSink()`` adds
    it back), so it leaves no such file behind.

    Locked coordinates are frozen at their default value: they are not model
    coordinates, their joint axes become fixed rotations (or translations), and
    muscle paths are sampled with them at that value; ``metadata["frozen_coordinates"]``
    lists them. Coordinates with ``clamped`` set are treated like any other; the
    model's ranges are the OpenSim ranges.

    Muscles that cross no coordinate get a constant length. Samples for the muscles
    that cross the same coordinates are shared, with every other coordinate at its
    default value.
    """
    osim = _import_opensim()
    muscle_names = muscles
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such OpenSim model file: {path}")
    if moment_arm_source not in ("ldot", "fd"):
        raise PmfcValueError(f"moment_arm_source must be 'ldot' or 'fd', got {moment_arm_source!r}")
    if samples < 10 or holdout < 10:
        raise PmfcValueError(f"samples and holdout must be at least 10, got {samples} and {holdout}")
    where = str(path)
    _check_osim_document(path)
    rng = np.random.default_rng(seed)
    say = progress if progress is not None else (lambda text: None)
    with _quiet_logger(osim):
        say(f"reading {path.name} with OpenSim")
        try:
            model = osim.Model(str(path))
        except Exception as e:  # OpenSim raises RuntimeError with its own message
            raise PmfcValueError(f"{where}: OpenSim could not read the model: {e}") from e
        free, frozen = _classify_coordinates(osim, model, where)
        couplers = _couplers(osim, model, where, {c.name: (c.lower, c.upper) for c in free})
        state = model.initSystem()
        for c in free:
            c.obj.setValue(state, c.default, False)
        _Dependents(model, [c.name for c in free], couplers).set(state, np.array([c.default for c in free]))
        model.realizePosition(state)
        say(f"building the skeleton ({len(free)} coordinates: {', '.join(c.name for c in free)})")
        build = _build_skeleton(osim, model, free, frozen, couplers, hand_marker, where)
        gravity = _vec3(model.getGravity())
        say("checking the skeleton against OpenSim's body poses and inverse dynamics")
        check = _check_skeleton(osim, model, state, build, free, couplers, gravity, rng, where)
        found, ignored, disabled = _muscles(osim, model, where)
        picked = _pick_muscles(found, muscle_names, where)
        sampler: Any = _Sampler(model, state, free, picked, moment_arm_source, couplers)
        if progress is not None:
            say(f"fitting the paths of {len(picked)} muscles (up to degree {max_degree}, {samples} training and "
                f"{holdout} held-out postures per group of muscles)")
            sampler = _ReportingSampler(sampler, progress)
        polys, stats = fit_sampled_paths(
            sampler, [c.name for c in free], [m.name for m in picked], rng,
            max_degree=max_degree, samples=samples, holdout=holdout, length_weight=length_weight,
            crossing_tol=crossing_tol, jump_tol=jump_tol, kink_tol=kink_tol, seed=seed,
            progress=None if progress is None else (lambda text: progress(f"path fit: {text}")),
        )
    coords = [c.name for c in free]
    metadata = _metadata(
        osim, model, path, build, frozen, ignored, disabled, picked, stats, moment_arm_source, check,
        {"max_degree": max_degree, "samples": samples, "holdout": holdout, "length_weight": length_weight,
         "crossing_tol_m": crossing_tol, "jump_tol_m": jump_tol, "kink_tol_m_per_rad": kink_tol, "seed": seed},
    )
    fmax = np.array([m.fmax for m in picked])
    physiology, how = _physiology(picked)
    metadata["physiology"] = how
    out = Model(
        name or model.getName(), coords, [m.name for m in picked], fmax / specific_tension,
        PolynomialPaths(coords, polys),
        ranges=[[c.lower, c.upper] for c in free], default_posture=[c.default for c in free],
        fmax=fmax, specific_tension=specific_tension, gravity=gravity, skeleton=build.spec,
        metadata=metadata, physiology=physiology,
    )
    return out


def _pick_muscles(found: list[_Muscle], muscle_names: Sequence[str] | None, where: str) -> list[_Muscle]:
    """The muscles to import: ``muscle_names`` in order (each must be in ``found``), or all found."""
    if muscle_names is None:
        return found
    have = {m.name: m for m in found}
    unknown = [n for n in muscle_names if n not in have]
    if unknown:
        raise PmfcValueError(f"{where}: muscles {unknown} are not enabled muscles of the model; "
                             f"it has {sorted(have)}")
    return [have[n] for n in muscle_names]


def _metadata(
    osim: Any, model: Any, path: Path, build: _SkeletonBuild, frozen: dict[str, float], ignored: list[str],
    disabled: list[str], picked: list[_Muscle], stats: dict[str, dict[str, Any]], moment_arm_source: str,
    check: dict[str, float], settings: dict[str, Any],
) -> dict[str, Any]:
    """The imported model's ``metadata`` (see :func:`load`); ``settings`` are the fit's."""
    summary = holdout_summary(stats)
    from .. import __version__

    metadata: dict[str, Any] = {
        "source": path.name,
        "source_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "opensim_model_name": model.getName(),
        "credits": model.get_credits(),
        "publications": model.get_publications(),
    }
    lic = _license(model.get_credits(), model.get_publications())
    if lic:
        metadata["license"] = lic
    metadata.update({
        "made_by": "pmfc.io.opensim",
        "pmfc_version": __version__,
        "opensim_version": osim.GetVersionAndDate(),
        "hand_marker": build.hand_marker,
        "frozen_coordinates": frozen,
        "joints": build.joint_kinds,
        "ignored_forces": ignored,
        "disabled_actuators": disabled,
        "opensim_muscles": {m.name: m.info for m in picked},
        "path_fit": {
            "method": FIT_METHOD,
            "moment_arm_source": moment_arm_source,
            "settings": settings,
            "holdout_summary": summary,
            "muscles": stats,
        },
        "skeleton_check": check,
    })
    return metadata


def convert(path: str | Path, out: str | Path, **kwargs: Any) -> Model:
    """Import an OpenSim model and write it as a pmfc model file.

    Parameters
    ----------
    path : str or Path
        The ``.osim`` file.
    out : str or Path
        The pmfc model file (JSON) to write.
    **kwargs
        Passed on to :func:`load` (``hand_marker``, ``name``, ``max_degree``, ...).

    Returns
    -------
    Model
        The imported model (as written).
    """
    model = load(path, **kwargs)
    model.to_file(out)
    return model
