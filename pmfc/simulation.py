"""Simulation of the coupled arm + orthosis under the PID computed-torque controller.

:func:`simulate` integrates the coupled system (:class:`pmfc.coupling.AttachedOrthosis`)
with the orthosis under eq. 3 (:func:`pmfc.control.computed_torque`) in its modes, and
the environment acting by a hand force and/or an external joint torque; the motors may
add a feedforward torque to the controller's (what :func:`pmfc.check` uses to deliver a
plan's assist). The arm is driven either open loop, by given muscle forces
(:func:`feedforward_muscle_forces` gives those of a wearer who does the exercise in the
modes), or closed loop, by Hill muscles (:class:`pmfc.muscle.HillMuscle`) whose
activations come from the paper's muscle-group PIDs (:class:`pmfc.control.MusclePID`).
Arm and orthosis are coupled rigidly (shared angles) or by a
:class:`pmfc.coupling.SpringDamper` (separate angles).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._common import as_frames, finite_array, flag, positive, readonly
from .control import (
    ForceTracking,
    MusclePID,
    PIDGains,
    TrackingMetrics,
    activated_reference,
    schedule,
    tracking_metrics,
)
from .coupling import AttachedOrthosis, SpringDamper
from .errors import PmfcTypeError, PmfcValueError, RangeOfMotionError
from .muscle import HillMuscle
from .muscle import activation_dynamics as _activation_dynamics

__all__ = ["feedforward_muscle_forces", "SimulationResult", "simulate", "RANGE_POLICIES", "INTERPOLATIONS",
           "MUSCLE_PATHS", "JointSimulationResult", "simulate_joints", "WornSimulationResult", "simulate_worn"]

#: What :func:`simulate` does when the motion leaves a range of motion (``on_range=``).
RANGE_POLICIES = ("raise", "stop")
#: How :func:`simulate` interpolates per-frame inputs between output frames (``interpolation=``).
INTERPOLATIONS = ("linear", "cubic")
#: How the closed loop of :func:`simulate` evaluates the muscle paths (``muscle_paths=``).
MUSCLE_PATHS = ("table", "exact")
#: Grid step of the closed loop's tabulated muscle paths (``muscle_paths="table"``) [rad] (1°).
PATH_TABLE_STEP = math.radians(1.0)

Exercise = Callable[[Any], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _time_grid(duration: float, dt: float) -> np.ndarray:
    if not (math.isfinite(duration) and duration > 0):
        raise PmfcValueError(f"duration must be a positive number [s], got {duration}")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise PmfcValueError(f"dt must be a positive number [s] no larger than duration, got {dt}")
    n = max(1, round(duration / dt))
    return np.linspace(0.0, duration, n + 1)


def _gain_at(times: np.ndarray, gains: np.ndarray, t: Any) -> Any:
    return gains[np.searchsorted(times, t, side="right") - 1]


def feedforward_muscle_forces(
    system: AttachedOrthosis, exercise: Exercise, t: Any,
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
        raise PmfcValueError("feedforward_muscle_forces needs an orthosis that drives every model coordinate")
    tt = np.atleast_1d(np.asarray(t, float))
    q_d, qd_d, qdd_d = (np.atleast_2d(x) for x in exercise(tt))
    times, gains, _ = schedule(modes, float(tt.max()) if tt.size else 0.0)
    k = _gain_at(times, gains, tt)
    Q = system.to_model(q_d)  # every model coordinate is an orthosis joint
    tau_h = system.human_torque(Q, system.to_model(qd_d), system.to_model(qdd_d), gain=k, hand_force=hand_force)
    return np.array(estimate(system.model, Q, tau_h).forces)


@dataclass(frozen=True)
class SimulationResult:
    """A simulated exercise of the coupled arm + orthosis (arrays read-only).

    ``q``, ``qd``, ``qdd`` and ``error`` are the arm's (the model's); with the rigid
    coupling the orthosis shares them, with a :class:`~pmfc.coupling.SpringDamper` its
    own angles are ``q_orthosis``. The closed-loop fields (``activations`` ...) are
    ``None`` for an open-loop run (given muscle forces).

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
    q, qd, qdd : ndarray, shape (T, M)
        Simulated angles [rad], velocities [rad/s] and accelerations [rad/s²].
    q_desired, qd_desired, qdd_desired : ndarray, shape (T, J)
        The exercise [rad, rad/s, rad/s²].
    error, error_rate : ndarray, shape (T, J)
        The arm's tracking error ``e = q_d - q`` at the orthosis joints [rad] and its
        rate ``ed`` [rad/s].
    error_integral : ndarray, shape (T, J)
        The orthosis controller's ``int (q_d - q_orthosis) dt`` [rad·s].
    gain : ndarray, shape (T,)
        Mode gain in force at each time.
    controller_torque : ndarray, shape (T, J)
        Eq. 3's ``tau`` before the mode gain [N·m].
    feedforward_torque : ndarray, shape (T, J)
        The motors' feedforward torque added to the controller's [N·m] (zero unless
        ``motor_feedforward`` was given).
    motor_command : ndarray, shape (T, J)
        What the motors are asked for: ``gain * controller_torque + feedforward_torque``
        [N·m].
    motor_torque : ndarray, shape (T, J)
        Torque the orthosis motors apply: ``motor_command`` clipped to the torque limits
        when ``limit_torque`` [N·m].
    saturated : ndarray of bool, shape (T, J)
        Where the clip was active.
    interaction_torque : ndarray, shape (T, J)
        Torque the orthosis applies to the arm at its joints,
        ``motor_torque - (M_o qdd + V_o qd + G_o)`` [N·m]: the motors' torque less what
        the orthosis' own links take (rigid coupling); with a spring-damper its torque on
        the arm, ``k (q_o - q_a) + c (qd_o - qd_a)``.
    muscle_forces : ndarray, shape (T, N)
        The arm's muscle forces [N] (closed loop: the Hill muscles' ``F_MT``).
    muscle_torque : ndarray, shape (T, M)
        ``A(q) f`` [N·m]: the torque the wearer supplies.
    external_torque : ndarray, shape (T, M)
        Joint torque the environment applies besides the hand force [N·m] (zero unless
        ``external_torque`` was given).
    switch_times : tuple of float
        Times at which a mode starts [s] (the first is 0).
    modes : tuple of str
        The mode that starts at each switch time.
    gains : PIDGains
        The controller's gains.
    nfev : int
        Right-hand-side evaluations of the integrator.
    stopped : str
        Empty when the simulation ran its whole duration; otherwise why it stopped early
        (``on_range="stop"``: which coordinate left its range, when). The arrays then end
        at the last output frame before the stop.
    q_orthosis, qd_orthosis : ndarray, shape (T, J)
        The orthosis' joint angles [rad] and velocities [rad/s] (rigid coupling: the
        arm's at the orthosis joints).
    orthosis_error : ndarray, shape (T, J)
        ``q_d - q_orthosis`` [rad], what the orthosis' controller sees.
    coupling : str
        ``"rigid"``, or the spring-damper's constants.
    activations : ndarray, shape (T, N), or None
        Closed loop: the muscles' activations ``a`` [-] (the PIDs' outputs, or the
        activation-dynamics states when ``activation_time_constants`` was given).
    excitations : ndarray, shape (T, N), or None
        Closed loop: the PIDs' saturated outputs ``u`` per muscle [-].
    muscle_groups : tuple of str
        Closed loop: the PID groups (or, under ForceTracking, the muscles), the columns
        of ``muscle_integral``.
    muscle_integral : ndarray, shape (T, G), or None
        Closed loop: each group PID's integral state [rad·s] (under ForceTracking, each
        muscle's integral of its normalised force error [s]).
    """

    t: np.ndarray
    coordinates: tuple[str, ...]
    model_coordinates: tuple[str, ...]
    muscles: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q_desired: np.ndarray
    qd_desired: np.ndarray
    qdd_desired: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    error_integral: np.ndarray
    gain: np.ndarray
    controller_torque: np.ndarray
    feedforward_torque: np.ndarray
    motor_command: np.ndarray
    motor_torque: np.ndarray
    saturated: np.ndarray
    interaction_torque: np.ndarray
    muscle_forces: np.ndarray
    muscle_torque: np.ndarray
    external_torque: np.ndarray
    switch_times: tuple[float, ...]
    modes: tuple[str, ...]
    gains: PIDGains
    nfev: int
    stopped: str = ""
    q_orthosis: Any = None
    qd_orthosis: Any = None
    orthosis_error: Any = None
    coupling: str = "rigid"
    activations: Any = None
    excitations: Any = None
    muscle_groups: tuple[str, ...] = ()
    muscle_integral: Any = None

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

    def metrics(self, start: float | None = None, end: float | None = None, *, of: str = "arm") -> TrackingMetrics:
        """RMSE, maximum absolute error and maximum absolute motor torque per joint.

        Parameters
        ----------
        start : float, optional
            Window start [s]; the beginning by default.
        end : float, optional
            Window end [s] (excluded); the end by default.
        of : {"arm", "orthosis"}
            Whose tracking error: the arm's (``error``) or the orthosis'
            (``orthosis_error``; the same with the rigid coupling).

        Returns
        -------
        TrackingMetrics
            Of the error and ``motor_torque`` over the window.
        """
        if of not in ("arm", "orthosis"):
            raise PmfcValueError(f"of must be 'arm' or 'orthosis', got {of!r:.60}")
        m = self.window(start, end)
        if not m.any():
            raise PmfcValueError(f"no frame in the window [{start}, {end}) s")
        err = self.error if of == "arm" or self.orthosis_error is None else self.orthosis_error
        return tracking_metrics(err[m], self.motor_torque[m], coordinates=self.coordinates)



Source = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def _source(value: Any, width: int, grid: np.ndarray, name: str, unit: str, interpolation: str) -> Source | None:
    """``value`` as ``(t, q, qd) -> (width,)``, or None for None.

    ``value`` is a constant ``(width,)``, one row per output frame ``(T, width)``
    (interpolated in time between frames, ``"linear"`` or ``"cubic"``) or a callable
    ``(t, q, qd)``.
    """
    if value is None:
        return None
    if callable(value):
        def call(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            v = np.asarray(value(t, q, qd), float)
            if v.shape != (width,) or not np.all(np.isfinite(v)):
                raise PmfcValueError(f"{name}(t, q, qd) must return {width} finite values [{unit}]; at t = {t:.6g} s "
                                     f"got shape {v.shape}")
            return v
        return call
    V = np.asarray(value, float)
    if not np.all(np.isfinite(V)):
        raise PmfcValueError(f"{name} must be finite")
    if V.shape == (width,):
        return lambda t, q, qd: V
    if V.shape == (grid.size, width) and interpolation == "cubic":
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(grid, V, axis=0)
        t_end = float(grid[-1])
        return lambda t, q, qd: spline(min(max(t, 0.0), t_end))
    if V.shape == (grid.size, width):
        n = grid.size - 1
        step = grid[-1] / n

        def table(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            s = min(max(t / step, 0.0), float(n))
            k = min(int(s), n - 1)
            w = s - k
            return (1.0 - w) * V[k] + w * V[k + 1]
        return table
    raise PmfcValueError(
        f"{name} must be None, a callable (t, q, qd), shape ({width},) or one row per output frame "
        f"({grid.size}, {width}) [{unit}]; got shape {V.shape}"
    )


def simulate(
    system: AttachedOrthosis,
    exercise: Exercise,
    *,
    duration: float,
    muscle_forces: Any = None,
    hand_force: Any = None,
    external_torque: Any = None,
    motor_feedforward: Any = None,
    gains: PIDGains | None = None,
    controller: Any = None,
    modes: Any = None,
    q0: Any = None,
    qd0: Any = None,
    dt: float = 0.01,
    method: str = "RK45",
    rtol: float = 1e-7,
    atol: float = 1e-9,
    max_step: float | None = None,
    limit_torque: bool = True,
    on_range: str = "raise",
    interpolation: str = "linear",
    muscles: HillMuscle | None = None,
    muscle_controller: MusclePID | ForceTracking | None = None,
    activation_time_constants: tuple[float, float] | None = None,
    muscle_paths: str = "table",
    coupling: SpringDamper | None = None,
) -> SimulationResult:
    """Simulate the coupled arm + orthosis doing an exercise, the orthosis under eq. 3.

    The state is ``(q, qd, int e)``. Its derivative: the orthosis controller
    (:func:`~pmfc.control.computed_torque`) gives ``tau``, the motors apply
    ``tau_m = clip(k tau + tau_ff, -limit, limit)`` (``k`` the mode gain in force,
    ``tau_ff`` the feedforward ``motor_feedforward``), and the coupled dynamics give
    ``qdd = (M_arm + P^T M_o P)^{-1} (A(q) f + J^T F_hand + tau_ext + P^T tau_m - h_arm - P^T h_o)``
    (Pinocchio CRBA and nonlinear effects of both models, rigid coupling). It is
    integrated by :func:`scipy.integrate.solve_ivp` (``method``, ``rtol``, ``atol``,
    ``max_step``), restarted at each mode switch so that no step straddles one; leaving
    a range of motion is an event located by the integrator.

    **Closed loop** (``muscles`` and ``muscle_controller`` given, instead of
    ``muscle_forces``): the Hill muscles make ``f = F_MT(a, L(q), -A(q)^T qd)``
    (:meth:`pmfc.muscle.HillMuscle.forces`) with activations ``a`` from the muscle-group
    PIDs on the arm's error, ``u = MusclePID.activations(q_d - q, qd_d - qd, I)``
    (the group integrals ``I`` are extra states; they start at the values that make each
    joint's agonist group alone hold the initial posture). ``a = u`` (the paper gives no
    activation dynamics), or with ``activation_time_constants=(tau_act, tau_deact)``
    ``da/dt = activation_dynamics(u, a)`` (:func:`pmfc.muscle.activation_dynamics`,
    ``N`` extra states starting at ``u(0)``).

    **Spring-damper coupling** (``coupling=SpringDamper(k, c)``): the orthosis gets its
    own angles ``q_o`` (4 extra states, starting at the arm's); the arm is driven by
    ``tau_c = k (q_o - q_a) + c (qd_o - qd_a)`` at the coupled joints instead of sharing
    the orthosis' inertia, ``M_arm qdd = A f + J^T F_hand + tau_ext - h_arm + P^T tau_c``,
    and the orthosis by ``M_o qdd_o = tau_m - h_o - tau_c``; the orthosis' controller
    measures ``q_o`` (its encoders), the muscle PIDs the arm's ``q``. Ranges of motion
    are checked on the arm's angles.

    Parameters
    ----------
    system : AttachedOrthosis
        The arm (a model with dynamics) and the orthosis on it.
    exercise : callable
        ``exercise(t) -> (q_d, qd_d, qdd_d)`` for the orthosis joints [rad, rad/s,
        rad/s²], for example a :class:`~pmfc.control.SinusoidalExercise`.
    duration : float
        Simulated time [s].
    muscle_forces : None, array_like or callable
        The arm's muscle forces [N], ``model.muscles`` order: ``None`` (zero, a passive
        arm), a constant ``(N,)``, one row per output frame ``(T, N)`` (interpolated in
        time between frames, see ``interpolation``), or a callable ``f(t, q, qd)`` with
        ``q, qd`` in model order.
    hand_force : array_like, shape (3,), optional
        Constant force the environment applies at the model's hand point [N], world
        frame (a 2 kg dumbbell: ``(0, -19.6, 0)``).
    external_torque : None, array_like or callable
        A joint torque the environment applies to the model's coordinates [N·m], model
        order (a load given as joint torques rather than as a hand force); the same forms
        as ``muscle_forces``, width ``M``.
    motor_feedforward : None, array_like or callable
        Torque the motors add to the controller's [N·m], orthosis joint order (for
        example a plan's assist torque); the same forms as ``muscle_forces``, width 2.
        It is not scaled by the mode gain.
    gains : PIDGains, optional
        Controller gains; :meth:`~pmfc.control.PIDGains.critically_damped` (20 rad/s) by
        default.
    controller : JointPID or FuzzyPD, optional
        An independent-joint controller (:class:`~pmfc.control.JointPID`,
        :class:`~pmfc.control.FuzzyPD`) instead of the computed torque: the orthosis'
        controller torque is then ``tau = controller.torque(e, ed, int e) + G_o(q_o)``
        (the motors carry the orthosis' own weight and the controller closes the loop);
        not with ``gains``.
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
        Clip the motor torques to the orthosis' :attr:`~pmfc.orthosis.Orthosis.torque_limits`.
    on_range : {"raise", "stop"}
        When the motion leaves a coordinate's range of motion: raise
        :class:`~pmfc.errors.RangeOfMotionError`, or stop there and return the frames
        before it (``result.stopped`` says why).
    interpolation : {"linear", "cubic"}
        How inputs given one row per output frame are interpolated between frames:
        piecewise linear, or a cubic spline through the frames (smooth, so the
        integrator takes fewer steps; what :func:`pmfc.check` uses).
    muscles : HillMuscle, optional
        The arm's Hill muscles, ``model.muscles`` order (for ``odemis7``:
        :func:`pmfc.muscle.odemis_muscles`); with ``muscle_controller``, the closed loop.
    muscle_controller : MusclePID or ForceTracking, optional
        The muscle-group PIDs, on ``model.muscles`` (:meth:`MusclePID.for_model`); or
        :class:`~pmfc.control.ForceTracking`, activations that track planned forces
        (needs ``activation_time_constants``; its feedforward ``a0`` is computed at
        ``q0``), what :func:`pmfc.check` runs with ``muscles="hill"``.
    activation_time_constants : (float, float), optional
        ``(tau_act, tau_deact)`` [s] of first-order activation dynamics (Thelen's
        ``(0.01, 0.04)``); ``None``: ``a = u``.
    muscle_paths : {"table", "exact"}
        Closed loop: how ``L(q)`` and ``A(q)`` are evaluated. ``"exact"``: the model's
        paths at every step (a wrapping path costs milliseconds). ``"table"`` (a model
        with 2 coordinates): bicubic splines of ``L`` on a 1° grid over the model's
        ranges, with ``A = -dL/dq`` their exact derivative (consistent with ``L``); on
        ``odemis7`` within 1e-6 m of the lengths and 1e-4 m of the moment arms away
        from a wrap's onset (``docs/orthosis.md``).
    coupling : SpringDamper, optional
        The arm-orthosis coupling; rigid (shared angles) by default.

    Returns
    -------
    SimulationResult
        Trajectories, errors, torques, muscle forces and metrics (``result.metrics()``).

    Raises
    ------
    RangeOfMotionError
        If the motion leaves a coordinate's range of motion (the intersection of the
        model's and, at the orthosis joints, the orthosis' ranges) and ``on_range`` is
        ``"raise"``, naming the coordinate and the time; or if ``q0`` is outside the ranges.
    NoDynamicsError
        If the model has no dynamics.
    RuntimeError
        If the integrator fails.
    PmfcTypeError
        If ``muscles``, ``muscle_controller`` or ``coupling`` is of the wrong type.
    PmfcValueError
        For ``muscles`` without ``muscle_controller`` (or the reverse), both with
        ``muscle_forces``, or muscles that are not the model's.
    """
    if on_range not in RANGE_POLICIES:
        raise PmfcValueError(f"on_range must be one of {RANGE_POLICIES}, got {on_range!r}")
    if controller is not None:
        if gains is not None:
            raise PmfcValueError("give gains (the computed torque) or controller (an independent-joint one), not both")
        if not (callable(getattr(controller, "torque", None)) and hasattr(controller, "integrates")):
            raise PmfcTypeError(f"controller must be a pmfc.control.JointPID or FuzzyPD, got "
                                f"{type(controller).__name__} {controller!r:.60}")
        if getattr(controller, "n_joints", 2) != len(system.coordinates):
            raise PmfcValueError(f"controller has {controller.n_joints} joints; the orthosis has "
                                 f"{len(system.coordinates)}")
    gains = gains if gains is not None else PIDGains.critically_damped(n_joints=2)
    dyn = _Dynamics.build(system, exercise, gains, duration, dt, modes, interpolation, limit_torque,
                          muscle_forces=muscle_forces, motor_feedforward=motor_feedforward,
                          external_torque=external_torque, hand_force=hand_force)
    dyn.configure(muscles=muscles, controller=muscle_controller, activation=activation_time_constants,
                  paths=muscle_paths, coupling=coupling, has_forces=muscle_forces is not None)
    if isinstance(muscle_controller, MusclePID):
        _warn_group_signs(system.model, muscle_controller, exercise, float(duration))
    dyn.joint_controller = controller
    y0 = dyn.initial_state(_initial_state(system, exercise, q0, qd0))
    run = _integrate(dyn, y0, float(duration), on_range, method=method, rtol=rtol, atol=atol,
                     max_step=float(dt) if max_step is None else max_step)
    return _result(dyn, run)


def _warn_group_signs(model: Any, pid: MusclePID, exercise: Any, duration: float) -> None:
    """Warn where a muscle group's muscle pulls against its group's direction along the exercise.

    :class:`~pmfc.control.MusclePID` gives each group one sign (flexors drive a positive
    error); a muscle whose moment arm about its group's joint has the other sign there
    (odemis7's PECM1 above about 88° of shoulder elevation, DELT3 above 106°, DELT1 above
    118°) turns that loop into positive feedback. Checked at 201 instants of the exercise
    (models of two coordinates, the orthosis' joints in order).
    """
    if model.n_coordinates != 2:
        return
    t = np.linspace(0.0, duration, 201)
    try:
        Q = np.array([np.asarray(exercise(float(x))[0], float) for x in t])
        A = model.moment_arms(Q)
    except (PmfcValueError, ValueError, TypeError, IndexError):  # the run itself reports a bad exercise
        return
    for g in pid.groups:
        for m in g.muscles:
            wrong = g.sign * A[:, g.joint, model.muscle_index(m)] <= 0.0
            if wrong.any():
                k = int(np.argmax(wrong))
                warnings.warn(
                    f"muscle {m!r} of group {g.name!r} pulls against the group's direction at t = {t[k]:.3g} s "
                    f"of the exercise (moment arm {1e3 * A[k, g.joint, model.muscle_index(m)]:+.3g} mm about "
                    f"{model.coordinates[g.joint]!r} at {np.degrees(Q[k, g.joint]):.3g}°): its PID loop is positive "
                    "feedback there (MusclePID: the groups' signs hold where their muscles' moment arms keep them)",
                    stacklevel=3)


class _Dynamics:
    """The coupled system under the controller: ``state`` at one time and state, ``rhs`` for the integrator.

    Built (and every input validated) by :meth:`build`; the state ``y`` is
    ``(q, qd, int e)``, model order for ``q, qd`` and orthosis order for ``int e``.
    """

    def __init__(self, system: AttachedOrthosis, exercise: Exercise, gains: PIDGains, grid: np.ndarray,
                 modes: tuple[np.ndarray, np.ndarray, tuple[str, ...]], limits: np.ndarray,
                 sources: tuple[Source | None, Source | None, Source | None], hand_force: np.ndarray | None):
        model = system.model
        self.system, self.exercise, self.gains, self.grid, self.limits = system, exercise, gains, grid, limits
        self.times, self.mode_gains, self.labels = modes
        self.forces, self.feedforward, self.external = sources
        self.hand_force = hand_force
        self.sk, self.paths, self.orth = model.skeleton, model.paths, system.orthosis
        self.idx = np.asarray(system.index)
        self.oo = np.ix_(self.idx, self.idx)
        self.M = model.n_coordinates
        self.zero_j, self.zero_m, self.zero_n = np.zeros(2), np.zeros(self.M), np.zeros(model.n_muscles)
        self.joint_controller: Any = None

    @classmethod
    def build(cls, system: AttachedOrthosis, exercise: Exercise, gains: PIDGains, duration: float, dt: float,
              modes: Any, interpolation: str, limit_torque: bool, *, muscle_forces: Any, motor_feedforward: Any,
              external_torque: Any, hand_force: Any) -> _Dynamics:
        """Validate :func:`simulate`'s inputs (in its documented order of errors) and build the dynamics."""
        model = system.model
        sk = model.skeleton  # raises NoDynamicsError
        J = 2
        if gains.kp.shape != (J,):
            raise PmfcValueError(f"gains must have {J} entries per gain, got {gains.kp.shape[0]}")
        grid = _time_grid(float(duration), float(dt))
        sched = schedule(modes, float(duration))
        if interpolation not in INTERPOLATIONS:
            raise PmfcValueError(f"interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}")
        sources = (
            _source(muscle_forces, model.n_muscles, grid, "muscle_forces", "N", interpolation),
            _source(motor_feedforward, J, grid, "motor_feedforward", "N·m", interpolation),
            _source(external_torque, model.n_coordinates, grid, "external_torque", "N·m", interpolation),
        )
        F_hand = None
        if hand_force is not None:
            F, _ = as_frames(hand_force, 3, "hand_force")
            if F.shape[0] != 1:
                raise PmfcValueError("hand_force must be one constant force, shape (3,)")
            F_hand = F[0]
            if sk.hand_frame is None:
                raise PmfcValueError(f"model {model.name!r} has no hand point, so hand_force cannot be applied")
        limits = np.asarray(system.orthosis.torque_limits) if limit_torque else np.full(J, np.inf)
        return cls(system, exercise, gains, grid, sched, limits, sources, F_hand)

    def configure(self, *, muscles: Any, controller: Any, activation: Any, paths: str, coupling: Any,
                  has_forces: bool) -> None:
        """Validate the closed-loop and coupling options of :func:`simulate` and lay out the extra states."""
        model = self.system.model
        if muscles is not None and not isinstance(muscles, HillMuscle):
            raise PmfcTypeError(f"muscles must be a pmfc.muscle.HillMuscle (e.g. pmfc.muscle.odemis_muscles(model)), "
                                f"got {type(muscles).__name__} {muscles!r:.60}")
        if controller is not None and not isinstance(controller, (MusclePID, ForceTracking)):
            raise PmfcTypeError(f"muscle_controller must be a pmfc.control.MusclePID or ForceTracking, got "
                                f"{type(controller).__name__} {controller!r:.60}")
        if isinstance(controller, ForceTracking) and activation is None:
            raise PmfcValueError("muscle_controller=ForceTracking needs activation_time_constants (its force error "
                                 "comes from the current activation)")
        if coupling is not None and not isinstance(coupling, SpringDamper):
            raise PmfcTypeError(f"coupling must be None (rigid) or a pmfc.coupling.SpringDamper, got "
                                f"{type(coupling).__name__} {coupling!r:.60}")
        if (muscles is None) != (controller is None):
            raise PmfcValueError("the closed loop needs both muscles (HillMuscle) and muscle_controller (MusclePID "
                                 "or ForceTracking)")
        if muscles is not None and has_forces:
            raise PmfcValueError("give either muscle_forces (open loop) or muscles and muscle_controller "
                                 "(closed loop), not both")
        if muscles is None and activation is not None:
            raise PmfcValueError("activation_time_constants needs the closed loop (muscles and muscle_controller)")
        if paths not in MUSCLE_PATHS:
            raise PmfcValueError(f"muscle_paths must be one of {MUSCLE_PATHS}, got {paths!r:.60}")
        self.hill, self.pid, self.coupling = muscles, controller, coupling
        self.tau_act: tuple[float, float] | None = None
        self.path_eval: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
        n = 2 * self.M + 2
        self.o_int = self.o_act = self.o_orth = n
        if muscles is not None:
            assert controller is not None
            if len(muscles) != model.n_muscles or (muscles.muscles != model.muscles
                                                    and not muscles.muscles[0].startswith("muscle ")):
                raise PmfcValueError(f"muscles must be the model's {model.n_muscles} muscles {list(model.muscles)}, "
                                     f"got {list(muscles.muscles)}")
            if controller.muscles != model.muscles:
                raise PmfcValueError(f"muscle_controller must act on the model's muscles {list(model.muscles)}, got "
                                     f"{list(controller.muscles)} (MusclePID.for_model(model), or ForceTracking("
                                 "model.muscles, forces))")
            if activation is not None:
                try:
                    ta, td = (float(x) for x in activation)
                except (TypeError, ValueError):
                    raise PmfcValueError(f"activation_time_constants must be (tau_act, tau_deact) [s], got "
                                         f"{activation!r:.60}") from None
                if not (math.isfinite(ta) and math.isfinite(td) and ta > 0 and td > 0):
                    raise PmfcValueError(f"activation_time_constants must be positive [s], got {activation!r:.60}")
                self.tau_act = (ta, td)
            if paths == "table":
                if model.n_coordinates != 2:
                    raise PmfcValueError(f"muscle_paths='table' needs a model with 2 coordinates; model {model.name!r} "
                                         f"has {model.n_coordinates}: use muscle_paths='exact'")
                self.path_eval = _path_table(model)
            else:
                mp = model.paths
                self.path_eval = lambda q: (mp.lengths(q[None])[0], mp.moment_arms(q[None])[0])
            self.o_act = self.o_int + controller.n_groups
            self.o_orth = self.o_act + (model.n_muscles if self.tau_act is not None else 0)
        self.n_state = self.o_orth + (4 if coupling is not None else 0)

    def initial_state(self, y0: np.ndarray) -> np.ndarray:
        """The full initial state from ``(q0, qd0, 0)``.

        Appends the group integrals that hold the posture, ``a(0) = u(0)``, and the
        orthosis at the arm's angles.
        """
        extra = []
        q, qd = y0[:self.M], y0[self.M:2 * self.M]
        if isinstance(self.pid, ForceTracking):
            assert self.hill is not None and self.path_eval is not None
            L, _ = self.path_eval(q)
            F1 = self.hill.active_forces(1.0, L, 0.0)  # at rest: the force is linear in a there
            with np.errstate(divide="ignore", invalid="ignore"):
                need = np.where(F1 > 0, (self.pid.forces - self.hill.passive_forces(L)) / F1, np.inf)
            self.a0_needed = need
            self.a0 = np.clip(need, 0.0, 1.0)
            extra += [np.zeros(self.pid.n_groups), self.a0.copy()]
        elif self.pid is not None:
            integral = self._holding_integral(q)
            extra.append(integral)
            if self.tau_act is not None:
                q_d, v_d, _ = self.exercise(0.0)
                extra.append(self.pid.activations(q_d - q[self.idx], v_d - qd[self.idx], integral))
        if self.coupling is not None:
            extra += [q[self.idx], qd[self.idx]]
        return np.concatenate([y0, *extra]) if extra else y0

    def _holding_integral(self, q: np.ndarray) -> np.ndarray:
        """Group integrals whose activations make each joint's agonist group alone hold ``q`` still.

        The torque to hold is the arm's gravity torque, plus the orthosis' with the rigid
        coupling less what the orthosis' controller carries (its gravity, in normal mode);
        each joint's group of that torque's sign gets ``a = tau_j / (sum_m A_jm F_m(a=1))``
        (the other joint's moment arms ignored), capped at 1.
        """
        assert isinstance(self.pid, MusclePID) and self.hill is not None and self.path_eval is not None
        tau = self.sk.gravity_torque(q)[self.idx]
        L, A = self.path_eval(q)
        F1 = self.hill.active_forces(1.0, L, 0.0)
        tau = tau - A[self.idx] @ self.hill.passive_forces(L)
        out = np.zeros(self.pid.n_groups)
        for g, grp in enumerate(self.pid.groups):
            need = grp.sign * tau[grp.joint]
            members = [self.system.model.muscles.index(m) for m in grp.muscles]
            cap = grp.sign * float(A[self.idx[grp.joint], members] @ F1[members])
            if need > 0 and cap > 0 and self.pid.ki[g] > 0:
                out[g] = min(need / cap, 1.0) / self.pid.ki[g]
        return out

    def state(self, t: float, y: np.ndarray, k: float, A_q: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The signals at one state (``A_q``: A(q) if known): ``qdd``, the controller's torques, forces, derivatives."""
        M_, idx, sk, g = self.M, self.idx, self.sk, self.gains
        q, qd, eps = y[:M_], y[M_:2 * M_], y[2 * M_:2 * M_ + 2]
        spring = self.coupling is not None
        if spring:
            qo, vo = y[self.o_orth:self.o_orth + 2], y[self.o_orth + 2:self.o_orth + 4]
        else:
            qo, vo = q[idx], qd[idx]
        Mo, ho = self.orth.mass_and_effects(qo, vo)
        q_d, v_d, a_d = self.exercise(t)
        e, ed = q_d - qo, v_d - vo
        if self.joint_controller is not None:
            tau = self.joint_controller.torque(e, ed, eps) + self.orth.skeleton.gravity_torque(qo)
        else:
            tau = Mo @ (a_d + g.kp * e + g.kv * ed + g.ki * eps) + ho
        ff = self.feedforward(t, q, qd) if self.feedforward is not None else self.zero_j
        command = k * tau + ff
        tau_m = np.clip(command, -self.limits, self.limits)
        out: dict[str, np.ndarray] = {}
        if isinstance(self.pid, ForceTracking):
            assert self.hill is not None and self.path_eval is not None and self.tau_act is not None
            L, A_q = self.path_eval(q)
            integral = y[self.o_int:self.o_act]
            act = np.clip(y[self.o_act:self.o_act + self.hill.fmax.size], 0.0, 1.0)
            f = self.hill.forces(act, L, -(A_q.T @ qd))
            x = (self.pid.forces - f) / self.hill.fmax
            u = self.pid.activations(x, integral, self.a0)
            out["integral_rate"] = self.pid.integral_rate(x, integral, self.a0)
            out["activation_rate"] = _activation_dynamics(u, act, tau_act=self.tau_act[0], tau_deact=self.tau_act[1])
            out["u"], out["a"], out["integral"] = u, act, integral
        elif self.pid is not None:
            assert self.hill is not None and self.path_eval is not None
            L, A_q = self.path_eval(q)
            ea, eda = q_d - q[idx], v_d - qd[idx]
            integral = y[self.o_int:self.o_act]
            u = self.pid.activations(ea, eda, integral)
            out["integral_rate"] = self.pid.integral_rate(ea, eda, integral)
            if self.tau_act is not None:
                act = np.clip(y[self.o_act:self.o_act + self.hill.fmax.size], 0.0, 1.0)
                out["activation_rate"] = _activation_dynamics(u, act, tau_act=self.tau_act[0],
                                                              tau_deact=self.tau_act[1])
            else:
                act = u
            f = self.hill.forces(act, L, -(A_q.T @ qd))
            out["u"], out["a"], out["integral"] = u, act, integral
        else:
            f = self.forces(t, q, qd) if self.forces is not None else self.zero_n
        ext = self.external(t, q, qd) if self.external is not None else self.zero_m
        Mc = sk.mass_matrix(q)
        rhs_tau = ext - sk.nonlinear_effects(q, qd)
        if spring:
            assert self.coupling is not None
            tau_c = self.coupling.k * (qo - q[idx]) + self.coupling.c * (vo - qd[idx])
            rhs_tau[idx] += tau_c
        else:
            Mc[self.oo] += Mo
            rhs_tau[idx] += tau_m - ho
        if self.forces is not None or self.pid is not None:
            rhs_tau += (self.paths.moment_arms(q[None])[0] if A_q is None else A_q) @ f
        if self.hand_force is not None:
            rhs_tau += sk.hand_jacobian(q).T @ self.hand_force
        qdd = np.linalg.solve(Mc, rhs_tau)
        if spring:
            qdd_o = np.linalg.solve(Mo, tau_m - ho - tau_c)
            inter = tau_c
        else:
            qdd_o = qdd[idx]
            inter = tau_m - Mo @ qdd_o - ho
        out.update(qdd=qdd, qdd_o=qdd_o, e=e, tau=tau, ff=ff, command=command, tau_m=tau_m, inter=inter, f=f,
                   ext=ext, qo=qo, vo=vo)
        return out

    def rhs(self, k: float) -> Callable[[float, np.ndarray], np.ndarray]:
        """``dy/dt = (qd, qdd, e[, dI/dt][, da/dt][, qd_o, qdd_o])`` under the mode gain ``k``, for solve_ivp."""
        M_ = self.M

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            s = self.state(t, y, k)
            parts = [y[M_:2 * M_], s["qdd"], s["e"]]
            if self.pid is not None:
                parts.append(s["integral_rate"])
                if self.tau_act is not None:
                    parts.append(s["activation_rate"])
            if self.coupling is not None:
                parts += [s["vo"], s["qdd_o"]]
            return np.concatenate(parts)
        return rhs


def _path_table(model: Any) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``q -> (L(q), A(q))`` from bicubic splines of the lengths on a grid over the model's ranges (cached).

    The interpolating bicubic spline of each muscle's length (scipy's
    ``RectBivariateSpline``, ``s = 0``) is stored cell by cell as the bicubic Hermite
    patches of its values and derivatives at the grid nodes (a cubic is fixed by its
    values and slopes at a cell's ends, so the patches are the spline itself), which
    evaluates every muscle at once; ``A = -dL/dq`` is the patches' exact derivative.
    """
    key = id(model)
    hit = _PATH_TABLES.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    from scipy.interpolate import RectBivariateSpline

    lo, hi = np.asarray(model.ranges, float)[:, 0], np.asarray(model.ranges, float)[:, 1]
    n = [max(4, math.ceil((hi[i] - lo[i]) / PATH_TABLE_STEP)) for i in range(2)]
    xs, ys = (np.linspace(lo[i], hi[i], n[i] + 1) for i in range(2))
    hx, hy = (hi[0] - lo[0]) / n[0], (hi[1] - lo[1]) / n[1]
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    L = model.paths.lengths(grid).reshape(xs.size, ys.size, -1)
    N = L.shape[2]
    F = np.empty((4, xs.size, ys.size, N))  # f, fx hx, fy hy, fxy hx hy at the nodes
    for j in range(N):
        sp = RectBivariateSpline(xs, ys, L[:, :, j], kx=3, ky=3, s=0)
        F[0, :, :, j] = L[:, :, j]
        F[1, :, :, j] = sp(xs, ys, dx=1) * hx
        F[2, :, :, j] = sp(xs, ys, dy=1) * hy
        F[3, :, :, j] = sp(xs, ys, dx=1, dy=1) * hx * hy

    def node(d: int, i: int, k: int) -> np.ndarray:
        return F[d, i:xs.size - 1 + i, k:ys.size - 1 + k]  # (cells x, cells y, N)

    # G[a, b]: rows (f(0), f(1), f'(0), f'(1)) in x, columns the same in y
    G = np.empty((xs.size - 1, ys.size - 1, N, 4, 4))
    for a_, (dx, i) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
        for b_, (dy, k) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
            G[..., a_, b_] = node({(0, 0): 0, (1, 0): 1, (0, 1): 2, (1, 1): 3}[(dx, dy)], i, k)
    H = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [-3, 3, -2, -1], [2, -2, 1, 1]])
    C = np.einsum("ai,xynij,bj->xynab", H, G, H)  # p(u, v) = [1 u u² u³] C [1 v v² v³]^T

    def evaluate(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u, v = (float(q[0]) - lo[0]) / hx, (float(q[1]) - lo[1]) / hy
        i, k = min(max(int(u), 0), n[0] - 1), min(max(int(v), 0), n[1] - 1)
        u, v = u - i, v - k
        c = C[i, k]  # (N, 4, 4)
        pu, pv = np.array([1.0, u, u * u, u ** 3]), np.array([1.0, v, v * v, v ** 3])
        du, dv = np.array([0.0, 1.0, 2 * u, 3 * u * u]), np.array([0.0, 1.0, 2 * v, 3 * v * v])
        cv = c @ pv  # (N, 4)
        lengths = cv @ pu
        arms = np.stack([-(cv @ du) / hx, -((c @ dv) @ pu) / hy])
        return lengths, arms

    _PATH_TABLES[key] = (model, evaluate)
    return evaluate


_PATH_TABLES: dict[int, tuple[Any, Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]]] = {}


def _initial_state(system: AttachedOrthosis, exercise: Exercise, q0: Any, qd0: Any) -> np.ndarray:
    """``y(0) = (q0, qd0, 0)``: the exercise's at ``t = 0`` unless given, checked against the ranges."""
    model = system.model
    idx = np.asarray(system.index)
    M_, J = model.n_coordinates, 2
    q_d0, v_d0, _ = (np.asarray(x, float) for x in exercise(0.0))
    if q_d0.shape != (J,):
        raise PmfcValueError(f"exercise(t) must give {J} angles, got shape {q_d0.shape}")
    q_init = np.array(model.default_posture, float)
    q_init[idx] = q_d0
    v_init = np.zeros(M_)
    v_init[idx] = v_d0
    if q0 is not None:
        q_init = as_frames(q0, M_, "q0", model.coordinates)[0][0]
    if qd0 is not None:
        v_init = as_frames(qd0, M_, "qd0", model.coordinates)[0][0]
    system.check_posture(q_init, "q0")
    return np.concatenate([q_init, v_init, np.zeros(J)])


class _RangeEvents:
    """Leaving a range as integrator events: one terminal event per finite bound, ``> 0`` inside.

    The bounds are the model's ranges, at the orthosis joints narrowed to the orthosis'.
    """

    def __init__(self, system: AttachedOrthosis):
        model, orth = system.model, system.orthosis
        self.idx = np.asarray(system.index)
        self.coordinates, self.joints = model.coordinates, orth.coordinates
        self.lo = np.array(model.ranges[:, 0], float)
        self.hi = np.array(model.ranges[:, 1], float)
        self.lo[self.idx] = np.maximum(self.lo[self.idx], orth.ranges[:, 0])
        self.hi[self.idx] = np.minimum(self.hi[self.idx], orth.ranges[:, 1])
        self.events: list[Callable[[float, np.ndarray], float]] = []
        self.bounds_of: list[int] = []  # the coordinate of each event
        for i in range(self.lo.size):
            for side, b in ((-1, self.lo[i]), (1, self.hi[i])):
                if np.isfinite(b):
                    def ev(t: float, y: np.ndarray, i: int = i, side: int = side, b: float = b) -> float:
                        return float(side * (b - y[i]) + 1e-9)
                    ev.terminal = True  # type: ignore[attr-defined]
                    ev.direction = -1  # type: ignore[attr-defined]
                    self.events.append(ev)
                    self.bounds_of.append(i)

    def error(self, sol: Any) -> RangeOfMotionError:
        """The range that ``sol`` (a solution stopped by an event) left, as an error naming it and the time."""
        hit = next(e for e, te in enumerate(sol.t_events) if len(te))
        i = self.bounds_of[hit]
        also = ""
        if i in self.idx:
            also = f"orthosis joint {self.joints[int(np.flatnonzero(self.idx == i)[0])]!r}"
        return RangeOfMotionError(self.coordinates[i], sol.y_events[hit][0][i], self.lo[i], self.hi[i],
                                  time=float(sol.t_events[hit][0]), argument="simulation", also=also)


@dataclass(frozen=True)
class _Run:
    """What :func:`_integrate` gives: the states at the output frames reached, and how it went."""

    Y: np.ndarray  # (n_out, 2M + 2)
    nfev: int
    stopped: str


def _integrate(dyn: _Dynamics, y: np.ndarray, duration: float, on_range: str, *, method: str, rtol: float,
               atol: float, max_step: float) -> _Run:
    """Integrate mode segment by mode segment (restarting at each switch), sampled at ``dyn.grid``."""
    from scipy.integrate import solve_ivp

    ranges = _RangeEvents(dyn.system)
    grid = dyn.grid
    seg_ends = np.append(dyn.times, duration)
    Y = np.empty((grid.size, y.size))
    filled = np.zeros(grid.size, bool)
    nfev = 0
    stopped = ""
    for s in range(dyn.times.size):
        a, b = float(seg_ends[s]), float(seg_ends[s + 1])
        if b <= a:
            continue
        sol = solve_ivp(dyn.rhs(float(dyn.mode_gains[s])), (a, b), y, method=method, rtol=rtol, atol=atol,
                        max_step=max_step, dense_output=True, events=ranges.events or None)
        if sol.status == -1:
            raise RuntimeError(f"the integrator failed between t = {a:.6g} and {b:.6g} s: {sol.message}")
        nfev += int(sol.nfev)
        pick = (grid >= a) & (grid <= float(sol.t[-1])) & ~filled
        if pick.any():  # a segment shorter than the output step may hold no output frame
            Y[pick] = sol.sol(grid[pick]).T
        filled |= pick
        y = sol.y[:, -1]
        if sol.status == 1:  # a range event
            err = ranges.error(sol)
            if on_range == "raise":
                raise err
            also = f" ({err.also})" if err.also else ""
            stopped = (f"{err.joint}{also} reached the end of its range of motion "
                       f"[{math.degrees(err.lower):.4g}°, {math.degrees(err.upper):.4g}°] at t = {err.time:.4g} s")
            break
    n_out = int(filled.sum())
    assert filled[:n_out].all() and (stopped or n_out == grid.size)
    return _Run(Y[:n_out], nfev, stopped)


def _result(dyn: _Dynamics, run: _Run) -> SimulationResult:
    """The signals at the output frames reached (the states re-evaluated there) as a :class:`SimulationResult`."""
    system, model, M_, idx = dyn.system, dyn.system.model, dyn.M, dyn.idx
    Y = run.Y
    grid = dyn.grid[:Y.shape[0]]
    Qs, Vs, Es = Y[:, :M_], Y[:, M_:2 * M_], Y[:, 2 * M_:2 * M_ + 2]
    k_t = _gain_at(dyn.times, dyn.mode_gains, grid)
    qd_t, vd_t, ad_t = (np.atleast_2d(x) for x in dyn.exercise(grid))
    closed = dyn.pid is not None
    A = dyn.paths.moment_arms(Qs) if not closed else [None] * grid.size
    frames = [dyn.state(float(t), Y[n], float(k_t[n]), A[n]) for n, t in enumerate(grid)]

    def col(key: str) -> np.ndarray:
        return np.array([f[key] for f in frames]).reshape(grid.size, -1)

    Fm = col("f")
    if closed:
        assert dyn.path_eval is not None
        A_used = np.array([dyn.path_eval(q)[1] for q in Qs])
    else:
        A_used = np.asarray(A)
    ro = readonly
    closed_fields: dict[str, Any] = {}
    if closed:
        assert dyn.pid is not None
        groups = (dyn.pid.muscles if isinstance(dyn.pid, ForceTracking) else tuple(g.name for g in dyn.pid.groups))
        closed_fields = dict(activations=ro(col("a")), excitations=ro(col("u")),
                             muscle_groups=groups, muscle_integral=ro(col("integral")))
    qo = col("qo")
    command = col("command")
    return SimulationResult(
        t=ro(grid), coordinates=system.coordinates, model_coordinates=model.coordinates,
        muscles=model.muscles, q=ro(Qs), qd=ro(Vs), qdd=ro(col("qdd")), q_desired=ro(qd_t),
        qd_desired=ro(vd_t), qdd_desired=ro(ad_t), error=ro(qd_t - Qs[:, idx]),
        error_rate=ro(vd_t - Vs[:, idx]), error_integral=ro(Es), gain=ro(k_t),
        controller_torque=ro(col("tau")), feedforward_torque=ro(col("ff")), motor_command=ro(command),
        motor_torque=ro(col("tau_m")), saturated=ro(np.abs(command) > dyn.limits, bool),
        interaction_torque=ro(col("inter")), muscle_forces=ro(Fm),
        muscle_torque=ro(np.einsum("tij,tj->ti", A_used, Fm)), external_torque=ro(col("ext")),
        switch_times=tuple(float(x) for x in dyn.times), modes=dyn.labels, gains=dyn.gains, nfev=run.nfev,
        stopped=run.stopped, q_orthosis=ro(qo), qd_orthosis=ro(col("vo")), orthosis_error=ro(qd_t - qo),
        coupling="rigid" if dyn.coupling is None else
        f"spring-damper k = {dyn.coupling.k.tolist()} N·m/rad, c = {dyn.coupling.c.tolist()} N·m·s/rad",
        **closed_fields,
    )


# -- an orthosis alone under independent-joint controllers (Ali & Tokhi) -----------------
@dataclass(frozen=True, eq=False)
class JointSimulationResult:
    """A simulated trajectory of an orthosis under an independent-joint controller (arrays read-only).

    Attributes
    ----------
    t : ndarray, shape (T,)
        Output times [s].
    coordinates : tuple of str
        The orthosis' joints: the columns of the ``(T, J)`` arrays.
    q, qd : ndarray, shape (T, J)
        Joint angles [rad] and velocities [rad/s].
    q_desired : ndarray, shape (T, J)
        The trajectory's desired angles [rad].
    q_reference : ndarray, shape (T, J)
        What the controller tracked [rad]: the desired angles where the joint activation
        logic let the joint move, the held reference elsewhere.
    activation : ndarray of int, shape (T, J)
        :func:`pmfc.control.joint_activation` per output frame (all ``1`` when the logic
        is off).
    error : ndarray, shape (T, J)
        ``q_desired - q`` [rad] (the paper's error, up to its sign).
    controller_torque : ndarray, shape (T, J)
        The controller's output [N·m].
    gravity_torque : ndarray, shape (T, J)
        The gravity compensation added to it [N·m] (zero without).
    torque : ndarray, shape (T, J)
        Motor torques [N·m]: ``clip(controller + gravity, torque bounds)``.
    saturated : ndarray of bool, shape (T, J)
        Where the motors were at a torque bound.
    """

    t: np.ndarray
    coordinates: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    q_desired: np.ndarray
    q_reference: np.ndarray
    activation: np.ndarray
    error: np.ndarray
    controller_torque: np.ndarray
    gravity_torque: np.ndarray
    torque: np.ndarray
    saturated: np.ndarray

    def metrics(self, start: float | None = None, end: float | None = None, *,
                torque: str = "motor") -> TrackingMetrics:
        """RMSE, MAE and MAT per joint over ``[start, end]`` [s] (:func:`pmfc.control.tracking_metrics`).

        Parameters
        ----------
        start, end : float, optional
            Time window [s]; the whole run by default. A ``start`` after ``t = 0`` leaves
            out a start-up transient.
        torque : {"motor", "controller"}
            Which torque MAT takes: the motors' (with the gravity compensation) or the
            controller's output alone.
        """
        if torque not in ("motor", "controller"):
            raise PmfcValueError(f"torque must be 'motor' or 'controller', got {torque!r:.40}")
        for name, v in (("start", start), ("end", end)):
            if v is not None and (isinstance(v, (bool, np.bool_)) or not isinstance(
                    v, (int, float, np.integer, np.floating)) or math.isnan(v)):
                raise PmfcValueError(f"{name} must be a time [s] or None, got {v!r:.40}")
        lo = -math.inf if start is None else float(start)
        hi = math.inf if end is None else float(end)
        rows = (self.t >= lo - 1e-12) & (self.t <= hi + 1e-12)
        if not rows.any():
            raise PmfcValueError(f"no output frame in [{start}, {end}] s (the run covers {self.t[0]}..{self.t[-1]} s)")
        tq = self.torque if torque == "motor" else self.controller_torque
        return tracking_metrics(self.error[rows], tq[rows], coordinates=self.coordinates)


def simulate_joints(
    orthosis: Any,
    trajectory: Exercise,
    controller: Any,
    *,
    duration: float,
    dt: float = 1e-3,
    gravity_compensation: bool = True,
    activation: bool = True,
    q0: Any = None,
    limit_torque: bool = True,
    method: str = "LSODA",
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> JointSimulationResult:
    r"""Simulate an orthosis alone (or carrying a passive arm) under an independent-joint controller.

    The state is ``(q, qd, z)`` with ``z = int e dt`` (for a controller that integrates).
    At time ``t`` the controller sees ``e = q_ref - q`` and ``ed = qd_ref - qd``, where the
    reference is the trajectory's ``q_d(t)`` at joints that the joint activation logic
    (:func:`pmfc.control.activated_reference`, evaluated on the output samples) lets
    move, and the held reference (``qd_ref = 0``) elsewhere. The motors apply

    .. math:: \tau_m = \mathrm{clip}(\tau_c(e, \dot e, z) + G(q),\ \tau_{lo},\ \tau_{hi})

    (``G``: the orthosis' gravity torque, with ``gravity_compensation``; the clip to the
    orthosis' :attr:`~pmfc.orthosis.Orthosis.torque_bounds` with ``limit_torque``), and
    ``qdd = M(q)^{-1} (\tau_m - V(q, qd) qd - G(q))`` (Pinocchio). The system is stiff
    (a strongly damped joint of small inertia), hence LSODA by default.

    Parameters
    ----------
    orthosis : Orthosis
        The orthosis (for the paper's experiment, carrying the wearer's segments:
        :func:`pmfc.experiments.alitokhi`).
    trajectory : callable
        ``trajectory(t) -> (q_d, qd_d, qdd_d)`` [rad, rad/s, rad/s²], orthosis joint order.
    controller : JointPID or FuzzyPD
        Anything with ``torque(error, error_rate, integral)``, ``integrates`` and
        ``n_joints`` (:class:`pmfc.control.JointPID`, :class:`pmfc.control.FuzzyPD`).
    duration : float
        Simulated time [s].
    dt : float
        Output (and joint activation) sample period [s].
    gravity_compensation : bool
        Add ``G(q)`` to the controller's torque.
    activation : bool
        Apply the joint activation logic; ``False``: every joint tracks ``q_d(t)``.
    q0 : array_like, shape (J,), optional
        Initial angles [rad]; the trajectory's at ``t = 0`` by default (at rest).
    limit_torque : bool
        Clip the motor torques to the torque bounds.
    method, rtol, atol : str, float, float
        :func:`scipy.integrate.solve_ivp` settings.

    Returns
    -------
    JointSimulationResult

    Raises
    ------
    RangeOfMotionError
        If ``q0`` or the motion leaves a joint's range of motion (naming the joint and the time).
    PmfcTypeError, PmfcValueError
        For a controller that is not one, of the wrong number of joints, or bad settings.
    RuntimeError
        If the integrator fails.
    """
    from scipy.integrate import solve_ivp

    from .orthosis import Orthosis

    if not isinstance(orthosis, Orthosis):
        raise PmfcTypeError(f"orthosis must be a pmfc.Orthosis (e.g. pmfc.load_orthosis('alitokhi4')), got "
                            f"{type(orthosis).__name__} {orthosis!r:.60}")
    J = orthosis.n_joints
    if not (callable(getattr(controller, "torque", None)) and hasattr(controller, "integrates")):
        raise PmfcTypeError(f"controller must be a pmfc.control.JointPID or FuzzyPD, got "
                            f"{type(controller).__name__} {controller!r:.60}")
    if getattr(controller, "n_joints", J) != J:
        raise PmfcValueError(f"controller has {controller.n_joints} joints; orthosis {orthosis.name!r} has {J} "
                             f"{list(orthosis.coordinates)}")
    if not callable(trajectory):
        raise PmfcTypeError(f"trajectory must be a callable t -> (q_d, qd_d, qdd_d), got {type(trajectory).__name__}")
    _solver(method, rtol, atol)
    gravity_compensation = flag(gravity_compensation, "gravity_compensation")
    activation = flag(activation, "activation")
    limit_torque = flag(limit_torque, "limit_torque")
    grid = _time_grid(positive(duration, "duration", "s"), positive(dt, "dt", "s"))
    step = float(grid[1] - grid[0]) if grid.size > 1 else float(dt)

    def desired(t: float) -> tuple[np.ndarray, np.ndarray]:
        try:
            qd_, vd_, _ = trajectory(t)
            a, b = np.asarray(qd_, float).reshape(-1), np.asarray(vd_, float).reshape(-1)
        except (TypeError, ValueError):
            raise PmfcValueError(f"trajectory(t) must give (q_d, qd_d, qdd_d), {J} numbers each; at t = {t:.4g} s "
                                 "it gave something else") from None
        if a.shape != (J,) or b.shape != (J,):
            raise PmfcValueError(f"trajectory(t) must give {J} angles and {J} velocities, got {a.shape}, {b.shape}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise PmfcValueError(f"trajectory gave a NaN or infinite angle or velocity at t = {t:.4g} s")
        return a, b

    Qd = np.stack([desired(float(x))[0] for x in grid])
    if q0 is None:
        start = Qd[0]
        orthosis.check_posture(start, "trajectory(0)")
    else:
        Q0, b0 = orthosis.check_posture(q0, "q0")
        if b0 and Q0.shape[0] != 1:
            raise PmfcValueError(f"q0 must be one posture, shape ({J},), got {Q0.shape[0]} frames")
        start = Q0[0]
    if activation:
        R, act = activated_reference(Qd, start)
    else:
        R, act = Qd.copy(), np.ones(Qd.shape, int)
    active = act != 0
    bounds = np.asarray(orthosis.torque_bounds, float)
    lo, hi = (bounds[:, 0], bounds[:, 1]) if limit_torque else (np.full(J, -np.inf), np.full(J, np.inf))
    sk = orthosis.skeleton
    integrates = bool(controller.integrates)

    def signals(t: float, y: np.ndarray) -> tuple[np.ndarray, ...]:
        q, qd, z = y[:J], y[J:2 * J], y[2 * J:]
        k = min(int(t / step + 1e-9), grid.size - 1)
        q_d, v_d = desired(t)
        ref = np.where(active[k], q_d, R[k])
        vref = np.where(active[k], v_d, 0.0)
        e, ed = ref - q, vref - qd
        tau_c = _controller_torque(controller, e, ed, z if integrates else None, J)
        g = sk.gravity_torque(q) if gravity_compensation else np.zeros(J)
        tau = np.clip(tau_c + g, lo, hi)
        return e, tau_c, g, tau

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:J], y[J:2 * J]
        e, _, _, tau = signals(t, y)
        M, h = sk.mass_matrix(q), sk.nonlinear_effects(q, qd)
        return np.concatenate([qd, np.linalg.solve(M, tau - h), e if integrates else np.zeros(0)])

    _, v0 = desired(0.0)
    y0 = np.concatenate([start, v0 if q0 is None else np.zeros(J), np.zeros(J if integrates else 0)])
    sol = solve_ivp(rhs, (float(grid[0]), float(grid[-1])), y0, method=method, t_eval=grid, rtol=rtol, atol=atol,
                    max_step=step)
    if not sol.success:
        raise RuntimeError(f"the integrator failed at t = {sol.t[-1]:.4g} s: {sol.message}")
    Y = sol.y.T
    Q, V = Y[:, :J], Y[:, J:2 * J]
    out = (Q < orthosis.ranges[:, 0] - 1e-9) | (Q > orthosis.ranges[:, 1] + 1e-9)
    if out.any():
        t_i, j = np.argwhere(out)[0]
        raise RangeOfMotionError(orthosis.coordinates[j], Q[t_i, j], *orthosis.ranges[j], time=float(grid[t_i]),
                                 argument="the motion")
    parts = [signals(float(t), y) for t, y in zip(grid, Y, strict=True)]
    tau_c = np.stack([p[1] for p in parts])
    grav = np.stack([p[2] for p in parts])
    tau = np.stack([p[3] for p in parts])
    with np.errstate(invalid="ignore"):  # inf bounds: never at them
        sat = (np.isfinite(lo) & (tau <= lo + 1e-12 * np.maximum(1.0, np.abs(lo)))) | (
            np.isfinite(hi) & (tau >= hi - 1e-12 * np.maximum(1.0, np.abs(hi))))
    return JointSimulationResult(
        t=readonly(grid), coordinates=tuple(orthosis.coordinates), q=readonly(Q), qd=readonly(V),
        q_desired=readonly(Qd), q_reference=readonly(R), activation=readonly(act, int), error=readonly(Qd - Q),
        controller_torque=readonly(tau_c), gravity_torque=readonly(grav), torque=readonly(tau),
        saturated=readonly(sat, bool),
    )


# -- a model wearing a DH exoskeleton (pmfc.coupling.WornExoskeleton) -----------------------
@dataclass(frozen=True, eq=False)
class WornSimulationResult:
    """A simulated hold of a model wearing an exoskeleton (:func:`simulate_worn`; arrays read-only).

    Attributes
    ----------
    t : ndarray, shape (T,)
        Output times [s].
    coordinates : tuple of str
        The model's coordinates: the columns of ``q`` and ``qd``.
    simulated : tuple of str
        The coordinates that moved (the exoskeleton's :attr:`~pmfc.coupling.WornExoskeleton.driven`);
        the others were held.
    joints : tuple of str
        The exoskeleton's joints: the columns of the ``(T, 4)`` arrays.
    muscles : tuple of str
        The columns of ``muscle_forces``.
    q, qd : ndarray, shape (T, M)
        Model angles [rad] and velocities [rad/s].
    q_exoskeleton : ndarray, shape (T, 4)
        The exoskeleton's angles ``phi(q)`` [rad].
    q_reference : ndarray, shape (4,)
        What its controller held [rad].
    error : ndarray, shape (T, 4)
        ``q_reference - q_exoskeleton`` [rad].
    controller_torque, motor_command, motor_torque : ndarray, shape (T, 4)
        The controller's output, what the motors were asked for (feedforward, the
        exoskeleton's weight and the controller) and what they gave (clipped) [N·m].
    saturated : ndarray of bool, shape (T, 4)
    muscle_forces : ndarray, shape (T, N)
        The muscle forces that drove the model [N].
    muscle_torque_error : float
        The largest error [N·m] of the linearised muscle torque (``A(q0) f + K (q - q0)``)
        against ``A(q) f`` evaluated exactly, at the five output frames furthest from
        ``q0`` and the last.
    interaction_torque : ndarray, shape (T, M)
        What the exoskeleton applied to the model [N·m], model order:
        ``J^T (tau_m - h_e - M_e qdd_e)``.
    stopped : str or None
        Why the run stopped early (``on_range="stop"``): a range left or the integrator's
        failure; ``None`` when it ran to the end.
    """

    t: np.ndarray
    coordinates: tuple[str, ...]
    simulated: tuple[str, ...]
    joints: tuple[str, ...]
    muscles: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    q_exoskeleton: np.ndarray
    q_reference: np.ndarray
    error: np.ndarray
    controller_torque: np.ndarray
    motor_command: np.ndarray
    motor_torque: np.ndarray
    saturated: np.ndarray
    muscle_forces: np.ndarray
    muscle_torque_error: float
    interaction_torque: np.ndarray
    stopped: str | None = None

    def metrics(self) -> TrackingMetrics:
        """RMSE, MAE [rad] and MAT of the motor torque [N·m] per exoskeleton joint."""
        return tracking_metrics(self.error, self.motor_torque, coordinates=self.joints)


#: The methods of :func:`scipy.integrate.solve_ivp`.
_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


def _solver(method: Any, rtol: Any, atol: Any) -> None:
    """solve_ivp's ``method``, ``rtol`` and ``atol`` checked, naming each."""
    if method not in _IVP_METHODS:
        raise PmfcValueError(f"method must be one of {_IVP_METHODS} (scipy.integrate.solve_ivp), got {method!r:.40}")
    positive(rtol, "rtol", "-")
    positive(atol, "atol", "state units")


def _controller_torque(controller: Any, e: np.ndarray, ed: np.ndarray, z: Any, n: int) -> np.ndarray:
    """The controller's output, checked: ``n`` finite torques."""
    out = np.asarray(controller.torque(e, ed, z), float)
    if out.shape != (n,) or not np.all(np.isfinite(out)):
        raise PmfcValueError(f"the controller returned {out.shape} {out!r:.60} for {n} joints; it must give {n} "
                             "finite torques [N·m]")
    return out


def _second_difference(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``d²/ds² f(x + s v)`` at ``s = 0`` by central differences (a step of about 1e-4 rad along ``v``)."""
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return np.zeros_like(f(x))
    s = 1e-4 / n
    return (f(x + s * v) - 2.0 * f(x) + f(x - s * v)) / (s * s)


def simulate_worn(
    worn: Any,
    q0: Any,
    *,
    duration: float,
    controller: Any,
    muscle_forces: Any = None,
    hand_force: Any = None,
    external_torque: Any = None,
    feedforward: Any = None,
    q_reference: Any = None,
    dt: float = 0.01,
    limit_torque: bool = True,
    on_range: str = "raise",
    method: str = "RK45",
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> WornSimulationResult:
    r"""Simulate a model wearing an exoskeleton, holding a posture (what :func:`pmfc.check` runs).

    The exoskeleton's angles are ``q_e = phi(q)`` (:class:`pmfc.coupling.WornExoskeleton`),
    so ``qd_e = J qd`` and ``qdd_e = J qdd + c`` with ``c = d²/ds² phi(q + s qd)`` (the
    velocity product, by central differences). Its motors apply
    ``tau_m = clip(tau_ff + G_e(q_e) + tau_c, bounds)`` with ``tau_c`` the controller's
    output on ``e = q_ref - q_e``, and by virtual work the coupled dynamics of the
    simulated coordinates are

    .. math:: (M_h + J^T M_e J)\,\ddot q = A(q) f + J_{hand}^T F + \tau_{ext} - h_h(q, \dot q)
              + J^T \big(\tau_m - h_e(q_e, \dot q_e) - M_e c\big)

    (Pinocchio for both models). The coordinates the exoskeleton does not move (the
    forearm's rotation, the wrist) are held at ``q0``: the wearer's own control, which a
    plan's constant muscle forces do not model. The muscle torque ``A(q) f`` is
    linearised about ``q0`` (``A(q0) f + K (q - q0)``, ``K`` by central differences; a
    wrapping path costs milliseconds per posture), exact to second order in the drift;
    ``result.muscle_torque_error`` is its error against the exact torque at the frames
    furthest from ``q0``.

    Parameters
    ----------
    worn : WornExoskeleton
        The model and the exoskeleton on it.
    q0 : array_like, shape (M,)
        The posture to start from and hold [rad], model order.
    duration : float
        [s].
    controller : JointPID or FuzzyPD
        The exoskeleton's feedback controller.
    muscle_forces : array_like, shape (N,), optional
        Constant muscle forces [N] (a plan's forces); zero by default.
    hand_force : array_like, shape (3,), optional
        Force of the environment on the hand [N], world frame.
    external_torque : array_like, shape (M,), optional
        A constant joint torque of the environment on the model [N·m] (a load given as
        joint torques), model order.
    feedforward : array_like, shape (4,), optional
        Motor feedforward ``tau_ff`` [N·m] (a plan's exoskeleton torques); zero by default.
    q_reference : array_like, shape (4,), optional
        The exoskeleton angles to hold [rad]; ``phi(q0)`` by default.
    dt : float
        Output period [s].
    limit_torque : bool
        Clip the motor torques to the exoskeleton's torque bounds.
    on_range : {"raise", "stop"}
        When the motion leaves a model or exoskeleton range, or the integrator fails:
        raise, or return the frames before it (``result.stopped`` says why).
    method, rtol, atol : str, float, float
        :func:`scipy.integrate.solve_ivp` settings.

    Returns
    -------
    WornSimulationResult

    Raises
    ------
    RangeOfMotionError
        With ``on_range="raise"``, if the motion leaves a model or exoskeleton range
        (naming the joint and the time).
    RuntimeError
        With ``on_range="raise"``, if the integrator fails.
    """
    from scipy.integrate import solve_ivp

    from .coupling import WornExoskeleton

    if not isinstance(worn, WornExoskeleton):
        raise PmfcTypeError(f"worn must be a pmfc.coupling.WornExoskeleton (orthosis.attach(model) of a DH "
                            f"exoskeleton), got {type(worn).__name__} {worn!r:.60}")
    if not (callable(getattr(controller, "torque", None)) and hasattr(controller, "integrates")):
        raise PmfcTypeError(f"controller must be a pmfc.control.JointPID or FuzzyPD, got "
                            f"{type(controller).__name__} {controller!r:.60}")
    if getattr(controller, "n_joints", 4) != 4:
        raise PmfcValueError(f"controller has {controller.n_joints} joints; the exoskeleton has 4")
    model, exo = worn.model, worn.orthosis
    sk = model.skeleton
    if on_range not in RANGE_POLICIES:
        raise PmfcValueError(f"on_range must be one of {RANGE_POLICIES}, got {on_range!r:.40}")
    _solver(method, rtol, atol)
    limit_torque = flag(limit_torque, "limit_torque")
    duration = positive(duration, "duration", "s")
    dt = positive(dt, "dt", "s")
    Q0, batch = model.check_posture(q0, "q0")
    if batch:
        raise PmfcValueError(f"q0 must be one posture, shape ({model.n_coordinates},), got {Q0.shape[0]} frames")
    x0 = Q0[0]
    N, M = model.n_muscles, model.n_coordinates
    f = np.zeros(N) if muscle_forces is None else finite_array(muscle_forces, "muscle_forces", (N,), "N")
    if np.any(f < 0):
        j = int(np.argmax(f < 0))
        raise PmfcValueError(f"muscle_forces must be >= 0 [N] (muscles pull); {model.muscles[j]!r} has {f[j]}")
    ff = np.zeros(4) if feedforward is None else finite_array(feedforward, "feedforward", (4,), "N·m")
    ext = np.zeros(M) if external_torque is None else finite_array(external_torque, "external_torque", (M,), "N·m")
    F_hand = None
    if hand_force is not None:
        F_hand = finite_array(hand_force, "hand_force", (3,), "N")
        if sk.hand_frame is None:
            raise PmfcValueError(f"model {model.name!r} has no hand point, so hand_force cannot be applied")
    ref = worn.exoskeleton_angles(x0) if q_reference is None else finite_array(q_reference, "q_reference", (4,), "rad")
    idx = np.array([model.coordinate_index(c) for c in worn.driven])
    b = np.asarray(exo.torque_bounds, float)
    lo, hi = (b[:, 0], b[:, 1]) if limit_torque else (np.full(4, -np.inf), np.full(4, np.inf))
    integrates = bool(controller.integrates)
    grid = _time_grid(float(duration), float(dt))
    n = idx.size
    paths = model.paths

    def muscle_torque(q: np.ndarray) -> np.ndarray:
        return paths.moment_arms(q[None])[0] @ f

    # The muscle torque A(q) f, linearised about q0 (a wrapping path costs milliseconds per
    # posture): tau_0 + K (q - q0), K by central differences; checked exactly afterwards.
    tau0 = muscle_torque(x0)
    K = np.zeros((M, n))
    for j, k in enumerate(idx):
        e = np.zeros(M)
        e[k] = 1e-6
        K[:, j] = (muscle_torque(x0 + e) - muscle_torque(x0 - e)) / 2e-6

    def full(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, qd = x0.copy(), np.zeros(M)
        q[idx], qd[idx] = y[:n], y[n:2 * n]
        return q, qd

    def signals(y: np.ndarray) -> dict[str, np.ndarray]:
        q, qd = full(y)
        qe = worn._angles(q)
        J = worn._jacobian(q)  # unchecked: the range check comes after the integration
        ve = J @ qd
        e, ed = ref - qe, -ve
        z = y[2 * n:2 * n + 4] if integrates else None
        tau_c = _controller_torque(controller, e, ed, z, 4)
        command = ff + exo.skeleton.gravity_torque(qe) + tau_c
        return {"q": q, "qd": qd, "qe": qe, "J": J, "ve": ve, "e": e, "tau_c": tau_c, "command": command,
                "tau_m": np.clip(command, lo, hi)}

    def accelerations(s: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """``qdd`` of the simulated coordinates and the torque the exoskeleton applies to the model."""
        q, qd, J = s["q"], s["qd"], s["J"]
        Me, he = exo.mass_and_effects(s["qe"], s["ve"])
        c = _second_difference(worn._angles, q, qd)
        Mc = sk.mass_matrix(q) + J.T @ Me @ J
        tau = tau0 + K @ (q[idx] - x0[idx]) - sk.nonlinear_effects(q, qd) + ext + J.T @ (s["tau_m"] - he - Me @ c)
        if F_hand is not None:
            tau = tau + sk.hand_jacobian(q).T @ F_hand
        qdd = np.linalg.solve(Mc[np.ix_(idx, idx)], tau[idx])
        full_qdd = np.zeros(M)
        full_qdd[idx] = qdd
        return qdd, J.T @ (s["tau_m"] - he - Me @ (J @ full_qdd + c))

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        s = signals(y)
        qdd, _ = accelerations(s)
        return np.concatenate([s["qd"][idx], qdd, s["e"] if integrates else np.zeros(0)])

    y0 = np.concatenate([x0[idx], np.zeros(n), np.zeros(4 if integrates else 0)])
    sol = solve_ivp(rhs, (float(grid[0]), float(grid[-1])), y0, method=method, t_eval=grid, rtol=rtol, atol=atol,
                    max_step=float(dt))
    stopped = None
    if not sol.success:
        stopped = f"the integrator failed at t = {sol.t[-1]:.4g} s: {sol.message}"
        if on_range == "raise":
            raise RuntimeError(stopped)
    Y = sol.y.T
    rows = [signals(y) for y in Y]
    # the first output frame outside a model or exoskeleton range, if any (the earlier of the two)
    first: tuple[int, str, float, np.ndarray] | None = None
    for names, X, ranges in ((model.coordinates, np.stack([r["q"] for r in rows]), model.ranges),
                             (exo.coordinates, np.stack([r["qe"] for r in rows]), exo.ranges)):
        out = (X < ranges[:, 0] - 1e-9) | (X > ranges[:, 1] + 1e-9)
        if out.any():
            k, j = np.argwhere(out)[0]
            if first is None or k < first[0]:
                first = (int(k), names[j], float(X[k, j]), ranges[j])
    if first is not None:
        k, joint, value, bounds = first
        err = RangeOfMotionError(joint, value, *bounds, time=float(sol.t[k]), argument="the simulated hold")
        if on_range == "raise":
            raise err
        stopped, rows, Y = str(err), rows[:k], Y[:k]
    if not rows:  # out of range at once: keep the start, for the record
        rows, Y = [signals(y0)], y0[None]
    grid = np.asarray(sol.t[:len(rows)], float)
    inter = np.stack([accelerations(r)[1] for r in rows])
    Q = np.stack([r["q"] for r in rows])
    tau_m = np.stack([r["tau_m"] for r in rows])
    with np.errstate(invalid="ignore"):
        sat = (np.isfinite(lo) & (tau_m <= lo + 1e-12 * np.maximum(1.0, np.abs(lo)))) | (
            np.isfinite(hi) & (tau_m >= hi - 1e-12 * np.maximum(1.0, np.abs(hi))))
    # The linearisation's error, exactly, at the frames furthest from q0 (and the last).
    far = np.unique(np.append(np.argsort(np.abs(Q[:, idx] - x0[idx]).max(axis=1))[-5:], Q.shape[0] - 1))
    lin_err = max(float(np.abs(muscle_torque(Q[k]) - tau0 - K @ (Q[k, idx] - x0[idx])).max()) for k in far)
    return WornSimulationResult(
        t=readonly(grid), coordinates=tuple(model.coordinates), simulated=tuple(worn.driven),
        joints=tuple(exo.coordinates), muscles=tuple(model.muscles), q=readonly(Q),
        qd=readonly(np.stack([r["qd"] for r in rows])), q_exoskeleton=readonly(np.stack([r["qe"] for r in rows])),
        q_reference=readonly(ref), error=readonly(np.stack([r["e"] for r in rows])),
        controller_torque=readonly(np.stack([r["tau_c"] for r in rows])),
        motor_command=readonly(np.stack([r["command"] for r in rows])), motor_torque=readonly(tau_m),
        saturated=readonly(sat, bool), muscle_forces=readonly(np.tile(f, (grid.size, 1))),
        muscle_torque_error=lin_err, interaction_torque=readonly(inter), stopped=stopped,
    )
