r"""The 2-DoF arm orthosis of Ödemiş & Baysal (2018): dynamics, control, simulation.

The orthosis is a planar two-link chain in the sagittal plane: an upper-arm link
turning about the shoulder and a forearm link turning about the elbow, both about the
world's lateral axis ``+z``. It is built as a Pinocchio model
(:class:`~pmfc.skeleton.Skeleton`) from data (``data/orthoses/*.json``, format in
``data/orthoses/README.md``); the bundled ``odemis2018`` holds the paper's Table 1
(masses, inertias, centre-of-mass distances, lengths) and Table 2 (ranges of motion).

Conventions (those of pmfc and of the bundled arm26): SI units; world frame ``y`` up,
``x`` anterior, ``z`` lateral; gravity along ``-y``. The paper's angles: ``q_1`` (the
coordinate ``shoulder_flexion``) is the upper arm's angle from the downward vertical,
``q_2`` (``elbow_flexion``) the forearm's angle relative to the upper arm; both links
hang at ``q = 0``; flexion is positive (it swings the links forward, ``+x``, and up).
The range of a joint is ``[-extension, +flexion]``.

Dynamics (the paper's eq. 1): ``M(q) qdd + V(q, qd) qd + G(q) = tau + tau_h`` with
``tau`` the orthosis motors' torques and ``tau_h`` what the wearer's arm applies to the
orthosis. :class:`Orthosis` computes ``M``, ``V qd + G`` and ``G`` with Pinocchio;
:func:`lagrangian_dynamics` is the closed form of the paper's appendix that checks it.

Coupling (:meth:`Orthosis.attach`): worn by a musculoskeletal model, the orthosis
joints are identified with model coordinates (for arm26 ``r_shoulder_elev`` and
``r_elbow_flex``) and the coupling is **rigid**: arm and orthosis share the joint
angles, so the coupled system has ``M = M_arm + P^T M_o P``, ``h = h_arm + P^T h_o``
(``P`` picks the orthosis joints out of the model's coordinates) and is driven by the
muscles ``A(q) f``, the orthosis motors and the hand load. The paper instead links arm
and orthosis by a spring-damper ("body spring damper" block, parameters not given);
rigid coupling is its stiff limit and needs no unpublished parameters.

Control (the paper's eq. 3, :func:`computed_torque`): PID computed torque on the
orthosis' own model,
``tau = M_o(q) (qdd_d + Kp e + Kv ed + Ki int e) + V_o(q, qd) qd + G_o(q)`` with
``e = q_d - q``. Modes (:class:`Mode`) scale it: ``tau_motor = k tau`` with ``k = 1``
(normal), ``k > 1`` (assistive) or ``k < 1`` (resistive), five levels each
(:data:`ASSISTIVE_GAINS`, :data:`RESISTIVE_GAINS`), switched at given times (the
paper's ``t1``, ``t2``). :func:`simulate` integrates the coupled system and reports the
metrics of Ali & Tokhi (RMSE, maximum absolute error, maximum absolute torque) per
joint (:func:`tracking_metrics`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from .bundled import data_dir
from .errors import ModelFileError, PmfcError, UnknownNameError
from .io.modelfile import _Reader
from .model import Model, as_frames
from .skeleton import BodySpec, Skeleton, SkeletonSpec

__all__ = [
    "FORMAT",
    "VERSION",
    "ASSISTIVE_GAINS",
    "RESISTIVE_GAINS",
    "DEFAULT_BANDWIDTH",
    "OrthosisLink",
    "OrthosisParams",
    "Orthosis",
    "AttachedOrthosis",
    "RangeOfMotionError",
    "LagrangianDynamics",
    "lagrangian_dynamics",
    "paper_coriolis_matrix",
    "read_orthosis",
    "orthosis_from_dict",
    "list_orthoses",
    "orthosis_path",
    "load_orthosis",
    "SinusoidalExercise",
    "PIDGains",
    "computed_torque",
    "Mode",
    "TrackingMetrics",
    "tracking_metrics",
    "feedforward_muscle_forces",
    "SimulationResult",
    "simulate",
]

FORMAT = "pmfc-orthosis"
VERSION = 1

#: Mode gains of the five assistive levels (level 1 .. 5): pmfc's choice, the paper gives
#: no values (only "larger than 1").
ASSISTIVE_GAINS: tuple[float, ...] = (1.1, 1.2, 1.3, 1.4, 1.5)
#: Mode gains of the five resistive levels (level 1 .. 5): pmfc's choice, the paper gives
#: no values (only "less than 1").
RESISTIVE_GAINS: tuple[float, ...] = (0.9, 0.8, 0.7, 0.6, 0.5)
#: Default closed-loop bandwidth of the PID computed-torque controller [rad/s]
#: (:meth:`PIDGains.critically_damped`).
DEFAULT_BANDWIDTH = 20.0

_Z = np.array([0.0, 0.0, 1.0])


def _readonly(x: Any, dtype: Any = float) -> np.ndarray:
    a = np.array(x, dtype=dtype)
    a.setflags(write=False)
    return a


# -- errors ---------------------------------------------------------------------------
class RangeOfMotionError(PmfcError, ValueError):
    """A posture outside a joint's range of motion.

    Attributes
    ----------
    joint : str
        The joint (coordinate) name.
    value : float
        Its angle [rad].
    lower, upper : float
        The range of motion [rad].
    frame : int or None
        For a batch of postures, the first frame outside the range.
    time : float or None
        In a simulation, the time [s] at which the posture left the range.
    also : str
        The joint's other name (its model coordinate, or its orthosis joint), or ``""``.
    """

    def __init__(
        self, joint: str, value: float, lower: float, upper: float, *, frame: int | None = None,
        time: float | None = None, argument: str = "q", also: str = "",
    ):
        self.joint = joint
        self.value = float(value)
        self.lower = float(lower)
        self.upper = float(upper)
        self.frame = frame
        self.time = time
        self.also = also
        where = f" ({also})" if also else ""
        where += f" at frame {frame}" if frame is not None else ""
        when = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(
            f"{argument}: joint {joint!r}{where}{when} is {self.value:.6g} rad ({math.degrees(self.value):.4g}°), "
            f"outside its range of motion [{math.degrees(self.lower):.4g}°, {math.degrees(self.upper):.4g}°]"
        )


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


def _validate_params(p: OrthosisParams) -> None:
    if len(p.links) != 2:
        raise ValueError(f"an orthosis has two links (upper arm, forearm), got {len(p.links)}")
    if not (math.isfinite(p.gravity) and p.gravity >= 0):
        raise ValueError(f"gravity must be a finite non-negative number [m/s²], got {p.gravity}")
    for k, ln in enumerate(p.links):
        for attr in ("mass", "inertia", "length"):
            v = getattr(ln, attr)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"links[{k}].{attr} must be positive and finite, got {v}")
        for attr in ("com", "flexion", "extension"):
            v = getattr(ln, attr)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"links[{k}].{attr} must be non-negative and finite, got {v}")
        if ln.flexion + ln.extension <= 0:
            raise ValueError(f"links[{k}]: the range of motion is empty")
        if not ln.torque_limit > 0:
            raise ValueError(f"links[{k}].torque_limit must be positive (or inf), got {ln.torque_limit}")
    for attr in ("body", "joint"):
        names = [getattr(ln, attr) for ln in p.links]
        if len(set(names)) != len(names):
            raise ValueError(f"the links' {attr} names must differ, got {names}")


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
        raise ValueError(f"qd has {Qd.shape[0]} frames but q has {Q.shape[0]}")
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
    """

    def __init__(self, params: OrthosisParams, *, origin: Any = None):
        _validate_params(params)
        self.params = params
        self.origin = _readonly(np.zeros(3) if origin is None else origin)
        if self.origin.shape != (3,) or not np.all(np.isfinite(self.origin)):
            raise ValueError(f"origin must be 3 finite coordinates [m], got {origin!r}")
        up, fore = params.links
        eye = np.eye(3)

        def body(ln: OrthosisLink, parent: str, translation: np.ndarray) -> BodySpec:
            return BodySpec(
                name=ln.body, parent=parent, joint="revolute", coordinate=ln.joint, axis=_Z.copy(),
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
        self._ranges = _readonly([[-ln.extension, ln.flexion] for ln in params.links])
        self._limits = _readonly([ln.torque_limit for ln in params.links])

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path) -> Orthosis:
        """Read an orthosis file (format ``pmfc-orthosis``, ``data/orthoses/README.md``).

        Parameters
        ----------
        path : str or Path
            The JSON file.

        Returns
        -------
        Orthosis
        """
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
        return _readonly([0.0, -self.params.gravity, 0.0])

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
        if x is None:
            return np.zeros((T, 2))
        X, _ = as_frames(x, 2, name, self.coordinates)
        if X.shape[0] == 1 and T > 1:
            X = np.repeat(X, T, axis=0)
        if X.shape[0] != T:
            raise ValueError(f"{name} has {X.shape[0]} frames but q has {T}")
        return X

    # -- dynamics (Pinocchio) -------------------------------------------------------
    def _mass_and_effects(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``M(q)`` and ``V qd + G`` for one unchecked state (the simulation's hot path)."""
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
        return AttachedOrthosis(self, model, coordinates, max_axis_angle=max_axis_angle)

    def __repr__(self) -> str:
        return f"<pmfc.Orthosis {self.name!r}: joints {list(self.coordinates)}, bodies {list(self.bodies)}>"


class AttachedOrthosis:
    """An orthosis worn by a musculoskeletal model: the rigidly coupled system.

    Arm and orthosis share the joint angles of the coupled coordinates: the coupled
    dynamics are ``M = M_arm + P^T M_o P``, ``h = h_arm + P^T h_o`` with ``P`` picking the
    orthosis joints out of the model's coordinates (see the module docstring). Vectors
    of the model's size (``q``, joint torques) are in ``model.coordinates`` order;
    vectors of the orthosis' size (motor torques, tracking errors) in the orthosis'
    joint order, whose model names are :attr:`coordinates`. Made by
    :meth:`Orthosis.attach`.

    Parameters
    ----------
    orthosis : Orthosis
        The orthosis.
    model : Model
        The wearer's model.
    coordinates : sequence of str or None
        The model coordinate of each orthosis joint (shoulder, elbow); ``None`` for the
        model's two coordinates.
    max_axis_angle : float
        Largest allowed angle [rad] between a model joint axis and ``+z``.
    """

    def __init__(
        self, orthosis: Orthosis, model: Model, coordinates: Sequence[str] | None,
        *, max_axis_angle: float = math.radians(10.0),
    ):
        if coordinates is None:
            if model.n_coordinates != 2:
                raise ValueError(
                    f"model {model.name!r} has {model.n_coordinates} coordinates; name the two that the "
                    "orthosis' shoulder and elbow drive (coordinates=(shoulder, elbow))"
                )
            coordinates = model.coordinates
        coords = tuple(coordinates)
        if len(coords) != 2:
            raise ValueError(f"coordinates must name 2 model coordinates (shoulder, elbow), got {coords}")
        if coords[0] == coords[1]:
            raise ValueError(f"coordinates must differ, got {coords}")
        idx = np.array([model.coordinate_index(c) for c in coords])
        self.model = model
        self.coordinates: tuple[str, ...] = coords
        self.index = _readonly(idx, int)
        misalign = np.full(2, np.nan)
        origin = orthosis.origin
        g = orthosis.params.gravity
        if model.gravity is not None:
            gv = np.asarray(model.gravity, float)
            gn = float(np.linalg.norm(gv))
            if gn > 0 and (gv[1] >= 0 or np.hypot(gv[0], gv[2]) > 1e-9 * gn):
                raise ValueError(
                    f"model {model.name!r} has gravity {gv.tolist()} m/s²; the orthosis needs gravity along -y"
                )
            g = gn
        if model.has_dynamics:
            sk = model.skeleton
            pin.forwardKinematics(sk.model, sk.data, np.zeros(sk.model.nq))
            for k, c in enumerate(coords):
                b = next(b for b in sk.spec.bodies if b.coordinate == c)
                jid = sk.model.getJointId(b.name)
                axis = sk.data.oMi[jid].rotation @ (np.asarray(b.axis, float) / np.linalg.norm(b.axis))
                misalign[k] = math.acos(float(np.clip(axis @ _Z, -1.0, 1.0)))
                if misalign[k] > max_axis_angle:
                    raise ValueError(
                        f"coordinate {c!r} of model {model.name!r} turns about {np.round(axis, 4).tolist()} "
                        f"(world frame), {math.degrees(misalign[k]):.3g}° from the orthosis axis +z "
                        f"(max_axis_angle {math.degrees(max_axis_angle):.3g}°)"
                    )
                if k == 0:
                    origin = sk.data.oMi[jid].translation.copy()
        self.axis_misalignment = _readonly(misalign)
        self.orthosis = Orthosis(
            OrthosisParams(orthosis.params.name, orthosis.params.links, g, orthosis.params.description,
                           dict(orthosis.params.metadata)),
            origin=origin,
        )

    # -- order conversions ----------------------------------------------------------
    def to_orthosis(self, x: Any) -> np.ndarray:
        """Pick the orthosis joints out of a model-order vector.

        Parameters
        ----------
        x : array_like, shape (M,) or (T, M)
            A vector in ``model.coordinates`` order (angles [rad], torques [N·m], ...).

        Returns
        -------
        ndarray, shape (2,) or (T, 2)
            Its entries at :attr:`coordinates`, shoulder then elbow.
        """
        return np.asarray(x, float)[..., self.index]

    def to_model(self, y: Any) -> np.ndarray:
        """Spread an orthosis-order vector into the model's coordinates (zeros elsewhere).

        Parameters
        ----------
        y : array_like, shape (2,) or (T, 2)
            A vector in orthosis joint order (torques [N·m], ...).

        Returns
        -------
        ndarray, shape (M,) or (T, M)
            In ``model.coordinates`` order.
        """
        y = np.asarray(y, float)
        out = np.zeros(y.shape[:-1] + (self.model.n_coordinates,))
        out[..., self.index] = y
        return out

    def check_posture(self, q: Any, name: str = "q") -> tuple[np.ndarray, bool]:
        """Validate model postures against the model's and the orthosis' ranges.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], in ``model.coordinates`` order.
        name : str
            Name of the argument, for error messages.

        Returns
        -------
        Q : ndarray, shape (T, M)
            The posture(s) as floats.
        batch : bool
            Whether ``q`` was a batch.

        Raises
        ------
        RangeOfMotionError
            For an angle outside an orthosis joint's range.
        ValueError
            For an angle outside the model's ranges, a wrong shape or NaN.
        """
        Q, batch = self.model.check_posture(q, name)
        try:
            self.orthosis.check_posture(Q[:, self.index] if batch else Q[0, self.index], name)
        except RangeOfMotionError as e:
            model_name = self.coordinates[self.orthosis.coordinates.index(e.joint)]
            raise RangeOfMotionError(
                e.joint, e.value, e.lower, e.upper, frame=e.frame, argument=name,
                also=f"model coordinate {model_name!r}",
            ) from None
        return Q, batch

    # -- coupled dynamics -------------------------------------------------------------
    def _embed(self, Mo: np.ndarray) -> np.ndarray:
        n = self.model.n_coordinates
        out = np.zeros(Mo.shape[:-2] + (n, n))
        out[..., self.index[:, None], self.index[None, :]] = Mo
        return out

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Coupled mass matrix ``M_arm(q) + P^T M_o(q) P``.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], model order.

        Returns
        -------
        ndarray, shape (M, M) or (T, M, M)
            [kg·m²].
        """
        Q, batch = self.check_posture(q)
        sk = self.model.skeleton
        Ma = np.stack([sk.mass_matrix(x) for x in Q])
        out = Ma + self._embed(self.orthosis.mass_matrix(Q[:, self.index]))
        return out if batch else out[0]

    def nonlinear_effects(self, q: Any, qd: Any) -> np.ndarray:
        """Coupled Coriolis, centrifugal and gravity torques ``h_arm + P^T h_o``.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], model order.
        qd : array_like, shape like ``q``
            Velocities [rad/s].

        Returns
        -------
        ndarray, shape (M,) or (T, M)
            [N·m].
        """
        Q, batch = self.check_posture(q)
        Qd, _ = as_frames(qd, self.model.n_coordinates, "qd", self.model.coordinates)
        if Qd.shape[0] != Q.shape[0]:
            raise ValueError(f"qd has {Qd.shape[0]} frames but q has {Q.shape[0]}")
        sk = self.model.skeleton
        ha = np.stack([sk.nonlinear_effects(x, v) for x, v in zip(Q, Qd, strict=True)])
        out = ha + self.to_model(self.orthosis.nonlinear_effects(Q[:, self.index], Qd[:, self.index]))
        return out if batch else out[0]

    def gravity_torque(self, q: Any) -> np.ndarray:
        """Coupled gravity torques ``g_arm + P^T G_o``.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], model order.

        Returns
        -------
        ndarray, shape (M,) or (T, M)
            [N·m].
        """
        Q, batch = self.check_posture(q)
        sk = self.model.skeleton
        ga = np.stack([sk.gravity_torque(x) for x in Q])
        out = ga + self.to_model(self.orthosis.gravity_torque(Q[:, self.index]))
        return out if batch else out[0]

    def inverse_dynamics(self, q: Any, qd: Any = None, qdd: Any = None, hand_force: Any = None) -> np.ndarray:
        """Torque that makes the coupled arm + orthosis follow a motion.

        ``model.joint_torques(q, qd, qdd, hand_force) + P^T (M_o qdd + V_o qd + G_o)``:
        what muscles and motors together must supply.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], model order.
        qd : array_like, shape like ``q``, optional
            Velocities [rad/s]; zero by default.
        qdd : array_like, shape like ``q``, optional
            Accelerations [rad/s²]; zero by default.
        hand_force : array_like, shape (3,) or (T, 3), optional
            Force the environment applies at the model's hand point [N], world frame.

        Returns
        -------
        ndarray, shape (M,) or (T, M)
            [N·m], model order.
        """
        Q, batch = self.check_posture(q)
        tau_a = np.atleast_2d(self.model.joint_torques(Q, qd, qdd, hand_force))
        T = Q.shape[0]

        def pick(x: Any, name: str) -> np.ndarray | None:
            if x is None:
                return None
            X, _ = as_frames(x, self.model.n_coordinates, name, self.model.coordinates)
            return np.repeat(X, T, axis=0)[:, self.index] if X.shape[0] == 1 else X[:, self.index]

        tau_o = self.orthosis.inverse_dynamics(Q[:, self.index], pick(qd, "qd"), pick(qdd, "qdd"))
        out = tau_a + self.to_model(tau_o)
        return out if batch else out[0]

    def motor_torque(self, q: Any, qd: Any, qdd: Any, tau_assist: Any) -> np.ndarray:
        """Motor torque that delivers a plan's ``tau_assist`` while carrying the orthosis.

        ``tau_motor = tau_assist + M_o qdd + V_o qd + G_o`` at the orthosis joints. With it
        the coupled inverse dynamics balance: ``tau_human + P^T tau_motor`` equals
        :meth:`inverse_dynamics` when ``tau_human = model.joint_torques(...) - tau_assist``.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], model order.
        qd : array_like, shape like ``q``, or None
            Velocities [rad/s] (``None``: zero).
        qdd : array_like, shape like ``q``, or None
            Accelerations [rad/s²] (``None``: zero).
        tau_assist : array_like, shape (M,) or (T, M)
            Assist torque [N·m] in ``model.coordinates`` order (``pmfc.plan(...).tau_assist``);
            zero at coordinates the orthosis does not drive.

        Returns
        -------
        ndarray, shape (2,) or (T, 2)
            Motor torques [N·m], orthosis joint order (shoulder, elbow).

        Raises
        ------
        ValueError
            If ``tau_assist`` asks for torque at a coordinate the orthosis does not drive.
        """
        Q, batch = self.check_posture(q)
        T = Q.shape[0]
        n = self.model.n_coordinates
        A, _ = as_frames(tau_assist, n, "tau_assist", self.model.coordinates)
        if A.shape[0] == 1 and T > 1:
            A = np.repeat(A, T, axis=0)
        if A.shape[0] != T:
            raise ValueError(f"tau_assist has {A.shape[0]} frames but q has {T}")
        other = np.setdiff1d(np.arange(n), self.index)
        if other.size and np.any(np.abs(A[:, other]) > 1e-12):
            i = other[np.argmax(np.abs(A[:, other]).max(axis=0))]
            raise ValueError(
                f"tau_assist asks for torque at {self.model.coordinates[i]!r}, which the orthosis does not drive"
            )

        def pick(x: Any, name: str) -> np.ndarray | None:
            if x is None:
                return None
            X, _ = as_frames(x, n, name, self.model.coordinates)
            return np.repeat(X, T, axis=0)[:, self.index] if X.shape[0] == 1 else X[:, self.index]

        out = self.orthosis.motor_torque(Q[:, self.index], pick(qd, "qd"), pick(qdd, "qdd"), A[:, self.index])
        return out if batch else out[0]

    def human_torque(
        self, q: Any, qd: Any = None, qdd: Any = None, *, gain: Any = 1.0, hand_force: Any = None
    ) -> np.ndarray:
        """Torque the wearer's muscles must supply when the orthosis runs in a mode.

        Along an exactly tracked motion the PID terms of eq. 3 vanish and the orthosis
        applies ``k tau_o`` with ``tau_o = M_o qdd + V_o qd + G_o`` (its own inverse
        dynamics) and ``k`` the mode gain, so the muscles must make
        ``tau_human = model.joint_torques(q, qd, qdd, hand_force) + (1 - k) P^T tau_o``:
        in normal mode (``k = 1``) the orthosis carries exactly itself; assistive modes
        (``k > 1``) take ``(k - 1) tau_o`` off the wearer; resistive modes (``k < 1``)
        leave part of the orthosis' own weight and inertia to the wearer.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], model order.
        qd : array_like, shape like ``q``, optional
            Velocities [rad/s]; zero by default.
        qdd : array_like, shape like ``q``, optional
            Accelerations [rad/s²]; zero by default.
        gain : float or array_like, shape (T,)
            Mode gain ``k`` (dimensionless), one or one per frame.
        hand_force : array_like, shape (3,) or (T, 3), optional
            Force the environment applies at the model's hand point [N], world frame.

        Returns
        -------
        ndarray, shape (M,) or (T, M)
            [N·m], model order.
        """
        Q, batch = self.check_posture(q)
        tau_c = np.atleast_2d(self.inverse_dynamics(Q, qd, qdd, hand_force))
        tau_a = np.atleast_2d(self.model.joint_torques(Q, qd, qdd, hand_force))
        k = np.broadcast_to(np.asarray(gain, float), (Q.shape[0],))[:, None]
        # tau_c - tau_a = P^T tau_o
        out = tau_a + (1.0 - k) * (tau_c - tau_a)
        return out if batch else out[0]

    def __repr__(self) -> str:
        pairs = ", ".join(f"{o}={c}" for o, c in zip(self.orthosis.coordinates, self.coordinates, strict=True))
        return f"<pmfc.AttachedOrthosis {self.orthosis.name!r} on model {self.model.name!r}: {pairs}>"


# -- the file format --------------------------------------------------------------------
def orthosis_from_dict(doc: dict, path: str = "<dict>") -> Orthosis:
    """Build an :class:`Orthosis` from a parsed ``pmfc-orthosis`` document (validating it).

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
    r = _Reader(str(path))
    fmt = r.get(doc, "format", "", kind=str)
    if fmt != FORMAT:
        raise r.fail("format", f"expected {FORMAT!r}, got {fmt!r}")
    version = r.get(doc, "version", "", kind=int)
    if isinstance(version, bool) or version != VERSION:
        raise r.fail("version", f"this pmfc reads version {VERSION}, got {version!r}")
    name = r.get(doc, "name", "", kind=str)
    description = r.get(doc, "description", "", "", str)
    g = r.number(doc, "gravity", "", default=9.80665)
    if g < 0:
        raise r.fail("gravity", f"expected the magnitude of gravity (>= 0) [m/s²], acting along -y; got {g}")
    raw = r.get(doc, "links", "", kind=list)
    if len(raw) != 2:
        raise r.fail("links", f"expected 2 links (upper arm, forearm), got {len(raw)}")
    links = []
    for k, ln in enumerate(raw):
        w = f"links[{k}]"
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
        for key in ("flexion_deg", "extension_deg"):
            v = r.number(ln, key, w)
            if not 0 <= v <= 360:
                raise r.fail(f"{w}.{key}", f"expected an angle in [0, 360] degrees, got {v}")
            rom[key] = math.radians(v)
        if rom["flexion_deg"] + rom["extension_deg"] <= 0:
            raise r.fail(w, "the range of motion is empty (flexion_deg + extension_deg must be > 0)")
        limit = r.number(ln, "torque_limit", w, positive=True, default=None)
        links.append(OrthosisLink(
            body=body, joint=joint, com=com, flexion=rom["flexion_deg"], extension=rom["extension_deg"],
            torque_limit=math.inf if limit is None else limit, **vals,
        ))
    for key in ("body", "joint"):
        if getattr(links[0], key) == getattr(links[1], key):
            raise r.fail(f"links[1].{key}", f"must differ from links[0].{key} ({getattr(links[0], key)!r})")
    if links[0].body == "ground" or links[1].body == "ground":
        raise r.fail("links", "a body may not be called 'ground'")
    params = OrthosisParams(
        name=name, links=tuple(links), gravity=g, description=description,
        metadata=r.get(doc, "metadata", "", {}, dict),
    )
    try:
        return Orthosis(params)
    except ValueError as e:
        raise ModelFileError(str(path), "<orthosis>", str(e)) from e


