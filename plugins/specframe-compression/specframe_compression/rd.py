"""Rate–distortion decisions per patch: the candidate codes of a patch and the Lagrangian choice.

Every patch is coded in one of several **modes**, each a *base* and an optional *residual*:

* base ``atoms``: a sparse code ``A[:, S] X`` in the pipeline's dictionary. The candidates are the
  prefixes (in selection order) of the pipeline solver's support at its largest budget, refitted by
  least squares (for greedy pursuits, exactly the solver's code at that smaller budget), and —
  when the dictionary holds the patch's Laplacian eigenvectors (``mhb``, ``sgw_mhb``) — the
  Karni–Gotsman truncations (the first ``k`` eigenvectors, whose support costs almost nothing);
  each with its coefficients on the grid ``Δ·2^s`` (``s`` in :data:`COEF_SHIFTS`);
* base ``none``: nothing (then the residual is the quantized coordinates, Draco's high-rate mode);
* residual: the quantized remainder ``round((Y − base) / (Δ_r·2^j))`` predicted from the patch's
  earlier vertices (:mod:`specframe_compression.format.prediction`: none or parallelogram), so the
  error keeps falling with the rate down to the quantization limit.

Distortion ``D`` is the squared error ``Σ_i ‖y_i − y′_i‖²`` on the unit-area mesh; rate ``R`` is the
estimated size in bits of what the patch stores (:func:`est_bits`). A global multiplier ``λ`` picks
in each patch the option of least ``D + λR`` (only options on the lower convex hull of a patch's
``(R, D)`` points can be picked, so only those are kept); :func:`solve_lambda` finds the ``λ`` whose
total rate meets a target. A file chosen this way is never worse than any candidate — Karni–Gotsman
included — at its own rate, up to the rate estimate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular

from specframe_compression.format.prediction import PREDICTORS, PredictionPlan, encode_field
from specframe_compression.format.quantize import dequantize, quantize
from specframe_compression.format.supports import support_contexts

#: Coefficient grids tried: ``Δ · 2^s``.
COEF_SHIFTS = (0, 1, 2, 3, 4, 5)
#: Residual grids tried: ``Δ_r · 2^j`` (a file's ``--max-error`` allows only ``j = 0``).
RESIDUAL_SHIFTS = tuple(range(13))
#: ``Δ_r = Δ / 2^RESIDUAL_FINER`` for the ratio and bpv targets: the residual grids run from 16 times
#: finer than the coefficient grid (the error keeps falling past ``--bits``) to 256 times coarser.
RESIDUAL_FINER = 4
#: Bits of the per-patch mode record (base, counts, steps, predictor), roughly.
MODE_BITS = 16.0
#: The range of λ searched (squared unit-area error per bit).
LAMBDA_RANGE = (1e-16, 1e4)
_PREFIX_FRACTIONS = (1 / 16, 1 / 12, 1 / 8, 1 / 6, 1 / 4, 5 / 16, 3 / 8, 7 / 16, 1 / 2, 5 / 8, 3 / 4, 7 / 8, 1.0)
_KG_FRACTIONS = (1 / 64, 1 / 48, 1 / 32, 1 / 24, 1 / 16, 1 / 12, 1 / 10, 1 / 8, 1 / 6, 1 / 5, 1 / 4, 5 / 16,
                 3 / 8, 7 / 16, 1 / 2, 5 / 8, 3 / 4, 7 / 8)


def est_bits(values) -> float:
    """Estimated bits of an integer array under an adaptive exponent-class model: each zigzag value
    ``u`` is its class ``⌊log₂(u+1)⌋`` (entropy coded) plus that many raw bits."""
    v = np.asarray(values, dtype=np.int64).ravel()
    if v.size == 0:
        return 0.0
    u = np.where(v >= 0, 2 * v, -2 * v - 1).astype(np.float64)
    cls = np.floor(np.log2(u + 1.0)).astype(np.int64)
    counts = np.bincount(cls).astype(np.float64)
    counts = counts[counts > 0]
    return float(-(counts * np.log2(counts / v.size)).sum() + cls.sum() + 4.0 * counts.size)


@dataclass
class Base:
    """A base reconstruction: ``kind`` "atoms"/"none", ascending ``support (k,)``, coefficients
    ``q (k, 3)`` on the grid ``Δ·2^shift``, the reconstruction ``recon (n_p, 3)``."""

    kind: str
    support: np.ndarray
    q: np.ndarray
    shift: int
    recon: np.ndarray
    bits: float
    label: str = ""


@dataclass
class PatchTable:
    """A patch's options on its lower convex hull: ``base[o]`` (index into ``bases``), residual shift
    ``res[o]`` (−1: none), ``pred[o]`` (a :data:`PREDICTORS` code), ``D[o]``, ``R[o]`` (bits)."""

    index: int
    n: int
    m: int
    bases: list[Base]
    base: np.ndarray
    res: np.ndarray
    pred: np.ndarray
    D: np.ndarray
    R: np.ndarray
    reference: tuple[float, float] = (np.nan, np.nan)   # (D, R) of the pipeline's own code at its budget
    seconds: float = 0.0
    reason: str = ""
    stages: dict = field(default_factory=dict)


def support_bits(support: np.ndarray, n: int, m: int) -> float:
    """Estimated bits of an ascending support coded as per-context gaps (section SUPP)."""
    if support.size == 0:
        return 0.0
    ctx = support_contexts(support, n, m)
    bits = 0.0
    for c in np.unique(ctx):
        s = support[ctx == c]
        bits += est_bits(np.concatenate([s[:1] - c * n, np.diff(s) - 1])) + 4.0
    return bits


def _prefix_fits(A_S: np.ndarray, Y: np.ndarray, ks: list[int]) -> dict[int, np.ndarray]:
    """Least-squares coefficients of every prefix ``A_S[:, :k]`` (one QR)."""
    Qm, Rm = np.linalg.qr(A_S)
    Z = Qm.T @ Y
    out = {}
    for k in ks:
        diag = np.abs(np.diag(Rm[:k, :k]))
        if k and diag.min() <= 1e-10 * max(diag.max(), 1e-300):
            X, *_ = np.linalg.lstsq(A_S[:, :k], Y, rcond=None)
        else:
            X = solve_triangular(Rm[:k, :k], Z[:k]) if k else np.zeros((0, Y.shape[1]))
        out[k] = X
    return out


def atom_bases(A_S: np.ndarray, support: np.ndarray, Y: np.ndarray, ks: list[int], step: float, n: int, m: int,
               label: str, shifts=COEF_SHIFTS, prefix: bool = False) -> list[Base]:
    """The bases of the prefixes ``ks`` of ``support`` (selection order), each on every coefficient grid
    (atoms whose three coefficients quantize to 0 are dropped, unless the support must stay a
    ``prefix``: then it costs no bits)."""
    fits = _prefix_fits(A_S, Y, ks)
    out = []
    for k in ks:
        for s in shifts:
            q = quantize(fits[k], step * 2 ** s)
            keep = np.ones(k, dtype=bool) if prefix else np.any(q != 0, axis=1)
            order = np.argsort(support[:k][keep], kind="stable")
            sup = support[:k][keep][order]
            qk = q[keep][order]
            recon = A_S[:, :k][:, keep][:, order] @ dequantize(qk, step * 2 ** s)
            out.append(Base("atoms", sup.astype(np.int64), qk, s, recon,
                            est_bits(qk) + (0.0 if prefix else support_bits(sup, n, m)), f"{label} k={k}"))
    return out


def _lower_hull(R: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Indices of the points on the lower-left convex hull of ``(R, D)`` (what some λ ≥ 0 picks)."""
    order = np.lexsort((D, R))
    hull: list[int] = []
    best_d = np.inf
    for i in order:
        if D[i] >= best_d:
            continue  # dominated: more bits, no less distortion
        best_d = D[i]
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            # b is above the segment a–i: never picked
            if (D[b] - D[a]) * (R[i] - R[a]) >= (D[i] - D[a]) * (R[b] - R[a]):
                hull.pop()
            else:
                break
        hull.append(int(i))
    return np.asarray(hull, dtype=np.int64)


