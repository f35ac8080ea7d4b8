"""Intersecting planes (Ceplecha 1987), in the inertial frame and exact on noise-free data.

Each station defines the plane through its position and the meteor line; two planes
intersect in the line; the multi-station radiant is the weighted mean of the pairwise
intersections with Ceplecha's weights ``W_ij = theta_i theta_j sin^2 Q_ij`` (``theta`` the
station's angular length, ``Q`` the convergence angle between the planes).

Frame (a deliberate difference from WMPL/Ceplecha): the planes are fitted in the GCRS with
the stations moving. WMPL fits them through fixed-time lines of sight with the station at one
place (and Ceplecha in the Earth-fixed frame, then corrects the radiant for the Earth's
rotation, §4.1 of the algorithm reference). Neither is exact: in the Earth-fixed frame the
inertial straight line is curved by the rotation (about |omega x v| t^2, ~40 m after 6 s at
14 km/s), and in the inertial frame the station moves (~0.4 km/s) while it observes. Here each
ray is re-expressed from one reference position of its station (the mean position over its
points) with the range to the current line estimate: the point ``S_k + s_k u_k`` seen from
``S_ref``. With the true line these points lie exactly on the line, so the planes and their
intersection are exact; the correction is a contraction of ratio ~(station motion / range)
~ 1e-2, so a few iterations converge to machine precision. The radiant is inertial (GCRS,
Earth rotation included, as for LoS): no rotation correction is needed or applied.

Several cameras at one site (``Event.site_index``; GMN, CAMS and CAMO run wide and narrow
fields side by side) see the meteor from the same place: their planes coincide, so a pair of
them defines no line. Such pairs are left out of the intersections, the weights and the choice
of the best pair (``PlanesResult.same_site``); the event guarantees two sites, so at least one
pair remains.

Plane normals are the smallest right-singular vectors of the corrected directions
(:func:`bayesmeteor.observations.geometry.plane_normal`), which, unlike ``z = ax + by + d``, has no
singularity for planes containing a coordinate axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from bayesmeteor.errors import GeometryError
from bayesmeteor.models.kernels import bent_points, gravity_drops
from bayesmeteor.models.rays import OFF, Gravity, Line, Rays

__all__ = ["PlanesResult", "intersecting_planes", "MIN_ANGULAR_LENGTH_RAD"]

MIN_ANGULAR_LENGTH_RAD = 1e-5
"""A station whose first and last used lines of sight are closer than this (about 2 arcsec)
sees the meteor as a point and defines no plane."""


@dataclass(frozen=True, eq=False)
class PlanesResult:
    """Result of :func:`intersecting_planes`.

    Attributes
    ----------
    line : Line
        Point from the best-converging pair (on both of its planes), direction the weighted-mean
        radiant.
    radiant : ndarray (3,)
        Weighted-mean radiant (GCRS unit vector towards the radiant): the IP radiant.
    normals : ndarray (M, 3)
        Unit plane normals (GCRS).
    ref_points : ndarray (M, 3)
        Station reference positions the planes pass through (m).
    pair_radiants : dict (i, j) -> ndarray (3,)
    convergence_deg : ndarray (M, M)
        Convergence angles between the planes (deg), zero diagonal (same-site pairs keep their
        angle, near zero, but are not used).
    weights : ndarray (M, M)
        Pair weights W_ij (0 for same-site pairs).
    best_pair : (int, int)
        The pair of different sites with the largest convergence angle.
    same_site : ndarray (M, M) bool
        Pairs of cameras at one site (no intersection formed).
    angular_length_rad : ndarray (M,)
    iterations : int
        Parallax-correction iterations used.
    """

    line: Line
    radiant: np.ndarray
    normals: np.ndarray
    ref_points: np.ndarray
    pair_radiants: dict
    convergence_deg: np.ndarray
    weights: np.ndarray
    best_pair: tuple
    angular_length_rad: np.ndarray
    iterations: int
    same_site: np.ndarray | None = None

    @property
    def max_convergence_deg(self) -> float:
        """Largest convergence angle over pairs of different sites (deg)."""
        return float(np.max(np.where(self.same_site, 0.0, self.convergence_deg)))


def _angle(a, b) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def intersecting_planes(rays: Rays, gravity: Gravity = OFF, *, min_convergence_deg: float = 0.5,
                        max_iter: int = 10, tol: float = 1e-14) -> PlanesResult:
    """IP solution from the used rays (module docstring for the method).

    With ``gravity`` on, the parallax-corrected points are also lifted by the gravity drop
    (the point on each ray nearest the bent line, plus its drop vector), so the planes contain
    the *tangent* line and the IP radiant is unbiased by gravity too (an extension of
    Ceplecha's method; classical IP is ``gravity=OFF``). The first pass uses the raw lines of
    sight.

    Raises GeometryError if a station's points coincide (angular length below
    :data:`MIN_ANGULAR_LENGTH_RAD`) or the best pair of planes converges at less than
    ``min_convergence_deg``.
    """
    ids = rays.station_ids
    m = rays.n_stations
    S = rays.per_station(rays.S)
    U = rays.per_station(rays.u)
    T = rays.per_station(rays.t)
    theta = np.zeros(m)
    for j in range(m):
        if len(U[j]) < 2:
            raise GeometryError(f"station {ids[j]!r}: {len(U[j])} usable point(s); a plane "
                                "needs at least 2")
        theta[j] = _angle(U[j][0], U[j][-1])
        if theta[j] < MIN_ANGULAR_LENGTH_RAD:
            raise GeometryError(
                f"station {ids[j]!r}: its lines of sight span only "
                f"{np.degrees(theta[j]) * 3600:.3g} arcsec (first to last point); the meteor "
                "is seen as a point and defines no plane")
    site = np.asarray(rays.site)
    same = site[:, None] == site[None, :]
    ref = np.array([s.mean(axis=0) for s in S])
    # Sense of motion: early lines of sight are closer to the radiant than late ones.
    sense = np.array([U[j][0] - U[j][-1] for j in range(m)])
    sizes = np.array([len(u) for u in U], dtype=np.int64)
    stop = np.cumsum(sizes)
    gpar, gcoef, gpoint, grad = gravity.kernel_args()
    status, bad, normals, q, pair_r, pair_ok, w, radiant, point, bi, bj, iterations = _ip_kernel(
        np.ascontiguousarray(np.concatenate(S)), np.ascontiguousarray(np.concatenate(U)),
        np.ascontiguousarray(np.concatenate(T)), stop - sizes, stop, theta, same, sense, ref,
        gpar, gcoef, gpoint, grad, int(max_iter), float(tol), float(min_convergence_deg))
    if status == 1:
        raise GeometryError(f"station {ids[bad]!r}: lines of sight are all parallel; no plane "
                            "is defined")
    if status == 2:
        raise GeometryError(
            f"stations {ids[bi]!r} and {ids[bj]!r}: the best convergence angle between "
            f"station planes is {q[bi, bj]:.4g} deg (< {min_convergence_deg:g} deg); the "
            "planes are too close to parallel to intersect reliably")
    line = Line(point, radiant)
    pair_rad = {(i, j): pair_r[i, j].copy() for i in range(m) for j in range(i + 1, m)
                if pair_ok[i, j]}
    return PlanesResult(line=line, radiant=line.radiant, normals=normals, ref_points=ref,
                        pair_radiants=pair_rad, convergence_deg=q, weights=w,
                        best_pair=(int(bi), int(bj)), angular_length_rad=theta,
                        iterations=int(iterations), same_site=same)


@njit(cache=True)
def _plane_normal(d):
    """:func:`bayesmeteor.observations.geometry.plane_normal` (numba): the unit normal and
    False, or False's opposite when the directions are all parallel."""
    _, sv, vt = np.linalg.svd(d, full_matrices=False)
    nv = vt[vt.shape[0] - 1].copy()
    if sv.shape[0] < 2 or sv[1] < 1e-9 * sv[0]:
        return nv, True
    k = d.shape[0] - 1
    c0 = d[0, 1] * d[k, 2] - d[0, 2] * d[k, 1]
    c1 = d[0, 2] * d[k, 0] - d[0, 0] * d[k, 2]
    c2 = d[0, 0] * d[k, 1] - d[0, 1] * d[k, 0]
    if c0 * nv[0] + c1 * nv[1] + c2 * nv[2] < 0:
        nv = -nv
    return nv / math.sqrt(nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]), False


