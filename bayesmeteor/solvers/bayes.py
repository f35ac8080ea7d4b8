"""``solve(event, "bayes-<model>")``: the method lookup imports this module for any name starting
with ``bayes-``; importing :mod:`bayesmeteor.bayes` registers ``bayes-ip``, ``bayes-los``,
``bayes-mpf-const``, ``bayes-mpf-linear`` and ``bayes-mpf-exp`` (see
:func:`bayesmeteor.bayes.solve_bayes`)."""

from .. import bayes  # noqa: F401  (registers the bayes-* methods)
