"""Compile every GPU kernel of a case for a real GPU, without one: PTX for compute capability 9.0
(H100) through NVVM, the kernels' argument types taken from the engine's own launches.

    python tests/gpu/ptx_check.py [case] [key=value ...]

Needs numba-cuda with the CUDA toolkit's NVVM (``pip install -e ".[cuda]"``), no GPU, and not the
simulator. The engine runs one step with stand-ins for the device arrays and records each kernel's
first launch; each kernel is then compiled to PTX. Prints one line per kernel and exits 1 if one
does not compile. (The typing of the shared row functions on the CUDA target is what the
simulator does not check: it runs them as Python.)"""

from __future__ import annotations

import sys
import time
import types as pytypes

import numpy as np


class HostArray(np.ndarray):
    """A numpy array that answers the device-array calls the engine makes."""

    def copy_to_host(self, out=None):
        if out is None:
            return np.array(self)
        out[...] = self
        return out

    def copy_to_device(self, a):
        self[...] = a


def main(argv) -> int:
    import numba.cuda.dispatcher as cd
    from numba import cuda, typeof

    cd.get_current_device = lambda: pytypes.SimpleNamespace(compute_capability=(9, 0))  # device functions' cc
    cuda.to_device = lambda a: np.array(a).view(HostArray)
    cuda.device_array = lambda shape, dtype=np.float64: np.zeros(shape, dtype).view(HostArray)

    from emps.case.schema import load_case
    from emps.gpu import engine as ge
    from emps.runtime.simulation import Simulation

    ge.cuda.to_device = cuda.to_device
    ge.cuda.device_array = cuda.device_array
    name = argv[0] if argv and "=" not in argv[0] else "dambreak"
    over = [a for a in argv if "=" in a]
    import emps.gpu as eg

    eg.check_available = lambda: None
    case = load_case(name, ["run.device=cuda", "resolution.l0=0.04"] + over)
    sim = Simulation(case)
    eng = sim.engine
    seen = {}

    class Recorder:
        def __init__(self, kname, disp):
            self.kname, self.disp = kname, disp

        def __getitem__(self, cfg):
            def launch(*args):
                if self.kname not in seen:
                    seen[self.kname] = (self.disp, tuple(typeof(a) for a in args))
            return launch

    eng.k = pytypes.SimpleNamespace(**{k: Recorder(k, v) for k, v in vars(eng.k).items()})
    eng._dynamic = eng._smooth = eng._pmin = eng._continuity = eng._shifting = True  # every kernel
    eng._ensure_device()
    eng._stages(0)
    d = eng._dev
    eng.k.density_all[1, 1](d["f"], d["lists"], eng.prm, 1, d["terms"])
    bad = 0
    for kname, (disp, sig) in seen.items():
        t0 = time.perf_counter()
        try:
            ptx, _ = cuda.compile_ptx(disp.py_func, sig, cc=(9, 0))
            approx = sum(ptx.count(s) for s in ("div.approx", "sqrt.approx", "rsqrt.approx", ".ftz"))
            print(f"ok   {kname:18s} {len(ptx):7d} chars of PTX, {approx} approximate ops, "
                  f"{time.perf_counter() - t0:.1f} s")
            bad += approx > 0
        except Exception as e:
            bad += 1
            print(f"FAIL {kname}: {type(e).__name__}: {' '.join(str(e).split())[:2000]}")
    missing = set(vars(eng.k)) - set(seen)
    print(f"{len(seen)} kernels compiled for cc 9.0, {bad} failed; not launched here: {sorted(missing) or 'none'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
