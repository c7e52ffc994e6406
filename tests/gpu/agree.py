"""Run one case for a few steps on the CPU engine and on the GPU engine and compare them.

    python tests/gpu/agree.py '{"case": "dambreak", "set": {"resolution.l0": 0.04}, "steps": 3}'

Prints one JSON object: for each of positions, velocities, pressures and number densities the
largest difference between the engines relative to the largest magnitude of that field, the
step counts, times, list builds, and (``"repeat": true``) whether a second GPU run gave the same
arrays bit for bit. Run it under ``NUMBA_ENABLE_CUDASIM=1`` for numba's CUDA simulator, or on a
machine with a GPU. Options: ``"stride"`` starts both engines with that list stride (so that rows
outgrow it and the engines grow it, at set-up and in the middle of steps); ``"t_stop"`` runs to
that time instead of a step count (the last step shortened to land on it); ``"kick"``
(``{"slot", "x", "u"}``) puts one fluid particle somewhere with some velocity first (to send it
out of the domain); ``"scheduled_start"`` leaves the lists to the first step's scheduled rebuild
(with a small ``stride``: a row outgrows it in the middle of a step).
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

sys.setswitchinterval(1e-4)  # (the simulator's threads hand the interpreter over faster)


def run(device: str, cfg: dict) -> dict:
    from emps.case.schema import load_case
    from emps.runtime.simulation import Simulation

    case = load_case(cfg.get("case", "dambreak"), {**cfg.get("set", {}), "run.device": device})
    sim = Simulation(case)
    eng = sim.engine
    if "stride" in cfg:
        eng.resize_lists(int(cfg["stride"]))
    p = sim.particles
    if "kick" in cfg:  # one fluid particle put at x with velocity u (before the first step)
        k = cfg["kick"]
        p.xt[:, k["slot"]] = k["x"]
        p.ut[:, k["slot"]] = k["u"]
    t0 = time.perf_counter()
    if cfg.get("scheduled_start"):  # no set-up build: the first step's scheduled rebuild makes the lists
        eng.lists_valid = True
        eng.clock["since"] = eng.prm.interval
    else:
        p.number_density[: p.n_fluid] = sim._initial_density()
    if "t_stop" in cfg:
        sim.advance_engine(float(cfg["t_stop"]), max_steps=int(cfg.get("steps", 2**62)))
    else:
        sim.advance_engine(math.inf, max_steps=int(cfg.get("steps", 3)))
    seconds = time.perf_counter() - t0
    order = p.slots_in_input_order()
    return {"x": p.x[order].copy(), "u": p.u[order].copy(), "p": p.pressure[order].copy(),
            "n": p.number_density[order].copy(), "kind": p.kind[order].copy(), "t": sim.t, "steps": sim.steps,
            "builds": list(sim.list_builds), "stride": int(eng.stride), "seconds": seconds,
            "n_fluid": p.n_fluid, "n_total": p.n_total, "n_out": int(p.n_out), "umax": sim.umax}


def main(cfg: dict) -> dict:
    cpu = run("cpu", cfg)
    gpu = run("cuda", cfg)
    out = {k: gpu[k] for k in ("t", "steps", "builds", "stride", "n_fluid", "n_total", "n_out")}
    out["cpu"] = {k: cpu[k] for k in ("t", "steps", "builds", "stride", "n_out", "seconds")}
    out["gpu_seconds"] = gpu["seconds"]
    for f in ("x", "u", "p", "n"):
        scale = float(np.abs(cpu[f]).max()) or 1.0
        out[f"rel_{f}"] = float(np.abs(cpu[f] - gpu[f]).max()) / scale
    out["same_kind"] = bool((cpu["kind"] == gpu["kind"]).all())
    out["umax_rel"] = abs(cpu["umax"] - gpu["umax"]) / max(abs(cpu["umax"]), 1e-300)
    if cfg.get("repeat"):
        again = run("cuda", cfg)
        out["repeat_identical"] = all(np.array_equal(gpu[f], again[f]) for f in ("x", "u", "p", "n", "kind"))
    return out


if __name__ == "__main__":
    arg = json.loads(sys.argv[1]) if len(sys.argv) > 1 else {}
    # a list of configurations: one result each (one process: the imports and compiles once)
    print(json.dumps([main(c) for c in arg] if isinstance(arg, list) else main(arg)))
