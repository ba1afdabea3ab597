"""Spatial tendons wrapped over spheres and cylinders, evaluated as MuJoCo does.

A path is a chain of sites (points fixed in bodies) with, between two consecutive sites,
an optional :class:`WrapObject` (a sphere, or a cylinder whose axis is the geom's local
z, with an optional side site). :func:`wrap` wraps spans (MuJoCo's ``mju_wrap``),
:func:`path_kinematics` and :class:`SpatialTendons` give tendon lengths [m] and their
Jacobians (MuJoCo's ``ten_J``) from :class:`BodyFrames`, vectorised over postures.
Ported from MuJoCo 3.17 and checked against it (``tests/test_mujoco_import.py``); where
MuJoCo's versions differ, the behaviour is 3.17's (noted in the code).

The method: ``docs/importers.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import PmfcValueError

__all__ = ["WrapObject", "wrap", "BodyFrames", "SpatialTendons", "path_kinematics"]

#: MuJoCo's ``mjMINVAL``: smaller numbers count as zero in its wrapping code.
MINVAL = 1e-15


@dataclass(frozen=True)
class WrapObject:
    """A sphere or cylinder that a span between two sites wraps over.

    Attributes
    ----------
    kind : {"sphere", "cylinder"}
        The surface; a cylinder's axis is the local z axis (it is infinitely long, as in
        MuJoCo's wrapping).
    body : str
        The body the geom is fixed in.
    position : ndarray, shape (3,)
        Centre of the geom in the body frame [m].
    rotation : ndarray, shape (3, 3)
        Columns: the geom's local axes in the body frame, dimensionless.
    radius : float
        Radius [m].
    side : (str, ndarray of shape (3,)) or None
        The side site: a body and a point in its frame [m]. Outside the circle it picks
        the side the path wraps on; inside it, it asks for an inside wrap.
    """

    kind: str
    body: str
    position: np.ndarray
    rotation: np.ndarray
    radius: float
    side: tuple[str, np.ndarray] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("sphere", "cylinder"):
            raise PmfcValueError(f"a wrap object is a 'sphere' or a 'cylinder', got {self.kind!r}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise PmfcValueError(f"a wrap object's radius must be positive [m], got {self.radius}")
        R = np.asarray(self.rotation, float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise PmfcValueError("a wrap object's rotation must be a proper 3x3 rotation matrix")


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _normalize(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors and norms of the rows of ``v``; a row shorter than MINVAL becomes (1, 0, ...)."""
    n = np.sqrt(_dot(v, v))
    small = n < MINVAL
    default = np.zeros(v.shape[-1])
    default[0] = 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(small[..., None], default, v / np.where(small, 1.0, n)[..., None])
    return u, n


def _intersect(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, p4: np.ndarray) -> np.ndarray:
    """Whether the 2-D segments p1-p2 and p3-p4 cross (MuJoCo's ``is_intersect``)."""
    det = (p4[:, 1] - p3[:, 1]) * (p2[:, 0] - p1[:, 0]) - (p4[:, 0] - p3[:, 0]) * (p2[:, 1] - p1[:, 1])
    ok = np.abs(det) >= MINVAL
    det = np.where(ok, det, 1.0)
    a = ((p4[:, 0] - p3[:, 0]) * (p1[:, 1] - p3[:, 1]) - (p4[:, 1] - p3[:, 1]) * (p1[:, 0] - p3[:, 0])) / det
    b = ((p2[:, 0] - p1[:, 0]) * (p1[:, 1] - p3[:, 1]) - (p2[:, 1] - p1[:, 1]) * (p1[:, 0] - p3[:, 0])) / det
    return ok & (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)


