"""Flexible-kinematics likelihood ``"flexible"``: the MPF model of the lines of sight with the
along-track length a smooth monotone function of time instead of a parametric law, for meteors
none of the parametric models (``mpf-const``, ``mpf-linear``, ``mpf-exp``) fits: the Bayesian
counterpart of the Monte Carlo solver's model-free speed.

Model (frame GCRS, m, s, rad): the MPF kernel (:mod:`bayesmeteor.models.mpf`, reused unchanged:
the residuals, the moving stations, the clock offsets, the integrated gravity drop) with the
``spline`` law of :mod:`bayesmeteor.models.kinematics`: the deceleration ``a(tau) >= 0`` (m/s^2,
``tau`` model time from ``t_ref``) is piecewise linear between its values ``a_k`` at ``K``
knots spread evenly over the observed model times (``n_knots``, default 5; constant after the
last, zero before the first), so the speed ``v(tau) = v - int a`` never increases, the lag
behind constant speed is non-decreasing and convex, and ``L(tau) = v tau - lag(tau)``.

Parameters (``param_names``)
----------------------------
``xi, eta, x, y, z``, ``dt_<station>``, ``sigma_<station>``
    As the MPF models (:mod:`.kinematic`).
``v_mean`` (m/s)
    Slope of the least-squares line of the modelled path through the observed times (the mean
    observed speed), with ``z`` placing that line: the path over the observed times is that
    line plus the lag's residual about its line (:func:`~.kinematic.phys_of_theta`), so the
    geometry and the mean speed do not move with the deceleration.
``lag`` (m)
    The RMS over the observed times of the lag about its least-squares line: the amount of
    deceleration the data see (the ``lag`` of ``mpf-linear``/``mpf-exp``). Its Fisher
    information hardly depends on the shape, so an unresolved deceleration leaves the shape at
    its prior instead of making a funnel.
``e_1 .. e_{K-1}`` (1)
    The shape: standardised innovations of a random walk of ``ln a`` over the knots (the
    non-centred form of the smoothness prior): ``u_k = exp(step r_k)``, ``r_0 = 0``, ``r_k =
    r_{k-1} + e_k``, ``step = smoothness / sqrt(K - 1)``; the knot decelerations are
    ``a_k = lag u_k / rho(u)`` with ``rho(u)`` the lag RMS of the shape ``u``
    (:func:`~.kinematic.spline_decelerations`).

Priors (defaults; :meth:`FlexibleModel.core_priors`): ``e_k ~ N(0, 1)``, i.e. a Gaussian random
walk of ln(deceleration) whose change between the first and the last knot has the standard
deviation ``smoothness`` (e-folds, default 4: an exponential growth of the deceleration by
e^8 over the span, as for a fast meteor entering dense air, is 2 sigma; a deceleration that
falls as fast is as likely: the prior does not say which way it goes). ``smoothness`` is a
fixed hyperparameter: the data of a ~30-point meteor resolve one or two kinematic degrees of
freedom, so a sampled scale would follow its prior, and its funnel would slow the ensemble
sampler. ``lag`` uniform on ``[0, lag_max]`` as the MPF models (the lag RMS of the constant
deceleration ``decel_max``, default 20 v / span, over the span), so that the decelerating
models of a comparison share the prior on how much deceleration there is; ``v_mean`` uniform
1-73 km/s (or ``v_bounds``); the rest as the MPF models. A constant speed is ``lag = 0``
(then the shape follows its prior).

Start (Laplace): the ``mpf-linear`` point solution (its rays, offsets, reference time, gravity
and outlier mask), its lag and (floored) deceleration at the knots as the first guess, then a
least-squares fit of the posterior mode (the residuals scaled by the nominal noise and the
Gaussian priors as pseudo-residuals, ``lag >= 0``; :func:`scipy.optimize.least_squares`) and
the Fisher information there.

Derived (per draw): the :data:`~.base.DERIVED_NAMES` (``v_init`` is the speed at the begin
station's first frame), ``decel`` (m/s^2, the knot decelerations, dims ``(chain, draw,
decel_dim_0)``), ``lag`` (m, the RMS of the lag about its line over the observed times: the
``lag`` parameter of ``mpf-linear``/``mpf-exp``), ``v_end`` (km/s, the speed at the last used
point).
"""

from __future__ import annotations

import math

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.likelihoods.base import DERIVED_NAMES
from bayesmeteor.inference.likelihoods.geometric import RayModel
from bayesmeteor.inference.likelihoods.kinematic import (
    KIN_SPLINE,
    MPFModel,
    begin_states,
    spline_decelerations,
)
from bayesmeteor.inference.priors import Normal, Uniform
from bayesmeteor.models.kinematics import spline_lag, spline_model

__all__ = ["FlexibleModel", "DEFAULT_KNOTS", "DEFAULT_SMOOTHNESS"]

