"""The joint sparse-and-smooth recovery (method ``"joint"``) and its cross-validation.

Given a dictionary ``Φ (n, m)`` built from the connectivity, the known rows ``K`` and their positions
``x′``, the coefficients solve, per coordinate, one objective::

    min_α  ½ ‖P Φ α − x′‖²  +  λ₁ Σ_j ω_j |α_j|  +  λ₂ s ‖L Φ α‖²                          (1)

``P`` selects the known rows, ``L = I − D⁻¹A`` is the uniform Laplacian (connectivity only),
``ω_j = (f_j / mean f)^p`` weights each atom by its frequency ``f_j`` (the eigenvalue ``λ_j`` of an MHB atom;
``1.5 / t`` for a wavelet of scale ``t``; the smallest positive frequency for the constant and the
scaling functions), and ``s = tr(ΦᵀPᵀPΦ) / tr(ΦᵀLᵀLΦ)`` makes ``λ₂`` dimensionless. (1) is quadratic
plus a weighted l1 term: ``½ αᵀQα − bᵀα + λ₁ Σ ω_j|α_j|`` with ``Q = ΦᵀPᵀPΦ + 2λ₂ s ΦᵀLᵀLΦ`` and
``b = ΦᵀPᵀx′``, solved together by coordinate descent (:func:`specframe_pursuit.cd.quadratic_lasso`:
celer on the Cholesky factor of ``Q``). ``λ₁ = ρ · max_j |b_j| / ω_j`` (``ρ = 0``: the generalized ridge,
one Cholesky solve). Reweighted l1 (``reweight`` rounds, Candès, Wakin & Boyd 2008) divides ``ω_j`` by
``|α_j| / max|α| + 10⁻³`` and solves again.

The estimate is ``x̂ = Φα̂ + TP(x′ − PΦα̂)``: the dictionary's part plus the thin-plate
(bi-Laplacian) interpolation of what it leaves unexplained on the known rows, so the known vertices
keep their positions. With ``α̂ = 0`` it is the thin-plate interpolation itself (the limit of
least-squares meshes as their weight grows): that candidate is always in the cross-validation.

Parameters by cross-validation on the known vertices only: ``folds`` disjoint sets of ``holdout``
of the known vertices, shaped like the damage (random vertices for scattered damage, blobs the size
of the unknown regions for holes: :func:`held_back_sets`), are held back in turn; every candidate ``(λ₂, ρ)`` of the grid (and
the thin-plate candidate) is fitted on the rest and scored by its mean squared error on the held-back
ones; the harmonic interpolation (a membrane: large flat regions) is a candidate too. The best mean
over the folds is refitted on all known vertices, unless it beats the thin-plate interpolation by no
more than :data:`SIGNIFICANCE` standard errors of the paired per-vertex differences: then the estimate
is the thin-plate interpolation (a candidate must earn its place on the held-back vertices). Holes get
at least :data:`BLOB_FOLDS` folds (one blob each, a small sample). No unknown position is read:
``XK`` holds the known rows only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from specframe.errors import ParameterError, ResourceLimitError
from specframe_inpainting.local import SCATTERED_DEEP  # scattered or holes: one threshold for patches and folds

#: The harmonic-interpolation candidate of the cross-validation (membrane: flat regions).
HARMONIC = "harmonic"
#: Default grid of the Laplacian weight ``λ₂`` (dimensionless, see the module doc) ...
LAMBDA2_GRID = (1e-3, 1e-1)
#: ... and of the l1 ratio ``ρ`` (``λ₁ = ρ · λ₁,max``; 0 is the ridge).
RATIO_GRID = (0.0, 1e-2)
#: A dictionary candidate replaces thin-plate only when its mean held-back error is lower by more than
#: this many standard errors of the paired per-vertex differences (a one-sided test at about 2.5 %).
SIGNIFICANCE = 2.0
#: The fewest folds when the held-back sets are blobs (holes).
BLOB_FOLDS = 6
#: Known vertices this close (edges) to the boundary of the mesh or patch are never held back.
RIM_HOPS = 2
#: Cross-validation folds and the fraction of the known vertices each holds back.
FOLDS, HOLDOUT = 3, 0.1
#: The largest dictionary (atoms) whose ``m × m`` quadratic form is formed.
MAX_ATOMS = 6000
#: Gram matrices are accumulated over row blocks of this many rows (never one ``AᵀA`` call on a
#: large matrix: OpenBLAS's syrk crashed on 16000 × 2903 here).
GRAM_BLOCK = 2048


def gram(A: np.ndarray) -> np.ndarray:
    """``AᵀA`` ``(m, m)`` by blocks of rows, each a general product of two distinct arrays."""
    A = np.asarray(A, dtype=np.float64)
    out = np.zeros((A.shape[1], A.shape[1]))
    for start in range(0, A.shape[0], GRAM_BLOCK):
        block = A[start:start + GRAM_BLOCK]
        out += block.T @ np.array(block, copy=True)
    return out


def atom_weights(frequencies: np.ndarray, power: float) -> np.ndarray:
    """``ω = (f / mean f)^power`` with zero frequencies raised to the smallest positive one."""
    f = np.asarray(frequencies, dtype=np.float64)
    pos = f[f > 0]
    floor = float(pos.min()) if pos.size else 1.0
    f = np.maximum(f, floor)
    return (f / f.mean()) ** float(power)


class ThinPlate:
    """The uniform thin-plate interpolation from the rows ``known``, factored once for many signals."""

    def __init__(self, faces, n: int, known: np.ndarray):
        from specframe_inpainting.baselines import _factor_spd, uniform_laplacian

        L = uniform_laplacian(faces, n)
        B = sp.csr_matrix(L.T @ L)
        self.K, self.U = np.flatnonzero(known), np.flatnonzero(~known)
        self.B_UK = B[self.U][:, self.K]
        self.lu = _factor_spd(B[self.U][:, self.U], "joint") if self.U.size else None
        self.n = n

    def __call__(self, RK: np.ndarray) -> np.ndarray:
        """``(n, c)``: ``RK (n_known, c)`` on the known rows, its interpolation on the others."""
        X = np.zeros((self.n, RK.shape[1]))
        X[self.K] = RK
        if self.lu is not None:
            X[self.U] = self.lu.solve(np.asfortranarray(-(self.B_UK @ RK))).reshape(self.U.size, -1)
        return X


@dataclass
class JointChoice:
    """The parameters cross-validation chose and the scores of every candidate.

    ``lambda2``/``ratio`` are None for the interpolation candidates (``α = 0``: ``baseline`` is
    ``"tp"``, thin-plate, or ``"harmonic"``); ``scores`` maps ``"tp"``, ``"harmonic"`` or
    ``"l2=…,rho=…"`` to the mean squared held-back error (model units²)."""

    lambda2: float | None
    ratio: float | None
    scores: dict[str, float] = field(default_factory=dict)
    n_selected: int = 0
    baseline: str = ""


class JointProblem:
    """The objective (1) on one mesh (or patch) and one dictionary; fits for any known subset."""

    def __init__(self, faces, n: int, Phi: np.ndarray, frequencies: np.ndarray, *, weight_power: float = 1.0,
                 reweight: int = 0):
        from specframe_inpainting.baselines import uniform_laplacian

        if Phi.shape[1] > MAX_ATOMS:
            raise ResourceLimitError(f"joint: a dictionary of {Phi.shape[1]} atoms needs an {Phi.shape[1]}² quadratic "
                                     f"form; at most {MAX_ATOMS}: use fewer atoms or mode='local' (patches)")
        self.faces, self.n, self.Phi = faces, n, Phi
        self.omega = atom_weights(frequencies, weight_power)
        self.reweight = int(reweight)
        self.R2 = gram(uniform_laplacian(faces, n) @ Phi)

    def quadratic(self, known: np.ndarray, XK: np.ndarray, lambda2: float, G: np.ndarray | None = None):
        """``(Q, b, centre)`` of objective (1) on the rows ``known``: ``Q = G + 2λ₂sR``, ``b = Φ_Kᵀ(x′ − centre)``."""
        PhiK = self.Phi[known]
        G = gram(PhiK) if G is None else G
        centre = XK.mean(axis=0)
        s = np.trace(G) / max(np.trace(self.R2), 1e-300)
        Q = G + 2.0 * lambda2 * s * self.R2
        Q[np.diag_indices_from(Q)] += 1e-10 * np.trace(Q) / Q.shape[0]
        return Q, PhiK.T @ (XK - centre), centre

    def coefficients(self, b: np.ndarray, factor: np.ndarray, ratio: float):
        """``(α (m, 3), λ₁, ω)``: the minimizer of (1) given ``b`` and the Cholesky factor of ``Q``
        (``ω`` the last round's weights when reweighting)."""
        from specframe_pursuit.cd import quadratic_lasso

        if ratio == 0:
            return quadratic_lasso(None, b, 0.0, factor=factor), 0.0, self.omega
        w = self.omega.copy()
        lam1 = ratio * float(np.max(np.abs(b).max(axis=1) / w))
        alpha = quadratic_lasso(None, b, lam1, w, factor=factor, tol=1e-10)
        for _ in range(self.reweight):
            top = float(np.abs(alpha).max()) or 1.0
            w = self.omega / (np.abs(alpha).max(axis=1) / top + 1e-3)
            alpha = quadratic_lasso(None, b, lam1, w, factor=factor, tol=1e-10)
        return alpha, lam1, w

    def fit(self, known: np.ndarray, XK: np.ndarray, candidates, G: np.ndarray | None = None):
        """Estimates ``(n, 3)`` of every candidate ``(λ₂, ρ)`` (``None``: thin-plate) from the rows ``known``.

        Returns ``(estimates list, selected-atom counts)``."""
        from specframe_pursuit.cd import quadratic_factor
        from specframe_inpainting.baselines import harmonic_interpolation

        PhiK = self.Phi[known]
        G = gram(PhiK) if G is None else G
        centre = XK.mean(axis=0)
        fits, counts, factors, harmonic = [], [], {}, {}
        for i, cand in enumerate(candidates):
            if cand is None or cand == HARMONIC:
                fits.append(np.zeros((self.n, 3)))
                counts.append(0)
                if cand == HARMONIC:
                    harmonic[i] = harmonic_interpolation(self.faces, self.n, known, XK)
                continue
            l2, rho = cand
            if l2 not in factors:
                Q, b, _ = self.quadratic(known, XK, l2, G)
                factors[l2] = quadratic_factor(Q)
            alpha, _, _ = self.coefficients(b, factors[l2], rho)
            fits.append(self.Phi @ alpha)
            counts.append(int(np.count_nonzero(np.any(alpha != 0, axis=1))))
        residuals = np.hstack([XK - centre - f[known] for f in fits])
        smooth = ThinPlate(self.faces, self.n, known)(residuals)
        out = [harmonic[i] if i in harmonic else centre + f + smooth[:, 3 * i:3 * i + 3] for i, f in enumerate(fits)]
        return out, counts


def _key(cand) -> str:
    return "tp" if cand is None else cand if cand == HARMONIC else f"l2={cand[0]:g},rho={cand[1]:g}"


def joint_estimate(faces, n: int, known: np.ndarray, XK: np.ndarray, Phi: np.ndarray, frequencies: np.ndarray, *,
                   lambda2=None, ratio=None, weight_power: float = 1.0, reweight: int = 0, folds: int = FOLDS,
                   holdout: float = HOLDOUT, seed: int = 0, lambda2_grid=LAMBDA2_GRID,
                   ratio_grid=RATIO_GRID) -> tuple[np.ndarray, JointChoice]:
    """The estimate ``(n, 3)`` of objective (1) (module doc), parameters fixed or cross-validated.

    Parameters
    ----------
    faces : (f, 3) int ; n : int
    known : (n,) bool
    XK : (n_known, 3) float
        The known positions in vertex order (the only positions read).
    Phi : (n, m) float
        The dictionary's atoms as columns; ``frequencies (m,)`` their frequencies (module doc).
    lambda2, ratio : float or None
        Both given: no cross-validation. Otherwise the grids are searched.
    weight_power, reweight : the weights ``ω`` and the reweighted-l1 rounds.
    folds, holdout, seed : the cross-validation (module doc).
    """
    known = np.asarray(known, dtype=bool)
    XK = np.asarray(XK, dtype=np.float64)
    if XK.shape != (int(known.sum()), 3):
        raise ParameterError(f"joint: XK must be the {int(known.sum())} known rows (n_known, 3), got {XK.shape}")
    problem = JointProblem(faces, n, Phi, frequencies, weight_power=weight_power, reweight=reweight)
    K = np.flatnonzero(known)
    if lambda2 is not None and ratio is not None:
        cands = [(float(lambda2), float(ratio))]
        choice = JointChoice(float(lambda2), float(ratio))
    else:
        l2s = (float(lambda2),) if lambda2 is not None else tuple(lambda2_grid)
        rhos = (float(ratio),) if ratio is not None else tuple(ratio_grid)
        cands = [None, HARMONIC] + [(a, r) for a in l2s for r in rhos]
        errors = _cross_validate(problem, known, XK, cands, folds, holdout, seed)
        scores = [float(e.mean()) if e.size else float("inf") for e in errors]
        best = min(range(len(cands)), key=lambda i: scores[i]) if errors[0].size else 0
        if best:  # any other candidate must beat thin-plate by more than the noise
            d = errors[0] - errors[best]
            if d.mean() <= SIGNIFICANCE * d.std(ddof=1) / np.sqrt(max(d.size, 2)):
                best = 0
        chosen = cands[best]
        choice = JointChoice(*(chosen if isinstance(chosen, tuple) else (None, None)),
                             scores={_key(c): float(s) for c, s in zip(cands, scores)}, baseline=_key(chosen))
        cands = [cands[best]]
    fits, counts = problem.fit(known, XK, cands)
    X = fits[0]
    X[K] = XK
    choice.n_selected = counts[0]
    return X, choice


def held_back_sets(faces, n: int, known: np.ndarray, folds: int, holdout: float, seed: int) -> list[np.ndarray]:
    """``folds`` disjoint sets of known vertex ids, each ``holdout`` of the known vertices, shaped like the damage.

    Scattered damage — fewer than :data:`SCATTERED_DEEP` of the unknown vertices are two or more edges
    from every known vertex (random missing vertices, even at 50 %, where they touch each other) — gets
    random known vertices. Holes get blobs of up to ``s = Σ|C|² / Σ|C|`` known vertices (the size of the
    unknown component a random unknown vertex lies in; breadth-first over the known vertices from random
    seeds within ``max(2, depth)`` edges of the damage), so that a hole is scored by held-back holes
    next to it, on the same kind of surface. Known vertices within
    :data:`RIM_HOPS` edges of the mesh's boundary (a local patch's rim, where the interpolation is an
    extrapolation that no estimated vertex faces) are not held back. Only the mask ``known`` and the
    connectivity are read.
    """
    from scipy.sparse.csgraph import connected_components

    from specframe_inpainting.local import _hops_to, adjacency

    from specframe.mesh.topology import unique_edges

    A = adjacency(faces, n)
    edges, counts = unique_edges(np.asarray(faces, dtype=np.int64))
    rim = np.zeros(n, dtype=bool)
    rim[edges[counts == 1].ravel()] = True
    rim = _hops_to(A, np.flatnonzero(rim)) <= RIM_HOPS if rim.any() else rim
    U = np.flatnonzero(~known)
    K = np.flatnonzero(known & ~rim)
    if K.size < 10 * folds:  # a thin patch: all its known vertices are eligible
        K = np.flatnonzero(known)
    size = max(1, int(round(holdout * K.size)))
    if folds * size >= K.size:
        size = max(1, (K.size - 1) // (folds + 1))
    rng = np.random.default_rng(seed)
    piece, deep = 1.0, 0.0
    if U.size:
        _, comp = connected_components(A[U][:, U], directed=False)
        counts = np.bincount(comp).astype(np.float64)
        piece = float((counts ** 2).sum() / counts.sum())
        depth = _hops_to(A, np.flatnonzero(known))[U]
        deep = float(np.mean(depth >= 2))
    if deep < SCATTERED_DEEP or piece < 2:
        order = rng.permutation(K.size)
        return [np.sort(K[order[f * size:(f + 1) * size]]) for f in range(folds)]
    blob = int(min(round(piece), size))
    folds = max(folds, BLOB_FOLDS)
    size = min(size, max(1, (K.size - 1) // (folds + 1)))
    AK = A[K][:, K].tocsr()
    free = np.ones(K.size, dtype=bool)
    near = _hops_to(A, U)[K] <= max(2.0, float(depth.max()))  # blobs start next to the damage
    sets = []
    for _ in range(folds):
        chosen: list[int] = []
        while len(chosen) < size and free.any():
            pool = np.flatnonzero(free & near)
            seed_v = int(rng.choice(pool if pool.size else np.flatnonzero(free)))
            frontier, grown = [seed_v], []
            free[seed_v] = False
            while frontier and len(grown) < blob:
                v = frontier.pop(0)
                grown.append(v)
                for w in AK.indices[AK.indptr[v]:AK.indptr[v + 1]]:
                    if free[w] and len(grown) + len(frontier) < blob:
                        free[w] = False
                        frontier.append(int(w))
            free[frontier] = True  # grown but not taken
            chosen.extend(grown[:size - len(chosen)])
        sets.append(np.sort(K[np.array(chosen, dtype=np.int64)]))
    return sets


def _keep_anchored(faces, n: int, known: np.ndarray, sets: list[np.ndarray]) -> list[np.ndarray]:
    """Each set without the vertices whose holding back would leave a component with no known vertex."""
    from specframe_inpainting.baselines import _components

    _, labels = _components(np.asarray(faces, dtype=np.int64).reshape(-1, 3), n)
    total = np.bincount(labels[known], minlength=labels.max() + 1)
    out = []
    for held in sets:
        left = total - np.bincount(labels[held], minlength=total.size)
        out.append(held[left[labels[held]] > 0])
    return out


def _cross_validate(problem: JointProblem, known, XK, cands, folds: int, holdout: float, seed: int) -> list[np.ndarray]:
    """The squared error of each candidate at every held-back vertex of every fold (module doc)."""
    K = np.flatnonzero(known)
    position = np.full(known.size, -1, dtype=np.int64)
    position[K] = np.arange(K.size)
    G_all = gram(problem.Phi[K])
    errors: list[list[np.ndarray]] = [[np.zeros(0)] for _ in cands]
    sets = _keep_anchored(problem.faces, problem.n, known, held_back_sets(problem.faces, problem.n, known, folds,
                                                                       holdout, seed))
    for held_ids in (h for h in sets if h.size):
        held = position[held_ids]
        keep = np.ones(K.size, dtype=bool)
        keep[held] = False
        sub = np.zeros_like(known)
        sub[K[keep]] = True
        G = G_all - gram(problem.Phi[K[held]])
        fits, _ = problem.fit(sub, XK[keep], cands, G=G)
        for i, X in enumerate(fits):
            errors[i].append(np.sum((X[K[held]] - XK[held]) ** 2, axis=1))
    return [np.concatenate(e) for e in errors]
