"""Import MuJoCo models (MJCF) into pmfc.

:func:`load` reads an MJCF file or a compiled ``mujoco.MjModel`` (extra ``pmfc[mujoco]``)
into a :class:`pmfc.Model`: hinge joints become coordinates (joints that joint equality
constraints couple to them become dependent coordinates), actuators with a tendon
transmission become muscles (``fmax``: ``gainprm[2]`` of ``gaintype="muscle"``), with
fitted or exact (:mod:`pmfc.wrapping`) tendon lengths; the result is checked against
MuJoCo before it is returned. :func:`convert` writes it as a model file,
:class:`Reference` evaluates MuJoCo at its postures (``metadata["mujoco"]``) and
:func:`myo_sim_model` compiles a ``myo-sim`` model. Moment arms are ``-dL/dq`` (MuJoCo's
``actuator_moment`` is ``+dL/dq``); bodies welded to the world merge into ``"ground"``.

Slide, ball and free joints are held at their reference configuration (a free root is
welded to the world there). Not handled (raises :class:`NotImplementedError` naming the
joint or constraint): such joints as coordinates or at other held values, equality
constraints other than joint couplings, couplings of a joint to a dependent joint.

The method: ``docs/importers.md``.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PmfcValueError
from ..model import SPECIFIC_TENSION, Model
from ..paths import Length, MuscleGeometric, PolynomialPaths
from ..skeleton import BodySpec, JointFunction, Skeleton, SkeletonSpec
from ..wrapping import WrapObject
from ._frames import inv as _inv
from ._frames import rot as _rot
from ._frames import tf as _tf
from .pathfit import FIT_METHOD, fit_sampled_paths, holdout_summary

__all__ = ["load", "convert", "Reference", "myo_sim_model"]

_INSTALL_HINT = (
    "pmfc.io.mujoco needs the MuJoCo Python package ('mujoco'), which is not installed: "
    "pip install 'pmfc[mujoco]'"
)


def _import_mujoco() -> Any:
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - exercised only without mujoco
        raise ImportError(_INSTALL_HINT) from e
    return mujoco


def myo_sim_model(name: str = "myoarm_r") -> Any:
    """A compiled MuJoCo model of the ``myo-sim`` package (extra ``pmfc[myo-sim]``).

    The MyoArm's own XML does not compile alone (17 sites of PECM2/3 and LAT1-3 lie in
    the torso files); ``myo_sim`` composes it with its passive torso scaffold, which is
    what this returns for ``"myoarm_r"``.

    Parameters
    ----------
    name : str
        A model name of ``myo_sim.load_model`` (``"myoarm_r"``: the right arm on the
        passive torso).

    Returns
    -------
    mujoco.MjModel
        The compiled model.

    Raises
    ------
    ImportError
        Without the ``myo-sim`` package.
    """
    mj = _import_mujoco()
    try:
        import myo_sim
    except ImportError as e:
        raise ImportError(
            "the MyoSuite models need the 'myo-sim' package: pip install 'pmfc[myo-sim]'"
        ) from e
    # myo_sim's composition warns "Attaching a spec with an empty prefix ..." through
    # Python and through MuJoCo's own handler, which appends to MUJOCO_LOG.TXT in the
    # working directory: both are silenced while it builds.
    old = mj.get_mju_user_warning() if hasattr(mj, "get_mju_user_warning") else None
    if hasattr(mj, "set_mju_user_warning"):
        mj.set_mju_user_warning(lambda msg: None)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return myo_sim.load_model(name)
    finally:
        if hasattr(mj, "set_mju_user_warning"):
            mj.set_mju_user_warning(old)




def _quat(q: Any) -> np.ndarray:
    """Rotation matrix of a MuJoCo quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])



# -- joints ------------------------------------------------------------------------------
@dataclass
class _Joints:
    """How the MuJoCo joints map to pmfc: coordinates, dependents, held values."""

    names: list[str]  # MuJoCo joint names (index = joint id)
    coords: list[int]  # joint ids of the model coordinates, in model order
    sign: np.ndarray  # (M,) +1, or -1 for a flipped coordinate
    pmfc_names: list[str]
    held: dict[int, float]  # joint id -> qpos value (held joints, and dependents of held ones)
    dependent: dict[int, tuple[int, np.ndarray]]  # joint id -> (driver joint id, poly coefficients)

    def qpos(self, m: Any, Q: np.ndarray) -> np.ndarray:
        """Full ``qpos`` (T, nq) of the postures ``Q`` (T, M) (model coordinates)."""
        out = np.tile(m.qpos0, (len(Q), 1))
        for j, v in self.held.items():
            out[:, m.jnt_qposadr[j]] = v
        for i, j in enumerate(self.coords):
            out[:, m.jnt_qposadr[j]] = self.sign[i] * Q[:, i]
        for j, (k, c) in self.dependent.items():
            if j in self.held:
                continue
            ak, aj = m.jnt_qposadr[k], m.jnt_qposadr[j]
            x = out[:, ak] - m.qpos0[ak]
            out[:, aj] = m.qpos0[aj] + np.polyval(c[::-1], x)
        return out

    def coupling(self, m: Any, Q: np.ndarray) -> np.ndarray:
        """``C = d qvel / d q`` (T, nv, M) at the postures ``Q`` (T, M)."""
        C = np.zeros((len(Q), m.nv, len(self.coords)))
        col = {j: i for i, j in enumerate(self.coords)}
        for i, j in enumerate(self.coords):
            C[:, m.jnt_dofadr[j], i] = self.sign[i]
        for j, (k, c) in self.dependent.items():
            if j in self.held or k not in col:
                continue
            i = col[k]
            ak = m.jnt_qposadr[k]
            x = self.sign[i] * Q[:, i] - m.qpos0[ak]
            dc = (np.arange(1, len(c)) * c[1:])[::-1]
            C[:, m.jnt_dofadr[j], i] = np.polyval(dc, x) * self.sign[i] if len(dc) else 0.0
        return C


