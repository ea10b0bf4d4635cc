"""Tests of the greedy pursuits (omp, somp, mp, smp) and the scikit-learn OMP adapter.

Run from the project root: ``pytest plugins/specframe-pursuit/tests -q -p no:cacheprovider``.
"""

from __future__ import annotations

import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from specframe.plugin import registry
from specframe.errors import ParameterError, ResourceLimitError
from specframe.plugin.interfaces import SparseCode

from specframe_pursuit import CD, MP, OMP, ORMP, SMP, SOMP, SORMP, L1, PursuitWarning, SklearnLassoLars, SklearnOMP, Truncation

sklearn_lm = pytest.importorskip("sklearn.linear_model")

SHAPES = [(50, 80, 10), (100, 300, 30), (200, 150, 60), (40, 400, 25)]


# --- OMP against scikit-learn ---------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("n, m, k", SHAPES)
def test_omp_equals_sklearn_orthogonal_mp(h, seed, n, m, k):
    rng = np.random.default_rng(seed)
    A = h.gaussian_dictionary(rng, n, m)
    y = rng.standard_normal(n)
    code = OMP().solve(A, y, n_atoms=k)
    path = sklearn_lm.orthogonal_mp(A, y, n_nonzero_coefs=k, return_path=True)
    ref = path[:, -1]
    # same atoms, in the same order of selection (the path adds one atom per step)
    order = [int(np.flatnonzero(path[:, s] != 0)[~np.isin(np.flatnonzero(path[:, s] != 0),
                                                         np.flatnonzero(path[:, s - 1] != 0))][0])
             if s else int(np.flatnonzero(path[:, 0])[0]) for s in range(k)]
    assert code.support.tolist() == order
    np.testing.assert_allclose(h.dense_coefficients(code, m)[:, 0], ref, rtol=0, atol=1e-10)
    assert len(code.residuals) == k + 1
    np.testing.assert_allclose(code.residuals[-1], np.linalg.norm(y - A @ ref), rtol=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_omp_tol_matches_sklearn_squared_tol(h, seed):
    """specframe's tol is relative (‖r‖ ≤ tol ‖y‖); scikit-learn's is the squared absolute norm."""
    rng = np.random.default_rng(seed)
    A = h.gaussian_dictionary(rng, 80, 200)
    y = A[:, :30] @ rng.standard_normal(30) + 0.01 * rng.standard_normal(80)
    tol = 0.05
    code = OMP().solve(A, y, tol=tol)
    ref = sklearn_lm.orthogonal_mp(A, y, tol=(tol * np.linalg.norm(y)) ** 2)
    assert sorted(code.support.tolist()) == np.flatnonzero(ref).tolist()
    np.testing.assert_allclose(h.dense_coefficients(code, 200)[:, 0], ref, atol=1e-10)
    assert code.residuals[-1] <= tol * np.linalg.norm(y) < code.residuals[-2]


def test_omp_multichannel_is_per_channel_sklearn(h):
    rng = np.random.default_rng(5)
    A = h.gaussian_dictionary(rng, 60, 120)
    Y = rng.standard_normal((60, 3))
    code = OMP().solve(A, Y, n_atoms=8)
    ref = sklearn_lm.orthogonal_mp(A, Y, n_nonzero_coefs=8)
    np.testing.assert_allclose(h.dense_coefficients(code, 120), ref, atol=1e-10)
    assert code.coefficients.shape == (len(code.support), 3)
    assert np.isclose(code.residuals[-1], np.linalg.norm(Y - A @ ref))


def test_sklearn_omp_adapter_equals_omp(h):
    rng = np.random.default_rng(8)
    A = h.gaussian_dictionary(rng, 70, 150)
    Y = rng.standard_normal((70, 2))
    for kwargs in ({"n_atoms": 12}, {"tol": 0.3}, {"n_atoms": 12, "tol": 0.6}, {}):
        ours = OMP().solve(A, Y, **kwargs)
        for precompute in (False, True):
            theirs = SklearnOMP(precompute=precompute).solve(A, Y, **kwargs)
            assert theirs.support.tolist() == ours.support.tolist(), kwargs
            np.testing.assert_allclose(theirs.coefficients, ours.coefficients, atol=1e-10)
            np.testing.assert_allclose(theirs.residuals, ours.residuals, rtol=1e-9)


def test_sklearn_omp_refuses_a_large_operator(h):
    A = h.gaussian_dictionary(np.random.default_rng(0), 200, 300)
    with pytest.raises(ResourceLimitError, match="max_dense_mib"):
        SklearnOMP(max_dense_mib=0.1).solve(h.MatrixOperator(A), A[:, 0], n_atoms=2)
    # an ndarray is already dense: accepted whatever its size
    SklearnOMP(max_dense_mib=0.1).solve(A, A[:, 0], n_atoms=2)


# --- S-OMP ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(5))
def test_somp_with_one_channel_equals_omp(h, seed):
    rng = np.random.default_rng(seed)
    A = h.gaussian_dictionary(rng, 90, 200, unit=False)
    y = rng.standard_normal(90)
    a = OMP().solve(A, y, n_atoms=25)
    b = SOMP().solve(A, y[:, None], n_atoms=25)
    assert a.support.tolist() == b.support.tolist()
    np.testing.assert_allclose(a.coefficients, b.coefficients, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.residuals, b.residuals, rtol=1e-12)


def naive_somp(A, Y, k):
    """Algorithm 1 of the method written directly (least squares from scratch at every step), with the
    selection normalized by the atom norms."""
    norms = np.linalg.norm(A, axis=0)
    support, R = [], Y.copy()
    for _ in range(k):
        score = np.abs(A.T @ R).sum(axis=1) / norms
        score[support] = -np.inf
        support.append(int(np.argmax(score)))
        X = np.linalg.lstsq(A[:, support], Y, rcond=None)[0]
        R = Y - A[:, support] @ X
    return support, X


@pytest.mark.parametrize("seed", range(4))
def test_somp_follows_algorithm_1(h, seed):
    rng = np.random.default_rng(seed)
    A = h.gaussian_dictionary(rng, 80, 160, unit=False) * rng.uniform(0.2, 5.0, size=160)
    Y = rng.standard_normal((80, 3))
    support, X = naive_somp(A, Y, 20)
    code = SOMP().solve(A, Y, n_atoms=20)
    assert code.support.tolist() == support
    np.testing.assert_allclose(code.coefficients, X, atol=1e-10)
    assert SOMP.get_tags()["simultaneous"] is True and OMP.get_tags()["simultaneous"] is False


def test_selection_does_not_depend_on_atom_scaling(h):
    rng = np.random.default_rng(3)
    A = h.gaussian_dictionary(rng, 60, 100)
    Y = rng.standard_normal((60, 3))
    scales = rng.uniform(0.01, 100.0, size=100)
    for solver in (OMP(), SOMP(), MP(), SMP()):
        a = solver.solve(A, Y, n_atoms=10)
        b = solver.solve(A * scales, Y, n_atoms=10)
        assert a.support.tolist() == b.support.tolist(), solver
        np.testing.assert_allclose(b.coefficients * scales[b.support, None], a.coefficients, atol=1e-10)


# --- MP -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("m", [64, 40])
def test_mp_equals_omp_on_an_orthonormal_dictionary(h, seed, m):
    """On orthonormal atoms, projecting on the newest atom is the least-squares fit (section 3.3.1)."""
    rng = np.random.default_rng(seed)
    Q = np.linalg.qr(rng.standard_normal((64, 64)))[0][:, :m]
    Y = rng.standard_normal((64, 3))
    for mp, omp in ((MP(), OMP()), (SMP(), SOMP())):
        a = mp.solve(Q, Y, n_atoms=15)
        b = omp.solve(Q, Y, n_atoms=15)
        assert a.support.tolist() == b.support.tolist()
        np.testing.assert_allclose(a.coefficients, b.coefficients, atol=1e-12)
        np.testing.assert_allclose(a.residuals, b.residuals, rtol=1e-10)


def test_mp_reselects_atoms_and_sums_their_coefficients(h):
    rng = np.random.default_rng(1)
    A = h.gaussian_dictionary(rng, 30, 12)
    y = rng.standard_normal(30)
    code = MP(max_iter=3000).solve(A, y, n_atoms=12)
    r = np.asarray(code.residuals)
    assert len(r) <= 3001 and len(code.support) <= 12 and len(set(code.support.tolist())) == len(code.support)
    assert np.all(np.diff(r) <= 1e-12 * r[0])
    assert np.isclose(r[-1], np.linalg.norm(y - A[:, code.support] @ code.coefficients[:, 0]), rtol=1e-10)
    # with enough iterations MP converges to the least-squares fit on the atoms it uses (it stops once the
    # residual is orthogonal to every atom)
    ls = np.linalg.lstsq(A[:, code.support], y, rcond=None)[0]
    np.testing.assert_allclose(code.coefficients[:, 0], ls, atol=1e-6)
    # classic MP: n_atoms iterations by default
    assert len(MP().solve(A, y, n_atoms=5).residuals) == 6


def test_mp_support_bound_stops_a_channel(h):
    rng = np.random.default_rng(2)
    A = h.gaussian_dictionary(rng, 40, 80)
    Y = rng.standard_normal((40, 2))
    code = MP(max_iter=500).solve(A, Y, n_atoms=4)
    for c in range(2):
        assert np.count_nonzero(code.coefficients[:, c]) <= 4


# --- exact recovery -------------------------------------------------------------------------------


def test_exact_recovery_of_sparse_signals_on_gaussian_dictionaries(h):
    """n=128, m=256 Gaussian unit-norm dictionaries, k=10 (and 20) random atoms with Gaussian
    coefficients, 50 seeds each: OMP and S-OMP (3 channels, shared support) recover support and
    coefficients (to 1e-9) in 50 of 50 cases at k=10 and in at least 49 of 50 at k=20 (measured:
    50/50 for both); recovery is exact to round-off, the residual ~1e-15 ‖Y‖."""
    for k, needed in ((10, 50), (20, 49)):
        for solver, channels in ((OMP(), 1), (SOMP(), 3)):
            successes = 0
            for seed in range(50):
                A, Y, support, X = h.sparse_problem(seed, k=k, channels=channels)
                code = solver.solve(A, Y, n_atoms=k)
                order = np.argsort(code.support)
                if (np.array_equal(code.support[order], np.sort(support))
                        and np.allclose(code.coefficients[order], X[np.argsort(support)], rtol=0, atol=1e-9)):
                    successes += 1
                    assert code.residuals[-1] <= 1e-12 * np.linalg.norm(Y)
            assert successes >= needed, (solver, k, successes)


def test_pursuit_stops_at_a_zero_residual(h):
    A, Y, support, _ = h.sparse_problem(0, k=6, channels=3)
    for solver in (OMP(), SOMP()):
        code = solver.solve(A, Y, n_atoms=40)
        assert sorted(code.support.tolist()) == sorted(support.tolist())
        assert code.residuals[-1] <= 1e-12 * code.residuals[0]


# --- stopping -------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", [OMP(), SOMP(), MP(), SMP()], ids=repr)
def test_stopping_rules(h, solver):
    rng = np.random.default_rng(4)
    A = h.gaussian_dictionary(rng, 100, 200)
    Y = rng.standard_normal((100, 3))
    norm = np.linalg.norm(Y)
    simultaneous = solver.get_tags()["simultaneous"]
    by_count = solver.solve(A, Y, n_atoms=7)
    assert len(by_count.residuals) == 8
    assert all(np.count_nonzero(by_count.coefficients[:, c]) <= 7 for c in range(3))
    by_tol = solver.solve(A, Y, tol=0.5)
    X = h.dense_coefficients(by_tol, 200)
    if simultaneous:
        assert np.linalg.norm(Y - A @ X) <= 0.5 * norm
    else:
        for c in range(3):
            assert np.linalg.norm(Y[:, c] - A @ X[:, c]) <= 0.5 * np.linalg.norm(Y[:, c]) + 1e-12
    both = solver.solve(A, Y, n_atoms=3, tol=0.5)
    assert len(both.residuals) <= 4
    default = solver.solve(A, Y)  # neither: 10% of the rows
    assert len(default.residuals) == 11
    # tol >= 1 is met by the empty code; a zero Y gives the empty code
    empty = solver.solve(A, Y, tol=1.0)
    assert empty.support.size == 0 and empty.coefficients.shape == (0, 3) and empty.residuals == [norm]
    zero = solver.solve(A, np.zeros(100), n_atoms=5)
    assert zero.support.size == 0 and zero.residuals == [0.0] and zero.coefficients.shape == (0, 1)


def test_linearly_dependent_atoms_stop_the_pursuit_without_nan(h):
    rng = np.random.default_rng(0)
    B = h.gaussian_dictionary(rng, 30, 5)
    y = rng.standard_normal(30)
    best = np.linalg.norm(y - B @ np.linalg.lstsq(B, y, rcond=None)[0])
    # exactly dependent atoms: once the residual is orthogonal to span(B) no atom correlates with it
    A = np.hstack([B, B @ rng.standard_normal((5, 20))])
    A /= np.linalg.norm(A, axis=0)
    for solver in (OMP(), SOMP(), SklearnOMP()):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            code = solver.solve(A, y, n_atoms=20)
        assert len(code.support) == 5 and np.all(np.isfinite(code.coefficients))
        np.testing.assert_allclose(code.residuals[-1], best, rtol=1e-6)
    # nearly dependent atoms (1e-7 outside span(B)): still correlated, but refused by the Cholesky pivot
    A = np.hstack([B, B @ rng.standard_normal((5, 20)) + 1e-7 * rng.standard_normal((30, 20))])
    A /= np.linalg.norm(A, axis=0)
    for solver in (OMP(), SOMP()):
        with pytest.warns(PursuitWarning, match="linearly dependent"):
            code = solver.solve(A, y, n_atoms=20)
        assert len(code.support) == 5 and np.all(np.isfinite(code.coefficients))
        np.testing.assert_allclose(code.residuals[-1], best, rtol=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = SklearnOMP().solve(A, y, n_atoms=20)
    assert np.all(np.isfinite(code.coefficients))
    # duplicated atoms are never selected twice
    code = OMP().solve(np.hstack([B, B]), y, n_atoms=5)
    assert len(set((code.support % 5).tolist())) == 5


# --- rows= ----------------------------------------------------------------------------------------


ALL_SOLVERS = [OMP(), SOMP(), MP(), SMP(), OMP(correlation_dtype="float32"), SklearnOMP()]


@pytest.mark.parametrize("solver", ALL_SOLVERS, ids=repr)
def test_rows_equals_the_row_sliced_problem(h, solver):
    rng = np.random.default_rng(6)
    A = h.gaussian_dictionary(rng, 120, 200)
    Y = rng.standard_normal((120, 3))
    rows = np.sort(rng.choice(120, size=70, replace=False))
    Yg = Y.copy()
    hidden = np.setdiff1d(np.arange(120), rows)
    Yg[hidden] = np.nan  # unobserved rows may hold anything, NaN included
    sliced = solver.solve(A[rows], Y[rows], n_atoms=12)
    mask = np.zeros(120, dtype=bool)
    mask[rows] = True
    for dictionary in (A, h.MatrixOperator(A)):
        for r in (rows, mask, rows[::-1].copy()):
            masked = solver.solve(dictionary, Yg, rows=r, n_atoms=12)
            assert masked.support.tolist() == sliced.support.tolist()
            np.testing.assert_allclose(masked.coefficients, sliced.coefficients, rtol=0, atol=1e-10)
            np.testing.assert_allclose(masked.residuals, sliced.residuals, rtol=1e-10)


def test_rows_never_copies_or_slices_the_operator(h):
    rng = np.random.default_rng(7)
    A = h.gaussian_dictionary(rng, 100, 300)
    op = h.MatrixOperator(A)
    rows = np.arange(0, 100, 2)
    SOMP().solve(op, rng.standard_normal((100, 3)), rows=rows, n_atoms=10)
    # one correlation per step; atoms evaluated once for the norms on the rows, then once per selection
    assert op.calls["rmatmat"] == 10 and op.calls["matmat"] == 0
    assert op.calls["columns"] == 300 + 10
    # the norms on these rows are cached for the next solve on the same operator
    SOMP().solve(op, rng.standard_normal((100, 3)), rows=rows, n_atoms=10)
    assert op.calls["columns"] == 300 + 20


def test_squared_norms_hook_is_used(h):
    rng = np.random.default_rng(8)
    A = h.gaussian_dictionary(rng, 60, 90, unit=False)
    op = h.MatrixOperator(A)
    seen = []

    def squared_norms(weights):
        seen.append(weights.copy())
        return (weights[:, None] * A * A).sum(axis=0)

    op.squared_norms = squared_norms
    rows = np.arange(0, 60, 3)
    y = rng.standard_normal(60)
    code = OMP().solve(op, y, rows=rows, n_atoms=5)
    assert len(seen) == 1 and np.array_equal(np.flatnonzero(seen[0]), rows)
    assert op.calls["columns"] == 5
    assert code.support.tolist() == OMP().solve(A[rows], y[rows], n_atoms=5).support.tolist()


def test_declared_unit_norms_skip_the_norm_computation(h):
    rng = np.random.default_rng(7)
    A = h.gaussian_dictionary(rng, 50, 90)
    op = h.MatrixOperator(A)
    op.unit_norm = True
    y = rng.standard_normal(50)
    a = OMP().solve(op, y, n_atoms=6)
    assert op.calls["columns"] == 6
    b = OMP().solve(h.MatrixOperator(A, metadata={"norm": np.ones(90)}), y, n_atoms=6)
    assert a.support.tolist() == b.support.tolist() == OMP().solve(A, y, n_atoms=6).support.tolist()


# --- inner products -------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", [OMP(), SOMP(), MP(), SMP(), SklearnOMP()], ids=repr)
def test_weighted_inner_product_equals_the_scaled_euclidean_problem(h, solver):
    rng = np.random.default_rng(9)
    n, m = 80, 150
    A = h.gaussian_dictionary(rng, n, m, unit=False)
    w = rng.uniform(0.1, 3.0, size=n)
    Y = rng.standard_normal((n, 3))
    s = np.sqrt(w)[:, None]
    for rows in (None, np.arange(10, 70)):
        weighted = solver.solve(h.MatrixOperator(A, inner_product=w), Y, rows=rows, n_atoms=10)
        r = slice(None) if rows is None else rows
        scaled = solver.solve((s * A)[r], (s * Y)[r], n_atoms=10)
        assert weighted.support.tolist() == scaled.support.tolist()
        np.testing.assert_allclose(weighted.coefficients, scaled.coefficients, atol=1e-10)
        np.testing.assert_allclose(weighted.residuals, scaled.residuals, rtol=1e-10)


# --- other dictionary types and dtypes --------------------------------------------------------------


def test_sparse_matrix_and_linear_operator_dictionaries(h):
    rng = np.random.default_rng(10)
    A = sp.random(80, 200, density=0.2, random_state=10, format="csr") + sp.eye(80, 200)
    D = A.toarray()
    Y = rng.standard_normal((80, 3))
    ref = SOMP().solve(D, Y, n_atoms=10)
    for op in (A, sp.csc_array(A), spla.aslinearoperator(A)):
        code = SOMP().solve(op, Y, n_atoms=10, rows=np.arange(80))
        assert code.support.tolist() == ref.support.tolist()
        np.testing.assert_allclose(code.coefficients, ref.coefficients, atol=1e-10)


def test_float32_correlations_choose_the_same_atoms(h):
    """500×2000 Gaussian dictionary, 60 atoms: float32 correlations pick exactly the float64 atoms;
    the coefficients (float64 least squares) agree to round-off."""
    rng = np.random.default_rng(11)
    A = h.gaussian_dictionary(rng, 500, 2000)
    Y = A[:, :80] @ rng.standard_normal((80, 3)) + 0.05 * rng.standard_normal((500, 3))
    for solver in (OMP, SOMP):
        a = solver().solve(A, Y, n_atoms=60)
        for dictionary in (A, A.astype(np.float32), h.MatrixOperator(A)):
            b = solver(correlation_dtype=np.float32).solve(dictionary, Y, n_atoms=60)
            assert b.support.tolist() == a.support.tolist()
            tol = 1e-5 if getattr(dictionary, "dtype", None) == np.float32 else 1e-10
            np.testing.assert_allclose(b.coefficients, a.coefficients, atol=tol * np.abs(a.coefficients).max())


# --- errors ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver", [OMP(), SOMP(), MP(), SMP(), L1(), SklearnOMP(), SklearnLassoLars()], ids=repr)
def test_clear_errors(h, solver):
    rng = np.random.default_rng(0)
    A = h.gaussian_dictionary(rng, 30, 20)
    y = rng.standard_normal(30)
    cases = [
        ({"n_atoms": 21}, "more atoms than the dictionary has"),
        ({"n_atoms": 0}, "at least 1"),
        ({"n_atoms": -1}, "at least 1"),
        ({"n_atoms": 2.5}, "positive integer"),
        ({"n_atoms": True}, "positive integer"),
        ({"tol": -1e-3}, "tol must be a finite number >= 0"),
        ({"tol": float("nan")}, "tol must be"),
        ({"rows": np.array([0, 30])}, "outside"),
        ({"rows": np.array([], dtype=int)}, "no row"),
        ({"rows": np.array([1, 1, 2])}, "repeated"),
        ({"rows": np.ones(29, dtype=bool)}, "mask must have shape"),
        ({"rows": np.array([0.0, 1.0])}, "integer index array"),
        ({"rows": np.arange(10), "n_atoms": 11}, "exceeds the 10 observed rows"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ParameterError, match=message):
            solver.solve(A, y, **kwargs)
    bad = y.copy()
    bad[3] = np.nan
    with pytest.raises(ParameterError, match="NaN"):
        solver.solve(A, bad, n_atoms=2)
    solver.solve(A, bad, rows=np.setdiff1d(np.arange(30), [3]), n_atoms=2)  # a hidden NaN is fine
    with pytest.raises(ParameterError, match="rows but the dictionary has"):
        solver.solve(A, y[:-1], n_atoms=2)
    with pytest.raises(ParameterError, match=r"shape \(n,\) or \(n, c\)"):
        solver.solve(A, y[:, None, None], n_atoms=2)
    with pytest.raises(ParameterError, match="2-D"):
        solver.solve(y, y, n_atoms=1)
    A_nan = A.copy()
    A_nan[0, 0] = np.inf
    with pytest.raises(ParameterError, match="NaN or infinite"):
        solver.solve(A_nan, y, n_atoms=2)
    with pytest.raises(ParameterError, match="inner_product"):
        solver.solve(h.MatrixOperator(A, inner_product=-np.ones(30)), y, n_atoms=2)


def test_parameter_errors():
    for make in (lambda: OMP(correlation_dtype="float16"), lambda: SOMP(correlation_dtype=int),
                 lambda: MP(max_iter=0), lambda: SMP(max_iter=1.5), lambda: SklearnOMP(precompute="yes"),
                 lambda: SklearnOMP(max_dense_mib=0)):
        with pytest.raises(ParameterError):
            make()
    assert OMP(correlation_dtype=np.float32).correlation_dtype is np.float32
    with pytest.raises(ParameterError, match="no parameter"):
        OMP().set_params(dtype="float32")


# --- packaging ------------------------------------------------------------------------------------


def test_registry_names_and_entry_points():
    expected = {"mp": MP, "omp": OMP, "smp": SMP, "somp": SOMP, "l1": L1, "sklearn_omp": SklearnOMP,
                "sklearn_lasso_lars": SklearnLassoLars, "ormp": ORMP, "sormp": SORMP, "truncation": Truncation, "cd": CD}
    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    eps = pyproject["project"]["entry-points"]["specframe.solvers"]
    assert set(eps) == set(expected)
    for name, cls in expected.items():
        assert eps[name] == f"specframe_pursuit:{cls.__name__}"
        assert cls.name == name and cls.summary and "\n" not in cls.summary
        assert registry.get("solver", name) is cls
        assert isinstance(registry.create("solver", name), cls)
    assert set(pyproject["project"]["dependencies"]) >= {"specframe"}
    tags = {name: cls.get_tags() for name, cls in expected.items()}
    assert {n for n, t in tags.items() if t["simultaneous"]} == {"smp", "somp", "sormp", "truncation"}
    assert {n for n, t in tags.items() if t["exact_recovery"]} == {"omp", "somp", "sklearn_omp", "ormp", "sormp"}
    assert all(t["deterministic"] for t in tags.values())


def test_solve_through_the_registry_returns_a_sparse_code(h):
    rng = np.random.default_rng(0)
    A = h.gaussian_dictionary(rng, 40, 70)
    Y = rng.standard_normal((40, 3))
    code = registry.create("solver", "somp", correlation_dtype="float32").solve(h.MatrixOperator(A), Y, n_atoms=6)
    assert isinstance(code, SparseCode)
    assert code.support.shape == (6,) and code.support.dtype == np.int64
    assert code.coefficients.shape == (6, 3) and len(code.residuals) == 7
    one = registry.create("solver", "omp").solve(A, Y[:, 0], n_atoms=6)
    assert one.coefficients.shape == (6, 1)


def test_progressive_cholesky_equals_a_full_factorization():
    from specframe_pursuit._cholesky import ProgressiveCholesky

    rng = np.random.default_rng(0)
    A = rng.standard_normal((50, 40))
    chol = ProgressiveCholesky(capacity=2)  # grows by doubling
    for k in range(40):
        v = chol.append(A[:, :k].T @ A[:, k], float(A[:, k] @ A[:, k]))
        assert v is not None and v.shape == (k,)
    np.testing.assert_allclose(chol.L, np.linalg.cholesky(A.T @ A), rtol=1e-10, atol=1e-10)
    B = rng.standard_normal((40, 3))
    np.testing.assert_allclose(chol.solve(B), np.linalg.solve(A.T @ A, B), rtol=1e-8)
    # a dependent atom is refused and changes nothing
    dep = A[:, :3] @ np.array([1.0, -2.0, 0.5])
    before = chol.L.copy()
    assert chol.append(A.T @ dep, float(dep @ dep)) is None
    assert chol.k == 40 and np.array_equal(chol.L, before)
