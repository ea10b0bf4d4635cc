"""Region-local distance blocks: each region's work proportional to the region, not to the mesh.

A region of scope ``S`` around ``c`` needs the biharmonic distances of its own vertices and of their
one-ring neighbours (the corners of the faces that can cross its contours), and the centre's largest
distance ``max_j D(c, j)`` (which sets ``S``). Both come from the spectral embedding ``E = Φ Λ⁻¹``
(:mod:`specframe_features.field`) split into its first ``head`` coordinates ``h`` and the rest ``t``:

* **Lower bound**: ``‖h_c − h_j‖ ≤ D(c, j)`` (dropping coordinates never lengthens a Euclidean vector),
  so ``{j : D(c, j) ≤ S} ⊆ {j : ‖h_c − h_j‖ ≤ S}``: a ``(B, n) × head`` product finds a superset of
  every region of a block of ``B`` centres.
* **Upper bound**: ``D(c, j)² ≤ ‖h_c − h_j‖² + (‖t_c‖ + ‖t_j‖)²`` (triangle inequality on the tail), so
  the farthest vertex from ``c`` is among those whose upper bound reaches the largest lower bound;
  their exact distances give ``max_j D(c, j)`` exactly.

* **Clusters**: the vertices are grouped into the leaves of a kd-tree on their head coordinates (at most
  :data:`CLUSTER` each), with centroid ``μ_k``, radius ``ρ_k`` and largest tail ``τ_k``: for every member
  ``‖h_c − μ_k‖ − ρ_k ≤ ‖h_c − h_j‖ ≤ ‖h_c − μ_k‖ + ρ_k``. A block first bounds whole clusters, then takes
  the head distances only to the members of the clusters that can hold a region vertex or the farthest
  vertex, so the pruning costs the clusters and the regions, not ``B × n``.

Both bounds are mathematical, not approximations: every distance used afterwards is computed from all
``m'`` coordinates (one ``(B, u) × m'`` product over the block's columns, the same expansion
``‖E_c‖² + ‖E_j‖² − 2 E_c·E_j`` as :meth:`BiharmonicField.distances`), so rows equal those of the whole
field up to float round-off. Margins of ``1e-9 · max ‖E‖²`` on the squared comparisons keep round-off
from dropping a vertex at the boundary. Centres are processed in blocks of nearby centres (the leaf order
of a kd-tree on their head coordinates), so that a block's column union stays close to one region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .field import BLOCK_BYTES, BiharmonicField, check_centres

#: Embedding coordinates used for the bounds (the rest only in exact distances).
HEAD = 16
#: Relative margin on squared distances against round-off (of ``max ‖E‖²``).
MARGIN = 1e-9
#: Vertices per cluster (a kd-tree leaf on the head coordinates) whose bounds prune whole clusters.
CLUSTER = 64


@dataclass(frozen=True)
class LocalBlock:
    """The regions of ``B`` centres on a subset of the vertices.

    ``centres (B,)`` vertex ids; ``positions (B,)`` where each centre sits in the caller's array;
    ``columns (u,)`` sorted vertex ids: every vertex within ``scopes[b]`` of ``centres[b]`` for every ``b``
    and every one-ring neighbour of those; ``distances (B, u)`` the exact field on the columns (0 at the
    centre); ``max_distances (B,)`` each centre's largest distance over **all** vertices; ``scopes (B,)``
    the regions' levels. A vertex not in ``columns`` is farther than the scope from every centre.
    """

    centres: np.ndarray
    positions: np.ndarray
    columns: np.ndarray
    distances: np.ndarray
    max_distances: np.ndarray
    scopes: np.ndarray

    def masks(self, n: int) -> np.ndarray:
        """``(B, n)`` bool: each region's vertex set on the whole mesh."""
        out = np.zeros((len(self.centres), n), dtype=bool)
        out[:, self.columns] = self.distances <= self.scopes[:, None]
        return out


