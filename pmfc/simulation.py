"""Simulation of the coupled arm + orthosis under the PID computed-torque controller.

:func:`simulate` integrates the rigidly coupled system (:class:`pmfc.coupling.AttachedOrthosis`)
with the orthosis under eq. 3 (:func:`pmfc.control.computed_torque`) in its modes, the arm
driven by given muscle forces, and the environment by a hand force and/or an external
joint torque; the motors may add a feedforward torque to the controller's (what
:func:`pmfc.check` uses to deliver a plan's assist). :func:`feedforward_muscle_forces`
gives the muscle forces of a wearer who does the exercise in the modes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._common import as_frames, readonly
from .control import PIDGains, TrackingMetrics, schedule, tracking_metrics
from .coupling import AttachedOrthosis
from .errors import PmfcValueError, RangeOfMotionError

__all__ = ["feedforward_muscle_forces", "SimulationResult", "simulate", "RANGE_POLICIES", "INTERPOLATIONS"]

#: What :func:`simulate` does when the motion leaves a range of motion (``on_range=``).
RANGE_POLICIES = ("raise", "stop")
#: How :func:`simulate` interpolates per-frame inputs between output frames (``interpolation=``).
INTERPOLATIONS = ("linear", "cubic")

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
    error, error_rate, error_integral : ndarray, shape (T, J)
        ``e = q_d - q`` [rad], ``ed`` [rad/s], ``int e dt`` [rad·s].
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
        the orthosis' own links take (rigid coupling).
    muscle_forces : ndarray, shape (T, N)
        The arm's muscle forces [N].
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
            raise PmfcValueError(f"no frame in the window [{start}, {end}) s")
        return tracking_metrics(self.error[m], self.motor_torque[m], coordinates=self.coordinates)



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
    """
    if on_range not in RANGE_POLICIES:
        raise PmfcValueError(f"on_range must be one of {RANGE_POLICIES}, got {on_range!r}")
    gains = gains if gains is not None else PIDGains.critically_damped(n_joints=2)
    dyn = _Dynamics.build(system, exercise, gains, duration, dt, modes, interpolation, limit_torque,
                          muscle_forces=muscle_forces, motor_feedforward=motor_feedforward,
                          external_torque=external_torque, hand_force=hand_force)
    y0 = _initial_state(system, exercise, q0, qd0)
    run = _integrate(dyn, y0, float(duration), on_range, method=method, rtol=rtol, atol=atol,
                     max_step=float(dt) if max_step is None else max_step)
    return _result(dyn, run)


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

    def state(self, t: float, y: np.ndarray, k: float, A_q: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """``(qdd, e, tau, tau_ff, command, tau_m, interaction, f, tau_ext)`` at one state (``A_q``: A(q) if known)."""
        M_, idx, sk, g = self.M, self.idx, self.sk, self.gains
        q, qd, eps = y[:M_], y[M_:2 * M_], y[2 * M_:]
        qo, vo = q[idx], qd[idx]
        Mo, ho = self.orth.mass_and_effects(qo, vo)
        q_d, v_d, a_d = self.exercise(t)
        e, ed = q_d - qo, v_d - vo
        tau = Mo @ (a_d + g.kp * e + g.kv * ed + g.ki * eps) + ho
        ff = self.feedforward(t, q, qd) if self.feedforward is not None else self.zero_j
        command = k * tau + ff
        tau_m = np.clip(command, -self.limits, self.limits)
        f = self.forces(t, q, qd) if self.forces is not None else self.zero_n
        ext = self.external(t, q, qd) if self.external is not None else self.zero_m
        Mc = sk.mass_matrix(q)
        Mc[self.oo] += Mo
        rhs_tau = ext - sk.nonlinear_effects(q, qd)
        rhs_tau[idx] += tau_m - ho
        if self.forces is not None:
            rhs_tau += (self.paths.moment_arms(q[None])[0] if A_q is None else A_q) @ f
        if self.hand_force is not None:
            rhs_tau += sk.hand_jacobian(q).T @ self.hand_force
        qdd = np.linalg.solve(Mc, rhs_tau)
        return qdd, e, tau, ff, command, tau_m, tau_m - Mo @ qdd[idx] - ho, f, ext

    def rhs(self, k: float) -> Callable[[float, np.ndarray], np.ndarray]:
        """``dy/dt = (qd, qdd, e)`` under the mode gain ``k``, for :func:`scipy.integrate.solve_ivp`."""
        M_ = self.M

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            qdd, e, *_ = self.state(t, y, k)
            return np.concatenate([y[M_:2 * M_], qdd, e])
        return rhs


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
    Qs, Vs, Es = Y[:, :M_], Y[:, M_:2 * M_], Y[:, 2 * M_:]
    k_t = _gain_at(dyn.times, dyn.mode_gains, grid)
    qd_t, vd_t, ad_t = (np.atleast_2d(x) for x in dyn.exercise(grid))
    A = dyn.paths.moment_arms(Qs)
    at_frames = [dyn.state(float(t), Y[n], float(k_t[n]), A[n]) for n, t in enumerate(grid)]
    qdd, _, tau_c, tau_ff, command, tau_m, inter, Fm, ext = (np.array(x) for x in zip(*at_frames, strict=True))
    ro = readonly
    return SimulationResult(
        t=ro(grid), coordinates=system.coordinates, model_coordinates=model.coordinates,
        muscles=model.muscles, q=ro(Qs), qd=ro(Vs), qdd=ro(qdd), q_desired=ro(qd_t),
        qd_desired=ro(vd_t), qdd_desired=ro(ad_t), error=ro(qd_t - Qs[:, idx]),
        error_rate=ro(vd_t - Vs[:, idx]), error_integral=ro(Es), gain=ro(k_t),
        controller_torque=ro(tau_c), feedforward_torque=ro(tau_ff), motor_command=ro(command),
        motor_torque=ro(tau_m), saturated=ro(np.abs(command) > dyn.limits, bool), interaction_torque=ro(inter),
        muscle_forces=ro(Fm), muscle_torque=ro(np.einsum("tij,tj->ti", A, Fm)), external_torque=ro(ext),
        switch_times=tuple(float(x) for x in dyn.times), modes=dyn.labels, gains=dyn.gains, nfev=run.nfev,
        stopped=run.stopped,
    )
