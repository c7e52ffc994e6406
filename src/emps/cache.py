"""numba's compiled-code cache and thread settings for emps: ``configure()``, called by the entry points
that run compiled code (the command line's ``main``, ``emps.run`` / ``emps.resume`` / ``emps.Simulation``
through the package face, ``Simulation`` itself, ``emps bench``'s processes, the warm-up process of
``stepper/warmup.py``, the tests' conftest), not at ``import emps``.

The cache folder is named by a hash of the emps sources that define compiled code (``numba_cache_dir``):
numba keys a cached function on its own source file only, but the passes inline functions of other
modules, so a folder per state of those sources is what keeps a stale pass (seen to crash) from
being loaded.

When it must run: numba fixes where a function's cache lives when the function is *decorated*
(``@njit(cache=True)``, i.e. when its module is imported), from ``numba.config.CACHE_DIR`` at that
moment. ``configure()`` is therefore called before the compiled modules are imported wherever the
entry point allows it (the package face's lazy attributes, ``cli.main``, ``bench.main``); where they
may have been imported first (a script importing ``emps.stepper.engine`` or ``emps.runtime.simulation``
directly, a Dask worker unpickling ``emps.validation.sweep.run_variant``, ``python -m
emps.stepper.warmup`` run by hand), ``configure()`` points the caches of the emps functions imported
so far at the folder (``_rebind``) before any of them compiles; ``Simulation`` calls it before it
compiles anything, so every run reads and writes the folder of its sources. Calling it again is
free. A process that calls emps's compiled functions itself, without a ``Simulation``, calls
``emps.cache.configure()`` first.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

_FOLDER: str | None = None


def numba_cache_dir() -> str:
    """The folder of numba's compiled-code cache, named by a hash of the emps sources that define
    compiled code: files with numba's decorators (``njit``, ``overload``) and the ``__init__.py``
    of their packages (the registries, e.g. ``walls.WALL_TERMS``, that compile-time dispatch reads).

    numba keys a cached function on its own source file only, but the passes inline functions of
    other modules (the physics' row functions, the wall models' terms through ``walls.hooks``):
    after an edit there, or an upgrade that changes only those files, numba would load stale
    passes (seen to crash). One folder per state of those sources makes any change of compiled
    code start a fresh cache; an edit of pure Python (the CLI, the run loop, validation) keeps it.
    Older folders beyond the newest three are removed when they have not been used for a week."""
    import hashlib
    import time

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


def _rebind() -> None:
    """Point the disk cache of every cached numba function of the emps modules imported so far at
    ``numba.config.CACHE_DIR`` (numba fixed it when they were decorated)."""
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    for name, module in list(sys.modules.items()):
        if module is None or not (name == "emps" or name.startswith("emps.")):
            continue
        for obj in list(vars(module).values()):
            if isinstance(obj, Dispatcher) and not isinstance(obj._cache, NullCache):
                obj.enable_caching()


def configure() -> str:
    """Set up numba for emps in this process (once; later calls return at once): the passive OpenMP
    wait policy and the compiled-code cache folder (``numba_cache_dir``; ``NUMBA_CACHE_DIR`` set by
    the user wins), exported to the environment so that the processes emps starts (the warm-up,
    ``emps bench``'s configurations, sweep variants) use the same. Returns the folder."""
    global _FOLDER
    if _FOLDER is not None:
        return _FOLDER
    # Spinning OpenMP threads cost ~12 ms per parallel region on a loaded 2-core machine; a passive
    # wait policy removes that without users having to know (must be set before numba starts threads).
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if "NUMBA_CACHE_DIR" not in os.environ:
        os.environ["NUMBA_CACHE_DIR"] = numba_cache_dir()
        if "numba" in sys.modules:  # imported before: numba has read its configuration already
            sys.modules["numba"].config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
            _rebind()
    _FOLDER = os.environ["NUMBA_CACHE_DIR"]
    return _FOLDER
