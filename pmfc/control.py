"""Control of the orthosis (Ödemiş & Baysal 2018, eq. 3): exercises, PID computed torque, modes, metrics.

Control (:func:`computed_torque`): PID computed torque on the orthosis' own model,
``tau = M_o(q) (qdd_d + Kp e + Kv ed + Ki int e) + V_o(q, qd) qd + G_o(q)`` with
``e = q_d - q``. Modes (:class:`Mode`) scale it: ``tau_motor = k tau`` with ``k = 1``
(normal), ``k > 1`` (assistive) or ``k < 1`` (resistive), five levels each
(:data:`ASSISTIVE_GAINS`, :data:`RESISTIVE_GAINS`), switched at given times (the
paper's ``t1``, ``t2``). The desired motion is any callable
``exercise(t) -> (q_d, qd_d, qdd_d)``, for example a :class:`SinusoidalExercise`;
:func:`schedule` turns a list of modes into switch times and gains.
:func:`tracking_metrics` gives the metrics of Ali & Tokhi (RMSE, maximum absolute
error, maximum absolute torque) per joint. :func:`pmfc.simulation.simulate` runs the
controller on the coupled arm + orthosis. :class:`MusclePID` is the wearer's side: the
paper's four muscle-group PIDs (its Fig. 5) that turn the arm's tracking error into
muscle activations (the closed loop of :func:`pmfc.simulation.simulate`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._common import broadcast_frames, finite_array, readonly
from .errors import PmfcTypeError, PmfcValueError
from .orthosis import Orthosis

__all__ = [
    "ASSISTIVE_GAINS",
    "RESISTIVE_GAINS",
    "DEFAULT_BANDWIDTH",
    "SinusoidalExercise",
    "PIDGains",
    "computed_torque",
    "Mode",
    "schedule",
    "TrackingMetrics",
    "tracking_metrics",
    "JointPID",
    "ALI_TOKHI_PID",
    "FuzzyPD",
    "ALI_TOKHI_RULES",
    "FUZZY_LABELS",
    "joint_activation",
    "activated_reference",
    "MuscleGroup",
    "ODEMIS_GROUPS",
    "MusclePID",
    "ForceTracking",
]

#: Mode gains of the five assistive levels (level 1 .. 5): pmfc's choice, the paper gives
#: no values (only "larger than 1").
ASSISTIVE_GAINS: tuple[float, ...] = (1.1, 1.2, 1.3, 1.4, 1.5)
#: Mode gains of the five resistive levels (level 1 .. 5): pmfc's choice, the paper gives
#: no values (only "less than 1").
RESISTIVE_GAINS: tuple[float, ...] = (0.9, 0.8, 0.7, 0.6, 0.5)
#: Default closed-loop bandwidth of the PID computed-torque controller [rad/s]
#: (:meth:`PIDGains.critically_damped`).
DEFAULT_BANDWIDTH = 20.0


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
                raise PmfcValueError(f"{name} must be finite numbers, one per joint, got {a!r}")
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
                raise PmfcValueError(f"{name} must be finite non-negative gains, got {a!r}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        # Routh-Hurwitz for s^3 + kv s^2 + kp s + ki: kv, kp, ki > 0 and kv kp > ki (ki = 0: kv, kp > 0).
        if np.any(self.kv * self.kp <= self.ki) or np.any(self.kp <= 0) or np.any(self.kv <= 0):
            raise PmfcValueError("unstable gains: need kp > 0, kv > 0 and kv * kp > ki (Routh-Hurwitz)")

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
            raise PmfcValueError(f"bandwidth must be a positive number [rad/s], got {bandwidth}")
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

    def frames(x: Any, name: str) -> np.ndarray:
        return broadcast_frames(x, T, 2, name, orthosis.coordinates)

    M = orthosis.mass_matrix(Q)
    h = orthosis.nonlinear_effects(Q, frames(qd, "qd"))
    a = (
        frames(qdd_desired, "qdd_desired") + gains.kp * frames(error, "error")
        + gains.kv * frames(error_rate, "error_rate") + gains.ki * frames(error_integral, "error_integral")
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
                raise PmfcValueError(f"normal mode has no level, got level {self.level}")
        elif self.kind in ("assistive", "resistive"):
            if isinstance(self.level, bool) or not isinstance(self.level, int | np.integer) \
                    or not 1 <= self.level <= 5:
                raise PmfcValueError(f"{self.kind} mode needs a level 1..5, got {self.level!r}")
        else:
            raise PmfcValueError(f"mode kind must be 'normal', 'assistive' or 'resistive', got {self.kind!r}")

    @classmethod
    def normal(cls) -> Mode:
        """Normal mode (gain 1)."""
        return cls("normal", 0)

    @classmethod
    def assistive(cls, level: int) -> Mode:
        """Assistive mode: the motors give more than the controller asks.

        Parameters
        ----------
        level : int
            1 to 5; gain :data:`ASSISTIVE_GAINS` ``[level - 1]`` (1.1 to 1.5).

        Returns
        -------
        Mode
        """
        return cls("assistive", level)

    @classmethod
    def resistive(cls, level: int) -> Mode:
        """Resistive mode: the motors give less than the controller asks, the wearer the rest.

        Parameters
        ----------
        level : int
            1 to 5; gain :data:`RESISTIVE_GAINS` ``[level - 1]`` (0.9 down to 0.5).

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


