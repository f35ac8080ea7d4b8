"""Variants of the single-body run for robustness studies: a picklable drop-in replacement of
:func:`bayesmeteor.models.ablation.simulate_ablation` that the simulator takes as
``SimulationOptions(ablation_model=...)``.

:class:`AblationVariant` changes, on top of the simulator's meteoroid and settings:

* ``lum_eff``: another luminous efficiency (the likelihood's prior is centred on 0.7 %);
* ``settings``: :class:`~bayesmeteor.models.ablation.AblationSettings` overrides, e.g.
  ``(("ablation", "sigma"), ("integrator", "dopri5"))`` for the constant-sigma law on the
  likelihood's adaptive kernel (data from the likelihood's own equations);
* ``split_mass_loss``: a fragmenting body. When the body has lost this fraction of its mass it
  splits into two fragments of mass fractions ``split_fraction`` and ``1 - split_fraction`` (same
  speed, temperature, density and shape), which then ablate as independent single bodies. A
  camera sees one meteor: the returned length is the light-weighted centroid of the fragments'
  lengths (what a centroiding camera measures while they are unresolved), the speed that
  centroid's rate, the luminosity their sum; the mass is their sum, the temperature and
  deceleration those of the larger fragment.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.models.ablation import (
    AblationResult,
    AblationSettings,
    MeteoroidParams,
    _integrate,
    _param_vector,
    simulate_ablation,
)
from bayesmeteor.models.atmosphere import default_atmosphere

__all__ = ["AblationVariant"]


@dataclass(frozen=True)
class AblationVariant:
    """A replacement of ``simulate_ablation(params, atmosphere, settings=...)`` (module
    docstring). All fields default to "no change"."""

    lum_eff: float | None = None
    settings: tuple = ()
    split_mass_loss: float | None = None
    split_fraction: float = 0.5

    def __post_init__(self):
        if self.lum_eff is not None and not (0 < float(self.lum_eff) <= 1):
            raise ValidationError(f"AblationVariant.lum_eff = {self.lum_eff!r} must be in (0, 1]")
        if self.split_mass_loss is not None and not (0 < float(self.split_mass_loss) < 1):
            raise ValidationError(f"AblationVariant.split_mass_loss = {self.split_mass_loss!r} "
                                  "must be in (0, 1)")
        if not (0 < float(self.split_fraction) < 1):
            raise ValidationError(f"AblationVariant.split_fraction = {self.split_fraction!r} "
                                  "must be in (0, 1)")
        names = {f.name for f in dataclasses.fields(AblationSettings)}
        bad = [k for k, _ in self.settings if k not in names]
        if bad:
            raise ValidationError(f"AblationVariant.settings: unknown AblationSettings "
                                  f"field(s) {bad}")

    def __call__(self, params: MeteoroidParams, atmosphere=None, *,
                 settings: AblationSettings | None = None) -> AblationResult:
        st = dataclasses.replace(settings or AblationSettings(), **dict(self.settings))
        pm = params if self.lum_eff is None else dataclasses.replace(params,
                                                                     lum_eff=self.lum_eff)
        res = simulate_ablation(pm, atmosphere, settings=st)
        if self.split_mass_loss is None:
            return res
        return self._split(res, pm, atmosphere, st)

    def _split(self, res, pm, atmosphere, st):
        idx = np.flatnonzero(res.mass <= (1.0 - self.split_mass_loss) * pm.mass)
        if idx.size == 0 or idx[0] == 0 or res.termination == "running":
            return res
        i = int(idx[0])
        atm = default_atmosphere() if atmosphere is None else atmosphere
        p = _param_vector(pm, st)
        lims = np.array([st.h_top, st.h_cold, pm.T_a + st.dT_cold, st.m_min, st.h_min,
                         st.v_min])
        frags = []
        for f in (self.split_fraction, 1.0 - self.split_fraction):
            y0 = np.array([res.length[i], res.height[i], res.v_h[i], res.v_v[i],
                           f * res.mass[i], res.temperature[i]])
            rows, _, _ = _integrate(y0, p, st.dt, atm.h0, atm.dh, atm.coeffs, lims,
                                    int(st.max_steps), max(len(res), 16), st.stiff_lambda_dt)
            frags.append(rows)
        n = max(r.shape[0] for r in frags)
        t = res.time[i] + st.dt * np.arange(n)

        def col(rows, c, fill):
            out = np.full(n, fill)
            out[:rows.shape[0]] = rows[:, c]
            return out

        lum = [col(r, 6, 0.0) for r in frags]
        length = [col(r, 1, np.nan) for r in frags]
        # a vanished fragment keeps moving with its last speed but gives no light
        for k, r in enumerate(frags):
            m = r.shape[0]
            if m < n:
                length[k][m:] = r[-1, 1] + r[-1, 3] * st.dt * np.arange(1, n - m + 1)
        total = lum[0] + lum[1]
        w = np.where(total > 0, lum[0] / np.where(total > 0, total, 1.0), self.split_fraction)
        cen = w * length[0] + (1.0 - w) * length[1]
        big = 0 if self.split_fraction >= 0.5 else 1
        rb = frags[big]

        def join(a, b):
            return np.concatenate([a[:i], b])

        speed = np.gradient(cen, st.dt)
        mass = col(frags[0], 4, 0.0) + col(frags[1], 4, 0.0)
        with np.errstate(divide="ignore"):
            mag = np.where(total > 0, -2.5 * np.log10(np.where(total > 0, total, 1.0) / pm.P0m),
                           np.inf)
        return AblationResult(
            time=join(res.time, t), height=join(res.height, col(rb, 2, np.nan)),
            length=join(res.length, cen), speed=join(res.speed, speed),
            mass=join(res.mass, mass), temperature=join(res.temperature, col(rb, 5, np.nan)),
            luminosity=join(res.luminosity, total), abs_mag=join(res.abs_mag, mag),
            deceleration=join(res.deceleration, col(rb, 7, np.nan)),
            mass_loss_rate=join(res.mass_loss_rate, col(frags[0], 8, 0.0)
                                + col(frags[1], 8, 0.0)),
            v_h=join(res.v_h, col(rb, 9, np.nan)), v_v=join(res.v_v, col(rb, 10, np.nan)),
            termination="fragmented", params=pm, settings=st,
            atmosphere_source=res.atmosphere_source, n_substeps=res.n_substeps)

    def describe(self) -> str:
        parts = []
        if self.lum_eff is not None:
            parts.append(f"tau {self.lum_eff:g}")
        if self.settings:
            parts.append(", ".join(f"{k}={v}" for k, v in self.settings))
        if self.split_mass_loss is not None:
            parts.append(f"split at {100 * self.split_mass_loss:g} % mass loss into "
                         f"{self.split_fraction:g}/{1 - self.split_fraction:g}")
        return "; ".join(parts) or "unchanged"
