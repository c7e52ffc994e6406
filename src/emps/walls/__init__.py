"""Wall models. ``WALL_MODELS`` maps the case key ``wall.model`` to a builder.

A wall model has ``build() -> (wall positions, dummy positions)``, ``total_layers`` (for the domain
bounds), ``describe() -> dict`` and ``stepper_terms(sim) -> WallTerms``, the data of its compiled
terms in the step (``walls.one_layer``; the multi-layer wall has none).
"""

from .one_layer import OneLayerWall
from .particles import ParticleWall

WALL_MODELS = {"particles": ParticleWall, "one-layer": OneLayerWall}