def read_orthosis(path: str | Path) -> Orthosis:
    """Read an orthosis file (format ``pmfc-orthosis``, version 1).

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
        Naming the file and the field, for invalid JSON or any invalid field.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ModelFileError(str(p), "<json>", f"not valid JSON: {e}") from e
    return orthosis_from_dict(doc, str(p))


def _orthosis_files() -> dict[str, Path]:
    return {p.stem: p for p in sorted((data_dir() / "orthoses").glob("*.json"))}


def list_orthoses() -> list[str]:
    """Names of the bundled orthoses, for :func:`load_orthosis`."""
    return list(_orthosis_files())


def orthosis_path(name: str) -> Path:
    """Path of a bundled orthosis file.

    Parameters
    ----------
    name : str
        One of :func:`list_orthoses` (for example ``"odemis2018"``).

    Returns
    -------
    Path
        The orthosis' JSON file in ``data_dir() / "orthoses"``.

    Raises
    ------
    UnknownNameError
        For an unknown name, with the close matches.
    """
    files = _orthosis_files()
    if name not in files:
        raise UnknownNameError("orthosis", name, list(files))
    return files[name]


def load_orthosis(name: str) -> Orthosis:
    """Load a bundled orthosis by name.

    Parameters
    ----------
    name : str
        One of :func:`list_orthoses` (for example ``"odemis2018"``).

    Returns
    -------
    Orthosis
        A new orthosis (read from ``data_dir() / "orthoses" / (name + ".json")``).

    Raises
    ------
    UnknownNameError
        For an unknown name, with the close matches.
    """
    return read_orthosis(orthosis_path(name))


# -- control --------------------------------------------------------------------------
@dataclass(frozen=True)
class SinusoidalExercise:
    """A sinusoidal joint exercise: ``q_d(t) = center + amplitude sin(2 pi frequency t + phase)``.

    Attributes
    ----------
    center : ndarray, shape (J,)
        Mean angle of each joint [rad].
    amplitude : ndarray, shape (J,)
        Amplitude [rad].
    frequency : ndarray, shape (J,)
        Frequency [Hz].
    phase : ndarray, shape (J,)
        Phase at ``t = 0`` [rad].
    """

    center: Any
    amplitude: Any
    frequency: Any
    phase: Any = 0.0

    def __post_init__(self) -> None:
        c = np.atleast_1d(np.asarray(self.center, float))
        arrays = {"center": c}
        for name in ("amplitude", "frequency", "phase"):
            arrays[name] = np.broadcast_to(np.asarray(getattr(self, name), float), c.shape).copy()
        for name, a in arrays.items():
            if a.ndim != 1 or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite numbers, one per joint, got {a!r}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def __call__(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired angles, velocities and accelerations.

        Parameters
        ----------
        t : float or array_like, shape (T,)
            Time(s) [s].

        Returns
        -------
        q_d, qd_d, qdd_d : ndarray, shape (J,) or (T, J)
            [rad], [rad/s], [rad/s²].
        """
        tt = np.asarray(t, float)
        w = 2 * np.pi * self.frequency
        arg = np.multiply.outer(tt, w) + self.phase
        s, c = np.sin(arg), np.cos(arg)
        return self.center + self.amplitude * s, self.amplitude * w * c, -self.amplitude * w**2 * s


