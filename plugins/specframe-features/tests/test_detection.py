"""The sgw_region descriptor, detection, the commands and the study task."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from specframe import Mesh, Shape
from specframe.errors import ParameterError
from specframe.mesh.generators import from_spec
from specframe.testing.meshes import rigidly_moved
from specframe_features.detect import detect
from specframe_features.regions import Scope
from specframe_features.sgw_region import SGWRegion


def _twelve_bumps(subdivisions: int = 3) -> Mesh:
    """An icosphere with identical bumps at the 12 icosahedron vertices (ids 0-11), by symmetry."""
    base = from_spec(f"gen:icosphere:subdivisions={subdivisions}")
    unit = base.vertices / np.linalg.norm(base.vertices, axis=1, keepdims=True)
    angle = np.arccos(np.clip(unit @ unit[:12].T, -1, 1)).min(axis=1)
    return Mesh(unit * (1 + 0.35 * np.exp(-(angle / 0.25) ** 2))[:, None], base.faces, source="twelve-bumps")


@pytest.fixture(scope="module")
def bumpy():
    return from_spec("gen:bumpy_sphere:subdivisions=3")


@pytest.mark.parametrize("params, channels", [({}, 8), ({"signal": "mean_curvature", "spectrum": "full"}, 1)])
def test_sgw_region_is_invariant_to_rigid_motion_and_scale(bumpy, params, channels):
    d = SGWRegion(n_eigenvectors=80, n_bands=5, **params)
    centres = np.array([0, 40, 333])
    a = d.describe(Shape(bumpy), centres)
    moved = d.describe(Shape(Mesh(2.5 * rigidly_moved(bumpy, seed=2).vertices, bumpy.faces)), centres)
    assert a.shape == (3, 5 * (5 * channels + 1 + 10))       # J band sums per channel, perimeters, distances
    np.testing.assert_allclose(moved, a, rtol=1e-5, atol=1e-7 * np.abs(a).max())


def test_sgw_region_parts_weights_and_metrics(bumpy):
    shape = Shape(bumpy)
    rows = SGWRegion(n_eigenvectors=80).describe(shape, np.arange(0, 600, 50))
    d = SGWRegion(n_eigenvectors=80)
    w_s, w_p = d.weights(rows)
    s, p, ds = d._parts(rows)
    weighted = d.weighted(rows)
    assert np.abs(weighted[:, s]).mean() == pytest.approx(np.abs(rows[:, ds]).mean())
    assert np.abs(weighted[:, p]).mean() == pytest.approx(np.abs(rows[:, ds]).mean())
    np.testing.assert_allclose(rows[:, ds].reshape(len(rows), -1, 10).sum(axis=2), 1.0)
    for metric in ("l1", "l2", "chi2", "covariance"):
        D = SGWRegion(metric=metric).distance(rows, rows)
        assert D.shape == (12, 12) and np.allclose(np.diag(D), 0, atol=1e-9) and np.allclose(D, D.T)
    fixed = SGWRegion(omega_s=2.0, omega_p=0.0).weights(rows)
    assert fixed == (2.0, 0.0)
    with pytest.raises(ParameterError, match="n_bands"):
        SGWRegion(n_bands=7).distance(rows, rows)


def test_detection_finds_every_copy_of_a_repeated_feature_first():
    mesh = _twelve_bumps()
    result = detect(Shape(mesh), "twelve-bumps", 0, Scope(radius=0.15), [mesh], top=12, sampling=0.2)
    centres = [d.centre for d in result.detections]
    tips = mesh.vertices[:12]
    near = [np.linalg.norm(tips - mesh.vertices[c], axis=1).min() for c in centres]
    edge = np.linalg.norm(mesh.vertices[mesh.faces[:, 0]] - mesh.vertices[mesh.faces[:, 1]], axis=1).mean()
    assert len(centres) == 12 and max(near) < 1.5 * edge, near
    assert [d.rank for d in result.detections] == list(range(1, 13))
    assert np.all(np.diff([d.score for d in result.detections]) >= 0)


def test_overlapping_detections_are_rejected(bumpy):
    result = detect(Shape(bumpy), "b", 10, Scope(radius=0.3), [bumpy], top=6, sampling=0.5)
    kept = [set(d.vertices.tolist()) for d in result.detections]
    for i, later in enumerate(kept):
        for earlier in kept[:i]:
            assert len(later & earlier) <= 0.5 * len(later)


def test_a_broken_mesh_in_the_collection_is_reported_and_the_rest_searched(bumpy, tmp_path):
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    result = detect(Shape(bumpy), "b", 0, Scope(radius=0.2), [str(broken), bumpy, str(tmp_path / "none.ply")],
                    top=3, sampling=0.1)
    assert [m for m, _ in result.failures] == [str(broken), str(tmp_path / "none.ply")]
    assert "vertex" in result.failures[0][1]
    assert len(result.detections) == 3


def test_bad_queries_get_clear_errors(bumpy):
    shape = Shape(bumpy)
    with pytest.raises(ParameterError, match="empty"):
        detect(shape, "b", 0, Scope(radius=0.2), [])
    with pytest.raises(ParameterError, match="not a vertex of this mesh"):
        detect(shape, "b", bumpy.n_vertices + 5, Scope(radius=0.2), [bumpy])
    with pytest.raises(ParameterError, match="past the field"):
        detect(shape, "b", 0, Scope(contour=10_000), [bumpy])
    with pytest.raises(ParameterError, match="--signal"):
        detect(shape, "b", 0, Scope(radius=0.2), [bumpy], descriptor="d2", signal="hks")


def test_sgw_region_on_other_signals(bumpy):
    from specframe.plugin.registry import create

    for params, n_times in (({}, 8), ({"signal_params": {"n_times": 3}}, 3)):
        rows = SGWRegion(signal="hks", n_eigenvectors=60, n_scales=3, n_bands=2, **params).describe(
            Shape(bumpy), np.array([1, 2]))
        assert create("signal", "hks", n_times=n_times).compute(Shape(bumpy)).shape[1] == n_times
        assert rows.shape == (2, 2 * (3 * n_times + 1 + 10))
    rows = SGWRegion(signal="gaussian_curvature", n_eigenvectors=60, n_scales=3, n_bands=2).describe(
        Shape(bumpy), np.array([1, 2]))
    assert rows.shape == (2, 2 * (3 + 1 + 10))
    with pytest.raises(ParameterError, match="signal_params"):
        SGWRegion(signal_params=[("n_times", 3)])


def test_second_query_reads_the_cache(bumpy, tmp_path, monkeypatch):
    from specframe.spectral.cache import ArrayCache

    cache = ArrayCache(tmp_path / "cache")
    d = SGWRegion(n_eigenvectors=50)
    first = d.describe(Shape(bumpy, cache=cache), np.array([3, 4]))
    whats = sorted(e.attrs.get("what", "eigenbasis") for e in (cache.load(i.key) for i in cache.entries()))
    assert whats == ["biharmonic_embedding", "eigenbasis", "sgw_magnitudes"]
    import specframe_features.wavelets as wv

    monkeypatch.setattr(wv, "signal_values", lambda *a, **k: pytest.fail("recomputed the wavelets"))
    second = d.describe(Shape(bumpy, cache=cache), np.array([3, 4]))
    np.testing.assert_array_equal(first, second)


def test_rows_of_the_same_settings_are_reused_and_masks_recomputed(bumpy, tmp_path, monkeypatch):
    from specframe.spectral.cache import ArrayCache

    cache = ArrayCache(tmp_path / "cache")
    centres = np.array([3, 4, 40, 41])
    d = SGWRegion(n_eigenvectors=50, radius=0.3, n_bands=3)
    rows, masks = d.describe_with_masks(Shape(bumpy, cache=cache), centres, reuse=True)
    np.testing.assert_allclose(rows, d.describe(Shape(bumpy), centres), rtol=1e-9, atol=1e-12)
    calls = []
    monkeypatch.setattr(SGWRegion, "_describe_local", lambda *a: calls.append(1) or pytest.fail("rows recomputed"))
    again, masks_again = d.describe_with_masks(Shape(bumpy, cache=cache), centres, reuse=True)
    np.testing.assert_array_equal(again, rows)
    np.testing.assert_array_equal(masks_again, masks)
    monkeypatch.undo()
    other = SGWRegion(n_eigenvectors=50, radius=0.2, n_bands=3)     # another scope: other rows
    fresh, _ = other.describe_with_masks(Shape(bumpy, cache=cache), centres, reuse=True)
    np.testing.assert_allclose(fresh, other.describe(Shape(bumpy), centres), rtol=1e-9, atol=1e-12)
    assert not np.array_equal(fresh, rows)


def test_a_forged_cache_entry_is_reported_and_recomputed(bumpy, tmp_path):
    from specframe.errors import CacheWarning
    from specframe.spectral.cache import ArrayCache

    cache = ArrayCache(tmp_path / "cache")
    d = SGWRegion(n_eigenvectors=50)
    first = d.describe(Shape(bumpy, cache=cache), np.array([3]))
    entry = next(i for i in cache.entries() if cache.load(i.key).attrs.get("what") == "sgw_magnitudes")
    cache.store(entry.key, {"magnitudes": np.zeros((5, 7))}, {"what": "sgw_magnitudes"})
    with pytest.warns(CacheWarning, match="shape"):
        again = d.describe(Shape(bumpy, cache=cache), np.array([3]))
    np.testing.assert_allclose(again, first)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "specframe", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def test_detect_command_json_and_render(tmp_path):
    query = tmp_path / "q.ply"
    from_spec("gen:bumpy_sphere:subdivisions=3").save(query)
    out = tmp_path / "top.png"
    r = _cli("detect", str(query), "--point", "7", "--radius", "0.2", "--in", str(query), "gen:torus",
             "--top", "3", "--sampling", "0.1", "--json", "--render", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["query"]["mesh"] == str(query) and data["query"]["point"] == 7
    assert set(data["query"]["scope"]) >= {"radius", "level", "fraction"}
    assert [d["rank"] for d in data["detections"]] == [1, 2, 3]
    assert set(data["detections"][0]) >= {"rank", "mesh", "centre", "score", "n_vertices"}
    assert isinstance(data["seconds"], float)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["detections"][0]["centre"] == 7 and data["detections"][0]["score"] < 1e-9   # refined onto the query
    sampled = _cli("detect", str(query), "--point", "7", "--radius", "0.2", "--in", str(query), "--top", "3",
                   "--sampling", "0.1", "--refine", "0", "--json")
    assert sampled.returncode == 0, sampled.stderr
    assert all(d["score"] >= data["detections"][0]["score"] for d in json.loads(sampled.stdout)["detections"])
    bad = _cli("detect", str(query), "--point", "7", "--radius", "0.2", "--in", str(query), "--refine", "-2")
    assert bad.returncode != 0 and "--refine" in bad.stderr and "Traceback" not in bad.stderr
    bad = _cli("detect", str(query), "--point", "7", "--radius", "0.2", "--in", str(query), "--localize", "2")
    assert bad.returncode != 0 and "--localize" in bad.stderr and "Traceback" not in bad.stderr


def test_describe_command(tmp_path):
    r = _cli("describe", "gen:bumpy_sphere:subdivisions=3", "--point", "5", "--contour", "2", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["descriptor"] == "sgw_region" and data["scope"]["contour"] == 2
    assert len(data["values"]) == data["scope"]["n_bands"] * (5 * 8 + 1 + 10)     # HKS: 8 channels
    r = _cli("describe", "gen:bumpy_sphere:subdivisions=3", "--point", "5", "--contour", "999")
    assert r.returncode != 0 and "past the field" in r.stderr and "Traceback" not in r.stderr
    r = _cli("describe", "gen:bumpy_sphere:subdivisions=3", "--point", "5")
    assert r.returncode != 0 and "--contour" in r.stderr


def test_detection_task_with_a_ground_truth_file(tmp_path):
    from specframe_features.task import DetectionTask

    mesh = from_spec("gen:bumpy_sphere:subdivisions=3")
    mesh.save(tmp_path / "a.ply")
    Mesh(3.0 * mesh.vertices, mesh.faces).save(tmp_path / "b.ply")
    (tmp_path / "truth.csv").write_text("query,point,mesh,vertex\na.ply,12,a.ply,12\na.ply,12,b.ply,12\n")
    task = DetectionTask(ground_truth=str(tmp_path / "truth.csv"), sampling=0.5)
    result = task.run(Mesh.load(tmp_path / "a.ply"))
    assert result.metrics["n_targets"] == 2 and result.metrics["precision_at_k"] == 1.0
    assert DetectionTask(refine=0).refine == 0 and task.refine == 3
    assert DetectionTask(localize=0).localize == 0.0 and task.localize == 0.1
    with pytest.raises(ParameterError, match="--localize"):
        DetectionTask(localize=-1)
    with pytest.raises(ParameterError, match="--refine"):
        DetectionTask(refine=-1)
    with pytest.raises(ParameterError, match="header"):
        (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
        DetectionTask(ground_truth=str(tmp_path / "bad.csv")).run(mesh)


def test_refinement_reaches_the_query_vertex_on_a_rigid_copy(bumpy):
    """A query at a vertex that is not a candidate: the sampled detection on a moved copy lies off it, the
    refined one is the counterpart itself (the copy's row there equals the query's)."""
    from specframe_features.field import BiharmonicField
    from specframe_features.sampling import candidate_centres

    shape = Shape(bumpy)
    candidates = set(candidate_centres(BiharmonicField.of(shape), 0.2).tolist())
    point = next(v for v in range(bumpy.n_vertices) if v not in candidates)
    moved = Mesh(1.7 * rigidly_moved(bumpy, seed=4).vertices, bumpy.faces)
    coarse = detect(shape, "b", point, Scope(radius=0.2), [moved], top=3, refine=0, localize=0)
    fine = detect(shape, "b", point, Scope(radius=0.2), [moved], top=3, localize=0)
    assert coarse.detections[0].centre != point and coarse.detections[0].centre in candidates
    assert fine.detections[0].centre == point and fine.detections[0].score < 1e-6
    assert fine.detections[0].score <= coarse.detections[0].score
    assert [d.rank for d in fine.detections] == [1, 2, 3]
    with pytest.raises(ParameterError, match="--refine"):
        detect(shape, "b", point, Scope(radius=0.2), [moved], refine=-1)


@pytest.mark.parametrize("metric", ["l1", "l2", "chi2", "covariance"])
def test_frozen_scorer_gives_the_ranking_scores(bumpy, metric):
    d = SGWRegion(n_eigenvectors=60, metric=metric)
    rows = d.describe(Shape(bumpy), np.arange(0, 600, 40))
    query = rows[3]
    np.testing.assert_allclose(d.scorer(query, rows)(rows), d.distance(query, rows)[0], rtol=1e-9, atol=1e-12)


def _abspline(x):
    """Hammond et al.'s wavelet kernel (α = β = 2, x1 = 1, x2 = 2), written out independently."""
    x = np.asarray(x, dtype=np.float64)
    return np.where(x < 1, x ** 2, np.where(x <= 2, -5 + 11 * x - 6 * x ** 2 + x ** 3, 4 / np.maximum(x, 2.0) ** 2))


