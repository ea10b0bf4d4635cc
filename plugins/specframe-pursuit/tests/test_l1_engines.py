"""The ``l1`` solver's two engines solve the same lasso: coordinate descent (``engine="cd"``) and
restarted FISTA (the default) reach the same objective and the same support, with a fixed α and with
the scaled-lasso default."""

from __future__ import annotations

import numpy as np
import pytest

from specframe.errors import ParameterError
from specframe_pursuit.l1 import L1


def _dense(code, m: int, c: int) -> np.ndarray:
    X = np.zeros((m, code.coefficients.shape[1]))
    X[code.support] = code.coefficients
    return X[:, c]


def _objective(A, y, x, alpha):
    r = y - A @ x
    return 0.5 * float(r @ r) + alpha * float(np.abs(x).sum())


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((120, 300))
    A /= np.linalg.norm(A, axis=0)
    x = np.zeros((300, 2))
    for c in range(2):
        x[rng.choice(300, 8, replace=False), c] = rng.standard_normal(8) * 3
    return A, A @ x + 0.01 * rng.standard_normal((120, 2))


def test_cd_and_fista_reach_the_same_objective_at_a_fixed_alpha(problem):
    A, Y = problem
    cd = L1(alpha=0.05, engine="cd").solve(A, Y)
    fi = L1(alpha=0.05, tol=1e-10, max_iter=20000).solve(A, Y)
    for c in range(2):
        oc = _objective(A, Y[:, c], _dense(cd, 300, c), 0.05)
        of = _objective(A, Y[:, c], _dense(fi, 300, c), 0.05)
        assert oc == pytest.approx(of, rel=1e-7)
        assert oc <= of * (1 + 1e-9)  # coordinate descent is at least as close to the optimum


def test_cd_and_fista_find_the_same_support_with_the_default_alpha(problem):
    A, Y = problem
    cd = L1(engine="cd").solve(A, Y)
    fi = L1(tol=1e-10, max_iter=20000).solve(A, Y)
    assert sorted(cd.support.tolist()) == sorted(fi.support.tolist())
    np.testing.assert_allclose(_dense(cd, 300, 0), _dense(fi, 300, 0), atol=1e-4)


def test_cd_refuses_the_group_lasso():
    with pytest.raises(ParameterError, match="engine='cd' solves each channel alone"):
        L1(joint=True, engine="cd")
