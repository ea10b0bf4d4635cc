"""Heat kernels of a shape normalized to unit area, the spectral quantity every matcher here uses.

``h_t(x, y) = Σ_l exp(−λ_l t) φ_l(x) φ_l(y)`` (eq. 6.1.2) over the first ``m`` eigenpairs of the
cotangent Laplacian (M-orthonormal, complete eigenspaces, the null space included: the rules of
:func:`specframe_signals.spectral_data`) of the shape **scaled to unit area** (``Mesh.normalized("area")``),
so that one time ``t`` means the same scale on two shapes of different size, and the kernel of a
uniformly scaled copy is the same. Units: ``t`` in (unit-area length)²; ``h_t`` in 1/area.
"""

from __future__ import annotations

import weakref

import numpy as np

from specframe.spectral.shape import Shape

DEFAULT_EIGENVECTORS = 200
#: Sun et al.'s time range: ``t ∈ [4 ln 10 / λ_max, 4 ln 10 / λ_1]``.
TIME_CONSTANT = 4.0 * np.log(10.0)

_HELD: "weakref.WeakKeyDictionary[Shape, dict]" = weakref.WeakKeyDictionary()


class HeatKernels:
    """Heat kernels and signatures of ``shape`` on its unit-area normalization (see the module doc).

    Attributes
    ----------
    shape : Shape
        The unit-area shape (same vertex numbering, same cache).
    values : ndarray (m,)
        Eigenvalues, ascending, clipped at 0 (the first ``n_components`` are the null space).
    vectors : ndarray (n, m)
        M-orthonormal eigenvectors.
    """

    def __init__(self, shape: Shape, n_eigenvectors: int = DEFAULT_EIGENVECTORS, laplacian="cotangent", *,
                 unit: Shape | None = None):
        from specframe_signals import spectral_data

        cache = shape.cache
        # ``unit``: the unit-area Shape of another HeatKernels of ``shape``, whose bases and Laplacians it holds
        self.shape = unit if unit is not None else Shape(shape.mesh.normalized("area"),
                                                         cache=cache if cache is not None else False)
        data = spectral_data(self.shape, n_eigenvectors, laplacian, True, who="the heat kernels")
        self.values, self.vectors, self.mass, self.n_zero = data.values, data.vectors, data.mass, data.n_zero

    @classmethod
    def of(cls, shape: Shape, n_eigenvectors: int = DEFAULT_EIGENVECTORS, laplacian="cotangent") -> "HeatKernels":
        """The heat kernels of ``shape``, built once per shape object and parameters; all of one shape share
        one unit-area Shape, so a smaller basis is a truncation of a larger one already computed."""
        held = _HELD.setdefault(shape, {})
        key = (int(n_eigenvectors), str(laplacian))
        if key not in held:
            unit = next(iter(held.values())).shape if held else None
            held[key] = cls(shape, n_eigenvectors, laplacian, unit=unit)
        return held[key]

    @property
    def n_vertices(self) -> int:
        return self.shape.n_vertices

    def time_range(self) -> tuple[float, float]:
        """``(4 ln 10 / λ_max, 4 ln 10 / λ_1)`` of the eigenpairs used."""
        return TIME_CONSTANT / float(self.values[-1]), TIME_CONSTANT / float(self.values[self.n_zero])

    def times(self, count: int) -> np.ndarray:
        """``count`` times log-spaced over :meth:`time_range`, ascending."""
        lo, hi = self.time_range()
        return np.geomspace(lo, hi, int(count))

    def kernel(self, rows, cols, t: float) -> np.ndarray:
        """``(len(rows), len(cols))``: ``h_t(x, y)`` for vertex ids ``x ∈ rows``, ``y ∈ cols``."""
        w = np.exp(-self.values * float(t))
        a = self.vectors[np.asarray(rows, dtype=np.int64)] * w
        return a @ self.vectors[np.asarray(cols, dtype=np.int64)].T

    def signature(self, times) -> np.ndarray:
        """``(n, T)`` the heat kernel signature ``h_t(x, x)`` at each time (Sun et al. 2009)."""
        w = np.exp(-np.outer(self.values, np.asarray(times, dtype=np.float64)))
        return np.square(self.vectors) @ w
