"""The functional map fit (Ovsjanikov et al. 2012; Nogneng & Ovsjanikov 2017) on specframe's eigenbases.

Conventions. ``C (k_a, k_b)`` is the map of a vertex map ``T: A → B`` on functions: it takes the spectral
coefficients (``f̂ = Φᵀ M f``) of a function on B to those of its pull-back ``f ∘ T`` on A, so that
``C = Φ_a⁺ Π Φ_b`` for the ``n_a × n_b`` vertex-map matrix ``Π``. The first column is fixed to
``(±√(area_a / area_b), 0, …)``: constants go to constants.

The energy, minimised over the other columns, is the standard one (the terms and their normalization are
those of pyFM's ``FunctionalMapping.fit``, the peer of the tests):

* descriptor preservation ``½ ‖C D̂_b − D̂_a‖²`` (``D̂``: the descriptors' coefficients on the first ``k``
  eigenfunctions);
* Laplacian commutativity ``½ Σ C_ij² R_ij`` with the resolvent mask ``R`` of Ren et al. 2019
  (``|(λ^γ − i)⁻¹ − (μ^γ − i)⁻¹|²`` on spectra divided by their common maximum, ``γ = ½``);
* descriptor commutativity ``½ Σ_d ‖C O_b,d − O_a,d C‖²`` with ``O_d = Φᵀ M diag(d) Φ``;
* optionally orientation ``½ Σ_d ‖C G_b,d − G_a,d C‖²`` (Ren et al. 2018) with ``G_d = Φᵀ M G(d) Φ``,
  ``(G(d) g)(v)`` the area average over the faces around ``v`` of ``⟨n × ∇d, ∇g⟩``;

each term divided by its canonical scale (the expected value of the term, see :func:`_scales`) and
weighted by ``w / Σ w``. Every term is a quadratic form in ``C``, so the minimiser is one linear solve of
``k (k − 1)`` unknowns instead of an iterative descent.

The descriptors are the wave kernel signatures (Aubry et al. 2011) with the energies, width and scaling
of pyFM's ``auto_WKS``, on all vertices, plus — for landmark pairs — the landmark wave kernel of each
landmark (``Σ_l c_e(λ_l) φ_l(p) φ_l(x)``); each column ``L²(M)``-normalized. A landmark kernel is a finite
expansion in the basis, so its coefficients, its norm and its operators ``O``, ``G`` are closed forms over
the triple products ``∫ φ_i φ_j φ_l`` — nothing of size ``n × (landmarks × energies)`` is formed.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

#: Eigenvalues at most this fraction of the largest used are the null space (the WKS ignores them).
ZERO_RTOL = 1e-8
#: Rows of the basis processed at once when triple products are accumulated (bounds memory, ~30 MB).
CHUNK_ROWS = 4096


class Spectrum:
    """The part of a shape's eigenbasis a fit uses: ``values (k,)``, ``vectors (n, k)``, ``mass (n,)`` of the
    unit-area shape, its vertices ``(n, 3)`` and faces ``(f, 3)`` (for the orientation term)."""

    def __init__(self, values, vectors, mass, vertices, faces):
        self.values = np.asarray(values, dtype=np.float64)
        self.vectors = np.asarray(vectors, dtype=np.float64)
        self.mass = np.asarray(mass, dtype=np.float64).reshape(-1)
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)

    @classmethod
    def of(cls, kernels) -> "Spectrum":
        """From :class:`~specframe_matching.spectral.HeatKernels`."""
        return cls(kernels.values, kernels.vectors, kernels.mass, kernels.shape.vertices, kernels.shape.faces)

    @property
    def area(self) -> float:
        return float(self.mass.sum())


# --- descriptors -------------------------------------------------------------------------------------------

def wks_weights(values: np.ndarray, n_energies: int) -> tuple[np.ndarray, np.ndarray]:
    """``(kept, W)``: the indices of the non-zero eigenvalues and the ``(n_energies, len(kept))`` WKS weights
    ``exp(−(e − log λ)² / 2σ²) / Σ_λ …`` at ``n_energies`` log-energies spread as pyFM's ``auto_WKS``
    (``σ = 7 (log λ_max − log λ_1) / E``, energies from ``log λ_1 + 2σ`` to ``log λ_max − 2σ``)."""
    kept = np.flatnonzero(values > ZERO_RTOL * values.max())
    logs = np.log(values[kept])
    e_min, e_max = logs.min(), logs.max()
    sigma = 7.0 * (e_max - e_min) / n_energies
    energies = np.linspace(e_min + 2 * sigma, e_max - 2 * sigma, n_energies)
    W = np.exp(-np.square(energies[:, None] - logs[None, :]) / (2.0 * sigma ** 2))
    return kept, W / W.sum(axis=1, keepdims=True)


class Descriptors:
    """The descriptor columns of one shape, in the two forms the fit needs.

    ``dense (n, g)``: the whole-shape WKS columns, as vertex functions; ``spectral (m, s)``: the landmark
    kernels, as coefficients on the eigenfunctions ``kept`` (``m = len(kept)``); every column of unit
    ``L²(M)`` norm. Columns are in pyFM's order (whole-shape energies, then landmark by landmark), every
    ``step``-th kept.
    """

    def __init__(self, spectrum: Spectrum, k_descr: int, n_energies: int, step: int, landmarks=None):
        values = spectrum.values[:k_descr]
        kept, W = wks_weights(values, n_energies)
        self.kept = kept
        lm = np.asarray(landmarks if landmarks is not None else [], dtype=np.int64)
        total = n_energies * (1 + lm.size)
        chosen = np.arange(0, total, step)
        whole = chosen[chosen < n_energies]
        per_lm = chosen[chosen >= n_energies] - n_energies
        phi = spectrum.vectors[:, kept]
        dense = np.square(phi) @ W[whole].T
        norms = np.sqrt(spectrum.mass @ np.square(dense))
        self.dense = dense / np.where(norms > 0, norms, 1.0)
        if per_lm.size:
            which, energy = per_lm // n_energies, per_lm % n_energies
            coef = W[energy].T * phi[lm[which]].T           # (m, s): c_e(λ_l) φ_l(p)
            norms = np.linalg.norm(coef, axis=0)
            self.spectral = coef / np.where(norms > 0, norms, 1.0)
        else:
            self.spectral = np.zeros((kept.size, 0))

    @property
    def count(self) -> int:
        return self.dense.shape[1] + self.spectral.shape[1]


def _coefficients(spectrum: Spectrum, descr: Descriptors, k: int) -> np.ndarray:
    """``(k, p)``: every descriptor's coefficients on the first ``k`` eigenfunctions."""
    dense = spectrum.vectors[:, :k].T @ (spectrum.mass[:, None] * descr.dense)
    spectral = np.zeros((k, descr.spectral.shape[1]))
    inside = descr.kept < k
    spectral[descr.kept[inside]] = descr.spectral[inside]
    return np.hstack([dense, spectral])


