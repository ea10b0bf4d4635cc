"""The corner table of a triangle mesh, cut to a closed oriented manifold (:func:`closed_corner_table`).

Conventions (Rossignac's corner table). Face ``t`` owns corners ``3t, 3t+1, 3t+2`` in the face's
order; ``next(c) = 3(c // 3) + (c + 1) % 3``, ``prev(c) = next(next(c))``. Corner ``c`` faces the
half-edge ``V[next(c)] -> V[prev(c)]``; its **opposite** ``O[c]`` is the corner of the other face
that holds the reversed half-edge ``V[prev(c)] -> V[next(c)]``, or -1 (a free edge).

Any face array is made into a closed oriented manifold by three steps, all vectorized:

1. **Pairing.** A half-edge ``a -> b`` is glued to ``b -> a`` only when each occurs exactly once
   among the faces; every other edge is cut (left free): a boundary edge, an edge of three or more
   faces (non-manifold), an edge whose two faces disagree on orientation (a Möbius strip) and the
   edges of duplicated faces. Faces with a repeated vertex (degenerate) take no part at all: the
   caller codes them apart.
2. **Splitting.** The vertices of the result are the *fans*: classes of corners around one input
   vertex joined by glued edges (``c ~ next(O[next(c)])``). A manifold vertex is one fan; a
   bow-tie vertex, or one on a cut edge, becomes several; the caller records which fans are the same
   input vertex.
3. **Closing.** Each loop of free half-edges gets one *dummy* vertex and a fan of dummy faces,
   one per free half-edge, glued to it and to each other: the table is then closed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components


def next_corner(c: np.ndarray) -> np.ndarray:
    """``next(c)`` for an int64 array of corners."""
    return c - c % 3 + (c + 1) % 3


def prev_corner(c: np.ndarray) -> np.ndarray:
    """``prev(c)`` for an int64 array of corners."""
    return c - c % 3 + (c + 2) % 3


def component_labels(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected-component label (0..k-1) of each of ``n`` nodes joined by the edges ``a[i] - b[i]``."""
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    g = sp.coo_matrix((np.ones(a.size, dtype=np.int8), (a, b)), shape=(n, n)).tocsr()
    return connected_components(g, directed=True, connection="weak")[1].astype(np.int64)


def opposite_corners(F: np.ndarray) -> np.ndarray:
    """``O`` (3f,) int64 for faces ``F`` (f, 3) of distinct vertices: the corner holding the reversed
    half-edge when both the half-edge and its reverse occur exactly once, else -1 (see step 1)."""
    m = F.shape[0]
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    V = F.reshape(-1)
    c = np.arange(3 * m, dtype=np.int64)
    _, vid = np.unique(V, return_inverse=True)
    nu = int(vid.max()) + 1
    a, b = vid[next_corner(c)], vid[prev_corner(c)]
    key = a * nu + b
    order = np.argsort(key, kind="stable")
    ks = key[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    counts = np.diff(np.r_[starts, ks.size])
    ukey, ucorner = ks[starts], order[starts]
    single = counts == 1
    rkey = b * nu + a
    pos = np.minimum(np.searchsorted(ukey, rkey), ukey.size - 1)
    ok = (ukey[pos] == rkey) & single[pos] & single[np.searchsorted(ukey, key)]
    O = np.full(3 * m, -1, dtype=np.int64)
    O[ok] = ucorner[pos[ok]]
    return O


@dataclass(frozen=True)
class ClosedTable:
    """A closed corner table built from the non-degenerate faces (see the module docstring).

    ``V`` (3T,) int64: the fan (split vertex) of each corner, ``0..n_fans-1`` for the input's fans
    and ``n_fans..n_fans+n_loops-1`` for the dummy vertices; ``O`` (3T,) int64: opposite corners,
    all ≥ 0; ``fan_vertex`` (n_fans,) int64: the input vertex of each fan; ``face_index`` (k,) int64:
    the input face of each of the first ``k`` faces of the table (the rest are dummy faces);
    ``n_fans``, ``n_loops``: counts.
    """

    V: np.ndarray
    O: np.ndarray
    fan_vertex: np.ndarray
    face_index: np.ndarray
    n_fans: int
    n_loops: int

    @property
    def n_faces(self) -> int:
        return self.V.size // 3


def degenerate_faces(F: np.ndarray) -> np.ndarray:
    """Boolean mask (f,) of the faces with a repeated vertex."""
    return (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])


def closed_corner_table(F: np.ndarray) -> ClosedTable:
    """Pair, split and close the faces ``F`` (f, 3) int64 (degenerate faces are skipped: see
    :func:`degenerate_faces`). Faces keep their input order and rotation; dummy faces follow."""
    face_index = np.flatnonzero(~degenerate_faces(F)).astype(np.int64)
    Fs = F[face_index]
    m = Fs.shape[0]
    O = opposite_corners(Fs)
    c = np.arange(3 * m, dtype=np.int64)
    # fans: corner c and the corner after it around its vertex, next(O[next(c)]), when glued
    on = O[next_corner(c)]
    glued = on >= 0
    fan = component_labels(3 * m, c[glued], next_corner(on[glued]))
    n_fans = int(fan.max()) + 1 if m else 0
    fan_vertex = np.zeros(n_fans, dtype=np.int64)
    fan_vertex[fan] = Fs.reshape(-1)
    # free half-edges h: fan[next(h)] -> fan[prev(h)]; the loop goes on with the one leaving fan[prev(h)]
    free = np.flatnonzero(O < 0)
    k = free.size
    if k == 0:
        return ClosedTable(fan, O, fan_vertex, face_index, n_fans, 0)
    start, end = fan[next_corner(free)], fan[prev_corner(free)]
    leaving = np.full(n_fans, -1, dtype=np.int64)
    leaving[start] = np.arange(k)
    succ = leaving[end]
    loop = component_labels(k, np.arange(k), succ)
    n_loops = int(loop.max()) + 1
    # dummy face i = (dummy of its loop, end, start), glued to free[i] and to the next dummy face
    d = 3 * (m + np.arange(k, dtype=np.int64))
    V = np.concatenate([fan, np.stack([n_fans + loop, end, start], axis=1).reshape(-1)])
    O = np.concatenate([O, np.full(3 * k, -1, dtype=np.int64)])
    O[d], O[free] = free, d
    O[d + 2], O[d[succ] + 1] = d[succ] + 1, d + 2
    return ClosedTable(V, O, fan_vertex, face_index, n_fans, n_loops)
