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
