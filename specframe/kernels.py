"""Spectral filters on meshes: heat kernel, spectral graph wavelets, and two ways to apply them.

A *spectral filter* is a function ``f`` of the eigenvalue ``λ`` of the Laplacian ``L = M⁻¹W``
(``λ`` in the Laplacian's units: 1/length² for ``cotangent``, dimensionless for ``graph``). Applied to
a signal ``s`` it gives ``f(L) s = Σ_k f(λ_k) φ_k φ_kᵀ M s`` (eigenpairs ``W φ = λ M φ``,
M-orthonormal, see ``docs/conventions.md``). ``f(L)`` is self-adjoint in the **M inner product**
``⟨u, v⟩_M = uᵀ M v``; every norm below is the M-norm ``‖u‖_M = sqrt(uᵀ M u)`` (the Euclidean norm
for the graph Laplacian, where ``M = I``).

Kernels
-------
* :func:`heat_kernel` ``exp(−tλ)``;
* :func:`sgw_kernel` ``g`` and :func:`scaling_kernel` ``h`` of Hammond, Vandergheynst and Gribonval
  (2011) with the dissertation's scales (:func:`sgw_scales`: ``J`` scales log-spaced from
  ``upper/λmax = 40/λmax`` down to ``lower/λmax = 2/λmax``), assembled by :func:`sgw_filter_bank` into
  the bank ``[h, g(t_1·), …, g(t_J·)]``;
* any user function, wrapped by :class:`SpectralFilter` (``SpectralFilter(func, name=...)``);
  :class:`FilterBank` is a list of filters with :meth:`FilterBank.frame_bounds`.

Matching PyGSP
--------------
``pygsp.filters.Abspline(G, Nf=J+1, lpfactor=F)`` is ``sgw_filter_bank(G.lmax, n_scales=J,
lower=1.0, upper=2*F, lpfactor=F)``: PyGSP's scales are ``exp(linspace(log(2F/lmax), log(1/lmax),
J))`` (``compute_log_scales(lmax/F, lmax, J)``), its wavelet is the same cubic spline ``g`` (solved
numerically, equal to 1e-15), and its low-pass is ``γ exp(−(x / (0.6 lmax/F))⁴)`` with ``γ`` the
maximum of ``g`` found by ``scipy.optimize.minimize_scalar`` (``1.3849001794597395``; the closed form
:data:`SGW_GAMMA` ``= 1 + 2√3/9 = 1.3849001794597504`` differs by 8e-15 relative). The dissertation's
bank (lower end ``2/λmax``) is ``Abspline(G, Nf=J+1, lpfactor=20, scales=sgw_scales(G.lmax, J))``.
PyGSP's Chebyshev filtering (``g.filter(s, method="chebyshev", order=p)``) interpolates each kernel
at the ``p + 1`` Chebyshev nodes of ``[0, G.lmax]``; ``apply_filters(..., method="chebyshev",
order=p, lambda_max=G.lmax, null_space=False)`` uses the same polynomial.

Applying filters: :func:`apply_filters`
---------------------------------------
``"exact"``
    ``Φ diag(f(λ)) Φᵀ M s`` through an eigenbasis. This is exact only for the part of ``s`` in the
    span of the basis (the rest is dropped); a basis of all ``n`` eigenpairs is truly exact.
``"chebyshev"``
    ``p(L) s`` for a polynomial ``p ≈ f`` in the Chebyshev basis of ``[0, λmax]``, by the three-term
    recurrence on ``L = M⁻¹W`` (sparse ``W``, the mass vector; never a dense ``n × n`` matrix, memory
    ``O(n·c·J)``). All filters of a bank share the recurrence vectors ``T_k(L) s``. No
    eigendecomposition is needed: ``λmax`` comes from Lanczos times a safety margin (1.01).
    The polynomial order is chosen **per filter** to reach ``tol`` (relative sup-norm error of ``p``
    against ``f`` on the interval, relative to ``max |f|``), or given. Exact treatment of a low band:
    the null space (constants on each connected component, known without any eigendecomposition)
    by default, and with ``low_band=k`` the first ``k`` eigenpairs; the Chebyshev polynomial then only
    acts on the residual signal and only needs to be accurate on ``[λ_{k−1}, λmax]``.

Accuracy (measured; orders do not depend on the mesh, since the SGW bank scales with ``λmax``)
-------------------------------------------------------------------------------------------
The wavelet kernel ``g`` is only C¹ (its second derivative jumps at ``x = 1`` and ``x = 2``), so no
polynomial converges fast: the sup-norm error of order ``p`` decays like ``p⁻²``. For the default bank
(``J = 4`` or 5 scales, ``[2/λmax, 40/λmax]``) the relative sup-norm errors on ``[0, λmax]`` are

===============  =============  =========================  =======================
order            scaling ``h``  coarsest ``g(40λ/λmax)``   finest ``g(2λ/λmax)``
===============  =============  =========================  =======================
30               6.7e-2         7.5e-2                     1.1e-3
50               9.4e-3         1.5e-2                     4.2e-4
500              1.3e-13        2.3e-4                     4.3e-6
auto, tol 1e-6   order 140      order 7308                 order 1041
===============  =============  =========================  =======================

(5 scales: the automatic orders are 140, 7308, 5123, 2975, 2096, 1041.)

so the automatic order of the coarse scales is large (the recurrence is shared, so the cost is the
largest order: one sparse product with the ``(n, c)`` block per order). ``low_band=k`` removes the
coarse scales' kinks from the fitted interval once ``λ_{k−1} > 2/t_1 = λmax/20``, and in any case
divides the absolute error by ``‖s_residual‖/‖s‖`` (small for smooth signals such as coordinates).

Reported errors (:class:`FilterResult`)
--------------------------------------
``errors[j]``
    Chebyshev: the relative sup-norm error ``max |p_j − f_j| / max |f_j|`` of the polynomial,
    sampled on ``max(2¹², 16 (p+1))`` (rounded up to a power of 2) Chebyshev points plus the ends of the interval it is fitted on
    (``[0, λmax]``, or ``[λ_{k−1}, λmax]`` with a low band; the maximum of ``|f_j|`` is over
    ``[0, λmax]``). It is an a-priori bound: ``‖y_j − f_j(L)s‖_M ≤ errors[j] · max|f_j| · ‖r‖_M``,
    where ``r`` is the signal the polynomial acts on (``s`` minus its exactly treated low band),
    provided ``λmax`` bounds the spectrum. Exact: 0 for a complete basis; for a truncated basis the
    largest (over channels) M-norm fraction ``‖s − ΦΦᵀMs‖_M / ‖s‖_M`` of the signal outside the span,
    which the result ignores.
``bounds[j]``
    A-posteriori bound on the output's relative error ``‖y_j − f_j(L)s‖_M / ‖f_j(L)s‖_M`` (largest over
    channels), from the a-priori bound and the computed norms; ``inf`` when not bounded (output no
    larger than the error bound), ``nan`` for exact through a truncated basis.

Analysis, synthesis, inverse
----------------------------
:func:`sgwt_analysis` (``c_j = f_j(L) s``), :func:`sgwt_synthesis` (the adjoint ``W* c = Σ_j f_j(L) c_j``
in the M inner product, with the very polynomials of the analysis), :func:`sgwt_inverse` (least
squares ``(W*W) f = W* c`` by conjugate gradients in the M inner product, matrix-free; ``W*W = G(L)``
with ``G = Σ_j f_j²``, applied as the exact square of the analysis polynomials, so the inverse of a
Chebyshev analysis reconstructs its input to the CG tolerance).
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy import fft as _fft
from scipy.linalg import blas as _blas
from scipy.linalg import lstsq as _lstsq

from .errors import ComputationError, ParameterError

try:  # accumulate Y += A X in place (what ``A @ X`` calls, without the allocation)
    from scipy.sparse._sparsetools import csr_matvecs as _csr_matvecs
except ImportError:  # pragma: no cover - very old or very new scipy
    _csr_matvecs = None

__all__ = [
    "METHODS",
    "SGW_GAMMA",
    "DEFAULT_TOL",
    "DEFAULT_MAX_ORDER",
    "DEFAULT_MARGIN",
    "SpectralFilter",
    "FilterBank",
    "FilterResult",
    "ChebyshevFit",
    "sgw_kernel",
    "scaling_kernel",
    "sgw_scales",
    "heat_kernel",
    "heat_filter_bank",
    "sgw_filter_bank",
    "chebyshev_coefficients",
    "chebyshev_fit",
    "chebyshev_eval",
    "apply_filters",
    "sgwt_analysis",
    "sgwt_synthesis",
    "sgwt_inverse",
]

METHODS = ("auto", "exact", "chebyshev")
#: ``max g`` = g(2 − 1/√3) = 1 + 2√3/9, the scaling kernel's height.
SGW_GAMMA = 1.0 + 2.0 * math.sqrt(3.0) / 9.0
#: default relative accuracy of the Chebyshev approximation of each kernel.
DEFAULT_TOL = 1e-6
#: default cap of the automatic order (reached only by the coarse SGW scales at tol ≤ ~1e-6).
DEFAULT_MAX_ORDER = 10000
#: default factor applied to the Lanczos λmax to get a safe upper end of the spectrum.
DEFAULT_MARGIN = 1.01
#: exact filtering without a basis computes the full basis up to this many vertices.
EXACT_MAX_N = 3000
#: the weighted least-squares fit on ``[λ_{k−1}, λmax]`` (low band) is used up to this order.
LS_MAX_ORDER = 128
#: weight of the rows below λ_{k−1} in that fit (keeps the polynomial bounded there).
_LS_PENALTY = 1e-3
_CHECK_MIN = 2**12
_BLOCK_MAX = 32
_BLOCK_BYTES = 64 * 2**20


# ================================================================================================
# kernels
# ================================================================================================


def _finite_positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ParameterError(f"{name} must be a finite {'non-negative' if allow_zero else 'positive'} number, got {value!r}")
    return v


def _int_param(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer, got {value!r} of type {type(value).__name__}")
    v = int(value)
    if v < minimum:
        raise ParameterError(f"{name} must be at least {minimum}, got {v}")
    return v


def sgw_kernel(x: Any) -> np.ndarray:
    """The SGW wavelet kernel ``g`` (Hammond et al. 2011), vectorized.

    ``g(x) = x²`` for ``x < 1``, ``−5 + 11x − 6x² + x³`` on ``[1, 2]``, ``4/x²`` for ``x > 2``: a C¹
    band-pass with ``g(0) = 0``, maximum :data:`SGW_GAMMA` at ``x = 2 − 1/√3`` and ``g(1) = g(2) = 1``.
    ``x`` is dimensionless (``t λ``); returns an array of the shape of ``x``.
    """
    x = np.asarray(x, dtype=np.float64)
    out = np.empty_like(x)
    lo = x < 1.0
    hi = x > 2.0
    mid = ~(lo | hi)
    xl = x[lo]
    out[lo] = xl * xl
    xm = x[mid]
    out[mid] = -5.0 + xm * (11.0 + xm * (-6.0 + xm))
    xh = x[hi]
    out[hi] = 4.0 / (xh * xh)
    return out


def scaling_kernel(x: Any, lambda_max: float, *, gamma: float = SGW_GAMMA, lpfactor: float = 20.0) -> np.ndarray:
    """The SGW scaling (low-pass) kernel ``h(x) = γ exp(−(lpfactor·x / (0.6 λmax))⁴)``.

    ``x`` is an eigenvalue (the Laplacian's units, like ``lambda_max``). Defaults follow the
    dissertation: ``γ = max g`` (:data:`SGW_GAMMA`, closed form) and ``lpfactor = 20`` (PyGSP's
    ``lmin = λmax / lpfactor``; PyGSP's γ, found numerically, differs from the closed form by 8e-15).
    """
    lam = _finite_positive(lambda_max, "lambda_max")
    lpfactor = _finite_positive(lpfactor, "lpfactor")
    x = np.asarray(x, dtype=np.float64)
    return float(gamma) * np.exp(-np.power(x / (0.6 * (lam / lpfactor)), 4))


def sgw_scales(lambda_max: float, n_scales: int = 4, lower: float = 2.0, upper: float = 40.0) -> np.ndarray:
    """The ``J = n_scales`` wavelet scales, descending: ``t_1 = upper/λmax`` … ``t_J = lower/λmax``.

    Log-spaced (``exp(linspace(log t_1, log t_J, J))``, as PyGSP's ``compute_log_scales``). The
    dissertation's choice is ``lower = 2``, ``upper = 40``; PyGSP's default is ``lower = 1``,
    ``upper = 2·lpfactor = 40``. Scales have the units of 1/λ.
    """
    lam = _finite_positive(lambda_max, "lambda_max")
    j = _int_param(n_scales, "n_scales", 1)
    lo = _finite_positive(lower, "lower")
    up = _finite_positive(upper, "upper")
    if lo > up:
        raise ParameterError(f"lower ({lower}) must not exceed upper ({upper})")
    return np.exp(np.linspace(np.log(up / lam), np.log(lo / lam), j))


class SpectralFilter:
    """A spectral filter: a callable of eigenvalue arrays returning gains, with a name.

    Parameters
    ----------
    func : callable
        ``func(lam)`` with ``lam`` a float64 array of eigenvalues (the Laplacian's units, ``λ ≥ 0``)
        returning real gains of the same shape (a scalar is broadcast). Plain Python functions are
        fine as long as they accept arrays (use numpy functions, or ``np.vectorize``).
    name : str, optional
        Defaults to the function's ``__name__``.
    kind : str
        ``"scaling"``, ``"wavelet"``, ``"heat"`` or ``"custom"`` (metadata for dictionaries).
    scale : float, optional
        The scale ``t`` of a wavelet or heat filter (metadata).
    """

    __slots__ = ("func", "name", "kind", "scale")

    def __init__(self, func: Callable[[np.ndarray], Any], name: str | None = None, *, kind: str = "custom",
                 scale: float | None = None):
        if isinstance(func, SpectralFilter):
            func = func.func
        if not callable(func):
            raise ParameterError(f"a spectral filter needs a callable of eigenvalues, got {func!r}")
        self.func = func
        self.name = str(name if name is not None else getattr(func, "__name__", "filter"))
        self.kind = str(kind)
        self.scale = None if scale is None else float(scale)

    def __call__(self, lam: Any) -> np.ndarray:
        lam = np.asarray(lam, dtype=np.float64)
        try:
            out = np.asarray(self.func(lam), dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"filter {self.name!r} failed on an array of eigenvalues: {exc}") from exc
        if out.shape != lam.shape:
            try:
                out = np.broadcast_to(out, lam.shape).copy()
            except ValueError:
                raise ParameterError(
                    f"filter {self.name!r} returned shape {out.shape} for eigenvalues of shape {lam.shape}; "
                    "it must be vectorized (same shape in, same shape out)"
                ) from None
        return out

    def __repr__(self) -> str:
        return f"SpectralFilter({self.name!r})"


def _as_filter(f: Any) -> SpectralFilter:
    return f if isinstance(f, SpectralFilter) else SpectralFilter(f)


def heat_kernel(t: float) -> SpectralFilter:
    """The heat kernel ``exp(−tλ)`` (``t`` in the units of 1/λ: area for the cotangent Laplacian).

    ``heat_kernel(t)`` applied to ``s`` solves the heat equation ``∂u/∂t = −L u`` (``L ≈ −Δ``) from
    ``u(0) = s`` to time ``t``; its diagonal is the heat kernel signature.
    """
    tt = _finite_positive(t, "t", allow_zero=True)

    def heat(lam: np.ndarray) -> np.ndarray:
        return np.exp(-tt * lam)

    return SpectralFilter(heat, name=f"heat(t={tt:g})", kind="heat", scale=tt)


def heat_filter_bank(times: Iterable[float]) -> "FilterBank":
    """One :func:`heat_kernel` per time."""
    return FilterBank([heat_kernel(t) for t in times], name="heat")


class FilterBank(Sequence):
    """An ordered list of :class:`SpectralFilter` applied together (they share the Chebyshev recurrence).

    ``FilterBank([f1, f2, ...])`` wraps plain callables. ``lambda_max`` records the λmax a bank was
    designed for (SGW banks); ``frame_bounds`` uses it by default.
    """

    def __init__(self, filters: Iterable[Any], *, name: str = "bank", lambda_max: float | None = None):
        if callable(filters):  # a single filter or function
            filters = [filters]
        self.filters: list[SpectralFilter] = [_as_filter(f) for f in filters]
        if not self.filters:
            raise ParameterError("a filter bank needs at least one filter")
        self.name = str(name)
        self.lambda_max = None if lambda_max is None else float(lambda_max)

    def __len__(self) -> int:
        return len(self.filters)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return FilterBank(self.filters[i], name=self.name, lambda_max=self.lambda_max)
        return self.filters[i]

    def __repr__(self) -> str:
        return f"FilterBank({self.name!r}, {[f.name for f in self.filters]})"

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.filters]

    @property
    def kinds(self) -> list[str]:
        return [f.kind for f in self.filters]

    @property
    def scales(self) -> np.ndarray:
        """``(J,)`` scale of each filter (``nan`` where none, e.g. the scaling filter)."""
        return np.array([np.nan if f.scale is None else f.scale for f in self.filters])

    def evaluate(self, lam: Any) -> np.ndarray:
        """Gains ``(J,) + lam.shape``."""
        lam = np.asarray(lam, dtype=np.float64)
        return np.stack([f(lam) for f in self.filters])

    def frame_function(self, lam: Any) -> np.ndarray:
        """``G(λ) = Σ_j f_j(λ)²`` (``h² + Σ_j g(t_j λ)²`` for an SGW bank)."""
        v = self.evaluate(lam)
        return np.einsum("j...,j...->...", v, v)

    def frame_bounds(self, lambda_max: float | None = None, *, eigenvalues: Any = None,
                     n_grid: int = 20001) -> tuple[float, float]:
        """Frame bounds ``(A, B)``: ``A‖f‖² ≤ Σ_j ‖f_j(L) f‖² ≤ B‖f‖²`` (M-norms).

        With ``eigenvalues`` (the spectrum, e.g. ``basis.values`` of a complete basis): the tight
        bounds ``min``/``max`` of ``G`` over those eigenvalues. Otherwise the bounds over the whole
        interval ``[0, lambda_max]`` (default the bank's design λmax), valid for any spectrum inside
        it: ``G`` on a uniform grid of ``n_grid`` points, each extremum refined by bounded scalar
        minimization between its grid neighbours.
        """
        if eigenvalues is not None:
            lam = np.maximum(np.asarray(eigenvalues, dtype=np.float64).ravel(), 0.0)
            if lam.size == 0 or not np.all(np.isfinite(lam)):
                raise ParameterError("eigenvalues must be a non-empty finite array")
            g = self.frame_function(lam)
            return float(g.min()), float(g.max())
        if lambda_max is None:
            lambda_max = self.lambda_max
        if lambda_max is None:
            raise ParameterError("frame_bounds needs lambda_max (or eigenvalues); this bank records none")
        hi = _finite_positive(lambda_max, "lambda_max")
        n_grid = _int_param(n_grid, "n_grid", 3)
        grid = np.linspace(0.0, hi, n_grid)
        g = self.frame_function(grid)
        from scipy.optimize import minimize_scalar

        def refine(i: int, sign: float) -> float:
            a, b = grid[max(i - 1, 0)], grid[min(i + 1, n_grid - 1)]
            res = minimize_scalar(lambda x: sign * float(self.frame_function(np.array([x]))[0]),
                                  bounds=(a, b), method="bounded", options={"xatol": 1e-12 * hi})
            return sign * float(res.fun)

        lo = min(float(g.min()), refine(int(np.argmin(g)), 1.0))
        up = max(float(g.max()), refine(int(np.argmax(g)), -1.0))
        return lo, up


def sgw_filter_bank(lambda_max: float, n_scales: int = 4, lower: float = 2.0, upper: float = 40.0, *,
                    lpfactor: float = 20.0, gamma: float = SGW_GAMMA, scales: Any = None) -> FilterBank:
    """The SGW bank ``[h, g(t_1·), …, g(t_J·)]`` for a spectrum in ``[0, lambda_max]``.

    ``h`` is :func:`scaling_kernel` (``gamma``, ``lpfactor``), ``t_j`` are :func:`sgw_scales`
    ``(lambda_max, n_scales, lower, upper)`` unless ``scales`` (descending, 1/λ units) is given.
    ``J + 1`` filters; ``bank.scales`` is ``[nan, t_1, …, t_J]``. See the module docstring for the
    PyGSP ``Abspline`` equivalent.
    """
    lam = _finite_positive(lambda_max, "lambda_max")
    if scales is None:
        t = sgw_scales(lam, n_scales, lower, upper)
    else:
        t = np.asarray(scales, dtype=np.float64).ravel()
        if t.size == 0 or not np.all(np.isfinite(t)) or np.any(t <= 0):
            raise ParameterError(f"scales must be positive finite numbers, got {scales!r}")
    gam = float(gamma)
    lpf = _finite_positive(lpfactor, "lpfactor")

    def scaling(x: np.ndarray) -> np.ndarray:
        return scaling_kernel(x, lam, gamma=gam, lpfactor=lpf)

    filters = [SpectralFilter(scaling, name="scaling", kind="scaling")]
    for tj in t:
        tj = float(tj)
        filters.append(SpectralFilter(lambda x, tj=tj: sgw_kernel(tj * x), name=f"wavelet(t={tj:.6g})",
                                      kind="wavelet", scale=tj))
    return FilterBank(filters, name="sgw", lambda_max=lam)


# ================================================================================================
# Chebyshev approximation of a kernel
# ================================================================================================
#
# A polynomial on [0, hi] is stored as its Chebyshev series p(λ) = Σ_k c_k T_k(2λ/hi − 1)
# (c_0 *not* doubled: PyGSP's c_0 is twice ours).


def _cheb_nodes(n: int, lo: float, hi: float) -> np.ndarray:
    """The ``n`` first-kind Chebyshev nodes of ``[lo, hi]`` (``x_i = cos(π(i+½)/n)``, descending)."""
    x = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    return 0.5 * (hi - lo) * (x + 1.0) + lo


def _eval_filter(f: SpectralFilter, lam: np.ndarray) -> np.ndarray:
    v = f(lam)
    if not np.all(np.isfinite(v)):
        bad = int(np.flatnonzero(~np.isfinite(v))[0])
        raise ParameterError(f"filter {f.name!r} is not finite at λ = {lam.ravel()[bad]!r}")
    return v


def chebyshev_coefficients(func: Any, order: int, lambda_max: float) -> np.ndarray:
    """Coefficients ``(order+1,)`` of the Chebyshev interpolant of ``func`` on ``[0, lambda_max]``.

    Interpolation at the ``order + 1`` first-kind Chebyshev nodes (as Hammond et al. and PyGSP's
    ``compute_cheby_coeff``; PyGSP's ``c_0`` is twice ours). ``p(λ) = Σ_k c_k T_k(2λ/λmax − 1)``.
    """
    f = _as_filter(func)
    m = _int_param(order, "order", 0)
    hi = _finite_positive(lambda_max, "lambda_max")
    n = m + 1
    vals = _eval_filter(f, _cheb_nodes(n, 0.0, hi))
    c = _fft.dct(vals, type=2) / n
    c[0] *= 0.5
    return c


def chebyshev_eval(coefficients: Any, lam: Any, lambda_max: float) -> np.ndarray:
    """Evaluate ``Σ_k c_k T_k(2λ/λmax − 1)`` at ``lam`` (Clenshaw)."""
    from numpy.polynomial import chebyshev as npcheb

    hi = _finite_positive(lambda_max, "lambda_max")
    lam = np.asarray(lam, dtype=np.float64)
    return npcheb.chebval(2.0 * lam / hi - 1.0, np.asarray(coefficients, dtype=np.float64))


@dataclass(frozen=True)
class ChebyshevFit:
    """A polynomial approximation of one kernel on ``[0, lambda_max]``.

    ``coefficients (order+1,)`` in the Chebyshev basis of ``[0, lambda_max]``; ``error`` the sampled
    relative sup-norm error ``max |p − f| / max |f|`` on ``[lower, lambda_max]`` (``max |f|`` over the
    whole interval); ``kernel_max`` that ``max |f|``; ``how`` ``"interpolation"`` or ``"least_squares"``.
    """

    coefficients: np.ndarray
    order: int
    error: float
    kernel_max: float
    lambda_max: float
    lower: float
    how: str


class _Checker:
    """Dense sampling of ``[0, hi]`` to measure sup-norm errors fast.

    For a polynomial of order ``m`` the samples are the ``Q = max(2¹², 16(m+1))`` (rounded up to a
    power of two) first-kind Chebyshev nodes, where ``p`` is one DCT-III, plus the interval's ends.
    """

    def __init__(self, hi: float):
        self.hi = hi
        self._nodes: dict[int, np.ndarray] = {}

    @staticmethod
    def size(m: int) -> int:
        q = max(_CHECK_MIN, 16 * (m + 1))
        return int(2 ** math.ceil(math.log2(q)))

    def nodes(self, q: int) -> np.ndarray:
        if q not in self._nodes:
            self._nodes[q] = _cheb_nodes(q, 0.0, self.hi)
        return self._nodes[q]

    @staticmethod
    def values(coeffs: np.ndarray, q: int) -> np.ndarray:
        """``p`` at the ``q`` check nodes (one DCT-III, exact up to rounding)."""
        a = np.zeros(q)
        m1 = min(coeffs.size, q)
        a[:m1] = coeffs[:m1]
        a[1:m1] *= 0.5
        return _fft.dct(a, type=3)


class _KernelFitter:
    """Fits one kernel on ``[lower, hi]`` and measures the error, for a given or automatic order."""

    def __init__(self, f: SpectralFilter, checker: _Checker, lower: float):
        self.f = f
        self.chk = checker
        self.hi = checker.hi
        self.lower = float(lower)
        self._fq: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        fe = _eval_filter(f, np.array([0.0, self.hi, self.lower]))
        self.f_ends = fe
        self._on(_CHECK_MIN)
        self.kernel_max = float(max(np.abs(self._fq[_CHECK_MIN][2]).max(), np.abs(fe[:2]).max()))

    def _on(self, q: int):
        """(f on the check nodes inside [lower, hi], mask) for ``q`` nodes."""
        if q not in self._fq:
            lam = self.chk.nodes(q)
            fv = _eval_filter(self.f, lam)
            mask = lam >= self.lower
            self._fq[q] = (fv[mask], mask, fv)
        fc, mask, _ = self._fq[q]
        return fc, mask

    def error(self, c: np.ndarray) -> float:
        q = self.chk.size(c.size - 1)
        fc, mask = self._on(q)
        p = self.chk.values(c, q)[mask]
        err = float(np.abs(p - fc).max()) if p.size else 0.0
        # ends of the fitted interval: λ = hi (x = 1), and λ = 0 (x = −1) or λ = lower
        err = max(err, abs(float(c.sum()) - self.f_ends[1]))
        if self.lower <= 0.0:
            alt = np.ones(c.size)
            alt[1::2] = -1.0
            err = max(err, abs(float(alt @ c) - self.f_ends[0]))
        else:
            err = max(err, abs(float(chebyshev_eval(c, self.lower, self.hi)) - self.f_ends[2]))
        return err

    def interpolation(self, m: int) -> np.ndarray:
        return chebyshev_coefficients(self.f, m, self.hi)

    def least_squares(self, m: int) -> np.ndarray:
        from numpy.polynomial import chebyshev as npcheb

        lo, hi = self.lower, self.hi
        l1 = _cheb_nodes(m + 1 + max(8, m // 2), lo, hi)
        l2 = _cheb_nodes(max(4, m // 2), 0.0, lo)
        lam = np.concatenate([l1, l2])
        w = np.concatenate([np.ones(l1.size), np.full(l2.size, _LS_PENALTY)])
        V = npcheb.chebvander(2.0 * lam / hi - 1.0, m) * w[:, None]
        rhs = _eval_filter(self.f, lam) * w
        sol = _lstsq(V, rhs, lapack_driver="gelsy", check_finite=False)[0]
        return np.asarray(sol, dtype=np.float64)

    def fit(self, m: int) -> tuple[np.ndarray, float, str]:
        """Best of the candidate fits of order ``m``: (coefficients, absolute error, how)."""
        c = self.interpolation(m)
        best = (c, self.error(c), "interpolation")
        if self.lower > 0.0 and m <= LS_MAX_ORDER and m >= 1:
            c2 = self.least_squares(m)
            e2 = self.error(c2)
            if e2 < best[1]:
                best = (c2, e2, "least_squares")
        return best

    def result(self, c: np.ndarray, err: float, how: str) -> ChebyshevFit:
        rel = err / self.kernel_max if self.kernel_max > 0 else 0.0
        return ChebyshevFit(c, c.size - 1, rel, self.kernel_max, self.hi, self.lower, how)

    def auto(self, tol: float, max_order: int) -> ChebyshevFit:
        if self.kernel_max == 0.0:
            return ChebyshevFit(np.zeros(1), 0, 0.0, 0.0, self.hi, self.lower, "interpolation")
        target = tol * self.kernel_max
        # nothing to approximate on the fitted interval (e.g. a low-pass entirely inside the low band)
        fc = self._on(_CHECK_MIN)[0]
        if self.lower > 0 and max(np.abs(fc).max(initial=0.0), abs(self.f_ends[1]), abs(self.f_ends[2])) <= target:
            return self.result(np.zeros(1), max(np.abs(fc).max(initial=0.0), abs(self.f_ends[1]),
                                                abs(self.f_ends[2])), "interpolation")
        tried: dict[int, tuple[np.ndarray, float, str]] = {}

        def at(m: int) -> tuple[np.ndarray, float, str]:
            if m not in tried:
                tried[m] = self.fit(m)
            return tried[m]

        lo_fail, m = -1, 0
        while True:
            c, e, how = at(m)
            if e <= target:
                break
            lo_fail = m
            if m >= max_order:
                return self.result(c, e, how)  # the cap: report what was reached
            m = min(max_order, max(2 * m, 4))
        hi_ok = m
        while hi_ok - lo_fail > 1:
            mid = (lo_fail + hi_ok) // 2
            if at(mid)[1] <= target:
                hi_ok = mid
            else:
                lo_fail = mid
        return self.result(*at(hi_ok))


def chebyshev_fit(func: Any, lambda_max: float, *, tol: float = DEFAULT_TOL, order: int | None = None,
                  max_order: int = DEFAULT_MAX_ORDER, lower: float = 0.0) -> ChebyshevFit:
    """Polynomial approximation of ``func`` on ``[0, lambda_max]``, accurate on ``[lower, lambda_max]``.

    ``order`` given: the Chebyshev interpolant of that order (and, when ``lower > 0`` and
    ``order ≤ LS_MAX_ORDER``, a weighted least-squares fit on ``[lower, λmax]`` kept bounded below
    ``lower`` if that is more accurate there). ``order=None``: an order (up to ``max_order``)
    whose sampled relative sup-norm error is ≤ ``tol``, found by exponential search then bisection
    (the error is nearly but not strictly monotone in the order, so it is the smallest up to a few
    units); at the cap, the fit of order ``max_order`` with its error.
    """
    f = _as_filter(func)
    hi = _finite_positive(lambda_max, "lambda_max")
    tol = _check_tol(tol)
    max_order = _int_param(max_order, "max_order", 1)
    lower = _finite_positive(lower, "lower", allow_zero=True)
    if lower >= hi:
        raise ParameterError(f"lower ({lower}) must be below lambda_max ({hi})")
    if order is not None:
        order = _int_param(order, "order", 0)
    fitter = _KernelFitter(f, _Checker(hi), lower)
    if order is not None:
        if lower == 0.0:
            c = fitter.interpolation(order)
            return fitter.result(c, fitter.error(c), "interpolation")
        return fitter.result(*fitter.fit(order))
    return fitter.auto(tol, max_order)


def _check_tol(tol: Any) -> float:
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, numbers.Real) or not math.isfinite(float(tol)) \
            or float(tol) <= 0:
        raise ParameterError(f"tol must be a positive finite number, got {tol!r}")
    return float(tol)


# ================================================================================================
# the Chebyshev recurrence on L = M⁻¹ W (matrix-free)
# ================================================================================================


_GEMM_OK: bool | None = None
_BLAS_CONTROLLER: Any = None


def _single_thread_blas():
    """A context limiting BLAS to one thread (threadpoolctl, if installed).

    The products of the recurrence are small or skinny and memory-bound; on a loaded 2-core machine
    multithreaded OpenBLAS made the block GEMM 30× slower (15 ms instead of 0.5 ms for 6×32 @ 32×8709).
    """
    global _BLAS_CONTROLLER
    import contextlib

    if _BLAS_CONTROLLER is None:
        try:
            from threadpoolctl import ThreadpoolController

            _BLAS_CONTROLLER = ThreadpoolController()
        except Exception:  # pragma: no cover - threadpoolctl absent
            _BLAS_CONTROLLER = False
    if _BLAS_CONTROLLER is False:  # pragma: no cover
        return contextlib.nullcontext()
    return _BLAS_CONTROLLER.limit(limits=1, user_api="blas")


def _gemm_accumulate(out: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    """``out += a @ b`` in place (BLAS dgemm with beta = 1 on the transposed, Fortran-ordered views)."""
    global _GEMM_OK
    if _GEMM_OK is None:
        t = np.zeros((2, 3))
        r = _blas.dgemm(1.0, np.ones((2, 3)).T, np.ones((2, 2)).T, beta=1.0, c=t.T, overwrite_c=True)
        _GEMM_OK = bool(np.shares_memory(r, t) and np.all(t == 2.0))
    if _GEMM_OK and out.flags.c_contiguous and a.flags.c_contiguous and b.flags.c_contiguous:
        r = _blas.dgemm(1.0, b.T, a.T, beta=1.0, c=out.T, overwrite_c=True)
        if np.shares_memory(r, out):
            return
        out[...] = r.T  # pragma: no cover - BLAS wrapper copied after all
        return
    out += a @ b


class _Recurrence:
    """``T_k(X) V`` for ``X = (2/hi) M⁻¹W − I`` (spectrum of L in [0, hi] ↦ [−1, 1]).

    Keeps ``S2 = 2X`` as one CSR matrix (rows of W scaled by 1/mass, diagonal shifted), so each
    step ``T_{k+1} = S2 T_k − T_{k−1}`` is one in-place sparse product with the ``(n, w)`` block.
    """

    def __init__(self, W: sp.csr_matrix, mass: np.ndarray, hi: float):
        n = W.shape[0]
        self.n = n
        self.hi = float(hi)
        S2 = sp.csr_matrix(sp.diags(4.0 / (self.hi * mass)) @ W) - 2.0 * sp.identity(n, format="csr")
        S2 = sp.csr_matrix(S2)
        S2.sum_duplicates()
        S2.sort_indices()
        self.S2 = S2
        idx = np.int64 if max(S2.nnz, n) >= 2**31 - 1 else np.int32
        self._indptr = S2.indptr.astype(idx, copy=False)
        self._indices = S2.indices.astype(idx, copy=False)
        self._data = np.ascontiguousarray(S2.data, dtype=np.float64)

    def _acc(self, x: np.ndarray, y: np.ndarray, w: int) -> None:
        """``y += S2 x`` for C-ordered ``(n, w)`` buffers given flat."""
        if _csr_matvecs is not None:
            _csr_matvecs(self.n, self.n, w, self._indptr, self._indices, self._data, x, y)
        else:  # pragma: no cover
            y += (self.S2 @ x.reshape(self.n, w)).ravel()

    def _step(self, k: int, t1: np.ndarray, t2: np.ndarray | None, out: np.ndarray, w: int) -> None:
        """``out = T_k`` from ``t1 = T_{k−1}``, ``t2 = T_{k−2}``."""
        if k == 1:
            out.fill(0.0)
            self._acc(t1, out, w)
            out *= 0.5
        else:
            np.negative(t2, out=out)
            self._acc(t1, out, w)

    def analysis(self, coeffs: np.ndarray, V: np.ndarray) -> np.ndarray:
        """``Σ_k coeffs[j, k] T_k(X) V`` for every row ``j``: ``(J, n, w)`` from ``V (n, w)``.

        The recurrence vectors are kept in blocks of ``B`` and combined by one GEMM per block.
        """
        with _single_thread_blas():
            return self._analysis(coeffs, V)

    def _analysis(self, coeffs: np.ndarray, V: np.ndarray) -> np.ndarray:
        J, m1 = coeffs.shape
        n, w = V.shape
        size = n * w
        out = np.zeros((J, size))
        if m1 == 0 or size == 0:
            return out.reshape(J, n, w)
        coeffs = np.ascontiguousarray(coeffs, dtype=np.float64)
        B = int(max(2, min(_BLOCK_MAX, m1, _BLOCK_BYTES // max(8 * size, 1))))
        buf = np.empty((B, size))
        carry = np.empty((2, size)) if m1 > B else None
        t1 = t2 = None
        fill = k0 = 0
        for k in range(m1):
            slot = buf[fill]
            if k == 0:
                slot[:] = V.ravel()
            else:
                self._step(k, t1, t2, slot, w)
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

    def synthesis(self, coeffs: np.ndarray, C: np.ndarray) -> np.ndarray:
        """``Σ_j Σ_k coeffs[j, k] T_k(X) C[j]``: ``(n, c)`` from ``C (J, n, c)``.

        One recurrence on the wide block ``[C_1 … C_J]`` of shape ``(n, J·c)``.
        """
        with _single_thread_blas():
            return self._synthesis(coeffs, C)

    def _synthesis(self, coeffs: np.ndarray, C: np.ndarray) -> np.ndarray:
        J, m1 = coeffs.shape
        _, n, c = C.shape
        out = np.zeros((n, c))
        if m1 == 0 or n * c == 0:
            return out
        w = J * c
        V = np.ascontiguousarray(C.transpose(1, 0, 2)).reshape(n * w)
        bufs = [V, np.empty(n * w), np.empty(n * w)]
        use_gemm = c <= 8
        if use_gemm:
            eye = np.eye(c)
            K = np.ascontiguousarray(np.einsum("jk,ab->kjab", coeffs, eye).reshape(m1, w, c))
        t1 = t2 = None
        for k in range(m1):
            cur = bufs[k % 3]  # T_k overwrites T_{k−3}
            if k > 0:
                self._step(k, t1, t2, cur, w)
            t2, t1 = t1, cur
            col = coeffs[:, k]
            if not np.any(col):
                continue
            T = cur.reshape(n, w)
            if use_gemm:
                _gemm_accumulate(out, T, K[k])
            else:
                T3 = T.reshape(n, J, c)
                for j in range(J):
                    if col[j] != 0.0:
                        out += col[j] * T3[:, j, :]
        return out


# ================================================================================================
# plans: what is exact (a band of eigenvectors) and what is polynomial
# ================================================================================================


class _Band:
    """A set of M-orthonormal eigenvectors treated exactly (dense ``(n, k)`` or sparse indicators)."""

    def __init__(self, vectors: Any, values: np.ndarray, mass: np.ndarray, kind: str):
        self.vectors = vectors
        self.values = np.maximum(np.asarray(values, dtype=np.float64), 0.0)
        self.mass = mass
        self.kind = kind
        self.k = int(self.values.shape[0])

    def analyze(self, X: np.ndarray) -> np.ndarray:
        """``Φᵀ M X``: ``(k, w)``."""
        MX = X * self.mass[:, None]
        if sp.issparse(self.vectors):
            return np.asarray(self.vectors.T @ MX)
        return self.vectors.T @ MX

    def expand(self, Z: np.ndarray) -> np.ndarray:
        """``Φ Z``: ``(n, w)``."""
        return np.asarray(self.vectors @ Z)


def _null_space_band(W: sp.csr_matrix, mass: np.ndarray) -> _Band:
    """The exact null space of W: one M-normalized indicator per connected component."""
    from scipy.sparse.csgraph import connected_components

    A = sp.csr_matrix(W, copy=True)
    A.setdiag(0.0)
    A.eliminate_zeros()
    ncomp, labels = connected_components(A, directed=False)
    n = W.shape[0]
    comp_mass = np.bincount(labels, weights=mass, minlength=ncomp)
    data = 1.0 / np.sqrt(comp_mass[labels])
    V = sp.csr_matrix((data, (np.arange(n), labels)), shape=(n, ncomp))
    return _Band(V, np.zeros(ncomp), mass, "null_space")


def _m_norms(X: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """M-norm of each column of ``X (n, c)``: ``(c,)``."""
    return np.sqrt(np.einsum("ic,ic,i->c", X, X, mass))


class _Plan:
    """How a bank is applied: a band treated exactly, plus (Chebyshev) polynomials on the rest."""

    def __init__(self, bank: FilterBank, n: int, mass: np.ndarray, method: str, band: _Band | None,
                 recurrence: _Recurrence | None, fits: list[ChebyshevFit] | None, complete: bool):
        self.bank = bank
        self.n = n
        self.mass = mass
        self.method = method
        self.band = band
        self.rec = recurrence
        self.fits = fits
        self.complete = complete
        J = len(bank)
        if band is not None and band.k:
            self.gains = np.stack([_eval_filter(f, band.values) for f in bank.filters])  # (J, k)
        else:
            self.gains = np.zeros((J, 0))
        if fits is not None:
            self.set_fits(fits)
        else:
            self.coeffs = None
            self.orders = np.zeros(J, dtype=np.int64)
            self.kernel_errors = np.zeros(J)
            self.kernel_max = np.zeros(J)
        self._gram_coeffs: np.ndarray | None = None
        self.fitters: list[_KernelFitter] | None = None
        self.max_order = 0
        self.fit_seconds = 0.0

    def set_fits(self, fits: list[ChebyshevFit]) -> None:
        J = len(self.bank)
        self.fits = fits
        m1 = max(f.coefficients.size for f in fits)
        self.coeffs = np.zeros((J, m1))
        for j, f in enumerate(fits):
            self.coeffs[j, :f.coefficients.size] = f.coefficients
        self.orders = np.array([f.order for f in fits], dtype=np.int64)
        self.kernel_errors = np.array([f.error for f in fits])
        self.kernel_max = np.array([f.kernel_max for f in fits])
        self._gram_coeffs = None

    @property
    def band_size(self) -> int:
        return 0 if self.band is None else self.band.k

    # --- operators --------------------------------------------------------------------------

    def analysis(self, X: np.ndarray) -> tuple[np.ndarray, dict]:
        """``(J, n, c)`` filtered signals and the norms needed for the error report."""
        J = len(self.bank)
        n, c = X.shape
        R = X
        low = None
        if self.band is not None and self.band.k:
            Z = self.band.analyze(X)  # (k, c)
            GZ = (self.gains[:, :, None] * Z[None, :, :]).transpose(1, 0, 2).reshape(self.band.k, J * c)
            low = self.band.expand(GZ).reshape(n, J, c).transpose(1, 0, 2)
            R = X - self.band.expand(Z)
        if self.rec is not None:
            out = self.rec.analysis(self.coeffs, np.ascontiguousarray(R))
            if low is not None:
                out += low
        else:
            out = np.ascontiguousarray(low) if low is not None else np.zeros((J, n, c))
        stats = {"s": _m_norms(X, self.mass), "r": _m_norms(R, self.mass) if R is not X else None}
        return out, stats

    def project_out(self, Y: np.ndarray) -> np.ndarray:
        """``P⊥ Y = Y − Φ Φᵀ M Y`` (identity without a band)."""
        if self.band is None or not self.band.k:
            return Y
        return Y - self.band.expand(self.band.analyze(Y))

    def synthesis(self, C: np.ndarray) -> np.ndarray:
        """The M-adjoint of :meth:`analysis`: ``Σ_j A_jᵀ C_j`` for ``C (J, n, c)`` → ``(n, c)``."""
        J, n, c = C.shape
        y = np.zeros((n, c))
        if self.rec is not None:
            y = self.project_out(self.rec.synthesis(self.coeffs, C))
        if self.band is not None and self.band.k:
            Z = self.band.analyze(np.ascontiguousarray(C.transpose(1, 0, 2)).reshape(n, J * c))
            Z = Z.reshape(self.band.k, J, c)
            y = y + self.band.expand(np.einsum("jk,kjc->kc", self.gains, Z))
        return y

    def gram_coefficients(self) -> np.ndarray:
        """Chebyshev coefficients of ``q = Σ_j p_j²`` (degree ``2m``), exactly (DCT at 2m+2 nodes)."""
        if self._gram_coeffs is None:
            m1 = self.coeffs.shape[1]
            N = 2 * m1
            a = np.zeros((len(self.bank), N))
            a[:, :m1] = self.coeffs
            a[:, 1:] *= 0.5
            vals = _fft.dct(a, type=3, axis=1)  # p_j at N first-kind nodes
            q = _fft.dct((vals * vals).sum(axis=0), type=2) / N
            q[0] *= 0.5
            self._gram_coeffs = q[: 2 * m1 - 1].reshape(1, -1)
        return self._gram_coeffs

    def gram(self, X: np.ndarray) -> np.ndarray:
        """``W*W X ≈ Φ G(Λ) Φᵀ M X + P⊥ q(L) P⊥ X`` (``G = Σ f_j²``, ``q = Σ p_j²``)."""
        y = np.zeros_like(X)
        if self.rec is not None:
            R = self.project_out(X)
            y = self.project_out(self.rec.analysis(self.gram_coefficients(), np.ascontiguousarray(R))[0])
        if self.band is not None and self.band.k:
            G = (self.gains ** 2).sum(axis=0)
            y = y + self.band.expand(G[:, None] * self.band.analyze(X))
        return y


def _validate_signals(signals: Any, n: int) -> tuple[np.ndarray, bool]:
    try:
        X = np.asarray(signals, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"signals must be a numeric array of shape (n,) or (n, c), got {type(signals).__name__}: {exc}") from exc
    if X.ndim not in (1, 2):
        raise ParameterError(f"signals must have shape (n,) or (n, c), got an array of shape {X.shape}")
    if X.shape[0] != n:
        raise ParameterError(f"signals have {X.shape[0]} rows but the operator has n = {n} vertices; "
                             "one row per vertex")
    if not np.all(np.isfinite(X)):
        bad = np.argwhere(~np.isfinite(X))[0]
        raise ParameterError(f"signals contain a non-finite value (NaN or inf) at index {tuple(int(i) for i in bad)}")
    one_d = X.ndim == 1
    return np.ascontiguousarray(X.reshape(n, -1)), one_d


def _as_bank(bank: Any) -> FilterBank:
    if isinstance(bank, FilterBank):
        return bank
    if isinstance(bank, SpectralFilter) or callable(bank):
        return FilterBank([bank], name=getattr(bank, "name", "filter"))
    if isinstance(bank, Iterable):
        return FilterBank(list(bank))
    raise ParameterError(f"bank must be a FilterBank, a SpectralFilter, a callable or a list of them, got {bank!r}")


def _matrices(shape, stiffness, mass, laplacian):
    """(W csr, mass) from a shape or explicit matrices, or (None, None)."""
    if stiffness is not None:
        if not (sp.issparse(stiffness) or (isinstance(stiffness, np.ndarray) and stiffness.ndim == 2)):
            raise ParameterError(f"stiffness must be a scipy sparse (n, n) matrix, got {type(stiffness).__name__}")
        W = sp.csr_matrix(stiffness, dtype=np.float64)
        n = W.shape[0]
        if W.shape != (n, n) or n == 0:
            raise ParameterError(f"stiffness must be a non-empty square matrix, got shape {W.shape}")
        if not np.all(np.isfinite(W.data)):
            raise ParameterError("stiffness has a non-finite entry")
        mass = np.ones(n) if mass is None else np.asarray(mass, dtype=np.float64)
        if mass.shape != (n,):
            raise ParameterError(f"mass must be the (n,) = ({n},) diagonal of M, got shape {mass.shape}")
        if not np.all(np.isfinite(mass)) or np.any(mass <= 0):
            raise ParameterError("mass must be finite and strictly positive")
        return W, mass
    if shape is not None:
        mats = shape.laplacian(laplacian)
        return sp.csr_matrix(mats.stiffness, dtype=np.float64), np.asarray(mats.mass, dtype=np.float64)
    if mass is not None:
        raise ParameterError("mass was given without stiffness; pass both (or a shape)")
    return None, None


def _resolve_lambda_max(lambda_max, shape, W, mass, laplacian, margin) -> float:
    if lambda_max is not None:
        return _finite_positive(lambda_max, "lambda_max")
    margin = float(margin)
    if not math.isfinite(margin) or margin < 1.0:
        raise ParameterError(f"margin must be a finite factor ≥ 1, got {margin!r}")
    if shape is not None and W is None:
        lam = shape.lambda_max(laplacian)
    elif W is not None:
        if shape is not None:
            lam = shape.lambda_max(laplacian)
        else:
            from .eigen import lambda_max as _lmax

            lam = _lmax(W, mass)
    else:
        raise ParameterError("the Chebyshev method needs the Laplacian: pass shape= or stiffness= (and mass=)")
    lam = float(lam)
    return lam * margin if lam > 0 else 1.0


def _get_basis(basis, shape, W, mass, k, laplacian):
    if basis is not None:
        return basis
    if shape is not None:
        return shape.eigenbasis(k, laplacian)
    from .eigen import compute_eigenbasis

    return compute_eigenbasis(W, mass, k)


def _build_plan(bank: FilterBank, n: int, *, shape, W, mass, basis, method: str, order, tol, lambda_max,
                laplacian, margin, low_band, max_order, null_space, k) -> tuple[_Plan, float | None]:
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if order is not None:
        order = _int_param(order, "order", 0)
    tol = _check_tol(tol)
    max_order = _int_param(max_order, "max_order", 1)
    if low_band is not None:
        low_band = _int_param(low_band, "low_band", 1)
        if low_band > n:
            raise ParameterError(f"low_band = {low_band} exceeds the number of vertices n = {n}")
    if k is not None:
        k = _int_param(k, "k", 1)
        if k > n:
            raise ParameterError(f"k = {k} exceeds the number of vertices n = {n}")
    if basis is not None and np.asarray(basis.vectors).shape[0] != n:
        raise ParameterError(f"the basis has {np.asarray(basis.vectors).shape[0]} rows but the signals need n = {n}")
    have_op = W is not None

    if method == "auto":
        complete = basis is not None and basis.values.shape[0] == n
        if complete and order is None and low_band is None:
            method = "exact"
        elif have_op:
            method = "chebyshev"
            if basis is not None and low_band is None:
                low_band = int(basis.values.shape[0])
        elif basis is not None:
            method = "exact"
        else:
            raise ParameterError("apply_filters needs an operator: pass shape=, stiffness= (and mass=) or basis=")

    if method == "exact":
        if basis is None:
            if not have_op:
                raise ParameterError("method='exact' needs an eigenbasis: pass basis= or a shape (and k=)")
            if k is None:
                if n > EXACT_MAX_N:
                    raise ParameterError(
                        f"method='exact' on {n} vertices needs an eigenbasis: pass basis=, or k= (the number of "
                        f"eigenpairs to compute; exact only in their span), or use method='chebyshev' "
                        f"(no eigendecomposition); the full basis is computed automatically only up to n = {EXACT_MAX_N}"
                    )
                k = n
            basis = _get_basis(None, shape, W, mass, k, laplacian)
        elif k is not None and k > basis.values.shape[0]:
            raise ParameterError(
                f"k = {k} but the basis given has only {basis.values.shape[0]} eigenpairs; pass a larger basis "
                "or use method='chebyshev'"
            )
        nk = int(basis.values.shape[0]) if k is None else k
        vecs = np.asarray(basis.vectors)[:, :nk]
        band = _Band(vecs, np.asarray(basis.values)[:nk], np.asarray(basis.mass, dtype=np.float64), "basis")
        return _Plan(bank, n, band.mass, "exact", band, None, None, nk == n), None

    # --- chebyshev --------------------------------------------------------------------------
    if not have_op:
        raise ParameterError("method='chebyshev' needs the Laplacian: pass shape= or stiffness= (and mass=)")
    hi = _resolve_lambda_max(lambda_max, shape, W, mass, laplacian, margin)
    band = None
    lower = 0.0
    if low_band is not None:
        if basis is None or basis.values.shape[0] < low_band:
            if shape is None and basis is not None:
                raise ParameterError(
                    f"low_band = {low_band} but the basis given has only {basis.values.shape[0]} eigenpairs")
            basis = _get_basis(None, shape, W, mass, low_band, laplacian)
        vals = np.asarray(basis.values)[:low_band]
        band = _Band(np.asarray(basis.vectors)[:, :low_band], vals, mass, "basis")
        lower = float(max(vals[-1], 0.0))
        if lower >= hi:
            raise ParameterError(f"the low band reaches λ = {lower:.6g} ≥ lambda_max = {hi:.6g}; "
                                 "use method='exact' or a smaller low_band")
    elif null_space:
        band = _null_space_band(W, mass)
    start = time.perf_counter()
    checker = _Checker(hi)
    with _single_thread_blas():
        fitters = [_KernelFitter(f, checker, lower) for f in bank.filters]
        fits = [_fit_one(ft, order, tol, max_order) for ft in fitters]
    rec = _Recurrence(W, mass, hi)
    plan = _Plan(bank, n, mass, "chebyshev", band, rec, fits, False)
    plan.fitters = fitters
    plan.max_order = max_order
    plan.fit_seconds = time.perf_counter() - start
    return plan, hi


def _fit_one(fitter: _KernelFitter, order: int | None, tol: float, max_order: int) -> ChebyshevFit:
    if order is not None:
        if fitter.lower == 0.0:
            c = fitter.interpolation(order)
            return fitter.result(c, fitter.error(c), "interpolation")
        return fitter.result(*fitter.fit(order))
    return fitter.auto(tol, max_order)


# ================================================================================================
# results and the public calls
# ================================================================================================


@dataclass
class FilterResult:
    """Signals filtered by a bank.

    Attributes
    ----------
    values : ndarray, (J, n, c) or (J, n) for 1-D input
        ``values[j] ≈ f_j(L) s``.
    method : str
        ``"exact"`` or ``"chebyshev"``.
    orders : ndarray (J,) int
        Polynomial order per filter (0 for exact).
    errors : ndarray (J,)
        Achieved relative accuracy per filter (module docstring, "Reported errors"): Chebyshev, the
        sampled relative sup-norm error of the polynomial on the interval it acts on (an a-priori
        bound); exact, 0 for a complete basis, else the fraction of the signal outside the basis.
    bounds : ndarray (J,)
        A-posteriori bound on ``‖values[j] − f_j(L)s‖_M / ‖f_j(L)s‖_M`` (max over channels).
    lambda_max : float or None
        Upper end of the Chebyshev interval (λmax with its margin), None for exact.
    low_band : int
        Number of eigenvectors treated exactly (the basis size for exact; for Chebyshev the
        low band, or the number of null-space vectors, one per component).
    bank : FilterBank
    seconds : float
        Wall time of the polynomial fits and the filtering (recurrence, band), excluding the λmax
        and eigenbasis computations.
    """

    values: np.ndarray
    method: str
    orders: np.ndarray
    errors: np.ndarray
    bounds: np.ndarray
    lambda_max: float | None
    low_band: int
    bank: FilterBank
    seconds: float = 0.0
    one_d: bool = False
    _plan: Any = field(default=None, repr=False, compare=False)

    @property
    def names(self) -> list[str]:
        return self.bank.names

    def __repr__(self) -> str:
        return (f"FilterResult(method={self.method!r}, values{tuple(self.values.shape)}, orders={self.orders.tolist()}, "
                f"errors=[{', '.join(f'{e:.2g}' for e in self.errors)}], low_band={self.low_band})")


def _report(plan: _Plan, values: np.ndarray, stats: dict) -> tuple[np.ndarray, np.ndarray]:
    J = len(plan.bank)
    s = stats["s"]
    r = stats["r"] if stats["r"] is not None else s
    with np.errstate(divide="ignore", invalid="ignore"):
        if plan.method == "exact":
            if plan.complete:
                return np.zeros(J), np.zeros(J)
            frac = np.where(s > 0, r / np.where(s > 0, s, 1.0), 0.0)
            return np.full(J, float(frac.max(initial=0.0))), np.full(J, np.nan)
        errors = plan.kernel_errors.copy()
        bounds = np.zeros(J)
        for j in range(J):
            eabs = plan.kernel_errors[j] * plan.kernel_max[j] * r  # (c,)
            ynorm = _m_norms(values[j], plan.mass)
            den = ynorm - eabs
            b = np.where(eabs == 0, 0.0, np.where(den > 0, eabs / np.where(den > 0, den, 1.0), np.inf))
            bounds[j] = float(b.max(initial=0.0))
    return errors, bounds


def apply_filters(bank: Any, signals: Any, *, shape=None, stiffness=None, mass=None, basis=None,
                  method: str = "auto", order: int | None = None, tol: float = DEFAULT_TOL,
                  lambda_max: float | None = None, laplacian: Any = "cotangent", margin: float = DEFAULT_MARGIN,
                  low_band: int | None = None, max_order: int = DEFAULT_MAX_ORDER, null_space: bool = True,
                  k: int | None = None) -> FilterResult:
    """Apply every filter of ``bank`` to ``signals``: ``values[j] = f_j(L) s``, ``L = M⁻¹W``.

    Parameters
    ----------
    bank : FilterBank, SpectralFilter, callable or list of them
        Kernels of ``λ`` (the Laplacian's units).
    signals : array (n,) or (n, c)
        One row per vertex; finite.
    shape : Shape, optional
        Gives ``W``, ``M`` (``shape.laplacian(laplacian)``), λmax (``shape.lambda_max``) and bases.
    stiffness, mass : sparse (n, n) and (n,), optional
        The Laplacian explicitly (``mass`` defaults to ones, the graph Laplacian's M = I).
    basis : Eigenbasis, optional
        ``.values (k,)``, ``.vectors (n, k)`` M-orthonormal, ``.mass (n,)``; used by ``exact`` and,
        with ``chebyshev``, as the low band.
    method : ``"auto"``, ``"exact"`` or ``"chebyshev"``
        ``auto``: exact with a complete basis (``k = n``) and no ``order``/``low_band``; otherwise
        Chebyshev when the Laplacian is available (a partial basis then becomes the low band);
        otherwise exact through the basis. ``exact`` without a basis computes the full basis for
        ``n ≤ EXACT_MAX_N`` (or ``k`` eigenpairs when ``k`` is given) and refuses larger meshes.
    order : int, optional
        Chebyshev order of every filter; ``None`` chooses it per filter to reach ``tol``.
    tol : float
        Target relative sup-norm error of each polynomial (default 1e-6), ``> 0``.
    lambda_max : float, optional
        Upper end of the Chebyshev interval, used as given (must bound the spectrum); default the
        Lanczos λmax times ``margin`` (1.01).
    laplacian : str or Laplacian
        The operator when a shape is given (default ``"cotangent"``).
    low_band : int, optional
        Treat the first ``low_band`` eigenpairs exactly (from ``basis`` or ``shape.eigenbasis``; they
        must be the *first* ones); the polynomial acts on ``s − Φ_k Φ_kᵀ M s`` and is fitted on
        ``[λ_{k−1}, λmax]`` only (by weighted least squares up to order :data:`LS_MAX_ORDER`, kept
        bounded below ``λ_{k−1}``, where only the basis' round-off leaves signal).
    max_order : int
        Cap of the automatic order (default :data:`DEFAULT_MAX_ORDER`); at the cap the achieved error
        is reported, without a warning.
    null_space : bool
        Chebyshev without a low band: treat the null space (constants on each connected component)
        exactly (default True; ``False`` gives PyGSP's plain polynomial filtering).
    k : int, optional
        ``exact`` only: the number of eigenpairs to use or compute.
    Returns
    -------
    FilterResult
        ``values (J, n, c)`` (``(J, n)`` for 1-D input), ``orders``, ``errors``, ``bounds``, ...
    """
    bank = _as_bank(bank)
    W, mass_v = _matrices(shape, stiffness, mass, laplacian)
    if W is not None:
        n = W.shape[0]
    elif basis is not None:
        n = int(np.asarray(basis.vectors).shape[0])
        mass_v = np.asarray(basis.mass, dtype=np.float64)
    else:
        raise ParameterError("apply_filters needs an operator: pass shape=, stiffness= (and mass=) or basis=")
    X, one_d = _validate_signals(signals, n)
    plan, hi = _build_plan(bank, n, shape=shape, W=W, mass=mass_v, basis=basis, method=method, order=order,
                           tol=tol, lambda_max=lambda_max, laplacian=laplacian, margin=margin,
                           low_band=low_band, max_order=max_order, null_space=null_space, k=k)
    return _run(plan, X, one_d, hi)


def _run(plan: _Plan, X: np.ndarray, one_d: bool, hi: float | None) -> FilterResult:
    start = time.perf_counter()
    values, stats = plan.analysis(X)
    seconds = time.perf_counter() - start + plan.fit_seconds
    errors, bounds = _report(plan, values, stats)
    if one_d:
        values = values[:, :, 0]
    return FilterResult(values=values, method=plan.method, orders=plan.orders.copy(), errors=errors, bounds=bounds,
                        lambda_max=hi, low_band=plan.band_size if plan.band is not None else 0, bank=plan.bank,
                        seconds=seconds, one_d=one_d, _plan=plan)


def _sgw_bank_for(bank, lam, n_scales, lower, upper):
    return bank if bank is not None else sgw_filter_bank(lam, n_scales, lower, upper)


def sgwt_analysis(signals: Any, *, shape=None, stiffness=None, mass=None, basis=None, bank: Any = None,
                  n_scales: int = 4, lower: float = 2.0, upper: float = 40.0, lambda_max: float | None = None,
                  laplacian: Any = "cotangent", margin: float = DEFAULT_MARGIN, **kwargs) -> FilterResult:
    """The spectral graph wavelet transform ``c = W s``: ``[h(L)s, g(t_1 L)s, …, g(t_J L)s]``.

    ``bank`` defaults to :func:`sgw_filter_bank` ``(λmax, n_scales, lower, upper)`` designed for the
    same λmax as the Chebyshev interval (given, else Lanczos × ``margin``; for exact through a complete
    basis without a Laplacian, its largest eigenvalue × ``margin``). Other keywords as
    :func:`apply_filters`. ``values`` is ``(J+1, n, c)``.
    """
    W, mass_v = _matrices(shape, stiffness, mass, laplacian)
    if bank is None:
        if lambda_max is not None:
            lam = _finite_positive(lambda_max, "lambda_max")
        elif W is not None:
            lam = _resolve_lambda_max(None, shape, W, mass_v, laplacian, margin)
        elif basis is not None and basis.values.shape[0] == np.asarray(basis.vectors).shape[0]:
            lam = float(np.max(basis.values)) * float(margin)
        else:
            raise ParameterError("sgwt_analysis needs lambda_max, a Laplacian (shape=/stiffness=) or a complete basis")
        lambda_max = lam
        bank = sgw_filter_bank(lam, n_scales, lower, upper)
    return apply_filters(bank, signals, shape=shape, stiffness=W if W is not None and shape is None else None,
                         mass=mass_v if W is not None and shape is None else None, basis=basis,
                         lambda_max=lambda_max, laplacian=laplacian, margin=margin, **kwargs)


def _plan_for_coeffs(coeffs: Any, bank, kwargs, like: "FilterResult | None" = None
                     ) -> tuple[_Plan, np.ndarray, bool, float | None]:
    """The plan of a FilterResult, or a new one for raw coefficients ``(J, n)``/``(J, n, c)``."""
    if like is not None:
        if not isinstance(like, FilterResult):
            raise ParameterError(f"like must be a FilterResult, got {type(like).__name__}")
        if kwargs or bank is not None:
            raise ParameterError("with like=, the operator and bank of that result are reused; pass no other keywords")
        plan = like._plan
        C = np.asarray(coeffs.values if isinstance(coeffs, FilterResult) else coeffs, dtype=np.float64)
        one_d = C.ndim == 2
        if C.ndim == 2:
            C = C[:, :, None]
        if C.ndim != 3 or C.shape[:2] != (len(plan.bank), plan.n):
            raise ParameterError(f"coefficients must have shape (J, n) or (J, n, c) = ({len(plan.bank)}, {plan.n}, ...), "
                                 f"got {np.shape(coeffs)}")
        if not np.all(np.isfinite(C)):
            raise ParameterError("coefficients contain NaN or inf")
        return plan, C, one_d, like.lambda_max
    if isinstance(coeffs, FilterResult):
        plan = coeffs._plan
        C = np.asarray(coeffs.values, dtype=np.float64)
        if coeffs.one_d:
            C = C[:, :, None]
        if bank is not None and _as_bank(bank) is not plan.bank:
            raise ParameterError("coeffs is a FilterResult of another bank; pass its values instead to use a new bank")
        if any(v is not None for v in (kwargs.get("shape"), kwargs.get("stiffness"), kwargs.get("basis"))):
            raise ParameterError("coeffs is a FilterResult: its operator is reused; do not pass shape/stiffness/basis")
        return plan, C, coeffs.one_d, coeffs.lambda_max
    if bank is None:
        raise ParameterError("raw coefficients need the bank they were computed with (bank=)")
    bank = _as_bank(bank)
    C = np.asarray(coeffs, dtype=np.float64)
    if C.ndim not in (2, 3) or C.shape[0] != len(bank):
        raise ParameterError(f"coefficients must have shape (J, n) or (J, n, c) with J = {len(bank)}, got {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ParameterError("coefficients contain NaN or inf")
    one_d = C.ndim == 2
    if one_d:
        C = C[:, :, None]
    shape, stiffness, mass, basis = (kwargs.pop(x, None) for x in ("shape", "stiffness", "mass", "basis"))
    laplacian = kwargs.pop("laplacian", "cotangent")
    W, mass_v = _matrices(shape, stiffness, mass, laplacian)
    n = W.shape[0] if W is not None else (np.asarray(basis.vectors).shape[0] if basis is not None else None)
    if n is None:
        raise ParameterError("pass shape=, stiffness= (and mass=) or basis=")
    if mass_v is None:
        mass_v = np.asarray(basis.mass, dtype=np.float64)
    if C.shape[1] != n:
        raise ParameterError(f"coefficients have {C.shape[1]} rows but the operator has n = {n} vertices")
    params = dict(method="auto", order=None, tol=DEFAULT_TOL, lambda_max=None, margin=DEFAULT_MARGIN,
                  low_band=None, max_order=DEFAULT_MAX_ORDER, null_space=True, k=None)
    unknown = set(kwargs) - set(params)
    if unknown:
        raise ParameterError(f"unknown keyword(s) {sorted(unknown)}")
    params.update(kwargs)
    plan, hi = _build_plan(bank, n, shape=shape, W=W, mass=mass_v, basis=basis, laplacian=laplacian, **params)
    return plan, C, one_d, hi


def sgwt_synthesis(coeffs: Any, *, bank: Any = None, like: "FilterResult | None" = None, **kwargs) -> np.ndarray:
    """The adjoint ``W* c = Σ_j f_j(L) c_j`` (M inner product), ``(n,)`` or ``(n, c)``.

    ``coeffs`` is the :class:`FilterResult` of an analysis (its operator and polynomials are reused,
    so this is the exact adjoint of that analysis), or an array ``(J, n[, c])`` with either
    ``like=`` an analysis result (reuse its operator: e.g. synthesize sparse coefficients) or
    ``bank=`` and the operator keywords of :func:`apply_filters`. ``f_j(L)`` is M-self-adjoint, so no
    transpose appears; with an exactly treated band the adjoint is ``Σ_j [Φ f_j(Λ) ΦᵀM + P⊥ p_j(L)] c_j``.
    """
    plan, C, one_d, _ = _plan_for_coeffs(coeffs, bank, dict(kwargs), like)
    y = plan.synthesis(C)
    return y[:, 0] if one_d else y


def sgwt_inverse(coeffs: Any, *, bank: Any = None, like: "FilterResult | None" = None, tol: float = 1e-10,
                 maxiter: int | None = None, solver: str = "auto", filter_tol: float = DEFAULT_TOL,
                 return_info: bool = False, **kwargs):
    """Inverse SGWT: the least-squares ``f`` with ``(W*W) f = W* c``, ``(n,)`` or ``(n, c)``.

    ``W*W = G(L)`` with ``G = Σ_j f_j²`` (Chebyshev: ``Σ_j p_j²``, the square of the analysis
    polynomials, so a Chebyshev analysis is inverted exactly). ``solver``: ``"cg"`` (conjugate
    gradients in the M inner product, matrix-free, per channel, to relative residual ``tol``,
    ``maxiter`` default 1000), ``"direct"`` (the closed form ``Φ G(Λ)⁻¹ Φᵀ M W*c`` through the basis;
    exact method only) or ``"auto"`` (direct for exact, cg otherwise). ``coeffs`` as in
    :func:`sgwt_synthesis`; ``filter_tol`` is the polynomial accuracy when a new plan is built.
    ``return_info=True`` returns ``(f, info)`` with the iterations and final relative residuals.
    Raises :class:`~specframe.errors.ComputationError` if CG does not converge.
    """
    tol = _check_tol(tol)
    if solver not in ("auto", "cg", "direct"):
        raise ParameterError(f"unknown solver {solver!r}; choose 'auto', 'cg' or 'direct'")
    kw = dict(kwargs)
    if not isinstance(coeffs, FilterResult) and like is None:
        kw.setdefault("tol", filter_tol)
    plan, C, one_d, _ = _plan_for_coeffs(coeffs, bank, kw, like)
    b = plan.synthesis(C)
    if solver == "auto":
        solver = "direct" if plan.method == "exact" else "cg"
    info: dict[str, Any] = {"solver": solver}
    if solver == "direct":
        if plan.method != "exact":
            raise ParameterError("solver='direct' needs the exact method (an eigenbasis); use solver='cg'")
        G = (plan.gains ** 2).sum(axis=0)
        Ginv = np.where(G > 0, 1.0 / np.where(G > 0, G, 1.0), 0.0)
        x = plan.band.expand(Ginv[:, None] * plan.band.analyze(b))
        info.update(iterations=0, residual=np.zeros(b.shape[1]))
    else:
        maxiter = 1000 if maxiter is None else _int_param(maxiter, "maxiter", 1)
        x, its, res = _cg(plan.gram, b, plan.mass, tol, maxiter)
        info.update(iterations=its, residual=res)
        if np.any(res > tol):
            raise ComputationError(
                f"conjugate gradients did not reach tol={tol:g} in {maxiter} iterations (relative residual "
                f"{float(res.max()):.3g}); the frame may be badly conditioned (see FilterBank.frame_bounds)"
            )
    x = x[:, 0] if one_d else x
    return (x, info) if return_info else x


def _cg(apply: Callable[[np.ndarray], np.ndarray], b: np.ndarray, mass: np.ndarray, tol: float,
        maxiter: int) -> tuple[np.ndarray, int, np.ndarray]:
    """CG for an M-self-adjoint positive operator, in the M inner product, one system per column."""
    x = np.zeros_like(b)
    r = b.copy()
    p = r.copy()
    bnorm = _m_norms(b, mass)
    scale = np.where(bnorm > 0, bnorm, 1.0)
    rr = np.einsum("ic,ic,i->c", r, r, mass)
    active = bnorm > 0
    its = 0
    res = np.sqrt(rr) / scale
    while its < maxiter and np.any(active & (res > tol)):
        Ap = apply(p)
        pAp = np.einsum("ic,ic,i->c", p, Ap, mass)
        ok = active & (pAp > 0) & (res > tol)
        alpha = np.where(ok, rr / np.where(pAp > 0, pAp, 1.0), 0.0)
        x += alpha * p
        r -= alpha * Ap
        rr_new = np.einsum("ic,ic,i->c", r, r, mass)
        beta = np.where(ok, rr_new / np.where(rr > 0, rr, 1.0), 0.0)
        p = r + beta * p
        rr = np.where(ok, rr_new, rr)
        res = np.sqrt(rr) / scale
        its += 1
        if not np.any(ok):
            break
    return x, its, np.where(active, res, 0.0)
