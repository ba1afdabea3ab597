"""Import OpenSim models (``.osim``) into pmfc.

:func:`load` reads an OpenSim model with the ``opensim`` Python package (the pip extra
``pmfc[opensim]``) and builds a :class:`pmfc.Model`:

* **Coordinates**: the model's independent, unlocked rotational coordinates, in the
  order of its CoordinateSet, with their ranges and default values [rad]. Locked
  coordinates are frozen at their default value (their joint axes become fixed).
* **Muscles**: every enabled ``PathActuator`` in the force set (``Muscle`` is one):
  ``fmax`` is the muscle's ``max_isometric_force`` (a plain ``PathActuator``'s
  ``optimal_force``) [N] and ``pcsa = fmax / specific_tension`` [m²]. Other forces
  (ligaments, coordinate limit forces, ...) are listed in the metadata and left out.
* **Lengths**: for each muscle, the coordinates it crosses (its length changes when
  that coordinate moves), then its musculotendon length and its geometric moment
  arms ``-dL/dq`` (OpenSim's lengthening speed at unit coordinate speed, or central
  finite differences of the length) on a grid over the range of motion of those
  coordinates, fitted by a total-degree polynomial (:mod:`pmfc.io.pathfit`) whose
  degree is chosen on held-out postures. The held-out errors go to the metadata.
* **Skeleton**: bodies, joints, inertial properties and markers in pmfc's frame
  convention (:mod:`pmfc.skeleton`), and the model's gravity. The result is checked
  against OpenSim itself (body poses, inverse dynamics) before it is returned.

What is not handled yet raises :class:`NotImplementedError` naming the joint,
coordinate or constraint: coordinate couplers and other constraints (dependent
coordinates), unlocked translational coordinates, joints other than ``CustomJoint``,
``PinJoint`` and ``WeldJoint``, ``TransformAxis`` functions other than linear ones
with slope ±1, and coordinates that drive a translation or more than one axis.

Notes
-----
OpenSim's ``computeMomentArm`` is a force-based moment arm that can differ from the
geometric ``-dL/dq`` (moving path points, wrapping); pmfc's polynomial is a length
function, so its moment arms are geometric by construction. With approximate
wrapping (OpenSim's ellipsoid wraps) the lengthening speed is not always the
derivative of OpenSim's own length, and the length itself can jump; the fit then
follows the moment arms (``length_weight``) and the metadata shows the disagreement.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..model import SPECIFIC_TENSION, Model
from ..paths import MusclePiecewise, MusclePolynomial, PolynomialPaths
from ..skeleton import BodySpec, Skeleton, SkeletonSpec
from .pathfit import fit_path

__all__ = ["load", "convert", "DEFAULT_HAND_MARKER"]

#: Marker used as the hand point when ``hand_marker`` is not given (if the model has it).
DEFAULT_HAND_MARKER = "r_radius_styloid"

_INSTALL_HINT = (
    "pmfc.io.opensim needs the OpenSim Python package ('opensim'), which is not "
    "installed: pip install 'pmfc[opensim]' (or conda install -c opensim-org opensim)"
)


def _import_opensim() -> Any:
    try:
        import opensim
    except ImportError as e:  # pragma: no cover - exercised only without opensim
        raise ImportError(_INSTALL_HINT) from e
    return opensim


@contextmanager
def _quiet_logger(osim: Any) -> Iterator[None]:
    """Silence OpenSim's info/warning output (missing meshes) while importing."""
    try:
        old = osim.Logger.getLevelString()
    except Exception:  # noqa: BLE001 - older bindings
        old = None
    osim.Logger.setLevelString("error")
    try:
        yield
    finally:
        if old:
            osim.Logger.setLevelString(old)


