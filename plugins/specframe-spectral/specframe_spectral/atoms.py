"""The atoms of the spectral dictionaries as linear operators (never materialized unless asked).

Conventions (shared by every class here)
----------------------------------------
* ``A`` is ``(n, m)``; its columns are the atoms. ``A @ X`` and ``A.T @ R`` are the plain
  (Euclidean) products, whatever the inner product: a solver correlates a residual ``R`` with the
  atoms as ``A.T @ (w * R)`` with ``w = A.inner_product`` (or 1 when it is ``None``).
* ``inner_product`` is the Laplacian's mass ``M`` — ``None`` when ``M = I`` (the graph Laplacian) —
  and every atom has **unit norm in it**: ``‖a‖²_M = aᵀ M a = 1`` (an atom that vanishes identically
  stays a zero column; :attr:`FilterBankAtoms.zero_atoms` counts them).
* A filter-bank block holds ``F`` filters × ``n`` centres; atom ``f·n + i`` is filter ``f`` centred
  at vertex ``i``: the column ``K_f e_i / ν_{f,i}`` of the symmetric kernel
  ``K_f = Φ G_f(Λ) Φᵀ = G_f(L) M⁻¹`` (``L = M⁻¹W``, ``Φ`` M-orthonormal), with
  ``ν_{f,i} = ‖K_f e_i‖_M``; its value at vertex ``j`` is ``Σ_k G_f(λ_k) φ_k(i) φ_k(j) / ν_{f,i}``
  (Hammond et al.'s ``ψ_{t,i}`` with the M-orthonormal eigenvectors).
* The kernels are applied by the core's fixed filter banks (:mod:`specframe.spectral.filters.banks`, also
  exported by :mod:`specframe.spectral.filters`): ``K_f R = A_f (M⁻¹R)`` with ``A_f`` the bank's
  ``forward``, and ``Σ_f K_f U_f = adjoint(M⁻¹U)`` its M-adjoint, which is exactly the transpose
  of the former, so ``A`` and ``A.T`` are adjoint to rounding.
* ``correlation_dtype`` (the dictionaries' ``dtype`` parameter): the precision of ``A.T @ R``
  (float32 halves its cost with the same atom choices in greedy pursuits; the result is returned
  as float64). ``A @ x`` and ``atoms(idx)`` are always computed in float64, and the operator's
  ``dtype`` (:class:`scipy.sparse.linalg.LinearOperator`) is float64.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from specframe.plugin.interfaces import Atoms

if TYPE_CHECKING:  # the core's engine, imported by the dictionaries when they build
    from specframe.spectral.filters import ChebyshevFilterBank, EigenFilterBank

#: An atom whose norm is below this fraction of the largest atom norm of its block counts as zero.
ZERO_NORM_RTOL = 1e-12
#: Columns computed at once by ``atoms(idx)`` / ``dense()``.
_CHUNK = 512


def _readonly(a: np.ndarray) -> np.ndarray:
    v = np.asarray(a).view()
    v.flags.writeable = False
    return v


def _weight(mass: np.ndarray) -> np.ndarray | None:
    """The declared inner product: ``None`` for ``M = I``, else the mass."""
    mass = np.asarray(mass, dtype=np.float64)
    return None if bool(np.all(mass == 1.0)) else _readonly(mass.copy())


def _band_norms_sq(band: "EigenFilterBank") -> np.ndarray:
    """``Σ_κ G_f(λ_κ)² φ_κ(i)²``: the squared M-norms of ``Φ G_f Φᵀ e_i``, ``(F, n)``."""
    return band.gains ** 2 @ (np.asarray(band.vectors) ** 2).T


class FilterBankAtoms(Atoms):
    """``F`` filters × ``n`` centres of a core filter bank (see the module docstring).

    Attributes
    ----------
    norms : ndarray (F, n)
        ``ν_{f,i}`` (the M-norm of the unnormalized atom), read-only.
    method : str
        How the kernels are applied (``"exact"`` or ``"chebyshev"``).
    norm_method : str
        How the norms were computed.
    zero_atoms : int
        Number of atoms that vanish identically (zero columns).
    filter_bank : specframe.spectral.filters.EigenFilterBank or ChebyshevFilterBank
        The core operator that applies the kernels.
    """

    method = "exact"

    def __init__(self, bank: "EigenFilterBank | ChebyshevFilterBank", norms_sq: np.ndarray,
                 metadata: Mapping[str, np.ndarray], *, dtype=np.float64, norm_method: str = "spectral"):
        n, n_filters = bank.n, len(bank.bank)
        super().__init__((n, n * n_filters), metadata, _weight(bank.mass))
        self.n, self.n_filters = int(n), int(n_filters)
        norms = np.sqrt(np.maximum(np.asarray(norms_sq, dtype=np.float64), 0.0)).reshape(n_filters, n)
        tiny = ZERO_NORM_RTOL * (float(norms.max()) if norms.size else 0.0)
        alive = norms > tiny
        self.norms = _readonly(norms)
        self._inv = np.where(alive, 1.0 / np.where(alive, norms, 1.0), 0.0)
        self.zero_atoms = int((~alive).sum())
        self.mass = _readonly(np.asarray(bank.mass, dtype=np.float64))
        self.correlation_dtype = np.dtype(dtype)
        self.norm_method = norm_method
        self.unit_norm = norm_method in ("spectral", "chebyshev-exact")  # sketched norms are not exact
        self.filter_bank = bank

    # --- the kernels ---------------------------------------------------------------------------

    def _bank(self, R: np.ndarray, dtype, filters=None) -> np.ndarray:
        """``K_f R`` for every filter (or those in ``filters``): ``(n, c)`` → ``(F, n, c)``."""
        return self.filter_bank.forward(R / self.mass[:, None], dtype=dtype, filters=filters)

    def _combine(self, U: np.ndarray) -> np.ndarray:
        """``Σ_f K_f U_f``: ``(F, n, c)`` → ``(n, c)``."""
        return self.filter_bank.adjoint(U / self.mass[None, :, None])

    # --- Atoms ---------------------------------------------------------------------------------

    def _matmat(self, x: np.ndarray) -> np.ndarray:
        U = np.asarray(x, dtype=np.float64).reshape(self.n_filters, self.n, -1) * self._inv[:, :, None]
        return np.asarray(self._combine(U), dtype=np.float64)

    def _rmatmat(self, r: np.ndarray) -> np.ndarray:
        Y = self._bank(np.asarray(r, dtype=np.float64), self.correlation_dtype)
        Y = np.asarray(Y, dtype=np.float64) * self._inv[:, :, None]
        return Y.reshape(self.n_filters * self.n, -1)

    def _columns(self, idx: np.ndarray) -> np.ndarray:
        out = np.empty((self.n, len(idx)))
        filt, centre = np.divmod(idx, self.n)
        for s in range(0, len(idx), _CHUNK):
            sl = slice(s, s + _CHUNK)
            out[:, sl] = self._raw_columns(filt[sl], centre[sl]) * self._inv[filt[sl], centre[sl]]
        return out

    def _raw_columns(self, filt: np.ndarray, centre: np.ndarray) -> np.ndarray:
        """Unnormalized atoms ``K_f e_i`` for the pairs ``(filt, centre)``: ``(n, len)``."""
        centres, where = np.unique(centre, return_inverse=True)
        filters, row = np.unique(filt, return_inverse=True)
        E = np.zeros((self.n, len(centres)))
        E[centres, np.arange(len(centres))] = 1.0
        Y = np.asarray(self._bank(E, np.float64, filters), dtype=np.float64)  # (F', n, u)
        return Y[row, :, where].T


class SpectralFilterAtoms(FilterBankAtoms):
    """A filter bank applied through an eigenbasis: ``K_f = Φ diag(G[:, f]) Φᵀ``.

    With all ``n`` eigenpairs these are the exact atoms; with the first ``k < n`` they are the
    band-limited atoms ``Σ_{κ<k} G_f(λ_κ) φ_κ(i) φ_κ`` (normalized the same way). Costs: ``A.T @ R``
    and ``A @ X`` ``O(n k F c)``; norms ``ν²_{f,i} = Σ_κ G_f(λ_κ)² φ_κ(i)²`` (exact, computed once).

    Parameters
    ----------
    bank : specframe.spectral.filters.EigenFilterBank
        The filters through ``k`` M-orthonormal eigenpairs.

    Attributes (besides those of :class:`FilterBankAtoms`): ``vectors (n, k)``, ``gains (k, F)``
    ``= G_f(λ_κ)``.
    """

    method = "exact"

    def __init__(self, bank: "EigenFilterBank", metadata: Mapping[str, np.ndarray], *, dtype=np.float64):
        super().__init__(bank, _band_norms_sq(bank), metadata, dtype=dtype, norm_method="spectral")
        self.vectors = _readonly(bank.vectors)
        self.gains = _readonly(bank.gains.T)

    def _raw_columns(self, filt: np.ndarray, centre: np.ndarray) -> np.ndarray:
        return self.vectors @ (self.gains[:, filt] * self.vectors[centre, :].T)


class ChebyshevFilterAtoms(FilterBankAtoms):
    """A filter bank applied by Chebyshev polynomials of ``L = M⁻¹W``, optionally deflated.

    ``K_f = Φ_K diag(G_K[:, f]) Φ_Kᵀ + P⊥ p_f(L) P⊥ M⁻¹`` (``P⊥ = I − Φ_KΦ_KᵀM``): the first ``K``
    eigenpairs (``K`` may be 0) exactly, the rest of the spectrum, ``[λ_{K−1}, b]``, by the
    polynomial ``p_f`` of a :class:`specframe.spectral.filters.ChebyshevFilterBank`. Both terms are symmetric,
    so ``A`` and ``A.T`` are exact adjoints of each other. Costs per product: ``p_max`` sparse
    products with a block of ``c`` vectors plus ``O(n (K + p_max) F c)``.

    The norms are ``ν²_{f,i} = Σ_{κ<K} G_f(λ_κ)² φ_κ(i)² + ‖p_f(L) P⊥ M⁻¹ e_i‖²_M``; the second term
    is computed exactly (filtering all unit vectors, in blocks) or, for large n, estimated by a
    Gaussian sketch (see :func:`chebyshev_tail_norms`), as ``norm_method`` says.

    Attributes (besides those of :class:`FilterBankAtoms`)
    ------------------------------------------------------
    orders, errors : ndarray (F,)
        Polynomial order of each filter and its sampled sup error on ``[a, b]`` relative to the
        kernel's maximum on ``[0, b]`` (``γ = max g`` for every SGW kernel).
    interval : (float, float)
        ``[a, b]``.
    deflation, deflation_gains : ndarray (n, K) and (K, F), or None
        The deflated eigenvectors and ``G_f(λ_κ)``.
    norm_rel_std : float
        Relative standard deviation of each norm ``ν`` from the estimator (0 when exact).
    """

    method = "chebyshev"

    def __init__(self, bank: "ChebyshevFilterBank", metadata: Mapping[str, np.ndarray], *, dtype=np.float64,
                 norm_probes: int | None = None, seed: int = 0):
        norms_sq, rel_std = chebyshev_tail_norms(bank, probes=norm_probes, seed=seed)
        band = bank.band
        if band is not None:
            norms_sq = norms_sq + _band_norms_sq(band)
        how = "exact" if norm_probes is None else f"sketch({norm_probes} probes)"
        super().__init__(bank, norms_sq, metadata, dtype=dtype, norm_method=f"chebyshev-{how}")
        self.deflation = None if band is None else _readonly(np.asarray(band.vectors))
        self.deflation_gains = None if band is None else _readonly(band.gains.T)
        self.orders = _readonly(bank.orders.copy())
        self.errors = _readonly(bank.errors.copy())
        self.interval = bank.interval
        self.norm_rel_std = rel_std


def chebyshev_tail_norms(bank: "ChebyshevFilterBank", *, probes: int | None, seed: int = 0,
                         block: int = 64) -> tuple[np.ndarray, float]:
    """``‖p_f(L) P⊥ M⁻¹ e_i‖²_M`` for all filters and vertices (the polynomial part): ``(F, n)``.

    ``probes=None``: exact, by filtering the unit vectors in blocks of ``block`` (cost ``p_max · nnz(W)
    · n``). ``probes=S``: the unbiased Gaussian sketch ``(1/S) Σ_s (p_f(L) P⊥ M^{−1/2} z_s)_i²`` with
    ``z_s ~ N(0, I)`` (a fixed seed, so deterministic): each entry is ``ν²`` times a ``χ²_S / S``
    variable, so the relative standard deviation of ``ν`` is about ``1/√(2S)`` whatever the kernel
    (cost ``p_max · nnz(W) · S``). Returns the squared norms and that relative deviation (0 if exact).
    """
    mass = bank.mass
    n = mass.shape[0]
    out = np.zeros((len(bank.bank), n))

    def tail(R: np.ndarray) -> np.ndarray:
        return bank.forward(R / mass[:, None], band=False)

    if probes is None:
        for s in range(0, n, block):
            cols = np.arange(s, min(n, s + block))
            E = np.zeros((n, len(cols)))
            E[cols, np.arange(len(cols))] = 1.0
            Y = tail(E)  # (F, n, b)
            out[:, cols] = np.einsum("j,fjb->fb", mass, Y * Y)
        return out, 0.0
    rng = np.random.default_rng(seed)
    root = np.sqrt(mass)
    done = 0
    while done < probes:
        b = min(block, probes - done)
        Z = rng.standard_normal((n, b)) * root[:, None]
        Y = tail(Z)
        out += np.einsum("fjb->fj", Y * Y)
        done += b
    return out / probes, float(np.sqrt(1.0 / (2.0 * probes)))


class EigenvectorAtoms(Atoms):
    """The manifold harmonic basis: the first ``k`` eigenvectors as atoms (unit M-norm already).

    ``A @ x = Φ x``, ``A.T @ r = Φᵀ r`` (``O(n k c)``); ``atoms(idx)`` slices ``Φ``.

    Attributes
    ----------
    eigenvalues : ndarray (k,)
    """

    def __init__(self, vectors: np.ndarray, eigenvalues: np.ndarray, metadata: Mapping[str, np.ndarray],
                 mass: np.ndarray, *, dtype=np.float64):
        vectors = np.asarray(vectors, dtype=np.float64)
        super().__init__(vectors.shape, metadata, _weight(mass))
        self.vectors = _readonly(vectors)
        self.eigenvalues = _readonly(np.asarray(eigenvalues, dtype=np.float64))
        self.unit_norm = True  # M-orthonormal eigenvectors
        self.correlation_dtype = np.dtype(dtype)
        self._low = vectors.astype(self.correlation_dtype) if self.correlation_dtype != np.float64 else self.vectors

    def _matmat(self, x: np.ndarray) -> np.ndarray:
        return self.vectors @ np.asarray(x, dtype=np.float64)

    def _rmatmat(self, r: np.ndarray) -> np.ndarray:
        return np.asarray(self._low.T @ r.astype(self._low.dtype, copy=False), dtype=np.float64)

    def _columns(self, idx: np.ndarray) -> np.ndarray:
        return np.array(self.vectors[:, idx])


class StackedAtoms(Atoms):
    """The union of several atom operators on the same vertices: ``[A_1 A_2 …]``.

    ``metadata`` concatenates the parts' metadata (every part must have the same keys); the parts
    must declare the same inner product. ``parts`` and ``offsets`` give access to the blocks.
    """

    def __init__(self, parts: Sequence[Atoms]):
        parts = list(parts)
        if not parts:
            raise ValueError("StackedAtoms needs at least one part")
        n = parts[0].shape[0]
        keys = list(parts[0].metadata)
        w0 = parts[0].inner_product
        for p in parts[1:]:
            if p.shape[0] != n:
                raise ValueError(f"parts have different numbers of rows: {p.shape[0]} and {n}")
            if list(p.metadata) != keys:
                raise ValueError(f"parts have different metadata keys: {list(p.metadata)} and {keys}")
            w = p.inner_product
            if (w is None) != (w0 is None) or (w is not None and not np.array_equal(w, w0)):
                raise ValueError("parts declare different inner products")
        sizes = [p.shape[1] for p in parts]
        self.parts = parts
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        metadata = {k: np.concatenate([np.asarray(p.metadata[k]) for p in parts]) for k in keys}
        super().__init__((n, int(self.offsets[-1])), metadata, w0)
        self.unit_norm = all(p.unit_norm for p in parts)

    def _matmat(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros((self.shape[0], x.shape[1]))
        for p, lo, hi in zip(self.parts, self.offsets[:-1], self.offsets[1:]):
            out += p @ x[lo:hi]
        return out

    def _rmatmat(self, r: np.ndarray) -> np.ndarray:
        return np.concatenate([p.T @ r for p in self.parts], axis=0)

    def _columns(self, idx: np.ndarray) -> np.ndarray:
        out = np.empty((self.shape[0], len(idx)))
        part = np.searchsorted(self.offsets, idx, side="right") - 1
        for j, p in enumerate(self.parts):
            sel = np.flatnonzero(part == j)
            if sel.size:
                out[:, sel] = p.atoms(idx[sel] - self.offsets[j])
        return out


class SharedBasisAtoms(StackedAtoms):
    """SGW atoms through an eigenbasis stacked with MHB atoms from the *same* eigenbasis.

    The same operator as ``StackedAtoms([sgw, mhb])``, but ``A.T @ R`` computes the spectral
    coefficients ``Z = Φᵀ R`` once: the MHB correlations are ``Z[:k]`` and the wavelet correlations
    ``Φ G_f(Λ) Z / ν`` (one product with ``Φ`` saved per call, a third of the cost of a greedy
    pursuit step on SGW+MHB). Built by :class:`~specframe_spectral.dictionaries.SGWMHB` when its SGW
    part is exact and its MHB vectors are the first columns of that basis.
    """

    def __init__(self, sgw: SpectralFilterAtoms, mhb: EigenvectorAtoms):
        super().__init__([sgw, mhb])
        k = mhb.shape[1]
        bank = sgw.filter_bank
        if k > bank.k or sgw.correlation_dtype != mhb.correlation_dtype or not np.array_equal(mhb.vectors, bank.vectors[:, :k]):
            raise ValueError("SharedBasisAtoms needs MHB vectors that are the first columns of the SGW eigenbasis")
        self.k = int(k)

    def _rmatmat(self, r: np.ndarray) -> np.ndarray:
        sgw = self.parts[0]
        bank = sgw.filter_bank
        Z = bank.analyze(np.asarray(r, dtype=np.float64) / sgw.mass[:, None], sgw.correlation_dtype)  # Φᵀ r
        Y = np.asarray(bank.spread(Z, dtype=sgw.correlation_dtype), dtype=np.float64) * sgw._inv[:, :, None]
        return np.concatenate([Y.reshape(sgw.n_filters * sgw.n, -1), np.asarray(Z[:self.k], dtype=np.float64)])
