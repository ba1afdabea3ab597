r"""The dynamic check of plans: whether the orthosis, simulated, delivers what a plan asks.

:func:`check` puts a plan (or one plan per frame of a trajectory) on an orthosis worn by
the model (rigid coupling) and simulates it: the arm is driven open loop by the plan's
muscle forces ``A(q) f`` and by the task's load, taken as
``tau_load = tau_task - ID_arm(q, qd, qdd)`` and applied as the external joint torque
``-tau_load``; the motors apply ``tau_assist`` plus the orthosis's own inverse dynamics
along the plan plus eq. 3's PID feedback, clipped to their torque limits. The
:class:`Check` reports the drift per joint [rad], the tracking metrics, the motor
torques against the limits and the muscle forces the wearer would need with the assist
actually delivered (:attr:`Check.forces_needed`). ``Check.ok`` holds when every plan is
feasible and passes :meth:`pmfc.planning.Plan.verify`, no motor reached its limit, the
motion stayed in the ranges, the drift stayed within ``tol`` (:data:`DEFAULT_TOL`,
1e-3 rad) and every target force needed within ``target_tol`` (:data:`DEFAULT_TARGET_TOL`,
0.1 %) of the planned one at every output time.

With ``muscles="hill"`` (a planar orthosis, a static plan) the arm is driven by Hill
muscles whose activations track the plan's forces (:class:`pmfc.control.ForceTracking`),
and the check also reports the muscles that cannot make their planned force at that
length and the targets whose Hill force leaves ``target_tol``.

A DH exoskeleton worn by a 3-D model (:class:`pmfc.coupling.WornExoskeleton`) is checked
holding a static plan by :func:`pmfc.simulation.simulate_worn`, its motors driven by the
plan's exoskeleton torques, the exoskeleton's weight and an independent-joint controller
(``controller="pid"`` or ``"fuzzy"``); the same findings are reported, the motor bounds
in both directions.

The method: ``docs/orthosis.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._common import positive, readonly
from .control import ForceTracking, PIDGains, SinusoidalExercise, TrackingMetrics
from .coupling import AttachedOrthosis, WornExoskeleton
from .errors import InfeasibleTorqueError, PmfcValueError
from .estimation import estimate
from .model import Model
from .muscle import HillMuscle, odemis_muscles
from .orthosis import Orthosis
from .planning import Plan
from .simulation import Exercise, SimulationResult, WornSimulationResult, simulate, simulate_worn

__all__ = ["Check", "check", "DEFAULT_TOL", "DEFAULT_TARGET_TOL", "HILL_ACTIVATION_TIME_CONSTANTS"]

#: Default bound of the drift from the planned posture or trajectory [rad] (about 0.057°).
DEFAULT_TOL = 1e-3
#: Default bound of the relative error of a target force the wearer would need (0.1 %).
DEFAULT_TARGET_TOL = 1e-3
#: A motor command beyond ``limit (1 + r) + r`` N·m counts as beyond the limit (feedback rounding at a limit).
_LIMIT_RTOL = 1e-6


@dataclass(frozen=True, repr=False)
class Check:
    """The outcome of :func:`check` (arrays read-only; ``T`` output times, ``P`` plans).

    Attributes
    ----------
    ok : bool
        Whether the orthosis delivers the plan(s): no entry in ``reasons``.
    reasons : tuple of str
        Why not, one line per finding (plan infeasible or failing its re-solve check,
        motor torque limit, left the range, drift, targets); empty when ``ok``.
    drift : ndarray, shape (M,)
        ``max_t |q(t) - q_plan(t)|`` per model coordinate [rad].
    metrics : TrackingMetrics
        RMSE, maximum absolute error [rad] and maximum absolute motor torque [N·m] per
        orthosis joint (named by its model coordinate), over the output times.
    tol, target_tol : float
        The bounds used: drift [rad], relative target error [-].
    coordinates : tuple of str
        The model's coordinates: the columns of ``q`` and ``q_planned``.
    joints : tuple of str
        The model coordinates of the orthosis joints (shoulder, elbow), or a worn
        exoskeleton's joints: the columns of the ``J`` motor arrays.
    muscles : tuple of str
        The columns of the force arrays.
    t : ndarray, shape (T,)
        Output times [s].
    q, q_planned : ndarray, shape (T, M)
        Simulated and planned angles [rad].
    motor_torque : ndarray, shape (T, J)
        Torque the motors applied [N·m] (clipped to ``torque_limits``).
    motor_command : ndarray, shape (T, J)
        What the motors were asked for, feedforward plus feedback, before the clip [N·m].
    motor_planned : ndarray, shape (T, J)
        The feedforward alone along the plan, ``tau_assist + M_o qdd + V_o qd + G_o``
        (:meth:`~pmfc.coupling.AttachedOrthosis.motor_torque`) [N·m].
    torque_limits : ndarray, shape (J,)
        The motors' torque limits [N·m] (``inf``: none); magnitudes (see ``torque_bounds``).
    forces_planned : ndarray, shape (T, N)
        The plan's muscle forces at the output times [N]: what the check drove the arm
        with, or with ``muscles="hill"`` what the Hill muscles tracked
        (:attr:`forces_used` are the forces applied).
    forces_needed : ndarray, shape (T, N)
        Crowninshield's forces for the torque the planned task leaves to the muscles with
        the assist the orthosis delivered, ``estimate(model, q_plan, tau_task -
        P^T interaction_torque)`` [N]; NaN rows where the muscles cannot make it.
    target_muscles : tuple of str
        The plans' target muscles.
    target_error : ndarray, shape (T, len(target_muscles))
        Relative error of each target in ``forces_needed`` against the planned (wanted)
        force, ``(f_needed - f_wanted) / f_wanted`` (in fmax units for a zero target).
    plans_ok : ndarray of bool, shape (P,)
        Per plan: feasible and passing its re-solve check (``plan.verify().ok``).
    plans : tuple of Plan
        The plans checked (one for a static posture).
    simulation : SimulationResult or WornSimulationResult
        The simulation, every signal of it.
    torque_bounds : ndarray, shape (J, 2), optional
        The motors' torque bounds ``[lower, upper]`` [N·m] where they are not
        ``±torque_limits`` (a worn exoskeleton's); ``None`` otherwise.
    """

    ok: bool
    reasons: tuple[str, ...]
    drift: np.ndarray
    metrics: TrackingMetrics
    tol: float
    target_tol: float
    coordinates: tuple[str, ...]
    joints: tuple[str, ...]
    muscles: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    q_planned: np.ndarray
    motor_torque: np.ndarray
    motor_command: np.ndarray
    motor_planned: np.ndarray
    torque_limits: np.ndarray
    forces_planned: np.ndarray
    forces_needed: np.ndarray
    target_muscles: tuple[str, ...]
    target_error: np.ndarray
    plans_ok: np.ndarray
    plans: tuple[Plan, ...]
    simulation: SimulationResult | WornSimulationResult
    torque_bounds: np.ndarray | None = None

    @property
    def forces_used(self) -> np.ndarray:
        """The muscle forces the simulation applied [N], shape (T, N) (``simulation.muscle_forces``)."""
        return self.simulation.muscle_forces

    def summary(self) -> str:
        """A few lines: the verdict, drift, motor torques against their limits, target errors, reasons."""
        deg = np.degrees(self.drift)
        lines = [
            f"check {'passed' if self.ok else 'FAILED'}: {len(self.plans)} plan(s), {self.t[-1]:.4g} s simulated",
            "drift [rad]: " + ", ".join(f"{c} {d:.3g} ({g:.3g}°)" for c, d, g in
                                        zip(self.coordinates, self.drift, deg, strict=True))
            + f" (tolerance {self.tol:g} rad)",
            "motor torque [N·m]: " + ", ".join(
                f"{c} peak {m:.4g} of {lim:.4g}" for c, m, lim in
                zip(self.joints, np.abs(self.motor_command).max(axis=0), self.torque_limits, strict=True))
            if self.torque_bounds is None else "motor torque [N·m]: " + ", ".join(
                f"{c} {lo_c:.4g}..{hi_c:.4g} in [{b[0]:.4g}, {b[1]:.4g}]" for c, lo_c, hi_c, b in
                zip(self.joints, self.motor_command.min(axis=0), self.motor_command.max(axis=0), self.torque_bounds,
                    strict=True)),
        ]
        if self.target_muscles:
            worst = np.nanmax(np.abs(self.target_error), axis=0) if np.isfinite(self.target_error).any() \
                else np.full(len(self.target_muscles), np.nan)
            lines.append("largest target error: " + ", ".join(
                f"{m} {100 * e:.3g} %" for m, e in zip(self.target_muscles, worst, strict=True))
                + f" (tolerance {100 * self.target_tol:g} %)")
        lines += [f"  - {r}" for r in self.reasons]
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<pmfc.Check {'ok' if self.ok else 'failed'}>\n" + self.summary()


def _when(t: np.ndarray, frames: np.ndarray) -> str:
    """``t = 0.1 s`` or ``t = 0.1, 0.15, ... s (n frames)`` for the frames given."""
    shown = ", ".join(f"{t[k]:.4g}" for k in frames[:4])
    more = f", ... ({len(frames)} frames)" if len(frames) > 4 else ""
    return f"t = {shown}{more} s"


def _plan_reasons(plans: Sequence[Plan], times: np.ndarray | None) -> tuple[np.ndarray, list[str]]:
    """Per plan: feasible and verified; and the reasons of those that are not."""
    ok = np.zeros(len(plans), bool)
    infeasible, unverified = [], []
    for k, p in enumerate(plans):
        if p.status != "feasible":
            infeasible.append(k)
        elif not p.verify().ok:
            unverified.append(k)
        else:
            ok[k] = True
    out = []

    def where(ks: list[int]) -> str:
        return "" if times is None else f" at {_when(times, np.array(ks))}"

    if infeasible:
        first = plans[infeasible[0]]
        why = f": {first.reasons[0]}" if first.reasons else ""
        out.append(f"the plan is {first.status}{where(infeasible)}{why}")
    if unverified:
        out.append(f"the plan fails its re-solve check (plan.verify()){where(unverified)}: "
                   f"{plans[unverified[0]].verify()}")
    return ok, out


def _needed_forces(model: Model, Q: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Crowninshield's forces per frame (NaN rows where infeasible) and the infeasible frames."""
    F = np.full((Q.shape[0], model.n_muscles), np.nan)
    bad = np.zeros(Q.shape[0], bool)
    try:
        F[:] = estimate(model, Q, tau).forces
    except InfeasibleTorqueError as e:
        bad[np.asarray(e.frames if e.frames is not None else np.arange(Q.shape[0]), int)] = True
        if (~bad).any():
            F[~bad] = estimate(model, Q[~bad], tau[~bad]).forces
    return F, np.flatnonzero(bad)


def check(
    plan: Plan | Sequence[Plan],
    *,
    orthosis: Orthosis | AttachedOrthosis | WornExoskeleton,
    duration: float = 2.0,
    trajectory: Exercise | None = None,
    tol: float = DEFAULT_TOL,
    target_tol: float = DEFAULT_TARGET_TOL,
    dt: float | None = None,
    gains: PIDGains | None = None,
    controller: Any = None,
    muscles: Any = None,
    rtol: float = 1e-7,
    atol: float = 1e-9,
) -> Check:
    """Simulate a plan (or a plan per frame along a trajectory) on an orthosis and check it.

    See the module docstring for what is simulated and what is reported.

    Parameters
    ----------
    plan : Plan or sequence of Plan
        One plan for a static posture (``pmfc.plan(model, q, tau, targets)`` with ``q`` of
        shape (M,)), or one per frame of a trajectory (``q`` of shape (T, M)): frame ``k``
        is at ``t_k = k duration / (T - 1)``. Every plan's model must have dynamics and
        be the model the orthosis is (to be) attached to.
    orthosis : Orthosis, AttachedOrthosis or WornExoskeleton
        The orthosis; an :class:`~pmfc.orthosis.Orthosis` is attached to the plan's model
        (``orthosis.attach(model)``). A planar one must drive every coordinate of the
        model (arm26: shoulder and elbow). A DH exoskeleton worn by a 3-D model
        (:class:`~pmfc.coupling.WornExoskeleton`, ``alitokhi4`` on ``upper_limb``) is
        checked holding a static plan (:func:`pmfc.simulation.simulate_worn`: the
        coordinates it does not move are held), its motors driven by the plan's
        exoskeleton torques, its own weight and ``controller``.
    duration : float
        Simulated time [s]: how long the posture must be held, or the time of the
        trajectory's last frame.
    trajectory : callable, optional
        ``trajectory(t) -> (q, qd, qdd)`` at the orthosis joints [rad, rad/s, rad/s²],
        accepting an array of times (for example a
        :class:`~pmfc.control.SinusoidalExercise`): the motion the plans were made
        along, which gives their velocities and accelerations. Needed with several
        plans; every plan's posture must be the trajectory's at its time (to 1e-9 rad).
    tol : float
        Largest allowed drift from the planned posture or trajectory [rad].
    target_tol : float
        Largest allowed relative error of a target force the wearer would need [-].
    dt : float, optional
        Output sample period [s] of a static check (0.01 s by default). Along a
        trajectory the outputs are the plans' frames, so ``dt`` must be ``None`` or
        their spacing.
    gains : PIDGains, optional
        Feedback gains; :meth:`~pmfc.control.PIDGains.critically_damped` by default.
    controller : {"pid", "fuzzy"} or JointPID or FuzzyPD, optional
        An independent-joint feedback controller instead of the computed torque
        (``simulate(..., controller=)``); ``"pid"`` and ``"fuzzy"`` are Ali & Tokhi's
        (:data:`pmfc.control.ALI_TOKHI_PID`, :data:`pmfc.experiments.ALI_TOKHI_FUZZY`,
        4 joints). For a worn exoskeleton ``"pid"`` by default.
    muscles : {"hill"} or HillMuscle, optional
        Drive the arm by Hill muscles instead of the plan's forces: ``"hill"`` for the
        model's own (``pmfc.muscle.odemis_muscles(model, tendon="centred")``, a model
        carrying Table 3 of Ödemiş & Baysal such as ``odemis7``), or a
        :class:`~pmfc.muscle.HillMuscle`. Their activations track the plan's forces
        (:class:`~pmfc.control.ForceTracking`, activation dynamics 10 ms / 40 ms), and
        the check also reports each target's Hill force against the plan and every muscle
        that cannot make its planned force at that length. A static plan only.
    rtol : float
        Relative tolerance of the integrator (dimensionless).
    atol : float
        Absolute tolerance of the integrator (rad, rad/s, rad·s).

    Returns
    -------
    Check
        ``ok``, ``drift`` [rad], ``reasons``, ``metrics`` and the signals.

    A motion that leaves a range of motion, or an integrator that fails, is a finding
    (``Check.reasons``), not an error.

    Raises
    ------
    ValueError
        For plans of another model, an orthosis that does not drive every coordinate,
        several plans without a trajectory (or one plan with one), plans whose postures
        are not the trajectory's, or invalid tolerances.
    NoDynamicsError
        If the model has no skeleton.
    """
    plans = _plans_of(plan, tol, target_tol, trajectory)
    positive(duration, "duration", "s")
    positive(rtol, "rtol", "-")
    positive(atol, "atol", "rad, rad/s, rad·s")
    controller = _controller(controller)
    if isinstance(orthosis, WornExoskeleton) or (isinstance(orthosis, Orthosis) and orthosis.kinematics == "dh"):
        if muscles is not None:
            raise PmfcValueError("muscles= (Hill muscles) is for a planar orthosis' arm; a worn exoskeleton is "
                                 "checked with the plan's muscle forces")
        if gains is not None:
            raise PmfcValueError("a worn exoskeleton runs an independent-joint controller: give controller=, not gains")
        return _check_worn(plans, orthosis, controller if controller is not None else _controller("pid"),
                           float(duration), trajectory, tol, target_tol, dt, rtol, atol)
    if controller is not None and gains is not None:
        raise PmfcValueError("give gains (the computed torque) or controller (an independent-joint one), not both")
    system = _attach(orthosis, plans)
    n_joints = getattr(controller, "n_joints", len(system.coordinates))
    if controller is not None and n_joints != len(system.coordinates):
        raise PmfcValueError(f"controller has {n_joints} joints; orthosis {system.orthosis.name!r} has "
                             f"{len(system.coordinates)} ('pid' and 'fuzzy' are Ali & Tokhi's 4-joint tunings: give a "
                             f"JointPID or FuzzyPD of {len(system.coordinates)} joints)")
    model = system.model
    planned = _planned(plans, system, trajectory, float(duration), dt)
    hill = _hill(muscles, model, trajectory)
    closed: dict[str, Any] = {"muscle_forces": planned.sources[0]}
    if hill is not None:
        closed = {"muscles": hill, "muscle_controller": ForceTracking(model.muscles, planned.forces[0]),
                  "activation_time_constants": HILL_ACTIVATION_TIME_CONSTANTS}
    sim = simulate(
        system, planned.exercise, duration=float(duration), external_torque=planned.sources[1],
        motor_feedforward=planned.sources[2], gains=gains, controller=controller, q0=planned.Q[0],
        qd0=planned.V[0], dt=planned.dt, rtol=rtol, atol=atol, on_range="stop", interpolation="cubic", **closed,
    )
    t = np.asarray(sim.t)
    rows = np.zeros(t.size, int) if planned.static else np.arange(t.size)  # the plan of each output time
    Qp, Vp, Ap = planned.Q[rows], planned.V[rows], planned.A[rows]  # the planned motion at the output times
    targets = _targets(plans, model, Qp, planned.tau[rows] - system.to_model(np.asarray(sim.interaction_torque)),
                       rows)

    plans_ok, reasons = _plan_reasons(plans, planned.times)
    reasons += _motor_findings(system, sim)
    if sim.stopped:
        reasons.append(f"the motion left the range of motion: {sim.stopped}")
    drift = np.abs(np.asarray(sim.q) - Qp).max(axis=0)
    reasons += _drift_findings(sim, Qp, drift, model.coordinates, tol, "posture" if planned.static else "trajectory")
    reasons += targets.findings(t, target_tol)
    if hill is not None:
        reasons += _hill_findings(hill, model, plans[0], planned.Q[0], t, np.asarray(sim.muscle_forces), target_tol)

    ro = readonly
    return Check(
        ok=not reasons, reasons=tuple(reasons), drift=ro(drift), metrics=sim.metrics(), tol=float(tol),
        target_tol=float(target_tol), coordinates=model.coordinates, joints=system.coordinates,
        muscles=model.muscles, t=ro(t), q=ro(sim.q), q_planned=ro(Qp), motor_torque=ro(sim.motor_torque),
        motor_command=ro(sim.motor_command),
        motor_planned=ro(system.motor_torque(Qp, Vp, Ap, planned.assist[rows])),
        torque_limits=ro(np.asarray(system.orthosis.torque_limits, float)), forces_planned=ro(planned.forces[rows]),
        forces_needed=ro(targets.needed), target_muscles=targets.muscles, target_error=ro(targets.error),
        plans_ok=ro(plans_ok, bool), plans=plans, simulation=sim,
    )


#: Activation dynamics of :func:`check`'s Hill-muscle arm, ``(tau_act, tau_deact)`` [s] (Thelen 2003).
HILL_ACTIVATION_TIME_CONSTANTS = (0.01, 0.04)


def _hill(muscles: Any, model: Model, trajectory: Exercise | None) -> HillMuscle | None:
    """``check``'s ``muscles=``: None, "hill" (the model's Table 3 muscles) or a HillMuscle."""
    if muscles is None:
        return None
    if trajectory is not None:
        raise PmfcValueError("muscles='hill' checks one static plan; along a trajectory it is not supported yet")
    if isinstance(muscles, HillMuscle):
        return muscles
    if isinstance(muscles, str) and muscles == "hill":
        if "odemis2018" not in (model.metadata or {}):
            raise PmfcValueError(f"muscles='hill' needs a model that carries Hill muscle data (Table 3 of Ödemiş & "
                                 f"Baysal, like 'odemis7'); model {model.name!r} has none: pass a "
                                 "pmfc.muscle.HillMuscle as muscles=")
        return odemis_muscles(model, tendon="centred")
    raise PmfcValueError(f"muscles must be None, 'hill' or a pmfc.muscle.HillMuscle, got {muscles!r:.60}")


def _hill_findings(hill: HillMuscle, model: Model, plan: Plan, q: np.ndarray, t: np.ndarray, F: np.ndarray,
                   target_tol: float) -> list[str]:
    """Muscles whose planned force needs an activation outside [0, 1]; targets the Hill muscles miss."""
    out = []
    L = model.paths.lengths(q[None])[0]
    F1 = hill.active_forces(1.0, L, 0.0)
    Fp = hill.passive_forces(L)
    fmax = np.asarray(hill.fmax, float)
    slack = target_tol * fmax  # the same tolerance as the targets', in fmax units
    for j, m in enumerate(model.muscles):
        f = float(plan.forces[j])
        if f > Fp[j] + F1[j] + slack[j]:
            out.append(f"muscle {m}: its planned {f:.4g} N is beyond its Hill force at full activation at this "
                       f"length ({Fp[j] + F1[j]:.4g} N)")
        elif Fp[j] > f + slack[j]:
            out.append(f"muscle {m}: its passive Hill force at this length ({Fp[j]:.4g} N) is above its planned "
                       f"{f:.4g} N")
    for tr in plan.targets:
        j = model.muscle_index(tr.muscle)
        f = float(plan.forces[j])  # what the plan gives the muscle (its target, where the plan is feasible)
        err = (F[:, j] - f) / (f if f > 0 else fmax[j])
        bad = np.flatnonzero(np.abs(err) > target_tol)
        if bad.size:
            k = int(bad[np.argmax(np.abs(err[bad]))])
            out.append(f"target {tr.muscle} ({tr.label}): the Hill muscle made {F[k, j]:.4g} N against the plan's "
                       f"{f:.4g} N ({100 * err[k]:+.3g} %) at t = {t[k]:.4g} s ({bad.size} of {t.size} "
                       f"output times beyond {100 * target_tol:g} %)")
    return out


def _controller(controller: Any) -> Any:
    """``check``'s ``controller=``: None, "pid", "fuzzy" (Ali & Tokhi's), or a controller object."""
    if controller is None or not isinstance(controller, str):
        return controller
    if controller == "pid":
        from .control import ALI_TOKHI_PID

        return ALI_TOKHI_PID
    if controller == "fuzzy":
        from .experiments import ALI_TOKHI_FUZZY

        return ALI_TOKHI_FUZZY
    raise PmfcValueError(f"controller must be 'pid', 'fuzzy', a JointPID or a FuzzyPD, got {controller!r:.40}")


def _check_worn(plans: Sequence[Plan], orthosis: Orthosis | WornExoskeleton, controller: Any, duration: float,
                trajectory: Exercise | None, tol: float, target_tol: float, dt: float | None, rtol: float,
                atol: float) -> Check:
    """:func:`check` of a static plan on a worn DH exoskeleton (:func:`pmfc.simulation.simulate_worn`)."""
    if trajectory is not None:
        raise PmfcValueError("a worn exoskeleton is checked holding one static plan; trajectories are not supported "
                             "yet")
    p = plans[0]
    if isinstance(orthosis, WornExoskeleton):
        worn = orthosis
    else:
        if p.model is None:
            raise PmfcValueError("this plan carries no model; pass orthosis=orthosis.attach(model)")
        worn = orthosis.attach(p.model)  # type: ignore[assignment]
    model = worn.model
    if p.coordinates != model.coordinates or p.muscles != model.muscles:
        raise PmfcValueError(f"the plan is for another model (coordinates {list(p.coordinates)}); the exoskeleton is "
                             f"worn by {model.name!r}")
    names = tuple(f"motor_{j}" for j in worn.orthosis.coordinates)
    ts = p.torque_set
    if ts is None or tuple(ts.actuators) != names:
        raise PmfcValueError(f"the plan was not made with this exoskeleton as its device (its actuators are "
                             f"{list(ts.actuators) if ts is not None else 'none'}; want {list(names)}): "
                             f"pmfc.plan(..., device=orthosis.attach(model))")
    q = np.asarray(p.q, float)
    tau_e = np.asarray(p.device_forces, float)
    load = np.asarray(p.tau_task, float) - np.asarray(model.joint_torques(q), float)
    sim = simulate_worn(worn, q, duration=duration, controller=controller, muscle_forces=p.forces,
                        external_torque=-load, feedforward=tau_e, dt=0.01 if dt is None else float(dt),
                        on_range="stop", rtol=rtol, atol=atol)
    t = np.asarray(sim.t)
    rows = np.zeros(t.size, int)
    Qp = np.tile(q, (t.size, 1))
    targets = _targets(plans, model, Qp, np.asarray(p.tau_task, float) - np.asarray(sim.interaction_torque), rows)
    plans_ok, reasons = _plan_reasons(plans, None)
    bounds = np.asarray(worn.orthosis.torque_bounds, float)
    command = np.asarray(sim.motor_command)
    for j, name in enumerate(worn.orthosis.coordinates):
        lo, hi = bounds[j]
        over = (command[:, j] < lo * (1 + _LIMIT_RTOL) - _LIMIT_RTOL) | (command[:, j] > hi * (1 + _LIMIT_RTOL)
                                                                         + _LIMIT_RTOL)
        if over.any():
            k = int(np.flatnonzero(over)[0])
            reasons.append(f"motor torque bound: {name} needs {command[k, j]:.4g} N·m, outside [{lo:.4g}, {hi:.4g}] "
                           f"N·m at t = {t[k]:.4g} s ({int(over.sum())} of {t.size} output times)")
    if sim.stopped:
        reasons.append(f"the hold stopped early: {sim.stopped}")
    # The hold's muscle torque is linearised about the plan's posture: trusted to target_tol of it.
    scale = max(1.0, float(np.abs(model.paths.moment_arms(q[None])[0] @ p.forces).max()))
    if sim.muscle_torque_error > target_tol * scale:
        reasons.append(f"the check's model is out of its range: its linearised muscle torque is "
                       f"{sim.muscle_torque_error:.3g} N·m off the exact one (more than target_tol of the muscles' "
                       f"{scale:.4g} N·m), where the hold moved furthest from the plan's posture")
    drift = np.abs(np.asarray(sim.q) - Qp).max(axis=0)
    reasons += _drift_findings(sim, Qp, drift, model.coordinates, tol, "posture")
    reasons += targets.findings(t, target_tol)
    qe_plan = worn.exoskeleton_angles(q)
    planned_motor = tau_e + worn.orthosis.gravity_torque(qe_plan)
    ro = readonly
    return Check(
        ok=not reasons, reasons=tuple(reasons), drift=ro(drift), metrics=sim.metrics(), tol=float(tol),
        target_tol=float(target_tol), coordinates=model.coordinates, joints=tuple(worn.orthosis.coordinates),
        muscles=model.muscles, t=ro(t), q=ro(sim.q), q_planned=ro(Qp), motor_torque=ro(sim.motor_torque),
        motor_command=ro(command), motor_planned=ro(np.tile(planned_motor, (t.size, 1))),
        torque_limits=ro(np.asarray(worn.orthosis.torque_limits, float)),
        forces_planned=ro(np.tile(p.forces, (t.size, 1))),
        forces_needed=ro(targets.needed), target_muscles=targets.muscles, target_error=ro(targets.error),
        plans_ok=ro(plans_ok, bool), plans=tuple(plans), simulation=sim, torque_bounds=ro(bounds),
    )


def _plans_of(plan: Plan | Sequence[Plan], tol: float, target_tol: float, trajectory: Exercise | None,
              ) -> tuple[Plan, ...]:
    """The plans as a tuple, checked against the tolerances and the trajectory (one plan without, several with)."""
    try:
        plans = (plan,) if isinstance(plan, Plan) else tuple(plan)
    except TypeError:
        plans = ()
    if not plans or not all(isinstance(p, Plan) for p in plans):
        raise PmfcValueError(f"plan must be a Plan or a non-empty sequence of Plans (pmfc.plan(...)), got "
                             f"{type(plan).__name__}")
    positive(tol, "tol", "rad")
    positive(target_tol, "target_tol", "-")
    if trajectory is None and len(plans) != 1:
        raise PmfcValueError(f"{len(plans)} plans need trajectory=... (the motion they were made along)")
    if trajectory is not None and len(plans) < 2:
        raise PmfcValueError("a trajectory needs a plan per frame (at least two); check one plan without trajectory")
    return plans


def _attach(orthosis: Orthosis | AttachedOrthosis, plans: Sequence[Plan]) -> AttachedOrthosis:
    """The orthosis worn by the plans' model (an Orthosis is attached to it), checked to fit the plans."""
    if isinstance(orthosis, AttachedOrthosis):
        system = orthosis
    elif isinstance(orthosis, Orthosis):
        model = plans[0].model  # the plan's own model: a Plan keeps it for verify()
        if model is None:
            raise PmfcValueError("this plan carries no model; pass orthosis=orthosis.attach(model)")
        attached = orthosis.attach(model)
        assert isinstance(attached, AttachedOrthosis)  # a planar orthosis; a DH one goes to _check_worn
        system = attached
    else:
        raise PmfcValueError(f"orthosis must be an Orthosis, an AttachedOrthosis or a WornExoskeleton, got "
                             f"{type(orthosis).__name__}")
    model = system.model
    for k, p in enumerate(plans):
        if p.coordinates != model.coordinates or p.muscles != model.muscles:
            raise PmfcValueError(f"plan {k} is for another model (coordinates {list(p.coordinates)}); the orthosis is "
                                 f"attached to {model.name!r} ({list(model.coordinates)})")
    if len(set(int(i) for i in system.index)) != model.n_coordinates:
        raise PmfcValueError(f"the orthosis drives {list(system.coordinates)} but model {model.name!r} has "
                             f"{list(model.coordinates)}: check needs every coordinate driven")
    return system


@dataclass(frozen=True)
class _Planned:
    """What the plans ask, one row per plan (``P`` rows, model order unless said).

    ``Q, V, A`` the planned motion [rad, rad/s, rad/s²] (zero velocity and acceleration
    for a static posture); ``tau`` the task torque [N·m]; ``forces`` the muscle forces [N];
    ``assist`` the assist torque [N·m]; ``load`` the task's load, ``tau - ID_arm(Q, V, A)``
    [N·m]. ``exercise`` the motion for the controller (orthosis joints), ``dt`` the output
    period [s], ``times`` the plans' times along a trajectory [s] (``None``: static).
    """

    static: bool
    exercise: Exercise
    dt: float
    times: np.ndarray | None
    Q: np.ndarray
    V: np.ndarray
    A: np.ndarray
    tau: np.ndarray
    forces: np.ndarray
    assist: np.ndarray
    load: np.ndarray
    index: np.ndarray

    @property
    def sources(self) -> tuple[Any, Any, Any]:
        """:func:`simulate`'s ``muscle_forces``, ``external_torque`` (``-load``) and ``motor_feedforward``."""
        if self.static:
            return self.forces[0], -self.load[0], self.assist[0, self.index]
        return self.forces, -self.load, self.assist[:, self.index]


def _planned(plans: Sequence[Plan], system: AttachedOrthosis, trajectory: Exercise | None, duration: float,
             dt: float | None) -> _Planned:
    """The plans' arrays and motion: at one posture, or along ``trajectory`` (checked to pass their postures)."""
    idx = np.asarray(system.index)
    Q = np.array([p.q for p in plans])
    times = None
    if trajectory is None:
        grid_dt = 0.01 if dt is None else float(dt)
        exercise: Exercise = SinusoidalExercise(center=Q[0, idx], amplitude=0.0, frequency=0.0)
        V = A = np.zeros_like(Q)
    else:
        exercise = trajectory
        times = np.linspace(0.0, duration, len(plans))
        grid_dt = float(times[1] - times[0])
        if dt is not None and abs(float(dt) - grid_dt) > 1e-12 * max(1.0, grid_dt):
            raise PmfcValueError(f"along a trajectory the outputs are the plans' frames, {grid_dt:.6g} s apart; got "
                                 f"dt={dt}")
        Qo, Vo, Ao = (np.atleast_2d(x) for x in trajectory(times))
        off = np.abs(system.to_model(Qo) - Q)
        if off.max() > 1e-9:
            k = int(np.argmax(off.max(axis=1)))
            raise PmfcValueError(
                f"plan {k}'s posture {np.round(Q[k], 6).tolist()} rad is not the trajectory's at t = {times[k]:.6g} s "
                f"({np.round(system.to_model(Qo)[k], 6).tolist()} rad); frame k is at k * duration / (T - 1) with "
                f"duration={duration}"
            )
        V, A = system.to_model(Vo), system.to_model(Ao)
    tau = np.array([p.tau_task for p in plans])
    load = tau - np.atleast_2d(system.model.joint_torques(Q, V, A))
    return _Planned(trajectory is None, exercise, grid_dt, times, Q, V, A, tau, np.array([p.forces for p in plans]),
                    np.array([p.tau_assist for p in plans]), load, idx)


def _motor_findings(system: AttachedOrthosis, sim: SimulationResult) -> list[str]:
    """One reason per motor whose command went beyond its torque limit (beyond the feedback's rounding)."""
    limits = np.asarray(system.orthosis.torque_limits, float)
    command = np.asarray(sim.motor_command)
    t, n = np.asarray(sim.t), len(sim.t)
    over = np.abs(command) > limits * (1 + _LIMIT_RTOL) + _LIMIT_RTOL
    out = []
    for j, (oj, c) in enumerate(zip(system.orthosis.coordinates, system.coordinates, strict=True)):
        sat = np.flatnonzero(over[:, j])
        if sat.size:
            k, peak = int(sat[0]), int(sat[np.argmax(np.abs(command[sat, j]))])
            out.append(
                f"motor torque limit: {oj} ({c}) needs {abs(command[k, j]):.4g} N·m > {limits[j]:.4g} N·m at "
                f"t = {t[k]:.4g} s (beyond it at {sat.size} of {n} output times, up to {abs(command[peak, j]):.4g} "
                f"N·m at t = {t[peak]:.4g} s)"
            )
    return out


def _drift_findings(sim: SimulationResult | WornSimulationResult, Qp: np.ndarray, drift: np.ndarray,
                    coordinates: Sequence[str], tol: float, what: str) -> list[str]:
    """One reason per coordinate that drifted beyond ``tol`` [rad] from the planned ``what``."""
    t, q = np.asarray(sim.t), np.asarray(sim.q)
    out = []
    for i in np.flatnonzero(drift > tol):
        k = int(np.argmax(np.abs(q[:, i] - Qp[:, i])))
        out.append(f"drift: {coordinates[int(i)]} off the planned {what} by {drift[i]:.3g} rad "
                   f"({math.degrees(drift[i]):.3g}°) at t = {t[k]:.4g} s (tolerance {tol:g} rad)")
    return out


@dataclass(frozen=True)
class _Targets:
    """The forces the wearer would need with the assist delivered, and the plans' targets in them.

    ``needed`` (T, N) [N], NaN rows at ``no_muscles`` (frames the muscles cannot make);
    ``wanted`` (T, n) the targets' forces [N] and ``error`` (T, n) their relative errors,
    columns ``muscles`` (labels ``labels``, model muscle indices ``cols``).
    """

    muscles: tuple[str, ...]
    labels: tuple[str, ...]
    cols: list[int]
    needed: np.ndarray
    no_muscles: np.ndarray
    wanted: np.ndarray
    error: np.ndarray

    def findings(self, t: np.ndarray, target_tol: float) -> list[str]:
        """Where the muscles could not make the torque, and each target missed by more than ``target_tol``."""
        out = []
        if self.no_muscles.size:
            out.append("the muscles cannot make the torque the task leaves them with the assist delivered at "
                       + _when(t, self.no_muscles))
        for a, m in enumerate(self.muscles):
            bad = np.flatnonzero(np.abs(self.error[:, a]) > target_tol)
            if bad.size:
                k = int(bad[np.argmax(np.abs(self.error[bad, a]))])
                out.append(
                    f"target {m} ({self.labels[a]}): with the assist delivered the wearer would need "
                    f"{self.needed[k, self.cols[a]]:.4g} N, the target is {self.wanted[k, a]:.4g} N "
                    f"({100 * self.error[k, a]:+.3g} %) at t = {t[k]:.4g} s "
                    f"({bad.size} of {t.size} output times beyond {100 * target_tol:g} %)"
                )
        return out


def _targets(plans: Sequence[Plan], model: Model, Qp: np.ndarray, tau_left: np.ndarray, rows: np.ndarray) -> _Targets:
    """Crowninshield's forces for ``tau_left`` [N·m] at ``Qp`` and the targets' errors (``rows``: plan per time)."""
    needed, no_muscles = _needed_forces(model, Qp, tau_left)
    target_muscles = tuple(tr.muscle for tr in plans[0].targets)
    labels = tuple(tr.label for tr in plans[0].targets)
    for k, p in enumerate(plans):
        if tuple(tr.muscle for tr in p.targets) != target_muscles:
            raise PmfcValueError(f"plan {k} has targets {[tr.muscle for tr in p.targets]}, plan 0 "
                                 f"{list(target_muscles)}: the plans of a trajectory must share their target muscles")
    wanted = np.array([[tr.wanted for tr in p.targets] for p in plans]).reshape(len(plans), -1)[rows]
    cols = [model.muscle_index(m) for m in target_muscles]
    fmax = np.asarray(model.fmax)[cols]
    with np.errstate(invalid="ignore", divide="ignore"):
        terr = np.where(wanted > 0, (needed[:, cols] - wanted) / np.where(wanted > 0, wanted, 1.0),
                        (needed[:, cols] - wanted) / fmax)
    return _Targets(target_muscles, labels, cols, needed, no_muscles, wanted, terr)
