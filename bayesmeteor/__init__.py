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
