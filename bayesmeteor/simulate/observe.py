"""One simulated meteor: draws, placement, frames, visibility, noise and filters.

Frames and units: GCRS (m, m/s) for the trajectory and the station positions, ITRS for the
Earth-fixed fields of view, times in SI seconds from the reference instant of an
:class:`~bayesmeteor.frames.EarthOrientation`, angles in degrees unless named ``*_rad``.

Trajectory model
----------------
The draws are the geocentric J2000 radiant ``Rg`` and speed ``V_g``. At a reference point ``P_r``
the apparent radiant ``R`` and speed follow exactly from the two-body hyperbola
(:func:`~bayesmeteor.orbit.apparent_from_geocentric`). The meteor moves on the straight line
through ``P_r`` along ``-R`` with the along-track length of the dynamics model, plus gravity's
cross-track pull::

    X(t) = X0(t) + D(t),   X0(t) = P_r - (L(t) - L(t_r)) R,
    D(t) = int_{t_r}^{t} (t - t') a_perp(t') dt',   a_perp = -GM/|X0|^2 (r^ - (r^ . R) R)

with ``r^`` the geocentric vertical of the straight-line point: the first-order solution of the
two-body equation about the tangent line at ``P_r`` (its tangent there is exactly ``R``), with
the pull's variation along the path kept (it is 1.3 % between 75 and 35 km; the drop of a 6.5 s
fireball is ~200 m, and ``1/2 g t^2`` with a constant g would be off by ~1 m, ``1/2 g(t) t^2``
by ~2 m). Second-order terms (the drop changing g) are at the centimetre level. Only the
cross-track part of gravity is added because the ablation model's L(t) already contains its
along-track component (and a kinematic L(t) is by definition the along-track motion).

Ablation showers: ``R`` is first computed at an anchor point placed inside the FOV overlap at
the height of peak brightness; the ablation model starts 180 km high on that line with the
two-body speed there; the frames are generated once to find the first detected point, and the
line is then re-anchored there (``R`` recomputed at that point, ``t_r`` its time), so that the
truth apparent radiant is the tangent at the begin point that solvers estimate. The entry
zenith angle of the ablation run is the one of the first line (the re-anchoring turns the line
by ~0.01 deg, which changes the ablation negligibly).

Light travel time (~0.5 ms) and the diurnal aberration of the meteor's light are not simulated;
lines of sight are instantaneous geometric directions, written with
:func:`~bayesmeteor.event.observed_directions` so the reader reproduces them exactly.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from astropy.time import Time, TimeDelta

from .. import frames
from ..atmosphere import AtmosphereTable, default_atmosphere
from ..errors import ConvergenceError, OrbitError, ValidationError
from ..orbit import GM_EARTH, apparent_from_geocentric, compute_orbit, geocentric_radiant
from .ablation import AblationSettings, MeteoroidParams, simulate_ablation
from .fov import Network, network
from .showers import FireballCase, Shower
from .sky import dark_window, solar_longitude_at, sun_altitude_deg, time_at_solar_longitude

__all__ = ["SimulationOptions", "StationTrack", "MeteorRecord", "Context", "simulate_record",
           "STAGES"]

STAGES = ("night", "radiant", "orbit", "faint", "overlap", "points", "duration", "final")
"""Filters in the order they are applied to each draw (rejection reasons)."""

_H_TOP_M = 180e3
_R_MIN_FOR_BRIGHTNESS_M = 20e3


@dataclass(frozen=True)
class SimulationOptions:
    """Options of the simulator (all have the paper's defaults).

    Attributes
    ----------
    noise : bool
        Add the stations' Gaussian angular noise (sigma per axis of a tangent basis).
    directions : "radec" or "azalt"
        Which pair of columns the stations record (RA/Dec J2000 astrometric, or az/alt).
    timing : None, "night" or "exact"
        "night": the activity draw picks the night, the time is uniform in the common
        astronomical night. "exact": the drawn solar longitude is the time; draws in daylight
        are rejected (WMPL). None: the shower's default (night; exact for the fireball case).
    atmosphere : "msis", "polynomial" or an AtmosphereTable
        Air density for the ablation model: NRLMSISE-00 (pymsis, indices below, at the network
        centre and the event's hour), WMPL's polynomial, or a given table.
    f107, f107a, ap : float
        Space-weather indices passed to MSIS (never downloaded).
    conventions : frames.Conventions
        How the written directions relate to geometric lines of sight.
    min_points, min_stations : int
        A station needs ``min_points`` frames; an event ``min_stations`` such stations.
    sun_limit_deg, min_radiant_alt_deg, max_zenith_deg : float
        Night (Sun altitude), radiant altitude at every station, zenith distance of the radiant.
    max_attempts, stall_attempts : int
        Draws per meteor before ConvergenceError; after ``stall_attempts`` draws with a filter
        that no draw has passed, the error is raised early naming that filter.
    mass_range_log10_kg : (lo, hi) or None
        Overrides the shower's per-system mass range.
    ablation_dt_s : float
        RK4 step of the ablation model.
    gravity : bool
        Apply the cross-track gravity drop.
    truth_detail : bool
        Store the true per-frame positions, lengths and speeds in the truth block.
    """

    noise: bool = True
    directions: str = "radec"
    timing: str | None = None
    atmosphere: object = "msis"
    f107: float = 150.0
    f107a: float = 150.0
    ap: float = 4.0
    conventions: frames.Conventions = field(default_factory=frames.Conventions)
    min_points: int = 4
    min_stations: int = 2
    sun_limit_deg: float = -18.0
    min_radiant_alt_deg: float = 5.0
    max_zenith_deg: float = 80.0
    max_attempts: int = 20000
    stall_attempts: int = 2000
    mass_range_log10_kg: tuple[float, float] | None = None
    ablation_dt_s: float = 1e-3
    gravity: bool = True
    truth_detail: bool = False

    def __post_init__(self):
        if self.directions not in ("radec", "azalt"):
            raise ValidationError(f"directions must be 'radec' or 'azalt', got "
                                  f"{self.directions!r}")
        if self.timing not in (None, "night", "exact"):
            raise ValidationError(f"timing must be None, 'night' or 'exact', got {self.timing!r}")
        if not (isinstance(self.atmosphere, AtmosphereTable)
                or self.atmosphere in ("msis", "polynomial")):
            raise ValidationError("atmosphere must be 'msis', 'polynomial' or an AtmosphereTable")
        if self.min_points < 3 or self.min_stations < 2:
            raise ValidationError("min_points must be >= 3 and min_stations >= 2")
        if self.max_attempts < 1 or self.stall_attempts < 1:
            raise ValidationError("max_attempts and stall_attempts must be >= 1")


@dataclass
class StationTrack:
    """The frames one station kept. ``tau`` true times (s, from the record's reference),
    ``los`` true unit lines of sight (GCRS), ``los_itrs``, ``site`` station positions (GCRS, m),
    ``x`` meteor positions (GCRS, m), ``ta`` dynamics time (s from the model start), ``mag``
    apparent magnitudes (or None), ``length`` along-track length (m) and ``speed`` (m/s)."""

    index: int
    tau: np.ndarray
    los: np.ndarray
    los_itrs: np.ndarray
    site: np.ndarray
    x: np.ndarray
    ta: np.ndarray
    mag: np.ndarray | None
    length: np.ndarray
    speed: np.ndarray


@dataclass
class MeteorRecord:
    """Everything an accepted draw produced (the API turns it into an Event and its truth)."""

    earth: frames.EarthOrientation
    tracks: list[StationTrack]
    offsets_s: np.ndarray
    radiant_geo: np.ndarray
    vg_m_s: float
    radiant_app: np.ndarray
    ref_point: np.ndarray
    ref_t_s: float
    v_ref_m_s: float
    v_top_m_s: float
    sol_lon_deg: float
    dynamics: dict
    mass_kg: float | None = None
    density_kg_m3: float | None = None
    attempts: int = 0
    stats: dict = field(default_factory=dict)


class Context:
    """Per-run constants: system, its network, shower, options, mass range (validated)."""

    def __init__(self, system, shower, options: SimulationOptions):
        self.system = system
        self.shower = shower
        self.options = options
        self.net: Network = network(system)
        self.net.check_overlap(options.min_stations)
        if len(system.stations) < options.min_stations:
            raise ValidationError(f"system {system.name!r} has fewer than "
                                  f"{options.min_stations} stations")
        self.timing = options.timing or shower.default_timing
        self.mass_range = None
        if isinstance(shower, Shower):
            self.mass_range = (tuple(map(float, options.mass_range_log10_kg))
                               if options.mass_range_log10_kg is not None
                               else shower.mass_range(system.effective_mass_class))
            if not self.mass_range[0] <= self.mass_range[1]:
                raise ValidationError(f"mass range {self.mass_range} must be increasing")
        elif not isinstance(shower, FireballCase):
            raise ValidationError(f"shower must be a Shower or FireballCase, got "
                                  f"{type(shower).__name__}")
        self.settings = AblationSettings(dt=options.ablation_dt_s, h_init=_H_TOP_M)
        self._atm = {}

    def atmosphere(self, t: Time) -> AtmosphereTable:
        atm = self.options.atmosphere
        if isinstance(atm, AtmosphereTable):
            return atm
        if atm == "polynomial":
            return default_atmosphere()
        hour = Time(round(float(t.utc.jd) * 24.0) / 24.0, format="jd", scale="utc")
        key = hour.isot
        if key not in self._atm:
            if len(self._atm) > 64:
                self._atm.clear()
            o = self.options
            self._atm[key] = AtmosphereTable.from_msis(
                hour.datetime, self.net.lat0_deg, self.net.lon0_deg, f107=o.f107,
                f107a=o.f107a, ap=o.ap, h_min=10e3, h_max=200e3, dh=200.0)
        return self._atm[key]


# --------------------------------------------------------------------------- small helpers

def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _angle_deg(a, b) -> float:
    return float(np.degrees(frames.angle_between(a, b)))


def _distance_to_height(p, r_hat, h_target, earth, t_s) -> float:
    """Distance along ``r_hat`` from GCRS point ``p`` to ellipsoidal height ``h_target`` (m)."""
    def height(d):
        return float(frames.itrs_to_geodetic(earth.gcrs_to_itrs(p + d * r_hat, t_s))[2])
    h0 = height(0.0)
    cz = max(float(np.dot(_unit(p), r_hat)), 0.05)
    d = (h_target - h0) / cz
    for _ in range(4):
        hd = height(d)
        d += (h_target - hd) / cz
        if abs(h_target - hd) < 1e-4:
            break
    return d


def _hermite(t, tk, yk, dyk):
    """Cubic Hermite interpolation of y(t) from samples and derivatives on a grid."""
    i = np.clip(np.searchsorted(tk, t) - 1, 0, tk.size - 2)
    h = tk[i + 1] - tk[i]
    u = (t - tk[i]) / h
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * yk[i] + (u3 - 2 * u2 + u) * h * dyk[i]
            + (-2 * u3 + 3 * u2) * yk[i + 1] + (u3 - u2) * h * dyk[i + 1])


class _Track:
    """X(ta) on the line through ``p_r`` (GCRS) along ``-r_hat``, plus the cross-track gravity
    displacement (module docstring)."""

    _DROP_STEP_S = 2e-3

    def __init__(self, p_r, r_hat, ta_r, length, speed, lum, window, gravity):
        self.p_r, self.r_hat, self.ta_r = p_r, r_hat, ta_r
        self.length, self.speed, self.lum = length, speed, lum
        self.l_r = float(length(np.array([ta_r]))[0])
        self.window, self.gravity = window, gravity
        if gravity:
            self._drop_table()

    def line(self, ta) -> np.ndarray:
        return self.p_r - (self.length(np.asarray(ta, float)) - self.l_r)[:, None] * self.r_hat

    def _drop_table(self):
        # D(u) = int_0^u (u - u') a_perp(u') du' with u = ta - ta_r, by cumulative trapezoids
        # on a grid that has u = 0 as a node; a_perp is gravity's cross-track part on the line.
        h = self._DROP_STEP_S
        lo = min(self.window[0], self.ta_r) - self.ta_r - 2 * h
        hi = max(self.window[1], self.ta_r) - self.ta_r + 2 * h
        u = np.arange(math.floor(lo / h), math.ceil(hi / h) + 1) * h
        x = self.line(u + self.ta_r)
        r2 = np.sum(x * x, axis=1)
        rh = x / np.sqrt(r2)[:, None]
        a = -(GM_EARTH / r2)[:, None] * (rh - (rh @ self.r_hat)[:, None] * self.r_hat)
        i0 = int(np.argmin(np.abs(u)))

        def cum(f):
            c = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * h * (f[1:] + f[:-1]), axis=0)])
            return c - c[i0]

        self._u, self._ca, self._cb = u, cum(a), cum(u[:, None] * a)

    def drop(self, ta) -> np.ndarray:
        u = np.asarray(ta, float) - self.ta_r
        ca = np.stack([np.interp(u, self._u, self._ca[:, k]) for k in range(3)], axis=1)
        cb = np.stack([np.interp(u, self._u, self._cb[:, k]) for k in range(3)], axis=1)
        return u[:, None] * ca - cb

    def positions(self, ta) -> np.ndarray:
        ta = np.asarray(ta, float)
        x = self.line(ta)
        return x + self.drop(ta) if self.gravity else x


def _ablation_functions(res):
    tk, sk, vk, ik = res.time, res.length, res.speed, res.luminosity
    return (lambda t: _hermite(t, tk, sk, vk), lambda t: np.interp(t, tk, vk),
            lambda t: np.interp(t, tk, ik))


# --------------------------------------------------------------------------- frames

def _observe(ctx: Context, track: _Track, earth, tau0, phases) -> list[StationTrack]:
    """Frames of every station for ``track`` (dynamics time ta = tau - tau0), kept if inside
    the FOV and (with a luminosity) brighter than the limiting magnitude."""
    net, opts = ctx.net, ctx.options
    out = []
    for j, spec in enumerate(ctx.system.stations):
        lo, hi = track.window
        step = 1.0 / spec.fps
        k0 = math.ceil((lo + tau0 - phases[j]) / step)
        k1 = math.floor((hi + tau0 - phases[j]) / step)
        if k1 - k0 + 1 < opts.min_points:
            continue
        tau = phases[j] + np.arange(k0, k1 + 1) * step
        ta = tau - tau0
        x = track.positions(ta)
        site, _ = earth.site_state(net.r_itrs[j], tau)
        d = x - site
        rng_m = np.linalg.norm(d, axis=1)
        los = d / rng_m[:, None]
        los_itrs = earth.gcrs_to_itrs(los, tau)
        keep = net.inside(j, los_itrs)
        mag = None
        if track.lum is not None:
            lum = track.lum(ta)
            with np.errstate(divide="ignore"):
                mag = -2.5 * np.log10(lum / spec.p0m_w) + 5.0 * np.log10(rng_m / 1e5)
            keep &= mag <= spec.lim_mag
        idx = np.flatnonzero(keep)
        if idx.size < opts.min_points:
            continue
        span = tau[idx[-1]] - tau[idx[0]]
        ang = _angle_deg(los[idx[0]], los[idx[-1]])
        if spec.min_ang_vel_deg_s > 0 and ang < spec.min_ang_vel_deg_s * span:
            continue
        out.append(StationTrack(j, tau[idx], los[idx], los_itrs[idx], site[idx], x[idx],
                                ta[idx], None if mag is None else mag[idx],
                                track.length(ta[idx]), track.speed(ta[idx])))
    return out


# --------------------------------------------------------------------------- draws

def _draw_time(ctx: Context, rng):
    """(event time rounded to the ms, night window, solar longitude) or None (daylight)."""
    sh, net, opts = ctx.shower, ctx.net, ctx.options
    lam = sh.sample_sol_lon(rng)
    t_lam = time_at_solar_longitude(sh.year, lam)
    win = dark_window(net.up, net.lon0_deg, t_lam, opts.sun_limit_deg)
    if win is None:
        return None
    if ctx.timing == "night":
        t = win.start + TimeDelta(rng.uniform(0.0, win.duration_s), format="sec")
    else:
        if not (win.start <= t_lam <= win.end):
            return None
        t = t_lam
    t = Time(t.utc.isot, scale="utc")   # whole millisecond: exactly what a reader rebuilds
    return t, win, float(solar_longitude_at(t))


def _radiant_ok(ctx, r_app, point, earth, t_s) -> bool:
    up = earth.itrs_to_gcrs(ctx.net.up, t_s)
    alt = np.degrees(np.arcsin(np.clip(up @ r_app, -1.0, 1.0)))
    return bool(np.all(alt >= ctx.options.min_radiant_alt_deg)
                and _angle_deg(r_app, point) <= ctx.options.max_zenith_deg)


def _centre_point(ctx, earth, t_s, height_m):
    p = frames.geodetic_to_itrs(ctx.net.lat0_deg, ctx.net.lon0_deg, height_m)
    return earth.itrs_to_gcrs(p, t_s)


def _orbit_ok(ctx, t, point, r_app, v) -> bool:
    limits = getattr(ctx.shower, "orbit_limits", ())
    if not limits:
        return True
    o = compute_orbit(t, point, r_app, v).to_dict()
    return all(o.get(k) is not None and lo <= o[k] <= hi for k, lo, hi in limits)


def _attempt_shower(ctx: Context, rng, stats: Counter) -> MeteorRecord | None:
    sh, net, opts = ctx.shower, ctx.net, ctx.options
    drawn = _draw_time(ctx, rng)
    if drawn is None:
        stats["night"] += 1
        return None
    t, win, lam = drawn
    rg, vg = sh.sample_radiant(rng, lam)
    mass = sh.sample_mass(rng, ctx.mass_range)
    dens = sh.sample_density(rng)
    phases = rng.uniform(0.0, 1.0, net.n) / np.array([s.fps for s in ctx.system.stations])
    offsets = _draw_offsets(ctx, rng)

    dt_n = float((t - win.midnight).to_value("s"))
    c = _centre_point(ctx, win.earth, dt_n, 100e3)
    r_c, v_c = apparent_from_geocentric(c, rg, vg)
    if not _radiant_ok(ctx, r_c, c, win.earth, dt_n):
        stats["radiant"] += 1
        return None
    if not _orbit_ok(ctx, t, c, r_c, v_c):
        stats["orbit"] += 1
        return None

    atm = ctx.atmosphere(t)
    top = c + _distance_to_height(c, r_c, _H_TOP_M, win.earth, dt_n) * r_c
    res = _ablate(ctx, mass, dens, vg, top, r_c, atm)
    i_pk = int(np.argmax(res.luminosity))
    h_pk, lum_pk = float(res.height[i_pk]), float(res.luminosity[i_pk])
    specs = ctx.system.stations
    best = [-2.5 * math.log10(max(lum_pk, 1e-300) / s.p0m_w)
            + 5.0 * math.log10(max(h_pk - s.height_m, 1e3) / 1e5) for s in specs]
    if sum(b <= s.lim_mag for b, s in zip(best, specs)) < opts.min_stations:
        stats["faint"] += 1
        return None
    p_itrs = net.sample_point(rng, h_pk, opts.min_stations)
    if p_itrs is None:
        stats["overlap"] += 1
        return None

    eo0 = frames.EarthOrientation.at(t)
    p = eo0.itrs_to_gcrs(p_itrs, 0.0)
    r1, _ = apparent_from_geocentric(p, rg, vg)
    d_top = _distance_to_height(p, r1, _H_TOP_M, eo0, 0.0)
    res = _ablate(ctx, mass, dens, vg, p + d_top * r1, r1, atm)
    if res.length[-1] <= d_top:
        stats["faint"] += 1
        return None
    length, speed, lum = _ablation_functions(res)
    ta_a = float(np.interp(d_top, res.length, res.time))
    window = _bright_window(ctx, res)
    tr1 = _Track(p, r1, ta_a, length, speed, lum, window, opts.gravity)
    obs1 = _observe(ctx, tr1, eo0, -ta_a, phases)
    if len(obs1) < opts.min_stations:
        stats["points"] += 1
        return None

    # Re-anchor at the first detected point; the reference instant moves there too.
    tau_b = min(float(o.tau[0]) for o in obs1)
    ta_b = tau_b + ta_a
    x_b = tr1.positions(np.array([ta_b]))[0]
    shift = round(tau_b, 3)
    ref = Time((t + TimeDelta(shift, format="sec")).utc.isot, scale="utc")
    eo1 = frames.EarthOrientation.at(ref)
    r2, v2 = apparent_from_geocentric(x_b, rg, vg)
    tau0 = -ta_a - shift
    step = 1.0 / np.array([s.fps for s in specs])
    tr2 = _Track(x_b, r2, ta_b, length, speed, lum, window, opts.gravity)
    obs2 = _observe(ctx, tr2, eo1, tau0, (phases - shift) % step)
    if len(obs2) < opts.min_stations:
        stats["points"] += 1
        return None
    t_ref = ta_b + tau0
    if not _final_ok(ctx, eo1, x_b, r2, t_ref):
        stats["final"] += 1
        return None
    dyn = {"model": "ablation", "termination": res.termination,
           "peak_abs_mag": float(res.peak_magnitude), "peak_height_m": float(res.peak_height),
           "zenith_angle_top_deg": float(np.degrees(res.params.zenith_angle)),
           "ablation_coeff_s2_km2": sh.ablation_coeff_s2_km2,
           "heat_of_ablation_j_kg": sh.heat_of_ablation_j_kg, "dt_s": opts.ablation_dt_s,
           "atmosphere": res.atmosphere_source, "h_init_m": _H_TOP_M}
    return MeteorRecord(eo1, obs2, offsets, rg, vg, r2, x_b, t_ref, float(v2),
                        res.params.v_inf, lam, dyn, mass, dens)


def _ablate(ctx, mass, dens, vg, top, r_app, atm):
    zc = math.radians(_angle_deg(r_app, top))
    v_top = math.sqrt(vg * vg + 2.0 * GM_EARTH / float(np.linalg.norm(top)))
    params = MeteoroidParams(mass=mass, density=dens, v_inf=v_top, zenith_angle=zc,
                             q=ctx.shower.heat_of_ablation_j_kg,
                             P0m=ctx.system.stations[0].p0m_w)
    return simulate_ablation(params, atm, settings=ctx.settings)


def _bright_window(ctx, res) -> tuple[float, float]:
    """Dynamics-time interval where a station at 20 km could see the meteor at all."""
    i_min = min(s.p0m_w * 10.0 ** (-0.4 * (s.lim_mag - 5.0 * math.log10(
        _R_MIN_FOR_BRIGHTNESS_M / 1e5))) for s in ctx.system.stations)
    idx = np.flatnonzero(res.luminosity >= i_min)
    if idx.size == 0:
        return (0.0, 0.0)
    dt = ctx.options.ablation_dt_s
    return (max(float(res.time[idx[0]]) - dt, 0.0),
            min(float(res.time[idx[-1]]) + dt, float(res.time[-1])))


def _draw_offsets(ctx, rng) -> np.ndarray:
    dt = ctx.system.max_clock_offset_s
    off = rng.uniform(-dt, dt, ctx.net.n) if dt > 0 else np.zeros(ctx.net.n)
    off[0] = 0.0
    return off


def _final_ok(ctx, earth, x_ref, r_app, t_ref) -> bool:
    """Exact filters at the reference point: radiant altitude at every station, zenith
    distance, Sun altitude at every station."""
    if not _radiant_ok(ctx, r_app, x_ref, earth, t_ref):
        return False
    sun = sun_altitude_deg(ctx.net.up, earth, t_ref)
    return bool(np.all(sun < ctx.options.sun_limit_deg))


def _entry_direction(ctx, point, r_w, elev_deg, earth, t_s) -> np.ndarray:
    """Unit vector with the azimuth of ``r_w`` and elevation ``elev_deg`` above the geodetic
    horizon at the GCRS ``point``."""
    lat, lon, _ = frames.itrs_to_geodetic(earth.gcrs_to_itrs(point, t_s))
    enu = frames.enu_basis(lat, lon)
    w = enu @ earth.gcrs_to_itrs(r_w, t_s)
    az = math.atan2(w[0], w[1])
    el = math.radians(elev_deg)
    v_enu = np.array([math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el)])
    return _unit(earth.itrs_to_gcrs(v_enu @ enu, t_s))


def _attempt_fireball(ctx: Context, rng, stats: Counter) -> MeteorRecord | None:
    sh, net, opts = ctx.shower, ctx.net, ctx.options
    drawn = _draw_time(ctx, rng)
    if drawn is None:
        stats["night"] += 1
        return None
    t, win, lam = drawn
    rg_w, vg_w = sh.sample_radiant(rng, lam)
    kin = sh.sample_kinematics(rng)
    phases = rng.uniform(0.0, 1.0, net.n) / np.array([s.fps for s in ctx.system.stations])
    offsets = _draw_offsets(ctx, rng)
    v_guess = (sh.v0_km_s or 15.0) * 1e3
    ta_a = sh.anchor_fraction * sh.duration_s
    l_a = float(sh.length(ta_a, v_guess, kin["a1_m_s2"], kin["t0_s"]))
    elev = sh.entry_angle_deg if sh.entry_angle_deg is not None else 45.0
    h_a = kin["begin_height_m"] - l_a * math.sin(math.radians(elev))
    p_itrs = net.sample_point(rng, h_a, opts.min_stations)
    if p_itrs is None:
        stats["overlap"] += 1
        return None

    eo = frames.EarthOrientation.at(t)
    p_a = eo.itrs_to_gcrs(p_itrs, ta_a)
    b = p_a
    for _ in range(3):
        r_w, v_w = apparent_from_geocentric(b, rg_w, vg_w)
        r = (_entry_direction(ctx, b, r_w, sh.entry_angle_deg, eo, 0.0)
             if sh.entry_angle_deg is not None else r_w)
        b = p_a + _distance_to_height(p_a, r, kin["begin_height_m"], eo, 0.0) * r
    v0 = sh.v0_km_s * 1e3 if sh.v0_km_s is not None else float(v_w)
    try:
        rg, vg, _ = geocentric_radiant(b, r, v0)
    except OrbitError:
        stats["radiant"] += 1
        return None
    if not _radiant_ok(ctx, r, b, eo, 0.0):
        stats["radiant"] += 1
        return None
    a1, t0 = kin["a1_m_s2"], kin["t0_s"]
    track = _Track(b, r, 0.0, lambda x: sh.length(x, v0, a1, t0),
                   lambda x: sh.speed(x, v0, a1, t0), None, (0.0, sh.duration_s), opts.gravity)
    obs = _observe(ctx, track, eo, 0.0, phases)
    if len(obs) < opts.min_stations:
        stats["points"] += 1
        return None
    if (len(obs) < net.n or min(o.tau[-1] - o.tau[0] for o in obs)
            < sh.min_station_duration_s):
        stats["duration"] += 1
        return None
    if not _final_ok(ctx, eo, b, r, 0.0):
        stats["final"] += 1
        return None
    dyn = {"model": "linear", "v0_km_s": v0 / 1e3, "a1_m_s2": a1, "t0_s": t0,
           "duration_s": sh.duration_s, "begin_height_m": kin["begin_height_m"],
           "entry_angle_deg": sh.entry_angle_deg}
    return MeteorRecord(eo, obs, offsets, np.asarray(rg, float), float(vg), r, b, 0.0, v0, v0,
                        lam, dyn)


def simulate_record(ctx: Context, rng: np.random.Generator) -> MeteorRecord:
    """Draw until a meteor passes every filter (the attempt budget of ``ctx.options``)."""
    opts = ctx.options
    attempt = _attempt_fireball if isinstance(ctx.shower, FireballCase) else _attempt_shower
    stats: Counter = Counter()
    for k in range(1, opts.max_attempts + 1):
        rec = attempt(ctx, rng, stats)
        if rec is not None:
            rec.attempts, rec.stats = k, dict(stats)
            return rec
        if k == opts.stall_attempts:
            _raise_if_stalled(ctx, stats, k)
    raise ConvergenceError(
        f"{ctx.system.name}/{ctx.shower.code}: no meteor passed the filters in "
        f"{opts.max_attempts} draws (rejections: {_fmt(stats)}); widen the mass range, the "
        "limiting magnitudes or the fields of view, or raise max_attempts")


def _fmt(stats) -> str:
    return ", ".join(f"{k} {stats[k]}" for k in STAGES if stats.get(k)) or "none"


_ADVICE = {
    "night": "the stations never have astronomical night at the shower's date (Sun below "
             "{sun} deg at all of them together)",
    "radiant": "the radiant is never above {alt} deg at every station with a zenith distance "
               "<= {zen} deg during the night",
    "orbit": "no draw satisfies the shower's orbit limits",
    "faint": "no meteoroid of the mass range gets brighter than the limiting magnitudes "
             "({lm}) at two stations",
    "overlap": "no point at the meteors' heights lies in the fields of view of {ms} stations",
    "points": "no meteor is seen with >= {mp} frames by {ms} stations",
    "duration": "no meteor is seen long enough by every station",
    "final": "every meteor failed the final night/radiant checks",
}


def _raise_if_stalled(ctx, stats, k):
    """No success in ``k`` draws: name the furthest filter any draw reached (nothing passed
    it) and say what usually causes that."""
    stage = max((st for st in STAGES if stats.get(st)), key=STAGES.index)
    o = ctx.options
    lm = ", ".join(f"{s.id} {s.lim_mag:+.1f}" for s in ctx.system.stations)
    why = _ADVICE[stage].format(sun=o.sun_limit_deg, alt=o.min_radiant_alt_deg,
                                zen=o.max_zenith_deg, lm=lm, ms=o.min_stations, mp=o.min_points)
    raise ConvergenceError(
        f"{ctx.system.name}/{ctx.shower.code}: {k} draws and none got past the '{stage}' "
        f"filter: {why} (rejections: {_fmt(stats)}); raise stall_attempts if this "
        "configuration is meant to be that selective")
