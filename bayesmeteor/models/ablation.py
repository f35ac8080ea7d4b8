"""Single-body meteoroid ablation (Campbell-Brown & Koschny 2004), integrated with classical RK4.

The model is the one of WMPL's ``MetSim`` (algorithm reference section 5.8): an isothermal,
non-fragmenting body entering from ``h_init`` (180 km) with speed ``v_inf`` at zenith angle ``z``.

State ``(s, h, v_h, v_v, m, T)``: path length [m], height [m], horizontal and vertical speed [m/s],
mass [kg], temperature [K]. With V = m / rho_m the volume, S = A V^(2/3) the cross-section
(shape factor A), ``r = R + h`` and ``g = g0 (R / r)^2`` (g0 = 9.81 m/s^2, R = 6367888 m):

* drag:       ``a_d = Gamma S rho_a v^2 / m``
* motion:     ``dv_v/dt = -g - a_d v_v / v + c v_h / r``,  ``dv_h/dt = -a_d v_h / v - c v_v / r``,
  ``dh/dt = v_v``, ``ds/dt = v``. The curvature terms rotate the velocity with the local vertical.
  ``curvature="exact"`` (default) uses ``c = v_h`` (the exact equations of motion in polar
  coordinates: they conserve the angular momentum ``r v_h`` when there is no drag);
  ``curvature="wmpl"`` uses ``c = v`` as WMPL does, which turns the velocity ``v / v_h`` times too
  fast (1.4x at z = 45 deg); ``"none"`` is a flat Earth.
* ablation (Knudsen-Langmuir, Clausius-Clapeyron vapour pressure):
  ``dm/dt = -S psi p0 exp[(q mu / k)(1/T_b - 1/T)] sqrt(mu / (2 pi k T))``, p0 = 101325 Pa.
* heat balance: ``c_p m dT/dt = S Lambda rho_a v^3 / 2 - 4 sigma_SB eps V^(2/3) (T^4 - T_a^4)
  - q |dm/dt|`` (the radiating area has no shape factor, as in WMPL).
* luminosity at 100 km [W]: ``I = tau (|dm/dt| v^2 / 2 + m v a_d)``, tau = 0.7 %; absolute
  magnitude ``M = -2.5 log10(I / P0m)``. WMPL uses the magnitude of the whole acceleration vector
  (gravity and the speed-conserving curvature terms included) instead of ``a_d``; the default
  ``luminosity_decel="drag"`` counts only the drag work, ``"wmpl"`` reproduces WMPL, ``"none"``
  drops the term.

Classical variants (``AblationSettings``): ``ablation="sigma"`` replaces the Knudsen-Langmuir rate
and the heat balance by the constant-ablation-coefficient law ``dm/dt = -(Lambda / 2q) S rho_a v^3``
(sigma = Lambda / (2 q Gamma); T frozen), and ``g0 = 0`` switches gravity off: with
``curvature="none"`` and an exponential atmosphere the classical analytic single-body solutions then
hold exactly (benchmarks/validate_ablation.py, tests/test_ablation_reference.py).

Integration: classical fourth-order Runge-Kutta on the full state with a fixed step (default 1 ms),
compiled with numba. WMPL instead averages the mass-loss, temperature and drag rates over RK4-like
sub-evaluations that do not advance the other variables, then takes an explicit Euler step (first
order). A step is split into equal RK4 sub-steps when the local decay rate lambda of the heat
balance (which grows like m^(-1/3)) makes lambda dt > 0.5, i.e. once the body is down to ~10-25 %
of its mass (plain RK4 at 1 ms goes unstable in the last per mille); the output grid stays
t_k = k dt. Error measured by step halving (Richardson,
16/15 |y_dt - y_dt/2|) on the Geminid-like case of the tests (1e-5 kg, 2000 kg/m^3, 35 km/s,
z = 45 deg, q = 6 MJ/kg) at dt = 1 ms, maximum over the trajectory: height 2e-8 m, path length
2e-8 m, speed 4e-6 m/s (1e-8 m/s before the sub-stepped end), relative mass 2e-9, temperature
1e-6 K, magnitude 1e-8 mag. Halving the step divides the error by 16-17 (fourth order). The
error of the model and of its inputs is many orders of magnitude larger; dt = 1 ms is chosen for
output resolution (frame rates up to 100 fps), not accuracy. Cost: about 1-3 ms per shower
meteor, 0.35-0.5 us per step (benchmarks/bench_ablation.py).

Termination (checked after every step, in this order): non-finite state ("nan");
``m <= max(m_min, |dm/dt| dt)`` ("mass": it would vanish within one step); ``h < h_cold`` (85 km)
and ``T < T_a + dT_cold`` (200 K) ("cooled": below the ablation zone and not hot, WMPL's rule,
by default applied only once the body has been hot: see ``AblationSettings.cold_stop``);
``h > h_top`` (200 km, "escaped"); ``h < h_min`` ("ground"); ``v < v_min`` ("slow");
``max_steps`` ("max_steps").

Limitations: a single isothermal body, so bodies above ~1e-3 kg heat late (no thin surface layer;
with WMPL's unconditional cooled rule a 1 kg Geminid is stopped at 85 km before it ablates) and
there is no fragmentation. The luminosity counts the drag work (``m v a_d``) with the same tau as
the ablated mass, which makes large bodies faintly "visible" far above their ablation zone;
``luminosity_decel="none"`` keeps only the ablation term. Porosity is not modelled: with a
constant porosity the volume stays proportional to the mass, so it only matters through WMPL's
compaction rule above T_sphere (a fixed 0.002 decrease per step, which depends on the step size);
``density`` is therefore the bulk density (pores included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from bayesmeteor.errors import ValidationError
from bayesmeteor.models.ablation_rates import (
    _N_P,
    _NCOL,
    _P_A,
    _P_ABL,
    _P_B,
    _P_COLD,
    _P_CP,
    _P_CURV,
    _P_EPS,
    _P_G,
    _P_GAMMA,
    _P_INV_TB,
    _P_LAMBDA,
    _P_LUM,
    _P_PREF,
    _P_Q,
    _P_RHO,
    _P_TA,
    _P_TAU,
    AMU,
    G0,
    K_BOLTZMANN,
    P_SURFACE,
    R_EARTH,
    SIGMA_SB,
)
from bayesmeteor.models.ablation_rates import rates as _rates
from bayesmeteor.models.atmosphere import AtmosphereTable, default_atmosphere
from bayesmeteor.models.single_body import integrate_polar

__all__ = [
    "MeteoroidParams",
    "AblationSettings",
    "AblationResult",
    "simulate_ablation",
    "heat_of_ablation_from_sigma",
    "K_BOLTZMANN",
    "AMU",
    "SIGMA_SB",
    "P_SURFACE",
    "G0",
    "R_EARTH",
]


_CURVATURE = {"none": 0, "exact": 1, "wmpl": 2}
_LUM_DECEL = {"drag": 0, "wmpl": 1, "none": 2}
_COLD_STOP = {"after_heating": 0, "wmpl": 1}
_ABLATION = {"langmuir": 0, "sigma": 1}
_INTEGRATORS = ("rk4", "dopri5")
_REASONS = ("running", "mass", "cooled", "escaped", "nan", "ground", "slow", "max_steps")


def heat_of_ablation_from_sigma(sigma_s2_km2: float, heat_transfer_coeff: float = 0.5,
                                drag_coeff: float = 1.0) -> float:
    """Heat of ablation q [J/kg] = Lambda / (2 sigma Gamma) from the ablation coefficient sigma
    [s^2/km^2] (converted to s^2/m^2). GEM 0.042 -> 6.0 MJ/kg, PER 0.1 -> 2.5, DRA 0.21 -> 1.2."""
    if not (np.isfinite(sigma_s2_km2) and sigma_s2_km2 > 0):
        raise ValidationError(
            f"ablation coefficient sigma must be > 0 s^2/km^2, got {sigma_s2_km2}"
        )
    return heat_transfer_coeff / (2.0 * sigma_s2_km2 * 1.0e-6 * drag_coeff)


def _check(obj, name: str, unit: str, *, lo: float = 0.0, lo_ok: bool = False,
           hi: float = math.inf, hi_ok: bool = True) -> None:
    val = getattr(obj, name)
    try:
        x = float(val)
    except (TypeError, ValueError):
        raise ValidationError(
            f"{type(obj).__name__}.{name} must be a number, got {val!r}"
        ) from None
    ok = math.isfinite(x) and (x >= lo if lo_ok else x > lo) and (x <= hi if hi_ok else x < hi)
    if not ok:
        rng = f"{'[' if lo_ok else '('}{lo}, {hi}{']' if hi_ok else ')'}"
        raise ValidationError(
            f"{type(obj).__name__}.{name} must be finite and in {rng} {unit}, got {val!r}"
        )
    object.__setattr__(obj, name, x)


@dataclass(frozen=True, kw_only=True)
class MeteoroidParams:
    """Physical parameters of one meteoroid (SI units). Validated on construction.

    Attributes:
        mass: initial mass [kg].
        density: bulk density [kg/m^3].
        v_inf: speed at h_init [m/s].
        zenith_angle: entry zenith angle at h_init [rad], in [0, pi/2).
        q: heat of ablation [J/kg] (see :func:`heat_of_ablation_from_sigma`, :meth:`from_sigma`).
        shape_factor: A = S / V^(2/3) [-] (1.21 for a sphere).
        drag_coeff: Gamma [-].
        heat_transfer_coeff: Lambda [-].
        psi: condensation coefficient [-] (0 switches ablation off).
        mu_amu: mean molar mass of the vapour [amu].
        T_boil: boiling temperature at p0 = 101325 Pa [K].
        c_p: specific heat [J/(kg K)].
        emissivity: [-].
        T_a: atmospheric temperature [K] (radiative sink).
        T_init: initial temperature [K]; None means T_a.
        lum_eff: luminous efficiency tau [-].
        P0m: power of a zero-magnitude meteor [W].
    """

    mass: float
    density: float
    v_inf: float
    zenith_angle: float
    q: float
    shape_factor: float = 1.21
    drag_coeff: float = 1.0
    heat_transfer_coeff: float = 0.5
    psi: float = 0.5
    mu_amu: float = 36.0
    T_boil: float = 1850.0
    c_p: float = 1000.0
    emissivity: float = 0.9
    T_a: float = 280.0
    T_init: float | None = None
    lum_eff: float = 0.007
    P0m: float = 840.0

    def __post_init__(self):
        _check(self, "mass", "kg")
        _check(self, "density", "kg/m^3")
        _check(self, "v_inf", "m/s")
        _check(self, "zenith_angle", "rad", lo_ok=True, hi=math.pi / 2, hi_ok=False)
        _check(self, "q", "J/kg")
        _check(self, "shape_factor", "")
        _check(self, "drag_coeff", "", lo_ok=True)
        _check(self, "heat_transfer_coeff", "", lo_ok=True)
        _check(self, "psi", "", lo_ok=True)
        _check(self, "mu_amu", "amu")
        _check(self, "T_boil", "K")
        _check(self, "c_p", "J/(kg K)")
        _check(self, "emissivity", "", lo_ok=True, hi=1.0)
        _check(self, "T_a", "K")
        if self.T_init is not None:
            _check(self, "T_init", "K")
        _check(self, "lum_eff", "", lo_ok=True, hi=1.0)
        _check(self, "P0m", "W")

    @classmethod
    def from_sigma(cls, *, sigma_s2_km2: float, **kwargs) -> MeteoroidParams:
        """Build with q = Lambda / (2 sigma Gamma) from the ablation coefficient [s^2/km^2]."""
        lam = kwargs.get("heat_transfer_coeff", 0.5)
        gam = kwargs.get("drag_coeff", 1.0)
        return cls(q=heat_of_ablation_from_sigma(sigma_s2_km2, lam, gam), **kwargs)


@dataclass(frozen=True, kw_only=True)
class AblationSettings:
    """Integration and termination settings (SI units).

    Attributes:
        dt: RK4 step [s].
        h_init: start height [m].
        h_top: stop if the body climbs above this height [m].
        h_cold, dT_cold: stop below h_cold [m] once T < T_a + dT_cold [K].
        m_min: smallest mass followed [kg].
        h_min: stop below this height [m].
        v_min: stop below this speed [m/s].
        max_steps: step budget.
        curvature: "exact", "wmpl" or "none" (see the module docstring).
        luminosity_decel: "drag", "wmpl" or "none" (see the module docstring).
        cold_stop: "after_heating" (default) applies the cooled rule only once the body has been
            hotter than T_a + dT_cold; "wmpl" applies it always (WMPL), which stops large bodies
            that reach h_cold before they heat up.
        ablation: "langmuir" (Campbell-Brown & Koschny: Knudsen-Langmuir rate, heat balance) or
            "sigma" (classical constant ablation coefficient, see the module docstring).
        g0: gravity at the surface [m/s^2], scaled by (R / (R + h))^2; 0 switches it off.
        stiff_lambda_dt: a step is split into RK4 sub-steps when (local decay rate) * dt exceeds
            this value [-] (RK4 is stable below 2.8); only the last ~20 % of the mass needs it.
        integrator: "rk4" (default: fixed steps of dt) or "dopri5" (adaptive Dormand-Prince
            steps of :mod:`bayesmeteor.models.single_body`, the ablation likelihood's kernel,
            recorded on the same grid by its dense output; same rows and termination rules).
        rtol: relative tolerance of "dopri5" (absolute ones: 1e-7 m, 1e-7 m/s, 1e-10 of the
            initial mass, 1e-6 K).
    """

    dt: float = 1.0e-3
    h_init: float = 180.0e3
    h_top: float = 200.0e3
    h_cold: float = 85.0e3
    dT_cold: float = 200.0
    m_min: float = 1.0e-14
    h_min: float = 0.0
    v_min: float = 1000.0
    max_steps: int = 2_000_000
    curvature: str = "exact"
    luminosity_decel: str = "drag"
    cold_stop: str = "after_heating"
    ablation: str = "langmuir"
    g0: float = G0
    stiff_lambda_dt: float = 0.5
    integrator: str = "rk4"
    rtol: float = 1e-10

    def __post_init__(self):
        _check(self, "dt", "s", hi=10.0)
        _check(self, "h_init", "m")
        _check(self, "h_top", "m")
        _check(self, "h_cold", "m", lo=-math.inf)
        _check(self, "dT_cold", "K", lo=-math.inf)
        _check(self, "m_min", "kg")
        _check(self, "h_min", "m", lo=-math.inf)
        _check(self, "v_min", "m/s")
        _check(self, "stiff_lambda_dt", "", hi=2.5)
        _check(self, "g0", "m/s^2", lo_ok=True, hi=100.0)
        _check(self, "rtol", "", hi=1e-3)
        if self.integrator not in _INTEGRATORS:
            raise ValidationError(f"AblationSettings.integrator must be one of "
                                  f"{list(_INTEGRATORS)}, got {self.integrator!r}")
        if not (isinstance(self.max_steps, (int, np.integer)) and self.max_steps > 0):
            raise ValidationError(f"AblationSettings.max_steps must be a positive int, "
                                  f"got {self.max_steps!r}")
        if self.h_init >= self.h_top:
            raise ValidationError(f"AblationSettings.h_init ({self.h_init} m) must be below "
                                  f"h_top ({self.h_top} m)")
        if self.h_init <= self.h_min:
            raise ValidationError(f"AblationSettings.h_init ({self.h_init} m) must be above "
                                  f"h_min ({self.h_min} m)")
        if self.curvature not in _CURVATURE:
            raise ValidationError(f"AblationSettings.curvature must be one of {list(_CURVATURE)}, "
                                  f"got {self.curvature!r}")
        if self.cold_stop not in _COLD_STOP:
            raise ValidationError(f"AblationSettings.cold_stop must be one of {list(_COLD_STOP)}, "
                                  f"got {self.cold_stop!r}")
        if self.ablation not in _ABLATION:
            raise ValidationError(f"AblationSettings.ablation must be one of {list(_ABLATION)}, "
                                  f"got {self.ablation!r}")
        if self.luminosity_decel not in _LUM_DECEL:
            raise ValidationError(f"AblationSettings.luminosity_decel must be one of "
                                  f"{list(_LUM_DECEL)}, got {self.luminosity_decel!r}")


@dataclass(frozen=True, eq=False)
class AblationResult:
    """Trajectory of one simulated meteoroid, one row per RK4 step (the start state included).

    Arrays (SI): ``time`` [s] since the start at h_init, ``height`` [m], ``length`` (path length)
    [m], ``speed`` [m/s], ``mass`` [kg], ``temperature`` [K], ``luminosity`` [W, at 100 km],
    ``abs_mag`` (absolute magnitude at 100 km; +inf where I = 0), ``deceleration`` (drag
    deceleration a_d) [m/s^2], ``mass_loss_rate`` (|dm/dt|) [kg/s], ``v_h``, ``v_v`` [m/s].
    """

    time: np.ndarray
    height: np.ndarray
    length: np.ndarray
    speed: np.ndarray
    mass: np.ndarray
    temperature: np.ndarray
    luminosity: np.ndarray
    abs_mag: np.ndarray
    deceleration: np.ndarray
    mass_loss_rate: np.ndarray
    v_h: np.ndarray
    v_v: np.ndarray
    termination: str
    params: MeteoroidParams
    settings: AblationSettings
    atmosphere_source: str = field(default="")
    n_substeps: int = 0

    def __len__(self) -> int:
        return self.time.shape[0]

    @property
    def lag(self) -> np.ndarray:
        """Length behind a body at constant v_inf, ``v_inf t - length`` [m]."""
        return self.params.v_inf * self.time - self.length

    @property
    def peak_magnitude(self) -> float:
        """Brightest absolute magnitude."""
        return float(np.min(self.abs_mag))

    @property
    def peak_height(self) -> float:
        """Height of the brightest point [m]."""
        return float(self.height[np.argmin(self.abs_mag)])

    def luminous(self, mag_limit: float) -> np.ndarray:
        """Boolean mask of the rows brighter than (or at) ``mag_limit``."""
        return self.abs_mag <= mag_limit

    def begin_height(self, mag_limit: float) -> float:
        """Height [m] where abs_mag first reaches mag_limit (linear in magnitude between rows;
        NaN if never)."""
        idx = np.flatnonzero(self.luminous(mag_limit))
        if idx.size == 0:
            return math.nan
        return self._crossing(idx[0], idx[0] - 1, mag_limit)

    def end_height(self, mag_limit: float) -> float:
        """Height [m] where abs_mag last leaves mag_limit (NaN if never)."""
        idx = np.flatnonzero(self.luminous(mag_limit))
        if idx.size == 0:
            return math.nan
        return self._crossing(idx[-1], idx[-1] + 1, mag_limit)

    def _crossing(self, i_in: int, i_out: int, mag_limit: float) -> float:
        if not (0 <= i_out < len(self)) or not np.isfinite(self.abs_mag[i_out]):
            return float(self.height[i_in])
        m_in, m_out = self.abs_mag[i_in], self.abs_mag[i_out]
        f = (mag_limit - m_in) / (m_out - m_in) if m_out != m_in else 0.0
        return float(self.height[i_in] + f * (self.height[i_out] - self.height[i_in]))


@njit(cache=True)
def _rk4_step(s, h, vh, vv, m, T, k1, dt, p, h0, dh, coeffs):
    """One classical RK4 step on the full state; k1 holds the rates at the start."""
    half = 0.5 * dt
    k2 = _rates(h + half * k1[1], vh + half * k1[2], vv + half * k1[3], m + half * k1[4],
                T + half * k1[5], p, h0, dh, coeffs)
    k3 = _rates(h + half * k2[1], vh + half * k2[2], vv + half * k2[3], m + half * k2[4],
                T + half * k2[5], p, h0, dh, coeffs)
    k4 = _rates(h + dt * k3[1], vh + dt * k3[2], vv + dt * k3[3], m + dt * k3[4],
                T + dt * k3[5], p, h0, dh, coeffs)
    w = dt / 6.0
    return (s + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            h + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            vh + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            vv + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            m + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            T + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]))


@njit(cache=True)
def _stiffness(m, T, k1, p):
    """Largest local decay rate [1/s] of the heat balance, mass loss and drag (Jacobian diagonal).

    The thermal rate grows like m^(-1/3) as the body shrinks; at dt = 1 ms it passes RK4's
    stability limit (|lambda dt| < 2.8) in the last per mille of the mass.
    """
    if m <= 0.0:
        return 0.0
    te = max(T, 1.0)
    v23 = (m / p[_P_RHO]) ** (2.0 / 3.0)
    mloss = k1[7]
    lam_t = 0.0
    if p[_P_ABL] == 0.0:
        lam_t = (16.0 * SIGMA_SB * p[_P_EPS] * v23 * te ** 3
                 + p[_P_Q] * mloss * (p[_P_B] / (te * te) - 0.5 / te)) / (p[_P_CP] * m)
    lam_m = (2.0 / 3.0) * mloss / m
    lam_v = 2.0 * k1[6] / k1[0]
    return max(abs(lam_t), lam_m, lam_v)


@njit(cache=True)
def _integrate(y0, p, dt, h0, dh, coeffs, lims, max_steps, cap, lam_dt_max):
    """RK4 from y0 = (s, h, vh, vv, m, T) on the grid t_k = k dt.

    A step whose stiffness estimate lambda exceeds lam_dt_max / dt is split into
    ceil(lambda dt / lam_dt_max) equal RK4 sub-steps (at most 4096); the output grid is unchanged.
    lims = (h_top, h_cold, T_cold, m_min, h_min, v_min).
    Returns (rows, reason_code, n_substeps_total); rows columns: t, s, h, v, m, T, I, a_d, |mdot|,
    vh, vv.
    """
    h_top, h_cold, t_cold = lims[0], lims[1], lims[2]
    m_min, h_min, v_min = lims[3], lims[4], lims[5]
    tau = p[_P_TAU]
    lum_mode = p[_P_LUM]
    always_cold_stop = p[_P_COLD] == 1.0
    out = np.empty((cap, _NCOL))
    s, h, vh, vv, m, T = y0[0], y0[1], y0[2], y0[3], y0[4], y0[5]
    k1 = _rates(h, vh, vv, m, T, p, h0, dh, coeffs)
    n = 0
    step = 0
    reason = 0
    n_sub_total = 0
    was_hot = T >= t_cold
    while True:
        # record the current state; k1 holds its rates
        if n == out.shape[0]:
            bigger = np.empty((2 * out.shape[0], _NCOL))
            bigger[:n] = out[:n]
            out = bigger
        v = k1[0]
        if lum_mode == 0.0:
            decel = k1[6]
        elif lum_mode == 1.0:
            decel = k1[8]
        else:
            decel = 0.0
        out[n, 0] = step * dt
        out[n, 1] = s
        out[n, 2] = h
        out[n, 3] = v
        out[n, 4] = m
        out[n, 5] = T
        out[n, 6] = tau * (0.5 * k1[7] * v * v + m * v * decel)
        out[n, 7] = k1[6]
        out[n, 8] = k1[7]
        out[n, 9] = vh
        out[n, 10] = vv
        n += 1
        if reason != 0:
            break
        if step >= max_steps:
            reason = 7
            break
        lam_dt = _stiffness(m, T, k1, p) * dt
        n_sub = 1
        if lam_dt > lam_dt_max:
            n_sub = min(int(math.ceil(lam_dt / lam_dt_max)), 4096)
        if n_sub == 1:
            s_n, h_n, vh_n, vv_n, m_n, T_n = _rk4_step(s, h, vh, vv, m, T, k1, dt, p, h0, dh,
                                                       coeffs)
        else:
            sub = dt / n_sub
            s_n, h_n, vh_n, vv_n, m_n, T_n = s, h, vh, vv, m, T
            kk = k1
            for _ in range(n_sub):
                s_n, h_n, vh_n, vv_n, m_n, T_n = _rk4_step(s_n, h_n, vh_n, vv_n, m_n, T_n, kk,
                                                           sub, p, h0, dh, coeffs)
                if not (m_n > 0.0):
                    break
                kk = _rates(h_n, vh_n, vv_n, m_n, T_n, p, h0, dh, coeffs)
            n_sub_total += n_sub
        step += 1
        finite = (math.isfinite(s_n) and math.isfinite(h_n) and math.isfinite(vh_n)
                  and math.isfinite(vv_n) and math.isfinite(m_n) and math.isfinite(T_n))
        if not finite:
            reason = 4
            break
        if m_n <= 0.0:
            # the body vanished inside this step: stop without recording a negative mass
            reason = 1
            break
        s, h, vh, vv, m, T = s_n, h_n, vh_n, vv_n, m_n, T_n
        k1 = _rates(h, vh, vv, m, T, p, h0, dh, coeffs)
        was_hot = was_hot or T >= t_cold
        if m <= max(m_min, k1[7] * dt):
            reason = 1
        elif h < h_cold and T < t_cold and (was_hot or always_cold_stop):
            reason = 2
        elif h > h_top:
            reason = 3
        elif h < h_min:
            reason = 5
        elif k1[0] < v_min:
            reason = 6
    return out[:n], reason, n_sub_total


def _param_vector(pm: MeteoroidParams, st: AblationSettings) -> np.ndarray:
    mu = pm.mu_amu * AMU
    p = np.empty(_N_P)
    p[_P_RHO] = pm.density
    p[_P_Q] = pm.q
    p[_P_A] = pm.shape_factor
    p[_P_GAMMA] = pm.drag_coeff
    p[_P_LAMBDA] = pm.heat_transfer_coeff
    p[_P_PREF] = pm.psi * P_SURFACE * math.sqrt(mu / (2.0 * math.pi * K_BOLTZMANN))
    p[_P_B] = pm.q * mu / K_BOLTZMANN
    p[_P_INV_TB] = 1.0 / pm.T_boil
    p[_P_CP] = pm.c_p
    p[_P_EPS] = pm.emissivity
    p[_P_TA] = pm.T_a
    p[_P_TAU] = pm.lum_eff
    p[_P_CURV] = _CURVATURE[st.curvature]
    p[_P_LUM] = _LUM_DECEL[st.luminosity_decel]
    p[_P_COLD] = _COLD_STOP[st.cold_stop]
    p[_P_G] = st.g0
    p[_P_ABL] = _ABLATION[st.ablation]
    return p


def simulate_ablation(params: MeteoroidParams, atmosphere: AtmosphereTable | None = None, *,
                      settings: AblationSettings | None = None) -> AblationResult:
    """Integrate the single-body ablation model for one meteoroid.

    Args:
        params: meteoroid and physical constants.
        atmosphere: air density table; default
            :func:`bayesmeteor.models.atmosphere.default_atmosphere` (WMPL's polynomial, as in
            WMPL's shower simulator). Use :meth:`AtmosphereTable.from_msis` for a given place
            and time.
        settings: step and termination settings (default :class:`AblationSettings`).

    Returns:
        :class:`AblationResult` with one row per step.
    """
    if not isinstance(params, MeteoroidParams):
        raise ValidationError(f"params must be a MeteoroidParams, got {type(params).__name__}")
    st = AblationSettings() if settings is None else settings
    atm = default_atmosphere() if atmosphere is None else atmosphere
    if not isinstance(atm, AtmosphereTable):
        raise ValidationError(f"atmosphere must be an AtmosphereTable, got {type(atm).__name__}")
    t_init = params.T_a if params.T_init is None else params.T_init
    z = params.zenith_angle
    y0 = np.array([0.0, st.h_init, params.v_inf * math.sin(z), -params.v_inf * math.cos(z),
                   params.mass, t_init])
    lims = np.array([st.h_top, st.h_cold, params.T_a + st.dT_cold, st.m_min, st.h_min, st.v_min])
    # first guess of the row count: straight flight down to 60 km, doubled on demand
    path = max(st.h_init - 60.0e3, 1.0e3) / max(math.cos(z), 0.05)
    cap = int(min(st.max_steps + 1, 200_000, 1.2 * path / params.v_inf / st.dt + 64))
    if st.integrator == "dopri5":
        atol = np.array([1e-7, 1e-7, 1e-7, 1e-7, 1e-10 * params.mass, 1e-6])
        rows, code, n_sub = integrate_polar(y0, _param_vector(params, st), st.dt, atm.h0,
                                            atm.dh, atm.coeffs, lims, int(st.max_steps),
                                            max(cap, 16), st.rtol, atol)
    else:
        rows, code, n_sub = _integrate(y0, _param_vector(params, st), st.dt, atm.h0, atm.dh,
                                       atm.coeffs, lims, int(st.max_steps), max(cap, 16),
                                       st.stiff_lambda_dt)
    cols = [np.ascontiguousarray(rows[:, j]) for j in range(_NCOL)]
    t, s, h, v, m, temp, lum, a_d, mloss, vh, vv = cols
    with np.errstate(divide="ignore"):
        mag = np.where(lum > 0, -2.5 * np.log10(np.where(lum > 0, lum, 1.0) / params.P0m), np.inf)
    return AblationResult(
        time=t, height=h, length=s, speed=v, mass=m, temperature=temp, luminosity=lum,
        abs_mag=mag, deceleration=a_d, mass_loss_rate=mloss, v_h=vh, v_v=vv,
        termination=_REASONS[code], params=params, settings=st, atmosphere_source=atm.source,
        n_substeps=int(n_sub),
    )