DEFAULT_KNOTS = 5
"""Knots of the deceleration (evenly over the observed model times)."""
DEFAULT_SMOOTHNESS = 4.0
"""Prior sd (e-folds) of the change of ln(deceleration) from the first to the last knot."""
_E_CLIP = 3.0


class FlexibleModel(MPFModel):
    """The flexible-kinematics likelihood (module docstring).

    Parameters
    ----------
    event : bayesmeteor.Event
    point : Solution, optional
        The classical ``mpf-linear`` solution (computed if not given, with ``solver_options``).
    n_knots : int
        Knots of the deceleration (>= 2, default 5).
    smoothness : float
        Prior sd (e-folds) of the change of ln(deceleration) over the span (default 4).
    decel_max : float, optional
        The deceleration (m/s^2) whose lag RMS over the span bounds the ``lag`` prior
        (default 20 v / span, as the MPF models).
    v_bounds : (lo, hi), optional
        Bounds (m/s) of the uniform ``v_mean`` prior (default 1 km/s .. 73 km/s).
    noise, nu, noise_scales, sigma_arcsec, sigma_log, max_line_offset_m :
        As the MPF models.
    """

    name = "flexible"
    _method = "mpf-linear"
    OPTIONS = RayModel.OPTIONS | {"v_bounds": None, "decel_max": None,
                                  "n_knots": DEFAULT_KNOTS, "smoothness": DEFAULT_SMOOTHNESS}
    derived_units = dict(DERIVED_NAMES) | {"decel": "m/s^2", "v_end": "km/s"}

    def __init__(self, event, *, point=None, solver_options=None, v_bounds=None,
                 decel_max=None, n_knots=DEFAULT_KNOTS, smoothness=DEFAULT_SMOOTHNESS,
                 **options):
        self._check_options(options)
        if isinstance(n_knots, bool) or not float(n_knots).is_integer() or int(n_knots) < 2:
            raise ValidationError(f"flexible: n_knots = {n_knots!r} must be an integer >= 2")
        self.n_knots = int(n_knots)
        if not (math.isfinite(float(smoothness)) and float(smoothness) > 0):
            raise ValidationError(f"flexible: smoothness = {smoothness!r} (e-folds) must be "
                                  "positive")
        self.smoothness = float(smoothness)
        sol = point if point is not None else self.compute_point(event, solver_options)
        self.v_bounds = v_bounds
        self.decel_max = decel_max
        self._setup_mpf(event, sol, options)

    # kinematics
    def _kinematic_law(self):
        K = self.n_knots
        names = ("v_mean", "lag") + tuple(f"e_{k}" for k in range(1, K))
        return spline_model(K), KIN_SPLINE, names, ("m/s", "m") + ("1",) * (K - 1)

    def _kinematic_start(self, k, tau):
        K = self.n_knots
        lo, hi = self.tau_range
        self.knots = np.linspace(lo, hi, K)
        h = (hi - lo) / (K - 1) if hi > lo else 1e-3
        self.step = self.smoothness / math.sqrt(K - 1)
        # the lines c_k + beta_k tau of the unit lags of the knots over the observed times,
        # their residuals and the residuals' Gram matrix (the lag RMS of any shape)
        tbar = float(tau.mean())
        stt = max(float(np.sum((tau - tbar) ** 2)), 1e-300)
        grid = np.array([0.0, lo, h] + [0.0] * K)
        S = np.empty((tau.size, K))
        for j in range(K):
            q = grid.copy()
            q[3 + j] = 1.0
            S[:, j] = [spline_lag(float(t), q)[0] for t in tau]
        beta = (tau - tbar) @ S / stt
        c = S.mean(axis=0) - beta * tbar
        resid = S - (c[None, :] + beta[None, :] * tau[:, None])
        gram = resid.T @ resid / tau.size
        kaux = np.ascontiguousarray(np.concatenate([[K, self.step, lo, h], gram.ravel(), c,
                                                    beta]))
        # first guess: the mpf-linear lag, and its deceleration at the knots as the shape
        # (floored at 1e-3 of its largest: ln a cannot be -inf), clipped to the prior's range
        v0 = float(k["v_m_s"])
        a1, t0 = max(float(k["a1_m_s2"]), 0.0), float(k["t0_model_s"])
        a = np.where(self.knots > t0, 1.0, 1e-3)
        e = np.clip(np.diff(np.log(a)) / self.step, -_E_CLIP, _E_CLIP)
        th = np.zeros(7 + K)
        th[6] = 1.0
        th[7:6 + K] = e
        u = np.empty(K)
        spline_decelerations(th, kaux, u)          # unit-lag shape
        lin_lag = a1 * float(np.sqrt(np.mean((np.maximum(tau - t0, 0.0) ** 2 / 2.0
                                              - _line_fit(tau, np.maximum(tau - t0, 0.0) ** 2
                                                          / 2.0)) ** 2)))
        v_mean = float(v0 - lin_lag * np.sum(u * beta))
        z0 = float(lin_lag * np.sum(u * c))
        return kaux, [v_mean, lin_lag] + list(e), z0

    def _before_noise(self):
        """Posterior mode from the first guess (module docstring): least squares on the
        residuals scaled by the nominal noise (the first guess's RMS where none is known) and
        the Gaussian priors' pseudo-residuals, ``0 <= lag <= lag_max``; the first guess is
        kept if the fit fails or leaves the prior's support."""
        from scipy.optimize import least_squares

        K = self.n_knots
        x0 = self._core0.copy()
        q = np.sum(self.core_residuals(x0) ** 2, axis=1) / self.scale ** 2
        sig = np.array([self._nominal[j] if np.isfinite(self._nominal[j]) else
                        math.sqrt(np.mean(q[self.station == j]) / 2.0)
                        for j in range(len(self.station_ids))])
        w = 1.0 / (np.maximum(sig, 1e-12)[self.station] * self.scale)

        def fun(core):
            r = self.core_residuals(core) * w[:, None]
            if not np.all(np.isfinite(r)):
                return np.full(r.size + K - 1, 1e6)
            return np.concatenate([r.ravel(), core[7:6 + K]])

        lo = np.full(x0.size, -np.inf)
        hi = np.full(x0.size, np.inf)
        lo[6], hi[6] = 0.0, self.lag_max
        x0[6] = min(max(x0[6], 0.0), self.lag_max)
        f0 = fun(x0)
        try:
            res = least_squares(fun, x0, method="trf", bounds=(lo, hi),
                                x_scale=self.core_steps() * 1e3, max_nfev=50 * x0.size)
        except (ValueError, np.linalg.LinAlgError):   # keep the first guess
            return
        if np.all(np.isfinite(res.x)) and 2.0 * res.cost < float(f0 @ f0) \
                and self._inside(res.x):
            # the residuals are smooth through lag = 0 (a negative lag is an acceleration),
            # so the Laplace differences need no room inside the support
            self._core0 = res.x

    def _inside(self, core) -> bool:
        pri = self.core_priors()
        for name, val in zip(self._core_names, core):
            p = pri.get(name)
            if p is not None and not np.isfinite(p.log_prob(np.array(val))):
                return False
        return True

    def core_steps(self):
        K = self.n_knots
        return np.array([1e-8, 1e-8, 1e-2, 1e-2, 1e-2, 1e-2, 1e-3] + [1e-4] * (K - 1)
                        + [1e-6] * self.free.size)

    def core_priors(self):
        out = super().core_priors()
        out["lag"] = Uniform(0.0, self.lag_max)
        for k in range(1, self.n_knots):
            out[f"e_{k}"] = Normal(0.0, 1.0)
        return out

    def decelerations(self, theta_samples) -> np.ndarray:
        """Knot decelerations (n, K), m/s^2, of the draws."""
        th = np.atleast_2d(np.asarray(theta_samples, float))
        out = np.empty((th.shape[0], self.n_knots))
        for i in range(th.shape[0]):
            spline_decelerations(np.ascontiguousarray(th[i]), self.kaux, out[i])
        return out

    # derived
    def derived(self, theta_samples):
        th = np.ascontiguousarray(np.atleast_2d(np.asarray(theta_samples, float)))
        d = self.data
        X, R, v, tb, kin = begin_states(th, self.frame, self.kin_code, self.n_kin, self.kaux,
                                        self.free, self.dt_fixed, d.model_id, d.t_ref,
                                        self.t_raw_begin, self.begin_station, d.gm, d.gfactor,
                                        d.gmode)
        out = orbit_quantities_of(self, X, R, v)
        a = kin[:, 3:]
        out["decel"] = a
        lost = (a[:, :-1] + a[:, 1:]).sum(axis=1) * 0.5 * self.kaux[3]
        out["v_end"] = (kin[:, 0] - lost) / 1e3
        return out

    def metadata(self):
        return super().metadata() | {
            "n_knots": self.n_knots, "knots_model_s": self.knots,
            "smoothness_e_folds": self.smoothness, "random_walk_step": self.step,
            "lag_max_m": self.lag_max}


def orbit_quantities_of(model, X, R, v) -> dict:
    """The derived orbit quantities of an MPF-type model's begin states (one ephemeris epoch,
    the point solution's begin time, as :meth:`MPFModel.derived`)."""
    from bayesmeteor.inference.likelihoods.derived import orbit_quantities

    return orbit_quantities(model.event.reference_utc, X, R, v, model.t_begin_point)


def _line_fit(t, y):
    """The least-squares line of ``y`` against ``t`` at ``t``."""
    A = np.column_stack([np.ones_like(t), t])
    return A @ np.linalg.lstsq(A, y, rcond=None)[0]
