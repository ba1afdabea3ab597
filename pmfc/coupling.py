"""An orthosis worn by a musculoskeletal model: the rigidly coupled arm + orthosis.

:class:`AttachedOrthosis` (made by :meth:`pmfc.orthosis.Orthosis.attach`) identifies the
orthosis joints with model coordinates (arm26: ``r_shoulder_elev``, ``r_elbow_flex``)
and couples them rigidly, the stiff limit of the paper's spring-damper: they share the
joint angles, ``M = M_arm + P^T M_o P``, ``h = h_arm + P^T h_o`` (``P`` picks the
orthosis joints out of the model's coordinates), driven by the muscles ``A(q) f``, the
motors and the hand load. It gives the coupled inverse dynamics, the motor torque for a
plan's ``tau_assist`` (:meth:`~AttachedOrthosis.motor_torque`), the wearer's torque in a
mode (:meth:`~AttachedOrthosis.human_torque`) and the motors as a device for
:func:`pmfc.plan` (:meth:`~AttachedOrthosis.torque_set`).

:class:`SpringDamper` is the paper's flexible coupling ("body spring damper block"):
arm and orthosis keep separate joint angles, joined per coupled joint by a torsional
spring and damper; :func:`pmfc.simulation.simulate` takes it as ``coupling=``.

The method: ``docs/orthosis.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ._common import readonly
from .device import TorqueSet
from .errors import PmfcTypeError, PmfcValueError, RangeOfMotionError
from .model import Model, as_frames, broadcast_frames
from .orthosis import Z_AXIS, Orthosis

__all__ = ["AttachedOrthosis", "SpringDamper", "WornExoskeleton"]


def _wearer_gravity(model: Model, default: float, what: str) -> float:
    """The magnitude [m/s²] of the wearer's gravity (``default`` for a model without), which must point along -y."""
    if model.gravity is None:
        return float(default)
    gv = np.asarray(model.gravity, float)
    gn = float(np.linalg.norm(gv))
    if gn > 0 and (gv[1] >= 0 or np.hypot(gv[0], gv[2]) > 1e-9 * gn):
        raise PmfcValueError(f"model {model.name!r} has gravity {gv.tolist()} m/s²; the {what} needs gravity along -y")
    return gn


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
        if not isinstance(orthosis, Orthosis):
            hint = f"; load a bundled one with pmfc.load_orthosis({orthosis!r})" if isinstance(orthosis, str) else ""
            raise PmfcTypeError(f"orthosis must be a pmfc.Orthosis, got {type(orthosis).__name__} "
                                f"{orthosis!r:.60}{hint}")
        if orthosis.kinematics != "planar":
            raise PmfcValueError(
                f"orthosis {orthosis.name!r} is a {orthosis.n_joints}-joint DH chain; the rigid coupling joint to "
                "coordinate is for a planar two-link orthosis (a DH exoskeleton's joints are not a model's "
                "coordinates: simulate it alone with pmfc.simulation.simulate_joints)"
            )
        if not isinstance(model, Model):
            hint = (f"; load a bundled model first: orthosis.attach(pmfc.load_model({model!r}))"
                    if isinstance(model, str) else
                    "; an AttachedOrthosis is already attached: pass its model (worn.model)"
                    if isinstance(model, AttachedOrthosis) else "")
            raise PmfcTypeError(f"attach takes the wearer's model, a pmfc.Model, got {type(model).__name__} "
                                f"{model!r:.60}{hint}")
        if isinstance(max_axis_angle, (bool, np.bool_)) or not isinstance(
                max_axis_angle, (int, float, np.integer, np.floating)):
            raise PmfcTypeError(f"max_axis_angle must be an angle [rad] (a number), got "
                                f"{type(max_axis_angle).__name__} {max_axis_angle!r:.60}")
        if not (math.isfinite(max_axis_angle) and 0 <= max_axis_angle <= math.pi):
            raise PmfcValueError(f"max_axis_angle must be an angle in [0, pi] [rad] (the angle between two axes), "
                                 f"got {max_axis_angle}")
        if isinstance(coordinates, (str, bytes)):
            raise PmfcTypeError(f"coordinates must name 2 model coordinates (shoulder, elbow), got the string "
                                f"{coordinates!r}")
        if coordinates is None:
            if model.n_coordinates != 2:
                raise PmfcValueError(
                    f"model {model.name!r} has {model.n_coordinates} coordinates; name the two that the "
                    "orthosis' shoulder and elbow drive (coordinates=(shoulder, elbow))"
                )
            coordinates = model.coordinates
        try:
            coords = tuple(coordinates)
        except TypeError:
            raise PmfcTypeError(f"coordinates must name 2 model coordinates (shoulder, elbow), got "
                                f"{type(coordinates).__name__} {coordinates!r:.60}") from None
        if len(coords) != 2:
            raise PmfcValueError(f"coordinates must name 2 model coordinates (shoulder, elbow), got {coords}")
        if coords[0] == coords[1]:
            raise PmfcValueError(f"coordinates must differ, got {coords}")
        idx = np.array([model.coordinate_index(c) for c in coords])
        self.model = model
        self.coordinates: tuple[str, ...] = coords
        self.index = readonly(idx, int)
        misalign = np.full(2, np.nan)
        origin = orthosis.origin
        g = _wearer_gravity(model, orthosis.params.gravity, "orthosis")
        if model.has_dynamics:
            sk = model.skeleton
            pin.forwardKinematics(sk.model, sk.data, np.zeros(sk.model.nq))
            for k, c in enumerate(coords):
                b = next(b for b in sk.spec.bodies if b.coordinate == c)
                jid = sk.model.getJointId(b.name)
                axis = sk.data.oMi[jid].rotation @ (np.asarray(b.axis, float) / np.linalg.norm(b.axis))
                misalign[k] = math.acos(float(np.clip(axis @ Z_AXIS, -1.0, 1.0)))
                if misalign[k] > max_axis_angle:
                    raise PmfcValueError(
                        f"coordinate {c!r} of model {model.name!r} turns about {np.round(axis, 4).tolist()} "
                        f"(world frame), {math.degrees(misalign[k]):.3g}° from the orthosis axis +z "
                        f"(max_axis_angle {math.degrees(max_axis_angle):.3g}°)"
                    )
                if k == 0:
                    origin = sk.data.oMi[jid].translation.copy()
        self.axis_misalignment = readonly(misalign)
        self.orthosis = Orthosis(replace(orthosis.params, gravity=g, metadata=dict(orthosis.params.metadata)),
                                 origin=origin)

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

    def _frames(self, x: Any, T: int, name: str) -> np.ndarray:
        """A model-order vector (or ``None``: zeros) as ``(T, M)`` frames."""
        return broadcast_frames(x, T, self.model.n_coordinates, name, self.model.coordinates)

    def _pick(self, x: Any, T: int, name: str) -> np.ndarray:
        """The orthosis joints of a model-order vector, as ``(T, 2)`` frames."""
        return self._frames(x, T, name)[:, self.index]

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

    def _coupled(self, q: Any, arm: Any, orthosis: Any, embed: Any) -> np.ndarray:
        """``arm(q) + embed(orthosis(q at the orthosis joints))`` per posture."""
        Q, batch = self.check_posture(q)
        out = np.stack([arm(x) for x in Q]) + embed(orthosis(Q[:, self.index]))
        return out if batch else out[0]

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
        return self._coupled(q, self.model.skeleton.mass_matrix, self.orthosis.mass_matrix, self._embed)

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
            raise PmfcValueError(f"qd has {Qd.shape[0]} frames but q has {Q.shape[0]}")
        sk = self.model.skeleton
        ha = np.stack([sk.nonlinear_effects(x, v) for x, v in zip(Q, Qd, strict=True)])
        out = ha + self.to_model(self.orthosis.nonlinear_effects(Q[:, self.index], Qd[:, self.index]))
        return out if batch else out[0]

    def gravity_torque(self, q: Any) -> np.ndarray:
        """Coupled gravity torques ``g_arm + P^T G_o`` [N·m]: what holds arm and orthosis still.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Posture(s) [rad], model order; the result has the same shape.
        """
        return self._coupled(q, self.model.skeleton.gravity_torque, self.orthosis.gravity_torque, self.to_model)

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
        tau_o = self.orthosis.inverse_dynamics(Q[:, self.index], self._pick(qd, T, "qd"), self._pick(qdd, T, "qdd"))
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
        A = self._frames(tau_assist, T, "tau_assist")
        other = np.setdiff1d(np.arange(n), self.index)
        if other.size and np.any(np.abs(A[:, other]) > 1e-12):
            i = other[np.argmax(np.abs(A[:, other]).max(axis=0))]
            raise PmfcValueError(
                f"tau_assist asks for torque at {self.model.coordinates[i]!r}, which the orthosis does not drive"
            )
        out = self.orthosis.motor_torque(Q[:, self.index], self._pick(qd, T, "qd"), self._pick(qdd, T, "qdd"),
                                         A[:, self.index])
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
        try:
            if isinstance(gain, (str, bytes)):
                raise TypeError
            k = np.broadcast_to(np.asarray(gain, float), (Q.shape[0],))[:, None]
        except (TypeError, ValueError):
            raise PmfcValueError(f"gain must be a number or one per frame, shape ({Q.shape[0]},); got "
                                 f"{gain!r:.60}") from None
        if not np.all(np.isfinite(k)):
            raise PmfcValueError(f"gain must be finite, got {gain!r:.60}")
        # tau_c - tau_a = P^T tau_o
        out = tau_a + (1.0 - k) * (tau_c - tau_a)
        return out if batch else out[0]

    # -- the motors as a device for pmfc.plan ------------------------------------------
    def torque_set(self, model: Model, q: Any) -> TorqueSet:
        """The assist torques the motors can deliver at a static posture (``pmfc.plan(..., device=self)``).

        Holding still, a motor that applies ``tau_motor`` to its joint carries the
        orthosis' own weight ``G_o(q)`` and delivers the rest to the wearer:
        ``tau_assist = tau_motor - G_o(q)``. With ``|tau_motor| <= limit``, the assist
        torque at each orthosis joint lies in ``[-limit - G_o, limit - G_o]``; the model's
        other coordinates get none. Along a motion the motors also carry
        ``M_o qdd + V_o qd``, which a plan (it knows no velocities) cannot see:
        :func:`pmfc.check` simulates and reports where that leaves the limits.

        Parameters
        ----------
        model : Model
            The wearer's model; it must be the one the orthosis is attached to (same
            coordinates).
        q : array_like, shape (M,)
            The posture [rad], model order, inside both models' ranges.

        Returns
        -------
        TorqueSet
            ``E`` [-] the selection of the driven coordinates (one unit column per motor,
            shoulder then elbow), bounds [N·m] on ``tau_assist`` at those coordinates
            (infinite for a joint without a torque limit), actuators ``motor_<joint>``,
            and notes with the limit and the gravity shift.

        Raises
        ------
        ValueError
            For another model, or a posture outside the ranges.
        """
        if not isinstance(model, Model):
            raise PmfcTypeError(f"model must be a pmfc.Model (the one the orthosis is attached to), got "
                                f"{type(model).__name__} {model!r:.60}")
        if tuple(model.coordinates) != tuple(self.model.coordinates):
            raise PmfcValueError(
                f"this orthosis is attached to model {self.model.name!r} (coordinates {list(self.model.coordinates)}); "
                f"got model {model.name!r} with {list(model.coordinates)}"
            )
        Q, batch = self.check_posture(q)
        if batch:
            raise PmfcValueError("torque_set takes one posture, shape (M,)")
        g_o = self.orthosis.gravity_torque(Q[0, self.index])
        limit = np.asarray(self.orthosis.torque_limits, float)
        E = self.to_model(np.eye(2)).T  # (M, 2): unit columns at the driven coordinates
        lower, upper = -limit - g_o, limit - g_o
        names = tuple(f"motor_{j}" for j in self.orthosis.coordinates)
        notes = tuple(
            f"{a}: |tau_motor| <= {lim:.4g} N·m, of which the orthosis' weight takes G_o = {g:.4g} N·m: "
            f"{lo:.4g} <= tau_assist[{c}] <= {hi:.4g} N·m"
            for a, lim, g, lo, hi, c in zip(names, limit, g_o, lower, upper, self.coordinates, strict=True)
        )
        return TorqueSet(E, lower, upper, names, notes)

    def __repr__(self) -> str:
        pairs = ", ".join(f"{o}={c}" for o, c in zip(self.orthosis.coordinates, self.coordinates, strict=True))
        return f"<pmfc.AttachedOrthosis {self.orthosis.name!r} on model {self.model.name!r}: {pairs}>"



