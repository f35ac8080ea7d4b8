"""Human-readable text report of a :class:`~bayesmeteor.results.solution.Solution`, in the spirit of
WMPL's ``_report.txt``: a header (event, method, reference time, frame, conventions), the
solution (radiants, speeds, begin/end points, zenith and convergence angles, clock offsets,
optimiser), the orbit (or why there is none), the uncertainties when the method gives them,
a per-station table and a per-point table (:mod:`bayesmeteor.reports.tables`).

Units: angles deg (residuals arcsec), speeds km/s, heights and positions km in the solution
blocks and m in the tables, times s from the event's reference instant. Heights are above the
WGS84 ellipsoid, with mean-sea-level (EGM96, :mod:`bayesmeteor.observations.geoid`) heights beside
them.

Usage::

    from bayesmeteor.reports.text import format_report, write_report
    text = format_report(solution, event)      # event optional: conventions, station sites
    write_report(solution, "out/report.txt", event)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bayesmeteor._version import __version__
from bayesmeteor.errors import ValidationError
from bayesmeteor.observations import frames
from bayesmeteor.observations.geoid import wgs84_to_msl
from bayesmeteor.reports.comparison import comparison_block, warnings_block
from bayesmeteor.reports.tables import (
    convergence_table,
    fmt,
    point_table,
    same_site_pairs,
    station_table,
    uncertainty_lines,
)

__all__ = ["format_report", "write_report", "summary_line", "local_radiant", "solution_values",
           "METHOD_NAMES"]

METHOD_NAMES = {
    "ip": "intersecting planes (Ceplecha 1987), first-half-average v_init",
    "los": "lines of sight (Borovicka 1990), sliding-fit v_init",
    "los-fhav": "lines of sight (Borovicka 1990), first-half-average v_init",
    "mc": "Monte Carlo (Vida et al. 2020)",
    "mpf-const": "multi-parameter fit (Gural 2012), constant velocity",
    "mpf-const-fhav": "multi-parameter fit (Gural 2012), constant velocity, FHAV v_init",
    "mpf-linear": "multi-parameter fit (Gural 2012), linear deceleration",
    "mpf-exp": "multi-parameter fit (Gural 2012), exponential deceleration",
}
"""Method name -> description printed in the report header."""


def _rule(title: str, char: str = "-") -> list[str]:
    return [title, char * len(title)]


def _deg(x, width=10, prec=5, sign=False) -> str:
    return fmt(x, f"{'+' if sign else ''}{width}.{prec}f", width)


def local_radiant(solution, event=None) -> dict:
    """Azimuth (N = 0, E = 90 deg) and zenith angle (deg) of the apparent radiant about the
    local geodetic (WGS84) vertical at the begin point, and the geocentric zenith distance
    (about the geocentric radial), all at the begin time. Uses ``event.earth`` if given,
    else evaluates the Earth orientation at ``solution.reference_utc``."""
    eo = event.earth if event is not None else frames.EarthOrientation.at(
        solution.reference_utc)
    t = float(solution.begin_time_s)
    r_itrs = eo.gcrs_to_itrs(np.asarray(solution.radiant_gcrs, dtype=float), t)
    enu = frames.enu_basis(solution.begin["lat_deg"], solution.begin["lon_deg"])
    az, alt = frames.enu_to_azalt(enu @ r_itrs)
    zg = float(np.degrees(frames.angle_between(solution.radiant_gcrs, solution.begin_gcrs_m)))
    return {"azimuth_deg": float(az), "zenith_angle_deg": 90.0 - float(alt),
            "zenith_angle_geocentric_deg": zg}


def _best_pair(solution) -> str:
    q = np.asarray(solution.convergence_angles_deg, dtype=float)
    ids = solution.station_ids
    if q.ndim != 2 or q.shape[0] < 2:
        return ""
    same = same_site_pairs(solution)
    pairs = [(i, j) for i in range(len(ids)) for j in range(i + 1, len(ids))
             if (i, j) not in same]
    if not pairs:
        return ""
    i, j = max(pairs, key=lambda p: q[p])
    return f"{ids[i]} - {ids[j]}"


def _header(sol, event) -> list[str]:
    t = sol.reference_utc.utc
    desc = METHOD_NAMES.get(sol.method, sol.method)
    lines = _rule("bayesmeteor trajectory report", "=") + [
        f"Event:              {sol.event_name or '(unnamed)'}"
        + (f"   [{event.source}]" if event is not None and event.source else ""),
        f"Method:             {sol.method} - {desc}",
        f"Reference time:     {t.isot} UTC   (JD {t.jd:.8f})",
        "Times:              s from the reference time, on the reference station's clock "
        f"({sol.reference_station})",
        "Frame:              GCRS (geocentric, non-rotating, ICRS/J2000 axes); RA/Dec J2000; "
        "heights above WGS84, MSL = EGM96",
    ]
    if event is not None:
        c = event.conventions
        lines.append("Conventions:        aberration "
                     + ("applied (astrometric directions)" if c.aberration else
                        "ignored (geometric directions)")
                     + ", refraction " + ("removed by bayesmeteor" if c.refracted else
                                          "already removed in the input"))
    g = sol.gravity or {}
    if g.get("on"):
        lines.append(f"Gravity:            drop on ({g.get('model')}, factor "
                     f"{fmt(g.get('factor'), '.2f')})")
    else:
        lines.append("Gravity:            drop off")
    lines.append(f"Written by:         bayesmeteor {__version__}")
    return lines


def _solution_block(sol, event) -> list[str]:
    lines = [""] + _rule("Solution")
    sig = sol.radiant_sigma_deg
    lines.append(f"Radiant, apparent (J2000)    RA = {_deg(sol.ra_app_deg)} deg  "
                 f"Dec = {_deg(sol.dec_app_deg, sign=True)} deg"
                 + (f"   +/- {sig:.4f} deg (formal 1-sigma)" if sig is not None else ""))
    o = sol.orbit
    if o is not None:
        lines.append(f"Radiant, geocentric (J2000)  RA = {_deg(o.ra_geo_deg)} deg  "
                     f"Dec = {_deg(o.dec_geo_deg, sign=True)} deg")
        lines.append(f"Radiant, geocentric ecliptic lambda = {_deg(o.lambda_geo_deg)} deg  "
                     f"beta = {_deg(o.beta_geo_deg, sign=True)} deg (J2000)")
    else:
        lines.append("Radiant, geocentric (J2000)  none (no orbit; see the orbit block)")
    ipra, ipdec = frames.unit_to_radec(sol.ip_radiant_gcrs)
    ip_sep = float(np.degrees(frames.angle_between(sol.ip_radiant_gcrs, sol.radiant_gcrs)))
    lines.append(f"Intersecting planes radiant  RA = {_deg(ipra)} deg  "
                 f"Dec = {_deg(ipdec, sign=True)} deg   ({ip_sep:.4f} deg from the solution)")
    lines.append("")
    vsig = sol.v_init_sigma_m_s
    vs = f" +/- {vsig / 1e3:.4f}" if vsig is not None and math.isfinite(vsig) else ""
    lines.append(f"V_g     = {fmt(sol.vg_m_s and sol.vg_m_s / 1e3, '9.4f')} km/s   "
                 "geocentric (hyperbolic excess speed w.r.t. the Earth)")
    lines.append(f"v_init  = {sol.v_init_m_s / 1e3:9.4f}{vs} km/s   ({sol.velocity_method})")
    lines.append(f"v_avg   = {fmt(sol.v_avg_m_s / 1e3, '9.4f')} km/s   v_fhav = "
                 f"{fmt(sol.v_fhav_m_s / 1e3, '.4f')} km/s   v_sliding = "
                 f"{fmt(sol.v_sliding_m_s / 1e3, '.4f')} km/s")
    if o is not None:
        lines.append(f"V_inf   = {o.v_inf_m_s / 1e3:9.4f} km/s   V_h = {o.vh_m_s / 1e3:.4f} km/s"
                     " (heliocentric)")
    lines += _preatmosphere_lines(sol)
    loc = local_radiant(sol, event)
    lines.append("")
    lines.append(f"Zenith angle  = {loc['zenith_angle_deg']:8.4f} deg (geodetic vertical at "
                 f"the begin point; geocentric {loc['zenith_angle_geocentric_deg']:.4f} deg)"
                 f"   radiant azimuth = {loc['azimuth_deg']:.4f} deg (N = 0, E = 90)")
    if o is not None:
        lines.append(f"Zc = {o.zc_deg:.4f} deg, Zg = {o.zg_deg:.4f} deg (apparent / geocentric"
                     f" radiant, zenith attraction {o.zg_deg - o.zc_deg:.4f} deg)")
    pair = _best_pair(sol)
    lines.append(f"Max convergence angle = {sol.convergence_angle_deg:.3f} deg"
                 + (f" ({pair})" if pair else ""))
    lines += [""] + _points_block(sol)
    lines += [""] + _offsets_block(sol)
    lines += [""] + _optimizer_block(sol)
    return lines


def _preatmosphere_lines(sol) -> list[str]:
    """The pre-atmosphere correction applied (or that none was)."""
    pre = (sol.extra or {}).get("preatmosphere") if isinstance(sol.extra, dict) else None
    if not pre:
        return ["Pre-atmosphere correction: off (v_init is the speed at the first detected "
                "point, V_g misses the deceleration above it; preatmosphere='auto' corrects)"]
    vg0 = pre.get("vg_uncorrected_km_s")
    return [f"Pre-atmosphere correction: v_init {pre['dv_m_s'] / 1e3:+.4f} +/- "
            f"{pre['sigma_m_s'] / 1e3:.4f} km/s (atmosphere "
            f"{pre['atmosphere']['mean_m_s'] / 1e3:+.4f}, method "
            f"{pre['shortfall']['bias_m_s'] / 1e3:+.4f}; table {pre.get('table_version')}, "
            f"system {pre['system']}, class {pre['meteoroid_class']}, {pre['variant']})",
            f"  uncorrected: v_init = {pre['v_init_uncorrected_km_s']:.4f} km/s"
            + (f", V_g = {vg0:.4f} km/s" if vg0 is not None else "")] + (
        [f"  EXTRAPOLATED: outside the table's training range in "
         f"{', '.join(pre['outside_training'])} (not calibrated for this meteor; see Warnings)"]
        if pre.get("outside_training") else
        ["  inside the table's training range (calibrated on simulated meteors)"])


def _points_block(sol) -> list[str]:
    out = [f"{'':6}{'lat deg':>10} {'lon deg':>11} {'h WGS84 km':>11} {'h MSL km':>9} "
           f"{'t s':>9} {'length km':>10}  station"]
    for name, p in (("Begin", sol.begin), ("End", sol.end)):
        msl = float(wgs84_to_msl(p["lat_deg"], p["lon_deg"], p["height_m"]))
        out.append(f"{name:<6}{_deg(p['lat_deg'])} {_deg(p['lon_deg'], 11)} "
                   f"{p['height_m'] / 1e3:11.4f} {msl / 1e3:9.4f} {p['t_s']:9.4f} "
                   f"{p['length_m'] / 1e3:10.4f}  {p.get('station', '')}")
    dur = sol.end["t_s"] - sol.begin["t_s"]
    out.append(f"Duration {dur:.3f} s, track length {(sol.end['length_m'] - sol.begin['length_m']) / 1e3:.3f} km")  # noqa: E501
    return out


def _offsets_block(sol) -> list[str]:
    out = ["Time offsets (s, added to each station's times to put it on the reference clock)"]
    w = max(len(s) for s in sol.station_ids)
    for sid in sol.station_ids:
        flags = []
        if sid == sol.reference_station:
            flags.append("reference")
        trusted = sid in ((sol.timing_info or {}).get("trusted") or ())
        if trusted:
            flags.append("trusted clock (held at 0)")
        elif sol.offsets_fixed.get(sid):
            flags.append("fixed by the user")
        if sol.offsets_on_bound.get(sid):
            window = (sol.timing_info or {}).get("window_s", sol.options.get("max_toffset"))
            flags.append(f"ON BOUND (+-{window:g} s)")
        if sol.offsets_unconstrained.get(sid):
            flags.append("unconstrained (no length overlap)")
        out.append(f"  {sid:<{w}}  {sol.time_offsets_s[sid]:+10.6f}  {', '.join(flags)}")
    out.append(f"Timing fit scatter: {fmt(sol.timing_rms_m, '.2f')} m "
               f"({fmt(sol.timing_rms_s, '.5f')} s)")
    info = sol.timing_info or {}
    if "window_s" in info:
        out.append(f"Offset search window: +-{info['window_s']:g} s of the reference"
                   + (f" (widened from +-{info['initial_window_s']:g} s)"
                      if info.get("widened") else ""))
    for warn in sol.timing_warnings:
        out.append(f"WARNING: {warn}")
    return out


def _wrap(parts: list[str], indent: str = "  ", width: int = 96) -> list[str]:
    """Join ``parts`` with "; " into lines of at most ~``width`` characters."""
    out, line = [], ""
    for p in parts:
        if line and len(indent) + len(line) + len(p) + 2 > width:
            out.append(indent + line)
            line = ""
        line = f"{line}; {p}" if line else p
    if line:
        out.append(indent + line)
    return out


def _kv(k, v) -> str:
    if isinstance(v, float):
        return f"{k} = {fmt(v, '.6g')}"
    if isinstance(v, dict):
        return f"{k} = {{" + ", ".join(f"{a}: {b}" for a, b in v.items()) + "}"
    return f"{k} = {v}"


def _optimizer_block(sol) -> list[str]:
    op = dict(sol.optimizer or {})
    order = ("loss", "cost", "rms_arcsec", "nfev", "iterations", "success", "converged",
             "message")
    parts = [_kv(k, op.pop(k)) for k in order if k in op]
    parts += [_kv(k, v) for k, v in op.items()
              if isinstance(v, (int, float, str, bool)) or v is None]
    n_pts = sum(s.n for s in sol.stations)
    return (["Optimiser"] + _wrap(parts)
            + [f"  points used {n_pts - sol.n_rejected} of {n_pts} ({sol.n_rejected} "
               "rejected as outliers)"]
            + ["Options"] + _wrap([_kv(k, v) for k, v in (sol.options or {}).items()]))


def _orbit_block(sol) -> list[str]:
    o = sol.orbit
    if o is None:
        return [""] + _rule("Orbit") + [f"No orbit: {sol.orbit_error or 'not computed'}"]
    out = [""] + _rule("Orbit (heliocentric, J2000 ecliptic and equinox)")
    out.append(f"Reference point time {o.reference_time.utc.isot} UTC, JD(TDB) {o.jd_tdb:.8f}; "
               f"ephemeris {o.ephemeris}; geocentric radiant by {o.method}")
    if not o.bound:
        out.append("Open orbit (e >= 1): a < 0, no aphelion or period")
    rows = (("Solar longitude", o.sol_lon_deg, "deg", ".6f"),
            ("a  semi-major axis", o.a_au, "AU", ".6f"),
            ("e  eccentricity", o.e, "", ".6f"),
            ("i  inclination", o.i_deg, "deg", ".6f"),
            ("q  perihelion distance", o.q_au, "AU", ".6f"),
            ("Q  aphelion distance", o.Q_au, "AU", ".6f"),
            ("omega  arg. of perihelion", o.omega_deg, "deg", ".6f"),
            ("node  ascending node", o.node_deg, "deg", ".6f"),
            ("pi  long. of perihelion", o.pi_deg, "deg", ".6f"),
            ("true anomaly", o.true_anomaly_deg, "deg", ".6f"),
            ("mean anomaly", o.mean_anomaly_deg, "deg", ".6f"),
            ("period", o.period_yr, "yr", ".6f"),
            ("Tisserand (Jupiter)", o.tisserand_jupiter, "", ".6f"),
            ("last perihelion JD(TDB)", o.perihelion_jd_tdb, "", ".5f"))
    for name, val, unit, f in rows:
        out.append(f"  {name:<27} = {fmt(val, '>14' + f, 14)} {unit}")
    return out


def solution_values(sol) -> dict:
    """The solution's own values under the names a method's ``uncertainty`` dict uses
    (``ra_app_deg``, ``vg_km_s``, orbit element keys, ``begin_height_m``, ``time_offsets_s``
    {station: s}, ...), for the ``value`` column of the uncertainty table."""
    v = {"ra_app_deg": sol.ra_app_deg, "dec_app_deg": sol.dec_app_deg,
         "v_init_km_s": sol.v_init_m_s / 1e3, "v_avg_km_s": sol.v_avg_m_s / 1e3,
         "timing_rms_s": sol.timing_rms_s, "convergence_angle_deg": sol.convergence_angle_deg,
         "time_offsets_s": dict(sol.time_offsets_s)}
    for which in ("begin", "end"):
        for k in ("lat_deg", "lon_deg", "height_m"):
            v[f"{which}_{k}"] = getattr(sol, which)[k]
    o = sol.orbit
    if o is not None:
        v.update(ra_geo_deg=o.ra_geo_deg, dec_geo_deg=o.dec_geo_deg, vg_km_s=o.vg_m_s / 1e3)
        for k in ("a_au", "e", "i_deg", "q_au", "Q_au", "omega_deg", "node_deg", "pi_deg",
                  "true_anomaly_deg", "period_yr", "tisserand_jupiter", "sol_lon_deg",
                  "lambda_geo_deg", "beta_geo_deg", "zc_deg", "zg_deg"):
            v[k] = getattr(o, k)
    return v


def _uncertainty_block(sol) -> list[str]:
    if not sol.uncertainty:
        return []
    return [""] + _rule("Uncertainties") + uncertainty_lines(sol.uncertainty,
                                                              values=solution_values(sol))


_NOTES = """Notes
-----
- Apparent radiant: direction towards the radiant of the fitted inertial line (the stations
  move with the Earth, so its rotation is included; no zenith attraction). Geocentric radiant
  and V_g: after zenith attraction (point-mass hyperbola), J2000.