def _classify_joints(
    mj: Any, m: Any, coordinates: Sequence[str] | None, fixed: Mapping[str, float], flip: Sequence[str],
    names: Mapping[str, str], where: str,
) -> _Joints:
    jname = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in range(m.njnt)]
    jid = {n: j for j, n in enumerate(jname)}
    for kind, given in (("coordinates", coordinates or []), ("fixed", list(fixed)), ("flip", list(flip))):
        unknown = [n for n in given if n not in jid]
        if unknown:
            raise PmfcValueError(f"{where}: {kind} names unknown joints {unknown}; joints: {jname}")
    dependent: dict[int, tuple[int, np.ndarray]] = {}
    for e in range(m.neq):
        if not m.eq_active0[e]:
            continue
        ename = mj.mj_id2name(m, mj.mjtObj.mjOBJ_EQUALITY, e) or f"equality{e}"
        if m.eq_type[e] != mj.mjtEq.mjEQ_JOINT:
            raise NotImplementedError(
                f"{where}: equality constraint {ename!r} (type {mj.mjtEq(m.eq_type[e]).name}) is not "
                "supported; pmfc.io.mujoco handles joint equalities (couplings) only"
            )
        a, b = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        c = np.array(m.eq_data[e][:5], float)
        if b < 0:  # joint held at ref + c0
            dependent[a] = (-1, c[:1])
        else:
            dependent[a] = (b, c)
    for a, (b, _) in dependent.items():
        if b in dependent:
            raise NotImplementedError(
                f"{where}: joint {jname[a]!r} is coupled to {jname[b]!r}, which is itself coupled to "
                f"{jname[dependent[b][0]]!r}; pmfc.io.mujoco handles couplings to independent joints"
            )
    independent = [j for j in range(m.njnt) if j not in dependent]
    if coordinates is None:
        coords = [j for j in independent if m.jnt_type[j] == mj.mjtJoint.mjJNT_HINGE and jname[j] not in fixed]
    else:
        coords = [jid[n] for n in coordinates]
        bad = [jname[j] for j in coords if j in dependent]
        if bad:
            raise PmfcValueError(f"{where}: {bad} follow other joints through equality constraints; "
                                 "they cannot be model coordinates")
        clash = [n for n in coordinates if n in fixed]
        if clash:
            raise PmfcValueError(f"{where}: {clash} are both coordinates and fixed")
    for j in coords:
        if m.jnt_type[j] != mj.mjtJoint.mjJNT_HINGE:
            raise NotImplementedError(
                f"{where}: joint {jname[j]!r} is a {mj.mjtJoint(m.jnt_type[j]).name}; pmfc.io.mujoco "
                "handles hinge joints as coordinates (hold the others with fixed=)"
            )
    if not coords:
        raise PmfcValueError(f"{where}: the model has no hinge joint to use as a coordinate")
    held: dict[int, float] = {}
    for j in range(m.njnt):
        if j in coords or j in dependent:
            continue
        adr = m.jnt_qposadr[j]
        if m.jnt_type[j] != mj.mjtJoint.mjJNT_HINGE:
            if jname[j] in fixed:
                raise NotImplementedError(f"{where}: joint {jname[j]!r} is not a hinge; it can only be "
                                          "held at its reference configuration")
            continue  # slide/ball/free joints stay at qpos0; the skeleton check below says if that is wrong
        held[j] = float(fixed.get(jname[j], m.qpos0[adr]))
    # dependents of held joints (and joints held by an equality alone) are held too
    for a, (b, c) in dependent.items():
        if b < 0:
            held[a] = float(m.qpos0[m.jnt_qposadr[a]] + c[0])
        elif b in held:
            x = held[b] - m.qpos0[m.jnt_qposadr[b]]
            held[a] = float(m.qpos0[m.jnt_qposadr[a]] + np.polyval(c[::-1], x))
    sign = np.array([-1.0 if jname[j] in flip else 1.0 for j in coords])
    pmfc_names = [names.get(jname[j], jname[j]) for j in coords]
    return _Joints(jname, coords, sign, pmfc_names, held, dependent)


# -- skeleton ----------------------------------------------------------------------------
@dataclass
class _SkeletonBuild:
    spec: SkeletonSpec
    body_frames: dict[int, np.ndarray]  # MuJoCo body id -> pose of its pmfc frame in the MuJoCo body frame
    pmfc_body: dict[int, str]  # MuJoCo body id -> pmfc body name ("ground" for welded ones)
    hand: str | None


def _build_skeleton(
    mj: Any, m: Any, joints: _Joints, world_rotation: np.ndarray, markers: Sequence[str] | None,
    hand: str | tuple[str, Any] | None, names: Mapping[str, str], where: str,
) -> _SkeletonBuild:
    bname = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(m.nbody)]
    coord_of = {j: i for i, j in enumerate(joints.coords)}
    couplings: dict[str, JointFunction] = {}
    # pose of each pmfc frame in its MuJoCo body frame; bodies welded to the world are
    # "ground", with the MuJoCo body's pose in the (rotated) world as its frame.
    X_BF: dict[int, np.ndarray] = {0: _tf(world_rotation.T)}
    pmfc_body = {0: "ground"}
    used = {"ground"} | set(bname)
    bodies: list[BodySpec] = []
    for b in range(1, m.nbody):
        parent = int(m.body_parentid[b])
        X = _inv(X_BF[parent]) @ _tf(_quat(m.body_quat[b]), m.body_pos[b])
        par = pmfc_body[parent]
        moving, X = _body_motion(mj, m, b, joints, coord_of, names, couplings, X)
        if not moving and par == "ground":
            X_BF[b] = _inv(X)  # welded to the world: merged into ground
            pmfc_body[b] = "ground"
            continue
        bodies.extend(_body_chain(m, b, bname[b], par, moving, X, used))
        X_BF[b] = _inv(X) if moving else np.eye(4)
        pmfc_body[b] = bname[b]
    mk, hand_body, hand_point, hand_name = _markers_and_hand(mj, m, bname, pmfc_body, X_BF, markers, hand, where)
    spec = SkeletonSpec(tuple(bodies), mk, hand_body, hand_point, couplings)
    return _SkeletonBuild(spec, X_BF, pmfc_body, hand_name)


def _body_motion(
    mj: Any, m: Any, b: int, joints: _Joints, coord_of: dict[int, int], names: Mapping[str, str],
    couplings: dict[str, JointFunction], X: np.ndarray,
) -> tuple[list[tuple[str | None, np.ndarray, np.ndarray]], np.ndarray]:
    """The moving joints of MuJoCo body ``b``: ``(coordinate, axis, pose)`` each, and the pose left over.

    ``X`` is the pose of the body's frame in its pmfc parent's frame; held joints turn
    it, slide, ball and free joints (held at their reference) are skipped, and each
    coordinate or dependent hinge gives one entry (a dependent one also its coupling,
    added to ``couplings``). The returned pose is that of the MuJoCo body frame in the
    last entry's frame (in the parent's if there is none).
    """
    moving: list[tuple[str | None, np.ndarray, np.ndarray]] = []
    for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
        p, a = np.array(m.jnt_pos[j], float), np.array(m.jnt_axis[j], float)
        ref = float(m.qpos0[m.jnt_qposadr[j]])
        if j in joints.held:
            X = X @ _tf(p=p) @ _tf(_rot(a, joints.held[j] - ref)) @ _tf(p=-p)
            continue
        if m.jnt_type[j] != mj.mjtJoint.mjJNT_HINGE:
            continue  # a slide, ball or free joint held at its reference: no motion
        if j in coord_of:
            i = coord_of[j]
            coord, axis = joints.pmfc_names[i], joints.sign[i] * a
            X = X @ _tf(p=p) @ _tf(_rot(a, -ref))
        else:  # dependent: its qpos is a polynomial of the driver's
            k, c = joints.dependent[j]
            i = coord_of[k]
            s = joints.sign[i]
            ref_k = float(m.qpos0[m.jnt_qposadr[k]])
            coord = names.get(joints.names[j], joints.names[j])
            # qpos_j = ref + sum_d c_d (s x - ref_k)^d = ref + sum_d c_d s^d (x - s ref_k)^d
            cf = c * s ** np.arange(len(c))
            cf[0] += ref
            couplings[coord] = JointFunction(joints.pmfc_names[i], np.zeros(0), np.array([s * ref_k]), cf[None, :])
            axis = a
            X = X @ _tf(p=p) @ _tf(_rot(a, -ref))
        moving.append((coord, axis, X))
        X = _tf(p=-p)
    return moving, X


