"""Prior constants of the ablation likelihood (:mod:`.ablation`), shared with its starting
point (:mod:`.ablation_start`). SI units unless stated."""

from __future__ import annotations

import math

__all__ = ["LN_TAU0", "SIG_LN_TAU", "LN_GA0", "SIG_LN_GA", "RHO_RANGE", "M_RANGE",
           "SIGMA_RANGE", "H_ONSET_RANGE"]

LN_TAU0, SIG_LN_TAU = math.log(0.007), 1.0
"""Luminous efficiency: log-normal around 0.7 % with one e-fold of spread."""
LN_GA0, SIG_LN_GA = math.log(1.21), 0.35
"""Drag coefficient x shape factor Gamma A: log-normal around 1.21 (sphere, Gamma = 1)."""
RHO_RANGE = (100.0, 8000.0)
"""Bulk density range, kg/m^3 (log-uniform prior)."""
M_RANGE = (1e-10, 1e4)
"""Initial mass range, kg (log-uniform prior)."""
SIGMA_RANGE = (1e-9, 1e-6)
"""Effective ablation coefficient range, s^2/m^2."""
H_ONSET_RANGE = (60.0e3, 200.0e3)
"""Support of the ablation onset height, m."""