def _triple(spectrum: Spectrum, k: int, rows_l: np.ndarray) -> np.ndarray:
    """``(k, k, len(rows_l))``: ``T_ijl = Σ_x M_x φ_i(x) φ_j(x) φ_l(x)`` for ``l ∈ rows_l``, by row chunks."""
    phi = spectrum.vectors
    T = np.zeros((k * k, rows_l.size))
    for s in range(0, phi.shape[0], CHUNK_ROWS):
        block = phi[s:s + CHUNK_ROWS]
        pairs = (block[:, :k, None] * block[:, None, :k]).reshape(block.shape[0], k * k)
        T += pairs.T @ (spectrum.mass[s:s + CHUNK_ROWS, None] * block[:, rows_l])
    return T.reshape(k, k, rows_l.size)


def multiplication_ops(spectrum: Spectrum, descr: Descriptors, k: int) -> np.ndarray:
    """``(p, k, k)``: ``O_d = Φ_kᵀ M diag(d) Φ_k`` for every descriptor column ``d``."""
    phi = spectrum.vectors[:, :k]
    mphi = spectrum.mass[:, None] * phi
    ops = [mphi.T @ (descr.dense[:, i, None] * phi) for i in range(descr.dense.shape[1])]
    if descr.spectral.shape[1]:
        T = _triple(spectrum, k, descr.kept)
        ops.extend(np.einsum("ijl,lp->pij", T, descr.spectral))
    return np.asarray(ops).reshape(-1, k, k)


