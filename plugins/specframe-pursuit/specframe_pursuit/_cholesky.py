"""Progressive Cholesky factorization of the Gram matrix of a growing set of atoms.

``G_S = A_Sᵀ W A_S = L Lᵀ``. Appending atom ``a`` with Gram row ``g = A_Sᵀ W a`` and ``d = ‖a‖²_w``
solves ``L v = g`` (one triangular solve, ``O(k²)``) and appends the row ``[vᵀ, √(d − ‖v‖²)]``; the
factor is never recomputed. ``d − ‖v‖² = ‖a − P_S a‖²_w`` is the squared part of ``a`` outside the
span of the selected atoms: when it is at most ``PIVOT_RTOL · d`` the atom is (numerically) linearly
dependent on them, and it is refused. Coefficients solve ``L Lᵀ X = B`` by two triangular solves;
a pursuit that keeps ``Z = L⁻¹ B`` (one new row per atom, by forward substitution) needs only the
second, :meth:`back_solve`.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

#: An atom whose component outside the selected span is at most sqrt(PIVOT_RTOL) = 1e-5 of its norm is
#: refused as linearly dependent: beyond that, solving the normal equations by Cholesky (which squares the
#: condition number) would lose more than about six of float64's sixteen digits.
PIVOT_RTOL = 1e-10


class ProgressiveCholesky:
    """The lower-triangular factor ``L (k, k)`` of a growing Gram matrix (storage grows by doubling)."""

    def __init__(self, capacity: int = 16):
        self._L = np.zeros((max(1, capacity), max(1, capacity)))
        self.k = 0

    @property
    def L(self) -> np.ndarray:
        return self._L[: self.k, : self.k]

    def append(self, g: np.ndarray, d: float) -> np.ndarray | None:
        """Append an atom with Gram row ``g (k,)`` and squared norm ``d``; return its new row ``L[k, :k]``,
        or ``None`` (and nothing changes) when it is linearly dependent on the atoms already in."""
        if not d > 0.0:
            return None
        k = self.k
        if k:
            v = solve_triangular(self.L, np.asarray(g, dtype=np.float64), lower=True, check_finite=False)
            pivot = d - float(v @ v)
        else:
            v = np.zeros(0)
            pivot = d
        if not pivot > PIVOT_RTOL * d:
            return None
        if k == self._L.shape[0]:
            grown = np.zeros((2 * k, 2 * k))
            grown[:k, :k] = self._L[:k, :k]
            self._L = grown
        if k:
            self._L[k, :k] = v
        self._L[k, k] = np.sqrt(pivot)
        self.k = k + 1
        return v

    def back_solve_previous(self, v: np.ndarray) -> np.ndarray:
        """``u`` with ``L_{k−1}ᵀ u = v`` for the factor before the last append (``A_S u = P_S a`` for the
        atom just appended, whose row is ``v``)."""
        k = self.k - 1
        if k == 0:
            return np.zeros(0)
        return solve_triangular(self._L[:k, :k], v, lower=True, trans="T", check_finite=False)

    def diagonal(self, i: int) -> float:
        return float(self._L[i, i])

    def back_solve(self, Z: np.ndarray) -> np.ndarray:
        """``X`` with ``Lᵀ X = Z`` (the second half of :meth:`solve`)."""
        return solve_triangular(self.L, Z, lower=True, trans="T", check_finite=False)

    def solve(self, B: np.ndarray) -> np.ndarray:
        """``X`` with ``L Lᵀ X = B`` for ``B (k, c)``."""
        Z = solve_triangular(self.L, B, lower=True, check_finite=False)
        return solve_triangular(self.L, Z, lower=True, trans="T", check_finite=False)
