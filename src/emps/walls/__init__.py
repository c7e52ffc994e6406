"""Wall models. ``WALL_MODELS`` maps the case key ``wall.model`` to a builder."""

from .particles import ParticleWall

WALL_MODELS = {"particles": ParticleWall}