def _body_chain(
    m: Any, b: int, name_b: str, par: str, moving: list[tuple[str | None, np.ndarray, np.ndarray]],
    X: np.ndarray, used: set[str],
) -> list[BodySpec]:
    """The pmfc bodies of MuJoCo body ``b`` (one per moving joint, or one fixed body), from parent ``par``.

    The last one is named ``name_b`` and carries the body's inertial data; the others
    get new names (added to ``used``). ``X`` is :func:`_body_motion`'s left-over pose.
    """
    # the MuJoCo body frame in the body's pmfc frame: X after a joint, itself otherwise
    X_FB = X if moving else np.eye(4)
    R_fb = X_FB[:3, :3]
    com = R_fb @ np.array(m.body_ipos[b], float) + X_FB[:3, 3]
    Ri = R_fb @ _quat(m.body_iquat[b])
    inertia = Ri @ np.diag(np.array(m.body_inertia[b], float)) @ Ri.T
    inertia = (inertia + inertia.T) / 2
    chain = moving or [(None, np.array([0.0, 0.0, 1.0]), X)]
    bodies = []
    for k, (jc, axis, T) in enumerate(chain):
        real = k == len(chain) - 1
        name: str = name_b
        if not real:
            name = f"{name_b}__{jc}"
            while name in used:
                name += "_"
            used.add(name)
        bodies.append(BodySpec(
            name=name, parent=par, joint="fixed" if jc is None else "revolute", coordinate=jc,
            axis=np.asarray(axis, float), translation=T[:3, 3].copy(), rotation=T[:3, :3].copy(),
            mass=float(m.body_mass[b]) if real else 0.0, com=com if real else np.zeros(3),
            inertia=inertia if real else np.zeros((3, 3)),
        ))
        par = name
    return bodies


def _markers_and_hand(
    mj: Any, m: Any, bname: list[str], pmfc_body: dict[int, str], X_BF: dict[int, np.ndarray],
    markers: Sequence[str] | None, hand: str | tuple[str, Any] | None, where: str,
) -> tuple[dict[str, tuple[str, np.ndarray]], str | None, np.ndarray | None, str | None]:
    """The markers (sites), the hand's pmfc body and point, and the hand's description."""
    sname = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_SITE, s) or f"site{s}" for s in range(m.nsite)]
    if markers is None:
        keep = [s for s in range(m.nsite) if "marker" in sname[s].lower()]
    else:
        unknown = [n for n in markers if n not in sname]
        if unknown:
            raise PmfcValueError(f"{where}: markers names unknown sites {unknown}")
        keep = [sname.index(n) for n in markers]
    mk: dict[str, tuple[str, np.ndarray]] = {}

    def point(b: int, p: Any) -> tuple[str, np.ndarray]:
        return pmfc_body[b], (_inv(X_BF[b]) @ np.append(np.asarray(p, float), 1.0))[:3]

    for s in keep:
        mk[sname[s]] = point(int(m.site_bodyid[s]), m.site_pos[s])
    hand_body = hand_point = None
    hand_name = None
    if isinstance(hand, str):
        if hand not in sname:
            raise PmfcValueError(f"{where}: hand site {hand!r} is not a site of the model")
        mk.setdefault(hand, point(int(m.site_bodyid[sname.index(hand)]), m.site_pos[sname.index(hand)]))
        hand_body, hand_point = mk[hand]
        hand_name = hand
    elif hand is not None:
        body, p = hand
        if body not in bname:
            raise PmfcValueError(f"{where}: hand body {body!r} is not a body of the model")
        hand_body, hand_point = point(bname.index(body), p)
        hand_name = f"{body} {np.asarray(p, float).tolist()}"
    return mk, hand_body, hand_point, hand_name


