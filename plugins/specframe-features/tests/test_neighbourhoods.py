"""Region-local blocks: the same regions, largest distances and rows as the whole field."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Shape
from specframe.mesh.generators import from_spec
from specframe_features import contours as ct
from specframe_features.field import BiharmonicField
from specframe_features.neighbourhoods import FaceIncidence, Neighbourhoods, local_faces
from specframe_features.regions import region_blocks, region_masks
from specframe_features.sgw_region import SGWRegion


@pytest.fixture(scope="module")
def bumpy():
    return Shape(from_spec("gen:icosphere:subdivisions=3"))


def test_bounds_hold_and_blocks_keep_every_region_vertex_and_its_ring(bumpy):
    field = BiharmonicField.of(bumpy, 80)
    hood = Neighbourhoods(field, head=6)                # few head coordinates: loose bounds, still exact
    D = field.distances(np.arange(field.n_vertices))
    lower_sq = hood._lower_sq(np.arange(field.n_vertices))
    assert (lower_sq <= D ** 2 + hood.margin).all()       # squared, where the margin applies
    assert (D ** 2 <= lower_sq + (hood.tail[:, None] + hood.tail[None, :]) ** 2 + hood.margin).all()
    assert ((D ** 2 - lower_sq) > 0.1 * D ** 2).any()        # the bounds are not trivially tight
    centres = np.array([0, 3, 200, 411, 640, 641, 17])
    np.testing.assert_allclose(hood.max_distances(centres), D[centres].max(axis=1), rtol=1e-13)
    F = field.shape.faces
    for block in hood.blocks(centres, 0.3, rows=3):
        full = D[block.centres]
        np.testing.assert_allclose(block.max_distances, full.max(axis=1), rtol=1e-13)
        np.testing.assert_allclose(block.distances, full[:, block.columns], atol=1e-13)
        masks = block.masks(field.n_vertices)
        np.testing.assert_array_equal(masks, full <= block.scopes[:, None])
        touched = np.unique(F[masks[:, F].any(axis=2).any(axis=0)])
        assert np.isin(touched, block.columns).all()           # every corner of a face the regions touch
        ids, local = local_faces(F, block.columns, field.n_vertices)
        np.testing.assert_array_equal(block.columns[local], F[ids])


def test_edge_segments_equal_the_sorted_corner_segments():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(400, 3, 3))
    f = rng.random((400, 3))
    f[:50, 1] = f[:50, 0]                                 # ties between corners
    level = f.min(axis=1) + rng.random(400) * np.ptp(f, axis=1)
    level[50:60] = f[50:60, 2]                            # the level at a corner value
    cross = np.array([ct.crossing_faces(f[i:i + 1], level[i])[0] for i in range(400)])
    assert cross.sum() > 300
    a = ct.crossed_segments(P[cross], f[cross], level[cross])
    b = ct.edge_segments(P, np.flatnonzero(cross), f[cross], level[cross])
    same = np.isclose(a, b, atol=1e-12).all(axis=(1, 2)) | np.isclose(a, b[:, ::-1], atol=1e-12).all(axis=(1, 2))
    assert same.all()


def test_weighted_trimmed_histograms_equal_the_repeated_values():
    rng = np.random.default_rng(5)
    groups = rng.integers(0, 6, 300)
    values = np.round(rng.gamma(2.0, size=300), 1)          # ties
    counts = rng.integers(1, 4, 300)
    weighted = ct.grouped_trimmed_histograms(groups, values, 7, 10, 0.05, counts)
    repeated = ct.grouped_trimmed_histograms(np.repeat(groups, counts), np.repeat(values, counts), 7, 10, 0.05)
    np.testing.assert_allclose(weighted, repeated, atol=1e-12)
    for g in range(6):
        expect = ct.trimmed_histogram(np.repeat(values, counts)[np.repeat(groups, counts) == g], 10, 0.05)
        np.testing.assert_allclose(weighted[g], expect, atol=1e-12)


def test_edge_multiplicity_counts_each_shared_edge_once(bumpy):
    F = bumpy.faces
    m = ct.edge_multiplicity(F)
    assert m.sum() == 3 * len(F) and set(np.unique(m)) == {0, 2}       # closed manifold: pairs of faces
    open_fan = np.array([[0, 1, 2], [0, 2, 3], [3, 2, 0]])              # a boundary, and an edge in three faces
    np.testing.assert_array_equal(ct.edge_multiplicity(open_fan), [[1, 1, 3], [0, 2, 2], [0, 0, 0]])


@pytest.mark.parametrize("radius", [0.15, 0.35])
def test_local_rows_and_masks_equal_the_whole_field_computation(bumpy, radius):
    desc = SGWRegion(n_eigenvectors=80, radius=radius, n_bands=5)
    desc.block_rows = 7                                   # several blocks, regrouped by the kd-tree order
    field = desc.field(bumpy)
    centres = np.random.default_rng(0).choice(field.n_vertices, 60, replace=False)
    rows, masks = desc.describe_with_masks(bumpy, centres)
    prepared = desc._prepare(field)
    full_rows, full_masks = [], []
    for c, block, _, scopes in region_blocks(field, centres, radius):
        full_rows.append(desc._describe_block(field, prepared, c, block, scopes))
        full_masks.append(np.packbits(block <= scopes[:, None], axis=1))
    np.testing.assert_allclose(rows, np.vstack(full_rows), rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(masks, np.vstack(full_masks))
    np.testing.assert_array_equal(region_masks(field, centres, radius), np.vstack(full_masks))


def test_face_selection_through_the_incidence_equals_the_pass_over_every_face(bumpy):
    F = bumpy.faces
    n = bumpy.n_vertices
    extra = np.array([[0, 0, 1], [5, 6, 7], [5, 6, 7], [7, 6, 5]])     # degenerate, repeated, non-manifold
    faces = np.vstack([F, extra])
    incidence = FaceIncidence(faces, n)
    rng = np.random.default_rng(2)
    subsets = [np.array([0, 1]), np.array([0, 1, 5, 6, 7]), np.arange(n), np.array([3])]
    subsets += [np.sort(rng.choice(n, size, replace=False)) for size in (10, 200, n - 5)]
    for columns in subsets:
        ids, local = local_faces(faces, columns, n)
        fast_ids, fast_local = local_faces(faces, columns, n, incidence)
        np.testing.assert_array_equal(fast_ids, ids)
        np.testing.assert_array_equal(fast_local, local)
        np.testing.assert_array_equal(columns[fast_local], faces[fast_ids])
    field = BiharmonicField.of(bumpy, 80)
    block = next(Neighbourhoods.of(field).blocks([4, 9, 300], 0.3, 3))
    ids, local = Neighbourhoods.of(field).local_faces(block.columns)
    expect = local_faces(field.shape.faces, block.columns, n)
    np.testing.assert_array_equal(ids, expect[0])
    np.testing.assert_array_equal(local, expect[1])


@pytest.mark.parametrize("levels", [4, 15])
def test_band_statistics_of_an_open_mesh_equal_the_contour_by_contour_definition(levels):
    """Boundary edges (a level point in one face only) and, with many levels, faces crossing several."""
    shape = Shape(from_spec("gen:hemisphere"))
    field = BiharmonicField.of(shape, 60)
    F, V = field.shape.faces, field.shape.vertices
    centres = np.array([0, 11, 50, shape.n_vertices - 1])
    D = field.distances(centres)
    scopes = 0.6 * D.max(axis=1)
    perimeters, spreads = ct.band_contour_statistics(V[F], F, D, scopes, levels, 10, 0.05)
    several = 0
    for b in range(len(centres)):
        step = scopes[b] / levels
        crossed = np.zeros(len(F), int)
        for j in range(levels):
            level = step * (j + 1)
            crossed += ct.crossing_faces(D[b][F], level)
            segments = ct.level_segments(V[F], D[b][F], level)
            assert perimeters[b, j] == pytest.approx(ct.perimeter(segments), rel=1e-12, abs=1e-15)
            points = ct.contour_points(segments)
            r = np.linalg.norm(points - points.mean(axis=0), axis=1) if len(points) else points[:, 0]
            np.testing.assert_allclose(spreads[b, j], ct.trimmed_histogram(r, 10, 0.05), atol=1e-12)
        several += int((crossed > 1).sum())
    if levels == 15:
        assert several > 0


def test_group_and_value_order_with_ties_below_the_keys_resolution():
    """The one-key sort falls back to two sorts where values closer than its resolution come out inverted."""
    rng = np.random.default_rng(7)
    groups = rng.integers(0, 300, 5000)
    near = np.round(rng.random(5000), 2) + rng.integers(0, 3, 5000) * 1e-15      # ties the key merges
    for values in (rng.random(5000), near, np.zeros(5000)):
        g, v, order = ct._by_group_and_value(groups, values)
        np.testing.assert_array_equal(g, groups[order])
        np.testing.assert_array_equal(v, values[order])
        same = g[1:] == g[:-1]
        assert (g[1:] >= g[:-1]).all() and (v[1:][same] >= v[:-1][same]).all()
        counts = rng.integers(1, 4, 5000)
        expect = ct.grouped_trimmed_histograms(np.repeat(groups, counts), np.repeat(values, counts), 300, 10, 0.05)
        np.testing.assert_allclose(ct.grouped_trimmed_histograms(groups, values, 300, 10, 0.05, counts), expect,
                                   atol=1e-12)


def test_cluster_bounds_hold_for_every_member_and_prune_to_the_same_blocks(bumpy):
    field = BiharmonicField.of(bumpy, 80)
    hood = Neighbourhoods(field, head=6)
    centres = np.array([0, 3, 200, 411, 640, 641, 17])
    lo, hi = hood._cluster_bounds(hood._left[centres])
    head = np.sqrt(np.maximum(hood._lower_sq(centres), 0.0))                       # (B, n)
    cluster = np.repeat(np.arange(lo.shape[1]), np.diff(hood._starts))
    by_vertex = np.empty(field.n_vertices, int)
    by_vertex[hood._members] = cluster
    assert (lo[:, by_vertex] <= head + 1e-7).all() and (head <= hi[:, by_vertex] + 1e-7).all()
    assert np.sort(hood._members_of(np.ones(lo.shape[1], bool))).tolist() == list(range(field.n_vertices))
    np.testing.assert_array_equal(hood.max_distances(centres), hood.max_distances(centres, hood._lower_sq(centres)))
    for radius in (0.05, 0.3, 0.9):
        block = hood.block(centres, np.arange(centres.size), radius)
        lb = hood._lower_sq(centres)
        near = (lb <= (block.scopes ** 2 + hood.margin)[:, None]).any(axis=0)   # the pass over every vertex
        near[centres] = True
        np.testing.assert_array_equal(block.columns, np.flatnonzero((hood.ring @ near.astype(np.float32)) > 0))
