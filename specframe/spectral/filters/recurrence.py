"""The Chebyshev three-term recurrence on blocks of signals: in-place sparse products, recurrence vectors
combined into all outputs by one GEMM per block of orders."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.linalg import blas as _blas


try:  # accumulate Y += A X in place (what ``A @ X`` calls, without the allocation)
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
    from scipy.sparse._sparsetools import csr_matvecs as _csr_matvecs
except ImportError:  # pragma: no cover - very old or very new scipy
    _csr_matvec = _csr_matvecs = None


_BLOCK_MAX = 32
_BLOCK_BYTES = 64 * 2**20


_GEMM_OK: dict[Any, bool] = {}


def _gemm_accumulate(out: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    """``out += a @ b`` in place (BLAS gemm with beta = 1 on the transposed, Fortran-ordered views)."""
    gemm = _blas.get_blas_funcs("gemm", dtype=out.dtype)
    ok = _GEMM_OK.get(out.dtype)
    if ok is None:
        t = np.zeros((2, 3), dtype=out.dtype)
        r = gemm(1.0, np.ones((2, 3), out.dtype).T, np.ones((2, 2), out.dtype).T, beta=1.0, c=t.T, overwrite_c=True)
        ok = _GEMM_OK[out.dtype] = bool(np.shares_memory(r, t) and np.all(t == 2.0))
    if ok and out.flags.c_contiguous and a.flags.c_contiguous and b.flags.c_contiguous and a.dtype == b.dtype == out.dtype:
        r = gemm(1.0, b.T, a.T, beta=1.0, c=out.T, overwrite_c=True)
        if np.shares_memory(r, out):
            return
        out[...] = r.T  # pragma: no cover - BLAS wrapper copied after all
        return
    out += a @ b


class _Recurrence:
    """``Σ_k c_k T_k(X)`` applied to blocks, for ``X = (2/(b−a)) M⁻¹W − (b+a)/(b−a) I``.

    Keeps ``S2 = 2X`` as one CSR matrix (rows of W scaled by 1/mass, diagonal shifted), so each step
    is one in-place sparse product with the ``(n, w)`` block. ``project`` (optional) removes the
    deflated band from an ``(n, w)`` block in place; it is applied every ``every`` steps.
    """

    def __init__(self, W: sp.csr_matrix, mass: np.ndarray, lo: float, hi: float, dtype: np.dtype):
        n = W.shape[0]
        self.n = n
        self.dtype = dtype
        half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
        S2 = sp.csr_matrix(sp.diags(2.0 / (half * mass)) @ W) - (2.0 * mid / half) * sp.identity(n, format="csr")
        S2 = sp.csr_matrix(S2)
        S2.sum_duplicates()
        S2.sort_indices()
        self.S2 = S2.astype(dtype)
        idx = np.int64 if max(S2.nnz, n) >= 2**31 - 1 else np.int32
        self._indptr = S2.indptr.astype(idx, copy=False)
        self._indices = S2.indices.astype(idx, copy=False)
        self._data = np.ascontiguousarray(S2.data, dtype=dtype)

    def _acc(self, x: np.ndarray, y: np.ndarray, w: int) -> None:
        """``y += S2 x`` for C-ordered ``(n, w)`` buffers given flat (one signal: the single-vector kernel,
        about 1.6× faster than the multi-vector one with ``w = 1``)."""
        if _csr_matvecs is not None:
            if w == 1:
                _csr_matvec(self.n, self.n, self._indptr, self._indices, self._data, x, y)
            else:
                _csr_matvecs(self.n, self.n, w, self._indptr, self._indices, self._data, x, y)
        else:  # pragma: no cover
            y += (self.S2 @ x.reshape(self.n, w)).ravel()

    def forward(self, coeffs: np.ndarray, V: np.ndarray, project=None, every: int = 0) -> np.ndarray:
        """``Σ_k coeffs[j, k] T_k(X) V`` for every row ``j``: ``(J, n, w)`` from ``V (n, w)``.

        The recurrence vectors are kept in blocks of ``B`` and combined by one GEMM per block.
        """
        J, m1 = coeffs.shape
        n, w = V.shape
        size = n * w
        out = np.zeros((J, size), dtype=self.dtype)
        if m1 == 0 or size == 0:
            return out.reshape(J, n, w)
        B = int(max(2, min(_BLOCK_MAX, m1, _BLOCK_BYTES // max(8 * size, 1))))
        buf = np.empty((B, size), dtype=self.dtype)
        carry = np.empty((2, size), dtype=self.dtype) if m1 > B else None
        t1 = t2 = None
        fill = k0 = 0
        for k in range(m1):
            slot = buf[fill]
            if k == 0:
                slot[:] = V.ravel()
            elif k == 1:
                slot.fill(0.0)
                self._acc(t1, slot, w)
                slot *= 0.5
            else:
                np.negative(t2, out=slot)
                self._acc(t1, slot, w)
                if every and k % every == 0:
                    project(t1.reshape(n, w))
                    project(slot.reshape(n, w))
            t2, t1 = t1, slot
            fill += 1
            if fill == B or k == m1 - 1:
                blk = coeffs[:, k0:k0 + fill]
                if np.any(blk):
                    _gemm_accumulate(out, np.ascontiguousarray(blk), buf[:fill])
                if k < m1 - 1:
                    carry[0][:] = t2
                    carry[1][:] = t1
                    t2, t1 = carry[0], carry[1]
                k0 += fill
                fill = 0
        return out.reshape(J, n, w)

    def clenshaw(self, coeffs: np.ndarray, U: np.ndarray, project=None, every: int = 0) -> np.ndarray:
        """``Σ_j Σ_k coeffs[j, k] T_k(X) U[j]``: ``(n, c)`` from ``U (J, n, c)``, by Clenshaw's recurrence.

        ``b_k = w_k + 2X b_{k+1} − b_{k+2}`` with ``w_k = Σ_j coeffs[j, k] U_j`` (computed by one GEMM
        per block of orders), the sum being ``w_0 + X b_1 − b_2``.
        """
        J, m1 = coeffs.shape
        _, n, c = U.shape
        size = n * c
        if m1 == 0 or size == 0:
            return np.zeros((n, c), dtype=self.dtype)
        Uf = U.reshape(J, size)
        C = np.ascontiguousarray(coeffs.T)  # (m1, J)
        out = C[0] @ Uf
        if m1 == 1:
            return out.reshape(n, c)
        B = int(max(1, min(_BLOCK_MAX, m1 - 1, _BLOCK_BYTES // max(8 * size, 1))))
        wbuf = np.empty((B, size), dtype=self.dtype)
        b1 = np.zeros(size, dtype=self.dtype)
        b2 = np.zeros(size, dtype=self.dtype)
        top = m1 - 1
        while top >= 1:
            low = max(1, top - B + 1)
            blk = wbuf[: top - low + 1]
            np.dot(C[low:top + 1], Uf, out=blk)
            for k in range(top, low - 1, -1):
                np.subtract(blk[k - low], b2, out=b2)  # b2 becomes b_k = w_k − b_{k+2} + 2X b_{k+1}
                self._acc(b1, b2, c)
                b1, b2 = b2, b1
                if every and k % every == 0:
                    project(b1.reshape(n, c))
                    project(b2.reshape(n, c))
            top = low - 1
        b1 *= 0.5
        out -= b2
        self._acc(b1, out, c)
        return out.reshape(n, c)
