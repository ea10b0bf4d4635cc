"""Local dictionaries: one patch per damaged region, so that the cost grows with the damage.

:func:`damage_patches` cuts the problem into patches. The unknown vertices fall into connected
components (over the mesh edges); a component of depth ``d`` (the most edges from one of its vertices
to the nearest known vertex) gets a ring of ``ring + d`` edges of the surrounding vertices, wide
enough that the solution inside no longer depends on where the patch ends (the thin-plate
interpolation's influence decays within a few rings; the ring is as wide as the hole is deep).
A component of at least :data:`BIG_COMPONENT` vertices of which at least :data:`SCATTERED_DEEP` lie two
or more edges from every known vertex (a damaged region, a hole) is a patch of its own and is never
split; the other unknown vertices — scattered damage, such as random missing vertices, even where they
touch each other — are grouped vertex by vertex by the nearest of ``g`` seeds (farthest-point sampling
over the edge graph, ``g = ⌈|their rings| / max_patch⌉``), giving ``g`` patches of about ``max_patch``
vertices (each of those vertices has a known neighbour, so any grouping stays anchored). Each patch is solved on its own sub-mesh (its faces, its own graph Laplacian and dictionary),
and writes back the unknown vertices of its own components only; unknown vertices of other groups
inside its ring are unknown there too (never read).

``inpaint(..., mode="auto")`` runs the dictionary methods (``sparse``, ``sparse_smooth``, ``joint``) on
patches when the mesh has more than :data:`GLOBAL_MAX_VERTICES` used vertices and on the whole mesh
otherwise; the baselines (sparse linear systems, a fraction of a second at 48k vertices) always run on
the whole mesh unless ``mode="local"`` is asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, shortest_path

from specframe.errors import ParameterError
from specframe.mesh.topology import referenced

#: ``mode="auto"``: the dictionary methods run on the whole mesh up to this many used vertices.
GLOBAL_MAX_VERTICES = 5000
#: Default target patch size (vertices) and ring width (edges) of the local mode.
MAX_PATCH, RING = 600, 2
MODES = ("auto", "global", "local")
#: An unknown component of at least this many vertices, of which at least ``SCATTERED_DEEP`` lie two or
#: more edges from every known vertex, is a damaged region with a patch of its own; the other unknown
#: vertices (scattered damage) are grouped into patches of about ``max_patch`` vertices.
BIG_COMPONENT = 8
SCATTERED_DEEP = 0.15


@dataclass
class Patch:
    """``vertices (p,)`` ascending ids of the patch; ``faces (q, 3)`` its faces in patch numbering;
    ``own (p,) bool`` the unknown vertices this patch writes back."""

    vertices: np.ndarray
    faces: np.ndarray
    own: np.ndarray


def adjacency(faces, n: int) -> sp.csr_matrix:
    """The 0/1 vertex adjacency ``(n, n)`` of the mesh edges."""
    F = np.asarray(faces, dtype=np.int64)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    A = sp.csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    return ((A + A.T) > 0).astype(np.float64).tocsr()


def _grow(A: sp.csr_matrix, mask: np.ndarray, steps: int) -> np.ndarray:
    out = mask.copy()
    for _ in range(int(steps)):
        out = out | (A @ out.astype(np.float64) > 0)
    return out


def _hops_to(A: sp.csr_matrix, sources: np.ndarray) -> np.ndarray:
    """Edges from every vertex to the nearest of ``sources`` (``inf`` where unreachable)."""
    n = A.shape[0]
    link = sp.csr_matrix((np.ones(sources.size), (np.zeros(sources.size, dtype=np.int64), sources)), shape=(1, n))
    aug = sp.bmat([[A, sp.csr_matrix((n, 1))], [link, sp.csr_matrix((1, 1))]], format="csr")  # a virtual vertex n linked to every source
    d = shortest_path(aug, unweighted=True, directed=False, indices=n)
    return d[:n] - 1.0


def damage_patches(faces, n: int, known: np.ndarray, *, ring: int = RING, max_patch: int = MAX_PATCH,
                   seed: int = 0) -> list[Patch]:
    """The patches of the local mode (module doc), covering every unknown vertex exactly once."""
    if int(ring) < 1 or int(max_patch) < 10:
        raise ParameterError(f"local patches: ring must be >= 1 and max_patch >= 10, got {ring!r}, {max_patch!r}")
    F = np.asarray(faces, dtype=np.int64)
    known = np.asarray(known, dtype=bool)
    A = adjacency(F, n)
    unknown = ~known & referenced(F, n)
    if not unknown.any():
        return []
    U = np.flatnonzero(unknown)
    count, comp = connected_components(A[U][:, U], directed=False)
    depth_v = _hops_to(A, np.flatnonzero(known))[U]
    sizes = np.bincount(comp, minlength=count)
    deep = np.bincount(comp, weights=(depth_v >= 2).astype(np.float64), minlength=count) / np.maximum(sizes, 1)
    region = (sizes >= BIG_COMPONENT) & (deep >= SCATTERED_DEEP)  # a hole or damaged region: its own patch
    label = np.full(U.size, -1, dtype=np.int64)
    index = np.full(count, -1, dtype=np.int64)
    index[region] = np.arange(int(region.sum()))
    label[region[comp]] = index[comp[region[comp]]]
    scattered = ~region[comp]
    if scattered.any():
        Us = U[scattered]
        reach = _grow(A, np.isin(np.arange(n), Us), ring + 1)
        groups = min(Us.size, max(1, int(np.ceil(reach.sum() / max_patch))))
        offset = int(region.sum())
        label[scattered] = offset + (_group_vertices(A, Us, groups, seed) if groups > 1 else 0)
    patches = []
    for g in np.unique(label):
        members = label == g
        own = np.zeros(n, dtype=bool)
        own[U[members]] = True
        grown = _grow(A, own, ring + int(depth_v[members].max()))
        patches.append(_sub_patch(F, n, grown, own))
    return patches


def _group_vertices(A, U, groups, seed) -> np.ndarray:
    """Each vertex of ``U``'s group: the nearest (edges) of ``groups`` farthest-point seeds among ``U``."""
    rng = np.random.default_rng(seed)
    d = _hops_to(A, np.array([int(U[rng.integers(U.size)])]))[U]
    best, owner = d.copy(), np.zeros(U.size, dtype=np.int64)
    for s in range(1, groups):
        far = int(U[np.argmax(np.where(np.isfinite(best), best, -1))])
        d = _hops_to(A, np.array([far]))[U]
        closer = d < best
        best[closer], owner[closer] = d[closer], s
    return owner


def _sub_patch(F: np.ndarray, n: int, region: np.ndarray, own: np.ndarray) -> Patch:
    inside = region[F].all(axis=1)
    used = referenced(F[inside], n) | own
    vertices = np.flatnonzero(used)
    index = np.full(n, -1, dtype=np.int64)
    index[vertices] = np.arange(vertices.size)
    return Patch(vertices, index[F[inside & used[F].all(axis=1)]], own[vertices])