@dataclass(frozen=True)
class PIDGains:
    """Gains of the PID computed-torque controller (eq. 3), one per orthosis joint.

    With an exact model the controller makes each joint's error obey
    ``ë + kv ė + kp e + ki ∫e = 0`` (characteristic polynomial ``s³ + kv s² + kp s + ki``).

    Attributes
    ----------
    kp : ndarray, shape (J,)
        Proportional gain [1/s²].
    kv : ndarray, shape (J,)
        Derivative gain [1/s].
    ki : ndarray, shape (J,)
        Integral gain [1/s³].
    """

    kp: Any
    kv: Any
    ki: Any

    def __post_init__(self) -> None:
        kp = np.atleast_1d(np.asarray(self.kp, float))
        for name in ("kp", "kv", "ki"):
            a = np.broadcast_to(np.asarray(getattr(self, name), float), kp.shape).copy()
            if a.ndim != 1 or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"{name} must be finite non-negative gains, got {a!r}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        # Routh-Hurwitz for s^3 + kv s^2 + kp s + ki: kv, kp, ki > 0 and kv kp > ki (ki = 0: kv, kp > 0).
        if np.any(self.kv * self.kp <= self.ki) or np.any(self.kp <= 0) or np.any(self.kv <= 0):
            raise ValueError("unstable gains: need kp > 0, kv > 0 and kv * kp > ki (Routh-Hurwitz)")

    @classmethod
    def critically_damped(cls, bandwidth: float = DEFAULT_BANDWIDTH, n_joints: int = 2) -> PIDGains:
        """Gains that put a triple real pole at ``-bandwidth`` for every joint.

        ``(s + w)³ = s³ + 3w s² + 3w² s + w³``: ``kv = 3w``, ``kp = 3w²``, ``ki = w³``. The
        default ``w = 20 rad/s`` gives ``kp = 1200 s⁻²``, ``kv = 60 s⁻¹``, ``ki = 8000 s⁻³``:
        pmfc's choice, the paper tuned its gains by Ziegler-Nichols and gives no values.

        Why 20 rad/s: the controller's model is the orthosis alone, so on the coupled arm
        + orthosis its feedback acts through ``r = k eig(M_c^{-1} M_o)`` (on arm26 the
        eigenvalues are 0.47-0.60; ``k`` the mode gain, down to 0.5), and the error
        polynomial becomes ``s³ + r (kv s² + kp s + ki)``, stable (Routh) only while
        ``r kv kp > ki``, that is ``r > 1/9`` for a triple pole. The muscles' moment arms,
        which change with the posture under fixed forces, add a negative stiffness of a
        few N·m/rad at the elbow. At 10 rad/s that stiffness is comparable to
        ``r kp M_o`` and a resistive level-5 exercise on arm26 oscillates with a growing
        amplitude (measured); at 20 rad/s the tests' exercise (shoulder 15° ± 10°, elbow
        60° ± 30°, 0.25 Hz) is tracked in normal, assistive-5 and resistive-5 mode with an
        RMSE below 0.03°. The bandwidth stays well below what a 1 kHz servo loop allows.

        Parameters
        ----------
        bandwidth : float
            ``w`` [rad/s].
        n_joints : int
            Number of joints.

        Returns
        -------
        PIDGains
        """
        w = float(bandwidth)
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"bandwidth must be a positive number [rad/s], got {bandwidth}")
        ones = np.ones(n_joints)
        return cls(kp=3 * w**2 * ones, kv=3 * w * ones, ki=w**3 * ones)


