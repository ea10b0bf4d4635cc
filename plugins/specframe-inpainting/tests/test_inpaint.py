"""Surface inpainting (chapter 4): exact sparse recovery, baselines, masks, the unknown rows never read."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Mesh, Shape

from specframe.mesh import generators as shapes
from specframe.errors import ParameterError
from specframe_inpainting.inpaint import METHODS, inpaint, rmse_unknown
from specframe_inpainting.regions import random_unknown


@pytest.fixture(scope="module")
def bumpy() -> Mesh:
    return shapes.bumpy_sphere(3)


def _sparse_shape(mesh: Mesh, k: int, atoms: list[int], seed: int = 0) -> np.ndarray:
    """Coordinates that are exactly sparse in the first ``k`` graph-Laplacian eigenvectors."""
    basis = Shape(Mesh(np.zeros((mesh.n_vertices, 3)), mesh.faces), cache=False).eigenbasis(k, "graph")
    coef = np.random.default_rng(seed).standard_normal((len(atoms), 3))
    return basis.vectors[:, atoms] @ coef


def test_exact_recovery_of_a_sparse_shape_from_half_of_its_vertices(bumpy):
    n = bumpy.n_vertices
    k = int(round(0.3 * n))
    truth = _sparse_shape(bumpy, k, [0, 3, 7, 12, 25, 40, 77, 101])
    unknown = random_unknown(n, 0.5, seed=1)
    damaged = truth.copy()
    damaged[unknown] = 1e6  # the unknown inputs must not matter
    mesh = Mesh(damaged, bumpy.faces)
    result = inpaint(mesh, ~unknown, method="sparse", solver="omp", solver_params={}, truth=truth)
    assert result.report.rmse < 1e-8
    assert result.report.n_atoms == k
    result = inpaint(mesh, ~unknown, method="sparse", truth=truth, solver="l1", solver_params={"alpha": 1e-6, "tol": 1e-10})
    assert result.report.rmse < 1e-3 * np.abs(truth).max()


def test_recovery_error_decreases_as_more_vertices_are_known():
    mesh = shapes.bumpy_sphere(2)
    errors = [inpaint(mesh, ~random_unknown(mesh.n_vertices, r, seed=0), method="sparse", truth=mesh.vertices).report.rmse
              for r in (0.6, 0.4, 0.2, 0.05)]
    for a, b in zip(errors, errors[1:]):
        assert b < a * 1.05, errors


@pytest.mark.parametrize("method", METHODS)
def test_every_method_ignores_the_unknown_positions(method):
    bumpy = shapes.bumpy_sphere(2)
    unknown = random_unknown(bumpy.n_vertices, 0.3, seed=2)
    a = bumpy.vertices.copy()
    b = bumpy.vertices.copy()
    b[unknown] = np.random.default_rng(0).normal(size=(int(unknown.sum()), 3)) * 50
    ra = inpaint(Mesh(a, bumpy.faces), ~unknown, method=method, cache=False)
    rb = inpaint(Mesh(b, bumpy.faces), ~unknown, method=method, cache=False)
    np.testing.assert_allclose(ra.vertices, rb.vertices, atol=1e-9)
    np.testing.assert_array_equal(ra.vertices[~unknown], bumpy.vertices[~unknown])
    rmse, _ = rmse_unknown(bumpy.vertices, ra.vertices, unknown)
    assert rmse < 0.08


def test_everything_known_is_the_identity_and_nothing_known_is_an_error(bumpy):
    n = bumpy.n_vertices
    same = inpaint(bumpy, np.ones(n, dtype=bool), truth=bumpy.vertices)
    np.testing.assert_array_equal(same.vertices, bumpy.vertices)
    assert same.report.n_unknown == 0 and same.report.rmse == 0.0
    with pytest.raises(ParameterError, match=r"no vertex is known \(all %d vertices are unknown\)" % n):
        inpaint(bumpy, np.zeros(n, dtype=bool))


def test_bad_requests_are_clear(bumpy):
    n = bumpy.n_vertices
    known = ~random_unknown(n, 0.2, seed=0)
    with pytest.raises(ParameterError, match="did you mean 'lsm'"):
        inpaint(bumpy, known, method="lsn")
    with pytest.raises(ParameterError, match="positions"):
        inpaint(bumpy, known, dictionary_params={"laplacian": "cotangent"})
    with pytest.raises(ParameterError, match="shape"):
        inpaint(bumpy, known[:-1])
    with pytest.raises(ParameterError, match="one support"):
        inpaint(bumpy, known, method="sparse", solver="omp", channels="joint")


def test_joint_channels_use_one_support(bumpy):
    known = ~random_unknown(bumpy.n_vertices, 0.2, seed=3)
    joint = inpaint(bumpy, known, method="sparse", channels="joint", truth=bumpy.vertices)
    coefs = joint.code.coefficients
    assert np.all((np.abs(coefs) > 0).sum(axis=1) == 3)  # a selected atom is used by x, y and z


def test_sparse_smooth_is_at_least_as_good_as_plain_sparse_on_random_vertices(bumpy):
    known = ~random_unknown(bumpy.n_vertices, 0.2, seed=4)
    plain = inpaint(bumpy, known, method="sparse", truth=bumpy.vertices).report.rmse
    smooth = inpaint(bumpy, known, method="sparse_smooth", truth=bumpy.vertices).report.rmse
    assert smooth < plain


def test_fill_and_inpaint_closes_a_hole_and_estimates_the_inserted_vertices():
    from specframe_inpainting.inpaint import fill_and_inpaint

    sphere = shapes.icosphere(3)
    keep = np.linalg.norm(sphere.vertices[sphere.faces].mean(axis=1) - sphere.vertices[0], axis=1) > 0.35
    holed = Mesh(sphere.vertices, sphere.faces[keep])
    for method in ("fair", "joint", "sparse", "thin_plate"):
        out = fill_and_inpaint(holed, method=method)
        assert out.mesh.is_closed and len(out.fill.filled) == 1 and not out.fill.failed
        new = out.fill.new_vertices
        assert new.any() and out.estimate.n_unknown == int(new.sum())
        np.testing.assert_array_equal(out.mesh.vertices[~new], holed.vertices)
        assert np.abs(np.linalg.norm(out.mesh.vertices[new], axis=1) - 1).max() < 0.2
    with pytest.raises(ParameterError, match="hole-filling method"):
        fill_and_inpaint(holed, method="poisson")


def test_vertices_no_face_uses_take_no_atom_and_cannot_be_unknown():
    base = shapes.bumpy_sphere(2)
    extra = np.array([[9.0, 9.0, 9.0], [8.0, 8.0, 8.0]])
    mesh = Mesh(np.vstack([base.vertices, extra]), base.faces)
    unknown = np.zeros(mesh.n_vertices, dtype=bool)
    unknown[:base.n_vertices] = random_unknown(base.n_vertices, 0.2, seed=5)
    with_isolated = inpaint(mesh, ~unknown, method="sparse", solver="omp", truth=mesh.vertices)
    alone = inpaint(base, ~unknown[:base.n_vertices], method="sparse", solver="omp", truth=base.vertices)
    np.testing.assert_allclose(with_isolated.vertices[:base.n_vertices], alone.vertices, atol=1e-9)
    np.testing.assert_array_equal(with_isolated.vertices[-2:], extra)
    assert with_isolated.report.n_atoms == alone.report.n_atoms
    unknown[-1] = True
    with pytest.raises(ParameterError, match="used by no face"):
        inpaint(mesh, ~unknown)


@pytest.mark.parametrize("method", METHODS)
def test_a_component_without_a_known_vertex_is_refused_the_same_way_before_any_solve(method, monkeypatch):
    from specframe_inpainting import baselines
    from specframe_inpainting import inpaint as inpaint_module

    mesh = shapes.two_spheres(1)  # 42 + 42 vertices
    known = np.zeros(mesh.n_vertices, dtype=bool)
    known[:30] = True  # the second sphere (vertices 42..83) has no known vertex

    def no_solve(*args, **kwargs):
        raise AssertionError("a solve ran before the check")

    for name in ("_sparse",):
        monkeypatch.setattr(inpaint_module, name, no_solve)
    for name in ("least_squares_mesh", "harmonic_interpolation", "thin_plate_interpolation"):
        monkeypatch.setattr(baselines, name, no_solve)
    with pytest.raises(ParameterError) as info:
        inpaint(mesh, known, method=method, truth=mesh.vertices)
    assert str(info.value) == (
        "a connected component of the mesh with 42 vertices (containing vertex 42) has no known vertex: nothing "
        "to estimate its positions from: mark at least one vertex of every component as known, or remove the "
        "component")


@pytest.mark.parametrize("method", ["sparse", "joint"])
def test_the_sparse_method_no_longer_puts_an_unanchored_component_at_the_origin(method):
    mesh = shapes.two_spheres(1)
    known = np.arange(mesh.n_vertices) < 42
    with pytest.raises(ParameterError, match="has no known vertex"):
        inpaint(mesh, known, method=method)
    known[60] = True  # one known vertex anchors the second sphere (cross-validation never holds it back)
    result = inpaint(mesh, known, method=method, truth=mesh.vertices)
    assert result.report.n_unknown == 41 and np.isfinite(result.report.rmse)


def test_truth_of_the_wrong_shape_is_refused_before_any_solve(bumpy, monkeypatch):
    from specframe_inpainting import inpaint as inpaint_module

    monkeypatch.setattr(inpaint_module, "_sparse", lambda *a, **k: pytest.fail("solved before checking truth"))
    with pytest.raises(ParameterError, match="truth must have shape"):
        inpaint(bumpy, ~random_unknown(bumpy.n_vertices, 0.2, seed=0), truth=bumpy.vertices[:-1])
