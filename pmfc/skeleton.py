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
    """One body of a skeleton (see the module docstring for frames and units)."""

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
    """Bodies (parents before children), markers and the hand point."""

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
                axis = np.asarray(b.axis, float)
                jid = model.addJoint(pj, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), T, b.name)
                model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
                q_of_coord[b.coordinate] = jid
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
        """Joint torques [N·m] for one frame, in model coordinate order.

        ``tau = M(q) qdd + C(q, qd) qd + g(q) - J_hand(q)^T F_hand``: the torque the
        actuators must supply so that the skeleton follows ``q, qd, qdd`` while the
        environment applies the force ``F_hand`` [N, world frame] at the hand point.
        """
        qp, vp, ap = self._pin_vector(q), self._pin_vector(qd), self._pin_vector(qdd)
        tau = pin.rnea(self.model, self.data, qp, vp, ap).copy()
        if hand_force is not None:
            J = self.hand_jacobian_pin(qp)
            tau -= J.T @ hand_force
        return tau[self._perm]

    def hand_jacobian_pin(self, qp: np.ndarray) -> np.ndarray:
        """World-aligned linear Jacobian of the hand point, Pinocchio column order."""
        if self.hand_frame is None:
            raise ValueError("the skeleton has no hand point")
        J = pin.computeFrameJacobian(
            self.model, self.data, qp, self.hand_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return J[:3]

    def hand_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear Jacobian of the hand point [m/rad], shape (3, M), world frame."""
        return self.hand_jacobian_pin(self._pin_vector(q))[:, self._perm]

    def hand_position(self, q: np.ndarray) -> np.ndarray:
        """Hand point in the world frame [m], shape (3,)."""
        if self.hand_frame is None:
            raise ValueError("the skeleton has no hand point")
        qp = self._pin_vector(q)
        pin.framesForwardKinematics(self.model, self.data, qp)
        return self.data.oMf[self.hand_frame].translation.copy()

    def marker_position(self, name: str, q: np.ndarray) -> np.ndarray:
        """Marker position in the world frame [m], shape (3,)."""
        body, point = self.spec.markers[name]
        jid, T = self._where[body]
        pin.forwardKinematics(self.model, self.data, self._pin_vector(q))
        return (self.data.oMi[jid] * T).act(np.asarray(point, float))
