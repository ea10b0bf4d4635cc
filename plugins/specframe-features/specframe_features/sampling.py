"""Candidate centres (section 5.5.1): farthest-point sampling with geodesic distances, end points included.

* **End points** are the local maxima, over each vertex's one-ring, of ``‖E_i‖²`` with ``E`` the
  biharmonic embedding: since every non-constant eigenfunction has zero area-weighted mean,
  ``‖E_i‖² = mean_j D(i, j)² − const`` (area-weighted), so these are the tips where the biharmonic
  field is farthest from everything (limbs, ears, horns). They seed the sampling and are always kept.
* **Farthest-point sampling** then adds, one at a time, the vertex farthest from all samples so far.
  The first ``global_steps`` distance updates use geodesics (:mod:`specframe_features.geodesics`:
  potpourri3d's intrinsic-Delaunay heat method, one linear solve over the whole mesh each); after
  them the covering radius is local, and each new sample only lowers distances within it, so the
  remaining updates run Dijkstra on the edge graph bounded by the current covering radius
  (``scipy.sparse.csgraph.dijkstra(limit=...)``), which costs the neighbourhood, not the mesh.
  Edge-graph distances are never shorter than geodesics, so a bounded update never moves a sample
  closer than the geodesic spacing; at 20% sampling the samples are a few edges apart, where both
  agree to the mesh's resolution.
* Vertices no face uses (zero area) are never candidates.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from specframe.errors import ParameterError
from specframe.mesh.topology import adjacency, referenced, unique_edges

from .cached import cached_arrays
from .field import BiharmonicField
from .geodesics import Geodesics

DEFAULT_SAMPLING = 0.2
#: Sampling steps whose distance update uses geodesics over the whole mesh.
GLOBAL_STEPS = 24


def check_sampling(rate) -> float:
    """A sampling rate in (0, 1] (1 = every vertex)."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0.0 < float(rate) <= 1.0:
        raise ParameterError(f"--sampling must be a fraction of the vertices in (0, 1] (0.2 = 20%, 1 = all "
                             f"vertices), got {rate!r}")
    return float(rate)


def end_points(field: BiharmonicField) -> np.ndarray:
    """Vertex ids where ``‖E_i‖²`` is at least that of every one-ring neighbour (see the module doc)."""
    mesh = field.shape.mesh
    A = adjacency(mesh.faces, mesh.n_vertices).tocsr()
    g = field._sq
    # the largest neighbour value per vertex
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    best = np.full(A.shape[0], -np.inf)
    np.maximum.at(best, rows, g[A.indices])
    used = referenced(mesh.faces, mesh.n_vertices)
    return np.flatnonzero(used & (g >= best) & (np.diff(A.indptr) > 0))


def _edge_graph(mesh) -> sp.csr_matrix:
    E, _ = unique_edges(mesh.faces)
    w = np.linalg.norm(mesh.vertices[E[:, 0]] - mesh.vertices[E[:, 1]], axis=1)
    w = np.maximum(w, 1e-300)
    n = mesh.n_vertices
    G = sp.csr_matrix((w, (E[:, 0], E[:, 1])), shape=(n, n))
    return (G + G.T).tocsr()


def farthest_point_sampling(mesh, count: int, seeds, *, global_steps: int = GLOBAL_STEPS,
                            geodesics: Geodesics | None = None) -> np.ndarray:
    """``count`` vertex ids (``seeds`` first, then in sampling order); see the module doc.

    A component without a seed gets its first sample at its vertex farthest (by index order, ties)
    from nothing, i.e. the sampling covers every component.
    """
    n = mesh.n_vertices
    usable = referenced(mesh.faces, n)
    count = int(min(count, int(usable.sum())))
    chosen = [int(s) for s in dict.fromkeys(int(s) for s in np.atleast_1d(seeds)) if usable[int(s)]]
    if not chosen:
        chosen = [int(np.flatnonzero(usable)[0])]
    chosen = chosen[:count]
    geo = geodesics if geodesics is not None else Geodesics(mesh)
    dist = geo.from_sources(chosen)
    dist[~usable] = -np.inf
    dist[~np.isfinite(dist) & usable] = np.inf                 # another component: farthest of all
    graph = None
    steps = 0
    while len(chosen) < count:
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        if steps < global_steps or not np.isfinite(dist[nxt]):
            new = geo.from_sources([nxt])
            new[~np.isfinite(new)] = np.inf
        else:
            if graph is None:
                graph = _edge_graph(mesh)
            new = dijkstra(graph, indices=nxt, limit=float(dist[nxt]), min_only=True)
        np.minimum(dist, new, out=dist)                          # unusable vertices stay at −inf
        dist[nxt] = 0.0
        steps += 1
    return np.asarray(chosen, dtype=np.int64)


def candidate_centres(field: BiharmonicField, sampling: float = DEFAULT_SAMPLING) -> np.ndarray:
    """The candidate centres of a shape: every used vertex at ``sampling`` 1, else end points plus
    farthest-point samples up to ``round(sampling · n)`` (at least the end points).

    They depend on the mesh and the rate only, so they are kept in the core's HDF5 cache (a second
    query over a collection does not sample again); a cached entry naming a vertex the mesh does not
    have is reported and recomputed.
    """
    rate = check_sampling(sampling)
    mesh = field.shape.mesh
    usable = np.flatnonzero(referenced(mesh.faces, mesh.n_vertices))
    if rate >= 1.0:
        return usable

    def compute() -> dict[str, np.ndarray]:
        ends = end_points(field)
        count = max(int(round(rate * usable.size)), ends.size, 1)
        return {"centres": farthest_point_sampling(mesh, count, ends)}

    params = {"sampling": rate, "n_eigenvectors": field.n_eigenvectors, "laplacian": str(field.laplacian),
              "global_steps": GLOBAL_STEPS}
    centres = cached_arrays(field.shape, "candidate_centres", params, compute, {"centres": (None,)})["centres"]
    if centres.size and (centres.min() < 0 or centres.max() >= mesh.n_vertices):
        centres = compute()["centres"]
    return np.asarray(centres, dtype=np.int64)
