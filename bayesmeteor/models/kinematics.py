"""Along-track length models L(t) shared by the simulator, the MPF solvers and the likelihoods.

All quantities are SI: time ``t`` in s, length ``L`` in m, speed ``v`` in m/s; the unit of each
deceleration parameter is given per model below. ``t`` is model time relative to the reference
point (the state vector), so the meteor position is ``X(t) = P0 - R_hat * L(t)`` (plus gravity
drop), with ``R_hat`` the unit vector towards the radiant.

Models (Gural 2012 numbering where it exists; ``tau_p = max(0, t - t0)``):

==========  ======================  ==========================  ======================
name        parameters (units)      L(t)                        v(t)
==========  ======================  ==========================  ======================
constant    v [m/s]                 v t                         v
linear      v, a1 [m/s^2], t0 [s]   v t - a1 tau_p^2 / 2        v - a1 tau_p
quadratic   v, a1, a2 [m/s^3], t0   linear + a2 tau_p^3 / 3     linear + a2 tau_p^2
exp         v, a1 [m], a2 [1/s]     v t - a1 (exp(a2 t) - 1)    v - a1 a2 exp(a2 t)
exp_gural   v, a1 [m], a2 [1/s]     v t - a1 exp(a2 t)          v - a1 a2 exp(a2 t)
spline      v, t_0 [s], h [s],      v t - D(t)                  v - A(t)
            a_0..a_{K-1} [m/s^2]
==========  ======================  ==========================  ======================

``spline`` (the monotone law of the flexible likelihood; :func:`spline_model` makes one for
``K >= 2`` knots): the deceleration ``a(t) >= 0`` is piecewise linear between its values
``a_k`` at the knots ``t_k = t_0 + k h``, zero before ``t_0`` and ``a_{K-1}`` after the last
knot; ``A(t) = int_{t_0}^t a`` is the speed lost and ``D(t) = int_{t_0}^t (t - u) a(u) du``
the lag behind the constant speed ``v`` (the speed before ``t_0``). With every ``a_k >= 0``
the speed never increases and the lag is non-decreasing and convex. ``t_0`` and ``h`` are the
fixed knot grid carried in the parameter vector (not fitted: their Jacobian columns are zero);
L(0) = -D(0) is not 0 unless ``t_0 >= 0``. The law is not in :data:`MODELS` (its number of
parameters depends on ``K``).

Jacchia/Whipple exponential: Gural's MPF code and WMPL's simulator (``JacchiaVelocity``) use
``exp_gural``, whose L(0) = -a1: the meteor at t = 0 is *not* at the reference point, which shifts
the reported state vector by a1 along the track and couples a1 to the along-track position of P0.
``exp`` (the default exponential, and the one to use for new fits) subtracts the constant so that
L(0) = 0 and the reference point is on the trajectory at t = 0; its speed is identical, so v is
still the speed at t -> -inf (v_inf). ``exp_gural`` is kept to reproduce the Gural/WMPL numbers.

Parameters are used as given (Gural takes absolute values inside the model); callers constrain the
signs (a1 >= 0, a2 >= 0 for physical deceleration). ``linear`` and ``quadratic`` are C1 in t at the
onset t0 (L and v are continuous, the acceleration jumps by a1).

Kernels are numba ``@njit(cache=True)`` functions. ``length_*`` and ``speed_*`` accept a float or a
1-D float array ``t`` (numba compiles one specialisation each). ``jac_length_*`` and
``jac_speed_*`` take a 1-D array and return the (len(t), n_params) Jacobian with respect to the
parameters in the order of the table. ``length_by_id`` / ``speed_by_id`` dispatch on an integer
model id with a parameter array, for numba callers. Python callers use :func:`get_model`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from bayesmeteor.errors import ValidationError

__all__ = [
    "KinematicModel",
    "MODELS",
    "MODEL_IDS",
    "get_model",
    "length_constant",
    "speed_constant",
    "jac_length_constant",
    "jac_speed_constant",
    "length_linear",
    "speed_linear",
    "jac_length_linear",
    "jac_speed_linear",
    "length_quadratic",
    "speed_quadratic",
    "jac_length_quadratic",
    "jac_speed_quadratic",
    "length_exp",
    "speed_exp",
    "jac_length_exp",
    "jac_speed_exp",
    "length_exp_gural",
    "jac_length_exp_gural",
    "length_by_id",
    "speed_by_id",
    "spline_model",
    "spline_lag",
    "length_spline",
    "speed_spline",
    "jac_length_spline",
    "ID_SPLINE",
]

# Integer ids for numba dispatch: 0-3 follow the Gural C code's numbering.
ID_CONSTANT = 0
ID_LINEAR = 1
ID_QUADRATIC = 2
ID_EXP_GURAL = 3
ID_EXP = 4
ID_SPLINE = 5


# --------------------------------------------------------------------------------------------------
# constant: L = v t
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def length_constant(t, v):
    """Length [m] at time t [s] for constant speed v [m/s]."""
    return v * t


@njit(cache=True)
def speed_constant(t, v):
    """Speed [m/s] at time t [s]: v [m/s] everywhere."""
    return v + 0.0 * t


@njit(cache=True)
def jac_length_constant(t, v):
    """dL/d(v) [s] for 1-D t [s]; shape (len(t), 1)."""
    out = np.empty((t.shape[0], 1))
    for i in range(t.shape[0]):
        out[i, 0] = t[i]
    return out


@njit(cache=True)
def jac_speed_constant(t, v):
    """dv/d(v) [-] for 1-D t [s]; shape (len(t), 1)."""
    return np.ones((t.shape[0], 1))


# --------------------------------------------------------------------------------------------------
# linear deceleration with onset: L = v t - a1 tau_p^2 / 2
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def length_linear(t, v, a1, t0):
    """Length [m]: speed v [m/s], constant deceleration a1 [m/s^2] from onset t0 [s]."""
    tp = np.maximum(t - t0, 0.0)
    return v * t - 0.5 * a1 * tp * tp


@njit(cache=True)
def speed_linear(t, v, a1, t0):
    """Speed [m/s]: v [m/s] before t0 [s], then decreasing by a1 [m/s^2]."""
    tp = np.maximum(t - t0, 0.0)
    return v - a1 * tp


@njit(cache=True)
def jac_length_linear(t, v, a1, t0):
    """Columns dL/dv [s], dL/da1 [s^2], dL/dt0 [m/s] for 1-D t [s]."""
    out = np.empty((t.shape[0], 3))
    for i in range(t.shape[0]):
        tp = max(t[i] - t0, 0.0)
        out[i, 0] = t[i]
        out[i, 1] = -0.5 * tp * tp
        out[i, 2] = a1 * tp
    return out


@njit(cache=True)
def jac_speed_linear(t, v, a1, t0):
    """Columns dv/dv [-], dv/da1 [s], dv/dt0 [m/s^2] for 1-D t [s]."""
    out = np.empty((t.shape[0], 3))
    for i in range(t.shape[0]):
        tp = max(t[i] - t0, 0.0)
        out[i, 0] = 1.0
        out[i, 1] = -tp
        # one-sided at t == t0 (the speed has a kink there)
        out[i, 2] = a1 if t[i] > t0 else 0.0
    return out


# --------------------------------------------------------------------------------------------------
# quadratic (Gural model 2): L = v t - a1 tau_p^2 / 2 + a2 tau_p^3 / 3
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def length_quadratic(t, v, a1, a2, t0):
    """Length [m]: v [m/s], a1 [m/s^2], a2 [m/s^3], onset t0 [s]."""
    tp = np.maximum(t - t0, 0.0)
    return v * t - 0.5 * a1 * tp * tp + a2 * tp * tp * tp / 3.0


@njit(cache=True)
def speed_quadratic(t, v, a1, a2, t0):
    """Speed [m/s]: v - a1 tau_p + a2 tau_p^2."""
    tp = np.maximum(t - t0, 0.0)
    return v - a1 * tp + a2 * tp * tp


@njit(cache=True)
def jac_length_quadratic(t, v, a1, a2, t0):
    """Columns dL/dv [s], dL/da1 [s^2], dL/da2 [s^3], dL/dt0 [m/s] for 1-D t [s]."""
    out = np.empty((t.shape[0], 4))
    for i in range(t.shape[0]):
        tp = max(t[i] - t0, 0.0)
        out[i, 0] = t[i]
        out[i, 1] = -0.5 * tp * tp
        out[i, 2] = tp * tp * tp / 3.0
        out[i, 3] = a1 * tp - a2 * tp * tp
    return out


@njit(cache=True)
def jac_speed_quadratic(t, v, a1, a2, t0):
    """Columns dv/dv [-], dv/da1 [s], dv/da2 [s^2], dv/dt0 [m/s^2] for 1-D t [s]."""
    out = np.empty((t.shape[0], 4))
    for i in range(t.shape[0]):
        tp = max(t[i] - t0, 0.0)
        out[i, 0] = 1.0
        out[i, 1] = -tp
        out[i, 2] = tp * tp
        out[i, 3] = (a1 - 2.0 * a2 * tp) if t[i] > t0 else 0.0
    return out


# --------------------------------------------------------------------------------------------------
# exponential (Jacchia/Whipple). Default form passes through the reference: L(0) = 0.
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def length_exp(t, v, a1, a2):
    """Length [m] = v t - a1 (exp(a2 t) - 1); v [m/s] is v_inf, a1 [m], a2 [1/s]. L(0) = 0."""
    # expm1 keeps precision for small a2 t, where the two terms nearly cancel
    return v * t - a1 * np.expm1(a2 * t)


@njit(cache=True)
def speed_exp(t, v, a1, a2):
    """Speed [m/s] = v - a1 a2 exp(a2 t) (same for ``exp`` and ``exp_gural``)."""
    return v - a1 * a2 * np.exp(a2 * t)


@njit(cache=True)
def jac_length_exp(t, v, a1, a2):
    """Columns dL/dv [s], dL/da1 [-], dL/da2 [m s] for 1-D t [s]."""
    out = np.empty((t.shape[0], 3))
    for i in range(t.shape[0]):
        e = np.exp(a2 * t[i])
        out[i, 0] = t[i]
        out[i, 1] = -np.expm1(a2 * t[i])
        out[i, 2] = -a1 * t[i] * e
    return out


@njit(cache=True)
def jac_speed_exp(t, v, a1, a2):
    """Columns dv/dv [-], dv/da1 [1/s], dv/da2 [m] for 1-D t [s]."""
    out = np.empty((t.shape[0], 3))
    for i in range(t.shape[0]):
        e = np.exp(a2 * t[i])
        out[i, 0] = 1.0
        out[i, 1] = -a2 * e
        out[i, 2] = -a1 * e * (1.0 + a2 * t[i])
    return out


@njit(cache=True)
def length_exp_gural(t, v, a1, a2):
    """Length [m] = v t - a1 exp(a2 t) (Gural/WMPL form, L(0) = -a1); v [m/s], a1 [m], a2 [1/s]."""
    return v * t - a1 * np.exp(a2 * t)


@njit(cache=True)
def jac_length_exp_gural(t, v, a1, a2):
    """Columns dL/dv [s], dL/da1 [-], dL/da2 [m s] for 1-D t [s]."""
    out = np.empty((t.shape[0], 3))
    for i in range(t.shape[0]):
        e = np.exp(a2 * t[i])
        out[i, 0] = t[i]
        out[i, 1] = -e
        out[i, 2] = -a1 * t[i] * e
    return out


# --------------------------------------------------------------------------------------------------
# monotone spline: piecewise-linear deceleration a(t) >= 0 on a fixed knot grid
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def spline_lag(t, p):
    """``(D, A)`` at scalar time t [s] for ``p = [v, t_0, h, a_0..a_{K-1}]``: the lag D [m] behind
    constant speed and the speed lost A [m/s] since ``t_0`` (module docstring). Whole segments
    add ``A h + h^2 (2 a_i + a_{i+1}) / 6`` to D and ``h (a_i + a_{i+1}) / 2`` to A."""
    t0 = p[1]
    h = p[2]
    K = p.shape[0] - 3
    if not t > t0:
        return 0.0, 0.0
    x = (t - t0) / h
    # compare before converting: int() of a huge float is undefined in numba
    j = K - 1 if not x < K - 1 else int(math.floor(x))
    D = 0.0
    A = 0.0
    for i in range(j):
        ai = p[3 + i]
        aj = p[4 + i]
        D += A * h + h * h * (2.0 * ai + aj) / 6.0
        A += 0.5 * h * (ai + aj)
    s = t - (t0 + j * h)
    aj = p[3 + j]
    if j < K - 1:
        g = (p[4 + j] - aj) / h
        D += A * s + 0.5 * aj * s * s + g * s * s * s / 6.0
        A += aj * s + 0.5 * g * s * s
    else:
        D += A * s + 0.5 * aj * s * s
        A += aj * s
    return D, A


@njit(cache=True)
def length_spline(t, p):
    """Length [m] = v t - D(t) at 1-D times t [s] (``p`` as :func:`spline_lag`)."""
    out = np.empty(t.shape[0])
    for i in range(t.shape[0]):
        out[i] = p[0] * t[i] - spline_lag(t[i], p)[0]
    return out


@njit(cache=True)
def speed_spline(t, p):
    """Speed [m/s] = v - A(t) at 1-D times t [s]."""
    out = np.empty(t.shape[0])
    for i in range(t.shape[0]):
        out[i] = p[0] - spline_lag(t[i], p)[1]
    return out


@njit(cache=True)
def jac_length_spline(t, p):
    """Columns dL/dv [s], dL/dt_0, dL/dh (0: the grid is fixed), dL/da_k [s^2] (``-D`` of the
    unit deceleration at knot k) for 1-D t [s]."""
    K = p.shape[0] - 3
    out = np.zeros((t.shape[0], 3 + K))
    q = p.copy()
    for k in range(K):
        q[3:] = 0.0
        q[3 + k] = 1.0
        for i in range(t.shape[0]):
            out[i, 3 + k] = -spline_lag(t[i], q)[0]
    for i in range(t.shape[0]):
        out[i, 0] = t[i]
    return out


@njit(cache=True)
def jac_speed_spline(t, p):
    """Columns dv/dv [-], 0, 0, dv/da_k [s] for 1-D t [s]."""
    K = p.shape[0] - 3
    out = np.zeros((t.shape[0], 3 + K))
    q = p.copy()
    for k in range(K):
        q[3:] = 0.0
        q[3 + k] = 1.0
        for i in range(t.shape[0]):
            out[i, 3 + k] = -spline_lag(t[i], q)[1]
    for i in range(t.shape[0]):
        out[i, 0] = 1.0
    return out


# --------------------------------------------------------------------------------------------------
# integer dispatch for numba callers (likelihoods, solvers)
# --------------------------------------------------------------------------------------------------
@njit(cache=True)
def length_by_id(model_id, t, p):
    """Length [m] at scalar t [s] for model ``model_id`` (see MODEL_IDS) and parameter array p."""
    if model_id == ID_CONSTANT:
        return p[0] * t
    if model_id == ID_LINEAR:
        tp = max(t - p[2], 0.0)
        return p[0] * t - 0.5 * p[1] * tp * tp
    if model_id == ID_QUADRATIC:
        tp = max(t - p[3], 0.0)
        return p[0] * t - 0.5 * p[1] * tp * tp + p[2] * tp * tp * tp / 3.0
    if model_id == ID_EXP_GURAL:
        return p[0] * t - p[1] * np.exp(p[2] * t)
    if model_id == ID_EXP:
        return p[0] * t - p[1] * np.expm1(p[2] * t)
    if model_id == ID_SPLINE:
        return p[0] * t - spline_lag(t, p)[0]
    return np.nan


@njit(cache=True)
def speed_by_id(model_id, t, p):
    """Speed [m/s] at scalar t [s] for model ``model_id`` and parameter array p."""
    if model_id == ID_CONSTANT:
        return p[0]
    if model_id == ID_LINEAR:
        return p[0] - p[1] * max(t - p[2], 0.0)
    if model_id == ID_QUADRATIC:
        tp = max(t - p[3], 0.0)
        return p[0] - p[1] * tp + p[2] * tp * tp
    if model_id == ID_EXP_GURAL or model_id == ID_EXP:
        return p[0] - p[1] * p[2] * np.exp(p[2] * t)
    if model_id == ID_SPLINE:
        return p[0] - spline_lag(t, p)[1]
    return np.nan


# --------------------------------------------------------------------------------------------------
# Python-level registry
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class KinematicModel:
    """One along-track length model.

    Attributes:
        name: registry key ("constant", "linear", "quadratic", "exp", "exp_gural").
        model_id: integer id for :func:`length_by_id` / :func:`speed_by_id`.
        param_names: parameter names, in kernel order.
        param_units: SI unit of each parameter.
        length_kernel, speed_kernel: numba kernels ``f(t, *params)``.
        jac_length_kernel, jac_speed_kernel: numba kernels ``J(t_1d, *params)`` -> (n, n_params).
        passes_through_reference: whether L(0) = 0.
    """

    name: str
    model_id: int
    param_names: tuple[str, ...]
    param_units: tuple[str, ...]
    length_kernel: Callable
    speed_kernel: Callable
    jac_length_kernel: Callable
    jac_speed_kernel: Callable
    passes_through_reference: bool
    description: str

    @property
    def n_params(self) -> int:
        """Number of parameters."""
        return len(self.param_names)

    def _check(self, params: Sequence[float]) -> tuple[float, ...]:
        if self.model_id == ID_SPLINE:   # the kernels take the parameter vector
            p = np.asarray(params, dtype=np.float64).ravel()
            if p.size != self.n_params:
                raise ValidationError(f"kinematic model {self.name!r} takes {self.n_params} "
                                      f"parameters {self.param_names}, got {p.size}")
            return (np.ascontiguousarray(p),)
        p = tuple(float(x) for x in params)
        if len(p) != self.n_params:
            raise ValidationError(
                f"kinematic model {self.name!r} takes {self.n_params} parameters "
                f"{self.param_names}, got {len(p)}: {p}"
            )
        return p

    def length(self, t, params: Sequence[float]):
        """Length [m] at t [s] (float or array) for ``params`` in ``param_names`` order."""
        p = self._check(params)
        if np.ndim(t) == 0:
            if self.model_id == ID_SPLINE:   # array kernels only
                return float(self.length_kernel(np.array([float(t)]), *p)[0])
            return float(self.length_kernel(float(t), *p))
        return self.length_kernel(np.ascontiguousarray(t, dtype=np.float64), *p)

    def speed(self, t, params: Sequence[float]):
        """Speed [m/s] at t [s] (float or array)."""
        p = self._check(params)
        if np.ndim(t) == 0:
            if self.model_id == ID_SPLINE:   # array kernels only
                return float(self.speed_kernel(np.array([float(t)]), *p)[0])
            return float(self.speed_kernel(float(t), *p))
        return self.speed_kernel(np.ascontiguousarray(t, dtype=np.float64), *p)

    def jac_length(self, t, params: Sequence[float]) -> np.ndarray:
        """dL/dparams, shape (len(t), n_params), SI units."""
        p = self._check(params)
        return self.jac_length_kernel(np.atleast_1d(np.asarray(t, dtype=np.float64)), *p)

    def jac_speed(self, t, params: Sequence[float]) -> np.ndarray:
        """dv/dparams, shape (len(t), n_params), SI units."""
        p = self._check(params)
        return self.jac_speed_kernel(np.atleast_1d(np.asarray(t, dtype=np.float64)), *p)


MODELS: dict[str, KinematicModel] = {
    m.name: m
    for m in (
        KinematicModel(
            "constant", ID_CONSTANT, ("v",), ("m/s",),
            length_constant, speed_constant, jac_length_constant, jac_speed_constant,
            True, "L = v t",
        ),
        KinematicModel(
            "linear", ID_LINEAR, ("v", "a1", "t0"), ("m/s", "m/s^2", "s"),
            length_linear, speed_linear, jac_length_linear, jac_speed_linear,
            True, "L = v t - a1 max(0, t - t0)^2 / 2",
        ),
        KinematicModel(
            "quadratic", ID_QUADRATIC, ("v", "a1", "a2", "t0"), ("m/s", "m/s^2", "m/s^3", "s"),
            length_quadratic, speed_quadratic, jac_length_quadratic, jac_speed_quadratic,
            True, "L = v t - a1 tau_p^2 / 2 + a2 tau_p^3 / 3, tau_p = max(0, t - t0)",
        ),
        KinematicModel(
            "exp", ID_EXP, ("v", "a1", "a2"), ("m/s", "m", "1/s"),
            length_exp, speed_exp, jac_length_exp, jac_speed_exp,
            True, "L = v t - a1 (exp(a2 t) - 1)  (Jacchia, through the reference point)",
        ),
        KinematicModel(
            "exp_gural", ID_EXP_GURAL, ("v", "a1", "a2"), ("m/s", "m", "1/s"),
            length_exp_gural, speed_exp, jac_length_exp_gural, jac_speed_exp,
            False, "L = v t - a1 exp(a2 t)  (Jacchia as in Gural's MPF and WMPL; L(0) = -a1)",
        ),
    )
}

MODEL_IDS: dict[str, int] = {name: m.model_id for name, m in MODELS.items()}


def spline_model(n_knots: int) -> KinematicModel:
    """The ``spline`` law (module docstring) with ``n_knots`` (>= 2) knots: parameters
    ``v, t_0, h, a_0 .. a_{K-1}``; the kernels take the parameter vector."""
    K = int(n_knots)
    if K < 2:
        raise ValidationError(f"a spline law needs at least 2 knots, got {n_knots!r}")
    names = ("v", "t_0", "h") + tuple(f"a_{k}" for k in range(K))
    units = ("m/s", "s", "s") + ("m/s^2",) * K
    return KinematicModel(
        "spline", ID_SPLINE, names, units, length_spline, speed_spline, jac_length_spline,
        jac_speed_spline, False,
        f"L = v t - D(t), deceleration >= 0 piecewise linear on {K} knots t_0 + k h")

_ALIASES = {"const": "constant", "jacchia": "exp", "exponential": "exp", "lin": "linear"}


def get_model(name: str) -> KinematicModel:
    """Look a kinematic model up by name (case-insensitive; aliases "jacchia", "exponential")."""
    key = str(name).strip().lower()
    key = _ALIASES.get(key, key)
    try:
        return MODELS[key]
    except KeyError:
        raise ValidationError(
            f"unknown kinematic model {name!r}; known models: {sorted(MODELS)}"
        ) from None