def tabulate(index: int, Y: np.ndarray, bases: list[Base], plan: PredictionPlan, res_step: float,
             res_shifts=RESIDUAL_SHIFTS, m: int = 0, residual_only: bool = False) -> PatchTable:
    """Every (base, residual) option of a patch, kept on its lower convex hull (``residual_only``:
    only options with a residual, as ``--max-error`` needs)."""
    n = Y.shape[0]
    rows = []  # (base, res, pred, D, R)
    errors = [Y - base.recon for base in bases]
    plain = np.array([[base.bits, float((E * E).sum())] for base, E in zip(bases, errors)])
    # a residual is tried on the bases of the Pareto front of (bits, error) alone: a base with more
    # bits and no less error leaves a remainder at least as costly
    front, best = set(), np.inf
    for b in np.lexsort((plain[:, 1], plain[:, 0])):
        if plain[b, 1] < best:
            front.add(int(b))
            best = plain[b, 1]
    for b, base in enumerate(bases):
        E = errors[b]
        if base.kind == "atoms" and not residual_only:
            rows.append((b, -1, 0, float(plain[b, 1]), base.bits + MODE_BITS))
        if b not in front and base.kind == "atoms":
            continue
        # a spectral base leaves a high-pass remainder, which a parallelogram only doubles: predict
        # from neighbours only the coordinates themselves (base none)
        predictors = (PREDICTORS["none"],) if base.kind == "atoms" else tuple(PREDICTORS.values())
        top = float(np.abs(E).max(initial=0.0))
        for j in res_shifts:
            d = res_step * 2 ** j
            if base.kind == "atoms" and top < d / 2 and j != res_shifts[0]:
                break  # every remainder quantizes to 0: costlier than no residual, same error
            Q = quantize(E, d)
            dist = float(((E - Q * d) ** 2).sum())
            for code in predictors:
                C = encode_field(Q, plan, code)
                rows.append((b, j, code, dist, base.bits + est_bits(C) + MODE_BITS))
    arr = np.asarray(rows, dtype=np.float64)
    hull = _lower_hull(arr[:, 4], arr[:, 3])
    arr = arr[hull]
    used = sorted({int(b) for b in arr[:, 0]})
    remap = {b: i for i, b in enumerate(used)}
    return PatchTable(index, n, m, [bases[b] for b in used], np.array([remap[int(b)] for b in arr[:, 0]]),
                      arr[:, 1].astype(np.int64), arr[:, 2].astype(np.int64), arr[:, 3], arr[:, 4])


