"""Right-hand side of the single-body equations (drag, ablation, heat balance, luminosity
inputs) shared by the simulator's fixed-step integrator (:mod:`bayesmeteor.models.ablation`)
and the adaptive one of the ablation likelihood (:mod:`bayesmeteor.models.single_body`).

State: path length ``s`` (m), height ``h`` (m), horizontal and vertical speeds ``vh, vv``
(m/s, the flight plane of a locally flat or curved Earth), mass ``m`` (kg) and surface
temperature ``T`` (K); ``p`` the parameter vector laid out by the ``_P_*`` indices (filled by
:func:`bayesmeteor.models.ablation._param_vector`); the air density from the atmosphere table
``(h0, dh, coeffs)`` of :mod:`bayesmeteor.models.atmosphere`.
"""

from __future__ import annotations

import math

from numba import njit

from bayesmeteor.models.atmosphere import table_log_density

__all__ = ["K_BOLTZMANN", "AMU", "SIGMA_SB", "P_SURFACE", "G0", "R_EARTH", "rates"]

K_BOLTZMANN = 1.380649e-23  # J/K
AMU = 1.66053906660e-27  # kg (WMPL uses the proton mass, 0.7 % heavier)
SIGMA_SB = 5.670374419e-8  # W/(m^2 K^4)
P_SURFACE = 101325.0  # Pa, Clausius-Clapeyron reference pressure at T_boil
G0 = 9.81  # m/s^2
R_EARTH = 6367888.0  # m, WMPL's value (Earth radius at 43.9 deg latitude)

# ---- numba kernels -------------------------------------------------------------------------------
# parameter vector layout
_P_RHO, _P_Q, _P_A, _P_GAMMA, _P_LAMBDA, _P_PREF, _P_B, _P_INV_TB = 0, 1, 2, 3, 4, 5, 6, 7
_P_CP, _P_EPS, _P_TA, _P_TAU, _P_CURV, _P_LUM, _P_COLD = 8, 9, 10, 11, 12, 13, 14
_P_G, _P_ABL = 15, 16
_N_P = 17
# output columns
_NCOL = 11  # t, s, h, v, m, T, I, a_d, |mdot|, vh, vv


@njit(cache=True)
def rates(h, vh, vv, m, T, p, h0, dh, coeffs):
    """Time derivatives (ds, dh, dvh, dvv, dm, dT) plus a_d, |dm/dt| and |dv/dt vector|."""
    v = math.sqrt(vh * vh + vv * vv)
    rho_a = math.exp(table_log_density(h, h0, dh, coeffs))
    r = R_EARTH + h
    g = p[_P_G] * (R_EARTH / r) ** 2
    if m > 0.0 and p[_P_ABL] == 1.0:
        # classical constant-sigma ablation: all the heat flux ablates, no heat balance
        area = p[_P_A] * (m / p[_P_RHO]) ** (2.0 / 3.0)
        a_d = p[_P_GAMMA] * area * rho_a * v * v / m
        mloss = p[_P_LAMBDA] * area * rho_a * v * v * v / (2.0 * p[_P_Q])
        dT = 0.0
    elif m > 0.0:
        v23 = (m / p[_P_RHO]) ** (2.0 / 3.0)
        area = p[_P_A] * v23
        a_d = p[_P_GAMMA] * area * rho_a * v * v / m
        te = max(T, 1.0)  # guards RK4 stages in pathological cases
        mloss = area * p[_P_PREF] * math.exp(p[_P_B] * (p[_P_INV_TB] - 1.0 / te)) / math.sqrt(te)
        ta = p[_P_TA]
        heat = (area * p[_P_LAMBDA] * rho_a * v * v * v * 0.5
                - 4.0 * SIGMA_SB * p[_P_EPS] * v23 * (te ** 4 - ta ** 4)
                - p[_P_Q] * mloss)
        dT = heat / (p[_P_CP] * m)
    else:
        a_d = 0.0
        mloss = 0.0
        dT = 0.0
    curv = p[_P_CURV]
    if curv == 1.0:
        c = vh / r
    elif curv == 2.0:
        c = v / r
    else:
        c = 0.0
    dvv = -g - a_d * vv / v + c * vh
    dvh = -a_d * vh / v - c * vv
    return v, vv, dvh, dvv, -mloss, dT, a_d, mloss, math.sqrt(dvv * dvv + dvh * dvh)
