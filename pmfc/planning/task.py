"""One task's planning data, built once: the scaled problem for any set of targets, and why targets fail."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesdd

from ..device import IdealDevice, TorqueDevice, TorqueSet
from ..estimation import Estimate
from ..model import Model
from .engine import FREE, Problem, target_state

__all__ = ["TaskSetup", "clean_rows", "free_targets", "diagnose"]


@dataclass(frozen=True)
class TaskSetup:
    """The planner's data of one task (posture, task torque, device, objective, hand force).

    Built once by :meth:`build` and shared by :func:`plan` and :func:`pmfc.sweep` (whose
    points of one task differ only in their targets). With a hand force, ``ts`` carries
    its three columns ``-J^T`` after the device's ``n_device`` actuators:
    ``B a + E p - J^T F = tau_task``.
    """

    model: Model
    q: np.ndarray
    tau: np.ndarray
    nominal: Estimate
    device: TorqueDevice
    ts: TorqueSet
    n_device: int
    J: np.ndarray | None  # (3, M) hand Jacobian, when the hand force is a variable
    hand: tuple[np.ndarray, np.ndarray, float | None] | None
    B: np.ndarray  # (M, N) A diag(fmax)
    c: np.ndarray  # (N,) the wearer's cost weights (fmax / (sigma PCSA))^2
    H: np.ndarray  # (N, M) h(nu) = H nu
    a0: np.ndarray  # (N,) nominal activations
    Qp: np.ndarray  # (K, K) the assist term of the objective
    ideal: bool  # unbounded unit-column device: its joints leave the balance
    sc: np.ndarray  # (K,) actuator force scales (about |bound|)

    @classmethod
    def build(cls, model: Model, q: np.ndarray, tau: np.ndarray, nominal: Estimate, device: TorqueDevice | None,
              nontarget: str | np.ndarray, hand: tuple[np.ndarray, np.ndarray, float | None] | None = None,
              ) -> TaskSetup:
        """The task's data: the device's torque set at ``q`` (with the hand force's columns), scales, weights."""
        fmax = model.fmax
        dev = device if device is not None else IdealDevice()
        ts = dev.torque_set(model, q)
        n_device = ts.E.shape[1]
        J = None
        if hand is not None:  # the wearer's hand force F: B a + E p - J^T F = tau_task
            J = model.hand_jacobian(q)
            ts = TorqueSet(np.hstack([ts.E, -J.T]), np.concatenate([ts.lower, hand[0]]),
                           np.concatenate([ts.upper, hand[1]]), ts.actuators + ("F_x", "F_y", "F_z"), ts.notes)
        K = ts.E.shape[1]
        B = np.asarray(nominal.moment_arms) * fmax
        c = (fmax / (model.specific_tension * model.pcsa)) ** 2
        Qp = np.zeros((K, K))
        min_assist = isinstance(nontarget, str) and nontarget == "min_assist"
        if min_assist:  # the device's torque only, not the hand's
            Qp[:n_device, :n_device] = ts.E[:, :n_device].T @ ts.E[:, :n_device]
        # An ideal device (unit columns, unbounded) leaves the torque of its joints free:
        # those balance rows and actuators leave the QP (a smaller, better-conditioned one).
        ideal = bool(not np.any(np.isfinite(ts.lower)) and not np.any(np.isfinite(ts.upper))
                     and np.all(np.sum(ts.E != 0, axis=0) == 1) and np.all(np.abs(ts.E).sum(axis=0) == 1)
                     and not min_assist)
        # Actuator forces scaled to about [-1, 1] (the solver's variables).
        bound = np.maximum(np.where(np.isfinite(ts.lower), np.abs(ts.lower), 0.0),
                           np.where(np.isfinite(ts.upper), np.abs(ts.upper), 0.0))
        sc = np.where(bound > 0, bound, 1.0)
        return cls(model, q, tau, nominal, dev, ts, n_device, J, hand, B, c, (B / (2.0 * c)).T,
                   np.asarray(nominal.activations), Qp, ideal, sc)

    @property
    def cap(self) -> float:
        """The largest torque the muscles can make at a joint, plus 1 [N·m] (the balance's scale)."""
        return float((np.abs(self.B).sum(axis=1) + 1.0).max())

    def weights(self, idx: np.ndarray, nontarget: str | np.ndarray) -> np.ndarray:
        """The non-target objective's weights ``w`` of ``sum_k w_k (a_k - a0_k)^2`` (zero on the targets)."""
        N = self.B.shape[1]
        nt = np.ones(N, dtype=bool)
        nt[idx] = False
        w_a = np.zeros(N)
        if not isinstance(nontarget, str):  # per-muscle weights (checked by check_nontarget)
            w_a[nt] = nontarget[nt]
        elif nontarget in ("min_change", "relative"):
            w_a[nt] = 1.0 if nontarget == "min_change" else 1.0 / np.maximum(self.a0[nt], 0.01) ** 2
        return w_a

    def problem(self, fixed: dict[int, float], w: np.ndarray, ref: np.ndarray) -> Problem | None:
        """The scaled problem for targets ``fixed`` (muscle -> activation); None when they are inconsistent."""
        M, ts, B, H, tau = self.B.shape[0], self.ts, self.B, self.H, self.tau
        system = free_targets(H, fixed)
        if system is None:
            nu_p, Z = np.zeros(M), np.eye(M)
        else:
            _, nu_p, Z, consistent, _ = system
            if not consistent:
                return None
        if self.ideal:  # joints with free torque drop out of the balance; the rest get none
            rows = np.flatnonzero(~np.any(ts.E != 0, axis=1))
            return Problem(B[rows], clean_rows(H @ Z, H), H @ nu_p, Z, nu_p, tau[rows], np.zeros((len(rows), 0)),
                            np.zeros(0), np.zeros(0), fixed, w, ref, np.zeros((0, 0)), np.zeros(0))
        sc = self.sc
        return Problem(B, clean_rows(H @ Z, H), H @ nu_p, Z, nu_p, tau, ts.E * sc, ts.lower / sc, ts.upper / sc,
                        fixed, w, ref, sc[:, None] * self.Qp * sc[None, :], sc,
                        None if self.hand is None else self.hand[2], self.c)


def clean_rows(HZ: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``H Z`` with its rounding-level entries set to zero.

    ``Z`` has orthonormal columns, so an entry below 1e-12 of its row's ``|H_j|`` is the
    rounding of an exact zero (a muscle with no moment arm in that direction); left in,
    a constraint ``1e-17 y <= -0.5`` would pass for ``y = 1e17``.
    """
    out = HZ.copy()
    out[np.abs(out) <= 1e-12 * np.linalg.norm(H, axis=1, keepdims=True)] = 0.0
    return out


def free_targets(
    H: np.ndarray, fixed: dict[int, float],
) -> tuple[list[int], np.ndarray, np.ndarray, bool, float] | None:
    """The free targets' equalities ``h_j(nu) = alpha_j``, solved once for the search and the reasons.

    Returns ``(muscles, nu_p, Z, consistent, residual)``: the least-norm solution, a basis
    of the null space, whether the residual ``max |H_T nu_p - alpha_T|`` [activation] is
    at rounding level, and that residual; ``None`` without free targets.
    """
    free_t = [j for j, al in fixed.items() if target_state(al) == FREE]
    if not free_t:
        return None
    HT, rhs = H[free_t], np.array([fixed[j] for j in free_t])
    U, sv, Vt, info = dgesdd(HT)  # LAPACK's divide and conquer, as np.linalg.svd (half its overhead)
    if info != 0:
        U, sv, Vt = np.linalg.svd(HT)
    rank = int(np.sum(sv > 1e-12 * sv[0]))
    # The least-norm solution on the same numerical rank as the null space Z: nu_p ⊥ Z.
    nu_p = Vt[:rank].T @ ((U[:, :rank].T @ rhs) / sv[:rank])
    resid = float(np.abs(HT @ nu_p - rhs).max())
    return free_t, nu_p, Vt[rank:].T, resid <= 1e-10 * max(rhs.max(), 1e-3), resid


def diagnose(model: Model, H: np.ndarray, ts: TorqueSet, fixed: dict[int, float]) -> list[str]:
    """Why targets cannot be met: the consistency of the targets and the device."""
    out = []
    system = free_targets(H, fixed)
    if system is not None and not system[3]:
        free_t, _, Z, _, resid = system
        names = ", ".join(model.muscles[j] for j in free_t)
        out.append(
            f"targets {names} are inconsistent: {len(free_t)} free targets but rank(A_T) = "
            f"{H.shape[1] - Z.shape[1]}; least-squares residual {resid:.3g} in activations")
    unact = np.flatnonzero(~np.any(ts.E != 0, axis=1))
    if unact.size:
        out.append("no assist at " + ", ".join(model.coordinates[i] for i in unact)
                   + ": the muscles must make the task torque there alone")
    if np.any(np.isfinite(ts.lower)) or np.any(np.isfinite(ts.upper)):
        if ts.notes:
            out.append("device force limits at this posture: " + "; ".join(ts.notes))
        else:
            out.append(f"device force limits: {np.round(ts.lower, 3).tolist()} <= p <= "
                       f"{np.round(ts.upper, 3).tolist()}")
    return out
