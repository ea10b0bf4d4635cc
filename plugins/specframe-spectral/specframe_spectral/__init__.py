"""specframe-spectral: the ``mhb``, ``sgw`` and ``sgw_mhb`` dictionaries.

* ``mhb`` (:class:`MHB`): the first ``k`` eigenvectors of a Laplacian (the manifold harmonic basis).
* ``sgw`` (:class:`SGW`): spectral graph wavelets (Hammond et al.) — ``J`` scales × ``n`` centres —
  plus the ``n`` scaling functions.
* ``sgw_mhb`` (:class:`SGWMHB`): their union, SGW atoms first, then MHB atoms.

``registry.create("dictionary", "sgw", n_scales=4).build(shape)`` returns the atoms as a linear
operator ``A (n, m)`` (:mod:`specframe_spectral.atoms`): ``A @ x``, ``A.T @ R``, ``A.atoms(idx)``
without forming the matrix (through the eigenbasis factorization or Chebyshev polynomials);
``A.dense(max_bytes)`` only under a memory bound.

Conventions
-----------
* **Inner product.** Every atom has unit norm in the Laplacian's mass inner product
  ``⟨u, v⟩_M = uᵀ M v``, and ``A.inner_product`` declares it: the mass vector, or ``None`` when
  ``M = I`` (the graph Laplacian, the default). ``A.T @ R`` is the plain Euclidean transpose; a solver
  correlates as ``A.T @ (w * R)`` with ``w = A.inner_product`` (1 when ``None``).
* **Atoms.** ``ψ_{f,i} = K_f e_i / ‖K_f e_i‖_M`` with ``K_f = Φ G_f(Λ) Φᵀ`` (``Φ`` M-orthonormal):
  ``ψ_{f,i}(j) ∝ Σ_k G_f(λ_k) φ_k(i) φ_k(j)``, ``G_f = h`` (scaling) or ``g(t_j ·)`` (wavelet of scale
  ``t_j``). MHB atoms are the eigenvectors ``φ_κ`` themselves (unit M-norm already).
* **Order.** SGW: scaling atoms (centres ``0..n−1``), then wavelets of scale index 0 (coarsest,
  ``t = upper/λmax``), 1, …, J−1 (finest, ``t = lower/λmax``), each over centres ``0..n−1``.
  SGW+MHB: the SGW atoms, then the ``k`` MHB atoms.
* **Metadata** (length ``m`` each): ``kind`` (str: ``"scaling"``, ``"wavelet"``, ``"mhb"``),
  ``scale`` (scale index, −1 if not a wavelet), ``centre`` (vertex, −1 for MHB), ``index`` (eigen
  index for MHB, −1 otherwise).
* **Connectivity tag.** ``connectivity_only`` is True exactly when the Laplacian's ``uses_geometry``
  tag is False. Tags are class-level in specframe, so the *class* tag states the default
  configuration (``laplacian="graph"``: True) while an *instance's* ``get_tags()`` and its
  ``rebuildable_from_connectivity`` property state the truth for its own Laplacian (e.g. False for
  ``SGW(laplacian="cotangent")``). Codecs should ask the instance.
* **Norms.** Exact mode: ``‖K_f e_i‖²_M = Σ_k G_f(λ_k)² φ_k(i)²`` from the eigenbasis (exact).
  Chebyshev mode: the deflated part exactly plus the polynomial part exactly (filtering every unit
  vector) up to ``EXACT_NORMS_MAX_N`` = 2048 vertices, by an unbiased Gaussian sketch of
  ``NORM_PROBES`` = 256 probes above (relative standard deviation of each norm ≈ 1/√(2·256) ≈ 4.4 %;
  the operator stays exactly linear and self-consistent, only "unit" is approximate).
"""

from __future__ import annotations

from .atoms import ChebyshevFilterAtoms, EigenvectorAtoms, FilterBankAtoms, SpectralFilterAtoms, StackedAtoms
from .dictionaries import KIND_MHB, KIND_SCALING, KIND_WAVELET, MHB, SGW, SGWMHB

__version__ = "0.1.0"

__all__ = [
    "MHB",
    "SGW",
    "SGWMHB",
    "FilterBankAtoms",
    "SpectralFilterAtoms",
    "ChebyshevFilterAtoms",
    "EigenvectorAtoms",
    "StackedAtoms",
    "KIND_SCALING",
    "KIND_WAVELET",
    "KIND_MHB",
    "__version__",
]