def computed_torque(
    orthosis: Orthosis, q: Any, qd: Any, *, qdd_desired: Any, error: Any, error_rate: Any,
    error_integral: Any, gains: PIDGains,
) -> np.ndarray:
    """PID computed-torque control (the paper's eq. 3), before any mode gain.

    ``tau = M_o(q) (qdd_d + Kp e + Kv ed + Ki int e) + V_o(q, qd) qd + G_o(q)`` with
    ``e = q_d - q``, ``ed = qd_d - qd`` and ``int e`` the integral of ``e`` over time.

    Parameters
    ----------
    orthosis : Orthosis
        Whose model (``M_o``, ``V_o``, ``G_o``) the controller uses.
    q : array_like, shape (2,) or (T, 2)
        Measured joint angles [rad].
    qd : array_like, shape like ``q``
        Measured joint velocities [rad/s].
    qdd_desired : array_like, shape like ``q``
        Desired accelerations ``qdd_d`` [rad/s²].
    error : array_like, shape like ``q``
        ``e = q_d - q`` [rad].
    error_rate : array_like, shape like ``q``
        ``ed = qd_d - qd`` [rad/s].
    error_integral : array_like, shape like ``q``
        ``int e dt`` [rad·s].
    gains : PIDGains
        ``Kp`` [1/s²], ``Kv`` [1/s], ``Ki`` [1/s³].

    Returns
    -------
    ndarray, shape (2,) or (T, 2)
        Controller torque [N·m].
    """
    Q, batch = orthosis.check_posture(q)
    T = Q.shape[0]
    M = orthosis.mass_matrix(Q)
    h = orthosis.nonlinear_effects(Q, orthosis._frames(qd, T, "qd"))
    a = (
        orthosis._frames(qdd_desired, T, "qdd_desired") + gains.kp * orthosis._frames(error, T, "error")
        + gains.kv * orthosis._frames(error_rate, T, "error_rate")
        + gains.ki * orthosis._frames(error_integral, T, "error_integral")
    )
    out = np.einsum("tij,tj->ti", M, a) + h
    return out if batch else out[0]


