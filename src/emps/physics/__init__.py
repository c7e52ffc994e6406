"""The E-MPS method as small inlined numba functions: the weight and its lattice sums (``kernel``,
eq 4, 5, 9), the pair terms (``pairs``), the number density, Laplacian and gradient of one
particle (``operators``, eq 5, 7, 8, 13, 17) and the pressure models (``pressure``, eq 12, 18).
The notation (l0, re, d, n0, lambda0) is defined in ``kernel``."""