def test_band_limited_wavelets_equal_the_eigenbasis_sum(bumpy):
    """spectrum='eigenbasis': |Σ_{l<m} g(t_j λ_l) f̂(l) χ_l| with t_j log-spaced over [2/λ_m, 40/λ_m], against
    the sum written out with the kernel's closed form on the same eigenpairs."""
    from specframe_features.field import BiharmonicField
    from specframe_features.wavelets import signal_values, wavelet_magnitudes
    from specframe_signals import spectral_data

    shape = BiharmonicField.of(Shape(bumpy), 60).shape
    mags = wavelet_magnitudes(shape, "mean_curvature", None, 4, 2.0, 40.0, "cotangent", "eigenbasis", 60)
    data = spectral_data(shape, 60, "cotangent", True, who="test")
    f = signal_values(shape, "mean_curvature")[:, 0]
    coeffs = data.vectors.T @ (data.mass * f)
    scales = np.geomspace(40.0 / data.lambda_max, 2.0 / data.lambda_max, 4)
    expected = np.stack([np.abs(data.vectors @ (_abspline(t * data.values) * coeffs)) for t in scales])
    np.testing.assert_allclose(mags, expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())
    # scaling=True: the low-pass h(x) = γ exp(−(20 x / (0.6 λ_m))⁴) first, γ = max g (at x = 2 − 1/√3)
    with_h = wavelet_magnitudes(shape, "mean_curvature", None, 4, 2.0, 40.0, "cotangent", "eigenbasis", 60,
                                scaling=True)
    gamma = float(_abspline(2 - 1 / np.sqrt(3)))
    low = gamma * np.exp(-(20 * data.values / (0.6 * data.lambda_max)) ** 4)
    assert with_h.shape == (5, shape.n_vertices)
    np.testing.assert_allclose(with_h[0], np.abs(data.vectors @ (low * coeffs)), rtol=1e-6,
                               atol=1e-9 * np.abs(with_h[0]).max())
    np.testing.assert_allclose(with_h[1:], mags, rtol=1e-12)
    rows = SGWRegion(n_eigenvectors=60, n_bands=4, signal="mean_curvature", scaling=True).describe(
        Shape(bumpy), np.array([3, 50]))
    assert rows.shape == (2, 4 * (6 + 1 + 10))
    with pytest.raises(ParameterError, match="scaling"):
        SGWRegion(scaling="yes")