class Neighbourhoods:
    """The bounds of the module doc for one field, built once per field (:meth:`of`)."""

    def __init__(self, field: BiharmonicField, head: int = HEAD):
        E = field.embedding
        k = int(min(head, E.shape[1]))
        self.field = field
        self.head = np.ascontiguousarray(E[:, :k])
        self.head_sq = np.einsum("ij,ij->i", self.head, self.head)
        ones = np.ones((E.shape[0], 1))
        # ‖h_c − h_j‖² = [h_c, ‖h_c‖², 1] · [−2 h_j, 1, ‖h_j‖²]: one product, no passes over (B, n)
        self._left = np.hstack([self.head, self.head_sq[:, None], ones])
        self._right = np.ascontiguousarray(np.hstack([-2.0 * self.head, ones, self.head_sq[:, None]]).T)
        self._right_rows = np.ascontiguousarray(self._right.T)        # (n, k + 2): gathered by vertex
        self.tail = np.sqrt(np.maximum(field._sq - self.head_sq, 0.0))
        self.tail_max = float(self.tail.max(initial=0.0))
        self.margin = MARGIN * float(field._sq.max(initial=0.0))
        self._clusters()
        mesh = field.shape.mesh
        F = mesh.faces
        n = mesh.n_vertices
        rows = np.concatenate([F[:, 0], F[:, 1], F[:, 2], F[:, 1], F[:, 2], F[:, 0], np.arange(n)])
        cols = np.concatenate([F[:, 1], F[:, 2], F[:, 0], F[:, 0], F[:, 1], F[:, 2], np.arange(n)])
        #: vertex → itself and its one-ring (the corners of every face it belongs to)
        self.ring = sp.csr_matrix((np.ones(rows.size, dtype=np.float32), (rows, cols)), shape=(n, n))
        #: vertex → faces, to select a block's faces by its columns (:func:`local_faces`)
        self.incidence = FaceIncidence(F, n)

    def local_faces(self, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`local_faces` of the field's mesh on ``columns``, through :attr:`incidence`."""
        return local_faces(self.field.shape.faces, columns, self.field.n_vertices, self.incidence)

    @classmethod
    def of(cls, field: BiharmonicField) -> "Neighbourhoods":
        held = getattr(field, "_neighbourhoods", None)
        if held is None:
            held = cls(field)
            field._neighbourhoods = held
        return held

    def order(self, centres: np.ndarray, rows: int) -> np.ndarray:
        """Positions of ``centres`` with nearby centres together (a kd-tree's leaf order)."""
        if centres.size <= rows:
            return np.arange(centres.size)
        tree = cKDTree(self.head[centres, :min(3, self.head.shape[1])], leafsize=max(1, rows // 2))
        return np.asarray(tree.indices, dtype=np.int64)

    def _exact(self, c: np.ndarray, columns: np.ndarray) -> np.ndarray:
        """``(B, u)`` distances from ``c`` to ``columns`` with :meth:`BiharmonicField._block`'s expansion."""
        E, sq = self.field.embedding, self.field._sq
        d = np.ascontiguousarray((np.take(E, columns, axis=0) @ E[c].T).T)     # (u, m') first: the faster product
        d *= -2.0
        d += sq[columns][None, :]
        d += sq[c][:, None]
        np.maximum(d, 0.0, out=d)
        np.sqrt(d, out=d)
        return d

    def _clusters(self) -> None:
        """Vertex clusters (the leaves of a kd-tree on the head coordinates, at most :data:`CLUSTER` vertices
        each): per cluster its centroid ``μ_k`` (as the right factor of the expansion), its radius
        ``ρ_k = max ‖h_j − μ_k‖`` and its largest tail ``τ_k``, which bound every member at once."""
        n = self.head.shape[0]
        tree = cKDTree(self.head, leafsize=CLUSTER)
        leaves, stack = [], [tree.tree]
        while stack:
            node = stack.pop()
            if node.lesser is None:
                leaves.append(node.start_idx)
            else:
                stack += [node.lesser, node.greater]
        #: vertex ids by cluster, and each cluster's slice of them
        self._members = np.asarray(tree.indices, dtype=np.int64)
        self._starts = np.append(np.sort(np.asarray(leaves, dtype=np.int64)), n)
        h = self.head[self._members]
        size = np.diff(self._starts)
        mu = np.add.reduceat(h, self._starts[:-1], axis=0) / size[:, None]
        spread = np.sqrt(np.einsum("ij,ij->i", *(2 * [h - np.repeat(mu, size, axis=0)])))
        self._rho = np.maximum.reduceat(spread, self._starts[:-1]) * (1 + 1e-9)
        self._tau = np.maximum.reduceat(self.tail[self._members], self._starts[:-1])
        #: the right factor at one member of each cluster (its head distance: a lower bound of D)
        self._first = np.ascontiguousarray(self._right[:, self._members[self._starts[:-1]]])
        mu_sq = np.einsum("ij,ij->i", mu, mu)
        self._centroids = np.ascontiguousarray(np.hstack([-2.0 * mu, np.ones((mu.shape[0], 1)), mu_sq[:, None]]).T)

    def _cluster_bounds(self, left: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, both ``(B, K)``: bounds of ``‖h_c − h_j‖`` over every member ``j`` of each cluster,
        ``‖h_c − μ_k‖ ∓ ρ_k`` (``left``: the centres' rows of the expansion; :attr:`margin` on the square)."""
        d2 = left @ self._centroids
        np.maximum(d2, 0.0, out=d2)
        lo = np.sqrt(np.maximum(d2 - self.margin, 0.0)) - self._rho
        np.maximum(lo, 0.0, out=lo)
        d2 += self.margin
        hi = np.sqrt(d2, out=d2)
        hi += self._rho
        return lo, hi

    def _members_of(self, clusters: np.ndarray) -> np.ndarray:
        """The vertex ids of the clusters where ``clusters (K,)`` is True."""
        k = np.flatnonzero(clusters)
        start, stop = self._starts[k], self._starts[k + 1]
        count = stop - start
        return np.take(self._members, np.repeat(start - (np.cumsum(count) - count), count) + np.arange(count.sum()))

    def _lower_sq(self, c: np.ndarray, columns: np.ndarray | None = None) -> np.ndarray:
        """``(B, n)`` (or ``(B, u)`` on ``columns``) squared head distances ``‖h_c − h_j‖²`` (lower bounds of
        ``D²``; a round-off below 0 near the centre is left: the comparisons carry :attr:`margin`)."""
        return self._left[c] @ (self._right if columns is None else self._right_rows[columns].T)

    def max_distances(self, c: np.ndarray, lower_sq: np.ndarray | None = None,
                      bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """``(B,)`` exact ``max_j D(c, j)`` from the bounds (see the module doc): on every vertex when
        ``lower_sq (B, n)`` is given, else on the members of the clusters whose upper bound
        ``(‖h_c − μ_k‖ + ρ_k)² + (‖t_c‖ + τ_k)²`` reaches a lower bound of the largest distance (the
        squared head distance to one member of each cluster): the farthest vertex is among them
        (``bounds``: :meth:`_cluster_bounds` of ``c`` when already taken)."""
        tc = self.tail[c]
        if lower_sq is None:
            left = self._left[c]
            _, hi = self._cluster_bounds(left) if bounds is None else bounds
            need = (left @ self._first).max(axis=1) - self.margin
            upper = hi ** 2 + (tc[:, None] + self._tau[None, :]) ** 2
            columns = self._members_of((upper >= need[:, None]).any(axis=0))
            lb = self._lower_sq(c, columns)
            need = np.maximum(need, lb.max(axis=1, initial=-np.inf) - self.margin)
        else:
            columns, lb = np.arange(lower_sq.shape[1]), lower_sq
            need = lb.max(axis=1) - self.margin            # every D² reaching the farthest lower bound
        # a first cut with the largest tail, then the exact upper bound on the few left
        maybe = np.flatnonzero((lb >= (need - (tc + self.tail_max) ** 2)[:, None]).any(axis=0))
        upper = np.take(lb, maybe, axis=1) + (tc[:, None] + self.tail[columns[maybe]][None, :]) ** 2
        far = columns[maybe[(upper >= need[:, None]).any(axis=0)]]
        return self._exact(c, far).max(axis=1, initial=0.0)

    def block(self, c: np.ndarray, positions: np.ndarray, radius: float) -> LocalBlock:
        """The :class:`LocalBlock` of the regions of ``radius`` (a fraction of each centre's largest
        distance) around ``c``: the head distances are taken only to the members of the clusters whose
        lower bound ``‖h_c − μ_k‖ − ρ_k`` is within a region's scope (no pass over every vertex)."""
        bounds = self._cluster_bounds(self._left[c])
        top = self.max_distances(c, bounds=bounds)
        scopes = radius * top
        reach = (scopes ** 2 + self.margin)[:, None]
        maybe = self._members_of((bounds[0] ** 2 <= reach).any(axis=0))
        near = np.zeros(self.field.n_vertices, dtype=np.float32)
        near[maybe[(self._lower_sq(c, maybe) <= reach).any(axis=0)]] = 1.0
        near[c] = 1.0
        columns = np.flatnonzero((self.ring @ near) > 0)
        d = self._exact(c, columns)
        d[np.arange(c.size), np.searchsorted(columns, c)] = 0.0
        return LocalBlock(c, positions, columns, d, top, scopes)

    def blocks(self, centres, radius: float, rows: int):
        """:class:`LocalBlock` s of at most ``rows`` centres covering ``centres`` (nearby ones together)."""
        c = check_centres(centres, self.field.n_vertices)
        rows = max(1, min(int(rows), (BLOCK_BYTES // 8) // max(self.field.n_vertices, 1)))
        order = self.order(c, rows)
        for start in range(0, c.size, rows):
            pos = order[start:start + rows]
            yield self.block(c[pos], pos, radius)


def local_faces(faces: np.ndarray, columns: np.ndarray, n: int,
                incidence: "FaceIncidence | None" = None) -> tuple[np.ndarray, np.ndarray]:
    """``(ids (f',), local (f', 3))``: the faces whose three corners are all in ``columns (u,)`` (sorted
    vertex ids of a mesh with ``n`` vertices), in their original order, renumbered into ``columns``.

    With ``incidence`` (the :class:`FaceIncidence` of ``faces``) only the faces around ``columns`` are
    visited (a cost proportional to the columns); without it, one pass over every face."""
    if incidence is not None:
        ids = incidence.inside(columns)
        where = np.empty(n, dtype=np.int64)             # read at the columns only: no pass over all vertices
        where[columns] = np.arange(columns.size)
        return ids, where[faces[ids]]
    where = np.full(n, -1, dtype=np.int64)
    where[columns] = np.arange(columns.size)
    local = where[faces]
    ids = np.flatnonzero((local >= 0).all(axis=1))
    return ids, local[ids]


class FaceIncidence:
    """Vertex → face incidence of ``faces (f, 3)`` on ``n`` vertices: for each vertex, the face of each of
    its corners (a face listed once per corner it has there, so a degenerate face twice)."""

    def __init__(self, faces: np.ndarray, n: int):
        corners = np.asarray(faces, dtype=np.int64).reshape(-1)
        order = np.argsort(corners, kind="stable")
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(corners, minlength=n))]).astype(np.int64)
        #: faces by vertex (ascending face ids within a vertex)
        self.faces = order // 3

    def inside(self, columns: np.ndarray) -> np.ndarray:
        """Sorted ids of the faces whose three corners are in ``columns`` (distinct vertex ids): a face is
        listed once per corner it has in ``columns``, so exactly those listed three times."""
        start = self.indptr[columns]
        count = self.indptr[columns + 1] - start
        total = int(count.sum())
        if total < 3:
            return np.empty(0, dtype=np.int64)
        offset = np.repeat(start - (np.cumsum(count) - count), count)
        listed = np.sort(np.take(self.faces, offset + np.arange(total)))
        return listed[:-2][listed[:-2] == listed[2:]]