def schedule(modes: Any, duration: float) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """A mode schedule as switch times, mode gains and labels (what :func:`pmfc.simulation.simulate` runs).

    Parameters
    ----------
    modes : sequence of (float, Mode or float), or None
        ``[(t, Mode or gain), ...]``: each entry starts at its time [s] (increasing,
        within ``[0, duration]``); a gain is a dimensionless number >= 0. Normal mode
        (gain 1) before the first entry; ``None`` or empty: normal mode throughout.
    duration : float
        The simulated time [s] the switch times must lie in.

    Returns
    -------
    times : ndarray, shape (S,)
        Switch times [s], increasing, the first 0.
    gains : ndarray, shape (S,)
        The mode gain from each switch time on (dimensionless).
    labels : tuple of str
        Each mode as text (``"normal"``, ``"assistive 3 (gain 1.3)"``, ``"gain 1.2"``).

    Raises
    ------
    ValueError
        For an entry that is not a pair, not a Mode or gain, a negative or non-finite
        gain, a time outside ``[0, duration]`` or times that do not increase.
    """
    if modes is None:
        return np.zeros(1), np.ones(1), ("normal",)
    times: list[float] = []
    gains: list[float] = []
    labels: list[str] = []
    for k, entry in enumerate(modes):
        try:
            t, m = entry
        except (TypeError, ValueError):
            raise PmfcValueError(f"modes[{k}] must be a pair (time [s], Mode or gain), got {entry!r}") from None
        t = float(t)
        if isinstance(m, Mode):
            g, label = m.gain, str(m)
        elif isinstance(m, int | float) and not isinstance(m, bool):
            g, label = float(m), f"gain {float(m):g}"
        else:
            raise PmfcValueError(f"modes[{k}]: expected a Mode or a gain, got {m!r}")
        if not (math.isfinite(g) and g >= 0):
            raise PmfcValueError(f"modes[{k}]: the gain must be finite and >= 0, got {g}")
        if not (math.isfinite(t) and 0 <= t <= duration):
            raise PmfcValueError(f"modes[{k}]: switch time {t} s is outside the simulation [0, {duration}] s")
        if times and t <= times[-1]:
            raise PmfcValueError(f"modes[{k}]: switch times must increase, got {t} s after {times[-1]} s")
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
        raise PmfcValueError(f"error must have shape (T, J) with T >= 1, got {E.shape}")
    if Tq.shape != E.shape:
        raise PmfcValueError(f"torque must have the shape of error {E.shape}, got {Tq.shape}")
    if not (np.all(np.isfinite(E)) and np.all(np.isfinite(Tq))):
        raise PmfcValueError("error and torque must be finite")
    names = tuple(coordinates) if coordinates is not None else tuple(f"q{i}" for i in range(E.shape[1]))
    if len(names) != E.shape[1]:
        raise PmfcValueError(f"coordinates has {len(names)} names for {E.shape[1]} joints")
    return TrackingMetrics(
        names, readonly(np.sqrt(np.mean(E**2, axis=0))), readonly(np.max(np.abs(E), axis=0)),
        readonly(np.max(np.abs(Tq), axis=0)), int(E.shape[0]),
    )



