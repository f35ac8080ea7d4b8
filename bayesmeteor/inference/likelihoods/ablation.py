"""Physical ablation likelihood ``"ablation"``: every line of sight (and, where given, the
stations' photometry) against a single body that enters the atmosphere at ``h_top`` (180 km)
and decelerates and ablates by the equations of :mod:`bayesmeteor.models.ablation` in the
atmosphere of the event's place and time.

Why: every kinematic model measures the speed at the first detected point, and a faint meteor
has already lost 0.1-0.3 km/s to drag above it. The deceleration observed on the track fixes the
body's drag per unit air density (``a_d = B rho_a v^2``); above the first point the drag falls
with the air density, so the speed lost there is ``~ a_first H / (v cos z)`` and follows from the
data, the atmosphere and the body's mass history above the first point, with their uncertainty.

Model (:mod:`.ablation_kernel`, :func:`bayesmeteor.models.single_body.integrate_line`): the body
is at ``P`` with speed ``v_mid`` at the anchor time ``t_a`` (the middle of the observed span),
moving along ``-R``; the line equations (drag ``B mu^(-1/3) rho_a v^2`` with ``B = Gamma A
rho_m^(-2/3) m^(-1/3)``, ablation ``d ln m / dt = -sigma_eff v a_d`` with the constant
coefficient sigma switched on smoothly where the air density passes its value at the onset
height ``h_onset``, along-track two-body gravity) are integrated with adaptive Dormand-Prince
steps backward to ``h_top`` and forward over the track; the positions get the MPF kernel's
cross-track gravity drop; residuals are the MPF likelihood's two angles per ray (clock offsets
and Earth rotation included). Model magnitudes: ``-2.5 log10(tau (|dm/dt| v^2/2 + m v a_d) /
P0m) + 5 log10(range / 100 km)`` (apparent; ``magnitudes="absolute"`` drops the range term).

Photometry (``magnitude_noise``): ``"energy"`` (default) compares, per station, the light summed
over its frames (``E = sum_k w_k 10^(-0.4 m_k)``, trapezoid weights in time) with the model's:
``ln(E_obs / E_mod) = d + c_j``, a model error ``d ~ N(0, energy_sigma^2)`` common to the
stations (0.3, ~0.33 mag) and a calibration error ``c_j ~ N(0, energy_station_sigma^2)`` per
station (0.2). The magnitudes so fix ``tau m`` (the photometric mass), which with the density
and shape priors bounds ``B`` where the track barely resolves the deceleration, but not the
shape of the light curve: a single body's light-curve shape (its onset, its end) is the part of
the model that real and simulated meteoroids follow least (heating, fragmentation, erosion),
and fitted frame by frame it pins the ablation onset and the mass history at the wrong place
(exact simulated magnitudes moved ``v_inf`` by up to 7 m/s in tests). ``"white"`` fits every
magnitude with a noise scale per station (``sigma_<station>`` style parameters
``sigma_mag_<station>``). Without magnitudes the model runs on the angles alone (``ln_tau`` is
then not a parameter and the mass enters only through ``B``). A station's photometry is
ignored, with a warning, when its values leave +-:data:`MAG_LIMIT` mag or when its summed light
disagrees with the other stations' by more than 5 mag at the start
(:func:`.ablation_start.inconsistent_mag_stations`).

Parameters (``param_names``)
----------------------------
``xi, eta`` (rad), ``x, y, z`` (m)
    Radiant (tangent plane of the MPF radiant at ``t_a``) and position at ``t_a``, as
    :mod:`.kinematic`.
``v_mid`` (m/s)
    Speed at ``t_a``. ``v_inf`` (the speed at ``h_top``) is derived: the posterior is close to
    Gaussian in ``v_mid`` and the deceleration, not in ``v_inf``.
``ln_m``, ``ln_rho``, ``ln_gamma_a``, ``ln_sigma_ref``, ``h_onset``, ``ln_tau`` (magnitudes)
    Mass at ``t_a`` (log kg), bulk density (log kg/m^3), drag coefficient times shape factor
    (Gamma A, log), the effective ablation coefficient at the reference height
    ``h_sigma_ref`` (log s^2/m^2: ``sigma / (1 + (rho_on / rho_ref)^2)``, what the track
    measures; the height, in the metadata as ``sigma_reference_height_m``, is where its Laplace
    variance is smallest, usually in the lower half of the track, so that it is uncorrelated
    with the onset: sampling ``sigma``, or the coefficient at the middle of the track, leaves a
    curved ridge with the onset and autocorrelation times of 200-600 steps on CAMO
    Draconids instead of ~60), onset height of ablation (m) and
    luminous efficiency (log). The onset
    (:mod:`bayesmeteor.models.single_body`) is needed because a body heats before it ablates:
    the classical constant sigma from the top makes it lose mass in proportion to its
    deceleration above the first point (40 % for a CAMO Draconid), which lowers the drag there
    and so the speed lost (by ~13 %, 10 m/s). The angles fix ``B``, ``sigma_ref`` and weakly
    ``h_onset``, the magnitudes ``tau m``; the rest follows from the priors (a flat, linear
    direction in these logs).
``dt_<station>`` (s), ``sigma_<station>`` (rad)
    Clock corrections of the stations the MPF solution freed; angular noise scales.

Default priors (:meth:`AblationModel.default_priors`; override with ``priors=``): isotropic
radiant; ``x, y, z`` uniform within +-100 km; ``v_mid`` uniform 1-73 km/s, with the support
``v_inf`` in [escape speed at ``h_top``, 73 km/s] (``v_bounds`` on ``v_inf``); ``ln_m`` uniform
on [ln 1e-10, ln 1e4] (log-uniform mass); ``ln_rho`` uniform on [ln 100, ln 8000] (cometary to
iron); ``ln_gamma_a`` normal, median 1.21 (a sphere with Gamma = 1, WMPL's), sigma 0.35;
uniform in ``ln sigma`` on [ln 1e-9, ln 1e-6] (0.001-1 s^2/km^2; the support of the derived
``sigma`` with a flat prior on ``ln_sigma_ref``, the Jacobian being 1); ``h_onset`` normal
around the height of the first detected point (``onset_m``, default the point solution's
begin height), sigma ``onset_sd_m`` = 5 km (about a scale height), truncated to [60, 200] km:
faint meteors become visible when they start to ablate (the heat-balance model puts the onset
within a few km of the first detection of CAMO and moderate-FOV meteors, and the drag-work
light makes brighter bodies visible a little before it); ``ln_tau`` normal, median 0.7 %
(WMPL's and Campbell-Brown & Koschny's value), sigma 1.0 (a factor 2.7: published luminous
efficiencies of faint meteors range over ~0.1-5 %); clock corrections uniform within
+-``max_toffset``; angular noise scales log-normal around their nominal (as every ray model);
with ``magnitude_noise="white"`` magnitude noise scales log-normal around ``sigma_mag``
(0.2 mag), ``sigma_mag_log`` 1.0.

Derived (every draw): the names of :data:`~.base.DERIVED_NAMES`, computed at the begin point
(the first used frame of the MPF begin station) from the modelled position and velocity
direction there, the geocentric speed from energy conservation ``V_g^2 = v_inf^2 - 2 GM /
r_top``; ``v_init`` is the modelled speed at the begin point. Also ``v_inf`` (km/s, at
``h_top``), ``m0`` (kg, at ``h_top``), ``rho`` (kg/m^3), ``sigma`` (s^2/km^2), ``lum_eff``
(with magnitudes) and ``dv_before_first_point`` (km/s: the two-body speed at the begin point
minus the modelled one, i.e. the drag loss above it).

Where the single body fails: fragmentation and erosion (most CAMO meteors) make the
deceleration grow faster than the air density; the fit then compromises and the extrapolation
above the first point may be biased (benchmarks/bench_ablation_likelihood.py measures it on a
fragmenting body). The drag above ``h_top`` is neglected (< 1 m/s for ``B`` < 1 m^2/kg).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.likelihoods import ablation_kernel as K
from bayesmeteor.inference.likelihoods import ablation_priors as P
from bayesmeteor.inference.likelihoods.ablation_pointwise import ablation_pointwise_packed_many
from bayesmeteor.inference.likelihoods.ablation_start import (
    inconsistent_mag_stations,
    start_point,
)
from bayesmeteor.inference.likelihoods.base import LOS_2D, POINTWISE_VAR
from bayesmeteor.inference.likelihoods.derived import geometry_warnings, orbit_quantities
from bayesmeteor.inference.likelihoods.geometric import (
    RadiantPrior,
    RayModel,
)
from bayesmeteor.inference.likelihoods.kinematic import MPF_POINT_DEFAULTS, V_MIN_DECELERATED_M_S
from bayesmeteor.inference.priors import (
    V_MAX_HELIO_M_S,
    LogNormal,
    Normal,
    PriorSet,
    TruncatedNormal,
    Uniform,
    tangent_basis,
)
from bayesmeteor.models.atmosphere import table_log_density
from bayesmeteor.models.single_body import LINE_ATOL

__all__ = ["AblationModel", "H_TOP_M", "DEFAULT_P0M_W", "ABLATION_DERIVED_UNITS",
           "event_atmosphere", "height_sphere"]

H_TOP_M = 180.0e3
"""Height [m] at which ``v_inf`` is defined (the simulator's and WMPL's start height)."""
DEFAULT_P0M_W = 840.0
"""Power of a zero-magnitude meteor [W] when neither the option nor the station gives one
(WMPL's MetSim default)."""
_V_MIN_ODE = 1000.0
MAG_LIMIT = 30.0
"""Magnitudes beyond +-MAG_LIMIT make a station's photometry be ignored (with a warning)."""
SAMPLING_ATOL_FACTOR = 100.0
"""Factor on LINE_ATOL: the smallest tolerances of the sampled likelihood
(:meth:`AblationModel.sampling_atol`)."""
FINE_MAX_STEPS = 450
"""Step budget per pass of the fine integration (start fit, Fisher information): a fast all-sky
Perseid that loses half its mass needs ~140 steps per pass at 1e-6 m, close to the former 250
(the step table of 2 x 450 rows still fits under the allocator's 128 KB mmap threshold)."""
NOISE_ATOL_FRACTION = 1e-3
"""Length tolerance of the sampled likelihood's integration relative to the smallest station
noise in metres (:meth:`AblationModel.sampling_atol`)."""
_PHYS = ("v_mid", "ln_m", "ln_rho", "ln_gamma_a", "ln_sigma_ref", "h_onset")
_PHYS_UNITS = ("m/s", "log(kg)", "log(kg/m^3)", "log(1)", "log(s^2/m^2)", "m")

ABLATION_DERIVED_UNITS = {
    "ra_g": "deg", "dec_g": "deg", "vg": "km/s", "v_init": "km/s", "ra_app": "deg",
    "dec_app": "deg", "a": "AU", "e": "1", "i": "deg", "q": "AU", "omega": "deg",
    "node": "deg", "v_inf": "km/s", "m0": "kg", "rho": "kg/m^3", "sigma": "s^2/km^2",
    "lum_eff": "1", "dv_before_first_point": "km/s"}
"""Units of the ablation model's derived variables."""


@functools.lru_cache(maxsize=16)
def _msis_table(minute_iso: str, lat: float, lon: float):
    from bayesmeteor.models.atmosphere import AtmosphereTable

    return AtmosphereTable.from_msis(minute_iso, lat, lon, h_min=20e3, h_max=260e3, dh=200.0)


def event_atmosphere(spec, when, lat_deg: float, lon_deg: float):
    """The air-density table of ``spec``: ``"msis"`` (NRLMSISE-00 at the place and the minute
    of ``when``, 20-260 km every 200 m; cached), ``"polynomial"`` (WMPL's fit) or an
    :class:`~bayesmeteor.models.atmosphere.AtmosphereTable`."""
    from bayesmeteor.models.atmosphere import AtmosphereTable, default_atmosphere

    if isinstance(spec, AtmosphereTable):
        return spec
    if spec == "polynomial":
        return default_atmosphere()
    if spec == "msis":
        iso = when.utc.strftime("%Y-%m-%dT%H:%M:00")
        return _msis_table(iso, round(float(lat_deg), 2), round(float(lon_deg), 2))
    raise ValidationError(f"atmosphere = {spec!r}: use 'msis', 'polynomial' or an "
                          "AtmosphereTable")


def height_sphere(event, X_gcrs, t_s):
    """Centre (GCRS, m) and radius N (m) of the sphere the likelihood measures heights from:
    centred on the polar axis where the ellipsoid normal through ``X_gcrs`` (at time ``t_s``)
    meets it, radius the prime-vertical radius of curvature at that latitude; the point's
    distance from the centre minus N is its geodetic height."""
    from bayesmeteor.observations import frames

    eo = event.earth
    lat, _, _ = frames.itrs_to_geodetic(eo.gcrs_to_itrs(np.asarray(X_gcrs, float), t_s))
    phi = math.radians(float(lat))
    e2 = frames.WGS84_F * (2.0 - frames.WGS84_F)
    N = frames.WGS84_A / math.sqrt(1.0 - e2 * math.sin(phi) ** 2)
    centre = eo.itrs_to_gcrs(np.array([0.0, 0.0, -e2 * N * math.sin(phi)]), t_s)
    return np.asarray(centre, float), float(N)


class AblationModel(RayModel):
    """The physical ablation likelihood (module docstring).

    Parameters
    ----------
    event : bayesmeteor.Event
    point : Solution, optional
        The classical ``mpf-linear`` solution (computed if not given, with ``solver_options``
        and :data:`~.kinematic.MPF_POINT_DEFAULTS`): rays, outlier mask, clock offsets, the
        starting trajectory.
    atmosphere : "msis", "polynomial" or AtmosphereTable
        Air density (default NRLMSISE-00 at the begin point's place and the event's minute,
        F10.7 = 150, Ap = 4).
    h_top_m : float
        Height where ``v_inf`` is defined (180 km).
    magnitudes : "apparent", "absolute" or "none"
        How the stations' magnitudes are read (``"none"``: angles only).
    p0m_w : float or {station: W}
        Power of a zero-magnitude meteor (default: the station's ``meta["p0m_w"]``, else
        :data:`DEFAULT_P0M_W`).
    magnitude_noise : "energy" or "white"
        Photometry through each station's summed light (default) or frame by frame (module
        docstring).
    energy_sigma, energy_station_sigma : float
        Model error common to the stations and calibration error per station of the summed
        light (ln units; 0.3, 0.2).
    sigma_mag, sigma_mag_log : float
        Centre (mag) and log-width of the magnitude noise priors (``"white"``).
    onset_m, onset_sd_m : float
        Centre (default: the point solution's begin height) and width (5 km) of the normal
        prior of ``h_onset`` (m).
    v_bounds : (lo, hi), optional
        Support of ``v_inf`` (m/s; default escape speed .. 73 km/s).
    rtol : float
        Relative tolerance of the integration (added to the absolute ones, default 0).
    noise, nu, noise_scales, sigma_arcsec, sigma_log, max_line_offset_m :
        As every ray model (:class:`~.geometric.RayModel`).
    """

    name = "ablation"
    residual_dim = 2
    _method = "mpf-linear"
    derived_units = ABLATION_DERIVED_UNITS
    derived_per_draw = True
    OPTIONS = RayModel.OPTIONS | {"atmosphere": "msis", "h_top_m": H_TOP_M,
                                  "magnitudes": "apparent", "p0m_w": None,
                                  "magnitude_noise": "energy", "energy_sigma": 0.3,
                                  "energy_station_sigma": 0.2, "sigma_mag": 0.2,
                                  "sigma_mag_log": 1.0, "onset_m": None, "onset_sd_m": 5.0e3,
                                  "v_bounds": None, "rtol": 0.0}

    def __init__(self, event, *, point=None, solver_options=None, atmosphere="msis",
                 h_top_m=H_TOP_M, magnitudes="apparent", p0m_w=None,
                 magnitude_noise="energy", energy_sigma=0.3, energy_station_sigma=0.2,
                 sigma_mag=0.2, sigma_mag_log=1.0, onset_m=None, onset_sd_m=5.0e3, v_bounds=None,
                 rtol=0.0, **options):
        bad = sorted(set(options) - set(RayModel.OPTIONS))
        if bad:
            raise ValidationError(f"unknown ablation model option(s) {bad}; known: "
                                  f"{sorted(self.OPTIONS)}")
        if magnitudes not in ("apparent", "absolute", "none"):
            raise ValidationError(f"magnitudes = {magnitudes!r}: use 'apparent', 'absolute' "
                                  "or 'none'")
        if magnitude_noise not in ("energy", "white"):
            raise ValidationError(f"magnitude_noise = {magnitude_noise!r}: use 'energy' or "
                                  "'white'")
        for nm, val in (("h_top_m", h_top_m), ("sigma_mag", sigma_mag),
                        ("sigma_mag_log", sigma_mag_log), ("energy_sigma", energy_sigma),
                        ("energy_station_sigma", energy_station_sigma),
                        ("onset_sd_m", onset_sd_m)):
            if not (math.isfinite(float(val)) and float(val) > 0):
                raise ValidationError(f"{nm} = {val!r} must be finite and > 0")
        if not (math.isfinite(float(rtol)) and 0.0 <= float(rtol) < 1e-3):
            raise ValidationError(f"rtol = {rtol!r} must be in [0, 1e-3)")
        sol = point if point is not None else self.compute_point(event, solver_options)
        mp = sol.extra.get("mpf")
        if mp is None or mp.get("model") != "linear":
            raise ValidationError("the point solution of an 'ablation' posterior must be an "
                                  "'mpf-linear' Solution")
        self.point = sol
        from bayesmeteor.models.kinematics import get_model
        from bayesmeteor.models.mpf import MPFData
        from bayesmeteor.models.rays import build_rays

        ids = list(event.station_ids)
        used = np.concatenate([st.used for st in sol.stations])
        dt_all = np.array([sol.time_offsets_s[sid] for sid in ids])
        rays = build_rays(event, dt_all, used=used)
        self._setup_rays(event, rays, used, np.zeros(used.size), **options)
        opts = sol.options
        gf = float(opts.get("gravity_factor", 1.0)) if opts.get("gravity", True) else 0.0
        t_ref = float(mp["t_ref_s"])
        lin = get_model("linear")
        self.data = MPFData.from_rays(event, rays, self.rows, lin, t_ref, gravity_factor=gf,
                                      gravity_model="integrated", weights=np.ones(rays.t.size))
        self.free = np.array([ids.index(n[3:]) for n in mp["names"] if n.startswith("dt_")],
                             dtype=np.int64)
        self.dt_fixed = np.ascontiguousarray(dt_all, dtype=float)
        self.max_toffset = float(opts.get("max_toffset", 1.0))
        # anchor: the middle of the observed span, on the MPF trajectory
        self.t_a = 0.5 * (float(self.t.min()) + float(self.t.max()))
        k = mp["kinematics"]
        kin = np.array([k["v_m_s"], k["a1_m_s2"], k["t0_model_s"]], float)
        phys = np.concatenate([mp["position_ref_gcrs_m"], mp["radiant_ref_gcrs"], kin, dt_all])
        Xa, Va = self.data.positions(phys, self.t_a)
        Xa, Va = Xa[0], Va[0]
        r0 = -Va / np.linalg.norm(Va)
        basis = tangent_basis(r0)
        self.frame = np.ascontiguousarray(np.stack([Xa, basis[0], basis[1], basis[2]]))
        self.v_mpf = float(np.linalg.norm(Va))
        tau_a = self.t_a - t_ref
        self.decel_mpf = float(kin[1]) if tau_a > kin[2] else 0.0
        # atmosphere and the height sphere at the anchor
        from astropy.time import TimeDelta

        from bayesmeteor.observations import frames

        eo = event.earth
        self._anchor_itrs = np.asarray(eo.gcrs_to_itrs(Xa, self.t_a), float)
        lat, lon, h_a = frames.itrs_to_geodetic(self._anchor_itrs)
        self.height_m = float(h_a)
        when = event.reference_utc + TimeDelta(self.t_a, format="sec")
        self.atmosphere = event_atmosphere(atmosphere, when, float(lat), float(lon))
        self.centre, self.n_curv = height_sphere(event, Xa, self.t_a)
        # reference density of the sampled ablation coefficient: the anchor's until the start
        # is known (:meth:`_choose_sigma_reference`)
        self.h_sigma_ref = self.height_m
        self.ln_rho_ref = self._ln_rho(self.height_m)
        self.h_top = float(h_top_m)
        if v_bounds is not None:
            lo, hi = (float(v) for v in v_bounds)
            if not (0 <= lo < hi):
                raise ValidationError(f"v_bounds = {v_bounds!r} must be (lo, hi) m/s, lo < hi")
            self.v_lo, self.v_hi = lo, hi
        else:
            self.v_lo, self.v_hi = 0.0, V_MAX_HELIO_M_S
        self.rtol = float(rtol)
        self._setup_magnitudes(event, rays, magnitudes, p0m_w)
        self.sigma_mag0, self.sigma_mag_log = float(sigma_mag), float(sigma_mag_log)
        self.onset_sd_m = float(onset_sd_m)
        self.h_begin = float(sol.begin["height_m"])
        self.onset_m = self.h_begin if onset_m is None else float(onset_m)
        if not (P.H_ONSET_RANGE[0] <= self.onset_m <= P.H_ONSET_RANGE[1]):
            lo, hi = (h / 1e3 for h in P.H_ONSET_RANGE)
            raise ValidationError(f"onset_m = {onset_m!r} m must be within {lo:g}-{hi:g} km"
                                  if onset_m is not None else
                                  f"event {event.name!r}: the {sol.method} point solution "
                                  f"begins at {self.h_begin / 1e3:.1f} km, outside the onset's "
                                  f"{lo:g}-{hi:g} km: the trajectory is not determined "
                                  f"(convergence {sol.convergence_angle_deg:.2f} deg); check the "
                                  "stations and timing, or pass onset_m (m)")
        self.energy_sigma = float(energy_sigma)
        self.energy_station_sigma = float(energy_station_sigma)
        jb = ids.index(sol.begin["station"])
        self.begin_station = jb
        self.t_raw_begin = float(self.t_raw[self.station == jb][0])
        self.t_begin_point = self.t_raw_begin + float(dt_all[jb])
        self.gfactor = gf
        self._sig_fixed = np.full(len(ids), 1e-4)
        self._magnitude_noise = magnitude_noise
        self._setup_parameters()
        bad = inconsistent_mag_stations(self) if self.has_mags else []
        if bad:
            self._drop_mag_stations(bad, "its summed light disagrees with the other stations' "
                                    "by more than a factor 100 (5 mag) at the start")
            self._setup_parameters()
        self._core0 = start_point(self)
        self._finish_noise()
        nc = len(self._core_names)
        if self.has_mags:
            self.sigma_mag_names = (() if self.mag_mode == 1 else
                                    tuple(f"sigma_mag_{ids[j]}" for j in self.mag_stations))
            if not self.fixed_noise:
                self.param_names = self.param_names + self.sigma_mag_names
                self.param_units = self.param_units + ("mag",) * len(self.sigma_mag_names)
        else:
            self.sigma_mag_names = ()
        self._i_sigm = (nc + len(ids)) if (self.sigma_mag_names and not self.fixed_noise) \
            else -1
        self.sigma_mag_mle = self._mag_rms(self._core0)
        self._pack()
        self._choose_sigma_reference(float(sol.end["height_m"]))

    # -- setup helpers
    def _setup_magnitudes(self, event, rays, kind, p0m_w):
        ids = list(event.station_ids)
        mags = np.full(self.rows.size, np.nan)
        if kind != "none":
            for j, st in enumerate(event.stations):
                if st.mag is None:
                    continue
                rows = np.flatnonzero(self.station == j)
                mags[rows] = np.asarray(st.mag, float)[self.rows[rows] - rays.slices[j].start]
        ok = np.isfinite(mags)
        self.mag_row = np.ascontiguousarray(np.flatnonzero(ok), dtype=np.int64)
        self.mag_obs = np.ascontiguousarray(mags[ok])
        self.mag_warnings = []
        self._drop_mag_stations([], "")
        wild = [int(j) for j in self.mag_stations
                if np.any(np.abs(self.mag_obs[self.station[self.mag_row] == j]) > MAG_LIMIT)]
        if wild:
            self._drop_mag_stations(wild, f"values beyond +-{MAG_LIMIT:g} are not magnitudes "
                                    "(a flux or counts column?)")
        self.mag_kind = 0 if kind == "apparent" else 1
        user = p0m_w if isinstance(p0m_w, dict) else (
            {} if p0m_w is None else {sid: p0m_w for sid in ids})
        unknown = sorted(set(user) - set(ids))
        if unknown:
            raise ValidationError(f"p0m_w given for unknown station(s) {unknown}")
        p0 = np.empty(len(ids))
        for j, st in enumerate(event.stations):
            val = user.get(st.id, (st.meta or {}).get("p0m_w", DEFAULT_P0M_W))
            if not (isinstance(val, int | float) and math.isfinite(val) and val > 0):
                raise ValidationError(f"station {st.id!r}: P0m = {val!r} W must be a positive "
                                      "number")
            p0[j] = float(val)
        self.p0m_w = p0

    def _setup_parameters(self):
        """Core parameter names (``ln_tau`` only with magnitudes), the photometry weights and
        the kernel arrays."""
        ids = self.station_ids
        self._setup_energy(self._magnitude_noise)
        names = ("xi", "eta", "x", "y", "z") + _PHYS + (("ln_tau",) if self.has_mags else ())
        self._core_names = names + tuple(f"dt_{ids[j]}" for j in self.free)
        self._core_units = (("rad", "rad", "m", "m", "m") + _PHYS_UNITS
                            + (("log(1)",) if self.has_mags else ()) + ("s",) * self.free.size)
        self._pack()

    def _drop_mag_stations(self, stations, why: str):
        """Ignore the magnitudes of ``stations`` (indices), with a warning."""
        for j in stations:
            self.mag_warnings.append(f"station {self.station_ids[j]!r}: magnitudes ignored, "
                                     f"{why}")
        keep = ~np.isin(self.station[self.mag_row], np.asarray(stations))
        self.mag_row = np.ascontiguousarray(self.mag_row[keep])
        self.mag_obs = np.ascontiguousarray(self.mag_obs[keep])
        present = sorted(set(self.station[self.mag_row].tolist()))
        self.mag_stations = np.array(present, dtype=np.int64)
        self.mag_sidx = np.full(len(self.station_ids), -1, dtype=np.int64)
        self.mag_sidx[self.mag_stations] = np.arange(len(present))
        self.has_mags = self.mag_row.size > 0

    def _setup_energy(self, kind):
        """The photometric-energy likelihood (``magnitude_noise="energy"``): trapezoid weights
        (s) of every station's magnitude frames in time (:func:`.ablation_kernel.
        _energy_loglike`); computed with white magnitude noise too, for the photometry check
        (:func:`.ablation_start.inconsistent_mag_stations`), which they left inactive."""
        self.mag_mode = 1 if (kind == "energy" and self.has_mags) else 0
        self.mag_w = np.zeros(self.mag_row.size)
        t = self.t[self.mag_row]
        st = self.station[self.mag_row]
        for j in self.mag_stations:
            k = np.flatnonzero(st == j)
            tk = t[k]
            if k.size == 1:
                self.mag_w[k] = 1.0
                continue
            w = np.zeros(k.size)
            dt = np.diff(tk)
            w[:-1] += 0.5 * dt
            w[1:] += 0.5 * dt
            self.mag_w[k] = w

    def _ln_rho(self, h) -> float:
        a = self.atmosphere
        return float(table_log_density(float(h), a.h0, a.dh, a.coeffs))

    def _choose_sigma_reference(self, h_end: float) -> None:
        """:func:`.ablation_start.choose_sigma_reference`."""
        from bayesmeteor.inference.likelihoods.ablation_start import choose_sigma_reference

        choose_sigma_reference(self, h_end)

    def decel_floor_b(self) -> float:
        """``B`` [m^2/kg] of the MPF solution's deceleration at the anchor (at least 1e-3 v
        per s), ``a / (rho_a v^2)``: the start of the fit."""
        v = self.v_mpf
        rho_a = float(self.atmosphere.density(self.height_m))
        return max(self.decel_mpf, 1e-3 * v) / (rho_a * v * v)

    def energy_ratios(self, mres) -> np.ndarray:
        """``ln(E_obs / E_mod)`` per station with magnitudes from the magnitude residuals
        (observed minus model), ``E = sum_k w_k 10^(-0.4 m_k)`` over its frames."""
        out = np.empty(self.mag_stations.size)
        st = self.station[self.mag_row]
        for i, j in enumerate(self.mag_stations):
            k = st == j
            mo, w = self.mag_obs[k], self.mag_w[k]
            out[i] = math.log(np.sum(w * 10 ** (-0.4 * mo))
                              / np.sum(w * 10 ** (-0.4 * (mo - mres[k]))))
        return out

    def _pack(self):
        """The kernel arrays: ``_packed`` for the sampler's likelihood and the derived
        quantities (:meth:`sampling_atol`) and ``_packed_fine``
        (:data:`~bayesmeteor.models.single_body.LINE_ATOL`) for the start fit and the Fisher
        information, whose finite differences need the smoother integration."""
        self._packed_fine = self._pack_with(LINE_ATOL, max_steps=FINE_MAX_STEPS)
        self._packed = self._pack_with(self.sampling_atol())

    def sampling_atol(self) -> np.ndarray:
        """Absolute tolerances (6,) of the sampler's integration: ``(L, v, ln mu)`` [m, m/s, 1]
        on the observed span, ``a (1, 1, 1e-3)`` with ``a`` the larger of
        ``SAMPLING_ATOL_FACTOR`` times LINE_ATOL (1e-4 m) and :data:`NOISE_ATOL_FRACTION` of
        the smallest station noise in metres at the anchor's range (the nominal noise, else
        the start's RMS residual); above the first point (where only the state at ``h_top``
        is used) ``(max(a, 0.1 m), 0.1 m/s, 1e-4)``. The integration error then moves the
        log-likelihood by ~1e-3 (``benchmarks/bench_ablation_likelihood.py tolerance``)."""
        a = float(LINE_ATOL[0] * SAMPLING_ATOL_FACTOR)
        sig = getattr(self, "sigma_nominal", None)
        if sig is not None:
            rng = np.linalg.norm(np.asarray(self.data.itrs, float) - self._anchor_itrs, axis=1)
            a = max(a, NOISE_ATOL_FRACTION * float(np.min(np.asarray(sig) * rng)))
        return np.array([a, a, 1e-3 * a, max(a, 0.1), 0.1, 1e-4])

    def _pack_with(self, atol, max_steps: int = 250):
        d = self.data
        sigm = self.sigma_mag_nominal
        return K.pack(
            t_a=self.t_a, era0=d.era0, rate=d.rate, gm=d.gm, gfactor=self.gfactor, nu=self.nu,
            lss=2.0 * self._log_scale_sum, h_top=self.h_top, v_max=self.v_hi,
            n_curv=self.n_curv, atm=self.atmosphere, h_first=0.02, rtol=self.rtol,
            v_min=_V_MIN_ODE, v_lo=self.v_lo, ln_rho_ref=self.ln_rho_ref, frame=self.frame,
            centre=self.centre,
            atol=atol, dt_fixed=self.dt_fixed, sig_fixed=self._sig_fixed,
            sigm_fixed=sigm, ln_p0m=np.log(self.p0m_w), c2i=d.c2i, pom=d.pom, itrs=d.itrs,
            t_raw=d.t_raw, scale=self.scale, u=d.u, e1=d.e1, e2=d.e2, mag_obs=self.mag_obs,
            n_stations=len(self.station_ids), free=self.free, i_sig=getattr(self, "_i_sig", -1),
            i_sigm=getattr(self, "_i_sigm", -1), family=self.family,
            i_tau=K.N_PHYS if self.has_mags else -1, mag_kind=self.mag_kind,
            gmode=d.gmode, max_steps=int(max_steps), station=self.station,
            earth_fixed=d.earth_fixed,
            mag_row=self.mag_row, mag_sidx=self.mag_sidx, mag_mode=self.mag_mode,
            mag_w=self.mag_w, energy_sigma=self.energy_sigma,
            energy_station_sigma=self.energy_station_sigma)

    def _mag_rms(self, core):
        if not self.has_mags:
            return np.zeros(0)
        _, mres = self.all_residuals(core)
        if self.mag_mode == 1:
            return np.zeros(0)
        out = np.empty(self.mag_stations.size)
        for i, j in enumerate(self.mag_stations):
            r = mres[self.station[self.mag_row] == j]
            out[i] = max(float(np.sqrt(np.mean(r ** 2))), 1e-3) if r.size else self.sigma_mag0
        return out

    # -- point solution
    @classmethod
    def compute_point(cls, event, solver_options=None):
        """The classical ``mpf-linear`` Solution this model starts from."""
        from bayesmeteor.methods import solve

        opts = dict(MPF_POINT_DEFAULTS) | dict(solver_options or {})
        return solve(event, cls._method, seed=0, **opts)

    @staticmethod
    def solution_of_point(point):
        return point

    @classmethod
    def point_method_name(cls) -> str:
        return cls._method

    # -- residuals
    def all_residuals(self, core) -> tuple[np.ndarray, np.ndarray]:
        """Angular (n, 2) rad and magnitude (n_mag,) residuals of the core parameters (NaN if
        the integration fails there)."""
        th = np.zeros(len(self._core_names) + len(self.station_ids)
                      + len(self.sigma_mag_nominal))
        th[:len(core)] = core
        res = np.full((self.t.size, 2), np.nan)
        mres = np.full(self.mag_row.size, np.nan)
        st = K.ablation_residuals(np.ascontiguousarray(th), *self._packed_fine, res, mres)
        if st != 0:
            res[:] = np.nan
            mres[:] = np.nan
        return res, mres

    def core_residuals(self, core):
        return self.all_residuals(np.asarray(core, float))[0]

    def core_initial(self):
        return self._core0.copy()

    def core_steps(self):
        return np.array([1e-8, 1e-8, 1e-2, 1e-2, 1e-2, 1e-2, 1e-4, 1e-4, 1e-4, 1e-4, 1.0]
                        + [1e-4] * int(self.has_mags) + [1e-6] * self.free.size)

    def _loglike(self, theta):
        return K.ablation_loglike_packed(theta, *self._packed)

    # -- noise and the Laplace start
    def sigmas_mag(self, theta) -> np.ndarray:
        if self._i_sigm < 0:
            return self.sigma_mag_nominal.copy()
        k = len(self.sigma_mag_nominal)
        return np.asarray(theta, float)[self._i_sigm:self._i_sigm + k]

    def initial_point(self) -> np.ndarray:
        x = super().initial_point()
        if self._i_sigm >= 0:
            x = np.concatenate([x, self.sigma_mag_mle])
        return x

    @property
    def sigma_mag_nominal(self) -> np.ndarray:
        """Nominal magnitude noise scales (mag), one per station with magnitudes
        (``magnitude_noise="white"``; none for the energy likelihood)."""
        if not self.has_mags or self.mag_mode == 1:
            return np.zeros(0)
        return np.full(self.mag_stations.size, self.sigma_mag0)

    def fisher_information(self, theta=None) -> np.ndarray:
        """:func:`.ablation_start.fisher_information`."""
        from bayesmeteor.inference.likelihoods.ablation_start import fisher_information

        return fisher_information(self, theta)

    @property
    def init_max_drop(self) -> float:
        """Initial walkers more than ``ndim / 2 + 6 sqrt(ndim / 2)`` (the Laplace start's
        chi^2 / 2 at 6 sigma) below the start's log-posterior are redrawn (:func:`sample`
        passes it to the sampler, ``init_max_drop``): the onset and ablation-coefficient
        directions are curved, and a walker started far down their flank stays there for
        thousands of steps."""
        return 0.5 * self.ndim + 6.0 * math.sqrt(0.5 * self.ndim)

    # -- priors
    def core_priors(self):
        lim = self.max_line_offset_m
        out = {("xi", "eta"): RadiantPrior(self.frame[1]), "x": Uniform(-lim, lim),
               "y": Uniform(-lim, lim), "z": Uniform(-lim, lim),
               "v_mid": Uniform(V_MIN_DECELERATED_M_S, V_MAX_HELIO_M_S),
               "ln_m": Uniform(*np.log(P.M_RANGE)), "ln_rho": Uniform(*np.log(P.RHO_RANGE)),
               "ln_gamma_a": Normal(P.LN_GA0, P.SIG_LN_GA),
               "ln_sigma_ref": Uniform(math.log(P.SIGMA_RANGE[0]) - 25.0,
                                       math.log(P.SIGMA_RANGE[1])),
               "h_onset": TruncatedNormal(self.onset_m, self.onset_sd_m, *P.H_ONSET_RANGE)}
        if self.has_mags:
            out["ln_tau"] = Normal(P.LN_TAU0, P.SIG_LN_TAU)
        for n in self._core_names:
            if n.startswith("dt_"):
                out[n] = Uniform(-self.max_toffset, self.max_toffset)
        return out

    def noise_priors(self) -> dict:
        out = super().noise_priors()
        if self._i_sigm >= 0:
            out |= {n: LogNormal(c, self.sigma_mag_log)
                    for n, c in zip(self.sigma_mag_names, self.sigma_mag_nominal)}
        return out

    def default_priors(self) -> PriorSet:
        return PriorSet(self.core_priors() | self.noise_priors(), self.param_names)

    # -- derived
    def line(self, theta):
        """``(position at t_a, unit radiant)`` of ``theta`` (GCRS)."""
        th = np.asarray(theta, float)
        P = self.frame[0] + th[2] * self.frame[2] + th[3] * self.frame[3] + th[4] * self.frame[1]
        R = self.frame[1] + th[0] * self.frame[2] + th[1] * self.frame[3]
        return P, R / np.linalg.norm(R)

    def draw_states(self, theta_samples) -> dict:
        """Per-draw model states (:func:`~.ablation_kernel.ablation_draw_states`)."""
        th = np.ascontiguousarray(np.atleast_2d(np.asarray(theta_samples, float)))
        Xb, Rb, vb, vfree, tb, vtop, mu_top, sig, ok = K.ablation_draw_states(
            th, *self._packed, self.begin_station, self.t_raw_begin)
        return {"begin_gcrs_m": Xb, "radiant_begin": Rb, "v_begin": vb, "v_free_begin": vfree,
                "t_begin": tb, "v_inf": vtop, "mass_ratio_top": mu_top, "sigma": sig,
                "ok": ok.astype(bool)}

    def derived(self, theta_samples):
        """The derived quantities of every draw (module docstring), each a function of its draw
        only (``derived_per_draw``: the sampler computes them in pieces while it runs). A chain
        repeats a walker's position at every rejected step (most steps): the states are
        computed once per distinct row. The Earth's state for the orbit is taken at one epoch,
        the point solution's begin time (the begin time moves with the begin station's clock
        correction by milliseconds, the Earth by 30 m per ms), as the kinematic models do."""
        th = np.ascontiguousarray(np.atleast_2d(np.asarray(theta_samples, float)))
        uniq, inv = np.unique(th, axis=0, return_inverse=True)
        if uniq.shape[0] == th.shape[0]:
            return self._derived_rows(th)
        inv = np.asarray(inv).reshape(-1)
        return {k: v[inv] for k, v in self._derived_rows(uniq).items()}

    def _derived_rows(self, th):
        s = self.draw_states(th)
        out = orbit_quantities(self.event.reference_utc, s["begin_gcrs_m"],
                               s["radiant_begin"], s["v_free_begin"], self.t_begin_point)
        out["v_init"] = s["v_begin"] / 1e3
        out["v_inf"] = s["v_inf"] / 1e3
        out["m0"] = np.exp(th[:, 6]) * s["mass_ratio_top"]
        out["rho"] = np.exp(th[:, 7])
        out["sigma"] = s["sigma"] * 1e6
        if self.has_mags:
            out["lum_eff"] = np.exp(th[:, K.N_PHYS])
        out["dv_before_first_point"] = (s["v_free_begin"] - s["v_begin"]) / 1e3
        return out

    def update_solution(self, sol, dt, max_draws: int = 4000) -> None:
        """Make the ``bayes-ablation`` Solution this model's estimate (its point solution is
        the MPF one): begin point, apparent radiant (velocity direction there), ``v_init``
        (modelled speed at the begin point, sigma its posterior sd) and the orbit from the
        posterior medians of the begin state (component-wise position, mean direction,
        two-body speed); ``extra["ablation"]`` holds the medians of ``v_inf``, ``m0``,
        ``rho``, ``sigma``, ``dv_before_first_point``. Station residuals stay the MPF ones."""
        from bayesmeteor.errors import OrbitError
        from bayesmeteor.observations.frames import unit_to_radec
        from bayesmeteor.results.orbit import compute_orbit

        post = dt["posterior"]
        th = np.stack([np.asarray(post[n].values, float).ravel() for n in self.param_names],
                      axis=1)
        if th.shape[0] > max_draws:
            th = th[np.linspace(0, th.shape[0] - 1, max_draws).astype(int)]
        s = self.draw_states(th)
        ok = s["ok"]
        if not ok.any():
            return
        X = np.median(s["begin_gcrs_m"][ok], axis=0)
        R = np.mean(s["radiant_begin"][ok], axis=0)
        R /= np.linalg.norm(R)
        tb = float(np.median(s["t_begin"][ok]))
        sol.begin_gcrs_m, sol.begin_time_s, sol.radiant_gcrs = X, tb, R
        sol.ra_app_deg, sol.dec_app_deg = (float(v) for v in unit_to_radec(R))
        sol.v_init_m_s = float(np.median(s["v_begin"][ok]))
        sol.v_init_sigma_m_s = float(np.std(s["v_begin"][ok]))
        sol.velocity_method = "ablation"
        try:
            sol.orbit = compute_orbit(self.event.reference_utc, X, R,
                                      float(np.median(s["v_free_begin"][ok])), time_offset_s=tb)
            sol.orbit_error = None
        except OrbitError as exc:
            sol.orbit, sol.orbit_error = None, str(exc)
        sol.extra["ablation"] = {
            k: float(np.nanmedian(post[k].values)) for k in
            ("v_inf", "m0", "rho", "sigma", "dv_before_first_point") if k in post}

    # -- DataTree hooks
    def warnings(self):
        out = geometry_warnings(self.point)
        out += list(self.point.optimizer.get("warnings", []) or [])
        return out + list(self.mag_warnings)

    # -- pointwise log-likelihood (model comparison: angles comparable with the mpf models)
    pointwise_data = LOS_2D
    pointwise_dims = {"photometry": "mag_point"}

    def log_likelihood_pointwise(self, thetas) -> dict[str, np.ndarray]:
        """``astrometry`` (n, rays) and, with magnitudes, ``photometry`` (n, terms) of the rows
        of ``thetas`` (:mod:`.ablation_pointwise`)."""
        th = np.ascontiguousarray(np.atleast_2d(thetas), dtype=np.float64)
        ast, pho = ablation_pointwise_packed_many(th, *self._packed)
        return {POINTWISE_VAR: ast} | ({"photometry": pho} if pho.shape[1] else {})

    def pointwise_coords(self) -> dict:
        out = super().pointwise_coords()
        if self.has_mags:
            out["mag_point"] = np.array(["energy"]) if self.mag_mode == 1 else out["point"][
                self.mag_row]
        return out

    def observed_data(self) -> dict:
        out = super().observed_data()
        if self.has_mags:
            out["mag"] = (("mag_point",), self.mag_obs)
        return out

    def constant_data(self) -> dict:
        out = super().constant_data() | {"frame": (("frame_row", "xyz"), self.frame)}
        if self.has_mags:
            out["mag_point_row"] = (("mag_point",), self.mag_row)
            out["p0m_w"] = (("station",), self.p0m_w)
        return out

    def metadata(self):
        return super().metadata() | {
            "point_method": self._method, "t_anchor_s": self.t_a, "h_top_m": self.h_top,
            "sigma_reference_height_m": self.h_sigma_ref,
            "atmosphere": self.atmosphere.source, "magnitudes": (
                ("apparent" if self.mag_kind == 0 else "absolute") if self.has_mags
                else "none"),
            "mag_stations": [self.station_ids[j] for j in self.mag_stations],
            "free_offsets": [self.station_ids[j] for j in self.free],
            "reference_station": self.point.reference_station,
            "begin_station": self.station_ids[self.begin_station],
            "position_ref_gcrs_m": self.frame[0], "reference_radiant_gcrs": self.frame[1],
            "magnitude_noise": "energy" if self.mag_mode == 1 else "white",
            "energy_sigma": self.energy_sigma,
            "energy_station_sigma": self.energy_station_sigma,
            "sigma_mag_nominal": list(self.sigma_mag_nominal)}
