"""The report's polynomial wall weight functions (eq 19-21), fitted by least squares, and ``emps wallfit``.

The removed layers' number density ``Z`` near walls is fitted as a cubic polynomial of the
distances ``s = r / l0`` (to the wall line, in l0) to the walls within the band ``s < re_n/l0 - 1.5``
(beyond it the removed layers are out of reach):

- one wall (eq 19): ``Z(s) = a s^3 + b s^2 + c s + d``;
- two walls, a corner in 2D or an edge in 3D (eq 21): the full cubic in ``(s1, s2)``, 10 terms;
- three walls, a corner in 3D (the report: "also a function for three walls"): the cubic in
  ``(s1, s2, s3)``, 20 terms.

The distances are sorted (``s1 <= s2 <= s3``): on the square lattice all corners are alike, so
one function serves the wall-floor and wall-wall corners. The report solved the normal equations
``x = inv(A'A) A' b`` in Octave; emps uses ``numpy.linalg.lstsq`` (same minimiser, better
conditioned). The report quotes a maximum relative error of 5 % (eq 20).

``emps wallfit CASE`` samples ``Z`` in a multi-layer (``particles``) run of the case, at the
fluid particles' positions, by direct summation over the removed layers, fits the polynomials,
prints them with their maximum relative error next to the exact table's (``walls.lattice``) on
the same samples, and writes them to a JSON file for ``wall.polynomial_file``. Without such a
file, ``wall.density_function = "polynomial"`` fits them at set-up to samples of the exact sums.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: relative errors are taken over samples with Z at least this fraction of n0 (Z -> 0 at the band's edge)
REL_FLOOR = 0.01


def monomials(k: int) -> list[tuple[int, ...]]:
    """Exponents of the monomials of total degree <= 3 in k variables, highest degree first
    (for k = 1: s^3, s^2, s, 1 as in eq 19)."""
    out = [e for e in itertools.product(range(4), repeat=k) if sum(e) <= 3]
    return sorted(out, key=lambda e: (-sum(e), tuple(-v for v in e)))


def exponent_table(dim: int) -> np.ndarray:
    """Exponents ``[20, 3]`` of the three-variable cubic; the fits of fewer variables use its first
    columns (their other coefficients are zero)."""
    return np.array(monomials(3), dtype=np.int64)


def _design(s: np.ndarray, k: int) -> np.ndarray:
    return np.stack([np.prod(s[:, :k] ** np.array(e), axis=1) for e in monomials(k)], axis=1)


@dataclass
class WallPolynomial:
    """Fitted coefficients per number of near walls ``k`` (in the order of ``monomials(k)``)."""

    dim: int
    radius_density: float
    total_layers: int
    coefs: dict[int, np.ndarray] = field(default_factory=dict)
    max_rel_error: dict[int, float] = field(default_factory=dict)  #: over samples with Z >= REL_FLOOR n0
    max_abs_error: dict[int, float] = field(default_factory=dict)  #: max |dZ| / n0
    n_samples: dict[int, int] = field(default_factory=dict)
    source: str = ""

    @property
    def band(self) -> float:
        return self.radius_density - 1.5

    def evaluate(self, s: np.ndarray, k: int) -> np.ndarray:
        """Z at sorted distances ``s`` ``[m, >=k]`` (l0) for k near walls (numpy reference)."""
        return np.maximum(_design(np.asarray(s, dtype=np.float64), k) @ self.coefs[k], 0.0)

    def coef_array(self, dim: int) -> np.ndarray:
        """Coefficients ``[3, 20]`` aligned with ``exponent_table`` (row k - 1)."""
        full = monomials(3)
        out = np.zeros((3, len(full)))
        for k, c in self.coefs.items():
            for e, v in zip(monomials(k), c):
                out[k - 1, full.index(tuple(e) + (0,) * (3 - k))] = v
        return out

    def describe(self) -> dict:
        return {"source": self.source, "n_samples": {str(k): v for k, v in self.n_samples.items()},
                "max_relative_error": {str(k): v for k, v in self.max_rel_error.items()},
                "max_error_over_n0": {str(k): v for k, v in self.max_abs_error.items()}}

    def to_json(self) -> dict:
        return {"emps_wallfit": 1, "dim": self.dim, "radius_density": self.radius_density,
                "total_layers": self.total_layers, "distance_unit": "l0", "source": self.source,
                "monomials": {str(k): [list(e) for e in monomials(k)] for k in self.coefs},
                "coefficients": {str(k): c.tolist() for k, c in self.coefs.items()},
                "max_relative_error": {str(k): v for k, v in self.max_rel_error.items()},
                "max_error_over_n0": {str(k): v for k, v in self.max_abs_error.items()},
                "n_samples": {str(k): v for k, v in self.n_samples.items()}}

    @classmethod
    def from_json(cls, data: dict) -> WallPolynomial:
        p = cls(int(data["dim"]), float(data["radius_density"]), int(data["total_layers"]),
                source=data.get("source", ""))
        for key, c in data["coefficients"].items():
            k = int(key)
            c = np.asarray(c, dtype=np.float64)
            if c.shape != (len(monomials(k)),):
                raise ValueError(f"{len(monomials(k))} coefficients expected for {k} walls, got {c.size}")
            p.coefs[k] = c
            p.max_rel_error[k] = float(data.get("max_relative_error", {}).get(key, np.nan))
            p.max_abs_error[k] = float(data.get("max_error_over_n0", {}).get(key, np.nan))
            p.n_samples[k] = int(data.get("n_samples", {}).get(key, 0))
        return p


def relative_errors(z_ref: np.ndarray, z: np.ndarray, n0: float) -> tuple[float, float]:
    """(max |z - z_ref| / z_ref over z_ref >= REL_FLOOR n0, max |z - z_ref| / n0)."""
    sel = z_ref >= REL_FLOOR * n0
    rel = float(np.max(np.abs(z[sel] - z_ref[sel]) / z_ref[sel])) if sel.any() else float("nan")
    return rel, float(np.max(np.abs(z - z_ref)) / n0) if len(z) else float("nan")


def fit(samples: dict[int, tuple[np.ndarray, np.ndarray]], dim: int, radius_density: float, total_layers: int,
        n0: float, source: str) -> WallPolynomial:
    """Least-squares cubics (eq 19, 21) from ``{k: (sorted distances [m, k] in l0, Z [m])}``."""
    poly = WallPolynomial(dim, radius_density, total_layers, source=source)
    for k, (s, z) in sorted(samples.items()):
        if len(z) < 2 * len(monomials(k)):
            continue
        a = _design(s, k)
        poly.coefs[k] = np.linalg.lstsq(a, z, rcond=None)[0]
        poly.max_rel_error[k], poly.max_abs_error[k] = relative_errors(z, poly.evaluate(s, k), n0)
        poly.n_samples[k] = int(len(z))
    return poly


# -- sampling -----------------------------------------------------------------------------------------
def classify(geometry, x: np.ndarray, band: float, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """For points ``x`` ``[m, d]``: the number of facing walls within ``band`` (l0), capped at d, and
    their sorted distances ``[m, 3]`` (l0, inf-padded)."""
    s, facing = geometry.distances(x)
    s = np.where(facing, np.maximum(s / geometry.l0, 0.0), np.inf)
    s = np.where(s < band, s, np.inf)
    s.sort(axis=1)
    k = np.minimum(np.isfinite(s).sum(axis=1), dim)
    pad = np.full((len(x), 3), np.inf)
    m = min(3, s.shape[1])
    pad[:, :m] = s[:, :m]
    return k, pad


def exact_density(model, x: np.ndarray) -> np.ndarray:
    """Z_n of the exact table at points ``x`` ``[m, d]`` (the one-layer wall's compiled terms)."""
    from emps.walls.one_layer.terms import sample_density

    wf, wi, wp, _, _ = model.pack(model.wall_data(None, exact=True), 0)
    out = np.zeros(len(x))
    sample_density(np.ascontiguousarray(np.asarray(x, dtype=np.float64).T), wf, wi, wp, out)
    return out


def _below_wall_tops(model, x: np.ndarray) -> np.ndarray:
    """Points at least re below the top of the tank walls (no wall-end effects)."""
    top = model.geometry_top
    return x[:, -1] < top - model.case.kernel.radius_density * model.l0


def samples_from_exact(model, n: int = 6000, seed: int = 0) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Random points of the tank within the band of its walls (drawn towards the walls so that
    corners get their share), with Z from the exact sums."""
    rng = np.random.default_rng(seed)
    l0, d = model.l0, model.dim
    band = model.case.kernel.radius_density - 1.5
    size = np.array(model.geometry_size)
    lo_s = model.min_distance / l0
    u = rng.uniform(0, 1, (n, d))
    pick = rng.integers(0, 4, (n, d))  # 0, 1: anywhere; 2: near the low wall; 3: near the high wall
    x = np.where(pick < 2, u * size, np.where(pick == 2, u * band * l0, size - u * band * l0))
    x = x[_below_wall_tops(model, x)]
    k, s = classify(model.geometry, x, band, d)
    keep = (k > 0) & (s[:, 0] >= lo_s)
    x, k, s = x[keep], k[keep], s[keep]
    z = exact_density(model, x)
    return {kk: (s[k == kk, :kk], z[k == kk]) for kk in range(1, d + 1)}


def polynomial_for(model) -> WallPolynomial:
    """The polynomials of a one-layer run: from ``wall.polynomial_file``, else fitted to the exact sums."""
    from emps.errors import CaseError
    from emps.physics.kernel import initial_number_density

    case = model.case
    n0 = initial_number_density(case.kernel.radius_density, model.dim)
    path = case.wall.polynomial_file
    if path:
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            poly = WallPolynomial.from_json(data)
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise CaseError(f"key 'wall.polynomial_file': cannot read {path!r}: {e}") from None
        want = (model.dim, case.kernel.radius_density, model.equivalent_total_layers)
        have = (poly.dim, poly.radius_density, poly.total_layers)
        if have != want:
            raise CaseError(f"key 'wall.polynomial_file': fitted for (dim, radius_density, layers) = {have}, "
                            f"this case needs {want}")
        if not all(k in poly.coefs for k in range(1, model.dim + 1)):
            raise CaseError(f"key 'wall.polynomial_file': needs fits for 1..{model.dim} walls, "
                            f"has {sorted(poly.coefs)}")
        return poly
    return fit(samples_from_exact(model), model.dim, case.kernel.radius_density, model.equivalent_total_layers, n0,
               "least squares on samples of the exact lattice sums (set-up)")
