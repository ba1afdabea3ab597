r"""Arm orthoses and exoskeletons as Pinocchio chains: their data and their dynamics.

Two kinds of data build an :class:`Orthosis`. *Planar* (:class:`OrthosisLink`, the 2-DoF
orthosis of Ödemiş & Baysal 2018) and *Denavit–Hartenberg* (:class:`DHLink`, any number
of revolute joints, as the 4-DoF exoskeleton of Ali & Tokhi, ``alitokhi4``). Every
orthosis has a DH table (:attr:`Orthosis.dh`, the planar one derived from its links)
and :meth:`Orthosis.forward_kinematics`.

The planar kind: :class:`Orthosis` builds a planar two-link chain (upper arm about the shoulder, forearm
about the elbow, both about the world's lateral axis ``+z``) as a Pinocchio model from
:class:`OrthosisParams` (``data/orthoses/*.json``, format in ``data/orthoses/README.md``;
bundled ones by :func:`pmfc.load_orthosis`, ``odemis2018`` with the paper's Tables 1 and
2) and computes eq. 1, ``M(q) qdd + V(q, qd) qd + G(q) = tau + tau_h`` (``tau``: the
motors, ``tau_h``: the wearer's arm on the orthosis); :func:`lagrangian_dynamics` is the
paper's closed form that checks it.

Conventions: SI units; world ``y`` up, ``x`` anterior, ``z`` lateral; gravity along
``-y``. ``q_1`` (``shoulder_flexion``) is the upper arm's angle from the downward
vertical, ``q_2`` (``elbow_flexion``) the forearm's relative to the upper arm; both links
hang at ``q = 0``; flexion is positive (forward, ``+x``, and up); a joint's range is
``[-extension, +flexion]``. Worn by a model: :meth:`Orthosis.attach`
(:mod:`pmfc.coupling`).

The method: ``docs/orthosis.md``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin

from ._common import finite_array, readonly
from .errors import PmfcTypeError, PmfcValueError, RangeOfMotionError
from .model import Model, as_frames, broadcast_frames
from .skeleton import BodySpec, Skeleton, SkeletonSpec

if TYPE_CHECKING:
    from .coupling import AttachedOrthosis, WornExoskeleton

__all__ = [
    "OrthosisLink",
    "DHLink",
    "dh_transform",
    "OrthosisParams",
    "Orthosis",
    "LagrangianDynamics",
    "lagrangian_dynamics",
    "paper_coriolis_matrix",
]

#: The orthosis axis: both joints turn about the world's lateral axis.
Z_AXIS = np.array([0.0, 0.0, 1.0])
Z_AXIS.setflags(write=False)


# -- parameters -----------------------------------------------------------------------
@dataclass(frozen=True)
class OrthosisLink:
    """One link of the orthosis and the joint that turns it (paper's Tables 1 and 2).

    Attributes
    ----------
    body : str
        Body name of the link in the Pinocchio model (devices attach by it).
    joint : str
        The coordinate (joint angle) that turns the link.
    mass : float
        ``m_i`` [kg].
    inertia : float
        ``I_i`` [kg·m²], about the link's centre of mass and the axis out of the
        sagittal plane.
    com : float
        ``l_ci`` [m], distance from the link's joint to its centre of mass, along the link.
    length : float
        ``l_i`` [m], from the link's joint to the next joint (or the link's end).
    flexion : float
        Flexion limit [rad] (positive): the upper end of the range.
    extension : float
        Extension limit [rad] (positive): the range's lower end is ``-extension``.
    torque_limit : float
        Largest motor torque magnitude at the joint [N·m]; ``inf`` when not given.
    """

    body: str
    joint: str
    mass: float
    inertia: float
    com: float
    length: float
    flexion: float
    extension: float
    torque_limit: float = math.inf


def dh_transform(theta: Any, d: Any, a: Any, alpha: Any) -> np.ndarray:
    r"""The homogeneous transform of one DH link (standard convention), batched.

    .. math:: {}^{i-1}T_i = R_z(\theta_i)\, T_z(d_i)\, T_x(a_i)\, R_x(\alpha_i)

    with ``theta_i`` the angle from ``x_{i-1}`` to ``x_i`` about ``z_{i-1}``, ``d_i`` the
    offset along ``z_{i-1}``, ``a_i`` the distance along ``x_i`` (the common normal) and
    ``alpha_i`` the angle from ``z_{i-1}`` to ``z_i`` about ``x_i``.

    Parameters
    ----------
    theta, d, a, alpha : array_like, broadcastable
        ``theta`` and ``alpha`` [rad], ``d`` and ``a`` [m].

    Returns
    -------
    ndarray, shape (..., 4, 4)
        The pose of frame ``i`` in frame ``i-1`` (rotation, translation [m]).
    """
    try:
        theta, d, a, alpha = np.broadcast_arrays(*(np.asarray(x, float) for x in (theta, d, a, alpha)))
    except (TypeError, ValueError):
        raise PmfcValueError("dh_transform takes numbers (angles [rad], lengths [m]) of broadcastable shapes, got "
                             f"{theta!r:.30}, {d!r:.30}, {a!r:.30}, {alpha!r:.30}") from None
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


@dataclass(frozen=True, eq=False)
class DHLink:
    """One link of a serial orthosis in Denavit–Hartenberg form (standard convention).

    Link ``i`` is turned by joint ``i`` about ``z_{i-1}``; frame ``i`` sits at its far end
    (:func:`dh_transform`: ``T_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha)``).

    Attributes
    ----------
    body : str
        Body name of the link in the Pinocchio model.
    joint : str
        The coordinate (joint angle) ``q_i`` that turns the link.
    theta_offset : float
        ``theta_i - q_i`` [rad]: the DH angle at ``q_i = 0``.
    d : float
        ``d_i`` [m], along ``z_{i-1}``.
    a : float
        ``a_i`` [m], along ``x_i``.
    alpha : float
        ``alpha_i`` [rad], about ``x_i``.
    mass : float
        Mass of the link [kg] (> 0).
    com : ndarray, shape (3,)
        Centre of mass in DH frame ``i`` [m].
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, in DH frame ``i`` [kg·m²] (symmetric,
        positive definite, triangle inequalities).
    lower, upper : float
        Range of motion of ``q_i`` [rad], ``lower < upper``.
    torque_lower, torque_upper : float
        Motor torque bounds at the joint [N·m], ``torque_lower < 0 < torque_upper``
        (``-inf``/``inf``: none given).
    """

    body: str
    joint: str
    theta_offset: float
    d: float
    a: float
    alpha: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    lower: float
    upper: float
    torque_lower: float = -math.inf
    torque_upper: float = math.inf

    def __post_init__(self) -> None:
        for attr in ("com", "inertia"):
            v = getattr(self, attr)
            try:
                object.__setattr__(self, attr, readonly(v))
            except (TypeError, ValueError):
                pass  # left as given: the orthosis' validation names it

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DHLink):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name)) if f.name in ("com", "inertia")
            else getattr(self, f.name) == getattr(other, f.name)
            for f in fields(self)
        )

    def __hash__(self) -> int:
        return hash((self.body, self.joint, self.theta_offset, self.d, self.a, self.alpha, self.mass))

    def transform(self, q: Any) -> np.ndarray:
        """``T_i(q)``, the pose of DH frame ``i`` in frame ``i-1`` at the joint angle(s) ``q``.

        Parameters
        ----------
        q : array_like
            Joint angle(s) ``q_i`` [rad].

        Returns
        -------
        ndarray, shape ``q.shape + (4, 4)``
        """
        return dh_transform(np.asarray(q, float) + self.theta_offset, self.d, self.a, self.alpha)

    def carrying(self, mass: float, com: Any, inertia: Any) -> DHLink:
        """The link with a rigid load added (a wearer's segment strapped to it).

        Parameters
        ----------
        mass : float
            The load's mass [kg] (>= 0).
        com : array_like, shape (3,)
            Its centre of mass in DH frame ``i`` [m].
        inertia : array_like, shape (3, 3)
            Its inertia tensor about its centre of mass, in frame ``i`` [kg·m²].

        Returns
        -------
        DHLink
            Mass, centre of mass and inertia of the link and the load together (the
            parallel-axis theorem), everything else as this link.
        """
        if not (_is_real(mass) and math.isfinite(mass) and mass >= 0):
            raise PmfcValueError(f"mass must be a finite number >= 0 [kg], got {mass!r:.60}")
        c2 = finite_array(com, "the load's com", (3,), "m")
        I2 = finite_array(inertia, "the load's inertia", (3, 3), "kg·m²")
        _physical_inertia(I2, "the load's inertia", strict=False)
        total = pin.Inertia(self.mass, np.asarray(self.com, float), np.asarray(self.inertia, float)) + \
            pin.Inertia(float(mass), c2, I2)
        return replace(self, mass=float(total.mass), com=readonly(total.lever.copy()),
                       inertia=readonly(total.inertia.copy()))


@dataclass(frozen=True)
class OrthosisParams:
    """The data of a two-link orthosis.

    Attributes
    ----------
    name : str
        Orthosis name.
    links : tuple of OrthosisLink, or tuple of DHLink
        Planar: the upper-arm link (turned by the shoulder) then the forearm link (by the
        elbow). Denavit–Hartenberg: the links from the base outwards (one or more).
    gravity : float
        ``g`` [m/s²], acting along ``-y``.
    description : str
        One line saying what the orthosis is.
    metadata : dict
        Provenance: source, tables, who typed the numbers in.
    base_rotation : array_like, shape (3, 3), optional
        DH only: the rotation whose columns are DH frame 0's axes in the world frame
        (``y`` up, ``x`` anterior, ``z`` lateral); the identity by default. Stored as
        nested tuples (rows).
    """

    name: str
    links: tuple[Any, ...]  # all OrthosisLink (planar) or all DHLink
    gravity: float = 9.80665
    description: str = ""
    metadata: dict = field(default_factory=dict)
    base_rotation: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        if self.base_rotation is not None:  # stored as nested tuples: the params compare and hash
            try:
                R = tuple(tuple(float(x) for x in row) for row in np.asarray(self.base_rotation, float))
            except (TypeError, ValueError):
                raise PmfcValueError(f"base_rotation must be a 3x3 rotation matrix, got "
                                     f"{self.base_rotation!r:.80}") from None
            object.__setattr__(self, "base_rotation", R)

    @property
    def kinematics(self) -> str:
        """``"planar"`` (links are :class:`OrthosisLink`) or ``"dh"`` (:class:`DHLink`)."""
        return "dh" if self.links and isinstance(self.links[0], DHLink) else "planar"


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _validate_params(p: OrthosisParams) -> None:
    if not isinstance(p, OrthosisParams):
        hint = (f"; a bundled orthosis is pmfc.load_orthosis({p!r})" if isinstance(p, str) else
                "; it is the orthosis itself, which needs no rebuilding" if isinstance(p, Orthosis) else "")
        raise PmfcTypeError(f"params must be an OrthosisParams, got {type(p).__name__} {p!r:.60}{hint}")
    if not isinstance(p.name, str) or not p.name.strip():
        raise PmfcTypeError(f"name must be a non-empty string, got {type(p.name).__name__} {p.name!r:.60}")
    if not isinstance(p.description, str):
        raise PmfcTypeError(f"description must be a string, got {type(p.description).__name__}")
    if not isinstance(p.metadata, dict):
        raise PmfcTypeError(f"metadata must be a dict (free-form provenance), got {type(p.metadata).__name__}")
    if (isinstance(p.links, (tuple, list)) and p.links and all(isinstance(ln, DHLink) for ln in p.links)):
        _validate_dh(p)
        return
    if not isinstance(p.links, (tuple, list)) or not all(isinstance(ln, OrthosisLink) for ln in p.links):
        raise PmfcTypeError(f"links must be a tuple of two OrthosisLink (upper arm, forearm) or of DHLink, got "
                            f"{p.links!r:.80}")
    if p.base_rotation is not None:
        raise PmfcValueError("base_rotation is for DH orthoses (links of DHLink); a planar one hangs in the x-y plane")
    if len(p.links) != 2:
        raise PmfcValueError(f"an orthosis has two links (upper arm, forearm), got {len(p.links)}")
    if not _is_real(p.gravity):
        raise PmfcTypeError(f"gravity must be a number [m/s²], got {type(p.gravity).__name__} {p.gravity!r:.60}")
    if not (math.isfinite(p.gravity) and p.gravity >= 0):
        raise PmfcValueError(f"gravity must be a finite non-negative number [m/s²], got {p.gravity}")
    for k, ln in enumerate(p.links):
        for attr in ("mass", "inertia", "com", "length", "flexion", "extension", "torque_limit"):
            v = getattr(ln, attr)
            if not _is_real(v):
                raise PmfcTypeError(f"links[{k}].{attr} must be a number, got {type(v).__name__} {v!r:.60}")
        for attr in ("mass", "inertia", "length"):
            v = getattr(ln, attr)
            if not (math.isfinite(v) and v > 0):
                raise PmfcValueError(f"links[{k}].{attr} must be positive and finite, got {v}")
        for attr in ("com", "flexion", "extension"):
            v = getattr(ln, attr)
            if not (math.isfinite(v) and v >= 0):
                raise PmfcValueError(f"links[{k}].{attr} must be non-negative and finite, got {v}")
        if ln.flexion + ln.extension <= 0:
            raise PmfcValueError(f"links[{k}]: the range of motion is empty")
        if not ln.torque_limit > 0:
            raise PmfcValueError(f"links[{k}].torque_limit must be positive (or inf), got {ln.torque_limit}")
    for attr in ("body", "joint"):
        names = [getattr(ln, attr) for ln in p.links]
        for k, n in enumerate(names):
            if not isinstance(n, str) or not n:
                raise PmfcTypeError(f"links[{k}].{attr} must be a non-empty name (a string), got {n!r:.60}")
        if len(set(names)) != len(names):
            raise PmfcValueError(f"the links' {attr} names must differ, got {names}")


def _check_rotation(R: Any, what: str) -> np.ndarray:
    try:
        R = np.asarray(R, float)
    except (TypeError, ValueError):
        raise PmfcValueError(f"{what} must be a 3x3 rotation matrix, got {R!r:.80}") from None
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise PmfcValueError(f"{what} must be a finite 3x3 rotation matrix, got shape {R.shape}")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise PmfcValueError(f"{what} must be a rotation (orthonormal, determinant +1), got {R.tolist()}")
    return R


def _physical_inertia(inertia: np.ndarray, what: str, *, strict: bool = True) -> None:
    """Symmetric, positive (semi-, unless ``strict``) definite, principal moments obeying the triangle inequality."""
    if np.abs(inertia - inertia.T).max() > 1e-12 * max(1.0, np.abs(inertia).max()):
        raise PmfcValueError(f"{what} must be symmetric, got {inertia.tolist()}")
    ev = np.linalg.eigvalsh(inertia)
    low = ev[0] <= 0 if strict else ev[0] < -1e-12 * max(1.0, ev[2])
    if low or ev[2] > ev[0] + ev[1] + 1e-12 * max(1.0, ev[2]):
        kind = "positive definite" if strict else "positive semi-definite"
        raise PmfcValueError(f"{what} must be {kind} with principal moments obeying the triangle "
                             f"inequality, got principal moments {ev.tolist()} kg·m²")


def _validate_dh(p: OrthosisParams) -> None:
    if not _is_real(p.gravity):
        raise PmfcTypeError(f"gravity must be a number [m/s²], got {type(p.gravity).__name__} {p.gravity!r:.60}")
    if not (math.isfinite(p.gravity) and p.gravity >= 0):
        raise PmfcValueError(f"gravity must be a finite non-negative number [m/s²], got {p.gravity!r:.60}")
    if p.base_rotation is not None:
        _check_rotation(p.base_rotation, "base_rotation")
    for k, ln in enumerate(p.links):
        w = f"links[{k}] ({ln.joint!r})" if isinstance(ln.joint, str) else f"links[{k}]"
        for attr in ("theta_offset", "d", "a", "alpha", "mass", "lower", "upper", "torque_lower", "torque_upper"):
            v = getattr(ln, attr)
            if not _is_real(v) or math.isnan(v):
                raise PmfcTypeError(f"{w}.{attr} must be a number, got {type(v).__name__} {v!r:.60}")
        for attr in ("theta_offset", "d", "a", "alpha", "lower", "upper"):
            if not math.isfinite(getattr(ln, attr)):
                raise PmfcValueError(f"{w}.{attr} must be finite, got {getattr(ln, attr)}")
        if not (math.isfinite(ln.mass) and ln.mass > 0):
            raise PmfcValueError(f"{w}.mass must be positive and finite [kg], got {ln.mass}")
        if not ln.lower < ln.upper:
            raise PmfcValueError(f"{w}: the range of motion [lower, upper] is empty, got [{ln.lower}, {ln.upper}] rad")
        if max(abs(ln.lower), abs(ln.upper)) > 2 * math.pi + 1e-12:
            raise PmfcValueError(f"{w}: the range of motion must lie within [-2 pi, 2 pi] rad (±360°), got "
                                 f"[{ln.lower}, {ln.upper}] rad: radians, not degrees?")
        if not (ln.torque_lower < 0 < ln.torque_upper):
            raise PmfcValueError(f"{w}: the motor torque bounds must straddle zero (torque_lower < 0 < torque_upper), "
                                 f"got [{ln.torque_lower}, {ln.torque_upper}] N·m")
        finite_array(ln.com, f"{w}.com (in DH frame {k + 1})", (3,), "m")
        _physical_inertia(finite_array(ln.inertia, f"{w}.inertia", (3, 3), "kg·m²"), f"{w}.inertia")
    for attr in ("body", "joint"):
        names = [getattr(ln, attr) for ln in p.links]
        for k, n in enumerate(names):
            if not isinstance(n, str) or not n or n == "ground":
                raise PmfcTypeError(f"links[{k}].{attr} must be a non-empty name other than 'ground', got {n!r:.60}")
        if len(set(names)) != len(names):
            raise PmfcValueError(f"the links' {attr} names must differ, got {names}")


def _planar_dh(p: OrthosisParams) -> tuple[tuple[DHLink, ...], np.ndarray]:
    """The DH table of a planar orthosis and its base rotation (frame 0: x down the hanging link, z lateral)."""
    links = []
    for ln in p.links:
        links.append(DHLink(
            body=ln.body, joint=ln.joint, theta_offset=0.0, d=0.0, a=ln.length, alpha=0.0, mass=ln.mass,
            com=readonly([ln.com - ln.length, 0.0, 0.0]), inertia=readonly(np.diag([0.0, ln.inertia, ln.inertia])),
            lower=-ln.extension, upper=ln.flexion, torque_lower=-ln.torque_limit, torque_upper=ln.torque_limit,
        ))
    return tuple(links), readonly([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


# -- the closed form --------------------------------------------------------------------
class LagrangianDynamics(NamedTuple):
    """``M(q)``, ``V(q, qd) qd`` and ``G(q)`` of the closed form.

    Attributes
    ----------
    mass_matrix : ndarray, shape (2, 2) or (T, 2, 2)
        ``M(q)`` [kg·m²].
    coriolis : ndarray, shape (2,) or (T, 2)
        ``V(q, qd) qd`` [N·m], Coriolis and centrifugal torques.
    gravity : ndarray, shape (2,) or (T, 2)
        ``G(q)`` [N·m].
    """

    mass_matrix: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray


def _params_of(orthosis: OrthosisParams | Orthosis) -> OrthosisParams:
    p = orthosis.params if isinstance(orthosis, Orthosis) else orthosis
    if isinstance(p, OrthosisParams) and p.kinematics != "planar":
        raise PmfcValueError(f"the closed form is the planar two-link orthosis'; {p.name!r} is a DH chain "
                             "(use Orthosis.mass_matrix / nonlinear_effects, Pinocchio's)")
    return p


def lagrangian_dynamics(orthosis: OrthosisParams | Orthosis, q: Any, qd: Any) -> LagrangianDynamics:
    r"""The orthosis' dynamics in closed form (Lagrange; the paper's Appendix 5.1).

    Two links in a vertical plane, ``q_1`` the upper link's angle from the downward
    vertical, ``q_2`` the forearm's angle relative to it, flexion positive; link ``i``
    has mass ``m_i``, inertia ``I_i`` about its centre of mass, centre of mass at
    ``l_ci`` from its joint; ``l_1`` is the upper link's length, ``g`` gravity. The
    centres of mass are at ``p_1 = l_c1 (sin q_1, -cos q_1)`` and
    ``p_2 = l_1 (sin q_1, -cos q_1) + l_c2 (sin(q_1+q_2), -cos(q_1+q_2))``; the kinetic
    energy ``T = 1/2 qd^T M(q) qd`` and the potential ``U = m_1 g y_1 + m_2 g y_2`` give,
    with ``h = m_2 l_1 l_c2 sin q_2``,

    .. math::

        M_{11} &= m_1 l_{c1}^2 + m_2 (l_1^2 + l_{c2}^2 + 2 l_1 l_{c2} \cos q_2) + I_1 + I_2 \\
        M_{12} &= M_{21} = m_2 (l_{c2}^2 + l_1 l_{c2} \cos q_2) + I_2, \quad
        M_{22} = m_2 l_{c2}^2 + I_2 \\
        V \dot q &= \begin{pmatrix} -h (2 \dot q_1 \dot q_2 + \dot q_2^2) \\
                    h \dot q_1^2 \end{pmatrix} \\
        G &= g \begin{pmatrix} (m_1 l_{c1} + m_2 l_1) \sin q_1 + m_2 l_{c2} \sin(q_1 + q_2) \\
             m_2 l_{c2} \sin(q_1 + q_2) \end{pmatrix}

    Against the paper: ``M`` and ``G`` are as printed (``sin`` in ``G`` because the
    angles are measured from the vertical, not from the horizontal as in Lewis et al.,
    whom the paper cites). The printed Coriolis matrix
    ``V = [[-2 h qd_2, -h qd_2], [h qd_1, 0]]`` (:func:`paper_coriolis_matrix`) gives the
    right product ``V qd``, which is all that eq. 1 and the controller of eq. 3 use, but
    it is not the Christoffel-symbol matrix
    ``C = [[-h qd_2, -h (qd_1 + qd_2)], [h qd_1, 0]]`` that Pinocchio computes, so
    ``dM/dt - 2 V`` is not skew-symmetric (``dM/dt - 2 C`` is): only a controller that
    relies on that property (passivity-based, adaptive) would notice. Typography: the
    appendix names a link length ``a_i`` that it never uses, and eq. 3 as printed drops
    the dots (``q_d`` for ``qdd_d``, ``e`` for ``ed``, ``V(q, q) q`` for ``V(q, qd) qd``).

    Parameters
    ----------
    orthosis : OrthosisParams or Orthosis
        The link data (masses [kg], inertias [kg·m²], lengths [m], gravity [m/s²]).
    q : array_like, shape (2,) or (T, 2)
        Joint angles [rad] (not checked against the ranges of motion).
    qd : array_like, shape like ``q``
        Joint velocities [rad/s].

    Returns
    -------
    LagrangianDynamics
        ``(M, V qd, G)``: shapes ``(2, 2), (2,), (2,)``, or with a leading ``T``.
    """
    p = _params_of(orthosis)
    Q, batch = as_frames(q, 2, "q")
    Qd, _ = as_frames(qd, 2, "qd")
    if Qd.shape[0] != Q.shape[0]:
        raise PmfcValueError(f"qd has {Qd.shape[0]} frames but q has {Q.shape[0]}")
    (m1, I1, c1, l1), (m2, I2, c2) = (
        (p.links[0].mass, p.links[0].inertia, p.links[0].com, p.links[0].length),
        (p.links[1].mass, p.links[1].inertia, p.links[1].com),
    )
    g = p.gravity
    q1, q2 = Q[:, 0], Q[:, 1]
    v1, v2 = Qd[:, 0], Qd[:, 1]
    cos2 = np.cos(q2)
    T = Q.shape[0]
    M = np.empty((T, 2, 2))
    M[:, 0, 0] = m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cos2) + I1 + I2
    M[:, 0, 1] = M[:, 1, 0] = m2 * (c2**2 + l1 * c2 * cos2) + I2
    M[:, 1, 1] = m2 * c2**2 + I2
    h = m2 * l1 * c2 * np.sin(q2)
    V = np.column_stack([-h * (2 * v1 * v2 + v2**2), h * v1**2])
    s12 = np.sin(q1 + q2)
    G = g * np.column_stack([(m1 * c1 + m2 * l1) * np.sin(q1) + m2 * c2 * s12, m2 * c2 * s12])
    if batch:
        return LagrangianDynamics(M, V, G)
    return LagrangianDynamics(M[0], V[0], G[0])


def paper_coriolis_matrix(orthosis: OrthosisParams | Orthosis, q: Any, qd: Any) -> np.ndarray:
    """The Coriolis/centripetal matrix ``V(q, qd)`` as printed in the paper's appendix.

    ``V = [[-2 h qd_2, -h qd_2], [h qd_1, 0]]`` with ``h = m_2 l_1 l_c2 sin q_2``. Its
    product with ``qd`` is right; the matrix itself is not the Christoffel-symbol one
    (see :func:`lagrangian_dynamics`).

    Parameters
    ----------
    orthosis : OrthosisParams or Orthosis
        The link data (masses [kg], lengths [m]).
    q : array_like, shape (2,)
        Joint angles [rad].
    qd : array_like, shape (2,)
        Joint velocities [rad/s].

    Returns
    -------
    ndarray, shape (2, 2)
        ``V`` [kg·m²/s].
    """
    p = _params_of(orthosis)
    Q, _ = as_frames(q, 2, "q")
    Qd, _ = as_frames(qd, 2, "qd")
    h = p.links[1].mass * p.links[0].length * p.links[1].com * math.sin(Q[0, 1])
    return np.array([[-2 * h * Qd[0, 1], -h * Qd[0, 1]], [h * Qd[0, 0], 0.0]])


# -- the Pinocchio orthosis -----------------------------------------------------------
class Orthosis:
    """An orthosis or exoskeleton, built as a Pinocchio chain of revolute joints from its data.

    **Planar** (links of :class:`OrthosisLink`, two): body ``links[0].body`` (for
    example ``"orthosis_upper_arm"``) hangs from the ground at ``origin`` by a revolute
    joint about ``+z`` (coordinate ``links[0].joint``); body ``links[1].body`` hangs from
    it at ``(0, -l_1, 0)`` of its frame (the elbow), also about ``+z``. Each body frame
    sits at its joint, with the world's axes at ``q = 0`` and the link along ``-y``: the
    centre of mass at ``(0, -l_ci, 0)``, the inertia tensor ``diag(I_i, 0, I_i)`` about
    it (a thin link; only ``I_zz = I_i`` enters the planar dynamics). Markers
    ``orthosis_elbow`` and ``orthosis_wrist`` sit at the links' ends; the hand point
    (where hand forces act) is the wrist.

    **Denavit–Hartenberg** (links of :class:`DHLink`, any number): DH frame 0 sits at
    ``origin`` with axes :attr:`base_rotation`; body ``i``'s frame is DH frame ``i-1``
    turned by ``theta_offset_i + q_i`` about its ``z`` (the joint axis), and DH frame
    ``i = body_i · Tz(d_i) Tx(a_i) Rx(alpha_i)``, so that frame ``i`` is the product of
    :func:`dh_transform` s. Each link's centre of mass and inertia are given in DH frame
    ``i``. Markers ``<body>_end`` sit at the DH frames' origins; the hand point is the
    last one (the chain's end).

    Both kinds carry Pinocchio frames ``dh_frame_0 … dh_frame_J`` at the DH frames
    (:meth:`forward_kinematics` computes them in closed form). Gravity is ``(0, -g, 0)``.

    Parameters
    ----------
    params : OrthosisParams
        The link data.
    origin : array_like, shape (3,), optional
        World position of the shoulder axis [m]; the world origin by default. It moves
        the bodies, not the joint torques.

    Raises
    ------
    ValueError
        For invalid data (a planar orthosis without two links, a non-positive mass,
        inertia or length, an inertia tensor that is not physical, ...).

    Attributes
    ----------
    params : OrthosisParams
        The link data.
    origin : ndarray, shape (3,)
        World position of the shoulder axis [m].
    skeleton : Skeleton
        The Pinocchio chain: bodies :attr:`bodies` (``orthosis_upper_arm``,
        ``orthosis_forearm`` in the bundled data), coordinates :attr:`coordinates`. Devices
        attach to it: ``pmfc.Device(actuators, orthosis.skeleton)`` puts pneumatic muscles
        on the orthosis' links (path points in the link frames above).
    """

    def __init__(self, params: OrthosisParams, *, origin: Any = None):
        _validate_params(params)
        self.params = params
        try:
            if isinstance(origin, (str, bytes)):
                raise TypeError
            self.origin = readonly(np.zeros(3) if origin is None else origin)
        except (TypeError, ValueError):
            raise PmfcValueError(f"origin must be 3 finite coordinates [m], got {origin!r:.80}") from None
        if self.origin.shape != (3,) or not np.all(np.isfinite(self.origin)):
            raise PmfcValueError(f"origin must be 3 finite coordinates [m], got {origin!r}")
        if params.kinematics == "dh":
            self._build_dh(params)
        else:
            self._build_planar(params)
        links = self._dh
        self._ranges = readonly([[ln.lower, ln.upper] for ln in links])
        self._bounds = readonly([[ln.torque_lower, ln.torque_upper] for ln in links])
        self._limits = readonly(np.abs(self._bounds).max(axis=1))
        # Pinocchio frames at DH frames 0..n (frame k: z along joint k+1's axis; frame n the end).
        sk = self.skeleton
        base = pin.SE3(np.asarray(self._base_rotation, float), np.asarray(self.origin, float))
        self._frame_ids = [sk.model.addFrame(pin.Frame("dh_frame_0", 0, 0, base, pin.FrameType.OP_FRAME))]
        for k, (ln, off) in enumerate(zip(links, self._offsets, strict=True)):
            jid = sk.model.getJointId(ln.body)
            fid = sk.model.getFrameId(ln.body)
            self._frame_ids.append(sk.model.addFrame(
                pin.Frame(f"dh_frame_{k + 1}", jid, fid, off, pin.FrameType.OP_FRAME)))

    def _build_planar(self, params: OrthosisParams) -> None:
        up, fore = params.links
        eye = np.eye(3)

        def body(ln: OrthosisLink, parent: str, translation: np.ndarray) -> BodySpec:
            return BodySpec(
                name=ln.body, parent=parent, joint="revolute", coordinate=ln.joint, axis=Z_AXIS.copy(),
                translation=np.asarray(translation, float), rotation=eye, mass=ln.mass,
                com=np.array([0.0, -ln.com, 0.0]), inertia=np.diag([ln.inertia, 0.0, ln.inertia]),
            )

        spec = SkeletonSpec(
            bodies=(body(up, "ground", self.origin), body(fore, up.body, np.array([0.0, -up.length, 0.0]))),
            markers={
                "orthosis_elbow": (up.body, np.array([0.0, -up.length, 0.0])),
                "orthosis_wrist": (fore.body, np.array([0.0, -fore.length, 0.0])),
            },
            hand_body=fore.body,
            hand_point=np.array([0.0, -fore.length, 0.0]),
        )
        self.skeleton = Skeleton(spec, (up.joint, fore.joint), np.array([0.0, -params.gravity, 0.0]))
        self._dh, self._base_rotation = _planar_dh(params)
        # Body frame (world axes at q = 0) to DH frame i (x along the link, at its far end).
        to_dh = np.asarray(self._base_rotation)
        self._offsets = [pin.SE3(to_dh, np.array([0.0, -ln.length, 0.0])) for ln in params.links]

    def _build_dh(self, params: OrthosisParams) -> None:
        links: tuple[DHLink, ...] = params.links
        self._dh = links
        R0 = np.eye(3) if params.base_rotation is None else _check_rotation(params.base_rotation, "base_rotation")
        self._base_rotation = readonly(R0)
        bodies, offsets = [], []
        parent, placement = "ground", pin.SE3(R0, np.asarray(self.origin, float))
        for ln in links:
            # Body i's frame: DH frame i-1 turned by the joint's offset; the joint turns it about z.
            local = placement * pin.SE3(dh_transform(ln.theta_offset, 0.0, 0.0, 0.0)[:3, :3], np.zeros(3))
            fixed = dh_transform(0.0, ln.d, ln.a, ln.alpha)  # body i -> DH frame i
            off = pin.SE3(fixed[:3, :3], fixed[:3, 3])
            Rf = fixed[:3, :3]
            bodies.append(BodySpec(
                name=ln.body, parent=parent, joint="revolute", coordinate=ln.joint, axis=Z_AXIS.copy(),
                translation=local.translation.copy(), rotation=local.rotation.copy(), mass=ln.mass,
                com=Rf @ np.asarray(ln.com, float) + fixed[:3, 3],
                inertia=Rf @ np.asarray(ln.inertia, float) @ Rf.T,
            ))
            offsets.append(off)
            parent, placement = ln.body, off
        end = offsets[-1]
        spec = SkeletonSpec(
            bodies=tuple(bodies),
            markers={f"{ln.body}_end": (ln.body, off.translation.copy()) for ln, off in zip(links, offsets,
                                                                                            strict=True)},
            hand_body=links[-1].body, hand_point=end.translation.copy(),
        )
        self.skeleton = Skeleton(spec, tuple(ln.joint for ln in links), np.array([0.0, -params.gravity, 0.0]))
        self._offsets = offsets

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path) -> Orthosis:
        """Read an orthosis file: :func:`pmfc.io.orthosisfile.read_orthosis`.

        Parameters
        ----------
        path : str or Path
            A ``pmfc-orthosis`` JSON file (``data/orthoses/README.md``).
        """
        from .io.orthosisfile import read_orthosis

        if not isinstance(path, (str, os.PathLike)):
            raise PmfcTypeError(f"Orthosis.from_file takes a file path (str or pathlib.Path), got "
                                f"{type(path).__name__} {path!r:.80}")
        return read_orthosis(path)

    def with_gravity(self, g: float) -> Orthosis:
        """A copy of the orthosis under another gravity.

        Parameters
        ----------
        g : float
            Gravity [m/s²], acting along ``-y``.

        Returns
        -------
        Orthosis
        """
        if not _is_real(g):
            raise PmfcTypeError(f"g must be a number [m/s²], got {type(g).__name__} {g!r:.60}")
        p = self.params
        return Orthosis(replace(p, gravity=float(g), metadata=dict(p.metadata)), origin=self.origin)

    # -- names and data -------------------------------------------------------------
    @property
    def name(self) -> str:
        """The orthosis' name."""
        return self.params.name

    @property
    def kinematics(self) -> str:
        """``"planar"`` (built from :class:`OrthosisLink`) or ``"dh"`` (from :class:`DHLink`)."""
        return self.params.kinematics

    @property
    def n_joints(self) -> int:
        """Number of joints ``J`` (the length of ``q``)."""
        return len(self._dh)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Joint (coordinate) names from the base outwards (shoulder then elbow): the order of ``q``."""
        return tuple(ln.joint for ln in self.params.links)

    @property
    def bodies(self) -> tuple[str, ...]:
        """Body names of the links, from the base outwards (upper arm then forearm)."""
        return tuple(ln.body for ln in self.params.links)

    @property
    def dh(self) -> tuple[DHLink, ...]:
        """The DH table: the links as given, or for a planar orthosis the equivalent table.

        A planar orthosis' table has ``a_i = l_i`` and every other DH parameter zero, with
        :attr:`base_rotation` putting frame 0's ``x`` down the hanging link; its inertias
        are the thin links' (singular) tensors, only for reference.
        """
        return self._dh

    @property
    def base_rotation(self) -> np.ndarray:
        """DH frame 0's axes (columns) in the world frame, shape (3, 3)."""
        return self._base_rotation

    @property
    def ranges(self) -> np.ndarray:
        """Ranges of motion, shape (J, 2): ``[[lower, upper], ...]`` [rad] (planar: ``[-extension, flexion]``)."""
        return self._ranges

    @property
    def torque_bounds(self) -> np.ndarray:
        """Motor torque bounds per joint, shape (J, 2): ``[[lower, upper], ...]`` [N·m] (``±inf``: none given)."""
        return self._bounds

    @property
    def torque_limits(self) -> np.ndarray:
        """Largest motor torque magnitude per joint, shape (J,) [N·m]: ``max(|lower|, |upper|)`` (``inf``: none)."""
        return self._limits

    @property
    def gravity(self) -> np.ndarray:
        """Gravity in the world frame, ``(0, -g, 0)`` [m/s²]."""
        return readonly([0.0, -self.params.gravity, 0.0])

    @property
    def total_mass(self) -> float:
        """Mass of the links [kg]."""
        return float(sum(ln.mass for ln in self.params.links))

    # -- postures -------------------------------------------------------------------
    def check_posture(self, q: Any, name: str = "q", *, tol: float = 1e-9) -> tuple[np.ndarray, bool]:
        """Validate a posture or a batch of postures against the ranges of motion.

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], in :attr:`coordinates` order.
        name : str
            Name of the argument, for error messages.
        tol : float
            How far [rad] an angle may lie outside its range and still pass.

        Returns
        -------
        Q : ndarray, shape (T, J)
            The posture(s) as floats (``T = 1`` for one posture).
        batch : bool
            Whether ``q`` was a batch.

        Raises
        ------
        RangeOfMotionError
            For an angle outside its range (naming the joint, the frame of a batch, and
            the range in degrees).
        ValueError
            For a wrong shape or a NaN/inf angle, naming the joint.
        """
        if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(tol) and tol >= 0):
            raise PmfcValueError(f"tol must be a finite angle >= 0 [rad], got {tol!r:.40}")
        Q, batch = as_frames(q, self.n_joints, name, self.coordinates)
        if Q.shape[0] == 0:
            raise PmfcValueError(f"{name} is an empty batch, shape {Q.shape}; give at least one posture")
        out = (Q < self._ranges[:, 0] - tol) | (Q > self._ranges[:, 1] + tol)
        if out.any():
            t, i = np.argwhere(out)[0]
            raise RangeOfMotionError(
                self.coordinates[i], Q[t, i], *self._ranges[i], frame=int(t) if batch else None, argument=name
            )
        return Q, batch

    def _one_posture(self, q: Any, method: str) -> np.ndarray:
        """One posture, shape (1, J), checked; a batch is an error naming ``method``."""
        Q, batch = self.check_posture(q)
        if batch and Q.shape[0] != 1:
            raise PmfcValueError(f"{method} takes one posture, shape ({self.n_joints},); got {Q.shape[0]} frames")
        return Q

    def _frames(self, x: Any, T: int, name: str) -> np.ndarray:
        """A joint-order vector (or ``None``: zeros) as ``(T, J)`` frames, entries named by joint."""
        return broadcast_frames(x, T, self.n_joints, name, self.coordinates)

    # -- dynamics (Pinocchio) -------------------------------------------------------
    def mass_and_effects(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``M(q)`` and ``V(q, qd) qd + G(q)`` at one state, unchecked (the simulation's hot path).

        Unlike :meth:`mass_matrix` and :meth:`nonlinear_effects` nothing is validated: no
        range, shape or finiteness check, for callers that already did (:func:`pmfc.simulation.simulate`).

        Parameters
        ----------
        q : ndarray, shape (J,)
            Joint angles [rad], float.
        qd : ndarray, shape (J,)
            Joint velocities [rad/s], float.

        Returns
        -------
        M : ndarray, shape (J, J)
            ``M(q)`` [kg·m²].
        h : ndarray, shape (J,)
            ``V qd + G`` [N·m].
        """
        return self.skeleton.mass_matrix(q), self.skeleton.nonlinear_effects(q, qd)

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space mass matrix ``M(q)`` (Pinocchio's CRBA).

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (J, J) or (T, J, J)
            ``M(q)`` [kg·m²].
        """
        Q, batch = self.check_posture(q)
        out = np.stack([self.skeleton.mass_matrix(x) for x in Q])
        return out if batch else out[0]

    def nonlinear_effects(self, q: Any, qd: Any) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques ``V(q, qd) qd + G(q)`` (Pinocchio).

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape like ``q``
            Joint velocities [rad/s].

        Returns
        -------
        ndarray, shape (J,) or (T, J)
            ``V qd + G`` [N·m].
        """
        Q, batch = self.check_posture(q)
        Qd = self._frames(qd, Q.shape[0], "qd")
        out = np.stack([self.skeleton.nonlinear_effects(x, v) for x, v in zip(Q, Qd, strict=True)])
        return out if batch else out[0]

    def gravity_torque(self, q: Any) -> np.ndarray:
        """Gravity torques ``G(q)``: what holds the orthosis still (Pinocchio).

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (J,) or (T, J)
            ``G(q)`` [N·m]; zero at ``q = 0``, where both links hang.
        """
        Q, batch = self.check_posture(q)
        out = np.stack([self.skeleton.gravity_torque(x) for x in Q])
        return out if batch else out[0]

    def coriolis_matrix(self, q: Any, qd: Any) -> np.ndarray:
        """Pinocchio's Coriolis matrix ``C(q, qd)`` (Christoffel symbols: ``dM/dt - 2C`` skew).

        Parameters
        ----------
        q : array_like, shape (J,)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape (J,)
            Joint velocities [rad/s].

        Returns
        -------
        ndarray, shape (J, J)
            ``C`` [kg·m²/s], with ``C qd`` the Coriolis and centrifugal torques.
        """
        Q = self._one_posture(q, 'coriolis_matrix')
        Qd = self._frames(qd, 1, "qd")
        sk = self.skeleton
        return pin.computeCoriolisMatrix(sk.model, sk.data, Q[0], Qd[0]).copy()

    def inverse_dynamics(self, q: Any, qd: Any = None, qdd: Any = None) -> np.ndarray:
        """Torque that makes the orthosis alone follow a motion: ``M qdd + V qd + G`` (RNEA).

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape like ``q``, optional
            Joint velocities [rad/s]; zero by default.
        qdd : array_like, shape like ``q``, optional
            Joint accelerations [rad/s²]; zero by default.

        Returns
        -------
        ndarray, shape (J,) or (T, J)
            Joint torques [N·m].
        """
        Q, batch = self.check_posture(q)
        T = Q.shape[0]
        Qd, Qdd = self._frames(qd, T, "qd"), self._frames(qdd, T, "qdd")
        sk = self.skeleton
        out = np.stack([pin.rnea(sk.model, sk.data, Q[t], Qd[t], Qdd[t]).copy() for t in range(T)])
        return out if batch else out[0]

    def motor_torque(self, q: Any, qd: Any, qdd: Any, tau_assist: Any) -> np.ndarray:
        """Motor torque that delivers ``tau_assist`` to the wearer while carrying the orthosis.

        ``tau_motor = tau_assist + M_o(q) qdd + V_o(q, qd) qd + G_o(q)``: the motors move
        the orthosis along the motion and, on top, apply ``tau_assist`` to the arm.

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape like ``q``, or None
            Joint velocities [rad/s] (``None``: zero).
        qdd : array_like, shape like ``q``, or None
            Joint accelerations [rad/s²] (``None``: zero).
        tau_assist : array_like, shape (J,) or (T, J)
            Torque the orthosis must apply to the wearer's joints [N·m] (a plan's
            ``tau_assist``, in :attr:`coordinates` order).

        Returns
        -------
        ndarray, shape (J,) or (T, J)
            Motor torques [N·m] (not clipped to :attr:`torque_limits`).
        """
        tau_o = self.inverse_dynamics(q, qd, qdd)
        batch = tau_o.ndim == 2
        T = tau_o.shape[0] if batch else 1
        assist = self._frames(tau_assist, T, "tau_assist")
        out = np.atleast_2d(tau_o) + assist
        return out if batch else out[0]

    def acceleration(self, q: Any, qd: Any, tau: Any) -> np.ndarray:
        """Forward dynamics of the orthosis alone (Pinocchio's ABA).

        Parameters
        ----------
        q : array_like, shape (J,)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape (J,)
            Joint velocities [rad/s].
        tau : array_like, shape (J,)
            Joint torques [N·m] (motors plus whatever else acts on the joints).

        Returns
        -------
        ndarray, shape (J,)
            ``qdd = M^{-1} (tau - V qd - G)`` [rad/s²].
        """
        Q = self._one_posture(q, 'acceleration')
        Qd = self._frames(qd, 1, "qd")
        tau_ = self._frames(tau, 1, "tau")
        sk = self.skeleton
        return pin.aba(sk.model, sk.data, Q[0], Qd[0], tau_[0]).copy()

    def joint_positions(self, q: Any) -> np.ndarray:
        """World positions of the DH frames' origins: the joints and the chain's end.

        Parameters
        ----------
        q : array_like, shape (J,)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (J + 1, 3)
            Rows: DH frames 0 to ``J`` [m]; for a planar orthosis shoulder, elbow, wrist.
        """
        Q = self._one_posture(q, 'joint_positions')
        return self.forward_kinematics(Q[0])[:, :3, 3].copy()

    def forward_kinematics(self, q: Any) -> np.ndarray:
        """World poses of the DH frames 0 to ``J``, in closed form (batched).

        ``T_k = T_base · T_1(q_1) ⋯ T_k(q_k)`` with ``T_base`` the pose of frame 0
        (``origin``, :attr:`base_rotation`) and ``T_i`` the links' :func:`dh_transform`;
        the same poses as Pinocchio's frames ``dh_frame_k`` (:meth:`frame_poses`).

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (J + 1, 4, 4) or (T, J + 1, 4, 4)
            Homogeneous transforms (rotation, translation [m]) in the world frame; frame
            ``k``'s ``z`` column is joint ``k+1``'s axis, frame ``J`` the chain's end.
        """
        Q, batch = self.check_posture(q)
        T = Q.shape[0]
        out = np.empty((T, self.n_joints + 1, 4, 4))
        base = np.eye(4)
        base[:3, :3], base[:3, 3] = self._base_rotation, self.origin
        out[:, 0] = base
        for i, ln in enumerate(self._dh):
            out[:, i + 1] = out[:, i] @ ln.transform(Q[:, i])
        return out if batch else out[0]

    def forward_kinematics_unchecked(self, q: np.ndarray) -> np.ndarray:
        """:meth:`forward_kinematics` at one posture, without the range or shape checks (hot paths).

        Parameters
        ----------
        q : ndarray, shape (J,)
            Joint angles [rad], float (any value).

        Returns
        -------
        ndarray, shape (J + 1, 4, 4)
        """
        out = np.empty((self.n_joints + 1, 4, 4))
        out[0] = np.eye(4)
        out[0, :3, :3], out[0, :3, 3] = self._base_rotation, self.origin
        for i, ln in enumerate(self._dh):
            out[i + 1] = out[i] @ ln.transform(q[i])
        return out

    def frame_poses(self, q: Any) -> np.ndarray:
        """World poses of Pinocchio's frames ``dh_frame_0 … dh_frame_J`` (its forward kinematics).

        Parameters
        ----------
        q : array_like, shape (J,) or (T, J)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (J + 1, 4, 4) or (T, J + 1, 4, 4)
            As :meth:`forward_kinematics`, from ``pinocchio.updateFramePlacements``.
        """
        Q, batch = self.check_posture(q)
        sk = self.skeleton
        out = np.empty((Q.shape[0], self.n_joints + 1, 4, 4))
        for t, x in enumerate(Q):
            pin.forwardKinematics(sk.model, sk.data, sk._pin_vector(x))
            pin.updateFramePlacements(sk.model, sk.data)
            for k, fid in enumerate(self._frame_ids):
                out[t, k] = sk.data.oMf[fid].homogeneous
        return out if batch else out[0]

    # -- coupling ---------------------------------------------------------------------
    def attach(
        self, model: Model, coordinates: Sequence[str] | None = None, *, max_axis_angle: float | None = None,
        segments: Sequence[str] | None = None, reference: Any = None,
    ) -> AttachedOrthosis | WornExoskeleton:
        """Attach the orthosis to a musculoskeletal model.

        A planar orthosis is attached joint to coordinate, rigidly
        (:class:`~pmfc.coupling.AttachedOrthosis`). A 4-joint DH exoskeleton is worn by a
        3-D model, its angles computed from the model's posture
        (:class:`~pmfc.coupling.WornExoskeleton`: ``segments``, ``reference``; not
        ``coordinates`` or ``max_axis_angle``).

        Parameters
        ----------
        model : Model
            The wearer's model (for example ``pmfc.load_model("arm26")``).
        coordinates : sequence of str, optional
            The model coordinate for each orthosis joint, shoulder then elbow; by default
            the model's two coordinates in order (for arm26 ``r_shoulder_elev``,
            ``r_elbow_flex``), which needs a 2-coordinate model.
        max_axis_angle : float, optional
            Planar orthosis: the largest angle [rad] allowed between a model joint's axis
            (world frame, at the model's ``q = 0``) and the orthosis axis ``+z``; 10° by
            default.

        segments : (str, str), optional
            DH exoskeleton: the model's upper-arm and forearm bodies (by default those
            named ``*humerus*`` and ``*ulna*``).
        reference : array_like, shape (M,), optional
            DH exoskeleton: the model posture at which it is at zero [rad]
            (``model.default_posture`` by default).

        Returns
        -------
        AttachedOrthosis or WornExoskeleton
            The coupled system. The orthosis in it takes the model's gravity; a planar
            one sits with its shoulder at the model's shoulder joint.

        Raises
        ------
        UnknownCoordinateError
            For a coordinate the model does not have.
        ValueError
            For a wrong number of coordinates, a repeated one, a joint axis further than
            ``max_axis_angle`` from ``+z`` (which includes a model whose positive angle is
            extension), or a model whose gravity is not along ``-y``.
        """
        from .coupling import AttachedOrthosis, WornExoskeleton

        if self.kinematics == "dh":
            if coordinates is not None or max_axis_angle is not None:
                raise PmfcValueError(f"{self.name!r} is a DH exoskeleton: its joints are not model coordinates, so "
                                     "attach takes no coordinates or max_axis_angle (segments= names the model's "
                                     "upper arm and forearm)")
            return WornExoskeleton(self, model, segments=segments, reference=reference)
        if segments is not None or reference is not None:
            raise PmfcValueError("segments and reference are for a DH exoskeleton; a planar orthosis is attached "
                                 "joint to coordinate (coordinates=)")
        return AttachedOrthosis(self, model, coordinates,
                                max_axis_angle=math.radians(10.0) if max_axis_angle is None else max_axis_angle)

    def __repr__(self) -> str:
        return f"<pmfc.Orthosis {self.name!r}: joints {list(self.coordinates)}, bodies {list(self.bodies)}>"