def _dense_tendon_jacobian(m: Any, d: Any, mj: Any) -> np.ndarray:
    """``ten_J`` as a dense (ntendon, nv) array (MuJoCo stores it sparse in newer versions)."""
    J = np.asarray(d.ten_J)
    if J.size == m.ntendon * m.nv and not hasattr(m, "ten_J_rownnz"):
        return J.reshape(m.ntendon, m.nv)
    out = np.zeros((m.ntendon, m.nv))
    mj.mju_sparse2dense(out, J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    return out


class _Sampler:
    """Muscle lengths and moment arms from MuJoCo at postures of the model coordinates."""

    def __init__(self, mj: Any, m: Any, joints: _Joints, tendons: np.ndarray, gear: np.ndarray,
                 lo: np.ndarray, hi: np.ndarray, default: np.ndarray):
        self.mj, self.m, self.joints = mj, m, joints
        self.d = mj.MjData(m)
        self.tendons, self.gear = tendons, gear
        self.lo, self.hi, self.default = lo, hi, default
        self.n_muscles = len(tendons)

    def _evaluate(self, Q: np.ndarray, which: Sequence[int], arms: bool) -> tuple[np.ndarray, np.ndarray | None]:
        mj, m, d = self.mj, self.m, self.d
        which = list(which)
        P = self.joints.qpos(m, Q)
        C = self.joints.coupling(m, Q) if arms else None
        L = np.empty((len(Q), len(which)))
        A = np.empty((len(Q), Q.shape[1], len(which))) if arms else None
        t, g = self.tendons[which], self.gear[which]
        for s in range(len(Q)):
            d.qpos[:] = P[s]
            mj.mj_kinematics(m, d)
            mj.mj_comPos(m, d)
            mj.mj_tendon(m, d)
            L[s] = g * d.ten_length[t]
            if arms:
                assert A is not None and C is not None
                A[s] = -(g[:, None] * _dense_tendon_jacobian(m, d, mj)[t] @ C[s]).T
        return L, A

    def lengths(self, Q: np.ndarray, which: Sequence[int]) -> np.ndarray:
        """Lengths [m], shape (S, len(which)), at postures ``Q`` (S, M)."""
        return self._evaluate(Q, which, False)[0]

    def sample(self, Q: np.ndarray, coords: Sequence[int], which: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Lengths (S, n) and moment arms (S, C, n) about ``coords`` [m]."""
        L, A = self._evaluate(Q, which, True)
        assert A is not None
        return L, A[:, list(coords), :]

    def structure(self, j: int) -> _TendonStructure | None:
        """Spans and wraps of muscle ``j``'s tendon (:class:`pmfc.io.pathfit.PathStructure`)."""
        return _tendon_structure(self, j)


# -- the structure of spatial tendons: spans and wraps ------------------------------------
_STRAIGHT, _WRAP0, _WRAP1, _INSIDE = 0, 1, 2, 3


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _wrap_decisions(
    p0: np.ndarray, p1: np.ndarray, side: np.ndarray | None, r: float, sphere: bool, inside: bool,
) -> dict[str, np.ndarray]:
    """Smooth values whose signs decide how MuJoCo wraps a span over a sphere or cylinder.

    ``p0``, ``p1`` (S, 3) are the span's end points and ``side`` its side site in the
    geom's frame (cylinder: their z components are ignored). MuJoCo (``mju_wrap`` and
    ``wrap_circle``/``wrap_inside`` in ``engine_util_misc.c``) works in the plane of
    ``p0``, ``p1`` and the centre (sphere) or across the axis (cylinder): no wrap if an
    end point is inside the circle, or if the segment misses the circle and (with a
    side site) passes on the side site's side; otherwise the tangent pair whose arc
    midpoint is nearer the side site (without one: the shorter chord). With the side
    site inside the geom, the span wraps on the inside unless the segment crosses the
    circle. The values are written without MuJoCo's normalisations (each is MuJoCo's
    times a positive factor), so that they are smooth functions of the posture:
    ``in0``, ``in1`` (end points outside), ``a0``, ``a1`` (the nearest point of the line
    lies past ``p0``, before ``p1``), ``margin`` (the line misses the circle), ``sdot0``,
    ``sdot1``, ``sdot`` (the side site's side of the nearest point of the segment, when
    that is ``p0``, ``p1`` or inside) and ``sides`` (tangent pair 0 rather than 1).
    """
    if not sphere:
        p0, p1 = p0 * [1.0, 1.0, 0.0], p1 * [1.0, 1.0, 0.0]
        side = None if side is None else side * [1.0, 1.0, 0.0]
    dif = p1 - p0
    dd = _dot(dif, dif)
    sq0, sq1 = _dot(p0, p0), _dot(p1, p1)
    D = {"in0": sq0 - r * r, "in1": sq1 - r * r, "a0": -_dot(dif, p0), "a1": _dot(dif, p1)}
    D["margin"] = sq0 * dd - D["a0"] ** 2 - r * r * dd  # dd (|nearest point of the line|^2 - r^2)
    if inside:
        return D
    if side is not None:
        D["sdot0"], D["sdot1"] = _dot(side, p0), _dot(side, p1)
        D["sdot"] = _dot(side, dd[:, None] * p0 + D["a0"][:, None] * dif)
    # the two tangent pairs, in 3-D: n = p0 x p1 spans MuJoCo's plane (sphere), z for a cylinder
    n = np.cross(p0, p1) if sphere else np.tile([0.0, 0.0, 1.0], (len(p0), 1))
    nu = np.linalg.norm(n, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s0, s1 = np.sqrt(sq0 - r * r), np.sqrt(sq1 - r * r)  # NaN with an end point inside: no wrap then
        c = r * r * (p0 / sq0[:, None] + p1 / sq1[:, None])
        t0 = r * s0[:, None] * np.cross(p0, n) / sq0[:, None]
        t1 = r * s1[:, None] * np.cross(p1, n) / sq1[:, None]
        if side is None:  # the shorter chord: |chord_1|^2 - |chord_0|^2 = -4 (nu d).u / nu^2
            D["sides"] = -_dot(r * r * (p0 / sq0[:, None] - p1 / sq1[:, None]), t0 + t1)
        else:  # n_0 = c + w, n_1 = c - w with w = (t0 - t1) / nu: nearer the side site
            A, B = nu[:, None] * c + (t0 - t1), nu[:, None] * c - (t0 - t1)
            D["sides"] = _dot(np.linalg.norm(B, axis=1)[:, None] * A - np.linalg.norm(A, axis=1)[:, None] * B, side)
    return D


def _wrap_state(bits: Mapping[str, np.ndarray], inside: bool, has_side: bool, merge_sides: bool) -> np.ndarray:
    """MuJoCo's wrap state from the signs (True: >= 0) of :func:`_wrap_decisions`' values."""
    out = bits["in0"] & bits["in1"]
    if inside:
        crosses = bits["a0"] & bits["a1"] & ~bits["margin"]
        return np.where(out & ~crosses, _INSIDE, _STRAIGHT)
    a_lo, a_hi = ~bits["a0"], ~bits["a1"]
    intersect = ~a_lo & ~a_hi & ~bits["margin"]
    if has_side:
        sdot = np.where(a_lo, bits["sdot0"], np.where(a_hi, bits["sdot1"], bits["sdot"]))
        straight = ~out | (~intersect & sdot)
    else:
        straight = ~out | ~intersect
    wrapped = np.full(len(out), _WRAP1) if merge_sides else np.where(bits["sides"], _WRAP0, _WRAP1)
    return np.where(straight, _STRAIGHT, wrapped)


class _TendonStructure:
    """One muscle's spatial tendon as spans and wraps (a :class:`pmfc.io.pathfit.PathStructure`).

    Radicands are the squared lengths (times the gear squared) of the spans between
    consecutive sites, straight or over a wrap geom; the decision values are those of
    :func:`_wrap_decisions` for each wrap; a region is the tuple of the wraps' states
    (code ``sum_g state_g 4**g``) and a span over a geom adds its square root where the
    geom leaves it straight.
    """

    def __init__(self, sampler: _Sampler, j: int, spans: list[tuple[int, int, int, int]], names: list[str]):
        self.s, self.j = sampler, j
        self.spans = spans  # (site a, site b, geom or -1, side site or -1)
        m = sampler.m
        self.gear2 = float(sampler.gear[j]) ** 2
        self.radicand_names = [f"{names[0]}:{names[1 + 2 * k]}-{names[2 + 2 * k]}" for k in range(len(spans))]
        self.geoms: list[tuple[int, bool, bool, str]] = []  # (span, inside, has side, geom name)
        self.decision_names: list[str] = []
        self.side_decisions: list[bool] = []
        self._slices: list[slice] = []
        d = sampler.mj.MjData(m)
        sampler.mj.mj_kinematics(m, d)
        for k, (_, _, g, side) in enumerate(spans):
            if g < 0:
                continue
            r = float(m.geom_size[g][0])
            inside = bool(side >= 0 and np.linalg.norm(
                d.geom_xmat[g].reshape(3, 3).T @ (d.site_xpos[side] - d.geom_xpos[g])) < r)
            gname = sampler.mj.mj_id2name(m, sampler.mj.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            keys = ["in0", "in1", "a0", "a1", "margin"]
            if not inside:
                keys += (["sdot0", "sdot1", "sdot"] if side >= 0 else []) + ["sides"]
            start = len(self.decision_names)
            self.decision_names += [f"{gname}.{key}" for key in keys]
            self.side_decisions += [key == "sides" for key in keys]
            self._slices.append(slice(start, len(self.decision_names)))
            self.geoms.append((k, inside, side >= 0, gname))
        self._keys = [[n.split(".")[-1] for n in self.decision_names[sl]] for sl in self._slices]

    def sample(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Radicands (S, K), their derivatives (S, M, K) and decision values (S, B) at ``Q`` (S, M)."""
        mj, m, d = self.s.mj, self.s.m, self.s.d
        P = self.s.joints.qpos(m, Q)
        Cq = self.s.joints.coupling(m, Q)
        S, K = len(Q), len(self.spans)
        R, dR = np.empty((S, K)), np.empty((S, Q.shape[1], K))
        sites = sorted({x for a, b, _, sd in self.spans for x in (a, b, sd) if x >= 0})
        geoms = sorted({g for _, _, g, _ in self.spans if g >= 0})
        xs = {x: np.empty((S, 3)) for x in sites}
        gp = {g: np.empty((S, 3)) for g in geoms}
        gm = {g: np.empty((S, 3, 3)) for g in geoms}
        jac = np.empty((3, m.nv))
        for t in range(S):
            d.qpos[:] = P[t]
            mj.mj_kinematics(m, d)
            mj.mj_comPos(m, d)
            J = {}
            for x in sites:
                xs[x][t] = d.site_xpos[x]
            for g in geoms:
                gp[g][t] = d.geom_xpos[g]
                gm[g][t] = d.geom_xmat[g].reshape(3, 3)
            for k, (a, b, _, _) in enumerate(self.spans):
                for x in (a, b):
                    if x not in J:
                        mj.mj_jacSite(m, d, jac, None, x)
                        J[x] = jac @ Cq[t]
                v = d.site_xpos[a] - d.site_xpos[b]
                R[t, k] = self.gear2 * (v @ v)
                dR[t, :, k] = 2.0 * self.gear2 * v @ (J[a] - J[b])
        D = np.empty((S, len(self.decision_names)))
        for (k, inside, _, _), sl, keys in zip(self.geoms, self._slices, self._keys, strict=True):
            a, b, g, side = self.spans[k]

            def local(x: np.ndarray, g: int = g) -> np.ndarray:
                return np.einsum("sji,sj->si", gm[g], x - gp[g])

            sphere = int(m.geom_type[g]) == int(mj.mjtGeom.mjGEOM_SPHERE)
            vals = _wrap_decisions(local(xs[a]), local(xs[b]), local(xs[side]) if side >= 0 else None,
                                   float(m.geom_size[g][0]), sphere, inside)
            D[:, sl] = np.column_stack([vals[key] for key in keys])
        return R, dR, D

    def states(self, signs: np.ndarray, merge_sides: bool) -> np.ndarray:
        """Each wrap's state (S, G) from the decision signs (S, B)."""
        out = np.empty((len(signs), len(self.geoms)), int)
        for n, ((_, inside, side, _), sl, keys) in enumerate(zip(self.geoms, self._slices, self._keys, strict=True)):
            bits = {key: signs[:, sl][:, i] for i, key in enumerate(keys)}
            out[:, n] = _wrap_state(bits, inside, side, merge_sides)
        return out

    def regions(self, signs: np.ndarray, merge_sides: bool) -> np.ndarray:
        """Region codes ``sum_g state_g 4**g`` (S,)."""
        return self.states(np.asarray(signs, bool), merge_sides) @ (4 ** np.arange(len(self.geoms)))

    def roots(self, code: int) -> tuple[int, ...]:
        """Spans that are straight in region ``code``: plain spans, and spans over a geom left straight."""
        state = {k: (int(code) // 4**n) % 4 for n, (k, _, _, _) in enumerate(self.geoms)}
        return tuple(k for k in range(len(self.spans)) if state.get(k, _STRAIGHT) == _STRAIGHT)


def _tendon_structure(sampler: _Sampler, j: int) -> _TendonStructure | None:
    """The structure of muscle ``j``'s tendon, or ``None`` for a path it does not describe."""
    mj, m = sampler.mj, sampler.m
    t = int(sampler.tendons[j])
    if int(m.tendon_num[t]) < 2 or int(m.wrap_type[m.tendon_adr[t]]) != int(mj.mjtWrap.mjWRAP_SITE):
        return None
    if float(sampler.gear[j]) <= 0.0:  # the square roots are |gear| |span|: a negative gear is not described
        return None
    items = [(int(m.wrap_type[w]), int(m.wrap_objid[w]), int(m.wrap_prm[w]))
             for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])]
    site_t, geom_t = int(mj.mjtWrap.mjWRAP_SITE), (int(mj.mjtWrap.mjWRAP_SPHERE), int(mj.mjtWrap.mjWRAP_CYLINDER))
    spans, k = [], 0
    while k < len(items) - 1:
        if items[k][0] != site_t:
            return None
        if items[k + 1][0] == site_t:
            spans.append((items[k][1], items[k + 1][1], -1, -1))
            k += 1
        elif items[k + 1][0] in geom_t and k + 2 < len(items) and items[k + 2][0] == site_t:
            side = items[k + 1][2]
            if side >= 0 and m.site_bodyid[side] != m.geom_bodyid[items[k + 1][1]]:
                return None  # a side site that moves relative to its geom: not described
            spans.append((items[k][1], items[k + 2][1], items[k + 1][1], side))
            k += 2
        else:
            return None  # pulleys, or a geom not between two sites
    tname = mj.mj_id2name(m, mj.mjtObj.mjOBJ_TENDON, t) or f"tendon{t}"
    sname = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_SITE, a) or f"site{a}" for a, b, _, _ in spans]
    ename = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_SITE, b) or f"site{b}" for a, b, _, _ in spans]
    names = [tname] + [x for pair in zip(sname, ename, strict=True) for x in pair]
    return _TendonStructure(sampler, j, spans, names)


def _geometric_path(mj: Any, m: Any, build: _SkeletonBuild, t: int, gear: float,
                    coordinates: Sequence[str]) -> MuscleGeometric | None:
    """Tendon ``t`` as a :class:`~pmfc.paths.MuscleGeometric` on the pmfc skeleton, or ``None``.

    Only spatial tendons of sites with spheres and cylinders between two sites are
    described (no pulleys).
    """
    site_t = int(mj.mjtWrap.mjWRAP_SITE)
    kinds = {int(mj.mjtWrap.mjWRAP_SPHERE): "sphere", int(mj.mjtWrap.mjWRAP_CYLINDER): "cylinder"}
    items = [(int(m.wrap_type[w]), int(m.wrap_objid[w]), int(m.wrap_prm[w]))
             for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])]
    if len(items) < 2 or items[0][0] != site_t or items[-1][0] != site_t:
        return None
    if gear <= 0.0:  # MuscleGeometric's gear is positive: such a tendon keeps its fit
        return None

    def point(b: int, p: Any) -> tuple[str, np.ndarray]:
        return build.pmfc_body[b], (_inv(build.body_frames[b]) @ np.append(np.asarray(p, float), 1.0))[:3]

    sites: list[tuple[str, np.ndarray]] = []
    wraps: list[WrapObject | None] = []
    pending: WrapObject | None = None
    for k, (tp, obj, prm) in enumerate(items):
        if tp == site_t:
            if sites:
                wraps.append(pending)
            pending = None
            sites.append(point(int(m.site_bodyid[obj]), m.site_pos[obj]))
        elif tp in kinds and pending is None and items[k - 1][0] == site_t and items[k + 1][0] == site_t:
            b = int(m.geom_bodyid[obj])
            X = _inv(build.body_frames[b])
            side = None if prm < 0 else point(int(m.site_bodyid[prm]), m.site_pos[prm])
            pending = WrapObject(kinds[tp], build.pmfc_body[b], (X @ np.append(m.geom_pos[obj], 1.0))[:3],
                                 X[:3, :3] @ _quat(m.geom_quat[obj]), float(m.geom_size[obj][0]), side)
        else:
            return None  # pulleys, joints, or a geom not between two sites
    return MuscleGeometric(tuple(coordinates), tuple(sites), tuple(wraps), float(gear))


