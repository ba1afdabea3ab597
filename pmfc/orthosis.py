r"""The 2-DoF arm orthosis of Ödemiş & Baysal (2018): its data and its dynamics.

:class:`Orthosis` builds a planar two-link chain (upper arm about the shoulder, forearm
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin

from ._common import readonly
from .errors import PmfcTypeError, PmfcValueError, RangeOfMotionError
from .model import Model, as_frames, broadcast_frames
from .skeleton import BodySpec, Skeleton, SkeletonSpec

if TYPE_CHECKING:
    from .coupling import AttachedOrthosis

__all__ = [
    "OrthosisLink",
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


@dataclass(frozen=True)
class OrthosisParams:
    """The data of a two-link orthosis.

    Attributes
    ----------
    name : str
        Orthosis name.
    links : tuple of OrthosisLink
        The upper-arm link (turned by the shoulder) then the forearm link (by the elbow).
    gravity : float
        ``g`` [m/s²], acting along ``-y``.
    description : str
        One line saying what the orthosis is.
    metadata : dict
        Provenance: source, tables, who typed the numbers in.
    """

    name: str
    links: tuple[OrthosisLink, ...]
    gravity: float = 9.80665
    description: str = ""
    metadata: dict = field(default_factory=dict)


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _validate_params(p: OrthosisParams) -> None:
    if not isinstance(p, OrthosisParams):
        hint = (f"; a bundled orthosis is pmfc.load_orthosis({p!r})" if isinstance(p, str) else
                "; it is the orthosis itself, which needs no rebuilding" if isinstance(p, Orthosis) else "")
        raise PmfcTypeError(f"params must be an OrthosisParams, got {type(p).__name__} {p!r:.60}{hint}")
    if not isinstance(p.links, (tuple, list)) or not all(isinstance(ln, OrthosisLink) for ln in p.links):
        raise PmfcTypeError(f"links must be a tuple of two OrthosisLink (upper arm, forearm), got {p.links!r:.80}")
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
    return orthosis.params if isinstance(orthosis, Orthosis) else orthosis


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
    """A two-link sagittal orthosis, built as a Pinocchio model from its data.

    Body ``links[0].body`` (for example ``"orthosis_upper_arm"``) hangs from the ground
    at ``origin`` by a revolute joint about ``+z`` (coordinate ``links[0].joint``); body
    ``links[1].body`` hangs from it at ``(0, -l_1, 0)`` of its frame (the elbow), also
    about ``+z``. Each body frame sits at its joint, with the world's axes at ``q = 0``
    and the link along ``-y``: the centre of mass at ``(0, -l_ci, 0)``, the inertia
    tensor ``diag(I_i, 0, I_i)`` about it (a thin link; only ``I_zz = I_i`` enters the
    planar dynamics). Markers ``orthosis_elbow`` and ``orthosis_wrist`` sit at the links'
    ends; the hand point (where hand forces act) is the wrist. Gravity is
    ``(0, -g, 0)``.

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
        For invalid data (not two links, a non-positive mass, inertia or length, ...).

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
        self._ranges = readonly([[-ln.extension, ln.flexion] for ln in params.links])
        self._limits = readonly([ln.torque_limit for ln in params.links])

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
        new = OrthosisParams(p.name, p.links, float(g), p.description, dict(p.metadata))
        return Orthosis(new, origin=self.origin)

    # -- names and data -------------------------------------------------------------
    @property
    def name(self) -> str:
        """The orthosis' name."""
        return self.params.name

    @property
    def coordinates(self) -> tuple[str, str]:
        """Joint (coordinate) names, shoulder then elbow: the order of ``q``."""
        return (self.params.links[0].joint, self.params.links[1].joint)

    @property
    def bodies(self) -> tuple[str, str]:
        """Body names of the links, upper arm then forearm."""
        return (self.params.links[0].body, self.params.links[1].body)

    @property
    def ranges(self) -> np.ndarray:
        """Ranges of motion, shape (2, 2): ``[[-extension, flexion], ...]`` [rad]."""
        return self._ranges

    @property
    def torque_limits(self) -> np.ndarray:
        """Largest motor torque magnitude per joint, shape (2,) [N·m] (``inf``: none given)."""
        return self._limits

    @property
    def gravity(self) -> np.ndarray:
        """Gravity in the world frame, ``(0, -g, 0)`` [m/s²]."""
        return readonly([0.0, -self.params.gravity, 0.0])

    @property
    def total_mass(self) -> float:
        """Mass of the two links [kg]."""
        return float(sum(ln.mass for ln in self.params.links))

    # -- postures -------------------------------------------------------------------
    def check_posture(self, q: Any, name: str = "q", *, tol: float = 1e-9) -> tuple[np.ndarray, bool]:
        """Validate a posture or a batch of postures against the ranges of motion.

        Parameters
        ----------
        q : array_like, shape (2,) or (T, 2)
            Joint angles [rad], in :attr:`coordinates` order.
        name : str
            Name of the argument, for error messages.
        tol : float
            How far [rad] an angle may lie outside its range and still pass.

        Returns
        -------
        Q : ndarray, shape (T, 2)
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
        Q, batch = as_frames(q, 2, name, self.coordinates)
        out = (Q < self._ranges[:, 0] - tol) | (Q > self._ranges[:, 1] + tol)
        if out.any():
            t, i = np.argwhere(out)[0]
            raise RangeOfMotionError(
                self.coordinates[i], Q[t, i], *self._ranges[i], frame=int(t) if batch else None, argument=name
            )
        return Q, batch

    def _frames(self, x: Any, T: int, name: str) -> np.ndarray:
        """A joint-order vector (or ``None``: zeros) as ``(T, 2)`` frames, entries named by joint."""
        return broadcast_frames(x, T, 2, name, self.coordinates)

    # -- dynamics (Pinocchio) -------------------------------------------------------
    def mass_and_effects(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``M(q)`` and ``V(q, qd) qd + G(q)`` at one state, unchecked (the simulation's hot path).

        Unlike :meth:`mass_matrix` and :meth:`nonlinear_effects` nothing is validated: no
        range, shape or finiteness check, for callers that already did (:func:`pmfc.simulation.simulate`).

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint angles [rad], float.
        qd : ndarray, shape (2,)
            Joint velocities [rad/s], float.

        Returns
        -------
        M : ndarray, shape (2, 2)
            ``M(q)`` [kg·m²].
        h : ndarray, shape (2,)
            ``V qd + G`` [N·m].
        """
        return self.skeleton.mass_matrix(q), self.skeleton.nonlinear_effects(q, qd)

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space mass matrix ``M(q)`` (Pinocchio's CRBA).

        Parameters
        ----------
        q : array_like, shape (2,) or (T, 2)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (2, 2) or (T, 2, 2)
            ``M(q)`` [kg·m²].
        """
        Q, batch = self.check_posture(q)
        out = np.stack([self.skeleton.mass_matrix(x) for x in Q])
        return out if batch else out[0]

    def nonlinear_effects(self, q: Any, qd: Any) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques ``V(q, qd) qd + G(q)`` (Pinocchio).

        Parameters
        ----------
        q : array_like, shape (2,) or (T, 2)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape like ``q``
            Joint velocities [rad/s].

        Returns
        -------
        ndarray, shape (2,) or (T, 2)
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
        q : array_like, shape (2,) or (T, 2)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (2,) or (T, 2)
            ``G(q)`` [N·m]; zero at ``q = 0``, where both links hang.
        """
        Q, batch = self.check_posture(q)
        out = np.stack([self.skeleton.gravity_torque(x) for x in Q])
        return out if batch else out[0]

    def coriolis_matrix(self, q: Any, qd: Any) -> np.ndarray:
        """Pinocchio's Coriolis matrix ``C(q, qd)`` (Christoffel symbols: ``dM/dt - 2C`` skew).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape (2,)
            Joint velocities [rad/s].

        Returns
        -------
        ndarray, shape (2, 2)
            ``C`` [kg·m²/s], with ``C qd`` the Coriolis and centrifugal torques.
        """
        Q, _ = self.check_posture(q)
        Qd = self._frames(qd, 1, "qd")
        sk = self.skeleton
        return pin.computeCoriolisMatrix(sk.model, sk.data, Q[0], Qd[0]).copy()

    def inverse_dynamics(self, q: Any, qd: Any = None, qdd: Any = None) -> np.ndarray:
        """Torque that makes the orthosis alone follow a motion: ``M qdd + V qd + G`` (RNEA).

        Parameters
        ----------
        q : array_like, shape (2,) or (T, 2)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape like ``q``, optional
            Joint velocities [rad/s]; zero by default.
        qdd : array_like, shape like ``q``, optional
            Joint accelerations [rad/s²]; zero by default.

        Returns
        -------
        ndarray, shape (2,) or (T, 2)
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
        q : array_like, shape (2,) or (T, 2)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape like ``q``, or None
            Joint velocities [rad/s] (``None``: zero).
        qdd : array_like, shape like ``q``, or None
            Joint accelerations [rad/s²] (``None``: zero).
        tau_assist : array_like, shape (2,) or (T, 2)
            Torque the orthosis must apply to the wearer's joints [N·m] (a plan's
            ``tau_assist``, in :attr:`coordinates` order).

        Returns
        -------
        ndarray, shape (2,) or (T, 2)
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
        q : array_like, shape (2,)
            Joint angles [rad], inside the ranges of motion.
        qd : array_like, shape (2,)
            Joint velocities [rad/s].
        tau : array_like, shape (2,)
            Joint torques [N·m] (motors plus whatever else acts on the joints).

        Returns
        -------
        ndarray, shape (2,)
            ``qdd = M^{-1} (tau - V qd - G)`` [rad/s²].
        """
        Q, _ = self.check_posture(q)
        Qd = self._frames(qd, 1, "qd")
        tau_ = self._frames(tau, 1, "tau")
        sk = self.skeleton
        return pin.aba(sk.model, sk.data, Q[0], Qd[0], tau_[0]).copy()

    def joint_positions(self, q: Any) -> np.ndarray:
        """World positions of the shoulder, elbow and wrist (the links' ends).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles [rad], inside the ranges of motion.

        Returns
        -------
        ndarray, shape (3, 3)
            Rows: shoulder, elbow, wrist [m].
        """
        Q, _ = self.check_posture(q)
        sk = self.skeleton
        return np.stack([
            self.origin,
            sk.marker_position("orthosis_elbow", Q[0]),
            sk.marker_position("orthosis_wrist", Q[0]),
        ])

    # -- coupling ---------------------------------------------------------------------
    def attach(
        self, model: Model, coordinates: Sequence[str] | None = None, *, max_axis_angle: float = math.radians(10.0),
    ) -> AttachedOrthosis:
        """Attach the orthosis to a musculoskeletal model, joint to coordinate (rigidly).

        Parameters
        ----------
        model : Model
            The wearer's model (for example ``pmfc.load_model("arm26")``).
        coordinates : sequence of str, optional
            The model coordinate for each orthosis joint, shoulder then elbow; by default
            the model's two coordinates in order (for arm26 ``r_shoulder_elev``,
            ``r_elbow_flex``), which needs a 2-coordinate model.
        max_axis_angle : float
            Largest angle [rad] allowed between a model joint's axis (world frame, at
            the model's ``q = 0``) and the orthosis axis ``+z``.

        Returns
        -------
        AttachedOrthosis
            The coupled system. The orthosis in it sits with its shoulder at the model's
            shoulder joint and takes the model's gravity.

        Raises
        ------
        UnknownCoordinateError
            For a coordinate the model does not have.
        ValueError
            For a wrong number of coordinates, a repeated one, a joint axis further than
            ``max_axis_angle`` from ``+z`` (which includes a model whose positive angle is
            extension), or a model whose gravity is not along ``-y``.
        """
        from .coupling import AttachedOrthosis

        return AttachedOrthosis(self, model, coordinates, max_axis_angle=max_axis_angle)

    def __repr__(self) -> str:
        return f"<pmfc.Orthosis {self.name!r}: joints {list(self.coordinates)}, bodies {list(self.bodies)}>"

