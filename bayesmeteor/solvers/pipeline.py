"""The classical pipeline: intersecting planes -> lines of sight -> clock offsets -> re-fit with
gravity at the corrected times -> outlier rejection -> velocities -> :class:`Solution`.

Methods registered here: ``"ip"``, ``"los"``, ``"los-fhav"`` (see :func:`bayesmeteor.solve`).

Pipeline (WMPL's ``Trajectory.run`` in outline, §3.2 of the algorithm reference, with the steps
iterated to a fixed point instead of run a fixed number of times):

1. Rays at zero (or user-fixed) offsets; IP solution (the seed; convergence angles).
2. LoS fit without gravity.
3. Repeat until the offsets and the line change by less than 1e-4 of their uncertainties (at
   least 1e-9 s, 1e-11 rad, 1e-5 m; :func:`_tolerances`): project the rays
   onto the current line (with the current gravity drop), estimate the offsets from the
   lengths, re-derive station positions and (for az/alt data) lines of sight at the corrected
   times, and re-fit the line with gravity (t0 = the earliest corrected time).
4. Reject points whose angular residual exceeds ``mean + 3 RMS`` of their station (kept if
   fewer than 4 points would remain; never below 10 mas), and repeat step 3 once.
5. Lengths from the begin point, sliding-fit / FHAV / average speeds, lags, residuals, heights,
   orbit.

For ``"ip"`` the line of steps 2-3 is the IP line itself (planes re-fitted at every pass with
the corrected times, no gravity) and v_init is the FHAV of the rays projected onto it. WMPL's
"IP" instead takes FHAV from the *LoS* projection and refers its orbit to the average point
with a rotation correction; here IP is self-contained and, being inertial, needs no rotation
correction (its orbit is referred to the begin point like LoS).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bayesmeteor.errors import BayesMeteorError, GeometryError, ValidationError
from bayesmeteor.models import kernels
from bayesmeteor.models.rays import GRAVITY_MODELS, OFF, Gravity, Line, Rays, build_rays, project
from bayesmeteor.observations import frames
from bayesmeteor.results.solution import Solution, StationResult
from bayesmeteor.solvers.lines import LineFit, fit_line, ray_weights
from bayesmeteor.solvers.planes import PlanesResult, intersecting_planes
from bayesmeteor.solvers.timing import TimingResult, estimate_offsets
from bayesmeteor.solvers.velocity import average_velocity, fhav, initial_slope_guess, sliding_fit

__all__ = ["DEFAULTS", "Context", "Fit", "resolve_options", "run_pipeline", "fit_event",
           "line_solver", "solution_of", "make_gravity", "lengths", "reject_outliers",
           "timing_step", "converge", "build_solution", "attach_orbit", "check_speed",
           "timing_info", "StationLengths", "Kinematics", "kinematics", "end_row"]

_ARCSEC = np.pi / 180.0 / 3600.0

DEFAULTS = {
    "max_toffset": 2.0,          # s, search window of free clock offsets (from the reference)
    "max_toffset_auto": 10.0,    # s, widen the window up to this when an offset ends on it
    "fixed_offsets": None,       # {station id: s} held fixed
    "reference_station": None,   # id fixed at 0 s (default: the station with most points)
    "estimate_timing": True,     # False: offsets = fixed ones (else 0)
    "estimate_trusted_offsets": False,  # True: estimate the offsets of trusted clocks too
    "timing_degree": "auto",     # degree of the shared length polynomial (or BIC "auto")
    "gravity": True,             # gravity drop in the LoS model
    "gravity_factor": 1.0,       # scales the drop (1 = free fall)
    "gravity_model": "integrated",  # or "constant" (1/2 g0 t^2), "inverse_square" (v_z)
    "reject_outliers": True,     # 3-sigma point rejection, one extra pass
    "outlier_sigma": 3.0,
    "loss": "l2",                # "l2" (least squares) or "l1" (sum of angles, soft-L1)
    "l1_scale_arcsec": 1.0,      # f_scale of the "l1" loss
    "station_weights": None,     # None or "incidence" (WMPL's sin^2 q_j)
    "min_convergence_deg": 0.5,  # GeometryError below this best-pair convergence angle
    "v_init_part": 0.25,         # sliding fit: smallest fraction of points
    "velocity_f_scale": 1.0,     # sliding fit: soft-L1 scale, m
    "max_passes": 12,            # fixed-point iterations of step 3
    "orbit": True,               # compute the orbit (bayesmeteor.results.orbit)
}


def resolve_options(options: dict, extra_defaults: dict | None = None) -> dict:
    """``DEFAULTS`` (plus a method's ``extra_defaults``) updated with ``options``; unknown
    names raise ValidationError."""
    allowed = dict(DEFAULTS)
    allowed.update(extra_defaults or {})
    bad = sorted(set(options) - set(allowed))
    if bad:
        raise ValidationError(f"unknown solver option(s) {', '.join(map(repr, bad))}; known: "
                              f"{', '.join(sorted(allowed))}")
    allowed.update(options)
    if allowed["gravity_model"] not in GRAVITY_MODELS:
        raise ValidationError(f"option 'gravity_model' = {allowed['gravity_model']!r} must be "
                              f"one of {', '.join(map(repr, GRAVITY_MODELS))}")
    if not 0.0 <= float(allowed["gravity_factor"]) <= 2.0:
        raise ValidationError(f"option 'gravity_factor' = {allowed['gravity_factor']!r} must "
                              "be in [0, 2]")
    return allowed


@dataclass
class Context:
    """An event and the resolved options: reference station index, offsets held fixed by
    index (the user's ``fixed_offsets`` and, unless ``estimate_trusted_offsets``, 0 for every
    trusted clock), the trusted stations, and the clock-offset search window in use (s; the
    pipeline widens it, :mod:`.timing`)."""

    event: object
    opts: dict
    ref: int
    fixed: dict
    trusted: tuple = ()
    window: float | None = None
    sites: tuple = field(default=())

    @classmethod
    def create(cls, event, opts: dict) -> Context:
        ids = event.station_ids
        fixed = {}
        for sid, val in dict(opts["fixed_offsets"] or {}).items():
            if sid not in ids:
                raise ValidationError(f"option 'fixed_offsets': event {event.name!r} has no "
                                      f"station {sid!r}; it has {', '.join(ids)}")
            try:
                fixed[ids.index(sid)] = float(val)
            except (TypeError, ValueError):
                raise ValidationError(f"option 'fixed_offsets': station {sid!r} offset {val!r} "
                                      "is not a number") from None
        trusted = ()
        if not opts["estimate_trusted_offsets"]:
            trusted = tuple(j for j, s in enumerate(event.stations)
                            if getattr(s, "clock_trusted", False) and j not in fixed)
            for j in trusted:
                fixed[j] = 0.0
        if opts["reference_station"] is not None:
            ref = event.index(str(opts["reference_station"]))
            if trusted and ref not in trusted and ref not in fixed:
                raise ValidationError(
                    f"option 'reference_station' = {ids[ref]!r}: the trusted clocks of event "
                    f"{event.name!r} ({', '.join(ids[j] for j in trusted)}) are held at 0 s, "
                    "so the reference must be one of them; or pass "
                    "estimate_trusted_offsets=True to estimate their offsets too")
        elif trusted:
            ref = max(trusted, key=lambda j: event.stations[j].n)
        else:
            ref = int(np.argmax([s.n for s in event.stations]))
        window = float(opts["max_toffset"])
        if not window > 0:
            raise ValidationError(f"option 'max_toffset' = {opts['max_toffset']!r} must be "
                                  "> 0 s")
        sites = tuple(getattr(event, "site_index", range(len(ids))))
        return cls(event, opts, ref, fixed, trusted, window, sites)

    def initial_offsets(self) -> np.ndarray:
        off = np.zeros(len(self.event.stations))
        for j, v in self.fixed.items():
            off[j] = v
        return off

    def widen_to(self) -> float | None:
        """The widest window of the automatic widening (None: no widening)."""
        v = self.opts["max_toffset_auto"]
        return None if v is None else float(v)


# --------------------------------------------------------------------------- steps


def make_gravity(ctx: Context, rays: Rays, line: Line, v_init: float | None = None,
                 timing: TimingResult | None = None) -> Gravity:
    """Gravity for the current rays and line (:class:`~.rays.Gravity`): tangent time ``t0`` =
    earliest used corrected time, ``r0`` = geocentric distance of that point on the line, the
    length model of ``timing`` for the ``integrated`` model, ``vz`` from ``v_init`` for the
    ``inverse_square`` one."""
    opts = ctx.opts
    factor = float(opts["gravity_factor"]) if opts["gravity"] else 0.0
    if factor == 0.0:
        return OFF
    idx = np.flatnonzero(rays.used)
    k = idx[np.argmin(rays.t[idx])]
    _, _, _, lp = kernels.closest_points(rays.S[k:k + 1], rays.u[k:k + 1], line.point,
                                         line.radiant)
    r0 = float(np.linalg.norm(lp[0]))
    vz = 0.0
    if opts["gravity_model"] == "inverse_square" and v_init:
        vz = -float(v_init) * float(np.dot(line.radiant, lp[0] / r0))
    length = None
    if timing is not None:
        length = (timing.coefficients, timing.centre, timing.half_span)
    return Gravity(t0=float(rays.t[k]), r0=r0, vz=vz, factor=factor,
                   model=opts["gravity_model"], point=lp[0].copy(), radiant=line.radiant,
                   length=length)


def lengths(rays: Rays, proj) -> tuple[np.ndarray, int]:
    """Lengths from the begin point (m, all rows) and the row of the begin point: of the
    stations' first used points, the one earliest along the track (largest ``tau``)."""
    firsts = [sl.start + int(np.flatnonzero(rays.used[sl])[0]) for sl in rays.slices
              if rays.used[sl].any()]
    kb = max(firsts, key=lambda k: proj.tau[k])
    return proj.tau[kb] - proj.tau, kb


def reject_outliers(rays: Rays, angle: np.ndarray, n_sigma: float = 3.0, min_keep: int = 4,
                    floor_rad: float = 1e-2 * _ARCSEC) -> np.ndarray:
    """New ``used`` mask: per station, points with residual above ``mean + n_sigma RMS`` (and
    above ``floor_rad``, so noise-free data lose nothing) are dropped, unless fewer than
    ``min_keep`` points would remain."""
    used = rays.used.copy()
    for sl in rays.slices:
        u = used[sl]
        g = angle[sl][u]
        if g.size == 0:
            continue
        thr = max(g.mean() + n_sigma * np.sqrt(np.mean(g ** 2)), floor_rad)
        bad = u & (angle[sl] > thr)
        if bad.any() and u.sum() - bad.sum() >= min_keep:
            used[sl] = u & ~bad
    return used


class StationLengths:
    """``fn(j, dt)``: station ``j``'s model lengths ``-tau`` (used points) with its clock
    corrected by ``dt``: the station moved to the trial times by the rotation kernel and, for
    azimuth/altitude data, its lines of sight rotated with the Earth (RA/Dec ones are fixed to
    the stars; the change of diurnal aberration is negligible). One numba kernel
    (:func:`bayesmeteor.models.kernels.station_lengths`) serves both the call and the timing
    refinement, which evaluates it itself from :meth:`kernel_rows`."""

    def __init__(self, ctx: Context, rays: Rays, line: Line, grav: Gravity):
        self.earth = ctx.event.earth.kernel_arrays()
        self.line = (np.ascontiguousarray(line.point, dtype=float),
                     np.ascontiguousarray(line.radiant, dtype=float))
        self.grav = grav.kernel_args()
        self.data = []
        for j, sl in enumerate(rays.slices):
            k = np.flatnonzero(rays.used[sl]) + sl.start
            t_raw = np.ascontiguousarray(rays.t_raw[k])
            itrs = np.ascontiguousarray(np.tile(rays.itrs[j], (k.size, 1)))
            u = np.ascontiguousarray(rays.u[k])
            azalt = ctx.event.stations[j].directions == "azalt"
            los_itrs = (np.ascontiguousarray(ctx.event.earth.gcrs_to_itrs(u, rays.t[k]))
                        if azalt else u)
            self.data.append((t_raw, itrs, u, los_itrs, azalt))

    def __call__(self, j: int, dt: float) -> np.ndarray:
        t_raw, itrs, u, los_itrs, azalt = self.data[j]
        return kernels.station_lengths(t_raw, itrs, u, los_itrs, azalt, float(dt), *self.earth,
                                       *self.line, *self.grav)

    def kernel_rows(self, stations) -> tuple:
        """The rows of ``stations`` concatenated for :func:`.timing_fit.refine_offsets`:
        ``(azalt per station, itrs, u, los_itrs, *earth, P0, R, *gravity)``."""
        def cat(i):
            return np.ascontiguousarray(np.concatenate([self.data[j][i] for j in stations]))

        azalt = np.array([self.data[j][4] for j in stations], dtype=np.bool_)
        c2i, pom, era0, rate = self.earth
        return (azalt, cat(1), cat(2), cat(3), np.ascontiguousarray(c2i),
                np.ascontiguousarray(pom), float(era0), float(rate), *self.line, *self.grav)


def timing_step(ctx: Context, rays: Rays, line: Line, grav: Gravity, grid: bool) -> TimingResult:
    """Clock offsets from the rays projected onto ``line`` (the stations moved to every trial
    offset, see :class:`StationLengths`); ``grid`` brackets them first. Its ``rms_s`` is this
    project's smooth counterpart of WMPL's timing cost (usable e.g. to rank Monte Carlo runs)."""
    opts = ctx.opts
    fixed = ctx.fixed
    if not opts["estimate_timing"]:       # only the shared length curve is fitted
        fixed = {j: float(rays.offsets[j]) for j in range(rays.n_stations)}
    window = float(opts["max_toffset"]) if ctx.window is None else float(ctx.window)
    return estimate_offsets(rays.per_station(rays.t_raw), [None] * rays.n_stations,
                            reference=ctx.ref, fixed=fixed, max_toffset=window,
                            widen_to=ctx.widen_to(), degree=opts["timing_degree"],
                            initial=rays.offsets, grid=grid, names=rays.station_ids,
                            lengths_fn=StationLengths(ctx, rays, line, grav))


def _fhav_speed(rays: Rays, proj) -> float:
    L, _ = lengths(rays, proj)
    return fhav(rays.t[rays.used], L[rays.used])[0]


def converge(ctx: Context, rays: Rays, line: Line, solve_line, gravity_on: bool,
              grid: bool, grav: Gravity = OFF):
    """Step 3 of the module docstring: alternate ``timing_step`` and
    ``solve_line(rays, previous_line, gravity) -> (line, info)`` from ``line`` until both
    settle. Returns (rays, line, info, gravity, timing, passes, converged)."""
    timing, info, it, converged = None, None, 0, False
    for it in range(1, int(ctx.opts["max_passes"]) + 1):
        timing = timing_step(ctx, rays, line, grav, grid=grid and it == 1)
        ctx.window = timing.window          # a widened window stays widened
        d_off = float(np.max(np.abs(timing.offsets - rays.offsets)))
        if d_off > 0:
            rays = build_rays(ctx.event, timing.offsets, used=rays.used)
        v = None
        if ctx.opts["gravity_model"] == "inverse_square":
            v = _fhav_speed(rays, project(rays, line, grav))
        grav_new = make_gravity(ctx, rays, line, v, timing) if gravity_on else OFF
        new, info = solve_line(rays, line, grav_new)
        d_ang = float(np.linalg.norm(new.radiant - line.radiant))
        d = new.point - line.point
        d_pos = float(np.linalg.norm(d - np.dot(d, line.radiant) * line.radiant))
        line, grav = new, grav_new
        tol_t, tol_a, tol_p = _tolerances(info, timing, rays)
        if it > 1 and d_off < tol_t and d_ang < tol_a and d_pos < tol_p:
            converged = True
            break
    return rays, line, info, grav, timing, it, converged


def _tolerances(info, timing, rays) -> tuple[float, float, float]:
    """Convergence tolerances of the passes (offsets s, direction rad, position m): 1e-4 of
    the statistical uncertainties (noisy data then stop once the remaining change is
    irrelevant; the optimiser's own jitter is ~1e-9 rad), never below 1e-9 s, 1e-11 rad and
    1e-5 m (noise-free data then converge to ~1e-12 of everything)."""
    sig_a = sig_p = sig_t = 0.0
    if isinstance(info, LineFit) and np.all(np.isfinite(info.covariance)):
        sig_a = float(np.sqrt(np.trace(info.radiant_covariance)))
        sig_p = float(np.sqrt(info.covariance[2, 2] + info.covariance[3, 3]))
    if timing is not None and np.isfinite(timing.rms_s):
        sig_t = timing.rms_s / np.sqrt(max(int(rays.used.sum()), 1))
    return max(1e-9, 1e-4 * sig_t), max(1e-11, 1e-4 * sig_a), max(1e-5, 1e-4 * sig_p)


@dataclass
class Fit:
    """The converged state of the pipeline (everything :func:`build_solution` needs)."""

    ctx: Context
    rays: Rays
    line: Line
    info: object
    grav: Gravity
    timing: TimingResult | None
    ip: PlanesResult
    passes: int
    converged: bool
    n_rejected: int


def line_solver(ctx: Context, method: str):
    """``solve_line(rays, previous_line, gravity) -> (line, info)`` of a method: the IP planes
    (``"ip"``) or the LoS fit with the context's options."""
    opts = ctx.opts
    min_q = float(opts["min_convergence_deg"])
    if method == "ip":
        def solve_line(r, prev, grav):
            res = intersecting_planes(r, grav, min_convergence_deg=min_q)
            return res.line, res
    else:
        def solve_line(r, prev, grav):
            w = ray_weights(r, prev, opts["station_weights"])
            fit = fit_line(r, prev, grav, loss=opts["loss"], weights=w,
                           l1_scale_arcsec=float(opts["l1_scale_arcsec"]))
            return fit.line, fit
    return solve_line


def fit_event(ctx: Context, method: str) -> Fit:
    """Steps 1-4 of the module docstring for ``method`` ("ip" or a LoS variant)."""
    event, opts = ctx.event, ctx.opts
    rays = build_rays(event, ctx.initial_offsets())
    min_q = float(opts["min_convergence_deg"])
    ip = intersecting_planes(rays, min_convergence_deg=min_q)
    gravity_on = bool(opts["gravity"])
    solve_line = line_solver(ctx, method)
    if method == "ip":
        line, info = ip.line, ip
    else:
        line, info = solve_line(rays, ip.line, OFF)

    rays, line, info, grav, timing, passes, conv = converge(ctx, rays, line, solve_line,
                                                             gravity_on, grid=True)
    n_rejected = 0
    if opts["reject_outliers"]:
        used = reject_outliers(rays, project(rays, line, grav).angle,
                               n_sigma=float(opts["outlier_sigma"]))
        n_rejected = int(rays.used.sum() - used.sum())
        if n_rejected:
            rays = rays.with_used(used)
            rays, line, info, grav, timing, p2, conv = converge(
                ctx, rays, line, solve_line, gravity_on, grid=False, grav=grav)
            passes += p2
    ip_final = info if method == "ip" else intersecting_planes(rays, grav,
                                                               min_convergence_deg=min_q)
    return Fit(ctx, rays, line, info, grav, timing, ip_final, passes, conv, n_rejected)


def solution_of(fit: Fit, method: str, velocity: str) -> Solution:
    """The :class:`Solution` of a converged :class:`Fit`."""
    sol = build_solution(fit.ctx, method, velocity, fit.rays, fit.line, fit.grav, fit.info,
                         fit.ip, fit.timing, fit.passes, fit.n_rejected)
    sol.optimizer["converged"] = fit.converged
    return sol


def run_pipeline(event, method: str, options: dict, velocity: str) -> Solution:
    """Run IP (``method == "ip"``) or LoS and build the Solution; ``velocity`` is "fhav" or
    "sliding" (which speed becomes v_init)."""
    ctx = Context.create(event, resolve_options(options))
    return solution_of(fit_event(ctx, "ip" if method == "ip" else "los"), method, velocity)


# --------------------------------------------------------------------------- Solution


def _geodetic(eo, points, t):
    lat, lon, h = frames.itrs_to_geodetic(eo.gcrs_to_itrs(points, t))
    return np.asarray(lat), np.asarray(lon), np.asarray(h)


def _point(lat, lon, h, t, L, k, **extra) -> dict:
    return {"lat_deg": float(lat[k]), "lon_deg": float(lon[k]), "height_m": float(h[k]),
            "t_s": float(t[k]), "length_m": float(L[k]), **extra}


@dataclass
class Kinematics:
    """The rays projected onto a line and the speeds from their lengths (the part of
    :func:`build_solution` a Monte Carlo run needs too): projection, lengths ``L`` from the
    begin row ``kb`` (m), per-station times and lengths, row weights, the sliding fit, FHAV
    speed (m/s, signed) and the chosen ``v_init`` (m/s) with its intercept and sigma."""

    proj: object
    L: np.ndarray
    kb: int
    per_t: list
    per_L: list
    w_rows: np.ndarray
    slide: object
    v_fhav: float
    c_fhav: float
    v_init: float
    c_init: float
    v_sigma: float


def kinematics(ctx: Context, rays: Rays, line: Line, grav: Gravity, velocity: str) -> Kinematics:
    """:class:`Kinematics` of ``rays`` on ``line``; ``velocity`` ("sliding" or "fhav") picks
    v_init."""
    opts = ctx.opts
    proj = project(rays, line, grav)
    L, kb = lengths(rays, proj)
    used = rays.used
    t = rays.t
    per_t = rays.per_station(t)
    per_L = rays.per_station(L)
    w_rows = ray_weights(rays, line, opts["station_weights"])
    slide = sliding_fit(t[used], L[used], w_rows[used] ** 2,
                        n_stations=int((rays.n_used() > 0).sum()),
                        v0=initial_slope_guess(per_t, per_L, float(opts["v_init_part"])),
                        part=float(opts["v_init_part"]),
                        f_scale=float(opts["velocity_f_scale"]))
    v_fh, c_fh = fhav(t[used], L[used])
    if velocity == "fhav":
        v_init, c_init, v_sig = abs(v_fh), c_fh, float("nan")
    else:
        v_init, c_init, v_sig = slide.v, slide.c, slide.sigma_v
    return Kinematics(proj, L, kb, per_t, per_L, w_rows, slide, float(v_fh), float(c_fh),
                      float(v_init), float(c_init), float(v_sig))


def end_row(rays: Rays, L: np.ndarray) -> int:
    """Row of the end point: of the stations' last used points, the one farthest along the
    track (the first such station on a tie, as :func:`build_solution`)."""
    lasts = [sl.start + int(np.flatnonzero(rays.used[sl])[-1]) for sl in rays.slices
             if rays.used[sl].any()]
    return lasts[int(np.argmax([L[k] for k in lasts]))]


def build_solution(ctx: Context, method: str, velocity: str, rays: Rays, line: Line, grav: Gravity,
                   info, ip: PlanesResult, timing: TimingResult | None, passes: int,
                   n_rejected: int) -> Solution:
    """The :class:`Solution` of a converged line: lengths, speeds (``velocity`` = "sliding" or
    "fhav" picks v_init), per-point residuals and positions, begin/end, orbit. ``info`` is the
    last LineFit (LoS) or PlanesResult (IP)."""
    event, opts = ctx.event, ctx.opts
    k = kinematics(ctx, rays, line, grav, velocity)
    proj, L, kb, per_t, per_L, w_rows, slide = (k.proj, k.L, k.kb, k.per_t, k.per_L, k.w_rows,
                                                k.slide)
    v_fh, v_init, c_init, v_sig = k.v_fhav, k.v_init, k.c_init, k.v_sigma
    used = rays.used
    t = rays.t
    lag = L - (v_init * t + c_init)

    # Residual decompositions.
    R = line.radiant
    X, Y, u = proj.model_points, proj.ray_points, rays.u
    tang = proj.residuals[:, :1] * rays.e1 + proj.residuals[:, 1:] * rays.e2
    along = -R - (u @ -R)[:, None] * u
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    cross = np.cross(u, along)
    vec = X - Y
    up = X / np.linalg.norm(X, axis=1, keepdims=True)
    vdir = up - np.sum(up * u, axis=1)[:, None] * u
    vdir /= np.linalg.norm(vdir, axis=1, keepdims=True)
    hdir = np.cross(u, vdir)
    lat, lon, h = _geodetic(event.earth, X, t)

    stations = []
    for j, sl in enumerate(rays.slices):
        uj = used[sl]
        rows = np.arange(sl.start, sl.stop)
        vel = np.full(rows.size, np.nan)
        ur = rows[uj]
        if ur.size > 1:
            vel[np.flatnonzero(uj)[1:]] = np.diff(L[ur]) / np.diff(t[ur])
        mean_u = u[sl][uj].mean(axis=0) if uj.any() else u[sl].mean(axis=0)
        inc = np.degrees(np.arctan2(np.linalg.norm(np.cross(R, mean_u)), abs(R @ mean_u)))
        ang = proj.angle[sl]
        first, last = (ur[0], ur[-1]) if ur.size else (rows[0], rows[-1])
        stations.append(StationResult(
            id=rays.station_ids[j], offset_s=float(rays.offsets[j]),
            offset_fixed=j in ctx.fixed, reference=j == ctx.ref,
            offset_on_bound=bool(timing.on_bound[j]) if timing is not None else False,
            t_s=rays.t_raw[sl].copy(), t_corr_s=t[sl].copy(), used=uj.copy(),
            model_gcrs_m=X[sl].copy(), observed_gcrs_m=Y[sl].copy(), range_m=proj.s[sl].copy(),
            residual_arcsec=ang / _ARCSEC,
            residual_along_arcsec=np.sum(tang[sl] * along[sl], axis=1) / _ARCSEC,
            residual_cross_arcsec=np.sum(tang[sl] * cross[sl], axis=1) / _ARCSEC,
            residual_m=np.linalg.norm(vec[sl], axis=1),
            residual_h_m=np.sum(vec[sl] * hdir[sl], axis=1),
            residual_v_m=np.sum(vec[sl] * vdir[sl], axis=1),
            length_m=L[sl].copy(), lag_m=lag[sl].copy(), velocity_m_s=vel,
            lat_deg=lat[sl], lon_deg=lon[sl], height_m=h[sl], incidence_deg=float(inc),
            weight=float(np.median(w_rows[sl])),
            rms_arcsec=float(np.sqrt(np.mean(ang[uj] ** 2)) / _ARCSEC) if uj.any() else np.nan,
            rms_m=float(np.sqrt(np.mean(np.sum(vec[sl][uj] ** 2, axis=1)))) if uj.any()
            else np.nan,
            begin=_point(lat, lon, h, t, L, first), end=_point(lat, lon, h, t, L, last)))

    lasts = [s.end for s in stations if s.n_used]
    end_st = int(np.argmax([e["length_m"] for e in lasts]))
    ids = rays.station_ids
    begin = _point(lat, lon, h, t, L, kb, station=ids[int(rays.station[kb])])
    end = dict(lasts[end_st], station=[s.id for s in stations if s.n_used][end_st])
    ra, dec = frames.unit_to_radec(R)

    if isinstance(info, LineFit):
        optimizer = {"cost": info.cost, "nfev": info.nfev, "success": info.success,
                     "message": info.message, "iterations": passes,
                     "rms_arcsec": info.rms_arcsec, "loss": opts["loss"]}
        rcov = info.radiant_covariance
    else:
        optimizer = {"cost": float(0.5 * np.sum(proj.angle[used] ** 2)), "nfev": 0,
                     "success": True, "message": "closed-form intersecting planes",
                     "iterations": passes, "plane_iterations": info.iterations}
        rcov = None
    sol = Solution(
        method=method, event_name=event.name, reference_utc=event.reference_utc,
        begin_gcrs_m=X[kb].copy(), begin_time_s=float(t[kb]), radiant_gcrs=R.copy(),
        ra_app_deg=float(ra), dec_app_deg=float(dec), v_init_m_s=float(v_init),
        v_init_sigma_m_s=float(v_sig), v_avg_m_s=average_velocity(per_t, per_L),
        v_fhav_m_s=float(abs(v_fh)), v_sliding_m_s=float(slide.v), velocity_method=velocity,
        time_offsets_s={s.id: s.offset_s for s in stations},
        offsets_on_bound={s.id: s.offset_on_bound for s in stations},
        offsets_fixed={s.id: s.offset_fixed for s in stations},
        reference_station=ids[ctx.ref],
        timing_rms_m=timing.rms_m if timing is not None else float("nan"),
        timing_rms_s=timing.rms_s if timing is not None else float("nan"),
        stations=stations, begin=begin, end=end,
        convergence_angle_deg=ip.max_convergence_deg,
        convergence_angles_deg=ip.convergence_deg.copy(), ip_radiant_gcrs=ip.radiant.copy(),
        radiant_covariance=rcov, optimizer=optimizer,
        gravity={"on": grav.on, "factor": grav.factor, "model": grav.model if grav.on else None,
                 "t0_s": grav.t0 if grav.on else None, "r0_m": grav.r0 if grav.on else None,
                 "vz_m_s": grav.vz if grav.on else None},
        n_rejected=n_rejected, options=dict(opts),
        offsets_unconstrained={s.id: bool(timing.unconstrained[j]) if timing is not None
                               else False for j, s in enumerate(stations)},
        timing_info=timing_info(ctx), sites=dict(zip(ids, map(int, ctx.sites))),
        extra={"sliding_fit": slide, "timing": timing, "line": line})
    check_speed(sol)
    if opts["orbit"]:
        attach_orbit(sol)
    else:
        sol.orbit_error = "not computed (orbit=False)"
    return sol


def timing_info(ctx: Context) -> dict:
    """``Solution.timing_info`` of a context: the clock-offset search window finally used and
    the one asked for (s), whether it was widened, the trusted clocks held at 0."""
    ids = ctx.event.station_ids
    asked = float(ctx.opts["max_toffset"])
    window = asked if ctx.window is None else float(ctx.window)
    return {"window_s": window, "initial_window_s": asked,
            "widened": bool(window > asked * (1 + 1e-12)),
            "trusted": [ids[j] for j in ctx.trusted]}


SPEED_RANGE_M_S = (2e3, 1e5)
"""Initial speeds a meteor can have (m/s): geocentric speeds are 11-73 km/s; the wide margins
only catch solutions that the geometry did not determine."""


def check_speed(sol: Solution) -> None:
    """GeometryError if the solution's initial speed is outside :data:`SPEED_RANGE_M_S`: the
    geometry did not determine the trajectory (nearly parallel planes, too few points), and a
    confident wrong answer must not be returned."""
    v = float(sol.v_init_m_s)
    lo, hi = SPEED_RANGE_M_S
    if not (np.isfinite(v) and lo <= v <= hi):
        raise GeometryError(
            f"event {sol.event_name!r}: method {sol.method!r} gives an initial speed of "
            f"{v / 1e3:.1f} km/s, outside the {lo / 1e3:g}-{hi / 1e3:g} km/s of meteors: the "
            f"geometry does not determine the trajectory (max convergence angle "
            f"{sol.convergence_angle_deg:.2f} deg between {len(sol.stations)} stations)")


def attach_orbit(sol: Solution) -> None:
    """Fill ``sol.orbit`` from :func:`bayesmeteor.results.orbit.compute_orbit` at the begin point,
    or record why not in ``sol.orbit_error``."""
    try:
        from bayesmeteor.results.orbit import compute_orbit
    except ImportError as exc:  # orbit chain not installed/importable
        sol.orbit_error = f"orbit module unavailable: {exc}"
        return
    try:
        sol.orbit = compute_orbit(sol.reference_utc, sol.begin_gcrs_m, sol.radiant_gcrs,
                                  sol.v_init_m_s, time_offset_s=sol.begin_time_s)
    except (BayesMeteorError, OSError) as exc:
        sol.orbit_error = f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------- methods (listed in bayesmeteor.methods)


def solve_ip(event, seed=None, **options) -> Solution:
    """Intersecting planes (Ceplecha 1987) with FHAV initial velocity."""
    return run_pipeline(event, "ip", options, velocity="fhav")


def solve_los(event, seed=None, **options) -> Solution:
    """Lines of sight (Borovička 1990) with the Paper I sliding-fit initial velocity."""
    return run_pipeline(event, "los", options, velocity="sliding")


def solve_los_fhav(event, seed=None, **options) -> Solution:
    """Lines of sight with the first-half-average initial velocity."""
    return run_pipeline(event, "los-fhav", options, velocity="fhav")
