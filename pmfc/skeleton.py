"""The rigid-body skeleton of a model, built as a Pinocchio model.

A skeleton is a tree of bodies. Each body hangs from its parent (``"ground"`` or
another body) by a ``revolute`` joint, or by a ``fixed`` joint. A revolute joint turns
by a model coordinate, or by a *dependent* coordinate: a named function of one model
coordinate (:class:`JointFunction`, in ``SkeletonSpec.couplings``), as OpenSim's
coordinate couplers, its non-linear joint functions and MuJoCo's joint equality
constraints make the shoulder girdle follow the elevation angle. Dynamics with
dependent coordinates are projected onto the model's coordinates with the chain rule
(``q_all = phi(q)``, ``C = dphi/dq``, ``tau = C^T tau_all``).

A body's frame sits at its joint: ``placement`` is the pose of the body frame in the
parent's frame at ``q = 0`` (translation [m], rotation matrix), the
joint turns about ``axis`` (a unit vector in the body frame, right-handed), and the
inertial data are in the body frame (mass [kg], centre of mass [m], inertia tensor
about the centre of mass [kg·m²]). Markers are points fixed in bodies.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import PmfcValueError
from .wrapping import BodyFrames

__all__ = ["BodySpec", "JointFunction", "SkeletonSpec", "Skeleton"]


@dataclass(frozen=True)
class BodySpec:
    """One body of a skeleton (see the module docstring for frames and units).

    Attributes
    ----------
    name : str
        Body name, by which children, markers and the hand point refer to it.
    parent : str
        ``"ground"`` or the name of a body listed before this one.
    joint : str
        ``"revolute"`` or ``"fixed"``.
    coordinate : str or None
        The coordinate that drives a revolute joint: a model coordinate or a dependent
        coordinate of ``SkeletonSpec.couplings``; ``None`` for a fixed one.
    axis : ndarray, shape (3,)
        Joint axis in the body frame, right-handed (normalised when the skeleton is
        built; unused for a fixed joint), dimensionless.
    translation : ndarray, shape (3,)
        Origin of the body frame in the parent's frame at ``q = 0`` [m].
    rotation : ndarray, shape (3, 3)
        Rotation matrix whose columns are the body-frame axes in the parent's frame at
        ``q = 0``, dimensionless.
    mass : float
        Mass [kg].
    com : ndarray, shape (3,)
        Centre of mass in the body frame [m].
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, in the body frame [kg·m²].
    """

    name: str
    parent: str
    joint: str  # "revolute" or "fixed"
    coordinate: str | None
    axis: np.ndarray  # (3,), body frame
    translation: np.ndarray  # (3,) [m], parent frame
    rotation: np.ndarray  # (3, 3), body-frame axes in the parent frame
    mass: float  # [kg]
    com: np.ndarray  # (3,) [m], body frame
    inertia: np.ndarray  # (3, 3) [kg m^2], about the centre of mass, body frame


@dataclass(frozen=True)
class JointFunction:
    """A dependent coordinate: a piecewise polynomial of one model coordinate.

    Piece ``k`` holds on ``breaks[k-1] <= x < breaks[k]`` (the first piece below
    ``breaks[0]``, the last from ``breaks[-1]`` up, as in
    :class:`~pmfc.paths.MusclePiecewise`) and is
    ``sum_d coefficients[k, d] * (x - origins[k])**d`` with ``x`` the model coordinate.
    A linear coupling is one piece; a cubic spline is one cubic per knot interval.

    Attributes
    ----------
    coordinate : str
        The model coordinate ``x`` it depends on.
    breaks : ndarray, shape (K,)
        Increasing break points [rad].
    origins : ndarray, shape (K + 1,)
        Expansion point of each piece [rad].
    coefficients : ndarray, shape (K + 1, D + 1)
        Polynomial coefficients of each piece, constant term first [rad / rad**d].
    """

    coordinate: str
    breaks: np.ndarray
    origins: np.ndarray
    coefficients: np.ndarray

    def __post_init__(self) -> None:
        b, o = np.asarray(self.breaks, float), np.asarray(self.origins, float)
        c = np.asarray(self.coefficients, float)
        if b.ndim != 1 or np.any(np.diff(b) <= 0):
            raise PmfcValueError(f"breaks must be increasing, got {b.tolist()}")
        if o.shape != (len(b) + 1,) or c.ndim != 2 or c.shape[0] != len(b) + 1 or c.shape[1] < 1:
            raise PmfcValueError(
                f"{len(b)} breaks need {len(b) + 1} origins and coefficient rows, got {o.shape} and {c.shape}"
            )
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(o)) and np.all(np.isfinite(c))):
            raise PmfcValueError("a joint function must have finite breaks, origins and coefficients")

    @classmethod
    def linear(cls, coordinate: str, slope: float, intercept: float = 0.0) -> JointFunction:
        """The function ``intercept + slope * x`` of model coordinate ``coordinate``."""
        return cls(coordinate, np.zeros(0), np.zeros(1), np.array([[float(intercept), float(slope)]]))

    def evaluate(self, x: Any, order: int = 0) -> np.ndarray:
        """The function (``order`` 0) or its first or second derivative at ``x`` [rad].

        Parameters
        ----------
        x : array_like
            Values of the model coordinate [rad].
        order : {0, 1, 2}
            Which derivative.

        Returns
        -------
        ndarray, shape like ``x``
            The value [rad] or derivative [rad/rad, rad/rad²].
        """
        x = np.asarray(x, float)
        k = np.searchsorted(np.asarray(self.breaks, float), x, side="right")
        c = np.asarray(self.coefficients, float)[k]  # (..., D + 1)
        u = x - np.asarray(self.origins, float)[k]
        out = np.zeros(u.shape)
        for d in range(c.shape[-1] - 1, order - 1, -1):  # Horner on the differentiated polynomial
            out = out * u + float(math.perm(d, order)) * c[..., d]  # d! / (d - order)!
        return out


@dataclass(frozen=True)
class SkeletonSpec:
    """Bodies (parents before children), markers, the hand point and dependent coordinates.

    Attributes
    ----------
    bodies : tuple of BodySpec
        The bodies, each listed after its parent.
    markers : mapping of str to (str, ndarray of shape (3,))
        Marker name to ``(body, point)``: a point fixed in that body, in its frame [m].
    hand_body : str or None
        The body that holds the hand point; ``None`` for a skeleton without one.
    hand_point : ndarray, shape (3,), or None
        The hand point in ``hand_body``'s frame [m], where hand forces apply.
    couplings : mapping of str to JointFunction
        Dependent coordinates by name: each drives one revolute joint and is a function
        of one model coordinate.
    """

    bodies: tuple[BodySpec, ...]
    markers: Mapping[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    hand_body: str | None = None
    hand_point: np.ndarray | None = None  # (3,) [m] in hand_body's frame
    couplings: Mapping[str, JointFunction] = field(default_factory=dict)


class Skeleton:
    """A Pinocchio model of the skeleton with the model's coordinate order.

    Parameters
    ----------
    spec : SkeletonSpec
        The bodies, markers and hand point.
    coordinates : sequence of str
        The model's coordinates; each drives at most one revolute joint directly and at
        least one directly or through the dependent coordinates of ``spec.couplings``.
    gravity : array_like, shape (3,)
        Gravity in the world frame [m/s²].
    """

    def __init__(self, spec: SkeletonSpec, coordinates: Sequence[str], gravity: np.ndarray):
        self.spec = spec
        self.coordinates = tuple(coordinates)
        model = pin.Model()
        model.gravity = pin.Motion(np.asarray(gravity, float), np.zeros(3))
        where: dict[str, tuple[int, pin.SE3]] = {"ground": (0, pin.SE3.Identity())}
        index = {c: i for i, c in enumerate(self.coordinates)}
        couplings = dict(spec.couplings)
        for d, f in couplings.items():
            if d in index:
                raise PmfcValueError(f"dependent coordinate {d!r} is also a model coordinate")
            if f.coordinate not in index:
                raise PmfcValueError(
                    f"dependent coordinate {d!r} is a function of {f.coordinate!r}, not a model coordinate"
                )
        driver: dict[str, str] = {}  # coordinate (model or dependent) -> body it drives
        joints: list[tuple[int, int, JointFunction | None]] = []  # (pin joint id, model coordinate, function)
        for b in spec.bodies:
            if b.parent not in where:
                raise PmfcValueError(f"body {b.name!r}: parent {b.parent!r} is not defined before it")
            pj, p_T = where[b.parent]
            local = pin.SE3(np.asarray(b.rotation, float), np.asarray(b.translation, float))
            T = p_T * local
            inertia = pin.Inertia(float(b.mass), np.asarray(b.com, float), np.asarray(b.inertia))
            if b.joint == "revolute":
                c = str(b.coordinate)
                if c not in index and c not in couplings:
                    raise PmfcValueError(
                        f"body {b.name!r}: coordinate {b.coordinate!r} is not a model coordinate "
                        "or a dependent coordinate of the skeleton's couplings"
                    )
                if c in driver:
                    raise PmfcValueError(f"body {b.name!r}: coordinate {c!r} already drives body {driver[c]!r}")
                driver[c] = b.name
                axis = np.asarray(b.axis, float)
                jid = model.addJoint(pj, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), T, b.name)
                model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
                if c in index:
                    joints.append((jid, index[c], None))
                else:
                    joints.append((jid, index[couplings[c].coordinate], couplings[c]))
                where[b.name] = (jid, pin.SE3.Identity())
            elif b.joint == "fixed":
                model.appendBodyToJoint(pj, inertia, T)
                where[b.name] = (pj, T)
            else:
                raise PmfcValueError(f"body {b.name!r}: joint type {b.joint!r} is not 'revolute' or 'fixed'")
            model.addFrame(pin.Frame(b.name, where[b.name][0], where[b.name][1], pin.FrameType.BODY))
        used = {k for _, k, _ in joints}
        missing = [c for c in self.coordinates if index[c] not in used]
        if missing:
            raise PmfcValueError(f"coordinates {missing} drive no joint of the skeleton")
        unused = sorted(d for d in couplings if d not in driver)
        if unused:
            raise PmfcValueError(f"dependent coordinates {unused} drive no joint of the skeleton")
        self._where = where
        self.model = model
        # Pinocchio's Data is a scratch buffer of every computation: one per thread, so that
        # threads (a sweep on a thread pool or dask's threaded workers) never share one.
        self._local = threading.local()
        # Pinocchio q index, model coordinate and function (None: identity) of each joint.
        self._jq = np.array([model.joints[j].idx_q for j, _, _ in joints], dtype=int)
        self._jk = np.array([k for _, k, _ in joints], dtype=int)
        self._jf = [f for _, _, f in joints]
        self.coupled = any(f is not None for f in self._jf)
        # Without couplings every coordinate drives one joint: a permutation.
        self._perm = np.zeros(len(self.coordinates), dtype=int)
        for jq, k, fn in zip(self._jq, self._jk, self._jf, strict=True):
            if fn is None:
                self._perm[k] = jq
        self.hand_frame: int | None = None
        if spec.hand_body is not None:
            jid, T = where[spec.hand_body]
            placement = T * pin.SE3(np.eye(3), np.asarray(spec.hand_point, float))
            self.hand_frame = model.addFrame(pin.Frame("hand", jid, placement, pin.FrameType.OP_FRAME))

    @property
    def data(self) -> Any:
        """The calling thread's ``pinocchio.Data`` of the skeleton's model (created on first use)."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self.model.createData()
        return data

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_local"]  # thread-local scratch: not pickled, made anew where unpickled
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._local = threading.local()

    @property
    def total_mass(self) -> float:
        """Total mass of the skeleton [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def _pin_vector(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio configuration of a posture (dependent coordinates from their functions)."""
        if not self.coupled:
            out = np.zeros(self.model.nq)
            out[self._perm] = x
            return out
        x = np.asarray(x, float)
        # The joint functions cost ~0.2 ms on upper_limb, and one state's dynamics ask for the
        # same posture several times: keep the last one (per thread, like the Data).
        last = getattr(self._local, "pin_vector", None)
        if last is not None and last[0].shape == x.shape and np.array_equal(last[0], x):
            return last[1].copy()
        out = self._pin_vectors(x[None])[0]
        self._local.pin_vector = (x.copy(), out.copy())
        return out

    def _pin_vectors(self, Q: np.ndarray) -> np.ndarray:
        """Pinocchio configurations (T, nq) of postures ``Q`` (T, M) [rad], the joint functions vectorised."""
        X = np.zeros((len(Q), self.model.nq))
        for jq, k, f in zip(self._jq, self._jk, self._jf, strict=True):
            X[:, jq] = Q[:, k] if f is None else f.evaluate(Q[:, k])
        return X

    def _coupling_matrices(self, Q: np.ndarray) -> np.ndarray:
        """:meth:`coupling_matrix` of postures ``Q`` (T, M) [rad] at once: (T, nv, M)."""
        C = np.zeros((len(Q), self.model.nv, len(self.coordinates)))
        for jq, k, f in zip(self._jq, self._jk, self._jf, strict=True):
            C[:, jq, k] = 1.0 if f is None else f.evaluate(Q[:, k], 1)
        return C

    def coupling_matrix(self, q: np.ndarray) -> np.ndarray:
        """``C = d q_all / d q`` for one posture: Pinocchio velocities per model coordinate speed.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.

        Returns
        -------
        ndarray, shape (nv, M)
            Column ``i`` holds the Pinocchio joint speeds [rad/s] that a unit speed of
            model coordinate ``i`` gives (one 1 per column without couplings).
        """
        return self._coupling_matrices(np.asarray(q, float)[None])[0]

    def _bias_acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``(d²phi/dq²) qd²``: the Pinocchio accelerations of the couplings at zero ``qdd``."""
        out = np.zeros(self.model.nv)
        for jq, k, f in zip(self._jq, self._jk, self._jf, strict=True):
            if f is not None:
                out[jq] = float(f.evaluate(q[k], 2)) * qd[k] ** 2
        return out

    def inverse_dynamics(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, hand_force: np.ndarray | None
    ) -> np.ndarray:
        """Joint torques for one frame, in model coordinate order.

        ``tau = M(q) qdd + C(q, qd) qd + g(q) - J_hand(q)^T F_hand`` (Pinocchio's RNEA
        with the skeleton's gravity): the torque the actuators must supply so that the
        skeleton follows ``q, qd, qdd`` while the environment applies the force
        ``F_hand`` at the hand point.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.
        qd : ndarray, shape (M,)
            Coordinate velocities [rad/s].
        qdd : ndarray, shape (M,)
            Coordinate accelerations [rad/s²].
        hand_force : ndarray, shape (3,), or None
            ``F_hand``, the force the environment applies at the hand point [N], world
            frame; ``None`` for none.

        Returns
        -------
        ndarray, shape (M,)
            Joint torques [N·m].

        Raises
        ------
        ValueError
            If ``hand_force`` is given and the skeleton has no hand point.
        """
        qp = self._pin_vector(q)
        if not self.coupled:
            vp, ap = self._pin_vector(qd), self._pin_vector(qdd)
        else:
            C = self.coupling_matrix(q)
            vp, ap = C @ qd, C @ qdd + self._bias_acceleration(q, qd)
        tau = pin.rnea(self.model, self.data, qp, vp, ap).copy()
        if hand_force is not None:
            J = self.hand_jacobian_pin(qp)
            tau -= J.T @ hand_force
        return tau[self._perm] if not self.coupled else C.T @ tau

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space mass matrix for one posture, in model coordinate order.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.

        Returns
        -------
        ndarray, shape (M, M)
            ``M(q)`` [kg·m²] (Pinocchio's CRBA), symmetric.
        """
        Mp = pin.crba(self.model, self.data, self._pin_vector(q))
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        if not self.coupled:
            return Mp[np.ix_(self._perm, self._perm)]
        C = self.coupling_matrix(q)
        return C.T @ Mp @ C

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques for one state, model coordinate order.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.
        qd : ndarray, shape (M,)
            Coordinate velocities [rad/s].

        Returns
        -------
        ndarray, shape (M,)
            ``C(q, qd) qd + g(q)`` [N·m] (Pinocchio's ``nonLinearEffects``).
        """
        if not self.coupled:
            h = pin.nonLinearEffects(self.model, self.data, self._pin_vector(q), self._pin_vector(qd))
            return h[self._perm].copy()
        C = self.coupling_matrix(q)
        h = pin.rnea(self.model, self.data, self._pin_vector(q), C @ qd, self._bias_acceleration(q, qd))
        return C.T @ h

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques for one posture, in model coordinate order.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.

        Returns
        -------
        ndarray, shape (M,)
            ``g(q)`` [N·m], the torque that holds the skeleton still against gravity.
        """
        g = pin.computeGeneralizedGravity(self.model, self.data, self._pin_vector(q))
        if not self.coupled:
            return g[self._perm].copy()
        return self.coupling_matrix(q).T @ g

    def hand_jacobian_pin(self, qp: np.ndarray) -> np.ndarray:
        """World-aligned linear Jacobian of the hand point, Pinocchio column order.

        Parameters
        ----------
        qp : ndarray, shape (nq,)
            Pinocchio configuration vector [rad] (``skeleton.model.nq`` entries, Pinocchio's
            joint order, not the model's coordinate order).

        Returns
        -------
        ndarray, shape (3, nv)
            ``dp/dv`` [m/rad] of the hand position ``p`` [m] in the world frame, one
            column per Pinocchio velocity.

        Raises
        ------
        ValueError
            If the skeleton has no hand point.
        """
        if self.hand_frame is None:
            raise PmfcValueError("the skeleton has no hand point")
        J = pin.computeFrameJacobian(
            self.model, self.data, qp, self.hand_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return J[:3]

    def hand_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear Jacobian of the hand point, world frame, in model coordinate order.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.

        Returns
        -------
        ndarray, shape (3, M)
            ``J[k, i] = dp_k/dq_i`` [m/rad] of the hand position ``p`` [m].

        Raises
        ------
        ValueError
            If the skeleton has no hand point.
        """
        J = self.hand_jacobian_pin(self._pin_vector(q))
        return J[:, self._perm] if not self.coupled else J @ self.coupling_matrix(q)

    def hand_position(self, q: np.ndarray) -> np.ndarray:
        """Hand point in the world frame.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.

        Returns
        -------
        ndarray, shape (3,)
            Hand position [m].

        Raises
        ------
        ValueError
            If the skeleton has no hand point.
        """
        if self.hand_frame is None:
            raise PmfcValueError("the skeleton has no hand point")
        qp = self._pin_vector(q)
        pin.framesForwardKinematics(self.model, self.data, qp)
        return self.data.oMf[self.hand_frame].translation.copy()

    def marker_position(self, name: str, q: np.ndarray) -> np.ndarray:
        """Marker position in the world frame.

        Parameters
        ----------
        name : str
            Marker name, a key of ``spec.markers``.
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.

        Returns
        -------
        ndarray, shape (3,)
            Marker position [m].

        Raises
        ------
        KeyError
            If there is no marker ``name``.
        """
        body, point = self.spec.markers[name]
        jid, T = self._where[body]
        pin.forwardKinematics(self.model, self.data, self._pin_vector(q))
        return (self.data.oMi[jid] * T).act(np.asarray(point, float))

    def body_names(self) -> tuple[str, ...]:
        """Names of the skeleton's bodies (``"ground"`` first), for points fixed in them."""
        return tuple(self._where)

    def point_kinematics(
        self, q: np.ndarray, bodies: Sequence[str], points: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """World positions of points fixed in bodies, and their Jacobians.

        Parameters
        ----------
        q : ndarray, shape (M,)
            Posture [rad], in model coordinate order.
        bodies : sequence of str
            The body each point is fixed in (``"ground"`` or a body name), length P.
        points : ndarray, shape (P, 3)
            The points in their bodies' frames [m].

        Returns
        -------
        positions : ndarray, shape (P, 3)
            World positions [m].
        jacobians : ndarray, shape (P, 3, M)
            ``d position / d q`` [m/rad], model coordinate order.

        Raises
        ------
        KeyError
            For an unknown body.
        """
        pin.computeJointJacobians(self.model, self.data, self._pin_vector(q))
        C = self.coupling_matrix(q) if self.coupled else None
        pos = np.empty((len(bodies), 3))
        jac = np.empty((len(bodies), 3, len(self.coordinates)))
        for k, (body, point) in enumerate(zip(bodies, np.asarray(points, float), strict=True)):
            jid, T = self._where[body]
            oMi = self.data.oMi[jid]
            p = (oMi * T).act(point)
            pos[k] = p
            # World-aligned joint Jacobian moved to the point: v_p = v_o + w x (p - o).
            Jj = pin.getJointJacobian(self.model, self.data, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            r = p - oMi.translation
            lin = Jj[:3] - np.cross(r[:, None], Jj[3:], axis=0)
            jac[k] = lin[:, self._perm] if C is None else lin @ C
        return pos, jac

    def body_frames(self, Q: np.ndarray, bodies: Sequence[str]) -> BodyFrames:
        """Poses of body frames and their Jacobians at a batch of postures.

        Parameters
        ----------
        Q : ndarray, shape (T, M)
            Postures [rad], in model coordinate order.
        bodies : sequence of str
            The bodies (``"ground"`` or body names), B of them.

        Returns
        -------
        BodyFrames
            Rotations (T, B, 3, 3), origins (T, B, 3) [m] and the world-frame Jacobians of
            the origins' velocities and of the bodies' angular velocities (T, B, 3, M)
            [m/rad, rad/rad], in model coordinate order (through the couplings).

        Raises
        ------
        KeyError
            For an unknown body.
        """
        Q = np.atleast_2d(np.asarray(Q, float))
        bodies = list(bodies)
        where = [self._where[b] for b in bodies]
        T, B = len(Q), len(bodies)
        nv = self.model.nv
        R, origin = np.empty((T, B, 3, 3)), np.empty((T, B, 3))
        joint_origin = np.zeros((T, B, 3))
        Jj = np.zeros((T, B, 6, nv))  # world-aligned joint Jacobians (zero for the world)
        # the joint configurations and couplings of all postures at once (the functions
        # are vectorised); Pinocchio per posture; the algebra on the Jacobians batched
        X = self._pin_vectors(Q)
        C = self._coupling_matrices(Q) if self.coupled else None
        ref = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        data, model = self.data, self.model
        for t in range(T):
            pin.computeJointJacobians(model, data, X[t])
            for k, (jid, Xb) in enumerate(where):
                oMi = data.oMi[jid]
                oMb = oMi * Xb
                R[t, k], origin[t, k] = oMb.rotation, oMb.translation
                if jid == 0:
                    continue  # welded to the world: no motion
                joint_origin[t, k] = oMi.translation
                Jj[t, k] = np.reshape(pin.getJointJacobian(model, data, jid, ref), (6, -1))
        r = origin - joint_origin
        Jl = Jj[:, :, :3] - np.cross(r[:, :, :, None], Jj[:, :, 3:], axis=2)
        if C is None:
            lin, ang = Jl[..., self._perm], Jj[:, :, 3:, self._perm]
        else:
            lin, ang = Jl @ C[:, None], Jj[:, :, 3:] @ C[:, None]
        return BodyFrames({b: k for k, b in enumerate(bodies)}, R, origin, lin, ang)
