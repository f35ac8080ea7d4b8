"""Helpers shared by fit_preatmosphere.py (makes the correction table) and
bench_preatmosphere.py (scores it): the training meteoroid classes and speeds, the model
variants (atmospheres, luminous efficiencies), the per-meteor records and a resumable JSONL
cache."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from pathlib import Path

import numpy as np

from bayesmeteor.evaluation.scoring import criteria_for, trajectory_errors
from bayesmeteor.results.preatmosphere import solution_features, truth_features
from bayesmeteor.simulate.showers import get_shower
from bayesmeteor.simulate.systems import get_system

CLASS_BASE = {"porous": "DRA", "cometary": "PER", "asteroidal": "GEM"}
"""Meteoroid class -> the shower whose radiant, density distribution, ablation coefficient and
mass ranges it takes (Draconid: 100-400 kg/m^3, sigma 0.21; Perseid: log10 rho ~ N(2.93, 0.13),
sigma 0.1; Geminid: 1000-3000 kg/m^3, sigma 0.042 s^2/km^2)."""

SPEEDS_KM_S = (14.0, 22.0, 32.0, 42.0, 55.0, 68.0)
"""Geocentric speeds of the training showers (each class at each speed)."""

LUM_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)
"""Luminous efficiencies of the training, as factors of the simulator's 0.7 % (0.18-2.8 %: the
spread of published values for faint meteors, so that the magnitude term's scatter covers a
luminous efficiency other codes may assume)."""

MSIS_VARIANTS = tuple(
    (f"2015-{m:02d}-15T{h:02d}:22", (70.0, 150.0, 250.0)[(i + j) % 3])
    for i, m in enumerate((1, 4, 7, 10)) for j, h in enumerate((2, 6, 10)))
"""NRLMSISE-00 profiles of the training: the 15th of January, April, July and October at 21,
01 and 05 h local time (02:22, 06:22, 10:22 UTC), F10.7 = F10.7a cycling 70/150/250 sfu over
months and hours, Ap = 4, above the moderate network's centre (43.45 N, 80.58 W)."""

_CENTRE = (43.45, -80.58)


def v_inf_km_s(vg_km_s: float) -> float:
    return math.sqrt(vg_km_s ** 2 + 11.186 ** 2)


def training_shower(cls: str, vg_km_s: float):
    """The base shower of ``cls`` at geocentric speed ``vg_km_s``; its mass ranges shifted by
    3 log10(v_base / v) (light ~ m v^3) so the brightness distribution stays comparable."""
    base = get_shower(CLASS_BASE[cls])
    shift = 3.0 * math.log10(v_inf_km_s(base.vg_km_s) / v_inf_km_s(vg_km_s))
    ranges = tuple((c, lo + shift, hi + shift) for c, lo, hi in base.mass_ranges)
    return dataclasses.replace(base, code=f"{CLASS_BASE[cls]}{int(vg_km_s)}", vg_km_s=vg_km_s,
                               vg_sigma_km_s=0.5, vg_drift_km_s_per_deg=0.0, mass_ranges=ranges,
                               orbit_limits=())


def lum_system(name: str, factor: float):
    """System ``name`` whose meteors are ``factor`` times as luminous: the luminous efficiency
    enters only as I = tau x (power), so tau x f is P0m / f for every station."""
    s = get_system(name)
    if factor == 1.0:
        return s
    st = tuple(dataclasses.replace(x, p0m_w=x.p0m_w / factor) for x in s.stations)
    return dataclasses.replace(s, stations=st)


def msis_name(date: str, f107: float) -> str:
    return f"msis-{date[5:7]}-{date[11:13]}h-{int(f107)}"


def atmospheres(names=None) -> dict:
    """Atmosphere variants by name: "polynomial" (WMPL's fit), "msis-<month>-<F10.7>" tables,
    and "exponential" (H = 6 km, 5.6e-7 kg/m^3 at 100 km; held out)."""
    from bayesmeteor.models.ablation_reference import exponential_atmosphere
    from bayesmeteor.models.atmosphere import AtmosphereTable

    out = {"polynomial": "polynomial"}
    for date, f in MSIS_VARIANTS:
        key = msis_name(date, f)
        if names is None or key in names:
            out[key] = AtmosphereTable.from_msis(date, *_CENTRE, f107=f, f107a=f, ap=4.0,
                                                 h_min=10e3, h_max=200e3, dh=200.0)
    out["exponential"] = exponential_atmosphere()
    return out if names is None else {k: v for k, v in out.items() if k in names}


