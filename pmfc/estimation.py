r"""Crowninshield estimation of muscle forces, for one posture or a batch of frames.

.. math::

    \min_f \sum_j \left(\frac{f_j}{\mathrm{PCSA}_j}\right)^r \quad \text{s.t.} \quad
    A(q) f = \tau,\; 0 \le f \le f_{max}

(DESIGN §3.1; ``r = 2`` by default, Crowninshield & Brand used ``r = 3``). It is solved
in activations ``a = f / fmax`` (:mod:`pmfc.kkt`), forces are reported in newtons, and
every answer is certified by its KKT residuals before it is returned: an answer that
fails is polished by Newton steps from its own multipliers or handed to the next
backend, and if none passes, :class:`~pmfc.errors.CertificationError` is raised.

The certificate bounds the torque error in newton-metres as well as the dimensionless
KKT residuals (:mod:`pmfc.kkt`): ``max_i |A f - tau|_i <= tol * (1 N·m + max_i |tau_i|)``.

Inputs are checked before any work: every public parameter by type, sign and finiteness
(messages name the parameter), and the physical quantities for the scales within which
double-precision solving and the certificate's tolerances mean something
(:data:`SCALE_LIMITS`, :data:`MAX_EXPONENT`), raising :class:`~pmfc.errors.ScaleError`
(a ``ValueError``) that names the quantity, the value found and the range.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import kkt
from ._common import freeze, readonly, real
from .errors import CertificationError, InfeasibleTorqueError, PmfcTypeError, PmfcValueError, ScaleError
from .model import SPECIFIC_TENSION, Model, _hint_transposed, as_frames, check_range_tol
from .model import _names as _checked_names
from .solvers import available_solvers, get_solver
from .solvers.highs import linprog_highs
from .solvers.newton import solve_newton
from .solvers.qpsolvers_ import QP_SOLVERS

__all__ = ["Estimate", "estimate", "estimate_from_arrays", "capacity_shortfall", "SCALE_LIMITS", "MAX_EXPONENT",
           "MIN_TOL", "MAX_TOL"]

#: Largest exponent ``r`` accepted. Measured (arm26, upper_limb, random postures and
#: loads): Newton's answers certify for every frame up to r = 4; from r = 5 to 6 some frames
#: of the many-muscle models stop converging and, with no other backend certifying them,
#: raise CertificationError; at r = 10 half the frames do; beyond 10 almost none
#: certifies (a^r is too flat near zero). Small models still work at r = 10.
MAX_EXPONENT = 10.0
#: Range of the certification tolerance ``tol``: below 1e-12 the Newton method's own
#: stopping test (1e-12) cannot meet it; above 1e-2 the certificate certifies little.
MIN_TOL, MAX_TOL = 1e-12, 1e-2
#: The ranges (inclusive) checked before solving, per quantity: ``(low, high, unit)``.
#: ``pcsa``, ``fmax`` and ``specific_tension`` per entry; ``moment_arms`` the largest
#: ``|A_ij|`` of each joint (a joint without any muscle, all zeros, is allowed); ``tau``
#: every ``|tau_i|`` (high only; zero torques are allowed); ``fmax / (specific_tension *
#: pcsa)`` per muscle, the weights' scale. Inside them the scaled problem's numbers (joint
#: capacities up to about 1e11 N·m per muscle, weights within 1e±4r) stay well inside double
#: precision and HiGHS's limits (it takes 1e20 for infinity); far outside, the
#: certificate's absolute torque tolerance (:mod:`pmfc.kkt`) or HiGHS's fail.
SCALE_LIMITS: dict[str, tuple[float, float, str]] = {
    "pcsa": (1e-10, 1e2, "m²"),
    "fmax": (1e-6, 1e9, "N"),
    "specific_tension": (1e3, 1e8, "N/m²"),
    "moment_arms": (1e-9, 1e2, "m"),
    "tau": (0.0, 1e13, "N·m"),
    "fmax / (specific_tension * pcsa)": (1e-4, 1e4, ""),
}


def _floats(value: Any, name: str) -> np.ndarray:
    """``value`` as a float array, or TypeError naming ``name`` (strings, objects)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PmfcTypeError(f"{name} must be an array of numbers, got {type(value).__name__}") from None


def _check_exponent(exponent: Any) -> float:
    """The exponent as a float in (1, MAX_EXPONENT]; TypeError or ValueError naming it."""
    r = real(exponent, "exponent")
    if not np.isfinite(r) or r <= 1.0:
        raise PmfcValueError(f"exponent must be a finite number > 1, got {exponent}")
    if r > MAX_EXPONENT:
        raise ScaleError("exponent", r, 1.0, MAX_EXPONENT, "",
                         problem=f"exponent {r:g} is above {MAX_EXPONENT:g}, the largest pmfc solves and certifies "
                                 "(the criterion a^r is too flat near zero beyond it)")
    return r


def _check_tol(tol: Any) -> float:
    """The certification tolerance as a float in [MIN_TOL, MAX_TOL]; TypeError or ValueError naming it."""
    t = real(tol, "tol")
    if not np.isfinite(t) or t <= 0.0:
        raise PmfcValueError(f"tol must be a finite number > 0, got {tol}")
    if not MIN_TOL <= t <= MAX_TOL:
        raise PmfcValueError(f"tol must be within [{MIN_TOL:g}, {MAX_TOL:g}], got {t:g}")
    return t


def _check_solver(solver: Any) -> None:
    """``solver`` is None or a str; TypeError naming it."""
    if solver is not None and not isinstance(solver, str):
        raise PmfcTypeError(f"solver must be a backend name (str) or None, got {type(solver).__name__} {solver!r}")


def _check_range(name: str, values: np.ndarray) -> None:
    """ScaleError where an entry of ``values`` (positive magnitudes) is outside ``SCALE_LIMITS[name]``."""
    lo, hi, unit = SCALE_LIMITS[name]
    v = np.asarray(values, float)
    if v.size == 0:
        return
    top, bottom = float(v.max()), float(v.min())  # two reductions (this runs on every estimate)
    if top > hi:
        raise ScaleError(name, top, lo, hi, unit)
    if bottom < lo:
        raise ScaleError(name, bottom, lo, hi, unit)


