"""The rigid-body skeleton of a model, built as a Pinocchio model.

A skeleton is a tree of bodies. Each body hangs from its parent (``"ground"`` or
another body) by a ``revolute`` joint driven by one model coordinate, or by a
``fixed`` joint. Its frame sits at the joint: ``placement`` is the pose of the body
frame in the parent's frame at ``q = 0`` (translation [m], rotation matrix), the
joint turns about ``axis`` (a unit vector in the body frame, right-handed), and the
inertial data are in the body frame (mass [kg], centre of mass [m], inertia tensor
about the centre of mass [kg·m²]). Markers are points fixed in bodies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

__all__ = ["BodySpec", "SkeletonSpec", "Skeleton"]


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
        The model coordinate that drives a revolute joint; ``None`` for a fixed one.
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
class SkeletonSpec:
    """Bodies (parents before children), markers and the hand point.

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
    """

    bodies: tuple[BodySpec, ...]
    markers: Mapping[str, tuple[str, np.ndarray]] = field(default_factory=dict)
    hand_body: str | None = None
    hand_point: np.ndarray | None = None  # (3,) [m] in hand_body's frame


class Skeleton:
    """A Pinocchio model of the skeleton with the model's coordinate order.

    Parameters
    ----------
    spec : SkeletonSpec
        The bodies, markers and hand point.
    coordinates : sequence of str
        The model's coordinates; each must drive exactly one revolute joint.
    gravity : array_like, shape (3,)
        Gravity in the world frame [m/s²].
    """

    def __init__(self, spec: SkeletonSpec, coordinates: Sequence[str], gravity: np.ndarray):
        self.spec = spec
        self.coordinates = tuple(coordinates)
        model = pin.Model()
        model.gravity = pin.Motion(np.asarray(gravity, float), np.zeros(3))
        where: dict[str, tuple[int, pin.SE3]] = {"ground": (0, pin.SE3.Identity())}
        q_of_coord: dict[str, int] = {}
        for b in spec.bodies:
            if b.parent not in where:
                raise ValueError(f"body {b.name!r}: parent {b.parent!r} is not defined before it")
            pj, p_T = where[b.parent]
            local = pin.SE3(np.asarray(b.rotation, float), np.asarray(b.translation, float))
            T = p_T * local
            inertia = pin.Inertia(float(b.mass), np.asarray(b.com, float), np.asarray(b.inertia))
            if b.joint == "revolute":
                if b.coordinate not in self.coordinates:
                    raise ValueError(f"body {b.name!r}: coordinate {b.coordinate!r} is not a model coordinate")
                if b.coordinate in q_of_coord:
                    raise ValueError(f"body {b.name!r}: coordinate {b.coordinate!r} already drives another joint")
                axis = np.asarray(b.axis, float)
                jid = model.addJoint(pj, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), T, b.name)
                model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
                q_of_coord[str(b.coordinate)] = jid
                where[b.name] = (jid, pin.SE3.Identity())
            elif b.joint == "fixed":
                model.appendBodyToJoint(pj, inertia, T)
                where[b.name] = (pj, T)
            else:
                raise ValueError(f"body {b.name!r}: joint type {b.joint!r} is not 'revolute' or 'fixed'")
            model.addFrame(pin.Frame(b.name, where[b.name][0], where[b.name][1], pin.FrameType.BODY))
        missing = [c for c in self.coordinates if c not in q_of_coord]
        if missing:
            raise ValueError(f"coordinates {missing} drive no joint of the skeleton")
        self._where = where
        self.model = model
        self.data = model.createData()
        # Pinocchio q index of each model coordinate.
        self._perm = np.array([model.joints[q_of_coord[c]].idx_q for c in self.coordinates])
        self.hand_frame: int | None = None
        if spec.hand_body is not None:
            jid, T = where[spec.hand_body]
            placement = T * pin.SE3(np.eye(3), np.asarray(spec.hand_point, float))
            self.hand_frame = model.addFrame(pin.Frame("hand", jid, placement, pin.FrameType.OP_FRAME))
            self.data = model.createData()

    @property
    def total_mass(self) -> float:
        """Total mass of the skeleton [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def _pin_vector(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nq)
        out[self._perm] = x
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
        qp, vp, ap = self._pin_vector(q), self._pin_vector(qd), self._pin_vector(qdd)
        tau = pin.rnea(self.model, self.data, qp, vp, ap).copy()
        if hand_force is not None:
            J = self.hand_jacobian_pin(qp)
            tau -= J.T @ hand_force
        return tau[self._perm]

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
        return Mp[np.ix_(self._perm, self._perm)]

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
        h = pin.nonLinearEffects(self.model, self.data, self._pin_vector(q), self._pin_vector(qd))
        return h[self._perm].copy()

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
        return g[self._perm].copy()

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
            raise ValueError("the skeleton has no hand point")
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
        return self.hand_jacobian_pin(self._pin_vector(q))[:, self._perm]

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
            raise ValueError("the skeleton has no hand point")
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
            jac[k] = lin[:, self._perm]
        return pos, jac
