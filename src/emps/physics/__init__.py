"""The E-MPS method as small inlined numba functions, one module per concept: the weight and its
lattice sums (``kernel``, eq 4, 5, 9), what a model is (``model``), the pair offsets (``pairs``),
the carried pressures (``carried``), the number density, Laplacian and gradient of one particle
and their models (``operators``, eq 5, 7, 8, 13, 17), the pressure models (``pressure``, eq 12,
18), the density models (``density``), the free-surface models (``surface``), the collision
models (``collision``), particle shifting (``shifting``) and the hydrostatic start
(``hydrostatic``). The notation (l0, re, d, n0, lambda0) is defined in ``kernel``."""
