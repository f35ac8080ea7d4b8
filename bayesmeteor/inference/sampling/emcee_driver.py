"""Run emcee's EnsembleSampler on a posterior, seeded, with the autocorrelation stopping rule,
optional HDF5 resume and several independent ensembles.

Seeding: ``seed`` (int, SeedSequence or None) is turned into a :class:`numpy.random.SeedSequence`
and spawned once per ensemble; each child spawns two streams: a ``Generator`` that draws the
initial walkers and an MT19937 ``RandomState`` whose state is installed as the sampler's
internal generator (emcee 3 has no ``seed`` argument: its ``EnsembleSampler`` copies the global
``np.random`` state at construction; we overwrite it through its ``random_state`` property and
verify it took). The global ``np.random`` state is never read or changed, so a run is a pure
function of the seed. ``seed=None`` draws fresh entropy, recorded in the result so the run can
be repeated. A resumed HDF5 run continues from the generator state stored in the file, so an
interrupted and resumed run is identical to an uninterrupted one.
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import emcee
import numpy as np
from emcee.moves import DEMove, DESnookerMove, StretchMove

from bayesmeteor.errors import ConvergenceError, ValidationError
from bayesmeteor.inference.likelihoods.base import LogPosterior, Model
from bayesmeteor.inference.priors import PriorSet
from bayesmeteor.inference.sampling.batch import batch_log_posterior
from bayesmeteor.inference.sampling.stopping import (
    ConvergenceMonitor,
    Diagnostics,
    StoppingRule,
    compute_diagnostics,
)

__all__ = ["SamplingResult", "run_emcee", "make_moves", "initial_walkers", "default_n_walkers"]

_BLOBS_DTYPE = [("log_likelihood", float), ("log_prior", float)]


def default_n_walkers(ndim: int) -> int:
    """``max(2 ndim + 2, 32)``."""
    return max(2 * int(ndim) + 2, 32)


def make_moves(moves) -> list:
    """emcee move list from a name or a list. ``"stretch"``: StretchMove (a = 2);
    ``"de"``: DEMove; ``"de-snooker"``: 80 % DEMove + 20 % DESnookerMove (emcee's recommended
    mix); otherwise an emcee move or a list of moves / (move, weight) pairs, deep-copied so
    ensembles do not share state."""
    if isinstance(moves, str):
        key = moves.strip().lower()
        table = {
            "stretch": lambda: [(StretchMove(), 1.0)],
            "de": lambda: [(DEMove(), 1.0)],
            "de-snooker": lambda: [(DEMove(), 0.8), (DESnookerMove(), 0.2)],
        }
        if key not in table:
            raise ValidationError(f"unknown moves {moves!r}; use 'stretch', 'de', 'de-snooker' "
                                  "or emcee move objects")
        return table[key]()
    if moves is None:
        return [(StretchMove(), 1.0)]
    return copy.deepcopy(moves if isinstance(moves, list | tuple) else [moves])


def _describe_moves(moves) -> str:
    if isinstance(moves, str):
        return moves
    ms = moves if isinstance(moves, list | tuple) else [moves]
    parts = []
    for m in ms:
        if isinstance(m, tuple):
            parts.append(f"{type(m[0]).__name__}:{m[1]:g}")
        else:
            parts.append(type(m).__name__)
    return ",".join(parts)


@dataclass
class SamplingResult:
    """Everything a run produced. Arrays keep the burn-in; use :meth:`posterior_chain`.

    Attributes
    ----------
    param_names, param_units : tuple of str
    chain : (n_ensembles, n_steps, n_walkers, ndim) walker positions.
    log_prob : (n_ensembles, n_steps, n_walkers) log posterior.
    blobs : {"log_likelihood", "log_prior"} -> (n_ensembles, n_steps, n_walkers), when the
        target was a model or :class:`LogPosterior`.
    diagnostics : :class:`Diagnostics` (tau, burn-in, ESS, R-hat across ensembles, ...).
    settings : dict of the run's settings (seed, seed entropy, moves, rule, backend, ...).
    model, priors : the model and priors, when given.
    """

    param_names: tuple[str, ...]
    param_units: tuple[str, ...]
    chain: np.ndarray
    log_prob: np.ndarray
    blobs: dict[str, np.ndarray]
    diagnostics: Diagnostics
    settings: dict
    model: Model | None = None
    priors: PriorSet | None = None
    samplers: list = field(default_factory=list, repr=False)
    #: the model's derived arrays of the post-burn-in draws (flattened chain-major, as
    #: :func:`~.results.build_datatree` lays them out), when the stopping rule computed them
    derived_cache: dict | None = field(default=None, repr=False)

    def _post(self, arr):
        d = self.diagnostics
        return arr[:, d.burn_in::d.thin]

    def posterior_chain(self) -> np.ndarray:
        """Post-burn-in, thinned positions (n_ensembles, n_draws, n_walkers, ndim)."""
        return self._post(self.chain)

    def flat_samples(self) -> np.ndarray:
        """Post-burn-in draws of every walker and ensemble, (n, ndim)."""
        return self.posterior_chain().reshape(-1, len(self.param_names))

    def to_datatree(self, **kw):
        """The ArviZ DataTree (see
        :func:`bayesmeteor.inference.sampling.results.build_datatree`)."""
        from bayesmeteor.inference.sampling.results import build_datatree

        return build_datatree(self, **kw)


# --------------------------------------------------------------------------- set-up


def _target(target, priors, param_names):
    """-> (log_prob_fn, model, priors, names, units, has_blobs)."""
    if isinstance(target, tuple) and len(target) == 2 and isinstance(target[0], Model):
        if priors is not None:
            raise ValidationError("give priors either in the (model, priors) pair or as priors=")
        target, priors = target
    if isinstance(target, Model):
        pri = priors if priors is not None else target.default_priors()
        post = LogPosterior(target, pri)
        return post, target, pri, tuple(target.param_names), tuple(target.param_units), True
    if isinstance(target, LogPosterior):
        m = target.model
        return (target, m, target.priors, tuple(m.param_names), tuple(m.param_units), True)
    if callable(target):
        if priors is not None:
            raise ValidationError("priors= applies to a Model target; a plain log-prob "
                                  "function must include its prior")
        return target, None, None, tuple(param_names) if param_names else None, None, False
    raise ValidationError(f"target must be a Model, a LogPosterior or a callable, got "
                          f"{type(target).__name__}")


def _eval(fn, x, has_blobs):
    out = fn(x)
    lp = float(out[0] if has_blobs else out)
    return lp if lp == lp else -math.inf


def initial_walkers(log_prob_fn: Callable, mean, cov, n_walkers: int, rng: np.random.Generator,
                    *, bounds=None, has_blobs=False, max_attempts: int = 100,
                    max_drop: float | None = None) -> np.ndarray:
    """Walkers drawn from N(mean, cov), moved inside the prior box, redrawn until every one has
    a finite log-probability; ConvergenceError after ``max_attempts`` rounds.

    Coordinates outside the box ``bounds`` (ndim, 2) are moved inside by a random fraction
    (0.1-1) of 1e-3 of that coordinate's sigma, so walkers on a boundary stay linearly
    independent (emcee's requirement).

    ``max_drop`` (default None: off): walkers whose log-probability is more than ``max_drop``
    below the mean's are redrawn too, for the first ``max_attempts // 2`` rounds (then any
    finite one is kept): where the posterior is curved or skewed, a Gaussian start puts a few
    walkers far down its flanks, and the differential-evolution and stretch moves, which step
    by the other walkers' spread, take thousands of steps to bring them back (a CAMO Draconid
    under the ablation model: tau 600 instead of ~100).
    """
    mean = np.asarray(mean, float)
    ndim = mean.size
    try:
        chol = np.linalg.cholesky(np.asarray(cov, float))
    except np.linalg.LinAlgError:
        raise ValidationError("initial covariance is not positive definite") from None
    sd = np.sqrt(np.diag(cov))
    lo, hi = (np.full(ndim, -np.inf), np.full(ndim, np.inf)) if bounds is None else (
        np.asarray(bounds, float)[:, 0], np.asarray(bounds, float)[:, 1])
    out = np.empty((n_walkers, ndim))
    need = np.arange(n_walkers)
    last_bad = None
    floor = -math.inf
    if max_drop is not None:
        lp0 = _eval(log_prob_fn, mean, has_blobs)
        floor = lp0 - float(max_drop) if math.isfinite(lp0) else -math.inf
    for attempt in range(int(max_attempts)):
        x = mean + rng.standard_normal((need.size, ndim)) @ chol.T
        eps = 1e-3 * sd * rng.uniform(0.1, 1.0, x.shape)
        x = np.where(x < lo, lo + eps, x)
        x = np.where(x > hi, hi - eps, x)
        lp = np.array([_eval(log_prob_fn, xi, has_blobs) for xi in x])
        ok = np.isfinite(lp)
        if attempt < int(max_attempts) // 2:
            ok &= lp >= floor
        out[need[ok]] = x[ok]
        if not ok.all():
            last_bad = x[~ok][0]
        need = need[~ok]
        if need.size == 0:
            return out
    raise ConvergenceError(
        f"could not start {need.size} of {n_walkers} walkers with a finite log-probability "
        f"after {max_attempts} rounds of draws from N(initial_point, initial_cov); last "
        f"rejected point {np.array2string(last_bad, precision=6)}, initial point "
        f"{np.array2string(mean, precision=6)} has log-prob "
        f"{_eval(log_prob_fn, mean, has_blobs)!r}")


_DEFAULT_MONITORED = ("ra_g", "dec_g", "vg")


def _by_chain(arr):
    """(E, T, W, ...) -> (E * W, T, ...): one chain per walker, as the DataTree."""
    e, t, w = arr.shape[:3]
    return np.moveaxis(arr, 2, 1).reshape((e * w, t) + arr.shape[3:])


class _Quantities:
    """The ESS rule's monitored quantities of the draws ``[burn::thin]`` (see
    :class:`~.stopping.ConvergenceMonitor`): parameters from the chains; derived quantities
    from the model's ``derived`` (when it is per draw: computed in pieces as the chain grows,
    and its arrays of the last measurement kept for the DataTree), else its
    ``monitor_quantities`` (in pieces, not kept), else ``derived`` of the whole slice at each
    measurement (kept)."""

    def __init__(self, model, names, wanted):
        self.index = {n: k for k, n in enumerate(names)}
        self.wanted = wanted
        self.model = model
        self.need = model is not None and any(v not in self.index for v in wanted)
        self.cheap = False
        if not self.need:
            self.mode = "params"
        elif model.derived_per_draw:
            self.mode, self.fn = "pieces", model.derived
        elif type(model).monitor_quantities is not Model.monitor_quantities:
            self.mode, self.fn, self.cheap = "pieces", model.monitor_quantities, True
        else:
            self.mode = "whole"
        self.keep = self.need and (self.mode == "whole" or model.derived_per_draw)
        self.parts: dict[str, list] = {}
        self.n_done = 0

    def _grow(self, chains):
        n = chains[0].shape[0]
        if n <= self.n_done:
            return
        new = np.stack([np.asarray(c[self.n_done:n]) for c in chains])   # (E, k, W, D)
        e, k, w, d = new.shape
        for name, arr in self.fn(new.reshape(-1, d)).items():
            arr = np.asarray(arr)
            self.parts.setdefault(name, []).append(arr.reshape((e, k, w) + arr.shape[1:]))
        self.n_done = n

    def __call__(self, chains, burn, th):
        post = np.stack([np.asarray(c)[burn::th] for c in chains])        # (E, T, W, D)
        by_chain = _by_chain(post)
        e, t, w, d = post.shape
        der = None
        if self.mode == "pieces":
            self._grow(chains)
            der = {k: _by_chain(np.concatenate(v, axis=1)[:, burn::th]).reshape(
                (e * w * t,) + v[0].shape[3:]) for k, v in self.parts.items()}
        elif self.mode == "whole":
            der = self.model.derived(by_chain.reshape(-1, d))
        vals = {}
        for v in self.wanted:
            if v in self.index:
                vals[v] = by_chain[:, :, self.index[v]]
            else:
                vals[v] = np.asarray(der[v], float).reshape(e * w, t)
        return vals, (der if self.keep else None)


def _monitored(model, names, x0, ess_vars):
    """The ESS rule's monitored quantities: ``(quantities(chains, burn, thin), names, circular
    names)`` (see :class:`~.stopping.ConvergenceMonitor`)."""
    derived_names: set[str] = set()
    circular: tuple[str, ...] = ()
    if model is not None:
        try:
            derived_names = set(model.derived(np.atleast_2d(x0)))
        except Exception:  # noqa: BLE001 -- a model without usable derived(): parameters only
            derived_names = set()
        circular = tuple(getattr(model, "circular_derived", ()))
    if ess_vars is None:
        wanted = (_DEFAULT_MONITORED if set(_DEFAULT_MONITORED) <= derived_names
                  else tuple(names))
    else:
        wanted = (ess_vars,) if isinstance(ess_vars, str) else tuple(ess_vars)
        bad = [v for v in wanted if v not in names and v not in derived_names]
        if bad or not wanted:
            raise ValidationError(f"ess_vars {bad or list(wanted)}: monitor parameters "
                                  f"{list(names)} or derived quantities "
                                  f"{sorted(derived_names)}")
    q = _Quantities(model, names, wanted)
    if q.cheap:
        missing = [v for v in wanted if v not in q.index
                   and v not in model.monitor_quantities(np.atleast_2d(x0))]
        if missing:   # not among the cheap ones: the whole derived slice
            q.mode, q.keep = "whole", True
    return q, wanted, circular


def _seed_sequence(seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is None or isinstance(seed, int | np.integer):
        return np.random.SeedSequence(None if seed is None else int(seed))
    raise ValidationError(f"seed must be an int, a numpy SeedSequence or None, got {seed!r}")


class _GrowingBackend(emcee.backends.Backend):
    """In-memory backend that grows geometrically: emcee's grows by exactly the chunk, which
    copies the whole chain at every convergence check (quadratic in the run length)."""

    def grow(self, ngrow, blobs):
        self._check_blobs(blobs)
        if len(self.chain) - self.iteration >= ngrow:
            return
        super().grow(max(int(ngrow), self.iteration), blobs)


def _open_backend(backend, k, n_ens, n_walkers, ndim):
    """-> (emcee backend, path or None, resumable iteration)."""
    if backend is None:
        return _GrowingBackend(), None, 0
    if isinstance(backend, emcee.backends.Backend):
        if n_ens > 1:
            raise ValidationError("pass a file path as backend when n_ensembles > 1")
        be = backend
        path = getattr(be, "filename", None)
    else:
        try:
            import h5py  # noqa: F401
        except ImportError:
            raise ValidationError("an HDF5 backend needs h5py (pip install h5py)") from None
        path = str(Path(backend))
        be = emcee.backends.HDFBackend(path, name=f"ensemble_{k}")
    it = be.iteration if be.initialized else 0
    if it and tuple(int(v) for v in be.shape) != (n_walkers, ndim):
        shape = tuple(int(v) for v in be.shape)
        raise ValidationError(f"backend {path or be!r}: stored chain has (walkers, ndim) = "
                              f"{shape}, this run has ({n_walkers}, {ndim})")
    return be, path, it


def _hdf_attr(be, key, value=None):
    """Read (value None) or write a string attribute on an HDF backend's group."""
    if not isinstance(be, emcee.backends.HDFBackend):
        return None
    with be.open("r" if value is None else "a") as f:
        g = f[be.name]
        if value is None:
            v = g.attrs.get(key)
            return v.decode() if isinstance(v, bytes) else v
        g.attrs[key] = value
    return value


