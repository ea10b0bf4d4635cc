"""The specframe functional-map engine (fmap, refine) against pyFM, its peer, on a small pair."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Mesh, Shape
from specframe.mesh.generators import from_spec
from specframe.testing.meshes import permuted, rigidly_moved
from specframe_matching.fmap import Descriptors, Spectrum, fit, resolvent_mask
from specframe_matching.refine import farthest_points, functional_map, nearest, vertex_map, zoomout
from specframe_matching.spectral import HeatKernels

pyFM = pytest.importorskip("pyFM")


@pytest.fixture(scope="module")
def pair():
    """A bumpy sphere and a rigidly moved, relabelled copy with its vertices jittered along the surface
    (a near-isometric pair whose eigenbases differ in sign and rotation), and the truth map A → B."""
    a = from_spec("gen:bumpy_sphere:subdivisions=3")
    rng = np.random.default_rng(4)
    V = np.asarray(a.vertices) * (1 + 0.03 * rng.standard_normal((a.n_vertices, 1)))
    b, perm = permuted(rigidly_moved(Mesh(V, a.faces), seed=5), seed=6)
    truth = np.empty(perm.size, dtype=np.int64)
    truth[perm] = np.arange(perm.size)
    return HeatKernels.of(Shape(a), 60), HeatKernels.of(Shape(b), 60), truth


def _pyfm_model(ka, kb, marks, n_descr, step, k_descr):
    from specframe_matching.zoomout import _pyfm, _trimesh

    FunctionalMapping, TriMesh = _pyfm()
    model = FunctionalMapping(_trimesh(kb, TriMesh), _trimesh(ka, TriMesh))   # pyFM: mesh1 = B, mesh2 = A
    model.preprocess(n_descr=n_descr, descr_type="WKS", landmarks=None if marks is None else marks[:, ::-1].copy(),
                     subsample_step=step, k_process=min(ka.values.size, kb.values.size), k_descr=k_descr)
    return model


@pytest.mark.parametrize("w_orient", [0.0, 1.0])
@pytest.mark.parametrize("with_landmarks", [False, True])
def test_the_fit_is_pyfms_minimiser(pair, w_orient, with_landmarks):
    """Same descriptors (to rounding) and the same minimiser as pyFM's L-BFGS run to a tight tolerance."""
    ka, kb, truth = pair
    marks = np.array([[0, truth[0]], [50, truth[50]], [300, truth[300]]]) if with_landmarks else None
    model = _pyfm_model(ka, kb, marks, n_descr=40, step=3, k_descr=50)
    model.fit(K=(20, 20), w_descr=1, w_lap=0.01, w_dcomm=0.1, w_orient=w_orient, factr=10, pgtol=1e-12)
    sa, sb = Spectrum.of(ka), Spectrum.of(kb)
    da = Descriptors(sa, 50, 40, 3, None if marks is None else marks[:, 0])
    db = Descriptors(sb, 50, 40, 3, None if marks is None else marks[:, 1])
    assert db.count == model.descr1.shape[1]
    np.testing.assert_allclose(da.dense, model.descr2[:, :da.dense.shape[1]], atol=1e-10)
    C = fit(sa, sb, da, db, 20, w_descr=1, w_lap=0.01, w_dcomm=0.1, w_orient=w_orient)
    assert np.linalg.norm(C - model.FM_12) <= 1e-4 * np.linalg.norm(C)


def test_landmark_kernels_in_closed_form_equal_the_vertex_functions(pair):
    """A landmark kernel's coefficients (closed form) are those of the function pyFM evaluates on vertices."""
    ka, kb, truth = pair
    marks = np.array([[7, truth[7]], [200, truth[200]]])
    model = _pyfm_model(ka, kb, marks, n_descr=30, step=1, k_descr=40)
    sa = Spectrum.of(ka)
    da = Descriptors(sa, 40, 30, 1, marks[:, 0])
    dense_on_vertices = model.descr2[:, da.dense.shape[1]:]                   # (n_a, 60)
    coef = sa.vectors[:, da.kept].T @ (sa.mass[:, None] * dense_on_vertices)
    np.testing.assert_allclose(da.spectral, coef, atol=1e-8)


def test_zoomout_refinement_equals_pyfms(pair):
    """From one initial map, ZoomOut (whole meshes, mass-matrix projection) ends at pyFM's vertex map."""
    from pyFM.refine.zoomout import mesh_zoomout_refine_p2p

    from specframe_matching.zoomout import _pyfm, _trimesh

    ka, kb, truth = pair
    _, TriMesh = _pyfm()
    rng = np.random.default_rng(0)
    start = truth.copy()
    noisy = rng.random(start.size) < 0.3
    start[noisy] = rng.integers(0, kb.n_vertices, noisy.sum())               # a 30 % corrupted start
    _, p2p = mesh_zoomout_refine_p2p(start, _trimesh(kb, TriMesh), _trimesh(ka, TriMesh), 10, nit=30, step=1,
                                     return_p2p=True)
    sa, sb = Spectrum.of(ka), Spectrum.of(kb)
    C = functional_map(start, sa.vectors[:, :10], sb.vectors[:, :10], sa.mass)
    ours = vertex_map(zoomout(C, sa.vectors, sb.vectors, 40, mass_a=sa.mass), sa.vectors, sb.vectors)
    assert (ours == p2p).mean() > 0.99
    assert (ours == truth).mean() > 0.95


