"""The result of a trajectory solver: :class:`Solution` (event-level) and
:class:`StationResult` (per-station, per-point arrays for reports and plots).

Frames and units: positions GCRS (m), directions GCRS unit vectors, RA/Dec in J2000 (ICRS/GCRS)
axes (deg), speeds m/s (``*_km_s`` keys of :meth:`Solution.to_dict` in km/s), times in s from the
event's reference instant on the reference station's clock ("corrected" times), heights above
the WGS84 ellipsoid (m). ``radiant_apparent`` is the direction towards the radiant of the fitted
inertial line (stations moving with the Earth, so the Earth's rotation is in it; no zenith
attraction). Geocentric quantities come from the orbit (:mod:`bayesmeteor.results.orbit`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from astropy.time import Time

from bayesmeteor.jsonable import to_jsonable as _jsonable

__all__ = ["Solution", "StationResult"]

_ORBIT_KEYS = ("a_au", "e", "i_deg", "q_au", "Q_au", "omega_deg", "node_deg", "pi_deg",
               "true_anomaly_deg", "period_yr", "tisserand_jupiter", "sol_lon_deg",
               "lambda_geo_deg", "beta_geo_deg", "zc_deg", "zg_deg")


@dataclass(eq=False)
class StationResult:
    """One station's share of a solution. Arrays have one entry per measured point (rejected
    points included, marked by ``used``).

    Attributes
    ----------
    id : str
    offset_s : float
        Correction added to the station's times (s); ``offset_fixed`` if given by the user,
        ``offset_on_bound`` if the estimate ended on the ``max_toffset`` bound, ``reference``
        for the reference station.
    t_s, t_corr_s : ndarray
        Times on the station clock, and corrected (s from the reference instant).
    used : ndarray bool
        False for points rejected as outliers.
    model_gcrs_m, observed_gcrs_m : ndarray (n, 3)
        Model point on the (gravity-bent) line and closest point on the measured ray (m).
    range_m : ndarray
        Station to model point distance (m).
    residual_arcsec : ndarray
        Angle between the measured line of sight and the direction to the model point.
    residual_along_arcsec, residual_cross_arcsec : ndarray
        Signed components of the model-minus-measured direction along the meteor's apparent
        motion and perpendicular to it (cross = line of sight x along).
    residual_m, residual_h_m, residual_v_m : ndarray
        Distance between model and observed points (m), and the components of
        (model - observed) on the horizontal and vertical directions perpendicular to the ray.
    length_m, lag_m : ndarray
        Length from the begin point along the track, and lag behind ``v_init`` (m).
    velocity_m_s : ndarray
        Point-to-point speed over used points (NaN where undefined).
    lat_deg, lon_deg, height_m : ndarray
        WGS84 position of the model points.
    incidence_deg : float
        Angle between the radiant and the station's mean line of sight.
    weight : float
        Relative station weight used in the fit (1 unless ``station_weights`` asked).
    rms_arcsec, rms_m : float
        RMS residuals over used points.
    begin, end : dict
        First and last used point: ``lat_deg``, ``lon_deg``, ``height_m``, ``t_s``, ``length_m``.
    """

    id: str
    offset_s: float
    offset_fixed: bool
    offset_on_bound: bool
    reference: bool
    t_s: np.ndarray
    t_corr_s: np.ndarray
    used: np.ndarray
    model_gcrs_m: np.ndarray
    observed_gcrs_m: np.ndarray
    range_m: np.ndarray
    residual_arcsec: np.ndarray
    residual_along_arcsec: np.ndarray
    residual_cross_arcsec: np.ndarray
    residual_m: np.ndarray
    residual_h_m: np.ndarray
    residual_v_m: np.ndarray
    length_m: np.ndarray
    lag_m: np.ndarray
    velocity_m_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    height_m: np.ndarray
    incidence_deg: float
    weight: float
    rms_arcsec: float
    rms_m: float
    begin: dict
    end: dict

    @property
    def n(self) -> int:
        return int(self.t_s.size)

    @property
    def n_used(self) -> int:
        return int(self.used.sum())

    def summary_dict(self) -> dict:
        return {"offset_s": self.offset_s, "offset_fixed": self.offset_fixed,
                "offset_on_bound": self.offset_on_bound, "reference": self.reference,
                "n_points": self.n, "n_used": self.n_used, "rms_arcsec": self.rms_arcsec,
                "rms_m": self.rms_m, "incidence_deg": self.incidence_deg,
                "weight": self.weight, "begin": self.begin, "end": self.end}

    def points_dict(self) -> dict:
        keys = ("t_s", "t_corr_s", "used", "range_m", "residual_arcsec",
                "residual_along_arcsec", "residual_cross_arcsec", "residual_m",
                "residual_h_m", "residual_v_m", "length_m", "lag_m", "velocity_m_s",
                "lat_deg", "lon_deg", "height_m")
        return {k: _jsonable(getattr(self, k)) for k in keys}


@dataclass(eq=False)
class Solution:
    """A solved trajectory (module docstring for frames and units).

    Attributes
    ----------
    method : str
        Solver name as given to :func:`bayesmeteor.solve`.
    event_name : str
    reference_utc : astropy Time
    begin_gcrs_m : ndarray (3,)
        Begin point: the model point of the highest first point of all stations.
    begin_time_s : float
        Its corrected time (s from the reference instant).
    radiant_gcrs : ndarray (3,)
        Unit vector towards the apparent radiant (fitted inertial line), GCRS.
    ra_app_deg, dec_app_deg : float
        ``radiant_gcrs`` as J2000 RA/Dec.
    v_init_m_s : float
        Initial speed by the method's rule (sliding fit for "los", FHAV for "ip"/"los-fhav").
    v_init_sigma_m_s : float
        Its standard error where the method gives one (sliding fit), else NaN.
    v_avg_m_s, v_fhav_m_s, v_sliding_m_s : float
        Average speed, first-half average, and sliding-fit speed (all methods report all).
    velocity_method : str
        "sliding" or "fhav".
    time_offsets_s, offsets_on_bound, offsets_fixed : dict station -> value
    reference_station : str
    timing_rms_m, timing_rms_s : float
        Scatter of the stations' lengths about the shared length curve.
    stations : list of StationResult
    begin, end : dict
        Overall begin (``begin_gcrs_m``) and end (the last point furthest along the track):
        ``lat_deg``, ``lon_deg``, ``height_m``, ``t_s``, ``length_m``, ``station``.
    convergence_angle_deg : float
        Largest convergence angle between station planes.
    convergence_angles_deg : ndarray (M, M)
    ip_radiant_gcrs : ndarray (3,)
        The intersecting-planes radiant (also for LoS, where it is the seed).
    radiant_covariance : ndarray (3, 3) or None
        Formal covariance of ``radiant_gcrs`` (rad^2) from the LoS fit, scaled by the residual
        variance (conditional on the clock offsets); None for IP.
    optimizer : dict
        ``cost``, ``nfev``, ``success``, ``message``, ``iterations`` (pipeline passes).
    gravity : dict
        ``on``, ``factor``, ``model``, ``t0_s``, ``r0_m``, ``vz_m_s``.
    n_rejected : int
        Points rejected as outliers.
    options : dict
        The options the solver ran with.
    orbit : bayesmeteor.results.orbit.Orbit or None
    orbit_error : str or None
        Why there is no orbit (no escape speed, orbit module unavailable, not asked).
    uncertainty : dict or None
        Method-specific uncertainties (e.g. Monte Carlo spreads), JSON-serialisable.
    offsets_unconstrained : dict station -> bool
        Estimated offsets of stations whose lengths overlap no other station's (placed only by
        the extrapolated length curve; see :class:`~bayesmeteor.solvers.timing.TimingResult`).
    warnings : list of str
        What is implausible or fragile about this answer (besides :attr:`timing_warnings`):
        filled by the method and by :func:`bayesmeteor.results.plausibility.check_solution`.
    timing_info : dict
        The clock-offset search: ``window_s`` (the final window, s from the reference),
        ``initial_window_s`` (``max_toffset``), ``widened`` (True when an offset needed a wider
        window than asked: a warning in :attr:`timing_warnings`), ``trusted`` (ids of trusted
        clocks held at 0).
    sites : dict station -> int
        Site number of each station (cameras within ``SAME_SITE_M`` share one; a pair of one
        site gives no parallax and no convergence angle).
    extra : dict
        Anything else a method wants to keep (not serialised unless JSON-friendly).
    """

    method: str
    event_name: str
    reference_utc: Time
    begin_gcrs_m: np.ndarray
    begin_time_s: float
    radiant_gcrs: np.ndarray
    ra_app_deg: float
    dec_app_deg: float
    v_init_m_s: float
    v_init_sigma_m_s: float
    v_avg_m_s: float
    v_fhav_m_s: float
    v_sliding_m_s: float
    velocity_method: str
    time_offsets_s: dict
    offsets_on_bound: dict
    offsets_fixed: dict
    reference_station: str
    timing_rms_m: float
    timing_rms_s: float
    stations: list
    begin: dict
    end: dict
    convergence_angle_deg: float
    convergence_angles_deg: np.ndarray
    ip_radiant_gcrs: np.ndarray
    radiant_covariance: np.ndarray | None
    optimizer: dict
    gravity: dict
    n_rejected: int
    options: dict
    orbit: Any = None
    orbit_error: str | None = None
    uncertainty: dict | None = None
    offsets_unconstrained: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    timing_info: dict = field(default_factory=dict)
    sites: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    # -- convenience
    @property
    def station_ids(self) -> list[str]:
        return [s.id for s in self.stations]

    def station(self, sid: str) -> StationResult:
        for s in self.stations:
            if s.id == sid:
                return s
        raise KeyError(sid)

    @property
    def vg_m_s(self) -> float | None:
        return None if self.orbit is None else float(self.orbit.vg_m_s)

    @property
    def radiant_sigma_deg(self) -> float | None:
        """Formal 1-sigma radius of the apparent radiant (deg, RMS over the two tangent axes)."""
        if self.radiant_covariance is None:
            return None
        return float(np.degrees(np.sqrt(0.5 * np.trace(self.radiant_covariance))))

    @property
    def any_offset_on_bound(self) -> bool:
        return any(self.offsets_on_bound.values())

    @property
    def timing_warnings(self) -> list[str]:
        """Human-readable warnings about the clock offsets (empty when all is well)."""
        info = self.timing_info or {}
        window = info.get("window_s", self.options.get("max_toffset"))
        out = []
        if info.get("widened"):
            far = [k for k, v in self.time_offsets_s.items()
                   if abs(v) > info["initial_window_s"] and not self.offsets_fixed.get(k)]
            which = ", ".join(f"{k!r} {self.time_offsets_s[k]:+.3f} s" for k in far)
            out.append(f"clock-offset search widened from +-{info['initial_window_s']:g} s to "
                       f"+-{window:g} s of the reference {self.reference_station!r}"
                       + (f": {which}" if which else "")
                       + "; check these clocks (max_toffset sets the window)")
        out += [f"station {k!r}: offset {self.time_offsets_s[k]:+.3f} s ended on the search "
                f"bound (+-{window:g} s); the true offset may lie beyond it: raise "
                "max_toffset_auto or give it with fixed_offsets"
                for k, v in self.offsets_on_bound.items() if v]
        out += [f"station {k!r}: its lengths overlap no other station's; the offset "
                f"{self.time_offsets_s[k]:+.3f} s rests on the extrapolated length curve"
                for k, v in self.offsets_unconstrained.items() if v]
        return out

    def __repr__(self) -> str:
        return (f"Solution({self.method!r}, {self.event_name!r}: radiant RA {self.ra_app_deg:.4f} "
                f"Dec {self.dec_app_deg:.4f} deg (apparent), v_init "
                f"{self.v_init_m_s / 1e3:.3f} km/s)")

    # -- serialisation
    def to_dict(self, points: bool = False) -> dict:
        """JSON-friendly summary with the keys of issue 3 (and more); ``points=True`` adds the
        per-point arrays of every station."""
        orbit = None
        geo = None
        if self.orbit is not None:
            o = self.orbit
            orbit = {k: _num(getattr(o, k, None)) for k in _ORBIT_KEYS}
            orbit["bound"] = bool(o.bound)
            orbit["ephemeris"] = getattr(o, "ephemeris", None)
            geo = {"ra_deg": float(o.ra_geo_deg), "dec_deg": float(o.dec_geo_deg)}
        out = {
            "method": self.method,
            "event": self.event_name,
            "reference_utc": self.reference_utc.utc.isot,
            "radiant_apparent": {"ra_deg": self.ra_app_deg, "dec_deg": self.dec_app_deg,
                                 "sigma_deg": self.radiant_sigma_deg,
                                 "gcrs": _jsonable(self.radiant_gcrs)},
            "radiant_geocentric": geo,
            "vg_km_s": None if self.orbit is None else float(self.orbit.vg_m_s) / 1e3,
            "v_init_km_s": self.v_init_m_s / 1e3,
            "v_init_sigma_km_s": _num(self.v_init_sigma_m_s / 1e3),
            "v_avg_km_s": _num(self.v_avg_m_s / 1e3),
            "v_fhav_km_s": _num(self.v_fhav_m_s / 1e3),
            "v_sliding_km_s": _num(self.v_sliding_m_s / 1e3),
            "velocity_method": self.velocity_method,
            "uncertainty": self.uncertainty,
            "orbit": orbit,
            "orbit_error": self.orbit_error,
            "convergence_angle_deg": self.convergence_angle_deg,
            "time_offsets_s": dict(self.time_offsets_s),
            "time_offsets_on_bound": dict(self.offsets_on_bound),
            "time_offsets_fixed": dict(self.offsets_fixed),
            "time_offsets_unconstrained": dict(self.offsets_unconstrained),
            "timing": _jsonable(self.timing_info),
            "sites": dict(self.sites),
            "timing_warnings": self.timing_warnings,
            "warnings": list(self.warnings),
            "reference_station": self.reference_station,
            "timing_rms_s": _num(self.timing_rms_s),
            "begin": _jsonable(self.begin),
            "end": _jsonable(self.end),
            "begin_gcrs_m": _jsonable(self.begin_gcrs_m),
            "begin_time_s": self.begin_time_s,
            "ip_radiant_gcrs": _jsonable(self.ip_radiant_gcrs),
            "n_rejected": self.n_rejected,
            "optimizer": _jsonable(self.optimizer),
            "gravity": _jsonable(self.gravity),
            "options": _jsonable(self.options),
            "stations": {s.id: _jsonable(s.summary_dict()) for s in self.stations},
        }
        if "auto" in self.extra:
            out["auto"] = _jsonable(self.extra["auto"])
        pre = self.extra.get("preatmosphere") if isinstance(self.extra, dict) else None
        out["preatmosphere"] = None if pre is None else _jsonable(
            {k: v for k, v in pre.items() if k not in ("uncorrected", "correction")})
        if points:
            for s in self.stations:
                out["stations"][s.id]["points"] = s.points_dict()
        return out

    def to_json(self, path: str | Path | None = None, points: bool = False,
                indent: int = 2) -> str:
        """The :meth:`to_dict` as JSON text, also written to ``path`` if given."""
        text = json.dumps(self.to_dict(points=points), indent=indent)
        if path is not None:
            Path(path).write_text(text + "\n")
        return text


def _num(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


