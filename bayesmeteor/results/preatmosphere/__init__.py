"""Calibrated correction of the initial speed for the deceleration before the first detected
point (issue 14, part 2): ``bayesmeteor.solve(event, method, preatmosphere="auto")``.

Every method measures the speed at the first detected point ``v_b``; a faint meteor has
already lost 0.05-0.3 km/s to drag above it, so V_g is biased low and, through the zenith
attraction, the geocentric radiant is shifted. The correction adds ``dv`` to the method's
``v_init`` (keeping the direction), recomputes the orbit and propagates the scatter of ``dv``
into the stated uncertainties.

**Definition.** ``v_inf`` is the speed the meteoroid would have *at the begin point* if there
were no atmosphere: the top-of-atmosphere speed carried down to the begin point by gravity
alone, ``sqrt(V_g^2 + 2 GM / r_b)`` (the simulator's ``v_init_two_body_km_s``; its
``v_top_km_s`` is the same speed at 180 km, 20-40 m/s lower by the gravity gained on the way
down). It is the speed :func:`~bayesmeteor.results.orbit.compute_orbit` needs at the begin
point. The correction is ``dv = v_inf - v_hat`` with ``v_hat`` the method's estimate, in two
parts (:mod:`.table`): the atmospheric loss ``v_inf - v_b`` (physics, the same for every
method, learned from the simulator's truth across atmospheres, luminous efficiencies,
densities and speeds) and the method's own shortfall ``v_b - v_hat`` (learned per method from
solved simulations).

Modules: :mod:`.features` (what the correction is conditioned on), :mod:`.table` (the JSON
table, its prediction and its fits), :mod:`.apply` (Solutions and posterior DataTrees). The
shipped table is ``bayesmeteor/data/preatmosphere/preatmosphere_v1.json``, made by
``python benchmarks/fit_preatmosphere.py`` (the command is recorded in the file).
"""

from bayesmeteor.results.preatmosphere.apply import (
    correct_posterior,
    correct_solution,
    formal_uncertainty,
    resolve_option,
)
from bayesmeteor.results.preatmosphere.features import (
    Features,
    solution_features,
    truth_features,
)
from bayesmeteor.results.preatmosphere.table import (
    Correction,
    PreatmosphereError,
    PreatmosphereTable,
    default_table_path,
    load_table,
)

__all__ = ["Correction", "Features", "PreatmosphereError", "PreatmosphereTable",
           "correct_posterior", "correct_solution", "default_table_path", "formal_uncertainty",
           "load_table", "resolve_option", "solution_features", "truth_features"]
