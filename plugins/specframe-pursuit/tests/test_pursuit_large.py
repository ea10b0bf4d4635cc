"""Regression test at the shape where numpy's ``A @ A.T`` (OpenBLAS syrk, two threads) crashed.

scikit-learn's ``orthogonal_mp(precompute=True)`` forms ``XᵀX`` that way; specframe's pursuits never
form a Gram matrix of the whole dictionary (only of the selected atoms, by progressive Cholesky). Both
orientations of the 16000×2903 matrix are solved: a 16000-row dictionary of 2903 atoms, and its
transpose, a 2903-vertex dictionary of 16000 atoms (SGW+MHB on the cow has about that shape, and there
scikit-learn's Gram would be 16000×16000).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from specframe_pursuit import OMP, SOMP


@pytest.fixture(scope="module")
def big():
    rng = np.random.default_rng(2903)
    A = rng.random((16000, 2903), dtype=np.float32).astype(np.float64) - 0.5
    return A


@pytest.mark.default_threads
@pytest.mark.parametrize("orientation", ["16000x2903", "2903x16000"])
def test_large_dictionary_without_gram_matrix(big, orientation):
    A = big if orientation == "16000x2903" else big.T
    rng = np.random.default_rng(1)
    y = A[:, [3, 77, 1500]] @ np.array([1.0, -2.0, 0.5]) + 0.01 * rng.standard_normal(A.shape[0])
    start = time.perf_counter()
    code = OMP().solve(A, y, n_atoms=20)
    elapsed = time.perf_counter() - start
    assert elapsed < 10.0, f"OMP on {A.shape} took {elapsed:.1f} s"
    assert {3, 77, 1500} <= set(code.support[:3].tolist())
    assert len(code.support) == 20 and np.all(np.isfinite(code.coefficients))
    # the coefficients are the least-squares fit on the selected atoms
    ls = np.linalg.lstsq(A[:, code.support], y, rcond=None)[0]
    np.testing.assert_allclose(code.coefficients[:, 0], ls, rtol=1e-8, atol=1e-10)
    assert np.all(np.diff(code.residuals) <= 0)


@pytest.mark.default_threads
def test_large_simultaneous_dictionary(big):
    Y = big[:, [10, 20, 30]] @ np.arange(1.0, 10.0).reshape(3, 3)
    code = SOMP().solve(big, Y, n_atoms=5)
    assert set(code.support[:3].tolist()) == {10, 20, 30}
    assert code.residuals[3] <= 1e-10 * code.residuals[0]
