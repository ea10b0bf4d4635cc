"""``cd``: the (weighted) lasso on an explicit dictionary by coordinate descent.

Objective, per channel, on the observed rows, in the dictionary's inner product ``w``::

    min_x  ½ ‖y − A x‖²_w + α Σ_j ω_j |x_j|                     (``ω = 1``: the ``l1`` solver's penalized form)

Solved by coordinate descent with working sets and dual extrapolation (``celer``, Massias, Gramfort &
Salmon 2018) on the dense matrix ``A_r`` of the observed rows, or by scikit-learn's coordinate descent
(``sklearn.linear_model.Lasso``) when celer is not installed (``pip install celer``, or
``pip install "specframe-pursuit[cd]"``; ``backend="sklearn"`` asks for it). The duality gap is driven
below ``tol`` times the size of ``‖y‖²_w`` (each backend's own scaling of it).

The dictionary is materialized on the observed rows, so this solver is for explicit dictionaries of
moderate size (an MHB of a few thousand eigenvectors): a request above ``max_bytes`` is refused with
the size it would take. FISTA (``l1``) stays the solver for matrix-free operators (SGW by Chebyshev).

:func:`quadratic_lasso` solves the same problem given only its quadratic form,
``min ½ xᵀQx − bᵀx + α Σ ω_j |x_j|`` (``Q`` symmetric positive definite, ``k × k``), through the
Cholesky factor ``Q = RᵀR``: it is the lasso of design ``R`` and target ``R⁻ᵀ b``. The inpainting
plugin's joint objective (data fit plus Laplacian energy plus weighted l1) is of that form.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import scipy.linalg as sla

from specframe.errors import ComputationError, ParameterError, ResourceLimitError
from specframe.plugin.interfaces import Solver, SparseCode
from specframe.plugin.params import check_choice, check_float, check_int
from specframe.plugin.tags import Tags

from ._code import GroupResult, assemble
from ._problem import prepare

#: Accepted ``backend`` values.
BACKENDS = ("auto", "celer", "sklearn")
#: Default ceiling on the dense observed-row dictionary ``A_r`` (bytes).
DEFAULT_MAX_BYTES = 2 * 2**30
#: Values of ``α`` visited from ``α_max`` when ``solve`` is given ``n_atoms`` or ``tol``.
PATH = 20
#: Weights below this fraction of the largest are raised to it (celer divides by the weights).
MIN_WEIGHT_RATIO = 1e-6


def have_celer() -> bool:
    """Whether ``celer`` can be imported."""
    import importlib.util

    return importlib.util.find_spec("celer") is not None


def _backend(name: str) -> str:
    if name == "celer" and not have_celer():
        raise ParameterError("cd: backend='celer' needs the celer package: pip install celer "
                             '(or pip install "specframe-pursuit[cd]"), or use backend="sklearn"')
    if name == "auto":
        return "celer" if have_celer() else "sklearn"
    return name


def _weights(weights, m: int) -> np.ndarray:
    if weights is None:
        return np.ones(m)
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (m,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ParameterError(f"cd: weights must be {m} finite non-negative numbers (one per atom), got shape {w.shape}")
    top = float(w.max()) if m else 1.0
    return np.maximum(w, MIN_WEIGHT_RATIO * (top if top > 0 else 1.0))


def weighted_lasso(A: np.ndarray, Y: np.ndarray, alpha: float, weights=None, *, tol: float = 1e-8,
                   max_epochs: int = 50000, backend: str = "auto", warm: np.ndarray | None = None) -> np.ndarray:
    """``argmin_x ½‖y − A x‖² + alpha Σ_j weights_j |x_j|`` for each column ``y`` of ``Y``.

    ``A (p, m)`` float64, ``Y (p,)`` or ``(p, c)``; returns ``X (m,)`` or ``(m, c)``. ``warm (m, c)``
    starts the descent there (celer and scikit-learn both accept it).
    """
    A = np.asarray(A, dtype=np.float64)
    Yc = np.asarray(Y, dtype=np.float64)
    one = Yc.ndim == 1
    Yc = Yc[:, None] if one else Yc
    p, m = A.shape
    w = _weights(weights, m)
    engine = _backend(backend)
    X = np.zeros((m, Yc.shape[1]))
    A_f = np.asfortranarray(A)
    for c in range(Yc.shape[1]):
        y = Yc[:, c]
        if not np.any(y):
            continue
        x0 = None if warm is None else np.asarray(warm, dtype=np.float64).reshape(m, -1)[:, c]
        if engine == "celer":
            import celer

            model = celer.Lasso(alpha=alpha / p, weights=w, fit_intercept=False, tol=tol, max_epochs=max_epochs,
                                warm_start=x0 is not None)
            if x0 is not None:
                model.coef_ = x0.copy()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # convergence is checked below, through the gap
                model.fit(A_f, y)
            X[:, c] = model.coef_
        else:
            from sklearn.linear_model import Lasso

            model = Lasso(alpha=alpha / p, fit_intercept=False, tol=tol, max_iter=max_epochs,
                          warm_start=x0 is not None, selection="cyclic")
            if x0 is not None:
                model.coef_ = x0 * w
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model.fit(A_f / w, y)  # the weighted lasso in the scaled variables x_j ω_j
            X[:, c] = model.coef_ / w
    if not np.all(np.isfinite(X)):
        raise ComputationError("cd: coordinate descent gave non-finite coefficients (is the dictionary finite?)")
    return X[:, 0] if one else X


def quadratic_factor(Q: np.ndarray) -> np.ndarray:
    """The upper Cholesky factor ``R`` of ``Q = RᵀR`` (``Q (k, k)`` symmetric positive definite)."""
    try:
        return sla.cholesky(np.asarray(Q, dtype=np.float64), lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        raise ComputationError("quadratic_lasso: the quadratic form is not positive definite "
                               "(add a small ridge, or fewer atoms than observed rows)") from None


def quadratic_lasso(Q: np.ndarray | None, B: np.ndarray, alpha: float, weights=None, *,
                    factor: np.ndarray | None = None, **options) -> np.ndarray:
    """``argmin_x ½ xᵀQx − bᵀx + alpha Σ_j weights_j |x_j|`` for each column ``b`` of ``B (k, c)``.

    ``Q (k, k)`` symmetric positive definite, or its :func:`quadratic_factor` as ``factor`` (then ``Q``
    may be None: one factorization serves many ``alpha``). ``alpha = 0`` gives ``Q⁻¹B`` (two triangular
    solves). ``options`` go to :func:`weighted_lasso`.
    """
    R = quadratic_factor(Q) if factor is None else factor
    target = sla.solve_triangular(R, np.asarray(B, dtype=np.float64), trans="T", check_finite=False)
    if alpha == 0:
        return sla.solve_triangular(R, target, check_finite=False)
    return weighted_lasso(R, target, alpha, weights, **options)


class CD(Solver):
    """The (weighted) lasso on an explicit dictionary by coordinate descent (see the module doc).

    Parameters
    ----------
    alpha : float > 0 or None
        Penalty ``α`` of ``½‖y − Ax‖²_w + α Σ ω_j |x_j|`` (the ``l1`` solver's scale). ``None``:
        ``alpha_ratio · α_max`` with ``α_max = max_j |a_jᵀ W y| / ω_j`` per channel (the smallest ``α`` with
        a zero solution).
    alpha_ratio : float in (0, 1)
        See ``alpha``.
    weights : (m,) array of non-negative numbers or None
        ``ω``, one per atom (``None``: all 1).
    tol : float > 0
        Duality-gap tolerance (module doc).
    max_epochs : int >= 1
    backend : 'auto' (celer if installed, else scikit-learn), 'celer' or 'sklearn'
    max_bytes : int
        Refuse to materialize an observed-row dictionary larger than this.
    """

    name = "cd"
    summary = "weighted lasso on an explicit dictionary by coordinate descent (celer, or scikit-learn)"

    def __specframe_tags__(self) -> Tags:
        return replace(super().__specframe_tags__(), simultaneous=False, exact_recovery=False,
                       monotone_residuals=False)

    def __init__(self, alpha=None, alpha_ratio=1e-2, weights=None, tol=1e-8, max_epochs=50000, backend="auto",
                 max_bytes=DEFAULT_MAX_BYTES):
        owner = type(self).name
        check_float("alpha", alpha, low=0.0, low_open=True, allow_none=True, owner=owner)
        check_float("alpha_ratio", alpha_ratio, low=0.0, low_open=True, high=1.0, high_open=True, owner=owner)
        check_float("tol", tol, low=0.0, low_open=True, owner=owner)
        check_int("max_epochs", max_epochs, low=1, owner=owner)
        check_choice("backend", backend, BACKENDS, owner=owner)
        check_int("max_bytes", max_bytes, low=1, owner=owner)
        self.alpha = alpha
        self.alpha_ratio = alpha_ratio
        self.weights = weights
        self.tol = tol
        self.max_epochs = max_epochs
        self.backend = backend
        self.max_bytes = max_bytes

    def solve(self, atoms, Y, *, rows=None, n_atoms=None, tol=None) -> SparseCode:
        problem, budget, t = prepare(atoms, Y, rows, n_atoms, tol, owner=self.name)
        need = 8 * problem.n_rows * problem.m
        if need > self.max_bytes:
            raise ResourceLimitError(f"cd: the dictionary on the observed rows would take {need / 2**30:.2f} GiB "
                                     f"({problem.n_rows} × {problem.m}), above max_bytes = {self.max_bytes / 2**30:.2f} "
                                     "GiB: use the matrix-free l1 solver, a smaller dictionary, or local patches")
        A = problem.columns(np.arange(problem.m))
        s = np.ones(problem.n_rows) if problem.w is None else np.sqrt(problem.w)
        A, Yw = s[:, None] * A, s[:, None] * problem.Y
        w = _weights(self.weights, problem.m)
        results = []
        for c in range(Yw.shape[1]):
            results.append(self._channel(A, Yw[:, c], w, c, budget, t))
        return assemble(results, Yw.shape[1])

    def _channel(self, A, y, w, c, budget, t) -> GroupResult:
        """One channel: the lasso at the target ``α``; with ``n_atoms``/``tol``, down a path of
        :data:`PATH` values from ``α_max`` that stops before the support exceeds ``n_atoms`` or once
        the residual is ``≤ tol ‖y‖`` (the ``l1`` solver's convention)."""
        norm_y = float(np.linalg.norm(y))
        alpha_max = float(np.max(np.abs(A.T @ y) / w)) if norm_y > 0 else 0.0
        if alpha_max == 0.0:
            return GroupResult(np.array([c]), [], [], np.zeros((0, 1)), [norm_y])
        target = self.alpha if self.alpha is not None else self.alpha_ratio * alpha_max
        if target >= alpha_max:
            return GroupResult(np.array([c]), [], [], np.zeros((0, 1)), [norm_y])
        alphas = [target] if budget is None and t is None else list(np.geomspace(alpha_max, target, PATH + 1)[1:])
        x, history, entry = np.zeros(A.shape[1]), [norm_y], np.zeros(A.shape[1], dtype=np.int64)
        for step, alpha in enumerate(alphas, start=1):
            x_new = weighted_lasso(A, y, alpha, w, tol=self.tol, max_epochs=self.max_epochs, backend=self.backend,
                                   warm=x if step > 1 else None)
            if budget is not None and np.count_nonzero(x_new) > budget:
                break
            fresh = (x_new != 0) & (entry == 0)
            entry[fresh] = step
            x = x_new
            history.append(float(np.linalg.norm(y - A @ x)))
            if t is not None and history[-1] <= t * norm_y:
                break
        support = sorted(np.flatnonzero(x).tolist(), key=lambda j: (entry[j], j))
        return GroupResult(np.array([c]), support, [int(entry[j]) for j in support], x[support][:, None], history)