@njit(cache=True)
def _ip_kernel(S, U, T, start, stop, theta, same, sense, ref, gpar, gcoef, gpoint, grad,
               max_iter, tol, min_q):
    """The iterations of :func:`intersecting_planes` (numba). Returns ``(status, station,
    normals, q, pair radiants, pair used, weights, radiant, point, bi, bj, iterations)``;
    status 1: station's lines of sight parallel, 2: best convergence below ``min_q`` (deg)."""
    m = start.shape[0]
    dirs = U.copy()
    dh = gravity_drops(T, gpar, gcoef, gpoint, grad)
    normals = np.zeros((m, 3))
    q = np.zeros((m, m))
    pair_r = np.zeros((m, m, 3))
    pair_ok = np.zeros((m, m), dtype=np.bool_)
    w = np.zeros((m, m))
    radiant = np.zeros(3)
    point = np.zeros(3)
    have = False
    bi = bj = 0
    it = 0
    while it < max_iter:
        it += 1
        for j in range(m):
            nv, bad = _plane_normal(dirs[start[j]:stop[j]])
            if bad:
                return 1, j, normals, q, pair_r, pair_ok, w, radiant, point, 0, 0, it
            normals[j] = nv
        for i in range(m):
            for j in range(m):
                a, b = normals[i], normals[j]
                c0 = a[1] * b[2] - a[2] * b[1]
                c1 = a[2] * b[0] - a[0] * b[2]
                c2 = a[0] * b[1] - a[1] * b[0]
                q[i, j] = 0.0 if i == j else np.degrees(math.atan2(
                    math.sqrt(c0 * c0 + c1 * c1 + c2 * c2),
                    abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])))
        pair_ok[:, :] = False
        w[:, :] = 0.0
        total = np.zeros(3)
        for i in range(m):
            for j in range(i + 1, m):
                if same[i, j]:            # one site: coinciding planes, no line
                    continue
                a, b = normals[i], normals[j]
                c = np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                              a[0] * b[1] - a[1] * b[0]])
                nc = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
                if nc == 0.0:
                    continue
                r = c / nc
                sv = sense[i] + sense[j]
                if sv[0] * r[0] + sv[1] * r[1] + sv[2] * r[2] < 0:
                    r = -r
                pair_r[i, j] = r
                pair_ok[i, j] = True
                w[i, j] = w[j, i] = theta[i] * theta[j] * math.sin(math.radians(q[i, j])) ** 2
                total += w[i, j] * r
        best = -np.inf
        for i in range(m):
            for j in range(m):
                v = -1.0 if same[i, j] else q[i, j]
                if v > best:
                    best, bi, bj = v, i, j
        bi, bj = min(bi, bj), max(bi, bj)
        npair = 0
        for i in range(m):
            for j in range(m):
                npair += pair_ok[i, j]
        if q[bi, bj] < min_q or npair == 0:
            return 2, -1, normals, q, pair_r, pair_ok, w, radiant, point, bi, bj, it
        rn = total / math.sqrt(total[0] ** 2 + total[1] ** 2 + total[2] ** 2)
        rn = rn / math.sqrt(rn[0] ** 2 + rn[1] ** 2 + rn[2] ** 2)
        pn = _pair_point(normals[bi], ref[bi], normals[bj], ref[bj])
        if have:
            dr = math.sqrt(((rn - radiant) ** 2).sum())
            dp = math.sqrt(((pn - point) ** 2).sum())
            if dr < tol and dp < tol * 1e6:
                radiant, point = rn, pn
                break
        radiant, point, have = rn, pn, True
        # Re-express each ray from its station's reference position (parallax correction).
        for j in range(m):
            a, b = start[j], stop[j]
            sr, _, _, _, drop = bent_points(S[a:b], U[a:b], dh[a:b], point, radiant)
            for k in range(b - a):
                x0 = S[a + k, 0] + sr[k] * U[a + k, 0] + drop[k, 0] - ref[j, 0]
                x1 = S[a + k, 1] + sr[k] * U[a + k, 1] + drop[k, 1] - ref[j, 1]
                x2 = S[a + k, 2] + sr[k] * U[a + k, 2] + drop[k, 2] - ref[j, 2]
                nx = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
                dirs[a + k, 0], dirs[a + k, 1], dirs[a + k, 2] = x0 / nx, x1 / nx, x2 / nx
    return 0, -1, normals, q, pair_r, pair_ok, w, radiant, point, bi, bj, it


