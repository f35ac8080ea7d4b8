"""The plug-in interface between likelihood models and the sampler.

A likelihood model is a subclass of :class:`Model` that knows its data and parameters; the
sampler (:mod:`bayesmeteor.inference.sampling`) only sees ``param_names``,
``log_likelihood(theta)``, the Laplace approximation (``initial_point``, ``initial_covariance``),
the default priors and the hooks that fill the output DataTree. Priors live apart
(:mod:`bayesmeteor.inference.priors`) and the posterior is their sum, :class:`LogPosterior` (the
bilby split: likelihood, prior, sampler, result).

Contract of ``log_likelihood``: ``theta`` is a 1-D float array in ``param_names`` order; the
return value is a float; for any theta outside the model's support (negative noise scale,
speed below escape, ...) it returns ``-inf`` and never raises. NaN is treated as ``-inf`` by
:class:`LogPosterior`. :func:`check_model` tests an implementation against this contract.

Models are listed by name in :mod:`bayesmeteor.methods` (the one registry of methods and
models), so the sampler and CLI never need to know them.

Pointwise log-likelihood (the hook of model comparison)
-------------------------------------------------------
The hook of :mod:`bayesmeteor.inference.compare`.
A model that can be compared by PSIS-LOO implements

* ``log_likelihood_pointwise(thetas) -> {variable: array (n_draws, n_points)}``: the log
  density of each measured point under each draw (rows of ``thetas``, ``param_names``
  order), one value per point with every component of that point's measurement together (both
  angular components of a line of sight; a model that also fits magnitudes returns them as a
  second variable). The astrometric term is the variable :data:`POINTWISE_VAR`
  (``"astrometry"``); over the points its values must sum to ``log_likelihood(theta)`` (plus
  the other variables, if any; a variable of other points, e.g. magnitudes, names its dim in
  ``pointwise_dims``). Compiled and batched (it runs on every posterior draw).
* ``pointwise_coords() -> {"point": labels, ...}``: one label per point, the same for every
  model of the same event: ``"<station id>:<frame index>"`` (the frame's index in the
  station's arrays), so that models with different outlier masks are compared on the points
  they share.
* ``pointwise_data``: a tag saying what the astrometric values are the density of. Only
  models with the same tag describe the same data and enter one comparison:
  :data:`LOS_2D` (``"los-2d"``, both components of every line of sight, i.e. geometry and
  timing: the kinematic models ``mpf-*``, ``flexible``; the ablation model when it adds the
  hook); ``ip`` and ``los`` give one cross-track component per ray (``"ip-1d"``,
  ``"los-1d"``), a density of other data.

:func:`~bayesmeteor.inference.sampling.results.build_datatree` stores the values in the
DataTree's ``log_likelihood`` group (dims ``chain, draw, point``), which ``arviz.loo`` reads.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.priors import Normal, PriorSet

__all__ = [
    "Model",
    "LogLikelihood",
    "LogPosterior",
    "GaussianToyModel",
    "check_model",
    "DERIVED_NAMES",
    "POINTWISE_VAR",
    "LOS_2D",
]

#: Name of the astrometric variable of the pointwise log-likelihood (module docstring).
POINTWISE_VAR = "astrometry"
#: Tag of a pointwise log-likelihood over both components of every line of sight.
LOS_2D = "los-2d"

#: Names (and units) of the derived variables that concrete meteor models compute for every
#: draw; scripts rely on these names.
DERIVED_NAMES: dict[str, str] = {
    "ra_g": "deg", "dec_g": "deg", "vg": "km/s", "v_init": "km/s",
    "ra_app": "deg", "dec_app": "deg",
    "a": "AU", "e": "1", "i": "deg", "q": "AU", "omega": "deg", "node": "deg",
}


class Model(ABC):
    """Abstract likelihood model (see the module docstring for the contract).

    Class attributes set by subclasses
    ----------------------------------
    name : str
        Registry key (its entry in :data:`bayesmeteor.methods.MODELS`).
    param_names : tuple of str
        Parameter names in theta order (may also be an instance attribute or property).
    param_units : tuple of str
        Unit of each parameter (SI: "m", "s", "m/s", "rad", "1").
    """

    name: str = ""
    param_names: tuple[str, ...] = ()
    param_units: tuple[str, ...] = ()
    #: Units of the arrays returned by :meth:`derived` (defaults: :data:`DERIVED_NAMES`).
    derived_units: Mapping[str, str] = DERIVED_NAMES
    #: Derived variables that are angles on a circle (deg), summarised around their median.
    circular_derived: tuple[str, ...] = ("ra_g", "ra_app", "omega", "node")
    #: True when :meth:`derived` of a draw depends on that draw only (no random draws, no
    #: statistic of the batch): the sampler then computes it in pieces while it runs (for the
    #: stopping rule) and reuses the pieces in the DataTree.
    derived_per_draw: bool = False

    @property
    def ndim(self) -> int:
        return len(self.param_names)

    @abstractmethod
    def log_likelihood(self, theta: np.ndarray) -> float:
        """Log-likelihood at ``theta`` (1-D, ``param_names`` order); ``-inf`` out of support."""

    def log_likelihood_many(self, thetas: np.ndarray) -> np.ndarray:
        """:meth:`log_likelihood` of every row of ``thetas`` (n, ndim) -> (n,): the sampler's
        vectorised entry point (one call per half-ensemble). The default loops; models with a
        compiled kernel override it with a compiled loop giving the same values."""
        return np.array([float(self.log_likelihood(t)) for t in np.asarray(thetas, float)])

    def log_likelihood_grad(self, theta: np.ndarray) -> np.ndarray:
        """Gradient of :meth:`log_likelihood`, shape ``(ndim,)`` (optional)."""
        raise NotImplementedError(f"model {self.name or type(self).__name__!r} has no gradient")

    @property
    def has_gradient(self) -> bool:
        return type(self).log_likelihood_grad is not Model.log_likelihood_grad

    @abstractmethod
    def initial_point(self) -> np.ndarray:
        """Centre of the Laplace approximation (usually the classical point solution), (ndim,)."""

    @abstractmethod
    def initial_covariance(self) -> np.ndarray:
        """Covariance of the Laplace approximation (inverse Hessian of -log posterior at the
        initial point), (ndim, ndim), symmetric positive definite."""

    def default_priors(self) -> PriorSet:
        """The model's documented default priors; users override with ``PriorSet.update``."""
        raise NotImplementedError(f"model {self.name or type(self).__name__!r} defines no "
                                  "default priors; pass priors= explicitly")

    def derived(self, theta_samples: np.ndarray) -> dict[str, np.ndarray]:
        """Derived quantities for every draw: ``theta_samples`` (n, ndim) ->
        ``{name: array (n, ...)}``. Meteor models return :data:`DERIVED_NAMES`; draws where a
        quantity is undefined (e.g. no orbit) hold NaN."""
        return {}

    def monitor_quantities(self, theta_samples: np.ndarray) -> dict[str, np.ndarray] | None:
        """The quantities the ESS stopping rule watches (``ra_g``, ``dec_g``, ``vg``) for every
        draw, each depending on its draw only, when :meth:`derived` is not per draw (e.g. it
        draws random speeds); None (the default): the rule uses :meth:`derived`."""
        return None

    #: What :meth:`log_likelihood_pointwise` is the density of (module docstring); "" when the
    #: model gives no pointwise values.
    pointwise_data: str = ""

    def log_likelihood_pointwise(self, thetas: np.ndarray) -> dict[str, np.ndarray]:
        """Pointwise log-likelihood of every row of ``thetas`` (n, ndim): ``{variable: (n,
        n_points)}`` (module docstring); empty (the default) when the model has none."""
        return {}

    def pointwise_coords(self) -> dict:
        """Coordinates of the points of :meth:`log_likelihood_pointwise`: ``{"point": labels
        (n_points,), other name: (n_points,) along "point" or (dim, values)}``, plus the
        labels of every other point dim of :attr:`pointwise_dims`."""
        return {}

    #: ``{variable: point dim}`` of the variables of :meth:`log_likelihood_pointwise` whose
    #: points are not the lines of sight (default dim ``"point"``).
    pointwise_dims: dict = {}

    def observed_data(self) -> dict:
        """Arrays for the DataTree's ``observed_data`` group: ``{name: array}``,
        ``{name: (dims, array)}`` or ``{name: xarray.DataArray}``."""
        return {}

    def constant_data(self) -> dict:
        """Arrays for the ``constant_data`` group (station positions, times, ...), same forms as
        :meth:`observed_data`."""
        return {}

    def metadata(self) -> dict:
        """Scalars/strings recorded as DataTree attributes (event name, options, ...)."""
        return {}


