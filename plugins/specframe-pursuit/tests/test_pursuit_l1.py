"""Tests of the l1 solver (lasso, group lasso, ε-constrained form) and the scikit-learn LARS adapter."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from specframe.errors import ParameterError

from specframe_pursuit import L1, ConvergenceWarning, SklearnLassoLars

sklearn_lm = pytest.importorskip("sklearn.linear_model")


def lasso_objective(A, Y, X, alpha, joint=False):
    R = Y - A @ X
    penalty = np.sqrt((X * X).sum(axis=1)).sum() if joint else np.abs(X).sum()
    return 0.5 * float((R * R).sum()) + alpha * penalty


def noisy_sparse(seed, n=60, m=100, k=5, channels=1, noise=0.1):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, m))
    A /= np.linalg.norm(A, axis=0)
    support = rng.choice(m, size=k, replace=False)
    X = np.zeros((m, channels))
    X[support] = rng.uniform(1.0, 3.0, size=(k, channels)) * rng.choice([-1.0, 1.0], size=(k, channels))
    return A, A @ X + noise * rng.standard_normal((n, channels)), support


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("fraction", [0.5, 0.1, 0.01])
def test_lasso_objective_matches_sklearn(h, seed, fraction):
    """½‖y − Ax‖² + α‖x‖₁ is scikit-learn's Lasso objective times n with alpha_sklearn = α / n."""
    A, Y, _ = noisy_sparse(seed)
    y = Y[:, 0]
    n, m = A.shape
    alpha = fraction * np.abs(A.T @ y).max()
    code = L1(alpha=alpha, tol=1e-10, max_iter=20000).solve(A, y)
    ours = lasso_objective(A, y, h.dense_coefficients(code, m)[:, 0], alpha)
    sk = sklearn_lm.Lasso(alpha=alpha / n, fit_intercept=False, tol=1e-12, max_iter=200000).fit(A, y)
    ref = lasso_objective(A, y, sk.coef_, alpha)
    assert abs(ours - ref) <= 1e-6 * ref
    assert ours >= ref - 1e-9 * ref  # scikit-learn's optimum is not beaten by more than round-off
    assert set(code.support.tolist()) == set(np.flatnonzero(np.abs(sk.coef_) > 1e-8).tolist())
    # and the LARS adapter, solving exactly on the path
    lars = SklearnLassoLars(alpha=alpha).solve(A, y)
    assert abs(lasso_objective(A, y, h.dense_coefficients(lars, m)[:, 0], alpha) - ref) <= 1e-6 * ref


def test_group_lasso_objective_matches_sklearn_multitask_lasso(h):
    A, Y, _ = noisy_sparse(4, channels=3)
    n, m = A.shape
    alpha = 0.2 * np.sqrt(((A.T @ Y) ** 2).sum(axis=1)).max()
    code = L1(alpha=alpha, joint=True, tol=1e-10, max_iter=20000).solve(A, Y)
    X = h.dense_coefficients(code, m)
    sk = sklearn_lm.MultiTaskLasso(alpha=alpha / n, fit_intercept=False, tol=1e-12, max_iter=200000).fit(A, Y)
    ref = lasso_objective(A, Y, sk.coef_.T, alpha, joint=True)
    assert abs(lasso_objective(A, Y, X, alpha, joint=True) - ref) <= 1e-6 * ref
    assert np.all((X != 0).all(axis=1) == (X != 0).any(axis=1))  # one support for all channels


def test_lasso_lars_adapter_equals_sklearn_lasso_lars(h):
    A, Y, _ = noisy_sparse(5, channels=2)
    n, m = A.shape
    alpha = 0.05 * np.abs(A.T @ Y).max()
    code = SklearnLassoLars(alpha=alpha).solve(A, Y)
    sk = sklearn_lm.LassoLars(alpha=alpha / n, fit_intercept=False).fit(A, Y)
    np.testing.assert_allclose(h.dense_coefficients(code, m), sk.coef_.T, atol=1e-10)


@pytest.mark.parametrize("epsilon", [0.3, 0.1, 0.02])
def test_constrained_form_meets_epsilon(h, epsilon):
    """min ‖x‖₁ s.t. ‖y − Ax‖ ≤ ε‖y‖: the residual sits just inside the bound (the root-find on α is
    to 1e-3 in α), and it is the lasso solution at some α (the same as LARS, which is exact)."""
    A, Y, _ = noisy_sparse(6, noise=0.01)
    y = Y[:, 0]
    norm = np.linalg.norm(y)
    code = L1(mode="constrained", epsilon=epsilon, tol=1e-9).solve(A, y)
    r = code.residuals[-1]
    assert r <= epsilon * norm and r >= (1 - 1e-2) * epsilon * norm
    assert np.isclose(r, np.linalg.norm(y - A @ h.dense_coefficients(code, 100)[:, 0]), rtol=1e-9)
    # solve(tol=) is the same bound, in either mode
    same = L1(tol=1e-9, alpha=1e-6).solve(A, y, tol=epsilon)
    np.testing.assert_allclose(same.residuals[-1], r, rtol=2e-3)
    lars = SklearnLassoLars(alpha=1e-6).solve(A, y, tol=epsilon)
    assert lars.residuals[-1] <= epsilon * norm * (1 + 1e-9)
    l1_ours = np.abs(code.coefficients).sum()
    l1_lars = np.abs(lars.coefficients).sum()
    assert abs(l1_ours - l1_lars) <= 5e-3 * l1_lars