class Reference:
    """MuJoCo itself at a pmfc model's postures, for cross-checks.

    Uses the mapping that :func:`load` keeps in ``model.metadata["mujoco"]`` (joint and
    actuator names, signs, held values, world rotation).

    Parameters
    ----------
    source : str, Path or mujoco.MjModel
        The MuJoCo model the pmfc model was made from.
    model : Model
        A model made by :func:`load` (or a sub-model by :meth:`Model.reduce`, whose
        held coordinates are taken from its metadata).
    """

    def __init__(self, source: Any, model: Model):
        self.mj = mj = _import_mujoco()
        self.m = _compiled(mj, source)
        self.model = model
        info = model.metadata.get("mujoco")
        if not isinstance(info, dict):
            raise PmfcValueError(f"model {model.name!r} has no metadata['mujoco'] mapping (not made by pmfc.io.mujoco)")
        jid = {mj.mj_id2name(self.m, mj.mjtObj.mjOBJ_JOINT, j): j for j in range(self.m.njnt)}
        aid = {mj.mj_id2name(self.m, mj.mjtObj.mjOBJ_ACTUATOR, a): a for a in range(self.m.nu)}
        cmap = info["coordinates"]
        held = {jid[n]: float(v) for n, v in info["held"].items()}
        # coordinates of the full model that a sub-model holds
        self._held_coords = dict(model.metadata.get("reduced", {}).get("fixed", {}))
        full = list(cmap)
        coords = [jid[cmap[c]["joint"]] for c in full]
        sign = np.array([float(cmap[c]["sign"]) for c in full])
        dependent = {}
        for n, (k, c) in info["dependent"].items():
            dependent[jid[n]] = (jid[k] if k is not None else -1, np.asarray(c, float))
        self.joints = _Joints(list(jid), coords, sign, full, held, dependent)
        self._full = full
        self._pick = np.array([full.index(c) for c in model.coordinates])
        self._act = [aid[info["actuators"][mu]] for mu in model.muscles]
        tendons = np.array([self.m.actuator_trnid[a, 0] for a in self._act])
        gear = np.array([self.m.actuator_gear[a, 0] for a in self._act])
        self.R = np.asarray(info["world_rotation"], float)
        self._sampler = _Sampler(mj, self.m, self.joints, tendons, gear, np.zeros(len(full)),
                                 np.zeros(len(full)), np.zeros(len(full)))

    def _full_postures(self, q: Any) -> np.ndarray:
        Q, _ = self.model.check_posture(q)
        F = np.zeros((len(Q), len(self._full)))
        for c, v in self._held_coords.items():
            F[:, self._full.index(c)] = v
        F[:, self._pick] = Q
        return F

    def lengths(self, q: Any) -> np.ndarray:
        """MuJoCo's muscle lengths.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Postures of the pmfc model [rad].

        Returns
        -------
        ndarray, shape (T, N)
            Lengths [m].
        """
        return self._sampler.lengths(self._full_postures(q), range(len(self._act)))

    def moment_arms(self, q: Any) -> np.ndarray:
        """MuJoCo's moment arms ``-dL/dq = -(ten_J C)``, projected through the couplings.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Postures of the pmfc model [rad].

        Returns
        -------
        ndarray, shape (T, M, N)
            Moment arms [m].
        """
        _, A = self._sampler.sample(self._full_postures(q), self._pick.tolist(), range(len(self._act)))
        return A

    def gravity_torques(self, q: Any) -> np.ndarray:
        """MuJoCo's gravity torques ``C^T qfrc_bias`` at zero speed.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Postures of the pmfc model [rad].

        Returns
        -------
        ndarray, shape (T, M)
            Torques [N·m] that hold the posture against gravity.
        """
        mj, m, d = self.mj, self.m, self._sampler.d
        F = self._full_postures(q)
        P = self.joints.qpos(m, F)
        C = self.joints.coupling(m, F)
        out = np.empty((len(F), len(self._pick)))
        d.qvel[:] = 0.0
        for s in range(len(F)):
            d.qpos[:] = P[s]
            mj.mj_fwdPosition(m, d)
            mj.mj_fwdVelocity(m, d)
            out[s] = (C[s].T @ d.qfrc_bias)[self._pick]
        return out