#: Alias: the abstract likelihood interface under its functional name.
LogLikelihood = Model


class LogPosterior:
    """``log prior + log likelihood`` as the sampler's callable; picklable if the model is.

    ``__call__(theta)`` returns ``(log_post, log_likelihood, log_prior)``: emcee stores the last
    two as blobs, which end up in the DataTree's ``sample_stats``. The likelihood is not
    evaluated where the prior is zero. NaN from the model is mapped to ``-inf``.
    """

    def __init__(self, model: Model, priors: PriorSet):
        if tuple(priors.param_names) != tuple(model.param_names):
            raise ValidationError(
                f"prior parameters {list(priors.param_names)} do not match the model's "
                f"{list(model.param_names)}")
        self.model = model
        self.priors = priors

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(self.model.param_names)

    def __call__(self, theta):
        lp = self.priors.log_prob(theta)
        if lp == -math.inf:
            return -math.inf, -math.inf, lp
        ll = float(self.model.log_likelihood(theta))
        if ll != ll or ll == -math.inf:
            return -math.inf, -math.inf, lp
        return ll + lp, ll, lp


# --------------------------------------------------------------------------- contract check


def check_model(model: Model, priors: PriorSet | None = None, *, n_probe: int = 8,
                seed: int = 0) -> None:
    """Check a model against the interface contract; raises ValidationError on a violation.

    Checks: unique names and matching units; initial point finite with a finite
    log-likelihood; initial covariance symmetric positive definite; ``log_likelihood`` returns a
    float and does not raise at wildly out-of-support points (+-1e30, NaN); ``derived`` returns
    arrays with one row per draw.
    """
    who = f"model {model.name or type(model).__name__!r}"
    names = tuple(model.param_names)
    if len(set(names)) != len(names) or not names:
        raise ValidationError(f"{who}: param_names must be non-empty and unique, got {names}")
    if len(tuple(model.param_units)) != len(names):
        raise ValidationError(f"{who}: {len(names)} param_names but "
                              f"{len(tuple(model.param_units))} param_units")
    x0 = np.asarray(model.initial_point(), dtype=float)
    if x0.shape != (len(names),) or not np.all(np.isfinite(x0)):
        raise ValidationError(f"{who}: initial_point() must be a finite ({len(names)},) array, "
                              f"got shape {x0.shape}")
    ll0 = model.log_likelihood(x0)
    if not isinstance(ll0, float | np.floating) or not math.isfinite(ll0):
        raise ValidationError(f"{who}: log_likelihood(initial_point) must be a finite float, "
                              f"got {ll0!r}")
    cov = np.asarray(model.initial_covariance(), dtype=float)
    if cov.shape != (len(names),) * 2 or not np.allclose(cov, cov.T, rtol=1e-10, atol=0):
        raise ValidationError(f"{who}: initial_covariance() must be a symmetric "
                              f"({len(names)}, {len(names)}) matrix")
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise ValidationError(f"{who}: initial_covariance() is not positive definite") from None
    probes = [np.full(len(names), v) for v in (1e30, -1e30, np.nan, 0.0)]
    rng = np.random.default_rng(seed)
    probes += list(x0 + rng.normal(size=(n_probe, len(names))) * 1e3 * np.sqrt(np.diag(cov)))
    for p in probes:
        try:
            val = model.log_likelihood(p)
        except Exception as exc:  # the contract forbids raising: report which theta
            raise ValidationError(f"{who}: log_likelihood raised {type(exc).__name__}: {exc} "
                                  f"at theta={p.tolist()}") from exc
        if not isinstance(val, float | np.floating):
            raise ValidationError(f"{who}: log_likelihood returned {type(val).__name__}, "
                                  "expected a float")
    if priors is not None:
        LogPosterior(model, priors)
    draws = x0 + rng.normal(size=(3, len(names))) * np.sqrt(np.diag(cov))
    for key, arr in model.derived(draws).items():
        if np.shape(arr)[:1] != (3,):
            raise ValidationError(f"{who}: derived()[{key!r}] has shape {np.shape(arr)}, "
                                  "expected one row per draw")


