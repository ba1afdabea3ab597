"""The seed papers' experiments: Ödemiş & Baysal's assist/resist run, Ali & Tokhi's PID vs fuzzy PD.

**Ödemiş & Baysal (2018), section 3, Figs. 9-12.**

:func:`odemis2018` runs the paper's simulation on pmfc's models: the ``odemis7`` arm
(the paper's seven muscles, Table 3) driven by Hill muscles under the four muscle-group
PIDs (:class:`pmfc.control.MusclePID`), wearing the ``odemis2018`` orthosis under its
PID computed-torque controller (eq. 3), coupled rigidly or by a spring-damper
(:class:`pmfc.coupling.SpringDamper`). The orthosis runs in normal mode until ``t1``
("the orthosis was operated in normal mode ... for first 40 seconds"), assistive
mode from ``t1`` and resistive mode from ``t2`` (:class:`pmfc.control.Mode`, one level
for both). :class:`ExperimentResult` gives per phase what Figs. 10-12 show: the arm's
and the orthosis' tracking errors (RMSE, maximum), the motor torques and each muscle's
mean force, and the changes the paper states in its text.

The paper gives neither the exercise, ``t2``, the level, the gains nor the coupling's
constants: the defaults here are pmfc's choices (``docs/orthosis.md``).

**Ali & Tokhi, Section IV, Tables III-VI, Figs. 10-19.** :func:`alitokhi` runs the
``alitokhi4`` exoskeleton carrying the wearer's arm (Table I's segments, strapped to its
links: :func:`wearing_table_i`) along a trajectory with J1 and J4 active, under the
independent-joint PID of Table III or the fuzzy PD of Table II, and returns the RMSE,
MAE and MAT of Table VI (:class:`AliTokhiResult`, :func:`table_vi`). The paper gives
neither its trajectory (Fig. 9, from Ma et al. 2012), the exoskeleton's masses nor the
fuzzy controller's scaling (Table IV is missing from its text): pmfc's choices are in
:data:`ALI_TOKHI_TRAJECTORY`, ``data/orthoses/make_alitokhi4.py`` and
:data:`ALI_TOKHI_FUZZY` (``docs/orthosis.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._common import readonly
from .control import (
    ALI_TOKHI_PID,
    FuzzyPD,
    JointPID,
    Mode,
    MusclePID,
    SinusoidalExercise,
    TrackingMetrics,
    tracking_metrics,
)
from .coupling import AttachedOrthosis, SpringDamper
from .errors import PmfcTypeError, PmfcValueError
from .simulation import JointSimulationResult, SimulationResult, simulate, simulate_joints

__all__ = ["PHASES", "DEFAULT_EXERCISE", "PAPER_FORCE_CHANGES", "ExperimentResult", "odemis2018",
           "TABLE_I_SEGMENTS", "PAPER_TABLE_VI", "ALI_TOKHI_FUZZY", "RaisedCosine", "ALI_TOKHI_TRAJECTORY",
           "wearing_table_i", "AliTokhiResult", "alitokhi", "table_vi"]

#: The experiment's phases, in order.
PHASES = ("normal", "assistive", "resistive")

#: The default exercise (pmfc's choice; the paper shows its sinusoid in Fig. 9 without
#: giving it): shoulder 30° ± 15°, elbow 60° ± 30°, 0.25 Hz, the elbow a quarter period
#: ahead; inside ``odemis7``'s and the orthosis' ranges.
DEFAULT_EXERCISE = SinusoidalExercise(
    center=np.radians([30.0, 60.0]), amplitude=np.radians([15.0, 30.0]), frequency=0.25, phase=[0.0, math.pi / 2]
)

#: The paper's Fig. 12 statements, as relative changes of each muscle's force (``odemis7``
#: names): assistive after t1 ("Biceps Long force has decreased about 10 percent,
#: Brachialis, Triceps Long, Triceps Lateral and Deltoid Posterior ... about 30 percent
#: and Deltoid Anterior and Pectoralis Major ... about 50 percent"), resistive after t2
#: ("Biceps Long ... increased about 15 percent, Brachialis, Triceps Lateral, Deltoid
#: Anterior and Pectoralis Major ... about 30 percent and Triceps Long and Pectoralis
#: Major ... about 50 percent"). The resistive sentence lists the pectoralis twice and
#: Deltoid Posterior not at all: pmfc reads the second "Pectoralis Major" as the posterior
#: deltoid (the only muscle left) and keeps the first (30 %) for the pectoralis.
PAPER_FORCE_CHANGES: dict[str, dict[str, float]] = {
    "assistive": {"BIClong": -0.10, "BRA": -0.30, "TRIlong": -0.30, "TRIlat": -0.30, "DELT3": -0.30,
                  "DELT1": -0.50, "PECM1": -0.50},
    "resistive": {"BIClong": 0.15, "BRA": 0.30, "TRIlat": 0.30, "DELT1": 0.30, "PECM1": 0.30,
                  "TRIlong": 0.50, "DELT3": 0.50},
}


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """What :func:`odemis2018` measured, per phase (arrays read-only).

    Attributes
    ----------
    simulation : SimulationResult
        The whole run.
    level : int
        The assistive and resistive level (1-5).
    t1, t2, duration : float
        Switch to assistive, to resistive, and the end [s].
    settle : float
        Time left out at the start of every phase [s] (the switch transients).
    phases : tuple of str
        :data:`PHASES`.
    windows : tuple of (float, float)
        Each phase's window ``[start, end)`` [s] the statistics cover.
    coordinates : tuple of str
        The joints (shoulder, elbow): the columns of the per-joint arrays.
    muscles : tuple of str
        The columns of the per-muscle arrays.
    arm : tuple of TrackingMetrics
        Per phase: the arm's error (RMSE, maximum absolute error) and the motor torque's
        maximum [rad, N·m].
    orthosis : tuple of TrackingMetrics
        Per phase: the orthosis' error (the arm's, with the rigid coupling).
    motor_rms : ndarray, shape (3, 2)
        Per phase and joint: RMS motor torque [N·m].
    motor_mean_abs : ndarray, shape (3, 2)
        Mean absolute motor torque [N·m].
    motor_max_abs : ndarray, shape (3, 2)
        Maximum absolute motor torque [N·m].
    muscle_mean_force : ndarray, shape (3, N)
        Per phase: each muscle's mean force [N].
    """

    simulation: SimulationResult
    level: int
    t1: float
    t2: float
    duration: float
    settle: float
    phases: tuple[str, ...]
    windows: tuple[tuple[float, float], ...]
    coordinates: tuple[str, ...]
    muscles: tuple[str, ...]
    arm: tuple[TrackingMetrics, ...]
    orthosis: tuple[TrackingMetrics, ...]
    motor_rms: np.ndarray
    motor_mean_abs: np.ndarray
    motor_max_abs: np.ndarray
    muscle_mean_force: np.ndarray

    @property
    def arm_rmse(self) -> np.ndarray:
        """Per phase and joint: the arm's tracking RMSE [rad], shape (3, 2)."""
        return np.array([m.rmse for m in self.arm])

    @property
    def orthosis_rmse(self) -> np.ndarray:
        """Per phase and joint: the orthosis' tracking RMSE [rad], shape (3, 2)."""
        return np.array([m.rmse for m in self.orthosis])

    def force_change(self, phase: str) -> np.ndarray:
        """Each muscle's mean force in a phase relative to normal mode, ``F_phase / F_normal - 1`` [-].

        Parameters
        ----------
        phase : {"assistive", "resistive"}
            The phase.

        Returns
        -------
        ndarray, shape (N,)
            Negative: lower than in normal mode (Fig. 12's "decreased about 30 percent"
            is -0.3).
        """
        if phase not in PHASES[1:]:
            raise PmfcValueError(f"phase must be 'assistive' or 'resistive', got {phase!r:.60}")
        return self.muscle_mean_force[PHASES.index(phase)] / self.muscle_mean_force[0] - 1.0

    def table(self) -> str:
        """The per-phase statistics as text, with the paper's Fig. 12 changes beside pmfc's."""
        lines = [f"Ödemiş & Baysal (2018) experiment, level {self.level}: normal [0, {self.t1:g}) s, "
                 f"assistive [{self.t1:g}, {self.t2:g}) s, resistive [{self.t2:g}, {self.duration:g}] s"]
        lines.append(f"{'phase':<10} " + " ".join(f"{'arm RMSE ' + c[:8] + ' [°]':>22}" for c in self.coordinates)
                     + " " + " ".join(f"{'motor RMS ' + c[:8] + ' [N·m]':>24}" for c in self.coordinates))
        for p, name in enumerate(self.phases):
            lines.append(f"{name:<10} " + " ".join(f"{math.degrees(x):>22.4g}" for x in self.arm[p].rmse) + " "
                         + " ".join(f"{x:>24.4g}" for x in self.motor_rms[p]))
        lines.append(f"{'muscle':<10} {'F normal [N]':>13} {'assist':>8} {'paper':>7} {'resist':>8} {'paper':>7}")
        da, dr = self.force_change("assistive"), self.force_change("resistive")
        for j, m in enumerate(self.muscles):
            pa = PAPER_FORCE_CHANGES["assistive"].get(m, float("nan"))
            pr = PAPER_FORCE_CHANGES["resistive"].get(m, float("nan"))
            lines.append(f"{m:<10} {self.muscle_mean_force[0, j]:>13.4g} {100 * da[j]:>7.1f}% {100 * pa:>6.0f}% "
                         f"{100 * dr[j]:>7.1f}% {100 * pr:>6.0f}%")
        return "\n".join(lines)