def _compiled(mj: Any, source: Any) -> Any:
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"no such MJCF file: {path}")
        try:
            return mj.MjModel.from_xml_path(str(path))
        except Exception as e:  # MuJoCo raises ValueError with its own message
            raise PmfcValueError(f"{path}: MuJoCo could not compile the model: {e}") from e
    if hasattr(source, "compile") and not hasattr(source, "nq"):  # an MjSpec
        return source.compile()
    return source


def _check_skeleton(
    mj: Any, m: Any, joints: _Joints, build: _SkeletonBuild, coords: Sequence[str], gravity: np.ndarray,
    R: np.ndarray, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator, where: str, n_postures: int = 5,
) -> dict[str, float]:
    """Compare body positions and inverse dynamics of the pmfc skeleton with MuJoCo's."""
    spec = build.spec
    extra = dict(spec.markers)
    probes = np.vstack([np.zeros(3), 0.1 * np.eye(3)])
    moving = [b for b, name in build.pmfc_body.items() if name != "ground"]
    for b in moving:
        for k, pt in enumerate(probes):
            extra[f"__check_{b}_{k}"] = (build.pmfc_body[b], (_inv(build.body_frames[b]) @ np.append(pt, 1.0))[:3])
    skel = Skeleton(SkeletonSpec(spec.bodies, extra, spec.hand_body, spec.hand_point, spec.couplings),
                    coords, gravity)
    d = mj.MjData(m)
    pos_err = tau_err = tau_scale = 0.0
    for t in range(n_postures):
        q = lo + (hi - lo) * rng.random(len(coords))
        qd = np.zeros(len(coords)) if t == 0 else rng.uniform(-2.0, 2.0, len(coords))
        qdd = np.zeros(len(coords)) if t == 0 else rng.uniform(-5.0, 5.0, len(coords))
        Q = q[None, :]
        d.qpos[:] = joints.qpos(m, Q)[0]
        C = joints.coupling(m, Q)[0]
        # second derivative of the couplings, by a central difference of C along qd
        h = 1e-6
        Cp, Cm = joints.coupling(m, Q + h * qd)[0], joints.coupling(m, Q - h * qd)[0]
        d.qvel[:] = C @ qd
        mj.mj_fwdPosition(m, d)
        mj.mj_fwdVelocity(m, d)
        d.qacc[:] = C @ qdd + (Cp - Cm) @ qd / (2 * h)
        res = np.zeros(m.nv)
        mj.mj_rne(m, d, 1, res)
        want_tau = C.T @ res
        got_tau = skel.inverse_dynamics(q, qd, qdd, None)
        tau_err = max(tau_err, float(np.abs(got_tau - want_tau).max()))
        tau_scale = max(tau_scale, float(np.abs(want_tau).max()))
        for b in moving:
            X_WB = _tf(_quat(d.xquat[b]), d.xpos[b])
            for k, pt in enumerate(probes):
                want = R @ (X_WB @ np.append(pt, 1.0))[:3]
                got = skel.marker_position(f"__check_{b}_{k}", q)
                pos_err = max(pos_err, float(np.abs(got - want).max()))
    if pos_err > 1e-9 or tau_err > 1e-6 * max(1.0, tau_scale):
        raise RuntimeError(
            f"{where}: the pmfc skeleton does not reproduce MuJoCo's (body positions off by {pos_err:.3g} m, "
            f"inverse dynamics off by {tau_err:.3g} N·m); please report it"
        )
    return {"postures": n_postures, "max_body_position_error_m": pos_err, "max_inverse_dynamics_error_Nm": tau_err}


def _check_geometric(
    sampler: _Sampler, skeleton: Skeleton, polys: Sequence[Any], stats: dict[str, Any], mnames: Sequence[str],
    lo: np.ndarray, hi: np.ndarray, n: int, rng: np.random.Generator,
) -> None:
    """Held-out accuracy of the geometric lengths against MuJoCo, into ``stats``."""
    which = [j for j, p in enumerate(polys) if isinstance(p, MuscleGeometric)]
    Q = lo + (hi - lo) * rng.random((n, len(lo)))
    paths = PolynomialPaths(skeleton.coordinates, [polys[j] for j in which], skeleton=skeleton)
    L, A = paths.lengths(Q), paths.moment_arms(Q)
    Lm, Am = sampler.sample(Q, range(len(lo)), which)
    for n_, j in enumerate(which):
        eL, eA = np.abs(L[:, n_] - Lm[:, n_]), np.abs(A[:, :, n_] - Am[:, :, n_])
        stats[mnames[j]].update({
            "holdout_samples": len(Q), "length_rms_m": float(np.sqrt(np.mean(eL ** 2))),
            "length_median_m": float(np.median(eL)), "length_max_m": float(eL.max()),
            "moment_arm_rms_m": float(np.sqrt(np.mean(eA ** 2))), "moment_arm_median_m": float(np.median(eA)),
            "moment_arm_p90_m": float(np.quantile(eA, 0.9)), "moment_arm_max_m": float(eA.max()),
        })


