"""One window of the block Lanczos iteration on ``(C − σI)⁻¹``, with locking of the pairs already found."""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from specframe.errors import ComputationError
from specframe.spectral.eigen.basis import _gram, _log
from specframe.spectral.eigen.inertia import _Factor
from specframe.spectral.eigen.nullspace import _NullSpace


#: default number of eigenpairs per band of the sliced method.
DEFAULT_BAND = 160
#: block size of the block Lanczos iteration of the sliced method. Larger blocks make the Gram–Schmidt
#: passes cheaper per vector but need more Krylov columns per converged pair, and SuperLU solves six
#: or more right-hand sides through multithreaded BLAS (docs/benchmarks.md#eigenbases).
DEFAULT_BLOCK = 4


def _window_columns(band: int, block: int) -> int:
    return int(max(4 * band, 96) + block)


class _Inconsistent(Exception):
    """The pairs found contradict an inertia count."""


def _orthonormalize(X: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the columns of X (n × p, nearly orthonormal already in our uses).

    Cholesky QR (one BLAS-3 Gram matrix), repeated once; Householder QR if X is ill-conditioned.
    """
    if X.shape[1] == 0:
        return X
    try:
        Q = X
        for _ in range(2):
            G = _gram(Q, Q)
            L = np.linalg.cholesky(0.5 * (G + G.T))
            dl = np.diag(L)
            if np.min(dl) <= 1e-6 * np.max(dl):
                raise np.linalg.LinAlgError("ill-conditioned")
            Q = Q @ np.linalg.inv(L).T
        return np.asfortranarray(Q)
    except np.linalg.LinAlgError:
        q, _ = np.linalg.qr(X)
        return q


def _gram_small(At: np.ndarray, Bt: np.ndarray) -> np.ndarray:
    """``At Btᵀ`` for short-and-wide row blocks; never the BLAS ``syrk`` pattern (see :func:`_gram`)."""
    if At is Bt or (At.base is not None and At.base is Bt.base and At.shape == Bt.shape):
        Bt = Bt.copy()
    return At @ Bt.T


def _orth_rows(Zt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormalize the rows of ``Zt`` (b × n): ``Zt = Rᵀ Qt`` with ``Qt Qtᵀ = I``.

    Cholesky QR twice (cheap, BLAS-3), Householder QR when the block is ill-conditioned.
    Returns ``(Qt, R)`` with ``R`` upper triangular (b × b).
    """
    b = Zt.shape[0]
    try:
        R = np.eye(b)
        Q = Zt
        for _ in range(2):
            G = _gram_small(Q, Q)
            L = np.linalg.cholesky(0.5 * (G + G.T))
            dl = np.diag(L)
            if np.min(dl) <= 1e-6 * np.max(dl):
                raise np.linalg.LinAlgError("ill-conditioned block")
            Q = np.linalg.inv(L) @ Q
            R = L.T @ R
        return np.ascontiguousarray(Q), R
    except np.linalg.LinAlgError:
        q, r = sla.qr(Zt.T, mode="economic", check_finite=False)
        return np.ascontiguousarray(q.T), r


def _ritz_banded(Hb: np.ndarray, c1: int, theta_below_max: float | None, n_top: int):
    """Ritz pairs of the banded projected matrix (lower band storage ``Hb[:, :c1]``).

    Returns two (θ, Y) groups: all θ ≤ ``theta_below_max`` (λ in the band below σ; none if None) and
    the ``n_top`` largest θ (λ just above σ).
    """
    a = Hb[:, :c1]
    out = []
    bound = float(np.abs(a).sum(axis=0).max() * 2 + 1.0)
    if theta_below_max is not None and theta_below_max > -bound:
        w, v = sla.eig_banded(a, lower=True, select="v", select_range=(-bound, theta_below_max), check_finite=False)
        out.append((w, v))
    else:
        out.append((np.empty(0), np.empty((c1, 0))))
    n_top = int(min(n_top, c1))
    if n_top > 0:
        w, v = sla.eig_banded(a, lower=True, select="i", select_range=(c1 - n_top, c1 - 1), check_finite=False)
        out.append((w, v))
    else:
        out.append((np.empty(0), np.empty((c1, 0))))
    return out


def _dense_complement(C: sp.csr_matrix, Ylt: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """All eigenpairs of C in the orthogonal complement of the rows of ``Ylt`` (dense; small n)."""
    if Ylt is None or Ylt.shape[0] == 0:
        mu, X = np.linalg.eigh(C.toarray())
        return mu, X
    q, _ = np.linalg.qr(Ylt.T, mode="complete")
    Qc = q[:, Ylt.shape[0] :]
    H = Qc.T @ (C @ Qc)
    mu, V = np.linalg.eigh(0.5 * (H + H.T))
    return mu, Qc @ V


def _lanczos_window(
    C: sp.csr_matrix,
    fac: _Factor,
    sigma: float,
    locked: np.ndarray | None,
    lo: float,
    need_below: int,
    want_above: int,
    *,
    block: int,
    m_max: int,
    thresh: Callable[[np.ndarray, float], np.ndarray],
    hard: float,
    rng: np.random.Generator,
    null: _NullSpace | None = None,
    max_restarts: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """New eigenpairs of C near σ by block Lanczos on ``(C − σI)⁻¹``, deflating ``locked``.

    The Lanczos basis is kept fully orthogonal (one extra block Gram–Schmidt pass per step, BLAS-3 on
    row-major blocks); Ritz values come from the banded projected matrix; the residual of every Ritz
    pair *in C* is estimated from ``(C − σI) Q_{j+1} R_{j+1}`` without forming the Ritz vectors, and
    confirmed explicitly before acceptance. Returns ``(λ, Ψ)`` (orthonormal columns, orthogonal to
    ``locked``): exactly ``need_below`` pairs with ``lo ≤ λ < σ`` and up to ``want_above`` converged
    pairs ``λ ≥ σ`` (the ones nearest σ). Pairs with ``λ < lo`` are ignored (known already). The known
    null space ``null`` is always projected out (cheaply, whatever its dimension).
    """
    if null is not None and null.count == 0:
        null = None
    n = C.shape[0]
    b = max(1, min(block, n))
    Csh = (C - sigma * sp.identity(n, format="csr")).tocsr()
    verbose = _log.isEnabledFor(logging.DEBUG)
    got_vals: list[np.ndarray] = []
    got_vecs: list[np.ndarray] = []
    base_locked = locked if locked is not None and locked.shape[1] else None
    theta_lo = (1.0 / (lo - sigma)) if np.isfinite(lo) else 0.0

    def explicit(Xs: np.ndarray, Yl_t: np.ndarray | None, rr: bool):
        """Rayleigh quotients and explicit residuals of candidate vectors ``Xs`` (n × p).

        Ritz vectors of one Lanczos basis are orthonormal and orthogonal to the locked vectors
        already; with ``rr`` (a set of mixed quality, after a restart) they are re-orthogonalized
        and rotated by a Rayleigh–Ritz step in C first.
        """
        if rr:
            if Yl_t is not None:
                Xs = Xs - Yl_t.T @ (Yl_t @ Xs)
            if null is not None:
                Xs = null.project_cols(Xs)
            Xs = _orthonormalize(Xs)
            gx = _gram(Xs, C @ Xs)
            _, V = np.linalg.eigh(0.5 * (gx + gx.T))
            Xs = Xs @ V
        p_ = Xs.shape[1]
        mu = np.empty(p_)
        res = np.empty(p_)
        for j0 in range(0, p_, 32):  # in chunks: no n × p temporaries besides Xs itself
            X = Xs[:, j0 : j0 + 32]
            CXj = C @ X
            mu[j0 : j0 + 32] = np.einsum("ij,ij->j", X, CXj)
            CXj -= X * mu[j0 : j0 + 32]
            res[j0 : j0 + 32] = np.linalg.norm(CXj, axis=0)
        return mu, Xs, res

    stalled = 0
    for _restart in range(max_restarts + 200):
        lock_parts = ([base_locked] if base_locked is not None else []) + got_vecs
        Ylt = np.ascontiguousarray(np.hstack(lock_parts).T) if lock_parts else None  # (p, n)
        have_below = sum(int(np.count_nonzero(v < sigma)) for v in got_vals)
        have_above = sum(int(np.count_nonzero(v >= sigma)) for v in got_vals)
        nb_need = need_below - have_below
        na_want = max(0, want_above - have_above)
        if nb_need == 0 and na_want == 0:
            break
        if stalled > max_restarts:
            raise ComputationError(
                f"the sliced eigensolver did not converge near σ={sigma:g} after {max_restarts} restarts "
                "without progress; try a larger band, method='shift_invert', or method='dense' for small meshes"
            )
        p = (0 if Ylt is None else Ylt.shape[0]) + (0 if null is None else null.count)
        if n - p <= m_max + 2 * b:
            # the Krylov space would (nearly) fill the rest of the space: solve there exactly
            full = Ylt
            if null is not None:
                full = null.dense().T if Ylt is None else np.vstack([Ylt, null.dense().T])
            mu, Xs = _dense_complement(C, full)
            in_below = (mu >= lo) & (mu < sigma)
            if int(np.count_nonzero(in_below)) != nb_need:
                raise _Inconsistent(
                    f"{have_below + int(np.count_nonzero(in_below))} eigenvalues in [{lo:g}, {sigma:g}) but the "
                    f"inertia says {need_below}"
                )
            abv = np.flatnonzero(mu >= sigma)[:na_want]
            keep = in_below.copy()
            keep[abv] = True
            got_vals.append(mu[keep])
            got_vecs.append(np.asfortranarray(Xs[:, keep]))
            continue
        m_cap = max(b, min(m_max, n - p - b))
        m_cap -= m_cap % b
        if m_cap <= 0:
            raise ComputationError("the sliced eigensolver ran out of Krylov space (n too small for the band)")
        # rows are the Lanczos vectors; start with room for ~2.6 columns per wanted pair and grow
        # (×1.5) up to m_cap, so that small requests do not hold a full-size basis
        cap = min(m_cap, int(2.6 * (nb_need + na_want)) + 8 * b)
        cap += (-cap) % b
        Qt = np.empty((cap + b, n))
        Hb = np.zeros((b + 1, m_cap + b))
        X0 = rng.standard_normal((b, n))
        for _ in range(2):
            if Ylt is not None:
                X0 -= (X0 @ Ylt.T) @ Ylt
            if null is not None:
                null.project_rows(X0)
        Qt[:b], _ = _orth_rows(X0)
        target = nb_need + na_want
        next_check = max(b, int(2.1 * target) + 2 * b)  # ~2.2–2.6 columns per pair are needed
        next_check += (-next_check) % b
        prev_R = None
        prev_fail_max = None
        best_nb, best_c1, checks_since = -1, 0, 0
        done = False
        sel_vals = sel_vecs = None
        c1 = b
        for c0 in range(0, m_cap, b):
            c1 = c0 + b
            if c1 + b > Qt.shape[0]:
                grown = min(m_cap, int(1.5 * cap))
                grown += (-grown) % b
                cap = max(grown, c1)
                bigger = np.empty((cap + b, n))
                bigger[:c1] = Qt[:c1]
                Qt = bigger
                del bigger
            Qj_t = Qt[c0:c1]
            Z = fac.solve(Qj_t.T)
            Zt = np.ascontiguousarray(Z.T if Z.ndim == 2 else Z[None, :])
            Aj = Zt @ Qj_t.T  # = Qjᵀ T Qj
            Zt -= Aj @ Qj_t
            if prev_R is not None:
                Zt -= prev_R @ Qt[c0 - b : c0]
            # full reorthogonalization: the recurrence above was the first Gram–Schmidt pass
            Qa_t = Qt[:c1]
            hT = Zt @ Qa_t.T
            Zt -= hT @ Qa_t
            Aj += hT[:, c0:c1]
            if Ylt is not None:
                Zt -= (Zt @ Ylt.T) @ Ylt
            if null is not None:
                null.project_rows(Zt)
            Aj = 0.5 * (Aj + Aj.T)
            norm_a = max(1.0, float(np.abs(Aj).max()))
            Qn_t, R = _orth_rows(Zt)
            small = np.abs(np.diag(R)) <= 1e-10 * norm_a
            if np.any(small):
                # (near) invariant subspace: continue with fresh random directions
                Zr = rng.standard_normal((b, n))
                for _ in range(2):
                    if Ylt is not None:
                        Zr -= (Zr @ Ylt.T) @ Ylt
                    if null is not None:
                        null.project_rows(Zr)
                    Zr -= (Zr @ Qa_t.T) @ Qa_t
                Zr, _ = _orth_rows(Zr)
                Qn_t = np.where(small[:, None], Zr, Qn_t)
                for _ in range(2):
                    Qn_t = Qn_t - (Qn_t @ Qa_t.T) @ Qa_t
                Qn_t, _ = _orth_rows(Qn_t)
                R = np.where(small[:, None], 0.0, R)
            for col in range(b):
                Hb[: b - col, c0 + col] = Aj[col:, col]
                Hb[b - col :, c0 + col] = R[: col + 1, col]
            Qt[c1 : c1 + b] = Qn_t
            prev_R = R
            if c1 < next_check and c1 < m_cap:
                continue
            # --- Ritz pairs and the residuals of their Ritz vectors in C ---
            G = Csh @ Qn_t.T @ R  # (C − σI) Q_{j+1} R_{j+1}
            K = G.T @ G
            groups = _ritz_banded(Hb, c1, theta_lo if np.isfinite(lo) else (0.0 if need_below else None),
                                  na_want + max(2 * b, 8))
            lam_g, ok_g, y_g = [], [], []
            for theta, Y in groups:
                yl = Y[c0:c1, :]
                with np.errstate(divide="ignore", invalid="ignore"):
                    lam = sigma + 1.0 / theta
                    est = np.sqrt(np.maximum(np.einsum("ij,ij->j", yl, K @ yl), 0.0)) / np.abs(theta)
                lam_g.append(lam)
                ok_g.append(np.isfinite(lam) & (est <= thresh(lam, sigma)))
                y_g.append(Y)
            lam_b, ok_b = lam_g[0], ok_g[0]
            below = ok_b & (lam_b >= lo) & (lam_b < sigma)
            nb = int(np.count_nonzero(below))
            lam_a, ok_a = lam_g[1], ok_g[1]
            above_idx = np.flatnonzero(np.isfinite(lam_a) & (lam_a >= sigma))
            above_idx = above_idx[np.argsort(lam_a[above_idx], kind="stable")]
            na = 0
            while na < above_idx.size and ok_a[above_idx[na]]:
                na += 1
            if verbose:
                _log.debug("  σ=%.6g: %d columns, converged %d/%d below, %d/%d above", sigma, c1, nb, nb_need, na, na_want)
            if nb > nb_need:
                raise _Inconsistent(
                    f"{have_below + nb} pairs converged in [{lo:g}, {sigma:g}) but the inertia says {need_below}"
                )
            if nb == nb_need and (na >= na_want or c1 >= m_cap):
                Ysel = np.hstack([y_g[0][:, below], y_g[1][:, above_idx[: min(na, na_want)]]])
                mu, Xs, res = explicit(Qt[:c1].T @ Ysel, Ylt, rr=False)
                strict = res <= thresh(mu, sigma)
                fail_max = float(res[~strict].max()) if np.any(~strict) else 0.0
                # the strict goal may be below what the solves' rounding allows: once the explicit
                # residuals stop improving, accept everything within the documented bound
                stagnated = prev_fail_max is not None and fail_max > 0.5 * prev_fail_max
                prev_fail_max = fail_max
                good = (res <= hard) if stagnated else strict
                in_below = (mu >= lo) & (mu < sigma)
                if verbose:
                    _log.debug("  σ=%.6g: explicit check, %d/%d accepted below, max residual %.3g, stagnated %s",
                               sigma, int(np.count_nonzero(good & in_below)), nb_need,
                               float(res.max()) if res.size else 0.0, stagnated)
                if int(np.count_nonzero(good & in_below)) == nb_need:
                    keep = good & (mu >= lo)
                    abv = np.flatnonzero(keep & (mu >= sigma))
                    keep[abv[na_want:]] = False
                    sel_vals, sel_vecs = mu[keep], (Xs if keep.all() else np.asfortranarray(Xs[:, keep]))
                    del Xs
                    done = True
                    break
            # no new pair below σ for a while although some are missing: typically a cluster larger
            # than the block (a block Krylov space holds at most b vectors of one eigenspace); lock
            # what converged and restart, the missing vectors are then the nearest ones left
            if nb > best_nb:
                best_nb, best_c1, checks_since = nb, c1, 0
            elif 0 < nb < nb_need:
                checks_since += 1
                if checks_since >= 4 and c1 - best_c1 >= max(0.5 * c1, 16 * b):
                    break
            next_check = c1 + max(b, int(0.07 * c1))
            next_check += (-next_check) % b
        if verbose:
            _log.debug("window σ=%.6g lo=%.6g need=%d want=%d: %d columns, done=%s, %d locked, %s",
                       sigma, lo, need_below, want_above, c1, done, p, fac.how)
        if done:
            del Qt, Hb
            got_vals.append(sel_vals)
            got_vecs.append(sel_vecs)
            break
        # Krylov space exhausted: keep what converged (locked from now on) and restart
        # candidates: the band below σ, and above σ every Ritz value as near as the far end of that
        # band (they hog the Krylov space if left unlocked) or at least the wanted ones and a few
        theta_all = sla.eig_banded(Hb[:, :c1], lower=True, eigvals_only=True, check_finite=False)
        n_top = na_want + max(2 * b, 8)
        if np.isfinite(lo):
            n_top = max(n_top, int(np.count_nonzero(theta_all >= 1.0 / (sigma - lo))))
        groups = _ritz_banded(Hb, c1, theta_lo if np.isfinite(lo) else 0.0, min(n_top, c1 // 2))
        Ysel = np.hstack([Y for _, Y in groups])
        if Ysel.shape[1]:
            mu, Xs, res = explicit(Qt[:c1].T @ Ysel, Ylt, rr=True)
            # strictly converged ones only (loosely converged vectors would spoil the orthogonality
            # to other bands), unless restarts stopped making progress
            keep = (res <= (hard if stalled >= 2 else thresh(mu, sigma))) & (mu >= lo)
            # the two groups may overlap when few θ exist; drop duplicates by orthogonality below
            kb = np.flatnonzero(keep & (mu < sigma))
            if kb.size > nb_need:
                raise _Inconsistent(
                    f"{have_below + kb.size} pairs converged in [{lo:g}, {sigma:g}) but the inertia says {need_below}"
                )
            if np.any(keep):
                got_vals.append(mu[keep])
                got_vecs.append(np.asfortranarray(Xs[:, keep]))
                stalled = 0
            else:
                stalled += 1
        else:
            stalled += 1
        del Qt, Hb
    else:
        raise ComputationError(
            f"the sliced eigensolver did not converge near σ={sigma:g}; "
            "try a larger band, method='shift_invert', or method='dense' for small meshes"
        )
    if not got_vals:
        return np.empty(0), np.empty((n, 0))
    vals = np.concatenate(got_vals)
    below = int(np.count_nonzero(vals < sigma))
    if below != need_below:
        raise _Inconsistent(f"found {below} pairs in [{lo:g}, {sigma:g}) but the inertia says {need_below}")
    order = np.argsort(vals, kind="stable")
    if len(got_vecs) == 1:
        vecs = got_vecs.pop()
        if np.any(order != np.arange(order.size)):
            vecs = vecs[:, order]
    else:
        vecs = np.hstack(got_vecs)[:, order]
    return vals[order], np.asfortranarray(vecs)
