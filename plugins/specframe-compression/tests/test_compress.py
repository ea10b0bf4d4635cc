"""Compression by sparse approximation (chapter 3): budgets, patches, pipelines, round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from specframe import Mesh

from specframe.mesh import generators as shapes
from specframe.errors import ParameterError
from specframe.mesh.metrics import combined_error, geometric_error
from specframe_compression import KARNI_GOTSMAN, METHOD_PIPELINES, Pipeline, budget, compress, decompress
from specframe_compression.format import codec
from specframe_compression.format.faces import TRAVERSAL_AVAILABLE
from specframe_compression.patches import partition, patches
from specframe_compression.pipeline import DEFAULT_PIPELINE, NAMED_PIPELINES
from specframe_compression.smoothing import smooth


def _triangle_plus(mesh: Mesh) -> Mesh:
    """``mesh`` plus a separate single triangle far away (a component too small for any budget)."""
    tri = np.array([[5.0, 5.0, 5.0], [5.1, 5.0, 5.0], [5.0, 5.1, 5.0]])
    return Mesh(np.vstack([mesh.vertices, tri]), np.vstack([mesh.faces, [[0, 1, 2]] + np.array(mesh.n_vertices)]))


def _fin(mesh: Mesh) -> Mesh:
    """``mesh`` plus a fin: two triangles on one of its edges, which then has four faces (non-manifold)."""
    a, b = mesh.faces[0, 0], mesh.faces[0, 1]
    mid = 0.5 * (mesh.vertices[a] + mesh.vertices[b])
    far = mid + 0.5 * np.array([0.0, 0.0, 1.0]) + 0.3 * (mesh.vertices[a] - mesh.vertices[b])
    far2 = mid + 0.5 * np.array([0.0, 1.0, 0.0])
    n = mesh.n_vertices
    return Mesh(np.vstack([mesh.vertices, far, far2]), np.vstack([mesh.faces, [[a, b, n], [b, a, n + 1]]]))


SHAPES = {
    "sphere": shapes.icosphere(2),
    "torus": shapes.torus(major_sections=18, minor_sections=9),
    "cube": shapes.cube(2),
    "two components": shapes.two_spheres(2),
    "boundary": shapes.hemisphere(2),
    "non-manifold edge": _fin(shapes.icosphere(2)),
}


def _face_set(F: np.ndarray) -> set:
    """Faces as a set of oriented triangles, each rotated to start at its smallest vertex."""
    out = set()
    for f in np.asarray(F).tolist():
        r = f.index(min(f))
        out.add(tuple(f[r:] + f[:r]))
    return out


def _in_input_order(result, vertices: np.ndarray) -> np.ndarray:
    out = np.empty_like(vertices)
    out[result.vertex_order] = vertices
    return out


# --- the accounting of eq. 3.3.8 ------------------------------------------------------------------


def test_ratio_accounting_is_equation_3_3_8():
    n, m, k = 1000, 5000, 176
    expected = (3 * k * 32 + min(m, k * math.ceil(math.log2(m)))) / (3 * n * 32)
    assert budget.compression_ratio(n, k, m) == pytest.approx(expected)
    # the bit vector is cheaper when the support is dense
    assert budget.index_bits(900, 5000) == 5000
    assert budget.compression_ratio(n, 200, m, prefix=True) == pytest.approx(0.2)
    # eq. 3.3.9 with m = αn and k = k' = 32
    alpha = 5
    assert budget.compression_ratio(n, k, alpha * n) == pytest.approx(
        k / n + min(alpha / 96, k * math.ceil(math.log2(alpha * n)) / (96 * n)))


@pytest.mark.parametrize("ratio", [0.05, 0.2, 0.4, 0.8, 1.0])
@pytest.mark.parametrize("prefix", [False, True])
def test_budget_is_the_largest_that_fits(ratio, prefix):
    n, m = 700, 3500
    k = budget.atoms_for_ratio(ratio, n, m, prefix=prefix)
    assert budget.compression_ratio(n, k, m, prefix=prefix) <= ratio + 1e-12
    if k < min(n, m):
        assert budget.compression_ratio(n, k + 1, m, prefix=prefix) > ratio
    if prefix:
        assert k == min(n, math.floor(ratio * n + 1e-9))


@pytest.mark.parametrize("bad", [0, -0.1, 1.5, float("nan"), "0.2", True])
def test_bad_ratios_are_refused(bad):
    with pytest.raises(ParameterError, match="ratio"):
        budget.check_ratio(bad)


# --- patches ----------------------------------------------------------------------------------------


def test_patches_never_exceed_the_size_and_never_span_components():
    mesh = shapes.two_spheres(3)
    labels = partition(mesh.faces, mesh.n_vertices, 100)
    sizes = np.bincount(labels)
    assert sizes.max() <= 100 and sizes.sum() == mesh.n_vertices
    comp = mesh.component_labels
    for p in range(labels.max() + 1):
        assert np.unique(comp[labels == p]).size == 1
    # numbered by smallest vertex, and a function of the faces and labels only
    firsts = [np.flatnonzero(labels == p)[0] for p in range(labels.max() + 1)]
    assert firsts == sorted(firsts)
    parts = patches(mesh.faces, labels)
    assert sum(p.n_vertices for p in parts) == mesh.n_vertices
    for p in parts:
        assert np.all(np.diff(p.vertices) > 0) and p.faces.max() < p.n_vertices


def test_a_component_smaller_than_the_patch_size_is_one_patch():
    mesh = shapes.bumpy_sphere(3)
    labels = partition(mesh.faces, mesh.n_vertices, mesh.n_vertices)
    assert np.all(labels == 0)
    with pytest.raises(ParameterError, match="patch_size"):
        partition(mesh.faces, mesh.n_vertices, 0)


# --- pipelines ----------------------------------------------------------------------------------------


def test_a_dictionary_that_needs_geometry_is_refused_before_any_work():
    with pytest.raises(ParameterError, match="connectivity"):
        compress(shapes.icosphere(1), 0.3, dictionary="mhb", dictionary_params={"laplacian": "cotangent"})


def test_unknown_names_and_parameters_are_clear():
    with pytest.raises(Exception, match="sgw_mhbb|did you mean|available"):
        compress(shapes.icosphere(1), 0.3, dictionary="sgw_mhbb")
    with pytest.raises(ParameterError):
        compress(shapes.icosphere(1), 0.3, solver_params={"correlation_dtype": "int8"})
    with pytest.raises(ParameterError, match="bits"):
        compress(shapes.icosphere(1), 0.3, bits=2)
    with pytest.raises(ParameterError, match="smoothing"):
        compress(shapes.icosphere(1), 0.3, smoothing=2.0)


def test_the_method_defaults_use_the_whole_eigenbasis():
    assert Pipeline("mhb", "smp").effective_dictionary_params() == {"fraction": 1.0}
    assert Pipeline("sgw_mhb", "somp", {"n_eigenvectors": 20}).effective_dictionary_params() == {"n_eigenvectors": 20}
    assert Pipeline("sgw", "somp").effective_dictionary_params() == {}
    assert KARNI_GOTSMAN.prefix_support() and not METHOD_PIPELINES["somp+sgw_mhb"].prefix_support()


def test_the_default_is_the_best_measured_pipeline_and_the_published_one_stays_by_name():
    result = compress(shapes.icosphere(2), 0.3, patch_size=60, hausdorff=False)
    assert result.pipeline == DEFAULT_PIPELINE and result.report.pipeline == "sormp+sgw_mhb"
    assert DEFAULT_PIPELINE.effective_dictionary_params() == {"fraction": 1.0, "n_scales": 6, "lower": 1.0}
    published = NAMED_PIPELINES["somp+sgw_mhb"]
    assert (published.dictionary, published.solver, dict(published.dictionary_params)) == ("sgw_mhb", "somp", {})
    assert compress(shapes.icosphere(2), 0.3, dictionary="sgw_mhb", solver="somp", patch_size=60).pipeline == published


# --- round trips ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("keep_order", [False, True], ids=["traversal", "keep-order"])
@pytest.mark.parametrize("name", list(SHAPES))
def test_round_trip_decodes_the_encoder_reconstruction(name, keep_order):
    mesh = SHAPES[name]
    result = compress(mesh, 0.3, patch_size=60, hausdorff=False, keep_order=keep_order)
    decoded = decompress(result.to_bytes())
    expected = result.reconstruction.vertices
    scale = np.abs(mesh.vertices).max()
    assert np.abs(decoded.vertices - expected).max() <= 1e-9 * scale
    np.testing.assert_array_equal(decoded.faces, result.faces)
    order = result.vertex_order
    assert sorted(order.tolist()) == list(range(mesh.n_vertices))
    # the face set is the input's, up to the stated renumbering (exactly the input's with keep_order)
    assert _face_set(order[decoded.faces]) == _face_set(mesh.faces)
    if keep_order:
        np.testing.assert_array_equal(decoded.faces, mesh.faces)
        np.testing.assert_array_equal(order, np.arange(mesh.n_vertices))
    assert codec.decode(result.to_bytes()).vertex_order == result.report.vertex_order \
        == ("input" if keep_order or not TRAVERSAL_AVAILABLE else "traversal")
    # each decoded vertex is near its own original
    assert geometric_error(mesh.vertices, _in_input_order(result, decoded.vertices)) < 0.1 * scale
    report = result.report
    assert report.n_patches == int(result.labels.max()) + 1 >= 2
    assert report.modes and sum(report.modes.values()) == report.n_patches
    assert report.file_bytes == len(result.to_bytes())
    assert report.geometry_bytes + report.connectivity_bytes == report.file_bytes
    assert sum(report.section_bytes.values()) == report.file_bytes
    assert set(report.section_bytes) >= {"connectivity", "labels", "modes", "supports", "coefficients", "residual"}
    assert report.bpv == pytest.approx(8 * report.file_bytes / mesh.n_vertices)
    assert 0 < report.combined_error < 0.1


def test_round_trip_through_a_file_and_the_original_frame(tmp_path):
    mesh = Mesh(shapes.bumpy_sphere(2).vertices * 7.0 + [1.0, -2.0, 3.0], shapes.bumpy_sphere(2).faces)
    result = compress(mesh, 0.4, dictionary="mhb", solver="smp", patch_size=80)
    path = tmp_path / "m.sfc"
    assert result.save(path) == path.stat().st_size
    decoded = decompress(path, jobs=2)
    np.testing.assert_allclose(decoded.vertices, result.reconstruction.vertices, atol=1e-9)
    # the decoded mesh is in the input's frame (errors are measured in the unit-area frame)
    assert geometric_error(mesh.vertices, _in_input_order(result, decoded.vertices)) < 0.1 * 7.0


def test_a_patch_too_small_for_its_budget_stores_its_coordinates():
    mesh = _triangle_plus(shapes.icosphere(2))
    result = compress(mesh, 0.2, patch_size=1000)
    assert result.report.raw_patches == 1 and result.report.modes["residual"] >= 1
    assert "budget below one atom" in result.report.raw_reasons[0]
    decoded = _in_input_order(result, decompress(result.to_bytes()).vertices)
    # its coordinates are predicted from each other and their residual coded on a grid the
    # rate–distortion choice may coarsen (3 vertices cost little distortion)
    np.testing.assert_allclose(decoded[-3:], mesh.vertices[-3:], atol=1e-2)


def test_karni_gotsman_at_full_ratio_reproduces_the_mesh():
    mesh = shapes.bumpy_sphere(2)
    result = compress(mesh, 1.0, pipeline=KARNI_GOTSMAN, patch_size=100, bits=24, hausdorff=False)
    assert result.smoothing == 0.0
    assert geometric_error(result.unit_original, result.unit_reconstruction) < 1e-6
    decoded = decompress(result.to_bytes())
    np.testing.assert_allclose(_in_input_order(result, decoded.vertices), mesh.vertices, atol=1e-6)


@pytest.mark.parametrize("label", list(METHOD_PIPELINES))
def test_every_pipeline_reduces_the_error_as_the_ratio_grows(label):
    mesh = shapes.bumpy_sphere(3)
    errors = [compress(mesh, r, pipeline=METHOD_PIPELINES[label], patch_size=250, smoothing=0.0,
                       hausdorff=False).report.combined_error for r in (0.05, 0.1, 0.2, 0.4)]
    for a, b in zip(errors, errors[1:]):
        assert b <= a * 1.02, errors
    assert errors[-1] < 0.7 * errors[0]


def test_sparse_pipelines_beat_karni_gotsman_on_a_bumpy_shape():
    mesh = shapes.bumpy_sphere(3)
    kg = compress(mesh, 0.2, pipeline=KARNI_GOTSMAN, patch_size=250, smoothing=0.0, hausdorff=False)
    sgw = compress(mesh, 0.2, solver="sormp", patch_size=250, smoothing=0.0, hausdorff=False)
    assert sgw.report.combined_error < kg.report.combined_error


def test_the_smoothing_filter_is_chosen_by_the_encoder_and_applied_by_the_decoder():
    mesh = shapes.bumpy_sphere(3)
    plain = compress(mesh, 0.1, patch_size=250, smoothing=0.0, hausdorff=False)
    auto = compress(mesh, 0.1, patch_size=250, hausdorff=False)
    assert auto.report.combined_error <= plain.report.combined_error
    fixed = compress(mesh, 0.1, patch_size=250, smoothing=0.3, hausdorff=False)
    np.testing.assert_allclose(fixed.unit_reconstruction, smooth(plain.unit_reconstruction, plain.faces, 0.3),
                               atol=1e-12)
    np.testing.assert_allclose(decompress(fixed.to_bytes()).vertices, fixed.reconstruction.vertices, atol=1e-9)
    assert combined_error(plain.unit_original, fixed.unit_reconstruction, plain.faces) == pytest.approx(
        fixed.report.combined_error)


def test_parallel_patches_give_the_same_file():
    mesh = shapes.bumpy_sphere(3)
    one = compress(mesh, 0.2, solver="sormp", patch_size=200, hausdorff=False)
    two = compress(mesh, 0.2, solver="sormp", patch_size=200, jobs=2, hausdorff=False)
    assert one.to_bytes() == two.to_bytes()


def test_patches_above_the_decoder_limit_are_refused_by_the_encoder(monkeypatch):
    from specframe_compression import encode

    monkeypatch.setattr(encode, "MAX_PATCH_SIZE", 100)
    mesh = shapes.icosphere(2)  # 162 vertices, one component
    with pytest.raises(ParameterError, match=r"patch_size=1000 gives a patch of 162 vertices, above MAX_PATCH_SIZE"):
        compress(mesh, 0.3, patch_size=1000)
    result = compress(mesh, 0.3, patch_size=100, hausdorff=False)  # patches under the limit are fine
    np.testing.assert_allclose(decompress(result.to_bytes()).vertices, result.reconstruction.vertices, atol=1e-9)


def test_the_file_fingerprints_the_reconstruction_in_every_pipeline():
    mesh = _triangle_plus(shapes.icosphere(2))
    for pipeline in METHOD_PIPELINES.values():
        result = compress(mesh, 0.3, pipeline=pipeline, patch_size=60, hausdorff=False)
        decoded = codec.decode(result.to_bytes())
        assert decoded.version == (2, 0) and decoded.fingerprint.sketch.shape == (result.report.n_patches, 3)
        decoded.verify(result.reconstruction.vertices)  # the encoder's own reconstruction passes
        np.testing.assert_allclose(decompress(result.to_bytes(), jobs=2).vertices, result.reconstruction.vertices,
                                   atol=1e-9)