def check_scales(A: np.ndarray, Tau: np.ndarray, pcsa: np.ndarray, fmax: np.ndarray,
                 specific_tension: float) -> None:
    """Raise :class:`~pmfc.errors.ScaleError` for a quantity outside :data:`SCALE_LIMITS`.

    ``A`` (T, M, N) [m], ``Tau`` (T, M) [N·m], ``pcsa`` (N,) [m²], ``fmax`` (N,) [N],
    ``specific_tension`` [N/m²], all finite (checked before).
    """
    _check_range("specific_tension", np.array([specific_tension]))
    _check_range("pcsa", pcsa)
    _check_range("fmax", fmax)
    _check_range("fmax / (specific_tension * pcsa)", fmax / (specific_tension * pcsa))
    if A.shape[-1]:
        arm = np.abs(A).max(axis=-1)
        lo, hi, unit = SCALE_LIMITS["moment_arms"]
        top = float(arm.max()) if arm.size else 0.0
        if top > hi:
            raise ScaleError("moment_arms", top, lo, hi, unit)
        if top and float(arm.min()) < lo:  # the largest arm of some joint is small: is it zero (no muscle)?
            _check_range("moment_arms", arm[arm > 0])
    if Tau.size:
        lo, hi, unit = SCALE_LIMITS["tau"]
        top = float(np.abs(Tau).max())
        if top > hi:
            raise ScaleError("tau", top, lo, hi, unit)



def residual_scale(cap: np.ndarray, Tau: np.ndarray) -> np.ndarray:
    """Per-joint scale of Newton's residual test: ``min(cap_i, 1 N·m + max_k |tau_k|)`` [N·m], (T, M).

    Newton stops at ``|B a - tau|_i <= 1e-12 * scale_i``: within both the certificate's
    relative primal test (``cap``) and its torque test in N·m (:mod:`pmfc.kkt`), even
    where the capacity dwarfs the torque.
    """
    tau_scale = 1.0 + (np.abs(Tau).max(axis=-1, keepdims=True) if Tau.shape[-1] else 0.0)
    return np.minimum(cap, tau_scale)


