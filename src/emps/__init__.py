"""emps: an Explicit Moving Particle Semi-implicit (E-MPS) solver for free-surface flow.

``import emps`` does no work: the Python API (``emps.run``, ``emps.resume``, ``emps.Simulation``,
``emps.load_case``, ...) is imported on first use, after ``emps.cache.configure()`` has set up
numba's compiled-code cache for this process (it must precede the import of compiled code:
``emps/cache.py``)."""

from emps._version import __version__
from emps.errors import CaseError

#: the lazy part of the API: name -> the module that defines it
_LAZY = {"load_case": "emps.case.schema", "RunResult": "emps.runtime.results",
         **dict.fromkeys(("Simulation", "read_probes", "resume", "run"), "emps.runtime.simulation")}

__all__ = ["CaseError", "RunResult", "Simulation", "load_case", "read_probes", "resume", "run", "__version__"]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'emps' has no attribute {name!r}")
    import importlib

    from emps.cache import configure

    configure()
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