def test_unreachable_epsilon_warns_and_returns_the_last_point(h):
    rng = np.random.default_rng(0)
    A = rng.standard_normal((60, 20))  # overdetermined: the least-squares residual is the floor
    y = rng.standard_normal(60)
    with pytest.warns(ConvergenceWarning, match="not met"):
        code = L1(mode="constrained", epsilon=1e-3).solve(A, y)
    assert np.all(np.isfinite(code.coefficients))
    with pytest.raises(ParameterError, match="needs a residual bound"):
        L1(mode="constrained").solve(A, y)


def test_n_atoms_bounds_the_support(h):
    A, Y, support = noisy_sparse(7, channels=3)
    for joint in (False, True):
        for k in (1, 3, 8):
            code = L1(joint=joint).solve(A, Y, n_atoms=k)
            if joint:
                assert len(code.support) <= k
            for c in range(3):
                assert 1 <= np.count_nonzero(code.coefficients[:, c]) <= k
    for k in (1, 3, 8):
        lars = SklearnLassoLars().solve(A, Y, n_atoms=k)
        assert all(np.count_nonzero(lars.coefficients[:, c]) <= k for c in range(3))


def test_default_alpha(h):
    """The default α (universal threshold at the refitted noise level) is scale-free, finds the planted
    atoms of a noisy sparse signal, and selects (almost) nothing in pure noise."""
    A, Y, support = noisy_sparse(8, n=200, m=400, k=8)
    y = Y[:, 0]
    code = L1().solve(A, y)
    assert set(support.tolist()) <= set(code.support.tolist())
    assert len(code.support) <= 3 * len(support)
    scaled = L1().solve(A, 1e3 * y)
    assert scaled.support.tolist() == code.support.tolist()
    np.testing.assert_allclose(scaled.coefficients, 1e3 * code.coefficients, rtol=1e-6, atol=1e-9)
    lars = SklearnLassoLars().solve(A, y)
    assert set(lars.support.tolist()) == set(code.support.tolist())
    noise = np.random.default_rng(9).standard_normal(200)
    assert len(L1().solve(A, noise).support) <= 2
    assert len(SklearnLassoLars().solve(A, noise).support) <= 2


def test_path_and_warm_starts_do_not_change_the_solution(h):
    A, Y, _ = noisy_sparse(10)
    alpha = 0.05 * np.abs(A.T @ Y).max()
    objectives = []
    for path in (1, 5, 40):
        code = L1(alpha=alpha, path=path, tol=1e-10, max_iter=50000).solve(A, Y)
        objectives.append(lasso_objective(A, Y, h.dense_coefficients(code, 100), alpha))
        assert len(code.residuals) == path + 1
    assert max(objectives) - min(objectives) <= 1e-7 * min(objectives)


@pytest.mark.parametrize("solver", [L1(alpha=0.1), L1(joint=True), L1(mode="constrained", epsilon=0.2),
                                    SklearnLassoLars(alpha=0.1), SklearnLassoLars()], ids=repr)
def test_rows_and_weights(h, solver):
    rng = np.random.default_rng(11)
    A, Y, _ = noisy_sparse(11, n=80, m=120, channels=2)
    rows = np.sort(rng.choice(80, size=50, replace=False))
    Yg = Y.copy()
    Yg[np.setdiff1d(np.arange(80), rows)] = 1e3
    sliced = solver.solve(A[rows], Y[rows], n_atoms=10)
    for dictionary in (A, h.MatrixOperator(A)):
        masked = solver.solve(dictionary, Yg, rows=rows, n_atoms=10)
        assert masked.support.tolist() == sliced.support.tolist()
        np.testing.assert_allclose(masked.coefficients, sliced.coefficients, rtol=1e-7, atol=1e-9)
    w = rng.uniform(0.2, 2.0, size=80)
    s = np.sqrt(w)[:, None]
    weighted = solver.solve(h.MatrixOperator(A, inner_product=w), Y)
    scaled = solver.solve(s * A, s * Y)
    assert weighted.support.tolist() == scaled.support.tolist()
    np.testing.assert_allclose(weighted.coefficients, scaled.coefficients, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(weighted.residuals, scaled.residuals, rtol=1e-7)


def test_max_iter_warns():
    A, Y, _ = noisy_sparse(12)
    with pytest.warns(ConvergenceWarning, match="max_iter"):
        code = L1(alpha=1e-3, max_iter=1, path=1).solve(A, Y)
    assert np.all(np.isfinite(code.coefficients))


def test_l1_parameters_are_validated():
    bad = [dict(mode="exact"), dict(alpha=0.0), dict(alpha=-1.0), dict(alpha=float("inf")), dict(epsilon=-0.1),
           dict(epsilon=0.1), dict(mode="constrained", alpha=1.0), dict(joint=1), dict(path=0),
           dict(max_iter=0), dict(tol=0.0), dict(alpha_min_ratio=1.0), dict(alpha_min_ratio=0.0)]
    for kwargs in bad:
        with pytest.raises(ParameterError):
            L1(**kwargs)
    for kwargs in (dict(alpha=0.0), dict(max_iter=0), dict(alpha_min_ratio=2.0)):
        with pytest.raises(ParameterError):
            SklearnLassoLars(**kwargs)


def test_zero_and_orthogonal_signals_give_the_empty_code():
    rng = np.random.default_rng(0)
    A = np.vstack([rng.standard_normal((10, 30)), np.zeros((5, 30))])
    for solver in (L1(), L1(joint=True), SklearnLassoLars()):
        for y in (np.zeros(15), np.r_[np.zeros(10), np.ones(5)]):
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                code = solver.solve(A, y)
            assert code.support.size == 0 and code.residuals == [float(np.linalg.norm(y))]
