"""Degenerate geometry never yields a confident wrong answer: a two-station all-sky Perseid
with nearly parallel station planes (0.5 deg in the simulator's truth) makes the lines of sight
fit a line whose speed is not a meteor's; every method refuses it with a GeometryError."""

from __future__ import annotations

import pytest

import bayesmeteor as bm
from bayesmeteor.errors import GeometryError
from bayesmeteor.simulate.api import simulate_one


@pytest.fixture(scope="module")
def degenerate():
    ev = simulate_one("allsky", "PER", seed=7, index=6)
    assert ev.truth["max_convergence_angle_deg"] < 1.0
    ref = next(k for k, v in ev.truth["time_offsets_s"].items() if v == 0.0)
    return ev, {"max_toffset": 2.0, "reference_station": ref}


@pytest.mark.parametrize("method,extra", [("los", {}), ("mc", {"mc_runs": 5})])
def test_degenerate_geometry_is_refused(degenerate, method, extra):
    ev, opts = degenerate
    with pytest.raises(GeometryError, match="geometry does not determine the trajectory"):
        bm.solve(ev, method, seed=1, **opts, **extra)


def test_degenerate_geometry_is_flagged_by_mpf(degenerate):
    """MPF either refuses the event or returns a fit flagged as not converged, with the
    parameters that hit their bounds named and no orbit."""
    ev, opts = degenerate
    try:
        sol = bm.solve(ev, "mpf-const", seed=1, **opts)
    except GeometryError as exc:
        assert "geometry does not determine the trajectory" in str(exc)
        return
    assert sol.optimizer["converged"] is False
    assert any("bound" in w for w in sol.optimizer["warnings"])
    assert sol.orbit is None and sol.orbit_error