def _face_geometry(spectrum: Spectrum):
    """Per face: unit normals ``(f, 3)``, areas ``(f,)`` and the barycentric gradients ``(f, 3 corners, 3)``."""
    V, F = spectrum.vertices, spectrum.faces
    p0, p1, p2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cross = np.cross(p1 - p0, p2 - p0)
    twice = np.linalg.norm(cross, axis=1)
    twice = np.where(twice > 0, twice, 1.0)
    normals = cross / twice[:, None]
    grads = np.stack([np.cross(normals, p2 - p1), np.cross(normals, p0 - p2), np.cross(normals, p1 - p0)],
                     axis=1) / twice[:, None, None]
    return normals, 0.5 * twice, grads


def orientation_ops(spectrum: Spectrum, descr: Descriptors, k: int, reversing: bool = False) -> np.ndarray:
    """``(p, k, k)``: ``G_d[i, j] = Σ_faces (area/3) (Σ_corners φ_i) ⟨n × ∇d, ∇φ_j⟩`` (``−G`` if ``reversing``)."""
    F = spectrum.faces
    normals, areas, grads = _face_geometry(spectrum)

    def face_grad(values):                                   # (n, c) → (f, c, 3)
        return np.einsum("fvx,fvc->fcx", grads, values[F])

    phi = spectrum.vectors[:, :k]
    left = (areas / 3.0)[:, None] * phi[F].sum(axis=1)       # (f, k)
    grad_phi = face_grad(phi)                                # (f, k, 3)

    def op_of(rotated):                                      # (f, c, 3) → (c, k, k)
        inner = np.einsum("fcx,fjx->fcj", rotated, grad_phi)          # ⟨n × ∇d, ∇φ_j⟩ per face
        c = rotated.shape[1]
        return (left.T @ inner.reshape(inner.shape[0], c * k)).reshape(k, c, k).transpose(1, 0, 2)

    ops = [op_of(np.cross(normals[:, None, :], face_grad(descr.dense)))] if descr.dense.shape[1] else []
    if descr.spectral.shape[1]:
        basis = np.stack([op_of(np.cross(normals[:, None, :], face_grad(spectrum.vectors[:, [l]])))[0]
                          for l in descr.kept])              # (m, k, k): G of each eigenfunction
        ops.append(np.einsum("lij,lp->pij", basis, descr.spectral))
    out = np.concatenate(ops, axis=0) if ops else np.zeros((0, k, k))
    return -out if reversing else out


# --- the fit ---------------------------------------------------------------------------------------------

def resolvent_mask(values_a: np.ndarray, values_b: np.ndarray, gamma: float = 0.5) -> np.ndarray:
    """``(k_a, k_b)`` resolvent mask of Ren et al. 2019 (module doc)."""
    scale = max(np.abs(values_a).max(), np.abs(values_b).max())
    la, lb = (np.abs(values_a) / scale) ** gamma, (np.abs(values_b) / scale) ** gamma
    re_a, re_b = la / (la ** 2 + 1), lb / (lb ** 2 + 1)
    im_a, im_b = 1 / (la ** 2 + 1), 1 / (lb ** 2 + 1)
    return np.square(re_a[:, None] - re_b[None, :]) + np.square(im_a[:, None] - im_b[None, :])


def _effective_count(*coefs) -> float:
    """``(tr G)² / ‖G‖²`` of the Gram matrix of the descriptors' non-constant coefficients (mean of both)."""
    out = []
    for c in coefs:
        gram = c[1:].T @ c[1:]
        denom = float(np.sum(np.square(gram)))
        out.append(np.trace(gram) ** 2 / denom if denom > 0 else 1.0)
    return max(float(np.mean(out)), 1e-12)


def _op_scale(ops_b, ops_a, skew: bool, k: int, p_eff: float) -> float:
    if len(ops_b) == 0:
        return 1.0
    positive = k * (np.sum(np.square(ops_b)) + np.sum(np.square(ops_a)))
    total = positive if skew else positive - 2 * np.sum(np.trace(ops_b, axis1=1, axis2=2)
                                                        * np.trace(ops_a, axis1=1, axis2=2))
    total = max(float(total), 0.0)
    return 1.0 if total <= 1e-12 * positive else total / k / p_eff


