"""Localizing detections on the query point: each detection's centre moves to the vertex near it whose
point signature is nearest the query point's.

A region descriptor changes slowly as its centre slides (the region of a 0.2 fraction of the largest
biharmonic distance shares most of its vertices with the region one ring over), so the minimum of its
score is flat and noise decides where in the basin a detection ends: on the camel-gallop poses 12 of the
41 best detections lay 5–10 % of √area from the counterpart of the query point. The signature of the
centre vertex alone is sharper there. After the descent of :mod:`specframe_features.refine`, every
detection's centre moves to the vertex within ``radius · √area`` (edge-graph distance, on the mesh as given) whose
signature is nearest (Euclidean) to the query point's, and its region (vertex set) is recomputed there.
The detection keeps the score of its descent's best region: localization corrects the position within
the basin the region descriptor found, and the basin's evidence is its best region (re-scoring the regions
at the moved centres let a neighbouring basin — on the camel, often the other foot — overtake the right
one). ``detect`` then runs the overlap test again.

The signature (:class:`PointSignature`): the heat kernel signature (Sun, Ovsjanikov & Guibas 2009) of the
unit-box shape, normalized by the heat trace (``A · HKS(x, t) / Z(t)``: dimensionless, area-weighted mean
1 at every time), in logarithm, at ``n_times`` times ``4 ln 10 / λ_k`` for Weyl's estimate ``λ_k ≈ 4πk / A`` of the
eigenvalues, ``k`` log-spaced from 1 to ``n_eigenvectors`` (Sun et al.'s range, with the estimate in place of
each shape's own spectrum): the same surface, moved, scaled or bent isometrically, gives the same signature.
"""

from __future__ import annotations

import math

import numpy as np

from specframe.errors import ParameterError

from .field import BiharmonicField

#: ``radius`` of detect's localization, in units of √area (0: off).
DEFAULT_RADIUS = 0.1
DEFAULT_TIMES = 16


def check_radius(radius) -> float:
    if isinstance(radius, bool) or not isinstance(radius, (int, float, np.integer, np.floating)) \
            or not 0.0 <= float(radius) <= 1.0:
        raise ParameterError(f"--localize must be a radius in units of √area in [0, 1] (0: off), got {radius!r}")
    return float(radius)


class PointSignature:
    """The log heat-trace-normalized HKS of the module doc; ``value (T,)`` that of ``point`` on ``shape``.

    Times: ``t_i = 4 ln 10 · A / (4π k_i)`` with ``k_i`` log-spaced from 1 to ``n_eigenvectors`` and
    ``A`` the unit-box shape's area — Sun et al.'s ``4 ln 10 / λ_k`` with Weyl's law ``λ_k ≈ 4πk / A``, so
    that the times follow each shape's area and no shape's spectrum (every mesh's signature is the same
    function of its geometry, computed once per mesh and kept in the core's HDF5 cache).
    """

    def __init__(self, shape, point: int, *, n_times: int = DEFAULT_TIMES, n_eigenvectors: int = 300):
        self.n_eigenvectors, self.n_times = int(n_eigenvectors), int(n_times)
        self.value = self.of(shape)[int(point)]

    def times(self, area: float) -> np.ndarray:
        """``(T,)``: the times on a shape of ``area`` (unit-box units), longest first."""
        from specframe_signals._spectral import HKS_TIME_CONSTANT

        k = np.geomspace(1.0, float(self.n_eigenvectors), self.n_times)
        return HKS_TIME_CONSTANT * area / (4.0 * math.pi * k)

    def of(self, shape) -> np.ndarray:
        """``(n, T)``: the signature of every vertex of ``shape`` (cached per mesh)."""
        from specframe.plugin.registry import create

        from .cached import cached_arrays

        unit = BiharmonicField.of(shape, self.n_eigenvectors).shape

        def compute() -> dict[str, np.ndarray]:
            hks = create("signal", "hks", times=self.times(unit.mesh.area), normalize="heat_trace",
                         n_eigenvectors=self.n_eigenvectors)
            values = np.asarray(hks.compute(unit), dtype=np.float64)
            return {"signature": np.log(np.maximum(values, np.finfo(float).tiny))}

        params = {"n_times": self.n_times, "n_eigenvectors": self.n_eigenvectors, "times": "weyl"}
        return cached_arrays(unit, "point_signature", params, compute,
                             {"signature": (unit.n_vertices, self.n_times)})["signature"]


def neighbourhoods(mesh, centres: np.ndarray, reach: float) -> np.ndarray:
    """``(p, n)``: the edge-graph (Dijkstra) distance from each centre, ``inf`` past ``reach`` (the edge
    paths' zigzag makes it exceed the geodesic distance by a few per cent)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    from specframe.mesh.topology import unique_edges

    e = unique_edges(mesh.faces)[0]
    V = np.asarray(mesh.vertices, dtype=np.float64)
    n = mesh.n_vertices
    graph = sp.csr_matrix((np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1), (e[:, 0], e[:, 1])), shape=(n, n))
    return np.atleast_2d(dijkstra(graph, directed=False, indices=centres, limit=reach))


def localize_mesh(shape, descriptor, found: list, anchor: PointSignature, radius: float) -> list:
    """``found`` (:class:`~specframe_features.refine.Found` on ``shape``) with each centre moved as the
    module doc says (``descriptor``: the region descriptor, whose field and fraction give the regions)."""
    from .refine import Found
    from .regions import regions

    if radius <= 0 or not found:
        return found
    signature = np.linalg.norm(anchor.of(shape) - anchor.value[None, :], axis=1)
    reach = radius * math.sqrt(shape.mesh.area)
    distances = neighbourhoods(shape.mesh, np.array([f.centre for f in found], dtype=np.int64), reach)
    targets = []
    for f, d in zip(found, distances):
        near = np.flatnonzero(d <= reach)
        targets.append(int(near[np.argmin(signature[near])]))
    moved = [i for i, (f, t) in enumerate(zip(found, targets)) if t != f.centre]
    if not moved:
        return found
    centres = np.array([targets[i] for i in moved], dtype=np.int64)
    out = list(found)
    for i, region in zip(moved, regions(descriptor.field(shape), centres, descriptor.radius)):
        out[i] = Found(found[i].mesh, targets[i], found[i].score, np.packbits(region.distances <= region.scope))
    return out