@dataclass(frozen=True, eq=False)
class SpringDamper:
    """A spring-damper between the arm's and the orthosis' joint angles (the paper's "body spring damper").

    The paper: "Orthosis is connected [to the] human arm musculoskeletal model with body
    spring damper block in Simulink ... to connect human arm model and orthosis in a
    flexible manner to simulate a real connection"; it gives no constants ("determined
    based on simulation studies"). pmfc models it per coupled joint as a torsional
    spring and damper between the two joint angles (not a Cartesian cuff: the paper's
    orthosis links are as long as the arm's, so equal angles mean coincident links):
    the torque on the arm is

    ``tau_c = k (q_o - q_a) + c (qd_o - qd_a)``

    and ``-tau_c`` acts on the orthosis. The rigid coupling of :class:`AttachedOrthosis`
    is its stiff limit (``k -> inf``); under a steady torque ``tau`` between the two the
    joints deflect by ``tau / k`` (:meth:`static_deflection`).

    Parameters
    ----------
    k : float or array_like, shape (2,)
        Stiffness per coupled joint (shoulder, elbow) (> 0) [N·m/rad].
    c : float or array_like, shape (2,)
        Damping per coupled joint (>= 0) [N·m·s/rad].

    Raises
    ------
    PmfcTypeError
        If ``k`` or ``c`` is not numbers.
    PmfcValueError
        For a wrong shape, a non-finite value, ``k <= 0`` or ``c < 0``.

    Examples
    --------
    >>> from pmfc.coupling import SpringDamper
    >>> sd = SpringDamper(k=200.0, c=5.0)
    >>> sd.torque([0.1, 0.2], [0.0, 0.0], [0.12, 0.2], [0.0, 1.0])
    array([4., 5.])
    >>> sd.static_deflection([2.0, 1.0])
    array([0.01 , 0.005])
    """

    k: Any
    c: Any = 0.0

    def __post_init__(self) -> None:
        for name, unit, positive in (("k", "N·m/rad", True), ("c", "N·m·s/rad", False)):
            x = getattr(self, name)
            if isinstance(x, (str, bytes, bool, np.bool_)) or x is None:
                raise PmfcTypeError(f"{name} must be a number or one per coupled joint [{unit}], got "
                                    f"{type(x).__name__} {x!r:.60}")
            try:
                a = np.asarray(x, float)
            except (TypeError, ValueError):
                raise PmfcTypeError(f"{name} must be a number or one per coupled joint [{unit}], got "
                                    f"{type(x).__name__} {x!r:.60}") from None
            if a.ndim == 0:
                a = np.full(2, float(a))
            if a.shape != (2,):
                raise PmfcValueError(f"{name} must be one number or 2 (shoulder, elbow) [{unit}], got shape {a.shape}")
            bad = ~np.isfinite(a) | ((a <= 0) if positive else (a < 0))
            if bad.any():
                raise PmfcValueError(f"{name} must be finite and {'> 0' if positive else '>= 0'} [{unit}], "
                                     f"got {a.tolist()}")
            object.__setattr__(self, name, readonly(a))

    def torque(self, q_arm: Any, qd_arm: Any, q_orthosis: Any, qd_orthosis: Any) -> np.ndarray:
        """The coupling torque on the arm, ``k (q_o - q_a) + c (qd_o - qd_a)`` [N·m] (the orthosis gets minus it).

        Parameters
        ----------
        q_arm : array_like, shape (..., 2)
            The arm's angles at the coupled joints [rad], orthosis joint order.
        qd_arm : array_like, shape (..., 2)
            Their velocities [rad/s].
        q_orthosis : array_like, shape (..., 2)
            The orthosis' joint angles [rad].
        qd_orthosis : array_like, shape (..., 2)
            Their velocities [rad/s].

        Returns
        -------
        ndarray, shape (..., 2)
            [N·m], the arguments broadcast together.

        Raises
        ------
        PmfcValueError
            For a last axis other than 2 or a non-finite value.
        PmfcTypeError
            For something that is not numbers.
        """
        vals = []
        for name, x in (("q_arm", q_arm), ("qd_arm", qd_arm), ("q_orthosis", q_orthosis),
                        ("qd_orthosis", qd_orthosis)):
            if x is None or isinstance(x, (str, bytes)):
                raise PmfcTypeError(f"{name} must be angles or rates (2 numbers, shoulder and elbow), got "
                                    f"{type(x).__name__} {x!r:.40}")
            try:
                a = np.asarray(x, float)
            except (TypeError, ValueError):
                raise PmfcTypeError(f"{name} must be numbers (2 on the last axis, shoulder and elbow), got "
                                    f"{type(x).__name__}") from None
            if a.ndim == 0 or a.shape[-1] != 2 or not np.all(np.isfinite(a)):
                raise PmfcValueError(f"{name} must be finite with 2 entries (shoulder, elbow) on its last axis, "
                                     f"got shape {a.shape}")
            vals.append(a)
        qa, va, qo, vo = vals
        return self.k * (qo - qa) + self.c * (vo - va)

    def static_deflection(self, torque: Any) -> np.ndarray:
        """The steady deflection ``q_o - q_a = tau / k`` under a torque ``tau`` on the orthosis side [rad].

        Parameters
        ----------
        torque : array_like, shape (..., 2)
            The torque the spring carries [N·m] (applied to the orthosis, reacted by the arm).

        Returns
        -------
        ndarray, shape (..., 2)
            [rad].

        Raises
        ------
        PmfcValueError
            For a last axis other than 2 or a non-finite value.
        """
        try:
            tau = np.asarray(torque, float)
        except (TypeError, ValueError):
            raise PmfcTypeError(f"torque must be numbers [N·m], got {type(torque).__name__} {torque!r:.60}") from None
        if tau.ndim == 0 or tau.shape[-1] != 2 or not np.all(np.isfinite(tau)):
            raise PmfcValueError(f"torque must be finite with 2 entries (shoulder, elbow) on its last axis [N·m], "
                                 f"got shape {tau.shape}")
        return tau / self.k