@dataclass(frozen=True)
class Mode:
    """An operating mode of the orthosis: normal, or assistive/resistive at a level.

    The mode gain ``k`` scales the controller torque (``tau_motor = k tau``): 1 in
    normal mode, :data:`ASSISTIVE_GAINS` ``[level - 1]`` (> 1) in assistive mode,
    :data:`RESISTIVE_GAINS` ``[level - 1]`` (< 1) in resistive mode.

    Attributes
    ----------
    kind : str
        ``"normal"``, ``"assistive"`` or ``"resistive"``.
    level : int
        1 to 5 for assistive and resistive modes (5 the strongest); 0 for normal.
    """

    kind: str = "normal"
    level: int = 0

    def __post_init__(self) -> None:
        if self.kind == "normal":
            if self.level != 0:
                raise ValueError(f"normal mode has no level, got level {self.level}")
        elif self.kind in ("assistive", "resistive"):
            if isinstance(self.level, bool) or not isinstance(self.level, int | np.integer) \
                    or not 1 <= self.level <= 5:
                raise ValueError(f"{self.kind} mode needs a level 1..5, got {self.level!r}")
        else:
            raise ValueError(f"mode kind must be 'normal', 'assistive' or 'resistive', got {self.kind!r}")

    @classmethod
    def normal(cls) -> Mode:
        """Normal mode (gain 1)."""
        return cls("normal", 0)

    @classmethod
    def assistive(cls, level: int) -> Mode:
        """Assistive mode at a level.

        Parameters
        ----------
        level : int
            1 to 5.

        Returns
        -------
        Mode
        """
        return cls("assistive", level)

    @classmethod
    def resistive(cls, level: int) -> Mode:
        """Resistive mode at a level.

        Parameters
        ----------
        level : int
            1 to 5.

        Returns
        -------
        Mode
        """
        return cls("resistive", level)

    @property
    def gain(self) -> float:
        """The mode gain ``k`` (dimensionless)."""
        if self.kind == "assistive":
            return ASSISTIVE_GAINS[self.level - 1]
        if self.kind == "resistive":
            return RESISTIVE_GAINS[self.level - 1]
        return 1.0

    def __str__(self) -> str:
        return "normal" if self.kind == "normal" else f"{self.kind} {self.level} (gain {self.gain:g})"