@njit(cache=True)
def _pair_point(n1, p1, n2, p2):
    """:func:`_plane_pair_point` (numba)."""
    mid = 0.5 * (p1 + p2)
    c = n1[0] * n2[0] + n1[1] * n2[1] + n1[2] * n2[2]
    r1 = n1[0] * (p1[0] - mid[0]) + n1[1] * (p1[1] - mid[1]) + n1[2] * (p1[2] - mid[2])
    r2 = n2[0] * (p2[0] - mid[0]) + n2[1] * (p2[1] - mid[1]) + n2[2] * (p2[2] - mid[2])
    det = 1.0 - c * c
    a = (r1 - c * r2) / det
    b = (r2 - c * r1) / det
    return mid + a * n1 + b * n2


def _plane_pair_point(n1, p1, n2, p2) -> np.ndarray:
    """The point on both planes ``n1.(x - p1) = 0`` and ``n2.(x - p2) = 0`` closest to the
    mid-point of ``p1`` and ``p2``."""
    mid = 0.5 * (p1 + p2)
    c = float(np.dot(n1, n2))
    rhs = np.array([np.dot(n1, p1 - mid), np.dot(n2, p2 - mid)])
    a, b = np.linalg.solve(np.array([[1.0, c], [c, 1.0]]), rhs)
    return mid + a * n1 + b * n2
