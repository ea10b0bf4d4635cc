"""``l1``: the lasso (basis pursuit denoising) and its ε-constrained form.

Penalized form (``mode="penalized"``), per channel, on the observed rows, in the inner product ``w``::

    min_x  ½ ‖y − A x‖²_w + α ‖x‖₁                                  (the method's eq. 2.3.9 / 4.4.5)

or, with ``joint=True``, the group lasso ``½ ‖Y − A X‖²_w + α Σ_j ‖X_j,:‖₂`` over all channels at once
(one shared support). Constrained form (``mode="constrained"``)::

    min_x  ‖x‖₁  subject to  ‖y − A x‖_w ≤ ε ‖y‖_w                    (eq. 4.4.4, ε relative)

Solved along a regularization path — by FISTA with adaptive restart (:mod:`._fista`, ``engine="fista"``,
the default: matrix-free, any dictionary, the group lasso too) or by coordinate descent on the explicit
observed-row dictionary (``engine="cd"``: :func:`specframe_pursuit.cd.weighted_lasso`, celer or
scikit-learn; the same objective; about 8× faster than FISTA at one α on the cow's MHB, but not along
the default scaled-lasso path, where many small α are solved to a tight gap: docs/benchmarks.md#inpainting)
— with ``path`` values of
``α`` in geometric sequence from ``α_max = ‖Aᵀ W y‖_∞`` (the smallest ``α`` with a zero solution; the
largest row norm for the group lasso) down to the target, each warm-started from the previous. The
constrained form is the penalized one at the ``α`` where the residual meets ε (the lasso residual grows
with ``α``): the path walks down until the residual is ``≤ ε ‖y‖_w`` and bisects in ``log α`` to a
relative ``1e-3`` between that point and the previous one; it returns the solution on the feasible side.
If ε is not met down to ``alpha_min_ratio · α_max`` that last solution is returned with a
:class:`ConvergenceWarning`.

Default ``α`` (``alpha=None``, penalized): the universal threshold at an estimated noise level,
``α = λ₀ σ̂ max_j ‖a_j‖_w`` with ``λ₀ = √(2 log m)`` (``√c + √(2 log m)`` for the group lasso): the level
that the largest correlation of ``m`` atoms with Gaussian noise of deviation ``σ`` rarely exceeds, so
an atom enters only for a correlation above the noise. ``σ̂`` is estimated jointly with the solution
(in the spirit of the scaled lasso, Sun & Zhang 2012), from the least-squares refit on the lasso's
support ``S(α)``: ``σ̂(α)² = ‖y − P_S y‖²_w / (n_r − |S|)`` (the refit removes the lasso's shrinkage,
which would otherwise inflate ``σ̂`` and ``α``; Reid, Tibshirani & Friedman 2016). The default is the
first ``α`` down the path with ``α ≤ λ₀ σ̂(α) ‖a‖_max`` (located like ε above); a signal the rule
finds indistinguishable from noise gets the zero code, and a nearly noiseless one the solution at
``alpha_min_ratio · α_max``, where the search stops. It is scale-free: scaling ``Y`` scales ``α``.

``solve(..., n_atoms=k)`` stops the path before the support (per channel; rows for ``joint``) exceeds
``k``; ``solve(..., tol=t)`` stops it where ``‖r‖_w ≤ t ‖y‖_w`` (so ``tol`` is ε of the constrained form
and overrides ``epsilon``); both act on top of the target ``α``. The residual history lists the
residual at each accepted point of the path (``‖Y‖`` at ``α_max`` first) and ends with the returned
solution's; it need not be exactly monotone (each point is solved to ``tol`` only), hence the tag
``monotone_residuals: False``. The support is the atoms with a nonzero coefficient, in the order they
entered along the path.
"""

from __future__ import annotations

from dataclasses import replace
import math
import warnings

import numpy as np

from specframe.errors import ParameterError, ResourceLimitError
from specframe.plugin.interfaces import Solver, SparseCode
from specframe.plugin.params import check_bool, check_choice, check_float, check_int
from specframe.plugin.tags import Tags

