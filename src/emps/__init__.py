"""emps: an Explicit Moving Particle Semi-implicit (E-MPS) solver for free-surface flow."""

import os as _os

# Spinning OpenMP threads cost ~12 ms per parallel region on a loaded 2-core machine; a passive
# wait policy removes that without users having to know (must be set before numba starts threads).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"

from .config import CaseError, load_case  # noqa: E402
from .simulation import RunResult, Simulation, read_probes, resume, run  # noqa: E402

__all__ = ["CaseError", "RunResult", "Simulation", "load_case", "read_probes", "resume", "run", "__version__"]
