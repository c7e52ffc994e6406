"""Wall models: ``WALL_MODELS`` maps the case key ``wall.model`` to the model's class.

A wall model class has a ``name``, an integer ``code`` (unique), ``terms`` (its per-particle terms
in the step, a namespace of five compiled functions: ``emps.walls.hooks``), and builds from a case:
``build() -> (wall positions, dummy positions)``, ``total_layers`` (the domain bounds follow it),
``describe() -> dict``, the diagnostics ``wall_min`` / ``contacts`` (empty without terms), and,
if its terms need data, ``engine_data(params, n_fluid) -> (wf, wi, wp)`` (arrays, and a named tuple
of its constants).

Adding a wall model is one module with its class and one line here; the tests run over this
registry.
"""

from emps.walls.multilayer import ParticleWall
from emps.walls.one_layer.model import OneLayerWall

WALL_MODELS = {cls.name: cls for cls in (ParticleWall, OneLayerWall)}
#: code -> terms namespace, for the compile-time dispatch of ``emps.walls.hooks``
WALL_TERMS = {cls.code: cls.terms for cls in WALL_MODELS.values()}
assert len(WALL_TERMS) == len(WALL_MODELS), "wall model codes must be unique"