def dv_true_m_s(event) -> float:
    """v_inf - v_b of a simulated event (m/s): the two-body speed at the first detected point
    minus the true speed there."""
    tr = event.truth
    return (float(tr["v_init_two_body_km_s"]) - float(tr["v_init_km_s"])) * 1e3


def truth_record(event, **meta) -> dict:
    tr = event.truth
    return dict(meta, event=event.name, features=truth_features(event).to_dict(),
                dv_m_s=dv_true_m_s(event), mass_kg=tr["mass_kg"],
                density_kg_m3=tr["density_kg_m3"], v_top_km_s=tr["v_top_km_s"])


def solve_record(event, methods, seed: int, correct=None, **meta) -> dict:
    """Solve ``event`` with each method (names, or a mapping name -> solve options); per method
    the estimate, its stated speed sigma, the solution's features, the errors against the
    truth and, with ``correct`` (a callable ``(solution, event) -> corrected solution``, or a
    mapping of such callables by name), the corrected solution's errors and calibration
    inputs (under ``"corrected"``, or under each name)."""
    from bayesmeteor.evaluation.calibration import calibration_inputs
    from bayesmeteor.methods import solve
    from bayesmeteor.results.preatmosphere import formal_uncertainty

    rec = dict(meta, event=event.name, dv_m_s=dv_true_m_s(event),
               v_b_m_s=float(event.truth["v_init_km_s"]) * 1e3, methods={})
    options = methods if isinstance(methods, dict) else {m: {} for m in methods}
    corrections = correct if isinstance(correct, dict) else (
        {} if correct is None else {"corrected": correct})
    for m, opts in options.items():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sol = solve(event, m, seed=seed, **opts)
                if sol.uncertainty is None:
                    sol.uncertainty = formal_uncertainty(sol)
                feats = solution_features(sol, event).to_dict()
        except Exception as exc:  # noqa: BLE001 - a failed solve is a result
            rec["methods"][m] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        out = {"v_hat_m_s": sol.v_init_m_s,
               "sigma_m_s": sol.v_init_sigma_m_s if math.isfinite(sol.v_init_sigma_m_s)
               else None,
               "features": feats,
               "errors": trajectory_errors(event.truth, sol),
               "calibration": calibration_inputs(event.truth, sol)}
        for name, fn in corrections.items():
            try:
                c = fn(sol, event)
                pre = c.extra["preatmosphere"]
                out[name] = {"v_hat_m_s": c.v_init_m_s, "dv_m_s": pre["dv_m_s"],
                             "sigma_dv_m_s": pre["sigma_m_s"],
                             "atm_m_s": pre["atmosphere"]["mean_m_s"],
                             "method_m_s": pre["shortfall"]["bias_m_s"],
                             "variant": pre["variant"], "n_warnings": len(pre["warnings"]),
                             "errors": trajectory_errors(event.truth, c),
                             "calibration": calibration_inputs(event.truth, c)}
            except Exception as exc:  # noqa: BLE001
                out[name] = {"error": f"{type(exc).__name__}: {exc}"}
        rec["methods"][m] = out
    return rec


def kept(errors: dict, system: str) -> bool:
    """The meteors the calibration statistics use (evaluation.calibration.calibrate_group):
    not removed by the convergence cut, with an orbit, radiant error inside the window."""
    c = criteria_for(system)
    conv = errors.get("convergence_deg")
    if conv is not None and conv < c.min_convergence_deg:
        return False
    return bool(errors.get("ok")) and errors["theta_deg"] <= c.window_radiant_deg


class Cache:
    """Append-only JSONL file of records keyed by ``key``; resumable."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rows = {}
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                if line.strip():
                    r = json.loads(line)
                    self.rows[r["key"]] = r

    def __contains__(self, key) -> bool:
        return key in self.rows

    def add(self, rec: dict) -> None:
        self.rows[rec["key"]] = rec
        with self.path.open("a") as f:
            f.write(json.dumps(_clean(rec)) + "\n")

    def values(self) -> list[dict]:
        return list(self.rows.values())


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    return x