# -- a DH exoskeleton worn by a 3-D model (orientation matching) ----------------------------
class WornExoskeleton:
    r"""A shoulder–elbow exoskeleton (a DH chain) worn by a 3-D musculoskeletal model.

    The exoskeleton's joints are not the model's coordinates, so they are not shared as
    in :class:`AttachedOrthosis`: its angles are a *function* of the model's posture,
    ``q_e = phi(q)``, computed from the two models' kinematics. The exoskeleton's first
    three joints form a shoulder (consecutive axes perpendicular, all through one point)
    and its fourth an elbow; its upper-arm link is strapped to the model's upper arm
    (``segments[0]``, MoBL's ``humerus_r``) and its forearm link to the forearm
    (``segments[1]``, ``ulna_r``). At the model's ``reference`` posture (its default, the
    arm hanging with the elbow straight) the exoskeleton is at ``q_e = 0``. At a posture
    ``q``:

    * the shoulder angles make the exoskeleton's upper arm turn as the model's does from
      the reference, ``R_3(q_e) R_3(0)^T = R_h(q) R_h(q_ref)^T`` (world frame; ``R_h``
      includes the shoulder girdle's rotation): the rotation's decomposition about the
      exoskeleton's three shoulder axes at ``q_e = 0`` (Davenport angles, intrinsic),
      exact wherever the middle angle is not ±90°;
    * the elbow angle is the twist, about the exoskeleton's elbow axis, of the forearm's
      rotation relative to the upper arm (both as at the reference). The model's elbow
      axis may differ from the exoskeleton's by a few degrees (MoBL's carrying angle),
      so only this component is matched.

    By virtual work the exoskeleton's joint torques ``tau_e`` act on the model as
    ``J(q)^T tau_e`` with ``J = d phi / d q`` (exact, from the segments' angular
    velocities: :meth:`jacobian`). The cuffs are idealised: they pass the torques of the matched
    rotations and take up the rest (the glenohumeral centre's translation with the
    shoulder girdle, the elbow axes' misalignment) without force.

    Parameters
    ----------
    orthosis : Orthosis
        A 4-joint DH exoskeleton (``pmfc.load_orthosis("alitokhi4")``).
    model : Model
        The wearer's model, with dynamics (a skeleton).
    segments : (str, str), optional
        The model's upper-arm and forearm bodies; by default the bodies whose names
        contain ``"humerus"`` and ``"ulna"``.
    reference : array_like, shape (M,), optional
        The model posture at which the exoskeleton is at zero [rad];
        ``model.default_posture`` by default.

    Attributes
    ----------
    orthosis : Orthosis
        The exoskeleton (with the model's gravity).
    model : Model
    segments : tuple of str
    reference : ndarray, shape (M,)
    driven : tuple of str
        The model coordinates the exoskeleton's angles depend on (those that move either
        segment), in model order.
    """

    def __init__(self, orthosis: Orthosis, model: Model, *, segments: Sequence[str] | None = None,
                 reference: Any = None):
        if not isinstance(orthosis, Orthosis):
            raise PmfcTypeError(f"orthosis must be a pmfc.Orthosis, got {type(orthosis).__name__} {orthosis!r:.60}")
        if not isinstance(model, Model):
            hint = f"; load it first: pmfc.load_model({model!r})" if isinstance(model, str) else ""
            raise PmfcTypeError(f"model must be a pmfc.Model, got {type(model).__name__} {model!r:.60}{hint}")
        if orthosis.kinematics != "dh" or orthosis.n_joints != 4:
            raise PmfcValueError(f"a worn exoskeleton is a 4-joint DH chain (3 shoulder joints and an elbow); "
                                 f"{orthosis.name!r} has {orthosis.n_joints} {orthosis.kinematics} joints")
        sk = model.skeleton  # raises NoDynamicsError
        F0 = orthosis.forward_kinematics(np.zeros(4))
        axes = np.stack([F0[k, :3, 2] for k in range(4)])
        centre = F0[0, :3, 3]
        for k in range(3):
            # each shoulder axis passes through the centre: its frame origin lies on it
            off = F0[k, :3, 3] - centre
            if np.linalg.norm(off - (off @ axes[k]) * axes[k]) > 1e-9:
                raise PmfcValueError(f"{orthosis.name!r}: shoulder axes must meet at one point (axis {k + 1} misses "
                                     f"joint 1's origin by {np.linalg.norm(off):.3g} m)")
        if max(abs(axes[0] @ axes[1]), abs(axes[1] @ axes[2]), abs(axes[0] @ axes[2])) > 1e-9:
            raise PmfcValueError(f"{orthosis.name!r}: the three shoulder axes must be mutually perpendicular at q = 0")
        names = [b.name for b in sk.spec.bodies]
        if segments is None:
            found = []
            for key in ("humerus", "ulna"):
                hits = [n for n in names if key in n.lower()]
                if len(hits) != 1:
                    raise PmfcValueError(f"model {model.name!r}: cannot tell its {key} body ({hits or 'none'}); "
                                         f"name the upper-arm and forearm bodies: segments=(upper, fore)")
                found.append(hits[0])
            segments = found
        try:
            if isinstance(segments, (str, bytes)):
                raise TypeError
            segments = tuple(segments)
        except TypeError:
            raise PmfcValueError(f"segments must name the model's upper-arm and forearm bodies, got "
                                 f"{segments!r:.80}") from None
        if len(segments) != 2 or segments[0] == segments[1]:
            raise PmfcValueError(f"segments must name two different bodies, the model's upper arm and its forearm, "
                                 f"got {segments!r:.80}")
        from .errors import UnknownNameError

        for s in segments:
            if s not in names:
                raise UnknownNameError("body", s, names)
        self.orthosis = orthosis.with_gravity(_wearer_gravity(model, orthosis.params.gravity, "exoskeleton"))
        self.model = model
        self.segments: tuple[str, ...] = tuple(segments)
        if reference is None:
            reference = model.default_posture
        Qr, batch = model.check_posture(reference, "reference")
        if batch:
            raise PmfcValueError(f"reference must be one posture, shape ({model.n_coordinates},), got "
                                 f"{Qr.shape[0]} frames")
        self.reference = readonly(Qr[0])
        self._fids = [sk.model.getFrameId(s) for s in self.segments]
        self._axes = axes
        # B^T dR B = Rx(q1) Ry(q2) Rz(q3 * sign) with B = [a0, a1, sign a2] a rotation
        self._sign3 = 1.0 if np.linalg.det(axes[:3].T) > 0 else -1.0
        self._B = np.column_stack([axes[0], axes[1], self._sign3 * axes[2]])
        Rh0, Rf0 = self._rotations(self.reference)
        self._Rh0, self._Rrel0 = Rh0, Rh0.T @ Rf0
        # The coordinates on the chain from the ground to the forearm (a dependent one counts as its driver).
        by_name = {b.name: b for b in sk.spec.bodies}
        couplings = dict(sk.spec.couplings)
        moves = np.zeros(model.n_coordinates, bool)
        b = by_name[self.segments[1]]
        chain = {b.name}
        while True:
            if b.joint == "revolute" and b.coordinate is not None:
                c = couplings[b.coordinate].coordinate if b.coordinate in couplings else b.coordinate
                moves[model.coordinate_index(c)] = True
            if b.parent == "ground":
                break
            b = by_name[b.parent]
            chain.add(b.name)
        if self.segments[0] not in chain:
            raise PmfcValueError(f"segments: {self.segments[0]!r} is not on the chain from the ground to "
                                 f"{self.segments[1]!r}; give the upper arm, then the forearm below it")
        # an elbow between them: a revolute joint on the chain below the upper arm
        b, elbow = by_name[self.segments[1]], False
        while b.name != self.segments[0]:
            elbow = elbow or (b.joint == "revolute")
            b = by_name[b.parent]
        if not elbow:
            raise PmfcValueError(f"segments: no joint between {self.segments[0]!r} and {self.segments[1]!r} (no "
                                 "elbow): give the upper arm and the forearm")
        self._moves = moves
        self.driven: tuple[str, ...] = tuple(c for c, m in zip(model.coordinates, moves, strict=True) if m)

    # -- the correspondence ---------------------------------------------------------
    def _rotations(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sk = self.model.skeleton
        pin.framesForwardKinematics(sk.model, sk.data, sk._pin_vector(np.asarray(q, float)))
        return sk.data.oMf[self._fids[0]].rotation.copy(), sk.data.oMf[self._fids[1]].rotation.copy()

    def _angles(self, q: np.ndarray) -> np.ndarray:
        """``phi(q)``, unchecked (any posture the kinematics take)."""
        Rh, Rf = self._rotations(q)
        return self._angles_from(Rh, Rf)

    def _angles_from(self, Rh: np.ndarray, Rf: np.ndarray) -> np.ndarray:
        # shoulder: B^T (Rh Rh0^T) B = Rx(a) Ry(b) Rz(c), the intrinsic x-y-z angles about the exoskeleton's axes
        R = self._B.T @ (Rh @ self._Rh0.T) @ self._B
        a = math.atan2(-R[1, 2], R[2, 2])
        b = math.atan2(R[0, 2], math.hypot(R[1, 2], R[2, 2]))
        c = math.atan2(-R[0, 1], R[0, 0])
        # elbow: the twist about a3 of W, the forearm's rotation relative to the upper arm as at the
        # reference: tan(twist / 2) = (vee(W - W^T) . a3) / (1 + tr W)
        W = self._W(Rh, Rf)
        s = np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
        twist = 2.0 * math.atan2(float(s @ self._axes[3]), 1.0 + float(np.trace(W)))
        return np.array([a, b, self._sign3 * c, twist])

    def _W(self, Rh: np.ndarray, Rf: np.ndarray) -> np.ndarray:
        return self._Rh0 @ (Rh.T @ Rf) @ self._Rrel0.T @ self._Rh0.T

    def _jacobian(self, q: np.ndarray) -> np.ndarray:
        """``d phi / d q`` at a posture, unchecked, from the segments' angular-velocity Jacobians.

        Shoulder: the exoskeleton's upper arm turns with the model's, ``A_e(q_e) qd_e[:3] =
        omega_h = J_h qd`` (``A_e``: its shoulder axes at ``q_e``, world frame). Elbow: the
        twist angle's rate is ``g . omega_W`` with ``omega_W = R_h0 R_h^T (omega_f - omega_h)``
        the rate of ``W`` and, for ``W``'s quaternion ``(w, v)``,
        ``g = (w² a + w v × a + (v·a) v) / (w² + (v·a)²)``.
        """
        sk = self.model.skeleton
        x = sk._pin_vector(np.asarray(q, float))
        pin.computeJointJacobians(sk.model, sk.data, x)
        pin.updateFramePlacements(sk.model, sk.data)
        rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        C = sk._coupling_matrices(np.asarray(q, float)[None])[0] if sk.coupled else None
        Jw = []
        for fid in self._fids:
            Jp = pin.getFrameJacobian(sk.model, sk.data, fid, rf)[3:6]  # (3, nv) angular
            Jw.append(Jp @ C if C is not None else Jp[:, sk._perm])
        Rh, Rf = sk.data.oMf[self._fids[0]].rotation, sk.data.oMf[self._fids[1]].rotation
        qe = self._angles_from(Rh, Rf)
        F = self.orthosis.forward_kinematics_unchecked(qe)
        A = np.column_stack([F[k, :3, 2] for k in range(3)])
        J = np.zeros((4, self.model.n_coordinates))
        J[:3] = np.linalg.solve(A, Jw[0])
        W = self._W(Rh, Rf)
        from scipy.spatial.transform import Rotation

        vx, vy, vz, w = Rotation.from_matrix(W).as_quat()
        v, a = np.array([vx, vy, vz]), self._axes[3]
        va = float(v @ a)
        g = (w * w * a + w * np.cross(v, a) + va * v) / (w * w + va * va)
        J[3] = g @ (self._Rh0 @ Rh.T @ (Jw[1] - Jw[0]))
        return J
    def exoskeleton_angles(self, q: Any, *, check: bool = True) -> np.ndarray:
        """The exoskeleton's joint angles ``phi(q)`` at model posture(s) ``q``.

        Parameters
        ----------
        q : array_like, shape (M,) or (T, M)
            Model posture(s) [rad], model order.
        check : bool
            Raise where an angle is outside the exoskeleton's range of motion.

        Returns
        -------
        ndarray, shape (4,) or (T, 4)
            [rad], the exoskeleton's joint order.

        Raises
        ------
        RangeOfMotionError
            With ``check``, naming the exoskeleton joint, and the frame of a batch.
        """
        if not isinstance(check, (bool, np.bool_)):
            raise PmfcTypeError(f"check must be True or False, got {type(check).__name__} {check!r:.40}")
        Q, batch = self.model.check_posture(q)
        out = np.stack([self._angles(x) for x in Q])
        if check:
            try:
                self.orthosis.check_posture(out if batch else out[0], "the exoskeleton's angles phi(q)")
            except RangeOfMotionError as e:
                raise RangeOfMotionError(e.joint, e.value, e.lower, e.upper, frame=e.frame,
                                         argument="the exoskeleton's angles at model posture q",
                                         also=f"exoskeleton {self.orthosis.name!r}") from None
        return out if batch else out[0]

    def jacobian(self, q: Any) -> np.ndarray:
        """``J = d phi / d q`` at one model posture (from Pinocchio's frame Jacobians; see :meth:`_jacobian`).

        Parameters
        ----------
        q : array_like, shape (M,)
            Model posture [rad].

        Returns
        -------
        ndarray, shape (4, M)
            [rad/rad]; columns of coordinates that move neither segment are zero.
        """
        Q, batch = self.model.check_posture(q)
        if batch:
            raise PmfcValueError("jacobian takes one posture, shape (M,)")
        return self._jacobian(Q[0])

    # -- the motors as a device for pmfc.plan ------------------------------------------
    def torque_set(self, model: Model, q: Any) -> TorqueSet:
        """The assist torques the exoskeleton's motors can deliver at a static posture.

        Holding still, the motors carry the exoskeleton's own weight ``G_e(q_e)`` and pass
        the rest to the wearer: ``tau_motor = tau_e + G_e``, ``lower <= tau_motor <= upper``
        (:attr:`Orthosis.torque_bounds`), and the model gets ``J(q)^T tau_e``.

        Parameters
        ----------
        model : Model
            The wearer's model (the one worn; same coordinates).
        q : array_like, shape (M,)
            The posture [rad], model order; the exoskeleton's angles there must be in range.

        Returns
        -------
        TorqueSet
            ``E = J(q)^T`` [rad/rad] (one column per motor), bounds [N·m] on ``tau_e``
            (infinite for a motor without bounds), actuators ``motor_<joint>``, notes.
        """
        if not isinstance(model, Model):
            raise PmfcTypeError(f"model must be a pmfc.Model (the one wearing the exoskeleton), got "
                                f"{type(model).__name__} {model!r:.60}")
        if tuple(model.coordinates) != tuple(self.model.coordinates):
            raise PmfcValueError(f"this exoskeleton is worn by model {self.model.name!r} (coordinates "
                                 f"{list(self.model.coordinates)}); got model {model.name!r}")
        qe = self.exoskeleton_angles(q)
        if qe.ndim != 1:
            raise PmfcValueError("torque_set takes one posture, shape (M,)")
        J = self.jacobian(q)
        g = self.orthosis.gravity_torque(qe)
        b = np.asarray(self.orthosis.torque_bounds, float)
        lower, upper = b[:, 0] - g, b[:, 1] - g
        names = tuple(f"motor_{j}" for j in self.orthosis.coordinates)
        notes = tuple(
            f"{a}: {lo0:.4g} <= tau_motor <= {hi0:.4g} N·m, of which the exoskeleton's weight takes {gi:.4g} N·m "
            f"(q_e = {math.degrees(x):.4g}°)"
            for a, (lo0, hi0), gi, x in zip(names, b, g, qe, strict=True)
        )
        return TorqueSet(J.T.copy(), lower, upper, names, notes)

    def model_torque(self, q: Any, tau_exoskeleton: Any) -> np.ndarray:
        """What exoskeleton joint torques do to the model: ``J(q)^T tau_e`` [N·m], model order.

        Parameters
        ----------
        q : array_like, shape (M,)
            Model posture [rad].
        tau_exoskeleton : array_like, shape (4,)
            Torques at the exoskeleton's joints [N·m] (a plan's ``device_forces``).

        Returns
        -------
        ndarray, shape (M,)
        """
        try:
            if isinstance(tau_exoskeleton, (str, bytes, dict)):
                raise TypeError
            t = np.asarray(tau_exoskeleton, float)
        except (TypeError, ValueError):
            t = np.full(0, np.nan)
        if t.shape != (4,) or not np.all(np.isfinite(t)):
            raise PmfcValueError(f"tau_exoskeleton must be 4 finite torques [N·m], got {tau_exoskeleton!r:.80}")
        Q, batch = self.model.check_posture(q)
        if batch:
            raise PmfcValueError("model_torque takes one posture, shape (M,)")
        return self._jacobian(Q[0]).T @ t

    def __repr__(self) -> str:
        return (f"<pmfc.WornExoskeleton {self.orthosis.name!r} on model {self.model.name!r}: segments "
                f"{list(self.segments)}, drives {list(self.driven)}>")
