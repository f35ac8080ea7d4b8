"""bayesmeteor: Bayesian meteor trajectory estimation."""

from .errors import (
    BayesMeteorError,
    ConvergenceError,
    EventFormatError,
    GeometryError,
    OrbitError,
    PriorError,
    ValidationError,
)

__version__ = "0.1.0.dev0"

__all__ = [
    "BayesMeteorError",
    "ConvergenceError",
    "EventFormatError",
    "GeometryError",
    "OrbitError",
    "PriorError",
    "ValidationError",
]

from . import frames  # noqa: E402
from .event import Event, Station  # noqa: E402
from .frames import Conventions  # noqa: E402
from .io import read_event, write_event, write_gfe  # noqa: E402

__all__ += ["Conventions", "Event", "Station", "frames", "read_event", "write_event",
            "write_gfe"]

from . import simulate  # noqa: E402
from .orbit import Orbit, compute_orbit, compute_orbits  # noqa: E402
from .simulate.api import SimulationOptions, iter_simulate, simulate_one  # noqa: E402
from .simulate.showers import FireballCase, Shower, get_shower  # noqa: E402
from .simulate.systems import StationSpec, System, get_system  # noqa: E402

__all__ += ["FireballCase", "Orbit", "Shower", "SimulationOptions", "StationSpec", "System",
            "compute_orbit", "compute_orbits", "get_shower", "get_system", "iter_simulate",
            "simulate", "simulate_one"]

from .solution import Solution, StationResult  # noqa: E402
from .solvers import available_methods, solve  # noqa: E402

__all__ += ["Solution", "StationResult", "available_methods", "solve"]


def sample(event, model: str = "mpf-linear", seed=None, **options):
    """Posterior of ``model`` for ``event`` as an ArviZ DataTree; see
    :func:`bayesmeteor.bayes.sample` (imported on first use: emcee/ArviZ are heavy)."""
    from .bayes import sample as _sample

    return _sample(event, model, seed, **options)


__all__ += ["sample"]