from ._code import GroupResult, assemble, channel_groups
from .cd import DEFAULT_MAX_BYTES, weighted_lasso
from ._fista import Fista, Solution, dual_norm, lipschitz
from ._path import CONTINUE, DONE, VIOLATE, follow
from ._problem import prepare
from ._warnings import ConvergenceWarning

#: Coefficients at most this fraction of the largest one are dropped from the support.
SUPPORT_RTOL = 1e-12
MODES = ("penalized", "constrained")
ENGINES = ("fista", "cd")
#: Duality-gap tolerance of each coordinate-descent solve (relative; celer's and scikit-learn's convention).
CD_TOL = 1e-8


class L1(Solver):
    """Lasso / basis pursuit denoising by FISTA with restarts, warm starts and a regularization path.

    Parameters
    ----------
    alpha : float > 0 or None
        Penalty of the penalized form ``½‖y − Ax‖²_w + α‖x‖₁`` (the scale of scikit-learn's
        ``Lasso(alpha=alpha / n_rows)``). ``None``: the scaled-lasso default (module doc). Only for
        ``mode="penalized"``.
    epsilon : float >= 0 or None
        Relative residual bound of the constrained form, ``‖y − Ax‖_w ≤ epsilon ‖y‖_w``. Only for
        ``mode="constrained"``; ``solve(tol=...)`` overrides it; one of them is needed in that mode.
    mode : 'penalized' (default) or 'constrained'
    joint : bool
        ``True``: group lasso over the channels (one shared support); ``False``: each channel alone.
    path : int >= 1
        Number of ``α`` values visited from ``α_max`` down to the target (geometric); ``1`` solves at the
        target directly.
    max_iter : int >= 1
        FISTA iterations allowed per ``α``.
    tol : float > 0
        Duality-gap tolerance of each solve, relative to ``½‖y‖²_w`` (an upper bound on the relative
        excess of the objective). Not the residual tolerance: that is ``solve(tol=...)``.
    alpha_min_ratio : float in (0, 1)
        The smallest ``α`` searched by the constrained form and the default ``α``, as a fraction of ``α_max``.
    engine : 'fista' (default) or 'cd'
        How each ``α`` of the path is solved: restarted FISTA (matrix-free: only products with the
        dictionary and its transpose), or coordinate descent on the observed-row dictionary, materialized
        (``n_r × m`` float64, at most 2 GiB; the same objective; faster than FISTA at a single α, not
        along the default scaled-lasso path; not with ``joint``).
    """

    name = "l1"
    summary = "lasso / BPDN (penalized or eps-constrained) along a regularization path: restarted FISTA, or " \
              "coordinate descent on explicit dictionaries (engine='cd')"

    def __specframe_tags__(self) -> Tags:
        return replace(super().__specframe_tags__(),
                       simultaneous=False, exact_recovery=False, monotone_residuals=False)

    def __init__(self, alpha=None, epsilon=None, mode="penalized", joint=False, path=20, max_iter=2000,
                 tol=1e-6, alpha_min_ratio=1e-4, engine="fista"):
        owner = type(self).name
        check_choice("mode", mode, MODES, owner=owner)
        check_choice("engine", engine, ENGINES, owner=owner)
        if engine == "cd" and joint:
            raise ParameterError(f"{owner}: engine='cd' solves each channel alone; the group lasso (joint=True) "
                                 "runs on engine='fista'")
        check_float("alpha", alpha, low=0.0, low_open=True, allow_none=True, owner=owner)
        check_float("epsilon", epsilon, low=0.0, allow_none=True, owner=owner)
        if mode == "penalized" and epsilon is not None:
            raise ParameterError(f"{owner}: epsilon is the bound of mode='constrained'; with mode='penalized' give "
                                 "alpha (or solve(tol=...) to stop the path at a residual)")
        if mode == "constrained" and alpha is not None:
            raise ParameterError(f"{owner}: alpha is chosen by mode='constrained' to meet epsilon; do not give both "
                                 "(use mode='penalized' for a fixed alpha)")
        check_bool("joint", joint, owner=owner)
        check_int("path", path, low=1, owner=owner)
        check_int("max_iter", max_iter, low=1, owner=owner)
        check_float("tol", tol, low=0.0, low_open=True, owner=owner)
        check_float("alpha_min_ratio", alpha_min_ratio, low=0.0, low_open=True, high=1.0, high_open=True, owner=owner)
        self.alpha = alpha
        self.epsilon = epsilon
        self.mode = mode
        self.joint = joint
        self.path = path
        self.max_iter = max_iter
        self.tol = tol
        self.alpha_min_ratio = alpha_min_ratio
        self.engine = engine


    def solve(self, atoms, Y, *, rows=None, n_atoms=None, tol=None) -> SparseCode:
        owner = self.name
        problem, budget, t = prepare(atoms, Y, rows, n_atoms, tol, owner=owner)
        eps = t if t is not None else (self.epsilon if self.mode == "constrained" else None)
        if self.mode == "constrained" and eps is None:
            raise ParameterError(f"{owner}: mode='constrained' needs a residual bound: L1(epsilon=...) or "
                                 "solve(..., tol=...)")
        engine = self.engine
        if engine == "cd" and 8 * problem.n_rows * problem.m > DEFAULT_MAX_BYTES:
            raise ResourceLimitError(f"{owner}: engine='cd' would materialize the dictionary on the observed rows "
                                     f"({problem.n_rows} × {problem.m}, "
                                     f"{8 * problem.n_rows * problem.m / 2**30:.2f} GiB, above 2 GiB): use "
                                     "engine='fista' (matrix-free), a smaller dictionary or local patches")
        L = 1.01 * lipschitz(problem)
        c = problem.Y.shape[1]
        groups = channel_groups(c, self.joint)
        default_alpha = self.mode == "penalized" and self.alpha is None
        nu_max = float(np.sqrt(problem.squared_norms().max())) if default_alpha else 0.0
        results, unmet, not_converged = [], 0, 0
        for ch in groups:
            res, missed, nc = self._solve_group(problem, ch, L, budget, eps, default_alpha, nu_max, engine)
            results.append(res)
            unmet += missed
            not_converged += nc
        if not_converged:
            warnings.warn(f"{owner}: {not_converged} FISTA solve(s) stopped at max_iter={self.max_iter} before the "
                       f"duality gap met tol={self.tol:g}; raise max_iter or tol", ConvergenceWarning,
                       stacklevel=2)
        if unmet:
            warnings.warn(f"{owner}: the residual bound {eps:g} (relative) was not met down to alpha = "
                       f"{self.alpha_min_ratio:g} * alpha_max for {unmet} channel group(s); returning that "
                       "solution (lower alpha_min_ratio to search further)", ConvergenceWarning,
                       stacklevel=2)
        return assemble(results, c)

    def _solve_group(self, problem, ch, L, budget, eps, default_alpha, nu_max, engine="fista"):
        Yg = problem.Y[:, ch]
        m = problem.m
        norm_y = problem.norm(Yg)
        zero = Solution(0.0, np.zeros((m, ch.size)), np.zeros_like(Yg), norm_y, 0)
        alpha_max = dual_norm(problem.correlate(Yg), self.joint) if norm_y > 0 else 0.0
        if alpha_max == 0.0 or L == 0.0:
            return GroupResult(ch, [], [], np.zeros((0, ch.size)), [norm_y]), 0, 0
        zero.alpha = alpha_max
        if self.mode == "penalized" and self.alpha is not None:
            end = float(self.alpha)
        else:
            end = self.alpha_min_ratio * alpha_max
        if end >= alpha_max:
            return GroupResult(ch, [], [], np.zeros((0, ch.size)), [norm_y]), 0, 0
        alphas = np.geomspace(alpha_max, end, self.path + 1)[1:]
        alphas[-1] = end
        lam0 = math.sqrt(2.0 * math.log(max(m, 2)))
        if self.joint:
            lam0 += math.sqrt(ch.size)
        columns = {}

        def classify(sol: Solution) -> int:
            if budget is not None and sol.support > budget:
                return VIOLATE
            if eps is not None and sol.residual <= eps * norm_y:
                return DONE
            if default_alpha and sol.alpha <= lam0 * nu_max * refit_sigma(problem, Yg, sol.X, columns):
                return DONE
            return CONTINUE

        if engine == "cd":
            fista = _CoordinateDescent(problem, Yg, max_epochs=50 * self.max_iter)
        else:
            fista = Fista(problem, Yg, L, joint=self.joint, max_iter=self.max_iter, tol=self.tol)
        final, accepted = follow(lambda a, warm: fista.solve(a, warm.X, warm.AX), zero, alphas, classify)
        missed = int(eps is not None and final.residual > eps * norm_y and classify(final) == CONTINUE
                     and final.alpha <= end * (1 + 1e-12))
        return self._result(problem, ch, final, accepted), missed, fista.not_converged

    def _result(self, problem, ch, final: Solution, accepted: list[Solution]) -> GroupResult:
        X = final.X.copy()
        biggest = float(np.abs(X).max()) if X.size else 0.0
        X[np.abs(X) <= SUPPORT_RTOL * biggest] = 0.0
        active = np.flatnonzero((X != 0.0).any(axis=1))
        sequence = accepted if accepted[-1] is final else accepted + [final]
        entry = np.full(problem.m, len(sequence), dtype=np.int64)
        for step, sol in enumerate(sequence):
            nz = (sol.X != 0.0).any(axis=1) & (entry == len(sequence))
            entry[nz] = step
        support = sorted(active.tolist(), key=lambda j: (entry[j], j))
        coefficients = X[support] if support else np.zeros((0, ch.size))
        history = [s.residual for s in sequence]
        history[-1] = problem.norm(problem.Y[:, ch] - problem.apply(X)) if support else problem.norm(problem.Y[:, ch])
        first = [int(entry[j]) + 1 for j in support]
        return GroupResult(ch, support, first, coefficients, history)