# -- small geometry helpers (4x4 homogeneous transforms) ---------------------------------
def _tf(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    R, p = T[:3, :3], T[:3, 3]
    return _tf(R.T, -R.T @ p)


def _vec3(v: Any) -> np.ndarray:
    return np.array([float(v[0]), float(v[1]), float(v[2])])


def _from_simtk(X: Any) -> np.ndarray:
    R = X.R()
    return _tf(np.array([[R.get(i, j) for j in range(3)] for i in range(3)]), _vec3(X.p()))


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about the unit vector ``axis`` by ``angle`` [rad] (Rodrigues)."""
    a = np.asarray(axis, float)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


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


def _check_constraints(osim: Any, model: Any, path: str) -> None:
    cs = model.getConstraintSet()
    active = [cs.get(i) for i in range(cs.getSize()) if cs.get(i).get_isEnforced()]
    if not active:
        return
    couplers = [c for c in active if osim.CoordinateCouplerConstraint.safeDownCast(c) is not None]
    if couplers:
        c = osim.CoordinateCouplerConstraint.safeDownCast(couplers[0])
        more = ""
        if len(couplers) > 1:
            others = ", ".join(repr(x.getName()) for x in couplers[1:6])
            more = f" (and {len(couplers) - 1} more: {others}{' ...' if len(couplers) > 6 else ''})"
        raise NotImplementedError(
            f"{path}: CoordinateCouplerConstraint {c.getName()!r} makes coordinate "
            f"{c.getDependentCoordinateName()!r} a function of "
            f"{_names(c.getIndependentCoordinateNames())}{more}; pmfc.io.opensim does not "
            "handle coordinate couplers (dependent coordinates) yet"
        )
    c = active[0]
    raise NotImplementedError(
        f"{path}: constraint {c.getName()!r} ({c.getConcreteClassName()}) is not supported "
        "by pmfc.io.opensim; only models without enforced constraints can be imported"
    )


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


def _classify_coordinates(osim: Any, model: Any, path: str) -> tuple[list[_Coordinate], dict[str, float]]:
    """Free (independent, unlocked, rotational) coordinates and frozen (locked) ones."""
    free: list[_Coordinate] = []
    frozen: dict[str, float] = {}
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        c = cs.get(i)
        name, joint = c.getName(), c.getJoint().getName()
        default = float(c.getDefaultValue())
        motion = c.getMotionType()
        if c.get_locked():
            frozen[name] = default
            continue
        if motion == osim.Coordinate.Translational:
            raise NotImplementedError(
                f"{path}: coordinate {name!r} of joint {joint!r} is translational; "
                "pmfc.io.opensim handles rotational coordinates only (lock it in the .osim "
                "to freeze it at its default value)"
            )
        if motion != osim.Coordinate.Rotational:
            raise NotImplementedError(
                f"{path}: coordinate {name!r} of joint {joint!r} {_coupled_how(osim, c)} "
                "(OpenSim calls its motion 'coupled'); pmfc.io.opensim handles rotations "
                "driven linearly, with slope ±1, by one coordinate"
            )
        lo, hi = float(c.getRangeMin()), float(c.getRangeMax())
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"{path}: coordinate {name!r} has an invalid range [{lo}, {hi}] rad")
        if not lo <= default <= hi:
            raise ValueError(
                f"{path}: coordinate {name!r}: default value {default} rad is outside its "
                f"range [{lo}, {hi}] rad"
            )
        free.append(_Coordinate(name, joint, c, lo, hi, default))
    if not free:
        raise ValueError(f"{path}: the model has no unlocked rotational coordinate")
    return free, frozen


# -- skeleton ---------------------------------------------------------------------------
@dataclass
class _Axis:
    """One rotation of a joint: ``R(axis, sign * q + offset)`` or a constant angle."""

    axis: np.ndarray
    coordinate: str | None  # None: constant rotation by ``offset``
    sign: float
    offset: float


def _joint_motion(
    osim: Any, joint: Any, free: set[str], frozen: dict[str, float], path: str
) -> tuple[np.ndarray, list[_Axis]]:
    """Constant translation (parent frame) and the rotation sequence of a joint.

    The joint transform is ``X_PC(q) = Trans(p) * R_1 * R_2 * R_3``, each ``R_k`` about
    its axis in the frame rotated by the ones before (this is how OpenSim's
    CustomJoint composes its TransformAxes; :func:`load` checks the result against
    OpenSim's own kinematics).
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
                    raise ValueError(f"{what} has a zero axis")
                if value == 0.0:
                    continue
                if k < 3:
                    axes.append(_Axis(axis / n, None, 0.0, value))
                else:
                    p += value * axis / n
                continue
            if coord not in free:
                raise NotImplementedError(f"{what} is driven by {coord!r}, which is not an independent coordinate")
            if k >= 3:
                raise NotImplementedError(
                    f"{what}: rotational coordinate {coord!r} drives a translation; "
                    "pmfc.io.opensim handles joints whose translations are constant"
                )
            lin = osim.LinearFunction.safeDownCast(f)
            if lin is None:
                raise NotImplementedError(
                    f"{what}: coordinate {coord!r} drives the rotation through a {fcls}; "
                    "pmfc.io.opensim handles only LinearFunction with slope ±1"
                )
            slope, intercept = float(lin.getSlope()), float(lin.getIntercept())
            if abs(abs(slope) - 1.0) > 1e-12:
                raise NotImplementedError(
                    f"{what}: coordinate {coord!r} drives the rotation with slope {slope}; "
                    "pmfc.io.opensim handles only slope ±1"
                )
            if n < 1e-12:
                raise ValueError(f"{what} has a zero axis")
            axes.append(_Axis(axis / n, coord, float(np.sign(slope)), intercept))
    else:
        raise NotImplementedError(
            f"{where} is not supported; pmfc.io.opensim handles CustomJoint, PinJoint and WeldJoint"
        )
    driven = [a.coordinate for a in axes if a.coordinate is not None]
    for c in own:
        if c in free and driven.count(c) != 1:
            raise NotImplementedError(
                f"{where}: coordinate {c!r} drives {driven.count(c)} rotation axes; pmfc needs "
                "every coordinate to drive exactly one revolute axis"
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
    hand_marker: str | None, path: str,
) -> _SkeletonBuild:
    ground = model.getGround().getName()
    free_names = {c.name for c in free}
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
            p, axes = _joint_motion(osim, j, free_names, frozen, path)
            X = _inv(X_BF[pname]) @ _from_simtk(P.findTransformInBaseFrame()) @ _tf(p=p)
            driven = [a for a in axes if a.coordinate is not None]
            if bname == "ground":
                raise ValueError(f"{path}: a body is called 'ground', which pmfc reserves for the root")
            pmfc_name[bname] = bname
            parent = pmfc_name[pname]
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
            # X is now the pose of the child frame C in the last pmfc frame F.
            X_BF[bname] = _from_simtk(C.findTransformInBaseFrame()) @ _inv(X)
            X_FB = _inv(X_BF[bname])
            R_FB = X_FB[:3, :3]
            com = R_FB @ _vec3(body.getMassCenter()) + X_FB[:3, 3]
            inertia = R_FB @ _inertia_matrix(body.getInertia()) @ R_FB.T
            inertia = (inertia + inertia.T) / 2
            for name, par, coord, axis, T in chain:
                real = name == bname
                bodies.append(BodySpec(
                    name=name, parent=par, joint="fixed" if coord is None else "revolute",
                    coordinate=coord, axis=np.asarray(axis, float),
                    translation=T[:3, 3].copy(), rotation=T[:3, :3].copy(),
                    mass=float(body.getMass()) if real else 0.0,
                    com=com if real else np.zeros(3),
                    inertia=inertia if real else np.zeros((3, 3)),
                ))
    markers: dict[str, tuple[str, np.ndarray]] = {}
    ms = model.getMarkerSet()
    for i in range(ms.getSize()):
        mk = ms.get(i)
        fr = mk.getParentFrame()
        base = fr.findBaseFrame().getName()
        pt = _from_simtk(fr.findTransformInBaseFrame()) @ np.append(_vec3(mk.get_location()), 1.0)
        markers[mk.getName()] = (pmfc_name[base], (_inv(X_BF[base]) @ pt)[:3])
    if hand_marker is None and DEFAULT_HAND_MARKER in markers:
        hand_marker = DEFAULT_HAND_MARKER
    hand_body = hand_point = None
    if hand_marker is not None:
        if hand_marker not in markers:
            raise ValueError(
                f"{path}: hand marker {hand_marker!r} is not a marker of the model; "
                f"markers: {sorted(markers)}"
            )
        hand_body, hand_point = markers[hand_marker]
    spec = SkeletonSpec(tuple(bodies), markers, hand_body, hand_point)
    return _SkeletonBuild(spec, X_BF, kinds, hand_marker)


def _check_skeleton(
    osim: Any, model: Any, state: Any, build: _SkeletonBuild, free: list[_Coordinate],
    gravity: np.ndarray, rng: np.random.Generator, path: str, n_postures: int = 5,
) -> dict[str, float]:
    """Compare body poses and inverse dynamics of the pmfc skeleton with OpenSim."""
    names = [c.name for c in free]
    spec = build.spec
    extra = dict(spec.markers)
    probes = np.vstack([np.zeros(3), 0.1 * np.eye(3)])
    bodies = _body_names(model)
    for b in bodies:
        for k, pt in enumerate(probes):
            extra[f"__check_{b}_{k}"] = (b, pt)
    skel = Skeleton(SkeletonSpec(spec.bodies, extra, spec.hand_body, spec.hand_point), names, gravity)
    # a copy of the model without forces, for inverse dynamics
    m2 = osim.Model(model)
    fs = m2.getForceSet()
    for i in range(fs.getSize()):
        fs.get(i).set_appliesForce(False)
    s2 = m2.initSystem()
    c2 = [m2.getCoordinateSet().get(n) for n in names]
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
        model.realizePosition(state)
        for b in bodies:
            X_GF = _from_simtk(body_objs[b].getTransformInGround(state)) @ build.body_frames[b]
            for k, pt in enumerate(probes):
                want = (X_GF @ np.append(pt, 1.0))[:3]
                got = skel.marker_position(f"__check_{b}_{k}", q)
                pos_err = max(pos_err, float(np.abs(got - want).max()))
        for c, v, vd in zip(c2, q, qd, strict=True):
            c.setValue(s2, float(v), False)
            c.setSpeedValue(s2, float(vd))
        m2.realizeVelocity(s2)
        udot = osim.Vector(s2.getNU(), 0.0)
        for k, v in zip(u_index, qdd, strict=True):
            udot.set(k, float(v))
        tau_os = ids.solve(s2, udot)
        want_tau = np.array([tau_os.get(k) for k in u_index])
        got_tau = skel.inverse_dynamics(q, qd, qdd, None)
        tau_err = max(tau_err, float(np.abs(got_tau - want_tau).max()))
        tau_scale = max(tau_scale, float(np.abs(want_tau).max()))
    for c in free:
        c.obj.setValue(state, c.default, False)
    model.realizePosition(state)
    if pos_err > 1e-9 or tau_err > 1e-7 * max(1.0, tau_scale):
        raise RuntimeError(
            f"{path}: the pmfc skeleton does not reproduce OpenSim's (body poses off by "
            f"{pos_err:.3g} m, inverse dynamics off by {tau_err:.3g} N·m); this model uses a "
            "joint convention pmfc.io.opensim gets wrong - please report it"
        )
    return {"postures": n_postures, "max_body_position_error_m": pos_err, "max_inverse_dynamics_error_Nm": tau_err}


# -- muscles ----------------------------------------------------------------------------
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
            )
        else:
            fmax = float(pa.getOptimalForce())
            info.update(max_isometric_force=fmax, optimal_force=fmax)
        if not (np.isfinite(fmax) and fmax > 0):
            raise ValueError(f"{path}: actuator {f.getName()!r} has a non-positive maximal force {fmax} N")
        out.append(_Muscle(f.getName(), pa, fmax, info))
    if not out:
        raise ValueError(f"{path}: the model has no enabled Muscle or PathActuator")
    return out, ignored, disabled


class _Sampler:
    """Muscle lengths and geometric moment arms from OpenSim at given postures."""

    def __init__(self, model: Any, state: Any, free: list[_Coordinate], muscles: list[_Muscle], source: str):
        self.model, self.state, self.free, self.muscles = model, state, free, muscles
        self.source = source
        self.lo = np.array([c.lower for c in free])
        self.hi = np.array([c.upper for c in free])
        self.default = np.array([c.default for c in free])
        for c in free:
            c.obj.setSpeedValue(state, 0.0)

    def _set(self, q: np.ndarray) -> None:
        for c, v in zip(self.free, q, strict=True):
            c.obj.setValue(self.state, float(v), False)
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
                    self.model.realizeVelocity(st)
                    A[s, k] = [-self.muscles[j].obj.getLengtheningSpeed(st) for j in which]
                    c.setSpeedValue(st, 0.0)
        else:  # central finite differences, one-sided at the ends of the range
            h = 1e-6
            for k, i in enumerate(coords):
                Qp, Qm = Q.copy(), Q.copy()
                Qp[:, i] = np.minimum(Q[:, i] + h, self.hi[i])
                Qm[:, i] = np.maximum(Q[:, i] - h, self.lo[i])
                A[:, k] = -(self.lengths(Qp, which) - self.lengths(Qm, which)) / (Qp[:, i] - Qm[:, i])[:, None]
        self._set(self.default)
        return L, A


def _crossings(
    sampler: _Sampler, rng: np.random.Generator, tol: float, n_bases: int = 4, n_steps: int = 9
) -> np.ndarray:
    """``crosses[i, j]``: muscle j's length changes by more than ``tol`` [m] along q_i."""
    M, N = len(sampler.free), len(sampler.muscles)
    bases = [sampler.default] + [sampler.lo + (sampler.hi - sampler.lo) * rng.random(M) for _ in range(n_bases - 1)]
    crosses = np.zeros((M, N), dtype=bool)
    allm = list(range(N))
    for i in range(M):
        for base in bases:
            Q = np.tile(base, (n_steps, 1))
            Q[:, i] = np.linspace(sampler.lo[i], sampler.hi[i], n_steps)
            L = sampler.lengths(Q, allm)
            crosses[i] |= (L.max(axis=0) - L.min(axis=0)) > tol
    return crosses


def _moment_arm_breaks(
    sampler: _Sampler, j: int, i: int, rng: np.random.Generator, jump_tol: float,
    step: float = 0.005, n_bases: int = 3,
) -> list[float]:
    """Angles of coordinate ``i`` where muscle ``j``'s moment arm about it jumps.

    The moment arm is sampled every ``step`` [rad] along ``q_i`` with the other
    coordinates at ``n_bases`` postures (the default one and random ones); a change of
    more than ``jump_tol`` [m] between neighbouring samples is located by bisection to
    1e-7 rad, and is a jump if the moment arm changes by more than ``jump_tol`` within
    1 mrad around it. Only jumps found at the same angle (to 1e-4 rad) at every base
    posture are returned: those are breaks a piecewise length can follow.
    """
    lo, hi = sampler.lo[i], sampler.hi[i]
    xs = np.linspace(lo, hi, int(np.ceil((hi - lo) / step)) + 1)

    def arm(base: np.ndarray, x: np.ndarray) -> np.ndarray:
        Q = np.tile(base, (len(x), 1))
        Q[:, i] = x
        return sampler.sample(Q, [i], [j])[1][:, 0, 0]

    found: list[float] | None = None
    bases = [sampler.default] + [
        sampler.lo + (sampler.hi - sampler.lo) * rng.random(len(sampler.lo)) for _ in range(n_bases - 1)
    ]
    for base in bases:
        a = arm(base, xs)
        locs = []
        for k in np.flatnonzero(np.abs(np.diff(a)) > jump_tol):
            left, right, a_left, a_right = xs[k], xs[k + 1], a[k], a[k + 1]
            while right - left > 1e-7:
                mid = 0.5 * (left + right)
                a_mid = arm(base, np.array([mid]))[0]
                if abs(a_mid - a_left) < abs(a_mid - a_right):
                    left, a_left = mid, a_mid
                else:
                    right, a_right = mid, a_mid
            loc = 0.5 * (left + right)
            # A break changes the moment arm by jump_tol within a millirad; a steep but
            # smooth stretch does not (OpenSim's wraps also make near-jumps, steep
            # transitions a fraction of a millirad wide).
            a_pm = arm(base, np.array([max(lo, loc - 5e-4), min(hi, loc + 5e-4)]))
            if abs(a_pm[1] - a_pm[0]) > jump_tol:
                locs.append(loc)
        if found is None:
            found = locs
        elif len(locs) != len(found) or (locs and np.max(np.abs(np.subtract(locs, found))) > 1e-4):
            return []
    return found or []


def _fit_piecewise(
    sampler: _Sampler, j: int, idx: list[int], names: list[str], split: int, breaks: list[float],
    test: tuple[np.ndarray, np.ndarray, np.ndarray], *, samples: int, holdout: int, seed: int,
    rng: np.random.Generator, fit_kwargs: dict[str, Any],
) -> tuple[MusclePiecewise, dict[str, Any]]:
    """Fit muscle ``j``'s length on the intervals of coordinate ``idx[split]`` between ``breaks``.

    Each piece is fitted by :func:`~pmfc.io.pathfit.fit_path` on its own box of
    postures; the returned statistics are those of the whole piecewise length on the
    held-out postures ``test`` of the muscle's group (plus each piece's own).
    """
    lo, hi = sampler.lo[idx].copy(), sampler.hi[idx].copy()
    edges = [lo[split], *breaks, hi[split]]
    pieces, piece_stats = [], []
    for k in range(len(edges) - 1):
        plo, phi = lo.copy(), hi.copy()
        plo[split], phi[split] = edges[k], edges[k + 1]
        X = _training_points(len(idx), samples, seed + 7919 * (k + 1))
        Xt = rng.uniform(-1.0, 1.0, (holdout, len(idx)))
        Q = np.tile(sampler.default, (len(X), 1))
        Qt = np.tile(sampler.default, (len(Xt), 1))
        Q[:, idx] = (plo + phi) / 2 + (phi - plo) / 2 * X
        Qt[:, idx] = (plo + phi) / 2 + (phi - plo) / 2 * Xt
        L, A = sampler.sample(Q, idx, [j])
        Lt, At = sampler.sample(Qt, idx, [j])
        fit = fit_path(names, plo, phi, Q[:, idx], L[:, 0], A[:, :, 0], Q_test=Qt[:, idx],
                       lengths_test=Lt[:, 0], moment_arms_test=At[:, :, 0], **fit_kwargs)
        pieces.append(fit.polynomial)
        piece_stats.append({"range": [float(edges[k]), float(edges[k + 1])], **fit.stats})
    pw = MusclePiecewise(names[split], np.array(breaks), tuple(pieces))
    Qt, Lt, At = test
    paths = PolynomialPaths(names, [pw])
    eL = paths.lengths(Qt)[:, 0] - Lt
    eA = np.abs(paths.moment_arms(Qt)[:, :, 0] - At)
    stats = {
        "coordinates": names, "split_coordinate": names[split], "breaks_rad": [float(b) for b in breaks],
        "degree": max(p["degree"] for p in piece_stats), "holdout_samples": int(len(Lt)),
        "length_rms_m": float(np.sqrt(np.mean(eL**2))), "length_median_m": float(np.median(np.abs(eL))),
        "length_max_m": float(np.abs(eL).max()), "moment_arm_rms_m": float(np.sqrt(np.mean(eA**2))),
        "moment_arm_median_m": float(np.median(eA)), "moment_arm_p90_m": float(np.percentile(eA, 90)),
        "moment_arm_max_m": float(eA.max()),
        "moment_arm_max_by_coordinate_m": {c: float(eA[:, i].max()) for i, c in enumerate(names)},
        "pieces": piece_stats,
    }
    return pw, stats


def _training_points(C: int, samples: int, seed: int) -> np.ndarray:
    """Normalised training postures in [-1, 1]^C: a Chebyshev-Lobatto grid, or Sobol points."""
    if C == 0:
        return np.zeros((1, 0))
    n = min(int(np.floor(samples ** (1.0 / C) + 1e-9)), 400)
    if n >= 5:
        nodes = -np.cos(np.pi * np.arange(n) / (n - 1))
        grids = np.meshgrid(*([nodes] * C), indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)
    from scipy.stats import qmc

    m = int(np.ceil(np.log2(samples)))
    pts = qmc.Sobol(d=C, scramble=True, seed=seed).random_base2(m) * 2 - 1
    corners = np.array(np.meshgrid(*([[-1.0, 1.0]] * C), indexing="ij")).reshape(C, -1).T
    return np.vstack([corners, pts])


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
    specific_tension: float = SPECIFIC_TENSION,
    seed: int = 0,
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
    specific_tension : float
        ``eps`` [N/m²]: ``pcsa = fmax / eps``, so that the model's ``fmax`` is
        OpenSim's maximal isometric force.
    seed : int
        Seed of the random postures (the import is deterministic for a given seed).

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
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such OpenSim model file: {path}")
    if moment_arm_source not in ("ldot", "fd"):
        raise ValueError(f"moment_arm_source must be 'ldot' or 'fd', got {moment_arm_source!r}")
    if samples < 10 or holdout < 10:
        raise ValueError(f"samples and holdout must be at least 10, got {samples} and {holdout}")
    where = str(path)
    rng = np.random.default_rng(seed)
    with _quiet_logger(osim):
        try:
            model = osim.Model(str(path))
        except Exception as e:  # OpenSim raises RuntimeError with its own message
            raise ValueError(f"{where}: OpenSim could not read the model: {e}") from e
        _check_constraints(osim, model, where)
        free, frozen = _classify_coordinates(osim, model, where)
        state = model.initSystem()
        for c in free:
            c.obj.setValue(state, c.default, False)
        model.realizePosition(state)
        build = _build_skeleton(osim, model, free, frozen, hand_marker, where)
        gravity = _vec3(model.getGravity())
        check = _check_skeleton(osim, model, state, build, free, gravity, rng, where)
        muscles, ignored, disabled = _muscles(osim, model, where)
        sampler = _Sampler(model, state, free, muscles, moment_arm_source)
        crosses = _crossings(sampler, rng, crossing_tol)
        groups: dict[tuple[int, ...], list[int]] = {}
        for j in range(len(muscles)):
            groups.setdefault(tuple(np.flatnonzero(crosses[:, j]).tolist()), []).append(j)
        polys: list[MusclePolynomial | MusclePiecewise | None] = [None] * len(muscles)
        stats: dict[str, dict] = {}
        for g, (idx, which) in enumerate(sorted(groups.items())):
            idx_l = list(idx)
            lo, hi = sampler.lo[idx_l], sampler.hi[idx_l]
            X = _training_points(len(idx_l), samples, seed + g)
            Xt = rng.uniform(-1.0, 1.0, (holdout if idx_l else 1, len(idx_l)))
            Q = np.tile(sampler.default, (len(X), 1))
            Qt = np.tile(sampler.default, (len(Xt), 1))
            Q[:, idx_l] = (lo + hi) / 2 + (hi - lo) / 2 * X
            Qt[:, idx_l] = (lo + hi) / 2 + (hi - lo) / 2 * Xt
            L, A = sampler.sample(Q, idx_l, which)
            Lt, At = sampler.sample(Qt, idx_l, which)
            names = [free[i].name for i in idx_l]
            fit_kwargs: dict[str, Any] = {"max_degree": max_degree, "length_weight": length_weight}
            for k, j in enumerate(which):
                # Moment arms that jump at fixed angles (OpenSim wrapping) get a
                # piecewise length, split along the coordinate with the largest jumps.
                breaks = {}
                if jump_tol is not None:
                    for pos, i in enumerate(idx_l):
                        b = _moment_arm_breaks(sampler, j, i, rng, jump_tol)
                        if b:
                            breaks[pos] = b
                if breaks:
                    split = max(breaks, key=lambda pos: len(breaks[pos]))
                    polys[j], stats[muscles[j].name] = _fit_piecewise(
                        sampler, j, idx_l, names, split, breaks[split], (Qt[:, idx_l], Lt[:, k], At[:, :, k]),
                        samples=samples, holdout=holdout, seed=seed + g, rng=rng, fit_kwargs=fit_kwargs,
                    )
                    if len(breaks) > 1:
                        stats[muscles[j].name]["unsplit_jumps_rad"] = {
                            names[pos]: b for pos, b in breaks.items() if pos != split}
                    continue
                fit = fit_path(
                    names, lo, hi, Q[:, idx_l], L[:, k], A[:, :, k],
                    Q_test=Qt[:, idx_l], lengths_test=Lt[:, k], moment_arms_test=At[:, :, k],
                    **fit_kwargs,
                )
                polys[j] = fit.polynomial
                stats[muscles[j].name] = fit.stats
    coords = [c.name for c in free]
    summary = {
        "length_rms_m": float(np.sqrt(np.mean([s["length_rms_m"] ** 2 for s in stats.values()]))),
        "length_max_m": max(s["length_max_m"] for s in stats.values()),
        "moment_arm_rms_m": float(np.sqrt(np.mean([s["moment_arm_rms_m"] ** 2 for s in stats.values()]))),
        "moment_arm_p90_m": max(s["moment_arm_p90_m"] for s in stats.values()),
        "moment_arm_max_m": max(s["moment_arm_max_m"] for s in stats.values()),
        "worst_moment_arm": max(stats, key=lambda m: stats[m]["moment_arm_max_m"]),
    }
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
        "opensim_muscles": {m.name: m.info for m in muscles},
        "path_fit": {
            "method": "total-degree polynomial in x = (q - center) / scale on [-1, 1], "
                      "least squares on lengths and moment arms jointly (Huber-reweighted), "
                      "degree chosen on held-out postures; one polynomial per interval of a "
                      "coordinate where the moment arm jumps at fixed angles",
            "moment_arm_source": moment_arm_source,
            "settings": {
                "max_degree": max_degree, "samples": samples, "holdout": holdout,
                "length_weight": length_weight, "crossing_tol_m": crossing_tol,
                "jump_tol_m": jump_tol, "seed": seed,
            },
            "holdout_summary": summary,
            "muscles": stats,
        },
        "skeleton_check": check,
    })
    fmax = np.array([m.fmax for m in muscles])
    out = Model(
        name or model.getName(), coords, [m.name for m in muscles], fmax / specific_tension,
        PolynomialPaths(coords, [p for p in polys if p is not None]),
        ranges=[[c.lower, c.upper] for c in free], default_posture=[c.default for c in free],
        fmax=fmax, specific_tension=specific_tension, gravity=gravity, skeleton=build.spec,
        metadata=metadata,
    )
    return out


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
