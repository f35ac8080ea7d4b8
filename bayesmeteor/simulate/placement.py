"""Draws of one simulated meteor: time, radiant, meteoroid, clock offsets, placement in the FOVs.

Every draw uses the meteor's own ``numpy.random.Generator`` in a fixed order, so meteor ``k`` of a
seed is reproducible (see :mod:`bayesmeteor.simulate.api`). An attempt returns a
:class:`~bayesmeteor.simulate.context.MeteorRecord` or ``None`` after counting the filter that
rejected it. See :mod:`bayesmeteor.simulate.trajectory` for the trajectory model and the
re-anchoring at the first detected point.
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
from astropy.time import Time, TimeDelta

from bayesmeteor.errors import OrbitError
from bayesmeteor.models.ablation import MeteoroidParams, simulate_ablation
from bayesmeteor.observations import frames
from bayesmeteor.results.orbit import (
    GM_EARTH,
    apparent_from_geocentric,
    compute_orbit,
    geocentric_radiant,
)
from bayesmeteor.simulate.context import H_TOP_M, Context, MeteorRecord
from bayesmeteor.simulate.sky import dark_window, solar_longitude_at, time_at_solar_longitude
from bayesmeteor.simulate.trajectory import (
    _ablation_functions,
    _angle_deg,
    _distance_to_height,
    _Track,
    _unit,
)
from bayesmeteor.simulate.visibility import (
    _bright_window,
    _final_ok,
    _n_sites,
    _observe,
    _radiant_ok,
)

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
    top = c + _distance_to_height(c, r_c, H_TOP_M, win.earth, dt_n) * r_c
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
    d_top = _distance_to_height(p, r1, H_TOP_M, eo0, 0.0)
    res = _ablate(ctx, mass, dens, vg, p + d_top * r1, r1, atm)
    if res.length[-1] <= d_top:
        stats["faint"] += 1
        return None
    length, speed, lum = _ablation_functions(res)
    ta_a = float(np.interp(d_top, res.length, res.time))
    window = _bright_window(ctx, res)
    tr1 = _Track(p, r1, ta_a, length, speed, lum, window, opts.gravity)
    obs1 = _observe(ctx, tr1, eo0, -ta_a, phases)
    if len(obs1) < opts.min_stations or _n_sites(ctx, obs1) < 2:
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
    if len(obs2) < opts.min_stations or _n_sites(ctx, obs2) < 2:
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
           "atmosphere": res.atmosphere_source, "h_init_m": H_TOP_M}
    if opts.ablation_model is not None:
        am = opts.ablation_model
        dyn["ablation_model"] = am.describe() if hasattr(am, "describe") else repr(am)
    return MeteorRecord(eo1, obs2, offsets, rg, vg, r2, x_b, t_ref, float(v2),
                        res.params.v_inf, lam, dyn, mass, dens)


def _ablate(ctx, mass, dens, vg, top, r_app, atm):
    zc = math.radians(_angle_deg(r_app, top))
    v_top = math.sqrt(vg * vg + 2.0 * GM_EARTH / float(np.linalg.norm(top)))
    params = MeteoroidParams(mass=mass, density=dens, v_inf=v_top, zenith_angle=zc,
                             q=ctx.shower.heat_of_ablation_j_kg,
                             P0m=ctx.system.stations[0].p0m_w)
    run = ctx.options.ablation_model or simulate_ablation
    return run(params, atm, settings=ctx.settings)


def _draw_offsets(ctx, rng) -> np.ndarray:
    dt = ctx.system.max_clock_offset_s
    off = rng.uniform(-dt, dt, ctx.net.n) if dt > 0 else np.zeros(ctx.net.n)
    if not ctx.options.reference_clock_error:
        off[0] = 0.0
    return off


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
    if len(obs) < opts.min_stations or _n_sites(ctx, obs) < 2:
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