def test_perimeters_in_units_of_sqrt_area(bumpy):
    """lengths='sqrt_area' divides the unit-box perimeters by √area of the unit-box shape; the other parts
    are unchanged."""
    from specframe_features.field import BiharmonicField

    shape = Shape(bumpy)
    centres = np.array([3, 50, 400])
    box = SGWRegion(n_eigenvectors=60, n_bands=4, lengths="box").describe(shape, centres)
    unit = SGWRegion(n_eigenvectors=60, n_bands=4).describe(shape, centres)
    s, p, ds = SGWRegion(n_bands=4)._parts(unit)
    area = BiharmonicField.of(shape, 60).shape.mesh.area
    np.testing.assert_allclose(unit[:, p], box[:, p] / np.sqrt(area), rtol=1e-10)
    np.testing.assert_allclose(unit[:, s], box[:, s], rtol=1e-12)
    np.testing.assert_allclose(unit[:, ds], box[:, ds], rtol=1e-12, atol=1e-12)
    with pytest.raises(ParameterError, match="lengths"):
        SGWRegion(lengths="metres")


def test_a_third_party_descriptor_is_ranked_without_refinement(bumpy):
    """A Descriptor that is not a RegionDescriptor (no regions, no scorer): detect ranks its sampled
    candidates and does not try to refine them."""
    from specframe.plugin.interfaces import Descriptor

    class Height(Descriptor):
        name = "height"

        def describe(self, shape, centres):
            return np.asarray(shape.vertices)[np.asarray(centres), 2:3]

    result = detect(Shape(bumpy), "b", 0, Scope(radius=0.2), [bumpy], descriptor=Height(), top=3)
    assert len(result.detections) == 3
    scores = [d.score for d in result.detections]
    assert scores == sorted(scores)
