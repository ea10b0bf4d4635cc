"""The joint recovery: optimality of the returned point, honest cross-validation, local patches."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Mesh, Shape
from specframe.mesh import generators as shapes
from specframe_inpainting.baselines import harmonic_interpolation, thin_plate_interpolation, uniform_laplacian
from specframe_inpainting.inpaint import DEFAULT_METHOD, fill_and_inpaint, inpaint
from specframe_inpainting.joint import JointProblem, joint_estimate
from specframe_inpainting.local import damage_patches
from specframe_inpainting.regions import random_unknown


@pytest.fixture(scope="module")
def bumpy() -> Mesh:
    return shapes.bumpy_sphere(3)


@pytest.fixture(scope="module")
def basis(bumpy):
    return Shape(Mesh(np.zeros((bumpy.n_vertices, 3)), bumpy.faces), cache=False).eigenbasis(190, "graph")


def test_the_defaults_are_the_best_measured_methods():
    from specframe_inpainting.inpaint import DEFAULT_FILL_METHOD

    assert DEFAULT_METHOD == "joint" and DEFAULT_FILL_METHOD == "fair"


@pytest.mark.parametrize("ratio, reweight", [(0.0, 0), (1e-2, 0), (3e-2, 2)])
def test_the_returned_point_satisfies_the_optimality_conditions_of_the_joint_objective(bumpy, basis, ratio, reweight):
    """Subgradient conditions of ½‖PΦα − x′‖² + λ₁Σω|α| + λ₂s‖LΦα‖², with Q and b formed here
    independently (dense Laplacian) of the implementation's blocked Gram matrices."""
    n, V = bumpy.n_vertices, bumpy.vertices
    known = ~random_unknown(n, 0.3, seed=3)
    Phi, lam = basis.vectors, basis.values
    problem = JointProblem(bumpy.faces, n, Phi, lam, reweight=reweight)
    l2 = 0.05
    Q, b, centre = problem.quadratic(known, V[known], l2)
    from specframe_pursuit.cd import quadratic_factor

    alpha, lam1, w = problem.coefficients(b, quadratic_factor(Q), ratio)
    L = uniform_laplacian(bumpy.faces, n).toarray()
    PhiK = Phi[known]
    s = np.trace(PhiK.T @ PhiK) / np.trace((L @ Phi).T @ (L @ Phi))
    Q_ref = PhiK.T @ PhiK + 2 * l2 * s * (L @ Phi).T @ (L @ Phi)
    b_ref = PhiK.T @ (V[known] - V[known].mean(axis=0))
    assert np.allclose(b, b_ref)
    grad = Q_ref @ alpha - b_ref  # the gradient of the smooth part
    scale = np.abs(b_ref).max()
    if ratio == 0:
        assert np.abs(grad).max() < 1e-6 * scale
        return
    assert lam1 > 0
    active = alpha != 0
    bound = lam1 * np.broadcast_to(w[:, None], alpha.shape)
    assert active.sum() >= 3
    # active: the gradient balances the penalty exactly; inactive: it stays inside the penalty's box
    assert np.abs(grad[active] + bound[active] * np.sign(alpha[active])).max() < 1e-4 * scale
    assert np.all(np.abs(grad[~active]) <= bound[~active] + 1e-4 * scale)


def test_cross_validation_never_reads_unknown_positions(bumpy):
    n = bumpy.n_vertices
    unknown = random_unknown(n, 0.25, seed=5)
    a = inpaint(bumpy, ~unknown, method="joint", mode="global", cache=False)
    garbage = bumpy.vertices.copy()
    garbage[unknown] = np.random.default_rng(0).normal(scale=1e6, size=(int(unknown.sum()), 3))
    b = inpaint(Mesh(garbage, bumpy.faces), ~unknown, method="joint", mode="global", cache=False)
    assert np.array_equal(a.vertices, b.vertices)
    assert a.report.choices == b.report.choices
    assert np.array_equal(a.vertices[~unknown], bumpy.vertices[~unknown])  # known rows kept


