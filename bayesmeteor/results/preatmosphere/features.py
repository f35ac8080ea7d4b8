"""What the pre-atmosphere correction is conditioned on: the features of one meteor, measured
the same way from a solution (at application) and from the simulator's truth (in training).

Features (:class:`Features`; SI units):

* ``v_m_s``: the speed at the begin point (a solution's ``v_init_m_s``; in training the true
  speed at the first detected point);
* ``zenith_deg``: zenith distance of the apparent radiant about the geocentric vertical of the
  begin point (the simulator's ``zenith_angle_deg``);
* ``begin_height_m``: height of the begin point above the WGS84 ellipsoid;
* ``peak_abs_mag``: the brightest observed point of any station, as an absolute magnitude
  (``mag - 5 log10(range / 100 km)``), or None when the event has no magnitudes;
* ``v_fhav_m_s``, ``v_avg_m_s``: a solution's first-half-average and average speeds (only from a
  solution; a measure of the deceleration *seen* along the track, used by the method terms).

The regression terms (:data:`TERMS`) are named functions of a :class:`Features` row; a table
entry lists the terms it uses, so the JSON table says exactly what it multiplies.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.observations import frames

__all__ = ["Features", "TERMS", "design", "solution_features", "truth_features",
           "peak_absolute_magnitude", "V_REF_M_S", "H_REF_M"]

V_REF_M_S = 30e3
"""Reference speed of the ``ln_v`` term (m/s)."""

H_REF_M = 100e3
"""Reference height of the ``h_b`` term (m); the term is in units of 10 km."""


@dataclass(frozen=True)
class Features:
    """One meteor's features (module docstring). Speeds m/s, angles deg, heights m."""

    v_m_s: float
    zenith_deg: float
    begin_height_m: float
    peak_abs_mag: float | None = None
    v_fhav_m_s: float | None = None
    v_avg_m_s: float | None = None

    def __post_init__(self):
        for name in ("v_m_s", "zenith_deg", "begin_height_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v)):
                raise ValidationError(f"pre-atmosphere feature {name} = {v!r} must be finite")
        if not self.v_m_s > 0:
            raise ValidationError(f"pre-atmosphere feature v_m_s = {self.v_m_s} m/s must be > 0")
        if not 0.0 <= self.zenith_deg < 90.0:
            raise ValidationError(f"pre-atmosphere feature zenith_deg = {self.zenith_deg} deg "
                                  "must be in [0, 90): the radiant is below the horizon")

    def to_dict(self) -> dict:
        return {k: (None if v is None else float(v)) for k, v in asdict(self).items()}


def _need(f: Features, name: str) -> float:
    v = getattr(f, name)
    if v is None or not math.isfinite(v):
        raise ValidationError(f"pre-atmosphere term needs the feature {name!r}, which this "
                              "meteor does not have")
    return float(v)


# Each term maps a Features row (and, for the method terms, the atmospheric prediction in m/s)
# to one regressor. Names are stored in the JSON table.
TERMS = {
    "1": lambda f, ctx: 1.0,
    "ln_v": lambda f, ctx: math.log(f.v_m_s / V_REF_M_S),
    "ln_v2": lambda f, ctx: math.log(f.v_m_s / V_REF_M_S) ** 2,
    "ln_cos_z": lambda f, ctx: math.log(math.cos(math.radians(f.zenith_deg))),
    "h_b": lambda f, ctx: (f.begin_height_m - H_REF_M) / 1e4,
    "h_b2": lambda f, ctx: ((f.begin_height_m - H_REF_M) / 1e4) ** 2,
    "m_peak": lambda f, ctx: _need(f, "peak_abs_mag"),
    "m_peak2": lambda f, ctx: _need(f, "peak_abs_mag") ** 2,
    # method terms (m/s in units of 100 m/s)
    "dv_atm": lambda f, ctx: ctx["dv_atm_m_s"] / 100.0,
    "decel": lambda f, ctx: (_need(f, "v_fhav_m_s") - _need(f, "v_avg_m_s")) / 100.0,
}
"""Regression terms by name (module docstring): ``1``, ``ln_v`` = ln(v / 30 km/s), ``ln_v2``
its square, ``ln_cos_z``, ``h_b`` = (h_b - 100 km) / 10 km, ``h_b2`` its square, ``m_peak``
(absolute magnitude) and ``m_peak2`` its square;
method terms ``dv_atm`` (the atmospheric prediction, per 100 m/s) and ``decel``
(v_fhav - v_avg, per 100 m/s)."""


def design(features: Features, terms, context: dict | None = None) -> np.ndarray:
    """The regressor row of ``features`` for the named ``terms`` (ValidationError for an
    unknown term or a missing feature)."""
    ctx = context or {}
    row = []
    for t in terms:
        if t not in TERMS:
            raise ValidationError(f"unknown pre-atmosphere term {t!r}; known: {sorted(TERMS)}")
        row.append(TERMS[t](features, ctx))
    return np.array(row, dtype=float)


def peak_absolute_magnitude(event, ranges_m) -> float | None:
    """Brightest absolute magnitude ``mag - 5 log10(range / 100 km)`` over the points of every
    station of ``event`` that has magnitudes; ``ranges_m`` is one array of station-to-meteor
    distances (m) per station, in the event's station order. None if no station has a finite
    magnitude at a finite, positive range."""
    best = math.inf
    for st, rng in zip(event.stations, ranges_m):
        if st.mag is None or rng is None:
            continue
        m, r = np.asarray(st.mag, float), np.asarray(rng, float)
        if m.shape != r.shape:
            raise ValidationError(f"station {st.id!r}: {m.size} magnitudes but {r.size} ranges")
        ok = np.isfinite(m) & np.isfinite(r) & (r > 0)
        if ok.any():
            best = min(best, float(np.min(m[ok] - 5.0 * np.log10(r[ok] / 1e5))))
    return best if math.isfinite(best) else None


def _zenith_deg(radiant_gcrs, point_gcrs) -> float:
    return float(np.degrees(frames.angle_between(np.asarray(radiant_gcrs, float),
                                                 np.asarray(point_gcrs, float))))


def solution_features(solution, event=None) -> Features:
    """Features of a :class:`~bayesmeteor.results.solution.Solution` (``event``, the solved
    Event, gives the magnitudes; without it ``peak_abs_mag`` is None). Ranges are the
    solution's station-to-model-point distances."""
    mag = None
    if event is not None:
        ids = [s.id for s in event.stations]
        by_id = {s.id: s.range_m for s in solution.stations}
        if set(ids) != set(by_id):
            raise ValidationError(f"event {getattr(event, 'name', '')!r} has stations {ids} but "
                                  f"the solution has {sorted(by_id)}: pass the solved event")
        mag = peak_absolute_magnitude(event, [by_id[i] for i in ids])

    def fin(x):
        return float(x) if x is not None and math.isfinite(x) else None

    return Features(v_m_s=float(solution.v_init_m_s),
                    zenith_deg=_zenith_deg(solution.radiant_gcrs, solution.begin_gcrs_m),
                    begin_height_m=float(solution.begin["height_m"]), peak_abs_mag=mag,
                    v_fhav_m_s=fin(solution.v_fhav_m_s), v_avg_m_s=fin(solution.v_avg_m_s))


def truth_features(event) -> Features:
    """Features of a simulated event from its ``truth`` block: the true speed at the first
    detected point, the true zenith distance and begin height, and the observed magnitudes at
    the ranges to the true (straight) line through the reference point along the apparent
    radiant."""
    tr = getattr(event, "truth", None)
    if not tr:
        raise ValidationError(f"event {getattr(event, 'name', '')!r} has no truth block")
    P = np.asarray(tr["reference_point"]["gcrs_m"], float)
    R = frames.radec_to_unit(tr["radiant_apparent"]["ra_deg"], tr["radiant_apparent"]["dec_deg"])
    ranges = []
    for j in range(len(event.stations)):
        g = event.geometry(j)
        w = g.position - P
        b = g.los @ R
        d = np.einsum("ij,ij->i", g.los, w)
        # ray parameter of the point of the ray closest to the line P + t R
        ranges.append((b * (w @ R) - d) / np.maximum(1.0 - b * b, 1e-12))
    return Features(v_m_s=float(tr["v_init_km_s"]) * 1e3, zenith_deg=float(tr["zenith_angle_deg"]),
                    begin_height_m=float(tr["begin_point"]["height_m"]),
                    peak_abs_mag=peak_absolute_magnitude(event, ranges))