- Begin: the fitted-line point of the highest first point of all stations; end: the last point
  furthest along the track. Lengths from the begin point; lag = length - (v_init t + c).
- Residual signs are model minus measured: 'along' in the direction of the meteor's apparent
  motion, 'cross' = line of sight x along; h/v: horizontal/vertical components (m) of the
  model-minus-ray-point vector perpendicular to the line of sight.
- 'used' = 0 marks points rejected as outliers (their residuals are still listed)."""


def format_report(solution, event=None, *, points: bool = True) -> str:
    """The full text report (str). ``event`` (the solved
    :class:`~bayesmeteor.observations.event.Event`) adds the direction conventions and the station
    sites; ``points=False`` leaves out the per-point table."""
    if solution is None or not hasattr(solution, "stations"):
        raise ValidationError(f"format_report needs a Solution, got {type(solution).__name__}")
    lines = _header(solution, event)
    lines += _solution_block(solution, event)
    lines += _orbit_block(solution)
    lines += _uncertainty_block(solution)
    if solution.extra.get("auto"):
        lines += [""] + _rule("Methods compared (solve: auto)") + comparison_block(solution)
    if solution.warnings:
        lines += [""] + _rule("Warnings") + warnings_block(solution)
    lines += [""] + _rule("Stations") + station_table(solution, event)
    lines += [""] + _rule("Convergence angles between station planes") + convergence_table(
        solution)
    if points:
        lines += [""] + _rule("Points") + point_table(solution)
    lines += ["", _NOTES]
    return "\n".join(line.rstrip() for line in lines) + "\n"


def write_report(solution, path, event=None, *, points: bool = True) -> Path:
    """Write :func:`format_report` to ``path`` (parent folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(format_report(solution, event, points=points))
    return path


def summary_line(solution) -> str:
    """One line: method, geocentric radiant, V_g, v_init, orbit a/e/i (or the orbit error)."""
    s = solution
    o = s.orbit
    if o is not None:
        rad = f"RA_g {o.ra_geo_deg:8.4f} Dec_g {o.dec_geo_deg:+8.4f} deg  Vg {o.vg_m_s / 1e3:7.3f}"
        orb = f"a {fmt(o.a_au, '.3f')} AU  e {o.e:.3f}  i {o.i_deg:.2f} deg"
    else:
        rad = f"RA_app {s.ra_app_deg:8.4f} Dec_app {s.dec_app_deg:+8.4f} deg  Vg    -  "
        orb = f"no orbit ({s.orbit_error})"
    warn = "  [offset on bound]" if s.any_offset_on_bound else ""
    pre = (s.extra or {}).get("preatmosphere") if isinstance(s.extra, dict) else None
    if pre:
        warn += (f"  [pre-atmosphere {pre['dv_m_s'] / 1e3:+.3f} km/s"
                 + (", EXTRAPOLATED]" if pre.get("outside_training") else "]"))
    return (f"{s.method:<14} {rad} km/s  v_init {s.v_init_m_s / 1e3:7.3f} km/s  "
            f"{orb}{warn}")