def test_cross_validation_falls_back_to_thin_plate_or_beats_it_on_held_back_vertices(bumpy, basis):
    n, V = bumpy.n_vertices, bumpy.vertices
    known = ~random_unknown(n, 0.2, seed=1)
    X, choice = joint_estimate(bumpy.faces, n, known, V[known], basis.vectors, basis.values)
    assert set(choice.scores) >= {"tp", "harmonic"}
    best = min(choice.scores.values())
    assert best <= choice.scores["tp"]
    if choice.baseline == "tp":  # the thin-plate candidate: exactly the thin-plate interpolation
        assert np.allclose(X, thin_plate_interpolation(bumpy.faces, n, known, V))
    elif choice.baseline == "harmonic":
        assert np.allclose(X, harmonic_interpolation(bumpy.faces, n, known, V))
    else:  # a dictionary candidate: it had to beat thin-plate on the held-back vertices
        assert choice.scores[choice.baseline] < choice.scores["tp"]


def test_local_and_global_modes_agree_on_a_small_region():
    mesh = shapes.bumpy_sphere(4)
    V = mesh.vertices
    centre = V[0]
    region = np.linalg.norm(V - centre, axis=1) < 0.25
    known = ~region
    for method, params in [("thin_plate", {}), ("joint", {"lambda2": 1e-2, "ratio": 1e-2})]:
        g = inpaint(mesh, known, method=method, mode="global", joint_params=params, truth=V, cache=False)
        loc = inpaint(mesh, known, method=method, mode="local", joint_params=params, truth=V, cache=False,
                      patch_params={"ring": 6})
        assert loc.report.mode == "local" and loc.report.n_patches == 1
        diff = np.linalg.norm(g.vertices[region] - loc.vertices[region], axis=1).max()
        assert diff < 0.1 * 0.25, (method, diff)  # a tenth of the region's radius
        assert loc.report.rmse < 1.1 * g.report.rmse + 1e-3


def test_patches_cover_every_unknown_vertex_once_and_grow_with_the_damage():
    mesh = shapes.bumpy_sphere(4)
    n = mesh.n_vertices
    one_hole = np.linalg.norm(mesh.vertices - mesh.vertices[7], axis=1) < 0.2
    patches = damage_patches(mesh.faces, n, ~one_hole)
    assert len(patches) == 1 and patches[0].vertices.size < n / 4
    scattered = random_unknown(n, 0.2, seed=0)
    patches = damage_patches(mesh.faces, n, ~scattered, max_patch=400)
    owned = np.concatenate([p.vertices[p.own] for p in patches])
    assert np.array_equal(np.sort(owned), np.flatnonzero(scattered))
    assert len(patches) > 1


@pytest.mark.parametrize("method, tolerance", [("fair", 1e-3), ("joint", 1e-2)])
def test_five_holes_of_a_sphere_are_filled_close_to_the_sphere(method, tolerance):
    """A unit icosphere (2,562 vertices) with five disjoint disks of faces removed (chord radius 0.3, a
    cap 0.046 deep): the inserted vertices lie within ``tolerance`` of the sphere (RMS of the radial
    error, radius 1): 0.1 % for the default cotangent fairing, 1 % for the joint recovery (the
    thin-plate interpolation alone: 0.35 %; a flat patch: 1.8 %)."""
    sphere = shapes.icosphere(4)
    V, F = sphere.vertices, sphere.faces
    V = V / np.linalg.norm(V, axis=1, keepdims=True)
    centres = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [-0.5, 0.85, 0], [-0.5, -0.85, 0.1]], dtype=float)
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    inside = np.zeros(len(V), dtype=bool)
    for c in centres:
        inside |= np.linalg.norm(V - c, axis=1) < 0.3
    keep = ~inside[F].all(axis=1)
    used = np.unique(F[keep])
    index = np.full(len(V), -1)
    index[used] = np.arange(used.size)
    cut = Mesh(V[used], index[F[keep]])
    out = fill_and_inpaint(cut, method=method)
    assert len(out.fill.filled) == 5 and not out.fill.failed and out.fill.checks["ok"]
    new = out.mesh.vertices[out.fill.new_vertices]
    assert new.shape[0] > 20
    radial = np.linalg.norm(new, axis=1) - 1.0
    assert np.sqrt(np.mean(radial ** 2)) < tolerance
    if method == "joint":
        assert out.estimate.mode == "local" and out.estimate.n_patches == 5