def _circle(d0: np.ndarray, d1: np.ndarray, sd: np.ndarray | None, r: float | np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """2-D wrap of the segment d0-d1 (N, 2) over the circle of radius r at the origin.

    ``r`` is one radius or one per row (N,). Returns the arc length (N,), -1 where the
    span stays straight, and the tangent points (N, 2) each.
    """
    sq0, sq1, sqr = _dot(d0, d0), _dot(d1, d1), r * r
    dif = d1 - d0
    dd = _dot(dif, dif)
    straight = (sq0 < sqr) | (sq1 < sqr) | (dd < MINVAL)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.clip(-_dot(dif, d0) / dd, 0.0, 1.0)
        near = a[:, None] * dif + d0
        miss = _dot(near, near) > sqr
        if sd is not None:
            miss &= _dot(sd, near) >= 0
        straight |= miss
        s0, s1 = np.sqrt(sq0 - sqr), np.sqrt(sq1 - sqr)
        sols, good = [], []
        for sgn in (1.0, -1.0):
            t0 = np.column_stack([(d0[:, 0] * sqr + sgn * r * d0[:, 1] * s0) / sq0,
                                  (d0[:, 1] * sqr - sgn * r * d0[:, 0] * s0) / sq0])
            t1 = np.column_stack([(d1[:, 0] * sqr - sgn * r * d1[:, 1] * s1) / sq1,
                                  (d1[:, 1] * sqr + sgn * r * d1[:, 0] * s1) / sq1])
            if sd is not None:
                g = _dot(_normalize(t0 + t1)[0], sd)
            else:
                g = -_dot(t0 - t1, t0 - t1)
            g = np.where(_intersect(d0, t0, d1, t1), -10000.0, g)
            sols.append((t0, t1))
            good.append(g)
    first = good[0] > good[1]
    p0 = np.where(first[:, None], sols[0][0], sols[1][0])
    p1 = np.where(first[:, None], sols[0][1], sols[1][1])
    straight |= _intersect(d0, p0, d1, p1)
    # the arc: angle in [0, pi] between the tangent points, the long way round where
    # the turning sense says so (MuJoCo's length_circle)
    u0, u1 = _normalize(p0)[0], _normalize(p1)[0]
    angle = np.arccos(np.clip(_dot(u0, u1), -1.0, 1.0))
    cross = p0[:, 1] * p1[:, 0] - p0[:, 0] * p1[:, 1]
    ind = ~first
    flip = ((cross > 0) & ind) | ((cross < 0) & ~ind)
    angle = np.where(flip, 2 * np.pi - angle, angle)
    wlen = np.where(straight, -1.0, r * angle)
    return wlen, p0, p1


def _asin(x: np.ndarray) -> np.ndarray:
    return np.arcsin(np.clip(x, -1.0, 1.0))


def _inside(d0: np.ndarray, d1: np.ndarray, r: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """2-D inside wrap (MuJoCo's ``wrap_inside``): length 0 or -1 (N,) and the contact point (N, 2).

    ``r`` is one radius or one per row (N,).
    """
    rc = np.asarray(r, float)[..., None]  # for the points
    len0, len1 = np.sqrt(_dot(d0, d0)), np.sqrt(_dot(d1, d1))
    dif = d1 - d0
    dd = _dot(dif, dif)
    straight = (len0 <= r) | (len1 <= r) | (len0 < MINVAL) | (len1 < MINVAL)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = -_dot(dif, d0) / np.where(dd > MINVAL, dd, 1.0)
        tmp = d0 + a[:, None] * dif
        straight |= (dd > MINVAL) & (a > 0) & (a < 1) & (np.sqrt(_dot(tmp, tmp)) <= r)
        # default where the iteration is not used or fails: the middle direction
        pnt = rc * _normalize(0.5 * (d0 + d1))[0]
        A, B = r / len0, r / len1
        cosG = (len0 * len0 + len1 * len1 - dd) / (2 * len0 * len1)
        straight |= cosG < -1 + MINVAL
        G = np.arccos(np.clip(cosG, -1.0, 1.0))
        z = np.full(len(d0), 1 - 1e-7)

        def fun(z: np.ndarray) -> np.ndarray:
            return _asin(A * z) + _asin(B * z) - 2 * _asin(z) + G

        f = fun(z)
        # MuJoCo 3.17 also solves where f > 0 at the start (the root then lies between
        # the start and 1; older sources keep the default point there): Newton's
        # steps go right for those rows, halving the distance to 1 where they overshoot.
        right = f > 0
        done = straight | (cosG > 1 - MINVAL)
        solved = np.zeros(len(d0), bool)
        active = ~done
        for _ in range(20):
            conv = active & (np.abs(f) <= 1e-6)
            solved |= conv
            active &= ~conv
            if not active.any():
                break
            df = (A / np.maximum(MINVAL, np.sqrt(1 - z * z * A * A))
                  + B / np.maximum(MINVAL, np.sqrt(1 - z * z * B * B))
                  - 2 / np.maximum(MINVAL, np.sqrt(1 - z * z)))
            bad = active & (df > -MINVAL)
            z1 = z - f / np.where(bad, -1.0, df)
            z1 = np.where(right & (z1 >= 1), 0.5 * (z + 1), z1)
            bad |= active & ~right & (z1 > z)
            active &= ~bad
            z = np.where(active, z1, z)
            f = np.where(active, fun(z), f)
            active &= right | ~(f > 1e-6)
        # rows still active after 20 updates count as not converged (MuJoCo checks the
        # tolerance before each update only): they keep the default point
        ccw = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0] > 0
        vec = _normalize(np.where(ccw[:, None], d0, d1))[0]
        ang = _asin(z) - _asin(np.where(ccw, A, B) * z)
        c, s = np.cos(ang), np.sin(ang)
        rot = rc * np.column_stack([c * vec[:, 0] - s * vec[:, 1], s * vec[:, 0] + c * vec[:, 1]])
        pnt = np.where(solved[:, None], rot, pnt)
    return np.where(straight, -1.0, 0.0), pnt


def wrap(
    x0: np.ndarray, x1: np.ndarray, xpos: np.ndarray, xmat: np.ndarray, radius: float | np.ndarray, kind: str,
    side: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wrap the spans x0-x1 over a sphere or cylinder (MuJoCo's ``mju_wrap``), vectorised.

    Parameters
    ----------
    x0, x1 : ndarray, shape (N, 3)
        The span's end points (sites), world frame [m].
    xpos : ndarray, shape (N, 3)
        The geom's centre, world frame [m].
    xmat : ndarray, shape (N, 3, 3)
        The geom's orientation (columns: its axes in the world frame).
    radius : float or ndarray of shape (N,)
        The geom's radius [m], one for all rows or one per row.
    kind : {"sphere", "cylinder"}
        The surface (a cylinder's axis is its local z), the same for all rows.
    side : ndarray, shape (N, 3), optional
        The side site, world frame [m].

    Returns
    -------
    wlen : ndarray, shape (N,)
        Length over the geom between the two tangent points [m]: the arc (a helix on a
        cylinder), 0 for an inside wrap, -1 where the span stays straight.
    t0, t1 : ndarray, shape (N, 3)
        The tangent points (world frame [m]) nearer ``x0`` and ``x1``; undefined (any
        value) where ``wlen`` is -1.
    """
    x0, x1, xpos, xmat = (np.asarray(v, float) for v in (x0, x1, xpos, xmat))
    N = len(x0)
    p0 = np.einsum("nji,nj->ni", xmat, x0 - xpos)
    p1 = np.einsum("nji,nj->ni", xmat, x1 - xpos)
    straight = (np.sqrt(_dot(p0, p0)) < MINVAL) | (np.sqrt(_dot(p1, p1)) < MINVAL)
    if kind == "sphere":
        a0 = _normalize(p0)[0]
        normal, nrm = _normalize(np.cross(p0, p1))
        par = nrm < MINVAL
        if par.any():  # p0, p1 parallel: another normal, from the largest component of a0
            ab = np.abs(a0[par])
            i = np.zeros(len(ab), int)
            i[(ab[:, 1] > ab[:, 0]) & (ab[:, 1] > ab[:, 2])] = 1
            i[(ab[:, 2] > ab[:, 0]) & (ab[:, 2] > ab[:, 1])] = 2
            alt = np.ones((len(ab), 3))
            alt[np.arange(len(ab)), i] = 0.0
            normal[par] = _normalize(np.cross(a0[par], alt))[0]
        a1 = _normalize(np.cross(normal, a0))[0]
    elif kind == "cylinder":
        a0 = np.tile([1.0, 0.0, 0.0], (N, 1))
        a1 = np.tile([0.0, 1.0, 0.0], (N, 1))
    else:
        raise PmfcValueError(f"a wrap object is a 'sphere' or a 'cylinder', got {kind!r}")
    d0 = np.column_stack([_dot(p0, a0), _dot(p0, a1)])
    d1 = np.column_stack([_dot(p1, a0), _dot(p1, a1)])
    r = np.broadcast_to(np.asarray(radius, float), (N,))
    if side is not None:
        s = np.einsum("nji,nj->ni", xmat, np.asarray(side, float) - xpos)
        # the side site's direction in the plane, on the circle; a side site inside the
        # geom (its 3-D distance from the centre below the radius) asks for an inside wrap
        sd = r[:, None] * _normalize(np.column_stack([_dot(s, a0), _dot(s, a1)]))[0]
        out = np.sqrt(_dot(s, s)) >= r
        wlen, pa, pb = np.full(N, -1.0), np.zeros((N, 2)), np.zeros((N, 2))
        if out.any():
            wlen[out], pa[out], pb[out] = _circle(d0[out], d1[out], sd[out], r[out])
        if (~out).any():
            wlen[~out], pa[~out] = _inside(d0[~out], d1[~out], r[~out])
            pb[~out] = pa[~out]
    else:
        wlen, pa, pb = _circle(d0, d1, None, r)
    wlen = np.where(straight, -1.0, wlen)
    res0 = a0 * pa[:, :1] + a1 * pa[:, 1:]
    res1 = a0 * pb[:, :1] + a1 * pb[:, 1:]
    if kind == "cylinder":  # heights interpolated along the path; the arc becomes a helix
        L0 = np.sqrt((p0[:, 0] - res0[:, 0]) ** 2 + (p0[:, 1] - res0[:, 1]) ** 2)
        L1 = np.sqrt((p1[:, 0] - res1[:, 0]) ** 2 + (p1[:, 1] - res1[:, 1]) ** 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            total = L0 + wlen + L1
            res0[:, 2] = p0[:, 2] + (p1[:, 2] - p0[:, 2]) * L0 / total
            res1[:, 2] = p0[:, 2] + (p1[:, 2] - p0[:, 2]) * (L0 + wlen) / total
        height = np.abs(res1[:, 2] - res0[:, 2])
        wlen = np.where(wlen < 0, -1.0, np.sqrt(np.maximum(wlen, 0.0) ** 2 + height ** 2))
    t0 = np.einsum("nij,nj->ni", xmat, res0) + xpos
    t1 = np.einsum("nij,nj->ni", xmat, res1) + xpos
    return wlen, t0, t1


@dataclass(frozen=True)
class BodyFrames:
    """Poses and Jacobians of body frames at a batch of postures.

    Attributes
    ----------
    index : mapping of str to int
        Position of each body in the arrays.
    rotation : ndarray, shape (T, B, 3, 3)
        Columns: each body's axes in the world frame.
    origin : ndarray, shape (T, B, 3)
        Each body frame's origin, world frame [m].
    linear : ndarray, shape (T, B, 3, n)
        Jacobian of the origin's velocity [m per unit of each coordinate].
    angular : ndarray, shape (T, B, 3, n)
        Jacobian of the body's angular velocity, world frame [rad per unit].
    """

    index: Mapping[str, int]
    rotation: np.ndarray
    origin: np.ndarray
    linear: np.ndarray
    angular: np.ndarray

    def point(self, body: str, p: np.ndarray) -> np.ndarray:
        """World positions (T, 3) of a point ``p`` [m] fixed in ``body``."""
        b = self.index[body]
        return np.einsum("tij,j->ti", self.rotation[:, b], np.asarray(p, float)) + self.origin[:, b]

    def jacobian(self, body: str, x: np.ndarray) -> np.ndarray:
        """Jacobians (T, 3, n) of points moving with ``body`` that are at ``x`` (T, 3) now."""
        b = self.index[body]
        return _point_jacobian(self.origin[:, b], self.linear[:, b], self.angular[:, b], x)


def _point_jacobian(origin: np.ndarray, linear: np.ndarray, angular: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Jacobians (..., 3, n) of points at ``x`` (..., 3) moving with frames at ``origin`` (..., 3).

    ``linear`` and ``angular`` (..., 3, n) are the frames' Jacobians.
    """
    r = x - origin  # v = v_o + w x r = v_o - r x w
    Ja = angular
    cross = np.stack([r[..., 1, None] * Ja[..., 2, :] - r[..., 2, None] * Ja[..., 1, :],
                      r[..., 2, None] * Ja[..., 0, :] - r[..., 0, None] * Ja[..., 2, :],
                      r[..., 0, None] * Ja[..., 1, :] - r[..., 1, None] * Ja[..., 0, :]], axis=-2)
    return linear - cross


Path = tuple[Sequence[tuple[str, np.ndarray]], Sequence["WrapObject | None"]]


class SpatialTendons:
    """Several spatial tendons, evaluated together at a batch of postures (MuJoCo's ``mj_tendon``).

    The index arrays over all tendons' sites, spans and wrap objects are built once here;
    :meth:`evaluate` then computes every site's world position in one product, all
    straight pieces at once and the wraps in one :func:`wrap` call per kind of surface
    and presence of a side site, and sums the pieces into tendons. Each tendon's result
    is that of :func:`path_kinematics` on its own.

    Parameters
    ----------
    paths : sequence of (sites, wraps)
        Per tendon, its sites in order (body and point in its frame [m]) and
        ``len(sites) - 1`` entries: the wrap object of each span, ``None`` for straight.

    Raises
    ------
    ValueError
        For a tendon whose number of wrap entries is not one less than its sites'.
    """

    def __init__(self, paths: Sequence[Path]):
        bodies: dict[str, int] = {}
        pt_body: list[int] = []
        pts: list[np.ndarray] = []

        def point(b: str, p: np.ndarray) -> int:
            pt_body.append(bodies.setdefault(b, len(bodies)))
            pts.append(np.asarray(p, float))
            return len(pts) - 1

        span_a, span_b, span_path, span_wrap = [], [], [], []
        wraps: list[WrapObject] = []
        w_a, w_b, w_path, w_centre, w_side = [], [], [], [], []
        for i, (sites, wr) in enumerate(paths):
            if len(wr) != len(sites) - 1:
                raise PmfcValueError(f"{len(sites)} sites need {len(sites) - 1} wrap entries, got {len(wr)}")
            idx = [point(b, p) for b, p in sites]
            for k, w in enumerate(wr):
                span_a.append(idx[k])
                span_b.append(idx[k + 1])
                span_path.append(i)
                span_wrap.append(-1 if w is None else len(wraps))
                if w is not None:
                    wraps.append(w)
                    w_a.append(idx[k])
                    w_b.append(idx[k + 1])
                    w_path.append(i)
                    w_centre.append(point(w.body, w.position))
                    w_side.append(-1 if w.side is None else point(w.side[0], w.side[1]))
        self.n_paths = len(paths)
        #: the wrap objects, tendon by tendon and span by span (the columns of ``wrapped``)
        self.wraps = tuple(wraps)
        #: the tendon of each wrap object
        self.wrap_path = np.array(w_path, dtype=int)
        self._bodies = list(bodies)
        self._pt_body = np.array(pt_body, dtype=int)
        self._pts = np.array(pts, float).reshape(len(pts), 3)
        W = len(wraps)
        wa, wb = np.array(w_a, dtype=int), np.array(w_b, dtype=int)
        self._w_a, self._w_b = wa, wb
        self._w_centre, self._w_side = np.array(w_centre, dtype=int), np.array(w_side, dtype=int)
        self._w_body = np.array([bodies[w.body] for w in wraps], dtype=int)
        self._w_rot = np.array([np.asarray(w.rotation, float) for w in wraps]).reshape(W, 3, 3)
        self._w_radius = np.array([float(w.radius) for w in wraps])
        # wraps grouped by surface and side site: one wrap() call each
        self._groups = []
        for kind in ("sphere", "cylinder"):
            for sided in (True, False):
                g = np.array([k for k, w in enumerate(wraps) if w.kind == kind and (w.side is not None) == sided],
                             dtype=int)
                if g.size:
                    self._groups.append((kind, sided, g))
        # straight pieces: every span's chord (used where it does not wrap), and for each
        # wrap object the pieces from the first site to its first tangent point and from
        # the second tangent point to the second site (used where it wraps)
        span_wrap_a = np.array(span_wrap, dtype=int)
        self._span_a, self._span_b = np.array(span_a, dtype=int), np.array(span_b, dtype=int)
        self._span_wrap = np.where(span_wrap_a < 0, W, span_wrap_a)  # W: a column that never wraps
        sb = np.concatenate([self._pt_body[self._span_a], self._pt_body[wa], self._w_body]).astype(int)
        eb = np.concatenate([self._pt_body[self._span_b], self._w_body, self._pt_body[wb]]).astype(int)
        piece_path = np.concatenate([np.array(span_path, dtype=int), self.wrap_path, self.wrap_path]).astype(int)
        P = len(piece_path)
        self._piece_gather = np.zeros((P, len(paths)))
        self._piece_gather[np.arange(P), piece_path] = 1.0
        self._wrap_gather = np.zeros((W, len(paths)))
        self._wrap_gather[np.arange(W), self.wrap_path] = 1.0
        # pieces between two bodies move the length (within one body they add nothing)
        self._moving = np.flatnonzero(sb != eb)
        self._mv_start, self._mv_end = sb[self._moving], eb[self._moving]
        self._mv_gather = self._piece_gather[self._moving]

    def evaluate(self, frames: BodyFrames, jacobian: bool = True
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Lengths and Jacobians of the tendons at a batch of postures.

        Parameters
        ----------
        frames : BodyFrames
            The poses (and Jacobians) of every body that the tendons name.
        jacobian : bool
            Whether to compute the Jacobians.

        Returns
        -------
        length : ndarray, shape (T, P)
            The tendon lengths [m].
        jac : ndarray, shape (T, P, n), or None
            ``d length / d coordinates`` of each tendon (MuJoCo's ``ten_J``), ``None``
            without ``jacobian``.
        wrapped : ndarray of bool, shape (T, W)
            For each wrap object (in the order of :attr:`wraps`), whether its span wraps.

        Raises
        ------
        KeyError
            For a body that ``frames`` lacks.
        """
        bi = np.array([frames.index[b] for b in self._bodies], dtype=int)
        pb = bi[self._pt_body]
        X = np.einsum("tpij,pj->tpi", frames.rotation[:, pb], self._pts) + frames.origin[:, pb]
        T, W = X.shape[0], len(self.wraps)
        wlen = np.full((T, W), -1.0)
        T0, T1 = np.zeros((T, W, 3)), np.zeros((T, W, 3))
        if W:
            xmat = np.einsum("twij,wjk->twik", frames.rotation[:, bi[self._w_body]], self._w_rot)
            xpos = X[:, self._w_centre]
            for kind, sided, g in self._groups:
                N = T * len(g)
                side = X[:, self._w_side[g]].reshape(N, 3) if sided else None
                wl, t0, t1 = wrap(X[:, self._w_a[g]].reshape(N, 3), X[:, self._w_b[g]].reshape(N, 3),
                                  xpos[:, g].reshape(N, 3), xmat[:, g].reshape(N, 3, 3),
                                  np.tile(self._w_radius[g], T), kind, side)
                wlen[:, g] = wl.reshape(T, len(g))
                T0[:, g], T1[:, g] = t0.reshape(T, len(g), 3), t1.reshape(T, len(g), 3)
        on = wlen >= 0
        Xa, Xb = X[:, self._w_a], X[:, self._w_b]
        T0 = np.where(on[:, :, None], T0, Xa)
        T1 = np.where(on[:, :, None], T1, Xb)
        start = np.concatenate([X[:, self._span_a], Xa, T1], axis=1)
        end = np.concatenate([X[:, self._span_b], T0, Xb], axis=1)
        used = np.concatenate([~np.concatenate([on, np.zeros((T, 1), bool)], axis=1)[:, self._span_wrap], on, on],
                              axis=1)
        v = end - start
        length = np.where(used, np.sqrt(_dot(v, v)), 0.0) @ self._piece_gather
        length += np.where(on, wlen, 0.0) @ self._wrap_gather
        J = None
        if jacobian:
            m = self._moving
            u = _normalize(v[:, m])[0]
            bs, be = bi[self._mv_start], bi[self._mv_end]
            dJ = (_point_jacobian(frames.origin[:, be], frames.linear[:, be], frames.angular[:, be], end[:, m])
                  - _point_jacobian(frames.origin[:, bs], frames.linear[:, bs], frames.angular[:, bs], start[:, m]))
            g = np.where(used[:, m, None], np.einsum("tpi,tpin->tpn", u, dJ), 0.0)
            J = np.einsum("tpn,pk->tkn", g, self._mv_gather)
        return length, J, on


def path_kinematics(
    frames: BodyFrames, sites: Sequence[tuple[str, np.ndarray]], wraps: Sequence[WrapObject | None],
    jacobian: bool = True,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Length and Jacobian of a spatial tendon at a batch of postures (MuJoCo's ``mj_tendon``).

    One tendon of :class:`SpatialTendons`.

    Parameters
    ----------
    frames : BodyFrames
        The poses (and Jacobians) of every body that ``sites`` and ``wraps`` name.
    sites : sequence of (str, ndarray of shape (3,))
        The path's sites in order: body and point in its frame [m].
    wraps : sequence of WrapObject or None
        ``len(sites) - 1`` entries: the wrap object of the span from site ``k`` to site
        ``k + 1``, or ``None`` for a straight span.
    jacobian : bool
        Whether to compute the Jacobian.

    Returns
    -------
    length : ndarray, shape (T,)
        The tendon length [m].
    jac : ndarray, shape (T, n), or None
        ``d length / d coordinates`` (MuJoCo's ``ten_J``), ``None`` without ``jacobian``.
    wrapped : ndarray of bool, shape (T, W)
        For each wrap object, whether the span wraps over it.
    """
    L, J, wrapped = SpatialTendons([(sites, wraps)]).evaluate(frames, jacobian)
    return L[:, 0], None if J is None else J[:, 0], wrapped
