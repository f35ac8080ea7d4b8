"""Pointwise log-likelihood of the ablation model (:mod:`.ablation`): the hook of model comparison
(:mod:`bayesmeteor.inference.likelihoods.base`, :mod:`bayesmeteor.inference.compare`).

Per draw (rows of ``thetas``, the ablation model's ``param_names`` order), from the same residual
kernel as the likelihood (:func:`.ablation_kernel.ablation_residuals`):

* ``astrometry`` (n_draws, n_rays): the log density of each ray's two angular residual
  components (d = 2; Gaussian with the station's scale, or Student-t), the same values as the
  MPF models' pointwise term, so that the angles of the ablation model and of the kinematic
  models are compared on the same data;
* ``photometry``: the magnitude terms, a second variable (dim ``mag_point``): with the
  photometric-energy likelihood (``magnitude_noise="energy"``, the default) the stations'
  summed light enters as one joint density (the model error common to the stations couples
  them), so the variable has one column (``"energy"``); with ``"white"`` one column per
  magnitude frame. Not comparable with the other models (which do not predict magnitudes).

The sum over both variables is :func:`.ablation_kernel.ablation_loglike_packed`, up to
rounding; rows outside the support (or where the integration fails) are -inf.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayesmeteor.inference.likelihoods.ablation_kernel import (
    _energy_loglike,
    _unpack,
    ablation_residuals,
)
from bayesmeteor.inference.likelihoods.noise import _t_const

__all__ = ["ablation_pointwise_packed_many", "n_photometry_terms"]

_LOG_2PI = math.log(2.0 * math.pi)


@njit(cache=True)
def n_photometry_terms(it) -> int:
    """Columns of the ``photometry`` variable: 0 (no magnitudes), 1 (energy) or n_mag."""
    nm, mag_mode = it[10], it[14]
    if nm == 0:
        return 0
    return 1 if mag_mode == 1 else nm


@njit(cache=True)
def ablation_pointwise_packed_many(thetas, fl, it):
    """``(astrometry (nd, n), photometry (nd, n_photometry_terms))`` of every row of
    ``thetas`` (module docstring), on the arrays of :func:`.ablation_kernel.pack`."""
    n, M, nm, Mm = it[0], it[1], it[10], it[11]
    i_sig, i_sigm, family, mag_mode = it[3], it[4], it[5], it[14]
    nu = fl[5]
    (_, _, _, _, sig_fixed, sigm_fixed, _, _, _, _, _, scale, _, _, _, _, _, mag_obs, _, _,
     station, _, mag_row, mag_sidx, mag_w) = _unpack(fl, it)
    nd = thetas.shape[0]
    npt = n_photometry_terms(it)
    ast = np.full((nd, n), -np.inf)
    pho = np.full((nd, npt), -np.inf)
    res = np.empty((n, 2))
    mres = np.empty(nm)
    sigma = np.empty(M)
    sigm = np.empty(Mm)
    n_sta = 0
    for j in range(M):
        n_sta += 1 if mag_sidx[j] >= 0 else 0
    c2 = _t_const(nu, 2)
    c1 = _t_const(nu, 1)
    for i in range(nd):
        theta = thetas[i]
        ok = True
        for j in range(M):
            sigma[j] = theta[i_sig + j] if i_sig >= 0 else sig_fixed[j]
            if not (sigma[j] > 0.0) or math.isinf(sigma[j]):
                ok = False
        for j in range(Mm):
            sigm[j] = theta[i_sigm + j] if i_sigm >= 0 else sigm_fixed[j]
            if not (sigm[j] > 0.0) or math.isinf(sigm[j]):
                ok = False
        if not ok or ablation_residuals(theta, fl, it, res, mres) != 0:
            continue
        for k in range(n):
            s = sigma[station[k]] * scale[k]
            q = (res[k, 0] ** 2 + res[k, 1] ** 2) / (s * s)
            if family == 0:
                v = -_LOG_2PI - 2.0 * math.log(s) - 0.5 * q
            else:
                v = c2 - 2.0 * math.log(s) - 0.5 * (nu + 2.0) * math.log1p(q / nu)
            ast[i, k] = v if v == v else -np.inf
        if npt == 0:
            continue
        if mag_mode == 1:
            pho[i, 0] = _energy_loglike(mres, mag_obs, mag_row, station, mag_sidx, mag_w,
                                        n_sta)
        else:
            for m in range(nm):
                s = sigm[mag_sidx[station[mag_row[m]]]]
                z = mres[m] * mres[m] / (s * s)
                if family == 0:
                    v = -0.5 * _LOG_2PI - math.log(s) - 0.5 * z
                else:
                    v = c1 - math.log(s) - 0.5 * (nu + 1.0) * math.log1p(z / nu)
                pho[i, m] = v if v == v else -np.inf
    return ast, pho
