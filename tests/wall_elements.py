"""Test support: the production distance of points to the one-layer wall's elements
(``walls.one_layer.terms._element_distance``) on plain ``planes, edges, counts`` arrays
(``WallGeometry.element_arrays``), packed the way ``OneLayerWall.pack`` packs them."""

import numba
import numpy as np

from emps.walls.one_layer import terms as T


def pack_elements(planes: np.ndarray, edges: np.ndarray, counts: np.ndarray):
    """``(wf, wi)`` holding only the element rows that ``_element_distance`` reads."""
    ne, m = edges.shape[0], edges.shape[1]
    cols = planes.shape[1]
    wf = np.zeros((ne + ne * m, cols))
    wf[:ne] = planes
    wf[ne:] = edges.reshape(ne * m, cols)
    wi = np.zeros((1 + ne, T.WI_W), np.int64)
    wi[0, T.H_NE], wi[0, T.H_M], wi[0, T.H_RPLANE], wi[0, T.H_REDGE] = ne, m, 0, ne
    wi[1:, 1] = counts
    return wf, wi


@numba.njit
def _distances(D, X, wf, wi, ne, out):
    for i in range(X.shape[1]):
        x2 = X[2, i] if D > 2 else 0.0
        for e in range(ne):
            if D == 2:
                s, o2 = T._element_distance(2, wf, wi, e, X[0, i], X[1, i], 0.0)
            else:
                s, o2 = T._element_distance(3, wf, wi, e, X[0, i], X[1, i], x2)
            out[i, e, 0] = s
            out[i, e, 1] = o2


def element_distances(x: np.ndarray, planes, edges, counts) -> np.ndarray:
    """``[m, n_elements, 2]``: (signed plane distance m, squared distance of the projection outside
    the element's edges m^2) of the points ``x`` ``[m, d]``."""
    wf, wi = pack_elements(np.asarray(planes, float), np.asarray(edges, float), np.asarray(counts, np.int64))
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    out = np.empty((len(x), len(planes), 2))
    _distances(x.shape[1], np.ascontiguousarray(x.T), wf, wi, len(planes), out)
    return out
