"""The solvers' working data: all measurements of an event as one flat set of rays, plus the
small value types passed between the solver steps (:class:`Line`, :class:`Gravity`).

Frame GCRS, metres, seconds (see :mod:`bayesmeteor.observations.frames`). A ray is
``S_k + s u_k``, with ``S_k`` the station position at the point's *corrected* time
``t_k = t_raw_k + offset_j`` (the station clock put on the reference station's clock) and
``u_k`` the geometric unit line of sight; lines of sight given as azimuth/altitude are tied to
the Earth, so they are re-derived for every new set of offsets (:meth:`Event.geometry`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.models import kernels

__all__ = ["Line", "Gravity", "GRAVITY_MODELS", "Rays", "build_rays", "project"]


@dataclass(frozen=True)
class Line:
    """A straight line ``point + tau * radiant`` in the GCRS (m); ``radiant`` is the unit vector
    towards the radiant (the meteor moves along ``-radiant``)."""

    point: np.ndarray
    radiant: np.ndarray

    def __post_init__(self):
        p = np.asarray(self.point, dtype=float).reshape(3)
        r = np.asarray(self.radiant, dtype=float).reshape(3)
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "radiant", r / np.linalg.norm(r))

    def at(self, tau) -> np.ndarray:
        """Points at line parameters ``tau`` (m, positive towards the radiant)."""
        return self.point + np.multiply.outer(np.asarray(tau, dtype=float), self.radiant)

    def moved_to(self, tau: float) -> Line:
        """The same line with its reference point moved by ``tau`` along it."""
        return Line(self.point + tau * self.radiant, self.radiant)


GRAVITY_MODELS = ("integrated", "constant", "inverse_square")


@dataclass(frozen=True, eq=False)
class Gravity:
    """The gravity drop ``dh(t)`` of the bent-line model
    (:func:`bayesmeteor.models.kernels.bent_points`).

    ``t0`` (s, corrected clock) is the time at which the line is tangent to the path (the drop
    is zero there), ``r0`` (m) the geocentric distance of that point, ``factor`` scales the drop
    (0 = no gravity, 1 = free fall; values in between mimic lift, as WMPL's
    ``gravity_factor``). Models (``model``):

    * ``"integrated"`` (default when a length model is known): the first-order two-body drop
      for the actual along-track motion, ``dh(t) = GM rho(t) int_t0^t (t - t') rho(t')^-3 dt'``
      with ``rho(t) = |point - (L(t) - L(t0)) radiant|`` the geocentric distance of the
      undropped point; applied along the local radial it reproduces the cross-track pull
      ``-GM P_perp / rho^3`` integrated twice over the real (decelerating) path. ``length`` =
      ``(coefficients, centre, half_span)`` of the Chebyshev length model from the timing fit,
      ``point``/``radiant`` the tangent point and direction (16-point Gauss-Legendre).
    * ``"constant"``: ``1/2 g0 t^2``, ``g0 = GM / r0^2`` (Paper I/II, WMPL). Identical to the
      integrated form to third order in t for constant speed; for a strongly decelerating
      6.5 s fireball they differ by ~0.2 m (1e-4 deg).
    * ``"inverse_square"``: the drop along a fixed vertical in a 1/r^2 field with vertical speed
      ``vz`` (:func:`bayesmeteor.models.kernels.gravity_drop`; double-counts the t^3 term when
      applied along the local radial: offered for comparison only).
    """

    t0: float = 0.0
    r0: float = 6.371e6
    vz: float = 0.0
    factor: float = 0.0
    gm: float = kernels.GM_EARTH
    model: str = "constant"
    point: np.ndarray | None = None
    radiant: np.ndarray | None = None
    length: tuple | None = None

    @property
    def on(self) -> bool:
        return self.factor != 0.0

    def drop(self, t) -> np.ndarray:
        """Drop magnitudes (m) at corrected times ``t`` (n,), scaled by ``factor`` (the
        :func:`~bayesmeteor.models.kernels.gravity_drops` kernel)."""
        t = np.ascontiguousarray(t, dtype=float)
        if self.factor == 0.0:
            return np.zeros(t.shape)
        return kernels.gravity_drops(t.reshape(-1), *self.kernel_args()).reshape(t.shape)

    def kernel_args(self) -> tuple:
        """``(gpar, gcoef, gpoint, gradiant)``: this drop model packed for the kernels
        (:func:`bayesmeteor.models.kernels.gravity_drops`)."""
        vz = self.vz if self.model == "inverse_square" else 0.0
        gpar = np.array([kernels.GRAVITY_CLOSED, self.factor, self.t0, self.gm, self.r0, vz,
                         0.0, 1.0])
        if self.factor == 0.0:
            gpar[0] = kernels.GRAVITY_OFF
        elif self.model == "integrated" and self.length is not None:
            coef, centre, half = self.length
            gpar[0] = kernels.GRAVITY_INTEGRATED
            gpar[6], gpar[7] = float(centre), float(half)
            return (gpar, np.ascontiguousarray(coef, dtype=float),
                    np.ascontiguousarray(self.point, dtype=float),
                    np.ascontiguousarray(self.radiant, dtype=float))
        return gpar, _ONE, _ZERO3, _ZERO3


_ONE = np.ones(1)
_ZERO3 = np.zeros(3)
OFF = Gravity()


@dataclass(frozen=True, eq=False)
class Rays:
    """All rays of an event, flat (one row per measurement, stations concatenated in event
    order).

    Attributes
    ----------
    station_ids : list of str
    station : ndarray (N,) int
        Station index of each row.
    slices : list of slice
        Rows of each station.
    t_raw, t : ndarray (N,)
        Times on the station's own clock and corrected (``t_raw + offsets[station]``), s.
    S, u, e1, e2 : ndarray (N, 3)
        Station GCRS position at ``t`` (m), unit line of sight, and its tangent basis
        (:func:`bayesmeteor.models.kernels.tangent_basis`).
    sigma : ndarray (N,) or None
        Per-point 1-sigma angular error (rad) where the event gives one for every station.
    used : ndarray (N,) bool
        False for rejected points.
    offsets : ndarray (M,)
        Clock corrections of the stations (s).
    itrs : ndarray (M, 3)
        Station ITRS positions (m).
    site : ndarray (M,) int
        Site number of each station (``Event.site_index``): cameras of one site see the
        meteor from the same place and give no parallax between themselves.
    """

    station_ids: list
    station: np.ndarray
    slices: list
    t_raw: np.ndarray
    t: np.ndarray
    S: np.ndarray
    u: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    sigma: np.ndarray | None
    used: np.ndarray
    offsets: np.ndarray
    itrs: np.ndarray
    site: np.ndarray | None = None

    def __post_init__(self):
        if self.site is None:
            object.__setattr__(self, "site", np.arange(len(self.station_ids)))

    def same_site(self, i: int, j: int) -> bool:
        """True when stations ``i`` and ``j`` are cameras of one site."""
        return bool(self.site[i] == self.site[j])

    @property
    def n_stations(self) -> int:
        return len(self.station_ids)

    def with_used(self, used: np.ndarray) -> Rays:
        """A copy with another ``used`` mask."""
        return replace(self, used=np.asarray(used, dtype=bool).copy())

    def with_directions(self, u: np.ndarray) -> Rays:
        """A copy with other lines of sight ``u`` (N, 3), e.g. perturbed for a Monte Carlo run
        (normalised; tangent bases recomputed)."""
        u = np.ascontiguousarray(u, dtype=float)
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        e1, e2 = kernels.tangent_basis(u)
        return replace(self, u=u, e1=e1, e2=e2)

    def per_station(self, arr, used_only: bool = True) -> list[np.ndarray]:
        """Split a row array into one array per station (only used rows by default)."""
        out = []
        for sl in self.slices:
            a = arr[sl]
            out.append(a[self.used[sl]] if used_only else a)
        return out

    def n_used(self) -> np.ndarray:
        """Number of used points per station."""
        return np.array([int(self.used[sl].sum()) for sl in self.slices])


def _sigma_rad(event) -> list[np.ndarray] | None:
    """Per-point sigmas (rad) if every station has ``sigma_deg`` or ``sigma_arcsec``."""
    out = []
    for st in event.stations:
        if st.sigma_deg is not None:
            out.append(np.radians(st.sigma_deg))
        elif st.sigma_arcsec is not None:
            out.append(np.full(st.n, np.radians(st.sigma_arcsec / 3600.0)))
        else:
            return None
    return out


def build_rays(event, offsets=None, used=None) -> Rays:
    """Rays of ``event`` with station clocks corrected by ``offsets`` (M,) s (default zeros);
    ``used`` (N,) bool marks the points to fit (default all)."""
    m = len(event.stations)
    offsets = np.zeros(m) if offsets is None else np.asarray(offsets, dtype=float).copy()
    if offsets.shape != (m,):
        raise ValidationError(f"offsets must have one value per station ({m}), got "
                              f"shape {offsets.shape}")
    t_raw, t, S, u, station, slices = [], [], [], [], [], []
    start = 0
    for j, st in enumerate(event.stations):
        g = event.geometry(j, time_offset_s=float(offsets[j]))
        t_raw.append(st.t_s)
        t.append(st.t_s + offsets[j])
        S.append(g.position)
        u.append(g.los)
        station.append(np.full(st.n, j))
        slices.append(slice(start, start + st.n))
        start += st.n
    u_all = np.ascontiguousarray(np.concatenate(u))
    u_all /= np.linalg.norm(u_all, axis=1, keepdims=True)
    e1, e2 = kernels.tangent_basis(u_all)
    sig = _sigma_rad(event)
    n = start
    used = np.ones(n, bool) if used is None else np.asarray(used, dtype=bool).copy()
    if used.shape != (n,):
        raise ValidationError(f"used mask must have {n} entries, got shape {used.shape}")
    return Rays(station_ids=list(event.station_ids), station=np.concatenate(station),
                slices=slices, t_raw=np.concatenate(t_raw), t=np.concatenate(t),
                S=np.ascontiguousarray(np.concatenate(S)), u=u_all, e1=e1, e2=e2,
                sigma=None if sig is None else np.concatenate(sig), used=used,
                offsets=offsets, itrs=np.array([st.itrs_m for st in event.stations]),
                site=np.asarray(getattr(event, "site_index", range(m)), dtype=int))


@dataclass(frozen=True, eq=False)
class Projection:
    """Rays projected onto a (gravity-bent) line, all rows (see
    :func:`bayesmeteor.models.kernels.bent_points`): ray parameter ``s`` (range, m), line parameter
    ``tau`` (m, ``-tau`` is the model length), observed points on the rays, model points, drop
    vectors, angular residual components (N, 2) rad in the rays' tangent bases."""

    s: np.ndarray
    tau: np.ndarray
    ray_points: np.ndarray
    model_points: np.ndarray
    drop: np.ndarray
    residuals: np.ndarray

    @property
    def angle(self) -> np.ndarray:
        """Unsigned angular residual (N,), rad."""
        return np.hypot(self.residuals[:, 0], self.residuals[:, 1])


def project(rays: Rays, line: Line, gravity: Gravity = OFF) -> Projection:
    """Project every ray (used or not) onto ``line`` with ``gravity``."""
    s, tau, rp, lp, drop = kernels.bent_points(rays.S, rays.u, gravity.drop(rays.t),
                                               line.point, line.radiant)
    res = kernels.angular_residuals(rays.S, rays.u, rays.e1, rays.e2, lp)
    return Projection(s, tau, rp, lp, drop, res)