def _commutation_hessian(ops_b: np.ndarray, ops_a: np.ndarray, k: int) -> np.ndarray:
    """``H (k², k²)`` with ``½ vec(C)ᵀ H vec(C) = ½ Σ_d ‖C O_b,d − O_a,d C‖²`` (row-major ``vec``)."""
    eye = np.eye(k)
    s_b = np.einsum("pij,pkj->ik", ops_b, ops_b)             # Σ O_b O_bᵀ
    s_a = np.einsum("pji,pjk->ik", ops_a, ops_a)             # Σ O_aᵀ O_a
    cross = (ops_a.reshape(len(ops_a), -1).T @ ops_b.reshape(len(ops_b), -1)).reshape(k, k, k, k)
    # vec(C O_b) = (I ⊗ O_bᵀ) c, vec(O_a C) = (O_a ⊗ I) c, row-major c[i*k + j] = C[i, j]
    H = np.kron(eye, s_b) + np.kron(s_a, eye)
    mixed = np.einsum("ikjl->ijkl", cross).reshape(k * k, k * k)   # Σ (O_a)_{ik} (O_b)_{lj} at (ij, kl)
    return H - mixed - mixed.T


def fit(spec_a: Spectrum, spec_b: Spectrum, descr_a: Descriptors, descr_b: Descriptors, k: int, *,
        w_descr: float = 1.0, w_lap: float = 0.01, w_dcomm: float = 0.1, w_orient: float = 0.0,
        reversing: bool = False) -> np.ndarray:
    """``C (k, k)`` minimising the energy of the module doc (weights as pyFM's ``fit``)."""
    total = w_descr + w_lap + w_dcomm + w_orient
    w_descr, w_lap, w_dcomm, w_orient = (w / total for w in (w_descr, w_lap, w_dcomm, w_orient))
    coef_a, coef_b = _coefficients(spec_a, descr_a, k), _coefficients(spec_b, descr_b, k)
    mask = resolvent_mask(spec_a.values[:k], spec_b.values[:k])
    p_eff = _effective_count(coef_b, coef_a)
    n = k * k
    H = np.zeros((n, n))
    g = np.zeros(n)
    tau = float(np.sum(np.square(coef_b[1:]))) / p_eff
    if w_descr > 0:
        tau = tau if tau > 0 else 1.0
        H += (w_descr / tau) * np.kron(np.eye(k), coef_b @ coef_b.T)
        g -= (w_descr / tau) * (coef_a @ coef_b.T).reshape(-1)
    if w_lap > 0:
        tau = float(np.sum(mask)) / k
        H[np.diag_indices(n)] += (w_lap / (tau if tau > 0 else 1.0)) * mask.reshape(-1)
    for weight, make, skew in ((w_dcomm, lambda s, d: multiplication_ops(s, d, k), False),
                               (w_orient, lambda s, d: orientation_ops(s, d, k), True)):
        if weight > 0:
            ops_b, ops_a = make(spec_b, descr_b), make(spec_a, descr_a)
            if reversing and skew:
                ops_a = -ops_a
            H += (weight / _op_scale(ops_b, ops_a, skew, k, p_eff)) * _commutation_hessian(ops_b, ops_a, k)
    C = np.zeros((k, k))
    sign = np.sign(spec_a.vectors[0, 0] * spec_b.vectors[0, 0]) or 1.0
    C[0, 0] = sign * np.sqrt(spec_a.area / spec_b.area)
    fixed = np.arange(0, n, k)                               # column 0 of C
    free = np.setdiff1d(np.arange(n), fixed)
    rhs = -(g[free] + H[np.ix_(free, fixed)] @ C[:, 0])
    Hff = H[np.ix_(free, free)]
    try:
        x = sla.solve(Hff, rhs, assume_a="pos")
    except (sla.LinAlgError, ValueError):
        x = sla.lstsq(Hff, rhs)[0]
    C.reshape(-1)[free] = x
    return C
