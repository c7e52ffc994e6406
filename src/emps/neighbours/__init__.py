"""Neighbour search: a fixed cell grid, the fluid re-sorted by cell, padded neighbour lists (``celllists``)."""
