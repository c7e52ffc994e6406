"""Post-processing against theory and experiment: reference data and error figures.

Reference data files live in ``emps/data`` with the provenance header of ``shared/validation``;
``load_reference`` skips the ``#`` lines and reads the column-name line.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

MM_FRONT_N2_2 = "mm1952_front_n2-2_a2.25in_table2_LSPINN.csv"


def load_reference(name: str) -> dict[str, np.ndarray]:
    """Columns of a reference CSV in ``emps/data`` by name."""
    text = (resources.files("emps") / "data" / name).read_text(encoding="utf-8")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    names = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return {n: data[:, k] for k, n in enumerate(names)}


def front_error(t: np.ndarray, front: np.ndarray, a: float, g: float, z_max: float = 3.8) -> dict:
    """Surge front against Martin & Moyce (1952), n^2 = 2, Table 2.

    Simulated ``Z = front / a`` is interpolated (linearly in time) at each experimental
    ``T = t sqrt(2 g / a)`` with ``Z_exp <= z_max``; returns the RMS and mean of ``Z_sim - Z_exp``
    over those points (dimensionless), and the points themselves."""
    ref = load_reference(MM_FRONT_N2_2)
    T_exp, Z_exp = ref["T_n_t_sqrt_g_over_a"], ref["Z_z_over_a"]
    T_sim = np.asarray(t) * np.sqrt(2 * g / a)
    Z_sim = np.asarray(front) / a
    sel = (Z_exp <= z_max) & (T_exp <= T_sim.max())
    Z_at = np.interp(T_exp[sel], T_sim, Z_sim)
    diff = Z_at - Z_exp[sel]
    return {"rms_Z": float(np.sqrt(np.mean(diff**2))), "bias_Z": float(diff.mean()), "n_points": int(sel.sum()),
            "T": T_exp[sel].tolist(), "Z_exp": Z_exp[sel].tolist(), "Z_sim": Z_at.tolist(),
            "definition": "Z = front/a, T = t sqrt(2g/a); Z_sim interpolated at the experiment's T for "
                          f"Z_exp <= {z_max:.2f}"}


def hydrostatic_error(t: np.ndarray, p: np.ndarray, rho: float, g: float, depth: float, t0: float = 1.0,
                      t1: float = 3.0) -> dict:
    """Mean and oscillation (standard deviation, and max - min) of p_A over ``[t0, t1]`` against
    ``rho g h`` (Pa)."""
    sel = (np.asarray(t) >= t0) & (np.asarray(t) <= t1)
    v = np.asarray(p)[sel]
    theory = rho * g * depth
    return {"mean_Pa": float(v.mean()), "theory_Pa": theory, "relative_error": float(v.mean() / theory - 1),
            "std_Pa": float(v.std()), "peak_to_peak_Pa": float(np.ptp(v)), "window_s": [t0, t1]}
