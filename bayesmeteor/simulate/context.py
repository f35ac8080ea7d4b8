"""Per-run configuration and the records a simulated draw produces.

:class:`SimulationOptions` (the paper's defaults), :class:`Context` (a validated system, network,
shower and options, plus the cached MSIS tables), and the results of an accepted draw:
:class:`StationTrack` (the frames one station kept) and :class:`MeteorRecord`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from astropy.time import Time

from bayesmeteor.errors import ValidationError
from bayesmeteor.models.ablation import AblationSettings
from bayesmeteor.models.atmosphere import AtmosphereTable, default_atmosphere
from bayesmeteor.observations import frames
from bayesmeteor.simulate.fov import Network, network
from bayesmeteor.simulate.showers import FireballCase, Shower

__all__ = ["SimulationOptions", "StationTrack", "MeteorRecord", "Context", "STAGES", "H_TOP_M"]

STAGES = ("night", "radiant", "orbit", "faint", "overlap", "points", "duration", "final")
"""Filters in the order they are applied to each draw (rejection reasons)."""

H_TOP_M = 180e3
"""Height where the ablation model starts (m)."""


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
    reference_clock_error : bool
        The first station's clock is off too (every camera's error drawn U(-max, max) of the
        system's ``max_clock_offset_s``); the truth's ``time_offsets_s`` then put each station
        on the true clock and none need be 0. Default False (the first station is right).
    ablation_model : callable or None
        Replaces :func:`bayesmeteor.models.ablation.simulate_ablation` (same signature
        ``(params, atmosphere, settings=...) -> AblationResult``; picklable for workers), e.g.
        a :class:`bayesmeteor.models.ablation_variants.AblationVariant` (another luminous
        efficiency, the constant-sigma law, a fragmenting body) for robustness studies.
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
    reference_clock_error: bool = False
    ablation_model: object = None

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
        if self.ablation_model is not None and not callable(self.ablation_model):
            raise ValidationError("ablation_model must be None or a callable "
                                  "(params, atmosphere, settings=...) -> AblationResult")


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
        self.settings = AblationSettings(dt=options.ablation_dt_s, h_init=H_TOP_M)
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
