"""emps: an Explicit Moving Particle Semi-implicit (E-MPS) solver for free-surface flow."""

import os as _os

# Spinning OpenMP threads cost ~12 ms per parallel region on a loaded 2-core machine; a passive
# wait policy removes that without users having to know (must be set before numba starts threads).
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    """The folder of numba's compiled-code cache, named by a hash of the emps sources that define
    compiled code: files with numba's decorators (``njit``, ``overload``) and the ``__init__.py``
    of their packages (the registries, e.g. ``walls.WALL_TERMS``, that compile-time dispatch reads).

    numba keys a cached function on its own source file only, but the passes inline functions of
    other modules (the physics' row functions, the wall models' terms through ``walls.hooks``):
    after an edit there, or an upgrade that changes only those files, numba would load stale
    passes (seen to crash). One folder per state of those sources makes any change of compiled
    code start a fresh cache; an edit of pure Python (the CLI, the run loop, validation) keeps it.
    Older folders beyond the newest three are removed when they have not been used for a week.
    ``NUMBA_CACHE_DIR`` set by the user wins."""
    import hashlib
    import os
    import time
    from pathlib import Path

    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    files = []
    for root, dirs, names in os.walk(here):
        dirs[:] = [d for d in dirs if d != "__pycache__"]  # the caches themselves: thousands of files
        files += [os.path.join(root, n) for n in names if n.endswith(".py")]
    sources = {}
    for f in sorted(files):
        with open(f, "rb") as fh:
            sources[f] = fh.read()
    # (the markers are spelt in two parts so that this file itself is not counted)
    compiled = {f for f, src in sources.items() if b"@" + b"njit" in src or b"@" + b"overload" in src}
    compiled |= {os.path.join(os.path.dirname(f), "__init__.py") for f in compiled} & set(sources)
    for f in sorted(compiled):
        h.update(os.path.relpath(f, here).encode())
        h.update(sources[f])
    base = here / "__pycache__"
    if not os.access(here, os.W_OK) and not os.access(base, os.W_OK):
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "emps"
    folder = base / f"numba-{h.hexdigest()[:16]}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)
        old = sorted((d for d in base.glob("numba-*") if d != folder), key=lambda d: d.stat().st_mtime)[:-2]
        for d in old:
            if time.time() - d.stat().st_mtime > 7 * 86400:
                import shutil

                shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass
    return str(folder)


if "NUMBA_CACHE_DIR" not in _os.environ:
    _os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    import sys as _sys

    if "numba" in _sys.modules:  # imported before emps: numba has read its configuration already
        _sys.modules["numba"].config.CACHE_DIR = _os.environ["NUMBA_CACHE_DIR"]

from emps.case.schema import CaseError, load_case  # noqa: E402
from emps.runtime.simulation import RunResult, Simulation, read_probes, resume, run  # noqa: E402

__all__ = ["CaseError", "RunResult", "Simulation", "load_case", "read_probes", "resume", "run", "__version__"]