class _CoordinateDescent:
    """The lasso of one channel group at one ``α`` by coordinate descent, in :class:`Fista`'s form:
    ``solve(alpha, X0, AX0) -> Solution`` on the explicit observed-row dictionary (``(n_r, m)`` float64,
    rows scaled by ``√w``)."""

    def __init__(self, problem, Y: np.ndarray, max_epochs: int):
        self.problem, self.Y = problem, Y
        self.A = problem.columns(np.arange(problem.m))
        s = np.ones(problem.n_rows) if problem.w is None else np.sqrt(problem.w)
        self.As, self.Ys = s[:, None] * self.A, s[:, None] * Y
        self.max_epochs = max_epochs
        self.not_converged = 0

    def solve(self, alpha: float, X0: np.ndarray, AX0: np.ndarray | None = None) -> Solution:
        X = weighted_lasso(self.As, self.Ys, alpha, tol=CD_TOL, max_epochs=self.max_epochs,
                           warm=X0 if np.any(X0) else None)
        AX = self.A @ X
        support = int(np.count_nonzero((X != 0.0).any(axis=1)))
        return Solution(float(alpha), X, AX, self.problem.norm(self.Y - AX), support)


def refit_sigma(problem, Y: np.ndarray, X: np.ndarray, columns: dict) -> float:
    """Noise deviation estimated from the least-squares refit on the support of ``X``:
    ``sqrt(‖Y − P_S Y‖²_w / (c (n_r − |S|)))``; ``0`` when ``|S| >= n_r`` (no degree of freedom left).
    ``columns`` caches evaluated atoms across calls."""
    S = np.flatnonzero((X != 0.0).any(axis=1))
    dof = problem.n_rows - S.size
    if dof <= 0:
        return 0.0
    R = Y
    if S.size:
        missing = [int(j) for j in S if int(j) not in columns]
        if missing:
            for j, col in zip(missing, problem.columns(missing).T):
                columns[j] = col
        A_S = np.column_stack([columns[int(j)] for j in S])
        s = np.ones(problem.n_rows) if problem.w is None else np.sqrt(problem.w)
        coef = np.linalg.lstsq(s[:, None] * A_S, s[:, None] * Y, rcond=None)[0]
        R = Y - A_S @ coef
    return float(np.sqrt(problem.norm(R) ** 2 / (dof * Y.shape[1])))
