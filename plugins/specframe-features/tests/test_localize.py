"""Localization of detections on the query point's heat kernel signature (specframe_features.localize)."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Mesh, Shape
from specframe.errors import ParameterError
from specframe.mesh.generators import from_spec
from specframe.testing.meshes import rigidly_moved
from specframe_features.detect import detect
from specframe_features.field import BiharmonicField
from specframe_features.localize import PointSignature, check_radius, localize_mesh
from specframe_features.refine import Found
from specframe_features.regions import Scope, region_masks
from specframe_features.sampling import candidate_centres
from specframe_features.sgw_region import SGWRegion


@pytest.fixture(scope="module")
def bumpy():
    return from_spec("gen:bumpy_sphere:subdivisions=3")


def test_the_signature_of_a_round_sphere_is_zero():
    """Every point of a round sphere has the same HKS, so the heat-trace-normalized one is 1 (log 0)."""
    sphere = from_spec("gen:icosphere:subdivisions=4")
    sig = PointSignature(Shape(sphere), 0, n_eigenvectors=60)
    values = sig.of(Shape(sphere))
    assert values.shape == (sphere.n_vertices, 16)
    assert np.abs(values).max() < 0.02


def test_the_signature_is_invariant_to_rigid_motion_and_scale(bumpy):
    sig = PointSignature(Shape(bumpy), 40, n_eigenvectors=60)
    moved = Shape(Mesh(2.5 * rigidly_moved(bumpy, seed=3).vertices, bumpy.faces))
    np.testing.assert_allclose(sig.of(moved), sig.of(Shape(bumpy)), atol=1e-6)
    np.testing.assert_allclose(sig.value, sig.of(Shape(bumpy))[40])
    assert np.ptp(sig.of(Shape(bumpy)), axis=0).max() > 0.1          # the bumps tell vertices apart


def test_localization_moves_a_detection_onto_the_counterpart(bumpy):
    """On a moved, scaled copy, a detection two rings off the query's counterpart moves onto it; it keeps
    its score and takes the region of its new centre; radius 0 leaves it where it was."""
    from specframe.mesh.topology import adjacency

    point = 40
    copy = Shape(Mesh(1.7 * rigidly_moved(bumpy, seed=5).vertices, bumpy.faces))
    A = adjacency(bumpy.faces, bumpy.n_vertices).tocsr()
    off = int(next(v for v in (A @ A)[point].indices if v != point and A[point, v] == 0))
    d = SGWRegion(n_eigenvectors=60, radius=0.2)
    anchor = PointSignature(Shape(bumpy), point, n_eigenvectors=60)
    mask = region_masks(d.field(copy), np.array([off]), 0.2)[0]
    found = [Found("copy", off, 0.25, mask)]
    (moved,) = localize_mesh(copy, d, found, anchor, 0.1)
    assert moved.centre == point and moved.score == 0.25
    np.testing.assert_array_equal(moved.mask, region_masks(d.field(copy), np.array([point]), 0.2)[0])
    assert localize_mesh(copy, d, found, anchor, 0.0) == found


def test_detect_localizes_by_default(bumpy):
    """Queries at vertices that are no candidates, refinement off: each sampled detection within reach
    (0.1·√area) of the counterpart on a moved copy lies off it, the localized one is on it."""
    from specframe_features.geodesics import Geodesics

    shape = Shape(bumpy)
    candidates = set(candidate_centres(BiharmonicField.of(shape), 0.2).tolist())
    moved = Mesh(1.3 * rigidly_moved(bumpy, seed=6).vertices, bumpy.faces)
    reach = 0.1 * np.sqrt(bumpy.area)
    checked = 0
    for point in [v for v in range(0, bumpy.n_vertices, 7) if v not in candidates][:12]:
        sampled = detect(shape, "b", point, Scope(radius=0.2), [moved], top=1, refine=0, localize=0)
        localized = detect(shape, "b", point, Scope(radius=0.2), [moved], top=1, refine=0)
        first = sampled.detections[0]
        if Geodesics(bumpy).from_sources([point])[first.centre] > reach:
            continue
        checked += 1
        assert first.centre != point and localized.detections[0].centre == point
        assert localized.detections[0].score == first.score
    assert checked >= 3


@pytest.mark.parametrize("bad", [-0.1, 1.5, "0.1", True, float("nan")])
def test_a_bad_radius_is_refused(bad, bumpy):
    with pytest.raises(ParameterError, match="--localize"):
        check_radius(bad)
    with pytest.raises(ParameterError, match="--localize"):
        detect(Shape(bumpy), "b", 0, Scope(radius=0.2), [bumpy], localize=bad)


def test_neighbourhoods_are_edge_paths_within_reach(bumpy):
    """The edge-graph distance is at least the straight-line one, finite exactly within reach, and equal to
    it along an edge."""
    from specframe_features.localize import neighbourhoods

    V = bumpy.vertices
    reach = 0.1 * np.sqrt(bumpy.area)
    d = neighbourhoods(bumpy, np.array([5, 77]), reach)
    assert d.shape == (2, bumpy.n_vertices) and d[0, 5] == 0 and d[1, 77] == 0
    for row, c in zip(d, (5, 77)):
        finite = np.isfinite(row)
        assert np.all(row[finite] <= reach) and finite.sum() > 5
        assert np.all(row[finite] >= np.linalg.norm(V[finite] - V[c], axis=1) - 1e-12)
    a, b = bumpy.faces[0][:2]
    assert neighbourhoods(bumpy, np.array([a]), reach)[0, b] == pytest.approx(np.linalg.norm(V[a] - V[b]))


def test_the_signature_is_kept_in_the_cache(bumpy, tmp_path, monkeypatch):
    from specframe.spectral.cache import ArrayCache

    cache = ArrayCache(tmp_path / "cache")
    first = PointSignature(Shape(bumpy, cache=cache), 3, n_eigenvectors=40)
    whats = {e.attrs.get("what") for e in (cache.load(i.key) for i in cache.entries())}
    assert "point_signature" in whats
    import specframe.plugin.registry as registry

    monkeypatch.setattr(registry, "create", lambda *a, **k: pytest.fail("recomputed the signature"))
    again = PointSignature(Shape(bumpy, cache=cache), 3, n_eigenvectors=40)
    np.testing.assert_array_equal(first.value, again.value)