def _schedule(modes: Any, duration: float) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Switch times (first 0) and gains from ``None`` or ``[(t, Mode or gain), ...]``."""
    if modes is None:
        return np.zeros(1), np.ones(1), ("normal",)
    times: list[float] = []
    gains: list[float] = []
    labels: list[str] = []
    for k, entry in enumerate(modes):
        try:
            t, m = entry
        except (TypeError, ValueError):
            raise ValueError(f"modes[{k}] must be a pair (time [s], Mode or gain), got {entry!r}") from None
        t = float(t)
        if isinstance(m, Mode):
            g, label = m.gain, str(m)
        elif isinstance(m, int | float) and not isinstance(m, bool):
            g, label = float(m), f"gain {float(m):g}"
        else:
            raise ValueError(f"modes[{k}]: expected a Mode or a gain, got {m!r}")
        if not (math.isfinite(g) and g >= 0):
            raise ValueError(f"modes[{k}]: the gain must be finite and >= 0, got {g}")
        if not (math.isfinite(t) and 0 <= t <= duration):
            raise ValueError(f"modes[{k}]: switch time {t} s is outside the simulation [0, {duration}] s")
        if times and t <= times[-1]:
            raise ValueError(f"modes[{k}]: switch times must increase, got {t} s after {times[-1]} s")
        times.append(t)
        gains.append(g)
        labels.append(label)
    if not times:
        return np.zeros(1), np.ones(1), ("normal",)
    if times[0] > 0:
        times.insert(0, 0.0)
        gains.insert(0, 1.0)
        labels.insert(0, "normal")
    return np.array(times), np.array(gains), tuple(labels)


# -- metrics --------------------------------------------------------------------------
@dataclass(frozen=True)
class TrackingMetrics:
    """Tracking metrics per joint (Ali & Tokhi): RMSE, maximum absolute error and torque.

    Attributes
    ----------
    coordinates : tuple of str
        Joint names, the order of the arrays.
    rmse : ndarray, shape (J,)
        ``sqrt(mean(e²))`` [rad].
    max_abs_error : ndarray, shape (J,)
        ``max |e|`` [rad] (Ali & Tokhi's MAE).
    max_abs_torque : ndarray, shape (J,)
        ``max |tau|`` [N·m] (MAT).
    n_frames : int
        Number of frames the metrics cover.
    """

    coordinates: tuple[str, ...]
    rmse: np.ndarray
    max_abs_error: np.ndarray
    max_abs_torque: np.ndarray
    n_frames: int

    def table(self) -> str:
        """The metrics as a text table (errors also in degrees)."""
        lines = [f"{'joint':<20} {'RMSE [rad]':>11} {'RMSE [°]':>9} {'MAE [rad]':>11} {'MAE [°]':>9} "
                 f"{'MAT [N·m]':>10}"]
        for i, c in enumerate(self.coordinates):
            lines.append(
                f"{c:<20} {self.rmse[i]:>11.4g} {math.degrees(self.rmse[i]):>9.4g} {self.max_abs_error[i]:>11.4g} "
                f"{math.degrees(self.max_abs_error[i]):>9.4g} {self.max_abs_torque[i]:>10.4g}"
            )
        return "\n".join(lines)


def tracking_metrics(error: Any, torque: Any, *, coordinates: Sequence[str] | None = None) -> TrackingMetrics:
    """RMSE, maximum absolute error and maximum absolute torque per joint (Ali & Tokhi).

    ``RMSE_i = sqrt(sum_t e_ti² / n)``, ``MAE_i = max_t |e_ti|``, ``MAT_i = max_t |tau_ti|``.

    Parameters
    ----------
    error : array_like, shape (T, J)
        Tracking errors ``q_d - q`` [rad].
    torque : array_like, shape (T, J)
        Joint torques [N·m] (for the orthosis: its motor torques).
    coordinates : sequence of str, optional
        Joint names; ``q0, q1, ...`` by default.

    Returns
    -------
    TrackingMetrics
    """
    E = np.asarray(error, float)
    Tq = np.asarray(torque, float)
    if E.ndim != 2 or E.shape[0] == 0:
        raise ValueError(f"error must have shape (T, J) with T >= 1, got {E.shape}")
    if Tq.shape != E.shape:
        raise ValueError(f"torque must have the shape of error {E.shape}, got {Tq.shape}")
    if not (np.all(np.isfinite(E)) and np.all(np.isfinite(Tq))):
        raise ValueError("error and torque must be finite")
    names = tuple(coordinates) if coordinates is not None else tuple(f"q{i}" for i in range(E.shape[1]))
    if len(names) != E.shape[1]:
        raise ValueError(f"coordinates has {len(names)} names for {E.shape[1]} joints")
    return TrackingMetrics(
        names, _readonly(np.sqrt(np.mean(E**2, axis=0))), _readonly(np.max(np.abs(E), axis=0)),
        _readonly(np.max(np.abs(Tq), axis=0)), int(E.shape[0]),
    )


# -- simulation -----------------------------------------------------------------------
def _time_grid(duration: float, dt: float) -> np.ndarray:
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number [s], got {duration}")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise ValueError(f"dt must be a positive number [s] no larger than duration, got {dt}")
    n = max(1, round(duration / dt))
    return np.linspace(0.0, duration, n + 1)


def _gain_at(times: np.ndarray, gains: np.ndarray, t: Any) -> Any:
    return gains[np.searchsorted(times, t, side="right") - 1]


def feedforward_muscle_forces(
    system: AttachedOrthosis, exercise: Callable[[Any], tuple[np.ndarray, np.ndarray, np.ndarray]], t: Any,
    *, modes: Any = None, hand_force: Any = None,
) -> np.ndarray:
    """Muscle forces of a wearer who does the exercise with the orthosis in its modes.

    At each time the wearer's joint torque is :meth:`AttachedOrthosis.human_torque` of
    the desired motion with the mode gain in force at that time (what the muscles must
    make for exact tracking), shared among the muscles by Crowninshield's criterion
    (:func:`pmfc.estimate`). Fed to :func:`simulate` on the same time grid, these forces
    and the orthosis' controller reproduce the exercise.

    Parameters
    ----------
    system : AttachedOrthosis
        The coupled system; the orthosis must drive every model coordinate.
    exercise : callable
        ``exercise(t) -> (q_d, qd_d, qdd_d)`` for the orthosis joints [rad, rad/s,
        rad/s²], for example a :class:`SinusoidalExercise`; accepts an array of times.
    t : array_like, shape (T,)
        Times [s] (for :func:`simulate`: ``result.t``, ``np.linspace(0, duration, n + 1)``).
    modes : sequence of (float, Mode or float), optional
        Mode schedule as in :func:`simulate`; normal mode throughout by default.
    hand_force : array_like, shape (3,), optional
        Constant force the environment applies at the model's hand point [N], world frame.

    Returns
    -------
    ndarray, shape (T, N)
        Muscle forces [N], ``model.muscles`` order.

    Raises
    ------
    InfeasibleTorqueError
        If the muscles cannot make the torque at some time.
    ValueError
        If the orthosis does not drive every model coordinate, or for invalid input.
    """
    from .estimation import estimate

    if system.model.n_coordinates != 2:
        raise ValueError("feedforward_muscle_forces needs an orthosis that drives every model coordinate")
    tt = np.atleast_1d(np.asarray(t, float))
    q_d, qd_d, qdd_d = (np.atleast_2d(x) for x in exercise(tt))
    times, gains, _ = _schedule(modes, float(tt.max()) if tt.size else 0.0)
    k = _gain_at(times, gains, tt)
    Q = system.to_model(q_d)  # every model coordinate is an orthosis joint
    tau_h = system.human_torque(Q, system.to_model(qd_d), system.to_model(qdd_d), gain=k, hand_force=hand_force)
    return np.array(estimate(system.model, Q, tau_h).forces)


@dataclass(frozen=True)
class SimulationResult:
    """A simulated exercise of the coupled arm + orthosis (arrays read-only).

    Attributes
    ----------
    t : ndarray, shape (T,)
        Output times [s].
    coordinates : tuple of str
        Model coordinates of the orthosis joints: the columns of the ``(T, J)`` arrays.
    model_coordinates : tuple of str
        The model's coordinates: the columns of ``q``, ``qd`` and ``muscle_torque``.
    muscles : tuple of str
        The columns of ``muscle_forces``.
    q, qd : ndarray, shape (T, M)
        Simulated angles [rad] and velocities [rad/s].
    q_desired, qd_desired, qdd_desired : ndarray, shape (T, J)
        The exercise [rad, rad/s, rad/s²].
    error, error_rate, error_integral : ndarray, shape (T, J)
        ``e = q_d - q`` [rad], ``ed`` [rad/s], ``int e dt`` [rad·s].
    gain : ndarray, shape (T,)
        Mode gain in force at each time.
    controller_torque : ndarray, shape (T, J)
        Eq. 3's ``tau`` before the mode gain [N·m].
    motor_torque : ndarray, shape (T, J)
        Torque the orthosis motors apply: ``gain * controller_torque``, clipped to the
        torque limits when ``limit_torque`` [N·m].
    saturated : ndarray of bool, shape (T, J)
        Where the clip was active.
    muscle_forces : ndarray, shape (T, N)
        The arm's muscle forces [N].
    muscle_torque : ndarray, shape (T, M)
        ``A(q) f`` [N·m]: the torque the wearer supplies.
    switch_times : tuple of float
        Times at which a mode starts [s] (the first is 0).
    modes : tuple of str
        The mode that starts at each switch time.
    gains : PIDGains
        The controller's gains.
    nfev : int
        Right-hand-side evaluations of the integrator.
    """

    t: np.ndarray
    coordinates: tuple[str, ...]
    model_coordinates: tuple[str, ...]
    muscles: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    q_desired: np.ndarray
    qd_desired: np.ndarray
    qdd_desired: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    error_integral: np.ndarray
    gain: np.ndarray
    controller_torque: np.ndarray
    motor_torque: np.ndarray
    saturated: np.ndarray
    muscle_forces: np.ndarray
    muscle_torque: np.ndarray
    switch_times: tuple[float, ...]
    modes: tuple[str, ...]
    gains: PIDGains
    nfev: int

    def window(self, start: float | None = None, end: float | None = None) -> np.ndarray:
        """Boolean mask of the frames with ``start <= t < end`` (the last frame counts when ``end`` is None).

        Parameters
        ----------
        start : float, optional
            Window start [s]; the beginning by default.
        end : float, optional
            Window end [s] (excluded); the end of the simulation (included) by default.

        Returns
        -------
        ndarray of bool, shape (T,)
        """
        mask = np.ones(self.t.shape, bool)
        if start is not None:
            mask &= self.t >= start
        if end is not None:
            mask &= self.t < end
        return mask

    def metrics(self, start: float | None = None, end: float | None = None) -> TrackingMetrics:
        """RMSE, maximum absolute error and maximum absolute motor torque per joint.

        Parameters
        ----------
        start : float, optional
            Window start [s]; the beginning by default.
        end : float, optional
            Window end [s] (excluded); the end by default.

        Returns
        -------
        TrackingMetrics
            Of ``error`` and ``motor_torque`` over the window.
        """
        m = self.window(start, end)
        if not m.any():
            raise ValueError(f"no frame in the window [{start}, {end}) s")
        return tracking_metrics(self.error[m], self.motor_torque[m], coordinates=self.coordinates)


def _muscle_source(system: AttachedOrthosis, muscle_forces: Any, grid: np.ndarray) -> Callable[..., np.ndarray]:
    N = system.model.n_muscles
    if muscle_forces is None:
        zero = np.zeros(N)
        return lambda t, q, qd: zero
    if callable(muscle_forces):
        def call(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            f = np.asarray(muscle_forces(t, q, qd), float)
            if f.shape != (N,) or not np.all(np.isfinite(f)):
                raise ValueError(f"muscle_forces(t, q, qd) must return {N} finite forces [N]; at t = {t:.6g} s got "
                                 f"shape {f.shape}")
            return f
        return call
    F = np.asarray(muscle_forces, float)
    if not np.all(np.isfinite(F)):
        raise ValueError("muscle_forces must be finite")
    if F.shape == (N,):
        return lambda t, q, qd: F
    if F.shape == (grid.size, N):
        n = grid.size - 1
        step = grid[-1] / n

        def table(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            s = min(max(t / step, 0.0), float(n))
            k = min(int(s), n - 1)
            w = s - k
            return (1.0 - w) * F[k] + w * F[k + 1]
        return table
    raise ValueError(
        f"muscle_forces must be None, a callable (t, q, qd) -> f, shape ({N},) or one row per output frame "
        f"({grid.size}, {N}); got shape {F.shape}"
    )


def simulate(
    system: AttachedOrthosis,
    exercise: Callable[[Any], tuple[np.ndarray, np.ndarray, np.ndarray]],
    *,
    duration: float,
    muscle_forces: Any = None,
    hand_force: Any = None,
    gains: PIDGains | None = None,
    modes: Any = None,
    q0: Any = None,
    qd0: Any = None,
    dt: float = 0.01,
    method: str = "RK45",
    rtol: float = 1e-7,
    atol: float = 1e-9,
    max_step: float | None = None,
    limit_torque: bool = True,
) -> SimulationResult:
    """Simulate the coupled arm + orthosis doing an exercise, the orthosis under eq. 3.

    The state is ``(q, qd, int e)``. Its derivative: the orthosis controller
    (:func:`computed_torque`) gives ``tau``, the motors apply
    ``tau_m = clip(k tau, -limit, limit)`` (``k`` the mode gain in force), and the
    coupled dynamics give
    ``qdd = (M_arm + P^T M_o P)^{-1} (A(q) f + J^T F_hand + P^T tau_m - h_arm - P^T h_o)``
    (Pinocchio CRBA and nonlinear effects of both models, rigid coupling). It is
    integrated by :func:`scipy.integrate.solve_ivp` (``method``, ``rtol``, ``atol``,
    ``max_step``), restarted at each mode switch so that no step straddles one.

    Parameters
    ----------
    system : AttachedOrthosis
        The arm (a model with dynamics) and the orthosis on it.
    exercise : callable
        ``exercise(t) -> (q_d, qd_d, qdd_d)`` for the orthosis joints [rad, rad/s,
        rad/s²], for example a :class:`SinusoidalExercise`.
    duration : float
        Simulated time [s].
    muscle_forces : None, array_like or callable
        The arm's muscle forces [N], ``model.muscles`` order: ``None`` (zero, a passive
        arm), a constant ``(N,)``, one row per output frame ``(T, N)`` (linear in time
        between frames), or a callable ``f(t, q, qd)`` with ``q, qd`` in model order.
    hand_force : array_like, shape (3,), optional
        Constant force the environment applies at the model's hand point [N], world
        frame (a 2 kg dumbbell: ``(0, -19.6, 0)``).
    gains : PIDGains, optional
        Controller gains; :meth:`PIDGains.critically_damped` (20 rad/s) by default.
    modes : sequence of (float, Mode or float), optional
        Mode schedule: ``[(0, Mode.normal()), (t1, Mode.assistive(3)), (t2, Mode.resistive(3))]``;
        each entry starts at its time [s] (increasing; normal mode before the first).
        Normal mode throughout by default.
    q0 : array_like, shape (M,), optional
        Initial posture [rad], model order; the exercise's at ``t = 0`` by default (and
        ``model.default_posture`` at coordinates the orthosis does not drive).
    qd0 : array_like, shape (M,), optional
        Initial velocities [rad/s]; the exercise's at ``t = 0`` by default (zero elsewhere).
    dt : float
        Output sample period [s], rounded so that a whole number of frames fits ``duration``.
    method : str
        :func:`scipy.integrate.solve_ivp` method (``"RK45"``, ``"DOP853"``, ``"Radau"``, ...).
    rtol : float
        Relative tolerance of the integrator (dimensionless).
    atol : float
        Absolute tolerance of the integrator (in the state's units: rad, rad/s, rad·s).
    max_step : float, optional
        Largest integrator step [s]; ``dt`` by default (so that per-frame muscle forces
        are followed).
    limit_torque : bool
        Clip the motor torques to the orthosis' :attr:`~Orthosis.torque_limits`.

    Returns
    -------
    SimulationResult
        Trajectories, errors, torques, muscle forces and metrics (``result.metrics()``).

    Raises
    ------
    RangeOfMotionError
        If the motion leaves a coordinate's range of motion (the intersection of the
        model's and, at the orthosis joints, the orthosis' ranges), naming the coordinate
        and the time; or if ``q0`` is outside the ranges.
    NoDynamicsError
        If the model has no dynamics.
    RuntimeError
        If the integrator fails.
    """
    from scipy.integrate import solve_ivp

    model = system.model
    sk = model.skeleton  # raises NoDynamicsError
    orth = system.orthosis
    M_, J = model.n_coordinates, 2
    idx = np.asarray(system.index)
    gains = gains if gains is not None else PIDGains.critically_damped(n_joints=J)
    if gains.kp.shape != (J,):
        raise ValueError(f"gains must have {J} entries per gain, got {gains.kp.shape[0]}")
    grid = _time_grid(float(duration), float(dt))
    times, mode_gains, labels = _schedule(modes, float(duration))
    forces = _muscle_source(system, muscle_forces, grid)
    F_hand = None
    if hand_force is not None:
        F_hand, _ = as_frames(hand_force, 3, "hand_force")
        if F_hand.shape[0] != 1:
            raise ValueError("hand_force must be one constant force, shape (3,)")
        F_hand = F_hand[0]
        if sk.hand_frame is None:
            raise ValueError(f"model {model.name!r} has no hand point, so hand_force cannot be applied")
    limits = np.asarray(orth.torque_limits) if limit_torque else np.full(J, np.inf)

    q_d0, v_d0, _ = (np.asarray(x, float) for x in exercise(0.0))
    if q_d0.shape != (J,):
        raise ValueError(f"exercise(t) must give {J} angles, got shape {q_d0.shape}")
    q_init = np.array(model.default_posture, float)
    q_init[idx] = q_d0
    v_init = np.zeros(M_)
    v_init[idx] = v_d0
    if q0 is not None:
        q_init, _ = as_frames(q0, M_, "q0", model.coordinates)
        q_init = q_init[0]
    if qd0 is not None:
        v_init, _ = as_frames(qd0, M_, "qd0", model.coordinates)
        v_init = v_init[0]
    system.check_posture(q_init, "q0")

    lo = np.array(model.ranges[:, 0], float)
    hi = np.array(model.ranges[:, 1], float)
    lo[idx] = np.maximum(lo[idx], orth.ranges[:, 0])
    hi[idx] = np.minimum(hi[idx], orth.ranges[:, 1])
    paths = model.paths

    def check(t: float, q: np.ndarray) -> None:
        out = (q < lo - 1e-9) | (q > hi + 1e-9)
        if out.any():
            i = int(np.argmax(out))
            also = ""
            if i in idx:
                also = f"orthosis joint {orth.coordinates[int(np.flatnonzero(idx == i)[0])]!r}"
            raise RangeOfMotionError(model.coordinates[i], q[i], lo[i], hi[i], time=t, argument="simulation",
                                     also=also)

    def control(t: float, q: np.ndarray, qd: np.ndarray, eps: np.ndarray, k: float) -> tuple[np.ndarray, ...]:
        qo, vo = q[idx], qd[idx]
        Mo, ho = orth._mass_and_effects(qo, vo)
        q_d, v_d, a_d = exercise(t)
        e, ed = q_d - qo, v_d - vo
        tau = Mo @ (a_d + gains.kp * e + gains.kv * ed + gains.ki * eps) + ho
        tau_m = np.clip(k * tau, -limits, limits)
        return Mo, ho, e, tau, tau_m

    def rhs_factory(k: float) -> Callable[[float, np.ndarray], np.ndarray]:
        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            q, qd, eps = y[:M_], y[M_:2 * M_], y[2 * M_:]
            check(t, q)
            Mo, ho, e, _, tau_m = control(t, q, qd, eps, k)
            Mc = sk.mass_matrix(q)
            hc = sk.nonlinear_effects(q, qd)
            Mc[np.ix_(idx, idx)] += Mo
            rhs_tau = -hc
            rhs_tau[idx] += tau_m - ho
            if muscle_forces is not None:
                rhs_tau += paths.moment_arms(q[None])[0] @ forces(t, q, qd)
            if F_hand is not None:
                rhs_tau += sk.hand_jacobian(q).T @ F_hand
            qdd = np.linalg.solve(Mc, rhs_tau)
            return np.concatenate([qd, qdd, e])
        return rhs

    bounds = np.append(times, float(duration))
    y = np.concatenate([q_init, v_init, np.zeros(J)])
    Y = np.empty((grid.size, y.size))
    filled = np.zeros(grid.size, bool)
    nfev = 0
    for s in range(times.size):
        a, b = float(bounds[s]), float(bounds[s + 1])
        if b <= a:
            continue
        sol = solve_ivp(
            rhs_factory(float(mode_gains[s])), (a, b), y, method=method, rtol=rtol, atol=atol,
            max_step=dt if max_step is None else max_step, dense_output=True,
        )
        if sol.status != 0:
            raise RuntimeError(f"the integrator failed between t = {a:.6g} and {b:.6g} s: {sol.message}")
        nfev += int(sol.nfev)
        pick = (grid >= a) & (grid <= b) & ~filled
        Y[pick] = sol.sol(grid[pick]).T
        filled |= pick
        y = sol.y[:, -1]
    assert filled.all()

    # Quantities at the output frames.
    Qs, Vs, Es = Y[:, :M_], Y[:, M_:2 * M_], Y[:, 2 * M_:]
    k_t = _gain_at(times, mode_gains, grid)
    qd_t, vd_t, ad_t = (np.atleast_2d(x) for x in exercise(grid))
    tau_c = np.empty((grid.size, J))
    tau_m = np.empty((grid.size, J))
    Fm = np.empty((grid.size, model.n_muscles))
    for n, t in enumerate(grid):
        _, _, _, tau_c[n], tau_m[n] = control(float(t), Qs[n], Vs[n], Es[n], float(k_t[n]))
        Fm[n] = forces(float(t), Qs[n], Vs[n])
    A = paths.moment_arms(Qs)
    err = qd_t - Qs[:, idx]
    return SimulationResult(
        t=_readonly(grid), coordinates=system.coordinates, model_coordinates=model.coordinates,
        muscles=model.muscles, q=_readonly(Qs), qd=_readonly(Vs), q_desired=_readonly(qd_t),
        qd_desired=_readonly(vd_t), qdd_desired=_readonly(ad_t), error=_readonly(err),
        error_rate=_readonly(vd_t - Vs[:, idx]), error_integral=_readonly(Es), gain=_readonly(k_t),
        controller_torque=_readonly(tau_c), motor_torque=_readonly(tau_m),
        saturated=_readonly(np.abs(k_t[:, None] * tau_c) > limits, bool), muscle_forces=_readonly(Fm),
        muscle_torque=_readonly(np.einsum("tij,tj->ti", A, Fm)), switch_times=tuple(float(x) for x in times),
        modes=labels, gains=gains, nfev=nfev,
    )