# --------------------------------------------------------------------------- reference toy


class GaussianToyModel(Model):
    """A correlated multivariate normal "likelihood" in ``ndim`` parameters ``x0, x1, ...``
    (dimensionless): the reference implementation of the interface, for tests, benchmarks and
    examples. Its Laplace approximation is exact (``initial_point = mean``,
    ``initial_covariance = cov``); default priors are wide normals."""

    name = "toy-gaussian"

    def __init__(self, mean, cov, *, names: tuple[str, ...] | None = None):
        self.mean = np.asarray(mean, dtype=float)
        self.cov = np.asarray(cov, dtype=float)
        n = self.mean.size
        if self.cov.shape != (n, n):
            raise ValidationError(f"toy model: cov shape {self.cov.shape} != ({n}, {n})")
        self.param_names = tuple(names) if names else tuple(f"x{i}" for i in range(n))
        self.param_units = ("1",) * n
        self._prec = np.linalg.inv(self.cov)
        _, logdet = np.linalg.slogdet(self.cov)
        self._c = -0.5 * (n * math.log(2 * math.pi) + logdet)

    def log_likelihood(self, theta):
        d = np.asarray(theta, dtype=float) - self.mean
        val = self._c - 0.5 * float(d @ self._prec @ d)
        return val if val == val else -math.inf

    def log_likelihood_grad(self, theta):
        return -self._prec @ (np.asarray(theta, dtype=float) - self.mean)

    def initial_point(self):
        return self.mean.copy()

    def initial_covariance(self):
        return self.cov.copy()

    def default_priors(self):
        sd = np.sqrt(np.diag(self.cov))
        return PriorSet({n: Normal(m, 100.0 * s) for n, m, s in
                         zip(self.param_names, self.mean, sd)}, self.param_names)

    def constant_data(self):
        return {"toy_mean": (("param",), self.mean),
                "toy_cov": (("param", "param_bis"), self.cov)}