def select(tables: list[PatchTable], lam: float) -> np.ndarray:
    """The option of least ``D + λR`` in every patch: ``(p,)`` indices into each table."""
    return np.array([int(np.argmin(t.D + lam * t.R)) for t in tables], dtype=np.int64)


def totals(tables: list[PatchTable], choice: np.ndarray) -> tuple[float, float]:
    """``(D, R)`` summed over patches for a choice."""
    return (float(sum(t.D[c] for t, c in zip(tables, choice))), float(sum(t.R[c] for t, c in zip(tables, choice))))


def solve_lambda(tables: list[PatchTable], target_bits: float) -> tuple[float, np.ndarray]:
    """The smallest λ (least distortion) whose choice has at most ``target_bits`` in all (bisection on
    a log scale; the cheapest choice when even λ → ∞ does not fit)."""
    lo, hi = LAMBDA_RANGE
    best = select(tables, hi)
    if totals(tables, best)[1] > target_bits:
        return hi, best
    least = select(tables, lo)
    if totals(tables, least)[1] <= target_bits:
        return lo, least
    for _ in range(60):
        mid = float(np.sqrt(lo * hi))
        choice = select(tables, mid)
        if totals(tables, choice)[1] <= target_bits:
            hi, best = mid, choice
        else:
            lo = mid
        if hi / lo < 1.0001:
            break
    return hi, best


def cheapest(tables: list[PatchTable]) -> np.ndarray:
    """Per patch, the option of fewest bits (``--max-error``: every option has a residual on the grid
    that bounds the error, so the cheapest is the best)."""
    return np.array([int(np.argmin(t.R)) for t in tables], dtype=np.int64)