def test_zoomout_by_steps_equals_pyfms(pair):
    """Several eigenfunctions per step (Melzi et al.'s step size, as the default pipeline runs it): the same
    sizes 15, 20, …, 40 and the same vertex map as pyFM's ZoomOut with ``step=5``."""
    from pyFM.refine.zoomout import mesh_zoomout_refine_p2p

    from specframe_matching.zoomout import _pyfm, _trimesh

    ka, kb, truth = pair
    _, TriMesh = _pyfm()
    rng = np.random.default_rng(1)
    start = truth.copy()
    noisy = rng.random(start.size) < 0.3
    start[noisy] = rng.integers(0, kb.n_vertices, noisy.sum())
    _, p2p = mesh_zoomout_refine_p2p(start, _trimesh(kb, TriMesh), _trimesh(ka, TriMesh), 10, nit=6, step=5,
                                     return_p2p=True)
    sa, sb = Spectrum.of(ka), Spectrum.of(kb)
    C = functional_map(start, sa.vectors[:, :10], sb.vectors[:, :10], sa.mass)
    C = zoomout(C, sa.vectors, sb.vectors, 40, mass_a=sa.mass, step=5)
    assert C.shape == (40, 40)
    ours = vertex_map(C, sa.vectors, sb.vectors)
    assert (ours == p2p).mean() > 0.99
    assert (ours == truth).mean() > 0.95


def test_zoomout_last_step_ends_at_k_end(pair):
    """A step that does not divide the range: sizes 13, 18, 21 — the same as three single steps."""
    ka, kb, truth = pair
    sa, sb = Spectrum.of(ka), Spectrum.of(kb)
    C0 = functional_map(truth, sa.vectors[:, :8], sb.vectors[:, :8], sa.mass)
    C = zoomout(C0, sa.vectors, sb.vectors, 21, mass_a=sa.mass, step=5)
    ref = C0
    for k in (13, 18, 21):
        ref = zoomout(ref, sa.vectors, sb.vectors, k, mass_a=sa.mass, step=k - ref.shape[0])
    assert C.shape == (21, 21)
    np.testing.assert_allclose(C, ref, atol=1e-12)
    assert (vertex_map(C, sa.vectors, sb.vectors) == truth).mean() > 0.95  # from the true map, it stays
    assert zoomout(C0, sa.vectors, sb.vectors, 8, mass_a=sa.mass, step=5) is C0   # nothing to add


def test_zoomout_on_samples_uses_least_squares(pair):
    """On row subsets the step's least squares through one QR equals numpy's lstsq."""
    ka, kb, truth = pair
    sa, sb = Spectrum.of(ka), Spectrum.of(kb)
    sub_a = farthest_points(sa.vertices, 150)
    sub_b = np.sort(truth[sub_a])                                            # the images of A's samples
    C0 = functional_map(truth, sa.vectors[:, :8], sb.vectors[:, :8], sa.mass)
    C = zoomout(C0, sa.vectors[sub_a], sb.vectors[sub_b], 9)
    T = vertex_map(C0, sa.vectors[sub_a], sb.vectors[sub_b])
    ref = np.linalg.lstsq(sa.vectors[sub_a][:, :9], sb.vectors[sub_b][T, :9], rcond=None)[0]
    np.testing.assert_allclose(C, ref, atol=1e-8)


def test_nearest_is_brute_force():
    rng = np.random.default_rng(1)
    points, queries = rng.normal(size=(700, 12)), rng.normal(size=(333, 12))
    brute = np.argmin(((queries[:, None, :] - points[None]) ** 2).sum(-1), axis=1)
    assert (nearest(queries, points) == brute).all()


def test_farthest_points_spread_over_a_segment():
    V = np.stack([np.linspace(0, 1, 101), np.zeros(101), np.zeros(101)], axis=1)
    assert farthest_points(V, 3).tolist() == [0, 50, 100]
    assert farthest_points(V, 5).tolist() == [0, 25, 50, 75, 100]


def test_resolvent_mask_vanishes_on_equal_spectra_only():
    lam = np.array([0.0, 1.0, 2.0, 5.0])
    mask = resolvent_mask(lam, lam)
    assert np.allclose(np.diag(mask), 0) and (mask[~np.eye(4, dtype=bool)] > 0).all()


def test_an_unknown_engine_is_refused():
    from specframe.errors import ParameterError
    from specframe_matching.zoomout import ZoomOutMatcher

    with pytest.raises(ParameterError, match="engine must be one of 'specframe', 'pyfm'"):
        ZoomOutMatcher(engine="pyFM")