# --------------------------------------------------------------------------- the driver


def run_emcee(target, initial_point=None, initial_cov=None, *, priors: PriorSet | None = None,
              seed=None, n_walkers: int | None = None, moves="stretch",
              max_steps: int = 20_000, stop_rule: str = "ess", target_ess: float = 1000.0,
              min_n_over_tau: float = 20.0, max_rhat: float = 1.01, ess_vars=None,
              min_tau_multiple: float = 50.0, tau_rtol: float = 0.05,
              check_every: int = 100, burn_in_tau: float = 3.0, thin=1, backend=None,
              progress: bool | str = True, n_ensembles: int = 1, init_scale: float = 1.0,
              max_init_attempts: int = 100, init_max_drop: float | None = None, pool=None,
              param_names: Sequence[str] | None = None) -> SamplingResult:
    """Sample a posterior with emcee until the stopping rule says stop (by default: the bulk
    ESS ``target_ess`` of the monitored quantities, :mod:`~.stopping`). A model target is
    evaluated a half-ensemble at a time (:mod:`~.batch`; the same values as walker by walker).

    Parameters
    ----------
    target : Model, (Model, PriorSet), LogPosterior or callable
        A :class:`~bayesmeteor.inference.likelihoods.Model` (combined with ``priors`` or its
        ``default_priors()``), a ``(model, priors)`` pair, a ready :class:`LogPosterior`, or
        a plain function
        ``log_prob(theta) -> float`` (then ``initial_point``/``initial_cov`` are required).
    initial_point, initial_cov : array (ndim,), (ndim, ndim), optional
        Laplace approximation the walkers start from; default the model's.
    seed : int, SeedSequence or None
        Everything random derives from it (see the module docstring).
    n_walkers : walkers per ensemble, default ``max(2 ndim + 2, 32)``.
    moves : "stretch", "de", "de-snooker", an emcee move or a list of (move, weight).
    max_steps, check_every, burn_in_tau, thin :
        see :mod:`bayesmeteor.inference.sampling.stopping`.
    stop_rule : "ess" (default) or "tau" (the former 50-tau rule).
    target_ess, min_n_over_tau, max_rhat, ess_vars :
        the ESS rule: the bulk ESS asked for (default 1000) of the monitored quantities
        ``ess_vars`` (default: the derived ``ra_g``, ``dec_g``, ``vg`` when the model derives
        them, else every parameter; names of parameters or of derived quantities), the floor
        of ``N / tau`` (20) and the bound of R-hat across ensembles (1.01).
    min_tau_multiple, tau_rtol : the "tau" rule (50, 5 %).
    backend : None, a path (HDF5 file, one group per ensemble, resumed if it holds a chain)
        or an emcee backend (single ensemble).
    progress : tqdm progress bar (True, False or "notebook").
    n_ensembles : independent ensembles (R-hat across them when >= 2).
    init_scale : factor on the initial covariance's standard deviations.
    init_max_drop : initial walkers more than this below the initial point's log-probability
        are redrawn (:func:`initial_walkers`; default None: any finite one is kept).
    pool : a ``map``-providing pool passed to emcee (``log_prob`` must be picklable).
    param_names : names for a plain-callable target (default ``p0, p1, ...``).
    """
    fn, model, pri, names, units, has_blobs = _target(target, priors, param_names)
    if initial_point is None:
        if model is None:
            raise ValidationError("initial_point is required for a plain log-prob function")
        initial_point = model.initial_point()
    if initial_cov is None:
        if model is None:
            raise ValidationError("initial_cov is required for a plain log-prob function")
        initial_cov = model.initial_covariance()
    x0 = np.asarray(initial_point, float).ravel()
    ndim = x0.size
    cov = np.asarray(initial_cov, float) * float(init_scale) ** 2
    if cov.shape != (ndim, ndim):
        raise ValidationError(f"initial_cov has shape {cov.shape}, expected ({ndim}, {ndim})")
    names = names or tuple(f"p{i}" for i in range(ndim))
    units = units or ("",) * ndim
    if len(names) != ndim:
        raise ValidationError(f"{len(names)} parameter names for {ndim} dimensions")
    nw = default_n_walkers(ndim) if n_walkers is None else int(n_walkers)
    if nw < 2 * ndim:
        raise ValidationError(f"n_walkers = {nw} is too few for {ndim} parameters "
                              f"(need >= {2 * ndim})")
    n_ens = int(n_ensembles)
    if n_ens < 1:
        raise ValidationError(f"n_ensembles must be >= 1, got {n_ensembles!r}")
    rule = StoppingRule(int(max_steps), float(min_tau_multiple), float(tau_rtol),
                        int(check_every), float(burn_in_tau), str(stop_rule),
                        float(target_ess), float(min_n_over_tau), float(max_rhat))
    ss = _seed_sequence(seed)
    bounds = pri.bounds if pri is not None else None
    # A model target is evaluated one half-ensemble per call (.batch: the priors and the
    # likelihood in compiled loops): the same values as walker by walker,
    # without the per-walker Python overhead. A pool keeps emcee's per-walker map.
    vectorize = has_blobs and pool is None
    lp_fn = batch_log_posterior(fn) if vectorize else fn

    samplers, states, paths, resumed = [], [], [], []
    stored_entropy = None
    opened = [_open_backend(backend, k, n_ens, nw, ndim) for k in range(n_ens)]
    its = [it for _, _, it in opened]
    if any(its) and not all(its):
        raise ValidationError(f"backend {opened[0][1]}: only {sum(map(bool, its))} of {n_ens} "
                              "ensembles have a stored chain; resume with the original "
                              "n_ensembles or use a new file")
    for k, child in enumerate(ss.spawn(n_ens)):
        init_seq, mcmc_seq = child.spawn(2)
        be, path, it = opened[k]
        paths.append(path)
        sampler = emcee.EnsembleSampler(
            nw, ndim, lp_fn, pool=None if vectorize else pool,
            moves=make_moves(moves), backend=be, vectorize=vectorize,
            blobs_dtype=_BLOBS_DTYPE if has_blobs else None)
        if it:
            stored = _hdf_attr(be, "bayesmeteor_seed_entropy")
            stored_entropy = stored_entropy or stored
            if seed is not None and stored is not None and stored != str(ss.entropy):
                warnings.warn(f"resuming {path}: it was started with seed entropy {stored}, "
                              f"not {ss.entropy}; the stored generator state continues",
                              stacklevel=2)
            states.append(None)  # emcee restarts from the backend's last state
        else:
            rs = np.random.RandomState(np.random.MT19937(mcmc_seq))
            sampler.random_state = rs.get_state()
            if not np.array_equal(sampler.random_state[1], rs.get_state()[1]):
                raise RuntimeError("could not seed emcee's generator")  # emcee API change
            coords = initial_walkers(fn, x0, cov, nw, np.random.default_rng(init_seq),
                                     bounds=bounds, has_blobs=has_blobs,
                                     max_attempts=max_init_attempts, max_drop=init_max_drop)
            if not emcee.ensemble.walkers_independent(coords):
                raise ConvergenceError("initial walkers are not linearly independent: the "
                                       "initial covariance is (nearly) singular")
            states.append(emcee.State(coords, random_state=sampler.random_state))
            _hdf_attr(be, "bayesmeteor_seed_entropy", str(ss.entropy))
        samplers.append(sampler)
        resumed.append(it)

    # Bring every ensemble to the same length (only differs for a run killed mid-chunk).
    n_done = max(resumed)
    for k, s in enumerate(samplers):
        if resumed[k] and resumed[k] < n_done:
            states[k] = s.run_mcmc(None, n_done - resumed[k], progress=False)
    quantities, mon_vars, circular = _monitored(model, names, x0, ess_vars)
    monitor = ConvergenceMonitor(rule, quantities, mon_vars, circular, thin)
    stop = False
    if n_done:  # resumed: replay the checks made so far (the rule depends on earlier ones)
        stored = [s.get_chain() for s in samplers]
        for step in range(rule.check_every, n_done + 1, rule.check_every):
            if monitor.due(step) or step >= rule.max_steps:
                stop = monitor.update(step, [c[:step] for c in stored],
                                      final=step >= rule.max_steps) and step == n_done

    pbar = None
    if progress:
        from tqdm.auto import tqdm

        pbar = tqdm(total=rule.max_steps, initial=min(n_done, rule.max_steps),
                    desc=f"emcee {n_ens}x{nw} walkers", unit="step")
    try:
        while n_done < rule.max_steps and not stop:
            n_chunk = min(rule.check_every - n_done % rule.check_every, rule.max_steps - n_done)
            for k, s in enumerate(samplers):
                states[k] = s.run_mcmc(states[k], n_chunk, progress=False,
                                       skip_initial_state_check=True)
            n_done += n_chunk
            if pbar is not None:
                pbar.update(n_chunk)
            if (n_done % rule.check_every == 0 and monitor.due(n_done)) \
                    or n_done >= rule.max_steps:
                stop = monitor.update(n_done, [s.get_chain() for s in samplers],
                                      final=n_done >= rule.max_steps)
                if pbar is not None and monitor.tau_history:
                    pbar.set_postfix(tau=f"{np.max(monitor.tau_history[-1]):.1f}")
    finally:
        if pbar is not None:
            pbar.close()
    if not monitor.check_steps or monitor.check_steps[-1] != n_done:
        monitor.update(n_done, [s.get_chain() for s in samplers], final=True)

    chain = np.stack([s.get_chain() for s in samplers])
    logp = np.stack([s.get_log_prob() for s in samplers])
    blobs = {}
    if has_blobs:
        b = [s.get_blobs() for s in samplers]
        blobs = {key: np.stack([bi[key] for bi in b]) for key, _ in _BLOBS_DTYPE}
    acc = np.stack([s.acceptance_fraction for s in samplers])
    diag = compute_diagnostics(chain, acc, monitor, names, thin=thin)
    settings = {
        "seed": "" if seed is None else str(seed if not isinstance(seed, np.random.SeedSequence)
                                            else seed.entropy),
        "seed_entropy": stored_entropy or str(ss.entropy), "moves": _describe_moves(moves),
        "n_walkers": nw,
        "n_ensembles": n_ens, "max_steps": rule.max_steps,
        "min_tau_multiple": rule.min_tau_multiple, "tau_rtol": rule.tau_rtol,
        "check_every": rule.check_every, "burn_in_tau": rule.burn_in_tau,
        "stop_rule": rule.rule, "target_ess": rule.target_ess,
        "min_n_over_tau": rule.min_n_over_tau, "max_rhat": rule.max_rhat,
        "init_scale": float(init_scale),
        "init_max_drop": "" if init_max_drop is None else float(init_max_drop),
        "backend": ",".join(sorted({p for p in paths if p})),
        "resumed_from_step": int(max(resumed)),
    }
    last = monitor.measurements[-1] if monitor.measurements else None
    cache = None
    if last is not None and monitor.last_extra and (
            last["step"], last["burn_in"], last["thin"]) == (diag.n_steps, diag.burn_in,
                                                             diag.thin):
        cache = monitor.last_extra              # derived arrays of exactly these draws
    return SamplingResult(names, units, chain, logp, blobs, diag, settings, model=model,
                          priors=pri, samplers=samplers, derived_cache=cache)