# -- independent-joint controllers (Ali & Tokhi) ----------------------------------------
def _per_joint(x: Any, name: str, unit: str, n: int | None = None, *, positive: bool = False) -> np.ndarray:
    """A per-joint gain vector, validated (a scalar is broadcast to ``n`` joints)."""
    if isinstance(x, (bool, np.bool_, str, bytes)):
        raise PmfcTypeError(f"{name} must be numbers [{unit}], got {type(x).__name__} {x!r:.60}")
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise PmfcTypeError(f"{name} must be numbers [{unit}], got {type(x).__name__} {x!r:.60}") from None
    if a.ndim == 0 and n is not None:
        a = np.full(n, float(a))
    if a.ndim != 1 or a.size == 0 or (n is not None and a.size != n):
        want = f"{n} entries" if n is not None else "one entry per joint"
        raise PmfcValueError(f"{name} must have {want} [{unit}], got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0) or (positive and np.any(a == 0)):
        kind = "positive" if positive else "non-negative"
        raise PmfcValueError(f"{name} must be finite and {kind} [{unit}], got {a.tolist()}")
    return readonly(a)


def _joint_inputs(x: Any, name: str, n: int) -> np.ndarray:
    """A controller input of shape (..., n): finite floats, or a PmfcValueError naming it."""
    try:
        if isinstance(x, (str, bytes)):
            raise TypeError
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise PmfcValueError(f"{name} must be numbers of shape (..., {n}), got {x!r:.60}") from None
    if a.ndim == 0 or a.shape[-1] != n:
        raise PmfcValueError(f"{name} must have {n} entries per sample (one per joint), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PmfcValueError(f"{name} has a NaN or infinite entry")
    return a


@dataclass(frozen=True, eq=False)
class JointPID:
    r"""Independent-joint PID (Ali & Tokhi's baseline): one PID per joint on its own error.

    .. math:: \tau_j = k_{p,j} e_j + k_{i,j} \int_0^t e_j\,dt + k_{d,j} \dot e_j,
              \qquad e = q_{ref} - q

    Parameters
    ----------
    kp : array_like, shape (J,)
        Proportional gains [N·m/rad].
    ki : array_like, shape (J,)
        Integral gains [N·m/(rad·s)].
    kd : array_like, shape (J,)
        Derivative gains [N·m·s/rad].

    Notes
    -----
    The paper's Table III (:data:`ALI_TOKHI_PID`) prints no units; its errors are all
    in degrees, and pmfc reads the gains per degree (:meth:`per_degree`).
    """

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray

    def __post_init__(self) -> None:
        kp = _per_joint(self.kp, "kp", "N·m/rad")
        n = kp.size
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "ki", _per_joint(self.ki, "ki", "N·m/(rad·s)", n))
        object.__setattr__(self, "kd", _per_joint(self.kd, "kd", "N·m·s/rad", n))

    @classmethod
    def per_degree(cls, kp: Any, ki: Any, kd: Any) -> JointPID:
        """A PID from gains on errors in degrees: [N·m/°], [N·m/(°·s)], [N·m·s/°] (× 180/π to SI)."""
        k = 180.0 / math.pi
        return cls(_per_joint(kp, "kp", "N·m/°") * k, _per_joint(ki, "ki", "N·m/(°·s)") * k,
                   _per_joint(kd, "kd", "N·m·s/°") * k)

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        return int(self.kp.size)

    #: The controller integrates the error (one state per joint).
    integrates = True

    def torque(self, error: Any, error_rate: Any, integral: Any = None) -> np.ndarray:
        """Joint torques [N·m] from errors ``e`` [rad], their rates [rad/s] and integrals [rad·s].

        Parameters
        ----------
        error, error_rate, integral : array_like, shape (..., J)
            ``e = q_ref - q``, ``de/dt`` and ``int e dt`` (``None``: zero).

        Returns
        -------
        ndarray, shape (..., J)
        """
        e = _joint_inputs(error, "error", self.n_joints)
        ed = _joint_inputs(error_rate, "error_rate", self.n_joints)
        z = 0.0 if integral is None else _joint_inputs(integral, "integral", self.n_joints)
        return self.kp * e + self.ki * z + self.kd * ed

    def __repr__(self) -> str:
        return f"JointPID(kp={self.kp.tolist()}, ki={self.ki.tolist()}, kd={self.kd.tolist()})"


#: Table III of Ali & Tokhi (Kp, Ki, Kd per joint J1..J4: 10/5.5/0.3, 1.0/0.5/0.5,
#: 1.0/0.5/0.5, 1.0/0.5/0.1), read as gains on errors in degrees.
ALI_TOKHI_PID = JointPID.per_degree((10.0, 1.0, 1.0, 1.0), (5.5, 0.5, 0.5, 0.5), (0.3, 0.5, 0.5, 0.1))

#: The five fuzzy sets, in order: index ``k`` is the value ``k - 2``.
FUZZY_LABELS: tuple[str, ...] = ("NB", "NS", "Z", "PS", "PB")


def _rules_from_table(text: str) -> np.ndarray:
    rows = [line.split() for line in text.strip().splitlines()]
    table = np.array([[FUZZY_LABELS.index(x) - 2 for x in row[1:]] for row in rows], dtype=int)
    assert [row[0] for row in rows] == list(FUZZY_LABELS) and table.shape == (5, 5)
    table.setflags(write=False)
    return table


#: Table II of Ali & Tokhi verbatim ("Construction of fuzzy rules"): rows the error ``e``,
#: columns its rate ``ė`` (both NB … PB), entries the output, as values NB…PB = -2…2.
#: It equals ``clip(-(i + j), -2, 2)``.
ALI_TOKHI_RULES: np.ndarray = _rules_from_table("""
NB  PB PB PB PS Z
NS  PB PB PS Z  NS
Z   PB PS Z  NS NB
PS  PS Z  NS NB NB
PB  Z  NS NB NB NB
""")

#: Width of the Gaussian sets centred at -1, -0.5, 0, 0.5, 1 whose neighbours cross at
#: membership 0.5 ("50 % overlap"): ``exp(-(0.25)² / (2 σ²)) = 0.5``.
FUZZY_SIGMA = 0.25 / math.sqrt(2.0 * math.log(2.0))


@dataclass(frozen=True, eq=False)
class FuzzyPD:
    r"""Fuzzy PD per joint (Ali & Tokhi): Mamdani max–min inference, centroid defuzzification.

    Each joint maps its normalised error and rate, ``x = clip(k_e (q - q_ref), -1, 1)``
    and ``y = clip(k_r (qd - qd_ref), -1, 1)`` (the paper's error is *actual minus
    desired*), through five Gaussian sets ``mu_k`` centred at ``c_k = -1, -0.5, 0, 0.5,
    1`` with ``sigma`` (:data:`FUZZY_SIGMA`: neighbours cross at 0.5) and the rule table
    ``R`` (:data:`ALI_TOKHI_RULES`): rule ``(a, b)`` fires with ``w_ab = min(mu_a(x),
    mu_b(y))`` (min as AND), clips the output set ``R_ab`` at ``w_ab`` (min implication),
    the rules are joined by max, and the output is the centroid over ``u`` in ``[-1, 1]``:

    .. math:: \mu(u) = \max_{a,b} \min(w_{ab}, \mu_{R_{ab}}(u)), \qquad
              s(x, y) = \frac{\int u\, \mu(u)\,du}{\int \mu(u)\,du}, \qquad
              \tau_j = k_{u,j}\, s(x_j, y_j)

    (the integrals those of the piecewise-linear interpolant of ``mu`` on ``resolution``
    points, as scikit-fuzzy's centroid).

    Parameters
    ----------
    error_scale : array_like, shape (J,)
        ``k_e`` [1/rad]: the error that saturates the input is ``1 / k_e``.
    rate_scale : array_like, shape (J,)
        ``k_r`` [s/rad].
    output_scale : array_like, shape (J,)
        ``k_u`` [N·m]: the torque at ``s = ±1`` (the surface reaches about ±0.83).
    rules : array_like of int, shape (5, 5), optional
        Rule table (rows error, columns rate, values -2…2); Table II by default.
    sigma : float, optional
        Width of the Gaussian sets (dimensionless, on the normalised universe), at least
        0.05.
    resolution : int, optional
        Points of the output universe for the centroid.

    Notes
    -----
    Table IV of the paper (the fuzzy controller's scaling gains) is missing from its
    text; :func:`pmfc.experiments.alitokhi` documents the default tuning it uses. The
    implementation is pmfc's own, vectorised over joints and samples (a simulation
    evaluates it at every integrator stage); ``tests/test_joint_control.py`` checks it
    against scikit-fuzzy's control system.
    """

    error_scale: np.ndarray
    rate_scale: np.ndarray
    output_scale: np.ndarray
    rules: np.ndarray = field(default_factory=lambda: ALI_TOKHI_RULES)
    sigma: float = FUZZY_SIGMA
    resolution: int = 201
    _u: np.ndarray = field(init=False, repr=False)
    _order: np.ndarray = field(init=False, repr=False)
    _labels: np.ndarray = field(init=False, repr=False)
    _starts: np.ndarray = field(init=False, repr=False)
    _centres: np.ndarray = field(init=False, repr=False)
    _out_mu: np.ndarray = field(init=False, repr=False)
    _weights: np.ndarray = field(init=False, repr=False)
    _moment_weights: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ke = _per_joint(self.error_scale, "error_scale", "1/rad", positive=True)
        n = ke.size
        object.__setattr__(self, "error_scale", ke)
        object.__setattr__(self, "rate_scale", _per_joint(self.rate_scale, "rate_scale", "s/rad", n))
        object.__setattr__(self, "output_scale", _per_joint(self.output_scale, "output_scale", "N·m", n))
        try:
            R = np.array(self.rules)
        except (TypeError, ValueError):
            raise PmfcValueError(f"rules must be a 5x5 table of integers -2..2, got {self.rules!r:.80}") from None
        if R.shape != (5, 5) or not np.issubdtype(R.dtype, np.integer) or np.abs(R).max() > 2:
            raise PmfcValueError(f"rules must be a 5x5 table of integers -2..2 (NB..PB), got {self.rules!r:.80}")
        R = R.astype(int)
        R.setflags(write=False)
        object.__setattr__(self, "rules", R)
        if isinstance(self.sigma, (bool, np.bool_)) or not (isinstance(self.sigma, (int, float, np.floating))
                                                           and math.isfinite(self.sigma) and self.sigma >= 0.05):
            raise PmfcValueError(f"sigma must be a number >= 0.05 (narrower sets leave gaps between the centres, "
                                 f"0.5 apart, where no rule fires), got {self.sigma!r:.60}")
        if isinstance(self.resolution, (bool, np.bool_)) or not isinstance(self.resolution, (int, np.integer)) \
                or self.resolution < 3:
            raise PmfcValueError(f"resolution must be an integer >= 3, got {self.resolution!r:.60}")
        flat = R.ravel() + 2
        order = np.argsort(flat, kind="stable")
        labels, starts = np.unique(flat[order], return_index=True)
        object.__setattr__(self, "_order", order)
        object.__setattr__(self, "_labels", labels)
        object.__setattr__(self, "_starts", starts)
        u = np.linspace(-1.0, 1.0, int(self.resolution))
        centres = np.linspace(-1.0, 1.0, 5)
        object.__setattr__(self, "_u", u)
        object.__setattr__(self, "_centres", centres)
        object.__setattr__(self, "_out_mu", np.exp(-((u[None, :] - centres[:, None]) ** 2) / (2 * self.sigma**2)))
        # Exact integrals of the piecewise-linear interpolant of mu on the grid:
        # int mu = sum h (mu0 + mu1) / 2, int u mu = sum h (u0 (2 mu0 + mu1) + u1 (mu0 + 2 mu1)) / 6.
        h = u[1] - u[0]
        w = np.full(u.size, h)
        w[0] = w[-1] = h / 2
        wu = np.empty(u.size)
        wu[1:-1] = h * (u[:-2] + 4 * u[1:-1] + u[2:]) / 6
        wu[0] = h * (2 * u[0] + u[1]) / 6
        wu[-1] = h * (u[-2] + 2 * u[-1]) / 6
        object.__setattr__(self, "_weights", w)
        object.__setattr__(self, "_moment_weights", wu)

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        return int(self.error_scale.size)

    #: A PD: no integral state.
    integrates = False

    def membership(self, x: Any) -> np.ndarray:
        """Memberships of a normalised input in the five sets NB … PB.

        Parameters
        ----------
        x : array_like
            Normalised input (clipped to [-1, 1]).

        Returns
        -------
        ndarray, shape ``x.shape + (5,)``
        """
        return self._membership(finite_array(x, "x"))

    def _membership(self, x: np.ndarray) -> np.ndarray:
        x = np.clip(x, -1.0, 1.0)
        return np.exp(-((x[..., None] - self._centres) ** 2) / (2 * self.sigma**2))

    def surface(self, x: Any, y: Any) -> np.ndarray:
        """The normalised control surface ``s(x, y)`` in [-1, 1] (paper's Fig. 8a), vectorised.

        Parameters
        ----------
        x, y : array_like, broadcastable
            Normalised error (actual - desired) and rate, clipped to [-1, 1].

        Returns
        -------
        ndarray
            The defuzzified output, shape of the broadcast inputs.
        """
        try:
            x, y = np.broadcast_arrays(finite_array(x, "x"), finite_array(y, "y"))
        except ValueError as e:
            if isinstance(e, PmfcValueError):
                raise
            raise PmfcValueError(f"x and y must broadcast together, got shapes {np.shape(x)} and "
                                 f"{np.shape(y)}") from None
        return self._surface(x, y)

    def _surface(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """:meth:`surface` of checked, broadcast inputs (the hot path)."""
        mx, my = self._membership(x), self._membership(y)
        w = np.minimum(mx[..., :, None], my[..., None, :]).reshape(x.shape + (25,))  # rule firing
        # max over the rules that share an output set: the rules sorted by label, reduced per label
        strength = np.zeros(x.shape + (5,))
        strength[..., self._labels] = np.maximum.reduceat(w[..., self._order], self._starts, axis=-1)
        mu = np.max(np.minimum(strength[..., :, None], self._out_mu), axis=-2)  # (..., U)
        area = mu @ self._weights
        return (mu @ self._moment_weights) / area

    def torque(self, error: Any, error_rate: Any, integral: Any = None) -> np.ndarray:
        """Joint torques [N·m] from ``e = q_ref - q`` [rad] and its rate [rad/s] (``integral`` unused).

        Parameters
        ----------
        error, error_rate : array_like, shape (..., J)
            Tracking error and its rate, pmfc's sign (reference minus actual).
        integral : ignored
            For the common controller interface.

        Returns
        -------
        ndarray, shape (..., J)
        """
        e = _joint_inputs(error, "error", self.n_joints)
        ed = _joint_inputs(error_rate, "error_rate", self.n_joints)
        return self.output_scale * self._surface(*np.broadcast_arrays(-self.error_scale * e, -self.rate_scale * ed))

    def __repr__(self) -> str:
        return (f"FuzzyPD(error_scale={self.error_scale.tolist()}, rate_scale={self.rate_scale.tolist()}, "
                f"output_scale={self.output_scale.tolist()})")


def joint_activation(q_desired: Any, q_previous: Any, *, tol: float = 0.0) -> np.ndarray:
    """Ali & Tokhi's joint activation (Fig. 4b): which joints move, and which way.

    ``out = 0`` where the desired angle is zero (``|q_d| <= tol``: the joint is not
    moving); otherwise ``+1`` where it moves away from the neutral position or holds
    (``|q_d| >= |q_prev|``) and ``-1`` where it approaches it (``|q_d| < |q_prev|``).
    The paper's test, "moving away if the previous desired angle is below the current",
    is this one for positive angles.

    Parameters
    ----------
    q_desired, q_previous : array_like, shape (..., J)
        The current and the previous desired angles [rad].
    tol : float
        Angles within ``tol`` [rad] of zero count as zero.

    Returns
    -------
    ndarray of int, shape (..., J)
        ``-1``, ``0`` or ``+1`` per joint.
    """
    qd, qp = finite_array(q_desired, "q_desired"), finite_array(q_previous, "q_previous")
    if qd.shape != qp.shape:
        raise PmfcValueError(f"q_desired and q_previous must have the same shape, got {qd.shape} and {qp.shape}")
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(tol) and tol >= 0):
        raise PmfcValueError(f"tol must be a finite angle >= 0 [rad], got {tol!r:.40}")
    out = np.where(np.abs(qd) >= np.abs(qp), 1, -1)
    return np.where(np.abs(qd) <= tol, 0, out).astype(int)


def activated_reference(q_desired: Any, q0: Any, *, tol: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The reference a controller tracks under :func:`joint_activation`, from sampled desired angles.

    Where a joint is active (``out != 0``) its reference is the desired angle; where it
    is not, the reference stays at its last value (``q0`` before the first active sample).

    Parameters
    ----------
    q_desired : array_like, shape (T, J)
        The desired angles at the control samples [rad].
    q0 : array_like, shape (J,)
        The initial reference (the starting posture) [rad].
    tol : float
        As :func:`joint_activation`.

    Returns
    -------
    reference : ndarray, shape (T, J)
        [rad].
    out : ndarray of int, shape (T, J)
        The activation per sample (the first compares with ``q0``).
    """
    Qd = finite_array(q_desired, "q_desired")
    ref = finite_array(q0, "q0").reshape(-1).copy()
    if Qd.ndim != 2:
        raise PmfcValueError(f"q_desired must have shape (T, J), got {Qd.shape}")
    if ref.shape != (Qd.shape[1],):
        raise PmfcValueError(f"q0 must have {Qd.shape[1]} angles, got shape {np.shape(q0)}")
    prev = ref.copy()
    R = np.empty_like(Qd)
    act = np.empty(Qd.shape, int)
    for t, row in enumerate(Qd):
        act[t] = joint_activation(row, prev, tol=tol)
        ref = np.where(act[t] != 0, row, ref)
        R[t] = ref
        prev = row
    return R, act


# -- the wearer's muscle-group PIDs (Fig. 5) ----------------------------------------------
@dataclass(frozen=True)
class MuscleGroup:
    """One muscle-group PID's group: which joint's error drives it, with which sign, and its muscles.

    Attributes
    ----------
    name : str
        The group (``"shoulder_flexion"``, ...).
    joint : int
        The orthosis joint whose error drives it (0 shoulder, 1 elbow).
    sign : int
        ``+1`` for a flexor group (driven by a positive error ``q_d - q_arm``), ``-1`` for
        an extensor group (driven by a negative one).
    muscles : tuple of str
        The group's muscles.
    """

    name: str
    joint: int
    sign: int
    muscles: tuple[str, ...]


#: The paper's four muscle-group PIDs (Ödemiş & Baysal 2018, section 2.3 and Fig. 5):
#: "one for the muscles responsible for the shoulder flexion motion (Deltoid Anterior
#: Pectoralis and Major Clavicular), one for ... the shoulder extension motion (Deltoid
#: Posterior), one for ... the elbow flexion motion (Biceps Long Head and Brachialis) and
#: one for ... the elbow extension motion (Triceps Long Head and Triceps Lateral Head)",
#: with ``odemis7``'s muscle names.
ODEMIS_GROUPS: tuple[MuscleGroup, ...] = (
    MuscleGroup("shoulder_flexion", 0, 1, ("DELT1", "PECM1")),
    MuscleGroup("shoulder_extension", 0, -1, ("DELT3",)),
    MuscleGroup("elbow_flexion", 1, 1, ("BIClong", "BRA")),
    MuscleGroup("elbow_extension", 1, -1, ("TRIlong", "TRIlat")),
)


def _gain_vector(x: Any, n: int, name: str, unit: str) -> np.ndarray:
    if isinstance(x, (str, bytes, bool, np.bool_)) or x is None:
        raise PmfcTypeError(f"{name} must be a number or one per group [{unit}], got {type(x).__name__} {x!r:.60}")
    try:
        a = np.asarray(x, float)
    except (TypeError, ValueError):
        raise PmfcTypeError(f"{name} must be a number or one per group [{unit}], got {type(x).__name__} "
                            f"{x!r:.60}") from None
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise PmfcValueError(f"{name} must be one number or {n} (one per group) [{unit}], got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise PmfcValueError(f"{name} must be finite and >= 0 [{unit}], got {a.tolist()}")
    return readonly(a)


class MusclePID:
    """The wearer's muscle-group PIDs (the paper's Fig. 5): arm tracking error -> activations.

    The paper: "Four PID controllers ... Differences between the joint positions of the
    musculoskeletal model and the trajectories of desired exercise tasks were used as PID
    controller inputs. Since the muscle activation could range from 0 to 1, the outputs
    of the PID controllers were limited between these values by adding Simulink
    saturation blocks." Its Fig. 5 is a block diagram whose signs the text does not
    give; pmfc's reading: each group ``g`` (:data:`ODEMIS_GROUPS`) sees its joint's error
    ``e = q_d - q_arm`` times its sign, ``x_g = s_g e_j`` (``s_g = +1`` flexors,
    ``-1`` extensors), and

    ``u_g = clip(kp_g x_g + ki_g I_g + kd_g dx_g/dt, 0, 1)``, ``dI_g/dt = x_g``

    so a positive error (the arm below the target angle) drives the flexor group and a
    negative one the extensor group; the saturation at 0 switches the antagonist off
    (no co-contraction). Every muscle of a group gets the group's activation; a muscle
    in no group gets 0.

    **Where the groups' signs hold.** One sign per group assumes its muscles keep their
    moment arms' sign over the motion. On ``odemis7`` the shoulder groups do below about
    85° of elevation: PECM1's moment arm changes sign at 88°, DELT3's at 106°, DELT1's
    at 118°, and above those the loop is positive feedback (the arm runs off);
    :func:`pmfc.simulation.simulate` warns where an exercise goes there.

    **Anti-windup: clamping** (conditional integration). The integral stops,
    ``dI_g/dt = 0``, while the output is saturated and the input drives it further into
    saturation (``raw >= 1`` and ``x_g > 0``, or ``raw <= 0`` and ``x_g < 0``). Without
    it the extensor's integral would wind up to large negative values over each
    flexion half-cycle (its output sits at 0) and switch it on late.

    **Default tuning** (:data:`DEFAULT_KP` ... for ``odemis7``; the paper gives no gains):
    ``kp = 5 /rad``, ``ki = 20 /(rad·s)``, ``kd = 0.2 s/rad`` for every group. An error
    of 1° then asks for 0.09 activation at once; the shoulder flexors
    (DELT1 + PECM1, about 135 N·m at full activation on ``odemis7``) thus add about
    10 N·m per degree, and the integral makes up the arm's weight (about 7.5 N·m at
    the shoulder, 3 N·m at the elbow) within a second. Chosen from these magnitudes,
    not optimised; checked on :func:`pmfc.experiments.odemis2018`: a stable, well-damped
    loop with and without 10 ms / 40 ms activation dynamics (``docs/orthosis.md``).

    Parameters
    ----------
    muscles : sequence of str
        The model's muscles, in its order (the columns of :meth:`activations`).
    kp : float or array_like, shape (G,)
        Proportional gains [1/rad], one or one per group.
    ki : float or array_like, shape (G,)
        Integral gains [1/(rad·s)].
    kd : float or array_like, shape (G,)
        Derivative gains [s/rad].
    groups : sequence of MuscleGroup, optional
        The groups; :data:`ODEMIS_GROUPS` by default. Every group's muscles must be
        among ``muscles``, and no muscle may be in two groups.

    Raises
    ------
    PmfcTypeError
        For a gain or group of the wrong type.
    PmfcValueError
        For a negative or non-finite gain, a wrong number of gains, an unknown muscle, a
        muscle in two groups, a joint other than 0 or 1, or a sign other than ±1.

    Examples
    --------
    >>> import numpy as np
    >>> from pmfc.control import MusclePID
    >>> pid = MusclePID(["BIClong", "BRA", "DELT1", "DELT3", "PECM1", "TRIlong", "TRIlat"])
    >>> pid.activations(np.radians([1.0, -2.0]), [0.0, 0.0], np.zeros(4)).round(4)
    array([0.    , 0.    , 0.0873, 0.    , 0.0873, 0.1745, 0.1745])
    """

    def __init__(self, muscles: Sequence[str], *, kp: Any = None, ki: Any = None, kd: Any = None,
                 groups: Sequence[MuscleGroup] | None = None) -> None:
        if isinstance(muscles, (str, bytes)):
            raise PmfcTypeError(f"muscles must be a sequence of muscle names, got the string {muscles!r:.60}")
        try:
            names = tuple(muscles)
        except TypeError:
            raise PmfcTypeError(f"muscles must be a sequence of muscle names, got {type(muscles).__name__}") from None
        if not names or not all(isinstance(m, str) for m in names):
            raise PmfcTypeError(f"muscles must be a non-empty sequence of names (str), got {names!r:.80}")
        gs = ODEMIS_GROUPS if groups is None else groups
        try:
            ok = not isinstance(gs, (str, bytes)) and all(isinstance(g, MuscleGroup) for g in gs)
        except TypeError:  # not iterable
            ok = False
        if not ok:
            raise PmfcTypeError(f"groups must be a sequence of pmfc.control.MuscleGroup, got {gs!r:.80}")
        gs = tuple(gs)
        if not gs:
            raise PmfcValueError("groups must name at least one group")
        G = len(gs)
        group_of = np.full(len(names), -1)
        for i, g in enumerate(gs):
            if isinstance(g.muscles, (str, bytes)) or not isinstance(g.muscles, (tuple, list)):
                raise PmfcTypeError(f"groups[{i}] ({g.name!r}): muscles must be a tuple of names, got "
                                    f"{g.muscles!r:.60}")
            if not isinstance(g.joint, (int, np.integer)) or isinstance(g.joint, bool) or g.joint not in (0, 1):
                raise PmfcValueError(f"groups[{i}] ({g.name!r}): joint must be 0 (shoulder) or 1 (elbow), "
                                     f"got {g.joint!r}")
            if g.sign not in (1, -1) or isinstance(g.sign, bool):
                raise PmfcValueError(f"groups[{i}] ({g.name!r}): sign must be +1 or -1, got {g.sign!r}")
            for m in g.muscles:
                if m not in names:
                    raise PmfcValueError(f"groups[{i}] ({g.name!r}): muscle {m!r} is not among muscles {list(names)}")
                j = names.index(m)
                if group_of[j] >= 0:
                    raise PmfcValueError(f"muscle {m!r} is in two groups: {gs[group_of[j]].name!r} and {g.name!r}")
                group_of[j] = i
        self.muscles: tuple[str, ...] = names
        self.groups: tuple[MuscleGroup, ...] = gs
        self.kp = _gain_vector(DEFAULT_KP if kp is None else kp, G, "kp", "1/rad")
        self.ki = _gain_vector(DEFAULT_KI if ki is None else ki, G, "ki", "1/(rad·s)")
        self.kd = _gain_vector(DEFAULT_KD if kd is None else kd, G, "kd", "s/rad")
        self.group_of = readonly(group_of, int)
        self._joint = np.array([g.joint for g in gs])
        self._sign = np.array([float(g.sign) for g in gs])
        self._in_group = group_of >= 0
        self._pick = np.where(self._in_group, group_of, 0)

    @classmethod
    def for_model(cls, model: Any, *, kp: Any = None, ki: Any = None, kd: Any = None) -> MusclePID:
        """The paper's groups on a model's muscles (those of :data:`ODEMIS_GROUPS` it has).

        Parameters
        ----------
        model : pmfc.Model
            The wearer's model (``odemis7``, or a model with some of its muscle names).
        kp : float or array_like, shape (G,), optional
            [1/rad]; the default tuning by default.
        ki : float or array_like, shape (G,), optional
            [1/(rad·s)].
        kd : float or array_like, shape (G,), optional
            [s/rad].

        Returns
        -------
        MusclePID
            Groups left empty by the model are dropped.

        Raises
        ------
        PmfcValueError
            If the model has none of the groups' muscles.
        """
        names = tuple(getattr(model, "muscles", ()))
        gs = tuple(MuscleGroup(g.name, g.joint, g.sign, tuple(m for m in g.muscles if m in names))
                   for g in ODEMIS_GROUPS)
        gs = tuple(g for g in gs if g.muscles)
        if not gs:
            raise PmfcValueError(f"model {getattr(model, 'name', model)!r:.60} has none of the muscles of the paper's "
                                 f"groups ({[m for g in ODEMIS_GROUPS for m in g.muscles]})")
        return cls(names, kp=kp, ki=ki, kd=kd, groups=gs)

    @property
    def n_groups(self) -> int:
        """Number of groups (PIDs)."""
        return len(self.groups)

    def __repr__(self) -> str:
        return f"<pmfc.control.MusclePID {[g.name for g in self.groups]} on {len(self.muscles)} muscles>"

    def _inputs(self, error: Any, error_rate: Any, integral: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        e = _frames_last(error, 2, "error", "rad")
        ed = _frames_last(error_rate, 2, "error_rate", "rad/s")
        i = _frames_last(integral, self.n_groups, "integral", "rad·s")
        return e[..., self._joint] * self._sign, ed[..., self._joint] * self._sign, i

    def _raw(self, x: np.ndarray, xd: np.ndarray, i: np.ndarray) -> np.ndarray:
        return self.kp * x + self.ki * i + self.kd * xd

    def group_activations(self, error: Any, error_rate: Any, integral: Any) -> np.ndarray:
        """Each group's saturated PID output ``u_g = clip(kp x + ki I + kd dx/dt, 0, 1)`` [-].

        Parameters
        ----------
        error : array_like, shape (..., 2)
            ``e = q_d - q_arm`` at the orthosis joints (shoulder, elbow) [rad].
        error_rate : array_like, shape (..., 2)
            ``de/dt`` [rad/s].
        integral : array_like, shape (..., G)
            Each group's integral state ``I_g`` [rad·s] (:meth:`integral_rate`).

        Returns
        -------
        ndarray, shape (..., G)
            In [0, 1], the arguments broadcast together.

        Raises
        ------
        PmfcValueError
            For a wrong last axis or a non-finite value.
        """
        return np.clip(self._raw(*self._inputs(error, error_rate, integral)), 0.0, 1.0)

    def activations(self, error: Any, error_rate: Any, integral: Any) -> np.ndarray:
        """Each muscle's activation: its group's output (0 for a muscle in no group) [-].

        Parameters
        ----------
        error : array_like, shape (..., 2)
            ``e = q_d - q_arm`` [rad].
        error_rate : array_like, shape (..., 2)
            ``de/dt`` [rad/s].
        integral : array_like, shape (..., G)
            Group integral states [rad·s].

        Returns
        -------
        ndarray, shape (..., N)
            In [0, 1], ``muscles`` order.

        Raises
        ------
        PmfcValueError
            For a wrong last axis or a non-finite value.
        """
        u = self.group_activations(error, error_rate, integral)
        return np.where(self._in_group, u[..., self._pick], 0.0)

    def integral_rate(self, error: Any, error_rate: Any, integral: Any) -> np.ndarray:
        """``dI_g/dt``: the group's input ``x_g = s_g e_j``, zero while clamped (anti-windup) [rad].

        Parameters
        ----------
        error : array_like, shape (..., 2)
            ``e = q_d - q_arm`` [rad].
        error_rate : array_like, shape (..., 2)
            ``de/dt`` [rad/s].
        integral : array_like, shape (..., G)
            Group integral states [rad·s].

        Returns
        -------
        ndarray, shape (..., G)
            [rad] (rad·s per s).

        Raises
        ------
        PmfcValueError
            For a wrong last axis or a non-finite value.
        """
        x, xd, i = self._inputs(error, error_rate, integral)
        raw = self._raw(x, xd, i)
        clamped = ((raw >= 1.0) & (x > 0)) | ((raw <= 0.0) & (x < 0))
        return np.where(clamped, 0.0, x)


#: Default proportional gain of :class:`MusclePID` [1/rad] (tuned for ``odemis7``).
DEFAULT_KP = 5.0
#: Default integral gain of :class:`MusclePID` [1/(rad·s)].
DEFAULT_KI = 20.0
#: Default derivative gain of :class:`MusclePID` [s/rad].
DEFAULT_KD = 0.2


class ForceTracking:
    r"""Activations that track planned muscle forces: a PI loop per muscle on its force error.

    For :func:`pmfc.check` with Hill muscles (``muscles="hill"``): each muscle's
    excitation is its static feedforward plus a PI correction of its normalised force
    error ``x_j = (f_j^plan - F_j) / F_max,j``,

    .. math:: u_j = \mathrm{clip}(a_{0,j} + k_p x_j + k_i z_j,\ 0,\ 1), \qquad \dot z_j = x_j

    with clamping anti-windup (``z`` stops while ``u`` is saturated and ``x`` drives it
    further), where ``a_0`` is the activation that makes the planned force at the
    starting posture at rest (``(f - F_passive(L)) / F_active(1, L, 0)``, computed by the
    simulation) and ``F`` the Hill force of the muscle's current activation (first-order
    activation dynamics, needed: without them ``F`` would depend on ``u`` at once).

    Parameters
    ----------
    muscles : sequence of str
        The model's muscles, in its order.
    forces : array_like, shape (N,)
        The planned forces ``f^plan`` [N] (a plan's ``forces``).
    kp : float
        Proportional gain [-] (per unit of ``F_max``); 1 by default.
    ki : float
        Integral gain [1/s]; 20 by default (pmfc's choice: an error of 1 % of ``F_max``
        is made up in about 50 ms, the time scale of the 10/40 ms activation dynamics).
    """

    integrates = True

    def __init__(self, muscles: Sequence[str], forces: Any, *, kp: float = 1.0, ki: float = 20.0) -> None:
        if isinstance(muscles, (str, bytes)):
            raise PmfcTypeError(f"muscles must be a sequence of muscle names, got the string {muscles!r:.60}")
        try:
            self.muscles: tuple[str, ...] = tuple(muscles)
        except TypeError:
            raise PmfcTypeError(f"muscles must be a sequence of muscle names, got {type(muscles).__name__}") from None
        if not self.muscles or not all(isinstance(m, str) for m in self.muscles):
            raise PmfcTypeError("muscles must be a non-empty sequence of muscle names")
        try:
            f = np.array(forces, dtype=float).reshape(-1) if not isinstance(forces, (str, bytes)) else None
        except (TypeError, ValueError):
            f = None
        if f is None or f.shape != (len(self.muscles),) or not np.all(np.isfinite(f)) or np.any(f < 0):
            raise PmfcValueError(f"forces must be {len(self.muscles)} finite forces >= 0 [N], got {forces!r:.80}")
        self.forces = readonly(f)
        for name, v in (("kp", kp), ("ki", ki)):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(v) or v < 0:
                raise PmfcValueError(f"{name} must be a finite number >= 0, got {v!r:.40}")
        self.kp, self.ki = float(kp), float(ki)

    @property
    def n_groups(self) -> int:
        """One integral per muscle: ``N``."""
        return len(self.muscles)

    def __repr__(self) -> str:
        return f"ForceTracking({len(self.muscles)} muscles, kp={self.kp:g}, ki={self.ki:g} /s)"

    def _raw(self, x: Any, z: Any, a0: Any) -> np.ndarray:
        n = len(self.muscles)
        x = _joint_inputs(x, "force_error", n)
        z = _joint_inputs(z, "integral", n)
        a0 = _joint_inputs(a0, "a0", n)
        return a0 + self.kp * x + self.ki * z

    def activations(self, force_error: Any, integral: Any, a0: Any) -> np.ndarray:
        """Excitations ``u`` in [0, 1] from the normalised force errors, integrals and feedforward.

        Parameters
        ----------
        force_error : array_like, shape (N,)
            ``x = (f^plan - F) / F_max`` [-].
        integral : array_like, shape (N,)
            ``z`` [s].
        a0 : array_like, shape (N,)
            The static feedforward activations [-].

        Returns
        -------
        ndarray, shape (N,)
        """
        return np.clip(self._raw(force_error, integral, a0), 0.0, 1.0)

    def integral_rate(self, force_error: Any, integral: Any, a0: Any) -> np.ndarray:
        """``dz/dt``: the force error, zero while saturated further (clamping anti-windup).

        Parameters
        ----------
        force_error, integral, a0 : array_like, shape (N,)
            As :meth:`activations`.

        Returns
        -------
        ndarray, shape (N,) [1]
        """
        raw = self._raw(force_error, integral, a0)
        x = np.asarray(force_error, float)
        held = ((raw >= 1.0) & (x > 0)) | ((raw <= 0.0) & (x < 0))
        return np.where(held, 0.0, x)


def _frames_last(x: Any, width: int, name: str, unit: str) -> np.ndarray:
    if isinstance(x, (str, bytes)):
        raise PmfcTypeError(f"{name} must be numbers [{unit}], got the string {x!r:.60}")
    try:
        a = np.asarray(x, float)
    except (TypeError, ValueError):
        raise PmfcTypeError(f"{name} must be numbers [{unit}], got {type(x).__name__} {x!r:.60}") from None
    if a.ndim == 0 or a.shape[-1] != width:
        raise PmfcValueError(f"{name} must have {width} entries on its last axis [{unit}], got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise PmfcValueError(f"{name} must be finite [{unit}]")
    return a
