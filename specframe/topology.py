"""Combinatorial structure of a triangle mesh: edges, components, boundaries, manifoldness.

All functions take ``F (f, 3) int64`` (and ``n``, the number of vertices) and are vectorized.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components


def face_edges(F: np.ndarray) -> np.ndarray:
    """The three directed edges of every face, ``(3f, 2)``: (v0,v1), (v1,v2), (v2,v0) per face."""
    return np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], axis=0)


def unique_edges(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges ``(e, 2)`` (sorted pairs, lexicographic order) and each one's face count ``(e,)``."""
    directed = np.sort(face_edges(F), axis=1)
    edges, counts = np.unique(directed, axis=0, return_counts=True)
    return edges, counts


def adjacency(F: np.ndarray, n: int) -> sp.csr_matrix:
    """Symmetric 0/1 vertex adjacency ``(n, n)`` of the mesh edges."""
    edges, _ = unique_edges(F)
    data = np.ones(2 * len(edges))
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    return sp.csr_matrix((data, (rows, cols)), shape=(n, n))


def vertex_components(F: np.ndarray, n: int) -> tuple[int, np.ndarray]:
    """Connected components over edges: ``(count, labels (n,))``; an isolated vertex is its own."""
    return connected_components(adjacency(F, n), directed=False)


def referenced(F: np.ndarray, n: int) -> np.ndarray:
    """Boolean ``(n,)``: the vertex is used by at least one face."""
    used = np.zeros(n, dtype=bool)
    used[F.reshape(-1)] = True
    return used


def boundary_loops(F: np.ndarray) -> list[np.ndarray]:
    """Boundary loops as arrays of vertex indices, in the order of the faces' orientation.

    A boundary edge belongs to exactly one face. Loops through a non-manifold boundary vertex
    (one with several outgoing boundary edges) are split where they meet; every boundary edge is
    in exactly one returned chain.
    """
    directed = face_edges(F)
    key = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse.reshape(-1)] == 1]
    if len(boundary) == 0:
        return []
    nxt: dict[int, list[int]] = {}
    for a, b in boundary.tolist():
        nxt.setdefault(a, []).append(b)
    loops = []
    for start in sorted(nxt):
        while nxt.get(start):
            loop = [start]
            cur = nxt[start].pop()
            while cur != start and nxt.get(cur):
                loop.append(cur)
                cur = nxt[cur].pop()
            loops.append(np.asarray(loop, dtype=np.int64))
    return loops


def non_manifold_vertices(F: np.ndarray, n: int) -> np.ndarray:
    """Indices of vertices whose incident faces do not form one edge-connected fan.

    The corners at a vertex are linked when their faces share an edge through it; the vertex is
    non-manifold when its corners fall into more than one group (a "bow-tie"). Isolated vertices
    are not counted.
    """
    f = len(F)
    directed = face_edges(F)
    face = np.tile(np.arange(f), 3)
    slot = np.repeat(np.arange(3), f)
    corner_first, corner_second = 3 * face + slot, 3 * face + (slot + 1) % 3
    first_is_min = directed[:, 0] <= directed[:, 1]
    corner_min = np.where(first_is_min, corner_first, corner_second)
    corner_max = np.where(first_is_min, corner_second, corner_first)
    key = np.sort(directed, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    same = np.all(key[order][1:] == key[order][:-1], axis=1)
    i, j = order[:-1][same], order[1:][same]
    rows = np.concatenate([corner_min[i], corner_max[i]])
    cols = np.concatenate([corner_min[j], corner_max[j]])
    links = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * f, 3 * f))
    _, labels = connected_components(links, directed=False)
    vertex_of_corner = F.reshape(-1)
    groups = np.unique(np.column_stack([vertex_of_corner, labels]), axis=0)
    per_vertex = np.bincount(groups[:, 0], minlength=n)
    return np.flatnonzero(per_vertex > 1)


def euler_characteristic(n_vertices: int, n_edges: int, n_faces: int) -> int:
    """χ = V − E + F."""
    return int(n_vertices - n_edges + n_faces)
