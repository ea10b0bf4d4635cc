"""ZoomOut (Melzi et al. 2019) and the vertex maps of functional maps, on specframe's eigenbases.

Conventions as :mod:`specframe_matching.fmap`: ``C (k_a, k_b)`` pulls functions on B back to A; the vertex
map of ``C`` sends each vertex ``x`` of A to the vertex ``y`` of B whose spectral embedding
``Φ_b(y)[:k_b] Cᵀ`` is nearest to ``Φ_a(x)[:k_a]`` (Euclidean); the functional map of a vertex map ``T`` is
``C = Φ_a⁺ Φ_b[T]``: with the mass matrix on a whole mesh (``Φ_aᵀ M_a Φ_b[T]``), by least squares on the
rows of a subsample. ZoomOut alternates the two from ``k0`` to ``k_end`` eigenfunctions, one at a time.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

#: Entries of one block of the query × point distance matrix (float32: 8 MB).
BLOCK_ENTRIES = 2_000_000


def nearest(queries: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(q,) int64``: the index of the Euclidean nearest row of ``points (m, d)`` to each row of
    ``queries (q, d)``, by blocks of ``‖y‖² − 2 x·y`` (never a ``q × m`` matrix at once).

    The blocks are float32: half the memory traffic of float64 (this product is most of ZoomOut's time);
    two candidates whose distances agree to float32 rounding (about ``1e-7 ‖y‖²``) are a tie, decided
    either way.
    """
    points = np.asarray(points, dtype=np.float64)
    sq = np.einsum("ij,ij->i", points, points).astype(np.float32)
    scaled = np.ascontiguousarray(-2.0 * points.T, dtype=np.float32)
    q32 = np.ascontiguousarray(queries, dtype=np.float32)
    out = np.empty(q32.shape[0], dtype=np.int64)
    step = max(1, BLOCK_ENTRIES // max(points.shape[0], 1))
    for s in range(0, q32.shape[0], step):
        block = q32[s:s + step] @ scaled
        block += sq[None, :]
        out[s:s + step] = np.argmin(block, axis=1)
    return out


def vertex_map(C: np.ndarray, phi_a: np.ndarray, phi_b: np.ndarray) -> np.ndarray:
    """``(n_a,)``: the vertex map of ``C (k_a, k_b)`` (module doc); ``phi_*`` may be row subsets."""
    k_a, k_b = C.shape
    return nearest(phi_a[:, :k_a], phi_b[:, :k_b] @ C.T)


def functional_map(T: np.ndarray, phi_a: np.ndarray, phi_b: np.ndarray, mass_a: np.ndarray | None) -> np.ndarray:
    """``C (k_a, k_b)`` of the vertex map ``T`` from the rows of ``phi_a`` to those of ``phi_b`` (module doc);
    ``mass_a`` (whole mesh) or ``None`` (a subsample: least squares)."""
    pulled = phi_b[T]
    if mass_a is not None:
        return phi_a.T @ (mass_a[:, None] * pulled)
    return sla.lstsq(phi_a, pulled)[0]


def zoomout(C: np.ndarray, phi_a: np.ndarray, phi_b: np.ndarray, k_end: int,
            mass_a: np.ndarray | None = None, step: int = 1) -> np.ndarray:
    """ZoomOut from ``C (k0, k0)`` to ``(k_end, k_end)``, ``step`` eigenfunctions per step (the last step
    ends at ``k_end``; Melzi et al. 2019).

    ``phi_a (n_a, ≥ k_end)``, ``phi_b (n_b, ≥ k_end)``: the eigenvectors on every vertex (``mass_a`` given)
    or on a subsample of each shape (``mass_a=None``; the least squares of each step then reuse one QR
    factorization of ``phi_a[:, :k_end]``, whose leading columns factor every smaller basis).
    """
    k0 = C.shape[0]
    q = r = None
    if mass_a is None and k_end > k0:
        q, r = sla.qr(phi_a[:, :k_end], mode="economic")
    sizes = list(range(k0 + step, k_end, step)) + [k_end] if k_end > k0 else []
    for k in sizes:
        T = vertex_map(C, phi_a, phi_b)
        pulled = phi_b[T, :k]
        if mass_a is not None:
            C = phi_a[:, :k].T @ (mass_a[:, None] * pulled)
        else:
            C = sla.solve_triangular(r[:k, :k], q[:, :k].T @ pulled)
    return C


def farthest_points(V: np.ndarray, count: int, start: int = 0) -> np.ndarray:
    """``count`` vertex ids by farthest-point sampling in space from vertex ``start`` (sorted)."""
    x, y, z = np.array(np.asarray(V, dtype=np.float64).T)
    count = min(int(count), x.size)
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = start
    dist = (x - x[start]) ** 2 + (y - y[start]) ** 2 + (z - z[start]) ** 2
    d, t = np.empty_like(dist), np.empty_like(dist)
    for i in range(1, count):                                # in place: O(n) per sample, no temporaries
        c = chosen[i] = int(np.argmax(dist))
        np.subtract(x, x[c], out=d)
        np.multiply(d, d, out=d)
        for coord in (y, z):
            np.subtract(coord, coord[c], out=t)
            np.multiply(t, t, out=t)
            d += t
        np.minimum(dist, d, out=dist)
    return np.sort(chosen)