def load(
    source: Any,
    *,
    coordinates: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    muscles: Sequence[str] | None = None,
    names: Mapping[str, str] | None = None,
    flip: Sequence[str] = (),
    ranges: Mapping[str, Sequence[float]] | None = None,
    fmax: Mapping[str, float] | None = None,
    hand: str | tuple[str, Any] | None = None,
    markers: Sequence[str] | None = None,
    world_rotation: Any = None,
    name: str | None = None,
    max_degree: int = 20,
    samples: int = 1600,
    holdout: int = 400,
    length_weight: float = 0.1,
    crossing_tol: float = 1e-7,
    jump_tol: float | None = 0.5e-3,
    separable: bool = True,
    structured: bool = True,
    geometric: str = "misses",
    specific_tension: float = SPECIFIC_TENSION,
    seed: int = 0,
) -> Model:
    """Import a MuJoCo model (MJCF) as a :class:`pmfc.Model`.

    Parameters
    ----------
    source : str, Path, mujoco.MjModel or mujoco.MjSpec
        An MJCF file (meshes where the file says), or a compiled model (for models
        composed in Python, such as :func:`myo_sim_model`).
    coordinates : sequence of str, optional
        MuJoCo names of the hinge joints that become the model's coordinates, in
        order; by default every hinge joint that no equality constraint couples to
        another and that ``fixed`` does not hold.
    fixed : mapping of str to float, optional
        Held values [rad] of joints that are not coordinates (MuJoCo names); others
        are held at their reference ``qpos0``.
    muscles : sequence of str, optional
        MuJoCo names of the actuators that become muscles, in order; by default every
        actuator with a tendon transmission.
    names : mapping of str to str, optional
        pmfc names for MuJoCo joint and actuator names (for example
        ``{"elv_angle_r": "elv_angle"}``); unmapped names are kept.
    flip : sequence of str
        MuJoCo joint names whose sign pmfc reverses (``q_pmfc = -qpos``): their axis,
        range and moment arms change sign.
    ranges : mapping of str to (float, float), optional
        Ranges of motion [rad] by pmfc coordinate name (in pmfc's sign); by default the
        joint's range (``jnt_range``, mirrored for a flipped joint). A joint without a
        range must have one here.
    fmax : mapping of str to float, optional
        Maximal forces [N] by MuJoCo actuator name, instead of the model's.
    hand : str or (str, array_like), optional
        The hand point, where ``hand_force`` acts: a site name, or a body name and a
        point in that body's frame [m].
    markers : sequence of str, optional
        Sites kept as markers; by default every site with "marker" in its name.
    world_rotation : array_like, shape (3, 3), optional
        Rotation from MuJoCo's world frame into the pmfc model's (applied to bodies and
        gravity); the identity by default.
    name : str, optional
        Model name; the MuJoCo model's by default.
    max_degree : int
        Largest total degree of the length polynomials tried (per group of separable
        coordinates).
    samples : int
        Training postures per group of muscles that cross the same coordinates.
    holdout : int
        Random held-out postures per group (they choose the degree and give the
        statistics in the metadata).
    length_weight : float
        Weight of the length samples against the moment-arm samples [1/rad].
    crossing_tol : float
        A muscle crosses a coordinate when moving it changes the length by more than
        this [m].
    jump_tol : float or None
        Moment-arm jumps at fixed angles larger than this [m] split a length into pieces.
    seed : int
        Seed of the random postures (the import is deterministic for a given seed).
    separable : bool
        Fit lengths that are sums of functions of separate groups of coordinates (a
        biceps' shoulder span and elbow span) without mixed terms between the groups
        (:func:`pmfc.io.pathfit.fit_sampled_paths`); found by sampling.
    structured : bool
        For a muscle whose polynomial misses a held-out moment arm by more than 1 mm,
        also fit its length as square roots of its straight spans plus polynomials, one
        per region of its wraps (:class:`pmfc.paths.MuscleRegions`, with switches fitted
        to the quantities whose signs decide MuJoCo's wrapping;
        :func:`pmfc.io.pathfit.fit_regions`), and keep that where it is better on
        held-out postures.
    geometric : {"off", "misses", "all"}
        Where to use the tendon's exact path instead of a fitted length
        (:class:`pmfc.paths.MuscleGeometric`, evaluated on the pmfc skeleton as MuJoCo
        does): nowhere, for muscles whose fitted length (polynomial, or regions with
        ``structured``) misses a held-out moment arm by more than 1 mm (the default: exact
        where a fit is not, at a higher cost per evaluation), or for every muscle. Only
        tendons of sites with spheres and cylinders between sites are described; others
        keep the fit.
    specific_tension : float
        ``eps`` [N/m²]: ``pcsa = fmax / eps``.

    Returns
    -------
    Model
        The model, with ``metadata`` holding the source, the MuJoCo version, each
        muscle's MuJoCo parameters, the held joints, the fit accuracy on held-out
        postures, the skeleton check and the mapping back to MuJoCo (``"mujoco"``).

    Raises
    ------
    ImportError
        Without the ``mujoco`` package (``pip install 'pmfc[mujoco]'``).
    FileNotFoundError
        If ``source`` is a path that does not exist.
    NotImplementedError
        For what pmfc cannot represent (see the module docstring).
    ValueError
        For unknown joint, actuator or site names, missing ranges or maximal forces.
    RuntimeError
        If the converted skeleton does not reproduce MuJoCo's body positions (to 1 nm)
        and inverse dynamics at random states.
    """
    mj = _import_mujoco()
    if geometric not in ("off", "misses", "all"):
        raise PmfcValueError(f"geometric must be 'off', 'misses' or 'all', got {geometric!r}")
    where = str(source) if isinstance(source, (str, Path)) else "<MjModel>"
    m = _compiled(mj, source)
    fixed = dict(fixed or {})
    names = dict(names or {})
    flip = list(flip)
    rng = np.random.default_rng(seed)
    R = np.eye(3) if world_rotation is None else np.asarray(world_rotation, float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise PmfcValueError(f"world_rotation must be a proper 3x3 rotation matrix, got {R.tolist()}")
    joints = _classify_joints(mj, m, coordinates, fixed, flip, names, where)
    lo_a, hi_a, default_a = _coordinate_ranges(m, joints, dict(ranges or {}), where)
    aname, acts = _tendon_actuators(mj, m, muscles, where)
    forces, info = _muscle_forces(mj, m, aname, acts, dict(fmax or {}), names, where)
    mnames = [names.get(aname[a], aname[a]) for a in acts]
    for kind, lst in (("coordinate", joints.pmfc_names), ("muscle", mnames)):
        dup = sorted({n for n in lst if lst.count(n) > 1})
        if dup:
            raise PmfcValueError(f"{where}: duplicate {kind} names {dup} (check names=)")
    # skeleton
    build = _build_skeleton(mj, m, joints, R, markers, hand, names, where)
    gravity = R @ np.asarray(m.opt.gravity, float)
    check = _check_skeleton(mj, m, joints, build, joints.pmfc_names, gravity, R, lo_a, hi_a, rng, where)
    # paths
    tendons = np.array([m.actuator_trnid[a, 0] for a in acts])
    gear = np.array([m.actuator_gear[a, 0] for a in acts])
    sampler = _Sampler(mj, m, joints, tendons, gear, lo_a, hi_a, default_a)
    fitted, stats = fit_sampled_paths(
        sampler, joints.pmfc_names, mnames, rng, max_degree=max_degree, samples=samples, holdout=holdout,
        length_weight=length_weight, crossing_tol=crossing_tol, jump_tol=jump_tol, seed=seed,
        separable=separable, structured=structured,
    )
    polys: list[Length] = list(fitted)
    paths_skeleton = None
    if geometric != "off":
        paths_skeleton = _use_geometric(
            mj, m, build, joints, sampler, tendons, gear, polys, stats, mnames, geometric, gravity,
            lo_a, hi_a, holdout, rng,
        )
    metadata = _metadata(
        mj, source, build, joints, info, stats, check, mnames, aname, acts, R,
        {"max_degree": max_degree, "samples": samples, "holdout": holdout,
         "length_weight": length_weight, "crossing_tol_m": crossing_tol,
         "jump_tol_m": jump_tol, "separable": separable, "structured": structured, "geometric": geometric,
         "seed": seed},
    )
    return Model(
        name or (Path(source).stem if isinstance(source, (str, Path)) else "mujoco"),
        joints.pmfc_names, mnames, np.array(forces) / specific_tension,
        PolynomialPaths(joints.pmfc_names, polys, skeleton=paths_skeleton),
        ranges=np.column_stack([lo_a, hi_a]), default_posture=default_a, fmax=np.array(forces),
        specific_tension=specific_tension, gravity=gravity, skeleton=build.spec, metadata=metadata,
    )


def _coordinate_ranges(
    m: Any, joints: _Joints, ranges: Mapping[str, Sequence[float]], where: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper ends of the coordinates' ranges and their default values [rad] (see :func:`load`)."""
    lo, hi, default = [], [], []
    for i, j in enumerate(joints.coords):
        c = joints.pmfc_names[i]
        if c in ranges:
            a, b = (float(v) for v in ranges[c])
        elif m.jnt_limited[j]:
            a, b = (float(v) for v in m.jnt_range[j])
            if joints.sign[i] < 0:
                a, b = -b, -a
        else:
            raise PmfcValueError(f"{where}: joint {joints.names[j]!r} has no range; give ranges={{{c!r}: (lo, hi)}}")
        if not a < b:
            raise PmfcValueError(f"{where}: coordinate {c!r} has an invalid range [{a}, {b}] rad")
        lo.append(a)
        hi.append(b)
        default.append(float(np.clip(joints.sign[i] * m.qpos0[m.jnt_qposadr[j]], a, b)))
    return np.array(lo), np.array(hi), np.array(default)


def _tendon_actuators(mj: Any, m: Any, muscles: Sequence[str] | None, where: str) -> tuple[list[str], list[int]]:
    """Every actuator's name, and the actuators that become muscles (``muscles``, or all on tendons)."""
    aname = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}" for a in range(m.nu)]
    tendon_acts = [a for a in range(m.nu) if m.actuator_trntype[a] == mj.mjtTrn.mjTRN_TENDON]
    if muscles is None:
        acts = tendon_acts
    else:
        unknown = [n for n in muscles if n not in aname]
        if unknown:
            raise PmfcValueError(f"{where}: muscles names unknown actuators {unknown}")
        acts = [aname.index(n) for n in muscles]
        bad = [aname[a] for a in acts if a not in tendon_acts]
        if bad:
            raise PmfcValueError(f"{where}: actuators {bad} do not pull on a tendon, so they are not muscles")
    if not acts:
        raise PmfcValueError(f"{where}: the model has no actuator with a tendon transmission")
    return aname, acts


def _muscle_forces(
    mj: Any, m: Any, aname: list[str], acts: list[int], fmax: dict[str, float], names: Mapping[str, str],
    where: str,
) -> tuple[list[float], dict[str, dict[str, Any]]]:
    """The muscles' maximal forces [N] and their MuJoCo parameters (by pmfc muscle name)."""
    unknown = [n for n in fmax if n not in aname]
    if unknown:
        raise PmfcValueError(f"{where}: fmax names unknown actuators {unknown}")
    forces, info = [], {}
    for a in acts:
        gt = int(m.actuator_gaintype[a])
        record: dict[str, Any] = {
            "actuator": aname[a],
            "tendon": mj.mj_id2name(m, mj.mjtObj.mjOBJ_TENDON, int(m.actuator_trnid[a, 0])),
            "gaintype": mj.mjtGain(gt).name, "gainprm": np.asarray(m.actuator_gainprm[a][:9]).tolist(),
            "biastype": mj.mjtBias(int(m.actuator_biastype[a])).name,
            "biasprm": np.asarray(m.actuator_biasprm[a][:9]).tolist(), "gear": float(m.actuator_gear[a, 0]),
        }
        if aname[a] in fmax:
            f = float(fmax[aname[a]])
            record["fmax_source"] = "given"
        elif gt == mj.mjtGain.mjGAIN_MUSCLE:
            f = float(m.actuator_gainprm[a][2])
            record["fmax_source"] = "gainprm[2]"
        else:
            raise PmfcValueError(f"{where}: actuator {aname[a]!r} is not a muscle actuator; give its force in fmax=")
        if not (np.isfinite(f) and f > 0):
            raise PmfcValueError(f"{where}: actuator {aname[a]!r} has a non-positive maximal force {f} N")
        record["fmax"] = f
        forces.append(f)
        info[names.get(aname[a], aname[a])] = record
    return forces, info


def _use_geometric(
    mj: Any, m: Any, build: _SkeletonBuild, joints: _Joints, sampler: _Sampler, tendons: np.ndarray,
    gear: np.ndarray, polys: list[Length], stats: dict[str, Any], mnames: list[str], geometric: str,
    gravity: np.ndarray, lo: np.ndarray, hi: np.ndarray, holdout: int, rng: np.random.Generator,
) -> Skeleton | None:
    """Replace fitted lengths by the tendons' exact paths (``geometric`` of :func:`load`), in place.

    Returns the skeleton the geometric lengths are evaluated on, or None if no length
    became geometric.
    """
    for j, mu in enumerate(mnames):
        if geometric == "misses" and stats[mu]["moment_arm_max_m"] <= 1e-3:
            continue
        geo = _geometric_path(mj, m, build, int(tendons[j]), float(gear[j]), polys[j].coordinates)
        if geo is not None:
            polys[j] = geo
            stats[mu] = {"variant": "geometric", "fit": stats[mu]}
    if not any(isinstance(p, MuscleGeometric) for p in polys):
        return None
    paths_skeleton = Skeleton(build.spec, joints.pmfc_names, gravity)
    _check_geometric(sampler, paths_skeleton, polys, stats, mnames, lo, hi, holdout, rng)
    return paths_skeleton


def _metadata(
    mj: Any, source: Any, build: _SkeletonBuild, joints: _Joints, info: dict[str, dict[str, Any]],
    stats: dict[str, Any], check: dict[str, Any], mnames: list[str], aname: list[str], acts: list[int],
    R: np.ndarray, settings: dict[str, Any],
) -> dict[str, Any]:
    """The imported model's ``metadata`` (see :func:`load`); ``settings`` are the fit's."""
    from .. import __version__

    metadata: dict[str, Any] = {
        "source": Path(source).name if isinstance(source, (str, Path)) else "<MjModel>",
    }
    if isinstance(source, (str, Path)):
        metadata["source_sha256"] = hashlib.sha256(Path(source).read_bytes()).hexdigest()
    metadata.update({
        "made_by": "pmfc.io.mujoco",
        "pmfc_version": __version__,
        "mujoco_version": mj.__version__,
        "hand": build.hand,
        "held_joints": {joints.names[j]: v for j, v in joints.held.items()},
        "mujoco_muscles": info,
        "path_fit": {
            "method": FIT_METHOD,
            "moment_arm_source": "MuJoCo tendon Jacobian ten_J, projected with the joint couplings",
            "settings": settings,
            "holdout_summary": holdout_summary(stats),
            "muscles": stats,
        },
        "skeleton_check": check,
        "mujoco": {
            "coordinates": {c: {"joint": joints.names[j], "sign": float(joints.sign[i])}
                            for i, (c, j) in enumerate(zip(joints.pmfc_names, joints.coords, strict=True))},
            "held": {joints.names[j]: v for j, v in joints.held.items()},
            "dependent": {joints.names[j]: [joints.names[k] if k >= 0 else None, c.tolist()]
                          for j, (k, c) in joints.dependent.items()},
            "actuators": {mu: aname[a] for mu, a in zip(mnames, acts, strict=True)},
            "world_rotation": R.tolist(),
        },
    })
    return metadata


def convert(source: Any, out: str | Path, **kwargs: Any) -> Model:
    """Import a MuJoCo model and write it as a pmfc model file.

    Parameters
    ----------
    source : str, Path or mujoco.MjModel
        The MJCF file or compiled model.
    out : str or Path
        The pmfc model file (JSON) to write.
    **kwargs
        Passed on to :func:`load`.

    Returns
    -------
    Model
        The imported model (as written).
    """
    model = load(source, **kwargs)
    model.to_file(out)
    return model
