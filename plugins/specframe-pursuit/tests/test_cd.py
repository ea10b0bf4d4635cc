"""The coordinate-descent lasso (``cd``) against FISTA (``l1``) and scikit-learn's Lasso on the same objective."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import Lasso

from specframe.errors import ParameterError, ResourceLimitError
from specframe.plugin import registry
from specframe_pursuit.cd import have_celer, quadratic_lasso, weighted_lasso

BACKENDS = ["sklearn"] + (["celer"] if have_celer() else [])


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((150, 60))
    x = np.zeros((60, 2))
    x[[3, 17, 40], 0] = [2.0, -1.5, 1.0]
    x[[5, 17], 1] = [1.0, 3.0]
    Y = A @ x + 0.01 * rng.standard_normal((150, 2))
    return A, Y


def _dense(code, m):
    X = np.zeros((m, code.coefficients.shape[1]))
    X[code.support] = code.coefficients
    return X


@pytest.mark.parametrize("backend", BACKENDS)
def test_cd_agrees_with_fista_and_scikit_learn(problem, backend):
    A, Y = problem
    alpha = 2.0
    cd = _dense(registry.create("solver", "cd", alpha=alpha, backend=backend, tol=1e-12).solve(A, Y), 60)
    fista = _dense(registry.create("solver", "l1", alpha=alpha, tol=1e-12, max_iter=50000).solve(A, Y), 60)
    ref = np.column_stack([Lasso(alpha=alpha / A.shape[0], fit_intercept=False, tol=1e-14, max_iter=10**6)
                           .fit(A, Y[:, c]).coef_ for c in range(2)])
    assert np.abs(cd - ref).max() < 1e-6
    assert np.abs(cd - fista).max() < 1e-5


@pytest.mark.parametrize("backend", BACKENDS)
def test_weighted_lasso_is_the_lasso_of_the_scaled_columns(problem, backend):
    A, Y = problem
    w = np.linspace(0.5, 3.0, 60)
    x = weighted_lasso(A, Y[:, 0], 1.5, w, backend=backend, tol=1e-12)
    z = Lasso(alpha=1.5 / A.shape[0], fit_intercept=False, tol=1e-14, max_iter=10**6).fit(A / w, Y[:, 0]).coef_
    assert np.abs(x - z / w).max() < 1e-6


def test_observed_rows_and_the_inner_product_are_those_of_l1(problem):
    A, Y = problem
    rows = np.arange(0, 150, 2)
    cd = _dense(registry.create("solver", "cd", alpha=1.0, tol=1e-12).solve(A, Y, rows=rows), 60)
    fista = _dense(registry.create("solver", "l1", alpha=1.0, tol=1e-12, max_iter=50000).solve(A, Y, rows=rows), 60)
    assert np.abs(cd - fista).max() < 1e-5


def test_quadratic_lasso_meets_the_subgradient_conditions(problem):
    A, Y = problem
    Q, B = A.T @ A + 0.1 * np.eye(60), A.T @ Y
    w = np.linspace(1.0, 2.0, 60)
    X = quadratic_lasso(Q, B, 5.0, w, tol=1e-12)
    grad = Q @ X - B
    active = X != 0
    bound = 5.0 * np.broadcast_to(w[:, None], X.shape)
    assert active.any()
    assert np.abs(grad[active] + bound[active] * np.sign(X[active])).max() < 1e-5
    assert np.all(np.abs(grad[~active]) <= bound[~active] + 1e-6)
    assert np.allclose(quadratic_lasso(Q, B, 0.0), np.linalg.solve(Q, B))


def test_cd_refuses_what_it_does_not_do(problem):
    A, Y = problem
    code = registry.create("solver", "cd", alpha=1e-3).solve(A, Y, n_atoms=3)  # the path stops before 3 atoms
    assert 0 < np.count_nonzero(_dense(code, 60)[:, 0]) <= 3
    with pytest.raises(ResourceLimitError, match="GiB"):
        registry.create("solver", "cd", alpha=1.0, max_bytes=1000).solve(A, Y)
    with pytest.raises(ParameterError, match="weights"):
        registry.create("solver", "cd", alpha=1.0, weights=np.ones(3)).solve(A, Y)