def _number(x: Any, name: str) -> float:
    if isinstance(x, (bool, np.bool_, str, bytes)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise PmfcTypeError(f"{name} must be a number [s], got {type(x).__name__} {x!r:.60}")
    v = float(x)
    if not math.isfinite(v):
        raise PmfcValueError(f"{name} must be finite [s], got {v}")
    return v


def odemis2018(
    level: int = 3,
    t1: float = 8.0,
    t2: float = 16.0,
    duration: float = 24.0,
    *,
    model: Any = None,
    orthosis: Any = None,
    exercise: Any = None,
    tendon: str = "centred",
    muscle_controller: MusclePID | None = None,
    coupling: SpringDamper | None = None,
    activation_time_constants: tuple[float, float] | None = None,
    settle: float = 0.0,
    **simulate_options: Any,
) -> ExperimentResult:
    """Run the paper's experiment: normal mode, assistive from ``t1``, resistive from ``t2``.

    The defaults are pmfc's choices, where the paper gives none: level 3 (mode gains
    1.3 and 0.7); phases of 8 s, two periods of the 0.25 Hz :data:`DEFAULT_EXERCISE` each
    (so each phase's means cover whole periods; the paper's normal phase lasts 40 s,
    pass ``t1=40.0, t2=80.0, duration=120.0`` for its timing); ``odemis7`` with the
    centred tendons (Table 3's put some fibres at 1.8 optimal lengths on these paths and
    give kN passive forces, :func:`pmfc.muscle.odemis_muscles`); the default
    :class:`~pmfc.control.MusclePID` tuning; the rigid coupling; ``a = u``; the integrator
    ``RK45`` (``rtol = 1e-5``, ``atol = 1e-7``, ``max_step = 0.05`` s, output every 0.01 s;
    with a stiff spring–damper pass ``method="BDF"`` or ``"LSODA"``).

    Parameters
    ----------
    level : int
        Assistive and resistive level, 1-5 (:class:`~pmfc.control.Mode`).
    t1 : float
        Switch to assistive mode [s] (> 0).
    t2 : float
        Switch to resistive mode [s] (> ``t1``).
    duration : float
        End of the run [s] (> ``t2``).
    model : pmfc.Model, optional
        The arm; ``pmfc.load_model("odemis7")`` by default.
    orthosis : pmfc.orthosis.Orthosis, optional
        The orthosis; ``pmfc.load_orthosis("odemis2018")`` by default.
    exercise : callable, optional
        ``exercise(t) -> (q_d, qd_d, qdd_d)`` [rad, rad/s, rad/s²]; :data:`DEFAULT_EXERCISE`.
    tendon : {"centred", "table3"}
        The rigid tendons of :func:`pmfc.muscle.odemis_muscles`.
    muscle_controller : MusclePID, optional
        The muscle PIDs; ``MusclePID.for_model(model)`` (the default tuning) by default.
    coupling : SpringDamper, optional
        Arm-orthosis coupling; rigid by default.
    activation_time_constants : (float, float), optional
        ``(tau_act, tau_deact)`` [s] of activation dynamics; ``a = u`` by default.
    settle : float
        Time left out at the start of every phase [s] (>= 0, shorter than each phase).
    **simulate_options
        Passed to :func:`pmfc.simulation.simulate` (``gains``, ``dt``, ``method``,
        ``rtol``, ``atol``, ``hand_force``, ...).

    Returns
    -------
    ExperimentResult

    Raises
    ------
    PmfcTypeError
        For times that are not numbers.
    PmfcValueError
        For a level outside 1-5, times out of order, or a ``settle`` as long as a phase.
    """
    from .bundled import load_model, load_orthosis
    from .muscle import odemis_muscles

    t1, t2, duration, settle = (_number(x, n) for x, n in ((t1, "t1"), (t2, "t2"), (duration, "duration"),
                                                            (settle, "settle")))
    if not 0 < t1 < t2 < duration:
        raise PmfcValueError(f"need 0 < t1 < t2 < duration, got t1 = {t1}, t2 = {t2}, duration = {duration} s")
    if not 0 <= settle < min(t1, t2 - t1, duration - t2):
        raise PmfcValueError(f"settle must be >= 0 and shorter than every phase, got {settle} s")
    modes = [(0.0, Mode.normal()), (t1, Mode.assistive(level)), (t2, Mode.resistive(level))]
    from .model import Model
    from .orthosis import Orthosis

    model = load_model("odemis7") if model is None else model
    orthosis = load_orthosis("odemis2018") if orthosis is None else orthosis
    exercise = DEFAULT_EXERCISE if exercise is None else exercise
    if not isinstance(model, Model):
        raise PmfcTypeError(f"model must be a pmfc.Model (odemis7 by default), got {type(model).__name__}")
    if not isinstance(orthosis, Orthosis):
        raise PmfcTypeError(f"orthosis must be a pmfc.Orthosis (pmfc.load_orthosis('odemis2018') by default), got "
                            f"{type(orthosis).__name__}")
    if not callable(exercise):
        raise PmfcTypeError(f"exercise must be callable, exercise(t) -> (q_d, qd_d, qdd_d), got "
                            f"{type(exercise).__name__}")
    system = orthosis.attach(model)
    if not isinstance(system, AttachedOrthosis):
        raise PmfcValueError(f"odemis2018 runs a planar two-link orthosis; {orthosis.name!r} is a DH exoskeleton")
    pid = MusclePID.for_model(model) if muscle_controller is None else muscle_controller
    options: dict[str, Any] = {"method": "RK45", "rtol": 1e-5, "atol": 1e-7, "dt": 0.01, "max_step": 0.05}
    options.update(simulate_options)
    run = simulate(system, exercise, duration=duration, modes=modes, muscles=odemis_muscles(model, tendon=tendon),
                   muscle_controller=pid, coupling=coupling, activation_time_constants=activation_time_constants,
                   **options)
    if run.stopped:
        raise PmfcValueError(f"the experiment stopped early: {run.stopped}")
    windows = ((settle, t1), (t1 + settle, t2), (t2 + settle, math.inf))
    arm, orth, rms, mean_abs, max_abs, forces = [], [], [], [], [], []
    for a, b in windows:
        w = run.window(a, None if math.isinf(b) else b)
        tau = run.motor_torque[w]
        arm.append(tracking_metrics(run.error[w], tau, coordinates=run.coordinates))
        orth.append(tracking_metrics(run.orthosis_error[w], tau, coordinates=run.coordinates))
        rms.append(np.sqrt(np.mean(tau**2, axis=0)))
        mean_abs.append(np.mean(np.abs(tau), axis=0))
        max_abs.append(np.max(np.abs(tau), axis=0))
        forces.append(np.mean(run.muscle_forces[w], axis=0))
    return ExperimentResult(
        simulation=run, level=int(level), t1=t1, t2=t2, duration=duration, settle=settle, phases=PHASES,
        windows=tuple((a, min(b, duration)) for a, b in windows), coordinates=run.coordinates, muscles=run.muscles,
        arm=tuple(arm), orthosis=tuple(orth), motor_rms=readonly(rms), motor_mean_abs=readonly(mean_abs),
        motor_max_abs=readonly(max_abs), muscle_mean_force=readonly(forces),
    )


# -- Ali & Tokhi: PID vs fuzzy PD on the 4-DoF exoskeleton ----------------------------------
#: Table I of Ali & Tokhi ("Physical model parameters"), the arm: segment -> (length [m],
#: mass [kg]): upper arm 31.32 cm / 2.17 kg, lower arm 28.08 cm / 1.30 kg, hand
#: 19.42 cm / 0.49 kg.
TABLE_I_SEGMENTS: dict[str, tuple[float, float]] = {
    "upper_arm": (0.3132, 2.17), "lower_arm": (0.2808, 1.30), "hand": (0.1942, 0.49),
}

#: Radii [m] of the solid cylinders pmfc takes for Table I's segments (pmfc's choice;
#: the paper gives no inertias): upper arm 4.5 cm, lower arm 3.5 cm, hand 3 cm.
SEGMENT_RADII: dict[str, float] = {"upper_arm": 0.045, "lower_arm": 0.035, "hand": 0.03}

#: Table VI of Ali & Tokhi: controller -> metric -> (J1, J2, J3, J4); RMSE and MAE in
#: degrees, MAT in N·m.
PAPER_TABLE_VI: dict[str, dict[str, tuple[float, ...]]] = {
    "pid": {"rmse": (0.0814, 0.0056, 0.0695, 0.0680), "mae": (0.2455, 0.01174, 0.1036, 0.111),
            "mat": (3.154, 0.1169, 0.8769, 0.944)},
    "fuzzy": {"rmse": (0.02528, 0.0000509, 0.005941, 0.003584), "mae": (0.03348, 0.0009336, 0.0114, 0.01883),
              "mat": (4.122, 0.0484, 0.1322, 0.1484)},
}

#: pmfc's default tuning of the fuzzy PD (the paper's Table IV is missing from its text):
#: the input saturates at an error of 0.5° and a rate of 5°/s; the output scales are
#: 20, 5, 10, 10 N·m (J1..J4). Near zero it acts as a PD with gains about
#: ``k_u k_e 0.44`` [N·m/rad]: 1012, 253, 506, 506, that is 1.8, 4.4, 8.8 and 8.8 times
#: Table III's proportional gains.
ALI_TOKHI_FUZZY = FuzzyPD(
    error_scale=np.full(4, 1.0 / math.radians(0.5)), rate_scale=np.full(4, 1.0 / math.radians(5.0)),
    output_scale=np.array([20.0, 5.0, 10.0, 10.0]),
)


@dataclass(frozen=True, eq=False)
class RaisedCosine:
    r"""Out-and-back moves: ``q_d(t) = A (1 - cos(2 pi t / T)) / 2`` for ``0 <= t <= T``, zero after.

    Each joint leaves zero at rest, reaches ``A`` at ``T / 2`` and is back at rest at ``T``.

    Parameters
    ----------
    amplitude : array_like, shape (J,)
        ``A`` per joint [rad] (zero: the joint stays at zero).
    period : float
        ``T`` [s].
    """

    amplitude: np.ndarray
    period: float

    def __post_init__(self) -> None:
        try:
            if isinstance(self.amplitude, (str, bytes)):
                raise TypeError
            a = np.array(self.amplitude, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise PmfcValueError(f"amplitude must be finite angles [rad], got {self.amplitude!r:.60}") from None
        if a.size == 0 or not np.all(np.isfinite(a)):
            raise PmfcValueError(f"amplitude must be finite angles [rad], got {self.amplitude!r:.60}")
        object.__setattr__(self, "amplitude", readonly(a))
        object.__setattr__(self, "period", _number(self.period, "period"))
        if self.period <= 0:
            raise PmfcValueError(f"period must be positive [s], got {self.period}")

    def __call__(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_d, qd_d, qdd_d)`` at time ``t`` [s] (rad, rad/s, rad/s²)."""
        if isinstance(t, (bool, np.bool_)) or np.ndim(t) != 0:
            raise PmfcValueError(f"t must be one time [s], got {t!r:.40}")
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise PmfcValueError(f"t must be one time [s], got {t!r:.40}") from None
        if not math.isfinite(t):
            raise PmfcValueError(f"t must be a finite time [s], got {t}")
        if not 0.0 <= t <= self.period:
            z = np.zeros_like(self.amplitude)
            return z, z.copy(), z.copy()
        w = 2 * math.pi / self.period
        a = self.amplitude
        return a * (1 - math.cos(w * t)) / 2, a * w * math.sin(w * t) / 2, a * w * w * math.cos(w * t) / 2


#: pmfc's default trajectory (the paper's Fig. 9 comes from Ma et al. 2012 without its
#: numbers): J1 abducts to 30° and J4 flexes to 60° and both come back, over 9 s (the
#: time axis of the paper's Figs. 13-19); J2 and J3 stay at zero.
ALI_TOKHI_TRAJECTORY = RaisedCosine(np.radians([30.0, 0.0, 0.0, 60.0]), 9.0)


def _cylinder(mass: float, radius: float, length: float) -> np.ndarray:
    """Inertia [kg·m²] of a solid cylinder about its centre, axis along x."""
    axial, transverse = mass * radius**2 / 2, mass * (3 * radius**2 + length**2) / 12
    return np.diag([axial, transverse, transverse])


def wearing_table_i(orthosis: Any = None) -> Any:
    """The exoskeleton with Table I's arm strapped to it (the paper's humanoid, passive).

    The upper arm rides on the J3 link, the lower arm and the hand on the J4 link, each a
    uniform solid cylinder along its link (:data:`SEGMENT_RADII`): the upper arm from the
    shoulder to the elbow, the lower arm from the elbow to the exoskeleton's end point
    (the wrist), the hand beyond it.

    Parameters
    ----------
    orthosis : Orthosis, optional
        A 4-joint DH exoskeleton laid out as ``alitokhi4`` (links 3 and 4 along the upper
        arm and forearm, DH frames at the elbow and wrist); ``alitokhi4`` by default.

    Returns
    -------
    Orthosis
        Named ``"<name>+table_i"``, total mass the exoskeleton's plus 3.96 kg.
    """
    from .bundled import load_orthosis
    from .orthosis import Orthosis

    base = load_orthosis("alitokhi4") if orthosis is None else orthosis
    if not isinstance(base, Orthosis) or base.kinematics != "dh" or base.n_joints != 4:
        raise PmfcValueError(f"wearing_table_i needs a 4-joint DH exoskeleton like alitokhi4, got {base!r:.80}")
    links = list(base.params.links)
    (l_up, m_up), (l_lo, m_lo), (l_h, m_h) = (TABLE_I_SEGMENTS[k] for k in ("upper_arm", "lower_arm", "hand"))
    r = SEGMENT_RADII
    links[2] = links[2].carrying(m_up, (-l_up / 2, 0.0, 0.0), _cylinder(m_up, r["upper_arm"], l_up))
    links[3] = links[3].carrying(m_lo, (-l_lo / 2, 0.0, 0.0), _cylinder(m_lo, r["lower_arm"], l_lo)).carrying(
        m_h, (l_h / 2, 0.0, 0.0), _cylinder(m_h, r["hand"], l_h))
    from dataclasses import replace

    params = replace(base.params, name=f"{base.name}+table_i", links=tuple(links), metadata={
        **base.params.metadata, "wearer": "Ali & Tokhi Table I arm: upper arm 0.3132 m / 2.17 kg on link 3, lower arm "
        "0.2808 m / 1.30 kg and hand 0.1942 m / 0.49 kg on link 4, uniform cylinders (radii 4.5, 3.5, 3 cm)"})
    return Orthosis(params, origin=base.origin)


@dataclass(frozen=True, eq=False)
class AliTokhiResult:
    """What :func:`alitokhi` measured.

    Attributes
    ----------
    controller : str
        ``"pid"``, ``"fuzzy"`` or ``"custom"``.
    simulation : JointSimulationResult
        The run.
    metrics : TrackingMetrics
        RMSE, MAE [rad] and MAT [N·m] per joint over the whole run.
    steady : TrackingMetrics
        The same without the first ``startup`` seconds (the start-up transient the paper
        neglects).
    startup : float
        [s].
    """

    controller: str
    simulation: JointSimulationResult
    metrics: TrackingMetrics
    steady: TrackingMetrics
    startup: float

    def table(self, *, steady: bool = False) -> str:
        """The run's Table VI rows (degrees, N·m) beside the paper's for the same controller.

        Parameters
        ----------
        steady : bool
            Leave out the first :attr:`startup` seconds.
        """
        m = self.steady if steady else self.metrics
        paper = PAPER_TABLE_VI.get(self.controller)
        lines = [f"Ali & Tokhi Table VI, {self.controller}" + (f" (after {self.startup:g} s)" if steady else "")]
        lines.append(f"{'joint':<6} {'RMSE [°]':>10} {'paper':>10} {'MAE [°]':>10} {'paper':>10} "
                     f"{'MAT [N·m]':>10} {'paper':>10}")
        for j in range(len(m.coordinates)):
            p = ([paper[k][j] for k in ("rmse", "mae", "mat")] if paper is not None and j < 4
                 else [float("nan")] * 3)
            lines.append(f"J{j + 1:<5} {math.degrees(m.rmse[j]):>10.4g} {p[0]:>10.4g} "
                         f"{math.degrees(m.max_abs_error[j]):>10.4g} {p[1]:>10.4g} {m.max_abs_torque[j]:>10.4g} "
                         f"{p[2]:>10.4g}")
        return "\n".join(lines)


#: The options :func:`alitokhi` passes on to :func:`pmfc.simulation.simulate_joints`.
_SIMULATE_JOINTS_OPTIONS = frozenset({"q0", "limit_torque", "method", "rtol", "atol"})


def alitokhi(
    controller: str | JointPID | FuzzyPD = "pid",
    *,
    trajectory: Any = None,
    active: Any = ("J1", "J4"),
    orthosis: Any = None,
    duration: float | None = None,
    dt: float = 1e-3,
    gravity_compensation: bool = True,
    activation: bool = True,
    startup: float = 0.1,
    **simulate_options: Any,
) -> AliTokhiResult:
    """Run Ali & Tokhi's comparison for one controller (Section IV, Table VI).

    The exoskeleton carrying Table I's arm (:func:`wearing_table_i`) follows the
    trajectory at the ``active`` joints; the others are given zero desired angles, so the
    joint activation logic holds them where they start (the paper: "two joints were
    active (Joint 1 and Joint 4) while the remaining joints were passive"), under the
    controller, with gravity compensation by default (the paper does not say; its MATs,
    3-4 N·m at J1, are below the static torque of its own arm abducted by a few tens of
    degrees, about 8 N·m at 30°, which a de-weighting exoskeleton carries anyway).

    Parameters
    ----------
    controller : {"pid", "fuzzy"} or JointPID or FuzzyPD
        ``"pid"``: Table III (:data:`pmfc.control.ALI_TOKHI_PID`); ``"fuzzy"``: Table II
        with pmfc's scaling (:data:`ALI_TOKHI_FUZZY`); or a controller of your own.
    trajectory : callable, optional
        ``t -> (q_d, qd_d, qdd_d)`` for the 4 joints [rad, rad/s, rad/s²];
        :data:`ALI_TOKHI_TRAJECTORY` by default.
    active : sequence of str
        The joints that move: ``"J1"`` … ``"J4"`` or coordinate names.
    orthosis : Orthosis, optional
        The plant; ``wearing_table_i()`` by default.
    duration : float, optional
        [s]; the trajectory's period (9 s) by default.
    dt : float
        Output and control sample period [s].
    gravity_compensation, activation : bool
        As :func:`pmfc.simulation.simulate_joints`.
    startup : float
        The start-up window [s] that :attr:`AliTokhiResult.steady` leaves out.
    **simulate_options
        Passed to :func:`pmfc.simulation.simulate_joints`: ``q0``, ``limit_torque``,
        ``method``, ``rtol``, ``atol`` (anything else is an error).

    Returns
    -------
    AliTokhiResult
    """
    if isinstance(controller, str):
        if controller not in ("pid", "fuzzy"):
            raise PmfcValueError(f"controller must be 'pid', 'fuzzy', a JointPID or a FuzzyPD, got {controller!r:.40}")
        name, ctl = controller, (ALI_TOKHI_PID if controller == "pid" else ALI_TOKHI_FUZZY)
    elif isinstance(controller, (JointPID, FuzzyPD)):
        name, ctl = "custom", controller
    else:
        raise PmfcTypeError(f"controller must be 'pid', 'fuzzy', a JointPID or a FuzzyPD, got "
                            f"{type(controller).__name__} {controller!r:.60}")
    from .orthosis import Orthosis

    if orthosis is not None and not isinstance(orthosis, Orthosis):
        hint = (f"; for the bundled one with Table I's arm: wearing_table_i(pmfc.load_orthosis({orthosis!r}))"
                if isinstance(orthosis, str) else "")
        raise PmfcTypeError(f"orthosis must be a pmfc.Orthosis (the plant), got {type(orthosis).__name__} "
                            f"{orthosis!r:.60}{hint}")
    unknown = sorted(set(simulate_options) - _SIMULATE_JOINTS_OPTIONS)
    if unknown:
        raise PmfcTypeError(f"alitokhi got unknown options {unknown}; besides its own it passes "
                            f"{sorted(_SIMULATE_JOINTS_OPTIONS)} to pmfc.simulation.simulate_joints")
    if orthosis is not None and (orthosis.kinematics != "dh" or orthosis.n_joints != 4):
        raise PmfcValueError(f"alitokhi runs a 4-joint DH exoskeleton (like wearing_table_i()); {orthosis.name!r} has "
                             f"{orthosis.n_joints} {orthosis.kinematics} joints")
    startup = _number(startup, "startup")
    if duration is not None:
        duration = _number(duration, "duration")
    plant = wearing_table_i() if orthosis is None else orthosis
    traj = ALI_TOKHI_TRAJECTORY if trajectory is None else trajectory
    if isinstance(active, str):
        active = (active,)
    coords = plant.coordinates
    mask = np.zeros(plant.n_joints, bool)
    for a in active:
        if isinstance(a, str) and a.startswith("J") and a[1:].isdigit() and 1 <= int(a[1:]) <= plant.n_joints:
            mask[int(a[1:]) - 1] = True
        elif a in coords:
            mask[coords.index(a)] = True
        else:
            raise PmfcValueError(f"active names joints J1..J{plant.n_joints} or {list(coords)}, got {a!r:.40}")

    def masked(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, v, a = (np.asarray(x, float) for x in traj(t))
        return np.where(mask, q, 0.0), np.where(mask, v, 0.0), np.where(mask, a, 0.0)

    if duration is None:
        duration = float(getattr(traj, "period", 9.0))
    sim = simulate_joints(plant, masked, ctl, duration=duration, dt=dt, gravity_compensation=gravity_compensation,
                          activation=activation, **simulate_options)
    if not 0 <= startup < float(sim.t[-1]):
        raise PmfcValueError(f"startup must be in [0, duration) = [0, {float(sim.t[-1]):g}) s, got {startup:g}")
    return AliTokhiResult(name, sim, sim.metrics(), sim.metrics(start=float(startup)), float(startup))


def table_vi(pid: AliTokhiResult, fuzzy: AliTokhiResult, *, steady: bool = False, torque: str = "motor") -> str:
    """Table VI from pmfc (PID beside fuzzy PD; degrees, N·m) above the paper's.

    Parameters
    ----------
    pid, fuzzy : AliTokhiResult
        The two runs of :func:`alitokhi`.
    steady : bool
        Leave out the start-up window (:attr:`AliTokhiResult.steady`).
    torque : {"motor", "controller"}
        MAT of the motors' torque (with the gravity compensation) or of the controller's
        output alone.
    """
    for name, r in (("pid", pid), ("fuzzy", fuzzy)):
        if not isinstance(r, AliTokhiResult):
            raise PmfcTypeError(f"{name} must be an AliTokhiResult (pmfc.experiments.alitokhi(...)), got "
                                f"{type(r).__name__}")
    if pid is fuzzy or pid.controller == "fuzzy" or fuzzy.controller == "pid":
        raise PmfcValueError(f"table_vi(pid, fuzzy) takes the PID run then the fuzzy PD run, got "
                             f"{pid.controller!r} and {fuzzy.controller!r}")
    if not isinstance(steady, (bool, np.bool_)):
        raise PmfcTypeError(f"steady must be True or False, got {type(steady).__name__} {steady!r:.40}")
    rows = []
    head = (f"{'':<8} {'RMSE PID':>10} {'RMSE fuzzy':>11} {'MAE PID':>10} {'MAE fuzzy':>10} {'MAT PID':>9} "
            f"{'MAT fuzzy':>10}")
    a, b = (r.simulation.metrics(start=r.startup if steady else None, torque=torque) for r in (pid, fuzzy))
    rows.append("pmfc" + (f" (after {pid.startup:g} s)" if steady else " (whole run)")
                + f"; RMSE, MAE [°], MAT [N·m] of the {torque} torque")
    rows.append(head)
    for j in range(len(a.coordinates)):
        rows.append(f"J{j + 1:<7} {math.degrees(a.rmse[j]):>10.4g} {math.degrees(b.rmse[j]):>11.4g} "
                    f"{math.degrees(a.max_abs_error[j]):>10.4g} {math.degrees(b.max_abs_error[j]):>10.4g} "
                    f"{a.max_abs_torque[j]:>9.4g} {b.max_abs_torque[j]:>10.4g}")
    rows.append("paper (Table VI)")
    rows.append(head)
    p, f = PAPER_TABLE_VI["pid"], PAPER_TABLE_VI["fuzzy"]
    for j in range(4):
        rows.append(f"J{j + 1:<7} {p['rmse'][j]:>10.4g} {f['rmse'][j]:>11.4g} {p['mae'][j]:>10.4g} "
                    f"{f['mae'][j]:>10.4g} {p['mat'][j]:>9.4g} {f['mat'][j]:>10.4g}")
    return "\n".join(rows)