def scaled_problem(A: np.ndarray, fmax: np.ndarray, pcsa: np.ndarray, specific_tension: float, r: float,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scaled problem of :mod:`pmfc.kkt` for moment arms ``A`` (T, M, N) [m].

    Returns ``B = A diag(fmax)`` [N·m per unit activation], the joint capacities
    ``cap = sum_j |B_ij|`` (T, M) [N·m] (1 where zero) and the weights
    ``c = (fmax / (specific_tension * pcsa))^r``. ``fmax`` and ``pcsa`` are (N,) or per
    frame (T, N) (then ``B`` is per frame, and ``c`` where their ratio is).
    """
    B = A * (fmax if fmax.ndim == 1 else fmax[:, None, :])
    cap = np.abs(B).sum(axis=-1)
    return B, np.where(cap > 0, cap, 1.0), (fmax / (specific_tension * pcsa)) ** r


def newton_frame(B: np.ndarray, Tau: np.ndarray, c: np.ndarray, r: float, cap: np.ndarray, eta0: Any,
                  specific_tension: float, tol: float, lo: Any = 0.0,
                  ) -> tuple[np.ndarray, np.ndarray, kkt.KKTReport, np.ndarray] | None:
    """One frame by Newton's method, certified: ``(a, nu, report, state)``, or None where it is not.

    ``B`` (M, N), ``Tau`` (1, M), ``cap`` (1, M), ``c`` (N,) or (1, N) as in
    :func:`_estimate`; ``eta0`` (1, M) [N/m²] or None starts the method; ``lo`` is the
    activation floor. The report is the frame's (scalars).
    """
    nu0 = None if eta0 is None else 2.0 * np.asarray(eta0, float)[:1] / specific_tension ** r
    if nu0 is not None and not np.isfinite(nu0).all():
        return None
    c = c if c.ndim == 1 else c[0]
    a_t, nu_t, _, _ = solve_newton(B, Tau, c, r, nu0=nu0, cap=residual_scale(cap, Tau), lo=lo)
    if not np.isfinite(a_t).all():
        return None
    a_t = np.clip(a_t, lo, 1.0)
    rep, nu_t, st = kkt.certify(B, Tau, a_t, c, r, nu_t, tol=tol, cap=cap, lo=lo)
    rep = rep.frame(0)
    if not rep.passed():  # NaN residuals certify nothing
        return None
    return a_t[0], nu_t[0], rep, st[0]


@dataclass(frozen=True, repr=False)
class Estimate:
    """Estimated muscle forces with their certificate.

    Arrays have a leading frame axis ``T`` when the estimate is a batch.

    Attributes
    ----------
    muscles, coordinates : tuple of str
        Names, in model order.
    q : ndarray, shape (M,) or (T, M)
        Posture(s) [rad].
    tau : ndarray, shape (M,) or (T, M)
        Joint torques the muscles produce [N·m].
    moment_arms : ndarray, shape (M, N) or (T, M, N)
        ``A(q)`` [m].
    forces : ndarray, shape (N,) or (T, N)
        Muscle forces [N].
    activations : ndarray, shape (N,) or (T, N)
        ``forces / fmax``.
    eta : ndarray, shape (M,) or (T, M)
        Joint multipliers of DESIGN §3.2: ``forces == clip(W A^T eta, min_activation *
        fmax, fmax)`` with ``W = diag(PCSA^2)`` for ``r = 2`` [N/m⁵] (the estimate's own
        ``pcsa`` and ``fmax``, per frame where they are; see
        :func:`pmfc.response.response_forces` for other exponents, and for the model's
        response without a floor).
    active_set : ndarray of int8, shape (N,) or (T, N)
        Each muscle's state: ``pmfc.kkt.ZERO`` (-1: at zero, or at the activation floor),
        ``FREE`` (0) or ``SATURATED`` (1).
    objective : float or ndarray (T,)
        ``sum_j (f_j / PCSA_j)^r`` [(N/m²)^r].
    kkt : pmfc.kkt.KKTReport
        The certificate (residuals per frame).
    solver : str
        Backend(s) whose answers passed, e.g. ``"newton"`` or ``"newton (998), daqp (2)"``.
    exponent : float
        ``r``.
    pcsa, fmax : ndarray, shape (N,) or (T, N)
        [m²], [N]: per frame where the capacities change with the frame (muscle
        physiology, or per-frame ``fmax`` given to :func:`estimate_from_arrays`).
    min_activation : float or ndarray, shape (N,)
        The activation floor: ``forces >= min_activation * fmax`` (0: none).
    """

    muscles: tuple[str, ...]
    coordinates: tuple[str, ...]
    q: np.ndarray
    tau: np.ndarray
    moment_arms: np.ndarray
    forces: np.ndarray
    activations: np.ndarray
    eta: np.ndarray
    active_set: np.ndarray
    objective: Any
    kkt: kkt.KKTReport
    solver: str
    exponent: float
    pcsa: np.ndarray
    fmax: np.ndarray
    min_activation: Any = 0.0

    @property
    def is_batch(self) -> bool:
        """Whether this estimate holds several frames."""
        return self.forces.ndim == 2

    def __len__(self) -> int:
        return self.forces.shape[0] if self.is_batch else 1

    def force(self, muscle: str) -> Any:
        """Force of one muscle.

        Parameters
        ----------
        muscle : str
            Muscle name, one of ``muscles``.

        Returns
        -------
        ndarray, shape () or (T,)
            Its force [N]: a 0-d array for a single posture (``float()`` of it is the
            number), one value per frame for a batch.

        Raises
        ------
        UnknownMuscleError
            For an unknown name, with the close matches.
        """
        try:
            j = self.muscles.index(muscle)
        except ValueError:
            from .errors import UnknownMuscleError

            raise UnknownMuscleError(muscle, self.muscles) from None
        return self.forces[..., j]

    def frame(self, t: int) -> Estimate:
        """One frame of a batch, as a single-posture estimate.

        Parameters
        ----------
        t : int
            Frame index (negative indices count from the end).

        Returns
        -------
        Estimate
            The estimate of frame ``t``, with its own KKT report.

        Raises
        ------
        ValueError
            If this estimate is not a batch.
        IndexError
            If ``t`` is out of range.
        """
        if not self.is_batch:
            raise PmfcValueError("frame() needs a batch estimate")
        A = self.moment_arms[t] if self.moment_arms.ndim == 3 else self.moment_arms
        return Estimate(
            self.muscles, self.coordinates, self.q[t] if self.q.ndim == 2 else self.q,
            self.tau[t], A, self.forces[t], self.activations[t], self.eta[t],
            self.active_set[t], float(self.objective[t]), self.kkt.frame(t), self.solver,
            self.exponent, self.pcsa[t] if self.pcsa.ndim == 2 else self.pcsa,
            self.fmax[t] if self.fmax.ndim == 2 else self.fmax, self.min_activation,
        )

    def table(self) -> str:
        """A plain-text table of the forces and activations (single posture)."""
        if self.is_batch:
            raise PmfcValueError("table() shows one frame; use est.frame(t).table()")
        floor = np.broadcast_to(np.asarray(self.min_activation, float), (len(self.muscles),))
        names = {kkt.ZERO: "zero", kkt.FREE: "free", kkt.SATURATED: "saturated"}
        w = max(len(m) for m in self.muscles)
        lines = [f"{'muscle':<{w}}  {'force [N]':>10}  {'activation':>10}  state"]
        for j, m in enumerate(self.muscles):
            state = "floor" if self.active_set[j] == kkt.ZERO and floor[j] > 0 else names[int(self.active_set[j])]
            lines.append(f"{m:<{w}}  {self.forces[j]:10.3f}  {self.activations[j]:10.4f}  {state}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        head = f"<pmfc.Estimate {len(self)} frame(s), {len(self.muscles)} muscles, solver {self.solver}>"
        if self.is_batch:
            return head + "\n" + str(self.kkt)
        return head + "\n" + self.table() + "\n" + str(self.kkt)


def capacity_shortfall(B: np.ndarray, tau: np.ndarray, lo: Any = 0.0) -> np.ndarray:
    """Torque the muscles cannot make, from the capacity LP, per frame.

    Solves ``min sum_i (s+_i + s-_i) / cap_i  s.t.  B a + s+ - s- = tau, lo <= a <= 1,
    s+- >= 0`` with HiGHS (:func:`pmfc.solvers.highs.linprog_highs`), where
    ``cap_i = sum_j |B_ij|`` is the capacity of joint ``i`` (1 where the joint has no
    muscle).

    Parameters
    ----------
    B : ndarray, shape (M, N) or (T, M, N)
        Scaled moment arms ``A diag(fmax)`` [N·m per unit activation], one matrix for
        all frames or one per frame.
    tau : ndarray, shape (T, M)
        Joint torques [N·m] (2-D, even for one frame).
    lo : float or ndarray, shape (N,)
        The activation floor (0 by default).

    Returns
    -------
    ndarray, shape (T, M)
        ``s+ - s- = tau - B a`` [N·m] at the LP's optimum: zero where the torque is
        within capacity.

    Raises
    ------
    TypeError, ValueError
        For ``B`` or ``tau`` of the wrong shape, or not finite, naming the argument.
    RuntimeError
        If HiGHS does not solve the LP (it is always feasible and bounded).

    Notes
    -----
    HiGHS is given each joint's row divided by its capacity (slacks in units of the
    capacity, cost 1 each): the same LP, with coefficients of order one whatever the scale.
    """
    B = np.asarray(B, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if B.ndim not in (2, 3) or not np.all(np.isfinite(B)):
        raise PmfcValueError(f"B must be finite, of shape (M, N) or (T, M, N), got shape {B.shape}")
    M = B.shape[-2]
    if tau.ndim != 2 or tau.shape[1] != M or (B.ndim == 3 and B.shape[0] != tau.shape[0]):
        raise PmfcValueError(f"tau must have shape (T, {M})" + (f" with T = {B.shape[0]}" if B.ndim == 3 else "")
                             + f", got {tau.shape}")
    if not np.all(np.isfinite(tau)):
        raise PmfcValueError("tau must be finite")
    T = tau.shape[0]
    out = np.zeros((T, M))
    for t in range(T):
        Bt = B[t] if B.ndim == 3 else B
        N = Bt.shape[1]
        cap = np.abs(Bt).sum(axis=1)
        cap = np.where(cap > 0, cap, 1.0)
        cost = np.concatenate([np.zeros(N), np.ones(2 * M)])
        A_eq = np.hstack([Bt / cap[:, None], np.eye(M), -np.eye(M)])
        lb = np.zeros(N + 2 * M)
        lb[:N] = lo
        ub = np.concatenate([np.ones(N), np.full(2 * M, np.inf)])
        res = linprog_highs(cost, lb, ub, A_eq=A_eq, b_eq=tau[t] / cap)
        if res.status != "optimal" or res.x is None:  # pragma: no cover - the LP is always feasible and bounded
            raise RuntimeError(f"capacity LP failed: {res.message}")
        out[t] = (res.x[N:N + M] - res.x[N + M:]) * cap
    return out


def _fallbacks(first: str, r: float) -> list[str]:
    chain = [first, "newton"] + ([s for s in ("daqp", "quadprog", "clarabel") if s in QP_SOLVERS] if r == 2.0 else [])
    chain.append("cvxpy")
    seen: list[str] = []
    for s in chain:
        if s not in seen and s in available_solvers(r):
            seen.append(s)
    return seen


def estimate(
    model: Model,
    q: Any,
    tau: Any,
    *,
    qd: Any = None,
    physiology: bool = False,
    min_activation: Any = 0.0,
    range_tol: float = 1e-9,
    exponent: float = 2.0,
    solver: str | None = None,
    tol: float = kkt.DEFAULT_TOL,
) -> Estimate:
    r"""Estimate muscle forces by Crowninshield's criterion.

    .. math::

        \min_f \sum_j (f_j/\mathrm{PCSA}_j)^r \;\; \text{s.t.} \;\; A(q) f = \tau,\;
        a_{min} f_{max} \le f \le f_{max}

    With ``physiology=True`` the capacity is OpenSim's, per frame and muscle:
    :math:`f_{max} \to f_{max}\, k` and :math:`\mathrm{PCSA} \to \mathrm{PCSA}\, k`
    with :math:`k = f_l(\tilde l)\, f_v(\tilde v) \cos\alpha` at the fibre length and
    velocity of a rigid tendon (:meth:`Model.capacity_factors`), so that the criterion is
    OpenSim StaticOptimization's :math:`\sum_j a_j^r` in activations
    :math:`a_j = f_j / (f_{max,j} k_j)` when ``fmax = specific_tension * pcsa``.

    Parameters
    ----------
    model : Model
        The musculoskeletal model.
    q : array_like, shape (M,) or (T, M)
        Posture(s) [rad].
    tau : array_like, shape (M,) or (T, M)
        Joint torques the muscles must produce [N·m] (for example
        ``model.joint_torques(q, hand_force=...)``). One posture with several torques,
        or several postures with one torque, broadcast.
    qd : array_like, shape (M,) or (T, M), optional
        Joint velocities [rad/s], frames as ``q``; they give the fibre velocities of
        ``physiology=True`` (and are used for nothing else). Omitted, every fibre is taken
        at rest (velocity 0: ``f_v = 1``): an isometric estimate.
    physiology : bool
        Scale each muscle's capacity by force–length–velocity and pennation (the model
        must carry muscle physiology: ``model.physiology``).
    min_activation : float or array_like, shape (N,)
        Activation floor ``a_min`` in [0, 1) (OpenSim's ``min_control``; its
        StaticOptimization uses 0.01 for Thelen muscles by default), one for every
        muscle or one per muscle; 0 by default.
    range_tol : float
        How far [rad] a posture may lie outside ``model.ranges`` and still be used as it
        is (in [0, 0.1]; a filtered recorded motion can leave a range by a hair).
    exponent : float
        ``1 < r <= 10`` (:data:`MAX_EXPONENT`); 2 is the quadratic programme.
    solver : str, optional
        First backend to try (:func:`pmfc.solvers.available_solvers`); pmfc's batched
        Newton method by default. Frames whose answer fails the certificate go on to
        the next backend.
    tol : float
        Certification tolerance of every KKT residual (:mod:`pmfc.kkt`), in [1e-12, 1e-2];
        the torque must also meet ``max_i |A f - tau|_i <= tol * (1 N·m + max_i |tau_i|)``.

    Returns
    -------
    Estimate
        Forces [N], activations, multipliers ``eta``, active set, objective, KKT
        residuals and the solver used; batched if ``q`` or ``tau`` is.

    Raises
    ------
    InfeasibleTorqueError
        If the muscles cannot produce ``tau`` within ``0 <= f <= fmax``; it names the
        joints (and frames) and the missing torque [N·m].
    TypeError
        For an ``exponent``, ``tol`` or ``solver`` of the wrong type, naming it.
    ValueError
        For NaN/inf, wrong shapes, an exponent <= 1 or a ``tol`` outside [1e-12, 1e-2],
        naming the argument.
    ScaleError
        (a ``ValueError``) For an exponent above :data:`MAX_EXPONENT` or a PCSA, fmax,
        specific tension, moment arm or torque outside :data:`SCALE_LIMITS`, naming the
        quantity and the value.
    CertificationError
        If no backend's answer passes the certificate (should not happen).
    NoPhysiologyError
        (a ``ValueError``) For ``physiology=True`` on a model without muscle physiology.

    Examples
    --------
    >>> import numpy as np, pmfc
    >>> model = pmfc.load_model("arm26")
    >>> q = np.radians([0.0, 90.0])
    >>> est = pmfc.estimate(model, q, model.joint_torques(q, hand_force=[0.0, -19.8, 0.0]))
    >>> est.kkt.ok, round(float(est.force("BIClong")), 1)
    (True, 360.4)
    >>> pmfc.estimate(model, np.zeros((5, 2)), model.joint_torques(np.zeros((5, 2)))).forces.shape
    (5, 6)
    """
    if not isinstance(model, Model):
        raise PmfcTypeError(f"model must be a pmfc.Model, got {type(model).__name__}")
    Q, q_batch = model.check_posture(q, tol=check_range_tol(range_tol))
    A = model.paths.moment_arms(Q)
    lo = check_min_activation(min_activation, model.muscles)
    if not isinstance(physiology, (bool, np.bool_)):
        raise PmfcTypeError(f"physiology must be True or False, got {type(physiology).__name__} {physiology!r:.60}")
    fmax, pcsa = model.fmax, model.pcsa
    if physiology:
        k = np.atleast_2d(model.capacity_factors(Q, qd, moment_arms=A, range_tol=range_tol))  # (T, N)
        q_batch = q_batch or np.ndim(qd) == 2  # a batch of velocities at one posture is a batch too
        fmax, pcsa = (fmax * k, pcsa * k) if q_batch else (fmax * k[0], pcsa * k[0])
        if A.shape[0] == 1 and k.shape[0] > 1:
            A, Q = np.broadcast_to(A, (k.shape[0],) + A.shape[1:]), np.broadcast_to(Q, (k.shape[0], Q.shape[1]))
    elif qd is not None:
        raise PmfcValueError("qd gives the fibre velocities of physiology=True and is used for nothing else; "
                             "pass physiology=True or leave qd out")
    return _estimate(
        A, tau, q=Q, q_batch=q_batch, pcsa=pcsa, fmax=fmax, specific_tension=model.specific_tension,
        muscles=model.muscles, coordinates=model.coordinates, exponent=exponent, solver=solver, tol=tol, lo=lo,
    )


def check_min_activation(value: Any, muscles: Sequence[str]) -> Any:
    """The activation floor as a float or an (N,) array in [0, 1); PmfcTypeError/PmfcValueError naming it."""
    N = len(muscles)
    if np.ndim(value) == 0:
        v = real(value, "min_activation", "a number in [0, 1) or one per muscle")
        if not 0.0 <= v < 1.0:  # NaN too
            raise PmfcValueError(f"min_activation must be in [0, 1) (an activation floor), got {v!r}")
        return v
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise PmfcTypeError(f"min_activation must be a number in [0, 1) or {N} of them (one per muscle), "
                            f"got {type(value).__name__}") from e
    if arr.shape != (N,):
        raise PmfcValueError(f"min_activation must be a number or {N} numbers (one per muscle), got shape "
                             f"{arr.shape}")
    bad = ~((arr >= 0.0) & (arr < 1.0))
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise PmfcValueError(f"min_activation must be in [0, 1); muscle {muscles[j]!r} has {arr[j]!r}")
    arr.setflags(write=False)
    return arr


def estimate_at(model: Model, Q: np.ndarray, q_batch: bool, A: np.ndarray, tau: Any, *, exponent: float = 2.0,
                    solver: str | None = None, tol: float = kkt.DEFAULT_TOL,
                    eta0: np.ndarray | None = None) -> Estimate:
    """:func:`estimate` with the moment arms ``A`` (1 or T, M, N) at the checked postures ``Q`` given.

    For a re-solve at a posture whose moment arms are already known (a plan's check);
    ``eta0`` (T, M) starts the Newton method (see :func:`_estimate`).
    """
    return _estimate(
        A, tau, q=Q, q_batch=q_batch, pcsa=model.pcsa, fmax=model.fmax,
        specific_tension=model.specific_tension, muscles=model.muscles,
        coordinates=model.coordinates, exponent=exponent, solver=solver, tol=tol, eta0=eta0,
    )


def estimate_with_capacities(model: Model, Q: np.ndarray, A: np.ndarray, tau: Any, fmax: np.ndarray,
                             pcsa: np.ndarray, *, eta0: np.ndarray | None = None) -> Estimate:
    """:func:`estimate_at` with per-frame capacities ``fmax``, ``pcsa`` (T, N) [N], [m²] (batched plans' checks)."""
    return _estimate(
        A, tau, q=Q, q_batch=True, pcsa=pcsa, fmax=fmax, specific_tension=model.specific_tension,
        muscles=model.muscles, coordinates=model.coordinates, exponent=2.0, solver=None, tol=kkt.DEFAULT_TOL,
        eta0=eta0,
    )


def estimate_from_arrays(
    moment_arms: Any,
    tau: Any,
    *,
    pcsa: Any,
    fmax: Any = None,
    specific_tension: float = SPECIFIC_TENSION,
    muscles: Sequence[str] | None = None,
    coordinates: Sequence[str] | None = None,
    min_activation: Any = 0.0,
    exponent: float = 2.0,
    solver: str | None = None,
    tol: float = kkt.DEFAULT_TOL,
) -> Estimate:
    r"""Crowninshield estimation with moment arms given per frame (no model needed).

    Same problem, certificate and errors as :func:`estimate`, for users who bring
    their own moment arms (for example OpenSim's at each frame of a motion), and their
    own capacities per frame if they like: the problem is exactly

    .. math::

        \min_f \sum_j (f_{tj}/\mathrm{PCSA}_{tj})^r \;\; \text{s.t.} \;\;
        A_t f_t = \tau_t,\; a_{min,j} f_{max,tj} \le f_{tj} \le f_{max,tj}

    with ``pcsa`` and ``fmax`` as given (one row or one per frame). To reproduce OpenSim
    StaticOptimization with muscle physiology from its per-frame capacities ``F`` (T, N)
    [N] (``calcInextensibleTendonActiveFiberForce``), pass ``fmax=F`` and
    ``pcsa=F / specific_tension``: the criterion is then its :math:`\sum_j a_j^r`.

    Parameters
    ----------
    moment_arms : array_like, shape (M, N) or (T, M, N)
        ``A[i, j] = -dL_j/dq_i`` [m], one matrix or one per frame.
    tau : array_like, shape (M,) or (T, M)
        Joint torques [N·m].
    pcsa : array_like, shape (N,) or (T, N)
        Physiological cross-sectional areas [m²], one row or one per frame.
    fmax : array_like, shape (N,) or (T, N), optional
        Maximal muscle forces [N], one row or one per frame (per-frame capacities);
        ``specific_tension * pcsa`` by default.
    specific_tension : float
        ``eps`` [N/m²] in ``fmax = eps * PCSA``.
    muscles, coordinates : sequence of str, optional
        Names for the result; ``m0..`` and ``q0..`` by default.
    min_activation : float or array_like, shape (N,)
        Activation floor in [0, 1), as in :func:`estimate`.
    exponent : float
        ``r > 1``, as in :func:`estimate`.
    solver : str, optional
        First backend to try, as in :func:`estimate`.
    tol : float
        Certification tolerance, as in :func:`estimate`.

    Returns
    -------
    Estimate
        ``q`` is an empty array (no posture is known).
    """
    A = _floats(moment_arms, "moment_arms")
    if A.ndim not in (2, 3) or not np.all(np.isfinite(A)):
        raise PmfcValueError(f"moment_arms must be finite, of shape (M, N) or (T, M, N), got {A.shape}")
    a_batch = A.ndim == 3
    A3 = A if a_batch else A[None]
    M, N = A3.shape[1:]
    if M == 0 or N == 0 or A3.shape[0] == 0:
        raise PmfcValueError(f"moment_arms must have at least one frame, one coordinate (row) and one muscle "
                             f"(column), got shape {A.shape}")
    if muscles is not None:
        muscles = _checked_names(muscles, "muscle", "muscles")
    if coordinates is not None:
        coordinates = _checked_names(coordinates, "coordinate", "coordinates")
    for what, names, n in (("muscles", muscles, N), ("coordinates", coordinates, M)):
        if names is not None and len(names) != n:
            raise PmfcValueError(f"{what} has {len(names)} names but moment_arms has {n}")
    specific_tension = real(specific_tension, "specific_tension")
    if not np.isfinite(specific_tension) or specific_tension <= 0:
        raise PmfcValueError(f"specific_tension must be a positive finite stress [N/m²], got {specific_tension}")
    names = tuple(muscles) if muscles is not None else tuple(f"m{j}" for j in range(N))
    _hint_transposed(pcsa, M, N)
    pcsa = _per_frame(pcsa, "pcsa", names, "positive finite areas [m²]")
    fmax = (specific_tension * pcsa if fmax is None
            else _per_frame(fmax, "fmax", names, "positive finite forces [N]"))
    lo = check_min_activation(min_activation, names)
    frames = {n for n in (A3.shape[0] if a_batch else 1, pcsa.shape[0] if pcsa.ndim == 2 else 1,
                          fmax.shape[0] if fmax.ndim == 2 else 1) if n != 1}
    if len(frames) > 1:
        raise PmfcValueError(f"moment_arms, pcsa and fmax have different numbers of frames: moment_arms "
                             f"{A3.shape[0] if a_batch else '(one matrix)'}, pcsa {pcsa.shape}, fmax {fmax.shape}")
    return _estimate(
        A3, tau, q=np.zeros((A3.shape[0], 0)), q_batch=a_batch or pcsa.ndim == 2 or fmax.ndim == 2, pcsa=pcsa,
        fmax=fmax, specific_tension=specific_tension, muscles=names,
        coordinates=tuple(coordinates) if coordinates is not None else tuple(f"q{i}" for i in range(M)),
        exponent=exponent, solver=solver, tol=tol, lo=lo,
    )


def _per_frame(value: Any, name: str, muscles: tuple[str, ...], what: str) -> np.ndarray:
    """``value`` as (N,) or (T, N) positive finite floats; PmfcValueError naming ``name`` and the entry."""
    N = len(muscles)
    arr = _floats(value, name)
    if arr.ndim not in (1, 2) or arr.shape[-1] != N or (arr.ndim == 2 and arr.shape[0] == 0):
        raise PmfcValueError(f"{name} must be {N} {what}, or one row of them per frame (T, {N}); got shape "
                             f"{arr.shape}")
    bad = ~(np.isfinite(arr) & (arr > 0))
    if bad.any():
        where = np.argwhere(bad)[0]
        at = f"muscle {muscles[int(where[-1])]!r}" + (f", frame {int(where[0])}" if arr.ndim == 2 else "")
        raise PmfcValueError(f"{name} must be {N} {what} (or one row per frame); {at} has "
                             f"{float(arr[tuple(where)])!r}")
    return arr


@dataclass(frozen=True, eq=False)
class _Problem:
    """One call's checked problem, frames broadcast (:func:`_checked_problem`).

    Attributes
    ----------
    A : ndarray, shape (1 or T, M, N)
        Moment arms [m] (one matrix for every frame where one posture was given).
    Q : ndarray, shape (1 or T, S)
        Postures [rad] (``S = 0`` where none is known).
    Tau : ndarray, shape (T, M)
        Joint torques [N·m].
    q_batch, batch : bool
        Whether the postures were a batch, and whether the result is one.
    r : float
        The exponent.
    B, cap, c : ndarray
        The scaled problem (:func:`scaled_problem`): ``B`` (1 or T, M, N) [N·m per unit
        activation], ``cap`` (T, M) [N·m], ``c`` (N,) or (T, N).
    pcsa, fmax : ndarray, shape (N,) or (T, N)
        [m²], [N], one row or one per frame.
    specific_tension : float
        [N/m²].
    muscles, coordinates : tuple of str
        Names, in model order.
    tol : float
        Certification tolerance.
    lo : float or ndarray, shape (N,)
        The activation floor.
    """

    A: np.ndarray
    Q: np.ndarray
    Tau: np.ndarray
    q_batch: bool
    batch: bool
    r: float
    B: np.ndarray
    cap: np.ndarray
    c: np.ndarray
    pcsa: np.ndarray
    fmax: np.ndarray
    specific_tension: float
    muscles: tuple[str, ...]
    coordinates: tuple[str, ...]
    tol: float
    lo: Any = 0.0

    @property
    def T(self) -> int:
        """Number of frames."""
        return self.Tau.shape[0]

    def B_of(self, idx: np.ndarray) -> np.ndarray:
        """Scaled moment arms of frames ``idx``: (M, N) if shared, else (len(idx), M, N)."""
        return self.B[0] if self.B.shape[0] == 1 else self.B[idx]

    def c_of(self, idx: np.ndarray) -> np.ndarray:
        """Weights of frames ``idx``: (N,) if shared, else (len(idx), N)."""
        return self.c if self.c.ndim == 1 else self.c[idx]


def _checked_problem(
    A: np.ndarray, tau: Any, *, q: np.ndarray, q_batch: bool, pcsa: np.ndarray, fmax: np.ndarray,
    specific_tension: float, muscles: tuple[str, ...], coordinates: tuple[str, ...], exponent: float, tol: float,
    lo: Any = 0.0,
) -> _Problem:
    """The exponent and torques checked, the frames broadcast and the problem scaled.

    Parameters as in :func:`_estimate`.

    Returns
    -------
    _Problem

    Raises
    ------
    TypeError
        For an exponent or ``tol`` that is not a real number.
    ValueError
        For an exponent that is not a finite number > 1, a ``tol`` outside
        [MIN_TOL, MAX_TOL], a bad ``tau``, no frame, or frame counts that do not broadcast.
    ScaleError
        For an exponent above :data:`MAX_EXPONENT` or a quantity outside :data:`SCALE_LIMITS`.
    """
    r = _check_exponent(exponent)
    tol = _check_tol(tol)
    M = len(coordinates)
    Tau, tau_batch = as_frames(tau, M, "tau", coordinates)
    check_scales(A, Tau, pcsa, fmax, specific_tension)
    if A.shape[0] == 0 or Tau.shape[0] == 0:
        raise PmfcValueError("q and tau need at least one frame")
    # per-frame capacities (fmax, pcsa of shape (T, N)) count as frames too
    Tcap = max(fmax.shape[0] if fmax.ndim == 2 else 1, pcsa.shape[0] if pcsa.ndim == 2 else 1)
    T = max(A.shape[0], Tau.shape[0], Tcap)
    if A.shape[0] not in (1, T) or Tau.shape[0] not in (1, T):
        raise PmfcValueError(f"the posture/moment arms have {A.shape[0]} frames but tau has {Tau.shape[0]}")
    if Tcap not in (1, T):
        raise PmfcValueError(f"the capacities (fmax, pcsa) have {Tcap} frames but the postures/torques have {T}")
    if Tau.shape[0] == 1 and T > 1:
        Tau = np.repeat(Tau, T, axis=0)
    if A.shape[0] == 1 and q_batch and T > 1:  # one posture given as a batch of one
        A, q = np.broadcast_to(A, (T,) + A.shape[1:]), np.broadcast_to(q, (T, q.shape[1]))
    fmax = fmax if fmax.ndim == 1 else np.broadcast_to(fmax, (T, fmax.shape[-1]))
    pcsa = pcsa if pcsa.ndim == 1 else np.broadcast_to(pcsa, (T, pcsa.shape[-1]))
    B, cap, c = scaled_problem(A, fmax, pcsa, specific_tension, r)
    if c.ndim == 2 and np.all(c == c[:1]):  # the same weights in every frame (capacities scaled alike)
        c = c[0]
    if cap.shape[0] != T:
        cap = np.broadcast_to(cap, (T, M))
    return _Problem(A, q, Tau, q_batch, q_batch or tau_batch, r, B, cap, c, pcsa, fmax, specific_tension,
                    muscles, coordinates, tol, lo)


def _newton_estimate(p: _Problem, eta0: Any) -> Estimate | None:
    """One frame by Newton's method (:func:`newton_frame`), packaged; None where it is not certified.

    Without the batch bookkeeping of :class:`_Answers`: the quick way for one posture.
    """
    one = newton_frame(p.B[0], p.Tau, p.c, p.r, p.cap, eta0, p.specific_tension, p.tol, p.lo)
    if one is None:
        return None
    a_t, nu_t, rep, st = one
    fmax, pcsa = p.fmax.reshape(-1), p.pcsa.reshape(-1)  # one frame
    forces = a_t * fmax
    r = p.r
    return Estimate(
        p.muscles, p.coordinates, readonly(p.Q[0], None), readonly(p.Tau[0], None), readonly(p.A[0], None),
        freeze(forces), freeze(a_t),
        freeze(p.specific_tension ** r * nu_t / 2.0), freeze(st), float(((forces / pcsa) ** r).sum()), rep,
        "newton", r, readonly(pcsa, None), readonly(fmax, None), p.lo,
    )


class _Answers:
    """Every frame's certified answer as the backends find them.

    Attributes
    ----------
    a : ndarray, shape (T, N)
        Activations (NaN where none is certified yet).
    nu : ndarray, shape (T, M)
        Joint multipliers of the scaled problem.
    state : ndarray of int8, shape (T, N)
        Each muscle's state (:mod:`pmfc.kkt`).
    residuals : ndarray, shape (7, T)
        Primal, bounds, stationarity, dual and complementarity residuals, the torque
        residual and its allowance [N·m].
    used : ndarray of object, shape (T,)
        The backend whose answer passed, per frame (``""`` where none has).
    """

    def __init__(self, p: _Problem) -> None:
        T, M, N = p.T, len(p.coordinates), len(p.muscles)
        self.p = p
        self.a = np.full((T, N), np.nan)
        self.nu = np.full((T, M), np.nan)
        self.state = np.zeros((T, N), dtype=np.int8)
        # primal, bounds, stationarity, dual, complementarity, torque residual, torque allowance
        self.residuals = np.full((7, T), np.nan)
        self.used = np.array([""] * T, dtype=object)

    def accept(self, idx: np.ndarray, a_i: np.ndarray, nu_i: np.ndarray | None, label: str) -> np.ndarray:
        """Certify candidate answers for frames ``idx``; store those that pass.

        Parameters
        ----------
        idx : ndarray of int
            The frames.
        a_i : ndarray, shape (len(idx), N)
            Candidate activations (non-finite rows fail).
        nu_i : ndarray, shape (len(idx), M) or None
            The backend's multipliers, or None (:func:`pmfc.kkt.certify` estimates them).
        label : str
            The backend's name, recorded for the frames that pass.

        Returns
        -------
        ndarray of int
            The frames still without an answer, after the others were polished
            (:meth:`_polish`; not for ``"newton"``'s own answers).
        """
        p = self.p
        finite = np.all(np.isfinite(a_i), axis=1)
        # What is certified is what is stored: finite rows, clipped into [0, 1].
        a_i = np.clip(np.where(finite[:, None], a_i, 0.0), p.lo, 1.0)
        rep, nu_i, st = kkt.certify(p.B_of(idx), p.Tau[idx], a_i, p.c_of(idx), p.r, nu_i, tol=p.tol,
                                    cap=p.cap[idx], lo=p.lo)
        good = rep.passed() & finite
        k = idx[good]
        self.a[k], self.nu[k], self.state[k], self.used[k] = a_i[good], nu_i[good], st[good], label
        self.residuals[:, k] = np.stack(
            [rep.primal, rep.bounds, rep.stationarity, rep.dual, rep.complementarity, rep.torque_residual,
             rep.torque_tol])[:, good]
        bad = idx[~good]
        nu_bad = np.where(finite[~good, None], nu_i[~good], np.nan)  # a failed row has nothing to polish
        if label == "newton" or bad.size == 0:
            return bad
        return self._polish(bad, nu_bad, label)

    def _polish(self, bad: np.ndarray, nu_bad: np.ndarray, label: str) -> np.ndarray:
        """Newton steps from the failed frames' own multipliers ``nu_bad``; the frames still failing.

        A frame whose multipliers are not finite has nothing to polish; a polished
        frame that passes is labelled ``"<label>+polish"``.
        """
        p = self.p
        fin = np.all(np.isfinite(nu_bad), axis=1)
        if fin.any():
            a_p, nu_p, _, _ = solve_newton(p.B_of(bad[fin]), p.Tau[bad[fin]], p.c_of(bad[fin]), p.r,
                                           nu0=nu_bad[fin], cap=residual_scale(p.cap[bad[fin]], p.Tau[bad[fin]]),
                                           lo=p.lo)
            left = self.accept(bad[fin], a_p, nu_p, "newton")
            self.used[np.setdiff1d(bad[fin], left)] = f"{label}+polish"
            return np.union1d(left, bad[~fin])
        return bad


def _candidates(p: _Problem, name: str, todo: np.ndarray, eta0: np.ndarray | None,
                ) -> tuple[np.ndarray, np.ndarray | None]:
    """Backend ``name``'s answers ``(a, nu)`` for frames ``todo`` (``nu`` None where it gives none).

    Newton starts from the joint multipliers ``eta0`` (T, M) [N/m²] where they are
    given and finite for every frame of ``todo``.
    """
    if name == "newton" and eta0 is not None and np.all(np.isfinite(np.asarray(eta0, float)[todo])):
        nu0 = 2.0 * np.asarray(eta0, float)[todo] / p.specific_tension ** p.r
        a_t, nu_t, _, _ = solve_newton(p.B_of(todo), p.Tau[todo], p.c_of(todo), p.r, nu0=nu0,
                                       cap=residual_scale(p.cap[todo], p.Tau[todo]), lo=p.lo)
        return a_t, nu_t
    if name == "newton":
        a_t, nu_t, _, _ = solve_newton(p.B_of(todo), p.Tau[todo], p.c_of(todo), p.r,
                                       cap=residual_scale(p.cap[todo], p.Tau[todo]), lo=p.lo)
        return a_t, nu_t
    a_t, nu_t, _ = get_solver(name, p.r)(p.B_of(todo), p.Tau[todo], p.c_of(todo), p.r, lo=p.lo)
    return a_t, nu_t


def _check_capacity(p: _Problem, todo: np.ndarray) -> None:
    """Raise :class:`InfeasibleTorqueError` where a frame of ``todo`` asks more than the muscles can make.

    The shortfall of the capacity LP (:func:`capacity_shortfall`) beyond ``tol`` of a
    joint's capacity; a batch names the frames.
    """
    short = capacity_shortfall(p.B_of(todo), p.Tau[todo], p.lo)
    infeasible = np.any(np.abs(short) > p.tol * p.cap[todo], axis=1)
    if infeasible.any():
        if p.batch:
            raise InfeasibleTorqueError(
                p.coordinates, p.Tau[todo[infeasible]], short[infeasible], todo[infeasible], floor=bool(np.any(p.lo))
            )
        raise InfeasibleTorqueError(p.coordinates, p.Tau[0], short[0], floor=bool(np.any(p.lo)))


def _solve_frames(p: _Problem, first: str, eta0: np.ndarray | None) -> _Answers:
    """Every frame solved and certified, backend after backend (:func:`_fallbacks`).

    The capacity LP runs once, after the first backend, for the frames it left.

    Raises
    ------
    InfeasibleTorqueError
        From :func:`_check_capacity`.
    CertificationError
        If frames are left after the last backend.
    """
    answers = _Answers(p)
    todo = np.arange(p.T)
    checked_capacity = False
    for name in _fallbacks(first, p.r):
        if todo.size == 0:
            break
        a_t, nu_t = _candidates(p, name, todo, eta0)
        todo = answers.accept(todo, a_t, nu_t, name)
        if todo.size and not checked_capacity:
            checked_capacity = True
            _check_capacity(p, todo)
    if todo.size:
        hint = (f"; exponents above 4 may not certify on many-muscle models (exponent {p.r:g})"
                if p.r > 4.0 else "")
        raise CertificationError(
            f"no backend produced a certified answer for {todo.size} frame(s) (first: "
            f"{todo[:5].tolist()}); tried {_fallbacks(first, p.r)}{hint}"
        )
    return answers


def _package(p: _Problem, ans: _Answers) -> Estimate:
    """The :class:`Estimate` of certified answers: forces [N], ``eta`` [N/m²], objective, report, solver names."""
    r = p.r
    res = ans.residuals
    report = kkt.KKTReport(res[0], res[1], res[2], res[3], res[4], tol=p.tol, torque_residual=res[5],
                           torque_tol=res[6])
    forces = ans.a * p.fmax
    objective = np.sum((forces / p.pcsa) ** r, axis=1)
    per_frame = p.fmax.ndim == 2 or p.pcsa.ndim == 2
    eta = p.specific_tension ** r * ans.nu / 2.0
    counts = Counter(ans.used.tolist())
    solver_name = next(iter(counts)) if len(counts) == 1 else ", ".join(f"{k} ({v})" for k, v in counts.items())
    if per_frame:  # capacities per frame: one row per frame, like the forces
        pcsa = readonly(np.broadcast_to(p.pcsa, forces.shape), None)
        fmax = readonly(np.broadcast_to(p.fmax, forces.shape), None)
    else:
        pcsa, fmax = readonly(p.pcsa, None), readonly(p.fmax, None)
    Q, Tau, A, a, state = p.Q, p.Tau, p.A, ans.a, ans.state
    if not p.batch:
        return Estimate(
            p.muscles, p.coordinates, readonly(Q[0], None), readonly(Tau[0], None), readonly(A[0], None),
            readonly(forces[0], None), readonly(a[0], None), readonly(eta[0], None), readonly(state[0], None),
            float(objective[0]), report.frame(0),
            solver_name, r, pcsa[0] if per_frame else pcsa, fmax[0] if per_frame else fmax, p.lo,
        )
    return Estimate(
        p.muscles, p.coordinates, readonly(Q if p.q_batch else Q[0], None), readonly(Tau, None),
        readonly(A if p.q_batch else A[0], None), readonly(forces, None), readonly(a, None), readonly(eta, None),
        readonly(state, None),
        readonly(objective, None), report, solver_name, r, pcsa, fmax, p.lo,
    )


def _estimate(
    A: np.ndarray, tau: Any, *, q: np.ndarray, q_batch: bool, pcsa: np.ndarray, fmax: np.ndarray,
    specific_tension: float, muscles: tuple[str, ...], coordinates: tuple[str, ...],
    exponent: float, solver: str | None, tol: float, eta0: np.ndarray | None = None, lo: Any = 0.0,
) -> Estimate:
    """Solve, certify and package; ``A`` has shape (1 or T, M, N).

    The problem is checked and scaled (:func:`_checked_problem`); one frame goes to
    Newton's method alone first (:func:`_newton_estimate`); everything else, and a
    frame Newton does not certify, backend after backend (:func:`_solve_frames`),
    then packaged (:func:`_package`).

    ``eta0`` (T, M) [N/m²], optional, starts the Newton method at these joint multipliers
    (a re-solve near a known answer); the answer is certified the same way. ``pcsa`` and
    ``fmax`` are (N,) or per frame (T, N); ``lo`` is the activation floor.
    """
    _check_solver(solver)
    p = _checked_problem(A, tau, q=q, q_batch=q_batch, pcsa=pcsa, fmax=fmax, specific_tension=specific_tension,
                         muscles=muscles, coordinates=coordinates, exponent=exponent, tol=tol, lo=lo)
    if p.T == 1 and not p.batch and (solver is None or solver == "newton"):
        # One frame: Newton's answer certified and packaged without the batch bookkeeping;
        # anything it does not certify takes the general way below.
        one = _newton_estimate(p, eta0)
        if one is not None:
            return one
    first = solver if solver is not None else "newton"
    get_solver(first, p.r)  # unknown names fail before any work
    return _package(p, _solve_frames(p, first, eta0))
