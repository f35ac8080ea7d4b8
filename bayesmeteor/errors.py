"""The package's exception hierarchy.

Every error raised on purpose by bayesmeteor derives from :class:`BayesMeteorError`, which
subclasses :class:`ValueError` so that callers that only know "bad value" still catch it.
Messages name the file, station, field and value at fault.
"""

from __future__ import annotations

__all__ = [
    "BayesMeteorError",
    "EventFormatError",
    "ValidationError",
    "GeometryError",
    "ConvergenceError",
    "PriorError",
    "OrbitError",
]


class BayesMeteorError(ValueError):
    """Base class of every bayesmeteor error."""


class EventFormatError(BayesMeteorError):
    """A file (GFE ECSV, event JSON) cannot be read as an event: bad syntax, missing keys or
    columns, unparseable values."""


class ValidationError(BayesMeteorError):
    """Observations that were read fine but make no physical or logical sense (too few stations
    or points, non-finite values, times not increasing, coordinates out of range, ...)."""


class GeometryError(BayesMeteorError):
    """The observing geometry does not determine what was asked (parallel planes, a station
    whose lines of sight are all identical, no overlap between stations, ...)."""


class ConvergenceError(BayesMeteorError):
    """An optimiser or sampler did not reach a usable answer."""


class PriorError(BayesMeteorError):
    """A prior that cannot be evaluated or sampled (empty bounds, non-positive scale, ...)."""


class OrbitError(BayesMeteorError):
    """No orbit can be computed (speed below escape speed, unbound input, ...)."""
